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
//! estimates (gyro and accelerometer), whose relative heading drifts only with the gyro biases,
//! and one angle between them, the *relative heading* x here. Two things measure x:
//!
//! - **the field**: each IMU's latest reading, turned into its 6D frame, points at some heading;
//!   in the same field x is the difference of the two. That is trusted only when both IMUs see
//!   the same strength and dip ([`MagObservation::agrees_with`]) for [`FIELD_CONSISTENT_S`] and the value is
//!   steady. It does not use the filters' own magnetometer references, so a field that was
//!   disturbed when a filter started cannot lock a wrong value in (VQF keeps the reference it
//!   started with and refuses the true field as "new" for tens of seconds);
//! - **the wrist's kinematic constraint**: the wrist has two rotational degrees of freedom
//!   (pronation happens in the forearm), flexion about the forearm's x, then deviation about the
//!   hand's z, so those two axes stay perpendicular (no twist of the intrinsic x-z-y
//!   decomposition, see the [parent module](super)). With the hand's 6D frame turned by x that
//!   reads `f(x) = (R_arm·x̂)·(Rz(x)·R_hand·ẑ) = A cos x + B sin x + C = 0`, one equation per pose
//!   that sees x wherever both axes have a horizontal part. This is the 2-DoF constraint of
//!   D. Laidig, D. Lehmann, M.-A. Bégin, T. Seel, "Magnetometer-free realtime inertial motion
//!   tracking by exploitation of kinematic constraints in 2-DoF joints", IEEE EMBC 2019 (and for
//!   hinge joints D. Laidig, T. Schauer, T. Seel, "Exploiting kinematic constraints to compensate
//!   magnetometer disturbances when calculating joint angles of approximate hinge joints from
//!   orientation estimates of inertial sensors", IEEE ICORR 2017). As there, the poses of a
//!   window are fitted together: `Σ f_k(x)²` is a quadratic form in `(cos x, sin x, 1)`, so a
//!   3×3 matrix with exponential forgetting ([`CONSTRAINT_WINDOW_S`]) holds the whole window, and
//!   its global minimum is found by a scan, not by descending from the current value (which
//!   stalls or picks the wrong root when the current value is 150° off). The fit counts as
//!   *confident* when the window holds enough information ([`CONSTRAINT_MIN_INFORMATION`]), the
//!   poses fit ([`CONSTRAINT_MAX_RESIDUAL_DEG`]) and the cost's second minimum (a single pose has
//!   two roots) is clearly worse ([`CONSTRAINT_MIN_RIVAL`]): motion has made x observable.
//!
//! [`RelativeHeadingGuard`] keeps a value of x:
//!
//! - it follows the field (time constant [`FOLLOW_TAU_S`]; over the first [`FOLLOW_TAU_S`] of
//!   the session it is the mean of the values since the start, so that the first pair's noise
//!   does not linger) while that stays within [`INNOVATION_TOLERANCE_DEG`], both IMUs see the
//!   same strength and dip, and the field's value keeps the wrist within its range of motion
//!   (`PLAUSIBLE_DEG`: a field turned at one IMU without a change of strength or dip, invisible
//!   to the other tests, shows there when it would put the hand beside or behind the forearm);
//!   "the field" is the filters' own relative heading (`δ_hand − δ_arm`, smoothed by their
//!   magnetometer gains) where it agrees with the readings' within that tolerance, the
//!   readings' where it does not;
//! - otherwise the value is *held* (the gyros carry it), and the constraint corrects it: a
//!   confident fit more than [`SEED_DISTANCE_DEG`] away replaces it, and wherever a pose sees the
//!   heading a small step removes the remaining twist (time constant [`KINEMATIC_TAU_S`]);
//! - the hold ends when the field comes back to the held value, or when it has been consistent
//!   for [`FIELD_CONSISTENT_S`] since the hold began and the constraint does not contradict it;
//!   the value then jumps to the field's, even if the field was never seen undisturbed before.
//!   Once the two IMUs have been seen in different fields, that stretch must also include
//!   [`CONSISTENT_MOTION_DEG`] of wrist motion (a field that varies from place to place can look
//!   alike at both IMUs in one pose),
//!   and so must one after fields only roughly alike unless it moves the value by at most
//!   [`STILL_STEP_DEG`]; its value must not be one shown wrong in the last [`REFUTED_MEMORY_S`]
//!   (out of the wrist's range or contradicted by the constraint: x is one constant for every
//!   pose);
//! - the value is *confirmed* once a consistent field or a confident fit has agreed with it.
//!   Until then (a start-up in a disturbed field, before informative motion) it is a guess, and
//!   the session says so.

use core::f64::consts::PI;

