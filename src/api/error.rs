//! The API's errors: RFC 9457 problem documents (`application/problem+json`).

use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use bioglove_wire::problem::PROBLEM_JSON;
use bioglove_wire::{FieldError, Problem, ProblemKind};

/// A failed API request: the problem document and any header that goes with it.
#[derive(Debug)]
pub struct ApiError {
    /// The document sent.
    pub problem: Problem,
    headers: Vec<(header::HeaderName, HeaderValue)>,
}

/// Shorthand for handler results.
pub type ApiResult<T> = Result<T, ApiError>;

impl ApiError {
    /// A problem of `kind` with this detail.
    pub fn new(kind: ProblemKind, detail: impl Into<String>) -> ApiError {
        ApiError {
            problem: Problem::new(kind, detail),
            headers: Vec::new(),
        }
    }

    /// 422 listing the fields that failed.
    pub fn validation(errors: Vec<FieldError>) -> ApiError {
        ApiError {
            problem: Problem::validation(errors),
            headers: Vec::new(),
        }
    }

    /// 400 with this detail.
    pub fn bad_request(detail: impl Into<String>) -> ApiError {
        ApiError::new(ProblemKind::BadRequest, detail)
    }

    /// 404 with this detail.
    pub fn not_found(detail: impl Into<String>) -> ApiError {
        ApiError::new(ProblemKind::NotFound, detail)
    }

    /// 401: no valid credentials. The header tells the client which scheme to use.
    pub fn unauthenticated(detail: impl Into<String>) -> ApiError {
        ApiError::new(ProblemKind::Unauthenticated, detail).with_header(
            header::WWW_AUTHENTICATE,
            HeaderValue::from_static("Bearer realm=\"bioglove\""),
        )
    }

    /// 500: the cause is logged under a reference that the detail gives.
    pub fn internal(cause: impl std::fmt::Display) -> ApiError {
        let reference = crate::random::hex::<4>();
        tracing::error!(reference = %reference, error = %cause, "API request failed");
        ApiError::new(
            ProblemKind::Internal,
            format!(
                "The server could not complete this request; nothing was stored. Try again; if it \
                 keeps happening, give the reference {reference} to your administrator."
            ),
        )
    }

    /// Adds a response header.
    pub fn with_header(mut self, name: header::HeaderName, value: HeaderValue) -> ApiError {
        self.headers.push((name, value));
        self
    }
}

impl From<sqlx::Error> for ApiError {
    fn from(e: sqlx::Error) -> Self {
        ApiError::internal(e)
    }
}

impl From<anyhow::Error> for ApiError {
    fn from(e: anyhow::Error) -> Self {
        ApiError::internal(format!("{e:#}"))
    }
}

/// A problem document as a response (also for problems built elsewhere, e.g. 405).
pub fn problem_response(problem: &Problem) -> Response {
    let status = StatusCode::from_u16(problem.status).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR);
    let body = serde_json::to_vec(problem).unwrap_or_default();
    let mut resp = (status, body).into_response();
    resp.headers_mut()
        .insert(header::CONTENT_TYPE, HeaderValue::from_static(PROBLEM_JSON));
    resp
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let mut resp = problem_response(&self.problem);
        for (name, value) in self.headers {
            resp.headers_mut().insert(name, value);
        }
        resp
    }
}
