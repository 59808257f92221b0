//! `bioglove bridge`: the glove over a serial port (its USB serial adapter), served to the
//! evaluation page as a WebSocket on loopback.
//!
//! ```text
//! bioglove bridge --port /dev/ttyUSB0 --allow-origin https://bioglove.example.org
//! ```
//!
//! prints the WebSocket's URL (`ws://127.0.0.1:8765/glove`) on stdout, then logs on stderr.
//!
//! # Who may connect
//!
//! Any web page a clinician visits can open a WebSocket to loopback, so the bridge accepts only
//! a handshake whose `Origin` header is exactly one of the `--allow-origin` values
//! (`scheme://host[:port]`, compared as browsers write it: lower case, default port left out).
//! A handshake without `Origin` (not a browser page) or from another origin is answered
//! `403 Forbidden`. One page at a time: while one is connected, another handshake is answered
//! `409 Conflict`. The bridge listens on a loopback address only (`--bind` refuses any other):
//! whoever reaches the socket reaches the glove. A page served over HTTPS may connect to
//! `ws://127.0.0.1`: browsers treat loopback as a secure context.
//!
//! # The WebSocket protocol (path `/glove`)
//!
//! - **Binary messages, bridge → page**: the bytes read from the port, unchanged and in order
//!   (frames `*…#` and `+…#`, `ACK1`–`ACK3`, split anywhere). The page runs its own decoder on
//!   them, as on Bluetooth notifications.
//! - **Binary messages, page → bridge**: bytes written to the port unchanged, e.g. `cal` to
//!   start the magnetometer calibration. At most 4096 bytes each.
//! - **Text messages, bridge → page**: one JSON object each, its kind in `status` (the types:
//!   [`bioglove_wire::bridge::Status`]; a test checks that the page's script reads only kinds
//!   and fields they have):
//!   - `{"status":"connected","port":"/dev/ttyUSB0","baud":115200}`: the port is open. The
//!     first message to a page when it is; sent again when valid frames start after a
//!     `not_a_glove`.
//!   - `{"status":"reconnected","port":…,"baud":…}`: the port is open again after it was lost.
//!     Reset the decoder: the bytes that follow do not continue the ones before.
//!   - `{"status":"disconnected","port":…,"reason":R,"message":"…"}`: the port is not open, and
//!     the bridge retries every second. `reason` is `missing` (not plugged in), `busy`
//!     (another program holds it), `permission_denied`, `unplugged` (it was open and went
//!     away) or `error`; `message` says it in words for the clinician. Sent again when the
//!     reason changes.
//!   - `{"status":"not_a_glove","port":…,"seconds":5.0,"bytes":N}`: the port is open but sent
//!     no valid frame (nor calibration answer) within `--frame-timeout-s` of opening: another
//!     device, or the wrong `--baud`. Its bytes are still forwarded.
//!   - `{"status":"stats","frames":…,"malformed":…,"dropped":…,"discarded_bytes":…,"acks":…,"out_of_range":…,"bytes":…}`:
//!     the counters of [`bioglove_core::protocol::DecoderStats`] since the port was opened,
//!     every 2 s while it is open.
//!   - `{"status":"write_failed","bytes":N,"message":"…"}`: the page's bytes did not reach the
//!     glove (the port was not open, or writing failed).
//!   - `{"status":"overrun","lost_messages":N}`: the page read too slowly and N binary
//!     messages were skipped.
//!   - `{"status":"error","message":"…"}`: the page sent text (the bridge takes bytes only).
//!
//!   Ignore unknown `status` values and fields: later versions may add some.
//! - The bridge pings every 15 s and drops a page that has been silent (no pong either) for 45 s,
//!   so a page that vanished does not keep the slot.
//!
//! The port is opened exclusively (a second opener, such as another bridge, sees it busy).
//! When it fails (unplugged) the bridge tells the page and reopens the same path once it is
//! back: give a stable path such as `/dev/serial/by-id/…` if the device name may change.

mod hub;
pub mod origin;
mod port;
mod socket;

use std::io::{IsTerminal as _, Write as _};
use std::net::SocketAddr;
use std::time::Duration;

use anyhow::{Context as _, bail};

pub use socket::PATH;

