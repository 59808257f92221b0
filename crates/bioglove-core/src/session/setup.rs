//! What an evaluation is set up with: the movements, their targets, patient, limb and placement.

use serde::{Deserialize, Serialize};

// The session's own imports and types (this is one module split across files).
#[allow(unused_imports)]
use super::*;

/// One of the six wrist movements.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Movement {
    /// Palm toward the volar forearm.
    Flexion,
    /// Back of the hand toward the dorsal forearm.
    Extension,
    /// Palm turning down from thumb-up.
    Pronation,
    /// Palm turning up from thumb-up.
    Supination,
    /// Hand toward the thumb.
    RadialDeviation,
    /// Hand toward the little finger.
    UlnarDeviation,
}

impl Movement {
    /// All six, in the order of the record's fields.
    pub const ALL: [Movement; 6] = [
        Movement::Flexion,
        Movement::Extension,
        Movement::Pronation,
        Movement::Supination,
        Movement::RadialDeviation,
        Movement::UlnarDeviation,
    ];
}

/// The normal ranges used as targets for "% of target" (thesis §2.2.1, SPEC §4), degrees.
///
/// Pronation and supination have a normal range of 80–90°; the default target is the middle, 85°.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Targets {
    /// Flexion target, default 80°.
    pub flexion_deg: f64,
    /// Extension target, default 70°.
    pub extension_deg: f64,
    /// Pronation target, default 85°.
    pub pronation_deg: f64,
    /// Supination target, default 85°.
    pub supination_deg: f64,
    /// Radial deviation target, default 20°.
    pub radial_deg: f64,
    /// Ulnar deviation target, default 30°.
    pub ulnar_deg: f64,
}

impl Default for Targets {
    fn default() -> Self {
        Targets {
            flexion_deg: 80.0,
            extension_deg: 70.0,
            pronation_deg: 85.0,
            supination_deg: 85.0,
            radial_deg: 20.0,
            ulnar_deg: 30.0,
        }
    }
}

impl Targets {
    /// The target of a movement, degrees.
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

    /// `value / target × 100`.
    pub fn percent(&self, movement: Movement, value_deg: f64) -> f64 {
        value_deg / self.of(movement) * 100.0
    }

    /// Every target must be a finite number of degrees in (0, 360].
    pub fn validate(&self) -> Result<(), SessionError> {
        match Movement::ALL.into_iter().find(|&m| {
            let t = self.of(m);
            !(t.is_finite() && t > 0.0 && t <= 360.0)
        }) {
            Some(m) => Err(SessionError::InvalidTarget(m)),
            None => Ok(()),
        }
    }
}

/// What the evaluation dialog sets up (thesis §3.5.3): patient, limb, sensor placement, plus the
/// angle method, the filter and the targets.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvaluationSetup {
    /// Patient identifier; it also names the raw log file, so it must be usable in a file name.
    pub patient_id: String,
    /// The limb evaluated.
    pub limb: Limb,
    /// Where the hand IMU sits.
    pub placement: Placement,
    /// Which wrist-angle method drives the values and maxima.
    pub method: AngleMethod,
    /// The orientation filter of both IMUs.
    pub filter: FilterConfig,
    /// Targets for "% of target".
    pub targets: Targets,
    /// The glove's hardware facts.
    pub profile: DeviceProfile,
    /// Each IMU's mount found by the mounting calibration ([`crate::wrist::mounting`]); `None`:
    /// the nominal mounts of the placement.
    #[serde(default)]
    pub mounting_calibration: Option<MountingCalibration>,
    /// Whether each IMU's accelerometer offset is estimated from its still poses
    /// ([`crate::fusion::accel_offset`]); off only to compare with the readings as sent.
    #[serde(default = "on")]
    pub estimate_accel_offset: bool,
    /// Whether each IMU's magnetometer hard-iron residue is estimated from still poses in many
    /// directions ([`crate::fusion::mag_residue`]; needs the accelerometer offset's); off only
    /// to compare.
    #[serde(default = "on")]
    pub estimate_mag_residue: bool,
}

fn on() -> bool {
    true
}

impl EvaluationSetup {
    /// A setup with the default method, filter, targets and the glove's profile.
    pub fn new(patient_id: impl Into<String>, limb: Limb, placement: Placement) -> Self {
        EvaluationSetup {
            patient_id: patient_id.into(),
            limb,
            placement,
            method: AngleMethod::default(),
            filter: FilterConfig::default(),
            targets: Targets::default(),
            profile: DeviceProfile::GLOVE,
            mounting_calibration: None,
            estimate_accel_offset: true,
            estimate_mag_residue: true,
        }
    }
}
