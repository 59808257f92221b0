//! Evaluations (SPEC §6): the maxima of one measurement session, its raw log, and who made it.

use super::{Bind, Db, Where, bind_all, flag, is_unique_violation, like_pattern, now_ms};
use sha2::{Digest, Sha256};
use sqlx::FromRow;
use sqlx::Row as _;
use sqlx::any::AnyRow;

/// Largest raw log the server keeps (a 20-minute session at 22 Hz is well under 1 MiB).
pub const MAX_RAW_LOG_BYTES: usize = 16 * 1024 * 1024;

/// The movements whose maxima an evaluation records, in table order.
pub const MEASURES: [(&str, &str); 7] = [
    ("max_flexion", "Flexion"),
    ("max_extension", "Extension"),
    ("max_pronation", "Pronation"),
    ("max_supination", "Supination"),
    ("max_radial_deviation", "Radial dev."),
    ("max_ulnar_deviation", "Ulnar dev."),
    ("max_rigidity_improvement", "Rigidity impr."),
];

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
    /// `left` or `right`.
    pub limb: String,
    /// `active` or `passive`.
    pub methodology: String,
    /// Maximum flexion, degrees.
    pub max_flexion: Option<f64>,
    /// Maximum extension, degrees.
    pub max_extension: Option<f64>,
    /// Maximum pronation, degrees.
    pub max_pronation: Option<f64>,
    /// Maximum supination, degrees.
    pub max_supination: Option<f64>,
    /// Maximum radial deviation, degrees.
    pub max_radial_deviation: Option<f64>,
    /// Maximum ulnar deviation, degrees.
    pub max_ulnar_deviation: Option<f64>,
    /// Maximum rigidity improvement, percent.
    pub max_rigidity_improvement: Option<f64>,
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
}

impl<'r> sqlx::FromRow<'r, AnyRow> for Evaluation {
    fn from_row(r: &'r AnyRow) -> Result<Self, sqlx::Error> {
        Ok(Evaluation {
            id: r.try_get("id")?,
            client_uuid: r.try_get("client_uuid")?,
            patient_id: r.try_get("patient_id")?,
            recorded_at: r.try_get("recorded_at")?,
            limb: r.try_get("limb")?,
            methodology: r.try_get("methodology")?,
            max_flexion: r.try_get("max_flexion")?,
            max_extension: r.try_get("max_extension")?,
            max_pronation: r.try_get("max_pronation")?,
            max_supination: r.try_get("max_supination")?,
            max_radial_deviation: r.try_get("max_radial_deviation")?,
            max_ulnar_deviation: r.try_get("max_ulnar_deviation")?,
            max_rigidity_improvement: r.try_get("max_rigidity_improvement")?,
            discarded: flag(r, "discarded")?,
            user_id: r.try_get("user_id")?,
            username: r.try_get("username")?,
            first_name: r.try_get("first_name")?,
            last_name: r.try_get("last_name")?,
            institution_id: r.try_get("institution_id")?,
            institution_name: r.try_get("institution_name")?,
            raw_log_size: r.try_get("raw_log_size")?,
            created_at: r.try_get("created_at")?,
        })
    }
}

impl Evaluation {
    /// The seven maxima in [`MEASURES`] order.
    pub fn measures(&self) -> [Option<f64>; 7] {
        [
            self.max_flexion,
            self.max_extension,
            self.max_pronation,
            self.max_supination,
            self.max_radial_deviation,
            self.max_ulnar_deviation,
            self.max_rigidity_improvement,
        ]
    }
}

const SELECT_EVAL: &str = "SELECT e.id, e.client_uuid, e.patient_id, e.recorded_at, e.limb, e.methodology, \
    e.max_flexion, e.max_extension, e.max_pronation, e.max_supination, e.max_radial_deviation, \
    e.max_ulnar_deviation, e.max_rigidity_improvement, e.discarded, e.user_id, u.username, \
    u.first_name, u.last_name, e.institution_id, i.name AS institution_name, \
    r.size_bytes AS raw_log_size, e.created_at \
    FROM evaluations e JOIN users u ON u.id = e.user_id JOIN institutions i ON i.id = e.institution_id \
    LEFT JOIN raw_logs r ON r.evaluation_id = e.id";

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
    /// `left` / `right`.
    pub limb: Option<String>,
    /// `active` / `passive`.
    pub methodology: Option<String>,
    /// Minimum of each maximum, in [`MEASURES`] order.
    pub min: [Option<f64>; 7],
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
    if let Some(l) = &f.limb {
        w.push("e.limb = ?", [Bind::Text(l.clone())]);
    }
    if let Some(m) = &f.methodology {
        w.push("e.methodology = ?", [Bind::Text(m.clone())]);
    }
    for ((col, _), min) in MEASURES.iter().zip(f.min) {
        if let Some(v) = min {
            w.push(&format!("e.{col} >= ?"), [Bind::Float(v)]);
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
        SELECT_EVAL,
        "ORDER BY e.recorded_at DESC, e.id DESC",
        w,
        limit,
        offset,
    )
    .await
}

/// One evaluation, if `scope` may see it.
pub async fn get(db: &Db, scope: Scope, id: i64) -> Result<Option<Evaluation>, sqlx::Error> {
    let mut w = Where::default();
    w.push("e.id = ?", [Bind::Int(id)]);
    scope.apply(&mut w);
    let sql = format!("{SELECT_EVAL} {}", w.sql());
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
    /// `left` / `right`.
    pub limb: String,
    /// `active` / `passive`.
    pub methodology: String,
    /// Maxima in [`MEASURES`] order.
    pub measures: [Option<f64>; 7],
    /// Raw log file name and bytes, if any.
    pub raw_log: Option<(String, Vec<u8>)>,
}

/// Why an evaluation could not be stored.
#[derive(Debug, thiserror::Error)]
pub enum InsertError {
    /// An evaluation with this client UUID exists already; carries its id.
    #[error("an evaluation with this client UUID exists already")]
    Duplicate(i64),
    /// The recording user has no institution.
    #[error("the user belongs to no institution")]
    NoInstitution,
    /// The raw log is larger than [`MAX_RAW_LOG_BYTES`].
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
        .is_some_and(|(_, b)| b.len() > MAX_RAW_LOG_BYTES)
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
    let row: Result<(i64,), sqlx::Error> = sqlx::query_as(
        "INSERT INTO evaluations (client_uuid, user_id, institution_id, patient_id, recorded_at, limb, methodology, \
         max_flexion, max_extension, max_pronation, max_supination, max_radial_deviation, max_ulnar_deviation, \
         max_rigidity_improvement, discarded, created_at) \
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13, $14, $15, $16) RETURNING id",
    )
    .bind(&e.client_uuid)
    .bind(e.user_id)
    .bind(institution_id)
    .bind(&e.patient_id)
    .bind(e.recorded_at)
    .bind(&e.limb)
    .bind(&e.methodology)
    .bind(e.measures[0])
    .bind(e.measures[1])
    .bind(e.measures[2])
    .bind(e.measures[3])
    .bind(e.measures[4])
    .bind(e.measures[5])
    .bind(e.measures[6])
    .bind(0_i64)
    .bind(now)
    .fetch_one(&mut *tx)
    .await;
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
