//! Deep brain stimulation: the stimulation setting tried in one rigidity trial of a surgery
//! session. An upload carrying it is one trial; trials with the same `session_uuid` form the
//! session (one patient, one side).

use crate::problem::FieldError;
use bioglove_core::Limb;
use serde::{Deserialize, Serialize};

/// Amplitude range, mA: 0 up to the largest current clinical stimulators deliver (25.5 mA).
pub const AMPLITUDE_MA: (f64, f64) = (0.0, 25.5);
/// Pulse width range, µs.
pub const PULSE_WIDTH_US: (f64, f64) = (10.0, 1000.0);
/// Frequency range, Hz.
pub const FREQUENCY_HZ: (f64, f64) = (1.0, 1000.0);
/// Depth range, mm, relative to the planned target (negative: above it).
pub const DEPTH_MM: (f64, f64) = (-30.0, 30.0);
/// Highest contact number (leads have up to 16 contacts, numbered from 0).
pub const MAX_CONTACT: u8 = 15;
/// Longest electrode track name (`central`, `anterior`, `lateral`, …).
pub const MAX_TRACK_LEN: usize = 32;

/// The stimulation setting of one rigidity trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct StimulationTrial {
    /// The client's identifier of the surgery session (a UUID), the same for all its trials.
    pub session_uuid: String,
    /// The side operated on, `left` or `right`.
    #[cfg_attr(feature = "openapi", schema(value_type = String, pattern = "^(left|right)$"))]
    pub side: Limb,
    /// The microelectrode track, e.g. `central`: 1 to 32 printable ASCII characters.
    pub electrode_track: String,
    /// Depth relative to the planned target, mm, −30 to 30.
    pub depth_mm: f64,
    /// Contact number, 0 to 15.
    pub contact: u8,
    /// Amplitude, mA, 0 to 25.5.
    pub amplitude_ma: f64,
    /// Pulse width, µs, 10 to 1000.
    pub pulse_width_us: f64,
    /// Frequency, Hz, 1 to 1000.
    pub frequency_hz: f64,
}

impl StimulationTrial {
    /// The problems of its fields, named `{prefix}.{field}`.
    pub fn problems(
        &self,
        prefix: &str,
        uuid_problem: fn(&str) -> Option<String>,
    ) -> Vec<FieldError> {
        let mut out = Vec::new();
        let mut check = |field: &str, problem: Option<String>| {
            if let Some(m) = problem {
                out.push(FieldError::new(format!("{prefix}.{field}"), m));
            }
        };
        check("session_uuid", uuid_problem(&self.session_uuid));
        let t = &self.electrode_track;
        check(
            "electrode_track",
            (t.is_empty() || t.len() > MAX_TRACK_LEN || !t.bytes().all(|b| b.is_ascii_graphic()))
                .then(|| {
                    format!(
                        "must be 1 to {MAX_TRACK_LEN} printable ASCII characters without spaces"
                    )
                }),
        );
        for (field, v, (lo, hi), unit) in [
            ("depth_mm", self.depth_mm, DEPTH_MM, "mm"),
            ("amplitude_ma", self.amplitude_ma, AMPLITUDE_MA, "mA"),
            ("pulse_width_us", self.pulse_width_us, PULSE_WIDTH_US, "µs"),
            ("frequency_hz", self.frequency_hz, FREQUENCY_HZ, "Hz"),
        ] {
            let ok = v.is_finite() && (lo..=hi).contains(&v);
            check(
                field,
                (!ok).then(|| format!("must be between {lo} and {hi} {unit}")),
            );
        }
        check(
            "contact",
            (self.contact > MAX_CONTACT).then(|| format!("must be 0 to {MAX_CONTACT}")),
        );
        out
    }
}
