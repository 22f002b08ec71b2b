// Hyperparameters: every run's stored config as one sortable table (algorithm, scenario,
// seed, episodes, learning rates, batch, ...), and the config diff of two checked runs:
// only the keys whose values differ, as dotted paths (`td3.actor_lr`, `sim.wind.max_mps`).
// `#/hparams?diff=1,2` opens with those two runs checked.

import { api } from './api.js';
import { h, pct, statusBadge } from './util.js';

/** The table's columns: header, tooltip, and how to read the value from a run. */
const COLUMNS = [
  ['ID', 'run id', (r) => r.id],
  ['Name', 'name', (r) => r.name],
  ['Algo', 'algorithm', (r) => r.algo],
  ['Scen.', 'scenario', (r) => r.scenario.toUpperCase()],
  ['Seed', 'seed', (r) => r.seed],
  ['Episodes', 'episodes trained / configured', (r) => r.config?.episodes ?? r.episodes_total],
  ['Obs.', 'observation', (r) => r.config?.observation],
  ['Frame', 'action frame', (r) => r.config?.action_frame],
  ['Perception', 'perception', (r) => r.config?.perception ?? 'ground-truth'],
  ['actor lr', 'td3.actor_lr', (r) => r.config?.td3?.actor_lr],
  ['critic1 lr', 'td3.critic1_lr', (r) => r.config?.td3?.critic1_lr],
  ['critic2 lr', 'td3.critic2_lr', (r) => r.config?.td3?.critic2_lr],
  ['batch', 'td3.batch_size', (r) => r.config?.td3?.batch_size],
  ['γ', 'td3.gamma', (r) => r.config?.td3?.gamma],
  ['τ', 'td3.tau', (r) => r.config?.td3?.tau],
  ['upd/ep', 'td3.updates_per_episode', (r) => r.config?.td3?.updates_per_episode],
  ['upd/step', 'td3.updates_per_step', (r) => r.config?.td3?.updates_per_step],
  ['expl. σ', 'td3.exploration_std', (r) => r.config?.td3?.exploration_std],
  ['buffer', 'td3.buffer_size', (r) => r.config?.td3?.buffer_size],
  ['Status', 'status', (r) => r.status],
  ['Success', 'success rate over the last 20 episodes', (r) => r.recent_success_rate],
];

/** A config as `path -> value` for every leaf (arrays are leaves, compared whole). */
export function flattenConfig(value, prefix = '', out = new Map()) {
  if (value !== null && typeof value === 'object' && !Array.isArray(value)) {
    for (const [k, v] of Object.entries(value)) flattenConfig(v, prefix ? `${prefix}.${k}` : k, out);
    if (!Object.keys(value).length && prefix) out.set(prefix, value);
  } else if (prefix) {
    out.set(prefix, value);
  }
  return out;
}

/** The paths where two configs differ, sorted: `[path, valueA, valueB]` (undefined: absent). */
export function configDiff(a, b) {
  const fa = flattenConfig(a);
  const fb = flattenConfig(b);
  const paths = [...new Set([...fa.keys(), ...fb.keys()])].sort();
  return paths.filter((p) => JSON.stringify(fa.get(p)) !== JSON.stringify(fb.get(p))).map((p) => [p, fa.get(p), fb.get(p)]);
}

function compareValues(x, y) {
  const missing = (v) => v === null || v === undefined;
  if (missing(x) || missing(y)) return missing(x) - missing(y); // absent values last
  if (typeof x === 'number' && typeof y === 'number') return x - y;
  if (typeof x === 'string' && typeof y === 'string' && /^\d+$/.test(x) && /^\d+$/.test(y)) return BigInt(x) < BigInt(y) ? -1 : BigInt(x) > BigInt(y) ? 1 : 0;
  return String(x).localeCompare(String(y), 'en', { numeric: true });
}

const shown = (v) => (v === undefined ? '(absent)' : JSON.stringify(v));

