//! Evaluation sessions driven by synthetic glove streams with known angles.

use bioglove_core::fusion::FilterConfig;
use bioglove_core::protocol::{Ack, Event};
use bioglove_core::rawlog::{ParseLimits, RawLog, keys};
use bioglove_core::rigidity::{WINDOW_SAMPLES, analyse_window};
use bioglove_core::session::{
    EvaluationSession, EvaluationSetup, Methodology, Movement, Pair, PairMode, SessionError,
    Targets, Warning,
};
use bioglove_core::wrist::model::{self, ArmPosture};
use bioglove_core::wrist::{AngleMethod, HeadingSource, Mounting, WristAngles};
use bioglove_core::{DeviceProfile, ImuId, ImuSample, Limb, Placement};
use nalgebra::{UnitQuaternion, Vector3};

const DT: f64 = 1.0 / 22.0;
/// Earth field in NWU, mG: north and down.
const FIELD: Vector3<f64> = Vector3::new(220.0, 0.0, -420.0);
/// 2024-03-05 10:20:30 UTC.
const START_MS: i64 = 1_709_634_030_000;

/// One pose per glove loop.
#[derive(Clone, Copy)]
struct Pose {
    posture: ArmPosture,
    angles: WristAngles,
}

fn pose(heading: f64, elevation: f64, f: f64, u: f64, p: f64) -> Pose {
    Pose {
        posture: ArmPosture::new(heading, elevation),
        angles: WristAngles::new(f, u, p),
    }
}

/// The hand and arm samples of a sequence of loop poses: a still glove between loops
/// (gravity only), gyro from the rotation since the previous loop, hand frame first.
fn stream(limb: Limb, placement: Placement, poses: &[Pose]) -> Vec<ImuSample> {
    let mounting = Mounting::new(limb, placement);
    let mapping = DeviceProfile::GLOVE.mag_axes;
    let sensors = |p: &Pose| {
        let seg = model::segments(limb, p.posture, p.angles);
        [
            mounting.sensor_from_segment(ImuId::Hand, &seg.hand),
            mounting.sensor_from_segment(ImuId::Arm, &seg.arm),
        ]
    };
    let mut out = Vec::new();
    let mut previous: Option<[UnitQuaternion<f64>; 2]> = None;
    for (k, p) in poses.iter().enumerate() {
        let now = sensors(p);
        for imu in ImuId::BOTH {
            let q = now[imu.index()];
            let gyro = match previous {
                Some(prev) => (prev[imu.index()].inverse() * q).scaled_axis() / DT,
                None => Vector3::zeros(),
            };
            out.push(ImuSample {
                imu,
                t_s: k as f64 * DT + if imu == ImuId::Arm { 0.002 } else { 0.0 },
                accel_g: q.inverse() * Vector3::z(),
                gyro_dps: gyro.map(f64::to_degrees),
                mag_mg: mapping.to_wire_axes(q.inverse() * FIELD),
            });
        }
        previous = Some(now);
    }
    out
}

/// A ramp of `n` loops from pose `a` to pose `b` (componentwise linear).
fn ramp(a: Pose, b: Pose, n: usize) -> Vec<Pose> {
    (1..=n)
        .map(|i| {
            let t = i as f64 / n as f64;
            let l = |x: f64, y: f64| x + (y - x) * t;
            pose(
                l(a.posture.heading_deg, b.posture.heading_deg),
                l(a.posture.elevation_deg, b.posture.elevation_deg),
                l(
                    a.angles.flexion_extension_deg,
                    b.angles.flexion_extension_deg,
                ),
                l(a.angles.radial_ulnar_deg, b.angles.radial_ulnar_deg),
                l(
                    a.angles.pronation_supination_deg,
                    b.angles.pronation_supination_deg,
                ),
            )
        })
        .collect()
}

fn hold(p: Pose, n: usize) -> Vec<Pose> {
    vec![p; n]
}

fn session(limb: Limb, placement: Placement, method: AngleMethod) -> EvaluationSession {
    let mut setup = EvaluationSetup::new("P-17", limb, placement);
    setup.method = method;
    EvaluationSession::new(setup, START_MS).unwrap()
}

fn feed(s: &mut EvaluationSession, samples: &[ImuSample]) {
    for sample in samples {
        s.push(sample);
    }
}

/// Flexion to 60°, back, extension to 50°, back, palm down; then ulnar 25°, radial 15°.
fn flexion_and_deviation_sweep() -> Vec<Pose> {
    let base = pose(30.0, 0.0, 0.0, 0.0, 90.0);
    let mut poses = hold(base, 20);
    for (f, u) in [
        (60.0, 0.0),
        (0.0, 0.0),
        (-50.0, 0.0),
        (0.0, 0.0),
        (0.0, 25.0),
        (0.0, 0.0),
        (0.0, -15.0),
        (0.0, 0.0),
    ] {
        let from = *poses.last().unwrap();
        // About 15 °/s: slow enough that the filter's lag or lead stays well under a degree.
        poses.extend(ramp(from, pose(30.0, 0.0, f, u, 90.0), 90));
        poses.extend(hold(*poses.last().unwrap(), 10));
    }
    poses
}

#[test]
fn maxima_and_percent_of_target_follow_the_movements() {
    for (limb, placement) in [(Limb::Right, Placement::Top), (Limb::Left, Placement::Palm)] {
        for method in [AngleMethod::Anatomical, AngleMethod::Thesis] {
            let mut s = session(limb, placement, method);
            let samples = stream(limb, placement, &flexion_and_deviation_sweep());
            feed(&mut s, &samples);
            let m = s.maxima();
            let ctx = format!("{limb:?} {placement:?} {method:?} {m:?}");
            assert!((m.flexion_deg - 60.0).abs() < 1.5, "{ctx}");
            assert!((m.extension_deg - 50.0).abs() < 1.5, "{ctx}");
            assert!((m.ulnar_deg - 25.0).abs() < 1.5, "{ctx}");
            assert!((m.radial_deg - 15.0).abs() < 1.5, "{ctx}");
            assert!((m.pronation_deg - 90.0).abs() < 1.5, "{ctx}");
            assert!(m.supination_deg < 1.5, "{ctx}");
            assert!(
                (s.percent_of_target(Movement::Flexion) - m.flexion_deg / 80.0 * 100.0).abs()
                    < 1e-9
            );
            assert!(
                (s.percent_of_target(Movement::UlnarDeviation) - m.ulnar_deg / 30.0 * 100.0).abs()
                    < 1e-9
            );
            assert_eq!(s.stats().pairs as usize, samples.len() / 2);
            assert_eq!(s.stats().dropped_frames, 0);
        }
    }
}

