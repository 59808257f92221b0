//! The evaluation page end to end in headless Chromium, with the real WebAssembly module:
//! a scripted fake `navigator.bluetooth` replays a simulated session (known wrist angles, 20-byte
//! notifications at the glove's pace, a dropout and reconnect in the middle); the finish dialog
//! shows the simulator's maxima; Save & finish puts the evaluation and its raw log on the server.
//! Then Chromium's network is cut before an upload (chromedriver's network emulation: kept in the
//! outbox, sent once on the `online` event); the tab is reloaded mid-evaluation (nothing
//! recorded is lost) and its raw log's request is blocked after the evaluation was stored (sent
//! again without doubling anything). Screenshots are kept.

use crate::chrome::{Browser, assert_accessible, block_urls, set_offline, shot, sign_in_at};
use crate::common::*;
use base64::Engine as _;
use bioglove_core::protocol::ble;
use bioglove_core::session::{EvaluationSession, EvaluationSetup};
use bioglove_core::{Limb, Placement};
use bioglove_sim::scenario::{Key, Track};
use bioglove_sim::{Motion, Pose, Scenario, SensorModel, SimConfig, simulate};
use fantoccini::{Client, Locator};
use serde_json::{Value, json};
use std::time::Duration;

/// When the fake glove drops the link and when it takes connections again, seconds.
const DROP_AT_S: f64 = 7.5;
const BACK_AT_S: f64 = 9.0;
/// How far the page's maxima may be from the simulator's truth, degrees (an ideal sensor; the
/// filter's lag and the wire's rounding remain).
const TOLERANCE_DEG: f64 = 4.0;

/// Forearm horizontal, thumb up; flexion to 50°, back, extension to 40°, back.
pub fn scenario() -> Scenario {
    let keys = |pts: &[(f64, f64)]| {
        Track::Keys(pts.iter().map(|&(t_s, value)| Key { t_s, value }).collect())
    };
    let mut motion = Motion::still(Pose {
        heading_deg: 30.0,
        ..Pose::default()
    });
    motion.flexion_deg = keys(&[
        (0.0, 0.0),
        (3.0, 0.0),
        (4.5, 50.0),
        (6.5, 50.0),
        (8.0, 0.0),
        (10.0, 0.0),
        (11.5, -40.0),
        (13.5, -40.0),
        (15.0, 0.0),
    ]);
    Scenario::custom("e2e", "flexion 50, extension 40", 16.0, motion)
}

