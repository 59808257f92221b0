//! `bioglove bench table`: time to filter and render one page of the evaluation table.
//!
//! Seeds the evaluations, starts the server on a free loopback port, signs in an administrator and
//! a clinician, and times whole HTTP requests (every middleware, the session store, the query, the
//! template).

use crate::config::Settings;
use crate::db::{Db, demo, institutions, users};
use crate::http_client::Client;
use crate::password::Passwords;
use crate::web::Application;
use std::time::Instant;

async fn signed_in(client: &mut Client, username: &str, password: &str) -> anyhow::Result<()> {
    let status = client.sign_in(username, password).await?.status;
    anyhow::ensure!(status == 303, "sign-in failed with {status}");
    Ok(())
}

fn percentile(sorted_ms: &[f64], p: f64) -> f64 {
    let idx = ((sorted_ms.len() as f64 - 1.0) * p).round() as usize;
    sorted_ms[idx.min(sorted_ms.len() - 1)]
}

/// Seeds `rows` evaluations (into `database_url`, or a temporary SQLite file), signs in and
/// prints p50/p99 of `iterations` requests per scenario.
pub async fn run(
    rows: usize,
    iterations: usize,
    database_url: Option<String>,
) -> anyhow::Result<()> {
    let tmp = std::env::temp_dir().join(format!("bioglove-bench-{}.db", crate::random::hex::<6>()));
    let url = match &database_url {
        Some(u) => u.clone(),
        None => format!("sqlite://{}", tmp.display()),
    };
    let db = Db::connect(&url).await?;
    let passwords = Passwords::new(1024)?;
    let suffix = crate::random::hex::<3>();
    let inst_a = institutions::create(&db, &format!("Bench Hospital A {suffix}")).await?;
    let inst_b = institutions::create(&db, &format!("Bench Hospital B {suffix}")).await?;
    let pw = "bench password 123";
    let hash = passwords.hash(pw).await?;
    let mut ids = Vec::new();
    for (i, inst) in [
        (0, inst_a),
        (1, inst_a),
        (2, inst_a),
        (3, inst_b),
        (4, inst_b),
    ] {
        let name = format!("bench{i}-{suffix}");
        let new = users::NewUser {
            username: &name,
            password_hash: &hash,
            first_name: "Bench",
            last_name: &format!("User{i}"),
            institution_id: Some(inst),
            is_admin: false,
            is_active: true,
        };
        ids.push((users::create(&db, &new).await?, inst));
    }
    let admin_name = format!("benchadmin-{suffix}");
    let new = users::NewUser {
        username: &admin_name,
        password_hash: &hash,
        first_name: "Bench",
        last_name: "Admin",
        institution_id: None,
        is_admin: true,
        is_active: true,
    };
    users::create(&db, &new).await?;

    let t0 = Instant::now();
    let mut rng = bioglove_sim::rng::SimRng::new(42);
    let now = crate::db::now_ms();
    let seeded: Vec<_> = (0..rows)
        .map(|_| demo::evaluation(&mut rng, now, 3 * 365 * 86_400_000, 5_000))
        .collect();
    demo::bulk_insert(&db, &ids, &seeded, &mut rng).await?;
    // Fresh planner statistics, as a long-running database would have.
    sqlx::query("ANALYZE").execute(db.pool()).await?;
    eprintln!(
        "seeded {} evaluations on {} in {:.1} s",
        rows,
        db.engine().name(),
        t0.elapsed().as_secs_f64()
    );

    let mut settings = Settings::new("127.0.0.1:0".parse()?, url.clone());
    settings.argon2_memory_kib = 1024;
    let app = Application::build_with_db(settings, db.clone()).await?;
    let base = format!("http://127.0.0.1:{}", app.port());
    let server = tokio::spawn(app.run_until_stopped(false));

    let mut admin = Client::new(&base);
    signed_in(&mut admin, &admin_name, pw).await?;
    let mut clinician = Client::new(&base);
    signed_in(&mut clinician, &format!("bench0-{suffix}"), pw).await?;

    let scenarios: [(&str, bool, &str); 6] = [
        ("clinician, no filter, page 1", false, "/evaluations"),
        (
            "clinician, patient contains \"12\"",
            false,
            "/evaluations?patient=12",
        ),
        (
            "clinician, limb+method+min flexion 70, page 3",
            false,
            "/evaluations?limb=left&methodology=active&min_flexion=70&page=3",
        ),
        ("admin, no filter, page 1", true, "/admin/evaluations"),
        (
            "admin, clinician contains \"user3\", page 10",
            true,
            "/admin/evaluations?user=user3&page=10",
        ),
        (
            "admin, from 2000-01-01, valid only, page 2",
            true,
            "/admin/evaluations?from=2000-01-01&status=valid&page=2",
        ),
    ];
    println!(
        "bench table: {} evaluations, {} ({} timed requests per scenario, htmx partial = filter + count + page of 25 + render)",
        rows,
        db.engine().name(),
        iterations
    );
    println!("{:<52} {:>9} {:>9}", "scenario", "p50 ms", "p99 ms");
    for (name, as_admin, uri) in scenarios {
        let c = if as_admin { &mut admin } else { &mut clinician };
        // Warm-up: caches and prepared statements.
        for _ in 0..3 {
            let s = c.get_htmx(uri).await?.status;
            anyhow::ensure!(s == 200, "{uri} answered {s}");
        }
        let mut ms = Vec::with_capacity(iterations);
        for _ in 0..iterations.max(1) {
            let t = Instant::now();
            let r = c.get_htmx(uri).await?;
            ms.push(t.elapsed().as_secs_f64() * 1000.0);
            anyhow::ensure!(
                r.status == 200 && r.body.contains("id=\"results\""),
                "{uri} answered {}",
                r.status
            );
        }
        ms.sort_by(f64::total_cmp);
        println!(
            "{:<52} {:>9.2} {:>9.2}",
            name,
            percentile(&ms, 0.50),
            percentile(&ms, 0.99)
        );
    }
    server.abort();
    db.close().await;
    if database_url.is_none() {
        let _ = std::fs::remove_file(&tmp);
        let _ = std::fs::remove_file(format!("{}-wal", tmp.display()));
        let _ = std::fs::remove_file(format!("{}-shm", tmp.display()));
    }
    Ok(())
}
