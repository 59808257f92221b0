//! Evaluations (SPEC §6): the maxima of one measurement session, its raw log, and who made it.

use super::{Bind, Db, Where, bind_all, flag, is_unique_violation, like_pattern, now_ms};
use crate::domain::{EvaluationRecord, Limb, Measure, Measures, Methodology};
use bioglove_wire::Quality;
use sha2::{Digest, Sha256};
use sqlx::FromRow;
use sqlx::Row as _;
use sqlx::any::AnyRow;
use std::sync::LazyLock;

/// Largest raw log stored inline with an evaluation by [`insert`] (the demo's seeding path; a
/// 20-minute session at 22 Hz is well under 1 MiB). Uploads through the API are stored in chunks
/// by `db::raw_logs` under `Settings::max_raw_log_bytes`.
pub const MAX_INLINE_RAW_LOG_BYTES: usize = 16 * 1024 * 1024;

/// One evaluation with its owner and institution.
#[derive(Clone, Debug)]
pub struct Evaluation {
    /// Surrogate key.
    pub id: i64,
    /// Id chosen by the recording client; uploads are idempotent on it.
    pub client_uuid: String,
    /// Patient identifier as entered by the clinician.
    pub patient_id: String,
    /// When the evaluation was recorded (UTC ms).
    pub recorded_at: i64,
    /// The limb evaluated.
    pub limb: Limb,
    /// Active or passive.
    pub methodology: Methodology,
    /// The maxima; `None` where a movement was not measured.
    pub measures: Measures,
    /// Discarded evaluations are hidden from users and greyed for administrators.
    pub discarded: bool,
    /// Who recorded it.
    pub user_id: i64,
    /// Their username.
    pub username: String,
    /// Their given name.
    pub first_name: String,
    /// Their family name.
    pub last_name: String,
    /// The institution it belongs to.
    pub institution_id: i64,
    /// Its name.
    pub institution_name: String,
    /// Size of the raw log in bytes, when there is one.
    pub raw_log_size: Option<i64>,
    /// When the row was stored (UTC ms).
    pub created_at: i64,
    /// The recording's quality marks; `None` when it was recorded without them.
    pub quality: Option<Quality>,
}

impl<'r> sqlx::FromRow<'r, AnyRow> for Evaluation {
    fn from_row(r: &'r AnyRow) -> Result<Self, sqlx::Error> {
        Ok(Evaluation {
            id: r.try_get("id")?,
            client_uuid: r.try_get("client_uuid")?,
            patient_id: r.try_get("patient_id")?,
            recorded_at: r.try_get("recorded_at")?,
            limb: named(r, "limb")?,
            methodology: named(r, "methodology")?,
            measures: Measures::try_from_fn(|m| r.try_get(m.column()))?,
            discarded: flag(r, "discarded")?,
            user_id: r.try_get("user_id")?,
            username: r.try_get("username")?,
            first_name: r.try_get("first_name")?,
            last_name: r.try_get("last_name")?,
            institution_id: r.try_get("institution_id")?,
            institution_name: r.try_get("institution_name")?,
            raw_log_size: r.try_get("raw_log_size")?,
            created_at: r.try_get("created_at")?,
            quality: quality_from_row(r)?,
        })
    }
}

/// The quality columns (migrations 0009 to 0011), for `SELECT e.…`.
pub(crate) const QUALITY_COLUMNS: &str = "e.quality_field_rejected_share, \
    e.quality_relative_heading_held_share, e.quality_frames_dropped, \
    e.quality_frames_dropped_share, e.quality_mounting_calibrated, e.quality_heading_held_share, \
    e.quality_angle_uncertainty_deg, e.quality_relative_heading_unconfirmed_share, \
    e.quality_accelerometer_offset_share, e.quality_glove_checked";