/// Arguments of `bioglove bridge`.
#[derive(Debug, Clone, clap::Args)]
pub struct BridgeArgs {
    /// The glove's serial port (e.g. /dev/ttyUSB0, /dev/serial/by-id/…, COM3).
    #[arg(long)]
    pub port: String,
    /// Its speed, bit/s (the glove's USB serial adapter runs at 115200).
    #[arg(long, default_value_t = 115_200)]
    pub baud: u32,
    /// Loopback address and port of the WebSocket (port 0: any free port; the URL is printed).
    #[arg(long, default_value = "127.0.0.1:8765")]
    pub bind: SocketAddr,
    /// Origin (`scheme://host[:port]`) of the BioGlove server whose evaluation page may connect;
    /// repeat for several.
    #[arg(long, required = true)]
    pub allow_origin: Vec<String>,
    /// Report "not a glove" when no valid frame arrives within this many seconds of opening
    /// the port.
    #[arg(long, default_value_t = 5.0)]
    pub frame_timeout_s: f64,
}

/// Runs `bioglove bridge` until Ctrl-C or SIGTERM.
pub fn run(args: BridgeArgs) -> anyhow::Result<()> {
    // Logs go to stderr: stdout carries the URL alone, for scripts.
    let filter = tracing_subscriber::EnvFilter::try_from_env("BIOGLOVE_LOG")
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .try_init();
    if !args.bind.ip().is_loopback() {
        bail!(
            "--bind {}: the bridge listens on loopback only (127.0.0.1 or [::1]), since \
             whoever reaches it reaches the glove",
            args.bind
        );
    }
    let origins = origin::AllowedOrigins::new(&args.allow_origin).context("--allow-origin")?;
    if !(args.frame_timeout_s.is_finite() && args.frame_timeout_s > 0.0) {
        bail!("--frame-timeout-s must be a positive number of seconds");
    }
    if args.baud == 0 {
        bail!("--baud must be positive");
    }
    let config = port::PortConfig {
        path: args.port.clone(),
        baud: args.baud,
        frame_timeout: Duration::from_secs_f64(args.frame_timeout_s),
    };
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("cannot start the async runtime")?;
    runtime.block_on(async move {
        let listener = tokio::net::TcpListener::bind(args.bind)
            .await
            .with_context(|| format!("cannot listen on {}", args.bind))?;
        let address = listener.local_addr()?;
        println!("ws://{address}{PATH}");
        std::io::stdout().flush()?;
        tracing::info!(
            "bridge for {} on ws://{address}{PATH}, for pages of {}",
            config.path,
            origins.as_slice().join(", ")
        );
        let (hub, from_page) = hub::Hub::new();
        tokio::spawn(port::run(config, hub.clone(), from_page));
        let app = socket::router(hub, origins);
        tokio::select! {
            served = axum::serve(listener, app) => served.context("the WebSocket server failed"),
            () = stop_signal() => Ok(()),
        }
    })
}

async fn stop_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! { () = ctrl_c => {}, () = term => {} }
}

#[cfg(test)]
mod tests {
    use bioglove_wire::bridge::examples;

    /// The kinds the evaluation page's bridge source handles (`case 'kind':` in its `status`
    /// method), each with the fields it reads there (`s.field`).
    fn page_cases() -> Vec<(String, Vec<String>)> {
        let script = include_str!("../../static/js/evaluation/sources.js");
        let (_, body) = script
            .split_once("  status(s) {")
            .expect("the bridge source's status method");
        let (body, _) = body
            .split_once("\n  }\n")
            .expect("the end of the status method");
        body.lines()
            .filter_map(|line| {
                let rest = line.trim().strip_prefix("case '")?;
                let (kind, code) = rest.split_once("':")?;
                let word = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == '.';
                // `s.field`, not the end of a longer name such as `this.events.onState`.
                let fields = code
                    .split("s.")
                    .scan("", |before, piece| {
                        let field = (!before.ends_with(word)).then(|| {
                            piece
                                .chars()
                                .take_while(|&c| word(c) && c != '.')
                                .collect::<String>()
                        });
                        *before = piece;
                        Some(field)
                    })
                    .skip(1)
                    .flatten()
                    .collect();
                Some((kind.to_owned(), fields))
            })
            .collect()
    }

    #[test]
    fn the_page_reads_kinds_and_fields_the_bridge_sends() {
        let cases = page_cases();
        assert!(cases.len() >= 5, "the page's cases: {cases:?}");
        for (kind, fields) in cases {
            let sent = examples()
                .into_iter()
                .find(|s| s.kind() == kind)
                .unwrap_or_else(|| {
                    panic!("the page handles `{kind}`, which the bridge never sends")
                });
            let json: serde_json::Value = serde_json::from_str(&sent.to_json()).unwrap();
            for field in fields {
                assert!(
                    json.get(&field).is_some(),
                    "the page reads `{field}` of `{kind}`, which has {json}"
                );
            }
        }
    }
}
