//! `bioglove bench signin-flood`: how long a sign-in takes while someone floods "Create account".
//!
//! Signs in through the REST API (`POST /api/v1/sessions`, the same check as the page) one at a
//! time, first on a quiet server, then while `--flood-clients` clients post the create-account
//! form as fast as they can with a username that exists (each from the same address, as in the
//! outside test that found the flood). Prints the sign-in latency p50/p99 of both phases and what
//! the flood got (its answers by status).
//!
//! By default the benchmark starts its own server on a fresh SQLite file with the production
//! argon2 cost; `--url` measures a running server instead (then give an account that exists with
//! `--username`/`--password`; the flood uses that username too).

use crate::config::Settings;
use crate::db::{Db, institutions, users};
use crate::http_client::Client;
use crate::password::Passwords;
use crate::random::hex as random_hex;
use crate::web::Application;
use anyhow::{Context as _, ensure};
use clap::Args;
use std::collections::BTreeMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Arguments of `bench signin-flood`.
#[derive(Debug, Args)]
pub struct BenchSigninFloodArgs {
    /// Sign-ins measured in each phase (one at a time).
    #[arg(long, default_value_t = 30)]
    pub signins: usize,
    /// Concurrent clients posting the create-account form during the second phase.
    #[arg(long, default_value_t = 48)]
    pub flood_clients: usize,
    /// A running server to measure (`http://HOST:PORT`); without it the benchmark starts one.
    #[arg(long)]
    pub url: Option<String>,
    /// An account of the server at `--url`.
    #[arg(long, requires = "url")]
    pub username: Option<String>,
    /// Its password.
    #[arg(long, requires = "url")]
    pub password: Option<String>,
}

/// Sign-ins one after the other; their latencies in ms.
async fn sign_ins(
    base: &str,
    username: &str,
    password: &str,
    n: usize,
) -> anyhow::Result<Vec<f64>> {
    let mut c = Client::new(base);
    let body = serde_json::json!({"username": username, "password": password}).to_string();
    let mut ms = Vec::with_capacity(n);
    for _ in 0..n {
        let t0 = Instant::now();
        let r = c
            .request(
                "POST",
                "/api/v1/sessions",
                &[],
                Some((body.clone(), "application/json")),
            )
            .await?;
        ensure!(
            r.status == 201,
            "sign-in answered {} (expected 201): {}",
            r.status,
            r.body
        );
        ms.push(t0.elapsed().as_secs_f64() * 1000.0);
    }
    Ok(ms)
}

/// The first institution id offered by the create-account page.
fn first_institution(page: &str) -> Option<String> {
    page.split("<option value=\"")
        .map(|s| s.split('"').next().unwrap_or_default())
        .find(|v| !v.is_empty() && v.chars().all(|c| c.is_ascii_digit()))
        .map(str::to_owned)
}

/// One flooding client: posts the create-account form until `stop`; counts the answers.
async fn flood(base: String, username: String, stop: Arc<AtomicBool>) -> BTreeMap<u16, usize> {
    let mut seen = BTreeMap::new();
    let mut c = Client::new(&base);
    let Ok(page) = c.get("/register").await else {
        *seen.entry(0).or_default() += 1;
        return seen;
    };
    let inst = first_institution(&page.body).unwrap_or_default();
    let pw = "flood password 2026 x";
    while !stop.load(Ordering::Relaxed) {
        let fields = [
            ("username", username.as_str()),
            ("first_name", "Flood"),
            ("last_name", "Client"),
            ("institution", inst.as_str()),
            ("password", pw),
            ("password_confirm", pw),
        ];
        let status = c.post("/register", &fields).await.map_or(0, |r| r.status);
        *seen.entry(status).or_default() += 1;
    }
    seen
}

fn summary(label: &str, mut ms: Vec<f64>) {
    ms.sort_by(f64::total_cmp);
    println!(
        "{label:<28} n={:>3}  p50 {:>8.1} ms  p99 {:>8.1} ms  max {:>8.1} ms",
        ms.len(),
        super::upload::percentile(&ms, 0.50),
        super::upload::percentile(&ms, 0.99),
        ms.last().copied().unwrap_or(f64::NAN)
    );
}

