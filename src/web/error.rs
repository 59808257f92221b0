//! The one error type of the web handlers, and the layer that gives it a face.
//!
//! A handler answers an [`AppError`] as a value: its response carries the error and no body yet.
//! [`render_errors`], one layer around every route, logs it (once, inside the request's span,
//! which carries the request id) and renders it for whoever asked: an error page, a message in
//! the page's message area for htmx, or an RFC 9457 problem document ([`Problem`], the API's
//! wire type) under `/api/`, with the request id as its `instance`.

use super::flash::Flash;
use super::htmx::is_htmx;
use askama::Template;
use axum::extract::Request;
use axum::http::{HeaderValue, StatusCode, header};
use axum::middleware::Next;
use axum::response::{Html, IntoResponse, Response};
use bioglove_wire::problem::PROBLEM_JSON;
use bioglove_wire::{Problem, ProblemKind};
use std::sync::Arc;
use tower_http::request_id::RequestId;

/// What went wrong in a request. Each variant answers with its own status and a message that is
/// safe to show; internal causes are logged, never sent.
#[derive(Debug, thiserror::Error)]
pub enum AppError {
    /// 404: no such page or object, or the caller may not know it exists (other institutions).
    #[error("Not found")]
    NotFound,
    /// 403: signed in but not allowed (e.g. a user on an administrator page).
    #[error("You do not have access to this page")]
    Forbidden,
    /// 403: missing or wrong CSRF token.
    #[error("This form has expired or was not sent from this site. Reload the page and try again.")]
    Csrf,
    /// 400: the request itself is malformed.
    #[error("{0}")]
    BadRequest(String),
    /// 500: anything else; the cause is logged, the user sees the request id.
    #[error("internal error")]
    Internal(#[from] anyhow::Error),
    /// An API answer with its own problem document; `cause` (internal faults) is logged.
    #[error("{}", .problem.detail)]
    Problem {
        /// The document sent (its `instance` is set to the request id when rendered).
        problem: Box<Problem>,
        /// What to log, never sent.
        cause: Option<anyhow::Error>,
    },
}

impl From<sqlx::Error> for AppError {
    fn from(e: sqlx::Error) -> Self {
        AppError::Internal(e.into())
    }
}

impl From<tower_sessions::session::Error> for AppError {
    fn from(e: tower_sessions::session::Error) -> Self {
        AppError::Internal(e.into())
    }
}

impl From<askama::Error> for AppError {
    fn from(e: askama::Error) -> Self {
        AppError::Internal(e.into())
    }
}

/// What the user is told about an internal error.
const INTERNAL_MESSAGE: &str = "The server could not complete this request. Please try again; if it keeps happening, give this reference to your administrator.";

impl AppError {
    /// The HTTP status.
    pub fn status(&self) -> StatusCode {
        match self {
            AppError::NotFound => StatusCode::NOT_FOUND,
            AppError::Forbidden | AppError::Csrf => StatusCode::FORBIDDEN,
            AppError::BadRequest(_) => StatusCode::BAD_REQUEST,
            AppError::Internal(_) => StatusCode::INTERNAL_SERVER_ERROR,
            AppError::Problem { problem, .. } => {
                StatusCode::from_u16(problem.status).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR)
            }
        }
    }

    /// Heading of the error page.
    fn title(&self) -> &str {
        match self {
            AppError::Problem { problem, .. } => &problem.title,
            AppError::NotFound => "Not found",
            AppError::Forbidden => "Access denied",
            AppError::Csrf => "Form expired",
            AppError::BadRequest(_) => "Bad request",
            AppError::Internal(_) => "Something went wrong",
        }
    }

    /// The message shown to the user (never an internal cause).
    pub fn message(&self) -> String {
        match self {
            AppError::Internal(_) => INTERNAL_MESSAGE.to_owned(),
            other => other.to_string(),
        }
    }

    /// The error as a problem document (the API's face).
    pub fn problem(&self) -> Problem {
        let kind = match self {
            AppError::Problem { problem, .. } => return (**problem).clone(),
            AppError::NotFound => ProblemKind::NotFound,
            AppError::Forbidden => ProblemKind::Forbidden,
            AppError::Csrf => ProblemKind::CsrfFailed,
            AppError::BadRequest(_) => ProblemKind::BadRequest,
            AppError::Internal(_) => ProblemKind::Internal,
        };
        Problem::new(kind, self.message())
    }
}

/// The error a response stands for, until [`render_errors`] renders it.
#[derive(Clone, Debug)]
struct Failure(Arc<AppError>);

impl IntoResponse for AppError {
    fn into_response(self) -> Response {
        let mut resp = self.status().into_response();
        resp.extensions_mut().insert(Failure(Arc::new(self)));
        resp
    }
}

