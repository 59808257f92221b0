//! Formatting helpers shared by the page templates.

use time::OffsetDateTime;
use time::macros::format_description;

/// `2026-12-14T03:53:00Z` for `<time datetime>` (the browser shows it in local time).
pub fn iso_utc(ms: i64) -> String {
    match OffsetDateTime::from_unix_timestamp_nanos(ms as i128 * 1_000_000) {
        Ok(t) => t
            .format(format_description!(
                "[year]-[month]-[day]T[hour]:[minute]:[second]Z"
            ))
            .unwrap_or_default(),
        Err(_) => String::new(),
    }
}

/// `2026-12-14 03:53 UTC`, the text shown until the script converts it to local time.
pub fn display_utc(ms: i64) -> String {
    match OffsetDateTime::from_unix_timestamp_nanos(ms as i128 * 1_000_000) {
        Ok(t) => t
            .format(format_description!(
                "[year]-[month]-[day] [hour]:[minute] UTC"
            ))
            .unwrap_or_default(),
        Err(_) => "—".into(),
    }
}

/// Text from users as it is shown to others: each control, bidi, separator or invisible character
/// (see `bioglove_wire::text::is_hidden`) becomes a visible mark such as `⟨U+202E⟩`, so that an
/// entry cannot read as another one (the stored text stays as typed).
pub fn visible(s: &str) -> String {
    use std::fmt::Write as _;
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        if bioglove_wire::text::is_hidden(c) {
            let _ = write!(out, "⟨U+{:04X}⟩", u32::from(c));
        } else {
            out.push(c);
        }
    }
    out
}

/// An angle or percentage with one decimal, or a dash when it was not measured.
pub fn measure(v: Option<f64>) -> String {
    match v {
        Some(v) if v.is_finite() => format!("{v:.1}"),
        _ => "—".into(),
    }
}

/// A byte count for people.
pub fn bytes(n: i64) -> String {
    if n < 1024 {
        format!("{n} B")
    } else if n < 1024 * 1024 {
        format!("{:.1} KiB", n as f64 / 1024.0)
    } else {
        format!("{:.1} MiB", n as f64 / (1024.0 * 1024.0))
    }
}

/// UTC milliseconds of local midnight of `date` (`YYYY-MM-DD`) for a browser whose
/// `getTimezoneOffset()` is `tz_offset_min` (minutes, positive west of UTC).
pub fn local_midnight_ms(date: &str, tz_offset_min: i64) -> Option<i64> {
    let d = time::Date::parse(date.trim(), format_description!("[year]-[month]-[day]")).ok()?;
    let utc = d.midnight().assume_utc().unix_timestamp() * 1000;
    Some(utc + tz_offset_min * 60_000)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_are_formatted_in_utc() {
        assert_eq!(iso_utc(0), "1970-01-01T00:00:00Z");
        assert_eq!(display_utc(86_400_000 + 3_600_000), "1970-01-02 01:00 UTC");
        assert_eq!(measure(Some(62.25)), "62.2");
        assert_eq!(measure(None), "—");
        assert_eq!(bytes(2048), "2.0 KiB");
    }

    #[test]
    fn local_midnight_respects_the_browser_offset() {
        assert_eq!(local_midnight_ms("1970-01-02", 0), Some(86_400_000));
        // Lisbon summer time is UTC+1: getTimezoneOffset() = -60.
        assert_eq!(
            local_midnight_ms("1970-01-02", -60),
            Some(86_400_000 - 3_600_000)
        );
        assert_eq!(local_midnight_ms("2026-13-01", 0), None);
        assert_eq!(local_midnight_ms("'; DROP", 0), None);
    }
}
