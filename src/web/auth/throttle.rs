//! Throttling of password guesses (sign-in on the page and the API, the current password of a
//! password change) and of account creation.
//!
//! Failed guesses slow the guesser without locking the owner out:
//! - an account from one client network gets [`Settings::max_failures_per_pair`] wrong passwords
//!   per window, then that network waits for the window to end;
//! - a client network gets [`Settings::max_failures_per_ip`] wrong passwords (any accounts);
//! - an account guessed [`Settings::max_failures_per_account`] times (from anywhere) is under
//!   back-off: every network, the owner's new one too, gets one turn per delay (1 s doubling per
//!   guess, at most [`Settings::account_backoff_max_s`]) and a network seen for the first time
//!   waits one delay first. A stranger's guesses thus never keep the owner out for longer than
//!   the longest delay, and guesses spread over many addresses come one per delay per address.
//!
//! Every attempt is counted *before* its password is checked, in the database (`db::throttle`,
//! one atomic statement per counter), so a burst of simultaneous attempts, to one server or
//! several on the same database, gets no more guesses than the limits; a right password then
//! takes its count back.

use crate::config::Settings;
use crate::db::Db;
use crate::db::audit::network_of;
use crate::db::throttle::{self, Subject, Turn};

/// An attempt refused before its password was checked.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Refused {
    /// Seconds until the same attempt can go ahead.
    pub retry_after_s: i64,
}

impl Refused {
    /// What a throttled user is told; `what` names the refused attempts ("failed sign-in
    /// attempts").
    pub fn message(&self, what: &str) -> String {
        let s = self.retry_after_s;
        let wait = if s < 120 {
            format!("{s} seconds")
        } else {
            format!("{} minutes", (s + 59) / 60)
        };
        format!("Too many {what}. Wait {wait} and try again, or ask your administrator.")
    }
}

/// An attempt that may check its password; report how it went with [`Attempt::succeeded`] or
/// [`Attempt::failed`].
#[derive(Debug)]
#[must_use = "report the outcome of the attempt"]
pub struct Attempt {
    net: Subject,
    pair: Subject,
    account: Subject,
}

fn window_ms(s: &Settings) -> i64 {
    s.throttle_window_s * 1000
}

/// The back-off delay of an account guessed `guesses` times (ms): none below the limit, then
/// one second doubling per guess up to the longest delay.
pub fn backoff_ms(s: &Settings, guesses: i64) -> Option<i64> {
    let over = guesses - s.max_failures_per_account;
    (over >= 0).then(|| {
        let doubled = 1000_i64.saturating_mul(1 << over.min(30));
        doubled.min(s.account_backoff_max_s * 1000)
    })
}

/// Counts a guess on `account` (its [`crate::db::users::username_key`]) from `ip`, or refuses
/// it when a limit is reached.
pub async fn begin(
    db: &Db,
    s: &Settings,
    account: &str,
    ip: &str,
) -> Result<Result<Attempt, Refused>, sqlx::Error> {
    let net = network_of(ip);
    let window = window_ms(s);
    let a = Attempt {
        net: Subject::net(&net),
        pair: Subject::pair(account, &net),
        account: Subject::account(account),
    };
    let refused = |ms: i64| Refused {
        retry_after_s: (ms + 999) / 1000,
    };
    if throttle::charge(db, &a.net, s.max_failures_per_ip, window)
        .await?
        .is_none()
    {
        let left = throttle::window_left_ms(db, &a.net, window).await?;
        return Ok(Err(refused(left)));
    }
    if throttle::charge(db, &a.pair, s.max_failures_per_pair, window)
        .await?
        .is_none()
    {
        throttle::refund(db, &a.net).await?;
        let left = throttle::window_left_ms(db, &a.pair, window).await?;
        return Ok(Err(refused(left)));
    }
    let guesses = throttle::charge(db, &a.account, i64::MAX, window)
        .await?
        .unwrap_or(i64::MAX);
    // The count includes this attempt: back-off starts after the free guesses.
    if let Some(delay) = backoff_ms(s, guesses - 1)
        && let Turn::Wait(ms) = throttle::take_turn(db, &a.pair, delay).await?
    {
        for c in [&a.net, &a.pair, &a.account] {
            throttle::refund(db, c).await?;
        }
        return Ok(Err(refused(ms)));
    }
    Ok(Ok(a))
}

impl Attempt {
    /// The password was right: the guess is taken back and the account's back-off and this
    /// pair's count end.
    pub async fn succeeded(self, db: &Db) -> Result<(), sqlx::Error> {
        throttle::refund(db, &self.net).await?;
        throttle::clear(db, &self.pair).await?;
        throttle::clear(db, &self.account).await
    }

    /// The password was wrong: the guess stays counted.
    pub fn failed(self) {}
}

/// Counts an account creation from `ip`, or refuses it when the network made too many.
pub async fn begin_registration(
    db: &Db,
    s: &Settings,
    ip: &str,
) -> Result<Result<(), Refused>, sqlx::Error> {
    let subject = Subject::register(&network_of(ip));
    let window = window_ms(s);
    if throttle::charge(db, &subject, s.max_registrations_per_ip, window)
        .await?
        .is_some()
    {
        return Ok(Ok(()));
    }
    let left = throttle::window_left_ms(db, &subject, window).await?;
    Ok(Err(Refused {
        retry_after_s: (left + 999) / 1000,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backoff_starts_after_the_free_guesses_doubles_and_is_bounded() {
        let mut s = Settings::new("127.0.0.1:0".parse().unwrap(), "sqlite://x");
        s.max_failures_per_account = 5;
        s.account_backoff_max_s = 60;
        assert_eq!(backoff_ms(&s, 4), None);
        assert_eq!(backoff_ms(&s, 5), Some(1000));
        assert_eq!(backoff_ms(&s, 6), Some(2000));
        assert_eq!(backoff_ms(&s, 10), Some(32_000));
        assert_eq!(backoff_ms(&s, 11), Some(60_000));
        assert_eq!(backoff_ms(&s, i64::MAX), Some(60_000));
    }

    #[test]
    fn the_message_says_how_long_to_wait() {
        let r = Refused { retry_after_s: 45 };
        assert!(
            r.message("failed sign-in attempts")
                .contains("Wait 45 seconds")
        );
        let r = Refused { retry_after_s: 800 };
        assert!(r.message("x").contains("Wait 14 minutes"));
    }
}
