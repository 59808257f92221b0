//! The research export: the evaluations of an administrator's filter and their raw logs as one
//! `.tar.gz`, with a data dictionary. Patients appear only under pseudonyms made for this archive
//! (`R-` and 12 hex digits of SHA-256 over a random salt, the institution and the patient ID):
//! the same patient has the same pseudonym within the archive, and nothing in it leads back to
//! the institution's patient ID. Clinicians' names and free-text notes are left out (notes may
//! name people).
//!
//! The archive is written to a temporary file in batches (memory stays bounded) and then sent.

use super::csv::Csv;
use crate::db::evaluations::{self as evals, EvaluationFilter, Scope};
use crate::db::{Db, uploads};
use crate::domain::{Measure, Unit};
use crate::web::views;
use bioglove_core::rawlog::keys;
use flate2::Compression;
use flate2::write::GzEncoder;
use sha2::{Digest, Sha256};
use std::io::{Seek as _, Write as _};

/// The data dictionary (README.txt of the archive).
pub fn dictionary() -> String {
    let mut d = String::from(
        "BioGlove research export\n\
         ========================\n\n\
         evaluations.csv: one row per evaluation (RFC 4180, UTF-8, CRLF). Columns:\n\n\
         research_id        pseudonym of the patient, made for this archive only (the same patient\n\
                            has the same pseudonym in it; another archive gives other pseudonyms)\n\
         evaluation_id      the server's id of the evaluation\n\
         recorded_at_utc    when the evaluation started, ISO 8601, UTC\n\
         limb               left or right\n\
         methodology        active (unaided) or passive (moved by the clinician)\n",
    );
    for m in Measure::ALL {
        let unit = match m.unit() {
            Unit::Degrees => "degrees",
            Unit::Percent => "percent",
        };
        d.push_str(&format!(
            "{:<19}maximum {} of the evaluation, {unit}; empty when not measured\n",
            format!(
                "{}_{}",
                m.field(),
                if unit == "degrees" { "deg" } else { "percent" }
            ),
            m.label().to_lowercase()
        ));
    }
    d.push_str(
        "status             valid, or discarded (by the clinician or an administrator)\n\
         institution        the institution the evaluation belongs to\n\
         sensor_position    top (back of the hand) or palm; empty when not recorded\n\
         algorithm          orientation filter and angle method; empty when not recorded\n\
         dbs_session        deep brain stimulation: the session's id (trials of one surgery)\n\
         dbs_side           left or right\n\
         dbs_track          microelectrode track\n\
         dbs_depth_mm       depth relative to the planned target, mm\n\
         dbs_contact        contact number\n\
         dbs_amplitude_ma   amplitude, mA\n\
         dbs_pulse_width_us pulse width, µs\n\
         dbs_frequency_hz   frequency, Hz\n\
         raw_log_file       the raw log in this archive (raw/EVALUATION_ID.txt), or empty\n",
    );
    for (name, what) in super::quality::CSV_COLUMNS {
        d.push_str(&format!(
            "{name}\n{:19}{what}; empty when not recorded\n",
            ""
        ));
    }
    d.push_str(
        "\n\
         raw/: the raw logs as recorded: either the project's format (first line\n\
         `bioglove-rawlog 1`, `@key=value` metadata, then one line per frame: receive time in\n\
         seconds, the frame `*ax;ay;az;gx;gy;gz;mx;my;mz#` (g, °/s, mG; `*` forearm IMU, `+` hand IMU)\n\
         and optionally `roll;pitch;yaw#` in degrees), or the 2018 app's lines (frame and angles\n\
         only). The patient_id metadata line carries the research_id instead of the patient ID.\n\n\
         Left out on purpose: patient IDs, clinicians' names and free-text notes.\n",
    );
    d
}

/// The pseudonym of a patient in an archive salted with `salt`.
pub fn pseudonym(salt: &[u8; 16], institution_id: i64, patient_id: &str) -> String {
    let mut h = Sha256::new();
    h.update(salt);
    h.update(institution_id.to_le_bytes());
    h.update(patient_id.as_bytes());
    let d = h.finalize();
    format!(
        "R-{}",
        d.iter()
            .take(6)
            .map(|b| format!("{b:02x}"))
            .collect::<String>()
    )
}

/// A raw log with its `@patient_id=` metadata line (project format) carrying `research_id`.
fn pseudonymised_log(bytes: &[u8], research_id: &str) -> Vec<u8> {
    let prefix = format!("@{}=", keys::PATIENT_ID);
    let mut out = Vec::with_capacity(bytes.len());
    for line in bytes.split_inclusive(|&b| b == b'\n') {
        if line.starts_with(prefix.as_bytes()) {
            out.extend_from_slice(format!("{prefix}{research_id}\n").as_bytes());
        } else {
            out.extend_from_slice(line);
        }
    }
    out
}

fn header(csv: &mut Csv) {
    csv.text("research_id")
        .text("evaluation_id")
        .text("recorded_at_utc")
        .text("limb")
        .text("methodology");
    for m in Measure::ALL {
        let u = if m.unit() == Unit::Degrees {
            "deg"
        } else {
            "percent"
        };
        csv.text(&format!("{}_{u}", m.field()));
    }
    for c in [
        "status",
        "institution",
        "sensor_position",
        "algorithm",
        "dbs_session",
        "dbs_side",
        "dbs_track",
        "dbs_depth_mm",
        "dbs_contact",
        "dbs_amplitude_ma",
        "dbs_pulse_width_us",
        "dbs_frequency_hz",
        "raw_log_file",
    ] {
        csv.text(c);
    }
    for (c, _) in super::quality::CSV_COLUMNS {
        csv.text(c);
    }
    csv.end_row();
}

