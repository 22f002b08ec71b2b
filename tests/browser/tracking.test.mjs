// What a researcher expects of a tracking tool, end to end against the real server: a run's
// name, tags and notes edited on its page (and a bad name refused next to its field), the runs
// list searched by text and filtered by tag (still 1366 px wide), the files downloaded from the
// run page, any logged metric plotted on the run page and overlaid on the compare page, and the
// sortable hyperparameter table with the config diff of two runs.
// Screenshots (1366x768) go to tests/browser/screenshots/tracking-*.png.
//
// Needs: the server binary (cargo build --bin landing-lab, or LANDING_LAB_BIN) and web/vendor/.

import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { existsSync, readFileSync, rmSync } from 'node:fs';
import { apiCall, launchBrowser, root, screenshotDir, startServer, VIEWPORT } from './helpers.mjs';

const FINAL = ['completed', 'failed', 'cancelled', 'interrupted'];
let server;
let browser;
let page;
let baseUrl;
const runs = []; // two short td3 runs, the second with another actor learning rate
const pageErrors = [];

async function shot(name) {
  await page.screenshot({ path: `${screenshotDir}/tracking-${name}.png` });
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

async function visibleRunIds() {
  return page.locator('#runs-table tbody tr[data-run-id]').evaluateAll((rows) => rows.map((r) => Number(r.dataset.runId)));
}

before(async () => {
  assert.ok(existsSync(`${root}web/vendor/uPlot.esm.js`), 'web/vendor/uPlot.esm.js is missing: run scripts/setup.sh');
  server = startServer(['--max-jobs', '1', '--checkpoint-every', '2']);
  baseUrl = await server.url;
  browser = await launchBrowser();
  const context = await browser.newContext({ viewport: VIEWPORT, acceptDownloads: true });
  page = await context.newPage();
  page.setDefaultTimeout(60_000);
  page.on('pageerror', (error) => pageErrors.push(String(error)));
  page.on('console', (msg) => {
    if (msg.type() === 'error' && !/status of 422/.test(msg.text())) pageErrors.push(`console: ${msg.text()}`);
  });
  const configs = [
    { name: 'baseline td3', tags: ['baseline'], config: { algo: 'td3', scenario: 'a', episodes: 4, seed: 1 } },
    { name: 'faster actor', tags: ['sweep'], config: { algo: 'td3', scenario: 'a', episodes: 4, seed: 2, td3: { actor_lr: 0.0003 } } },
  ];
  for (const body of configs) {
    const r = await apiCall(baseUrl, 'POST', '/api/runs', body);
    assert.equal(r.status, 201, JSON.stringify(r.body));
    runs.push(r.body.id);
  }
  for (const id of runs) await waitRunFinal(id);
});

after(async () => {
  await browser?.close();
  server?.child.kill('SIGTERM');
  if (server) rmSync(server.dbDir, { recursive: true, force: true });
});

test("a run's name, tags and notes are edited on its page", async () => {
  const [id] = runs;
  await page.goto(`${baseUrl}/#/runs/${id}`);
  await page.click('#edit-run');
  await page.fill('#edit-form [name=name]', '   ');
  await page.click('#edit-save');
  const error = page.locator('#edit-form [data-error-for=name]');
  await error.filter({ hasText: 'characters' }).waitFor();
  assert.match(await error.textContent(), /1 to 200 characters/);
  await shot('00-edit-error');
  await page.fill('#edit-form [name=name]', 'gusty baseline');
  await page.fill('#edit-form [name=tags]', 'baseline, gusts');
  await page.fill('#edit-form [name=notes]', 'Wind gusts to 1.2 m/s.\nCompare with the sweep.');
  await page.click('#edit-save');
  await page.locator('#edit-form').waitFor({ state: 'hidden' });
  await page.locator('.run-title h2', { hasText: 'gusty baseline' }).waitFor();
  assert.equal(await page.locator('#run-notes').textContent(), 'Wind gusts to 1.2 m/s.\nCompare with the sweep.');
  const stored = (await apiCall(baseUrl, 'GET', `/api/runs/${id}`)).body;
  assert.deepEqual([stored.name, stored.tags], ['gusty baseline', ['baseline', 'gusts']]);
  await shot('01-run-edited');
});

test('the run page downloads its config, metrics, checkpoints and recordings', async () => {
  const [id] = runs;
  await page.goto(`${baseUrl}/#/runs/${id}`);
  await page.locator('#download-checkpoint:not([hidden])').waitFor();
  const expected = [
    ['#download-config', `run-${id}-config.json`],
    ['#download-csv', `run-${id}-metrics.csv`],
    ['#download-jsonl', `run-${id}-metrics.jsonl`],
    ['#download-checkpoint', /^run-\d+-policy-\d+-episode-\d+\.llp$/],
    ['.recording-download >> nth=0', /^recording-[0-9a-f]{24}\.json$/],
  ];
  for (const [selector, name] of expected) {
    const [download] = await Promise.all([page.waitForEvent('download'), page.click(selector)]);
    const file = download.suggestedFilename();
    if (typeof name === 'string') assert.equal(file, name);
    else assert.match(file, name);
    const text = readFileSync(await download.path());
    assert.ok(text.length > 0, `${file} is empty`);
    if (file.endsWith('metrics.jsonl')) {
      const steps = text.toString().trim().split('\n').map((l) => JSON.parse(l));
      assert.deepEqual(steps.map((s) => s._step), [0, 1, 2, 3]);
    }
  }
});

test('any logged metric is plotted on the run page, smoothed', async () => {
  const [id] = runs;
  await page.goto(`${baseUrl}/#/runs/${id}`);
  await page.locator('#metric-pick option[value=updates]').waitFor({ state: 'attached' });
  const options = await page.locator('#metric-pick option').allTextContents();
  for (const want of ['episode_return', 'mean_critic_loss', 'mean_actor_loss', 'mean_q', 'mean_abs_td_error', 'updates', 'updates_total', 'advised_steps', 'time_s']) assert.ok(options.includes(want), `${want} in ${options}`);
  assert.equal(await page.inputValue('#metric-pick'), 'mean_critic_loss');
  await page.selectOption('#metric-pick', 'updates_total');
  await page.waitForFunction(() => window.dashboard.metricChart()?.plot.series[1].label === 'updates_total');
  const data = await page.evaluate(() => window.dashboard.metricChart().plot.data);
  assert.equal(data[1].length, 4);
  assert.ok(data[1].every((v) => typeof v === 'number'), JSON.stringify(data[1]));
  assert.ok(data[1][3] > data[1][0], 'updates_total grows');
  await page.locator('#metric-card').scrollIntoViewIfNeeded();
  await shot('02-run-metric');
});

test('the runs list is searched by name and notes and filtered by tag, within 1366 px', async () => {
  const [a, b] = runs;
  await page.goto(`${baseUrl}/`);
  await page.locator(`#runs-table tr[data-run-id="${b}"]`).waitFor();
  await page.fill('#filter-q', 'GUSTY');
  await page.waitForFunction((b) => !document.querySelector(`#runs-table tr[data-run-id="${b}"]`), b);
  assert.deepEqual(await visibleRunIds(), [a]);
  await page.fill('#filter-q', 'faster actor');
  await page.waitForFunction((a) => !document.querySelector(`#runs-table tr[data-run-id="${a}"]`), a);
  assert.deepEqual(await visibleRunIds(), [b]);
  await page.fill('#filter-q', 'compare with');
  await page.locator(`#runs-table tr[data-run-id="${a}"]`).waitFor();
  assert.deepEqual(await visibleRunIds(), [a], 'the notes are searched');
  await page.fill('#filter-q', '');
  await page.fill('#filter-tag', 'sweep');
  await page.waitForFunction((a) => !document.querySelector(`#runs-table tr[data-run-id="${a}"]`), a);
  assert.deepEqual(await visibleRunIds(), [b]);
  await page.fill('#filter-tag', '');
  await page.locator(`#runs-table tr[data-run-id="${a}"]`).waitFor();
  await page.click(`#runs-table tr[data-run-id="${a}"] .tag:text-is("gusts")`);
  await page.waitForFunction((b) => !document.querySelector(`#runs-table tr[data-run-id="${b}"]`), b);
  assert.equal(await page.inputValue('#filter-tag'), 'gusts');
  // The filters are in the address: a reload (or a shared link) shows the same list.
  await page.fill('#filter-q', 'compare with');
  // (page.url() learns of replaceState late: read the address in the page.)
  await page.waitForFunction(() => window.location.hash === '#/?tag=gusts&q=compare+with');
  await page.reload();
  await page.locator(`#runs-table tr[data-run-id="${a}"]`).waitFor();
  assert.equal(await page.inputValue('#filter-tag'), 'gusts');
  assert.equal(await page.inputValue('#filter-q'), 'compare with');
  assert.deepEqual(await visibleRunIds(), [a]);
  await page.fill('#filter-q', '');
  await page.fill('#filter-tag', '');
  await page.waitForFunction(() => window.location.hash === '#/');
  await page.locator(`#runs-table tr[data-run-id="${b}"]`).waitFor();
  const overflow = await page.evaluate(() => {
    const wrap = document.querySelector('.runs-list .table-wrap');
    return { table: wrap.scrollWidth - wrap.clientWidth, page: document.documentElement.scrollWidth - window.innerWidth };
  });
  assert.ok(overflow.table <= 1 && overflow.page <= 0, `sideways scroll: ${JSON.stringify(overflow)}`);
  await shot('03-runs-search');
});

test('several runs overlay any metric on the compare page', async () => {
  await page.goto(`${baseUrl}/#/compare?groups=${runs.join(';')}`);
  await page.locator('#compare-metric').waitFor();
  await page.selectOption('#compare-metric', 'updates_total');
  await page.waitForFunction(() => window.dashboard?.metricChart?.plot.series[1]?.scale && window.dashboard.metricChart.plot.axes[1].label === 'updates_total');
  const series = await page.evaluate(() => window.dashboard.metricChart.plot.series.slice(1).map((s) => s.label));
  assert.deepEqual(series.map((s) => s.split(' ')[0]), runs.map((id) => `#${id}`));
  const lengths = await page.evaluate(() => window.dashboard.metricChart.plot.data.slice(1).map((d) => d.filter((v) => v !== null).length));
  assert.deepEqual(lengths, [4, 4]);
  await page.locator('#compare-metric-row').scrollIntoViewIfNeeded();
  await shot('04-compare-metric');
});

test('the hyperparameter table sorts, and two checked runs show their config diff', async () => {
  const [a, b] = runs;
  await page.goto(`${baseUrl}/#/hparams`);
  await page.locator(`#hparams-table tr[data-run-id="${b}"]`).waitFor();
  const order = () => page.locator('#hparams-table tbody tr').evaluateAll((rows) => rows.map((r) => Number(r.dataset.runId)));
  await page.click('#hparams-table th:text-is("actor lr")');
  assert.deepEqual(await order(), [a, b], 'ascending actor lr');
  assert.equal(await page.getAttribute('#hparams-table th:text-is("actor lr")', 'aria-sort'), 'ascending');
  await page.click('#hparams-table th:text-is("actor lr")');
  assert.deepEqual(await order(), [b, a], 'descending');
  const cells = await page.locator(`#hparams-table tr[data-run-id="${b}"] td`).allTextContents();
  assert.ok(cells.includes('0.0003'), cells.join('|'));
  await page.check(`#hparams-table tr[data-run-id="${a}"] input[type=checkbox]`);
  await page.check(`#hparams-table tr[data-run-id="${b}"] input[type=checkbox]`);
  await page.locator('#config-diff-table').waitFor();
  const paths = await page.locator('#config-diff-table tbody tr').evaluateAll((rows) => rows.map((r) => r.dataset.path));
  assert.deepEqual(paths, ['seed', 'td3.actor_lr']);
  const row = await page.locator('#config-diff-table tr[data-path="td3.actor_lr"] td').allTextContents();
  assert.equal(row[2], '0.0003');
  await shot('05-hparams-diff');
  // A diff link opens with its two runs checked.
  await page.goto(`${baseUrl}/#/runs`);
  await page.goto(`${baseUrl}/#/hparams?diff=${b},${a}`);
  await page.locator('#config-diff-table tr[data-path="td3.actor_lr"]').waitFor();
  assert.match(await page.textContent('#diff-hint'), /2 differing keys/);
  assert.deepEqual(pageErrors, []);
});
