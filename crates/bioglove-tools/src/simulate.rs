//! `bioglove simulate`: runs a scenario of the virtual glove and writes its wire stream to a
//! file, to stdout or, live, to a pseudo-terminal that answers `cal` like the glove; `--truth`
//! writes the ground truth beside it.

use std::io::Write as _;
use std::path::PathBuf;

use crate::args::{LimbArg, PlacementArg};
use anyhow::{Context, bail};
use bioglove_core::ImuId;
use bioglove_core::protocol::FramePrecision;
use bioglove_sim::kinematics::random_misalignment;
use bioglove_sim::{MagneticDisturbance, Scenario, SimConfig, simulate};

/// Wire precision, as a command-line value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PrecisionArg {
    /// 4 decimals for g, 2 for °/s and mG (finer than the sensor's resolution).
    Default,
    /// 2 decimals everywhere, as the Arduino's `Serial.print(float)` writes.
    Arduino,
}

/// Arguments of `bioglove simulate`.
#[derive(Debug, Clone, clap::Args)]
pub struct SimulateArgs {
    /// List the scenarios and exit.
    #[arg(long)]
    pub list: bool,
    /// Scenario to run (see --list).
    #[arg(long, required_unless_present = "list")]
    pub scenario: Option<String>,
    /// Seed of every random draw (sensor errors, noise, timing, losses, random motion).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Limb wearing the glove.
    #[arg(long, value_enum, default_value = "right")]
    pub limb: LimbArg,
    /// Where the hand IMU sits.
    #[arg(long, value_enum, default_value = "top")]
    pub placement: PlacementArg,
    /// Mount each IMU this many degrees off its segment, about a random axis drawn from the seed.
    #[arg(long, default_value_t = 0.0)]
    pub misalignment_deg: f64,
    /// Perfect sensors on an exact 22 Hz loop with nothing lost (only quantisation remains).
    #[arg(long)]
    pub ideal: bool,
    /// Probability that a frame is lost (default: the glove's 0.005, or 0 with --ideal).
    #[arg(long)]
    pub drop_probability: Option<f64>,
    /// Start with no hard-iron bias stored in the glove (as before its first `cal`).
    #[arg(long)]
    pub mag_uncalibrated: bool,
    /// Bring a magnetic disturbance of this strength (mG) near the hand IMU during the middle
    /// third of the scenario (a metal instrument approaching the hand).
    #[arg(long)]
    pub disturbance_mg: Option<f64>,
    /// Decimals on the wire: the encoder's default, or the Arduino's 2 decimals everywhere.
    #[arg(long, value_enum, default_value = "default")]
    pub precision: PrecisionArg,
    /// Write the byte stream to this file.
    #[arg(long, group = "output")]
    pub out: Option<PathBuf>,
    /// Write the byte stream to stdout.
    #[arg(long, group = "output")]
    pub stdout: bool,
    /// Stream live on a new pseudo-terminal (its path is printed on stdout); answers `cal`.
    #[arg(long, group = "output")]
    pub pty: bool,
    /// Write the ground truth (CSV) to this file.
    ///
    /// One row per glove loop: `t_s` (sampling instant of both IMUs, s);
    /// `hand_receive_t_s`, `arm_receive_t_s` (when each frame arrived, empty when it was lost);
    /// `static_hold`, `calibrating` (0/1); the quaternions `q_hand_sensor_*`, `q_arm_sensor_*`
    /// (sensor → earth) and `q_hand_segment_*`, `q_arm_segment_*` (segment → earth), each
    /// `w,x,y,z` (Hamilton, scalar first, earth frame NWU); the forearm's `heading_deg` (from
    /// north toward west) and `elevation_deg`; the wrist angles in degrees, named by anatomy:
    /// `flexion_extension_deg` (+ flexion), `radial_ulnar_deg` (+ ulnar),
    /// `pronation_supination_deg` (+ pronation); `flexion_rate_dps` (°/s, + while flexing).
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Also write the stream as a BioGlove raw log (frames with receive times) to this file.
    #[arg(long, conflicts_with = "pty")]
    pub raw_log: Option<PathBuf>,
    /// Length of each magnetometer calibration phase, seconds (19 on the glove).
    #[arg(long, default_value_t = 19.0)]
    pub cal_phase_s: f64,
    /// --pty: stop after this many seconds of glove time (default: run until Ctrl-C, holding
    /// the scenario's last pose after it ends).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// --pty: run this many times faster than real time.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
}

