// End-to-end test of the dashboard pages against the real server (fresh database):
// the runs page and its launch form (a server validation message lands next to its
// field; a short TD3 run launched through the form streams its curve over SSE and
// completes), cancel and delete, an evaluation with 2 trials rendered as the paper's
// tables and figures with its CSV export, and the compare page with two seed groups.
// Screenshots (1366x768) go to tests/browser/screenshots/dashboard-*.png.
//
// Needs: the server binary (cargo build -p landing-lab, or LANDING_LAB_BIN) and
// web/vendor/ (scripts/setup.sh copies uPlot there from node_modules).

import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { existsSync, readFileSync, rmSync } from 'node:fs';
import { apiCall, launchBrowser, root, screenshotDir, startServer, VIEWPORT } from './helpers.mjs';

const RUN_EPISODES = 12;
let server;
let browser;
let page;
let baseUrl;
let launchedRunId;
const pageErrors = [];

async function shot(name, fullPage = false) {
  await page.screenshot({ path: `${screenshotDir}/dashboard-${name}.png`, fullPage });
}

async function waitRunFinal(id, timeoutMs = 180_000) {
  const t0 = Date.now();
  for (;;) {
    const { body } = await apiCall(baseUrl, 'GET', `/api/runs/${id}`);
    if (['completed', 'failed', 'cancelled', 'interrupted'].includes(body.status)) return body;
    assert.ok(Date.now() - t0 < timeoutMs, `run ${id} still ${body.status} after ${timeoutMs} ms`);
    await new Promise((r) => setTimeout(r, 500));
  }
}

before(async () => {
  assert.ok(existsSync(`${root}web/vendor/uPlot.esm.js`), 'web/vendor/uPlot.esm.js is missing: run scripts/setup.sh (npm ci + copy)');
  server = startServer();
  baseUrl = await server.url;
  browser = await launchBrowser();
  const context = await browser.newContext({ viewport: VIEWPORT, acceptDownloads: true });
  page = await context.newPage();
  // Generous: CI machines have 2 cores, often shared with training jobs.
  page.setDefaultTimeout(60_000);
  page.on('pageerror', (error) => pageErrors.push(String(error)));
  page.on('console', (msg) => {
    // A 4xx answer to a deliberately bad form value is logged by Chromium as a failed resource.
    if (msg.type() === 'error' && !/status of (4\d\d)/.test(msg.text())) pageErrors.push(`console: ${msg.text()}`);
  });
});

after(async () => {
  await browser?.close();
  server?.child.kill('SIGTERM');
  if (server) rmSync(server.dbDir, { recursive: true, force: true });
});

test('the runs page loads with the launch form pre-filled from the defaults', async () => {
  await page.goto(`${baseUrl}/`);
  await page.waitForSelector('#runs-table');
  await page.waitForFunction(() => document.querySelector('#f-advanced')?.value.includes('"td3"'));
  const advanced = JSON.parse(await page.inputValue('#f-advanced'));
  assert.deepEqual(Object.keys(advanced).sort(), ['acoach', 'mctd3', 'sim', 'td3', 'validation', 'vision']);
  assert.equal(advanced.validation.every_episodes, 10);
  assert.equal(advanced.mctd3.discriminator_anneal_episodes, 200);
  assert.equal(advanced.mctd3.discriminator_final_weight, 0.5);
  assert.equal(advanced.mctd3.critic_huber_delta, 0.3);
  assert.equal(advanced.td3.batch_size, 64);
  assert.equal(advanced.mctd3.mirror_probability, 0.5);
  assert.equal(advanced.validation.success_tolerance, 0.025);
  assert.equal(await page.inputValue('#f-episodes'), '400');
  assert.equal(await page.inputValue('#f-action_frame'), 'platform');
  assert.match(await page.locator('#runs-table').textContent(), /No runs yet/);
  await shot('01-runs-empty');
  assert.deepEqual(pageErrors, []);
});

