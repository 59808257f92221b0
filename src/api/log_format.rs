//! Which raw logs the server takes, checked as the bytes stream in: the project's versioned
//! format (`bioglove_core::rawlog`, version 1) and the thesis app's lines
//! (`*ax;…;mz#roll;pitch;yaw#` or `+…`, one per line, no header).
//!
//! The checker keeps only the current batch of lines: it cuts the input into batches of whole
//! lines and reads each with the core's [`RawLogReader`] (behind a copy of the version line),
//! carrying what crosses a batch boundary (line numbers, the last receive time) itself.
//!
//! Each batch first goes through the quick check of `super::log_lines`, which takes the
//! common valid lines without converting every field; a batch it is not sure of is read by the
//! full check, whose verdict (and line number) is the answer.

use super::log_lines;
use bioglove_core::protocol::parse_frame;
use bioglove_core::rawlog::{FORMAT_VERSION, MAGIC, ParseLimits, RawLogError, RawLogReader};

/// The formats taken.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LogFormat {
    /// `bioglove-rawlog 1`.
    BiogloveV1,
    /// The thesis app's line format.
    Thesis,
}

impl LogFormat {
    /// The stored name.
    pub fn as_str(self) -> &'static str {
        match self {
            LogFormat::BiogloveV1 => "bioglove-rawlog-1",
            LogFormat::Thesis => "thesis",
        }
    }
}

/// Why a log was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FormatError {
    /// Neither format.
    #[error(
        "not a raw log: it must start with the line `{MAGIC} {FORMAT_VERSION}` or be the thesis app's lines (`*ax;…;mz#roll;pitch;yaw#`)"
    )]
    Unknown,
    /// A damaged project log (line numbers of the whole log).
    #[error("{0}")]
    BiogloveV1(RawLogError),
    /// A damaged thesis log.
    #[error("line {line}: {reason}")]
    Thesis {
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        reason: String,
    },
}

/// Longest line, bytes (the core's cap: a record is about 130 bytes).
const MAX_LINE: usize = ParseLimits::DEFAULT.max_line_len;
/// Lines are checked in batches of about this many bytes.
const BATCH: usize = 256 * 1024;

/// Checks a log pushed in pieces of any size.
#[derive(Debug, Default)]
pub struct LogChecker {
    buf: Vec<u8>,
    format: Option<LogFormat>,
    /// Lines checked so far.
    lines: usize,
    /// Receive time of the last version-1 record.
    last_t_s: Option<f64>,
    /// Records (or thesis lines) seen.
    records: u64,
}

/// Adds `by` to the line number of a core error.
fn shifted(e: RawLogError, by: usize) -> RawLogError {
    use RawLogError as E;
    match e {
        E::LineTooLong { line, max } => E::LineTooLong {
            line: line + by,
            max,
        },
        E::Truncated { line } => E::Truncated { line: line + by },
        E::NotUtf8 { line } => E::NotUtf8 { line: line + by },
        E::BadMeta { line, reason } => E::BadMeta {
            line: line + by,
            reason,
        },
        E::MetaAfterRecords { line } => E::MetaAfterRecords { line: line + by },
        E::BadTime { line } => E::BadTime { line: line + by },
        E::TimeWentBack { line } => E::TimeWentBack { line: line + by },
        E::BadFrame { line, error } => E::BadFrame {
            line: line + by,
            error,
        },
        E::BadAngles { line } => E::BadAngles { line: line + by },
        E::EmptyLine { line } => E::EmptyLine { line: line + by },
        other => other,
    }
}

/// A number as the glove and the thesis app write them (no `inf`, `nan` or `+`).
fn number(field: &[u8]) -> Option<f64> {
    let text = std::str::from_utf8(field).ok()?.trim_matches(' ');
    if text.is_empty()
        || !text
            .bytes()
            .all(|b| b.is_ascii_digit() || matches!(b, b'.' | b'-' | b'e' | b'E'))
    {
        return None;
    }
    text.parse::<f64>().ok().filter(|v| v.is_finite())
}

/// Whether the full check takes `line` as a thesis line (for the quick check's tests).
#[cfg(test)]
pub(crate) fn thesis_line_is_valid(line: &[u8]) -> bool {
    thesis_line(line).is_ok()
}

/// One thesis line: a frame, then `roll;pitch;yaw#`.
fn thesis_line(line: &[u8]) -> Result<(), String> {
    let line = line.strip_suffix(b"\r").unwrap_or(line);
    if line.is_empty() {
        return Err("empty line".into());
    }
    if line.len() > MAX_LINE {
        return Err(format!("longer than {MAX_LINE} bytes"));
    }
    let end = line
        .iter()
        .position(|&b| b == b'#')
        .ok_or("no `#` closes the frame")?;
    parse_frame(&line[..=end]).map_err(|e| format!("bad frame: {e}"))?;
    let angles = line[end + 1..]
        .strip_suffix(b"#")
        .ok_or("the frame must be followed by roll;pitch;yaw#")?;
    let fields: Vec<&[u8]> = angles.split(|&b| b == b';').collect();
    if fields.len() != 3 || fields.iter().any(|f| number(f).is_none()) {
        return Err("the angles after the frame must be roll;pitch;yaw# in degrees".into());
    }
    Ok(())
}

