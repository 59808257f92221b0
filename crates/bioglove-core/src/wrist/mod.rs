//! Wrist angles from the two IMU orientations, two ways: the [`anatomical`] default and the
//! thesis's [`thesis`] method, kept for comparison.
//!
//! # Conventions (shared with the simulator)
//!
//! Everything here follows the frames of [`crate::profile`]: Hamilton quaternions, scalar first,
//! mapping body coordinates to earth coordinates; the earth frame is NWU (x north, y west, z up).
//!
//! **Segment frames.** The forearm (F) and the hand (H) each carry a frame with y along the segment
//! toward the fingers, z out of the dorsal side and x = y × z. Because x is fixed by the right-hand
//! rule, it points to the little-finger side of a right limb and to the thumb side of a left limb.
//! We write the limb sign `s` = +1 for the left limb and −1 for the right limb, so that `s·x` is
//! the radial (thumb) direction on both. `Rx(a)`, `Ry(a)`, `Rz(a)` are right-handed rotations
//! about a segment's own axes (applied on the right of the segment's quaternion).
//!
//! **Signed angles, named by anatomy** (degrees):
//! - `flexion_extension_deg`: + flexion (palm toward the volar forearm), − extension;
//! - `radial_ulnar_deg`: + ulnar deviation (toward the little finger), − radial deviation;
//! - `pronation_supination_deg`: + pronation (palm turns down from thumb-up), − supination.
//!
//! **The model the default method inverts** ([`model`] builds it; the simulator produces it):
//! 1. Neutral forearm ("thumb up"): horizontal, pointing along heading `h` (counter-clockwise from
//!    north seen from above), thumb side up, dorsal side lateral. For heading north the right
//!    forearm has x down and z east, the left one x up and z west.
//!    `q_neutral(h) = Rz_earth(h) ⊗ q_neutral(0)`.
//! 2. Elevation `e` (fingers raised above the horizontal, ±90° = vertical) turns the neutral
//!    forearm about its own lateral axis z: `q_posture = q_neutral(h) ⊗ Rz(−s·e)`.
//! 3. Pronation `p` is the forearm's twist about its long axis: `q_arm = q_posture ⊗ Ry(s·p)`.
//! 4. The hand relative to the forearm: flexion `f` about the forearm's x (the flexion axis), then
//!    deviation `u` about the hand's own, moved, z: `q_hand = q_arm ⊗ Rx(−f) ⊗ Rz(s·u)`.
//!    `Rx(−f)` tips the fingers toward −z (volar) and `Rz(s·u)` toward −s·x (ulnar).
//!    This intrinsic x-then-z order is the wrist joint coordinate system of the ISB recommendation
//!    (G. Wu et al., "ISB recommendation on definitions of joint coordinate systems of various
//!    joints for the reporting of human joint motion — Part II: shoulder, elbow, wrist and hand",
//!    J. Biomech. 38 (2005) 981–992): flexion about a radio-ulnar axis fixed in the forearm, then
//!    deviation about a dorso-volar axis fixed in the hand. Our axis names differ from the ISB's
//!    (ISB: X volar, Y along the segment pointing proximally, Z = X × Y, radial on a right limb in
//!    the anatomical position); the two rotations and their order are the same.
//! 5. Sensors sit on segments: `q_sensor = q_segment ⊗ q_mount`. With [`Placement::Top`] both
//!    mounts are the identity; with [`Placement::Palm`] the hand sensor is on the palm:
//!    `q_mount = Ry(180°)` (z volar, x flipped). Real mounts add a small misalignment, which
//!    [`anatomical::AnatomicalEstimator::capture_neutral`] removes as far as one pose allows.
//!
//! **The default method** ([`anatomical`]): flexion and deviation come from the hand's rotation
//! in the forearm's frame, `q_arm⁻¹ ⊗ q_hand`, decomposed as intrinsic x-z-y (the residual twist
//! about y is ignored: the wrist does not twist). Pronation is `s` times the twist about the
//! forearm's y of `q_ref⁻¹ ⊗ q_arm`, where `q_ref` is the neutral thumb-up forearm at the current
//! heading and elevation. Pronation happens between the elbow and the wrist, so both IMUs turn with
//! it and the hand-to-forearm rotation hardly contains it; that is why it is measured against
//! gravity. With the forearm near vertical its heading, and so the neutral reference, cannot come
//! from gravity: the estimator holds the last valid heading (or the captured neutral's) and says so.
//!
//! **The thesis method** ([`thesis`]) reproduces the thesis's Tait-Bryan formulas (SPEC §4), with
//! its angle wrap-around done right.
//!
//! # Example
//!
//! ```
//! use bioglove_core::wrist::model::{self, ArmPosture};
//! use bioglove_core::wrist::{AnatomicalEstimator, Mounting, WristAngles};
//! use bioglove_core::{ImuId, Limb, Placement};
//!
//! let limb = Limb::Right;
//! // Forearm raised 30° and pronated 60°, wrist flexed 40° with 10° of ulnar deviation.
//! let truth = WristAngles::new(40.0, 10.0, 60.0);
//! let segments = model::segments(limb, ArmPosture::new(120.0, 30.0), truth);
//! // What the glove's filters would report with the hand IMU on the palm.
//! let mounting = Mounting::new(limb, Placement::Palm);
//! let hand_sensor = mounting.sensor_from_segment(ImuId::Hand, &segments.hand);
//! let arm_sensor = mounting.sensor_from_segment(ImuId::Arm, &segments.arm);
//!
//! let mut estimator = AnatomicalEstimator::new(limb);
//! let out = estimator.estimate(&mounting.segments(&hand_sensor, &arm_sensor)).unwrap();
//! assert!((out.angles.flexion_extension_deg - 40.0).abs() < 1e-9);
//! assert!((out.angles.radial_ulnar_deg - 10.0).abs() < 1e-9);
//! assert!((out.angles.pronation_supination_deg - 60.0).abs() < 1e-9);
//! assert!((out.forearm_elevation_deg - 30.0).abs() < 1e-9);
//! ```

