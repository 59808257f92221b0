//! `bioglove replay`: re-processes a recorded byte stream or raw log through the real decoder,
//! orientation filters and wrist-angle method, and writes the wrist angles per glove loop. A site uses it
//! to re-compute old evaluations after an algorithm update.
//!
//! Output: one CSV row per glove loop whose hand and arm frames both arrived (columns
//! [`CSV_HEADER`]): the arm frame's receive time, the hand frame's, both sensor orientations
//! (sensor → earth, NWU, scalar first; the hand's with the relative heading the wrist's
//! constraint kept where its field was refused, so the two give the angles of the row, see
//! [`EvaluationSession::orientation`]), the three signed wrist angles in degrees, named by
//! anatomy (+ flexion, + ulnar deviation, + pronation), and last the hand filter's own
//! orientation, from its own magnetometer (what `tune` studies). With `--json`, a summary with
//! the maxima as the evaluation session computes them. Limb and placement default to those the raw log
//! records; method and filter default to the current defaults, which is the point of a replay.
//!
//! Files in the thesis's own log format (`*ax;…;mz#roll;pitch;yaw#` lines, no times) replay as
//! bare streams: the decoder skips the angle tails, and `--rate` gives the times.
//!
//! The input readers here ([`read_input`], [`decode_input`]) are shared by the other offline
//! tools (`tune`), so every tool reads recordings the same way.

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::args::{LimbArg, PlacementArg};
use anyhow::{Context, bail};
use bioglove_core::fusion::FilterConfig;
use bioglove_core::protocol::{Decoder, DecoderStats, Event, MAX_FRAME_LEN, encode_sample};
use bioglove_core::rawlog::{self, ParseLimits, RawLogHeader, RawLogMark, RawLogReader};
use bioglove_core::session::{EvaluationSession, EvaluationSetup};
use bioglove_core::wrist::AngleMethod;
use bioglove_core::{ImuId, ImuSample, Limb, Placement};
use serde::Serialize;

/// Arguments of `bioglove replay`.
#[derive(Debug, Clone, clap::Args)]
pub struct ReplayArgs {
    /// The recording: a raw log, or the glove's bare byte stream (told apart by content).
    #[arg(long)]
    pub input: PathBuf,
    /// Wrist-angle method: `default` (anatomical) or `thesis`.
    #[arg(long, default_value = "default", value_parser = parse_method)]
    pub method: AngleMethod,
    /// Orientation filter: `default` (VQF), `vqf[:tau_acc:tau_mag]`, `madgwick[:beta]`,
    /// `mahony[:kp:ki]`.
    #[arg(long, default_value = "default", value_parser = parse_filter)]
    pub filter: FilterConfig,
    /// Limb (default: the raw log's, else right).
    #[arg(long, value_enum)]
    pub limb: Option<LimbArg>,
    /// Hand IMU placement (default: the raw log's, else top).
    #[arg(long, value_enum)]
    pub placement: Option<PlacementArg>,
    /// Loop rate given to a bare stream, which carries no receive times, Hz.
    #[arg(long, default_value_t = 22.0)]
    pub rate: f64,
    /// Where the per-loop CSV goes.
    #[arg(long)]
    pub out: PathBuf,
    /// Print a JSON summary with the evaluation maxima on stdout.
    #[arg(long)]
    pub json: bool,
}

fn parse_method(text: &str) -> Result<AngleMethod, String> {
    AngleMethod::parse(text).map_err(|e| e.to_string())
}

fn parse_filter(text: &str) -> Result<FilterConfig, String> {
    FilterConfig::parse(text).map_err(|e| e.to_string())
}

/// The header of the replay CSV.
pub const CSV_HEADER: &str = "t_s,hand_t_s,q_hand_w,q_hand_x,q_hand_y,q_hand_z,q_arm_w,q_arm_x,q_arm_y,q_arm_z,\
flexion_extension_deg,radial_ulnar_deg,pronation_supination_deg,\
q_hand_filter_w,q_hand_filter_x,q_hand_filter_y,q_hand_filter_z";

