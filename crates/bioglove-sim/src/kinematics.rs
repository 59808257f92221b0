//! Kinematic model of the forearm and the hand, and the physics each IMU feels.
//!
//! This is the generative model of the project's wrist-angle conventions (quaternions Hamilton,
//! scalar first, sensor → earth; earth NWU; segment y distal, z dorsal, x = y × z; limb sign
//! s = +1 left, −1 right):
//!
//! - neutral forearm ("thumb up"), heading h: `q_neutral(limb, h) = Rz_earth(h) ⊗ q_neutral(limb, 0)`,
//!   where at h = 0 the forearm points north with its radial side up (right limb: x down, z east;
//!   left limb: x up, z west). Heading turns from north toward west (counter-clockwise seen from
//!   above, the NWU z axis);
//! - posture, elevation e: `q_posture = q_neutral ⊗ Rz(−s·e)` (+e raises the fingers);
//! - pronation p: `q_arm_segment = q_posture ⊗ Ry(s·p)` (+p turns the palm down);
//! - wrist, flexion f (+ flexion) then deviation u (+ ulnar):
//!   `q_hand_segment = q_arm_segment ⊗ Rx(−f) ⊗ Rz(s·u)`;
//! - sensors: `q_sensor = q_segment ⊗ q_mount`, with `q_mount` = identity on top of a segment and
//!   Ry(180°) for the hand IMU on the palm, each followed by the IMU's own mounting misalignment.
//!
//! Physics: the elbow is fixed in the earth frame; the forearm IMU sits `arm_sensor_m` from it
//! along the forearm, the wrist `forearm_length_m` from it, the hand IMU `hand_sensor_m` from the
//! wrist along the hand (each lifted off the skin by a small dorsal/volar offset). Positions are
//! differentiated twice for the linear acceleration; orientations once for the angular rate.
//! Specific force (what an accelerometer reads, in g) is `R_sensorᵀ·(a/g₀ + ẑ_up)`.

use bioglove_core::{ImuId, Limb, Placement};
use nalgebra::{Matrix3, Rotation3, Unit, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Standard gravity, m/s², used to express linear acceleration in g.
pub const STANDARD_GRAVITY_M_S2: f64 = 9.806_65;

/// The five degrees of freedom of the model at one instant, all in degrees.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose {
    /// Forearm heading: direction the forearm points, from magnetic north toward west.
    pub heading_deg: f64,
    /// Forearm elevation above the horizontal (+90 = vertical, fingers up).
    pub elevation_deg: f64,
    /// Forearm pronation (+) / supination (−) from the thumb-up neutral.
    pub pronation_deg: f64,
    /// Wrist flexion (+) / extension (−).
    pub flexion_deg: f64,
    /// Wrist ulnar (+) / radial (−) deviation.
    pub deviation_deg: f64,
}

/// The limb sign s of the conventions: +1 for the left limb, −1 for the right.
pub fn limb_sign(limb: Limb) -> f64 {
    match limb {
        Limb::Left => 1.0,
        Limb::Right => -1.0,
    }
}

fn rot_x(deg: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::x_axis(), deg.to_radians())
}
fn rot_y(deg: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::y_axis(), deg.to_radians())
}
fn rot_z(deg: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), deg.to_radians())
}

/// Neutral (thumb-up, horizontal) forearm pointing at `heading_deg`.
pub fn q_neutral(limb: Limb, heading_deg: f64) -> UnitQuaternion<f64> {
    // Columns: the segment's x, y, z axes in earth (NWU) coordinates at heading 0.
    let (x, z) = match limb {
        Limb::Right => (Vector3::new(0.0, 0.0, -1.0), Vector3::new(0.0, -1.0, 0.0)),
        Limb::Left => (Vector3::new(0.0, 0.0, 1.0), Vector3::new(0.0, 1.0, 0.0)),
    };
    let y = Vector3::new(1.0, 0.0, 0.0);
    let m = Matrix3::from_columns(&[x, y, z]);
    let q0 = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m));
    rot_z(heading_deg) * q0
}

