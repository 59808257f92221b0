//! The start-up benchmark: how long a magnetic disturbance present from the first sample keeps
//! the hand–forearm relative heading wrong.
//!
//! Each case is one simulated evaluation of a library scenario with an extra field at the hand
//! IMU at full strength from before the first frame. Its direction is uniform on the sphere, its
//! strength 25–100 % of the Earth's field, and in half the cases it leaves (over 0.1–10 s, from
//! 8 s to 60 % of the scenario), in the others it stays to the end; all drawn from the case's
//! seed. The simulated notifications go through the wire decoder into an evaluation session per
//! filter; each pair's relative heading is compared with the truth's.
//!
//! The relative-heading error of a pair is the rotation about the vertical that separates the
//! estimated hand from the true one once the estimated forearm is laid onto the true forearm
//! (the swing-twist decomposition's twist about the earth's z). Reported per filter: the share of
//! cases whose error has settled under [`SETTLED_DEG`] for good by 10, 20, 30 s and by the end,
//! the median settling time, the mean error after 30 s, and the share of pairs whose error is
//! over [`SETTLED_DEG`] while the session says the relative heading is trustworthy (neither held
//! nor unconfirmed: the honesty of the quality mark).

use std::collections::HashMap;
use std::fmt::Write as _;
use std::ops::ControlFlow;

use anyhow::{Context, bail};
use bioglove_core::fusion::FilterConfig;
use bioglove_core::session::{EvaluationSession, EvaluationSetup};
use bioglove_core::{ImuId, Limb, Placement};
use bioglove_sim::rng::SimRng;
use bioglove_sim::{MagneticDisturbance, Scenario, SimConfig, Timing, simulate};
use nalgebra::{UnitQuaternion, Vector3};
use serde::Serialize;

use crate::scored_pairs::for_each_scored_pair;
use crate::stats;
use crate::tune::grid::parallel_map;

/// The error under which a relative heading counts as settled, degrees.
pub const SETTLED_DEG: f64 = 10.0;

/// Scenarios shorter than this are left out, seconds: a start-up needs time to show.
pub const MIN_DURATION_S: f64 = 30.0;

/// Arguments of the start-up benchmark.
#[derive(Debug, Clone, clap::Args)]
pub struct BenchStartupArgs {
    /// Cases to run (each its own seed, scenario, direction, strength and departure).
    #[arg(long, default_value_t = 40)]
    pub cases: u64,
    /// Seed of the first case; case k uses seed `first_seed + k`.
    #[arg(long, default_value_t = 1)]
    pub first_seed: u64,
    /// Filters, comma separated (as `bench broad`): `default`, `vqf`, `madgwick`, …
    #[arg(long, value_delimiter = ',', default_value = "default,vqf,madgwick")]
    pub filter: Vec<String>,
    /// Only these scenarios (repeatable; default: the library's scenarios of at least 30 s).
    #[arg(long)]
    pub scenario: Vec<String>,
    /// Print every case, not only the summary.
    #[arg(long)]
    pub all: bool,
    /// Print the results as JSON.
    #[arg(long)]
    pub json: bool,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// The glove's loop rate, Hz (its own is about 22; other IMUs run at 40 or more).
    #[arg(long, default_value_t = Timing::GLOVE.rate_hz)]
    pub rate_hz: f64,
}

/// What was drawn for one case.
#[derive(Debug, Clone, Serialize)]
pub struct Case {
    /// Seed of the simulation and of the draws.
    pub seed: u64,
    /// Scenario name.
    pub scenario: String,
    /// Direction of the extra field, earth frame (NWU), unit length.
    pub direction: [f64; 3],
    /// Its strength, mG.
    pub strength_mg: f64,
    /// When it starts leaving, seconds; `None`: it stays.
    pub leaves_at_s: Option<f64>,
    /// How long it takes to leave, seconds.
    pub ramp_s: f64,
}