/// What a replay found, as printed with `--json`.
#[derive(Debug, Clone, Serialize)]
pub struct ReplaySummary {
    /// Largest flexion, degrees (≥ 0).
    pub max_flexion: f64,
    /// Largest extension, degrees (≥ 0).
    pub max_extension: f64,
    /// Largest pronation, degrees (≥ 0).
    pub max_pronation: f64,
    /// Largest supination, degrees (≥ 0).
    pub max_supination: f64,
    /// Largest radial deviation, degrees (≥ 0).
    pub max_radial_deviation: f64,
    /// Largest ulnar deviation, degrees (≥ 0).
    pub max_ulnar_deviation: f64,
    /// Largest rigidity improvement over the windows, percent.
    pub max_rigidity_improvement: f64,
    /// Valid frames decoded (both IMUs).
    pub frames: u64,
    /// Frames missing from the hand/arm alternation (lost on the link or rejected as malformed).
    pub dropped: u64,
    /// Frames the decoder rejected as malformed.
    pub malformed: u64,
    /// Hand+arm pairs the session formed; each gives a CSV row unless it had no wrist angles
    /// (then a warning counts them).
    pub pairs: u64,
    /// Whether a guided mounting calibration marked in the raw log succeeded (the maxima after
    /// it are on its mounts).
    pub mounting_calibrated: bool,
    /// What the input was.
    pub input_kind: InputKind,
    /// Angle method used.
    pub method: &'static str,
    /// Filter used.
    pub filter: FilterConfig,
    /// Limb used.
    pub limb: Limb,
    /// Placement used.
    pub placement: Placement,
    /// Problems met on the way.
    pub warnings: Vec<String>,
}

/// Runs `bioglove replay`.
pub fn run(args: &ReplayArgs) -> anyhow::Result<()> {
    let input = read_input(&args.input, args.rate)?;
    // The CSV is built in memory and written once the replay succeeded: a refused recording
    // leaves no half-written file, and its error is not mistaken for a write error.
    let mut csv = Vec::new();
    let summary = replay(&input, args, &mut csv)?;
    write_file(&args.out, &csv)?;
    for w in &summary.warnings {
        eprintln!("warning: {w}");
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        eprintln!(
            "{} frames, {} pairs, {} dropped; maxima: flexion {:.1}°, extension {:.1}°, pronation {:.1}°, supination {:.1}°, radial {:.1}°, ulnar {:.1}°",
            summary.frames,
            summary.pairs,
            summary.dropped,
            summary.max_flexion,
            summary.max_extension,
            summary.max_pronation,
            summary.max_supination,
            summary.max_radial_deviation,
            summary.max_ulnar_deviation
        );
    }
    Ok(())
}

/// Writes `bytes` to `path`, with the path in the error.
fn write_file(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let file =
        std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    let mut out = BufWriter::new(file);
    out.write_all(bytes)
        .and_then(|()| out.flush())
        .with_context(|| format!("cannot write {}", path.display()))
}

/// A setting read from the raw log's header: the recorded value, the default (with a warning)
/// when the recording does not say, and an error when it says something unknown.
fn header_value<T: std::str::FromStr + Copy>(
    recorded: Option<&str>,
    name: &str,
    default: T,
    warnings: &mut Vec<String>,
) -> anyhow::Result<T>
where
    T::Err: std::fmt::Display,
{
    match recorded {
        Some(value) => value.parse().map_err(|e| {
            anyhow::anyhow!("the raw log's {name} {value:?} is not valid ({e}); pass --{name}")
        }),
        None => {
            warnings.push(format!(
                "the recording does not say its {name}; assumed the default (pass --{name})"
            ));
            Ok(default)
        }
    }
}