/// Orientation of the forearm segment for a pose.
pub fn arm_segment(limb: Limb, pose: &Pose) -> UnitQuaternion<f64> {
    let s = limb_sign(limb);
    q_neutral(limb, pose.heading_deg)
        * rot_z(-s * pose.elevation_deg)
        * rot_y(s * pose.pronation_deg)
}

/// Orientation of the hand segment for a pose.
pub fn hand_segment(limb: Limb, pose: &Pose) -> UnitQuaternion<f64> {
    let s = limb_sign(limb);
    arm_segment(limb, pose) * rot_x(-pose.flexion_deg) * rot_z(s * pose.deviation_deg)
}

/// Nominal mount of an IMU on its segment (before misalignment).
pub fn nominal_mount(imu: ImuId, placement: Placement) -> UnitQuaternion<f64> {
    match (imu, placement) {
        (ImuId::Hand, Placement::Palm) => rot_y(180.0),
        _ => UnitQuaternion::identity(),
    }
}

/// A small rotation given as a rotation vector in degrees (axis × angle), in the sensor's frame.
pub fn misalignment(rotation_vector_deg: [f64; 3]) -> UnitQuaternion<f64> {
    let v = Vector3::from(rotation_vector_deg) * (core::f64::consts::PI / 180.0);
    UnitQuaternion::from_scaled_axis(v)
}

/// Misalignments of `angle_deg` about a random axis for each IMU (hand, arm), drawn from
/// `seed`, as rotation vectors in degrees for [`Body::new`] and the simulation config.
pub fn random_misalignment(seed: u64, angle_deg: f64) -> [[f64; 3]; 2] {
    let mut rng = crate::rng::SimRng::stream(seed, "misalignment");
    core::array::from_fn(|_| {
        // Uniform direction on the sphere.
        let z = rng.uniform_range(-1.0, 1.0);
        let phi = rng.uniform_range(0.0, core::f64::consts::TAU);
        let r = (1.0 - z * z).max(0.0).sqrt();
        [
            r * phi.cos() * angle_deg,
            r * phi.sin() * angle_deg,
            z * angle_deg,
        ]
    })
}

/// The local geomagnetic field, described as the field's strength and inclination (dip).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EarthField {
    /// Total intensity in milligauss (1 µT = 10 mG).
    pub total_mg: f64,
    /// Inclination below the horizontal, degrees (positive in the northern hemisphere).
    pub inclination_deg: f64,
}

impl EarthField {
    /// A round mid-latitude field, 48 µT at 60° dip, so that readings are easy to check by hand.
    pub const DEFAULT: EarthField = EarthField {
        total_mg: 480.0,
        inclination_deg: 60.0,
    };

    /// The field in NWU earth coordinates (x toward magnetic north, z up), mG.
    pub fn earth_mg(&self) -> Vector3<f64> {
        let i = self.inclination_deg.to_radians();
        Vector3::new(self.total_mg * i.cos(), 0.0, -self.total_mg * i.sin())
    }
}

impl Default for EarthField {
    fn default() -> Self {
        EarthField::DEFAULT
    }
}

/// A local magnetic disturbance felt by one IMU only, such as a metal instrument brought near
/// the hand and taken away again: an extra, earth-fixed field whose strength rises with a
/// raised-cosine ramp, stays, and falls the same way.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MagneticDisturbance {
    /// The IMU that feels it.
    pub imu: ImuId,
    /// When the approach starts, seconds from the start of the scenario.
    pub start_s: f64,
    /// Duration of the approach (and of the withdrawal), seconds.
    pub ramp_s: f64,
    /// Time at the closest position, seconds.
    pub hold_s: f64,
    /// Extra field at the closest position, mG.
    pub peak_mg: f64,
    /// Direction of the extra field in earth (NWU) coordinates (need not be unit length).
    pub direction_earth: [f64; 3],
}

