//! Static files, embedded in the binary so that it runs from any directory.

use axum::extract::Path;
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};

/// URL of the vendored htmx (the version is in the name, so it can be cached for long).
pub const HTMX_PATH: &str = "/static/vendor/htmx-2.0.11.min.js";

const FILES: &[(&str, &str, &[u8])] = &[
    (
        "vendor/htmx-2.0.11.min.js",
        "text/javascript; charset=utf-8",
        include_bytes!("../../static/vendor/htmx-2.0.11.min.js"),
    ),
    (
        "css/app.css",
        "text/css; charset=utf-8",
        include_bytes!("../../static/css/app.css"),
    ),
    (
        "css/report.css",
        "text/css; charset=utf-8",
        include_bytes!("../../static/css/report.css"),
    ),
    (
        "js/app.js",
        "text/javascript; charset=utf-8",
        include_bytes!("../../static/js/app.js"),
    ),
];

/// `GET /static/{*path}`.
pub async fn serve(Path(path): Path<String>) -> Response {
    let Some((_, mime, body)) = FILES.iter().find(|(p, _, _)| *p == path) else {
        return StatusCode::NOT_FOUND.into_response();
    };
    let cache = if path.starts_with("vendor/") {
        "public, max-age=31536000, immutable"
    } else {
        "public, max-age=300"
    };
    (
        [
            (header::CONTENT_TYPE, HeaderValue::from_static(mime)),
            (header::CACHE_CONTROL, HeaderValue::from_static(cache)),
        ],
        *body,
    )
        .into_response()
}
