//! VQF, the filter of D. Laidig and T. Seel, "VQF: Highly accurate IMU orientation estimation with
//! bias estimation and magnetic disturbance rejection", Information Fusion 91 (2023) 187–204:
//! the `vqf-rs` crate behind [`OrientationFilter`].
//!
//! # What VQF does
//!
//! - The gyro is integrated in an almost-inertial frame. The accelerometer, turned into that frame,
//!   goes through a second-order Butterworth low-pass (time constant τ_acc, 3 s), and the
//!   inclination is corrected toward the filtered gravity. Motion accelerations therefore average
//!   out instead of tilting the estimate at every sample as in Madgwick's or Mahony's filters.
//! - The heading is one angle δ, corrected toward the magnetometer's horizontal direction by a
//!   first-order filter (τ_mag, 9 s). The magnetometer never touches the inclination.
//! - The gyro bias is a Kalman filter's state: updated at rest (rest is detected from the
//!   deviations of gyro and accelerometer from their low-passed values) and in motion (from the
//!   inclination corrections).
//! - Magnetic disturbances are detected from the field's norm and dip against an accepted
//!   reference; while disturbed the heading comes from the gyro alone, for up to 60 s, unless a
//!   new field has stayed steady for 20 s of motion. [`OrientationFilter::accept_new_field`]
//!   (the tracker's gate has evidence that the field changed for good) makes VQF accept its
//!   candidate field after the next reading, as it would once that time had passed.
//!
//! # The crate
//!
//! `vqf-rs` 0.3 is a line-by-line port of the reference C++ implementation (the one behind the
//! Python package `vqf` and BROAD's VQF figures), with the full feature set enabled here
//! (`motion-bias-estimation`) and `libm` instead of `std` so that the core still builds for
//! wasm32. Read against the C++ source it has one slip: where the filtered gravity points within
//! 0.0001° of straight down, its fallback inclination correction is `(0, 1, 0, 1)` (180° about
//! (1, 0, 1)/√2), where the C++ uses `(0, 1, 0, 0)` (180° about x). The tilt is then wrong for a
//! step; in practice that is a first reading from a sensor lying exactly upside down. The wrapper
//! detects that step (it reproduces the slip's result bit for bit) and applies the C++ correction
//! instead.
//!
//! `bioglove bench broad --filter vqf` reproduces BROAD's figures for the Python package (vqf
//! 2.1.2, default parameters): on the 14 developer trials mean total / heading / inclination RMSE
//! 1.97° / 1.81° / 0.63° at the native 286 Hz and 5.09° / 4.38° / 2.30° at 22 Hz, every trial
//! within 0.0001° of the package's own run.
//!
//! # The project's filter contract (see the [module docs](super))
//!
//! - Units: the accelerometer's g become m/s² (× 9.81, the factor the BROAD bench divides by).
//!   Only VQF's rest threshold (0.5 m/s²) is absolute; everything else uses directions, and the
//!   magnetometer's scale does not matter (norm thresholds are relative). °/s become rad/s.
//! - Frames: VQF's earth frame is ENU (x east, y north, z up); the output is converted to NWU.
//! - Initialisation: the first update with a usable accelerometer runs VQF's own start, which
//!   is exact on one sample (its low-pass filters start from the first reading, and its first
//!   inclination and heading corrections have gain 1), so it returns the attitude that reading
//!   implies, as the TRIAD start of the other filters does. The gyro is not integrated on that
//!   call. Without a magnetometer the heading is set to yaw = 0; the first magnetometer reading
//!   later sets it fully (VQF's own start gain), keeping the tilt.
//!   Before that first update nothing is integrated and the orientation is the identity.
//! - Unusable inputs are degraded as for the other filters: a missing, non-finite or zero
//!   magnetometer → no heading update; a non-finite or zero accelerometer → gyro only; a
//!   non-finite gyro or a dt that is not a positive finite number → no update. VQF keeps
//!   low-pass state, so a finite reading beyond any sensor's range (an overflowing decode) would
//!   dominate that state for seconds: readings above [`MAX_ACCEL_G`], [`MAX_GYRO_DPS`] or
//!   [`MAX_MAG_MG`] are unusable too. Should a part of a step still leave a non-finite value in
//!   the state, that part is undone (mag, then accelerometer, then the whole step).
//!
//! # Variable dt
//!
//! VQF is designed for a fixed rate: its coefficients (the low-pass filters, the heading gain, the
//! Kalman filter's noise terms, the rest and disturbance timers) are computed for one sample
//! period. The glove runs at about 22 Hz with jitter and dropouts, so:
//! - the gyro step always integrates over the actual dt;
//! - the coefficients are computed for the mean dt, a running mean over about
//!   [`DT_AVERAGING_SAMPLES`] samples that starts at the initialising call's dt, and recomputed
//!   when it moves more than [`DT_TOLERANCE`] away from the period they were computed for. The
//!   mean is the right figure: a filter whose coefficients assume the mean period decays by the
//!   right amount per second. Each dt enters it limited to half…twice the mean, so jitter averages
//!   out and a single dropout or duplicate moves it by about 3 % at most; a lasting change of rate
//!   (the BLE link slowing down) is followed within a few seconds. On a recomputation the
//!   low-pass filters' states are shifted so that a filter at steady state stays there (no jump
//!   in the filtered gravity);
//! - that period is kept within [`MIN_COEFF_DT_S`]…[`MAX_COEFF_DT_S`]: beyond 0.1 s VQF's fastest
//!   low-pass (τ = 0.05 s, on the field's norm and dip) would pass its Nyquist frequency. For the
//!   same reason τ_acc is at least [`MIN_TAU_ACC_S`].
//!
//! At a constant rate (BROAD) the coefficients are computed once, for that rate, exactly as in
//! the reference.