/// Replays a decoded recording through an [`EvaluationSession`] (the same filters, pairing,
/// angle method and maxima as a live evaluation), writing one CSV row per hand+arm pair to `out`.
pub fn replay(
    input: &DecodedInput,
    args: &ReplayArgs,
    out: &mut impl Write,
) -> anyhow::Result<ReplaySummary> {
    let header = &input.header;
    let mut warnings = input.warnings.clone();
    let limb = match args.limb {
        Some(arg) => Limb::from(arg),
        None => header_value(
            header.get(rawlog::keys::LIMB),
            "limb",
            Limb::Right,
            &mut warnings,
        )?,
    };
    let placement = match args.placement {
        Some(arg) => Placement::from(arg),
        None => header_value(
            header.get(rawlog::keys::PLACEMENT),
            "placement",
            Placement::Top,
            &mut warnings,
        )?,
    };
    // The session names its raw log after the patient; an identifier it refuses is replaced.
    let mut setup = EvaluationSetup::new(
        header.get(rawlog::keys::PATIENT_ID).unwrap_or("replay"),
        limb,
        placement,
    );
    setup.method = args.method;
    setup.filter = args.filter;
    let mut session = match EvaluationSession::new(setup.clone(), 0) {
        Ok(s) => s,
        Err(_) => {
            warnings
                .push("the raw log's patient id cannot name a file; replayed as \"replay\"".into());
            setup.patient_id = "replay".into();
            EvaluationSession::new(setup, 0)
                .map_err(|e| anyhow::anyhow!("cannot start the evaluation session: {e}"))?
        }
    };
    writeln!(out, "{CSV_HEADER}")?;
    let mut pairs = 0;
    let mut rows = 0u64;
    let mut last_hand_t_s = f64::NAN;
    let mut marks = input.marks.iter().peekable();
    for (i, event) in input.events.iter().enumerate() {
        while let Some((_, mark)) = marks.next_if(|(before, _)| *before <= i) {
            session.apply_mark(mark);
        }
        session.push_event(event);
        let Event::Sample(sample) = event else {
            continue;
        };
        if sample.imu == ImuId::Hand {
            last_hand_t_s = sample.t_s;
        }
        let stats = session.stats();
        if stats.pairs == pairs {
            continue;
        }
        pairs = stats.pairs;
        let Some(angles) = session.live().angles else {
            continue;
        };
        let (qh, qa, qf) = (
            session.orientation(ImuId::Hand),
            session.orientation(ImuId::Arm),
            session.filter_orientation(ImuId::Hand),
        );
        writeln!(
            out,
            "{:.6},{:.6},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.4},{:.4},{:.4},\
             {:.9},{:.9},{:.9},{:.9}",
            sample.t_s,
            last_hand_t_s,
            qh.w,
            qh.i,
            qh.j,
            qh.k,
            qa.w,
            qa.i,
            qa.j,
            qa.k,
            angles.flexion_extension_deg,
            angles.radial_ulnar_deg,
            angles.pronation_supination_deg,
            qf.w,
            qf.i,
            qf.j,
            qf.k
        )?;
        rows += 1;
    }
    for (_, mark) in marks {
        session.apply_mark(mark);
    }
    let stats = session.stats();
    if rows < stats.pairs {
        warnings.push(format!(
            "{} of {} hand+arm pairs gave no wrist angles (no CSV row)",
            stats.pairs - rows,
            stats.pairs
        ));
    }
    if stats.rejected_samples > 0 {
        warnings.push(format!(
            "{} samples with non-finite values were refused",
            stats.rejected_samples
        ));
    }
    if stats.pairs == 0 {
        warnings.push("no hand frame was followed by an arm frame: no wrist angles".into());
    }
    let m = session.maxima();
    Ok(ReplaySummary {
        max_flexion: m.flexion_deg,
        max_extension: m.extension_deg,
        max_pronation: m.pronation_deg,
        max_supination: m.supination_deg,
        max_radial_deviation: m.radial_deg,
        max_ulnar_deviation: m.ulnar_deg,
        max_rigidity_improvement: m.rigidity_improvement_percent,
        frames: input.stats.frames,
        dropped: stats.dropped_frames,
        malformed: input.stats.malformed,
        pairs: stats.pairs,
        mounting_calibrated: session.quality().mounting_calibrated,
        input_kind: input.kind,
        method: args.method.name(),
        filter: args.filter,
        limb,
        placement,
        warnings,
    })
}

// ---------------------------------------------------------------------------------------------
// Reading a recording: a raw log (versioned, with receive times) or a bare byte stream.
// ---------------------------------------------------------------------------------------------