use nalgebra::{Matrix2, Matrix3, UnitQuaternion, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use super::{MountingCalibration, Segments, wrap_rad};
use crate::fusion::{MagGate, MagObservation};

/// Largest difference between the field's relative heading and the kept one still followed,
/// degrees.
pub const INNOVATION_TOLERANCE_DEG: f64 = 4.0;
/// Time constant with which the kept value follows the field, seconds.
pub const FOLLOW_TAU_S: f64 = 20.0;
/// Time constant of the kinematic correction where the constraint is fully observable, s.
pub const KINEMATIC_TAU_S: f64 = 3.0;
/// Least sensitivity of the twist to the relative heading (sine of the hand axis's elevation)
/// for the constraint to be used.
pub const MIN_OBSERVABILITY: f64 = 0.25;
/// Time constant of the low-pass on the field's relative heading, seconds.
pub const FIELD_TAU_S: f64 = 2.0;
/// How long the two IMUs must see the same field strength and dip (within
/// [`CONSISTENT_FRACTION`] of the tolerances), with the field's relative heading staying within
/// [`INNOVATION_TOLERANCE_DEG`], for the field to count as consistent, seconds.
pub const FIELD_CONSISTENT_S: f64 = 3.0;
/// Once the two IMUs have been seen in different fields, how far the wrist must turn (the
/// relative orientation of the segments, from where the stretch began) during a consistent
/// stretch for it to count, degrees. A field that varies from place to place (a steel object
/// beside the hand) can look alike at both IMUs in one pose by chance; 30° moves the hand IMU by
/// a few centimetres, which such a field rarely survives unchanged, while a uniform one does.
/// Fields seen only roughly alike (within the tolerances, beyond [`CONSISTENT_FRACTION`] of them)
/// need the motion too where the stretch would move the kept value by more than
/// [`STILL_STEP_DEG`]: a magnet beside the hand turned its field by 58° while changing its
/// strength by 5 % and its dip by 3–7° as the hand moved, and was taken after one still stretch
/// of close agreement (`bench sim --seeds 6 --condition inhomogeneous_field`: radial_palm_down
/// seed 3, deviation RMSE 46.4° → 0.2°).
pub const CONSISTENT_MOTION_DEG: f64 = 30.0;
/// The largest step a still consistent stretch may make to the kept value after fields seen only
/// roughly alike, degrees (twice [`INNOVATION_TOLERANCE_DEG`]). Two IMUs in a clean room can
/// differ in dip by 6° before the accelerometer offsets are estimated; their field then corrects
/// the start's guess by a few degrees, which a palm-down deviation never turns the wrist far
/// enough to allow otherwise (`bench sim --seed 5 --scenario radial_palm_down --condition
/// misaligned_calibrated`: deviation RMSE 3.1° with the motion required, 1.5° with this step).
pub const STILL_STEP_DEG: f64 = 8.0;
/// How long a field value shown wrong (out of the wrist's range, or contradicted by the
/// constraint) stays refuted, seconds: the relative heading is one constant for all poses, so
/// the same value seen again in a pose that cannot refute it is still wrong.
pub const REFUTED_MEMORY_S: f64 = 120.0;
/// Share of the field agreement tolerances ([`MagObservation::agrees_with`]) within which the
/// two IMUs' fields (their differences low-passed with [`FIELD_TAU_S`]) must agree to count as
/// consistent: a disturbance can turn the field a long
/// way while changing its strength by 10 % and its dip by 5°, and two IMUs in one room differ by
/// their calibration errors only (a few percent, a degree or two).
pub const CONSISTENT_FRACTION: f64 = 0.5;
/// Least length of the low-passed unit vector of the field's relative heading for it to count
/// as steady (0.985: a spread of about ±10°).
pub const FIELD_STEADY: f64 = 0.985;
/// Largest RMS twist of the constraint fit's poses at the field's value for the constraint not to
/// contradict it (where the poses hold [`CONSTRAINT_MIN_INFORMATION`]), degrees.
pub const ACCEPT_TWIST_DEG: f64 = 5.0;
/// Time constant of the constraint fit's forgetting, seconds.
pub const CONSTRAINT_WINDOW_S: f64 = 20.0;
/// Least information of the fit, `Σ f'(x)²` over the window at its minimum, for it to count:
/// about 4 s of poses at 22 Hz with the heading's effect on the twist half of its largest.
pub const CONSTRAINT_MIN_INFORMATION: f64 = 20.0;
/// Largest RMS twist residual at the fit's minimum for it to count, degrees: the poses must
/// agree with one relative heading.
pub const CONSTRAINT_MAX_RESIDUAL_DEG: f64 = 5.0;
/// Least excess of the fit's cost `Σ f(x)²` at its second minimum over its first for the fit to
/// count (for instance 80 poses twisted by 9°).
pub const CONSTRAINT_MIN_RIVAL: f64 = 2.0;
/// A confident fit this far from the kept value replaces it, degrees.
pub const SEED_DISTANCE_DEG: f64 = 20.0;
/// Largest distance between a confident fit and the field (or the kept value) for them to agree,
/// degrees.
pub const CONSTRAINT_AGREE_DEG: f64 = 10.0;

/// The two IMUs' latest fields for one pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldPair {
    /// The relative heading x (see the module docs) the two readings imply: the heading of the
    /// arm's reading in its 6D frame minus the hand's in its own, radians.
    pub relative_heading_rad: f64,
    /// The hand's reading: strength and dip.
    pub hand: MagObservation,
    /// The arm's reading.
    pub arm: MagObservation,
}

/// What the guard did for one pair of orientations.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GuardOutput {
    /// The segments with the hand's heading corrected.
    pub segments: Segments,
    /// Whether the field's relative heading was refused (held, or kinematic).
    pub held: bool,
    /// Whether the kept relative heading has been confirmed by a consistent field or a
    /// confident constraint fit since the start.
    pub confirmed: bool,
    /// The correction applied to the hand's heading, degrees.
    pub correction_deg: f64,
}

/// The constraint fit over a forgetting window: `Σ λ^age (v·u(x))²` with
/// `u(x) = (cos x, sin x, 1)`, kept as the matrix `Σ λ^age v vᵀ`.
#[derive(Debug, Clone, PartialEq)]
struct ConstraintFit {
    m: Matrix3<f64>,
    /// `Σ λ^age`: the window's pose count.
    poses: f64,
}

impl Default for ConstraintFit {
    fn default() -> Self {
        ConstraintFit {
            m: Matrix3::zeros(),
            poses: 0.0,
        }
    }
}

fn unit_u(x: f64) -> Vector3<f64> {
    Vector3::new(x.cos(), x.sin(), 1.0)
}

impl ConstraintFit {
    /// Adds one pose (6D segment orientations) after forgetting over `dt_s`.
    fn push(&mut self, hand: &UnitQuaternion<f64>, arm: &UnitQuaternion<f64>, dt_s: f64) {
        let a = arm * Vector3::x();
        let b = hand * Vector3::z();
        let v = Vector3::new(a.x * b.x + a.y * b.y, a.y * b.x - a.x * b.y, a.z * b.z);
        let lambda = (-dt_s / CONSTRAINT_WINDOW_S).exp();
        self.m = self.m * lambda + v * v.transpose();
        self.poses = self.poses * lambda + 1.0;
    }

    fn cost(&self, x: f64) -> f64 {
        let u = unit_u(x);
        u.dot(&(self.m * u))
    }

    /// The global minimum of the cost if the fit is confident (see the module docs); minima
    /// where the current pose (6D segment orientations) would be anatomically impossible are
    /// left out.
    fn solve(&self, hand: &UnitQuaternion<f64>, arm: &UnitQuaternion<f64>) -> Option<f64> {
        const STEPS: usize = 120;
        let step = 2.0 * PI / STEPS as f64;
        let costs: Vec<f64> = (0..STEPS).map(|i| self.cost(i as f64 * step)).collect();
        // Local minima of the scan (a trigonometric polynomial of degree 2 has at most two).
        let mut minima: Vec<usize> = (0..STEPS)
            .filter(|&i| {
                let prev = costs[(i + STEPS - 1) % STEPS];
                let next = costs[(i + 1) % STEPS];
                costs[i] < prev && costs[i] <= next
            })
            .filter(|&i| plausible(hand, arm, i as f64 * step))
            .collect();
        minima.sort_by(|&i, &j| costs[i].total_cmp(&costs[j]));
        let &best = minima.first()?;
        // Newton steps on the derivative, each within one scan step.
        let mut x = best as f64 * step;
        for _ in 0..4 {
            let (d1, d2) = self.derivatives(x);
            if d2 <= 0.0 {
                break;
            }
            x += (-d1 / d2).clamp(-step, step);
        }
        let j = self.cost(x).max(0.0);
        let information = self.information(x);
        let residual = self.residual(x);
        let rival = minima.get(1).map_or(f64::INFINITY, |&i| costs[i]) - j;
        (information >= CONSTRAINT_MIN_INFORMATION
            && residual <= CONSTRAINT_MAX_RESIDUAL_DEG.to_radians().sin()
            && rival >= CONSTRAINT_MIN_RIVAL)
            .then(|| wrap_rad(x))
    }

    /// `Σ f'(x)²` over the window: how much the poses see the heading at `x`.
    fn information(&self, x: f64) -> f64 {
        let du = Vector3::new(-x.sin(), x.cos(), 0.0);
        du.dot(&(self.m * du))
    }

    /// RMS of the residuals `f(x)` over the window.
    fn residual(&self, x: f64) -> f64 {
        (self.cost(x).max(0.0) / self.poses.max(1.0)).sqrt()
    }

    /// Whether the window's poses see the heading at `x` and do not fit it.
    fn contradicts(&self, x: f64) -> bool {
        self.information(x) >= CONSTRAINT_MIN_INFORMATION
            && self.residual(x) > ACCEPT_TWIST_DEG.to_radians().sin()
    }