pub mod anatomical;
pub mod constraint;
pub mod model;
pub mod mounting;
pub mod thesis;

use core::f64::consts::PI;
use core::fmt;
use core::str::FromStr;

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::profile::{Limb, Placement};
use crate::sample::ImuId;

pub use anatomical::{
    AnatomicalConfig, AnatomicalEstimator, AnatomicalOutput, ForearmFilter, HeadingSource,
    NeutralReference,
};
pub use constraint::{FieldPair, GuardOutput, NeutralHeading, RelativeHeadingGuard};
pub use mounting::{
    CalibrationPhase, GuidedMounting, GuidedProgress, MountingCalibration, MountingCalibrator,
    MountingError,
};
pub use thesis::{ThesisInputs, ThesisOutput, thesis_angles, thesis_angles_from_euler};

/// The three signed wrist angles, in degrees, named by anatomy (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct WristAngles {
    /// + flexion, − extension.
    pub flexion_extension_deg: f64,
    /// + ulnar deviation, − radial deviation.
    pub radial_ulnar_deg: f64,
    /// + pronation, − supination.
    pub pronation_supination_deg: f64,
}

impl WristAngles {
    /// Angles from flexion, ulnar deviation and pronation (all signed, degrees).
    pub const fn new(
        flexion_extension_deg: f64,
        radial_ulnar_deg: f64,
        pronation_supination_deg: f64,
    ) -> Self {
        WristAngles {
            flexion_extension_deg,
            radial_ulnar_deg,
            pronation_supination_deg,
        }
    }

    /// True when all three angles are finite numbers.
    pub fn is_finite(&self) -> bool {
        self.flexion_extension_deg.is_finite()
            && self.radial_ulnar_deg.is_finite()
            && self.pronation_supination_deg.is_finite()
    }
}

/// Which method turns orientations into wrist angles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AngleMethod {
    /// The thesis's Tait-Bryan differences (SPEC §4), for comparison.
    Thesis,
    /// The default: anatomical decomposition of the hand-in-forearm rotation and the forearm's
    /// twist from its neutral pose. Named `"default"` in the user interface.
    #[default]
    #[serde(rename = "default", alias = "anatomical")]
    Anatomical,
}

