//! One IMU's orientation from its stream of samples: axis mapping, the step from receive times
//! ([`SampleClock`]), the accelerometer offset left by the glove's calibration
//! ([`AccelOffset`]), the magnetometer's hard-iron residue from the same still poses
//! ([`MagResidue`]), magnetometer plausibility gate, then the filter.

use super::accel_offset::AccelOffset;
use super::clock::SampleClock;
use super::mag_residue::MagResidue;
use super::{FilterConfig, OrientationFilter, dps_to_rad_s};
use crate::profile::DeviceProfile;
use crate::sample::ImuSample;
use nalgebra::{UnitQuaternion, Vector3};

/// Longest gap between two frames of one IMU still integrated as measured, seconds. At ≈22 Hz
/// that is about 11 lost frames. A longer gap (a BLE dropout, a reconnect) is not integrated: one
/// rate sample held for seconds would turn the estimate by an arbitrary angle, and the limb may
/// have moved anywhere meanwhile. The tracker starts again from the first reading after the gap
/// (accelerometer + magnetometer), when the magnetometer passes its gate; otherwise it steps with
/// the profile's fallback dt and lets the accelerometer correction take over.
pub const MAX_DT_S: f64 = 0.5;

/// Why a magnetometer reading was not used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MagRejection {
    /// Zero or non-finite: no reading (the firmware sends 0 when the AK8963 did not answer).
    Zero,
    /// A component at the end of the measuring range.
    Saturated,
    /// The field strength is far from what the Earth's field, or this glove's recent readings,
    /// make plausible: a magnet, a steel table, a motor nearby.
    NormOutOfRange,
    /// The angle between the field and the horizontal plane (the dip, from the gravity
    /// direction) is far from its reference: something nearby adds a field that turns it, even if
    /// the strength looks normal.
    DipOutOfRange,
    /// Turned into the earth frame with the gyro-propagated estimate, the field's horizontal part
    /// no longer points north: the reading would drag the heading by more than
    /// [`MagGate::HEADING_TOLERANCE_DEG`] in one step.
    HeadingInnovation,
}

/// The magnetometer reading of one IMU reduced to what does not depend on its heading: strength
/// and dip. Two IMUs in the same room field, away from local disturbances, see the same values
/// whatever their orientation; a disturbance near one of them makes them differ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MagObservation {
    /// Field strength, mG.
    pub norm_mg: f64,
    /// Dip (inclination) below the horizontal plane, degrees (positive pointing down, about 60° in
    /// central Europe); `None` when the gravity direction was not known for the reading.
    pub dip_deg: Option<f64>,
}

impl MagObservation {
    /// From a reading (sensor axes, mG) and the gravity direction's opposite, "up", in the same
    /// axes (any length; `None` if unknown). `None` for a zero or non-finite reading.
    pub fn new(mag_mg: &Vector3<f64>, up_sensor: Option<&Vector3<f64>>) -> Option<Self> {
        let norm_mg = mag_mg.norm();
        if !(norm_mg.is_finite() && norm_mg > 0.0) {
            return None;
        }
        let dip_deg = up_sensor.and_then(|u| {
            let un = u.norm();
            (un.is_finite() && un > 0.0).then(|| {
                let s = (-mag_mg.dot(u) / (norm_mg * un)).clamp(-1.0, 1.0);
                s.asin().to_degrees()
            })
        });
        Some(MagObservation { norm_mg, dip_deg })
    }

    /// Whether another observation shows the same field within the gate's tolerances for the
    /// full test ([`MagGate::NORM_TOLERANCE`] on the strength, [`MagGate::DIP_TOLERANCE_DEG`] on
    /// the dip when both dips are known).
    pub fn agrees_with(&self, other: &MagObservation) -> bool {
        self.agrees_within(other, 1.0)
    }

    /// [`MagObservation::agrees_with`] with the tolerances scaled by `fraction`.
    pub fn agrees_within(&self, other: &MagObservation, fraction: f64) -> bool {
        let norm_ok = ((self.norm_mg - other.norm_mg) / other.norm_mg).abs()
            <= fraction * MagGate::NORM_TOLERANCE;
        let dip_ok = match (self.dip_deg, other.dip_deg) {
            (Some(a), Some(b)) => (a - b).abs() <= fraction * MagGate::DIP_TOLERANCE_DEG,
            _ => true,
        };
        norm_ok && dip_ok
    }
}

/// What the gate's full test ([`MagGate::check_in_context`]) knows besides the reading.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MagContext {
    /// The direction opposite to gravity in sensor axes (any length): from the accelerometer when
    /// it reads about 1 g, otherwise from the orientation estimate. `None`: no dip test.
    pub up_sensor: Option<Vector3<f64>>,
    /// Heading the reading implies relative to the current estimate, degrees (the horizontal
    /// direction of the field turned into the earth frame, 0 = north), beyond what the filter's
    /// lag in this step can explain. `None`: no innovation test (the heading has not come from the
    /// magnetometer yet).
    pub heading_innovation_deg: Option<f64>,
    /// The latest observation of the other IMU of the glove, if any.
    pub peer: Option<MagObservation>,
}

