//! Database access for the web platform: one set of runtime queries that runs on SQLite and on
//! PostgreSQL through sqlx's `Any` driver.
//!
//! Conventions shared by both schemas (see `migrations/`): surrogate `BIGINT` keys, timestamps as
//! UTC milliseconds since the Unix epoch in `BIGINT` columns (the `Any` driver has no date type),
//! angles as `DOUBLE PRECISION`, `$1`-style placeholders (both engines accept them).

pub mod audit;
pub mod dbs;
pub mod demo;
pub mod evaluations;
pub mod institutions;
pub mod preferences;
pub mod raw_logs;
pub mod secrets;
pub mod sessions;
pub mod throttle;
pub mod tokens;
pub mod uploads;
pub mod users;

use anyhow::Context as _;
use sqlx::AnyPool;
use sqlx::any::AnyPoolOptions;
use sqlx::migrate::Migrator;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

static SQLITE_MIGRATIONS: Migrator = sqlx::migrate!("./migrations/sqlite");
static POSTGRES_MIGRATIONS: Migrator = sqlx::migrate!("./migrations/postgres");

/// Which database engine a URL points at.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Engine {
    /// A SQLite file (`sqlite:` URLs).
    Sqlite,
    /// A PostgreSQL server (`postgres:` or `postgresql:` URLs).
    Postgres,
}

impl Engine {
    /// Picks the engine from the URL scheme.
    pub fn from_url(url: &str) -> anyhow::Result<Engine> {
        let scheme = url
            .split(':')
            .next()
            .unwrap_or_default()
            .to_ascii_lowercase();
        match scheme.as_str() {
            "sqlite" => Ok(Engine::Sqlite),
            "postgres" | "postgresql" => Ok(Engine::Postgres),
            _ => anyhow::bail!(
                "unsupported database URL scheme {scheme:?}: use sqlite://FILE or postgres://…"
            ),
        }
    }

    /// A short human name.
    pub fn name(self) -> &'static str {
        match self {
            Engine::Sqlite => "SQLite",
            Engine::Postgres => "PostgreSQL",
        }
    }
}

/// A connection pool plus the engine it talks to.
#[derive(Clone, Debug)]
pub struct Db {
    pool: AnyPool,
    engine: Engine,
    /// SQLite's queue of writers: see [`Db::write_turn`].
    writers: std::sync::Arc<tokio::sync::Mutex<()>>,
}

/// Adds `mode=rwc` to a SQLite URL so that a missing database file is created on start.
fn sqlite_url_with_create(url: &str) -> String {
    if url.contains(":memory:") || url.contains("mode=") {
        return url.to_owned();
    }
    let sep = if url.contains('?') { '&' } else { '?' };
    format!("{url}{sep}mode=rwc")
}

impl Db {
    /// Connects to the database at `url` (SQLite file created when missing) and applies all
    /// migrations of its engine.
    pub async fn connect(url: &str) -> anyhow::Result<Db> {
        Self::connect_with(url, 10).await
    }

    /// Like [`Db::connect`] with an explicit pool size.
    pub async fn connect_with(url: &str, max_connections: u32) -> anyhow::Result<Db> {
        sqlx::any::install_default_drivers();
        let engine = Engine::from_url(url)?;
        let url = match engine {
            Engine::Sqlite => sqlite_url_with_create(url),
            Engine::Postgres => url.to_owned(),
        };
        let pool = AnyPoolOptions::new()
            .max_connections(max_connections)
            .acquire_timeout(Duration::from_secs(10))
            .connect(&url)
            .await
            .with_context(|| format!("cannot open the {} database", engine.name()))?;
        if engine == Engine::Sqlite {
            // WAL lets page reads continue while a write is in progress; the setting is stored
            // in the file, so one statement is enough.
            sqlx::query("PRAGMA journal_mode = WAL")
                .execute(&pool)
                .await
                .context("cannot switch SQLite to WAL mode")?;
        }
        let db = Db {
            pool,
            engine,
            writers: Default::default(),
        };
        db.migrate().await?;
        Ok(db)
    }

