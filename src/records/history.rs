//! A patient's evaluations over time, per movement: one series per limb, the changes between
//! consecutive evaluations of the same limb and methodology (a change only beyond the minimal
//! detectable change), and one limb as a percentage of the other.

use super::reference;
use crate::db::evaluations::Evaluation;
use crate::domain::{Limb, Measure, Methodology};

/// One value of a series.
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    /// The evaluation it comes from.
    pub evaluation_id: i64,
    /// When it was recorded (UTC ms).
    pub at_ms: i64,
    /// The maximum.
    pub value: f64,
    /// How it was measured.
    pub methodology: Methodology,
}

/// What a difference between two evaluations means.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Larger by more than the minimal detectable change.
    Increased,
    /// Smaller by more than the minimal detectable change.
    Decreased,
    /// Within the minimal detectable change.
    WithinError,
    /// No cited minimal detectable change for this measure: the difference is shown as it is.
    NoMdc,
}

/// The difference between two consecutive evaluations of one limb and methodology.
#[derive(Clone, Debug, PartialEq)]
pub struct Change {
    /// The limb.
    pub limb: Limb,
    /// The methodology both share.
    pub methodology: Methodology,
    /// The earlier value.
    pub from: Point,
    /// The later value.
    pub to: Point,
    /// `to - from`.
    pub delta: f64,
    /// Whether it is a change.
    pub verdict: Verdict,
}

/// One limb's latest value as a percentage of the other's (same methodology).
#[derive(Clone, Debug, PartialEq)]
pub struct Contralateral {
    /// How both were measured.
    pub methodology: Methodology,
    /// Latest left value.
    pub left: f64,
    /// Latest right value.
    pub right: f64,
    /// Left as a percentage of right (`None` when right is 0).
    pub left_of_right_pct: Option<f64>,
}

/// The history of one movement.
#[derive(Clone, Debug)]
pub struct MeasureHistory {
    /// The movement.
    pub measure: Measure,
    /// Left-limb values, oldest first.
    pub left: Vec<Point>,
    /// Right-limb values, oldest first.
    pub right: Vec<Point>,
    /// Changes, oldest first.
    pub changes: Vec<Change>,
    /// The limbs compared, when both were measured the same way.
    pub contralateral: Option<Contralateral>,
}

/// What a difference of `delta` is for `measure`.
pub fn verdict(measure: Measure, delta: f64) -> Verdict {
    match reference::mdc(measure) {
        None => Verdict::NoMdc,
        Some(mdc) if delta > mdc => Verdict::Increased,
        Some(mdc) if delta < -mdc => Verdict::Decreased,
        Some(_) => Verdict::WithinError,
    }
}

/// The history of `measure` over `evals` (any order; discarded ones are left out).
pub fn of_measure(measure: Measure, evals: &[Evaluation]) -> MeasureHistory {
    let mut sorted: Vec<&Evaluation> = evals.iter().filter(|e| !e.discarded).collect();
    sorted.sort_by_key(|e| (e.recorded_at, e.id));
    let points = |limb: Limb| -> Vec<Point> {
        sorted
            .iter()
            .filter(|e| e.limb == limb)
            .filter_map(|e| {
                e.measures[measure].map(|value| Point {
                    evaluation_id: e.id,
                    at_ms: e.recorded_at,
                    value,
                    methodology: e.methodology,
                })
            })
            .collect()
    };
    let (left, right) = (points(Limb::Left), points(Limb::Right));
    let mut changes = Vec::new();
    for (limb, series) in [(Limb::Left, &left), (Limb::Right, &right)] {
        for m in [Methodology::Active, Methodology::Passive] {
            let same: Vec<&Point> = series.iter().filter(|p| p.methodology == m).collect();
            for pair in same.windows(2) {
                let delta = pair[1].value - pair[0].value;
                changes.push(Change {
                    limb,
                    methodology: m,
                    from: pair[0].clone(),
                    to: pair[1].clone(),
                    delta,
                    verdict: verdict(measure, delta),
                });
            }
        }
    }
    changes.sort_by_key(|c| (c.to.at_ms, c.to.evaluation_id));
    // The most recent methodology measured on both sides.
    let contralateral = [Methodology::Active, Methodology::Passive]
        .into_iter()
        .filter_map(|m| {
            let l = left.iter().rfind(|p| p.methodology == m)?;
            let r = right.iter().rfind(|p| p.methodology == m)?;
            Some((l.at_ms.max(r.at_ms), m, l.value, r.value))
        })
        .max_by_key(|c| c.0)
        .map(|(_, methodology, left, right)| Contralateral {
            methodology,
            left,
            right,
            left_of_right_pct: (right != 0.0).then(|| left / right * 100.0),
        });
    MeasureHistory {
        measure,
        left,
        right,
        changes,
        contralateral,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_change_is_one_only_beyond_the_mdc() {
        let mdc = reference::MDC_DEG;
        assert_eq!(verdict(Measure::Flexion, mdc + 0.5), Verdict::Increased);
        assert_eq!(verdict(Measure::Flexion, -(mdc + 0.5)), Verdict::Decreased);
        assert_eq!(verdict(Measure::Flexion, mdc - 0.5), Verdict::WithinError);
        assert_eq!(verdict(Measure::Flexion, mdc), Verdict::WithinError);
        assert_eq!(verdict(Measure::RigidityImprovement, 30.0), Verdict::NoMdc);
    }
}