/// Plausibility gate for magnetometer readings (in sensor axes, mG).
///
/// **Norm-only test** ([`MagGate::check`], used when nothing but the reading is known): a reading
/// is used when it is non-zero, not saturated, and its norm is within [`MagGate::TOLERANCE`] of
/// the reference norm. The reference starts unset; the first reading whose norm lies in the
/// plausible geomagnetic range [`MagGate::MIN_NORM_MG`]…[`MagGate::MAX_NORM_MG`] sets it, and
/// accepted readings then track it with a slow running mean, so a calibration that leaves the
/// norm at, say, 420 mG instead of 480 mG is followed. When readings have been rejected for
/// [`MagGate::RESEED_AFTER_S`] in a row with a plausible norm, the field is taken to have
/// changed for good (another room) and the reference restarts from the current reading.
///
/// Durations are in seconds and counted in readings of the rate the gate sees (a running mean
/// of the steps it is given), so a glove or an IMU at 40 Hz or 286 Hz waits as long as the
/// glove's 22 Hz.
///
/// **Full test** ([`MagGate::check_in_context`], what [`ImuTracker`] uses): a 300 mG object
/// beside the sensor can turn the field by 20° and change its strength by less than 25%, and the
/// heading follows the turn. The full test therefore also requires
/// - the norm within the tighter [`MagGate::NORM_TOLERANCE`];
/// - the dip (the field's angle below the horizontal, which the Earth fixes for a place whatever
///   the sensor's orientation) within [`MagGate::DIP_TOLERANCE_DEG`] of a reference dip. The
///   reference is the mean of the accepted dips of the first [`MagGate::DIP_SEED_S`] (the
///   estimate has settled by then), then a slow running mean like the norm's;
/// - the heading innovation within [`MagGate::HEADING_TOLERANCE_DEG`]: this catches the start of
///   an approach, where the field has turned horizontally but the dip and norm have barely moved.
///
/// Recovery: a rejection run is ended by re-seeding (norm and dip references restart from the
/// current reading, and the innovation test pauses until the filter's heading has come back
/// within half the tolerance). Without news from the other IMU that happens after
/// [`MagGate::RESEED_AFTER_S`] of rejections in a row. When the other IMU's latest reading
/// disagrees with this one (strength or dip differ by more than half the tolerances), the
/// disturbance is local and re-seeding waits for [`MagGate::RESEED_LOCAL_AFTER_S`] instead, but
/// only for a reference the other IMU has confirmed (this IMU's accepted readings agreed with its
/// latest ones for [`MagGate::CONFIRM_S`] in a row: both saw the room's field). A reference
/// nothing confirmed may itself be the disturbance, such as a field taken at power-on beside a
/// steel table or in a field that varies from place to place; holding on to it would keep the
/// heading it gave for the whole evaluation, so it is re-seeded after [`MagGate::RESEED_AFTER_S`]
/// like any other (`bench startup --cases 200 --score sensors --forearm-field-mg 150`, the
/// trackers' own relative heading where the hand's start-up disturbance leaves while the
/// forearm's field stays its own: settled under 10° by the end 18 % → 84 %, error after 30 s
/// 38.6° → 18.5°, with the filter told as [`ImuTracker`] says).
///
/// The trade-off: while readings are rejected the heading comes from the gyro alone and drifts
/// with its bias (a few degrees per minute after calibration); re-seeding too early lets a lasting
/// local disturbance drag the heading, too late keeps a glove that moved to another room on the
/// gyro. A disturbance that both IMUs see alike, such as another room, is re-seeded after
/// [`MagGate::RESEED_AFTER_S`]; one that only one IMU sees after
/// [`MagGate::RESEED_LOCAL_AFTER_S`].
///
/// The innovation tolerance is a compromise measured both ways: on the simulator's
/// `magnetic_disturbance` condition (300 mG near the hand) a tighter one catches more of the
/// approach, on BROAD's real recordings at 22 Hz it rejects more good readings after fast motion.
/// With the values here, `bioglove bench sim` gives a radial/ulnar RMSE over the static holds of
/// 2.7° in that condition (17° with the norm-only test) and leaves the undisturbed conditions
/// unchanged; the 14 BROAD trials through [`ImuTracker`] with Madgwick β = 0.106 at 22 Hz give a
/// mean total RMSE of 7.02° (7.31° ungated, 6.96° with the norm-only test: BROAD's single IMU has
/// no peer, and its magnet trials move the sensor through the disturbance).
#[derive(Debug, Clone, PartialEq)]
pub struct MagGate {
    full_scale_mg: f64,
    reference_norm_mg: Option<f64>,
    reference_dip_deg: Option<f64>,
    dip_seed_sum_deg: f64,
    dip_seed_count: u32,
    /// Whether the other IMU has seen the reference's field too (see the type's doc).
    reference_confirmed: bool,
    /// Accepted readings in a row that agreed with the other IMU's.
    agreeing_readings: u32,
    innovation_paused: bool,
    consecutive_rejections: u32,
    rejections: u64,
    reseeds: u64,
    last_rejection: Option<MagRejection>,
    /// Running mean of the steps between readings, s; `None` before the first usable one.
    period_s: Option<f64>,
}

impl MagGate {
    /// Lowest norm accepted to set the reference: weaker than anywhere on Earth (≈220 mG).
    pub const MIN_NORM_MG: f64 = 150.0;
    /// Highest norm accepted to set the reference: 2× the strongest geomagnetic field (≈670 mG).
    pub const MAX_NORM_MG: f64 = 1500.0;
    /// Accepted relative deviation of the norm from the reference in the norm-only test.
    pub const TOLERANCE: f64 = 0.25;
    /// Accepted relative deviation of the norm in the full test, where the dip test covers
    /// disturbances that turn the field without changing its strength much.
    pub const NORM_TOLERANCE: f64 = 0.15;
    /// Accepted deviation of the dip from its reference, degrees.
    pub const DIP_TOLERANCE_DEG: f64 = 10.0;
    /// Accepted heading innovation, degrees.
    pub const HEADING_TOLERANCE_DEG: f64 = 10.0;
    /// Time for which the two IMUs' accepted readings must agree, in a row, for the reference to
    /// count as the room's field, s: one coincidence in a field that varies from place to place
    /// is not enough.
    pub const CONFIRM_S: f64 = 1.0;
    /// Time over which accepted dips seed the dip reference, s.
    pub const DIP_SEED_S: f64 = 1.0;
    /// Memory of the running norm and dip references, s (a weight of 1 % per reading of the
    /// glove's loop).
    pub const REFERENCE_MEMORY_S: f64 = 100.0 * Self::GLOVE_PERIOD_S;
    /// Rejections in a row after which the reference restarts, s.
    pub const RESEED_AFTER_S: f64 = 5.0;
    /// Rejections in a row after which a reference the other IMU confirmed restarts while the
    /// other IMU disagrees, s (5 min: longer than an evaluation, so a disturbance that stays near
    /// one IMU for all of it is never taken for the room's field).
    pub const RESEED_LOCAL_AFTER_S: f64 = 300.0;
    /// The step assumed before the gate has seen one: the glove's loop, s.
    pub const GLOVE_PERIOD_S: f64 = 1.0 / DeviceProfile::GLOVE.nominal_rate_hz;
    /// A component at or above this fraction of full scale counts as saturated.
    pub const SATURATION_FRACTION: f64 = 0.99;

    /// A gate for a magnetometer with the given full scale (± mG).
    pub fn new(full_scale_mg: f64) -> Self {
        MagGate {
            full_scale_mg,
            reference_norm_mg: None,
            reference_dip_deg: None,
            dip_seed_sum_deg: 0.0,
            dip_seed_count: 0,
            reference_confirmed: false,
            agreeing_readings: 0,
            innovation_paused: false,
            consecutive_rejections: 0,
            rejections: 0,
            reseeds: 0,
            last_rejection: None,
            period_s: None,
        }
    }

