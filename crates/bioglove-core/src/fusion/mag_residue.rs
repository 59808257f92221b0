//! The magnetometer's hard-iron residue that the glove's `cal` leaves, estimated from still poses
//! in many directions (the glove check).
//!
//! `cal` takes the mid-point of each axis's minimum and maximum while the clinician waves the
//! glove (SPEC §2); what it misses stays in every reading as a constant vector h in the sensor's
//! axes, about 10 mG per axis in the simulator's MPU-9250 (`bioglove_sim::SensorModel`). Against
//! the simulator's horizontal field of 240 mG (480 mG at 60° dip) that turns each IMU's heading
//! by up to a few degrees, differently in each pose, and the wrist's relative heading with it.
//! `bench sim --seeds 6 --still-poses --no-mag-residue`, ideal conditions: 160 rows over the
//! targets, 106 with the simulator's hard-iron residue taken away (soft iron left as drawn): it
//! was the largest error left after the glove check. With this estimate (`--still-poses`): 79;
//! after the mounting calibration 150 → 123. Without the check no scenario of the library shows
//! enough directions, and the figures do not change.
//!
//! In a uniform field that does not change, a still IMU reads the same field whatever its pose:
//! the same strength B, and the same component V along the vertical that the accelerometer shows.
//! So each still mean m with "up" u (the accelerometer's reading with its own estimate taken off,
//! [`super::accel_offset`]) gives two equations, `|m − h| = B` and `(m − h)·u = V`, and poses in
//! several directions give h; its heading is not needed, so the gyroscopes' drift between the
//! poses does not enter. Still means are binned by the direction of up (26 cube
//! directions, the latest in each), and the least-squares fit (h with a Gaussian prior
//! [`PRIOR_MG`], B and V free) is taken only when
//! - its poses see every component of h: the fit's standard deviation of h in every direction is
//!   at most [`MAX_SIGMA_MG`] (rotations about one axis, such as a forearm that only rolls, leave
//!   the component along it unseen);
//! - they fit: the RMS residual is at most [`MAX_RESIDUAL_MG`]. A field that varies from place to
//!   place (a steel object near the limb) or changes between the poses breaks the equations; a
//!   uniform disturbance that stays through the poses does not, and does not bias h either;
//! - and h is at most [`MAX_RESIDUE_MG`].
//!
//! The estimate is taken off every reading from then on, before the tracker's gate and filter.
//! Estimation stops when the session starts a mounting calibration (its neutral pose measures the
//! field's relative-heading bias through the correction of that moment, which must not change
//! after it; [`MagResidue::freeze`]). A new `cal` makes it start over ([`MagResidue::forget`]; the
//! session does at `ACK2` for the hand and `ACK3` for the forearm).

use nalgebra::{Matrix3, SMatrix, SVector, SymmetricEigen, Vector3};

use super::accel_offset::{AccelOffset, BINS, StillMean, bin_of};

/// Standard deviation of the hard-iron residue before any still pose, per axis, mG: the
/// simulator's `cal` residue (10 mG) with margin for a glove waved less than fully.
pub const PRIOR_MG: f64 = 15.0;
/// Standard deviation of one still mean's equations, mG: the magnetometer's noise over a window
/// (4 mG per reading, 15 readings), its soft iron (±2 % of a 500 mG field) and the tilt the
/// accelerometer leaves in V (a few tenths of a degree).
pub const MEASUREMENT_MG: f64 = 3.0;
/// Largest standard deviation of the fitted h in any direction for it to be taken, mG.
pub const MAX_SIGMA_MG: f64 = 5.0;
/// Largest RMS residual of the fit's equations for it to be taken, mG.
pub const MAX_RESIDUAL_MG: f64 = 6.0;
/// Largest residue taken, mG: beyond it `cal` did not run or the field was not the room's.
pub const MAX_RESIDUE_MG: f64 = 60.0;

/// The hard-iron residue estimate of one IMU; see the module docs.
#[derive(Debug, Clone, PartialEq)]
pub struct MagResidue {
    /// Per direction bin of up, the latest still means (raw accelerometer g, magnetometer mG).
    bins: [Option<(Vector3<f64>, Vector3<f64>)>; BINS],
    estimate: Option<Vector3<f64>>,
    frozen: bool,
}

impl Default for MagResidue {
    fn default() -> Self {
        MagResidue {
            bins: [None; BINS],
            estimate: None,
            frozen: false,
        }
    }
}

/// A fit of h, B and V with its quality.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Fit {
    residue_mg: Vector3<f64>,
    /// Largest standard deviation of h in any direction, mG.
    sigma_mg: f64,
    /// RMS of the equations' residuals, mG.
    residual_mg: f64,
}

impl MagResidue {
    /// No still pose yet: no estimate.
    pub fn new() -> Self {
        MagResidue::default()
    }

    /// The residue taken off the readings (mG, sensor axes); `None` until a fit was taken.
    pub fn estimate_mg(&self) -> Option<Vector3<f64>> {
        self.estimate
    }

