//! "Connect serial" end to end in headless Chromium, with the real WebAssembly module: a scripted
//! fake `navigator.serial` (the standard Web Serial surface: `requestPort`, a port with
//! `open`, `readable`, `writable`, `close`, and `connect` events) streams a simulated session's
//! bytes at the glove's pace in arbitrary chunks. The cable is pulled in the middle (the stream
//! errors, the port loses its streams) and plugged in again (a `connect` event); the page says so,
//! opens the port again and records on. `cal` goes out on the port; the finish dialog shows the
//! simulator's maxima; Save & finish puts the evaluation and its raw log on the server.

use crate::chrome::{Browser, assert_accessible, shot, sign_in_at};
use crate::common::*;
use crate::evaluation_page::{
    click_button, dialog_values, js, open_finish_dialog, open_page, scenario,
    server_raw_log_records, start, wait_for, wait_on_server,
};
use base64::Engine as _;
use bioglove_sim::{SensorModel, SimConfig, simulate};
use serde_json::{Value, json};

/// When the cable is pulled and when it is plugged in again, seconds.
const PULL_AT_S: f64 = 7.5;
const PLUG_AT_S: f64 = 9.0;
/// As in the Bluetooth test: an ideal sensor; the filter's lag and the wire's rounding remain.
const TOLERANCE_DEG: f64 = 4.0;

