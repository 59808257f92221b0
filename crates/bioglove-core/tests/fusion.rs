//! Orientation filters, Tait-Bryan angles and the BROAD metric, end to end.
//!
//! The BROAD figures asserted here were computed once, independently, by
//! `tests/data/broad/make_excerpts.py` (numpy metric, Python `ahrs` 0.4.0 and `vqf` 2.1.2
//! filters) on the committed excerpts; see `tests/data/broad/README.md`.

use approx::assert_relative_eq;
use bioglove_core::accuracy::{
    OrientationError, RmseAccumulator, heading_offset_rad, nwu_to_enu, orientation_error,
    remove_heading_offset,
};
use bioglove_core::euler::{TaitBryan, from_tait_bryan_zyx, tait_bryan_zyx};
use bioglove_core::fusion::{FilterConfig, ImuTracker, MagObservation, OrientationFilter, Vqf};
use bioglove_core::profile::{DeviceProfile, MagAxisMapping};
use bioglove_core::sample::{ImuId, ImuSample};
use nalgebra::{Quaternion, Unit, UnitQuaternion, Vector3};
use proptest::prelude::*;

/// Earth's field in NWU, mG: 480 mG with 60° dip (northern hemisphere, pointing down).
fn field_nwu() -> Vector3<f64> {
    let dip = 60f64.to_radians();
    Vector3::new(dip.cos(), 0.0, -dip.sin()) * 480.0
}

/// What a still IMU at `truth` (sensor → NWU) reads: accel in g, mag in mG, sensor axes.
fn still_readings(truth: &UnitQuaternion<f64>) -> (Vector3<f64>, Vector3<f64>) {
    (
        truth.inverse() * Vector3::z(),
        truth.inverse() * field_nwu(),
    )
}

fn tb(roll: f64, pitch: f64, yaw: f64) -> UnitQuaternion<f64> {
    from_tait_bryan_zyx(&TaitBryan {
        roll_deg: roll,
        pitch_deg: pitch,
        yaw_deg: yaw,
    })
}

fn angle_deg(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
    a.angle_to(b).to_degrees()
}

fn configs() -> [FilterConfig; 3] {
    [
        FilterConfig::madgwick_default(),
        FilterConfig::mahony_default(),
        FilterConfig::vqf_default(),
    ]
}

const TRUE_ATTITUDES: [(f64, f64, f64); 5] = [
    (0.0, 0.0, 0.0),
    (30.0, -20.0, 45.0),
    (-120.0, 10.0, -170.0),
    (170.0, 60.0, 90.0),
    (5.0, -75.0, -30.0),
];

#[test]
fn first_reading_gives_the_attitude_immediately() {
    for cfg in configs() {
        for &(r, p, y) in &TRUE_ATTITUDES {
            let truth = tb(r, p, y);
            let (a, m) = still_readings(&truth);
            let mut f = cfg.build();
            assert!(!f.is_initialised());
            // Accelerometer scale and a gyro reading do not matter for the initial attitude.
            let q = f.update(a * 1.03, Vector3::new(5.0, -3.0, 1.0), Some(m), 0.045);
            assert!(f.is_initialised());
            assert!(
                angle_deg(&q, &truth) < 1e-6,
                "{} at {r},{p},{y}: {}",
                cfg.name(),
                angle_deg(&q, &truth)
            );
            assert!(angle_deg(&f.orientation(), &truth) < 1e-6);
        }
    }
}

#[test]
fn stationary_imu_stays_at_and_converges_to_the_true_attitude() {
    for cfg in configs() {
        for &(r, p, y) in &TRUE_ATTITUDES {
            let truth = tb(r, p, y);
            let (a, m) = still_readings(&truth);
            // Started right: stays right.
            let mut f = cfg.build();
            for _ in 0..500 {
                f.update(a, Vector3::zeros(), Some(m), 0.045);
            }
            // Madgwick's normalised gradient step has size β·dt even at equilibrium, so on
            // noise-free readings it jitters by a few tenths of a degree (2β·dt ≈ 0.55° here).
            let err = angle_deg(&f.orientation(), &truth);
            assert!(err < 1.0, "{} drifted: {err}°", cfg.name());
            // Started wrong: the first reading claims another attitude 90° away.
            let wrong =
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 90f64.to_radians()) * truth;
            let (wa, wm) = still_readings(&wrong);
            let mut f = cfg.build();
            f.update(wa, Vector3::zeros(), Some(wm), 0.045);
            assert!(angle_deg(&f.orientation(), &truth) > 80.0);
            // Mahony's integral winds up while the error is large and then unwinds slowly
            // (time constant ≈ Kp/Ki), hence a long settling time.
            for _ in 0..(300.0 / 0.045) as usize {
                f.update(a, Vector3::zeros(), Some(m), 0.045);
            }
            let err = angle_deg(&f.orientation(), &truth);
            assert!(
                err < 1.0,
                "{} from a wrong start at {r},{p},{y}: {err}°",
                cfg.name()
            );
        }
    }
}

#[test]
fn constant_rate_gyro_only_integrates_to_the_right_orientation() {
    let axis = Unit::new_normalize(Vector3::new(0.2, -1.0, 0.5));
    let rate_dps = 90.0;
    let dt = 0.01;
    let steps = 200; // 2 s → 180°
    for cfg in configs() {
        let start = tb(20.0, 10.0, -40.0);
        let (a, m) = still_readings(&start);
        let mut f = cfg.build();
        f.update(a, Vector3::zeros(), Some(m), dt);
        // A zero accelerometer and no magnetometer leave only the gyro.
        for _ in 0..steps {
            f.update(Vector3::zeros(), axis.into_inner() * rate_dps, None, dt);
        }
        // Body-frame rate: q(t) = q0 ⊗ exp(ω t).
        let expected = start
            * UnitQuaternion::from_axis_angle(&axis, (rate_dps * dt * steps as f64).to_radians());
        let err = angle_deg(&f.orientation(), &expected);
        assert!(err < 0.05, "{}: {err}°", cfg.name());
    }
}

