//! `bioglove bench broad`: runs the project's orientation filters on BROAD trials and scores them
//! with the BROAD error metric.
//!
//! BROAD (Laidig, Caruso, Cereatti, Seel, *BROAD — A Benchmark for Robust Inertial Orientation
//! Estimation*, Data 6(7):72, 2021, CC BY 4.0) gives IMU data with optical ground truth. The
//! files read here are its gzip CSV form: one header line, columns `t, acc_x..z` (m/s²),
//! `gyr_x..z` (rad/s), `mag_x..z` (µT), `qw, qx, qy, qz` (ground truth, sensor → ENU, `nan` when
//! missing) and `movement` (1 = scored).
//!
//! The procedure follows the dataset's reference runs:
//! - every filter starts from the TRIAD attitude of row 0 ([`bioglove_core::fusion::OrientationFilter::update`]
//!   initialises on its first call); output row 0 is that attitude, updates start at row 1;
//! - dt is the constant sample period (from the `t` column);
//! - `--rate 22` emulates the glove's rate: blocks of 13 native rows (285.714/13 = 21.978 Hz),
//!   sensor values averaged, reference quaternion and movement flag of the block's last row, an
//!   incomplete last block dropped. Averages lag the block's end by 6/13 of a step, which the
//!   `default` filter is told ([`FilterConfig::parse_for_means_of`]); named filters run as given;
//! - our NWU output is converted to ENU (`q_ENU = (cos45°, 0, 0, sin45°) ⊗ q_NWU`) and compared
//!   without any alignment (9D filters), over rows with movement = 1 and a ground truth;
//! - per trial and metric the RMSE, and the mean of those per-trial RMSEs over trials.

use anyhow::{Context, bail};
use bioglove_core::accuracy::{
    OrientationError, RmseAccumulator, mean_error, nwu_to_enu, orientation_error,
};
use bioglove_core::fusion::{FilterConfig, ImuTracker, MagGate};
use bioglove_core::profile::{DeviceProfile, MagAxisMapping};
use bioglove_core::{ImuId, ImuSample};
use flate2::read::GzDecoder;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};

/// Standard gravity used to turn BROAD's m/s² into g (the filters only use the direction).
const G_M_S2: f64 = 9.81;

/// Arguments of `bioglove bench broad`.
#[derive(Debug, Clone, clap::Args)]
pub struct BenchBroadArgs {
    /// Folder with BROAD trial files `<trial>.csv.gz`.
    #[arg(long)]
    pub data: PathBuf,
    /// Rate to emulate in Hz, reached by averaging blocks of native samples (22 → blocks of 13).
    /// Omitted: the native rate.
    #[arg(long)]
    pub rate: Option<f64>,
    /// Filters, comma separated: `default` (VQF with the step model, its lag that of the
    /// readings: 0 native, 6/13 for 22 Hz blocks), `vqf` (τ_acc 3 s, τ_mag 9 s), `madgwick`
    /// (β 0.106), `mahony` (Kp 0.8, Ki 0.005); gains may follow after colons: `vqf:2:20`,
    /// `madgwick:0.08`, `mahony:kp=1:ki=0.3`.
    #[arg(long, value_delimiter = ',', default_value = "default,madgwick,mahony")]
    pub filter: Vec<String>,
    /// Only trials whose file name contains this text.
    #[arg(long)]
    pub trial: Option<String>,
    /// Pass the magnetometer through the project's plausibility gate (as `ImuTracker` does):
    /// rejected readings give IMU-only updates. Off by default, as in BROAD's reference runs.
    #[arg(long)]
    pub mag_gate: bool,
    /// Run each filter inside the product's `ImuTracker`, as an evaluation session does: its
    /// sample clock and its full magnetometer gate (strength, dip and heading-innovation tests;
    /// with one IMU there is no peer). Its accelerometer-offset estimate, which models the glove's
    /// power-on calibration, is off.
    #[arg(long, conflicts_with_all = ["mag_gate", "ahrs_zero_gyro_skip"])]
    pub tracker: bool,
    /// With `--tracker`: a second tracker runs on this trial (a file name in `--data` containing
    /// this text, exactly one) in step with each scored one, and the two trackers see each
    /// other's latest field (strength and dip) as the glove's two IMUs do. BROAD's trials were
    /// recorded in one room, so an undisturbed trial tells the gate what the room's field is;
    /// when the peer is shorter it starts over.
    #[arg(long, requires = "tracker")]
    pub peer: Option<String>,
    /// Emulate a quirk of the Python `ahrs` package behind BROAD's Madgwick/Mahony figures: when
    /// the gyro reads exactly zero the sample is skipped (previous orientation, no correction).
    #[arg(long)]
    pub ahrs_zero_gyro_skip: bool,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// One BROAD trial in memory, in BROAD's units.
#[derive(Debug, Clone)]
pub struct Trial {
    /// Trial name (file name without `.csv.gz`).
    pub name: String,
    /// Sample period, seconds.
    pub ts_s: f64,
    /// Accelerometer, m/s².
    pub acc: Vec<Vector3<f64>>,
    /// Gyroscope, rad/s.
    pub gyr: Vec<Vector3<f64>>,
    /// Magnetometer, µT.
    pub mag: Vec<Vector3<f64>>,
    /// Ground truth sensor → ENU, `None` where the optical system lost the markers.
    pub q_ref: Vec<Option<UnitQuaternion<f64>>>,
    /// Row belongs to the scored movement phase.
    pub movement: Vec<bool>,
}

impl Trial {
    /// Number of rows.
    pub fn len(&self) -> usize {
        self.acc.len()
    }

