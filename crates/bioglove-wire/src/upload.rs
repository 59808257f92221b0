//! `POST /api/v1/evaluations`: a finished evaluation as the client sends it, and its rules.

use bioglove_core::rawlog::{LogDateTime, thesis_file_name};
use bioglove_core::session::Methodology;
use bioglove_core::{Limb, Placement};
use serde::{Deserialize, Serialize};
use time::OffsetDateTime;
use time::format_description::well_known::Rfc3339;

use crate::problem::FieldError;
use crate::text::first_hidden;

/// The largest angle a maximum can be, degrees.
pub const DEGREES_MAX: f64 = 180.0;
/// The largest rigidity improvement, percent.
pub const PERCENT_MAX: f64 = 100.0;
/// Longest patient ID, bytes (it also names the raw-log file).
pub const MAX_PATIENT_ID_BYTES: usize = 64;
/// Longest notes, characters.
pub const MAX_NOTES_CHARS: usize = 4000;
/// Longest `algorithm`, bytes.
pub const MAX_ALGORITHM_LEN: usize = 64;
/// Longest `client_version`, bytes.
pub const MAX_CLIENT_VERSION_LEN: usize = 64;

/// A finished evaluation, as uploaded (SPEC §6 field names).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct EvaluationUpload {
    /// The client's own identifier of this evaluation (a UUID): uploads are idempotent on it.
    pub uuid: String,
    /// Pseudonymous patient code; it also names the raw-log file, so it must be usable in one.
    pub patient_id: String,
    /// When the evaluation started, RFC 3339 with an offset (`2026-12-16T10:20:30+01:00`).
    pub date_time: String,
    /// Degrees, 0–180.
    pub max_flexion: f64,
    /// Degrees, 0–180.
    pub max_extension: f64,
    /// Degrees, 0–180.
    pub max_pronation: f64,
    /// Degrees, 0–180.
    pub max_supination: f64,
    /// Degrees, 0–180.
    pub max_radial_deviation: f64,
    /// Degrees, 0–180.
    pub max_ulnar_deviation: f64,
    /// Percent, 0–100.
    pub max_rigidity_improvement: f64,
    /// `left` or `right`.
    #[cfg_attr(feature = "openapi", schema(value_type = String, pattern = "^(left|right)$"))]
    pub limb: Limb,
    /// Where the hand IMU sat: `top` (back of the hand) or `palm`.
    #[cfg_attr(feature = "openapi", schema(value_type = String, pattern = "^(top|palm)$"))]
    pub sensor_position: Placement,
    /// `active` (unaided) or `passive` (moved by the clinician).
    #[cfg_attr(feature = "openapi", schema(value_type = String, pattern = "^(active|passive)$"))]
    pub methodology: Methodology,
    /// Free text, at most 4000 characters.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub notes: Option<String>,
    /// Which filter and angle method produced the numbers, e.g. `madgwick:0.106/anatomical`.
    pub algorithm: String,
    /// The uploading client and its version, e.g. `bioglove-web/0.1.0`.
    pub client_version: String,
    /// A rigidity trial of a deep brain stimulation session: the stimulation setting tried.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dbs: Option<crate::dbs::StimulationTrial>,
    /// The recording's quality marks (how far to trust the angles); left out by clients that
    /// do not compute them, and for evaluations recorded without them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quality: Option<crate::quality::Quality>,
}

impl EvaluationUpload {
    /// Checks every field against its rules; the errors name the fields, in field order.
    pub fn validate(&self) -> Result<(), Vec<FieldError>> {
        let mut errors = Vec::new();
        let mut check = |field: &str, problem: Option<String>| {
            if let Some(message) = problem {
                errors.push(FieldError::new(field, message));
            }
        };
        check("uuid", uuid_problem(&self.uuid));
        check("patient_id", patient_id_problem(&self.patient_id));
        check("date_time", self.recorded_at().err());
        for (field, value, max, unit) in [
            ("max_flexion", self.max_flexion, DEGREES_MAX, "degrees"),
            ("max_extension", self.max_extension, DEGREES_MAX, "degrees"),
            ("max_pronation", self.max_pronation, DEGREES_MAX, "degrees"),
            (
                "max_supination",
                self.max_supination,
                DEGREES_MAX,
                "degrees",
            ),
            (
                "max_radial_deviation",
                self.max_radial_deviation,
                DEGREES_MAX,
                "degrees",
            ),
            (
                "max_ulnar_deviation",
                self.max_ulnar_deviation,
                DEGREES_MAX,
                "degrees",
            ),
            (
                "max_rigidity_improvement",
                self.max_rigidity_improvement,
                PERCENT_MAX,
                "percent",
            ),
        ] {
            let ok = value.is_finite() && (0.0..=max).contains(&value);
            check(
                field,
                (!ok).then(|| format!("must be between 0 and {max} {unit}")),
            );
        }
        check("notes", self.notes.as_deref().and_then(notes_problem));
        check(
            "algorithm",
            token_problem(&self.algorithm, MAX_ALGORITHM_LEN),
        );
        check(
            "client_version",
            token_problem(&self.client_version, MAX_CLIENT_VERSION_LEN),
        );
        if let Some(d) = &self.dbs {
            errors.extend(d.problems("dbs", uuid_problem));
        }
        if let Some(q) = &self.quality {
            errors.extend(q.problems("quality"));
        }
        if errors.is_empty() {
            Ok(())
        } else {
            Err(errors)
        }
    }

