//! Security headers and cookie flags.

use crate::common::*;
use crate::on_both_engines;

async fn pages_carry_security_headers_and_safe_cookies(app: &TestApp) {
    let mut c = app.client();
    let r = c.get("/sign-in").await;
    let csp = r.header("content-security-policy").unwrap();
    assert!(
        csp.contains("script-src 'self'")
            && csp.contains("frame-ancestors 'none'")
            && !csp.contains("unsafe-inline")
    );
    assert_eq!(r.header("x-content-type-options"), Some("nosniff"));
    assert_eq!(r.header("x-frame-options"), Some("DENY"));
    assert_eq!(r.header("referrer-policy"), Some("same-origin"));
    assert_eq!(r.header("cache-control"), Some("no-store"));
    assert!(
        r.header("strict-transport-security").is_none(),
        "no HSTS without TLS"
    );
    // An anonymous visit gets only the signed CSRF cookie, no session.
    let cookies: Vec<&str> = r
        .headers
        .get_all("set-cookie")
        .iter()
        .map(|v| v.to_str().unwrap())
        .collect();
    assert_eq!(cookies.len(), 1, "{cookies:?}");
    let cookie = cookies[0];
    assert!(
        cookie.starts_with("bioglove_csrf=")
            && cookie.contains("HttpOnly")
            && cookie.contains("SameSite=Lax")
    );
    assert!(!cookie.contains("Secure"));
    // A signed-in session's cookie has the same flags.
    Fixture::seed(&app.db).await;
    let mut signed = app.client();
    signed.get("/sign-in").await;
    let r = signed
        .post("/sign-in", &[("username", "a1"), ("password", PW)])
        .await;
    let session_cookie = r.header("set-cookie").unwrap();
    assert!(
        session_cookie.starts_with("bioglove_session=")
            && session_cookie.contains("HttpOnly")
            && session_cookie.contains("SameSite=Lax")
    );
    // No inline scripts: every <script> has a src.
    assert_eq!(r.count("<script"), r.count("<script src="));
    let js = c.get("/static/js/app.js").await;
    assert_eq!(js.status, 200);
    // Static files carry the headers too, but no session work.
    assert_eq!(js.header("x-content-type-options"), Some("nosniff"));
    assert!(js.header("set-cookie").is_none());
    assert!(
        js.header("content-type")
            .unwrap()
            .starts_with("text/javascript")
    );
    assert!(
        c.get("/static/vendor/htmx-2.0.11.min.js")
            .await
            .body
            .contains("htmx")
    );
    assert_eq!(c.get("/static/../Cargo.toml").await.status, 404);
    assert_eq!(c.get("/no/such/page").await.status, 404);
}
on_both_engines!(
    pages_carry_security_headers_and_safe_cookies_both,
    pages_carry_security_headers_and_safe_cookies
);

#[tokio::test]
async fn behind_tls_cookies_are_secure_and_hsts_is_sent() {
    let app = TestApp::spawn_with(Engine::Sqlite, |s| s.secure_cookies = true)
        .await
        .unwrap();
    let r = app.client().get("/sign-in").await;
    assert!(r.header("set-cookie").unwrap().contains("Secure"));
    assert!(
        r.header("strict-transport-security")
            .unwrap()
            .contains("max-age=")
    );
    app.finish().await;
}

async fn signing_in_issues_a_new_session_id(app: &TestApp) {
    use bioglove::db::sessions::DbSessionStore;
    use tower_sessions::SessionStore as _;
    use tower_sessions::session::{Id, Record};
    Fixture::seed(&app.db).await;
    let mut c = app.client();
    c.get("/sign-in").await;
    assert!(c.cookie.is_none(), "no session before signing in");
    // Someone planted a session of theirs in the browser (session fixation).
    let store = DbSessionStore::new(app.db.clone());
    let mut data = std::collections::HashMap::new();
    data.insert("planted".to_owned(), serde_json::json!(true));
    let mut record = Record {
        id: Id::default(),
        data,
        expiry_date: time::OffsetDateTime::now_utc() + time::Duration::hours(1),
    };
    store.create(&mut record).await.unwrap();
    let before = format!("bioglove_session={}", record.id);
    c.cookie = Some(before.clone());
    c.sign_in("a1", PW).await.assert_redirect("/");
    let after = c.cookie.clone().unwrap();
    assert_ne!(before, after, "the session id must change at sign-in");
    // Whoever planted or saw the old id is not signed in with it.
    let mut planted = app.client();
    planted.cookie = Some(before);
    planted
        .get("/evaluations")
        .await
        .assert_redirect("/sign-in");
    assert_eq!(c.get("/evaluations").await.status, 200);
}
on_both_engines!(
    signing_in_issues_a_new_session_id_both,
    signing_in_issues_a_new_session_id
);

