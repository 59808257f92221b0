//! The serial bridge end to end over real pseudo-terminals: `bioglove simulate --pty` plays the
//! glove, the real `bioglove bridge` serves it, and a WebSocket client plays the evaluation page.
//! Frames arrive intact, `cal` reaches the glove and its answers come back, foreign pages and a
//! second page are refused, a glove unplugged and plugged in again is picked up, and a port
//! that is not a glove or is busy is reported as such.
#![cfg(unix)]

use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

use bioglove_core::protocol::{Ack, Decoder, DecoderStats, Event, MAX_FRAME_LEN};
use futures_util::{SinkExt as _, StreamExt as _};
use serde_json::Value;
use tokio::io::{AsyncBufReadExt as _, BufReader};
use tokio::net::TcpStream;
use tokio::process::{Child, Command};
use tokio_tungstenite::tungstenite::client::IntoClientRequest as _;
use tokio_tungstenite::tungstenite::http::StatusCode;
use tokio_tungstenite::tungstenite::{self, Message};
use tokio_tungstenite::{MaybeTlsStream, WebSocketStream};

const BIN: &str = env!("CARGO_BIN_EXE_bioglove");
/// The BioGlove server whose pages may use the bridge.
const SERVER: &str = "http://127.0.0.1:8080";
/// How long any one expected event may take: generous, for a loaded machine.
const WAIT: Duration = Duration::from_secs(60);

/// A scratch directory removed on drop.
struct Scratch(PathBuf);

