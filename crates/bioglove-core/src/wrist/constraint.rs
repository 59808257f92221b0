//! The two IMUs' relative heading kept by the wrist's kinematic constraint where the magnetic field
//! cannot be trusted.
//!
//! Flexion and deviation come from the hand's rotation in the forearm's frame, so they depend on
//! the two sensors' *relative* heading, which each filter takes from its own magnetometer. A field
//! disturbed near one sensor turns that sensor's heading and so the wrist angles (a 240 mG object
//! beside the hand can turn its heading by 60° without changing the field's strength or dip).
//!
//! A filter with a separate heading offset (VQF: its 9D estimate is the 6D one turned about the
//! vertical by δ, the magnetometer's part) lets the relative heading be split in two: the 6D
//! estimates, whose relative heading drifts only with the gyro biases, and `δ_hand − δ_arm`, the
//! magnetometers' part. [`RelativeHeadingGuard`] keeps a trusted value of that part:
//!
//! - it follows `δ_hand − δ_arm` while that stays within [`INNOVATION_TOLERANCE_DEG`] of it;
//! - beyond, the field is taken as disturbed and the trusted value is held (the relative heading
//!   then comes from the gyros);
//! - while held, the wrist's kinematic constraint corrects it: the wrist has two rotational
//!   degrees of freedom (pronation happens in the forearm), so the hand's rotation in the
//!   forearm's frame has no twist about the hand's long axis (intrinsic x-z-y, see the
//!   [parent module](super)). A wrong relative heading shows up as such a twist wherever the hand's
//!   long axis is not horizontal; the held value is turned toward the heading that removes it
//!   (time constant [`KINEMATIC_TAU_S`]). That is the idea of D. Laidig, T. Seel et al.'s
//!   magnetometer-free joint angles from kinematic constraints ("Exploiting kinematic constraints
//!   to compensate magnetometer disturbances when calculating joint angles of approximate hinge
//!   joints from orientation estimates of inertial sensors", IEEE ICORR 2017), for the wrist's
//!   two degrees of freedom;
//! - the hold ends when the magnetometers' value comes back within half the tolerance (the
//!   disturbance left), or when for [`ACCEPT_AFTER_S`] the two IMUs have seen the same field
//!   strength and dip and the constraint does not contradict the magnetometers' value (the field
//!   was disturbed when the trusted value was taken, at start-up for example: it must not stay
//!   wrong for ever).

use core::f64::consts::PI;

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::{Segments, wrap_rad};

/// Largest difference between the magnetometers' relative heading and the trusted one still
/// followed, degrees.
pub const INNOVATION_TOLERANCE_DEG: f64 = 4.0;
/// Time constant with which the trusted value follows the magnetometers, seconds.
pub const FOLLOW_TAU_S: f64 = 20.0;
/// Time constant of the kinematic correction where the constraint is fully observable, s.
pub const KINEMATIC_TAU_S: f64 = 3.0;
/// Least sensitivity of the twist to the relative heading (sine of the hand axis's elevation)
/// for the constraint to be used.
pub const MIN_OBSERVABILITY: f64 = 0.25;
/// How long the two IMUs must see the same field before the magnetometers' value is accepted
/// again while the constraint does not contradict it, seconds.
pub const ACCEPT_AFTER_S: f64 = 10.0;
/// Largest twist (low-passed over the observable poses) at the magnetometers' value for the
/// constraint not to contradict it, degrees.
pub const ACCEPT_TWIST_DEG: f64 = 5.0;

/// What the guard did for one pair of orientations.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GuardOutput {
    /// The segments with the hand's heading corrected.
    pub segments: Segments,
    /// Whether the magnetometers' relative heading was refused (held, or kinematic).
    pub held: bool,
    /// The correction applied to the hand's heading, degrees.
    pub correction_deg: f64,
}