use super::{OrientationFilter, StrapdownSplit, dps_to_rad_s, usable};
use crate::accuracy::{enu_to_nwu, nwu_to_enu};
use crate::euler::tait_bryan_zyx;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use vqf_rs::{Coefficients, Params, State, VQF};

/// Default accelerometer time constant τ_acc, s (the paper's and the reference's).
pub const DEFAULT_VQF_TAU_ACC_S: f64 = 3.0;
/// Default magnetometer time constant τ_mag, s (the paper's and the reference's).
pub const DEFAULT_VQF_TAU_MAG_S: f64 = 9.0;

/// g → m/s² for VQF's absolute rest threshold.
const G_M_S2: f64 = 9.81;

/// Accelerometer readings above this norm are unusable, g (sensors measure up to ±64 g).
pub const MAX_ACCEL_G: f64 = 1e3;
/// Gyro readings above this norm are unusable, °/s (sensors measure up to ±8000 °/s).
pub const MAX_GYRO_DPS: f64 = 1e5;
/// Magnetometer readings above this norm are unusable, mG (sensors measure up to ±50 G).
pub const MAX_MAG_MG: f64 = 1e6;

/// Samples over which the mean dt is averaged (the weight of a new dt is the inverse).
pub const DT_AVERAGING_SAMPLES: f64 = 32.0;
/// Relative change of the mean dt that makes the coefficients be recomputed.
pub const DT_TOLERANCE: f64 = 0.05;
/// Shortest sample period the coefficients are computed for, s.
pub const MIN_COEFF_DT_S: f64 = 1e-4;
/// Longest sample period the coefficients are computed for, s.
pub const MAX_COEFF_DT_S: f64 = 0.1;
/// Shortest τ_acc, s: VQF's shortest own time constant, whose low-pass stays below the Nyquist
/// frequency up to [`MAX_COEFF_DT_S`].
pub const MIN_TAU_ACC_S: f64 = 0.05;
/// Sample period the coefficients start with until a dt is known, s (the glove's fallback dt).
const NOMINAL_DT_S: f64 = 0.045;

