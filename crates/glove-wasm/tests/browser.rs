//! The bindings in a real browser (headless Chromium through `wasm-bindgen-test-runner`):
//! `cargo test -p glove-wasm --target wasm32-unknown-unknown` (scripts/test.sh sets the runner).
#![cfg(target_arch = "wasm32")]

use glove_wasm::{Evaluation, VirtualGlove, ble_ids, patient_id_problem, upload_errors};
use wasm_bindgen_test::*;

wasm_bindgen_test_configure!(run_in_browser);

const START: &str = r#"{"patient_id":"P-0042","limb":"right","sensor_position":"top"}"#;

#[wasm_bindgen_test]
fn the_virtual_glove_feeds_an_evaluation() {
    let mut glove = VirtualGlove::new("flexion_palm_down", 5, "right", "top").unwrap();
    let mut ev = Evaluation::new(START, 1_765_000_000_000.0).unwrap();
    let mut frames = 0;
    for k in 1..=600 {
        let t = k as f64 * 0.05;
        let bytes = glove.advance(t);
        frames += ev.push(&bytes, t);
    }
    assert!(frames > 1000, "{frames} frames");
    let view: serde_json::Value = serde_json::from_str(&ev.view()).unwrap();
    let flexion = view["maxima"]["flexion_deg"].as_f64().unwrap();
    assert!(flexion > 70.0, "flexion maximum {flexion}");
    let draft = ev.draft("0b6f2d4e-3c1a-4f5e-9a7b-1c2d3e4f5a6b");
    assert_eq!(upload_errors(&draft), "[]");

    // Resumed from its raw log, it has the same maxima.
    let log = ev.raw_log_since(0);
    assert_eq!(log.len(), ev.raw_log_len());
    let back = Evaluation::resume(START, 1_765_000_000_000.0, &log, "[]").unwrap();
    let again: serde_json::Value = serde_json::from_str(&back.view()).unwrap();
    let f2 = again["maxima"]["flexion_deg"].as_f64().unwrap();
    assert!((flexion - f2).abs() < 0.5, "{flexion} vs {f2}");
}

#[wasm_bindgen_test]
fn bad_input_gets_a_clear_error() {
    assert!(
        Evaluation::new(
            r#"{"patient_id":"a/b","limb":"right","sensor_position":"top"}"#,
            0.0
        )
        .is_err()
    );
    assert!(
        Evaluation::new(
            r#"{"patient_id":"P","limb":"middle","sensor_position":"top"}"#,
            0.0
        )
        .is_err()
    );
    assert!(!patient_id_problem(" P").is_empty());
    assert!(VirtualGlove::new("no such scenario", 1, "right", "top").is_err());
    let mut ev = Evaluation::new(START, 0.0).unwrap();
    assert!(ev.toggle("wrist").is_err());
    assert_eq!(ev.toggle("rigidity").unwrap(), "maximum");
    assert!(ev.set_neutral().is_err(), "no orientation yet");
    let ids: serde_json::Value = serde_json::from_str(&ble_ids()).unwrap();
    assert_eq!(ids["service"], "49535343-fe7d-4ae5-8fa9-9fafd205e455");
}
