//! An evaluation being recorded, in plain Rust (no JavaScript types, so the host tests run it):
//! bytes from any glove source → [`Decoder`] → [`EvaluationSession`]; what the page shows; the
//! upload built from the wire crate's [`EvaluationUpload`].

use bioglove_core::calibration::{
    CalibrationAction, CalibrationConfig, CalibrationExchange, CalibrationProgress,
};
use bioglove_core::protocol::{Decoder, DecoderStats, Event};
use bioglove_core::rawlog::{LogDateTime, ParseLimits, RawLogReader};
use bioglove_core::session::{
    EvaluationSession, EvaluationSetup, GloveCheck, LiveView, Maxima, Methodology,
    MountingProcedure, Pair, PairMode, SessionStats, Targets, Warning,
};
use bioglove_core::wrist::{CalibrationPhase, HeadingSource, Mounting, Segments};
use bioglove_core::{ImuId, Limb, Placement};
use bioglove_wire::marks::Shown;
use bioglove_wire::{EvaluationUpload, FieldError, MovementTargets, Quality};
use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// The client name and version sent as `client_version`.
pub const CLIENT_VERSION: &str = concat!("bioglove-web/", env!("CARGO_PKG_VERSION"));

/// What the start dialog sends: the API's field names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Start {
    /// Pseudonymous patient code.
    pub patient_id: String,
    /// `left` or `right`.
    pub limb: Limb,
    /// `top` or `palm`.
    pub sensor_position: Placement,
    /// The user's targets (`GET /api/v1/preferences`); the defaults when absent.
    #[serde(default)]
    pub targets: Option<MovementTargets>,
}

/// What the page draws after each batch of bytes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct View {
    /// Values, modes and percentages of the four measurements.
    pub live: LiveView,
    /// The running maxima.
    pub maxima: Maxima,
    /// The targets of "% of target", by movement (the preferences' names).
    pub targets: MovementTargets,
    /// The warnings that apply now, with the words to show.
    pub warnings: Vec<ShownWarning>,
    /// The session's counters.
    pub stats: SessionStats,
    /// The decoder's counters since the start.
    pub decoder: DecoderStats,
    /// Forearm and hand segment orientations (segment → earth, NWU) as `[w, x, y, z]`, for the
    /// 3D view; `None` before both IMUs have reported.
    pub segments: Option<[[f64; 4]; 2]>,
    /// Hand minus forearm angular rate about the flexion axis, °/s (the rigidity signal).
    pub flexion_rate_dps: Option<f64>,
    /// Bytes of raw log written so far.
    pub raw_log_bytes: usize,
    /// The guided mounting calibration's progress or outcome; `None` before the first.
    pub mounting: Option<MountingView>,
    /// The measurement quality marks as they stand, in the detail page's words: the page shows
    /// them beside the angles and in the finish dialog, before the upload.
    pub quality: Shown,
    /// Which poses of the glove check each IMU has been seen still in.
    pub glove_check: GloveCheck,
}

/// The guided mounting calibration as the page shows it: the session's state (`state`:
/// `running`, `succeeded`, `failed`, `cancelled`, with its fields) and the words to show.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MountingView {
    /// Where it is, or how it ended.
    #[serde(flatten)]
    pub procedure: MountingProcedure,
    /// What to do now, while it runs.
    pub instruction: Option<&'static str>,
    /// The outcome in words, once it has ended.
    pub outcome: Option<String>,
}

/// What the user does in a step of the guided mounting calibration.
pub fn mounting_instruction(phase: CalibrationPhase) -> &'static str {
    match phase {
        CalibrationPhase::Neutral => "Forearm thumb up, wrist straight, keep still",
        CalibrationPhase::FlexionExtension => {
            "Bend the wrist up and down a few times, forearm still"
        }
        CalibrationPhase::Deviation => "Move the hand side to side a few times, wrist straight",
        CalibrationPhase::Pronation => {
            "Turn the palm down and hold, then up and hold, wrist straight"
        }
    }
}

fn mounting_view(procedure: &MountingProcedure) -> MountingView {
    let (instruction, outcome) = match procedure {
        MountingProcedure::Running(p) => (Some(mounting_instruction(p.phase)), None),
        MountingProcedure::Succeeded {
            hand_from_nominal_deg,
            arm_from_nominal_deg,
            ..
        } => (
            None,
            Some(format!(
                "Mounting calibrated: the hand sensor sits {hand_from_nominal_deg:.1}° and the \
                 forearm sensor {arm_from_nominal_deg:.1}° from the nominal mount. The maxima \
                 start again, and a neutral set before is cleared."
            )),
        ),
        MountingProcedure::Failed { message, .. } => (
            None,
            Some(format!(
                "Mounting calibration failed: {message}. Nothing was changed; try again."
            )),
        ),
        MountingProcedure::Cancelled => (
            None,
            Some("Mounting calibration cancelled; nothing was changed.".into()),
        ),
    };
    MountingView {
        procedure: procedure.clone(),
        instruction,
        outcome,
    }
}

/// A warning and its text.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShownWarning {
    /// The session's warning.
    #[serde(flatten)]
    pub warning: Warning,
    /// What it means for the clinician.
    pub message: String,
}