async fn a_one_time_password_cannot_skip_the_change(app: &TestApp) {
    let f = Fixture::seed(&app.db).await;
    let mut admin = app.client();
    admin.sign_in("admin", PW).await;
    let page = admin
        .post(&format!("/admin/users/{}/reset-password", f.a1), &[])
        .await;
    let otp = one_time_password(&page.body);
    let mut c = app.client();
    c.sign_in("a1", &otp)
        .await
        .assert_redirect("/account/password");
    let own = f.eval_a1[0];
    for path in [
        "/".to_owned(),
        "/evaluations".to_owned(),
        format!("/evaluations/{own}"),
        format!("/evaluations/{own}/raw-log"),
        "/evaluations?patient=A1".to_owned(),
    ] {
        c.get(&path).await.assert_redirect("/account/password");
    }
    // htmx is sent to the page too, not given the fragment.
    let r = c.get_htmx("/evaluations?patient=A1").await;
    assert_eq!(r.header("hx-redirect"), Some("/account/password"));
    assert!(!r.body.contains("A1-PAT"));
    c.post(&format!("/evaluations/{own}/discard"), &[])
        .await
        .assert_redirect("/account/password");
    let r = c
        .post_htmx(&format!("/evaluations/{own}/discard"), &[])
        .await;
    assert_eq!(r.header("hx-redirect"), Some("/account/password"));
    let e =
        bioglove::db::evaluations::get(&app.db, bioglove::db::evaluations::Scope::Everything, own)
            .await
            .unwrap()
            .unwrap();
    assert!(!e.discarded);
    // The one-time password itself is not accepted as the new one.
    let r = c
        .post(
            "/account/password",
            &[
                ("current", &otp),
                ("password", &otp),
                ("password_confirm", &otp),
            ],
        )
        .await;
    assert_eq!(r.status, 422);
    c.get("/evaluations")
        .await
        .assert_redirect("/account/password");
}
on_both_engines!(
    a_one_time_password_cannot_skip_the_change_both,
    a_one_time_password_cannot_skip_the_change
);

async fn an_ended_session_is_not_written_back_by_a_request_in_flight(app: &TestApp) {
    use bioglove::db::sessions::DbSessionStore;
    use tower_sessions::SessionStore as _;
    use tower_sessions::session::{Id, Record};
    let f = Fixture::seed(&app.db).await;
    let store = DbSessionStore::new(app.db.clone());
    let mut data = std::collections::HashMap::new();
    data.insert("user_id".to_owned(), serde_json::json!(f.a1));
    let mut record = Record {
        id: Id::default(),
        data,
        expiry_date: time::OffsetDateTime::now_utc() + time::Duration::hours(1),
    };
    store.create(&mut record).await.unwrap();
    assert!(store.load(&record.id).await.unwrap().is_some());
    // The account is disabled while one of its requests is still running...
    bioglove::db::sessions::delete_for_user(&app.db, f.a1)
        .await
        .unwrap();
    // ...and that request ends by saving its session.
    store.save(&record).await.unwrap();
    assert!(
        store.load(&record.id).await.unwrap().is_none(),
        "the ended session came back"
    );
}
on_both_engines!(
    an_ended_session_is_not_written_back_by_a_request_in_flight_both,
    an_ended_session_is_not_written_back_by_a_request_in_flight
);

