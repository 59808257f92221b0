//! The patient page: a planted history, its series per limb, the changes marked only beyond the
//! minimal detectable change, one limb as a percentage of the other, and who may see it.

use crate::common::*;
use crate::on_both_engines;
use bioglove::db::evaluations;

const DAY: i64 = 86_400_000;

/// The part of the page about one movement.
fn section<'a>(body: &'a str, field: &str) -> &'a str {
    body.split(&format!("id=\"trend-{field}\""))
        .nth(1)
        .and_then(|s| s.split("</section>").next())
        .unwrap_or_else(|| panic!("no section for {field}"))
}

async fn the_patient_page_shows_the_history(app: &TestApp) {
    let f = Fixture::seed(&app.db).await;
    let t0 = 1_760_000_000_000;
    // Left flexion: 50 → 55 (+5: within the MDC) → 70 (+15: a change). Right: 80 → 60 (−20).
    let l1 = add_evaluation(&app.db, f.a1, "HIST-1", t0, "left", 50.0, false).await;
    let l2 = add_evaluation(&app.db, f.a2, "HIST-1", t0 + 10 * DAY, "left", 55.0, false).await;
    let l3 = add_evaluation(&app.db, f.a1, "HIST-1", t0 + 20 * DAY, "left", 70.0, false).await;
    let r1 = add_evaluation(&app.db, f.a1, "HIST-1", t0 + DAY, "right", 80.0, false).await;
    let r2 = add_evaluation(&app.db, f.a1, "HIST-1", t0 + 21 * DAY, "right", 60.0, false).await;
    // Discarded: never in the charts, listed (greyed) only for administrators.
    let gone = add_evaluation(&app.db, f.a1, "HIST-1", t0 + 15 * DAY, "left", 10.0, false).await;
    assert!(
        evaluations::set_discarded(&app.db, gone, true)
            .await
            .unwrap()
    );
    // The same code in another institution is another patient.
    let other = add_evaluation(&app.db, f.b1, "HIST-1", t0 + 5 * DAY, "left", 20.0, false).await;

    let mut a1 = app.client();
    a1.sign_in("a1", PW).await;
    let url = format!("/patient?institution={}&id=HIST-1", f.inst_a);
    // Every patient ID in the table links to the page.
    let table = a1.get("/evaluations?patient=HIST").await;
    assert_eq!(
        table.count(&format!(
            "href=\"/patient?institution={}&#38;id=HIST-1\"",
            f.inst_a
        )),
        5,
        "{}",
        head(&table.body, 2000)
    );

    let page = a1.get(&url).await;
    assert_eq!(page.status, 200, "{}", head(&page.body, 500));
    let body = &page.body;
    assert!(body.contains("Patient HIST-1") && body.contains("Hospital A"));
    for id in [l1, l2, l3, r1, r2] {
        assert!(body.contains(&format!("id=\"evaluation-{id}\"")), "{id}");
    }
    assert!(!body.contains(&format!("id=\"evaluation-{gone}\"")));
    assert!(!body.contains(&format!("id=\"evaluation-{other}\"")));

    let flexion = section(body, "max_flexion");
    assert!(
        flexion.contains("<svg class=\"trend\""),
        "server-rendered SVG"
    );
    assert!(flexion.contains("role=\"img\"") && flexion.contains("<desc"));
    assert_eq!(flexion.matches("class=\"point p-left").count(), 3);
    assert_eq!(flexion.matches("class=\"point p-right").count(), 2);
    for id in [l1, l2, l3] {
        assert!(flexion.contains(&format!("p-left\" data-evaluation=\"{id}\"")));
    }
    assert!(!flexion.contains(&format!("data-evaluation=\"{gone}\"")));
    // The reference band and its sources.
    assert!(flexion.contains("normal 80°") && flexion.contains("functional 54°"));
    assert!(flexion.contains("Ryu et al. 1991") && flexion.contains("Palmer et al. 1985"));
    // Changes: one within the MDC, one increase, one decrease.
    assert_eq!(flexion.matches("class=\"change within\"").count(), 1);
    assert_eq!(flexion.matches("class=\"change increased\"").count(), 1);
    assert_eq!(flexion.matches("class=\"change decreased\"").count(), 1);
    assert!(flexion.contains("within measurement error (±12°)"));
    assert!(flexion.contains("increased by 15.0°"));
    assert!(flexion.contains("decreased by 20.0°"));
    // Latest left 70, latest right 60.
    assert!(flexion.contains("left is 117% of right"), "{flexion}");
    // Forearm rotation has its own source; the other movements have no change (same values).
    let pronation = section(body, "max_pronation");
    assert!(pronation.contains("Morrey et al. 1981"));
    assert_eq!(pronation.matches("class=\"change within\"").count(), 3);
    assert!(!pronation.contains("class=\"change increased\""));
    assert!(body.contains("Reissner L") && body.contains("J Hand Surg Am 1991"));

    // Administrators: discarded listed, not charted; any institution by its id.
    let mut admin = app.client();
    admin.sign_in("admin", PW).await;
    let page = admin.get(&url).await;
    assert!(
        page.body
            .contains(&format!("id=\"evaluation-{gone}\" class=\"discarded\""))
    );
    assert!(!page.body.contains(&format!("data-evaluation=\"{gone}\"")));
    let b = admin
        .get(&format!("/patient?institution={}&id=HIST-1", f.inst_b))
        .await;
    assert!(b.body.contains(&format!("id=\"evaluation-{other}\"")));
    assert!(!b.body.contains(&format!("id=\"evaluation-{l1}\"")));

    // Users: their institution only; unknown patients and other institutions are not found.
    let theirs = a1
        .get(&format!("/patient?institution={}&id=HIST-1", f.inst_b))
        .await;
    assert_eq!(theirs.status, 404);
    assert!(!theirs.body.contains("HIST-1\u{a0}"));
    assert_eq!(a1.get("/patient?id=NOBODY").await.status, 404);
    let mut b1 = app.client();
    b1.sign_in("b1", PW).await;
    assert_eq!(b1.get(&url).await.status, 404);
    // Without the institution, a user's own is meant.
    let own = b1.get("/patient?id=HIST-1").await;
    assert!(own.body.contains(&format!("id=\"evaluation-{other}\"")));
    assert_ne!(app.client().get(&url).await.status, 200);
}
on_both_engines!(
    the_patient_page_shows_the_history_both,
    the_patient_page_shows_the_history
);