    /// How many readings at the rate seen so far make `seconds` (at least one).
    pub fn readings_in(&self, seconds: f64) -> u32 {
        let period = self.period_s.unwrap_or(Self::GLOVE_PERIOD_S);
        (seconds / period).round().clamp(1.0, f64::from(u32::MAX)) as u32
    }

    /// Takes the step before a reading into the running period (steps beyond [`MAX_DT_S`] are
    /// gaps, not the rate).
    fn note_step(&mut self, dt_s: f64) {
        if !(dt_s.is_finite() && dt_s > 0.0 && dt_s <= MAX_DT_S) {
            return;
        }
        self.period_s = Some(match self.period_s {
            Some(p) => p + 0.01 * (dt_s - p),
            None => dt_s,
        });
    }

    /// Weight of a new reading in the running references.
    fn smoothing(&self) -> f64 {
        (self.period_s.unwrap_or(Self::GLOVE_PERIOD_S) / Self::REFERENCE_MEMORY_S).min(1.0)
    }

    /// Norm-only test: checks one reading, `dt_s` after the previous one, and updates the
    /// reference; `Ok` means use it.
    pub fn check(&mut self, mag_mg: &Vector3<f64>, dt_s: f64) -> Result<(), MagRejection> {
        self.note_step(dt_s);
        let verdict = self.classify(mag_mg);
        match verdict {
            Ok(()) => {
                self.track_norm(mag_mg.norm());
                self.consecutive_rejections = 0;
            }
            Err(reason) => {
                self.count_rejection(reason);
                let n = mag_mg.norm();
                if reason == MagRejection::NormOutOfRange
                    && self.consecutive_rejections >= self.readings_in(Self::RESEED_AFTER_S)
                    && (Self::MIN_NORM_MG..=Self::MAX_NORM_MG).contains(&n)
                {
                    // Restart on this reading; it is used from the next one on.
                    self.reference_norm_mg = Some(n);
                    self.consecutive_rejections = 0;
                    self.reseeds += 1;
                }
            }
        }
        verdict
    }

    /// Full test (norm, dip, heading innovation, recovery informed by the other IMU; see the type's
    /// doc): checks one reading, `dt_s` after the previous one, and updates the references; `Ok`
    /// means use it.
    pub fn check_in_context(
        &mut self,
        mag_mg: &Vector3<f64>,
        context: &MagContext,
        dt_s: f64,
    ) -> Result<(), MagRejection> {
        self.note_step(dt_s);
        let verdict = self.classify_full(mag_mg, context);
        let observation = MagObservation::new(mag_mg, context.up_sensor.as_ref());
        match verdict {
            Ok(()) => {
                self.consecutive_rejections = 0;
                if let Some(o) = observation {
                    if context.peer.is_some_and(|p| o.agrees_within(&p, 0.5)) {
                        self.agreeing_readings = self.agreeing_readings.saturating_add(1);
                        if self.agreeing_readings >= self.readings_in(Self::CONFIRM_S) {
                            self.reference_confirmed = true;
                        }
                    } else {
                        self.agreeing_readings = 0;
                    }
                    self.track_norm(o.norm_mg);
                    if let Some(dip) = o.dip_deg {
                        self.track_dip(dip);
                    }
                }
                if self.innovation_paused
                    && context
                        .heading_innovation_deg
                        .is_some_and(|h| h.abs() <= 0.5 * Self::HEADING_TOLERANCE_DEG)
                {
                    self.innovation_paused = false;
                }
            }
            Err(reason) => {
                self.count_rejection(reason);
                self.agreeing_readings = 0;
                let plausible = matches!(
                    reason,
                    MagRejection::NormOutOfRange
                        | MagRejection::DipOutOfRange
                        | MagRejection::HeadingInnovation
                );
                let Some(o) = observation.filter(|o| {
                    plausible && (Self::MIN_NORM_MG..=Self::MAX_NORM_MG).contains(&o.norm_mg)
                }) else {
                    return verdict;
                };
                // Half the tolerances: the end of a disturbance's withdrawal, still a few degrees
                // off, must not become the new reference.
                let local = context.peer.is_some_and(|p| !o.agrees_within(&p, 0.5));
                let limit = self.readings_in(if local && self.reference_confirmed {
                    Self::RESEED_LOCAL_AFTER_S
                } else {
                    Self::RESEED_AFTER_S
                });
                if self.consecutive_rejections >= limit {
                    // Restart on this reading; it is used from the next one on.
                    self.reference_norm_mg = Some(o.norm_mg);
                    self.reference_dip_deg = o.dip_deg;
                    self.dip_seed_sum_deg = 0.0;
                    self.dip_seed_count = 0;
                    self.reference_confirmed = false;
                    self.innovation_paused = true;
                    self.consecutive_rejections = 0;
                    self.reseeds += 1;
                }
            }
        }
        verdict
    }

    fn track_norm(&mut self, n: f64) {
        let w = self.smoothing();
        self.reference_norm_mg = Some(match self.reference_norm_mg {
            Some(r) => r + w * (n - r),
            None => n,
        });
    }

    fn track_dip(&mut self, dip_deg: f64) {
        match self.reference_dip_deg {
            Some(r) => self.reference_dip_deg = Some(r + self.smoothing() * (dip_deg - r)),
            None => {
                self.dip_seed_sum_deg += dip_deg;
                self.dip_seed_count += 1;
                if self.dip_seed_count >= self.readings_in(Self::DIP_SEED_S) {
                    self.reference_dip_deg =
                        Some(self.dip_seed_sum_deg / f64::from(self.dip_seed_count));
                }
            }
        }
    }

    fn count_rejection(&mut self, reason: MagRejection) {
        self.rejections += 1;
        self.consecutive_rejections = self.consecutive_rejections.saturating_add(1);
        self.last_rejection = Some(reason);
    }

    fn classify_basic(&self, m: &Vector3<f64>) -> Result<f64, MagRejection> {
        let n = m.norm();
        if !n.is_finite() || n == 0.0 {
            return Err(MagRejection::Zero);
        }
        let limit = Self::SATURATION_FRACTION * self.full_scale_mg;
        if m.iter().any(|c| c.abs() >= limit) {
            return Err(MagRejection::Saturated);
        }
        Ok(n)
    }

    fn norm_ok(&self, n: f64, tolerance: f64) -> bool {
        match self.reference_norm_mg {
            Some(r) => ((n - r) / r).abs() <= tolerance,
            None => (Self::MIN_NORM_MG..=Self::MAX_NORM_MG).contains(&n),
        }
    }

