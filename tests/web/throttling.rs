//! Sign-in throttling per account and address pair, per address, and the account back-off that
//! never keeps the owner out; throttling of account creation.

use crate::common::*;
use crate::on_both_engines;

/// Posts the form `fields` to `path` from client address `xff` (the server trusts the proxy
/// header in these tests), with a fresh browser.
async fn post_from(app: &TestApp, xff: &str, path: &str, fields: &[(&str, &str)]) -> Resp {
    let mut c = app.client();
    let token = c.ensure_csrf().await;
    let mut all = vec![("csrf", token.as_str())];
    all.extend_from_slice(fields);
    let body = form_urlencoded::Serializer::new(String::new())
        .extend_pairs(all)
        .finish();
    c.request(
        "POST",
        path,
        &[("x-forwarded-for", xff)],
        Some((body, "application/x-www-form-urlencoded")),
    )
    .await
}

async fn sign_in_from(app: &TestApp, xff: &str, username: &str, password: &str) -> Resp {
    post_from(
        app,
        xff,
        "/sign-in",
        &[("username", username), ("password", password)],
    )
    .await
}

async fn count(app: &TestApp, sql: &str) -> i64 {
    let (n,): (i64,) = sqlx::query_as(sqlx::AssertSqlSafe(sql.to_owned()))
        .fetch_one(app.db.pool())
        .await
        .unwrap();
    n
}

async fn repeated_failures_throttle_the_account_then_the_address(app: &TestApp) {
    Fixture::seed(&app.db).await;
    let mut c = app.client();
    for _ in 0..5 {
        assert_eq!(c.sign_in("a1", "not the password").await.status, 401);
    }
    // From this address even the right password is refused now, with a clear message.
    let r = c.sign_in("a1", PW).await;
    assert_eq!(r.status, 429);
    assert!(r.body.contains("Too many failed sign-in attempts"));
    assert!(r.header("retry-after").is_some());
    // Case does not help.
    assert_eq!(c.sign_in("A1", PW).await.status, 429);
    // Another account from the same address is still fine (5 < 20 address failures).
    let mut other = app.client();
    other.sign_in("a2", PW).await.assert_redirect("/");

    // 15 more failures on made-up accounts bring the address to 20.
    for i in 0..15 {
        assert_eq!(c.sign_in(&format!("ghost{i}"), "x").await.status, 401);
    }
    let mut third = app.client();
    assert_eq!(third.sign_in("b1", PW).await.status, 429);

    let (n,): (i64,) =
        sqlx::query_as("SELECT COUNT(*) FROM audit_log WHERE action = 'sign_in_throttled'")
            .fetch_one(app.db.pool())
            .await
            .unwrap();
    assert_eq!(n, 3);
}
on_both_engines!(
    repeated_failures_throttle_the_account_then_the_address_both,
    repeated_failures_throttle_the_account_then_the_address
);

async fn a_successful_sign_in_resets_the_account_count(app: &TestApp) {
    Fixture::seed(&app.db).await;
    let mut c = app.client();
    for _ in 0..4 {
        assert_eq!(c.sign_in("a1", "nope nope").await.status, 401);
    }
    c.sign_in("a1", PW).await.assert_redirect("/");
    c.post("/sign-out", &[]).await;
    for _ in 0..4 {
        assert_eq!(c.sign_in("a1", "nope nope").await.status, 401);
    }
    c.sign_in("a1", PW).await.assert_redirect("/");
}
on_both_engines!(
    a_successful_sign_in_resets_the_account_count_both,
    a_successful_sign_in_resets_the_account_count
);

async fn unicode_look_alikes_share_the_account_count(app: &TestApp) {
    Fixture::seed(&app.db).await;
    let mut c = app.client();
    for _ in 0..5 {
        assert_eq!(c.sign_in("admin", "not the password").await.status, 401);
    }
    // PostgreSQL's lower() maps 'İ' to 'i'; the typed name must not reach "admin" under a
    // throttling key of its own.
    for name in ["admİn", "ADMİN", "AdMiN"] {
        let r = c.sign_in(name, PW).await;
        assert!(
            r.status == 429 || r.status == 401,
            "{name}: {} {:?}",
            r.status,
            r.location()
        );
    }
    assert_eq!(
        c.get("/admin/evaluations").await.location(),
        Some("/sign-in")
    );
}
on_both_engines!(
    unicode_look_alikes_share_the_account_count_both,
    unicode_look_alikes_share_the_account_count
);

