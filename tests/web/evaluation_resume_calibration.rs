//! Issue 9's remaining parts of the evaluation page, in headless Chromium: a reload mid-evaluation
//! brings back the measurement buttons' modes and the neutral pose (not only the maxima); the
//! calibration panel against a fake Bluetooth glove that answers `cal` with ACK1–ACK3 as the
//! virtual glove does, and one that never answers (the retries, then the failure).

use crate::chrome::{Browser, assert_accessible, shot, sign_in_at};
use crate::common::*;
use crate::evaluation_page::{click_button, js, open_page, start, wait_for};
use crate::on_both_engines;
use bioglove_core::protocol::ble;
use fantoccini::{Client, Locator};
use serde_json::{Value, json};

/// The live angles, the three pairs' modes and the maxima the module shows.
async fn state(c: &Client) -> Value {
    js(
        c,
        "const v = window.bioglove.view(); return { angles: v.live.angles, maxima: v.maxima, \
         modes: [v.live.flexion_extension.mode, v.live.pronation_supination.mode, v.live.radial_ulnar.mode] };",
    )
    .await
}

fn largest_difference(a: &Value, b: &Value, keys: &[&str]) -> f64 {
    keys.iter()
        .map(|k| (a[k].as_f64().unwrap() - b[k].as_f64().unwrap()).abs())
        .fold(0.0, f64::max)
}

async fn a_reload_keeps_modes_and_neutral(app: &TestApp) {
    let Some(browser) = Browser::start().await else {
        return;
    };
    let c = browser.client.clone();
    let _f = Fixture::seed(&app.db).await;
    sign_in_at(&c, &app.base, "a1").await;
    open_page(&c).await;
    start(&c, "RES-001", "right").await;
    click_button(&c, "Virtual glove").await;
    // A neutral taken away from the straight wrist changes every later angle.
    assert!(
        wait_for(
            &c,
            "const a = window.bioglove.view()?.live.angles; return !!a && \
             Math.max(Math.abs(a.flexion_extension_deg), Math.abs(a.radial_ulnar_deg), Math.abs(a.pronation_supination_deg)) > 15",
            30
        )
        .await,
        "the virtual glove moves the wrist"
    );
    click_button(&c, "Set neutral").await;
    c.find(Locator::Css("button[data-toggle=flexion_extension]"))
        .await
        .unwrap()
        .click()
        .await
        .unwrap();
    let frames = js(&c, "return window.bioglove.probe.frames")
        .await
        .as_u64()
        .unwrap();
    assert!(
        wait_for(
            &c,
            &format!("return window.bioglove.probe.frames > {}", frames + 40),
            10
        )
        .await
    );
    click_button(&c, "Disconnect").await;
    let before = state(&c).await;
    assert_eq!(before["modes"], json!(["maximum", "live", "live"]));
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
    assert!(wait_for(&c, "return !document.getElementById('resume').hidden", 5).await);
    click_button(&c, "Resume").await;
    assert!(wait_for(&c, "return !document.getElementById('record').hidden", 5).await);
    let after = state(&c).await;
    assert_eq!(
        after["modes"], before["modes"],
        "the buttons come back as they were"
    );
    let toggle = c
        .find(Locator::Css("button[data-toggle=flexion_extension]"))
        .await
        .unwrap();
    assert_eq!(toggle.text().await.unwrap(), "Maximum");
    assert_eq!(
        toggle.attr("aria-pressed").await.unwrap().as_deref(),
        Some("true")
    );
    let angles = [
        "flexion_extension_deg",
        "radial_ulnar_deg",
        "pronation_supination_deg",
    ];
    let moved = largest_difference(&before["angles"], &after["angles"], &angles);
    assert!(
        moved < 0.5,
        "the same angles, so the same neutral: {} vs {}",
        before["angles"],
        after["angles"]
    );
    let maxima = [
        "flexion_deg",
        "extension_deg",
        "pronation_deg",
        "supination_deg",
    ];
    assert!(largest_difference(&before["maxima"], &after["maxima"], &maxima) < 0.5);
    shot(&c, "eval-9-resumed-modes").await;
    browser.close().await;
}
on_both_engines!(
    a_reload_keeps_modes_and_neutral_both,
    a_reload_keeps_modes_and_neutral
);