    fn classify(&self, m: &Vector3<f64>) -> Result<(), MagRejection> {
        let n = self.classify_basic(m)?;
        if self.norm_ok(n, Self::TOLERANCE) {
            Ok(())
        } else {
            Err(MagRejection::NormOutOfRange)
        }
    }

    fn classify_full(&self, m: &Vector3<f64>, context: &MagContext) -> Result<(), MagRejection> {
        let n = self.classify_basic(m)?;
        if !self.norm_ok(n, Self::NORM_TOLERANCE) {
            return Err(MagRejection::NormOutOfRange);
        }
        let dip = MagObservation::new(m, context.up_sensor.as_ref()).and_then(|o| o.dip_deg);
        if let (Some(reference), Some(dip)) = (self.reference_dip_deg, dip)
            && (dip - reference).abs() > Self::DIP_TOLERANCE_DEG
        {
            return Err(MagRejection::DipOutOfRange);
        }
        if !self.innovation_paused
            && context
                .heading_innovation_deg
                .is_some_and(|h| h.abs() > Self::HEADING_TOLERANCE_DEG)
        {
            return Err(MagRejection::HeadingInnovation);
        }
        Ok(())
    }

    /// The current reference norm, mG, once set.
    pub fn reference_norm_mg(&self) -> Option<f64> {
        self.reference_norm_mg
    }

    /// The current reference dip, degrees, once seeded (full test only).
    pub fn reference_dip_deg(&self) -> Option<f64> {
        self.reference_dip_deg
    }

    /// Readings rejected so far.
    pub fn rejections(&self) -> u64 {
        self.rejections
    }

    /// Whether the other IMU has seen the reference's field too (see the type's doc).
    pub fn reference_confirmed(&self) -> bool {
        self.reference_confirmed
    }

    /// Times the reference restarted on the current field after a run of rejections.
    pub fn reseeds(&self) -> u64 {
        self.reseeds
    }

    /// Rejections in a row up to the last reading (0 if it was used).
    pub fn consecutive_rejections(&self) -> u32 {
        self.consecutive_rejections
    }

    /// Why the most recent rejected reading was rejected, if any was.
    pub fn last_rejection(&self) -> Option<MagRejection> {
        self.last_rejection
    }
}

/// Orientation tracker for one IMU: feed it that IMU's samples in arrival order.
///
/// - The magnetometer is mapped from the firmware's axes to the sensor axes with the profile's
///   [`crate::MagAxisMapping`], loses the hard-iron residue found so far ([`MagResidue`], fed
///   with the still windows of the accelerometer offset estimate), then passes the full test of
///   a [`MagGate`]
///   ([`MagGate::check_in_context`]: norm, dip, heading innovation); a rejected reading means an
///   IMU-only update for that sample (the heading comes from the gyro meanwhile), and is counted.
///   The gravity direction for the dip is the accelerometer's when it reads within
///   [`ImuTracker::ACCEL_NEAR_1G`] of 1 g, otherwise the current estimate's. The innovation is
///   the smaller of those against the previous estimate and against it propagated by this
///   sample's gyro, less what the filter's lag can explain; it is tested once the heading has
///   come from the magnetometer, and only while the sensor turns slowly
///   ([`ImuTracker::INNOVATION_MAX_STEP_DEG`]), so that fast turns do not look like
///   disturbances.
/// - [`ImuTracker::push_with_peer`] also passes the other IMU's latest [`MagObservation`], which
///   tells a local disturbance (the two disagree) from a changed room (they agree) when deciding
///   to re-seed the gate. When the gate's reference becomes confirmed (the other IMU sees the same
///   field), the filter is told ([`OrientationFilter::accept_new_field`]): VQF, which keeps a
///   field reference of its own, would otherwise refuse the room's field for up to a minute more
///   after a disturbed start. `bench startup --cases 200 --score sensors`, cases whose
///   disturbance leaves: settled by the end 86 % → 99 %, error after 30 s 18.3° → 13.2°; BROAD
///   through the tracker unchanged with no peer, and with an undisturbed trial as the peer
///   (`bench broad --tracker --peer 02_undisturbed`) 3.03° → 2.76° at 22 Hz, 2.24° → 2.07°
///   native; `bench sim --seeds 6`, rows over the targets: disturbed at start-up 245 → 241,
///   after the mounting calibration 252 → 256, others within a row.
/// - dt is the loop period measured from the receive times ([`SampleClock`]): notifications
///   that arrive in bursts do not make the steps uneven. After frames of this IMU were lost
///   ([`ImuTracker::note_lost_frames`]), the step spans them. The period measured so far (the
///   profile's `fallback_dt_s`, 0.045 s for the glove, before any) is used instead when the
///   times cannot give it: for the first sample (where it is unused anyway: the first sample
///   initialises), when a time is not finite, when time went back, when it stood still before a
///   period was measured, and when the gap exceeds [`MAX_DT_S`]. Each such case is counted in
///   [`ImuTracker::dt_fallbacks`]. After a gap longer than [`MAX_DT_S`] the filter
///   re-initialises from the reading (counted in [`ImuTracker::reinitialisations`]) when its
///   magnetometer passes the gate and the reading disagrees with the estimate carried over the
///   gap by one step (tilt by more than [`ImuTracker::GAP_TILT_DEG`] or heading by more than
///   [`ImuTracker::GAP_HEADING_DEG`]): the frames were lost while the sensor moved. When they
///   agree, a stalled receiver held the frames back and now hands them over, one period apart,
///   and the estimate is kept with what the filter had learnt (bias, field references).
pub struct ImuTracker {
    config: FilterConfig,
    filter: Box<dyn OrientationFilter>,
    profile: DeviceProfile,
    gate: MagGate,
    heading_from_mag: bool,
    recent_turn_deg: f64,
    last_observation: Option<MagObservation>,
    field_heading_6d_rad: Option<f64>,
    clock: SampleClock,
    accel_offset: Option<AccelOffset>,
    /// The magnetometer's hard-iron residue, from the accelerometer estimate's still windows.
    mag_residue: Option<MagResidue>,
    lost_frames: u32,
    last_step_s: f64,
    dt_fallbacks: u64,
    reinitialisations: u64,
    samples: u64,
}

impl std::fmt::Debug for ImuTracker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ImuTracker")
            .field("config", &self.config)
            .field("orientation", &self.filter.orientation())
            .field("gate", &self.gate)
            .field("period_s", &self.clock.period_s())
            .field("dt_fallbacks", &self.dt_fallbacks)
            .field("samples", &self.samples)
            .finish()
    }
}

