//! Security headers on every answer.

use super::state::AppState;
use axum::extract::{Request, State};
use axum::http::{HeaderValue, header};
use axum::middleware::Next;
use axum::response::Response;

/// `'wasm-unsafe-eval'` lets the evaluation page compile its WebAssembly module (served by this
/// origin); it allows no JavaScript `eval`.
const CSP: &str = "default-src 'self'; script-src 'self' 'wasm-unsafe-eval'; style-src 'self'; \
    img-src 'self' data:; connect-src 'self'; object-src 'none'; base-uri 'none'; \
    frame-ancestors 'none'; form-action 'self'";

/// The evaluation page also talks to the serial bridge (`bioglove bridge`), which listens on
/// loopback only; no other page may open connections beyond this origin.
const CSP_EVALUATION: &str = "default-src 'self'; script-src 'self' 'wasm-unsafe-eval'; \
    style-src 'self'; img-src 'self' data:; \
    connect-src 'self' ws://127.0.0.1:* ws://localhost:* ws://[::1]:*; object-src 'none'; \
    base-uri 'none'; frame-ancestors 'none'; form-action 'self'";

/// Path of the evaluation page.
const EVALUATION_PAGE: &str = "/evaluations/new";

/// The headers every answer carries (HSTS only when the server is reached over TLS).
pub fn common(secure_cookies: bool) -> Vec<(header::HeaderName, &'static str)> {
    let mut h = vec![
        (header::CONTENT_SECURITY_POLICY, CSP),
        (header::X_CONTENT_TYPE_OPTIONS, "nosniff"),
        (header::X_FRAME_OPTIONS, "DENY"),
        (header::REFERRER_POLICY, "same-origin"),
        (
            header::HeaderName::from_static("permissions-policy"),
            "camera=(), microphone=(), geolocation=(), payment=()",
        ),
        (
            header::HeaderName::from_static("cross-origin-opener-policy"),
            "same-origin",
        ),
    ];
    if secure_cookies {
        h.push((header::STRICT_TRANSPORT_SECURITY, "max-age=31536000"));
    }
    h
}

/// The [`common`] headers as raw header lines (`name: value\r\n`…), for the answers that the
/// HTTP layer writes itself before any request reaches the router (see `web::server`).
pub fn raw_lines(secure_cookies: bool) -> Vec<u8> {
    let mut out = Vec::new();
    for (name, value) in common(secure_cookies) {
        out.extend_from_slice(name.as_str().as_bytes());
        out.extend_from_slice(b": ");
        out.extend_from_slice(value.as_bytes());
        out.extend_from_slice(b"\r\n");
    }
    out.extend_from_slice(b"cache-control: no-store\r\n");
    out
}

/// Adds the security headers to every response; pages (not static files) are never cached,
/// since they show patient data.
pub async fn security_headers(State(state): State<AppState>, req: Request, next: Next) -> Response {
    let path = req.uri().path();
    let is_static = path.starts_with("/static/") || path.starts_with("/pkg/");
    let is_evaluation_page = path == EVALUATION_PAGE;
    let mut resp = next.run(req).await;
    let h = resp.headers_mut();
    for (name, value) in common(state.settings.secure_cookies) {
        h.insert(name, HeaderValue::from_static(value));
    }
    if is_evaluation_page {
        h.insert(
            header::CONTENT_SECURITY_POLICY,
            HeaderValue::from_static(CSP_EVALUATION),
        );
    }
    if !is_static {
        h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
        h.insert(header::VARY, HeaderValue::from_static("HX-Request"));
    }
    resp
}
