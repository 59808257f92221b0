//! Measurement quality marks: what a clinician needs to judge how far to trust the angles of an
//! evaluation, computed by the session and carried in the finished evaluation.

use serde::{Deserialize, Serialize};

use super::GloveCheck;

/// Quality marks of an evaluation (or of the part of it recorded so far). Field names are stable:
/// they are what the server stores and the API returns.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct QualityMarks {
    /// Share of the magnetometer readings of both IMUs that were rejected as disturbed, 0…1
    /// (the heading came from the gyro, or for the wrist from the joint constraint, meanwhile).
    pub field_rejected_share: f64,
    /// Share of the measured wrist poses whose relative heading of the two IMUs came from the
    /// wrist's kinematic constraint and the gyros instead of the magnetometers, 0…1.
    pub relative_heading_held_share: f64,
    /// Share of the measured wrist poses whose relative heading of the two IMUs had not yet been
    /// confirmed, neither by a field both IMUs saw alike nor by the wrist's kinematic constraint
    /// (a start in a disturbed field, before informative motion), 0…1: those angles may be off by
    /// any amount. Absent in marks recorded before it existed (read as 0).
    #[serde(default)]
    pub relative_heading_unconfirmed_share: f64,
    /// Share of the measured wrist poses recorded while an IMU held still read gravity more than
    /// [`super::GRAVITY_WARNING_G`] off 1 g after the session's offset estimate (the page's
    /// [`super::Warning::AccelerometerOffset`]), 0…1: the glove was switched on far from level,
    /// its at-rest calibration took the tilt for an offset, and that IMU's tilt, and so the
    /// angles, may be off by a few degrees. Absent in marks recorded before it existed (read as 0).
    #[serde(default)]
    pub accelerometer_offset_share: f64,
    /// Frames of one IMU lost between two of the other (the glove sends hand, arm, hand, …).
    pub frames_dropped: u64,
    /// Share of the frames expected that were lost, 0…1.
    pub frames_dropped_share: f64,
    /// Whether a mounting (sensor-to-segment) calibration was used.
    pub mounting_calibrated: bool,
    /// Share of the measured wrist poses whose pronation reference heading was held because the
    /// forearm was near vertical, 0…1.
    pub heading_held_share: f64,
    /// Estimated uncertainty (one standard deviation) of the wrist angles, degrees; see
    /// `angle_uncertainty_deg` in this module.
    pub angle_uncertainty_deg: f64,
    /// Whether both IMUs had been seen still in all six poses of the glove check
    /// ([`super::GloveCheck`]): the accelerometer offset the glove's power-on calibration leaves
    /// was estimated in every direction, not only in the postures measured. Absent in marks
    /// recorded before it existed (read as false).
    #[serde(default)]
    pub glove_checked: bool,
}

/// The counts the marks are computed from.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct QualityCounts {
    /// Magnetometer readings seen, both IMUs.
    pub mag_readings: u64,
    /// Of which rejected.
    pub mag_rejected: u64,
    /// Frames received, both IMUs.
    pub frames: u64,
    /// Frames lost.
    pub frames_dropped: u64,
    /// Wrist poses computed.
    pub pairs: u64,
    /// Of which with a held pronation heading.
    pub heading_held_pairs: u64,
    /// Of which with the relative heading held ([`crate::wrist::RelativeHeadingGuard`]).
    pub guard_held_pairs: u64,
    /// Of which with the relative heading not yet confirmed.
    pub guard_unconfirmed_pairs: u64,
    /// Of which recorded while an IMU's still gravity was off 1 g beyond the warning.
    pub accel_offset_pairs: u64,
    /// Longest run of rejected magnetometer readings of one IMU, seconds.
    pub longest_rejection_s: f64,
}

