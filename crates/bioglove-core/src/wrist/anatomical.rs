//! The default wrist-angle method: anatomical axes, valid in every arm posture.
//!
//! - Flexion/extension and radial/ulnar deviation come from the hand's rotation in the forearm's
//!   frame, `q_rel = q_arm⁻¹ ⊗ q_hand`, decomposed as intrinsic x-z-y (ISB wrist order, see the
//!   [parent module](super)): `q_rel = Rx(−f) ⊗ Rz(s·u) ⊗ Ry(twist)`. Both angles depend only on
//!   where the hand's long axis points in the forearm frame, `y_h = q_rel·ŷ =
//!   (−sin(s·u), cos(s·u)·cos f, −cos(s·u)·sin f)`, so they need neither gravity nor the
//!   magnetometer's heading beyond what the filters already fuse, and a rotation of the whole arm
//!   leaves them unchanged. The decomposition is singular only at 90° of deviation, far outside
//!   the wrist's range (normal ulnar maximum 30°).
//! - Pronation/supination is the forearm's twist about its own long axis away from the neutral
//!   thumb-up forearm at the same heading and elevation: `p = s·twist_y(q_ref⁻¹ ⊗ q_arm)`, with
//!   `q_ref = Rz_earth(h) ⊗ q_neutral(0) ⊗ Rz(−s·e)` built from the forearm axis's heading `h`
//!   and elevation `e`. The twist is taken by swing-twist decomposition, so a reference whose
//!   long axis is slightly off (held heading) still gives the twist about the forearm's own axis.
//! - With the forearm steeper than [`AnatomicalConfig::vertical_threshold_deg`], the heading of
//!   its axis is undefined (exactly vertical) or noisy (the heading error grows as
//!   1/cos e, and it goes one-to-one into pronation). The estimator then holds the last heading
//!   seen outside that zone, or the captured neutral's ([`HeadingSource::Held`]). With neither
//!   (the forearm was near vertical from the start), it latches the heading at which the forearm
//!   has no twist at its first near-vertical pose and holds it ([`HeadingSource::Assumed`]: that
//!   pose reads 0° and later pronation is measured from it). The axis's own heading is not
//!   latched there even when it is defined: an IMU tilted on the forearm by ε moves it by up to
//!   about ε / cos e (27° for 5° at 80° of elevation, 90° at 85°), whereas assuming no twist is
//!   off by the pronation of that first pose only (none from the neutral start). Near vertical
//!   the forearm's heading *is* its pronation, so a held heading is kept in the forearm filter's
//!   magnetometer-free frame where the filter has one
//!   ([`AnatomicalEstimator::estimate_with_offset`]): what the magnetometer corrects while the forearm is vertical (the filter's first heading,
//!   one reading's; a disturbance at the forearm leaving) turns the estimated forearm without a
//!   turn of the forearm, and does not read as pronation; the gyroscope's residual bias about the
//!   vertical does. `bench sim --seeds 6`, rows over the targets: ideal 309 → 295,
//!   `disturbance_at_start` 241 → 227, `inhomogeneous_field` 231 → 217, the others 4 to 14 fewer.
//! - The heading held from the last pose under the threshold carries the filter's tilt error
//!   there, multiplied by tan e. Where the filter gives its strapdown and inclination correction
//!   ([`AnatomicalEstimator::estimate_with_filter`]; the session does after the forearm's glove
//!   check), the heading is taken again from that pose under the filter's latest correction, so
//!   a tilt error the filter settles afterwards leaves the held heading too.
//! - [`AnatomicalEstimator::capture_neutral`] is a one-pose sensor-to-segment calibration: taken
//!   with the forearm thumb-up and the wrist straight, it zeroes the forearm's twist (removing a
//!   band turned on the forearm) and makes the current hand-in-forearm rotation the zero of
//!   flexion and deviation (removing the hand IMU's misalignment relative to the forearm one).

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::model::{VERTICAL_RAD, forearm_reference_rad};
use super::{Segments, WristAngles, WristError, limb_sign, rot_y, twist_about_y, wrap_deg};
use crate::fusion::StrapdownSplit;
use crate::profile::Limb;

