// The runs page: the table of runs (polled every 2 s), its filters, and the
// launch form covering the whole training configuration.

import { api, exactInteger } from './api.js';
import { clearErrors, field, showError } from './forms.js';
import { formatTime, h, pct, statusBadge } from './util.js';

const POLL_MS = 2000;
const SUCCESS_WINDOW = 20;
const STATUSES = ['queued', 'running', 'completed', 'failed', 'cancelled', 'interrupted'];
const ALGOS = [
  ['lcs', 'LCS'],
  ['mctd3', 'MCTD3'],
  ['td3-acoach', 'TD3+ACOACH'],
  ['td3', 'TD3'],
];
const SCENARIOS = [
  ['b', 'B: curved'],
  ['a', 'A: straight'],
];
const OBSERVATIONS = [
  ['previous_action', 'previous_action (6-D state + last action)'],
  ['paper', 'paper (6-D state)'],
];
const ACTION_FRAMES = [
  ['platform', 'platform (command relative to the LP)'],
  ['world', 'world (the paper)'],
];
const PERCEPTIONS = [
  ['ground-truth', 'ground-truth (the exact state)'],
  ['vision', 'vision (camera and Landing Vision System)'],
];
const ADVANCED_SECTIONS = ['td3', 'mctd3', 'acoach', 'validation', 'vision', 'sim'];

function select(options, value) {
  const el = h('select', {});
  for (const [v, label] of options) el.append(h('option', { value: v, selected: v === value }, label));
  return el;
}

/** Success rate over the last 20 episodes of each run, refetched only when a run has new episodes. */
const successCache = new Map();

async function latestSuccess(run) {
  if (run.episodes_done === 0) return null;
  // Servers that compute it send it with the run; older ones need the episodes.
  if (run.recent_success_rate !== undefined) return run.recent_success_rate;
  const cached = successCache.get(run.id);
  if (cached && cached.done === run.episodes_done) return cached.rate;
  const offset = Math.max(0, run.episodes_done - SUCCESS_WINDOW);
  const episodes = await api.episodes(run.id, offset, SUCCESS_WINDOW);
  const rate = episodes.length ? episodes.filter((e) => e.success).length / episodes.length : null;
  successCache.set(run.id, { done: run.episodes_done, rate, n: episodes.length });
  return rate;
}

function progressCell(run) {
  const frac = run.episodes_total ? run.episodes_done / run.episodes_total : 0;
  return h(
    'td',
    { class: 'progress-cell' },
    h('div', { class: 'progress' }, h('div', { class: `progress-bar status-${run.status}`, style: `width: ${(100 * frac).toFixed(1)}%` })),
    h('span', { class: 'progress-text' }, `${run.episodes_done}/${run.episodes_total}`),
  );
}