/// Uncertainty of the wrist angles on an ideal, calibrated glove at 22 Hz, degrees (1σ): the
/// order of the default method's overall RMSE on `bioglove bench sim`'s ideal condition (with
/// the glove check, `--still-poses`).
pub const BASE_UNCERTAINTY_DEG: f64 = 1.0;
/// Added (in quadrature) without a mounting calibration, degrees: a typical glove's IMUs sit a
/// few degrees off their segments' axes, and the angles inherit that.
pub const UNCALIBRATED_MOUNTING_DEG: f64 = 5.0;
/// Gyro heading drift after the glove's at-rest bias calibration, degrees per second: what a
/// rejected field costs the absolute heading (and so pronation) while it lasts.
pub const GYRO_DRIFT_DEG_PER_S: f64 = 0.05;
/// Added (in quadrature) for pronation measured against a held heading, degrees, scaled by the
/// share of poses where that happened.
pub const HELD_HEADING_DEG: f64 = 10.0;
/// Added (in quadrature) for wrist angles measured with an unconfirmed relative heading, degrees,
/// scaled by the share of poses where that happened: the relative heading of a start in a
/// disturbed field can be off by up to 180°; 30° is the order of the errors seen in
/// `bench startup` before confirmation.
pub const UNCONFIRMED_RELATIVE_HEADING_DEG: f64 = 30.0;
/// Added (in quadrature) for wrist angles measured with an accelerometer offset beyond the
/// warning, degrees, scaled by the share of poses where that happened: a still gravity 5 % off
/// 1 g means an offset of at least 50 mg, whose part across gravity tilts the IMU by up to
/// asin(0.05) ≈ 3°.
pub const ACCELEROMETER_OFFSET_DEG: f64 = 3.0;

/// Added (in quadrature) without the glove check ([`super::GloveCheck`]): the offset the glove's
/// power-on calibration leaves in each accelerometer is then known only along the directions
/// the evaluation turned that IMU to, and tilts it by up to a couple of degrees in the others;
/// the hard iron `cal` left in each magnetometer is not known at all
/// ([`crate::fusion::mag_residue`]) and turns its heading by a few degrees.
/// `bench sim --seeds 6` against `--still-poses`, away from the vertical forearm's scenarios:
/// the RMS of the default method's overall RMSE is 2.28° without the check and 0.80° with it in
/// ideal conditions (√(2.28² − 0.80²) ≈ 2.1°), 1.48° and 0.88° after the mounting calibration
/// (1.2°); 1.7° lies between.
pub const UNCHECKED_GLOVE_DEG: f64 = 1.7;

/// Added (in quadrature) after a glove check that did not correct both compasses
/// ([`super::CompassCorrected`]: the field changed between the poses, or the mounting calibration
/// came first): the magnetometers' hard-iron residue stays. The same figures with
/// `--still-poses --no-mag-residue`: 1.41° in ideal conditions (√(1.41² − 0.80²) ≈ 1.2°), 0.98°
/// after the mounting calibration (0.4°), whose neutral pose measures part of it; 0.8° lies
/// between.
pub const UNCORRECTED_COMPASS_DEG: f64 = 0.8;

/// An a-priori estimate of the angle uncertainty from the counts: the independent sources
/// (base accuracy, an uncalibrated mounting, no glove check or one without both compasses, gyro
/// drift over the longest rejected-field run, a held pronation heading weighted by its share, an
/// unconfirmed relative heading weighted by its share, an accelerometer offset beyond the warning
/// weighted by its share, and lost frames weighted by theirs) added in quadrature. It is a figure
/// to compare evaluations by, not a measured error.
pub(crate) fn angle_uncertainty_deg(
    counts: &QualityCounts,
    mounting_calibrated: bool,
    check: &GloveCheck,
) -> f64 {
    let mounting = if mounting_calibrated {
        0.0
    } else {
        UNCALIBRATED_MOUNTING_DEG
    };
    let compass = check.compass_corrected;
    let unchecked = match (check.complete, compass.hand && compass.arm) {
        (false, _) => UNCHECKED_GLOVE_DEG,
        (true, false) => UNCORRECTED_COMPASS_DEG,
        (true, true) => 0.0,
    };
    let drift = GYRO_DRIFT_DEG_PER_S * counts.longest_rejection_s;
    let held = HELD_HEADING_DEG * share(counts.heading_held_pairs, counts.pairs);
    let unconfirmed =
        UNCONFIRMED_RELATIVE_HEADING_DEG * share(counts.guard_unconfirmed_pairs, counts.pairs);
    let accel_offset = ACCELEROMETER_OFFSET_DEG * share(counts.accel_offset_pairs, counts.pairs);
    // A lost frame is a missed pose, not a wrong one; many of them mean a poor link whose
    // variable steps cost the filters accuracy.
    let dropped = BASE_UNCERTAINTY_DEG * share(counts.frames_dropped, counts.frames) * 10.0;
    [
        BASE_UNCERTAINTY_DEG,
        mounting,
        unchecked,
        drift,
        held,
        unconfirmed,
        accel_offset,
        dropped,
    ]
    .iter()
    .map(|x| x * x)
    .sum::<f64>()
    .sqrt()
}

/// `part / whole`, 0 when there is no whole.
pub(crate) fn share(part: u64, whole: u64) -> f64 {
    if whole == 0 {
        0.0
    } else {
        part as f64 / whole as f64
    }
}

