//! Bad form input: a clear message, nothing changed, and anything echoed back escaped.

use crate::common::*;
use crate::on_both_engines;

async fn count(app: &TestApp, table: &str) -> i64 {
    let (n,): (i64,) = sqlx::query_as(sqlx::AssertSqlSafe(format!("SELECT COUNT(*) FROM {table}")))
        .fetch_one(app.db.pool())
        .await
        .unwrap();
    n
}

async fn bad_registrations_change_nothing(app: &TestApp) {
    let f = Fixture::seed(&app.db).await;
    let users_before = count(app, "users").await;
    let inst = f.inst_a.to_string();
    let long = "x".repeat(101);
    let mut c = app.client();
    let cases: Vec<(Vec<(&str, &str)>, &str)> = vec![
        (vec![], "Enter a username."),
        (
            vec![
                ("username", "ok.name"),
                ("first_name", ""),
                ("last_name", "L"),
                ("institution", &inst),
                ("password", "glove wrist tram 42"),
                ("password_confirm", "glove wrist tram 42"),
            ],
            "Enter the first name.",
        ),
        (
            vec![
                ("username", "ok.name"),
                ("first_name", &long),
                ("last_name", "L"),
                ("institution", &inst),
                ("password", "glove wrist tram 42"),
                ("password_confirm", "glove wrist tram 42"),
            ],
            "at most 100 characters",
        ),
        (
            vec![
                ("username", "x' OR '1'='1"),
                ("first_name", "F"),
                ("last_name", "L"),
                ("institution", &inst),
                ("password", "glove wrist tram 42"),
                ("password_confirm", "glove wrist tram 42"),
            ],
            "only letters, digits",
        ),
        (
            vec![
                ("username", "ok.name"),
                ("first_name", "F"),
                ("last_name", "L"),
                ("institution", "abc"),
                ("password", "glove wrist tram 42"),
                ("password_confirm", "glove wrist tram 42"),
            ],
            "Choose your institution",
        ),
        (
            vec![
                ("username", "ok.name"),
                ("first_name", "F"),
                ("last_name", "L"),
                ("institution", "424242"),
                ("password", "glove wrist tram 42"),
                ("password_confirm", "glove wrist tram 42"),
            ],
            "Choose your institution",
        ),
        (
            vec![
                ("username", "ok.name"),
                ("first_name", "F"),
                ("last_name", "L"),
                ("institution", &inst),
                ("password", "short"),
                ("password_confirm", "short"),
            ],
            "12 to 128 characters",
        ),
        (
            vec![
                ("username", "ok.name"),
                ("first_name", "<script>alert(1)</script>"),
                ("last_name", "L"),
                ("institution", &inst),
                ("password", "glove wrist tram 42"),
                ("password_confirm", ""),
            ],
            "do not match",
        ),
        // The password rules: not a common password (ignoring case and digits around it), not
        // the username or the person's name, no run of one repeated or consecutive characters.
        (
            vec![
                ("username", "ok.name"),
                ("first_name", "F"),
                ("last_name", "L"),
                ("institution", &inst),
                ("password", "PassWord1234"),
                ("password_confirm", "PassWord1234"),
            ],
            "most common passwords",
        ),
        (
            vec![
                ("username", "ok.name"),
                ("first_name", "F"),
                ("last_name", "L"),
                ("institution", &inst),
                ("password", "ok.name.2026"),
                ("password_confirm", "ok.name.2026"),
            ],
            "not be your username or your name",
        ),
        (
            vec![
                ("username", "ok.name"),
                ("first_name", "Mariana"),
                ("last_name", "Albuquerque"),
                ("institution", &inst),
                ("password", "Mariana Albuquerque"),
                ("password_confirm", "Mariana Albuquerque"),
            ],
            "not be your username or your name",
        ),
        (
            vec![
                ("username", "ok.name"),
                ("first_name", "F"),
                ("last_name", "L"),
                ("institution", &inst),
                ("password", "            "),
                ("password_confirm", "            "),
            ],
            "repeated or consecutive",
        ),
        (
            vec![
                ("username", "ok.name"),
                ("first_name", "F"),
                ("last_name", "L"),
                ("institution", &inst),
                ("password", "012345678901"),
                ("password_confirm", "012345678901"),
            ],
            "repeated or consecutive",
        ),
        // Invisible characters in a name: the whole class is refused, not a list.
        (
            vec![
                ("username", "ok.name"),
                ("first_name", "Ana\u{AD}"),
                ("last_name", "L"),
                ("institution", &inst),
                ("password", "glove wrist tram 42"),
                ("password_confirm", "glove wrist tram 42"),
            ],
            "characters that are not allowed",
        ),
        (
            vec![
                ("username", "ok.name"),
                ("first_name", "F"),
                ("last_name", "Costa\u{E0041}\u{2028}"),
                ("institution", &inst),
                ("password", "glove wrist tram 42"),
                ("password_confirm", "glove wrist tram 42"),
            ],
            "characters that are not allowed",
        ),
    ];
    for (fields, message) in cases {
        let r = c.post("/register", &fields).await;
        assert_eq!(r.status, 422, "{fields:?}");
        assert!(r.body.contains(message), "{fields:?}: no {message:?}");
        assert!(!r.body.contains("<script>alert"), "unescaped input echoed");
    }
    let r = c
        .post(
            "/register",
            &[
                ("username", "ok.name"),
                ("first_name", "<script>alert(1)</script>"),
                ("password", ""),
            ],
        )
        .await;
    assert!(
        r.body.contains("&lt;script&gt;alert(1)&lt;/script&gt;")
            || r.body.contains("&#60;script&#62;"),
        "the value comes back escaped"
    );
    assert_eq!(count(app, "users").await, users_before);
}
on_both_engines!(
    bad_registrations_change_nothing_both,
    bad_registrations_change_nothing
);

