//! Wrist angles: synthetic hand/forearm orientations with known angles, both methods.

use approx::assert_relative_eq;
use bioglove_core::euler::TaitBryan;
use bioglove_core::fusion::StrapdownSplit;
use bioglove_core::wrist::model::{self, ArmPosture};
use bioglove_core::wrist::{
    AnatomicalEstimator, ForearmFilter, HeadingSource, Mounting, Segments, ThesisInputs,
    WristAngles, thesis_angles, thesis_angles_from_euler, wrap_deg,
};
use bioglove_core::{ImuId, Limb, Placement};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use proptest::prelude::*;

const NORTH: Vector3<f64> = Vector3::new(1.0, 0.0, 0.0);
const WEST: Vector3<f64> = Vector3::new(0.0, 1.0, 0.0);
const UP: Vector3<f64> = Vector3::new(0.0, 0.0, 1.0);

const LIMBS: [Limb; 2] = [Limb::Left, Limb::Right];
const PLACEMENTS: [Placement; 2] = [Placement::Top, Placement::Palm];

/// A segment orientation from its y (distal) and z (dorsal) axes in earth coordinates.
fn frame(y: Vector3<f64>, z: Vector3<f64>) -> UnitQuaternion<f64> {
    let (y, z) = (y.normalize(), z.normalize());
    let m = Matrix3::from_columns(&[y.cross(&z), y, z]);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m))
}

fn deg(a: f64) -> f64 {
    a.to_radians()
}

/// Angle difference in degrees, wrap-aware.
fn diff_deg(a: f64, b: f64) -> f64 {
    wrap_deg(a - b).abs()
}

/// Through the sensors and back, as the session does.
fn via_sensors(mounting: Mounting, segments: &Segments) -> Segments {
    let hand = mounting.sensor_from_segment(ImuId::Hand, &segments.hand);
    let arm = mounting.sensor_from_segment(ImuId::Arm, &segments.arm);
    mounting.segments(&hand, &arm)
}

/// The arm accelerometer at rest: +1 g along earth up, in sensor axes.
fn accel_at_rest(sensor: &UnitQuaternion<f64>) -> Vector3<f64> {
    sensor.inverse() * UP
}

#[test]
fn hand_built_right_limb_palm_down_flexion() {
    // Right forearm pronated 90° (palm down), pointing north: x east, y north, z up.
    let arm = frame(NORTH, UP);
    // Wrist flexed 30°: fingers tip down toward the volar side.
    let hand = frame(
        Vector3::new(deg(30.0).cos(), 0.0, -deg(30.0).sin()),
        Vector3::new(deg(30.0).sin(), 0.0, deg(30.0).cos()),
    );
    let mut est = AnatomicalEstimator::new(Limb::Right);
    let out = est.estimate(&Segments { hand, arm }).unwrap();
    assert_relative_eq!(out.angles.flexion_extension_deg, 30.0, epsilon = 1e-9);
    assert_relative_eq!(out.angles.radial_ulnar_deg, 0.0, epsilon = 1e-9);
    assert_relative_eq!(out.angles.pronation_supination_deg, 90.0, epsilon = 1e-9);
    assert_eq!(out.heading_source, HeadingSource::ForearmAxis);
    assert!(out.pronation_reliable());
}

#[test]
fn hand_built_left_limb_thumb_up_ulnar_deviation() {
    // Left forearm thumb-up pointing west: x (thumb side) up, z lateral = south.
    let south = -NORTH;
    let arm = frame(WEST, south);
    // Ulnar deviation 20°: toward the little finger, which is down.
    let hand = frame(WEST * deg(20.0).cos() - UP * deg(20.0).sin(), south);
    let mut est = AnatomicalEstimator::new(Limb::Left);
    let out = est.estimate(&Segments { hand, arm }).unwrap();
    assert_relative_eq!(out.angles.radial_ulnar_deg, 20.0, epsilon = 1e-9);
    assert_relative_eq!(out.angles.flexion_extension_deg, 0.0, epsilon = 1e-9);
    assert_relative_eq!(out.angles.pronation_supination_deg, 0.0, epsilon = 1e-9);
}