/// The fake `navigator.serial`: one port; from its first `open`, its readable stream replays
/// `arguments[0]` ([receive time s, base64 bytes]) on the page's clock. At `arguments[1]` s the
/// cable is pulled (the stream errors, `readable` and `writable` become null, bytes are lost);
/// at `arguments[2]` s it is back (a `connect` event whose target is the port). What it did is in
/// `window.fakeSerial`.
const FAKE_SERIAL: &str = r#"
const chunks = arguments[0], pullAt = arguments[1], plugAt = arguments[2];
const fake = { requests: [], opens: [], delivered: 0, lost: [], done: false, written: [] };
window.fakeSerial = fake;
const bytes = chunks.map(([t, b]) => [t, Uint8Array.from(atob(b), c => c.charCodeAt(0))]);
const serial = new EventTarget();
const port = new EventTarget();
port.readable = null;
port.writable = null;
let controller = null, t0, next = 0;
port.open = async (options) => {
  if (port.readable) { throw new DOMException('The port is already open.', 'InvalidStateError'); }
  if (fake.pulled && !fake.plugged) { throw new DOMException('The device has been lost.', 'NetworkError'); }
  fake.opens.push(JSON.parse(JSON.stringify(options)));
  port.readable = new ReadableStream({ start(c) { controller = c; } });
  port.writable = new WritableStream({ write(chunk) { fake.written.push(...chunk); } });
  if (t0 === undefined) { t0 = performance.now(); tick(); }
};
port.close = async () => { port.readable = null; port.writable = null; controller = null; };
function tick() {
  const now = (performance.now() - t0) / 1000;
  if (!fake.pulled && now >= pullAt) {
    fake.pulled = true;
    const c = controller;
    controller = null; port.readable = null; port.writable = null;
    if (c) { c.error(new DOMException('The device has been lost.', 'NetworkError')); }
  }
  if (fake.pulled && !fake.plugged && now >= plugAt) {
    fake.plugged = true;
    fake.statusWhileUnplugged = document.getElementById('conn-status').textContent;
    const e = new Event('connect');
    Object.defineProperty(e, 'target', { value: port });
    serial.dispatchEvent(e);
  }
  while (next < bytes.length && bytes[next][0] <= now) {
    const [t, b] = bytes[next++];
    if (controller) { controller.enqueue(b); fake.delivered += 1; } else { fake.lost.push(t); }
  }
  if (next < bytes.length) { setTimeout(tick, 4); } else { fake.done = true; }
}
serial.requestPort = async (options) => { fake.requests.push(options === undefined ? null : JSON.parse(JSON.stringify(options))); return port; };
Object.defineProperty(navigator, 'serial', { configurable: true, get: () => serial });
"#;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_page_records_over_web_serial_through_a_pulled_cable() {
    let Some(browser) = Browser::start().await else {
        return;
    };
    let c = browser.client.clone();
    let app = TestApp::spawn(Engine::Sqlite).await.unwrap();
    let _f = Fixture::seed(&app.db).await;
    let mut api = app.client();
    api.sign_in("a1", PW).await;

    let sim = simulate(
        &scenario(),
        &SimConfig {
            seed: 12,
            sensor: SensorModel::IDEAL,
            ..SimConfig::default()
        },
    )
    .unwrap();
    // A serial port hands the UART's bytes over in chunks of any size: here three notifications'
    // worth at a time, cut across frames.
    let chunks: Vec<Value> = sim
        .notifications
        .chunks(3)
        .map(|group| {
            let bytes: Vec<u8> = group.iter().flat_map(|n| n.bytes.iter().copied()).collect();
            json!([
                group.last().unwrap().receive_t_s,
                base64::engine::general_purpose::STANDARD.encode(bytes)
            ])
        })
        .collect();

    sign_in_at(&c, &app.base, "a1").await;
    open_page(&c).await;
    start(&c, "SERIAL-01", "right").await;
    c.execute(
        FAKE_SERIAL,
        vec![json!(chunks), json!(PULL_AT_S), json!(PLUG_AT_S)],
    )
    .await
    .unwrap();
    click_button(&c, "Connect serial").await;
    assert!(
        wait_for(&c, "return window.bioglove.probe.frames > 100", 15).await,
        "frames flow over the serial port: {}",
        js(
            &c,
            "return document.getElementById('conn-status').textContent"
        )
        .await
    );
    assert_eq!(
        js(&c, "return window.fakeSerial.opens[0]").await,
        json!({"baudRate": 115_200}),
        "the port is opened at the glove's 115 200 bit/s"
    );
    assert_accessible(&c, "evaluation page, recording over serial").await;
    shot(&c, "eval-serial-live").await;
    assert!(
        wait_for(&c, "return window.fakeSerial.done", 40).await,
        "the replay ended"
    );
    let fake = js(&c, "return window.fakeSerial").await;
    let status_unplugged = fake["statusWhileUnplugged"].as_str().unwrap_or_default();
    assert!(
        status_unplugged.contains("unplugged"),
        "the page said the cable was out: {status_unplugged:?}"
    );
    assert_eq!(
        fake["opens"].as_array().unwrap().len(),
        2,
        "the page opened the port again when it came back"
    );
    assert!(
        js(
            &c,
            "return document.getElementById('conn-status').textContent"
        )
        .await
        .as_str()
        .unwrap()
        .starts_with("Glove connected (serial)"),
        "connected again"
    );
    let lost: Vec<f64> = serde_json::from_value(fake["lost"].clone()).unwrap();
    assert!(!lost.is_empty(), "the pulled cable lost bytes");
    let (lost_from, lost_to) = (lost[0], *lost.last().unwrap());

    // `cal` goes out on the port's writable stream.
    click_button(&c, "Calibrate").await;
    assert!(
        wait_for(
            &c,
            "return String.fromCharCode(...window.fakeSerial.written).includes('cal')",
            10
        )
        .await,
        "cal was written to the port: {}",
        js(&c, "return window.fakeSerial.written").await
    );
    click_button(&c, "Cancel calibration").await;

    // Truth over the loops received whole (a chunk's time is its last notification's).
    let received = |t: Option<f64>| t.is_some_and(|t| t < lost_from - 0.1 || t > lost_to + 0.1);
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
    ];
    assert!(expected[0].1 > 45.0 && expected[1].1 > 35.0, "{expected:?}");
    let frames = js(&c, "return window.bioglove.probe.frames").await;

    // The chart and the 3D view follow the angles: the chart was drawn and ends on the live
    // flexion, and the 3D view showed the hand turned from the forearm as far as the wrist went.
    let drawn = js(&c, "return window.bioglove.drawn()").await;
    let live = js(
        &c,
        "return window.bioglove.view().live.angles.flexion_extension_deg",
    )
    .await
    .as_f64()
    .unwrap();
    assert!(drawn["chart_points"].as_u64().unwrap() > 100, "{drawn}");
    assert!(
        (drawn["chart_last_flexion_deg"].as_f64().unwrap() - live).abs() < 0.01,
        "{drawn} vs live {live}"
    );
    let bend = js(&c, "return window.bioglove.probe.max_bend_deg")
        .await
        .as_f64()
        .unwrap();
    let widest = expected[0].1.max(expected[1].1);
    assert!(
        (bend - widest).abs() <= TOLERANCE_DEG + 1.0,
        "the 3D view bent the hand {bend}° at most, the wrist went {widest}°"
    );

    open_finish_dialog(&c).await;
    let values = dialog_values(&c).await;
    for (field, truth) in expected {
        let shown: f64 = values[field].as_str().unwrap().parse().unwrap();
        assert!(
            (shown - truth).abs() <= TOLERANCE_DEG,
            "{field}: the page shows {shown}, the simulator's truth is {truth:.2}"
        );
    }
    click_button(&c, "Save & finish").await;
    let items = wait_on_server(&mut api, "SERIAL-01", 1).await;
    assert_eq!(items.len(), 1);
    assert_eq!(
        Some(server_raw_log_records(&mut api, items[0]["uuid"].as_str().unwrap()).await as u64),
        frames.as_u64(),
        "one raw-log record per frame decoded"
    );
    browser.close().await;
    app.finish().await;
}
