//! `bioglove tune`: the thesis's offline gain study (SPEC §3) on any recorded or simulated stream
//! with ground truth.
//!
//! The stream is decoded once through the real wire decoder; then every grid point (Madgwick β,
//! Mahony Kp × Ki, and on request VQF τ_acc × τ_mag with the default's step model) runs its own
//! [`ImuTracker`](bioglove_core::fusion::ImuTracker) over the decoded samples of one IMU, on all
//! cores, with a tracker of the same gains on the glove's other IMU beside it when the stream has
//! one (an evaluation session's two magnetometer gates see each other's field, and that changes
//! what a tracker does). Each point's z-y-x Tait-Bryan angles are compared
//! with the truth's, after removing the constant offset as the thesis did, raw and after a
//! 3-sample moving average. The global gain is the grid point closest to the origin in
//! (RMSE roll, RMSE pitch, RMSE yaw) space; at that gain the tool reports the static-hold RMSE,
//! Bland-Altman statistics, and draws the figures.
//!
//! Files written to `--out`: `summary.json`, `summary.md`, `madgwick.csv`, `mahony.csv`,
//! `vqf.csv`, `rmse_vs_beta.svg`, `mahony_map.svg`, `vqf_map.svg`,
//! `bland_altman_{roll,pitch,yaw}.svg`, `estimate_vs_truth.svg` (each filter's files only when
//! it was swept).

pub mod eval;
pub mod grid;
pub mod plot;
pub mod truth;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use bioglove_core::fusion::FilterConfig;
use bioglove_core::{DeviceProfile, ImuId};
use serde::Serialize;
use serde_json::json;

use self::eval::{ANGLES, Dataset, Metrics, OffsetMode, PeerSamples, pool};
use self::grid::{GainRange, parallel_map};
use crate::stats::{self, BlandAltman, wrap_deg};

/// Which filters to sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FilterChoice {
    /// Madgwick β only.
    Madgwick,
    /// Mahony Kp × Ki only.
    Mahony,
    /// Madgwick and Mahony (the thesis's study).
    Both,
    /// VQF τ_acc × τ_mag only, with the default filter's step model (lag, coning).
    Vqf,
    /// Madgwick, Mahony and VQF.
    All,
}

/// Which angles an input is scored on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ScoreChoice {
    /// Roll only.
    Roll,
    /// Pitch only.
    Pitch,
    /// Yaw only.
    Yaw,
    /// All three.
    All,
}

impl ScoreChoice {
    fn mask(self) -> [bool; 3] {
        match self {
            ScoreChoice::Roll => [true, false, false],
            ScoreChoice::Pitch => [false, true, false],
            ScoreChoice::Yaw => [false, false, true],
            ScoreChoice::All => [true; 3],
        }
    }
}

/// Which IMU to study.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ImuChoice {
    /// The hand IMU (the distal one, which the thesis put on the angle gauge).
    Hand,
    /// The forearm IMU.
    Arm,
}

impl From<ImuChoice> for ImuId {
    fn from(c: ImuChoice) -> ImuId {
        match c {
            ImuChoice::Hand => ImuId::Hand,
            ImuChoice::Arm => ImuId::Arm,
        }
    }
}

