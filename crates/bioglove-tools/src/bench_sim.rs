//! `bioglove bench sim`: wrist-angle accuracy on the simulator's scenarios.
//!
//! Every scenario is simulated once per condition (`ideal`, `misaligned`,
//! `magnetic_disturbance`, `misaligned_neutral`, `disturbance_sudden`, `disturbance_slow`,
//! `disturbance_at_start`, `misaligned_calibrated`; see [`Condition`]) with the same seed, so only
//! the condition differs. The simulated BLE
//! notifications go through the real wire decoder into an evaluation session (the per-IMU
//! filters, the hand/arm pairing and both angle methods of a live evaluation); each pair's angles
//! are compared with the truth of the loop they were sampled in. Reported per scenario, method,
//! condition and movement: RMSE over the static holds, RMSE over everything, and the largest
//! absolute error, in degrees.
//!
//! `--seeds N` repeats everything with N seeds (other sensor errors, noise, timing and
//! misalignments) and pools the rows. `--sensors` and `--timing` split the error between the
//! algorithms and what the glove leaves them: `--sensors calibrated` removes the calibration
//! residues of the glove's own routines ([`SensorModel::MPU9250_CALIBRATED`]), `--sensors ideal
//! --timing ideal` leaves perfect sensors sampled exactly at 22 Hz. `--without` takes single
//! residues away ([`Residue`]) with every other error as drawn, so that each one's share is a
//! paired comparison, seed by seed. `--still-poses` records the glove turned through six still
//! poses before each scenario ([`Scenario::after_still_poses`]): what a check of the glove
//! before an evaluation would give the accelerometer offset estimate.

use std::fmt::Write as _;
use std::ops::ControlFlow;

use anyhow::{Context, bail};
use bioglove_core::fusion::FilterConfig;
use bioglove_core::session::{EvaluationSession, EvaluationSetup, MountingProcedure, QualityMarks};
use bioglove_core::wrist::WristAngles;
use bioglove_core::{ImuId, Limb, Placement};
use bioglove_sim::kinematics::{Body, random_misalignment};
use bioglove_sim::rng::SimRng;
use bioglove_sim::scenario::{CALIBRATION_LEAD_S, LEAD_IN_S};
use bioglove_sim::{
    MagneticDipole, MagneticDisturbance, Residue, Scenario, SensorModel, SimConfig, Timing,
    simulate,
};
use nalgebra::Vector3;
use serde::Serialize;

use crate::args::{LimbArg, PlacementArg};
use crate::scored_pairs::for_each_scored_pair;
use crate::stats::{self, wrap_deg};
use crate::tune::grid::parallel_map;

/// Scenarios left out by default: `metal_instrument` is `flexion_palm_down` with a disturbance,
/// which the `magnetic_disturbance` condition applies to every scenario anyway.
const EXCLUDED: [&str; 1] = ["metal_instrument"];

/// The targets for every row: RMSE over the static holds and over everything, degrees.
pub const TARGET_STATIC_DEG: f64 = 1.0;
/// See [`TARGET_STATIC_DEG`].
pub const TARGET_ALL_DEG: f64 = 2.0;

/// The three movements, in [`WristAngles`] order of the report.
pub const MOVEMENTS: [&str; 3] = ["flexion_extension", "radial_ulnar", "pronation_supination"];

/// The simulated conditions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, clap::ValueEnum, Serialize)]
#[serde(rename_all = "snake_case")]
#[value(rename_all = "snake_case")]
pub enum Condition {
    /// Sensors mounted exactly, undisturbed field (sensor noise, biases and link losses remain).
    Ideal,
    /// Each IMU turned on its segment by `--misalignment-deg` about a random axis.
    Misaligned,
    /// A ferromagnetic object near the hand IMU (or the one `--disturbed-imu` names; so for the
    /// `disturbance_*` conditions) for most of the movement.
    MagneticDisturbance,
    /// Misaligned as above, then the neutral pose captured at the end of the still lead-in (the
    /// session's "set neutral", a one-pose sensor-to-segment calibration used by the default
    /// method). Only scenarios that start thumb-up with a straight wrist; scored after the
    /// capture.
    MisalignedNeutral,
    /// A field of half the Earth's strength (240 mG) added at the hand IMU at once (0.1 s)
    /// after the lead-in, staying to the end; its direction is one of
    /// [`DISTURBANCE_DIRECTIONS`], a different one per scenario.
    DisturbanceSudden,
    /// The same field coming in slowly (over 10 s) after the lead-in, staying to the end.
    DisturbanceSlow,
    /// The same field present from the start (before the filters have a heading), leaving
    /// slowly (over 10 s) from the middle of the scenario: the start-up must not lock a wrong
    /// heading in.
    DisturbanceAtStart,
    /// Each IMU turned by `--calibration-misalignment-deg` (15°) about a random axis, and the
    /// mounting calibration procedure recorded before the scenario in the same session
    /// ([`Scenario::after_mounting_calibration`]): the session's guided procedure is started at
    /// its start and its result used from its end, and the trackers carry on into the scenario,
    /// as in an evaluation. Scored on the scenario only.
    MisalignedCalibrated,
    /// A magnetised object fixed beside the limb from the start (a magnetic dipole
    /// [`DIPOLE_DISTANCE_M`] from where the hand IMU starts, below it or level with it and away
    /// from the forearm, its moment in a random direction), adding half the Earth's field there:
    /// both
    /// IMUs feel it, each by its own position, and the field the hand feels changes in strength
    /// and direction as it moves (a third as strong 10 cm further away, three times 10 cm closer).
    InhomogeneousField,
}

/// Distance of the `inhomogeneous_field` condition's dipole from the hand IMU's starting
/// position, metres.
pub const DIPOLE_DISTANCE_M: f64 = 0.3;
/// Random places drawn for that dipole, of which the one farthest from the forearm IMU is taken.
const DIPOLE_CANDIDATES: usize = 8;

/// Directions (earth frame, NWU) of the added field of the `disturbance_*` conditions: along and
/// against each axis and four oblique ones, so that the library as a whole sees every kind
/// (horizontal ones turn the heading, vertical ones the dip and strength).
pub const DISTURBANCE_DIRECTIONS: [[f64; 3]; 10] = [
    [1.0, 0.0, 0.0],
    [-1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, -1.0, 0.0],
    [0.0, 0.0, 1.0],
    [0.0, 0.0, -1.0],
    [1.0, 1.0, 1.0],
    [-1.0, 1.0, -1.0],
    [1.0, -1.0, -1.0],
    [-1.0, -1.0, 1.0],
];

/// Strength of the `disturbance_*` conditions' field, mG: half of the simulator's 480 mG.
pub const HALF_FIELD_MG: f64 = 240.0;

