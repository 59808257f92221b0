//! The virtual glove: samples both IMUs on the glove's loop, writes the wire stream, delivers it
//! in BLE-sized notifications, and answers `cal` like the real firmware.
//!
//! Timing model:
//! - the loop runs at `rate_hz` with Gaussian jitter per period; each loop reads both IMUs at
//!   the same instant (the ~1 ms between the two I²C reads is ignored) and sends the hand
//!   frame, then the arm frame;
//! - a frame may be dropped whole (`drop_probability`, the RN4871's buffer overflowing) or lose
//!   a few bytes including a `;` (`corrupt_probability`), which the decoder must reject;
//! - bytes leave the Arduino over the UART at `uart_baud` (10 bits per byte) and wait in the BLE
//!   module until the next connection event, every `ble_interval_s`; each event sends up to
//!   `max_notifications_per_event` notifications of up to `notification_len` bytes, received
//!   `ble_latency_s` later (a fixed 0.2 ms apart within one event);
//! - `cal` (received between loops) starts the magnetometer calibration: `ACK1` at once, `ACK2`
//!   after `cal_phase_s` (the hand IMU's new hard-iron bias is in use from then on), `ACK3` after
//!   another `cal_phase_s` (the arm's). The firmware's calibration routine blocks its loop, so
//!   no frames are sent in between.

use std::collections::VecDeque;

use bioglove_core::protocol::{Ack, FramePrecision, encode_ack, encode_frame_with};
use bioglove_core::{DeviceProfile, ImuId, Limb, Placement};
use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::kinematics::{Body, BodyGeometry, EarthField, MagneticDipole, MagneticDisturbance};
use crate::rng::SimRng;
use crate::scenario::{Motion, RigidityExpectation, Scenario};
use crate::sensor::{
    Drift, ImuErrors, Reading, Residue, SensorModel, ideal_reading, measure, rests_z_down,
};

/// The glove's timing and link behaviour.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// Loop rate, Hz (one hand and one arm frame per loop).
    pub rate_hz: f64,
    /// Standard deviation of each loop period, seconds (cut at ±3σ).
    pub jitter_s: f64,
    /// Probability that a frame is lost whole.
    pub drop_probability: f64,
    /// Probability that a frame loses a few bytes (and must be rejected by the decoder).
    pub corrupt_probability: f64,
    /// UART speed from the Arduino to the BLE module, bit/s.
    pub uart_baud: f64,
    /// BLE connection interval, seconds.
    pub ble_interval_s: f64,
    /// Largest notification payload, bytes.
    pub notification_len: usize,
    /// Notifications per connection event at most.
    pub max_notifications_per_event: usize,
    /// Delay from a connection event to the receive time stamp, seconds.
    pub ble_latency_s: f64,
}

impl Timing {
    /// The glove as the thesis describes it: ≈22 Hz, some jitter, a few lost frames, 115 200
    /// bit/s, 20-byte notifications on a 15 ms connection interval.
    pub const GLOVE: Timing = Timing {
        rate_hz: 22.0,
        jitter_s: 0.002,
        drop_probability: 0.005,
        corrupt_probability: 0.002,
        uart_baud: 115_200.0,
        ble_interval_s: 0.015,
        notification_len: 20,
        max_notifications_per_event: 6,
        ble_latency_s: 0.002,
    };

    /// Exactly 22 Hz, nothing lost.
    pub const IDEAL: Timing = Timing {
        jitter_s: 0.0,
        drop_probability: 0.0,
        corrupt_probability: 0.0,
        ..Timing::GLOVE
    };
}

impl Default for Timing {
    fn default() -> Self {
        Timing::GLOVE
    }
}

