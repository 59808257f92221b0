//! `bioglove import thesis` on a database and log folder shaped like the 2018 system's (built
//! here), with damaged rows, a log without an evaluation, a dry run and a second run; then the
//! imported accounts get a one-time password through the admin page.

use crate::common::*;
use sqlx::Row as _;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The thesis's relational model (SPEC §7), as the 2018 app created it.
const THESIS_SCHEMA: &str = "
CREATE TABLE Institutions (name TEXT PRIMARY KEY);
CREATE TABLE Users (id TEXT PRIMARY KEY, password TEXT, first_name TEXT, last_name TEXT,
    is_admin INTEGER, is_active INTEGER, institution TEXT REFERENCES Institutions (name));
CREATE TABLE Evaluations (patient_id TEXT, date_time TEXT, max_flexion REAL, max_extension REAL,
    max_pronation REAL, max_supination REAL, max_radialDeviation REAL, max_ulnarDeviation REAL,
    max_wristRigidityImprovement REAL, limb TEXT, methodology TEXT, discarded INTEGER,
    user_id TEXT REFERENCES Users (id), PRIMARY KEY (patient_id, date_time));
";

/// A thesis raw log: the app's lines, `*ax;…;mz#roll;pitch;yaw#`.
const GOOD_LOG: &str = "*0.0100;-0.0200;0.9800;1.50;0.00;-2.25;210.50;-35.00;410.25#12.1000;-3.4000;95.0000#\n\
+0.0000;0.0000;1.0000;0.00;0.00;0.00;100.00;200.00;300.00#1.0000;2.0000;3.0000#\n";

async fn build_thesis_site(dir: &Path) -> (PathBuf, PathBuf) {
    let db_path = dir.join("bioglove2018.db");
    let logs = dir.join("files");
    std::fs::create_dir_all(&logs).unwrap();
    let opts = sqlx::sqlite::SqliteConnectOptions::new()
        .filename(&db_path)
        .create_if_missing(true)
        // As the 2018 app ran SQLite: foreign keys not enforced (so `Rui` for `rui` got in).
        .foreign_keys(false);
    let pool = sqlx::SqlitePool::connect_with(opts).await.unwrap();
    for stmt in THESIS_SCHEMA.split(';').filter(|s| !s.trim().is_empty()) {
        sqlx::query(sqlx::AssertSqlSafe(stmt.to_owned()))
            .execute(&pool)
            .await
            .unwrap();
    }
    let md5 = "5f4dcc3b5aa765d61d8327deb882cf99";
    for name in ["Hospital de São João", "Clínica Norte"] {
        sqlx::query("INSERT INTO Institutions VALUES (?)")
            .bind(name)
            .execute(&pool)
            .await
            .unwrap();
    }
    /// id, first name, last name, is_admin, is_active, institution.
    type UserRow<'a> = (&'a str, &'a str, &'a str, i64, i64, Option<&'a str>);
    let users: [UserRow; 4] = [
        ("ana", "Ana", "Costa", 0, 1, Some("Hospital de São João")),
        ("rui", "Rui", "Lopes", 0, 0, Some("Clínica Norte")),
        // Exists on the new server already (not imported): reported, not merged.
        ("boss", "Old", "Boss", 1, 1, None),
        // Not a username the new system takes.
        ("bad user!", "X", "Y", 0, 1, Some("Clínica Norte")),
    ];
    for (id, first, last, admin, active, inst) in users {
        sqlx::query("INSERT INTO Users VALUES (?, ?, ?, ?, ?, ?, ?)")
            .bind(id)
            .bind(md5)
            .bind(first)
            .bind(last)
            .bind(admin)
            .bind(active)
            .bind(inst)
            .execute(&pool)
            .await
            .unwrap();
    }
    // (patient, date_time, flexion as text so a damaged one can be planted, limb, method,
    // discarded, user)
    type EvalRow<'a> = (&'a str, &'a str, &'a str, &'a str, &'a str, i64, &'a str);
    let evals: [EvalRow; 6] = [
        (
            "P-001",
            "2018-06-25 09:05:07",
            "62.5",
            "Left",
            "ACTIVE",
            0,
            "ana",
        ),
        (
            "P-001",
            "2018-07-02T10:00:00",
            "58",
            "right",
            "Passive",
            1,
            "ana",
        ),
        (
            "P-002",
            "03082018 111213",
            "40",
            "LEFT",
            "passive",
            0,
            "Rui",
        ),
        (
            "P-003",
            "31/02/2018 10:00",
            "50",
            "left",
            "active",
            0,
            "ana",
        ),
        (
            "P-004",
            "2018-09-01 08:00:00",
            "abc",
            "left",
            "active",
            0,
            "ana",
        ),
        (
            "P-005",
            "2018-09-02 08:00:00",
            "50",
            "left",
            "active",
            0,
            "bad user!",
        ),
    ];
    for (p, at, flex, limb, method, discarded, user) in evals {
        sqlx::query(
            "INSERT INTO Evaluations VALUES (?, ?, ?, 60, 80, 85, 20, 30, NULL, ?, ?, ?, ?)",
        )
        .bind(p)
        .bind(at)
        .bind(flex)
        .bind(limb)
        .bind(method)
        .bind(discarded)
        .bind(user)
        .execute(&pool)
        .await
        .unwrap();
    }
    pool.close().await;
    std::fs::write(logs.join("P-001 25062018 090507"), GOOD_LOG).unwrap();
    // Damaged at line 2: the evaluation comes in without it.
    std::fs::write(
        logs.join("P-001 02072018 100000.txt"),
        "*0.0100;-0.0200;0.9800;1.50;0.00;-2.25;210.50;-35.00;410.25#12.1;-3.4;95.0#\n*garbage#\n",
    )
    .unwrap();
    // No evaluation has it.
    std::fs::write(logs.join("P-999 01012018 000000"), GOOD_LOG).unwrap();
    // Not a log name.
    std::fs::write(logs.join("notes.txt"), "hello").unwrap();
    (db_path, logs)
}

