//! Shared helpers of the web tests: a real server on a random port with a fresh database
//! (SQLite file or a new PostgreSQL database), the library's browser-like HTTP client, fixtures.
#![allow(dead_code)]

use bioglove::config::Settings;
use bioglove::db::evaluations::{self, NewEvaluation};
use bioglove::db::{Db, institutions, users};
use bioglove::http_client::Client;
pub use bioglove::http_client::Response as Resp;
use bioglove::password::Passwords;
use bioglove::web::Application;
use std::path::PathBuf;

/// Which engine a test runs on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Engine {
    Sqlite,
    Postgres,
}

/// A running server and its database.
pub struct TestApp {
    pub base: String,
    pub db: Db,
    pub engine: Engine,
    /// The database URL (for command-line tests and a second server on the same database).
    pub url: String,
    sqlite_file: Option<PathBuf>,
    pg: Option<(String, String)>,
    server: tokio::task::JoinHandle<()>,
}

fn random_suffix() -> String {
    bioglove::random::hex::<6>()
}

/// The admin URL of the test PostgreSQL server, or `None` (with a loud message) when it is not
/// configured. In CI (`CI=true`) a missing server is a failure, not a skip.
pub fn pg_url() -> Option<String> {
    match std::env::var("BIOGLOVE_TEST_PG_URL") {
        Ok(u) if !u.is_empty() => Some(u),
        _ => {
            if std::env::var("CI").is_ok_and(|v| v == "true") {
                panic!("BIOGLOVE_TEST_PG_URL not set in CI: the PostgreSQL variants must run");
            }
            eprintln!("skipped: BIOGLOVE_TEST_PG_URL not set");
            None
        }
    }
}

/// Settings for tests: cheap argon2 (the hash format is the same), small pages.
pub fn test_settings(url: &str) -> Settings {
    let mut s = Settings::new("127.0.0.1:0".parse().unwrap(), url.to_owned());
    s.argon2_memory_kib = 256;
    s
}

impl TestApp {
    /// Starts a server on `engine`, or `None` when PostgreSQL is not configured.
    pub async fn spawn(engine: Engine) -> Option<TestApp> {
        Self::spawn_with(engine, |_| {}).await
    }

    /// Like [`TestApp::spawn`] with adjusted settings.
    pub async fn spawn_with(engine: Engine, adjust: impl FnOnce(&mut Settings)) -> Option<TestApp> {
        let (url, sqlite_file, pg) = match engine {
            Engine::Sqlite => {
                let file = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
                    .join(format!("web-{}.db", random_suffix()));
                (format!("sqlite://{}", file.display()), Some(file), None)
            }
            Engine::Postgres => {
                let admin = pg_url()?;
                let name = format!("bioglove_test_{}", random_suffix());
                sqlx::any::install_default_drivers();
                let mut conn = <sqlx::AnyConnection as sqlx::Connection>::connect(&admin)
                    .await
                    .expect("connect to the test PostgreSQL server");
                sqlx::query(sqlx::AssertSqlSafe(format!("CREATE DATABASE {name}")))
                    .execute(&mut conn)
                    .await
                    .expect("create test database");
                let base = admin
                    .rsplit_once('/')
                    .map(|(b, _)| b.to_owned())
                    .expect("database URL with a path");
                (format!("{base}/{name}"), None, Some((admin, name)))
            }
        };
        let mut settings = test_settings(&url);
        adjust(&mut settings);
        let db = Db::connect_with(&url, 5)
            .await
            .expect("open and migrate the test database");
        let app = Application::build_with_db(settings, db.clone())
            .await
            .expect("build the app");
        let base = format!("http://127.0.0.1:{}", app.port());
        let server = tokio::spawn(async move {
            let _ = app.run_until_stopped(false).await;
        });
        Some(TestApp {
            base,
            db,
            engine,
            url,
            sqlite_file,
            pg,
            server,
        })
    }

