//! The import: institutions, then users, then evaluations with their raw logs; then the logs no
//! evaluation claimed. Each evaluation is stored with its log in one transaction.

use super::logs::{self, CheckedLog, LogFile};
use super::parse::{self, WallClock};
use super::source::{EVALUATION_COLUMNS, INSTITUTION_COLUMNS, Source, SourceRow, USER_COLUMNS};
use super::{Options, Report};
use crate::db::audit::{self, Action, Actor};
use crate::db::evaluations::{INSERT_COLUMNS, INSERT_VALUES, placeholders};
use crate::db::{Db, institutions, now_ms, raw_logs, uploads, users};
use crate::domain::{Limb, Measure, Measures, Methodology};
use crate::password::Passwords;
use crate::web::forms;
use sha2::{Digest, Sha256};
use std::collections::{BTreeMap, HashMap};

/// The audit trail's name for what the import does.
fn actor() -> Actor {
    Actor {
        user_id: None,
        name: "thesis import".into(),
        ip: "cli".into(),
    }
}

/// An imported (or to-be-imported) thing: its id here, `None` in a dry run before it exists.
type Planned = Option<i64>;

/// What the evaluations need to know of a user.
#[derive(Clone, Copy, Debug)]
struct UserTarget {
    id: Planned,
    /// `None`: the account belongs to no institution (administrators may not).
    institution: Option<Planned>,
}

/// One valid evaluation row.
struct EvalRow {
    patient_id: String,
    at: WallClock,
    measures: Measures,
    limb: Limb,
    methodology: Methodology,
    discarded: bool,
    username_key: String,
}

/// The client UUID of an imported evaluation: derived from the thesis's key (patient, wall-clock
/// time), so that a second run finds it.
pub fn derived_uuid(patient_id: &str, at: &WallClock) -> String {
    let digest = Sha256::digest(format!(
        "bioglove thesis import\0{patient_id}\0{}",
        parse::wall_clock_text(at)
    ));
    let mut bytes = [0_u8; 16];
    bytes.copy_from_slice(&digest[..16]);
    uuid::Builder::from_custom_bytes(bytes)
        .into_uuid()
        .to_string()
}

/// Runs the import of `opts` into the database at `database_url`.
pub async fn run(database_url: &str, opts: &Options) -> anyhow::Result<Report> {
    let source = Source::open(&opts.database).await?;
    let (mut log_index, log_problems) = match &opts.logs {
        Some(folder) => logs::index(folder)?,
        None => (BTreeMap::new(), Vec::new()),
    };
    let db = Db::connect(database_url).await?;
    let mut run = Run {
        db: &db,
        opts,
        report: Report {
            dry_run: opts.dry_run,
            problems: log_problems,
            ..Report::default()
        },
        institutions: HashMap::new(),
        users: HashMap::new(),
        passwords: Passwords::new(argon2::Params::DEFAULT_M_COST)?,
    };
    for row in source.rows("Institutions", INSTITUTION_COLUMNS).await? {
        let at = format!("Institutions rowid {}", row.rowid);
        if let Err(why) = run.institution_row(&row).await? {
            run.report.problem(at, format!("{why}; skipped"));
        }
    }
    for row in source.rows("Users", USER_COLUMNS).await? {
        let at = format!("Users rowid {}", row.rowid);
        if let Err(why) = run.user_row(&row).await? {
            run.report.problem(at, format!("{why}; skipped"));
        }
    }
    let mut seen: HashMap<(String, WallClock), i64> = HashMap::new();
    for row in source.rows("Evaluations", EVALUATION_COLUMNS).await? {
        let at = format!("Evaluations rowid {}", row.rowid);
        let e = match evaluation_row(&row) {
            Ok(e) => e,
            Err(why) => {
                run.report.problem(at, format!("{why}; skipped"));
                continue;
            }
        };
        let key = (e.patient_id.clone(), e.at);
        if let Some(first) = seen.insert(key.clone(), row.rowid) {
            run.report.problem(
                at,
                format!(
                    "a second evaluation of patient {} at {} (the first is rowid {first}); skipped",
                    e.patient_id,
                    parse::wall_clock_text(&e.at)
                ),
            );
            continue;
        }
        let log = log_index.remove(&key);
        if let Err(why) = run.evaluation(&e, log).await? {
            run.report.problem(at, format!("{why}; skipped"));
        }
    }
    for ((patient, at), file) in log_index {
        let reason = if seen.contains_key(&(patient.clone(), at)) {
            "its evaluation row is damaged (see above); skipped".to_owned()
        } else {
            format!(
                "no evaluation of patient {patient} at {} in the database; skipped",
                parse::wall_clock_text(&at)
            )
        };
        run.report.problem(file.path.display().to_string(), reason);
    }
    source.close().await;
    db.close().await;
    Ok(run.report)
}