    /// `date_time` as Unix milliseconds, or what is wrong with it.
    pub fn recorded_at(&self) -> Result<i64, String> {
        let t = OffsetDateTime::parse(&self.date_time, &Rfc3339).map_err(|_| {
            "must be a date and time in RFC 3339 with an offset, e.g. 2026-12-16T10:20:30+01:00"
                .to_owned()
        })?;
        Ok((t.unix_timestamp_nanos() / 1_000_000) as i64)
    }

    /// The 7 maxima in the record's order (flexion, extension, pronation, supination, radial
    /// and ulnar deviation, rigidity improvement).
    pub fn maxima(&self) -> [f64; 7] {
        [
            self.max_flexion,
            self.max_extension,
            self.max_pronation,
            self.max_supination,
            self.max_radial_deviation,
            self.max_ulnar_deviation,
            self.max_rigidity_improvement,
        ]
    }

    /// The thesis's raw-log file name for this evaluation (`patientID ddmmyyyy hhmmss`, UTC).
    pub fn raw_log_file_name(&self) -> Option<String> {
        let at = LogDateTime::from_unix_s(self.recorded_at().ok()?.div_euclid(1000))?;
        thesis_file_name(&self.patient_id, &at).ok()
    }
}

/// A UUID in its hyphenated hex form, any case.
fn uuid_problem(s: &str) -> Option<String> {
    let groups: Vec<&str> = s.split('-').collect();
    let shape = groups.iter().map(|g| g.len()).collect::<Vec<_>>() == [8, 4, 4, 4, 12];
    let hex = groups
        .iter()
        .all(|g| g.bytes().all(|b| b.is_ascii_hexdigit()));
    (!(shape && hex)).then(|| "must be a UUID (8-4-4-4-12 hexadecimal digits)".to_owned())
}

/// Rules for a patient ID: the raw log's file-name rules, a length cap and no hidden characters.
fn patient_id_problem(s: &str) -> Option<String> {
    if s.trim() != s {
        return Some("must not start or end with spaces".to_owned());
    }
    if let Some(c) = first_hidden(s) {
        return Some(format!(
            "must not contain the invisible character U+{:04X}",
            u32::from(c)
        ));
    }
    let any_time = LogDateTime::new(2000, 1, 1, 0, 0, 0)?;
    thesis_file_name(s, &any_time).err().map(|e| e.to_string())
}

/// Notes: a length cap; line breaks and tabs allowed, other hidden characters not.
fn notes_problem(s: &str) -> Option<String> {
    if s.chars().count() > MAX_NOTES_CHARS {
        return Some(format!("must be at most {MAX_NOTES_CHARS} characters"));
    }
    s.chars()
        .find(|&c| !matches!(c, '\n' | '\r' | '\t') && crate::text::is_hidden(c))
        .map(|c| {
            format!(
                "must not contain the invisible character U+{:04X}",
                u32::from(c)
            )
        })
}

