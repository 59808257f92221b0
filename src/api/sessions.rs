//! `POST /api/v1/sessions` (sign in for a bearer token) and `DELETE /api/v1/sessions/current`.
//!
//! Sign-in is the page's check (`web::auth::sign_in`: throttling, the password, the audit trail),
//! answered with the thesis app's distinct cases as distinct problems.

use super::JsonBody;
use super::auth::{ApiUser, Credential};
use super::error::{ApiError, ApiResult};
use crate::db::audit::{self, Action, Actor};
use crate::db::{tokens, users};
use crate::web::auth::sign_in::{self, Outcome, Via};
use crate::web::client_ip::ClientIp;
use crate::web::state::AppState;
use axum::Json;
use axum::extract::State;
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use bioglove_wire::{FieldError, Problem, ProblemKind, SignInRequest, SignInResponse};

/// Sign in with a username and password; the answer carries a bearer token.
#[utoipa::path(
    post,
    path = "/api/v1/sessions",
    tag = "sessions",
    request_body = SignInRequest,
    responses(
        (status = 201, description = "Signed in: the token (shown only now) and its expiry", body = SignInResponse),
        (status = 400, description = "The body is not a sign-in request", body = Problem, content_type = "application/problem+json"),
        (status = 401, description = "`unknown-user` (Username does not exist) or `wrong-password` (Password is incorrect)", body = Problem, content_type = "application/problem+json"),
        (status = 403, description = "`account-disabled` (Account is disabled), or a one-time password to change on the web first", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Username or password missing", body = Problem, content_type = "application/problem+json"),
        (status = 429, description = "Too many failed attempts for the account or the address", body = Problem, content_type = "application/problem+json"),
    )
)]
pub async fn sign_in(
    State(state): State<AppState>,
    ClientIp(ip): ClientIp,
    headers: HeaderMap,
    JsonBody(req): JsonBody<SignInRequest>,
) -> ApiResult<Response> {
    let typed = req.username.trim().to_owned();
    let mut missing = Vec::new();
    if typed.is_empty() {
        missing.push(FieldError::new("username", "is required"));
    }
    if req.password.is_empty() {
        missing.push(FieldError::new("password", "is required"));
    }
    if !missing.is_empty() {
        return Err(ApiError::validation(missing));
    }
    let user = match sign_in::check(&state, &typed, &req.password, &ip, Via::Api).await? {
        Outcome::SignedIn(u) => u,
        Outcome::Throttled(refused) => {
            return Err(ApiError::new(
                ProblemKind::TooManyRequests,
                refused.message("failed sign-in attempts"),
            )
            .with_header(
                header::RETRY_AFTER,
                HeaderValue::from(refused.retry_after_s),
            ));
        }
        Outcome::UnknownUser => {
            return Err(ApiError::new(
                ProblemKind::UnknownUser,
                format!("No account has the username {typed:?}."),
            ));
        }
        Outcome::WrongPassword => {
            return Err(ApiError::new(
                ProblemKind::WrongPassword,
                "The password is not the account's. Check it and try again.",
            ));
        }
        Outcome::Inactive => {
            return Err(ApiError::new(
                ProblemKind::AccountDisabled,
                "This account is disabled or not yet activated: an administrator has to activate it.",
            ));
        }
        Outcome::OneTimePasswordExpired => {
            return Err(ApiError::new(
                ProblemKind::Forbidden,
                "This one-time password has expired. Ask your administrator for a new one.",
            ));
        }
    };
    if user.must_change_password {
        return Err(ApiError::new(
            ProblemKind::Forbidden,
            "This account has a one-time password from an administrator: sign in on the web page and choose a new password first.",
        ));
    }
    let user_agent = headers
        .get(header::USER_AGENT)
        .and_then(|v| v.to_str().ok())
        .unwrap_or("");
    let (token, expires_at) = tokens::create(
        &state.db,
        &tokens::NewToken {
            user_id: user.id,
            auth_epoch: user.auth_epoch,
            lifetime_ms: state.settings.api_token_hours * 3_600_000,
            user_agent,
            ip: &ip,
        },
    )
    .await?;
    sign_in::record_sign_in(&state, &user, &ip, "API token").await?;
    let body = SignInResponse {
        token,
        expires_at: crate::web::views::iso_utc(expires_at),
    };
    Ok((StatusCode::CREATED, Json(body)).into_response())
}

/// Ends the credential of this request: revokes the bearer token, or signs the browser
/// session out.
#[utoipa::path(
    delete,
    path = "/api/v1/sessions/current",
    tag = "sessions",
    security(("bearer" = []), ("session" = [])),
    responses(
        (status = 204, description = "The token is revoked (or the session ended)"),
        (status = 401, description = "No valid token or session", body = Problem, content_type = "application/problem+json"),
    )
)]
pub async fn sign_out(
    State(state): State<AppState>,
    ClientIp(ip): ClientIp,
    me: ApiUser,
) -> ApiResult<StatusCode> {
    let actor = Actor {
        user_id: Some(me.user.id),
        name: me.user.username.clone(),
        ip,
    };
    let key = users::username_key(&me.user.username);
    match me.credential {
        Credential::Token(id) => {
            tokens::revoke(&state.db, me.user.id, id).await?;
            audit::record(&state.db, &actor, Action::SignOut, &key, "API token").await?;
        }
        Credential::Session(session) => {
            audit::record(&state.db, &actor, Action::SignOut, &key, "").await?;
            session.flush().await.map_err(ApiError::internal)?;
        }
    }
    Ok(StatusCode::NO_CONTENT)
}