/// The marks of a row with [`QUALITY_COLUMNS`]; `None` when it has none (they are written
/// together, so the uncertainty stands for the set; only the unconfirmed and accelerometer
/// shares and the glove check, which older clients do not send, can be NULL alone).
pub(crate) fn quality_from_row(r: &AnyRow) -> Result<Option<Quality>, sqlx::Error> {
    if r.try_get::<Option<f64>, _>("quality_angle_uncertainty_deg")?
        .is_none()
    {
        return Ok(None);
    }
    let frames: i64 = r.try_get("quality_frames_dropped")?;
    Ok(Some(Quality {
        field_rejected_share: r.try_get("quality_field_rejected_share")?,
        relative_heading_held_share: r.try_get("quality_relative_heading_held_share")?,
        relative_heading_unconfirmed_share: r
            .try_get("quality_relative_heading_unconfirmed_share")?,
        accelerometer_offset_share: r.try_get("quality_accelerometer_offset_share")?,
        frames_dropped: frames.max(0) as u64,
        frames_dropped_share: r.try_get("quality_frames_dropped_share")?,
        mounting_calibrated: flag(r, "quality_mounting_calibrated")?,
        heading_held_share: r.try_get("quality_heading_held_share")?,
        angle_uncertainty_deg: r.try_get("quality_angle_uncertainty_deg")?,
        glove_checked: r
            .try_get::<Option<i64>, _>("quality_glove_checked")?
            .map(|v| v != 0),
    }))
}

/// Reads a text column holding one of the core's lowercase names (`left`, `passive`).
fn named<T>(r: &AnyRow, col: &str) -> Result<T, sqlx::Error>
where
    T: std::str::FromStr,
    T::Err: std::error::Error + Send + Sync + 'static,
{
    r.try_get::<String, _>(col)?
        .parse()
        .map_err(|e| sqlx::Error::ColumnDecode {
            index: col.to_owned(),
            source: Box::new(e),
        })
}

/// The measure columns, `{prefix}max_flexion, …`, in [`Measure::ALL`] order.
pub(crate) fn measure_columns(prefix: &str) -> String {
    Measure::ALL
        .map(|m| format!("{prefix}{}", m.column()))
        .join(", ")
}

static SELECT_EVAL: LazyLock<String> = LazyLock::new(|| {
    format!(
        "SELECT e.id, e.client_uuid, e.patient_id, e.recorded_at, e.limb, e.methodology, {}, \
         e.discarded, e.user_id, u.username, u.first_name, u.last_name, e.institution_id, \
         i.name AS institution_name, r.size_bytes AS raw_log_size, e.created_at, {} \
         FROM evaluations e JOIN users u ON u.id = e.user_id JOIN institutions i ON i.id = e.institution_id \
         LEFT JOIN raw_logs r ON r.evaluation_id = e.id",
        measure_columns("e."),
        QUALITY_COLUMNS
    )
});

/// Whose evaluations a query may see. Every query takes one, so no route can forget it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scope {
    /// Administrators: every institution, discarded ones included.
    Everything,
    /// Users: the valid evaluations of one institution.
    Institution(i64),
}

impl Scope {
    fn apply(self, w: &mut Where) {
        if let Scope::Institution(id) = self {
            w.push("e.institution_id = ?", [Bind::Int(id)]);
            w.push("e.discarded = ?", [Bind::Bool(false)]);
        }
    }
}

/// Which evaluations the administrators' table shows.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Status {
    /// Valid and discarded.
    #[default]
    All,
    /// Only valid ones.
    Valid,
    /// Only discarded ones.
    Discarded,
}

/// The live filter of the evaluation tables: one condition per column, all optional.
#[derive(Clone, Debug, Default)]
pub struct EvaluationFilter {
    /// Patient id contains.
    pub patient: Option<String>,
    /// Recorded at or after (UTC ms).
    pub from_ms: Option<i64>,
    /// Recorded before (UTC ms).
    pub to_ms: Option<i64>,
    /// Only this limb.
    pub limb: Option<Limb>,
    /// Only this methodology.
    pub methodology: Option<Methodology>,
    /// At least this much of each maximum.
    pub min: Measures,
    /// Username or name of the clinician contains.
    pub user: Option<String>,
    /// Institution name contains (administrators).
    pub institution: Option<String>,
    /// Valid / discarded (administrators; users only ever see valid ones).
    pub status: Status,
    /// Only evaluations with a raw log.
    pub with_raw_log: bool,
}