impl ImuTracker {
    /// A tracker running the given filter for an IMU of the given device.
    pub fn new(config: FilterConfig, profile: DeviceProfile) -> Self {
        ImuTracker {
            config,
            filter: config.build(),
            gate: MagGate::new(profile.mag_full_scale_mg),
            profile,
            heading_from_mag: false,
            recent_turn_deg: 0.0,
            last_observation: None,
            field_heading_6d_rad: None,
            clock: SampleClock::new(profile.fallback_dt_s),
            accel_offset: Some(AccelOffset::new()),
            mag_residue: Some(MagResidue::new()),
            lost_frames: 0,
            last_step_s: profile.fallback_dt_s,
            dt_fallbacks: 0,
            reinitialisations: 0,
            samples: 0,
        }
    }

    /// Largest deviation of the accelerometer's norm from 1 g for it to give the gravity
    /// direction of the dip test, g.
    pub const ACCEL_NEAR_1G: f64 = 0.1;

    /// After a long gap, a reading whose gravity direction is further than this from the
    /// estimate's restarts the filter, degrees. Small: a dropout during slow motion moves the
    /// segment by little (a 13° turn across the browser tests' 1.5 s dropout went unseen at
    /// 20°), and a restart costs less than a stale estimate.
    pub const GAP_TILT_DEG: f64 = 5.0;

    /// After a long gap, a reading whose field heading is further than this from the estimate's
    /// restarts the filter, degrees (as [`ImuTracker::GAP_TILT_DEG`]).
    pub const GAP_HEADING_DEG: f64 = 5.0;

    /// The heading innovation is tested only while the sensor turns by at most this much per
    /// sample (this one, and the ones before with a memory fading by 15% a sample), degrees: 2° is
    /// ≈ 44 °/s at 22 Hz.
    pub const INNOVATION_MAX_STEP_DEG: f64 = 2.0;

    /// Per-sample decay of the remembered rotation that widens the innovation tolerance.
    const TURN_MEMORY: f64 = 0.85;

    /// Processes one sample and returns the new orientation (sensor → earth, NWU).
    pub fn push(&mut self, s: &ImuSample) -> UnitQuaternion<f64> {
        self.push_with_peer(s, None)
    }

    /// [`ImuTracker::push`], knowing the other IMU's latest magnetometer observation
    /// ([`ImuTracker::mag_observation`] of its tracker), which the gate uses to tell a local
    /// disturbance from a changed room.
    pub fn push_with_peer(
        &mut self,
        s: &ImuSample,
        peer: Option<MagObservation>,
    ) -> UnitQuaternion<f64> {
        let lost_before = self.lost_frames;
        let (dt, long_gap) = self.next_dt(s.t_s);
        let sensor_mag = self.profile.mag_axes.to_sensor_axes(s.mag_mg);
        let corrected;
        let s = match &mut self.accel_offset {
            Some(estimate) => {
                let still = estimate.push_with_mag(
                    &s.accel_g,
                    &s.gyro_dps,
                    Some(&sensor_mag),
                    dt,
                    lost_before,
                );
                if let (Some(mean), Some(residue)) = (still, &mut self.mag_residue) {
                    residue.push_still(&mean, estimate);
                }
                corrected = ImuSample {
                    accel_g: estimate.correct(&s.accel_g),
                    ..*s
                };
                &corrected
            }
            None => s,
        };
        let mag = match &self.mag_residue {
            Some(residue) => residue.correct(&sensor_mag),
            None => sensor_mag,
        };
        // The reading before the gate (used or not).
        let raw_mag = mag;
        let step_deg = (dps_to_rad_s(s.gyro_dps) * dt).norm().to_degrees();
        let step_deg = if step_deg.is_finite() {
            step_deg
        } else {
            f64::INFINITY
        };
        // The filter's lead after a fast turn takes several samples to settle.
        self.recent_turn_deg = step_deg.max(Self::TURN_MEMORY * self.recent_turn_deg);
        let mut context = self.context(s, &mag, dt, peer);
        if long_gap {
            // The prediction across a dropout is meaningless: judge the field on norm and dip only.
            context.heading_innovation_deg = None;
        }
        self.last_observation = MagObservation::new(&mag, context.up_sensor.as_ref());
        let confirmed = self.gate.reference_confirmed();
        let mag = self
            .gate
            .check_in_context(&mag, &context, dt)
            .ok()
            .map(|()| mag);
        if !confirmed && self.gate.reference_confirmed() {
            // Both IMUs see this field: it is the room's. A filter that judges readings against
            // a reference of its own must take it too, not refuse it for up to a minute more.
            // (Without that evidence the filter's own, slower acceptance stays in charge.)
            self.filter.accept_new_field();
        }
        if long_gap
            && mag.is_some()
            && self.filter.is_initialised()
            && self.moved_across_the_gap(s, &raw_mag, dt)
        {
            self.filter.reset();
            self.reinitialisations += 1;
        }
        self.samples += 1;
        let q = self.filter.update(s.accel_g, s.gyro_dps, mag, dt);
        if mag.is_some() && self.filter.is_initialised() {
            self.heading_from_mag = true;
        }
        self.field_heading_6d_rad = self.field_heading_6d(&q, &raw_mag);
        q
    }

    /// Whether the reading after a long gap disagrees with the estimate carried over it by this
    /// sample's step: in gravity direction (when the accelerometer reads about 1 g) or in field
    /// heading (once the heading has come from the magnetometer); with neither to compare, it is
    /// taken to disagree, as a dropout is the likelier cause.
    fn moved_across_the_gap(&self, s: &ImuSample, mag: &Vector3<f64>, dt: f64) -> bool {
        let w = dps_to_rad_s(s.gyro_dps) * dt;
        if !w.iter().all(|x| x.is_finite()) {
            return true;
        }
        let q = self.filter.orientation() * UnitQuaternion::from_scaled_axis(w);
        let a = s.accel_g.norm();
        let tilt_deg = (a.is_finite() && (a - 1.0).abs() <= Self::ACCEL_NEAR_1G)
            .then(|| (q.inverse() * Vector3::z()).angle(&s.accel_g).to_degrees());
        let h = q * mag;
        let heading_deg = (self.heading_from_mag && h.x.hypot(h.y) > 0.05 * h.norm())
            .then(|| h.y.atan2(h.x).to_degrees().abs());
        match (tilt_deg, heading_deg) {
            (None, None) => true,
            (tilt, heading) => {
                tilt.is_some_and(|t| t > Self::GAP_TILT_DEG)
                    || heading.is_some_and(|h| h > Self::GAP_HEADING_DEG)
            }
        }
    }

