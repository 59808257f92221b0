//! An evaluation session: from the glove's samples to the finished evaluation record and its raw
//! log (thesis §3.5.3 and §3.5.6, SPEC §4–§6).
//!
//! What it does, per received sample (in receive order, [`EvaluationSession::push`]):
//! 1. writes the frame to the raw log ([`crate::rawlog`], version 1, with the receive time and the
//!    orientation computed for it);
//! 2. feeds it to that IMU's orientation filter ([`crate::fusion::ImuTracker`]);
//! 3. when an arm frame completes a loop that began with a hand frame (the glove sends the hand
//!    first, then the arm), computes the wrist angles of that pair with both methods (the selected
//!    one drives the display and the maxima, the other is there for comparison), and the rigidity
//!    sample (hand and arm x rates in segment axes);
//! 4. updates the live values and, for every measurement that is live, its running maxima.
//!
//! **Measurement toggles.** Each antagonist pair and the rigidity have a button that cycles
//! [`PairMode::Live`] → [`PairMode::Maximum`] → back to `Live` with its maxima cleared (a new
//! measurement). Every pair starts live. In `Maximum` mode the pair shows its maxima and stops
//! accumulating, so what the clinician reads is what is saved.
//!
//! **Maxima** are reported as non-negative degrees: `max_flexion` is the largest positive
//! flexion/extension angle seen (0 if none), `max_extension` the largest magnitude of a negative
//! one, and likewise for the other pairs. The rigidity maximum is the best window's improvement.
//!
//! **Mounting calibration.** [`EvaluationSession::start_mounting_calibration`] runs the guided
//! procedure ([`GuidedMounting`]) on the pairs that follow, timed from the press on the samples'
//! receive-time clock and marked in the raw log, so that a replay runs it too
//! ([`EvaluationSession::apply_mark`]). When its time is up, a good estimate replaces the mounts
//! and starts a new measurement of every maximum (the ones measured with the old mounts are not
//! comparable; a captured neutral is cleared too); a failed one changes nothing.
//!
//! **Percent of target** is `value / target × 100` ([`Targets`], defaults from SPEC §4).
//!
//! **Frame losses.** A hand frame followed by another hand frame (or arm by arm) means a frame of
//! the other IMU was lost: the pair is not formed, the loss is counted and a warning is raised for
//! a few seconds. A calibration answer restarts the alternation (the glove pauses its loop). A
//! hand frame and the next arm frame more than [`MAX_PAIR_GAP_S`] apart are not paired either.
//!
//! ```
//! use bioglove_core::session::{EvaluationSession, EvaluationSetup, Methodology, Pair, PairMode};
//! use bioglove_core::{ImuId, ImuSample, Limb, Placement};
//! use nalgebra::Vector3;
//!
//! let setup = EvaluationSetup::new("P-0042", Limb::Right, Placement::Top);
//! let mut session = EvaluationSession::new(setup, 1_700_000_000_000).unwrap();
//! // Both IMUs lying flat and still, one loop after another.
//! for k in 0..10 {
//!     for imu in ImuId::BOTH {
//!         session.push(&ImuSample {
//!             imu,
//!             t_s: k as f64 * 0.045,
//!             accel_g: Vector3::new(0.0, 0.0, 1.0),
//!             gyro_dps: Vector3::zeros(),
//!             mag_mg: Vector3::new(0.0, 220.0, 420.0), // north and down, in the AK8963's axes
//!         });
//!     }
//! }
//! assert_eq!(session.stats().pairs, 10);
//! let flexion = session.live().angles.unwrap().flexion_extension_deg;
//! assert!(flexion.abs() < 1e-6);
//! assert_eq!(session.toggle(Pair::FlexionExtension), PairMode::Maximum);
//! let done = session.finish(Methodology::Active, "client-uuid-1");
//! assert_eq!(done.raw_log_file_name, "P-0042 14112023 221320");
//! assert!(done.raw_log.starts_with(b"bioglove-rawlog 1\n"));
//! ```

use std::fmt;

use nalgebra::{UnitQuaternion, Vector3};

use crate::euler::tait_bryan_zyx;
use crate::fusion::{FilterConfig, ImuTracker, StrapdownSplit};
use crate::profile::{DeviceProfile, Limb, Placement, UnknownName};
use crate::protocol::{Ack, Event};
use crate::rawlog::{
    self, ExportError, FileNameError, LogDateTime, MetaError, ParseLimits, RawLogError,
    RawLogHeader, RawLogMark, RawLogReader, RawLogRecord, RawLogWriter, RollPitchYaw, marks,
};
use crate::rigidity::RigidityMeter;
use crate::sample::{ImuId, ImuSample};
use crate::wrist::{
    AnatomicalEstimator, AnatomicalOutput, AngleMethod, CalibrationPhase, FieldPair, ForearmFilter,
    GuidedMounting, GuidedProgress, HeadingSource, Mounting, MountingCalibration, MountingError,
    NeutralHeading, NeutralReference, RelativeHeadingGuard, Segments, ThesisOutput, WristAngles,
    WristError, nominal_mount, thesis_angles,
};

mod glove_check;
mod quality;
mod record;
mod setup;
mod view;

pub use glove_check::{CheckPose, CompassCorrected, GloveCheck, PoseSeen};
use quality::QualityCounts;
pub use quality::QualityMarks;

pub use record::{EvaluationRecord, FinishedEvaluation, Methodology};
pub use setup::{EvaluationSetup, Movement, Targets};
pub use view::{
    GRAVITY_WARNING_G, LiveView, Maxima, Pair, PairMode, PairView, RigidityView, SessionStats,
    SideView, Warning,
};

