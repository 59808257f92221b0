//! Issue 9's preferences page: targets per movement stored per user (the API's store), shown
//! as "% of target" by the evaluation page's bars; "Restore defaults"; bad input refused with
//! nothing stored; axe-core clean. The form works without JavaScript (plain POSTs, tested here
//! over HTTP as well as in Chromium).

use crate::chrome::{Browser, assert_accessible, shot, sign_in_at};
use crate::common::*;
use crate::evaluation_page::{click_button, js, open_finish_dialog, open_page, start, wait_for};
use crate::on_both_engines;
use fantoccini::{Client, Locator};
use serde_json::Value;

async fn api_targets(api: &mut TestClient) -> Value {
    let r = api.get("/api/v1/preferences").await;
    assert_eq!(r.status, 200, "{}", r.body);
    serde_json::from_str::<Value>(&r.body).unwrap()["targets"].clone()
}

/// After a form post: waits for the answer page's message, checks it says `message` and that the
/// flexion input now reads `flexion` (the page reloads, so the old page must not be read).
async fn assert_answer(c: &Client, message: &str, flexion: &str) {
    let flash = c
        .wait()
        .for_element(Locator::Css(".flash"))
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(flash.contains(message), "{flash}");
    let value = c.find(Locator::Id("target-flexion")).await.unwrap();
    assert_eq!(value.prop("value").await.unwrap().as_deref(), Some(flexion));
}

/// Records with the virtual glove until some flexion is measured; the flexion bar's
/// (maximum, % of target shown, target the module uses).
async fn flexion_bar(c: &Client, base: &str, patient: &str) -> (f64, f64, f64) {
    c.goto(&format!("{base}/evaluations")).await.unwrap();
    open_page(c).await;
    start(c, patient, "right").await;
    click_button(c, "Virtual glove").await;
    assert!(
        wait_for(
            c,
            "return parseFloat(document.querySelector('.side[data-side=positive] .max-value').textContent) > 10",
            // The virtual glove runs at the glove's pace; a loaded machine slows the page's timers.
            45
        )
        .await,
        "the virtual glove flexes the wrist"
    );
    click_button(c, "Disconnect").await;
    let v = js(
        c,
        "const s = document.querySelector('.measure[data-pair=flexion_extension] .side[data-side=positive]'); \
         return [parseFloat(s.querySelector('.max-value').textContent), parseFloat(s.querySelector('.pct').textContent), \
                 window.bioglove.view().targets.flexion];",
    )
    .await;
    let v: (f64, f64, f64) = serde_json::from_value(v).unwrap();
    // Done with it: finished and uploaded, so the next visit starts afresh.
    open_finish_dialog(c).await;
    click_button(c, "Save & finish").await;
    assert!(
        wait_for(
            c,
            "return !document.getElementById('outbox-empty').hidden",
            20
        )
        .await
    );
    v
}

async fn preferences_set_the_evaluation_pages_targets(app: &TestApp) {
    let Some(browser) = Browser::start().await else {
        return;
    };
    let c = browser.client.clone();
    let _f = Fixture::seed(&app.db).await;
    let mut api = app.client();
    api.sign_in("a1", PW).await;

    sign_in_at(&c, &app.base, "a1").await;
    c.find(Locator::LinkText("Preferences"))
        .await
        .expect("the account links to the preferences")
        .click()
        .await
        .unwrap();
    let flexion = c.find(Locator::Id("target-flexion")).await.unwrap();
    assert_eq!(flexion.prop("value").await.unwrap().as_deref(), Some("80"));
    assert_accessible(&c, "preferences page").await;
    flexion.clear().await.unwrap();
    flexion.send_keys("40").await.unwrap();
    click_button(&c, "Save targets").await;
    assert_answer(&c, "Targets saved", "40").await;
    let t = api_targets(&mut api).await;
    assert_eq!(t["flexion"], 40.0, "stored through the API's store: {t}");
    assert_eq!(t["extension"], 70.0, "the others unchanged: {t}");
    assert_accessible(&c, "preferences page, saved").await;
    shot(&c, "prefs-1-saved").await;

    // The evaluation page's bar uses the saved target.
    let (max, pct, target) = flexion_bar(&c, &app.base, "PREF-001").await;
    assert_eq!(target, 40.0);
    assert!(
        (pct - max / 40.0 * 100.0).abs() <= 1.0,
        "flexion max {max}° shows {pct} % of a 40° target"
    );

    // Restore defaults: back to 80° here and on the evaluation page.
    c.goto(&format!("{}/account/preferences", app.base))
        .await
        .unwrap();
    click_button(&c, "Restore defaults").await;
    assert_answer(&c, "Default targets restored", "80").await;
    assert_eq!(api_targets(&mut api).await["flexion"], 80.0);
    let (max, pct, target) = flexion_bar(&c, &app.base, "PREF-002").await;
    assert_eq!(target, 80.0);
    assert!(
        (pct - max / 80.0 * 100.0).abs() <= 1.0,
        "flexion max {max}° shows {pct} % of the default 80° target"
    );
    browser.close().await;
}
on_both_engines!(
    preferences_set_the_evaluation_pages_targets_both,
    preferences_set_the_evaluation_pages_targets
);

/// Without JavaScript: the form posts; a bad value is refused with its field named and marked,
/// and nothing is stored.
async fn preferences_form_refuses_bad_targets(app: &TestApp) {
    let _f = Fixture::seed(&app.db).await;
    let mut c = app.client();
    c.sign_in("a1", PW).await;
    let fields = |flexion: &'static str| {
        vec![
            ("flexion", flexion),
            ("extension", "60"),
            ("pronation", "85"),
            ("supination", "85"),
            ("radial_deviation", "20"),
            ("ulnar_deviation", "30"),
        ]
    };
    c.post("/account/preferences", &fields("55.5"))
        .await
        .assert_redirect("/account/preferences");
    let page = c.get("/account/preferences").await;
    assert!(
        page.body.contains("Targets saved"),
        "{}",
        head(&page.body, 2000)
    );
    assert!(page.body.contains(r#"name="flexion" type="number""#));
    assert!(page.body.contains(r#"value="55.5""#));
    for bad in ["abc", "0", "-5", "181", "NaN", "inf", ""] {
        let r = c.post("/account/preferences", &fields(bad)).await;
        assert_eq!(r.status, 422, "{bad:?} refused");
        assert!(
            r.body
                .contains("Flexion: enter a target of more than 0 and at most 180°."),
            "{bad:?}: {}",
            head(&r.body, 3000)
        );
        assert!(r.body.contains(r#"id="target-flexion" name="flexion""#));
        assert!(r.body.contains(r#"aria-invalid="true""#));
        let t = api_targets(&mut c).await;
        assert_eq!(t["flexion"], 55.5, "{bad:?} stored nothing");
        assert_eq!(t["extension"], 60.0);
    }
    // A missing field is refused the same way.
    let r = c.post("/account/preferences", &[("flexion", "50")]).await;
    assert_eq!(r.status, 422);
    assert!(r.body.contains("Ulnar deviation: enter a target"));
    c.post("/account/preferences/reset", &[])
        .await
        .assert_redirect("/account/preferences");
    assert_eq!(api_targets(&mut c).await["flexion"], 80.0);
    // Signed out: to the sign-in page, nothing stored.
    let mut anon = app.client();
    anon.post("/account/preferences", &fields("10"))
        .await
        .assert_redirect("/sign-in");
}
on_both_engines!(
    preferences_form_refuses_bad_targets_both,
    preferences_form_refuses_bad_targets
);
