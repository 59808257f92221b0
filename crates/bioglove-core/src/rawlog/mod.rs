//! The raw log of an evaluation: every frame received, with its receive time and the orientation
//! the client computed, in a versioned text format; its parser; and the export to the thesis's
//! file format.
//!
//! # Format, version 1
//!
//! UTF-8 text, one item per line, every line ending in `\n` (a `\r` before it is tolerated):
//!
//! ```text
//! bioglove-rawlog 1
//! @patient_id=P-0042
//! @started_utc=2026-12-14T03:52:48Z
//! 0.045000 *0.0100;-0.0200;0.9800;1.50;0.00;-2.25;210.50;-35.00;410.25#12.1000;-3.4000;95.0000#
//! 0.046000 +0.0000;0.0000;1.0000;0.00;0.00;0.00;100.00;200.00;300.00#
//! ```
//!
//! - Line 1 names the format and its version.
//! - Then any number of metadata lines `@key=value` ([`RawLogHeader`]; well-known keys in
//!   [`keys`]), at most [`MAX_META_ENTRIES`]. Keys are 1–32 characters `a-z`, `0-9`, `_`; values
//!   up to 256 bytes without control characters.
//! - Then one line per received frame: the receive time in seconds (the client's clock, 6
//!   decimals, never decreasing), a space, the frame exactly as [`crate::protocol::encode_frame`]
//!   writes it, and optionally the orientation the client estimated for it,
//!   `roll;pitch;yaw#` in degrees (4 decimals) — the same tail as the thesis's lines.
//! - Between records, optionally, a mark: the receive time, a space, `!` and a name of 1–32
//!   characters `a-z`, `0-9`, `_` ([`RawLogMark`], well-known names in [`marks`]), for what the
//!   user did at that time that a replay must do too (`12.345000 !mounting_calibration_start`).
//!   Logs without marks read as before; readers older than marks refuse logs that have them.
//!
//! The thesis's app wrote only `*ax;…;mz#roll;pitch;yaw#` (or `+…`) per line, in a file named
//! `patientID ddmmyyyy hhmmss`; [`RawLog::export_thesis`] and [`thesis_file_name`] produce
//! exactly that.
//!
//! # Reading
//!
//! [`RawLog::parse`] reads a whole log; [`RawLogReader`] yields its records one by one, so a
//! replay can keep the records before a damaged line. Both refuse input over
//! [`ParseLimits::max_bytes`] and lines over [`ParseLimits::max_line_len`], and report the first
//! problem as a [`RawLogError`] carrying its 1-based line number. A last line without its `\n` is
//! reported as [`RawLogError::Truncated`]: the writer always ends lines, so the file was cut off.
//!
//! ```
//! use bioglove_core::rawlog::{ParseLimits, RawLog, RawLogHeader, RawLogRecord, RawLogWriter, RollPitchYaw, keys};
//! use bioglove_core::{ImuId, ImuSample};
//! use nalgebra::Vector3;
//!
//! let mut header = RawLogHeader::new();
//! header.insert(keys::PATIENT_ID, "P-0042").unwrap();
//! let mut bytes = Vec::new();
//! let mut writer = RawLogWriter::new(&header, &mut bytes);
//! let sample = ImuSample {
//!     imu: ImuId::Hand,
//!     t_s: 0.045,
//!     accel_g: Vector3::new(0.0, 0.0, 1.0),
//!     gyro_dps: Vector3::zeros(),
//!     mag_mg: Vector3::new(200.0, 0.0, -400.0),
//! };
//! let angles = RollPitchYaw { roll_deg: 1.5, pitch_deg: -2.0, yaw_deg: 90.0 };
//! writer.record(&RawLogRecord { sample, angles_deg: Some(angles) }, &mut bytes).unwrap();
//!
//! let log = RawLog::parse(&bytes, &ParseLimits::DEFAULT).unwrap();
//! assert_eq!(log.header.get(keys::PATIENT_ID), Some("P-0042"));
//! let mut thesis = Vec::new();
//! log.export_thesis(&mut thesis).unwrap();
//! assert_eq!(
//!     thesis,
//!     b"*0.0000;0.0000;1.0000;0.00;0.00;0.00;200.00;0.00;-400.00#1.5000;-2.0000;90.0000#\n"
//! );
//! ```

