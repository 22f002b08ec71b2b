// Compare: groups of runs (typically one algorithm over seeds) on shared axes,
// the per-episode mean with its 95 % band from /api/compare, and one table of the
// groups' final success (last 20 episodes of each run, mean and 95 % CI over runs).
//
// What the user selected stays as they meant it: `groups=` is taken as written;
// `runs=` ("Compare selected" on the runs page) draws one group per run; only
// "Group checked by algorithm" merges runs, of one algorithm and scenario, into a group.
// A group is labelled by its `label=`, else its algorithm and its run (`td3 #4`) or run
// count (`td3 (3 runs)`), numbered where two groups would read alike.

import { api } from './api.js';
import { lineChart, PALETTE, withAlpha } from './charts.js';
import { metricNames, metricValues } from './metrics.js';
import { download as save, fmt, formatCi, h, meanCi95, movingAverage, pct, statusBadge, toCsv } from './util.js';

const FINAL_WINDOW = 20;
/** The moving average's default, as on the run page. */
const DEFAULT_SMOOTHING = 20;

/** `TD3=1,2,3;LCS=4,5,6` (labels optional) -> arrays of run ids, each with its `label`. */
function parseGroups(text) {
  return text
    .split(';')
    .map((seg) => {
      const m = seg.match(/^\s*([^=]*)=(.*)$/);
      const ids = (m ? m[2] : seg).split(',').map((s) => s.trim()).filter(Boolean).map(Number).filter(Number.isInteger);
      if (m && m[1].trim()) ids.label = m[1].trim();
      return ids;
    })
    .filter((g) => g.length);
}
const episodesText = (n) => `${n} episode${n === 1 ? '' : 's'}`;
const runsText = (n) => `${n} run${n === 1 ? '' : 's'}`;

/** Distinct labels for the compared groups (see the module comment). */
function labelGroups(statGroups, asked, byId) {
  for (const [i, g] of statGroups.entries()) {
    const algos = [...new Set(g.run_ids.map((id) => byId.get(id)?.algo ?? '?'))].join('+');
    const base = asked[i]?.label ?? (g.run_ids.length === 1 ? `${algos} #${g.run_ids[0]}` : algos);
    g.label = g.run_ids.length === 1 && !asked[i]?.label ? base : `${base} (${runsText(g.run_ids.length)})`;
  }
  const seen = new Map();
  for (const g of statGroups) seen.set(g.label, (seen.get(g.label) ?? 0) + 1);
  const nth = new Map();
  for (const g of statGroups) {
    if (seen.get(g.label) < 2) continue;
    const k = (nth.get(g.label) ?? 0) + 1;
    nth.set(g.label, k);
    g.label = `${g.label} · group ${k}`;
  }
}
const groupsText = (groups) => groups.map((g) => (g.label ? `${g.label}=` : '') + g.join(',')).join(';');
const idsText = (groups) => groups.map((g) => g.join(',')).join(';');

