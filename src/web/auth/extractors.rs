//! Extractors for handlers: the signed-in user (required, administrator, optional) and the session.

use super::session::{CurrentUser, session_of};
use crate::db::users::User;
use crate::web::error::AppError;
use crate::web::htmx;
use axum::extract::FromRequestParts;
use axum::http::StatusCode;
use axum::http::request::Parts;
use axum::response::{IntoResponse, Response};
use std::sync::Arc;
use tower_sessions::Session;

/// Why a page needs a signed-in user: anonymous visitors are sent to sign in.
#[derive(Debug)]
pub struct SignInRequired {
    htmx: bool,
}

impl IntoResponse for SignInRequired {
    fn into_response(self) -> Response {
        htmx::redirect(self.htmx, "/sign-in", StatusCode::UNAUTHORIZED)
    }
}

/// Extractor: the signed-in user, or a redirect to the sign-in page.
#[derive(Clone, Debug)]
pub struct Signed(pub Arc<User>);

impl<S: Send + Sync> FromRequestParts<S> for Signed {
    type Rejection = SignInRequired;
    async fn from_request_parts(parts: &mut Parts, _: &S) -> Result<Self, Self::Rejection> {
        match parts.extensions.get::<CurrentUser>() {
            Some(u) => Ok(Signed(u.0.clone())),
            None => Err(SignInRequired {
                htmx: htmx::is_htmx(&parts.headers),
            }),
        }
    }
}

/// Extractor: a signed-in administrator; other users get 403, anonymous ones the sign-in page.
#[derive(Clone, Debug)]
pub struct Admin(pub Arc<User>);

impl<S: Send + Sync> FromRequestParts<S> for Admin {
    type Rejection = Response;
    async fn from_request_parts(parts: &mut Parts, s: &S) -> Result<Self, Self::Rejection> {
        let Signed(u) = Signed::from_request_parts(parts, s)
            .await
            .map_err(IntoResponse::into_response)?;
        if u.is_admin {
            Ok(Admin(u))
        } else {
            Err(AppError::Forbidden.into_response())
        }
    }
}

/// Extractor: the signed-in user, if any.
pub struct MaybeUser(pub Option<Arc<User>>);

impl<S: Send + Sync> FromRequestParts<S> for MaybeUser {
    type Rejection = std::convert::Infallible;
    async fn from_request_parts(parts: &mut Parts, _: &S) -> Result<Self, Self::Rejection> {
        Ok(MaybeUser(
            parts.extensions.get::<CurrentUser>().map(|u| u.0.clone()),
        ))
    }
}

/// Extractor: the session, for handlers that only need it.
pub struct Sess(pub Session);

impl<S: Send + Sync> FromRequestParts<S> for Sess {
    type Rejection = AppError;
    async fn from_request_parts(parts: &mut Parts, _: &S) -> Result<Self, Self::Rejection> {
        Ok(Sess(session_of(&parts.extensions)?))
    }
}
