//! The simulator's physics: static sensors read gravity and the local field, integrating the
//! angular rate reproduces the orientation, and the truth follows the wrist-angle conventions.

use approx::assert_relative_eq;
use bioglove_core::{ImuId, Limb, Placement};
use bioglove_sim::kinematics::{Body, limb_sign};
use bioglove_sim::{BodyGeometry, EarthField, MagneticDipole, Scenario, SimConfig, simulate};
use nalgebra::{UnitQuaternion, Vector3};

fn body(limb: Limb, placement: Placement) -> Body {
    Body::new(
        limb,
        placement,
        [[3.0, -2.0, 4.0], [-1.5, 2.5, -3.0]],
        BodyGeometry::ADULT,
        EarthField::DEFAULT,
    )
}

#[test]
fn integrating_the_angular_rate_reproduces_the_orientation() {
    let scenario = Scenario::by_name("random").unwrap();
    for (limb, placement) in [(Limb::Right, Placement::Top), (Limb::Left, Placement::Palm)] {
        let b = body(limb, placement);
        let motion = scenario.motion.resolve(11);
        let pose_at = |t: f64| motion.pose(t);
        let dt = 1e-3;
        let (t0, t1) = (4.0, 19.0);
        let mut q = b.truth_at(&pose_at, t0).map(|s| s.q);
        let mut max_err_deg: f64 = 0.0;
        let mut max_rate: f64 = 0.0;
        let steps = ((t1 - t0) / dt).round() as usize;
        for k in 0..steps {
            // Midpoint rule: the rate half-way through the step.
            let tm = t0 + (k as f64 + 0.5) * dt;
            let truth = b.truth_at(&pose_at, tm);
            for i in 0..2 {
                let w = truth[i].rate_dps.map(f64::to_radians);
                max_rate = max_rate.max(truth[i].rate_dps.norm());
                q[i] *= UnitQuaternion::from_scaled_axis(w * dt);
            }
            if k % 1000 == 999 {
                let now = b.truth_at(&pose_at, t0 + (k + 1) as f64 * dt);
                for i in 0..2 {
                    max_err_deg = max_err_deg.max(q[i].angle_to(&now[i].q).to_degrees());
                }
            }
        }
        assert!(
            max_rate > 20.0,
            "the motion must actually move ({max_rate} °/s)"
        );
        assert!(
            max_err_deg < 0.01,
            "{limb:?} {placement:?}: drift {max_err_deg}°"
        );
    }
}

#[test]
fn static_sensors_read_gravity_and_the_inclined_field_in_every_posture() {
    let field = EarthField::DEFAULT.earth_mg();
    // Horizontal 240 mG north, 415.7 mG down.
    assert_relative_eq!(
        field,
        Vector3::new(240.0, 0.0, -415.692_193_816_530_5),
        epsilon = 1e-9
    );
    for name in [
        "rest",
        "flexion_vertical",
        "supination_raised",
        "steps_pitch",
    ] {
        let scenario = Scenario::by_name(name).unwrap();
        let b = body(Limb::Right, Placement::Palm);
        let motion = scenario.motion.clone();
        let pose_at = |t: f64| motion.pose(t);
        // The start is a static hold in every scenario.
        let truth = b.truth_at(&pose_at, 2.0);
        assert!(motion.is_static(2.0));
        for s in truth {
            assert_relative_eq!(s.rate_dps.norm(), 0.0, epsilon = 1e-9);
            assert_relative_eq!(
                s.q.inverse() * Vector3::z(),
                s.specific_force_g,
                epsilon = 1e-9
            );
            assert_relative_eq!(s.q.inverse() * field, s.field_mg, epsilon = 1e-9);
        }
    }
}