#[test]
fn hand_built_right_limb_supinated_forearm_raised() {
    // Right forearm palm up (supination 90°): dorsal side down; raised 40°.
    let e = deg(40.0);
    let y = Vector3::new(e.cos(), 0.0, e.sin());
    let z = Vector3::new(e.sin(), 0.0, -e.cos()); // perpendicular to y, pointing mostly down
    let mut est = AnatomicalEstimator::new(Limb::Right);
    let out = est
        .estimate(&Segments {
            hand: frame(y, z),
            arm: frame(y, z),
        })
        .unwrap();
    assert_relative_eq!(out.angles.pronation_supination_deg, -90.0, epsilon = 1e-9);
    assert_relative_eq!(out.forearm_elevation_deg, 40.0, epsilon = 1e-9);
}

#[test]
fn every_limb_and_placement_from_horizontal_to_vertical() {
    let cases = [
        WristAngles::new(0.0, 0.0, 0.0),
        WristAngles::new(60.0, 10.0, -20.0),
        WristAngles::new(-55.0, -15.0, 75.0),
        WristAngles::new(85.0, 35.0, -85.0),
        WristAngles::new(-75.0, 25.0, 45.0),
    ];
    for limb in LIMBS {
        for placement in PLACEMENTS {
            let mounting = Mounting::new(limb, placement);
            for elevation in [-90.0, -60.0, -20.0, 0.0, 30.0, 70.0, 80.0, 88.0, 90.0] {
                for heading in [0.0, 135.0, -100.0] {
                    for angles in cases {
                        let posture = ArmPosture::new(heading, elevation);
                        let mut est = AnatomicalEstimator::new(limb);
                        // Neutral first (the clinician's "set neutral"), in the same heading.
                        let neutral = model::segments(
                            limb,
                            ArmPosture::new(heading, 0.0),
                            WristAngles::default(),
                        );
                        est.capture_neutral(&via_sensors(mounting, &neutral))
                            .unwrap();
                        let truth = model::segments(limb, posture, angles);
                        let out = est.estimate(&via_sensors(mounting, &truth)).unwrap();
                        let ctx = format!(
                            "{limb:?} {placement:?} h={heading} e={elevation} {angles:?} -> {out:?}"
                        );
                        assert!(
                            diff_deg(
                                out.angles.flexion_extension_deg,
                                angles.flexion_extension_deg
                            ) < 1e-6,
                            "{ctx}"
                        );
                        assert!(
                            diff_deg(out.angles.radial_ulnar_deg, angles.radial_ulnar_deg) < 1e-6,
                            "{ctx}"
                        );
                        assert!(
                            diff_deg(
                                out.angles.pronation_supination_deg,
                                angles.pronation_supination_deg
                            ) < 1e-6,
                            "{ctx}"
                        );
                        assert_relative_eq!(out.forearm_elevation_deg, elevation, epsilon = 1e-6);
                        assert_eq!(out.near_vertical, elevation.abs() > 75.0, "{ctx}");
                    }
                }
            }
        }
    }
}

#[test]
fn vertical_forearm_without_any_heading_assumes_one_then_holds_headings() {
    let limb = Limb::Right;
    let mut est = AnatomicalEstimator::new(limb);
    let at = |p: f64| {
        model::segments(
            limb,
            ArmPosture::new(40.0, 90.0),
            WristAngles::new(10.0, 5.0, p),
        )
    };
    // Vertical from the start with 30° of pronation: nothing tells the twist apart from the
    // heading, so this first pose is taken as untwisted.
    let out = est.estimate(&at(30.0)).unwrap();
    assert_eq!(out.heading_source, HeadingSource::Assumed);
    assert!(!out.pronation_reliable());
    assert_relative_eq!(out.angles.pronation_supination_deg, 0.0, epsilon = 1e-9);
    // Flexion and deviation do not need a heading.
    assert_relative_eq!(out.angles.flexion_extension_deg, 10.0, epsilon = 1e-9);
    assert_relative_eq!(out.angles.radial_ulnar_deg, 5.0, epsilon = 1e-9);
    // Later twists count from that pose.
    let out = est.estimate(&at(75.0)).unwrap();
    assert_eq!(out.heading_source, HeadingSource::Assumed);
    assert_relative_eq!(out.angles.pronation_supination_deg, 45.0, epsilon = 1e-9);

    // The forearm is seen at 50° elevation, then raised to vertical in the same heading.
    let raised = model::segments(
        limb,
        ArmPosture::new(40.0, 50.0),
        WristAngles::new(0.0, 0.0, 10.0),
    );
    assert_eq!(
        est.estimate(&raised).unwrap().heading_source,
        HeadingSource::ForearmAxis
    );
    assert_relative_eq!(est.held_heading_deg().unwrap(), 40.0, epsilon = 1e-9);
    let out = est.estimate(&at(30.0)).unwrap();
    assert_eq!(out.heading_source, HeadingSource::Held);
    assert!(out.near_vertical);
    assert_relative_eq!(out.angles.pronation_supination_deg, 30.0, epsilon = 1e-9);
}

