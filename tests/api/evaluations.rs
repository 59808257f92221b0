//! Uploading evaluations: round trip, validation, idempotency (also under concurrent retries),
//! conflicts, nothing stored from a rejected request.

use crate::client::*;
use crate::common::*;
use crate::on_both_engines;
use serde_json::json;

async fn upload_round_trip_and_retry(app: &TestApp) {
    let f = Fixture::seed(&app.db).await;
    let api = signed_in(&app.base, "a1").await;
    let up = upload("P-0042");
    let uuid = up["uuid"].as_str().unwrap().to_owned();
    let r = api.json("POST", "/api/v1/evaluations", &up).await;
    assert_eq!(r.status, 201, "{}", String::from_utf8_lossy(&r.bytes));
    assert_eq!(
        r.header("location"),
        Some(format!("/api/v1/evaluations/{uuid}").as_str())
    );
    let created = r.json();
    for (k, v) in up.as_object().unwrap() {
        assert_eq!(&created[k], v, "{k} as sent");
    }
    assert_eq!(created["uploaded_by"], "a1");
    assert_eq!(created["clinician"], "Test a1");
    assert_eq!(created["institution"], "Hospital A");
    assert_eq!(created["discarded"], false);
    assert!(created["raw_log"].is_null());
    assert!(created.get("unmeasured").is_none());
    let at = created["uploaded_at"].as_str().unwrap();
    assert!(at.ends_with('Z') && at.len() == 20, "{at}");

    let got = api.get(&format!("/api/v1/evaluations/{uuid}")).await;
    assert_eq!(got.status, 200);
    assert_eq!(got.json(), created);
    // The same uuid in upper case is the same evaluation.
    let got = api
        .get(&format!("/api/v1/evaluations/{}", uuid.to_uppercase()))
        .await;
    assert_eq!(got.json(), created);

    // A retry: the stored record, never a second row.
    let retry = api.json("POST", "/api/v1/evaluations", &up).await;
    assert_eq!(retry.status, 200);
    assert_eq!(retry.json(), created);
    let mut upper = up.clone();
    upper["uuid"] = uuid.to_uppercase().into();
    assert_eq!(
        api.json("POST", "/api/v1/evaluations", &upper).await.status,
        200
    );
    assert_eq!(
        count(
            app,
            &format!("SELECT COUNT(*) FROM evaluations WHERE client_uuid = '{uuid}'")
        )
        .await,
        1
    );
    // The audit trail has the upload once, not its retries.
    assert_eq!(
        count(
            app,
            &format!(
                "SELECT COUNT(*) FROM audit_log WHERE action = 'evaluation_uploaded' \
                 AND actor = 'a1' AND detail LIKE '%uuid {uuid}%'"
            )
        )
        .await,
        1
    );

    // The page shows it too, with the uploader and the institution.
    let mut web = TestClient::new(&app.base);
    web.sign_in("a2", PW).await;
    let page = web.get("/evaluations?patient=P-0042").await;
    assert!(page.body.contains("1 evaluation,"), "{}", page.body);
    // Its detail page shows what the upload carried beside the maxima.
    let id = count(
        app,
        &format!("SELECT id FROM evaluations WHERE client_uuid = '{uuid}'"),
    )
    .await;
    let detail = web.get(&format!("/evaluations/{id}")).await;
    for shown in [
        "<dt>Sensor position</dt><dd>palm</dd>",
        "<p class=\"notes\">first visit\nsecond line</p>",
        "<code>madgwick:0.106/anatomical</code>",
        "bioglove-test/1.0",
    ] {
        assert!(detail.body.contains(shown), "{shown} in {}", detail.body);
    }

    // Same uuid, other content: 409 and nothing changed.
    let mut changed = up.clone();
    changed["max_flexion"] = json!(61.6);
    api.json("POST", "/api/v1/evaluations", &changed)
        .await
        .problem(409, "conflict");
    let mut no_notes = up.clone();
    no_notes.as_object_mut().unwrap().remove("notes");
    api.json("POST", "/api/v1/evaluations", &no_notes)
        .await
        .problem(409, "conflict");
    // Another clinician sending the same content gets no one else's record.
    let other = signed_in(&app.base, "a2").await;
    other
        .json("POST", "/api/v1/evaluations", &up)
        .await
        .problem(409, "conflict");
    assert_eq!(
        api.get(&format!("/api/v1/evaluations/{uuid}")).await.json(),
        created
    );
    let _ = f;
}
on_both_engines!(
    upload_round_trip_and_retry_both,
    upload_round_trip_and_retry
);