#[test]
fn variable_dt_is_honoured() {
    let axis = Vector3::z_axis();
    let rate_dps = 60.0;
    let dts = [0.02, 0.07, 0.045, 0.01, 0.09, 0.045];
    for cfg in configs() {
        let mut f = cfg.build();
        f.update(Vector3::z(), Vector3::zeros(), None, 0.045);
        let mut total = 0.0;
        for i in 0..60 {
            let dt = dts[i % dts.len()];
            total += dt;
            f.update(Vector3::zeros(), axis.into_inner() * rate_dps, None, dt);
        }
        let expected = UnitQuaternion::from_axis_angle(&axis, (rate_dps * total).to_radians());
        let err = angle_deg(&f.orientation(), &expected);
        // First-order integration loses about θ³/12 per step (θ = rate·dt): ≈0.07° in total
        // here. A dt ignored in favour of a fixed 0.045 s would be off by 6°.
        assert!(err < 0.2, "{}: {err}°", cfg.name());
        // Non-positive or non-finite dt: nothing happens.
        let before = f.orientation();
        for dt in [0.0, -0.1, f64::NAN, f64::INFINITY] {
            f.update(Vector3::zeros(), axis.into_inner() * rate_dps, None, dt);
        }
        assert_eq!(f.orientation(), before);
    }
}

#[test]
fn imu_only_without_magnetometer() {
    for cfg in configs() {
        let truth = tb(25.0, -35.0, 0.0);
        let (a, _) = still_readings(&truth);
        let mut f = cfg.build();
        // Start level, then read the tilted gravity with no magnetometer: the tilt converges.
        f.update(Vector3::z(), Vector3::zeros(), None, 0.045);
        for _ in 0..2000 {
            f.update(a, Vector3::zeros(), None, 0.045);
        }
        let up = f.orientation().inverse() * Vector3::z();
        let tilt_err = up.angle(&a).to_degrees();
        assert!(tilt_err < 1.0, "{} tilt error {tilt_err}°", cfg.name());
        // The heading is unobservable without a magnetometer (Madgwick's gradient path turned it
        // on the way), but once converged it must not drift.
        let converged = f.orientation();
        let yaw_then = tait_bryan_zyx(&converged).yaw_deg;
        for _ in 0..2000 {
            f.update(a, Vector3::zeros(), None, 0.045);
        }
        let yaw_now = tait_bryan_zyx(&f.orientation()).yaw_deg;
        assert!(
            (yaw_now - yaw_then).abs() < 0.5,
            "{} yaw drift {yaw_then} → {yaw_now}",
            cfg.name()
        );
        // A zero magnetometer reading is unusable: the same as none.
        let mut g = cfg.build();
        g.update(Vector3::z(), Vector3::zeros(), None, 0.045);
        for _ in 0..2000 {
            g.update(a, Vector3::zeros(), Some(Vector3::zeros()), 0.045);
        }
        assert!(
            g.orientation().angle_to(&converged) < 1e-9,
            "{}",
            cfg.name()
        );
    }
}

#[test]
fn late_first_magnetometer_sets_the_heading_once() {
    for cfg in configs() {
        let truth = tb(10.0, 20.0, 130.0);
        let (a, m) = still_readings(&truth);
        let mut f = cfg.build();
        f.update(a, Vector3::zeros(), None, 0.045);
        assert!((tait_bryan_zyx(&f.orientation()).yaw_deg).abs() < 1e-6);
        let q = f.update(a, Vector3::zeros(), Some(m), 0.045);
        assert!(
            angle_deg(&q, &truth) < 1.0, // heading set, then one ordinary update
            "{}: {}",
            cfg.name(),
            angle_deg(&q, &truth)
        );
    }
}

#[test]
fn bad_inputs_never_produce_nan_and_reset_reinitialises() {
    for cfg in configs() {
        let mut f = cfg.build();
        let nan = Vector3::new(f64::NAN, 0.0, 0.0);
        // No usable accelerometer: not initialised yet, still finite.
        f.update(nan, Vector3::zeros(), Some(nan), 0.045);
        assert!(!f.is_initialised());
        let truth = tb(0.0, 30.0, 60.0);
        let (a, m) = still_readings(&truth);
        f.update(a, Vector3::zeros(), Some(m), 0.045);
        for (acc, gyro, mag) in [
            (nan, Vector3::zeros(), Some(m)),
            (a, nan, Some(m)),
            (a, Vector3::zeros(), Some(nan)),
            (
                Vector3::zeros(),
                Vector3::new(1e9, 0.0, 0.0),
                Some(Vector3::zeros()),
            ),
        ] {
            let q = f.update(acc, gyro, mag, 0.045);
            assert!(q.coords.iter().all(|c| c.is_finite()), "{}", cfg.name());
        }
        f.reset();
        assert!(!f.is_initialised());
        let q = f.update(a, Vector3::zeros(), Some(m), 0.045);
        assert!(angle_deg(&q, &truth) < 1e-6);
    }
}

fn sample(
    t_s: f64,
    accel_g: Vector3<f64>,
    gyro_dps: Vector3<f64>,
    mag_mg: Vector3<f64>,
) -> ImuSample {
    ImuSample {
        imu: ImuId::Hand,
        t_s,
        accel_g,
        gyro_dps,
        mag_mg,
    }
}

#[test]
fn tracker_maps_mag_axes_and_times_updates_from_receive_times() {
    let profile = DeviceProfile::GLOVE;
    assert_eq!(profile.mag_axes, MagAxisMapping::Ak8963Native);
    let start = tb(0.0, 0.0, 40.0);
    let (a, m) = still_readings(&start);
    let wire_mag = profile.mag_axes.to_wire_axes(m);
    let mut tracker = ImuTracker::new(FilterConfig::madgwick_default(), profile);
    let q = tracker.push(&sample(10.0, a, Vector3::zeros(), wire_mag));
    assert!(
        angle_deg(&q, &start) < 1e-6,
        "mag axes not mapped: {}",
        angle_deg(&q, &start)
    );

    // Rotate at 45 °/s about vertical, sampled every 0.05 s but received two at a time every
    // 0.1 s, and with no magnetometer (zero readings, rejected): the heading comes from the gyro
    // alone and follows the elapsed time. A fixed 0.045 s per frame is off by 22° after 5 s; the
    // intervals between receive times (0 and 0.1 s) by far more. What the first bursts leave
    // (the first frames' delays are unknown) stays, and nothing adds to it.
    let rate: f64 = 45.0;
    let truth_at = |i: u32| {
        UnitQuaternion::from_axis_angle(
            &Vector3::z_axis(),
            (rate * 0.05 * f64::from(i)).to_radians(),
        ) * start
    };
    let mut err_after_5_s = f64::NAN;
    for i in 1..=400_u32 {
        let received = 10.0 + f64::from(i.div_ceil(2)) * 0.1;
        let (a, _) = still_readings(&truth_at(i));
        tracker.push(&sample(
            received,
            a,
            Vector3::new(0.0, 0.0, rate),
            Vector3::zeros(),
        ));
        if i == 100 {
            err_after_5_s = angle_deg(&tracker.orientation(), &truth_at(i));
        }
    }
    let err_after_20_s = angle_deg(&tracker.orientation(), &truth_at(400));
    assert!(err_after_5_s < 8.0, "{err_after_5_s}° after 5 s");
    assert!(
        (err_after_20_s - err_after_5_s).abs() < 1.0,
        "{err_after_5_s}° after 5 s, {err_after_20_s}° after 20 s"
    );
    assert_eq!(tracker.dt_fallbacks(), 0);
    assert_eq!(tracker.mag_rejections(), 400);
    assert_eq!(tracker.samples(), 401);
}

