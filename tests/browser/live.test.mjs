// End-to-end test of the live view (web/live.html): starts the real server binary
// (fresh database), opens the page in headless Chromium (software WebGL2), and checks that the scene draws, the baseline
// lands or fails an episode with an outcome, and the keyboard pilot's keys reach the
// simulator. Prints the frame rate and the in-browser step rate; screenshots go to
// tests/browser/screenshots/ (1366x768) for a person to look at.
//
// Needs: web/pkg (scripts/build-wasm.sh) and the server binary (cargo build -p
// landing-lab, or LANDING_LAB_BIN=/path/to/landing-lab).

import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { existsSync, rmSync, statSync } from 'node:fs';
import { launchBrowser, root, screenshotDir, startServer, VIEWPORT } from './helpers.mjs';

const SPEED = 4;
const OUTCOMES = ['landed', 'off_center', 'lost', 'hit_edge', 'missed', 'timeout'];

let server;
let browser;
let page;
let baseUrl;
const pageErrors = [];

async function shot(name) {
  const path = `${screenshotDir}/${name}.png`;
  await page.screenshot({ path });
  return path;
}

/**
 * Distinct colours, colours covering at least 0.05 % of the pixels each, and the most
 * common colour's share of the canvas's pixels.
 */
async function canvasColourStats() {
  const png = await page.locator('#view').screenshot();
  return page.evaluate(async (b64) => {
    const img = new Image();
    img.src = `data:image/png;base64,${b64}`;
    await img.decode();
    const c = document.createElement('canvas');
    c.width = img.width;
    c.height = img.height;
    const g = c.getContext('2d');
    g.drawImage(img, 0, 0);
    const data = g.getImageData(0, 0, c.width, c.height).data;
    const counts = new Map();
    for (let i = 0; i < data.length; i += 4) {
      const key = (data[i] << 16) | (data[i + 1] << 8) | data[i + 2];
      counts.set(key, (counts.get(key) ?? 0) + 1);
    }
    const nPixels = data.length / 4;
    let top = 0;
    let significant = 0;
    for (const n of counts.values()) {
      top = Math.max(top, n);
      if (n >= nPixels * 0.0005) significant += 1;
    }
    return { distinct: counts.size, significant, topShare: top / nPixels, width: c.width, height: c.height };
  }, png.toString('base64'));
}

const hud = () => page.evaluate(() => window.landingLab.hud());

before(async () => {
  assert.ok(existsSync(`${root}web/pkg/sim_wasm_bg.wasm`), 'web/pkg is missing: run scripts/build-wasm.sh first');
  server = startServer();
  baseUrl = await server.url;
  browser = await launchBrowser();
  const context = await browser.newContext({ viewport: VIEWPORT });
  page = await context.newPage();
  page.on('pageerror', (error) => pageErrors.push(String(error)));
  page.on('console', (msg) => {
    if (msg.type() === 'error') pageErrors.push(`console: ${msg.text()}`);
  });
});

after(async () => {
  await browser?.close();
  server?.child.kill('SIGTERM');
  if (server) rmSync(server.dbDir, { recursive: true, force: true });
});

test('the server serves the wasm with its MIME type, gzipped to browsers that accept it', async () => {
  const response = await fetch(`${baseUrl}/pkg/sim_wasm_bg.wasm`, { headers: { 'accept-encoding': 'gzip' } });
  assert.equal(response.status, 200);
  // instantiateStreaming needs it; without it the page falls back to a slower path.
  assert.equal(response.headers.get('content-type'), 'application/wasm');
  assert.equal(response.headers.get('content-encoding'), 'gzip');
  const wire = Number(response.headers.get('content-length'));
  const body = new Uint8Array(await response.arrayBuffer()); // fetch inflates it
  const raw = statSync(`${root}web/pkg/sim_wasm_bg.wasm`).size;
  assert.equal(body.length, raw);
  assert.deepEqual([...body.subarray(0, 4)], [0x00, 0x61, 0x73, 0x6d]);
  console.log(`# wasm bundle: ${raw} bytes, ${wire} bytes gzipped on the wire`);
});

test('the page loads and draws a varied scene', async () => {
  await page.goto(`${baseUrl}/live.html?scenario=a&seed=7`);
  await page.waitForFunction(() => window.landingLab?.ready && window.landingLab.frames > 3, null, { timeout: 30_000 });
  await shot('01-start');
  assert.deepEqual(pageErrors, []);
  const stats = await canvasColourStats();
  console.log(
    `canvas ${stats.width}x${stats.height}: ${stats.distinct} distinct colours, ${stats.significant} covering >= 0.05 %, ` +
      `top colour ${(stats.topShare * 100).toFixed(1)} %`,
  );
  assert.ok(stats.width > 800 && stats.height > 600, `canvas too small: ${stats.width}x${stats.height}`);
  // Sky, ground, grid, UGV, pad, safe zone, UAV, frustum, shading: a blank or
  // half-drawn canvas has a handful of colours at most.
  assert.ok(stats.distinct >= 30, `only ${stats.distinct} distinct colours: the canvas looks blank`);
  assert.ok(stats.significant >= 6, `only ${stats.significant} colours cover >= 0.05 % of the canvas`);
  assert.ok(stats.topShare < 0.95, `one colour covers ${(stats.topShare * 100).toFixed(1)} % of the canvas`);
});