async fn a_burst_of_parallel_guesses_gets_no_more_than_the_limit(app: &TestApp) {
    Fixture::seed(&app.db).await;
    // Every attempt has its own session, as separate browsers would.
    let mut clients = Vec::new();
    for _ in 0..16 {
        let mut c = app.client();
        c.ensure_csrf().await;
        clients.push(c);
    }
    let tasks: Vec<_> = clients
        .into_iter()
        .map(|mut c| {
            tokio::spawn(async move {
                c.post("/sign-in", &[("username", "a1"), ("password", "guess")])
                    .await
                    .status
            })
        })
        .collect();
    let mut statuses = Vec::new();
    for t in tasks {
        statuses.push(t.await.unwrap());
    }
    let (guesses,): (i64,) = sqlx::query_as(
        "SELECT COUNT(*) FROM audit_log WHERE action = 'sign_in_failed' AND target = 'a1'",
    )
    .fetch_one(app.db.pool())
    .await
    .unwrap();
    assert_eq!(guesses, 5, "{statuses:?}");
    assert_eq!(statuses.iter().filter(|s| **s == 429).count(), 11);
}

// Real argon2 memory cost, so that each check takes long enough for the burst to overlap.
on_both_engines!(
    a_burst_of_parallel_guesses_gets_no_more_than_the_limit_both,
    a_burst_of_parallel_guesses_gets_no_more_than_the_limit,
    |s| s.argon2_memory_kib = 8 * 1024
);

async fn guessing_the_current_password_is_throttled_like_a_sign_in(app: &TestApp) {
    let f = Fixture::seed(&app.db).await;
    let hash_before = bioglove::db::users::find_by_id(&app.db, f.a1)
        .await
        .unwrap()
        .unwrap()
        .password_hash;
    let mut c = app.client();
    c.sign_in("a1", PW).await.assert_redirect("/");
    let change = |current: &'static str| {
        [
            ("current", current),
            ("password", "a brand new password"),
            ("password_confirm", "a brand new password"),
        ]
    };
    for _ in 0..5 {
        let r = c.post("/account/password", &change("a guess")).await;
        assert_eq!(r.status, 422);
        assert!(r.body.contains("Invalid password"));
    }
    // Now even the right current password is refused, and nothing changed.
    let r = c.post("/account/password", &change(PW)).await;
    assert_eq!(r.status, 429);
    assert!(r.body.contains("Too many wrong passwords"));
    let hash_after = bioglove::db::users::find_by_id(&app.db, f.a1)
        .await
        .unwrap()
        .unwrap()
        .password_hash;
    assert_eq!(hash_before, hash_after);
    let mut other = app.client();
    assert_eq!(
        other.sign_in("a1", "a brand new password").await.status,
        429
    );
    let (n,): (i64,) = sqlx::query_as(
        "SELECT COUNT(*) FROM audit_log WHERE action = 'password_change_failed' AND target = 'a1'",
    )
    .fetch_one(app.db.pool())
    .await
    .unwrap();
    assert_eq!(n, 5);
    let audit_page = {
        let mut admin = app.client();
        admin.sign_in("admin", PW).await;
        admin
            .get("/admin/audit?action=password_change_failed")
            .await
    };
    assert!(audit_page.body.contains("password change failed"));
}
on_both_engines!(
    guessing_the_current_password_is_throttled_like_a_sign_in_both,
    guessing_the_current_password_is_throttled_like_a_sign_in
);

