//! The guided mounting calibration in an evaluation session, on simulated recordings: the
//! procedure's steps on the receive-time clock, its outcome, and a replay of the raw log.

use bioglove_core::protocol::{Decoder, Event};
use bioglove_core::session::{EvaluationSession, EvaluationSetup, Maxima, MountingProcedure};
use bioglove_core::wrist::{CalibrationPhase, MountingError, mounting, nominal_mount};
use bioglove_core::{ImuId, Limb, Placement};
use bioglove_sim::kinematics::{misalignment, random_misalignment};
use bioglove_sim::{Motion, Pose, Scenario, SensorModel, SimConfig, Simulation, simulate};

/// When the recordings start the procedure, seconds.
const START_S: f64 = 4.0;

fn session() -> EvaluationSession {
    EvaluationSession::new(
        EvaluationSetup::new("P-0042", Limb::Right, Placement::Top),
        1_765_000_000_000,
    )
    .unwrap()
}

fn misaligned(seed: u64) -> SimConfig {
    SimConfig {
        misalignment_deg: random_misalignment(seed, 15.0),
        sensor: SensorModel::IDEAL,
        ..SimConfig::ideal(seed)
    }
}

/// The simulation through a session, the procedure started (when `start`) at the first
/// sample received at [`START_S`] or later, and cancelled at `cancel_s` if given.
fn record(sim: &Simulation, start: bool, cancel_s: Option<f64>) -> EvaluationSession {
    let mut session = session();
    let mut decoder = Decoder::new();
    let mut events = Vec::new();
    let (mut started, mut cancelled) = (!start, cancel_s.is_none());
    for n in &sim.notifications {
        events.clear();
        decoder.push(&n.bytes, n.receive_t_s, &mut events);
        for event in &events {
            session.push_event(event);
            if let Event::Sample(s) = event {
                if !started && s.t_s >= START_S {
                    session.start_mounting_calibration(s.t_s).unwrap();
                    started = true;
                }
                if !cancelled && cancel_s.is_some_and(|c| s.t_s >= c) {
                    session.cancel_mounting_calibration();
                    cancelled = true;
                }
            }
        }
    }
    session
}

/// The truth's largest flexion and extension (positive degrees).
fn truth_flexion(sim: &Simulation) -> (f64, f64) {
    sim.truth.iter().fold((0.0_f64, 0.0_f64), |(f, e), r| {
        (
            f.max(r.flexion_extension_deg),
            e.max(-r.flexion_extension_deg),
        )
    })
}

fn flexion_error(m: &Maxima, truth: (f64, f64)) -> f64 {
    (m.flexion_deg - truth.0)
        .abs()
        .max((m.extension_deg - truth.1).abs())
}

#[test]
fn a_guided_calibration_finds_15_degree_mounts_and_starts_new_maxima() {
    let scenario = Scenario::mounting_calibration_then_flexion(START_S);
    for seed in [3, 11] {
        let config = misaligned(seed);
        let sim = simulate(&scenario, &config).unwrap();
        let calibrated = record(&sim, true, None);
        let Some(MountingProcedure::Succeeded {
            calibration,
            hand_from_nominal_deg,
            arm_from_nominal_deg,
        }) = calibrated.mounting_procedure().cloned()
        else {
            panic!("seed {seed}: {:?}", calibrated.mounting_procedure());
        };
        for (imu, from_nominal) in [
            (ImuId::Hand, hand_from_nominal_deg),
            (ImuId::Arm, arm_from_nominal_deg),
        ] {
            let truth = nominal_mount(imu, Placement::Top)
                * misalignment(config.misalignment_deg[imu.index()]);
            let off = calibration.mount(imu).angle_to(&truth).to_degrees();
            assert!(
                off < 5.0,
                "seed {seed} {imu:?}: {off}° from the simulated mount"
            );
            assert!(
                (from_nominal - 15.0).abs() < 5.0,
                "{imu:?}: {from_nominal}°"
            );
        }
        assert!(calibrated.quality().mounting_calibrated);
        // The maxima began again after the procedure: its ±20° deviation is not in them.
        let m = calibrated.maxima();
        assert!(m.ulnar_deg < 8.0 && m.radial_deg < 8.0, "{m:?}");
        let truth = truth_flexion(&sim);
        assert!(truth.0 > 55.0 && truth.1 > 45.0, "{truth:?}");
        let with = flexion_error(&m, truth);
        assert!(with < 4.0, "seed {seed}: {m:?} vs {truth:?}");
        // The same recording on the nominal mounts is measurably worse.
        let plain = record(&sim, false, None);
        assert!(!plain.quality().mounting_calibrated);
        assert!(plain.mounting_procedure().is_none());
        let without = flexion_error(&plain.maxima(), truth);
        assert!(without > with + 1.0, "seed {seed}: {without}° vs {with}°");

        // A replay of the raw log runs the procedure where it was marked, to the same result.
        let mut replayed = session();
        let records = replayed.replay_raw_log(calibrated.raw_log()).unwrap();
        let s = calibrated.stats();
        assert_eq!(records as u64, s.hand_samples + s.arm_samples);
        let Some(MountingProcedure::Succeeded {
            calibration: again, ..
        }) = replayed.mounting_procedure().cloned()
        else {
            panic!("replay: {:?}", replayed.mounting_procedure());
        };
        for imu in ImuId::BOTH {
            let d = again
                .mount(imu)
                .angle_to(&calibration.mount(imu))
                .to_degrees();
            assert!(d < 0.1, "{imu:?}: replay {d}° apart");
        }
        let r = replayed.maxima();
        assert!((r.flexion_deg - m.flexion_deg).abs() < 0.5, "{r:?} {m:?}");
        assert!(
            (r.extension_deg - m.extension_deg).abs() < 0.5,
            "{r:?} {m:?}"
        );
        assert!(replayed.quality().mounting_calibrated);
    }
}

