//! The filter of the evaluation tables, as the query string (or the htmx form) sends it.

use crate::db::evaluations::{EvaluationFilter, Status};
use crate::domain::{ByMeasure, Limb, Measure, Methodology};
use crate::web::{forms, views};
use serde::{Deserialize, Deserializer};
use std::ops::{Deref, DerefMut};

/// The query string of the evaluation tables: every field as text, parsed leniently (a bad value
/// is ignored with a notice, never an error page).
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(default)]
pub struct FilterQuery {
    pub patient: String,
    pub from: String,
    pub to: String,
    pub limb: String,
    pub methodology: String,
    /// The `min_*` fields, one per measure.
    #[serde(flatten)]
    pub min: MinTexts,
    pub user: String,
    pub institution: String,
    pub status: String,
    pub raw: String,
    pub tz: String,
    /// The browser's UTC offset on the `from` date (it differs from `tz` across a change of
    /// daylight saving time).
    pub tz_from: String,
    /// The browser's UTC offset on the `to` date.
    pub tz_to: String,
    pub page: String,
}

/// The minimum filters as sent, keyed by [`Measure::min_param`] (`min_flexion=50`).
#[derive(Clone, Debug, Default)]
pub struct MinTexts(ByMeasure<String>);

impl Deref for MinTexts {
    type Target = ByMeasure<String>;
    fn deref(&self) -> &Self::Target {
        &self.0
    }
}

impl DerefMut for MinTexts {
    fn deref_mut(&mut self) -> &mut Self::Target {
        &mut self.0
    }
}

impl<'de> Deserialize<'de> for MinTexts {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        ByMeasure::deserialize_keyed(d, Measure::min_param).map(MinTexts)
    }
}

/// A limb or methodology filter: empty is no filter, an unknown name is ignored with `note`.
fn named<T: std::str::FromStr>(text: &str, note: &str, notes: &mut Vec<String>) -> Option<T> {
    if text.is_empty() {
        return None;
    }
    let v = text.parse().ok();
    if v.is_none() {
        notes.push(note.to_owned());
    }
    v
}

impl FilterQuery {
    /// The filter, the requested page and notices about ignored values.
    pub fn parse(&self, admin: bool) -> (EvaluationFilter, i64, Vec<String>) {
        let mut notes = Vec::new();
        let text = |s: &str, what: &str, notes: &mut Vec<String>| {
            let t = s.trim();
            if t.chars().count() > 100 {
                notes.push(format!("The {what} filter is too long and was ignored."));
                None
            } else if t.is_empty() {
                None
            } else {
                Some(t.to_owned())
            }
        };
        let offset = |s: &str| s.trim().parse::<i64>().ok().filter(|v| v.abs() <= 16 * 60);
        let tz = offset(&self.tz).unwrap_or(0);
        let date = |s: &str, tz_of_date: &str, what: &str, notes: &mut Vec<String>| {
            if s.trim().is_empty() {
                return None;
            }
            let v = views::local_midnight_ms(s, offset(tz_of_date).unwrap_or(tz));
            if v.is_none() {
                notes.push(format!(
                    "The {what} date must look like 2026-01-31; it was ignored."
                ));
            }
            v
        };
        let mut f = EvaluationFilter {
            patient: text(&self.patient, "patient", &mut notes),
            from_ms: date(&self.from, &self.tz_from, "from", &mut notes),
            // The end of the `to` day is the midnight after it, in the offset of that day.
            to_ms: date(&self.to, &self.tz_to, "to", &mut notes).map(|t| t + 86_400_000),
            user: text(&self.user, "clinician", &mut notes),
            institution: if admin {
                text(&self.institution, "institution", &mut notes)
            } else {
                None
            },
            with_raw_log: self.raw == "1",
            ..Default::default()
        };
        f.limb = named::<Limb>(
            &self.limb,
            "Limb must be left or right; the filter was ignored.",
            &mut notes,
        );
        f.methodology = named::<Methodology>(
            &self.methodology,
            "Methodology must be active or passive; the filter was ignored.",
            &mut notes,
        );
        for (m, raw) in self.min.iter() {
            let t = raw.trim();
            if t.is_empty() {
                continue;
            }
            match t.replace(',', ".").parse::<f64>() {
                Ok(v) if v.is_finite() && v.abs() <= 360.0 => f.min[m] = Some(v),
                _ => notes.push(format!(
                    "Minimum {} must be a number; it was ignored.",
                    m.label().to_lowercase()
                )),
            }
        }
        f.status = if admin {
            match self.status.as_str() {
                "valid" => Status::Valid,
                "discarded" => Status::Discarded,
                _ => Status::All,
            }
        } else {
            Status::Valid
        };
        (f, forms::page_number(&self.page), notes)
    }