#[test]
fn a_vertical_forearms_held_heading_ignores_the_magnetometers_corrections() {
    // Vertical from the start, no pronation. The forearm filter's heading offset (VQF's δ) then
    // moves by 20° with no turn of the forearm (its start settling, a disturbance at the forearm
    // leaving): the whole estimated arm turns 20° about the vertical. Its magnetometer-free
    // estimate did not turn, so neither did the forearm: pronation stays 0. A real turn of the
    // forearm (the magnetometer-free estimate turns too) still reads as pronation.
    let limb = Limb::Right;
    let at = |p: f64, heading_deg: f64| {
        model::segments(
            limb,
            ArmPosture::new(heading_deg, 90.0),
            WristAngles::new(10.0, 5.0, p),
        )
    };
    let turned = |s: Segments, deg: f64| {
        let r = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), deg.to_radians());
        Segments {
            hand: r * s.hand,
            arm: r * s.arm,
        }
    };
    let mut est = AnatomicalEstimator::new(limb);
    let start = est.estimate_with_offset(&at(0.0, 40.0), Some(0.3)).unwrap();
    assert_eq!(start.heading_source, HeadingSource::Assumed);
    assert_relative_eq!(start.angles.pronation_supination_deg, 0.0, epsilon = 1e-9);
    let corrected = turned(at(0.0, 40.0), 20.0);
    let out = est
        .estimate_with_offset(&corrected, Some(0.3 + 20f64.to_radians()))
        .unwrap();
    assert_relative_eq!(out.angles.pronation_supination_deg, 0.0, epsilon = 1e-9);
    // The earth-frame estimator reads the correction as 20° of pronation.
    let mut earth = AnatomicalEstimator::new(limb);
    earth.estimate(&at(0.0, 40.0)).unwrap();
    let apparent = earth
        .estimate(&corrected)
        .unwrap()
        .angles
        .pronation_supination_deg;
    assert_relative_eq!(apparent.abs(), 20.0, epsilon = 1e-9);
    // A real pronation of 30° on top, the offset unchanged.
    let out = est
        .estimate_with_offset(
            &turned(at(30.0, 40.0), 20.0),
            Some(0.3 + 20f64.to_radians()),
        )
        .unwrap();
    assert_relative_eq!(out.angles.pronation_supination_deg, 30.0, epsilon = 1e-9);
    // The filter starts afresh with another offset: the held heading keeps its earth heading.
    est.forearm_filter_restarted(Some(-1.0));
    let out = est
        .estimate_with_offset(&turned(at(0.0, 40.0), 20.0), Some(-1.0))
        .unwrap();
    assert_relative_eq!(out.angles.pronation_supination_deg, 0.0, epsilon = 1e-9);
    assert_relative_eq!(
        est.held_heading_deg().unwrap(),
        earth.held_heading_deg().unwrap() + 20.0,
        epsilon = 1e-9
    );
}

#[test]
fn a_tilt_error_where_the_heading_was_taken_goes_once_the_filter_settles() {
    // The forearm rises thumb-up into vertical at heading 30° while its filter's tilt is 2° off
    // about the horizontal along that heading (left after a fast turn); at vertical the filter
    // settles. The heading held from the last pose under 75° was off by 2° × tan 74° ≈ 7°.
    let limb = Limb::Right;
    let truth = |elevation: f64| {
        model::segments(
            limb,
            ArmPosture::new(30.0, elevation),
            WristAngles::new(0.0, 0.0, 0.0),
        )
    };
    let along = Vector3::new(deg(30.0).cos(), deg(30.0).sin(), 0.0);
    let error = UnitQuaternion::from_scaled_axis(along * deg(2.0));
    let pronation_at_vertical = |with_split: bool| {
        let mut est = AnatomicalEstimator::new(limb);
        let mut last = f64::NAN;
        for (elevation, settled) in [
            (0.0, false),
            (30.0, false),
            (60.0, false),
            (74.0, false),
            (82.0, false),
            (90.0, true),
        ] {
            let t = truth(elevation);
            let correction = if settled {
                UnitQuaternion::identity()
            } else {
                error
            };
            let seen = Segments {
                hand: correction * t.hand,
                arm: correction * t.arm,
            };
            let filter = ForearmFilter {
                heading_offset_rad: Some(0.0),
                split: with_split.then_some(StrapdownSplit {
                    correction,
                    strapdown: t.arm,
                }),
            };
            last = est
                .estimate_with_filter(&seen, filter)
                .unwrap()
                .angles
                .pronation_supination_deg;
        }
        last
    };
    let held_as_taken = pronation_at_vertical(false);
    assert!(held_as_taken.abs() > 4.0, "{held_as_taken}°");
    let taken_again = pronation_at_vertical(true);
    assert!(taken_again.abs() < 0.01, "{taken_again}°");
}

