//! Properties of the wire protocol, the raw log and the calibration exchange.

use bioglove_core::calibration::{
    AckDisposition, CalibrationAction, CalibrationConfig, CalibrationExchange, CalibrationFailure,
    CalibrationPhase,
};
use bioglove_core::protocol::{
    Ack, Decoder, DecoderStats, Event, FramePrecision, MAX_FRAME_LEN, encode_ack, encode_sample,
    parse_frame,
};
use bioglove_core::rawlog::{
    ParseLimits, RawLog, RawLogError, RawLogHeader, RawLogReader, RawLogRecord, RawLogWriter,
    RollPitchYaw, keys,
};
use bioglove_core::{ImuId, ImuSample};
use nalgebra::Vector3;
use proptest::prelude::*;

// ---------------------------------------------------------------------------------------------
// Stream generation

/// One item of a generated stream.
#[derive(Debug, Clone)]
enum Item {
    Frame(ImuSample),
    Ack(Ack),
}

fn vec3(limit: f64) -> impl Strategy<Value = Vector3<f64>> {
    [-limit..=limit, -limit..=limit, -limit..=limit].prop_map(|[x, y, z]| Vector3::new(x, y, z))
}

/// Values within the glove's full scales (±2 g, ±2000 °/s, ±48 000 mG).
fn sample(imu: ImuId) -> impl Strategy<Value = ImuSample> {
    (vec3(2.0), vec3(2000.0), vec3(48_000.0)).prop_map(move |(accel_g, gyro_dps, mag_mg)| {
        ImuSample {
            imu,
            t_s: 0.0,
            accel_g,
            gyro_dps,
            mag_mg,
        }
    })
}

/// Loops of hand + arm frames, with an answer now and then between frames.
fn stream() -> impl Strategy<Value = Vec<Item>> {
    let looped = (
        sample(ImuId::Hand),
        sample(ImuId::Arm),
        prop::option::weighted(0.15, ack()),
    );
    prop::collection::vec(looped, 0..40).prop_map(|loops| {
        let mut items = Vec::new();
        for (hand, arm, ack) in loops {
            items.push(Item::Frame(hand));
            items.push(Item::Frame(arm));
            if let Some(ack) = ack {
                items.push(Item::Ack(ack));
            }
        }
        items
    })
}

fn ack() -> impl Strategy<Value = Ack> {
    prop::sample::select(Ack::ALL.to_vec())
}

fn encode(items: &[Item]) -> Vec<u8> {
    let mut out = Vec::new();
    for item in items {
        match item {
            Item::Frame(s) => encode_sample(s, &mut out),
            Item::Ack(a) => encode_ack(*a, &mut out),
        }
    }
    out
}

/// Cut `bytes` at the given positions (taken modulo the length, any order, repeats allowed).
fn split<'a>(bytes: &'a [u8], cuts: &[usize]) -> Vec<&'a [u8]> {
    let mut at: Vec<usize> = cuts.iter().map(|c| c % (bytes.len() + 1)).collect();
    at.push(0);
    at.push(bytes.len());
    at.sort_unstable();
    at.windows(2).map(|w| &bytes[w[0]..w[1]]).collect()
}

fn decode_chunks(chunks: &[&[u8]]) -> (Vec<Event>, DecoderStats) {
    let mut decoder = Decoder::new();
    let mut events = Vec::new();
    for chunk in chunks {
        decoder.push(chunk, 0.0, &mut events);
    }
    (events, decoder.stats())
}

/// Events with the receive time zeroed, to compare decodings of different chunkings.
fn timeless(events: &[Event]) -> Vec<Event> {
    events
        .iter()
        .map(|e| match e {
            Event::Sample(s) => Event::Sample(ImuSample { t_s: 0.0, ..*s }),
            other => *other,
        })
        .collect()
}

