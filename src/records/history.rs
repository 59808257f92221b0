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
    /// The evaluation's angle uncertainty (its quality marks), degrees; `None` without marks.
    pub uncertainty_deg: Option<f64>,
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
    /// The minimal detectable change it was judged by, degrees (`None`: no cited one).
    pub mdc: Option<f64>,
    /// Whether `mdc` came from both evaluations' uncertainties rather than the cited figure.
    pub mdc_from_marks: bool,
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

/// The minimal detectable change for a difference of `measure` between `from` and `to`, and
/// whether it comes from their own uncertainties: from both evaluations' angle uncertainties
/// when both have quality marks ([`reference::mdc95`]), else the cited figure; `None` where
/// there is no cited one (rigidity improvement), whatever the marks say about the angles.
pub fn mdc_between(measure: Measure, from: &Point, to: &Point) -> Option<(f64, bool)> {
    let cited = reference::mdc(measure)?;
    Some(match (from.uncertainty_deg, to.uncertainty_deg) {
        (Some(a), Some(b)) => (reference::mdc95(a, b), true),
        _ => (cited, false),
    })
}

/// What a difference of `delta` is against the minimal detectable change `mdc`.
pub fn verdict(mdc: Option<f64>, delta: f64) -> Verdict {
    match mdc {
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
                    uncertainty_deg: e.quality.map(|q| q.angle_uncertainty_deg),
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
                let mdc = mdc_between(measure, pair[0], pair[1]);
                changes.push(Change {
                    limb,
                    methodology: m,
                    from: pair[0].clone(),
                    to: pair[1].clone(),
                    delta,
                    mdc: mdc.map(|m| m.0),
                    mdc_from_marks: mdc.is_some_and(|m| m.1),
                    verdict: verdict(mdc.map(|m| m.0), delta),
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

    fn point(uncertainty_deg: Option<f64>) -> Point {
        Point {
            evaluation_id: 1,
            at_ms: 0,
            value: 50.0,
            methodology: Methodology::Active,
            uncertainty_deg,
        }
    }

    #[test]
    fn a_change_is_one_only_beyond_the_mdc() {
        let mdc = Some(reference::MDC_DEG);
        assert_eq!(verdict(mdc, 12.5), Verdict::Increased);
        assert_eq!(verdict(mdc, -12.5), Verdict::Decreased);
        assert_eq!(verdict(mdc, 11.5), Verdict::WithinError);
        assert_eq!(verdict(mdc, 12.0), Verdict::WithinError);
        assert_eq!(verdict(None, 30.0), Verdict::NoMdc);
    }

    #[test]
    fn the_mdc_comes_from_both_uncertainties_or_the_cited_figure() {
        let (good, fair, none) = (point(Some(1.0)), point(Some(3.0)), point(None));
        let (m, own) = mdc_between(Measure::Flexion, &good, &fair).unwrap();
        assert!(own && (m - 1.96 * 10f64.sqrt()).abs() < 1e-12, "{m}");
        // One evaluation without marks: the cited figure.
        assert_eq!(
            mdc_between(Measure::Flexion, &good, &none),
            Some((reference::MDC_DEG, false))
        );
        assert_eq!(
            mdc_between(Measure::RigidityImprovement, &good, &fair),
            None
        );
    }
}
