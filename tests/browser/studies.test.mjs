// Studies in the dashboard, end to end against the real server: a bad launch shows the
// server's message next to its field, a small study is launched from the form, its page
// follows it live to completion (cells, progress) and shows the report (the server's
// self-contained HTML with SVG figures) with its downloads, and the compare link draws
// its groups. Screenshots (1366x768) go to tests/browser/screenshots/studies-*.png.
//
// Needs: the server binary (cargo build --bin landing-lab, or LANDING_LAB_BIN) and web/vendor/.

import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { existsSync } from 'node:fs';
import { launchBrowser, root, screenshotDir, startServer, VIEWPORT } from './helpers.mjs';

let server;
let browser;
let page;
let baseUrl;
const pageErrors = [];

async function shot(name) {
  await page.screenshot({ path: `${screenshotDir}/studies-${name}.png`, fullPage: name === 'report' });
}

before(async () => {
  assert.ok(existsSync(`${root}web/vendor/uPlot.esm.js`), 'web/vendor/uPlot.esm.js is missing: run scripts/setup.sh');
  server = startServer(['--max-jobs', '2']);
  baseUrl = await server.url;
  browser = await launchBrowser();
  const context = await browser.newContext({ viewport: VIEWPORT, acceptDownloads: true });
  page = await context.newPage();
  page.setDefaultTimeout(60_000);
  page.on('pageerror', (error) => pageErrors.push(String(error)));
});

after(async () => {
  await browser?.close();
  server?.child.kill();
});

test('a study is launched from the form, followed live, and reported', async () => {
  await page.goto(`${baseUrl}/#/studies`);
  await page.locator('#studies-table').waitFor();
  assert.match(await page.locator('#studies-table tbody').innerText(), /No study yet/);
  const form = page.locator('#study-form');
  // the paper's matrix is the default
  assert.equal(await form.locator('#f-seeds').inputValue(), '10');
  assert.equal(await form.locator('#f-algos input:checked').count(), 4);
  await shot('list');

  // a refused launch: the message sits beside its field, and nothing is stored
  await form.locator('#f-seeds').fill('0');
  await form.locator('button[type=submit]').click();
  const seedsError = form.locator('[data-error-for=seeds]');
  await seedsError.filter({ hasText: /seeds|\[1, 100\]/ }).waitFor();
  assert.match(await seedsError.innerText(), /within \[1, 100\]/);
  await form.locator('#f-seeds').fill('2');
  await form.locator('#f-sweep_field').fill('td3.batch_size');
  await form.locator('#f-sweep_values').fill('-5');
  await form.locator('button[type=submit]').click();
  await form.locator('[data-error-for=sweep_values]').filter({ hasText: /batch_size/ }).waitFor();
  await shot('refused');

  // a small study: td3 and lcs, scenario B, 2 seeds of 3 episodes, 2 trials at 2 speeds
  await form.locator('#f-sweep_field').fill('');
  await form.locator('#f-sweep_values').fill('');
  await form.locator('#f-name').fill('browser study');
  for (const algo of ['td3-acoach', 'mctd3']) await form.locator(`#f-algos input[value=${algo}]`).uncheck();
  await form.locator('#f-scenarios input[value=a]').uncheck();
  await form.locator('#f-episodes').fill('3');
  await form.locator('#f-speeds_mps').fill('0, 0.5');
  await form.locator('#f-trials').fill('2');
  await form.locator('button[type=submit]').click();
  await page.waitForFunction(() => /#\/studies\/\d+$/.test(window.location.hash));
  const id = Number((await page.evaluate(() => window.location.hash)).match(/(\d+)$/)[1]);
  await page.locator('#study-cells tbody tr').nth(3).waitFor();
  assert.equal(await page.locator('#study-cells tbody tr').count(), 4);
  await shot('running');

  // followed live: the page polls until every cell is tested
  await page.locator('#study-status .status-completed').waitFor({ timeout: 300_000 });
  assert.match(await page.locator('#study-progress').innerText(), /4 of 4 tested/);
  const rows = await page.locator('#study-cells tbody tr').allInnerTexts();
  for (const r of rows) assert.match(r, /completed\s+3\/3/, r);
  for (const r of rows) assert.match(r, /\d+\.\d %/, r);

  // the report: the server's HTML in a sandboxed frame, with SVG figures and the paper's figures
  const frame = page.frameLocator('#study-report');
  await frame.locator('svg').first().waitFor();
  const reportText = await frame.locator('body').innerText();
  assert.match(reportText, /83\.75/, 'the paper beside ours');
  assert.match(reportText, /LCS/);
  assert.ok((await frame.locator('svg').count()) >= 3, 'learning curves, success per speed, landing points');
  await page.locator('#study-report').scrollIntoViewIfNeeded();
  await shot('report');

  // downloads
  const [md] = await Promise.all([page.waitForEvent('download'), page.getByRole('link', { name: 'Markdown' }).click()]);
  assert.match(md.suggestedFilename(), new RegExp(`^study-${id}-.*\\.md$`));
  const [html] = await Promise.all([page.waitForEvent('download'), page.getByRole('link', { name: 'HTML' }).click()]);
  assert.match(html.suggestedFilename(), /\.html$/);

  // the compare link: one group per algorithm, labelled, each with its two seeds
  await page.locator('#study-compare').click();
  await page.waitForFunction(() => window.location.hash.startsWith('#/compare'));
  const hash = decodeURIComponent(await page.evaluate(() => window.location.hash));
  assert.match(hash, /td3 B=\d+,\d+;lcs B=\d+,\d+/, hash);
  await page.locator('canvas').first().waitFor();
  await shot('compare');

  // the list shows it completed
  await page.goto(`${baseUrl}/#/studies`);
  await page.locator(`#studies-table tr[data-id="${id}"] span.status-completed`).waitFor();
  assert.deepEqual(pageErrors, []);
});
