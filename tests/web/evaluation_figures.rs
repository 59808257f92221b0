//! Figures of the evaluation page (a benchmark, not a test: it asserts nothing about speed):
//!
//! ```sh
//! cargo test --test web evaluation_figures -- --ignored --nocapture
//! ```
//!
//! prints the WebAssembly module's size (raw and gzip -9), the time from a Bluetooth
//! notification to the screen update (the DOM written in the next animation frame: p50, p95,
//! p99, max; split into the wait for that frame and the page's work in it, and how many updates
//! missed the first frame after their notification), and the CPU use at the glove's 44 frames/s: the page's own main-thread time
//! (decoding and drawing) and all of Chromium's processes (from /proc), per second of recording.

use crate::chrome::{Browser, shot, sign_in_at};
use crate::common::*;
use crate::evaluation_page::{connect_fake_glove, js, open_page, scenario, start, wait_for};
use bioglove_sim::{SimConfig, simulate};
use std::io::Write as _;
use std::time::Instant;

/// CPU seconds (user + system) of every process whose command line names `marker`.
fn cpu_seconds_of(marker: &str) -> f64 {
    let tick = 100.0; // USER_HZ on Linux
    let mut total = 0.0;
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return f64::NAN;
    };
    for entry in dir.flatten() {
        let path = entry.path();
        let Ok(cmd) = std::fs::read(path.join("cmdline")) else {
            continue;
        };
        if !String::from_utf8_lossy(&cmd).contains(marker) {
            continue;
        }
        if let Ok(stat) = std::fs::read_to_string(path.join("stat"))
            && let Some(rest) = stat.rsplit_once(')').map(|(_, r)| r)
        {
            let f: Vec<&str> = rest.split_whitespace().collect();
            // Fields 14 and 15 of stat (utime, stime) are 12 and 13 after the name.
            let ut: f64 = f.get(11).and_then(|v| v.parse().ok()).unwrap_or(0.0);
            let st: f64 = f.get(12).and_then(|v| v.parse().ok()).unwrap_or(0.0);
            total += (ut + st) / tick;
        }
    }
    total
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "benchmark: prints figures"]
async fn evaluation_figures() {
    let app = TestApp::spawn(Engine::Sqlite).await.unwrap();
    let _f = Fixture::seed(&app.db).await;
    let mut api = app.client();
    let wasm = api.get("/pkg/glove_wasm_bg.wasm").await;
    let glue = api.get("/pkg/glove_wasm.js").await;
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
    gz.write_all(&wasm.bytes).unwrap();
    let gz_len = gz.finish().unwrap().len();
    println!(
        "wasm module: {} bytes, {} bytes gzip -9 (goal ≤ 300 KB); JS glue {} bytes",
        wasm.bytes.len(),
        gz_len,
        glue.bytes.len()
    );

    let Some(browser) = Browser::start().await else {
        return;
    };
    let c = browser.client.clone();
    let marker = browser.profile.display().to_string();
    let sim = simulate(
        &scenario(),
        &SimConfig {
            seed: 5,
            ..SimConfig::default()
        },
    )
    .unwrap();

    sign_in_at(&c, &app.base, "a1").await;
    open_page(&c).await;
    start(&c, "FIG-001", "right").await;
    // No dropout: the whole replay at the glove's pace.
    connect_fake_glove(&c, &sim).await;
    assert!(wait_for(&c, "return window.fakeGlove.delivered > 50", 10).await);
    // The display's frame interval, as Chromium paces animation frames here.
    let frame_ms = c
        .execute_async(
            "const done = arguments[arguments.length - 1]; const ts = []; \
             const step = (t) => { ts.push(t); if (ts.length < 61) { requestAnimationFrame(step); } else { \
               const d = ts.slice(1).map((t, i) => t - ts[i]).sort((a, b) => a - b); done(d[30]); } }; \
             requestAnimationFrame(step);",
            vec![],
        )
        .await
        .unwrap()
        .as_f64()
        .unwrap();
    js(&c, "const p = window.bioglove.probe; p.latencies.length = 0; p.waits.length = 0; p.works.length = 0; p.busy_ms = 0; p.frames = 0; return true").await;
    let (cpu0, t0) = (cpu_seconds_of(&marker), Instant::now());
    assert!(wait_for(&c, "return window.fakeGlove.done", 60).await);
    let (cpu1, wall) = (cpu_seconds_of(&marker), t0.elapsed().as_secs_f64());
    let probe = js(&c, "return window.bioglove.probe").await;
    shot(&c, "figures-live").await;
    let sorted = |key: &str| {
        let mut v: Vec<f64> = serde_json::from_value(probe[key].clone()).unwrap();
        v.sort_by(f64::total_cmp);
        v
    };
    let (lat, waits, works) = (sorted("latencies"), sorted("waits"), sorted("works"));
    // Shown in the first frame after its notification unless the wait for the frame was longer
    // than one frame (the page, or the machine, made the display skip one).
    let late = waits.iter().filter(|&&w| w > frame_ms + 1.0).count();
    let frames = probe["frames"].as_f64().unwrap();
    let busy = probe["busy_ms"].as_f64().unwrap();
    println!(
        "notification → screen update: p50 {:.2} ms, p95 {:.2} ms, p99 {:.2} ms, max {:.2} ms over {} updates (goal < 16 ms)",
        percentile(&lat, 0.5),
        percentile(&lat, 0.95),
        percentile(&lat, 0.99),
        lat.last().copied().unwrap_or(f64::NAN),
        lat.len()
    );
    println!(
        "  of which the wait for the display's next frame ({frame_ms:.1} ms): p50 {:.2} ms, p95 {:.2} ms; \
         the page's work in that frame: p50 {:.2} ms, p95 {:.2} ms, p99 {:.2} ms, max {:.2} ms; \
         {late} of {} updates ({:.1} %) missed the first frame after their notification",
        percentile(&waits, 0.5),
        percentile(&waits, 0.95),
        percentile(&works, 0.5),
        percentile(&works, 0.95),
        percentile(&works, 0.99),
        works.last().copied().unwrap_or(f64::NAN),
        waits.len(),
        late as f64 / waits.len().max(1) as f64 * 100.0
    );
    println!(
        "at {:.1} frames/s: page main thread {:.1} % of one core (decode + draw); all Chromium processes {:.1} % of one core",
        frames / wall,
        busy / (wall * 1000.0) * 100.0,
        (cpu1 - cpu0) / wall * 100.0
    );
    browser.close().await;
    app.finish().await;
}