/// Where the IMUs (hand, arm) are at the start of a scenario, metres from the elbow.
fn starting_positions(config: &SimConfig, scenario: &Scenario, seed: u64) -> [Vector3<f64>; 2] {
    let body = Body::new(
        config.limb,
        config.placement,
        config.misalignment_deg,
        config.geometry,
        config.field,
    );
    body.positions(&scenario.motion.resolve(seed).pose(0.0))
}

/// The `inhomogeneous_field` condition's dipole for a scenario and seed: [`DIPOLE_DISTANCE_M`]
/// from the hand IMU's starting position in a random direction below or level with it and away
/// from the forearm, its moment in a random direction, adding [`HALF_FIELD_MG`] there.
pub fn dipole_beside_the_hand(
    config: &SimConfig,
    scenario: &Scenario,
    seed: u64,
) -> MagneticDipole {
    let [hand, arm] = starting_positions(config, scenario, seed);
    let mut rng = SimRng::stream(seed, &format!("dipole-{}", scenario.name));
    let mut unit = || loop {
        let v = Vector3::new(rng.normal(), rng.normal(), rng.normal());
        if v.norm() > 1e-6 {
            break v.normalize();
        }
    };
    // Below or level with the hand, and the farthest from the forearm IMU of a few random
    // places, so that it is the hand's disturbance more than the forearm's.
    let position = (0..DIPOLE_CANDIDATES)
        .map(|_| {
            let v = unit();
            hand + DIPOLE_DISTANCE_M * Vector3::new(v.x, v.y, -v.z.abs())
        })
        .max_by(|a, b| (a - arm).norm().total_cmp(&(b - arm).norm()))
        .unwrap_or(hand - DIPOLE_DISTANCE_M * Vector3::z());
    let mut dipole = MagneticDipole {
        position_m: position.into(),
        moment_direction: unit().into(),
        axial_mg_at_10cm: 1.0,
    };
    // The field is linear in the strength: scale the unit one to half the Earth's at the hand.
    let unit_field = dipole.field_mg(&hand).norm();
    dipole.axial_mg_at_10cm = HALF_FIELD_MG / unit_field;
    dipole
}

/// The direction a scenario gets in the `disturbance_*` conditions (from its name, so that the
/// choice does not depend on which scenarios run).
pub fn disturbance_direction(scenario: &str) -> [f64; 3] {
    // FNV-1a: stable across platforms and releases, unlike the standard hasher.
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in scenario.bytes() {
        h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
    }
    DISTURBANCE_DIRECTIONS[(h % DISTURBANCE_DIRECTIONS.len() as u64) as usize]
}

impl Condition {
    /// All conditions.
    pub const ALL: [Condition; 9] = [
        Condition::Ideal,
        Condition::Misaligned,
        Condition::MagneticDisturbance,
        Condition::MisalignedNeutral,
        Condition::DisturbanceSudden,
        Condition::DisturbanceSlow,
        Condition::DisturbanceAtStart,
        Condition::MisalignedCalibrated,
        Condition::InhomogeneousField,
    ];

    /// The name in the report.
    pub fn name(self) -> &'static str {
        match self {
            Condition::Ideal => "ideal",
            Condition::Misaligned => "misaligned",
            Condition::MagneticDisturbance => "magnetic_disturbance",
            Condition::MisalignedNeutral => "misaligned_neutral",
            Condition::DisturbanceSudden => "disturbance_sudden",
            Condition::DisturbanceSlow => "disturbance_slow",
            Condition::DisturbanceAtStart => "disturbance_at_start",
            Condition::MisalignedCalibrated => "misaligned_calibrated",
            Condition::InhomogeneousField => "inhomogeneous_field",
        }
    }
}

/// The angle methods compared, with their report names.
const METHODS: [&str; 2] = ["thesis", "default"];

/// Arguments of `bioglove bench sim`.
#[derive(Debug, Clone, clap::Args)]
pub struct BenchSimArgs {
    /// Print the results as JSON.
    #[arg(long)]
    pub json: bool,
    /// Only these scenarios (repeatable; default: the whole library but `metal_instrument`).
    #[arg(long)]
    pub scenario: Vec<String>,
    /// Only these conditions (repeatable; default: all).
    #[arg(long, value_enum)]
    pub condition: Vec<Condition>,
    /// Seed of every simulation (the first one with `--seeds`).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Runs every scenario and condition with this many seeds (`--seed`, `--seed` + 1, …): other
    /// sensor errors, noise, timing and misalignments; the summary pools the rows of all.
    #[arg(long, default_value_t = 1)]
    pub seeds: u64,
    /// Mounting misalignment of each IMU in the `misaligned` condition, degrees.
    #[arg(long, default_value_t = 5.0)]
    pub misalignment_deg: f64,
    /// Mounting misalignment of each IMU in the `misaligned_calibrated` condition, degrees.
    #[arg(long, default_value_t = 15.0)]
    pub calibration_misalignment_deg: f64,
    /// Peak extra field at the hand IMU in the `magnetic_disturbance` condition, mG.
    #[arg(long, default_value_t = 300.0)]
    pub disturbance_mg: f64,
    /// Seconds at the start of each scenario left out of the scores.
    #[arg(long, default_value_t = 1.0)]
    pub settle_s: f64,
    /// Limb.
    #[arg(long, value_enum, default_value = "right")]
    pub limb: LimbArg,
    /// Hand IMU placement.
    #[arg(long, value_enum, default_value = "top")]
    pub placement: PlacementArg,
    /// Print every result row, not only the summary (text output).
    #[arg(long)]
    pub all: bool,
    /// Orientation filter of both IMUs: `default` (VQF), `vqf[:tau_acc:tau_mag]`, `madgwick[:beta]`,
    /// `mahony[:kp:ki]`.
    #[arg(long, default_value = "default", value_parser = parse_filter)]
    pub filter: FilterConfig,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Sensor errors of both IMUs.
    #[arg(long, value_enum, default_value = "mpu9250")]
    pub sensors: SensorsArg,
    /// The glove's loop and link timing.
    #[arg(long, value_enum, default_value = "glove")]
    pub timing: TimingArg,
    /// The loop rate, Hz (the glove's is about 22; other IMUs run at 40 or more).
    #[arg(long, default_value_t = Timing::GLOVE.rate_hz)]
    pub rate_hz: f64,
    /// Take these residues of the glove's calibrations away from both IMUs, every other error
    /// as drawn, to tell how much of the error each causes (comma-separated; `--sensors
    /// calibrated` takes them all away but draws its errors anew).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub without: Vec<ResidueArg>,
    /// Leave the accelerometer readings as the glove sends them (no offset estimated from still
    /// poses), for comparison.
    #[arg(long)]
    pub no_accel_offset: bool,
    /// Leave the magnetometer's hard-iron residue in the readings (none estimated from still
    /// poses in many directions), for comparison.
    #[arg(long)]
    pub no_mag_residue: bool,
    /// Record the glove turned through six still poses before each scenario (before the mounting
    /// calibration in `misaligned_calibrated`), as a check of the glove before an evaluation
    /// would: the accelerometer offset estimate then sees every direction. Scored on the
    /// scenario only; the conditions' disturbances come as late in the scenario as without.
    #[arg(long)]
    pub still_poses: bool,
    /// The IMU the `magnetic_disturbance` and `disturbance_*` conditions disturb.
    #[arg(long, value_enum, default_value = "hand")]
    pub disturbed_imu: ImuArg,
}