/// How long (seconds of receive time) a frame loss keeps its warning raised.
pub const DROP_WARNING_S: f64 = 3.0;

/// The longest receive-time gap between a hand frame and the arm frame that pairs with it,
/// seconds. Within one glove loop they arrive milliseconds apart; after a dropout the held hand
/// frame is stale (the wrist may have moved anywhere meanwhile), and pairing it with the next arm
/// frame could put a false angle into the maxima.
pub const MAX_PAIR_GAP_S: f64 = crate::fusion::MAX_DT_S;

/// Raw-log metadata key for the angle method.
pub const META_ANGLE_METHOD: &str = "angle_method";
/// Raw-log metadata key for the orientation filter.
pub const META_FILTER: &str = "filter";

/// Why a session operation failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SessionError {
    /// The patient ID cannot name the raw log file.
    #[error("invalid patient ID: {0}")]
    InvalidPatientId(FileNameError),
    /// The patient ID cannot be stored in the raw log's metadata.
    #[error("invalid patient ID: {0}")]
    PatientIdMetadata(MetaError),
    /// The start time is outside years 0–9999.
    #[error("start time is out of range")]
    InvalidStartTime,
    /// A target is not a positive finite angle.
    #[error("the {0:?} target must be a finite angle in (0, 360] degrees")]
    InvalidTarget(Movement),
    /// A filter gain is negative, NaN or infinite.
    #[error("filter gains must be finite and non-negative")]
    InvalidFilterGain,
    /// The device profile's full scales are not positive finite numbers, or its fallback step
    /// is not in (0, [`crate::fusion::MAX_DT_S`]] seconds.
    #[error("invalid device profile")]
    InvalidProfile,
    /// No hand+arm pair has been computed yet.
    #[error("no orientation of both IMUs yet")]
    NoOrientationYet,
    /// The wrist-angle computation refused the orientations.
    #[error(transparent)]
    Wrist(#[from] WristError),
    /// The raw log could not be read back.
    #[error("raw log unreadable: {0}")]
    RawLog(RawLogError),
    /// The raw log could not be exported.
    #[error("raw log export failed: {0}")]
    Export(ExportError),
}

/// The guided mounting calibration, as the page shows it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(tag = "state", rename_all = "snake_case")]
pub enum MountingProcedure {
    /// Running: where it is (at the latest receive time).
    Running(GuidedProgress),
    /// Done and in use: each IMU's distance from the nominal mount, degrees.
    Succeeded {
        /// The calibration now in use.
        calibration: MountingCalibration,
        /// The hand IMU's mount from the nominal one, degrees.
        hand_from_nominal_deg: f64,
        /// The forearm IMU's mount from the nominal one, degrees.
        arm_from_nominal_deg: f64,
    },
    /// Done but refused; nothing changed.
    Failed {
        /// Why.
        error: MountingError,
        /// The same in words.
        message: String,
    },
    /// Cancelled; nothing changed.
    Cancelled,
}

/// The state of one pair of hand and arm data used for angles.
#[derive(Debug, Clone, Copy)]
struct ImuState {
    orientation: UnitQuaternion<f64>,
    sample: ImuSample,
}

/// An evaluation in progress. See the module documentation.
pub struct EvaluationSession {
    setup: EvaluationSetup,
    mounting: Mounting,
    started_unix_ms: i64,
    started: LogDateTime,
    trackers: [ImuTracker; 2],
    anatomical: AnatomicalEstimator,
    rigidity: RigidityMeter,
    modes: [PairMode; 4],
    maxima: Maxima,
    last_rigidity_percent: Option<f64>,
    pending_hand: Option<ImuState>,
    last_imu: Option<ImuId>,
    last_segments: Option<Segments>,
    last_anatomical: Option<AnatomicalOutput>,
    /// The forearm tracker's re-initialisations seen by the anatomical estimator.
    arm_restarts_seen: u64,
    last_thesis: Option<ThesisOutput>,
    last_t_s: Option<f64>,
    last_drop_t_s: Option<f64>,
    last_mag_rejection_t_s: [Option<f64>; 2],
    log: Vec<u8>,
    log_writer: RawLogWriter,
    stats: SessionStats,
    quality: QualityCounts,
    heading_guard: RelativeHeadingGuard,
    /// The turn about the vertical the guard gave the hand at the latest pair, radians.
    hand_heading_correction_rad: f64,
    /// Per IMU, the receive time at which the current run of rejected fields began.
    rejection_run_start_t_s: [Option<f64>; 2],
    /// The guided mounting calibration while it runs.
    guided_mounting: Option<GuidedMounting>,
    /// Its neutral and palm steps' pairs, for the field's relative-heading bias.
    neutral_heading: NeutralHeading,
    /// The last one's outcome (or progress, while it runs).
    mounting_procedure: Option<MountingProcedure>,
}

impl fmt::Debug for EvaluationSession {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("EvaluationSession")
            .field("setup", &self.setup)
            .field("started_unix_ms", &self.started_unix_ms)
            .field("modes", &self.modes)
            .field("maxima", &self.maxima)
            .field("stats", &self.stats)
            .field("raw_log_bytes", &self.log.len())
            .finish_non_exhaustive()
    }
}