    /// Whether the trial has no rows.
    pub fn is_empty(&self) -> bool {
        self.acc.is_empty()
    }

    /// Rows that count in the error sums.
    pub fn scored(&self, k: usize) -> Option<&UnitQuaternion<f64>> {
        if self.movement[k] {
            self.q_ref[k].as_ref()
        } else {
            None
        }
    }

    /// The trial reduced by `factor` as BROAD's 22 Hz emulation does: block means of the sensor
    /// values, reference and movement flag of each block's last row, incomplete block dropped.
    pub fn decimate(&self, factor: usize) -> Trial {
        if factor <= 1 {
            return self.clone();
        }
        let blocks = self.len() / factor;
        let mean = |v: &[Vector3<f64>], j: usize| {
            v[j * factor..(j + 1) * factor].iter().sum::<Vector3<f64>>() / factor as f64
        };
        let last = |j: usize| (j + 1) * factor - 1;
        Trial {
            name: self.name.clone(),
            ts_s: self.ts_s * factor as f64,
            acc: (0..blocks).map(|j| mean(&self.acc, j)).collect(),
            gyr: (0..blocks).map(|j| mean(&self.gyr, j)).collect(),
            mag: (0..blocks).map(|j| mean(&self.mag, j)).collect(),
            q_ref: (0..blocks).map(|j| self.q_ref[last(j)]).collect(),
            movement: (0..blocks).map(|j| self.movement[last(j)]).collect(),
        }
    }
}

/// Reads one BROAD `.csv.gz` (or plain `.csv`) trial file.
pub fn read_trial(path: &Path) -> anyhow::Result<Trial> {
    let file = File::open(path).with_context(|| format!("cannot open {}", path.display()))?;
    let reader: Box<dyn BufRead> = if path.extension().is_some_and(|e| e == "gz") {
        Box::new(BufReader::new(GzDecoder::new(file)))
    } else {
        Box::new(BufReader::new(file))
    };
    let name = path
        .file_name()
        .and_then(|n| n.to_str())
        .map(|n| {
            n.trim_end_matches(".gz")
                .trim_end_matches(".csv")
                .to_string()
        })
        .unwrap_or_default();
    parse_trial(name, reader).with_context(|| format!("in {}", path.display()))
}

/// Parses BROAD CSV text (see the module docs for the columns).
pub fn parse_trial(name: String, reader: impl BufRead) -> anyhow::Result<Trial> {
    let mut lines = reader.lines();
    let header = lines
        .next()
        .context("empty file")?
        .context("cannot read the header")?;
    let names: Vec<&str> = header.trim().split(',').map(str::trim).collect();
    let wanted = [
        "t", "acc_x", "acc_y", "acc_z", "gyr_x", "gyr_y", "gyr_z", "mag_x", "mag_y", "mag_z", "qw",
        "qx", "qy", "qz", "movement",
    ];
    let mut index = [0usize; 15];
    for (slot, w) in index.iter_mut().zip(wanted) {
        *slot = names
            .iter()
            .position(|n| *n == w)
            .with_context(|| format!("column {w:?} missing"))?;
    }
    let mut t = Vec::new();
    let mut trial = Trial {
        name,
        ts_s: 0.0,
        acc: Vec::new(),
        gyr: Vec::new(),
        mag: Vec::new(),
        q_ref: Vec::new(),
        movement: Vec::new(),
    };
    let mut v = [0.0f64; 15];
    for (row, line) in lines.enumerate() {
        let line = line.with_context(|| format!("cannot read row {}", row + 1))?;
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').collect();
        for (value, &i) in v.iter_mut().zip(&index) {
            let text = fields
                .get(i)
                .with_context(|| format!("row {}: too few fields", row + 1))?;
            *value = text
                .trim()
                .parse()
                .with_context(|| format!("row {}: bad number {text:?}", row + 1))?;
        }
        let sensors_finite = v[1..10].iter().all(|x| x.is_finite());
        if !(v[0].is_finite() && sensors_finite) {
            bail!("row {}: time and sensor values must be finite", row + 1);
        }
        t.push(v[0]);
        trial.acc.push(Vector3::new(v[1], v[2], v[3]));
        trial.gyr.push(Vector3::new(v[4], v[5], v[6]));
        trial.mag.push(Vector3::new(v[7], v[8], v[9]));
        let q = Quaternion::new(v[10], v[11], v[12], v[13]);
        let n = q.norm();
        trial
            .q_ref
            .push((n.is_finite() && n > 0.0).then(|| UnitQuaternion::new_normalize(q)));
        trial.movement.push(v[14] == 1.0);
    }
    if t.len() < 2 {
        bail!("need at least two rows");
    }
    trial.ts_s = (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64;
    if trial.ts_s.is_nan() || trial.ts_s <= 0.0 {
        bail!("time does not increase");
    }
    Ok(trial)
}

/// Options of one run beyond the filter itself.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunOptions<'a> {
    /// Gate the magnetometer like `ImuTracker`'s norm-only test.
    pub mag_gate: bool,
    /// Run the filter inside `ImuTracker` (see [`BenchBroadArgs::tracker`]).
    pub tracker: bool,
    /// With `tracker`: the trial a second tracker runs on (see [`BenchBroadArgs::peer`]).
    pub peer: Option<&'a Trial>,
    /// Skip samples whose gyro is exactly zero (Python `ahrs` behaviour).
    pub ahrs_zero_gyro_skip: bool,
}

/// Runs one filter over a trial; returns the estimates (sensor → ENU), one per row.
pub fn run_filter(
    trial: &Trial,
    config: &FilterConfig,
    options: RunOptions,
) -> Vec<UnitQuaternion<f64>> {
    if options.tracker {
        return run_tracker(trial, config, options.peer);
    }
    let mut filter = config.build();
    let mut gate = MagGate::new(DeviceProfile::GLOVE.mag_full_scale_mg);
    let mut out = Vec::with_capacity(trial.len());
    for k in 0..trial.len() {
        let gyro_dps = trial.gyr[k] * (180.0 / std::f64::consts::PI);
        let mag_mg = trial.mag[k] * 10.0;
        let mag = if options.mag_gate {
            gate.check(&mag_mg, trial.ts_s).ok().map(|()| mag_mg)
        } else {
            Some(mag_mg)
        };
        let q = if k > 0 && options.ahrs_zero_gyro_skip && trial.gyr[k].norm() == 0.0 {
            filter.orientation()
        } else {
            // On row 0 this initialises (TRIAD) and returns the initial attitude.
            filter.update(trial.acc[k] / G_M_S2, gyro_dps, mag, trial.ts_s)
        };
        out.push(nwu_to_enu(&q));
    }
    out
}

/// [`run_filter`] through [`ImuTracker`]: the trial's rows as samples of one IMU, one period
/// apart, its field already in the sensor's axes; with a peer, a second tracker on the peer's
/// rows in step, each seeing the other's latest field.
fn run_tracker(
    trial: &Trial,
    config: &FilterConfig,
    peer: Option<&Trial>,
) -> Vec<UnitQuaternion<f64>> {
    let profile = DeviceProfile {
        nominal_rate_hz: 1.0 / trial.ts_s,
        fallback_dt_s: trial.ts_s,
        mag_axes: MagAxisMapping::Aligned,
        ..DeviceProfile::GLOVE
    };
    let new_tracker = || {
        let mut tracker = ImuTracker::new(*config, profile);
        tracker.set_accel_offset_estimation(false);
        tracker
    };
    let sample = |trial: &Trial, k: usize, imu: ImuId| ImuSample {
        imu,
        t_s: k as f64 * trial.ts_s,
        accel_g: trial.acc[k % trial.len()] / G_M_S2,
        gyro_dps: trial.gyr[k % trial.len()] * (180.0 / std::f64::consts::PI),
        mag_mg: trial.mag[k % trial.len()] * 10.0,
    };
    let mut tracker = new_tracker();
    let mut peer = peer.map(|p| (p, new_tracker()));
    (0..trial.len())
        .map(|k| {
            let seen = match &mut peer {
                Some((p, other)) => {
                    other.push_with_peer(&sample(p, k, ImuId::Arm), tracker.mag_observation());
                    other.mag_observation()
                }
                None => None,
            };
            nwu_to_enu(&tracker.push_with_peer(&sample(trial, k, ImuId::Hand), seen))
        })
        .collect()
}

/// BROAD RMSEs of estimates (sensor → ENU) against a trial's reference; `None` if no row is scored.
pub fn score(trial: &Trial, estimates: &[UnitQuaternion<f64>]) -> Option<(OrientationError, u64)> {
    let mut acc = RmseAccumulator::new();
    for (k, est) in estimates.iter().enumerate().take(trial.len()) {
        if let Some(r) = trial.scored(k) {
            acc.add(orientation_error(est, r));
        }
    }
    acc.try_rmse().map(|e| (e, acc.count()))
}

/// Native-rate decimation factor for a requested rate: the nearest integer, at least 1.
pub fn decimation_factor(native_hz: f64, rate_hz: Option<f64>) -> anyhow::Result<usize> {
    let Some(rate) = rate_hz else { return Ok(1) };
    if !(rate.is_finite() && rate > 0.0) {
        bail!("--rate must be a positive number of Hz");
    }
    let factor = (native_hz / rate).round();
    if factor < 1.0 {
        bail!("--rate {rate} Hz is above the native rate {native_hz:.3} Hz");
    }
    Ok(factor as usize)
}

#[derive(Debug, Serialize)]
struct Metrics {
    total: f64,
    heading: f64,
    inclination: f64,
}

impl From<OrientationError> for Metrics {
    fn from(e: OrientationError) -> Self {
        Metrics {
            total: e.total_deg,
            heading: e.heading_deg,
            inclination: e.inclination_deg,
        }
    }
}

#[derive(Debug, Serialize)]
struct Report {
    rate_hz: f64,
    trials: BTreeMap<String, BTreeMap<String, Metrics>>,
    mean: BTreeMap<String, Metrics>,
}

/// One trial's outcome.
#[derive(Debug, Clone)]
pub struct TrialResult {
    /// Rows after resampling.
    pub rows: usize,
    /// Rows scored (movement phase with ground truth).
    pub scored: u64,
    /// RMSEs, one per filter in [`BenchResult::filters`] order.
    pub errors: Vec<OrientationError>,
}

/// Outcome of a benchmark run.
#[derive(Debug, Clone)]
pub struct BenchResult {
    /// Rate the filters ran at, Hz.
    pub rate_hz: f64,
    /// Filter labels as given (lower case), in order.
    pub filters: Vec<String>,
    /// Per trial, by name.
    pub trials: BTreeMap<String, TrialResult>,
    /// Mean of the per-trial RMSEs, per filter.
    pub means: Vec<OrientationError>,
}

impl BenchResult {
    /// The JSON report: `{"rate_hz", "trials": {trial: {filter: {total, heading,
    /// inclination}}}, "mean": {filter: {...}}}`, degrees.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(self.report()).unwrap_or(serde_json::Value::Null)
    }

