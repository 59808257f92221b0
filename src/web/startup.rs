//! Building and running the server.

use super::config::Settings;
use super::middleware;
use super::password::Passwords;
use super::state::AppState;
use crate::db::Db;
use crate::db::sessions::DbSessionStore;
use axum::Router;
use std::net::SocketAddr;
use tokio::net::TcpListener;
use tower_sessions::cookie::SameSite;
use tower_sessions::{Expiry, SessionManagerLayer};

/// Name of the session cookie.
pub const SESSION_COOKIE: &str = "bioglove_session";

/// A bound, ready-to-run server.
pub struct Application {
    port: u16,
    listener: TcpListener,
    router: Router,
    db: Db,
}

/// The complete router with all middleware, for `state`.
pub fn router(state: AppState) -> Router {
    let store = DbSessionStore::new(state.db.clone());
    let sessions = SessionManagerLayer::new(store)
        .with_name(SESSION_COOKIE)
        .with_http_only(true)
        .with_same_site(SameSite::Lax)
        .with_secure(state.settings.secure_cookies)
        .with_always_save(true)
        .with_expiry(Expiry::OnInactivity(
            tower_sessions::cookie::time::Duration::hours(state.settings.session_idle_hours),
        ));
    // The API takes the browser's session too, but checks the user and CSRF itself and answers
    // problem documents instead of pages.
    let api = crate::api::router().layer(sessions.clone());
    // Layers run outside-in from the last one: headers, session, user, htmx errors, CSRF.
    let pages = super::routes::router()
        .layer(axum::middleware::from_fn(middleware::verify_csrf))
        .layer(axum::middleware::from_fn(middleware::htmx_errors))
        .layer(axum::middleware::from_fn_with_state(
            state.clone(),
            middleware::load_user,
        ))
        .layer(sessions);
    // Static files need no session: no database work for them.
    Router::new()
        .route("/static/{*path}", axum::routing::get(super::assets::serve))
        .nest(bioglove_wire::API_PREFIX, api)
        .route(
            &format!("{}/", bioglove_wire::API_PREFIX),
            axum::routing::any(crate::api::no_such_endpoint),
        )
        .merge(pages)
        .layer(axum::middleware::from_fn_with_state(
            state.clone(),
            middleware::security_headers,
        ))
        .with_state(state)
}

impl Application {
    /// Opens (and migrates) the database of `settings`, then binds the listener.
    pub async fn build(settings: Settings) -> anyhow::Result<Application> {
        let db = Db::connect(&settings.database_url).await?;
        Self::build_with_db(settings, db).await
    }

    /// Binds the listener for an already opened database.
    pub async fn build_with_db(settings: Settings, db: Db) -> anyhow::Result<Application> {
        let passwords = Passwords::new(settings.argon2_memory_kib)?;
        let listener = TcpListener::bind(settings.bind).await?;
        let port = listener.local_addr()?.port();
        let state = AppState::new(db.clone(), settings, passwords);
        Ok(Application {
            port,
            listener,
            router: router(state),
            db,
        })
    }

    /// The port actually bound (useful with port 0).
    pub fn port(&self) -> u16 {
        self.port
    }

    /// The database.
    pub fn db(&self) -> &Db {
        &self.db
    }

    /// Serves until Ctrl-C / SIGTERM (when `graceful`) or forever. Expired sessions are deleted
    /// every hour while the server runs.
    pub async fn run_until_stopped(self, graceful: bool) -> std::io::Result<()> {
        let store = DbSessionStore::new(self.db.clone());
        let db = self.db.clone();
        let cleanup = tokio::spawn(async move {
            let mut tick = tokio::time::interval(std::time::Duration::from_secs(3600));
            loop {
                tick.tick().await;
                if let Err(e) = store.delete_expired().await {
                    tracing::warn!(error = %e, "deleting expired sessions failed");
                }
                if let Err(e) = crate::db::tokens::delete_expired(&db).await {
                    tracing::warn!(error = %e, "deleting expired API tokens failed");
                }
            }
        });
        let app = self
            .router
            .into_make_service_with_connect_info::<SocketAddr>();
        let served = if graceful {
            axum::serve(self.listener, app)
                .with_graceful_shutdown(shutdown_signal())
                .await
        } else {
            axum::serve(self.listener, app).await
        };
        cleanup.abort();
        served
    }
}

async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        if let Ok(mut s) = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
        {
            s.recv().await;
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! { _ = ctrl_c => {}, _ = term => {} }
}