/// Everything a simulation needs besides the scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimConfig {
    /// Seed of every random draw (sensor errors, noise, timing, losses, random motion).
    pub seed: u64,
    /// Which limb wears the glove.
    pub limb: Limb,
    /// Where the hand IMU sits.
    pub placement: Placement,
    /// Mounting misalignment of each IMU on its segment (hand, arm), as a rotation vector in
    /// degrees in the IMU's frame.
    pub misalignment_deg: [[f64; 3]; 2],
    /// Lever arms.
    pub geometry: BodyGeometry,
    /// Local geomagnetic field.
    pub field: EarthField,
    /// Disturbances in addition to the scenario's own.
    pub disturbances: Vec<MagneticDisturbance>,
    /// Whether to keep the scenario's own disturbances.
    pub scenario_disturbances: bool,
    /// Magnetised objects fixed in the room (both IMUs feel them, each by its position).
    #[serde(default)]
    pub dipoles: Vec<MagneticDipole>,
    /// Sensor errors and noise.
    pub sensor: SensorModel,
    /// Residues of the glove's calibrations taken away from both IMUs (for attributing the
    /// error; none on a real glove).
    #[serde(default)]
    pub removed_residues: Vec<Residue>,
    /// Loop and link timing.
    pub timing: Timing,
    /// Full scales, units and magnetometer axes.
    pub profile: DeviceProfile,
    /// Decimals written on the wire.
    pub precision: FramePrecision,
    /// Whether the glove's EEPROM already holds a good hard-iron bias at the start (otherwise
    /// it holds zero until `cal`).
    pub mag_calibrated: bool,
    /// Duration of each magnetometer calibration phase, seconds (19 s on the glove).
    pub cal_phase_s: f64,
    /// Keep running after the scenario ends, holding its last pose (for live streaming).
    pub continue_after_end: bool,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            seed: 0,
            limb: Limb::Right,
            placement: Placement::Top,
            misalignment_deg: [[0.0; 3]; 2],
            geometry: BodyGeometry::ADULT,
            field: EarthField::DEFAULT,
            disturbances: Vec::new(),
            scenario_disturbances: true,
            dipoles: Vec::new(),
            sensor: SensorModel::MPU9250,
            removed_residues: Vec::new(),
            timing: Timing::GLOVE,
            profile: DeviceProfile::GLOVE,
            precision: FramePrecision::DEFAULT,
            mag_calibrated: true,
            cal_phase_s: 19.0,
            continue_after_end: false,
        }
    }
}

impl SimConfig {
    /// A perfect sensor on an exact 22 Hz loop with nothing lost: only quantisation and the
    /// wire's rounding separate the stream from the truth.
    pub fn ideal(seed: u64) -> Self {
        SimConfig {
            seed,
            sensor: SensorModel::IDEAL,
            timing: Timing::IDEAL,
            ..SimConfig::default()
        }
    }

    fn validate(&self) -> Result<(), SimError> {
        let t = &self.timing;
        let bad = |what: &str| Err(SimError::InvalidConfig(what.to_owned()));
        if !(t.rate_hz.is_finite() && t.rate_hz > 0.0 && t.rate_hz <= 1000.0) {
            return bad("rate_hz must be in (0, 1000]");
        }
        if !(t.jitter_s.is_finite() && t.jitter_s >= 0.0 && 3.0 * t.jitter_s < 0.5 / t.rate_hz) {
            return bad("jitter_s must be ≥ 0 and 3σ below half a period");
        }
        for p in [t.drop_probability, t.corrupt_probability] {
            if !(0.0..=1.0).contains(&p) {
                return bad("probabilities must be in [0, 1]");
            }
        }
        if !(t.uart_baud.is_finite() && t.uart_baud >= 1200.0) {
            return bad("uart_baud must be at least 1200");
        }
        if !(t.ble_interval_s.is_finite() && t.ble_interval_s > 0.0 && t.ble_interval_s <= 1.0) {
            return bad("ble_interval_s must be in (0, 1]");
        }
        if t.notification_len == 0 || t.max_notifications_per_event == 0 {
            return bad("notification_len and max_notifications_per_event must be positive");
        }
        if !(t.ble_latency_s.is_finite() && t.ble_latency_s >= 0.0) {
            return bad("ble_latency_s must be ≥ 0");
        }
        if !(self.cal_phase_s.is_finite() && self.cal_phase_s >= 0.0) {
            return bad("cal_phase_s must be ≥ 0");
        }
        if self
            .misalignment_deg
            .iter()
            .flatten()
            .any(|x| !x.is_finite())
        {
            return bad("misalignment_deg must be finite");
        }
        let m = &self.sensor;
        let sensor_values = [
            m.gyro_noise_density_dps_per_rt_hz,
            m.accel_noise_density_g_per_rt_hz,
            m.mag_noise_mg,
            m.noise_bandwidth_hz,
            m.gyro_power_on_bias_dps,
            m.accel_power_on_bias_g[0],
            m.accel_power_on_bias_g[1],
            m.accel_power_on_bias_g[2],
            m.gyro_bias_walk_dps_per_rt_s,
            m.scale_tolerance,
            m.cross_axis_tolerance,
            m.mag_scale_tolerance,
            m.hard_iron_mg,
            m.mag_calibration_residue_mg,
            m.rest_tilt_deg,
            m.gyro_temp_coeff_dps_per_c,
            m.accel_temp_coeff_g_per_c,
            m.warmup_c,
            m.warmup_tau_s,
            m.power_on_lead_s,
        ];
        if sensor_values.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
            return bad("sensor model values must be finite and ≥ 0");
        }
        let g = &self.geometry;
        let body_values = [
            g.forearm_length_m,
            g.arm_sensor_m,
            g.hand_sensor_m,
            g.sensor_height_m,
            self.field.total_mg,
            self.field.inclination_deg,
        ];
        if body_values.iter().any(|x| !x.is_finite()) {
            return bad("geometry and field must be finite");
        }
        let d_ok = |d: &MagneticDisturbance| {
            [d.start_s, d.ramp_s, d.hold_s, d.peak_mg]
                .iter()
                .chain(d.direction_earth.iter())
                .all(|x| x.is_finite())
        };
        if !self.disturbances.iter().all(d_ok) {
            return bad("disturbances must be finite");
        }
        let dipole_ok = |d: &MagneticDipole| {
            d.position_m
                .iter()
                .chain(d.moment_direction.iter())
                .chain([d.axial_mg_at_10cm].iter())
                .all(|x| x.is_finite())
        };
        if !self.dipoles.iter().all(dipole_ok) {
            return bad("dipoles must be finite");
        }
        Ok(())
    }
}