#[test]
fn truth_rows_follow_the_conventions() {
    for (limb, placement) in [(Limb::Right, Placement::Top), (Limb::Left, Placement::Palm)] {
        let config = SimConfig {
            limb,
            placement,
            seed: 5,
            ..SimConfig::ideal(5)
        };
        let sim = simulate(&Scenario::by_name("random").unwrap(), &config).unwrap();
        let s = limb_sign(limb);
        for r in sim.truth.iter().step_by(17) {
            let rel = r.q_arm_segment.inverse() * r.q_hand_segment;
            let expected = UnitQuaternion::from_axis_angle(
                &Vector3::x_axis(),
                (-r.flexion_extension_deg).to_radians(),
            ) * UnitQuaternion::from_axis_angle(
                &Vector3::z_axis(),
                (s * r.radial_ulnar_deg).to_radians(),
            );
            assert!(rel.angle_to(&expected) < 1e-9);
            // No misalignment in this config: the forearm sensor is the segment; the hand sensor
            // is the segment, flipped about y on the palm.
            assert!(r.q_arm_sensor.angle_to(&r.q_arm_segment) < 1e-12);
            let hand_z = r.q_hand_sensor * Vector3::z();
            let seg_z = r.q_hand_segment * Vector3::z();
            match placement {
                Placement::Top => assert_relative_eq!(hand_z, seg_z, epsilon = 1e-12),
                Placement::Palm => assert_relative_eq!(hand_z, -seg_z, epsilon = 1e-12),
            }
        }
    }
}

#[test]
fn vertical_posture_points_the_forearm_up_and_steps_pitch_reaches_gimbal_lock() {
    let sim = simulate(
        &Scenario::by_name("flexion_vertical").unwrap(),
        &SimConfig::ideal(1),
    )
    .unwrap();
    let r = &sim.truth[10];
    assert_relative_eq!(
        r.q_arm_segment * Vector3::y(),
        Vector3::z(),
        epsilon = 1e-12
    );

    // Z-y-x Tait-Bryan pitch of the forearm IMU during the steps_pitch holds.
    let sim = simulate(
        &Scenario::by_name("steps_pitch").unwrap(),
        &SimConfig::ideal(1),
    )
    .unwrap();
    let pitch = |q: &UnitQuaternion<f64>| {
        (-2.0 * (q.i * q.k - q.w * q.j))
            .clamp(-1.0, 1.0)
            .asin()
            .to_degrees()
    };
    let roll = |q: &UnitQuaternion<f64>| {
        (q.j * q.k + q.w * q.i)
            .atan2(0.5 - (q.i * q.i + q.j * q.j))
            .to_degrees()
    };
    let mut seen: Vec<i64> = sim
        .truth
        .iter()
        .filter(|r| r.static_hold)
        .map(|r| pitch(&r.q_arm_sensor).abs().round() as i64)
        .collect();
    seen.dedup();
    assert_eq!(seen, vec![0, 30, 0, 60, 0, 90, 0]);
    // At the start the IMU lies flat: roll and pitch zero, and yaw zero (x points north).
    let q0 = sim.truth[0].q_arm_sensor;
    assert!(roll(&q0).abs() < 1e-9 && pitch(&q0).abs() < 1e-9);
    assert_relative_eq!(q0 * Vector3::x(), Vector3::x(), epsilon = 1e-12);
}

#[test]
fn rigidity_truth_rate_matches_the_relative_gyro() {
    let sim = simulate(
        &Scenario::by_name("rigidity_smooth").unwrap(),
        &SimConfig {
            geometry: BodyGeometry::POINT,
            ..SimConfig::ideal(2)
        },
    )
    .unwrap();
    let exp = sim.rigidity.expect("a rigidity scenario has expectations");
    let mut max_rate: f64 = 0.0;
    for r in &sim.truth {
        let rel_x =
            r.ideal[ImuId::Hand.index()].gyro_dps.x - r.ideal[ImuId::Arm.index()].gyro_dps.x;
        assert!(
            (rel_x + r.flexion_rate_dps).abs() < 1e-3,
            "{} vs {}",
            rel_x,
            r.flexion_rate_dps
        );
        max_rate = max_rate.max(r.flexion_rate_dps);
        assert!(r.flexion_extension_deg >= -1e-9 && r.flexion_extension_deg <= 40.0 + 1e-9);
    }
    assert!(
        (max_rate - exp.peak_flexion_rate_dps).abs() < 0.5,
        "{max_rate} vs {exp:?}"
    );
}