#[test]
fn steep_start_with_a_tilted_forearm_imu_assumes_no_twist() {
    // Forearm raised 82° from thumb up, the forearm IMU tilted 5° on it: its long axis's heading
    // is off by up to about 5° / cos 82° (36°), which a latched axis heading would put into
    // pronation. Assuming no twist at the first pose is off by that pose's pronation only.
    let limb = Limb::Left;
    for axis in [Vector3::x_axis(), Vector3::z_axis()] {
        let tilt = UnitQuaternion::from_axis_angle(&axis, deg(5.0));
        let at = |e: f64, p: f64| {
            let seg = model::segments(
                limb,
                ArmPosture::new(-120.0, e),
                WristAngles::new(0.0, 0.0, p),
            );
            Segments {
                arm: seg.arm * tilt,
                hand: seg.hand,
            }
        };
        let mut est = AnatomicalEstimator::new(limb);
        let out = est.estimate(&at(82.0, 0.0)).unwrap();
        assert_eq!(out.heading_source, HeadingSource::Assumed);
        assert!(out.near_vertical);
        assert!(out.angles.pronation_supination_deg.abs() < 2.0, "{out:?}");
        let out = est.estimate(&at(90.0, -40.0)).unwrap();
        assert_eq!(out.heading_source, HeadingSource::Assumed);
        let p = out.angles.pronation_supination_deg;
        assert!(diff_deg(p, -40.0) < 5.0, "tilted about {axis:?}: {p}°");
    }
}

#[test]
fn neutral_capture_removes_band_twist_and_hand_misalignment() {
    let limb = Limb::Left;
    let placement = Placement::Palm;
    let mounting = Mounting::new(limb, placement);
    // The forearm band sits turned 12° about the forearm; the hand IMU is off by a few degrees.
    let arm_error = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), deg(12.0));
    let hand_error = UnitQuaternion::from_euler_angles(deg(4.0), deg(-3.0), deg(6.0));
    let sensors = |seg: &Segments| {
        let hand = mounting.sensor_from_segment(ImuId::Hand, &(seg.hand * hand_error));
        let arm = mounting.sensor_from_segment(ImuId::Arm, &(seg.arm * arm_error));
        mounting.segments(&hand, &arm)
    };
    let posture = ArmPosture::new(-70.0, 15.0);
    let truth = WristAngles::new(40.0, -12.0, 50.0);
    let seen = sensors(&model::segments(limb, posture, truth));

    let mut raw = AnatomicalEstimator::new(limb);
    let before = raw.estimate(&seen).unwrap().angles;
    assert!(
        diff_deg(before.pronation_supination_deg, 50.0) > 10.0,
        "{before:?}"
    );
    assert!(
        diff_deg(before.flexion_extension_deg, 40.0) > 1.0,
        "{before:?}"
    );

    let mut est = AnatomicalEstimator::new(limb);
    let neutral = est
        .capture_neutral(&sensors(&model::segments(
            limb,
            ArmPosture::new(-70.0, -10.0),
            WristAngles::default(),
        )))
        .unwrap();
    assert_relative_eq!(neutral.arm_twist_deg, 12.0, epsilon = 1e-9);
    let after = est.estimate(&seen).unwrap().angles;
    assert_relative_eq!(after.flexion_extension_deg, 40.0, epsilon = 1e-9);
    assert_relative_eq!(after.radial_ulnar_deg, -12.0, epsilon = 1e-9);
    assert_relative_eq!(after.pronation_supination_deg, 50.0, epsilon = 1e-9);

    est.clear_neutral();
    assert!(est.neutral().is_none());
    assert_relative_eq!(
        est.estimate(&seen).unwrap().angles.pronation_supination_deg,
        before.pronation_supination_deg,
        epsilon = 1e-9
    );
}

