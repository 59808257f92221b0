//! Builds the evaluation page's WebAssembly module (`crates/glove-wasm`) for
//! `wasm32-unknown-unknown` and its JavaScript glue (wasm-bindgen), so that a plain `cargo build`
//! gives a server with the module embedded (`src/web/wasm.rs`). Nothing generated is committed.
//!
//! The nested cargo uses its own target folder (`<target>/wasm`): the outer cargo holds the lock
//! of its own. `BIOGLOVE_SKIP_WASM=1` writes empty placeholders instead (for a quick `cargo check`
//! or an editor); the page then says the module is missing.

use std::env;
use std::path::{Path, PathBuf};
use std::process::Command;

fn main() {
    let manifest = PathBuf::from(env::var_os("CARGO_MANIFEST_DIR").expect("CARGO_MANIFEST_DIR"));
    let out_dir = PathBuf::from(env::var_os("OUT_DIR").expect("OUT_DIR"));
    let pkg = out_dir.join("pkg");
    for path in [
        "crates/glove-wasm/src",
        "crates/glove-wasm/Cargo.toml",
        "crates/bioglove-core/src",
        "crates/bioglove-core/Cargo.toml",
        "crates/bioglove-sim/src",
        "crates/bioglove-sim/Cargo.toml",
        "crates/bioglove-wire/src",
        "crates/bioglove-wire/Cargo.toml",
        "Cargo.lock",
    ] {
        println!("cargo:rerun-if-changed={path}");
    }
    println!("cargo:rerun-if-env-changed=BIOGLOVE_SKIP_WASM");
    println!("cargo:rustc-env=GLOVE_WASM_PKG_DIR={}", pkg.display());
    std::fs::create_dir_all(&pkg).expect("create the pkg folder");

    if env::var_os("BIOGLOVE_SKIP_WASM").is_some_and(|v| v != "0") {
        std::fs::write(pkg.join("glove_wasm.js"), "").expect("write placeholder");
        std::fs::write(pkg.join("glove_wasm_bg.wasm"), "").expect("write placeholder");
        return;
    }

    let target_dir = target_dir(&manifest, &out_dir).join("wasm");
    let cargo = env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let status = Command::new(cargo)
        .current_dir(&manifest)
        .args([
            "build",
            "--locked",
            "-p",
            "glove-wasm",
            "--lib",
            "--target",
            "wasm32-unknown-unknown",
            "--release",
            "--target-dir",
        ])
        .arg(&target_dir)
        // The host's flags are not the browser's; the Web Bluetooth cfg of .cargo/config.toml is
        // passed explicitly because CARGO_ENCODED_RUSTFLAGS overrides the config file.
        .env_remove("RUSTFLAGS")
        .env("CARGO_ENCODED_RUSTFLAGS", "--cfg=web_sys_unstable_apis")
        .env_remove("CARGO_BUILD_TARGET")
        .status()
        .expect("run cargo for the wasm module");
    assert!(
        status.success(),
        "building crates/glove-wasm for wasm32-unknown-unknown failed; if the target is missing: \
         `rustup target add wasm32-unknown-unknown` (scripts/test.sh does it)"
    );

    let wasm = target_dir.join("wasm32-unknown-unknown/release/glove_wasm.wasm");
    wasm_bindgen_cli_support::Bindgen::new()
        .input_path(&wasm)
        .web(true)
        .expect("wasm-bindgen --target web")
        .typescript(false)
        // The library's default is true (the CLI's false): without this, init() has no URL.
        .omit_default_module_path(false)
        .generate(&pkg)
        .expect("wasm-bindgen: generate the glue");
}

/// The outer build's target folder: `CARGO_TARGET_DIR`, else the one `OUT_DIR` sits in
/// (`<target>/[<triple>/]<profile>/build/<pkg>-<hash>/out`).
fn target_dir(manifest: &Path, out_dir: &Path) -> PathBuf {
    if let Some(dir) = env::var_os("CARGO_TARGET_DIR") {
        let dir = PathBuf::from(dir);
        return if dir.is_absolute() {
            dir
        } else {
            manifest.join(dir)
        };
    }
    out_dir
        .ancestors()
        .find(|p| p.join("CACHEDIR.TAG").is_file())
        .map(Path::to_path_buf)
        .unwrap_or_else(|| manifest.join("target"))
}
