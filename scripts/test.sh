#!/usr/bin/env bash
# Runs every test of BioGlove, installing what it needs on a fresh Debian machine first:
# Debian packages (PostgreSQL, Chromium + ChromeDriver, socat), the wasm32 target, a throwaway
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
# rust-toolchain.toml cannot do this where toolchain auto-install is switched off.
rustup target add wasm32-unknown-unknown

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