#[test]
fn non_finite_orientation_is_an_error_not_a_panic() {
    let mut est = AnatomicalEstimator::new(Limb::Right);
    let bad = UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(f64::NAN, 0.0, 0.0, 0.0));
    let seg = Segments {
        hand: bad,
        arm: UnitQuaternion::identity(),
    };
    assert!(est.estimate(&seg).is_err());
    assert!(est.capture_neutral(&seg).is_err());
}

// ---- thesis method ----

/// Thesis output for a modelled pose, through our glove's sensors.
fn thesis_for(
    limb: Limb,
    placement: Placement,
    posture: ArmPosture,
    angles: WristAngles,
) -> bioglove_core::wrist::ThesisOutput {
    let mounting = Mounting::new(limb, placement);
    let seg = model::segments(limb, posture, angles);
    let hand = mounting.sensor_from_segment(ImuId::Hand, &seg.hand);
    let arm = mounting.sensor_from_segment(ImuId::Arm, &seg.arm);
    thesis_angles(limb, placement, &hand, &arm, accel_at_rest(&arm).z)
}

#[test]
fn thesis_ideal_positions_give_anatomical_signs_for_all_four_cases() {
    for limb in LIMBS {
        for placement in PLACEMENTS {
            for heading in [0.0, 77.0, -150.0] {
                // Palm down, forearm horizontal: the thesis's flexion and deviation position.
                let posture = ArmPosture::new(heading, 0.0);
                let out = thesis_for(limb, placement, posture, WristAngles::new(35.0, 0.0, 90.0));
                assert!(!out.gimbal_lock);
                assert_relative_eq!(out.angles.flexion_extension_deg, 35.0, epsilon = 1e-6);
                let out = thesis_for(limb, placement, posture, WristAngles::new(-50.0, 0.0, 90.0));
                assert_relative_eq!(out.angles.flexion_extension_deg, -50.0, epsilon = 1e-6);
                let out = thesis_for(limb, placement, posture, WristAngles::new(0.0, 25.0, 90.0));
                assert_relative_eq!(out.angles.radial_ulnar_deg, 25.0, epsilon = 1e-6);
                let out = thesis_for(limb, placement, posture, WristAngles::new(0.0, -15.0, 90.0));
                assert_relative_eq!(out.angles.radial_ulnar_deg, -15.0, epsilon = 1e-6);
                assert!(!out.arm_roll_out_of_range);
            }
        }
    }
}

#[test]
fn thesis_pronation_from_arm_pitch_and_accel_sign_in_four_cases() {
    for limb in LIMBS {
        for placement in PLACEMENTS {
            for p in [
                -170.0, -120.0, -90.0, -45.0, -5.0, 0.0, 5.0, 30.0, 90.0, 135.0, 170.0,
            ] {
                let out = thesis_for(
                    limb,
                    placement,
                    ArmPosture::new(20.0, 0.0),
                    WristAngles::new(0.0, 0.0, p),
                );
                let got = out.angles.pronation_supination_deg;
                assert!(
                    (got - p).abs() < 1e-6 || (p == 0.0 && got.abs() < 1e-6),
                    "{limb:?} {placement:?} p={p}: {got}"
                );
                // Thumb up or down puts the pitch at ±90°: the gimbal switch engages.
                assert_eq!(
                    out.gimbal_lock,
                    p.abs() < 10.0 || p.abs() > 170.0 - 1e-9,
                    "p={p}"
                );
            }
        }
    }
}

