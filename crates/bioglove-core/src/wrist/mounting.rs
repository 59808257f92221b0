//! Mounting (sensor-to-segment) calibration: each IMU's rotation on its segment, from a short
//! guided procedure instead of the nominal mount.
//!
//! # The procedure (under 20 s)
//!
//! 1. [`CalibrationPhase::Neutral`]: forearm thumb-up, wrist straight, still (about 2 s). It
//!    checks that the glove is still and gives each sensor's "up" in that pose.
//! 2. [`CalibrationPhase::FlexionExtension`]: a few flexion/extension movements with the
//!    forearm still and no deviation (about 5 s). The wrist then works as a hinge about the
//!    forearm's x axis, which is also the hand's x.
//! 3. [`CalibrationPhase::Deviation`]: a few radial/ulnar movements with the wrist straight in
//!    flexion (about 5 s): a hinge about the hand's z, which is the forearm's z at zero flexion.
//! 4. [`CalibrationPhase::Pronation`]: the palm turned down and held a moment, then up and held,
//!    wrist straight (about 5 s): the forearm turns about its own long axis, y.
//!
//! # The estimate
//!
//! For a hinge, the hand's angular rate relative to the forearm points along the hinge axis. The
//! relative rate is the difference of the two gyros once one is turned into the other's axes by
//! the sensors' relative orientation (from the filters): `R·g_hand − g_arm` in the forearm
//! sensor's axes, `g_hand − R⁻¹·g_arm` in the hand sensor's. Each motion step gives both
//! sensors' axis as the principal direction of those rates (the forearm is held still, so its
//! own gyro alone would not show the axis, as a gyro-only hinge fit such as T. Seel, T. Schauer,
//! J. Raisch, "Joint axis and position estimation from inertial measurement data by exploiting
//! kinematic constraints", IEEE MSC 2012, needs). Each axis's sign is the one nearer the nominal
//! mount's. For the hand, the flexion axis is kept as measured (x); the deviation axis is made
//! perpendicular to it (z); y = z × x.
//!
//! The forearm's deviation axis is not used: the forearm stays still thumb-up, so in its axes the
//! deviation rate is the hand's turned by the sensors' relative orientation, whose heading comes
//! from the two magnetometers. Their residues (a few degrees of relative heading after the
//! glove's `cal`) would turn the forearm's mount about its flexion axis, which cancels thumb-up
//! but reads as flexion palm-down and, amplified, as pronation with the forearm raised (with the
//! forearm's deviation axis, `bioglove bench sim --seeds 6 --condition misaligned_calibrated`
//! gave a worst pronation RMSE of 44°, 11.9° with the palm step; its mounts were up to 8° off the
//! simulated ones). The
//! forearm's flexion axis is vertical thumb-up, which that heading cannot turn; its long axis is
//! the principal direction of its own gyro's rate in the pronation step. So the forearm keeps its
//! measured x, y is made perpendicular to it, z = x × y: no magnetometer in either mount. What
//! the residues put into the relative heading the session measures in the neutral and palm
//! steps, where the hand is in line ([`super::NeutralHeading`]), and takes off the field.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::{Segments, nominal_mount};
use crate::profile::Placement;
use crate::sample::ImuId;

/// A step of the procedure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CalibrationPhase {
    /// Forearm thumb-up, wrist straight, still.
    Neutral,
    /// Flexion/extension movements, forearm still.
    FlexionExtension,
    /// Radial/ulnar deviation movements, wrist straight in flexion.
    Deviation,
    /// The palm turned down and up, each held a moment, wrist straight.
    Pronation,
}

/// Each IMU's mount on its segment, `q_sensor = q_segment ⊗ q_mount`, as the calibration found it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MountingCalibration {
    /// The hand IMU's mount.
    pub hand: UnitQuaternion<f64>,
    /// The forearm IMU's mount.
    pub arm: UnitQuaternion<f64>,
}

impl MountingCalibration {
    /// The mount of one IMU.
    pub fn mount(&self, imu: ImuId) -> UnitQuaternion<f64> {
        match imu {
            ImuId::Hand => self.hand,
            ImuId::Arm => self.arm,
        }
    }

    /// Both segment orientations from both sensor orientations:
    /// `q_segment = q_sensor ⊗ q_mount⁻¹`.
    pub fn segments(
        &self,
        hand_sensor: &UnitQuaternion<f64>,
        arm_sensor: &UnitQuaternion<f64>,
    ) -> Segments {
        Segments {
            hand: hand_sensor * self.hand.inverse(),
            arm: arm_sensor * self.arm.inverse(),
        }
    }

