//! The guided mounting calibration on the evaluation page, in headless Chromium with the real
//! WebAssembly module: a fake `navigator.bluetooth` replays a simulated recording (each IMU
//! turned 15° on its segment) of the procedure followed by flexion/extension, the procedure's
//! motions starting when "Calibrate mounting" is pressed. The panel walks through its four
//! steps, the finish dialog's maxima match the simulator's truth, the stored evaluation says
//! `mounting_calibrated`, and its raw log replays natively to the same maxima, but to worse ones
//! without the calibration's mark.

use crate::chrome::{Browser, assert_accessible, shot, sign_in_at};
use crate::common::*;
use crate::evaluation_page::{
    ble_ids, ble_notifications, click_button, dialog_values, js, open_finish_dialog, open_page,
    server_evaluations, start, wait_for,
};
use crate::on_both_engines;
use bioglove_core::session::{EvaluationSession, EvaluationSetup, Maxima};
use bioglove_core::{Limb, Placement};
use bioglove_sim::kinematics::random_misalignment;
use bioglove_sim::{Scenario, SensorModel, SimConfig, simulate};
use fantoccini::{Client, Locator, key::Key};
use serde_json::json;
use std::time::Duration;

/// When the recording's procedure starts, seconds (still thumb-up before).
const START_S: f64 = 4.0;
/// How far the page's maxima may be from the simulator's truth, degrees.
const TOLERANCE_DEG: f64 = 4.0;

/// A fake `navigator.bluetooth` glove replaying `arguments[0]` ([receive time s, base64
/// bytes]) on the page's clock from the first `startNotifications`, except that it holds at
/// `arguments[1]` s until "Calibrate mounting" is pressed (its listener runs after the page's),
/// then goes on from there: the procedure's motions begin with the page's procedure.
const FAKE_HELD_BLE: &str = r#"
const notes = arguments[0], holdAt = arguments[1], ids = JSON.parse(arguments[2]);
const fake = { delivered: 0, done: false, held: false, shift: null };
window.fakeGlove = fake;
const bytes = notes.map(([t, b]) => [t, Uint8Array.from(atob(b), c => c.charCodeAt(0))]);
class Characteristic extends EventTarget {
  constructor(uuid) { super(); this.uuid = uuid; this.value = null; }
  async startNotifications() { if (fake.t0 === undefined) { fake.t0 = performance.now(); tick(); } return this; }
  async writeValueWithoutResponse(b) {}
  async writeValue(b) {}
}
const tx = new Characteristic(ids.tx), rx = new Characteristic(ids.rx);
const device = new EventTarget();
device.name = 'BioGlove (fake)';
const server = {
  device,
  async getPrimaryService(uuid) {
    if (uuid !== ids.service) { throw new DOMException('no such service', 'NotFoundError'); }
    return { async getCharacteristic(u) { if (u === ids.tx) { return tx; } if (u === ids.rx) { return rx; } throw new DOMException('no such characteristic', 'NotFoundError'); } };
  },
};
device.gatt = { connected: false, async connect() { this.connected = true; return server; }, disconnect() { this.connected = false; } };
let next = 0;
function tick() {
  const real = (performance.now() - fake.t0) / 1000;
  const now = fake.shift === null ? Math.min(real, holdAt) : real - fake.shift;
  while (next < bytes.length && bytes[next][0] <= now && (fake.shift !== null || bytes[next][0] < holdAt)) {
    tx.value = new DataView(bytes[next++][1].buffer);
    tx.dispatchEvent(new Event('characteristicvaluechanged'));
    fake.delivered += 1;
  }
  fake.held = fake.shift === null && real >= holdAt;
  if (next < bytes.length) { setTimeout(tick, 4); } else { fake.done = true; }
}
document.getElementById('calibrate-mounting').addEventListener('click', () => {
  if (fake.shift === null && fake.t0 !== undefined) { fake.shift = (performance.now() - fake.t0) / 1000 - holdAt; }
});
const bluetooth = { async requestDevice() { return device; } };
Object.defineProperty(navigator, 'bluetooth', { configurable: true, get: () => bluetooth });
"#;