/// VQF with bias estimation in rest and motion and magnetic disturbance rejection.
pub struct Vqf {
    params: Params,
    filter: VQF,
    /// The sample period the filter's coefficients are computed for.
    coeff_dt_s: f64,
    /// Running mean of dt; `None` until the first one.
    mean_dt_s: Option<f64>,
    initialised: bool,
    /// Step model for low rates (see [`StepModel`]).
    step_model: StepModel,
    /// The previous step's bias-corrected rotation vector, rad (for the coning term).
    previous_step_rad: Option<Vector3<f64>>,
    /// The field is accepted as the reference after the next magnetometer reading
    /// ([`OrientationFilter::accept_new_field`]).
    new_field_pending: bool,
}

/// How a reading relates to the step that ends with it, for rates where one step turns the sensor
/// by several degrees (the glove's 22 Hz: 45 ms at 300 °/s is 13.5°).
///
/// VQF integrates each gyro reading as a constant rate over the whole step and takes the
/// accelerometer and magnetometer as readings at the step's end. A sensor that averages over the
/// step (BROAD's 22 Hz blocks, or a low-pass filter's group delay) reports the mean of each
/// quantity, whose accelerometer and magnetometer directions belong to the middle of the step:
/// taken for the end they are turned back by half the step's rotation, which VQF's heading and
/// inclination corrections then follow. Two corrections for that:
/// - `lag`: the accelerometer and magnetometer readings are turned forward by that fraction of
///   the step's gyro rotation (0: readings at the step's end, VQF's own model and the glove's
///   instantaneous samples; means of n evenly spaced samples: [`StepModel::lag_of_means`],
///   about 0.5) before the corrections;
/// - `coning`: for a gyro reading that is the mean rate over the step, so that rate × dt is the
///   step's rate increment, the rotation of the step is that increment plus the classical coning
///   term `(1/12)·Δθ_prev × Δθ` (the second-order term of the rotation vector's differential
///   equation for a rate that changes linearly between two steps; P. G. Savage, "Strapdown
///   inertial navigation integration algorithm design part 1: attitude algorithms", J. Guidance,
///   Control, and Dynamics 21(1), 1998), which the constant-rate step leaves out whenever the
///   rotation axis moves.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct StepModel {
    /// Fraction of a step by which accelerometer and magnetometer readings lag its end, 0…1.
    pub lag: f64,
    /// Whether to add the coning term to the gyro step.
    pub coning: bool,
}

impl StepModel {
    /// The lag of readings that are each the mean of `samples` evenly spaced samples, the last
    /// at the step's end: their mean time lies (n − 1)/2 sample periods before it, and a step is
    /// n periods, so (n − 1)/(2n) of a step (0 for a single sample; 6/13 for BROAD's 22 Hz blocks).
    pub fn lag_of_means(samples: usize) -> f64 {
        let n = samples.max(1) as f64;
        (n - 1.0) / (2.0 * n)
    }
}

impl std::fmt::Debug for Vqf {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Vqf")
            .field("tau_acc_s", &self.params.tau_acc)
            .field("tau_mag_s", &self.params.tau_mag)
            .field("coeff_dt_s", &self.coeff_dt_s)
            .field("initialised", &self.initialised)
            .field("orientation", &self.orientation())
            .finish_non_exhaustive()
    }
}

impl Default for Vqf {
    fn default() -> Self {
        Vqf::new(DEFAULT_VQF_TAU_ACC_S, DEFAULT_VQF_TAU_MAG_S)
    }
}

impl Vqf {
    /// VQF with the reference's parameters except the two main time constants, s: τ_acc
    /// (inclination: larger trusts the gyro more; at least [`MIN_TAU_ACC_S`]) and τ_mag (heading;
    /// negative disables the magnetometer, 0 follows it at once). Non-finite values take the
    /// defaults.
    pub fn new(tau_acc_s: f64, tau_mag_s: f64) -> Self {
        Vqf::with_step_model(tau_acc_s, tau_mag_s, StepModel::default())
    }

