//! Sign-in throttling: the limits, and the locks that serialise the attempts of one account and
//! of one client address.
//!
//! Throttling counts earlier failures in the audit trail, then verifies the password, then records
//! the outcome. Without a lock, attempts sent at the same moment all read the count before any of
//! them is recorded, and each gets its guess: a burst of a hundred requests got a hundred guesses.
//! Holding the account's and the address's lock from the count to the record closes that window
//! (within one server process; the audit trail is shared, so several servers still count each
//! other's recorded failures).

use crate::config::Settings;
use crate::db::{Db, audit};
use std::hash::{BuildHasher, RandomState};
use tokio::sync::{Mutex, MutexGuard};

/// True when the account (its [`crate::db::users::username_key`]) or the client address has
/// used up its wrong passwords for the window. Call it holding [`SignInLocks::lock`].
pub async fn is_throttled(
    db: &Db,
    s: &Settings,
    account: &str,
    ip: &str,
) -> Result<bool, sqlx::Error> {
    let since = audit::window_start(s.throttle_window_s * 1000);
    Ok(
        audit::recent_failures_for_account(db, account, since).await? >= s.max_failures_per_account
            || audit::recent_failures_for_ip(db, ip, since).await? >= s.max_failures_per_ip,
    )
}

/// What a throttled user is told; `what` names the refused attempts ("failed sign-in attempts").
pub fn message(s: &Settings, what: &str) -> String {
    let minutes = (s.throttle_window_s + 59) / 60;
    format!("Too many {what}. Wait {minutes} minutes and try again, or ask your administrator.")
}

/// Number of lock stripes. Unrelated keys sharing a stripe only wait for each other's argon2
/// check; sign-ins are rare enough for that not to matter.
const STRIPES: usize = 64;

/// A fixed set of locks that keys are spread over (bounded memory whatever keys arrive).
#[derive(Debug)]
pub struct SignInLocks {
    stripes: Vec<Mutex<()>>,
    hasher: RandomState,
}

impl Default for SignInLocks {
    fn default() -> Self {
        SignInLocks {
            stripes: (0..STRIPES).map(|_| Mutex::new(())).collect(),
            hasher: RandomState::new(),
        }
    }
}

/// Held while one attempt is checked and recorded.
#[derive(Debug)]
pub struct AttemptGuard<'a> {
    _first: MutexGuard<'a, ()>,
    _second: Option<MutexGuard<'a, ()>>,
}

impl SignInLocks {
    fn stripe(&self, kind: &str, key: &str) -> usize {
        (self.hasher.hash_one((kind, key)) % STRIPES as u64) as usize
    }

    /// Waits for the locks of `account` and `ip`, always in stripe order so that two attempts
    /// can never wait for each other.
    pub async fn lock(&self, account: &str, ip: &str) -> AttemptGuard<'_> {
        let a = self.stripe("account", account);
        let b = self.stripe("ip", ip);
        let (lo, hi) = (a.min(b), a.max(b));
        let first = self.stripes[lo].lock().await;
        let second = if hi != lo {
            Some(self.stripes[hi].lock().await)
        } else {
            None
        };
        AttemptGuard {
            _first: first,
            _second: second,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;
    use std::time::Duration;

    #[tokio::test]
    async fn the_same_account_waits_and_crossed_keys_do_not_deadlock() {
        let locks = Arc::new(SignInLocks::default());
        let held = locks.lock("anna", "10.0.0.1").await;
        let l2 = locks.clone();
        let same = tokio::spawn(async move {
            let _g = l2.lock("anna", "10.0.0.2").await;
        });
        tokio::time::sleep(Duration::from_millis(50)).await;
        assert!(
            !same.is_finished(),
            "a second attempt on the account got through"
        );
        drop(held);
        tokio::time::timeout(Duration::from_secs(5), same)
            .await
            .expect("released")
            .unwrap();
        // Many attempts with crossed account/address pairs all finish.
        let mut tasks = Vec::new();
        for i in 0..200 {
            let l = locks.clone();
            tasks.push(tokio::spawn(async move {
                let (acc, ip) = if i % 2 == 0 {
                    (format!("u{}", i % 7), format!("ip{}", i % 5))
                } else {
                    (format!("u{}", i % 5), format!("ip{}", i % 7))
                };
                let _g = l.lock(&acc, &ip).await;
                tokio::task::yield_now().await;
            }));
        }
        for t in tasks {
            tokio::time::timeout(Duration::from_secs(5), t)
                .await
                .expect("no deadlock")
                .unwrap();
        }
    }
}
