//! What a printed evaluation report states per movement: the maximum, the clinician's target and
//! the percentage of it, and the reference ranges.

use super::reference;
use crate::domain::{Measure, Measures};
use crate::web::views;
use bioglove_core::session::{Movement, Targets};

/// The session movement a measure is the maximum of (rigidity improvement has no target).
pub fn movement(m: Measure) -> Option<Movement> {
    Some(match m {
        Measure::Flexion => Movement::Flexion,
        Measure::Extension => Movement::Extension,
        Measure::Pronation => Movement::Pronation,
        Measure::Supination => Movement::Supination,
        Measure::RadialDeviation => Movement::RadialDeviation,
        Measure::UlnarDeviation => Movement::UlnarDeviation,
        Measure::RigidityImprovement => return None,
    })
}

/// One line of the report's table, as text.
#[derive(Clone, Debug, PartialEq)]
pub struct MeasureRow {
    /// Movement.
    pub label: &'static str,
    /// Maximum with its unit, or a dash.
    pub value: String,
    /// The target, or empty.
    pub target: String,
    /// `% of target`, or empty.
    pub percent: String,
    /// Normal range of motion with its source, or empty.
    pub normal: String,
    /// Functional range with its source, or empty.
    pub functional: String,
}

/// The rows for `measures` against `targets`.
pub fn rows(measures: &Measures, targets: &Targets) -> Vec<MeasureRow> {
    measures
        .iter()
        .map(|(m, v)| {
            let unit = m.unit().symbol();
            let target = movement(m).map(|mv| targets.of(mv));
            let r = reference::of(m);
            MeasureRow {
                label: m.label(),
                value: match v {
                    Some(_) => format!("{}{unit}", views::measure(*v)),
                    None => views::measure(None),
                },
                target: target.map(|t| format!("{t:.0}{unit}")).unwrap_or_default(),
                percent: match (v, target) {
                    (Some(v), Some(t)) if t > 0.0 => format!("{:.0}%", v / t * 100.0),
                    _ => String::new(),
                },
                normal: r
                    .map(|r| format!("{}° ({})", r.normal.deg, r.normal.source))
                    .unwrap_or_default(),
                functional: r
                    .map(|r| format!("{}° ({})", r.functional.deg, r.functional.source))
                    .unwrap_or_default(),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percent_of_target_and_references() {
        let mut m = Measures::default();
        m[Measure::Flexion] = Some(60.0);
        m[Measure::RigidityImprovement] = Some(35.0);
        let r = rows(&m, &Targets::default());
        assert_eq!(r[0].value, "60.0°");
        assert_eq!(r[0].target, "80°");
        assert_eq!(r[0].percent, "75%");
        assert!(r[0].normal.starts_with("80° (AAOS"));
        assert!(r[0].functional.contains("Ryu"));
        assert_eq!(r[1].value, "—");
        assert_eq!(r[1].percent, "");
        let rig = &r[Measure::RigidityImprovement.index()];
        assert_eq!((rig.value.as_str(), rig.target.as_str()), ("35.0%", ""));
    }
}
