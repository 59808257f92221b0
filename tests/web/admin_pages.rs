//! Administrator pages: evaluations, users, institutions, audit trail.

use crate::common::*;
use crate::on_both_engines;
use bioglove::db::evaluations::{self, Scope};

async fn discard_revalidate_and_delete(app: &TestApp) {
    let f = Fixture::seed(&app.db).await;
    let mut admin = app.client();
    admin.sign_in("admin", PW).await;
    let id = f.eval_b1[0];
    let r = admin
        .post_htmx(
            &format!("/admin/evaluations/{id}/discard"),
            &[("status", "discarded")],
        )
        .await;
    assert!(
        r.body.contains("1 evaluation,"),
        "filtered to discarded ones"
    );
    let r = admin
        .post_htmx(&format!("/admin/evaluations/{id}/revalidate"), &[])
        .await;
    assert!(r.body.contains("is valid again"));
    assert!(
        !evaluations::get(&app.db, Scope::Everything, id)
            .await
            .unwrap()
            .unwrap()
            .discarded
    );

    let confirm = admin.get(&format!("/admin/evaluations/{id}/delete")).await;
    assert!(confirm.body.contains("cannot be undone") && confirm.body.contains("B1-PAT-0"));
    let r = admin
        .post(&format!("/admin/evaluations/{id}/delete"), &[])
        .await;
    assert_eq!(r.status, 400);
    assert!(
        evaluations::get(&app.db, Scope::Everything, id)
            .await
            .unwrap()
            .is_some()
    );
    admin
        .post(
            &format!("/admin/evaluations/{id}/delete"),
            &[("confirm", "yes")],
        )
        .await
        .assert_redirect("/admin/evaluations");
    assert!(
        evaluations::get(&app.db, Scope::Everything, id)
            .await
            .unwrap()
            .is_none()
    );
    assert!(
        evaluations::raw_log(&app.db, id).await.unwrap().is_none(),
        "its raw log went with it"
    );
    assert_eq!(admin.get(&format!("/evaluations/{id}")).await.status, 404);
    let audit = admin.get("/admin/audit?action=evaluation_deleted").await;
    assert!(
        audit.body.contains(&format!("evaluation #{id}"))
            && audit.body.contains("patient B1-PAT-0")
    );
}
on_both_engines!(
    discard_revalidate_and_delete_both,
    discard_revalidate_and_delete
);

async fn reset_password_and_disable(app: &TestApp) {
    let f = Fixture::seed(&app.db).await;
    let mut admin = app.client();
    admin.sign_in("admin", PW).await;
    let list = admin
        .get_htmx("/admin/users?q=HOSPITAL%20a&status=active")
        .await;
    assert!(list.body.contains(">a1<") && list.body.contains(">a2<"));
    assert!(
        !list.body.contains(">b1<")
            && !list.body.contains(">pending<")
            && !list.body.contains(">admin<")
    );

    let mut user = app.client();
    user.sign_in("a2", PW).await;
    let r = admin
        .post(&format!("/admin/users/{}/reset-password", f.a2), &[])
        .await;
    assert_eq!(r.status, 200);
    assert_eq!(r.header("cache-control"), Some("no-store"));
    let otp = one_time_password(&r.body);
    assert_eq!(otp.len(), 19);
    // The old session ended, the old password is gone.
    user.get("/evaluations").await.assert_redirect("/sign-in");
    assert_eq!(user.sign_in("a2", PW).await.status, 401);
    // The one-time password works once and forces a change.
    user.sign_in("a2", &otp)
        .await
        .assert_redirect("/account/password");
    user.get("/evaluations")
        .await
        .assert_redirect("/account/password");
    let page = user.get("/account/password").await;
    assert!(page.body.contains("reset by an administrator"));
    user.post(
        "/account/password",
        &[
            ("current", &otp),
            ("password", "my own password"),
            ("password_confirm", "my own password"),
        ],
    )
    .await
    .assert_redirect("/");
    assert_eq!(user.get("/evaluations").await.status, 200);

    // Disable: the session ends at once; enable again.
    let r = admin
        .post_htmx(&format!("/admin/users/{}/deactivate", f.a2), &[("q", "a2")])
        .await;
    assert!(r.body.contains("its sessions have ended") && r.body.contains("class=\"discarded\""));
    user.get("/evaluations").await.assert_redirect("/sign-in");
    assert!(
        user.sign_in("a2", "my own password")
            .await
            .body
            .contains("Inactive user")
    );
    admin
        .post(&format!("/admin/users/{}/activate", f.a2), &[])
        .await
        .assert_redirect("/admin/users");
    user.sign_in("a2", "my own password")
        .await
        .assert_redirect("/");
    // Administrators cannot lock themselves out.
    assert_eq!(
        admin
            .post(&format!("/admin/users/{}/deactivate", f.admin), &[])
            .await
            .status,
        400
    );

    let audit = admin.get_htmx("/admin/audit?q=a2").await;
    for action in [
        "password reset",
        "account deactivated",
        "account activated",
        "password changed",
        "sign in failed",
        "sign in inactive",
    ] {
        assert!(audit.body.contains(action), "audit lacks {action}");
    }
}
on_both_engines!(reset_password_and_disable_both, reset_password_and_disable);

