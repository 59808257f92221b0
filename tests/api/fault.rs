//! The real server killed (SIGKILL) in the middle of a raw-log upload, restarted, the client
//! retries: the evaluation and its log are there exactly once and intact.

use crate::client::*;
use crate::common::*;
use std::process::{Child, Command, Stdio};
use std::time::Duration;
use tokio::io::AsyncWriteExt as _;

struct Server {
    child: Child,
    base: String,
}

impl Server {
    async fn start(url: &str) -> Server {
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let mut child = Command::new(env!("CARGO_BIN_EXE_bioglove"))
            .args([
                "serve",
                "--bind",
                &format!("127.0.0.1:{port}"),
                "--database-url",
                url,
            ])
            .env("BIOGLOVE_LOG", "warn")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start bioglove serve");
        let base = format!("http://127.0.0.1:{port}");
        let api = Api::new(&base);
        for _ in 0..300 {
            if tokio::time::timeout(Duration::from_millis(500), api.is_up("/health"))
                .await
                .unwrap_or(false)
            {
                return Server { child, base };
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        let _ = child.kill();
        let _ = child.wait();
        panic!("the server did not come up");
    }

    fn kill(mut self) {
        // std's kill is SIGKILL on Unix: no shutdown code runs.
        self.child.kill().unwrap();
        self.child.wait().unwrap();
    }
}

/// A database for the real binary: a SQLite file, or a fresh PostgreSQL database.
async fn database(engine: Engine) -> Option<(String, Option<(String, String)>)> {
    let suffix = bioglove::random::hex::<6>();
    match engine {
        Engine::Sqlite => {
            let file = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
                .join(format!("fault-{suffix}.db"));
            Some((format!("sqlite://{}", file.display()), None))
        }
        Engine::Postgres => {
            let admin = pg_url()?;
            let name = format!("bioglove_fault_{suffix}");
            sqlx::any::install_default_drivers();
            let mut conn = <sqlx::AnyConnection as sqlx::Connection>::connect(&admin)
                .await
                .unwrap();
            sqlx::query(sqlx::AssertSqlSafe(format!("CREATE DATABASE {name}")))
                .execute(&mut conn)
                .await
                .unwrap();
            let base = admin.rsplit_once('/').unwrap().0.to_owned();
            Some((format!("{base}/{name}"), Some((admin, name))))
        }
    }
}

async fn killed_mid_upload(engine: Engine) {
    let Some((url, pg)) = database(engine).await else {
        return;
    };
    let db = bioglove::db::Db::connect_with(&url, 2).await.unwrap();
    let inst = bioglove::db::institutions::create(&db, "Hospital F")
        .await
        .unwrap();
    let user = add_user(&db, "surgeon", Some(inst), false, true).await;
    let (token, _) = bioglove::db::tokens::create(
        &db,
        &bioglove::db::tokens::NewToken {
            user_id: user,
            auth_epoch: 0,
            lifetime_ms: 3_600_000,
            user_agent: "fault test",
            ip: "127.0.0.1",
        },
    )
    .await
    .unwrap();

    let server = Server::start(&url).await;
    let mut api = Api::new(&server.base);
    api.token = Some(token.clone());
    let up = upload("P-FAULT");
    let uuid = up["uuid"].as_str().unwrap().to_owned();
    assert_eq!(
        api.json("POST", "/api/v1/evaluations", &up).await.status,
        201
    );
    let log = raw_log(30_000, 9);
    let gz = gzip(&log);

    // Half of the body, then the server dies.
    let addr = server.base.trim_start_matches("http://").to_owned();
    let mut tcp = tokio::net::TcpStream::connect(&addr).await.unwrap();
    let head = format!(
        "PUT /api/v1/evaluations/{uuid}/raw-log HTTP/1.1\r\nHost: {addr}\r\nAuthorization: Bearer {token}\r\n\
         Content-Type: text/plain\r\nContent-Encoding: gzip\r\nContent-Length: {}\r\n\r\n",
        gz.len()
    );
    tcp.write_all(head.as_bytes()).await.unwrap();
    tcp.write_all(&gz[..gz.len() / 2]).await.unwrap();
    tcp.flush().await.unwrap();
    tokio::time::sleep(Duration::from_millis(500)).await;
    server.kill();
    drop(tcp);
    let (logs,): (i64,) = sqlx::query_as("SELECT COUNT(*) FROM raw_logs")
        .fetch_one(db.pool())
        .await
        .unwrap();
    assert_eq!(logs, 0, "nothing of the interrupted upload is stored");

    // Restarted, the client retries both steps.
    let server = Server::start(&url).await;
    let mut api = Api::new(&server.base);
    api.token = Some(token);
    let again = api.json("POST", "/api/v1/evaluations", &up).await;
    assert_eq!(
        again.status, 200,
        "the evaluation was stored before the kill"
    );
    let r = api
        .put_log(
            &uuid,
            gz.clone(),
            &[
                ("content-encoding", "gzip"),
                ("content-digest", &content_digest(&gz)),
            ],
        )
        .await;
    assert_eq!(r.status, 201, "{}", String::from_utf8_lossy(&r.bytes));
    assert_eq!(
        api.put_log(&uuid, gz.clone(), &[("content-encoding", "gzip")])
            .await
            .status,
        200
    );
    let back = api
        .get(&format!("/api/v1/evaluations/{uuid}/raw-log"))
        .await;
    assert_eq!(back.status, 200);
    assert!(back.bytes.as_ref() == &log[..], "the log is intact");
    let (evals, logs): (i64, i64) = sqlx::query_as(
        "SELECT (SELECT COUNT(*) FROM evaluations WHERE client_uuid = $1), (SELECT COUNT(*) FROM raw_logs)",
    )
    .bind(&uuid)
    .fetch_one(db.pool())
    .await
    .unwrap();
    assert_eq!((evals, logs), (1, 1), "exactly once");
    server.kill();
    db.close().await;
    match pg {
        Some((admin, name)) => {
            if let Ok(mut conn) = <sqlx::AnyConnection as sqlx::Connection>::connect(&admin).await {
                let _ = sqlx::query(sqlx::AssertSqlSafe(format!(
                    "DROP DATABASE IF EXISTS {name} WITH (FORCE)"
                )))
                .execute(&mut conn)
                .await;
            }
        }
        None => {
            let file = url.trim_start_matches("sqlite://");
            for suffix in ["", "-wal", "-shm"] {
                let _ = std::fs::remove_file(format!("{file}{suffix}"));
            }
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn killed_mid_upload_sqlite() {
    killed_mid_upload(Engine::Sqlite).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn killed_mid_upload_postgres() {
    killed_mid_upload(Engine::Postgres).await;
}
