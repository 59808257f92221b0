//! `GET /evaluations/new`: the evaluation page, where a clinician measures a patient. The page
//! is a shell; its script (`static/js/evaluation/`) and the WebAssembly module (`/pkg/…`) do the
//! recording in the browser and upload through the REST API.

use crate::domain::{Measure, Unit};
use crate::web::assets;
use crate::web::auth::extractors::Signed;
use crate::web::context::Ctx;
use crate::web::error::{AppError, render};
use crate::web::state::AppState;
use askama::Template;
use axum::extract::State;
use axum::response::Response;
use bioglove_core::session::CheckPose;

/// The evaluation page.
#[derive(Template)]
#[template(path = "evaluations/new.html")]
pub struct NewEvaluationPage {
    /// Page context.
    pub ctx: Ctx,
    /// The signed-in user's id: the outbox in the browser belongs to it.
    pub user_id: i64,
    /// Vendored chart library.
    pub uplot_js: &'static str,
    /// Its style sheet.
    pub uplot_css: &'static str,
    /// Vendored 3D library (an ES module).
    pub three_js: &'static str,
    /// The three angle pairs' cards.
    pub pairs: Vec<PairCard>,
    /// The finish dialog's maxima: (API field name, label, largest value).
    pub fields: Vec<(&'static str, String, &'static str)>,
    /// How long a sign-in lasts, hours (the page says so when it has ended).
    pub session_max_hours: i64,
    /// The glove check's poses: (the module's name, label).
    pub check_poses: Vec<(&'static str, String)>,
}

#[derive(Clone, Copy)]
/// One angle pair's card: its button's name (the wasm module's), title and two sides.
pub struct PairCard {
    /// `flexion_extension`, `pronation_supination`, `radial_ulnar`.
    pub name: &'static str,
    /// Heading.
    pub title: &'static str,
    /// (`positive`/`negative`, label): the positive side as the core signs it first.
    pub sides: [(&'static str, &'static str); 2],
}

const PAIRS: [PairCard; 3] = [
    PairCard {
        name: "flexion_extension",
        title: "Flexion / extension",
        sides: [("positive", "Flexion"), ("negative", "Extension")],
    },
    PairCard {
        name: "pronation_supination",
        title: "Pronation / supination",
        sides: [("positive", "Pronation"), ("negative", "Supination")],
    },
    PairCard {
        name: "radial_ulnar",
        title: "Ulnar / radial deviation",
        sides: [
            ("positive", "Ulnar deviation"),
            ("negative", "Radial deviation"),
        ],
    },
];

/// `GET /evaluations/new`. Only users of an institution record evaluations (the upload is
/// filed under it).
pub async fn page(
    State(state): State<AppState>,
    ctx: Ctx,
    Signed(me): Signed,
) -> Result<Response, AppError> {
    if me.institution_id.is_none() {
        return Err(AppError::Forbidden);
    }
    Ok(render(&NewEvaluationPage {
        ctx,
        user_id: me.id,
        uplot_js: assets::UPLOT_JS,
        uplot_css: assets::UPLOT_CSS,
        three_js: assets::THREE_JS,
        pairs: PAIRS.to_vec(),
        fields: Measure::ALL
            .into_iter()
            .map(|m| {
                let (unit, max) = match m.unit() {
                    Unit::Degrees => ("°", "180"),
                    Unit::Percent => ("%", "100"),
                };
                (m.field(), format!("{} ({unit})", m.label()), max)
            })
            .collect(),
        session_max_hours: state.settings.session_max_hours,
        check_poses: CheckPose::ALL
            .into_iter()
            .map(|p| (p.name(), p.to_string()))
            .collect(),
    }))
}