/// The result of one case with one filter.
#[derive(Debug, Clone, Serialize)]
pub struct CaseResult {
    /// Index into the report's cases.
    pub case: usize,
    /// Filter name as given.
    pub filter: String,
    /// The time from which the error stays under [`SETTLED_DEG`]; `None`: not by the end.
    pub settled_s: Option<f64>,
    /// Error of the first scored pair, degrees.
    pub initial_error_deg: f64,
    /// Mean absolute error after 30 s, degrees (`None` for shorter scenarios).
    pub mean_error_after_30s_deg: Option<f64>,
    /// Largest absolute error, degrees.
    pub max_error_deg: f64,
    /// Pairs scored.
    pub pairs: usize,
    /// Of which wrong by more than [`SETTLED_DEG`] while the session called the relative
    /// heading trustworthy.
    pub wrong_but_trusted: usize,
    /// Scenario duration, seconds.
    pub duration_s: f64,
}

/// The JSON report.
#[derive(Debug, Clone, Serialize)]
pub struct StartupReport {
    /// The cases.
    pub cases: Vec<Case>,
    /// Every case with every filter.
    pub results: Vec<CaseResult>,
}

/// The rotation about the earth's vertical (degrees, wrapped) that separates the estimated hand
/// from the true one once the estimated forearm is laid onto the true forearm.
pub fn relative_heading_error_deg(
    est_hand: &UnitQuaternion<f64>,
    est_arm: &UnitQuaternion<f64>,
    true_hand: &UnitQuaternion<f64>,
    true_arm: &UnitQuaternion<f64>,
) -> f64 {
    let d = true_arm * est_arm.inverse() * est_hand * true_hand.inverse();
    let q = d.quaternion();
    // Twist about z of the swing-twist decomposition.
    stats::wrap_deg((2.0 * q.k.atan2(q.w)).to_degrees())
}

/// Draws case `k`'s disturbance and scenario.
pub fn draw_case(seed: u64, scenarios: &[Scenario], index: usize) -> Case {
    let mut rng = SimRng::stream(seed, "startup-disturbance");
    // Uniform on the sphere.
    let z = rng.uniform_range(-1.0, 1.0);
    let phi = rng.uniform_range(0.0, std::f64::consts::TAU);
    let r = (1.0 - z * z).sqrt();
    let direction = [r * phi.cos(), r * phi.sin(), z];
    let strength_mg = rng.uniform_range(0.25, 1.0) * bioglove_sim::EarthField::DEFAULT.total_mg;
    let scenario = &scenarios[index % scenarios.len()];
    let leaves = rng.chance(0.5);
    let leave_at = rng.uniform_range(8.0, (0.6 * scenario.duration_s).max(8.0));
    let ramp_s = rng.uniform_range(0.1, 10.0);
    Case {
        seed,
        scenario: scenario.name.clone(),
        direction,
        strength_mg,
        leaves_at_s: leaves.then_some(leave_at),
        ramp_s,
    }
}

fn sim_config(case: &Case, duration_s: f64, rate_hz: f64) -> SimConfig {
    // At full strength before the first frame: its approach ends at 0 s.
    let hold_s = match case.leaves_at_s {
        Some(t) => t,
        None => duration_s + 1.0,
    };
    SimConfig {
        seed: case.seed,
        limb: Limb::Right,
        placement: Placement::Top,
        scenario_disturbances: false,
        timing: Timing {
            rate_hz,
            ..Timing::GLOVE
        },
        disturbances: vec![MagneticDisturbance {
            imu: ImuId::Hand,
            start_s: -case.ramp_s,
            ramp_s: case.ramp_s,
            hold_s,
            peak_mg: case.strength_mg,
            direction_earth: case.direction,
        }],
        ..SimConfig::default()
    }
}

