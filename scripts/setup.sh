#!/usr/bin/env bash
# Installs what Landing Lab needs and is missing on a fresh machine of this kind.
#   scripts/setup.sh          what running the platform needs (wasm toolchain, npm packages
#                             with the dashboard's uPlot, copied to web/vendor/)
#   scripts/setup.sh --test   plus what the tests need (Debian chromium)
# Idempotent: each step checks first. The wasm toolchain itself (rustup target,
# wasm-bindgen-cli, binaryen) is handled by scripts/build-wasm.sh.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
export PATH="$HOME/.cargo/bin:$PATH"
log() { printf '[setup] %s\n' "$*" >&2; }

command -v cargo >/dev/null || { log "cargo is required (rustup toolchain)"; exit 1; }

apt_updated=0
apt_install() {
  if [ "$apt_updated" = 0 ]; then apt-get update -qq; apt_updated=1; fi
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "$@" >/dev/null
}

if [ "${1:-}" = "--test" ] && [ ! -x /usr/bin/chromium ]; then
  log "installing Debian's chromium for the browser tests"
  apt_install chromium
fi

# npm packages: uPlot for the dashboard (both modes), playwright-core for the tests.
command -v node >/dev/null || { log "installing nodejs + npm"; apt_install nodejs npm; }
if [ ! -d node_modules/uplot ] || [ ! -d node_modules/playwright-core ] || [ package-lock.json -nt node_modules/.package-lock.json ]; then
  log "npm ci"
  npm ci --no-audit --no-fund --loglevel=error
fi
# The dashboard loads its plotting library from web/vendor/ (gitignored, copied from node_modules).
mkdir -p web/vendor
for f in uPlot.esm.js uPlot.min.css; do
  if ! cmp -s "node_modules/uplot/dist/$f" "web/vendor/$f"; then cp "node_modules/uplot/dist/$f" "web/vendor/$f"; fi
done
cp -f node_modules/uplot/LICENSE web/vendor/uPlot.LICENSE