#[test]
fn thesis_pronation_equations_on_raw_inputs() {
    let tb = |roll, pitch, yaw| TaitBryan {
        roll_deg: roll,
        pitch_deg: pitch,
        yaw_deg: yaw,
    };
    let inputs = |pitch, az| ThesisInputs {
        hand: tb(0.0, 0.0, 0.0),
        arm: tb(0.0, pitch, 0.0),
        relative: tb(0.0, 0.0, 0.0),
        arm_accel_z_g: az,
    };
    let p = |limb, placement, pitch, az| {
        thesis_angles_from_euler(limb, placement, &inputs(pitch, az))
            .angles
            .pronation_supination_deg
    };
    // Eq. 3.13: left, top: pitch + 90, positive z = pronation.
    assert_relative_eq!(p(Limb::Left, Placement::Top, -30.0, 0.5), 60.0);
    assert_relative_eq!(p(Limb::Left, Placement::Top, -30.0, -0.5), -60.0);
    // Eqs. 3.14/3.15: left, palm: 90 − pitch, negative z = pronation.
    assert_relative_eq!(p(Limb::Left, Placement::Palm, 20.0, -0.5), 70.0);
    assert_relative_eq!(p(Limb::Left, Placement::Palm, -20.0, 0.5), -110.0);
    // Eqs. 3.16/3.17: right, top: 90 − pitch, positive z = pronation.
    assert_relative_eq!(p(Limb::Right, Placement::Top, 20.0, 0.5), 70.0);
    assert_relative_eq!(p(Limb::Right, Placement::Top, -20.0, -0.5), -110.0);
    // Eq. 3.18: right, palm: pitch + 90, negative z = pronation.
    assert_relative_eq!(p(Limb::Right, Placement::Palm, 10.0, -0.2), 100.0);
    assert_relative_eq!(p(Limb::Right, Placement::Palm, 10.0, 0.2), -100.0);
}

#[test]
fn thesis_wraps_differences_correctly() {
    let tb = |roll, yaw| TaitBryan {
        roll_deg: roll,
        pitch_deg: 0.0,
        yaw_deg: yaw,
    };
    let run = |arm, hand, limb, placement| {
        thesis_angles_from_euler(
            limb,
            placement,
            &ThesisInputs {
                hand,
                arm,
                relative: tb(0.0, 0.0),
                arm_accel_z_g: 1.0,
            },
        )
    };
    // armRoll − handRoll = 170 − (−30) = 200°: an extension of 160°, not the thesis's "360 − 200".
    let out = run(tb(170.0, 0.0), tb(-30.0, 0.0), Limb::Left, Placement::Top);
    assert_relative_eq!(out.angles.flexion_extension_deg, -160.0, epsilon = 1e-9);
    // −200° is a flexion of 160°; the palm reverses it.
    let out = run(tb(-170.0, 0.0), tb(30.0, 0.0), Limb::Left, Placement::Top);
    assert_relative_eq!(out.angles.flexion_extension_deg, 160.0, epsilon = 1e-9);
    let out = run(tb(-170.0, 0.0), tb(30.0, 0.0), Limb::Left, Placement::Palm);
    assert_relative_eq!(out.angles.flexion_extension_deg, -160.0, epsilon = 1e-9);
    // Yaw across ±180°: armYaw − handYaw = 175 − (−175) = 350° = −10°.
    // Left limb: −(−10) = +10 ulnar; right limb reversed: −10 (radial).
    let out = run(tb(0.0, 175.0), tb(0.0, -175.0), Limb::Left, Placement::Top);
    assert_relative_eq!(out.angles.radial_ulnar_deg, 10.0, epsilon = 1e-9);
    let out = run(tb(0.0, 175.0), tb(0.0, -175.0), Limb::Right, Placement::Top);
    assert_relative_eq!(out.angles.radial_ulnar_deg, -10.0, epsilon = 1e-9);
}

#[test]
fn thesis_gimbal_switch_uses_relative_quaternion_beyond_80_degrees_of_pitch() {
    let tb = |roll, pitch, yaw| TaitBryan {
        roll_deg: roll,
        pitch_deg: pitch,
        yaw_deg: yaw,
    };
    let run = |arm_pitch: f64| {
        let inputs = ThesisInputs {
            hand: tb(10.0, 0.0, 50.0),
            arm: tb(40.0, arm_pitch, 20.0),
            relative: tb(7.0, 1.0, -9.0),
            arm_accel_z_g: 0.1,
        };
        thesis_angles_from_euler(Limb::Right, Placement::Top, &inputs)
    };
    let below = run(79.9);
    assert!(!below.gimbal_lock);
    assert_relative_eq!(below.angles.flexion_extension_deg, 30.0); // 40 − 10
    assert_relative_eq!(below.angles.radial_ulnar_deg, -30.0); // −(−(20 − 50))
    for pitch in [80.1, -85.0] {
        let above = run(pitch);
        assert!(above.gimbal_lock);
        // Right limb (s = −1): flexion = −s·yaw = yaw, deviation = s·roll = −roll.
        assert_relative_eq!(above.angles.flexion_extension_deg, -9.0);
        assert_relative_eq!(above.angles.radial_ulnar_deg, -7.0);
    }
}