async fn institutions_and_the_append_only_audit_trail(app: &TestApp) {
    let f = Fixture::seed(&app.db).await;
    let mut admin = app.client();
    admin.sign_in("admin", PW).await;
    admin
        .post("/admin/institutions", &[("name", "Hospital C")])
        .await
        .assert_redirect("/admin/institutions");
    admin
        .post(
            &format!("/admin/institutions/{}/rename", f.inst_b),
            &[("name", "Hospital Bee")],
        )
        .await
        .assert_redirect("/admin/institutions");
    let r = admin
        .post(
            &format!("/admin/institutions/{}/rename", f.inst_b),
            &[("name", "HOSPITAL A")],
        )
        .await;
    assert_eq!(r.status, 409);
    assert_eq!(
        admin
            .post("/admin/institutions/999999/rename", &[("name", "X")])
            .await
            .status,
        404
    );
    let page = admin.get("/admin/institutions").await;
    assert!(page.body.contains("Hospital C") && page.body.contains("Hospital Bee"));
    let reg = app.client().get("/register").await;
    assert!(
        reg.body.contains("Hospital Bee"),
        "the create-account list follows"
    );

    let audit = admin.get("/admin/audit").await;
    assert!(audit.body.contains("institution renamed") && audit.body.contains("was Hospital B"));
    assert!(audit.body.contains("127.0.0.1"), "where from");
    // Nobody can edit the trail, not even with SQL.
    assert!(
        sqlx::query("UPDATE audit_log SET actor = 'x'")
            .execute(app.db.pool())
            .await
            .is_err()
    );
    assert!(
        sqlx::query("DELETE FROM audit_log")
            .execute(app.db.pool())
            .await
            .is_err()
    );
    if app.engine == Engine::Postgres {
        // Row triggers do not see TRUNCATE.
        assert!(
            sqlx::query("TRUNCATE audit_log")
                .execute(app.db.pool())
                .await
                .is_err()
        );
    }
    let (n,): (i64,) = sqlx::query_as("SELECT COUNT(*) FROM audit_log")
        .fetch_one(app.db.pool())
        .await
        .unwrap();
    assert!(n >= 3);
}
on_both_engines!(
    institutions_and_the_append_only_audit_trail_both,
    institutions_and_the_append_only_audit_trail
);

