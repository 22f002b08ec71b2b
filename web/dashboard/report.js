// An evaluation report (sim/src/evaluate.rs EvalReport) as the paper shows it:
// Table III (success, time per speed), Table IV (landing points), Table V
// (trajectory errors), the per-speed figures and the landing points on the LP,
// with CSV/JSON/PNG exports.

import { barChart, landingPointsChart, landingPointsExtent, PALETTE, trajectoriesChart } from './charts.js';
import { download as save, fmt, h, meanStd, pct, toCsv } from './util.js';

// A plain constant speed is shown as its speed (the paper's tables); anything else (a
// trajectory file, a suite's turn, gusts or latency on top of a speed) by its label.
const plainSpeed = (s) => s.speed_mps !== null && s.speed_mps !== undefined && /^straight at [^,]*$/.test(s.condition ?? '');
const speedLabel = (s) => (plainSpeed(s) ? `${Number(s.speed_mps.toPrecision(6))} m/s` : s.condition);

function table(caption, head, rows, id) {
  return h(
    'table',
    { class: 'paper-table', id },
    h('caption', {}, caption),
    h('thead', {}, h('tr', {}, head.map((t) => h('th', {}, t)))),
    h('tbody', {}, rows.map((r) => h('tr', {}, r.map((c, i) => h(i === 0 ? 'th' : 'td', {}, c))))),
  );
}

/** Wide CSV: one row per test speed with every number of the three tables. */
export function reportCsv(report) {
  const ms = (x) => [x?.mean ?? null, x?.std ?? null];
  const outcomeKeys = [...new Set(report.speeds.flatMap((s) => Object.keys(s.outcomes ?? {})))].sort();
  const header = [
    'speed_mps', 'condition', 'trials', 'successes', 'success_rate', 'mean_time_s', 'mean_return', 'mean_landing_distance_m', 'safe_landings',
    'lp_count', 'abs_x_mean_m', 'abs_x_std_m', 'abs_y_mean_m', 'abs_y_std_m', 'lp_mean_distance_m', 'lp_sigma_m',
    'traj_episodes', 'abs_dx_mean_m', 'abs_dx_std_m', 'abs_dy_mean_m', 'abs_dy_std_m', 'distance_mean_m', 'distance_std_m',
    'abs_dvx_mean_mps', 'abs_dvx_std_mps', 'abs_dvy_mean_mps', 'abs_dvy_std_mps', 'speed_mean_mps', 'speed_std_mps',
    ...outcomeKeys.map((k) => `outcome_${k}`),
  ];
  const rows = report.speeds.map((s) => {
    const lp = s.landing_points ?? {};
    const t = s.trajectory_errors;
    return [
      s.speed_mps, s.condition, s.trials, s.successes, s.success_rate, s.mean_time_s, s.mean_return, s.mean_landing_distance_m, s.safe_landings,
      lp.count, ...ms(lp.abs_x_m), ...ms(lp.abs_y_m), lp.mean_distance_m, lp.sigma_m,
      t?.episodes ?? 0, ...ms(t?.abs_dx_m), ...ms(t?.abs_dy_m), ...ms(t?.distance_m), ...ms(t?.abs_dvx_mps), ...ms(t?.abs_dvy_mps), ...ms(t?.speed_mps),
      ...outcomeKeys.map((k) => s.outcomes?.[k] ?? 0),
    ];
  });
  return toCsv(header, rows);
}

function pngButton(figure, filename) {
  const b = h('button', { type: 'button', class: 'small secondary png' }, 'PNG');
  b.addEventListener('click', async () => save(filename, await figure.png()));
  figure.frame.querySelector('figcaption').append(b);
}

