// A new user's first hour, end to end against the real server (one job slot, a checkpoint
// every 2 episodes): the runs table fits 1366 px, "Compare selected" keeps each run its own
// group with distinct labels and says when there is no interval, episodes count from 1 in
// the run page, the evaluation form defaults to the best policy, a finished run's event
// stream is closed by the page, the unknown-replay page shows only its message, and the live
// view opened before a run's first checkpoint switches to it when it arrives; opened while
// scripts/run.sh is still building web/pkg, it says so and starts by itself once it is built.
// Screenshots (1366x768) go to tests/browser/screenshots/firsthour-*.png.
//
// Needs: the server binary (cargo build --bin landing-lab, or LANDING_LAB_BIN), web/vendor/
// and web/pkg (the live view's wasm).

import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { cpSync, existsSync, mkdtempSync, renameSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { apiCall, launchBrowser, root, screenshotDir, startServer, VIEWPORT } from './helpers.mjs';

const FINAL = ['completed', 'failed', 'cancelled', 'interrupted'];
let server;
let browser;
let page;
let baseUrl;
const done = []; // two short completed td3 runs
const pageErrors = [];

async function shot(name, p = page) {
  await p.screenshot({ path: `${screenshotDir}/firsthour-${name}.png` });
}

async function waitRunFinal(id, timeoutMs = 180_000) {
  const t0 = Date.now();
  for (;;) {
    const { body } = await apiCall(baseUrl, 'GET', `/api/runs/${id}`);
    if (FINAL.includes(body.status)) return body;
    assert.ok(Date.now() - t0 < timeoutMs, `run ${id} still ${body.status} after ${timeoutMs} ms`);
    await new Promise((r) => setTimeout(r, 300));
  }
}

before(async () => {
  assert.ok(existsSync(`${root}web/vendor/uPlot.esm.js`), 'web/vendor/uPlot.esm.js is missing: run scripts/setup.sh');
  server = startServer(['--max-jobs', '1', '--checkpoint-every', '2']);
  baseUrl = await server.url;
  browser = await launchBrowser();
  const context = await browser.newContext({ viewport: VIEWPORT });
  page = await context.newPage();
  page.setDefaultTimeout(60_000);
  page.on('pageerror', (error) => pageErrors.push(String(error)));
  page.on('console', (msg) => {
    if (msg.type() === 'error' && !/status of 404/.test(msg.text()) && !/there is no recording/.test(msg.text())) pageErrors.push(`console: ${msg.text()}`);
  });
  for (const seed of [1, 2]) {
    const r = await apiCall(baseUrl, 'POST', '/api/runs', { name: `short td3 ${seed}`, config: { algo: 'td3', scenario: 'a', episodes: 3, seed } });
    assert.equal(r.status, 201, JSON.stringify(r.body));
    done.push(r.body.id);
  }
  for (const id of done) await waitRunFinal(id);
});

after(async () => {
  await browser?.close();
  server?.child.kill('SIGTERM');
  if (server) rmSync(server.dbDir, { recursive: true, force: true });
});

test('the runs table fits 1366 px: every Delete button is in view', async () => {
  // A running run (Cancel and Delete) with a long name, a 20-digit seed and several tags.
  const response = await fetch(`${baseUrl}/api/runs`, {
    method: 'POST',
    headers: { 'Content-Type': 'application/json' },
    // A seed beyond 2^53, as the text JSON carries it.
    body: JSON.stringify({
      name: 'a rather long run name that a person might well type in',
      tags: ['sweep-2026-12', 'baseline', 'scenario-b', 'long-tag-for-width'],
      config: { algo: 'td3', scenario: 'a', episodes: 100000, seed: 'SEED' },
    }).replace('"SEED"', '18446744073709551557'),
  });
  const r = { status: response.status, body: await response.json() };
  assert.equal(r.status, 201, JSON.stringify(r.body));
  try {
    await runsTableFits(r.body.id);
  } finally {
    await apiCall(baseUrl, 'POST', `/api/runs/${r.body.id}/cancel`);
    await waitRunFinal(r.body.id);
  }
  assert.deepEqual(pageErrors, []);
});

async function runsTableFits(runningId) {
  await page.goto(`${baseUrl}/`);
  await page.locator(`#runs-table tr[data-run-id="${runningId}"] [data-action=cancel]`).waitFor();
  const boxes = await page.evaluate(() => {
    const wrap = document.querySelector('.runs-list .table-wrap').getBoundingClientRect();
    return [...document.querySelectorAll('#runs-table [data-action=delete]')].map((b) => {
      const box = b.getBoundingClientRect();
      return { left: box.left, right: box.right, wrapLeft: wrap.left, wrapRight: wrap.right };
    });
  });
  assert.equal(boxes.length, 3);
  for (const b of boxes) {
    assert.ok(b.right <= VIEWPORT.width && b.left >= 0, `Delete at ${b.left}..${b.right}, viewport ${VIEWPORT.width}`);
    assert.ok(b.right <= b.wrapRight + 0.5 && b.left >= b.wrapLeft, `Delete at ${b.left}..${b.right} outside the table's visible ${b.wrapLeft}..${b.wrapRight}`);
  }
  await shot('01-runs-1366');
  const overflow = await page.evaluate(() => {
    const wrap = document.querySelector('.runs-list .table-wrap');
    return wrap.scrollWidth - wrap.clientWidth;
  });
  assert.ok(overflow <= 1, `the table scrolls sideways by ${overflow} px`);
}

test('"Compare selected" keeps each run its own group, labelled apart, and says when there is no interval', async () => {
  await page.goto(`${baseUrl}/`);
  for (const id of done) await page.check(`#runs-table tr[data-run-id="${id}"] input[type=checkbox]`);
  await page.click('text=Compare selected');
  await page.locator('#compare-table tbody tr').nth(1).waitFor();
  const labels = await page.locator('#compare-table tbody th').allTextContents();
  assert.deepEqual(labels, done.map((id) => `td3 #${id}`));
  const rows = await page.locator('#compare-table tbody tr').allTextContents();
  for (const row of rows) assert.match(row, /n = 1: no interval/);
  assert.equal(await page.inputValue('#compare-smoothing'), '20');
  assert.match(await page.locator('.compare-result .slider-value').textContent(), /^20 episodes$/);
  await shot('02-compare-selected');

  // groups=a;b: two one-run groups, labelled apart as well.
  await page.goto(`${baseUrl}/#/compare?groups=${done[0]};${done[1]}`);
  await page.waitForFunction(() => document.querySelectorAll('#compare-table tbody tr').length === 2);
  assert.deepEqual(await page.locator('#compare-table tbody th').allTextContents(), done.map((id) => `td3 #${id}`));
  // Two groups of the same algorithm and size read alike without their number.
  await page.goto(`${baseUrl}/#/compare?groups=${done[0]},${done[1]};${done[1]},${done[0]}`);
  await page.waitForFunction(() => document.querySelectorAll('#compare-table tbody tr').length === 2);
  assert.deepEqual(await page.locator('#compare-table tbody th').allTextContents(), ['td3 (2 runs) · group 1', 'td3 (2 runs) · group 2']);

  // A rate's interval is cut to [0, 100 %]; one value has none.
  const texts = await page.evaluate(async () => {
    const u = await import('/dashboard/util.js');
    const rate = (x) => u.pct(x, 1);
    return [u.formatCi(u.meanCi95([0.1, 1.0]), rate, 0, 1), u.formatCi(u.meanCi95([0.5]), rate, 0, 1), u.formatCi(u.meanCi95([0.5, 0.6, 0.55]), rate, 0, 1)];
  });
  assert.equal(texts[0], '55.0 % (95 % CI 0.0 % – 100.0 %)');
  assert.equal(texts[1], '50.0 % (n = 1: no interval)');
  assert.match(texts[2], /^55\.0 % ± 12\.4 %$/);
  assert.deepEqual(pageErrors, []);
});

test('a finished run: episodes from 1, the best policy by default, a closed stream, an honest live link', async () => {
  const id = done[0];
  await page.goto(`${baseUrl}/#/runs/${id}`);
  await page.locator('.recent-episodes tbody tr').nth(2).waitFor();
  const numbers = await page.locator('.recent-episodes tbody tr td:first-child').allTextContents();
  assert.deepEqual(numbers, ['3', '2', '1']);
  const best = (await apiCall(baseUrl, 'GET', `/api/runs/${id}/checkpoints`)).body.filter((c) => c.source === 'validation').pop();
  assert.ok(best, 'validation kept a best policy');
  await page.waitForFunction((bestId) => document.querySelector('#f-checkpoint')?.value === String(bestId), best.id);
  assert.match(await page.locator('#f-checkpoint option').first().textContent(), /^best by validation/);
  // The stream ended after the snapshot, and the page closed its EventSource (no reconnects).
  await page.waitForFunction(() => window.dashboard?.events?.().readyState === EventSource.CLOSED);
  assert.equal(await page.locator('#live-link').textContent(), 'Fly policy live');
  assert.match(await page.locator('#live-link').getAttribute('title'), /no advice is sent/);
  // The landing-distance chart says why it is empty, exactly when no episode or validation landed.
  const stored = (await apiCall(baseUrl, 'GET', `/api/runs/${id}/episodes?limit=100`)).body;
  const landed = stored.some((e) => e.success || e.metrics?.validation_landing_distance_m != null);
  assert.equal(await page.locator('#distance-empty').isVisible(), !landed, JSON.stringify(stored.map((e) => [e.success, e.metrics?.validation_landing_distance_m])));
  await shot('03-run-finished');
  assert.deepEqual(pageErrors, []);
});

test('an unknown replay link shows only that there is no such replay', async () => {
  await page.goto(`${baseUrl}/replay/${'0'.repeat(24)}`);
  await page.waitForFunction(() => window.landingLabReplay?.error);
  assert.match(await page.locator('#load-error').textContent(), /^No such replay/);
  for (const sel of ['#panel', '#view', '#play', '#scrub']) assert.equal(await page.locator(sel).isVisible(), false, `${sel} shows`);
  await shot('04-replay-unknown');
  pageErrors.splice(0, pageErrors.length, ...pageErrors.filter((e) => !/there is no recording/.test(e)));
  assert.deepEqual(pageErrors, []);
});

test("the live view opened before a run's first checkpoint flies it when it arrives", async () => {
  assert.ok(existsSync(`${root}web/pkg/sim_wasm_bg.wasm`), 'web/pkg is missing: run scripts/build-wasm.sh');
  // One job slot: the second run waits in the queue (no checkpoint) until the first is cancelled.
  const config = { algo: 'td3', scenario: 'a', episodes: 100000, sim: { time_limit_s: 6 }, td3: { updates_per_episode: 5, updates_per_step: 0, min_buffer: 64, batch_size: 16 } };
  const first = (await apiCall(baseUrl, 'POST', '/api/runs', { config: { ...config, seed: 1 } })).body;
  const queued = (await apiCall(baseUrl, 'POST', '/api/runs', { accepts_web_advice: true, config: { ...config, seed: 2 } })).body;
  assert.equal(queued.status, 'queued');
  await page.goto(`${baseUrl}/live.html?run=${queued.id}&pilot=policy`);
  await page.waitForFunction(() => /no policy checkpoint yet/.test(document.querySelector('#run-info')?.textContent ?? ''));
  // Every text the run panel shows from now on.
  await page.evaluate(() => {
    window.runInfoTexts = [document.querySelector('#run-info').textContent];
    new MutationObserver(() => window.runInfoTexts.push(document.querySelector('#run-info').textContent)).observe(document.querySelector('#run-info'), { childList: true, characterData: true, subtree: true });
  });
  const info = await page.locator('#run-info').textContent();
  assert.equal(info.match(/no policy checkpoint yet/g).length, 1, info);
  assert.match(info, /Baseline \(PD\) flies until the first one arrives/);
  assert.equal(await page.inputValue('#pilot'), 'baseline');
  assert.match(await page.locator('#episodes').textContent(), /^episode 1 · /);
  // The selects show their whole option text.
  const clipped = await page.evaluate(() =>
    ['#scenario', '#pilot'].flatMap((sel) => {
      const el = document.querySelector(sel);
      const ctx = document.createElement('canvas').getContext('2d');
      ctx.font = getComputedStyle(el).font;
      const room = el.clientWidth - 28; // padding and the arrow
      return [...el.options].map((o) => ({ sel, text: o.textContent, width: ctx.measureText(o.textContent).width, room })).filter((o) => o.width > o.room);
    }),
  );
  assert.deepEqual(clipped, []);
  await shot('05-live-before-checkpoint');

  assert.equal((await apiCall(baseUrl, 'POST', `/api/runs/${first.id}/cancel`)).status, 202);
  const t0 = Date.now();
  while ((await apiCall(baseUrl, 'GET', `/api/runs/${queued.id}/checkpoints`)).body.length === 0) {
    const runs = (await apiCall(baseUrl, 'GET', '/api/runs')).body.runs.map((r) => `${r.id} ${r.status} ${r.episodes_done}`);
    assert.ok(Date.now() - t0 < 180_000, `no checkpoint of run ${queued.id} in 180 s: ${runs.join('; ')}`);
    await new Promise((r) => setTimeout(r, 500));
  }
  await page.waitForFunction(() => window.landingLab.run?.policy);
  await page.waitForFunction(() => document.querySelector('#pilot').value === 'policy');
  await page.waitForFunction(() => window.landingLab.hud().pilot === 'policy' && window.landingLab.hud().policy_checkpoint_id !== null);
  await page.waitForFunction(() => /flying checkpoint #\d+ \(after \d+ episodes\)/.test(document.querySelector('#run-info').textContent));
  const texts = await page.evaluate(() => window.runInfoTexts);
  assert.ok(texts.every((t) => !/#null|#undefined/.test(t)), texts.join('\n'));
  assert.ok(texts.every((t) => (t.match(/no policy checkpoint yet/g) ?? []).length <= 1), texts.join('\n'));
  // The policy's tally starts at its first episode: the episode flown is the next after those
  // it finished (or, between an end and the next start, the last of them).
  const [, flying, finished] = (await page.locator('#episodes').textContent()).match(/^episode (\d+) · \d+\/(\d+) landed/);
  assert.ok([0, 1].includes(Number(flying) - Number(finished)), `episode ${flying} with ${finished} finished`);
  await shot('06-live-checkpoint-arrived');
  await apiCall(baseUrl, 'POST', `/api/runs/${queued.id}/cancel`);
  assert.deepEqual(pageErrors, []);
});

test('the live view opened before web/pkg is built says so, then starts by itself', async () => {
  // A web directory without the wasm package, as a fresh clone has while run.sh builds it.
  const webDir = mkdtempSync(join(tmpdir(), 'landing-lab-web-'));
  cpSync(`${root}web`, webDir, { recursive: true, filter: (src) => !/[/\\]pkg([/\\]|$)/.test(src.slice(`${root}web`.length)) });
  const early = startServer([], { webDir });
  try {
    const url = await early.url;
    assert.equal((await apiCall(url, 'GET', '/api/health')).body.wasm_built, false);
    const p = await (await browser.newContext({ viewport: VIEWPORT })).newPage();
    const errors = [];
    p.on('pageerror', (error) => errors.push(String(error)));
    await p.goto(`${url}/live.html`);
    await p.waitForFunction(() => /still being built/.test(document.getElementById('load-error')?.textContent ?? ''));
    assert.equal(await p.locator('#camera-panel').isHidden(), true, 'no empty camera frame while the package is built');
    assert.equal(await p.locator('#hud').isHidden(), true, 'no episode panel while the package is built');
    await shot('live-building', p);
    // Moved into place whole, as scripts/build-wasm.sh does.
    cpSync(`${root}web/pkg`, join(webDir, 'pkg.next'), { recursive: true });
    renameSync(join(webDir, 'pkg.next'), join(webDir, 'pkg'));
    await p.waitForFunction(() => window.landingLab?.ready === true, null, { timeout: 30_000 });
    assert.equal(await p.locator('#load-error').isHidden(), true);
    assert.deepEqual(errors, []);
    await p.context().close();
  } finally {
    early.child.kill('SIGTERM');
    rmSync(early.dbDir, { recursive: true, force: true });
    rmSync(webDir, { recursive: true, force: true });
  }
});
