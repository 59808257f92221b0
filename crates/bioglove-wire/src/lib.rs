//! # bioglove-wire
//!
//! The JSON bodies of BioGlove's REST API under [`API_PREFIX`], in one small crate that the
//! server and the browser client (WASM) both compile, so the two cannot disagree about a field.
//! It also holds the rules an upload must pass ([`EvaluationUpload::validate`]): the client checks
//! before it sends, the server checks again before it stores; and the quality marks in a
//! clinician's words ([`marks`]), so the evaluation page shows them as the detail page will.
//!
//! Field names follow the thesis app's upload (SPEC §6). Every request type refuses unknown
//! fields, so a misspelt field is an error and not a silently missing value. New fields are
//! added as optional ones, so older clients keep working.
#![deny(missing_docs)]

pub mod bridge;
pub mod dbs;
pub mod marks;
pub mod problem;
pub mod quality;
pub mod text;
mod upload;

pub use bioglove_core::session::Methodology;
pub use bioglove_core::{Limb, Placement};
pub use problem::{FieldError, Problem, ProblemKind};
pub use quality::Quality;
pub use upload::{
    DEGREES_MAX, EvaluationUpload, MAX_ALGORITHM_LEN, MAX_CLIENT_VERSION_LEN, MAX_NOTES_CHARS,
    MAX_PATIENT_ID_BYTES, PERCENT_MAX,
};

use bioglove_core::session::{Movement, Targets};
use serde::{Deserialize, Serialize};

/// Where the API lives.
pub const API_PREFIX: &str = "/api/v1";

/// The largest raw log the server takes, uncompressed: a 6-hour surgery at the glove's 44
/// frames/s with about 150 bytes per record (a version-1 record with its receive time and angles
/// is about 130 bytes; the thesis's own lines about 75).
pub const MAX_RAW_LOG_BYTES: u64 = 6 * 3600 * 44 * 150;

/// `POST /api/v1/sessions`: sign in for a token.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct SignInRequest {
    /// Sign-in name.
    pub username: String,
    /// Password.
    pub password: String,
}

/// The answer to a successful sign-in.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SignInResponse {
    /// Bearer token for `Authorization: Bearer …`. Shown once; the server keeps only its hash.
    pub token: String,
    /// When the token stops working, RFC 3339 (UTC).
    pub expires_at: String,
}

/// An evaluation as the server holds it: what was uploaded, plus who uploaded it and when.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Evaluation {
    /// The uploaded fields, as sent.
    #[serde(flatten)]
    pub upload: EvaluationUpload,
    /// Sign-in name of the clinician who uploaded it.
    pub uploaded_by: String,
    /// The clinician's full name.
    pub clinician: String,
    /// The clinician's institution at the time of the upload.
    pub institution: String,
    /// When the server stored it, RFC 3339 (UTC).
    pub uploaded_at: String,
    /// Set aside by its clinician or an administrator (kept, shown greyed to administrators).
    pub discarded: bool,
    /// The raw log, when one has been uploaded.
    pub raw_log: Option<RawLogInfo>,
    /// The maxima this record does not have (`max_…` names), which read 0 in the fields above:
    /// evaluations that did not come through this API (e.g. imported ones) may lack some. Empty,
    /// and then left out, for every upload.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub unmeasured: Vec<String>,
}

/// What the server holds of an evaluation's raw log.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct RawLogInfo {
    /// Size of the log, uncompressed, in bytes.
    pub bytes: u64,
    /// SHA-256 of the uncompressed log, lowercase hex.
    pub sha256: String,
    /// The thesis's file name for it, `patientID ddmmyyyy hhmmss`.
    pub file_name: String,
}

/// One page of `GET /api/v1/evaluations`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct EvaluationList {
    /// The evaluations of this page, newest first.
    pub items: Vec<Evaluation>,
    /// This page's number, from 1.
    pub page: u32,
    /// Evaluations per page.
    pub page_size: u32,
    /// Evaluations matching the filter, on all pages.
    pub total: u64,
}

