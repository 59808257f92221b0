//! "Connect bridge" end to end in headless Chromium (unix: pseudo-terminals): the real
//! `bioglove bridge` serves `bioglove simulate --pty` (the glove on a serial port) to the
//! evaluation page over its WebSocket; the page records, calibrates through it (`cal` reaches
//! the glove, ACK1–ACK3 come back) and uploads the evaluation with one raw-log record per frame.
#![cfg(unix)]

use crate::chrome::{Browser, assert_accessible, shot, sign_in_at};
use crate::common::*;
use crate::evaluation_page::{
    click_button, js, open_finish_dialog, open_page, server_raw_log_records, start, wait_for,
    wait_on_server,
};
use fantoccini::Locator;
use std::process::Stdio;
use std::time::Duration;
use tokio::io::{AsyncBufReadExt as _, BufReader};
use tokio::process::{Child, Command};

/// Starts `bioglove ARGS` (killed when dropped); returns it with the first line it prints.
async fn spawn(args: &[&str]) -> (Child, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_bioglove"))
        .args(args)
        .stdout(Stdio::piped())
        .kill_on_drop(true)
        .spawn()
        .expect("the bioglove binary runs");
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let first = tokio::time::timeout(Duration::from_secs(60), lines.next_line())
        .await
        .unwrap_or_else(|_| panic!("bioglove {args:?} printed nothing"))
        .unwrap()
        .unwrap_or_else(|| panic!("bioglove {args:?} ended without a line"));
    // Keep reading, so the child never writes into a closed pipe.
    tokio::spawn(async move { while let Ok(Some(_)) = lines.next_line().await {} });
    (child, first)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_page_records_through_the_serial_bridge() {
    let Some(browser) = Browser::start().await else {
        return;
    };
    let c = browser.client.clone();
    let app = TestApp::spawn(Engine::Sqlite).await.unwrap();
    let _f = Fixture::seed(&app.db).await;
    let mut api = app.client();
    api.sign_in("a1", PW).await;

    let (_glove, pty) = spawn(&[
        "simulate",
        "--scenario",
        "random",
        "--ideal",
        "--cal-phase-s",
        "1",
        "--pty",
    ])
    .await;
    assert!(pty.starts_with('/'), "not a terminal path: {pty}");
    // The bridge takes pages of this server only.
    let (_bridge, url) = spawn(&[
        "bridge",
        "--port",
        &pty,
        "--bind",
        "127.0.0.1:0",
        "--allow-origin",
        &app.base,
    ])
    .await;
    assert!(url.starts_with("ws://127.0.0.1:"), "{url}");

    sign_in_at(&c, &app.base, "a1").await;
    open_page(&c).await;
    start(&c, "BRIDGE-01", "right").await;
    let address = c.find(Locator::Id("bridge-url")).await.unwrap();
    address.clear().await.unwrap();
    address.send_keys(&url).await.unwrap();
    click_button(&c, "Connect bridge").await;
    assert!(
        wait_for(
            &c,
            "return document.getElementById('conn-status').textContent.startsWith('Glove connected (bridge')",
            20
        )
        .await,
        "the page says where the glove is: {}",
        js(&c, "return document.getElementById('conn-status').textContent").await
    );
    assert!(
        wait_for(&c, "return window.bioglove.probe.frames > 200", 30).await,
        "frames flow through the bridge"
    );
    assert_accessible(&c, "evaluation page, recording through the bridge").await;
    shot(&c, "eval-bridge-live").await;

    // The calibration goes through the bridge to the glove and its answers come back.
    click_button(&c, "Calibrate").await;
    assert!(
        wait_for(
            &c,
            "return document.getElementById('cal-status').textContent.startsWith('Calibration done')",
            30
        )
        .await,
        "calibration through the bridge: {}",
        js(&c, "return document.getElementById('cal-status').textContent").await
    );
    assert_eq!(
        js(&c, "return window.bioglove.view().stats.acks").await,
        3,
        "ACK1, ACK2 and ACK3 reached the page"
    );

    click_button(&c, "Disconnect").await;
    let frames = js(&c, "return window.bioglove.probe.frames").await;
    open_finish_dialog(&c).await;
    click_button(&c, "Save & finish").await;
    let items = wait_on_server(&mut api, "BRIDGE-01", 1).await;
    assert_eq!(items.len(), 1);
    assert_eq!(
        Some(server_raw_log_records(&mut api, items[0]["uuid"].as_str().unwrap()).await as u64),
        frames.as_u64(),
        "one raw-log record per frame decoded"
    );
    browser.close().await;
    app.finish().await;
}