fn filter_where(scope: Scope, f: &EvaluationFilter) -> Where {
    let mut w = Where::default();
    scope.apply(&mut w);
    if let Some(p) = f.patient.as_deref().filter(|s| !s.is_empty()) {
        w.push(
            "lower(e.patient_id) LIKE ? ESCAPE '\\'",
            [Bind::Text(like_pattern(p))],
        );
    }
    if let Some(t) = f.from_ms {
        w.push("e.recorded_at >= ?", [Bind::Int(t)]);
    }
    if let Some(t) = f.to_ms {
        w.push("e.recorded_at < ?", [Bind::Int(t)]);
    }
    if let Some(l) = f.limb {
        w.push("e.limb = ?", [Bind::Text(l.as_str().to_owned())]);
    }
    if let Some(m) = f.methodology {
        w.push("e.methodology = ?", [Bind::Text(m.as_str().to_owned())]);
    }
    for (m, min) in f.min.iter() {
        if let Some(v) = *min {
            w.push(&format!("e.{} >= ?", m.column()), [Bind::Float(v)]);
        }
    }
    if let Some(u) = f.user.as_deref().filter(|s| !s.is_empty()) {
        w.push(
            "(lower(u.username) LIKE ? ESCAPE '\\' OR lower(u.first_name || ' ' || u.last_name) LIKE ? ESCAPE '\\')",
            std::iter::repeat_n(Bind::Text(like_pattern(u)), 2),
        );
    }
    if let Some(i) = f.institution.as_deref().filter(|s| !s.is_empty()) {
        w.push(
            "lower(i.name) LIKE ? ESCAPE '\\'",
            [Bind::Text(like_pattern(i))],
        );
    }
    match f.status {
        Status::All => {}
        Status::Valid => w.push("e.discarded = ?", [Bind::Bool(false)]),
        Status::Discarded => w.push("e.discarded = ?", [Bind::Bool(true)]),
    }
    if f.with_raw_log {
        w.push("r.evaluation_id IS NOT NULL", []);
    }
    w
}

/// One page of the table: rows newest first, plus the number of all matching rows.
pub async fn list(
    db: &Db,
    scope: Scope,
    f: &EvaluationFilter,
    limit: i64,
    offset: i64,
) -> Result<(Vec<Evaluation>, i64), sqlx::Error> {
    let w = filter_where(scope, f);
    // The count joins only the tables the filter needs: on SQLite an unneeded join over 100 000
    // rows costs more than the page query itself.
    let mut joins = String::new();
    if f.user.as_deref().is_some_and(|s| !s.is_empty()) {
        joins.push_str(" JOIN users u ON u.id = e.user_id");
    }
    if f.institution.as_deref().is_some_and(|s| !s.is_empty()) {
        joins.push_str(" JOIN institutions i ON i.id = e.institution_id");
    }
    if f.with_raw_log {
        joins.push_str(" LEFT JOIN raw_logs r ON r.evaluation_id = e.id");
    }
    super::fetch_page(
        db,
        &format!("evaluations e{joins}"),
        &SELECT_EVAL,
        "ORDER BY e.recorded_at DESC, e.id DESC",
        w,
        limit,
        offset,
    )
    .await
}

/// Where a walk through the table in its order (newest first) stopped: the last row's
/// `(recorded_at, id)`.
pub type Cursor = (i64, i64);

/// Up to `limit` rows of the table for `f`, in the table's order, after `after` (from the start
/// when `None`). The exports walk the whole filtered table with it in bounded batches; unlike an
/// offset, the cursor neither skips nor repeats rows when rows are added or removed meanwhile.
pub async fn list_after(
    db: &Db,
    scope: Scope,
    f: &EvaluationFilter,
    after: Option<Cursor>,
    limit: i64,
) -> Result<Vec<Evaluation>, sqlx::Error> {
    let mut w = filter_where(scope, f);
    if let Some((at, id)) = after {
        w.push(
            "(e.recorded_at < ? OR (e.recorded_at = ? AND e.id < ?))",
            [Bind::Int(at), Bind::Int(at), Bind::Int(id)],
        );
    }
    let lim = w.next_placeholder(Bind::Int(limit));
    newest_first(db, w, &lim).await
}

/// Most evaluations a patient page shows (the newest ones).
pub const MAX_PATIENT_EVALUATIONS: i64 = 1000;

/// The evaluations of one patient of one institution that `scope` may see, newest first, at
/// most [`MAX_PATIENT_EVALUATIONS`]. Patient IDs are an institution's own codes: the same code in
/// another institution is another person.
pub async fn of_patient(
    db: &Db,
    scope: Scope,
    institution_id: i64,
    patient_id: &str,
) -> Result<Vec<Evaluation>, sqlx::Error> {
    let mut w = Where::default();
    scope.apply(&mut w);
    w.push("e.institution_id = ?", [Bind::Int(institution_id)]);
    w.push("e.patient_id = ?", [Bind::Text(patient_id.to_owned())]);
    let lim = w.next_placeholder(Bind::Int(MAX_PATIENT_EVALUATIONS));
    newest_first(db, w, &lim).await
}

