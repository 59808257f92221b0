//! MPU-9250-like sensor model: noise, biases, scale and cross-axis errors, hard iron, the glove's
//! at-rest calibration and 16-bit quantisation at the glove's full scales.
//!
//! Figures from the InvenSense *MPU-9250 Product Specification*, document PS-MPU-9250A-01
//! (revision 1.1), section 3 "Electrical Characteristics":
//! - Table 1 (gyroscope): rate noise spectral density 0.01 °/s/√Hz; initial zero-rate output (ZRO)
//!   tolerance ±5 °/s; ZRO variation over temperature ±30 °/s from −40 to +85 °C (taken as
//!   ±0.24 °/s per °C); sensitivity scale factor tolerance ±3 %; cross-axis sensitivity ±2 %;
//!   16.4 LSB/(°/s) at ±2000 °/s.
//! - Table 2 (accelerometer): noise power spectral density 300 µg/√Hz; zero-g initial calibration
//!   tolerance ±60 mg (x, y) and ±80 mg (z); zero-g level change ±1.5 mg/°C; initial
//!   sensitivity tolerance ±3 %; cross-axis sensitivity ±2 %; 16 384 LSB/g at ±2 g.
//! - Table 3 (magnetometer, the AK8963 inside): 0.15 µT/LSB at 16 bit, ±4800 µT full scale;
//!   zero-field output (the chip's own hard iron) within ±500 LSB.
//!
//! The specification gives no gyroscope bias-instability figure, no magnetometer noise figure,
//! not the glove's low-pass setting and not how much the glove warms up after power-on. For
//! those the model uses stated assumptions
//! ([`SensorModel::MPU9250`] documents each). A tolerance "±T" is drawn as a normal deviate with
//! σ = T/3 cut at ±T, so a typical part is well inside its datasheet limits.

use bioglove_core::{DeviceProfile, Placement};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::rng::SimRng;

/// Error and noise magnitudes of one IMU type.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SensorModel {
    /// Gyroscope white-noise density, °/s/√Hz.
    pub gyro_noise_density_dps_per_rt_hz: f64,
    /// Accelerometer white-noise density, g/√Hz.
    pub accel_noise_density_g_per_rt_hz: f64,
    /// Magnetometer noise per reading (standard deviation), mG.
    pub mag_noise_mg: f64,
    /// Equivalent noise bandwidth of the digital low-pass filter, Hz.
    pub noise_bandwidth_hz: f64,
    /// Gyroscope power-on bias tolerance (± per axis), °/s.
    pub gyro_power_on_bias_dps: f64,
    /// Accelerometer power-on bias tolerance (± per axis x, y, z), g.
    pub accel_power_on_bias_g: [f64; 3],
    /// Gyroscope bias random walk after power-on, °/s/√s.
    pub gyro_bias_walk_dps_per_rt_s: f64,
    /// Gyroscope and accelerometer scale-factor tolerance (± fraction).
    pub scale_tolerance: f64,
    /// Cross-axis sensitivity tolerance (± fraction), drawn per off-diagonal element.
    pub cross_axis_tolerance: f64,
    /// Magnetometer scale tolerance left after the factory sensitivity adjustment (± fraction).
    pub mag_scale_tolerance: f64,
    /// Hard-iron offset tolerance (± per axis), mG: the chip's zero-field output plus the board.
    pub hard_iron_mg: f64,
    /// Hard-iron error left after the glove's `cal` min/max calibration (σ per axis), mG.
    pub mag_calibration_residue_mg: f64,
    /// Readings the glove averages at power-on to remove the accelerometer and gyroscope bias.
    pub rest_calibration_samples: u32,
    /// How far from level each IMU lies during that at-rest calibration (maximum), degrees.
    pub rest_tilt_deg: f64,
    /// Gyroscope zero-rate drift with temperature (± per axis), °/s per °C.
    pub gyro_temp_coeff_dps_per_c: f64,
    /// Accelerometer zero-g drift with temperature (± per axis), g per °C.
    pub accel_temp_coeff_g_per_c: f64,
    /// How much the IMUs warm up after power-on (final rise), °C.
    pub warmup_c: f64,
    /// Time constant of that warm-up, seconds.
    pub warmup_tau_s: f64,
    /// Time from power-on (and the at-rest calibration) to the start of the scenario, seconds.
    pub power_on_lead_s: f64,
}