impl AngleMethod {
    /// The name shown and stored: `"thesis"` or `"default"`.
    pub const fn name(self) -> &'static str {
        match self {
            AngleMethod::Thesis => "thesis",
            AngleMethod::Anatomical => "default",
        }
    }

    /// Parses `"thesis"`, `"default"` or `"anatomical"` (case-insensitive, surrounding blanks ignored).
    pub fn parse(text: &str) -> Result<AngleMethod, UnknownAngleMethod> {
        let t = text.trim();
        if t.eq_ignore_ascii_case("thesis") {
            Ok(AngleMethod::Thesis)
        } else if t.eq_ignore_ascii_case("default") || t.eq_ignore_ascii_case("anatomical") {
            Ok(AngleMethod::Anatomical)
        } else {
            Err(UnknownAngleMethod)
        }
    }
}

impl fmt::Display for AngleMethod {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for AngleMethod {
    type Err = UnknownAngleMethod;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        AngleMethod::parse(s)
    }
}

/// Why wrist angles could not be computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum WristError {
    /// An orientation contained NaN or infinity (a diverged filter or bad input).
    #[error("an orientation is not finite")]
    NonFiniteOrientation,
    /// The vertical threshold of the anatomical estimator must lie in (0°, 90°].
    #[error("the vertical threshold must lie in (0, 90] degrees")]
    InvalidVerticalThreshold,
}

/// The text given is not an angle method name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("unknown angle method (expected \"thesis\", \"default\" or \"anatomical\")")]
pub struct UnknownAngleMethod;

/// The limb sign `s` of the conventions: +1 for the left limb, −1 for the right, so that `s·x`
/// points to the thumb side.
pub const fn limb_sign(limb: Limb) -> f64 {
    match limb {
        Limb::Left => 1.0,
        Limb::Right => -1.0,
    }
}

/// The nominal mount of an IMU on its segment, `q_sensor = q_segment ⊗ q_mount`: the identity,
/// except the hand IMU on the palm, which is turned 180° about the segment's y.
pub fn nominal_mount(imu: ImuId, placement: Placement) -> UnitQuaternion<f64> {
    match (imu, placement) {
        (ImuId::Hand, Placement::Palm) => rot_y(PI),
        _ => UnitQuaternion::identity(),
    }
}

/// How the two IMUs sit on the limb; turns sensor orientations and vectors into segment ones.
///
/// The limb does not change the mounts (the segment frames are defined per limb, see the module
/// docs), but it is kept here because every consumer of segment orientations needs it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Mounting {
    /// The limb the glove is on.
    pub limb: Limb,
    /// Where the hand IMU sits.
    pub placement: Placement,
}

impl Mounting {
    /// A mounting for this limb and placement.
    pub const fn new(limb: Limb, placement: Placement) -> Self {
        Mounting { limb, placement }
    }

    /// The segment orientation from a sensor orientation: `q_segment = q_sensor ⊗ q_mount⁻¹`.
    pub fn segment_from_sensor(
        &self,
        imu: ImuId,
        sensor: &UnitQuaternion<f64>,
    ) -> UnitQuaternion<f64> {
        sensor * nominal_mount(imu, self.placement).inverse()
    }

    /// The sensor orientation from a segment orientation: `q_sensor = q_segment ⊗ q_mount`.
    pub fn sensor_from_segment(
        &self,
        imu: ImuId,
        segment: &UnitQuaternion<f64>,
    ) -> UnitQuaternion<f64> {
        segment * nominal_mount(imu, self.placement)
    }

    /// A vector measured in sensor axes (for example an angular rate), in segment axes.
    pub fn vector_to_segment(&self, imu: ImuId, sensor_vector: &Vector3<f64>) -> Vector3<f64> {
        nominal_mount(imu, self.placement) * sensor_vector
    }

    /// Both segment orientations from both sensor orientations.
    pub fn segments(
        &self,
        hand_sensor: &UnitQuaternion<f64>,
        arm_sensor: &UnitQuaternion<f64>,
    ) -> Segments {
        Segments {
            hand: self.segment_from_sensor(ImuId::Hand, hand_sensor),
            arm: self.segment_from_sensor(ImuId::Arm, arm_sensor),
        }
    }
}

/// The orientations of the hand and forearm segments (segment → earth), see the module docs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Segments {
    /// The hand segment.
    pub hand: UnitQuaternion<f64>,
    /// The forearm segment.
    pub arm: UnitQuaternion<f64>,
}

impl Segments {
    /// The hand's rotation in the forearm's frame, `q_arm⁻¹ ⊗ q_hand`.
    pub fn relative(&self) -> UnitQuaternion<f64> {
        self.arm.inverse() * self.hand
    }