impl QualityMarks {
    pub(crate) fn from_counts(
        counts: &QualityCounts,
        mounting_calibrated: bool,
        check: &GloveCheck,
    ) -> Self {
        QualityMarks {
            field_rejected_share: share(counts.mag_rejected, counts.mag_readings),
            relative_heading_held_share: share(counts.guard_held_pairs, counts.pairs),
            relative_heading_unconfirmed_share: share(counts.guard_unconfirmed_pairs, counts.pairs),
            accelerometer_offset_share: share(counts.accel_offset_pairs, counts.pairs),
            frames_dropped: counts.frames_dropped,
            frames_dropped_share: share(
                counts.frames_dropped,
                counts.frames + counts.frames_dropped,
            ),
            mounting_calibrated,
            heading_held_share: share(counts.heading_held_pairs, counts.pairs),
            angle_uncertainty_deg: angle_uncertainty_deg(counts, mounting_calibrated, check),
            glove_checked: check.complete,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::session::CompassCorrected;

    #[test]
    fn marks_from_counts_and_uncertainty_grows_with_each_source() {
        // A glove check done or not, its compasses corrected or not.
        let check = |complete: bool, compass: bool| {
            GloveCheck::from_seen(
                |_| (complete, complete),
                CompassCorrected {
                    hand: compass,
                    arm: compass,
                    ended: false,
                },
            )
        };
        let (done, undone, uncorrected) =
            (check(true, true), check(false, false), check(true, false));
        let clean = QualityCounts {
            mag_readings: 1000,
            frames: 1000,
            pairs: 500,
            ..QualityCounts::default()
        };
        let calibrated = QualityMarks::from_counts(&clean, true, &done);
        assert_eq!(calibrated.field_rejected_share, 0.0);
        assert!((calibrated.angle_uncertainty_deg - BASE_UNCERTAINTY_DEG).abs() < 1e-12);
        let uncalibrated = QualityMarks::from_counts(&clean, false, &done);
        // Without the glove check, the accelerometers' residue adds its share.
        let unchecked = QualityMarks::from_counts(&clean, true, &undone);
        assert!(!unchecked.glove_checked && calibrated.glove_checked);
        let expected = (BASE_UNCERTAINTY_DEG.powi(2) + UNCHECKED_GLOVE_DEG.powi(2)).sqrt();
        assert!((unchecked.angle_uncertainty_deg - expected).abs() < 1e-12);
        // Checked, but with a compass left uncorrected: less than no check.
        let compass = QualityMarks::from_counts(&clean, true, &uncorrected);
        let expected = (BASE_UNCERTAINTY_DEG.powi(2) + UNCORRECTED_COMPASS_DEG.powi(2)).sqrt();
        assert!((compass.angle_uncertainty_deg - expected).abs() < 1e-12);
        assert!(compass.angle_uncertainty_deg < unchecked.angle_uncertainty_deg);
        assert!(uncalibrated.angle_uncertainty_deg > 5.0);
        let disturbed = QualityCounts {
            mag_rejected: 250,
            longest_rejection_s: 60.0,
            heading_held_pairs: 100,
            frames_dropped: 10,
            ..clean
        };
        let m = QualityMarks::from_counts(&disturbed, true, &done);
        let tilted = QualityCounts {
            accel_offset_pairs: 250,
            ..clean
        };
        let t = QualityMarks::from_counts(&tilted, true, &done);
        assert_eq!(t.accelerometer_offset_share, 0.5);
        assert!(t.angle_uncertainty_deg > calibrated.angle_uncertainty_deg + 0.5);
        assert_eq!(m.field_rejected_share, 0.25);
        assert_eq!(m.heading_held_share, 0.2);
        assert_eq!(m.frames_dropped, 10);
        assert!((m.frames_dropped_share - 10.0 / 1010.0).abs() < 1e-12);
        assert!(m.angle_uncertainty_deg > calibrated.angle_uncertainty_deg + 2.0);
        // Stable field names.
        let json = serde_json::to_value(m).unwrap();
        for key in [
            "field_rejected_share",
            "relative_heading_held_share",
            "relative_heading_unconfirmed_share",
            "accelerometer_offset_share",
            "frames_dropped",
            "frames_dropped_share",
            "mounting_calibrated",
            "heading_held_share",
            "angle_uncertainty_deg",
            "glove_checked",
        ] {
            assert!(json.get(key).is_some(), "{key} missing in {json}");
        }
        assert_eq!(serde_json::from_value::<QualityMarks>(json).unwrap(), m);
    }
}