impl LogChecker {
    /// A checker that has seen nothing.
    pub fn new() -> LogChecker {
        LogChecker::default()
    }

    /// Takes the next bytes of the log.
    pub fn push(&mut self, bytes: &[u8]) -> Result<(), FormatError> {
        self.buf.extend_from_slice(bytes);
        let whole_lines = memchr::memrchr(b'\n', &self.buf).map_or(0, |i| i + 1);
        // After the last line end: the start of a line, which must not grow past the cap.
        let tail = self.buf.len() - whole_lines;
        if self.buf.len() >= BATCH || tail > MAX_LINE + 2 {
            self.check(whole_lines)?;
        }
        if tail > MAX_LINE + 2 {
            return Err(self.line_too_long());
        }
        Ok(())
    }

    fn line_too_long(&self) -> FormatError {
        match self.format {
            Some(LogFormat::Thesis) => FormatError::Thesis {
                line: self.lines + 1,
                reason: format!("longer than {MAX_LINE} bytes"),
            },
            _ if self.lines == 0 && self.format.is_none() => FormatError::Unknown,
            _ => FormatError::BiogloveV1(RawLogError::LineTooLong {
                line: self.lines + 1,
                max: MAX_LINE,
            }),
        }
    }

    /// The end of the log: checks what is left; returns the format.
    pub fn finish(mut self) -> Result<LogFormat, FormatError> {
        let end = self.buf.len();
        self.check(end)?;
        self.format.ok_or(FormatError::Unknown)
    }

    /// Records (frames) seen so far.
    pub fn records(&self) -> u64 {
        self.records
    }

    /// Checks `buf[..end]` (whole lines, except at the end of the log) and drops it.
    fn check(&mut self, end: usize) -> Result<(), FormatError> {
        if end == 0 {
            return Ok(());
        }
        // Taken and given back, so its allocation serves every batch.
        let mut batch = std::mem::take(&mut self.buf);
        let now = &batch[..end];
        let format = match self.format {
            Some(f) => f,
            None if now.starts_with(MAGIC.as_bytes()) => LogFormat::BiogloveV1,
            None if matches!(now.first(), Some(b'*' | b'+')) => LogFormat::Thesis,
            None => return Err(FormatError::Unknown),
        };
        let lines = memchr::memchr_iter(b'\n', now).count() + usize::from(!now.ends_with(b"\n"));
        match format {
            LogFormat::BiogloveV1 => self.check_v1(now)?,
            LogFormat::Thesis => {
                for (i, line) in now.split(|&b| b == b'\n').enumerate() {
                    if i == lines {
                        break; // the empty piece after the last line end
                    }
                    if !log_lines::thesis_line(line, MAX_LINE) {
                        thesis_line(line).map_err(|reason| FormatError::Thesis {
                            line: self.lines + i + 1,
                            reason,
                        })?;
                    }
                    self.records += 1;
                }
            }
        }
        self.format = Some(format);
        self.lines += lines;
        batch.drain(..end);
        self.buf = batch;
        Ok(())
    }

    /// The quick check of a version-1 batch (the first one's header read by the core): its
    /// records and last receive time, or `None` when the full check must decide.
    fn quick_v1(
        &self,
        now: &[u8],
        first_batch: bool,
        limits: &ParseLimits,
    ) -> Option<(u64, Option<f64>)> {
        let records_start = if first_batch {
            let header = header_len(now)?;
            RawLogReader::new(&now[..header], limits).ok()?;
            header
        } else {
            0
        };
        log_lines::v1_records(&now[records_start..], self.last_t_s, MAX_LINE)
    }