    /// What the gate needs besides the reading: gravity direction, heading innovation, peer.
    fn context(
        &self,
        s: &ImuSample,
        mag: &Vector3<f64>,
        dt: f64,
        peer: Option<MagObservation>,
    ) -> MagContext {
        let initialised = self.filter.is_initialised();
        let previous = initialised.then(|| self.filter.orientation());
        // The estimate advanced by this sample's rotation.
        let predicted = previous.map(|q| {
            let w = dps_to_rad_s(s.gyro_dps) * dt;
            if w.iter().all(|x| x.is_finite()) {
                q * UnitQuaternion::from_scaled_axis(w)
            } else {
                q
            }
        });
        let a = s.accel_g.norm();
        let up_sensor = if a.is_finite() && (a - 1.0).abs() <= Self::ACCEL_NEAR_1G {
            Some(s.accel_g)
        } else {
            predicted.map(|q| q.inverse() * Vector3::z())
        };
        let innovation = |q: UnitQuaternion<f64>| {
            let h = q * mag;
            let horizontal = h.x.hypot(h.y);
            // Near a magnetic pole the horizontal part carries no heading.
            (horizontal.is_finite() && horizontal > 0.05 * h.norm())
                .then(|| h.y.atan2(h.x).to_degrees())
        };
        // The filters correct the previous estimate against the new reading, so in steady
        // rotation they lead the truth by up to a step and the previous estimate matches the
        // reading; when a rotation starts, the propagated one does; when it stops or reverses,
        // neither quite does. A lag of θ turns the field's horizontal direction by up to
        // θ·(1 + tan dip). So the smaller of the two innovations counts, less that, and only
        // while the sensor turns slowly (in fast motion the dip and norm tests remain).
        let turn_deg = self.recent_turn_deg;
        let heading_innovation_deg = match (previous, predicted) {
            (Some(p), Some(q))
                if self.heading_from_mag && turn_deg <= Self::INNOVATION_MAX_STEP_DEG =>
            {
                match (innovation(p), innovation(q)) {
                    (Some(x), Some(y)) => Some(if x.abs() <= y.abs() { x } else { y }),
                    (x, y) => x.or(y),
                }
            }
            _ => None,
        }
        .map(|h| h.signum() * (h.abs() - 3.0 * turn_deg).max(0.0));
        MagContext {
            up_sensor,
            heading_innovation_deg,
            peer,
        }
    }

    /// The step for this sample, and whether a gap longer than [`MAX_DT_S`] preceded it.
    fn next_dt(&mut self, t_s: f64) -> (f64, bool) {
        let step = self.clock.step(t_s, std::mem::take(&mut self.lost_frames));
        if step.fallback && self.samples > 0 {
            self.dt_fallbacks += 1;
        }
        self.last_step_s = step.dt_s;
        (step.dt_s, step.long_gap)
    }

    /// The step the last sample was integrated over, seconds (the profile's fallback before
    /// any): the time since the sample before by the sample clock.
    pub fn last_step_s(&self) -> f64 {
        self.last_step_s
    }

    /// Says that a frame of this IMU was lost (the stream's structure shows it, e.g. two frames
    /// of the other IMU in a row): the next sample's step spans it.
    pub fn note_lost_frames(&mut self, frames: u32) {
        self.lost_frames = self.lost_frames.saturating_add(frames);
    }

    /// The current orientation (sensor → earth, NWU); identity before the first usable sample.
    pub fn orientation(&self) -> UnitQuaternion<f64> {
        self.filter.orientation()
    }

    /// The heading of a reading's horizontal part in the filter's 6D frame (its 9D frame turned
    /// back by the heading offset), radians counter-clockwise from that frame's x; `None` without
    /// a heading offset, or when the reading has hardly any horizontal part.
    fn field_heading_6d(&self, q: &UnitQuaternion<f64>, mag: &Vector3<f64>) -> Option<f64> {
        let offset = self.filter.heading_offset_rad()?;
        let h = q * mag;
        let horizontal = h.x.hypot(h.y);
        (horizontal.is_finite() && horizontal > 0.05 * h.norm()).then(|| h.y.atan2(h.x) - offset)
    }

    /// The latest magnetometer reading's heading in the filter's 6D frame (used or not by the
    /// filter), radians: two IMUs in the same field differ by their 6D frames' relative heading
    /// ([`crate::wrist::FieldPair`]). `None` for filters without a heading offset, before a
    /// reading, or for a near-vertical field.
    pub fn field_heading_6d_rad(&self) -> Option<f64> {
        self.field_heading_6d_rad
    }

    /// The filter's heading offset ([`super::OrientationFilter::heading_offset_rad`]).
    pub fn heading_offset_rad(&self) -> Option<f64> {
        self.filter.heading_offset_rad()
    }

    /// The filter's strapdown and inclination correction
    /// ([`super::OrientationFilter::strapdown_split`]).
    pub fn strapdown_split(&self) -> Option<super::StrapdownSplit> {
        self.filter.strapdown_split()
    }

    /// Magnetometer readings rejected so far (each gave an IMU-only update).
    pub fn mag_rejections(&self) -> u64 {
        self.gate.rejections()
    }

    /// The latest magnetometer reading's strength and dip (whether it was used or not), for the
    /// other IMU's [`ImuTracker::push_with_peer`]; `None` before a non-zero reading.
    pub fn mag_observation(&self) -> Option<MagObservation> {
        self.last_observation
    }

    /// The magnetometer gate: references, rejection counts and reasons.
    pub fn mag_gate(&self) -> &MagGate {
        &self.gate
    }

    /// Samples after the first whose dt was replaced by the fallback.
    pub fn dt_fallbacks(&self) -> u64 {
        self.dt_fallbacks
    }

    /// Times the filter started again from a reading after a gap longer than [`MAX_DT_S`].
    pub fn reinitialisations(&self) -> u64 {
        self.reinitialisations
    }

    /// Samples processed.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// The filter configuration in use.
    pub fn config(&self) -> FilterConfig {
        self.config
    }

    /// Whether the accelerometer offset is estimated from still poses and taken off the readings
    /// ([`super::accel_offset`]); on by default. Turning it off forgets the estimate.
    pub fn set_accel_offset_estimation(&mut self, on: bool) {
        if on != self.accel_offset.is_some() {
            self.accel_offset = on.then(AccelOffset::new);
        }
    }

