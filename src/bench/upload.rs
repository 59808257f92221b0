//! `bioglove bench upload`: evaluations with 1 MB raw logs uploaded through the REST API by many
//! concurrent clients over real HTTP, on SQLite or PostgreSQL. Prints uploads per second and the
//! latency percentiles, then checks in the database that nothing was lost or stored twice.
//!
//! Without `--rate` every client uploads as fast as it can (the most the server takes); with
//! `--rate N` uploads are started on a fixed schedule of N per second in total, and a latency
//! counts from the scheduled start, so time spent waiting for a busy server is counted too.

use crate::config::Settings;
use crate::db::{Db, institutions, users};
use crate::password::Passwords;
use crate::random::hex as random_hex;
use crate::web::Application;
use anyhow::{Context as _, bail, ensure};
use bytes::Bytes;
use clap::Args;
use http_body_util::{BodyExt as _, Full};
use hyper_util::client::legacy::Client;
use hyper_util::client::legacy::connect::HttpConnector;
use hyper_util::rt::TokioExecutor;
use std::io::Write as _;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// Arguments of `bench upload`.
#[derive(Debug, Args)]
pub struct BenchUploadArgs {
    /// Concurrent clients (each signed in with its own account and token).
    #[arg(long, default_value_t = 50)]
    pub clients: usize,
    /// Evaluations uploaded in total (each with its raw log).
    #[arg(long, default_value_t = 1000)]
    pub uploads: usize,
    /// Size of each raw log, bytes (uncompressed; sent gzip with a Content-Digest).
    #[arg(long, default_value_t = 1_000_000)]
    pub log_bytes: usize,
    /// Uploads started per second in total; without it, as fast as the server answers.
    #[arg(long)]
    pub rate: Option<f64>,
    /// Send the raw logs uncompressed (the server then compresses them).
    #[arg(long)]
    pub identity: bool,
    /// Every Nth upload is retried (both requests), which must change nothing.
    #[arg(long, default_value_t = 10)]
    pub retry_every: usize,
    /// Database URL; a fresh SQLite file in a temporary directory when absent. The benchmark
    /// adds an institution, accounts and evaluations to it.
    #[arg(long)]
    pub database_url: Option<String>,
}

type Http = Client<HttpConnector, Full<Bytes>>;

/// How long a [`synthetic_raw_log`] is.
#[derive(Clone, Copy, Debug)]
pub enum LogLength {
    /// Exactly this many records.
    Records(usize),
    /// At least this many bytes.
    Bytes(usize),
}

/// A raw log in the project's format (version 1), numbers varied by `seed` so that it
/// compresses like a recorded one: the upload benchmark's payload and the API tests' logs.
pub fn synthetic_raw_log(patient_id: &str, seed: u64, length: LogLength) -> Vec<u8> {
    let mut s = format!("bioglove-rawlog 1\n@patient_id={patient_id}\n@source=sim\n");
    let mut x = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut next = || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x % 20_000) as f64 / 100.0 - 100.0
    };
    let mut i = 0_u64;
    while match length {
        LogLength::Records(n) => i < n as u64,
        LogLength::Bytes(n) => s.len() < n,
    } {
        let start = if i.is_multiple_of(2) { '*' } else { '+' };
        s.push_str(&format!(
            "{:.6} {start}{:.4};{:.4};{:.4};{:.2};{:.2};{:.2};{:.2};{:.2};{:.2}#{:.4};{:.4};{:.4}#\n",
            i as f64 * 0.0227,
            next() / 100.0,
            next() / 100.0,
            next() / 100.0,
            next(),
            next(),
            next(),
            next() * 3.0,
            next() * 3.0,
            next() * 3.0,
            next(),
            next() / 2.0,
            next()
        ));
        i += 1;
    }
    s.into_bytes()
}

async fn send(http: &Http, req: hyper::Request<Full<Bytes>>) -> anyhow::Result<(u16, Bytes)> {
    let resp = http.request(req).await?;
    let status = resp.status().as_u16();
    let body = resp.into_body().collect().await?.to_bytes();
    Ok((status, body))
}

pub(crate) fn percentile(sorted_ms: &[f64], p: f64) -> f64 {
    if sorted_ms.is_empty() {
        return f64::NAN;
    }
    let idx = ((sorted_ms.len() as f64 - 1.0) * p).round() as usize;
    sorted_ms[idx.min(sorted_ms.len() - 1)]
}

/// What one client measured.
#[derive(Default)]
struct Timings {
    upload_ms: Vec<f64>,
    post_ms: Vec<f64>,
    put_ms: Vec<f64>,
    uuids: Vec<String>,
}