#[test]
fn toggle_cycles_live_maximum_and_reset() {
    let (limb, placement) = (Limb::Right, Placement::Top);
    let mut s = session(limb, placement, AngleMethod::Anatomical);
    let base = pose(0.0, 0.0, 0.0, 0.0, 90.0);
    let mut poses = hold(base, 10);
    poses.extend(ramp(base, pose(0.0, 0.0, 40.0, 0.0, 90.0), 60));
    feed(&mut s, &stream(limb, placement, &poses));

    let live = s.live();
    assert_eq!(live.flexion_extension.mode, PairMode::Live);
    assert!(
        (live.flexion_extension.positive.value_deg - 40.0).abs() < 1.5,
        "{live:?}"
    );
    assert_eq!(live.flexion_extension.negative.value_deg, 0.0);
    let flexion_max = s.maxima().flexion_deg;

    // Maximum: frozen, further flexion is not accumulated.
    assert_eq!(s.toggle(Pair::FlexionExtension), PairMode::Maximum);
    let mut more = poses.clone();
    more.extend(ramp(
        *poses.last().unwrap(),
        pose(0.0, 0.0, 70.0, 0.0, 90.0),
        60,
    ));
    more.extend(hold(*more.last().unwrap(), 10));
    let samples = stream(limb, placement, &more);
    feed(&mut s, &samples[poses.len() * 2..]);
    assert_eq!(s.maxima().flexion_deg, flexion_max);
    let shown = s.live().flexion_extension;
    assert_eq!(shown.mode, PairMode::Maximum);
    assert_eq!(shown.positive.value_deg, flexion_max);
    assert!((shown.positive.percent_of_target - flexion_max / 80.0 * 100.0).abs() < 1e-9);
    // The other pairs kept accumulating.
    assert_eq!(s.mode(Pair::PronationSupination), PairMode::Live);
    assert!(s.maxima().pronation_deg > 85.0);

    // Reset: live again with this pair's maxima cleared, others untouched.
    let pronation = s.maxima().pronation_deg;
    assert_eq!(s.toggle(Pair::FlexionExtension), PairMode::Live);
    assert_eq!(s.maxima().flexion_deg, 0.0);
    assert_eq!(s.maxima().pronation_deg, pronation);
    feed(&mut s, &samples[samples.len() - 2..]);
    assert!(
        (s.maxima().flexion_deg - 70.0).abs() < 2.0,
        "{:?}",
        s.maxima()
    );
}

#[test]
fn finished_record_has_the_server_field_names_and_raw_log() {
    let (limb, placement) = (Limb::Left, Placement::Top);
    let mut s = session(limb, placement, AngleMethod::Anatomical);
    let samples = stream(limb, placement, &flexion_and_deviation_sweep());
    feed(&mut s, &samples);
    let done = s.finish(Methodology::Passive, "6f1c2a9e-0000-4000-8000-000000000001");

    let json = serde_json::to_value(&done.record).unwrap();
    let mut names: Vec<&str> = json
        .as_object()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    names.sort_unstable();
    assert_eq!(
        names,
        [
            "client_uuid",
            "date_time",
            "limb",
            "max_extension",
            "max_flexion",
            "max_pronation",
            "max_radial_deviation",
            "max_rigidity_improvement",
            "max_supination",
            "max_ulnar_deviation",
            "methodology",
            "patient_id",
        ]
    );
    assert_eq!(json["methodology"], "passive");
    assert_eq!(json["limb"], "left");
    assert_eq!(json["date_time"], START_MS);
    assert_eq!(json["patient_id"], "P-17");
    assert_eq!(done.record.max_flexion, s.maxima().flexion_deg);
    let back: bioglove_core::session::EvaluationRecord = serde_json::from_value(json).unwrap();
    assert_eq!(back, done.record);

    // Raw log: versioned, timestamped, one record per frame, reads back.
    assert_eq!(done.raw_log_file_name, "P-17 05032024 102030");
    assert!(done.raw_log.starts_with(b"bioglove-rawlog 1\n"));
    let log = RawLog::parse(&done.raw_log, &ParseLimits::DEFAULT).unwrap();
    assert_eq!(log.header.get(keys::PATIENT_ID), Some("P-17"));
    assert_eq!(
        log.header.get(keys::STARTED_UTC),
        Some("2024-03-05T10:20:30Z")
    );
    assert_eq!(log.header.get(keys::LIMB), Some("left"));
    assert_eq!(log.header.get("angle_method"), Some("default"));
    assert_eq!(log.records.len(), samples.len());
    // Times are kept to the microsecond.
    assert!((log.records[3].sample.t_s - samples[3].t_s).abs() < 1e-6);
    assert!(log.records.iter().all(|r| r.angles_deg.is_some()));

    // Thesis export: `*…#roll;pitch;yaw#` / `+…#…#`, alternating, no times.
    let thesis = done.export_thesis().unwrap();
    let text = String::from_utf8(thesis).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), samples.len());
    for (i, line) in lines.iter().enumerate() {
        let start = if i % 2 == 0 { '*' } else { '+' };
        assert!(line.starts_with(start), "{line}");
        assert_eq!(line.matches('#').count(), 2, "{line}");
        assert_eq!(line.matches(';').count(), 10, "{line}");
    }
}

#[test]
fn limb_and_methodology_names_match_their_serde_names() {
    for m in [Methodology::Active, Methodology::Passive] {
        assert_eq!(m.as_str().parse::<Methodology>(), Ok(m));
        assert_eq!(serde_json::to_value(m).unwrap(), m.as_str());
    }
    for l in [Limb::Left, Limb::Right] {
        assert_eq!(l.as_str().parse::<Limb>(), Ok(l));
        assert_eq!(serde_json::to_value(l).unwrap(), l.as_str());
    }
    assert!("Active".parse::<Methodology>().is_err());
    assert!("both".parse::<Limb>().is_err());
}