/// The text of a warning.
pub fn warning_text(w: &Warning) -> String {
    match w {
        Warning::PronationArmRollOutOfRange => {
            "Arm roll outside 60–120°: pronation/supination may be wrong; hold the forearm \
             horizontal, thumb up."
                .into()
        }
        Warning::PronationForearmNearVertical { heading } => match heading {
            HeadingSource::Held => {
                "Forearm near vertical: pronation keeps the heading from before.".into()
            }
            _ => "Forearm near vertical: pronation counts from the pose it came up in.".into(),
        },
        Warning::GimbalLock => "A pitch beyond ±80°: flexion and deviation are approximate.".into(),
        Warning::FramesDropped { total } => {
            format!(
                "Frames lost ({total} since the start): check the glove's distance and battery."
            )
        }
        Warning::MagneticDisturbance { imu } => format!(
            "Magnetic field anomaly at the {} sensor: keep metal and magnets away; headings rely \
             on the gyroscope meanwhile.",
            match imu {
                ImuId::Hand => "hand",
                ImuId::Arm => "forearm",
            }
        ),
        Warning::RelativeHeadingUnconfirmed => {
            "Hand and forearm headings not confirmed yet (the magnetic field differs between the \
             sensors or has not been checked): flex and deviate the wrist a few times; flexion \
             and deviation may be off until then."
                .into()
        }
        Warning::AccelerometerOffset {
            imu,
            strength_off_pct,
        } => format!(
            "The {} sensor reads gravity {}% off while still: the glove was not lying flat when \
             it was switched on, and tilts are off. Switch the glove off, lay it flat on a table \
             and switch it on again.",
            match imu {
                ImuId::Hand => "hand",
                ImuId::Arm => "forearm",
            },
            strength_off_pct.abs()
        ),
        Warning::SamplesRejected { total } => {
            format!("{total} samples with invalid numbers were refused.")
        }
    }
}

/// Parses a measurement button's name (`flexion_extension`, `pronation_supination`,
/// `radial_ulnar`, `rigidity`).
pub fn parse_pair(name: &str) -> Result<Pair, String> {
    serde_json::from_value(serde_json::Value::String(name.to_owned()))
        .map_err(|_| format!("unknown measurement {name:?}"))
}

/// The wire crate's rules on a patient ID, alone (the start dialog checks it before recording).
pub fn patient_id_errors(patient_id: &str) -> Vec<FieldError> {
    let probe = EvaluationUpload {
        uuid: "00000000-0000-4000-8000-000000000000".into(),
        patient_id: patient_id.to_owned(),
        date_time: "2026-01-01T00:00:00Z".into(),
        max_flexion: 0.0,
        max_extension: 0.0,
        max_pronation: 0.0,
        max_supination: 0.0,
        max_radial_deviation: 0.0,
        max_ulnar_deviation: 0.0,
        max_rigidity_improvement: 0.0,
        limb: Limb::Right,
        sensor_position: Placement::Top,
        methodology: Methodology::Active,
        notes: None,
        dbs: None,
        quality: None,
        algorithm: "x".into(),
        client_version: "x".into(),
    };
    probe
        .validate()
        .err()
        .unwrap_or_default()
        .into_iter()
        .filter(|e| e.field == "patient_id")
        .collect()
}

/// Checks an upload as the server will: JSON shape first (the field named), then the rules.
pub fn upload_errors(json: &str) -> Vec<FieldError> {
    match serde_json::from_str::<EvaluationUpload>(json) {
        Ok(u) => u.validate().err().unwrap_or_default(),
        Err(e) => vec![FieldError::new("body", e.to_string())],
    }
}

/// A button pressed during a recording, kept beside the raw log (which holds only samples) so
/// that a resumed evaluation comes back with its modes and neutral pose: after `at_sample`
/// samples, `button` (a [`Pair`] name, or `neutral` for "Set neutral") was pressed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Press {
    /// The samples taken before the press ([`Recorder::samples`]).
    pub at_sample: u64,
    /// `flexion_extension`, `pronation_supination`, `radial_ulnar`, `rigidity` or `neutral`.
    pub button: String,
}

/// An evaluation being recorded.
pub struct Recorder {
    start: Start,
    started_unix_ms: i64,
    session: EvaluationSession,
    decoder: Decoder,
    events: Vec<Event>,
    mounting: Mounting,
    last_gyro_dps: [Option<Vector3<f64>>; 2],
    calibration: Option<CalibrationExchange>,
}

/// What the page does next for the calibration, and how far it is.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CalibrationStep {
    /// `send` (write `byte` now), `wait` (poll again at `until_s`), `finished` or `failed`.
    pub action: &'static str,
    /// The byte to write, for `send`.
    pub byte: Option<u8>,
    /// When to poll again, for `wait` (seconds since the start, as given to `push`).
    pub until_s: Option<f64>,
    /// Why it failed, for `failed`.
    pub message: Option<String>,
    /// Phase, attempts, time left.
    pub progress: CalibrationProgress,
}

impl Recorder {
    /// Starts recording at `started_unix_ms`; refuses a setup the server would refuse.
    pub fn new(start: Start, started_unix_ms: i64) -> Result<Recorder, String> {
        if let Some(e) = patient_id_errors(&start.patient_id).first() {
            return Err(format!("Patient ID {}", e.message));
        }
        let mut setup =
            EvaluationSetup::new(start.patient_id.clone(), start.limb, start.sensor_position);
        if let Some(t) = start.targets {
            setup.targets = Targets::from(t);
        }
        let session = EvaluationSession::new(setup, started_unix_ms).map_err(|e| e.to_string())?;
        Ok(Recorder {
            mounting: Mounting::new(start.limb, start.sensor_position),
            start,
            started_unix_ms,
            session,
            decoder: Decoder::new(),
            events: Vec::new(),
            last_gyro_dps: [None; 2],
            calibration: None,
        })
    }

