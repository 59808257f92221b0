//! The quality marks of an evaluation in a clinician's words, with a mark where a value should
//! make the reader doubt the angles: one set of lines for the evaluation page (before the upload),
//! the detail page and the printed report.

use crate::Quality;
use serde::Serialize;

/// A rejected field beyond this share: the absolute heading, and so pronation/supination, ran on
/// the gyros alone for a fifth of the evaluation or more.
pub const FIELD_REJECTED_DOUBT: f64 = 0.20;
/// The hand–forearm heading held by the wrist model beyond this share: a quarter of the poses
/// or more had no magnetic check of the relative heading.
pub const RELATIVE_HEADING_HELD_DOUBT: f64 = 0.25;
/// The hand–forearm heading unconfirmed beyond this share of the poses. Those poses' flexion and
/// deviation may be off by any amount, and a maximum can come from one of them. 5 % is 3 s of a
/// one-minute evaluation, about a still start before the wrist first moves; beyond it a real
/// stretch of the evaluation is in doubt. A judgement, not a measured limit.
pub const RELATIVE_HEADING_UNCONFIRMED_DOUBT: f64 = 0.05;
/// The pronation reference held (forearm near vertical) beyond this share of the poses.
pub const HEADING_HELD_DOUBT: f64 = 0.25;
/// An IMU's still gravity off 1 g beyond the warning for more than this share of the poses: the
/// glove was switched on tilted and stayed so, not one odd still moment (a judgement, as the
/// unconfirmed share's).
pub const ACCELEROMETER_OFFSET_DOUBT: f64 = 0.05;
/// Frames lost beyond this share: a poor Bluetooth link, where a short peak can be missed.
pub const FRAMES_DROPPED_DOUBT: f64 = 0.05;
/// An angle uncertainty beyond this: twice what an uncalibrated mounting alone contributes
/// (about 5°), so something else went wrong too.
pub const UNCERTAINTY_DOUBT_DEG: f64 = 10.0;

/// One mark as shown.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MarkLine {
    /// What it is.
    pub label: &'static str,
    /// Its value in words.
    pub value: String,
    /// Why the reader should doubt the angles, when they should.
    pub doubt: Option<&'static str>,
}

/// A share as a percentage: one decimal under 10 % (so a small share does not read as 0 %),
/// whole percent above.
pub fn percent(share: f64) -> String {
    let p = share * 100.0;
    if p > 0.0 && p < 10.0 {
        format!("{p:.1} %")
    } else {
        format!("{p:.0} %")
    }
}

/// A share of the poses, or that an older client did not record it.
fn share_of_poses(share: Option<f64>) -> String {
    match share {
        Some(v) => format!("{} of the poses", percent(v)),
        None => "not recorded (older client)".into(),
    }
}

/// The lines of `q`, the overall uncertainty first.
pub fn lines(q: &Quality) -> Vec<MarkLine> {
    let doubt = |bad: bool, why: &'static str| bad.then_some(why);
    vec![
        MarkLine {
            label: "Angle uncertainty (estimated, 1 SD)",
            value: format!("± {:.0}°", q.angle_uncertainty_deg),
            doubt: doubt(
                q.angle_uncertainty_deg > UNCERTAINTY_DOUBT_DEG,
                "all angles may be off by more than 10°",
            ),
        },
        MarkLine {
            label: "Mounting calibration",
            value: if q.mounting_calibrated {
                "done".into()
            } else {
                "not done".into()
            },
            doubt: None,
        },
        MarkLine {
            label: "Glove check (six still poses)",
            value: match q.glove_checked {
                Some(true) => "done".into(),
                Some(false) => "not done".into(),
                None => "not recorded (older client)".into(),
            },
            doubt: None,
        },
        MarkLine {
            label: "Magnetic field rejected",
            value: format!("{} of the time", percent(q.field_rejected_share)),
            doubt: doubt(
                q.field_rejected_share > FIELD_REJECTED_DOUBT,
                "pronation and supination may have drifted",
            ),
        },
        MarkLine {
            label: "Hand–forearm heading from the wrist model",
            value: share_of_poses(Some(q.relative_heading_held_share)),
            doubt: doubt(
                q.relative_heading_held_share > RELATIVE_HEADING_HELD_DOUBT,
                "deviation and flexion had no magnetic check",
            ),
        },
        MarkLine {
            label: "Hand–forearm heading unconfirmed",
            value: share_of_poses(q.relative_heading_unconfirmed_share),
            doubt: doubt(
                q.relative_heading_unconfirmed_share
                    .is_some_and(|v| v > RELATIVE_HEADING_UNCONFIRMED_DOUBT),
                "flexion and deviation may be far off",
            ),
        },
        MarkLine {
            label: "Pronation reference held (vertical forearm)",
            value: share_of_poses(Some(q.heading_held_share)),
            doubt: doubt(
                q.heading_held_share > HEADING_HELD_DOUBT,
                "pronation and supination may be off",
            ),
        },
        MarkLine {
            label: "Accelerometer offset (glove switched on tilted)",
            value: share_of_poses(q.accelerometer_offset_share),
            doubt: doubt(
                q.accelerometer_offset_share
                    .is_some_and(|v| v > ACCELEROMETER_OFFSET_DOUBT),
                "all angles may be off by a few degrees",
            ),
        },
        MarkLine {
            label: "Frames lost",
            value: format!("{} ({})", q.frames_dropped, percent(q.frames_dropped_share)),
            doubt: doubt(
                q.frames_dropped_share > FRAMES_DROPPED_DOUBT,
                "a short peak may have been missed",
            ),
        },
    ]
}