    /// A reading (mG, sensor axes) with the estimate taken off.
    pub fn correct(&self, mag_mg: &Vector3<f64>) -> Vector3<f64> {
        mag_mg - self.estimate.unwrap_or_else(Vector3::zeros)
    }

    /// Stops the estimation: the current estimate (or none) stays.
    pub fn freeze(&mut self) {
        self.frozen = true;
    }

    /// Forgets the estimate and the poses behind it: the glove's `cal` changed the bias it
    /// subtracts. A frozen estimation stays frozen.
    pub fn forget(&mut self) {
        *self = MagResidue {
            frozen: self.frozen,
            ..MagResidue::default()
        };
    }

    /// Whether [`MagResidue::freeze`] stopped it.
    pub fn is_frozen(&self) -> bool {
        self.frozen
    }

    /// A still window's means; `accel` is the same IMU's accelerometer estimate, whose current
    /// correction gives every pose's up.
    pub fn push_still(&mut self, mean: &StillMean, accel: &AccelOffset) {
        let Some(mag) = mean.mag_mg else {
            return;
        };
        if self.frozen || !mag.iter().all(|x| x.is_finite()) {
            return;
        }
        self.bins[bin_of(&mean.accel_g)] = Some((mean.accel_g, mag));
        if let Some(fit) = self.fit(accel) {
            let taken = fit.sigma_mg <= MAX_SIGMA_MG
                && fit.residual_mg <= MAX_RESIDUAL_MG
                && fit.residue_mg.norm() <= MAX_RESIDUE_MG;
            if taken {
                self.estimate = Some(fit.residue_mg);
            }
        }
    }