#[test]
fn metal_instrument_disturbs_only_the_hand_field() {
    let sim = simulate(
        &Scenario::by_name("metal_instrument").unwrap(),
        &SimConfig::ideal(3),
    )
    .unwrap();
    let norm = |r: &bioglove_sim::TruthRow, i: usize| r.ideal[i].mag_mg.norm();
    let before = sim.truth.iter().find(|r| r.t_s > 5.0).unwrap();
    let during = sim.truth.iter().find(|r| r.t_s > 15.0).unwrap();
    assert_relative_eq!(norm(before, 0), 480.0, epsilon = 1e-6);
    assert_relative_eq!(norm(during, 1), 480.0, epsilon = 1e-6);
    // Back in earth axes, the hand's extra field is the instrument's 300 mG.
    let mapping = bioglove_core::DeviceProfile::GLOVE.mag_axes;
    let earth = during.q_hand_sensor * mapping.to_sensor_axes(during.ideal[0].mag_mg);
    let extra = earth - EarthField::DEFAULT.earth_mg();
    let d = Vector3::new(0.3, 1.0, 0.2).normalize() * 300.0;
    assert_relative_eq!(extra, d, epsilon = 1e-6);
}

#[test]
fn a_dipole_beside_the_limb_falls_with_the_cube_and_reaches_each_imu_by_its_position() {
    let dipole = MagneticDipole {
        position_m: [0.0, 0.0, 0.0],
        moment_direction: [0.0, 0.0, 2.0],
        axial_mg_at_10cm: 300.0,
    };
    // On the axis: along the moment, 300 mG at 10 cm, an eighth at 20 cm.
    assert_relative_eq!(
        dipole.field_mg(&Vector3::new(0.0, 0.0, 0.1)),
        Vector3::new(0.0, 0.0, 300.0),
        epsilon = 1e-9
    );
    assert_relative_eq!(
        dipole.field_mg(&Vector3::new(0.0, 0.0, -0.2)),
        Vector3::new(0.0, 0.0, 37.5),
        epsilon = 1e-9
    );
    // Beside it: against the moment, half as strong.
    assert_relative_eq!(
        dipole.field_mg(&Vector3::new(0.1, 0.0, 0.0)),
        Vector3::new(0.0, 0.0, -150.0),
        epsilon = 1e-9
    );
    assert_eq!(dipole.field_mg(&Vector3::zeros()), Vector3::zeros());

    // 10 cm below the hand IMU at rest: the hand reads the dipole, the forearm IMU a little.
    let scenario = Scenario::by_name("rest").unwrap();
    let mut b = body(Limb::Right, Placement::Top);
    let motion = scenario.motion.clone();
    let pose_at = |t: f64| motion.pose(t);
    let [hand, _] = b.positions(&pose_at(2.0));
    b.dipoles.push(MagneticDipole {
        position_m: (hand - Vector3::new(0.0, 0.0, 0.1)).into(),
        ..dipole
    });
    let earth = EarthField::DEFAULT.earth_mg();
    let extra = b
        .truth_at(&pose_at, 2.0)
        .map(|s| (s.q * s.field_mg - earth).norm());
    let (hand_extra, arm_extra) = (extra[ImuId::Hand.index()], extra[ImuId::Arm.index()]);
    assert!((hand_extra - 300.0).abs() < 1e-6, "{hand_extra}");
    assert!(
        arm_extra > 1.0 && arm_extra < 0.2 * hand_extra,
        "{arm_extra}"
    );

    // A simulation carries it into the readings; a non-finite one is refused.
    let config = SimConfig {
        dipoles: b.dipoles.clone(),
        ..SimConfig::ideal(3)
    };
    let with = simulate(&scenario, &config).unwrap();
    let without = simulate(&scenario, &SimConfig::ideal(3)).unwrap();
    assert_ne!(with.notifications, without.notifications);
    let bad = SimConfig {
        dipoles: vec![MagneticDipole {
            axial_mg_at_10cm: f64::NAN,
            ..dipole
        }],
        ..SimConfig::ideal(3)
    };
    assert!(simulate(&scenario, &bad).is_err());
}
