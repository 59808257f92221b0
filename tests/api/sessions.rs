//! Sign-in for tokens: the SPEC §6 answers, throttling and audit as the page; tokens expire, are
//! revoked by their holder, listed on the account page, and end when the account is disabled or
//! its password reset.

use crate::client::*;
use crate::common::*;
use crate::on_both_engines;
use serde_json::json;

async fn sign_in_answers_the_spec_cases(app: &TestApp) {
    let _f = Fixture::seed(&app.db).await;
    let api = Api::new(&app.base);
    let ok = api
        .json(
            "POST",
            "/api/v1/sessions",
            &json!({"username": "A1", "password": PW}),
        )
        .await;
    assert_eq!(ok.status, 201);
    let body = ok.json();
    assert!(body["token"].as_str().unwrap().starts_with("bgt_"));
    assert!(body["expires_at"].as_str().unwrap().ends_with('Z'));
    // Only the hash is stored.
    let token = body["token"].as_str().unwrap();
    assert_eq!(
        count(
            app,
            &format!(
                "SELECT COUNT(*) FROM api_tokens WHERE token_hash = '{}'",
                bioglove::db::tokens::token_hash(token)
            )
        )
        .await,
        1
    );
    assert_eq!(
        count(
            app,
            &format!("SELECT COUNT(*) FROM api_tokens WHERE token_hash = '{token}'")
        )
        .await,
        0
    );

    let p = api
        .json(
            "POST",
            "/api/v1/sessions",
            &json!({"username": "nobody", "password": PW}),
        )
        .await
        .problem(401, "unknown-user");
    assert_eq!(p["title"], "Username does not exist");
    let p = api
        .json(
            "POST",
            "/api/v1/sessions",
            &json!({"username": "a1", "password": "wrong password"}),
        )
        .await
        .problem(401, "wrong-password");
    assert_eq!(p["title"], "Password is incorrect");
    let p = api
        .json(
            "POST",
            "/api/v1/sessions",
            &json!({"username": "pending", "password": PW}),
        )
        .await
        .problem(403, "account-disabled");
    assert_eq!(p["title"], "Account is disabled");
    // A wrong password for a disabled account is just wrong.
    api.json(
        "POST",
        "/api/v1/sessions",
        &json!({"username": "pending", "password": "nope nope"}),
    )
    .await
    .problem(401, "wrong-password");
    let p = api
        .json("POST", "/api/v1/sessions", &json!({"username": "a1"}))
        .await
        .problem(400, "bad-request");
    assert!(p["detail"].as_str().unwrap().contains("password"), "{p}");
    api.json(
        "POST",
        "/api/v1/sessions",
        &json!({"username": "a1", "password": PW, "remember": true}),
    )
    .await
    .problem(400, "bad-request");
    let p = api
        .json(
            "POST",
            "/api/v1/sessions",
            &json!({"username": " ", "password": ""}),
        )
        .await
        .problem(422, "validation");
    assert_eq!(p["errors"].as_array().unwrap().len(), 2);
    api.send(
        "POST",
        "/api/v1/sessions",
        &[("content-type", "text/plain")],
        b"a1".to_vec(),
    )
    .await
    .problem(415, "unsupported-media-type");

    // The audit trail has the page's actions.
    for (action, n) in [
        ("sign_in", 1),
        ("sign_in_failed", 3),
        ("sign_in_inactive", 1),
    ] {
        assert_eq!(
            count(app, &format!("SELECT COUNT(*) FROM audit_log WHERE action = '{action}' AND detail LIKE 'API%'")).await,
            n,
            "{action}"
        );
    }
}
on_both_engines!(
    sign_in_answers_the_spec_cases_both,
    sign_in_answers_the_spec_cases
);

async fn sign_in_is_throttled_like_the_page(app: &TestApp) {
    let _f = Fixture::seed(&app.db).await;
    let api = Api::new(&app.base);
    for _ in 0..5 {
        api.json(
            "POST",
            "/api/v1/sessions",
            &json!({"username": "a2", "password": "guess guess"}),
        )
        .await
        .problem(401, "wrong-password");
    }
    let r = api
        .json(
            "POST",
            "/api/v1/sessions",
            &json!({"username": "a2", "password": PW}),
        )
        .await;
    r.problem(429, "too-many-requests");
    assert!(r.header("retry-after").is_some());
    // The page counts the API's failures too: the account is throttled there as well.
    let mut web = TestClient::new(&app.base);
    let page = web.sign_in("a2", PW).await;
    assert_eq!(page.status, 429);
    assert!(
        count(
            app,
            "SELECT COUNT(*) FROM audit_log WHERE action = 'sign_in_throttled'"
        )
        .await
            >= 2
    );
}
on_both_engines!(
    sign_in_is_throttled_like_the_page_both,
    sign_in_is_throttled_like_the_page
);