/// Errors from building a simulation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// A configuration value is out of range.
    #[error("invalid simulation configuration: {0}")]
    InvalidConfig(String),
    /// The scenario cannot be run.
    #[error("invalid scenario: {0}")]
    InvalidScenario(String),
}

/// One BLE notification (or serial read): bytes and their receive time on the client's clock.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Notification {
    /// Receive time, seconds since the start of the scenario.
    pub receive_t_s: f64,
    /// Payload.
    pub bytes: Vec<u8>,
}

/// Ground truth for one loop of the glove.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthRow {
    /// Sampling instant of both IMUs, seconds since the start of the scenario.
    pub t_s: f64,
    /// Receive time of the hand frame (the notification holding its `#`); `None` when the frame
    /// was lost, corrupted or not sent (calibration).
    pub hand_receive_t_s: Option<f64>,
    /// Receive time of the arm frame, as for the hand.
    pub arm_receive_t_s: Option<f64>,
    /// Hand IMU orientation, sensor → earth (NWU).
    pub q_hand_sensor: UnitQuaternion<f64>,
    /// Forearm IMU orientation, sensor → earth.
    pub q_arm_sensor: UnitQuaternion<f64>,
    /// Hand segment orientation, segment → earth.
    pub q_hand_segment: UnitQuaternion<f64>,
    /// Forearm segment orientation, segment → earth.
    pub q_arm_segment: UnitQuaternion<f64>,
    /// Forearm heading, degrees from north toward west.
    pub heading_deg: f64,
    /// Forearm elevation, degrees.
    pub elevation_deg: f64,
    /// Flexion (+) / extension (−), degrees.
    pub flexion_extension_deg: f64,
    /// Ulnar (+) / radial (−) deviation, degrees.
    pub radial_ulnar_deg: f64,
    /// Pronation (+) / supination (−), degrees.
    pub pronation_supination_deg: f64,
    /// Rate of change of flexion, °/s (+ while flexing). For the hand IMU on top, with no
    /// deviation, hand gyro x − arm gyro x = −this rate (flexion is a negative turn about x).
    pub flexion_rate_dps: f64,
    /// True when nothing moves (a static hold).
    pub static_hold: bool,
    /// True while the glove runs its magnetometer calibration (no frames).
    pub calibrating: bool,
    /// What a perfect sensor would read (hand, arm), in wire units and axes.
    pub ideal: [Reading; 2],
}