/// Settings of the anatomical estimator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AnatomicalConfig {
    /// Above this forearm elevation (absolute, degrees) the heading of the forearm axis is not
    /// trusted and the last valid one is held. Default 75°; must lie in (0°, 90°].
    pub vertical_threshold_deg: f64,
}

impl Default for AnatomicalConfig {
    fn default() -> Self {
        AnatomicalConfig {
            vertical_threshold_deg: 75.0,
        }
    }
}

/// Where the heading used for the neutral pronation reference came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HeadingSource {
    /// From the forearm's long axis, projected on the horizontal plane.
    ForearmAxis,
    /// Held from an earlier sample (or the captured neutral): the forearm is near vertical.
    Held,
    /// No heading was known when the forearm came (almost) vertical: the one at which the forearm
    /// had no twist then was assumed and is held, so pronation counts from that pose.
    Assumed,
}

/// A captured neutral pose (forearm thumb-up, wrist straight), see
/// [`AnatomicalEstimator::capture_neutral`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NeutralReference {
    /// Heading of the forearm at capture, degrees counter-clockwise from north.
    pub heading_deg: f64,
    /// The forearm segment's twist about its long axis (right-handed about y, degrees) at capture,
    /// relative to the ideal thumb-up forearm; removed from later forearm orientations.
    pub arm_twist_deg: f64,
    /// Applied on the right of the hand segment's orientation so that the captured pose has no
    /// flexion or deviation.
    pub hand_correction: UnitQuaternion<f64>,
}

/// What the anatomical estimator returns for one pair of orientations.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AnatomicalOutput {
    /// The three wrist angles.
    pub angles: WristAngles,
    /// Elevation of the forearm axis above the horizontal, degrees in [−90, 90].
    pub forearm_elevation_deg: f64,
    /// True when the forearm is within the vertical threshold of vertical.
    pub near_vertical: bool,
    /// Where the heading of the pronation reference came from.
    pub heading_source: HeadingSource,
}

impl AnatomicalOutput {
    /// True when pronation was measured against a heading taken from the forearm itself away
    /// from vertical; false when it relied on a held heading or none.
    pub fn pronation_reliable(&self) -> bool {
        !self.near_vertical && self.heading_source == HeadingSource::ForearmAxis
    }
}

/// What the forearm's filter tells beside its orientation, for the heading held with the forearm
/// near vertical ([`AnatomicalEstimator::estimate_with_filter`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ForearmFilter {
    /// The filter's heading offset (VQF's δ: its estimate is a magnetometer-free one turned
    /// about the vertical by it), radians.
    pub heading_offset_rad: Option<f64>,
    /// Its magnetometer-free estimate split as `correction ⊗ strapdown`, the strapdown in the
    /// forearm segment's axes (`strapdown ⊗ mount⁻¹`); give it only where the filter's settled
    /// tilt is as good in one pose as in another (see
    /// [`AnatomicalEstimator::estimate_with_filter`]).
    pub split: Option<StrapdownSplit>,
}

/// The default (anatomical) wrist-angle estimator for one limb. It keeps the optional captured
/// neutral and the last valid forearm heading.
#[derive(Debug, Clone, PartialEq)]
pub struct AnatomicalEstimator {
    limb: Limb,
    config: AnatomicalConfig,
    neutral: Option<NeutralReference>,
    /// The held heading, in the forearm filter's magnetometer-free frame: the earth heading less
    /// the filter's heading offset when it was taken
    /// (see [`AnatomicalEstimator::estimate_with_offset`]).
    held_heading_rad: Option<f64>,
    held_is_assumed: bool,
    /// The forearm segment's strapdown at the pose the held heading was taken from, when the
    /// filter gave one: the heading is taken again from it under the filter's latest correction.
    held_strapdown: Option<UnitQuaternion<f64>>,
    /// The forearm filter's heading offset of the latest pair, radians (0 when none is given).
    arm_heading_offset_rad: f64,
}

