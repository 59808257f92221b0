//! The outbox belongs to the user who recorded: in headless Chromium, a1's unsent evaluation is
//! never shown to, nor sent as, a2 who signs in in the same browser, and it goes to the server,
//! once and as a1's, as soon as a1 signs in again. Both ways a page can meet the other user: its
//! sign-in had ended before (it was waiting for one), or the session was replaced under the open
//! page (the upload meets the new session with the old session's CSRF token).

use crate::chrome::{Browser, assert_accessible, shot, sign_in, sign_in_at};
use crate::common::*;
use crate::evaluation_page::{
    click_button, click_sign_out, js, open_finish_dialog, open_page, server_evaluations,
    server_raw_log_records, start, wait_for, wait_on_server,
};
use crate::evaluation_sign_in_again::signed_in_hours_ago;
use crate::on_both_engines;
use bioglove::web::startup::SESSION_COOKIE;
use fantoccini::{Client, Locator};
use std::time::Duration;

/// Records a short virtual-glove evaluation of `patient` and opens the finish dialog; answers
/// the number of frames recorded.
async fn record(c: &Client, patient: &str) -> u64 {
    start(c, patient, "right").await;
    click_button(c, "Virtual glove").await;
    assert!(wait_for(c, "return window.bioglove.probe.frames > 80", 10).await);
    click_button(c, "Disconnect").await;
    let frames = js(c, "return window.bioglove.probe.frames")
        .await
        .as_u64()
        .unwrap();
    open_finish_dialog(c).await;
    frames
}

/// Signs out from the account bar; `unsent` is how many evaluations the sign-out must warn about
/// (0: it must not ask). The warning is accepted.
async fn sign_out(c: &Client, unsent: usize) {
    match (unsent, click_sign_out(c, unsent > 0).await) {
        (0, None) => {}
        (0, Some(text)) => panic!("signing out with nothing unsent asked: {text}"),
        (n, Some(text)) => {
            let what = if n == 1 {
                "1 evaluation has"
            } else {
                "evaluations have"
            };
            assert!(text.contains(what), "{text}");
            c.accept_alert().await.unwrap();
        }
        (n, None) => panic!("signing out with {n} unsent evaluation(s) did not ask"),
    }
    c.wait()
        .at_most(Duration::from_secs(10))
        .for_element(Locator::Id("username"))
        .await
        .expect("the sign-in form after signing out");
}

/// The notice's text once it says the browser belongs to someone else now.
async fn other_user_notice(c: &Client) -> String {
    assert!(
        wait_for(
            c,
            "return !document.getElementById('sign-in-again').hidden && \
             !document.getElementById('sign-in-other').hidden",
            10
        )
        .await,
        "the page says another user is signed in"
    );
    c.find(Locator::Id("sign-in-other"))
        .await
        .unwrap()
        .text()
        .await
        .unwrap()
}

async fn outbox_items(c: &Client) -> Vec<String> {
    serde_json::from_value(
        js(
            c,
            "return [...document.querySelectorAll('#outbox-list li')].map(li => li.textContent)",
        )
        .await,
    )
    .unwrap()
}

/// Every evaluation of `patient` on the server was uploaded by `user`, with all `frames`.
async fn sent_once_by(api: &mut TestClient, patient: &str, user: &str, frames: u64) {
    let items = wait_on_server(api, patient, 1).await;
    assert_eq!(items.len(), 1, "{patient} sent once");
    assert_eq!(items[0]["uploaded_by"], user, "{patient} is {user}'s");
    let uuid = items[0]["uuid"].as_str().unwrap();
    assert_eq!(
        server_raw_log_records(api, uuid).await as u64,
        frames,
        "{patient}'s whole raw log"
    );
}

