//! Reading the thesis's values: its date-time texts, flags, maxima, names in any letter case, and
//! its raw-log file names (`patientID ddmmyyyy hhmmss`). Every function says what is wrong in
//! words a site's administrator can act on.

use bioglove_core::rawlog::{LogDateTime, thesis_file_name};
use bioglove_wire::text::is_hidden;
use bioglove_wire::{DEGREES_MAX, PERCENT_MAX};

use crate::domain::{Limb, Measure, Methodology, Unit};

/// A wall-clock time as the thesis wrote it (no time zone; see `--utc-offset`).
pub type WallClock = LogDateTime;

fn two(s: &str) -> Option<u8> {
    (s.len() == 2 && s.bytes().all(|b| b.is_ascii_digit()))
        .then(|| s.parse().ok())
        .flatten()
}

fn four(s: &str) -> Option<u16> {
    (s.len() == 4 && s.bytes().all(|b| b.is_ascii_digit()))
        .then(|| s.parse().ok())
        .flatten()
}

/// `ddmmyyyy hhmmss` (the raw-log file names).
fn compact(date: &str, time: &str) -> Option<WallClock> {
    if date.len() != 8 || time.len() != 6 || !date.is_ascii() || !time.is_ascii() {
        return None;
    }
    let (d, rest) = date.split_at(2);
    let (m, y) = rest.split_at(2);
    let (h, rest) = time.split_at(2);
    let (mi, s) = rest.split_at(2);
    LogDateTime::new(four(y)?, two(m)?, two(d)?, two(h)?, two(mi)?, two(s)?)
}

/// A thesis `date_time`: SQLite's `YYYY-MM-DD HH:MM:SS`, the same with `T`, or the file-name
/// form `ddmmyyyy hhmmss`. Anything else is refused.
pub fn date_time(text: &str) -> Result<WallClock, String> {
    let t = text.trim();
    let refuse = || {
        format!(
            "date_time {t:?} is not YYYY-MM-DD HH:MM:SS, YYYY-MM-DDTHH:MM:SS or ddmmyyyy hhmmss \
             (or not a real date)"
        )
    };
    let parsed = if t.len() == 19 && t.is_ascii() {
        let b = t.as_bytes();
        let sep_ok = b[4] == b'-'
            && b[7] == b'-'
            && (b[10] == b' ' || b[10] == b'T')
            && b[13] == b':'
            && b[16] == b':';
        sep_ok
            .then(|| {
                let part = |from: usize, to: usize| t.get(from..to).unwrap_or_default();
                LogDateTime::new(
                    four(part(0, 4))?,
                    two(part(5, 7))?,
                    two(part(8, 10))?,
                    two(part(11, 13))?,
                    two(part(14, 16))?,
                    two(part(17, 19))?,
                )
            })
            .flatten()
    } else if let Some((d, tm)) = t.split_once(' ') {
        compact(d, tm)
    } else {
        None
    };
    parsed.ok_or_else(refuse)
}

/// `+01:00`, `-03:30`, `Z`: minutes east of UTC.
pub fn utc_offset(text: &str) -> Result<i32, String> {
    let t = text.trim();
    if t.eq_ignore_ascii_case("z") {
        return Ok(0);
    }
    let refuse = || format!("--utc-offset {t:?}: use +HH:MM or -HH:MM (e.g. +01:00), or Z");
    let (sign, rest) = match t.as_bytes().first() {
        Some(b'+') => (1, t.get(1..).unwrap_or_default()),
        Some(b'-') => (-1, t.get(1..).unwrap_or_default()),
        _ => return Err(refuse()),
    };
    let (h, m) = rest.split_once(':').ok_or_else(refuse)?;
    let (h, m) = (two(h).ok_or_else(refuse)?, two(m).ok_or_else(refuse)?);
    if h > 14 || m > 59 {
        return Err(refuse());
    }
    Ok(sign * (i32::from(h) * 60 + i32::from(m)))
}

/// UTC milliseconds of a wall-clock time at `offset_min` minutes east of UTC.
pub fn to_utc_ms(at: &WallClock, offset_min: i32) -> i64 {
    (at.to_unix_s() - i64::from(offset_min) * 60) * 1000
}

/// `YYYY-MM-DD HH:MM:SS`, the form reports and the import's identity use.
pub fn wall_clock_text(at: &WallClock) -> String {
    format!(
        "{:04}-{:02}-{:02} {:02}:{:02}:{:02}",
        at.year(),
        at.month(),
        at.day(),
        at.hour(),
        at.minute(),
        at.second()
    )
}

/// A 0/1 flag (SQLite has no boolean; `true`/`false` in any case also seen). NULL is `default`.
pub fn flag(column: &str, v: Option<&str>, default: bool) -> Result<bool, String> {
    match v.map(|s| s.trim().to_ascii_lowercase()).as_deref() {
        None | Some("") => Ok(default),
        Some("1" | "true" | "1.0") => Ok(true),
        Some("0" | "false" | "0.0") => Ok(false),
        Some(other) => Err(format!("{column} {other:?} is not 0 or 1")),
    }
}