#[test]
fn dropped_frames_are_counted_and_warned_for_a_while() {
    let (limb, placement) = (Limb::Right, Placement::Top);
    let mut s = session(limb, placement, AngleMethod::Anatomical);
    let samples = stream(limb, placement, &hold(pose(0.0, 0.0, 10.0, 0.0, 90.0), 200));
    // Lose the arm frame of loop 10 and the hand frame of loop 20.
    let kept: Vec<ImuSample> = samples
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != 21 && *i != 40)
        .map(|(_, s)| *s)
        .collect();
    feed(&mut s, &kept[..60]);
    assert_eq!(s.stats().dropped_frames, 2);
    assert!(
        s.warnings().contains(&Warning::FramesDropped { total: 2 }),
        "{:?}",
        s.warnings()
    );
    // Both broken loops formed no pair.
    assert_eq!(s.stats().pairs, 29);
    // More than three seconds later the warning is gone, the count stays.
    feed(&mut s, &kept[60..]);
    assert!(
        !s.warnings()
            .iter()
            .any(|w| matches!(w, Warning::FramesDropped { .. }))
    );
    assert_eq!(s.stats().dropped_frames, 2);

    // A calibration answer restarts the alternation: an arm frame after it is no loss.
    s.push_event(&Event::Ack(Ack::Ack3));
    let last_arm = *kept.last().unwrap();
    s.push_event(&Event::Sample(ImuSample {
        t_s: last_arm.t_s + 0.05,
        ..last_arm
    }));
    assert_eq!(s.stats().dropped_frames, 2);
    assert_eq!(s.stats().acks, 1);
}

#[test]
fn pronation_warnings_for_each_method() {
    let (limb, placement) = (Limb::Right, Placement::Top);
    // Default method: forearm vertical.
    let mut s = session(limb, placement, AngleMethod::Anatomical);
    let mut poses = ramp(
        pose(0.0, 0.0, 0.0, 0.0, 30.0),
        pose(0.0, 89.0, 0.0, 0.0, 30.0),
        60,
    );
    poses.extend(hold(pose(0.0, 89.0, 0.0, 0.0, 30.0), 10));
    feed(&mut s, &stream(limb, placement, &poses));
    assert!(
        s.warnings()
            .contains(&Warning::PronationForearmNearVertical {
                heading: HeadingSource::Held
            }),
        "{:?}",
        s.warnings()
    );
    // The held heading keeps the pronation right.
    assert!(
        (s.live().angles.unwrap().pronation_supination_deg - 30.0).abs() < 2.0,
        "{:?}",
        s.live().angles
    );
    // Not measuring pronation: no pronation warning.
    s.toggle(Pair::PronationSupination);
    assert!(
        !s.warnings()
            .iter()
            .any(|w| matches!(w, Warning::PronationForearmNearVertical { .. }))
    );

    // Thesis method: pronated forearm raised 70°: the arm roll leaves the band.
    let mut s = session(limb, placement, AngleMethod::Thesis);
    let mut poses = ramp(
        pose(0.0, 0.0, 0.0, 0.0, 90.0),
        pose(0.0, 70.0, 0.0, 0.0, 90.0),
        40,
    );
    poses.extend(hold(pose(0.0, 70.0, 0.0, 0.0, 90.0), 10));
    feed(&mut s, &stream(limb, placement, &poses));
    assert!(
        s.warnings().contains(&Warning::PronationArmRollOutOfRange),
        "{:?}",
        s.warnings()
    );
    assert!(!s.warnings().contains(&Warning::GimbalLock));
}

#[test]
fn set_neutral_needs_orientations_and_zeroes_the_pose() {
    let (limb, placement) = (Limb::Left, Placement::Top);
    let mut s = session(limb, placement, AngleMethod::Anatomical);
    assert_eq!(s.set_neutral().unwrap_err(), SessionError::NoOrientationYet);
    // The patient's "neutral" has 8° of flexion and 10° of pronation.
    let poses = hold(pose(45.0, 10.0, 8.0, 0.0, 10.0), 20);
    feed(&mut s, &stream(limb, placement, &poses));
    let before = s.live().angles.unwrap();
    assert!(
        (before.flexion_extension_deg - 8.0).abs() < 0.5
            && (before.pronation_supination_deg - 10.0).abs() < 0.5
    );
    s.set_neutral().unwrap();
    assert!(s.neutral().is_some());
    feed(&mut s, &stream(limb, placement, &poses)[..2]);
    let after = s.live().angles.unwrap();
    assert!(
        after.flexion_extension_deg.abs() < 0.5 && after.pronation_supination_deg.abs() < 0.5,
        "{after:?}"
    );
}

#[test]
fn rigidity_uses_segment_axes_and_flexion_sign() {
    // Passive flexion: 20° flexions in 1 s and slower returns in 2 s, forearm still.
    // The answer: the thesis's analysis of the true flexion rate, per pair.
    let limb = Limb::Right;
    let period = 3.0;
    let f_of = |t: f64| {
        let phase = t % period;
        if phase < 1.0 {
            20.0 * phase
        } else {
            20.0 * (1.0 - (phase - 1.0) / 2.0)
        }
    };
    let loops = WINDOW_SAMPLES + 10;
    let poses: Vec<Pose> = (0..loops)
        .map(|k| pose(0.0, 0.0, f_of(k as f64 * DT), 0.0, 90.0))
        .collect();
    let mut rates = vec![0.0];
    rates.extend((1..WINDOW_SAMPLES).map(|k| {
        let rate = (poses[k].angles.flexion_extension_deg
            - poses[k - 1].angles.flexion_extension_deg)
            / DT;
        rate.max(0.0)
    }));
    let expected = analyse_window(&rates);
    assert!(expected.improvement_percent > 35.0, "{expected:?}");
    // With the sign reversed the slow returns would be scored instead: a different answer.
    let reversed: Vec<f64> = (0..WINDOW_SAMPLES)
        .map(|k| {
            if k == 0 {
                return 0.0;
            }
            ((poses[k - 1].angles.flexion_extension_deg - poses[k].angles.flexion_extension_deg)
                / DT)
                .max(0.0)
        })
        .collect();
    assert!(
        (analyse_window(&reversed).improvement_percent - expected.improvement_percent).abs() > 5.0
    );

    for placement in [Placement::Top, Placement::Palm] {
        let mut s = session(limb, placement, AngleMethod::Anatomical);
        feed(&mut s, &stream(limb, placement, &poses));
        let got = s.maxima().rigidity_improvement_percent;
        assert!(
            (got - expected.improvement_percent).abs() < 1e-6,
            "{placement:?}: {got} vs {expected:?}"
        );
        let live = s.live().rigidity;
        assert_eq!(live.improvement_percent, Some(got));
        assert_eq!(live.pending_samples, 10);
        let record = s.finish(Methodology::Passive, "u");
        assert_eq!(record.record.max_rigidity_improvement, got);
        // Reset through the button.
        s.toggle(Pair::Rigidity);
        s.toggle(Pair::Rigidity);
        assert_eq!(s.maxima().rigidity_improvement_percent, 0.0);
        assert_eq!(s.live().rigidity.improvement_percent, None);
    }
}