    /// [`Vqf::new`] with a [`StepModel`] for low rates; `lag` is limited to 0…1 (NaN: 0).
    pub fn with_step_model(tau_acc_s: f64, tau_mag_s: f64, step_model: StepModel) -> Self {
        let lag = if step_model.lag.is_finite() {
            step_model.lag.clamp(0.0, 1.0)
        } else {
            0.0
        };
        let step_model = StepModel { lag, ..step_model };
        let params = Params {
            tau_acc: if tau_acc_s.is_finite() {
                tau_acc_s.max(MIN_TAU_ACC_S)
            } else {
                DEFAULT_VQF_TAU_ACC_S
            },
            tau_mag: if tau_mag_s.is_finite() {
                tau_mag_s
            } else {
                DEFAULT_VQF_TAU_MAG_S
            },
            ..Params::default()
        };
        Vqf {
            params,
            filter: VQF::new(NOMINAL_DT_S, None, None, Some(params)),
            coeff_dt_s: NOMINAL_DT_S,
            mean_dt_s: None,
            initialised: false,
            step_model,
            previous_step_rad: None,
            new_field_pending: false,
        }
    }

    /// The step model in use.
    pub fn step_model(&self) -> StepModel {
        self.step_model
    }

    /// The gyro reading to integrate over `dt_s` (rad/s) and the rotation the accelerometer and
    /// magnetometer readings are turned forward by, per the [`StepModel`].
    fn step_rate(
        &mut self,
        gyro_rad_s: Vector3<f64>,
        dt_s: f64,
    ) -> (Vector3<f64>, UnitQuaternion<f64>) {
        let b = self.filter.state().bias;
        let bias = Vector3::new(b[0], b[1], b[2]);
        let step = (gyro_rad_s - bias) * dt_s;
        let mut rate = gyro_rad_s;
        if self.step_model.coning
            && let Some(previous) = self.previous_step_rad
        {
            rate += previous.cross(&step) / (12.0 * dt_s);
        }
        self.previous_step_rad = Some(step);
        // The reading's frame is the sensor's at (1 − lag) of the step; the step's end frame is
        // reached from there by the rest of the rotation: v_end = δ⁻¹ · v.
        let forward = UnitQuaternion::from_scaled_axis(step * self.step_model.lag).inverse();
        (rate, forward)
    }

    /// τ_acc in use, s.
    pub fn tau_acc_s(&self) -> f64 {
        self.params.tau_acc
    }

    /// τ_mag in use, s.
    pub fn tau_mag_s(&self) -> f64 {
        self.params.tau_mag
    }

    /// The sample period the coefficients are currently computed for, s.
    pub fn coefficient_dt_s(&self) -> f64 {
        self.coeff_dt_s
    }

    /// The estimated gyro bias in sensor axes, °/s (subtracted from every reading).
    pub fn gyro_bias_dps(&self) -> Vector3<f64> {
        let b = self.filter.state().bias;
        Vector3::new(b[0], b[1], b[2]) * (180.0 / std::f64::consts::PI)
    }

    /// Whether VQF currently considers the sensor at rest.
    pub fn rest_detected(&self) -> bool {
        self.filter.rest_detected()
    }

    /// Whether VQF currently considers the magnetic field disturbed (heading from the gyro).
    pub fn mag_disturbance_detected(&self) -> bool {
        self.filter.mag_dist_detected()
    }

    fn fresh_filter(&self, dt_s: f64) -> VQF {
        VQF::new(dt_s, None, None, Some(self.params))
    }

    /// Takes one more dt into the running mean and recomputes the coefficients if it moved.
    fn record_dt(&mut self, dt_s: f64) {
        let first = self.mean_dt_s.is_none();
        let mean = match self.mean_dt_s {
            None => dt_s,
            Some(mean) => mean + (dt_s.clamp(0.5 * mean, 2.0 * mean) - mean) / DT_AVERAGING_SAMPLES,
        }
        .clamp(MIN_COEFF_DT_S, MAX_COEFF_DT_S);
        self.mean_dt_s = Some(mean);
        // The first dt replaces the placeholder exactly, so that a constant rate runs with the
        // coefficients for that rate.
        let moved = (mean - self.coeff_dt_s).abs() > DT_TOLERANCE * self.coeff_dt_s;
        if moved || (first && mean != self.coeff_dt_s) {
            self.retune(mean);
        }
    }

