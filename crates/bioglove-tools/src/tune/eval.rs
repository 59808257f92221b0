//! One grid point of the study: run a filter over the decoded samples of one IMU (with the
//! glove's other IMU alongside, as an evaluation session runs them) and compare its z-y-x
//! Tait-Bryan angles with the ground truth, the way the thesis did (SPEC §3).

use bioglove_core::euler::tait_bryan_zyx;
use bioglove_core::fusion::{FilterConfig, ImuTracker};
use bioglove_core::{DeviceProfile, ImuSample};
use serde::Serialize;

use crate::stats::{self, wrap_deg};

/// Names of the three compared angles, in the order used in every array here.
pub const ANGLES: [&str; 3] = ["roll", "pitch", "yaw"];

/// Window of the moving average the thesis tried (3 samples).
pub const MOVING_AVERAGE_WINDOW: usize = 3;

/// How the constant offset between estimate and truth is removed before scoring.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum OffsetMode {
    /// The thesis's rule: mean difference over the holds at the rest pose (its "0° steps"):
    /// static samples whose true angle is within 1° of its value in the first static hold.
    Rest,
    /// Mean difference over every static-hold sample.
    Static,
    /// Mean difference over every scored sample.
    All,
    /// No offset removal (simulated data share the filter's earth frame).
    None,
}

/// The decoded samples of one IMU with the truth at each sample.
#[derive(Debug, Clone)]
pub struct Dataset {
    /// That IMU's samples in arrival order.
    pub samples: Vec<ImuSample>,
    /// True roll, pitch, yaw of the IMU (deg) at each sample.
    pub truth_deg: Vec<[f64; 3]>,
    /// Whether each sample lies in a static hold.
    pub static_hold: Vec<bool>,
    /// Indices of the samples scored, ascending: the thesis dropped the first and last seconds of
    /// each recording.
    pub scored: Vec<usize>,
    /// Per angle, the samples whose difference sets the offset.
    pub offset_samples: [Vec<usize>; 3],
    /// Device profile the trackers use (axis mapping, fallback dt).
    pub profile: DeviceProfile,
    /// Per sample, the frames of this IMU lost just before it (the tracker's step spans them);
    /// empty: none known.
    pub lost_before: Vec<u32>,
    /// The glove's other IMU, whose tracker runs alongside as in an evaluation session (each
    /// tracker's magnetometer gate sees the other's latest field); `None`: this IMU alone.
    pub peer: Option<PeerSamples>,
}

/// The other IMU's samples of a recording, and where they fall among the studied IMU's.
#[derive(Debug, Clone, Default)]
pub struct PeerSamples {
    /// Its samples in arrival order.
    pub samples: Vec<ImuSample>,
    /// Per sample, its frames lost just before it (as [`Dataset::lost_before`]).
    pub lost_before: Vec<u32>,
    /// Per sample of the studied IMU, how many of these arrived before it.
    pub before: Vec<usize>,
}

impl Dataset {
    /// Builds the dataset: `trim_s` seconds dropped from both ends for scoring, offset samples
    /// chosen by `offset`. Errors when nothing is left to score.
    pub fn new(
        samples: Vec<ImuSample>,
        truth_deg: Vec<[f64; 3]>,
        static_hold: Vec<bool>,
        trim_s: f64,
        offset: OffsetMode,
        profile: DeviceProfile,
    ) -> Result<Dataset, String> {
        if samples.len() != truth_deg.len() || samples.len() != static_hold.len() {
            return Err("samples and truth differ in length".into());
        }
        let (Some(first), Some(last)) = (samples.first(), samples.last()) else {
            return Err("no samples of the chosen IMU in the input".into());
        };
        let (t0, t1) = (first.t_s, last.t_s);
        let lo = samples.partition_point(|s| s.t_s < t0 + trim_s);
        let hi = samples.partition_point(|s| s.t_s <= t1 - trim_s);
        if hi <= lo + 1 {
            return Err(format!(
                "nothing left to score: the recording lasts {:.1} s and {trim_s} s are trimmed from each end",
                t1 - t0
            ));
        }
        let mut d = Dataset {
            samples,
            truth_deg,
            static_hold,
            scored: Vec::new(),
            offset_samples: Default::default(),
            profile,
            lost_before: Vec::new(),
            peer: None,
        };
        d.set_scored((lo..hi).collect(), offset);
        Ok(d)
    }

    /// Says how many frames were lost before each sample (see [`Dataset::lost_before`]).
    pub fn with_lost_frames(mut self, lost_before: Vec<u32>) -> Result<Dataset, String> {
        if !lost_before.is_empty() && lost_before.len() != self.samples.len() {
            return Err("samples and lost-frame counts differ in length".into());
        }
        self.lost_before = lost_before;
        Ok(self)
    }

