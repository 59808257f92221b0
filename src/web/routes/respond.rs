//! What the state-changing handlers share: who calls, for the audit trail, and the htmx answer
//! with a message.

use crate::db::audit::Actor;
use crate::db::users::User;
use crate::web::context::Ctx;
use crate::web::error::AppError;
use crate::web::flash::Flash;
use askama::Template;
use axum::response::{Html, IntoResponse, Response};
use std::sync::Arc;

/// Who sends a state-changing request, and how.
pub struct Caller {
    /// Page context (session, CSRF token).
    pub ctx: Ctx,
    /// The signed-in user.
    pub me: Arc<User>,
    /// Client address for the audit trail.
    pub ip: String,
    /// Sent by htmx (answer with a fragment).
    pub htmx: bool,
}

/// The audit trail's name for `me` calling from `ip`.
pub fn actor(me: &User, ip: String) -> Actor {
    Actor {
        user_id: Some(me.id),
        name: me.username.clone(),
        ip,
    }
}

/// An htmx answer: the fragment `t`, plus `msg` in the page's message area (out-of-band swap).
pub fn with_message<T: Template>(t: &T, msg: &str) -> Result<Response, AppError> {
    let html = t.render().map_err(|e| AppError::Internal(e.into()))?;
    let oob = Flash::new("ok", msg).out_of_band()?;
    Ok(Html(html + &oob).into_response())
}
