//! Configuration: every default in one place, used by the command line (flags and `BIOGLOVE_…`
//! environment variables) and by [`Settings`].

use std::net::SocketAddr;
use std::ops::RangeInclusive;
use std::time::Duration;

/// Default address of `serve`.
pub const DEFAULT_BIND: &str = "127.0.0.1:8080";
/// Default database: a SQLite file in the working directory.
pub const DEFAULT_DATABASE_URL: &str = "sqlite://bioglove.db";
/// Default hours of inactivity after which a session ends.
pub const DEFAULT_SESSION_IDLE_HOURS: i64 = 8;
/// Default hours for which a one-time password from a reset signs in.
pub const DEFAULT_ONE_TIME_PASSWORD_HOURS: i64 = 72;
/// Default hours for which a REST API bearer token works.
pub const DEFAULT_API_TOKEN_HOURS: i64 = 12;
/// Default absolute lifetime of a session, hours: it ends this long after sign-in however
/// active it is (ASVS 3.3.2).
pub const DEFAULT_SESSION_MAX_HOURS: i64 = 12;
/// Default time a client has to send a request's headers, seconds.
pub const DEFAULT_HEADER_READ_TIMEOUT_S: u64 = 10;
/// Default time a connection may stay silent (nothing read or written, no request in progress)
/// before it is closed, seconds.
pub const DEFAULT_IDLE_TIMEOUT_S: u64 = 60;
/// Default longest handling of one request, its body included, seconds (a large raw log over a
/// slow link fits).
pub const DEFAULT_REQUEST_TIMEOUT_S: u64 = 300;
/// Default number of connections served at once; more wait to be accepted.
pub const DEFAULT_MAX_CONNECTIONS: u64 = 1024;
/// Accepted values of the timeouts in seconds above.
pub const TIMEOUT_S: RangeInclusive<u64> = 1..=3600;
/// Accepted values of the connection limit.
pub const CONNECTIONS: RangeInclusive<u64> = 1..=100_000;
/// Accepted values of the settings in hours above (one hour to 30 days).
pub const HOURS: RangeInclusive<i64> = 1..=720;
/// Environment variable with the log filter (tracing `EnvFilter` syntax).
pub const LOG_ENV: &str = "BIOGLOVE_LOG";
/// Log filter when [`LOG_ENV`] is not set.
pub const DEFAULT_LOG_FILTER: &str = "info";

/// Everything the web server needs to start.
#[derive(Clone)]
pub struct Settings {
    /// Address to listen on (port 0 picks a free port).
    pub bind: SocketAddr,
    /// `sqlite://FILE` or `postgres://…`.
    pub database_url: String,
    /// Mark cookies `Secure` and send HSTS: set this when the server is reached over TLS
    /// (directly or through a reverse proxy).
    pub secure_cookies: bool,
    /// Take the client address from the last `X-Forwarded-For` entry, the one a trusted reverse
    /// proxy appends (only behind such a proxy).
    pub trust_proxy: bool,
    /// Sessions end after this many hours without a request.
    pub session_idle_hours: i64,
    /// Sessions end this many hours after sign-in, however active.
    pub session_max_hours: i64,
    /// Time a client has to send a request's headers.
    pub header_read_timeout: Duration,
    /// A connection with nothing read or written (and no request in progress) for this long is
    /// closed.
    pub idle_timeout: Duration,
    /// Longest handling of one request, its body included (then 408).
    pub request_timeout: Duration,
    /// Connections served at once.
    pub max_connections: usize,
    /// argon2id memory cost in KiB for new hashes (OWASP: 19456 = 19 MiB).
    pub argon2_memory_kib: u32,
    /// Wrong passwords for one account from one client network within
    /// [`Settings::throttle_window_s`]; then that network may not try the account until the
    /// window ends.
    pub max_failures_per_pair: i64,
    /// Guesses on one account (from anywhere) within the window before it is under back-off:
    /// then each network may try it only once per back-off delay, a new one after waiting it.
    pub max_failures_per_account: i64,
    /// Longest back-off delay of an account under attack, seconds: the owner signing in from a
    /// new address waits at most this long (the delay doubles from one second per guess).
    pub account_backoff_max_s: i64,
    /// Wrong passwords from one client network (any accounts) within the window before it is
    /// throttled.
    pub max_failures_per_ip: i64,
    /// Accounts created (or tried) from one client network within the window.
    pub max_registrations_per_ip: i64,
    /// Length of the throttling window, seconds.
    pub throttle_window_s: i64,
    /// Rows per page of the tables.
    pub page_size: i64,
    /// A one-time password from a reset signs in for this many hours; then it needs a new reset.
    pub one_time_password_hours: i64,
    /// A bearer token of the REST API works for this many hours after sign-in.
    pub api_token_hours: i64,
    /// Largest raw log the API takes, uncompressed and as sent (bytes).
    pub max_raw_log_bytes: u64,
    /// Rows read from the database per batch while a CSV export streams (memory stays bounded
    /// whatever the filter matches).
    pub export_batch_rows: i64,
}

impl std::fmt::Debug for Settings {
    // A database URL can carry a password: show only its scheme.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let scheme = self.database_url.split(':').next().unwrap_or("?");
        f.debug_struct("Settings")
            .field("bind", &self.bind)
            .field("database_url", &format_args!("{scheme}://[redacted]"))
            .field("secure_cookies", &self.secure_cookies)
            .field("trust_proxy", &self.trust_proxy)
            .field("session_idle_hours", &self.session_idle_hours)
            .field("session_max_hours", &self.session_max_hours)
            .field("header_read_timeout", &self.header_read_timeout)
            .field("idle_timeout", &self.idle_timeout)
            .field("request_timeout", &self.request_timeout)
            .field("max_connections", &self.max_connections)
            .field("argon2_memory_kib", &self.argon2_memory_kib)
            .finish_non_exhaustive()
    }
}

impl Settings {
    /// The defaults, for a server on `bind` with the given database.
    pub fn new(bind: SocketAddr, database_url: impl Into<String>) -> Settings {
        Settings {
            bind,
            database_url: database_url.into(),
            secure_cookies: false,
            trust_proxy: false,
            session_idle_hours: DEFAULT_SESSION_IDLE_HOURS,
            session_max_hours: DEFAULT_SESSION_MAX_HOURS,
            header_read_timeout: Duration::from_secs(DEFAULT_HEADER_READ_TIMEOUT_S),
            idle_timeout: Duration::from_secs(DEFAULT_IDLE_TIMEOUT_S),
            request_timeout: Duration::from_secs(DEFAULT_REQUEST_TIMEOUT_S),
            max_connections: DEFAULT_MAX_CONNECTIONS as usize,
            argon2_memory_kib: argon2::Params::DEFAULT_M_COST,
            max_failures_per_pair: 5,
            max_failures_per_account: 5,
            account_backoff_max_s: 60,
            max_failures_per_ip: 20,
            max_registrations_per_ip: 10,
            throttle_window_s: 15 * 60,
            page_size: 25,
            one_time_password_hours: DEFAULT_ONE_TIME_PASSWORD_HOURS,
            api_token_hours: DEFAULT_API_TOKEN_HOURS,
            max_raw_log_bytes: bioglove_wire::MAX_RAW_LOG_BYTES,
            export_batch_rows: 500,
        }
    }
}