/// A stored raw log replayed natively through the core's session, with its marks (as
/// `bioglove replay` does) or with its mark lines taken out.
fn replay(raw_log: &[u8], with_marks: bool) -> (Maxima, bool) {
    let text = String::from_utf8(raw_log.to_vec()).unwrap();
    let kept: String = text
        .split_inclusive('\n')
        .filter(|line| with_marks || !line.contains(" !"))
        .collect();
    let mut session = EvaluationSession::new(
        EvaluationSetup::new("replay", Limb::Right, Placement::Top),
        0,
    )
    .unwrap();
    session.replay_raw_log(kept.as_bytes()).unwrap();
    (session.maxima(), session.quality().mounting_calibrated)
}

async fn instruction(c: &Client) -> String {
    js(
        c,
        "return document.getElementById('mount-instruction').textContent",
    )
    .await
    .as_str()
    .unwrap_or_default()
    .to_owned()
}

/// Waits (up to `secs`) for the panel's instruction to become `text`.
async fn wait_instruction(c: &Client, text: &str, secs: u64) {
    for _ in 0..secs * 20 {
        if instruction(c).await == text {
            return;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    panic!(
        "the instruction never became {text:?} (is {:?})",
        instruction(c).await
    );
}

async fn the_page_calibrates_the_mounting(app: &TestApp) {
    let Some(browser) = Browser::start().await else {
        return;
    };
    let c = browser.client.clone();
    let _f = Fixture::seed(&app.db).await;
    let mut api = app.client();
    api.sign_in("a1", PW).await;

    let config = SimConfig {
        seed: 3,
        misalignment_deg: random_misalignment(3, 15.0),
        sensor: SensorModel::IDEAL,
        ..SimConfig::default()
    };
    let sim = simulate(
        &Scenario::mounting_calibration_then_flexion(START_S),
        &config,
    )
    .unwrap();
    let truth = sim.truth.iter().fold((0.0_f64, 0.0_f64), |(f, e), r| {
        (
            f.max(r.flexion_extension_deg),
            e.max(-r.flexion_extension_deg),
        )
    });
    assert!(truth.0 > 55.0 && truth.1 > 45.0, "{truth:?}");
    let (notes, ids) = (ble_notifications(&sim), ble_ids());

    sign_in_at(&c, &app.base, "a1").await;
    open_page(&c).await;
    start(&c, "MNT-001", "right").await;
    c.execute(
        FAKE_HELD_BLE,
        vec![json!(notes), json!(START_S), json!(ids)],
    )
    .await
    .unwrap();
    click_button(&c, "Connect glove").await;
    assert!(
        wait_for(&c, "return window.fakeGlove.held", 20).await,
        "the still lead-in was delivered"
    );
    assert!(
        js(&c, "return document.getElementById('mounting').hidden").await == true,
        "no panel before the first procedure"
    );

    // From the keyboard: the button takes Enter, and the focus goes to the panel's Cancel.
    c.find(Locator::Id("calibrate-mounting"))
        .await
        .unwrap()
        .send_keys(&char::from(Key::Enter).to_string())
        .await
        .unwrap();
    wait_instruction(&c, "Forearm thumb up, wrist straight, keep still", 5).await;
    assert_eq!(
        js(&c, "return document.activeElement.id").await,
        "mount-cancel"
    );
    let status = js(
        &c,
        "return document.getElementById('mount-status').textContent",
    )
    .await;
    assert!(
        status.as_str().unwrap().contains("s left in this step"),
        "a countdown: {status}"
    );
    assert_accessible(&c, "evaluation page, mounting calibration running").await;
    shot(&c, "eval-mount-1-neutral").await;
    wait_instruction(
        &c,
        "Bend the wrist up and down a few times, forearm still",
        8,
    )
    .await;
    wait_instruction(
        &c,
        "Move the hand side to side a few times, wrist straight",
        10,
    )
    .await;
    wait_instruction(
        &c,
        "Turn the palm down and hold, then up and hold, wrist straight",
        10,
    )
    .await;
    assert!(
        wait_for(
            &c,
            "return window.bioglove.view().mounting.state !== 'running'",
            15
        )
        .await,
        "the procedure ended"
    );
    let mounting = js(&c, "return window.bioglove.view().mounting").await;
    assert_eq!(mounting["state"], "succeeded", "{mounting}");
    for key in ["hand_from_nominal_deg", "arm_from_nominal_deg"] {
        let deg = mounting[key].as_f64().unwrap();
        assert!((deg - 15.0).abs() < 5.0, "{key}: {deg}°");
    }
    let status = js(
        &c,
        "return document.getElementById('mount-status').textContent",
    )
    .await;
    assert!(
        status.as_str().unwrap().starts_with("Mounting calibrated"),
        "{status}"
    );
    assert!(js(&c, "return document.getElementById('mount-cancel').hidden").await == true);
    assert_accessible(&c, "evaluation page, mounting calibrated").await;
    shot(&c, "eval-mount-2-done").await;

    assert!(
        wait_for(&c, "return window.fakeGlove.done", 30).await,
        "the replay ended"
    );
    tokio::time::sleep(Duration::from_millis(300)).await;
    open_finish_dialog(&c).await;
    let values = dialog_values(&c).await;
    let shown = |field: &str| -> f64 { values[field].as_str().unwrap().parse().unwrap() };
    let (flexion, extension) = (shown("max_flexion"), shown("max_extension"));
    eprintln!("page: flexion {flexion}, extension {extension}; truth {truth:?}");
    assert!(
        (flexion - truth.0).abs() <= TOLERANCE_DEG && (extension - truth.1).abs() <= TOLERANCE_DEG,
        "page {flexion}/{extension} vs truth {truth:?}"
    );
    // The procedure's ±20° deviation was measured on the old mounts: not in the maxima.
    assert!(shown("max_ulnar_deviation") < 8.0 && shown("max_radial_deviation") < 8.0);
    click_button(&c, "Save & finish").await;

    let mut items = Vec::new();
    for _ in 0..150 {
        items = server_evaluations(&mut api, "MNT-001").await;
        if items.len() == 1 && !items[0]["raw_log"].is_null() {
            break;
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    assert_eq!(items.len(), 1, "the evaluation reached the server");
    let e = &items[0];
    assert_eq!(
        e["quality"]["mounting_calibrated"], true,
        "{}",
        e["quality"]
    );
    let r = api
        .get(&format!(
            "/api/v1/evaluations/{}/raw-log",
            e["uuid"].as_str().unwrap()
        ))
        .await;
    assert_eq!(r.status, 200);
    // Natively, the stored raw log gives the page's maxima, the procedure included.
    let (native, calibrated) = replay(&r.bytes, true);
    assert!(calibrated);
    assert!(
        (native.flexion_deg - flexion).abs() < 0.05
            && (native.extension_deg - extension).abs() < 0.05,
        "native {native:?} vs page {flexion}/{extension}"
    );
    // The same recording without the calibration is measurably worse.
    let (plain, calibrated) = replay(&r.bytes, false);
    assert!(!calibrated);
    let error = |f: f64, x: f64| (f - truth.0).abs().max((x - truth.1).abs());
    let (with, without) = (
        error(flexion, extension),
        error(plain.flexion_deg, plain.extension_deg),
    );
    eprintln!("error vs truth: {with:.2}° calibrated, {without:.2}° on the nominal mounts");
    assert!(without > with + 2.0, "{without}° vs {with}°");
    browser.close().await;
}

on_both_engines!(
    the_page_calibrates_the_mounting_both,
    the_page_calibrates_the_mounting
);