    /// Runs the other IMU's tracker alongside (see [`Dataset::peer`]).
    pub fn with_peer(mut self, peer: PeerSamples) -> Result<Dataset, String> {
        let counts_ok = peer.before.len() == self.samples.len()
            && peer.before.windows(2).all(|w| w[0] <= w[1])
            && peer.before.last().is_none_or(|&n| n <= peer.samples.len());
        if !counts_ok
            || (!peer.lost_before.is_empty() && peer.lost_before.len() != peer.samples.len())
        {
            return Err("the other IMU's samples and their places differ in length".into());
        }
        self.peer = Some(peer);
        Ok(self)
    }

    /// Replaces the scored samples (ascending indices) and picks the offset samples among them.
    pub fn set_scored(&mut self, scored: Vec<usize>, offset: OffsetMode) {
        let (truth_deg, static_hold) = (&self.truth_deg, &self.static_hold);
        self.offset_samples = std::array::from_fn(|k| match offset {
            OffsetMode::None => Vec::new(),
            OffsetMode::All => scored.clone(),
            OffsetMode::Static => scored.iter().copied().filter(|&i| static_hold[i]).collect(),
            OffsetMode::Rest => {
                let Some(&first_static) = scored.iter().find(|&&i| static_hold[i]) else {
                    return Vec::new();
                };
                let rest = truth_deg[first_static][k];
                scored
                    .iter()
                    .copied()
                    .filter(|&i| static_hold[i] && wrap_deg(truth_deg[i][k] - rest).abs() <= 1.0)
                    .collect()
            }
        });
        self.scored = scored;
    }

    /// Runs `config` over the samples: the estimated roll, pitch, yaw (deg) at each sample.
    pub fn estimate(&self, config: FilterConfig) -> Vec<[f64; 3]> {
        let mut tracker = ImuTracker::new(config, self.profile);
        // The other IMU's samples, its tracker, and how many of them it has been given.
        let mut other = self
            .peer
            .as_ref()
            .map(|p| (p, ImuTracker::new(config, self.profile), 0));
        self.samples
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let seen = other.as_mut().and_then(|(peer, other, next)| {
                    while *next < peer.before[i] {
                        if let Some(&lost) = peer.lost_before.get(*next)
                            && lost > 0
                        {
                            other.note_lost_frames(lost);
                        }
                        other.push_with_peer(&peer.samples[*next], tracker.mag_observation());
                        *next += 1;
                    }
                    other.mag_observation()
                });
                if let Some(&lost) = self.lost_before.get(i)
                    && lost > 0
                {
                    tracker.note_lost_frames(lost);
                }
                let e = tait_bryan_zyx(&tracker.push_with_peer(s, seen));
                [e.roll_deg, e.pitch_deg, e.yaw_deg]
            })
            .collect()
    }

    /// Error sums of one configuration over this dataset (see [`Sums`]).
    pub fn evaluate(&self, config: FilterConfig) -> Sums {
        self.sums(&self.estimate(config))
    }

    /// Per angle, the offset to subtract from an estimate.
    pub fn offsets(&self, estimate: &[[f64; 3]]) -> [f64; 3] {
        std::array::from_fn(|k| {
            let d: Vec<f64> = self.offset_samples[k]
                .iter()
                .map(|&i| wrap_deg(estimate[i][k] - self.truth_deg[i][k]))
                .collect();
            stats::mean(&d).unwrap_or(0.0)
        })
    }

    /// Per angle, the offset-corrected estimate over every sample.
    pub fn corrected(&self, estimate: &[[f64; 3]]) -> [Vec<f64>; 3] {
        let off = self.offsets(estimate);
        std::array::from_fn(|k| estimate.iter().map(|e| wrap_deg(e[k] - off[k])).collect())
    }

    /// Error sums of an estimate (one row per sample, as [`Dataset::estimate`] returns).
    pub fn sums(&self, estimate: &[[f64; 3]]) -> Sums {
        let offset = self.offsets(estimate);
        let corrected = self.corrected(estimate);
        let mut out = Sums {
            offset_deg: offset,
            ..Sums::default()
        };
        for (k, (series, a)) in corrected.iter().zip(&mut out.angle).enumerate() {
            let smooth = stats::moving_average_deg(series, MOVING_AVERAGE_WINDOW);
            for &i in &self.scored {
                let e = wrap_deg(series[i] - self.truth_deg[i][k]);
                let e_ma = wrap_deg(smooth[i] - self.truth_deg[i][k]);
                a.n += 1;
                a.sum_sq += e * e;
                a.sum_sq_ma3 += e_ma * e_ma;
                a.max_abs = a.max_abs.max(e.abs());
                if self.static_hold[i] {
                    a.n_static += 1;
                    a.sum_sq_static += e * e;
                }
            }
        }
        out
    }
}