#[test]
fn tracker_falls_back_on_bad_times_and_rejects_implausible_fields() {
    let profile = DeviceProfile::GLOVE;
    let truth = tb(10.0, -10.0, 0.0);
    let (a, m) = still_readings(&truth);
    let w = profile.mag_axes.to_wire_axes(m);
    let mut tracker = ImuTracker::new(FilterConfig::madgwick_default(), profile);
    tracker.push(&sample(1.0, a, Vector3::zeros(), w));
    tracker.push(&sample(1.0, a, Vector3::zeros(), w)); // same time
    tracker.push(&sample(0.5, a, Vector3::zeros(), w)); // backwards
    tracker.push(&sample(f64::NAN, a, Vector3::zeros(), w)); // unknown
    tracker.push(&sample(5.0, a, Vector3::zeros(), w)); // 4.5 s gap
    tracker.push(&sample(5.045, a, Vector3::zeros(), w)); // fine
    assert_eq!(tracker.dt_fallbacks(), 4);

    // A magnet: strong field turned 90°. Rejected, so the heading is not dragged round.
    let magnet = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 1.5) * m * 3.0;
    let mut t = 5.045;
    for _ in 0..50 {
        t += 0.045;
        tracker.push(&sample(
            t,
            a,
            Vector3::zeros(),
            profile.mag_axes.to_wire_axes(magnet),
        ));
    }
    tracker.push(&sample(t + 0.045, a, Vector3::zeros(), Vector3::zeros()));
    tracker.push(&sample(
        t + 0.09,
        a,
        Vector3::zeros(),
        Vector3::new(0.0, 48_000.0, 0.0),
    ));
    assert_eq!(tracker.mag_rejections(), 52);
    let err = angle_deg(&tracker.orientation(), &truth);
    assert!(err < 1.0, "heading dragged by the magnet: {err}°");

    tracker.reset();
    assert_eq!(tracker.mag_rejections(), 0);
    assert_eq!(tracker.samples(), 0);
}

proptest! {
    #[test]
    fn tait_bryan_round_trip(roll in -179.9f64..179.9, pitch in -85.0f64..85.0, yaw in -179.9f64..179.9) {
        let a = TaitBryan { roll_deg: roll, pitch_deg: pitch, yaw_deg: yaw };
        let b = tait_bryan_zyx(&from_tait_bryan_zyx(&a));
        prop_assert!((b.roll_deg - roll).abs() < 1e-8, "roll {} vs {}", b.roll_deg, roll);
        prop_assert!((b.pitch_deg - pitch).abs() < 1e-8);
        prop_assert!((b.yaw_deg - yaw).abs() < 1e-8);
    }

    #[test]
    fn quaternion_round_trip(w in -1.0f64..1.0, x in -1.0f64..1.0, y in -1.0f64..1.0, z in -1.0f64..1.0) {
        let q = Quaternion::new(w, x, y, z);
        prop_assume!(q.norm() > 0.1);
        let q = UnitQuaternion::new_normalize(q);
        prop_assume!(tait_bryan_zyx(&q).pitch_deg.abs() < 85.0);
        let back = from_tait_bryan_zyx(&tait_bryan_zyx(&q));
        prop_assert!(back.angle_to(&q) < 1e-9);
    }

    #[test]
    fn broad_metric_splits_twist_and_swing(heading in -90.0f64..90.0, tilt in 0.0f64..90.0, axis in 0.0f64..360.0) {
        // d = swing(horizontal axis) ⊗ twist(z): heading and inclination recover the parts.
        let r = tb(13.0, -27.0, 71.0);
        let horizontal = Unit::new_normalize(Vector3::new(axis.to_radians().cos(), axis.to_radians().sin(), 0.0));
        let d = UnitQuaternion::from_axis_angle(&horizontal, tilt.to_radians())
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), heading.to_radians());
        let e = orientation_error(&(d * r), &r);
        prop_assert!((e.heading_deg - heading.abs()).abs() < 1e-6);
        prop_assert!((e.inclination_deg - tilt).abs() < 1e-6);
        prop_assert!((e.total_deg - d.angle().to_degrees()).abs() < 1e-6);
    }
}

#[test]
fn broad_metric_synthetic_checks_from_the_readme() {
    for r in [
        UnitQuaternion::identity(),
        tb(30.0, 40.0, -100.0),
        tb(-150.0, -5.0, 10.0),
    ] {
        let about_z = UnitQuaternion::new_normalize(Quaternion::new(
            5f64.to_radians().cos(),
            0.0,
            0.0,
            5f64.to_radians().sin(),
        ));
        let e = orientation_error(&(about_z * r), &r);
        assert_relative_eq!(e.total_deg, 10.0, epsilon = 1e-9);
        assert_relative_eq!(e.heading_deg, 10.0, epsilon = 1e-9);
        assert_relative_eq!(e.inclination_deg, 0.0, epsilon = 1e-6);
        let about_x = UnitQuaternion::new_normalize(Quaternion::new(
            5f64.to_radians().cos(),
            5f64.to_radians().sin(),
            0.0,
            0.0,
        ));
        let e = orientation_error(&(about_x * r), &r);
        assert_relative_eq!(e.total_deg, 10.0, epsilon = 1e-9);
        assert_relative_eq!(e.heading_deg, 0.0, epsilon = 1e-9);
        assert_relative_eq!(e.inclination_deg, 10.0, epsilon = 1e-6);
    }
}

