//! # glove-wasm
//!
//! The evaluation page's WebAssembly module: a thin wasm-bindgen layer over the sensing core
//! (decoder, fusion, wrist angles, maxima, rigidity, raw log), the wire crate (the upload and
//! its rules) and the simulator (the virtual glove), so the page computes exactly what
//! `bioglove replay` computes natively. The core stays free of browser code; the glove sources
//! (Web Bluetooth, Web Serial, the bridge's WebSocket) live in the page's script and hand their
//! bytes to [`Evaluation::push`].
//!
//! The server's build script compiles this crate for `wasm32-unknown-unknown` and generates the
//! JavaScript glue (`/pkg/glove_wasm.js`, `/pkg/glove_wasm_bg.wasm`). Values cross the boundary
//! as JSON text (the wire crate's and the core's serde shapes), bytes as `Uint8Array`.
//!
//! - [`recorder`]: the recording itself, plain Rust, tested on the host;
//! - [`virtual_glove`]: the simulator stepped by the page's clock.

pub mod recorder;
pub mod virtual_glove;

use bioglove_core::protocol::ble;
use recorder::{Recorder, Start};
use wasm_bindgen::prelude::*;

fn js_err(e: impl std::fmt::Display) -> JsError {
    JsError::new(&e.to_string())
}

fn start_of(json: &str) -> Result<Start, JsError> {
    serde_json::from_str(json).map_err(|e| js_err(format!("start: {e}")))
}

/// An evaluation being recorded (see [`Recorder`]).
#[wasm_bindgen]
pub struct Evaluation {
    rec: Recorder,
}

#[wasm_bindgen]
impl Evaluation {
    /// Starts an evaluation: `start_json` holds `patient_id`, `limb`, `sensor_position` and
    /// optionally `targets` (the preferences' shape); `started_unix_ms` is `Date.now()`.
    #[wasm_bindgen(constructor)]
    pub fn new(start_json: &str, started_unix_ms: f64) -> Result<Evaluation, JsError> {
        let rec = Recorder::new(start_of(start_json)?, started_unix_ms as i64).map_err(js_err)?;
        Ok(Evaluation { rec })
    }

    /// Rebuilds an interrupted evaluation from its raw log so far and the buttons pressed
    /// (`presses_json`: `[{"at_sample", "button"}]`, see [`recorder::Press`]).
    pub fn resume(
        start_json: &str,
        started_unix_ms: f64,
        raw_log: &[u8],
        presses_json: &str,
    ) -> Result<Evaluation, JsError> {
        let presses: Vec<recorder::Press> =
            serde_json::from_str(presses_json).map_err(|e| js_err(format!("presses: {e}")))?;
        let (rec, _) = Recorder::resume_with_presses(
            start_of(start_json)?,
            started_unix_ms as i64,
            raw_log,
            &presses,
        )
        .map_err(js_err)?;
        Ok(Evaluation { rec })
    }

    /// Samples taken so far: when a button is pressed, the page keeps it with this count.
    pub fn samples(&self) -> f64 {
        self.rec.samples() as f64
    }

    /// Bytes from the glove, received `t_s` seconds after the start; returns the frames decoded.
    pub fn push(&mut self, bytes: &[u8], t_s: f64) -> u32 {
        self.rec.push(bytes, t_s) as u32
    }

    /// Call on every new connection (the bytes do not continue the previous ones).
    pub fn reset_decoder(&mut self) {
        self.rec.reset_decoder();
    }

    /// Presses a measurement button (`flexion_extension`, `pronation_supination`,
    /// `radial_ulnar`, `rigidity`); returns the new mode, `live` or `maximum`.
    pub fn toggle(&mut self, pair: &str) -> Result<String, JsError> {
        let pair = recorder::parse_pair(pair).map_err(js_err)?;
        let mode = self.rec.toggle(pair);
        Ok(serde_json::to_value(mode)
            .ok()
            .and_then(|v| v.as_str().map(str::to_owned))
            .unwrap_or_default())
    }

