//! The 2018 system's SQLite database, opened read-only: its three tables (the thesis's relational
//! model), every value read as text so that a damaged value is one row's problem, not a failed
//! query. Rows keep their SQLite `rowid`, which reports name as the location.

use anyhow::{Context as _, bail};
use sqlx::Row as _;
use sqlx::sqlite::{SqliteConnectOptions, SqlitePool, SqlitePoolOptions};
use std::path::Path;

/// One row as text: its rowid and its columns (NULL is `None`).
#[derive(Clone, Debug)]
pub struct SourceRow {
    /// SQLite's rowid.
    pub rowid: i64,
    /// Column values in the order asked for.
    pub values: Vec<Option<String>>,
    /// The first column whose bytes are not UTF-8 text, if any (the row is damaged).
    pub not_text: Option<&'static str>,
}

impl SourceRow {
    /// Column `i` as text, if not NULL.
    pub fn get(&self, i: usize) -> Option<&str> {
        self.values.get(i).and_then(|v| v.as_deref())
    }
}

/// The thesis's columns per table (SPEC: `Users(id, password, …)` etc.).
pub const INSTITUTION_COLUMNS: &[&str] = &["name"];
/// `Users`; `id` is the username, `password` (an MD5 digest) is never read.
pub const USER_COLUMNS: &[&str] = &[
    "id",
    "first_name",
    "last_name",
    "is_admin",
    "is_active",
    "institution",
];
/// `Evaluations`, the maxima in the current order of measures.
pub const EVALUATION_COLUMNS: &[&str] = &[
    "patient_id",
    "date_time",
    "max_flexion",
    "max_extension",
    "max_pronation",
    "max_supination",
    "max_radialDeviation",
    "max_ulnarDeviation",
    "max_wristRigidityImprovement",
    "limb",
    "methodology",
    "discarded",
    "user_id",
];

/// The old database.
pub struct Source {
    pool: SqlitePool,
}

impl Source {
    /// Opens `path` read-only and checks that it has the thesis's tables and columns.
    pub async fn open(path: &Path) -> anyhow::Result<Source> {
        if !path.is_file() {
            bail!("{}: no such file", path.display());
        }
        let opts = SqliteConnectOptions::new()
            .filename(path)
            .read_only(true)
            .create_if_missing(false);
        let pool = SqlitePoolOptions::new()
            .max_connections(1)
            .connect_with(opts)
            .await
            .with_context(|| format!("{}: cannot open as a SQLite database", path.display()))?;
        let s = Source { pool };
        for (table, cols) in [
            ("Institutions", INSTITUTION_COLUMNS),
            ("Users", USER_COLUMNS),
            ("Evaluations", EVALUATION_COLUMNS),
        ] {
            s.check_table(path, table, cols).await?;
        }
        Ok(s)
    }

    async fn check_table(&self, path: &Path, table: &str, cols: &[&str]) -> anyhow::Result<()> {
        let rows = sqlx::query(sqlx::AssertSqlSafe(format!(
            "SELECT name FROM pragma_table_info('{table}')"
        )))
        .fetch_all(&self.pool)
        .await
        .with_context(|| format!("{}: not a readable SQLite database", path.display()))?;
        let have: Vec<String> = rows
            .iter()
            .filter_map(|r| r.try_get::<String, _>(0).ok())
            .map(|c| c.to_ascii_lowercase())
            .collect();
        if have.is_empty() {
            bail!(
                "{}: no table {table}: not a database of the 2018 system",
                path.display()
            );
        }
        let missing: Vec<&str> = cols
            .iter()
            .copied()
            .filter(|c| !have.contains(&c.to_ascii_lowercase()))
            .collect();
        if !missing.is_empty() {
            bail!(
                "{}: table {table} lacks the column(s) {}",
                path.display(),
                missing.join(", ")
            );
        }
        Ok(())
    }

    /// Every row of `table` (one of the three), `cols` as text, in rowid order.
    pub async fn rows(&self, table: &str, cols: &[&'static str]) -> anyhow::Result<Vec<SourceRow>> {
        let list = cols
            .iter()
            .map(|c| format!("CAST(\"{c}\" AS BLOB)"))
            .collect::<Vec<_>>()
            .join(", ");
        let sql = format!("SELECT rowid, {list} FROM \"{table}\" ORDER BY rowid");
        let rows = sqlx::query(sqlx::AssertSqlSafe(sql))
            .fetch_all(&self.pool)
            .await
            .with_context(|| format!("cannot read table {table}"))?;
        rows.iter()
            .map(|r| {
                let rowid: i64 = r.try_get(0)?;
                let mut not_text = None;
                let mut values = Vec::with_capacity(cols.len());
                for (i, col) in cols.iter().enumerate() {
                    // Read as bytes: a value that is not UTF-8 damages its row, not the import.
                    let bytes: Option<Vec<u8>> = r.try_get(i + 1)?;
                    values.push(bytes.and_then(|b| match String::from_utf8(b) {
                        Ok(s) => Some(s),
                        Err(_) => {
                            not_text.get_or_insert(*col);
                            None
                        }
                    }));
                }
                Ok(SourceRow {
                    rowid,
                    values,
                    not_text,
                })
            })
            .collect::<Result<_, sqlx::Error>>()
            .with_context(|| format!("cannot read table {table}"))
    }

    /// Closes the file.
    pub async fn close(&self) {
        self.pool.close().await;
    }
}