async fn hostile_strings_are_data_not_code(app: &TestApp) {
    Fixture::seed(&app.db).await;
    let mut c = app.client();
    // SQL-looking sign-in.
    let r = c.sign_in("' OR 1=1 --", "' OR '1'='1").await;
    assert_eq!(r.status, 401);
    assert!(
        r.body.contains("&#39; OR 1=1 --") || r.body.contains("&#x27; OR 1=1 --"),
        "{}",
        head(&r.body, 2000)
    );
    c.sign_in("a1", PW).await.assert_redirect("/");
    // SQL- and script-looking filters match nothing, and come back escaped.
    let r = c
        .get("/evaluations?patient=%27%20OR%201%3D1%20--&user=%3Cscript%3Ex%3C%2Fscript%3E")
        .await;
    assert_eq!(r.status, 200);
    assert!(r.body.contains("No evaluations match."));
    assert!(!r.body.contains("<script>x</script>"));
    assert!(
        r.body.contains("&lt;script&gt;x&lt;/script&gt;") || r.body.contains("&#60;script&#62;")
    );
    // LIKE wildcards are literal.
    let r = c.get_htmx("/evaluations?patient=%25").await;
    assert!(r.body.contains("No evaluations match."));
    // Wrong types in filters give a notice, not an error.
    let r = c
        .get_htmx("/evaluations?min_flexion=lots&page=abc&from=yesterday&limb=middle")
        .await;
    assert_eq!(r.status, 200);
    assert!(r.body.contains("Minimum flexion must be a number"));
    assert!(r.body.contains("must look like 2026-01-31"));
    assert!(r.body.contains("Limb must be left or right"));
    assert!(r.body.contains("6 evaluations"));
    // Overlong filter text is ignored with a notice.
    let long = "p".repeat(300);
    let r = c.get_htmx(&format!("/evaluations?patient={long}")).await;
    assert!(r.body.contains("too long"));

    // An administrator's institution with markup shows as text.
    let mut admin = app.client();
    admin.sign_in("admin", PW).await;
    admin
        .post("/admin/institutions", &[("name", "<b>Bold</b> & Co")])
        .await
        .assert_redirect("/admin/institutions");
    let page = admin.get("/admin/institutions").await;
    assert!(
        page.body.contains("&lt;b&gt;Bold&lt;/b&gt; &amp; Co")
            || page.body.contains("&#60;b&#62;Bold")
    );
    assert!(!page.body.contains("<b>Bold</b>"));
    let before = count(app, "institutions").await;
    let r = admin.post("/admin/institutions", &[("name", "   ")]).await;
    assert_eq!(r.status, 422);
    assert!(r.body.contains("Enter the institution name."));
    let r = admin
        .post("/admin/institutions", &[("name", "hospital a")])
        .await;
    assert_eq!(r.status, 409);
    assert!(r.body.contains("already exists"));
    let r = admin
        .post("/admin/institutions", &[("name", &"n".repeat(101))])
        .await;
    assert_eq!(r.status, 422);
    assert_eq!(count(app, "institutions").await, before);
}
on_both_engines!(
    hostile_strings_are_data_not_code_both,
    hostile_strings_are_data_not_code
);

