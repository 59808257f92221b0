//! Orientation filters behind one trait: Madgwick (MARG and IMU-only), Mahony and VQF.
//!
//! # Frames and units
//!
//! - Inputs are in the **sensor's accelerometer/gyroscope axes** and the project's wire units:
//!   specific force in g, angular rate in °/s, magnetic field in mG. The magnetometer must already
//!   be mapped to the sensor axes ([`crate::profile::MagAxisMapping::to_sensor_axes`]);
//!   [`ImuTracker`] does that, and the dt bookkeeping, for a stream of [`crate::ImuSample`]s.
//! - Inside the filters the rate is in rad/s; the trait converts. Accelerometer and magnetometer
//!   are normalised by the filters, so their scale does not matter, only their direction.
//! - The output quaternion maps sensor coordinates to **earth coordinates, NWU** (x toward
//!   magnetic north in the horizontal plane, y west, z up), Hamilton, scalar first, as stated in
//!   [`crate::profile`]. [`crate::accuracy::nwu_to_enu`] converts for ENU references such as BROAD.
//!
//! # Initialisation
//!
//! The first update with a usable accelerometer reading does not integrate anything: it sets the
//! state to the attitude that reading implies ([`init::triad_nwu`]: gravity gives the tilt, the
//! horizontal part of the magnetic field gives the heading) and returns it. Starting from the
//! identity instead would make the first seconds wrong while the filter converges (with β = 0.106
//! a 90° tilt error takes several seconds to go away). Without a magnetometer the initial heading
//! is 0 (yaw = 0); when the first magnetometer reading arrives later, the heading is set from it
//! once, keeping the tilt, instead of letting the gain drag it round slowly.
//!
//! Every later call is one filter step with the given dt. Inputs that cannot be used are degraded,
//! never propagated as NaN: a non-finite or zero magnetometer → IMU-only update; a non-finite or
//! zero accelerometer → gyro-only integration; a non-finite gyro or a dt that is not a positive
//! finite number → no update (the orientation is returned unchanged). A step that still ends in a
//! quaternion that is not unit (a finite but absurd reading, such as a gyro of 1e300 °/s,
//! overflows it) is dropped the same way.
//!
//! # Crate versus hand-written
//!
//! Both filters are the `ahrs` crate's (0.8, on nalgebra 0.34), wrapped: nothing is hand-written.
//! The crate was checked term by term against the references, and the tests compare it with an
//! independent run of the Python `ahrs` package on BROAD data:
//! - `ahrs::Madgwick::update` is the MARG gradient-descent form of Madgwick's report, eqs. 31–34:
//!   objective f_g, f_b and the Jacobian transposed as written there, normalised gradient, and the
//!   reference field `b = [|h_xy|, 0, h_z]` from `h = q ⊗ m ⊗ q*`. It does **not** have the
//!   factor-2 bug of Madgwick's original C code (`_2bx = sqrt(hx² + hy²)`, which doubles the
//!   reference field). `update_imu` is the report's IMU-only form.
//! - `ahrs::Mahony::update` is the explicit complementary filter in the form the BROAD README
//!   describes: `e = a × v_a + m × v_m`, integral term `Ki·Σe·dt` (the same as a bias
//!   `b -= Ki·e·dt`), `ω = gyr + Kp·e + Ki·Σe·dt`, first-order integration. Its field reference is
//!   `[|h_xy|, 0, h_z]` (NWU) where the Python package uses `[0, |h_xy|, h_z]` (ENU); the error
//!   vector is computed in the sensor frame and is the same in both, so the two filters follow the
//!   same sensor-frame trajectory and differ only by the constant 90° earth-frame rotation.
//!
//! The crate's sample period is a field; the `field_access` feature lets the wrapper set it before
//! each step, which gives the variable dt the glove needs (frames are lost, BLE delivers in bursts).
//!
//! Two properties of this form are kept on purpose, so that the filters match the references:
//! - Madgwick's correction is the *normalised* gradient times β, the same size whatever the
//!   error. Even on perfect readings the estimate therefore jitters by about 2β·dt (≈0.5° at
//!   22 Hz, ≈0.04° at BROAD's 286 Hz).
//! - Both filters compute the correction at the previous estimate against the new reading, i.e.
//!   before the gyro step. In steady rotation the reading is a step ahead, so the estimate ends
//!   up leading the truth by part of a step's rotation (≈2° at 45 °/s and 22 Hz on noise-free
//!   data), and Mahony's integral term partly reads that lag as gyro bias.
//!
//! VQF ([`Vqf`], the `vqf-rs` crate) follows the same contract; how it starts, which readings it
//! refuses and how a filter designed for a fixed rate copes with a variable dt is in its
//! [module docs](vqf).
//!
//! **The default** ([`FilterConfig::default`]) is VQF, with a [`StepModel`] that follows how the
//! readings were formed ([`FilterConfig::default_for_means_of`]). The glove sends one
//! instantaneous sample per step, which is VQF's own model. A source that averages each step's
//! samples (BROAD's 22 Hz blocks, 13 native samples each) gets the accelerometer and magnetometer
//! turned forward by the lag of their mean time (6/13 of the step's rotation) and the coning term
//! in the gyro step. `bioglove bench broad --data DIR --rate 22`, mean total / heading /
//! inclination RMSE over the 14 developer trials: VQF 5.09° / 4.38° / 2.30°, the default
//! 2.82° / 2.59° / 0.97° (fast rotation, trial 07: 11.21° → 3.55°; stationary magnet, trial 29:
//! 15.52° → 2.44°; the fast-translation trials 16 and 18 lose about 1.5°). Natively it is VQF
//! (1.97°, the reference's figure); with the coning term there (`--filter vqf:coning=1`) it
//! reads 1.973°, noise.
//! Neither figure depends on tuned gains: τ_acc and τ_mag are the reference's, and a sweep
//! (τ_acc 1…6 s × τ_mag 5…15 s, with a lag of 0.5) moved the 22 Hz mean by less than 0.6°.
//!
//! `bioglove bench broad` runs these filters on BROAD: on the 14 developer trials Madgwick
//! β = 0.106 gives mean total RMSEs of 4.35° (native rate) and 7.31° (22 Hz blocks), every trial
//! within 0.005° of the dataset's Python reference figures when its zero-gyro quirk (below) is
//! emulated, within 0.02° without.
//!
//! One deliberate difference from the Python package: it skips the whole update (returns the
//! previous quaternion, no accelerometer/magnetometer correction) when the gyro reads exactly zero.
//! Ours does not: a still, bias-corrected glove can read exactly 0 °/s and should still be pulled
//! toward gravity and north.