export async function mount(root, params) {
  let stopped = false;
  let timer = null;
  const filters = { status: params.status ?? '', algo: params.algo ?? '', scenario: params.scenario ?? '', tag: params.tag ?? '', q: params.q ?? '' };

  // ---- filters + table
  const filterBar = h('form', { class: 'filters', onsubmit: (e) => e.preventDefault() });
  const statusSel = select([['', 'any status'], ...STATUSES.map((s) => [s, s])], filters.status);
  const algoSel = select([['', 'any algorithm'], ...ALGOS.map(([v]) => [v, v])], filters.algo);
  const scenarioSel = select([['', 'any scenario'], ...SCENARIOS.map(([v]) => [v, `scenario ${v.toUpperCase()}`])], filters.scenario);
  const tagInput = h('input', { type: 'search', placeholder: 'tag', value: filters.tag, size: 8, id: 'filter-tag', 'aria-label': 'runs with this tag' });
  const searchInput = h('input', { type: 'search', placeholder: 'name or notes', value: filters.q, size: 15, id: 'filter-q', 'aria-label': 'search the names and notes of runs' });
  statusSel.name = 'status';
  algoSel.name = 'algo';
  scenarioSel.name = 'scenario';
  tagInput.name = 'tag';
  searchInput.name = 'q';
  const onFilter = () => {
    Object.assign(filters, { status: statusSel.value, algo: algoSel.value, scenario: scenarioSel.value, tag: tagInput.value.trim(), q: searchInput.value.trim().slice(0, 200) });
    // The filters live in the address (#/?q=gusts&tag=sweep), so a filtered list can be
    // bookmarked, shared and reloaded; replaceState does not fire hashchange.
    const query = new URLSearchParams(Object.entries(filters).filter(([, v]) => v)).toString();
    window.history.replaceState(null, '', query ? `#/?${query}` : '#/');
    refresh();
  };
  for (const el of [statusSel, algoSel, scenarioSel]) el.addEventListener('change', onFilter);
  tagInput.addEventListener('input', onFilter);
  searchInput.addEventListener('input', onFilter);
  const counter = h('span', { class: 'muted count' });
  const compareSelected = h('button', { type: 'button', class: 'secondary', disabled: true }, 'Compare selected');
  filterBar.append(h('span', { class: 'filters-title' }, 'Filter'), searchInput, statusSel, algoSel, scenarioSel, tagInput, counter, h('span', { class: 'spacer' }), compareSelected);

  const tbody = h('tbody', {});
  const table = h(
    'table',
    { class: 'runs-table', id: 'runs-table' },
    h(
      'thead',
      {},
      h('tr', {}, ...['', 'ID', 'Name', 'Status', 'Algo', 'Scen.', 'Seed', 'Tags', 'Progress', 'Success', 'Created', ''].map((t) => h('th', t === 'Success' ? { title: 'success rate over the last 20 episodes' } : {}, t))),
    ),
    tbody,
  );
  const listError = h('p', { class: 'error', hidden: true });
  const selected = new Set();
  compareSelected.addEventListener('click', () => {
    window.location.hash = `#/compare?runs=${[...selected].join(',')}`;
  });

  const listSection = h('section', { class: 'card runs-list' }, h('h2', {}, 'Runs'), filterBar, listError, h('div', { class: 'table-wrap' }, table));

  // ---- launch form
  const form = buildLaunchForm(() => refresh());
  const layout = h('div', { class: 'runs-layout' }, listSection, form.element);
  root.append(layout);

  function actions(run) {
    const cell = h('td', { class: 'actions' });
    if (!['completed', 'failed', 'cancelled', 'interrupted'].includes(run.status)) {
      cell.append(
        h('button', {
          type: 'button',
          class: 'small',
          dataset: { action: 'cancel' },
          onclick: async () => {
            try {
              await api.cancelRun(run.id);
            } catch (e) {
              alert(e.message);
            }
            refresh();
          },
        }, 'Cancel'),
      );
    }
    cell.append(
      h('button', {
        type: 'button',
        class: 'small danger',
        dataset: { action: 'delete' },
        onclick: async () => {
          if (!window.confirm(`Delete run ${run.id} (${run.name}) with its episodes, checkpoints and evaluations?`)) return;
          try {
            await api.deleteRun(run.id);
          } catch (e) {
            alert(e.message);
          }
          refresh();
        },
      }, 'Delete'),
    );
    return cell;
  }

  async function refresh() {
    if (stopped) return;
    clearTimeout(timer);
    try {
      const page = await api.listRuns(filters);
      const rates = await Promise.all(page.runs.map((r) => latestSuccess(r).catch(() => null)));
      if (stopped) return;
      listError.hidden = true;
      counter.textContent = `${page.runs.length} of ${page.total}`;
      tbody.replaceChildren(
        ...page.runs.map((run, i) => {
          const box = h('input', { type: 'checkbox', checked: selected.has(run.id), 'aria-label': `select run ${run.id}` });
          box.addEventListener('change', () => {
            if (box.checked) selected.add(run.id);
            else selected.delete(run.id);
            compareSelected.disabled = selected.size === 0;
          });
          return h(
            'tr',
            { dataset: { runId: run.id, status: run.status } },
            h('td', {}, box),
            h('td', { class: 'num' }, run.id),
            h('td', { class: 'name', title: run.notes ? `${run.name}\n\n${run.notes}` : run.name }, h('a', { href: `#/runs/${run.id}` }, run.name)),
            h('td', {}, statusBadge(run.status), run.error ? h('span', { class: 'error-mark', title: run.error }, ' ⚠') : null),
            h('td', {}, run.algo),
            h('td', {}, run.scenario.toUpperCase()),
            h('td', { class: 'num seed', title: `seed ${run.seed}` }, run.seed),
            h('td', { class: 'tags' }, run.tags.map((t) => h('span', { class: 'tag', title: `show the runs tagged ${t}`, onclick: () => { tagInput.value = t; onFilter(); } }, t))),
            progressCell(run),
            h('td', { class: 'num success-cell' }, rates[i] === null ? '—' : pct(rates[i])),
            h('td', { class: 'muted small-text nowrap', title: run.created_at }, formatTime(run.created_at).slice(5, 16)),
            actions(run),
          );
        }),
      );
      if (page.runs.length === 0) tbody.append(h('tr', {}, h('td', { colspan: 12, class: 'muted empty' }, filters.q || filters.tag || filters.status || filters.algo || filters.scenario ? 'No run matches these filters.' : 'No runs yet: launch one with the form.')));
    } catch (e) {
      listError.hidden = false;
      listError.textContent = `Cannot list runs: ${e.message}`;
    }
    if (!stopped) timer = setTimeout(refresh, POLL_MS);
  }

  refresh();
  return () => {
    stopped = true;
    clearTimeout(timer);
  };
}