    /// A vector measured in an IMU's sensor axes (an angular rate), in its segment's axes.
    pub fn vector_to_segment(&self, imu: ImuId, sensor_vector: &Vector3<f64>) -> Vector3<f64> {
        self.mount(imu) * sensor_vector
    }

    /// How far each mount (hand, arm) is from the nominal one of `placement`, degrees.
    pub fn deviation_from_nominal_deg(&self, placement: Placement) -> [f64; 2] {
        ImuId::BOTH.map(|imu| {
            self.mount(imu)
                .angle_to(&nominal_mount(imu, placement))
                .to_degrees()
        })
    }
}

impl std::fmt::Display for CalibrationPhase {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            CalibrationPhase::Neutral => "neutral",
            CalibrationPhase::FlexionExtension => "flexion/extension",
            CalibrationPhase::Deviation => "deviation",
            CalibrationPhase::Pronation => "pronation/supination",
        })
    }
}

/// Why the calibration could not be computed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, thiserror::Error)]
#[serde(rename_all = "snake_case")]
pub enum MountingError {
    /// A phase has too few samples.
    #[error("the {0} step has too few samples (at least {MIN_SAMPLES})")]
    TooFewSamples(CalibrationPhase),
    /// The wrist moved during the neutral pose.
    #[error("the wrist moved during the neutral pose")]
    NotStill,
    /// A motion step had too little motion to find its axis.
    #[error("too little motion in the {0} step")]
    TooLittleMotion(CalibrationPhase),
    /// The motion did not fit a hinge (another joint moved, or the wrong movement was made).
    #[error("the {0} step does not look like that movement (fit residual {1:.0} %)")]
    PoorFit(CalibrationPhase, f64),
    /// The result is implausibly far from the nominal mount.
    #[error(
        "the {0:?} IMU's mount came out {1:.0}° from nominal (at most {MAX_FROM_NOMINAL_DEG}°)"
    )]
    FarFromNominal(ImuId, f64),
}

/// Fewest samples (pairs of both IMUs) per phase.
pub const MIN_SAMPLES: usize = 20;
/// Largest mean relative rate of hand and forearm in a still neutral pose, °/s.
pub const MAX_NEUTRAL_RATE_DPS: f64 = 10.0;
/// Least RMS rate about the hinge in a motion step, °/s.
pub const MIN_MOTION_RATE_DPS: f64 = 20.0;
/// Largest RMS residual of the hinge fit, as a fraction of the RMS rate about the hinge.
pub const MAX_RESIDUAL: f64 = 0.25;
/// Largest accepted distance of a mount from the nominal one, degrees.
pub const MAX_FROM_NOMINAL_DEG: f64 = 45.0;

/// End of the procedure's neutral step, seconds from its start.
pub const NEUTRAL_END_S: f64 = 3.0;
/// End of the flexion/extension step, seconds from the start.
pub const FLEXION_END_S: f64 = 8.0;
/// End of the deviation step, seconds from the start.
pub const DEVIATION_END_S: f64 = 13.0;
/// End of the pronation/supination step and of the procedure, seconds from the start.
pub const DURATION_S: f64 = 18.0;
/// Samples this close to a step's start or end are left out: the user is still changing
/// movement (and reacting to the instruction).
pub const PHASE_MARGIN_S: f64 = 0.3;

/// The step the procedure is in `elapsed_s` seconds after its start; `None` outside it.
pub fn phase_at(elapsed_s: f64) -> Option<CalibrationPhase> {
    if !(0.0..DURATION_S).contains(&elapsed_s) {
        None
    } else if elapsed_s < NEUTRAL_END_S {
        Some(CalibrationPhase::Neutral)
    } else if elapsed_s < FLEXION_END_S {
        Some(CalibrationPhase::FlexionExtension)
    } else if elapsed_s < DEVIATION_END_S {
        Some(CalibrationPhase::Deviation)
    } else {
        Some(CalibrationPhase::Pronation)
    }
}

/// A step's start and end, seconds from the procedure's start.
pub fn phase_span(phase: CalibrationPhase) -> (f64, f64) {
    match phase {
        CalibrationPhase::Neutral => (0.0, NEUTRAL_END_S),
        CalibrationPhase::FlexionExtension => (NEUTRAL_END_S, FLEXION_END_S),
        CalibrationPhase::Deviation => (FLEXION_END_S, DEVIATION_END_S),
        CalibrationPhase::Pronation => (DEVIATION_END_S, DURATION_S),
    }
}