impl EvaluationSession {
    /// Starts an evaluation set up at `started_unix_ms` (Unix time, ms, UTC): checks the setup
    /// (patient ID, start time, targets, filter gains, device profile) and writes the raw log's
    /// header.
    pub fn new(setup: EvaluationSetup, started_unix_ms: i64) -> Result<Self, SessionError> {
        let started = LogDateTime::from_unix_s(started_unix_ms.div_euclid(1000))
            .ok_or(SessionError::InvalidStartTime)?;
        rawlog::thesis_file_name(&setup.patient_id, &started)
            .map_err(SessionError::InvalidPatientId)?;
        setup.targets.validate()?;
        let gains_ok = match setup.filter {
            FilterConfig::Madgwick { beta } => [beta, 0.0, 0.0],
            FilterConfig::Mahony { kp, ki } => [kp, ki, 0.0],
            FilterConfig::Vqf {
                tau_acc,
                tau_mag,
                lag,
                ..
            } => [tau_acc, tau_mag, lag],
        }
        .iter()
        .all(|g| g.is_finite() && *g >= 0.0);
        if !gains_ok {
            return Err(SessionError::InvalidFilterGain);
        }
        let p = &setup.profile;
        let scales_ok = [
            p.accel_full_scale_g,
            p.gyro_full_scale_dps,
            p.mag_full_scale_mg,
        ]
        .iter()
        .all(|x| x.is_finite() && *x > 0.0);
        // A zero or NaN fallback step would freeze the filters whenever frames share a
        // receive time (BLE delivers them in bursts).
        let dt_ok = p.fallback_dt_s > 0.0 && p.fallback_dt_s <= crate::fusion::MAX_DT_S;
        if !(scales_ok && dt_ok) {
            return Err(SessionError::InvalidProfile);
        }

        let mut header = RawLogHeader::new();
        header
            .insert(rawlog::keys::PATIENT_ID, &setup.patient_id)
            .map_err(SessionError::PatientIdMetadata)?;
        // The remaining values are fixed words, always valid.
        let limb = match setup.limb {
            Limb::Left => "left",
            Limb::Right => "right",
        };
        let placement = match setup.placement {
            Placement::Top => "top",
            Placement::Palm => "palm",
        };
        let fixed = [
            (rawlog::keys::STARTED_UTC, started.to_rfc3339()),
            (rawlog::keys::LIMB, limb.to_owned()),
            (rawlog::keys::PLACEMENT, placement.to_owned()),
            (META_ANGLE_METHOD, setup.method.name().to_owned()),
            (META_FILTER, filter_description(&setup.filter)),
        ];
        for (key, value) in &fixed {
            header
                .insert(key, value)
                .map_err(SessionError::PatientIdMetadata)?;
        }
        let mut log = Vec::new();
        let log_writer = RawLogWriter::new(&header, &mut log);

        let tracker = || {
            let mut t = ImuTracker::new(setup.filter, setup.profile);
            t.set_accel_offset_estimation(setup.estimate_accel_offset);
            t.set_mag_residue_estimation(setup.estimate_mag_residue);
            t
        };
        Ok(EvaluationSession {
            mounting: Mounting::new(setup.limb, setup.placement),
            started_unix_ms,
            started,
            trackers: [tracker(), tracker()],
            anatomical: AnatomicalEstimator::new(setup.limb),
            rigidity: RigidityMeter::new(),
            modes: [PairMode::Live; 4],
            maxima: Maxima::default(),
            last_rigidity_percent: None,
            pending_hand: None,
            last_imu: None,
            last_segments: None,
            last_anatomical: None,
            arm_restarts_seen: 0,
            last_thesis: None,
            last_t_s: None,
            last_drop_t_s: None,
            last_mag_rejection_t_s: [None; 2],
            log,
            log_writer,
            stats: SessionStats::default(),
            quality: QualityCounts::default(),
            heading_guard: RelativeHeadingGuard::new(),
            hand_heading_correction_rad: 0.0,
            rejection_run_start_t_s: [None; 2],
            guided_mounting: None,
            neutral_heading: NeutralHeading::new(),
            mounting_procedure: None,
            setup,
        })
    }

    /// The setup.
    pub fn setup(&self) -> &EvaluationSetup {
        &self.setup
    }

    /// Feeds one decoder event: samples as [`EvaluationSession::push`]; a calibration answer
    /// restarts the hand/arm alternation, and `ACK2` and `ACK3` (a new hard-iron bias stored for
    /// the hand's and then the forearm's magnetometer) make that IMU's residue estimate start
    /// over ([`EvaluationSession::magnetometer_calibrated`]).
    pub fn push_event(&mut self, event: &Event) {
        match event {
            Event::Sample(sample) => self.push(sample),
            Event::Ack(ack) => {
                self.stats.acks += 1;
                self.pending_hand = None;
                self.last_imu = None;
                match ack {
                    Ack::Ack1 => {}
                    Ack::Ack2 => self.magnetometer_calibrated(ImuId::Hand),
                    Ack::Ack3 => self.magnetometer_calibrated(ImuId::Arm),
                }
            }
        }
    }

    /// The glove stored a new hard-iron bias for the IMU's magnetometer: the residue the poses
    /// showed of the old one no longer holds ([`crate::fusion::mag_residue`]). Marked in the raw
    /// log, so that a replay does the same.
    pub fn magnetometer_calibrated(&mut self, imu: ImuId) {
        self.trackers[imu.index()].forget_mag_residue();
        let name = match imu {
            ImuId::Hand => marks::MAGNETOMETER_CALIBRATED_HAND,
            ImuId::Arm => marks::MAGNETOMETER_CALIBRATED_ARM,
        };
        if let Some(t_s) = self.last_t_s {
            // Not before the latest record, and a fixed word: the writer takes it.
            let _ = self.log_writer.mark(t_s, name, &mut self.log);
        }
    }