/// Runs one case with each filter.
fn run_case(
    index: usize,
    case: &Case,
    scenario: &Scenario,
    filters: &[(String, FilterConfig)],
    rate_hz: f64,
) -> anyhow::Result<Vec<CaseResult>> {
    let config = sim_config(case, scenario.duration_s, rate_hz);
    let sim = simulate(scenario, &config).with_context(|| format!("simulating case {index}"))?;
    let mut out = Vec::new();
    for (name, filter) in filters {
        let mut setup = EvaluationSetup::new("bench", config.limb, config.placement);
        setup.profile = config.profile;
        setup.filter = *filter;
        let mut session = EvaluationSession::new(setup, 0)
            .map_err(|e| anyhow::anyhow!("cannot start a session: {e}"))?;
        // (time, |error|, trusted)
        let mut errors: Vec<(f64, f64, bool)> = Vec::new();
        for_each_scored_pair(&sim, &config.profile, &mut session, |session, row| {
            if let Some(seg) = session.last_segments() {
                let e = relative_heading_error_deg(
                    &seg.hand,
                    &seg.arm,
                    &row.q_hand_segment,
                    &row.q_arm_segment,
                );
                errors.push((row.t_s, e.abs(), session.relative_heading_trusted()));
            }
            Ok::<_, anyhow::Error>(ControlFlow::Continue(()))
        })?;
        let Some(&(_, initial, _)) = errors.first() else {
            bail!("case {index}: no pair could be scored");
        };
        // Settled: from the pair after the last one over the threshold.
        let settled_s = match errors.iter().rposition(|e| e.1 >= SETTLED_DEG) {
            None => Some(errors[0].0),
            Some(i) if i + 1 < errors.len() => Some(errors[i + 1].0),
            Some(_) => None,
        };
        let late: Vec<f64> = errors.iter().filter(|e| e.0 >= 30.0).map(|e| e.1).collect();
        out.push(CaseResult {
            case: index,
            filter: name.clone(),
            settled_s,
            initial_error_deg: initial,
            mean_error_after_30s_deg: stats::mean(&late),
            max_error_deg: errors.iter().map(|e| e.1).fold(0.0, f64::max),
            pairs: errors.len(),
            wrong_but_trusted: errors.iter().filter(|e| e.2 && e.1 > SETTLED_DEG).count(),
            duration_s: scenario.duration_s,
        });
    }
    Ok(out)
}

/// Runs the benchmark.
pub fn bench(args: &BenchStartupArgs) -> anyhow::Result<StartupReport> {
    if args.cases == 0 {
        bail!("--cases must be at least 1");
    }
    let filters: Vec<(String, FilterConfig)> = args
        .filter
        .iter()
        .map(|f| FilterConfig::parse(f).map(|c| (f.clone(), c)))
        .collect::<Result<_, _>>()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let scenarios: Vec<Scenario> = if args.scenario.is_empty() {
        Scenario::list()
            .into_iter()
            .filter(|i| i.name != "mounting_calibration")
            .map(|i| Scenario::by_name(&i.name))
            .collect::<Result<Vec<_>, _>>()?
            .into_iter()
            .filter(|s| s.duration_s >= MIN_DURATION_S)
            .collect()
    } else {
        args.scenario
            .iter()
            .map(|n| Scenario::by_name(n))
            .collect::<Result<_, _>>()?
    };
    if scenarios.is_empty() {
        bail!("no scenario to run");
    }
    let cases: Vec<Case> = (0..args.cases)
        .map(|k| draw_case(args.first_seed + k, &scenarios, k as usize))
        .collect();
    let by_name: HashMap<&str, &Scenario> =
        scenarios.iter().map(|s| (s.name.as_str(), s)).collect();
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if threads == 0 {
        bail!("--threads must be at least 1");
    }
    let results = parallel_map(cases.len(), threads, "bench startup", |i| {
        run_case(
            i,
            &cases[i],
            by_name[cases[i].scenario.as_str()],
            &filters,
            args.rate_hz,
        )
    });
    let mut rows = Vec::new();
    for r in results {
        rows.extend(r?);
    }
    Ok(StartupReport {
        cases,
        results: rows,
    })
}

/// Share of `rows` settled by `t_s` (relative to each row's own start), as a percentage.
fn settled_by(rows: &[&CaseResult], t_s: f64) -> f64 {
    let n = rows
        .iter()
        .filter(|r| r.settled_s.is_some_and(|s| s <= t_s))
        .count();
    100.0 * n as f64 / rows.len().max(1) as f64
}

