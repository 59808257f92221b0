//! Reading a log: size and line caps, line-numbered errors, records one by one.

use serde::{Deserialize, Serialize};

use super::{
    FORMAT_VERSION, MAGIC, MetaError, RawLogHeader, RawLogMark, RawLogRecord, RollPitchYaw,
};
use crate::protocol::{FrameError, parse_frame};

/// Caps on what the parser accepts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ParseLimits {
    /// Largest input, bytes.
    pub max_bytes: usize,
    /// Longest line, bytes, without its line end.
    pub max_line_len: usize,
}

impl ParseLimits {
    /// 64 MiB (about four hours of recording at 44 frames/s) and 512-byte lines (a record is
    /// about 130 bytes; a metadata line at most 291).
    pub const DEFAULT: ParseLimits = ParseLimits {
        max_bytes: 64 * 1024 * 1024,
        max_line_len: 512,
    };
}

impl Default for ParseLimits {
    fn default() -> Self {
        ParseLimits::DEFAULT
    }
}

/// Why a log could not be read. `line` is 1-based.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RawLogError {
    /// The input is larger than [`ParseLimits::max_bytes`].
    #[error("raw log is {size} bytes, more than the {max} allowed")]
    TooLarge {
        /// Input size.
        size: usize,
        /// The limit.
        max: usize,
    },
    /// Line 1 is not `bioglove-rawlog <version>` (empty input included).
    #[error("line 1: not a BioGlove raw log")]
    NotARawLog,
    /// Line 1 names a version this build does not read.
    #[error(
        "line 1: raw log version {version} is not supported (this build reads {FORMAT_VERSION})"
    )]
    UnsupportedVersion {
        /// The version text found.
        version: String,
    },
    /// A line is longer than [`ParseLimits::max_line_len`].
    #[error("line {line}: longer than {max} bytes")]
    LineTooLong {
        /// Line number.
        line: usize,
        /// The limit.
        max: usize,
    },
    /// The last line has no line end: the file was cut off.
    #[error("line {line}: truncated (no line end)")]
    Truncated {
        /// Line number.
        line: usize,
    },
    /// A line is not valid UTF-8.
    #[error("line {line}: not valid UTF-8")]
    NotUtf8 {
        /// Line number.
        line: usize,
    },
    /// A metadata line is malformed.
    #[error("line {line}: bad metadata: {reason}")]
    BadMeta {
        /// Line number.
        line: usize,
        /// What is wrong.
        reason: MetaError,
    },
    /// A metadata line after the first record.
    #[error("line {line}: metadata after the first record")]
    MetaAfterRecords {
        /// Line number.
        line: usize,
    },
    /// The receive time is missing, not a number or not finite.
    #[error("line {line}: bad receive time")]
    BadTime {
        /// Line number.
        line: usize,
    },
    /// The receive time is earlier than the previous line's.
    #[error("line {line}: receive time went back")]
    TimeWentBack {
        /// Line number.
        line: usize,
    },
    /// The frame is not a valid wire frame.
    #[error("line {line}: bad frame: {error}")]
    BadFrame {
        /// Line number.
        line: usize,
        /// The frame parser's verdict.
        error: FrameError,
    },
    /// The text after the frame is not `roll;pitch;yaw#` with finite numbers.
    #[error("line {line}: bad angles after the frame")]
    BadAngles {
        /// Line number.
        line: usize,
    },
    /// A mark line whose name is not 1–32 characters of `a-z`, `0-9`, `_`.
    #[error("line {line}: bad mark")]
    BadMark {
        /// Line number.
        line: usize,
    },
    /// An empty line.
    #[error("line {line}: empty line")]
    EmptyLine {
        /// Line number.
        line: usize,
    },
}

/// Reads a log line by line: the header when created, then one record per
/// [`Iterator::next`]. After an error it yields nothing more.
#[derive(Debug, Clone)]
pub struct RawLogReader<'a> {
    rest: &'a [u8],
    /// Number of the next line to read.
    line: usize,
    pub(super) header: RawLogHeader,
    limits: ParseLimits,
    last_t_s: Option<f64>,
    failed: bool,
    records: usize,
    pub(super) marks: Vec<RawLogMark>,
}

impl<'a> RawLogReader<'a> {
    /// Check the size, read the version line and the metadata.
    pub fn new(input: &'a [u8], limits: &ParseLimits) -> Result<Self, RawLogError> {
        if input.len() > limits.max_bytes {
            return Err(RawLogError::TooLarge {
                size: input.len(),
                max: limits.max_bytes,
            });
        }
        let mut reader = RawLogReader {
            rest: input,
            line: 1,
            header: RawLogHeader::new(),
            limits: *limits,
            last_t_s: None,
            failed: false,
            records: 0,
            marks: Vec::new(),
        };
        let first = match reader.next_line() {
            None => return Err(RawLogError::NotARawLog),
            Some(Err(RawLogError::NotUtf8 { .. })) => return Err(RawLogError::NotARawLog),
            Some(line) => line?.1,
        };
        match first.split_once(' ') {
            Some((MAGIC, version)) if version == FORMAT_VERSION.to_string() => {}
            Some((MAGIC, version)) => {
                return Err(RawLogError::UnsupportedVersion {
                    version: version.chars().take(32).collect(),
                });
            }
            _ => return Err(RawLogError::NotARawLog),
        }
        while reader.rest.first() == Some(&b'@') {
            let (line, text) = match reader.next_line() {
                Some(l) => l?,
                None => break,
            };
            let meta = text.strip_prefix('@').unwrap_or(text);
            let (key, value) = meta.split_once('=').ok_or(RawLogError::BadMeta {
                line,
                reason: MetaError::BadKey,
            })?;
            reader
                .header
                .insert(key, value)
                .map_err(|reason| RawLogError::BadMeta { line, reason })?;
        }
        Ok(reader)
    }