    /// Rebuilds an interrupted evaluation from the raw log kept so far: every record's sample
    /// goes through a new session, so maxima and warnings come back as they were (the
    /// measurement buttons come back live). Returns the recorder and the records replayed.
    pub fn resume(
        start: Start,
        started_unix_ms: i64,
        raw_log: &[u8],
    ) -> Result<(Recorder, usize), String> {
        Recorder::resume_with_presses(start, started_unix_ms, raw_log, &[])
    }

    /// [`Recorder::resume`], pressing `presses` again where they were pressed, so the buttons'
    /// modes and the neutral pose come back too. A press after the last record kept (the raw
    /// log reaches the outbox a little later than the press) is applied at the end.
    pub fn resume_with_presses(
        start: Start,
        started_unix_ms: i64,
        raw_log: &[u8],
        presses: &[Press],
    ) -> Result<(Recorder, usize), String> {
        let mut rec = Recorder::new(start, started_unix_ms)?;
        let mut presses = presses.iter().peekable();
        let mut press_due = |rec: &mut Recorder| {
            while let Some(p) = presses.next_if(|p| p.at_sample <= rec.samples()) {
                rec.press(&p.button);
            }
        };
        let limits = ParseLimits {
            max_bytes: raw_log.len().max(ParseLimits::DEFAULT.max_bytes),
            ..ParseLimits::DEFAULT
        };
        let mut reader = RawLogReader::new(raw_log, &limits).map_err(|e| e.to_string())?;
        let (mut n, mut marks_done) = (0, 0);
        while let Some(record) = reader.next() {
            let record = record.map_err(|e| format!("raw log record {}: {e}", n + 1))?;
            // The marks (the mounting calibration) where they stand, as a native replay does.
            for mark in &reader.marks()[marks_done..] {
                rec.session.apply_mark(mark);
            }
            marks_done = reader.marks().len();
            press_due(&mut rec);
            rec.note_gyro(record.sample.imu, record.sample.gyro_dps);
            rec.session.push(&record.sample);
            n += 1;
        }
        for mark in &reader.marks()[marks_done..] {
            rec.session.apply_mark(mark);
        }
        press_due(&mut rec);
        for p in presses {
            rec.press(&p.button);
        }
        Ok((rec, n))
    }

    /// Samples taken so far (both IMUs), the clock of [`Press::at_sample`].
    pub fn samples(&self) -> u64 {
        let s = self.session.stats();
        s.hand_samples + s.arm_samples
    }

    /// Presses `button` again while resuming; one that did nothing then (an unknown name, a
    /// neutral without an orientation yet) does nothing now.
    fn press(&mut self, button: &str) {
        if button == "neutral" {
            let _ = self.set_neutral();
        } else if let Ok(pair) = parse_pair(button) {
            self.toggle(pair);
        }
    }

    /// Feeds bytes received at `t_s` (seconds since the start); returns the frames decoded.
    pub fn push(&mut self, bytes: &[u8], t_s: f64) -> usize {
        let mut events = std::mem::take(&mut self.events);
        events.clear();
        self.decoder.push(bytes, t_s, &mut events);
        let mut frames = 0;
        for event in &events {
            match event {
                Event::Sample(s) => {
                    frames += 1;
                    self.note_gyro(s.imu, s.gyro_dps);
                }
                Event::Ack(ack) => {
                    if let Some(cal) = &mut self.calibration {
                        cal.on_ack(*ack, t_s);
                    }
                }
            }
            self.session.push_event(event);
        }
        self.events = events;
        frames
    }

    fn note_gyro(&mut self, imu: ImuId, gyro_dps: Vector3<f64>) {
        let in_segment = match &self.session.setup().mounting_calibration {
            Some(c) => c.vector_to_segment(imu, &gyro_dps),
            None => self.mounting.vector_to_segment(imu, &gyro_dps),
        };
        self.last_gyro_dps[imu.index()] = Some(in_segment);
    }

    /// The segments of two sensor orientations on the mounts in use.
    fn segments(&self, hand: &UnitQuaternion<f64>, arm: &UnitQuaternion<f64>) -> Segments {
        match &self.session.setup().mounting_calibration {
            Some(c) => c.segments(hand, arm),
            None => self.mounting.segments(hand, arm),
        }
    }

    /// Starts the guided mounting calibration ("Calibrate mounting") at `t_s` (seconds since
    /// the start, the clock of [`Recorder::push`]); its progress and outcome are in
    /// [`View::mounting`]. It is marked in the raw log, so a resume and a native replay run it
    /// too.
    pub fn start_mounting_calibration(&mut self, t_s: f64) -> Result<(), String> {
        self.session
            .start_mounting_calibration(t_s)
            .map_err(|_| "Connect the glove first: the calibration needs its samples.".to_owned())
    }

    /// Stops the guided mounting calibration; the mounts stay as they were.
    pub fn cancel_mounting_calibration(&mut self) {
        self.session.cancel_mounting_calibration();
    }

    /// Starts the magnetometer calibration (`cal` with the thesis's retries, then the hand and
    /// the arm phases); drive it with [`Recorder::calibration_step`].
    pub fn start_calibration(&mut self) {
        self.calibration = Some(CalibrationExchange::new(CalibrationConfig::THESIS));
    }

    /// Stops the calibration.
    pub fn cancel_calibration(&mut self, t_s: f64) {
        if let Some(cal) = &mut self.calibration {
            cal.cancel(t_s);
        }
    }