    /// First and second derivatives of the cost at `x`.
    fn derivatives(&self, x: f64) -> (f64, f64) {
        let u = unit_u(x);
        let du = Vector3::new(-x.sin(), x.cos(), 0.0);
        let ddu = Vector3::new(-x.cos(), -x.sin(), 0.0);
        let mu = self.m * u;
        (
            2.0 * du.dot(&mu),
            2.0 * (ddu.dot(&mu) + du.dot(&(self.m * du))),
        )
    }
}

/// Largest deviation, flexion and twist of a plausible wrist pose, degrees: beyond the
/// wrist's range of motion with a margin (normal ranges: 30° ulnar, 80° flexion).
const PLAUSIBLE_DEG: [f64; 3] = [60.0, 120.0, 45.0];

/// Whether the hand (6D) turned by `x` about the vertical makes a wrist pose within
/// [`PLAUSIBLE_DEG`] with the forearm: a single pose satisfies the constraint at two headings,
/// and the second often has the hand pointing back at the elbow.
fn plausible(hand: &UnitQuaternion<f64>, arm: &UnitQuaternion<f64>, x: f64) -> bool {
    let r = (arm.inverse() * about_z(x) * hand).to_rotation_matrix();
    let m = r.matrix();
    // Intrinsic x-z-y: m01 = −sin(deviation), flexion = atan2(m21, m11), twist = atan2(m02, m00).
    let [deviation, flexion, twist] = PLAUSIBLE_DEG.map(f64::to_radians);
    m[(0, 1)].abs() <= deviation.sin()
        && m[(2, 1)].atan2(m[(1, 1)]).abs() <= flexion
        && m[(0, 2)].atan2(m[(0, 0)]).abs() <= twist
}

/// The relative heading x that puts the hand's long axis (6D) over the forearm's seen from above;
/// `None` when either is near vertical.
fn in_line(hand: &UnitQuaternion<f64>, arm: &UnitQuaternion<f64>) -> Option<f64> {
    let (h, a) = (hand * Vector3::y(), arm * Vector3::y());
    let horizontal = |v: &Vector3<f64>| v.x.hypot(v.y) >= MIN_OBSERVABILITY;
    (horizontal(&h) && horizontal(&a)).then(|| wrap_rad(a.y.atan2(a.x) - h.y.atan2(h.x)))
}

/// Largest bias [`NeutralHeading`] accepts, degrees: the residues of the glove's `cal` give a
/// few; more is a field disturbed at one IMU during the pose, or a pose that was not neutral.
pub const MAX_FIELD_BIAS_DEG: f64 = 20.0;

/// Least span of forearm roll in the palm step for the bias's change with roll to be fitted,
/// degrees.
pub const MIN_ROLL_SPAN_DEG: f64 = 40.0;

/// Fastest forearm turn of a pair taken in the palm step, °/s: the filters' estimates lag a
/// fast turn (about 2° at 45 °/s and 22 Hz, see [`crate::fusion`]), more than the bias sought.
/// `bench sim --seeds 6`, `misaligned_calibrated`: 291 rows over with it, 292 without (303 and
/// 305 with a palm step that does not hold).
pub const MAX_TURNING_RATE_DPS: f64 = 80.0;

/// The forearm's roll about its long axis: 0 with its x (the flexion axis) up, as thumb-up;
/// `None` with the long axis near vertical.
fn forearm_roll_rad(arm: &UnitQuaternion<f64>) -> Option<f64> {
    let (x, y) = (arm * Vector3::x(), arm * Vector3::y());
    let up = Vector3::z() - y * y.z;
    (up.norm() >= 0.5).then(|| {
        let up = up.normalize();
        y.dot(&up.cross(&x)).atan2(up.dot(&x))
    })
}

/// What the two magnetometers' residues put into the field's relative heading, as a function of
/// the forearm's roll `r` away from the neutral pose's: `b(r) = a + c·(cos r − 1) + s·sin r`, `r`
/// clamped to the roll seen when it was measured. A residue turns with its sensor, so its
/// heading error changes sinusoidally as the forearm rolls; changes with elevation are not
/// covered.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FieldBias {
    /// At the neutral pose, radians.
    pub neutral_rad: f64,
    /// The cosine term, radians.
    pub cos_rad: f64,
    /// The sine term, radians.
    pub sin_rad: f64,
    /// The forearm's roll at the neutral pose (`forearm_roll_rad`), radians.
    pub neutral_roll_rad: f64,
    /// The roll range it was measured over, from the neutral pose's, radians.
    pub roll_range_rad: (f64, f64),
}

impl FieldBias {
    /// The bias with the forearm segment at `arm` (sensor frames turned to segments), radians.
    pub fn at(&self, arm: &UnitQuaternion<f64>) -> f64 {
        match forearm_roll_rad(arm) {
            Some(r) => {
                let r = wrap_rad(r - self.neutral_roll_rad)
                    .clamp(self.roll_range_rad.0, self.roll_range_rad.1);
                self.neutral_rad + self.cos_rad * (r.cos() - 1.0) + self.sin_rad * r.sin()
            }
            None => self.neutral_rad,
        }
    }
}

/// The field's relative heading against the wrist's kinematics while the hand is in line with
/// the forearm: the mounting calibration's neutral pose and its palm-down-and-up step. There the
/// true relative heading is known (`in_line` of the 6D segments, once the mounts are); the two
/// magnetometers' hard-iron residues put their relative heading a few degrees off it, which
/// reads as flexion thumb-up and as deviation palm-down, where the constraint cannot see the
/// heading. The differences give a [`FieldBias`] ([`RelativeHeadingGuard::set_field_bias`]); the
/// mounts stay free of the magnetometers ([`super::mounting`]).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct NeutralHeading {
    neutral: Vec<NeutralPair>,
    turning: Vec<NeutralPair>,
}

/// One pair with the hand in line: both sensors' orientations (hand, arm; 9D), the filters'
/// heading offsets δ and the field's value of x.
type NeutralPair = (UnitQuaternion<f64>, UnitQuaternion<f64>, (f64, f64), f64);

impl NeutralHeading {
    /// Fewest pairs for a bias.
    pub const MIN_PAIRS: usize = 10;

    /// No pairs yet.
    pub fn new() -> Self {
        NeutralHeading::default()
    }

    fn pair(
        hand_sensor: &UnitQuaternion<f64>,
        arm_sensor: &UnitQuaternion<f64>,
        offsets_rad: (f64, f64),
        field: Option<FieldPair>,
    ) -> Option<NeutralPair> {
        let f = field.filter(|f| f.hand.agrees_with(&f.arm))?;
        (f.relative_heading_rad.is_finite()
            && offsets_rad.0.is_finite()
            && offsets_rad.1.is_finite())
        .then_some((
            *hand_sensor,
            *arm_sensor,
            offsets_rad,
            f.relative_heading_rad,
        ))
    }

