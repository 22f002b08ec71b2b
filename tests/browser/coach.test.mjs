// End-to-end test of coaching and replay links: a run that accepts web advice trains
// on the real server; the live view (two users at once) flies its latest policy
// checkpoint in wasm, picks up a newer one, takes advice from the keyboard and the
// on-screen buttons, and sends the advised episodes, which the server replays and
// counts. Then replay links (a shared live episode, a training episode, an evaluation
// trial) open in /replay/<id>, re-simulate and verify their hash, and play, pause
// and scrub. Screenshots go to tests/browser/screenshots/.

import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { existsSync, rmSync } from 'node:fs';
import { apiCall, launchBrowser, root, screenshotDir, startServer, VIEWPORT, waitFor } from './helpers.mjs';

let server;
let browser;
let baseUrl;
let runId;
const pageErrors = [];
const pages = [];

async function newPage() {
  const context = await browser.newContext({ viewport: VIEWPORT });
  const page = await context.newPage();
  page.on('pageerror', (error) => pageErrors.push(String(error)));
  page.on('console', (msg) => {
    if (msg.type() === 'error' && !/status of 4\d\d/.test(msg.text())) pageErrors.push(`console: ${msg.text()}`);
  });
  pages.push(page);
  return page;
}

const shot = (page, name) => page.screenshot({ path: `${screenshotDir}/${name}.png` });

/**
 * Leaves a page that has been checked: its live view or replay would go on simulating and
 * drawing every frame beside the pages still being tested, on the same two cores.
 */
const retire = (page) => page.goto('about:blank');

before(async () => {
  assert.ok(existsSync(`${root}web/pkg/sim_wasm_bg.wasm`), 'web/pkg is missing: run scripts/build-wasm.sh first');
  // Two job slots even on one core: the evaluation below runs beside the endless training run.
  server = startServer(['--checkpoint-every', '2', '--max-jobs', '2']);
  baseUrl = await server.url;
  browser = await launchBrowser();
  // A run that keeps training while the test coaches it: short episodes, few updates.
  const created = await apiCall(baseUrl, 'POST', '/api/runs', {
    name: 'coached by the browser test',
    accepts_web_advice: true,
    config: {
      algo: 'lcs',
      scenario: 'a',
      episodes: 100000,
      seed: 5,
      sim: { time_limit_s: 6 },
      td3: { updates_per_episode: 5, updates_per_step: 0, min_buffer: 64, batch_size: 16 },
    },
  });
  assert.equal(created.status, 201, JSON.stringify(created.body));
  runId = created.body.id;
  await waitFor('a first policy checkpoint', async () => (await apiCall(baseUrl, 'GET', `/api/runs/${runId}/checkpoints`)).body.length > 0);
});

after(async () => {
  await browser?.close();
  server?.child.kill('SIGTERM');
  if (server) rmSync(server.dbDir, { recursive: true, force: true });
});

/** Opens the live view linked to the run and waits until its policy flies. */
async function openCoach(seed) {
  const page = await newPage();
  await page.goto(`${baseUrl}/live.html?run=${runId}&speed=3&seed=${seed}`);
  await page.waitForFunction(() => window.landingLab?.run?.policy, null, { timeout: 60_000 });
  assert.equal(await page.locator('#pilot').inputValue(), 'policy');
  return page;
}

