//! The serial bridge's text messages to the evaluation page (`bioglove bridge`): one JSON
//! object each, its kind in `status`. The bridge sends these types and the page reads the same
//! names (`static/js/evaluation/sources.js`), so a renamed kind or field shows up in the tests
//! here and in the server's check of that script, not in a clinic.

use bioglove_core::protocol::DecoderStats;
use serde::{Deserialize, Serialize};

/// Why the port is not open.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Reason {
    /// No such device: the glove is not plugged in (or the path is wrong).
    Missing,
    /// Another program holds the port.
    Busy,
    /// The user running the bridge may not open the port (on Linux: not in the `dialout` group).
    PermissionDenied,
    /// The port was open and went away: unplugged, or the device was reset.
    Unplugged,
    /// Any other failure; `message` says which.
    Error,
}

/// A text message from the bridge to the page.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum Status {
    /// The port is open (first time since the bridge started, or first message to a page that
    /// connects while it is open). Binary messages with the glove's bytes follow.
    Connected {
        /// The port as given with `--port`.
        port: String,
        /// Its speed, bit/s.
        baud: u32,
    },
    /// The port is open again after it was lost: the page should reset its decoder, as the
    /// bytes that follow do not continue the ones before.
    Reconnected {
        /// The port as given with `--port`.
        port: String,
        /// Its speed, bit/s.
        baud: u32,
    },
    /// The port is not open; the bridge retries every second and says `connected` or
    /// `reconnected` when it succeeds (a new `disconnected` when the reason changes).
    Disconnected {
        /// The port as given with `--port`.
        port: String,
        /// Why, as a code.
        reason: Reason,
        /// Why, in words for the clinician.
        message: String,
    },
    /// The port is open, but no valid frame (nor calibration answer) came within `seconds` of
    /// opening it: another device, or the wrong speed. Its bytes are still forwarded.
    NotAGlove {
        /// The port as given with `--port`.
        port: String,
        /// How long the bridge waited.
        seconds: f64,
        /// Bytes received in that time.
        bytes: u64,
    },
    /// The decoder's counters since the port was (re)opened, every 2 s while it is open.
    Stats(DecoderStats),
    /// Bytes from the page that did not reach the glove.
    WriteFailed {
        /// How many.
        bytes: usize,
        /// Why, in words.
        message: String,
    },
    /// The page read too slowly and this many binary messages were skipped: its decoder will
    /// count the cut frames.
    Overrun {
        /// Binary messages skipped.
        lost_messages: u64,
    },
    /// The page sent something the bridge does not understand (text instead of binary).
    Error {
        /// What was wrong, in words.
        message: String,
    },
}

impl Status {
    /// The JSON text of the message.
    pub fn to_json(&self) -> String {
        // A plain enum of strings and numbers always serializes.
        serde_json::to_string(self).unwrap_or_default()
    }

    /// The message's kind: the value of its `status` field.
    pub fn kind(&self) -> &'static str {
        match self {
            Status::Connected { .. } => "connected",
            Status::Reconnected { .. } => "reconnected",
            Status::Disconnected { .. } => "disconnected",
            Status::NotAGlove { .. } => "not_a_glove",
            Status::Stats(_) => "stats",
            Status::WriteFailed { .. } => "write_failed",
            Status::Overrun { .. } => "overrun",
            Status::Error { .. } => "error",
        }
    }
}

/// One message of each kind, with made-up values: for tests on either side that check the
/// names the page reads.
pub fn examples() -> Vec<Status> {
    let port = "/dev/ttyUSB0".to_owned();
    vec![
        Status::Connected {
            port: port.clone(),
            baud: 115_200,
        },
        Status::Reconnected {
            port: port.clone(),
            baud: 115_200,
        },
        Status::Disconnected {
            port: port.clone(),
            reason: Reason::PermissionDenied,
            message: "m".into(),
        },
        Status::NotAGlove {
            port,
            seconds: 5.0,
            bytes: 12,
        },
        Status::Stats(DecoderStats {
            frames: 3,
            ..DecoderStats::default()
        }),
        Status::WriteFailed {
            bytes: 3,
            message: "the glove is not connected".into(),
        },
        Status::Overrun { lost_messages: 2 },
        Status::Error {
            message: "text".into(),
        },
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::{Value, json};

    fn json_of(status: &Status) -> Value {
        serde_json::from_str(&status.to_json()).unwrap()
    }

    /// The JSON the page reads (and the bridge's module documentation shows), kind by kind.
    #[test]
    fn messages_have_the_documented_shape() {
        let expected = [
            json!({"status": "connected", "port": "/dev/ttyUSB0", "baud": 115200}),
            json!({"status": "reconnected", "port": "/dev/ttyUSB0", "baud": 115200}),
            json!({"status": "disconnected", "port": "/dev/ttyUSB0", "reason": "permission_denied", "message": "m"}),
            json!({"status": "not_a_glove", "port": "/dev/ttyUSB0", "seconds": 5.0, "bytes": 12}),
            json!({"status": "stats", "frames": 3, "malformed": 0, "dropped": 0, "discarded_bytes": 0,
                   "acks": 0, "out_of_range": 0, "bytes": 0}),
            json!({"status": "write_failed", "bytes": 3, "message": "the glove is not connected"}),
            json!({"status": "overrun", "lost_messages": 2}),
            json!({"status": "error", "message": "text"}),
        ];
        let examples = examples();
        assert_eq!(examples.len(), expected.len());
        for (status, want) in examples.iter().zip(expected) {
            assert_eq!(json_of(status), want);
            assert_eq!(json_of(status)["status"], status.kind());
        }
    }

    #[test]
    fn every_reason_has_its_documented_name() {
        let names: Vec<Value> = [
            Reason::Missing,
            Reason::Busy,
            Reason::PermissionDenied,
            Reason::Unplugged,
            Reason::Error,
        ]
        .iter()
        .map(|r| serde_json::to_value(r).unwrap())
        .collect();
        assert_eq!(
            names,
            ["missing", "busy", "permission_denied", "unplugged", "error"]
        );
    }

    #[test]
    fn messages_read_back() {
        for s in examples() {
            assert_eq!(serde_json::from_str::<Status>(&s.to_json()).unwrap(), s);
        }
    }
}
