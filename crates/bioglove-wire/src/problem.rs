//! Errors as RFC 9457 problem documents (`application/problem+json`).
//!
//! Each kind of problem has a stable `type` URI, so a client branches on the type, never on the
//! wording of `detail` (which is for people).

use serde::{Deserialize, Serialize};

/// The media type of a problem document.
pub const PROBLEM_JSON: &str = "application/problem+json";

/// The kinds of problem the API answers with, each with its status and title.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ProblemKind {
    /// The body or a parameter is not what the API takes (syntax, types, unknown fields).
    BadRequest,
    /// The body parses but a field is out of its range or rules (see `errors`).
    Validation,
    /// No valid token or session.
    Unauthenticated,
    /// Sign-in: no such user (SPEC §6: "Username does not exist").
    UnknownUser,
    /// Sign-in: wrong password ("Password is incorrect").
    WrongPassword,
    /// Sign-in: the account is disabled or not yet activated ("Account is disabled").
    AccountDisabled,
    /// A signed-in request without a valid CSRF token.
    CsrfFailed,
    /// Not allowed for this account.
    Forbidden,
    /// No such resource, or not visible to this account.
    NotFound,
    /// The same `uuid` was uploaded before with different content.
    Conflict,
    /// The body is larger than the API takes.
    PayloadTooLarge,
    /// A body in a format or encoding the API does not take.
    UnsupportedMediaType,
    /// The `Content-Digest` does not match the bytes received.
    DigestMismatch,
    /// Too many attempts: wait and try again.
    TooManyRequests,
    /// A fault on the server; the request id identifies it in the server's log.
    Internal,
}

impl ProblemKind {
    /// Every kind.
    pub const ALL: [ProblemKind; 15] = [
        ProblemKind::BadRequest,
        ProblemKind::Validation,
        ProblemKind::Unauthenticated,
        ProblemKind::UnknownUser,
        ProblemKind::WrongPassword,
        ProblemKind::AccountDisabled,
        ProblemKind::CsrfFailed,
        ProblemKind::Forbidden,
        ProblemKind::NotFound,
        ProblemKind::Conflict,
        ProblemKind::PayloadTooLarge,
        ProblemKind::UnsupportedMediaType,
        ProblemKind::DigestMismatch,
        ProblemKind::TooManyRequests,
        ProblemKind::Internal,
    ];

    /// The last part of the `type` URI.
    pub const fn slug(self) -> &'static str {
        match self {
            ProblemKind::BadRequest => "bad-request",
            ProblemKind::Validation => "validation",
            ProblemKind::Unauthenticated => "unauthenticated",
            ProblemKind::UnknownUser => "unknown-user",
            ProblemKind::WrongPassword => "wrong-password",
            ProblemKind::AccountDisabled => "account-disabled",
            ProblemKind::CsrfFailed => "csrf-failed",
            ProblemKind::Forbidden => "forbidden",
            ProblemKind::NotFound => "not-found",
            ProblemKind::Conflict => "conflict",
            ProblemKind::PayloadTooLarge => "payload-too-large",
            ProblemKind::UnsupportedMediaType => "unsupported-media-type",
            ProblemKind::DigestMismatch => "digest-mismatch",
            ProblemKind::TooManyRequests => "too-many-requests",
            ProblemKind::Internal => "internal",
        }
    }

    /// The HTTP status.
    pub const fn status(self) -> u16 {
        match self {
            ProblemKind::BadRequest | ProblemKind::DigestMismatch => 400,
            ProblemKind::Unauthenticated
            | ProblemKind::UnknownUser
            | ProblemKind::WrongPassword => 401,
            ProblemKind::AccountDisabled | ProblemKind::CsrfFailed | ProblemKind::Forbidden => 403,
            ProblemKind::NotFound => 404,
            ProblemKind::Conflict => 409,
            ProblemKind::PayloadTooLarge => 413,
            ProblemKind::UnsupportedMediaType => 415,
            ProblemKind::Validation => 422,
            ProblemKind::TooManyRequests => 429,
            ProblemKind::Internal => 500,
        }
    }

    /// A short, fixed summary; for the sign-in cases the thesis app's own messages (SPEC §6).
    pub const fn title(self) -> &'static str {
        match self {
            ProblemKind::BadRequest => "The request is not valid",
            ProblemKind::Validation => "A field is not valid",
            ProblemKind::Unauthenticated => "Sign in",
            ProblemKind::UnknownUser => "Username does not exist",
            ProblemKind::WrongPassword => "Password is incorrect",
            ProblemKind::AccountDisabled => "Account is disabled",
            ProblemKind::CsrfFailed => "The form has expired",
            ProblemKind::Forbidden => "Not allowed",
            ProblemKind::NotFound => "Not found",
            ProblemKind::Conflict => "Conflicts with what is stored",
            ProblemKind::PayloadTooLarge => "Too large",
            ProblemKind::UnsupportedMediaType => "Format not accepted",
            ProblemKind::DigestMismatch => "Content-Digest does not match",
            ProblemKind::TooManyRequests => "Too many attempts",
            ProblemKind::Internal => "Something went wrong on the server",
        }
    }

    /// The `type` URI.
    pub fn type_uri(self) -> String {
        format!("urn:bioglove:problem:{}", self.slug())
    }

    /// The kind of a `type` URI, if it is one of ours.
    pub fn from_type_uri(uri: &str) -> Option<ProblemKind> {
        let slug = uri.strip_prefix("urn:bioglove:problem:")?;
        ProblemKind::ALL.into_iter().find(|k| k.slug() == slug)
    }
}