#[test]
fn thesis_gimbal_path_reads_thumb_up_flexion_for_both_limbs() {
    for limb in LIMBS {
        for placement in PLACEMENTS {
            // Thumb up, forearm horizontal: pitch ±90°, the case the thesis built the switch for.
            // Deviation is read right along the earth's y axis: west (right limb), east (left).
            let heading = if limb == Limb::Right { 90.0 } else { -90.0 };
            let out = thesis_for(
                limb,
                placement,
                ArmPosture::new(heading, 0.0),
                WristAngles::new(30.0, 0.0, 0.0),
            );
            assert!(out.gimbal_lock);
            assert_relative_eq!(out.angles.flexion_extension_deg, 30.0, epsilon = 1e-6);
            let out = thesis_for(
                limb,
                placement,
                ArmPosture::new(heading, 0.0),
                WristAngles::new(0.0, 15.0, 0.0),
            );
            assert_relative_eq!(out.angles.radial_ulnar_deg, 15.0, epsilon = 1e-6);
            // Elsewhere the thesis's roll misses the deviation: heading north reads ~0.
            let out = thesis_for(
                limb,
                placement,
                ArmPosture::new(0.0, 0.0),
                WristAngles::new(0.0, 15.0, 0.0),
            );
            assert!(out.angles.radial_ulnar_deg.abs() < 1e-6, "{out:?}");
        }
    }
}

#[test]
fn thesis_warns_when_arm_roll_leaves_the_horizontal_bands() {
    let tb = |roll| TaitBryan {
        roll_deg: roll,
        pitch_deg: 0.0,
        yaw_deg: 0.0,
    };
    let warn = |roll| {
        thesis_angles_from_euler(
            Limb::Left,
            Placement::Top,
            &ThesisInputs {
                hand: tb(0.0),
                arm: tb(roll),
                relative: tb(0.0),
                arm_accel_z_g: 1.0,
            },
        )
        .arm_roll_out_of_range
    };
    assert!(!warn(0.0) && !warn(59.0) && !warn(-59.0) && !warn(121.0) && !warn(-179.0));
    assert!(warn(61.0) && warn(-90.0) && warn(119.0));
    // A raised, pronated forearm rolls the arm IMU: 70° of elevation raises the warning.
    let out = thesis_for(
        Limb::Right,
        Placement::Top,
        ArmPosture::new(0.0, 70.0),
        WristAngles::new(0.0, 0.0, 90.0),
    );
    assert!(out.arm_roll_out_of_range);
}

// ---- properties ----

fn limb_strategy() -> impl Strategy<Value = Limb> {
    prop_oneof![Just(Limb::Left), Just(Limb::Right)]
}

fn placement_strategy() -> impl Strategy<Value = Placement> {
    prop_oneof![Just(Placement::Top), Just(Placement::Palm)]
}