/// The guided procedure on a clock: each pair of samples goes to the step its receive time
/// falls in (the margins left out), and after [`DURATION_S`] the estimate is made. The page,
/// the benchmark and replays all run this one, so they agree.
#[derive(Debug, Clone, PartialEq)]
pub struct GuidedMounting {
    start_t_s: f64,
    calibrator: MountingCalibrator,
}

/// Where a running procedure is.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GuidedProgress {
    /// The current step (the last one once the time is up).
    pub phase: CalibrationPhase,
    /// Seconds left in this step.
    pub phase_left_s: f64,
    /// Seconds left in the procedure.
    pub left_s: f64,
    /// Share of the procedure done, 0–1.
    pub done: f64,
}

impl GuidedMounting {
    /// A procedure for a glove with the hand IMU at `placement`, started at receive time
    /// `start_t_s`.
    pub fn new(placement: Placement, start_t_s: f64) -> Self {
        GuidedMounting {
            start_t_s,
            calibrator: MountingCalibrator::new(placement),
        }
    }

    /// When it started (receive time, seconds).
    pub fn start_t_s(&self) -> f64 {
        self.start_t_s
    }

    /// One loop received at `t_s`: as [`MountingCalibrator::push`], into the step of `t_s`.
    /// Loops outside the steps or within [`PHASE_MARGIN_S`] of a step's ends are not used.
    pub fn push(
        &mut self,
        t_s: f64,
        hand_gyro_dps: Vector3<f64>,
        arm_gyro_dps: Vector3<f64>,
        hand_sensor: &UnitQuaternion<f64>,
        arm_sensor: &UnitQuaternion<f64>,
    ) {
        if let Some(phase) = self.step_at(t_s) {
            self.calibrator
                .push(phase, hand_gyro_dps, arm_gyro_dps, hand_sensor, arm_sensor);
        }
    }

    /// The step a loop received at `t_s` belongs to; `None` outside the steps and within
    /// [`PHASE_MARGIN_S`] of a step's ends.
    pub fn step_at(&self, t_s: f64) -> Option<CalibrationPhase> {
        let elapsed = t_s - self.start_t_s;
        let phase = phase_at(elapsed)?;
        let (from, to) = phase_span(phase);
        (from + PHASE_MARGIN_S..to - PHASE_MARGIN_S)
            .contains(&elapsed)
            .then_some(phase)
    }

    /// Whether the procedure's time is up at `t_s`.
    pub fn is_over(&self, t_s: f64) -> bool {
        t_s - self.start_t_s >= DURATION_S
    }

    /// Where it is at `t_s`.
    pub fn progress(&self, t_s: f64) -> GuidedProgress {
        let elapsed = (t_s - self.start_t_s).clamp(0.0, DURATION_S);
        let phase = phase_at(elapsed).unwrap_or(CalibrationPhase::Pronation);
        GuidedProgress {
            phase,
            phase_left_s: phase_span(phase).1 - elapsed,
            left_s: DURATION_S - elapsed,
            done: elapsed / DURATION_S,
        }
    }

    /// The calibration from the loops so far.
    pub fn estimate(&self) -> Result<MountingCalibration, MountingError> {
        self.calibrator.estimate()
    }
}

/// Collects the procedure's samples and computes the calibration.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MountingCalibrator {
    placement: Option<Placement>,
    /// Per phase: the hand's rate relative to the forearm in the hand's and the arm's sensor
    /// axes, rad/s; in the pronation step each sensor's own rate instead.
    rates: [Vec<RatePair>; 4],
}

fn phase_index(phase: CalibrationPhase) -> usize {
    match phase {
        CalibrationPhase::Neutral => 0,
        CalibrationPhase::FlexionExtension => 1,
        CalibrationPhase::Deviation => 2,
        CalibrationPhase::Pronation => 3,
    }
}

impl MountingCalibrator {
    /// A calibrator for a glove with the hand IMU at `placement`.
    pub fn new(placement: Placement) -> Self {
        MountingCalibrator {
            placement: Some(placement),
            rates: Default::default(),
        }
    }