#[test]
fn six_d_heading_alignment_removes_a_constant_offset() {
    let delta = 11.15f64.to_radians();
    let refs: Vec<_> = (0..50)
        .map(|i| tb(i as f64 * 3.0, 20.0 - i as f64, i as f64 * 7.0))
        .collect();
    let offset = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), delta);
    // Estimates = reference turned by δ about vertical plus a small tilt error.
    let ests: Vec<_> = refs
        .iter()
        .enumerate()
        .map(|(i, r)| {
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.01 * (i % 3) as f64) * offset * r
        })
        .collect();
    let found = heading_offset_rad(ests.iter().zip(&refs));
    assert_relative_eq!(found, delta, epsilon = 1e-3);
    let mut before = RmseAccumulator::new();
    let mut after = RmseAccumulator::new();
    for (e, r) in ests.iter().zip(&refs) {
        before.add(orientation_error(e, r));
        after.add(orientation_error(&remove_heading_offset(e, found), r));
    }
    assert!(before.rmse().heading_deg > 10.0);
    assert!(after.rmse().heading_deg < 0.1, "{:?}", after.rmse());
    assert_relative_eq!(
        after.rmse().inclination_deg,
        before.rmse().inclination_deg,
        epsilon = 0.05
    );
}

// ---- BROAD excerpts ----------------------------------------------------------------------

fn data_path(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/broad")
        .join(name)
}

/// Rows of a small numeric CSV with a header; `nan` allowed.
fn read_csv(name: &str) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(data_path(name)).expect("excerpt present");
    text.lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            l.split(',')
                .map(|x| x.trim().parse::<f64>().expect("number"))
                .collect()
        })
        .collect()
}

fn quat(v: &[f64]) -> Option<UnitQuaternion<f64>> {
    let q = Quaternion::new(v[0], v[1], v[2], v[3]);
    q.norm()
        .is_finite()
        .then(|| UnitQuaternion::new_normalize(q))
}

fn assert_close(got: OrientationError, want: [f64; 3], tol: f64, what: &str) {
    let g = [got.total_deg, got.heading_deg, got.inclination_deg];
    for (i, name) in ["total", "heading", "inclination"].iter().enumerate() {
        assert!(
            (g[i] - want[i]).abs() <= tol,
            "{what} {name}: got {:.6}, reference {:.6}",
            g[i],
            want[i]
        );
    }
}

#[test]
fn broad_metric_matches_the_reference_on_the_vqf_excerpt() {
    // Every 20th row of trial 02 with VQF 9D's output. Reference (numpy, make_excerpts.py):
    // 1614 scored rows, 1.381692 / 1.312924 / 0.430482 (the whole trial gives BROAD's
    // 1.38166 / 1.31343 / 0.42882 over 32280 rows).
    let rows = read_csv("02_vqf9d_metric_excerpt.csv");
    let mut acc = RmseAccumulator::new();
    for r in &rows {
        if r[0] != 1.0 {
            continue;
        }
        let (Some(q_ref), Some(q_est)) = (quat(&r[1..5]), quat(&r[5..9])) else {
            continue;
        };
        acc.add(orientation_error(&q_est, &q_ref));
    }
    assert_eq!(acc.count(), 1614);
    assert_close(
        acc.rmse(),
        [1.381692, 1.312924, 0.430482],
        2e-6,
        "VQF excerpt",
    );
}

/// Runs a filter over the 22 Hz excerpt the BROAD way (TRIAD from row 0, row 0 = initial
/// attitude, NWU → ENU) and scores it.
fn run_22hz_excerpt(cfg: FilterConfig) -> (OrientationError, u64) {
    let rows = read_csv("02_22hz_blocks_excerpt.csv");
    let ts = 13.0 * 7.0 / 2000.0;
    let mut f: Box<dyn OrientationFilter> = cfg.build();
    let mut acc = RmseAccumulator::new();
    for r in &rows {
        let accel_g = Vector3::new(r[0], r[1], r[2]) / 9.81;
        let gyro_dps = Vector3::new(r[3], r[4], r[5]) * (180.0 / std::f64::consts::PI);
        let mag_mg = Vector3::new(r[6], r[7], r[8]) * 10.0;
        let q = nwu_to_enu(&f.update(accel_g, gyro_dps, Some(mag_mg), ts));
        if r[13] == 1.0
            && let Some(q_ref) = quat(&r[9..13])
        {
            acc.add(orientation_error(&q, &q_ref));
        }
    }
    (acc.rmse(), acc.count())
}

#[test]
fn madgwick_on_broad_22hz_excerpt_matches_python_ahrs() {
    // Python ahrs 0.4.0 Madgwick(gain=0.106).updateMARG on the same blocks: 1.996046 / 1.289023 / 1.524047.
    let (err, n) = run_22hz_excerpt(FilterConfig::Madgwick { beta: 0.106 });
    assert_eq!(n, 1520);
    assert_close(
        err,
        [1.996046, 1.289023, 1.524047],
        0.01,
        "Madgwick β=0.106, 22 Hz excerpt",
    );
}

#[test]
fn mahony_on_broad_22hz_excerpt_matches_python_ahrs() {
    // Python ahrs 0.4.0 Mahony(k_P=1, k_I=0.3).updateMARG (ENU) on the same blocks:
    // 1.759470 / 1.354787 / 1.122651.
    let (err, n) = run_22hz_excerpt(FilterConfig::Mahony { kp: 1.0, ki: 0.3 });
    assert_eq!(n, 1520);
    assert_close(
        err,
        [1.759470, 1.354787, 1.122651],
        0.01,
        "Mahony Kp=1 Ki=0.3, 22 Hz excerpt",
    );
}

#[test]
fn vqf_on_broad_22hz_excerpt_matches_python_vqf() {
    // Python vqf 2.1.2, VQF(Ts).updateBatch(gyr, acc, mag) on the same blocks, quat9D (its own
    // start on row 0): 1.308703 / 1.151168 / 0.622516.
    let (err, n) = run_22hz_excerpt(FilterConfig::vqf_default());
    assert_eq!(n, 1520);
    // Same equations in f64: only rounding differs, so the tolerance is tight (a coefficient
    // computed for 45 ms instead of 45.5 ms is off by 0.003°).
    assert_close(
        err,
        [1.308703, 1.151168, 0.622516],
        1e-3,
        "VQF 9D, 22 Hz excerpt",
    );
}

#[test]
fn the_default_for_block_means_beats_vqf_on_the_22hz_excerpt() {
    // The blocks average 13 native samples, so their readings lag the step's end by 6/13 of it;
    // the default told so turns them forward and adds the coning term (module docs of `fusion`).
    let (vqf, _) = run_22hz_excerpt(FilterConfig::vqf_default());
    let (blocks, n) = run_22hz_excerpt(FilterConfig::default_for_means_of(13));
    assert_eq!(n, 1520);
    assert!(
        blocks.total_deg < 0.9 * vqf.total_deg && blocks.inclination_deg < vqf.inclination_deg,
        "default for block means {blocks:?}, VQF {vqf:?}"
    );
    // Told the readings are single samples, the default is VQF itself.
    let (samples, _) = run_22hz_excerpt(FilterConfig::default_for_means_of(1));
    assert_eq!(samples, vqf);
}