struct Shared {
    base: String,
    http: Http,
    log: Bytes,
    log_headers: Vec<(&'static str, String)>,
    next: AtomicUsize,
    total: usize,
    rate: Option<f64>,
    retry_every: usize,
    started: Instant,
}

fn evaluation(uuid: &str, n: usize) -> serde_json::Value {
    serde_json::json!({
        "uuid": uuid,
        "patient_id": format!("BENCH-{:05}", n % 5000),
        "date_time": "2026-12-16T10:20:30+01:00",
        "max_flexion": 61.5, "max_extension": 55.0, "max_pronation": 80.0,
        "max_supination": 82.25, "max_radial_deviation": 18.0, "max_ulnar_deviation": 29.0,
        "max_rigidity_improvement": 0.0,
        "limb": if n.is_multiple_of(2) { "left" } else { "right" },
        "sensor_position": "top", "methodology": "active",
        "algorithm": "madgwick:0.106/anatomical", "client_version": "bioglove-bench/0.1.0"
    })
}

async fn client(shared: Arc<Shared>, token: String) -> anyhow::Result<Timings> {
    let mut t = Timings::default();
    let auth = format!("Bearer {token}");
    loop {
        let n = shared.next.fetch_add(1, Ordering::Relaxed);
        if n >= shared.total {
            return Ok(t);
        }
        let start = match shared.rate {
            Some(rate) => {
                let at = shared.started + Duration::from_secs_f64(n as f64 / rate);
                tokio::time::sleep_until(at.into()).await;
                at
            }
            None => Instant::now(),
        };
        let uuid = uuid::Uuid::new_v4().to_string();
        let body = Bytes::from(serde_json::to_vec(&evaluation(&uuid, n))?);
        let attempts = if shared.retry_every > 0 && n.is_multiple_of(shared.retry_every) {
            2
        } else {
            1
        };
        for attempt in 0..attempts {
            let t0 = Instant::now();
            let req = hyper::Request::post(format!("{}/api/v1/evaluations", shared.base))
                .header("authorization", &auth)
                .header("content-type", "application/json")
                .body(Full::new(body.clone()))?;
            let (status, resp) = send(&shared.http, req).await?;
            let want = if attempt == 0 { 201 } else { 200 };
            ensure!(
                status == want,
                "POST answered {status} (expected {want}): {}",
                String::from_utf8_lossy(&resp)
            );
            let t1 = Instant::now();
            let mut req =
                hyper::Request::put(format!("{}/api/v1/evaluations/{uuid}/raw-log", shared.base))
                    .header("authorization", &auth);
            for (k, v) in &shared.log_headers {
                req = req.header(*k, v);
            }
            let (status, resp) =
                send(&shared.http, req.body(Full::new(shared.log.clone()))?).await?;
            ensure!(
                status == want,
                "PUT raw-log answered {status} (expected {want}): {}",
                String::from_utf8_lossy(&resp)
            );
            let t2 = Instant::now();
            if attempt == 0 {
                t.post_ms.push((t1 - t0).as_secs_f64() * 1000.0);
                t.put_ms.push((t2 - t1).as_secs_f64() * 1000.0);
                t.upload_ms.push((t2 - start).as_secs_f64() * 1000.0);
            }
        }
        t.uuids.push(uuid);
    }
}

/// What the database holds after the run.
struct StoredCounts {
    evaluations: usize,
    logs: usize,
    /// Logs whose stored SHA-256 (of the uncompressed log) is that of the log sent.
    logs_intact: usize,
    /// Uncompressed bytes of all logs.
    bytes: u64,
    /// The stored client UUIDs are exactly the ones the clients sent.
    uuids_as_sent: bool,
    /// Every log's chunks add up to its stored gzip size.
    chunks_whole: bool,
}

async fn check_stored(
    db: &Db,
    institution: i64,
    uuids: &[String],
    log: &[u8],
) -> anyhow::Result<StoredCounts> {
    use sha2::Digest as _;
    let sha = crate::db::raw_logs::hex(&sha2::Sha256::digest(log));
    // PostgreSQL sums BIGINTs as NUMERIC, which the Any driver does not read: hence the casts.
    let (evaluations, logs, intact, bytes): (i64, i64, i64, i64) = sqlx::query_as(
        "SELECT COUNT(*), COUNT(r.evaluation_id), \
         CAST(COALESCE(SUM(CASE WHEN r.sha256 = $2 THEN 1 ELSE 0 END), 0) AS BIGINT), \
         CAST(COALESCE(SUM(r.size_bytes), 0) AS BIGINT) \
         FROM evaluations e LEFT JOIN raw_logs r ON r.evaluation_id = e.id WHERE e.institution_id = $1",
    )
    .bind(institution)
    .bind(&sha)
    .fetch_one(db.pool())
    .await?;
    let stored_uuids: Vec<(String,)> =
        sqlx::query_as("SELECT client_uuid FROM evaluations WHERE institution_id = $1")
            .bind(institution)
            .fetch_all(db.pool())
            .await?;
    let sent: std::collections::HashSet<&str> = uuids.iter().map(String::as_str).collect();
    let uuids_as_sent = stored_uuids.len() == sent.len()
        && stored_uuids.iter().all(|(u,)| sent.contains(u.as_str()));
    // Logs whose chunks do not add up to the gzip stream they describe.
    let (broken,): (i64,) = sqlx::query_as(
        "SELECT COUNT(*) FROM raw_logs r JOIN evaluations e ON e.id = r.evaluation_id \
         WHERE e.institution_id = $1 AND r.stored_bytes <> \
         (SELECT CAST(COALESCE(SUM(LENGTH(c.data)), 0) AS BIGINT) FROM raw_log_chunks c WHERE c.evaluation_id = r.evaluation_id)",
    )
    .bind(institution)
    .fetch_one(db.pool())
    .await?;
    Ok(StoredCounts {
        evaluations: evaluations as usize,
        logs: logs as usize,
        logs_intact: intact as usize,
        bytes: bytes as u64,
        uuids_as_sent,
        chunks_whole: broken == 0,
    })
}

/// Downloads a few logs back (the last upload of each of the first clients, with that client's
/// token) and compares them with the log sent; returns how many were checked.
async fn check_downloads(
    shared: &Shared,
    tokens: &[String],
    uuids_by_client: &[Vec<String>],
    log: &[u8],
) -> anyhow::Result<usize> {
    let mut checked = 0;
    for (token, uuids) in tokens.iter().zip(uuids_by_client).take(DOWNLOAD_CHECKS) {
        let Some(uuid) = uuids.last() else { continue };
        let req = hyper::Request::get(format!("{}/api/v1/evaluations/{uuid}/raw-log", shared.base))
            .header("authorization", format!("Bearer {token}"))
            .body(Full::new(Bytes::new()))?;
        let (status, body) = send(&shared.http, req).await?;
        ensure!(status == 200, "GET raw-log of {uuid} answered {status}");
        ensure!(
            body.as_ref() == log,
            "the raw log of {uuid} came back different ({} bytes)",
            body.len()
        );
        checked += 1;
    }
    Ok(checked)
}

/// How many logs the benchmark downloads back after the run.
const DOWNLOAD_CHECKS: usize = 5;

/// Runs the benchmark and prints its figures.
pub async fn run(args: BenchUploadArgs) -> anyhow::Result<()> {
    ensure!(
        args.clients > 0 && args.uploads > 0,
        "--clients and --uploads must be positive"
    );
    let tmp = std::env::temp_dir().join(format!("bioglove-bench-upload-{}.db", random_hex::<6>()));
    let url = match &args.database_url {
        Some(u) => u.clone(),
        None => format!("sqlite://{}", tmp.display()),
    };
    let db = Db::connect(&url).await?;
    let suffix = random_hex::<3>();
    let inst = institutions::create(&db, &format!("Bench Upload Hospital {suffix}")).await?;
    let passwords = Passwords::new(1024)?;
    let pw = "bench password 123";
    let hash = passwords.hash(pw).await?;
    let mut names = Vec::new();
    for i in 0..args.clients {
        let name = format!("up{i}-{suffix}");
        users::create(
            &db,
            &users::NewUser {
                username: &name,
                password_hash: &hash,
                first_name: "Bench",
                last_name: &format!("Client{i}"),
                institution_id: Some(inst),
                is_admin: false,
                is_active: true,
            },
        )
        .await?;
        names.push(name);
    }

    let mut settings = Settings::new("127.0.0.1:0".parse()?, url.clone());
    settings.argon2_memory_kib = 1024;
    let app = Application::build_with_db(settings, db.clone()).await?;
    let base = format!("http://127.0.0.1:{}", app.port());
    let server = tokio::spawn(async move {
        let _ = app.run_until_stopped(false).await;
    });

    let mut http = Client::builder(TokioExecutor::new());
    http.pool_max_idle_per_host(args.clients);
    let http: Http = http.build_http();
    let mut tokens = Vec::new();
    for name in &names {
        let req = hyper::Request::post(format!("{base}/api/v1/sessions"))
            .header("content-type", "application/json")
            .body(Full::new(Bytes::from(serde_json::to_vec(
                &serde_json::json!({"username": name, "password": pw}),
            )?)))?;
        let (status, body) = send(&http, req).await?;
        if status != 201 {
            bail!(
                "sign-in answered {status}: {}",
                String::from_utf8_lossy(&body)
            );
        }
        let v: serde_json::Value = serde_json::from_slice(&body)?;
        tokens.push(v["token"].as_str().context("no token")?.to_owned());
    }

    let log = synthetic_raw_log("BENCH", 1, LogLength::Bytes(args.log_bytes));
    let (body, mut log_headers) = if args.identity {
        (log.clone(), vec![])
    } else {
        let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
        e.write_all(&log)?;
        (e.finish()?, vec![("content-encoding", "gzip".to_owned())])
    };
    {
        use base64::Engine as _;
        use sha2::Digest as _;
        log_headers.push((
            "content-digest",
            format!(
                "sha-256=:{}:",
                base64::engine::general_purpose::STANDARD.encode(sha2::Sha256::digest(&body))
            ),
        ));
    }
    log_headers.push(("content-type", "text/plain".to_owned()));
    println!(
        "bench upload: {} clients, {} evaluations, raw log {} bytes ({} bytes sent {}), {}, {}",
        args.clients,
        args.uploads,
        log.len(),
        body.len(),
        if args.identity {
            "uncompressed"
        } else {
            "gzip"
        },
        match args.rate {
            Some(r) => format!("open loop at {r}/s"),
            None => "closed loop (as fast as answered)".to_owned(),
        },
        db.engine().name()
    );
    let shared = Arc::new(Shared {
        base,
        http,
        log: Bytes::from(body),
        log_headers,
        next: AtomicUsize::new(0),
        total: args.uploads,
        rate: args.rate,
        retry_every: args.retry_every,
        started: Instant::now(),
    });
    let tokens_for_check = tokens.clone();
    let tasks: Vec<_> = tokens
        .into_iter()
        .map(|t| tokio::spawn(client(shared.clone(), t)))
        .collect();
    let mut all = Timings::default();
    let mut uuids_by_client = Vec::new();
    for task in tasks {
        let t = task.await??;
        all.upload_ms.extend(t.upload_ms);
        all.post_ms.extend(t.post_ms);
        all.put_ms.extend(t.put_ms);
        all.uuids.extend(t.uuids.iter().cloned());
        uuids_by_client.push(t.uuids);
    }
    let elapsed = shared.started.elapsed().as_secs_f64();

    // Nothing lost, nothing doubled.
    let stored = check_stored(&db, inst, &all.uuids, &log).await?;
    let spot_checked = check_downloads(&shared, &tokens_for_check, &uuids_by_client, &log).await?;
    let distinct: std::collections::HashSet<&String> = all.uuids.iter().collect();
    for ms in [&mut all.upload_ms, &mut all.post_ms, &mut all.put_ms] {
        ms.sort_by(f64::total_cmp);
    }
    println!(
        "{:.1} evaluations + raw logs per second ({:.1} MB/s of raw log), {} in {:.1} s",
        all.upload_ms.len() as f64 / elapsed,
        all.upload_ms.len() as f64 * log.len() as f64 / elapsed / 1e6,
        all.upload_ms.len(),
        elapsed
    );
    println!(
        "{:<34} {:>9} {:>9} {:>9} {:>9}",
        "latency, ms", "p50", "p90", "p99", "max"
    );
    for (name, ms) in [
        ("upload (POST + PUT raw log)", &all.upload_ms),
        ("POST /api/v1/evaluations", &all.post_ms),
        ("PUT …/raw-log", &all.put_ms),
    ] {
        println!(
            "{:<34} {:>9.1} {:>9.1} {:>9.1} {:>9.1}",
            name,
            percentile(ms, 0.50),
            percentile(ms, 0.90),
            percentile(ms, 0.99),
            ms.last().copied().unwrap_or(f64::NAN)
        );
    }
    let ok = stored.evaluations == args.uploads
        && stored.logs == args.uploads
        && stored.logs_intact == args.uploads
        && stored.uuids_as_sent
        && stored.chunks_whole
        && distinct.len() == args.uploads
        && stored.bytes == (log.len() * args.uploads) as u64;
    println!(
        "stored: {} evaluations, {} raw logs ({} bytes, {} with the SHA-256 of the log sent, {} downloaded back intact) for {} uploads ({} retried): {}",
        stored.evaluations,
        stored.logs,
        stored.bytes,
        stored.logs_intact,
        spot_checked,
        args.uploads,
        if args.retry_every > 0 {
            args.uploads.div_ceil(args.retry_every)
        } else {
            0
        },
        if ok {
            "nothing lost or doubled"
        } else {
            "MISMATCH"
        }
    );
    server.abort();
    db.close().await;
    if args.database_url.is_none() {
        for suffix in ["", "-wal", "-shm"] {
            let _ = std::fs::remove_file(format!("{}{suffix}", tmp.display()));
        }
    }
    ensure!(ok, "uploads were lost or stored twice");
    Ok(())
}
