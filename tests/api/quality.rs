//! Quality marks through the API: an upload with the optional `quality` object stores and returns
//! it as sent, one without it still works, retries compare the marks too, and invalid marks are
//! refused by field with nothing stored.

use crate::client::*;
use crate::common::*;
use crate::on_both_engines;
use serde_json::{Value, json};

/// The marks newer than the others, which older clients leave out, each with a value other than
/// [`marks`]'s.
fn newer() -> [(&'static str, Value); 3] {
    [
        ("relative_heading_unconfirmed_share", json!(0.0)),
        ("accelerometer_offset_share", json!(0.0)),
        ("glove_checked", json!(false)),
    ]
}

/// Marks as the browser client sends them (values that do not round to short decimals, so a
/// lossy store would show).
pub fn marks() -> Value {
    json!({
        "field_rejected_share": 0.123_456_789_012_345_6,
        "relative_heading_held_share": 0.05,
        "relative_heading_unconfirmed_share": 0.301_234_567_890_123_4,
        "accelerometer_offset_share": 0.071_234_567_890_123_4,
        "frames_dropped": 17,
        "frames_dropped_share": 0.0021,
        "mounting_calibrated": false,
        "heading_held_share": 0.0,
        "angle_uncertainty_deg": 5.099_019_513_592_785,
        "glove_checked": true
    })
}

async fn quality_marks_are_stored_returned_and_part_of_the_retry(app: &TestApp) {
    let _f = Fixture::seed(&app.db).await;
    let api = signed_in(&app.base, "a1").await;
    let mut up = upload("Q-1");
    up["quality"] = marks();
    let uuid = up["uuid"].as_str().unwrap().to_owned();
    let r = api.json("POST", "/api/v1/evaluations", &up).await;
    assert_eq!(r.status, 201, "{}", String::from_utf8_lossy(&r.bytes));
    assert_eq!(r.json()["quality"], marks(), "the marks as sent");
    let got = api.get(&format!("/api/v1/evaluations/{uuid}")).await;
    assert_eq!(got.json()["quality"], marks());
    assert_eq!(
        count(
            app,
            &format!("SELECT quality_frames_dropped FROM evaluations WHERE client_uuid = '{uuid}'")
        )
        .await,
        17
    );
    assert_eq!(
        count(
            app,
            &format!(
                "SELECT COUNT(*) FROM evaluations WHERE client_uuid = '{uuid}' \
                 AND quality_relative_heading_unconfirmed_share > 0.3012 \
                 AND quality_relative_heading_unconfirmed_share < 0.3013"
            )
        )
        .await,
        1,
        "the unconfirmed share in its column"
    );
    assert_eq!(
        count(
            app,
            &format!(
                "SELECT COUNT(*) FROM evaluations WHERE client_uuid = '{uuid}' \
                 AND quality_accelerometer_offset_share > 0.0712 \
                 AND quality_accelerometer_offset_share < 0.0713"
            )
        )
        .await,
        1,
        "the accelerometer share in its column"
    );
    assert_eq!(
        count(
            app,
            &format!(
                "SELECT COUNT(*) FROM evaluations WHERE client_uuid = '{uuid}' \
                 AND quality_glove_checked = 1"
            )
        )
        .await,
        1,
        "the glove check in its column"
    );
    // The list has them too.
    let list = api.get("/api/v1/evaluations?patient=Q-1").await.json();
    assert_eq!(list["items"][0]["quality"], marks());

    // A retry with the same marks is the same evaluation; other marks, or none, are a conflict.
    assert_eq!(
        api.json("POST", "/api/v1/evaluations", &up).await.status,
        200
    );
    let mut other = up.clone();
    other["quality"]["mounting_calibrated"] = json!(true);
    api.json("POST", "/api/v1/evaluations", &other)
        .await
        .problem(409, "conflict");
    for (newer, other_value) in newer() {
        let mut changed = up.clone();
        changed["quality"][newer] = other_value;
        api.json("POST", "/api/v1/evaluations", &changed)
            .await
            .problem(409, "conflict");
    }
    let mut without = up.clone();
    without.as_object_mut().unwrap().remove("quality");
    api.json("POST", "/api/v1/evaluations", &without)
        .await
        .problem(409, "conflict");

    // An older client without marks still uploads; its record has none, and adding them on a
    // retry is a conflict.
    let old = upload("Q-2");
    let r = api.json("POST", "/api/v1/evaluations", &old).await;
    assert_eq!(r.status, 201);
    assert!(r.json().get("quality").is_none(), "{}", r.json());
    let old_uuid = old["uuid"].as_str().unwrap();
    let got = api.get(&format!("/api/v1/evaluations/{old_uuid}")).await;
    assert!(got.json().get("quality").is_none());
    assert_eq!(
        api.json("POST", "/api/v1/evaluations", &old).await.status,
        200
    );
    let mut late = old.clone();
    late["quality"] = marks();
    api.json("POST", "/api/v1/evaluations", &late)
        .await
        .problem(409, "conflict");

    // A client older than the unconfirmed and accelerometer shares and the glove check sends
    // the other marks without them: stored, and returned, without them (not recorded, not 0);
    // its retry is the same evaluation, and adding one on a retry is a conflict.
    let mut older = upload("Q-3");
    older["quality"] = marks();
    for (newer, _) in newer() {
        older["quality"].as_object_mut().unwrap().remove(newer);
    }
    let r = api.json("POST", "/api/v1/evaluations", &older).await;
    assert_eq!(r.status, 201, "{}", String::from_utf8_lossy(&r.bytes));
    assert_eq!(r.json()["quality"], older["quality"]);
    let older_uuid = older["uuid"].as_str().unwrap();
    let got = api.get(&format!("/api/v1/evaluations/{older_uuid}")).await;
    assert_eq!(
        got.json()["quality"],
        older["quality"],
        "not sent back as 0 or null"
    );
    assert_eq!(
        api.json("POST", "/api/v1/evaluations", &older).await.status,
        200
    );
    for (newer, value) in newer() {
        let mut added = older.clone();
        added["quality"][newer] = value;
        api.json("POST", "/api/v1/evaluations", &added)
            .await
            .problem(409, "conflict");
    }
    assert_eq!(
        count(
            app,
            "SELECT COUNT(*) FROM evaluations WHERE quality_angle_uncertainty_deg IS NOT NULL \
             AND quality_relative_heading_unconfirmed_share IS NULL \
             AND quality_accelerometer_offset_share IS NULL AND quality_glove_checked IS NULL"
        )
        .await,
        1
    );
    assert_eq!(
        count(
            app,
            "SELECT COUNT(*) FROM evaluations WHERE quality_angle_uncertainty_deg IS NOT NULL"
        )
        .await,
        2
    );
}
on_both_engines!(
    quality_marks_are_stored_returned_and_part_of_the_retry_both,
    quality_marks_are_stored_returned_and_part_of_the_retry
);

async fn invalid_quality_marks_are_refused_and_store_nothing(app: &TestApp) {
    let _f = Fixture::seed(&app.db).await;
    let api = signed_in(&app.base, "a1").await;
    let before = count(app, "SELECT COUNT(*) FROM evaluations").await;
    let with = |field: &str, value: Value| {
        let mut up = upload("Q-BAD");
        up["quality"] = marks();
        up["quality"][field] = value;
        up
    };
    // Out of range: 422, naming the field.
    for (field, value) in [
        ("field_rejected_share", json!(1.2)),
        ("relative_heading_held_share", json!(-0.01)),
        ("relative_heading_unconfirmed_share", json!(1.01)),
        ("relative_heading_unconfirmed_share", json!(-0.5)),
        ("accelerometer_offset_share", json!(1.5)),
        ("accelerometer_offset_share", json!(-0.001)),
        ("frames_dropped_share", json!(2)),
        ("heading_held_share", json!(1.000_001)),
        ("angle_uncertainty_deg", json!(180.5)),
        ("angle_uncertainty_deg", json!(-1)),
        ("frames_dropped", json!(2_u64.pow(41))),
    ] {
        let p = api
            .json("POST", "/api/v1/evaluations", &with(field, value.clone()))
            .await
            .problem(422, "validation");
        assert!(
            p.to_string().contains(&format!("quality.{field}")),
            "{field} = {value}: {p}"
        );
    }
    // Wrong types, negative counts, unknown or missing fields: 400.
    let mut missing = upload("Q-BAD");
    missing["quality"] = marks();
    missing["quality"]
        .as_object_mut()
        .unwrap()
        .remove("angle_uncertainty_deg");
    let mut unknown = upload("Q-BAD");
    unknown["quality"] = marks();
    unknown["quality"]["score"] = json!(0.9);
    let mut not_object = upload("Q-BAD");
    not_object["quality"] = json!("good");
    for (body, mentions) in [
        (with("frames_dropped", json!(-1)), "frames_dropped"),
        (with("frames_dropped", json!(1.5)), "frames_dropped"),
        (
            with("mounting_calibrated", json!("yes")),
            "mounting_calibrated",
        ),
        (
            with("field_rejected_share", json!("0.1")),
            "field_rejected_share",
        ),
        (
            with("relative_heading_unconfirmed_share", json!("0.3")),
            "relative_heading_unconfirmed_share",
        ),
        (
            with("accelerometer_offset_share", json!(true)),
            "accelerometer_offset_share",
        ),
        (with("glove_checked", json!(1)), "glove_checked"),
        (missing, "angle_uncertainty_deg"),
        (unknown, "unknown field `score`"),
        (not_object, "quality"),
    ] {
        let p = api
            .json("POST", "/api/v1/evaluations", &body)
            .await
            .problem(400, "bad-request");
        assert!(p.to_string().contains(mentions), "{mentions}: {p}");
    }
    assert_eq!(count(app, "SELECT COUNT(*) FROM evaluations").await, before);
}
on_both_engines!(
    invalid_quality_marks_are_refused_and_store_nothing_both,
    invalid_quality_marks_are_refused_and_store_nothing
);
