// One run: its header (status, progress, config), learning curves updating live
// over SSE, and evaluations with the paper's tables and figures.

import { api, downloads, exactInteger, FINAL_STATUSES, runEvents } from './api.js';
import { lineChart, PALETTE, withAlpha } from './charts.js';
import { metricNames, metricValues } from './metrics.js';
import { renderReport } from './report.js';
import { clearErrors, field, showError } from './forms.js';
import { download as downloadBlob, formatTime, h, movingAverage, pct, statusBadge } from './util.js';

const EVAL_POLL_MS = 1000;
const FINAL = FINAL_STATUSES;

/** MCTD3's reflection of drawn transitions as the run was configured: a configuration
 * stored before the option existed reads as 0, as the server reads it. */
function reflectionText(run) {
  if (!['mctd3', 'lcs'].includes(run.algo)) return 'none (not MCTD3)';
  const p = run.config?.mctd3?.mirror_probability ?? 0;
  return p > 0 ? `p = ${p}` : 'off';
}

/** Every trial of an evaluation as a coloured square linking to its replay, one row per speed. */
async function renderTrialStrips(holder, evaluation) {
  let trials;
  try {
    trials = await api.evaluationRecordings(evaluation.id);
  } catch {
    return;
  }
  if (!trials.length) return;
  const perCondition = evaluation.report.trials_per_condition;
  const rows = evaluation.report.speeds.map((speed, ci) => {
    const cells = trials
      .filter((t) => Math.floor(t.episode_idx / perCondition) === ci)
      .map((t) =>
        h('a', {
          href: `/replay/${t.id}`,
          class: `trial ${t.outcome === 'landed' ? 'ok' : 'bad'}`,
          title: `trial ${(t.episode_idx % perCondition) + 1}: ${(t.outcome ?? '?').replaceAll('_', ' ')}, ${t.steps} steps`,
        }),
      );
    const label = speed.speed_mps !== null ? `${speed.speed_mps} m/s` : speed.condition;
    return h('div', { class: 'trial-row' }, h('span', { class: 'trial-label' }, label), h('div', { class: 'trial-cells' }, cells));
  });
  holder.append(
    h('section', { class: 'trial-strips', id: 'trial-strips' },
      h('h4', {}, 'Every test episode (click to replay)'),
      h('p', { class: 'muted small-text' }, 'green: landed; red: any other outcome. Each square opens the episode re-simulated from its seed and action log.'),
      ...rows),
  );
}