/// The rows `w` selects, newest first (the tables' order), at most the bound placeholder `lim`.
async fn newest_first(db: &Db, w: Where, lim: &str) -> Result<Vec<Evaluation>, sqlx::Error> {
    let sql = format!(
        "{} {} ORDER BY e.recorded_at DESC, e.id DESC LIMIT {lim}",
        *SELECT_EVAL,
        w.sql()
    );
    bind_all!(
        sqlx::query_as::<_, Evaluation>(sqlx::AssertSqlSafe(sql)),
        w.binds
    )
    .fetch_all(db.pool())
    .await
}

/// One evaluation, if `scope` may see it.
pub async fn get(db: &Db, scope: Scope, id: i64) -> Result<Option<Evaluation>, sqlx::Error> {
    let mut w = Where::default();
    w.push("e.id = ?", [Bind::Int(id)]);
    scope.apply(&mut w);
    let sql = format!("{} {}", *SELECT_EVAL, w.sql());
    bind_all!(
        sqlx::query_as::<_, Evaluation>(sqlx::AssertSqlSafe(sql)),
        w.binds
    )
    .fetch_optional(db.pool())
    .await
}

/// Sets or clears the discarded flag. Returns false when nothing changed (no such evaluation, or
/// it already had that state).
pub async fn set_discarded(db: &Db, id: i64, discarded: bool) -> Result<bool, sqlx::Error> {
    let r = sqlx::query("UPDATE evaluations SET discarded = $1 WHERE id = $2 AND discarded = $3")
        .bind(i64::from(discarded))
        .bind(id)
        .bind(i64::from(!discarded))
        .execute(db.pool())
        .await?;
    Ok(r.rows_affected() > 0)
}

/// Deletes an evaluation and its raw log. Returns false when it did not exist.
pub async fn delete(db: &Db, id: i64) -> Result<bool, sqlx::Error> {
    let mut tx = db.pool().begin().await?;
    sqlx::query("DELETE FROM dbs_trials WHERE evaluation_id = $1")
        .bind(id)
        .execute(&mut *tx)
        .await?;
    sqlx::query("DELETE FROM raw_logs WHERE evaluation_id = $1")
        .bind(id)
        .execute(&mut *tx)
        .await?;
    let r = sqlx::query("DELETE FROM evaluations WHERE id = $1")
        .bind(id)
        .execute(&mut *tx)
        .await?;
    tx.commit().await?;
    Ok(r.rows_affected() > 0)
}

/// The stored raw log of an evaluation.
#[derive(Clone, Debug, FromRow)]
pub struct RawLog {
    /// Suggested file name (thesis convention: `patientID ddmmyyyy hhmmss`).
    pub file_name: String,
    /// The bytes as uploaded.
    pub content: Vec<u8>,
    /// SHA-256 of `content`, lower-case hex.
    pub sha256: String,
}

/// Size and checksum of a raw log, without its content.
#[derive(Clone, Debug, FromRow)]
pub struct RawLogInfo {
    /// Suggested file name.
    pub file_name: String,
    /// Size in bytes.
    pub size_bytes: i64,
    /// SHA-256, lower-case hex.
    pub sha256: String,
}

/// The raw log of an evaluation the caller may see (check with [`get`] first), uncompressed.
pub async fn raw_log(db: &Db, evaluation_id: i64) -> anyhow::Result<Option<RawLog>> {
    let Some(info) = super::raw_logs::info(db, evaluation_id).await? else {
        return Ok(None);
    };
    let content = super::raw_logs::read_all(db, evaluation_id)
        .await?
        .unwrap_or_default();
    Ok(Some(RawLog {
        file_name: info.file_name,
        content,
        sha256: info.sha256,
    }))
}

/// Size and checksum of the raw log of an evaluation.
pub async fn raw_log_info(db: &Db, evaluation_id: i64) -> Result<Option<RawLogInfo>, sqlx::Error> {
    sqlx::query_as("SELECT file_name, size_bytes, sha256 FROM raw_logs WHERE evaluation_id = $1")
        .bind(evaluation_id)
        .fetch_optional(db.pool())
        .await
}

