//! Headless Chromium through Debian's chromedriver (fantoccini, W3C WebDriver), shared by the
//! browser tests; screenshots go to `$CARGO_TARGET_TMPDIR/screenshots/` as artifacts.

use fantoccini::{Client, ClientBuilder, Locator};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

fn find_chromedriver() -> Option<PathBuf> {
    if let Ok(p) = std::env::var("CHROMEDRIVER") {
        return Some(PathBuf::from(p));
    }
    std::env::var_os("PATH")?
        .to_str()?
        .split(':')
        .map(|d| PathBuf::from(d).join("chromedriver"))
        .find(|p| p.is_file())
}

/// A running chromedriver with one headless Chromium session; both end on drop.
pub struct Browser {
    pub client: Client,
    driver: Child,
    pub profile: PathBuf,
}

impl Browser {
    /// Starts chromedriver and a browser; `None` (test skipped) without chromedriver outside CI.
    pub async fn start() -> Option<Browser> {
        let Some(driver_path) = find_chromedriver() else {
            assert!(
                std::env::var("CI").map_or(true, |v| v != "true"),
                "chromedriver not found in CI"
            );
            eprintln!(
                "skipped: chromedriver not found (set CHROMEDRIVER or install chromium-driver)"
            );
            return None;
        };
        let chrome = std::env::var("CHROME").unwrap_or_else(|_| "/usr/bin/chromium".into());
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let driver = Command::new(&driver_path)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start chromedriver");
        let profile = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
            .join(format!("chrome-{}", bioglove::random::hex::<4>()));
        let caps: serde_json::Map<String, serde_json::Value> =
            serde_json::from_value(serde_json::json!({
                "goog:chromeOptions": {
                    "binary": chrome,
                    "args": ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--no-first-run",
                             "--disable-background-networking", "--disable-component-update", "--disable-sync", "--disable-quic",
                             "--window-size=1280,800", format!("--user-data-dir={}", profile.display())]
                }
            }))
            .unwrap();
        let mut client = None;
        for _ in 0..50 {
            match ClientBuilder::new(hyper_util::client::legacy::connect::HttpConnector::new())
                .capabilities(caps.clone())
                .connect(&format!("http://127.0.0.1:{port}"))
                .await
            {
                Ok(c) => {
                    client = Some(c);
                    break;
                }
                Err(_) => tokio::time::sleep(Duration::from_millis(200)).await,
            }
        }
        Some(Browser {
            client: client.expect("connect to chromedriver"),
            driver,
            profile,
        })
    }

    /// Ends the browser session (the driver ends on drop).
    pub async fn close(self) {
        let _ = self.client.clone().close().await;
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.driver.kill();
        let _ = self.driver.wait();
        let _ = std::fs::remove_dir_all(&self.profile);
    }
}

/// The screenshot folder, created.
pub fn screenshots() -> PathBuf {
    let shots = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("screenshots");
    std::fs::create_dir_all(&shots).unwrap();
    shots
}

/// Saves a screenshot as `name`.png.
pub async fn shot(c: &Client, name: &str) {
    let png = c.screenshot().await.expect("screenshot");
    std::fs::write(screenshots().join(format!("{name}.png")), png).expect("write screenshot");
}

/// axe-core 4.14.1 (MPL-2.0, licence in `vendor/`), run in the page.
const AXE: &str = include_str!("vendor/axe-4.14.1.min.js");

/// The WCAG 2.1 A/AA violations axe-core finds on the current page: `id: selectors` lines.
pub async fn axe_violations(c: &Client) -> Vec<String> {
    let script = format!(
        "{AXE}\n;const done = arguments[arguments.length - 1];\
         (window.axe || axe).run(document, {{runOnly: {{type: 'tag', values: ['wcag2a', 'wcag2aa', 'wcag21a', 'wcag21aa']}}}})\
         .then(r => done(r.violations.map(v => v.id + ': ' + v.help + ' at ' + v.nodes.map(n => n.target.join(' ')).join(', '))))\
         .catch(e => done(['axe failed: ' + e]));"
    );
    let out = c
        .execute_async(&script, vec![])
        .await
        .expect("run axe-core");
    serde_json::from_value(out).expect("axe's answer")
}

/// Fails the test when axe-core finds a WCAG 2.1 AA violation on the current page.
pub async fn assert_accessible(c: &Client, page: &str) {
    let v = axe_violations(c).await;
    assert!(v.is_empty(), "axe-core on {page}:\n{}", v.join("\n"));
}

/// Opens the sign-in page of `base` and signs in as `username` (see [`sign_in`]).
pub async fn sign_in_at(c: &fantoccini::Client, base: &str, username: &str) {
    c.goto(&format!("{base}/sign-in")).await.unwrap();
    sign_in(c, username).await;
}

/// Fills in the sign-in form as `username` and waits for the evaluation table.
pub async fn sign_in(c: &fantoccini::Client, username: &str) {
    c.find(Locator::Id("username"))
        .await
        .unwrap()
        .send_keys(username)
        .await
        .unwrap();
    c.find(Locator::Id("password"))
        .await
        .unwrap()
        .send_keys(crate::common::PW)
        .await
        .unwrap();
    c.find(Locator::Css("button[type=submit].primary"))
        .await
        .unwrap()
        .click()
        .await
        .unwrap();
    c.wait()
        .at_most(Duration::from_secs(10))
        .for_element(Locator::Id("results"))
        .await
        .unwrap();
}

/// A chromedriver extension command: `POST /session/{id}/{path}` with a JSON body (network
/// emulation, Chrome DevTools Protocol), which WebDriver itself does not have.
#[derive(Debug)]
struct ChromedriverCommand {
    path: &'static str,
    body: serde_json::Value,
}

impl fantoccini::wd::WebDriverCompatibleCommand for ChromedriverCommand {
    fn endpoint(
        &self,
        base_url: &url::Url,
        session_id: Option<&str>,
    ) -> Result<url::Url, url::ParseError> {
        let session = session_id.expect("a WebDriver session");
        base_url.join(&format!("session/{session}/{}", self.path))
    }

    fn method_and_body(&self, _: &url::Url) -> (axum::http::Method, Option<String>) {
        (axum::http::Method::POST, Some(self.body.to_string()))
    }
}

/// Cuts Chromium's network (`true`) or gives it back (`false`): requests fail in the network
/// stack as with a pulled cable, `navigator.onLine` follows, and `offline`/`online` events fire.
pub async fn set_offline(c: &Client, offline: bool) {
    // No added latency, no throughput limit (-1): only the cut.
    let body = serde_json::json!({"network_conditions": {
        "offline": offline, "latency": 0, "download_throughput": -1, "upload_throughput": -1,
    }});
    c.issue_cmd(ChromedriverCommand {
        path: "chromium/network_conditions",
        body,
    })
    .await
    .unwrap_or_else(|e| panic!("set Chromium offline={offline}: {e}"));
}

/// Makes Chromium's network stack fail every request whose URL matches one of `patterns` (`*`
/// wildcards; empty: none), while the rest of the network stays up.
pub async fn block_urls(c: &Client, patterns: &[&str]) {
    for (method, params) in [
        ("Network.enable", serde_json::json!({})),
        (
            "Network.setBlockedURLs",
            serde_json::json!({"urls": patterns}),
        ),
    ] {
        let body = serde_json::json!({"cmd": method, "params": params});
        c.issue_cmd(ChromedriverCommand {
            path: "goog/cdp/execute",
            body,
        })
        .await
        .unwrap_or_else(|e| panic!("CDP {method}: {e}"));
    }
}
