//! The signed-in user's targets: SPEC §4 defaults, replace, validate, restore.

use crate::client::*;
use crate::common::*;
use crate::on_both_engines;
use serde_json::json;

async fn preferences_round_trip(app: &TestApp) {
    let _f = Fixture::seed(&app.db).await;
    let a1 = signed_in(&app.base, "a1").await;
    let a2 = signed_in(&app.base, "a2").await;
    let defaults = json!({"targets": {"flexion": 80.0, "extension": 70.0, "pronation": 85.0,
        "supination": 85.0, "radial_deviation": 20.0, "ulnar_deviation": 30.0}});
    assert_eq!(a1.get("/api/v1/preferences").await.json(), defaults);
    let mine = json!({"targets": {"flexion": 75.5, "extension": 65.0, "pronation": 90.0,
        "supination": 88.0, "radial_deviation": 22.0, "ulnar_deviation": 33.0}});
    let r = a1.json("PUT", "/api/v1/preferences", &mine).await;
    assert_eq!(r.status, 200);
    assert_eq!(r.json(), mine);
    assert_eq!(a1.get("/api/v1/preferences").await.json(), mine);
    assert_eq!(
        a2.get("/api/v1/preferences").await.json(),
        defaults,
        "per user"
    );
    let mut bad = mine.clone();
    bad["targets"]["pronation"] = json!(0);
    bad["targets"]["flexion"] = json!(181);
    let p = a1
        .json("PUT", "/api/v1/preferences", &bad)
        .await
        .problem(422, "validation");
    assert_eq!(p["errors"].as_array().unwrap().len(), 2);
    let mut extra = mine.clone();
    extra["targets"]["rigidity"] = json!(50);
    a1.json("PUT", "/api/v1/preferences", &extra)
        .await
        .problem(400, "bad-request");
    a1.json(
        "PUT",
        "/api/v1/preferences",
        &json!({"targets": {"flexion": 70}}),
    )
    .await
    .problem(400, "bad-request");
    assert_eq!(
        a1.get("/api/v1/preferences").await.json(),
        mine,
        "unchanged by refused requests"
    );
    let r = a1.send("DELETE", "/api/v1/preferences", &[], vec![]).await;
    assert_eq!(r.status, 200);
    assert_eq!(r.json(), defaults);
    assert_eq!(a1.get("/api/v1/preferences").await.json(), defaults);
    assert_eq!(count(app, "SELECT COUNT(*) FROM user_preferences").await, 0);
}
on_both_engines!(preferences_round_trip_both, preferences_round_trip);