/// a1's page (the current window) says that the browser is signed in as someone else and keeps
/// `patient`'s evaluation alone in its outbox; a second later none of it has reached the server.
/// Returns the outbox's items.
async fn kept_for_a1_and_not_sent(c: &Client, api: &mut TestClient, patient: &str) -> Vec<String> {
    let text = other_user_notice(c).await;
    assert!(text.contains("signed in as someone else"), "{text}");
    let kept = outbox_items(c).await;
    assert!(
        kept.len() == 1 && kept[0].contains(patient),
        "still kept for a1: {kept:?}"
    );
    tokio::time::sleep(Duration::from_secs(1)).await;
    assert!(
        server_evaluations(api, patient).await.is_empty(),
        "nothing sent as a2"
    );
    kept
}

async fn the_outbox_stays_with_its_user(app: &TestApp) {
    let Some(browser) = Browser::start().await else {
        return;
    };
    let c = browser.client.clone();
    let _f = Fixture::seed(&app.db).await;
    let mut api = app.client();
    api.sign_in("admin", PW).await;

    // --- 1. a1's sign-in ends while measuring; a2 signs in in another tab. -------------------
    sign_in_at(&c, &app.base, "a1").await;
    open_page(&c).await;
    let frames_1 = record(&c, "E2E-031").await;
    let cookie = c.get_named_cookie(SESSION_COOKIE).await.unwrap();
    signed_in_hours_ago(&app.db, cookie.value(), 13).await;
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
    let first = c.window().await.unwrap();
    let tab = c.new_window(true).await.unwrap();
    c.switch_to_window(tab.handle.clone()).await.unwrap();
    sign_in_at(&c, &app.base, "a2").await;

    // a2's own evaluation page shows none of a1's and sends nothing.
    open_page(&c).await;
    assert!(
        js(&c, "return !document.getElementById('outbox-empty').hidden").await == true,
        "a2's outbox is empty: {:?}",
        outbox_items(&c).await
    );
    assert!(
        js(&c, "return document.getElementById('resume').hidden").await == true,
        "no resume offered to a2"
    );
    c.switch_to_window(first.clone()).await.unwrap();
    kept_for_a1_and_not_sent(&c, &mut api, "E2E-031").await;
    assert_accessible(&c, "evaluation page, someone else signed in").await;
    shot(&c, "eval-outbox-other-user").await;

    // a2 signs out (nothing of theirs unsent: no question) and a1 signs in: sent, as a1's.
    c.switch_to_window(tab.handle.clone()).await.unwrap();
    sign_out(&c, 0).await;
    sign_in(&c, "a1").await;
    sent_once_by(&mut api, "E2E-031", "a1", frames_1).await;
    c.switch_to_window(first.clone()).await.unwrap();
    assert!(
        wait_for(
            &c,
            "return !document.getElementById('outbox-empty').hidden && \
             document.getElementById('sign-in-again').hidden",
            10
        )
        .await,
        "a1's page is back to normal, its outbox empty"
    );

    // --- 2. The session is replaced under a1's open page (sign-out, a2 signs in). ------------
    let frames_2 = record(&c, "E2E-032").await;
    c.switch_to_window(tab.handle.clone()).await.unwrap();
    // The recording in a1's tab is in the outbox, so the sign-out warns about it.
    sign_out(&c, 1).await;
    sign_in(&c, "a2").await;
    c.switch_to_window(first.clone()).await.unwrap();
    click_button(&c, "Save & finish").await;
    let kept = kept_for_a1_and_not_sent(&c, &mut api, "E2E-032").await;
    assert!(
        kept[0].contains("someone else"),
        "kept, saying why: {kept:?}"
    );
    c.switch_to_window(tab.handle.clone()).await.unwrap();
    sign_out(&c, 0).await;
    sign_in(&c, "a1").await;
    sent_once_by(&mut api, "E2E-032", "a1", frames_2).await;
    assert_eq!(server_evaluations(&mut api, "E2E-031").await.len(), 1);

    browser.close().await;
}
on_both_engines!(
    the_outbox_stays_with_its_user_both,
    the_outbox_stays_with_its_user
);
