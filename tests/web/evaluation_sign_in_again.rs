//! Issue 12's absolute session lifetime during an evaluation, in headless Chromium: a clinician is
//! measuring when the sign-in ends; Save & finish is refused; the page says to sign in again and
//! keeps the evaluation; the clinician signs in in another tab and the page sends it, once, with
//! its raw log, on the new session's CSRF token.

use crate::chrome::{Browser, assert_accessible, shot, sign_in_at};
use crate::common::*;
use crate::evaluation_page::{
    click_button, js, open_finish_dialog, open_page, server_evaluations, server_raw_log_records,
    start, wait_for, wait_on_server,
};
use crate::on_both_engines;
use bioglove::db::Db;
use bioglove::web::startup::SESSION_COOKIE;
use fantoccini::Locator;

/// Moves the sign-in time of session `id` `hours` into the past (what 13 hours of measuring
/// would do, without waiting for them).
pub async fn signed_in_hours_ago(db: &Db, id: &str, hours: i64) {
    let (data,): (String,) = sqlx::query_as("SELECT data FROM sessions WHERE id = $1")
        .bind(id)
        .fetch_one(db.pool())
        .await
        .expect("the browser's session row");
    let mut v: serde_json::Value = serde_json::from_str(&data).unwrap();
    v["signed_in_at"] = serde_json::json!(bioglove::db::now_ms() - hours * 3_600_000);
    sqlx::query("UPDATE sessions SET data = $1 WHERE id = $2")
        .bind(v.to_string())
        .bind(id)
        .execute(db.pool())
        .await
        .unwrap();
}

async fn the_outbox_survives_the_end_of_the_sign_in(app: &TestApp) {
    let Some(browser) = Browser::start().await else {
        return;
    };
    let c = browser.client.clone();
    let _f = Fixture::seed(&app.db).await;
    let mut api = app.client();
    api.sign_in("a1", PW).await;

    sign_in_at(&c, &app.base, "a1").await;
    open_page(&c).await;
    start(&c, "E2E-012", "right").await;
    click_button(&c, "Virtual glove").await;
    assert!(wait_for(&c, "return window.bioglove.probe.frames > 80", 10).await);
    click_button(&c, "Disconnect").await;
    let frames = js(&c, "return window.bioglove.probe.frames").await;

    // The sign-in ends while the clinician measures (12 h is the default lifetime).
    let cookie = c.get_named_cookie(SESSION_COOKIE).await.unwrap();
    signed_in_hours_ago(&app.db, cookie.value(), 13).await;
    let old_token = js(
        &c,
        "return document.querySelector('input[name=csrf]').value",
    )
    .await;

    open_finish_dialog(&c).await;
    click_button(&c, "Save & finish").await;
    assert!(
        wait_for(
            &c,
            "return !document.getElementById('sign-in-again').hidden",
            10
        )
        .await,
        "the page asks to sign in again"
    );
    let notice = c
        .find(Locator::Id("sign-in-again"))
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(
        notice.contains("Your sign-in has ended") && notice.contains("Nothing is lost"),
        "{notice}"
    );
    let link = c.find(Locator::Id("sign-in-link")).await.unwrap();
    assert_eq!(
        link.attr("href").await.unwrap().as_deref(),
        Some("/sign-in")
    );
    assert_eq!(
        js(&c, "return document.activeElement.id").await,
        "sign-in-link",
        "the keyboard lands on the way out"
    );
    let state = js(
        &c,
        "return [...document.querySelectorAll('#outbox-list li')].map(li => li.textContent)",
    )
    .await;
    let state: Vec<String> = serde_json::from_value(state).unwrap();
    assert!(
        state.len() == 1 && state[0].contains("E2E-012") && state[0].contains("sign in again"),
        "kept in the outbox, saying why: {state:?}"
    );
    assert!(
        server_evaluations(&mut api, "E2E-012").await.is_empty(),
        "the server refused it"
    );
    assert_accessible(&c, "evaluation page, sign-in ended").await;
    shot(&c, "eval-12-sign-in-again").await;

    // The periodic retry changes nothing while signed out.
    js(
        &c,
        "window.dispatchEvent(new Event('online')); return true;",
    )
    .await;
    tokio::time::sleep(std::time::Duration::from_millis(500)).await;
    assert!(
        js(
            &c,
            "return !document.getElementById('sign-in-again').hidden"
        )
        .await
            == true
    );

    // Sign in again in another tab, as the notice says; the first tab is left alone.
    let first = c.window().await.unwrap();
    let tab = c.new_window(true).await.unwrap();
    c.switch_to_window(tab.handle).await.unwrap();
    sign_in_at(&c, &app.base, "a1").await;
    let items = wait_on_server(&mut api, "E2E-012", 1).await;
    assert_eq!(items.len(), 1, "sent once");
    assert_eq!(
        Some(server_raw_log_records(&mut api, items[0]["uuid"].as_str().unwrap()).await as u64),
        frames.as_u64(),
        "with its whole raw log"
    );
    c.close_window().await.unwrap();
    c.switch_to_window(first).await.unwrap();
    assert!(
        wait_for(
            &c,
            "return !document.getElementById('outbox-empty').hidden",
            10
        )
        .await,
        "the outbox is empty"
    );
    assert!(js(&c, "return document.getElementById('sign-in-again').hidden").await == true);
    // The page took the new session's token: its forms work without a reload.
    let new_token = js(
        &c,
        "return document.querySelector('input[name=csrf]').value",
    )
    .await;
    assert_ne!(new_token, old_token);
    click_button(&c, "Sign out").await;
    c.wait()
        .for_element(Locator::Id("username"))
        .await
        .expect("signed out with the page's refreshed token");
    assert_eq!(server_evaluations(&mut api, "E2E-012").await.len(), 1);

    browser.close().await;
}
on_both_engines!(
    the_outbox_survives_the_end_of_the_sign_in_both,
    the_outbox_survives_the_end_of_the_sign_in
);
