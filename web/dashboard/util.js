// Small helpers shared by the dashboard pages: DOM building, number formatting,
// statistics (moving average, Student's t), downloads.

/** `h('div', {class: 'x', onclick}, child, 'text')`: an element with attributes and children. */
export function h(tag, attrs = {}, ...children) {
  const el = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs ?? {})) {
    if (v === undefined || v === null || v === false) continue;
    if (k.startsWith('on') && typeof v === 'function') el.addEventListener(k.slice(2), v);
    else if (k === 'dataset') Object.assign(el.dataset, v);
    else if (v === true) el.setAttribute(k, '');
    else el.setAttribute(k, String(v));
  }
  for (const c of children.flat(Infinity)) {
    if (c === null || c === undefined || c === false) continue;
    el.append(c instanceof Node ? c : document.createTextNode(String(c)));
  }
  return el;
}

export function fmt(x, digits = 2) {
  if (x === null || x === undefined || Number.isNaN(x)) return '—';
  return Number(x).toFixed(digits);
}

export function pct(x, digits = 0) {
  if (x === null || x === undefined || Number.isNaN(x)) return '—';
  return `${(100 * x).toFixed(digits)} %`;
}

export function meanStd(ms, digits = 3) {
  return ms ? `${fmt(ms.mean, digits)} ± ${fmt(ms.std, digits)}` : '—';
}

/** Trailing moving average over `window` values (shorter at the start). */
export function movingAverage(values, window) {
  const out = new Array(values.length);
  let sum = 0;
  let n = 0;
  for (let i = 0; i < values.length; i += 1) {
    const v = values[i];
    if (v !== null && v !== undefined && !Number.isNaN(v)) {
      sum += v;
      n += 1;
    }
    if (i >= window) {
      const old = values[i - window];
      if (old !== null && old !== undefined && !Number.isNaN(old)) {
        sum -= old;
        n -= 1;
      }
    }
    out[i] = n > 0 ? sum / n : null;
  }
  return out;
}

/** Two-sided 97.5 % quantiles of Student's t, 1..30 degrees of freedom (as the server's /api/compare). */
const T_975 = [
  12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.16, 2.145, 2.131, 2.12, 2.11,
  2.101, 2.093, 2.086, 2.08, 2.074, 2.069, 2.064, 2.06, 2.056, 2.052, 2.048, 2.045, 2.042,
];

/** Mean and 95 % CI half-width (null for n < 2). */
export function meanCi95(xs) {
  const n = xs.length;
  if (n === 0) return { mean: null, ci95: null, n };
  const mean = xs.reduce((a, b) => a + b, 0) / n;
  if (n < 2) return { mean, ci95: null, n };
  const variance = xs.reduce((a, x) => a + (x - mean) ** 2, 0) / (n - 1);
  return { mean, ci95: (T_975[n - 2] ?? 1.96) * Math.sqrt(variance / n), n };
}

/**
 * A mean with its 95 % interval (`meanCi95`'s result) as text, `f` formatting each number.
 * With fewer than two values there is no interval, and it says so; an interval reaching past
 * what the quantity can be (`lo`, `hi`: a rate's 0 and 1) is cut there and shown by its ends.
 */
export function formatCi(m, f, lo = -Infinity, hi = Infinity) {
  if (m.mean === null) return '—';
  if (m.ci95 === null) return `${f(m.mean)} (n = ${m.n}: no interval)`;
  const a = Math.max(lo, m.mean - m.ci95);
  const b = Math.min(hi, m.mean + m.ci95);
  if (a > m.mean - m.ci95 || b < m.mean + m.ci95) return `${f(m.mean)} (95 % CI ${f(a)} – ${f(b)})`;
  return `${f(m.mean)} ± ${f(m.ci95)}`;
}

export function download(filename, content, type) {
  const blob = content instanceof Blob ? content : new Blob([content], { type });
  const url = URL.createObjectURL(blob);
  const a = h('a', { href: url, download: filename });
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 1000);
}

function csvCell(v) {
  if (v === null || v === undefined) return '';
  const s = String(v);
  return /[",\n]/.test(s) ? `"${s.replaceAll('"', '""')}"` : s;
}

/** CSV text from a header row and data rows. */
export function toCsv(header, rows) {
  return [header, ...rows].map((r) => r.map(csvCell).join(',')).join('\n') + '\n';
}

export function statusBadge(status) {
  return h('span', { class: `status status-${status}` }, status);
}

export function formatTime(iso) {
  if (!iso) return '—';
  const d = new Date(iso);
  return Number.isNaN(d.getTime()) ? iso : d.toISOString().replace('T', ' ').slice(0, 19);
}
