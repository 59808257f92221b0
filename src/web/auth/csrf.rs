//! CSRF tokens, and the layer that requires one on every state-changing request.
//!
//! A session holds its own token. A visitor without a session (the sign-in and create-account
//! forms) gets a signed double-submit cookie instead: `bioglove_csrf=TOKEN.MAC`, where MAC is an
//! HMAC-SHA-256 of the token under a key all app servers share (`db::secrets`). The form sends
//! TOKEN back; a request is accepted when it matches a cookie whose MAC is right. So an anonymous
//! visit stores nothing on the server until a session is needed (signing in, a message to show).

use crate::web::error::AppError;
use crate::web::state::AppState;
use axum::body::Body;
use axum::extract::{Request, State};
use axum::http::{HeaderMap, HeaderValue, Method, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use hmac::{KeyInit as _, Mac as _};
use tower_sessions::Session;

/// Session key of the token.
pub(crate) const CSRF: &str = "csrf";

/// Name of the signed cookie of visitors without a session.
pub const CSRF_COOKIE: &str = "bioglove_csrf";

/// Name of the key in `app_secrets`.
pub const KEY_NAME: &str = "csrf_cookie_key";

/// Largest form body the check reads (forms are small; uploads go through the API).
const MAX_FORM_BYTES: usize = 64 * 1024;

/// The token of a visitor without a session, from its valid cookie or new (request extension
/// set by [`verify_csrf`]).
#[derive(Clone, Debug)]
pub struct CookieToken(pub String);

/// The token for a page: the session's when it has one (or a user, who then gets one), else the
/// cookie's, so that an anonymous page view stores no session.
pub async fn csrf_token(
    session: &Session,
    signed_in: bool,
    cookie: Option<&CookieToken>,
) -> Result<String, AppError> {
    if let Some(t) = session.get::<String>(CSRF).await? {
        return Ok(t);
    }
    if !signed_in && let Some(c) = cookie {
        return Ok(c.0.clone());
    }
    let t = crate::random::hex::<32>();
    session.insert(CSRF, &t).await?;
    Ok(t)
}

/// Drops the token; the next page gets a new one.
pub async fn forget(session: &Session) -> Result<(), tower_sessions::session::Error> {
    session.remove::<String>(CSRF).await.map(drop)
}

fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

fn mac(key: &[u8], token: &str) -> String {
    let mut m = hmac::Hmac::<sha2::Sha256>::new_from_slice(key).expect("HMAC takes any key length");
    m.update(token.as_bytes());
    m.finalize()
        .into_bytes()
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The cookie's value for `token`.
fn cookie_value(key: &[u8], token: &str) -> String {
    format!("{token}.{}", mac(key, token))
}

/// The token of a valid `bioglove_csrf` cookie among `headers`.
fn token_from_cookie(key: &[u8], headers: &HeaderMap) -> Option<String> {
    headers
        .get_all(header::COOKIE)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(';'))
        .filter_map(|c| c.trim().strip_prefix(CSRF_COOKIE)?.strip_prefix('='))
        .find_map(|v| {
            let (token, sig) = v.split_once('.')?;
            constant_time_eq(sig.as_bytes(), mac(key, token).as_bytes()).then(|| token.to_owned())
        })
}

/// Rejects state-changing requests without the right CSRF token, taken from the `X-CSRF-Token`
/// header (htmx) or the `csrf` form field: the session's token, or for a request without one the
/// signed cookie's. Gives visitors without a valid cookie a new one.
pub async fn verify_csrf(State(state): State<AppState>, mut req: Request, next: Next) -> Response {
    let key = state.csrf_key.as_bytes();
    let from_cookie = token_from_cookie(key, req.headers());
    let new_cookie = from_cookie.is_none().then(crate::random::hex::<32>);
    let cookie_token = from_cookie.clone().or_else(|| new_cookie.clone());
    if let Some(t) = &cookie_token {
        req.extensions_mut().insert(CookieToken(t.clone()));
    }
    let mut resp = if matches!(*req.method(), Method::GET | Method::HEAD | Method::OPTIONS) {
        next.run(req).await
    } else {
        check(req, next, from_cookie).await
    };
    if let Some(t) = new_cookie {
        let secure = if state.settings.secure_cookies {
            "; Secure"
        } else {
            ""
        };
        let c = format!(
            "{CSRF_COOKIE}={}; Path=/; HttpOnly; SameSite=Lax{secure}",
            cookie_value(key, &t)
        );
        if let Ok(v) = HeaderValue::from_str(&c) {
            resp.headers_mut().append(header::SET_COOKIE, v);
        }
    }
    resp
}

async fn check(req: Request, next: Next, from_cookie: Option<String>) -> Response {
    let Some(session) = req.extensions().get::<Session>().cloned() else {
        return AppError::Csrf.into_response();
    };
    let expected = match session.get::<String>(CSRF).await {
        Ok(Some(t)) => t,
        Ok(None) => match from_cookie {
            Some(t) => t,
            None => return AppError::Csrf.into_response(),
        },
        Err(_) => return AppError::Csrf.into_response(),
    };
    if let Some(h) = req.headers().get("x-csrf-token") {
        return if constant_time_eq(h.as_bytes(), expected.as_bytes()) {
            next.run(req).await
        } else {
            AppError::Csrf.into_response()
        };
    }
    let is_form = req
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.starts_with("application/x-www-form-urlencoded"));
    if !is_form {
        return AppError::Csrf.into_response();
    }
    let (parts, body) = req.into_parts();
    let Ok(bytes) = axum::body::to_bytes(body, MAX_FORM_BYTES).await else {
        return AppError::BadRequest("The form is too large.".into()).into_response();
    };
    let ok = form_urlencoded::parse(&bytes)
        .find(|(k, _)| k == "csrf")
        .is_some_and(|(_, v)| constant_time_eq(v.as_bytes(), expected.as_bytes()));
    if !ok {
        return AppError::Csrf.into_response();
    }
    next.run(Request::from_parts(parts, Body::from(bytes)))
        .await
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_compare_equal_only_when_identical() {
        assert!(constant_time_eq(b"abc", b"abc"));
        assert!(!constant_time_eq(b"abc", b"abd"));
        assert!(!constant_time_eq(b"abc", b"abcd"));
    }

    #[test]
    fn only_a_cookie_signed_with_the_key_gives_its_token() {
        let key = b"k1";
        let mut h = HeaderMap::new();
        let v = format!("other=1; {CSRF_COOKIE}={}", cookie_value(key, "tok"));
        h.insert(header::COOKIE, HeaderValue::from_str(&v).unwrap());
        assert_eq!(token_from_cookie(key, &h).as_deref(), Some("tok"));
        assert_eq!(token_from_cookie(b"k2", &h), None);
        let mut forged = HeaderMap::new();
        let f = format!("{CSRF_COOKIE}=tok2.{}", mac(key, "tok"));
        forged.insert(header::COOKIE, HeaderValue::from_str(&f).unwrap());
        assert_eq!(token_from_cookie(key, &forged), None);
    }
}