async fn an_ipv6_client_cannot_dodge_the_address_limit_within_its_64(app: &TestApp) {
    Fixture::seed(&app.db).await;
    // Behind a trusted proxy, every guess from a fresh address of the same /64.
    for i in 1..=20 {
        let xff = format!("2001:db8:1:2::{i:x}");
        let mut c = app.client();
        c.get("/sign-in").await;
        let token = c.csrf.clone().unwrap();
        let body = form_urlencoded::Serializer::new(String::new())
            .extend_pairs([
                ("csrf", token.as_str()),
                ("username", &format!("ghost{i}")),
                ("password", "x"),
            ])
            .finish();
        let r = c
            .request(
                "POST",
                "/sign-in",
                &[("x-forwarded-for", &xff)],
                Some((body, "application/x-www-form-urlencoded")),
            )
            .await;
        assert_eq!(r.status, 401);
    }
    let attempt = |xff: &'static str| async move {
        let mut c = app.client();
        c.get("/sign-in").await;
        let token = c.csrf.clone().unwrap();
        let body = form_urlencoded::Serializer::new(String::new())
            .extend_pairs([
                ("csrf", token.as_str()),
                ("username", "b1"),
                ("password", PW),
            ])
            .finish();
        c.request(
            "POST",
            "/sign-in",
            &[("x-forwarded-for", xff)],
            Some((body, "application/x-www-form-urlencoded")),
        )
        .await
        .status
    };
    assert_eq!(attempt("2001:db8:1:2::99").await, 429, "same /64");
    assert_eq!(attempt("2001:db8:1:3::1").await, 303, "another /64");
}

mod an_ipv6_client_cannot_dodge_the_address_limit_within_its_64_both {
    use super::*;
    async fn spawn(engine: Engine) -> Option<TestApp> {
        TestApp::spawn_with(engine, |s| s.trust_proxy = true).await
    }
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn sqlite() {
        let app = spawn(Engine::Sqlite).await.unwrap();
        an_ipv6_client_cannot_dodge_the_address_limit_within_its_64(&app).await;
        app.finish().await;
    }
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn postgres() {
        let Some(app) = spawn(Engine::Postgres).await else {
            return;
        };
        an_ipv6_client_cannot_dodge_the_address_limit_within_its_64(&app).await;
        app.finish().await;
    }
}

/// The outside test's lockout: a stranger's wrong passwords from several addresses, then the
/// owner from an address of their own. The owner waits at most the longest back-off delay.
async fn a_strangers_guesses_never_keep_the_owner_out(app: &TestApp) {
    Fixture::seed(&app.db).await;
    let mut statuses = Vec::new();
    for i in 1..=4 {
        let xff = format!("198.51.100.{i}");
        for _ in 0..6 {
            statuses.push(
                sign_in_from(app, &xff, "admin", "a wrong guess")
                    .await
                    .status,
            );
        }
    }
    // The first address had its five guesses; every other one was made to wait.
    assert_eq!(
        statuses.iter().filter(|s| **s == 401).count(),
        5,
        "{statuses:?}"
    );
    assert_eq!(
        statuses.iter().filter(|s| **s == 429).count(),
        19,
        "{statuses:?}"
    );
    // The owner, from a new address: told how long to wait, at most the longest delay...
    let first = sign_in_from(app, "203.0.113.9", "admin", PW).await;
    assert_eq!(first.status, 429, "{}", head(&first.body, 300));
    let wait: u64 = first.header("retry-after").unwrap().parse().unwrap();
    assert!((1..=2).contains(&wait), "Retry-After {wait}");
    // ...and signed in after waiting it, although the stranger keeps guessing meanwhile.
    tokio::time::sleep(std::time::Duration::from_millis(wait * 1000 + 100)).await;
    assert_eq!(
        sign_in_from(app, "198.51.100.1", "admin", "guess")
            .await
            .status,
        429
    );
    let again = sign_in_from(app, "203.0.113.9", "admin", PW).await;
    again.assert_redirect("/");
    // Signing in ended the back-off: the owner's other device gets in at once.
    sign_in_from(app, "203.0.113.77", "admin", PW)
        .await
        .assert_redirect("/");
    // The stranger's first address is still refused for the account.
    assert_eq!(
        sign_in_from(app, "198.51.100.1", "admin", PW).await.status,
        429
    );
}

mod a_strangers_guesses_never_keep_the_owner_out_both {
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
        a_strangers_guesses_never_keep_the_owner_out(&app).await;
        app.finish().await;
    }
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn postgres() {
        let Some(app) = spawn(Engine::Postgres).await else {
            return;
        };
        a_strangers_guesses_never_keep_the_owner_out(&app).await;
        app.finish().await;
    }
}