async fn a_one_time_password_expires(app: &TestApp) {
    let f = Fixture::seed(&app.db).await;
    let mut admin = app.client();
    admin.sign_in("admin", PW).await;
    let page = admin
        .post(&format!("/admin/users/{}/reset-password", f.a1), &[])
        .await;
    assert!(page.body.contains("signs in for 72 hours"));
    let otp = one_time_password(&page.body);
    // Three days and a minute later...
    sqlx::query("UPDATE users SET password_changed_at = password_changed_at - $1 WHERE id = $2")
        .bind(72 * 3_600_000_i64 + 60_000)
        .bind(f.a1)
        .execute(app.db.pool())
        .await
        .unwrap();
    let mut c = app.client();
    let r = c.sign_in("a1", &otp).await;
    assert_eq!(r.status, 401);
    assert!(r.body.contains("one-time password has expired"));
    c.get("/evaluations").await.assert_redirect("/sign-in");
    // A password the user chose does not expire.
    sqlx::query("UPDATE users SET password_changed_at = 0 WHERE id = $1")
        .bind(f.a2)
        .execute(app.db.pool())
        .await
        .unwrap();
    app.client().sign_in("a2", PW).await.assert_redirect("/");
    // A fresh reset works again.
    let page = admin
        .post(&format!("/admin/users/{}/reset-password", f.a1), &[])
        .await;
    let otp = one_time_password(&page.body);
    c.sign_in("a1", &otp)
        .await
        .assert_redirect("/account/password");
}
on_both_engines!(
    a_one_time_password_expires_both,
    a_one_time_password_expires
);

/// The outside test's 200 cookieless visits stored 200 session rows: now none until a session is
/// needed (signing in), and the forms still work with the signed cookie.
async fn an_anonymous_visit_stores_no_session(app: &TestApp) {
    Fixture::seed(&app.db).await;
    for path in [
        "/sign-in",
        "/register",
        "/forgot-password",
        "/sign-in?signed_out=1",
    ] {
        for _ in 0..5 {
            assert_eq!(app.client().get(path).await.status, 200, "{path}");
        }
    }
    let rows = |app: &TestApp| {
        let pool = app.db.pool().clone();
        async move {
            let (n,): (i64,) = sqlx::query_as("SELECT COUNT(*) FROM sessions")
                .fetch_one(&pool)
                .await
                .unwrap();
            n
        }
    };
    assert_eq!(rows(app).await, 0);
    // A wrong password is answered on the page without a session either.
    let mut c = app.client();
    assert_eq!(c.sign_in("a1", "not the password").await.status, 401);
    assert_eq!(rows(app).await, 0);
    // A forged cookie token is refused.
    let mut forged = app.client();
    forged.cookie = Some("bioglove_csrf=abc.def".into());
    let r = forged
        .post_raw(
            "/sign-in",
            &[("csrf", "abc"), ("username", "a1"), ("password", PW)],
        )
        .await;
    assert_eq!(r.status, 403);
    c.sign_in("a1", PW).await.assert_redirect("/");
    assert_eq!(rows(app).await, 1);
}
on_both_engines!(
    an_anonymous_visit_stores_no_session_both,
    an_anonymous_visit_stores_no_session
);

/// Sessions end 12 hours (the setting) after sign-in however active they are.
async fn a_session_ends_at_its_absolute_lifetime(app: &TestApp) {
    let f = Fixture::seed(&app.db).await;
    let mut c = app.client();
    c.sign_in("a1", PW).await.assert_redirect("/");
    let signed_in_hours_ago = |hours: i64| {
        let pool = app.db.pool().clone();
        async move {
            let (data,): (String,) = sqlx::query_as("SELECT data FROM sessions WHERE user_id = $1")
                .bind(f.a1)
                .fetch_one(&pool)
                .await
                .unwrap();
            let mut v: serde_json::Value = serde_json::from_str(&data).unwrap();
            let at = bioglove::db::now_ms() - hours * 3_600_000;
            v["signed_in_at"] = serde_json::json!(at);
            sqlx::query("UPDATE sessions SET data = $1 WHERE user_id = $2")
                .bind(v.to_string())
                .bind(f.a1)
                .execute(&pool)
                .await
                .unwrap();
        }
    };
    signed_in_hours_ago(11).await;
    assert_eq!(c.get("/evaluations").await.status, 200, "still within 12 h");
    signed_in_hours_ago(12).await;
    c.get("/evaluations").await.assert_redirect("/sign-in");
    // The API does not take the old session either.
    let r = c.get("/api/v1/preferences").await;
    assert_eq!(r.status, 401);
    // Signing in again starts a new lifetime.
    c.sign_in("a1", PW).await.assert_redirect("/");
    assert_eq!(c.get("/evaluations").await.status, 200);
}
on_both_engines!(
    a_session_ends_at_its_absolute_lifetime_both,
    a_session_ends_at_its_absolute_lifetime
);