const MAX_EPISODES = 1_000_000; // TrainConfig::validate's bound
const MAX_SEED = 2n ** 64n - 1n; // a u64
const MAX_NAME_LEN = 200; // the server's bounds on a run's name and tags
const MAX_TAGS = 20;
const MAX_TAG_LEN = 64;

/** The launch form's own fields checked before sending, all at once, in words for people:
 * `[fieldKey, message]` for each problem. The server checks again (and the advanced JSON). */
export function checkLaunchFields({ episodes, seed, name, tags }) {
  const problems = [];
  const whole = (text) => /^\d+$/.test(text.trim());
  const e = episodes.trim();
  if (e !== '' && (!whole(e) || Number(e) < 1 || Number(e) > MAX_EPISODES)) {
    problems.push(['episodes', `Episodes must be a whole number from 1 to ${MAX_EPISODES.toLocaleString('en')} (got ${e}).`]);
  }
  const s = seed.trim();
  if (s !== '' && (!whole(s) || BigInt(s) > MAX_SEED)) {
    problems.push(['seed', `The seed must be a whole number from 0 to ${MAX_SEED} (got ${s}).`]);
  }
  if (name.trim().length > MAX_NAME_LEN) problems.push(['name', `The name can have at most ${MAX_NAME_LEN} characters (it has ${name.trim().length}).`]);
  const list = tags.split(',').map((t) => t.trim()).filter(Boolean);
  const long = list.filter((t) => t.length > MAX_TAG_LEN);
  if (list.length > MAX_TAGS) problems.push(['tags', `At most ${MAX_TAGS} tags (there are ${list.length}).`]);
  else if (long.length) problems.push(['tags', `A tag can have at most ${MAX_TAG_LEN} characters: ${long.map((t) => `"${t.slice(0, 20)}…"`).join(', ')}.`]);
  return problems;
}