/// What kind of recording an input file held.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum InputKind {
    /// A BioGlove raw log: a version line, metadata, one timestamped frame per line.
    RawLog,
    /// The glove's bare byte stream (what arrives over BLE or serial), without receive times.
    Stream,
}

/// A recording decoded through the real wire decoder.
#[derive(Debug, Clone)]
pub struct DecodedInput {
    /// What the file was.
    pub kind: InputKind,
    /// What the decoder found, in arrival order: every valid frame of both IMUs (with its
    /// receive time) and the calibration answers.
    pub events: Vec<Event>,
    /// The decoder's counters.
    pub stats: DecoderStats,
    /// The raw log's metadata (empty for a bare stream).
    pub header: RawLogHeader,
    /// The raw log's marks, each with the number of events before it.
    pub marks: Vec<(usize, RawLogMark)>,
    /// Problems that did not stop the decoding (a damaged raw log tail, …).
    pub warnings: Vec<String>,
}

impl DecodedInput {
    /// The samples of both IMUs, in order.
    pub fn samples(&self) -> impl Iterator<Item = &ImuSample> {
        self.events.iter().filter_map(|e| match e {
            Event::Sample(s) => Some(s),
            Event::Ack(_) => None,
        })
    }

    /// The samples of one IMU, in order.
    pub fn samples_of(&self, imu: ImuId) -> Vec<ImuSample> {
        self.samples().filter(|s| s.imu == imu).copied().collect()
    }

    /// Per sample of [`DecodedInput::samples_of`] `imu`, how many samples of `other` came
    /// before it in the stream.
    pub fn samples_before_of(&self, imu: ImuId, other: ImuId) -> Vec<usize> {
        let mut seen = 0;
        let mut out = Vec::new();
        for s in self.samples() {
            if s.imu == imu {
                out.push(seen);
            } else if s.imu == other {
                seen += 1;
            }
        }
        out
    }

    /// Per sample of [`DecodedInput::samples_of`], how many frames of that IMU the stream's
    /// structure shows were lost just before it, counted as the evaluation session counts them
    /// (two frames of the other IMU in a row lost one; a calibration answer starts afresh), so a
    /// tracker run over one IMU can span them as the session's does.
    pub fn lost_before_of(&self, imu: ImuId) -> Vec<u32> {
        let mut out = Vec::new();
        let (mut last, mut lost) = (None, 0u32);
        for event in &self.events {
            match event {
                Event::Ack(_) => last = None,
                Event::Sample(s) => {
                    if last.replace(s.imu) == Some(s.imu) && s.imu != imu {
                        lost += 1;
                    }
                    if s.imu == imu {
                        out.push(std::mem::take(&mut lost));
                    }
                }
            }
        }
        out
    }
}

/// Reads and decodes a recording file (see [`decode_input`]).
pub fn read_input(path: &Path, rate_hz: f64) -> anyhow::Result<DecodedInput> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    decode_input(&bytes, rate_hz).with_context(|| format!("cannot decode {}", path.display()))
}