pub mod accel_offset;
pub mod clock;
pub mod init;
mod madgwick;
pub mod mag_residue;
mod mahony;
mod tracker;
pub mod vqf;

pub use madgwick::Madgwick;
pub use mahony::Mahony;
pub use tracker::{ImuTracker, MAX_DT_S, MagContext, MagGate, MagObservation, MagRejection};
pub use vqf::{DEFAULT_VQF_TAU_ACC_S, DEFAULT_VQF_TAU_MAG_S, StepModel, Vqf};

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Madgwick gain the thesis chose as its global best (SPEC §3).
pub const DEFAULT_BETA: f64 = 0.106;
/// Default Mahony proportional gain (see [`FilterConfig::mahony_default`] for where it comes from).
pub const DEFAULT_MAHONY_KP: f64 = 0.8;
/// Default Mahony integral gain, 1/s.
pub const DEFAULT_MAHONY_KI: f64 = 0.005;

/// An orientation filter: sensor readings in, sensor → earth (NWU) quaternion out.
pub trait OrientationFilter: Send {
    /// One update; inputs in sensor axes: accel in g, gyro in °/s, mag in mG already mapped to
    /// sensor axes (`None` = no magnetometer / rejected → IMU-only update). `dt_s` > 0 is the time
    /// since the previous update. The first call initialises from accel (+ mag) and returns that
    /// attitude without integrating.
    fn update(
        &mut self,
        accel_g: Vector3<f64>,
        gyro_dps: Vector3<f64>,
        mag_mg: Option<Vector3<f64>>,
        dt_s: f64,
    ) -> UnitQuaternion<f64>;

    /// The current estimate, sensor → earth (NWU). Identity before initialisation.
    fn orientation(&self) -> UnitQuaternion<f64>;

    /// Forgets the state: the next update initialises again.
    fn reset(&mut self);

    /// Whether the first usable reading has set the state yet.
    fn is_initialised(&self) -> bool;

