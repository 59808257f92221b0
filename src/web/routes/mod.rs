//! All routes. Each area module exports `router()`; this one merges them.

pub mod account;
pub mod admin;
pub mod auth;
pub mod dbs;
pub mod download;
pub mod evaluations;
pub mod paging;
pub mod patients;
pub mod preferences;
pub mod reports;
pub mod respond;
pub mod throttling;

use super::auth::session::CurrentUser;
use super::error::AppError;
use super::state::AppState;
use axum::Router;
use axum::extract::Request;
use axum::response::{IntoResponse, Redirect, Response};
use axum::routing::get;

/// Every route of the web platform except the static files (see `startup::router`).
pub fn router() -> Router<AppState> {
    Router::new()
        .route("/", get(home))
        .route("/health", get(|| async { "ok" }))
        .merge(auth::router())
        .merge(account::router())
        .merge(preferences::router())
        .merge(evaluations::router())
        .merge(admin::router())
        .merge(patients::router())
        .merge(reports::router())
        .merge(dbs::router())
        .merge(throttling::router())
        .fallback(|| async { AppError::NotFound })
}

/// `GET /`: signed-in users go to their page by role; others to sign in.
async fn home(req: Request) -> Response {
    match req.extensions().get::<CurrentUser>() {
        Some(u) if u.0.is_admin => Redirect::to("/admin/evaluations").into_response(),
        Some(_) => Redirect::to("/evaluations").into_response(),
        None => Redirect::to("/sign-in").into_response(),
    }
}

/// 303 to `to`, the answer to a successful form POST.
pub fn see_other(to: &str) -> Response {
    Redirect::to(to).into_response()
}

/// Parses a path id; anything that is not a positive integer is simply not found.
pub fn path_id(raw: &str) -> Result<i64, AppError> {
    super::forms::id(raw).ok_or(AppError::NotFound)
}