    /// Gauss–Newton on `Σ (|m − h| − B)² + ((m − h)·u − V)²` over the bins, with the prior on h,
    /// from h = 0; `None` with fewer than three poses or a singular system.
    fn fit(&self, accel: &AccelOffset) -> Option<Fit> {
        let poses: Vec<(Vector3<f64>, Vector3<f64>)> = self
            .bins
            .iter()
            .flatten()
            .filter_map(|(a, m)| {
                let up = accel.correct(a);
                (up.norm() > 0.5).then(|| (up.normalize(), *m))
            })
            .collect();
        if poses.len() < 3 {
            return None;
        }
        let n = poses.len() as f64;
        // p = (h, B, V).
        let mut p = SVector::<f64, 5>::zeros();
        p[3] = poses.iter().map(|(_, m)| m.norm()).sum::<f64>() / n;
        p[4] = poses.iter().map(|(u, m)| m.dot(u)).sum::<f64>() / n;
        let prior = (MEASUREMENT_MG / PRIOR_MG).powi(2);
        let mut normal = SMatrix::<f64, 5, 5>::zeros();
        for _ in 0..8 {
            let h = Vector3::new(p[0], p[1], p[2]);
            normal = SMatrix::<f64, 5, 5>::zeros();
            let mut g = SVector::<f64, 5>::zeros();
            for i in 0..3 {
                normal[(i, i)] = prior;
                g[i] = prior * p[i];
            }
            for (u, m) in &poses {
                let d = m - h;
                let len = d.norm();
                if len <= 0.0 {
                    return None;
                }
                let along = -d / len;
                let strength = SVector::<f64, 5>::new(along.x, along.y, along.z, -1.0, 0.0);
                let vertical = SVector::<f64, 5>::new(-u.x, -u.y, -u.z, 0.0, -1.0);
                for (j, r) in [(strength, len - p[3]), (vertical, d.dot(u) - p[4])] {
                    normal += j * j.transpose();
                    g += j * r;
                }
            }
            let step = -(normal.try_inverse()? * g);
            p += step;
            if step.norm() < 1e-6 {
                break;
            }
        }
        let h = Vector3::new(p[0], p[1], p[2]);
        let sum_sq: f64 = poses
            .iter()
            .map(|(u, m)| {
                let d = m - h;
                (d.norm() - p[3]).powi(2) + (d.dot(u) - p[4]).powi(2)
            })
            .sum();
        let covariance: Matrix3<f64> =
            normal.try_inverse()?.fixed_view::<3, 3>(0, 0) * MEASUREMENT_MG.powi(2);
        let largest = SymmetricEigen::new(covariance).eigenvalues.max();
        let fit = Fit {
            residue_mg: h,
            sigma_mg: largest.max(0.0).sqrt(),
            residual_mg: (sum_sq / (2.0 * n)).sqrt(),
        };
        fit.residue_mg.iter().all(|x| x.is_finite()).then_some(fit)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    const DT: f64 = 1.0 / 22.0;
    /// Samples of a still window at 22 Hz.
    const WINDOW: usize = (super::super::accel_offset::STILL_S / DT) as usize + 2;
    /// A field of 480 mG with a dip of 60°, world axes (z up): its vertical part points down.
    fn earth() -> Vector3<f64> {
        let dip = 60f64.to_radians();
        Vector3::new(480.0 * dip.cos(), 0.0, -480.0 * dip.sin())
    }

    /// The six poses of the glove check as sensor-to-world rotations, a heading of 30°.
    fn check_poses() -> Vec<UnitQuaternion<f64>> {
        let heading = UnitQuaternion::from_euler_angles(0.0, 0.0, 30f64.to_radians());
        let q = |r: f64, p: f64| heading * UnitQuaternion::from_euler_angles(r, p, 0.0);
        use core::f64::consts::FRAC_PI_2 as H;
        vec![
            q(0.0, 0.0),
            q(H, 0.0),
            q(-H, 0.0),
            q(0.0, H),
            q(0.0, -H),
            q(2.0 * H, 0.0),
        ]
    }

    /// Still windows in `poses` of an IMU whose magnetometer adds `residue` to `field` (world).
    fn hold(
        est: &mut MagResidue,
        accel: &mut AccelOffset,
        poses: &[UnitQuaternion<f64>],
        field: impl Fn(usize) -> Vector3<f64>,
        residue: Vector3<f64>,
    ) {
        for (k, pose) in poses.iter().enumerate() {
            let up = pose.inverse() * Vector3::z();
            let mag = pose.inverse() * field(k) + residue;
            for _ in 0..WINDOW {
                let mean = accel.push_with_mag(&up, &Vector3::zeros(), Some(&mag), DT, 0);
                if let Some(mean) = mean {
                    est.push_still(&mean, accel);
                }
            }
        }
    }

    #[test]
    fn the_glove_checks_poses_show_the_residue() {
        let residue = Vector3::new(12.0, -8.0, 15.0);
        let (mut est, mut accel) = (MagResidue::new(), AccelOffset::new());
        hold(&mut est, &mut accel, &check_poses(), |_| earth(), residue);
        let h = est.estimate_mg().expect("six poses are enough");
        assert!((h - residue).norm() < 0.5, "{h} for {residue}");
        assert!((est.correct(&residue) - Vector3::zeros()).norm() < 0.5);
    }

    #[test]
    fn a_uniform_disturbance_through_the_poses_does_not_bias_it() {
        let residue = Vector3::new(-10.0, 6.0, 9.0);
        let field = earth() + Vector3::new(-80.0, 150.0, 40.0);
        let (mut est, mut accel) = (MagResidue::new(), AccelOffset::new());
        hold(&mut est, &mut accel, &check_poses(), |_| field, residue);
        let h = est.estimate_mg().expect("the field is uniform and steady");
        assert!((h - residue).norm() < 0.5, "{h} for {residue}");
    }

    #[test]
    fn a_forearm_that_only_rolls_gives_no_estimate() {
        // Roll about x only, x horizontal: the component along x stays unseen.
        let poses: Vec<_> = (0..6)
            .map(|k| UnitQuaternion::from_euler_angles(f64::from(k) * 1.0, 0.0, 0.3))
            .collect();
        let (mut est, mut accel) = (MagResidue::new(), AccelOffset::new());
        hold(
            &mut est,
            &mut accel,
            &poses,
            |_| earth(),
            Vector3::new(10.0, 5.0, -5.0),
        );
        assert_eq!(est.estimate_mg(), None);
    }

    #[test]
    fn a_field_that_changes_between_the_poses_is_refused() {
        // A steel object near the limb: each pose sees its own field.
        let bumps = [0.0, 60.0, -40.0, 90.0, -70.0, 30.0];
        let (mut est, mut accel) = (MagResidue::new(), AccelOffset::new());
        hold(
            &mut est,
            &mut accel,
            &check_poses(),
            |k| earth() + Vector3::new(bumps[k], -bumps[k] * 0.5, bumps[k] * 0.3),
            Vector3::new(10.0, 5.0, -5.0),
        );
        assert_eq!(est.estimate_mg(), None);
    }

    #[test]
    fn a_forgotten_estimate_starts_over_from_new_poses() {
        let (mut est, mut accel) = (MagResidue::new(), AccelOffset::new());
        let before = Vector3::new(12.0, -8.0, 15.0);
        hold(&mut est, &mut accel, &check_poses(), |_| earth(), before);
        est.forget();
        assert_eq!(est.estimate_mg(), None);
        // What `cal` stored anew leaves another residue; the old poses do not pull it back.
        let after = Vector3::new(-4.0, 9.0, -11.0);
        hold(&mut est, &mut accel, &check_poses(), |_| earth(), after);
        let h = est.estimate_mg().expect("six poses again");
        assert!((h - after).norm() < 0.5, "{h} for {after}");
    }

    #[test]
    fn a_frozen_estimate_takes_no_more_poses() {
        let (mut est, mut accel) = (MagResidue::new(), AccelOffset::new());
        est.freeze();
        hold(
            &mut est,
            &mut accel,
            &check_poses(),
            |_| earth(),
            Vector3::new(12.0, 0.0, 0.0),
        );
        assert!(est.is_frozen());
        assert_eq!(est.estimate_mg(), None);
    }
}