    /// For a filter whose estimate is a magnetometer-free (6D) one turned about the vertical by a
    /// separate heading offset (VQF's δ), that offset, radians; `None` for the others. The
    /// session's [`crate::wrist::RelativeHeadingGuard`] needs it.
    fn heading_offset_rad(&self) -> Option<f64> {
        None
    }

    /// For a filter whose magnetometer-free estimate is a gyroscope strapdown turned by an
    /// inclination correction the accelerometer builds up (VQF), those two parts; `None` for the
    /// others.
    fn strapdown_split(&self) -> Option<StrapdownSplit> {
        None
    }

    /// Says that the current field is the room's (the tracker's gate has seen the other IMU find
    /// the same strength and dip): a filter that keeps its own field reference and refuses
    /// readings far from it takes this field as its reference from the next reading on, instead
    /// of refusing it until its own tests accept it. Filters without such a reference ignore it.
    fn accept_new_field(&mut self) {}
}

/// A magnetometer-free estimate as `correction ⊗ strapdown` (VQF's `accQuat ⊗ gyrQuat`), NWU.
///
/// The strapdown carries only what the gyroscope measured since the filter started; the
/// correction is what the accelerometer has taken off its drift. A tilt error the filter still
/// has (after a fast turn it takes a few τ_acc to go) sits in the correction, so the correction
/// of a later, settled moment applied to an earlier strapdown gives that earlier orientation as
/// well as the filter knows it then.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StrapdownSplit {
    /// The inclination correction: a rotation of the magnetometer-free earth frame.
    pub correction: UnitQuaternion<f64>,
    /// The gyroscope's strapdown integration, bias taken off, sensor → the frame the correction
    /// turns.
    pub strapdown: UnitQuaternion<f64>,
}

/// Which filter, with its gains. Serialisable so a session can record what it used.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "filter", rename_all = "lowercase")]
pub enum FilterConfig {
    /// Madgwick gradient descent; `beta` in rad/s (gyro measurement error).
    Madgwick {
        /// Gain β.
        beta: f64,
    },
    /// Mahony explicit complementary filter.
    Mahony {
        /// Proportional gain: rad/s of rate correction per unit of vector error.
        kp: f64,
        /// Integral gain: rad/s² per unit of vector error.
        ki: f64,
    },
    /// VQF (Laidig & Seel 2023): gyro bias estimation, magnetic disturbance rejection.
    Vqf {
        /// Accelerometer low-pass time constant τ_acc, s (larger trusts the gyro more).
        tau_acc: f64,
        /// Heading correction time constant τ_mag, s.
        tau_mag: f64,
        /// Fraction of a step by which accelerometer and magnetometer readings lag its end
        /// ([`StepModel::lag`]); 0 = VQF's own model.
        #[serde(default)]
        lag: f64,
        /// Coning term in the gyro step ([`StepModel::coning`]).
        #[serde(default)]
        coning: bool,
    },
}

impl Default for FilterConfig {
    /// VQF for the glove's readings, one sample per step ([`FilterConfig::default_for_means_of`]
    /// `1`): the most accurate filter here on BROAD and on the simulator (figures in the
    /// [module docs](self)). Madgwick, the thesis's filter, stays selectable as
    /// [`FilterConfig::madgwick_default`].
    fn default() -> Self {
        FilterConfig::default_for_means_of(1)
    }
}

/// Why a filter name could not be parsed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParseFilterError {
    /// Not one of `default`, `madgwick`, `mahony`, `vqf`.
    #[error("unknown filter {0:?} (expected default, madgwick, mahony or vqf)")]
    UnknownFilter(String),
    /// A parameter was malformed, unknown, repeated or out of range.
    #[error("bad parameter {param:?} for filter {filter}: {reason}")]
    BadParameter {
        /// Filter name.
        filter: &'static str,
        /// The offending text.
        param: String,
        /// What is wrong with it.
        reason: &'static str,
    },
}

impl FilterConfig {
    /// Madgwick with β = 0.106.
    pub const fn madgwick_default() -> Self {
        FilterConfig::Madgwick { beta: DEFAULT_BETA }
    }