impl MagneticDisturbance {
    /// Strength envelope in [0, 1] at time `t_s`.
    pub fn envelope(&self, t_s: f64) -> f64 {
        let ramp = self.ramp_s.max(1e-9);
        let t = t_s - self.start_s;
        let smooth = |x: f64| 0.5 - 0.5 * (core::f64::consts::PI * x.clamp(0.0, 1.0)).cos();
        if t <= 0.0 {
            0.0
        } else if t < ramp {
            smooth(t / ramp)
        } else if t < ramp + self.hold_s {
            1.0
        } else {
            1.0 - smooth((t - ramp - self.hold_s) / ramp)
        }
    }

    /// Extra field in earth coordinates at `t_s`, mG.
    pub fn earth_mg(&self, t_s: f64) -> Vector3<f64> {
        let d = Vector3::from(self.direction_earth);
        match Unit::try_new(d, 1e-12) {
            Some(u) => u.into_inner() * (self.peak_mg * self.envelope(t_s)),
            None => Vector3::zeros(),
        }
    }
}

/// A magnetised object fixed in the room beside the limb (the edge of a steel table, an
/// instrument tray, a motor): a magnetic dipole. Its field falls with the cube of the distance,
/// so the two IMUs feel different fields, and each feels its own change as the limb moves.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MagneticDipole {
    /// Position in earth (NWU) axes relative to the elbow, metres.
    pub position_m: [f64; 3],
    /// Direction of the dipole moment in earth (NWU) axes (need not be unit length).
    pub moment_direction: [f64; 3],
    /// Strength: the field on the moment's axis 10 cm from the dipole, mG.
    pub axial_mg_at_10cm: f64,
}

impl MagneticDipole {
    /// The field at `point_m` (earth axes relative to the elbow), mG:
    /// `k/r³ · (3 (u·r̂) r̂ − u)` with `k` from [`MagneticDipole::axial_mg_at_10cm`]. Zero within
    /// a millimetre of the dipole (inside the object, where no sensor can be).
    pub fn field_mg(&self, point_m: &Vector3<f64>) -> Vector3<f64> {
        let r = point_m - Vector3::from(self.position_m);
        let d = r.norm();
        match Unit::try_new(Vector3::from(self.moment_direction), 1e-12) {
            Some(u) if d > 1e-3 => {
                let k = self.axial_mg_at_10cm * 0.1f64.powi(3) / 2.0;
                let r_hat = r / d;
                (3.0 * u.dot(&r_hat) * r_hat - u.into_inner()) * (k / d.powi(3))
            }
            _ => Vector3::zeros(),
        }
    }
}

/// Segment lengths and where the IMUs sit on them, metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BodyGeometry {
    /// Elbow to wrist joint.
    pub forearm_length_m: f64,
    /// Elbow to the forearm IMU, along the forearm.
    pub arm_sensor_m: f64,
    /// Wrist joint to the hand IMU, along the hand.
    pub hand_sensor_m: f64,
    /// Height of each IMU above the segment's long axis (dorsal, or volar on the palm).
    pub sensor_height_m: f64,
}

impl BodyGeometry {
    /// An adult forearm (26 cm) with the IMUs at mid-forearm and mid-back-of-hand.
    pub const ADULT: BodyGeometry = BodyGeometry {
        forearm_length_m: 0.26,
        arm_sensor_m: 0.15,
        hand_sensor_m: 0.06,
        sensor_height_m: 0.02,
    };

    /// Every lever arm zero: the IMUs feel no linear acceleration at all.
    pub const POINT: BodyGeometry = BodyGeometry {
        forearm_length_m: 0.0,
        arm_sensor_m: 0.0,
        hand_sensor_m: 0.0,
        sensor_height_m: 0.0,
    };
}