/// The counts live in the database: a burst split over two app servers on one database gets no
/// more guesses than one server would.
async fn a_burst_split_over_two_servers_gets_no_more_than_the_limit(app: &TestApp) {
    Fixture::seed(&app.db).await;
    let second = app.another_server(|s| s.argon2_memory_kib = 8 * 1024).await;
    let mut clients = Vec::new();
    for i in 0..16 {
        let mut c = if i % 2 == 0 {
            app.client()
        } else {
            TestClient::new(&second)
        };
        c.ensure_csrf().await;
        clients.push(c);
    }
    let tasks: Vec<_> = clients
        .into_iter()
        .map(|mut c| {
            tokio::spawn(async move {
                c.post("/sign-in", &[("username", "b1"), ("password", "guess")])
                    .await
                    .status
            })
        })
        .collect();
    let mut statuses = Vec::new();
    for t in tasks {
        statuses.push(t.await.unwrap());
    }
    let guesses = count(
        app,
        "SELECT COUNT(*) FROM audit_log WHERE action = 'sign_in_failed' AND target = 'b1'",
    )
    .await;
    assert_eq!(guesses, 5, "{statuses:?}");
    assert_eq!(statuses.iter().filter(|s| **s == 429).count(), 11);
}

on_both_engines!(
    a_burst_split_over_two_servers_gets_no_more_than_the_limit_both,
    a_burst_split_over_two_servers_gets_no_more_than_the_limit,
    |s| s.argon2_memory_kib = 8 * 1024
);

async fn an_administrator_sees_and_clears_a_throttled_account(app: &TestApp) {
    Fixture::seed(&app.db).await;
    let mut c = app.client();
    for _ in 0..5 {
        assert_eq!(c.sign_in("a2", "not the password").await.status, 401);
    }
    assert_eq!(c.sign_in("a2", PW).await.status, 429);
    let mut admin = app.client();
    admin.sign_in("admin", PW).await.assert_redirect("/");
    let page = admin.get("/admin/throttling").await;
    assert_eq!(page.status, 200);
    assert!(
        page.body.contains("<strong>a2</strong>"),
        "{}",
        head(&page.body, 2000)
    );
    assert!(page.body.contains("back-off"));
    // Clinicians may not see or clear it.
    let mut clinician = app.client();
    clinician.sign_in("b1", PW).await;
    assert_eq!(clinician.get("/admin/throttling").await.status, 403);
    assert_eq!(
        clinician
            .post(
                "/admin/throttling/clear",
                &[("what", "account"), ("name", "a2")]
            )
            .await
            .status,
        403
    );
    assert_eq!(c.sign_in("a2", PW).await.status, 429);
    // Bad input changes nothing.
    let r = admin
        .post(
            "/admin/throttling/clear",
            &[("what", "everything"), ("name", "a2")],
        )
        .await;
    assert_eq!(r.status, 400);
    let r = admin
        .post(
            "/admin/throttling/clear",
            &[("what", "account"), ("name", "a2")],
        )
        .await;
    r.assert_redirect("/admin/throttling");
    let page = admin.get("/admin/throttling").await;
    assert!(page.body.contains("may sign in again from every address"));
    assert!(!page.body.contains("<strong>a2</strong>"));
    c.sign_in("a2", PW).await.assert_redirect("/");
    assert_eq!(
        count(
            app,
            "SELECT COUNT(*) FROM audit_log WHERE action = 'throttle_cleared' AND target = 'a2'"
        )
        .await,
        1
    );
}
on_both_engines!(
    an_administrator_sees_and_clears_a_throttled_account_both,
    an_administrator_sees_and_clears_a_throttled_account
);