    /// One loop of the procedure: both IMUs' gyro readings (sensor axes, °/s) and their
    /// orientations (sensor → earth, from the filters) in `phase`. Non-finite readings are
    /// skipped.
    pub fn push(
        &mut self,
        phase: CalibrationPhase,
        hand_gyro_dps: Vector3<f64>,
        arm_gyro_dps: Vector3<f64>,
        hand_sensor: &UnitQuaternion<f64>,
        arm_sensor: &UnitQuaternion<f64>,
    ) {
        let finite = |v: &Vector3<f64>| v.iter().all(|x| x.is_finite());
        let relative = arm_sensor.inverse() * hand_sensor;
        if finite(&hand_gyro_dps)
            && finite(&arm_gyro_dps)
            && relative.coords.iter().all(|c| c.is_finite())
        {
            let (h, a) = (
                hand_gyro_dps.map(f64::to_radians),
                arm_gyro_dps.map(f64::to_radians),
            );
            let pair = if phase == CalibrationPhase::Pronation {
                // The forearm's own turn, magnetometer-free (see the module docs).
                (h, a)
            } else {
                // The hand's rate relative to the forearm, in each sensor's axes.
                (h - relative.inverse() * a, relative * h - a)
            };
            self.rates[phase_index(phase)].push(pair);
        }
    }

    /// Samples collected in a phase.
    pub fn samples(&self, phase: CalibrationPhase) -> usize {
        self.rates[phase_index(phase)].len()
    }

    /// Forgets every sample.
    pub fn clear(&mut self) {
        self.rates = Default::default();
    }

    /// The calibration from the samples so far.
    pub fn estimate(&self) -> Result<MountingCalibration, MountingError> {
        let placement = self.placement.unwrap_or(Placement::Top);
        for phase in [
            CalibrationPhase::Neutral,
            CalibrationPhase::FlexionExtension,
            CalibrationPhase::Deviation,
            CalibrationPhase::Pronation,
        ] {
            if self.samples(phase) < MIN_SAMPLES {
                return Err(MountingError::TooFewSamples(phase));
            }
        }
        let neutral = &self.rates[0];
        let mean_rate = neutral
            .iter()
            .map(|(h, a)| h.norm().max(a.norm()))
            .sum::<f64>()
            / neutral.len() as f64;
        if mean_rate.to_degrees() > MAX_NEUTRAL_RATE_DPS {
            return Err(MountingError::NotStill);
        }
        // The nominal segment axes in each sensor's axes: q_mount⁻¹ · axis.
        let nominal =
            |imu: ImuId, axis: Vector3<f64>| nominal_mount(imu, placement).inverse() * axis;
        // A step's hinge axis in both sensors' axes, signs nearest the nominal `axis`.
        let axes = |phase: CalibrationPhase, axis: Vector3<f64>| {
            hinge_axes(
                &self.rates[phase_index(phase)],
                [nominal(ImuId::Hand, axis), nominal(ImuId::Arm, axis)],
                phase,
            )
        };
        let [x_hand, x_arm] = axes(CalibrationPhase::FlexionExtension, Vector3::x())?;
        let [z_hand, _] = axes(CalibrationPhase::Deviation, Vector3::z())?;
        // Both sensors turn with the forearm; the hand's axis only checks the wrist stayed still.
        let [_, y_arm] = axes(CalibrationPhase::Pronation, Vector3::y())?;
        let hand = mount_from_axes(x_hand, z_hand);
        let arm = mount_from_axes(x_arm, x_arm.cross(&y_arm));
        let calibration = MountingCalibration { hand, arm };
        for (imu, deg) in ImuId::BOTH
            .into_iter()
            .zip(calibration.deviation_from_nominal_deg(placement))
        {
            if deg > MAX_FROM_NOMINAL_DEG {
                return Err(MountingError::FarFromNominal(imu, deg));
            }
        }
        Ok(calibration)
    }
}

/// The mount whose segment x and z axes are `x` and (made perpendicular) `z`, in sensor axes.
fn mount_from_axes(x: Vector3<f64>, z: Vector3<f64>) -> UnitQuaternion<f64> {
    let x = x.normalize();
    let z = (z - x * z.dot(&x)).normalize();
    let y = z.cross(&x);
    // Columns: the segment's axes in sensor coordinates, i.e. the rotation segment → sensor,
    // which is q_mount⁻¹.
    let m = Matrix3::from_columns(&[x, y, z]);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m)).inverse()
}

/// The hand's rate relative to the forearm in the hand sensor's and the forearm sensor's axes.
type RatePair = (Vector3<f64>, Vector3<f64>);