    /// Whether the magnetometer's hard-iron residue is estimated from still poses and taken off
    /// the readings ([`super::mag_residue`]; it needs the accelerometer offset's still windows);
    /// on by default. Turning it off forgets the estimate.
    pub fn set_mag_residue_estimation(&mut self, on: bool) {
        if on != self.mag_residue.is_some() {
            self.mag_residue = on.then(MagResidue::new);
        }
    }

    /// Stops the hard-iron residue estimation; the estimate so far stays in use
    /// ([`MagResidue::freeze`]).
    pub fn freeze_mag_residue(&mut self) {
        if let Some(residue) = &mut self.mag_residue {
            residue.freeze();
        }
    }

    /// Whether [`ImuTracker::freeze_mag_residue`] stopped the estimation.
    pub fn mag_residue_frozen(&self) -> bool {
        self.mag_residue.as_ref().is_some_and(MagResidue::is_frozen)
    }

    /// Forgets the hard-iron residue estimate ([`MagResidue::forget`]): the glove's `cal` has
    /// stored a new bias for this IMU's magnetometer.
    pub fn forget_mag_residue(&mut self) {
        if let Some(residue) = &mut self.mag_residue {
            residue.forget();
        }
    }

    /// The hard-iron residue taken off the magnetometer's readings, mG (sensor axes); `None`
    /// before an estimate or when it is not estimated.
    pub fn mag_residue_mg(&self) -> Option<Vector3<f64>> {
        self.mag_residue.as_ref().and_then(MagResidue::estimate_mg)
    }

    /// The accelerometer offset taken off the readings, g (sensor axes); `None` when it is not
    /// estimated.
    pub fn accel_offset_g(&self) -> Option<Vector3<f64>> {
        self.accel_offset.as_ref().map(AccelOffset::offset_g)
    }

    /// Whether the offset estimate has a still pose with up along `up_sensor` (sensor axes,
    /// [`AccelOffset::seen_up`]); false when it is not estimated.
    pub fn accel_seen_up(&self, up_sensor: &Vector3<f64>) -> bool {
        self.accel_offset
            .as_ref()
            .is_some_and(|a| a.seen_up(up_sensor))
    }

    /// [`AccelOffset::still_strength_error_g`] of the estimate; `None` when it is not estimated.
    pub fn still_strength_error_g(&self) -> Option<f64> {
        self.accel_offset
            .as_ref()
            .and_then(AccelOffset::still_strength_error_g)
    }

