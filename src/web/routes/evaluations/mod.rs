//! The evaluation tables (users: their institution; administrators: everything), the detail page,
//! discarding and raw-log downloads.
//!
//! - [`query`]: the filter as the query string sends it;
//! - [`views`]: the table, its rows and the pages;
//! - [`admin`]: the administrators' table, re-validation and deletion;
//! - [`angle_chart`]: the chart of the angles (detail page and report), from the stored raw log;
//! - [`export`]: the tables as CSV;
//! - [`record`]: the evaluation page, where a new evaluation is measured.

pub mod admin;
pub mod angle_chart;
pub mod export;
pub mod query;
pub mod record;
pub mod views;

use super::download::content_disposition;
use super::paging;
use super::respond::{Caller, actor, with_message};
use super::{path_id, see_other};
use crate::db::audit::{self, Action};
use crate::db::evaluations::{self as evals, Scope};
use crate::db::uploads;
use crate::db::users::User;
use crate::web::auth::extractors::Signed;
use crate::web::client_ip::ClientIp;
use crate::web::context::Ctx;
use crate::web::error::{AppError, render};
use crate::web::flash::set_flash;
use crate::web::forms::{Form, Query};
use crate::web::htmx::Htmx;
use crate::web::state::AppState;
use axum::Router;
use axum::extract::{Path, State};
use axum::http::{HeaderValue, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use query::FilterQuery;
use views::{DetailPage, ResultsPartial, Table, list_response};

/// Routes of this area, the administrators' evaluation routes included.
pub fn router() -> Router<AppState> {
    Router::new()
        .route("/evaluations", get(list))
        .route("/evaluations/export.csv", get(export::user_export))
        .route("/evaluations/new", get(record::page))
        .route("/evaluations/{id}", get(detail))
        .route(
            "/evaluations/{id}/discard",
            post(discard).get(back_to_detail),
        )
        .route("/evaluations/{id}/raw-log", get(raw_log))
        .merge(admin::router())
}

/// The scope a user's tables and pages are limited to.
pub fn scope_of(user: &User) -> Option<Scope> {
    if user.is_admin {
        Some(Scope::Everything)
    } else {
        user.institution_id.map(Scope::Institution)
    }
}

/// The evaluation `id` if `user` may see it; otherwise (or when it does not exist) not found, so
/// that ids of other institutions reveal nothing.
pub async fn visible(
    state: &AppState,
    user: &User,
    id: i64,
) -> Result<(Scope, evals::Evaluation), AppError> {
    let scope = scope_of(user).ok_or(AppError::NotFound)?;
    let e = evals::get(&state.db, scope, id)
        .await?
        .ok_or(AppError::NotFound)?;
    Ok((scope, e))
}

/// Loads one page of evaluations for `q` and builds the table.
pub async fn load_table(
    state: &AppState,
    me: &User,
    scope: Scope,
    admin: bool,
    q: &FilterQuery,
) -> Result<Table, AppError> {
    let (filter, page, notices) = q.parse(admin);
    let size = state.settings.page_size;
    let page = paging::load(page, size, |limit, offset| {
        evals::list(&state.db, scope, &filter, limit, offset)
    })
    .await?;
    Ok(Table::new(me, admin, q, page, size, notices))
}

async fn list(
    State(state): State<AppState>,
    ctx: Ctx,
    Signed(me): Signed,
    Htmx(htmx): Htmx,
    Query(q): Query<FilterQuery>,
) -> Result<Response, AppError> {
    let Some(inst) = me.institution_id else {
        if me.is_admin {
            return Ok(see_other("/admin/evaluations"));
        }
        return Err(AppError::Forbidden);
    };
    let table = load_table(&state, &me, Scope::Institution(inst), false, &q).await?;
    let title = format!(
        "Evaluations · {}",
        me.institution_name.clone().unwrap_or_default()
    );
    Ok(list_response(ctx, htmx, title, q, table))
}

async fn detail(
    State(state): State<AppState>,
    ctx: Ctx,
    Signed(me): Signed,
    Path(id): Path<String>,
) -> Result<Response, AppError> {
    let id = path_id(&id)?;
    let (_, e) = visible(&state, &me, id).await?;
    let raw = evals::raw_log_info(&state.db, id).await?;
    let chart = chart_of(&state, id, e.limb, raw.as_ref()).await?;
    let extras = uploads::extras(&state.db, &[id])
        .await?
        .remove(&id)
        .unwrap_or_default();
    let dbs = extras.dbs.clone();
    let mut page = DetailPage::new(ctx, e, raw, extras, &me);
    page.dbs = dbs.map(|(session, t)| (session, views::setting_text(&t)));
    page.chart = chart;
    Ok(render(&page))
}

/// The chart of the angles over evaluation `id` from its raw log `raw` (the detail page and the
/// report): `None` without a log, with one in another format, or one too large to replay on a
/// page view.
pub async fn chart_of(
    state: &AppState,
    id: i64,
    limb: crate::domain::Limb,
    raw: Option<&evals::RawLogInfo>,
) -> Result<Option<String>, AppError> {
    if raw.is_none_or(|r| r.size_bytes as usize > angle_chart::MAX_CHART_LOG_BYTES) {
        return Ok(None);
    }
    let Some(log) = evals::raw_log(&state.db, id).await? else {
        return Ok(None);
    };
    // Replaying an hour of frames takes a while: off the async workers.
    Ok(
        tokio::task::spawn_blocking(move || angle_chart::angle_chart_svg(&log.content, limb))
            .await
            .ok()
            .flatten(),
    )
}

async fn back_to_detail(Path(id): Path<String>) -> Result<Response, AppError> {
    Ok(see_other(&format!("/evaluations/{}", path_id(&id)?)))
}

/// Discards an evaluation the user may discard; answers with the refreshed table (htmx) or a
/// redirect. Shared by the user and the administrator routes: `admin_view` says which table the
/// request came from and gets back (an administrator may also act on the institution page).
pub async fn discard_or_restore(
    state: &AppState,
    caller: Caller,
    id: i64,
    discard: bool,
    q: FilterQuery,
    admin_view: bool,
) -> Result<Response, AppError> {
    let Caller { ctx, me, ip, htmx } = caller;
    let (_, e) = visible(state, &me, id).await?;
    if !me.is_admin && (e.user_id != me.id || !discard) {
        // Users may only discard their own evaluations (and never restore).
        return Err(AppError::Forbidden);
    }
    let changed = evals::set_discarded(&state.db, id, discard).await?;
    let msg = if changed {
        let action = if discard {
            Action::EvaluationDiscarded
        } else {
            Action::EvaluationRevalidated
        };
        audit::record(
            &state.db,
            &actor(&me, ip),
            action,
            &format!("evaluation #{id}"),
            &format!("patient {}, {}", e.patient_id, e.institution_name),
        )
        .await?;
        if discard {
            format!("Evaluation of patient {} discarded.", e.patient_id)
        } else {
            format!("Evaluation of patient {} is valid again.", e.patient_id)
        }
    } else {
        "Nothing changed: the evaluation already had that state.".to_owned()
    };
    let table_scope = match me.institution_id {
        Some(inst) if !admin_view => Scope::Institution(inst),
        _ => Scope::Everything,
    };
    let admin_table = table_scope == Scope::Everything;
    if htmx {
        let table = load_table(state, &me, table_scope, admin_table, &q).await?;
        return with_message(&ResultsPartial { ctx, table }, &msg);
    }
    set_flash(&ctx.session, "ok", msg).await?;
    Ok(see_other(if admin_table {
        "/admin/evaluations"
    } else {
        "/evaluations"
    }))
}

async fn discard(
    State(state): State<AppState>,
    ctx: Ctx,
    Signed(me): Signed,
    ClientIp(ip): ClientIp,
    Htmx(htmx): Htmx,
    Path(id): Path<String>,
    Form(q): Form<FilterQuery>,
) -> Result<Response, AppError> {
    let id = path_id(&id)?;
    // Administrators without an institution have no institution table to go back to.
    let admin_view = me.institution_id.is_none();
    discard_or_restore(
        &state,
        Caller { ctx, me, ip, htmx },
        id,
        true,
        q,
        admin_view,
    )
    .await
}

async fn raw_log(
    State(state): State<AppState>,
    Signed(me): Signed,
    ClientIp(ip): ClientIp,
    Path(id): Path<String>,
) -> Result<Response, AppError> {
    let id = path_id(&id)?;
    let (_, e) = visible(&state, &me, id).await?;
    let log = evals::raw_log(&state.db, id)
        .await?
        .ok_or(AppError::NotFound)?;
    audit::record(
        &state.db,
        &actor(&me, ip),
        Action::RawLogDownloaded,
        &format!("evaluation #{id}"),
        &format!(
            "patient {}, {} bytes, sha256 {}",
            e.patient_id,
            log.content.len(),
            log.sha256
        ),
    )
    .await?;
    let disposition = content_disposition(&log.file_name, "txt", "raw-log");
    let mut resp = log.content.into_response();
    let h = resp.headers_mut();
    h.insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static("text/plain; charset=utf-8"),
    );
    if let Ok(v) = HeaderValue::from_str(&disposition) {
        h.insert(header::CONTENT_DISPOSITION, v);
    }
    Ok(resp)
}
