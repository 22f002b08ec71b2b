// Studies: `#/studies` lists them and launches a new one (the paper's matrix or any
// algorithms x scenarios x seeds, with an optional grid sweep over one config field);
// `#/studies/ID` follows one: its progress, every cell's run and test, and its report
// (the server's self-contained HTML, shown in a sandboxed frame and refreshed as cells
// are tested), with downloads and a link comparing its groups' learning curves.

import { api, ApiError } from './api.js';
import { clearErrors, field, showError } from './forms.js';
import { formatTime, h, pct, statusBadge } from './util.js';

const POLL_MS = 3000;
const ALGOS = ['td3', 'td3-acoach', 'mctd3', 'lcs'];
const SCENARIOS = ['a', 'b'];

function progressText(s) {
  return `${s.cells_tested} of ${s.cells_total} tested · ${s.cells_trained} trained${s.cells_failed ? ` · ${s.cells_failed} failed` : ''}`;
}

function progressBar(s) {
  const frac = s.cells_total ? (s.cells_tested + s.cells_failed) / s.cells_total : 0;
  return h('div', { class: 'progress' }, h('div', { class: `progress-bar status-${s.status}`, style: `width: ${(100 * frac).toFixed(1)}%` }));
}

// ---- the list and the launch form

function checkboxes(name, values, checked) {
  return h('div', { class: 'checks', id: `f-${name}` }, values.map((v) => h('label', {}, h('input', { type: 'checkbox', name, value: v, checked: checked.includes(v) }), ` ${v}`)));
}

