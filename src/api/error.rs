//! The API's errors: RFC 9457 problem documents (`application/problem+json`).

//! They are rendered, logged and given the request id by the one error layer of the server
//! ([`crate::web::error::render_errors`]), like the pages' errors.

use crate::web::error::AppError;
use axum::http::{HeaderValue, header};
use axum::response::{IntoResponse, Response};
use bioglove_wire::{FieldError, Problem, ProblemKind};

/// A failed API request: the problem document and any header that goes with it.
#[derive(Debug)]
pub struct ApiError {
    /// The document sent (boxed: handlers return it in every `Result`).
    pub problem: Box<Problem>,
    headers: Vec<(header::HeaderName, HeaderValue)>,
    /// An internal cause, for the log only.
    cause: Option<anyhow::Error>,
}

/// Shorthand for handler results.
pub type ApiResult<T> = Result<T, ApiError>;

impl ApiError {
    /// A problem of `kind` with this detail.
    pub fn new(kind: ProblemKind, detail: impl Into<String>) -> ApiError {
        ApiError {
            problem: Box::new(Problem::new(kind, detail)),
            headers: Vec::new(),
            cause: None,
        }
    }

    /// 422 listing the fields that failed.
    pub fn validation(errors: Vec<FieldError>) -> ApiError {
        ApiError {
            problem: Box::new(Problem::validation(errors)),
            headers: Vec::new(),
            cause: None,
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

    /// 500: the cause is logged with the request id, which the document's `instance` gives.
    pub fn internal(cause: impl std::fmt::Display) -> ApiError {
        ApiError {
            cause: Some(anyhow::anyhow!("{cause}")),
            ..ApiError::new(
                ProblemKind::Internal,
                "The server could not complete this request; nothing was stored. Try again; if \
                 it keeps happening, give this answer's request id (`instance`) to your \
                 administrator.",
            )
        }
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

pub use crate::web::error::problem_response;

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let mut resp = AppError::Problem {
            problem: self.problem,
            cause: self.cause,
        }
        .into_response();
        for (name, value) in self.headers {
            resp.headers_mut().insert(name, value);
        }
        resp
    }
}