fn assert_close(a: &Vector3<f64>, b: &Vector3<f64>, tol: f64) {
    assert!((a - b).amax() <= tol, "{a:?} vs {b:?} (tolerance {tol})");
}

// ---------------------------------------------------------------------------------------------
// Decoder properties

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn any_split_decodes_to_the_same_events(items in stream(), cuts in prop::collection::vec(any::<usize>(), 0..60)) {
        let bytes = encode(&items);
        let (whole, whole_stats) = decode_chunks(&[&bytes]);
        let (pieces, piece_stats) = decode_chunks(&split(&bytes, &cuts));
        prop_assert_eq!(timeless(&whole), timeless(&pieces));
        prop_assert_eq!(whole_stats, piece_stats);
        // One byte at a time too.
        let singles: Vec<&[u8]> = bytes.chunks(1).collect();
        prop_assert_eq!(timeless(&decode_chunks(&singles).0), timeless(&whole));
    }

    #[test]
    fn encoder_decoder_round_trip_within_quantisation(items in stream()) {
        let bytes = encode(&items);
        let (events, stats) = decode_chunks(&bytes.chunks(20).collect::<Vec<_>>());
        prop_assert_eq!(events.len(), items.len());
        let [tol_g, tol_dps, tol_mg] = FramePrecision::DEFAULT.max_round_trip_error();
        for (item, event) in items.iter().zip(&events) {
            match (item, event) {
                (Item::Frame(sent), Event::Sample(got)) => {
                    prop_assert_eq!(sent.imu, got.imu);
                    // A hair over half a unit: the decimal text is rounded, then parsed.
                    assert_close(&sent.accel_g, &got.accel_g, tol_g * 1.000_001);
                    assert_close(&sent.gyro_dps, &got.gyro_dps, tol_dps * 1.000_001);
                    assert_close(&sent.mag_mg, &got.mag_mg, tol_mg * 1.000_001);
                }
                (Item::Ack(sent), Event::Ack(got)) => prop_assert_eq!(sent, got),
                (item, event) => prop_assert!(false, "{:?} decoded as {:?}", item, event),
            }
        }
        let acks = items.iter().filter(|i| matches!(i, Item::Ack(_))).count() as u64;
        prop_assert_eq!(stats.acks, acks);
        prop_assert_eq!(stats.frames, items.len() as u64 - acks);
        prop_assert_eq!((stats.malformed, stats.dropped, stats.discarded_bytes, stats.out_of_range), (0, 0, 0, 0));
        prop_assert_eq!(stats.bytes, bytes.len() as u64);
    }

    #[test]
    fn garbage_never_panics_and_memory_stays_capped(
        garbage in prop::collection::vec(any::<u8>(), 0..4000),
        cuts in prop::collection::vec(any::<usize>(), 0..100),
    ) {
        let mut decoder = Decoder::new();
        let mut events = Vec::new();
        for chunk in split(&garbage, &cuts) {
            decoder.push(chunk, 1.0, &mut events);
            prop_assert!(decoder.pending_bytes() <= MAX_FRAME_LEN);
        }
        let s = decoder.stats();
        prop_assert_eq!(s.bytes, garbage.len() as u64);
        prop_assert_eq!(s.frames + s.acks, events.len() as u64);
        // Every byte is in a frame, an answer, the discard count or the pending buffer; a
        // frame is at least 19 bytes (`*0;0;0;0;0;0;0;0;0#`), an answer 4.
        prop_assert!(s.frames * 19 + s.acks * 4 + s.discarded_bytes + decoder.pending_bytes() as u64 <= s.bytes);
        for e in &events {
            if let Event::Sample(x) = e {
                prop_assert!(x.accel_g.iter().chain(x.gyro_dps.iter()).chain(x.mag_mg.iter()).all(|v| v.is_finite()));
            }
        }
    }

    #[test]
    fn decoder_recovers_after_garbage(garbage in prop::collection::vec(any::<u8>(), 0..300), items in stream()) {
        let clean = encode(&items);
        let (expected, _) = decode_chunks(&[&clean]);
        let dirty = [garbage.as_slice(), &clean].concat();
        let (events, _) = decode_chunks(&dirty.chunks(20).collect::<Vec<_>>());
        // Whatever the garbage left pending, the first start character of the clean stream
        // ends it, so the clean stream's events come out whole at the end.
        prop_assert!(events.len() >= expected.len());
        prop_assert_eq!(timeless(&events[events.len() - expected.len()..]), timeless(&expected));
    }

    #[test]
    fn each_corrupted_frame_counts_once_as_malformed(
        items in stream(),
        corrupt in prop::collection::vec((any::<bool>(), any::<prop::sample::Index>()), 80),
    ) {
        let mut bytes = Vec::new();
        let mut corrupted = 0u64;
        let mut frames = 0u64;
        for (i, item) in items.iter().enumerate() {
            let mut one = encode(std::slice::from_ref(item));
            if let (Item::Frame(_), (true, at)) = (item, corrupt[i % corrupt.len()]) {
                // Alternate two faults: a missing separator (8 fields) and a letter in a number.
                if i % 2 == 0 {
                    let semis: Vec<usize> = (0..one.len()).filter(|&k| one[k] == b';').collect();
                    one.remove(*at.get(&semis));
                } else {
                    let digits: Vec<usize> = (0..one.len()).filter(|&k| one[k].is_ascii_digit()).collect();
                    one[*at.get(&digits)] = b'x';
                }
                corrupted += 1;
            } else if let Item::Frame(_) = item {
                frames += 1;
            }
            bytes.extend(one);
        }
        let (_, stats) = decode_chunks(&bytes.chunks(20).collect::<Vec<_>>());
        prop_assert_eq!(stats.malformed, corrupted);
        prop_assert_eq!(stats.frames, frames);
        prop_assert_eq!(stats.dropped, 0);
    }

    #[test]
    fn lost_frames_are_inferred_from_repeated_start_characters(
        items in stream(),
        lost in prop::collection::vec(any::<bool>(), 80),
    ) {
        let frames: Vec<&ImuSample> = items.iter().filter_map(|i| match i { Item::Frame(s) => Some(s), _ => None }).collect();
        let kept: Vec<&ImuSample> = frames.iter().enumerate().filter(|(i, _)| !lost[i % lost.len()]).map(|(_, s)| *s).collect();
        let mut bytes = Vec::new();
        for s in &kept {
            encode_sample(s, &mut bytes);
        }
        let expected = kept.windows(2).filter(|w| w[0].imu == w[1].imu).count() as u64;
        let (_, stats) = decode_chunks(&bytes.chunks(20).collect::<Vec<_>>());
        prop_assert_eq!(stats.dropped, expected);
        prop_assert_eq!(stats.frames, kept.len() as u64);
    }
}

