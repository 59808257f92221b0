//! The accelerometer offset the glove's own calibration leaves, and the scale and cross-axis
//! errors, estimated from the still moments of an evaluation.
//!
//! At power-on the glove averages its readings lying "level" and subtracts the mean minus 1 g
//! on z (SPEC §2, thesis 3.3.2.1). A board tilted by θ on the table leaves an offset of about
//! sin θ g across z: 2° give 35 mg, and the estimated attitude is off by about as much wherever
//! the IMU is turned. Through the magnetometer's heading that tilt error is multiplied once more
//! (by tan of the dip, 1.7 at 60°), so it is the largest error the simulator's MPU-9250 leaves in
//! the wrist angles (`bioglove bench sim --sensors calibrated`).
//!
//! A still IMU measures gravity alone, 1 g whatever its orientation: a still reading of strength
//! 1 + r g says that the offset has a part r along it. Each still window ([`STILL_S`] of samples
//! turning less than [`STILL_RATE_DPS`], none lost, with a spread under [`STILL_SPREAD_G`])
//! gives its mean; the latest mean in each of 26 direction bins is kept so
//! that a long hold in one pose does not outweigh the others. The scale and cross-axis errors
//! change the strength too (±3 % and ±2 % in the datasheet), and at 1 % they tilt the attitude by
//! up to half a degree, so they are fitted with the offset: the least-squares fit of
//! `|(I − E)(m − b)| = 1` over the bins, E symmetric (its antisymmetric part turns the axes
//! without changing any strength, so no still pose shows it), with Gaussian priors from the
//! datasheet's tolerances ([`PRIOR_G`], [`SCALE_PRIOR`], [`CROSS_PRIOR`]) against the still
//! means' own noise ([`STILL_NOISE_G`]). One pose sees only the part along gravity, which changes
//! nothing there; poses in other directions then show the parts that tilt the estimate, and
//! opposite poses tell an offset from a scale error. The power-on pose is one more still pose
//! whose mean is known: the glove's calibration made it read exactly 1 g on z (so
//! b = ẑ − (I + E)u₀ for that pose's gravity direction u₀: the offset along z is tied to the z
//! scale error, and a board within a few degrees of level leaves almost none across z). It
//! enters the fit as a reading ẑ, within the zero-g drift of the warm-up since then
//! ([`POWER_ON_NOISE_G`]); `bench sim --seeds 6`: rows over the targets ideal 317 → 309,
//! `misaligned_calibrated` 273 → 252, `disturbance_at_start` 255 → 245, `inhomogeneous_field`
//! 244 → 232 (a σ of 2 or 10 mg changes them by 4 rows at most). A fit beyond [`MAX_OFFSET_G`]
//! is not an offset of this kind and is not applied. `bench sim --seeds 6`, `misaligned_calibrated`: 291 rows
//! over the targets with the offset alone, 274 with scale and cross-axis (other conditions within a
//! row). What the estimate leaves of the latest still window's strength
//! ([`AccelOffset::still_strength_error_g`]) is the session's cue for a glove switched on far
//! from level ([`crate::session::Warning::AccelerometerOffset`]).

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// Duration of a still window, seconds.
pub const STILL_S: f64 = 0.7;
/// Largest angular rate of a still sample, °/s (above the gyroscopes' residual bias).
pub const STILL_RATE_DPS: f64 = 3.0;
/// Largest distance of a still window's samples from their mean, g (the MPU-9250's noise is
/// about 2 mg per axis at the glove's bandwidth).
pub const STILL_SPREAD_G: f64 = 0.02;
/// Standard deviation of the offset before any still reading, per axis, g.
pub const PRIOR_G: f64 = 0.03;
/// Standard deviation of each scale error before any still reading: the MPU-9250's initial
/// sensitivity tolerance, ±3 % (PS-MPU-9250A-01 table 2), taken as 3σ.
pub const SCALE_PRIOR: f64 = 0.01;
/// Standard deviation of each (symmetric) cross-axis term before any still reading: its
/// cross-axis sensitivity, ±2 % (table 2), taken as 3σ.
pub const CROSS_PRIOR: f64 = 0.0067;
/// Standard deviation of a still mean's strength about 1 g once offset and scale are taken off:
/// the noise of the mean and the zero-g drift over the warm-up (1.5 mg/°C, table 2), g.
pub const STILL_NOISE_G: f64 = 0.003;
/// Standard deviation of the power-on reading's strength about 1 g at a later time: the glove's
/// calibration made it read exactly 1 g on z, and the zero-g drift over the warm-up has moved it
/// since (1.5 mg/°C, table 2, over a few °C), g.
pub const POWER_ON_NOISE_G: f64 = 0.005;
/// Largest offset applied, g.
pub const MAX_OFFSET_G: f64 = 0.1;