fn append(
    tar: &mut tar::Builder<GzEncoder<std::fs::File>>,
    path: &str,
    bytes: &[u8],
) -> std::io::Result<()> {
    let mut h = tar::Header::new_gnu();
    h.set_size(bytes.len() as u64);
    h.set_mode(0o644);
    h.set_mtime((crate::db::now_ms() / 1000).max(0) as u64);
    h.set_cksum();
    tar.append_data(&mut h, path, bytes)
}

/// Writes the archive of `filter` (administrators' scope) into a temporary file; returns it,
/// positioned at its start, and the number of evaluations.
pub async fn build(
    db: &Db,
    filter: &EvaluationFilter,
    batch: i64,
) -> anyhow::Result<(std::fs::File, usize)> {
    let salt = crate::random::bytes::<16>();
    let mut tar = tar::Builder::new(GzEncoder::new(
        tempfile::tempfile()?,
        Compression::default(),
    ));
    let mut csv_file = tempfile::tempfile()?;
    let mut csv = Csv::new();
    header(&mut csv);
    let mut after = None;
    let mut count = 0;
    loop {
        let rows = evals::list_after(db, Scope::Everything, filter, after, batch.max(1)).await?;
        let ids: Vec<i64> = rows.iter().map(|e| e.id).collect();
        let extras = uploads::extras(db, &ids).await?;
        for e in &rows {
            let rid = pseudonym(&salt, e.institution_id, &e.patient_id);
            let x = extras.get(&e.id);
            csv.text(&rid)
                .int(Some(e.id))
                .text(&views::iso_utc(e.recorded_at))
                .text(e.limb.as_str())
                .text(e.methodology.as_str());
            for v in e.measures.values() {
                csv.number(*v, 1);
            }
            let opt = |v: Option<&Option<String>>| v.and_then(|s| s.clone()).unwrap_or_default();
            csv.text(if e.discarded { "discarded" } else { "valid" })
                .text(&e.institution_name)
                .text(&opt(x.map(|x| &x.sensor_position)))
                .text(&opt(x.map(|x| &x.algorithm)));
            match x.and_then(|x| x.dbs.as_ref()) {
                Some((session, t)) => {
                    csv.int(Some(*session))
                        .text(t.side.as_str())
                        .text(&t.electrode_track)
                        .number(Some(t.depth_mm), 1)
                        .int(Some(i64::from(t.contact)))
                        .number(Some(t.amplitude_ma), 2)
                        .number(Some(t.pulse_width_us), 0)
                        .number(Some(t.frequency_hz), 0);
                }
                None => {
                    for _ in 0..8 {
                        csv.text("");
                    }
                }
            }
            let raw = match e.raw_log_size {
                Some(_) => evals::raw_log(db, e.id).await?,
                None => None,
            };
            match raw {
                Some(log) => {
                    let path = format!("raw/{}.txt", e.id);
                    csv.text(&path);
                    let bytes = pseudonymised_log(&log.content, &rid);
                    tokio::task::block_in_place(|| append(&mut tar, &path, &bytes))?;
                }
                None => {
                    csv.text("");
                }
            }
            super::quality::csv_cells(&mut csv, e.quality.as_ref());
            csv.end_row();
            count += 1;
        }
        let chunk = csv.take();
        tokio::task::block_in_place(|| csv_file.write_all(chunk.as_bytes()))?;
        match rows.last() {
            Some(last) if rows.len() as i64 == batch.max(1) => {
                after = Some((last.recorded_at, last.id))
            }
            _ => break,
        }
    }
    let file = tokio::task::block_in_place(|| -> std::io::Result<std::fs::File> {
        append(&mut tar, "README.txt", dictionary().as_bytes())?;
        let len = csv_file.stream_position()?;
        csv_file.rewind()?;
        let mut h = tar::Header::new_gnu();
        h.set_size(len);
        h.set_mode(0o644);
        h.set_mtime((crate::db::now_ms() / 1000).max(0) as u64);
        h.set_cksum();
        tar.append_data(&mut h, "evaluations.csv", &mut csv_file)?;
        let mut file = tar.into_inner()?.finish()?;
        file.rewind()?;
        Ok(file)
    })?;
    Ok((file, count))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pseudonyms_are_stable_within_an_archive_only_and_logs_lose_the_patient_id() {
        let (a, b) = ([1_u8; 16], [2_u8; 16]);
        assert_eq!(pseudonym(&a, 1, "P-1"), pseudonym(&a, 1, "P-1"));
        assert_ne!(pseudonym(&a, 1, "P-1"), pseudonym(&a, 2, "P-1"));
        assert_ne!(pseudonym(&a, 1, "P-1"), pseudonym(&b, 1, "P-1"));
        let log = b"bioglove-rawlog 1\n@patient_id=P-0042\n@started_utc=x\n0.1 *1#\n";
        let out = pseudonymised_log(log, "R-abc");
        assert_eq!(
            out,
            b"bioglove-rawlog 1\n@patient_id=R-abc\n@started_utc=x\n0.1 *1#\n"
        );
        assert!(dictionary().contains("max_flexion_deg"));
        assert!(dictionary().contains("quality_angle_uncertainty_deg"));
    }
}
