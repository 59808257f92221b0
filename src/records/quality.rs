//! The quality marks of an evaluation on the server's pages and in its exports: the lines in a
//! clinician's words (shared with the evaluation page, [`bioglove_wire::marks`]) and the CSV
//! columns.

use super::csv::Csv;
use bioglove_wire::Quality;
pub use bioglove_wire::marks::{Shown, shown};

/// The quality columns of the CSV exports, in order, each with what it holds (the research
/// archive's data dictionary). All are empty for an evaluation recorded without marks.
pub const CSV_COLUMNS: [(&str, &str); 10] = [
    (
        "quality_angle_uncertainty_deg",
        "estimated uncertainty (1 SD) of the wrist angles, degrees",
    ),
    (
        "quality_mounting_calibrated",
        "yes or no: a mounting (sensor-to-segment) calibration was used",
    ),
    (
        "quality_field_rejected_share",
        "share 0-1 of the magnetometer readings rejected as disturbed",
    ),
    (
        "quality_relative_heading_held_share",
        "share 0-1 of the poses whose hand-forearm heading came from the wrist model",
    ),
    (
        "quality_relative_heading_unconfirmed_share",
        "share 0-1 of the poses whose hand-forearm heading was not yet confirmed (angles may be \
         off by any amount); empty when the client did not record it",
    ),
    (
        "quality_heading_held_share",
        "share 0-1 of the poses whose pronation reference was held (vertical forearm)",
    ),
    ("quality_frames_dropped", "frames lost, a count"),
    (
        "quality_frames_dropped_share",
        "share 0-1 of the expected frames that were lost",
    ),
    (
        "quality_accelerometer_offset_share",
        "share 0-1 of the poses recorded while a still IMU read gravity more than 5 % off 1 g \
         (the glove switched on tilted); empty when the client did not record it",
    ),
    (
        "quality_glove_checked",
        "yes when both sensors had been seen still in all six poses of the glove check (the \
         accelerometer offset estimated in every direction), else no; empty when the client did \
         not record it",
    ),
];

/// Writes the [`CSV_COLUMNS`] cells of `q` (empty cells without marks).
pub fn csv_cells(csv: &mut Csv, q: Option<&Quality>) {
    match q {
        Some(q) => {
            csv.number(Some(q.angle_uncertainty_deg), 2)
                .text(if q.mounting_calibrated { "yes" } else { "no" })
                .number(Some(q.field_rejected_share), 4)
                .number(Some(q.relative_heading_held_share), 4)
                .number(q.relative_heading_unconfirmed_share, 4)
                .number(Some(q.heading_held_share), 4)
                .int(Some(i64::try_from(q.frames_dropped).unwrap_or(i64::MAX)))
                .number(Some(q.frames_dropped_share), 4)
                .number(q.accelerometer_offset_share, 4)
                .text(match q.glove_checked {
                    Some(true) => "yes",
                    Some(false) => "no",
                    None => "",
                });
        }
        None => {
            for _ in CSV_COLUMNS {
                csv.text("");
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A disturbed, uncalibrated recording with no frame lost.
    fn disturbed() -> Quality {
        Quality {
            field_rejected_share: 0.3,
            relative_heading_held_share: 0.05,
            relative_heading_unconfirmed_share: Some(0.25),
            accelerometer_offset_share: Some(0.5),
            frames_dropped: 0,
            frames_dropped_share: 0.0,
            mounting_calibrated: false,
            heading_held_share: 0.125,
            angle_uncertainty_deg: 7.25,
            glove_checked: Some(false),
        }
    }

    #[test]
    fn csv_cells_follow_the_columns() {
        let mut csv = Csv::new();
        csv_cells(&mut csv, Some(&disturbed()));
        csv.end_row();
        csv_cells(
            &mut csv,
            Some(&Quality {
                relative_heading_unconfirmed_share: None,
                accelerometer_offset_share: None,
                glove_checked: None,
                ..disturbed()
            }),
        );
        csv.end_row();
        csv_cells(&mut csv, None);
        csv.end_row();
        let text = csv.take();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines[0],
            "7.25,no,0.3000,0.0500,0.2500,0.1250,0,0.0000,0.5000,no"
        );
        assert_eq!(lines[1], "7.25,no,0.3000,0.0500,,0.1250,0,0.0000,,");
        assert_eq!(lines[2], ",".repeat(CSV_COLUMNS.len() - 1));
    }
}