    /// The query string without the page (for paging links).
    pub fn to_query(&self) -> String {
        let mut pairs: Vec<(&str, &str)> = vec![
            ("patient", &self.patient),
            ("from", &self.from),
            ("to", &self.to),
            ("limb", &self.limb),
            ("methodology", &self.methodology),
        ];
        pairs.extend(self.min.iter().map(|(m, v)| (m.min_param(), v.as_str())));
        pairs.extend([
            ("user", self.user.as_str()),
            ("institution", &self.institution),
            ("status", &self.status),
            ("raw", &self.raw),
            ("tz", &self.tz),
            ("tz_from", &self.tz_from),
            ("tz_to", &self.tz_to),
        ]);
        let mut s = form_urlencoded::Serializer::new(String::new());
        for (k, v) in pairs {
            if !v.is_empty() {
                s.append_pair(k, v);
            }
        }
        s.finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_filter_values_are_ignored_with_a_notice() {
        let mut q = FilterQuery {
            limb: "both".into(),
            from: "2026-02-30".into(),
            page: "-3".into(),
            ..Default::default()
        };
        q.min[Measure::Flexion] = "abc".into();
        q.min[Measure::Extension] = "12,5".into();
        let (f, page, notes) = q.parse(false);
        assert_eq!(f.min[Measure::Flexion], None);
        assert_eq!(f.min[Measure::Extension], Some(12.5));
        assert_eq!(f.limb, None);
        assert_eq!(f.from_ms, None);
        assert_eq!(page, 1);
        assert_eq!(notes.len(), 3);
        assert_eq!(f.status, Status::Valid);
    }

    #[test]
    fn each_date_uses_the_offset_of_its_own_day() {
        // Lisbon: UTC+1 in summer (offset -60), UTC in winter (0); the page is used in winter.
        let q = FilterQuery {
            from: "2026-07-01".into(),
            to: "2026-07-01".into(),
            tz: "0".into(),
            tz_from: "-60".into(),
            tz_to: "-60".into(),
            ..Default::default()
        };
        let (f, _, notes) = q.parse(false);
        assert!(notes.is_empty());
        let midnight_utc = views::local_midnight_ms("2026-07-01", 0).unwrap();
        assert_eq!(f.from_ms, Some(midnight_utc - 3_600_000));
        assert_eq!(f.to_ms, Some(midnight_utc - 3_600_000 + 86_400_000));
        // Without the per-day offsets (no script), the page's offset is used; garbage is ignored.
        let q = FilterQuery {
            from: "2026-07-01".into(),
            tz: "0".into(),
            tz_from: "lots".into(),
            ..Default::default()
        };
        assert_eq!(q.parse(false).0.from_ms, Some(midnight_utc));
    }

    fn read(query: &str) -> Result<FilterQuery, impl std::fmt::Debug> {
        let uri: axum::http::Uri = format!("/evaluations?{query}").parse().unwrap();
        axum::extract::Query::try_from_uri(&uri).map(|q| q.0)
    }

    #[test]
    fn the_query_string_reads_and_writes_the_same_names() {
        let url = "patient=P%201&limb=left&min_flexion=50&min_radial=10&min_rigidity=35&status=valid&page=2&csrf=x";
        let q = read(url).unwrap();
        assert_eq!(q.min[Measure::Flexion], "50");
        assert_eq!(q.min[Measure::RadialDeviation], "10");
        assert_eq!(q.min[Measure::RigidityImprovement], "35");
        assert_eq!(q.page, "2");
        let (f, _, notes) = q.parse(true);
        assert!(notes.is_empty());
        assert_eq!(f.limb, Some(Limb::Left));
        assert_eq!(f.min[Measure::RadialDeviation], Some(10.0));
        assert_eq!(
            q.to_query(),
            "patient=P+1&limb=left&min_flexion=50&min_radial=10&min_rigidity=35&status=valid"
        );
        // Every field is sent once, the minimums too.
        assert!(read("patient=a&patient=b").is_err());
        assert!(read("min_ulnar=1&min_ulnar=2").is_err());
    }
}
