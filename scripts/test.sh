#!/usr/bin/env bash
# Runs every test of BioGlove, installing what it needs on a fresh Debian machine first:
# Debian packages (PostgreSQL, Chromium + ChromeDriver, socat), the wasm32 target and
# wasm-bindgen's test runner, a throwaway
# PostgreSQL server on loopback; then checks formatting and lints (clippy, warnings are errors) and
# runs the whole workspace's tests. CI runs exactly this script (.ci/run).
set -euo pipefail
cd "$(dirname "$0")/.."

# Build artefacts live outside the clone so repeated runs (and fresh clones) reuse them; an empty
# directory simply means a cold build.
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-${HOME:-/tmp}/.cache/bioglove/target}"
mkdir -p "$CARGO_TARGET_DIR"

# --- system packages -------------------------------------------------------------------------
need=()
command -v chromium >/dev/null 2>&1 || need+=(chromium)
command -v chromedriver >/dev/null 2>&1 || need+=(chromium-driver)
command -v socat >/dev/null 2>&1 || need+=(socat)
ls /usr/lib/postgresql/*/bin/initdb >/dev/null 2>&1 || need+=(postgresql)
if [ ${#need[@]} -gt 0 ]; then
    echo "== installing ${need[*]}"
    SUDO=""; [ "$(id -u)" = 0 ] || SUDO="sudo"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need[@]}" >/dev/null
fi
export APT_UPDATED=1

# --- Rust target for the browser build ----------------------------------------------------------
# Before any cargo command: the server's build.rs compiles crates/glove-wasm for it.
# rust-toolchain.toml cannot do this where toolchain auto-install is switched off.
rustup target add wasm32-unknown-unknown

# --- wasm-bindgen's test runner (headless Chromium for crates/glove-wasm's browser tests) -------
# Its version must be the wasm-bindgen of crates/glove-wasm; installed once into a cache folder
# (about 5 minutes), outside the clone. Installed without --locked: its lockfile names a crate
# version the registry lacks.
WASM_BINDGEN_VERSION=0.2.130
TOOLS="${BIOGLOVE_TOOLS:-${HOME:-/tmp}/.cache/bioglove/tools}"
if [ "$("$TOOLS/bin/wasm-bindgen-test-runner" --version 2>/dev/null)" != "wasm-bindgen-test-runner $WASM_BINDGEN_VERSION" ]; then
    echo "== installing wasm-bindgen-cli $WASM_BINDGEN_VERSION into $TOOLS"
    cargo install wasm-bindgen-cli --version "$WASM_BINDGEN_VERSION" --root "$TOOLS"
fi

# --- PostgreSQL on loopback ---------------------------------------------------------------------
eval "$(scripts/pg-up.sh)"
echo "== PostgreSQL for tests: $BIOGLOVE_TEST_PG_URL"

# --- guardrails: formatting and lints ----------------------------------------------------------
rustup component add rustfmt clippy >/dev/null 2>&1 || true
echo "== cargo fmt --check"
cargo fmt --all --check
echo "== cargo clippy (workspace, all targets, warnings are errors)"
cargo clippy --locked --workspace --all-targets -- -D warnings

# --- build and test -----------------------------------------------------------------------------
echo "== sensing core for wasm32-unknown-unknown"
cargo build --locked -p bioglove-core --target wasm32-unknown-unknown

echo "== tests (workspace)"
cargo test --locked --workspace

echo "== glove-wasm bindings in headless Chromium (wasm-bindgen-test)"
CARGO_TARGET_WASM32_UNKNOWN_UNKNOWN_RUNNER="$TOOLS/bin/wasm-bindgen-test-runner" \
CHROMEDRIVER="$(command -v chromedriver)" \
    cargo test --locked -p glove-wasm --target wasm32-unknown-unknown
