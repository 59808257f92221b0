//! Evaluations as the REST API stores and returns them: the upload's own fields (sensor
//! position, notes, provenance, the date and time as sent) next to the columns the pages use.
//! Visibility is never decided here: callers go through `evaluations::get`/`list` with a `Scope`.

use super::{Db, is_unique_violation, now_ms};
use bioglove_wire::EvaluationUpload;
use sqlx::Row as _;
use std::collections::HashMap;

/// The API's columns of one evaluation, and its raw log's description.
#[derive(Clone, Debug, Default)]
pub struct Extras {
    /// `top` / `palm` (NULL for rows not uploaded through the API).
    pub sensor_position: Option<String>,
    /// Free text.
    pub notes: Option<String>,
    /// Filter and angle method.
    pub algorithm: Option<String>,
    /// Uploading client.
    pub client_version: Option<String>,
    /// `date_time` exactly as uploaded.
    pub date_time: Option<String>,
    /// The raw log: file name, uncompressed size, SHA-256.
    pub raw_log: Option<(String, i64, String)>,
    /// The stimulation setting of a DBS trial, and its session's id.
    pub dbs: Option<(i64, bioglove_wire::dbs::StimulationTrial)>,
}

/// Why an upload could not be stored.
#[derive(Debug, thiserror::Error)]
pub enum UploadError {
    /// The uploader belongs to no institution, so the evaluation would belong to none.
    #[error("the account belongs to no institution")]
    NoInstitution,
    /// The DBS session UUID names another patient's session, or another side.
    #[error("{0}")]
    DbsSession(String),
    /// The database failed.
    #[error(transparent)]
    Db(#[from] sqlx::Error),
}

/// Stores a validated upload for `user_id`. `Ok(Ok(id))`: stored now; `Ok(Err(id))`: an
/// evaluation with this UUID exists already (possibly stored by a concurrent retry), nothing
/// changed. The UUID must be in its lower-case form.
pub async fn insert(
    db: &Db,
    user_id: i64,
    u: &EvaluationUpload,
    recorded_at: i64,
) -> Result<Result<i64, i64>, UploadError> {
    let m = u.maxima();
    let turn = db.write_turn().await;
    // One statement that writes first: on SQLite a transaction that reads before it writes can
    // fail at once under concurrent writers instead of waiting for the lock.
    // A DBS trial is stored with its evaluation, in one transaction that writes first.
    let mut tx = match &u.dbs {
        Some(_) => Some(db.pool().begin().await?),
        None => None,
    };
    let q = sqlx::query_as(
        "INSERT INTO evaluations (client_uuid, user_id, institution_id, patient_id, recorded_at, limb, \
         methodology, max_flexion, max_extension, max_pronation, max_supination, max_radial_deviation, \
         max_ulnar_deviation, max_rigidity_improvement, discarded, created_at, sensor_position, notes, \
         algorithm, client_version, date_time, quality_field_rejected_share, \
         quality_relative_heading_held_share, quality_frames_dropped, quality_frames_dropped_share, \
         quality_mounting_calibrated, quality_heading_held_share, quality_angle_uncertainty_deg, \
         quality_relative_heading_unconfirmed_share, quality_accelerometer_offset_share, \
         quality_glove_checked) \
         SELECT $1, u.id, u.institution_id, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13, 0, $14, $15, \
         $16, $17, $18, $19, $20, $21, $22, $23, $24, $25, $26, $27, $28, $29 FROM users u WHERE u.id = $2 AND u.institution_id IS NOT NULL RETURNING id",
    )
    .bind(&u.uuid)
    .bind(user_id)
    .bind(&u.patient_id)
    .bind(recorded_at)
    .bind(limb_str(u))
    .bind(methodology_str(u))
    .bind(m[0])
    .bind(m[1])
    .bind(m[2])
    .bind(m[3])
    .bind(m[4])
    .bind(m[5])
    .bind(m[6])
    .bind(now_ms())
    .bind(placement_str(u))
    .bind(&u.notes)
    .bind(&u.algorithm)
    .bind(&u.client_version)
    .bind(&u.date_time);
    let q = match &u.quality {
        Some(m) => q
            .bind(Some(m.field_rejected_share))
            .bind(Some(m.relative_heading_held_share))
            .bind(Some(i64::try_from(m.frames_dropped).unwrap_or(i64::MAX)))
            .bind(Some(m.frames_dropped_share))
            .bind(Some(i64::from(m.mounting_calibrated)))
            .bind(Some(m.heading_held_share))
            .bind(Some(m.angle_uncertainty_deg))
            .bind(m.relative_heading_unconfirmed_share)
            .bind(m.accelerometer_offset_share)
            .bind(m.glove_checked.map(i64::from)),
        None => q
            .bind(None::<f64>)
            .bind(None::<f64>)
            .bind(None::<i64>)
            .bind(None::<f64>)
            .bind(None::<i64>)
            .bind(None::<f64>)
            .bind(None::<f64>)
            .bind(None::<f64>)
            .bind(None::<f64>)
            .bind(None::<i64>),
    };
    let row: Result<Option<(i64,)>, sqlx::Error> = match tx.as_mut() {
        Some(tx) => q.fetch_optional(&mut **tx).await,
        None => q.fetch_optional(db.pool()).await,
    };
    match row {
        Ok(Some((id,))) => {
            if let (Some(mut tx), Some(trial)) = (tx, &u.dbs) {
                match super::dbs::store_trial(&mut tx, id, trial).await {
                    Ok(()) => tx.commit().await?,
                    Err(super::dbs::TrialError::OtherSession(why)) => {
                        return Err(UploadError::DbsSession(why));
                    }
                    Err(super::dbs::TrialError::Db(e)) => return Err(e.into()),
                }
            }
            Ok(Ok(id))
        }
        Ok(None) => Err(UploadError::NoInstitution),
        Err(e) if is_unique_violation(&e) => {
            drop(tx);
            drop(turn);
            match id_by_uuid(db, &u.uuid).await? {
                Some(id) => Ok(Err(id)),
                None => Err(UploadError::Db(e)),
            }
        }
        Err(e) => Err(e.into()),
    }
}

fn limb_str(u: &EvaluationUpload) -> &'static str {
    match u.limb {
        bioglove_wire::Limb::Left => "left",
        bioglove_wire::Limb::Right => "right",
    }
}