/// Decodes a recording, telling a raw log from a bare stream by its first line.
///
/// - A raw log's frames are re-encoded and pushed through the wire [`Decoder`] with their
///   receive times, so replaying a log exercises the same decoder (and its lost-frame count) as
///   the live client. A damaged line stops the reading there: the records before it are kept
///   and a warning says where.
/// - A bare stream has no receive times: the decoder runs over it, then each glove loop (a hand
///   frame, then an arm frame) is given the time `loop / rate_hz`. A repeated IMU (the other's
///   frame was lost) starts a new loop, so lost frames leave gaps in time as they would live.
pub fn decode_input(bytes: &[u8], rate_hz: f64) -> anyhow::Result<DecodedInput> {
    if !(rate_hz.is_finite() && rate_hz > 0.0) {
        bail!("the rate must be a positive number of Hz (got {rate_hz})");
    }
    let mut decoder = Decoder::new();
    let mut events = Vec::new();
    let mut warnings = Vec::new();
    let mut marks = Vec::new();
    let (kind, header) = if bytes.starts_with(rawlog::MAGIC.as_bytes()) {
        let mut reader =
            RawLogReader::new(bytes, &ParseLimits::DEFAULT).context("not a readable raw log")?;
        let header = reader.header().clone();
        let mut frame = Vec::with_capacity(MAX_FRAME_LEN);
        while let Some(record) = reader.next() {
            marks.extend(
                reader.marks()[marks.len()..]
                    .iter()
                    .map(|m| (events.len(), m.clone())),
            );
            match record {
                Ok(r) => {
                    frame.clear();
                    encode_sample(&r.sample, &mut frame);
                    decoder.push(&frame, r.sample.t_s, &mut events);
                }
                Err(e) => {
                    warnings.push(format!("raw log damaged, records after it ignored: {e}"));
                    break;
                }
            }
        }
        marks.extend(
            reader.marks()[marks.len()..]
                .iter()
                .map(|m| (events.len(), m.clone())),
        );
        (InputKind::RawLog, header)
    } else {
        decoder.push(bytes, 0.0, &mut events);
        (InputKind::Stream, RawLogHeader::new())
    };
    if kind == InputKind::Stream {
        assign_loop_times(&mut events, rate_hz);
        if decoder.pending_bytes() > 0 {
            warnings.push(format!(
                "the stream ends inside a frame ({} bytes after the last complete one): was the recording cut off?",
                decoder.pending_bytes()
            ));
        }
    }
    let stats = decoder.stats();
    if stats.malformed > 0 {
        warnings.push(format!(
            "{} malformed frames were dropped (damaged on the link or in the file)",
            stats.malformed
        ));
    }
    if stats.frames == 0 {
        // A raw log damaged before its first record: its reading error is the one to show.
        if kind == InputKind::RawLog
            && let Some(w) = warnings.first()
        {
            bail!("no valid frames found: {w}");
        }
        bail!(
            "no valid frames found ({} bytes, {} malformed frames); expected a raw log or the glove's `*…#`/`+…#` stream",
            bytes.len(),
            stats.malformed
        );
    }
    Ok(DecodedInput {
        kind,
        events,
        stats,
        header,
        marks,
        warnings,
    })
}

