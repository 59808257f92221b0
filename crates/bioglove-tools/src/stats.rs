//! Small statistics shared by the offline tools: RMSE, maximum absolute error, moving averages,
//! Bland-Altman agreement and the "closest to the origin" rule of the thesis's gain study.
//!
//! Everything takes plain slices of `f64` and returns `None` (or an empty result) for empty or
//! mismatched input instead of panicking, so the tools can report a clear error.

use serde::Serialize;

/// Wraps an angle in degrees into (−180°, 180°].
pub fn wrap_deg(angle_deg: f64) -> f64 {
    let mut a = angle_deg % 360.0;
    if a <= -180.0 {
        a += 360.0;
    } else if a > 180.0 {
        a -= 360.0;
    }
    a
}

/// Arithmetic mean, `None` for an empty slice.
pub fn mean(values: &[f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    Some(values.iter().sum::<f64>() / values.len() as f64)
}

/// Sample standard deviation (n − 1 in the denominator), `None` below two values.
pub fn sample_sd(values: &[f64]) -> Option<f64> {
    if values.len() < 2 {
        return None;
    }
    let m = mean(values)?;
    let ss: f64 = values.iter().map(|v| (v - m) * (v - m)).sum();
    Some((ss / (values.len() - 1) as f64).sqrt())
}

/// Root-mean-square of a series of errors, `None` for an empty slice.
pub fn rmse(errors: &[f64]) -> Option<f64> {
    if errors.is_empty() {
        return None;
    }
    Some((errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt())
}

/// Root-mean-square difference of two paired series, `None` when they are empty or of
/// different lengths.
pub fn rmse_between(estimate: &[f64], truth: &[f64]) -> Option<f64> {
    if estimate.len() != truth.len() || estimate.is_empty() {
        return None;
    }
    let ss: f64 = estimate
        .iter()
        .zip(truth)
        .map(|(e, t)| (e - t) * (e - t))
        .sum();
    Some((ss / estimate.len() as f64).sqrt())
}

/// Largest absolute value, `None` for an empty slice.
pub fn max_abs(values: &[f64]) -> Option<f64> {
    values
        .iter()
        .map(|v| v.abs())
        .fold(None, |acc, v| Some(acc.map_or(v, |a: f64| a.max(v))))
}

/// Centred moving average over `window` samples (an odd window is centred exactly; an even
/// one leans one sample toward the past). Near the ends the window shrinks to the samples that
/// exist, so the output has the input's length. This is R's `stats::filter(x, rep(1/n, n))`
/// (the default `sides = 2`, the thesis's tool) except that R leaves the ends as `NA`.
/// A window of 0 or 1 returns the input unchanged.
pub fn moving_average(values: &[f64], window: usize) -> Vec<f64> {
    centred_window(values, window, |slice, _| {
        slice.iter().sum::<f64>() / slice.len() as f64
    })
}

/// [`moving_average`] for angles in degrees: each window is averaged around its centre sample
/// on the circle, so a series crossing ±180° averages to ±180°, not to 0°. Output wrapped into
/// (−180°, 180°].
pub fn moving_average_deg(values_deg: &[f64], window: usize) -> Vec<f64> {
    centred_window(values_deg, window, |slice, centre| {
        let offset: f64 =
            slice.iter().map(|v| wrap_deg(v - centre)).sum::<f64>() / slice.len() as f64;
        wrap_deg(centre + offset)
    })
}

fn centred_window(values: &[f64], window: usize, f: impl Fn(&[f64], f64) -> f64) -> Vec<f64> {
    if window <= 1 {
        return values.to_vec();
    }
    let before = (window - 1).div_ceil(2);
    let after = window - 1 - before;
    (0..values.len())
        .map(|i| {
            let lo = i.saturating_sub(before);
            let hi = (i + after + 1).min(values.len());
            f(&values[lo..hi], values[i])
        })
        .collect()
}

/// Bland-Altman agreement between two paired measurements (Giavarina 2015, the thesis's
/// reference \[152\]): differences are `a − b`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BlandAltman {
    /// Number of pairs.
    pub n: usize,
    /// Mean difference (the bias), same unit as the inputs.
    pub mean_diff: f64,
    /// Sample standard deviation of the differences.
    pub sd_diff: f64,
    /// Lower limit of agreement, mean − 1.96 SD.
    pub lower_limit: f64,
    /// Upper limit of agreement, mean + 1.96 SD.
    pub upper_limit: f64,
}

impl BlandAltman {
    /// Agreement statistics for paired series `a` and `b`; `None` when their lengths differ or
    /// fewer than two pairs exist.
    pub fn new(a: &[f64], b: &[f64]) -> Option<BlandAltman> {
        if a.len() != b.len() {
            return None;
        }
        let diffs: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
        BlandAltman::from_differences(&diffs)
    }

    /// Agreement statistics from precomputed differences (useful for angles, whose differences
    /// must be wrapped first); `None` below two values.
    pub fn from_differences(diffs: &[f64]) -> Option<BlandAltman> {
        let mean_diff = mean(diffs)?;
        let sd_diff = sample_sd(diffs)?;
        Some(BlandAltman {
            n: diffs.len(),
            mean_diff,
            sd_diff,
            lower_limit: mean_diff - 1.96 * sd_diff,
            upper_limit: mean_diff + 1.96 * sd_diff,
        })
    }
}

/// Index of the point closest to the origin (Euclidean norm), the thesis's rule for a global
/// gain from per-angle RMSE curves. Points containing a non-finite coordinate are skipped;
/// `None` when no point is left. Ties go to the first point.
pub fn closest_to_origin<P: AsRef<[f64]>>(points: &[P]) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for (i, p) in points.iter().enumerate() {
        let p = p.as_ref();
        if p.iter().any(|c| !c.is_finite()) {
            continue;
        }
        let d2: f64 = p.iter().map(|c| c * c).sum();
        if best.is_none_or(|(_, b)| d2 < b) {
            best = Some((i, d2));
        }
    }
    best.map(|(i, _)| i)
}

