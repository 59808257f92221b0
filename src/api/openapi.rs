//! `GET /api/v1/openapi.json`: the OpenAPI 3.1 document, generated from the handlers'
//! `#[utoipa::path]` attributes and the wire types' schemas.

use utoipa::Modify;
use utoipa::OpenApi;
use utoipa::openapi::security::{ApiKey, ApiKeyValue, HttpAuthScheme, HttpBuilder, SecurityScheme};

/// The document's definition.
#[derive(OpenApi)]
#[openapi(
    info(
        title = "BioGlove API",
        description = "Evaluations of wrist range of motion, their raw logs, and preferences. \
            Authenticate with a bearer token from POST /api/v1/sessions, or with the signed-in \
            browser session (then state-changing requests need the page's CSRF token in \
            X-CSRF-Token). Errors are RFC 9457 problem documents (application/problem+json) \
            whose `type` names the kind of problem."
    ),
    paths(
        super::sessions::sign_in,
        super::sessions::sign_out,
        super::evaluations::create,
        super::evaluations::list,
        super::evaluations::get_one,
        super::raw_log::put,
        super::raw_log::get,
        super::preferences::get,
        super::preferences::put,
        super::preferences::reset,
        document,
    ),
    components(schemas(bioglove_wire::Problem, bioglove_wire::FieldError)),
    modifiers(&Security),
    tags(
        (name = "sessions", description = "Sign in for a bearer token; revoke it"),
        (name = "evaluations", description = "Upload, list and read evaluations and their raw logs"),
        (name = "preferences", description = "The signed-in user's targets per movement"),
        (name = "meta", description = "This document"),
    )
)]
pub struct ApiDoc;

struct Security;

impl Modify for Security {
    fn modify(&self, doc: &mut utoipa::openapi::OpenApi) {
        let components = doc.components.get_or_insert_with(Default::default);
        components.add_security_scheme(
            "bearer",
            SecurityScheme::Http(HttpBuilder::new().scheme(HttpAuthScheme::Bearer).build()),
        );
        components.add_security_scheme(
            "session",
            SecurityScheme::ApiKey(ApiKey::Cookie(ApiKeyValue::new(
                crate::web::startup::SESSION_COOKIE,
            ))),
        );
    }
}

/// The document as JSON text.
pub fn json() -> String {
    ApiDoc::openapi()
        .to_pretty_json()
        .unwrap_or_else(|e| format!("{{\"error\":\"{e}\"}}"))
}

/// This OpenAPI document.
#[utoipa::path(
    get,
    path = "/api/v1/openapi.json",
    tag = "meta",
    responses((status = 200, description = "The OpenAPI 3.1 document", content_type = "application/json"))
)]
pub async fn document() -> impl axum::response::IntoResponse {
    (
        [(axum::http::header::CONTENT_TYPE, "application/json")],
        json(),
    )
}
