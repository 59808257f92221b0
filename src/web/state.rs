//! The state every handler gets.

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
    /// Key of the signed CSRF cookie (shared by the app servers, see `web::auth::csrf`).
    pub csrf_key: Arc<String>,
}

impl AppState {
    /// State over an opened database.
    pub fn new(db: Db, settings: Settings, passwords: Passwords, csrf_key: String) -> AppState {
        AppState {
            db,
            settings: Arc::new(settings),
            passwords,
            csrf_key: Arc::new(csrf_key),
        }
    }
}