    /// Another app server on the same database, as a deployment with several would run (its
    /// own process state, the database's shared): its base URL. It stops with the test.
    pub async fn another_server(&self, adjust: impl FnOnce(&mut Settings)) -> String {
        let mut settings = test_settings(&self.url);
        adjust(&mut settings);
        let db = Db::connect_with(&self.url, 5)
            .await
            .expect("open the database");
        let app = Application::build_with_db(settings, db)
            .await
            .expect("build the second app");
        let base = format!("http://127.0.0.1:{}", app.port());
        tokio::spawn(async move {
            let _ = app.run_until_stopped(false).await;
        });
        base
    }

    /// A client without cookies.
    pub fn client(&self) -> TestClient {
        TestClient::new(&self.base)
    }

    /// Stops the server and removes the database.
    pub async fn finish(self) {
        self.server.abort();
        self.db.close().await;
        if let Some(f) = &self.sqlite_file {
            for suffix in ["", "-wal", "-shm"] {
                let _ = std::fs::remove_file(format!("{}{suffix}", f.display()));
            }
        }
        if let Some((admin, name)) = &self.pg
            && let Ok(mut conn) = <sqlx::AnyConnection as sqlx::Connection>::connect(admin).await
        {
            let _ = sqlx::query(sqlx::AssertSqlSafe(format!(
                "DROP DATABASE IF EXISTS {name} WITH (FORCE)"
            )))
            .execute(&mut conn)
            .await;
        }
    }
}

/// Checks on a response that tests share.
pub trait RespExt {
    /// Asserts a 303 to `to`.
    fn assert_redirect(&self, to: &str);
}

impl RespExt for Resp {
    #[track_caller]
    fn assert_redirect(&self, to: &str) {
        assert_eq!(
            self.status,
            303,
            "expected a redirect to {to}, got {} {}",
            self.status,
            head(&self.body, 300)
        );
        assert_eq!(self.location(), Some(to));
    }
}

/// The library's client ([`bioglove::http_client::Client`]); a failed connection fails the test.
/// Its `cookie` and `csrf` fields are reached through `Deref`.
pub struct TestClient(Client);

impl std::ops::Deref for TestClient {
    type Target = Client;
    fn deref(&self) -> &Client {
        &self.0
    }
}

impl std::ops::DerefMut for TestClient {
    fn deref_mut(&mut self) -> &mut Client {
        &mut self.0
    }
}

impl TestClient {
    pub fn new(base: &str) -> TestClient {
        TestClient(Client::new(base))
    }

    pub async fn request(
        &mut self,
        method: &str,
        path: &str,
        headers: &[(&str, &str)],
        body: Option<(String, &str)>,
    ) -> Resp {
        self.0
            .request(method, path, headers, body)
            .await
            .expect("HTTP request")
    }

    pub async fn get(&mut self, path: &str) -> Resp {
        self.0.get(path).await.expect("HTTP request")
    }

    pub async fn get_htmx(&mut self, path: &str) -> Resp {
        self.0.get_htmx(path).await.expect("HTTP request")
    }

    pub async fn ensure_csrf(&mut self) -> String {
        self.0.ensure_csrf().await.expect("a CSRF token")
    }

    pub async fn post(&mut self, path: &str, fields: &[(&str, &str)]) -> Resp {
        self.0.post(path, fields).await.expect("HTTP request")
    }

    pub async fn post_raw(&mut self, path: &str, fields: &[(&str, &str)]) -> Resp {
        self.0.post_raw(path, fields).await.expect("HTTP request")
    }

    pub async fn post_htmx(&mut self, path: &str, fields: &[(&str, &str)]) -> Resp {
        self.0.post_htmx(path, fields).await.expect("HTTP request")
    }

    pub async fn sign_in(&mut self, username: &str, password: &str) -> Resp {
        self.0
            .sign_in(username, password)
            .await
            .expect("HTTP request")
    }
}

/// Password of every fixture account.
pub const PW: &str = "fixture password 1";

