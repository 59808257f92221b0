//! What a signed-in session holds, and the layer that turns it into the request's user.

use super::csrf;
use crate::db::users::{self, User};
use crate::web::error::AppError;
use crate::web::htmx;
use crate::web::state::AppState;
use axum::extract::{Request, State};
use axum::http::{Extensions, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use std::sync::Arc;
use tower_sessions::Session;

/// Signed-in user id (also stored in its own column by the session store).
pub(crate) const USER_ID: &str = crate::db::sessions::USER_ID_KEY;
/// The user's `auth_epoch` when the session signed in: changing it (new password, reset, sign-out
/// everywhere) ends every session that holds the old one.
pub(crate) const EPOCH: &str = "auth_epoch";
/// When the session signed in (UTC ms): it ends [`crate::config::Settings::session_max_hours`]
/// later however active it is.
pub(crate) const SIGNED_IN_AT: &str = "signed_in_at";

/// True while a signed-in session is within its absolute lifetime. A session without the time
/// (signed in before it was recorded) is past it.
pub async fn within_lifetime(session: &Session, max_hours: i64) -> bool {
    match session.get::<i64>(SIGNED_IN_AT).await {
        Ok(Some(at)) => crate::db::now_ms() - at < max_hours * 3_600_000,
        _ => false,
    }
}

/// The signed-in, active user of this request (set by [`load_user`]).
#[derive(Clone, Debug)]
pub struct CurrentUser(pub Arc<User>);

/// The request's session (set by the session layer).
pub fn session_of(extensions: &Extensions) -> Result<Session, AppError> {
    extensions
        .get::<Session>()
        .cloned()
        .ok_or_else(|| AppError::Internal(anyhow::anyhow!("session layer missing")))
}

/// Signs `user` in on this session. The session gets a new id, which prevents session fixation,
/// and a new CSRF token with it.
pub async fn start(session: &Session, user: &User) -> Result<(), tower_sessions::session::Error> {
    session.cycle_id().await?;
    csrf::forget(session).await?;
    session.insert(USER_ID, user.id).await?;
    session.insert(SIGNED_IN_AT, crate::db::now_ms()).await?;
    session.insert(EPOCH, user.auth_epoch).await
}

/// Keeps this session signed in after the account's epoch moved to `epoch` (its own password
/// change), and saves it at once so that it can be told apart from the sessions that end.
pub async fn keep_after_epoch_change(
    session: &Session,
    epoch: i64,
) -> Result<(), tower_sessions::session::Error> {
    session.insert(EPOCH, epoch).await?;
    session.save().await
}

/// Paths a user who must change a one-time password may still open.
fn allowed_while_password_expired(path: &str) -> bool {
    path == "/account/password"
        || path == "/sign-out"
        || path.starts_with("/static/")
        || path == "/health"
}

/// Loads the signed-in user from the database on every request, so that a disabled account or a
/// changed password ends the session at once; ends sessions past their absolute lifetime; sends
/// users with a one-time password to change it.
pub async fn load_user(State(state): State<AppState>, mut req: Request, next: Next) -> Response {
    let db = &state.db;
    let Ok(session) = session_of(req.extensions()) else {
        return next.run(req).await;
    };
    let user_id = session.get::<i64>(USER_ID).await.ok().flatten();
    if user_id.is_some() && !within_lifetime(&session, state.settings.session_max_hours).await {
        // Signed in too long ago: as signed out (the pages ask to sign in again).
        let _ = session.flush().await;
        return next.run(req).await;
    }
    if let Some(id) = user_id {
        let epoch = session.get::<i64>(EPOCH).await.ok().flatten();
        match users::find_by_id(db, id).await {
            Ok(Some(u)) if u.is_active && Some(u.auth_epoch) == epoch => {
                if u.must_change_password && !allowed_while_password_expired(req.uri().path()) {
                    return htmx::redirect(
                        htmx::is_htmx(req.headers()),
                        "/account/password",
                        StatusCode::FORBIDDEN,
                    );
                }
                req.extensions_mut().insert(CurrentUser(Arc::new(u)));
            }
            Ok(_) => {
                // Disabled, deleted or signed out elsewhere: the session is worthless now.
                let _ = session.flush().await;
            }
            Err(e) => return AppError::from(e).into_response(),
        }
    }
    next.run(req).await
}