#[test]
fn too_little_motion_fails_and_changes_nothing() {
    // Held still throughout: the motion steps have nothing to find an axis in.
    let still = Scenario::custom(
        "still",
        "thumb-up, still",
        START_S + 20.0,
        Motion::still(Pose::default()),
    );
    let sim = simulate(&still, &misaligned(5)).unwrap();
    let tried = record(&sim, true, None);
    match tried.mounting_procedure() {
        Some(MountingProcedure::Failed { error, message }) => {
            assert_eq!(
                *error,
                MountingError::TooLittleMotion(CalibrationPhase::FlexionExtension)
            );
            assert!(message.contains("too little motion"), "{message}");
        }
        other => panic!("{other:?}"),
    }
    assert!(tried.setup().mounting_calibration.is_none());
    assert!(!tried.quality().mounting_calibrated);
    // Every angle and maximum as without the attempt.
    let plain = record(&sim, false, None);
    assert_eq!(tried.maxima(), plain.maxima());
    assert_eq!(tried.live().angles, plain.live().angles);
}

#[test]
fn a_cancelled_calibration_changes_nothing_and_replays_cancelled() {
    let sim = simulate(
        &Scenario::mounting_calibration_then_flexion(START_S),
        &misaligned(3),
    )
    .unwrap();
    let cancelled = record(&sim, true, Some(START_S + 5.0));
    assert_eq!(
        cancelled.mounting_procedure(),
        Some(&MountingProcedure::Cancelled)
    );
    assert!(!cancelled.quality().mounting_calibrated);
    let plain = record(&sim, false, None);
    assert_eq!(cancelled.maxima(), plain.maxima());
    let mut replayed = session();
    replayed.replay_raw_log(cancelled.raw_log()).unwrap();
    assert_eq!(
        replayed.mounting_procedure(),
        Some(&MountingProcedure::Cancelled)
    );
    assert!(!replayed.quality().mounting_calibrated);
}

#[test]
fn the_procedure_reports_its_steps_while_it_runs() {
    let sim = simulate(
        &Scenario::mounting_calibration_then_flexion(START_S),
        &misaligned(3),
    )
    .unwrap();
    let mut session = session();
    assert!(
        session.start_mounting_calibration(0.0).is_err(),
        "no sample yet"
    );
    let mut decoder = Decoder::new();
    let mut events = Vec::new();
    let mut phases = Vec::new();
    for n in &sim.notifications {
        events.clear();
        decoder.push(&n.bytes, n.receive_t_s, &mut events);
        for event in &events {
            session.push_event(event);
        }
        if phases.is_empty() && n.receive_t_s >= START_S {
            session.start_mounting_calibration(n.receive_t_s).unwrap();
        }
        if let Some(MountingProcedure::Running(p)) = session.mounting_procedure() {
            if phases.last() != Some(&p.phase) {
                phases.push(p.phase);
            }
            assert!(
                p.phase_left_s >= 0.0
                    && p.left_s <= mounting::DURATION_S
                    && (0.0..=1.0).contains(&p.done)
            );
        }
    }
    assert_eq!(
        phases,
        [
            CalibrationPhase::Neutral,
            CalibrationPhase::FlexionExtension,
            CalibrationPhase::Deviation,
            CalibrationPhase::Pronation
        ]
    );
}

#[test]
fn a_press_after_the_latest_sample_is_marked_at_the_press_and_the_log_stays_readable() {
    use bioglove_core::rawlog::{ParseLimits, RawLog, marks};
    let sim = simulate(
        &Scenario::mounting_calibration_then_flexion(START_S),
        &misaligned(3),
    )
    .unwrap();
    let mut session = session();
    let mut decoder = Decoder::new();
    let mut events = Vec::new();
    let mut pressed_at = None;
    for n in &sim.notifications {
        events.clear();
        // Once pressed, the next notifications carry a time before the press (a clock that
        // went back): they are kept at the press's time.
        let t = match pressed_at {
            Some(p) if n.receive_t_s < p => n.receive_t_s - 0.5,
            _ => n.receive_t_s,
        };
        decoder.push(&n.bytes, t, &mut events);
        events.iter().for_each(|e| session.push_event(e));
        if pressed_at.is_none() && n.receive_t_s >= START_S {
            pressed_at = Some(n.receive_t_s + 0.2);
            session
                .start_mounting_calibration(n.receive_t_s + 0.2)
                .unwrap();
        }
    }
    let pressed_at = pressed_at.unwrap();
    assert!(session.stats().clock_went_back > 0);
    let log = RawLog::parse(session.raw_log(), &ParseLimits::DEFAULT).unwrap();
    let s = session.stats();
    assert_eq!(log.records.len() as u64, s.hand_samples + s.arm_samples);
    assert_eq!(log.marks.len(), 1);
    assert_eq!(log.marks[0].name, marks::MOUNTING_CALIBRATION_START);
    assert!((log.marks[0].t_s - pressed_at).abs() < 1e-6);
    assert!(matches!(
        session.mounting_procedure(),
        Some(MountingProcedure::Succeeded { .. })
    ));
}
