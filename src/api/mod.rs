//! The REST API under `/api/v1` (JSON; errors as RFC 9457 problem documents). Its bodies are
//! the types of the `bioglove-wire` crate, shared with the browser client; its OpenAPI document
//! is generated from the handlers (`openapi`).
//!
//! Every route is registered through [`ApiRoutes`], which keeps the table of (method, path) the
//! router serves: a test compares it with the OpenAPI document both ways.

pub mod auth;
pub mod error;
pub mod evaluations;
pub mod log_format;
mod log_lines;
pub mod openapi;
pub mod preferences;
pub mod raw_log;
pub mod sessions;
pub mod upload_stream;

use crate::web::state::AppState;
use axum::Router;
use axum::extract::{FromRequest, FromRequestParts, Request};
use axum::handler::Handler;
use axum::http::request::Parts;
use axum::http::{Method, StatusCode, header};
use axum::middleware::Next;
use axum::response::Response;
use axum::routing::{MethodFilter, on};
use bioglove_wire::{API_PREFIX, Problem, ProblemKind};
use error::ApiError;
use serde::de::DeserializeOwned;

/// Largest JSON body (an evaluation with 4000 characters of notes is under 20 KiB).
pub const MAX_JSON_BYTES: usize = 64 * 1024;

/// Extractor: a JSON body of type `T`, refused as a problem document when it is not JSON, too
/// large, of the wrong shape or carries unknown fields.
#[derive(Debug)]
pub struct JsonBody<T>(pub T);

impl<T: DeserializeOwned, S: Send + Sync> FromRequest<S> for JsonBody<T> {
    type Rejection = ApiError;

    async fn from_request(req: Request, _: &S) -> Result<Self, ApiError> {
        let is_json = req
            .headers()
            .get(header::CONTENT_TYPE)
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.split(';').next())
            .is_some_and(|m| {
                let m = m.trim().to_ascii_lowercase();
                m == "application/json" || (m.starts_with("application/") && m.ends_with("+json"))
            });
        if !is_json {
            return Err(ApiError::new(
                ProblemKind::UnsupportedMediaType,
                "The body must be JSON, sent with Content-Type: application/json.",
            ));
        }
        let bytes = axum::body::to_bytes(req.into_body(), MAX_JSON_BYTES)
            .await
            .map_err(|_| {
                ApiError::new(
                    ProblemKind::PayloadTooLarge,
                    format!("The JSON body is larger than {MAX_JSON_BYTES} bytes."),
                )
            })?;
        // The path names the field of a wrong type, which serde's message alone does not.
        let mut de = serde_json::Deserializer::from_slice(&bytes);
        let value = serde_path_to_error::deserialize(&mut de).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner();
            if path.is_empty() || path == "." {
                ApiError::bad_request(format!("The JSON body is not valid: {inner}."))
            } else {
                ApiError::bad_request(format!("The JSON body is not valid: {path}: {inner}."))
            }
        })?;
        de.end()
            .map_err(|e| ApiError::bad_request(format!("The JSON body is not valid: {e}.")))?;
        Ok(JsonBody(value))
    }
}

/// Extractor: the query string as `T`, refused as a problem document when it cannot be read.
#[derive(Debug)]
pub struct ApiQuery<T>(pub T);

impl<T: DeserializeOwned, S: Send + Sync> FromRequestParts<S> for ApiQuery<T> {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, _: &S) -> Result<Self, ApiError> {
        axum::extract::Query::try_from_uri(&parts.uri)
            .map(|axum::extract::Query(v)| ApiQuery(v))
            .map_err(|e| {
                ApiError::bad_request(format!("The query string is not valid: {}.", e.body_text()))
            })
    }
}

/// The API's router together with the table of what it serves.
pub struct ApiRoutes {
    router: Router<AppState>,
    table: Vec<(Method, String)>,
}

impl ApiRoutes {
    fn new() -> ApiRoutes {
        ApiRoutes {
            router: Router::new(),
            table: Vec::new(),
        }
    }

    /// Serves `method` on `path` (relative to [`API_PREFIX`]) with `handler`.
    fn add<H, T>(mut self, method: Method, path: &str, handler: H) -> ApiRoutes
    where
        H: Handler<T, AppState>,
        T: 'static,
    {
        let filter = MethodFilter::try_from(method.clone()).expect("a standard method");
        self.router = self.router.route(path, on(filter, handler));
        self.table.push((method, format!("{API_PREFIX}{path}")));
        self
    }

    /// Every (method, full path) served, in the OpenAPI path syntax (`{param}`).
    pub fn table(&self) -> &[(Method, String)] {
        &self.table
    }
}

/// The API's routes.
pub fn routes() -> ApiRoutes {
    ApiRoutes::new()
        .add(Method::POST, "/sessions", sessions::sign_in)
        .add(Method::DELETE, "/sessions/current", sessions::sign_out)
        .add(Method::POST, "/evaluations", evaluations::create)
        .add(Method::GET, "/evaluations", evaluations::list)
        .add(Method::GET, "/evaluations/{uuid}", evaluations::get_one)
        .add(Method::PUT, "/evaluations/{uuid}/raw-log", raw_log::put)
        .add(Method::GET, "/evaluations/{uuid}/raw-log", raw_log::get)
        .add(Method::GET, "/preferences", preferences::get)
        .add(Method::PUT, "/preferences", preferences::put)
        .add(Method::DELETE, "/preferences", preferences::reset)
        .add(Method::GET, "/openapi.json", openapi::document)
}

/// The detail of the API's own 404 (no such endpoint), as opposed to a missing resource.
pub const NO_SUCH_ENDPOINT: &str = "No such API endpoint: see /api/v1/openapi.json.";

/// The answer for a path under the prefix that the API does not serve.
pub async fn no_such_endpoint() -> ApiError {
    ApiError::not_found(NO_SUCH_ENDPOINT)
}

/// The method routers answer a wrong method with a bare 405; this makes it a problem document
/// (RFC 9457 `about:blank`: nothing more to it than the status), keeping `Allow`.
async fn method_not_allowed_as_problem(req: Request, next: Next) -> Response {
    let method = req.method().clone();
    let resp = next.run(req).await;
    if resp.status() != StatusCode::METHOD_NOT_ALLOWED
        || resp.headers().contains_key(header::CONTENT_TYPE)
    {
        return resp;
    }
    let allow = resp
        .headers()
        .get(header::ALLOW)
        .cloned()
        .unwrap_or(header::HeaderValue::from_static(""));
    let problem = Problem {
        type_uri: "about:blank".into(),
        title: "Method Not Allowed".into(),
        status: 405,
        detail: format!(
            "{method} is not served here; allowed: {}.",
            allow.to_str().unwrap_or("")
        ),
        instance: None,
        errors: Vec::new(),
    };
    let mut out = error::problem_response(&problem);
    out.headers_mut().insert(header::ALLOW, allow);
    out
}

/// The API, to nest under [`API_PREFIX`].
pub fn router() -> Router<AppState> {
    routes()
        .router
        .route("/", axum::routing::any(no_such_endpoint))
        .fallback(no_such_endpoint)
        .layer(axum::middleware::from_fn(method_not_allowed_as_problem))
}