    /// Feeds one sample of either IMU, in receive order.
    pub fn push(&mut self, sample: &ImuSample) {
        let finite = |v: &Vector3<f64>| v.iter().all(|x| x.is_finite());
        if !(sample.t_s.is_finite()
            && finite(&sample.accel_g)
            && finite(&sample.gyro_dps)
            && finite(&sample.mag_mg))
        {
            self.stats.rejected_samples += 1;
            return;
        }
        let mut sample = *sample;
        if let Some(last) = self.last_t_s
            && sample.t_s < last
        {
            // Keep the frame; the log's times must not go back.
            self.stats.clock_went_back += 1;
            sample.t_s = last;
        }
        self.last_t_s = Some(sample.t_s);

        let index = sample.imu.index();
        let rejections_before = self.trackers[index].mag_rejections();
        // The other IMU's field tells a local disturbance (they disagree) from a changed room.
        let peer = self.trackers[1 - index].mag_observation();
        let orientation = self.trackers[index].push_with_peer(&sample, peer);
        let rejected = self.trackers[index].mag_rejections() > rejections_before;
        self.quality.mag_readings += 1;
        if rejected {
            self.last_mag_rejection_t_s[index] = Some(sample.t_s);
            self.quality.mag_rejected += 1;
            let start = *self.rejection_run_start_t_s[index].get_or_insert(sample.t_s);
            self.quality.longest_rejection_s =
                self.quality.longest_rejection_s.max(sample.t_s - start);
        } else {
            self.rejection_run_start_t_s[index] = None;
        }
        let tb = tait_bryan_zyx(&orientation);
        let angles = RollPitchYaw {
            roll_deg: tb.roll_deg,
            pitch_deg: tb.pitch_deg,
            yaw_deg: tb.yaw_deg,
        };
        let record = RawLogRecord {
            sample,
            angles_deg: Some(angles),
        };
        // Finite values and monotonic times were ensured above, and the encoder fits every
        // finite value in a frame, so the writer accepts every record.
        let _ = self.log_writer.record(&record, &mut self.log);

        if self.last_imu == Some(sample.imu) {
            // Hand and arm alternate: the other IMU's frame in between was lost.
            self.stats.dropped_frames += 1;
            self.last_drop_t_s = Some(sample.t_s);
            self.trackers[1 - index].note_lost_frames(1);
        }
        self.last_imu = Some(sample.imu);

        let state = ImuState {
            orientation,
            sample,
        };
        match sample.imu {
            ImuId::Hand => {
                self.stats.hand_samples += 1;
                self.pending_hand = Some(state);
            }
            ImuId::Arm => {
                self.stats.arm_samples += 1;
                match self.pending_hand.take() {
                    Some(hand) if sample.t_s - hand.sample.t_s <= MAX_PAIR_GAP_S => {
                        self.process_pair(&hand, &state);
                    }
                    Some(_) => self.stats.stale_pairs += 1,
                    None => {}
                }
            }
        }
    }

    /// Both segment orientations: through the mounting calibration when there is one.
    fn segments(&self, hand: &UnitQuaternion<f64>, arm: &UnitQuaternion<f64>) -> Segments {
        match &self.setup.mounting_calibration {
            Some(c) => c.segments(hand, arm),
            None => self.mounting.segments(hand, arm),
        }
    }

    /// Which poses of the glove check each IMU has been seen still in (see [`GloveCheck`]).
    pub fn glove_check(&self) -> GloveCheck {
        let corrected = |imu: ImuId| self.mag_residue_mg(imu).is_some();
        GloveCheck::from_seen(
            |pose| {
                (
                    self.seen_still_in(ImuId::Hand, pose),
                    self.seen_still_in(ImuId::Arm, pose),
                )
            },
            CompassCorrected {
                hand: corrected(ImuId::Hand),
                arm: corrected(ImuId::Arm),
                ended: self.trackers.iter().any(ImuTracker::mag_residue_frozen),
            },
        )
    }

    /// Whether an IMU's accelerometer offset estimate holds a still moment in `pose`.
    fn seen_still_in(&self, imu: ImuId, pose: CheckPose) -> bool {
        let up = self.mount(imu).inverse() * pose.up_in_segment(self.setup.limb);
        self.trackers[imu.index()].accel_seen_up(&up)
    }

    /// An IMU's mount in use: the mounting calibration's, else the nominal one.
    fn mount(&self, imu: ImuId) -> UnitQuaternion<f64> {
        match &self.setup.mounting_calibration {
            Some(c) => c.mount(imu),
            None => nominal_mount(imu, self.setup.placement),
        }
    }

    /// A sensor-axes vector of an IMU in its segment's axes.
    fn vector_to_segment(&self, imu: ImuId, v: &Vector3<f64>) -> Vector3<f64> {
        self.mount(imu) * v
    }

