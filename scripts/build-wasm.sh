#!/usr/bin/env bash
# Builds sim-wasm for wasm32 and writes the browser package to web/pkg/:
#   cargo (profile wasm-release, target dir target/wasm) -> wasm-bindgen's web target
#   (tools/wasm-bindgen) -> wasm-opt -Oz (when binaryen is there). Idempotent: a second run with nothing
#   changed takes about a second. Paths 1 and 2: shared/design/wasm-toolchain.md.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

CRATE="sim-wasm"
ARTIFACT="sim_wasm"
OUT_DIR="web/pkg"
TARGET="wasm32-unknown-unknown"
export PATH="$HOME/.cargo/bin:$PATH"

log() { printf '[build-wasm] %s\n' "$*" >&2; }

# --- 1. Compile -------------------------------------------------------------
# Path 1: rustup's wasm32 std. Path 2 (fallback): Debian's rustc-web with std built
# from source (build-std), in its own target dir so two compilers never share artifacts.
wasm_file=""
if command -v rustup >/dev/null && { rustup target list --installed 2>/dev/null | grep -qx "$TARGET" \
    || timeout 120 rustup target add "$TARGET"; }; then
  log "compiling $CRATE with rustup's $TARGET std"
  CARGO_TARGET_DIR="$ROOT/target/wasm" cargo build -p "$CRATE" --target "$TARGET" --profile wasm-release
  wasm_file="target/wasm/$TARGET/wasm-release/$ARTIFACT.wasm"
else
  log "rustup target add failed; falling back to Debian's rustc-web + build-std"
  if [ ! -x /usr/bin/cargo ] || ! /usr/bin/rustc --print target-list 2>/dev/null | grep -qx "$TARGET" \
      || [ ! -e /usr/bin/rust-lld ]; then
    apt-get update && apt-get install -y rustc-web cargo-web rust-web-src lld-22
  fi
  CARGO_TARGET_DIR="$ROOT/target/wasm-std" RUSTC_BOOTSTRAP=1 /usr/bin/cargo build -p "$CRATE" \
    --target "$TARGET" --profile wasm-release -Zbuild-std=std,panic_abort
  wasm_file="target/wasm-std/$TARGET/wasm-release/$ARTIFACT.wasm"
fi
raw_bytes=$(stat -c %s "$wasm_file")

# --- 2. Bindings ------------------------------------------------------------
# tools/wasm-bindgen: the wasm-bindgen library at the crate's pinned version, built in the
# workspace's dev profile (target/debug, shared with run.sh and the tests) in well under a
# minute, where `cargo install wasm-bindgen-cli` compiled a test runner and a TLS stack too.
cargo build --quiet --bin landing-bindgen
BINDGEN="$ROOT/target/debug/landing-bindgen"

# Skip bindgen + opt when the package was made from this very wasm.
stamp="$OUT_DIR/.built-from"
fingerprint="$(sha256sum "$wasm_file" | cut -d' ' -f1)"
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$fingerprint" ] && [ -f "$OUT_DIR/${ARTIFACT}_bg.wasm" ] && [ -f "$OUT_DIR/${ARTIFACT}.js" ] \
    && [ -f "$OUT_DIR/${ARTIFACT}_bg.wasm.gz" ]; then
  log "web/pkg is up to date"
else
  # Built aside and moved into place at the end, so a server already serving web/ never
  # hands out half a package (run.sh starts the server before this build).
  next="$OUT_DIR.next"
  rm -rf "$next"
  mkdir -p "$next"
  "$BINDGEN" "$wasm_file" "$next"
  log "after wasm-bindgen: $(stat -c %s "$next/${ARTIFACT}_bg.wasm") bytes"

  # --- 3. Shrink --------------------------------------------------------------
  # wasm-bindgen's output uses reference types (externref tables); binaryen before
  # version 116 rewrites them into something browsers and node reject (Debian 12
  # ships 108), so an older wasm-opt is skipped rather than trusted.
  if ! command -v wasm-opt >/dev/null; then
    log "wasm-opt missing; trying apt-get install binaryen"
    { apt-get update && apt-get install -y binaryen; } >/dev/null 2>&1 || log "could not install binaryen"
  fi
  opt_version="$(wasm-opt --version 2>/dev/null | grep -oE '[0-9]+' | head -1 || true)"
  if [ -n "$opt_version" ] && [ "$opt_version" -ge 116 ]; then
    wasm-opt -Oz --enable-bulk-memory --enable-nontrapping-float-to-int --enable-sign-ext \
      --enable-mutable-globals --enable-reference-types --enable-multivalue \
      "$next/${ARTIFACT}_bg.wasm" -o "$next/${ARTIFACT}_bg.wasm.opt"
    mv "$next/${ARTIFACT}_bg.wasm.opt" "$next/${ARTIFACT}_bg.wasm"
    log "after wasm-opt -Oz: $(stat -c %s "$next/${ARTIFACT}_bg.wasm") bytes"
  else
    log "skipping wasm-opt: need binaryen >= 116, found '${opt_version:-none}'"
  fi
  # The server sends this to browsers that accept gzip (ServeDir::precompressed_gzip).
  gzip -9 -k -f "$next/${ARTIFACT}_bg.wasm"
  log "gzip -9 for the wire: $(stat -c %s "$next/${ARTIFACT}_bg.wasm.gz") bytes"
  echo "$fingerprint" > "$next/.built-from"
  rm -rf "$OUT_DIR.old"
  if [ -d "$OUT_DIR" ]; then mv "$OUT_DIR" "$OUT_DIR.old"; fi
  mv "$next" "$OUT_DIR"
  rm -rf "$OUT_DIR.old"
fi

final_bytes=$(stat -c %s "$OUT_DIR/${ARTIFACT}_bg.wasm")
echo "wasm size: raw ${raw_bytes} bytes ($wasm_file), shipped ${final_bytes} bytes ($OUT_DIR/${ARTIFACT}_bg.wasm), $(stat -c %s "$OUT_DIR/${ARTIFACT}_bg.wasm.gz") bytes gzipped"