async fn demo_seeding_populates_the_product(app: &TestApp) {
    bioglove::demo::seed(&app.db).await.unwrap();
    let (n,): (i64,) = sqlx::query_as("SELECT COUNT(*) FROM evaluations")
        .fetch_one(app.db.pool())
        .await
        .unwrap();
    assert_eq!(n, 300);
    let (logs,): (i64,) = sqlx::query_as("SELECT COUNT(*) FROM raw_logs WHERE size_bytes > 1000")
        .fetch_one(app.db.pool())
        .await
        .unwrap();
    assert!(
        logs >= 1,
        "demo evaluations from the virtual glove carry raw logs"
    );
    // Seeding again keeps the data and issues new passwords.
    bioglove::demo::seed(&app.db).await.unwrap();
    let (n,): (i64,) = sqlx::query_as("SELECT COUNT(*) FROM evaluations")
        .fetch_one(app.db.pool())
        .await
        .unwrap();
    assert_eq!(n, 300);
    let (admins,): (i64,) =
        sqlx::query_as("SELECT COUNT(*) FROM users WHERE is_admin = 1 AND is_active = 1")
            .fetch_one(app.db.pool())
            .await
            .unwrap();
    assert_eq!(admins, 1);
}
on_both_engines!(
    demo_seeding_populates_the_product_both,
    demo_seeding_populates_the_product
);

async fn audit_paging_survives_garbage_and_pages_past_the_end(app: &TestApp) {
    Fixture::seed(&app.db).await;
    let mut admin = app.client();
    admin.sign_in("admin", PW).await;
    // 60 entries: two pages of 50.
    for i in 0..59 {
        bioglove::db::audit::record(
            &app.db,
            &bioglove::db::audit::Actor {
                user_id: None,
                name: "-".into(),
                ip: "192.0.2.1".into(),
            },
            bioglove::db::audit::Action::SignOut,
            &format!("filler{i}"),
            "",
        )
        .await
        .unwrap();
    }
    let last = admin.get_htmx("/admin/audit?page=2").await;
    assert!(last.body.contains("Page 2 of 2"));
    let rows = last.count("<tr><td>");
    assert!(rows > 0);
    for page in ["999999", "1000000"] {
        let r = admin.get_htmx(&format!("/admin/audit?page={page}")).await;
        assert_eq!(r.status, 200);
        assert!(
            r.body.contains("Page 2 of 2"),
            "page {page} shows the last page"
        );
        assert_eq!(r.count("<tr><td>"), rows);
    }
    for page in ["-1", "0", "abc", "99999999999999999999999"] {
        let r = admin.get_htmx(&format!("/admin/audit?page={page}")).await;
        assert_eq!(r.status, 200);
        assert!(r.body.contains("Page 1 of 2"), "page {page}");
    }
}
on_both_engines!(
    audit_paging_survives_garbage_and_pages_past_the_end_both,
    audit_paging_survives_garbage_and_pages_past_the_end
);

async fn an_administrator_discarding_on_the_institution_page_gets_that_page_back(app: &TestApp) {
    let f = Fixture::seed(&app.db).await;
    add_user(&app.db, "head.a", Some(f.inst_a), true, true).await;
    let mut c = app.client();
    c.sign_in("head.a", PW).await;
    let page = c.get("/evaluations").await;
    assert!(page.body.contains("A1-PAT-0") && !page.body.contains("B1-PAT-0"));
    let r = c
        .post_htmx(&format!("/evaluations/{}/discard", f.eval_a2[0]), &[])
        .await;
    assert_eq!(r.status, 200);
    assert!(r.body.contains("discarded"));
    // The fragment replaces the institution table: same institution, same links, no admin columns.
    assert!(r.body.contains("A1-PAT-1"));
    assert!(
        !r.body.contains("B1-PAT"),
        "the all-institutions table came back"
    );
    assert!(!r.body.contains("/admin/evaluations?"));
    // Without htmx it goes back to the page it came from.
    c.post(&format!("/evaluations/{}/discard", f.eval_a2[1]), &[])
        .await
        .assert_redirect("/evaluations");
    // From the administrators' table, that table.
    let r = c
        .post_htmx(&format!("/admin/evaluations/{}/discard", f.eval_a1[2]), &[])
        .await;
    assert!(r.body.contains("B1-PAT"));
}
on_both_engines!(
    an_administrator_discarding_on_the_institution_page_gets_that_page_back_both,
    an_administrator_discarding_on_the_institution_page_gets_that_page_back
);