fn methodology_str(u: &EvaluationUpload) -> &'static str {
    match u.methodology {
        bioglove_wire::Methodology::Active => "active",
        bioglove_wire::Methodology::Passive => "passive",
    }
}

fn placement_str(u: &EvaluationUpload) -> &'static str {
    match u.sensor_position {
        bioglove_wire::Placement::Top => "top",
        bioglove_wire::Placement::Palm => "palm",
    }
}

/// The id of the evaluation with this client UUID (lower case), if any.
pub async fn id_by_uuid(db: &Db, uuid: &str) -> Result<Option<i64>, sqlx::Error> {
    let row: Option<(i64,)> = sqlx::query_as("SELECT id FROM evaluations WHERE client_uuid = $1")
        .bind(uuid)
        .fetch_optional(db.pool())
        .await?;
    Ok(row.map(|r| r.0))
}

/// The API's columns of the evaluations `ids`.
pub async fn extras(db: &Db, ids: &[i64]) -> Result<HashMap<i64, Extras>, sqlx::Error> {
    if ids.is_empty() {
        return Ok(HashMap::new());
    }
    let placeholders: Vec<String> = (1..=ids.len()).map(|i| format!("${i}")).collect();
    let sql = format!(
        "SELECT e.id, e.sensor_position, e.notes, e.algorithm, e.client_version, e.date_time, \
         r.file_name, r.size_bytes, r.sha256, {} FROM evaluations e \
         LEFT JOIN raw_logs r ON r.evaluation_id = e.id \
         LEFT JOIN dbs_trials t ON t.evaluation_id = e.id \
         LEFT JOIN dbs_sessions s ON s.id = t.session_id WHERE e.id IN ({})",
        super::dbs::TRIAL_COLUMNS,
        placeholders.join(", ")
    );
    let mut q = sqlx::query(sqlx::AssertSqlSafe(sql));
    for id in ids {
        q = q.bind(*id);
    }
    let mut out = HashMap::with_capacity(ids.len());
    for r in q.fetch_all(db.pool()).await? {
        let file_name: Option<String> = r.try_get("file_name")?;
        let size: Option<i64> = r.try_get("size_bytes")?;
        let sha: Option<String> = r.try_get("sha256")?;
        out.insert(
            r.try_get::<i64, _>("id")?,
            Extras {
                sensor_position: r.try_get("sensor_position")?,
                notes: r.try_get("notes")?,
                algorithm: r.try_get("algorithm")?,
                client_version: r.try_get("client_version")?,
                date_time: r.try_get("date_time")?,
                raw_log: match (file_name, size, sha) {
                    (Some(f), Some(s), Some(h)) => Some((f, s, h)),
                    _ => None,
                },
                dbs: super::dbs::trial_from_row(&r)?,
            },
        );
    }
    Ok(out)
}
