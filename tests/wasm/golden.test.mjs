// The golden episode and camera frame hashes computed by the wasm32 build must equal the
// constants that the native tests check: the simulator and its renderer are bit-identical
// across the two platforms.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { existsSync, readFileSync } from 'node:fs';
import { fileURLToPath } from 'node:url';

const root = fileURLToPath(new URL('../../', import.meta.url));
const pkgJs = `${root}web/pkg/sim_wasm.js`;
const pkgWasm = `${root}web/pkg/sim_wasm_bg.wasm`;
const goldenFile = `${root}tests/golden/episode_hash.json`;
const frameGoldenFile = `${root}tests/golden/frame_hash.json`;

test('wasm32 golden episode hash equals the native one', async () => {
  assert.ok(existsSync(pkgWasm), `${pkgWasm} is missing: run scripts/build-wasm.sh first`);
  const golden = JSON.parse(readFileSync(goldenFile, 'utf8'));
  assert.equal(typeof golden.seed, 'number', `${goldenFile} needs a numeric "seed"`);
  assert.match(golden.hash, /^[0-9a-f]+$/, `${goldenFile} needs a hex "hash"`);

  const wasm = await import(pkgJs);
  wasm.initSync({ module: readFileSync(pkgWasm) });
  const hash = wasm.golden_episode_hash(BigInt(golden.seed));
  assert.equal(hash, golden.hash);
});

test('wasm32 golden camera frame hash equals the native one', async () => {
  assert.ok(existsSync(pkgWasm), `${pkgWasm} is missing: run scripts/build-wasm.sh first`);
  const golden = JSON.parse(readFileSync(frameGoldenFile, 'utf8'));
  assert.equal(typeof golden.seed, 'number', `${frameGoldenFile} needs a numeric "seed"`);
  assert.match(golden.hash, /^[0-9a-f]+$/, `${frameGoldenFile} needs a hex "hash"`);

  const wasm = await import(pkgJs);
  wasm.initSync({ module: readFileSync(pkgWasm) });
  assert.equal(wasm.golden_frame_hash(BigInt(golden.seed)), golden.hash);
});

test('wasm32 golden vision episode hash equals the native one', async () => {
  assert.ok(existsSync(pkgWasm), `${pkgWasm} is missing: run scripts/build-wasm.sh first`);
  const visionGoldenFile = `${root}tests/golden/vision_hash.json`;
  const golden = JSON.parse(readFileSync(visionGoldenFile, 'utf8'));
  assert.equal(typeof golden.seed, 'number', `${visionGoldenFile} needs a numeric "seed"`);
  assert.match(golden.hash, /^[0-9a-f]+$/, `${visionGoldenFile} needs a hex "hash"`);

  const wasm = await import(pkgJs);
  wasm.initSync({ module: readFileSync(pkgWasm) });
  assert.equal(wasm.golden_vision_episode_hash(BigInt(golden.seed)), golden.hash);
});
