//! The `auth_throttle` table: counters of guesses and account creations per subject, shared by
//! every app server on the database. Each change is one atomic statement, so attempts sent at the
//! same moment (to one server or several) can never all read a count below the limit.
//!
//! The rules that use these counters are in `web::auth::throttle`.

use super::{Db, now_ms};

use sqlx::{FromRow, Row as _};

/// What a row counts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// Failed guesses from a client network.
    Net,
    /// Failed guesses on one account from one client network.
    Pair,
    /// Guesses on one account from anywhere (they set its back-off).
    Account,
    /// Account creations from a client network.
    Register,
}

impl Kind {
    /// The stored name.
    pub fn as_str(self) -> &'static str {
        match self {
            Kind::Net => "net",
            Kind::Pair => "pair",
            Kind::Account => "account",
            Kind::Register => "register",
        }
    }
}

/// One throttled subject: the kind and its parts (empty where they do not apply).
#[derive(Clone, Debug)]
pub struct Subject {
    /// What is counted.
    pub kind: Kind,
    /// The account (username key), for `Pair` and `Account`.
    pub account: String,
    /// The client network, for `Net`, `Pair` and `Register`.
    pub net: String,
}

impl Subject {
    /// A network's failed guesses.
    pub fn net(net: &str) -> Subject {
        Subject::new(Kind::Net, "", net)
    }
    /// An account's failed guesses from one network.
    pub fn pair(account: &str, net: &str) -> Subject {
        Subject::new(Kind::Pair, account, net)
    }
    /// An account's guesses from anywhere.
    pub fn account(account: &str) -> Subject {
        Subject::new(Kind::Account, account, "")
    }
    /// A network's account creations.
    pub fn register(net: &str) -> Subject {
        Subject::new(Kind::Register, "", net)
    }
    fn new(kind: Kind, account: &str, net: &str) -> Subject {
        Subject {
            kind,
            account: super::storable(account).into_owned(),
            net: super::storable(net).into_owned(),
        }
    }
    /// The primary key: a network never contains `|`, so the account is what follows the first.
    fn key(&self) -> String {
        format!("{}|{}", self.net, self.account)
    }
}

/// Counts one more hit for `subject` unless it already has `limit` within the window of
/// `window_ms` (a window older than that starts over). Returns the new count, or `None` when the
/// limit was reached (nothing changed then).
pub async fn charge(
    db: &Db,
    subject: &Subject,
    limit: i64,
    window_ms: i64,
) -> Result<Option<i64>, sqlx::Error> {
    let now = now_ms();
    let row = sqlx::query(
        "INSERT INTO auth_throttle (kind, subject, account, net, hits, window_start, next_at, updated_at) \
         VALUES ($1, $2, $3, $4, 1, $5, NULL, $5) \
         ON CONFLICT (kind, subject) DO UPDATE SET \
           hits = CASE WHEN auth_throttle.window_start <= $6 THEN 1 ELSE auth_throttle.hits + 1 END, \
           window_start = CASE WHEN auth_throttle.window_start <= $6 THEN $5 ELSE auth_throttle.window_start END, \
           updated_at = $5 \
         WHERE auth_throttle.window_start <= $6 OR auth_throttle.hits < $7 \
         RETURNING hits",
    )
    .bind(subject.kind.as_str())
    .bind(subject.key())
    .bind(&subject.account)
    .bind(&subject.net)
    .bind(now)
    .bind(now - window_ms)
    .bind(limit)
    .fetch_optional(db.pool())
    .await?;
    row.map(|r| r.try_get::<i64, _>("hits")).transpose()
}

/// Takes back one hit (an attempt that was refused further on, or a right password).
pub async fn refund(db: &Db, subject: &Subject) -> Result<(), sqlx::Error> {
    sqlx::query(
        "UPDATE auth_throttle SET hits = hits - 1 WHERE kind = $1 AND subject = $2 AND hits > 0",
    )
    .bind(subject.kind.as_str())
    .bind(subject.key())
    .execute(db.pool())
    .await?;
    Ok(())
}

/// Milliseconds until the window of `subject` ends (at least 1000), for a `Retry-After`.
pub async fn window_left_ms(
    db: &Db,
    subject: &Subject,
    window_ms: i64,
) -> Result<i64, sqlx::Error> {
    let start: Option<(i64,)> =
        sqlx::query_as("SELECT window_start FROM auth_throttle WHERE kind = $1 AND subject = $2")
            .bind(subject.kind.as_str())
            .bind(subject.key())
            .fetch_optional(db.pool())
            .await?;
    let left = start.map_or(window_ms, |(s,)| s + window_ms - now_ms());
    Ok(left.max(1000))
}