fn import(url: &str, db: &Path, logs: &Path, extra: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_bioglove"))
        .args(["import", "thesis", "--database"])
        .arg(db)
        .arg("--logs")
        .arg(logs)
        .args(["--utc-offset", "+01:00"])
        .args(extra)
        .env("BIOGLOVE_DATABASE_URL", url)
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.code().unwrap_or(-1), text)
}

async fn count(app: &TestApp, table: &str) -> i64 {
    sqlx::query(sqlx::AssertSqlSafe(format!("SELECT COUNT(*) FROM {table}")))
        .fetch_one(app.db.pool())
        .await
        .unwrap()
        .get::<i64, _>(0)
}

async fn import_a_thesis_site(app: &TestApp) {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("thesis-{}", bioglove::random::hex::<6>()));
    let (old, logs) = build_thesis_site(&dir).await;
    let boss = add_user(&app.db, "boss", None, true, true).await;

    // A dry run reports and writes nothing.
    let (code, dry) = import(&app.url, &old, &logs, &["--dry-run"]);
    assert_eq!(code, 2, "{dry}");
    assert!(dry.contains("Dry run"), "{dry}");
    assert!(dry.contains("evaluations   3 to import"), "{dry}");
    assert_eq!(count(app, "evaluations").await, 0);
    assert_eq!(count(app, "users").await, 1);
    assert_eq!(count(app, "institutions").await, 0);

    let (code, first) = import(&app.url, &old, &logs, &[]);
    assert_eq!(code, 2, "something was skipped: {first}");
    for expected in [
        "institutions  2 imported, 0 there already",
        "users         2 imported, 0 there already",
        "evaluations   3 imported, 0 there already (1 of the new ones discarded)",
        "raw logs      1 imported, 0 there already",
        "Users rowid 3: an account \"boss\" exists on this server",
        "Users rowid 4: user id \"bad user!\"",
        "Evaluations rowid 4: date_time \"31/02/2018 10:00\"",
        "Evaluations rowid 5: max_flexion \"abc\" is not a number",
        "Evaluations rowid 6: its user \"bad user!\" was skipped",
        "P-001 02072018 100000.txt: damaged raw log: line 2",
        "P-999 01012018 000000: no evaluation of patient P-999 at 2018-01-01 00:00:00",
        "notes.txt: the name is not `patientID ddmmyyyy hhmmss`",
        "ana, rui",
    ] {
        assert!(
            first.contains(expected),
            "missing {expected:?} in:\n{first}"
        );
    }
    // The dry run announced the same.
    assert!(
        dry.contains("evaluations   3 to import, 0 there already (1 of the new ones discarded)")
    );
    assert_eq!(count(app, "evaluations").await, 3);
    assert_eq!(count(app, "raw_logs").await, 1);

    let rows = sqlx::query(
        "SELECT e.patient_id, e.recorded_at, e.limb, e.methodology, e.discarded, e.max_flexion, \
         e.max_rigidity_improvement, u.username, i.name AS inst, r.file_name, r.format \
         FROM evaluations e JOIN users u ON u.id = e.user_id JOIN institutions i ON i.id = e.institution_id \
         LEFT JOIN raw_logs r ON r.evaluation_id = e.id ORDER BY e.recorded_at",
    )
    .fetch_all(app.db.pool())
    .await
    .unwrap();
    let first_eval = &rows[0];
    assert_eq!(first_eval.get::<String, _>("patient_id"), "P-001");
    // 09:05:07 at UTC+01:00.
    assert_eq!(first_eval.get::<i64, _>("recorded_at"), 1_529_913_907_000);
    assert_eq!(first_eval.get::<String, _>("limb"), "left");
    assert_eq!(first_eval.get::<String, _>("methodology"), "active");
    assert_eq!(first_eval.get::<i64, _>("discarded"), 0);
    assert_eq!(first_eval.get::<f64, _>("max_flexion"), 62.5);
    assert_eq!(
        first_eval.get::<Option<f64>, _>("max_rigidity_improvement"),
        None
    );
    assert_eq!(first_eval.get::<String, _>("inst"), "Hospital de São João");
    assert_eq!(
        first_eval.get::<Option<String>, _>("file_name").as_deref(),
        Some("P-001 25062018 090507")
    );
    assert_eq!(
        first_eval.get::<Option<String>, _>("format").as_deref(),
        Some("thesis")
    );
    assert_eq!(rows[1].get::<i64, _>("discarded"), 1);
    assert_eq!(rows[1].get::<Option<String>, _>("file_name"), None);
    assert_eq!(rows[2].get::<String, _>("username"), "rui");
    assert_eq!(rows[2].get::<String, _>("inst"), "Clínica Norte");

    // The second run imports nothing twice and reports the same skipped rows.
    let (code, second) = import(&app.url, &old, &logs, &[]);
    assert_eq!(code, 2);
    for expected in [
        "institutions  0 imported, 2 there already",
        "users         0 imported, 2 there already",
        "evaluations   0 imported, 3 there already",
        "raw logs      0 imported, 1 there already",
        "Evaluations rowid 5",
    ] {
        assert!(
            second.contains(expected),
            "missing {expected:?} in:\n{second}"
        );
    }
    assert_eq!(count(app, "evaluations").await, 3);
    assert_eq!(count(app, "users").await, 3);
    assert_eq!(count(app, "raw_logs").await, 1);

    // The MD5 passwords are not carried over: nothing signs in until an administrator's reset.
    let mut ana = app.client();
    assert_eq!(ana.sign_in("ana", "password").await.status, 401);
    let ana_id = bioglove::db::users::find_by_username(&app.db, "ana")
        .await
        .unwrap()
        .unwrap();
    assert!(ana_id.is_active && !ana_id.is_admin);
    let mut admin = app.client();
    admin.sign_in("boss", PW).await;
    let r = admin
        .post(&format!("/admin/users/{}/reset-password", ana_id.id), &[])
        .await;
    let otp = one_time_password(&r.body);
    ana.sign_in("ana", &otp)
        .await
        .assert_redirect("/account/password");
    // The inactive thesis account stays inactive.
    let rui = bioglove::db::users::find_by_username(&app.db, "rui")
        .await
        .unwrap()
        .unwrap();
    assert!(!rui.is_active);
    // The imported evaluations are on the administrator's table, discarded one included.
    let table = admin.get("/admin/evaluations").await;
    assert!(
        table.body.contains("3 evaluations"),
        "{}",
        head(&table.body, 500)
    );
    let _ = boss;
    let _ = std::fs::remove_dir_all(&dir);
}
crate::on_both_engines!(import_a_thesis_site_both, import_a_thesis_site);

#[test]
fn a_file_that_is_not_a_thesis_database_is_refused_before_anything_is_written() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("thesis-bad-{}", bioglove::random::hex::<6>()));
    std::fs::create_dir_all(&dir).unwrap();
    let not_db = dir.join("old.db");
    std::fs::write(&not_db, "not a database").unwrap();
    let target = dir.join("target.db");
    let url = format!("sqlite://{}", target.display());
    let (code, out) = import(&url, &not_db, &dir, &[]);
    assert_eq!(code, 1, "{out}");
    assert!(out.contains("old.db"), "{out}");
    assert!(!target.exists(), "the target was not touched");
    let (code, out) = import(&url, &dir.join("missing.db"), &dir, &[]);
    assert_eq!(code, 1);
    assert!(out.contains("no such file"), "{out}");
    let _ = std::fs::remove_dir_all(&dir);
}
