//! Validation of form input. Form DTOs take every field as text (so that a wrong type becomes a
//! clear message, not a bare 422), and these functions turn them into checked values.

use super::error::AppError;
use axum::extract::{FromRequest, FromRequestParts, Request};
use axum::http::request::Parts;
use serde::de::DeserializeOwned;

/// Message for a form or query string that cannot be read at all (a field sent twice, a body that
/// is not a form). Browsers using the pages never send such requests.
const UNREADABLE: &str = "The request could not be read: every field must be sent once, as form text. Reload the page and try again.";

/// Extractor like `axum::Form`, but a body it cannot read is the application's 400 page (or a
/// message in the page for htmx), not axum's plain-text rejection.
#[derive(Debug)]
pub struct Form<T>(pub T);

impl<T: DeserializeOwned, S: Send + Sync> FromRequest<S> for Form<T> {
    type Rejection = AppError;
    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        match axum::Form::<T>::from_request(req, state).await {
            Ok(axum::Form(v)) => Ok(Form(v)),
            // Logged (once) by the error layer, like every error.
            Err(_) => Err(AppError::BadRequest(UNREADABLE.into())),
        }
    }
}

/// Extractor like `axum::extract::Query`, with the same answer as [`Form`] for an unreadable
/// query string.
#[derive(Debug)]
pub struct Query<T>(pub T);

impl<T: DeserializeOwned, S: Send + Sync> FromRequestParts<S> for Query<T> {
    type Rejection = AppError;
    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, Self::Rejection> {
        match axum::extract::Query::<T>::from_request_parts(parts, state).await {
            Ok(axum::extract::Query(v)) => Ok(Query(v)),
            Err(_) => Err(AppError::BadRequest(UNREADABLE.into())),
        }
    }
}

/// Longest accepted value of a free-text field, in characters.
pub const MAX_NAME_CHARS: usize = 100;
/// Password length bounds, in characters.
pub use crate::password::policy::LENGTH as PASSWORD_CHARS;

/// Controls, format characters (bidi overrides and isolates, zero-width characters), line and
/// paragraph separators and the default-ignorable code points: a name with them can show in the
/// users table as a different name (the whole class, see `bioglove_wire::text`).
fn has_control(s: &str) -> bool {
    bioglove_wire::text::first_hidden(s).is_some()
}

/// A username: 3 to 40 characters, letters, digits, `.`, `_`, `-`.
pub fn username(raw: &str) -> Result<String, String> {
    let s = raw.trim();
    if s.is_empty() {
        return Err("Enter a username.".into());
    }
    if !(3..=40).contains(&s.chars().count()) {
        return Err("The username must have 3 to 40 characters.".into());
    }
    if !s
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-'))
    {
        return Err(
            "The username may contain only letters, digits, dots, dashes and underscores.".into(),
        );
    }
    Ok(s.to_owned())
}

/// A person's name or an institution name: required, at most [`MAX_NAME_CHARS`], no control
/// characters.
pub fn name(raw: &str, field: &str) -> Result<String, String> {
    let s = raw.trim();
    if s.is_empty() {
        return Err(format!("Enter the {field}."));
    }
    if s.chars().count() > MAX_NAME_CHARS {
        return Err(format!(
            "The {field} may have at most {MAX_NAME_CHARS} characters."
        ));
    }
    if has_control(s) {
        return Err(format!(
            "The {field} contains characters that are not allowed."
        ));
    }
    Ok(s.to_owned())
}

/// A new password for `owner` (see [`crate::password::policy`]) and its confirmation.
pub fn new_password(
    password: &str,
    confirm: &str,
    owner: crate::password::policy::Owner<'_>,
) -> Result<(), String> {
    crate::password::policy::check(password, owner)?;
    if password != confirm {
        return Err("The passwords do not match.".into());
    }
    Ok(())
}

/// Largest page number accepted; anything else (garbage, zero, negative, huge) is page 1.
pub const MAX_PAGE: i64 = 1_000_000;

/// A page number of a paged table given as text.
pub fn page_number(raw: &str) -> i64 {
    raw.trim()
        .parse::<i64>()
        .ok()
        .filter(|p| (1..=MAX_PAGE).contains(p))
        .unwrap_or(1)
}

/// A positive database id given as text.
pub fn id(raw: &str) -> Option<i64> {
    raw.trim().parse::<i64>().ok().filter(|v| *v > 0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn usernames_are_checked() {
        assert_eq!(username(" anna.silva ").unwrap(), "anna.silva");
        assert!(username("").is_err());
        assert!(username("ab").is_err());
        assert!(username(&"a".repeat(41)).is_err());
        assert!(username("<script>").is_err());
        assert!(username("x' OR 1=1 --").is_err());
    }

    #[test]
    fn names_and_passwords_are_checked() {
        assert_eq!(name("  Ana  ", "first name").unwrap(), "Ana");
        assert!(name(" ", "first name").unwrap_err().contains("first name"));
        assert!(name(&"é".repeat(101), "last name").is_err());
        assert!(name("a\u{0}b", "last name").is_err());
        assert!(name("Ana\u{202E}avlis", "last name").is_err());
        assert!(name("Ana\u{200B}", "last name").is_err());
        for hidden in ['\u{AD}', '\u{34F}', '\u{2028}', '\u{FFF9}', '\u{E0041}'] {
            assert!(
                name(&format!("Ana{hidden}Costa"), "last name").is_err(),
                "U+{:04X}",
                u32::from(hidden)
            );
        }
        assert_eq!(name("São João", "last name").unwrap(), "São João");
        let o = crate::password::policy::Owner::default();
        assert!(new_password("short", "short", o).is_err());
        assert!(new_password("long enough pw", "long enough px", o).is_err());
        assert!(new_password("long enough pw", "long enough pw", o).is_ok());
        assert_eq!(id("12"), Some(12));
        assert_eq!(id("-1"), None);
        assert_eq!(id("1; DROP TABLE users"), None);
        assert_eq!(page_number(" 3 "), 3);
        for bad in [
            "",
            "0",
            "-2",
            "abc",
            "1e3",
            "99999999999999999999",
            "1000001",
        ] {
            assert_eq!(page_number(bad), 1, "{bad}");
        }
    }
}
