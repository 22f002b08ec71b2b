// The per-episode metrics a run logged, as numbers to plot (run page, compare page).

/** Per-episode values that are not metrics to plot. */
const NOT_METRICS = new Set(['episode_idx', 'seed']);

/** The metrics an episode logged that can be plotted: its numbers and flags, and the two
 * components of its landing point, named as in the metrics CSV. */
export function metricValues(row) {
  const out = { episode_return: row.episode_return, success: row.success ? 1 : 0 };
  for (const [k, v] of Object.entries(row.metrics ?? {})) {
    if (NOT_METRICS.has(k) || k in out) continue;
    if (typeof v === 'number') out[k] = v;
    else if (typeof v === 'boolean') out[k] = v ? 1 : 0;
    else if (Array.isArray(v)) v.forEach((x, i) => typeof x === 'number' && (out[`${k}_${i}`] = x));
  }
  return out;
}

/** Every metric name any of `rows` logged, the usual ones first. */
export function metricNames(rows) {
  const names = new Set(['episode_return', 'success']);
  for (const r of rows) for (const k of Object.keys(metricValues(r))) names.add(k);
  return [...names];
}