/// Below this horizontal length of the unit forearm axis, its heading is not computed at all.
const MIN_HORIZONTAL: f64 = 1e-9;

impl AnatomicalEstimator {
    /// An estimator with the default settings and no captured neutral.
    pub fn new(limb: Limb) -> Self {
        AnatomicalEstimator {
            limb,
            config: AnatomicalConfig::default(),
            neutral: None,
            held_heading_rad: None,
            held_is_assumed: false,
            held_strapdown: None,
            arm_heading_offset_rad: 0.0,
        }
    }

    /// An estimator with explicit settings.
    pub fn with_config(limb: Limb, config: AnatomicalConfig) -> Result<Self, WristError> {
        let t = config.vertical_threshold_deg;
        if !(t.is_finite() && t > 0.0 && t <= 90.0) {
            return Err(WristError::InvalidVerticalThreshold);
        }
        Ok(AnatomicalEstimator {
            config,
            ..AnatomicalEstimator::new(limb)
        })
    }

    /// The limb.
    pub fn limb(&self) -> Limb {
        self.limb
    }

    /// The settings.
    pub fn config(&self) -> AnatomicalConfig {
        self.config
    }

    /// The captured neutral, if any.
    pub fn neutral(&self) -> Option<&NeutralReference> {
        self.neutral.as_ref()
    }

    /// Restores a neutral captured earlier (for example after a reconnect).
    pub fn set_neutral_reference(&mut self, neutral: NeutralReference) {
        self.held_heading_rad =
            Some(neutral.heading_deg.to_radians() - self.arm_heading_offset_rad);
        self.held_is_assumed = false;
        self.held_strapdown = None;
        self.neutral = Some(neutral);
    }

    /// Forgets the captured neutral; angles are again measured against the ideal neutral pose.
    pub fn clear_neutral(&mut self) {
        self.neutral = None;
    }

    /// Says that the forearm's filter started afresh (after a dropout), so its heading offset
    /// and magnetometer-free frame are new ones, `new_offset_rad` the new offset: the held
    /// heading keeps its earth heading, taken with the old offset.
    pub fn forearm_filter_restarted(&mut self, new_offset_rad: Option<f64>) {
        let new = new_offset_rad.filter(|d| d.is_finite()).unwrap_or(0.0);
        if let Some(h) = &mut self.held_heading_rad {
            *h += self.arm_heading_offset_rad - new;
        }
        self.arm_heading_offset_rad = new;
        self.held_strapdown = None;
    }

    /// The heading currently held for a near-vertical forearm (earth frame, as of the latest
    /// pair), degrees, if any.
    pub fn held_heading_deg(&self) -> Option<f64> {
        self.held_heading_rad
            .map(|h| wrap_deg((h + self.arm_heading_offset_rad).to_degrees()))
    }

    /// Takes the current pose as neutral: forearm thumb-up (at any elevation), wrist straight.
    ///
    /// Afterwards this pose reads 0° for all three angles. The forearm's twist at capture is
    /// measured against the ideal thumb-up forearm at the heading of its axis; with the forearm
    /// near vertical that heading is taken as the one at which the captured forearm has no twist.
    pub fn capture_neutral(&mut self, segments: &Segments) -> Result<NeutralReference, WristError> {
        check_finite(segments)?;
        let s = limb_sign(self.limb);
        let arm = segments.arm;
        let y = arm * Vector3::y();
        let horizontal = y.x.hypot(y.y);
        let heading = if horizontal > MIN_HORIZONTAL && !self.is_near_vertical(&y) {
            y.y.atan2(y.x)
        } else {
            heading_of_untwisted(s, &arm)
        };
        let elevation = elevation_along(&y, heading);
        let reference = forearm_reference_rad(self.limb, heading, elevation);
        let twist = twist_about_y(&(reference.inverse() * arm));
        let arm_corrected = arm * rot_y(-twist);
        let hand_correction = segments.hand.inverse() * arm_corrected;
        let neutral = NeutralReference {
            heading_deg: heading.to_degrees(),
            arm_twist_deg: twist.to_degrees(),
            hand_correction,
        };
        self.set_neutral_reference(neutral);
        Ok(neutral)
    }