impl SensorModel {
    /// A typical MPU-9250 per its product specification (tables 1–3, see the module docs), with
    /// these assumptions where the specification is silent:
    /// - noise bandwidth 41 Hz (a DLPF setting suited to a 22 Hz loop);
    /// - gyroscope bias random walk 0.002 °/s/√s (typical of consumer MEMS gyroscopes);
    /// - magnetometer noise 4 mG per reading (about 3 LSB at 16 bit);
    /// - magnetometer scale error ±2 % after the factory sensitivity adjustment;
    /// - hard iron ±750 mG (the ±500 LSB zero-field tolerance of Table 3 × 1.5 mG/LSB);
    /// - after `cal`, 10 mG of hard-iron error left per axis;
    /// - the glove averages 100 readings at power-on, lying within 2° of level;
    /// - the IMUs warm up by 3 °C after power-on with a 300 s time constant (the body's warmth
    ///   and the electronics), and the scenario starts 10 s after power-on; the temperature
    ///   drift of the zero-rate and zero-g outputs (tables 1 and 2) follows.
    pub const MPU9250: SensorModel = SensorModel {
        gyro_noise_density_dps_per_rt_hz: 0.01,
        accel_noise_density_g_per_rt_hz: 300e-6,
        mag_noise_mg: 4.0,
        noise_bandwidth_hz: 41.0,
        gyro_power_on_bias_dps: 5.0,
        accel_power_on_bias_g: [0.060, 0.060, 0.080],
        gyro_bias_walk_dps_per_rt_s: 0.002,
        scale_tolerance: 0.03,
        cross_axis_tolerance: 0.02,
        mag_scale_tolerance: 0.02,
        hard_iron_mg: 750.0,
        mag_calibration_residue_mg: 10.0,
        rest_calibration_samples: 100,
        rest_tilt_deg: 2.0,
        gyro_temp_coeff_dps_per_c: 30.0 / 125.0,
        accel_temp_coeff_g_per_c: 0.0015,
        warmup_c: 3.0,
        warmup_tau_s: 300.0,
        power_on_lead_s: 10.0,
    };

    /// The same part after a full per-IMU calibration of what does not drift: the accelerometer's
    /// offsets, scale and cross-axis errors (a multi-position calibration), the gyroscope's scale
    /// and cross-axis errors, and the magnetometer's hard and soft iron (an ellipsoid fit instead
    /// of the glove's min/max mid-point). What remains: noise, the gyroscope's power-on bias and
    /// its random walk (the at-rest calibration and the filters deal with those), the
    /// temperature drift of both zero outputs during the warm-up, and quantisation. Used to
    /// split the simulator's error between the algorithms and the glove's calibration
    /// (`bioglove bench sim --sensors calibrated`).
    pub const MPU9250_CALIBRATED: SensorModel = SensorModel {
        accel_power_on_bias_g: [0.0; 3],
        rest_tilt_deg: 0.0,
        scale_tolerance: 0.0,
        cross_axis_tolerance: 0.0,
        mag_scale_tolerance: 0.0,
        mag_calibration_residue_mg: 0.0,
        ..SensorModel::MPU9250
    };

    /// A perfect sensor: no noise, no bias, no scale or axis error; only the 16-bit quantisation
    /// and the wire's rounding remain.
    pub const IDEAL: SensorModel = SensorModel {
        gyro_noise_density_dps_per_rt_hz: 0.0,
        accel_noise_density_g_per_rt_hz: 0.0,
        mag_noise_mg: 0.0,
        noise_bandwidth_hz: 41.0,
        gyro_power_on_bias_dps: 0.0,
        accel_power_on_bias_g: [0.0; 3],
        gyro_bias_walk_dps_per_rt_s: 0.0,
        scale_tolerance: 0.0,
        cross_axis_tolerance: 0.0,
        mag_scale_tolerance: 0.0,
        hard_iron_mg: 0.0,
        mag_calibration_residue_mg: 0.0,
        rest_calibration_samples: 100,
        rest_tilt_deg: 0.0,
        gyro_temp_coeff_dps_per_c: 0.0,
        accel_temp_coeff_g_per_c: 0.0,
        warmup_c: 0.0,
        warmup_tau_s: 300.0,
        power_on_lead_s: 10.0,
    };