/// Index of the smallest finite value, `None` when there is none. Ties go to the first.
pub fn argmin(values: &[f64]) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for (i, &v) in values.iter().enumerate() {
        if v.is_finite() && best.is_none_or(|(_, b)| v < b) {
            best = Some((i, v));
        }
    }
    best.map(|(i, _)| i)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_keeps_the_half_open_interval() {
        assert_eq!(wrap_deg(180.0), 180.0);
        assert_eq!(wrap_deg(-180.0), 180.0);
        assert!((wrap_deg(190.0) + 170.0).abs() < 1e-12);
        assert!((wrap_deg(-190.0) - 170.0).abs() < 1e-12);
        assert!((wrap_deg(725.0) - 5.0).abs() < 1e-12);
        assert_eq!(wrap_deg(0.0), 0.0);
    }

    #[test]
    fn rmse_of_a_planted_constant_and_alternating_error() {
        // A constant 2° error has RMSE 2; ±3 alternating has RMSE 3 but mean 0.
        assert!((rmse(&[2.0; 10]).unwrap() - 2.0).abs() < 1e-12);
        let alt: Vec<f64> = (0..10)
            .map(|i| if i % 2 == 0 { 3.0 } else { -3.0 })
            .collect();
        assert!((rmse(&alt).unwrap() - 3.0).abs() < 1e-12);
        assert!(mean(&alt).unwrap().abs() < 1e-12);
        assert_eq!(rmse(&[]), None);
        let truth = [1.0, 2.0, 3.0, 4.0];
        let est = [1.0, 2.0, 3.0, 8.0];
        assert!((rmse_between(&est, &truth).unwrap() - 2.0).abs() < 1e-12);
        assert_eq!(rmse_between(&est, &truth[..3]), None);
        assert_eq!(max_abs(&[1.0, -5.0, 2.0]), Some(5.0));
        assert_eq!(max_abs(&[]), None);
    }

    #[test]
    fn moving_average_of_three_smooths_and_keeps_length() {
        let x = [0.0, 3.0, 0.0, 3.0, 0.0];
        let y = moving_average(&x, 3);
        assert_eq!(y.len(), 5);
        assert!((y[0] - 1.5).abs() < 1e-12); // ends shrink to two samples
        assert!((y[1] - 1.0).abs() < 1e-12);
        assert!((y[2] - 2.0).abs() < 1e-12);
        assert!((y[4] - 1.5).abs() < 1e-12);
        // A linear ramp is left unchanged inside by a centred window.
        let ramp: Vec<f64> = (0..10).map(f64::from).collect();
        let r = moving_average(&ramp, 3);
        assert!(
            r[1..9]
                .iter()
                .zip(&ramp[1..9])
                .all(|(a, b)| (a - b).abs() < 1e-12)
        );
        assert_eq!(moving_average(&x, 1), x.to_vec());
        assert!(moving_average(&[], 3).is_empty());
    }

    #[test]
    fn moving_average_of_angles_handles_the_wrap() {
        let x = [179.0, -179.0, 179.0];
        let y = moving_average_deg(&x, 3);
        // Averaged on the circle every window stays near ±180°; a plain average would give
        // values near 0° (e.g. (179 − 179 + 179) / 3 ≈ 60° for the centre).
        assert!(y.iter().all(|v| v.abs() > 178.0), "{y:?}");
        let plain = [10.0, 20.0, 30.0];
        assert!((moving_average_deg(&plain, 3)[1] - 20.0).abs() < 1e-12);
    }

    #[test]
    fn bland_altman_recovers_a_planted_bias_and_spread() {
        // b = a + 1 ± 2 alternating: differences a − b = −1 ∓ 2 → mean −1, SD ≈ 2.
        let a: Vec<f64> = (0..1000).map(|i| f64::from(i) * 0.1).collect();
        let b: Vec<f64> = a
            .iter()
            .enumerate()
            .map(|(i, v)| v + 1.0 + if i % 2 == 0 { 2.0 } else { -2.0 })
            .collect();
        let ba = BlandAltman::new(&a, &b).unwrap();
        assert_eq!(ba.n, 1000);
        assert!((ba.mean_diff + 1.0).abs() < 1e-9);
        assert!((ba.sd_diff - 2.0).abs() < 0.01);
        assert!((ba.upper_limit - (ba.mean_diff + 1.96 * ba.sd_diff)).abs() < 1e-12);
        assert!((ba.lower_limit - (ba.mean_diff - 1.96 * ba.sd_diff)).abs() < 1e-12);
        // The sample SD (n − 1), not the population SD: ±1 around 0 over four pairs.
        let ba = BlandAltman::from_differences(&[1.0, -1.0, 1.0, -1.0]).unwrap();
        assert_eq!(ba.mean_diff, 0.0);
        assert!((ba.sd_diff - (4.0f64 / 3.0).sqrt()).abs() < 1e-12, "{ba:?}");
        assert!((ba.upper_limit - 1.96 * (4.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert_eq!(BlandAltman::new(&a, &b[..10]), None);
        assert_eq!(BlandAltman::from_differences(&[1.0]), None);
    }

    #[test]
    fn closest_to_origin_picks_the_balanced_point() {
        // Point 1 has the best first coordinate, point 2 the best second; point 0 is balanced.
        let pts = [[1.0, 1.0], [0.1, 3.0], [3.0, 0.1], [f64::NAN, 0.0]];
        assert_eq!(closest_to_origin(&pts), Some(0));
        // Euclidean, not the sum of the coordinates: (0.8, 0.8) is nearer than (1.5, 0) though
        // its sum is larger.
        assert_eq!(closest_to_origin(&[[1.5, 0.0], [0.8, 0.8]]), Some(1));
        let none: [[f64; 2]; 1] = [[f64::INFINITY, 0.0]];
        assert_eq!(closest_to_origin(&none), None);
        assert_eq!(argmin(&[3.0, f64::NAN, 1.0, 1.0]), Some(2));
        assert_eq!(argmin(&[]), None);
    }
}
