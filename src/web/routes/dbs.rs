//! `GET /dbs/sessions/{id}`: a deep brain stimulation session: its trials sorted by rigidity
//! improvement with the best setting marked, and improvement against amplitude per electrode
//! track and depth. Visible as its evaluations are: users of its institution (valid trials),
//! administrators (discarded trials listed greyed, never the best).

use super::path_id;
use super::patients;
use crate::db::dbs::{self, Trial};
use crate::db::institutions;
use crate::records::session;
use crate::web::auth::extractors::Signed;
use crate::web::context::Ctx;
use crate::web::error::{AppError, render};
use crate::web::state::AppState;
use crate::web::views;
use askama::Template;
use axum::Router;
use axum::extract::{Path, State};
use axum::response::Response;
use axum::routing::get;

/// Routes of this area.
pub fn router() -> Router<AppState> {
    Router::new().route("/dbs/sessions/{id}", get(page))
}

/// One trial as listed.
pub struct TrialLine {
    pub id: i64,
    pub when: String,
    pub iso: String,
    pub setting: String,
    pub track: String,
    pub depth: String,
    pub contact: i64,
    pub amplitude: String,
    pub pulse_width: String,
    pub frequency: String,
    pub improvement: String,
    pub best: bool,
    pub discarded: bool,
}

#[derive(Template)]
#[template(path = "dbs/session.html")]
struct SessionPage {
    ctx: Ctx,
    patient_id: String,
    patient_url: String,
    institution: String,
    side: String,
    started: String,
    trials: Vec<TrialLine>,
    best: Option<String>,
    chart: String,
}

fn line(t: &Trial, best: bool) -> TrialLine {
    TrialLine {
        id: t.evaluation_id,
        when: views::display_utc(t.recorded_at),
        iso: views::iso_utc(t.recorded_at),
        setting: format!(
            "{}, {:+.1} mm, contact {}, {:.1} mA, {:.0} µs, {:.0} Hz",
            t.electrode_track,
            t.depth_mm,
            t.contact,
            t.amplitude_ma,
            t.pulse_width_us,
            t.frequency_hz
        ),
        track: t.electrode_track.clone(),
        depth: format!("{:+.1}", t.depth_mm),
        contact: t.contact,
        amplitude: format!("{:.1}", t.amplitude_ma),
        pulse_width: format!("{:.0}", t.pulse_width_us),
        frequency: format!("{:.0}", t.frequency_hz),
        improvement: views::measure(t.improvement),
        best,
        discarded: t.discarded,
    }
}

async fn page(
    State(state): State<AppState>,
    ctx: Ctx,
    Signed(me): Signed,
    Path(id): Path<String>,
) -> Result<Response, AppError> {
    let s = dbs::session(&state.db, path_id(&id)?)
        .await?
        .ok_or(AppError::NotFound)?;
    if !me.is_admin && me.institution_id != Some(s.institution_id) {
        return Err(AppError::NotFound);
    }
    let trials = dbs::trials(&state.db, s.id, me.is_admin).await?;
    if trials.is_empty() {
        // Every trial was discarded: for a user the session holds nothing.
        return Err(AppError::NotFound);
    }
    let chart = session::chart(&trials);
    let (ranked, best) = session::ranked(trials);
    let lines: Vec<TrialLine> = ranked
        .iter()
        .enumerate()
        .map(|(i, t)| line(t, Some(i) == best))
        .collect();
    Ok(render(&SessionPage {
        ctx,
        best: best.map(|i| lines[i].setting.clone()),
        patient_url: patients::url(s.institution_id, &s.patient_id),
        institution: institutions::name_of(&state.db, s.institution_id)
            .await?
            .unwrap_or_default(),
        started: views::display_utc(s.started_at),
        side: s.side,
        patient_id: s.patient_id,
        trials: lines,
        chart,
    }))
}