async fn institution_names_are_unique_ignoring_case_beyond_ascii(app: &TestApp) {
    Fixture::seed(&app.db).await;
    let mut admin = app.client();
    admin.sign_in("admin", PW).await;
    admin
        .post("/admin/institutions", &[("name", "Hospital de Évora")])
        .await
        .assert_redirect("/admin/institutions");
    let before = count(app, "institutions").await;
    let r = admin
        .post("/admin/institutions", &[("name", "HOSPITAL DE ÉVORA")])
        .await;
    assert_eq!(r.status, 409, "SQLite's lower() does not fold É");
    assert!(r.body.contains("already exists"));
    // Renaming onto another institution's name is refused the same way.
    let (b,): (i64,) = sqlx::query_as("SELECT id FROM institutions WHERE name = 'Hospital B'")
        .fetch_one(app.db.pool())
        .await
        .unwrap();
    let r = admin
        .post(
            &format!("/admin/institutions/{b}/rename"),
            &[("name", "hospital de évora")],
        )
        .await;
    assert_eq!(r.status, 409);
    assert_eq!(count(app, "institutions").await, before);
    assert!(
        bioglove::db::institutions::find_by_name(&app.db, "hOSPITAL dE éVORA")
            .await
            .unwrap()
            .is_some()
    );
    // A change of case of its own name is a rename, not a clash.
    let (e,): (i64,) =
        sqlx::query_as("SELECT id FROM institutions WHERE name = 'Hospital de Évora'")
            .fetch_one(app.db.pool())
            .await
            .unwrap();
    admin
        .post(
            &format!("/admin/institutions/{e}/rename"),
            &[("name", "HOSPITAL DE ÉVORA")],
        )
        .await
        .assert_redirect("/admin/institutions");
}
on_both_engines!(
    institution_names_are_unique_ignoring_case_beyond_ascii_both,
    institution_names_are_unique_ignoring_case_beyond_ascii
);

async fn unreadable_forms_and_queries_get_the_error_page(app: &TestApp) {
    let f = Fixture::seed(&app.db).await;
    let users_before = count(app, "users").await;
    let mut c = app.client();
    let token = c.ensure_csrf().await;
    // A field sent twice.
    let r = c
        .post_raw(
            "/register",
            &[
                ("csrf", &token),
                ("username", "x.one"),
                ("username", "x.two"),
            ],
        )
        .await;
    assert_eq!(r.status, 400);
    assert!(r.body.contains("could not be read"), "{}", r.body);
    assert!(
        r.body.contains("<html"),
        "the application's page, not plain text"
    );
    assert_eq!(count(app, "users").await, users_before);

    c.sign_in("a1", PW).await.assert_redirect("/");
    // The same for htmx: a message in the page's message area.
    let r = c.get_htmx("/evaluations?patient=a&patient=b").await;
    assert_eq!(r.status, 400);
    assert_eq!(r.header("hx-retarget"), Some("#messages"));
    assert!(r.body.contains("could not be read"));
    // A state-changing htmx request whose body is not a form.
    let token = c.csrf.clone().unwrap();
    let path = format!("/evaluations/{}/discard", f.eval_a1[0]);
    let r = c
        .request(
            "POST",
            &path,
            &[("hx-request", "true"), ("x-csrf-token", &token)],
            Some(("{\"page\": 1}".into(), "application/json")),
        )
        .await;
    assert_eq!(r.status, 400);
    assert!(r.body.contains("could not be read"));
    let e = bioglove::db::evaluations::get(
        &app.db,
        bioglove::db::evaluations::Scope::Everything,
        f.eval_a1[0],
    )
    .await
    .unwrap()
    .unwrap();
    assert!(!e.discarded, "nothing changed");
}
on_both_engines!(
    unreadable_forms_and_queries_get_the_error_page_both,
    unreadable_forms_and_queries_get_the_error_page
);
