//! Deep brain stimulation sessions and their rigidity trials (migration 0008): a trial is an
//! evaluation uploaded with a stimulation setting; trials with the same session UUID form one
//! session of one patient, institution and side.

use super::{Db, now_ms};
use bioglove_wire::dbs::StimulationTrial;
use sqlx::Row as _;

/// One session.
#[derive(Clone, Debug)]
pub struct Session {
    /// Surrogate key (the session page's id).
    pub id: i64,
    /// The client's UUID of it.
    pub client_uuid: String,
    /// The institution it belongs to.
    pub institution_id: i64,
    /// The patient.
    pub patient_id: String,
    /// `left` or `right`.
    pub side: String,
    /// When its first trial was recorded (UTC ms).
    pub started_at: i64,
}

/// One trial with its evaluation's figures.
#[derive(Clone, Debug)]
pub struct Trial {
    /// The evaluation.
    pub evaluation_id: i64,
    /// When it was recorded (UTC ms).
    pub recorded_at: i64,
    /// Its rigidity improvement, percent (`None`: not measured).
    pub improvement: Option<f64>,
    /// Discarded evaluations are listed greyed for administrators and never the best.
    pub discarded: bool,
    /// Microelectrode track.
    pub electrode_track: String,
    /// Depth, mm.
    pub depth_mm: f64,
    /// Contact.
    pub contact: i64,
    /// Amplitude, mA.
    pub amplitude_ma: f64,
    /// Pulse width, µs.
    pub pulse_width_us: f64,
    /// Frequency, Hz.
    pub frequency_hz: f64,
}