use serde::{Deserialize, Serialize};

use crate::ImuSample;

mod calendar;
mod read;
mod thesis;
mod write;

pub use calendar::LogDateTime;
pub use read::{ParseLimits, RawLogError, RawLogReader};
pub use thesis::{ExportError, FileNameError, export_thesis, thesis_file_name};
pub use write::{RawLogWriter, WriteError};

/// The first word of line 1.
pub const MAGIC: &str = "bioglove-rawlog";

/// The format version this module writes and reads.
pub const FORMAT_VERSION: u32 = 1;

/// Well-known metadata keys. Others may be added freely.
pub mod keys {
    /// The patient identifier entered for the evaluation.
    pub const PATIENT_ID: &str = "patient_id";
    /// When the recording started, UTC, `YYYY-MM-DDTHH:MM:SSZ` (see
    /// [`super::LogDateTime::to_rfc3339`]).
    pub const STARTED_UTC: &str = "started_utc";
    /// `left` or `right`.
    pub const LIMB: &str = "limb";
    /// `top` or `palm`.
    pub const PLACEMENT: &str = "placement";
    /// Where the bytes came from: `ble`, `serial`, `sim`.
    pub const SOURCE: &str = "source";
    /// The program that wrote the log, with its version.
    pub const WRITER: &str = "writer";
}

/// Well-known mark names. A replay ignores the ones it does not know.
pub mod marks {
    /// The guided mounting calibration started ([`crate::wrist::mounting`]).
    pub const MOUNTING_CALIBRATION_START: &str = "mounting_calibration_start";
    /// The guided mounting calibration was cancelled.
    pub const MOUNTING_CALIBRATION_CANCEL: &str = "mounting_calibration_cancel";
    /// The glove's `cal` stored a new hard-iron bias for the hand IMU's magnetometer (`ACK2`).
    pub const MAGNETOMETER_CALIBRATED_HAND: &str = "magnetometer_calibrated_hand";
    /// The same for the forearm IMU's (`ACK3`).
    pub const MAGNETOMETER_CALIBRATED_ARM: &str = "magnetometer_calibrated_arm";
}

/// A mark between records: something done at receive time `t_s` that a replay repeats.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RawLogMark {
    /// When, in the records' receive time, seconds.
    pub t_s: f64,
    /// What (see [`marks`]).
    pub name: String,
    /// How many records come before it.
    pub before_record: usize,
}

/// Whether `name` can be a mark's name: 1–32 characters of `a-z`, `0-9`, `_`.
pub fn is_mark_name(name: &str) -> bool {
    is_key(name)
}

fn is_key(key: &str) -> bool {
    !key.is_empty()
        && key.len() <= MAX_KEY_LEN
        && key
            .bytes()
            .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_')
}

const MAX_KEY_LEN: usize = 32;
const MAX_VALUE_LEN: usize = 256;
/// The most metadata entries a header holds. Real logs carry about ten; the cap keeps a hostile
/// file of millions of short `@key=` lines from costing quadratic time (keys are checked for
/// duplicates) and many times its size in memory.
pub const MAX_META_ENTRIES: usize = 256;

/// Tait-Bryan angles (z-y-x) the client estimated for a frame, degrees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RollPitchYaw {
    /// Roll φ, degrees.
    pub roll_deg: f64,
    /// Pitch θ, degrees.
    pub pitch_deg: f64,
    /// Yaw ψ, degrees.
    pub yaw_deg: f64,
}

impl RollPitchYaw {
    fn as_array(&self) -> [f64; 3] {
        [self.roll_deg, self.pitch_deg, self.yaw_deg]
    }
}

/// One line of the log: a received frame and, if the client had it, its orientation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RawLogRecord {
    /// The frame, with its receive time in `t_s`.
    pub sample: ImuSample,
    /// The orientation estimated after this frame, if any.
    pub angles_deg: Option<RollPitchYaw>,
}

