#!/usr/bin/env bash
# Runs the platform: builds the wasm front end and the server (release), then
# serves the dashboard on http://127.0.0.1:${PORT:-8080}.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
export PATH="$HOME/.cargo/bin:$PATH"

bash scripts/setup.sh
bash scripts/build-wasm.sh
cargo build --release -p landing-lab
exec "$ROOT/target/release/landing-lab" serve --port "${PORT:-8080}" --web-dir "$ROOT/web" "$@"