export function renderReport(holder, evaluation, basename, run) {
  const report = evaluation.report;
  const s = report.speeds;
  const ugv = run?.config?.sim?.ugv ?? {};
  const lpLength = ugv.lp_length_m ?? 0.8;
  const lpWidth = ugv.lp_width_m ?? 0.6;
  const safeFraction = ugv.safe_zone_fraction ?? 0.75;

  const csvButton = h('button', { type: 'button', class: 'small', id: 'export-csv' }, 'Download CSV');
  const jsonButton = h('button', { type: 'button', class: 'small', id: 'export-json' }, 'Download JSON');
  csvButton.addEventListener('click', () => save(`${basename}.csv`, new Blob([reportCsv(report)], { type: 'text/csv' })));
  jsonButton.addEventListener('click', () => save(`${basename}.json`, new Blob([JSON.stringify(evaluation, null, 2)], { type: 'application/json' })));

  const settings = evaluation.settings ?? {};
  holder.append(
    h(
      'div',
      { class: 'report-head' },
      h('h3', {}, `Evaluation ${evaluation.id}: ${report.controller}`),
      h('span', { class: 'muted', id: 'report-perception' }, perceptionLabel(report)),
      h('span', { class: 'muted' }, `${report.trials_per_condition} trials per speed · seed ${report.seed} · checkpoint #${settings.checkpoint_id ?? '—'} (episode ${settings.checkpoint_episode ?? '—'}) · mean success ${pct(report.mean_success_rate, 1)}`),
      h('span', { class: 'spacer' }),
      csvButton,
      jsonButton,
    ),
  );

  const tables = h('div', { class: 'tables' });
  tables.append(
    table(
      'Table III — success rate and mean landing time',
      ['UGV speed', 'trials', 'landed', 'success rate', 'mean time (s)', 'mean return', 'outcomes'],
      s.map((r) => [
        speedLabel(r), r.trials, r.successes, pct(r.success_rate, 1), fmt(r.mean_time_s, 2), fmt(r.mean_return, 1),
        Object.entries(r.outcomes ?? {}).map(([k, v]) => `${k.replaceAll('_', ' ')} ${v}`).join(', '),
      ]),
      'table-iii',
    ),
    table(
      'Table IV — landing points (LP frame)',
      ['UGV speed', 'points', 'mean |x| ± std (m)', 'mean |y| ± std (m)', 'mean distance (m)', 'σ (m)', 'safe landings'],
      s.map((r) => {
        const lp = r.landing_points ?? {};
        return [speedLabel(r), lp.count ?? 0, meanStd(lp.abs_x_m), meanStd(lp.abs_y_m), fmt(lp.mean_distance_m, 3), fmt(lp.sigma_m, 3), `${lp.safe_landings ?? r.safe_landings}/${r.trials}`];
      }),
      'table-iv',
    ),
    table(
      'Table V — relative errors along up to 10 successful trajectories',
      ['UGV speed', 'episodes', '|Δx| (m)', '|Δy| (m)', 'distance (m)', '|Δvx| (m/s)', '|Δvy| (m/s)', 'rel. speed (m/s)'],
      s.map((r) => {
        const t = r.trajectory_errors;
        if (!t) return [speedLabel(r), 0, '—', '—', '—', '—', '—', '—'];
        return [speedLabel(r), t.episodes, meanStd(t.abs_dx_m), meanStd(t.abs_dy_m), meanStd(t.distance_m), meanStd(t.abs_dvx_mps), meanStd(t.abs_dvy_mps), meanStd(t.speed_mps)];
      }),
      'table-v',
    ),
  );
  holder.append(tables);

  const figures = h('div', { class: 'figures-row' });
  holder.append(figures);
  const categories = s.map(speedLabel);
  const successCol = h('div', { class: 'chart-col' });
  const timeCol = h('div', { class: 'chart-col' });
  figures.append(successCol, timeCol);
  const successFig = barChart(successCol, {
    title: 'Success rate per test speed',
    xLabel: 'UGV speed',
    yLabel: 'success rate',
    categories,
    yRange: [0, 1.12],
    series: [{ label: 'success rate', stroke: PALETTE[2], values: s.map((r) => r.success_rate), format: (v) => `${Math.round(100 * v)}%` }],
  });
  const times = s.map((r) => r.mean_time_s ?? null);
  const maxTime = Math.max(1, ...times.filter((t) => t !== null));
  const timeFig = barChart(timeCol, {
    title: 'Mean landing time per test speed',
    xLabel: 'UGV speed',
    yLabel: 'time (s)',
    categories,
    yRange: [0, maxTime * 1.15],
    series: [{ label: 'mean time (s)', stroke: PALETTE[0], values: times, format: (v) => v.toFixed(1) }],
  });
  pngButton(successFig, `${basename}-success.png`);
  pngButton(timeFig, `${basename}-time.png`);

  const lpRow = h('div', { class: 'lp-row' });
  holder.append(h('h4', {}, 'Landing points on the LP (x along the UGV heading)'), lpRow);
  // One box for every speed's panel: equal sizes and one scale across the row.
  const boxes = s.map((r) => landingPointsExtent({ points: r.landing_points?.points_m ?? [], sigma: r.landing_points?.sigma_m ?? null, lpLength, lpWidth }));
  const extent = boxes.length
    ? {
        x: [Math.min(...boxes.map((b) => b.x[0])), Math.max(...boxes.map((b) => b.x[1]))],
        y: [Math.min(...boxes.map((b) => b.y[0])), Math.max(...boxes.map((b) => b.y[1]))],
      }
    : null;
  const lpFigs = s.map((r, i) => {
    const col = h('div', { class: 'lp-col' });
    lpRow.append(col);
    const fig = landingPointsChart(col, {
      title: `Landing points, ${speedLabel(r)}`,
      points: r.landing_points?.points_m ?? [],
      landed: r.landing_points?.landed ?? [],
      sigma: r.landing_points?.sigma_m ?? null,
      lpLength,
      lpWidth,
      safeFraction,
      extent,
    });
    pngButton(fig, `${basename}-landing-points-${i}.png`);
    return fig;
  });
  const withPaths = s.map((r, i) => [r, i]).filter(([r]) => (r.example_trajectories ?? []).length > 0);
  const trajFigs = [];
  if (withPaths.length) {
    const row = h('div', { class: 'lp-row', id: 'trajectories' });
    holder.append(h('h4', {}, 'Trajectories of the UAV and the LP (top view, first successful test episodes)'), row);
    for (const [r, i] of withPaths) {
      const col = h('div', { class: 'lp-col' });
      row.append(col);
      const fig = trajectoriesChart(col, { title: `Trajectories, ${speedLabel(r)}`, trajectories: r.example_trajectories });
      pngButton(fig, `${basename}-trajectories-${i}.png`);
      trajFigs.push(fig);
    }
  }
  window.dashboard = { ...(window.dashboard ?? {}), report: { figures: [successFig, timeFig, ...lpFigs, ...trajFigs], evaluationId: evaluation.id } };
}

/** "perception: vision", and what the policy was trained with when that differs. */
export function perceptionLabel(report) {
  const seen = report.perception ?? 'ground-truth';
  const trained = report.trained_perception;
  return trained && trained !== seen ? `perception: ${seen} (trained with ${trained})` : `perception: ${seen}`;
}