    /// Starts over: the next sample initialises the filter; counters, the magnetometer
    /// reference, the accelerometer offset and the magnetometer residue are cleared.
    pub fn reset(&mut self) {
        let (offset, residue) = (self.accel_offset.is_some(), self.mag_residue.is_some());
        *self = ImuTracker::new(self.config, self.profile);
        self.set_accel_offset_estimation(offset);
        self.set_mag_residue_estimation(residue);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The glove's step.
    const DT: f64 = 1.0 / 22.0;

    #[test]
    fn gate_accepts_earth_field_and_rejects_the_rest() {
        let mut g = MagGate::new(48_000.0);
        assert_eq!(g.check(&Vector3::zeros(), DT), Err(MagRejection::Zero));
        assert_eq!(
            g.check(&Vector3::new(f64::NAN, 1.0, 1.0), DT),
            Err(MagRejection::Zero)
        );
        assert_eq!(
            g.check(&Vector3::new(48_000.0, 0.0, 0.0), DT),
            Err(MagRejection::Saturated)
        );
        // 50 mG: too weak to be the Earth's field, cannot seed the reference.
        assert_eq!(
            g.check(&Vector3::new(50.0, 0.0, 0.0), DT),
            Err(MagRejection::NormOutOfRange)
        );
        assert!(g.reference_norm_mg().is_none());
        assert_eq!(g.check(&Vector3::new(300.0, 0.0, -400.0), DT), Ok(()));
        assert_eq!(g.reference_norm_mg(), Some(500.0));
        // A magnet nearby doubles the norm.
        assert_eq!(
            g.check(&Vector3::new(600.0, 0.0, -800.0), DT),
            Err(MagRejection::NormOutOfRange)
        );
        assert_eq!(g.check(&Vector3::new(0.0, 450.0, -200.0), DT), Ok(()));
        assert_eq!(g.rejections(), 5);
    }

    #[test]
    fn gate_reseeds_after_a_lasting_change() {
        let mut g = MagGate::new(48_000.0);
        assert_eq!(g.check(&Vector3::new(500.0, 0.0, 0.0), DT), Ok(()));
        let moved = Vector3::new(0.0, 900.0, 0.0);
        for _ in 0..g.readings_in(MagGate::RESEED_AFTER_S) {
            assert_eq!(g.check(&moved, DT), Err(MagRejection::NormOutOfRange));
        }
        assert_eq!(g.reference_norm_mg(), Some(900.0));
        assert_eq!(g.check(&moved, DT), Ok(()));
    }

    /// A 480 mG field with 60° dip seen by a sensor lying flat (up = +z), turned about the
    /// vertical by `heading_deg` and tilted toward the vertical to `dip_deg`.
    fn field(dip_deg: f64, heading_deg: f64) -> Vector3<f64> {
        let (d, h) = (dip_deg.to_radians(), heading_deg.to_radians());
        Vector3::new(d.cos() * h.cos(), d.cos() * h.sin(), -d.sin()) * 480.0
    }

    fn flat(peer: Option<MagObservation>) -> MagContext {
        MagContext {
            up_sensor: Some(Vector3::z()),
            heading_innovation_deg: None,
            peer,
        }
    }

    #[test]
    fn observation_measures_norm_and_dip() {
        let o = MagObservation::new(&field(60.0, 30.0), Some(&(Vector3::z() * 0.98))).unwrap();
        assert!((o.norm_mg - 480.0).abs() < 1e-9);
        assert!((o.dip_deg.unwrap() - 60.0).abs() < 1e-9);
        assert_eq!(MagObservation::new(&Vector3::zeros(), None), None);
        assert_eq!(
            MagObservation::new(&field(60.0, 0.0), None)
                .unwrap()
                .dip_deg,
            None
        );
        let other = MagObservation::new(&field(45.0, 0.0), Some(&Vector3::z())).unwrap();
        assert!(!o.agrees_with(&other));
        assert!(o.agrees_with(&MagObservation {
            dip_deg: None,
            ..other
        }));
    }

    #[test]
    fn gate_durations_are_seconds_whatever_the_rate() {
        // At 40 Hz a lasting change is re-seeded after 5 s as at 22 Hz: 200 readings, not 110.
        let mut g = MagGate::new(48_000.0);
        assert_eq!(g.check(&Vector3::new(500.0, 0.0, 0.0), 0.025), Ok(()));
        assert_eq!(g.readings_in(MagGate::RESEED_AFTER_S), 200);
        let moved = Vector3::new(0.0, 900.0, 0.0);
        for _ in 0..199 {
            assert_eq!(g.check(&moved, 0.025), Err(MagRejection::NormOutOfRange));
        }
        assert_eq!(
            g.reference_norm_mg(),
            Some(500.0),
            "not yet after 110 readings"
        );
        assert_eq!(g.check(&moved, 0.025), Err(MagRejection::NormOutOfRange));
        assert_eq!(g.reference_norm_mg(), Some(900.0));
        // A gap is not the rate; nonsense steps leave it alone.
        for dt in [2.0, f64::NAN, -1.0, 0.0] {
            g.check(&moved, dt).unwrap();
        }
        assert_eq!(g.readings_in(1.0), 40);
    }

    #[test]
    fn full_test_rejects_a_turned_field_of_unchanged_strength() {
        let mut g = MagGate::new(48_000.0);
        for k in 0..g.readings_in(MagGate::DIP_SEED_S) {
            // A little noise on the dip while the reference is seeded.
            let dip = 60.0 + if k % 2 == 0 { 0.5 } else { -0.5 };
            assert_eq!(
                g.check_in_context(&field(dip, 0.0), &flat(None), DT),
                Ok(())
            );
        }
        assert!((g.reference_dip_deg().unwrap() - 60.0).abs() < 1e-9);
        // Same strength, heading unchanged, dip 15° off: only the dip test sees it, and the
        // norm-only test would let it through.
        let turned = field(45.0, 0.0);
        assert_eq!(
            g.check_in_context(&turned, &flat(None), DT),
            Err(MagRejection::DipOutOfRange)
        );
        assert_eq!(g.clone().check(&turned, DT), Ok(()));
        assert_eq!(g.last_rejection(), Some(MagRejection::DipOutOfRange));
        // Within the tolerance it is used.
        assert_eq!(
            g.check_in_context(&field(55.0, 0.0), &flat(None), DT),
            Ok(())
        );
        // A 20% stronger field passes the norm-only band but not the tighter one.
        let stronger = field(60.0, 0.0) * 1.2;
        assert_eq!(
            g.check_in_context(&stronger, &flat(None), DT),
            Err(MagRejection::NormOutOfRange)
        );
        // The heading innovation test.
        let context = MagContext {
            heading_innovation_deg: Some(25.0),
            ..flat(None)
        };
        assert_eq!(
            g.check_in_context(&field(60.0, 25.0), &context, DT),
            Err(MagRejection::HeadingInnovation)
        );
        assert_eq!(g.rejections(), 3);
        assert_eq!(g.consecutive_rejections(), 2);
    }

    #[test]
    fn full_test_reseeds_early_when_the_other_imu_agrees_and_late_when_it_does_not() {
        let seed = |g: &mut MagGate| {
            for _ in 0..g.readings_in(MagGate::DIP_SEED_S) {
                assert_eq!(
                    g.check_in_context(&field(60.0, 0.0), &flat(None), DT),
                    Ok(())
                );
            }
        };
        let moved = field(40.0, 0.0);
        let moved_seen = MagObservation::new(&moved, Some(&Vector3::z()));
        let still_seen = MagObservation::new(&field(60.0, 0.0), Some(&Vector3::z()));

        // Another room: both IMUs see the new dip, the reference restarts after RESEED_AFTER_S.
        let mut g = MagGate::new(48_000.0);
        seed(&mut g);
        for _ in 0..g.readings_in(MagGate::RESEED_AFTER_S) {
            assert_eq!(
                g.check_in_context(&moved, &flat(moved_seen), DT),
                Err(MagRejection::DipOutOfRange)
            );
        }
        assert!((g.reference_dip_deg().unwrap() - 40.0).abs() < 1e-9);
        assert_eq!(g.check_in_context(&moved, &flat(moved_seen), DT), Ok(()));

        // A local disturbance: the other IMU still sees the old field, which it saw with this
        // one before; the gate holds out.
        let mut g = MagGate::new(48_000.0);
        seed(&mut g);
        // One agreeing reading is a coincidence, a second of them the room's field.
        for k in 0..g.readings_in(MagGate::CONFIRM_S) {
            assert!(!g.reference_confirmed(), "after {k} readings");
            assert_eq!(
                g.check_in_context(&field(60.0, 0.0), &flat(still_seen), DT),
                Ok(())
            );
        }
        assert!(g.reference_confirmed());
        for _ in 0..g.readings_in(MagGate::RESEED_LOCAL_AFTER_S) - 1 {
            assert_eq!(
                g.check_in_context(&moved, &flat(still_seen), DT),
                Err(MagRejection::DipOutOfRange)
            );
        }
        assert!((g.reference_dip_deg().unwrap() - 60.0).abs() < 1e-9);
        // ...but not for ever.
        assert!(g.check_in_context(&moved, &flat(still_seen), DT).is_err());
        assert!((g.reference_dip_deg().unwrap() - 40.0).abs() < 1e-9);
        assert_eq!(g.check_in_context(&moved, &flat(still_seen), DT), Ok(()));

        // The same disturbance while the other IMU has never seen this one's reference field:
        // that reference may be the disturbance itself, and is re-seeded as any other.
        let mut g = MagGate::new(48_000.0);
        seed(&mut g);
        for _ in 0..g.readings_in(MagGate::RESEED_AFTER_S) {
            assert_eq!(
                g.check_in_context(
                    &moved,
                    &flat(still_seen.map(|o| MagObservation {
                        norm_mg: 1.3 * o.norm_mg,
                        ..o
                    })),
                    DT
                ),
                Err(MagRejection::DipOutOfRange)
            );
        }
        assert!((g.reference_dip_deg().unwrap() - 40.0).abs() < 1e-9);

        // After a re-seed the innovation test waits until the heading has come back.
        let drifted = MagContext {
            heading_innovation_deg: Some(30.0),
            ..flat(None)
        };
        assert_eq!(g.check_in_context(&moved, &drifted, DT), Ok(()));
        let settled = MagContext {
            heading_innovation_deg: Some(2.0),
            ..flat(None)
        };
        assert_eq!(g.check_in_context(&moved, &settled, DT), Ok(()));
        assert_eq!(
            g.check_in_context(&moved, &drifted, DT),
            Err(MagRejection::HeadingInnovation)
        );
    }
}