    fn process_pair(&mut self, hand: &ImuState, arm: &ImuState) {
        self.feed_guided_mounting(hand, arm);
        let segments = self.segments(&hand.orientation, &arm.orientation);
        // The time since the last pair, from the trackers' sample clocks (the step that spans any
        // frame lost in between), not from receive times, which a busy page bunches up.
        let dt = self.trackers[0]
            .last_step_s()
            .max(self.trackers[1].last_step_s());
        // The relative heading kept by the wrist's constraint where the field is not trusted
        // (filters with a separate heading offset only).
        let [hand_tracker, arm_tracker] = &self.trackers;
        let segments = match (
            hand_tracker.heading_offset_rad(),
            arm_tracker.heading_offset_rad(),
        ) {
            (Some(h), Some(a)) => {
                let field = match (
                    hand_tracker.mag_observation(),
                    arm_tracker.mag_observation(),
                    hand_tracker.field_heading_6d_rad(),
                    arm_tracker.field_heading_6d_rad(),
                ) {
                    (Some(hand), Some(arm), Some(hand_heading), Some(arm_heading)) => {
                        Some(FieldPair {
                            relative_heading_rad: arm_heading - hand_heading,
                            hand,
                            arm,
                        })
                    }
                    _ => None,
                };
                // With the hand in line (the procedure's neutral and palm steps) the pairs show
                // the field's relative-heading bias.
                let step = self
                    .guided_mounting
                    .as_ref()
                    .and_then(|g| g.step_at(arm.sample.t_s));
                let (hq, aq) = (&hand.orientation, &arm.orientation);
                match step {
                    Some(CalibrationPhase::Neutral) => {
                        self.neutral_heading.push(hq, aq, (h, a), field)
                    }
                    Some(CalibrationPhase::Pronation) => self.neutral_heading.push_turning(
                        hq,
                        aq,
                        (h, a),
                        field,
                        arm.sample.gyro_dps.norm(),
                    ),
                    _ => {}
                }
                let out = self.heading_guard.update(&segments, (h, a), field, dt);
                if out.held {
                    self.quality.guard_held_pairs += 1;
                }
                if !out.confirmed {
                    self.quality.guard_unconfirmed_pairs += 1;
                }
                self.hand_heading_correction_rad = out.correction_deg.to_radians();
                out.segments
            }
            _ => segments,
        };
        // A vertical forearm's held heading lives in its filter's magnetometer-free frame.
        let arm_tracker = &self.trackers[ImuId::Arm.index()];
        let arm_offset = arm_tracker.heading_offset_rad();
        let arm_restarts = arm_tracker.reinitialisations();
        if arm_restarts != self.arm_restarts_seen {
            self.arm_restarts_seen = arm_restarts;
            self.anatomical.forearm_filter_restarted(arm_offset);
        }
        // The filter's later tilt is right for the held pose only with the forearm's
        // accelerometer offset known in every direction (`wrist::anatomical`).
        let forearm_checked = CheckPose::ALL
            .into_iter()
            .all(|pose| self.seen_still_in(ImuId::Arm, pose));
        let split = arm_tracker
            .strapdown_split()
            .filter(|_| forearm_checked)
            .map(|s| StrapdownSplit {
                correction: s.correction,
                strapdown: self.segments(&hand.orientation, &s.strapdown).arm,
            });
        let arm_filter = ForearmFilter {
            heading_offset_rad: arm_offset,
            split,
        };
        let Ok(anatomical) = self.anatomical.estimate_with_filter(&segments, arm_filter) else {
            // A non-finite orientation cannot come out of the filters; skip the pair if it does.
            return;
        };
        let thesis = thesis_angles(
            self.setup.limb,
            self.setup.placement,
            &hand.orientation,
            &arm.orientation,
            arm.sample.accel_g.z,
        );
        self.stats.pairs += 1;
        self.quality.pairs += 1;
        if !anatomical.pronation_reliable() {
            self.quality.heading_held_pairs += 1;
        }
        if ImuId::BOTH
            .iter()
            .any(|&imu| self.accel_offset_beyond_warning_g(imu).is_some())
        {
            self.quality.accel_offset_pairs += 1;
        }
        self.last_segments = Some(segments);
        self.last_anatomical = Some(anatomical);
        self.last_thesis = Some(thesis);

        let angles = self.selected_angles().unwrap_or_default();
        for (pair, value) in [
            (Pair::FlexionExtension, angles.flexion_extension_deg),
            (Pair::PronationSupination, angles.pronation_supination_deg),
            (Pair::RadialUlnar, angles.radial_ulnar_deg),
        ] {
            if self.modes[pair.index()] == PairMode::Live {
                self.maxima.update(pair, value);
            }
        }

        if self.modes[Pair::Rigidity.index()] == PairMode::Live {
            let hand_rate = self.vector_to_segment(ImuId::Hand, &hand.sample.gyro_dps);
            let arm_rate = self.vector_to_segment(ImuId::Arm, &arm.sample.gyro_dps);
            if let Some(percent) = self.rigidity.push(hand_rate.x, arm_rate.x) {
                self.last_rigidity_percent = Some(percent);
                self.maxima.rigidity_improvement_percent =
                    self.maxima.rigidity_improvement_percent.max(percent);
            }
        }
    }

    fn selected_angles(&self) -> Option<WristAngles> {
        match self.setup.method {
            AngleMethod::Anatomical => self.last_anatomical.map(|a| a.angles),
            AngleMethod::Thesis => self.last_thesis.map(|t| t.angles),
        }
    }

    /// Presses a measurement button: `Live` → `Maximum`; `Maximum` → `Live` with that pair's
    /// maxima cleared (for rigidity also its partial window). Returns the new mode.
    pub fn toggle(&mut self, pair: Pair) -> PairMode {
        let mode = &mut self.modes[pair.index()];
        *mode = match *mode {
            PairMode::Live => PairMode::Maximum,
            PairMode::Maximum => {
                self.maxima.clear(pair);
                if pair == Pair::Rigidity {
                    self.rigidity.reset();
                    self.last_rigidity_percent = None;
                }
                PairMode::Live
            }
        };
        *mode
    }

