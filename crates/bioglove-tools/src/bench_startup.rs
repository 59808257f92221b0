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
//!
//! `--score sensors` scores the two trackers' own orientations instead of the session's segments
//! (what any two-IMU use of [`bioglove_core::fusion::ImuTracker`] gets, without the wrist's
//! constraint), and `--forearm-field-mg` adds a vertical field at the forearm IMU for the whole
//! case, so that the two IMUs never see the same field (as where the field varies from place to
//! place around the limb).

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
    /// What is scored: the session's segments (the wrist angles' hand and forearm) or the two
    /// trackers' own sensor orientations.
    #[arg(long, value_enum, default_value = "segments")]
    pub score: Scored,
    /// A field added at the forearm IMU from before the first frame to the end, mG: vertical
    /// (downward in even cases, upward in odd ones), so it changes the forearm's field strength
    /// and dip but not the heading it gives.
    #[arg(long, default_value_t = 0.0)]
    pub forearm_field_mg: f64,
}

/// What the start-up benchmark scores (`--score`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Scored {
    /// The session's hand and forearm segments, from which the wrist angles come.
    Segments,
    /// The two trackers' own sensor orientations (each from its own magnetometer).
    Sensors,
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

fn sim_config(case: &Case, duration_s: f64, rate_hz: f64, forearm_field_mg: f64) -> SimConfig {
    // At full strength before the first frame: its approach ends at 0 s.
    let hold_s = match case.leaves_at_s {
        Some(t) => t,
        None => duration_s + 1.0,
    };
    let mut disturbances = vec![MagneticDisturbance {
        imu: ImuId::Hand,
        start_s: -case.ramp_s,
        ramp_s: case.ramp_s,
        hold_s,
        peak_mg: case.strength_mg,
        direction_earth: case.direction,
    }];
    if forearm_field_mg != 0.0 {
        let down = case.seed.is_multiple_of(2);
        disturbances.push(MagneticDisturbance {
            imu: ImuId::Arm,
            start_s: -1.0,
            ramp_s: 1.0,
            hold_s: duration_s + 1.0,
            peak_mg: forearm_field_mg,
            direction_earth: [0.0, 0.0, if down { -1.0 } else { 1.0 }],
        });
    }
    SimConfig {
        seed: case.seed,
        limb: Limb::Right,
        placement: Placement::Top,
        scenario_disturbances: false,
        timing: Timing {
            rate_hz,
            ..Timing::GLOVE
        },
        disturbances,
        ..SimConfig::default()
    }
}

/// Runs one case with each filter.
fn run_case(
    index: usize,
    case: &Case,
    scenario: &Scenario,
    filters: &[(String, FilterConfig)],
    args: &BenchStartupArgs,
) -> anyhow::Result<Vec<CaseResult>> {
    let config = sim_config(
        case,
        scenario.duration_s,
        args.rate_hz,
        args.forearm_field_mg,
    );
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
            let trusted = session.relative_heading_trusted();
            let e = match args.score {
                Scored::Segments => session.last_segments().map(|seg| {
                    relative_heading_error_deg(
                        &seg.hand,
                        &seg.arm,
                        &row.q_hand_segment,
                        &row.q_arm_segment,
                    )
                }),
                Scored::Sensors => Some(relative_heading_error_deg(
                    &session.filter_orientation(ImuId::Hand),
                    &session.filter_orientation(ImuId::Arm),
                    &row.q_hand_sensor,
                    &row.q_arm_sensor,
                )),
            };
            if let Some(e) = e {
                errors.push((row.t_s, e.abs(), trusted));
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
            args,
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
         Earth's, any direction; half leave, half stay){}; scored: {}\n",
        report.cases.len(),
        if args.forearm_field_mg != 0.0 {
            format!(
                "; {:.0} mG more at the forearm, vertical, throughout",
                args.forearm_field_mg
            )
        } else {
            String::new()
        },
        match args.score {
            Scored::Segments => "the session's segments",
            Scored::Sensors => "the trackers' own sensor orientations",
        }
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
                "| {filter} | {} | {} | {:.0} % | {:.0} % | {:.0} % | {:.0} % | {} | {} | {} |",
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
                // The session's mark speaks of its segments, not of the sensors.
                match args.score {
                    Scored::Segments =>
                        format!("{:.1} %", 100.0 * wrong as f64 / pairs.max(1) as f64),
                    Scored::Sensors => "–".into(),
                },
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
    fn the_forearm_field_is_vertical_both_ways_and_lasts_the_whole_case() {
        let scenarios = vec![Scenario::by_name("random").unwrap()];
        let duration = scenarios[0].duration_s;
        let cases: Vec<Case> = (1..=2).map(|k| draw_case(k, &scenarios, 0)).collect();
        assert_eq!(
            sim_config(&cases[0], duration, 22.0, 0.0)
                .disturbances
                .len(),
            1
        );
        let mut signs = Vec::new();
        for case in &cases {
            let config = sim_config(case, duration, 22.0, 150.0);
            let [hand, arm] = &config.disturbances[..] else {
                panic!("{:?}", config.disturbances);
            };
            assert_eq!((hand.imu, arm.imu), (ImuId::Hand, ImuId::Arm));
            assert_eq!(arm.peak_mg, 150.0);
            let [x, y, z] = arm.direction_earth;
            assert_eq!((x, y, z.abs()), (0.0, 0.0, 1.0));
            signs.push(z);
            for t in [0.0, 0.5 * duration, duration] {
                assert_eq!(arm.envelope(t), 1.0, "at {t} s");
            }
        }
        assert_eq!(signs[0], -signs[1]);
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