    /// Mahony with Kp = 0.8, Ki = 0.005. These are the optimum of a grid over the 14 BROAD
    /// developer trials at the glove's ≈22 Hz (Kp 0.2…2 × Ki 0…0.1, 96 points, lowest mean total
    /// RMSE: 11.97°), chosen over the Python package's Kp = 1, Ki = 0.3, whose large integral
    /// gain winds up a bias estimate during fast motion (26.7° mean total at 22 Hz).
    pub const fn mahony_default() -> Self {
        FilterConfig::Mahony {
            kp: DEFAULT_MAHONY_KP,
            ki: DEFAULT_MAHONY_KI,
        }
    }

    /// VQF with the reference's parameters (τ_acc = 3 s, τ_mag = 9 s).
    pub const fn vqf_default() -> Self {
        FilterConfig::Vqf {
            tau_acc: DEFAULT_VQF_TAU_ACC_S,
            tau_mag: DEFAULT_VQF_TAU_MAG_S,
            lag: 0.0,
            coning: false,
        }
    }

    /// The default filter for readings that are each the mean of `samples` sensor samples over
    /// the step. One sample (the glove, which sends one instantaneous sample per step, and the
    /// simulator) is VQF as published: its step model fits such readings. Averaged readings (a
    /// source that low-passes by block means, such as BROAD's 22 Hz blocks) get the
    /// [`StepModel`] for means: the lag of their mean time ([`StepModel::lag_of_means`], from
    /// how they were formed, not a tuned gain) and the coning term of rate increments.
    pub fn default_for_means_of(samples: usize) -> Self {
        if samples <= 1 {
            return FilterConfig::vqf_default();
        }
        FilterConfig::Vqf {
            tau_acc: DEFAULT_VQF_TAU_ACC_S,
            tau_mag: DEFAULT_VQF_TAU_MAG_S,
            lag: StepModel::lag_of_means(samples),
            coning: true,
        }
    }

    /// [`FilterConfig::parse`], with `default` meaning [`FilterConfig::default_for_means_of`]
    /// `samples` (named filters keep the gains they are given).
    pub fn parse_for_means_of(
        name: &str,
        samples: usize,
    ) -> Result<FilterConfig, ParseFilterError> {
        let config = FilterConfig::parse(name)?;
        let is_default = name.trim().eq_ignore_ascii_case("default");
        Ok(if is_default {
            FilterConfig::default_for_means_of(samples)
        } else {
            config
        })
    }

    /// A fresh filter with this configuration.
    pub fn build(&self) -> Box<dyn OrientationFilter> {
        match *self {
            FilterConfig::Madgwick { beta } => Box::new(Madgwick::new(beta)),
            FilterConfig::Mahony { kp, ki } => Box::new(Mahony::new(kp, ki)),
            FilterConfig::Vqf {
                tau_acc,
                tau_mag,
                lag,
                coning,
            } => Box::new(Vqf::with_step_model(
                tau_acc,
                tau_mag,
                StepModel { lag, coning },
            )),
        }
    }