    /// Gyroscope noise per reading (standard deviation), °/s.
    pub fn gyro_sigma_dps(&self) -> f64 {
        self.gyro_noise_density_dps_per_rt_hz * self.noise_bandwidth_hz.max(0.0).sqrt()
    }

    /// Accelerometer noise per reading (standard deviation), g.
    pub fn accel_sigma_g(&self) -> f64 {
        self.accel_noise_density_g_per_rt_hz * self.noise_bandwidth_hz.max(0.0).sqrt()
    }

    /// Temperature rise since the at-rest calibration at scenario time `t_s`, °C.
    pub fn temperature_rise_c(&self, t_s: f64) -> f64 {
        let since_power_on = (t_s + self.power_on_lead_s).max(0.0);
        self.warmup_c * (1.0 - (-since_power_on / self.warmup_tau_s.max(1e-9)).exp())
    }
}

impl Default for SensorModel {
    fn default() -> Self {
        SensorModel::MPU9250
    }
}

/// One reading in wire units: accelerometer g, gyroscope °/s (sensor axes) and magnetometer mG
/// in the axes the firmware sends ([`DeviceProfile::mag_axes`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Reading {
    /// Specific force, g.
    pub accel_g: Vector3<f64>,
    /// Angular rate, °/s.
    pub gyro_dps: Vector3<f64>,
    /// Magnetic field, mG, wire axes.
    pub mag_mg: Vector3<f64>,
}

/// The errors drawn for one physical IMU at power-on, and the glove's estimates of them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ImuErrors {
    /// Scale and cross-axis matrix of the gyroscope (identity = perfect).
    pub gyro_matrix: Matrix3<f64>,
    /// Scale and cross-axis matrix of the accelerometer.
    pub accel_matrix: Matrix3<f64>,
    /// Scale and cross-axis matrix of the magnetometer (wire axes).
    pub mag_matrix: Matrix3<f64>,
    /// Power-on gyroscope bias, °/s.
    pub gyro_bias_dps: Vector3<f64>,
    /// Power-on accelerometer bias, g.
    pub accel_bias_g: Vector3<f64>,
    /// Hard-iron offset (wire axes), mG.
    pub hard_iron_mg: Vector3<f64>,
    /// What the glove's at-rest calibration subtracts from the gyroscope, °/s.
    pub gyro_offset_dps: Vector3<f64>,
    /// What the glove's at-rest calibration subtracts from the accelerometer, g.
    pub accel_offset_g: Vector3<f64>,
    /// Hard-iron bias the glove holds in EEPROM and subtracts, mG.
    pub stored_hard_iron_mg: Vector3<f64>,
    /// Gyroscope zero-rate drift per °C, °/s.
    pub gyro_temp_coeff_dps_per_c: Vector3<f64>,
    /// Accelerometer zero-g drift per °C, g.
    pub accel_temp_coeff_g_per_c: Vector3<f64>,
    /// Gravity's direction in the sensor's axes while the glove lay still for its power-on
    /// calibration (±z tilted by the rest tilt), as a specific force in g.
    pub rest_force_g: Vector3<f64>,
}

/// One of the residues the glove's own calibrations leave in an IMU, which
/// [`ImuErrors::without`] takes away to tell how much of the error each one causes
/// (`bioglove bench sim --without`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Residue {
    /// What the power-on calibration's pose leaves in the accelerometer offset: the board's tilt
    /// on the table and the noise of the mean. Without it the glove lay exactly level (the scale
    /// error along gravity stays in the offset, as the firmware's calibration leaves it).
    RestTilt,
    /// The accelerometer's scale and cross-axis errors.
    AccelAxes,
    /// The gyroscope's scale and cross-axis errors.
    GyroAxes,
    /// What `cal` leaves of the magnetometer's hard iron, and its scale (soft-iron) error.
    MagIron,
}

/// How the sensor has drifted since its at-rest calibration.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Drift {
    /// Gyroscope bias random walk, °/s.
    pub gyro_walk_dps: Vector3<f64>,
    /// Temperature rise, °C.
    pub temperature_rise_c: f64,
}

fn tolerance(rng: &mut SimRng, t: f64) -> f64 {
    if t == 0.0 {
        0.0
    } else {
        rng.normal_clipped(t / 3.0, 3.0)
    }
}

