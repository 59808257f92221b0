//! Measurement quality marks of an evaluation as uploaded: what the recording session saw that
//! tells a clinician how far to trust its angles (the core's `QualityMarks`, by the same names).

use crate::problem::FieldError;
use bioglove_core::session::QualityMarks;
use serde::{Deserialize, Serialize};

/// The largest frame count taken: far more than a 6-hour surgery at the glove's 44 frames/s
/// (under a million), and exact in every JSON reader.
pub const MAX_FRAMES_DROPPED: u64 = 1 << 40;
/// The largest angle uncertainty, degrees: no wrist angle can be off by more.
pub const MAX_UNCERTAINTY_DEG: f64 = 180.0;

/// The quality marks of one evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct Quality {
    /// Share of the magnetometer readings rejected as disturbed, 0–1.
    pub field_rejected_share: f64,
    /// Share of the wrist poses whose hand–forearm heading was held by the wrist's kinematic
    /// constraint instead of the magnetometers, 0–1.
    pub relative_heading_held_share: f64,
    /// Share of the wrist poses whose hand–forearm heading had not yet been confirmed, neither
    /// by a field both IMUs saw alike nor by the wrist's kinematic constraint, 0–1: those angles
    /// may be off by any amount. Absent from clients older than this mark: not recorded, which is
    /// not the same as none (0 would claim every pose was confirmed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(feature = "openapi", schema(minimum = 0.0, maximum = 1.0))]
    pub relative_heading_unconfirmed_share: Option<f64>,
    /// Share of the wrist poses recorded while an IMU held still read gravity more than 5 % off
    /// 1 g, 0–1: the glove was switched on far from level, and the tilt, so the angles, may be
    /// off by a few degrees. Absent from clients older than this mark: not recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(feature = "openapi", schema(minimum = 0.0, maximum = 1.0))]
    pub accelerometer_offset_share: Option<f64>,
    /// Frames lost, a count.
    pub frames_dropped: u64,
    /// Share of the expected frames that were lost, 0–1.
    pub frames_dropped_share: f64,
    /// Whether a mounting (sensor-to-segment) calibration was used.
    pub mounting_calibrated: bool,
    /// Share of the wrist poses whose pronation reference heading was held because the forearm
    /// was near vertical, 0–1.
    pub heading_held_share: f64,
    /// Estimated uncertainty (one standard deviation) of the wrist angles, degrees, 0–180.
    pub angle_uncertainty_deg: f64,
    /// Whether both IMUs had been seen still in all six poses of the glove check, so that the
    /// accelerometer offset was estimated in every direction. Absent from clients older than this
    /// mark: not recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub glove_checked: Option<bool>,
}

impl From<QualityMarks> for Quality {
    fn from(q: QualityMarks) -> Self {
        Quality {
            field_rejected_share: q.field_rejected_share,
            relative_heading_held_share: q.relative_heading_held_share,
            relative_heading_unconfirmed_share: Some(q.relative_heading_unconfirmed_share),
            accelerometer_offset_share: Some(q.accelerometer_offset_share),
            frames_dropped: q.frames_dropped,
            frames_dropped_share: q.frames_dropped_share,
            mounting_calibrated: q.mounting_calibrated,
            heading_held_share: q.heading_held_share,
            // The core's a-priori estimate grows with the longest disturbed stretch (a long
            // surgery beside equipment can pass 180°); beyond 180° it says no more, and the
            // upload must not be refused for it.
            angle_uncertainty_deg: q.angle_uncertainty_deg.min(MAX_UNCERTAINTY_DEG),
            glove_checked: Some(q.glove_checked),
        }
    }
}