    fn check_v1(&mut self, now: &[u8]) -> Result<(), FormatError> {
        let limits = ParseLimits {
            max_bytes: usize::MAX,
            max_line_len: MAX_LINE,
        };
        let first_batch = self.format.is_none();
        if let Some((records, last_t_s)) = self.quick_v1(now, first_batch, &limits) {
            self.records += records;
            self.last_t_s = last_t_s;
            return Ok(());
        }
        let (input, offset) = if first_batch {
            (std::borrow::Cow::Borrowed(now), 0)
        } else {
            if now.first() == Some(&b'@') {
                return Err(FormatError::BiogloveV1(RawLogError::MetaAfterRecords {
                    line: self.lines + 1,
                }));
            }
            // Behind a copy of the version line, a later batch reads as a log of its own; its
            // line 2 is the batch's first line.
            let mut v = format!("{MAGIC} {FORMAT_VERSION}\n").into_bytes();
            v.extend_from_slice(now);
            (std::borrow::Cow::Owned(v), self.lines - 1)
        };
        let err = |e| FormatError::BiogloveV1(shifted(e, offset));
        let mut reader = RawLogReader::new(&input, &limits).map_err(err)?;
        // The batch's first line (a record or a mark) must not go back from the last batch's.
        let went_back = |t: f64, last: Option<f64>| last.is_some_and(|last| t < last);
        let back = FormatError::BiogloveV1(RawLogError::TimeWentBack {
            line: self.lines + 1,
        });
        let mut batch_records = 0;
        while let Some(record) = reader.next() {
            let r = record.map_err(err)?;
            if batch_records == 0 {
                // Only the marks before this record are read yet.
                let first_t = reader.marks().first().map_or(r.sample.t_s, |m| m.t_s);
                if went_back(first_t, self.last_t_s) {
                    return Err(back);
                }
            }
            self.last_t_s = Some(r.sample.t_s);
            self.records += 1;
            batch_records += 1;
        }
        if batch_records == 0
            && let Some(m) = reader.marks().first()
            && went_back(m.t_s, self.last_t_s)
        {
            return Err(back);
        }
        // Marks after the batch's last record carry the time on.
        if let Some(m) = reader.marks().last()
            && m.before_record == batch_records
        {
            self.last_t_s = Some(m.t_s);
        }
        Ok(())
    }
}

/// Length of the header at the start of a version-1 log: the version line and the metadata
/// lines (`@…`) after it, each with its line end. `None` when a header line has no end here.
fn header_len(log: &[u8]) -> Option<usize> {
    let mut end = log.iter().position(|&b| b == b'\n')? + 1;
    while log.get(end) == Some(&b'@') {
        end += log[end..].iter().position(|&b| b == b'\n')? + 1;
    }
    Some(end)
}

#[cfg(test)]
mod tests {
    use super::*;

    const V1: &str = "bioglove-rawlog 1\n@patient_id=P-1\n\
        0.045000 *0.0100;-0.0200;0.9800;1.50;0.00;-2.25;210.50;-35.00;410.25#12.1000;-3.4000;95.0000#\n\
        0.046000 +0.0000;0.0000;1.0000;0.00;0.00;0.00;100.00;200.00;300.00#\n";
    const THESIS: &str = "*0.0100;-0.0200;0.9800;1.50;0.00;-2.25;210.50;-35.00;410.25#12.1000;-3.4000;95.0000#\n\
        +0.0000;0.0000;1.0000;0.00;0.00;0.00;100.00;200.00;300.00#1.0;2.0;3.0#\n";

    fn check_in_pieces(log: &[u8], piece: usize) -> Result<LogFormat, FormatError> {
        let mut c = LogChecker::new();
        for p in log.chunks(piece.max(1)) {
            c.push(p)?;
        }
        c.finish()
    }

    /// A long version-1 log: many batches.
    fn long_v1(records: usize) -> String {
        let mut s = String::from("bioglove-rawlog 1\n@patient_id=P-1\n");
        for i in 0..records {
            s.push_str(&format!(
                "{:.6} *0.0100;-0.0200;0.9800;1.50;0.00;-2.25;210.50;-35.00;410.25#12.1000;-3.4000;95.0000#\n",
                i as f64 * 0.0227
            ));
        }
        s
    }

    #[test]
    fn both_formats_pass_whatever_the_pieces() {
        for piece in [1, 7, 100, 1 << 20] {
            assert_eq!(
                check_in_pieces(V1.as_bytes(), piece),
                Ok(LogFormat::BiogloveV1)
            );
            assert_eq!(
                check_in_pieces(THESIS.as_bytes(), piece),
                Ok(LogFormat::Thesis)
            );
        }
        let long = long_v1(20_000);
        assert!(long.len() > 4 * BATCH);
        for piece in [4096, 65_536, 300_001] {
            assert_eq!(
                check_in_pieces(long.as_bytes(), piece),
                Ok(LogFormat::BiogloveV1)
            );
        }
    }