impl Default for BodyGeometry {
    fn default() -> Self {
        BodyGeometry::ADULT
    }
}

/// The true physical state of one IMU, in its own (accelerometer/gyroscope) axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorTruth {
    /// Orientation, sensor → earth.
    pub q: UnitQuaternion<f64>,
    /// Angular rate in the sensor frame, °/s.
    pub rate_dps: Vector3<f64>,
    /// Specific force in the sensor frame, g.
    pub specific_force_g: Vector3<f64>,
    /// Magnetic field in the sensor frame (accelerometer axes), mG.
    pub field_mg: Vector3<f64>,
}

/// The body on which the IMUs sit: limb, placement, mounts, lever arms and the local field.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// Which limb.
    pub limb: Limb,
    /// Where the hand IMU sits.
    pub placement: Placement,
    /// Full mount of each IMU (nominal ⊗ misalignment), indexed by [`ImuId::index`].
    pub mounts: [UnitQuaternion<f64>; 2],
    /// Lever arms.
    pub geometry: BodyGeometry,
    /// Local geomagnetic field.
    pub field: EarthField,
    /// Local disturbances.
    pub disturbances: Vec<MagneticDisturbance>,
    /// Magnetised objects fixed in the room.
    pub dipoles: Vec<MagneticDipole>,
}

/// Step of the central differences for rates, seconds.
const RATE_STEP_S: f64 = 1e-3;
/// Step of the second difference for accelerations, seconds.
const ACCEL_STEP_S: f64 = 4e-3;

impl Body {
    /// A body with the given misalignments (rotation vectors in degrees, hand then arm).
    pub fn new(
        limb: Limb,
        placement: Placement,
        misalignment_deg: [[f64; 3]; 2],
        geometry: BodyGeometry,
        field: EarthField,
    ) -> Self {
        let mounts = [
            nominal_mount(ImuId::Hand, placement) * misalignment(misalignment_deg[0]),
            nominal_mount(ImuId::Arm, placement) * misalignment(misalignment_deg[1]),
        ];
        Body {
            limb,
            placement,
            mounts,
            geometry,
            field,
            disturbances: Vec::new(),
            dipoles: Vec::new(),
        }
    }

    /// Segment orientations (hand, arm) for a pose.
    pub fn segments(&self, pose: &Pose) -> [UnitQuaternion<f64>; 2] {
        [hand_segment(self.limb, pose), arm_segment(self.limb, pose)]
    }

    /// Sensor orientations (hand, arm) for a pose.
    pub fn sensors(&self, pose: &Pose) -> [UnitQuaternion<f64>; 2] {
        let [h, a] = self.segments(pose);
        [h * self.mounts[0], a * self.mounts[1]]
    }

    /// Sensor positions in the earth frame relative to the elbow, metres (hand, arm).
    pub fn positions(&self, pose: &Pose) -> [Vector3<f64>; 2] {
        let g = &self.geometry;
        let [qh, qa] = self.segments(pose);
        let lift_hand = match self.placement {
            Placement::Top => g.sensor_height_m,
            Placement::Palm => -g.sensor_height_m,
        };
        let wrist = qa * Vector3::new(0.0, g.forearm_length_m, 0.0);
        let hand = wrist + qh * Vector3::new(0.0, g.hand_sensor_m, lift_hand);
        let arm = qa * Vector3::new(0.0, g.arm_sensor_m, g.sensor_height_m);
        [hand, arm]
    }