    /// Both segments turned by the same earth-frame rotation (applied on the left).
    pub fn rotated(&self, earth_rotation: &UnitQuaternion<f64>) -> Segments {
        Segments {
            hand: earth_rotation * self.hand,
            arm: earth_rotation * self.arm,
        }
    }
}

/// Wraps an angle in degrees into (−180°, 180°]. Non-finite input comes back unchanged.
pub fn wrap_deg(angle_deg: f64) -> f64 {
    if !angle_deg.is_finite() {
        return angle_deg;
    }
    let mut a = angle_deg % 360.0;
    if a > 180.0 {
        a -= 360.0;
    } else if a <= -180.0 {
        a += 360.0;
    }
    a
}

/// Wraps an angle in radians into (−π, π].
pub(crate) fn wrap_rad(angle_rad: f64) -> f64 {
    wrap_deg(angle_rad.to_degrees()).to_radians()
}

/// Rotation about the body x axis by `angle_rad`.
pub(crate) fn rot_x(angle_rad: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::x_axis(), angle_rad)
}

/// Rotation about the body y axis by `angle_rad`.
pub(crate) fn rot_y(angle_rad: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::y_axis(), angle_rad)
}

/// Rotation about the z axis by `angle_rad`.
pub(crate) fn rot_z(angle_rad: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), angle_rad)
}

/// The twist angle (radians, in (−π, π]) about the body y axis of a rotation, from its
/// swing-twist decomposition `q = swing ⊗ twist` with the twist about y applied first.
/// A rotation that is a pure 180° swing has no defined twist: 0 is returned.
pub(crate) fn twist_about_y(q: &UnitQuaternion<f64>) -> f64 {
    let (w, y) = (q.w, q.j);
    if w.abs() < 1e-12 && y.abs() < 1e-12 {
        return 0.0;
    }
    wrap_rad(2.0 * y.atan2(w))
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn wrap_keeps_half_open_interval() {
        assert_eq!(wrap_deg(180.0), 180.0);
        assert_eq!(wrap_deg(-180.0), 180.0);
        assert_eq!(wrap_deg(190.0), -170.0);
        assert_eq!(wrap_deg(-190.0), 170.0);
        assert_eq!(wrap_deg(540.0), 180.0);
        assert_eq!(wrap_deg(-361.0), -1.0);
        assert!(wrap_deg(f64::NAN).is_nan());
    }

    #[test]
    fn method_names_and_parse() {
        assert_eq!(AngleMethod::default(), AngleMethod::Anatomical);
        assert_eq!(AngleMethod::Anatomical.name(), "default");
        assert_eq!(AngleMethod::Thesis.to_string(), "thesis");
        assert_eq!(
            AngleMethod::parse(" Anatomical "),
            Ok(AngleMethod::Anatomical)
        );
        assert_eq!(
            "default".parse::<AngleMethod>(),
            Ok(AngleMethod::Anatomical)
        );
        assert_eq!(AngleMethod::parse("THESIS"), Ok(AngleMethod::Thesis));
        assert!(AngleMethod::parse("euler").is_err());
    }

    #[test]
    fn palm_mount_flips_x_and_z() {
        let m = Mounting::new(Limb::Right, Placement::Palm);
        let v = m.vector_to_segment(ImuId::Hand, &Vector3::new(1.0, 2.0, 3.0));
        assert_relative_eq!(v, Vector3::new(-1.0, 2.0, -3.0), epsilon = 1e-12);
        let arm = m.vector_to_segment(ImuId::Arm, &Vector3::new(1.0, 2.0, 3.0));
        assert_relative_eq!(arm, Vector3::new(1.0, 2.0, 3.0), epsilon = 1e-12);
        let seg = rot_z(0.3) * rot_x(0.2);
        let back = m.segment_from_sensor(ImuId::Hand, &m.sensor_from_segment(ImuId::Hand, &seg));
        assert_relative_eq!(back.angle_to(&seg), 0.0, epsilon = 1e-9);
    }

    #[test]
    fn twist_extracts_y_rotation_under_perpendicular_swing() {
        let q = rot_z(0.4) * rot_y(0.7);
        assert_relative_eq!(twist_about_y(&q), 0.7, epsilon = 1e-12);
        let q = rot_x(-1.1) * rot_y(-2.5);
        assert_relative_eq!(twist_about_y(&q), -2.5, epsilon = 1e-12);
    }
}