    /// Recomputes the coefficients for sample period `dt_s`, keeping the state.
    fn retune(&mut self, dt_s: f64) {
        let mut next = self.fresh_filter(dt_s);
        let (old, new) = (*self.filter.coeffs(), *next.coeffs());
        let mut s = *self.filter.state();
        let acc = s.last_acc_lp;
        shift_lowpass(&mut s.acc_lp_state, acc, &old, &new, Lowpass::Acc);
        // The last outputs of these two are not kept; at steady state s0 = (1 − b0)·y.
        let r = last_output(&s.motion_bias_est_rlp_state, old.acc_lp_b[0]);
        shift_lowpass(
            &mut s.motion_bias_est_rlp_state,
            r,
            &old,
            &new,
            Lowpass::Acc,
        );
        let b = last_output(&s.motion_bias_est_bias_lp_state, old.acc_lp_b[0]);
        shift_lowpass(
            &mut s.motion_bias_est_bias_lp_state,
            b,
            &old,
            &new,
            Lowpass::Acc,
        );
        let (gyr, acc_rest) = (s.rest_last_gyr_lp, s.rest_last_acc_lp);
        shift_lowpass(&mut s.rest_gyr_lp_state, gyr, &old, &new, Lowpass::RestGyr);
        shift_lowpass(
            &mut s.rest_acc_lp_state,
            acc_rest,
            &old,
            &new,
            Lowpass::RestAcc,
        );
        let norm_dip = s.mag_norm_dip;
        shift_lowpass(
            &mut s.mag_norm_dip_lp_state,
            norm_dip,
            &old,
            &new,
            Lowpass::MagNormDip,
        );
        *next.state_mut() = s;
        self.filter = next;
        self.coeff_dt_s = dt_s;
    }

    /// The accelerometer step, with the C++ correction in place of `vqf-rs`'s upside-down slip.
    fn update_acc(&mut self, accel_m_s2: Vector3<f64>) {
        let before = self.filter.state().acc_quat;
        self.filter.update_acc(accel_m_s2.into());
        // The crate's fallback result, computed with its own operations: equal bit for bit iff it
        // took that branch (any other correction has a zero z component).
        let mut slip = vqf_rs::Quaternion(0.0, 1.0, 0.0, 1.0) * before;
        slip.normalize();
        let after = self.filter.state().acc_quat;
        if [after.0, after.1, after.2, after.3] == [slip.0, slip.1, slip.2, slip.3] {
            let mut fixed = vqf_rs::Quaternion(0.0, 1.0, 0.0, 0.0) * before;
            fixed.normalize();
            self.filter.state_mut().acc_quat = fixed;
        }
    }

    /// Accepts the current candidate field as the reference, as VQF's own acceptance of a new
    /// field does once the candidate has lasted: the candidate's strength and dip (a running
    /// mean of the latest mutually consistent readings, the current one alone after a change)
    /// become the reference, the disturbance is cleared and counts as over.
    fn accept_candidate_field(&mut self) {
        let min_undisturbed_s = self.params.mag_min_undisturbed_time;
        let s = self.filter.state_mut();
        if !(s.mag_candidate_norm.is_finite() && s.mag_candidate_norm > 0.0) {
            return;
        }
        s.mag_ref_norm = s.mag_candidate_norm;
        s.mag_ref_dip = s.mag_candidate_dip;
        s.mag_dist_detected = false;
        s.mag_undisturbed_t = min_undisturbed_s;
    }

    /// VQF's 9D estimate, sensor → ENU.
    fn quat_enu(&self) -> Quaternion<f64> {
        let q = self.filter.quat_9d();
        Quaternion::new(q.0, q.1, q.2, q.3)
    }

    /// Runs `step` on the filter; undoes it if it leaves a non-finite state. Returns whether it
    /// stood.
    fn try_step(&mut self, step: impl FnOnce(&mut Self)) -> bool {
        let before = *self.filter.state();
        step(self);
        let ok =
            state_is_finite(self.filter.state()) && (self.quat_enu().norm() - 1.0).abs() < 1e-6;
        if !ok {
            *self.filter.state_mut() = before;
        }
        ok
    }

