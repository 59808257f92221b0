//! Administrator pages: users, institutions, the audit trail. (The administrators' evaluation
//! table lives with the other evaluation pages, in `routes::evaluations::admin`.)

use super::paging::{self, Pager};
use super::respond::{Caller, actor, with_message};
use super::{path_id, see_other};
use crate::db::audit::{self, Action, AuditFilter};
use crate::db::institutions::{self, Institution, InstitutionError};
use crate::db::users::{self, User, UserFilter};
use crate::random::one_time_password;
use crate::web::auth::extractors::Admin;
use crate::web::client_ip::ClientIp;
use crate::web::context::Ctx;
use crate::web::error::{AppError, render};
use crate::web::flash::set_flash;
use crate::web::forms::{self, Form, Query};
use crate::web::htmx::Htmx;
use crate::web::state::AppState;
use crate::web::views;
use askama::Template;
use axum::Router;
use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::response::Response;
use axum::routing::{get, post};
use serde::Deserialize;

/// Routes of this area; every handler takes [`Admin`].
pub fn router() -> Router<AppState> {
    let back = |to: &'static str| move || async move { see_other(to) };
    Router::new()
        .route("/admin/users", get(users_page))
        .route(
            "/admin/users/{id}/activate",
            post(activate).get(back("/admin/users")),
        )
        .route(
            "/admin/users/{id}/deactivate",
            post(deactivate).get(back("/admin/users")),
        )
        .route(
            "/admin/users/{id}/reset-password",
            post(reset_password).get(back("/admin/users")),
        )
        .route(
            "/admin/institutions",
            get(institutions_page).post(create_institution),
        )
        .route(
            "/admin/institutions/{id}/rename",
            post(rename_institution).get(back("/admin/institutions")),
        )
        .route("/admin/audit", get(audit_page))
}

/// Query of the users table.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(default)]
pub struct UsersQuery {
    q: String,
    status: String,
}

impl UsersQuery {
    fn filter(&self) -> UserFilter {
        UserFilter {
            text: Some(self.q.trim().chars().take(100).collect()),
            active: match self.status.as_str() {
                "active" => Some(true),
                "inactive" => Some(false),
                _ => None,
            },
        }
    }
}

/// A user as listed.
struct UserRow {
    id: i64,
    username: String,
    name: String,
    institution: String,
    is_admin: bool,
    is_active: bool,
    must_change: bool,
    created_iso: String,
    created: String,
    is_me: bool,
}

#[derive(Template)]
#[template(path = "admin/users.html")]
struct UsersPage {
    ctx: Ctx,
    q: UsersQuery,
    rows: Vec<UserRow>,
    limit: i64,
}

#[derive(Template)]
#[template(path = "admin/users_partial.html")]
struct UsersPartial {
    ctx: Ctx,
    rows: Vec<UserRow>,
    limit: i64,
}

const USERS_LIMIT: i64 = 200;

async fn user_rows(state: &AppState, me: &User, q: &UsersQuery) -> Result<Vec<UserRow>, AppError> {
    Ok(users::list(&state.db, &q.filter(), USERS_LIMIT)
        .await?
        .into_iter()
        .map(|u| UserRow {
            id: u.id,
            // Names from before the rules refused hidden characters are shown with them visible.
            name: views::visible(&u.full_name()),
            institution: views::visible(&u.institution_name.clone().unwrap_or_default()),
            is_admin: u.is_admin,
            is_active: u.is_active,
            must_change: u.must_change_password,
            created_iso: views::iso_utc(u.created_at),
            created: views::display_utc(u.created_at),
            is_me: u.id == me.id,
            username: u.username,
        })
        .collect())
}

async fn users_page(
    State(state): State<AppState>,
    ctx: Ctx,
    Admin(me): Admin,
    Htmx(htmx): Htmx,
    Query(q): Query<UsersQuery>,
) -> Result<Response, AppError> {
    let rows = user_rows(&state, &me, &q).await?;
    Ok(if htmx {
        render(&UsersPartial {
            ctx,
            rows,
            limit: USERS_LIMIT,
        })
    } else {
        render(&UsersPage {
            ctx,
            q,
            rows,
            limit: USERS_LIMIT,
        })
    })
}

/// The refreshed users table plus a message (htmx), or a redirect with the message.
async fn users_answer(
    state: &AppState,
    ctx: Ctx,
    me: &User,
    htmx: bool,
    q: &UsersQuery,
    msg: String,
) -> Result<Response, AppError> {
    if htmx {
        let rows = user_rows(state, me, q).await?;
        let partial = UsersPartial {
            ctx,
            rows,
            limit: USERS_LIMIT,
        };
        return with_message(&partial, &msg);
    }
    set_flash(&ctx.session, "ok", msg).await?;
    Ok(see_other("/admin/users"))
}

