//! Every state-changing request needs the session's CSRF token.

use crate::common::*;
use crate::on_both_engines;
use bioglove::db::evaluations::{self, Scope};

async fn requests_without_the_right_token_are_rejected(app: &TestApp) {
    let f = Fixture::seed(&app.db).await;
    let mut c = app.client();
    c.get("/sign-in").await;
    let r = c
        .post_raw("/sign-in", &[("username", "a1"), ("password", PW)])
        .await;
    assert_eq!(r.status, 403);
    assert!(r.body.contains("This form has expired"));
    let r = c
        .post_raw(
            "/sign-in",
            &[("csrf", "0000"), ("username", "a1"), ("password", PW)],
        )
        .await;
    assert_eq!(r.status, 403);
    c.get("/evaluations").await.assert_redirect("/sign-in");

    // A token of another session does not work either.
    let mut other = app.client();
    let foreign = other.ensure_csrf().await;
    let r = c
        .post_raw(
            "/sign-in",
            &[("csrf", &foreign), ("username", "a1"), ("password", PW)],
        )
        .await;
    assert_eq!(r.status, 403);

    c.sign_in("a1", PW).await.assert_redirect("/");
    let path = format!("/evaluations/{}/discard", f.eval_a1[0]);
    assert_eq!(c.post_raw(&path, &[]).await.status, 403);
    let r = c
        .request(
            "POST",
            &path,
            &[("hx-request", "true"), ("x-csrf-token", "bad")],
            Some((String::new(), "application/x-www-form-urlencoded")),
        )
        .await;
    assert_eq!(r.status, 403);
    // htmx errors go to the message area.
    assert_eq!(r.header("hx-retarget"), Some("#messages"));
    let r = c
        .request("POST", &path, &[], Some(("{}".into(), "application/json")))
        .await;
    assert_eq!(r.status, 403);
    let e = evaluations::get(&app.db, Scope::Everything, f.eval_a1[0])
        .await
        .unwrap()
        .unwrap();
    assert!(!e.discarded, "a rejected request changed data");

    // The token rotates at sign-in; the new one works (header form, as htmx sends it).
    let r = c.post_htmx(&path, &[]).await;
    assert_eq!(r.status, 200);
    assert!(r.body.contains("discarded"));
    let e = evaluations::get(&app.db, Scope::Everything, f.eval_a1[0])
        .await
        .unwrap()
        .unwrap();
    assert!(e.discarded);
}
on_both_engines!(
    requests_without_the_right_token_are_rejected_both,
    requests_without_the_right_token_are_rejected
);

/// `GET /account/session`: what a page whose session changed under it (the evaluation page after
/// a sign-in in another tab) asks for: the user and the new session's token, which then works;
/// nothing while signed out; never cached.
async fn a_page_takes_the_new_sessions_token(app: &TestApp) {
    let f = Fixture::seed(&app.db).await;
    let mut c = app.client();
    let r = c.get("/account/session").await;
    assert_eq!(r.status, 401);
    assert_eq!(
        serde_json::from_str::<serde_json::Value>(&r.body).unwrap()["user_id"],
        serde_json::Value::Null
    );
    c.sign_in("a1", PW).await.assert_redirect("/");
    let old = c.ensure_csrf().await;
    // Signed in again (as the other tab does): the token rotates.
    c.sign_in("a1", PW).await.assert_redirect("/");
    let body = r#"{"targets":{"flexion":61,"extension":70,"pronation":85,"supination":85,"radial_deviation":20,"ulnar_deviation":30}}"#.to_owned();
    let r = c
        .request(
            "PUT",
            "/api/v1/preferences",
            &[("x-csrf-token", &old)],
            Some((body.clone(), "application/json")),
        )
        .await;
    assert_eq!(r.status, 403, "the old page's token is refused");
    let r = c.get("/account/session").await;
    assert_eq!(r.status, 200);
    assert_eq!(r.header("cache-control"), Some("no-store"));
    let s: serde_json::Value = serde_json::from_str(&r.body).unwrap();
    assert_eq!(s["user_id"], f.a1);
    let fresh = s["csrf_token"].as_str().unwrap().to_owned();
    assert_ne!(fresh, old);
    let r = c
        .request(
            "PUT",
            "/api/v1/preferences",
            &[("x-csrf-token", &fresh)],
            Some((body, "application/json")),
        )
        .await;
    assert_eq!(r.status, 200, "{}", r.body);
    // Asking again gives the same token (it does not rotate on every call).
    let again: serde_json::Value =
        serde_json::from_str(&c.get("/account/session").await.body).unwrap();
    assert_eq!(again["csrf_token"], fresh.as_str());
}
on_both_engines!(
    a_page_takes_the_new_sessions_token_both,
    a_page_takes_the_new_sessions_token
);