impl TruthRow {
    /// Receive time of the frame of `imu`, if it arrived.
    pub fn receive_t_s(&self, imu: ImuId) -> Option<f64> {
        match imu {
            ImuId::Hand => self.hand_receive_t_s,
            ImuId::Arm => self.arm_receive_t_s,
        }
    }

    /// True sensor orientation of `imu`.
    pub fn q_sensor(&self, imu: ImuId) -> UnitQuaternion<f64> {
        match imu {
            ImuId::Hand => self.q_hand_sensor,
            ImuId::Arm => self.q_arm_sensor,
        }
    }
}

/// The header of [`truth_csv`].
pub const TRUTH_CSV_HEADER: &str = "t_s,hand_receive_t_s,arm_receive_t_s,static_hold,calibrating,\
q_hand_sensor_w,q_hand_sensor_x,q_hand_sensor_y,q_hand_sensor_z,\
q_arm_sensor_w,q_arm_sensor_x,q_arm_sensor_y,q_arm_sensor_z,\
q_hand_segment_w,q_hand_segment_x,q_hand_segment_y,q_hand_segment_z,\
q_arm_segment_w,q_arm_segment_x,q_arm_segment_y,q_arm_segment_z,\
heading_deg,elevation_deg,flexion_extension_deg,radial_ulnar_deg,pronation_supination_deg,flexion_rate_dps";

/// The ground truth as CSV (header [`TRUTH_CSV_HEADER`], one line per loop; a lost frame's
/// receive time is empty; booleans are 0/1).
pub fn truth_csv(rows: &[TruthRow]) -> String {
    use core::fmt::Write as _;
    let mut s = String::with_capacity(rows.len() * 300 + 600);
    s.push_str(TRUTH_CSV_HEADER);
    s.push('\n');
    let opt = |v: Option<f64>| v.map(|x| format!("{x:.6}")).unwrap_or_default();
    for r in rows {
        let _ = write!(
            s,
            "{:.6},{},{},{},{}",
            r.t_s,
            opt(r.hand_receive_t_s),
            opt(r.arm_receive_t_s),
            u8::from(r.static_hold),
            u8::from(r.calibrating)
        );
        for q in [
            r.q_hand_sensor,
            r.q_arm_sensor,
            r.q_hand_segment,
            r.q_arm_segment,
        ] {
            let _ = write!(s, ",{:.9},{:.9},{:.9},{:.9}", q.w, q.i, q.j, q.k);
        }
        let _ = writeln!(
            s,
            ",{:.6},{:.6},{:.6},{:.6},{:.6},{:.6}",
            r.heading_deg,
            r.elevation_deg,
            r.flexion_extension_deg,
            r.radial_ulnar_deg,
            r.pronation_supination_deg,
            r.flexion_rate_dps
        );
    }
    s
}

/// A finished simulation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Simulation {
    /// Name of the scenario.
    pub scenario: String,
    /// The stream as received, notification by notification.
    pub notifications: Vec<Notification>,
    /// Ground truth, one row per loop.
    pub truth: Vec<TruthRow>,
    /// Expected rigidity figures, for passive-flexion scenarios.
    pub rigidity: Option<RigidityExpectation>,
    /// The errors drawn for each IMU (hand, arm) at power-on.
    pub sensor_errors: [ImuErrors; 2],
    /// Seed of the run.
    pub seed: u64,
    /// Limb of the run.
    pub limb: Limb,
    /// Hand IMU placement of the run.
    pub placement: Placement,
}

impl Simulation {
    /// The whole stream as one byte string (what a serial port or a file holds).
    pub fn byte_stream(&self) -> Vec<u8> {
        self.notifications
            .iter()
            .flat_map(|n| n.bytes.iter().copied())
            .collect()
    }

    /// The ground truth as CSV.
    pub fn truth_csv(&self) -> String {
        truth_csv(&self.truth)
    }