export async function mount(root, params) {
  const runs = (await api.listRuns({})).runs;
  const byId = new Map(runs.map((r) => [r.id, r]));
  const checked = new Set((params.diff ?? '').split(',').map(Number).filter((id) => byId.has(id)).slice(0, 2));
  const sort = { col: 0, dir: -1 };

  const thead = h('thead');
  const tbody = h('tbody');
  const table = h('table', { class: 'runs-table hparams-table', id: 'hparams-table' }, thead, tbody);
  const hint = h('span', { class: 'muted', id: 'diff-hint' });
  const diffHolder = h('div', { id: 'config-diff' });

  function renderHead() {
    thead.replaceChildren(
      h('tr', {},
        h('th', { title: 'check two runs to see their config diff' }, 'diff'),
        ...COLUMNS.map(([label, title], i) => {
          const th = h('th', { title: `${title} (click to sort)`, dataset: { col: i }, 'aria-sort': sort.col === i ? (sort.dir > 0 ? 'ascending' : 'descending') : 'none' }, label);
          th.addEventListener('click', () => {
            sort.dir = sort.col === i ? -sort.dir : 1;
            sort.col = i;
            renderHead();
            renderBody();
          });
          return th;
        })),
    );
  }

  function renderBody() {
    const read = COLUMNS[sort.col][2];
    const rows = [...runs].sort((a, b) => sort.dir * compareValues(read(a), read(b)) || b.id - a.id);
    tbody.replaceChildren(
      ...rows.map((r) => {
        const box = h('input', { type: 'checkbox', checked: checked.has(r.id), 'aria-label': `diff run ${r.id}`, dataset: { runId: r.id } });
        box.addEventListener('change', () => {
          if (box.checked) checked.add(r.id);
          else checked.delete(r.id);
          // Two at a time: checking a third unchecks the oldest pick.
          while (checked.size > 2) checked.delete(checked.values().next().value);
          renderBody();
          renderDiff();
        });
        return h('tr', { dataset: { runId: r.id } },
          h('td', {}, box),
          ...COLUMNS.map(([label], i) => {
            const v = COLUMNS[i][2](r);
            if (label === 'Name') return h('td', { class: 'name', title: v }, h('a', { href: `#/runs/${r.id}` }, v));
            if (label === 'Status') return h('td', {}, statusBadge(v));
            if (label === 'Success') return h('td', { class: 'num' }, v === null || v === undefined ? '—' : pct(v));
            return h('td', { class: typeof v === 'number' ? 'num' : '' }, v === null || v === undefined ? '—' : String(v));
          }));
      }),
    );
    if (!runs.length) tbody.append(h('tr', {}, h('td', { colspan: COLUMNS.length + 1, class: 'muted empty' }, 'No runs yet.')));
  }

  function renderDiff() {
    const ids = [...checked];
    if (ids.length !== 2) {
      hint.textContent = `check two runs for their config diff (${ids.length} checked)`;
      diffHolder.replaceChildren();
      return;
    }
    const [a, b] = ids.map((id) => byId.get(id));
    const diff = configDiff(a.config, b.config);
    hint.textContent = `run ${a.id} vs run ${b.id}: ${diff.length} differing key${diff.length === 1 ? '' : 's'}`;
    diffHolder.replaceChildren(
      diff.length
        ? h('table', { class: 'config-diff', id: 'config-diff-table' },
            h('thead', {}, h('tr', {}, h('th', {}, 'key'), h('th', {}, `run ${a.id}: ${a.name}`), h('th', {}, `run ${b.id}: ${b.name}`))),
            h('tbody', {}, diff.map(([path, va, vb]) => h('tr', { dataset: { path } }, h('td', {}, path), h('td', { class: 'val' }, shown(va)), h('td', { class: 'val' }, shown(vb))))))
        : h('p', { class: 'muted' }, 'The two configs are the same.'),
    );
  }

  root.append(
    h('section', { class: 'card' },
      h('div', { class: 'card-title' }, h('h2', {}, 'Hyperparameters'), h('span', { class: 'muted' }, 'from each run\'s stored config; click a header to sort')),
      h('div', { class: 'table-wrap' }, table)),
    h('section', { class: 'card', id: 'diff-card' }, h('div', { class: 'card-title' }, h('h3', {}, 'Config diff'), hint), diffHolder),
  );
  renderHead();
  renderBody();
  renderDiff();
  window.dashboard = { page: 'hparams', sort, checked };
  return () => {};
}