// ---- VQF's own features -------------------------------------------------------------------

/// A body rate that keeps changing axis and size, °/s, at time `t` s.
fn wobble_dps(t: f64) -> Vector3<f64> {
    Vector3::new(
        70.0 * (0.9 * t).sin(),
        50.0 * (0.6 * t + 1.0).sin(),
        90.0 * (0.4 * t + 2.0).cos(),
    )
}

/// The attitude after `steps` steps of `dt` of [`wobble_dps`] from `start`, and the rate of each
/// step (what a gyro reads for it).
fn wobble(start: UnitQuaternion<f64>, dts: &[f64]) -> Vec<(UnitQuaternion<f64>, Vector3<f64>)> {
    let mut q = start;
    let mut t = 0.0;
    dts.iter()
        .map(|&dt| {
            let w = wobble_dps(t + dt / 2.0);
            q *= UnitQuaternion::from_scaled_axis(w.map(f64::to_radians) * dt);
            t += dt;
            (q, w)
        })
        .collect()
}

#[test]
fn vqf_tracks_a_moving_attitude_with_a_biased_gyro() {
    // 120 s of motion in all axes at 22 Hz, noise-free accel and mag, a gyro bias of ~0.5 °/s: the
    // bias would turn the estimate by a minute's worth of degrees; the corrections keep it on the
    // truth, and motion bias estimation learns the bias without any rest.
    let bias = Vector3::new(0.4, -0.3, 0.25);
    let start = tb(20.0, -10.0, 70.0);
    let steps = wobble(start, &vec![DT_22HZ; (120.0 / DT_22HZ) as usize]);
    let mut f = Vqf::default();
    let (a, m) = still_readings(&start);
    f.update(a, bias, Some(m), DT_22HZ);
    let mut worst_late: f64 = 0.0;
    for (k, (truth, w)) in steps.iter().enumerate() {
        let (a, m) = still_readings(truth);
        let q = f.update(a, w + bias, Some(m), DT_22HZ);
        if k as f64 * DT_22HZ > 30.0 {
            worst_late = worst_late.max(angle_deg(&q, truth));
        }
    }
    assert!(!f.rest_detected());
    assert!(worst_late < 1.0, "worst error after 30 s: {worst_late}°");
    let learnt = f.gyro_bias_dps();
    assert!((learnt - bias).norm() < 0.15, "bias {learnt:?} vs {bias:?}");
}

#[test]
fn vqf_estimates_a_gyro_bias_at_rest_and_stops_the_heading_drift() {
    // A sensor lying still without a magnetometer whose gyro reads a constant bias. Nothing can
    // correct the heading but knowing the bias: Madgwick turns with it, VQF detects the rest,
    // learns the bias and stops turning.
    let bias = Vector3::new(0.4, -0.3, 0.6);
    let truth = tb(15.0, 25.0, 0.0);
    let (a, _) = still_readings(&truth);
    let mut vqf = Vqf::default();
    let mut madgwick = FilterConfig::madgwick_default().build();
    let yaw = |q: &UnitQuaternion<f64>| tait_bryan_zyx(q).yaw_deg;
    let (mut vqf_at_30, mut madgwick_at_30) = (0.0, 0.0);
    for k in 0..(90.0 / DT_22HZ) as usize {
        let q = vqf.update(a, bias, None, DT_22HZ);
        let p = madgwick.update(a, bias, None, DT_22HZ);
        if k == (30.0 / DT_22HZ) as usize {
            (vqf_at_30, madgwick_at_30) = (yaw(&q), yaw(&p));
        }
    }
    assert!(vqf.rest_detected());
    let learnt = vqf.gyro_bias_dps();
    assert!((learnt - bias).norm() < 0.01, "bias {learnt:?} vs {bias:?}");
    let vqf_drift = (yaw(&vqf.orientation()) - vqf_at_30).abs();
    let madgwick_drift = (yaw(&madgwick.orientation()) - madgwick_at_30).abs();
    // The bias's vertical part, 0.28 °/s here, turns the heading by 17° a minute.
    assert!(madgwick_drift > 10.0, "Madgwick drifted {madgwick_drift}°");
    assert!(vqf_drift < 0.2, "VQF drifted {vqf_drift}° in the last 60 s");
    let up = vqf.orientation().inverse() * Vector3::z();
    assert!(up.angle(&a).to_degrees() < 0.1);
}

#[test]
fn vqf_rejects_a_magnetic_disturbance_better_than_madgwick() {
    // 20 s of motion in the Earth's field (VQF accepts a field as its reference once it has
    // stayed the same for 5 s of motion), still for 5 s, then a magnet nearby for 15 s: the field
    // gains 400 mG toward west (30% stronger, dip 60° → 46°, horizontal direction turned by 59°),
    // then the magnet is gone again.
    let start = tb(10.0, -20.0, 40.0);
    let moving = wobble(start, &vec![DT_22HZ; (20.0 / DT_22HZ) as usize]);
    let still = *moving.last().map(|(q, _)| q).unwrap();
    let magnet = Vector3::new(0.0, 400.0, 0.0);
    let mut vqf = Vqf::default();
    let mut madgwick = FilterConfig::madgwick_default().build();
    let (a, m) = still_readings(&start);
    vqf.update(a, Vector3::zeros(), Some(m), DT_22HZ);
    madgwick.update(a, Vector3::zeros(), Some(m), DT_22HZ);
    for (truth, w) in &moving {
        let (a, m) = still_readings(truth);
        vqf.update(a, *w, Some(m), DT_22HZ);
        madgwick.update(a, *w, Some(m), DT_22HZ);
    }
    assert!(angle_deg(&vqf.orientation(), &still) < 0.5);
    let (a, m) = still_readings(&still);
    let disturbed = m + still.inverse() * magnet;
    let (mut worst_vqf, mut worst_madgwick): (f64, f64) = (0.0, 0.0);
    for k in 0..(30.0 / DT_22HZ) as usize {
        let t = k as f64 * DT_22HZ;
        let field = if (5.0..20.0).contains(&t) {
            disturbed
        } else {
            m
        };
        let q = vqf.update(a, Vector3::zeros(), Some(field), DT_22HZ);
        let p = madgwick.update(a, Vector3::zeros(), Some(field), DT_22HZ);
        worst_vqf = worst_vqf.max(angle_deg(&q, &still));
        worst_madgwick = worst_madgwick.max(angle_deg(&p, &still));
        if (6.0..20.0).contains(&t) {
            assert!(vqf.mag_disturbance_detected(), "not detected at {t} s");
        }
    }
    assert!(!vqf.mag_disturbance_detected(), "still disturbed after");
    assert!(
        worst_madgwick > 20.0,
        "Madgwick followed the magnet by only {worst_madgwick}°"
    );
    assert!(worst_vqf < 0.5, "VQF followed the magnet by {worst_vqf}°");
    assert!(angle_deg(&vqf.orientation(), &still) < 0.2);
}