/// The API takes the page's rules: a stranger guessing from other addresses (on the page and the
/// API alike) never keeps the owner's app out for longer than the longest back-off delay.
async fn a_strangers_guesses_delay_the_owners_token_sign_in_only_boundedly(app: &TestApp) {
    let _f = Fixture::seed(&app.db).await;
    let api = Api::new(&app.base);
    let from = |xff: &str, password: &str| {
        let body = serde_json::to_vec(&json!({"username": "a1", "password": password})).unwrap();
        let xff = xff.to_owned();
        let api = &api;
        async move {
            api.send(
                "POST",
                "/api/v1/sessions",
                &[
                    ("content-type", "application/json"),
                    ("x-forwarded-for", &xff),
                ],
                body,
            )
            .await
        }
    };
    for i in 1..=3 {
        for _ in 0..3 {
            let r = from(&format!("198.51.100.{i}"), "a wrong guess").await;
            assert!(r.status == 401 || r.status == 429, "{}", r.status);
        }
    }
    let first = from("203.0.113.20", PW).await;
    first.problem(429, "too-many-requests");
    let wait: u64 = first.header("retry-after").unwrap().parse().unwrap();
    assert!((1..=2).contains(&wait), "Retry-After {wait}");
    tokio::time::sleep(std::time::Duration::from_millis(wait * 1000 + 100)).await;
    let r = from("203.0.113.20", PW).await;
    assert_eq!(r.status, 201, "{}", String::from_utf8_lossy(&r.bytes));
    assert!(r.json()["token"].as_str().is_some());
    // Every refused or failed attempt is in the audit trail, marked as the API's.
    assert_eq!(
        count(
            app,
            "SELECT COUNT(*) FROM audit_log WHERE action IN ('sign_in_failed', 'sign_in_throttled') AND detail = 'API'"
        )
        .await,
        10
    );
}

mod a_strangers_guesses_delay_the_owners_token_sign_in_only_boundedly_both {
    use super::*;
    async fn spawn(engine: Engine) -> Option<TestApp> {
        TestApp::spawn_with(engine, |s| {
            s.trust_proxy = true;
            s.account_backoff_max_s = 2;
        })
        .await
    }
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn sqlite() {
        let app = spawn(Engine::Sqlite).await.unwrap();
        a_strangers_guesses_delay_the_owners_token_sign_in_only_boundedly(&app).await;
        app.finish().await;
    }
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn postgres() {
        let Some(app) = spawn(Engine::Postgres).await else {
            return;
        };
        a_strangers_guesses_delay_the_owners_token_sign_in_only_boundedly(&app).await;
        app.finish().await;
    }
}

async fn tokens_expire_and_are_revoked(app: &TestApp) {
    let f = Fixture::seed(&app.db).await;
    let mut api = Api::new(&app.base);
    api.get("/api/v1/preferences")
        .await
        .problem(401, "unauthenticated");
    api.token = Some("bgt_not-a-real-token".into());
    let r = api.get("/api/v1/preferences").await;
    r.problem(401, "unauthenticated");
    assert!(r.header("www-authenticate").unwrap().starts_with("Bearer"));

    // Revoked by its holder.
    let t1 = api.sign_in("a1", PW).await;
    assert_eq!(api.get("/api/v1/preferences").await.status, 200);
    assert_eq!(
        api.send("DELETE", "/api/v1/sessions/current", &[], vec![])
            .await
            .status,
        204
    );
    api.get("/api/v1/preferences")
        .await
        .problem(401, "unauthenticated");
    assert_eq!(
        count(
            app,
            &format!(
                "SELECT COUNT(*) FROM api_tokens WHERE token_hash = '{}'",
                bioglove::db::tokens::token_hash(&t1)
            )
        )
        .await,
        0
    );

    // Expired.
    api.sign_in("a1", PW).await;
    sqlx::query("UPDATE api_tokens SET expires_at = $1")
        .bind(bioglove::db::now_ms() - 1)
        .execute(app.db.pool())
        .await
        .unwrap();
    api.get("/api/v1/preferences")
        .await
        .problem(401, "unauthenticated");

    // Disabled by an administrator: its tokens end at once.
    let mut a2 = signed_in(&app.base, "a2").await;
    assert_eq!(a2.get("/api/v1/preferences").await.status, 200);
    let mut admin = TestClient::new(&app.base);
    admin.sign_in("admin", PW).await;
    admin
        .post(&format!("/admin/users/{}/deactivate", f.a2), &[])
        .await;
    a2.get("/api/v1/preferences")
        .await
        .problem(401, "unauthenticated");
    assert_eq!(
        count(
            app,
            &format!("SELECT COUNT(*) FROM api_tokens WHERE user_id = {}", f.a2)
        )
        .await,
        0
    );
    let again = Api::new(&app.base);
    again
        .json(
            "POST",
            "/api/v1/sessions",
            &json!({"username": "a2", "password": PW}),
        )
        .await
        .problem(403, "account-disabled");
    admin
        .post(&format!("/admin/users/{}/activate", f.a2), &[])
        .await;

    // Password reset by an administrator: the same.
    a2.sign_in("a2", PW).await;
    assert_eq!(a2.get("/api/v1/preferences").await.status, 200);
    let reset = admin
        .post(&format!("/admin/users/{}/reset-password", f.a2), &[])
        .await;
    let one_time = one_time_password(&reset.body);
    a2.get("/api/v1/preferences")
        .await
        .problem(401, "unauthenticated");
    // A one-time password does not give a token: it must be changed on the web first.
    again
        .json(
            "POST",
            "/api/v1/sessions",
            &json!({"username": "a2", "password": one_time}),
        )
        .await
        .problem(403, "forbidden");
}
on_both_engines!(
    tokens_expire_and_are_revoked_both,
    tokens_expire_and_are_revoked
);

