//! The 2018 system's raw-log folder: files named `patientID ddmmyyyy hhmmss`, indexed by patient
//! and wall-clock time; each is read and checked (the server's own raw-log rules) only when its
//! evaluation asks for it.

use super::Problem;
use super::parse::{WallClock, log_file_name, wall_clock_text};
use crate::api::log_format::LogChecker;
use crate::db::evaluations::MAX_INLINE_RAW_LOG_BYTES;
use anyhow::{Context as _, bail};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Patient and wall-clock time of a log.
pub type LogKey = (String, WallClock);

/// One file of the folder.
#[derive(Clone, Debug)]
pub struct LogFile {
    /// Where it is.
    pub path: PathBuf,
    /// Its file name.
    pub name: String,
}

/// A checked log.
#[derive(Clone, Debug)]
pub struct CheckedLog {
    /// Its bytes.
    pub bytes: Vec<u8>,
    /// `thesis` or `bioglove-rawlog-1`.
    pub format: &'static str,
}

/// The folder's logs by key, and the files that could not be indexed.
pub fn index(folder: &Path) -> anyhow::Result<(BTreeMap<LogKey, LogFile>, Vec<Problem>)> {
    if !folder.is_dir() {
        bail!("{}: not a folder", folder.display());
    }
    let mut entries: Vec<_> = std::fs::read_dir(folder)
        .with_context(|| format!("{}: cannot list the folder", folder.display()))?
        .collect::<Result<_, _>>()
        .with_context(|| format!("{}: cannot list the folder", folder.display()))?;
    entries.sort_by_key(|e| e.file_name());
    let mut logs = BTreeMap::new();
    let mut problems = Vec::new();
    for e in entries {
        let path = e.path();
        let location = path.display().to_string();
        let Some(name) = e.file_name().to_str().map(str::to_owned) else {
            problems.push(Problem {
                location,
                reason: "the file name is not UTF-8 text; skipped".into(),
            });
            continue;
        };
        if !path.is_file() {
            problems.push(Problem {
                location,
                reason: "not a file; skipped".into(),
            });
            continue;
        }
        let key = match log_file_name(&name) {
            Ok(k) => k,
            Err(why) => {
                problems.push(Problem {
                    location,
                    reason: format!("{why}; skipped"),
                });
                continue;
            }
        };
        if let Some(first) = logs.get(&key) {
            let first: &LogFile = first;
            problems.push(Problem {
                location,
                reason: format!(
                    "a second log of patient {} at {} (the first is {:?}); skipped",
                    key.0,
                    wall_clock_text(&key.1),
                    first.name
                ),
            });
            continue;
        }
        logs.insert(key, LogFile { path, name });
    }
    Ok((logs, problems))
}

/// Reads and checks a log; the reason names the line of a damaged one.
pub fn read(file: &LogFile) -> Result<CheckedLog, String> {
    let meta = std::fs::metadata(&file.path).map_err(|e| format!("cannot read it: {e}"))?;
    if meta.len() > MAX_INLINE_RAW_LOG_BYTES as u64 {
        return Err(format!(
            "{} bytes, more than the {} MiB a raw log may have",
            meta.len(),
            MAX_INLINE_RAW_LOG_BYTES / (1024 * 1024)
        ));
    }
    let bytes = std::fs::read(&file.path).map_err(|e| format!("cannot read it: {e}"))?;
    let mut checker = LogChecker::new();
    let checked = match checker.push(&bytes) {
        Ok(()) => checker.finish(),
        Err(e) => Err(e),
    };
    checked
        .map(|format| CheckedLog {
            bytes,
            format: format.as_str(),
        })
        .map_err(|e| format!("damaged raw log: {e}"))
}
