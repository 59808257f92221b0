//! DBS session log: rigidity trials uploaded with their stimulation setting (the upload's `dbs`
//! object), validated, stored with their evaluation or not at all, and the session page that
//! ranks them and marks the best setting.

use crate::client::*;
use crate::common::*;
use crate::on_both_engines;
use serde_json::{Value, json};

const SESSION: &str = "7d3c1a2b-4e5f-4a6b-8c7d-9e0f1a2b3c4d";

/// A trial at minute `minute` of the surgery.
fn trial(minute: u32, track: &str, depth: f64, amp: f64, improvement: f64) -> Value {
    let mut up = upload("DBS-7");
    up["date_time"] = json!(format!("2026-12-16T10:{minute:02}:00+01:00"));
    up["max_rigidity_improvement"] = json!(improvement);
    up["dbs"] = json!({
        "session_uuid": SESSION.to_uppercase(), "side": "left", "electrode_track": track,
        "depth_mm": depth, "contact": 1, "amplitude_ma": amp, "pulse_width_us": 60.0,
        "frequency_hz": 130.0
    });
    up
}

/// The ids of the rows of the trial table, in order.
fn trial_order(body: &str) -> Vec<i64> {
    body.split("<tr id=\"trial-")
        .skip(1)
        .map(|s| s.split('"').next().unwrap().parse().unwrap())
        .collect()
}

async fn id_of(app: &TestApp, uuid: &str) -> i64 {
    bioglove::db::uploads::id_by_uuid(&app.db, uuid)
        .await
        .unwrap()
        .unwrap()
}

