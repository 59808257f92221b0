//! Text from users is stored as typed but shown with its hidden characters made visible, and
//! filters with odd characters match only what contains them.

use crate::common::*;
use crate::on_both_engines;

/// The outside test's spoof: a typed sign-in name with a bidi override that reads as
/// "demo-admin", zero-width and line-break characters; the audit page must show them.
async fn the_audit_log_shows_hidden_characters_visibly(app: &TestApp) {
    Fixture::seed(&app.db).await;
    let spoof = "\u{202E}nimda-omed";
    for typed in [spoof, "an\u{200B}na", "one\nadmin", "tag\u{E0041}x"] {
        assert_eq!(app.client().sign_in(typed, "whatever pw").await.status, 401);
    }
    // Stored as typed...
    let (n,): (i64,) = sqlx::query_as("SELECT COUNT(*) FROM audit_log WHERE actor = $1")
        .bind(spoof)
        .fetch_one(app.db.pool())
        .await
        .unwrap();
    assert_eq!(n, 1);
    // ...shown with marks, never the raw characters.
    let mut admin = app.client();
    admin.sign_in("admin", PW).await;
    let page = admin.get("/admin/audit?action=sign_in_failed").await;
    assert_eq!(page.status, 200);
    for raw in ['\u{202E}', '\u{200B}', '\u{E0041}'] {
        assert!(
            !page.body.contains(raw),
            "U+{:04X} shown raw",
            u32::from(raw)
        );
    }
    for shown in [
        "⟨U+202E⟩nimda-omed",
        "an⟨U+200B⟩na",
        "one⟨U+000A⟩admin",
        "tag⟨U+E0041⟩x",
    ] {
        assert!(page.body.contains(shown), "{shown} not shown");
    }
}
on_both_engines!(
    the_audit_log_shows_hidden_characters_visibly_both,
    the_audit_log_shows_hidden_characters_visibly
);

/// A NUL in a text filter used to match every row (SQLite ends a LIKE pattern at it).
async fn a_nul_in_a_filter_matches_only_text_with_one(app: &TestApp) {
    Fixture::seed(&app.db).await;
    let mut admin = app.client();
    admin.sign_in("admin", PW).await;
    let audit = admin.get("/admin/audit?q=%00").await;
    assert_eq!(audit.status, 200);
    assert!(
        audit.body.contains("0 entries"),
        "{}",
        head(&audit.body, 3000)
    );
    let users_page = admin.get("/admin/users?q=%00").await;
    assert_eq!(users_page.status, 200);
    assert!(users_page.body.contains("0 accounts"));
    // A sign-in name with a NUL is recorded (as U+FFFD, which both engines can store)...
    assert_eq!(
        app.client()
            .sign_in("nul\0name", "whatever pw")
            .await
            .status,
        401
    );
    // ...and that is what the filter finds.
    let audit = admin.get("/admin/audit?q=%00").await;
    assert!(
        audit.body.contains("1 entry"),
        "{}",
        head(&audit.body, 3000)
    );
    assert!(audit.body.contains("nul\u{FFFD}name"));
}
on_both_engines!(
    a_nul_in_a_filter_matches_only_text_with_one_both,
    a_nul_in_a_filter_matches_only_text_with_one
);
