#!/usr/bin/env bash
# Runs the platform: builds the server, serves the dashboard on
# http://127.0.0.1:${PORT:-8080}, and builds the browser's wasm package (web/pkg) beside
# it. Extra arguments go to `landing-lab serve`.
#
# The server is built in the dev profile (dependencies and the simulator, learner and
# vision crates optimised; see Cargo.toml), the profile and target directory the tests
# use, so scripts/test.sh afterwards builds no dependency again. On a fresh clone the
# dashboard answers once the server is built; the live view and the replays wait for the
# wasm build, say so, and start by themselves when it lands (log: target/build-wasm.log).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
export PATH="$HOME/.cargo/bin:$PATH"
log() { printf '[run] %s\n' "$*" >&2; }

bash scripts/setup.sh
cargo build --bin landing-lab

mkdir -p target
wasm_log="$ROOT/target/build-wasm.log"
(
  if bash scripts/build-wasm.sh > "$wasm_log" 2>&1; then
    log "live view ready: $(tail -n 1 "$wasm_log")"
  else
    log "the wasm build failed (the dashboard still works; the live view does not): see $wasm_log"
  fi
) &
log "building the live view's wasm package in the background (target/build-wasm.log)"
exec "$ROOT/target/debug/landing-lab" serve --port "${PORT:-8080}" --web-dir "$ROOT/web" "$@"