/// Gives bare-stream samples their loop times: hand then arm share one loop, `1 / rate_hz` apart.
/// A calibration answer ends the loop (the glove pauses its loop to calibrate).
fn assign_loop_times(events: &mut [Event], rate_hz: f64) {
    let mut loop_index = 0u64;
    let mut seen = [false; 2];
    for e in events {
        let s = match e {
            Event::Sample(s) => s,
            Event::Ack(_) => {
                if seen.iter().any(|&b| b) {
                    loop_index += 1;
                    seen = [false; 2];
                }
                continue;
            }
        };
        let hand_opens_loop = s.imu == ImuId::Hand && seen.iter().any(|&b| b);
        if hand_opens_loop || seen[s.imu.index()] {
            loop_index += 1;
            seen = [false; 2];
        }
        seen[s.imu.index()] = true;
        s.t_s = loop_index as f64 / rate_hz;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bioglove_core::rawlog::{RawLogRecord, RawLogWriter};
    use nalgebra::Vector3;

    fn sample(imu: ImuId, t_s: f64) -> ImuSample {
        ImuSample {
            imu,
            t_s,
            accel_g: Vector3::new(0.0, 0.0, 1.0),
            gyro_dps: Vector3::new(0.5, 0.0, 0.0),
            mag_mg: Vector3::new(200.0, 0.0, -400.0),
        }
    }

    fn stream(imus: &[ImuId]) -> Vec<u8> {
        let mut out = Vec::new();
        for &imu in imus {
            encode_sample(&sample(imu, 0.0), &mut out);
        }
        out
    }

    #[test]
    fn bare_stream_gets_loop_times_with_gaps_for_lost_frames() {
        use ImuId::{Arm, Hand};
        // Loop 0: hand+arm; loop 1: hand only (arm lost); loop 2: arm only (hand lost); loop 3.
        let mut bytes = stream(&[Hand, Arm, Hand]);
        bytes.extend_from_slice(b"\r\nACK1");
        bytes.extend(stream(&[Arm, Hand, Arm]));
        let d = decode_input(&bytes, 20.0).unwrap();
        assert_eq!(d.kind, InputKind::Stream);
        let times: Vec<(ImuId, f64)> = d.samples().map(|s| (s.imu, s.t_s)).collect();
        assert_eq!(
            times,
            vec![
                (Hand, 0.0),
                (Arm, 0.0),
                (Hand, 0.05),
                (Arm, 0.1),
                (Hand, 0.15),
                (Arm, 0.15)
            ]
        );
        assert_eq!(d.stats.acks, 1);
        assert_eq!(d.samples_of(Arm).len(), 3);
    }

    #[test]
    fn lost_frames_are_counted_from_the_stream_structure_as_the_session_counts_them() {
        use ImuId::{Arm, Hand};
        // Two arms in a row lost a hand frame, three hands in a row two arm frames; the
        // calibration answer starts the alternation afresh (arm, answer, arm loses nothing).
        let mut bytes = stream(&[Hand, Arm, Arm, Hand, Hand, Hand, Arm]);
        bytes.extend_from_slice(b"\r\nACK1");
        bytes.extend(stream(&[Arm, Hand]));
        let d = decode_input(&bytes, 20.0).unwrap();
        assert_eq!(d.lost_before_of(Hand), vec![0, 1, 0, 0, 0]);
        assert_eq!(d.lost_before_of(Arm), vec![0, 0, 2, 0]);
        assert_eq!(d.lost_before_of(Hand).len(), d.samples_of(Hand).len());
    }

    #[test]
    fn a_marked_mounting_calibration_is_run_again_with_the_same_maxima() {
        use bioglove_sim::kinematics::random_misalignment;
        use bioglove_sim::{Scenario, SensorModel, SimConfig, simulate};
        let config = SimConfig {
            misalignment_deg: random_misalignment(3, 15.0),
            sensor: SensorModel::IDEAL,
            ..SimConfig::ideal(3)
        };
        let sim = simulate(&Scenario::mounting_calibration_then_flexion(4.0), &config).unwrap();
        let setup = EvaluationSetup::new("P-0042", Limb::Right, Placement::Top);
        let mut live = EvaluationSession::new(setup, 0).unwrap();
        let mut decoder = Decoder::new();
        let mut events = Vec::new();
        for n in &sim.notifications {
            events.clear();
            decoder.push(&n.bytes, n.receive_t_s, &mut events);
            events.iter().for_each(|e| live.push_event(e));
            if n.receive_t_s >= 4.0 && live.mounting_procedure().is_none() {
                live.start_mounting_calibration(n.receive_t_s).unwrap();
            }
        }
        assert!(live.quality().mounting_calibrated);
        let input = decode_input(live.raw_log(), 22.0).unwrap();
        assert_eq!(input.marks.len(), 1);
        let args = ReplayArgs {
            input: PathBuf::new(),
            method: AngleMethod::default(),
            filter: FilterConfig::default(),
            limb: None,
            placement: None,
            rate: 22.0,
            out: PathBuf::new(),
            json: true,
        };
        let summary = replay(&input, &args, &mut Vec::new()).unwrap();
        assert!(summary.mounting_calibrated);
        let m = live.maxima();
        assert!(
            (summary.max_flexion - m.flexion_deg).abs() < 0.5,
            "{summary:?} {m:?}"
        );
        assert!((summary.max_extension - m.extension_deg).abs() < 0.5);
        // Without its mark the log replays on the nominal mounts, to other maxima.
        let mut plain = input.clone();
        plain.marks.clear();
        let summary = replay(&plain, &args, &mut Vec::new()).unwrap();
        assert!(!summary.mounting_calibrated);
        assert!(
            (summary.max_flexion - m.flexion_deg).abs() > 2.0,
            "{summary:?} {m:?}"
        );
    }

    #[test]
    fn raw_log_is_recognised_and_keeps_its_times_and_metadata() {
        let mut header = RawLogHeader::new();
        header.insert(rawlog::keys::LIMB, "left").unwrap();
        let mut bytes = Vec::new();
        let mut writer = RawLogWriter::new(&header, &mut bytes);
        for (imu, t) in [(ImuId::Hand, 1.25), (ImuId::Arm, 1.26), (ImuId::Hand, 1.30)] {
            writer
                .record(
                    &RawLogRecord {
                        sample: sample(imu, t),
                        angles_deg: None,
                    },
                    &mut bytes,
                )
                .unwrap();
        }
        let d = decode_input(&bytes, 22.0).unwrap();
        assert_eq!(d.kind, InputKind::RawLog);
        assert_eq!(d.header.get(rawlog::keys::LIMB), Some("left"));
        let times: Vec<f64> = d.samples().map(|s| s.t_s).collect();
        assert_eq!(times, vec![1.25, 1.26, 1.30]);
        assert!(d.warnings.is_empty());
        // A cut-off last line keeps the records before it, with a warning.
        let cut = &bytes[..bytes.len() - 3];
        let d = decode_input(cut, 22.0).unwrap();
        assert_eq!(d.samples().count(), 2);
        assert_eq!(d.warnings.len(), 1);
    }

    #[test]
    fn the_thesis_log_format_replays_as_a_bare_stream() {
        // `*ax;…;mz#roll;pitch;yaw#` per line: the angle tail has no start character, so the
        // decoder skips it with the line ends.
        let records: Vec<RawLogRecord> = [ImuId::Hand, ImuId::Arm, ImuId::Hand, ImuId::Arm]
            .iter()
            .map(|&imu| RawLogRecord {
                sample: sample(imu, 0.0),
                angles_deg: Some(rawlog::RollPitchYaw {
                    roll_deg: 12.5,
                    pitch_deg: -3.25,
                    yaw_deg: 95.0,
                }),
            })
            .collect();
        let mut bytes = Vec::new();
        rawlog::export_thesis(&records, &mut bytes).unwrap();
        let d = decode_input(&bytes, 22.0).unwrap();
        assert_eq!(d.kind, InputKind::Stream);
        assert_eq!(d.stats.frames, 4);
        assert_eq!(d.stats.malformed, 0);
        let s = d.samples_of(ImuId::Arm)[1];
        assert_eq!(s.accel_g, Vector3::new(0.0, 0.0, 1.0));
        assert!((s.t_s - 1.0 / 22.0).abs() < 1e-12);
    }

    #[test]
    fn a_cut_off_or_damaged_stream_is_read_with_warnings() {
        use ImuId::{Arm, Hand};
        let whole = stream(&[Hand, Arm, Hand, Arm]);
        let d = decode_input(&whole, 22.0).unwrap();
        assert!(d.warnings.is_empty(), "{:?}", d.warnings);
        // Cut inside the last frame: three frames, and a warning that the file ends mid-frame.
        let d = decode_input(&whole[..whole.len() - 5], 22.0).unwrap();
        assert_eq!(d.stats.frames, 3);
        assert_eq!(d.warnings.len(), 1, "{:?}", d.warnings);
        assert!(
            d.warnings[0].contains("ends inside a frame"),
            "{:?}",
            d.warnings
        );
        // A frame with a field too few is dropped and said so.
        let mut damaged = stream(&[Hand]);
        damaged.extend_from_slice(b"+1;2;3;4;5;6;7;8#");
        damaged.extend(stream(&[Hand]));
        let d = decode_input(&damaged, 22.0).unwrap();
        assert_eq!((d.stats.frames, d.stats.malformed), (2, 1));
        assert!(
            d.warnings.iter().any(|w| w.contains("1 malformed frames")),
            "{:?}",
            d.warnings
        );
    }

    #[test]
    fn garbage_and_bad_rates_are_refused() {
        assert!(decode_input(b"hello world", 22.0).is_err());
        assert!(decode_input(b"", 22.0).is_err());
        assert!(decode_input(&stream(&[ImuId::Hand]), 0.0).is_err());
        assert!(decode_input(&stream(&[ImuId::Hand]), f64::NAN).is_err());
        assert!(decode_input(b"bioglove-rawlog 99\n", 22.0).is_err());
        // A raw log whose first record is damaged says where.
        let err = decode_input(b"bioglove-rawlog 1\n@limb=left\ngarbage line\n", 22.0)
            .unwrap_err()
            .to_string();
        assert!(err.contains("line 3"), "{err}");
    }
}