/// Direction bins of the still means: the 26 directions of a cube's faces, edges and corners.
pub(super) const BINS: usize = 26;

/// The raw means of one still window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StillMean {
    /// Accelerometer, g, sensor axes (no estimate taken off).
    pub accel_g: Vector3<f64>,
    /// Magnetometer, mG, sensor axes; `None` when a sample of the window had none.
    pub mag_mg: Option<Vector3<f64>>,
}

/// The offset estimate of one IMU; see the module docs.
#[derive(Debug, Clone, PartialEq)]
pub struct AccelOffset {
    window: Vec<Vector3<f64>>,
    /// The window's magnetometer readings, when each sample brought a finite one.
    mag_window: Vec<Vector3<f64>>,
    window_s: f64,
    bins: [Option<Vector3<f64>>; BINS],
    offset: Vector3<f64>,
    /// The scale and cross-axis correction `I − E` (symmetric E), applied after the offset.
    scale: Matrix3<f64>,
    still_error_g: Option<f64>,
}

impl Default for AccelOffset {
    fn default() -> Self {
        AccelOffset {
            window: Vec::new(),
            mag_window: Vec::new(),
            window_s: 0.0,
            bins: [None; BINS],
            offset: Vector3::zeros(),
            scale: Matrix3::identity(),
            still_error_g: None,
        }
    }
}

/// The bin of a direction: the nearest of the 26 cube directions.
pub(super) fn bin_of(v: &Vector3<f64>) -> usize {
    let mut best = (0, f64::NEG_INFINITY);
    let mut k = 0;
    for i in -1i32..=1 {
        for j in -1i32..=1 {
            for l in -1i32..=1 {
                if (i, j, l) == (0, 0, 0) {
                    continue;
                }
                let d = Vector3::new(f64::from(i), f64::from(j), f64::from(l)).normalize();
                let c = d.dot(v);
                if c > best.1 {
                    best = (k, c);
                }
                k += 1;
            }
        }
    }
    best.0
}

impl AccelOffset {
    /// No still reading yet: a zero offset.
    pub fn new() -> Self {
        AccelOffset::default()
    }

    /// The current estimate, g, in the sensor's axes: subtract it from the readings.
    pub fn offset_g(&self) -> Vector3<f64> {
        self.offset
    }

    /// A reading (g, sensor axes) with the estimate taken off.
    pub fn correct(&self, accel_g: &Vector3<f64>) -> Vector3<f64> {
        self.scale * (accel_g - self.offset)
    }

    /// The scale and cross-axis correction applied after the offset (identity before a fit).
    pub fn scale_correction(&self) -> Matrix3<f64> {
        self.scale
    }

    /// How far the latest still window's strength, with the estimate taken off, was from 1 g,
    /// g; `None` before one. Beyond a few hundredths the offset is larger than the estimate can
    /// take ([`MAX_OFFSET_G`]): the glove was far from level when it was switched on.
    pub fn still_strength_error_g(&self) -> Option<f64> {
        self.still_error_g
    }