fn any_rotation() -> impl Strategy<Value = UnitQuaternion<f64>> {
    (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0)
        .prop_filter("non-degenerate", |(w, x, y, z)| {
            w * w + x * x + y * y + z * z > 0.01
        })
        .prop_map(|(w, x, y, z)| {
            UnitQuaternion::new_normalize(nalgebra::Quaternion::new(w, x, y, z))
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    /// A common turn of both segments about the vertical leaves flexion and deviation unchanged,
    /// whatever the arm's orientation (any tilt, any pronation).
    #[test]
    fn flexion_and_deviation_invariant_under_common_heading_rotation(
        limb in limb_strategy(),
        arm in any_rotation(),
        f in -80.0f64..90.0,
        u in -30.0f64..40.0,
        turn in -180.0f64..180.0,
    ) {
        let seg = Segments { arm, hand: model::hand_on_forearm(limb, &arm, f, u) };
        let turned = seg.rotated(&UnitQuaternion::from_axis_angle(&Vector3::z_axis(), turn.to_radians()));
        let a = AnatomicalEstimator::new(limb).estimate(&seg).unwrap().angles;
        let b = AnatomicalEstimator::new(limb).estimate(&turned).unwrap().angles;
        prop_assert!((a.flexion_extension_deg - b.flexion_extension_deg).abs() < 1e-7);
        prop_assert!((a.radial_ulnar_deg - b.radial_ulnar_deg).abs() < 1e-7);
        prop_assert!((a.flexion_extension_deg - f).abs() < 1e-7);
        prop_assert!((a.radial_ulnar_deg - u).abs() < 1e-7);
    }

    /// The default method inverts the generative model over the anatomical range, for every limb
    /// and placement, with no neutral captured and no heading seen before (forearm up to 75°
    /// steep, the vertical threshold; beyond that a fresh estimator assumes a heading).
    #[test]
    fn round_trips_model_without_neutral(
        limb in limb_strategy(),
        placement in placement_strategy(),
        heading in -180.0f64..180.0,
        elevation in -74.9f64..74.9,
        f in -80.0f64..90.0,
        u in -30.0f64..40.0,
        p in -90.0f64..90.0,
    ) {
        let mounting = Mounting::new(limb, placement);
        let truth = WristAngles::new(f, u, p);
        let seg = via_sensors(mounting, &model::segments(limb, ArmPosture::new(heading, elevation), truth));
        let out = AnatomicalEstimator::new(limb).estimate(&seg).unwrap();
        prop_assert!(diff_deg(out.angles.flexion_extension_deg, f) < 1e-6, "{:?}", out);
        prop_assert!(diff_deg(out.angles.radial_ulnar_deg, u) < 1e-6, "{:?}", out);
        prop_assert!(diff_deg(out.angles.pronation_supination_deg, p) < 1e-6, "{:?}", out);
        prop_assert!((out.forearm_elevation_deg - elevation).abs() < 1e-6);
    }

    /// With a neutral captured (at any elevation, same heading), the round trip holds up to and
    /// including an exactly vertical forearm.
    #[test]
    fn round_trips_model_with_neutral_including_vertical(
        limb in limb_strategy(),
        placement in placement_strategy(),
        heading in -180.0f64..180.0,
        neutral_elevation in -60.0f64..60.0,
        elevation in prop_oneof![Just(90.0f64), Just(-90.0f64), -90.0f64..90.0],
        f in -80.0f64..90.0,
        u in -30.0f64..40.0,
        p in -90.0f64..90.0,
    ) {
        let mounting = Mounting::new(limb, placement);
        let mut est = AnatomicalEstimator::new(limb);
        let neutral = model::segments(limb, ArmPosture::new(heading, neutral_elevation), WristAngles::default());
        let reference = est.capture_neutral(&via_sensors(mounting, &neutral)).unwrap();
        prop_assert!(reference.arm_twist_deg.abs() < 1e-6);
        let truth = WristAngles::new(f, u, p);
        let seg = via_sensors(mounting, &model::segments(limb, ArmPosture::new(heading, elevation), truth));
        let out = est.estimate(&seg).unwrap();
        prop_assert!(diff_deg(out.angles.flexion_extension_deg, f) < 1e-6, "{:?}", out);
        prop_assert!(diff_deg(out.angles.radial_ulnar_deg, u) < 1e-6, "{:?}", out);
        prop_assert!(diff_deg(out.angles.pronation_supination_deg, p) < 1e-6, "{:?}", out);
    }

    /// In the thesis's own clinical positions (forearm horizontal; palm down for flexion and
    /// deviation, one movement at a time) the thesis method agrees with the default.
    #[test]
    fn thesis_agrees_with_default_in_its_ideal_positions(
        limb in limb_strategy(),
        placement in placement_strategy(),
        heading in -180.0f64..180.0,
        f in -80.0f64..90.0,
        u in -30.0f64..40.0,
        p in -170.0f64..170.0,
    ) {
        let posture = ArmPosture::new(heading, 0.0);
        let flexion = thesis_for(limb, placement, posture, WristAngles::new(f, 0.0, 90.0));
        prop_assert!((flexion.angles.flexion_extension_deg - f).abs() < 1e-6, "{:?}", flexion);
        let deviation = thesis_for(limb, placement, posture, WristAngles::new(0.0, u, 90.0));
        prop_assert!((deviation.angles.radial_ulnar_deg - u).abs() < 1e-6, "{:?}", deviation);
        let pronation = thesis_for(limb, placement, posture, WristAngles::new(0.0, 0.0, p));
        prop_assert!((pronation.angles.pronation_supination_deg - p).abs() < 1e-6, "{:?}", pronation);
    }
}