    fn initialise(
        &mut self,
        accel: Vector3<f64>,
        gyro: Option<Vector3<f64>>,
        mag: Option<Vector3<f64>>,
        dt_s: Option<f64>,
    ) -> UnitQuaternion<f64> {
        if let Some(dt) = dt_s {
            self.record_dt(dt);
        }
        // The gyro feeds the rest detector but turns nothing on this call.
        if let Some(g) = gyro {
            self.try_step(|f| f.filter.update_gyr_with_ts(g.into(), 0.0));
        }
        if !self.try_step(|f| f.update_acc(accel)) {
            self.reset();
            return UnitQuaternion::identity();
        }
        self.initialised = true;
        let heading_from_mag =
            mag.is_some_and(|m| self.try_step(|f| f.filter.update_mag(m.into())));
        if !heading_from_mag {
            // VQF's shortest tilt correction leaves some yaw; the contract says yaw = 0.
            let yaw = tait_bryan_zyx(&self.orientation()).yaw_deg.to_radians();
            self.filter.state_mut().delta = -yaw;
        }
        self.orientation()
    }
}

/// Which of VQF's low-pass filters, for its coefficients.
#[derive(Clone, Copy)]
enum Lowpass {
    Acc,
    RestGyr,
    RestAcc,
    MagNormDip,
}

impl Lowpass {
    fn coefficients(self, c: &Coefficients) -> ([f64; 3], [f64; 2]) {
        match self {
            Lowpass::Acc => (c.acc_lp_b, c.acc_lp_a),
            Lowpass::RestGyr => (c.rest_gyr_lp_b, c.rest_gyr_lp_a),
            Lowpass::RestAcc => (c.rest_acc_lp_b, c.rest_acc_lp_a),
            Lowpass::MagNormDip => (c.mag_norm_dip_lp_b, c.mag_norm_dip_lp_a),
        }
    }
}

/// A low-pass's last outputs estimated from its state, for filters that do not keep them.
fn last_output<const N: usize>(state: &[[f64; 2]; N], b0: f64) -> [f64; N] {
    state.map(|s| s[0] / (1.0 - b0))
}

/// Shifts the state of one of VQF's second-order low-passes (direct form II transposed,
/// `y = b0·x + s0`, `s0' = b1·x − a1·y + s1`, `s1' = b2·x − a2·y`) from the old coefficients to
/// the new ones so that at steady state with output `y` (s0 = (1 − b0)·y, s1 = (b2 − a2)·y) it
/// stays at steady state. A filter still averaging its first samples (s0 of channel 0 is NaN)
/// has nothing to shift.
fn shift_lowpass<const N: usize>(
    state: &mut [[f64; 2]; N],
    last_y: [f64; N],
    old: &Coefficients,
    new: &Coefficients,
    which: Lowpass,
) {
    if state[0][0].is_nan() {
        return;
    }
    let ((b_old, a_old), (b_new, a_new)) = (which.coefficients(old), which.coefficients(new));
    for (s, y) in state.iter_mut().zip(last_y) {
        s[0] += (b_old[0] - b_new[0]) * y;
        s[1] += ((b_new[2] - a_new[1]) - (b_old[2] - a_old[1])) * y;
    }
}

/// No NaN or infinity in the state, except the NaN with which a low-pass marks that it is still
/// averaging its first samples (its internal states are then never infinite).
fn state_is_finite(s: &State) -> bool {
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    let lowpass_ok = |v: &[[f64; 2]]| v.iter().flatten().all(|x| !x.is_infinite());
    let quats = [s.gyr_quat, s.acc_quat].map(|q| [q.0, q.1, q.2, q.3]);
    quats.iter().all(|q| finite(q))
        && finite(&[
            s.delta,
            s.mag_ref_norm,
            s.mag_ref_dip,
            s.mag_candidate_norm,
            s.mag_candidate_dip,
        ])
        && finite(&s.last_acc_lp)
        && finite(&s.bias)
        && s.bias_p.0.iter().all(|row| finite(row))
        && finite(&s.rest_last_gyr_lp)
        && finite(&s.rest_last_acc_lp)
        && finite(&s.mag_norm_dip)
        && lowpass_ok(&s.acc_lp_state)
        && lowpass_ok(&s.motion_bias_est_rlp_state)
        && lowpass_ok(&s.motion_bias_est_bias_lp_state)
        && lowpass_ok(&s.rest_gyr_lp_state)
        && lowpass_ok(&s.rest_acc_lp_state)
        && lowpass_ok(&s.mag_norm_dip_lp_state)
}

