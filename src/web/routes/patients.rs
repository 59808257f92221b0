//! `GET /patient?institution=ID&id=PATIENT`: one patient's evaluations in one institution, a
//! trend chart per movement (left and right as separate series) with the reference ranges, one
//! limb as a percentage of the other, and the changes between evaluations, each a change only
//! beyond the minimal detectable change.
//!
//! A patient is an institution's own code: users see their institution's patients (valid
//! evaluations only), administrators any institution's (discarded evaluations listed, greyed,
//! and left out of the charts).

use crate::db::evaluations::{self as evals, Evaluation, MAX_PATIENT_EVALUATIONS, Scope};
use crate::db::institutions;
use crate::db::users::User;
use crate::domain::Measure;
use crate::records::history::{self, MeasureHistory, Verdict};
use crate::records::{chart, reference};
use crate::web::auth::extractors::Signed;
use crate::web::context::Ctx;
use crate::web::error::{AppError, render};
use crate::web::forms::Query;
use crate::web::state::AppState;
use crate::web::views;
use askama::Template;
use axum::Router;
use axum::extract::State;
use axum::response::Response;
use axum::routing::get;
use serde::Deserialize;

/// Routes of this area.
pub fn router() -> Router<AppState> {
    Router::new().route("/patient", get(page))
}

/// The link to a patient's page.
pub fn url(institution_id: i64, patient_id: &str) -> String {
    let q = form_urlencoded::Serializer::new(String::new())
        .append_pair("institution", &institution_id.to_string())
        .append_pair("id", patient_id)
        .finish();
    format!("/patient?{q}")
}

/// The query string of the patient page and its report.
#[derive(Debug, Default, Deserialize)]
#[serde(default)]
pub struct PatientQuery {
    pub institution: String,
    pub id: String,
    /// `a4` (default) or `letter` (the report).
    pub paper: String,
}

/// One change as the page lists it.
pub struct ChangeLine {
    pub limb: &'static str,
    pub methodology: &'static str,
    pub from: String,
    pub to: String,
    pub delta: String,
    /// `increased`, `decreased`, `within` or `plain` (a CSS class and the test's hook).
    pub class: &'static str,
    pub text: String,
}

/// One movement's section.
pub struct MeasureSection {
    pub measure: Measure,
    pub svg: String,
    pub normal: String,
    pub functional: String,
    pub contralateral: String,
    pub changes: Vec<ChangeLine>,
}

/// One evaluation of the list.
pub struct EvalLine {
    pub id: i64,
    pub iso: String,
    pub when: String,
    pub limb: &'static str,
    pub methodology: &'static str,
    pub measures: Vec<String>,
    pub clinician: String,
    pub discarded: bool,
}

