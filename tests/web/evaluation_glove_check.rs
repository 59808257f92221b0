//! The glove check on the evaluation page, in headless Chromium with the real WebAssembly module:
//! a fake `navigator.bluetooth` glove replays the simulator's six still poses
//! (`Scenario::still_poses`); the panel ticks each pose for both sensors as they are held, and
//! says when all six are done and whether they corrected both compasses.

use crate::chrome::{Browser, assert_accessible, shot, sign_in_at};
use crate::common::*;
use crate::evaluation_page::{connect_fake_glove, js, open_page, start, wait_for};
use bioglove_sim::{Scenario, SimConfig, simulate};

/// The panel's cells: `[pose, hand cell, forearm cell]` per row.
async fn cells(c: &fantoccini::Client) -> Vec<[String; 3]> {
    let rows = js(
        c,
        "return Array.from(document.querySelectorAll('#glove-check tbody tr')).map((tr) => \
         [tr.dataset.pose, tr.querySelector('[data-imu=hand]').textContent, \
          tr.querySelector('[data-imu=arm]').textContent])",
    )
    .await;
    serde_json::from_value(rows).expect("rows of three texts")
}

async fn status(c: &fantoccini::Client) -> String {
    js(
        c,
        "return document.getElementById('glove-check-status').textContent",
    )
    .await
    .as_str()
    .unwrap_or_default()
    .to_owned()
}

/// Waits until the panel says the check is done (the replay takes about 25 s).
async fn wait_until_done(c: &fantoccini::Client) {
    let done = wait_for(
        c,
        "return document.getElementById('glove-check-status').textContent.startsWith('Done')",
        40,
    )
    .await;
    assert!(done, "{:?} / {}", cells(c).await, status(c).await);
}

/// A clinician's evaluation page started for `patient`, and the simulator's six still poses
/// (seed 2) for a fake glove to replay; `None` (the app finished) without a browser.
async fn started_page(patient: &str) -> Option<(TestApp, Browser, bioglove_sim::Simulation)> {
    let app = TestApp::spawn(Engine::Sqlite).await.unwrap();
    Fixture::seed(&app.db).await;
    let Some(browser) = Browser::start().await else {
        app.finish().await;
        return None;
    };
    let sim = simulate(
        &Scenario::still_poses(),
        &SimConfig {
            seed: 2,
            ..SimConfig::default()
        },
    )
    .unwrap();
    let c = &browser.client;
    sign_in_at(c, &app.base, "a1").await;
    open_page(c).await;
    start(c, patient, "right").await;
    Some((app, browser, sim))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_page_ticks_the_glove_check_pose_by_pose() {
    let Some((app, browser, sim)) = started_page("CHK-001").await else {
        return;
    };
    let c = browser.client.clone();
    let before = cells(&c).await;
    assert_eq!(before.len(), 6);
    assert!(
        before
            .iter()
            .all(|[_, h, a]| h == "not yet" && a == "not yet"),
        "{before:?}"
    );
    connect_fake_glove(&c, &sim).await;

    // The first pose (thumb up, held from 0 s) is ticked long before the arm hangs (from 10.5 s).
    let ticked = |pose: &str| {
        format!(
            "return document.querySelector('#glove-check tr[data-pose={pose}] [data-imu=arm]')\
             .textContent === '✓ seen'"
        )
    };
    assert!(
        wait_for(&c, &ticked("thumb_up"), 10).await,
        "{:?}",
        cells(&c).await
    );
    let early = cells(&c).await;
    let row = |rows: &[[String; 3]], pose: &str| rows.iter().find(|r| r[0] == pose).cloned();
    assert_eq!(
        row(&early, "fingers_down").unwrap()[1..],
        ["not yet".to_owned(), "not yet".to_owned()]
    );
    assert!(
        status(&c)
            .await
            .ends_with("of 6 poses done for both sensors.")
    );

    wait_until_done(&c).await;
    let done = cells(&c).await;
    assert!(
        done.iter().all(|[_, h, a]| h == "✓ seen" && a == "✓ seen"),
        "{done:?}"
    );
    // The poses, in the simulator's clean field, showed both magnetometers' hard iron.
    assert!(
        wait_for(
            &c,
            "return document.getElementById('glove-check-status').textContent\
             .endsWith('Compass corrected for both.')",
            10
        )
        .await,
        "{}",
        status(&c).await
    );
    js(
        &c,
        "document.getElementById('glove-check').scrollIntoView(); return true",
    )
    .await;
    shot(&c, "glove-check-done").await;
    assert_accessible(&c, "the evaluation page with the glove check done").await;
    browser.close().await;
    app.finish().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_mounting_calibration_before_the_poses_leaves_the_compass_and_the_page_says_why() {
    let Some((app, browser, sim)) = started_page("CHK-002").await else {
        return;
    };
    let c = browser.client.clone();
    connect_fake_glove(&c, &sim).await;
    // Pressed as the first pose is held: its neutral pose takes the compass as it is then.
    assert!(
        wait_for(
            &c,
            "return !document.getElementById('calibrate-mounting').disabled",
            10
        )
        .await
    );
    js(
        &c,
        "document.getElementById('calibrate-mounting').click(); return true",
    )
    .await;
    wait_until_done(&c).await;
    let said = status(&c).await;
    assert!(
        said.contains("Compass not corrected for the hand and forearm sensors")
            && said.contains("the mounting calibration came first"),
        "{said}"
    );
    assert_accessible(&c, "the glove check after an early mounting calibration").await;
    browser.close().await;
    app.finish().await;
}