    /// One pair of the neutral pose: both sensors' orientations (sensor → earth, 9D), the
    /// filters' heading offsets (hand, arm) and the fields. Pairs whose fields disagree in
    /// strength or dip are not taken.
    pub fn push(
        &mut self,
        hand_sensor: &UnitQuaternion<f64>,
        arm_sensor: &UnitQuaternion<f64>,
        offsets_rad: (f64, f64),
        field: Option<FieldPair>,
    ) {
        self.neutral
            .extend(Self::pair(hand_sensor, arm_sensor, offsets_rad, field));
    }

    /// [`NeutralHeading::push`] for a pair of the palm-down-and-up step (wrist straight, forearm
    /// rolling), with the forearm IMU's rate (°/s): pairs turning faster than
    /// [`MAX_TURNING_RATE_DPS`] are not taken.
    pub fn push_turning(
        &mut self,
        hand_sensor: &UnitQuaternion<f64>,
        arm_sensor: &UnitQuaternion<f64>,
        offsets_rad: (f64, f64),
        field: Option<FieldPair>,
        arm_rate_dps: f64,
    ) {
        // A non-finite rate is not slow either.
        if !arm_rate_dps.is_finite() || arm_rate_dps > MAX_TURNING_RATE_DPS {
            return;
        }
        self.turning
            .extend(Self::pair(hand_sensor, arm_sensor, offsets_rad, field));
    }

    /// Pairs taken (neutral, turning).
    pub fn pairs(&self) -> (usize, usize) {
        (self.neutral.len(), self.turning.len())
    }

    /// The field's bias with the mounts of `calibration`; `None` with fewer than
    /// [`NeutralHeading::MIN_PAIRS`] neutral pairs, with a forearm or hand near vertical there,
    /// or with a neutral bias beyond [`MAX_FIELD_BIAS_DEG`]. The change with roll is fitted only
    /// when the turning pairs span [`MIN_ROLL_SPAN_DEG`] and keep it within that limit.
    pub fn field_bias(&self, calibration: &MountingCalibration) -> Option<FieldBias> {
        if self.neutral.len() < Self::MIN_PAIRS {
            return None;
        }
        // Per pair: the forearm's roll and the field's difference from the hand in line.
        let difference = |(hand, arm, (dh, da), field): &NeutralPair| {
            let s = calibration.segments(hand, arm);
            let (hand6, arm6) = (about_z(-dh) * s.hand, about_z(-da) * s.arm);
            Some((
                forearm_roll_rad(&arm6)?,
                wrap_rad(field - in_line(&hand6, &arm6)?),
            ))
        };
        let neutral: Vec<(f64, f64)> =
            self.neutral.iter().map(difference).collect::<Option<_>>()?;
        let sum: Vector2<f64> = neutral
            .iter()
            .map(|(_, d)| Vector2::new(d.cos(), d.sin()))
            .sum();
        let at_neutral = sum.y.atan2(sum.x);
        let limit = MAX_FIELD_BIAS_DEG.to_radians();
        if at_neutral.abs() > limit {
            return None;
        }
        let rolls: Vector2<f64> = neutral
            .iter()
            .map(|(r, _)| Vector2::new(r.cos(), r.sin()))
            .sum();
        let neutral_roll = rolls.y.atan2(rolls.x);
        let only_neutral = FieldBias {
            neutral_rad: at_neutral,
            neutral_roll_rad: neutral_roll,
            ..FieldBias::default()
        };
        // Rolls from the neutral pose's.
        let from_neutral = |(r, d): (f64, f64)| (wrap_rad(r - neutral_roll), d);
        let neutral: Vec<(f64, f64)> = neutral.into_iter().map(from_neutral).collect();
        let turning: Vec<(f64, f64)> = self
            .turning
            .iter()
            .filter_map(difference)
            .map(from_neutral)
            .collect();
        let (low, high) = turning
            .iter()
            .chain(&neutral)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), (r, _)| {
                (l.min(*r), h.max(*r))
            });
        if turning.len() < Self::MIN_PAIRS || high - low < MIN_ROLL_SPAN_DEG.to_radians() {
            return Some(only_neutral);
        }
        // Least squares of d − a = c·(cos r − 1) + s·sin r over the turning pairs, a the neutral
        // pose's (it is measured still; the turning pairs only show the change with roll).
        let mut h = Matrix2::zeros();
        let mut g = Vector2::zeros();
        for (r, d) in &turning {
            let j = Vector2::new(r.cos() - 1.0, r.sin());
            h += j * j.transpose();
            g += j * wrap_rad(d - at_neutral);
        }
        let Some(cs) = h.try_inverse().map(|inv| inv * g) else {
            return Some(only_neutral);
        };
        let bias = FieldBias {
            cos_rad: cs.x,
            sin_rad: cs.y,
            roll_range_rad: (low, high),
            ..only_neutral
        };
        let within = (0..=8).all(|k| {
            let r = low + (high - low) * f64::from(k) / 8.0;
            (at_neutral + bias.cos_rad * (r.cos() - 1.0) + bias.sin_rad * r.sin()).abs() <= limit
        });
        Some(if within { bias } else { only_neutral })
    }
}

/// Keeps the two IMUs' relative heading; see the module docs.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RelativeHeadingGuard {
    trusted_rad: Option<f64>,
    held: bool,
    confirmed: bool,
    agree_s: f64,
    /// Low-passed unit vector of the field's relative heading.
    field_lp: Option<Vector2<f64>>,
    /// The field's value where the current consistent stretch began.
    stretch_start_rad: Option<f64>,
    /// The segments' relative orientation where it began, and how far the wrist has turned
    /// from it since, radians.
    stretch_pose: Option<UnitQuaternion<f64>>,
    stretch_motion_rad: f64,
    /// Whether the two IMUs have been seen in different fields ([`MagObservation::agrees_with`])
    /// since the value was last confirmed: a consistent stretch must then include motion
    /// ([`CONSISTENT_MOTION_DEG`]).
    fields_differed: bool,
    /// Whether they have been seen in fields only roughly alike (within the tolerances, not
    /// within [`CONSISTENT_FRACTION`] of them) since then: a consistent stretch must then include
    /// motion unless it moves the kept value by at most [`STILL_STEP_DEG`].
    fields_rough: bool,
    /// The latest field value shown wrong, and how long ago, seconds.
    refuted: Option<(f64, f64)>,
    /// Low-passed differences of the two fields: relative strength, dip (degrees).
    difference_lp: Option<(f64, f64)>,
    fit: ConstraintFit,
    /// Pairs since the start (the first pair sets the value from one pair's field).
    pairs: u32,
    /// What the field's relative heading was off by with the hand in line during the mounting
    /// calibration ([`NeutralHeading`]): taken off every field value.
    field_bias: FieldBias,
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

fn about_z(angle_rad: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), angle_rad)
}

impl RelativeHeadingGuard {
    /// A guard with no value yet (the first pair sets it).
    pub fn new() -> Self {
        RelativeHeadingGuard::default()
    }

    /// Whether the field's relative heading is currently refused.
    pub fn is_held(&self) -> bool {
        self.held
    }

    /// Takes `bias` off every field value from now on: what the two magnetometers' residues put
    /// into their relative heading, as the mounting calibration showed it
    /// ([`NeutralHeading::field_bias`]).
    pub fn set_field_bias(&mut self, bias: FieldBias) {
        self.field_bias = bias;
    }

    /// The bias taken off the field's values (zero unless set).
    pub fn field_bias(&self) -> FieldBias {
        self.field_bias
    }