/// An IMU of the glove (`--disturbed-imu`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ImuArg {
    /// The hand's.
    Hand,
    /// The forearm's.
    Arm,
}

impl From<ImuArg> for ImuId {
    fn from(imu: ImuArg) -> ImuId {
        match imu {
            ImuArg::Hand => ImuId::Hand,
            ImuArg::Arm => ImuId::Arm,
        }
    }
}

/// A residue of the glove's calibrations (`--without`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
#[value(rename_all = "kebab-case")]
pub enum ResidueArg {
    /// The board's tilt on the table during the power-on calibration (and the noise of its
    /// mean), which the accelerometer offset keeps.
    RestTilt,
    /// The accelerometer's scale and cross-axis errors.
    AccelAxes,
    /// The gyroscope's scale and cross-axis errors.
    GyroAxes,
    /// The magnetometer's hard iron left after `cal`, and its scale error.
    MagIron,
}

impl From<ResidueArg> for Residue {
    fn from(residue: ResidueArg) -> Residue {
        match residue {
            ResidueArg::RestTilt => Residue::RestTilt,
            ResidueArg::AccelAxes => Residue::AccelAxes,
            ResidueArg::GyroAxes => Residue::GyroAxes,
            ResidueArg::MagIron => Residue::MagIron,
        }
    }
}

/// The simulated loop and link (`--timing`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
#[value(rename_all = "snake_case")]
pub enum TimingArg {
    /// The glove's: about 22 Hz with 2 ms of jitter per loop, a few frames lost or corrupted.
    Glove,
    /// Exactly 22 Hz, nothing lost: the gyroscopes integrate over exactly the loop period.
    Ideal,
}

/// The simulated IMUs' errors (`--sensors`): the product's own, or fewer of them to tell what
/// the algorithms leave from what the glove's calibration leaves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
#[value(rename_all = "snake_case")]
pub enum SensorsArg {
    /// A typical MPU-9250 after the glove's own calibrations (at rest at power-on, `cal`).
    Mpu9250,
    /// The same part fully calibrated: no accelerometer offset, scale or cross-axis error, no
    /// gyroscope scale or cross-axis error, no magnetometer hard- or soft-iron residue (noise,
    /// gyroscope biases and temperature drift remain).
    Calibrated,
    /// Perfect sensors (quantisation only).
    Ideal,
}

impl SensorsArg {
    /// The simulator's sensor model.
    pub fn model(self) -> SensorModel {
        match self {
            SensorsArg::Mpu9250 => SensorModel::MPU9250,
            SensorsArg::Calibrated => SensorModel::MPU9250_CALIBRATED,
            SensorsArg::Ideal => SensorModel::IDEAL,
        }
    }
}

fn parse_filter(text: &str) -> Result<FilterConfig, String> {
    FilterConfig::parse(text).map_err(|e| e.to_string())
}

/// One row of the report.
#[derive(Debug, Clone, Serialize)]
pub struct ResultRow {
    /// Scenario name.
    pub scenario: String,
    /// Seed of the simulation.
    pub seed: u64,
    /// `thesis` or `default`.
    pub method: &'static str,
    /// `ideal`, `misaligned`, `magnetic_disturbance` or `misaligned_neutral`.
    pub condition: &'static str,
    /// `flexion_extension`, `radial_ulnar` or `pronation_supination`.
    pub movement: &'static str,
    /// RMSE over the static holds, degrees; `None` when the scenario holds no static pose.
    pub rmse_static: Option<f64>,
    /// RMSE over every scored pair, degrees.
    pub rmse_all: f64,
    /// Largest absolute error, degrees.
    pub max_abs: f64,
    /// Pairs scored.
    pub samples: usize,
    /// Of which in static holds.
    pub static_samples: usize,
    /// The session's quality marks at the end of the recording (the same for both methods): how
    /// far the product itself said to trust these angles.
    pub quality: Option<QualityMarks>,
}

/// The JSON report.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// Every row.
    pub results: Vec<ResultRow>,
}

/// Per method and movement, each scored pair's error (degrees) and its truth's static flag.
type Errors = [[Vec<(f64, bool)>; 3]; 2];

fn angles_array(a: &WristAngles) -> [f64; 3] {
    [
        a.flexion_extension_deg,
        a.radial_ulnar_deg,
        a.pronation_supination_deg,
    ]
}

/// Sets up `config` for `condition`: the mounts, or the disturbance (at the IMU of
/// `--disturbed-imu`), or the magnetised object.
fn apply_condition(
    config: &mut SimConfig,
    condition: Condition,
    scenario: &Scenario,
    seed: u64,
    args: &BenchSimArgs,
) {
    let disturbed = ImuId::from(args.disturbed_imu);
    match condition {
        Condition::Ideal => {}
        Condition::Misaligned | Condition::MisalignedNeutral => {
            config.misalignment_deg = random_misalignment(seed, args.misalignment_deg)
        }
        Condition::MisalignedCalibrated => {
            config.misalignment_deg = random_misalignment(seed, args.calibration_misalignment_deg)
        }
        Condition::MagneticDisturbance => {
            // Approaches after the lead-in, stays for most of the movement, leaves before the end.
            let start_s = LEAD_IN_S + 1.0;
            let ramp_s = 2.0;
            let hold_s = (scenario.duration_s - start_s - 2.0 * ramp_s - 2.0).max(1.0);
            config.disturbances.push(MagneticDisturbance {
                imu: disturbed,
                start_s,
                ramp_s,
                hold_s,
                peak_mg: args.disturbance_mg,
                direction_earth: [0.3, 1.0, 0.2],
            });
        }
        Condition::DisturbanceSudden | Condition::DisturbanceSlow => {
            let ramp_s = if condition == Condition::DisturbanceSudden {
                0.1
            } else {
                10.0
            };
            config.disturbances.push(MagneticDisturbance {
                imu: disturbed,
                start_s: LEAD_IN_S,
                ramp_s,
                // Past the end: it never leaves.
                hold_s: scenario.duration_s,
                peak_mg: HALF_FIELD_MG,
                direction_earth: disturbance_direction(&scenario.name),
            });
        }
        Condition::DisturbanceAtStart => {
            // Full strength from before the first frame; leaves over 10 s from the middle.
            let ramp_s = 10.0;
            let leave_s = 0.5 * scenario.duration_s;
            config.disturbances.push(MagneticDisturbance {
                imu: disturbed,
                start_s: -ramp_s,
                ramp_s,
                hold_s: leave_s,
                peak_mg: HALF_FIELD_MG,
                direction_earth: disturbance_direction(&scenario.name),
            });
        }
        Condition::InhomogeneousField => {
            config
                .dipoles
                .push(dipole_beside_the_hand(config, scenario, seed));
        }
    }
}