    /// The wrist angles for one pair of segment orientations. Updates the held heading when the
    /// forearm is away from vertical.
    pub fn estimate(&mut self, segments: &Segments) -> Result<AnatomicalOutput, WristError> {
        self.estimate_with_offset(segments, None)
    }

    /// [`AnatomicalEstimator::estimate`] knowing the forearm filter's heading offset (VQF's δ:
    /// its estimate is a magnetometer-free one turned about the vertical by it). The heading held
    /// for a near-vertical forearm is then kept in the magnetometer-free frame: a vertical
    /// forearm's heading is its pronation, and what the magnetometer corrects meanwhile (the
    /// filter's start, a disturbance at the forearm leaving) is not a turn of the forearm.
    /// `None`: the segments' earth frame, as [`AnatomicalEstimator::estimate`].
    pub fn estimate_with_offset(
        &mut self,
        segments: &Segments,
        arm_heading_offset_rad: Option<f64>,
    ) -> Result<AnatomicalOutput, WristError> {
        self.estimate_with_filter(
            segments,
            ForearmFilter {
                heading_offset_rad: arm_heading_offset_rad,
                split: None,
            },
        )
    }

    /// [`AnatomicalEstimator::estimate_with_offset`] knowing also the forearm filter's
    /// strapdown and inclination correction.
    ///
    /// The heading held for a near-vertical forearm is its axis's at the last pose below the
    /// threshold, where an error of the filter's tilt about the horizontal is multiplied by
    /// tan e (3.7 at 75°) into the heading, and from there into pronation. A fast turn just
    /// before leaves such an error (the glove's loop period varies by a few percent and the
    /// gyro's steps are integrated over the nominal one; 2° after the mounting calibration's palm
    /// step), which the accelerometer takes off over a few τ_acc. With the split, the held
    /// heading is taken again at every pair from that pose's strapdown under the filter's latest
    /// correction: that pose as well as the filter knows it now. The correction of a later pose
    /// is only right for the earlier one where the settled tilt does not depend on the pose, that
    /// is once the accelerometer's offset is known in every direction (the session gives the
    /// split after the forearm's glove check): with an offset seen only along some directions the
    /// new pose's own residue moved the heading instead (`bench sim --seeds 6`, after the
    /// mounting calibration: 249 → 259 rows over without the check, 148 → 150 with it, worst
    /// static 6.3° → 4.4°; ideal with the check 168 → 160).
    pub fn estimate_with_filter(
        &mut self,
        segments: &Segments,
        arm_filter: ForearmFilter,
    ) -> Result<AnatomicalOutput, WristError> {
        check_finite(segments)?;
        let offset = arm_filter
            .heading_offset_rad
            .filter(|d| d.is_finite())
            .unwrap_or(0.0);
        self.arm_heading_offset_rad = offset;
        let s = limb_sign(self.limb);
        let (arm, hand) = match &self.neutral {
            Some(n) => (
                segments.arm * rot_y(-n.arm_twist_deg.to_radians()),
                segments.hand * n.hand_correction,
            ),
            None => (segments.arm, segments.hand),
        };

        // Flexion and deviation from the hand's long axis in the forearm frame.
        let y_hand = (arm.inverse() * hand) * Vector3::y();
        let flexion = -y_hand.z.atan2(y_hand.y);
        let ulnar = s * (-y_hand.x).clamp(-1.0, 1.0).asin();

        // Pronation against the neutral forearm at the current heading and elevation.
        let y = arm * Vector3::y();
        let horizontal = y.x.hypot(y.y);
        let near_vertical = self.is_near_vertical(&y);
        let (heading, source) = if !near_vertical && horizontal > MIN_HORIZONTAL {
            let h = y.y.atan2(y.x);
            self.held_heading_rad = Some(h - offset);
            self.held_is_assumed = false;
            self.held_strapdown = arm_filter.split.map(|s| s.strapdown);
            (h, HeadingSource::ForearmAxis)
        } else if let Some(mut held) = self.held_heading_rad {
            if let (Some(then), Some(now)) = (self.held_strapdown, arm_filter.split) {
                // The held pose's axis in the magnetometer-free frame, as the filter knows it now.
                let axis = now.correction * then * Vector3::y();
                if axis.x.hypot(axis.y) > MIN_HORIZONTAL {
                    held = axis.y.atan2(axis.x);
                    self.held_heading_rad = Some(held);
                }
            }
            (
                held + offset,
                if self.held_is_assumed {
                    HeadingSource::Assumed
                } else {
                    HeadingSource::Held
                },
            )
        } else {
            // Near vertical with no heading known: assume no twist now and hold that heading.
            let h = heading_of_untwisted(s, &arm);
            self.held_heading_rad = Some(h - offset);
            self.held_is_assumed = true;
            self.held_strapdown = None;
            (h, HeadingSource::Assumed)
        };
        let elevation = elevation_along(&y, heading);
        let reference = forearm_reference_rad(self.limb, heading, elevation);
        let pronation = s * twist_about_y(&(reference.inverse() * arm));

        Ok(AnatomicalOutput {
            angles: WristAngles {
                flexion_extension_deg: wrap_deg(flexion.to_degrees()),
                radial_ulnar_deg: wrap_deg(ulnar.to_degrees()),
                pronation_supination_deg: wrap_deg(pronation.to_degrees()),
            },
            forearm_elevation_deg: y.z.atan2(horizontal).to_degrees(),
            near_vertical,
            heading_source: source,
        })
    }