async fn set_active(
    state: AppState,
    caller: Caller,
    id: &str,
    q: UsersQuery,
    active: bool,
) -> Result<Response, AppError> {
    let Caller { ctx, me, ip, htmx } = caller;
    let id = path_id(id)?;
    let target = users::find_by_id(&state.db, id)
        .await?
        .ok_or(AppError::NotFound)?;
    if target.id == me.id && !active {
        return Err(AppError::BadRequest(
            "You cannot disable your own account.".into(),
        ));
    }
    users::set_active(&state.db, id, active).await?;
    let action = if active {
        Action::AccountActivated
    } else {
        Action::AccountDeactivated
    };
    audit::record(
        &state.db,
        &actor(&me, ip),
        action,
        &users::username_key(&target.username),
        &format!("user #{id}"),
    )
    .await?;
    let msg = if active {
        format!("Account {} is active.", target.username)
    } else {
        format!(
            "Account {} is disabled; its sessions have ended.",
            target.username
        )
    };
    users_answer(&state, ctx, &me, htmx, &q, msg).await
}

async fn activate(
    State(state): State<AppState>,
    ctx: Ctx,
    Admin(me): Admin,
    ClientIp(ip): ClientIp,
    Htmx(htmx): Htmx,
    Path(id): Path<String>,
    Form(q): Form<UsersQuery>,
) -> Result<Response, AppError> {
    set_active(state, Caller { ctx, me, ip, htmx }, &id, q, true).await
}

async fn deactivate(
    State(state): State<AppState>,
    ctx: Ctx,
    Admin(me): Admin,
    ClientIp(ip): ClientIp,
    Htmx(htmx): Htmx,
    Path(id): Path<String>,
    Form(q): Form<UsersQuery>,
) -> Result<Response, AppError> {
    set_active(state, Caller { ctx, me, ip, htmx }, &id, q, false).await
}

#[derive(Template)]
#[template(path = "admin/reset_done.html")]
struct ResetDone {
    ctx: Ctx,
    username: String,
    password: String,
    valid_hours: i64,
}

async fn reset_password(
    State(state): State<AppState>,
    ctx: Ctx,
    Admin(me): Admin,
    ClientIp(ip): ClientIp,
    Path(id): Path<String>,
) -> Result<Response, AppError> {
    let id = path_id(&id)?;
    let target = users::find_by_id(&state.db, id)
        .await?
        .ok_or(AppError::NotFound)?;
    let password = one_time_password();
    let hash = state.passwords.hash(&password).await?;
    users::set_password(&state.db, id, &hash, true).await?;
    crate::db::sessions::delete_for_user(&state.db, id).await?;
    // The owner gets in with the new password at once, whatever a guesser did before.
    crate::db::throttle::clear_account(&state.db, &users::username_key(&target.username)).await?;
    audit::record(
        &state.db,
        &actor(&me, ip),
        Action::PasswordReset,
        &users::username_key(&target.username),
        &format!("user #{id}, one-time password issued"),
    )
    .await?;
    // Shown once, on a page that is never cached (see the security headers).
    Ok(render(&ResetDone {
        ctx,
        username: target.username,
        password,
        valid_hours: state.settings.one_time_password_hours,
    }))
}

#[derive(Template)]
#[template(path = "admin/institutions.html")]
struct InstitutionsPage {
    ctx: Ctx,
    institutions: Vec<Institution>,
    error: Option<String>,
    name: String,
}

async fn institutions_page(
    State(state): State<AppState>,
    ctx: Ctx,
    Admin(_): Admin,
) -> Result<Response, AppError> {
    let institutions = institutions::list(&state.db).await?;
    Ok(render(&InstitutionsPage {
        ctx,
        institutions,
        error: None,
        name: String::new(),
    }))
}

#[derive(Debug, Default, Deserialize)]
#[serde(default)]
struct NameForm {
    name: String,
}

async fn institution_error(
    state: &AppState,
    ctx: Ctx,
    name: &str,
    msg: String,
    status: StatusCode,
) -> Result<Response, AppError> {
    let institutions = institutions::list(&state.db).await?;
    let mut r = render(&InstitutionsPage {
        ctx,
        institutions,
        error: Some(msg),
        name: name.to_owned(),
    });
    *r.status_mut() = status;
    Ok(r)
}