#[test]
fn bad_setup_and_bad_samples_are_refused_cleanly() {
    let setup = |id: &str| EvaluationSetup::new(id, Limb::Right, Placement::Top);
    assert!(matches!(
        EvaluationSession::new(setup(""), START_MS),
        Err(SessionError::InvalidPatientId(_))
    ));
    assert!(matches!(
        EvaluationSession::new(setup("a/b"), START_MS),
        Err(SessionError::InvalidPatientId(_))
    ));
    assert!(matches!(
        EvaluationSession::new(setup("P1"), i64::MAX),
        Err(SessionError::InvalidStartTime)
    ));
    let mut bad_targets = setup("P1");
    bad_targets.targets = Targets {
        radial_deg: 0.0,
        ..Targets::default()
    };
    assert_eq!(
        EvaluationSession::new(bad_targets, START_MS).unwrap_err(),
        SessionError::InvalidTarget(Movement::RadialDeviation)
    );

    for filter in [
        FilterConfig::Madgwick { beta: f64::NAN },
        FilterConfig::Madgwick { beta: -0.1 },
        FilterConfig::Mahony {
            kp: 1.0,
            ki: f64::INFINITY,
        },
    ] {
        let mut bad = setup("P1");
        bad.filter = filter;
        assert_eq!(
            EvaluationSession::new(bad, START_MS).unwrap_err(),
            SessionError::InvalidFilterGain
        );
    }
    for profile in [
        DeviceProfile {
            fallback_dt_s: 0.0,
            ..DeviceProfile::GLOVE
        },
        DeviceProfile {
            fallback_dt_s: f64::NAN,
            ..DeviceProfile::GLOVE
        },
        DeviceProfile {
            gyro_full_scale_dps: -2000.0,
            ..DeviceProfile::GLOVE
        },
    ] {
        let mut bad = setup("P1");
        bad.profile = profile;
        assert_eq!(
            EvaluationSession::new(bad, START_MS).unwrap_err(),
            SessionError::InvalidProfile
        );
    }

    let mut s = EvaluationSession::new(setup("P1"), START_MS).unwrap();
    let good = stream(
        Limb::Right,
        Placement::Top,
        &hold(pose(0.0, 0.0, 0.0, 0.0, 90.0), 3),
    );
    let mut nan = good[0];
    nan.gyro_dps.x = f64::NAN;
    s.push(&nan);
    assert_eq!(s.stats().rejected_samples, 1);
    assert!(
        s.warnings()
            .contains(&Warning::SamplesRejected { total: 1 })
    );
    feed(&mut s, &good);
    // A receive time going back is logged at the previous time, not dropped.
    let mut late = good[4];
    late.t_s = 0.0;
    s.push(&late);
    assert_eq!(s.stats().clock_went_back, 1);
    let log = RawLog::parse(s.raw_log(), &ParseLimits::DEFAULT).unwrap();
    assert_eq!(log.records.len(), good.len() + 1);
    assert!((log.records.last().unwrap().sample.t_s - good[5].t_s).abs() < 1e-6);
}

#[test]
fn edited_targets_change_the_percentages() {
    let (limb, placement) = (Limb::Right, Placement::Top);
    let mut s = session(limb, placement, AngleMethod::Anatomical);
    feed(
        &mut s,
        &stream(limb, placement, &flexion_and_deviation_sweep()),
    );
    let flexion = s.maxima().flexion_deg;
    assert!((s.percent_of_target(Movement::Flexion) - flexion / 80.0 * 100.0).abs() < 1e-9);
    s.set_targets(Targets {
        flexion_deg: 60.0,
        ..Targets::default()
    })
    .unwrap();
    assert!((s.percent_of_target(Movement::Flexion) - flexion / 60.0 * 100.0).abs() < 1e-9);
    assert!(
        s.set_targets(Targets {
            ulnar_deg: f64::NAN,
            ..Targets::default()
        })
        .is_err()
    );
    assert_eq!(s.setup().targets.flexion_deg, 60.0);
}

/// The flexion/deviation sweep with the hand IMU's field turned, from loop 300 to loop 600 (ramps
/// of 20 loops), by 20° toward the vertical and 15° about it: unchanged strength.
fn sweep_with_hand_disturbance(limb: Limb, placement: Placement) -> Vec<ImuSample> {
    let mapping = DeviceProfile::GLOVE.mag_axes;
    let mut samples = stream(limb, placement, &flexion_and_deviation_sweep());
    for (i, s) in samples.iter_mut().enumerate() {
        let k = (i / 2) as f64;
        let e = ((k - 300.0) / 20.0).clamp(0.0, 1.0) - ((k - 580.0) / 20.0).clamp(0.0, 1.0);
        if s.imu != ImuId::Hand || e <= 0.0 {
            continue;
        }
        let up = s.accel_g.normalize();
        let m = mapping.to_sensor_axes(s.mag_mg);
        let tilt = UnitQuaternion::from_axis_angle(
            &nalgebra::Unit::new_normalize(up.cross(&m)),
            (20.0 * e).to_radians(),
        );
        let turn = UnitQuaternion::from_axis_angle(
            &nalgebra::Unit::new_normalize(up),
            (15.0 * e).to_radians(),
        );
        s.mag_mg = mapping.to_wire_axes(turn * (tilt * m));
    }
    samples
}

#[test]
fn magnetic_disturbance_of_unchanged_strength_is_rejected_and_warned() {
    let (limb, placement) = (Limb::Right, Placement::Top);
    let magnetic = |w: &[Warning], imu: ImuId| w.contains(&Warning::MagneticDisturbance { imu });
    // Undisturbed: never a warning.
    let clean = stream(limb, placement, &flexion_and_deviation_sweep());
    let mut s = session(limb, placement, AngleMethod::Anatomical);
    for chunk in clean.chunks(40) {
        feed(&mut s, chunk);
        let w = s.warnings();
        assert!(
            !magnetic(&w, ImuId::Hand) && !magnetic(&w, ImuId::Arm),
            "{w:?}"
        );
    }

    let disturbed = sweep_with_hand_disturbance(limb, placement);
    let mut s = session(limb, placement, AngleMethod::Anatomical);
    // Loop 515 is in the 25° ulnar hold, with the disturbance at full strength.
    feed(&mut s, &disturbed[..2 * 516]);
    let w = s.warnings();
    assert!(magnetic(&w, ImuId::Hand), "{w:?}");
    assert!(!magnetic(&w, ImuId::Arm), "{w:?}");
    let deviation = s.live().angles.unwrap().radial_ulnar_deg;
    assert!((deviation - 25.0).abs() < 3.0, "deviation {deviation}°");
    // After the disturbance has gone (loop 600) the warning clears within a few seconds.
    feed(&mut s, &disturbed[2 * 516..]);
    assert!(!magnetic(&s.warnings(), ImuId::Hand), "{:?}", s.warnings());
}

