//! The command-line tooling creates the first accounts.

use crate::common::*;
use std::io::Write as _;
use std::process::{Command, Stdio};

fn bioglove(args: &[&str], url: &str, stdin: Option<&str>) -> std::process::Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_bioglove"))
        .args(args)
        .env("BIOGLOVE_DATABASE_URL", url)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    if let Some(s) = stdin {
        child.stdin.take().unwrap().write_all(s.as_bytes()).unwrap();
    } else {
        drop(child.stdin.take());
    }
    child.wait_with_output().unwrap()
}

#[tokio::test]
async fn institution_and_user_commands_create_a_working_admin() {
    let file = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("cli-{}.db", bioglove::random::hex::<6>()));
    let url = format!("sqlite://{}", file.display());
    let out = bioglove(&["institution", "create", "Hospital Z"], &url, None);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = bioglove(&["institution", "create", "hospital z"], &url, None);
    assert!(!out.status.success(), "duplicate names are refused");
    let out = bioglove(
        &[
            "user",
            "create",
            "--username",
            "Chief",
            "--admin",
            "--institution",
            "Hospital Z",
            "--first-name",
            "Ana",
        ],
        &url,
        Some("cli password 123\n"),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = bioglove(
        &[
            "user",
            "create",
            "--username",
            "short.pw",
            "--institution",
            "Hospital Z",
        ],
        &url,
        Some("short\n"),
    );
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("12 to 128 characters"));
    // A common password, and the account's own name, are refused too (nothing is created).
    for (pw, says) in [
        ("password1234\n", "most common passwords"),
        ("Short.PW2026\n", "not be your username"),
    ] {
        let out = bioglove(
            &[
                "user",
                "create",
                "--username",
                "short.pw",
                "--institution",
                "Hospital Z",
            ],
            &url,
            Some(pw),
        );
        assert!(!out.status.success());
        assert!(
            String::from_utf8_lossy(&out.stderr).contains(says),
            "{pw:?}"
        );
    }
    let out = bioglove(
        &[
            "user",
            "create",
            "--username",
            "x",
            "--institution",
            "Nowhere",
        ],
        &url,
        Some("cli password 123\n"),
    );
    assert!(!out.status.success());
    let out = bioglove(
        &[
            "user",
            "create",
            "--username",
            "doc1",
            "--institution",
            "Nowhere",
        ],
        &url,
        Some("cli password 123\n"),
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("no institution named"));

    let db = bioglove::db::Db::connect(&url).await.unwrap();
    let mut settings = test_settings(&url);
    settings.argon2_memory_kib = 256;
    let app = bioglove::web::Application::build_with_db(settings, db.clone())
        .await
        .unwrap();
    let base = format!("http://127.0.0.1:{}", app.port());
    let server = tokio::spawn(app.run_until_stopped(false));
    let mut c = TestClient::new(&base);
    c.sign_in("chief", "cli password 123")
        .await
        .assert_redirect("/");
    c.get("/").await.assert_redirect("/admin/evaluations");
    server.abort();
    db.close().await;
    let _ = std::fs::remove_file(&file);
}