function launchForm(onCreated) {
  const name = h('input', { type: 'text', value: 'paper', maxlength: 200 });
  const algos = checkboxes('algos', ALGOS, ALGOS);
  const scenarios = checkboxes('scenarios', SCENARIOS, SCENARIOS);
  const seeds = h('input', { type: 'number', min: 1, max: 100, value: 10 });
  const episodes = h('input', { type: 'number', min: 1, value: 400 });
  const trials = h('input', { type: 'number', min: 1, max: 1000, value: 100 });
  const speeds = h('input', { type: 'text', value: '0, 0.2, 0.5, 1.0' });
  const perception = h('select', {}, h('option', { value: 'ground-truth' }, 'ground-truth'), h('option', { value: 'vision' }, 'vision'));
  const policy = h('select', {}, h('option', { value: 'best' }, 'best by validation'), h('option', { value: 'last' }, 'last'));
  const sweepField = h('input', { type: 'text', placeholder: 'td3.actor_lr', size: 18 });
  const sweepValues = h('input', { type: 'text', placeholder: '0.001, 0.0003', size: 18 });
  const submit = h('button', { type: 'submit' }, 'Launch study');
  const form = h(
    'form',
    { class: 'card study-form', id: 'study-form', novalidate: true },
    h('h3', {}, 'New study'),
    h('p', { class: 'muted' }, 'Defaults: the paper\u2019s matrix (VI-B, VI-C). Every run is queued at once and trained by the job runner, one per core; each policy is then tested.'),
    field('name', 'Name', name),
    field('algos', 'Algorithms', algos),
    field('scenarios', 'Scenarios', scenarios),
    field('seeds', 'Seeds', seeds),
    field('episodes', 'Episodes', episodes),
    field('perception', 'Perception', perception),
    field('speeds_mps', 'Test speeds (m/s)', speeds),
    field('trials', 'Trials per speed', trials),
    field('policy', 'Tested policy', policy),
    field('sweep_field', 'Sweep: config field', sweepField, 'optional, a dotted path'),
    field('sweep_values', 'Sweep: values', sweepValues, 'comma-separated'),
    h('div', { class: 'form-error error', dataset: { errorFor: '_form' }, role: 'alert' }),
    h('div', { class: 'form-actions' }, submit),
  );
  const picked = (box) => [...box.querySelectorAll('input:checked')].map((i) => i.value);
  const numbers = (text) => text.split(',').map((s) => s.trim()).filter(Boolean).map(Number);
  const resolve = (f) => {
    if (f.startsWith('tests.speeds_mps')) return 'speeds_mps';
    if (f.startsWith('tests.')) return f.slice(6).replace(/\[.*$/, '');
    if (f.startsWith('sweep') || f.startsWith('config.')) return 'sweep_values';
    return f.replace(/\[.*$/, '');
  };
  form.addEventListener('submit', async (e) => {
    e.preventDefault();
    clearErrors(form);
    const body = {
      name: name.value,
      algos: picked(algos),
      scenarios: picked(scenarios),
      seeds: Number(seeds.value),
      episodes: Number(episodes.value),
      config: perception.value === 'vision' ? { perception: 'vision' } : {},
      tests: { speeds_mps: numbers(speeds.value), trials: Number(trials.value), policy: policy.value },
    };
    if (sweepField.value.trim()) {
      const values = sweepValues.value.split(',').map((s) => s.trim()).filter(Boolean).map((s) => (Number.isNaN(Number(s)) ? s : Number(s)));
      body.sweep = { grid: { [sweepField.value.trim()]: values } };
    }
    submit.disabled = true;
    try {
      const study = await api.createStudy(body);
      onCreated(study);
    } catch (err) {
      if (err instanceof ApiError) showError(form, err.field, err.message, resolve);
      else showError(form, null, err.message, resolve);
    } finally {
      submit.disabled = false;
    }
  });
  return form;
}

async function mountList(root) {
  let stopped = false;
  let timer = null;
  const tbody = h('tbody');
  const table = h(
    'table',
    { class: 'runs-table', id: 'studies-table' },
    h('thead', {}, h('tr', {}, ['ID', 'Name', 'Status', 'Progress', '', 'Created', 'Finished'].map((t) => h('th', {}, t)))),
    tbody,
  );
  root.append(
    h('div', { class: 'runs-layout' },
      h('section', { class: 'card' }, h('h2', {}, 'Studies'), table),
      launchForm((study) => {
        window.location.hash = `#/studies/${study.id}`;
      })),
  );
  async function refresh() {
    const studies = await api.listStudies();
    tbody.replaceChildren(
      ...(studies.length
        ? studies.map((s) =>
            h('tr', { dataset: { id: s.id } },
              h('td', {}, s.id),
              h('td', {}, h('a', { href: `#/studies/${s.id}` }, s.name)),
              h('td', {}, statusBadge(s.status)),
              h('td', {}, progressBar(s)),
              h('td', { class: 'muted' }, progressText(s)),
              h('td', {}, formatTime(s.created_at)),
              h('td', {}, s.finished_at ? formatTime(s.finished_at) : '—')))
        : [h('tr', {}, h('td', { class: 'empty muted', colspan: 7 }, 'No study yet: launch one with the form.'))]),
    );
    if (!stopped && studies.some((s) => s.status === 'running')) timer = setTimeout(refresh, POLL_MS);
  }
  await refresh();
  return () => {
    stopped = true;
    clearTimeout(timer);
  };
}

// ---- one study

/** The compare page's groups of a study: one per algorithm, scenario and variant, labelled so. */
export function compareGroups(cells) {
  const groups = new Map();
  for (const c of cells) {
    if (c.run_id === null) continue;
    const label = [c.algo, (c.scenario ?? '').toUpperCase(), c.variant].filter(Boolean).join(' ').replace(/[;=,]/g, ' ');
    if (!groups.has(label)) groups.set(label, []);
    groups.get(label).push(c.run_id);
  }
  return [...groups].slice(0, 10).map(([label, ids]) => `${label}=${ids.slice(0, 50).join(',')}`).join(';');
}

async function mountStudy(root, id) {
  let stopped = false;
  let timer = null;
  let study = await api.getStudy(id);
  const title = h('h2', {}, `Study ${id}: `, study.name);
  const status = h('span', { id: 'study-status' });
  const progress = h('span', { class: 'muted', id: 'study-progress' });
  const actions = h('div', { class: 'study-actions' });
  const tbody = h('tbody');
  const cellsTable = h(
    'table',
    { class: 'runs-table', id: 'study-cells' },
    h('thead', {}, h('tr', {}, ['#', 'Algo', 'Scen.', 'Variant', 'Seed', 'Run', 'Training', 'Test', 'Mean success'].map((t) => h('th', {}, t)))),
    tbody,
  );
  const frame = h('iframe', { id: 'study-report', class: 'study-report', title: 'study report', sandbox: '', src: `/api/studies/${id}/report.html` });
  const downloads = h(
    'div',
    { class: 'downloads' },
    h('a', { class: 'button small secondary', href: `/api/studies/${id}/report.html?download=true` }, 'HTML'),
    h('a', { class: 'button small secondary', href: `/api/studies/${id}/report.md` }, 'Markdown'),
    h('a', { class: 'button small secondary', href: `/api/studies/${id}/report`, target: '_blank', rel: 'noopener' }, 'JSON'),
  );
  const compareLink = h('a', { id: 'study-compare' }, 'Compare learning curves');
  root.append(
    h('section', { class: 'card' },
      h('div', { class: 'card-title' }, title, status, progress, actions),
      h('p', { class: 'muted' }, 'Share this page\u2019s address; the study goes on when it is closed, and after a server restart.'),
      cellsTable),
    h('section', { class: 'card' },
      h('div', { class: 'card-title' }, h('h3', {}, 'Report'), downloads, compareLink),
      frame),
  );
  let testedShown = study.cells_tested;

  function renderActions() {
    actions.replaceChildren();
    if (study.status === 'running') {
      actions.append(h('button', { type: 'button', class: 'small danger', id: 'study-cancel', onclick: async () => {
        if (!window.confirm(`Cancel study ${id}? Its unfinished runs are cancelled.`)) return;
        study = await api.cancelStudy(id);
        await refresh();
      } }, 'Cancel'));
    } else {
      actions.append(h('button', { type: 'button', class: 'small danger', id: 'study-delete', onclick: async () => {
        if (!window.confirm(`Delete study ${id} and its ${study.cells_total} runs?`)) return;
        await api.deleteStudy(id, false);
        window.location.hash = '#/studies';
      } }, 'Delete with its runs'));
    }
  }

  async function refresh() {
    const [fresh, cells] = await Promise.all([api.getStudy(id), api.studyCells(id)]);
    study = fresh;
    status.replaceChildren(statusBadge(study.status));
    progress.textContent = progressText(study);
    renderActions();
    compareLink.href = `#/compare?groups=${encodeURIComponent(compareGroups(cells))}`;
    tbody.replaceChildren(
      ...cells.map((c) =>
        h('tr', { dataset: { cell: c.cell_idx } },
          h('td', {}, c.cell_idx),
          h('td', {}, c.algo ?? '—'),
          h('td', {}, (c.scenario ?? '—').toUpperCase()),
          h('td', { class: 'muted' }, c.variant || '—'),
          h('td', {}, c.seed ?? '—'),
          h('td', {}, c.run_id === null ? 'deleted' : h('a', { href: `#/runs/${c.run_id}` }, `#${c.run_id}`)),
          h('td', {}, c.run_status ? [statusBadge(c.run_status), ` ${c.episodes_done}/${c.episodes_total}`] : '—'),
          h('td', {}, c.evaluation_status ? statusBadge(c.evaluation_status) : h('span', { class: 'muted' }, 'after training')),
          h('td', { class: 'num' }, pct(c.mean_success_rate, 1)))),
    );
    if (study.cells_tested !== testedShown) {
      testedShown = study.cells_tested;
      frame.setAttribute('src', `/api/studies/${id}/report.html`); // the same address: a reload
    }
    if (!stopped && study.status === 'running') timer = setTimeout(refresh, POLL_MS);
  }
  await refresh();
  return () => {
    stopped = true;
    clearTimeout(timer);
  };
}

export async function mount(root, params) {
  if (params.id !== undefined) return mountStudy(root, params.id);
  return mountList(root);
}