#[test]
fn vqf_coefficients_follow_a_lasting_rate_change_not_jitter_or_dropouts() {
    // Receive times alternating 30/60 ms with a dropout (180 ms) every 40 frames, 45 s of them,
    // then a lasting change to 100 Hz, then back to 45 ms, all while moving: the gyro step always
    // uses the real dt, the coefficients follow the mean dt (48 ms in the first phase) and only
    // change when it does.
    let mut dts: Vec<f64> = (0..1000)
        .map(|i| match i {
            i if i % 40 == 39 => 0.18,
            i if i % 2 == 0 => 0.03,
            _ => 0.06,
        })
        .collect();
    let jittered = dts.len();
    dts.extend(std::iter::repeat_n(0.01, 1000));
    dts.extend(std::iter::repeat_n(0.045, 500));
    let start = tb(-30.0, 15.0, 160.0);
    let steps = wobble(start, &dts);
    let mut f = Vqf::default();
    let (a, m) = still_readings(&start);
    f.update(a, Vector3::zeros(), Some(m), 0.045);
    assert_eq!(f.coefficient_dt_s(), 0.045);
    let mut worst: f64 = 0.0;
    let mut changes_in_jitter = 0;
    for (k, ((truth, w), dt)) in steps.iter().zip(&dts).enumerate() {
        let (a, m) = still_readings(truth);
        let before = f.coefficient_dt_s();
        let q = f.update(a, *w, Some(m), *dt);
        worst = worst.max(angle_deg(&q, truth));
        if k < jittered {
            changes_in_jitter += usize::from(f.coefficient_dt_s() != before);
            assert!(
                (0.0425..0.0505).contains(&f.coefficient_dt_s()),
                "{} s at frame {k}",
                f.coefficient_dt_s()
            );
        }
        if k == jittered + 500 {
            assert!((f.coefficient_dt_s() / 0.01 - 1.0).abs() <= 0.05);
        }
    }
    assert!(changes_in_jitter <= 2, "{changes_in_jitter} changes");
    assert!((f.coefficient_dt_s() / 0.045 - 1.0).abs() <= 0.05);
    assert!(worst < 1.0, "worst error {worst}°");
}

#[test]
fn vqf_starts_right_upside_down() {
    // vqf-rs's fallback for a correction of exactly 180° turns about the wrong axis; the wrapper
    // applies the reference's instead.
    for truth in [
        tb(180.0, 0.0, 0.0),
        tb(180.0, 0.0, 75.0),
        tb(0.0, 180.0, -20.0),
    ] {
        let (a, m) = still_readings(&truth);
        for mag in [Some(m), None] {
            let mut f = Vqf::default();
            let q = f.update(a, Vector3::zeros(), mag, DT_22HZ);
            let up = q.inverse() * Vector3::z();
            assert!(up.angle(&a).to_degrees() < 1e-6, "{truth:?} {mag:?}: {q:?}");
            if mag.is_some() {
                assert!(angle_deg(&q, &truth) < 1e-6);
            }
        }
    }
}

/// Turns a field reading (any axes) about an axis of the same axes.
fn turned(axis: Vector3<f64>, angle_deg: f64, v: Vector3<f64>) -> Vector3<f64> {
    UnitQuaternion::from_axis_angle(&Unit::new_normalize(axis), angle_deg.to_radians()) * v
}

#[test]
fn tracker_gate_passes_an_undisturbed_stream_of_fast_turns() {
    let profile = DeviceProfile::GLOVE;
    let start = tb(20.0, -30.0, 100.0);
    for cfg in configs() {
        let mut tracker = ImuTracker::new(cfg, profile);
        // Turning about a tilted body axis at about 2 rad/s, then still, then another way, still.
        let mut q = start;
        let mut t = 0.0;
        for k in 0..880 {
            let w_dps = match k / 220 {
                0 => Vector3::new(60.0, -40.0, 100.0),
                2 => Vector3::new(-20.0, 70.0, -60.0),
                _ => Vector3::zeros(),
            };
            if k > 0 {
                q *= UnitQuaternion::from_scaled_axis(w_dps.map(f64::to_radians) * DT_22HZ);
                t += DT_22HZ;
            }
            let (a, m) = still_readings(&q);
            tracker.push(&sample(t, a, w_dps, profile.mag_axes.to_wire_axes(m)));
        }
        assert_eq!(
            tracker.mag_rejections(),
            0,
            "{cfg:?} {:?}",
            tracker.mag_gate()
        );
        assert!(tracker.mag_gate().reference_dip_deg().is_some());
        let dip = tracker.mag_observation().unwrap().dip_deg.unwrap();
        assert!((dip - 60.0).abs() < 1e-6, "{dip}");
        assert!(angle_deg(&tracker.orientation(), &q) < 1.0, "{cfg:?}");
    }
}

const DT_22HZ: f64 = 1.0 / 22.0;

