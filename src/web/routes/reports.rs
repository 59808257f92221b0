//! Printable reports: `GET /evaluations/{id}/report` (one evaluation) and `GET /patient/report`
//! (a patient's history, the patient page's query string). Standalone pages without the
//! navigation, laid out for A4 or US Letter (`?paper=letter`) by a print stylesheet; the browser
//! prints them to paper or PDF.

use super::evaluations::visible;
use super::path_id;
use super::patients::{self, History, PatientQuery};
use crate::db::{evaluations, preferences, uploads};
use crate::records::reference;
use crate::records::report::{self, MeasureRow};
use crate::web::auth::extractors::Signed;
use crate::web::error::{AppError, render};
use crate::web::forms::Query;
use crate::web::state::AppState;
use crate::web::views;
use askama::Template;
use axum::Router;
use axum::extract::{Path, State};
use axum::response::Response;
use axum::routing::get;
use serde::Deserialize;

/// Routes of this area.
pub fn router() -> Router<AppState> {
    Router::new()
        .route("/evaluations/{id}/report", get(evaluation_report))
        .route("/patient/report", get(patient_report))
}

/// The paper a report is laid out for.
pub struct Paper {
    /// `a4` or `letter` (the body's class and the CSS named page).
    pub name: &'static str,
    /// The other paper's name and label, for the switch link.
    pub other: (&'static str, &'static str),
}

impl Paper {
    /// The link to the same report on the other paper.
    pub fn switch_url(&self, self_url: &str) -> String {
        let sep = if self_url.contains('?') { '&' } else { '?' };
        format!("{self_url}{sep}paper={}", self.other.0)
    }

    fn from_query(q: &str) -> Paper {
        if q.eq_ignore_ascii_case("letter") {
            Paper {
                name: "letter",
                other: ("a4", "A4"),
            }
        } else {
            Paper {
                name: "a4",
                other: ("letter", "US Letter"),
            }
        }
    }
}

#[derive(Debug, Default, Deserialize)]
#[serde(default)]
struct PaperQuery {
    paper: String,
}

#[derive(Template)]
#[template(path = "reports/evaluation.html")]
struct EvaluationReport {
    paper: Paper,
    self_url: String,
    institution: String,
    patient_id: String,
    patient_url: String,
    when: String,
    iso: String,
    clinician: String,
    limb: &'static str,
    methodology: &'static str,
    discarded: bool,
    sensor_position: String,
    algorithm: String,
    notes: String,
    dbs: String,
    rows: Vec<MeasureRow>,
    targets_are_defaults: bool,
    /// The quality marks in words; `None`: recorded without them.
    quality: Option<crate::records::quality::Shown>,
    /// The angles over the evaluation (SVG), as on the detail page.
    chart: Option<String>,
    printed: String,
    citations: [&'static str; 6],
}

async fn evaluation_report(
    State(state): State<AppState>,
    Signed(me): Signed,
    Path(id): Path<String>,
    Query(q): Query<PaperQuery>,
) -> Result<Response, AppError> {
    let id = path_id(&id)?;
    let (_, e) = visible(&state, &me, id).await?;
    let extras = uploads::extras(&state.db, &[id]).await?.remove(&id);
    let raw = evaluations::raw_log_info(&state.db, id).await?;
    let chart = super::evaluations::chart_of(&state, id, e.limb, raw.as_ref()).await?;
    // The recording clinician's targets: the report reads the same whoever prints it.
    let saved = preferences::get(&state.db, e.user_id).await?;
    let text = |v: Option<String>| v.unwrap_or_default();
    let (sensor_position, algorithm, notes, dbs) = match extras {
        Some(x) => (
            text(x.sensor_position),
            text(x.algorithm),
            text(x.notes),
            x.dbs
                .map(|(_, t)| crate::web::routes::evaluations::views::setting_text(&t))
                .unwrap_or_default(),
        ),
        None => Default::default(),
    };
    Ok(render(&EvaluationReport {
        paper: Paper::from_query(&q.paper),
        self_url: format!("/evaluations/{id}/report"),
        rows: report::rows(&e.measures, &saved.unwrap_or_default()),
        targets_are_defaults: saved.is_none(),
        quality: crate::records::quality::shown(e.quality.as_ref()),
        chart,
        institution: e.institution_name.clone(),
        patient_url: patients::url(e.institution_id, &e.patient_id),
        when: views::display_utc(e.recorded_at),
        iso: views::iso_utc(e.recorded_at),
        clinician: format!("{} {} ({})", e.first_name, e.last_name, e.username)
            .trim()
            .to_owned(),
        limb: e.limb.as_str(),
        methodology: e.methodology.as_str(),
        discarded: e.discarded,
        sensor_position,
        algorithm,
        notes,
        dbs,
        printed: views::display_utc(crate::db::now_ms()),
        citations: reference::CITATIONS,
        patient_id: e.patient_id,
    }))
}

#[derive(Template)]
#[template(path = "reports/patient.html")]
struct PatientReport {
    paper: Paper,
    self_url: String,
    h: History,
    printed: String,
}

async fn patient_report(
    State(state): State<AppState>,
    Signed(me): Signed,
    Query(q): Query<PatientQuery>,
) -> Result<Response, AppError> {
    let h = patients::load(&state, &me, &q.institution, &q.id).await?;
    Ok(render(&PatientReport {
        paper: Paper::from_query(&q.paper),
        self_url: h.report_url(),
        h,
        printed: views::display_utc(crate::db::now_ms()),
    }))
}