    /// The stream as a BioGlove raw log (format of [`bioglove_core::rawlog`]): every frame the
    /// real decoder accepts, with its receive time, and metadata naming the limb, the placement,
    /// the source (`sim`), the scenario and the seed. Frames are re-encoded in the encoder's
    /// default precision.
    pub fn raw_log(&self) -> Vec<u8> {
        use bioglove_core::protocol::{Decoder, Event};
        use bioglove_core::rawlog::{RawLogHeader, RawLogRecord, RawLogWriter, keys};
        let mut header = RawLogHeader::new();
        let limb = match self.limb {
            Limb::Left => "left",
            Limb::Right => "right",
        };
        let placement = match self.placement {
            Placement::Top => "top",
            Placement::Palm => "palm",
        };
        let seed = self.seed.to_string();
        // Scenario names are ours (a-z, 0-9, _) and short; a custom name that breaks the
        // metadata rules is left out rather than failing the whole log.
        for (k, v) in [
            (keys::LIMB, limb),
            (keys::PLACEMENT, placement),
            (keys::SOURCE, "sim"),
            ("scenario", self.scenario.as_str()),
            ("seed", seed.as_str()),
        ] {
            let _ = header.insert(k, v);
        }
        let mut out = Vec::new();
        let mut writer = RawLogWriter::new(&header, &mut out);
        let mut decoder = Decoder::new();
        let mut events = Vec::new();
        for n in &self.notifications {
            events.clear();
            decoder.push(&n.bytes, n.receive_t_s, &mut events);
            for e in &events {
                if let Event::Sample(sample) = e {
                    // Receive times never go back and decoded values are finite: a record the
                    // writer refuses cannot occur, and would only be left out.
                    let _ = writer.record(
                        &RawLogRecord {
                            sample: *sample,
                            angles_deg: None,
                        },
                        &mut out,
                    );
                }
            }
        }
        out
    }
}