/// The fake `navigator.bluetooth`: one device with the glove's service; its TX characteristic
/// replays `arguments[0]` ([receive time s, base64 bytes]) from the first `startNotifications`,
/// on the page's clock; at `arguments[1]` s the link drops (gattserverdisconnected), and
/// connections fail until `arguments[2]` s. What it did is in `window.fakeGlove`.
pub const FAKE_BLE: &str = r#"
const notes = arguments[0], dropAt = arguments[1], backAt = arguments[2], ids = JSON.parse(arguments[3]);
const fake = { requests: [], connects: 0, delivered: 0, lost: [], done: false, written: [] };
window.fakeGlove = fake;
const bytes = notes.map(([t, b]) => [t, Uint8Array.from(atob(b), c => c.charCodeAt(0))]);
class Characteristic extends EventTarget {
  constructor(uuid) { super(); this.uuid = uuid; this.value = null; }
  async startNotifications() { fake.notifying = true; if (fake.t0 === undefined) { fake.t0 = performance.now(); tick(); } return this; }
  async writeValueWithoutResponse(b) { fake.written.push(Array.from(new Uint8Array(b.buffer || b))); }
  async writeValue(b) { return this.writeValueWithoutResponse(b); }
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
device.gatt = {
  connected: false,
  async connect() {
    fake.connects += 1;
    const now = (performance.now() - (fake.t0 || performance.now())) / 1000;
    if (fake.dropped && now < backAt) { throw new DOMException('unreachable', 'NetworkError'); }
    this.connected = true;
    return server;
  },
  disconnect() { this.connected = false; fake.notifying = false; },
};
let next = 0;
function tick() {
  const now = (performance.now() - fake.t0) / 1000;
  if (!fake.dropped && now >= dropAt) {
    fake.dropped = true; fake.notifying = false; device.gatt.connected = false;
    device.dispatchEvent(new Event('gattserverdisconnected'));
  }
  while (next < bytes.length && bytes[next][0] <= now) {
    const [t, b] = bytes[next++];
    if (fake.notifying && device.gatt.connected) {
      tx.value = new DataView(b.buffer);
      tx.dispatchEvent(new Event('characteristicvaluechanged'));
      fake.delivered += 1;
    } else {
      fake.lost.push(t);
    }
  }
  if (next < bytes.length) { setTimeout(tick, 4); } else { fake.done = true; }
}
const bluetooth = { async requestDevice(options) { fake.requests.push(JSON.parse(JSON.stringify(options))); return device; } };
Object.defineProperty(navigator, 'bluetooth', { configurable: true, get: () => bluetooth });
"#;

pub async fn js(c: &Client, script: &str) -> Value {
    c.execute(script, vec![]).await.expect("script")
}

pub async fn click_button(c: &Client, text: &str) {
    let button = c
        .find(Locator::XPath(&format!(
            "//button[normalize-space()='{text}' and not(ancestor::*[@hidden])]"
        )))
        .await
        .unwrap_or_else(|e| panic!("button {text:?}: {e}"));
    // To the middle of the window first: near an edge, the live page (warnings appearing) can
    // move it between WebDriver's scroll and its click.
    c.execute(
        "arguments[0].scrollIntoView({block: 'center'}); return true;",
        vec![serde_json::to_value(&button).unwrap()],
    )
    .await
    .unwrap();
    button
        .click()
        .await
        .unwrap_or_else(|e| panic!("click {text:?}: {e}"));
}

/// Polls `script` (returning a boolean) for up to `secs` seconds.
pub async fn wait_for(c: &Client, script: &str, secs: u64) -> bool {
    for _ in 0..secs * 10 {
        if js(c, script).await.as_bool() == Some(true) {
            return true;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    false
}

pub async fn open_page(c: &Client) {
    c.find(Locator::LinkText("New evaluation"))
        .await
        .expect("the evaluations page links to the evaluation page")
        .click()
        .await
        .unwrap();
    assert!(
        wait_for(
            c,
            "return document.getElementById('evaluation')?.dataset.ready === '1'",
            20
        )
        .await,
        "the page and its module loaded"
    );
}

pub async fn start(c: &Client, patient: &str, limb: &str) {
    let input = c
        .find(Locator::Css("input[name=patient_id]"))
        .await
        .unwrap();
    input.send_keys(patient).await.unwrap();
    c.find(Locator::Css(&format!(
        "select[name=limb] option[value={limb}]"
    )))
    .await
    .unwrap()
    .click()
    .await
    .unwrap();
    c.find(Locator::Css(
        "select[name=sensor_position] option[value=top]",
    ))
    .await
    .unwrap()
    .click()
    .await
    .unwrap();
    click_button(c, "Start").await;
    assert!(wait_for(c, "return !document.getElementById('record').hidden", 5).await);
}

/// The (label, value) rows of the quality-marks table under `root` (a CSS selector).
async fn mark_rows(c: &Client, root: &str) -> Vec<(String, String)> {
    let rows = js(
        c,
        &format!(
            "return Array.from(document.querySelectorAll('{root} tbody tr')).map((tr) => \
             [tr.querySelector('th').textContent, tr.querySelector('td').textContent])"
        ),
    )
    .await;
    serde_json::from_value(rows).expect("rows of two texts")
}

/// Opens the finish dialog ("Finish") and waits until it is open.
pub async fn open_finish_dialog(c: &Client) {
    click_button(c, "Finish").await;
    assert!(
        wait_for(c, "return document.getElementById('finish-dialog').open", 5).await,
        "the finish dialog opened"
    );
}

/// A simulation's notifications as the fake Bluetooth glove replays them: `[receive time s,
/// base64 bytes]`, each at most the 20 bytes of a BLE notification.
pub fn ble_notifications(sim: &bioglove_sim::Simulation) -> Vec<Value> {
    sim.notifications
        .iter()
        .map(|n| {
            assert!(
                n.bytes.len() <= 20,
                "BLE notifications carry at most 20 bytes"
            );
            json!([
                n.receive_t_s,
                base64::engine::general_purpose::STANDARD.encode(&n.bytes)
            ])
        })
        .collect()
}

/// Installs the fake Bluetooth glove replaying all of `sim` at the glove's pace (no dropout) and
/// presses "Connect glove".
pub async fn connect_fake_glove(c: &Client, sim: &bioglove_sim::Simulation) {
    c.execute(
        FAKE_BLE,
        vec![
            json!(ble_notifications(sim)),
            json!(1e9),
            json!(1e9),
            json!(ble_ids()),
        ],
    )
    .await
    .unwrap();
    click_button(c, "Connect glove").await;
}

/// The glove's service and characteristic UUIDs, as the fake Bluetooth glove takes them.
pub fn ble_ids() -> String {
    json!({
        "service": ble::SERVICE_UUID,
        "tx": ble::TX_CHARACTERISTIC_UUID,
        "rx": ble::RX_CHARACTERISTIC_UUID,
    })
    .to_string()
}

/// The finish dialog's field values.
pub async fn dialog_values(c: &Client) -> serde_json::Map<String, Value> {
    let v = js(
        c,
        "const f = document.getElementById('finish-form'); const o = {}; \
         for (const el of f.elements) { if (el.name) { o[el.name] = el.value; } } return o;",
    )
    .await;
    v.as_object().cloned().expect("form values")
}

/// Presses the account bar's "Sign out" and returns the question the page asks first, if any
/// (left open for the caller to accept or dismiss); waits up to 15 s for it, or with
/// `expect_question` false only until the sign-in form shows. The question needs the outbox read
/// first, which on a loaded machine can take a while; meanwhile only the prompt is asked for,
/// as any other command would make chromedriver dismiss a prompt that opened just before it.
pub async fn click_sign_out(c: &Client, expect_question: bool) -> Option<String> {
    c.find(Locator::Css("form[action='/sign-out'] button"))
        .await
        .unwrap()
        .click()
        .await
        .unwrap();
    for _ in 0..150 {
        if let Ok(text) = c.get_alert_text().await {
            return Some(text);
        }
        if !expect_question && c.find(Locator::Id("username")).await.is_ok() {
            return None;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    None
}

/// The signed-in API client's view of the evaluations of `patient`.
pub async fn server_evaluations(api: &mut TestClient, patient: &str) -> Vec<Value> {
    let r = api
        .get(&format!(
            "/api/v1/evaluations?patient={patient}&page_size=50"
        ))
        .await;
    assert_eq!(r.status, 200, "{}", r.body);
    let list: Value = serde_json::from_str(&r.body).unwrap();
    list["items"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["patient_id"] == patient)
        .cloned()
        .collect()
}

pub async fn server_raw_log_records(api: &mut TestClient, uuid: &str) -> usize {
    replay_server_raw_log(api, uuid, Limb::Right).await.0
}

/// The stored raw log's records, replayed natively through the core's session: their count and
/// the session's maxima (what `bioglove replay` computes).
async fn replay_server_raw_log(
    api: &mut TestClient,
    uuid: &str,
    limb: Limb,
) -> (usize, bioglove_core::session::Maxima) {
    let r = api
        .get(&format!("/api/v1/evaluations/{uuid}/raw-log"))
        .await;
    assert_eq!(r.status, 200, "raw log of {uuid}: {}", head(&r.body, 300));
    let mut session =
        EvaluationSession::new(EvaluationSetup::new("replay", limb, Placement::Top), 0).unwrap();
    // Its records and marks (a mounting calibration), as `bioglove replay` takes them.
    let n = session.replay_raw_log(&r.bytes).expect("a valid raw log");
    (n, session.maxima())
}

/// Waits until the server holds `n` evaluations of `patient`, each with its raw log.
pub async fn wait_on_server(api: &mut TestClient, patient: &str, n: usize) -> Vec<Value> {
    for _ in 0..150 {
        let items = server_evaluations(api, patient).await;
        if items.len() >= n && items.iter().all(|e| !e["raw_log"].is_null()) {
            return items;
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    panic!("{n} evaluation(s) of {patient} with raw logs never reached the server")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn evaluation_page_records_over_bluetooth_and_uploads_through_the_outbox() {
    let Some(browser) = Browser::start().await else {
        return;
    };
    let c = browser.client.clone();
    let app = TestApp::spawn(Engine::Sqlite).await.unwrap();
    let _f = Fixture::seed(&app.db).await;
    let mut api = app.client();
    api.sign_in("a1", PW).await;

    // The simulated session and its truth, over the frames the page will receive.
    let sim = simulate(
        &scenario(),
        &SimConfig {
            seed: 11,
            sensor: SensorModel::IDEAL,
            ..SimConfig::default()
        },
    )
    .unwrap();
    let notes = ble_notifications(&sim);

    sign_in_at(&c, &app.base, "a1").await;

    // --- 1. Bluetooth with a dropout; finish dialog against the truth; Save & finish. --------
    open_page(&c).await;
    assert_accessible(&c, "evaluation page, start dialog").await;
    shot(&c, "eval-1-start").await;
    start(&c, "E2E-001", "right").await;
    let ids = ble_ids();
    c.execute(
        FAKE_BLE,
        vec![json!(notes), json!(DROP_AT_S), json!(BACK_AT_S), json!(ids)],
    )
    .await
    .unwrap();
    click_button(&c, "Connect glove").await;
    assert!(
        wait_for(&c, "return window.fakeGlove.delivered > 100", 10).await,
        "notifications flow"
    );
    let filter = js(&c, "return window.fakeGlove.requests[0]").await;
    assert_eq!(
        filter,
        json!({"filters": [{"services": [ble::SERVICE_UUID]}]}),
        "requestDevice is filtered by the glove's service"
    );
    assert_accessible(&c, "evaluation page, recording").await;
    shot(&c, "eval-2-live").await;
    assert!(
        wait_for(&c, "return window.fakeGlove.done", 40).await,
        "the replay ended"
    );
    let fake = js(&c, "return window.fakeGlove").await;
    assert!(
        fake["connects"].as_u64().unwrap() >= 2,
        "the page reconnected after the dropout: {}",
        fake["connects"]
    );
    let lost: Vec<f64> = serde_json::from_value(fake["lost"].clone()).unwrap();
    assert!(!lost.is_empty(), "the dropout lost notifications");
    let (lost_from, lost_to) = (lost[0], *lost.last().unwrap());
    assert!(
        fake["delivered"].as_u64().unwrap() as usize + lost.len() == notes.len(),
        "every notification was either delivered or lost in the dropout"
    );
    // Truth over the loops the page received whole.
    let received = |t: Option<f64>| t.is_some_and(|t| t < lost_from || t > lost_to + 0.1);
    let rows: Vec<_> = sim
        .truth
        .iter()
        .filter(|r| received(r.hand_receive_t_s) && received(r.arm_receive_t_s))
        .collect();
    let max_of = |f: &dyn Fn(&bioglove_sim::TruthRow) -> f64| {
        rows.iter().map(|r| f(r)).fold(0.0_f64, f64::max)
    };
    let expected = [
        ("max_flexion", max_of(&|r| r.flexion_extension_deg)),
        ("max_extension", max_of(&|r| -r.flexion_extension_deg)),
        ("max_pronation", max_of(&|r| r.pronation_supination_deg)),
        ("max_supination", max_of(&|r| -r.pronation_supination_deg)),
        ("max_ulnar_deviation", max_of(&|r| r.radial_ulnar_deg)),
        ("max_radial_deviation", max_of(&|r| -r.radial_ulnar_deg)),
    ];
    assert!(expected[0].1 > 45.0 && expected[1].1 > 35.0, "{expected:?}");
    let frames_decoded = js(&c, "return window.bioglove.probe.frames").await;
    let warnings_seen = js(&c, "return document.getElementById('warnings').textContent").await;
    eprintln!("warnings at the end: {warnings_seen}");

    // The quality marks stand beside the angles while recording.
    let live_marks = mark_rows(&c, "#live-quality").await;
    assert!(
        live_marks.contains(&("Mounting calibration".into(), "not done".into())),
        "{live_marks:?}"
    );
    open_finish_dialog(&c).await;
    let values = dialog_values(&c).await;
    // The finish dialog shows the marks that go with the upload; the dropout lost frames.
    let dialog_marks = mark_rows(&c, "#finish-quality").await;
    assert_eq!(dialog_marks.len(), live_marks.len(), "{dialog_marks:?}");
    let lost_line = dialog_marks
        .iter()
        .find(|(label, _)| label == "Frames lost");
    assert!(
        lost_line.is_some_and(|(_, v)| !v.starts_with("0 ")),
        "{dialog_marks:?}"
    );
    // The summary line is there exactly when a mark is flagged, and says how many.
    let flags = js(
        &c,
        "const r = document.getElementById('finish-quality'); \
         return [r.querySelector('.doubt-summary').hidden, r.querySelectorAll('tr.doubt').length, \
         r.querySelector('.doubt-summary').textContent]",
    )
    .await;
    eprintln!("finish dialog's marks: {dialog_marks:?}, flagged {flags}");
    let flagged = flags[1].as_u64().unwrap();
    assert_eq!(flags[0].as_bool(), Some(flagged == 0), "{flags}");
    if flagged > 0 {
        let text = flags[2].as_str().unwrap();
        assert!(
            text.contains(&format!(
                "{flagged} of {} marks flagged",
                dialog_marks.len()
            )),
            "{flags}"
        );
    }
    shot(&c, "eval-3-finish-dialog").await;
    assert_accessible(&c, "evaluation page, finish dialog").await;
    for (field, truth) in expected {
        let shown: f64 = values[field].as_str().unwrap().parse().unwrap();
        eprintln!("{field}: page {shown:.2}, truth {truth:.2}");
        assert!(
            (shown - truth).abs() <= TOLERANCE_DEG,
            "{field}: the page shows {shown}, the simulator's truth is {truth:.2}"
        );
    }
    assert_eq!(values["patient_id"], "E2E-001");
    assert_eq!(values["methodology"], "active");
    c.find(Locator::Css("#finish-form textarea[name=notes]"))
        .await
        .unwrap()
        .send_keys("end-to-end run")
        .await
        .unwrap();
    click_button(&c, "Save & finish").await;
    let items = wait_on_server(&mut api, "E2E-001", 1).await;
    assert_eq!(items.len(), 1);
    let e = &items[0];
    assert_eq!(e["notes"], "end-to-end run");
    assert_eq!(e["limb"], "right");
    assert_eq!(e["sensor_position"], "top");
    assert!(
        e["client_version"]
            .as_str()
            .unwrap()
            .starts_with("bioglove-web/")
    );
    // The page runs the core's default filter and angle method.
    assert_eq!(
        e["algorithm"],
        format!(
            "{}/default",
            bioglove_core::fusion::FilterConfig::default().name()
        )
    );
    let shown_flexion: f64 = values["max_flexion"].as_str().unwrap().parse().unwrap();
    assert_eq!(e["max_flexion"].as_f64().unwrap(), shown_flexion);
    let (records, native) =
        replay_server_raw_log(&mut api, e["uuid"].as_str().unwrap(), Limb::Right).await;
    for (field, native) in [
        ("max_flexion", native.flexion_deg),
        ("max_extension", native.extension_deg),
        ("max_pronation", native.pronation_deg),
        ("max_supination", native.supination_deg),
        ("max_radial_deviation", native.radial_deg),
        ("max_ulnar_deviation", native.ulnar_deg),
    ] {
        let shown: f64 = values[field].as_str().unwrap().parse().unwrap();
        assert!(
            (shown - native).abs() < 0.05,
            "{field}: the page showed {shown}, its raw log replayed natively gives {native}"
        );
    }
    assert_eq!(
        Some(records as u64),
        frames_decoded.as_u64(),
        "one raw-log record per frame the page decoded"
    );
    assert!(
        wait_for(
            &c,
            "return !document.getElementById('outbox-empty').hidden",
            10
        )
        .await,
        "the outbox is empty once uploaded"
    );
    c.goto(&format!("{}/evaluations?patient=E2E-001", app.base))
        .await
        .unwrap();
    let table = c
        .find(Locator::Id("results"))
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(table.contains("E2E-001"), "the table shows it: {table}");
    shot(&c, "eval-4-in-table").await;
    // Its detail page charts the angles from the stored raw log.
    // (The patient ID links to the patient's page; the date to this evaluation.)
    c.find(Locator::XPath(
        "//*[@id='results']//tr[.//a[normalize-space()='E2E-001']]//a[@title='This evaluation']",
    ))
    .await
    .expect("a link to the evaluation")
    .click()
    .await
    .unwrap();
    c.wait()
        .at_most(Duration::from_secs(10))
        .for_element(Locator::Css("svg.angle-chart"))
        .await
        .expect("the angle chart");
    let lines = c
        .find_all(Locator::Css("svg.angle-chart polyline"))
        .await
        .unwrap()
        .len();
    assert_eq!(lines, 3, "one line per angle");
    assert_accessible(&c, "evaluation detail with chart").await;
    shot(&c, "eval-4b-detail-chart").await;
    // Its detail page shows the marks in the dialog's words, as they were before the upload.
    assert_eq!(mark_rows(&c, "#quality-marks").await, dialog_marks);

    // --- 2. The network is cut during the upload: kept, then sent once. ----------------------
    c.goto(&format!("{}/evaluations", app.base)).await.unwrap();
    open_page(&c).await;
    start(&c, "E2E-002", "left").await;
    click_button(&c, "Virtual glove").await;
    assert!(wait_for(&c, "return window.bioglove.probe.frames > 80", 10).await);
    click_button(&c, "Disconnect").await;
    let frames_2 = js(&c, "return window.bioglove.probe.frames").await;
    open_finish_dialog(&c).await;
    // Chromium's own network is cut (not the page's fetch): the upload fails in the network stack.
    js(
        &c,
        "window.netEvents = []; \
         for (const t of ['offline', 'online']) { window.addEventListener(t, () => window.netEvents.push(t)); } \
         return true;",
    )
    .await;
    set_offline(&c, true).await;
    assert!(
        wait_for(&c, "return navigator.onLine === false", 5).await,
        "the browser knows it is offline"
    );
    click_button(&c, "Save & finish").await;
    assert!(
        wait_for(
            &c,
            "return document.querySelector('#outbox-list li .state')?.textContent.includes('No connection to the server') === true",
            10
        )
        .await,
        "the outbox keeps it and says why"
    );
    shot(&c, "eval-5-outbox-offline").await;
    assert_eq!(
        js(&c, "return window.netEvents").await,
        json!(["offline"]),
        "the page saw a real offline event"
    );
    // Signing out now asks first; cancelling keeps the user signed in and the evaluation kept.
    let alert = click_sign_out(&c, true)
        .await
        .expect("signing out with an unsent evaluation asks first");
    assert!(
        alert.contains("1 evaluation has not reached the server"),
        "{alert}"
    );
    c.dismiss_alert().await.unwrap();
    assert!(
        wait_for(
            &c,
            "return document.getElementById('outbox-list').children.length === 1",
            5
        )
        .await,
        "still signed in, the evaluation still kept"
    );
    assert!(
        server_evaluations(&mut api, "E2E-002").await.is_empty(),
        "nothing reached the server while offline"
    );
    // The network returns: the page's `online` handler sends it at once, well before the
    // outbox's periodic retry (RETRY_MS, 30 s) would.
    set_offline(&c, false).await;
    assert!(
        wait_for(
            &c,
            "return !document.getElementById('outbox-empty').hidden",
            10
        )
        .await,
        "sent as soon as the network was back"
    );
    assert_eq!(
        js(&c, "return window.netEvents").await,
        json!(["offline", "online"])
    );
    let items = server_evaluations(&mut api, "E2E-002").await;
    assert_eq!(items.len(), 1, "sent once");
    assert!(!items[0]["raw_log"].is_null(), "with its raw log");
    assert_eq!(
        Some(server_raw_log_records(&mut api, items[0]["uuid"].as_str().unwrap()).await as u64),
        frames_2.as_u64(),
        "the raw log holds every frame recorded"
    );

    // --- 3. The tab is reloaded mid-evaluation: nothing recorded is lost. --------------------
    start(&c, "E2E-003", "right").await;
    click_button(&c, "Virtual glove").await;
    assert!(wait_for(&c, "return window.bioglove.probe.frames > 80", 10).await);
    click_button(&c, "Disconnect").await;
    let before = js(&c, "return window.bioglove.probe.frames")
        .await
        .as_u64()
        .unwrap();
    // Kept in the outbox within a flush period.
    assert!(
        wait_for(
            &c,
            "return window.bioglove.kept() > 0 && window.bioglove.kept() === window.bioglove.view().raw_log_bytes",
            5
        )
        .await
    );
    c.refresh().await.unwrap();
    assert!(
        wait_for(
            &c,
            "return document.getElementById('evaluation')?.dataset.ready === '1'",
            20
        )
        .await
    );
    assert!(
        wait_for(&c, "return !document.getElementById('resume').hidden", 5).await,
        "the page offers to finish the interrupted evaluation"
    );
    shot(&c, "eval-6-resume").await;
    assert_accessible(&c, "evaluation page, resume").await;
    click_button(&c, "Resume").await;
    assert!(wait_for(&c, "return !document.getElementById('record').hidden", 5).await);
    click_button(&c, "Virtual glove").await;
    assert!(wait_for(&c, "return window.bioglove.probe.frames > 40", 10).await);
    click_button(&c, "Disconnect").await;
    let after = js(&c, "return window.bioglove.probe.frames")
        .await
        .as_u64()
        .unwrap();
    open_finish_dialog(&c).await;
    // This time only the raw log's request fails (blocked in Chromium's network stack), after the
    // evaluation itself was stored: the retry sends it again without doubling anything.
    block_urls(&c, &["*/raw-log*"]).await;
    click_button(&c, "Save & finish").await;
    assert!(
        wait_for(
            &c,
            "return document.querySelector('#outbox-list li .state')?.textContent.includes('No connection to the server') === true",
            10
        )
        .await,
        "the outbox keeps it while its raw log cannot be sent"
    );
    let items = server_evaluations(&mut api, "E2E-003").await;
    assert!(
        items.len() == 1 && items[0]["raw_log"].is_null(),
        "the evaluation arrived, its raw log not yet"
    );
    block_urls(&c, &[]).await;
    click_button(&c, "Upload now").await;
    let items = wait_on_server(&mut api, "E2E-003", 1).await;
    assert_eq!(items.len(), 1);
    assert_eq!(
        server_raw_log_records(&mut api, items[0]["uuid"].as_str().unwrap()).await as u64,
        before + after,
        "the raw log holds the frames from before the reload and after"
    );
    shot(&c, "eval-7-done").await;

    browser.close().await;
    app.finish().await;
}
