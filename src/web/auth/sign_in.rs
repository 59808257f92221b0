//! Checking a username and password: the one path of the sign-in page and the API's token
//! sign-in, through throttling ([`super::throttle`]), the password check and the audit trail.
//! The callers only turn the [`Outcome`] into their answers (a page, or a problem document with
//! the thesis app's distinct cases) and start their session or token.

use super::throttle::{self, Refused};
use crate::db::audit::{self, Action, Actor};
use crate::db::now_ms;
use crate::db::users::{self, User};
use crate::web::state::AppState;

/// Where the attempt came from (written in the audit entries).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Via {
    /// The sign-in page.
    Page,
    /// `POST /api/v1/sessions`.
    Api,
}

impl Via {
    fn detail(self, more: &str) -> String {
        match (self, more.is_empty()) {
            (Via::Page, _) => more.to_owned(),
            (Via::Api, true) => "API".to_owned(),
            (Via::Api, false) => format!("API, {more}"),
        }
    }
}

/// How an attempt ended. Everything but [`Outcome::SignedIn`] is already in the audit trail.
#[derive(Debug)]
pub enum Outcome {
    /// Too many attempts: refused without checking the password.
    Throttled(Refused),
    /// No account has this username.
    UnknownUser,
    /// The password is not the account's.
    WrongPassword,
    /// The right password for a disabled (or not yet activated) account.
    Inactive,
    /// A one-time password from a reset that is too old.
    OneTimePasswordExpired,
    /// The right password for an active account: record the sign-in once it has its session or
    /// token (see [`record_sign_in`]).
    SignedIn(User),
}

/// Longest username and password that can belong to an account: longer ones are refused at once
/// (no account has them) without hashing megabytes.
const MAX_USERNAME_CHARS: usize = 100;
const MAX_PASSWORD_CHARS: usize = 1024;

/// Checks `password` for the account `typed` (as typed, trimmed) from `ip`.
pub async fn check(
    state: &AppState,
    typed: &str,
    password: &str,
    ip: &str,
    via: Via,
) -> Result<Outcome, sqlx::Error> {
    if typed.chars().count() > MAX_USERNAME_CHARS {
        return Ok(Outcome::UnknownUser);
    }
    if password.chars().count() > MAX_PASSWORD_CHARS {
        return Ok(Outcome::WrongPassword);
    }
    let db = &state.db;
    let key = users::username_key(typed);
    let anon = Actor {
        user_id: None,
        name: typed.to_owned(),
        ip: ip.to_owned(),
    };
    let attempt = match throttle::begin(db, &state.settings, &key, ip).await? {
        Ok(a) => a,
        Err(refused) => {
            audit::record(db, &anon, Action::SignInThrottled, &key, &via.detail("")).await?;
            return Ok(Outcome::Throttled(refused));
        }
    };
    let user = users::find_by_username(db, typed).await?;
    let ok = state
        .passwords
        .verify_sign_in(password, user.as_ref().map(|u| u.password_hash.as_str()))
        .await;
    let user = match user {
        Some(u) if ok => u,
        other => {
            attempt.failed();
            audit::record(db, &anon, Action::SignInFailed, &key, &via.detail("")).await?;
            return Ok(if other.is_some() {
                Outcome::WrongPassword
            } else {
                Outcome::UnknownUser
            });
        }
    };
    let actor = Actor {
        user_id: Some(user.id),
        name: user.username.clone(),
        ip: ip.to_owned(),
    };
    if !user.is_active {
        // The password was right: no guess to count.
        attempt.succeeded(db).await?;
        audit::record(db, &actor, Action::SignInInactive, &key, &via.detail("")).await?;
        return Ok(Outcome::Inactive);
    }
    if user.one_time_password_expired(state.settings.one_time_password_hours, now_ms()) {
        attempt.failed();
        let detail = via.detail("one-time password expired");
        audit::record(db, &actor, Action::SignInFailed, &key, &detail).await?;
        return Ok(Outcome::OneTimePasswordExpired);
    }
    attempt.succeeded(db).await?;
    Ok(Outcome::SignedIn(user))
}

/// Records the sign-in of `user` from `ip` (`detail`: how, e.g. "API token").
pub async fn record_sign_in(
    state: &AppState,
    user: &User,
    ip: &str,
    detail: &str,
) -> Result<(), sqlx::Error> {
    let actor = Actor {
        user_id: Some(user.id),
        name: user.username.clone(),
        ip: ip.to_owned(),
    };
    let key = users::username_key(&user.username);
    audit::record(&state.db, &actor, Action::SignIn, &key, detail).await
}
