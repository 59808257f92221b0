//! A quick check of raw-log record lines that allocates nothing and converts only the receive
//! time to a number. It answers "valid" only for lines that the core's reader
//! (`bioglove_core::rawlog::RawLogReader`) and the thesis check take too, and "not sure" for
//! anything else: numbers with an exponent, a leading `.`, damage of any kind. The caller then
//! runs the full check, which gives the verdict and its line number, so a refusal is exactly
//! what it was before; only the common, valid case is faster (the full check parses every field
//! to a float: most of the CPU of an upload).

use bioglove_core::ImuId;
use bioglove_core::protocol::MAX_FRAME_LEN;

/// Fields of a frame between its start character and `#`.
const FRAME_FIELDS: usize = 9;
/// A decimal with at most this many digits before its point cannot overflow an `f64`
/// (`f64::MAX` ≈ 1.8e308), so it is finite without being converted.
const MAX_INTEGER_DIGITS: usize = 300;

/// `count` numbers separated by `;`, each `-?DIGITS(.DIGITS)?` with spaces around allowed: a
/// subset of what the core's number parser takes (its characters are digits, `.`, `-`, `e`,
/// `E`; the value must parse and be finite). One pass, as this is the hot loop of an upload.
fn decimals(s: &[u8], count: usize) -> bool {
    let digits_from = |mut i: usize| {
        while s.get(i).is_some_and(u8::is_ascii_digit) {
            i += 1;
        }
        i
    };
    let spaces_from = |mut i: usize| {
        while s.get(i) == Some(&b' ') {
            i += 1;
        }
        i
    };
    let mut i = 0;
    for k in 0..count {
        i = spaces_from(i);
        if s.get(i) == Some(&b'-') {
            i += 1;
        }
        let int_end = digits_from(i);
        if int_end == i || int_end - i > MAX_INTEGER_DIGITS {
            return false;
        }
        i = int_end;
        if s.get(i) == Some(&b'.') {
            let frac_end = digits_from(i + 1);
            if frac_end == i + 1 {
                return false;
            }
            i = frac_end;
        }
        i = spaces_from(i);
        if k + 1 < count {
            if s.get(i) != Some(&b';') {
                return false;
            }
            i += 1;
        }
    }
    i == s.len()
}

/// One number as [`decimals`] takes it.
fn plain_decimal(field: &[u8]) -> bool {
    decimals(field, 1)
}

/// A wire frame `*…#` or `+…#` with nine plain decimals.
fn frame(f: &[u8]) -> bool {
    f.len() <= MAX_FRAME_LEN
        && f.first()
            .is_some_and(|&b| ImuId::from_start_byte(b).is_some())
        && f.len() >= 2
        && f.last() == Some(&b'#')
        && decimals(&f[1..f.len() - 1], FRAME_FIELDS)
}

/// `roll;pitch;yaw#` with plain decimals.
fn angles(tail: &[u8]) -> bool {
    tail.strip_suffix(b"#").is_some_and(|a| decimals(a, 3))
}

/// The line without one `\r` before its end, if it is within `max_line` bytes.
fn content(line: &[u8], max_line: usize) -> Option<&[u8]> {
    let line = line.strip_suffix(b"\r").unwrap_or(line);
    (!line.is_empty() && line.len() <= max_line).then_some(line)
}

/// A frame followed by what comes after its `#`.
fn frame_and_tail(rest: &[u8]) -> Option<&[u8]> {
    let end = memchr::memchr(b'#', rest)?;
    frame(&rest[..=end]).then_some(&rest[end + 1..])
}

/// One version-1 record line (`TIME FRAME[ANGLES]`, without its `\n`) whose receive time is not
/// earlier than `last_t_s`: its receive time, when surely valid.
pub fn v1_record(line: &[u8], last_t_s: Option<f64>, max_line: usize) -> Option<f64> {
    let line = content(line, max_line)?;
    let space = memchr::memchr(b' ', line)?;
    let (time, rest) = (&line[..space], &line[space + 1..]);
    if !plain_decimal(time) {
        return None;
    }
    // ASCII digits, `-` and `.` only: valid UTF-8, and a number `str::parse` takes.
    let t_s: f64 = std::str::from_utf8(time).ok()?.parse().ok()?;
    if last_t_s.is_some_and(|last| t_s < last) {
        return None;
    }
    let tail = frame_and_tail(rest)?;
    (tail.is_empty() || angles(tail)).then_some(t_s)
}

/// Whole version-1 record lines (each ended by `\n`), times not going back from `last_t_s`:
/// the number of records and the last receive time, when all are surely valid.
pub fn v1_records(
    lines: &[u8],
    mut last_t_s: Option<f64>,
    max_line: usize,
) -> Option<(u64, Option<f64>)> {
    if lines.is_empty() {
        return Some((0, last_t_s));
    }
    let lines = lines.strip_suffix(b"\n")?;
    let mut records = 0;
    let mut start = 0;
    for end in memchr::memchr_iter(b'\n', lines).chain([lines.len()]) {
        last_t_s = Some(v1_record(&lines[start..end], last_t_s, max_line)?);
        records += 1;
        start = end + 1;
    }
    Some((records, last_t_s))
}