#[test]
fn answers_between_frames_and_split_across_notifications_are_recognised() {
    let mut bytes = Vec::new();
    let z = Vector3::zeros();
    let s = ImuSample {
        imu: ImuId::Hand,
        t_s: 0.0,
        accel_g: z,
        gyro_dps: z,
        mag_mg: z,
    };
    encode_sample(&s, &mut bytes);
    bytes.extend_from_slice(b"\r\nACK1\r\n");
    encode_sample(
        &ImuSample {
            imu: ImuId::Arm,
            ..s
        },
        &mut bytes,
    );
    bytes.extend_from_slice(b"AACK2ACKACK3ACK4");
    let mut decoder = Decoder::new();
    let mut events = Vec::new();
    for (i, chunk) in bytes.chunks(3).enumerate() {
        decoder.push(chunk, i as f64, &mut events);
    }
    let acks: Vec<Ack> = events
        .iter()
        .filter_map(|e| match e {
            Event::Ack(a) => Some(*a),
            _ => None,
        })
        .collect();
    assert_eq!(acks, [Ack::Ack1, Ack::Ack2, Ack::Ack3]);
    assert!(matches!(
        events[0],
        Event::Sample(ImuSample {
            imu: ImuId::Hand,
            ..
        })
    ));
    assert!(matches!(
        events[2],
        Event::Sample(ImuSample {
            imu: ImuId::Arm,
            ..
        })
    ));
    let stats = decoder.stats();
    // Line ends (4), the stray `A`, the incomplete `ACK`, and `ACK4` (4, not an answer).
    assert_eq!(stats.discarded_bytes, 4 + 1 + 3 + 4);
    assert_eq!((stats.frames, stats.acks, stats.malformed), (2, 3, 0));
}