/// The hinge axis in the hand's and the arm's sensor axes: the principal direction of the
/// relative rate in each, signs nearest `initial`.
fn hinge_axes(
    rates: &[RatePair],
    initial: [Vector3<f64>; 2],
    phase: CalibrationPhase,
) -> Result<[Vector3<f64>; 2], MountingError> {
    let n = rates.len() as f64;
    let axis =
        |pick: fn(&RatePair) -> Vector3<f64>, nominal: Vector3<f64>| {
            let scatter: Matrix3<f64> = rates
                .iter()
                .map(|r| {
                    let v = pick(r);
                    v * v.transpose()
                })
                .sum();
            let eigen = scatter.symmetric_eigen();
            let (i, _) = eigen.eigenvalues.iter().enumerate().fold(
                (0, f64::NEG_INFINITY),
                |best, (i, &v)| {
                    if v > best.1 { (i, v) } else { best }
                },
            );
            let j: Vector3<f64> = eigen.eigenvectors.column(i).into_owned();
            let j = if j.dot(&nominal) < 0.0 { -j } else { j };
            // RMS rate about the axis and across it.
            let along = (rates.iter().map(|r| pick(r).dot(&j).powi(2)).sum::<f64>() / n).sqrt();
            let across = (rates
                .iter()
                .map(|r| pick(r).cross(&j).norm_squared())
                .sum::<f64>()
                / n)
                .sqrt();
            (j, along, across)
        };
    let (jh, along_h, across_h) = axis(|r| r.0, initial[0]);
    let (ja, along_a, across_a) = axis(|r| r.1, initial[1]);
    let along = along_h.min(along_a);
    if along.to_degrees() < MIN_MOTION_RATE_DPS {
        return Err(MountingError::TooLittleMotion(phase));
    }
    let fit = across_h.max(across_a) / along;
    if fit > MAX_RESIDUAL {
        return Err(MountingError::PoorFit(phase, fit * 100.0));
    }
    Ok([jh, ja])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::profile::Limb;
    use crate::wrist::WristAngles;
    use crate::wrist::model::{self, ArmPosture};

    /// The body-frame rate (rad/s) of a sensor whose orientation goes from `a` to `b` in `dt`.
    fn rate(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>, dt: f64) -> Vector3<f64> {
        (a.inverse() * b).scaled_axis() / dt
    }

    /// Samples of a movement `angles(t)` over `duration` at 22 Hz, sensors mounted with `mounts`
    /// (hand, arm), forearm slowly turning so that the rates are not a pure hinge's.
    fn record(
        calibrator: &mut MountingCalibrator,
        phase: CalibrationPhase,
        mounts: [UnitQuaternion<f64>; 2],
        duration: f64,
        angles: impl Fn(f64) -> WristAngles,
    ) {
        let dt = 1.0 / 22.0;
        let limb = Limb::Right;
        let pose = |t: f64| {
            let posture = ArmPosture::new(30.0 + 10.0 * (0.7 * t).sin(), 10.0 * (0.5 * t).sin());
            let s = model::segments(limb, posture, angles(t));
            [s.hand * mounts[0], s.arm * mounts[1]]
        };
        let steps = (duration / dt) as usize;
        for k in 0..steps {
            let (t0, t1) = (k as f64 * dt, (k + 1) as f64 * dt);
            let (p0, p1) = (pose(t0), pose(t1));
            calibrator.push(
                phase,
                rate(&p0[0], &p1[0], dt).map(f64::to_degrees),
                rate(&p0[1], &p1[1], dt).map(f64::to_degrees),
                &p1[0],
                &p1[1],
            );
        }
    }

    fn procedure(calibrator: &mut MountingCalibrator, mounts: [UnitQuaternion<f64>; 2]) {
        // The slow forearm motion of `record` stays below the stillness limit.
        record(calibrator, CalibrationPhase::Neutral, mounts, 2.0, |_| {
            WristAngles::default()
        });
        record(
            calibrator,
            CalibrationPhase::FlexionExtension,
            mounts,
            6.0,
            |t| WristAngles::new(50.0 * (2.0 * t).sin(), 0.0, 0.0),
        );
        record(calibrator, CalibrationPhase::Deviation, mounts, 6.0, |t| {
            WristAngles::new(0.0, 20.0 * (2.0 * t).sin(), 0.0)
        });
        pronation(calibrator, mounts);
    }

    fn pronation(calibrator: &mut MountingCalibrator, mounts: [UnitQuaternion<f64>; 2]) {
        record(calibrator, CalibrationPhase::Pronation, mounts, 5.0, |t| {
            WristAngles::new(0.0, 0.0, 60.0 * (2.0 * t).sin())
        });
    }

    #[test]
    fn finds_misaligned_mounts_of_both_imus() {
        let hand = UnitQuaternion::from_scaled_axis(Vector3::new(0.2, -0.1, 0.15));
        let arm = UnitQuaternion::from_scaled_axis(Vector3::new(-0.15, 0.2, 0.1));
        let mut c = MountingCalibrator::new(Placement::Top);
        procedure(&mut c, [hand, arm]);
        let cal = c.estimate().unwrap();
        assert!(cal.hand.angle_to(&hand).to_degrees() < 1.0, "{cal:?}");
        assert!(cal.arm.angle_to(&arm).to_degrees() < 1.0, "{cal:?}");
        // The palm placement's nominal flip is found too.
        let flipped = nominal_mount(ImuId::Hand, Placement::Palm) * hand;
        let mut c = MountingCalibrator::new(Placement::Palm);
        procedure(&mut c, [flipped, arm]);
        let cal = c.estimate().unwrap();
        assert!(cal.hand.angle_to(&flipped).to_degrees() < 1.0, "{cal:?}");
    }

    #[test]
    fn the_guided_clock_puts_loops_into_their_steps_without_the_margins() {
        let id = UnitQuaternion::identity();
        let mut g = GuidedMounting::new(Placement::Top, 100.0);
        let mut t = 99.0;
        while t < 120.0 {
            g.push(t, Vector3::x(), Vector3::zeros(), &id, &id);
            t += 0.05;
        }
        let c = &g.calibrator;
        // 3 s − 2 × 0.3 s, then three times 5 s − 0.6 s, at 20 loops a second.
        for (phase, n) in [
            (CalibrationPhase::Neutral, 48),
            (CalibrationPhase::FlexionExtension, 88),
            (CalibrationPhase::Deviation, 88),
            (CalibrationPhase::Pronation, 88),
        ] {
            assert!(
                c.samples(phase).abs_diff(n) <= 1,
                "{phase:?}: {}",
                c.samples(phase)
            );
        }
        assert!(!g.is_over(117.9) && g.is_over(118.0));
        let p = g.progress(104.0);
        assert_eq!(p.phase, CalibrationPhase::FlexionExtension);
        assert!((p.phase_left_s - 4.0).abs() < 1e-9 && (p.left_s - 14.0).abs() < 1e-9);
        assert_eq!(g.progress(115.0).phase, CalibrationPhase::Pronation);
        assert_eq!(g.progress(200.0).left_s, 0.0);
    }

    #[test]
    fn refuses_missing_steps_motion_and_a_moving_neutral() {
        let id = UnitQuaternion::identity();
        let mut c = MountingCalibrator::new(Placement::Top);
        assert_eq!(
            c.estimate(),
            Err(MountingError::TooFewSamples(CalibrationPhase::Neutral))
        );
        record(&mut c, CalibrationPhase::Neutral, [id, id], 2.0, |_| {
            WristAngles::default()
        });
        record(
            &mut c,
            CalibrationPhase::FlexionExtension,
            [id, id],
            6.0,
            |t| WristAngles::new(50.0 * (2.0 * t).sin(), 0.0, 0.0),
        );
        // The deviation step held still.
        record(&mut c, CalibrationPhase::Deviation, [id, id], 6.0, |_| {
            WristAngles::default()
        });
        pronation(&mut c, [id, id]);
        assert_eq!(
            c.estimate(),
            Err(MountingError::TooLittleMotion(CalibrationPhase::Deviation))
        );
        let mut c = MountingCalibrator::new(Placement::Top);
        record(&mut c, CalibrationPhase::Neutral, [id, id], 2.0, |t| {
            WristAngles::new(40.0 * (3.0 * t).sin(), 0.0, 0.0)
        });
        record(
            &mut c,
            CalibrationPhase::FlexionExtension,
            [id, id],
            6.0,
            |t| WristAngles::new(50.0 * (2.0 * t).sin(), 0.0, 0.0),
        );
        record(&mut c, CalibrationPhase::Deviation, [id, id], 6.0, |t| {
            WristAngles::new(0.0, 20.0 * (2.0 * t).sin(), 0.0)
        });
        assert_eq!(
            c.estimate(),
            Err(MountingError::TooFewSamples(CalibrationPhase::Pronation))
        );
        pronation(&mut c, [id, id]);
        assert_eq!(c.estimate(), Err(MountingError::NotStill));
    }
}
