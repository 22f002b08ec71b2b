#!/usr/bin/env bash
# Runs every test: the formatting and lint gates (clippy lints the tests' own build), Rust
# unit and integration tests under cargo-nextest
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
# The Rust tests' runner: on this kind of machine already, built from crates.io where not.
if ! cargo nextest --version >/dev/null 2>&1; then
  echo "== installing cargo-nextest (cargo install --locked, a few minutes, once) =="
  cargo install cargo-nextest --locked
fi

if [ "$quick" = 0 ]; then
  # schemathesis's virtual environment is installed while the tests compile (pip waits on
  # the registry and the disk); its step below waits for it.
  mkdir -p target
  bash scripts/test-openapi.sh --install >target/schemathesis-install.log 2>&1 &
  openapi_install=$!
fi

echo "== PostgreSQL for the storage tests =="
LANDING_LAB_TEST_POSTGRES="$(bash scripts/test-postgres.sh)"
case "$LANDING_LAB_TEST_POSTGRES" in
  postgres://*) ;;
  *) echo "scripts/test-postgres.sh printed no URL alone: [$LANDING_LAB_TEST_POSTGRES]" >&2; exit 1 ;;
esac
export LANDING_LAB_TEST_POSTGRES

echo "== gates: cargo fmt --check; clippy -D warnings on every target, as the tests compile =="
rustup component list --installed 2>/dev/null | grep -q '^rustfmt' || rustup component add rustfmt clippy
rustup component list --installed 2>/dev/null | grep -q '^clippy' || rustup component add clippy
cargo fmt --all --check
# clippy-driver compiles the workspace's own crates for the tests and lints them on the way,
# every target that `cargo clippy --all-targets` checks (libraries, binaries, tests,
# examples): what `cargo clippy` does, which sets these two variables for `cargo check`.
# A check build would type-check every dependency once more (check-mode metadata, which
# the dependencies built by scripts/run.sh cannot stand in for); this build reuses them.
# A lint fails the build below, and with it this script. Only the test builds take these
# (the wasm build below must not: a changed wrapper rebuilds a crate).
linted=(env RUSTC_WORKSPACE_WRAPPER="$(rustup which clippy-driver)"
  CLIPPY_ARGS="-D__CLIPPY_HACKERY__warnings__CLIPPY_HACKERY__")

# One process per test, every test binary in one pool (.config/nextest.toml); the workspace
# has no doc tests, which nextest does not run.
threads=$(( $(nproc) * 2 ))
echo "== cargo nextest (sim, vision, learn, db, study, server), $threads at a time =="
"${linted[@]}" cargo nextest run --workspace --test-threads "$threads"

echo "== the server tests that store runs, again on PostgreSQL =="
LANDING_LAB_TEST_ENGINE=postgres "${linted[@]}" cargo nextest run --workspace --test-threads "$threads" \
  --test api --test advice --test studies --test crash --test fuzz --test hostile

if [ "$quick" = 1 ]; then
  echo "quick: skipped schemathesis, the wasm build, the wasm golden-hash test and the browser tests"
  exit 0
fi

echo "== schemathesis over /api/openapi.json (every check, every operation) =="
wait "$openapi_install" || { cat target/schemathesis-install.log >&2; exit 1; }
bash scripts/test-openapi.sh

echo "== wasm build =="
bash scripts/build-wasm.sh

echo "== node tests (wasm golden hash, browser) =="
LANDING_LAB_BIN="$ROOT/target/debug/landing-lab" npm test