/// Keeps the two IMUs' relative heading; see the module docs.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RelativeHeadingGuard {
    trusted_rad: Option<f64>,
    held: bool,
    agree_s: f64,
    /// Low-passed twist at the magnetometers' value over observable poses, radians.
    twist_at_mag_rad: f64,
}

/// The twist (radians) about the hand's long axis of the hand's rotation in the forearm's frame,
/// the third angle of the intrinsic x-z-y decomposition.
pub fn wrist_twist_rad(segments: &Segments) -> f64 {
    let r = segments.relative().to_rotation_matrix();
    let m = r.matrix();
    m[(0, 2)].atan2(m[(0, 0)])
}

/// The hand turned about the vertical by `angle_rad`.
fn turned(segments: &Segments, angle_rad: f64) -> Segments {
    Segments {
        hand: UnitQuaternion::from_axis_angle(&Vector3::z_axis(), angle_rad) * segments.hand,
        arm: segments.arm,
    }
}

impl RelativeHeadingGuard {
    /// A guard with no trusted value yet (the first pair sets it).
    pub fn new() -> Self {
        RelativeHeadingGuard::default()
    }

    /// Whether the magnetometers' relative heading is currently refused.
    pub fn is_held(&self) -> bool {
        self.held
    }

    /// One pair: `segments` from the filters' (9D) orientations, `offsets_rad` the filters'
    /// heading offsets (hand, arm; δ of the module docs), `fields_agree` whether the two IMUs'
    /// latest fields have the same strength and dip, `dt_s` the time since the previous pair.
    pub fn update(
        &mut self,
        segments: &Segments,
        offsets_rad: (f64, f64),
        fields_agree: bool,
        dt_s: f64,
    ) -> GuardOutput {
        let dt = if dt_s.is_finite() && dt_s > 0.0 {
            dt_s.min(0.5)
        } else {
            0.0
        };
        let magnetic = wrap_rad(offsets_rad.0 - offsets_rad.1);
        let trusted = *self.trusted_rad.get_or_insert(magnetic);
        let innovation = wrap_rad(magnetic - trusted);
        let tolerance = INNOVATION_TOLERANCE_DEG.to_radians();

        // The constraint at the magnetometers' value: twist and its sensitivity to the heading.
        let twist = wrist_twist_rad(segments);
        let eps = 1e-3;
        let slope = (wrap_rad(wrist_twist_rad(&turned(segments, eps)) - twist)) / eps;
        let observable = slope.abs() >= MIN_OBSERVABILITY && twist.abs() < PI / 2.0;
        if observable {
            let k = dt / (dt + KINEMATIC_TAU_S);
            self.twist_at_mag_rad += k * (twist - self.twist_at_mag_rad);
        }
        self.agree_s = if fields_agree { self.agree_s + dt } else { 0.0 };

        let mut trusted = trusted;
        if self.held {
            let back = innovation.abs() <= 0.5 * tolerance;
            let accept = self.agree_s >= ACCEPT_AFTER_S
                && self.twist_at_mag_rad.abs() <= ACCEPT_TWIST_DEG.to_radians();
            if back || accept {
                self.held = false;
                trusted = magnetic;
                self.twist_at_mag_rad = 0.0;
            }
        } else if innovation.abs() > tolerance
            || self.twist_at_mag_rad.abs() > ACCEPT_TWIST_DEG.to_radians()
        {
            // The magnetometers moved away from the trusted value, or the constraint contradicts
            // them (a disturbance that turned the field from the start, or without changing its
            // strength and dip).
            self.held = true;
        }
        if !self.held {
            let k = dt / (dt + FOLLOW_TAU_S);
            trusted = wrap_rad(trusted + k * innovation);
        }
        // The constraint corrects the trusted value wherever it sees the heading: the
        // correction turns the hand by (trusted − magnetic); the twist there.
        let corrected = turned(segments, wrap_rad(trusted - magnetic));
        let raw = wrist_twist_rad(&corrected);
        let slope = wrap_rad(wrist_twist_rad(&turned(&corrected, eps)) - raw) / eps;
        // Far from the solution the linearisation only gives the direction: the step is
        // limited as if the twist were at most 30°.
        let t = raw.clamp(-PI / 6.0, PI / 6.0);
        if slope.abs() >= MIN_OBSERVABILITY {
            let k = dt / (dt + KINEMATIC_TAU_S) * slope.abs().min(1.0);
            trusted = wrap_rad(trusted - k * t / slope);
        }
        self.trusted_rad = Some(trusted);
        let correction = wrap_rad(trusted - magnetic);
        GuardOutput {
            segments: turned(segments, correction),
            held: self.held,
            correction_deg: correction.to_degrees(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::profile::Limb;
    use crate::wrist::WristAngles;
    use crate::wrist::model::{self, ArmPosture};

    fn pose(t: f64) -> Segments {
        // Forearm raised and turning, wrist flexing and deviating: the hand's long axis leaves
        // the horizontal, so the constraint sees the heading.
        let posture = ArmPosture::new(30.0 + 20.0 * (0.3 * t).sin(), 20.0);
        let angles = WristAngles::new(50.0 * (0.8 * t).sin(), 15.0 * (0.5 * t).sin(), 40.0);
        model::segments(Limb::Right, posture, angles)
    }

    fn flexion_error_deg(out: &GuardOutput, truth: &Segments) -> f64 {
        out.segments
            .relative()
            .angle_to(&truth.relative())
            .to_degrees()
    }

    #[test]
    fn twist_is_zero_on_the_model_and_not_with_a_turned_hand() {
        let s = pose(1.0);
        assert!(wrist_twist_rad(&s).abs() < 1e-9);
        // With the hand pointing 60° up, a turn about the vertical is mostly a twist.
        let up = model::segments(
            Limb::Right,
            ArmPosture::new(0.0, 60.0),
            WristAngles::new(10.0, 5.0, 0.0),
        );
        assert!(wrist_twist_rad(&up).abs() < 1e-9);
        assert!(wrist_twist_rad(&turned(&up, 0.3)).abs() > 0.2);
    }

    #[test]
    fn holds_the_relative_heading_through_a_disturbance_and_follows_it_otherwise() {
        let mut guard = RelativeHeadingGuard::new();
        let dt = 0.045;
        let mut worst: f64 = 0.0;
        for k in 0..2000 {
            let t = k as f64 * dt;
            let truth = pose(t);
            // The hand's magnetometer turns its heading by 40° between 20 and 60 s.
            let wrong = if (20.0..60.0).contains(&t) { 0.7 } else { 0.0 };
            let seen = turned(&truth, wrong);
            let out = guard.update(&seen, (wrong, 0.0), false, dt);
            worst = worst.max(flexion_error_deg(&out, &truth));
            assert_eq!(out.held, (20.0..60.0).contains(&t), "t = {t}");
        }
        assert!(worst < 0.5, "{worst}°");
    }

    #[test]
    fn a_wrong_start_converges_by_the_constraint_and_is_released_when_the_fields_agree() {
        let mut guard = RelativeHeadingGuard::new();
        let dt = 0.045;
        let mut last = f64::NAN;
        for k in 0..1500 {
            let t = k as f64 * dt;
            let truth = pose(t);
            // Disturbed from the start, by 60°, gone at 20 s; the fields agree from then on.
            let wrong = if t < 20.0 { 1.05 } else { 0.0 };
            let out = guard.update(&turned(&truth, wrong), (wrong, 0.0), t >= 20.0, dt);
            last = flexion_error_deg(&out, &truth);
            if (18.0..20.0).contains(&t) {
                // Within 18 s the constraint has pulled most of the 60° out.
                assert!(last < 10.0, "t = {t}: {last}°");
            }
        }
        assert!(last < 0.5, "{last}°");
        assert!(!guard.is_held());
    }
}