    /// The filter's name: `madgwick`, `mahony` or `vqf`.
    pub fn name(&self) -> &'static str {
        match self {
            FilterConfig::Madgwick { .. } => "madgwick",
            FilterConfig::Mahony { .. } => "mahony",
            FilterConfig::Vqf { .. } => "vqf",
        }
    }

    /// Parses `default`, `madgwick`, `mahony` or `vqf`, optionally with gains after colons:
    /// `madgwick:0.08` or `madgwick:beta=0.08`; `mahony:1:0.3` (Kp then Ki) or
    /// `mahony:kp=1:ki=0.3`; `vqf:3:9` (τ_acc then τ_mag, s) or `vqf:tau_acc=3:tau_mag=9`.
    /// Missing gains take the defaults. Case-insensitive; gains must be finite and ≥ 0.
    pub fn parse(name: &str) -> Result<FilterConfig, ParseFilterError> {
        let mut parts = name.trim().split(':');
        let head = parts.next().unwrap_or("").trim().to_ascii_lowercase();
        let (filter, keys, mut values): (&'static str, &[&str], Vec<f64>) = match head.as_str() {
            "default" => ("default", &[], vec![]),
            "madgwick" => ("madgwick", &["beta"], vec![DEFAULT_BETA]),
            "mahony" => (
                "mahony",
                &["kp", "ki"],
                vec![DEFAULT_MAHONY_KP, DEFAULT_MAHONY_KI],
            ),
            "vqf" => (
                "vqf",
                &["tau_acc", "tau_mag", "lag", "coning"],
                vec![DEFAULT_VQF_TAU_ACC_S, DEFAULT_VQF_TAU_MAG_S, 0.0, 0.0],
            ),
            _ => return Err(ParseFilterError::UnknownFilter(name.to_string())),
        };
        let mut seen = vec![false; keys.len()];
        for (position, part) in parts.enumerate() {
            let bad = |reason| ParseFilterError::BadParameter {
                filter,
                param: part.to_string(),
                reason,
            };
            let (index, text) = match part.split_once('=') {
                Some((k, v)) => {
                    let k = k.trim().to_ascii_lowercase();
                    let i = keys
                        .iter()
                        .position(|&key| key == k)
                        .ok_or(bad("unknown parameter"))?;
                    (i, v)
                }
                None if position < keys.len() => (position, part),
                None => return Err(bad("too many parameters")),
            };
            if seen[index] {
                return Err(bad("parameter given twice"));
            }
            seen[index] = true;
            let value: f64 = text.trim().parse().map_err(|_| bad("not a number"))?;
            if !value.is_finite() || value < 0.0 {
                return Err(bad("must be finite and >= 0"));
            }
            values[index] = value;
        }
        Ok(match filter {
            "madgwick" => FilterConfig::Madgwick { beta: values[0] },
            "mahony" => FilterConfig::Mahony {
                kp: values[0],
                ki: values[1],
            },
            "vqf" => {
                if values[2] > 1.0 {
                    return Err(ParseFilterError::BadParameter {
                        filter,
                        param: format!("lag={}", values[2]),
                        reason: "lag must lie in 0..=1",
                    });
                }
                if values[3] != 0.0 && values[3] != 1.0 {
                    return Err(ParseFilterError::BadParameter {
                        filter,
                        param: format!("coning={}", values[3]),
                        reason: "coning must be 0 or 1",
                    });
                }
                FilterConfig::Vqf {
                    tau_acc: values[0],
                    tau_mag: values[1],
                    lag: values[2],
                    coning: values[3] == 1.0,
                }
            }
            _ => FilterConfig::default(),
        })
    }
}

/// Degrees per second → radians per second.
pub(crate) fn dps_to_rad_s(v: Vector3<f64>) -> Vector3<f64> {
    v * (std::f64::consts::PI / 180.0)
}

/// A reading's direction if it has one: finite, non-zero norm.
pub(crate) fn usable(v: Vector3<f64>) -> Option<Vector3<f64>> {
    let n = v.norm();
    (n.is_finite() && n > 0.0).then_some(v)
}

/// The filter-independent part of every update: input checks, initialisation, heading set-up from
/// a late first magnetometer reading. `C` does one step of the actual filter (in rad/s, with dt).
pub(crate) trait FilterCore: Send {
    fn quat(&self) -> UnitQuaternion<f64>;
    fn set_quat(&mut self, q: UnitQuaternion<f64>);
    /// Clears internal state other than the quaternion (Mahony's integral).
    fn clear(&mut self);
    fn step_marg(
        &mut self,
        gyro_rad_s: Vector3<f64>,
        accel: Vector3<f64>,
        mag: Vector3<f64>,
        dt_s: f64,
    );
    fn step_imu(&mut self, gyro_rad_s: Vector3<f64>, accel: Vector3<f64>, dt_s: f64);
    fn step_gyro(&mut self, gyro_rad_s: Vector3<f64>, dt_s: f64);
}

/// Implements [`OrientationFilter`] for a filter type whose `inner` field is a [`Wrapped`].
macro_rules! delegate_orientation_filter {
    ($filter:ty) => {
        impl $crate::fusion::OrientationFilter for $filter {
            fn update(
                &mut self,
                accel_g: nalgebra::Vector3<f64>,
                gyro_dps: nalgebra::Vector3<f64>,
                mag_mg: Option<nalgebra::Vector3<f64>>,
                dt_s: f64,
            ) -> nalgebra::UnitQuaternion<f64> {
                self.inner.update(accel_g, gyro_dps, mag_mg, dt_s)
            }

            fn orientation(&self) -> nalgebra::UnitQuaternion<f64> {
                $crate::fusion::FilterCore::quat(&self.inner.core)
            }

            fn reset(&mut self) {
                self.inner.reset();
            }

            fn is_initialised(&self) -> bool {
                self.inner.is_initialised()
            }
        }
    };
}
pub(crate) use delegate_orientation_filter;