/// The state of one run.
struct Run<'a> {
    db: &'a Db,
    opts: &'a Options,
    report: Report,
    /// Institution name key → its id here.
    institutions: HashMap<String, Planned>,
    /// Username key → the account here; `None` when the user row was skipped.
    users: HashMap<String, Option<UserTarget>>,
    passwords: Passwords,
}

/// A row's problem (`Ok(Err(why))`), or a failure of the target database (`Err`), which stops
/// the run: continuing would report every following row as damaged.
type RowResult = anyhow::Result<Result<(), String>>;

impl Run<'_> {
    /// Looks an import up in `thesis_imports`.
    async fn imported(&self, kind: &str, key: &str) -> anyhow::Result<Option<i64>> {
        let row: Option<(i64,)> = sqlx::query_as(
            "SELECT target_id FROM thesis_imports WHERE kind = $1 AND source_key = $2",
        )
        .bind(kind)
        .bind(key)
        .fetch_optional(self.db.pool())
        .await?;
        Ok(row.map(|r| r.0))
    }

    async fn remember(&self, kind: &str, key: &str, id: i64) -> anyhow::Result<()> {
        sqlx::query(
            "INSERT INTO thesis_imports (kind, source_key, target_id, imported_at) VALUES ($1, $2, $3, $4)",
        )
        .bind(kind)
        .bind(key)
        .bind(id)
        .bind(now_ms())
        .execute(self.db.pool())
        .await?;
        Ok(())
    }

    /// The institution named `name` here: found by name (an earlier import, or the site made it
    /// already), else created.
    async fn institution(&mut self, name: &str) -> anyhow::Result<Result<Planned, String>> {
        let name = match forms::name(name, "institution name") {
            Ok(n) => n,
            Err(why) => return Ok(Err(format!("institution {name:?}: {why}"))),
        };
        let key = institutions::name_key(&name);
        if let Some(id) = self.institutions.get(&key) {
            return Ok(Ok(*id));
        }
        let id = if let Some(id) = institutions::find_by_name(self.db, &name).await? {
            self.report.institutions.existing += 1;
            Some(id)
        } else {
            self.report.institutions.new += 1;
            if self.opts.dry_run {
                None
            } else {
                let id = institutions::create(self.db, &name).await?;
                self.remember("institution", &key, id).await?;
                audit::record(
                    self.db,
                    &actor(),
                    Action::InstitutionCreated,
                    &name,
                    &format!("institution #{id}, imported from the 2018 system"),
                )
                .await?;
                Some(id)
            }
        };
        self.institutions.insert(key, id);
        Ok(Ok(id))
    }

    async fn institution_row(&mut self, row: &SourceRow) -> RowResult {
        if let Some(col) = row.not_text {
            return Ok(Err(format!("{col} is not UTF-8 text")));
        }
        Ok(self
            .institution(row.get(0).unwrap_or_default())
            .await?
            .map(|_| ()))
    }

    async fn user_row(&mut self, row: &SourceRow) -> RowResult {
        let raw_id = row.get(0).unwrap_or_default().to_owned();
        let key = users::username_key(&raw_id);
        // Until it is imported, the user's evaluations are skipped with a pointer to this row.
        self.users.insert(key.clone(), None);
        if let Some(col) = row.not_text {
            return Ok(Err(format!("{col} is not UTF-8 text")));
        }
        let username = match forms::username(&raw_id) {
            Ok(u) => u,
            Err(why) => return Ok(Err(format!("user id {raw_id:?}: {why}"))),
        };
        let optional_name = |v: Option<&str>, field: &str| match v.map(str::trim) {
            None | Some("") => Ok(String::new()),
            Some(n) => forms::name(n, field).map_err(|why| format!("{field} {n:?}: {why}")),
        };
        let parsed = (|| {
            Ok::<_, String>((
                optional_name(row.get(1), "first name")?,
                optional_name(row.get(2), "last name")?,
                parse::flag("is_admin", row.get(3), false)?,
                parse::flag("is_active", row.get(4), false)?,
            ))
        })();
        let (first, last, is_admin, is_active) = match parsed {
            Ok(p) => p,
            Err(why) => return Ok(Err(why)),
        };
        let institution = match row.get(5).map(str::trim).filter(|s| !s.is_empty()) {
            None if is_admin => None,
            None => return Ok(Err("a clinician without an institution".into())),
            Some(name) => match self.institution(name).await? {
                Ok(id) => Some(id),
                Err(why) => return Ok(Err(why)),
            },
        };
        let institution_id = institution.flatten();
        if let Some(id) = self.imported("user", &key).await? {
            let Some(u) = users::find_by_id(self.db, id).await? else {
                return Ok(Err(format!(
                    "imported before as account #{id}, which was deleted since"
                )));
            };
            self.report.users.existing += 1;
            self.users.insert(
                key,
                Some(UserTarget {
                    id: Some(u.id),
                    institution: u.institution_id.map(Some),
                }),
            );
            return Ok(Ok(()));
        }
        if users::find_by_username(self.db, &username).await?.is_some() {
            return Ok(Err(format!(
                "an account {username:?} exists on this server and was not imported from the \
                 2018 system; rename one of them (the user's evaluations are skipped too)"
            )));
        }
        self.report.users.new += 1;
        self.report.without_password.push(username.clone());
        let id = if self.opts.dry_run {
            None
        } else {
            // The MD5 password is not carried over; a random one nobody knows keeps the sign-in
            // path (and its timing) the same as for every account until an administrator's reset.
            let hash = self.passwords.hash(&crate::random::hex::<32>()).await?;
            let id = users::create(
                self.db,
                &users::NewUser {
                    username: &username,
                    password_hash: &hash,
                    first_name: &first,
                    last_name: &last,
                    institution_id,
                    is_admin,
                    is_active,
                },
            )
            .await?;
            self.remember("user", &key, id).await?;
            let role = if is_admin {
                "administrator"
            } else {
                "clinician"
            };
            audit::record(
                self.db,
                &actor(),
                Action::AccountCreated,
                &key,
                &format!(
                    "user #{id}, {role}, imported from the 2018 system; needs a one-time password"
                ),
            )
            .await?;
            Some(id)
        };
        self.users.insert(key, Some(UserTarget { id, institution }));
        Ok(Ok(()))
    }

    /// Imports one valid evaluation row and its log, if the folder has one.
    async fn evaluation(&mut self, e: &EvalRow, log: Option<LogFile>) -> RowResult {
        let user = match self.users.get(&e.username_key) {
            Some(Some(u)) => *u,
            Some(None) => {
                return Ok(Err(format!(
                    "its user {:?} was skipped (see the Users row above)",
                    e.username_key
                )));
            }
            None => return Ok(Err(format!("no user {:?} in Users", e.username_key))),
        };
        let Some(institution) = user.institution else {
            return Ok(Err(format!(
                "its user {:?} belongs to no institution",
                e.username_key
            )));
        };
        let checked = match &log {
            None => None,
            Some(file) => match logs::read(file) {
                Ok(c) => Some((file, c)),
                Err(why) => {
                    self.report.problem(
                        file.path.display().to_string(),
                        format!("{why}; the evaluation is imported without it"),
                    );
                    None
                }
            },
        };
        let uuid = derived_uuid(&e.patient_id, &e.at);
        if let Some(id) = uploads::id_by_uuid(self.db, &uuid).await? {
            self.report.evaluations.existing += 1;
            if let Some((file, c)) = checked {
                self.log_of_existing(id, file, c).await?;
            }
            return Ok(Ok(()));
        }
        self.report.evaluations.new += 1;
        self.report.new_discarded += usize::from(e.discarded);
        if checked.is_some() {
            self.report.raw_logs.new += 1;
        }
        if let (false, Some(user_id), Some(inst)) = (self.opts.dry_run, user.id, institution) {
            self.insert(e, &uuid, user_id, inst, checked).await?;
        }
        Ok(Ok(()))
    }

    /// A log for an evaluation imported before: stored if it has none yet.
    async fn log_of_existing(
        &mut self,
        id: i64,
        file: &LogFile,
        c: CheckedLog,
    ) -> anyhow::Result<()> {
        match crate::db::evaluations::raw_log_info(self.db, id).await? {
            Some(info) if info.sha256 == crate::db::evaluations::sha256_hex(&c.bytes) => {
                self.report.raw_logs.existing += 1;
            }
            Some(_) => self.report.problem(
                file.path.display().to_string(),
                format!("evaluation #{id} has a different raw log stored already; skipped"),
            ),
            None => {
                self.report.raw_logs.new += 1;
                if !self.opts.dry_run {
                    let mut tx = self.db.pool().begin().await?;
                    raw_logs::insert_bytes_as(&mut tx, id, &file.name, &c.bytes, Some(c.format))
                        .await?;
                    tx.commit().await?;
                }
            }
        }
        Ok(())
    }

    async fn insert(
        &self,
        e: &EvalRow,
        uuid: &str,
        user_id: i64,
        institution_id: i64,
        log: Option<(&LogFile, CheckedLog)>,
    ) -> anyhow::Result<()> {
        let offset = self.opts.utc_offset_min;
        let recorded_at = parse::to_utc_ms(&e.at, offset);
        // The time as the thesis wrote it, with the offset it was read in (RFC 3339).
        let date_time = format!(
            "{}{}{:02}:{:02}",
            parse::wall_clock_text(&e.at).replace(' ', "T"),
            if offset < 0 { '-' } else { '+' },
            offset.abs() / 60,
            offset.abs() % 60
        );
        let sql = format!(
            "INSERT INTO evaluations ({}, date_time, client_version) VALUES ({}) RETURNING id",
            *INSERT_COLUMNS,
            placeholders(1, INSERT_VALUES + 2)
        );
        let mut tx = self.db.pool().begin().await?;
        let mut q = sqlx::query_as(sqlx::AssertSqlSafe(sql))
            .bind(uuid)
            .bind(user_id)
            .bind(institution_id)
            .bind(&e.patient_id)
            .bind(recorded_at)
            .bind(e.limb.as_str())
            .bind(e.methodology.as_str());
        for v in e.measures.values() {
            q = q.bind(*v);
        }
        let (id,): (i64,) = q
            .bind(i64::from(e.discarded))
            .bind(now_ms())
            .bind(date_time)
            .bind("2018 system (imported)")
            .fetch_one(&mut *tx)
            .await?;
        if let Some((file, c)) = log {
            raw_logs::insert_bytes_as(&mut tx, id, &file.name, &c.bytes, Some(c.format)).await?;
        }
        tx.commit().await?;
        Ok(())
    }
}

/// Reads one `Evaluations` row.
fn evaluation_row(row: &SourceRow) -> Result<EvalRow, String> {
    if let Some(col) = row.not_text {
        return Err(format!("{col} is not UTF-8 text"));
    }
    let patient_id = parse::patient_id(row.get(0))?;
    let at = parse::date_time(row.get(1).unwrap_or_default())?;
    let measures = Measures::try_from_fn(|m: Measure| {
        let i = 2 + m.index();
        parse::maximum(m, EVALUATION_COLUMNS[i], row.get(i))
    })?;
    let limb = parse::limb(row.get(9))?;
    let methodology = parse::methodology(row.get(10))?;
    let discarded = parse::flag("discarded", row.get(11), false)?;
    let username_key = users::username_key(row.get(12).unwrap_or_default());
    if username_key.is_empty() {
        return Err("user_id is empty".into());
    }
    Ok(EvalRow {
        patient_id,
        at,
        measures,
        limb,
        methodology,
        discarded,
        username_key,
    })
}