#[test]
fn absurd_but_decodable_frames_are_logged_and_do_not_spoil_the_evaluation() {
    // "1e300" is a number the decoder accepts; such a frame must still reach the raw log, and the
    // orientation and maxima must stay finite afterwards.
    let truth = WristAngles::new(30.0, 0.0, 0.0);
    let poses = hold(pose(0.0, 0.0, 30.0, 0.0, 0.0), 40);
    let good = stream(Limb::Right, Placement::Top, &poses);
    let mut s = session(Limb::Right, Placement::Top, AngleMethod::Anatomical);
    feed(&mut s, &good[..20]);
    let mut absurd = good[20];
    let mut absurd_arm = good[21];
    absurd.gyro_dps = Vector3::new(1e300, -1e300, 1e300);
    absurd_arm.mag_mg *= 1e300;
    absurd_arm.accel_g *= 1e300;
    s.push(&absurd);
    s.push(&absurd_arm);
    feed(&mut s, &good[22..]);
    let log = RawLog::parse(s.raw_log(), &ParseLimits::DEFAULT).unwrap();
    assert_eq!(log.records.len(), good.len());
    assert_eq!(log.records[20].sample.gyro_dps.x, 1e300);
    for imu in ImuId::BOTH {
        assert!((s.orientation(imu).coords.norm() - 1.0).abs() < 1e-9);
    }
    let flexion = s.live().angles.unwrap().flexion_extension_deg;
    assert!(
        (flexion - truth.flexion_extension_deg).abs() < 2.0,
        "flexion {flexion}"
    );
    let record = s.finish(Methodology::Passive, "u").record;
    assert!(record.max_flexion.is_finite() && record.max_flexion < 90.0);
}

#[test]
fn thesis_export_of_a_log_longer_than_the_parse_cap() {
    // About 4.5 hours at 44 frames/s: more than ParseLimits::DEFAULT.max_bytes. The session's
    // own log must still export (the record is built directly, as replaying that long in a test
    // would be slow).
    let mut s = session(Limb::Right, Placement::Top, AngleMethod::Anatomical);
    let samples = stream(
        Limb::Right,
        Placement::Top,
        &hold(pose(0.0, 0.0, 0.0, 0.0, 0.0), 2),
    );
    feed(&mut s, &samples);
    let mut done = s.finish(Methodology::Active, "u");
    let text = String::from_utf8(done.raw_log.clone()).unwrap();
    let (header, records): (Vec<&str>, Vec<&str>) = text
        .split_inclusive('\n')
        .partition(|l| l.starts_with("bioglove-rawlog") || l.starts_with('@'));
    // Repeat the records, all at the last one's time, so times never go back.
    let last_time = records.last().unwrap().split_once(' ').unwrap().0;
    let body: String = records
        .iter()
        .map(|l| format!("{last_time} {}", l.split_once(' ').unwrap().1))
        .collect();
    let copies = ParseLimits::DEFAULT.max_bytes / body.len() + 1;
    let mut fixed = header.concat();
    fixed.reserve(body.len() * copies);
    for _ in 0..copies {
        fixed.push_str(&body);
    }
    done.raw_log = fixed.into_bytes();
    assert!(done.raw_log.len() > ParseLimits::DEFAULT.max_bytes);
    let thesis = done.export_thesis().unwrap();
    assert_eq!(
        thesis.iter().filter(|&&b| b == b'\n').count(),
        samples.len() * copies
    );
}

#[test]
fn a_hand_frame_held_across_a_dropout_is_not_paired() {
    // Straight wrist throughout. The link drops right after a hand frame; when it comes back the
    // forearm has been raised 60°. Pairing the stale hand with the new arm frame would read a
    // wrist angle of about 60° and put it into the maxima.
    let (limb, placement) = (Limb::Right, Placement::Top);
    let shifted = |samples: Vec<ImuSample>, t0: f64| -> Vec<ImuSample> {
        samples
            .into_iter()
            .map(|mut x| {
                x.t_s += t0;
                x
            })
            .collect()
    };
    let level = stream(limb, placement, &hold(pose(0.0, 0.0, 0.0, 0.0, 0.0), 20));
    let raised = shifted(
        stream(limb, placement, &hold(pose(0.0, 60.0, 0.0, 0.0, 0.0), 20)),
        5.0,
    );
    let mut s = session(limb, placement, AngleMethod::Anatomical);
    feed(&mut s, &level);
    // One more hand frame of the level pose, then nothing for 4 s.
    let mut last_hand = level[level.len() - 2];
    last_hand.t_s += DT;
    s.push(&last_hand);
    // The first loop after the dropout lost its hand frame: the arm frame comes first.
    feed(&mut s, &raised[1..]);
    let m = s.maxima();
    for movement in Movement::ALL {
        assert!(m.of(movement) < 3.0, "{movement:?}: {:.1}°", m.of(movement));
    }
    assert_eq!(s.stats().stale_pairs, 1);
    assert_eq!(
        s.stats().pairs as usize,
        level.len() / 2 + raised.len() / 2 - 1
    );
}

mod hostile {
    use super::*;
    use proptest::prelude::*;

    /// Any finite value, weighted toward the ranges that matter and the extremes.
    fn value() -> impl Strategy<Value = f64> {
        prop_oneof![
            -3.0..3.0f64,
            -3000.0..3000.0f64,
            prop::num::f64::NORMAL | prop::num::f64::SUBNORMAL | prop::num::f64::ZERO,
            Just(f64::MAX),
            Just(-f64::MAX),
        ]
    }

    fn vec3() -> impl Strategy<Value = Vector3<f64>> {
        (value(), value(), value()).prop_map(|(x, y, z)| Vector3::new(x, y, z))
    }