fn error_matrix(rng: &mut SimRng, scale: f64, cross: f64) -> Matrix3<f64> {
    Matrix3::from_fn(|r, c| {
        if r == c {
            1.0 + tolerance(rng, scale)
        } else {
            tolerance(rng, cross)
        }
    })
}

impl ImuErrors {
    /// Draws the errors of one IMU and runs the glove's power-on calibration on it.
    ///
    /// The glove lies still with the IMU's z axis near vertical (up, or down for the hand IMU on
    /// the palm); the firmware averages `rest_calibration_samples` readings, keeps the gyroscope
    /// mean as its bias and the accelerometer mean minus ±1 g on z (the sign the mean shows) as
    /// its accelerometer bias. What that leaves (noise in the mean, tilt, scale error) is the
    /// residue the rest of the session sees.
    pub fn draw(
        model: &SensorModel,
        rest_z_down: bool,
        mag_calibrated: bool,
        rng: &mut SimRng,
    ) -> Self {
        let gyro_matrix = error_matrix(rng, model.scale_tolerance, model.cross_axis_tolerance);
        let accel_matrix = error_matrix(rng, model.scale_tolerance, model.cross_axis_tolerance);
        let mag_matrix = error_matrix(rng, model.mag_scale_tolerance, 0.0);
        let gyro_bias_dps = Vector3::from_fn(|_, _| tolerance(rng, model.gyro_power_on_bias_dps));
        let accel_bias_g = Vector3::from_fn(|i, _| tolerance(rng, model.accel_power_on_bias_g[i]));
        let hard_iron_mg = Vector3::from_fn(|_, _| tolerance(rng, model.hard_iron_mg));

        // Orientation during the at-rest calibration: level (z up or down) plus a random tilt.
        let tilt_axis_angle = rng.uniform_range(0.0, core::f64::consts::TAU);
        let tilt = rng.uniform_range(0.0, model.rest_tilt_deg).to_radians();
        let axis = Vector3::new(tilt_axis_angle.cos(), tilt_axis_angle.sin(), 0.0);
        let q_tilt = UnitQuaternion::from_scaled_axis(axis * tilt);
        let z_sign = if rest_z_down { -1.0 } else { 1.0 };
        let rest_force = q_tilt.inverse() * Vector3::new(0.0, 0.0, z_sign);

        let n = f64::from(model.rest_calibration_samples.max(1));
        let mean_noise =
            |rng: &mut SimRng, sigma: f64| Vector3::from_fn(|_, _| rng.normal() * sigma / n.sqrt());
        let gyro_offset_dps = gyro_bias_dps + mean_noise(rng, model.gyro_sigma_dps());
        let accel_mean =
            accel_matrix * rest_force + accel_bias_g + mean_noise(rng, model.accel_sigma_g());
        let accel_offset_g = accel_mean - Vector3::new(0.0, 0.0, accel_mean.z.signum());

        let stored_hard_iron_mg = if mag_calibrated {
            hard_iron_mg + Vector3::from_fn(|_, _| rng.normal() * model.mag_calibration_residue_mg)
        } else {
            Vector3::zeros()
        };
        let gyro_temp_coeff_dps_per_c =
            Vector3::from_fn(|_, _| tolerance(rng, model.gyro_temp_coeff_dps_per_c));
        let accel_temp_coeff_g_per_c =
            Vector3::from_fn(|_, _| tolerance(rng, model.accel_temp_coeff_g_per_c));
        ImuErrors {
            gyro_temp_coeff_dps_per_c,
            accel_temp_coeff_g_per_c,
            gyro_matrix,
            accel_matrix,
            mag_matrix,
            gyro_bias_dps,
            accel_bias_g,
            hard_iron_mg,
            gyro_offset_dps,
            accel_offset_g,
            stored_hard_iron_mg,
            rest_force_g: rest_force,
        }
    }