    /// Whether a still pose has been seen with gravity's reaction (what a still accelerometer
    /// reads: up) in the direction bin of `up_sensor` (sensor axes): within about 20° of it for
    /// an axis.
    pub fn seen_up(&self, up_sensor: &Vector3<f64>) -> bool {
        self.bins[bin_of(up_sensor)].is_some()
    }

    /// Still poses seen, in distinct directions.
    pub fn directions(&self) -> usize {
        self.bins.iter().flatten().count()
    }

    /// One raw sample (accelerometer g, gyroscope °/s, sensor axes) and its step, seconds. A
    /// sample lost before it or a moving one ends the current window.
    pub fn push(
        &mut self,
        accel_g: &Vector3<f64>,
        gyro_dps: &Vector3<f64>,
        dt_s: f64,
        lost_before: u32,
    ) {
        self.push_with_mag(accel_g, gyro_dps, None, dt_s, lost_before);
    }

    /// [`AccelOffset::push`] with the sample's magnetometer reading (mG, sensor axes): a still
    /// window that the estimate took returns its raw means, the magnetometer's when every
    /// sample of it brought a finite reading.
    pub fn push_with_mag(
        &mut self,
        accel_g: &Vector3<f64>,
        gyro_dps: &Vector3<f64>,
        mag_mg: Option<&Vector3<f64>>,
        dt_s: f64,
        lost_before: u32,
    ) -> Option<StillMean> {
        let usable = accel_g.iter().all(|x| x.is_finite())
            && gyro_dps.iter().all(|x| x.is_finite())
            && gyro_dps.norm() <= STILL_RATE_DPS
            && dt_s.is_finite()
            && dt_s > 0.0;
        if !usable || lost_before > 0 {
            self.window.clear();
            self.mag_window.clear();
            self.window_s = 0.0;
            if !usable {
                return None;
            }
        }
        self.window.push(*accel_g);
        if let Some(m) = mag_mg.filter(|m| m.iter().all(|x| x.is_finite())) {
            self.mag_window.push(*m);
        }
        // The first sample's step lies before the window.
        if self.window.len() > 1 {
            self.window_s += dt_s;
        }
        if self.window_s < STILL_S {
            return None;
        }
        let mean = self.window.iter().sum::<Vector3<f64>>() / self.window.len() as f64;
        let spread = self
            .window
            .iter()
            .map(|a| (a - mean).norm())
            .fold(0.0, f64::max);
        let mag_mg = (self.mag_window.len() == self.window.len())
            .then(|| self.mag_window.iter().sum::<Vector3<f64>>() / self.mag_window.len() as f64);
        self.window.clear();
        self.mag_window.clear();
        self.window_s = 0.0;
        if spread > STILL_SPREAD_G {
            return None;
        }
        if (mean.norm() - 1.0).abs() > MAX_OFFSET_G {
            // Not an offset of this kind: the glove was switched on far from level.
            self.still_error_g = Some(self.correct(&mean).norm() - 1.0);
            return None;
        }
        self.bins[bin_of(&mean)] = Some(mean);
        let (offset, scale) = self.fit();
        let finite = offset.iter().chain(scale.iter()).all(|x| x.is_finite());
        if finite && offset.norm() <= MAX_OFFSET_G {
            self.offset = offset;
            self.scale = scale;
        }
        self.still_error_g = Some(self.correct(&mean).norm() - 1.0);
        Some(StillMean {
            accel_g: mean,
            mag_mg,
        })
    }