    /// True state of both IMUs at `t_s` for a motion given as a pose over time
    /// (indexed by [`ImuId::index`]).
    pub fn truth_at(&self, pose_at: &dyn Fn(f64) -> Pose, t_s: f64) -> [SensorTruth; 2] {
        let p0 = pose_at(t_s);
        let q = self.sensors(&p0);
        let (qm, qp) = (
            self.sensors(&pose_at(t_s - RATE_STEP_S)),
            self.sensors(&pose_at(t_s + RATE_STEP_S)),
        );
        let h = ACCEL_STEP_S;
        let (xm, x0, xp) = (
            self.positions(&pose_at(t_s - h)),
            self.positions(&p0),
            self.positions(&pose_at(t_s + h)),
        );
        let field_earth = self.field.earth_mg();
        let up = Vector3::new(0.0, 0.0, 1.0);
        core::array::from_fn(|i| {
            let rate = (qm[i].inverse() * qp[i]).scaled_axis() / (2.0 * RATE_STEP_S);
            let accel = (xp[i] - 2.0 * x0[i] + xm[i]) / (h * h);
            let mut field = field_earth;
            for d in &self.disturbances {
                if d.imu.index() == i {
                    field += d.earth_mg(t_s);
                }
            }
            for d in &self.dipoles {
                field += d.field_mg(&x0[i]);
            }
            let inv = q[i].inverse();
            SensorTruth {
                q: q[i],
                rate_dps: rate.map(f64::to_degrees),
                specific_force_g: inv * (accel / STANDARD_GRAVITY_M_S2 + up),
                field_mg: inv * field,
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn axis(q: &UnitQuaternion<f64>, v: [f64; 3]) -> Vector3<f64> {
        q * Vector3::from(v)
    }

    #[test]
    fn neutral_poses_match_the_conventions() {
        let r = q_neutral(Limb::Right, 0.0);
        assert_relative_eq!(
            axis(&r, [1.0, 0.0, 0.0]),
            Vector3::new(0.0, 0.0, -1.0),
            epsilon = 1e-12
        );
        assert_relative_eq!(
            axis(&r, [0.0, 1.0, 0.0]),
            Vector3::new(1.0, 0.0, 0.0),
            epsilon = 1e-12
        );
        assert_relative_eq!(
            axis(&r, [0.0, 0.0, 1.0]),
            Vector3::new(0.0, -1.0, 0.0),
            epsilon = 1e-12
        );
        let l = q_neutral(Limb::Left, 90.0);
        // Heading 90° = pointing west; left limb x up, z = lateral.
        assert_relative_eq!(
            axis(&l, [0.0, 1.0, 0.0]),
            Vector3::new(0.0, 1.0, 0.0),
            epsilon = 1e-12
        );
        assert_relative_eq!(
            axis(&l, [1.0, 0.0, 0.0]),
            Vector3::new(0.0, 0.0, 1.0),
            epsilon = 1e-12
        );
    }

    #[test]
    fn pronation_elevation_and_flexion_move_the_right_way() {
        for limb in [Limb::Left, Limb::Right] {
            let s = limb_sign(limb);
            // Pronation 90: palm down, so the back of the hand (z) points up.
            let p = Pose {
                pronation_deg: 90.0,
                ..Pose::default()
            };
            assert_relative_eq!(
                axis(&arm_segment(limb, &p), [0.0, 0.0, 1.0]),
                Vector3::z(),
                epsilon = 1e-12
            );
            // Elevation 90: fingers up.
            let e = Pose {
                elevation_deg: 90.0,
                ..Pose::default()
            };
            assert_relative_eq!(
                axis(&arm_segment(limb, &e), [0.0, 1.0, 0.0]),
                Vector3::z(),
                epsilon = 1e-12
            );
            // Flexion 90: the hand's y turns to the forearm's volar side (−z of the forearm).
            let f = Pose {
                flexion_deg: 90.0,
                ..Pose::default()
            };
            let qa = arm_segment(limb, &f);
            let hand_y = axis(&hand_segment(limb, &f), [0.0, 1.0, 0.0]);
            assert_relative_eq!(hand_y, axis(&qa, [0.0, 0.0, -1.0]), epsilon = 1e-12);
            // Ulnar deviation 90: the hand's y turns to the ulnar side, −s·x of the forearm.
            let u = Pose {
                deviation_deg: 90.0,
                ..Pose::default()
            };
            let hand_y = axis(&hand_segment(limb, &u), [0.0, 1.0, 0.0]);
            assert_relative_eq!(hand_y, axis(&qa, [-s, 0.0, 0.0]), epsilon = 1e-12);
        }
    }

    #[test]
    fn static_sensor_reads_gravity_and_field() {
        let body = Body::new(
            Limb::Right,
            Placement::Palm,
            [[2.0, -1.0, 3.0], [0.5, 0.0, -2.0]],
            BodyGeometry::ADULT,
            EarthField::DEFAULT,
        );
        let pose = Pose {
            heading_deg: 30.0,
            elevation_deg: 20.0,
            pronation_deg: 40.0,
            flexion_deg: 25.0,
            deviation_deg: -10.0,
        };
        let truth = body.truth_at(&|_| pose, 3.0);
        for t in &truth {
            assert_relative_eq!(t.rate_dps, Vector3::zeros(), epsilon = 1e-9);
            assert_relative_eq!(t.q * t.specific_force_g, Vector3::z(), epsilon = 1e-9);
            assert_relative_eq!(t.specific_force_g.norm(), 1.0, epsilon = 1e-9);
            assert_relative_eq!(
                t.q * t.field_mg,
                EarthField::DEFAULT.earth_mg(),
                epsilon = 1e-9
            );
        }
    }

    #[test]
    fn rotating_forearm_centripetal_acceleration() {
        // Constant heading rate ω about the vertical through the elbow: the forearm IMU at radius
        // r feels ω²r toward the elbow, on top of gravity.
        let body = Body::new(
            Limb::Right,
            Placement::Top,
            [[0.0; 3]; 2],
            BodyGeometry::ADULT,
            EarthField::DEFAULT,
        );
        let w_dps = 90.0;
        let motion = move |t: f64| Pose {
            heading_deg: w_dps * t,
            pronation_deg: 90.0,
            ..Pose::default()
        };
        let truth = body.truth_at(&motion, 1.0);
        let arm = &truth[1];
        let accel_earth_g = arm.q * arm.specific_force_g - Vector3::z();
        let w = w_dps.to_radians();
        let expected = w * w * BodyGeometry::ADULT.arm_sensor_m / STANDARD_GRAVITY_M_S2;
        assert_relative_eq!(accel_earth_g.norm(), expected, max_relative = 1e-3);
        // Palm-down forearm: the yaw rate shows on the sensor's z (pointing up).
        assert_relative_eq!(arm.rate_dps, Vector3::new(0.0, 0.0, w_dps), epsilon = 1e-6);
    }

    #[test]
    fn random_misalignment_has_the_requested_angle() {
        let m = random_misalignment(4, 5.0);
        for v in m {
            let q = misalignment(v);
            assert_relative_eq!(q.angle().to_degrees(), 5.0, epsilon = 1e-9);
        }
        assert_ne!(m[0], m[1]);
        assert_eq!(m, random_misalignment(4, 5.0));
    }

    #[test]
    fn disturbance_envelope_rises_holds_and_falls() {
        let d = MagneticDisturbance {
            imu: ImuId::Hand,
            start_s: 10.0,
            ramp_s: 2.0,
            hold_s: 3.0,
            peak_mg: 300.0,
            direction_earth: [0.0, 1.0, 0.0],
        };
        assert_eq!(d.envelope(9.0), 0.0);
        assert_relative_eq!(d.envelope(11.0), 0.5, epsilon = 1e-12);
        assert_eq!(d.envelope(13.0), 1.0);
        assert_relative_eq!(d.envelope(16.0), 0.5, epsilon = 1e-12);
        assert_eq!(d.envelope(18.0), 0.0);
        assert_relative_eq!(d.earth_mg(13.0), Vector3::new(0.0, 300.0, 0.0));
    }
}