/// Two institutions, their users and evaluations.
pub struct Fixture {
    pub inst_a: i64,
    pub inst_b: i64,
    pub admin: i64,
    pub a1: i64,
    pub a2: i64,
    pub b1: i64,
    pub pending: i64,
    /// Evaluations of a1 (the first has a raw log).
    pub eval_a1: Vec<i64>,
    /// Evaluations of a2.
    pub eval_a2: Vec<i64>,
    /// Evaluations of b1 (the first has a raw log).
    pub eval_b1: Vec<i64>,
}

pub const RAW_LOG: &[u8] = b"# bioglove raw log v1\n*0.01;0.02;0.98;0.1;0.2;0.3;100;200;300#\n";

pub async fn add_user(
    db: &Db,
    username: &str,
    inst: Option<i64>,
    admin: bool,
    active: bool,
) -> i64 {
    let hash = Passwords::new(256).unwrap().hash(PW).await.unwrap();
    users::create(
        db,
        &users::NewUser {
            username,
            password_hash: &hash,
            first_name: "Test",
            last_name: username,
            institution_id: inst,
            is_admin: admin,
            is_active: active,
        },
    )
    .await
    .unwrap()
}

pub async fn add_evaluation(
    db: &Db,
    user: i64,
    patient: &str,
    at_ms: i64,
    limb: &str,
    flexion: f64,
    raw: bool,
) -> i64 {
    evaluations::insert(
        db,
        &NewEvaluation {
            client_uuid: uuid::Uuid::new_v4().to_string(),
            user_id: user,
            patient_id: patient.to_owned(),
            recorded_at: at_ms,
            limb: limb.parse().expect("left or right"),
            methodology: bioglove::domain::Methodology::Active,
            measures: [
                Some(flexion),
                Some(60.0),
                Some(80.0),
                Some(85.0),
                Some(20.0),
                None,
                None,
            ]
            .into(),
            raw_log: raw.then(|| (format!("{patient} 14122026 101500"), RAW_LOG.to_vec())),
        },
    )
    .await
    .unwrap()
}

impl Fixture {
    pub async fn seed(db: &Db) -> Fixture {
        let inst_a = institutions::create(db, "Hospital A").await.unwrap();
        let inst_b = institutions::create(db, "Hospital B").await.unwrap();
        let admin = add_user(db, "admin", None, true, true).await;
        let a1 = add_user(db, "a1", Some(inst_a), false, true).await;
        let a2 = add_user(db, "a2", Some(inst_a), false, true).await;
        let b1 = add_user(db, "b1", Some(inst_b), false, true).await;
        let pending = add_user(db, "pending", Some(inst_a), false, false).await;
        let t0 = 1_765_000_000_000;
        let mut eval_a1 = vec![];
        let mut eval_a2 = vec![];
        let mut eval_b1 = vec![];
        for i in 0..3 {
            eval_a1.push(
                add_evaluation(
                    db,
                    a1,
                    &format!("A1-PAT-{i}"),
                    t0 + i * 60_000,
                    "left",
                    50.0 + i as f64,
                    i == 0,
                )
                .await,
            );
            eval_a2.push(
                add_evaluation(
                    db,
                    a2,
                    &format!("A2-PAT-{i}"),
                    t0 + 1_000 + i * 60_000,
                    "right",
                    70.0 + i as f64,
                    false,
                )
                .await,
            );
            eval_b1.push(
                add_evaluation(
                    db,
                    b1,
                    &format!("B1-PAT-{i}"),
                    t0 + 2_000 + i * 60_000,
                    "left",
                    40.0,
                    i == 0,
                )
                .await,
            );
        }
        Fixture {
            inst_a,
            inst_b,
            admin,
            a1,
            a2,
            b1,
            pending,
            eval_a1,
            eval_a2,
            eval_b1,
        }
    }
}