/// A new evaluation (validated by the caller).
#[derive(Clone, Debug)]
pub struct NewEvaluation {
    /// Client-chosen UUID, unique.
    pub client_uuid: String,
    /// Recording user; the evaluation joins that user's institution.
    pub user_id: i64,
    /// Patient identifier.
    pub patient_id: String,
    /// When it was recorded (UTC ms).
    pub recorded_at: i64,
    /// The limb evaluated.
    pub limb: Limb,
    /// Active or passive.
    pub methodology: Methodology,
    /// The maxima.
    pub measures: Measures,
    /// Raw log file name and bytes, if any.
    pub raw_log: Option<(String, Vec<u8>)>,
}

impl NewEvaluation {
    /// The core's finished record, recorded by `user_id`.
    pub fn from_record(
        record: &EvaluationRecord,
        user_id: i64,
        raw_log: Option<(String, Vec<u8>)>,
    ) -> NewEvaluation {
        NewEvaluation {
            client_uuid: record.client_uuid.clone(),
            user_id,
            patient_id: record.patient_id.clone(),
            recorded_at: record.date_time,
            limb: record.limb,
            methodology: record.methodology,
            measures: Measures::from_record(record),
            raw_log,
        }
    }
}

/// `$from, $from+1, …` for `count` values.
pub(crate) fn placeholders(from: usize, count: usize) -> String {
    (from..from + count)
        .map(|n| format!("${n}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Columns of an inserted evaluation, in bind order.
pub(crate) static INSERT_COLUMNS: LazyLock<String> = LazyLock::new(|| {
    format!(
        "client_uuid, user_id, institution_id, patient_id, recorded_at, limb, methodology, {}, \
         discarded, created_at",
        measure_columns("")
    )
});

/// How many values [`INSERT_COLUMNS`] takes.
pub(crate) const INSERT_VALUES: usize = 9 + Measure::COUNT;

/// Why an evaluation could not be stored.
#[derive(Debug, thiserror::Error)]
pub enum InsertError {
    /// An evaluation with this client UUID exists already; carries its id.
    #[error("an evaluation with this client UUID exists already")]
    Duplicate(i64),
    /// The recording user has no institution.
    #[error("the user belongs to no institution")]
    NoInstitution,
    /// The raw log is larger than [`MAX_INLINE_RAW_LOG_BYTES`].
    #[error("the raw log is larger than 16 MiB")]
    RawLogTooLarge,
    /// The database failed.
    #[error(transparent)]
    Db(#[from] sqlx::Error),
}

/// Lower-case hex SHA-256.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Stores an evaluation and its raw log in one transaction; returns the new id.
pub async fn insert(db: &Db, e: &NewEvaluation) -> Result<i64, InsertError> {
    if e.raw_log
        .as_ref()
        .is_some_and(|(_, b)| b.len() > MAX_INLINE_RAW_LOG_BYTES)
    {
        return Err(InsertError::RawLogTooLarge);
    }
    let mut tx = db.pool().begin().await?;
    let inst: Option<(Option<i64>,)> =
        sqlx::query_as("SELECT institution_id FROM users WHERE id = $1")
            .bind(e.user_id)
            .fetch_optional(&mut *tx)
            .await?;
    let Some((Some(institution_id),)) = inst else {
        return Err(InsertError::NoInstitution);
    };
    let now = now_ms();
    let sql = format!(
        "INSERT INTO evaluations ({}) VALUES ({}) RETURNING id",
        *INSERT_COLUMNS,
        placeholders(1, INSERT_VALUES)
    );
    let mut q = sqlx::query_as(sqlx::AssertSqlSafe(sql))
        .bind(&e.client_uuid)
        .bind(e.user_id)
        .bind(institution_id)
        .bind(&e.patient_id)
        .bind(e.recorded_at)
        .bind(e.limb.as_str())
        .bind(e.methodology.as_str());
    for v in e.measures.values() {
        q = q.bind(*v);
    }
    let row: Result<(i64,), sqlx::Error> = q.bind(0_i64).bind(now).fetch_one(&mut *tx).await;
    let id = match row {
        Ok((id,)) => id,
        Err(err) if is_unique_violation(&err) => {
            drop(tx);
            let (id,): (i64,) = sqlx::query_as("SELECT id FROM evaluations WHERE client_uuid = $1")
                .bind(&e.client_uuid)
                .fetch_one(db.pool())
                .await?;
            return Err(InsertError::Duplicate(id));
        }
        Err(err) => return Err(err.into()),
    };
    if let Some((name, bytes)) = &e.raw_log {
        super::raw_logs::insert_bytes(&mut tx, id, name, bytes).await?;
    }
    tx.commit().await?;
    Ok(id)
}
