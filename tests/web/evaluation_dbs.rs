//! Issue 11's stimulation settings from the evaluation page, in headless Chromium: two rigidity
//! trials of one surgery through "Save & continue", the setting entered from the keyboard, kept
//! from the first trial to the second (one value changed), sent with each upload, and listed by
//! the session page with the best trial first.

use crate::chrome::{Browser, assert_accessible, shot, sign_in_at};
use crate::common::*;
use crate::evaluation_page::{
    click_button, dialog_values, js, open_finish_dialog, open_page, start, wait_for, wait_on_server,
};
use crate::on_both_engines;
use fantoccini::{Client, Locator, key::Key};
use std::time::Duration;

/// Replaces the value of the finish dialog's input `name` by typing `text`.
async fn type_into(c: &Client, name: &str, text: &str) {
    let input = c
        .find(Locator::Css(&format!("#finish-form [name='{name}']")))
        .await
        .unwrap_or_else(|e| panic!("input {name}: {e}"));
    input.clear().await.unwrap();
    input.send_keys(text).await.unwrap();
}

async fn two_trials_of_one_surgery(app: &TestApp) {
    let Some(browser) = Browser::start().await else {
        return;
    };
    let c = browser.client.clone();
    let _f = Fixture::seed(&app.db).await;
    let mut api = app.client();
    api.sign_in("a1", PW).await;

    sign_in_at(&c, &app.base, "a1").await;
    open_page(&c).await;
    start(&c, "DBS-001", "right").await;
    click_button(&c, "Virtual glove").await;
    assert!(wait_for(&c, "return window.bioglove.probe.frames > 80", 10).await);

    // Trial 1: the setting, typed; the checkbox and the side from the keyboard.
    open_finish_dialog(&c).await;
    assert!(js(&c, "return document.getElementById('dbs-fields').hidden").await == true);
    let on = c.find(Locator::Id("f-dbs-on")).await.unwrap();
    on.send_keys(" ").await.unwrap();
    assert!(
        js(&c, "return !document.getElementById('dbs-fields').hidden").await == true,
        "the space bar shows the setting's fields"
    );
    let side = c.find(Locator::Id("f-dbs-side")).await.unwrap();
    side.send_keys("L").await.unwrap();
    assert_eq!(
        js(&c, "return document.getElementById('f-dbs-side').value").await,
        "left"
    );
    type_into(&c, "dbs.electrode_track", "central").await;
    type_into(&c, "dbs.depth_mm", "-1.5").await;
    type_into(&c, "dbs.contact", "2").await;
    type_into(&c, "dbs.pulse_width_us", "60").await;
    type_into(&c, "dbs.frequency_hz", "130").await;
    type_into(&c, "max_rigidity_improvement", "20").await;
    // The amplitude forgotten: refused in the page, nothing saved.
    click_button(&c, "Save & continue").await;
    let errors = c
        .find(Locator::Id("finish-errors"))
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(
        errors.contains("Amplitude (mA) must be a number"),
        "{errors}"
    );
    assert_eq!(
        js(&c, "return document.activeElement.id").await,
        "f-dbs-amplitude",
        "the keyboard lands on the field to fix"
    );
    assert!(js(&c, "return document.getElementById('finish-dialog').open").await == true);
    assert_accessible(&c, "finish dialog with the stimulation setting").await;
    shot(&c, "eval-11-dbs-dialog").await;
    c.find(Locator::Id("f-dbs-amplitude"))
        .await
        .unwrap()
        .send_keys(&format!("1.5{}", char::from(Key::Enter)))
        .await
        .unwrap();
    // Enter in a field leaves the dialog open (it has no submit button); the button saves.
    click_button(&c, "Save & continue").await;
    assert!(
        wait_for(
            &c,
            "return !document.getElementById('finish-dialog').open",
            5
        )
        .await,
        "saved"
    );
    let first = wait_on_server(&mut api, "DBS-001", 1).await;

    // Trial 2: the dialog keeps the setting; only the amplitude changes.
    tokio::time::sleep(Duration::from_millis(500)).await;
    open_finish_dialog(&c).await;
    let v = dialog_values(&c).await;
    for (name, kept) in [
        ("dbs.side", "left"),
        ("dbs.electrode_track", "central"),
        ("dbs.depth_mm", "-1.5"),
        ("dbs.contact", "2"),
        ("dbs.amplitude_ma", "1.5"),
        ("dbs.pulse_width_us", "60"),
        ("dbs.frequency_hz", "130"),
    ] {
        assert_eq!(v[name], kept, "{name} kept from the first trial");
    }
    assert!(js(&c, "return document.getElementById('f-dbs-on').checked").await == true);
    type_into(&c, "dbs.amplitude_ma", "3").await;
    type_into(&c, "max_rigidity_improvement", "45").await;
    click_button(&c, "Save & continue").await;
    assert!(
        wait_for(
            &c,
            "return !document.getElementById('finish-dialog').open",
            5
        )
        .await
    );

    let items = wait_on_server(&mut api, "DBS-001", 2).await;
    assert_eq!(items.len(), 2);
    let trial = |amplitude: f64| {
        items
            .iter()
            .find(|e| e["dbs"]["amplitude_ma"].as_f64() == Some(amplitude))
            .unwrap_or_else(|| panic!("a trial at {amplitude} mA: {items:?}"))
    };
    let (t1, t2) = (trial(1.5), trial(3.0));
    assert_eq!(t1["uuid"], first[0]["uuid"]);
    assert_eq!(
        t1["dbs"]["session_uuid"], t2["dbs"]["session_uuid"],
        "one session for the surgery"
    );
    for t in [t1, t2] {
        assert_eq!(t["dbs"]["side"], "left");
        assert_eq!(t["dbs"]["electrode_track"], "central");
        assert_eq!(t["dbs"]["depth_mm"], -1.5);
        assert_eq!(t["dbs"]["contact"], 2);
        assert_eq!(t["dbs"]["pulse_width_us"], 60.0);
        assert_eq!(t["dbs"]["frequency_hz"], 130.0);
    }
    assert_eq!(t1["max_rigidity_improvement"], 20.0);
    assert_eq!(t2["max_rigidity_improvement"], 45.0);

    // The session page, reached from a trial's detail page, lists both, best first.
    click_button(&c, "Disconnect").await;
    c.goto(&format!("{}/evaluations?patient=DBS-001", app.base))
        .await
        .unwrap();
    c.find(Locator::XPath(
        "(//*[@id='results']//a[@title='This evaluation'])[1]",
    ))
    .await
    .expect("a trial in the table")
    .click()
    .await
    .unwrap();
    c.wait()
        .at_most(Duration::from_secs(10))
        .for_element(Locator::LinkText("The session's trials"))
        .await
        .expect("the detail page links to the session")
        .click()
        .await
        .unwrap();
    c.wait()
        .at_most(Duration::from_secs(10))
        .for_element(Locator::Id("trials"))
        .await
        .unwrap();
    let rows = js(
        &c,
        "return [...document.querySelectorAll('#trials tbody tr')].map(r => [...r.cells].map(td => td.textContent.trim()))",
    )
    .await;
    let rows: Vec<Vec<String>> = serde_json::from_value(rows).unwrap();
    assert_eq!(rows.len(), 2, "{rows:?}");
    // Rank, improvement, track, depth, contact, amplitude, pulse width, frequency.
    assert!(rows[0][0].contains("best"), "{rows:?}");
    assert_eq!(
        &rows[0][1..8],
        ["45.0", "central", "-1.5", "2", "3.0", "60", "130"]
    );
    assert_eq!(
        &rows[1][1..8],
        ["20.0", "central", "-1.5", "2", "1.5", "60", "130"]
    );
    let best = c
        .find(Locator::Id("best-setting"))
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(best.contains("3.0 mA"), "{best}");
    assert_accessible(&c, "DBS session page").await;
    shot(&c, "eval-11-dbs-session").await;

    browser.close().await;
}
on_both_engines!(two_trials_of_one_surgery_both, two_trials_of_one_surgery);
