//! Writing a log record by record, refusing what the parser would not read back.

use std::io::Write as _;

use super::{FORMAT_VERSION, MAGIC, ParseLimits, RawLogHeader, RawLogRecord, RollPitchYaw};
use crate::protocol::{MAX_FRAME_LEN, encode_sample};

/// Why the writer refused a record. Nothing is written when it does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum WriteError {
    /// The receive time is NaN or infinite.
    #[error("receive time is not finite")]
    BadTime,
    /// The receive time is earlier than the previous record's.
    #[error("receive time went back")]
    TimeWentBack,
    /// A sensor value or angle is NaN or infinite.
    #[error("a value is not finite")]
    NonFinite,
    /// The frame exceeds the wire's length cap. Kept as a safeguard: the encoder writes large
    /// magnitudes in exponent form, so no finite value causes it.
    #[error("frame longer than the wire's cap")]
    FrameTooLong,
    /// The line exceeds the parser's default line cap. Kept as a safeguard: even the largest
    /// finite time with the longest frame and angles stays under it.
    #[error("line longer than the parser's default cap")]
    LineTooLong,
    /// A mark's name is not 1–32 characters of `a-z`, `0-9`, `_`.
    #[error("mark name must be 1-32 characters of a-z, 0-9 and _")]
    BadMarkName,
}

/// Writes a log record by record into a byte buffer (sans-IO: the caller stores or sends the
/// bytes). It refuses records the parser would reject, so what it writes always reads back.
#[derive(Debug, Clone)]
pub struct RawLogWriter {
    last_t_s: Option<f64>,
}

impl RawLogWriter {
    /// Start a log: appends the version line and the metadata to `out`.
    pub fn new(header: &RawLogHeader, out: &mut Vec<u8>) -> Self {
        let _ = writeln!(out, "{MAGIC} {FORMAT_VERSION}");
        for (k, v) in header.iter() {
            let _ = writeln!(out, "@{k}={v}");
        }
        RawLogWriter { last_t_s: None }
    }

    /// Append a mark line: `name` done at receive time `t_s` (see [`super::RawLogMark`]).
    pub fn mark(&mut self, t_s: f64, name: &str, out: &mut Vec<u8>) -> Result<(), WriteError> {
        if !t_s.is_finite() {
            return Err(WriteError::BadTime);
        }
        if self.last_t_s.is_some_and(|last| t_s < last) {
            return Err(WriteError::TimeWentBack);
        }
        if !super::is_mark_name(name) {
            return Err(WriteError::BadMarkName);
        }
        let _ = writeln!(out, "{t_s:.6} !{name}");
        self.last_t_s = Some(t_s);
        Ok(())
    }

    /// Append one record line.
    pub fn record(&mut self, record: &RawLogRecord, out: &mut Vec<u8>) -> Result<(), WriteError> {
        let s = &record.sample;
        if !s.t_s.is_finite() {
            return Err(WriteError::BadTime);
        }
        if self.last_t_s.is_some_and(|last| s.t_s < last) {
            return Err(WriteError::TimeWentBack);
        }
        let finite = |v: &nalgebra::Vector3<f64>| v.iter().all(|x| x.is_finite());
        let angles_finite = record
            .angles_deg
            .is_none_or(|a| a.as_array().iter().all(|x| x.is_finite()));
        if !(finite(&s.accel_g) && finite(&s.gyro_dps) && finite(&s.mag_mg) && angles_finite) {
            return Err(WriteError::NonFinite);
        }
        let rollback = out.len();
        let _ = write!(out, "{:.6} ", s.t_s);
        let frame_start = out.len();
        encode_sample(s, out);
        if out.len() - frame_start > MAX_FRAME_LEN {
            out.truncate(rollback);
            return Err(WriteError::FrameTooLong);
        }
        if let Some(a) = &record.angles_deg {
            write_angles(a, out);
        }
        if out.len() - rollback > ParseLimits::DEFAULT.max_line_len {
            out.truncate(rollback);
            return Err(WriteError::LineTooLong);
        }
        out.push(b'\n');
        self.last_t_s = Some(s.t_s);
        Ok(())
    }
}

pub(super) fn write_angles(a: &RollPitchYaw, out: &mut Vec<u8>) {
    for (i, x) in a.as_array().into_iter().enumerate() {
        if i > 0 {
            out.push(b';');
        }
        crate::protocol::write_number(x, 4, out);
    }
    out.push(b'#');
}
