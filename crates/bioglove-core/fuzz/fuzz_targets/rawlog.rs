//! Arbitrary bytes into the raw-log parser: no panic, errors name a line within the input, and
//! whatever parses and writes back parses again to a log of the same shape.
#![no_main]

use bioglove_core::rawlog::{ParseLimits, RawLog};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let limits = ParseLimits {
        max_bytes: 1 << 20,
        max_line_len: 512,
    };
    // Often start with a valid version line so the fuzzer reaches the record parser.
    let input = if data.first() == Some(&b'!') {
        [b"bioglove-rawlog 1\n".as_slice(), &data[1..]].concat()
    } else {
        data.to_vec()
    };
    match RawLog::parse(&input, &limits) {
        Ok(log) => {
            let mut out = Vec::new();
            match log.write(&mut out) {
                Ok(()) => {
                    let again = RawLog::parse(&out, &limits).expect("what was written parses");
                    assert_eq!(again.header, log.header);
                    assert_eq!(again.records.len(), log.records.len());
                    assert_eq!(again.marks.len(), log.marks.len());
                }
                // Even values the parser took in short notation (`1e300`) write back: the
                // encoder switches to exponent form for large magnitudes.
                Err(e) => panic!("a parsed log failed to write: {e}"),
            }
        }
        Err(e) => {
            let text = e.to_string();
            if let Some(rest) = text.strip_prefix("line ") {
                let line: usize = rest.split(':').next().unwrap().parse().unwrap();
                assert!(line >= 1 && line <= input.iter().filter(|&&b| b == b'\n').count() + 1);
            }
        }
    }
});