    /// The calibration's next step at `t_s`, or `None` when none was started.
    pub fn calibration_step(&mut self, t_s: f64) -> Option<CalibrationStep> {
        let cal = self.calibration.as_mut()?;
        let action = cal.poll(t_s);
        let progress = cal.progress(t_s);
        let mut step = CalibrationStep {
            action: "wait",
            byte: None,
            until_s: None,
            message: None,
            progress,
        };
        match action {
            CalibrationAction::SendByte(b) => {
                step.action = "send";
                step.byte = Some(b);
            }
            CalibrationAction::Wait { until_s } => step.until_s = Some(until_s),
            CalibrationAction::Finished => step.action = "finished",
            CalibrationAction::Failed(reason) => {
                step.action = "failed";
                step.message = Some(reason.to_string());
            }
        }
        Some(step)
    }

    /// A new connection: the bytes that follow do not continue the ones before.
    pub fn reset_decoder(&mut self) {
        self.decoder.reset();
    }

    /// Presses a measurement button; returns its new mode.
    pub fn toggle(&mut self, pair: Pair) -> PairMode {
        self.session.toggle(pair)
    }

    /// Takes the current pose as neutral.
    pub fn set_neutral(&mut self) -> Result<(), String> {
        self.session
            .set_neutral()
            .map(|_| ())
            .map_err(|e| e.to_string())
    }

    /// New targets (the preferences changed).
    pub fn set_targets(&mut self, targets: MovementTargets) -> Result<(), String> {
        self.session
            .set_targets(Targets::from(targets))
            .map_err(|e| e.to_string())
    }

    /// What the page shows now.
    pub fn view(&self) -> View {
        let stats = self.session.stats();
        let segments = (stats.hand_samples > 0 && stats.arm_samples > 0).then(|| {
            let s = self.segments(
                &self.session.orientation(ImuId::Hand),
                &self.session.orientation(ImuId::Arm),
            );
            [quat(&s.arm), quat(&s.hand)]
        });
        let flexion_rate_dps = match self.last_gyro_dps {
            [Some(h), Some(a)] => Some(h.x - a.x),
            _ => None,
        };
        View {
            live: self.session.live(),
            maxima: self.session.maxima(),
            targets: self.session.setup().targets.into(),
            warnings: self
                .session
                .warnings()
                .into_iter()
                .map(|warning| ShownWarning {
                    message: warning_text(&warning),
                    warning,
                })
                .collect(),
            stats,
            decoder: self.decoder.stats(),
            segments,
            flexion_rate_dps,
            raw_log_bytes: self.session.raw_log().len(),
            mounting: self.session.mounting_procedure().map(mounting_view),
            quality: Shown::of(&Quality::from(self.session.quality())),
            glove_check: self.session.glove_check(),
        }
    }

    /// The raw log written so far.
    pub fn raw_log(&self) -> &[u8] {
        self.session.raw_log()
    }

    /// The upload as the session stands (the finish dialog edits it before it is sent).
    pub fn draft(&self, uuid: &str) -> EvaluationUpload {
        let done = self.session.finish(Methodology::Active, uuid);
        let r = done.record;
        let quality = Some(done.quality.into());
        let method = self.session.setup().method.name();
        let filter = self.session.setup().filter.name();
        EvaluationUpload {
            uuid: uuid.to_owned(),
            patient_id: r.patient_id,
            date_time: LogDateTime::from_unix_s(self.started_unix_ms.div_euclid(1000))
                .map(|d| d.to_rfc3339())
                .unwrap_or_default(),
            max_flexion: round2(r.max_flexion),
            max_extension: round2(r.max_extension),
            max_pronation: round2(r.max_pronation),
            max_supination: round2(r.max_supination),
            max_radial_deviation: round2(r.max_radial_deviation),
            max_ulnar_deviation: round2(r.max_ulnar_deviation),
            max_rigidity_improvement: round2(r.max_rigidity_improvement),
            limb: self.start.limb,
            sensor_position: self.start.sensor_position,
            methodology: r.methodology,
            notes: None,
            dbs: None,
            quality,
            algorithm: format!("{filter}/{method}"),
            client_version: CLIENT_VERSION.to_owned(),
        }
    }
}

/// Two decimals: what the dialog shows is what is sent.
fn round2(x: f64) -> f64 {
    (x * 100.0).round() / 100.0
}

