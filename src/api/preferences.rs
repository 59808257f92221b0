//! `GET`, `PUT` and `DELETE /api/v1/preferences`: the signed-in user's target per movement.

use super::JsonBody;
use super::auth::ApiUser;
use super::error::{ApiError, ApiResult};
use crate::db::preferences;
use crate::web::state::AppState;
use axum::Json;
use axum::extract::State;
use bioglove_wire::{Preferences, Problem};

async fn current(state: &AppState, user_id: i64) -> ApiResult<Preferences> {
    Ok(match preferences::get(&state.db, user_id).await? {
        Some(t) => Preferences { targets: t.into() },
        None => Preferences::default(),
    })
}

/// The user's targets (the SPEC §4 defaults until changed).
#[utoipa::path(
    get,
    path = "/api/v1/preferences",
    tag = "preferences",
    security(("bearer" = []), ("session" = [])),
    responses(
        (status = 200, description = "The targets", body = Preferences),
        (status = 401, description = "No valid token or session", body = Problem, content_type = "application/problem+json"),
    )
)]
pub async fn get(State(state): State<AppState>, me: ApiUser) -> ApiResult<Json<Preferences>> {
    Ok(Json(current(&state, me.user.id).await?))
}

/// Replaces the user's targets.
#[utoipa::path(
    put,
    path = "/api/v1/preferences",
    tag = "preferences",
    security(("bearer" = []), ("session" = [])),
    request_body = Preferences,
    responses(
        (status = 200, description = "Stored; the targets now", body = Preferences),
        (status = 400, description = "Not JSON, a wrong type or an unknown field", body = Problem, content_type = "application/problem+json"),
        (status = 401, description = "No valid token or session", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "A target is out of (0, 180] degrees", body = Problem, content_type = "application/problem+json"),
    )
)]
pub async fn put(
    State(state): State<AppState>,
    me: ApiUser,
    JsonBody(p): JsonBody<Preferences>,
) -> ApiResult<Json<Preferences>> {
    p.validate().map_err(ApiError::validation)?;
    preferences::put(&state.db, me.user.id, &p.targets.into()).await?;
    Ok(Json(current(&state, me.user.id).await?))
}

/// Restores the defaults.
#[utoipa::path(
    delete,
    path = "/api/v1/preferences",
    tag = "preferences",
    security(("bearer" = []), ("session" = [])),
    responses(
        (status = 200, description = "The defaults, now in force", body = Preferences),
        (status = 401, description = "No valid token or session", body = Problem, content_type = "application/problem+json"),
    )
)]
pub async fn reset(State(state): State<AppState>, me: ApiUser) -> ApiResult<Json<Preferences>> {
    preferences::reset(&state.db, me.user.id).await?;
    Ok(Json(current(&state, me.user.id).await?))
}