    /// Replaces the targets (the preferences were edited); percentages use them from now on.
    pub fn set_targets(&mut self, targets: Targets) -> Result<(), SessionError> {
        targets.validate()?;
        self.setup.targets = targets;
        Ok(())
    }

    /// The mode of a measurement button.
    pub fn mode(&self, pair: Pair) -> PairMode {
        self.modes[pair.index()]
    }

    /// The running maxima.
    pub fn maxima(&self) -> Maxima {
        self.maxima
    }

    /// `maximum / target × 100` for a movement.
    pub fn percent_of_target(&self, movement: Movement) -> f64 {
        self.setup
            .targets
            .percent(movement, self.maxima.of(movement))
    }

    /// Takes the current pose as neutral (forearm thumb-up, wrist straight) for the default
    /// method: it zeroes the forearm twist and the hand-in-forearm rotation
    /// ([`AnatomicalEstimator::capture_neutral`]). Needs one computed pair.
    pub fn set_neutral(&mut self) -> Result<NeutralReference, SessionError> {
        let segments = self.last_segments.ok_or(SessionError::NoOrientationYet)?;
        Ok(self.anatomical.capture_neutral(&segments)?)
    }

    /// Forgets the captured neutral.
    pub fn clear_neutral(&mut self) {
        self.anatomical.clear_neutral();
    }

    /// The captured neutral, if any.
    pub fn neutral(&self) -> Option<&NeutralReference> {
        self.anatomical.neutral()
    }

    /// What the evaluation screen shows now.
    pub fn live(&self) -> LiveView {
        let angles = self.selected_angles();
        let targets = &self.setup.targets;
        let view = |pair: Pair, signed: Option<f64>| {
            let (pos, neg) = pair
                .movements()
                .unwrap_or((Movement::Flexion, Movement::Extension));
            let mode = self.modes[pair.index()];
            let (p, n) = match mode {
                PairMode::Live => {
                    let v = signed.unwrap_or(0.0);
                    (v.max(0.0), (-v).max(0.0))
                }
                PairMode::Maximum => (self.maxima.of(pos), self.maxima.of(neg)),
            };
            PairView {
                pair,
                mode,
                positive: SideView {
                    movement: pos,
                    value_deg: p,
                    percent_of_target: targets.percent(pos, p),
                },
                negative: SideView {
                    movement: neg,
                    value_deg: n,
                    percent_of_target: targets.percent(neg, n),
                },
            }
        };
        let rigidity_mode = self.modes[Pair::Rigidity.index()];
        LiveView {
            angles,
            anatomical: self.last_anatomical,
            thesis: self.last_thesis,
            flexion_extension: view(
                Pair::FlexionExtension,
                angles.map(|a| a.flexion_extension_deg),
            ),
            pronation_supination: view(
                Pair::PronationSupination,
                angles.map(|a| a.pronation_supination_deg),
            ),
            radial_ulnar: view(Pair::RadialUlnar, angles.map(|a| a.radial_ulnar_deg)),
            rigidity: RigidityView {
                mode: rigidity_mode,
                improvement_percent: match rigidity_mode {
                    PairMode::Live => self.last_rigidity_percent,
                    PairMode::Maximum => Some(self.maxima.rigidity_improvement_percent),
                },
                pending_samples: self.rigidity.pending_samples(),
            },
        }
    }

    /// The warnings that apply now.
    pub fn warnings(&self) -> Vec<Warning> {
        let mut out = Vec::new();
        let recent = |t: Option<f64>| match (t, self.last_t_s) {
            (Some(t), Some(now)) => now - t <= DROP_WARNING_S,
            _ => false,
        };
        let pronation_live = self.modes[Pair::PronationSupination.index()] == PairMode::Live;
        match self.setup.method {
            AngleMethod::Thesis => {
                if let Some(t) = &self.last_thesis {
                    if pronation_live && t.arm_roll_out_of_range {
                        out.push(Warning::PronationArmRollOutOfRange);
                    }
                    if t.gimbal_lock {
                        out.push(Warning::GimbalLock);
                    }
                }
            }
            AngleMethod::Anatomical => {
                if let Some(a) = &self.last_anatomical
                    && pronation_live
                    && a.near_vertical
                {
                    out.push(Warning::PronationForearmNearVertical {
                        heading: a.heading_source,
                    });
                }
                if self.last_anatomical.is_some() && !self.relative_heading_trusted() {
                    out.push(Warning::RelativeHeadingUnconfirmed);
                }
            }
        }
        if recent(self.last_drop_t_s) {
            out.push(Warning::FramesDropped {
                total: self.stats.dropped_frames,
            });
        }
        for imu in ImuId::BOTH {
            if recent(self.last_mag_rejection_t_s[imu.index()]) {
                out.push(Warning::MagneticDisturbance { imu });
            }
        }
        for imu in ImuId::BOTH {
            if let Some(e) = self.accel_offset_beyond_warning_g(imu) {
                out.push(Warning::AccelerometerOffset {
                    imu,
                    strength_off_pct: (100.0 * e).round() as i64,
                });
            }
        }
        if self.stats.rejected_samples > 0 {
            out.push(Warning::SamplesRejected {
                total: self.stats.rejected_samples,
            });
        }
        out
    }

    /// The segment orientations of the latest pair, as the angles were computed from them (the
    /// relative heading kept by [`RelativeHeadingGuard`] included); `None` before the first pair.
    pub fn last_segments(&self) -> Option<Segments> {
        self.last_segments
    }