    /// Applies the migrations that are not applied yet.
    pub async fn migrate(&self) -> anyhow::Result<()> {
        let migrator = match self.engine {
            Engine::Sqlite => &SQLITE_MIGRATIONS,
            Engine::Postgres => &POSTGRES_MIGRATIONS,
        };
        migrator
            .run(&self.pool)
            .await
            .context("database migration failed")?;
        Ok(())
    }

    /// The underlying pool.
    pub fn pool(&self) -> &AnyPool {
        &self.pool
    }

    /// On SQLite, waits for this process's turn to write and holds it until dropped; on
    /// PostgreSQL, `None` at once. SQLite lets one connection write at a time, and one that
    /// finds the file locked retries after sleeps of up to 100 ms each, so under a burst of
    /// uploads most of a request's time went to those sleeps. The busy writers of the upload
    /// path queue here instead, in order, each woken as soon as the one before is done. Take it
    /// before a connection, never while holding one (or another turn): a writer waiting for its
    /// turn then holds no connection that the writer ahead needs.
    pub async fn write_turn(&self) -> Option<tokio::sync::MutexGuard<'_, ()>> {
        match self.engine {
            Engine::Sqlite => Some(self.writers.lock().await),
            Engine::Postgres => None,
        }
    }

    /// The engine behind the pool.
    pub fn engine(&self) -> Engine {
        self.engine
    }

    /// Closes all connections.
    pub async fn close(&self) {
        self.pool.close().await;
    }
}

/// Current time in UTC milliseconds since the Unix epoch.
pub fn now_ms() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_millis() as i64)
        .unwrap_or(0)
}

/// True when the error is a violation of a unique constraint or index.
pub fn is_unique_violation(err: &sqlx::Error) -> bool {
    matches!(err, sqlx::Error::Database(e) if e.is_unique_violation())
}

/// Reads a 0/1 flag column (flags are integers in both schemas; see the migrations).
pub(crate) fn flag(row: &sqlx::any::AnyRow, col: &str) -> Result<bool, sqlx::Error> {
    use sqlx::Row as _;
    Ok(row.try_get::<i64, _>(col)? != 0)
}

/// A value to bind to a dynamically built query.
#[derive(Clone, Debug)]
pub(crate) enum Bind {
    Int(i64),
    Float(f64),
    Text(String),
    Bool(bool),
}

/// Builds the `WHERE` part of a dynamic query with numbered placeholders.
#[derive(Debug, Default)]
pub(crate) struct Where {
    clauses: Vec<String>,
    pub(crate) binds: Vec<Bind>,
}

impl Where {
    /// Adds a clause; every `?` in `clause` becomes the next `$n` and takes one of `values`.
    pub(crate) fn push(&mut self, clause: &str, values: impl IntoIterator<Item = Bind>) {
        let mut out = String::with_capacity(clause.len() + 8);
        let mut values = values.into_iter();
        for ch in clause.chars() {
            if ch == '?' {
                let v = values.next().expect("as many values as placeholders");
                self.binds.push(v);
                out.push_str(&format!("${}", self.binds.len()));
            } else {
                out.push(ch);
            }
        }
        self.clauses.push(out);
    }

    /// The next placeholder number (for LIMIT/OFFSET after the clauses).
    pub(crate) fn next_placeholder(&mut self, value: Bind) -> String {
        self.binds.push(value);
        format!("${}", self.binds.len())
    }

    /// `WHERE a AND b …`, or nothing.
    pub(crate) fn sql(&self) -> String {
        if self.clauses.is_empty() {
            String::new()
        } else {
            format!("WHERE {}", self.clauses.join(" AND "))
        }
    }
}

/// Binds all values of `binds` to a query, in order.
macro_rules! bind_all {
    ($query:expr, $binds:expr) => {{
        let mut q = $query;
        for b in $binds {
            q = match b {
                $crate::db::Bind::Int(v) => q.bind(v),
                $crate::db::Bind::Float(v) => q.bind(v),
                $crate::db::Bind::Text(v) => q.bind(v),
                $crate::db::Bind::Bool(v) => q.bind(i64::from(v)),
            };
        }
        q
    }};
}
pub(crate) use bind_all;

