#!/usr/bin/env bash
# Runs every test: Rust unit and integration tests (simulator, CLI, server on
# loopback), then the wasm build, the wasm32 golden-hash test under node, and
# the browser tests in headless Chromium against the real server binary.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
export PATH="$HOME/.cargo/bin:$PATH"

bash scripts/setup.sh --test

echo "== cargo test (sim, server) =="
cargo test --no-fail-fast

echo "== wasm build =="
bash scripts/build-wasm.sh

echo "== node tests (wasm golden hash, browser) =="
LANDING_LAB_BIN="$ROOT/target/debug/landing-lab" npm test