    /// Whether the latest pair's relative heading of the two IMUs can be trusted: confirmed by a
    /// consistent field or by the wrist's constraint since the start
    /// ([`RelativeHeadingGuard::is_confirmed`]). Filters without a separate heading offset have no
    /// guard: their relative heading is the magnetometers' and counts as trusted.
    pub fn relative_heading_trusted(&self) -> bool {
        !self.heading_guard.is_started() || self.heading_guard.is_confirmed()
    }

    /// The magnetometer's hard-iron residue taken off the IMU's readings, mG (sensor axes);
    /// `None` before still poses in enough directions showed it ([`crate::fusion::mag_residue`]).
    pub fn mag_residue_mg(&self, imu: ImuId) -> Option<Vector3<f64>> {
        self.trackers[imu.index()].mag_residue_mg()
    }

    /// How far the IMU's latest still gravity was from 1 g after the offset estimate, g, when
    /// beyond [`GRAVITY_WARNING_G`] ([`Warning::AccelerometerOffset`]).
    fn accel_offset_beyond_warning_g(&self, imu: ImuId) -> Option<f64> {
        self.trackers[imu.index()]
            .still_strength_error_g()
            .filter(|e| e.abs() > GRAVITY_WARNING_G)
    }

    /// Counters since the start.
    pub fn stats(&self) -> SessionStats {
        self.stats
    }

    /// The quality marks of the evaluation so far.
    pub fn quality(&self) -> QualityMarks {
        let counts = QualityCounts {
            frames: self.stats.hand_samples + self.stats.arm_samples,
            frames_dropped: self.stats.dropped_frames,
            ..self.quality
        };
        QualityMarks::from_counts(
            &counts,
            self.setup.mounting_calibration.is_some(),
            &self.glove_check(),
        )
    }

    /// Starts the guided mounting calibration at receive time `now_t_s` (the clock of the
    /// samples; not before the latest sample's) and marks it in the raw log; one already running
    /// starts again. Needs a sample first. Samples received later with an earlier time are taken
    /// at the mark's time (counted in [`SessionStats::clock_went_back`]).
    pub fn start_mounting_calibration(&mut self, now_t_s: f64) -> Result<(), SessionError> {
        let last = self.last_t_s.ok_or(SessionError::NoOrientationYet)?;
        let t_s = if now_t_s.is_finite() {
            now_t_s.max(last)
        } else {
            last
        };
        // Not before the latest record, and a fixed word: the writer takes it.
        let _ = self
            .log_writer
            .mark(t_s, marks::MOUNTING_CALIBRATION_START, &mut self.log);
        self.last_t_s = Some(t_s);
        // The neutral pose measures the field's bias through the magnetometer correction of the
        // moment: it must not move after it.
        for tracker in &mut self.trackers {
            tracker.freeze_mag_residue();
        }
        let guided = GuidedMounting::new(self.setup.placement, t_s);
        self.mounting_procedure = Some(MountingProcedure::Running(guided.progress(t_s)));
        self.guided_mounting = Some(guided);
        self.neutral_heading = NeutralHeading::new();
        Ok(())
    }

    /// Stops a running guided mounting calibration (marked in the raw log); the mounts stay
    /// as they were. Without one running it does nothing.
    pub fn cancel_mounting_calibration(&mut self) {
        if self.guided_mounting.take().is_some() {
            if let Some(t_s) = self.last_t_s {
                let _ =
                    self.log_writer
                        .mark(t_s, marks::MOUNTING_CALIBRATION_CANCEL, &mut self.log);
            }
            self.mounting_procedure = Some(MountingProcedure::Cancelled);
        }
    }

    /// The guided mounting calibration's progress or last outcome; `None` before the first.
    pub fn mounting_procedure(&self) -> Option<&MountingProcedure> {
        self.mounting_procedure.as_ref()
    }

    /// Does what a raw log's mark says (a replay calls it where the mark stands, before the
    /// record that follows it); marks it does not know are ignored.
    pub fn apply_mark(&mut self, mark: &RawLogMark) {
        match mark.name.as_str() {
            marks::MOUNTING_CALIBRATION_START => {
                let _ = self.start_mounting_calibration(mark.t_s);
            }
            marks::MOUNTING_CALIBRATION_CANCEL => self.cancel_mounting_calibration(),
            marks::MAGNETOMETER_CALIBRATED_HAND => self.magnetometer_calibrated(ImuId::Hand),
            marks::MAGNETOMETER_CALIBRATED_ARM => self.magnetometer_calibrated(ImuId::Arm),
            _ => {}
        }
    }

    /// Replays a raw log: its records through [`EvaluationSession::push`] and its marks through
    /// [`EvaluationSession::apply_mark`], in the log's order. Returns the records pushed; a
    /// damaged line stops it with an error (the records before it stay pushed).
    pub fn replay_raw_log(&mut self, raw_log: &[u8]) -> Result<usize, SessionError> {
        let limits = ParseLimits {
            max_bytes: raw_log.len().max(ParseLimits::DEFAULT.max_bytes),
            ..ParseLimits::DEFAULT
        };
        let mut reader = RawLogReader::new(raw_log, &limits).map_err(SessionError::RawLog)?;
        let (mut records, mut marks_done) = (0, 0);
        while let Some(record) = reader.next() {
            let record = record.map_err(SessionError::RawLog)?;
            for mark in &reader.marks()[marks_done..] {
                self.apply_mark(mark);
            }
            marks_done = reader.marks().len();
            self.push(&record.sample);
            records += 1;
        }
        for mark in &reader.marks()[marks_done..] {
            self.apply_mark(mark);
        }
        Ok(records)
    }