test('two users coach the run at once; the server replays and counts their advised episodes', async () => {
  const before = (await apiCall(baseUrl, 'GET', `/api/runs/${runId}/advice`)).body.accepted_episodes;
  const [a, b] = [await openCoach(11), await openCoach(12)];
  const firstCheckpoint = await a.evaluate(() => window.landingLab.run.policy.checkpoint_id);

  // User A advises with the keyboard, user B with the on-screen button, at the same time.
  await a.locator('#view').focus();
  await a.keyboard.down('ArrowUp');
  const button = b.locator('.advice-pad button[data-key="KeyF"]');
  const box = await button.boundingBox();
  await b.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
  await b.mouse.down();
  await a.waitForFunction(() => window.landingLab.hud().advice_active, null, { timeout: 10_000 });
  assert.match(await a.locator('#advice-badge').textContent(), /advice active|\d+ advised steps/);
  await b.waitForFunction(() => window.landingLab.hud().advised_steps > 5, null, { timeout: 10_000 });
  await shot(a, '10-live-advice');
  // With a run linked and advice shown, the whole panel fits a 1366x768 screen; the HUD floats over the view.
  const panel = await a.evaluate(() => { const p = document.getElementById('panel'); return { scroll: p.scrollHeight, client: p.clientHeight }; });
  assert.ok(panel.scroll <= panel.client, `the live panel scrolls at 768 px: ${JSON.stringify(panel)}`);
  assert.ok(await a.locator('#hud-dx').isVisible());
  await a.keyboard.up('ArrowUp');
  await b.mouse.up();
  // (The advised episode may already have ended and the next begun: its upload is what counts.)

  for (const page of [a, b]) {
    await page.waitForFunction(() => window.landingLab.run.lastUpload !== null, null, { timeout: 60_000 });
    const upload = await page.evaluate(() => window.landingLab.run.lastUpload);
    assert.ok(upload.ok, upload.text);
    assert.match(await page.locator('#advice-upload').textContent(), /sent: \d+ advised steps/);
  }
  const counts = (await apiCall(baseUrl, 'GET', `/api/runs/${runId}/advice`)).body;
  assert.ok(counts.accepted_episodes >= before + 2, JSON.stringify(counts));
  assert.equal(counts.rejected_episodes, 0);
  await a.waitForFunction((n) => window.landingLab.run.accepted >= n, before + 1);
  assert.match(await a.locator('#advice-count').textContent(), /advised episodes received: \d+/);
  await shot(a, '11-live-advice-sent');

  // The run keeps training: the page loads its newer checkpoints.
  await a.waitForFunction((id) => window.landingLab.run.policy.checkpoint_id > id, firstCheckpoint, { timeout: 120_000 });
  await a.waitForFunction(() => window.landingLab.hud().policy_checkpoint_id === window.landingLab.run.policy.checkpoint_id || window.landingLab.hud().policy_pending, null);
  const rate = await a.evaluate(() => window.landingLab.benchPolicy(2000));
  console.log(`# in-browser sim with the policy flying: ${Math.round(rate)} control steps/s (2000 steps)`);
  assert.ok(rate > 0);
  assert.deepEqual(pageErrors, []);
});

async function openReplay(url) {
  const page = await newPage();
  await page.goto(url);
  await page.waitForFunction(() => window.landingLabReplay?.ready || window.landingLabReplay?.error, null, { timeout: 60_000 });
  const error = await page.evaluate(() => window.landingLabReplay.error);
  assert.equal(error, null, error);
  return page;
}

async function checkPlayback(page, name) {
  assert.equal(await page.evaluate(() => window.landingLabReplay.verified), true);
  assert.equal(await page.locator('#verify').textContent(), 'hash verified');
  // It plays...
  await page.waitForFunction(() => window.landingLabReplay.t > 0.3, null, { timeout: 20_000 });
  // ...pauses...
  await page.click('#play');
  const paused = await page.evaluate(() => window.landingLabReplay.t);
  await page.waitForTimeout(300);
  assert.equal(await page.evaluate(() => window.landingLabReplay.t), paused);
  // ...scrubs to the end, where the recorded outcome shows...
  const duration = await page.evaluate(() => window.landingLabReplay.duration);
  await page.locator('#scrub').fill(String(duration));
  await page.waitForFunction(() => window.landingLabReplay.hud()?.done === true);
  const hud = await page.evaluate(() => window.landingLabReplay.hud());
  assert.equal(hud.step_idx, (await page.evaluate(() => window.landingLabReplay.recording().actions.length)));
  assert.notEqual(await page.locator('#outcome').textContent(), '—');
  // ...and back to the middle, at a faster speed.
  await page.locator('#scrub').fill(String(duration / 2));
  await page.selectOption('#speed', '4');
  await page.click('#play');
  await page.waitForFunction((d) => window.landingLabReplay.t > d / 2 + Math.min(0.5, d / 4), duration);
  await shot(page, name);
}