test("bad values show their messages next to their fields, all at once; the server's too", async () => {
  // Checked in the page before sending: every problem shows, in words for people.
  await page.fill('#f-episodes', '-5');
  await page.fill('#f-seed', '1.5');
  await page.fill('#f-tags', `ok, ${'x'.repeat(70)}`);
  await page.click('#launch-form button[type=submit]');
  const slot = page.locator('[data-error-for="episodes"]');
  await slot.waitFor({ state: 'visible' });
  assert.equal(await slot.textContent(), 'Episodes must be a whole number from 1 to 1,000,000 (got -5).');
  assert.match(await page.locator('[data-error-for="seed"]').textContent(), /^The seed must be a whole number from 0 to 18446744073709551615 \(got 1\.5\)\.$/);
  assert.match(await page.locator('[data-error-for="tags"]').textContent(), /at most 64 characters/);
  await shot('02-launch-error');
  await page.fill('#f-seed', '0');
  await page.fill('#f-tags', '');

  // A bad value inside the advanced JSON is shown next to the JSON editor.
  await page.fill('#f-episodes', '5');
  const advanced = JSON.parse(await page.inputValue('#f-advanced'));
  advanced.td3.gamma = 'high';
  await page.click('.advanced summary');
  await page.fill('#f-advanced', JSON.stringify(advanced, null, 2));
  await page.click('#launch-form button[type=submit]');
  const advSlot = page.locator('[data-error-for="advanced"]');
  await advSlot.waitFor({ state: 'visible' });
  assert.equal(await advSlot.textContent(), 'config.td3.gamma: must be a number, got "high"');
  assert.equal(await page.locator('[data-error-for="episodes"]').textContent(), '');
  // Nothing was created.
  assert.equal((await apiCall(baseUrl, 'GET', '/api/runs')).body.total, 0);
  await page.click('.advanced-buttons button:first-child'); // reset to defaults
  assert.deepEqual(pageErrors, []);
});