    fn samples() -> impl Strategy<Value = Vec<ImuSample>> {
        prop::collection::vec((any::<bool>(), 0.0..1.0f64, vec3(), vec3(), vec3()), 1..120)
            .prop_map(|items| {
                let mut t = 0.0;
                items
                    .into_iter()
                    .map(|(hand, dt, accel_g, gyro_dps, mag_mg)| {
                        t += dt * dt; // mostly short steps, sometimes a gap
                        ImuSample {
                            imu: if hand { ImuId::Hand } else { ImuId::Arm },
                            t_s: t,
                            accel_g,
                            gyro_dps,
                            mag_mg,
                        }
                    })
                    .collect()
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn any_finite_stream_keeps_the_record_sane_and_the_log_complete(
            samples in samples(),
            thesis in any::<bool>(),
            palm in any::<bool>(),
        ) {
            let method = if thesis { AngleMethod::Thesis } else { AngleMethod::Anatomical };
            let placement = if palm { Placement::Palm } else { Placement::Top };
            let mut s = session(Limb::Left, placement, method);
            for (k, sample) in samples.iter().enumerate() {
                s.push(sample);
                if k % 7 == 0 {
                    let _ = s.set_neutral();
                }
                for imu in ImuId::BOTH {
                    prop_assert!((s.orientation(imu).coords.norm() - 1.0).abs() < 1e-6);
                }
                if let Some(a) = s.live().angles {
                    prop_assert!(a.is_finite(), "{a:?}");
                }
            }
            let done = s.finish(Methodology::Active, "u");
            let r = &done.record;
            for v in [
                r.max_flexion,
                r.max_extension,
                r.max_pronation,
                r.max_supination,
                r.max_radial_deviation,
                r.max_ulnar_deviation,
            ] {
                prop_assert!(v.is_finite() && (0.0..=180.0).contains(&v), "{r:?}");
            }
            prop_assert!((0.0..=80.0).contains(&r.max_rigidity_improvement));
            let log = RawLog::parse(&done.raw_log, &ParseLimits::DEFAULT).unwrap();
            prop_assert_eq!(log.records.len(), samples.len());
            prop_assert!(done.export_thesis().is_ok());
        }
    }
}

#[test]
fn quality_marks_count_rejected_fields_drops_and_calibration() {
    let (limb, placement) = (Limb::Right, Placement::Top);
    let mut s = session(limb, placement, AngleMethod::Anatomical);
    feed(
        &mut s,
        &stream(limb, placement, &flexion_and_deviation_sweep()),
    );
    let clean = s.finish(Methodology::Active, "q-1").quality;
    assert_eq!(clean.field_rejected_share, 0.0, "{clean:?}");
    assert_eq!(clean.frames_dropped, 0);
    assert!(!clean.mounting_calibrated);
    assert!(clean.angle_uncertainty_deg > 5.0, "{clean:?}");

    let mut disturbed = sweep_with_hand_disturbance(limb, placement);
    // Lose one arm frame.
    disturbed.remove(401);
    let mut s = session(limb, placement, AngleMethod::Anatomical);
    feed(&mut s, &disturbed);
    let q = s.quality();
    assert!(q.field_rejected_share > 0.05, "{q:?}");
    assert_eq!(q.frames_dropped, 1);
    assert!(q.frames_dropped_share > 0.0);
    assert!(
        q.angle_uncertainty_deg > clean.angle_uncertainty_deg,
        "{q:?}"
    );
    let json = serde_json::to_value(s.finish(Methodology::Active, "q-2").quality).unwrap();
    assert_eq!(json["frames_dropped"], 1);
}

#[test]
fn a_mounting_calibration_is_used_for_the_angles() {
    let (limb, placement) = (Limb::Right, Placement::Top);
    // The hand IMU sits 12° off its nominal mount: its samples are those of a turned sensor.
    let mount = UnitQuaternion::from_scaled_axis(Vector3::new(0.12, -0.15, 0.08));
    let poses = flexion_and_deviation_sweep();
    let mut samples = stream(limb, placement, &poses);
    for s in samples.iter_mut().filter(|s| s.imu == ImuId::Hand) {
        let mapping = DeviceProfile::GLOVE.mag_axes;
        s.accel_g = mount.inverse() * s.accel_g;
        s.gyro_dps = mount.inverse() * s.gyro_dps;
        s.mag_mg = mapping.to_wire_axes(mount.inverse() * mapping.to_sensor_axes(s.mag_mg));
    }
    // The end of the hold after the ramp to 60° flexion.
    let hold_end = 2 * (20 + 90 + 10);
    let flexion = |s: &mut EvaluationSession| {
        feed(s, &samples[..hold_end]);
        s.live().angles.unwrap()
    };
    let mut plain = session(limb, placement, AngleMethod::Anatomical);
    let off = flexion(&mut plain);
    let mut setup = EvaluationSetup::new("P-17", limb, placement);
    setup.mounting_calibration = Some(bioglove_core::wrist::MountingCalibration {
        hand: mount,
        arm: UnitQuaternion::identity(),
    });
    let mut calibrated = EvaluationSession::new(setup, START_MS).unwrap();
    let on = flexion(&mut calibrated);
    let err = |a: WristAngles| {
        (a.flexion_extension_deg - 60.0)
            .abs()
            .max(a.radial_ulnar_deg.abs())
    };
    assert!(err(off) > 4.0, "{off:?}");
    assert!(err(on) < 1.0, "{on:?}");
    assert!(calibrated.quality().mounting_calibrated);
    // Taking it away again goes back to the nominal mounts.
    calibrated.set_mounting_calibration(None);
    assert!(!calibrated.quality().mounting_calibrated);
}

/// Adds `extra_mg` (earth frame, NWU) to the hand IMU's field for the loops where `present`
/// says so: an object near the hand.
fn with_hand_field(
    mut samples: Vec<ImuSample>,
    extra_mg: Vector3<f64>,
    present: impl Fn(usize) -> bool,
) -> Vec<ImuSample> {
    let mapping = DeviceProfile::GLOVE.mag_axes;
    for (i, s) in samples.iter_mut().enumerate() {
        if s.imu != ImuId::Hand || !present(i / 2) {
            continue;
        }
        // The stream's sensors are still between loops: gravity gives the tilt, the field the
        // rest; the extra field is added in the sensor's axes.
        let m = mapping.to_sensor_axes(s.mag_mg);
        let q = UnitQuaternion::face_towards(&s.accel_g, &m);
        let q_earth = UnitQuaternion::face_towards(&Vector3::z(), &FIELD);
        let to_sensor = q * q_earth.inverse();
        s.mag_mg = mapping.to_wire_axes(m + to_sensor * extra_mg);
    }
    samples
}

/// An object beside the hand at the start: the field there is 21 % weaker and turned by 74°, so
/// a filter started in it takes a heading 74° off.
const START_DISTURBANCE_MG: Vector3<f64> = Vector3::new(-150.0, 250.0, 150.0);

/// Runs a session over `samples` and after each loop calls `check` with the loop's index, the
/// session and the larger of the flexion and deviation errors against `poses`, degrees.
fn wrist_errors(
    limb: Limb,
    placement: Placement,
    poses: &[Pose],
    samples: &[ImuSample],
    mut check: impl FnMut(usize, &EvaluationSession, f64),
) {
    let mut s = session(limb, placement, AngleMethod::Anatomical);
    for (k, pair) in samples.chunks(2).enumerate() {
        feed(&mut s, pair);
        let a = s.live().angles.unwrap();
        let truth = poses[k].angles;
        let error = (a.flexion_extension_deg - truth.flexion_extension_deg)
            .abs()
            .max((a.radial_ulnar_deg - truth.radial_ulnar_deg).abs());
        check(k, &s, error);
    }
}

#[test]
fn accelerometer_offsets_are_found_from_still_poses_and_taken_off() {
    let (limb, placement) = (Limb::Right, Placement::Top);
    // Holds of 2 s in poses that point each IMU's axes different ways, the moves between them
    // 1 s; then 22 s of ulnar deviation, palm down, where the offsets tilt the IMUs by about 2°:
    // palm down, the tilts are flexion and pronation. (Through the field's dip they also turn the
    // relative heading, deviation palm down, which the heading guard mostly holds either way.)
    let stops = [
        pose(30.0, 0.0, 0.0, 0.0, 90.0),
        pose(30.0, 0.0, 60.0, 0.0, 90.0),
        pose(30.0, 0.0, -50.0, 0.0, 90.0),
        pose(30.0, 0.0, 0.0, 0.0, 0.0),
        pose(30.0, 0.0, 50.0, 0.0, -80.0),
        pose(30.0, 40.0, 0.0, 20.0, 45.0),
        pose(30.0, 0.0, 0.0, 25.0, 90.0),
    ];
    let mut poses = hold(stops[0], 44);
    for w in stops.windows(2) {
        poses.extend(ramp(w[0], w[1], 22));
        poses.extend(hold(w[1], 44));
    }
    poses.extend(hold(stops[stops.len() - 1], 440));
    let offsets = [
        Vector3::new(0.03, -0.02, 0.0),
        Vector3::new(-0.025, 0.03, 0.0),
    ];
    let mut samples = stream(limb, placement, &poses);
    for s in &mut samples {
        s.accel_g += offsets[s.imu.index()];
    }
    // (flexion and pronation error, deviation error), degrees.
    let last_error = |estimate: bool| {
        let mut setup = EvaluationSetup::new("P-17", limb, placement);
        setup.estimate_accel_offset = estimate;
        let mut s = EvaluationSession::new(setup, START_MS).unwrap();
        feed(&mut s, &samples);
        let a = s.live().angles.unwrap();
        let truth = stops[stops.len() - 1].angles;
        let tilt = (a.flexion_extension_deg - truth.flexion_extension_deg)
            .abs()
            .max((a.pronation_supination_deg - truth.pronation_supination_deg).abs());
        (tilt, (a.radial_ulnar_deg - truth.radial_ulnar_deg).abs())
    };
    let ((with, with_deviation), (without, _)) = (last_error(true), last_error(false));
    assert!(without > 2.0, "the offsets matter: {without}°");
    assert!(
        with < 0.2 * without,
        "{with}° with the estimate, {without}° without"
    );
    assert!(with_deviation < 2.5, "{with_deviation}°");
}

#[test]
fn a_glove_switched_on_far_from_level_is_told_to_be_switched_on_again() {
    let (limb, placement) = (Limb::Right, Placement::Top);
    // Palm down and still. The forearm IMU lay tilted by 25° when the glove was switched on, and
    // its at-rest calibration took the tilt for an offset: it subtracts (sin 25°, 0, cos 25° − 1)
    // g, 0.43 g, more than the session's estimate takes.
    let poses = hold(pose(30.0, 0.0, 0.0, 0.0, 90.0), 66);
    let mut samples = stream(limb, placement, &poses);
    let tilt = 25f64.to_radians();
    for s in samples.iter_mut().filter(|s| s.imu == ImuId::Arm) {
        s.accel_g -= Vector3::new(tilt.sin(), 0.0, tilt.cos() - 1.0);
    }
    let mut s = session(limb, placement, AngleMethod::Anatomical);
    let offset_warnings = |s: &EvaluationSession| -> Vec<Warning> {
        s.warnings()
            .into_iter()
            .filter(|w| matches!(w, Warning::AccelerometerOffset { .. }))
            .collect()
    };
    feed(&mut s, &samples[..4]);
    assert!(offset_warnings(&s).is_empty(), "not before a still window");
    feed(&mut s, &samples[4..]);
    let warnings = offset_warnings(&s);
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    let Warning::AccelerometerOffset {
        imu,
        strength_off_pct,
    } = warnings[0]
    else {
        unreachable!()
    };
    assert_eq!(imu, ImuId::Arm);
    // Level again, it reads (−sin 25°, 0, 2 − cos 25°): 1.17 g.
    assert_eq!(strength_off_pct, 17);
    // The evaluation carries it: the poses after the first still window (a window is a few
    // loops), and a larger uncertainty than the same evaluation from a level glove.
    let tilted = s.quality();
    assert!(
        tilted.accelerometer_offset_share > 0.5 && tilted.accelerometer_offset_share < 1.0,
        "{tilted:?}"
    );
    // A glove that was level says nothing.
    let mut level = session(limb, placement, AngleMethod::Anatomical);
    feed(&mut level, &stream(limb, placement, &poses));
    assert!(offset_warnings(&level).is_empty());
    let level = level.quality();
    assert_eq!(level.accelerometer_offset_share, 0.0);
    assert!(
        tilted.angle_uncertainty_deg > level.angle_uncertainty_deg,
        "{tilted:?} {level:?}"
    );
}

#[test]
fn a_start_in_a_disturbed_field_is_flagged_and_follows_the_field_once_it_is_consistent() {
    let (limb, placement) = (Limb::Right, Placement::Top);
    // The flexion/deviation sweep, palm down; the object leaves at loop 300 (13.6 s).
    let poses = flexion_and_deviation_sweep();
    let samples = with_hand_field(stream(limb, placement, &poses), START_DISTURBANCE_MG, |k| {
        k < 300
    });
    let mut unconfirmed_share = None;
    wrist_errors(limb, placement, &poses, &samples, |k, s, error| {
        // Nothing has shown the relative heading yet while the sweep holds still.
        if k < 40 {
            assert!(!s.relative_heading_trusted(), "loop {k}");
            assert!(
                s.warnings().contains(&Warning::RelativeHeadingUnconfirmed),
                "loop {k}: the page says so"
            );
        }
        if k == 299 {
            unconfirmed_share = Some(s.quality().relative_heading_unconfirmed_share);
        }
        // Within 5 s of the field being the same at both IMUs, the angles follow it.
        if k >= 300 + 110 {
            assert!(s.relative_heading_trusted(), "loop {k}");
            assert!(
                !s.warnings().contains(&Warning::RelativeHeadingUnconfirmed),
                "loop {k}"
            );
            assert!(error < 3.0, "loop {k}: {error}°");
        }
    });
    let share = unconfirmed_share.unwrap();
    assert!(share > 0.05, "{share}");
}

/// Palm down, wrist straight and still for 600 loops; `extra_mg` at the hand for the first 300
/// (13.6 s). While it is there nothing shows the relative heading: the angles must be a guess,
/// said to be one, from the hand in line with the forearm (not the disturbed field's value);
/// from `trusted_after` loops after it left, the field is trusted again.
fn still_start_disturbed_at_the_hand(extra_mg: Vector3<f64>, trusted_after: usize) {
    let (limb, placement) = (Limb::Right, Placement::Top);
    let poses = hold(pose(30.0, 0.0, 0.0, 0.0, 90.0), 600);
    let samples = with_hand_field(stream(limb, placement, &poses), extra_mg, |k| k < 300);
    wrist_errors(limb, placement, &poses, &samples, |k, s, error| {
        if k < 300 {
            assert!(!s.relative_heading_trusted(), "loop {k}");
            assert!(error < 3.0, "loop {k}: {error}°");
        }
        if k >= 300 + trusted_after {
            assert!(s.relative_heading_trusted(), "loop {k}");
            assert!(error < 3.0, "loop {k}: {error}°");
        }
    });
}

#[test]
fn a_still_start_in_a_field_turned_vertical_at_the_hand_reads_the_hand_in_line() {
    // The object cancels the horizontal field but for 12 mG pointing west: the hand's field has
    // no usable heading (the guard gets no field pair at all), and its filter takes a heading
    // 90° off from that remnant. Trusted again within 5 s of the object leaving.
    still_start_disturbed_at_the_hand(Vector3::new(-FIELD.x, 12.0, 0.0), 110);
}

#[test]
fn a_start_in_a_field_turned_beyond_the_wrists_range_is_not_trusted() {
    // The object turns the hand's field by 135° about the vertical without changing its
    // strength or dip: the two IMUs' fields look alike, but their relative heading would put
    // the hand beside the forearm. Trusted again within 12 s of the object leaving (the
    // averaged field has to swing round from the turned value first, then stay consistent).
    let turned = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 135f64.to_radians());
    still_start_disturbed_at_the_hand(turned * FIELD - FIELD, 264);
}

#[test]
fn a_disturbance_that_stays_from_the_start_is_overcome_by_the_wrist_constraint() {
    let (limb, placement) = (Limb::Right, Placement::Top);
    // Forearm palm down and raised 20°, the wrist flexing and deviating; it starts deviated by
    // 30°, so the hand is not in line with the forearm either. The object never leaves.
    let poses: Vec<Pose> = (0..(40.0 / DT) as usize)
        .map(|k| {
            let t = k as f64 * DT;
            pose(
                30.0,
                20.0,
                50.0 * (0.8 * t).sin(),
                30.0 * (0.5 * t).cos(),
                90.0,
            )
        })
        .collect();
    let samples = with_hand_field(
        stream(limb, placement, &poses),
        START_DISTURBANCE_MG,
        |_| true,
    );
    wrist_errors(limb, placement, &poses, &samples, |k, s, error| {
        let t = k as f64 * DT;
        if t < 1.0 {
            assert!(!s.relative_heading_trusted(), "t = {t}");
        }
        // Within 15 s of informative motion the constraint has found the relative heading.
        if t >= 15.0 {
            assert!(s.relative_heading_trusted(), "t = {t}");
            assert!(error < 3.0, "t = {t}: {error}°");
        }
        // The sensors' orientations the session gives out (replay's CSV, the page's 3D view)
        // are the ones the angles come from, not the hand filter's, which follows the object.
        let mounting = Mounting::new(limb, placement);
        let given = mounting.segments(&s.orientation(ImuId::Hand), &s.orientation(ImuId::Arm));
        let used = s.last_segments().unwrap();
        let apart = given.relative().angle_to(&used.relative()).to_degrees();
        assert!(apart < 1e-6, "t = {t}: {apart}°");
        if t >= 15.0 {
            let filters = mounting.segments(
                &s.filter_orientation(ImuId::Hand),
                &s.filter_orientation(ImuId::Arm),
            );
            let off = filters.relative().angle_to(&used.relative()).to_degrees();
            assert!(off > 10.0, "t = {t}: the hand filter is only {off}° off");
        }
    });
}

#[test]
fn an_undisturbed_session_is_trusted_after_a_few_seconds_and_unchanged() {
    let (limb, placement) = (Limb::Right, Placement::Top);
    let poses = flexion_and_deviation_sweep();
    let samples = stream(limb, placement, &poses);
    let mut worst: f64 = 0.0;
    wrist_errors(limb, placement, &poses, &samples, |k, s, error| {
        worst = worst.max(error);
        if k as f64 * DT >= 4.0 {
            assert!(s.relative_heading_trusted(), "loop {k}");
            assert!(
                !s.warnings().contains(&Warning::RelativeHeadingUnconfirmed),
                "loop {k}"
            );
        }
        assert!(
            s.quality().relative_heading_held_share == 0.0,
            "loop {k}: {:?}",
            s.quality()
        );
    });
    assert!(worst < 1.0, "{worst}°");
}
