//! Headless Chromium signs in, filters the table live, discards an evaluation; screenshots are
//! kept under `$CARGO_TARGET_TMPDIR/screenshots/` as artifacts.

use crate::chrome::{Browser, assert_accessible, screenshots, sign_in};
use crate::common::*;
use bioglove::db::evaluations::{self, Scope};
use fantoccini::Locator;
use std::time::Duration;

async fn summary_contains(c: &fantoccini::Client, text: &str) -> bool {
    for _ in 0..100 {
        if let Ok(el) = c.find(Locator::Css("#results .summary")).await
            && el.text().await.is_ok_and(|t| t.starts_with(text))
        {
            return true;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    false
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn chromium_signs_in_filters_and_discards() {
    let Some(browser) = Browser::start().await else {
        return;
    };
    let app = TestApp::spawn(Engine::Sqlite).await.unwrap();
    let f = Fixture::seed(&app.db).await;
    for i in 0..40 {
        add_evaluation(
            &app.db,
            f.a2,
            &format!("OLD-{i:02}"),
            1_600_000_000_000 + i * 86_400_000,
            "right",
            30.0 + i as f64,
            false,
        )
        .await;
    }

    let c = browser.client.clone();
    let shots = screenshots();

    c.goto(&format!("{}/sign-in", app.base)).await.unwrap();
    std::fs::write(shots.join("1-sign-in.png"), c.screenshot().await.unwrap()).unwrap();
    assert_accessible(&c, "sign-in").await;
    sign_in(&c, "a1").await;
    assert!(
        summary_contains(&c, "46 evaluations").await,
        "the user's institution has 46 evaluations"
    );
    // The script ran under the CSP: timestamps are in local time now.
    assert!(
        !c.find_all(Locator::Css("time[data-local='1']"))
            .await
            .unwrap()
            .is_empty()
    );
    std::fs::write(
        shots.join("2-evaluations.png"),
        c.screenshot().await.unwrap(),
    )
    .unwrap();
    assert_accessible(&c, "evaluations").await;
    c.goto(&format!("{}/account/password", app.base))
        .await
        .unwrap();
    assert_accessible(&c, "change password").await;
    c.goto(&format!("{}/evaluations", app.base)).await.unwrap();
    assert!(summary_contains(&c, "46 evaluations").await);

    let url_before = c.current_url().await.unwrap();
    c.find(Locator::Id("f-patient"))
        .await
        .unwrap()
        .send_keys("a1-pat")
        .await
        .unwrap();
    assert!(
        summary_contains(&c, "3 evaluations").await,
        "live filter without reload"
    );
    let url_after = c.current_url().await.unwrap();
    assert_eq!(url_after.path(), url_before.path());
    assert!(
        url_after
            .query()
            .unwrap_or_default()
            .contains("patient=a1-pat"),
        "the filter is in the address bar"
    );
    std::fs::write(shots.join("3-filtered.png"), c.screenshot().await.unwrap()).unwrap();

    // A date filter sends the browser's UTC offset on that date (daylight saving time).
    let tz_from = c
        .execute(
            "var d = document.getElementById('f-from'); d.value = '2020-01-01'; \
             d.dispatchEvent(new Event('input', {bubbles: true})); \
             return document.querySelector('input[name=tz_from]').value;",
            vec![],
        )
        .await
        .unwrap();
    let tz_from = tz_from.as_str().unwrap_or_default().to_owned();
    assert!(
        tz_from.parse::<i64>().is_ok(),
        "offset of the date: {tz_from:?}"
    );
    let mut sent = false;
    for _ in 0..50 {
        let q = c
            .current_url()
            .await
            .unwrap()
            .query()
            .unwrap_or_default()
            .to_owned();
        if q.contains("from=2020-01-01") && q.contains(&format!("tz_from={tz_from}")) {
            sent = true;
            break;
        }
        tokio::time::sleep(std::time::Duration::from_millis(100)).await;
    }
    assert!(sent, "the date and its offset went with the live filter");
    assert!(summary_contains(&c, "3 evaluations").await);

    c.find(Locator::Css("#results button.danger"))
        .await
        .unwrap()
        .click()
        .await
        .unwrap();
    let left = summary_contains(&c, "2 evaluations").await;
    std::fs::write(shots.join("4-discarded.png"), c.screenshot().await.unwrap()).unwrap();
    assert!(left, "the discarded evaluation left the table");
    let msg = c
        .find(Locator::Id("messages"))
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(msg.contains("discarded"), "{msg}");
    std::fs::write(shots.join("4-discarded.png"), c.screenshot().await.unwrap()).unwrap();
    let mut discarded = 0;
    for id in &f.eval_a1 {
        if evaluations::get(&app.db, Scope::Everything, *id)
            .await
            .unwrap()
            .unwrap()
            .discarded
        {
            discarded += 1;
        }
    }
    assert_eq!(discarded, 1);

    // Tablet width: the page still works.
    c.set_window_size(820, 1180).await.unwrap();
    c.goto(&format!("{}/evaluations/{}", app.base, f.eval_a1[1]))
        .await
        .unwrap();
    c.wait()
        .at_most(Duration::from_secs(5))
        .for_element(Locator::Css(".detail-grid"))
        .await
        .unwrap();
    std::fs::write(
        shots.join("5-detail-tablet.png"),
        c.screenshot().await.unwrap(),
    )
    .unwrap();
    assert_accessible(&c, "evaluation detail").await;

    // The administrator sees the discarded evaluation greyed.
    c.set_window_size(1280, 800).await.unwrap();
    c.find(Locator::Css("form[action='/sign-out'] button"))
        .await
        .unwrap()
        .click()
        .await
        .unwrap();
    c.wait()
        .at_most(Duration::from_secs(5))
        .for_element(Locator::Id("username"))
        .await
        .unwrap();
    sign_in(&c, "admin").await;
    c.find(Locator::Id("f-patient"))
        .await
        .unwrap()
        .send_keys("PAT")
        .await
        .unwrap();
    assert!(
        summary_contains(&c, "9 evaluations").await,
        "all institutions, discarded included"
    );
    assert_eq!(
        c.find_all(Locator::Css("#results tr.discarded"))
            .await
            .unwrap()
            .len(),
        1
    );
    std::fs::write(
        shots.join("6-admin-evaluations.png"),
        c.screenshot().await.unwrap(),
    )
    .unwrap();
    assert_accessible(&c, "admin evaluations").await;
    for page in ["/admin/users", "/admin/institutions", "/admin/audit"] {
        c.goto(&format!("{}{page}", app.base)).await.unwrap();
        assert_accessible(&c, page).await;
    }

    browser.close().await;
    app.finish().await;
    eprintln!("screenshots in {}", shots.display());
}
