//! `/admin/throttling`: the accounts and client addresses that sign-in throttling slows down now,
//! and clearing them (a user who waited long enough, an office behind one address).

use super::respond::actor;
use super::see_other;
use crate::db::audit::{self, Action};
use crate::db::throttle::{self, Kind};
use crate::web::auth::extractors::Admin;
use crate::web::auth::throttle::backoff_ms;
use crate::web::client_ip::ClientIp;
use crate::web::context::Ctx;
use crate::web::error::{AppError, render};
use crate::web::flash::set_flash;
use crate::web::forms::Form;
use crate::web::state::AppState;
use crate::web::views;
use askama::Template;
use axum::Router;
use axum::extract::State;
use axum::response::Response;
use axum::routing::{get, post};
use serde::Deserialize;

/// Routes of this area.
pub fn router() -> Router<AppState> {
    Router::new().route("/admin/throttling", get(page)).route(
        "/admin/throttling/clear",
        post(clear).get(|| async { see_other("/admin/throttling") }),
    )
}

/// One throttled account or address as listed.
struct Listed {
    /// "account" or "address".
    what: &'static str,
    /// The account (username key) or the network, as stored (the clear form sends it back).
    name: String,
    /// The same, with hidden characters made visible.
    shown: String,
    /// From where, for an account throttled from one network only.
    from: String,
    state: String,
    hits: i64,
    since_iso: String,
    since: String,
}

#[derive(Template)]
#[template(path = "admin/throttling.html")]
struct Page {
    ctx: Ctx,
    rows: Vec<Listed>,
    window_minutes: i64,
}

const LIMIT: i64 = 500;

async fn page(
    State(state): State<AppState>,
    ctx: Ctx,
    Admin(_): Admin,
) -> Result<Response, AppError> {
    let s = &state.settings;
    let window = s.throttle_window_s * 1000;
    let min = s
        .max_failures_per_account
        .min(s.max_failures_per_pair)
        .min(s.max_failures_per_ip)
        .min(s.max_registrations_per_ip);
    let mut rows = Vec::new();
    for r in throttle::list_active(&state.db, window, min, LIMIT).await? {
        let (what, name, from, st) = match r.kind.as_str() {
            k if k == Kind::Account.as_str() && r.hits >= s.max_failures_per_account => {
                let delay = backoff_ms(s, r.hits).unwrap_or(0) / 1000;
                (
                    "account",
                    r.account,
                    String::new(),
                    format!("back-off: each address may try once every {delay} s"),
                )
            }
            k if k == Kind::Pair.as_str() && r.hits >= s.max_failures_per_pair => (
                "account",
                r.account,
                r.net,
                "locked for this address until the window ends".to_owned(),
            ),
            k if k == Kind::Net.as_str() && r.hits >= s.max_failures_per_ip => (
                "address",
                r.net,
                String::new(),
                "no sign-in from this address until the window ends".to_owned(),
            ),
            k if k == Kind::Register.as_str() && r.hits >= s.max_registrations_per_ip => (
                "address",
                r.net,
                String::new(),
                "no account creation from this address until the window ends".to_owned(),
            ),
            _ => continue,
        };
        rows.push(Listed {
            what,
            shown: views::visible(&name),
            name,
            from: views::visible(&from),
            state: st,
            hits: r.hits,
            since_iso: views::iso_utc(r.window_start),
            since: views::display_utc(r.window_start),
        });
    }
    Ok(render(&Page {
        ctx,
        rows,
        window_minutes: (s.throttle_window_s + 59) / 60,
    }))
}

/// Form of the clear button.
#[derive(Debug, Default, Deserialize)]
#[serde(default)]
pub struct ClearForm {
    what: String,
    name: String,
}

async fn clear(
    State(state): State<AppState>,
    ctx: Ctx,
    Admin(me): Admin,
    ClientIp(ip): ClientIp,
    Form(f): Form<ClearForm>,
) -> Result<Response, AppError> {
    let name = f.name.trim();
    if name.is_empty() || name.chars().count() > 200 {
        return Err(AppError::BadRequest("Choose an entry of the list.".into()));
    }
    let (removed, target, msg) = match f.what.as_str() {
        "account" => (
            throttle::clear_account(&state.db, name).await?,
            name.to_owned(),
            format!("Account {name} may sign in again from every address."),
        ),
        "address" => (
            throttle::clear_net(&state.db, name).await?,
            name.to_owned(),
            format!("Address {name} may sign in and create accounts again."),
        ),
        _ => return Err(AppError::BadRequest("Choose an entry of the list.".into())),
    };
    audit::record(
        &state.db,
        &actor(&me, ip),
        Action::ThrottleCleared,
        &target,
        &format!("{}, {removed} counter(s) cleared", f.what),
    )
    .await?;
    set_flash(&ctx.session, "ok", msg).await?;
    Ok(see_other("/admin/throttling"))
}
