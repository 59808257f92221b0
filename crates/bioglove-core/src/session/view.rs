//! What the session shows: measurement toggles, maxima, live values, warnings and counters.

use serde::{Deserialize, Serialize};

// The session's own imports and types (this is one module split across files).
#[allow(unused_imports)]
use super::*;

/// The measurement buttons.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Pair {
    /// Flexion / extension.
    FlexionExtension,
    /// Pronation / supination.
    PronationSupination,
    /// Radial / ulnar deviation.
    RadialUlnar,
    /// Rigidity improvement.
    Rigidity,
}

impl Pair {
    /// All four buttons.
    pub const ALL: [Pair; 4] = [
        Pair::FlexionExtension,
        Pair::PronationSupination,
        Pair::RadialUlnar,
        Pair::Rigidity,
    ];

    pub(super) const fn index(self) -> usize {
        match self {
            Pair::FlexionExtension => 0,
            Pair::PronationSupination => 1,
            Pair::RadialUlnar => 2,
            Pair::Rigidity => 3,
        }
    }

    /// The two movements of an angle pair (positive side first); `None` for rigidity.
    pub const fn movements(self) -> Option<(Movement, Movement)> {
        match self {
            Pair::FlexionExtension => Some((Movement::Flexion, Movement::Extension)),
            Pair::PronationSupination => Some((Movement::Pronation, Movement::Supination)),
            Pair::RadialUlnar => Some((Movement::UlnarDeviation, Movement::RadialDeviation)),
            Pair::Rigidity => None,
        }
    }
}

/// What a measurement button shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PairMode {
    /// Live values; maxima accumulate.
    #[default]
    Live,
    /// The maxima, frozen.
    Maximum,
}

/// The running maxima, non-negative.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Maxima {
    /// Largest flexion, degrees.
    pub flexion_deg: f64,
    /// Largest extension, degrees.
    pub extension_deg: f64,
    /// Largest pronation, degrees.
    pub pronation_deg: f64,
    /// Largest supination, degrees.
    pub supination_deg: f64,
    /// Largest radial deviation, degrees.
    pub radial_deg: f64,
    /// Largest ulnar deviation, degrees.
    pub ulnar_deg: f64,
    /// Best rigidity improvement of a completed window, % (0, or 35–80).
    pub rigidity_improvement_percent: f64,
}

impl Maxima {
    /// The maximum of a movement, degrees.
    pub fn of(&self, movement: Movement) -> f64 {
        match movement {
            Movement::Flexion => self.flexion_deg,
            Movement::Extension => self.extension_deg,
            Movement::Pronation => self.pronation_deg,
            Movement::Supination => self.supination_deg,
            Movement::RadialDeviation => self.radial_deg,
            Movement::UlnarDeviation => self.ulnar_deg,
        }
    }

    pub(super) fn update(&mut self, pair: Pair, signed_deg: f64) {
        let (pos, neg) = match pair {
            Pair::FlexionExtension => (&mut self.flexion_deg, &mut self.extension_deg),
            Pair::PronationSupination => (&mut self.pronation_deg, &mut self.supination_deg),
            Pair::RadialUlnar => (&mut self.ulnar_deg, &mut self.radial_deg),
            Pair::Rigidity => return,
        };
        if signed_deg > 0.0 {
            *pos = pos.max(signed_deg);
        } else if signed_deg < 0.0 {
            *neg = neg.max(-signed_deg);
        }
    }

    pub(super) fn clear(&mut self, pair: Pair) {
        match pair {
            Pair::FlexionExtension => (self.flexion_deg, self.extension_deg) = (0.0, 0.0),
            Pair::PronationSupination => (self.pronation_deg, self.supination_deg) = (0.0, 0.0),
            Pair::RadialUlnar => (self.ulnar_deg, self.radial_deg) = (0.0, 0.0),
            Pair::Rigidity => self.rigidity_improvement_percent = 0.0,
        }
    }
}

/// One side of an angle pair as displayed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SideView {
    /// The movement.
    pub movement: Movement,
    /// Live magnitude (0 when the angle is on the other side) or the maximum, degrees.
    pub value_deg: f64,
    /// `value / target × 100`.
    pub percent_of_target: f64,
}

/// An angle pair as displayed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PairView {
    /// Which pair.
    pub pair: Pair,
    /// Live or maximum.
    pub mode: PairMode,
    /// The positive side (flexion, pronation, ulnar deviation).
    pub positive: SideView,
    /// The negative side (extension, supination, radial deviation).
    pub negative: SideView,
}