/// Why a metadata entry was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum MetaError {
    /// Empty key, longer than 32 characters, or not only `a-z`, `0-9`, `_`.
    #[error("metadata key must be 1-32 characters of a-z, 0-9 and _")]
    BadKey,
    /// Longer than 256 bytes or containing a control character (a line end, say).
    #[error("metadata value must be at most 256 bytes without control characters")]
    BadValue,
    /// The key is already set.
    #[error("metadata key already set")]
    Duplicate,
    /// The header already holds [`MAX_META_ENTRIES`] entries.
    #[error("too many metadata entries")]
    TooMany,
}

/// The metadata of a log: ordered `key=value` pairs, keys unique.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RawLogHeader {
    entries: Vec<(String, String)>,
}

impl RawLogHeader {
    /// No metadata.
    pub fn new() -> Self {
        RawLogHeader::default()
    }

    /// Add `key=value`, checking both so the header always writes and re-reads.
    pub fn insert(&mut self, key: &str, value: &str) -> Result<(), MetaError> {
        if !is_key(key) {
            return Err(MetaError::BadKey);
        }
        if value.len() > MAX_VALUE_LEN || value.chars().any(char::is_control) {
            return Err(MetaError::BadValue);
        }
        if self.get(key).is_some() {
            return Err(MetaError::Duplicate);
        }
        if self.entries.len() >= MAX_META_ENTRIES {
            return Err(MetaError::TooMany);
        }
        self.entries.push((key.to_owned(), value.to_owned()));
        Ok(())
    }

    /// The value of `key`, if set.
    pub fn get(&self, key: &str) -> Option<&str> {
        self.entries
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    /// All entries, in order.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &str)> {
        self.entries.iter().map(|(k, v)| (k.as_str(), v.as_str()))
    }

    /// Number of entries.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// True without entries.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
}

/// A whole log in memory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RawLog {
    /// Its metadata.
    pub header: RawLogHeader,
    /// Its records, in order.
    pub records: Vec<RawLogRecord>,
    /// Its marks, in order.
    #[serde(default)]
    pub marks: Vec<RawLogMark>,
}

impl RawLog {
    /// Parse a whole log; the first problem is the error.
    pub fn parse(input: &[u8], limits: &ParseLimits) -> Result<RawLog, RawLogError> {
        let mut reader = RawLogReader::new(input, limits)?;
        let records = reader.by_ref().collect::<Result<Vec<_>, _>>()?;
        Ok(RawLog {
            header: reader.header,
            records,
            marks: reader.marks,
        })
    }

    /// Write the log in its own format. Fails like [`RawLogWriter::record`] on a record the
    /// parser would reject.
    pub fn write(&self, out: &mut Vec<u8>) -> Result<(), WriteError> {
        let mut writer = RawLogWriter::new(&self.header, out);
        let mut marks = self.marks.iter().peekable();
        for (i, r) in self.records.iter().enumerate() {
            while let Some(m) = marks.next_if(|m| m.before_record <= i) {
                writer.mark(m.t_s, &m.name, out)?;
            }
            writer.record(r, out)?;
        }
        marks.try_for_each(|m| writer.mark(m.t_s, &m.name, out))
    }