/// Wraps a [`FilterCore`] into an [`OrientationFilter`].
#[derive(Debug, Clone)]
pub(crate) struct Wrapped<C> {
    pub(crate) core: C,
    initialised: bool,
    heading_known: bool,
}

impl<C: FilterCore> Wrapped<C> {
    pub(crate) fn new(core: C) -> Self {
        Wrapped {
            core,
            initialised: false,
            heading_known: false,
        }
    }

    pub(crate) fn update(
        &mut self,
        accel_g: Vector3<f64>,
        gyro_dps: Vector3<f64>,
        mag_mg: Option<Vector3<f64>>,
        dt_s: f64,
    ) -> UnitQuaternion<f64> {
        let accel = usable(accel_g);
        let mag = mag_mg.and_then(usable);
        // Without a usable accelerometer there is no attitude to start from yet: integrate the
        // gyro from where we are and try the accelerometer again next time.
        if !self.initialised
            && let Some(a) = accel
        {
            let (q, heading) = init::triad_nwu(a, mag);
            self.core.clear();
            self.core.set_quat(q);
            self.initialised = true;
            self.heading_known = heading;
            return q;
        }
        let gyro_ok = gyro_dps.iter().all(|x| x.is_finite());
        if !(gyro_ok && dt_s.is_finite() && dt_s > 0.0) {
            return self.core.quat();
        }
        let gyro = dps_to_rad_s(gyro_dps);
        if self.initialised
            && !self.heading_known
            && let Some(m) = mag
            && let Some(q) = init::with_heading_from_mag(&self.core.quat(), m)
        {
            self.core.set_quat(q);
            self.heading_known = true;
        }
        let before = self.core.quat();
        match (accel, mag) {
            (Some(a), Some(m)) => self.core.step_marg(gyro, a, m, dt_s),
            (Some(a), None) => self.core.step_imu(gyro, a, dt_s),
            (None, _) => self.core.step_gyro(gyro, dt_s),
        }
        let q = self.core.quat();
        // A unit quaternion's norm is 1; NaN fails the test too.
        if (q.coords.norm() - 1.0).abs() < 1e-6 {
            q
        } else {
            // A finite but absurd reading (a gyro of 1e300 °/s decodes fine) overflows the
            // step to NaN or to a zero quaternion; neither would ever recover, so the step is
            // dropped instead.
            self.core.set_quat(before);
            self.core.clear();
            before
        }
    }

    pub(crate) fn reset(&mut self) {
        self.core.set_quat(UnitQuaternion::identity());
        self.core.clear();
        self.initialised = false;
        self.heading_known = false;
    }

