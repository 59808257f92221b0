//! What every page template needs: who is signed in (for the navigation), the CSRF token, the
//! pending message.

use super::auth::csrf::{CookieToken, csrf_token};
use super::auth::session::{CurrentUser, session_of};
use super::error::AppError;
use super::flash::{Flash, MessageArea, take_flash};
use axum::extract::FromRequestParts;
use axum::http::request::Parts;
use tower_sessions::Session;

/// The signed-in user as the navigation bar shows them.
#[derive(Clone, Debug)]
pub struct NavUser {
    /// The account's id (the evaluation page's outbox belongs to it).
    pub id: i64,
    /// Full name.
    pub name: String,
    /// Administrator.
    pub is_admin: bool,
    /// Institution name, if any.
    pub institution: Option<String>,
}

/// Extractor: the context of a page.
#[derive(Clone, Debug)]
pub struct Ctx {
    /// Signed-in user.
    pub user: Option<NavUser>,
    /// CSRF token for forms and htmx requests.
    pub csrf: String,
    /// One-shot message.
    pub flash: Option<Flash>,
    /// The session (to set messages).
    pub session: Session,
    /// Path of the request (marks the current navigation entry).
    pub path: String,
}

impl Ctx {
    /// The vendored htmx file, versioned.
    pub fn htmx_src(&self) -> &'static str {
        super::assets::HTMX_PATH
    }

    /// True when `prefix` is the current area (for `aria-current`).
    pub fn is_current(&self, prefix: &str) -> bool {
        self.path == prefix || self.path.starts_with(&format!("{prefix}/"))
    }

    /// The page's message area, with the pending message.
    pub fn messages(&self) -> MessageArea<'_> {
        MessageArea {
            flash: self.flash.as_ref(),
            out_of_band: false,
        }
    }
}

impl<S: Send + Sync> FromRequestParts<S> for Ctx {
    type Rejection = AppError;
    async fn from_request_parts(parts: &mut Parts, _: &S) -> Result<Self, Self::Rejection> {
        let session = session_of(&parts.extensions)?;
        let signed_in = parts.extensions.get::<CurrentUser>().is_some();
        let cookie = parts.extensions.get::<CookieToken>();
        let csrf = csrf_token(&session, signed_in, cookie).await?;
        let flash = take_flash(&session).await?;
        let user = parts.extensions.get::<CurrentUser>().map(|u| NavUser {
            id: u.0.id,
            name: u.0.full_name(),
            is_admin: u.0.is_admin,
            institution: u.0.institution_name.clone(),
        });
        Ok(Ctx {
            user,
            csrf,
            flash,
            session,
            path: parts.uri.path().to_owned(),
        })
    }
}