async fn rejected_uploads_store_nothing(app: &TestApp) {
    let _f = Fixture::seed(&app.db).await;
    let api = signed_in(&app.base, "a1").await;
    let before = count(app, "SELECT COUNT(*) FROM evaluations").await;
    let good = upload("P-1");
    let cases: Vec<(serde_json::Value, u16, &str, &str)> = vec![
        (
            {
                let mut v = good.clone();
                v["max_flexion"] = json!(180.5);
                v
            },
            422,
            "validation",
            "max_flexion",
        ),
        (
            {
                let mut v = good.clone();
                v["max_rigidity_improvement"] = json!(-1);
                v
            },
            422,
            "validation",
            "max_rigidity_improvement",
        ),
        (
            {
                let mut v = good.clone();
                v["date_time"] = json!("2026-12-16T10:20:30");
                v
            },
            422,
            "validation",
            "date_time",
        ),
        (
            {
                let mut v = good.clone();
                v["notes"] = json!("x".repeat(4001));
                v
            },
            422,
            "validation",
            "notes",
        ),
        (
            {
                let mut v = good.clone();
                v["patient_id"] = json!("../etc");
                v
            },
            422,
            "validation",
            "patient_id",
        ),
        (
            {
                let mut v = good.clone();
                v["uuid"] = json!("not-a-uuid");
                v
            },
            422,
            "validation",
            "uuid",
        ),
        (
            {
                let mut v = good.clone();
                v["algorithm"] = json!("");
                v
            },
            422,
            "validation",
            "algorithm",
        ),
        (
            {
                let mut v = good.clone();
                v["max_flexion"] = json!("61.5");
                v
            },
            400,
            "bad-request",
            "max_flexion",
        ),
        (
            {
                let mut v = good.clone();
                v["sensor_position"] = json!("wrist");
                v
            },
            400,
            "bad-request",
            "wrist",
        ),
        (
            {
                let mut v = good.clone();
                v["user"] = json!("a2");
                v
            },
            400,
            "bad-request",
            "unknown field `user`",
        ),
        (
            {
                let mut v = good.clone();
                v.as_object_mut().unwrap().remove("limb");
                v
            },
            400,
            "bad-request",
            "limb",
        ),
    ];
    for (body, status, slug, mentions) in cases {
        let p = api
            .json("POST", "/api/v1/evaluations", &body)
            .await
            .problem(status, slug);
        let text = p.to_string();
        assert!(text.contains(mentions), "{mentions}: {text}");
    }
    api.send(
        "POST",
        "/api/v1/evaluations",
        &[("content-type", "application/json")],
        b"{not json".to_vec(),
    )
    .await
    .problem(400, "bad-request");
    api.send(
        "POST",
        "/api/v1/evaluations",
        &[("content-type", "application/x-www-form-urlencoded")],
        b"uuid=1".to_vec(),
    )
    .await
    .problem(415, "unsupported-media-type");
    let huge = serde_json::to_vec(&json!({"notes": "x".repeat(100_000)})).unwrap();
    api.send(
        "POST",
        "/api/v1/evaluations",
        &[("content-type", "application/json")],
        huge,
    )
    .await
    .problem(413, "payload-too-large");
    let anonymous = Api::new(&app.base);
    anonymous
        .json("POST", "/api/v1/evaluations", &good)
        .await
        .problem(401, "unauthenticated");
    // An administrator without an institution has nowhere to store one.
    let admin = signed_in(&app.base, "admin").await;
    admin
        .json("POST", "/api/v1/evaluations", &good)
        .await
        .problem(403, "forbidden");
    assert_eq!(count(app, "SELECT COUNT(*) FROM evaluations").await, before);
}
on_both_engines!(
    rejected_uploads_store_nothing_both,
    rejected_uploads_store_nothing
);

async fn concurrent_retries_make_one_row(app: &TestApp) {
    let _f = Fixture::seed(&app.db).await;
    let api = signed_in(&app.base, "a1").await;
    for round in 0..3 {
        let up = upload(&format!("P-RACE-{round}"));
        let uuid = up["uuid"].as_str().unwrap().to_owned();
        let tasks: Vec<_> = (0..16)
            .map(|_| {
                let api = api.clone();
                let up = up.clone();
                tokio::spawn(async move { api.json("POST", "/api/v1/evaluations", &up).await })
            })
            .collect();
        let mut statuses = Vec::new();
        let mut bodies = Vec::new();
        for t in tasks {
            let r = t.await.unwrap();
            statuses.push(r.status);
            bodies.push(r.json());
        }
        assert_eq!(
            statuses.iter().filter(|&&s| s == 201).count(),
            1,
            "{statuses:?}"
        );
        assert!(
            statuses.iter().all(|&s| s == 201 || s == 200),
            "{statuses:?}"
        );
        assert!(
            bodies.windows(2).all(|w| w[0] == w[1]),
            "every answer is the stored record"
        );
        assert_eq!(
            count(
                app,
                &format!("SELECT COUNT(*) FROM evaluations WHERE client_uuid = '{uuid}'")
            )
            .await,
            1
        );
    }
}
on_both_engines!(
    concurrent_retries_make_one_row_both,
    concurrent_retries_make_one_row
);