/// A page of a filtered table: the rows `SELECT {select} WHERE … {order} LIMIT … OFFSET …` and
/// the number of all matching rows, `SELECT COUNT(*) FROM {count_from} WHERE …`. `count_from` may
/// join fewer tables than `select` when the filter needs fewer.
pub(crate) async fn fetch_page<T>(
    db: &Db,
    count_from: &str,
    select: &str,
    order: &str,
    mut w: Where,
    limit: i64,
    offset: i64,
) -> Result<(Vec<T>, i64), sqlx::Error>
where
    T: for<'r> sqlx::FromRow<'r, sqlx::any::AnyRow> + Send + Unpin,
{
    let count_sql = format!("SELECT COUNT(*) FROM {count_from} {}", w.sql());
    let (total,): (i64,) = bind_all!(
        sqlx::query_as(sqlx::AssertSqlSafe(count_sql)),
        w.binds.clone()
    )
    .fetch_one(db.pool())
    .await?;
    let lim = w.next_placeholder(Bind::Int(limit));
    let off = w.next_placeholder(Bind::Int(offset));
    let sql = format!("{select} {} {order} LIMIT {lim} OFFSET {off}", w.sql());
    let rows = bind_all!(sqlx::query_as::<_, T>(sqlx::AssertSqlSafe(sql)), w.binds)
        .fetch_all(db.pool())
        .await?;
    Ok((rows, total))
}

/// What a NUL character is stored as: PostgreSQL text cannot hold one, and SQLite's `LIKE` ends
/// a pattern at one (so a filter with a NUL matched every row).
pub(crate) const NUL_STORED_AS: char = '\u{FFFD}';

/// Text to store, with each NUL as [`NUL_STORED_AS`] (see there).
pub(crate) fn storable(text: &str) -> std::borrow::Cow<'_, str> {
    if text.contains('\0') {
        text.replace('\0', &NUL_STORED_AS.to_string()).into()
    } else {
        text.into()
    }
}

/// `%text%` for a case-insensitive `LIKE … ESCAPE '\'`, with the wildcards of `text` escaped
/// and a NUL looked for as it is stored ([`storable`]).
pub(crate) fn like_pattern(text: &str) -> String {
    let mut out = String::with_capacity(text.len() + 2);
    out.push('%');
    for ch in storable(text).to_lowercase().chars() {
        if matches!(ch, '%' | '_' | '\\') {
            out.push('\\');
        }
        out.push(ch);
    }
    out.push('%');
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn like_pattern_escapes_wildcards_and_lowercases() {
        assert_eq!(like_pattern("A%b_c\\"), "%a\\%b\\_c\\\\%");
        assert_eq!(like_pattern("a\0"), "%a\u{FFFD}%");
    }

    #[test]
    fn where_numbers_placeholders_in_order() {
        let mut w = Where::default();
        w.push("a = ?", [Bind::Int(1)]);
        w.push(
            "(b LIKE ? OR c LIKE ?)",
            [Bind::Text("x".into()), Bind::Text("y".into())],
        );
        let limit = w.next_placeholder(Bind::Int(10));
        assert_eq!(w.sql(), "WHERE a = $1 AND (b LIKE $2 OR c LIKE $3)");
        assert_eq!(limit, "$4");
    }

    #[test]
    fn engine_is_chosen_by_scheme() {
        assert_eq!(Engine::from_url("sqlite://x.db").unwrap(), Engine::Sqlite);
        assert_eq!(
            Engine::from_url("postgres://u@h/db").unwrap(),
            Engine::Postgres
        );
        assert_eq!(
            Engine::from_url("postgresql://u@h/db").unwrap(),
            Engine::Postgres
        );
        assert!(Engine::from_url("mysql://x").is_err());
        assert_eq!(
            sqlite_url_with_create("sqlite://a.db"),
            "sqlite://a.db?mode=rwc"
        );
        assert_eq!(
            sqlite_url_with_create("sqlite://a.db?x=1"),
            "sqlite://a.db?x=1&mode=rwc"
        );
    }
}