export async function mount(root, { id }) {
  let stopped = false;
  let evalTimer = null;
  let run = await api.getRun(id);
  const episodes = new Map(); // episode_idx -> {episode_return, success, metrics}
  const state = { window: 20, updates: [], sseEpisodes: 0 };

  // ---- header
  const header = h('section', { class: 'card run-header' });
  function renderHeader() {
    const frac = run.episodes_total ? run.episodes_done / run.episodes_total : 0;
    const buttons = h('div', { class: 'header-actions' });
    if (!FINAL.includes(run.status)) {
      buttons.append(h('button', { type: 'button', id: 'cancel-run', onclick: () => api.cancelRun(id).catch((e) => alert(e.message)) }, 'Cancel'));
    }
    // A storage fault (disk full, I/O error) lost nothing: the run continues from its last checkpoint.
    if (run.status === 'failed' && run.error_kind === 'storage') {
      const resume = async () => {
        try {
          run = await api.resumeRun(id);
          renderHeader();
          // The failed run's stream had ended: the resumed run gets a new one.
          source.close();
          source = subscribe();
        } catch (e) {
          alert(e.message);
        }
      };
      buttons.append(h('button', { type: 'button', id: 'resume-run', title: 'Continue from the last checkpoint, now that the disk has room', onclick: resume }, 'Resume'));
    }
    buttons.append(
      h('button', { type: 'button', id: 'edit-run', class: 'secondary', title: "Change the run's name, tags and notes", onclick: openEdit }, 'Edit'),
      h('button', {
        type: 'button',
        class: 'danger',
        id: 'delete-run',
        onclick: async () => {
          if (!window.confirm(`Delete run ${id} (${run.name})?`)) return;
          try {
            await api.deleteRun(id);
            window.location.hash = '#/';
          } catch (e) {
            alert(e.message);
          }
        },
      }, 'Delete'),
      FINAL.includes(run.status)
        ? h('a', { class: 'button', id: 'live-link', href: `./live.html?run=${id}&pilot=policy`, title: 'Fly the latest policy checkpoint in the browser; you can steer it, but the run has finished, so no advice is sent to it' }, 'Fly policy live')
        : h('a', { class: 'button', id: 'live-link', href: `./live.html?run=${id}&pilot=policy`, title: run.accepts_web_advice ? 'Fly the latest policy checkpoint in the browser and coach it: advised episodes go to the run' : 'Fly the latest policy checkpoint in the browser; this run takes no web advice' }, run.accepts_web_advice ? 'Fly & coach live' : 'Fly policy live'),
    );
    // A checkpoint's episode_idx counts the episodes trained: the 1-based number of the last.
    const ckpt = latestCheckpoint ? `latest policy checkpoint: after episode ${latestCheckpoint.episode_idx} (#${latestCheckpoint.id})` : 'no policy checkpoint yet';
    const best = bestPolicy
      ? h('span', { id: 'run-best' }, h('b', {}, 'best by validation '), `after episode ${bestPolicy.episode_idx}, ${pct(bestPolicy.validation_success_rate, 1)} (#${bestPolicy.id})`)
      : null;
    header.replaceChildren(
      ...[
      h('div', { class: 'run-title' }, h('a', { href: '#/', class: 'muted' }, '← runs'), h('h2', {}, `Run ${run.id}: ${run.name}`), statusBadge(run.status), buttons),
      h(
        'div',
        { class: 'run-meta' },
        h('span', {}, h('b', {}, 'algo '), run.algo),
        h('span', {}, h('b', {}, 'scenario '), run.scenario.toUpperCase()),
        h('span', {}, h('b', {}, 'seed '), run.seed),
        h('span', {}, h('b', {}, 'observation '), run.config?.observation ?? '—'),
        h('span', {}, h('b', {}, 'action frame '), run.config?.action_frame ?? 'world'),
        h('span', { id: 'run-perception' }, h('b', {}, 'perception '), run.config?.perception ?? 'ground-truth'),
        h('span', { id: 'run-reflection', title: 'share of the drawn transitions that MCTD3 mirrors in y (mctd3.mirror_probability)' }, h('b', {}, 'reflection '), reflectionText(run)),
        run.worker ? h('span', { id: 'run-worker', title: run.lease_expires_at ? `its claim lapses at ${formatTime(run.lease_expires_at)} unless the worker renews it` : '' }, h('b', {}, 'worker '), run.worker) : null,
        h('span', { id: 'run-progress' }, h('b', {}, 'episodes '), `${run.episodes_done}/${run.episodes_total}`),
        h('span', { class: 'progress inline' }, h('div', { class: `progress-bar status-${run.status}`, style: `width: ${(100 * frac).toFixed(1)}%` })),
        h('span', { id: 'run-advice' }, h('b', {}, 'web advice '), run.accepts_web_advice ? 'yes' : 'no',
          advice && (advice.accepted_episodes || advice.rejected_episodes)
            ? ` · ${advice.accepted_episodes} advised episode${advice.accepted_episodes === 1 ? '' : 's'} received${advice.pending_episodes ? ` (${advice.pending_episodes} not yet trained on)` : ''}${advice.rejected_episodes ? `, ${advice.rejected_episodes} rejected` : ''}`
            : ''),
        run.tags.length ? h('span', {}, run.tags.map((t) => h('span', { class: 'tag' }, t))) : null,
        h('span', { class: 'muted' }, `created ${formatTime(run.created_at)}`),
        run.finished_at ? h('span', { class: 'muted' }, `finished ${formatTime(run.finished_at)}`) : null,
        h('span', { class: 'muted' }, ckpt),
        best,
      ),
      run.notes ? h('p', { class: 'run-notes', id: 'run-notes' }, run.notes) : null,
      run.error ? h('p', { class: 'error' }, run.error) : null,
      h('details', {}, h('summary', {}, 'Training configuration (JSON)'), h('pre', { class: 'code' }, JSON.stringify(run.config, null, 2))),
      ].filter(Boolean),
    );
  }

  // ---- edit: name, tags, notes
  const editName = h('input', { type: 'text', maxlength: 200 });
  const editTags = h('input', { type: 'text', placeholder: 'comma separated' });
  const editNotes = h('textarea', { rows: 4, maxlength: 10000, placeholder: 'what this run tries, what came of it' });
  const editSave = h('button', { type: 'submit', class: 'primary', id: 'edit-save' }, 'Save');
  const editForm = h(
    'form',
    { class: 'card edit-run', id: 'edit-form', novalidate: true, hidden: true },
    h('h3', {}, 'Edit the run'),
    h('div', { class: 'grid2' }, field('name', 'Name', editName), field('tags', 'Tags', editTags)),
    field('notes', 'Notes', editNotes),
    h('div', { class: 'field-error form-error', dataset: { errorFor: '_form' }, role: 'alert' }),
    h('div', { class: 'form-actions' }, h('button', { type: 'button', class: 'secondary', onclick: () => { editForm.hidden = true; } }, 'Cancel'), editSave),
  );
  function openEdit() {
    clearErrors(editForm);
    editName.value = run.name;
    editTags.value = run.tags.join(', ');
    editNotes.value = run.notes ?? '';
    editForm.hidden = false;
    editName.focus();
  }
  editForm.addEventListener('submit', async (event) => {
    event.preventDefault();
    clearErrors(editForm);
    const changes = { name: editName.value.trim(), tags: editTags.value.split(',').map((t) => t.trim()).filter(Boolean), notes: editNotes.value };
    editSave.disabled = true;
    try {
      const updated = await api.updateRun(id, changes);
      run = { ...run, name: updated.name, tags: updated.tags, notes: updated.notes, updated_at: updated.updated_at };
      editForm.hidden = true;
      renderHeader();
    } catch (e) {
      const prefix = e.status === 401 ? 'Unauthorized: set the server token (top right). ' : '';
      const resolve = (f) => (f === 'name' ? 'name' : /^tags(\[|$)/.test(f) ? 'tags' : f === 'notes' ? 'notes' : '_form');
      showError(editForm, e.field, prefix + e.message, resolve);
    } finally {
      editSave.disabled = false;
    }
  });

  // ---- downloads: config, metrics, checkpoints
  const checkpointPick = h('select', { id: 'download-checkpoint-pick', 'aria-label': 'checkpoint to download' });
  const checkpointLink = h('a', { class: 'button small secondary', id: 'download-checkpoint', download: '' }, 'Checkpoint (.llp)');
  const setCheckpointLink = () => {
    checkpointLink.hidden = !checkpointPick.value;
    checkpointPick.hidden = !checkpointPick.value;
    if (checkpointPick.value) checkpointLink.href = downloads.checkpoint(checkpointPick.value);
  };
  let downloadPicked = false; // until the user picks one, the newest stored policy is offered
  checkpointPick.addEventListener('change', () => {
    downloadPicked = true;
    setCheckpointLink();
  });
  const fileLink = (href, text, linkId, title) => h('a', { class: 'button small secondary', href, id: linkId, title, download: '' }, text);
  const filesCard = h(
    'section',
    { class: 'card run-files', id: 'run-files' },
    h('h3', {}, 'Download'),
    fileLink(downloads.config(id), 'Config (JSON)', 'download-config', 'the stored training config; POST it back as `config` to train the same run'),
    fileLink(downloads.metricsCsv(id), 'Metrics (CSV)', 'download-csv', 'every episode, every logged metric'),
    fileLink(downloads.metricsJsonl(id), 'Metrics (W&B JSON lines)', 'download-jsonl', 'one {"_step": episode, metric: value, ...} object per line'),
    checkpointPick,
    checkpointLink,
    h('span', { class: 'muted small-text' }, 'recordings: the "json" link of each episode below'),
  );

  // ---- curves
  const slider = h('input', { type: 'range', min: 1, max: 100, value: state.window, id: 'smoothing' });
  const sliderLabel = h('span', { class: 'slider-value' }, `${state.window} episodes`);
  const summary = h('span', { class: 'muted curve-summary' });
  const curvesCard = h(
    'section',
    { class: 'card curves' },
    h('div', { class: 'card-title' }, h('h3', {}, 'Learning curves'), h('label', { class: 'slider' }, 'moving average ', slider, sliderLabel), summary),
  );
  const chartsRow = h('div', { class: 'charts-row' });
  curvesCard.append(chartsRow);
  const returnCol = h('div', { class: 'chart-col' });
  const successCol = h('div', { class: 'chart-col' });
  const distanceCol = h('div', { class: 'chart-col' });
  chartsRow.append(returnCol, successCol, distanceCol);

  // ---- recent episodes, each a replay link
  const recentBody = h('tbody');
  const recentCard = h(
    'section',
    { class: 'card recent-episodes' },
    h('div', { class: 'card-title' }, h('h3', {}, 'Latest episodes'), h('span', { class: 'muted' }, 'every training episode replays exactly from its seed and actions')),
    h('table', { class: 'episode-table' },
      h('thead', {}, h('tr', {}, ...['episode', 'outcome', 'return', 'time (s)', 'landing (cm)', 'advised steps', ''].map((t) => h('th', {}, t)))),
      recentBody),
  );
  function renderRecent(rows) {
    recentBody.replaceChildren(
      ...rows.slice(-12).reverse().map((r) => {
        const m = r.metrics ?? {};
        const d = m.landing_distance_m;
        return h('tr', { dataset: { episode: r.episode_idx } },
          h('td', { class: 'num' }, r.episode_idx + 1),
          h('td', {}, h('span', { class: `outcome ${r.success ? 'ok' : 'bad'}` }, (m.outcome ?? (r.success ? 'landed' : 'failed')).replaceAll('_', ' '))),
          h('td', { class: 'num' }, Number(r.episode_return).toFixed(1)),
          h('td', { class: 'num' }, m.time_s !== undefined ? Number(m.time_s).toFixed(2) : '—'),
          h('td', { class: 'num' }, d !== null && d !== undefined ? (100 * d).toFixed(1) : '—'),
          h('td', { class: 'num' }, m.advised_steps ?? 0),
          h('td', {}, r.recording_id
            ? [h('a', { href: `/replay/${r.recording_id}`, class: 'replay-link' }, 'replay'), ' · ', h('a', { href: downloads.recording(r.recording_id), class: 'recording-download', download: `recording-${r.recording_id}.json`, title: 'the recording: config, seed, actions, final state hash' }, 'json')]
            : '—'));
      }),
    );
  }

  const evalCard = h('section', { class: 'card evaluations' });
  // ---- any logged metric, picked from a select
  const metricSel = h('select', { id: 'metric-pick', 'aria-label': 'metric to plot' });
  const metricCol = h('div', { class: 'chart-col' });
  const metricCard = h(
    'section',
    { class: 'card metric-card', id: 'metric-card' },
    h('div', { class: 'card-title' }, h('h3', {}, 'Any logged metric'), h('label', {}, 'metric ', metricSel), h('span', { class: 'muted' }, 'raw per episode and its moving average (the slider above)')),
    h('div', { class: 'charts-row' }, metricCol),
  );
  root.append(header, editForm, filesCard, curvesCard, metricCard, recentCard, evalCard);

  let latestCheckpoint = null; // the latest periodic policy checkpoint
  let bestPolicy = null; // the policy validation kept (a checkpoint of source "validation")
  let advice = null; // advised episodes received from web users
  const refreshAdvice = () =>
    api.adviceCounts(id).then((c) => {
      advice = c;
      renderHeader();
    }, () => {});
  renderHeader();
  refreshAdvice();

  const returnChart = lineChart(returnCol, {
    title: 'Episode return',
    xLabel: 'episode',
    yLabel: 'return',
    series: [
      { label: 'return', stroke: withAlpha(PALETTE[0], 0.35), width: 1, points: true },
      { label: 'moving average', stroke: PALETTE[0], width: 2 },
    ],
  });
  const successChart = lineChart(successCol, {
    title: 'Success rate',
    xLabel: 'episode',
    yLabel: 'success rate',
    yRange: [0, 1.02],
    series: [
      { label: 'landed (0/1)', stroke: withAlpha(PALETTE[2], 0.35), width: 0, points: true },
      { label: 'moving average', stroke: PALETTE[2], width: 2 },
      { label: 'validation (no noise)', stroke: PALETTE[3], width: 0, points: true, pointSize: 7 },
    ],
  });
  const distanceChart = lineChart(distanceCol, {
    title: 'Landing distance',
    xLabel: 'episode',
    yLabel: 'cm from the LP centre',
    series: [
      { label: 'landing (cm)', stroke: withAlpha(PALETTE[1], 0.35), width: 0, points: true },
      { label: 'moving average', stroke: PALETTE[1], width: 2 },
      { label: 'validation (no noise)', stroke: PALETTE[3], width: 0, points: true, pointSize: 7 },
    ],
  });
  // Until an episode lands, the chart has no point and no scale: say why it is empty.
  const distanceEmpty = h('p', { class: 'muted chart-note', id: 'distance-empty' }, 'No landing yet: each successful training episode, and each validation with a landing, adds a point.');
  distanceChart.plotHolder.append(distanceEmpty);
  let metricChart = null;
  let metricShown = null;
  const DEFAULT_METRIC = 'mean_critic_loss';
  function drawMetric(rows) {
    const names = metricNames(rows);
    if (names.join() !== [...metricSel.options].map((o) => o.value).join()) {
      // Until one is picked, the critic's loss once it is logged.
      const keep = metricPicked ? metricSel.value : names.includes(DEFAULT_METRIC) ? DEFAULT_METRIC : names[0];
      metricSel.replaceChildren(...names.map((n) => h('option', { value: n }, n)));
      metricSel.value = names.includes(keep) ? keep : names[0];
    }
    const name = metricSel.value;
    if (name !== metricShown) {
      metricChart?.destroy();
      metricChart = lineChart(metricCol, {
        title: name,
        xLabel: 'episode',
        yLabel: name,
        series: [
          { label: name, stroke: withAlpha(PALETTE[4], 0.35), width: 1, points: true },
          { label: 'moving average', stroke: PALETTE[4], width: 2 },
        ],
      });
      metricShown = name;
      const png = h('button', { type: 'button', class: 'small secondary png' }, 'PNG');
      const chart = metricChart;
      png.addEventListener('click', async () => downloadBlob(`run-${id}-${name}.png`, await chart.png()));
      chart.frame.querySelector('figcaption').append(png);
    }
    const values = rows.map((r) => metricValues(r)[name] ?? null);
    metricChart.setData([rows.map((r) => r.episode_idx + 1), values, movingAverage(values, state.window)]);
  }
  let metricPicked = false;
  metricSel.addEventListener('change', () => {
    metricPicked = true;
    queueRedraw();
  });

  for (const b of [returnChart, successChart, distanceChart]) {
    const png = h('button', { type: 'button', class: 'small secondary png' }, 'PNG');
    png.addEventListener('click', async () => downloadBlob(`run-${id}-${b.title.toLowerCase().replaceAll(' ', '-')}.png`, await b.png()));
    b.frame.querySelector('figcaption').append(png);
  }

  function redraw() {
    const rows = [...episodes.values()].sort((a, b) => a.episode_idx - b.episode_idx);
    const xs = rows.map((r) => r.episode_idx + 1);
    const returns = rows.map((r) => r.episode_return);
    const successes = rows.map((r) => (r.success ? 1 : 0));
    returnChart.setData([xs, returns, movingAverage(returns, state.window)]);
    const validation = rows.map((r) => r.metrics?.validation_success_rate ?? null);
    successChart.setData([xs, successes, movingAverage(successes, state.window), validation]);
    // Successful landings only: a failed episode's touchdown point says nothing about precision.
    const cm = (d) => (d === null || d === undefined ? null : 100 * d);
    const distances = rows.map((r) => (r.success ? cm(r.metrics?.landing_distance_m) : null));
    const validationDistances = rows.map((r) => cm(r.metrics?.validation_landing_distance_m));
    distanceChart.setData([xs, distances, movingAverage(distances, state.window), validationDistances]);
    distanceEmpty.hidden = [...distances, ...validationDistances].some((d) => d !== null);
    drawMetric(rows);
    const last = rows.slice(-20);
    const rate = last.length ? last.filter((r) => r.success).length / last.length : null;
    const outcomes = {};
    for (const r of last) {
      const o = r.metrics?.outcome ?? (r.success ? 'landed' : 'failed');
      outcomes[o] = (outcomes[o] ?? 0) + 1;
    }
    const outcomeText = Object.entries(outcomes).map(([k, v]) => `${k.replaceAll('_', ' ')} ${v}`).join(', ');
    summary.textContent = rows.length ? `${rows.length} episodes · last ${last.length}: success ${pct(rate)} (${outcomeText})` : 'no episodes yet';
    renderRecent(rows);
    state.updates.push(rows.length);
  }
  let redrawQueued = false;
  const queueRedraw = () => {
    if (redrawQueued) return;
    redrawQueued = true;
    requestAnimationFrame(() => {
      redrawQueued = false;
      if (!stopped) redraw();
    });
  };
  slider.addEventListener('input', () => {
    state.window = Number(slider.value);
    sliderLabel.textContent = `${state.window} episode${state.window === 1 ? '' : 's'}`;
    redraw();
  });

  // Stored episodes are fetched once the stream's `snapshot` has arrived: the server
  // subscribes before it sends the snapshot, so no episode falls between the two.
  // Every (re)connection sends a snapshot, which also fills any gap after a reconnect.
  // Both sources are merged by episode index.
  async function syncEpisodes() {
    try {
      for (const row of await api.allEpisodes(id)) if (!episodes.has(row.episode_idx)) episodes.set(row.episode_idx, row);
    } catch {
      return;
    }
    if (!stopped) queueRedraw();
  }
  let snapshots = 0;
  const subscribe = () => runEvents(id, {
    snapshot: (r) => {
      run = r;
      snapshots += 1;
      renderHeader();
      syncEpisodes();
    },
    episode: (ev) => {
      const m = ev.metrics;
      state.sseEpisodes += 1;
      episodes.set(m.episode_idx, { episode_idx: m.episode_idx, episode_return: m.episode_return, success: m.success, metrics: m, recording_id: ev.recording_id ?? null });
      run.episodes_done = Math.max(run.episodes_done, m.episode_idx + 1);
      renderHeader();
      queueRedraw();
    },
    checkpoint: (ev) => {
      latestCheckpoint = { id: ev.checkpoint_id, episode_idx: ev.episode_idx };
      renderHeader();
      refreshCheckpoints();
      refreshAdvice();
    },
    best_policy: () => refreshCheckpoints(),
    status: async (ev) => {
      run.status = ev.status;
      run.error = ev.error;
      renderHeader();
      // The stored run says more than the event: its timestamps, and the worker that took it.
      run = await api.getRun(id);
      renderHeader();
      if (FINAL.includes(ev.status)) syncEpisodes();
    },
  });
  let source = subscribe();
  window.dashboard = { page: 'run', runId: id, state, episodes, charts: { returnChart, successChart, distanceChart }, metricChart: () => metricChart, events: () => source };

  redraw();
  // A browser without working SSE still gets the stored curve.
  setTimeout(() => {
    if (!snapshots && !stopped) syncEpisodes();
  }, 3000);

  // ---- evaluations
  const speeds = h('input', { type: 'text', value: '0, 0.2, 0.5, 1.0' });
  // A named benchmark suite (sim/src/suites.rs) instead of the speeds.
  const suiteSel = h(
    'select',
    { id: 'eval-suite', title: 'paper: the four VI-C speeds; hard: a turn, weaving, stop-and-go, 1.5 m/s, reversing, gusts to 1.2 m/s, 150 ms latency' },
    h('option', { value: '' }, 'speeds below'),
    h('option', { value: 'paper' }, 'paper suite'),
    h('option', { value: 'hard' }, 'hard suite'),
  );
  suiteSel.addEventListener('change', () => {
    speeds.disabled = suiteSel.value !== '';
  });
  // Where the policy's state comes from in the tests: the run's own perception unless chosen.
  const perceptionSel = h(
    'select',
    { id: 'eval-perception', title: 'A policy may be tested with another perception than it was trained with; the report says so' },
    h('option', { value: '' }, `as trained (${run.config?.perception ?? 'ground-truth'})`),
    h('option', { value: 'ground-truth' }, 'ground-truth'),
    h('option', { value: 'vision' }, 'vision'),
  );
  const trials = h('input', { type: 'number', value: 100, step: 1 });
  const evalSeed = h('input', { type: 'number', value: 0, step: 1 });
  const checkpointSel = h('select', {}, h('option', { value: '' }, 'latest'));
  const startButton = h('button', { type: 'submit', class: 'primary' }, 'Start evaluation');
  const evalForm = h(
    'form',
    { class: 'eval-form', id: 'eval-form', novalidate: true },
    field('suite', 'Test conditions', suiteSel),
    field('speeds', 'Test speeds (m/s)', speeds),
    field('perception', 'Perception', perceptionSel),
    field('trials', 'Trials per condition', trials),
    field('seed', 'Seed', evalSeed),
    field('checkpoint', 'Checkpoint', checkpointSel),
    h('div', { class: 'form-actions' }, startButton),
    h('div', { class: 'field-error form-error', dataset: { errorFor: '_form' }, role: 'alert' }),
  );
  const evalList = h('div', { class: 'eval-list' });
  const reportHolder = h('div', { class: 'report', id: 'report' });
  evalCard.append(h('h3', {}, 'Evaluations (VI-C test protocol)'), h('div', { class: 'eval-top' }, evalForm, evalList), reportHolder);
  let shownEval = null;
  let checkpointPicked = false; // until the user picks one, the default follows the best policy
  checkpointSel.addEventListener('change', () => {
    checkpointPicked = true;
  });

  async function refreshCheckpoints() {
    try {
      const list = await api.checkpoints(id);
      const periodic = list.filter((c) => c.source !== 'validation');
      const kept = list.filter((c) => c.source === 'validation');
      if (periodic.length) latestCheckpoint = periodic[periodic.length - 1];
      bestPolicy = kept.length ? kept[kept.length - 1] : null;
      const label = (c) =>
        c.source === 'validation' ? `episode ${c.episode_idx}, validation ${pct(c.validation_success_rate, 1)} (#${c.id})` : `episode ${c.episode_idx} (#${c.id})`;
      const current = checkpointSel.value;
      // The best policy by validation comes first and is the default (what the paper
      // evaluates); then the latest periodic one, then every stored policy.
      checkpointSel.replaceChildren(
        ...(bestPolicy ? [h('option', { value: bestPolicy.id }, `best by validation (${label(bestPolicy)})`)] : []),
        h('option', { value: '' }, 'latest'),
        // every stored policy, the earlier bests included
        ...list.map((c) => h('option', { value: c.id }, label(c))),
      );
      checkpointSel.value = checkpointPicked ? current : bestPolicy ? String(bestPolicy.id) : '';
      const picked = checkpointPick.value;
      checkpointPick.replaceChildren(...[...list].reverse().map((c) => h('option', { value: c.id }, c.source === 'validation' ? `best by validation: ${label(c)}` : label(c))));
      if (downloadPicked && list.some((c) => String(c.id) === picked)) checkpointPick.value = picked;
      setCheckpointLink();
      renderHeader();
    } catch {
      /* the run may have been deleted */
    }
  }
  await refreshCheckpoints();

  evalForm.addEventListener('submit', async (event) => {
    event.preventDefault();
    clearErrors(evalForm);
    const speedList = speeds.value.split(/[\s,;]+/).filter(Boolean).map(Number);
    const body = suiteSel.value ? { suite: suiteSel.value } : { speeds_mps: speedList };
    if (perceptionSel.value) body.perception = perceptionSel.value;
    if (trials.value.trim() !== '') body.trials = Number(trials.value);
    if (evalSeed.value.trim() !== '') body.seed = exactInteger(evalSeed.value);
    if (checkpointSel.value) body.checkpoint_id = Number(checkpointSel.value);
    startButton.disabled = true;
    try {
      const row = await api.startEvaluation(id, body);
      shownEval = row.id;
      await refreshEvaluations();
    } catch (e) {
      const resolve = (f) => (f.startsWith('speeds_mps') ? 'speeds' : f === 'suite' ? 'suite' : f === 'trials' ? 'trials' : f === 'seed' ? 'seed' : f === 'checkpoint_id' ? 'checkpoint' : f === 'perception' ? 'perception' : '_form');
      showError(evalForm, e.field, e.message, resolve);
    } finally {
      startButton.disabled = false;
    }
  });

  let shownKey = null;
  async function refreshEvaluations() {
    if (stopped) return;
    clearTimeout(evalTimer);
    let list = [];
    try {
      list = await api.evaluations(id);
    } catch {
      return;
    }
    if (stopped) return;
    list.sort((a, b) => b.id - a.id);
    if (shownEval === null && list.length) shownEval = (list.find((e) => e.status === 'completed') ?? list[0]).id;
    evalList.replaceChildren(
      list.length
        ? h(
            'table',
            { class: 'eval-table' },
            h('thead', {}, h('tr', {}, ...['#', 'status', 'checkpoint', 'conditions', 'trials', 'seed', 'mean success', 'created'].map((t) => h('th', {}, t)))),
            h(
              'tbody',
              {},
              list.map((e) =>
                h(
                  'tr',
                  { class: e.id === shownEval ? 'selected' : '', dataset: { evalId: e.id, status: e.status }, onclick: () => { shownEval = e.id; refreshEvaluations(); } },
                  h('td', { class: 'num' }, e.id),
                  h('td', {}, statusBadge(e.status)),
                  h('td', {}, e.settings?.checkpoint_episode !== undefined ? `ep. ${e.settings.checkpoint_episode}${e.settings.checkpoint_source === 'validation' ? ' (best)' : ''}` : '—'),
                  h('td', {}, `${e.settings?.suite ? `suite ${e.settings.suite}` : `${(e.settings?.speeds_mps ?? []).map((v) => Number(v.toPrecision(6))).join(', ')} m/s`}${e.settings?.perception ? ` · ${e.settings.perception}` : ''}`),
                  h('td', { class: 'num' }, e.settings?.trials ?? '—'),
                  h('td', { class: 'num' }, e.settings?.seed ?? '—'),
                  h('td', { class: 'num' }, e.report ? pct(e.report.mean_success_rate, 1) : '—'),
                  h('td', { class: 'muted small-text' }, formatTime(e.created_at)),
                ),
              ),
            ),
          )
        : h('p', { class: 'muted' }, 'No evaluation yet. Each evaluation runs the latest (or the chosen) policy checkpoint at constant UGV speeds.'),
    );
    const shown = list.find((e) => e.id === shownEval);
    const key = shown ? `${shown.id}:${shown.status}` : null;
    if (key !== shownKey) {
      shownKey = key;
      reportHolder.replaceChildren();
      if (shown?.report) {
        renderReport(reportHolder, shown, `run-${id}-eval-${shown.id}`, run);
        renderTrialStrips(reportHolder, shown);
      }
      else if (shown?.error) reportHolder.append(h('p', { class: 'error' }, `Evaluation ${shown.id} failed: ${shown.error}`));
      else if (shown) reportHolder.append(h('p', { class: 'muted' }, `Evaluation ${shown.id} is ${shown.status}…`));
    }
    if (list.some((e) => !FINAL.includes(e.status))) evalTimer = setTimeout(refreshEvaluations, EVAL_POLL_MS);
  }
  await refreshEvaluations();

  return () => {
    stopped = true;
    source.close();
    clearTimeout(evalTimer);
    returnChart.destroy();
    successChart.destroy();
    distanceChart.destroy();
    metricChart?.destroy();
  };
}