async fn create_institution(
    State(state): State<AppState>,
    ctx: Ctx,
    Admin(me): Admin,
    ClientIp(ip): ClientIp,
    Form(f): Form<NameForm>,
) -> Result<Response, AppError> {
    let name = match forms::name(&f.name, "institution name") {
        Ok(n) => n,
        Err(e) => {
            return institution_error(&state, ctx, &f.name, e, StatusCode::UNPROCESSABLE_ENTITY)
                .await;
        }
    };
    match institutions::create(&state.db, &name).await {
        Ok(id) => {
            audit::record(
                &state.db,
                &actor(&me, ip),
                Action::InstitutionCreated,
                &name,
                &format!("institution #{id}"),
            )
            .await?;
            set_flash(&ctx.session, "ok", format!("Institution {name} added.")).await?;
            Ok(see_other("/admin/institutions"))
        }
        Err(InstitutionError::NameTaken) => {
            institution_error(
                &state,
                ctx,
                &name,
                "An institution with this name already exists.".into(),
                StatusCode::CONFLICT,
            )
            .await
        }
        Err(InstitutionError::NotFound) => Err(AppError::NotFound),
        Err(InstitutionError::Db(e)) => Err(e.into()),
    }
}

async fn rename_institution(
    State(state): State<AppState>,
    ctx: Ctx,
    Admin(me): Admin,
    ClientIp(ip): ClientIp,
    Path(id): Path<String>,
    Form(f): Form<NameForm>,
) -> Result<Response, AppError> {
    let id = path_id(&id)?;
    let old = institutions::name_of(&state.db, id)
        .await?
        .ok_or(AppError::NotFound)?;
    let name = match forms::name(&f.name, "institution name") {
        Ok(n) => n,
        Err(e) => {
            return institution_error(&state, ctx, "", e, StatusCode::UNPROCESSABLE_ENTITY).await;
        }
    };
    match institutions::rename(&state.db, id, &name).await {
        Ok(()) => {
            audit::record(
                &state.db,
                &actor(&me, ip),
                Action::InstitutionRenamed,
                &name,
                &format!("institution #{id}, was {old}"),
            )
            .await?;
            set_flash(
                &ctx.session,
                "ok",
                format!("Institution {old} renamed to {name}."),
            )
            .await?;
            Ok(see_other("/admin/institutions"))
        }
        Err(InstitutionError::NameTaken) => {
            institution_error(
                &state,
                ctx,
                "",
                "An institution with this name already exists.".into(),
                StatusCode::CONFLICT,
            )
            .await
        }
        Err(InstitutionError::NotFound) => Err(AppError::NotFound),
        Err(InstitutionError::Db(e)) => Err(e.into()),
    }
}

/// Query of the audit page.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(default)]
pub struct AuditQuery {
    q: String,
    action: String,
    page: String,
}

struct AuditRow {
    iso: String,
    when: String,
    actor: String,
    action: String,
    target: String,
    detail: String,
    ip: String,
}

struct AuditTable {
    rows: Vec<AuditRow>,
    total: i64,
    pager: Pager,
}

#[derive(Template)]
#[template(path = "admin/audit.html")]
struct AuditPage {
    ctx: Ctx,
    q: AuditQuery,
    actions: Vec<&'static str>,
    table: AuditTable,
}

#[derive(Template)]
#[template(path = "admin/audit_partial.html")]
struct AuditPartial {
    table: AuditTable,
}

async fn audit_page(
    State(state): State<AppState>,
    ctx: Ctx,
    Admin(_): Admin,
    Htmx(htmx): Htmx,
    Query(q): Query<AuditQuery>,
) -> Result<Response, AppError> {
    let filter = AuditFilter {
        text: Some(q.q.trim().chars().take(100).collect()),
        action: Action::parse(&q.action),
    };
    let page = paging::load(forms::page_number(&q.page), 50, |limit, offset| {
        audit::list(&state.db, &filter, limit, offset)
    })
    .await?;
    let mut query = form_urlencoded::Serializer::new(String::new());
    if !q.q.is_empty() {
        query.append_pair("q", &q.q);
    }
    if filter.action.is_some() {
        query.append_pair("action", &q.action);
    }
    let table = AuditTable {
        pager: Pager::new("/admin/audit", query.finish(), &page),
        total: page.total,
        rows: page
            .rows
            .into_iter()
            .map(|e| AuditRow {
                iso: views::iso_utc(e.at),
                when: views::display_utc(e.at),
                // As typed in the store, shown with hidden characters made visible.
                actor: views::visible(&e.actor),
                action: e.action.replace('_', " "),
                target: views::visible(&e.target),
                detail: views::visible(&e.detail),
                ip: views::visible(&e.ip),
            })
            .collect(),
    };
    Ok(if htmx {
        render(&AuditPartial { table })
    } else {
        render(&AuditPage {
            ctx,
            q,
            actions: Action::ALL.iter().map(|a| a.as_str()).collect(),
            table,
        })
    })
}