/// Moves the condition's disturbances along with a scenario recorded `prefix_s` later: one
/// already there at the start stays there from the start and leaves as late in the scenario.
fn delay_disturbances(config: &mut SimConfig, prefix_s: f64) {
    for d in &mut config.disturbances {
        if d.start_s + d.ramp_s <= 0.0 {
            d.hold_s += prefix_s;
        } else {
            d.start_s += prefix_s;
        }
    }
}

/// Simulates one scenario in one condition and scores both methods.
pub fn run_one(
    scenario: &Scenario,
    condition: Condition,
    seed: u64,
    args: &BenchSimArgs,
) -> anyhow::Result<Vec<ResultRow>> {
    let limb = Limb::from(args.limb);
    let placement = Placement::from(args.placement);
    let mut config = SimConfig {
        seed,
        limb,
        placement,
        scenario_disturbances: false,
        sensor: args.sensors.model(),
        removed_residues: args.without.iter().map(|&r| Residue::from(r)).collect(),
        timing: Timing {
            rate_hz: args.rate_hz,
            ..match args.timing {
                TimingArg::Glove => Timing::GLOVE,
                TimingArg::Ideal => Timing::IDEAL,
            }
        },
        ..SimConfig::default()
    };
    apply_condition(&mut config, condition, scenario, seed, args);
    let poses_s = if args.still_poses {
        Scenario::after_still_poses_offset_s()
    } else {
        0.0
    };
    delay_disturbances(&mut config, poses_s);
    // The calibrated condition records the procedure first, in the same session, as a
    // clinician does: what the trackers learn during it (offsets, field) carries over.
    let (recorded, scored_from_s) = if condition == Condition::MisalignedCalibrated {
        (
            scenario.after_mounting_calibration(),
            Scenario::after_calibration_offset_s(),
        )
    } else {
        (scenario.clone(), 0.0)
    };
    let (recorded, scored_from_s) = if args.still_poses {
        (recorded.after_still_poses(), scored_from_s + poses_s)
    } else {
        (recorded, scored_from_s)
    };
    let sim =
        simulate(&recorded, &config).with_context(|| format!("simulating {}", scenario.name))?;

    let mut setup = EvaluationSetup::new("bench", limb, placement);
    setup.profile = config.profile;
    setup.filter = args.filter;
    setup.estimate_accel_offset = !args.no_accel_offset;
    setup.estimate_mag_residue = !args.no_mag_residue;
    let mut session = EvaluationSession::new(setup, 0)
        .map_err(|e| anyhow::anyhow!("cannot start a session: {e}"))?;
    let mut errors = Errors::default();
    let mut neutral_set = false;
    let mut not_neutral_at_start = false;
    let mut calibration_started = false;
    for_each_scored_pair(&sim, &config.profile, &mut session, |session, row| {
        if condition == Condition::MisalignedCalibrated
            && !calibration_started
            && row.t_s >= poses_s + CALIBRATION_LEAD_S
        {
            session
                .start_mounting_calibration(row.t_s)
                .map_err(|e| anyhow::anyhow!("{}: mounting calibration: {e}", scenario.name))?;
            calibration_started = true;
        }
        if row.t_s < scored_from_s + args.settle_s {
            return Ok(ControlFlow::Continue(()));
        }
        if condition == Condition::MisalignedNeutral && !neutral_set {
            if row.t_s < poses_s + LEAD_IN_S - 1.0 {
                return Ok(ControlFlow::Continue(()));
            }
            let straight = [
                row.flexion_extension_deg,
                row.radial_ulnar_deg,
                row.pronation_supination_deg,
            ]
            .iter()
            .all(|a| a.abs() < 0.5);
            if !(row.static_hold && straight) {
                not_neutral_at_start = true;
                return Ok(ControlFlow::Break(()));
            }
            session
                .set_neutral()
                .map_err(|e| anyhow::anyhow!("{}: set neutral: {e}", scenario.name))?;
            neutral_set = true;
            return Ok(ControlFlow::Continue(()));
        }
        let live = session.live();
        let (Some(thesis), Some(default)) = (live.thesis, live.anatomical) else {
            return Ok(ControlFlow::Continue(()));
        };
        let truth = [
            row.flexion_extension_deg,
            row.radial_ulnar_deg,
            row.pronation_supination_deg,
        ];
        for (m, est) in [angles_array(&thesis.angles), angles_array(&default.angles)]
            .iter()
            .enumerate()
        {
            for k in 0..3 {
                errors[m][k].push((wrap_deg(est[k] - truth[k]), row.static_hold));
            }
        }
        Ok::<_, anyhow::Error>(ControlFlow::Continue(()))
    })?;
    if let Some(MountingProcedure::Failed { message, .. }) = session.mounting_procedure() {
        bail!(
            "{}: the mounting calibration failed: {message}",
            scenario.name
        );
    }
    if not_neutral_at_start {
        // The scenario does not start in the neutral pose: nothing to capture.
        return Ok(Vec::new());
    }
    if errors[0][0].is_empty() {
        bail!(
            "{} in condition {}: no pair of frames could be scored",
            scenario.name,
            condition.name()
        );
    }
    Ok(score(
        &scenario.name,
        condition,
        seed,
        &errors,
        Some(session.quality()),
    ))
}