impl SimulateArgs {
    /// The simulation configuration these arguments describe, for `scenario`.
    pub fn config_for(&self, scenario: &Scenario) -> anyhow::Result<SimConfig> {
        let mut config = self.config()?;
        if let Some(mg) = self.disturbance_mg {
            if !(mg.is_finite() && (0.0..=20_000.0).contains(&mg)) {
                bail!("--disturbance-mg must be between 0 and 20000");
            }
            let third = scenario.duration_s / 3.0;
            let ramp_s = (third / 4.0).min(2.0);
            config.disturbances.push(MagneticDisturbance {
                imu: ImuId::Hand,
                start_s: third - ramp_s,
                ramp_s,
                hold_s: third,
                peak_mg: mg,
                direction_earth: [0.3, 1.0, 0.2],
            });
        }
        Ok(config)
    }

    /// The simulation configuration these arguments describe (without a disturbance, which
    /// depends on the scenario's length: see [`SimulateArgs::config_for`]).
    pub fn config(&self) -> anyhow::Result<SimConfig> {
        let mut config = if self.ideal {
            SimConfig::ideal(self.seed)
        } else {
            SimConfig::default()
        };
        config.seed = self.seed;
        config.limb = self.limb.into();
        config.placement = self.placement.into();
        if !(self.misalignment_deg.is_finite() && (0.0..=90.0).contains(&self.misalignment_deg)) {
            bail!("--misalignment-deg must be between 0 and 90");
        }
        config.misalignment_deg = random_misalignment(self.seed, self.misalignment_deg);
        if let Some(p) = self.drop_probability {
            config.timing.drop_probability = p;
        }
        config.mag_calibrated = !self.mag_uncalibrated;
        config.cal_phase_s = self.cal_phase_s;
        config.precision = match self.precision {
            PrecisionArg::Default => FramePrecision::DEFAULT,
            PrecisionArg::Arduino => FramePrecision::ARDUINO,
        };
        Ok(config)
    }
}

