//! The user page: live filter, paging, detail, raw log download, discard, change password.

use crate::common::*;
use crate::on_both_engines;

async fn the_table_filters_pages_and_sorts_newest_first(app: &TestApp) {
    let f = Fixture::seed(&app.db).await;
    // 60 more evaluations for a2: 66 in institution A, 3 pages of 25.
    for i in 0..60 {
        add_evaluation(
            &app.db,
            f.a2,
            &format!("BULK-{i:03}"),
            1_700_000_000_000 + i * 1000,
            if i % 2 == 0 { "left" } else { "right" },
            i as f64,
            false,
        )
        .await;
    }
    let mut c = app.client();
    c.sign_in("a1", PW).await;
    let page = c.get("/evaluations").await;
    assert!(page.body.contains("<html"));
    assert!(page.body.contains("66 evaluations, showing 1–25"));
    assert_eq!(page.count("<tr id=\"evaluation-"), 25);
    // Newest first: the fixture's last evaluation (A2-PAT-2 at t0 + 121 s) leads.
    let first_row = page.body.split("<tr id=\"evaluation-").nth(1).unwrap();
    assert!(first_row.contains("A2-PAT-2"), "{first_row}");

    let p3 = c.get_htmx("/evaluations?page=3").await;
    assert!(!p3.body.contains("<html"), "htmx gets only the results");
    assert!(p3.body.starts_with("<section id=\"results\""));
    assert_eq!(p3.count("<tr id=\"evaluation-"), 16);
    assert!(
        p3.body.contains("BULK-000"),
        "the oldest is on the last page"
    );
    // Past the last page shows the last page.
    let p9 = c.get_htmx("/evaluations?page=9").await;
    assert!(p9.body.contains("showing 51–66"));

    let r = c.get_htmx("/evaluations?patient=bulk-00").await;
    assert!(
        r.body.contains("10 evaluations"),
        "case-insensitive contains"
    );
    let r = c
        .get_htmx("/evaluations?patient=bulk&limb=left&min_flexion=50")
        .await;
    // BULK-050..059 with even i: 50, 52, 54, 56, 58.
    assert!(r.body.contains("5 evaluations"), "{}", head(&r.body, 300));
    let r = c.get_htmx("/evaluations?user=a1").await;
    assert!(r.body.contains("3 evaluations"));
    let r = c.get_htmx("/evaluations?raw=1").await;
    assert!(r.body.contains("1 evaluation,"));
    // Date filter in the browser's time zone: 2023-11-14 is the day of the BULK rows (UTC).
    let r = c
        .get_htmx("/evaluations?from=2023-11-14&to=2023-11-14&tz=0")
        .await;
    assert!(r.body.contains("60 evaluations"), "{}", head(&r.body, 300));
    let r = c
        .get_htmx("/evaluations?from=2023-11-15&to=2023-11-15&tz=0")
        .await;
    assert!(r.body.contains("No evaluations match."));
    // Paging links keep the filter.
    let r = c.get_htmx("/evaluations?patient=bulk").await;
    assert!(
        r.body.contains("/evaluations?patient=bulk&#38;page=2"),
        "{}",
        r.body
    );
}
on_both_engines!(
    the_table_filters_pages_and_sorts_newest_first_both,
    the_table_filters_pages_and_sorts_newest_first
);