    fn is_near_vertical(&self, forearm_axis: &Vector3<f64>) -> bool {
        let elevation = forearm_axis
            .z
            .atan2(forearm_axis.x.hypot(forearm_axis.y))
            .abs();
        // The threshold is inclusive of 90°: a vertical forearm is always "near vertical".
        elevation > self.config.vertical_threshold_deg.to_radians() || elevation >= VERTICAL_RAD
    }
}

/// Elevation of the forearm axis in the vertical plane of a heading, radians in (−π, π]; equal to
/// the ordinary elevation when the heading is the axis's own.
fn elevation_along(axis: &Vector3<f64>, heading_rad: f64) -> f64 {
    let along = axis.x * heading_rad.cos() + axis.y * heading_rad.sin();
    axis.z.atan2(along)
}

/// The heading at which a forearm has no twist: in the thumb-up pose the dorsal axis z is
/// horizontal and the heading direction is `s·(z × up)`.
fn heading_of_untwisted(s: f64, arm: &UnitQuaternion<f64>) -> f64 {
    let z = arm * Vector3::z();
    // z × up = (z.y, −z.x, 0).
    let d = Vector3::new(s * z.y, -s * z.x, 0.0);
    if d.norm() < MIN_HORIZONTAL {
        0.0
    } else {
        d.y.atan2(d.x)
    }
}

fn check_finite(segments: &Segments) -> Result<(), WristError> {
    let finite = |q: &UnitQuaternion<f64>| q.coords.iter().all(|c| c.is_finite());
    if finite(&segments.hand) && finite(&segments.arm) {
        Ok(())
    } else {
        Err(WristError::NonFiniteOrientation)
    }
}