/// A reading's vector if it is usable (finite, non-zero) and within `max` (norm).
fn within(v: Vector3<f64>, max: f64) -> Option<Vector3<f64>> {
    usable(v).filter(|v| v.norm() <= max)
}

impl OrientationFilter for Vqf {
    fn update(
        &mut self,
        accel_g: Vector3<f64>,
        gyro_dps: Vector3<f64>,
        mag_mg: Option<Vector3<f64>>,
        dt_s: f64,
    ) -> UnitQuaternion<f64> {
        let accel = within(accel_g, MAX_ACCEL_G).map(|a| a * G_M_S2);
        let mag = mag_mg.and_then(|m| within(m, MAX_MAG_MG));
        // Zero is a valid gyro reading: check finiteness and range only.
        let gyro = (gyro_dps.iter().all(|x| x.is_finite()) && gyro_dps.norm() <= MAX_GYRO_DPS)
            .then(|| dps_to_rad_s(gyro_dps));
        let dt = (dt_s.is_finite() && dt_s > 0.0).then_some(dt_s);
        if !self.initialised {
            return match accel {
                Some(a) => self.initialise(a, gyro, mag, dt),
                // Nothing to start from yet: try again with the next reading.
                None => UnitQuaternion::identity(),
            };
        }
        let (Some(gyro), Some(dt)) = (gyro, dt) else {
            return self.orientation();
        };
        self.record_dt(dt);
        let (rate, forward) = self.step_rate(gyro, dt);
        if self.try_step(|f| f.filter.update_gyr_with_ts(rate.into(), dt))
            && let Some(a) = accel
            && self.try_step(|f| f.update_acc(forward * a))
            && let Some(m) = mag
            && self.try_step(|f| f.filter.update_mag((forward * m).into()))
            && std::mem::take(&mut self.new_field_pending)
        {
            self.accept_candidate_field();
        }
        self.orientation()
    }

    fn orientation(&self) -> UnitQuaternion<f64> {
        if !self.initialised {
            return UnitQuaternion::identity();
        }
        enu_to_nwu(&UnitQuaternion::new_normalize(self.quat_enu()))
    }

    fn reset(&mut self) {
        *self = Vqf::with_step_model(self.params.tau_acc, self.params.tau_mag, self.step_model);
    }

    fn is_initialised(&self) -> bool {
        self.initialised
    }

    fn heading_offset_rad(&self) -> Option<f64> {
        // quat_9d = Rz(δ) ⊗ quat_6d in ENU, and the same rotation in NWU (both about z).
        self.initialised.then(|| self.filter.state().delta)
    }

    fn strapdown_split(&self) -> Option<StrapdownSplit> {
        if !self.initialised {
            return None;
        }
        let unit = |q: &vqf_rs::Quaternion| {
            UnitQuaternion::new_normalize(Quaternion::new(q.0, q.1, q.2, q.3))
        };
        let s = self.filter.state();
        // quat_6d = acc ⊗ gyr in ENU; in NWU T⁻¹ ⊗ acc ⊗ gyr = (T⁻¹ ⊗ acc ⊗ T) ⊗ (T⁻¹ ⊗ gyr).
        let to_enu = nwu_to_enu(&UnitQuaternion::identity());
        Some(StrapdownSplit {
            correction: enu_to_nwu(&unit(&s.acc_quat)) * to_enu,
            strapdown: enu_to_nwu(&unit(&s.gyr_quat)),
        })
    }

    fn accept_new_field(&mut self) {
        self.new_field_pending = true;
    }
}
