//! What a finished session leaves: the evaluation record and its raw log.

use serde::{Deserialize, Serialize};

// The session's own imports and types (this is one module split across files).
#[allow(unused_imports)]
use super::*;

/// With or without help (thesis §3.5.3): how the movements were performed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Methodology {
    /// The patient moved unaided.
    Active,
    /// The clinician moved the patient's hand.
    Passive,
}

impl Methodology {
    /// The lowercase name used in files, URLs and the server's records (`active`, `passive`).
    pub const fn as_str(self) -> &'static str {
        match self {
            Methodology::Active => "active",
            Methodology::Passive => "passive",
        }
    }
}

impl core::str::FromStr for Methodology {
    type Err = UnknownName;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "active" => Ok(Methodology::Active),
            "passive" => Ok(Methodology::Passive),
            _ => Err(UnknownName {
                expected: "active or passive",
            }),
        }
    }
}

/// The finished evaluation, as stored and uploaded (SPEC §6). Field names are the server's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvaluationRecord {
    /// Patient identifier.
    pub patient_id: String,
    /// When the evaluation was set up, Unix time in milliseconds (UTC).
    pub date_time: i64,
    /// Degrees, ≥ 0.
    pub max_flexion: f64,
    /// Degrees, ≥ 0.
    pub max_extension: f64,
    /// Degrees, ≥ 0.
    pub max_pronation: f64,
    /// Degrees, ≥ 0.
    pub max_supination: f64,
    /// Degrees, ≥ 0.
    pub max_radial_deviation: f64,
    /// Degrees, ≥ 0.
    pub max_ulnar_deviation: f64,
    /// Percent: 0, or 35–80 (the score reports anything below 35 % as 0, see [`crate::rigidity`]).
    pub max_rigidity_improvement: f64,
    /// The limb evaluated.
    pub limb: Limb,
    /// Active or passive.
    pub methodology: Methodology,
    /// The client's identifier for this evaluation (makes uploads idempotent).
    pub client_uuid: String,
}

/// A finished evaluation: the record and its raw log.
#[derive(Debug, Clone, PartialEq)]
pub struct FinishedEvaluation {
    /// The record.
    pub record: EvaluationRecord,
    /// The raw log, format version 1 ([`crate::rawlog`]).
    pub raw_log: Vec<u8>,
    /// The thesis's file name for the raw log, `patientID ddmmyyyy hhmmss` (UTC).
    pub raw_log_file_name: String,
    /// How far the angles can be trusted ([`QualityMarks`]).
    pub quality: QualityMarks,
}

impl FinishedEvaluation {
    /// The raw log in the thesis's exact line format.
    ///
    /// The log is the session's own, so its size is not capped here (a long surgery can pass
    /// [`ParseLimits::DEFAULT`]'s 64 MiB), and it is converted record by record rather than
    /// parsed whole into memory first.
    pub fn export_thesis(&self) -> Result<Vec<u8>, SessionError> {
        let limits = ParseLimits {
            max_bytes: self.raw_log.len().max(ParseLimits::DEFAULT.max_bytes),
            ..ParseLimits::DEFAULT
        };
        let reader = RawLogReader::new(&self.raw_log, &limits).map_err(SessionError::RawLog)?;
        let mut out = Vec::with_capacity(self.raw_log.len());
        for (index, record) in reader.enumerate() {
            let record = record.map_err(SessionError::RawLog)?;
            rawlog::export_thesis(core::slice::from_ref(&record), &mut out)
                .map_err(|_| SessionError::Export(ExportError::MissingAngles { record: index }))?;
        }
        Ok(out)
    }
}
