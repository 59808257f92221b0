//! Building and running the server, and `bioglove serve`.

use super::auth::{csrf, session};
use super::state::AppState;
use super::{error, security_headers};
use crate::config::{DEFAULT_LOG_FILTER, LOG_ENV, Settings};
use crate::db::sessions::DbSessionStore;
use crate::db::{Db, users};
use crate::password::Passwords;
use axum::Router;
use axum::http::Request;
use tokio::net::TcpListener;
use tower_http::request_id::{MakeRequestUuid, PropagateRequestIdLayer, SetRequestIdLayer};
use tower_http::trace::TraceLayer;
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
    edge: super::server::Edge,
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
    // Layers run outside-in from the last one: session, user, CSRF.
    let pages = super::routes::router()
        .layer(axum::middleware::from_fn_with_state(
            state.clone(),
            csrf::verify_csrf,
        ))
        .layer(axum::middleware::from_fn_with_state(
            state.clone(),
            session::load_user,
        ))
        .layer(sessions);
    // Static files need no session: no database work for them. Outermost: a request id (the
    // client's or a new UUID) on the request, on every log line of its span and on the response;
    // then the headers; then the rendering of errors, which needs the id.
    Router::new()
        .route("/static/{*path}", axum::routing::get(super::assets::serve))
        .route("/pkg/{file}", axum::routing::get(super::assets::serve_pkg))
        .nest(bioglove_wire::API_PREFIX, api)
        .route(
            &format!("{}/", bioglove_wire::API_PREFIX),
            axum::routing::any(crate::api::no_such_endpoint),
        )
        .merge(pages)
        .layer(axum::middleware::from_fn_with_state(
            state.settings.request_timeout,
            super::server::request_timeout,
        ))
        .layer(axum::middleware::from_fn(error::render_errors))
        .layer(axum::middleware::from_fn_with_state(
            state.clone(),
            security_headers::security_headers,
        ))
        .layer(PropagateRequestIdLayer::x_request_id())
        .layer(
            TraceLayer::new_for_http()
                .make_span_with(request_span)
                // Errors are logged once, with their cause, by `error::render_errors`.
                .on_failure(()),
        )
        .layer(SetRequestIdLayer::x_request_id(MakeRequestUuid))
        .with_state(state)
}

/// The span of one request: method, path (not the query string, which can hold patient ids) and
/// request id.
fn request_span<B>(req: &Request<B>) -> tracing::Span {
    let id = req
        .headers()
        .get("x-request-id")
        .and_then(|v| v.to_str().ok())
        .unwrap_or("-");
    tracing::info_span!("request", method = %req.method(), path = %req.uri().path(), request_id = %id)
}

/// Logs to standard output with the filter in [`LOG_ENV`] (default [`DEFAULT_LOG_FILTER`]).
fn init_tracing() {
    let filter = tracing_subscriber::EnvFilter::try_from_env(LOG_ENV)
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(DEFAULT_LOG_FILTER));
    let _ = tracing_subscriber::fmt().with_env_filter(filter).try_init();
}

/// `bioglove serve`: opens the database (seeding the demo when asked), says how to create the
/// first administrator when there is none, and serves until stopped.
pub async fn serve(settings: Settings, demo: bool) -> anyhow::Result<()> {
    init_tracing();
    let db = Db::connect(&settings.database_url).await?;
    if demo {
        crate::demo::seed(&db).await?;
    }
    if !users::has_active_admin(&db).await? {
        eprintln!(
            "No administrator exists yet. Create the first one with:\n  \
             bioglove institution create \"My Hospital\"\n  \
             bioglove user create --username admin --admin --institution \"My Hospital\"   (asks for the password)\n\
             or start once with --demo for a populated demo."
        );
    }
    let ip = settings.bind.ip();
    let app = Application::build_with_db(settings, db).await?;
    eprintln!("BioGlove listening on http://{ip}:{}", app.port());
    app.run_until_stopped(true).await?;
    Ok(())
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
        let edge = super::server::Edge {
            header_read_timeout: settings.header_read_timeout,
            idle_timeout: settings.idle_timeout,
            max_connections: settings.max_connections,
            secure_cookies: settings.secure_cookies,
        };
        let csrf_key = crate::db::secrets::get_or_create(&db, csrf::KEY_NAME).await?;
        let state = AppState::new(db.clone(), settings, passwords, csrf_key);
        Ok(Application {
            port,
            listener,
            router: router(state),
            db,
            edge,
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
                // A day is far past every throttling window and back-off delay.
                if let Err(e) = crate::db::throttle::delete_stale(&db, 86_400_000).await {
                    tracing::warn!(error = %e, "deleting old throttling counts failed");
                }
            }
        });
        let edge = self.edge;
        let served = if graceful {
            super::server::serve(self.listener, self.router, edge, shutdown_signal()).await
        } else {
            super::server::serve(self.listener, self.router, edge, std::future::pending()).await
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
