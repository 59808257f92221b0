//! The API shows exactly what the pages show: a user their institution's valid evaluations, an
//! administrator everything; another institution's evaluation is not found.

use crate::client::*;
use crate::common::*;
use crate::on_both_engines;

/// The uuid of evaluation `id`.
async fn uuid_of(app: &TestApp, id: i64) -> String {
    let (u,): (String,) = sqlx::query_as("SELECT client_uuid FROM evaluations WHERE id = $1")
        .bind(id)
        .fetch_one(app.db.pool())
        .await
        .unwrap();
    u
}

/// "N evaluation(s)" as the page's table says it.
fn page_total(html: &str) -> u64 {
    if html.contains("No evaluations match.") {
        return 0;
    }
    let at = html.find(" evaluation").expect("a count on the page");
    html.get(..at)
        .expect("find gives a character boundary")
        .rsplit(|c: char| !c.is_ascii_digit())
        .next()
        .unwrap()
        .parse()
        .unwrap()
}

async fn the_api_sees_what_the_pages_see(app: &TestApp) {
    let f = Fixture::seed(&app.db).await;
    // One of a2's evaluations is discarded: users no longer see it, administrators do.
    bioglove::db::evaluations::set_discarded(&app.db, f.eval_a2[1], true)
        .await
        .unwrap();
    let a1 = signed_in(&app.base, "a1").await;
    let b1 = signed_in(&app.base, "b1").await;
    let admin = signed_in(&app.base, "admin").await;
    let mut web_a1 = TestClient::new(&app.base);
    web_a1.sign_in("a1", PW).await;
    let mut web_admin = TestClient::new(&app.base);
    web_admin.sign_in("admin", PW).await;

    let queries = [
        "",
        "patient=pat-1",
        "limb=left",
        "user=a2",
        "raw=1",
        "min_flexion=51",
        "methodology=passive",
        "from=2025-12-06&to=2025-12-06&tz=0",
    ];
    for q in queries {
        let api = a1.get(&format!("/api/v1/evaluations?{q}")).await;
        assert_eq!(api.status, 200, "{q}");
        let page = web_a1.get_htmx(&format!("/evaluations?{q}")).await;
        assert_eq!(api.json()["total"], page_total(&page.body), "user, {q}");
        let api = admin.get(&format!("/api/v1/evaluations?{q}")).await;
        let page = web_admin.get_htmx(&format!("/admin/evaluations?{q}")).await;
        assert_eq!(api.json()["total"], page_total(&page.body), "admin, {q}");
    }
    let mine = a1.get("/api/v1/evaluations").await.json();
    assert_eq!(mine["total"], 5, "3 of a1, 2 valid of a2");
    assert!(
        mine["items"]
            .as_array()
            .unwrap()
            .iter()
            .all(|e| e["institution"] == "Hospital A")
    );
    assert_eq!(
        admin
            .get("/api/v1/evaluations?status=discarded")
            .await
            .json()["total"],
        1
    );
    // A user's status filter is ignored, as on the page: still only valid ones.
    assert_eq!(
        a1.get("/api/v1/evaluations?status=discarded").await.json()["total"],
        5
    );
    // Evaluations of before the API: their missing maxima are named.
    let item = &mine["items"][0];
    assert_eq!(
        item["unmeasured"],
        serde_json::json!(["max_ulnar_deviation", "max_rigidity_improvement"])
    );
    assert_eq!(item["algorithm"], "unknown");

    // Paging.
    let p = a1
        .get("/api/v1/evaluations?page_size=2&page=3")
        .await
        .json();
    assert_eq!(
        (
            p["page"].as_u64(),
            p["page_size"].as_u64(),
            p["total"].as_u64()
        ),
        (Some(3), Some(2), Some(5))
    );
    assert_eq!(p["items"].as_array().unwrap().len(), 1);
    let mut seen = std::collections::HashSet::new();
    for n in 1..=3 {
        let page = a1
            .get(&format!("/api/v1/evaluations?page_size=2&page={n}"))
            .await
            .json();
        for e in page["items"].as_array().unwrap() {
            assert!(
                seen.insert(e["uuid"].as_str().unwrap().to_owned()),
                "no evaluation twice"
            );
        }
    }
    assert_eq!(seen.len(), 5);
    for bad in [
        "page=0",
        "page_size=0",
        "page_size=101",
        "page=x",
        "limb=both",
        "min_flexion=abc",
        "from=31-12-2025",
        "colour=red",
    ] {
        a1.get(&format!("/api/v1/evaluations?{bad}"))
            .await
            .problem(400, "bad-request");
    }

    // One evaluation: another institution's is not found, a discarded one only for administrators.
    let b_uuid = uuid_of(app, f.eval_b1[0]).await;
    a1.get(&format!("/api/v1/evaluations/{b_uuid}"))
        .await
        .problem(404, "not-found");
    a1.get(&format!("/api/v1/evaluations/{b_uuid}/raw-log"))
        .await
        .problem(404, "not-found");
    assert_eq!(
        b1.get(&format!("/api/v1/evaluations/{b_uuid}"))
            .await
            .status,
        200
    );
    assert_eq!(
        admin
            .get(&format!("/api/v1/evaluations/{b_uuid}"))
            .await
            .status,
        200
    );
    let discarded = uuid_of(app, f.eval_a2[1]).await;
    a1.get(&format!("/api/v1/evaluations/{discarded}"))
        .await
        .problem(404, "not-found");
    assert_eq!(
        admin
            .get(&format!("/api/v1/evaluations/{discarded}"))
            .await
            .json()["discarded"],
        true
    );
    a1.get("/api/v1/evaluations/not-a-uuid")
        .await
        .problem(404, "not-found");

    // A colleague's raw log downloads (and is audited, as on the page).
    let a_uuid = uuid_of(app, f.eval_a1[0]).await;
    let log = signed_in(&app.base, "a2")
        .await
        .get(&format!("/api/v1/evaluations/{a_uuid}/raw-log"))
        .await;
    assert_eq!(log.status, 200);
    assert_eq!(log.bytes.as_ref(), RAW_LOG);
    assert_eq!(count(app, "SELECT COUNT(*) FROM audit_log WHERE action = 'raw_log_downloaded' AND detail LIKE '%API'").await, 1);
    let no_log = uuid_of(app, f.eval_a1[1]).await;
    a1.get(&format!("/api/v1/evaluations/{no_log}/raw-log"))
        .await
        .problem(404, "not-found");
}
on_both_engines!(
    the_api_sees_what_the_pages_see_both,
    the_api_sees_what_the_pages_see
);