    /// The JSON report as pretty text, keys in the documented order.
    pub fn to_json_string(&self) -> anyhow::Result<String> {
        Ok(serde_json::to_string_pretty(&self.report())?)
    }

    fn report(&self) -> Report {
        let by_filter = |errors: &[OrientationError]| -> BTreeMap<String, Metrics> {
            self.filters
                .iter()
                .cloned()
                .zip(errors.iter().map(|e| Metrics::from(*e)))
                .collect()
        };
        Report {
            rate_hz: self.rate_hz,
            trials: self
                .trials
                .iter()
                .map(|(t, r)| (t.clone(), by_filter(&r.errors)))
                .collect(),
            mean: by_filter(&self.means),
        }
    }

    /// A readable table: one line per trial, one column per filter, then the means.
    pub fn table(&self) -> String {
        use std::fmt::Write;
        let mut out = String::new();
        let _ = writeln!(
            out,
            "BROAD, {} trials at {:.3} Hz; RMSE in degrees, total / heading / inclination",
            self.trials.len(),
            self.rate_hz
        );
        let width = self
            .trials
            .keys()
            .map(String::len)
            .max()
            .unwrap_or(5)
            .max(5);
        let cell = |e: &OrientationError| {
            format!(
                "{:.2} / {:.2} / {:.2}",
                e.total_deg, e.heading_deg, e.inclination_deg
            )
        };
        let _ = write!(out, "{:width$}  {:>7}", "trial", "scored");
        for label in &self.filters {
            let _ = write!(out, "  {label:>21}");
        }
        out.push('\n');
        for (name, r) in &self.trials {
            let _ = write!(out, "{name:width$}  {:>7}", r.scored);
            for e in &r.errors {
                let _ = write!(out, "  {:>21}", cell(e));
            }
            out.push('\n');
        }
        let _ = write!(out, "{:width$}  {:>7}", "mean", "");
        for e in &self.means {
            let _ = write!(out, "  {:>21}", cell(e));
        }
        out.push('\n');
        out
    }
}