impl Scratch {
    fn new(name: &str) -> Scratch {
        static N: AtomicUsize = AtomicUsize::new(0);
        let dir = std::env::temp_dir().join(format!(
            "bioglove-bridge-{}-{}-{name}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        std::fs::create_dir_all(&dir).unwrap();
        Scratch(dir)
    }

    fn path(&self, file: &str) -> PathBuf {
        self.0.join(file)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Starts `bioglove ARGS` (killed when dropped) and returns it with the first line it prints.
async fn spawn(args: &[&str]) -> (Child, String) {
    let mut child = Command::new(BIN)
        .args(args)
        .stdout(Stdio::piped())
        .kill_on_drop(true)
        .spawn()
        .expect("the bioglove binary runs");
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let first = tokio::time::timeout(WAIT, lines.next_line())
        .await
        .unwrap_or_else(|_| panic!("bioglove {args:?} printed nothing"))
        .unwrap()
        .unwrap_or_else(|| panic!("bioglove {args:?} ended without a line"));
    // Keep reading, so the child never writes into a closed pipe.
    tokio::spawn(async move { while let Ok(Some(_)) = lines.next_line().await {} });
    (child, first)
}

/// Starts a bridge on `port`; returns it with its WebSocket URL.
async fn start_bridge(port: &Path, extra: &[&str]) -> (Child, String) {
    let mut args = vec![
        "bridge",
        "--port",
        s(port),
        "--bind",
        "127.0.0.1:0",
        "--allow-origin",
        SERVER,
    ];
    args.extend_from_slice(extra);
    let (bridge, url) = spawn(&args).await;
    assert!(
        url.starts_with("ws://127.0.0.1:") && url.ends_with("/glove"),
        "{url}"
    );
    (bridge, url)
}

/// Plugs a virtual glove in at `link`: starts `simulate --pty` and points the link at its
/// terminal in one step, as udev keeps `/dev/serial/by-id/…` pointing at a USB adapter.
async fn plug_in(link: &Path) -> Child {
    let (glove, pty) = spawn(&[
        "simulate",
        "--scenario",
        "rest",
        // Nothing lost or corrupted on the glove's side: every defect would be the bridge's.
        "--ideal",
        "--cal-phase-s",
        "1",
        "--pty",
    ])
    .await;
    assert!(pty.starts_with('/'), "not a terminal path: {pty}");
    let new = link.with_extension("new");
    let _ = std::fs::remove_file(&new);
    std::os::unix::fs::symlink(&pty, &new).unwrap();
    std::fs::rename(&new, link).unwrap();
    glove
}

type Socket = WebSocketStream<MaybeTlsStream<TcpStream>>;

async fn connect(url: &str, origin: Option<&str>) -> Result<Socket, tungstenite::Error> {
    let mut request = url.into_client_request()?;
    if let Some(origin) = origin {
        request
            .headers_mut()
            .insert("origin", origin.parse().unwrap());
    }
    let connecting = tokio_tungstenite::connect_async(request);
    let (socket, _) = tokio::time::timeout(WAIT, connecting)
        .await
        .expect("the handshake ends in time")?;
    Ok(socket)
}

/// The HTTP status of a refused handshake.
fn refusal(handshake: Result<Socket, tungstenite::Error>) -> StatusCode {
    match handshake {
        Err(tungstenite::Error::Http(response)) => response.status(),
        Err(e) => panic!("the handshake failed without an HTTP answer: {e}"),
        Ok(_) => panic!("the handshake was accepted"),
    }
}

/// The evaluation page's side of the socket.
struct Page {
    socket: Socket,
    /// Glove bytes received since the last `clear`.
    bytes: Vec<u8>,
}

impl Page {
    async fn open(url: &str) -> Page {
        let socket = connect(url, Some(SERVER))
            .await
            .expect("the server's page is accepted");
        Page {
            socket,
            bytes: Vec::new(),
        }
    }

    /// Reads one message: glove bytes are kept, a status message is returned.
    async fn read(&mut self) -> Option<Value> {
        let message = self
            .socket
            .next()
            .await
            .expect("the bridge keeps the socket open")
            .expect("the socket works");
        match message {
            Message::Binary(bytes) => {
                self.bytes.extend_from_slice(&bytes);
                None
            }
            Message::Text(text) => {
                Some(serde_json::from_str(text.as_str()).expect("status messages are JSON"))
            }
            _ => None,
        }
    }

    /// Reads until a status message of kind `status`, and returns it.
    async fn until_status(&mut self, status: &str) -> Value {
        let waiting = async {
            loop {
                if let Some(message) = self.read().await
                    && message["status"] == status
                {
                    return message;
                }
            }
        };
        tokio::time::timeout(WAIT, waiting)
            .await
            .unwrap_or_else(|_| panic!("no `{status}` message within {WAIT:?}"))
    }

    /// Reads until the glove bytes received satisfy `done` (bridge status messages between them
    /// must not say the port was lost).
    async fn until_bytes(&mut self, what: &str, done: impl Fn(&[u8]) -> bool) {
        let waiting = async {
            while !done(&self.bytes) {
                if let Some(message) = self.read().await {
                    assert!(
                        !["disconnected", "reconnected", "overrun"]
                            .contains(&message["status"].as_str().unwrap_or_default()),
                        "{message}"
                    );
                }
            }
        };
        tokio::time::timeout(WAIT, waiting)
            .await
            .unwrap_or_else(|_| panic!("not {what} within {WAIT:?}"));
    }

    async fn send(&mut self, bytes: &[u8]) {
        self.socket
            .send(Message::binary(bytes.to_vec()))
            .await
            .unwrap();
    }
}

fn decode(bytes: &[u8]) -> (Vec<Event>, DecoderStats) {
    let mut decoder = Decoder::new();
    let mut events = Vec::new();
    decoder.push(bytes, 0.0, &mut events);
    (events, decoder.stats())
}

fn acks(bytes: &[u8]) -> Vec<Ack> {
    decode(bytes)
        .0
        .into_iter()
        .filter_map(|e| match e {
            Event::Ack(a) => Some(a),
            Event::Sample(_) => None,
        })
        .collect()
}

/// The stream of an ideal glove as the page received it has nothing wrong with it: no bad or
/// lost frame, nothing discarded but the cut frame it may start with.
fn assert_intact(bytes: &[u8]) {
    let (_, stats) = decode(bytes);
    assert!(stats.frames > 0);
    assert_eq!(
        (stats.malformed, stats.dropped, stats.out_of_range),
        (0, 0, 0),
        "{stats:?}"
    );
    assert!(stats.discarded_bytes < MAX_FRAME_LEN as u64, "{stats:?}");
}

/// Reads until `n` frames arrived and checks them; then `cal` and the glove's three answers.
async fn frames_then_calibration(page: &mut Page, n: u64) {
    page.until_bytes(&format!("{n} frames"), |b| decode(b).1.frames >= n)
        .await;
    assert_intact(&page.bytes);
    page.send(b"cal").await;
    page.until_bytes("ACK3", |b| acks(b).len() >= 3).await;
    assert_eq!(acks(&page.bytes), [Ack::Ack1, Ack::Ack2, Ack::Ack3]);
    // Frames resume after the calibration.
    let before = decode(&page.bytes).1.frames;
    page.until_bytes("frames after ACK3", |b| decode(b).1.frames > before + 10)
        .await;
    assert_intact(&page.bytes);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn frames_cal_and_a_replug_pass_through_the_bridge() {
    let dir = Scratch::new("replug");
    let link = dir.path("glove");
    let (_bridge, url) = start_bridge(&link, &[]).await;

    // Only the configured server's pages get the glove.
    for origin in [
        None,
        Some("null"),
        Some("https://evil.example"),
        Some("http://127.0.0.1:8081"),
        Some("http://localhost:8080"),
    ] {
        assert_eq!(
            refusal(connect(&url, origin).await),
            StatusCode::FORBIDDEN,
            "{origin:?}"
        );
    }
    let mut page = Page::open(&url).await;
    // One page at a time.
    assert_eq!(
        refusal(connect(&url, Some(SERVER)).await),
        StatusCode::CONFLICT
    );

    // Nothing is plugged in yet, and the page is told so.
    let missing = page.until_status("disconnected").await;
    assert_eq!(missing["reason"], "missing", "{missing}");
    assert_eq!(missing["port"], s(&link));
    page.send(b"cal").await;
    let refused = page.until_status("write_failed").await;
    assert_eq!(refused["bytes"], 3);

    let glove = plug_in(&link).await;
    let connected = page.until_status("connected").await;
    assert_eq!(connected["port"], s(&link));
    assert_eq!(connected["baud"], 115_200);
    frames_then_calibration(&mut page, 60).await;
    let stats = page.until_status("stats").await;
    assert!(stats["frames"].as_u64().unwrap() > 60, "{stats}");
    assert_eq!(stats["malformed"], 0);

    // Unplugged: the page is told, and the glove plugged in again is picked up.
    let mut glove = glove;
    glove.kill().await.unwrap();
    let lost = page.until_status("disconnected").await;
    assert_eq!(lost["reason"], "unplugged", "{lost}");
    page.bytes.clear();
    let _glove = plug_in(&link).await;
    let back = page.until_status("reconnected").await;
    assert_eq!(back["port"], s(&link));
    frames_then_calibration(&mut page, 40).await;

    // The page leaves; another one may come.
    page.socket.close(None).await.unwrap();
    let again = tokio::time::timeout(WAIT, async {
        loop {
            match connect(&url, Some(SERVER)).await {
                Ok(socket) => return socket,
                // The bridge may not have seen the close yet.
                Err(tungstenite::Error::Http(r)) if r.status() == StatusCode::CONFLICT => {
                    tokio::time::sleep(Duration::from_millis(100)).await;
                }
                Err(e) => panic!("{e}"),
            }
        }
    })
    .await
    .expect("the slot is freed when the page leaves");
    let mut page = Page {
        socket: again,
        bytes: Vec::new(),
    };
    // A page that connects while the port is open is told it is connected.
    page.until_status("connected").await;
}

/// A pseudo-terminal whose other side sends text that is not the glove's (a modem, say, or the
/// glove at the wrong speed), from a thread, until the test ends.
fn chatty_device() -> String {
    use nix::fcntl::{FcntlArg, OFlag, fcntl};
    use nix::pty::{grantpt, posix_openpt, ptsname_r, unlockpt};
    use std::io::Write as _;
    let master = posix_openpt(OFlag::O_RDWR | OFlag::O_NOCTTY).unwrap();
    grantpt(&master).unwrap();
    unlockpt(&master).unwrap();
    // Never block on a full buffer: what nobody reads is lost, as on a serial line.
    fcntl(&master, FcntlArg::F_SETFL(OFlag::O_NONBLOCK)).unwrap();
    let path = ptsname_r(&master).unwrap();
    std::thread::spawn(move || {
        loop {
            let _ = (&master).write(b"AT+GMR\r\nOK\r\n#;*;\xff\x00");
            std::thread::sleep(Duration::from_millis(50));
        }
    });
    path
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_device_that_is_not_a_glove_and_a_busy_port_are_reported() {
    let device = PathBuf::from(chatty_device());
    let (first_bridge, url) = start_bridge(&device, &["--frame-timeout-s", "1"]).await;
    let mut page = Page::open(&url).await;
    page.until_status("connected").await;
    let verdict = page.until_status("not_a_glove").await;
    assert_eq!(verdict["port"], s(&device));
    assert_eq!(verdict["seconds"], 1.0);
    // Its bytes are still forwarded, for the page to show or ignore.
    page.until_bytes("the device's bytes", |b| !b.is_empty())
        .await;

    // The port is held: a second bridge finds it busy...
    let (_second_bridge, second_url) = start_bridge(&device, &[]).await;
    let mut second_page = Page::open(&second_url).await;
    let busy = second_page.until_status("disconnected").await;
    assert_eq!(busy["reason"], "busy", "{busy}");
    // ...until the first one lets it go.
    let mut first_bridge = first_bridge;
    first_bridge.kill().await.unwrap();
    second_page.until_status("connected").await;
}

#[test]
fn the_bridge_refuses_unsafe_or_wrong_settings() {
    let run = |args: &[&str]| {
        let out = std::process::Command::new(BIN)
            .arg("bridge")
            .args(args)
            .output()
            .expect("the bioglove binary runs");
        assert!(!out.status.success(), "bridge {args:?} should fail");
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let port = ["--port", "/nonexistent/glove"];
    let with = |extra: &[&'static str]| [&port[..], extra].concat();
    // Loopback only: whoever reaches the socket reaches the glove.
    let error = run(&with(&["--bind", "0.0.0.0:0", "--allow-origin", SERVER]));
    assert!(error.contains("loopback"), "{error}");
    // An origin is scheme://host[:port], nothing more.
    let error = run(&with(&[
        "--allow-origin",
        "https://bioglove.example.org/evaluations",
    ]));
    assert!(error.contains("--allow-origin"), "{error}");
    // Some page must be allowed.
    let error = run(&port);
    assert!(error.contains("--allow-origin"), "{error}");
}