/// A maximum: NULL (not measured) or a number in the upload's range for its unit.
pub fn maximum(m: Measure, column: &str, v: Option<&str>) -> Result<Option<f64>, String> {
    let Some(t) = v.map(str::trim).filter(|t| !t.is_empty()) else {
        return Ok(None);
    };
    let max = match m.unit() {
        Unit::Degrees => DEGREES_MAX,
        Unit::Percent => PERCENT_MAX,
    };
    match t.parse::<f64>() {
        Ok(x) if x.is_finite() && x.abs() <= max => Ok(Some(x)),
        Ok(_) => Err(format!("{column} {t} is outside ±{max}")),
        Err(_) => Err(format!("{column} {t:?} is not a number")),
    }
}

/// The limb, in any letter case.
pub fn limb(v: Option<&str>) -> Result<Limb, String> {
    let t = v.unwrap_or_default().trim();
    t.to_lowercase()
        .parse()
        .map_err(|_| format!("limb {t:?} is not left or right"))
}

/// The methodology, in any letter case.
pub fn methodology(v: Option<&str>) -> Result<Methodology, String> {
    let t = v.unwrap_or_default().trim();
    t.to_lowercase()
        .parse()
        .map_err(|_| format!("methodology {t:?} is not active or passive"))
}

/// A patient ID the current system takes (it names raw-log files, so the file-name rules apply).
pub fn patient_id(v: Option<&str>) -> Result<String, String> {
    let t = v.unwrap_or_default();
    let bad = |why: String| Err(format!("patient_id {t:?} {why}"));
    if t.trim() != t {
        return bad("starts or ends with spaces".into());
    }
    if let Some(c) = t.chars().find(|&c| is_hidden(c)) {
        return bad(format!(
            "contains the invisible character U+{:04X}",
            u32::from(c)
        ));
    }
    let any = LogDateTime::new(2000, 1, 1, 0, 0, 0).expect("a real date");
    match thesis_file_name(t, &any) {
        Ok(_) => Ok(t.to_owned()),
        Err(e) => bad(e.to_string()),
    }
}

/// A raw-log file name `patientID ddmmyyyy hhmmss` (a `.txt` ending is allowed).
pub fn log_file_name(name: &str) -> Result<(String, WallClock), String> {
    let stem = name.strip_suffix(".txt").unwrap_or(name);
    let mut parts = stem.rsplitn(3, ' ');
    let (time, date, patient) = (parts.next(), parts.next(), parts.next());
    let (Some(time), Some(date), Some(patient)) = (time, date, patient) else {
        return Err("the name is not `patientID ddmmyyyy hhmmss`".into());
    };
    let at = compact(date, time).ok_or_else(|| {
        format!("`{date} {time}` in the name is not a real ddmmyyyy hhmmss date and time")
    })?;
    Ok((patient.to_owned(), at))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_three_date_time_forms_are_read_and_others_refused() {
        let a = date_time("2018-06-25 09:05:07").unwrap();
        assert_eq!(wall_clock_text(&a), "2018-06-25 09:05:07");
        assert_eq!(date_time("2018-06-25T09:05:07").unwrap(), a);
        assert_eq!(date_time("25062018 090507").unwrap(), a);
        for bad in [
            "2018-02-30 10:00:00",
            "25/06/2018 09:05",
            "2018-06-25 09:05",
            "2018-06-25 09:05:07.123",
            "",
            "yesterday",
            "2018-06-25 25:00:00",
            "３０062018 090507",
        ] {
            assert!(date_time(bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn offsets_and_utc() {
        assert_eq!(utc_offset("+01:00"), Ok(60));
        assert_eq!(utc_offset("-03:30"), Ok(-210));
        assert_eq!(utc_offset("Z"), Ok(0));
        assert!(utc_offset("1").is_err() && utc_offset("+25:00").is_err());
        let a = date_time("1970-01-01 01:00:00").unwrap();
        assert_eq!(to_utc_ms(&a, 60), 0);
    }

    #[test]
    fn values_in_any_case_and_damaged_ones() {
        assert_eq!(limb(Some("LEFT")), Ok(Limb::Left));
        assert_eq!(methodology(Some(" Passive ")), Ok(Methodology::Passive));
        assert!(limb(Some("both")).is_err() && limb(None).is_err());
        assert_eq!(flag("discarded", Some("1"), false), Ok(true));
        assert_eq!(flag("discarded", None, false), Ok(false));
        assert!(flag("discarded", Some("yes"), false).is_err());
        assert_eq!(
            maximum(Measure::Flexion, "max_flexion", Some("62.5")),
            Ok(Some(62.5))
        );
        assert_eq!(maximum(Measure::Flexion, "max_flexion", None), Ok(None));
        assert!(maximum(Measure::Flexion, "max_flexion", Some("abc")).is_err());
        assert!(maximum(Measure::Flexion, "max_flexion", Some("400")).is_err());
        assert!(patient_id(Some("../x")).is_err() && patient_id(Some("P\u{202E}1")).is_err());
        assert_eq!(patient_id(Some("P-12")), Ok("P-12".into()));
    }

    #[test]
    fn log_file_names() {
        let (p, at) = log_file_name("P 12 25062018 090507").unwrap();
        assert_eq!(p, "P 12");
        assert_eq!(wall_clock_text(&at), "2018-06-25 09:05:07");
        assert!(log_file_name("P12 25062018 090507.txt").is_ok());
        assert!(log_file_name("notes.txt").is_err());
        assert!(log_file_name("P12 31022018 090507").is_err());
    }
}
