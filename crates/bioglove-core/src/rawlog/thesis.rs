//! The thesis app's own format: its line format and its file name.

use super::{LogDateTime, RawLogRecord, write::write_angles};
use crate::protocol::encode_sample;

/// Why the thesis export failed. Nothing is appended when it does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ExportError {
    /// The thesis's lines always carry the angles; this record (0-based index) has none.
    #[error("record {record} has no angles, which the thesis format requires")]
    MissingAngles {
        /// Index of the record.
        record: usize,
    },
}

/// Append `records` in the thesis's line format (see [`super::RawLog::export_thesis`]).
pub fn export_thesis(records: &[RawLogRecord], out: &mut Vec<u8>) -> Result<(), ExportError> {
    if let Some(record) = records.iter().position(|r| r.angles_deg.is_none()) {
        return Err(ExportError::MissingAngles { record });
    }
    for r in records {
        encode_sample(&r.sample, out);
        if let Some(a) = &r.angles_deg {
            write_angles(a, out);
        }
        out.push(b'\n');
    }
    Ok(())
}

/// Why a thesis file name could not be made.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FileNameError {
    /// The patient ID is empty or only spaces.
    #[error("patient ID is empty")]
    Empty,
    /// The patient ID is longer than 64 bytes.
    #[error("patient ID is longer than 64 bytes")]
    TooLong,
    /// The patient ID contains a character that is unsafe in a file name.
    #[error("patient ID contains {0:?}, which cannot be part of a file name")]
    Forbidden(char),
}

/// The thesis's raw-log file name, `patientID ddmmyyyy hhmmss`, for a recording started at `at`.
///
/// The patient ID is refused (not silently altered) when it could not be a file name: path
/// separators, characters Windows forbids, control characters, a leading `.`.
///
/// ```
/// use bioglove_core::rawlog::{thesis_file_name, LogDateTime};
/// let at = LogDateTime::new(2018, 6, 25, 9, 5, 7).unwrap();
/// assert_eq!(thesis_file_name("P12", &at).unwrap(), "P12 25062018 090507");
/// assert!(thesis_file_name("../etc", &at).is_err());
/// ```
pub fn thesis_file_name(patient_id: &str, at: &LogDateTime) -> Result<String, FileNameError> {
    if patient_id.trim().is_empty() {
        return Err(FileNameError::Empty);
    }
    if patient_id.len() > 64 {
        return Err(FileNameError::TooLong);
    }
    if patient_id.starts_with('.') {
        return Err(FileNameError::Forbidden('.'));
    }
    if let Some(c) = patient_id.chars().find(|&c| {
        c.is_control() || matches!(c, '/' | '\\' | ':' | '*' | '?' | '"' | '<' | '>' | '|')
    }) {
        return Err(FileNameError::Forbidden(c));
    }
    Ok(format!(
        "{patient_id} {:02}{:02}{:04} {:02}{:02}{:02}",
        at.day(),
        at.month(),
        at.year(),
        at.hour(),
        at.minute(),
        at.second()
    ))
}