/// Arguments of `bioglove tune`.
#[derive(Debug, Clone, clap::Args)]
pub struct TuneArgs {
    /// Recorded stream: a raw log or the glove's bare byte stream. Repeat it (with one
    /// `--truth` each) to pool several recordings, as the thesis pooled one per axis.
    #[arg(long, required = true)]
    pub input: Vec<PathBuf>,
    /// Ground truth CSV of each input: as `bioglove simulate` writes it (time, both IMUs'
    /// quaternions, static-hold flags), or a reference's angles (`t_s` and `roll_deg`,
    /// `pitch_deg` and/or `yaw_deg`, optional `static_hold`), e.g. an angle gauge.
    #[arg(long, required = true)]
    pub truth: Vec<PathBuf>,
    /// Which angle each input is scored on (give one per input, or none: all angles of every
    /// input). The thesis scored its roll, pitch and yaw recordings on that angle only.
    #[arg(long, value_enum)]
    pub score: Vec<ScoreChoice>,
    /// Output directory (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// The IMU whose angles are compared.
    #[arg(long, value_enum, default_value = "hand")]
    pub imu: ImuChoice,
    /// Loop rate given to a bare stream, which has no receive times, Hz.
    #[arg(long, default_value_t = 22.0)]
    pub rate: f64,
    /// Filters to sweep.
    #[arg(long, value_enum, default_value = "both")]
    pub filter: FilterChoice,
    /// Madgwick β grid, START:STOP:STEP or one value.
    #[arg(long, default_value = "0:1:0.001", value_parser = GainRange::parse)]
    pub beta: GainRange,
    /// Mahony Kp grid, START:STOP:STEP or one value.
    #[arg(long, default_value = "0:5:0.01", value_parser = GainRange::parse)]
    pub kp: GainRange,
    /// Mahony Ki grid (1/s), START:STOP:STEP or one value. The default is the thesis's grid,
    /// 501 × 101 points with the Kp default: about 1.8 ms of CPU per point for three 2-minute
    /// recordings, so a minute or two on two cores; `--ki 0:1:0.05` is five times faster.
    #[arg(long, default_value = "0:1:0.01", value_parser = GainRange::parse)]
    pub ki: GainRange,
    /// VQF accelerometer time constant grid τ_acc (s), START:STOP:STEP or one value.
    #[arg(long, default_value = "0.5:6:0.5", value_parser = GainRange::parse)]
    pub tau_acc: GainRange,
    /// VQF magnetometer time constant grid τ_mag (s), START:STOP:STEP or one value.
    #[arg(long, default_value = "2:20:2", value_parser = GainRange::parse)]
    pub tau_mag: GainRange,
    /// Seconds dropped from each end of the recording before scoring (the thesis dropped 10 s).
    /// Reduced automatically for recordings shorter than four times this.
    #[arg(long, default_value_t = 10.0)]
    pub trim_s: f64,
    /// How the constant offset between estimate and truth is removed.
    #[arg(long, value_enum, default_value = "rest")]
    pub offset: OffsetMode,
    /// Replace the receive times by a constant step of this many seconds per frame, as the
    /// thesis did (0.045 s); by default the measured receive times are used.
    #[arg(long)]
    pub fixed_dt: Option<f64>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Also print the summary JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

/// The best grid point for one angle.
#[derive(Debug, Clone, Copy, Serialize)]
struct Best {
    /// Index into the grid.
    #[serde(skip)]
    index: usize,
    /// RMSE there, degrees.
    rmse_deg: f64,
}

/// Results of one filter's sweep.
struct Sweep {
    configs: Vec<FilterConfig>,
    metrics: Vec<Metrics>,
    /// Angles scored by at least one recording; the others are left out of the distance.
    active: [bool; 3],
}

impl Sweep {
    fn best(&self, ma3: bool) -> [Option<Best>; 3] {
        std::array::from_fn(|k| {
            let values: Vec<f64> = self
                .metrics
                .iter()
                .map(|m| {
                    if ma3 {
                        m.rmse_ma3_deg[k]
                    } else {
                        m.rmse_deg[k]
                    }
                })
                .collect();
            stats::argmin(&values).map(|index| Best {
                index,
                rmse_deg: values[index],
            })
        })
    }

    /// The scored RMSE triple of a grid point, unscored angles at 0.
    fn point(&self, m: &Metrics) -> [f64; 3] {
        std::array::from_fn(|k| if self.active[k] { m.rmse_deg[k] } else { 0.0 })
    }

    /// Euclidean distance of a grid point from the origin: the thesis's global criterion.
    fn distance(&self, m: &Metrics) -> f64 {
        self.point(m).iter().map(|r| r * r).sum::<f64>().sqrt()
    }