export async function mount(root, params) {
  const runs = (await api.listRuns({})).runs;
  const byId = new Map(runs.map((r) => [r.id, r]));
  let groups = params.groups ? parseGroups(params.groups) : [];
  if (!groups.length && params.runs) groups = parseGroups(params.runs).flat().map((id) => [id]);
  const charts = [];
  let smoothing = DEFAULT_SMOOTHING;
  let lastComparison = null;

  function autoGroup(ids) {
    // Asked for by "Group checked by algorithm": one group per algorithm and scenario,
    // the usual "TD3 seeds vs LCS seeds".
    const keyed = new Map();
    for (const id of ids) {
      const r = byId.get(id);
      const key = r ? `${r.algo}/${r.scenario}` : '?';
      if (!keyed.has(key)) keyed.set(key, []);
      keyed.get(key).push(id);
    }
    return [...keyed.values()];
  }

  // ---- picker
  const checked = new Set(groups.flat());
  const filterInput = h('input', { type: 'search', placeholder: 'filter: name, algo, tag, notes', size: 24 });
  const pickerBody = h('tbody', {});
  const renderPicker = () => {
    const q = filterInput.value.trim().toLowerCase();
    pickerBody.replaceChildren(
      ...runs
        .filter((r) => !q || `${r.name} ${r.algo} ${r.scenario} ${r.tags.join(' ')} ${r.notes ?? ''}`.toLowerCase().includes(q))
        .map((r) => {
          const box = h('input', { type: 'checkbox', checked: checked.has(r.id), dataset: { runId: r.id } });
          box.addEventListener('change', () => (box.checked ? checked.add(r.id) : checked.delete(r.id)));
          return h(
            'tr',
            {},
            h('td', {}, box),
            h('td', { class: 'num' }, r.id),
            h('td', { class: 'name' }, r.name),
            h('td', {}, r.algo),
            h('td', {}, r.scenario.toUpperCase()),
            h('td', { class: 'num' }, r.seed),
            h('td', {}, statusBadge(r.status)),
            h('td', { class: 'num' }, `${r.episodes_done}/${r.episodes_total}`),
          );
        }),
    );
  };
  filterInput.addEventListener('input', renderPicker);
  const groupsInput = h('input', { type: 'text', id: 'groups-input', value: groupsText(groups), placeholder: 'e.g. TD3=1,2,3;LCS=4,5,6', size: 34 });
  const addGroup = h('button', { type: 'button', class: 'secondary' }, 'Add checked as one group');
  const byAlgo = h('button', { type: 'button', class: 'secondary' }, 'Group checked by algorithm');
  const clear = h('button', { type: 'button', class: 'secondary' }, 'Clear');
  const go = h('button', { type: 'button', class: 'primary', id: 'compare-go' }, 'Compare');
  addGroup.addEventListener('click', () => {
    const ids = [...checked].sort((a, b) => a - b);
    if (!ids.length) return;
    groupsInput.value = groupsText([...parseGroups(groupsInput.value), ids]);
    checked.clear();
    renderPicker();
  });
  byAlgo.addEventListener('click', () => {
    groupsInput.value = groupsText(autoGroup([...checked].sort((a, b) => a - b)));
  });
  clear.addEventListener('click', () => {
    groupsInput.value = '';
    checked.clear();
    renderPicker();
  });
  go.addEventListener('click', () => {
    window.location.hash = `#/compare?groups=${encodeURIComponent(groupsText(parseGroups(groupsInput.value)))}`;
  });

  const picker = h(
    'section',
    { class: 'card compare-picker' },
    h('div', { class: 'card-title' }, h('h2', {}, 'Compare runs'), filterInput),
    h('div', { class: 'table-wrap picker-wrap' }, h('table', { class: 'runs-table' }, h('thead', {}, h('tr', {}, ...['', 'ID', 'Name', 'Algo', 'Scen.', 'Seed', 'Status', 'Episodes'].map((t) => h('th', {}, t)))), pickerBody)),
    h('div', { class: 'group-builder' }, addGroup, byAlgo, clear, h('label', {}, 'Groups ', groupsInput), go),
    h('p', { class: 'hint' }, 'Commas join runs into a group, semicolons separate groups, `label=` names a group (TD3=1,2,3;LCS=4,5,6); each group is drawn as its per-episode mean with a 95 % confidence band (Student t over the runs; a one-run group has none). "Compare selected" on the runs page draws each run alone; "Group checked by algorithm" joins runs of one algorithm and scenario.'),
  );
  renderPicker();

  const result = h('section', { class: 'card compare-result', id: 'compare-result' });
  root.append(picker, result);

  if (!groups.length) {
    result.append(h('p', { class: 'muted' }, 'Pick runs above, build groups, and press Compare.'));
    return () => {};
  }

  let comparison;
  try {
    comparison = await api.compare(idsText(groups));
    labelGroups(comparison.groups, groups, byId);
  } catch (e) {
    result.append(h('p', { class: 'error' }, `Cannot compare: ${e.message}`));
    return () => {};
  }
  lastComparison = comparison;

  // ---- curves
  const slider = h('input', { type: 'range', min: 1, max: 100, value: smoothing, id: 'compare-smoothing' });
  const sliderValue = h('span', { class: 'slider-value' }, episodesText(smoothing));
  const row = h('div', { class: 'charts-row' });
  const retCol = h('div', { class: 'chart-col' });
  const sucCol = h('div', { class: 'chart-col' });
  row.append(retCol, sucCol);
  result.append(h('div', { class: 'card-title' }, h('h3', {}, 'Learning curves: mean and 95 % band'), h('label', { class: 'slider' }, 'moving average ', slider, sliderValue)), row);

  const seriesSpec = [];
  const bands = [];
  comparison.groups.forEach((g, i) => {
    const c = PALETTE[i % PALETTE.length];
    const base = 1 + 3 * i;
    seriesSpec.push({ label: g.label, stroke: c, width: 2 }, { label: `_${g.label} +95%`, stroke: withAlpha(c, 0.25), width: 0.5 }, { label: `_${g.label} −95%`, stroke: withAlpha(c, 0.25), width: 0.5 });
    bands.push([base + 1, base + 2, withAlpha(c, 0.15)]);
  });
  // Display labels: the band series keep their group's name without the '_' marker.
  const displaySpec = seriesSpec.map((s) => ({ ...s, label: s.label.replace(/^_/, '') }));
  const retChart = lineChart(retCol, { title: 'Episode return', xLabel: 'episode', yLabel: 'return', series: displaySpec, bands });
  const sucChart = lineChart(sucCol, { title: 'Success rate', xLabel: 'episode', yLabel: 'success rate', yRange: [0, 1.02], series: displaySpec, bands });
  charts.push(retChart, sucChart);
  // PNG legends skip the band series.
  for (const chart of charts) {
    chart.plot.series.forEach((s, i) => {
      if (i > 0 && (i - 1) % 3 !== 0) s.label = `_${s.label}`;
    });
    // The legend lists each group once; its band series stay out of it.
    chart.plot.root.querySelectorAll('.u-legend .u-series').forEach((row, i) => {
      if (i > 0 && (i - 1) % 3 !== 0) row.style.display = 'none';
    });
    const png = h('button', { type: 'button', class: 'small secondary png' }, 'PNG');
    png.addEventListener('click', async () => save(`compare-${chart.title.toLowerCase().replaceAll(' ', '-')}.png`, await chart.png()));
    chart.frame.querySelector('figcaption').append(png);
  }

  const maxLen = Math.max(0, ...comparison.groups.map((g) => (g.episodes.length ? g.episodes[g.episodes.length - 1].episode_idx + 1 : 0)));
  const xs = Array.from({ length: maxLen }, (_, i) => i + 1);
  function columns(meanKey, ciKey, clamp01) {
    const out = [];
    for (const g of comparison.groups) {
      const mean = new Array(maxLen).fill(null);
      const hi = new Array(maxLen).fill(null);
      const lo = new Array(maxLen).fill(null);
      for (const e of g.episodes) {
        mean[e.episode_idx] = e[meanKey];
        const ci = e[ciKey] ?? 0;
        hi[e.episode_idx] = e[meanKey] + ci;
        lo[e.episode_idx] = e[meanKey] - ci;
      }
      const sm = (v) => movingAverage(v, smoothing).map((x) => (x === null || !clamp01 ? x : Math.min(1, Math.max(0, x))));
      out.push(sm(mean), sm(hi), sm(lo));
    }
    return out;
  }
  const redraw = () => {
    retChart.setData([xs, ...columns('return_mean', 'return_ci95', false)]);
    sucChart.setData([xs, ...columns('success_mean', 'success_ci95', true)]);
  };
  // ---- any logged metric, one line per run (smoothed as above), coloured by group
  const runIds = [...new Set(comparison.groups.flatMap((g) => g.run_ids))];
  const runGroup = new Map();
  comparison.groups.forEach((g, i) => g.run_ids.forEach((rid) => runGroup.has(rid) || runGroup.set(rid, i)));
  const perRun = new Map(await Promise.all(runIds.map(async (rid) => [rid, await api.allEpisodes(rid).catch(() => [])])));
  const metricSel = h('select', { id: 'compare-metric', 'aria-label': 'metric to overlay' });
  const names = metricNames([...perRun.values()].flat());
  metricSel.append(...names.map((n) => h('option', { value: n }, n)));
  metricSel.value = names.includes('mean_critic_loss') ? 'mean_critic_loss' : names[0];
  const metricCol = h('div', { class: 'chart-col' });
  result.append(
    h('div', { class: 'card-title' }, h('h3', {}, 'Any logged metric, run by run'), h('label', {}, 'metric ', metricSel), h('span', { class: 'muted' }, 'moving average as above; a run takes its group\'s colour')),
    h('div', { class: 'charts-row', id: 'compare-metric-row' }, metricCol),
  );
  let metricChart = null;
  let metricShown = null;
  const dashes = [[], [6, 3], [2, 3], [10, 3, 2, 3]];
  const drawMetric = () => {
    const name = metricSel.value;
    if (name !== metricShown) {
      metricChart?.destroy();
      const nth = new Map();
      metricChart = lineChart(metricCol, {
        title: name,
        xLabel: 'episode',
        yLabel: name,
        series: runIds.map((rid) => {
          const gi = runGroup.get(rid);
          const k = nth.get(gi) ?? 0;
          nth.set(gi, k + 1);
          return { label: `#${rid} ${byId.get(rid)?.name ?? ''}`.trim(), stroke: PALETTE[gi % PALETTE.length], width: 1.5, dash: dashes[k % dashes.length] };
        }),
      });
      metricShown = name;
      const png = h('button', { type: 'button', class: 'small secondary png' }, 'PNG');
      const chart = metricChart;
      png.addEventListener('click', async () => save(`compare-${name}.png`, await chart.png()));
      chart.frame.querySelector('figcaption').append(png);
      if (window.dashboard) window.dashboard.metricChart = metricChart;
    }
    const len = Math.max(0, ...[...perRun.values()].map((eps) => (eps.length ? eps[eps.length - 1].episode_idx + 1 : 0)));
    const cols = runIds.map((rid) => {
      const v = new Array(len).fill(null);
      for (const e of perRun.get(rid)) v[e.episode_idx] = metricValues(e)[name] ?? null;
      return movingAverage(v, smoothing);
    });
    metricChart.setData([Array.from({ length: len }, (_, i) => i + 1), ...cols]);
  };
  metricSel.addEventListener('change', drawMetric);
  drawMetric();

  slider.addEventListener('input', () => {
    smoothing = Number(slider.value);
    sliderValue.textContent = episodesText(smoothing);
    redraw();
    drawMetric();
  });
  redraw();

  // ---- final-success table
  const finals = await Promise.all(
    comparison.groups.map(async (g) => {
      const perRun = await Promise.all(
        g.run_ids.map(async (id) => {
          const r = byId.get(id) ?? (await api.getRun(id));
          const eps = await api.episodes(id, Math.max(0, r.episodes_done - FINAL_WINDOW), FINAL_WINDOW);
          if (!eps.length) return null;
          return { success: eps.filter((e) => e.success).length / eps.length, ret: eps.reduce((a, e) => a + e.episode_return, 0) / eps.length, done: r.episodes_done };
        }),
      );
      const ok = perRun.filter(Boolean);
      return { group: g, success: meanCi95(ok.map((x) => x.success)), ret: meanCi95(ok.map((x) => x.ret)), episodes: ok.map((x) => x.done) };
    }),
  );
  const ci = formatCi;
  const csvRows = finals.map((f) => [f.group.label, f.group.run_ids.join(' '), f.success.n, f.success.mean, f.success.ci95, f.ret.mean, f.ret.ci95, Math.min(...f.episodes), Math.max(...f.episodes)]);
  const csv = h('button', { type: 'button', class: 'small', id: 'compare-csv' }, 'Download CSV');
  csv.addEventListener('click', () =>
    save('compare-final.csv', new Blob([toCsv(['group', 'run_ids', 'n_runs', 'final_success_mean', 'final_success_ci95', 'final_return_mean', 'final_return_ci95', 'episodes_min', 'episodes_max'], csvRows)], { type: 'text/csv' })),
  );
  const json = h('button', { type: 'button', class: 'small' }, 'Download JSON');
  json.addEventListener('click', () => save('compare.json', new Blob([JSON.stringify(lastComparison, null, 2)], { type: 'application/json' })));
  result.append(
    h('div', { class: 'card-title' }, h('h3', {}, `Final success (last ${FINAL_WINDOW} episodes of each run, mean ± 95 % CI over runs)`), h('span', { class: 'spacer' }), csv, json),
    h(
      'table',
      { class: 'paper-table', id: 'compare-table' },
      h('thead', {}, h('tr', {}, ['group', 'runs', 'episodes', 'final success rate', 'final return'].map((t) => h('th', {}, t)))),
      h(
        'tbody',
        {},
        finals.map((f, i) =>
          h(
            'tr',
            { dataset: { group: i } },
            h('th', {}, h('span', { class: 'swatch', style: `background:${PALETTE[i % PALETTE.length]}` }), f.group.label),
            h('td', {}, f.group.run_ids.map((id) => h('a', { href: `#/runs/${id}`, class: 'run-link' }, `#${id}`))),
            h('td', {}, f.episodes.length ? `${Math.min(...f.episodes)}–${Math.max(...f.episodes)}` : '—'),
            h('td', {}, ci(f.success, (x) => pct(x, 1), 0, 1)),
            h('td', {}, ci(f.ret, (x) => fmt(x, 1))),
          ),
        ),
      ),
    ),
  );
  window.dashboard = { page: 'compare', comparison, charts: { retChart, sucChart }, metricChart };
  return () => {
    charts.forEach((c) => c.destroy());
    metricChart?.destroy();
  };
}
