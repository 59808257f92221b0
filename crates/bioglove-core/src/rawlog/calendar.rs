//! The small calendar the log needs (Unix time <-> civil date, UTC), kept here so the core stays
//! free of a date-time dependency.

use serde::{Deserialize, Serialize};

/// A calendar date and time (no time zone: the caller decides which clock it shows), years
/// 0–9999.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct LogDateTime {
    year: u16,
    month: u8,
    day: u8,
    hour: u8,
    minute: u8,
    second: u8,
}

impl LogDateTime {
    /// A valid date and time, or `None` (month 1–12, day within the month, 24-hour clock, no
    /// leap seconds, year 0–9999).
    pub fn new(year: u16, month: u8, day: u8, hour: u8, minute: u8, second: u8) -> Option<Self> {
        let valid = year <= 9999
            && (1..=12).contains(&month)
            && day >= 1
            && day <= days_in_month(year, month)
            && hour < 24
            && minute < 60
            && second < 60;
        valid.then_some(LogDateTime {
            year,
            month,
            day,
            hour,
            minute,
            second,
        })
    }

    /// The UTC date and time of a Unix time in seconds, or `None` outside years 0–9999.
    pub fn from_unix_s(unix_s: i64) -> Option<Self> {
        let days = unix_s.div_euclid(86_400);
        let secs = unix_s.rem_euclid(86_400);
        let (year, month, day) = civil_from_days(days)?;
        LogDateTime::new(
            year,
            month,
            day,
            (secs / 3600) as u8,
            (secs / 60 % 60) as u8,
            (secs % 60) as u8,
        )
    }

    /// The Unix time in seconds of this date and time read as UTC.
    pub fn to_unix_s(&self) -> i64 {
        days_from_civil(self.year, self.month, self.day) * 86_400
            + i64::from(self.hour) * 3600
            + i64::from(self.minute) * 60
            + i64::from(self.second)
    }

    /// `YYYY-MM-DDTHH:MM:SSZ` (for [`super::keys::STARTED_UTC`]; meaningful when this is UTC).
    pub fn to_rfc3339(&self) -> String {
        format!(
            "{:04}-{:02}-{:02}T{:02}:{:02}:{:02}Z",
            self.year, self.month, self.day, self.hour, self.minute, self.second
        )
    }

    /// Year.
    pub fn year(&self) -> u16 {
        self.year
    }
    /// Month, 1–12.
    pub fn month(&self) -> u8 {
        self.month
    }
    /// Day of the month, from 1.
    pub fn day(&self) -> u8 {
        self.day
    }
    /// Hour, 0–23.
    pub fn hour(&self) -> u8 {
        self.hour
    }
    /// Minute, 0–59.
    pub fn minute(&self) -> u8 {
        self.minute
    }
    /// Second, 0–59.
    pub fn second(&self) -> u8 {
        self.second
    }
}

fn is_leap(year: u16) -> bool {
    (year.is_multiple_of(4) && !year.is_multiple_of(100)) || year.is_multiple_of(400)
}

fn days_in_month(year: u16, month: u8) -> u8 {
    match month {
        2 if is_leap(year) => 29,
        2 => 28,
        4 | 6 | 9 | 11 => 30,
        _ => 31,
    }
}

/// Days since 1970-01-01 of a proleptic Gregorian date (H. Hinnant's `days_from_civil`).
fn days_from_civil(year: u16, month: u8, day: u8) -> i64 {
    let y = i64::from(year) - i64::from(month <= 2);
    let era = y.div_euclid(400);
    let yoe = y.rem_euclid(400);
    let m = i64::from(month);
    let doy = (153 * (if m > 2 { m - 3 } else { m + 9 }) + 2) / 5 + i64::from(day) - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// The date of a day count since 1970-01-01 (inverse of [`days_from_civil`]), if its year is
/// within 0–9999.
fn civil_from_days(days: i64) -> Option<(u16, u8, u8)> {
    // Beyond ±4 million days the year leaves 0–9999 anyway; bail out before any overflow.
    if !(-800_000..=3_000_000).contains(&days) {
        return None;
    }
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = (doy - (153 * mp + 2) / 5 + 1) as u8;
    let month = if mp < 10 { mp + 3 } else { mp - 9 } as u8;
    let year = yoe + era * 400 + i64::from(month <= 2);
    u16::try_from(year)
        .ok()
        .filter(|y| *y <= 9999)
        .map(|y| (y, month, day))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates_convert_both_ways() {
        let epoch = LogDateTime::from_unix_s(0).unwrap();
        assert_eq!(epoch.to_rfc3339(), "1970-01-01T00:00:00Z");
        let leap = LogDateTime::from_unix_s(951_825_599).unwrap();
        assert_eq!(leap.to_rfc3339(), "2000-02-29T11:59:59Z");
        assert_eq!(leap.to_unix_s(), 951_825_599);
        let before = LogDateTime::from_unix_s(-1).unwrap();
        assert_eq!(before.to_rfc3339(), "1969-12-31T23:59:59Z");
        assert_eq!(LogDateTime::from_unix_s(i64::MAX), None);
        assert_eq!(LogDateTime::from_unix_s(i64::MIN), None);
        assert_eq!(LogDateTime::new(2019, 2, 29, 0, 0, 0), None);
        assert!(LogDateTime::new(2020, 2, 29, 23, 59, 59).is_some());
    }
}
