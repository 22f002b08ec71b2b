#!/usr/bin/env bash
# Runs every test: the formatting and lint gates, Rust unit and integration tests
# (simulator, learner, storage, CLI, server on loopback; the storage tests and the server
# tests that store runs once on SQLite and once on PostgreSQL, which
# scripts/test-postgres.sh starts), schemathesis over the OpenAPI
# document against the real server, then the wasm build, the wasm32 golden-hash test
# under node, and the browser tests in headless Chromium against the real server binary.
#
#   bash scripts/test.sh           everything (what CI runs)
#   bash scripts/test.sh --quick   the gates and the fast Rust tests only: the slow ones
#                                  (kill -9 crash recovery, generated bad input,
#                                  schemathesis, the wasm build, the browser) are skipped
#                                  and say so
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
export PATH="$HOME/.cargo/bin:$PATH"

quick=0
case "${1:-}" in
  "") ;;
  --quick) quick=1 ;;
  *) echo "usage: bash scripts/test.sh [--quick]" >&2; exit 2 ;;
esac

if [ "$quick" = 1 ]; then
  # Read by the slow Rust tests (server/tests/common: `skip_slow`).
  export LANDING_LAB_QUICK=1
else
  bash scripts/setup.sh --test
fi

echo "== PostgreSQL for the storage tests =="
LANDING_LAB_TEST_POSTGRES="$(bash scripts/test-postgres.sh)"
case "$LANDING_LAB_TEST_POSTGRES" in
  postgres://*) ;;
  *) echo "scripts/test-postgres.sh printed no URL alone: [$LANDING_LAB_TEST_POSTGRES]" >&2; exit 1 ;;
esac
export LANDING_LAB_TEST_POSTGRES

echo "== gates: cargo fmt --check, cargo clippy -D warnings =="
rustup component list --installed 2>/dev/null | grep -q '^rustfmt' || rustup component add rustfmt clippy
rustup component list --installed 2>/dev/null | grep -q '^clippy' || rustup component add clippy
cargo fmt --all --check
cargo clippy --workspace --all-targets --quiet -- -D warnings

echo "== cargo test (sim, learn, db, server) =="
cargo test --workspace --no-fail-fast

echo "== the server tests that store runs, again on PostgreSQL =="
LANDING_LAB_TEST_ENGINE=postgres cargo test --workspace \
  --test api --test advice --test studies --test crash --test fuzz --test hostile

if [ "$quick" = 1 ]; then
  echo "quick: skipped schemathesis, the wasm build, the wasm golden-hash test and the browser tests"
  exit 0
fi

echo "== schemathesis over /api/openapi.json (every check, every operation) =="
bash scripts/test-openapi.sh

echo "== wasm build =="
bash scripts/build-wasm.sh

echo "== node tests (wasm golden hash, browser) =="
LANDING_LAB_BIN="$ROOT/target/debug/landing-lab" npm test