/// The `<trial>.csv.gz` files of a folder whose names contain `containing` (all without), sorted.
fn trial_files(dir: &Path, containing: Option<&str>) -> anyhow::Result<Vec<PathBuf>> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("cannot read the folder {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.to_str().is_some_and(|s| s.ends_with(".csv.gz")))
        .filter(|p| {
            containing.is_none_or(|t| {
                p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.contains(t))
            })
        })
        .collect();
    paths.sort();
    Ok(paths)
}

/// Runs the filters of `args` on the trials of `args.data` and scores them.
pub fn evaluate(args: &BenchBroadArgs) -> anyhow::Result<BenchResult> {
    let mut filters: Vec<(String, FilterConfig)> = Vec::new();
    for name in &args.filter {
        let label = name.trim().to_ascii_lowercase();
        if label.is_empty() || filters.iter().any(|(l, _)| *l == label) {
            continue;
        }
        let config = FilterConfig::parse(&label).with_context(|| format!("--filter {name}"))?;
        filters.push((label, config));
    }
    if filters.is_empty() {
        bail!("no filter given");
    }
    let paths = trial_files(&args.data, args.trial.as_deref())?;
    if paths.is_empty() {
        bail!("no <trial>.csv.gz files in {}", args.data.display());
    }
    let peer = match &args.peer {
        Some(name) => {
            let matching = trial_files(&args.data, Some(name))?;
            let [path] = &matching[..] else {
                bail!("--peer {name}: {} trials match, not one", matching.len());
            };
            let native = read_trial(path)?;
            Some(native.decimate(decimation_factor(1.0 / native.ts_s, args.rate)?))
        }
        None => None,
    };
    let options = RunOptions {
        mag_gate: args.mag_gate,
        tracker: args.tracker,
        peer: peer.as_ref(),
        ahrs_zero_gyro_skip: args.ahrs_zero_gyro_skip,
    };

    let mut rate_hz: Option<f64> = None;
    let mut trials = BTreeMap::new();
    let mut per_filter: Vec<Vec<OrientationError>> = vec![Vec::new(); filters.len()];
    for path in &paths {
        let native = read_trial(path)?;
        let factor = decimation_factor(1.0 / native.ts_s, args.rate)?;
        let trial = native.decimate(factor);
        if trial.len() < 2 {
            bail!("{}: too short for rate {:?}", trial.name, args.rate);
        }
        let this_rate = 1.0 / trial.ts_s;
        if let Some(first) = rate_hz
            && ((this_rate - first) / first).abs() > 1e-3
        {
            bail!(
                "{}: runs at {this_rate:.3} Hz, the first trial at {first:.3} Hz",
                trial.name
            );
        }
        rate_hz.get_or_insert(this_rate);
        if let Some(p) = &peer
            && ((1.0 / p.ts_s - this_rate) / this_rate).abs() > 1e-3
        {
            bail!(
                "--peer {}: runs at {:.3} Hz, {} at {this_rate:.3} Hz",
                p.name,
                1.0 / p.ts_s,
                trial.name
            );
        }
        let mut result = TrialResult {
            rows: trial.len(),
            scored: 0,
            errors: Vec::new(),
        };
        for (i, (label, _)) in filters.iter().enumerate() {
            // The default takes its step model from how these readings were formed.
            let config = FilterConfig::parse_for_means_of(label, factor)?;
            let estimates = run_filter(&trial, &config, options);
            let Some((err, n)) = score(&trial, &estimates) else {
                bail!("{}: no scored samples", trial.name);
            };
            result.scored = n;
            result.errors.push(err);
            per_filter[i].push(err);
        }
        trials.insert(trial.name.clone(), result);
    }
    Ok(BenchResult {
        rate_hz: rate_hz.unwrap_or(f64::NAN),
        filters: filters.into_iter().map(|(l, _)| l).collect(),
        trials,
        means: per_filter
            .iter()
            .map(|v| mean_error(v).unwrap_or_default())
            .collect(),
    })
}

