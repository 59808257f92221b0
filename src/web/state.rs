//! The state every handler gets.

use super::auth::throttle::SignInLocks;
use crate::config::Settings;
use crate::db::Db;
use crate::password::Passwords;
use std::sync::Arc;

/// Shared application state.
#[derive(Clone, Debug)]
pub struct AppState {
    /// Database.
    pub db: Db,
    /// Settings.
    pub settings: Arc<Settings>,
    /// Password hashing.
    pub passwords: Passwords,
    /// One sign-in attempt at a time per account and per client address.
    pub sign_in_locks: Arc<SignInLocks>,
}

impl AppState {
    /// State over an opened database.
    pub fn new(db: Db, settings: Settings, passwords: Passwords) -> AppState {
        AppState {
            db,
            settings: Arc::new(settings),
            passwords,
            sign_in_locks: Arc::new(SignInLocks::default()),
        }
    }
}