/// One thesis line (a frame, then `roll;pitch;yaw#`, without its `\n`), when surely valid.
pub fn thesis_line(line: &[u8], max_line: usize) -> bool {
    content(line, max_line)
        .and_then(frame_and_tail)
        .is_some_and(angles)
}

#[cfg(test)]
mod tests {
    use super::*;
    use bioglove_core::rawlog::{ParseLimits, RawLogReader};

    const MAX: usize = ParseLimits::DEFAULT.max_line_len;
    const RECORD: &[u8] =
        b"0.045000 *0.0100;-0.0200;0.9800;1.50;0.00;-2.25;210.50;-35.00;410.25#12.1000;-3.4000;95.0000#";
    const BARE: &[u8] = b"12.5 +0.0000;0.0000;1.0000;0.00;0.00;0.00;100.00;200.00;300.00#";

    /// The core's verdict on one record line.
    fn core_takes(line: &[u8]) -> bool {
        let mut log = b"bioglove-rawlog 1\n".to_vec();
        log.extend_from_slice(line);
        log.push(b'\n');
        let limits = ParseLimits {
            max_bytes: usize::MAX,
            max_line_len: MAX,
        };
        RawLogReader::new(&log, &limits).is_ok_and(|r| {
            let records: Vec<_> = r.collect();
            records.len() == 1 && records[0].is_ok()
        })
    }

    /// Every line one edit away from `line`: each byte replaced by each byte of interest,
    /// removed, or preceded by one.
    fn neighbours(line: &[u8]) -> Vec<Vec<u8>> {
        let alphabet = b"0123456789.-+eE;#*@ \r\nx\xc3\x00";
        let mut out = Vec::new();
        for i in 0..=line.len() {
            for &b in alphabet {
                if i < line.len() {
                    let mut v = line.to_vec();
                    v[i] = b;
                    out.push(v);
                }
                let mut v = line.to_vec();
                v.insert(i, b);
                out.push(v);
            }
            if i < line.len() {
                let mut v = line.to_vec();
                v.remove(i);
                out.push(v);
            }
        }
        out
    }

    #[test]
    fn valid_records_pass_quickly() {
        assert_eq!(v1_record(RECORD, None, MAX), Some(0.045));
        assert_eq!(v1_record(BARE, Some(12.5), MAX), Some(12.5));
        let crlf = [RECORD, b"\r"].concat();
        assert_eq!(v1_record(&crlf, None, MAX), Some(0.045));
        let spaced = b"1 * 0.1 ;0;1;0;0;0;0;0;0#";
        assert_eq!(v1_record(spaced, None, MAX), Some(1.0));
        let both = [RECORD, b"\n", BARE, b"\n"].concat();
        assert_eq!(v1_records(&both, None, MAX), Some((2, Some(12.5))));
        assert_eq!(v1_records(b"", Some(3.0), MAX), Some((0, Some(3.0))));
        let thesis = &RECORD[9..];
        assert!(thesis_line(thesis, MAX));
    }

    #[test]
    fn what_the_quick_check_is_unsure_of_goes_to_the_full_check() {
        // Valid for the core, but not plain decimals: the full check decides.
        for line in [
            &b"1e-3 *0;0;1;0;0;0;0;0;0#"[..],
            b"1 *.5;0;1;0;0;0;0;0;0#",
            b"1 *5.;0;1;0;0;0;0;0;0#",
        ] {
            assert!(core_takes(line), "{}", String::from_utf8_lossy(line));
            assert_eq!(v1_record(line, None, MAX), None);
        }
        // A mark line (not a record): the full check reads it.
        assert_eq!(
            v1_record(b"1.000000 !mounting_calibration_start", None, MAX),
            None
        );
        assert_eq!(
            v1_records(b"1.000000 !mounting_calibration_start\n", None, MAX),
            None
        );
        // Time going back, a truncated batch, an empty line.
        assert_eq!(v1_record(BARE, Some(13.0), MAX), None);
        assert_eq!(v1_records(RECORD, None, MAX), None);
        assert_eq!(v1_records(b"\n", None, MAX), None);
        let long = [&b"1 *0;0;1;0;0;0;0;0;0#"[..], &[b' '; MAX]].concat();
        assert_eq!(v1_record(&long, None, MAX), None);
    }

    /// The quick check must never take a line the core refuses: all lines one edit away from
    /// valid ones, and two edits away from a short one.
    #[test]
    fn the_quick_check_takes_nothing_the_core_refuses() {
        let mut checked = 0;
        let short = b"1 *0;0;1;0;0;0;0;0;0#1;2;3#";
        let mut lines = neighbours(RECORD);
        lines.extend(neighbours(BARE));
        lines.extend(neighbours(&RECORD[9..]));
        for once in neighbours(short) {
            lines.extend(neighbours(&once));
        }
        for line in lines {
            if v1_record(&line, None, MAX).is_some() {
                assert!(core_takes(&line), "{}", String::from_utf8_lossy(&line));
                checked += 1;
            }
            // A thesis line is a record without its time.
            if thesis_line(&line, MAX) {
                assert!(
                    crate::api::log_format::thesis_line_is_valid(&line),
                    "{}",
                    String::from_utf8_lossy(&line)
                );
            }
        }
        assert!(checked > 1000, "only {checked} edited lines passed");
    }
}