/// `algorithm` and `client_version`: 1 to `max` printable ASCII characters without spaces.
fn token_problem(s: &str, max: usize) -> Option<String> {
    let ok = !s.is_empty() && s.len() <= max && s.bytes().all(|b| b.is_ascii_graphic());
    (!ok).then(|| format!("must be 1 to {max} printable ASCII characters without spaces"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn upload() -> EvaluationUpload {
        serde_json::from_str(
            r#"{"uuid":"0b6f2d4e-3c1a-4f5e-9a7b-1c2d3e4f5a6b","patient_id":"P-0042",
            "date_time":"2026-12-16T10:20:30+01:00","max_flexion":61.5,"max_extension":55,
            "max_pronation":80,"max_supination":82.25,"max_radial_deviation":18,
            "max_ulnar_deviation":29,"max_rigidity_improvement":0,"limb":"left",
            "sensor_position":"top","methodology":"active","notes":"first visit",
            "algorithm":"madgwick:0.106/anatomical","client_version":"bioglove-web/0.1.0"}"#,
        )
        .unwrap()
    }

    fn failing_fields(u: &EvaluationUpload) -> Vec<String> {
        u.validate()
            .err()
            .unwrap_or_default()
            .into_iter()
            .map(|e| e.field)
            .collect()
    }

    #[test]
    fn a_good_upload_passes_and_converts() {
        let u = upload();
        assert_eq!(u.validate(), Ok(()));
        // 10:20:30 at +01:00 is 09:20:30 UTC.
        assert_eq!(u.recorded_at(), Ok(1_797_412_830_000));
        assert_eq!(
            u.raw_log_file_name().as_deref(),
            Some("P-0042 16122026 092030")
        );
        assert_eq!(u.maxima()[3], 82.25);
        assert_eq!(u.limb, Limb::Left);
        assert_eq!(u.quality, None, "an older client's upload has no marks");
    }

    #[test]
    fn quality_marks_are_checked_with_the_upload() {
        let mut json = serde_json::to_value(upload()).unwrap();
        json["quality"] = serde_json::json!({
            "field_rejected_share": 0.2, "relative_heading_held_share": 0.1,
            "frames_dropped": 4, "frames_dropped_share": 0.002, "mounting_calibrated": true,
            "heading_held_share": 0.0, "angle_uncertainty_deg": 2.5
        });
        let mut u: EvaluationUpload = serde_json::from_value(json.clone()).unwrap();
        assert_eq!(u.validate(), Ok(()));
        assert_eq!(serde_json::to_value(&u).unwrap(), json, "round trip");
        u.max_flexion = 190.0;
        if let Some(q) = u.quality.as_mut() {
            q.field_rejected_share = 1.5;
        }
        assert_eq!(
            failing_fields(&u),
            ["max_flexion", "quality.field_rejected_share"]
        );
        json["quality"]["extra"] = serde_json::json!(1);
        assert!(serde_json::from_value::<EvaluationUpload>(json).is_err());
    }

    #[test]
    fn each_rule_names_its_field() {
        let mut u = upload();
        u.uuid = "0b6f2d4e3c1a4f5e9a7b1c2d3e4f5a6b".into();
        u.patient_id = "../etc".into();
        u.date_time = "2026-12-16 10:20:30".into();
        u.max_flexion = 180.5;
        u.max_extension = -0.1;
        u.max_pronation = f64::NAN;
        u.max_rigidity_improvement = 100.5;
        u.notes = Some("x".repeat(MAX_NOTES_CHARS + 1));
        u.algorithm = "madgwick 0.106".into();
        u.client_version = String::new();
        assert_eq!(
            failing_fields(&u),
            [
                "uuid",
                "patient_id",
                "date_time",
                "max_flexion",
                "max_extension",
                "max_pronation",
                "max_rigidity_improvement",
                "notes",
                "algorithm",
                "client_version"
            ]
        );
    }

    #[test]
    fn limits_are_inclusive() {
        let mut u = upload();
        u.max_flexion = 180.0;
        u.max_extension = 0.0;
        u.max_rigidity_improvement = 100.0;
        u.notes = Some("é".repeat(MAX_NOTES_CHARS));
        u.patient_id = "P".repeat(MAX_PATIENT_ID_BYTES);
        assert_eq!(u.validate(), Ok(()));
    }

    #[test]
    fn hidden_characters_are_refused_but_notes_keep_line_breaks() {
        let mut u = upload();
        u.patient_id = "P-00\u{202E}42".into();
        u.notes = Some("line one\nline two\ttabbed".into());
        assert_eq!(failing_fields(&u), ["patient_id"]);
        u.patient_id = "P-0042".into();
        u.notes = Some("zero\u{200B}width".into());
        assert_eq!(failing_fields(&u), ["notes"]);
        u.notes = Some("nul\0".into());
        assert_eq!(failing_fields(&u), ["notes"]);
    }

    #[test]
    fn json_types_and_unknown_fields_are_refused() {
        let good = serde_json::to_value(upload()).unwrap();
        let mut wrong_type = good.clone();
        wrong_type["max_flexion"] = "61.5".into();
        assert!(serde_json::from_value::<EvaluationUpload>(wrong_type).is_err());
        let mut bad_limb = good.clone();
        bad_limb["limb"] = "Left".into();
        assert!(serde_json::from_value::<EvaluationUpload>(bad_limb).is_err());
        let mut extra = good.clone();
        extra["user"] = "someone".into();
        let err = serde_json::from_value::<EvaluationUpload>(extra).unwrap_err();
        assert!(err.to_string().contains("unknown field `user`"), "{err}");
        let mut no_notes = good;
        no_notes.as_object_mut().unwrap().remove("notes");
        let u: EvaluationUpload = serde_json::from_value(no_notes).unwrap();
        assert_eq!(u.notes, None);
        assert_eq!(u.validate(), Ok(()));
    }
}