    pub(crate) fn is_initialised(&self) -> bool {
        self.initialised
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_names_and_gains() {
        assert_eq!(
            FilterConfig::parse("madgwick"),
            Ok(FilterConfig::Madgwick { beta: 0.106 })
        );
        assert_eq!(FilterConfig::parse("Default"), Ok(FilterConfig::default()));
        // VQF is the default; Madgwick and Mahony stay selectable by name.
        assert_eq!(FilterConfig::default(), FilterConfig::vqf_default());
        assert_eq!(FilterConfig::default().name(), "vqf");
        assert_eq!(
            FilterConfig::parse("madgwick:0.08"),
            Ok(FilterConfig::Madgwick { beta: 0.08 })
        );
        assert_eq!(
            FilterConfig::parse("madgwick:beta=0.2"),
            Ok(FilterConfig::Madgwick { beta: 0.2 })
        );
        assert_eq!(
            FilterConfig::parse("mahony:1:0.3"),
            Ok(FilterConfig::Mahony { kp: 1.0, ki: 0.3 })
        );
        assert_eq!(
            FilterConfig::parse("mahony:ki=0.01"),
            Ok(FilterConfig::Mahony {
                kp: DEFAULT_MAHONY_KP,
                ki: 0.01
            })
        );
        assert_eq!(
            FilterConfig::parse("mahony"),
            Ok(FilterConfig::mahony_default())
        );
        assert_eq!(FilterConfig::parse("VQF"), Ok(FilterConfig::vqf_default()));
        assert_eq!(
            FilterConfig::parse("vqf:2:tau_mag=20"),
            Ok(FilterConfig::Vqf {
                tau_acc: 2.0,
                tau_mag: 20.0,
                lag: 0.0,
                coning: false,
            })
        );
        assert_eq!(
            FilterConfig::parse("vqf:lag=0.5:coning=1"),
            Ok(FilterConfig::Vqf {
                tau_acc: DEFAULT_VQF_TAU_ACC_S,
                tau_mag: DEFAULT_VQF_TAU_MAG_S,
                lag: 0.5,
                coning: true,
            })
        );
    }

    #[test]
    fn the_default_for_averaged_readings_lags_by_their_mean_time() {
        assert_eq!(StepModel::lag_of_means(0), 0.0);
        assert_eq!(StepModel::lag_of_means(1), 0.0);
        assert_eq!(StepModel::lag_of_means(2), 0.25);
        assert!((StepModel::lag_of_means(13) - 6.0 / 13.0).abs() < 1e-15);
        assert_eq!(
            FilterConfig::default_for_means_of(1),
            FilterConfig::default()
        );
        assert_eq!(
            FilterConfig::parse_for_means_of("default", 1),
            Ok(FilterConfig::default())
        );
        let blocks = FilterConfig::parse_for_means_of(" Default ", 13).unwrap();
        assert_eq!(
            blocks,
            FilterConfig::Vqf {
                tau_acc: DEFAULT_VQF_TAU_ACC_S,
                tau_mag: DEFAULT_VQF_TAU_MAG_S,
                lag: 6.0 / 13.0,
                coning: true,
            }
        );
        // A named filter keeps what it is given, so plain VQF stays the reference's.
        assert_eq!(
            FilterConfig::parse_for_means_of("vqf", 13),
            Ok(FilterConfig::vqf_default())
        );
        assert_eq!(
            FilterConfig::parse_for_means_of("vqf:lag=0.2", 13).unwrap(),
            FilterConfig::Vqf {
                tau_acc: DEFAULT_VQF_TAU_ACC_S,
                tau_mag: DEFAULT_VQF_TAU_MAG_S,
                lag: 0.2,
                coning: false,
            }
        );
        assert!(FilterConfig::parse_for_means_of("default:1", 13).is_err());
    }

    #[test]
    fn parse_rejects_bad_input() {
        assert!(matches!(
            FilterConfig::parse("kalman"),
            Err(ParseFilterError::UnknownFilter(_))
        ));
        for bad in [
            "madgwick:x",
            "madgwick:-1",
            "madgwick:1:2",
            "mahony:kp=1:kp=2",
            "mahony:zeta=1",
            "madgwick:nan",
            "madgwick:inf",
            "vqf:tau=1",
            "vqf:1:2:3:4:5",
            "vqf:lag=1.5",
            "vqf:coning=0.5",
        ] {
            assert!(
                matches!(
                    FilterConfig::parse(bad),
                    Err(ParseFilterError::BadParameter { .. })
                ),
                "{bad} should be rejected"
            );
        }
    }

    #[test]
    fn build_and_name_agree() {
        for cfg in [
            FilterConfig::madgwick_default(),
            FilterConfig::mahony_default(),
            FilterConfig::vqf_default(),
        ] {
            let f = cfg.build();
            assert!(!f.is_initialised());
            assert_eq!(FilterConfig::parse(cfg.name()).unwrap(), cfg);
        }
    }

    #[test]
    fn config_serde_round_trip() {
        // A configuration recorded before the step model existed still reads.
        assert_eq!(
            serde_json::from_str::<FilterConfig>(r#"{"filter":"vqf","tau_acc":3.0,"tau_mag":9.0}"#)
                .unwrap(),
            FilterConfig::vqf_default()
        );
        for cfg in [
            FilterConfig::Mahony { kp: 0.5, ki: 0.01 },
            FilterConfig::Vqf {
                tau_acc: 2.0,
                tau_mag: 12.0,
                lag: 0.5,
                coning: true,
            },
        ] {
            let text = serde_json::to_string(&cfg).unwrap();
            assert_eq!(serde_json::from_str::<FilterConfig>(&text).unwrap(), cfg);
        }
        assert_eq!(
            serde_json::to_string(&FilterConfig::vqf_default()).unwrap(),
            r#"{"filter":"vqf","tau_acc":3.0,"tau_mag":9.0,"lag":0.0,"coning":false}"#
        );
    }
}