async fn a_password_reset_ends_the_throttling(app: &TestApp) {
    let f = Fixture::seed(&app.db).await;
    let mut c = app.client();
    for _ in 0..5 {
        assert_eq!(c.sign_in("a1", "not the password").await.status, 401);
    }
    assert_eq!(c.sign_in("a1", PW).await.status, 429);
    let mut admin = app.client();
    admin.sign_in("admin", PW).await;
    let page = admin
        .post(&format!("/admin/users/{}/reset-password", f.a1), &[])
        .await;
    let otp = one_time_password(&page.body);
    // The same address that guessed gets in with the one-time password at once.
    c.sign_in("a1", &otp)
        .await
        .assert_redirect("/account/password");
}
on_both_engines!(
    a_password_reset_ends_the_throttling_both,
    a_password_reset_ends_the_throttling
);

/// The outside test's register flood: from one address, "Create account" is throttled (the
/// probes of which usernames exist too), and meanwhile a sign-in from elsewhere is neither
/// refused nor starved of hashing slots (its latency is measured by `bench signin-flood`).
async fn account_creation_is_throttled_per_address_and_cannot_starve_sign_in(app: &TestApp) {
    let f = Fixture::seed(&app.db).await;
    let inst = f.inst_a.to_string();
    let fields = |username: &'static str| {
        let inst = inst.clone();
        move || {
            vec![
                ("username".to_owned(), username.to_owned()),
                ("first_name".to_owned(), "Flood".to_owned()),
                ("last_name".to_owned(), "Client".to_owned()),
                ("institution".to_owned(), inst.clone()),
                ("password".to_owned(), "flood password 2026".to_owned()),
                (
                    "password_confirm".to_owned(),
                    "flood password 2026".to_owned(),
                ),
            ]
        }
    };
    let taken = fields("admin");
    let flood: Vec<_> = (0..24)
        .map(|_| {
            let base = app.base.clone();
            let form = taken();
            tokio::spawn(async move {
                let mut c = TestClient::new(&base);
                let pairs: Vec<(&str, &str)> =
                    form.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
                let token = c.ensure_csrf().await;
                let mut all = vec![("csrf", token.as_str())];
                all.extend(pairs);
                let body = form_urlencoded::Serializer::new(String::new())
                    .extend_pairs(all)
                    .finish();
                c.request(
                    "POST",
                    "/register",
                    &[("x-forwarded-for", "192.0.2.66")],
                    Some((body, "application/x-www-form-urlencoded")),
                )
                .await
                .status
            })
        })
        .collect();
    let signed_in = sign_in_from(app, "203.0.113.5", "b1", PW).await;
    let mut statuses = Vec::new();
    for t in flood {
        statuses.push(t.await.unwrap());
    }
    signed_in.assert_redirect("/");
    assert_eq!(
        statuses.iter().filter(|s| **s == 409).count(),
        10,
        "{statuses:?}"
    );
    assert_eq!(
        statuses.iter().filter(|s| **s == 429).count(),
        14,
        "{statuses:?}"
    );
    // Refused: even a new, valid account from that address, with a clear message.
    let new = fields("fresh.name")();
    let pairs: Vec<(&str, &str)> = new.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
    let r = post_from(app, "192.0.2.66", "/register", &pairs).await;
    assert_eq!(r.status, 429);
    assert!(
        r.body
            .contains("Too many accounts created from your address")
    );
    assert!(
        bioglove::db::users::find_by_username(&app.db, "fresh.name")
            .await
            .unwrap()
            .is_none()
    );
    // Another address may still create it.
    let r = post_from(app, "192.0.2.67", "/register", &pairs).await;
    assert_eq!(r.status, 200, "{}", head(&r.body, 300));
    assert!(
        bioglove::db::users::find_by_username(&app.db, "fresh.name")
            .await
            .unwrap()
            .is_some()
    );
}

mod account_creation_is_throttled_per_address_and_cannot_starve_sign_in_both {
    use super::*;
    async fn spawn(engine: Engine) -> Option<TestApp> {
        TestApp::spawn_with(engine, |s| s.trust_proxy = true).await
    }
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn sqlite() {
        let app = spawn(Engine::Sqlite).await.unwrap();
        account_creation_is_throttled_per_address_and_cannot_starve_sign_in(&app).await;
        app.finish().await;
    }
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn postgres() {
        let Some(app) = spawn(Engine::Postgres).await else {
            return;
        };
        account_creation_is_throttled_per_address_and_cannot_starve_sign_in(&app).await;
        app.finish().await;
    }
}