    /// Whether a pair has been seen.
    pub fn is_started(&self) -> bool {
        self.trusted_rad.is_some()
    }

    /// Whether the kept relative heading has been confirmed (see the module docs).
    pub fn is_confirmed(&self) -> bool {
        self.confirmed
    }

    /// One pair: `segments` from the filters' (9D) orientations, `offsets_rad` the filters'
    /// heading offsets (hand, arm; δ of the module docs), `field` the two IMUs' latest fields
    /// (`None` when either has none), `dt_s` the time since the previous pair.
    pub fn update(
        &mut self,
        segments: &Segments,
        offsets_rad: (f64, f64),
        field: Option<FieldPair>,
        dt_s: f64,
    ) -> GuardOutput {
        let dt = if dt_s.is_finite() && dt_s > 0.0 {
            dt_s.min(0.5)
        } else {
            0.0
        };
        // The filters' own relative heading: the 9D segments have it. As a measurement of x the
        // field's values lose the bias the neutral pose showed.
        let filters = wrap_rad(offsets_rad.0 - offsets_rad.1);
        let bias = self.field_bias.at(&segments.arm);
        let magnetic = wrap_rad(filters - bias);
        let agree = field.is_some_and(|f| f.hand.agrees_with(&f.arm));
        // The closer agreement is judged on low-passed differences: in motion each dip carries
        // the accelerometer's error of the moment.
        if let Some(f) = field {
            let norm = f.hand.norm_mg / f.arm.norm_mg - 1.0;
            let dip = match (f.hand.dip_deg, f.arm.dip_deg) {
                (Some(h), Some(a)) => Some(h - a),
                _ => None,
            };
            let k = dt / (dt + FIELD_TAU_S);
            self.difference_lp = Some(match self.difference_lp {
                Some((n, d)) => (n + k * (norm - n), dip.map_or(d, |x| d + k * (x - d))),
                None => (norm, dip.unwrap_or(0.0)),
            });
        }
        let close = agree
            && self.difference_lp.is_some_and(|(n, d)| {
                n.abs() <= CONSISTENT_FRACTION * MagGate::NORM_TOLERANCE
                    && d.abs() <= CONSISTENT_FRACTION * MagGate::DIP_TOLERANCE_DEG
            });
        if let Some(f) = field.filter(|f| f.relative_heading_rad.is_finite()) {
            let x = f.relative_heading_rad - bias;
            let u = Vector2::new(x.cos(), x.sin());
            // Averaged over the consistent stretch only: a disturbance's values must not linger.
            self.field_lp = Some(match self.field_lp {
                Some(lp) if close => lp + (u - lp) * (dt / (dt + FIELD_TAU_S)),
                _ => u,
            });
        }
        let tolerance = INNOVATION_TOLERANCE_DEG.to_radians();
        // Where the filters' own relative heading agrees with the readings' it is the better
        // measurement (their magnetometer corrections average over τ_mag); where it does not, a
        // filter holds a heading the field no longer supports (it started in a disturbed field,
        // or rejects a field that came back), and the readings' value counts.
        let readings = self.field_lp.map(|v| v.y.atan2(v.x));
        let measured = match readings {
            Some(r) if wrap_rad(magnetic - r).abs() > tolerance => r,
            _ => magnetic,
        };
        if field.is_some() {
            self.fields_differed |= !agree;
            self.fields_rough |= !close;
        }
        // A consistent stretch: the fields agree closely and the value stays within the
        // tolerance of where the stretch began (a disturbance coming in slowly keeps moving it).
        let pose = segments.relative();
        match (self.stretch_start_rad, self.stretch_pose) {
            (Some(start), Some(from)) if close && wrap_rad(measured - start).abs() <= tolerance => {
                self.agree_s += dt;
                self.stretch_motion_rad = self.stretch_motion_rad.max(from.angle_to(&pose));
            }
            _ => {
                self.agree_s = 0.0;
                self.stretch_start_rad = close.then_some(measured);
                self.stretch_pose = close.then_some(pose);
                self.stretch_motion_rad = 0.0;
            }
        }
        let steady = self.field_lp.is_some_and(|v| v.norm() >= FIELD_STEADY);
        // The 6D frames, where the constraint fit lives.
        let hand6 = about_z(-offsets_rad.0) * segments.hand;
        let arm6 = about_z(-offsets_rad.1) * segments.arm;
        let first = self.trusted_rad.is_none();
        // A field whose value would put the wrist beyond its range of motion is disturbed at one
        // IMU, however alike the two look (same strength and dip, turned).
        let possible = plausible(&hand6, &arm6, measured);
        if first && !(close && possible) {
            // A start in fields that differ, or with no field pair (a field with no usable
            // heading, as where an object cancels its horizontal part), is not followed: the
            // filters' value is arbitrary there. Start from the hand in line with the forearm
            // seen from above, which is off by the wrist's angle in the horizontal plane at most.
            self.held = true;
            self.trusted_rad = Some(in_line(&hand6, &arm6).unwrap_or(measured));
        }
        let mut trusted = *self.trusted_rad.get_or_insert(measured);
        self.fit.push(&hand6, &arm6, dt);
        let fit = self.fit.solve(&hand6, &arm6);

        // The constraint contradicts the field where the window's poses see the heading and do
        // not fit the field's value.
        let contradicted = self.fit.contradicts(measured)
            || fit
                .is_some_and(|c| wrap_rad(measured - c).abs() > CONSTRAINT_AGREE_DEG.to_radians());
        if !possible || contradicted {
            self.refuted = Some((measured, 0.0));
        } else if let Some((x, age)) = self.refuted {
            self.refuted = (age + dt <= REFUTED_MEMORY_S).then_some((x, age + dt));
        }
        let refuted = self
            .refuted
            .is_some_and(|(x, _)| wrap_rad(measured - x).abs() <= 2.0 * tolerance);
        // Fields that looked alike only roughly may be a clean room seen through the sensors'
        // errors (a start before the accelerometer offsets are known) or a field that varies from
        // place to place: still, their value may refine the kept one, not replace it.
        let small_step = wrap_rad(measured - trusted).abs() <= STILL_STEP_DEG.to_radians();
        let needs_motion = self.fields_differed || (self.fields_rough && !small_step);
        let moved = !needs_motion || self.stretch_motion_rad >= CONSISTENT_MOTION_DEG.to_radians();
        let consistent = self.agree_s >= FIELD_CONSISTENT_S
            && moved
            && steady
            && !contradicted
            && possible
            && !refuted;

        let innovation = wrap_rad(measured - trusted);
        if self.held {
            let back = self.confirmed && agree && innovation.abs() <= 0.5 * tolerance;
            if back || consistent {
                self.held = false;
                trusted = measured;
            }
        } else if (field.is_some() && !agree)
            || innovation.abs() > tolerance
            || contradicted
            || !possible
        {
            // The field moved away from the kept value, the two IMUs see different fields, the
            // constraint contradicts the field or the field's value puts the wrist out of its
            // range (a disturbance that turned it without changing its strength and dip).
            self.held = true;
            // The stretch that led here does not vouch for the field: its low-passed values lag
            // a disturbance coming in, so consistency must be shown anew from this pair on.
            self.agree_s = 0.0;
            self.stretch_start_rad = close.then_some(measured);
            self.stretch_pose = close.then_some(pose);
            self.stretch_motion_rad = 0.0;
        }
        self.pairs = self.pairs.saturating_add(1);
        if !self.held {
            // The first value is one pair's worth of the field's noise (about 1.5° at the glove's
            // magnetometers, more while the filters' own headings settle): over the first
            // FOLLOW_TAU_S the kept value is the mean of the pairs since the start, then it
            // forgets at the slow rate.
            let k = (dt / (dt + FOLLOW_TAU_S)).max(1.0 / f64::from(self.pairs));
            trusted = wrap_rad(trusted + k * innovation);
            if consistent {
                self.confirmed = true;
                self.fields_differed = false;
                self.fields_rough = false;
            }
        }
        if let Some(c) = fit {
            let off = wrap_rad(trusted - c).abs();
            if off > SEED_DISTANCE_DEG.to_radians() {
                // Motion has shown the relative heading, and it is not the kept one.
                trusted = c;
                self.held = true;
            }
            if off <= CONSTRAINT_AGREE_DEG.to_radians() || off > SEED_DISTANCE_DEG.to_radians() {
                self.confirmed = true;
            }
        }
        // The constraint corrects the kept value wherever a pose sees the heading: the
        // correction turns the hand by (trusted − magnetic); the twist there.
        let corrected = turned(segments, wrap_rad(trusted - filters));
        let raw = wrist_twist_rad(&corrected);
        let eps = 1e-3;
        let slope = wrap_rad(wrist_twist_rad(&turned(&corrected, eps)) - raw) / eps;
        // Far from the solution the linearisation only gives the direction: the step is
        // limited as if the twist were at most 30°.
        let t = raw.clamp(-PI / 6.0, PI / 6.0);
        if slope.abs() >= MIN_OBSERVABILITY {
            let k = dt / (dt + KINEMATIC_TAU_S) * slope.abs().min(1.0);
            trusted = wrap_rad(trusted - k * t / slope);
        }
        self.trusted_rad = Some(trusted);
        let correction = wrap_rad(trusted - filters);
        GuardOutput {
            segments: turned(segments, correction),
            held: self.held,
            confirmed: self.confirmed,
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

    /// The fields of both IMUs for the guard: the hand's turned by `wrong` (radians, what its
    /// filter then follows), and with a dip `dip_off_deg` away from the arm's.
    fn fields(wrong: f64, dip_off_deg: f64) -> Option<FieldPair> {
        let earth = MagObservation {
            norm_mg: 480.0,
            dip_deg: Some(60.0),
        };
        Some(FieldPair {
            relative_heading_rad: wrong,
            hand: MagObservation {
                dip_deg: Some(60.0 + dip_off_deg),
                ..earth
            },
            arm: earth,
        })
    }

    #[test]
    fn holds_the_relative_heading_through_a_disturbance_and_follows_it_otherwise() {
        let mut guard = RelativeHeadingGuard::new();
        let dt = 0.045;
        let mut worst: f64 = 0.0;
        for k in 0..2000 {
            let t = k as f64 * dt;
            let truth = pose(t);
            // The hand's field turns its heading by 40° and its dip by 15° between 20 and 60 s.
            let disturbed = (20.0..60.0).contains(&t);
            let wrong = if disturbed { 0.7 } else { 0.0 };
            let dip = if disturbed { 15.0 } else { 0.0 };
            let seen = turned(&truth, wrong);
            let out = guard.update(&seen, (wrong, 0.0), fields(wrong, dip), dt);
            worst = worst.max(flexion_error_deg(&out, &truth));
            assert_eq!(out.held, disturbed, "t = {t}");
            // Confirmed once the field has been consistent for a while (or the constraint has
            // agreed with it), and from then on.
            if k == 0 {
                assert!(!out.confirmed);
            } else if t >= FIELD_CONSISTENT_S + 0.1 {
                assert!(out.confirmed, "t = {t}");
            }
        }
        assert!(worst < 0.5, "{worst}°");
    }

    #[test]
    fn a_field_bias_from_the_neutral_pose_is_taken_off_the_field() {
        // A pose the constraint cannot see the heading in: forearm thumb-up, flexion only.
        let thumb_up = |t: f64| {
            model::segments(
                Limb::Right,
                ArmPosture::new(0.0, 0.0),
                WristAngles::new(40.0 * (0.5 * t).sin(), 0.0, 0.0),
            )
        };
        let dt = 0.045;
        let bias = 6f64.to_radians();
        let worst = |set: bool| {
            let mut guard = RelativeHeadingGuard::new();
            if set {
                guard.set_field_bias(FieldBias {
                    neutral_rad: bias,
                    ..FieldBias::default()
                });
            }
            let mut worst: f64 = 0.0;
            for k in 0..600 {
                let truth = thumb_up(k as f64 * dt);
                // The filters and the readings both carry the residues' bias.
                let out = guard.update(&turned(&truth, bias), (bias, 0.0), fields(bias, 0.0), dt);
                worst = worst.max(flexion_error_deg(&out, &truth));
            }
            worst
        };
        assert!(worst(false) > 5.0, "{}", worst(false));
        assert!(worst(true) < 0.1, "{}", worst(true));
    }

    /// Forearm thumb-up, wrist flexed 20°, still: a pose where the constraint cannot see the
    /// relative heading, so only the field sets it.
    fn still_thumb_up() -> Segments {
        model::segments(
            Limb::Right,
            ArmPosture::new(0.0, 0.0),
            WristAngles::new(20.0, 0.0, 0.0),
        )
    }

    #[test]
    fn a_disturbance_coming_in_within_a_second_is_not_taken_on_its_way() {
        // The first pair's reading is 1.5° off (one reading's noise), the rest exact; from 10 s
        // the hand's field turns by 40° within one second and its dip by 20° within two, and
        // the filters reject it.
        let truth = still_thumb_up();
        let dt = 0.045;
        let mut guard = RelativeHeadingGuard::new();
        let mut worst: f64 = 0.0;
        for k in 0..(20.0 / dt) as usize {
            let t = k as f64 * dt;
            let first = if k == 0 { -1.5f64.to_radians() } else { 0.0 };
            let turn = (t - 10.0).clamp(0.0, 1.0) * -0.7 + first;
            let dip = (t - 10.0).clamp(0.0, 2.0) * -10.0;
            let out = guard.update(&turned(&truth, first), (first, 0.0), fields(turn, dip), dt);
            if t >= 10.0 {
                worst = worst.max(flexion_error_deg(&out, &truth));
            }
        }
        // The low-passed field lags the turn: once it is 4° off the kept value the guard holds.
        // The stretch of agreement that began at the first pair, 1.5° away, must not end that
        // hold at once at the lagging value.
        assert!(worst < 0.5, "{worst}°");
    }

    #[test]
    fn the_first_noisy_field_values_are_averaged_not_kept() {
        let truth = still_thumb_up();
        let dt = 0.045;
        let mut guard = RelativeHeadingGuard::new();
        let mut state: u64 = 0x2545_f491_4f6c_dd1d;
        let mut error_after_5_s = f64::NAN;
        for k in 0..=(5.0 / dt) as usize {
            // The filters' relative heading: 2.5° off on the first pair (their headings have
            // just been set from one reading each), then the readings' noise, ±1.5° uniform.
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let noise = ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 3f64.to_radians();
            let seen = if k == 0 { 2.5f64.to_radians() } else { noise };
            let out = guard.update(&turned(&truth, seen), (seen, 0.0), fields(seen, 0.0), dt);
            assert!(!out.held, "k = {k}");
            error_after_5_s = flexion_error_deg(&out, &truth);
        }
        // Kept at the slow rate alone, the first pair's 2.5° would still be 1.9° off.
        assert!(error_after_5_s < 0.4, "{error_after_5_s}°");
    }

    #[test]
    fn the_neutral_pose_shows_the_fields_bias_against_the_hand_in_line() {
        let mounts = MountingCalibration {
            hand: UnitQuaternion::from_scaled_axis(Vector3::new(0.2, -0.1, 0.15)),
            arm: UnitQuaternion::from_scaled_axis(Vector3::new(-0.15, 0.2, 0.1)),
        };
        let neutral = model::segments(
            Limb::Right,
            ArmPosture::new(0.0, 0.0),
            WristAngles::default(),
        );
        let (hand_sensor, arm_sensor) = (neutral.hand * mounts.hand, neutral.arm * mounts.arm);
        // Heading offsets of the filters (their 9D frames turned from the 6D ones) and a field
        // whose relative heading is 4° off the truth (0 here: the 6D frames are the 9D ones
        // turned back, and in line).
        let offsets = (0.3, -0.2);
        let to_9d = |q: UnitQuaternion<f64>, d: f64| about_z(d) * q;
        let (hand9, arm9) = (to_9d(hand_sensor, offsets.0), to_9d(arm_sensor, offsets.1));
        let mut n = NeutralHeading::new();
        let field = |x: f64, dip_off: f64| {
            fields(x, dip_off).map(|f| FieldPair {
                relative_heading_rad: x,
                ..f
            })
        };
        for _ in 0..NeutralHeading::MIN_PAIRS - 1 {
            n.push(&hand9, &arm9, offsets, field(4f64.to_radians(), 0.0));
        }
        let neutral_bias = |n: &NeutralHeading, m| n.field_bias(m).map(|b| b.neutral_rad);
        assert_eq!(neutral_bias(&n, &mounts), None, "too few pairs");
        // Fields that disagree are not taken.
        n.push(&hand9, &arm9, offsets, field(40f64.to_radians(), 15.0));
        assert_eq!(n.pairs(), (NeutralHeading::MIN_PAIRS - 1, 0));
        n.push(&hand9, &arm9, offsets, field(4f64.to_radians(), 0.0));
        let bias = neutral_bias(&n, &mounts).unwrap().to_degrees();
        assert!((bias - 4.0).abs() < 1e-6, "{bias}°");
        // With the nominal mounts the hand is not in line: another bias.
        let nominal = MountingCalibration {
            hand: UnitQuaternion::identity(),
            arm: UnitQuaternion::identity(),
        };
        let other = neutral_bias(&n, &nominal).map(f64::to_degrees);
        assert!(other.is_none_or(|b| (b - 4.0).abs() > 1.0), "{other:?}");
        // More than a few degrees is not a residue.
        let mut far = NeutralHeading::new();
        for _ in 0..NeutralHeading::MIN_PAIRS {
            far.push(&hand9, &arm9, offsets, field(35f64.to_radians(), 0.0));
        }
        assert_eq!(neutral_bias(&far, &mounts), None);
    }

    #[test]
    fn the_palm_step_shows_how_the_bias_changes_as_the_forearm_rolls() {
        let mounts = MountingCalibration {
            hand: UnitQuaternion::identity(),
            arm: UnitQuaternion::identity(),
        };
        let pose = |pronation_deg: f64| {
            model::segments(
                Limb::Right,
                ArmPosture::new(0.0, 0.0),
                WristAngles::new(0.0, 0.0, pronation_deg),
            )
        };
        let neutral_roll = forearm_roll_rad(&pose(0.0).arm).unwrap();
        let truth = FieldBias {
            neutral_rad: 3f64.to_radians(),
            cos_rad: 2f64.to_radians(),
            sin_rad: -4f64.to_radians(),
            neutral_roll_rad: neutral_roll,
            roll_range_rad: (-PI, PI),
        };
        let field = |s: &Segments| {
            fields(truth.at(&s.arm), 0.0).map(|f| FieldPair {
                relative_heading_rad: truth.at(&s.arm),
                ..f
            })
        };
        let mut n = NeutralHeading::new();
        let still = pose(0.0);
        for _ in 0..20 {
            n.push(&still.hand, &still.arm, (0.0, 0.0), field(&still));
        }
        // Only the neutral pose: the bias there, for every roll.
        let only = n.field_bias(&mounts).unwrap();
        assert!((only.at(&pose(60.0).arm) - truth.neutral_rad).abs() < 1e-9);
        // A fast turn is not taken; a slow one shows the change with roll.
        let turned = pose(50.0);
        n.push_turning(
            &turned.hand,
            &turned.arm,
            (0.0, 0.0),
            field(&turned),
            MAX_TURNING_RATE_DPS + 1.0,
        );
        assert_eq!(n.pairs(), (20, 0));
        for k in 0..=40 {
            let s = pose(-60.0 + 3.0 * f64::from(k));
            n.push_turning(&s.hand, &s.arm, (0.0, 0.0), field(&s), 30.0);
        }
        let fitted = n.field_bias(&mounts).unwrap();
        for p in [-60.0, -25.0, 0.0, 40.0, 60.0] {
            let arm = pose(p).arm;
            let (f, t) = (fitted.at(&arm), truth.at(&arm));
            assert!(
                (f - t).abs() < 1e-6,
                "{p}°: {} vs {}",
                f.to_degrees(),
                t.to_degrees()
            );
        }
        // Beyond the roll seen, the bias is held at its edge.
        let edge = fitted.at(&pose(60.0).arm);
        assert!((fitted.at(&pose(90.0).arm) - edge).abs() < 1e-9);
    }

    #[test]
    fn a_start_150_degrees_off_in_a_field_that_looks_right_is_found_by_the_constraint() {
        // The hand's field is turned by 150° from the start without changing its strength or dip
        // (nothing in the magnetometers shows it), and stays. Only the constraint can tell.
        let mut guard = RelativeHeadingGuard::new();
        let dt = 0.045;
        let wrong = 150f64.to_radians();
        let mut confirmed_at = None;
        for k in 0..(30.0 / dt) as usize {
            let t = k as f64 * dt;
            let truth = pose(t);
            let out = guard.update(&turned(&truth, wrong), (wrong, 0.0), fields(wrong, 0.0), dt);
            let error = flexion_error_deg(&out, &truth);
            if out.confirmed && confirmed_at.is_none() {
                confirmed_at = Some(t);
            }
            if t >= 10.0 {
                // The informative motion of the first seconds has shown the heading.
                assert!(error < 3.0, "t = {t}: {error}°");
                assert!(out.held && out.confirmed, "t = {t}");
            }
        }
        assert!(confirmed_at.is_some_and(|t| t < 10.0), "{confirmed_at:?}");
    }

    #[test]
    fn the_constraint_fit_finds_the_heading_and_refuses_a_single_pose() {
        let dt = 0.045;
        let x = 2.0;
        let mut fit = ConstraintFit::default();
        let s = pose(1.96);
        let (hand, arm) = (about_z(-x) * s.hand, s.arm);
        for _ in 0..2000 {
            fit.push(&hand, &arm, 0.2 * dt);
        }
        // One pose fits two headings: no answer, although it sees the heading well.
        assert!(
            fit.information(x) > CONSTRAINT_MIN_INFORMATION,
            "{}",
            fit.information(x)
        );
        assert!(fit.residual(x) < 1e-9);
        assert_eq!(fit.solve(&hand, &arm), None);
        // Moving poses leave one.
        let mut fit = ConstraintFit::default();
        for k in 0..400 {
            let s = pose(k as f64 * dt);
            fit.push(&(about_z(-x) * s.hand), &s.arm, dt);
        }
        let found = fit.solve(&(about_z(-x) * s.hand), &s.arm).unwrap();
        assert!(wrap_rad(found - x).abs() < 1e-6, "{found}");
        assert!(fit.contradicts(x + 0.3) && !fit.contradicts(x));
    }

    #[test]
    fn a_disturbed_start_is_held_and_released_when_the_fields_agree_over_motion_even_if_never_seen_clean()
     {
        // Thumb-up, the hand horizontal (the constraint sees nothing, whatever the flexion), its
        // field turned by 100° and its dip by 20° from the start, gone at 20 s; still until 30 s,
        // then flexing to 45° and back over 4 s, then still again.
        let flexion = |t: f64| {
            if (30.0..34.0).contains(&t) {
                45.0 * (PI * (t - 30.0) / 4.0).sin()
            } else {
                0.0
            }
        };
        let truth_at = |t: f64| {
            model::segments(
                Limb::Right,
                ArmPosture::new(30.0, 0.0),
                WristAngles::new(flexion(t), 0.0, 90.0),
            )
        };
        let mut guard = RelativeHeadingGuard::new();
        let dt = 0.045;
        let wrong = 100f64.to_radians();
        let mut last = None;
        for k in 0..(40.0 / dt) as usize {
            let t = k as f64 * dt;
            let (w, dip) = if t < 20.0 { (wrong, 20.0) } else { (0.0, 0.0) };
            // The hand's filter keeps the heading it took in the disturbed field.
            let out = guard.update(
                &turned(&truth_at(t), wrong),
                (wrong, 0.0),
                fields(w, dip),
                dt,
            );
            if t < 30.0 {
                // After fields that differed, fields alike in one still pose prove nothing: a
                // field that varies from place to place can look alike there by chance.
                assert!(out.held && !out.confirmed, "t = {t}");
            }
            last = Some(out);
        }
        let out = last.unwrap();
        assert!(!out.held && out.confirmed);
        assert!(flexion_error_deg(&out, &truth_at(40.0)) < 0.5);
    }

    /// A still pose with the wrist palm down, deviated by `deviation_deg` (the constraint sees
    /// nothing there), watched for `seconds` through fields whose relative heading is `field_rad`
    /// off the truth and whose dips differ by 7° for the first 10 s (within the gate's tolerance,
    /// beyond the close agreement) and by 3° after: each pair's time and output.
    fn still_palm_down_in_roughly_alike_fields(
        deviation_deg: f64,
        field_rad: f64,
        seconds: f64,
    ) -> (Segments, Vec<(f64, GuardOutput)>) {
        let truth = model::segments(
            Limb::Right,
            ArmPosture::new(30.0, 0.0),
            WristAngles::new(0.0, deviation_deg, 90.0),
        );
        let mut guard = RelativeHeadingGuard::new();
        let dt = 0.045;
        let outputs = (0..(seconds / dt) as usize)
            .map(|k| {
                let t = k as f64 * dt;
                let dip = if t < 10.0 { 7.0 } else { 3.0 };
                let seen = turned(&truth, field_rad);
                (
                    t,
                    guard.update(&seen, (field_rad, 0.0), fields(field_rad, dip), dt),
                )
            })
            .collect();
        (truth, outputs)
    }

    #[test]
    fn fields_that_were_only_roughly_alike_must_agree_over_motion_before_they_are_taken() {
        // A magnet beside the hand turns its field by 50° and, as the field there varies from
        // place to place, its dip too. Alike in one still pose proves nothing: the hold must stay.
        let (truth, outputs) =
            still_palm_down_in_roughly_alike_fields(0.0, 50f64.to_radians(), 40.0);
        for (t, out) in outputs {
            assert!(out.held && !out.confirmed, "t = {t}: {out:?}");
            assert!(flexion_error_deg(&out, &truth) < 1.0, "t = {t}");
        }
    }

    #[test]
    fn a_clean_field_seen_roughly_alike_at_first_still_corrects_the_start_by_a_few_degrees() {
        // Deviated 6° in a clean room whose two dips differ at first (the accelerometers'
        // offsets not yet estimated): the start is a guess, the hand in line, 6° off. Once the
        // fields agree closely, their value corrects it, though the wrist never moves.
        let (truth, outputs) = still_palm_down_in_roughly_alike_fields(6.0, 0.0, 30.0);
        for (t, out) in outputs.iter().filter(|(t, _)| *t < 10.0) {
            assert!(out.held && !out.confirmed, "t = {t}: {out:?}");
        }
        let (_, out) = outputs.last().unwrap();
        assert!(!out.held && out.confirmed, "{out:?}");
        assert!(flexion_error_deg(out, &truth) < 0.5, "{out:?}");
    }

    #[test]
    fn a_field_value_shown_out_of_range_is_not_taken_when_it_comes_back_in_a_pose_that_allows_it() {
        // Palm down, deviated by 30° for 4 s, then back to neutral by 6 s (the constraint sees
        // nothing). The hand's field is turned by 50° at both IMUs' strength and dip, so only
        // the range of motion can refute it: deviated, the wrist would read 80°. Back at the
        // neutral the same value must not be taken for the field's, however consistent it looks.
        let deviation = |t: f64| -30.0 * ((6.0 - t) / 2.0).clamp(0.0, 1.0);
        let truth_at = |t: f64| {
            model::segments(
                Limb::Right,
                ArmPosture::new(30.0, 0.0),
                WristAngles::new(0.0, deviation(t), 90.0),
            )
        };
        let wrong = 50f64.to_radians();
        let run = |refute: bool| {
            let mut guard = RelativeHeadingGuard::new();
            let dt = 0.045;
            let mut last = None;
            for k in 0..(40.0 / dt) as usize {
                let t = k as f64 * dt;
                // Without the excursion the value is never refuted (same field, at the neutral).
                let truth = truth_at(if refute { t } else { 10.0 });
                last = Some(guard.update(
                    &turned(&truth, wrong),
                    (wrong, 0.0),
                    fields(wrong, 0.0),
                    dt,
                ));
            }
            last.unwrap()
        };
        let refuted = run(true);
        assert!(!refuted.confirmed && refuted.held, "{refuted:?}");
        // The same field without the excursion cannot be told from a good one, and is taken.
        let taken = run(false);
        assert!(taken.confirmed && !taken.held, "{taken:?}");
    }
}
