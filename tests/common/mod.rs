//! Shared helpers of the web tests: a real server on a random port with a fresh database
//! (SQLite file or a new PostgreSQL database), a small cookie-keeping HTTP client, fixtures.
#![allow(dead_code)]

use bioglove::db::evaluations::{self, NewEvaluation};
use bioglove::db::{Db, institutions, users};
use bioglove::web::password::Passwords;
use bioglove::web::{Application, Settings};
use bytes::Bytes;
use http_body_util::{BodyExt, Full};
use hyper_util::client::legacy::Client as HyperClient;
use hyper_util::client::legacy::connect::HttpConnector;
use hyper_util::rt::TokioExecutor;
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
    sqlite_file: Option<PathBuf>,
    pg: Option<(String, String)>,
    server: tokio::task::JoinHandle<()>,
}

fn random_suffix() -> String {
    bioglove::web::password::random_hex::<6>()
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
            sqlite_file,
            pg,
            server,
        })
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

/// One response, body read in full.
#[derive(Debug)]
pub struct Resp {
    pub status: u16,
    pub headers: hyper::HeaderMap,
    pub body: String,
    pub bytes: Bytes,
}

impl Resp {
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers.get(name).and_then(|v| v.to_str().ok())
    }

    pub fn location(&self) -> Option<&str> {
        self.header("location")
    }

    /// Asserts a 303 to `to`.
    #[track_caller]
    pub fn assert_redirect(&self, to: &str) {
        assert_eq!(
            self.status,
            303,
            "expected a redirect to {to}, got {} {}",
            self.status,
            &self.body[..self.body.len().min(300)]
        );
        assert_eq!(self.location(), Some(to));
    }

    /// Number of occurrences of `needle` in the body.
    pub fn count(&self, needle: &str) -> usize {
        self.body.matches(needle).count()
    }
}

/// A browser-like client: keeps the session cookie and the latest CSRF token.
pub struct TestClient {
    base: String,
    http: HyperClient<HttpConnector, Full<Bytes>>,
    pub cookie: Option<String>,
    pub csrf: Option<String>,
}

/// The CSRF token in a page (hidden field or the htmx header attribute).
pub fn csrf_in(html: &str) -> Option<String> {
    let after = html
        .split("name=\"csrf\" value=\"")
        .nth(1)
        .or_else(|| html.split("\"X-CSRF-Token\": \"").nth(1))?;
    Some(after.split('"').next()?.to_owned())
}

impl TestClient {
    pub fn new(base: &str) -> TestClient {
        TestClient {
            base: base.to_owned(),
            http: HyperClient::builder(TokioExecutor::new()).build_http(),
            cookie: None,
            csrf: None,
        }
    }

    pub async fn request(
        &mut self,
        method: &str,
        path: &str,
        headers: &[(&str, &str)],
        body: Option<(String, &str)>,
    ) -> Resp {
        let mut b = hyper::Request::builder()
            .method(method)
            .uri(format!("{}{path}", self.base));
        if let Some(c) = &self.cookie {
            b = b.header("cookie", c);
        }
        for (k, v) in headers {
            b = b.header(*k, *v);
        }
        let req = match body {
            Some((data, ctype)) => b
                .header("content-type", ctype)
                .body(Full::new(Bytes::from(data)))
                .unwrap(),
            None => b.body(Full::new(Bytes::new())).unwrap(),
        };
        let resp = self.http.request(req).await.expect("HTTP request");
        let status = resp.status().as_u16();
        let headers = resp.headers().clone();
        for sc in headers.get_all("set-cookie") {
            let sc = sc.to_str().unwrap_or_default();
            let pair = sc.split(';').next().unwrap_or_default();
            if sc.contains("Max-Age=0") || pair.ends_with('=') {
                self.cookie = None;
            } else {
                self.cookie = Some(pair.to_owned());
            }
        }
        let bytes = resp.into_body().collect().await.expect("body").to_bytes();
        let body = String::from_utf8_lossy(&bytes).into_owned();
        if let Some(t) = csrf_in(&body) {
            self.csrf = Some(t);
        }
        Resp {
            status,
            headers,
            body,
            bytes,
        }
    }

    pub async fn get(&mut self, path: &str) -> Resp {
        self.request("GET", path, &[], None).await
    }

    pub async fn get_htmx(&mut self, path: &str) -> Resp {
        self.request("GET", path, &[("hx-request", "true")], None)
            .await
    }

    /// Makes sure the client has a session with a CSRF token (as a browser that opened a page).
    pub async fn ensure_csrf(&mut self) -> String {
        if self.csrf.is_none() {
            self.get("/sign-in").await;
        }
        self.csrf.clone().expect("a CSRF token on the sign-in page")
    }

    /// Posts a form with the session's CSRF token added.
    pub async fn post(&mut self, path: &str, fields: &[(&str, &str)]) -> Resp {
        let token = self.ensure_csrf().await;
        let mut all: Vec<(&str, &str)> = vec![("csrf", &token)];
        all.extend_from_slice(fields);
        self.post_raw(path, &all).await
    }

    /// Posts a form exactly as given (no CSRF token added).
    pub async fn post_raw(&mut self, path: &str, fields: &[(&str, &str)]) -> Resp {
        let body = form_urlencoded::Serializer::new(String::new())
            .extend_pairs(fields)
            .finish();
        self.request(
            "POST",
            path,
            &[],
            Some((body, "application/x-www-form-urlencoded")),
        )
        .await
    }

    /// Posts like htmx does: token in the header, form fields in the body.
    pub async fn post_htmx(&mut self, path: &str, fields: &[(&str, &str)]) -> Resp {
        let token = self.ensure_csrf().await;
        let body = form_urlencoded::Serializer::new(String::new())
            .extend_pairs(fields)
            .finish();
        self.request(
            "POST",
            path,
            &[("hx-request", "true"), ("x-csrf-token", &token)],
            Some((body, "application/x-www-form-urlencoded")),
        )
        .await
    }

    /// Signs in; returns the response of the POST.
    pub async fn sign_in(&mut self, username: &str, password: &str) -> Resp {
        self.get("/sign-in").await;
        let r = self
            .post(
                "/sign-in",
                &[("username", username), ("password", password)],
            )
            .await;
        // Like a browser, open the page it leads to: the CSRF token rotates at sign-in.
        let mut next = r.location().map(str::to_owned);
        for _ in 0..3 {
            let Some(to) = next.take() else { break };
            let page = self.get(&to).await;
            next = page.location().map(str::to_owned);
        }
        r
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
macro_rules! on_both_engines {
    ($name:ident, $scenario:path) => {
        mod $name {
            use super::*;
            #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
            async fn sqlite() {
                let app = $crate::common::TestApp::spawn($crate::common::Engine::Sqlite)
                    .await
                    .unwrap();
                $scenario(&app).await;
                app.finish().await;
            }
            #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
            async fn postgres() {
                let Some(app) =
                    $crate::common::TestApp::spawn($crate::common::Engine::Postgres).await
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