/// Why a trial could not be stored.
#[derive(Debug, thiserror::Error)]
pub enum TrialError {
    /// The session UUID names a session of another patient, institution or side.
    #[error("{0}")]
    OtherSession(String),
    /// The database failed.
    #[error(transparent)]
    Db(#[from] sqlx::Error),
}

/// Stores the trial of evaluation `evaluation_id` (just inserted in `conn`'s transaction),
/// creating its session with the first trial.
pub async fn store_trial(
    conn: &mut sqlx::AnyConnection,
    evaluation_id: i64,
    t: &StimulationTrial,
) -> Result<(), TrialError> {
    let side = t.side.as_str();
    sqlx::query(
        "INSERT INTO dbs_sessions (client_uuid, institution_id, patient_id, side, started_at, created_at) \
         SELECT $1, e.institution_id, e.patient_id, $2, e.recorded_at, $3 FROM evaluations e WHERE e.id = $4 \
         ON CONFLICT (client_uuid) DO NOTHING",
    )
    .bind(t.session_uuid.to_ascii_lowercase())
    .bind(side)
    .bind(now_ms())
    .bind(evaluation_id)
    .execute(&mut *conn)
    .await?;
    let row = sqlx::query(
        "SELECT s.id, s.side, s.institution_id AS si, s.patient_id AS sp, e.institution_id AS ei, \
         e.patient_id AS ep FROM dbs_sessions s, evaluations e WHERE s.client_uuid = $1 AND e.id = $2",
    )
    .bind(t.session_uuid.to_ascii_lowercase())
    .bind(evaluation_id)
    .fetch_one(&mut *conn)
    .await?;
    let session_id: i64 = row.try_get("id")?;
    let same = row.try_get::<i64, _>("si")? == row.try_get::<i64, _>("ei")?
        && row.try_get::<String, _>("sp")? == row.try_get::<String, _>("ep")?;
    if !same {
        return Err(TrialError::OtherSession(
            "dbs.session_uuid names the session of another patient; a new session needs a new UUID"
                .into(),
        ));
    }
    if row.try_get::<String, _>("side")? != side {
        return Err(TrialError::OtherSession(format!(
            "dbs.side: the session is of the {} side",
            row.try_get::<String, _>("side")?
        )));
    }
    sqlx::query(
        "INSERT INTO dbs_trials (evaluation_id, session_id, electrode_track, depth_mm, contact, \
         amplitude_ma, pulse_width_us, frequency_hz) VALUES ($1, $2, $3, $4, $5, $6, $7, $8)",
    )
    .bind(evaluation_id)
    .bind(session_id)
    .bind(&t.electrode_track)
    .bind(t.depth_mm)
    .bind(i64::from(t.contact))
    .bind(t.amplitude_ma)
    .bind(t.pulse_width_us)
    .bind(t.frequency_hz)
    .execute(&mut *conn)
    .await?;
    Ok(())
}

/// The columns [`trial_from_row`] reads, for a query that joins `dbs_trials t` and
/// `dbs_sessions s` (left joins: NULL when the evaluation is no trial).
pub const TRIAL_COLUMNS: &str = "s.id AS dbs_session_id, s.client_uuid AS dbs_session_uuid, \
    s.side AS dbs_side, t.electrode_track, t.depth_mm, t.contact, t.amplitude_ma, \
    t.pulse_width_us, t.frequency_hz";

/// The setting in a row with [`TRIAL_COLUMNS`], with its session's id; `None` for no trial.
pub fn trial_from_row(
    r: &sqlx::any::AnyRow,
) -> Result<Option<(i64, StimulationTrial)>, sqlx::Error> {
    let Some(session_id) = r.try_get::<Option<i64>, _>("dbs_session_id")? else {
        return Ok(None);
    };
    let side: String = r.try_get("dbs_side")?;
    Ok(Some((
        session_id,
        StimulationTrial {
            session_uuid: r.try_get("dbs_session_uuid")?,
            side: side.parse().map_err(|e| sqlx::Error::ColumnDecode {
                index: "dbs_side".into(),
                source: Box::new(e),
            })?,
            electrode_track: r.try_get("electrode_track")?,
            depth_mm: r.try_get("depth_mm")?,
            contact: u8::try_from(r.try_get::<i64, _>("contact")?).unwrap_or(u8::MAX),
            amplitude_ma: r.try_get("amplitude_ma")?,
            pulse_width_us: r.try_get("pulse_width_us")?,
            frequency_hz: r.try_get("frequency_hz")?,
        },
    )))
}

/// A session, if it exists.
pub async fn session(db: &Db, id: i64) -> Result<Option<Session>, sqlx::Error> {
    let row = sqlx::query(
        "SELECT id, client_uuid, institution_id, patient_id, side, started_at FROM dbs_sessions WHERE id = $1",
    )
    .bind(id)
    .fetch_optional(db.pool())
    .await?;
    row.map(|r| {
        Ok(Session {
            id: r.try_get("id")?,
            client_uuid: r.try_get("client_uuid")?,
            institution_id: r.try_get("institution_id")?,
            patient_id: r.try_get("patient_id")?,
            side: r.try_get("side")?,
            started_at: r.try_get("started_at")?,
        })
    })
    .transpose()
}

/// The trials of a session in the order they were recorded; `with_discarded` for administrators.
pub async fn trials(
    db: &Db,
    session_id: i64,
    with_discarded: bool,
) -> Result<Vec<Trial>, sqlx::Error> {
    let rows = sqlx::query(
        "SELECT e.id, e.recorded_at, e.max_rigidity_improvement, e.discarded, t.electrode_track, \
         t.depth_mm, t.contact, t.amplitude_ma, t.pulse_width_us, t.frequency_hz \
         FROM dbs_trials t JOIN evaluations e ON e.id = t.evaluation_id \
         WHERE t.session_id = $1 AND (e.discarded = 0 OR $2 = 1) ORDER BY e.recorded_at, e.id",
    )
    .bind(session_id)
    .bind(i64::from(with_discarded))
    .fetch_all(db.pool())
    .await?;
    rows.iter()
        .map(|r| {
            Ok(Trial {
                evaluation_id: r.try_get("id")?,
                recorded_at: r.try_get("recorded_at")?,
                improvement: r.try_get("max_rigidity_improvement")?,
                discarded: super::flag(r, "discarded")?,
                electrode_track: r.try_get("electrode_track")?,
                depth_mm: r.try_get("depth_mm")?,
                contact: r.try_get("contact")?,
                amplitude_ma: r.try_get("amplitude_ma")?,
                pulse_width_us: r.try_get("pulse_width_us")?,
                frequency_hz: r.try_get("frequency_hz")?,
            })
        })
        .collect()
}