test('a shared live episode opens as /replay/<id>, verifies and plays', async () => {
  const page = pages[0];
  await page.waitForFunction(() => !document.querySelector('#share-replay').disabled, null, { timeout: 60_000 });
  await page.click('#share-replay');
  await page.waitForFunction(() => window.landingLab.lastShareUrl, null, { timeout: 20_000 });
  const url = await page.evaluate(() => window.landingLab.lastShareUrl);
  assert.match(url, /\/replay\/[0-9a-f]{24}$/);
  const replay = await openReplay(url);
  assert.equal(await replay.evaluate(() => window.landingLabReplay.recording().kind), 'live');
  await checkPlayback(replay, '12-replay-live');
  // The coaching is over: the rest reads what the run stored.
  await apiCall(baseUrl, 'POST', `/api/runs/${runId}/cancel`);
  for (const p of [pages[0], pages[1], replay]) await retire(p);
});

test('training episodes and evaluation trials are replay links too', async () => {
  const episodes = (await apiCall(baseUrl, 'GET', `/api/runs/${runId}/episodes?limit=3`)).body;
  assert.ok(episodes.length > 0 && episodes.every((e) => /^[0-9a-f]{24}$/.test(e.recording_id)), JSON.stringify(episodes));
  const training = await openReplay(`${baseUrl}/replay/${episodes[2].recording_id}`);
  assert.equal(await training.evaluate(() => window.landingLabReplay.recording().episode_idx), 2);
  // The run trained on ground truth: the camera panel says its estimates were not what the pilot flew on.
  assert.match(await training.locator('#camera-panel .hint').textContent(), /read the exact state \(ground truth\), not these estimates/);
  await training.waitForFunction(() => /estimate.* dx -?\d/.test(document.querySelector('#camera-caption').textContent));
  assert.match(await training.locator('#camera-caption').textContent(), /^perception: ground-truth · pipeline estimate \(not flown\) dx /);
  await checkPlayback(training, '13-replay-training');
  await retire(training);

  const started = await apiCall(baseUrl, 'POST', `/api/runs/${runId}/evaluations`, { speeds_mps: [0.5], trials: 2, seed: 1 });
  assert.equal(started.status, 202, JSON.stringify(started.body));
  const evalId = started.body.id;
  await waitFor('the evaluation', async () => (await apiCall(baseUrl, 'GET', `/api/evaluations/${evalId}`)).body.status === 'completed');
  const trials = (await apiCall(baseUrl, 'GET', `/api/evaluations/${evalId}/recordings`)).body;
  assert.deepEqual(trials.map((t) => t.episode_idx), [0, 1]);
  const trial = await openReplay(`${baseUrl}/replay/${trials[1].id}`);
  assert.equal(await trial.evaluate(() => window.landingLabReplay.recording().kind), 'evaluation');
  await checkPlayback(trial, '14-replay-evaluation');
  await retire(trial);

  // The run page lists episodes with replay links and the trials as squares.
  const page = pages[0];
  await page.goto(`${baseUrl}/#/runs/${runId}`);
  await page.waitForSelector('.recent-episodes a.replay-link');
  await page.waitForFunction(() => /advised episodes? received/.test(document.querySelector('#run-advice')?.textContent ?? ''));
  await page.locator(`.eval-table tr[data-eval-id="${evalId}"]`).click();
  await page.waitForSelector('#trial-strips a.trial');
  assert.equal(await page.locator('#trial-strips a.trial').count(), 2);
  await page.locator('#trial-strips').scrollIntoViewIfNeeded();
  await shot(page, '15-run-replay-links');
  assert.deepEqual(pageErrors, []);
});

test('an unknown replay link says so', async () => {
  const page = await newPage();
  await page.goto(`${baseUrl}/replay/${'0'.repeat(24)}`);
  await page.waitForFunction(() => window.landingLabReplay?.error);
  assert.match(await page.locator('#load-error').textContent(), /there is no recording/);
  await shot(page, '16-replay-unknown');
  // The page asked for it, got a 404, and said so (also on the console): expected.
  pageErrors.splice(0, pageErrors.length, ...pageErrors.filter((e) => !/there is no recording/.test(e)));
  assert.deepEqual(pageErrors, []);
});
