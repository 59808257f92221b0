//! Who calls the API: a bearer token from `POST /api/v1/sessions`, or the browser's signed-in
//! session cookie (then state-changing requests need the session's CSRF token in
//! `X-CSRF-Token`, as the pages' htmx requests send it).

use super::error::ApiError;
use crate::db::{now_ms, tokens, users};
use crate::web::auth::csrf::CSRF;
use crate::web::auth::session::{EPOCH, USER_ID, within_lifetime};
use crate::web::state::AppState;
use axum::extract::FromRequestParts;
use axum::http::request::Parts;
use axum::http::{Method, header};
use bioglove_wire::ProblemKind;
use std::sync::Arc;
use tower_sessions::Session;

/// How the caller proved who they are.
#[derive(Clone, Debug)]
pub enum Credential {
    /// A bearer token (its id in `api_tokens`).
    Token(i64),
    /// The browser's session.
    Session(Session),
}

/// Extractor: the signed-in, active account of an API request.
#[derive(Clone, Debug)]
pub struct ApiUser {
    /// The account.
    pub user: Arc<users::User>,
    /// The token or session used.
    pub credential: Credential,
}

/// A token's last use is written at most this often, so reads do not each cost a write.
const TOUCH_EVERY_MS: i64 = 60_000;

fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

fn changes_state(method: &Method) -> bool {
    !matches!(*method, Method::GET | Method::HEAD | Method::OPTIONS)
}

const CHANGE_PASSWORD_FIRST: &str = "This account has a one-time password from an administrator: sign in on the web page and choose a new password first.";

async fn by_token(state: &AppState, token: &str) -> Result<ApiUser, ApiError> {
    let t = tokens::find(&state.db, token).await?.ok_or_else(|| {
        ApiError::unauthenticated(
            "The bearer token is unknown, has expired or was revoked: sign in again (POST /api/v1/sessions).",
        )
    })?;
    let user = users::find_by_id(&state.db, t.user_id)
        .await?
        .filter(|u| u.is_active && u.auth_epoch == t.auth_epoch)
        .ok_or_else(|| {
            ApiError::unauthenticated(
                "The bearer token no longer works: the account was disabled or its password changed. Sign in again.",
            )
        })?;
    if user.must_change_password {
        return Err(ApiError::new(ProblemKind::Forbidden, CHANGE_PASSWORD_FIRST));
    }
    let now = now_ms();
    if now - t.last_used_at >= TOUCH_EVERY_MS {
        tokens::touch(&state.db, t.id, now).await?;
    }
    Ok(ApiUser {
        user: Arc::new(user),
        credential: Credential::Token(t.id),
    })
}

async fn by_session(parts: &Parts, state: &AppState) -> Result<ApiUser, ApiError> {
    let unauthenticated = || {
        ApiError::unauthenticated(
            "Sign in: send a bearer token from POST /api/v1/sessions, or use the signed-in browser session.",
        )
    };
    let session = parts
        .extensions
        .get::<Session>()
        .cloned()
        .ok_or_else(unauthenticated)?;
    let Some(id) = session
        .get::<i64>(USER_ID)
        .await
        .map_err(ApiError::internal)?
    else {
        return Err(unauthenticated());
    };
    if !within_lifetime(&session, state.settings.session_max_hours).await {
        return Err(unauthenticated());
    }
    let epoch = session
        .get::<i64>(EPOCH)
        .await
        .map_err(ApiError::internal)?;
    let user = users::find_by_id(&state.db, id)
        .await?
        .filter(|u| u.is_active && Some(u.auth_epoch) == epoch)
        .ok_or_else(unauthenticated)?;
    if user.must_change_password {
        return Err(ApiError::new(ProblemKind::Forbidden, CHANGE_PASSWORD_FIRST));
    }
    if changes_state(&parts.method) {
        let expected = session
            .get::<String>(CSRF)
            .await
            .map_err(ApiError::internal)?;
        let sent = parts.headers.get("x-csrf-token").map(|v| v.as_bytes());
        let ok =
            matches!((expected, sent), (Some(e), Some(s)) if constant_time_eq(e.as_bytes(), s));
        if !ok {
            return Err(ApiError::new(
                ProblemKind::CsrfFailed,
                "A request with the browser session must carry the page's CSRF token in X-CSRF-Token. Reload the page and try again.",
            ));
        }
    }
    Ok(ApiUser {
        user: Arc::new(user),
        credential: Credential::Session(session),
    })
}

impl FromRequestParts<AppState> for ApiUser {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, ApiError> {
        if let Some(auth) = parts.headers.get(header::AUTHORIZATION) {
            let auth = auth.to_str().unwrap_or_default();
            let token = auth
                .split_once(' ')
                .filter(|(scheme, _)| scheme.eq_ignore_ascii_case("bearer"))
                .map(|(_, t)| t.trim())
                .ok_or_else(|| {
                    ApiError::unauthenticated("Authorization must be `Bearer <token>`.")
                })?;
            return by_token(state, token).await;
        }
        by_session(parts, state).await
    }
}