/// One field that failed validation.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct FieldError {
    /// The field's JSON name (dotted for nested fields).
    pub field: String,
    /// What is wrong, for people.
    pub message: String,
}

impl FieldError {
    /// A field error.
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        FieldError {
            field: field.into(),
            message: message.into(),
        }
    }
}

/// An RFC 9457 problem document.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Problem {
    /// URI of the problem's kind ([`ProblemKind::type_uri`]).
    #[serde(rename = "type")]
    pub type_uri: String,
    /// Short summary of the kind.
    pub title: String,
    /// HTTP status.
    pub status: u16,
    /// What went wrong with this request, for people.
    pub detail: String,
    /// The request id (also in the `x-request-id` header and the server's log).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub instance: Option<String>,
    /// The fields that failed validation, for [`ProblemKind::Validation`].
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub errors: Vec<FieldError>,
}

impl Problem {
    /// A problem of `kind` with this detail.
    pub fn new(kind: ProblemKind, detail: impl Into<String>) -> Self {
        Problem {
            type_uri: kind.type_uri(),
            title: kind.title().to_owned(),
            status: kind.status(),
            detail: detail.into(),
            instance: None,
            errors: Vec::new(),
        }
    }

    /// A validation problem listing the fields.
    pub fn validation(errors: Vec<FieldError>) -> Self {
        let detail = errors
            .iter()
            .map(|e| format!("{}: {}", e.field, e.message))
            .collect::<Vec<_>>()
            .join("; ");
        Problem {
            errors,
            ..Problem::new(ProblemKind::Validation, detail)
        }
    }

    /// The kind, if the type is one of ours.
    pub fn kind(&self) -> Option<ProblemKind> {
        ProblemKind::from_type_uri(&self.type_uri)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn type_uris_round_trip_and_are_distinct() {
        let mut seen = std::collections::HashSet::new();
        for k in ProblemKind::ALL {
            assert_eq!(ProblemKind::from_type_uri(&k.type_uri()), Some(k));
            assert!(seen.insert(k.slug()), "{} twice", k.slug());
            assert!((400..600).contains(&k.status()));
        }
        assert_eq!(ProblemKind::from_type_uri("about:blank"), None);
    }

    #[test]
    fn sign_in_problems_carry_the_spec_messages() {
        assert_eq!(ProblemKind::UnknownUser.title(), "Username does not exist");
        assert_eq!(ProblemKind::WrongPassword.title(), "Password is incorrect");
        assert_eq!(ProblemKind::AccountDisabled.title(), "Account is disabled");
    }

    #[test]
    fn validation_problem_lists_fields_in_detail_and_errors() {
        let p = Problem::validation(vec![
            FieldError::new("max_flexion", "must be 0-180"),
            FieldError::new("limb", "unknown"),
        ]);
        assert_eq!(p.status, 422);
        assert_eq!(p.detail, "max_flexion: must be 0-180; limb: unknown");
        let json = serde_json::to_value(&p).unwrap();
        assert_eq!(json["type"], "urn:bioglove:problem:validation");
        assert_eq!(json["errors"][1]["field"], "limb");
        assert!(json.get("instance").is_none());
    }
}
