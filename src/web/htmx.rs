//! Requests made by htmx, and the answers they need.

use axum::extract::FromRequestParts;
use axum::http::request::Parts;
use axum::http::{HeaderMap, StatusCode};
use axum::response::{IntoResponse, Redirect, Response};

/// True for requests made by htmx that swap a part of the page. History restores (the browser's
/// back button after the cache was dropped) want the whole page, like a normal request.
pub fn is_htmx(headers: &HeaderMap) -> bool {
    headers.contains_key("hx-request") && !headers.contains_key("hx-history-restore-request")
}

/// Extractor: whether the request came from htmx (see [`is_htmx`]).
#[derive(Clone, Copy, Debug)]
pub struct Htmx(pub bool);

impl<S: Send + Sync> FromRequestParts<S> for Htmx {
    type Rejection = std::convert::Infallible;
    async fn from_request_parts(parts: &mut Parts, _: &S) -> Result<Self, Self::Rejection> {
        Ok(Htmx(is_htmx(&parts.headers)))
    }
}

/// Sends the browser to `to`. htmx would follow a redirect inside its XHR and swap the target
/// page into the current one, so it is asked to navigate instead (`HX-Redirect`, with `status`).
pub fn redirect(htmx: bool, to: &'static str, status: StatusCode) -> Response {
    if htmx {
        ([("hx-redirect", to)], status).into_response()
    } else {
        Redirect::to(to).into_response()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn history_restores_are_full_page_requests() {
        let mut h = HeaderMap::new();
        assert!(!is_htmx(&h));
        h.insert("hx-request", "true".parse().unwrap());
        assert!(is_htmx(&h));
        h.insert("hx-history-restore-request", "true".parse().unwrap());
        assert!(!is_htmx(&h));
    }

    #[test]
    fn htmx_is_asked_to_navigate() {
        let r = redirect(true, "/sign-in", StatusCode::UNAUTHORIZED);
        assert_eq!(r.status(), StatusCode::UNAUTHORIZED);
        assert_eq!(r.headers()["hx-redirect"], "/sign-in");
        let r = redirect(false, "/sign-in", StatusCode::UNAUTHORIZED);
        assert_eq!(r.status(), StatusCode::SEE_OTHER);
        assert_eq!(r.headers()["location"], "/sign-in");
    }
}