    /// Gauss–Newton on `Σ (|(I − E)(m − b)| − 1)² / σ² + Σ (p / σ_p)²` over the bins and the
    /// power-on pose (m = ẑ, σ = [`POWER_ON_NOISE_G`]), for the offset b and the symmetric scale
    /// and cross-axis error E (p: their 9 parameters), from zero.
    fn fit(&self) -> (Vector3<f64>, Matrix3<f64>) {
        let prior_sigma = [
            PRIOR_G,
            PRIOR_G,
            PRIOR_G,
            SCALE_PRIOR,
            SCALE_PRIOR,
            SCALE_PRIOR,
            CROSS_PRIOR,
            CROSS_PRIOR,
            CROSS_PRIOR,
        ];
        // E = Σ p[3 + k]·basis(k): three scale terms, then the three symmetric cross terms.
        let basis = |k: usize| -> Matrix3<f64> {
            let (i, j) = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)][k];
            let mut m = Matrix3::zeros();
            m[(i, j)] = 1.0;
            m[(j, i)] = 1.0;
            m
        };
        let mut p = SVector::<f64, 9>::zeros();
        for _ in 0..8 {
            let b = Vector3::new(p[0], p[1], p[2]);
            let e: Matrix3<f64> = (0..6).map(|k| basis(k) * p[3 + k]).sum();
            let corr = Matrix3::identity() - e;
            let mut h = SMatrix::<f64, 9, 9>::zeros();
            let mut g = SVector::<f64, 9>::zeros();
            for i in 0..9 {
                let w = (STILL_NOISE_G / prior_sigma[i]).powi(2);
                h[(i, i)] = w;
                g[i] = w * p[i];
            }
            // The power-on pose: a still mean that the glove's calibration made read 1 g on z.
            let power_on = (Vector3::z(), (STILL_NOISE_G / POWER_ON_NOISE_G).powi(2));
            let bins = self.bins.iter().flatten().map(|m| (*m, 1.0));
            for (m, weight) in bins.chain([power_on]) {
                let d = m - b;
                let c = corr * d;
                let n = c.norm();
                if n <= 0.0 {
                    continue;
                }
                let u = c / n;
                let mut j = SVector::<f64, 9>::zeros();
                let jb = -(corr.transpose() * u);
                j[0] = jb.x;
                j[1] = jb.y;
                j[2] = jb.z;
                for k in 0..6 {
                    j[3 + k] = -u.dot(&(basis(k) * d));
                }
                h += j * j.transpose() * weight;
                g += j * (n - 1.0) * weight;
            }
            let Some(step) = h.try_inverse().map(|inv| -(inv * g)) else {
                break;
            };
            p += step;
            if step.norm() < 1e-7 {
                break;
            }
        }
        let b = Vector3::new(p[0], p[1], p[2]);
        let e: Matrix3<f64> = (0..6).map(|k| basis(k) * p[3 + k]).sum();
        (b, Matrix3::identity() - e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    const DT: f64 = 1.0 / 22.0;
    /// Samples of a still window at 22 Hz.
    const WINDOW: usize = (STILL_S / DT) as usize + 1;

    /// The offset the glove's power-on calibration leaves on a board tilted by `tilt_deg` (about
    /// x, then y) with the sensitivity `a`: the readings are then `a·up + offset`, and read ẑ
    /// at the power-on pose.
    fn glove_offset(tilt_deg: (f64, f64), a: &Matrix3<f64>) -> Vector3<f64> {
        let (rx, ry) = tilt_deg;
        let up0 =
            UnitQuaternion::from_euler_angles(rx.to_radians(), ry.to_radians(), 0.0) * Vector3::z();
        Vector3::z() - a * up0
    }

    /// Still windows of an IMU with `offset` in the poses whose gravity directions are `ups`.
    fn hold_poses(est: &mut AccelOffset, offset: Vector3<f64>, ups: &[Vector3<f64>]) {
        hold_poses_with(est, &Matrix3::identity(), offset, ups);
    }

    /// [`hold_poses`] with the sensitivity `a`.
    fn hold_poses_with(
        est: &mut AccelOffset,
        a: &Matrix3<f64>,
        offset: Vector3<f64>,
        ups: &[Vector3<f64>],
    ) {
        for up in ups {
            for _ in 0..=WINDOW {
                est.push(&(a * up.normalize() + offset), &Vector3::zeros(), DT, 0);
            }
        }
    }

    #[test]
    fn one_pose_sees_only_the_part_along_gravity() {
        let mut est = AccelOffset::new();
        let offset = glove_offset((2.0, -1.5), &Matrix3::identity());
        assert!(offset.x.abs() > 0.02 && offset.y.abs() > 0.03, "{offset}");
        // On its side (x up): the x part shows, y does not, and z is the power-on pose's.
        hold_poses(&mut est, offset, &[Vector3::x()]);
        let b = est.offset_g();
        assert!((b.x - offset.x).abs() < 3e-3, "{b} for {offset}");
        assert!(
            b.y.abs() < 1e-3 && (b.z - offset.z).abs() < 1e-3,
            "{b} for {offset}"
        );
    }

    #[test]
    fn the_power_on_pose_tells_an_offset_from_a_scale_error_with_one_pose_upside_down() {
        // Level at power-on with the z sensitivity 2 % high: the calibration leaves −0.02 g on z,
        // and upside down the IMU reads 1.04 g. The power-on pose, which read 1 g upright, tells
        // how much of that is offset and how much scale.
        let a = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 1.02));
        let offset = glove_offset((0.0, 0.0), &a);
        let mut est = AccelOffset::new();
        hold_poses_with(&mut est, &a, offset, &[-Vector3::z()]);
        for up in [-Vector3::z(), Vector3::z()] {
            let c = est.correct(&(a * up + offset));
            assert!((c.norm() - 1.0).abs() < 2e-3, "{c} for {up}");
        }
    }

    #[test]
    fn poses_in_several_directions_find_the_offset() {
        let mut est = AccelOffset::new();
        let offset = glove_offset((1.2, 1.7), &Matrix3::identity());
        let ups: Vec<Vector3<f64>> = [
            (0.0, 0.0),
            (70.0, 0.0),
            (-60.0, 0.0),
            (0.0, 80.0),
            (0.0, -50.0),
        ]
        .iter()
        .map(|&(rx, ry): &(f64, f64)| {
            UnitQuaternion::from_euler_angles(rx.to_radians(), ry.to_radians(), 0.0) * Vector3::z()
        })
        .collect();
        hold_poses(&mut est, offset, &ups);
        assert!(est.directions() >= 4);
        let b = est.offset_g();
        assert!((b - offset).norm() < 0.006, "{b} for {offset}");
    }

    proptest::proptest! {
        /// Whatever the still poses, the estimate leaves less offset than there was, and it is
        /// never more than the largest one applied.
        #[test]
        fn still_poses_never_make_the_offset_worse(
            rx in -2.5f64..2.5,
            ry in -2.5f64..2.5,
            turns in proptest::collection::vec((-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0), 3..8),
        ) {
            let offset = glove_offset((rx, ry), &Matrix3::identity());
            let ups: Vec<Vector3<f64>> = turns
                .iter()
                .map(|&(x, y, z)| UnitQuaternion::from_scaled_axis(Vector3::new(x, y, z) * 1.5) * Vector3::z())
                .collect();
            let mut est = AccelOffset::new();
            hold_poses(&mut est, offset, &ups);
            let b = est.offset_g();
            proptest::prop_assert!(b.norm() <= MAX_OFFSET_G);
            proptest::prop_assert!((b - offset).norm() <= offset.norm() + 1e-3, "{} for {}", b, offset);
        }
    }

    #[test]
    fn a_six_position_tour_finds_the_offset_but_for_the_priors_pull() {
        let mut est = AccelOffset::new();
        let offset = glove_offset((-1.2, -1.7), &Matrix3::identity());
        let ups = [
            Vector3::x(),
            -Vector3::x(),
            Vector3::y(),
            -Vector3::y(),
            Vector3::z(),
            -Vector3::z(),
        ];
        hold_poses(&mut est, offset, &ups);
        assert_eq!(est.directions(), 6);
        let b = est.offset_g();
        assert!(
            (b - offset).norm() < 0.1 * offset.norm(),
            "{b} for {offset}"
        );
    }

    #[test]
    fn a_tour_of_faces_and_corners_finds_scale_and_cross_axis_errors_too() {
        // Symmetric scale and cross-axis errors within the datasheet's tolerances.
        let sensitivity = Matrix3::new(
            1.02, 0.008, -0.005, 0.008, 0.985, 0.006, -0.005, 0.006, 1.01,
        );
        let offset = glove_offset((1.7, -1.2), &sensitivity);
        let mut est = AccelOffset::new();
        let mut ups = Vec::new();
        for i in -1i32..=1 {
            for j in -1i32..=1 {
                for k in -1i32..=1 {
                    if (i, j, k) != (0, 0, 0)
                        && (i * j * k != 0 || i.abs() + j.abs() + k.abs() == 1)
                    {
                        ups.push(
                            Vector3::new(f64::from(i), f64::from(j), f64::from(k)).normalize(),
                        );
                    }
                }
            }
        }
        assert_eq!(ups.len(), 14);
        for up in &ups {
            for _ in 0..=WINDOW {
                est.push(&(sensitivity * up + offset), &Vector3::zeros(), DT, 0);
            }
        }
        assert!(
            (est.offset_g() - offset).norm() < 0.002,
            "{}",
            est.offset_g()
        );
        let left = est.scale_correction() * sensitivity - Matrix3::identity();
        assert!(left.abs().max() < 0.002, "{left}");
        // Every pose reads 1 g and points where gravity does, within a few hundredths of a degree.
        for up in &ups {
            let c = est.correct(&(sensitivity * up + offset));
            assert!((c.norm() - 1.0).abs() < 1e-3);
            assert!(
                c.angle(up).to_degrees() < 0.15,
                "{}",
                c.angle(up).to_degrees()
            );
        }
    }

    #[test]
    fn motion_and_lost_frames_end_a_window_and_wild_readings_are_refused() {
        let mut est = AccelOffset::new();
        // Turning: nothing is taken.
        for _ in 0..3 * WINDOW {
            est.push(
                &Vector3::new(0.0, 0.05, 1.0),
                &Vector3::new(0.0, 0.0, 20.0),
                DT,
                0,
            );
        }
        assert_eq!(est.directions(), 0);
        // A frame lost in every window: never a full window.
        for k in 0..3 * WINDOW {
            est.push(&Vector3::z(), &Vector3::zeros(), DT, u32::from(k % 8 == 7));
        }
        assert_eq!(est.directions(), 0);
        // Shaking (a spread of 0.1 g), or a strength 30 % off: not an offset.
        for k in 0..=WINDOW {
            let shake = if k % 2 == 0 { 0.1 } else { -0.1 };
            est.push(&Vector3::new(shake, 0.0, 1.0), &Vector3::zeros(), DT, 0);
        }
        assert_eq!(est.still_strength_error_g(), None);
        // (A turn first: the shaking's last samples would start the next window.)
        est.push(&Vector3::z(), &Vector3::new(20.0, 0.0, 0.0), DT, 0);
        for _ in 0..=WINDOW {
            est.push(&Vector3::new(0.0, 0.0, 1.3), &Vector3::zeros(), DT, 0);
        }
        assert_eq!(est.directions(), 0);
        // Not taken, but said: the glove was far from level at power-on.
        let e = est.still_strength_error_g().unwrap();
        assert!((e - 0.3).abs() < 1e-9, "{e}");
        assert_eq!(est.offset_g(), Vector3::zeros());
        for _ in 0..=WINDOW {
            est.push(&Vector3::new(f64::NAN, 0.0, 1.0), &Vector3::zeros(), DT, 0);
        }
        assert_eq!(est.offset_g(), Vector3::zeros());
    }
}