/// The report rows of one scenario and condition from its errors (`errors[method][movement]`:
/// each scored pair's error in degrees and whether the truth held still).
fn score(
    scenario: &str,
    condition: Condition,
    seed: u64,
    errors: &Errors,
    quality: Option<QualityMarks>,
) -> Vec<ResultRow> {
    let mut rows = Vec::new();
    for (m, method) in METHODS.iter().enumerate() {
        for (k, movement) in MOVEMENTS.iter().enumerate() {
            let all: Vec<f64> = errors[m][k].iter().map(|e| e.0).collect();
            let still: Vec<f64> = errors[m][k].iter().filter(|e| e.1).map(|e| e.0).collect();
            rows.push(ResultRow {
                scenario: scenario.to_string(),
                seed,
                method,
                condition: condition.name(),
                movement,
                rmse_static: stats::rmse(&still),
                rmse_all: stats::rmse(&all).unwrap_or(f64::NAN),
                max_abs: stats::max_abs(&all).unwrap_or(f64::NAN),
                samples: all.len(),
                static_samples: still.len(),
                quality,
            });
        }
    }
    rows
}

/// Runs the whole benchmark.
pub fn bench(args: &BenchSimArgs) -> anyhow::Result<Report> {
    if !(args.misalignment_deg.is_finite() && (0.0..=90.0).contains(&args.misalignment_deg)) {
        bail!("--misalignment-deg must be between 0 and 90");
    }
    let cal = args.calibration_misalignment_deg;
    if !(cal.is_finite() && (0.0..=45.0).contains(&cal)) {
        bail!("--calibration-misalignment-deg must be between 0 and 45");
    }
    if !(args.disturbance_mg.is_finite() && args.disturbance_mg >= 0.0) {
        bail!("--disturbance-mg must be a number >= 0");
    }
    if !(args.settle_s.is_finite() && args.settle_s >= 0.0) {
        bail!("--settle-s must be a number of seconds >= 0");
    }
    let scenarios: Vec<Scenario> = if args.scenario.is_empty() {
        Scenario::list()
            .into_iter()
            .filter(|i| !EXCLUDED.contains(&i.name.as_str()))
            .map(|i| Scenario::by_name(&i.name))
            .collect::<Result<_, _>>()?
    } else {
        args.scenario
            .iter()
            .map(|n| Scenario::by_name(n))
            .collect::<Result<_, _>>()?
    };
    let conditions: Vec<Condition> = if args.condition.is_empty() {
        Condition::ALL.to_vec()
    } else {
        args.condition.clone()
    };
    if args.seeds == 0 {
        bail!("--seeds must be at least 1");
    }
    let seeds = args.seed..args.seed.saturating_add(args.seeds);
    let tasks: Vec<(usize, Condition, u64)> = (0..scenarios.len())
        .flat_map(|s| {
            let seeds = seeds.clone();
            conditions
                .iter()
                .flat_map(move |&c| seeds.clone().map(move |seed| (s, c, seed)))
        })
        .collect();
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if threads == 0 {
        bail!("--threads must be at least 1");
    }
    let results = parallel_map(tasks.len(), threads, "bench sim", |i| {
        let (s, c, seed) = tasks[i];
        run_one(&scenarios[s], c, seed, args)
    });
    let mut rows = Vec::new();
    let mut skipped = Vec::new();
    for (r, &(s, c, seed)) in results.into_iter().zip(&tasks) {
        let r = r?;
        if r.is_empty() && seed == args.seed {
            skipped.push(format!("{} ({})", scenarios[s].name, c.name()));
        }
        rows.extend(r);
    }
    if !skipped.is_empty() {
        // Only misaligned_neutral skips: it needs a scenario that starts in the neutral pose.
        eprintln!(
            "note: no neutral pose to capture at the start of {}; not scored",
            skipped.join(", ")
        );
    }
    Ok(Report { results: rows })
}