/// Defines `mod $name { sqlite, postgres }` running `$scenario(app)` on both engines.
#[macro_export]
/// `on_both_engines!(name, scenario)`, or `on_both_engines!(name, scenario, |s| …)` with the
/// settings adjusted for both servers.
macro_rules! on_both_engines {
    ($name:ident, $scenario:path) => {
        $crate::on_both_engines!($name, $scenario, |_| {});
    };
    ($name:ident, $scenario:path, $adjust:expr) => {
        mod $name {
            use super::*;
            #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
            async fn sqlite() {
                let app =
                    $crate::common::TestApp::spawn_with($crate::common::Engine::Sqlite, $adjust)
                        .await
                        .unwrap();
                $scenario(&app).await;
                app.finish().await;
            }
            #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
            async fn postgres() {
                let Some(app) =
                    $crate::common::TestApp::spawn_with($crate::common::Engine::Postgres, $adjust)
                        .await
                else {
                    return;
                };
                $scenario(&app).await;
                app.finish().await;
            }
        }
    };
}

/// The one-time password shown on the admin's reset page.
pub fn one_time_password(page: &str) -> String {
    page.split("id=\"one-time-password\">")
        .nth(1)
        .and_then(|s| s.split('<').next())
        .expect("the reset page shows a one-time password")
        .to_owned()
}

/// At most the first `max_bytes` of `s`, cut at a character boundary (for assertion messages).
pub fn head(s: &str, max_bytes: usize) -> &str {
    let mut end = s.len().min(max_bytes);
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    s.get(..end).unwrap_or_default()
}

/// Plants quality marks on a stored evaluation, in the columns an upload with them fills.
pub async fn set_quality(db: &Db, id: i64, q: &bioglove_wire::Quality) {
    sqlx::query(
        "UPDATE evaluations SET quality_field_rejected_share = $1, \
         quality_relative_heading_held_share = $2, quality_frames_dropped = $3, \
         quality_frames_dropped_share = $4, quality_mounting_calibrated = $5, \
         quality_heading_held_share = $6, quality_angle_uncertainty_deg = $7, \
         quality_relative_heading_unconfirmed_share = $8, \
         quality_accelerometer_offset_share = $9, quality_glove_checked = $10 WHERE id = $11",
    )
    .bind(q.field_rejected_share)
    .bind(q.relative_heading_held_share)
    .bind(q.frames_dropped as i64)
    .bind(q.frames_dropped_share)
    .bind(i64::from(q.mounting_calibrated))
    .bind(q.heading_held_share)
    .bind(q.angle_uncertainty_deg)
    .bind(q.relative_heading_unconfirmed_share)
    .bind(q.accelerometer_offset_share)
    .bind(q.glove_checked.map(i64::from))
    .bind(id)
    .execute(db.pool())
    .await
    .unwrap();
}

/// Marks of a clean, calibrated recording with the given uncertainty.
pub fn clean_quality(angle_uncertainty_deg: f64) -> bioglove_wire::Quality {
    bioglove_wire::Quality {
        field_rejected_share: 0.02,
        relative_heading_held_share: 0.0,
        relative_heading_unconfirmed_share: Some(0.0),
        accelerometer_offset_share: Some(0.0),
        frames_dropped: 2,
        frames_dropped_share: 0.0008,
        mounting_calibrated: true,
        heading_held_share: 0.0,
        angle_uncertainty_deg,
        glove_checked: Some(true),
    }
}

/// Attaches the simulator's raw log of `scenario` (one the core can replay, so the pages chart
/// it) to a stored evaluation without one.
pub async fn attach_sim_raw_log(db: &Db, id: i64, scenario: &str) {
    let sim = bioglove_sim::simulate(
        &bioglove_sim::Scenario::by_name(scenario).expect("a scenario"),
        &bioglove_sim::SimConfig::ideal(2),
    )
    .unwrap();
    let mut conn = db.pool().acquire().await.unwrap();
    bioglove::db::raw_logs::insert_bytes(&mut conn, id, "SIM 14122026 101500", &sim.raw_log())
        .await
        .unwrap();
}