/// Squared-error sums of one angle over one dataset, so several datasets can be pooled.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AngleSums {
    /// Samples scored.
    pub n: usize,
    /// Σ error².
    pub sum_sq: f64,
    /// Σ error² after the moving average.
    pub sum_sq_ma3: f64,
    /// Static-hold samples scored.
    pub n_static: usize,
    /// Σ error² over the static holds.
    pub sum_sq_static: f64,
    /// Largest absolute error.
    pub max_abs: f64,
}

impl AngleSums {
    fn add(&mut self, o: &AngleSums) {
        self.n += o.n;
        self.sum_sq += o.sum_sq;
        self.sum_sq_ma3 += o.sum_sq_ma3;
        self.n_static += o.n_static;
        self.sum_sq_static += o.sum_sq_static;
        self.max_abs = self.max_abs.max(o.max_abs);
    }
}

/// Error sums of one configuration over one dataset, per angle (roll, pitch, yaw).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sums {
    /// Per angle.
    pub angle: [AngleSums; 3],
    /// Offset removed, per angle, degrees.
    pub offset_deg: [f64; 3],
}

/// Pools the sums of several datasets into metrics; `scores[d][k]` says whether dataset `d`
/// counts for angle `k` (the thesis scored each of its three recordings on one angle only).
/// The offset reported is the first scoring dataset's.
pub fn pool(sums: &[Sums], scores: &[[bool; 3]]) -> Metrics {
    let mut m = Metrics::default();
    for k in 0..3 {
        let mut total = AngleSums::default();
        let mut offset = None;
        for (s, sc) in sums.iter().zip(scores) {
            if sc[k] {
                total.add(&s.angle[k]);
                offset.get_or_insert(s.offset_deg[k]);
            }
        }
        let rms = |ss: f64, n: usize| {
            if n > 0 {
                (ss / n as f64).sqrt()
            } else {
                f64::NAN
            }
        };
        m.rmse_deg[k] = rms(total.sum_sq, total.n);
        m.rmse_ma3_deg[k] = rms(total.sum_sq_ma3, total.n);
        m.rmse_static_deg[k] =
            (total.n_static > 0).then(|| rms(total.sum_sq_static, total.n_static));
        m.max_abs_deg[k] = if total.n > 0 { total.max_abs } else { f64::NAN };
        m.offset_deg[k] = offset.unwrap_or(f64::NAN);
    }
    m
}

/// Scores of one configuration, per angle (roll, pitch, yaw).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Metrics {
    /// RMSE of the filter's output, degrees.
    pub rmse_deg: [f64; 3],
    /// RMSE after the 3-sample moving average, degrees.
    pub rmse_ma3_deg: [f64; 3],
    /// RMSE over the static holds only (`None` without static samples), degrees.
    pub rmse_static_deg: [Option<f64>; 3],
    /// Largest absolute error, degrees.
    pub max_abs_deg: [f64; 3],
    /// Offset that was removed, degrees.
    pub offset_deg: [f64; 3],
}

#[cfg(test)]
mod tests {
    use super::*;
    use bioglove_core::ImuId;
    use nalgebra::Vector3;

    /// A still IMU, level, facing north (magnetometer in the AK8963's own axes).
    fn still(n: usize) -> Vec<ImuSample> {
        (0..n)
            .map(|i| ImuSample {
                imu: ImuId::Hand,
                t_s: i as f64 * 0.05,
                accel_g: Vector3::new(0.0, 0.0, 1.0),
                gyro_dps: Vector3::zeros(),
                mag_mg: Vector3::new(0.0, 200.0, 400.0),
            })
            .collect()
    }

    fn planted(offset: OffsetMode, error: [f64; 3]) -> (Dataset, Vec<[f64; 3]>) {
        let samples = still(200);
        let config = FilterConfig::Madgwick { beta: 0.1 };
        let probe = Dataset::new(
            samples.clone(),
            vec![[0.0; 3]; 200],
            vec![true; 200],
            0.0,
            offset,
            DeviceProfile::GLOVE,
        )
        .unwrap();
        let estimate = probe.estimate(config);
        // The truth is the estimate minus the planted error: the estimate is off by `error`.
        let truth: Vec<[f64; 3]> = estimate
            .iter()
            .map(|e| std::array::from_fn(|k| e[k] - error[k]))
            .collect();
        let d = Dataset::new(
            samples,
            truth,
            vec![true; 200],
            1.0,
            offset,
            DeviceProfile::GLOVE,
        )
        .unwrap();
        (d, estimate)
    }

