//! The virtual glove in the page: the simulator's [`bioglove_sim::VirtualGlove`] stepped by the
//! page's clock, its notifications handed to [`crate::Evaluation::push`] like Bluetooth ones.
//! Demo mode needs no hardware and no stream from the server.

use bioglove_sim::{Notification, Scenario, SimConfig, TruthRow};
use wasm_bindgen::prelude::*;

/// A virtual glove running a library scenario (it holds the last pose after it ends).
#[wasm_bindgen]
pub struct VirtualGlove {
    glove: bioglove_sim::VirtualGlove,
    out: Vec<Notification>,
    truth: Vec<TruthRow>,
}

/// The glove for `scenario` (a [`Scenario::list`] name) on `limb`/`placement`, in plain Rust.
pub fn virtual_glove(
    scenario: &str,
    seed: u64,
    limb: &str,
    placement: &str,
) -> Result<bioglove_sim::VirtualGlove, String> {
    let scenario = Scenario::by_name(scenario).map_err(|e| e.to_string())?;
    let word = |s: &str| serde_json::Value::String(s.to_owned());
    let config = SimConfig {
        seed,
        limb: serde_json::from_value(word(limb)).map_err(|_| format!("unknown limb {limb:?}"))?,
        placement: serde_json::from_value(word(placement))
            .map_err(|_| format!("unknown sensor position {placement:?}"))?,
        continue_after_end: true,
        ..SimConfig::default()
    };
    bioglove_sim::VirtualGlove::new(&scenario, &config).map_err(|e| e.to_string())
}

#[wasm_bindgen]
impl VirtualGlove {
    /// A glove powered on at time 0 about to run `scenario`.
    #[wasm_bindgen(constructor)]
    pub fn new(
        scenario: &str,
        seed: u32,
        limb: &str,
        placement: &str,
    ) -> Result<VirtualGlove, JsError> {
        let glove = virtual_glove(scenario, u64::from(seed), limb, placement)
            .map_err(|e| JsError::new(&e))?;
        Ok(VirtualGlove {
            glove,
            out: Vec::new(),
            truth: Vec::new(),
        })
    }

    /// Runs the glove to `t_s` seconds after power-on; returns the bytes of the notifications
    /// received by then, in order.
    pub fn advance(&mut self, t_s: f64) -> Vec<u8> {
        self.out.clear();
        self.truth.clear();
        if t_s.is_finite() {
            self.glove.advance(t_s, &mut self.out, &mut self.truth);
        }
        self.out
            .iter()
            .flat_map(|n| n.bytes.iter().copied())
            .collect()
    }

    /// The page writes to the glove (e.g. `cal`) at `t_s`.
    pub fn write(&mut self, t_s: f64, bytes: &[u8]) {
        self.glove.write(t_s, bytes);
    }
}

/// The scenarios, JSON `[{"name","description"}]`.
#[wasm_bindgen]
pub fn scenarios() -> String {
    serde_json::to_string(&Scenario::list()).unwrap_or_default()
}