/// Runs `scenario` from start to end and collects everything the glove sent.
pub fn simulate(scenario: &Scenario, config: &SimConfig) -> Result<Simulation, SimError> {
    let mut config = config.clone();
    config.continue_after_end = false;
    let mut glove = VirtualGlove::new(scenario, &config)?;
    let mut notifications = Vec::new();
    let mut truth = Vec::new();
    glove.advance(scenario.duration_s, &mut notifications, &mut truth);
    glove.finish(&mut notifications, &mut truth);
    Ok(Simulation {
        scenario: scenario.name.clone(),
        notifications,
        truth,
        rigidity: scenario.rigidity,
        sensor_errors: glove.errors,
        seed: config.seed,
        limb: config.limb,
        placement: config.placement,
    })
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum CalState {
    Idle,
    /// Calibrating one IMU until the given time.
    Phase(ImuId, f64),
}

/// A glove running a scenario step by step, for live streaming and for tests that talk to it.
#[derive(Debug, Clone)]
pub struct VirtualGlove {
    config: SimConfig,
    motion: Motion,
    duration_s: f64,
    body: Body,
    errors: [ImuErrors; 2],
    noise_rng: [SimRng; 2],
    timing_rng: SimRng,
    link_rng: SimRng,
    cal_rng: SimRng,
    gyro_walk_dps: [Vector3<f64>; 2],
    last_tick_s: f64,
    next_tick_s: f64,
    next_event_s: f64,
    ticking_stopped: bool,
    /// Bytes waiting in the BLE module, with the time each arrived over the UART.
    uart: VecDeque<(f64, u8)>,
    uart_free_s: f64,
    bytes_queued: u64,
    bytes_delivered: u64,
    /// Frames in flight: (sequence number of their last byte, row id, IMU).
    in_flight: VecDeque<(u64, u64, ImuId)>,
    /// Rows not yet released, with how many of their frames are in flight.
    rows: VecDeque<(TruthRow, u8)>,
    first_row_id: u64,
    /// Client bytes not yet read by the loop.
    commands: VecDeque<(f64, u8)>,
    cal_matched: usize,
    cal: CalState,
}

/// Size of the Arduino's serial receive buffer, bytes.
pub const SERIAL_BUFFER_LEN: usize = 64;

/// Step of the central difference for the truth's flexion rate, seconds.
const RATE_STEP_S: f64 = 1e-3;

impl VirtualGlove {
    /// A glove powered on at time 0 (its at-rest calibration already done) about to run
    /// `scenario`.
    pub fn new(scenario: &Scenario, config: &SimConfig) -> Result<Self, SimError> {
        config.validate()?;
        if !(scenario.duration_s.is_finite() && scenario.duration_s >= 0.0) {
            return Err(SimError::InvalidScenario(format!(
                "duration {} s is not a finite, non-negative number",
                scenario.duration_s
            )));
        }
        let seed = config.seed;
        let mut body = Body::new(
            config.limb,
            config.placement,
            config.misalignment_deg,
            config.geometry,
            config.field,
        );
        if config.scenario_disturbances {
            body.disturbances
                .extend(scenario.disturbances.iter().copied());
        }
        body.disturbances
            .extend(config.disturbances.iter().copied());
        body.dipoles.clone_from(&config.dipoles);
        let errors = [ImuId::Hand, ImuId::Arm].map(|imu| {
            let mut rng = SimRng::stream(seed, &format!("errors-{imu:?}"));
            ImuErrors::draw(
                &config.sensor,
                rests_z_down(imu == ImuId::Hand, config.placement),
                config.mag_calibrated,
                &mut rng,
            )
            .without(&config.removed_residues)
        });
        Ok(VirtualGlove {
            motion: scenario.motion.resolve(seed),
            duration_s: scenario.duration_s,
            body,
            errors,
            noise_rng: [
                SimRng::stream(seed, "noise-hand"),
                SimRng::stream(seed, "noise-arm"),
            ],
            timing_rng: SimRng::stream(seed, "timing"),
            link_rng: SimRng::stream(seed, "link"),
            cal_rng: SimRng::stream(seed, "cal"),
            gyro_walk_dps: [Vector3::zeros(); 2],
            last_tick_s: 0.0,
            next_tick_s: 0.0,
            next_event_s: config.timing.ble_interval_s,
            ticking_stopped: false,
            uart: VecDeque::new(),
            uart_free_s: 0.0,
            bytes_queued: 0,
            bytes_delivered: 0,
            in_flight: VecDeque::new(),
            rows: VecDeque::new(),
            first_row_id: 0,
            commands: VecDeque::new(),
            cal_matched: 0,
            cal: CalState::Idle,
            config: config.clone(),
        })
    }

    /// The scenario's duration, seconds.
    pub fn duration_s(&self) -> f64 {
        self.duration_s
    }

    /// True while the magnetometer calibration runs.
    pub fn is_calibrating(&self) -> bool {
        self.cal != CalState::Idle
    }

    /// The errors drawn for each IMU (hand, arm); the hard-iron bias in use changes after `cal`.
    pub fn sensor_errors(&self) -> &[ImuErrors; 2] {
        &self.errors
    }

    /// The client writes `bytes` to the glove (its RX characteristic or serial port) at `t_s`.
    /// The loop reads them at its next iteration.
    ///
    /// Like the Arduino's serial receive buffer, at most [`SERIAL_BUFFER_LEN`] unread bytes are
    /// kept (more are lost); during the calibration nothing is read, so a `cal` written then is
    /// read, and starts another round, when the calibration ends.
    pub fn write(&mut self, t_s: f64, bytes: &[u8]) {
        for &b in bytes {
            if self.commands.len() < SERIAL_BUFFER_LEN {
                self.commands.push_back((t_s, b));
            }
        }
    }

    /// Runs the glove up to `until_t_s`, appending the notifications received by then and the
    /// truth rows whose frames have all been received (or lost).
    ///
    /// A non-finite `until_t_s` runs to the end of the scenario (never past it, even with
    /// [`SimConfig::continue_after_end`]).
    pub fn advance(
        &mut self,
        until_t_s: f64,
        out: &mut Vec<Notification>,
        truth: &mut Vec<TruthRow>,
    ) {
        let until_t_s = if until_t_s.is_finite() {
            until_t_s
        } else {
            self.duration_s
        };
        loop {
            let tick_due = self.ticking() && self.next_tick_s <= until_t_s;
            let event_due = self.next_event_s <= until_t_s;
            if !tick_due && !event_due {
                break;
            }
            if tick_due && (!event_due || self.next_tick_s <= self.next_event_s) {
                self.tick();
            } else {
                self.ble_event(out);
            }
            self.release_rows(truth);
        }
    }

    /// Stops the loop and delivers everything still buffered.
    pub fn finish(&mut self, out: &mut Vec<Notification>, truth: &mut Vec<TruthRow>) {
        self.ticking_stopped = true;
        while !self.uart.is_empty() {
            self.ble_event(out);
        }
        self.release_rows(truth);
        // Nothing is in flight any more; release whatever is left.
        while let Some((row, _)) = self.rows.pop_front() {
            truth.push(row);
        }
    }

    fn ticking(&self) -> bool {
        !self.ticking_stopped
            && (self.config.continue_after_end || self.next_tick_s <= self.duration_s + 1e-9)
    }

    fn push_uart(&mut self, t_s: f64, bytes: &[u8]) {
        let byte_s = 10.0 / self.config.timing.uart_baud;
        let mut t = self.uart_free_s.max(t_s);
        for &b in bytes {
            t += byte_s;
            self.uart.push_back((t, b));
        }
        self.uart_free_s = t;
        self.bytes_queued += bytes.len() as u64;
    }

    fn send_ack(&mut self, t_s: f64, ack: Ack) {
        let mut buf = Vec::new();
        encode_ack(ack, &mut buf);
        self.push_uart(t_s, &buf);
    }

    fn read_commands(&mut self, t_s: f64) -> bool {
        if self.cal != CalState::Idle {
            // The calibration routine blocks the loop: bytes wait in the serial buffer.
            return false;
        }
        const CAL: &[u8] = bioglove_core::protocol::CAL_COMMAND;
        while let Some(&(when, byte)) = self.commands.front() {
            if when > t_s {
                break;
            }
            self.commands.pop_front();
            if byte == CAL[self.cal_matched] {
                self.cal_matched += 1;
                if self.cal_matched == CAL.len() {
                    self.cal_matched = 0;
                    return true;
                }
            } else {
                self.cal_matched = usize::from(byte == CAL[0]);
            }
        }
        false
    }

    fn tick(&mut self) {
        let t = self.next_tick_s;
        let dt = (t - self.last_tick_s).max(0.0);
        self.last_tick_s = t;
        let walk_sigma = self.config.sensor.gyro_bias_walk_dps_per_rt_s * dt.sqrt();
        for i in 0..2 {
            let rng = &mut self.noise_rng[i];
            self.gyro_walk_dps[i] += Vector3::from_fn(|_, _| rng.normal() * walk_sigma);
        }

        // Calibration: a new `cal`, or the end of a phase.
        if self.read_commands(t) {
            self.send_ack(t, Ack::Ack1);
            self.cal = CalState::Phase(ImuId::Hand, t + self.config.cal_phase_s);
        }
        if let CalState::Phase(imu, until) = self.cal
            && t >= until
        {
            let errors = &mut self.errors[imu.index()];
            errors.recalibrate_mag(&self.config.sensor, &mut self.cal_rng);
            *errors = errors.without(&self.config.removed_residues);
            match imu {
                ImuId::Hand => {
                    self.send_ack(t, Ack::Ack2);
                    self.cal = CalState::Phase(ImuId::Arm, t + self.config.cal_phase_s);
                }
                ImuId::Arm => {
                    self.send_ack(t, Ack::Ack3);
                    self.cal = CalState::Idle;
                }
            }
        }
        let calibrating = self.cal != CalState::Idle;

        // Truth.
        let motion = &self.motion;
        let pose_at = |s: f64| motion.pose(s);
        let pose = pose_at(t);
        let truth = self.body.truth_at(&pose_at, t);
        let [q_hand_segment, q_arm_segment] = self.body.segments(&pose);
        let profile = self.config.profile;
        let ideal =
            truth.map(|s| ideal_reading(&profile, s.rate_dps, s.specific_force_g, s.field_mg));
        let flexion_rate_dps = (self.motion.flexion_deg.value(t + RATE_STEP_S)
            - self.motion.flexion_deg.value(t - RATE_STEP_S))
            / (2.0 * RATE_STEP_S);
        let row = TruthRow {
            t_s: t,
            hand_receive_t_s: None,
            arm_receive_t_s: None,
            q_hand_sensor: truth[0].q,
            q_arm_sensor: truth[1].q,
            q_hand_segment,
            q_arm_segment,
            heading_deg: pose.heading_deg,
            elevation_deg: pose.elevation_deg,
            flexion_extension_deg: pose.flexion_deg,
            radial_ulnar_deg: pose.deviation_deg,
            pronation_supination_deg: pose.pronation_deg,
            flexion_rate_dps,
            static_hold: self.motion.is_static(t),
            calibrating,
            ideal,
        };
        let row_id = self.first_row_id + self.rows.len() as u64;
        let mut in_flight = 0u8;

        if !calibrating {
            for imu in ImuId::BOTH {
                let i = imu.index();
                let s = &truth[i];
                let reading = measure(
                    &self.errors[i],
                    &self.config.sensor,
                    &profile,
                    s.rate_dps,
                    s.specific_force_g,
                    s.field_mg,
                    &Drift {
                        gyro_walk_dps: self.gyro_walk_dps[i],
                        temperature_rise_c: self.config.sensor.temperature_rise_c(t),
                    },
                    &mut self.noise_rng[i],
                );
                let mut frame = Vec::with_capacity(96);
                encode_frame_with(
                    self.config.precision,
                    imu,
                    reading.accel_g,
                    reading.gyro_dps,
                    reading.mag_mg,
                    &mut frame,
                );
                let timing = self.config.timing;
                if self.link_rng.chance(timing.drop_probability) {
                    continue;
                }
                if self.link_rng.chance(timing.corrupt_probability) {
                    corrupt(&mut frame, &mut self.link_rng);
                    self.push_uart(t, &frame);
                    continue;
                }
                self.push_uart(t, &frame);
                self.in_flight.push_back((self.bytes_queued, row_id, imu));
                in_flight += 1;
            }
        }
        self.rows.push_back((row, in_flight));

        let timing = self.config.timing;
        let jitter = if timing.jitter_s > 0.0 {
            self.timing_rng.normal_clipped(timing.jitter_s, 3.0)
        } else {
            0.0
        };
        self.next_tick_s = t + 1.0 / timing.rate_hz + jitter;
    }

    fn ble_event(&mut self, out: &mut Vec<Notification>) {
        let t = self.next_event_s;
        let timing = self.config.timing;
        self.next_event_s += timing.ble_interval_s;
        for k in 0..timing.max_notifications_per_event {
            let mut bytes = Vec::with_capacity(timing.notification_len);
            while bytes.len() < timing.notification_len {
                match self.uart.front() {
                    Some(&(avail, b)) if avail <= t => {
                        bytes.push(b);
                        self.uart.pop_front();
                    }
                    _ => break,
                }
            }
            if bytes.is_empty() {
                break;
            }
            let receive_t_s = t + timing.ble_latency_s + 2e-4 * k as f64;
            self.bytes_delivered += bytes.len() as u64;
            while let Some(&(end, row_id, imu)) = self.in_flight.front() {
                if end > self.bytes_delivered {
                    break;
                }
                self.in_flight.pop_front();
                if let Some((row, pending)) =
                    self.rows.get_mut((row_id - self.first_row_id) as usize)
                {
                    match imu {
                        ImuId::Hand => row.hand_receive_t_s = Some(receive_t_s),
                        ImuId::Arm => row.arm_receive_t_s = Some(receive_t_s),
                    }
                    *pending = pending.saturating_sub(1);
                }
            }
            out.push(Notification { receive_t_s, bytes });
        }
    }

    fn release_rows(&mut self, truth: &mut Vec<TruthRow>) {
        while let Some((_, 0)) = self.rows.front() {
            if let Some((row, _)) = self.rows.pop_front() {
                truth.push(row);
                self.first_row_id += 1;
            }
        }
    }
}

/// Removes a short run of bytes that includes a `;` (never the start character or the `#`),
/// the way a lost piece of a BLE packet would, so that the frame has fewer than 9 fields.
fn corrupt(frame: &mut Vec<u8>, rng: &mut SimRng) {
    let semis: Vec<usize> = frame
        .iter()
        .enumerate()
        .filter(|(_, b)| **b == b';')
        .map(|(i, _)| i)
        .collect();
    if semis.is_empty() {
        return;
    }
    let at = semis[(rng.uniform() * semis.len() as f64) as usize % semis.len()];
    let len = 1 + (rng.uniform() * 4.0) as usize;
    let start = at.saturating_sub(len / 2).max(1);
    let end = (start + len).min(frame.len() - 1).max(at + 1);
    frame.drain(start..end);
}