#[test]
fn tracker_gate_rejects_a_turned_field_of_unchanged_strength_and_keeps_the_heading() {
    let profile = DeviceProfile::GLOVE;
    let truth = tb(10.0, -20.0, 40.0);
    let (a, m) = still_readings(&truth);
    // The disturbance turns the Earth-frame field by up to 30° about the east-west axis (dip
    // 60° → 30°) and 8° about the vertical: the strength stays, the dip and the horizontal
    // direction change.
    let envelope = |t: f64| ((t - 3.0) / 2.0).clamp(0.0, 1.0) - ((t - 13.0) / 2.0).clamp(0.0, 1.0);
    let reading = |t: f64| {
        let e = envelope(t);
        let f = turned(Vector3::y(), -30.0 * e, field_nwu());
        truth.inverse() * turned(Vector3::z(), 8.0 * e, f)
    };
    let wire = |v: Vector3<f64>| profile.mag_axes.to_wire_axes(v);
    let peer = MagObservation::new(&m, Some(&a));
    let mut tracker = ImuTracker::new(FilterConfig::madgwick_default(), profile);
    // The same readings without any gate: the heading follows the disturbance.
    let mut plain = FilterConfig::madgwick_default().build();
    let mut worst_gated: f64 = 0.0;
    let mut worst_plain: f64 = 0.0;
    for k in 0..=(20.0 / DT_22HZ) as usize {
        let t = k as f64 * DT_22HZ;
        let mag = reading(t);
        assert!((mag.norm() - 480.0).abs() < 1e-9);
        // The other IMU sees the undisturbed field: the disturbance is local.
        let q = tracker.push_with_peer(&sample(t, a, Vector3::zeros(), wire(mag)), peer);
        let p = plain.update(a, Vector3::zeros(), Some(mag), DT_22HZ);
        if t < 15.0 {
            worst_gated = worst_gated.max(angle_deg(&q, &truth));
            worst_plain = worst_plain.max(angle_deg(&p, &truth));
        }
        if (6.0..12.0).contains(&t) {
            assert!(
                tracker.mag_gate().consecutive_rejections() > 0,
                "used at {t} s"
            );
        }
    }
    println!("worst plain {worst_plain}° gated {worst_gated}°");
    assert!(
        worst_plain > 6.0,
        "the disturbance is too weak: {worst_plain}°"
    );
    // Until the dip has moved by the tolerance (a third of the way) the heading follows.
    assert!(
        worst_gated < 0.5 * worst_plain,
        "heading dragged: {worst_gated}°"
    );
    assert!(
        tracker.mag_rejections() > 130,
        "{}",
        tracker.mag_rejections()
    );
    // Gone again: readings are used and the attitude is the truth.
    assert_eq!(tracker.mag_gate().consecutive_rejections(), 0);
    assert!(angle_deg(&tracker.orientation(), &truth) < 1.0);
    assert!(tracker.mag_gate().last_rejection().is_some());
}

/// A still IMU at `base` turned back and forth about the vertical (±40°, 8 s period: the field is
/// seen from several sides, at most 31 °/s), beside a steel table that adds `table` (mG, earth
/// frame) to the field until `leaves_s` (going over 0.5 s): the truth at `t` and its sample.
fn turning_beside_a_table(
    base: &UnitQuaternion<f64>,
    table: Vector3<f64>,
    leaves_s: f64,
    t: f64,
) -> (UnitQuaternion<f64>, ImuSample) {
    let w = std::f64::consts::TAU / 8.0;
    let yaw_deg = 40.0 * (w * t).sin();
    let yaw_rate_dps = 40.0 * w * (w * t).cos();
    let truth = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_deg.to_radians()) * base;
    let gyro = truth.inverse() * Vector3::new(0.0, 0.0, yaw_rate_dps);
    let beside_table = ((leaves_s + 0.5 - t) / 0.5).clamp(0.0, 1.0);
    let mag = truth.inverse() * (field_nwu() + table * beside_table);
    let a = truth.inverse() * Vector3::z();
    let wire = DeviceProfile::GLOVE.mag_axes.to_wire_axes(mag);
    (truth, sample(t, a, gyro, wire))
}

#[test]
fn tracker_does_not_keep_a_heading_from_a_start_field_the_other_imu_never_saw() {
    // Switched on beside a steel table: for its first 4 s the hand IMU reads the Earth's field
    // plus 420 mG across and against its horizontal part (the heading it implies is about 100°
    // off; strength and dip change by less than the gate's tolerances), then
    // the plain Earth's field. The forearm IMU sits in a field of its own all along (150 mG
    // more downward: strength and dip differ from the hand's), so the two never agree. The
    // gate refuses the true field at first (its reference is the start's); with nothing having
    // confirmed that reference, it must let the true field in after a re-seed, not wait for
    // the 5 minutes it gives a disturbance at one IMU.
    let profile = DeviceProfile::GLOVE;
    let base = tb(10.0, -20.0, 40.0);
    let table = Vector3::new(-300.0, 300.0, 0.0);
    let peer = MagObservation::new(
        &(field_nwu() + Vector3::new(0.0, 0.0, -150.0)),
        Some(&Vector3::z()),
    );
    for cfg in configs() {
        let mut tracker = ImuTracker::new(cfg, profile);
        let mut worst_after_60s: f64 = 0.0;
        let mut first_error = f64::NAN;
        for k in 0..=(70.0 / DT_22HZ) as usize {
            let (truth, s) = turning_beside_a_table(&base, table, 4.0, k as f64 * DT_22HZ);
            let q = tracker.push_with_peer(&s, peer);
            if k == 0 {
                first_error = angle_deg(&q, &truth);
            }
            if s.t_s >= 60.0 {
                worst_after_60s = worst_after_60s.max(angle_deg(&q, &truth));
            }
        }
        println!(
            "{}: {first_error}° at the start, {worst_after_60s}° after 60 s",
            cfg.name()
        );
        assert!(
            first_error > 60.0,
            "{}: the table hardly turned the start: {first_error}°",
            cfg.name()
        );
        // (Mahony's gain turns a heading this far off back at about 2 °/s.)
        assert!(
            worst_after_60s < 10.0,
            "{}: still {worst_after_60s}° off after 60 s ({:?})",
            cfg.name(),
            tracker.mag_gate()
        );
    }
}

#[test]
fn tracker_hands_a_field_both_imus_agree_on_to_vqf_at_once() {
    // As above, but beside the table for 12 s, its field 43 % stronger than the Earth's, and the
    // forearm IMU in the plain Earth's field: once the table's field is gone the two agree, the
    // gate re-seeds after 5 s and, a second of agreement later, takes the field for the room's;
    // VQF, whose own reference is by then the table's field, must take it then instead of
    // refusing it for up to a minute more.
    let profile = DeviceProfile::GLOVE;
    let base = tb(10.0, -20.0, 40.0);
    let table = Vector3::new(-300.0, 300.0, -200.0);
    let peer = MagObservation::new(&field_nwu(), Some(&Vector3::z()));
    let mut tracker = ImuTracker::new(FilterConfig::vqf_default(), profile);
    let mut reseeded_at = None;
    let mut worst_late: f64 = 0.0;
    for k in 0..=(60.0 / DT_22HZ) as usize {
        let t = k as f64 * DT_22HZ;
        let (truth, s) = turning_beside_a_table(&base, table, 12.0, t);
        let q = tracker.push_with_peer(&s, peer);
        if reseeded_at.is_none() && tracker.mag_gate().reseeds() > 0 {
            reseeded_at = Some(t);
        }
        // VQF's heading gain (τ_mag 9 s) turns 100° back under 5° in about 30 s.
        if reseeded_at.is_some_and(|r| t > r + 30.0) {
            worst_late = worst_late.max(angle_deg(&q, &truth));
        }
    }
    let reseeded_at = reseeded_at.expect("the gate re-seeds");
    assert!((17.0..19.0).contains(&reseeded_at), "{reseeded_at} s");
    assert!(tracker.mag_gate().reference_confirmed());
    assert!(worst_late < 5.0, "{worst_late}° off 30 s after the re-seed");
}

