//! The serial port's side: opens the port (retrying while it is missing, busy or lost),
//! forwards what it reads, writes what the page sends, and judges whether a glove is talking.

use std::sync::Arc;
use std::time::Duration;

use axum::body::Bytes;
use bioglove_core::protocol::Decoder;
use tokio::io::{AsyncReadExt as _, AsyncWriteExt as _};
use tokio::sync::mpsc;
use tokio_serial::{SerialPortBuilderExt as _, SerialStream};

use super::hub::Hub;
use bioglove_wire::bridge::{Reason, Status};

/// Time between two attempts to open the port.
const RETRY_EVERY: Duration = Duration::from_secs(1);
/// Time between two `stats` messages.
const STATS_EVERY: Duration = Duration::from_secs(2);

/// Which port, and how to judge it.
#[derive(Debug, Clone)]
pub struct PortConfig {
    /// The port's path, as given.
    pub path: String,
    /// Its speed, bit/s.
    pub baud: u32,
    /// No valid frame within this time of opening it: not a glove.
    pub frame_timeout: Duration,
}

/// Why the port is not open: a code and words for the clinician.
type Failure = (Reason, String);

/// Runs the port's side for as long as the bridge runs.
pub async fn run(config: PortConfig, hub: Arc<Hub>, mut from_page: mpsc::Receiver<Bytes>) {
    let mut opened_before = false;
    let mut last_failure: Option<Failure> = None;
    loop {
        match open(&config) {
            Ok(port) => {
                tracing::info!(port = %config.path, baud = config.baud, "glove port open");
                let (port_name, baud) = (config.path.clone(), config.baud);
                let connected = Status::Connected {
                    port: port_name.clone(),
                    baud,
                };
                let told = if opened_before {
                    Status::Reconnected {
                        port: port_name,
                        baud,
                    }
                } else {
                    connected.clone()
                };
                hub.set_state(told, vec![connected]);
                opened_before = true;
                let why = pump(port, &config, &hub, &mut from_page).await;
                let failure = (
                    Reason::Unplugged,
                    format!(
                        "{} was lost ({why}): waiting for it to come back",
                        config.path
                    ),
                );
                report(&config, &hub, &failure);
                last_failure = Some(failure);
            }
            Err(failure) => {
                if last_failure.as_ref() != Some(&failure) {
                    report(&config, &hub, &failure);
                    last_failure = Some(failure);
                }
                refuse_page_bytes_for(RETRY_EVERY, &hub, &mut from_page).await;
            }
        }
    }
}

fn report(config: &PortConfig, hub: &Hub, (reason, message): &Failure) {
    tracing::warn!("{message}");
    let status = Status::Disconnected {
        port: config.path.clone(),
        reason: *reason,
        message: message.clone(),
    };
    hub.set_state(status.clone(), vec![status]);
}

/// Opens the port exclusively (another program, or another bridge, cannot open it meanwhile).
fn open(config: &PortConfig) -> Result<SerialStream, Failure> {
    tokio_serial::new(&config.path, config.baud)
        .open_native_async()
        .map_err(|e| describe_open_error(&config.path, &e))
}

fn describe_open_error(path: &str, e: &tokio_serial::Error) -> Failure {
    use std::io::ErrorKind as Io;
    use tokio_serial::ErrorKind as Serial;
    match e.kind {
        Serial::Io(Io::NotFound) => (
            Reason::Missing,
            format!("{path} does not exist: is the glove plugged in? Retrying every second"),
        ),
        // How serialport reports a port locked by another opener.
        Serial::NoDevice => (
            Reason::Busy,
            format!("{path} is in use by another program (or another bridge): close it"),
        ),
        Serial::Io(Io::PermissionDenied) => (
            Reason::PermissionDenied,
            format!("no permission to open {path} (on Linux, add the user to the `dialout` group)"),
        ),
        _ => (
            Reason::Error,
            format!("cannot open {path} as a serial port: {}", e.description),
        ),
    }
}

