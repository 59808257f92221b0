//! `bioglove import thesis`: a site's data of the 2018 system (its SQLite tables and its folder
//! of raw-log text files) brought into the current database.
//!
//! - [`source`]: the old database, read-only, every value as text;
//! - [`parse`]: its values (date-time forms, flags, names in any case, file names);
//! - [`logs`]: the raw-log folder, indexed by `patientID ddmmyyyy hhmmss`;
//! - [`thesis`]: the import itself, in the order institutions → users → evaluations (+ logs).
//!
//! A damaged row or log is a [`Problem`] with its location and is skipped; the rest goes on.
//! A second run imports nothing twice. `--dry-run` reports the same without writing.

pub mod logs;
pub mod parse;
pub mod source;
pub mod thesis;

use std::fmt;
use std::path::PathBuf;

/// What to import.
#[derive(Clone, Debug)]
pub struct Options {
    /// The 2018 system's SQLite file.
    pub database: PathBuf,
    /// Its folder of raw logs (`files/`), if any.
    pub logs: Option<PathBuf>,
    /// Report only; write nothing.
    pub dry_run: bool,
    /// The thesis wrote wall-clock times without a zone: minutes east of UTC of that clock.
    pub utc_offset_min: i32,
}

/// Something skipped, and where it is.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Problem {
    /// `Evaluations rowid 7`, `files/P1 01012018 101010`, …
    pub location: String,
    /// What is wrong, and what was skipped.
    pub reason: String,
}

/// New and already-present counts of one kind of thing.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Tally {
    /// Created by this run (or that would be, in a dry run).
    pub new: usize,
    /// There already (an earlier import, or an institution of the same name).
    pub existing: usize,
}

/// What a run did (or would do).
#[derive(Clone, Debug, Default)]
pub struct Report {
    /// Nothing was written.
    pub dry_run: bool,
    /// Institutions.
    pub institutions: Tally,
    /// User accounts.
    pub users: Tally,
    /// Evaluations.
    pub evaluations: Tally,
    /// Of the new evaluations, those discarded in the old system.
    pub new_discarded: usize,
    /// Raw logs.
    pub raw_logs: Tally,
    /// Skipped rows and files.
    pub problems: Vec<Problem>,
    /// Usernames of the accounts created: they sign in only after an administrator's reset.
    pub without_password: Vec<String>,
}

impl Report {
    fn problem(&mut self, location: impl Into<String>, reason: impl Into<String>) {
        self.problems.push(Problem {
            location: location.into(),
            reason: reason.into(),
        });
    }
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (new, there) = if self.dry_run {
            ("to import", "there already")
        } else {
            ("imported", "there already")
        };
        if self.dry_run {
            writeln!(f, "Dry run: nothing was written.")?;
        }
        let line = |f: &mut fmt::Formatter<'_>, what: &str, t: Tally, extra: String| {
            writeln!(
                f,
                "{what:<13} {} {new}, {} {there}{extra}",
                t.new, t.existing
            )
        };
        line(f, "institutions", self.institutions, String::new())?;
        line(f, "users", self.users, String::new())?;
        line(
            f,
            "evaluations",
            self.evaluations,
            format!(" ({} of the new ones discarded)", self.new_discarded),
        )?;
        line(f, "raw logs", self.raw_logs, String::new())?;
        if self.problems.is_empty() {
            writeln!(f, "skipped       nothing")?;
        } else {
            writeln!(f, "skipped       {}:", self.problems.len())?;
            for p in &self.problems {
                writeln!(f, "  {}: {}", p.location, p.reason)?;
            }
        }
        if !self.without_password.is_empty() {
            writeln!(
                f,
                "The {} account(s) {} have no password (the old MD5 ones are not carried over): \
                 an administrator gives each a one-time password (Users → Reset password).",
                self.without_password.len(),
                if self.dry_run { "to create" } else { "created" },
            )?;
            writeln!(f, "  {}", self.without_password.join(", "))?;
        }
        Ok(())
    }
}
