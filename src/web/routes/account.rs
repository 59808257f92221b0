//! The signed-in user's own account: change password.

use super::see_other;
use crate::db::audit::{self, Action, Actor};
use crate::db::{sessions, users};
use crate::web::auth::extractors::Signed;
use crate::web::auth::{session, throttle};
use crate::web::client_ip::ClientIp;
use crate::web::context::Ctx;
use crate::web::error::{AppError, render};
use crate::web::flash::set_flash;
use crate::web::forms::{self, Form};
use crate::web::state::AppState;
use askama::Template;
use axum::Router;
use axum::extract::State;
use axum::http::StatusCode;
use axum::response::Response;
use axum::routing::get;
use serde::Deserialize;

/// Routes of this area.
pub fn router() -> Router<AppState> {
    Router::new().route("/account/password", get(page).post(change))
}

#[derive(Template)]
#[template(path = "account/password.html")]
struct PasswordPage {
    ctx: Ctx,
    forced: bool,
    error: Option<String>,
}

async fn page(ctx: Ctx, Signed(user): Signed) -> Response {
    render(&PasswordPage {
        ctx,
        forced: user.must_change_password,
        error: None,
    })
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
    let fail = |ctx, msg: String| {
        let mut r = render(&PasswordPage {
            ctx,
            forced: user.must_change_password,
            error: Some(msg),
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
    // The current password is a guess like a sign-in: the same limits and the same count, so a
    // session left open does not allow unlimited guesses (see `web::auth::throttle`).
    let attempt = state.sign_in_locks.lock(&key, &actor.ip).await;
    if throttle::is_throttled(&state.db, &state.settings, &key, &actor.ip).await? {
        let mut r = fail(ctx, throttle::message(&state.settings, "wrong passwords"));
        *r.status_mut() = StatusCode::TOO_MANY_REQUESTS;
        return Ok(r);
    }
    if f.current.chars().count() > 1024
        || !state
            .passwords
            .verify(&f.current, Some(&user.password_hash))
            .await
    {
        audit::record(&state.db, &actor, Action::PasswordChangeFailed, &key, "").await?;
        return Ok(fail(ctx, "Invalid password".into()));
    }
    drop(attempt);
    if let Err(e) = forms::new_password(&f.password, &f.password_confirm) {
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