/** The launch form; on success it opens the new run's page. */
function buildLaunchForm(onLaunched) {
  const name = h('input', { type: 'text', placeholder: 'default: <algo> scenario <s> seed <n>', maxlength: 200 });
  const algo = select(ALGOS, 'lcs');
  const scenario = select(SCENARIOS, 'b');
  const episodes = h('input', { type: 'number', value: 400, step: 1 });
  const seed = h('input', { type: 'number', value: 0, step: 1 });
  const observation = select(OBSERVATIONS, 'previous_action');
  const actionFrame = select(ACTION_FRAMES, 'platform');
  const perception = select(PERCEPTIONS, 'ground-truth');
  perception.id = 'launch-perception';
  const tags = h('input', { type: 'text', placeholder: 'comma separated, e.g. sweep-1, baseline' });
  const advice = h('input', { type: 'checkbox' });
  const advanced = h('textarea', { rows: 14, spellcheck: 'false', class: 'code' });
  const resetAdvanced = h('button', { type: 'button', class: 'small secondary' }, 'Reset to defaults');
  const insertSim = h('button', { type: 'button', class: 'small secondary', title: "Put the chosen scenario's simulator config into `sim` to edit it" }, "Edit the scenario's sim config");
  const submit = h('button', { type: 'submit', class: 'primary' }, 'Launch run');
  const formError = h('div', { class: 'field-error form-error', dataset: { errorFor: '_form' }, role: 'alert' });

  let defaults = null;
  let scenarioSims = {};
  const setAdvancedDefaults = () => {
    if (!defaults) return;
    const sections = {};
    for (const k of ADVANCED_SECTIONS) sections[k] = defaults[k] ?? null;
    advanced.value = JSON.stringify(sections, null, 2);
  };
  resetAdvanced.addEventListener('click', setAdvancedDefaults);
  insertSim.addEventListener('click', () => {
    let sections = {};
    try {
      sections = JSON.parse(advanced.value || '{}');
    } catch {
      sections = {};
    }
    sections.sim = scenarioSims[scenario.value] ?? null;
    advanced.value = JSON.stringify(sections, null, 2);
  });
  api
    .defaultConfig()
    .then((d) => {
      defaults = d.train;
      scenarioSims = { a: d.scenario_a, b: d.scenario_b };
      episodes.value = defaults.episodes;
      seed.value = defaults.seed;
      algo.value = defaults.algo;
      scenario.value = defaults.scenario;
      observation.value = defaults.observation;
      actionFrame.value = defaults.action_frame;
      perception.value = defaults.perception;
      setAdvancedDefaults();
    })
    .catch((e) => {
      formError.textContent = `Cannot load the default configuration: ${e.message}`;
    });

  const form = h(
    'form',
    { class: 'card launch', id: 'launch-form', novalidate: true },
    h('h2', {}, 'Launch a training run'),
    h(
      'div',
      { class: 'grid2' },
      field('algo', 'Algorithm', algo),
      field('episodes', 'Episodes', episodes),
      field('scenario', 'Scenario', scenario),
      field('seed', 'Seed', seed),
    ),
    field('observation', 'Observation', observation),
    field('action_frame', 'Action frame', actionFrame),
    field('perception', 'Perception', perception),
    field('name', 'Name', name),
    field('tags', 'Tags', tags),
    h('div', { class: 'field checkbox', dataset: { field: 'accepts_web_advice' } }, h('label', {}, advice, ' accepts advice from web users'), h('div', { class: 'field-error', dataset: { errorFor: 'accepts_web_advice' } })),
    h(
      'details',
      { class: 'advanced' },
      h('summary', {}, `Advanced: ${ADVANCED_SECTIONS.join(' / ')} sections (JSON)`),
      field('advanced', 'Sections (defaults of GET /api/sim/default-config; sim: null = the scenario\'s simulator)', advanced),
      h('div', { class: 'advanced-buttons' }, resetAdvanced, insertSim),
    ),
    formError,
    h('div', { class: 'form-actions' }, submit),
  );

  const resolve = (serverField) => {
    const f = serverField.replace(/^config\./, '');
    if (serverField === 'name') return 'name';
    if (/^tags(\[|$)/.test(serverField)) return 'tags';
    if (serverField === 'accepts_web_advice') return 'accepts_web_advice';
    const head = f.split(/[.[]/)[0];
    if (['algo', 'scenario', 'episodes', 'seed', 'observation', 'action_frame', 'perception'].includes(head) && serverField.startsWith('config.')) return head;
    if (ADVANCED_SECTIONS.includes(head)) {
      form.querySelector('details.advanced').open = true;
      return 'advanced';
    }
    return '_form';
  };

  form.addEventListener('submit', async (event) => {
    event.preventDefault();
    clearErrors(form);
    const problems = checkLaunchFields({ episodes: episodes.value, seed: seed.value, name: name.value, tags: tags.value });
    let sections = {};
    if (advanced.value.trim()) {
      try {
        sections = JSON.parse(advanced.value);
        if (typeof sections !== 'object' || sections === null || Array.isArray(sections)) throw new Error('expected a JSON object');
      } catch (e) {
        form.querySelector('details.advanced').open = true;
        problems.push(['advanced', `Not valid JSON: ${e.message}`]);
      }
    }
    if (problems.length) {
      // Every problem at once, next to its field; the first one gets the focus.
      for (const [key, message] of problems.reverse()) showError(form, key, message, (k) => k);
      return;
    }
    const integer = (el) => (el.value.trim() === '' ? undefined : exactInteger(el.value));
    const config = { ...sections, algo: algo.value, scenario: scenario.value, observation: observation.value, action_frame: actionFrame.value, perception: perception.value, episodes: integer(episodes), seed: integer(seed) };
    if (config.sim === null) delete config.sim;
    const body = {
      config,
      tags: tags.value.split(',').map((t) => t.trim()).filter(Boolean),
      accepts_web_advice: advice.checked,
    };
    if (name.value.trim()) body.name = name.value.trim();
    submit.disabled = true;
    try {
      const run = await api.createRun(body);
      onLaunched(run);
      window.location.hash = `#/runs/${run.id}`;
    } catch (e) {
      const prefix = e.status === 401 ? 'Unauthorized: set the server token (top right). ' : '';
      showError(form, e.field, prefix + e.message, resolve);
    } finally {
      submit.disabled = false;
    }
  });
  return { element: form };
}