/// `GET`/`PUT /api/v1/preferences`: the signed-in user's target per movement, degrees (the
/// "% of target" of the evaluation page; SPEC §4 defaults).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct Preferences {
    /// Target per movement.
    pub targets: MovementTargets,
}

/// A target angle per movement, degrees, each in (0, 180].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct MovementTargets {
    /// Flexion, default 80°.
    pub flexion: f64,
    /// Extension, default 70°.
    pub extension: f64,
    /// Pronation, default 85°.
    pub pronation: f64,
    /// Supination, default 85°.
    pub supination: f64,
    /// Radial deviation, default 20°.
    pub radial_deviation: f64,
    /// Ulnar deviation, default 30°.
    pub ulnar_deviation: f64,
}

impl Default for Preferences {
    fn default() -> Self {
        Preferences {
            targets: Targets::default().into(),
        }
    }
}

impl From<Targets> for MovementTargets {
    fn from(t: Targets) -> Self {
        MovementTargets {
            flexion: t.flexion_deg,
            extension: t.extension_deg,
            pronation: t.pronation_deg,
            supination: t.supination_deg,
            radial_deviation: t.radial_deg,
            ulnar_deviation: t.ulnar_deg,
        }
    }
}

impl From<MovementTargets> for Targets {
    fn from(t: MovementTargets) -> Self {
        Targets {
            flexion_deg: t.flexion,
            extension_deg: t.extension,
            pronation_deg: t.pronation,
            supination_deg: t.supination,
            radial_deg: t.radial_deviation,
            ulnar_deg: t.ulnar_deviation,
        }
    }
}

impl Preferences {
    /// Every target a finite number of degrees in (0, 180]; the errors name the fields.
    pub fn validate(&self) -> Result<(), Vec<FieldError>> {
        let targets = Targets::from(self.targets);
        let errors: Vec<FieldError> = Movement::ALL
            .into_iter()
            .filter(|&m| {
                let t = targets.of(m);
                !(t.is_finite() && t > 0.0 && t <= DEGREES_MAX)
            })
            .map(|m| {
                FieldError::new(
                    format!("targets.{}", movement_field(m)),
                    format!("must be more than 0 and at most {DEGREES_MAX} degrees"),
                )
            })
            .collect();
        if errors.is_empty() {
            Ok(())
        } else {
            Err(errors)
        }
    }
}

/// The JSON name of a movement in [`MovementTargets`].
pub fn movement_field(m: Movement) -> &'static str {
    match m {
        Movement::Flexion => "flexion",
        Movement::Extension => "extension",
        Movement::Pronation => "pronation",
        Movement::Supination => "supination",
        Movement::RadialDeviation => "radial_deviation",
        Movement::UlnarDeviation => "ulnar_deviation",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_preferences_are_the_spec_targets_and_valid() {
        let p = Preferences::default();
        assert_eq!(p.targets.flexion, 80.0);
        assert_eq!(p.targets.ulnar_deviation, 30.0);
        assert_eq!(p.validate(), Ok(()));
    }

    #[test]
    fn preferences_name_the_bad_target() {
        let mut p = Preferences::default();
        p.targets.pronation = 0.0;
        p.targets.ulnar_deviation = f64::INFINITY;
        let fields: Vec<String> = p
            .validate()
            .unwrap_err()
            .into_iter()
            .map(|e| e.field)
            .collect();
        assert_eq!(fields, ["targets.pronation", "targets.ulnar_deviation"]);
    }

    #[test]
    fn preferences_refuse_unknown_fields() {
        let json = r#"{"targets":{"flexion":80,"extension":70,"pronation":85,"supination":85,
            "radial_deviation":20,"ulnar_deviation":30,"rigidity":50}}"#;
        let err = serde_json::from_str::<Preferences>(json).unwrap_err();
        assert!(
            err.to_string().contains("unknown field `rigidity`"),
            "{err}"
        );
    }
}