/// The rigidity measurement as displayed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RigidityView {
    /// Live (last window) or maximum.
    pub mode: PairMode,
    /// The last completed window's improvement (live) or the best one (maximum), %; `None` live
    /// before the first window.
    pub improvement_percent: Option<f64>,
    /// Samples gathered toward the next window.
    pub pending_samples: usize,
}

/// Everything the evaluation screen shows.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LiveView {
    /// The selected method's angles of the last pair, if one was computed.
    pub angles: Option<WristAngles>,
    /// The default method's full output for the last pair.
    pub anatomical: Option<AnatomicalOutput>,
    /// The thesis method's output for the last pair.
    pub thesis: Option<ThesisOutput>,
    /// Flexion / extension.
    pub flexion_extension: PairView,
    /// Pronation / supination.
    pub pronation_supination: PairView,
    /// Radial / ulnar deviation.
    pub radial_ulnar: PairView,
    /// Rigidity.
    pub rigidity: RigidityView,
}

/// Least difference of a still IMU's gravity from 1 g for [`Warning::AccelerometerOffset`], g.
pub const GRAVITY_WARNING_G: f64 = 0.05;

/// A condition the clinician should know about now.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "warning", rename_all = "snake_case")]
pub enum Warning {
    /// Thesis method: the arm roll is outside the bands where its gravity-based pronation holds
    /// (60° < |roll| < 120°); pronation values may be inconsistent.
    PronationArmRollOutOfRange,
    /// Default method: the forearm is near vertical, so the heading of the pronation reference
    /// is held from earlier (`Held`) or was assumed (`Assumed`: pronation counts from the pose
    /// the forearm had when it came near vertical).
    PronationForearmNearVertical {
        /// Where the heading came from.
        heading: HeadingSource,
    },
    /// Thesis method: a pitch is beyond ±80°, flexion and deviation come from the relative
    /// quaternion.
    GimbalLock,
    /// Frames were lost in the last [`DROP_WARNING_S`] seconds.
    FramesDropped {
        /// Frames lost since the start.
        total: u64,
    },
    /// The magnetometer of an IMU was rejected in the last [`DROP_WARNING_S`] seconds (a magnet or
    /// steel nearby: field strength, dip or heading implausible, see
    /// [`crate::fusion::MagGate`]); headings rely on the gyroscope meanwhile.
    MagneticDisturbance {
        /// Which IMU.
        imu: ImuId,
    },
    /// Default method: the relative heading of hand and forearm has not been confirmed yet, by
    /// a field that is the same at both IMUs or by the wrist's constraint
    /// ([`super::EvaluationSession::relative_heading_trusted`]); flexion and deviation may be
    /// off until then. Flexing and deviating the wrist lets the constraint find it.
    RelativeHeadingUnconfirmed,
    /// An IMU held still reads gravity more than [`GRAVITY_WARNING_G`] off 1 g once the offset
    /// the session estimates is taken off ([`crate::fusion::accel_offset`]): the glove was far
    /// from level when it was switched on (its at-rest calibration took the tilt for an offset),
    /// and that IMU's tilt is off by as much. Switching it on again lying flat cures it.
    AccelerometerOffset {
        /// Which IMU.
        imu: ImuId,
        /// The strength's difference from 1 g, percent.
        strength_off_pct: i64,
    },
    /// Samples with NaN or infinite values were refused.
    SamplesRejected {
        /// Samples refused since the start.
        total: u64,
    },
}

/// Counters since the start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct SessionStats {
    /// Samples accepted, hand IMU.
    pub hand_samples: u64,
    /// Samples accepted, arm IMU.
    pub arm_samples: u64,
    /// Hand+arm pairs for which angles were computed.
    pub pairs: u64,
    /// Frames inferred lost from the hand/arm alternation.
    pub dropped_frames: u64,
    /// Samples refused for NaN or infinite values.
    pub rejected_samples: u64,
    /// Samples whose receive time went back; logged at the previous time.
    pub clock_went_back: u64,
    /// Calibration answers seen.
    pub acks: u64,
    /// Hand frames not paired with the next arm frame because it came more than
    /// [`MAX_PAIR_GAP_S`] later (a dropout between them).
    pub stale_pairs: u64,
}