/// Renders a template, or the error page when rendering fails.
pub fn render<T: Template>(t: &T) -> Response {
    match t.render() {
        Ok(html) => Html(html).into_response(),
        Err(e) => AppError::from(e).into_response(),
    }
}

#[derive(Template)]
#[template(path = "error.html")]
struct ErrorPage<'a> {
    status: u16,
    title: &'a str,
    flash: Flash,
    request_id: Option<&'a str>,
}

/// Who an error is rendered for.
enum Face {
    /// A browser opening a page: the error page.
    Page,
    /// htmx swapping a part of the page: a message in the page's message area.
    Htmx,
    /// A program using the API: a problem document.
    Api,
}

/// The layer that logs and renders every [`AppError`] (see the module documentation). Headers the
/// inner layers set on the failed response (a new session cookie, for instance) are kept.
pub async fn render_errors(req: Request, next: Next) -> Response {
    let path = req.uri().path().to_owned();
    let face = if path == "/api" || path.starts_with("/api/") {
        Face::Api
    } else if is_htmx(req.headers()) {
        Face::Htmx
    } else {
        Face::Page
    };
    let request_id = req
        .extensions()
        .get::<RequestId>()
        .and_then(|id| id.header_value().to_str().ok())
        .map(str::to_owned);
    let resp = next.run(req).await;
    let Some(Failure(error)) = resp.extensions().get::<Failure>().cloned() else {
        return resp;
    };
    log(&error);
    let (mut parts, _) = resp.into_parts();
    parts.extensions.remove::<Failure>();
    let face = match face {
        Face::Api => {
            let mut problem = error.problem();
            problem.instance = request_id;
            problem_response(&problem)
        }
        Face::Htmx => htmx_message(&error, request_id.as_deref()),
        Face::Page => error_page(&error, request_id.as_deref()),
    };
    let (face, body) = face.into_parts();
    parts.headers.extend(face.headers);
    Response::from_parts(parts, body)
}

fn log(error: &AppError) {
    match error {
        AppError::Internal(cause)
        | AppError::Problem {
            cause: Some(cause), ..
        } => {
            tracing::error!(status = error.status().as_u16(), error = %format!("{cause:#}"), "request failed");
        }
        other => {
            tracing::debug!(status = other.status().as_u16(), reason = %other, "request refused");
        }
    }
}

fn error_page(error: &AppError, request_id: Option<&str>) -> Response {
    let page = ErrorPage {
        status: error.status().as_u16(),
        title: error.title(),
        flash: Flash::error(error.message()),
        request_id,
    };
    match page.render() {
        Ok(html) => Html(html).into_response(),
        Err(e) => {
            // Not an AppError: this is the renderer of those.
            tracing::error!(error = %e, "rendering the error page failed");
            "Internal error".into_response()
        }
    }
}

/// A problem document as a response.
pub fn problem_response(problem: &Problem) -> Response {
    let status = StatusCode::from_u16(problem.status).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR);
    let body = serde_json::to_vec(problem).unwrap_or_default();
    let mut resp = (status, body).into_response();
    resp.headers_mut()
        .insert(header::CONTENT_TYPE, HeaderValue::from_static(PROBLEM_JSON));
    resp
}