test('frame rate over 3 s', async () => {
  const { frames, seconds } = await page.evaluate(
    () =>
      new Promise((resolve) => {
        let frames = 0;
        const t0 = performance.now();
        const tick = (t) => {
          frames += 1;
          if (t - t0 < 3000) requestAnimationFrame(tick);
          else resolve({ frames, seconds: (t - t0) / 1000 });
        };
        requestAnimationFrame(tick);
      }),
  );
  const fps = frames / seconds;
  console.log(`live frame rate: ${fps.toFixed(1)} fps (${frames} frames in ${seconds.toFixed(2)} s, headless software WebGL)`);
  assert.ok(fps > 2, `frame rate ${fps.toFixed(1)} fps is too low to be usable`);
});

test('the baseline pilot ends an episode with an outcome', async () => {
  // A fresh load, so this test sees the episode from its start.
  await page.goto(`${baseUrl}/live.html?speed=${SPEED}&scenario=a&seed=7`);
  await page.waitForFunction(() => window.landingLab?.ready, null, { timeout: 30_000 });
  const start = await hud();
  assert.equal(start.pilot, 'baseline');
  assert.equal(start.seed, 7);
  await page.waitForFunction(() => window.landingLab.hud().t_s > 2, null, { timeout: 30_000 });
  await shot('02-flying');
  await page.waitForFunction(() => window.landingLab.episodesFinished >= 1, null, { timeout: 120_000, polling: 'raf' });
  // Pause at once: the outcome stays on screen, and the auto-reset waits for us.
  await page.keyboard.press('Space');
  const end = await page.evaluate(() => window.landingLab.lastEpisode);
  const outcome = await page.evaluate(() => window.landingLab.lastOutcome);
  assert.ok(OUTCOMES.includes(outcome), `unexpected outcome ${outcome}`);
  assert.equal(end.outcome, outcome);
  assert.equal(end.seed, 7);
  assert.equal(end.success, outcome === 'landed');
  console.log(`episode 1 (seed 7, scenario A, baseline): ${outcome} at t = ${end.t_s.toFixed(2)} s, return ${end.return.toFixed(2)}`);
  const now = await hud();
  if (now.seed === 7) {
    assert.equal((await page.locator('#outcome').textContent()).trim(), outcome.replaceAll('_', ' '));
    await shot('03-outcome');
    await page.waitForTimeout(2500);
    assert.equal((await hud()).seed, 7, 'auto-reset ran while paused');
  }
  await page.keyboard.press('Space');
  // It starts the next episode (seed + 1) by itself within 2 s of resuming.
  await page.waitForFunction(() => window.landingLab.hud().seed === 8 && !window.landingLab.hud().done, null, {
    timeout: 10_000,
  });
  assert.deepEqual(pageErrors, []);
});

test('the keyboard pilot flies the commanded velocity', async () => {
  await page.selectOption('#pilot', 'keyboard');
  await page.locator('#view').click();
  await page.keyboard.down('ArrowUp');
  await page.waitForFunction(() => window.landingLab.hud().commanded_velocity_mps[0] > 0.5, null, { timeout: 10_000 });
  const forward = await hud();
  assert.equal(forward.pilot, 'keyboard');
  const cmdText = (await page.locator('#hud-cmd').textContent()).trim();
  assert.match(cmdText, /^1\.0 /, `HUD shows command "${cmdText}"`);
  await shot('04-keyboard');
  await page.keyboard.up('ArrowUp');
  await page.keyboard.down('KeyR');
  await page.waitForFunction(
    () => {
      const v = window.landingLab.hud().commanded_velocity_mps;
      return v[2] > 0.2 && Math.abs(v[0]) < 1e-6;
    },
    null,
    { timeout: 10_000 },
  );
  await page.keyboard.up('KeyR');

  await page.keyboard.press('Space');
  assert.equal(await page.evaluate(() => window.landingLab.paused), true);
  await page.keyboard.press('Space');
  assert.equal(await page.evaluate(() => window.landingLab.paused), false);

  const log = await page.evaluate(() => window.landingLab.episodeLog());
  assert.equal(log.seed, (await hud()).seed);
  assert.ok(log.actions.length > 0);
  assert.deepEqual(pageErrors, []);
});

test('in-browser simulation speed', async () => {
  const nSteps = 4000;
  const stepsPerSecond = await page.evaluate((n) => window.landingLab.bench(n), nSteps);
  console.log(`in-browser sim: ${stepsPerSecond.toFixed(0)} control steps/s (baseline, default config, ${nSteps} steps)`);
  assert.ok(stepsPerSecond > 20, `only ${stepsPerSecond} steps/s`);
});

test('a u64 seed beyond 2^53 from the link flies exactly that episode', async () => {
  const seed = '18446744073709551557'; // as a double it would be 2^64, outside u64
  await page.goto(`${baseUrl}/live.html?scenario=a&seed=${seed}`);
  await page.waitForFunction(() => window.landingLab?.ready && window.landingLab.frames > 3, null, { timeout: 30_000 });
  assert.equal(await page.inputValue('#seed'), seed);
  // The simulator's own account of its seed (JSON text, read digit for digit).
  assert.equal(await page.evaluate(() => window.landingLab.hud().seed), seed);
  assert.equal(await page.evaluate(() => window.landingLab.episodeLog().seed), seed);
  assert.match(await page.locator('#status-line').textContent(), new RegExp(`^seed ${seed} `));
  assert.deepEqual(pageErrors, []);
});