#[test]
fn vqf_takes_the_next_reading_as_its_field_reference_when_told_the_field_changed() {
    // Still, then the field changes for good (30 % stronger, dip 10° steeper, heading unchanged):
    // VQF's own test refuses it; told the field changed, it takes it at once.
    let truth = tb(5.0, 10.0, -30.0);
    let (a, m) = still_readings(&truth);
    let changed = truth.inverse() * turned(Vector3::y(), 10.0, field_nwu() * 1.3);
    for told in [false, true] {
        let mut f = Vqf::default();
        for _ in 0..220 {
            f.update(a, Vector3::zeros(), Some(m), DT_22HZ);
        }
        f.update(a, Vector3::zeros(), Some(changed), DT_22HZ);
        assert!(f.mag_disturbance_detected());
        if told {
            f.accept_new_field();
        }
        f.update(a, Vector3::zeros(), Some(changed), DT_22HZ);
        assert_eq!(f.mag_disturbance_detected(), !told);
        assert!(angle_deg(&f.orientation(), &truth) < 0.5);
    }
}

#[test]
fn tracker_starts_again_from_the_first_reading_after_a_dropout() {
    // A still forearm for 2 s, a 4 s dropout during which the limb turned by 90° about
    // vertical and tilted by 40°, then still again. The first frame after the gap must give the
    // new attitude at once; integrating one stale step would leave the estimate at the old one and
    // the gate's heading test would then refuse the (correct) field for seconds.
    let profile = DeviceProfile::GLOVE;
    for cfg in configs() {
        let before = tb(10.0, -5.0, 20.0);
        let after = tb(50.0, -5.0, 110.0);
        let mut tracker = ImuTracker::new(cfg, profile);
        let mut t = 0.0;
        for _ in 0..44 {
            let (a, m) = still_readings(&before);
            tracker.push(&sample(
                t,
                a,
                Vector3::zeros(),
                profile.mag_axes.to_wire_axes(m),
            ));
            t += 0.045;
        }
        assert!(angle_deg(&tracker.orientation(), &before) < 1.0);
        t += 4.0;
        let (a, m) = still_readings(&after);
        let q = tracker.push(&sample(
            t,
            a,
            Vector3::zeros(),
            profile.mag_axes.to_wire_axes(m),
        ));
        assert!(
            angle_deg(&q, &after) < 1e-3,
            "{}: {}° off after the dropout",
            cfg.name(),
            angle_deg(&q, &after)
        );
        assert_eq!(tracker.reinitialisations(), 1);
        assert_eq!(tracker.dt_fallbacks(), 1);

        // A second gap whose first reading has a disturbed field keeps the estimate instead.
        t += 4.0;
        let disturbed = m + Vector3::new(0.0, 400.0, 0.0);
        tracker.push(&sample(
            t,
            a,
            Vector3::zeros(),
            profile.mag_axes.to_wire_axes(disturbed),
        ));
        assert_eq!(tracker.reinitialisations(), 1, "{}", cfg.name());
        assert!(angle_deg(&tracker.orientation(), &after) < 2.0);
    }
}

#[test]
fn tracker_keeps_its_estimate_when_a_stalled_receiver_hands_held_frames_over() {
    // A receiver stalls for 1.2 s and then hands over all it held: the first frame after the gap
    // fits the estimate carried over by one step, so nothing restarts (a restart throws away the
    // gyro bias and field references the filter learnt) and each held frame gets one period.
    let profile = DeviceProfile::GLOVE;
    for cfg in configs() {
        let pose = tb(10.0, -5.0, 20.0);
        let (a, m) = still_readings(&pose);
        let mut tracker = ImuTracker::new(cfg, profile);
        let mut t = 0.0;
        for k in 0..140 {
            // Sampled every 45 ms; frames 100..126 arrive together at the end of the stall.
            let received = if (100..127).contains(&k) {
                100.0 * 0.045 + 1.2
            } else {
                t
            };
            tracker.push(&sample(
                received,
                a,
                Vector3::zeros(),
                profile.mag_axes.to_wire_axes(m),
            ));
            t += 0.045;
        }
        assert_eq!(tracker.reinitialisations(), 0, "{}", cfg.name());
        assert!(
            angle_deg(&tracker.orientation(), &pose) < 1.0,
            "{}",
            cfg.name()
        );
        assert!(
            (tracker.last_step_s() - 0.045).abs() < 1e-3,
            "{}: step {}",
            cfg.name(),
            tracker.last_step_s()
        );
    }
}

#[test]
fn absurd_but_finite_readings_never_leave_a_nan_orientation() {
    // The decoder accepts exponents, so "1e300" arrives as a finite reading. One such frame
    // must not turn the filter state into NaN for the rest of the evaluation.
    let truth = tb(10.0, -20.0, 30.0);
    let (accel, mag) = still_readings(&truth);
    for config in configs() {
        for (gyro, acc, field) in [
            (Vector3::new(1e300, -1e300, 1e300), accel, mag),
            (Vector3::new(1e200, 0.0, 0.0), accel, mag),
            (Vector3::zeros(), accel * 1e300, mag),
            (Vector3::zeros(), accel, mag * 1e300),
        ] {
            let mut filter = config.build();
            filter.update(accel, Vector3::zeros(), Some(mag), 0.045);
            let q = filter.update(acc, gyro, Some(field), 0.045);
            assert!((q.coords.norm() - 1.0).abs() < 1e-9, "{config:?}: {q:?}");
            // Normal readings afterwards bring it back to the truth.
            let mut q = q;
            for _ in 0..2000 {
                q = filter.update(accel, Vector3::zeros(), Some(mag), 0.045);
            }
            assert!(
                q.angle_to(&truth).to_degrees() < 1.0,
                "{config:?} after {gyro:?}: {:.2}°",
                q.angle_to(&truth).to_degrees()
            );
        }
    }
}