test('a short run launched through the form streams its curve and completes', async () => {
  await page.selectOption('#f-algo', 'td3');
  await page.selectOption('#f-scenario', 'a');
  await page.fill('#f-episodes', String(RUN_EPISODES));
  await page.fill('#f-seed', '1');
  await page.fill('#f-name', 'browser td3');
  await page.fill('#f-tags', 'e2e, td3');
  await page.selectOption('#f-action_frame', 'world');
  // The scenario's simulator config goes into the advanced JSON's `sim` and is sent along.
  await page.click('.advanced-buttons button:nth-child(2)');
  assert.equal(JSON.parse(await page.inputValue('#f-advanced')).sim.control_hz, 20);
  await page.click('#launch-form button[type=submit]');
  await page.waitForFunction(() => /^#\/runs\/\d+$/.test(window.location.hash));
  launchedRunId = Number((await page.evaluate(() => window.location.hash)).split('/').pop());
  await page.waitForFunction((id) => window.dashboard?.runId === id, launchedRunId);
  await page.waitForFunction(() => window.dashboard.episodes.size >= 2, null, { timeout: 120_000 });
  await shot('03-run-training');
  await page.locator('.run-header .status.status-completed').waitFor({ timeout: 180_000 });
  await page.waitForFunction((n) => window.dashboard.episodes.size === n, RUN_EPISODES);
  const { updates, sseEpisodes } = await page.evaluate(() => window.dashboard.state);
  const points = await page.evaluate(() => window.dashboard.charts.returnChart.plot.data[0].length);
  console.log(`curve updates (points per redraw): ${updates.join(' ')}; episodes over SSE: ${sseEpisodes}`);
  assert.equal(points, RUN_EPISODES);
  // The landing-distance figure: successful landings in cm, and each validation's mean distance.
  const distance = await page.evaluate(() => {
    const d = window.dashboard.charts.distanceChart.plot.data;
    const rows = [...window.dashboard.episodes.values()].sort((a, b) => a.episode_idx - b.episode_idx);
    return {
      n: d[0].length,
      landed: d[1],
      validation: d[3],
      expectLanded: rows.map((r) => (r.success ? 100 * r.metrics.landing_distance_m : null)),
      expectValidation: rows.map((r) => (r.metrics.validation_landing_distance_m ?? null) === null ? null : 100 * r.metrics.validation_landing_distance_m),
      validated: rows.filter((r) => r.metrics.validation_success_rate !== undefined).length,
    };
  });
  assert.equal(distance.n, RUN_EPISODES);
  assert.deepEqual(distance.landed, distance.expectLanded);
  assert.deepEqual(distance.validation, distance.expectValidation);
  assert.ok(distance.validated >= 1, 'no validation in the run');
  assert.ok(sseEpisodes >= 1, 'no episode arrived over SSE');
  assert.ok(new Set(updates).size >= 2, `the curve never grew: ${updates}`);
  for (let i = 1; i < updates.length; i += 1) assert.ok(updates[i] >= updates[i - 1], `points went down: ${updates}`);
  assert.match(await page.locator('#run-progress').textContent(), new RegExp(`${RUN_EPISODES}/${RUN_EPISODES}`));
  const run = (await apiCall(baseUrl, 'GET', `/api/runs/${launchedRunId}`)).body;
  assert.equal(run.name, 'browser td3');
  assert.deepEqual(run.tags, ['e2e', 'td3']);
  assert.equal(run.config.algo, 'td3');
  assert.equal(run.config.td3.gamma, 0.99);
  assert.equal(run.config.action_frame, 'world');
  assert.equal(run.config.sim.control_hz, 20);
  assert.match(await page.locator('.run-meta').textContent(), /action frame world/);
  assert.equal(await page.locator('#run-reflection').textContent(), 'reflection none (not MCTD3)');
  await page.fill('#smoothing', '5');
  await shot('04-run-completed');

  // The runs page lists it completed with its progress and success rate.
  await page.goto(`${baseUrl}/`);
  const row = page.locator(`#runs-table tr[data-run-id="${launchedRunId}"]`);
  await row.waitFor();
  assert.match(await row.textContent(), new RegExp(`completed.*td3.*${RUN_EPISODES}/${RUN_EPISODES}.*%`));
  // Filters: an unknown tag hides it, its tag shows it.
  await page.fill('.filters input[name=tag]', 'no-such-tag');
  await page.locator('#runs-table td.empty').waitFor();
  await page.fill('.filters input[name=tag]', 'e2e');
  await row.waitFor();
  await page.selectOption('.filters select[name=status]', 'running');
  await row.waitFor({ state: 'detached' });
  await page.selectOption('.filters select[name=status]', '');
  await page.fill('.filters input[name=tag]', '');
  await row.waitFor();
  assert.deepEqual(pageErrors, []);
});

test('cancel and delete from the runs table', async () => {
  const created = await apiCall(baseUrl, 'POST', '/api/runs', { name: 'long run', config: { algo: 'td3', episodes: 100000 } });
  assert.equal(created.status, 201);
  const id = created.body.id;
  const row = page.locator(`#runs-table tr[data-run-id="${id}"]`);
  await row.waitFor();
  await row.locator('[data-action=cancel]').click();
  await page.locator(`#runs-table tr[data-run-id="${id}"][data-status="cancelled"]`).waitFor({ timeout: 60_000 });
  await shot('05-runs');
  page.once('dialog', (d) => d.accept());
  await page.locator(`#runs-table tr[data-run-id="${id}"] [data-action=delete]`).click();
  await page.locator(`#runs-table tr[data-run-id="${id}"]`).waitFor({ state: 'detached' });
  assert.equal((await apiCall(baseUrl, 'GET', `/api/runs/${id}`)).status, 404);
  assert.deepEqual(pageErrors, []);
});

test('an evaluation with 2 trials renders the paper tables and figures', async () => {
  // run.html?id=ID is the same page.
  await page.goto(`${baseUrl}/run.html?id=${launchedRunId}`);
  await page.waitForFunction((id) => window.location.hash === `#/runs/${id}`, launchedRunId);
  await page.waitForSelector('#eval-form');
  // A bad speed: the server's message goes next to the speeds field.
  await page.fill('#f-speeds', '0, 9');
  await page.click('#eval-form button[type=submit]');
  const slot = page.locator('#eval-form [data-error-for="speeds"]');
  await slot.waitFor({ state: 'visible' });
  assert.match(await slot.textContent(), /speeds_mps\[1\]: must be within \[0, 5\]/);

  // Validation kept a best policy (it validates when the last episode ends): the header
  // names it and the checkpoint menu offers it first.
  const best = (await apiCall(baseUrl, 'GET', `/api/runs/${launchedRunId}/checkpoints`)).body.filter((c) => c.source === 'validation').pop();
  assert.ok(best.episode_idx > 0 && best.episode_idx <= RUN_EPISODES, `best after ${best.episode_idx} episodes`);
  assert.match(await page.locator('#run-best').textContent(), new RegExp(`after episode ${best.episode_idx}, [0-9.]+ % \\(#${best.id}\\)`));
  const options = await page.locator('#f-checkpoint option').allTextContents();
  assert.equal(await page.inputValue('#f-checkpoint'), String(best.id), 'the best policy is the default');
  assert.equal(options[0], `best by validation (episode ${best.episode_idx}, validation ${(100 * best.validation_success_rate).toFixed(1)} % (#${best.id}))`);
  await page.selectOption('#f-checkpoint', String(best.id));

  await page.fill('#f-speeds', '0, 0.5, 1.0');
  await page.fill('#f-trials', '2');
  await page.fill('#f-seed', '3');
  await page.click('#eval-form button[type=submit]');
  await page.locator('#table-iii tbody tr').nth(2).waitFor({ timeout: 180_000 });
  for (const id of ['#table-iii', '#table-iv', '#table-v']) assert.equal(await page.locator(`${id} tbody tr`).count(), 3, id);
  const t3 = await page.locator('#table-iii').textContent();
  assert.match(t3, /0\.5 m\/s/);
  assert.match(t3, /%/);
  assert.equal(await page.locator('.lp-row .figure').count(), 3);
  assert.equal(await page.locator('.report canvas').count(), 5);
  // The figures in metres are drawn to scale: one metre as long on both axes, one scale
  // and one height across the landing-point row, and every shape (LP, 2-sigma ellipse
  // and circle, points) inside the axes.
  const geometry = await page.evaluate(() =>
    window.dashboard.report.figures.slice(2).map((f) => {
      const u = f.plot;
      const inside = u.data.slice(1).every(([xs, ys]) => xs.every((x, i) => x >= u.scales.x.min - 1e-9 && x <= u.scales.x.max + 1e-9 && ys[i] >= u.scales.y.min - 1e-9 && ys[i] <= u.scales.y.max + 1e-9));
      return { title: f.title, height: u.height, xPx: u.valToPos(1, 'x') - u.valToPos(0, 'x'), yPx: u.valToPos(0, 'y') - u.valToPos(1, 'y'), inside, labels: u.series.slice(1).map((s) => s.label) };
    }),
  );
  for (const g of geometry) {
    assert.ok(Math.abs(g.xPx - g.yPx) < 0.5, `${g.title}: 1 m is ${g.xPx.toFixed(1)} px across, ${g.yPx.toFixed(1)} px up`);
    assert.ok(g.inside, `${g.title}: a shape leaves the axes`);
  }
  const landing = geometry.filter((g) => g.title.startsWith('Landing points'));
  assert.equal(landing.length, 3);
  assert.equal(new Set(landing.map((g) => g.height)).size, 1, 'landing-point panels of one height');
  assert.ok(landing.every((g) => Math.abs(g.xPx - landing[0].xPx) < 0.5), 'landing-point panels at one scale');
  const evals = (await apiCall(baseUrl, 'GET', `/api/runs/${launchedRunId}/evaluations`)).body;
  assert.equal(evals[0].report.trials_per_condition, 2);
  // Each panel tells the points that landed from those that came down off the centre.
  evals[0].report.speeds.forEach((r, i) => {
    const flags = r.landing_points.landed ?? [];
    const landedCount = flags.filter(Boolean).length;
    assert.equal(flags.length, r.landing_points.points_m.length);
    assert.equal(landedCount, r.successes);
    assert.deepEqual(landing[i].labels.slice(0, 2), [`landed (${landedCount})`, `off the centre (${flags.length - landedCount})`]);
  });
  assert.equal(evals[0].checkpoint_id, best.id);
  assert.match(await page.locator('.eval-list tbody tr').first().textContent(), new RegExp(`ep\\. ${best.episode_idx} \\(best\\)`));

  const [download] = await Promise.all([page.waitForEvent('download'), page.click('#export-csv')]);
  const csv = readFileSync(await download.path(), 'utf8').trim().split('\n');
  assert.equal(csv.length, 4);
  assert.match(csv[0], /^speed_mps,condition,trials,successes,success_rate,mean_time_s/);
  const [png] = await Promise.all([page.waitForEvent('download'), page.locator('.lp-row .png').first().click()]);
  assert.equal(readFileSync(await png.path()).subarray(1, 4).toString(), 'PNG');
  await page.locator('#report').scrollIntoViewIfNeeded();
  await shot('06-evaluation');
  await shot('06-evaluation-full', true);
  assert.deepEqual(pageErrors, []);
});

test('the compare page renders two seed groups with bands and a final-success table', async () => {
  const ids = [];
  for (const algo of ['td3', 'mctd3']) {
    for (const seed of [2, 3]) {
      const r = await apiCall(baseUrl, 'POST', '/api/runs', { tags: ['cmp'], config: { algo, scenario: 'a', episodes: 5, seed } });
      assert.equal(r.status, 201);
      ids.push(r.body.id);
    }
  }
  for (const id of ids) await waitRunFinal(id);
  const groups = `${ids[0]},${ids[1]};${ids[2]},${ids[3]}`;
  await page.goto(`${baseUrl}/#/compare?groups=${groups}`);
  await page.locator('#compare-table tbody tr').nth(1).waitFor();
  assert.equal(await page.locator('#compare-table tbody tr').count(), 2);
  const table = await page.locator('#compare-table').textContent();
  assert.match(table, /td3 \(2 runs\)/);
  assert.match(table, /mctd3 \(2 runs\)/);
  const info = await page.evaluate(() => ({
    groups: window.dashboard.comparison.groups.length,
    series: window.dashboard.charts.retChart.plot.series.length,
    points: window.dashboard.charts.sucChart.plot.data[0].length,
  }));
  assert.deepEqual(info, { groups: 2, series: 7, points: 5 });
  await shot('07-compare');
  await shot('07-compare-full', true);

  // Groups can be named.
  await page.goto(`${baseUrl}/#/compare?groups=TD3 seeds=${ids[0]},${ids[1]};MCTD3 seeds=${ids[2]},${ids[3]}`);
  await page.waitForFunction(() => document.querySelector('#compare-table')?.textContent.includes('MCTD3 seeds (2 runs)'));
  assert.match(await page.locator('#compare-table').textContent(), /TD3 seeds \(2 runs\)/);

  // Building groups from the picker gives the same comparison.
  await page.goto(`${baseUrl}/#/compare`);
  for (const id of ids) await page.check(`input[data-run-id="${id}"]`);
  await page.click('text=Group checked by algorithm');
  assert.equal(await page.inputValue('#groups-input'), groups);

  // An MCTD3 run's header says how it reflects drawn transitions (the default, 0.5).
  await page.goto(`${baseUrl}/#/runs/${ids[2]}`);
  await page.locator('#run-reflection').waitFor();
  assert.equal(await page.locator('#run-reflection').textContent(), 'reflection p = 0.5');
  assert.deepEqual(pageErrors, []);
});

test('a u64 seed beyond 2^53 goes through the form and comes back digit for digit', async () => {
  const seed = '18446744073709551557'; // the largest prime below 2^64; as a double it would be 2^64
  await page.goto(`${baseUrl}/`);
  await page.locator('#launch-form').waitFor();
  await page.selectOption('#f-algo', 'td3');
  await page.selectOption('#f-scenario', 'a');
  await page.fill('#f-episodes', '1');
  await page.fill('#f-seed', seed);
  await page.fill('#f-name', 'big seed');
  await page.click('#launch-form button[type=submit]');
  await page.waitForFunction(() => /^#\/runs\/\d+$/.test(window.location.hash));
  const id = Number((await page.evaluate(() => window.location.hash)).split('/').pop());
  await waitRunFinal(id);
  // The stored run, read as text (a double cannot hold it).
  const text = await (await fetch(`${baseUrl}/api/runs/${id}`)).text();
  assert.match(text, new RegExp(`"seed":${seed}[,}]`));
  await page.locator('.run-meta').waitFor();
  assert.match(await page.locator('.run-meta').textContent(), new RegExp(`seed ${seed}observation`));
  assert.deepEqual(pageErrors, []);
});
