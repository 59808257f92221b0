//! The administrators' evaluation routes: every evaluation, re-validating and deleting.

use super::query::FilterQuery;
use super::views::list_response;
use super::{discard_or_restore, load_table};
use crate::db::audit::{self, Action};
use crate::db::evaluations::{self as evals, Scope};
use crate::web::auth::extractors::Admin;
use crate::web::client_ip::ClientIp;
use crate::web::context::Ctx;
use crate::web::error::{AppError, render};
use crate::web::flash::set_flash;
use crate::web::forms::{Form, Query};
use crate::web::htmx::Htmx;
use crate::web::routes::respond::{Caller, actor};
use crate::web::routes::{path_id, see_other};
use crate::web::state::AppState;
use crate::web::views;
use askama::Template;
use axum::Router;
use axum::extract::{Path, State};
use axum::response::Response;
use axum::routing::{get, post};
use serde::Deserialize;

/// Routes of this area; every handler takes [`Admin`].
pub fn router() -> Router<AppState> {
    let back = || async { see_other("/admin/evaluations") };
    Router::new()
        .route("/admin/evaluations", get(evaluations))
        .route(
            "/admin/evaluations/export.csv",
            get(super::export::admin_export),
        )
        .route(
            "/admin/evaluations/research-export.tar.gz",
            get(super::export::research_export),
        )
        .route("/admin/evaluations/{id}/discard", post(discard).get(back))
        .route(
            "/admin/evaluations/{id}/revalidate",
            post(revalidate).get(back),
        )
        .route(
            "/admin/evaluations/{id}/delete",
            get(delete_page).post(delete),
        )
}

async fn evaluations(
    State(state): State<AppState>,
    ctx: Ctx,
    Admin(me): Admin,
    Htmx(htmx): Htmx,
    Query(q): Query<FilterQuery>,
) -> Result<Response, AppError> {
    let table = load_table(&state, &me, Scope::Everything, true, &q).await?;
    Ok(list_response(ctx, htmx, "All evaluations".into(), q, table))
}

async fn discard(
    State(state): State<AppState>,
    ctx: Ctx,
    Admin(me): Admin,
    ClientIp(ip): ClientIp,
    Htmx(htmx): Htmx,
    Path(id): Path<String>,
    Form(q): Form<FilterQuery>,
) -> Result<Response, AppError> {
    let caller = Caller { ctx, me, ip, htmx };
    discard_or_restore(&state, caller, path_id(&id)?, true, q, true).await
}

async fn revalidate(
    State(state): State<AppState>,
    ctx: Ctx,
    Admin(me): Admin,
    ClientIp(ip): ClientIp,
    Htmx(htmx): Htmx,
    Path(id): Path<String>,
    Form(q): Form<FilterQuery>,
) -> Result<Response, AppError> {
    let caller = Caller { ctx, me, ip, htmx };
    discard_or_restore(&state, caller, path_id(&id)?, false, q, true).await
}

#[derive(Template)]
#[template(path = "admin/delete.html")]
struct DeletePage {
    ctx: Ctx,
    e: evals::Evaluation,
    when: String,
    iso: String,
}

async fn delete_page(
    State(state): State<AppState>,
    ctx: Ctx,
    Admin(_): Admin,
    Path(id): Path<String>,
) -> Result<Response, AppError> {
    let e = evals::get(&state.db, Scope::Everything, path_id(&id)?)
        .await?
        .ok_or(AppError::NotFound)?;
    Ok(render(&DeletePage {
        ctx,
        when: views::display_utc(e.recorded_at),
        iso: views::iso_utc(e.recorded_at),
        e,
    }))
}

#[derive(Debug, Default, Deserialize)]
#[serde(default)]
struct DeleteForm {
    confirm: String,
}

async fn delete(
    State(state): State<AppState>,
    ctx: Ctx,
    Admin(me): Admin,
    ClientIp(ip): ClientIp,
    Path(id): Path<String>,
    Form(f): Form<DeleteForm>,
) -> Result<Response, AppError> {
    let id = path_id(&id)?;
    let e = evals::get(&state.db, Scope::Everything, id)
        .await?
        .ok_or(AppError::NotFound)?;
    if f.confirm != "yes" {
        return Err(AppError::BadRequest(
            "Confirm the deletion by ticking the box.".into(),
        ));
    }
    if evals::delete(&state.db, id).await? {
        let detail = format!(
            "patient {}, recorded {}, by {}, {}",
            e.patient_id,
            views::display_utc(e.recorded_at),
            e.username,
            e.institution_name
        );
        audit::record(
            &state.db,
            &actor(&me, ip),
            Action::EvaluationDeleted,
            &format!("evaluation #{id}"),
            &detail,
        )
        .await?;
    }
    set_flash(
        &ctx.session,
        "ok",
        format!(
            "Evaluation of patient {} deleted permanently.",
            e.patient_id
        ),
    )
    .await?;
    Ok(see_other("/admin/evaluations"))
}