/// Runs the command: evaluates, then prints the JSON report or the table.
pub fn run(args: &BenchBroadArgs) -> anyhow::Result<()> {
    let result = evaluate(args)?;
    if args.json {
        println!("{}", result.to_json_string()?);
    } else {
        print!("{}", result.table());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = "t,acc_x,acc_y,acc_z,gyr_x,gyr_y,gyr_z,mag_x,mag_y,mag_z,qw,qx,qy,qz,movement\n\
        0.000000,0,0,9.81,0,0,0,0,20,-40,nan,nan,nan,nan,0\n\
        0.003500,0,0,9.81,0.1,0,0,0,20,-40,1,0,0,0,1\n\
        0.007000,0,0,9.81,0.3,0,0,0,20,-40,1,0,0,0,1\n";

    #[test]
    fn parses_and_decimates() {
        let t = parse_trial("x".into(), TEXT.as_bytes()).unwrap();
        assert_eq!(t.len(), 3);
        assert!((t.ts_s - 0.0035).abs() < 1e-12);
        assert!(t.q_ref[0].is_none() && t.q_ref[1].is_some());
        let d = t.decimate(2);
        assert_eq!(d.len(), 1);
        assert!((d.gyr[0].x - 0.05).abs() < 1e-12);
        assert!(d.movement[0] && d.q_ref[0].is_some());
        assert!((d.ts_s - 0.007).abs() < 1e-12);
    }

    #[test]
    fn stationary_sensor_facing_north_scores_zero() {
        // Sensor x along magnetic north in ENU would be q_ref = (cos45, 0, 0, sin45); here the
        // field points along sensor +y, so the sensor's y is north: q_ref = identity in ENU.
        let text = TEXT.replace("0.1,0,0", "0,0,0").replace("0.3,0,0", "0,0,0");
        let t = parse_trial("x".into(), text.as_bytes()).unwrap();
        let est = run_filter(&t, &FilterConfig::madgwick_default(), RunOptions::default());
        let (err, n) = score(&t, &est).unwrap();
        assert_eq!(n, 2);
        // Exact readings still move Madgwick by its β·dt step (0.02° here), nothing more.
        assert!(err.total_deg < 0.1, "{err:?}");
    }

    #[test]
    fn score_splits_a_planted_error_into_heading_and_inclination() {
        use nalgebra::Vector3;
        let t = parse_trial("x".into(), TEXT.as_bytes()).unwrap();
        // Reference = identity on the two scored rows; row 0 (no reference) is never scored.
        let turned = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 10f64.to_radians());
        let (err, n) = score(&t, &[UnitQuaternion::identity(), turned, turned]).unwrap();
        assert_eq!(n, 2);
        assert!((err.heading_deg - 10.0).abs() < 1e-9, "{err:?}");
        assert!(err.inclination_deg.abs() < 1e-9, "{err:?}");
        assert!((err.total_deg - 10.0).abs() < 1e-9, "{err:?}");
        let tilted = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 4f64.to_radians());
        let (err, _) = score(&t, &[turned, tilted, tilted]).unwrap();
        assert!(err.heading_deg.abs() < 1e-9, "{err:?}");
        assert!((err.inclination_deg - 4.0).abs() < 1e-9, "{err:?}");
    }

    #[test]
    fn json_report_has_the_documented_shape() {
        use flate2::{Compression, write::GzEncoder};
        use std::io::Write;
        let dir = std::env::temp_dir().join(format!("bioglove-bench-broad-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut rows = String::from(TEXT);
        for k in 3..40 {
            rows.push_str(&format!(
                "{:.6},0,0,9.81,0,0,0,0,20,-40,1,0,0,0,1\n",
                k as f64 * 0.0035
            ));
        }
        let mut gz = GzEncoder::new(Vec::new(), Compression::fast());
        gz.write_all(rows.as_bytes()).unwrap();
        std::fs::write(dir.join("01_test_trial.csv.gz"), gz.finish().unwrap()).unwrap();
        std::fs::write(dir.join("notes.txt"), "ignored").unwrap();
        let args = BenchBroadArgs {
            data: dir.clone(),
            rate: Some(22.0),
            filter: vec![
                "madgwick".into(),
                "Mahony".into(),
                "default".into(),
                "madgwick".into(),
            ],
            trial: None,
            mag_gate: false,
            tracker: false,
            peer: None,
            ahrs_zero_gyro_skip: false,
            json: true,
        };
        let result = evaluate(&args).unwrap();
        let through_tracker = |peer: Option<&str>| {
            evaluate(&BenchBroadArgs {
                tracker: true,
                peer: peer.map(String::from),
                ..args.clone()
            })
        };
        // Through the product's tracker the still trial reads as still too, alone and with a
        // second tracker on a trial of the folder (here the same one) beside it.
        let tracked = [None, Some("test_trial")].map(|p| through_tracker(p).unwrap().to_json());
        let no_peer = through_tracker(Some("no such trial"));
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(
            no_peer.is_err_and(|e| e.to_string().contains("0 trials match")),
            "a peer that names no trial"
        );
        for json in &tracked {
            for f in ["madgwick", "mahony", "default"] {
                let cell = &json["trials"]["01_test_trial"][f];
                assert!(cell["total"].as_f64().unwrap() < 0.5, "{f}: {cell}");
            }
        }
        assert_eq!(result.filters, ["madgwick", "mahony", "default"]);
        assert_eq!(result.trials["01_test_trial"].rows, 3);
        let json = result.to_json();
        assert!((json["rate_hz"].as_f64().unwrap() - 2000.0 / 7.0 / 13.0).abs() < 1e-3);
        for f in ["madgwick", "mahony", "default"] {
            let cell = &json["trials"]["01_test_trial"][f];
            for m in ["total", "heading", "inclination"] {
                assert!(cell[m].as_f64().unwrap() < 0.5, "{f} {m}: {cell}");
            }
            assert_eq!(json["mean"][f]["total"], cell["total"]);
        }
        assert!(result.table().contains("01_test_trial"));
        // A folder without trials is an error, not an empty report.
        let empty = BenchBroadArgs {
            data: std::env::temp_dir().join("bioglove-no-such-dir"),
            ..args
        };
        assert!(evaluate(&empty).is_err());
    }

    #[test]
    fn rejects_bad_files() {
        assert!(parse_trial("x".into(), "t,acc_x\n0,1\n".as_bytes()).is_err());
        let bad = TEXT.replace("0.003500,0,0,9.81", "0.003500,zz,0,9.81");
        assert!(parse_trial("x".into(), bad.as_bytes()).is_err());
        assert!(decimation_factor(285.7, Some(-1.0)).is_err());
        assert!(decimation_factor(285.7, Some(1000.0)).is_err());
        assert_eq!(decimation_factor(2000.0 / 7.0, Some(22.0)).unwrap(), 13);
    }
}
