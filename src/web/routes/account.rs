//! The signed-in user's own account: change password, signed-in devices (API tokens).

use super::respond::actor;
use super::see_other;
use crate::db::audit::{self, Action, Actor};
use crate::db::{sessions, tokens, users};
use crate::web::auth::csrf;
use crate::web::auth::extractors::{MaybeUser, Sess, Signed};
use crate::web::auth::{session, throttle};
use crate::web::client_ip::ClientIp;
use crate::web::context::Ctx;
use crate::web::error::{AppError, render};
use crate::web::flash::set_flash;
use crate::web::forms::{self, Form};
use crate::web::state::AppState;
use askama::Template;
use axum::Router;
use axum::extract::{Path, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use serde::Deserialize;

/// Routes of this area.
pub fn router() -> Router<AppState> {
    Router::new()
        .route("/account/password", get(page).post(change))
        .route(
            "/account/devices/{id}/revoke",
            post(revoke_device).get(|| async { see_other("/account/password") }),
        )
        .route("/account/session", get(session_state))
}

/// `GET /account/session`: who this browser session is signed in as, and its CSRF token, for a
/// page that outlived its session (the evaluation page's outbox after the absolute lifetime):
/// once the user has signed in again elsewhere, the page takes the new session's token instead
/// of reloading and losing what it shows. 401 while signed out. Same-origin scripts only can
/// read it (no CORS), the same reach as the token already in every page.
async fn session_state(
    MaybeUser(user): MaybeUser,
    Sess(session): Sess,
) -> Result<Response, AppError> {
    let body = match &user {
        Some(u) => serde_json::json!({
            "user_id": u.id,
            "csrf_token": csrf::csrf_token(&session, true, None).await?,
        }),
        None => serde_json::json!({ "user_id": null }),
    };
    let status = if user.is_some() {
        StatusCode::OK
    } else {
        StatusCode::UNAUTHORIZED
    };
    let mut r = (status, axum::Json(body)).into_response();
    r.headers_mut()
        .insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    Ok(r)
}

/// A signed-in device: an API token as listed on the account page.
struct Device {
    id: i64,
    agent: String,
    ip: String,
    created_iso: String,
    created: String,
    last_used_iso: String,
    last_used: String,
    expires_iso: String,
    expires: String,
}

async fn devices(state: &AppState, user_id: i64) -> Result<Vec<Device>, AppError> {
    use crate::web::views::{display_utc, iso_utc};
    Ok(tokens::list_for_user(&state.db, user_id)
        .await?
        .into_iter()
        .map(|t| Device {
            id: t.id,
            agent: if t.user_agent.is_empty() {
                "Unknown client".to_owned()
            } else {
                t.user_agent
            },
            ip: t.ip,
            created_iso: iso_utc(t.created_at),
            created: display_utc(t.created_at),
            last_used_iso: iso_utc(t.last_used_at),
            last_used: display_utc(t.last_used_at),
            expires_iso: iso_utc(t.expires_at),
            expires: display_utc(t.expires_at),
        })
        .collect())
}

async fn revoke_device(
    State(state): State<AppState>,
    ctx: Ctx,
    ClientIp(ip): ClientIp,
    Signed(user): Signed,
    Path(id): Path<String>,
) -> Result<Response, AppError> {
    let id = super::path_id(&id)?;
    let msg = if tokens::revoke(&state.db, user.id, id).await? {
        audit::record(
            &state.db,
            &actor(&user, ip),
            Action::SignOut,
            &users::username_key(&user.username),
            &format!("API token #{id}, signed out from the account page"),
        )
        .await?;
        "The device is signed out."
    } else {
        "That device was signed out already."
    };
    set_flash(&ctx.session, "ok", msg).await?;
    Ok(see_other("/account/password"))
}

#[derive(Template)]
#[template(path = "account/password.html")]
struct PasswordPage {
    ctx: Ctx,
    forced: bool,
    error: Option<String>,
    devices: Vec<Device>,
}

async fn page(
    State(state): State<AppState>,
    ctx: Ctx,
    Signed(user): Signed,
) -> Result<Response, AppError> {
    let devices = devices(&state, user.id).await?;
    Ok(render(&PasswordPage {
        ctx,
        forced: user.must_change_password,
        error: None,
        devices,
    }))
}

/// Form of the change-password page.
#[derive(Debug, Default, Deserialize)]
pub struct PasswordForm {
    #[serde(default)]
    current: String,
    #[serde(default)]
    password: String,
    #[serde(default)]
    password_confirm: String,
}

async fn change(
    State(state): State<AppState>,
    ctx: Ctx,
    Signed(user): Signed,
    ClientIp(ip): ClientIp,
    Form(f): Form<PasswordForm>,
) -> Result<Response, AppError> {
    let listed = devices(&state, user.id).await?;
    let fail = |ctx, msg: String| {
        let mut r = render(&PasswordPage {
            ctx,
            forced: user.must_change_password,
            error: Some(msg),
            devices: listed,
        });
        *r.status_mut() = StatusCode::UNPROCESSABLE_ENTITY;
        r
    };
    let actor = Actor {
        user_id: Some(user.id),
        name: user.username.clone(),
        ip,
    };
    let key = users::username_key(&user.username);
    // The current password is a guess like a sign-in: the same limits and the same counts, so
    // a session left open does not allow unlimited guesses (see `web::auth::throttle`).
    let attempt = match throttle::begin(&state.db, &state.settings, &key, &actor.ip).await? {
        Ok(a) => a,
        Err(refused) => {
            let mut r = fail(ctx, refused.message("wrong passwords"));
            *r.status_mut() = StatusCode::TOO_MANY_REQUESTS;
            r.headers_mut().insert(
                header::RETRY_AFTER,
                HeaderValue::from(refused.retry_after_s),
            );
            return Ok(r);
        }
    };
    if f.current.chars().count() > 1024
        || !state
            .passwords
            .verify(&f.current, Some(&user.password_hash))
            .await
    {
        attempt.failed();
        audit::record(&state.db, &actor, Action::PasswordChangeFailed, &key, "").await?;
        return Ok(fail(ctx, "Invalid password".into()));
    }
    attempt.succeeded(&state.db).await?;
    let owner = crate::password::policy::Owner {
        username: &user.username,
        first_name: &user.first_name,
        last_name: &user.last_name,
    };
    if let Err(e) = forms::new_password(&f.password, &f.password_confirm, owner) {
        return Ok(fail(ctx, e));
    }
    if f.password == f.current {
        return Ok(fail(
            ctx,
            "The new password must differ from the current one.".into(),
        ));
    }
    let hash = state.passwords.hash(&f.password).await?;
    let Some(epoch) = users::set_password(&state.db, user.id, &hash, false).await? else {
        return Err(AppError::NotFound);
    };
    // This session stays signed in; all others of the account end.
    let session = ctx.session.clone();
    session::keep_after_epoch_change(&session, epoch).await?;
    if let Some(id) = session.id() {
        sessions::delete_others_for_user(&state.db, user.id, &id.to_string()).await?;
    }
    audit::record(&state.db, &actor, Action::PasswordChanged, &key, "").await?;
    set_flash(&session, "ok", "Your password has been changed.").await?;
    Ok(see_other("/"))
}
