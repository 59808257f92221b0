//! The glove check: both IMUs held still in six poses, so that the accelerometer offset estimate
//! ([`crate::fusion::accel_offset`]) sees gravity along both ends of each sensor's three axes.
//!
//! The glove's power-on calibration takes the board's tilt on the table for an offset (up to
//! about 35 mg across z for 2°). The estimate finds it from still poses, but only along the
//! directions gravity has taken in each IMU's axes during the session: an evaluation whose forearm
//! stays horizontal never shows the part along the forearm, which tilts it by as much in the
//! plane of flexion or deviation. Six still poses before the measurements show every direction
//! (`bioglove bench sim --seeds 6 --still-poses`: rows over the targets in ideal conditions
//! 287 → 160 of 594, after the mounting calibration 249 → 150). The check only reports what the
//! estimate has seen; any still moment of the session counts, before or during the evaluation.
//! Once the forearm's part is complete, the anatomical method also trusts the filter's later
//! tilt for the pose a vertical forearm's heading was taken from (`wrist::anatomical`). The same
//! poses show each magnetometer's hard-iron residue ([`crate::fusion::mag_residue`]; with it
//! 160 → 79 and 150 → 123), which a mounting calibration started afterwards no longer changes.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::profile::Limb;
use crate::wrist::limb_sign;

/// A pose of the glove check, with the forearm and hand in line (wrist straight).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CheckPose {
    /// Forearm horizontal, thumb up.
    ThumbUp,
    /// Forearm horizontal, palm up.
    PalmUp,
    /// Forearm vertical, fingers up.
    FingersUp,
    /// Forearm vertical, fingers down (the arm hanging).
    FingersDown,
    /// Forearm horizontal, palm down.
    PalmDown,
    /// Forearm horizontal, thumb down.
    ThumbDown,
}

impl CheckPose {
    /// The six, in the order the page lists them.
    pub const ALL: [CheckPose; 6] = [
        CheckPose::ThumbUp,
        CheckPose::PalmUp,
        CheckPose::FingersUp,
        CheckPose::FingersDown,
        CheckPose::PalmDown,
        CheckPose::ThumbDown,
    ];

    /// Its name in the session's JSON (`thumb_up`, …).
    pub fn name(self) -> &'static str {
        match self {
            CheckPose::ThumbUp => "thumb_up",
            CheckPose::PalmUp => "palm_up",
            CheckPose::FingersUp => "fingers_up",
            CheckPose::FingersDown => "fingers_down",
            CheckPose::PalmDown => "palm_down",
            CheckPose::ThumbDown => "thumb_down",
        }
    }

    /// The upward direction in the segments' axes in this pose (y distal, z dorsal, x = y × z:
    /// thumb-up the radial side is up, which is −x on the right limb and +x on the left).
    pub fn up_in_segment(self, limb: Limb) -> Vector3<f64> {
        let s = limb_sign(limb);
        match self {
            CheckPose::ThumbUp => Vector3::x() * s,
            CheckPose::ThumbDown => Vector3::x() * -s,
            CheckPose::PalmDown => Vector3::z(),
            CheckPose::PalmUp => -Vector3::z(),
            CheckPose::FingersUp => Vector3::y(),
            CheckPose::FingersDown => -Vector3::y(),
        }
    }
}

impl std::fmt::Display for CheckPose {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            CheckPose::ThumbUp => "Thumb up, forearm level",
            CheckPose::PalmUp => "Palm up, forearm level",
            CheckPose::FingersUp => "Fingers up, forearm upright",
            CheckPose::FingersDown => "Fingers down, arm hanging",
            CheckPose::PalmDown => "Palm down, forearm level",
            CheckPose::ThumbDown => "Thumb down, forearm level",
        })
    }
}

/// Whether each IMU has been seen still in one pose of the check.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct PoseSeen {
    /// The pose.
    pub pose: CheckPose,
    /// The hand IMU was.
    pub hand: bool,
    /// The forearm IMU was.
    pub arm: bool,
}

/// Whether each IMU's magnetometer residue has been found ([`crate::fusion::mag_residue`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct CompassCorrected {
    /// The hand IMU's.
    pub hand: bool,
    /// The forearm IMU's.
    pub arm: bool,
    /// A mounting calibration has started: the residues stay as they were then, found or not.
    pub ended: bool,
}

/// Where the glove check stands ([`super::EvaluationSession::glove_check`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct GloveCheck {
    /// The six poses, in [`CheckPose::ALL`]'s order.
    pub poses: [PoseSeen; 6],
    /// Both IMUs were seen still in all six.
    pub complete: bool,
    /// Whose hard-iron residue the poses showed since the glove's last `cal`: not where the field
    /// differed from pose to pose (metal nearby), nor after a mounting calibration had started.
    pub compass_corrected: CompassCorrected,
}

impl GloveCheck {
    /// The check from whether each IMU was seen in each pose, and whose compass is corrected.
    pub fn from_seen(
        seen: impl Fn(CheckPose) -> (bool, bool),
        compass_corrected: CompassCorrected,
    ) -> GloveCheck {
        let poses = CheckPose::ALL.map(|pose| {
            let (hand, arm) = seen(pose);
            PoseSeen { pose, hand, arm }
        });
        GloveCheck {
            complete: poses.iter().all(|p| p.hand && p.arm),
            poses,
            compass_corrected,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_six_poses_point_up_along_both_ends_of_each_axis() {
        for limb in [Limb::Left, Limb::Right] {
            let ups: Vec<Vector3<f64>> = CheckPose::ALL
                .iter()
                .map(|p| p.up_in_segment(limb))
                .collect();
            for axis in [Vector3::x(), Vector3::y(), Vector3::z()] {
                for sign in [1.0, -1.0] {
                    let n = ups.iter().filter(|u| **u == axis * sign).count();
                    assert_eq!(n, 1, "{limb:?} {axis:?} × {sign}");
                }
            }
        }
        // Thumb up the radial side is up: x down on the right limb, up on the left.
        assert_eq!(CheckPose::ThumbUp.up_in_segment(Limb::Right), -Vector3::x());
        assert_eq!(CheckPose::ThumbUp.up_in_segment(Limb::Left), Vector3::x());
    }

    #[test]
    fn names_are_the_json_ones() {
        for pose in CheckPose::ALL {
            assert_eq!(serde_json::to_value(pose).unwrap(), pose.name());
        }
    }

    #[test]
    fn complete_only_with_both_imus_in_every_pose() {
        let all = GloveCheck::from_seen(|_| (true, true), CompassCorrected::default());
        assert!(all.complete);
        let no_hand_fingers_down = GloveCheck::from_seen(
            |p| (p != CheckPose::FingersDown, true),
            CompassCorrected::default(),
        );
        assert!(!no_hand_fingers_down.complete);
        assert_eq!(no_hand_fingers_down.poses[3].pose, CheckPose::FingersDown);
        assert!(!no_hand_fingers_down.poses[3].hand && no_hand_fingers_down.poses[3].arm);
    }
}