/// A patient's history, as the page and the printed report show it.
pub struct History {
    pub patient_id: String,
    pub institution: String,
    pub institution_id: i64,
    pub back: &'static str,
    pub sections: Vec<MeasureSection>,
    pub evaluations: Vec<EvalLine>,
    pub truncated: bool,
    pub mdc: f64,
    pub mdc_source: &'static str,
    /// The source of the minimal detectable change from two evaluations' uncertainties.
    pub mdc_marks_source: &'static str,
    pub citations: [&'static str; 6],
    pub measures: [Measure; Measure::COUNT],
}

impl History {
    /// The link to the printable report of this history.
    pub fn report_url(&self) -> String {
        url(self.institution_id, &self.patient_id).replacen("/patient?", "/patient/report?", 1)
    }
}

#[derive(Template)]
#[template(path = "patients/history.html")]
pub struct PatientPage {
    pub ctx: Ctx,
    pub h: History,
}

/// `(beyond ±X°…)`: the minimal detectable change a change was judged by.
fn beyond(c: &history::Change, unit: &str) -> String {
    match (c.mdc, c.mdc_from_marks) {
        (Some(mdc), true) => {
            format!(" (beyond ±{mdc:.1}{unit}, from the uncertainty of both evaluations)")
        }
        (Some(mdc), false) => format!(" (beyond ±{mdc}{unit})"),
        (None, _) => String::new(),
    }
}

fn change_line(m: Measure, c: &history::Change) -> ChangeLine {
    let unit = m.unit().symbol();
    let (class, text) = match c.verdict {
        Verdict::Increased => (
            "increased",
            format!("increased by {:.1}{unit}{}", c.delta, beyond(c, unit)),
        ),
        Verdict::Decreased => (
            "decreased",
            format!("decreased by {:.1}{unit}{}", -c.delta, beyond(c, unit)),
        ),
        Verdict::WithinError if c.mdc_from_marks => (
            "within",
            format!(
                "within measurement error (±{:.1}{unit}, from the uncertainty of both evaluations)",
                c.mdc.unwrap_or_default()
            ),
        ),
        Verdict::WithinError => (
            "within",
            format!(
                "within measurement error (±{}{unit})",
                c.mdc.unwrap_or_default()
            ),
        ),
        Verdict::NoMdc => ("plain", "no minimal detectable change is known".to_owned()),
    };
    ChangeLine {
        limb: c.limb.as_str(),
        methodology: c.methodology.as_str(),
        from: views::display_utc(c.from.at_ms),
        to: views::display_utc(c.to.at_ms),
        delta: format!("{:+.1}{unit}", c.delta),
        class,
        text,
    }
}

fn section(h: &MeasureHistory) -> MeasureSection {
    let m = h.measure;
    let r = reference::of(m);
    let contralateral = match &h.contralateral {
        None => "Both limbs have not been measured the same way yet.".to_owned(),
        Some(c) => match c.left_of_right_pct {
            Some(pct) => format!(
                "Latest {} values: left {:.1}{u}, right {:.1}{u}; left is {pct:.0}% of right.",
                c.methodology.as_str(),
                c.left,
                c.right,
                u = m.unit().symbol()
            ),
            None => "The right limb's latest value is 0: no percentage.".to_owned(),
        },
    };
    MeasureSection {
        measure: m,
        svg: chart::svg(h, &format!("chart-{}", m.field())),
        normal: r
            .map(|r| format!("{}° ({})", r.normal.deg, r.normal.source))
            .unwrap_or_default(),
        functional: r
            .map(|r| {
                let alt = r
                    .functional_alt
                    .map(|a| format!("; {}° ({})", a.deg, a.source))
                    .unwrap_or_default();
                format!("{}° ({}){alt}", r.functional.deg, r.functional.source)
            })
            .unwrap_or_default(),
        contralateral,
        changes: h.changes.iter().map(|c| change_line(m, c)).collect(),
    }
}

fn eval_line(e: &Evaluation) -> EvalLine {
    EvalLine {
        id: e.id,
        iso: views::iso_utc(e.recorded_at),
        when: views::display_utc(e.recorded_at),
        limb: e.limb.as_str(),
        methodology: e.methodology.as_str(),
        measures: e.measures.values().map(|v| views::measure(*v)).collect(),
        clinician: format!("{} {}", e.first_name, e.last_name)
            .trim()
            .to_owned(),
        discarded: e.discarded,
    }
}

/// The history of patient `id` of institution `institution` (as the query string gives them),
/// if `me` may see it; otherwise not found.
pub async fn load(
    state: &AppState,
    me: &User,
    institution: &str,
    id: &str,
) -> Result<History, AppError> {
    let wanted: Option<i64> = institution.trim().parse().ok();
    // Users: their own institution only; any other is simply not found.
    let (scope, institution_id) = if me.is_admin {
        let inst = wanted.or(me.institution_id).ok_or(AppError::NotFound)?;
        (Scope::Everything, inst)
    } else {
        let own = me.institution_id.ok_or(AppError::NotFound)?;
        if wanted.is_some_and(|w| w != own) {
            return Err(AppError::NotFound);
        }
        (Scope::Institution(own), own)
    };
    let patient_id = id.trim().to_owned();
    if patient_id.is_empty() {
        return Err(AppError::NotFound);
    }
    let evaluations = evals::of_patient(&state.db, scope, institution_id, &patient_id).await?;
    if evaluations.is_empty() {
        return Err(AppError::NotFound);
    }
    let institution = institutions::name_of(&state.db, institution_id)
        .await?
        .unwrap_or_default();
    let sections = Measure::ALL
        .into_iter()
        .map(|m| history::of_measure(m, &evaluations))
        .filter(|h| !h.left.is_empty() || !h.right.is_empty())
        .map(|h| section(&h))
        .collect();
    Ok(History {
        back: if me.is_admin && me.institution_id != Some(institution_id) {
            "/admin/evaluations"
        } else {
            "/evaluations"
        },
        truncated: evaluations.len() as i64 >= MAX_PATIENT_EVALUATIONS,
        evaluations: evaluations.iter().map(eval_line).collect(),
        patient_id,
        institution,
        institution_id,
        sections,
        mdc: reference::MDC_DEG,
        mdc_source: reference::MDC_SOURCE,
        mdc_marks_source: reference::MDC_FROM_SEM_SOURCE,
        citations: reference::CITATIONS,
        measures: Measure::ALL,
    })
}

async fn page(
    State(state): State<AppState>,
    ctx: Ctx,
    Signed(me): Signed,
    Query(q): Query<PatientQuery>,
) -> Result<Response, AppError> {
    let h = load(&state, &me, &q.institution, &q.id).await?;
    Ok(render(&PatientPage { ctx, h }))
}