/// The text report.
pub fn summary_text(report: &StartupReport, args: &BenchStartupArgs) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Relative heading after a disturbed start-up: {} cases (field at the hand 25–100 % of the \
         Earth's, any direction; half leave, half stay)\n",
        report.cases.len()
    );
    let _ = writeln!(
        s,
        "| Filter | Cases | Leaves | Settled < {SETTLED_DEG}° by 10 s | by 20 s | by 30 s | by the end | \
         Median settling s | Mean error after 30 s | Wrong but trusted |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
    for filter in &args.filter {
        for leaves in [None, Some(true), Some(false)] {
            let rows: Vec<&CaseResult> = report
                .results
                .iter()
                .filter(|r| {
                    &r.filter == filter
                        && leaves.is_none_or(|l| report.cases[r.case].leaves_at_s.is_some() == l)
                })
                .collect();
            if rows.is_empty() {
                continue;
            }
            let mut times: Vec<f64> = rows
                .iter()
                .map(|r| r.settled_s.unwrap_or(f64::INFINITY))
                .collect();
            times.sort_by(f64::total_cmp);
            let median = times[times.len() / 2];
            let late: Vec<f64> = rows
                .iter()
                .filter_map(|r| r.mean_error_after_30s_deg)
                .collect();
            let pairs: usize = rows.iter().map(|r| r.pairs).sum();
            let wrong: usize = rows.iter().map(|r| r.wrong_but_trusted).sum();
            let _ = writeln!(
                s,
                "| {filter} | {} | {} | {:.0} % | {:.0} % | {:.0} % | {:.0} % | {} | {} | {:.1} % |",
                rows.len(),
                match leaves {
                    None => "all",
                    Some(true) => "yes",
                    Some(false) => "no",
                },
                settled_by(&rows, 10.0),
                settled_by(&rows, 20.0),
                settled_by(&rows, 30.0),
                settled_by(&rows, f64::INFINITY),
                if median.is_finite() {
                    format!("{median:.1}")
                } else {
                    "never".into()
                },
                stats::mean(&late).map_or("–".into(), |v| format!("{v:.1}°")),
                100.0 * wrong as f64 / pairs.max(1) as f64,
            );
        }
    }
    if args.all {
        let _ = writeln!(
            s,
            "\n| Case | Scenario | Strength mG | Direction | Leaves at s | Filter | Initial ° | Settled s | Max ° | Wrong but trusted |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
        for r in &report.results {
            let c = &report.cases[r.case];
            let d = Vector3::from(c.direction);
            let _ = writeln!(
                s,
                "| {} | {} | {:.0} | ({:.2}, {:.2}, {:.2}) | {} | {} | {:.1} | {} | {:.1} | {} |",
                r.case,
                c.scenario,
                c.strength_mg,
                d.x,
                d.y,
                d.z,
                c.leaves_at_s.map_or("stays".into(), |t| format!("{t:.1}")),
                r.filter,
                r.initial_error_deg,
                r.settled_s.map_or("never".into(), |t| format!("{t:.1}")),
                r.max_error_deg,
                r.wrong_but_trusted,
            );
        }
    }
    s
}

/// Runs the start-up benchmark and prints its report.
pub fn run(args: &BenchStartupArgs) -> anyhow::Result<()> {
    let started = std::time::Instant::now();
    let report = bench(args)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", summary_text(&report, args));
    }
    eprintln!(
        "{} cases × {} filters in {:.1} s",
        report.cases.len(),
        args.filter.len(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_error_is_the_turn_about_the_vertical_between_the_relative_orientations() {
        let arm = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0);
        let hand = UnitQuaternion::from_euler_angles(-0.1, 0.5, 0.4);
        // The whole glove turned: no relative error.
        let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.7);
        let e = relative_heading_error_deg(&(turn * hand), &(turn * arm), &hand, &arm);
        assert!(e.abs() < 1e-9, "{e}");
        // The hand alone turned by 40° about the vertical.
        let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 40f64.to_radians());
        let e = relative_heading_error_deg(&(turn * hand), &arm, &hand, &arm);
        assert!((e - 40.0).abs() < 1e-9, "{e}");
    }

    #[test]
    fn cases_cover_leaving_and_staying_fields_of_every_strength() {
        let scenarios = vec![Scenario::by_name("random").unwrap()];
        let cases: Vec<Case> = (0..40).map(|k| draw_case(k, &scenarios, 0)).collect();
        let leaving = cases.iter().filter(|c| c.leaves_at_s.is_some()).count();
        assert!((10..=30).contains(&leaving), "{leaving}");
        let (lo, hi) = cases.iter().fold((f64::MAX, 0.0f64), |(lo, hi), c| {
            (lo.min(c.strength_mg), hi.max(c.strength_mg))
        });
        assert!(
            (120.0..200.0).contains(&lo) && hi <= 480.0 && hi > 400.0,
            "{lo}…{hi}"
        );
        // Upward and downward fields both occur.
        assert!(cases.iter().any(|c| c.direction[2] > 0.5));
        assert!(cases.iter().any(|c| c.direction[2] < -0.5));
    }
}