/// What taking a pair's turn under back-off gave.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Turn {
    /// This attempt may go ahead; the pair's next turn is `delay_ms` later.
    Taken,
    /// Not yet: the pair may try again in this many milliseconds.
    Wait(i64),
}

/// Takes the turn of a pair (which must exist: [`charge`] it first) for an account under
/// back-off. A pair seen for the first time under back-off waits `delay_ms` before its first
/// turn; after each turn it waits `delay_ms` again. Waiting attempts do not move the turn.
pub async fn take_turn(db: &Db, pair: &Subject, delay_ms: i64) -> Result<Turn, sqlx::Error> {
    let now = now_ms();
    let key = pair.key();
    let taken = sqlx::query(
        "UPDATE auth_throttle SET next_at = $3 WHERE kind = $1 AND subject = $2 \
         AND next_at IS NOT NULL AND next_at <= $4",
    )
    .bind(Kind::Pair.as_str())
    .bind(&key)
    .bind(now + delay_ms)
    .bind(now)
    .execute(db.pool())
    .await?;
    if taken.rows_affected() == 1 {
        return Ok(Turn::Taken);
    }
    let first = sqlx::query(
        "UPDATE auth_throttle SET next_at = $3 WHERE kind = $1 AND subject = $2 AND next_at IS NULL",
    )
    .bind(Kind::Pair.as_str())
    .bind(&key)
    .bind(now + delay_ms)
    .execute(db.pool())
    .await?;
    if first.rows_affected() == 1 {
        return Ok(Turn::Wait(delay_ms));
    }
    let next: Option<(Option<i64>,)> =
        sqlx::query_as("SELECT next_at FROM auth_throttle WHERE kind = $1 AND subject = $2")
            .bind(Kind::Pair.as_str())
            .bind(&key)
            .fetch_optional(db.pool())
            .await?;
    let at = next.and_then(|(n,)| n).unwrap_or(now + delay_ms);
    Ok(Turn::Wait((at - now).max(1)))
}

/// Forgets `subject` (a right password clears its pair and account).
pub async fn clear(db: &Db, subject: &Subject) -> Result<(), sqlx::Error> {
    sqlx::query("DELETE FROM auth_throttle WHERE kind = $1 AND subject = $2")
        .bind(subject.kind.as_str())
        .bind(subject.key())
        .execute(db.pool())
        .await?;
    Ok(())
}

/// Forgets every guess on `account` (from every network): an administrator's clear or reset.
/// Returns the rows removed.
pub async fn clear_account(db: &Db, account: &str) -> Result<u64, sqlx::Error> {
    let r = sqlx::query("DELETE FROM auth_throttle WHERE account = $1 AND kind IN ($2, $3)")
        .bind(account)
        .bind(Kind::Pair.as_str())
        .bind(Kind::Account.as_str())
        .execute(db.pool())
        .await?;
    Ok(r.rows_affected())
}

/// Forgets the failed guesses and account creations of client network `net`.
pub async fn clear_net(db: &Db, net: &str) -> Result<u64, sqlx::Error> {
    let r = sqlx::query("DELETE FROM auth_throttle WHERE net = $1 AND kind IN ($2, $3)")
        .bind(net)
        .bind(Kind::Net.as_str())
        .bind(Kind::Register.as_str())
        .execute(db.pool())
        .await?;
    Ok(r.rows_affected())
}

/// A row as the administrators' list shows it.
#[derive(Clone, Debug, FromRow)]
pub struct Row {
    /// The stored kind name.
    pub kind: String,
    /// The account, or empty.
    pub account: String,
    /// The network, or empty.
    pub net: String,
    /// Hits in the window.
    pub hits: i64,
    /// When the window began (UTC ms).
    pub window_start: i64,
    /// A pair's next turn under back-off (UTC ms).
    pub next_at: Option<i64>,
}

/// Rows with at least `min_hits` in a window that is still open, newest first (at most `limit`).
pub async fn list_active(
    db: &Db,
    window_ms: i64,
    min_hits: i64,
    limit: i64,
) -> Result<Vec<Row>, sqlx::Error> {
    sqlx::query_as(
        "SELECT kind, account, net, hits, window_start, next_at FROM auth_throttle \
         WHERE window_start > $1 AND hits >= $2 ORDER BY updated_at DESC LIMIT $3",
    )
    .bind(now_ms() - window_ms)
    .bind(min_hits)
    .bind(limit)
    .fetch_all(db.pool())
    .await
}

/// Deletes rows untouched for `older_than_ms` (their windows and turns are long over).
pub async fn delete_stale(db: &Db, older_than_ms: i64) -> Result<u64, sqlx::Error> {
    let r = sqlx::query("DELETE FROM auth_throttle WHERE updated_at < $1")
        .bind(now_ms() - older_than_ms)
        .execute(db.pool())
        .await?;
    Ok(r.rows_affected())
}