    /// Starts the magnetometer calibration; then call [`Evaluation::calibration_step`].
    pub fn start_calibration(&mut self) {
        self.rec.start_calibration();
    }

    /// Stops the calibration.
    pub fn cancel_calibration(&mut self, t_s: f64) {
        self.rec.cancel_calibration(t_s);
    }

    /// The calibration's next step at `t_s`, JSON ([`recorder::CalibrationStep`]): `send` a
    /// byte to the glove now, `wait` until `until_s`, `finished` or `failed` (with `message`);
    /// `null` when none was started.
    pub fn calibration_step(&mut self, t_s: f64) -> String {
        serde_json::to_string(&self.rec.calibration_step(t_s)).unwrap_or_default()
    }

    /// Starts the guided mounting calibration ("Calibrate mounting") at `t_s` (the clock of
    /// [`Evaluation::push`]): its steps, progress and outcome are the view's `mounting`
    /// ([`recorder::MountingView`]). Fails before the first sample.
    pub fn start_mounting_calibration(&mut self, t_s: f64) -> Result<(), JsError> {
        self.rec.start_mounting_calibration(t_s).map_err(js_err)
    }

    /// Stops the guided mounting calibration; nothing changes.
    pub fn cancel_mounting_calibration(&mut self) {
        self.rec.cancel_mounting_calibration();
    }

    /// Takes the current pose as neutral.
    pub fn set_neutral(&mut self) -> Result<(), JsError> {
        self.rec.set_neutral().map_err(js_err)
    }

    /// New targets, as `GET /api/v1/preferences`'s `targets`.
    pub fn set_targets(&mut self, targets_json: &str) -> Result<(), JsError> {
        let t = serde_json::from_str(targets_json).map_err(js_err)?;
        self.rec.set_targets(t).map_err(js_err)
    }

    /// What the page shows, as JSON ([`recorder::View`]).
    pub fn view(&self) -> String {
        serde_json::to_string(&self.rec.view()).unwrap_or_default()
    }

    /// Bytes of raw log written so far.
    pub fn raw_log_len(&self) -> usize {
        self.rec.raw_log().len()
    }

    /// The raw log from byte `offset` on (the part not yet kept in the outbox).
    pub fn raw_log_since(&self, offset: usize) -> Vec<u8> {
        self.rec
            .raw_log()
            .get(offset..)
            .unwrap_or_default()
            .to_vec()
    }

    /// The upload as it stands, JSON (`EvaluationUpload`), for the finish dialog.
    pub fn draft(&self, uuid: &str) -> String {
        serde_json::to_string(&self.rec.draft(uuid)).unwrap_or_default()
    }
}

/// The errors the server would give an upload, as JSON `[{"field","message"}]` (empty: valid).
#[wasm_bindgen]
pub fn upload_errors(upload_json: &str) -> String {
    serde_json::to_string(&recorder::upload_errors(upload_json)).unwrap_or_default()
}

/// What is wrong with a patient ID, or an empty string.
#[wasm_bindgen]
pub fn patient_id_problem(patient_id: &str) -> String {
    recorder::patient_id_errors(patient_id)
        .into_iter()
        .next()
        .map(|e| e.message)
        .unwrap_or_default()
}

/// The glove's BLE identifiers and timing, JSON: `service`, `tx`, `rx`, `connect_timeout_s`.
#[wasm_bindgen]
pub fn ble_ids() -> String {
    serde_json::json!({
        "service": ble::SERVICE_UUID,
        "tx": ble::TX_CHARACTERISTIC_UUID,
        "rx": ble::RX_CHARACTERISTIC_UUID,
        "connect_timeout_s": ble::CONNECT_TIMEOUT_S,
    })
    .to_string()
}

/// `bioglove-web/VERSION`.
#[wasm_bindgen]
pub fn client_version() -> String {
    recorder::CLIENT_VERSION.to_owned()
}

pub use virtual_glove::VirtualGlove;
