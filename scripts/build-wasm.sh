#!/usr/bin/env bash
# Builds sim-wasm for wasm32 and writes the browser package to web/pkg/:
#   cargo (profile wasm-release, target dir target/wasm) -> wasm-bindgen --target web
#   -> wasm-opt -Oz (when binaryen is there). Idempotent: a second run with nothing
#   changed takes about a second. Paths 1 and 2: shared/design/wasm-toolchain.md.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

WASM_BINDGEN_VERSION="0.2.130"   # must equal the wasm-bindgen crate pinned in Cargo.toml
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
if [ "$(wasm-bindgen --version 2>/dev/null || true)" != "wasm-bindgen $WASM_BINDGEN_VERSION" ]; then
  # Without --locked: its lock file names a webpki-roots version the registry lacks.
  log "installing wasm-bindgen-cli $WASM_BINDGEN_VERSION (a few minutes, once)"
  cargo install wasm-bindgen-cli --version "=$WASM_BINDGEN_VERSION"
fi

# Skip bindgen + opt when the package is newer than the compiled wasm.
stamp="$OUT_DIR/.built-from"
fingerprint="$(sha256sum "$wasm_file" | cut -d' ' -f1)"
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$fingerprint" ] && [ -f "$OUT_DIR/${ARTIFACT}_bg.wasm" ] && [ -f "$OUT_DIR/${ARTIFACT}.js" ] \
    && [ -f "$OUT_DIR/${ARTIFACT}_bg.wasm.gz" ]; then
  log "web/pkg is up to date"
else
  mkdir -p "$OUT_DIR"
  wasm-bindgen --target web --out-dir "$OUT_DIR" "$wasm_file"
  log "after wasm-bindgen: $(stat -c %s "$OUT_DIR/${ARTIFACT}_bg.wasm") bytes"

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
      "$OUT_DIR/${ARTIFACT}_bg.wasm" -o "$OUT_DIR/${ARTIFACT}_bg.wasm.opt"
    mv "$OUT_DIR/${ARTIFACT}_bg.wasm.opt" "$OUT_DIR/${ARTIFACT}_bg.wasm"
    log "after wasm-opt -Oz: $(stat -c %s "$OUT_DIR/${ARTIFACT}_bg.wasm") bytes"
  else
    log "skipping wasm-opt: need binaryen >= 116, found '${opt_version:-none}'"
  fi
  # The server sends this to browsers that accept gzip (ServeDir::precompressed_gzip).
  gzip -9 -k -f "$OUT_DIR/${ARTIFACT}_bg.wasm"
  log "gzip -9 for the wire: $(stat -c %s "$OUT_DIR/${ARTIFACT}_bg.wasm.gz") bytes"
  echo "$fingerprint" > "$stamp"
fi

final_bytes=$(stat -c %s "$OUT_DIR/${ARTIFACT}_bg.wasm")
echo "wasm size: raw ${raw_bytes} bytes ($wasm_file), shipped ${final_bytes} bytes ($OUT_DIR/${ARTIFACT}_bg.wasm), $(stat -c %s "$OUT_DIR/${ARTIFACT}_bg.wasm.gz") bytes gzipped"