/// Moves bytes both ways until the port fails; returns why it did.
async fn pump(
    port: SerialStream,
    config: &PortConfig,
    hub: &Hub,
    from_page: &mut mpsc::Receiver<Bytes>,
) -> String {
    let (mut reader, mut writer) = tokio::io::split(port);
    // Judges the stream only (is it a glove, how clean is it): the page runs its own decoder on
    // the bytes, which are forwarded unchanged.
    let mut decoder = Decoder::new();
    let mut events = Vec::new();
    let mut buf = vec![0u8; 4096];
    let judge = tokio::time::sleep(config.frame_timeout);
    tokio::pin!(judge);
    let mut judged = false;
    let mut not_a_glove = false;
    let start = tokio::time::Instant::now();
    let mut stats = tokio::time::interval_at(start + STATS_EVERY, STATS_EVERY);
    loop {
        tokio::select! {
            read = reader.read(&mut buf) => match read {
                // A terminal reads end-of-file once its other side hung up.
                Ok(0) => return "end of file".to_owned(),
                Ok(n) => {
                    decoder.push(&buf[..n], 0.0, &mut events);
                    events.clear();
                    hub.glove_bytes(Bytes::copy_from_slice(&buf[..n]));
                    if not_a_glove && talks_like_a_glove(&decoder) {
                        not_a_glove = false;
                        tracing::info!(port = %config.path, "valid frames arrive now");
                        let connected = Status::Connected { port: config.path.clone(), baud: config.baud };
                        hub.set_state(connected.clone(), vec![connected]);
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return e.to_string(),
            },
            Some(bytes) = from_page.recv() => {
                if let Err(e) = writer.write_all(&bytes).await {
                    hub.tell(Status::WriteFailed { bytes: bytes.len(), message: e.to_string() });
                    return format!("writing failed: {e}");
                }
            }
            () = &mut judge, if !judged => {
                judged = true;
                if !talks_like_a_glove(&decoder) {
                    not_a_glove = true;
                    let seconds = config.frame_timeout.as_secs_f64();
                    let bytes = decoder.stats().bytes;
                    tracing::warn!(
                        "no valid glove frame from {} within {seconds} s ({bytes} bytes \
                         received): is this the glove's port, at the glove's speed (--baud)?",
                        config.path
                    );
                    hub.add_state(Status::NotAGlove { port: config.path.clone(), seconds, bytes });
                }
            }
            _ = stats.tick() => hub.tell(Status::Stats(decoder.stats())),
        }
    }
}

/// A glove sends frames, or calibration answers while it calibrates (and sends no frames).
fn talks_like_a_glove(decoder: &Decoder) -> bool {
    let stats = decoder.stats();
    stats.frames > 0 || stats.acks > 0
}

/// Waits `time`, answering the page's bytes with `write_failed` (the port is not open).
async fn refuse_page_bytes_for(time: Duration, hub: &Hub, from_page: &mut mpsc::Receiver<Bytes>) {
    let until = tokio::time::sleep(time);
    tokio::pin!(until);
    loop {
        tokio::select! {
            () = &mut until => return,
            Some(bytes) = from_page.recv() => hub.tell(Status::WriteFailed {
                bytes: bytes.len(),
                message: "the glove is not connected".to_owned(),
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn open_errors_say_what_to_do() {
        let error = |kind| tokio_serial::Error::new(kind, "x");
        let reason = |kind| describe_open_error("/dev/ttyUSB0", &error(kind)).0;
        use std::io::ErrorKind as Io;
        use tokio_serial::ErrorKind as Serial;
        assert_eq!(reason(Serial::Io(Io::NotFound)), Reason::Missing);
        assert_eq!(reason(Serial::NoDevice), Reason::Busy);
        assert_eq!(
            reason(Serial::Io(Io::PermissionDenied)),
            Reason::PermissionDenied
        );
        assert_eq!(reason(Serial::Unknown), Reason::Error);
        let (_, message) = describe_open_error("/dev/ttyUSB0", &error(Serial::NoDevice));
        assert!(message.contains("/dev/ttyUSB0") && message.contains("in use"));
    }

    #[tokio::test]
    async fn a_missing_port_is_reported_once_and_page_bytes_are_refused() {
        let (hub, from_page) = Hub::new();
        let (_, mut rx) = hub.subscribe();
        let config = PortConfig {
            path: "/nonexistent/bioglove-port".to_owned(),
            baud: 115_200,
            frame_timeout: Duration::from_secs(5),
        };
        let task = tokio::spawn(run(config, Arc::clone(&hub), from_page));
        let first = rx.recv().await.unwrap();
        assert!(
            matches!(
                &first,
                super::super::hub::ToPage::Status(Status::Disconnected {
                    reason: Reason::Missing,
                    ..
                })
            ),
            "{first:?}"
        );
        hub.page_bytes(Bytes::from_static(b"cal")).await;
        let next = rx.recv().await.unwrap();
        assert!(
            matches!(
                &next,
                super::super::hub::ToPage::Status(Status::WriteFailed { bytes: 3, .. })
            ),
            "the retry must not repeat the same failure: {next:?}"
        );
        task.abort();
    }
}