    #[test]
    #[allow(clippy::needless_range_loop)] // k indexes three parallel arrays
    fn a_planted_constant_error_is_measured_or_removed_as_an_offset() {
        let error = [2.0, -1.0, 0.5];
        let (d, estimate) = planted(OffsetMode::None, error);
        // Samples at 0, 0.05, …, 9.95 s: those in [1, 8.95] s are scored.
        assert_eq!(d.scored.len(), 160);
        let m = pool(&[d.sums(&estimate)], &[[true; 3]]);
        for k in 0..3 {
            assert!((m.rmse_deg[k] - error[k].abs()).abs() < 1e-9, "{m:?}");
            assert!((m.rmse_ma3_deg[k] - error[k].abs()).abs() < 1e-9);
            assert!((m.max_abs_deg[k] - error[k].abs()).abs() < 1e-9);
            assert!((m.rmse_static_deg[k].unwrap() - error[k].abs()).abs() < 1e-9);
        }
        for mode in [OffsetMode::All, OffsetMode::Static, OffsetMode::Rest] {
            let (d, estimate) = planted(mode, error);
            let m = pool(&[d.sums(&estimate)], &[[true; 3]]);
            for k in 0..3 {
                assert!(m.rmse_deg[k] < 1e-9, "{mode:?}: {m:?}");
                assert!((m.offset_deg[k] - error[k]).abs() < 1e-9, "{mode:?}: {m:?}");
            }
        }
    }

    #[test]
    fn pooling_weights_recordings_by_their_samples_and_respects_the_masks() {
        let (a, ea) = planted(OffsetMode::None, [1.0, 1.0, 1.0]);
        let (b, eb) = planted(OffsetMode::None, [3.0, 3.0, 3.0]);
        let sums = [a.sums(&ea), b.sums(&eb)];
        // Equal sample counts: pooled RMSE = sqrt((1 + 9) / 2).
        let m = pool(&sums, &[[true; 3], [true; 3]]);
        assert!((m.rmse_deg[0] - 5f64.sqrt()).abs() < 1e-9);
        assert!((m.max_abs_deg[0] - 3.0).abs() < 1e-9);
        // Roll only from the first, yaw only from the second, pitch from neither.
        let m = pool(&sums, &[[true, false, false], [false, false, true]]);
        assert!((m.rmse_deg[0] - 1.0).abs() < 1e-9);
        assert!(m.rmse_deg[1].is_nan());
        assert!((m.rmse_deg[2] - 3.0).abs() < 1e-9);
        assert_eq!(m.rmse_static_deg[1], None);
    }

    #[test]
    fn too_short_or_mismatched_datasets_are_refused() {
        let s = still(10);
        assert!(
            Dataset::new(
                s.clone(),
                vec![[0.0; 3]; 9],
                vec![true; 10],
                0.0,
                OffsetMode::None,
                DeviceProfile::GLOVE
            )
            .is_err()
        );
        // 0.45 s of data with 1 s trimmed from each end.
        assert!(
            Dataset::new(
                s,
                vec![[0.0; 3]; 10],
                vec![true; 10],
                1.0,
                OffsetMode::None,
                DeviceProfile::GLOVE
            )
            .is_err()
        );
        assert!(
            Dataset::new(
                vec![],
                vec![],
                vec![],
                0.0,
                OffsetMode::None,
                DeviceProfile::GLOVE
            )
            .is_err()
        );
    }

    #[test]
    fn the_other_imu_runs_alongside_and_its_places_must_fit() {
        let dataset = || {
            Dataset::new(
                still(50),
                vec![[0.0; 3]; 50],
                vec![true; 50],
                0.0,
                OffsetMode::None,
                DeviceProfile::GLOVE,
            )
            .unwrap()
        };
        let peer = |before: Vec<usize>| PeerSamples {
            samples: still(50)
                .into_iter()
                .map(|s| ImuSample {
                    imu: ImuId::Arm,
                    ..s
                })
                .collect(),
            lost_before: Vec::new(),
            before,
        };
        assert!(
            dataset().with_peer(peer(vec![0; 49])).is_err(),
            "one place short"
        );
        assert!(
            dataset().with_peer(peer(vec![51; 50])).is_err(),
            "beyond its samples"
        );
        let mut going_back: Vec<usize> = (0..50).collect();
        going_back[10] = 3;
        assert!(
            dataset().with_peer(peer(going_back)).is_err(),
            "not in order"
        );
        // Interleaved as the glove sends them: the estimate of a still, undisturbed IMU does not
        // depend on its peer's presence.
        let alone = dataset().estimate(FilterConfig::vqf_default());
        let paired = dataset()
            .with_peer(peer((0..50).collect()))
            .unwrap()
            .estimate(FilterConfig::vqf_default());
        for (a, p) in alone.iter().zip(&paired) {
            for k in 0..3 {
                assert!((a[k] - p[k]).abs() < 1e-6, "{a:?} vs {p:?}");
            }
        }
    }
}