/// For htmx: the message, put in the page's message area instead of the request's target.
fn htmx_message(error: &AppError, request_id: Option<&str>) -> Response {
    let text = match (error, request_id) {
        (AppError::Internal(_), Some(id)) => format!("{} (reference {id})", error.message()),
        _ => error.message(),
    };
    let html = Flash::error(text).render().unwrap_or_default();
    let mut resp = Html(html).into_response();
    let h = resp.headers_mut();
    h.insert("hx-retarget", HeaderValue::from_static("#messages"));
    h.insert("hx-reswap", HeaderValue::from_static("innerHTML"));
    resp
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::Router;
    use axum::body::Body;
    use axum::routing::get;
    use tower::ServiceExt as _;
    use tower_http::request_id::{MakeRequestUuid, SetRequestIdLayer};

    const HTML: &str = "text/html; charset=utf-8";

    fn app() -> Router {
        Router::new()
            .route("/page", get(|| async { AppError::NotFound }))
            .route(
                "/boom",
                get(|| async { AppError::Internal(anyhow::anyhow!("disk on fire")) }),
            )
            .route("/api/v1/secret", get(|| async { AppError::Forbidden }))
            .route(
                "/api/v1/fault",
                get(|| async {
                    AppError::Problem {
                        problem: Box::new(Problem::new(ProblemKind::Internal, "try again")),
                        cause: Some(anyhow::anyhow!("disk on fire")),
                    }
                }),
            )
            .route(
                "/with-cookie",
                get(|| async { ([(header::SET_COOKIE, "s=1")], AppError::Csrf) }),
            )
            .route("/fine", get(|| async { "ok" }))
            .fallback(|| async { AppError::NotFound })
            .layer(axum::middleware::from_fn(render_errors))
            .layer(SetRequestIdLayer::x_request_id(MakeRequestUuid))
    }

    async fn send(
        path: &str,
        headers: &[(&str, &str)],
    ) -> (StatusCode, axum::http::HeaderMap, String) {
        let mut req = Request::get(path);
        for (k, v) in headers {
            req = req.header(*k, *v);
        }
        let resp = app()
            .oneshot(req.body(Body::empty()).unwrap())
            .await
            .unwrap();
        let (parts, body) = resp.into_parts();
        let body = axum::body::to_bytes(body, 1 << 20).await.unwrap();
        (
            parts.status,
            parts.headers,
            String::from_utf8(body.to_vec()).unwrap(),
        )
    }

    #[tokio::test]
    async fn a_page_gets_the_error_page_with_the_request_id() {
        let (status, h, body) = send("/page", &[("x-request-id", "req-1")]).await;
        assert_eq!(status, StatusCode::NOT_FOUND);
        assert_eq!(h[header::CONTENT_TYPE], HTML);
        assert!(body.contains("<h1>Not found</h1>"), "{body}");
        assert!(body.contains("Reference: <code>req-1</code>"), "{body}");
        // Without an id from the client, the layer makes a UUID.
        let (_, _, body) = send("/boom", &[]).await;
        assert!(body.contains("give this reference"), "{body}");
        assert!(!body.contains("disk on fire"), "the cause is never sent");
        let id = body
            .split("<code>")
            .nth(1)
            .unwrap()
            .split('<')
            .next()
            .unwrap();
        assert!(uuid::Uuid::parse_str(id).is_ok(), "{id}");
    }

    #[tokio::test]
    async fn htmx_gets_a_message_in_the_message_area() {
        let (status, h, body) = send(
            "/boom",
            &[("hx-request", "true"), ("x-request-id", "req-2")],
        )
        .await;
        assert_eq!(status, StatusCode::INTERNAL_SERVER_ERROR);
        assert_eq!(h["hx-retarget"], "#messages");
        assert_eq!(h["hx-reswap"], "innerHTML");
        assert!(
            body.starts_with("<p class=\"flash error\" role=\"alert\">"),
            "{body}"
        );
        assert!(body.contains("(reference req-2)"), "{body}");
        // A history restore wants the whole page.
        let (_, h, body) = send(
            "/page",
            &[
                ("hx-request", "true"),
                ("hx-history-restore-request", "true"),
            ],
        )
        .await;
        assert!(h.get("hx-retarget").is_none());
        assert!(body.contains("<html"));
    }

    #[tokio::test]
    async fn the_api_gets_problem_json() {
        let (status, h, body) = send(
            "/api/v1/secret",
            &[("x-request-id", "req-3"), ("hx-request", "true")],
        )
        .await;
        assert_eq!(status, StatusCode::FORBIDDEN);
        assert_eq!(h[header::CONTENT_TYPE], PROBLEM_JSON);
        let p: Problem = serde_json::from_str(&body).unwrap();
        assert_eq!(
            p,
            Problem {
                type_uri: "urn:bioglove:problem:forbidden".into(),
                title: "Not allowed".into(),
                status: 403,
                detail: "You do not have access to this page".into(),
                instance: Some("req-3".into()),
                errors: Vec::new(),
            }
        );
        let (status, h, body) = send("/api/v1/nothing-here", &[]).await;
        assert_eq!(status, StatusCode::NOT_FOUND);
        assert_eq!(h[header::CONTENT_TYPE], PROBLEM_JSON);
        let p: Problem = serde_json::from_str(&body).unwrap();
        assert_eq!(p.kind(), Some(ProblemKind::NotFound));
        assert!(
            uuid::Uuid::parse_str(p.instance.as_deref().unwrap()).is_ok(),
            "{body}"
        );
    }

    #[tokio::test]
    async fn an_api_problem_keeps_its_document_and_never_sends_its_cause() {
        let (status, _, body) = send("/api/v1/fault", &[("x-request-id", "req-4")]).await;
        assert_eq!(status, StatusCode::INTERNAL_SERVER_ERROR);
        let p: Problem = serde_json::from_str(&body).unwrap();
        assert_eq!(
            (p.detail.as_str(), p.instance.as_deref()),
            ("try again", Some("req-4"))
        );
        assert!(!body.contains("disk on fire"), "{body}");
    }

    #[tokio::test]
    async fn headers_of_the_failed_response_are_kept_and_other_answers_untouched() {
        let (status, h, body) = send("/with-cookie", &[]).await;
        assert_eq!(status, StatusCode::FORBIDDEN);
        assert_eq!(h[header::SET_COOKIE], "s=1");
        assert!(body.contains("This form has expired"));
        let (status, _, body) = send("/fine", &[]).await;
        assert_eq!((status, body.as_str()), (StatusCode::OK, "ok"));
    }
}