#[test]
fn malformed_frames_of_each_kind_are_counted() {
    let stream: &[u8] = b"*1;2;3;4;5;6;7;8#\
        +1;2;3;4;5;6;7;8;9;10#\
        *1;2;3;4;5;6;7;8;nan#\
        +1;2;3;4;;6;7;8;9#\
        *1;2;3;4;5;6;7;8;1e999#\
        +1;2;3;4;5;6;7;8;9#";
    let (events, stats) = decode_chunks(&[stream]);
    assert_eq!(events.len(), 1);
    assert_eq!(stats.malformed, 5);
    assert_eq!(stats.frames, 1);
    assert_eq!(stats.dropped, 0);
}

// ---------------------------------------------------------------------------------------------
// Raw log

fn angles() -> impl Strategy<Value = RollPitchYaw> {
    (-180.0..180.0f64, -90.0..90.0f64, -180.0..180.0f64).prop_map(
        |(roll_deg, pitch_deg, yaw_deg)| RollPitchYaw {
            roll_deg,
            pitch_deg,
            yaw_deg,
        },
    )
}

fn records() -> impl Strategy<Value = Vec<RawLogRecord>> {
    let imu = prop::sample::select(ImuId::BOTH.to_vec());
    let one = (imu, 0.0..0.1f64, prop::option::of(angles()));
    prop::collection::vec(one, 0..50)
        .prop_flat_map(|specs| {
            let samples: Vec<_> = specs.iter().map(|(imu, _, _)| sample(*imu)).collect();
            (Just(specs), samples)
        })
        .prop_map(|(specs, samples)| {
            let mut t_s = 1000.0;
            specs
                .into_iter()
                .zip(samples)
                .map(|((_, dt, angles_deg), s)| {
                    t_s += dt;
                    RawLogRecord {
                        sample: ImuSample { t_s, ..s },
                        angles_deg,
                    }
                })
                .collect()
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn raw_log_write_then_parse_round_trips(records in records(), patient in "[A-Za-z0-9 _-]{1,20}") {
        let mut header = RawLogHeader::new();
        header.insert(keys::PATIENT_ID, &patient).unwrap();
        header.insert(keys::LIMB, "right").unwrap();
        let mut bytes = Vec::new();
        let mut writer = RawLogWriter::new(&header, &mut bytes);
        for r in &records {
            writer.record(r, &mut bytes).unwrap();
        }
        let log = RawLog::parse(&bytes, &ParseLimits::DEFAULT).unwrap();
        prop_assert_eq!(&log.header, &header);
        prop_assert_eq!(log.records.len(), records.len());
        let [tol_g, tol_dps, tol_mg] = FramePrecision::DEFAULT.max_round_trip_error();
        for (a, b) in records.iter().zip(&log.records) {
            prop_assert_eq!(a.sample.imu, b.sample.imu);
            prop_assert!((a.sample.t_s - b.sample.t_s).abs() <= 5.1e-7);
            assert_close(&a.sample.accel_g, &b.sample.accel_g, tol_g * 1.000_001);
            assert_close(&a.sample.gyro_dps, &b.sample.gyro_dps, tol_dps * 1.000_001);
            assert_close(&a.sample.mag_mg, &b.sample.mag_mg, tol_mg * 1.000_001);
            match (a.angles_deg, b.angles_deg) {
                (Some(x), Some(y)) => {
                    prop_assert!((x.roll_deg - y.roll_deg).abs() <= 5.1e-5);
                    prop_assert!((x.pitch_deg - y.pitch_deg).abs() <= 5.1e-5);
                    prop_assert!((x.yaw_deg - y.yaw_deg).abs() <= 5.1e-5);
                }
                (None, None) => {}
                other => prop_assert!(false, "angles changed: {:?}", other),
            }
        }
        // Writing what was read gives the same bytes: the format is a fixed point.
        let mut again = Vec::new();
        log.write(&mut again).unwrap();
        prop_assert_eq!(again, bytes);
    }

    #[test]
    fn raw_log_cut_anywhere_reports_truncation_or_parses(records in records(), cut in any::<prop::sample::Index>()) {
        let mut bytes = Vec::new();
        let mut writer = RawLogWriter::new(&RawLogHeader::new(), &mut bytes);
        for r in &records {
            writer.record(r, &mut bytes).unwrap();
        }
        let at = cut.index(bytes.len() + 1);
        let cut_bytes = &bytes[..at];
        match RawLog::parse(cut_bytes, &ParseLimits::DEFAULT) {
            // Only a cut right after a line end leaves a valid log.
            Ok(log) => prop_assert!(at == bytes.len() || bytes[at - 1] == b'\n', "parsed a log cut mid-line ({} records)", log.records.len()),
            Err(RawLogError::Truncated { line }) => prop_assert_eq!(line, cut_bytes.iter().filter(|&&b| b == b'\n').count() + 1),
            Err(RawLogError::NotARawLog) => prop_assert!(at < "bioglove-rawlog 1\n".len()),
            Err(other) => prop_assert!(false, "unexpected error {}", other),
        }
    }

    #[test]
    fn raw_log_parser_never_panics_on_garbage(bytes in prop::collection::vec(any::<u8>(), 0..2000), prefix in any::<bool>()) {
        let input = if prefix { [b"bioglove-rawlog 1\n".as_slice(), &bytes].concat() } else { bytes };
        let limits = ParseLimits { max_bytes: 1 << 20, max_line_len: 200 };
        // Every error (the input is under the size cap) names a line within the input.
        let lines = input.iter().filter(|&&b| b == b'\n').count() + 1;
        let check = |e: RawLogError| -> Result<(), TestCaseError> {
            let text = e.to_string();
            prop_assert!(text.starts_with("line "), "{}", text);
            let n: usize = text.strip_prefix("line ").unwrap().split(':').next().unwrap().parse().unwrap();
            prop_assert!(n >= 1 && n <= lines);
            Ok(())
        };
        match RawLogReader::new(&input, &limits) {
            Ok(reader) => {
                for item in reader {
                    if let Err(e) = item {
                        check(e)?;
                    }
                }
            }
            Err(e) => check(e)?,
        }
    }

    #[test]
    fn thesis_export_has_the_exact_line_shape(records in records()) {
        let records: Vec<RawLogRecord> = records.into_iter().map(|r| RawLogRecord {
            angles_deg: Some(r.angles_deg.unwrap_or(RollPitchYaw { roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 0.0 })),
            ..r
        }).collect();
        let log = RawLog { header: RawLogHeader::new(), records: records.clone(), marks: Vec::new() };
        let mut out = Vec::new();
        log.export_thesis(&mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        prop_assert_eq!(text.lines().count(), records.len());
        prop_assert!(text.is_empty() || text.ends_with('\n'));
        for (line, r) in text.lines().zip(&records) {
            // `*ax;…;mz#roll;pitch;yaw#`: the frame, then exactly three numbers and `#`.
            let hash = line.find('#').unwrap();
            let frame = parse_frame(&line.as_bytes()[..=hash]).unwrap();
            prop_assert_eq!(frame.imu, r.sample.imu);
            let tail = line.get(hash + 1..).unwrap();
            prop_assert!(tail.ends_with('#'));
            let angles: Vec<f64> = tail.strip_suffix('#').unwrap().split(';').map(|x| x.parse().unwrap()).collect();
            let a = r.angles_deg.unwrap();
            prop_assert_eq!(angles.len(), 3);
            prop_assert!((angles[0] - a.roll_deg).abs() <= 5.1e-5);
            prop_assert!((angles[2] - a.yaw_deg).abs() <= 5.1e-5);
            prop_assert!(!line.contains(' '));
        }
    }
}

#[test]
fn thesis_export_matches_the_thesis_example_shape() {
    let s = ImuSample {
        imu: ImuId::Arm,
        t_s: 3.0,
        accel_g: Vector3::new(-0.98, 0.01, 0.12),
        gyro_dps: Vector3::new(1.25, -3.5, 0.0),
        mag_mg: Vector3::new(230.0, -12.5, 401.75),
    };
    let a = RollPitchYaw {
        roll_deg: -10.25,
        pitch_deg: 45.0,
        yaw_deg: 179.5,
    };
    let log = RawLog {
        header: RawLogHeader::new(),
        records: vec![RawLogRecord {
            sample: s,
            angles_deg: Some(a),
        }],
        marks: Vec::new(),
    };
    let mut out = Vec::new();
    log.export_thesis(&mut out).unwrap();
    assert_eq!(
        String::from_utf8(out).unwrap(),
        "+-0.9800;0.0100;0.1200;1.25;-3.50;0.00;230.00;-12.50;401.75#-10.2500;45.0000;179.5000#\n"
    );
}

// ---------------------------------------------------------------------------------------------
// Calibration exchange

/// What a driver saw: bytes written with their times, and how it ended.
struct Run {
    sent: Vec<(f64, u8)>,
    outcome: CalibrationAction,
    end_s: f64,
    dispositions: Vec<AckDisposition>,
}

/// Drive an exchange the way the browser or the bridge would, with scripted answers
/// `(time, answer)`, until it ends or `horizon_s` passes.
fn drive(cal: &mut CalibrationExchange, answers: &[(f64, Ack)], horizon_s: f64) -> Run {
    let mut now_s = 0.0;
    let mut pending: Vec<(f64, Ack)> = answers.to_vec();
    pending.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut run = Run {
        sent: Vec::new(),
        outcome: CalibrationAction::Wait { until_s: 0.0 },
        end_s: 0.0,
        dispositions: Vec::new(),
    };
    for _ in 0..10_000 {
        while pending.first().is_some_and(|(t, _)| *t <= now_s) {
            let (_, ack) = pending.remove(0);
            run.dispositions.push(cal.on_ack(ack, now_s));
        }
        match cal.poll(now_s) {
            CalibrationAction::SendByte(b) => run.sent.push((now_s, b)),
            CalibrationAction::Wait { until_s } => {
                assert!(until_s > now_s, "wait must move time forward");
                let next = pending.first().map_or(until_s, |(t, _)| t.min(until_s));
                if next > horizon_s {
                    run.outcome = CalibrationAction::Wait { until_s };
                    run.end_s = now_s;
                    return run;
                }
                now_s = next;
            }
            done => {
                run.outcome = done;
                run.end_s = now_s;
                return run;
            }
        }
    }
    panic!("driver did not settle");
}

#[test]
fn calibration_success_path() {
    let mut cal = CalibrationExchange::new(CalibrationConfig::THESIS);
    let answers = [(0.25, Ack::Ack1), (19.25, Ack::Ack2), (38.3, Ack::Ack3)];
    let run = drive(&mut cal, &answers, 100.0);
    assert_eq!(run.outcome, CalibrationAction::Finished);
    let bytes: Vec<u8> = run.sent.iter().map(|(_, b)| *b).collect();
    assert_eq!(bytes, b"cal");
    assert_eq!(run.dispositions, [AckDisposition::Accepted; 3]);
    assert_eq!(cal.phase(), CalibrationPhase::Finished);
    assert!((run.end_s - 38.3).abs() < 1e-9);
    assert_eq!(cal.progress(run.end_s).fraction, 1.0);
}

#[test]
fn calibration_progress_reports_phase_and_seconds_left() {
    let mut cal = CalibrationExchange::new(CalibrationConfig::THESIS);
    drive(&mut cal, &[(0.25, Ack::Ack1)], 5.0);
    let p = cal.progress(5.25);
    assert_eq!(p.phase, CalibrationPhase::Hand);
    assert!((p.remaining_s - 14.0).abs() < 1e-9);
    assert!((p.fraction - 0.5 * 5.0 / 19.0).abs() < 1e-9);
    cal.on_ack(Ack::Ack2, 20.0);
    let p = cal.progress(29.5);
    assert_eq!(p.phase, CalibrationPhase::Arm);
    assert!((p.remaining_s - 9.5).abs() < 1e-9);
    assert!((p.fraction - (0.5 + 0.5 * 9.5 / 19.0)).abs() < 1e-9);
    // Overdue: no negative seconds, no fraction past the phase.
    let p = cal.progress(45.0);
    assert_eq!((p.remaining_s, p.fraction), (0.0, 1.0));
}

#[test]
fn calibration_retries_then_fails_without_ack1() {
    let mut cal = CalibrationExchange::new(CalibrationConfig::THESIS);
    let run = drive(&mut cal, &[], 100.0);
    assert_eq!(
        run.outcome,
        CalibrationAction::Failed(CalibrationFailure::NoAck1 { attempts: 10 })
    );
    let bytes: Vec<u8> = run.sent.iter().map(|(_, b)| *b).collect();
    assert_eq!(bytes, b"cal".repeat(10));
    // Attempts start 1 s apart, characters 0.1 s apart.
    for (k, attempt) in run.sent.chunks(3).enumerate() {
        assert!(
            (attempt[0].0 - k as f64).abs() < 1e-9,
            "attempt {k} at {}",
            attempt[0].0
        );
        assert!((attempt[1].0 - attempt[0].0 - 0.1).abs() < 1e-9);
        assert!((attempt[2].0 - attempt[1].0 - 0.1).abs() < 1e-9);
    }
    // Gives up 1 s after the last attempt started.
    assert!((run.end_s - 10.0).abs() < 1e-9);
    assert_eq!(cal.progress(10.0).attempts, 10);
}

#[test]
fn calibration_stops_sending_at_ack1_even_mid_command() {
    let mut cal = CalibrationExchange::new(CalibrationConfig::THESIS);
    // ACK1 answers the second attempt while its characters are still going out.
    let run = drive(
        &mut cal,
        &[(1.15, Ack::Ack1), (20.0, Ack::Ack2), (39.0, Ack::Ack3)],
        100.0,
    );
    assert_eq!(run.outcome, CalibrationAction::Finished);
    let bytes: Vec<u8> = run.sent.iter().map(|(_, b)| *b).collect();
    assert_eq!(bytes, b"calca");
}

#[test]
fn calibration_times_out_in_each_phase() {
    // Hand phase: ACK2 never comes.
    let mut cal = CalibrationExchange::new(CalibrationConfig::THESIS);
    let run = drive(&mut cal, &[(0.3, Ack::Ack1)], 100.0);
    assert_eq!(
        run.outcome,
        CalibrationAction::Failed(CalibrationFailure::Timeout {
            waiting_for: Ack::Ack2
        })
    );
    assert!((run.end_s - 30.3).abs() < 1e-9);
    // Arm phase: ACK3 never comes.
    let mut cal = CalibrationExchange::new(CalibrationConfig::THESIS);
    let run = drive(&mut cal, &[(0.3, Ack::Ack1), (19.0, Ack::Ack2)], 100.0);
    assert_eq!(
        run.outcome,
        CalibrationAction::Failed(CalibrationFailure::Timeout {
            waiting_for: Ack::Ack3
        })
    );
    assert!((run.end_s - 49.0).abs() < 1e-9);
    // Late answers change nothing.
    assert_eq!(cal.on_ack(Ack::Ack3, 60.0), AckDisposition::Ignored);
    assert_eq!(cal.phase(), CalibrationPhase::Failed);
}

#[test]
fn calibration_handles_answers_out_of_order() {
    let mut cal = CalibrationExchange::new(CalibrationConfig::THESIS);
    // Stale ACK2/ACK3 before ACK1 are ignored; sending goes on.
    let answers = [
        (0.05, Ack::Ack2),
        (0.06, Ack::Ack3),
        (0.5, Ack::Ack1),
        (0.6, Ack::Ack1),  // duplicate
        (19.5, Ack::Ack3), // ACK2 lost
    ];
    let run = drive(&mut cal, &answers, 100.0);
    assert_eq!(run.outcome, CalibrationAction::Finished);
    assert_eq!(
        run.dispositions,
        [
            AckDisposition::Ignored,
            AckDisposition::Ignored,
            AckDisposition::Accepted,
            AckDisposition::Ignored,
            AckDisposition::AcceptedAfterLoss,
        ]
    );
    assert_eq!((cal.ignored_acks(), cal.lost_acks()), (3, 1));
    let bytes: Vec<u8> = run.sent.iter().map(|(_, b)| *b).collect();
    assert_eq!(bytes, b"cal");
    // An ACK2 in the arm phase is a duplicate too.
    let mut cal = CalibrationExchange::new(CalibrationConfig::THESIS);
    drive(&mut cal, &[(0.3, Ack::Ack1), (19.0, Ack::Ack2)], 20.0);
    assert_eq!(cal.on_ack(Ack::Ack2, 21.0), AckDisposition::Ignored);
    assert_eq!(cal.on_ack(Ack::Ack1, 21.0), AckDisposition::Ignored);
    assert_eq!(cal.phase(), CalibrationPhase::Arm);
}

proptest! {
    #[test]
    fn calibration_keeps_its_spacing_whatever_the_poll_times(gaps in prop::collection::vec(0.0..0.7f64, 1..400)) {
        let cfg = CalibrationConfig::THESIS;
        let mut cal = CalibrationExchange::new(cfg);
        let mut now_s = 0.0;
        let mut sent: Vec<(f64, u8)> = Vec::new();
        let mut failed_at = None;
        for gap in gaps {
            now_s += gap;
            match cal.poll(now_s) {
                CalibrationAction::SendByte(b) => sent.push((now_s, b)),
                CalibrationAction::Failed(_) => { failed_at.get_or_insert(now_s); }
                _ => {}
            }
        }
        for w in sent.windows(2) {
            prop_assert!(w[1].0 - w[0].0 >= cfg.char_interval_s - 1e-9);
        }
        for (k, attempt) in sent.chunks(3).enumerate() {
            let bytes: Vec<u8> = attempt.iter().map(|(_, b)| *b).collect();
            prop_assert_eq!(&bytes[..], &b"cal"[..bytes.len()]);
            if k > 0 {
                prop_assert!(attempt[0].0 - sent[3 * (k - 1)].0 >= cfg.retry_interval_s - 1e-9);
            }
        }
        prop_assert!(sent.len() <= 30);
        if let Some(t) = failed_at {
            prop_assert_eq!(sent.len(), 30);
            prop_assert!(t >= 10.0 - 1e-9);
        }
    }
}