    /// The metadata.
    pub fn header(&self) -> &RawLogHeader {
        &self.header
    }

    /// The marks read so far. When [`Iterator::next`] has returned record `n` (0-based), the
    /// marks before it are all here (`before_record <= n`); the ones after the last record once
    /// it has returned `None`.
    pub fn marks(&self) -> &[RawLogMark] {
        &self.marks
    }

    /// The next line, without its line end, and its number.
    fn next_line(&mut self) -> Option<Result<(usize, &'a str), RawLogError>> {
        if self.rest.is_empty() {
            return None;
        }
        let line = self.line;
        self.line += 1;
        // Look no further than the cap (+ a possible `\r`) for the line end.
        let window = &self.rest[..self.rest.len().min(self.limits.max_line_len + 2)];
        let Some(end) = window.iter().position(|&b| b == b'\n') else {
            self.rest = &[];
            return Some(Err(if window.len() > self.limits.max_line_len {
                RawLogError::LineTooLong {
                    line,
                    max: self.limits.max_line_len,
                }
            } else {
                RawLogError::Truncated { line }
            }));
        };
        let mut bytes = &self.rest[..end];
        self.rest = &self.rest[end + 1..];
        if let Some(stripped) = bytes.strip_suffix(b"\r") {
            bytes = stripped;
        }
        if bytes.len() > self.limits.max_line_len {
            return Some(Err(RawLogError::LineTooLong {
                line,
                max: self.limits.max_line_len,
            }));
        }
        Some(match core::str::from_utf8(bytes) {
            Ok(text) => Ok((line, text)),
            Err(_) => Err(RawLogError::NotUtf8 { line }),
        })
    }

    /// A record line, or `None` for a mark line (kept in `marks`).
    fn parse_line(&mut self, line: usize, text: &str) -> Result<Option<RawLogRecord>, RawLogError> {
        if let Some((time, name)) = text.split_once(" !") {
            let t_s = self.parse_time(line, time)?;
            if !super::is_mark_name(name) {
                return Err(RawLogError::BadMark { line });
            }
            self.last_t_s = Some(t_s);
            self.marks.push(RawLogMark {
                t_s,
                name: name.to_owned(),
                before_record: self.records,
            });
            return Ok(None);
        }
        let record = self.parse_record(line, text)?;
        self.records += 1;
        Ok(Some(record))
    }

    fn parse_time(&self, line: usize, time: &str) -> Result<f64, RawLogError> {
        let t_s = crate::protocol::frame::parse_number(time.as_bytes())
            .filter(|t| t.is_finite())
            .ok_or(RawLogError::BadTime { line })?;
        if self.last_t_s.is_some_and(|last| t_s < last) {
            return Err(RawLogError::TimeWentBack { line });
        }
        Ok(t_s)
    }

    fn parse_record(&mut self, line: usize, text: &str) -> Result<RawLogRecord, RawLogError> {
        if text.is_empty() {
            return Err(RawLogError::EmptyLine { line });
        }
        if text.starts_with('@') {
            return Err(RawLogError::MetaAfterRecords { line });
        }
        let (time, rest) = text.split_once(' ').ok_or(RawLogError::BadTime { line })?;
        let t_s = self.parse_time(line, time)?;
        let rest = rest.as_bytes();
        let frame_end = rest
            .iter()
            .position(|&b| b == b'#')
            .ok_or(RawLogError::BadFrame {
                line,
                error: FrameError::NoEnd,
            })?;
        let frame = parse_frame(&rest[..=frame_end])
            .map_err(|error| RawLogError::BadFrame { line, error })?;
        let tail = &rest[frame_end + 1..];
        let angles_deg = if tail.is_empty() {
            None
        } else {
            Some(parse_angles(tail).ok_or(RawLogError::BadAngles { line })?)
        };
        self.last_t_s = Some(t_s);
        Ok(RawLogRecord {
            sample: frame.into_sample(t_s),
            angles_deg,
        })
    }
}

fn parse_angles(tail: &[u8]) -> Option<RollPitchYaw> {
    let body = tail.strip_suffix(b"#")?;
    let mut values = [0.0; 3];
    let mut fields = body.split(|&b| b == b';');
    for v in &mut values {
        *v = crate::protocol::frame::parse_number(fields.next()?)?;
        if !v.is_finite() {
            return None;
        }
    }
    if fields.next().is_some() {
        return None;
    }
    Some(RollPitchYaw {
        roll_deg: values[0],
        pitch_deg: values[1],
        yaw_deg: values[2],
    })
}

impl Iterator for RawLogReader<'_> {
    type Item = Result<RawLogRecord, RawLogError>;

    fn next(&mut self) -> Option<Self::Item> {
        while !self.failed {
            let result = match self.next_line()? {
                Ok((line, text)) => self.parse_line(line, text),
                Err(e) => Err(e),
            };
            match result {
                Ok(None) => {}
                Ok(Some(record)) => return Some(Ok(record)),
                Err(e) => {
                    self.failed = true;
                    return Some(Err(e));
                }
            }
        }
        None
    }
}