    /// A pair for the guided mounting calibration; when its time is up, the outcome.
    fn feed_guided_mounting(&mut self, hand: &ImuState, arm: &ImuState) {
        let Some(guided) = &mut self.guided_mounting else {
            return;
        };
        let t_s = arm.sample.t_s;
        if !guided.is_over(t_s) {
            guided.push(
                t_s,
                hand.sample.gyro_dps,
                arm.sample.gyro_dps,
                &hand.orientation,
                &arm.orientation,
            );
            self.mounting_procedure = Some(MountingProcedure::Running(guided.progress(t_s)));
            return;
        }
        let outcome = match guided.estimate() {
            Ok(calibration) => {
                self.set_mounting_calibration(Some(calibration));
                // The hand in line (neutral pose, palm step) shows the field's relative-heading
                // bias.
                if let Some(bias) = self.neutral_heading.field_bias(&calibration) {
                    self.heading_guard.set_field_bias(bias);
                }
                for pair in Pair::ALL {
                    self.modes[pair.index()] = PairMode::Live;
                }
                self.maxima = Maxima::default();
                self.rigidity.reset();
                self.last_rigidity_percent = None;
                let [hand_from_nominal_deg, arm_from_nominal_deg] =
                    calibration.deviation_from_nominal_deg(self.setup.placement);
                MountingProcedure::Succeeded {
                    calibration,
                    hand_from_nominal_deg,
                    arm_from_nominal_deg,
                }
            }
            Err(error) => MountingProcedure::Failed {
                message: error.to_string(),
                error,
            },
        };
        self.guided_mounting = None;
        self.mounting_procedure = Some(outcome);
    }

    /// Uses a mounting calibration from now on (or the nominal mounts again with `None`). A
    /// captured neutral belongs to the old mounts and is cleared; the heading guard starts again
    /// from the next pair.
    pub fn set_mounting_calibration(&mut self, calibration: Option<MountingCalibration>) {
        self.setup.mounting_calibration = calibration;
        self.anatomical.clear_neutral();
        // What the heading guard learnt from the wrist's constraint was fitted in the old segment
        // axes (a 15° misalignment pulls its relative heading by as much): it starts again.
        self.heading_guard = RelativeHeadingGuard::new();
        self.hand_heading_correction_rad = 0.0;
    }

    /// The raw log written so far.
    pub fn raw_log(&self) -> &[u8] {
        &self.log
    }

    /// The current orientation of an IMU's sensor (sensor → earth, NWU), as the wrist angles see
    /// it: the hand's carries the relative heading the guard kept at the latest pair (the turn
    /// about the vertical of [`crate::wrist::GuardOutput::correction_deg`]), so the relative
    /// orientation of the two is the wrist's also where the field at one IMU was refused.
    pub fn orientation(&self, imu: ImuId) -> UnitQuaternion<f64> {
        let filtered = self.filter_orientation(imu);
        match imu {
            ImuId::Hand => {
                UnitQuaternion::from_axis_angle(
                    &Vector3::z_axis(),
                    self.hand_heading_correction_rad,
                ) * filtered
            }
            ImuId::Arm => filtered,
        }
    }

    /// The orientation filter's own estimate of an IMU's sensor, each from its own magnetometer
    /// (sensor → earth, NWU): what the thesis method and the tracker's tests see.
    pub fn filter_orientation(&self, imu: ImuId) -> UnitQuaternion<f64> {
        self.trackers[imu.index()].orientation()
    }

    /// The record and raw log of the evaluation as it stands (the finish dialog can still edit
    /// the record's fields). The session is left untouched, so "save & continue" can go on.
    pub fn finish(
        &self,
        methodology: Methodology,
        client_uuid: impl Into<String>,
    ) -> FinishedEvaluation {
        let m = &self.maxima;
        let record = EvaluationRecord {
            patient_id: self.setup.patient_id.clone(),
            date_time: self.started_unix_ms,
            max_flexion: m.flexion_deg,
            max_extension: m.extension_deg,
            max_pronation: m.pronation_deg,
            max_supination: m.supination_deg,
            max_radial_deviation: m.radial_deg,
            max_ulnar_deviation: m.ulnar_deg,
            max_rigidity_improvement: m.rigidity_improvement_percent,
            limb: self.setup.limb,
            methodology,
            client_uuid: client_uuid.into(),
        };
        // Checked in `new`, so the name can be made.
        let raw_log_file_name =
            rawlog::thesis_file_name(&self.setup.patient_id, &self.started).unwrap_or_default();
        FinishedEvaluation {
            record,
            raw_log: self.log.clone(),
            raw_log_file_name,
            quality: self.quality(),
        }
    }
}

/// The filter and its gains as a short text for the raw log's metadata.
fn filter_description(filter: &FilterConfig) -> String {
    match filter {
        FilterConfig::Madgwick { beta } => format!("madgwick:beta={beta}"),
        FilterConfig::Mahony { kp, ki } => format!("mahony:kp={kp}:ki={ki}"),
        FilterConfig::Vqf {
            tau_acc,
            tau_mag,
            lag,
            coning,
        } => {
            let coning = u8::from(*coning);
            format!("vqf:tau_acc={tau_acc}:tau_mag={tau_mag}:lag={lag}:coning={coning}")
        }
    }
}