impl Quality {
    /// The problems of its fields, named `{prefix}.{field}`.
    pub fn problems(&self, prefix: &str) -> Vec<FieldError> {
        let mut out = Vec::new();
        let mut check = |field: &str, ok: bool, message: String| {
            if !ok {
                out.push(FieldError::new(format!("{prefix}.{field}"), message));
            }
        };
        let share = |v: f64| v.is_finite() && (0.0..=1.0).contains(&v);
        for (field, v) in [
            ("field_rejected_share", self.field_rejected_share),
            (
                "relative_heading_held_share",
                self.relative_heading_held_share,
            ),
        ] {
            check(field, share(v), "must be a share between 0 and 1".into());
        }
        for (field, v) in [
            (
                "relative_heading_unconfirmed_share",
                self.relative_heading_unconfirmed_share,
            ),
            (
                "accelerometer_offset_share",
                self.accelerometer_offset_share,
            ),
        ] {
            if let Some(v) = v {
                check(field, share(v), "must be a share between 0 and 1".into());
            }
        }
        check(
            "frames_dropped",
            self.frames_dropped <= MAX_FRAMES_DROPPED,
            format!("must be a count from 0 to {MAX_FRAMES_DROPPED}"),
        );
        check(
            "frames_dropped_share",
            share(self.frames_dropped_share),
            "must be a share between 0 and 1".into(),
        );
        check(
            "heading_held_share",
            share(self.heading_held_share),
            "must be a share between 0 and 1".into(),
        );
        let u = self.angle_uncertainty_deg;
        check(
            "angle_uncertainty_deg",
            u.is_finite() && (0.0..=MAX_UNCERTAINTY_DEG).contains(&u),
            format!("must be between 0 and {MAX_UNCERTAINTY_DEG} degrees"),
        );
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn good() -> Quality {
        Quality {
            field_rejected_share: 0.12,
            relative_heading_held_share: 0.05,
            relative_heading_unconfirmed_share: Some(0.3),
            accelerometer_offset_share: Some(0.02),
            frames_dropped: 3,
            frames_dropped_share: 0.001,
            mounting_calibrated: false,
            heading_held_share: 0.0,
            angle_uncertainty_deg: 5.1,
            glove_checked: Some(true),
        }
    }

    fn failing(q: &Quality) -> Vec<String> {
        q.problems("quality").into_iter().map(|e| e.field).collect()
    }

    #[test]
    fn ranges_are_checked_by_field_and_limits_are_inclusive() {
        assert!(failing(&good()).is_empty());
        let edges = Quality {
            field_rejected_share: 1.0,
            relative_heading_held_share: 0.0,
            relative_heading_unconfirmed_share: Some(1.0),
            accelerometer_offset_share: Some(0.0),
            frames_dropped: MAX_FRAMES_DROPPED,
            frames_dropped_share: 1.0,
            heading_held_share: 1.0,
            angle_uncertainty_deg: 180.0,
            ..good()
        };
        assert!(failing(&edges).is_empty());
        let bad = Quality {
            field_rejected_share: 1.01,
            relative_heading_held_share: f64::NAN,
            relative_heading_unconfirmed_share: Some(-0.01),
            accelerometer_offset_share: Some(1.5),
            frames_dropped: MAX_FRAMES_DROPPED + 1,
            frames_dropped_share: -0.1,
            heading_held_share: f64::INFINITY,
            angle_uncertainty_deg: 180.5,
            ..good()
        };
        assert_eq!(
            failing(&bad),
            [
                "quality.field_rejected_share",
                "quality.relative_heading_held_share",
                "quality.relative_heading_unconfirmed_share",
                "quality.accelerometer_offset_share",
                "quality.frames_dropped",
                "quality.frames_dropped_share",
                "quality.heading_held_share",
                "quality.angle_uncertainty_deg",
            ]
        );
        let negative = Quality {
            angle_uncertainty_deg: -1.0,
            ..good()
        };
        assert_eq!(failing(&negative), ["quality.angle_uncertainty_deg"]);
        for v in [1.000_001, f64::NAN] {
            let q = Quality {
                relative_heading_unconfirmed_share: Some(v),
                ..good()
            };
            assert_eq!(failing(&q), ["quality.relative_heading_unconfirmed_share"]);
            let q = Quality {
                accelerometer_offset_share: Some(v),
                ..good()
            };
            assert_eq!(failing(&q), ["quality.accelerometer_offset_share"]);
        }
    }

    #[test]
    fn an_older_clients_marks_without_the_newer_shares_read_as_not_recorded() {
        let mut json = serde_json::to_value(good()).unwrap();
        assert_eq!(json["relative_heading_unconfirmed_share"], 0.3);
        assert_eq!(json["accelerometer_offset_share"], 0.02);
        assert_eq!(json["glove_checked"], true);
        for newer in [
            "relative_heading_unconfirmed_share",
            "accelerometer_offset_share",
            "glove_checked",
        ] {
            json.as_object_mut().unwrap().remove(newer);
        }
        let old: Quality = serde_json::from_value(json.clone()).unwrap();
        assert_eq!(old.relative_heading_unconfirmed_share, None);
        assert_eq!(old.accelerometer_offset_share, None);
        assert_eq!(old.glove_checked, None);
        assert!(failing(&old).is_empty());
        // Written back as it came, so a retry compares equal.
        assert_eq!(serde_json::to_value(old).unwrap(), json);
    }

    #[test]
    fn unknown_fields_and_negative_counts_are_refused_and_the_core_names_match() {
        let json = serde_json::to_value(good()).unwrap();
        let mut extra = json.clone();
        extra["score"] = 1.into();
        let err = serde_json::from_value::<Quality>(extra).unwrap_err();
        assert!(err.to_string().contains("unknown field `score`"), "{err}");
        let mut negative = json.clone();
        negative["frames_dropped"] = (-1).into();
        assert!(serde_json::from_value::<Quality>(negative).is_err());
        // The core's marks read as the wire's, field for field.
        let core: QualityMarks = serde_json::from_value(json).unwrap();
        assert_eq!(Quality::from(core), good());
        // An estimate past 180° is sent as 180°, so the upload still passes.
        let long = QualityMarks {
            angle_uncertainty_deg: 1080.0,
            ..core
        };
        let q = Quality::from(long);
        assert_eq!(q.angle_uncertainty_deg, MAX_UNCERTAINTY_DEG);
        assert!(failing(&q).is_empty());
    }
}
