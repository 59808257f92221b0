//! `/account/preferences`: the signed-in user's target per movement ("% of target" on the
//! evaluation page and in reports), the page form of `GET/PUT/DELETE /api/v1/preferences` on the
//! same store. Plain forms: it works without JavaScript.

use super::see_other;
use crate::db::preferences;
use crate::web::auth::extractors::Signed;
use crate::web::context::Ctx;
use crate::web::error::{AppError, render};
use crate::web::flash::set_flash;
use crate::web::forms::Form;
use crate::web::state::AppState;
use askama::Template;
use axum::Router;
use axum::extract::State;
use axum::http::StatusCode;
use axum::response::Response;
use axum::routing::{get, post};
use bioglove_core::session::{Movement, Targets};
use bioglove_wire::{DEGREES_MAX, MovementTargets, Preferences, movement_field};
use std::collections::HashMap;

/// Routes of this area.
pub fn router() -> Router<AppState> {
    Router::new()
        .route("/account/preferences", get(page).post(save))
        .route(
            "/account/preferences/reset",
            post(reset).get(|| async { see_other("/account/preferences") }),
        )
}

/// One movement's input.
struct TargetRow {
    /// Form field name, as in the API (`flexion`, …, `ulnar_deviation`).
    name: &'static str,
    label: &'static str,
    /// As shown in the input (what was typed, after a refused save).
    value: String,
    default: String,
    invalid: bool,
}

#[derive(Template)]
#[template(path = "account/preferences.html")]
struct PreferencesPage {
    ctx: Ctx,
    rows: Vec<TargetRow>,
    errors: Vec<String>,
    max: f64,
}

fn label(m: Movement) -> &'static str {
    match m {
        Movement::Flexion => "Flexion",
        Movement::Extension => "Extension",
        Movement::Pronation => "Pronation",
        Movement::Supination => "Supination",
        Movement::RadialDeviation => "Radial deviation",
        Movement::UlnarDeviation => "Ulnar deviation",
    }
}

fn degrees(v: f64) -> String {
    // 80 not 80.0; a typed 42.5 stays 42.5.
    format!("{v}")
}

fn rows(value: impl Fn(Movement) -> String, invalid: &[&str]) -> Vec<TargetRow> {
    let defaults = Targets::default();
    Movement::ALL
        .into_iter()
        .map(|m| TargetRow {
            name: movement_field(m),
            label: label(m),
            value: value(m),
            default: degrees(defaults.of(m)),
            invalid: invalid.contains(&movement_field(m)),
        })
        .collect()
}

async fn page(
    State(state): State<AppState>,
    ctx: Ctx,
    Signed(me): Signed,
) -> Result<Response, AppError> {
    let targets = preferences::get(&state.db, me.id)
        .await?
        .unwrap_or_default();
    Ok(render(&PreferencesPage {
        ctx,
        rows: rows(|m| degrees(targets.of(m)), &[]),
        errors: Vec::new(),
        max: DEGREES_MAX,
    }))
}

/// Saves the six targets, or shows the page again with what is wrong (nothing stored then).
async fn save(
    State(state): State<AppState>,
    ctx: Ctx,
    Signed(me): Signed,
    Form(f): Form<HashMap<String, String>>,
) -> Result<Response, AppError> {
    let typed = |m: Movement| {
        f.get(movement_field(m))
            .map(|s| s.trim().to_owned())
            .unwrap_or_default()
    };
    let mut errors = Vec::new();
    let mut invalid = Vec::new();
    let mut number = |m: Movement| match typed(m).parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 && v <= DEGREES_MAX => v,
        _ => {
            errors.push(format!(
                "{}: enter a target of more than 0 and at most {DEGREES_MAX}°.",
                label(m)
            ));
            invalid.push(movement_field(m));
            f64::NAN
        }
    };
    let targets = Targets {
        flexion_deg: number(Movement::Flexion),
        extension_deg: number(Movement::Extension),
        pronation_deg: number(Movement::Pronation),
        supination_deg: number(Movement::Supination),
        radial_deg: number(Movement::RadialDeviation),
        ulnar_deg: number(Movement::UlnarDeviation),
    };
    // The API's rule as well, so the two can never disagree about what is a valid target.
    let checked = Preferences {
        targets: MovementTargets::from(targets),
    }
    .validate();
    if !errors.is_empty() || checked.is_err() {
        if errors.is_empty() {
            errors.push("The targets were not valid.".into());
        }
        let mut r = render(&PreferencesPage {
            ctx,
            rows: rows(typed, &invalid),
            errors,
            max: DEGREES_MAX,
        });
        *r.status_mut() = StatusCode::UNPROCESSABLE_ENTITY;
        return Ok(r);
    }
    preferences::put(&state.db, me.id, &targets).await?;
    set_flash(
        &ctx.session,
        "ok",
        "Targets saved: new evaluations use them.",
    )
    .await?;
    Ok(see_other("/account/preferences"))
}

async fn reset(
    State(state): State<AppState>,
    ctx: Ctx,
    Signed(me): Signed,
) -> Result<Response, AppError> {
    preferences::reset(&state.db, me.id).await?;
    set_flash(&ctx.session, "ok", "Default targets restored.").await?;
    Ok(see_other("/account/preferences"))
}