    /// The same IMU with these residues taken away, every other error as drawn (so that a
    /// comparison with and without is paired, seed by seed).
    pub fn without(mut self, residues: &[Residue]) -> Self {
        for residue in residues {
            match residue {
                Residue::AccelAxes => {
                    // A perfect matrix at power-on too: the firmware's mean loses the part the
                    // matrix added to the resting gravity.
                    self.accel_offset_g -=
                        (self.accel_matrix - Matrix3::identity()) * self.rest_force_g;
                    self.accel_matrix = Matrix3::identity();
                }
                Residue::GyroAxes => self.gyro_matrix = Matrix3::identity(),
                Residue::MagIron => {
                    self.mag_matrix = Matrix3::identity();
                    // A glove that has not run `cal` yet holds zero: it keeps holding zero (the
                    // whole hard iron is then what `cal` will find, not a residue of it).
                    if self.stored_hard_iron_mg != Vector3::zeros() {
                        self.stored_hard_iron_mg = self.hard_iron_mg;
                    }
                }
                Residue::RestTilt => {
                    let level = Vector3::new(0.0, 0.0, self.rest_force_g.z.signum());
                    self.accel_offset_g = self.accel_matrix * level + self.accel_bias_g - level;
                    self.rest_force_g = level;
                }
            }
        }
        self
    }

    /// The glove's `cal` routine: the min/max mid-point estimate of the hard iron, with its
    /// residue, replaces the stored bias.
    pub fn recalibrate_mag(&mut self, model: &SensorModel, rng: &mut SimRng) {
        self.stored_hard_iron_mg = self.hard_iron_mg
            + Vector3::from_fn(|_, _| rng.normal() * model.mag_calibration_residue_mg);
    }
}

/// Whether the IMU's z points down while the glove rests palm-down at power-on.
pub fn rests_z_down(is_hand: bool, placement: Placement) -> bool {
    is_hand && placement == Placement::Palm
}

/// 16-bit quantisation: the count nearest `value / lsb`, clamped to the signed range.
fn quantise(value: f64, lsb: f64, max_count: f64) -> f64 {
    if lsb <= 0.0 {
        return value;
    }
    (value / lsb).round().clamp(-max_count - 1.0, max_count) * lsb
}

fn quantise_vec(v: Vector3<f64>, lsb: f64, max_count: f64) -> Vector3<f64> {
    v.map(|x| quantise(x, lsb, max_count))
}

/// Largest AK8963 count at 16 bit (its measurement range is ±32 760).
const MAG_MAX_COUNT: f64 = 32_760.0;
/// Largest count of the MPU-9250's accelerometer and gyroscope ADCs.
const ADC_MAX_COUNT: f64 = 32_767.0;

/// What the glove sends for one IMU: the true physics through the errors, noise, quantisation
/// and the firmware's offset subtraction.
///
/// `rate_dps`, `force_g` and `field_mg` are the true values in the sensor's
/// accelerometer/gyroscope axes; `drift` is how the biases moved since the at-rest calibration.
#[allow(clippy::too_many_arguments)]
pub fn measure(
    errors: &ImuErrors,
    model: &SensorModel,
    profile: &DeviceProfile,
    rate_dps: Vector3<f64>,
    force_g: Vector3<f64>,
    field_mg: Vector3<f64>,
    drift: &Drift,
    rng: &mut SimRng,
) -> Reading {
    let gs = model.gyro_sigma_dps();
    let as_ = model.accel_sigma_g();
    let noise = |rng: &mut SimRng, sigma: f64| Vector3::from_fn(|_, _| rng.normal() * sigma);
    let dt_c = drift.temperature_rise_c;
    let gyro_raw = errors.gyro_matrix * rate_dps
        + errors.gyro_bias_dps
        + drift.gyro_walk_dps
        + errors.gyro_temp_coeff_dps_per_c * dt_c
        + noise(rng, gs);
    let accel_raw = errors.accel_matrix * force_g
        + errors.accel_bias_g
        + errors.accel_temp_coeff_g_per_c * dt_c
        + noise(rng, as_);
    let field_wire = profile.mag_axes.to_wire_axes(field_mg);
    let mag_raw =
        errors.mag_matrix * field_wire + errors.hard_iron_mg + noise(rng, model.mag_noise_mg);
    Reading {
        gyro_dps: quantise_vec(gyro_raw, profile.gyro_dps_per_count(), ADC_MAX_COUNT)
            - errors.gyro_offset_dps,
        accel_g: quantise_vec(accel_raw, profile.accel_g_per_count(), ADC_MAX_COUNT)
            - errors.accel_offset_g,
        mag_mg: quantise_vec(mag_raw, profile.mag_mg_per_count, MAG_MAX_COUNT)
            - errors.stored_hard_iron_mg,
    }
}