fn quat(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

#[cfg(test)]
mod tests {
    use super::*;
    use bioglove_sim::{Scenario, SimConfig, simulate};

    fn start() -> Start {
        Start {
            patient_id: "P-0042".into(),
            limb: Limb::Right,
            sensor_position: Placement::Top,
            targets: None,
        }
    }

    fn recorded(scenario: &str) -> (Recorder, bioglove_sim::Simulation) {
        let sim = simulate(&Scenario::by_name(scenario).unwrap(), &SimConfig::ideal(3)).unwrap();
        let mut rec = Recorder::new(start(), 1_765_000_000_000).unwrap();
        for n in &sim.notifications {
            rec.push(&n.bytes, n.receive_t_s);
        }
        (rec, sim)
    }

    #[test]
    fn maxima_follow_the_simulators_truth() {
        let (rec, sim) = recorded("flexion_palm_down");
        let truth = sim
            .truth
            .iter()
            .map(|r| r.flexion_extension_deg)
            .fold(0.0_f64, f64::max);
        let view = rec.view();
        assert!(truth > 70.0);
        assert!(
            (view.maxima.flexion_deg - truth).abs() < 4.0,
            "page {} vs truth {truth}",
            view.maxima.flexion_deg
        );
        assert!(view.segments.is_some());
        assert_eq!(view.raw_log_bytes, rec.raw_log().len());
        assert_eq!(
            view.decoder.frames,
            view.stats.hand_samples + view.stats.arm_samples
        );
    }

    #[test]
    fn notifications_handed_over_in_bursts_give_the_same_maxima() {
        // A busy page (or Bluetooth's connection events) takes several notifications at once:
        // their receive times bunch up, by up to 250 ms here. Thumb up, flexion turns about the
        // vertical, where only the magnetometer (slowly) corrects a wrong gyro step.
        let sim = simulate(
            &Scenario::by_name("flexion_thumb_up").unwrap(),
            &SimConfig::ideal(3),
        )
        .unwrap();
        let truth = sim
            .truth
            .iter()
            .map(|r| r.flexion_extension_deg)
            .fold(0.0_f64, f64::max);
        for burst_s in [0.05, 0.1, 0.25] {
            let mut rec = Recorder::new(start(), 1_765_000_000_000).unwrap();
            for n in &sim.notifications {
                rec.push(&n.bytes, (n.receive_t_s / burst_s).ceil() * burst_s);
            }
            let shown = rec.view().maxima.flexion_deg;
            assert!(
                (shown - truth).abs() < 4.0,
                "bursts of {burst_s} s: page {shown} vs truth {truth}"
            );
        }
        // A page that stalls for 0.8 s (longer than a step is ever integrated) in the middle of
        // the first flexion, then takes all it was sent meanwhile, 0.1 ms apart; the first
        // flexion's maximum, just after.
        let first_peak = sim
            .truth
            .iter()
            .find(|r| r.flexion_extension_deg > truth - 0.5)
            .unwrap()
            .t_s;
        let stall = (first_peak - 1.2)..(first_peak - 0.4);
        let mut rec = Recorder::new(start(), 1_765_000_000_000).unwrap();
        let mut held = 0;
        for n in sim
            .notifications
            .iter()
            .filter(|n| n.receive_t_s < first_peak + 0.3)
        {
            if stall.contains(&n.receive_t_s) {
                held += 1;
                rec.push(&n.bytes, stall.end + 1e-4 * f64::from(held));
            } else {
                rec.push(&n.bytes, n.receive_t_s);
            }
        }
        assert!(held > 30, "{held} notifications held");
        let shown = rec.view().maxima.flexion_deg;
        assert!(
            (shown - truth).abs() < 4.0,
            "a stall: page {shown} vs truth {truth}"
        );
    }

    /// Receive times of `sim`'s notifications as a busy page takes them: it looks every 4–8 ms,
    /// and now and then (a chance of `stall_chance` per look) stalls for an exponentially
    /// distributed while (mean 150 ms, at most `max_stall_s`), then takes what arrived meanwhile.
    fn stalled_receive_times(
        sim: &bioglove_sim::Simulation,
        seed: u64,
        stall_chance: f64,
        max_stall_s: f64,
    ) -> Vec<f64> {
        let mut rng = bioglove_sim::rng::SimRng::new(seed);
        let mut look = 0.0;
        sim.notifications
            .iter()
            .map(|n| {
                while look < n.receive_t_s {
                    look += 0.004 + 0.004 * rng.uniform();
                    if rng.chance(stall_chance) {
                        look += (-0.15 * (1.0 - rng.uniform()).ln()).min(max_stall_s);
                    }
                }
                // Date.now() in the page: milliseconds.
                (look * 1000.0_f64).round() / 1000.0
            })
            .collect()
    }

    #[test]
    fn randomly_stalled_deliveries_give_the_same_maxima() {
        // A stall about every second, up to 0.45 s (the longest a step is integrated is 0.5 s).
        // Timing from the intervals (as before the sample clock, or even within half a period)
        // read up to 44° off the truth in such stalls; one period per frame keeps every maximum
        // within 2° of the same recording delivered on time.
        let mut worst: f64 = 0.0;
        for name in ["flexion_thumb_up", "flexion_palm_down", "ulnar_palm_down"] {
            let sim = simulate(&Scenario::by_name(name).unwrap(), &SimConfig::ideal(3)).unwrap();
            let maxima = |times: &[f64]| {
                let mut rec = Recorder::new(start(), 1_765_000_000_000).unwrap();
                for (n, &t) in sim.notifications.iter().zip(times) {
                    rec.push(&n.bytes, t);
                }
                let m = rec.view().maxima;
                [m.flexion_deg, m.extension_deg, m.ulnar_deg, m.radial_deg]
            };
            let on_time: Vec<f64> = sim.notifications.iter().map(|n| n.receive_t_s).collect();
            let reference = maxima(&on_time);
            for seed in 0..8 {
                let stalled = maxima(&stalled_receive_times(&sim, seed, 0.005, 0.45));
                for (a, b) in stalled.iter().zip(&reference) {
                    assert!(
                        (a - b).abs() < 2.0,
                        "{name}, seed {seed}: {stalled:?} vs on time {reference:?}"
                    );
                    worst = worst.max((a - b).abs());
                }
            }
        }
        assert!(
            worst > 0.0,
            "the stalls changed nothing: they are not exercised"
        );
    }

    #[test]
    fn a_resumed_recording_has_the_same_maxima_and_records() {
        let (rec, _) = recorded("flexion_palm_down");
        let (back, n) = Recorder::resume(start(), 1_765_000_000_000, rec.raw_log()).unwrap();
        let (a, b) = (rec.view(), back.view());
        assert_eq!(n as u64, a.stats.hand_samples + a.stats.arm_samples);
        assert_eq!(a.stats.pairs, b.stats.pairs);
        assert!((a.maxima.flexion_deg - b.maxima.flexion_deg).abs() < 0.5);
        assert!((a.maxima.extension_deg - b.maxima.extension_deg).abs() < 0.5);
    }

    #[test]
    fn a_resumed_recording_has_its_buttons_and_neutral_pose_back() {
        let sim = simulate(
            &Scenario::by_name("flexion_palm_down").unwrap(),
            &SimConfig::ideal(3),
        )
        .unwrap();
        let mut rec = Recorder::new(start(), 1_765_000_000_000).unwrap();
        let mut presses = Vec::new();
        let half = sim.notifications.len() / 2;
        for (i, n) in sim.notifications.iter().enumerate() {
            rec.push(&n.bytes, n.receive_t_s);
            if i == half {
                // Flexed: a neutral here moves every later angle.
                rec.set_neutral().unwrap();
                presses.push(Press {
                    at_sample: rec.samples(),
                    button: "neutral".into(),
                });
                rec.toggle(Pair::FlexionExtension);
                presses.push(Press {
                    at_sample: rec.samples(),
                    button: "flexion_extension".into(),
                });
            }
        }
        // One press the kept log had not reached yet.
        rec.toggle(Pair::RadialUlnar);
        presses.push(Press {
            at_sample: rec.samples() + 10,
            button: "radial_ulnar".into(),
        });
        let (back, _) =
            Recorder::resume_with_presses(start(), 1_765_000_000_000, rec.raw_log(), &presses)
                .unwrap();
        let (a, b) = (rec.view(), back.view());
        assert_eq!(b.live.flexion_extension.mode, PairMode::Maximum);
        assert_eq!(b.live.radial_ulnar.mode, PairMode::Maximum);
        assert_eq!(b.live.pronation_supination.mode, PairMode::Live);
        // The largest difference of the three angles, degrees.
        let apart = |x: &View, y: &View| {
            let (p, q) = (x.live.angles.unwrap(), y.live.angles.unwrap());
            [
                p.flexion_extension_deg - q.flexion_extension_deg,
                p.radial_ulnar_deg - q.radial_ulnar_deg,
                p.pronation_supination_deg - q.pronation_supination_deg,
            ]
            .into_iter()
            .fold(0.0_f64, |m, d| m.max(d.abs()))
        };
        assert!(
            apart(&a, &b) < 0.5,
            "{:?} {:?}",
            a.live.angles,
            b.live.angles
        );
        assert!((a.maxima.flexion_deg - b.maxima.flexion_deg).abs() < 0.5);
        // Without the presses the pose reads differently: the neutral is what restores it.
        let (plain, _) = Recorder::resume(start(), 1_765_000_000_000, rec.raw_log()).unwrap();
        assert!(apart(&a, &plain.view()) > 5.0);
        assert_eq!(plain.view().live.flexion_extension.mode, PairMode::Live);
    }

    /// The procedure started 4 s in, then flexion 60° and extension 50°, 15° misalignment.
    fn calibration_recording(seed: u64) -> (Recorder, bioglove_sim::Simulation, SimConfig) {
        let config = SimConfig {
            misalignment_deg: bioglove_sim::kinematics::random_misalignment(seed, 15.0),
            sensor: bioglove_sim::SensorModel::IDEAL,
            ..SimConfig::ideal(seed)
        };
        let sim = simulate(&Scenario::mounting_calibration_then_flexion(4.0), &config).unwrap();
        let mut rec = Recorder::new(start(), 1_765_000_000_000).unwrap();
        assert!(
            rec.start_mounting_calibration(0.0).is_err(),
            "no sample yet"
        );
        let mut started = false;
        for n in &sim.notifications {
            rec.push(&n.bytes, n.receive_t_s);
            if !started && n.receive_t_s >= 4.0 {
                rec.start_mounting_calibration(n.receive_t_s).unwrap();
                started = true;
            }
        }
        (rec, sim, config)
    }

    #[test]
    fn the_guided_mounting_calibration_finds_15_degrees_and_resumes_the_same() {
        let (rec, sim, config) = calibration_recording(7);
        let view = rec.view();
        let mounting = view.mounting.clone().expect("the procedure ran");
        let MountingProcedure::Succeeded {
            calibration,
            hand_from_nominal_deg,
            arm_from_nominal_deg,
        } = mounting.procedure
        else {
            panic!("{mounting:?}");
        };
        for imu in ImuId::BOTH {
            let truth = bioglove_core::wrist::nominal_mount(imu, Placement::Top)
                * bioglove_sim::kinematics::misalignment(config.misalignment_deg[imu.index()]);
            let off = calibration.mount(imu).angle_to(&truth).to_degrees();
            assert!(off < 5.0, "{imu:?}: {off}°");
        }
        let outcome = mounting.outcome.unwrap();
        assert!(
            outcome.contains(&format!("{hand_from_nominal_deg:.1}°"))
                && outcome.contains(&format!("{arm_from_nominal_deg:.1}°")),
            "{outcome}"
        );
        let truth = sim.truth.iter().fold((0.0_f64, 0.0_f64), |(f, e), r| {
            (
                f.max(r.flexion_extension_deg),
                e.max(-r.flexion_extension_deg),
            )
        });
        assert!(
            (view.maxima.flexion_deg - truth.0).abs() < 4.0,
            "{:?}",
            view.maxima
        );
        assert!(
            (view.maxima.extension_deg - truth.1).abs() < 4.0,
            "{:?}",
            view.maxima
        );
        let draft = rec.draft("0b6f2d4e-3c1a-4f5e-9a7b-1c2d3e4f5a6b");
        assert!(draft.quality.unwrap().mounting_calibrated);
        assert_eq!(draft.validate(), Ok(()));
        let json = serde_json::to_value(&view).unwrap();
        assert_eq!(json["mounting"]["state"], "succeeded");

        // A reload: the raw log's mark runs the procedure again, to the same mounts and maxima.
        let (back, _) = Recorder::resume(start(), 1_765_000_000_000, rec.raw_log()).unwrap();
        let b = back.view();
        let Some(MountingProcedure::Succeeded {
            calibration: again, ..
        }) = b.mounting.map(|m| m.procedure)
        else {
            panic!("not resumed");
        };
        for imu in ImuId::BOTH {
            assert!(
                again
                    .mount(imu)
                    .angle_to(&calibration.mount(imu))
                    .to_degrees()
                    < 0.1
            );
        }
        assert!((b.maxima.flexion_deg - view.maxima.flexion_deg).abs() < 0.5);
        assert!((b.maxima.extension_deg - view.maxima.extension_deg).abs() < 0.5);
        assert!(back.draft("x").quality.unwrap().mounting_calibrated);
    }

    #[test]
    fn the_procedure_shows_its_steps_and_a_cancel_changes_nothing() {
        let sim = simulate(
            &Scenario::mounting_calibration_then_flexion(4.0),
            &SimConfig::ideal(3),
        )
        .unwrap();
        let mut rec = Recorder::new(start(), 1_765_000_000_000).unwrap();
        let mut plain = Recorder::new(start(), 1_765_000_000_000).unwrap();
        let mut instructions = Vec::new();
        for n in &sim.notifications {
            rec.push(&n.bytes, n.receive_t_s);
            plain.push(&n.bytes, n.receive_t_s);
            if instructions.is_empty() && n.receive_t_s >= 4.0 {
                rec.start_mounting_calibration(n.receive_t_s).unwrap();
            }
            if let Some(MountingView {
                instruction: Some(i),
                ..
            }) = rec.view().mounting
            {
                if instructions.last() != Some(&i) {
                    instructions.push(i);
                }
                if i.starts_with("Move the hand") {
                    rec.cancel_mounting_calibration();
                }
            }
        }
        assert_eq!(
            instructions,
            [
                "Forearm thumb up, wrist straight, keep still",
                "Bend the wrist up and down a few times, forearm still",
                "Move the hand side to side a few times, wrist straight",
            ]
        );
        let m = rec.view().mounting.unwrap();
        assert_eq!(m.procedure, MountingProcedure::Cancelled);
        assert!(m.outcome.unwrap().contains("nothing was changed"));
        assert_eq!(rec.view().maxima, plain.view().maxima);
        assert!(!rec.draft("x").quality.unwrap().mounting_calibrated);
    }

    #[test]
    fn too_little_motion_fails_with_its_reason_and_changes_nothing() {
        // The glove lies still: nothing to find an axis in.
        let sim = simulate(&Scenario::by_name("rest").unwrap(), &SimConfig::ideal(3)).unwrap();
        assert!(sim.notifications.last().unwrap().receive_t_s > 20.0);
        let mut rec = Recorder::new(start(), 1_765_000_000_000).unwrap();
        let mut plain = Recorder::new(start(), 1_765_000_000_000).unwrap();
        let mut started = false;
        for n in &sim.notifications {
            rec.push(&n.bytes, n.receive_t_s);
            plain.push(&n.bytes, n.receive_t_s);
            if !started && n.receive_t_s >= 2.0 {
                rec.start_mounting_calibration(n.receive_t_s).unwrap();
                started = true;
            }
        }
        let m = rec.view().mounting.unwrap();
        assert!(
            matches!(m.procedure, MountingProcedure::Failed { .. }),
            "{m:?}"
        );
        let outcome = m.outcome.unwrap();
        assert!(
            outcome.contains("too little motion in the flexion/extension step"),
            "{outcome}"
        );
        assert!(outcome.contains("Nothing was changed"));
        assert_eq!(rec.view().maxima, plain.view().maxima);
        assert_eq!(rec.view().live.angles, plain.view().live.angles);
        assert!(!rec.draft("x").quality.unwrap().mounting_calibrated);
    }

    #[test]
    fn a_damaged_log_is_refused_on_resume() {
        let err = Recorder::resume(start(), 1_765_000_000_000, b"not a raw log\n").err();
        assert!(err.is_some());
    }

    #[test]
    fn the_draft_passes_the_servers_rules_and_edits_are_checked() {
        let (rec, _) = recorded("flexion_palm_down");
        let draft = rec.draft("0b6f2d4e-3c1a-4f5e-9a7b-1c2d3e4f5a6b");
        assert_eq!(draft.validate(), Ok(()));
        let filter = bioglove_core::fusion::FilterConfig::default();
        assert_eq!(draft.algorithm, format!("{}/default", filter.name()));
        assert_eq!(draft.date_time, "2025-12-06T05:46:40Z");
        let mut json: serde_json::Value = serde_json::to_value(&draft).unwrap();
        assert!(upload_errors(&json.to_string()).is_empty());
        json["max_flexion"] = serde_json::json!(200.0);
        json["patient_id"] = serde_json::json!("bad/name");
        let fields: Vec<String> = upload_errors(&json.to_string())
            .into_iter()
            .map(|e| e.field)
            .collect();
        assert_eq!(fields, ["patient_id", "max_flexion"]);
        json["max_flexion"] = serde_json::Value::Null;
        assert_eq!(upload_errors(&json.to_string())[0].field, "body");
    }

    #[test]
    fn the_draft_carries_the_sessions_quality_marks() {
        let sim_config = |drop_probability| {
            let mut c = SimConfig::ideal(5);
            c.timing.drop_probability = drop_probability;
            c
        };
        let scenario = Scenario::by_name("flexion_palm_down").unwrap();
        let mut marks = Vec::new();
        for drop in [0.0, 0.05] {
            let sim = simulate(&scenario, &sim_config(drop)).unwrap();
            let mut rec = Recorder::new(start(), 1_765_000_000_000).unwrap();
            for n in &sim.notifications {
                rec.push(&n.bytes, n.receive_t_s);
            }
            let draft = rec.draft("0b6f2d4e-3c1a-4f5e-9a7b-1c2d3e4f5a6b");
            assert_eq!(draft.validate(), Ok(()));
            let q = draft.quality.expect("the draft carries the marks");
            // What the core computed, unchanged.
            let core = rec.session.quality();
            assert_eq!(q, bioglove_wire::Quality::from(core));
            // No guided mounting calibration was run, and the marks say so.
            assert!(!q.mounting_calibrated);
            assert!(q.angle_uncertainty_deg >= 5.0, "{q:?}");
            let json = serde_json::to_value(&draft).unwrap();
            assert_eq!(json["quality"]["mounting_calibrated"], false);
            assert!(upload_errors(&json.to_string()).is_empty());
            // The unconfirmed share is sent, as the core computed it (this client records it).
            assert_eq!(
                q.relative_heading_unconfirmed_share,
                Some(core.relative_heading_unconfirmed_share)
            );
            assert_eq!(
                json["quality"]["relative_heading_unconfirmed_share"].as_f64(),
                Some(core.relative_heading_unconfirmed_share)
            );
            // So are the accelerometer share and the glove check.
            assert_eq!(
                json["quality"]["accelerometer_offset_share"].as_f64(),
                Some(core.accelerometer_offset_share)
            );
            assert_eq!(
                json["quality"]["glove_checked"].as_bool(),
                Some(core.glove_checked)
            );
            // The page shows those marks, in the detail page's words, before the upload.
            let shown = rec.view().quality;
            assert_eq!(shown, Shown::of(&q));
            let line = |label: &str| {
                let l = shown.lines.iter().find(|l| l.label == label);
                l.map(|l| l.value.clone()).unwrap()
            };
            assert_eq!(line("Mounting calibration"), "not done");
            assert_eq!(
                line("Frames lost"),
                format!(
                    "{} ({})",
                    q.frames_dropped,
                    bioglove_wire::marks::percent(q.frames_dropped_share)
                )
            );
            marks.push(q);
        }
        assert_eq!(marks[0].frames_dropped, 0);
        assert!(marks[1].frames_dropped > 0, "{:?}", marks[1]);
        assert!(marks[1].frames_dropped_share > 0.01 && marks[1].frames_dropped_share < 0.1);
    }

    #[test]
    fn a_bad_patient_id_does_not_start() {
        assert!(patient_id_errors("P-0042").is_empty());
        assert!(!patient_id_errors(" P-0042").is_empty());
        let bad = Start {
            patient_id: "a/b".into(),
            ..start()
        };
        assert!(Recorder::new(bad, 0).is_err());
    }

    #[test]
    fn buttons_toggle_and_names_parse() {
        let (mut rec, _) = recorded("flexion_palm_down");
        let pair = parse_pair("flexion_extension").unwrap();
        assert_eq!(rec.toggle(pair), PairMode::Maximum);
        assert_eq!(rec.toggle(pair), PairMode::Live);
        assert_eq!(rec.view().maxima.flexion_deg, 0.0, "a new measurement");
        assert!(parse_pair("wrist").is_err());
        rec.set_neutral().unwrap();
    }

    #[test]
    fn calibration_runs_against_the_virtual_glove() {
        let mut glove = crate::virtual_glove::virtual_glove("rest", 4, "right", "top").unwrap();
        let mut rec = Recorder::new(start(), 0).unwrap();
        rec.start_calibration();
        let (mut out, mut truth) = (Vec::new(), Vec::new());
        let mut t = 0.0;
        let mut sent = Vec::new();
        let mut phases = Vec::new();
        while t < 90.0 {
            out.clear();
            glove.advance(t, &mut out, &mut truth);
            for n in &out {
                rec.push(&n.bytes, n.receive_t_s);
            }
            let step = rec.calibration_step(t).unwrap();
            if phases.last() != Some(&step.progress.phase) {
                phases.push(step.progress.phase);
            }
            match step.action {
                "send" => {
                    let b = step.byte.unwrap();
                    glove.write(t, &[b]);
                    sent.push(b);
                    continue;
                }
                "finished" => break,
                "failed" => panic!("{:?}", step.message),
                _ => t = (t + 0.02).min(step.until_s.unwrap().max(t + 0.001)),
            }
        }
        assert!(sent.starts_with(b"cal"), "{sent:?}");
        use bioglove_core::calibration::CalibrationPhase as P;
        assert_eq!(phases, [P::Requesting, P::Hand, P::Arm, P::Finished]);
        assert!(t > 30.0, "two phases of about 19 s: {t}");
    }

    #[test]
    fn warnings_have_words() {
        let w = Warning::FramesDropped { total: 3 };
        assert!(warning_text(&w).contains("3"));
        let json = serde_json::to_value(ShownWarning {
            message: warning_text(&w),
            warning: w,
        })
        .unwrap();
        assert_eq!(json["warning"], "frames_dropped");
        let w = Warning::AccelerometerOffset {
            imu: ImuId::Arm,
            strength_off_pct: -12,
        };
        let text = warning_text(&w);
        assert!(text.contains("forearm") && text.contains("12%"), "{text}");
        assert!(text.contains("switch it on again"), "{text}");
        let json = serde_json::to_value(w).unwrap();
        assert_eq!(json["warning"], "accelerometer_offset");
        assert_eq!(json["strength_off_pct"], -12);
    }
}