    #[test]
    fn damage_is_found_with_its_line_number_across_batches() {
        let mut long = long_v1(20_000);
        // Line 15 003 (2 header lines): break its frame.
        let at = long.match_indices('\n').nth(15_001).unwrap().0 + 1;
        long.replace_range(at + 14..at + 15, "x");
        let e = check_in_pieces(long.as_bytes(), 65_536).unwrap_err();
        assert!(
            matches!(
                e,
                FormatError::BiogloveV1(RawLogError::BadFrame { line: 15_003, .. })
            ),
            "{e}"
        );
        // Time going back across a batch boundary.
        let mut s = long_v1(20_000);
        s.push_str("0.000001 *0;0;1;0;0;0;0;0;0#\n");
        let e = check_in_pieces(s.as_bytes(), 65_536).unwrap_err();
        assert!(
            matches!(
                e,
                FormatError::BiogloveV1(RawLogError::TimeWentBack { line: 20_003 })
            ),
            "{e}"
        );
        // Metadata after the records, at the start of a later batch or inside one.
        let mut s = long_v1(20_000);
        s.push_str("@late=1\n");
        assert!(matches!(
            check_in_pieces(s.as_bytes(), 4096),
            Err(FormatError::BiogloveV1(
                RawLogError::MetaAfterRecords { .. }
            ))
        ));
    }

    #[test]
    fn marks_pass_and_their_times_are_checked_across_batches() {
        let mut s = long_v1(20_000);
        let end_t = 19_999.0 * 0.0227;
        s.push_str(&format!(
            "{:.6} !mounting_calibration_start\n",
            end_t + 0.01
        ));
        s.push_str(&format!(
            "{:.6} *0.0100;-0.0200;0.9800;1.50;0.00;-2.25;210.50;-35.00;410.25#\n",
            end_t + 0.02
        ));
        for piece in [4096, 65_536, 1 << 22] {
            let mut c = LogChecker::new();
            for p in s.as_bytes().chunks(piece) {
                c.push(p).unwrap();
            }
            let left = c.buf.len();
            c.check(left).unwrap();
            assert_eq!(c.records(), 20_001, "marks are not records");
            assert_eq!(c.finish(), Ok(LogFormat::BiogloveV1));
        }
        // A mark earlier than the record before it, at the start of a later batch.
        let mut s = long_v1(20_000);
        s.push_str("0.000001 !mounting_calibration_start\n");
        let e = check_in_pieces(s.as_bytes(), 65_536).unwrap_err();
        assert!(
            matches!(
                e,
                FormatError::BiogloveV1(RawLogError::TimeWentBack { line: 20_003 })
            ),
            "{e}"
        );
        // A record earlier than a mark that ended the batch before.
        let mut s = long_v1(20_000);
        s.push_str(&format!("{:.6} !mounting_calibration_start\n", end_t + 5.0));
        let batch_end = s.len();
        s.push_str(&format!(
            "{:.6} *0.0100;-0.0200;0.9800;1.50;0.00;-2.25;210.50;-35.00;410.25#\n",
            end_t + 1.0
        ));
        let mut c = LogChecker::new();
        c.push(&s.as_bytes()[..batch_end]).unwrap();
        // What is left of it checked now, so the record starts a batch of its own.
        let left = c.buf.len();
        c.check(left).unwrap();
        c.push(&s.as_bytes()[batch_end..]).unwrap();
        assert!(matches!(
            c.finish(),
            Err(FormatError::BiogloveV1(RawLogError::TimeWentBack {
                line: 20_004
            }))
        ),);
    }

    #[test]
    fn truncation_other_formats_and_long_lines_are_refused() {
        let cut = &V1.as_bytes()[..V1.len() - 5];
        assert!(matches!(
            check_in_pieces(cut, 3),
            Err(FormatError::BiogloveV1(RawLogError::Truncated { line: 4 }))
        ));
        for bad in [&b""[..], b"hello\n", b"{\"json\":1}\n", b"\x1f\x8b\x08\0"] {
            assert_eq!(
                check_in_pieces(bad, 2),
                Err(FormatError::Unknown),
                "{bad:?}"
            );
        }
        assert!(matches!(
            check_in_pieces(b"bioglove-rawlog 2\n", 4),
            Err(FormatError::BiogloveV1(
                RawLogError::UnsupportedVersion { .. }
            ))
        ));
        let no_angles = "*0;0;1;0;0;0;0;0;0#\n";
        assert!(matches!(
            check_in_pieces(no_angles.as_bytes(), 5),
            Err(FormatError::Thesis { line: 1, .. })
        ));
        let second_bad = format!("{THESIS}*0;0;1;0;0;0#1;2;3#\n");
        assert!(matches!(
            check_in_pieces(second_bad.as_bytes(), 64),
            Err(FormatError::Thesis { line: 3, .. })
        ));
        // A megabyte without a line end is refused without being kept.
        let mut c = LogChecker::new();
        c.push(b"bioglove-rawlog 1\n0.1 *").unwrap();
        let e = (0..1000).find_map(|_| c.push(&[b'1'; 1024]).err()).unwrap();
        assert!(matches!(
            e,
            FormatError::BiogloveV1(RawLogError::LineTooLong { line: 2, .. })
        ));
        // A thesis file's last line may lack its line end.
        let unended = THESIS.trim_end();
        assert_eq!(
            check_in_pieces(unended.as_bytes(), 9),
            Ok(LogFormat::Thesis)
        );
    }
}
