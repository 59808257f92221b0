//! Static files, embedded in the binary so that it runs from any directory.

use axum::extract::Path;
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};

/// URL of the vendored htmx (the version is in the name, so it can be cached for long).
pub const HTMX_PATH: &str = "/static/vendor/htmx-2.0.11.min.js";
/// URL of the vendored uPlot (the evaluation page's live chart).
pub const UPLOT_JS: &str = "/static/vendor/uPlot-1.6.32.iife.min.js";
/// Its style sheet.
pub const UPLOT_CSS: &str = "/static/vendor/uPlot-1.6.32.min.css";
/// URL of the vendored three.js subset (the evaluation page's 3D view), an ES module.
pub const THREE_JS: &str = "/static/vendor/three-0.187.0-subset.min.js";

/// The evaluation page's WebAssembly module and its JavaScript glue, built by `build.rs`.
const WASM_PKG: &[(&str, &str, &[u8])] = &[
    (
        "glove_wasm.js",
        "text/javascript; charset=utf-8",
        include_bytes!(concat!(env!("GLOVE_WASM_PKG_DIR"), "/glove_wasm.js")),
    ),
    (
        "glove_wasm_bg.wasm",
        "application/wasm",
        include_bytes!(concat!(env!("GLOVE_WASM_PKG_DIR"), "/glove_wasm_bg.wasm")),
    ),
];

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
    (
        "js/outbox.js",
        "text/javascript; charset=utf-8",
        include_bytes!("../../static/js/outbox.js"),
    ),
    (
        "js/evaluation/main.js",
        "text/javascript; charset=utf-8",
        include_bytes!("../../static/js/evaluation/main.js"),
    ),
    (
        "js/evaluation/sources.js",
        "text/javascript; charset=utf-8",
        include_bytes!("../../static/js/evaluation/sources.js"),
    ),
    (
        "js/evaluation/upload.js",
        "text/javascript; charset=utf-8",
        include_bytes!("../../static/js/evaluation/upload.js"),
    ),
    (
        "js/evaluation/views.js",
        "text/javascript; charset=utf-8",
        include_bytes!("../../static/js/evaluation/views.js"),
    ),
    (
        "vendor/uPlot-1.6.32.iife.min.js",
        "text/javascript; charset=utf-8",
        include_bytes!("../../static/vendor/uPlot-1.6.32.iife.min.js"),
    ),
    (
        "vendor/uPlot-1.6.32.min.css",
        "text/css; charset=utf-8",
        include_bytes!("../../static/vendor/uPlot-1.6.32.min.css"),
    ),
    (
        "vendor/three-0.187.0-subset.min.js",
        "text/javascript; charset=utf-8",
        include_bytes!("../../static/vendor/three-0.187.0-subset.min.js"),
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

/// `GET /pkg/{file}`: the WebAssembly module (`application/wasm`) and its glue. Not versioned by
/// name, so browsers revalidate it each time rather than pair a new glue with an old module.
pub async fn serve_pkg(Path(file): Path<String>) -> Response {
    match WASM_PKG.iter().find(|(name, _, _)| *name == file) {
        Some((_, _, [])) => (
            StatusCode::SERVICE_UNAVAILABLE,
            "This server was built with BIOGLOVE_SKIP_WASM: the evaluation module is missing.",
        )
            .into_response(),
        Some((_, mime, body)) => (
            [
                (header::CONTENT_TYPE, HeaderValue::from_static(mime)),
                (header::CACHE_CONTROL, HeaderValue::from_static("no-cache")),
            ],
            *body,
        )
            .into_response(),
        None => StatusCode::NOT_FOUND.into_response(),
    }
}