/// A fake `navigator.bluetooth` glove for the calibration: it sends nothing until written to;
/// when `window.fakeGlove.answer` is true, `cal` gets ACK1 at once, ACK2 and ACK3 1.5 s apart
/// (the real glove takes about 19 s per stage). Writes are in `window.fakeGlove.written`.
const FAKE_CAL_BLE: &str = r#"
const ids = JSON.parse(arguments[0]);
const fake = { written: '', answer: true, sent: [] };
window.fakeGlove = fake;
class Characteristic extends EventTarget {
  constructor(uuid) { super(); this.uuid = uuid; this.value = null; }
  async startNotifications() { return this; }
  async writeValueWithoutResponse(b) {
    fake.written += String.fromCharCode(...new Uint8Array(b.buffer || b));
    if (fake.answer && fake.written.endsWith('cal')) {
      const send = (text) => { fake.sent.push(text); tx.value = new DataView(new TextEncoder().encode(text).buffer); tx.dispatchEvent(new Event('characteristicvaluechanged')); };
      setTimeout(() => send('ACK1'), 100);
      setTimeout(() => send('ACK2'), 1600);
      setTimeout(() => send('ACK3'), 3100);
    }
  }
  async writeValue(b) { return this.writeValueWithoutResponse(b); }
}
const tx = new Characteristic(ids.tx), rx = new Characteristic(ids.rx);
const device = new EventTarget();
device.name = 'BioGlove (fake)';
const service = { async getCharacteristic(u) { if (u === ids.tx) { return tx; } if (u === ids.rx) { return rx; } throw new DOMException('no such characteristic', 'NotFoundError'); } };
device.gatt = { connected: false, async connect() { this.connected = true; return { device, async getPrimaryService() { return service; } }; }, disconnect() { this.connected = false; } };
Object.defineProperty(navigator, 'bluetooth', { configurable: true, get: () => ({ async requestDevice() { return device; } }) });
"#;

async fn current_stage(c: &Client) -> Value {
    js(
        c,
        "return document.querySelector('.cal-stages li[aria-current=step]')?.dataset.phase ?? null",
    )
    .await
}

async fn calibration_succeeds_and_times_out(app: &TestApp) {
    let Some(browser) = Browser::start().await else {
        return;
    };
    let c = browser.client.clone();
    let _f = Fixture::seed(&app.db).await;
    sign_in_at(&c, &app.base, "a1").await;
    open_page(&c).await;
    start(&c, "CAL-001", "right").await;
    let ids =
        json!({"tx": ble::TX_CHARACTERISTIC_UUID, "rx": ble::RX_CHARACTERISTIC_UUID}).to_string();
    c.execute(FAKE_CAL_BLE, vec![json!(ids)]).await.unwrap();
    click_button(&c, "Connect glove").await;
    assert!(
        wait_for(
            &c,
            "return !document.getElementById('disconnect').disabled",
            10
        )
        .await
    );

    // Answered: the three stages in turn, then done.
    click_button(&c, "Calibrate").await;
    assert!(wait_for(&c, "return window.fakeGlove.sent.includes('ACK1')", 10).await);
    assert!(
        wait_for(
            &c,
            "return document.querySelector('.cal-stages li[data-phase=hand]').getAttribute('aria-current') === 'step' \
             || window.fakeGlove.sent.includes('ACK2')",
            5
        )
        .await
    );
    if !js(&c, "return window.fakeGlove.sent.includes('ACK2')")
        .await
        .as_bool()
        .unwrap()
    {
        assert_eq!(current_stage(&c).await, "hand");
        let status = js(
            &c,
            "return document.getElementById('cal-status').textContent",
        )
        .await;
        assert!(
            status.as_str().unwrap().contains("s left in this stage"),
            "{status}"
        );
        assert_accessible(&c, "evaluation page, calibrating").await;
        shot(&c, "eval-9-calibration-hand").await;
    }
    assert!(
        wait_for(
            &c,
            "return document.getElementById('cal-status').textContent.startsWith('Calibration done')",
            10
        )
        .await,
        "ACK3 ends it: {}",
        js(&c, "return document.getElementById('cal-status').textContent").await
    );
    assert_eq!(
        js(&c, "return window.fakeGlove.written").await,
        "cal",
        "one request, answered at once"
    );
    assert!(js(&c, "return document.getElementById('cal-cancel').hidden").await == true);
    shot(&c, "eval-9-calibration-done").await;

    // Never answered: `cal` is repeated every second, ten times, then the failure is shown.
    js(
        &c,
        "window.fakeGlove.answer = false; window.fakeGlove.written = ''; return true;",
    )
    .await;
    click_button(&c, "Calibrate").await;
    assert!(
        wait_for(
            &c,
            "return document.getElementById('cal-status').textContent.includes('attempt 2 of 10')",
            5
        )
        .await,
        "the page counts the attempts"
    );
    assert_eq!(current_stage(&c).await, "requesting");
    assert!(
        wait_for(
            &c,
            "return document.getElementById('cal-status').textContent.startsWith('Calibration failed')",
            20
        )
        .await
    );
    let status = js(
        &c,
        "return document.getElementById('cal-status').textContent",
    )
    .await;
    assert!(
        status
            .as_str()
            .unwrap()
            .contains("the glove did not answer after 10 attempts"),
        "{status}"
    );
    assert_eq!(
        js(&c, "return window.fakeGlove.written").await,
        "cal".repeat(10),
        "ten requests"
    );
    assert_accessible(&c, "evaluation page, calibration failed").await;
    shot(&c, "eval-9-calibration-failed").await;
    browser.close().await;
}
on_both_engines!(
    calibration_succeeds_and_times_out_both,
    calibration_succeeds_and_times_out
);