    /// Append the records in the thesis's format: `*ax;…;mz#roll;pitch;yaw#` (or `+…`), one
    /// line per frame ending in `\n`, no header and no times.
    pub fn export_thesis(&self, out: &mut Vec<u8>) -> Result<(), ExportError> {
        export_thesis(&self.records, out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::FrameError;

    fn parse(text: &str) -> Result<RawLog, RawLogError> {
        RawLog::parse(text.as_bytes(), &ParseLimits::DEFAULT)
    }

    const GOOD: &str = "bioglove-rawlog 1\n@patient_id=P1\n\
        0.100000 *0.0000;0.0000;1.0000;0.00;0.00;0.00;1.00;2.00;3.00#1.0000;2.0000;3.0000#\n\
        0.150000 +0.0000;0.0000;1.0000;0.00;0.00;0.00;1.00;2.00;3.00#\n";

    #[test]
    fn reads_header_records_and_optional_angles() {
        let log = parse(GOOD).unwrap();
        assert_eq!(log.header.get("patient_id"), Some("P1"));
        assert_eq!(log.records.len(), 2);
        assert_eq!(log.records[0].angles_deg.unwrap().yaw_deg, 3.0);
        assert_eq!(log.records[1].angles_deg, None);
        assert_eq!(log.records[1].sample.t_s, 0.15);
        assert_eq!(log.records[1].sample.imu, crate::ImuId::Arm);
    }

    #[test]
    fn errors_carry_the_line_number() {
        let bad_frame = GOOD.replace("+0.0000;0.0000;", "+0.0000;");
        assert!(matches!(
            parse(&bad_frame),
            Err(RawLogError::BadFrame {
                line: 4,
                error: FrameError::FieldCount(8)
            })
        ));
        let back = GOOD.replace("0.150000", "0.050000");
        assert_eq!(parse(&back), Err(RawLogError::TimeWentBack { line: 4 }));
        let cut = GOOD.get(..GOOD.len() - 10).unwrap();
        assert_eq!(parse(cut), Err(RawLogError::Truncated { line: 4 }));
        let angles = GOOD.replace("3.0000#\n", "3.0000\n");
        assert_eq!(parse(&angles), Err(RawLogError::BadAngles { line: 3 }));
        let late_meta = format!("{GOOD}@limb=left\n");
        assert_eq!(
            parse(&late_meta),
            Err(RawLogError::MetaAfterRecords { line: 5 })
        );
        let no_time = GOOD.replace("0.100000 ", "");
        assert_eq!(parse(&no_time), Err(RawLogError::BadTime { line: 3 }));
        let dup = GOOD.replace("@patient_id=P1\n", "@patient_id=P1\n@patient_id=P2\n");
        assert_eq!(
            parse(&dup),
            Err(RawLogError::BadMeta {
                line: 3,
                reason: MetaError::Duplicate
            })
        );
        assert_eq!(
            parse(&format!("{GOOD}\n")),
            Err(RawLogError::EmptyLine { line: 5 })
        );
    }

    #[test]
    fn version_line_is_checked() {
        assert_eq!(parse(""), Err(RawLogError::NotARawLog));
        assert_eq!(parse("hello\n"), Err(RawLogError::NotARawLog));
        assert_eq!(
            parse("bioglove-rawlog 2\n"),
            Err(RawLogError::UnsupportedVersion {
                version: "2".into()
            })
        );
        assert_eq!(parse("bioglove-rawlog 1\n").unwrap().records.len(), 0);
    }

    #[test]
    fn size_and_line_caps_hold() {
        let limits = ParseLimits {
            max_bytes: 50,
            max_line_len: 40,
        };
        assert_eq!(
            RawLog::parse(GOOD.as_bytes(), &limits),
            Err(RawLogError::TooLarge {
                size: GOOD.len(),
                max: 50
            })
        );
        let limits = ParseLimits {
            max_bytes: 1 << 20,
            max_line_len: 40,
        };
        assert_eq!(
            RawLog::parse(GOOD.as_bytes(), &limits),
            Err(RawLogError::LineTooLong { line: 3, max: 40 })
        );
        // A huge line without any line end is reported as too long, not truncated.
        let huge = format!("bioglove-rawlog 1\n{}", "1".repeat(10_000));
        assert_eq!(
            RawLog::parse(huge.as_bytes(), &ParseLimits::DEFAULT),
            Err(RawLogError::LineTooLong { line: 2, max: 512 })
        );
    }

    #[test]
    fn crlf_line_ends_are_tolerated() {
        let log = parse(&GOOD.replace('\n', "\r\n")).unwrap();
        assert_eq!(log.records.len(), 2);
    }

    #[test]
    fn reader_yields_good_records_before_the_damage() {
        let damaged = GOOD.replace("+0.0000;0.0000;", "+x;");
        let reader = RawLogReader::new(damaged.as_bytes(), &ParseLimits::DEFAULT).unwrap();
        let items: Vec<_> = reader.collect();
        assert_eq!(items.len(), 2);
        assert!(items[0].is_ok());
        assert!(matches!(
            items[1],
            Err(RawLogError::BadFrame { line: 4, .. })
        ));
    }

    #[test]
    fn header_entries_are_capped() {
        // A hostile log of many unique short keys is refused at the first entry over the cap.
        let mut text = String::from("bioglove-rawlog 1\n");
        for i in 0..100_000 {
            text.push_str(&format!("@k{i}=\n"));
        }
        assert_eq!(
            parse(&text),
            Err(RawLogError::BadMeta {
                line: MAX_META_ENTRIES + 2,
                reason: MetaError::TooMany
            })
        );
        let mut header = RawLogHeader::new();
        for i in 0..MAX_META_ENTRIES {
            header.insert(&format!("k{i}"), "v").unwrap();
        }
        assert_eq!(header.insert("one_more", "v"), Err(MetaError::TooMany));
        assert_eq!(header.insert("k0", "v"), Err(MetaError::Duplicate));
        let mut out = Vec::new();
        RawLogWriter::new(&header, &mut out);
        assert_eq!(
            parse(std::str::from_utf8(&out).unwrap()).unwrap().header,
            header
        );
    }

    #[test]
    fn header_refuses_what_it_could_not_write() {
        let mut h = RawLogHeader::new();
        assert_eq!(h.insert("Patient", "x"), Err(MetaError::BadKey));
        assert_eq!(h.insert("", "x"), Err(MetaError::BadKey));
        assert_eq!(h.insert("note", "two\nlines"), Err(MetaError::BadValue));
        assert_eq!(h.insert("note", &"x".repeat(257)), Err(MetaError::BadValue));
        assert_eq!(h.insert("note", "a=b; ok"), Ok(()));
        assert_eq!(h.insert("note", "again"), Err(MetaError::Duplicate));
        assert_eq!(h.get("note"), Some("a=b; ok"));
    }

    #[test]
    fn marks_read_back_in_place_and_old_logs_have_none() {
        assert!(parse(GOOD).unwrap().marks.is_empty());
        let text = "bioglove-rawlog 1\n\
            0.100000 *0.0000;0.0000;1.0000;0.00;0.00;0.00;1.00;2.00;3.00#\n\
            0.120000 !mounting_calibration_start\n\
            0.150000 +0.0000;0.0000;1.0000;0.00;0.00;0.00;1.00;2.00;3.00#\n\
            0.150000 !mounting_calibration_cancel\n";
        let log = parse(text).unwrap();
        assert_eq!(log.records.len(), 2);
        let seen: Vec<_> = log
            .marks
            .iter()
            .map(|m| (m.t_s, m.name.as_str(), m.before_record))
            .collect();
        assert_eq!(
            seen,
            [
                (0.12, marks::MOUNTING_CALIBRATION_START, 1),
                (0.15, marks::MOUNTING_CALIBRATION_CANCEL, 2)
            ]
        );
        // What is written reads back the same, marks in place.
        let mut out = Vec::new();
        log.write(&mut out).unwrap();
        assert_eq!(String::from_utf8(out).unwrap(), text);
        // The reader has a record's marks when it yields the record.
        let mut reader = RawLogReader::new(text.as_bytes(), &ParseLimits::DEFAULT).unwrap();
        reader.next().unwrap().unwrap();
        assert!(reader.marks().is_empty());
        reader.next().unwrap().unwrap();
        assert_eq!(reader.marks().len(), 1);
        assert!(reader.next().is_none());
        assert_eq!(reader.marks().len(), 2);
    }

    #[test]
    fn bad_marks_are_refused_by_reader_and_writer() {
        let bad = |line: &str| parse(&format!("bioglove-rawlog 1\n0.5 !ok\n{line}\n")).err();
        assert_eq!(bad("0.6 !Bad"), Some(RawLogError::BadMark { line: 3 }));
        assert_eq!(bad("0.6 !"), Some(RawLogError::BadMark { line: 3 }));
        assert_eq!(
            bad("0.4 !late"),
            Some(RawLogError::TimeWentBack { line: 3 })
        );
        assert_eq!(bad("x !name"), Some(RawLogError::BadTime { line: 3 }));
        let mut out = Vec::new();
        let mut w = RawLogWriter::new(&RawLogHeader::new(), &mut out);
        let before = out.len();
        assert_eq!(
            w.mark(1.0, "two words", &mut out),
            Err(WriteError::BadMarkName)
        );
        assert_eq!(w.mark(f64::NAN, "ok", &mut out), Err(WriteError::BadTime));
        assert_eq!(w.mark(1.0, "ok", &mut out), Ok(()));
        assert_eq!(w.mark(0.5, "ok", &mut out), Err(WriteError::TimeWentBack));
        assert_eq!(&out[before..], b"1.000000 !ok\n");
    }

    #[test]
    fn thesis_file_name_refuses_unsafe_ids() {
        let at = LogDateTime::new(2026, 12, 14, 3, 52, 48).unwrap();
        assert_eq!(thesis_file_name("A 7", &at).unwrap(), "A 7 14122026 035248");
        assert_eq!(thesis_file_name("  ", &at), Err(FileNameError::Empty));
        assert_eq!(
            thesis_file_name("a/b", &at),
            Err(FileNameError::Forbidden('/'))
        );
        assert_eq!(
            thesis_file_name(".hidden", &at),
            Err(FileNameError::Forbidden('.'))
        );
        assert_eq!(
            thesis_file_name(&"x".repeat(65), &at),
            Err(FileNameError::TooLong)
        );
    }

    #[test]
    fn writer_refuses_records_the_parser_would_reject() {
        let mut out = Vec::new();
        let mut w = RawLogWriter::new(&RawLogHeader::new(), &mut out);
        let base = parse(GOOD).unwrap().records[0];
        let len = out.len();
        let mut r = base;
        r.sample.t_s = f64::NAN;
        assert_eq!(w.record(&r, &mut out), Err(WriteError::BadTime));
        r.sample.t_s = 1.0;
        r.sample.gyro_dps.x = f64::INFINITY;
        assert_eq!(w.record(&r, &mut out), Err(WriteError::NonFinite));
        assert_eq!(out.len(), len, "nothing written on refusal");
        // Absurd but finite values (the decoder delivers "1e300") are kept, in exponent form,
        // and read back.
        r.sample.t_s = 1e300;
        r.sample.gyro_dps.x = -f64::MAX;
        r.sample.mag_mg = nalgebra::Vector3::repeat(-1.234_567e300);
        r.angles_deg = Some(RollPitchYaw {
            roll_deg: 1e300,
            pitch_deg: -f64::MAX,
            yaw_deg: 0.0,
        });
        let mut huge = Vec::new();
        let mut wh = RawLogWriter::new(&RawLogHeader::new(), &mut huge);
        wh.record(&r, &mut huge).unwrap();
        let back = RawLog::parse(&huge, &ParseLimits::DEFAULT).unwrap().records[0];
        assert_eq!(back.sample.t_s, 1e300);
        assert_eq!(back.sample.gyro_dps.x, -1.797693e308);
        assert_eq!(back.sample.mag_mg.z, -1.234567e300);
        assert_eq!(back.angles_deg.unwrap().roll_deg, 1e300);
        w.record(&base, &mut out).unwrap();
        let mut earlier = base;
        earlier.sample.t_s -= 0.01;
        assert_eq!(w.record(&earlier, &mut out), Err(WriteError::TimeWentBack));
    }

    #[test]
    fn export_needs_angles_everywhere() {
        let log = parse(GOOD).unwrap();
        let mut out = Vec::new();
        assert_eq!(
            log.export_thesis(&mut out),
            Err(ExportError::MissingAngles { record: 1 })
        );
        assert!(out.is_empty());
    }
}