/// Runs `bioglove bench sim`.
pub fn run(args: &BenchSimArgs) -> anyhow::Result<()> {
    let started = std::time::Instant::now();
    let report = bench(args)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", summary_text(&report, args.all));
    }
    eprintln!(
        "{} result rows in {:.1} s",
        report.results.len(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

/// A row's scenario, with its seed when the report holds several.
fn where_(r: &ResultRow, seeded: bool) -> String {
    if seeded {
        format!("{} seed {}", r.scenario, r.seed)
    } else {
        r.scenario.clone()
    }
}

/// Whether a row misses the targets.
pub fn over_target(r: &ResultRow) -> bool {
    r.rmse_static.is_some_and(|v| v > TARGET_STATIC_DEG)
        || r.rmse_all.is_nan()
        || r.rmse_all > TARGET_ALL_DEG
}

/// The text report: per condition, method and movement the mean RMSEs over the scenarios and
/// the worst error with its scenario; with `all`, every row.
pub fn summary_text(report: &Report, all: bool) -> String {
    let mut s = String::new();
    let seeded = report.results.windows(2).any(|w| w[0].seed != w[1].seed);
    let _ = writeln!(
        s,
        "Wrist-angle error on the simulator scenarios (degrees; means over scenarios)\n"
    );
    let _ = writeln!(
        s,
        "| Condition | Method | Movement | Mean RMSE static | Mean RMSE all | Worst max abs (scenario) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    for condition in Condition::ALL {
        for method in METHODS {
            for movement in MOVEMENTS {
                let rows: Vec<&ResultRow> = report
                    .results
                    .iter()
                    .filter(|r| {
                        r.condition == condition.name()
                            && r.method == method
                            && r.movement == movement
                    })
                    .collect();
                if rows.is_empty() {
                    continue;
                }
                let statics: Vec<f64> = rows.iter().filter_map(|r| r.rmse_static).collect();
                let alls: Vec<f64> = rows.iter().map(|r| r.rmse_all).collect();
                let worst = rows.iter().max_by(|a, b| a.max_abs.total_cmp(&b.max_abs));
                let _ = writeln!(
                    s,
                    "| {} | {method} | {movement} | {} | {} | {} |",
                    condition.name(),
                    stats::mean(&statics).map_or("–".into(), |v| format!("{v:.2}")),
                    stats::mean(&alls).map_or("–".into(), |v| format!("{v:.2}")),
                    worst.map_or("–".into(), |w| format!(
                        "{:.1} ({})",
                        w.max_abs,
                        where_(w, seeded)
                    )),
                );
            }
        }
    }
    let _ = writeln!(
        s,
        "\nRows over the targets (RMSE static ≤ {TARGET_STATIC_DEG}°, RMSE all ≤ {TARGET_ALL_DEG}°)\n"
    );
    let _ = writeln!(
        s,
        "| Condition | Method | Rows over target | Worst RMSE static | Worst RMSE all |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|");
    for condition in Condition::ALL {
        for method in METHODS {
            let rows: Vec<&ResultRow> = report
                .results
                .iter()
                .filter(|r| r.condition == condition.name() && r.method == method)
                .collect();
            if rows.is_empty() {
                continue;
            }
            let over = rows.iter().filter(|r| over_target(r)).count();
            let worst_static = rows
                .iter()
                .filter_map(|r| r.rmse_static)
                .fold(0.0, f64::max);
            let worst_all = rows.iter().map(|r| r.rmse_all).fold(0.0, f64::max);
            let _ = writeln!(
                s,
                "| {} | {method} | {over} of {} | {worst_static:.2} | {worst_all:.2} |",
                condition.name(),
                rows.len()
            );
        }
    }
    if all {
        let _ = writeln!(
            s,
            "\n| Scenario | Condition | Method | Movement | RMSE static | RMSE all | Max abs |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|");
        for r in &report.results {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {:.2} | {:.2} |",
                where_(r, seeded),
                r.condition,
                r.method,
                r.movement,
                r.rmse_static.map_or("–".into(), |v| format!("{v:.2}")),
                r.rmse_all,
                r.max_abs
            );
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(filter: FilterConfig) -> BenchSimArgs {
        BenchSimArgs {
            json: false,
            scenario: Vec::new(),
            condition: Vec::new(),
            seed: 1,
            seeds: 1,
            misalignment_deg: 15.0,
            calibration_misalignment_deg: 15.0,
            disturbance_mg: 300.0,
            settle_s: 1.0,
            limb: LimbArg::Right,
            placement: PlacementArg::Top,
            all: false,
            filter,
            threads: Some(1),
            sensors: SensorsArg::Mpu9250,
            timing: TimingArg::Glove,
            rate_hz: Timing::GLOVE.rate_hz,
            without: Vec::new(),
            no_accel_offset: false,
            no_mag_residue: false,
            still_poses: false,
            disturbed_imu: ImuArg::Hand,
        }
    }

    fn worst_default_rmse(rows: &[ResultRow]) -> f64 {
        rows.iter()
            .filter(|r| r.method == "default" && r.movement != "pronation_supination")
            .map(|r| r.rmse_all)
            .fold(0.0, f64::max)
    }

    #[test]
    fn seeds_are_pooled_and_sensors_and_timing_are_chosen() {
        let mut a = args(FilterConfig::default());
        a.scenario = vec!["rest".into()];
        a.condition = vec![Condition::Ideal];
        a.seeds = 2;
        let worst_static = |a: &BenchSimArgs| {
            let rows = bench(a).unwrap().results;
            let mut seeds: Vec<u64> = rows.iter().map(|r| r.seed).collect();
            seeds.dedup();
            assert_eq!(seeds, [1, 2]);
            assert_eq!(rows.len(), 2 * METHODS.len() * MOVEMENTS.len());
            rows.iter()
                .filter(|r| r.method == "default")
                .filter_map(|r| r.rmse_static)
                .fold(0.0, f64::max)
        };
        // Standing still for a minute, the error is what the sensors' calibration leaves.
        let glove = worst_static(&a);
        // The same errors but two residues: the rest pose is the power-on pose, where the
        // board's tilt on the table tilts the attitude and the hard iron `cal` left turns the
        // heading; each alone leaves more than a degree, the two together almost nothing.
        let mut without = |residues: &[ResidueArg]| {
            a.without = residues.to_vec();
            worst_static(&a)
        };
        let level = without(&[ResidueArg::RestTilt]);
        let iron = without(&[ResidueArg::MagIron]);
        let neither = without(&[ResidueArg::RestTilt, ResidueArg::MagIron]);
        assert!(level > 1.0 && iron > 1.0, "{level}°, {iron}°");
        assert!(neither < 0.3, "{neither}°");
        a.without.clear();
        a.sensors = SensorsArg::Calibrated;
        let calibrated = worst_static(&a);
        a.sensors = SensorsArg::Ideal;
        a.timing = TimingArg::Ideal;
        let ideal = worst_static(&a);
        // Every row carries the session's marks: perfect sensors at rest in a clean field are
        // confirmed within the first seconds.
        for r in bench(&a).unwrap().results {
            let q = r.quality.expect("the session's marks");
            assert!(q.relative_heading_unconfirmed_share < 0.2, "{q:?}");
        }
        assert!(glove > 2.0 * calibrated, "{glove}° vs {calibrated}°");
        assert!(calibrated > ideal, "{calibrated}° vs {ideal}°");
        assert!(ideal < 0.1, "{ideal}°");
        let text = summary_text(&bench(&a).unwrap(), true);
        assert!(text.contains("| rest seed 2 | ideal | default |"), "{text}");
        // Another loop rate: as many seconds scored, in proportionally more samples, and the
        // ideal sensors still exact.
        let samples = |a: &BenchSimArgs| bench(a).unwrap().results[0].samples as f64;
        let at_22 = samples(&a);
        a.rate_hz = 40.0;
        let ratio = samples(&a) / at_22;
        assert!((ratio - 40.0 / 22.0).abs() < 0.02, "{ratio}");
        assert!(worst_static(&a) < 0.1);
    }

    #[test]
    fn still_poses_before_the_scenario_show_the_offset_along_the_forearm() {
        // Palm-down and still, a tilt of the forearm in the plane of flexion comes from the part
        // of its accelerometer offset along its length, which no pose of the scenario shows;
        // fingers up and down before it do. Seeds 1 and 5 leave more than 1.5° that way.
        // Measured (flexion RMSE): 2.02° → 0.16° and 2.79° → 0.40°.
        let without = args(FilterConfig::default());
        let with = BenchSimArgs {
            still_poses: true,
            ..without.clone()
        };
        let rest = Scenario::by_name("rest").unwrap();
        let flexion = |a: &BenchSimArgs, seed| {
            let rows = run_one(&rest, Condition::Ideal, seed, a).unwrap();
            let row = rows
                .into_iter()
                .find(|r| r.method == "default" && r.movement == "flexion_extension")
                .unwrap();
            (row.rmse_all, row.samples)
        };
        for seed in [1, 5] {
            let (before, scored) = flexion(&without, seed);
            let (after, scored_after) = flexion(&with, seed);
            assert!(before > 1.5, "seed {seed}: {before}°");
            assert!(after < 0.3 * before, "seed {seed}: {before}° → {after}°");
            // Only the scenario is scored (a frame or two lost differs between the runs).
            assert!(
                scored.abs_diff(scored_after) < 10,
                "{scored} / {scored_after}"
            );
        }
    }

    #[test]
    fn the_glove_check_shows_each_imus_hard_iron_residue_and_a_scenario_alone_does_not() {
        use bioglove_core::protocol::{Ack, Event};
        // What `cal` left of each magnetometer's hard iron turns that IMU's heading by a few
        // degrees; the check's six still poses show it, a palm-down minute does not. Measured,
        // seed 2: hand (6.3, −20.3, 26.0) mG for (7.0, −21.0, 26.0), forearm (10.5, 7.7, −7.2)
        // for (13.1, 7.2, −6.5).
        let config = SimConfig::default();
        let run = |scenario: &Scenario, seed| {
            let config = SimConfig {
                seed,
                ..config.clone()
            };
            let sim = simulate(scenario, &config).unwrap();
            let setup = EvaluationSetup::new("t", config.limb, config.placement);
            let mut session = EvaluationSession::new(setup, 0).unwrap();
            for_each_scored_pair(&sim, &config.profile, &mut session, |_, _| {
                Ok::<_, ()>(ControlFlow::Continue(()))
            })
            .unwrap();
            (sim, session)
        };
        for seed in [2, 3] {
            let (sim, session) = run(&Scenario::still_poses(), seed);
            for imu in [ImuId::Hand, ImuId::Arm] {
                let e = &sim.sensor_errors[imu.index()];
                let truth = config
                    .profile
                    .mag_axes
                    .to_sensor_axes(e.hard_iron_mg - e.stored_hard_iron_mg);
                let estimate = session.mag_residue_mg(imu).expect("the check's poses");
                let (e, t) = (estimate.as_slice(), truth.as_slice());
                assert!(truth.norm() > 8.0, "seed {seed} {imu:?}: {t:.1?}");
                assert!(
                    (estimate - truth).norm() < 0.25 * truth.norm(),
                    "seed {seed} {imu:?}: {e:.1?} mG for {t:.1?}"
                );
            }
            let (_, rest) = run(&Scenario::by_name("rest").unwrap(), seed);
            assert_eq!(rest.mag_residue_mg(ImuId::Arm), None);
        }
        // A `cal` afterwards stores new biases: `ACK2` ends the hand's estimate, `ACK3` the
        // forearm's, and a replay of the raw log does the same where they came.
        let (_, mut session) = run(&Scenario::still_poses(), 2);
        session.push_event(&Event::Ack(Ack::Ack2));
        assert_eq!(session.mag_residue_mg(ImuId::Hand), None);
        assert!(session.mag_residue_mg(ImuId::Arm).is_some());
        let replayed = |session: &EvaluationSession| {
            let setup = EvaluationSetup::new("t", config.limb, config.placement);
            let mut again = EvaluationSession::new(setup, 0).unwrap();
            again.replay_raw_log(session.raw_log()).unwrap();
            [ImuId::Hand, ImuId::Arm].map(|imu| again.mag_residue_mg(imu).is_some())
        };
        assert_eq!(replayed(&session), [false, true]);
        session.push_event(&Event::Ack(Ack::Ack3));
        assert_eq!(session.mag_residue_mg(ImuId::Arm), None);
        assert_eq!(replayed(&session), [false, false]);
        // A mounting calibration started before the poses ends the estimation: the neutral pose
        // takes the field's bias through the correction of that moment, which must then stay.
        let sim = simulate(&Scenario::still_poses(), &config).unwrap();
        let setup = EvaluationSetup::new("t", config.limb, config.placement);
        let mut session = EvaluationSession::new(setup, 0).unwrap();
        for_each_scored_pair(&sim, &config.profile, &mut session, |session, row| {
            if session.mounting_procedure().is_none() {
                session.start_mounting_calibration(row.t_s).unwrap();
            }
            Ok::<_, ()>(ControlFlow::Continue(()))
        })
        .unwrap();
        let check = session.glove_check();
        assert!(check.complete, "{check:?}");
        let compass = check.compass_corrected;
        assert!(!compass.hand && !compass.arm && compass.ended, "{check:?}");
    }

    #[test]
    fn the_session_ticks_each_pose_of_the_glove_check_it_was_held_still_in() {
        use bioglove_core::session::CheckPose;
        for (limb, placement, misalignment) in [
            (Limb::Right, Placement::Top, [[0.0; 3]; 2]),
            (Limb::Left, Placement::Palm, random_misalignment(4, 10.0)),
        ] {
            let config = SimConfig {
                limb,
                placement,
                misalignment_deg: misalignment,
                ..SimConfig::default()
            };
            let check_after = |scenario: &Scenario| {
                let sim = simulate(scenario, &config).unwrap();
                let setup = EvaluationSetup::new("t", limb, placement);
                let mut session = EvaluationSession::new(setup, 0).unwrap();
                for_each_scored_pair(&sim, &config.profile, &mut session, |_, _| {
                    Ok::<_, ()>(ControlFlow::Continue(()))
                })
                .unwrap();
                session.glove_check()
            };
            let done = check_after(&Scenario::still_poses());
            assert!(done.complete, "{limb:?} {placement:?}: {done:?}");
            let compass = done.compass_corrected;
            assert!(
                compass.hand && compass.arm && !compass.ended,
                "{limb:?}: {done:?}"
            );
            // Palm-down and still: that pose only, and no compass.
            let rest = check_after(&Scenario::by_name("rest").unwrap());
            assert!(!rest.complete);
            assert_eq!(rest.compass_corrected, Default::default());
            for p in rest.poses {
                let expected = p.pose == CheckPose::PalmDown;
                assert_eq!((p.hand, p.arm), (expected, expected), "{limb:?}: {p:?}");
            }
        }
    }

    #[test]
    fn mounting_calibration_removes_a_15_degree_misalignment() {
        let a = args(FilterConfig::default());
        let rows_of = |name: &str, condition, seed| {
            run_one(&Scenario::by_name(name).unwrap(), condition, seed, &a).unwrap()
        };
        // In the procedure's own posture, thumb-up. Measured: 12.1° → 0.6° (seed 1), 9.3° → 1.1°
        // (seed 2: 10.9° of flexion without the field's bias from the neutral pose) and
        // 5.6° → 0.3° (seed 5: 16.8° with a heading guard kept from before the calibration).
        for seed in [1, 2, 5] {
            let before =
                worst_default_rmse(&rows_of("radial_thumb_up", Condition::Misaligned, seed));
            let after = worst_default_rmse(&rows_of(
                "radial_thumb_up",
                Condition::MisalignedCalibrated,
                seed,
            ));
            assert!(before > 3.0, "15° should show: {before}° (seed {seed})");
            assert!(after < 1.5, "{before}° → {after}° (seed {seed})");
        }
        // Palm-down, with the forearm's mount found without the magnetometers and the field's
        // bias followed as the forearm rolls. Measured, deviation / flexion: seed 1 11.3° / 4.7°
        // → 2.7° / 2.4° (flexion 5.8° with the forearm's roll taken from the sensors' relative
        // heading during the deviation step), seed 5 4.5° / 16.2° → 1.4° / 3.2° (deviation 9.4°
        // with the neutral pose's bias alone).
        let rmse = |rows: &[ResultRow], movement: &str| {
            rows.iter()
                .find(|r| r.method == "default" && r.movement == movement)
                .and_then(|r| r.rmse_static)
                .unwrap()
        };
        for seed in [1, 5] {
            let after = rows_of("radial_palm_down", Condition::MisalignedCalibrated, seed);
            let (deviation, flexion) = (
                rmse(&after, "radial_ulnar"),
                rmse(&after, "flexion_extension"),
            );
            assert!(
                deviation < 3.0 && flexion < 3.5,
                "deviation {deviation}°, flexion {flexion}° (seed {seed})"
            );
        }
    }

    #[test]
    fn the_calibration_in_the_session_finds_the_simulated_mounts() {
        let config = SimConfig {
            misalignment_deg: random_misalignment(3, 15.0),
            ..SimConfig::default()
        };
        let scenario = Scenario::by_name("rest")
            .unwrap()
            .after_mounting_calibration();
        let sim = simulate(&scenario, &config).unwrap();
        let mut session =
            EvaluationSession::new(EvaluationSetup::new("t", Limb::Right, Placement::Top), 0)
                .unwrap();
        let mut started = false;
        for_each_scored_pair(&sim, &config.profile, &mut session, |session, row| {
            if !started && row.t_s >= CALIBRATION_LEAD_S {
                session.start_mounting_calibration(row.t_s).unwrap();
                started = true;
            }
            Ok::<_, ()>(ControlFlow::Continue(()))
        })
        .unwrap();
        let Some(MountingProcedure::Succeeded { calibration, .. }) = session.mounting_procedure()
        else {
            panic!("{:?}", session.mounting_procedure());
        };
        for (imu, deg) in [ImuId::Hand, ImuId::Arm]
            .into_iter()
            .zip(calibration.deviation_from_nominal_deg(Placement::Top))
        {
            assert!((deg - 15.0).abs() < 5.0, "{imu:?}: {deg}°");
        }
    }

    #[test]
    fn the_disturbance_conditions_disturb_the_imu_asked_for() {
        let scenario = Scenario::by_name("rest").unwrap();
        for imu in [ImuArg::Hand, ImuArg::Arm] {
            let a = BenchSimArgs {
                disturbed_imu: imu,
                ..args(FilterConfig::default())
            };
            for condition in [
                Condition::MagneticDisturbance,
                Condition::DisturbanceSudden,
                Condition::DisturbanceSlow,
                Condition::DisturbanceAtStart,
            ] {
                let mut config = SimConfig::default();
                apply_condition(&mut config, condition, &scenario, 1, &a);
                let [d] = &config.disturbances[..] else {
                    panic!("{condition:?}: {:?}", config.disturbances);
                };
                assert_eq!(d.imu, ImuId::from(imu), "{condition:?}");
            }
        }
    }

    #[test]
    fn disturbance_directions_are_spread_and_targets_judged() {
        let names: Vec<String> = Scenario::list().into_iter().map(|i| i.name).collect();
        let mut used: Vec<[f64; 3]> = names.iter().map(|n| disturbance_direction(n)).collect();
        used.sort_by(|a, b| a.partial_cmp(b).unwrap());
        used.dedup();
        assert!(used.len() >= 8, "{used:?}");
        let row = |rmse_static, rmse_all| ResultRow {
            scenario: "s".into(),
            seed: 1,
            method: "default",
            condition: "ideal",
            movement: "radial_ulnar",
            rmse_static,
            rmse_all,
            max_abs: 0.0,
            samples: 1,
            static_samples: 1,
            quality: None,
        };
        assert!(!over_target(&row(Some(1.0), 2.0)));
        assert!(over_target(&row(Some(1.1), 1.0)));
        assert!(over_target(&row(None, 2.1)));
        assert!(over_target(&row(None, f64::NAN)));
    }

    #[test]
    fn the_inhomogeneous_field_adds_half_the_earths_at_the_hand_and_less_at_the_forearm() {
        let config = SimConfig::default();
        let mut directions = Vec::new();
        for name in ["rest", "flexion_thumb_up", "pronation_vertical"] {
            let scenario = Scenario::by_name(name).unwrap();
            for seed in 1..=3 {
                let dipole = dipole_beside_the_hand(&config, &scenario, seed);
                assert_eq!(dipole, dipole_beside_the_hand(&config, &scenario, seed));
                let [hand, arm] = starting_positions(&config, &scenario, seed);
                let at = |p: &Vector3<f64>| dipole.field_mg(p).norm();
                assert!((at(&hand) - HALF_FIELD_MG).abs() < 1e-6, "{name} {seed}");
                assert!(at(&arm) < at(&hand), "{name} {seed}: {}", at(&arm));
                let offset = Vector3::from(dipole.position_m) - hand;
                assert!((offset.norm() - DIPOLE_DISTANCE_M).abs() < 1e-9);
                assert!(offset.z <= 0.0, "below or level with the hand");
                directions.push(dipole.moment_direction);
            }
        }
        directions.dedup();
        assert_eq!(
            directions.len(),
            9,
            "a moment of its own per scenario and seed"
        );
    }

    #[test]
    fn static_rmse_takes_the_static_holds_only_and_is_none_without_any() {
        let mut errors = Errors::default();
        // Thesis method, flexion: 3 still pairs off by 1°, 1 moving pair off by −7°.
        errors[0][0] = vec![(1.0, true), (-7.0, false), (1.0, true), (1.0, true)];
        // Default method, flexion: moving pairs only.
        errors[1][0] = vec![(2.0, false), (-2.0, false)];
        let rows = score("s", Condition::Ideal, 1, &errors, None);
        assert_eq!(rows.len(), 6);
        let thesis = &rows[0];
        assert_eq!(
            (thesis.method, thesis.movement),
            ("thesis", "flexion_extension")
        );
        assert_eq!(thesis.rmse_static, Some(1.0));
        assert_eq!((thesis.samples, thesis.static_samples), (4, 3));
        assert!((thesis.rmse_all - (52.0f64 / 4.0).sqrt()).abs() < 1e-12);
        assert_eq!(thesis.max_abs, 7.0);
        let default = &rows[3];
        assert_eq!(
            (default.method, default.movement),
            ("default", "flexion_extension")
        );
        assert_eq!(default.rmse_static, None);
        assert_eq!(default.static_samples, 0);
        assert_eq!(default.rmse_all, 2.0);
        // None is written as JSON null, as the report promises.
        let json = serde_json::to_value(default).unwrap();
        assert!(json["rmse_static"].is_null(), "{json}");
    }
}
