//! The evaluation export: one CSV row per evaluation, the columns named with their units.

use super::csv::Csv;
use crate::db::evaluations::Evaluation;
use crate::db::uploads::Extras;
use crate::domain::{Measure, Unit};
use crate::web::views;

/// The unit as a column-name suffix (ASCII, so that every tool reads the header).
fn unit_suffix(u: Unit) -> &'static str {
    match u {
        Unit::Degrees => "deg",
        Unit::Percent => "percent",
    }
}

/// The header row's names, in column order.
pub fn columns() -> Vec<String> {
    let mut c: Vec<String> = [
        "evaluation_id",
        "recorded_at_utc",
        "patient_id",
        "limb",
        "methodology",
    ]
    .map(str::to_owned)
    .into();
    c.extend(Measure::ALL.map(|m| format!("{}_{}", m.field(), unit_suffix(m.unit()))));
    c.extend(
        [
            "status",
            "clinician_username",
            "clinician_name",
            "institution",
            "sensor_position",
            "algorithm",
            "notes",
            "raw_log_bytes",
        ]
        .map(str::to_owned),
    );
    c.extend(super::quality::CSV_COLUMNS.map(|(name, _)| name.to_owned()));
    c
}

/// Writes the header row.
pub fn header(csv: &mut Csv) {
    for c in columns() {
        csv.text(&c);
    }
    csv.end_row();
}

/// Writes the row of `e` (with the API's columns `x`, when it has them).
pub fn row(csv: &mut Csv, e: &Evaluation, x: Option<&Extras>) {
    csv.int(Some(e.id))
        .text(&views::iso_utc(e.recorded_at))
        .text(&e.patient_id)
        .text(e.limb.as_str())
        .text(e.methodology.as_str());
    for v in e.measures.values() {
        csv.number(*v, 1);
    }
    let text = |v: Option<&Option<String>>| v.and_then(|s| s.as_deref()).unwrap_or("").to_owned();
    csv.text(if e.discarded { "discarded" } else { "valid" })
        .text(&e.username)
        .text(format!("{} {}", e.first_name, e.last_name).trim())
        .text(&e.institution_name)
        .text(&text(x.map(|x| &x.sensor_position)))
        .text(&text(x.map(|x| &x.algorithm)))
        .text(&text(x.map(|x| &x.notes)))
        .int(e.raw_log_size);
    super::quality::csv_cells(csv, e.quality.as_ref());
    csv.end_row();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_measure_column_names_its_unit() {
        let c = columns();
        assert_eq!(c.len(), 5 + Measure::COUNT + 8 + 10);
        assert!(c.contains(&"quality_angle_uncertainty_deg".to_owned()));
        assert!(c.contains(&"quality_accelerometer_offset_share".to_owned()));
        assert!(c.contains(&"quality_glove_checked".to_owned()));
        assert!(c.contains(&"max_flexion_deg".to_owned()));
        assert!(c.contains(&"max_rigidity_improvement_percent".to_owned()));
    }
}