    fn global(&self) -> Option<usize> {
        let pts: Vec<[f64; 3]> = self.metrics.iter().map(|m| self.point(m)).collect();
        stats::closest_to_origin(&pts)
    }
}

fn gains_json(c: &FilterConfig) -> serde_json::Value {
    match *c {
        FilterConfig::Madgwick { beta } => json!({ "beta": beta }),
        FilterConfig::Mahony { kp, ki } => json!({ "kp": kp, "ki": ki }),
        FilterConfig::Vqf {
            tau_acc,
            tau_mag,
            lag,
            coning,
        } => json!({ "tau_acc": tau_acc, "tau_mag": tau_mag, "lag": lag, "coning": coning }),
    }
}

fn gains_text(c: &FilterConfig) -> String {
    match *c {
        FilterConfig::Madgwick { beta } => format!("β = {beta}"),
        FilterConfig::Mahony { kp, ki } => format!("Kp = {kp}, Ki = {ki}"),
        FilterConfig::Vqf {
            tau_acc,
            tau_mag,
            lag,
            coning,
        } => {
            format!("τ_acc = {tau_acc} s, τ_mag = {tau_mag} s, lag = {lag}, coning = {coning}")
        }
    }
}

fn fmt_opt(v: Option<f64>) -> String {
    v.filter(|x| x.is_finite())
        .map_or_else(|| "–".to_string(), |x| format!("{x:.3}"))
}

/// Runs the study.
pub fn run(args: &TuneArgs) -> anyhow::Result<()> {
    let started = Instant::now();
    if let Some(dt) = args.fixed_dt
        && !(dt.is_finite() && dt > 0.0)
    {
        bail!("--fixed-dt must be a positive number of seconds");
    }
    if !(args.trim_s.is_finite() && args.trim_s >= 0.0) {
        bail!("--trim-s must be a number of seconds >= 0");
    }
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if threads == 0 {
        bail!("--threads must be at least 1");
    }
    let imu: ImuId = args.imu.into();

    if args.input.len() != args.truth.len() {
        bail!(
            "give one --truth per --input ({} inputs, {} truths)",
            args.input.len(),
            args.truth.len()
        );
    }
    if !args.score.is_empty() && args.score.len() != args.input.len() {
        bail!(
            "give one --score per --input, or none ({} inputs, {} scores)",
            args.input.len(),
            args.score.len()
        );
    }
    let scores: Vec<[bool; 3]> = (0..args.input.len())
        .map(|d| args.score.get(d).map_or([true; 3], |s| s.mask()))
        .collect();
    let mut datasets = Vec::new();
    let mut decoder_stats = Vec::new();
    let mut trim_used = Vec::new();
    for (d, (path, truth_path)) in args.input.iter().zip(&args.truth).enumerate() {
        let (dataset, stats, trim_s) = load_dataset(path, truth_path, scores[d], imu, args)?;
        datasets.push(dataset);
        decoder_stats.push(
            json!({ "input": path.display().to_string(), "kind": stats.0, "decoder": stats.1 }),
        );
        trim_used.push(trim_s);
    }
    for k in 0..3 {
        if !scores.iter().any(|s| s[k]) {
            continue;
        }
        if args.offset != OffsetMode::None
            && datasets
                .iter()
                .zip(&scores)
                .all(|(d, s)| !s[k] || d.offset_samples[k].is_empty())
        {
            eprintln!(
                "warning: no samples to estimate the {} offset from (rule {}); none removed",
                ANGLES[k],
                offset_name(args.offset)
            );
        }
    }
    let active: [bool; 3] = std::array::from_fn(|k| scores.iter().any(|s| s[k]));
    let evaluate = |config: FilterConfig| -> Metrics {
        let sums: Vec<_> = datasets.iter().map(|d| d.evaluate(config)).collect();
        pool(&sums, &scores)
    };

    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    use FilterChoice::{All, Both, Madgwick, Mahony, Vqf};
    let do_madgwick = matches!(args.filter, Madgwick | Both | All);
    let do_mahony = matches!(args.filter, Mahony | Both | All);
    let do_vqf = matches!(args.filter, Vqf | All);

    // Every grid point of one filter, in parallel, timed.
    let sweep = |name: &str, configs: Vec<FilterConfig>| -> Sweep {
        let t = Instant::now();
        let metrics = parallel_map(configs.len(), threads, name, |i| evaluate(configs[i]));
        eprintln!(
            "{name}: {} grid points in {:.1} s",
            configs.len(),
            t.elapsed().as_secs_f64()
        );
        Sweep {
            configs,
            metrics,
            active,
        }
    };
    let madgwick = do_madgwick.then(|| {
        let betas = args.beta.values();
        sweep(
            "madgwick β",
            betas
                .into_iter()
                .map(|beta| FilterConfig::Madgwick { beta })
                .collect(),
        )
    });
    let (kps, kis) = (args.kp.values(), args.ki.values());
    let mahony = do_mahony.then(|| {
        // Ki-major order: index = ki_index × |Kp| + kp_index (the heat map's layout).
        sweep(
            "mahony Kp×Ki",
            kis.iter()
                .flat_map(|&ki| kps.iter().map(move |&kp| FilterConfig::Mahony { kp, ki }))
                .collect(),
        )
    });

    let (tau_accs, tau_mags) = (args.tau_acc.values(), args.tau_mag.values());
    let vqf = do_vqf.then(|| {
        // The step model is the default filter's: the grid is over the gains alone.
        let (lag, coning) = match FilterConfig::default() {
            FilterConfig::Vqf { lag, coning, .. } => (lag, coning),
            _ => (0.0, false),
        };
        // τ_mag-major order, as Mahony's (the heat map's layout).
        sweep(
            "vqf τ_acc×τ_mag",
            tau_mags
                .iter()
                .flat_map(|&tau_mag| {
                    tau_accs.iter().map(move |&tau_acc| FilterConfig::Vqf {
                        tau_acc,
                        tau_mag,
                        lag,
                        coning,
                    })
                })
                .collect(),
        )
    });

    // The chosen configuration for the detailed figures: Madgwick's global β when swept, else
    // Mahony's, else VQF's.
    let chosen = [&madgwick, &mahony, &vqf]
        .into_iter()
        .find_map(|s| s.as_ref().and_then(|s| s.global().map(|i| s.configs[i])));

    let samples: usize = datasets.iter().map(|d| d.samples.len()).sum();
    let scored: usize = datasets.iter().map(|d| d.scored.len()).sum();
    let still: usize = datasets
        .iter()
        .map(|d| d.scored.iter().filter(|&&i| d.static_hold[i]).count())
        .sum();
    let mut summary = json!({
        "inputs": decoder_stats,
        "truths": args.truth.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
        "scored_angles": scores.iter().map(|s| ANGLES.iter().zip(s).filter(|(_, b)| **b).map(|(a, _)| *a).collect::<Vec<_>>()).collect::<Vec<_>>(),
        "imu": imu_name(imu),
        "samples": samples,
        "scored_samples": scored,
        "static_samples": still,
        "trim_s": trim_used,
        "offset_rule": args.offset,
        "fixed_dt_s": args.fixed_dt,
        "threads": threads,
    });
    let mut md = String::new();
    let _ = writeln!(md, "# Offline gain study\n");
    for (d, path) in args.input.iter().enumerate() {
        let ds = &datasets[d];
        let which: Vec<&str> = ANGLES
            .iter()
            .zip(&scores[d])
            .filter(|(_, b)| **b)
            .map(|(a, _)| *a)
            .collect();
        let _ = writeln!(
            md,
            "- `{}` with truth `{}`: {} frames of the {} IMU, {} scored ({} in static holds) after trimming {:.1} s from each end; scored on {}.",
            path.display(),
            args.truth[d].display(),
            ds.samples.len(),
            imu_name(imu),
            ds.scored.len(),
            ds.scored.iter().filter(|&&i| ds.static_hold[i]).count(),
            trim_used[d],
            which.join(", ")
        );
    }
    let _ = writeln!(
        md,
        "\nOffset rule `{}`; RMSE per angle pooled over the recordings scored on it.\n",
        offset_name(args.offset)
    );
    let _ = writeln!(
        md,
        "| Filter | Roll RMSE (°) | Pitch RMSE (°) | Yaw RMSE (°) |"
    );
    let _ = writeln!(md, "|---|---|---|---|");

    for (name, sweep) in [("madgwick", &madgwick), ("mahony", &mahony), ("vqf", &vqf)] {
        let Some(sweep) = sweep else { continue };
        let best = sweep.best(false);
        let best_ma3 = sweep.best(true);
        let per_angle = |b: &[Option<Best>; 3]| {
            let mut o = serde_json::Map::new();
            for (k, a) in ANGLES.iter().enumerate() {
                if let Some(b) = b[k] {
                    let mut v = gains_json(&sweep.configs[b.index]);
                    v["rmse_deg"] = json!(b.rmse_deg);
                    o.insert(a.to_string(), v);
                }
            }
            serde_json::Value::Object(o)
        };
        let global = sweep.global();
        let mut entry = json!({
            "points": sweep.configs.len(),
            "best": per_angle(&best),
            "best_ma3": per_angle(&best_ma3),
        });
        let (grid, title) = match name {
            "madgwick" => (json!({ "beta": args.beta.to_string() }), "Madgwick"),
            "mahony" => (
                json!({ "kp": args.kp.to_string(), "ki": args.ki.to_string() }),
                "Mahony",
            ),
            _ => (
                json!({ "tau_acc": args.tau_acc.to_string(), "tau_mag": args.tau_mag.to_string() }),
                "VQF",
            ),
        };
        entry["grid"] = grid;
        let cell = |b: Option<Best>| {
            b.map_or("–".into(), |b| {
                format!(
                    "{:.3} ({})",
                    b.rmse_deg,
                    gains_text(&sweep.configs[b.index])
                )
            })
        };
        let _ = writeln!(
            md,
            "| {title}, best per angle | {} | {} | {} |",
            cell(best[0]),
            cell(best[1]),
            cell(best[2])
        );
        let _ = writeln!(
            md,
            "| {title} (3-sample average), best per angle | {} | {} | {} |",
            cell(best_ma3[0]),
            cell(best_ma3[1]),
            cell(best_ma3[2])
        );
        if let Some(g) = global {
            let m = &sweep.metrics[g];
            let mut gj = gains_json(&sweep.configs[g]);
            gj["rmse_deg"] = json!(m.rmse_deg);
            gj["rmse_ma3_deg"] = json!(m.rmse_ma3_deg);
            gj["rmse_static_deg"] = json!(m.rmse_static_deg);
            gj["max_abs_deg"] = json!(m.max_abs_deg);
            gj["offset_deg"] = json!(m.offset_deg);
            gj["distance_deg"] = json!(sweep.distance(m));
            entry["global"] = gj;
            let g_text = gains_text(&sweep.configs[g]);
            let _ = writeln!(
                md,
                "| {title}, global {g_text} | {:.3} | {:.3} | {:.3} |",
                m.rmse_deg[0], m.rmse_deg[1], m.rmse_deg[2]
            );
            let _ = writeln!(
                md,
                "| {title}, global {g_text}, static holds only | {} | {} | {} |",
                fmt_opt(m.rmse_static_deg[0]),
                fmt_opt(m.rmse_static_deg[1]),
                fmt_opt(m.rmse_static_deg[2])
            );
        }
        summary[name] = entry;
    }

    // Sweep tables.
    if let Some(s) = &madgwick {
        write_sweep_csv(&args.out.join("madgwick.csv"), "beta", s, |c| match *c {
            FilterConfig::Madgwick { beta } => format!("{beta}"),
            FilterConfig::Mahony { .. } => String::new(),
            FilterConfig::Vqf { .. } => String::new(),
        })?;
        let betas: Vec<f64> = args.beta.values();
        let raw: Vec<[f64; 3]> = s.metrics.iter().map(|m| m.rmse_deg).collect();
        let ma3: Vec<[f64; 3]> = s.metrics.iter().map(|m| m.rmse_ma3_deg).collect();
        let marked = s.global().map(|i| betas[i]);
        write_file(
            &args.out.join("rmse_vs_beta.svg"),
            &plot::rmse_vs_gain("beta", &betas, &raw, &ma3, marked),
        )?;
    }
    if let Some(s) = &mahony {
        write_sweep_csv(&args.out.join("mahony.csv"), "kp,ki", s, |c| match *c {
            FilterConfig::Mahony { kp, ki } => format!("{kp},{ki}"),
            FilterConfig::Madgwick { .. } => String::new(),
            FilterConfig::Vqf { .. } => String::new(),
        })?;
        let distance: Vec<f64> = s.metrics.iter().map(|m| s.distance(m)).collect();
        let marked = s.global().and_then(|i| match s.configs[i] {
            FilterConfig::Mahony { kp, ki } => Some((kp, ki)),
            FilterConfig::Madgwick { .. } => None,
            FilterConfig::Vqf { .. } => None,
        });
        write_file(
            &args.out.join("mahony_map.svg"),
            &plot::gain_map("Mahony", ("Kp", "Ki"), &kps, &kis, &distance, marked),
        )?;
    }
    if let Some(s) = &vqf {
        let gains = |c: &FilterConfig| match *c {
            FilterConfig::Vqf {
                tau_acc, tau_mag, ..
            } => Some((tau_acc, tau_mag)),
            FilterConfig::Madgwick { .. } | FilterConfig::Mahony { .. } => None,
        };
        write_sweep_csv(&args.out.join("vqf.csv"), "tau_acc,tau_mag", s, |c| {
            gains(c).map_or_else(String::new, |(a, m)| format!("{a},{m}"))
        })?;
        let distance: Vec<f64> = s.metrics.iter().map(|m| s.distance(m)).collect();
        let marked = s.global().and_then(|i| gains(&s.configs[i]));
        write_file(
            &args.out.join("vqf_map.svg"),
            &plot::gain_map(
                "VQF",
                ("tau_acc (s)", "tau_mag (s)"),
                &tau_accs,
                &tau_mags,
                &distance,
                marked,
            ),
        )?;
    }

    // Detailed look at the chosen configuration: Bland-Altman and estimate vs truth.
    if let Some(config) = chosen {
        let corrected: Vec<[Vec<f64>; 3]> = datasets
            .iter()
            .map(|d| d.corrected(&d.estimate(config)))
            .collect();
        let mut ba_all = serde_json::Map::new();
        let mut ba_static = serde_json::Map::new();
        let _ = writeln!(
            md,
            "\n## Agreement at {} ({}), Bland-Altman\n",
            gains_text(&config),
            config.name()
        );
        let _ = writeln!(
            md,
            "| Angle | Samples | Mean difference (°) | SD (°) | Lower limit (°) | Upper limit (°) |"
        );
        let _ = writeln!(md, "|---|---|---|---|---|---|");
        let mut panels: [(Vec<f64>, Vec<f64>, Vec<f64>); 3] = Default::default();
        for (k, angle) in ANGLES.iter().enumerate() {
            let (mut diffs, mut means, mut still) = (Vec::new(), Vec::new(), Vec::new());
            for (d, ds) in datasets.iter().enumerate() {
                if !scores[d][k] {
                    continue;
                }
                let first_panel = panels[k].0.is_empty();
                for &i in &ds.scored {
                    let truth = ds.truth_deg[i][k];
                    let diff = wrap_deg(corrected[d][k][i] - truth);
                    diffs.push(diff);
                    means.push(wrap_deg(truth + 0.5 * diff));
                    still.push(ds.static_hold[i]);
                    if first_panel {
                        panels[k].0.push(ds.samples[i].t_s);
                        panels[k].1.push(corrected[d][k][i]);
                        panels[k].2.push(truth);
                    }
                }
            }
            let static_diffs: Vec<f64> = diffs
                .iter()
                .zip(&still)
                .filter(|(_, s)| **s)
                .map(|(d, _)| *d)
                .collect();
            for (label, d, map) in [
                ("all", &diffs, &mut ba_all),
                ("static holds", &static_diffs, &mut ba_static),
            ] {
                if let Some(ba) = BlandAltman::from_differences(d) {
                    map.insert(angle.to_string(), json!(ba));
                    let _ = writeln!(
                        md,
                        "| {angle} ({label}) | {} | {:.3} | {:.3} | {:.3} | {:.3} |",
                        ba.n, ba.mean_diff, ba.sd_diff, ba.lower_limit, ba.upper_limit
                    );
                }
            }
            if let Some(ba) = BlandAltman::from_differences(&diffs) {
                write_file(
                    &args.out.join(format!("bland_altman_{angle}.svg")),
                    &plot::bland_altman(angle, &means, &diffs, &still, &ba),
                )?;
            }
        }
        // Per static hold, as the thesis's figure 3.25 "RMSE analysis for each step".
        let mut holds_json = Vec::new();
        let _ = writeln!(md, "\n## Static holds at {}\n", gains_text(&config));
        let _ = writeln!(
            md,
            "| Recording | Angle | Hold | From (s) | To (s) | True angle (°) | RMSE (°) |"
        );
        let _ = writeln!(md, "|---|---|---|---|---|---|---|");
        for (d, ds) in datasets.iter().enumerate() {
            for (h, hold) in static_holds(ds).iter().enumerate() {
                for (k, angle) in ANGLES.iter().enumerate() {
                    if !scores[d][k] {
                        continue;
                    }
                    let errors: Vec<f64> = hold
                        .iter()
                        .map(|&i| wrap_deg(corrected[d][k][i] - ds.truth_deg[i][k]))
                        .collect();
                    let truth: Vec<f64> = hold.iter().map(|&i| ds.truth_deg[i][k]).collect();
                    let (Some(rmse), Some(mean_truth)) =
                        (stats::rmse(&errors), stats::mean(&truth))
                    else {
                        continue;
                    };
                    let (from, to) = (
                        ds.samples[hold[0]].t_s,
                        ds.samples[hold[hold.len() - 1]].t_s,
                    );
                    holds_json.push(json!({
                        "recording": d, "angle": angle, "hold": h, "from_s": from, "to_s": to,
                        "truth_deg": mean_truth, "rmse_deg": rmse, "samples": hold.len(),
                    }));
                    let _ = writeln!(
                        md,
                        "| {} | {angle} | {h} | {from:.1} | {to:.1} | {mean_truth:.1} | {rmse:.3} |",
                        args.input[d].display()
                    );
                }
            }
        }
        summary["chosen"] = json!({
            "filter": config.name(),
            "gains": gains_json(&config),
            "bland_altman": ba_all,
            "bland_altman_static": ba_static,
            "static_holds": holds_json,
        });
        let title = format!(
            "{} IMU, {} {}: estimate vs truth",
            imu_name(imu),
            config.name(),
            gains_text(&config)
        );
        write_file(
            &args.out.join("estimate_vs_truth.svg"),
            &plot::estimate_vs_truth(&panels, &title),
        )?;
    }

    let elapsed = started.elapsed().as_secs_f64();
    summary["elapsed_s"] = json!(elapsed);
    let _ = writeln!(md, "\nFinished in {elapsed:.1} s on {threads} thread(s).");
    let text = serde_json::to_string_pretty(&summary)?;
    write_file(&args.out.join("summary.json"), &Ok(text.clone()))?;
    write_file(&args.out.join("summary.md"), &Ok(md))?;
    if args.json {
        println!("{text}");
    } else {
        eprintln!("wrote the study to {}", args.out.display());
    }
    Ok(())
}

/// Decodes one input, pairs it with its truth and builds its dataset; also returns the input's
/// kind and decoder counters, and the trim actually used.
fn load_dataset(
    path: &Path,
    truth_path: &Path,
    scores: [bool; 3],
    imu: ImuId,
    args: &TuneArgs,
) -> anyhow::Result<(
    Dataset,
    (
        crate::replay::InputKind,
        bioglove_core::protocol::DecoderStats,
    ),
    f64,
)> {
    let input = crate::replay::read_input(path, args.rate)?;
    for w in &input.warnings {
        eprintln!("warning: {}: {w}", path.display());
    }
    let mut samples = input.samples_of(imu);
    let other_imu = match imu {
        ImuId::Hand => ImuId::Arm,
        ImuId::Arm => ImuId::Hand,
    };
    let mut peer = PeerSamples {
        samples: input.samples_of(other_imu),
        lost_before: input.lost_before_of(other_imu),
        before: input.samples_before_of(imu, other_imu),
    };
    if samples.is_empty() {
        bail!(
            "{} holds no frames of the {} IMU",
            path.display(),
            imu_name(imu)
        );
    }
    // Frames lost before each sample, so the tracker's steps are the session's; with made-up
    // times every step is one period and none is lost.
    let mut lost_before = input.lost_before_of(imu);
    if let Some(dt) = args.fixed_dt {
        for (k, s) in samples.iter_mut().enumerate() {
            s.t_s = k as f64 * dt;
        }
        lost_before.clear();
        for (k, s) in peer.samples.iter_mut().enumerate() {
            s.t_s = k as f64 * dt;
        }
        peer.lost_before.clear();
    }
    let truth = truth::TruthTable::read(truth_path)?;
    // A bare stream's times are made up from --rate: matched to a simulator truth's receive
    // times by nearness, they would pair the frames of an unrelated recording without a word.
    // Such a truth lists which frames arrived, so only an equal frame count may pair them.
    let synthetic_times = args.fixed_dt.is_some()
        || (input.kind == crate::replay::InputKind::Stream && truth.has_receive_times(imu));
    let aligned = truth
        .align(imu, &samples, synthetic_times)
        .with_context(|| format!("pairing {} with {}", path.display(), truth_path.display()))?;
    for (k, angle) in ANGLES.iter().enumerate() {
        if scores[k] && !aligned.available[k] {
            bail!(
                "{} gives no {angle}; score this recording on the angles it has (--score)",
                truth_path.display()
            );
        }
    }
    let duration = samples.last().map_or(0.0, |s| s.t_s) - samples[0].t_s;
    let mut trim_s = args.trim_s;
    if duration < 4.0 * trim_s {
        trim_s = duration / 10.0;
        eprintln!(
            "note: {} lasts {duration:.1} s; trimming {trim_s:.1} s from each end instead of {}",
            path.display(),
            args.trim_s
        );
    }
    let mut dataset = Dataset::new(
        samples,
        aligned.truth_deg,
        aligned.static_hold,
        trim_s,
        args.offset,
        DeviceProfile::GLOVE,
    )
    .and_then(|d| d.with_lost_frames(lost_before))
    .and_then(|d| {
        if peer.samples.is_empty() {
            Ok(d)
        } else {
            d.with_peer(peer)
        }
    })
    .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    let scored = restrict(&dataset.scored, &aligned.covered);
    if scored.len() < 2 {
        bail!(
            "the truth covers fewer than two scored frames of {}: do the input and the truth belong together?",
            path.display()
        );
    }
    dataset.set_scored(scored, args.offset);
    Ok((dataset, (input.kind, input.stats), trim_s))
}

fn offset_name(o: OffsetMode) -> String {
    use clap::ValueEnum as _;
    o.to_possible_value()
        .map_or_else(String::new, |v| v.get_name().to_string())
}

fn imu_name(imu: ImuId) -> &'static str {
    match imu {
        ImuId::Hand => "hand",
        ImuId::Arm => "arm",
    }
}