async fn the_account_page_lists_and_revokes_devices(app: &TestApp) {
    let _f = Fixture::seed(&app.db).await;
    let mut phone = Api::new(&app.base);
    let r = phone
        .send(
            "POST",
            "/api/v1/sessions",
            &[
                ("content-type", "application/json"),
                ("user-agent", "BioGlove tablet/2.0"),
            ],
            serde_json::to_vec(&json!({"username": "a1", "password": PW})).unwrap(),
        )
        .await;
    phone.token = Some(r.json()["token"].as_str().unwrap().to_owned());
    let other = signed_in(&app.base, "a2").await;
    let mut web = TestClient::new(&app.base);
    web.sign_in("a1", PW).await;
    let page = web.get("/account/password").await;
    assert!(page.body.contains("Signed-in devices"));
    assert!(page.body.contains("BioGlove tablet/2.0"), "{}", page.body);
    assert_eq!(
        page.count("<tr id=\"device-"),
        1,
        "only the user's own devices"
    );
    let id: String = page
        .body
        .split("<tr id=\"device-")
        .nth(1)
        .unwrap()
        .chars()
        .take_while(|c| c.is_ascii_digit())
        .collect();
    // Without the CSRF token nothing happens.
    let r = web
        .post_raw(&format!("/account/devices/{id}/revoke"), &[])
        .await;
    assert_eq!(r.status, 403);
    assert_eq!(phone.get("/api/v1/preferences").await.status, 200);
    // Someone else's device cannot be revoked by id.
    let mut web2 = TestClient::new(&app.base);
    web2.sign_in("a2", PW).await;
    web2.post(&format!("/account/devices/{id}/revoke"), &[])
        .await;
    assert_eq!(phone.get("/api/v1/preferences").await.status, 200);
    let r = web
        .post(&format!("/account/devices/{id}/revoke"), &[])
        .await;
    r.assert_redirect("/account/password");
    phone
        .get("/api/v1/preferences")
        .await
        .problem(401, "unauthenticated");
    assert_eq!(other.get("/api/v1/preferences").await.status, 200);
    let page = web.get("/account/password").await;
    assert!(page.body.contains("No device is signed in."));
    // Changing the password signs out the other devices too.
    web2.post(
        "/account/password",
        &[
            ("current", PW),
            ("password", "new password 123"),
            ("password_confirm", "new password 123"),
        ],
    )
    .await;
    other
        .get("/api/v1/preferences")
        .await
        .problem(401, "unauthenticated");
}
on_both_engines!(
    the_account_page_lists_and_revokes_devices_both,
    the_account_page_lists_and_revokes_devices
);

async fn the_browser_session_works_with_csrf(app: &TestApp) {
    let _f = Fixture::seed(&app.db).await;
    let mut web = TestClient::new(&app.base);
    web.sign_in("a1", PW).await;
    let csrf = web.csrf.clone().unwrap();
    let body = serde_json::to_string(&upload("P-WEB")).unwrap();
    let r = web
        .request(
            "POST",
            "/api/v1/evaluations",
            &[],
            Some((body.clone(), "application/json")),
        )
        .await;
    assert_eq!(r.status, 403, "{}", r.body);
    assert!(r.body.contains("csrf-failed"));
    assert_eq!(
        count(
            app,
            "SELECT COUNT(*) FROM evaluations WHERE patient_id = 'P-WEB'"
        )
        .await,
        0
    );
    let r = web
        .request(
            "POST",
            "/api/v1/evaluations",
            &[("x-csrf-token", &csrf)],
            Some((body, "application/json")),
        )
        .await;
    assert_eq!(r.status, 201, "{}", r.body);
    let r = web.get("/api/v1/evaluations?patient=P-WEB").await;
    assert_eq!(r.status, 200);
    assert!(r.body.contains("\"total\":1"), "{}", r.body);
    // Signed out, the same cookie is nothing.
    web.request(
        "DELETE",
        "/api/v1/sessions/current",
        &[("x-csrf-token", &csrf)],
        None,
    )
    .await;
    let r = web.get("/api/v1/evaluations").await;
    assert_eq!(r.status, 401);
}
on_both_engines!(
    the_browser_session_works_with_csrf_both,
    the_browser_session_works_with_csrf
);
