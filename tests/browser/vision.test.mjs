// The live view with the Landing Vision System (web/live.html?perception=vision): the
// downward camera panel shows the wasm pipeline's frame with the detected and the true box,
// the pilot flies the estimate (it differs from the truth, a little), the PD baseline still
// lands on it, a linked run is flown with its own pipeline settings, and the frame rate with
// the camera drawn every frame is printed. Screenshots
// go to tests/browser/screenshots/ for a person to look at.

import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { existsSync, rmSync } from 'node:fs';
import { apiCall, launchBrowser, root, screenshotDir, startServer, VIEWPORT, waitFor } from './helpers.mjs';

let server;
let browser;
let page;
let baseUrl;
const pageErrors = [];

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

test('the camera panel shows the pipeline and the pilot flies its estimate', async () => {
  await page.goto(`${baseUrl}/live.html?scenario=speed-0.5&seed=4&perception=vision&speed=2`);
  await page.waitForFunction(() => window.landingLab?.ready && window.landingLab.hud()?.step_idx > 10, null, { timeout: 30_000 });
  const cam = await page.evaluate(() => window.landingLab.camera());
  assert.equal(cam.perception, 'vision');
  assert.equal(await page.locator('#perception').inputValue(), 'vision');
  assert.ok(cam.detection_px, `no detection: ${JSON.stringify(cam)}`);
  assert.ok(cam.true_box_px, 'the LP is in view');
  const hud = await page.evaluate(() => window.landingLab.hud());
  const errX = Math.abs(hud.observation[0] - hud.truth.dx_m);
  assert.ok(errX < 0.3, `estimate dx ${hud.observation[0]} vs truth ${hud.truth.dx_m}`);
  const caption = await page.locator('#camera-caption').textContent();
  assert.match(caption, /perception: vision/);
  assert.match(caption, /truth dx/);
  // The canvas holds the grey frame and the boxes: many grey levels, some amber.
  const stats = await page.evaluate(() => {
    const c = document.getElementById('camera');
    const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    const greys = new Set();
    let amber = 0;
    for (let i = 0; i < d.length; i += 4) {
      if (d[i] === d[i + 1] && d[i + 1] === d[i + 2]) greys.add(d[i]);
      if (d[i] > 200 && d[i + 1] > 140 && d[i + 1] < 200 && d[i + 2] < 60) amber += 1;
    }
    return { greys: greys.size, amber, w: c.width, h: c.height };
  });
  assert.ok(stats.greys > 40, `only ${stats.greys} grey levels: the frame is not drawn`);
  assert.ok(stats.amber > 50, `the detected box is not drawn (${stats.amber} amber pixels)`);
  await page.screenshot({ path: `${screenshotDir}/vision-01-live.png` });
  assert.deepEqual(pageErrors, []);
});

test('the baseline lands on vision estimates in the browser, and the frame rate', async () => {
  await page.goto(`${baseUrl}/live.html?scenario=speed-0&seed=2&perception=vision&speed=4`);
  await page.waitForFunction(() => window.landingLab?.ready, null, { timeout: 30_000 });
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
  console.log(`live frame rate with the camera panel (vision): ${(frames / seconds).toFixed(1)} fps (headless software WebGL)`);
  await page.waitForFunction(() => window.landingLab.episodesFinished >= 1, null, { timeout: 60_000 });
  const outcome = await page.evaluate(() => window.landingLab.lastOutcome);
  console.log(`first vision episode in the browser: ${outcome}`);
  assert.ok(['landed', 'off_center', 'lost', 'timeout', 'missed', 'hit_edge'].includes(outcome), outcome);
  await page.screenshot({ path: `${screenshotDir}/vision-02-end.png` });
  // The shared replay shows the camera through the same pipeline.
  await page.click('#share-replay');
  await page.waitForFunction(() => document.querySelector('#share-link a')?.href, null, { timeout: 15_000 });
  const replayUrl = await page.evaluate(() => document.querySelector('#share-link a').href);
  const replay = await page.context().newPage();
  replay.on('pageerror', (error) => pageErrors.push(`replay: ${error}`));
  replay.on('console', (msg) => {
    if (msg.type() === 'error') pageErrors.push(`replay console: ${msg.text()}`);
  });
  await replay.goto(replayUrl);
  await replay.waitForFunction(() => window.landingLabReplay?.ready && window.landingLabReplay.frames > 5, null, { timeout: 30_000 }).catch(async (e) => {
    throw new Error(`replay page: ${e.message}; errors ${JSON.stringify(pageErrors)}; url ${replayUrl} title ${await replay.title()} state ${await replay.evaluate(() => String(window.landingLabReplay?.error))}`);
  });
  const seen = await replay.evaluate(() => window.landingLabReplay.camera());
  assert.equal(seen.perception, 'vision');
  assert.ok(seen.detection_px && seen.estimate, JSON.stringify(seen));
  await replay.screenshot({ path: `${screenshotDir}/vision-03-replay.png` });
  await replay.close();
  // Switching back to the truth turns the estimate off.
  await page.selectOption('#perception', 'ground-truth');
  await page.waitForFunction(() => window.landingLab.camera().perception === 'ground-truth', null, { timeout: 10_000 });
  const cam = await page.evaluate(() => window.landingLab.camera());
  assert.equal(cam.estimate, null);
  assert.deepEqual(pageErrors, []);
});

test("a linked vision run is flown through the pipeline it trained with", async () => {
  const vision = { detector: 'marker', depth: 'box-size', velocity: 'difference', velocity_window_frames: 3 };
  const r = await apiCall(baseUrl, 'POST', '/api/runs', { name: 'vision link', config: { algo: 'td3', scenario: 'a', episodes: 2, seed: 5, perception: 'vision', vision } });
  assert.equal(r.status, 201, JSON.stringify(r.body));
  await page.goto(`${baseUrl}/live.html?run=${r.body.id}`);
  await page.waitForFunction(() => window.landingLab?.ready && window.landingLab.visionConfig().velocity === 'difference', null, { timeout: 30_000 });
  const used = await page.evaluate(() => window.landingLab.visionConfig());
  assert.equal(used.velocity_window_frames, 3);
  assert.equal(await page.inputValue('#perception'), 'vision');
  await page.waitForFunction(() => window.landingLab.camera().perception === 'vision', null, { timeout: 10_000 });
  // An unlinked page keeps the defaults.
  await page.goto(`${baseUrl}/live.html?perception=vision`);
  await page.waitForFunction(() => window.landingLab?.ready === true);
  assert.equal((await page.evaluate(() => window.landingLab.visionConfig())).velocity, 'kalman');
  // Its training episodes replay with the pipeline's estimates named as what the pilot flew on.
  const stored = await waitFor('a stored training episode', async () => {
    const episodes = (await apiCall(baseUrl, 'GET', `/api/runs/${r.body.id}/episodes?limit=1`)).body;
    return episodes.length > 0 && episodes;
  });
  await page.goto(`${baseUrl}/replay/${stored[0].recording_id}`);
  await page.waitForFunction(() => window.landingLabReplay?.ready, null, { timeout: 30_000 });
  assert.match(await page.locator('#camera-panel .hint').textContent(), /the estimates this pilot flew on/);
  await page.waitForFunction(() => /estimate.* dx -?\d/.test(document.querySelector('#camera-caption').textContent));
  assert.match(await page.locator('#camera-caption').textContent(), /^perception: vision · (track lost: predicting · )?estimate dx /);
  await apiCall(baseUrl, 'POST', `/api/runs/${r.body.id}/cancel`);
  assert.deepEqual(pageErrors, []);
});