async fn detail_download_and_discard(app: &TestApp) {
    let f = Fixture::seed(&app.db).await;
    let mut c = app.client();
    c.sign_in("a1", PW).await;
    let id = f.eval_a1[0];
    let d = c.get(&format!("/evaluations/{id}")).await;
    assert_eq!(d.status, 200);
    for text in [
        "A1-PAT-0",
        "left",
        "active",
        "50.0°",
        "60.0°",
        "80.0°",
        "85.0°",
        "20.0°",
        "Hospital A",
        "Test a1",
        "A1-PAT-0 14122026 101500",
        "Download raw log",
    ] {
        assert!(d.body.contains(text), "detail lacks {text}");
    }
    assert!(
        d.body.contains("datetime=\"2025-12-06T05:46:40Z\""),
        "UTC timestamp for the browser to localise"
    );

    let raw = c.get(&format!("/evaluations/{id}/raw-log")).await;
    assert_eq!(raw.status, 200);
    assert_eq!(&raw.bytes[..], RAW_LOG);
    assert_eq!(
        raw.header("content-disposition"),
        Some("attachment; filename=\"A1-PAT-0 14122026 101500.txt\"")
    );
    let (n,): (i64,) = sqlx::query_as(
        "SELECT COUNT(*) FROM audit_log WHERE action = 'raw_log_downloaded' AND actor = 'a1'",
    )
    .fetch_one(app.db.pool())
    .await
    .unwrap();
    assert_eq!(n, 1);

    // Discard from the table with htmx: the refreshed results come back with a message.
    let r = c
        .post_htmx(
            &format!("/evaluations/{id}/discard"),
            &[("patient", "A1"), ("page", "1")],
        )
        .await;
    assert_eq!(r.status, 200);
    assert!(
        r.body.contains("2 evaluations"),
        "the filter sent along is kept"
    );
    assert!(
        r.body.contains("hx-swap-oob")
            && r.body.contains("Evaluation of patient A1-PAT-0 discarded.")
    );
    let list = c.get("/evaluations").await;
    assert!(!list.body.contains(">A1-PAT-0<"));
    // Administrators still see it, greyed.
    let mut admin = app.client();
    admin.sign_in("admin", PW).await;
    let all = admin.get_htmx("/admin/evaluations?patient=A1-PAT-0").await;
    assert!(
        all.body
            .contains(&format!("<tr id=\"evaluation-{id}\" class=\"discarded\">"))
    );
}
on_both_engines!(
    detail_download_and_discard_both,
    detail_download_and_discard
);

async fn changing_the_password_ends_other_sessions(app: &TestApp) {
    Fixture::seed(&app.db).await;
    let mut c = app.client();
    c.sign_in("a1", PW).await;
    let mut other_device = app.client();
    other_device.sign_in("a1", PW).await;
    assert_eq!(other_device.get("/evaluations").await.status, 200);

    let r = c
        .post(
            "/account/password",
            &[
                ("current", "wrong one!"),
                ("password", "brand new password"),
                ("password_confirm", "brand new password"),
            ],
        )
        .await;
    assert_eq!(r.status, 422);
    assert!(r.body.contains("Invalid password"));
    let r = c
        .post(
            "/account/password",
            &[
                ("current", PW),
                ("password", "brand new password"),
                ("password_confirm", "different"),
            ],
        )
        .await;
    assert_eq!(r.status, 422);
    assert!(r.body.contains("do not match"));
    let r = c
        .post(
            "/account/password",
            &[
                ("current", PW),
                ("password", "brand new password"),
                ("password_confirm", "brand new password"),
            ],
        )
        .await;
    r.assert_redirect("/");
    // This session goes on; the other device is signed out.
    assert_eq!(c.get("/evaluations").await.status, 200);
    other_device
        .get("/evaluations")
        .await
        .assert_redirect("/sign-in");
    let mut fresh = app.client();
    assert_eq!(fresh.sign_in("a1", PW).await.status, 401);
    fresh
        .sign_in("a1", "brand new password")
        .await
        .assert_redirect("/");
}
on_both_engines!(
    changing_the_password_ends_other_sessions_both,
    changing_the_password_ends_other_sessions
);

async fn a_raw_log_downloads_under_its_real_name(app: &TestApp) {
    let f = Fixture::seed(&app.db).await;
    let id = add_evaluation(
        &app.db,
        f.a1,
        "José-7",
        1_765_000_900_000,
        "left",
        50.0,
        true,
    )
    .await;
    let mut c = app.client();
    c.sign_in("a1", PW).await;
    let r = c.get(&format!("/evaluations/{id}/raw-log")).await;
    assert_eq!(r.status, 200);
    assert_eq!(r.bytes.as_ref(), RAW_LOG);
    let d = r.header("content-disposition").unwrap();
    assert!(
        d.starts_with("attachment; filename=\"Jos_-7 14122026 101500.txt\""),
        "{d}"
    );
    assert!(
        d.contains("filename*=UTF-8''Jos%C3%A9-7%2014122026%20101500.txt"),
        "{d}"
    );
}
on_both_engines!(
    a_raw_log_downloads_under_its_real_name_both,
    a_raw_log_downloads_under_its_real_name
);
