#!/usr/bin/env bash
# Schemathesis against a real `landing-lab serve` on loopback: every check
# (`--checks all`) on every operation of /api/openapi.json, bounded in examples and time.
# Installs the pinned schemathesis (tests/api/requirements.txt) into a virtual
# environment under target/ when it is missing. Exits non-zero on any failure.
#
#   bash scripts/test-openapi.sh                 the binary in target/debug
#   SCHEMATHESIS_EXAMPLES=100 SCHEMATHESIS_SEED=7 bash scripts/test-openapi.sh
#                                                more cases, another draw
#   bash scripts/test-openapi.sh --install       only install schemathesis (scripts/test.sh
#                                                does it while the tests compile)
set -euo pipefail
install_only=0
case "${1:-}" in
  "") ;;
  --install) install_only=1 ;;
  *) echo "usage: bash scripts/test-openapi.sh [--install]" >&2; exit 2 ;;
esac
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="${LANDING_LAB_BIN:-$ROOT/target/debug/landing-lab}"
VENV="$ROOT/target/schemathesis-venv"
REQ="$ROOT/tests/api/requirements.txt"
log() { printf '[openapi] %s\n' "$*" >&2; }

want="$(sed -n 's/^schemathesis==//p' "$REQ")"
if ! "$VENV/bin/schemathesis" --version 2>/dev/null | grep -qF "$want"; then
  if ! python3 -m venv --help >/dev/null 2>&1; then
    log "installing python3-venv"
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3 python3-venv >/dev/null
  fi
  log "installing schemathesis $want into $VENV"
  rm -rf "$VENV"
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install -q --disable-pip-version-check -r "$REQ"
fi
[ "$install_only" = 1 ] && exit 0
[ -x "$BIN" ] || { log "no server binary at $BIN (cargo build first)"; exit 1; }

work="$(mktemp -d)"
pid=""
cleanup() {
  [ -n "$pid" ] && kill "$pid" 2>/dev/null && wait "$pid" 2>/dev/null
  rm -rf "$work"
}
trap cleanup EXIT
token="$(od -An -N24 -tx1 /dev/urandom | tr -d ' \n')"
(umask 077 && printf '%s\n' "$token" >"$work/token")
# One job at a time: the runs schemathesis creates train while it goes on.
"$BIN" serve --port 0 --db "$work/api.db" --web-dir "$ROOT/web" --token-file "$work/token" \
  --max-jobs 1 >"$work/stdout" 2>"$work/server.log" &
pid=$!
url=""
for _ in $(seq 100); do
  url="$(sed -n 's/^listening on //p' "$work/stdout" | head -n 1)"
  [ -n "$url" ] && break
  sleep 0.1
done
[ -n "$url" ] || { log "the server did not start:"; cat "$work/server.log" >&2; exit 1; }

log "schemathesis $want on $url (examples ${SCHEMATHESIS_EXAMPLES:-50}, seed ${SCHEMATHESIS_SEED:-1})"
status=0
timeout 900 "$VENV/bin/schemathesis" --config-file "$ROOT/tests/api/schemathesis.toml" \
  run "$url/api/openapi.json" --checks all \
  --header "Authorization: Bearer $token" \
  --max-examples "${SCHEMATHESIS_EXAMPLES:-50}" --seed "${SCHEMATHESIS_SEED:-1}" \
  --workers 1 --request-timeout 35 --no-color --suppress-health-check too_slow \
  --generation-database none ${SCHEMATHESIS_ARGS:-} || status=$?
if [ "$status" != 0 ]; then
  log "schemathesis failed ($status); the server's log:"
  tail -n 50 "$work/server.log" >&2
fi
exit "$status"