/// Runs the benchmark.
pub async fn run(args: BenchSigninFloodArgs) -> anyhow::Result<()> {
    ensure!(args.signins > 0, "--signins must be positive");
    let mut own = None;
    let (base, username, password) = match &args.url {
        Some(url) => (
            url.trim_end_matches('/').to_owned(),
            args.username.clone().context("--url needs --username")?,
            args.password.clone().context("--url needs --password")?,
        ),
        None => {
            let tmp = std::env::temp_dir()
                .join(format!("bioglove-bench-signin-{}.db", random_hex::<6>()));
            let url = format!("sqlite://{}", tmp.display());
            let db = Db::connect(&url).await?;
            let inst = institutions::create(&db, "Bench Sign-in Hospital").await?;
            // The production argon2 cost: the flood is about hashing.
            let settings = Settings::new("127.0.0.1:0".parse()?, url.clone());
            let password = "bench sign-in password 7".to_owned();
            let hash = Passwords::new(settings.argon2_memory_kib)?
                .hash(&password)
                .await?;
            users::create(
                &db,
                &users::NewUser {
                    username: "bench-signin",
                    password_hash: &hash,
                    first_name: "Bench",
                    last_name: "Signin",
                    institution_id: Some(inst),
                    is_admin: false,
                    is_active: true,
                },
            )
            .await?;
            let app = Application::build_with_db(settings, db.clone()).await?;
            let base = format!("http://127.0.0.1:{}", app.port());
            let server = tokio::spawn(async move {
                let _ = app.run_until_stopped(false).await;
            });
            own = Some((server, db, tmp));
            (base, "bench-signin".to_owned(), password)
        }
    };
    println!(
        "sign-in latency ({} sign-ins per phase), flood: {} clients posting /register with an existing username",
        args.signins, args.flood_clients
    );
    // One unmeasured sign-in warms the connection and the caches.
    sign_ins(&base, &username, &password, 1).await?;
    summary(
        "quiet server",
        sign_ins(&base, &username, &password, args.signins).await?,
    );

    let stop = Arc::new(AtomicBool::new(false));
    let flooders: Vec<_> = (0..args.flood_clients)
        .map(|_| tokio::spawn(flood(base.clone(), username.clone(), stop.clone())))
        .collect();
    // Let the flood build up before measuring.
    tokio::time::sleep(Duration::from_millis(500)).await;
    let started = Instant::now();
    let during = sign_ins(&base, &username, &password, args.signins).await;
    let flood_s = started.elapsed().as_secs_f64();
    stop.store(true, Ordering::Relaxed);
    let mut answers: BTreeMap<u16, usize> = BTreeMap::new();
    for f in flooders {
        for (status, n) in f.await? {
            *answers.entry(status).or_default() += n;
        }
    }
    summary("during the register flood", during?);
    let total: usize = answers.values().sum();
    let listed: Vec<String> = answers
        .iter()
        .map(|(s, n)| {
            format!(
                "{n} × {}",
                if *s == 0 {
                    "failed".to_owned()
                } else {
                    s.to_string()
                }
            )
        })
        .collect();
    println!(
        "flood: {total} requests in {flood_s:.1} s ({:.0}/s): {}",
        total as f64 / flood_s.max(1e-9),
        listed.join(", ")
    );
    if let Some((server, db, tmp)) = own {
        server.abort();
        db.close().await;
        for suffix in ["", "-wal", "-shm"] {
            let _ = std::fs::remove_file(format!("{}{suffix}", tmp.display()));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::first_institution;

    #[test]
    fn the_first_institution_of_the_form_is_found() {
        let page =
            r#"<select><option value="">Choose</option><option value="7">A</option></select>"#;
        assert_eq!(first_institution(page).as_deref(), Some("7"));
        assert_eq!(first_institution("<p>none</p>"), None);
    }
}