/// The reading a perfect sensor would give (no errors, no quantisation), in wire units and axes.
pub fn ideal_reading(
    profile: &DeviceProfile,
    rate_dps: Vector3<f64>,
    force_g: Vector3<f64>,
    field_mg: Vector3<f64>,
) -> Reading {
    Reading {
        accel_g: force_g,
        gyro_dps: rate_dps,
        mag_mg: profile.mag_axes.to_wire_axes(field_mg),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ideal_model_only_quantises() {
        let mut rng = SimRng::new(3);
        let e = ImuErrors::draw(&SensorModel::IDEAL, false, true, &mut rng);
        let p = DeviceProfile::GLOVE;
        let r = measure(
            &e,
            &SensorModel::IDEAL,
            &p,
            Vector3::new(10.0, -3.3, 0.01),
            Vector3::new(0.1, 0.2, 0.97),
            Vector3::new(200.0, -30.0, -400.0),
            &Drift::default(),
            &mut rng,
        );
        assert!(
            (r.gyro_dps - Vector3::new(10.0, -3.3, 0.01)).amax()
                <= p.gyro_dps_per_count() / 2.0 + 1e-12
        );
        assert!(
            (r.accel_g - Vector3::new(0.1, 0.2, 0.97)).amax()
                <= p.accel_g_per_count() / 2.0 + 1e-12
        );
        // AK8963 axes on the wire: x and y swapped, z negated.
        assert!(
            (r.mag_mg - Vector3::new(-30.0, 200.0, 400.0)).amax()
                <= p.mag_mg_per_count / 2.0 + 1e-12
        );
    }

    #[test]
    fn saturates_at_full_scale() {
        let mut rng = SimRng::new(3);
        let e = ImuErrors::draw(&SensorModel::IDEAL, false, true, &mut rng);
        let p = DeviceProfile::GLOVE;
        let r = measure(
            &e,
            &SensorModel::IDEAL,
            &p,
            Vector3::new(5000.0, 0.0, 0.0),
            Vector3::new(3.0, -3.0, 0.0),
            Vector3::zeros(),
            &Drift::default(),
            &mut rng,
        );
        assert!((r.gyro_dps.x - 2000.0).abs() < 0.1);
        assert!((r.accel_g.x - 2.0).abs() < 1e-3 && (r.accel_g.y + 2.0).abs() < 1e-9);
    }

    /// The accelerometer's reading of a still force, without noise, in g.
    fn still_accel(errors: &ImuErrors, force_g: Vector3<f64>) -> Vector3<f64> {
        let quiet = SensorModel {
            gyro_noise_density_dps_per_rt_hz: 0.0,
            accel_noise_density_g_per_rt_hz: 0.0,
            mag_noise_mg: 0.0,
            ..SensorModel::MPU9250
        };
        let mut rng = SimRng::new(0);
        let zero = Vector3::zeros();
        let drift = Drift::default();
        let p = DeviceProfile::GLOVE;
        measure(errors, &quiet, &p, zero, force_g, zero, &drift, &mut rng).accel_g
    }

    #[test]
    fn residues_taken_away_leave_the_other_errors_as_drawn() {
        let directions = [
            Vector3::x(),
            -Vector3::y(),
            Vector3::z(),
            Vector3::new(0.6, 0.0, 0.8),
        ];
        let worst = |e: &ImuErrors| {
            directions
                .iter()
                .map(|&f| (still_accel(e, f) - f).amax())
                .fold(0.0, f64::max)
        };
        let lsb = DeviceProfile::GLOVE.accel_g_per_count();
        for seed in 0..20 {
            let mut rng = SimRng::new(seed);
            let drawn = ImuErrors::draw(&SensorModel::MPU9250, false, true, &mut rng);
            let both = [Residue::RestTilt, Residue::AccelAxes];
            let clean = drawn.without(&both);
            // Both taken away, in either order: gravity reads true in every direction.
            let other_order = drawn.without(&[Residue::AccelAxes, Residue::RestTilt]);
            assert!((clean.accel_offset_g - other_order.accel_offset_g).amax() < 1e-12);
            assert_eq!(clean.accel_matrix, other_order.accel_matrix);
            assert!(worst(&drawn) > 0.005, "seed {seed}: {}", worst(&drawn));
            assert!(worst(&clean) <= lsb, "seed {seed}: {}", worst(&clean));
            // The axes alone: the power-on calibration still makes its pose read 1 g on z.
            let axes = drawn.without(&[Residue::AccelAxes]);
            assert_eq!(axes.accel_matrix, Matrix3::identity());
            let at_rest = still_accel(&axes, drawn.rest_force_g);
            assert!(
                (at_rest - Vector3::z()).amax() < 0.002,
                "seed {seed}: {at_rest}"
            );
            // Nothing else changed.
            let untouched = ImuErrors {
                accel_matrix: drawn.accel_matrix,
                accel_offset_g: drawn.accel_offset_g,
                rest_force_g: drawn.rest_force_g,
                ..clean
            };
            assert_eq!(untouched, drawn);
            let mag = drawn.without(&[Residue::MagIron]);
            assert_eq!(mag.stored_hard_iron_mg, drawn.hard_iron_mg);
            assert_eq!(mag.gyro_matrix, drawn.gyro_matrix);
        }
        // A glove that has not run `cal` holds no bias, and still holds none.
        let mut rng = SimRng::new(1);
        let uncalibrated = ImuErrors::draw(&SensorModel::MPU9250, false, false, &mut rng);
        let mag = uncalibrated.without(&[Residue::MagIron]);
        assert_eq!(mag.stored_hard_iron_mg, Vector3::zeros());
    }

    #[test]
    fn rest_calibration_removes_most_of_the_power_on_bias() {
        let m = SensorModel::MPU9250;
        let p = DeviceProfile::GLOVE;
        let mut worst_gyro: f64 = 0.0;
        let mut worst_accel: f64 = 0.0;
        for seed in 0..50 {
            let mut rng = SimRng::new(seed);
            let e = ImuErrors::draw(&m, false, true, &mut rng);
            // Still and level: readings should average near zero rate and +1 g on z.
            let n = 400;
            let mut g = Vector3::zeros();
            let mut a = Vector3::zeros();
            for _ in 0..n {
                let r = measure(
                    &e,
                    &m,
                    &p,
                    Vector3::zeros(),
                    Vector3::z(),
                    Vector3::zeros(),
                    &Drift::default(),
                    &mut rng,
                );
                g += r.gyro_dps / n as f64;
                a += r.accel_g / n as f64;
            }
            worst_gyro = worst_gyro.max(g.amax());
            worst_accel = worst_accel.max((a - Vector3::z()).amax());
            assert!(e.gyro_bias_dps.amax() <= 5.0 && e.accel_bias_g.z.abs() <= 0.08);
        }
        // Power-on bias is up to 5 °/s and 80 mg; after calibration well under 0.1 °/s and the
        // tilt/scale residue (sin 2° ≈ 35 mg plus 3 % of 1 g).
        assert!(worst_gyro < 0.1, "gyro residue {worst_gyro}");
        assert!(worst_accel < 0.07, "accel residue {worst_accel}");
    }

    #[test]
    fn warm_up_moves_the_zero_rate_output_as_the_datasheet_allows() {
        let m = SensorModel::MPU9250;
        assert_eq!(m.temperature_rise_c(-m.power_on_lead_s), 0.0);
        let late = m.temperature_rise_c(10_000.0);
        assert!((late - m.warmup_c).abs() < 1e-9);
        let mut rng = SimRng::new(5);
        let e = ImuErrors::draw(&m, false, true, &mut rng);
        let p = DeviceProfile::GLOVE;
        let drift = Drift {
            gyro_walk_dps: Vector3::zeros(),
            temperature_rise_c: late,
        };
        let n = 2000;
        let mut g = Vector3::zeros();
        for _ in 0..n {
            let r = measure(
                &e,
                &m,
                &p,
                Vector3::zeros(),
                Vector3::z(),
                Vector3::zeros(),
                &drift,
                &mut rng,
            );
            g += r.gyro_dps / n as f64;
        }
        // What is left after calibration plus the drift the coefficients predict.
        let predicted = e.gyro_bias_dps - e.gyro_offset_dps + e.gyro_temp_coeff_dps_per_c * late;
        assert!((g - predicted).amax() < 0.01, "{g:?} vs {predicted:?}");
        assert!(e.gyro_temp_coeff_dps_per_c.amax() <= 0.24 + 1e-12);
        assert!(e.gyro_temp_coeff_dps_per_c.amax() > 0.0);
    }
}