/// The marks of an evaluation as the pages show them: `None` when it was stored without marks
/// (the pages then say "not recorded").
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Shown {
    /// The lines.
    pub lines: Vec<MarkLine>,
    /// How many of them carry a doubt mark.
    pub doubts: usize,
}

impl Shown {
    /// The lines of `q` and their doubt count.
    pub fn of(q: &Quality) -> Shown {
        let lines = lines(q);
        let doubts = lines.iter().filter(|l| l.doubt.is_some()).count();
        Shown { lines, doubts }
    }
}

/// What the pages show of `q`.
pub fn shown(q: Option<&Quality>) -> Option<Shown> {
    q.map(Shown::of)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn clean() -> Quality {
        Quality {
            field_rejected_share: 0.12,
            relative_heading_held_share: 0.0,
            relative_heading_unconfirmed_share: Some(0.012),
            accelerometer_offset_share: Some(0.0),
            frames_dropped: 3,
            frames_dropped_share: 0.0015,
            mounting_calibrated: true,
            heading_held_share: 0.0,
            angle_uncertainty_deg: 2.6,
            glove_checked: Some(true),
        }
    }

    #[test]
    fn marks_read_in_words_and_doubts_follow_the_thresholds() {
        let s = shown(Some(&clean())).unwrap();
        assert_eq!(s.doubts, 0);
        let text: Vec<String> = s
            .lines
            .iter()
            .map(|l| format!("{}: {}", l.label, l.value))
            .collect();
        assert_eq!(
            text,
            [
                "Angle uncertainty (estimated, 1 SD): ± 3°",
                "Mounting calibration: done",
                "Glove check (six still poses): done",
                "Magnetic field rejected: 12 % of the time",
                "Hand–forearm heading from the wrist model: 0 % of the poses",
                "Hand–forearm heading unconfirmed: 1.2 % of the poses",
                "Pronation reference held (vertical forearm): 0 % of the poses",
                "Accelerometer offset (glove switched on tilted): 0 % of the poses",
                "Frames lost: 3 (0.1 %)",
            ]
        );
        let bad = Quality {
            field_rejected_share: 0.21,
            relative_heading_held_share: 0.26,
            relative_heading_unconfirmed_share: Some(0.3),
            accelerometer_offset_share: Some(0.4),
            frames_dropped: 80,
            frames_dropped_share: 0.051,
            mounting_calibrated: false,
            heading_held_share: 0.3,
            angle_uncertainty_deg: 10.5,
            glove_checked: Some(false),
        };
        let s = shown(Some(&bad)).unwrap();
        assert_eq!(s.doubts, 7, "every mark over its threshold");
        assert_eq!(s.lines[1].value, "not done");
        assert_eq!(s.lines[2].value, "not done");
        assert_eq!(
            s.lines[5].doubt,
            Some("flexion and deviation may be far off")
        );
        // At the thresholds themselves, no doubt yet.
        let edge = Quality {
            field_rejected_share: FIELD_REJECTED_DOUBT,
            relative_heading_held_share: RELATIVE_HEADING_HELD_DOUBT,
            relative_heading_unconfirmed_share: Some(RELATIVE_HEADING_UNCONFIRMED_DOUBT),
            accelerometer_offset_share: Some(ACCELEROMETER_OFFSET_DOUBT),
            frames_dropped_share: FRAMES_DROPPED_DOUBT,
            heading_held_share: HEADING_HELD_DOUBT,
            angle_uncertainty_deg: UNCERTAINTY_DOUBT_DEG,
            ..bad
        };
        assert_eq!(shown(Some(&edge)).unwrap().doubts, 0);
        // Not recorded by an older client: said so, and not flagged.
        let old = Quality {
            relative_heading_unconfirmed_share: None,
            accelerometer_offset_share: None,
            glove_checked: None,
            ..bad
        };
        let s = shown(Some(&old)).unwrap();
        assert_eq!(s.lines[2].value, "not recorded (older client)");
        assert_eq!(s.lines[5].value, "not recorded (older client)");
        assert_eq!(s.lines[7].value, "not recorded (older client)");
        assert_eq!(
            (s.lines[5].doubt, s.lines[7].doubt, s.doubts),
            (None, None, 5)
        );
        assert_eq!(shown(None), None);
        assert_eq!(percent(0.0), "0 %");
        assert_eq!(percent(0.5), "50 %");
    }
}