/// The scored samples of a dataset grouped into static holds: maximal runs of consecutive
/// scored samples flagged static, at least three samples long.
fn static_holds(ds: &Dataset) -> Vec<Vec<usize>> {
    let mut holds: Vec<Vec<usize>> = Vec::new();
    let mut current: Vec<usize> = Vec::new();
    for &i in &ds.scored {
        let continues = current.last().is_some_and(|&last| last + 1 == i);
        if ds.static_hold[i] && (current.is_empty() || continues) {
            current.push(i);
            continue;
        }
        if current.len() >= 3 {
            holds.push(std::mem::take(&mut current));
        }
        current.clear();
        if ds.static_hold[i] {
            current.push(i);
        }
    }
    if current.len() >= 3 {
        holds.push(current);
    }
    holds
}

/// The scored indices that also have truth.
fn restrict(scored: &[usize], covered: &[bool]) -> Vec<usize> {
    scored.iter().copied().filter(|&i| covered[i]).collect()
}

fn write_file(path: &Path, content: &Result<String, String>) -> anyhow::Result<()> {
    let content = content
        .as_ref()
        .map_err(|e| anyhow::anyhow!("{e} ({})", path.display()))?;
    std::fs::write(path, content).with_context(|| format!("cannot write {}", path.display()))
}

fn write_sweep_csv(
    path: &Path,
    gain_cols: &str,
    sweep: &Sweep,
    gains: impl Fn(&FilterConfig) -> String,
) -> anyhow::Result<()> {
    let mut s = String::new();
    let _ = write!(s, "{gain_cols}");
    for prefix in ["rmse", "rmse_ma3", "rmse_static", "max_abs", "offset"] {
        for a in ANGLES {
            let _ = write!(s, ",{prefix}_{a}_deg");
        }
    }
    s.push('\n');
    let num = |v: f64| {
        if v.is_finite() {
            format!("{v:.6}")
        } else {
            String::new()
        }
    };
    for (c, m) in sweep.configs.iter().zip(&sweep.metrics) {
        s.push_str(&gains(c));
        for v in m.rmse_deg.iter().chain(&m.rmse_ma3_deg) {
            let _ = write!(s, ",{}", num(*v));
        }
        for v in &m.rmse_static_deg {
            let _ = write!(s, ",{}", v.map_or(String::new(), num));
        }
        for v in m.max_abs_deg.iter().chain(&m.offset_deg) {
            let _ = write!(s, ",{}", num(*v));
        }
        s.push('\n');
    }
    write_file(path, &Ok(s))
}