async fn a_session_ranks_its_trials_and_marks_the_best(app: &TestApp) {
    let f = Fixture::seed(&app.db).await;
    let api = signed_in(&app.base, "a1").await;
    let trials = [
        trial(1, "central", -1.0, 1.0, 20.0),
        trial(2, "central", -1.0, 2.0, 55.0),
        trial(3, "central", -1.0, 3.0, 70.0),
        trial(4, "anterior", 0.5, 2.0, 40.0),
        // The same improvement as the third, later: the earlier one stays the best.
        trial(5, "anterior", 0.5, 3.0, 70.0),
    ];
    let mut ids = vec![];
    for t in &trials {
        let r = api.json("POST", "/api/v1/evaluations", t).await;
        assert_eq!(r.status, 201, "{}", String::from_utf8_lossy(&r.bytes));
        let mut sent = t["dbs"].clone();
        sent["session_uuid"] = json!(SESSION);
        assert_eq!(r.json()["dbs"], sent, "the setting as sent");
        ids.push(id_of(app, t["uuid"].as_str().unwrap()).await);
    }
    // A retry with the same fields is the same trial; other settings are a conflict.
    assert_eq!(
        api.json("POST", "/api/v1/evaluations", &trials[0])
            .await
            .status,
        200
    );
    let mut changed = trials[0].clone();
    changed["dbs"]["amplitude_ma"] = json!(1.5);
    api.json("POST", "/api/v1/evaluations", &changed)
        .await
        .problem(409, "conflict");

    // Out-of-range settings are refused by field, and nothing is stored.
    let before = count(app, "SELECT COUNT(*) FROM evaluations").await;
    for (field, value) in [
        ("amplitude_ma", json!(30.0)),
        ("contact", json!(16)),
        ("pulse_width_us", json!(5.0)),
        ("frequency_hz", json!(0.0)),
        ("depth_mm", json!(-45.0)),
        ("electrode_track", json!("with space")),
        ("session_uuid", json!("not-a-uuid")),
    ] {
        let mut bad = trial(9, "central", -1.0, 1.0, 10.0);
        bad["dbs"][field] = value;
        let p = api
            .json("POST", "/api/v1/evaluations", &bad)
            .await
            .problem(422, "validation");
        assert_eq!(p["errors"][0]["field"], format!("dbs.{field}"), "{p}");
    }
    // The session is one patient's and one side's.
    let mut other_patient = trial(9, "central", -1.0, 1.0, 10.0);
    other_patient["patient_id"] = json!("DBS-8");
    let p = api
        .json("POST", "/api/v1/evaluations", &other_patient)
        .await
        .problem(422, "validation");
    assert_eq!(p["errors"][0]["field"], "dbs.session_uuid");
    let mut other_side = trial(9, "central", -1.0, 1.0, 10.0);
    other_side["dbs"]["side"] = json!("right");
    api.json("POST", "/api/v1/evaluations", &other_side)
        .await
        .problem(422, "validation");
    assert_eq!(count(app, "SELECT COUNT(*) FROM evaluations").await, before);
    assert_eq!(count(app, "SELECT COUNT(*) FROM dbs_trials").await, 5);

    // The session page.
    let session: i64 = count(
        app,
        &format!("SELECT id FROM dbs_sessions WHERE client_uuid = '{SESSION}'"),
    )
    .await;
    let mut a1 = app.client();
    a1.sign_in("a1", PW).await;
    let page = a1.get(&format!("/dbs/sessions/{session}")).await;
    assert_eq!(page.status, 200, "{}", head(&page.body, 500));
    assert_eq!(
        trial_order(&page.body),
        [ids[2], ids[4], ids[1], ids[3], ids[0]]
    );
    assert_eq!(page.count("class=\"trial best\""), 1);
    assert!(
        page.body
            .contains(&format!("<tr id=\"trial-{}\" class=\"trial best\"", ids[2]))
    );
    assert!(
        page.body
            .contains("central, -1.0 mm, contact 1, 3.0 mA, 60 µs, 130 Hz")
    );
    // Improvement against amplitude: one series per track and depth.
    assert_eq!(page.count("<circle"), 5);
    assert_eq!(page.count("<polyline"), 2);
    assert!(page.body.contains("central at -1.0 mm") && page.body.contains("anterior at +0.5 mm"));
    // The trial's detail page shows its setting and links the session.
    let detail = a1.get(&format!("/evaluations/{}", ids[1])).await;
    assert!(
        detail
            .body
            .contains("left side, track central, depth -1.0 mm, contact 1, 2.0 mA")
    );
    assert!(
        detail
            .body
            .contains(&format!("href=\"/dbs/sessions/{session}\""))
    );
    let report = a1.get(&format!("/evaluations/{}/report", ids[1])).await;
    assert!(report.body.contains("Stimulation (DBS trial)"));

    // Discarding the best: for users it is gone and the tie's other trial is the best.
    assert!(
        bioglove::db::evaluations::set_discarded(&app.db, ids[2], true)
            .await
            .unwrap()
    );
    let page = a1.get(&format!("/dbs/sessions/{session}")).await;
    assert_eq!(trial_order(&page.body), [ids[4], ids[1], ids[3], ids[0]]);
    assert!(
        page.body
            .contains(&format!("<tr id=\"trial-{}\" class=\"trial best\"", ids[4]))
    );
    // Administrators see it greyed, never the best.
    let mut admin = app.client();
    admin.sign_in("admin", PW).await;
    let page = admin.get(&format!("/dbs/sessions/{session}")).await;
    assert_eq!(trial_order(&page.body).len(), 5);
    assert!(page.body.contains(&format!(
        "<tr id=\"trial-{}\" class=\"trial discarded\"",
        ids[2]
    )));
    assert!(
        page.body
            .contains(&format!("<tr id=\"trial-{}\" class=\"trial best\"", ids[4]))
    );
    // Another institution finds nothing.
    let mut b1 = app.client();
    b1.sign_in("b1", PW).await;
    assert_eq!(
        b1.get(&format!("/dbs/sessions/{session}")).await.status,
        404
    );
    let _ = f;
}
on_both_engines!(
    a_session_ranks_its_trials_and_marks_the_best_both,
    a_session_ranks_its_trials_and_marks_the_best
);