/// Runs `bioglove simulate`.
pub fn run(args: &SimulateArgs) -> anyhow::Result<()> {
    if args.list {
        let list = Scenario::list();
        let width = list.iter().map(|i| i.name.len()).max().unwrap_or(0);
        let mut out = std::io::stdout().lock();
        for info in list {
            writeln!(out, "{:width$}  {}", info.name, info.description)?;
        }
        return Ok(());
    }
    let name = args.scenario.as_deref().context("--scenario is required")?;
    let scenario = Scenario::by_name(name)?;
    let config = args.config_for(&scenario)?;
    if args.pty {
        return pty::run(&scenario, &config, args);
    }
    if args.out.is_none() && !args.stdout {
        bail!("choose where the stream goes: --out FILE, --stdout or --pty");
    }
    let sim = simulate(&scenario, &config)?;
    let stream = sim.byte_stream();
    if let Some(path) = &args.out {
        std::fs::write(path, &stream)
            .with_context(|| format!("cannot write {}", path.display()))?;
    } else {
        let mut out = std::io::stdout().lock();
        match out.write_all(&stream).and_then(|()| out.flush()) {
            // A reader that stops early (`| head`) is not an error.
            Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => return Ok(()),
            other => other.context("cannot write the stream to stdout")?,
        }
    }
    if let Some(path) = &args.truth {
        std::fs::write(path, sim.truth_csv())
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    if let Some(path) = &args.raw_log {
        std::fs::write(path, sim.raw_log())
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    let received: usize = sim
        .truth
        .iter()
        .map(|r| {
            usize::from(r.hand_receive_t_s.is_some()) + usize::from(r.arm_receive_t_s.is_some())
        })
        .sum();
    eprintln!(
        "{}: {:.1} s, {} loops, {} of {} frames sent intact, {} bytes in {} notifications",
        scenario.name,
        scenario.duration_s,
        sim.truth.len(),
        received,
        2 * sim.truth.len(),
        stream.len(),
        sim.notifications.len()
    );
    if let Some(r) = sim.rigidity {
        eprintln!(
            "expected rigidity: mean flexion rate {:.2} °/s, mean peak {:.2} °/s, Φ {:.2}, improvement {:.1} %",
            r.mean_flexion_rate_dps, r.mean_peak_rate_dps, r.phi, r.improvement_pct
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use bioglove_core::{Limb, Placement};
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Wrapper {
        #[command(flatten)]
        args: SimulateArgs,
    }

    fn parse(line: &[&str]) -> Result<SimulateArgs, clap::Error> {
        Wrapper::try_parse_from(std::iter::once("simulate").chain(line.iter().copied()))
            .map(|w| w.args)
    }

    #[test]
    fn the_truth_help_names_every_column_of_the_truth_csv() {
        use clap::Args as _;
        let cmd = SimulateArgs::augment_args(clap::Command::new("simulate"));
        let arg = cmd.get_arguments().find(|a| a.get_id() == "truth").unwrap();
        let help = arg.get_long_help().unwrap().to_string();
        for column in bioglove_sim::glove::TRUTH_CSV_HEADER.split(',') {
            // Quaternion components are named once per quaternion, as `q_…_*`.
            let name = match column.rsplit_once('_') {
                Some((q, "w" | "x" | "y" | "z")) if q.starts_with("q_") => format!("`{q}_*`"),
                _ => format!("`{column}`"),
            };
            assert!(help.contains(&name), "{name} is not in the --truth help");
        }
    }

    #[test]
    fn writes_stream_truth_and_raw_log_files() {
        let dir = std::env::temp_dir().join(format!("bioglove-simulate-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (out, truth, log) = (dir.join("s.bin"), dir.join("t.csv"), dir.join("r.log"));
        let args = parse(&[
            "--scenario",
            "radial_thumb_up",
            "--seed",
            "4",
            "--limb",
            "left",
            "--placement",
            "palm",
            "--misalignment-deg",
            "3",
            "--out",
            out.to_str().unwrap(),
            "--truth",
            truth.to_str().unwrap(),
            "--raw-log",
            log.to_str().unwrap(),
        ])
        .unwrap();
        let config = args.config().unwrap();
        assert_eq!(
            (config.limb, config.placement),
            (Limb::Left, Placement::Palm)
        );
        assert!(
            config.misalignment_deg[0]
                .iter()
                .map(|x| x * x)
                .sum::<f64>()
                .sqrt()
                > 2.99
        );
        run(&args).unwrap();
        let expected = simulate(&Scenario::by_name("radial_thumb_up").unwrap(), &config).unwrap();
        assert_eq!(std::fs::read(&out).unwrap(), expected.byte_stream());
        assert_eq!(
            std::fs::read_to_string(&truth).unwrap(),
            expected.truth_csv()
        );
        assert_eq!(std::fs::read(&log).unwrap(), expected.raw_log());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn disturbance_and_precision_options() {
        let args = parse(&[
            "--scenario",
            "rest",
            "--stdout",
            "--disturbance-mg",
            "250",
            "--precision",
            "arduino",
        ])
        .unwrap();
        let scenario = Scenario::by_name("rest").unwrap();
        let config = args.config_for(&scenario).unwrap();
        assert_eq!(config.precision, FramePrecision::ARDUINO);
        let d = config.disturbances[0];
        assert_eq!((d.imu, d.peak_mg), (ImuId::Hand, 250.0));
        // Full strength through the middle third of the 60 s scenario.
        assert_eq!(d.envelope(20.0), 1.0);
        assert_eq!(d.envelope(39.9), 1.0);
        assert_eq!(d.envelope(17.0), 0.0);
        let stream = simulate(&scenario, &config).unwrap().byte_stream();
        let text = String::from_utf8(stream).unwrap();
        let first = text.split('#').next().unwrap();
        assert!(
            first
                .split(';')
                .all(|f| f.split('.').nth(1).is_none_or(|d| d.len() == 2)),
            "{first}"
        );
    }

    #[test]
    fn refuses_bad_arguments() {
        assert!(parse(&[]).is_err(), "a scenario or --list is required");
        assert!(parse(&["--scenario", "rest", "--out", "a", "--stdout"]).is_err());
        assert!(parse(&["--scenario", "rest", "--pty", "--raw-log", "x"]).is_err());
        let no_output = parse(&["--scenario", "rest"]).unwrap();
        assert!(run(&no_output).is_err());
        let unknown = parse(&["--scenario", "nope", "--stdout"]).unwrap();
        assert!(
            run(&unknown)
                .unwrap_err()
                .to_string()
                .contains("unknown scenario")
        );
        let bad = parse(&[
            "--scenario",
            "rest",
            "--stdout",
            "--misalignment-deg",
            "120",
        ])
        .unwrap();
        assert!(bad.config().is_err());
        let bad = parse(&["--scenario", "rest", "--stdout", "--disturbance-mg", "nan"]).unwrap();
        assert!(bad.config_for(&Scenario::by_name("rest").unwrap()).is_err());
        let bad = parse(&["--scenario", "rest", "--stdout", "--drop-probability", "2"]).unwrap();
        assert!(run(&bad).is_err());
    }
}

#[cfg(unix)]
pub mod pty {
    //! Live streaming on a pseudo-terminal.

    use std::io::{ErrorKind, Read as _, Write as _};
    use std::os::unix::fs::OpenOptionsExt as _;
    use std::time::{Duration, Instant};

    use anyhow::Context;
    use bioglove_sim::{Scenario, SimConfig, VirtualGlove, glove::TRUTH_CSV_HEADER, truth_csv};
    use nix::fcntl::{FcntlArg, OFlag, fcntl};
    use nix::pty::{PtyMaster, grantpt, posix_openpt, ptsname_r, unlockpt};
    use nix::sys::termios::{FlushArg, SetArg, cfmakeraw, tcflush, tcgetattr, tcsetattr};

    use super::SimulateArgs;

    /// A pseudo-terminal pair: the glove writes to the master; a client opens the slave path.
    pub struct Pty {
        master: PtyMaster,
        /// Kept open so the master never reads end-of-file while no client is attached.
        slave: std::fs::File,
        /// Path of the slave side.
        pub path: String,
    }

    impl Pty {
        /// Opens a raw (no echo, no line editing), non-blocking pair.
        pub fn open() -> anyhow::Result<Pty> {
            let master = posix_openpt(OFlag::O_RDWR | OFlag::O_NOCTTY).context("posix_openpt")?;
            grantpt(&master).context("grantpt")?;
            unlockpt(&master).context("unlockpt")?;
            let path = ptsname_r(&master).context("ptsname")?;
            let slave = std::fs::OpenOptions::new()
                .read(true)
                .write(true)
                .custom_flags(OFlag::O_NOCTTY.bits())
                .open(&path)
                .with_context(|| format!("cannot open {path}"))?;
            let mut t = tcgetattr(&slave).context("tcgetattr")?;
            cfmakeraw(&mut t);
            tcsetattr(&slave, SetArg::TCSANOW, &t).context("tcsetattr")?;
            fcntl(&master, FcntlArg::F_SETFL(OFlag::O_NONBLOCK)).context("O_NONBLOCK")?;
            Ok(Pty {
                master,
                slave,
                path,
            })
        }
    }

    /// Options of a live run.
    #[derive(Debug, Clone, Copy)]
    pub struct LiveOptions {
        /// Stop after this much glove time, seconds (`None`: run forever).
        pub duration_s: Option<f64>,
        /// Speed-up over real time.
        pub speed: f64,
    }

    /// What a live run did.
    #[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
    pub struct LiveReport {
        /// Bytes written to the pseudo-terminal.
        pub bytes_written: u64,
        /// Bytes lost because nobody read them and the terminal's buffer was full.
        pub bytes_lost: u64,
        /// Bytes the client wrote to the glove.
        pub bytes_received: u64,
    }

    /// Streams `glove` on `pty` in real time (× `speed`), feeding what the client writes back to
    /// the glove, and hands each batch of released truth rows to `on_truth`.
    pub fn stream(
        pty: &Pty,
        glove: &mut VirtualGlove,
        options: LiveOptions,
        mut on_truth: impl FnMut(&[bioglove_sim::TruthRow]) -> anyhow::Result<()>,
    ) -> anyhow::Result<LiveReport> {
        let speed = if options.speed.is_finite() && options.speed > 0.0 {
            options.speed
        } else {
            1.0
        };
        let start = Instant::now();
        let mut report = LiveReport::default();
        let mut notifications = Vec::new();
        let mut rows = Vec::new();
        let mut buf = [0u8; 256];
        let mut master = &pty.master;
        loop {
            let now_s = start.elapsed().as_secs_f64() * speed;
            loop {
                match master.read(&mut buf) {
                    Ok(0) => break,
                    Ok(n) => {
                        report.bytes_received += n as u64;
                        glove.write(now_s, &buf[..n]);
                    }
                    Err(e)
                        if e.kind() == ErrorKind::WouldBlock
                            || e.kind() == ErrorKind::Interrupted =>
                    {
                        break;
                    }
                    // EIO: no client has the slave open right now.
                    Err(e) if e.raw_os_error() == Some(nix::libc::EIO) => break,
                    Err(e) => return Err(e).context("reading the pseudo-terminal"),
                }
            }
            let until = options.duration_s.map_or(now_s, |d| now_s.min(d));
            glove.advance(until, &mut notifications, &mut rows);
            for n in notifications.drain(..) {
                let mut rest: &[u8] = &n.bytes;
                while !rest.is_empty() {
                    match master.write(rest) {
                        Ok(k) => {
                            report.bytes_written += k as u64;
                            rest = &rest[k..];
                        }
                        Err(e) if e.kind() == ErrorKind::Interrupted => {}
                        Err(e)
                            if e.kind() == ErrorKind::WouldBlock
                                || e.raw_os_error() == Some(nix::libc::EIO) =>
                        {
                            // Nobody reads: the bytes are lost, as on a serial line, and what
                            // waits unread is dropped so that a client opening the port later
                            // starts with fresh frames rather than seconds-old ones.
                            let _ = tcflush(&pty.slave, FlushArg::TCIFLUSH);
                            report.bytes_lost += rest.len() as u64;
                            break;
                        }
                        Err(e) => return Err(e).context("writing the pseudo-terminal"),
                    }
                }
            }
            if !rows.is_empty() {
                on_truth(&rows)?;
                rows.clear();
            }
            if options.duration_s.is_some_and(|d| now_s >= d) {
                return Ok(report);
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// `bioglove simulate --pty`.
    pub fn run(scenario: &Scenario, config: &SimConfig, args: &SimulateArgs) -> anyhow::Result<()> {
        let mut config = config.clone();
        config.continue_after_end = true;
        let mut glove = VirtualGlove::new(scenario, &config)?;
        let pty = Pty::open()?;
        let mut truth_file = match &args.truth {
            Some(path) => {
                let mut f = std::fs::File::create(path)
                    .with_context(|| format!("cannot create {}", path.display()))?;
                writeln!(f, "{TRUTH_CSV_HEADER}")?;
                Some(f)
            }
            None => None,
        };
        println!("{}", pty.path);
        std::io::stdout().flush()?;
        let pace = if args.speed == 1.0 {
            String::new()
        } else {
            format!(", {}× real time", args.speed)
        };
        eprintln!(
            "streaming `{}` on {} at {:.0} Hz of glove time{pace}; write `cal` to calibrate; Ctrl-C ends",
            scenario.name, pty.path, config.timing.rate_hz
        );
        let report = stream(
            &pty,
            &mut glove,
            LiveOptions {
                duration_s: args.duration_s,
                speed: args.speed,
            },
            |rows| {
                if let Some(f) = truth_file.as_mut() {
                    let csv = truth_csv(rows);
                    // Skip the header line truth_csv starts with.
                    let body = csv.split_once('\n').map_or("", |(_, b)| b);
                    f.write_all(body.as_bytes())?;
                    f.flush()?;
                }
                Ok(())
            },
        )?;
        eprintln!(
            "wrote {} bytes ({} lost with no reader), received {} bytes",
            report.bytes_written, report.bytes_lost, report.bytes_received
        );
        Ok(())
    }

    #[cfg(test)]
    mod tests {
        use super::*;
        use bioglove_core::protocol::{Ack, Decoder, Event};

        #[test]
        fn pty_without_a_reader_drops_bytes_instead_of_blocking() {
            let scenario = Scenario::by_name("rest").unwrap();
            let mut glove = VirtualGlove::new(&scenario, &SimConfig::default()).unwrap();
            let pty = Pty::open().unwrap();
            // 40 s of glove time (about 110 kB) in about 2 s: far more than the terminal buffers.
            let options = LiveOptions {
                duration_s: Some(40.0),
                speed: 20.0,
            };
            let report = stream(&pty, &mut glove, options, |_| Ok(())).unwrap();
            assert!(report.bytes_lost > 0, "{report:?}");
            assert!(report.bytes_written > 0);
        }

        #[test]
        fn pty_streams_frames_and_answers_cal() {
            let scenario = Scenario::by_name("rest").unwrap();
            let config = SimConfig {
                cal_phase_s: 0.5,
                continue_after_end: true,
                ..SimConfig::default()
            };
            let mut glove = VirtualGlove::new(&scenario, &config).unwrap();
            let pty = Pty::open().unwrap();
            let path = pty.path.clone();
            let client = std::thread::spawn(move || {
                let mut port = std::fs::OpenOptions::new()
                    .read(true)
                    .write(true)
                    .open(&path)
                    .unwrap();
                let mut received = Vec::new();
                let mut buf = [0u8; 512];
                let start = Instant::now();
                let mut sent = false;
                // Blocking reads; the glove streams continuously so each returns soon.
                while start.elapsed() < Duration::from_millis(2500) {
                    let n = port.read(&mut buf).unwrap();
                    received.extend_from_slice(&buf[..n]);
                    if !sent && start.elapsed() > Duration::from_millis(500) {
                        port.write_all(b"cal").unwrap();
                        sent = true;
                    }
                }
                received
            });
            let report = stream(
                &pty,
                &mut glove,
                LiveOptions {
                    duration_s: Some(3.0),
                    speed: 1.0,
                },
                |_| Ok(()),
            )
            .unwrap();
            let received = client.join().unwrap();
            assert_eq!(report.bytes_received, 3);
            let mut decoder = Decoder::new();
            let mut events = Vec::new();
            decoder.push(&received, 0.0, &mut events);
            let acks: Vec<Ack> = events
                .iter()
                .filter_map(|e| match e {
                    Event::Ack(a) => Some(*a),
                    _ => None,
                })
                .collect();
            assert_eq!(acks, vec![Ack::Ack1, Ack::Ack2, Ack::Ack3]);
            let frames = events
                .iter()
                .filter(|e| matches!(e, Event::Sample(_)))
                .count();
            // About 22 loops per second, two frames each, minus the 1 s of calibration.
            assert!(frames > 40, "{frames} frames");
            assert_eq!(decoder.stats().malformed, 0);
        }
    }
}

#[cfg(not(unix))]
mod pty {
    use bioglove_sim::{Scenario, SimConfig};

    pub fn run(_: &Scenario, _: &SimConfig, _: &super::SimulateArgs) -> anyhow::Result<()> {
        anyhow::bail!("--pty needs a Unix pseudo-terminal")
    }
}
