// uPlot wrappers for the dashboard's figures: line charts (with optional 95 %
// bands), bar charts over categories, and the landing-point figure on the LP.
// Each figure can be exported as a PNG (title, plot and legend on white).

import uPlot from '../vendor/uPlot.esm.js';
import { h } from './util.js';

export const PALETTE = ['#1f77b4', '#d62728', '#2ca02c', '#ff7f0e', '#9467bd', '#8c564b', '#e377c2', '#17becf', '#7f7f7f', '#bcbd22'];

export function withAlpha(hex, alpha) {
  const n = parseInt(hex.slice(1), 16);
  return `rgba(${(n >> 16) & 255}, ${(n >> 8) & 255}, ${n & 255}, ${alpha})`;
}

// Episode axes tick at whole episodes.
const INT_INCRS = [1, 2, 5, 10, 20, 25, 50, 100, 200, 250, 500, 1000, 2000, 2500, 5000, 10000, 20000, 50000, 100000];

const AXIS = { stroke: '#333', grid: { stroke: '#e6e6e6', width: 1 }, ticks: { stroke: '#ccc', width: 1 } };

/** A figure: a titled frame holding one uPlot, resized with its container. */
class Figure {
  /**
   * `equalScale`: a box {x: [min, max], y: [min, max]} in metres that must be in view with
   * one metre the same length on both axes; the ranges then follow the plot area's shape.
   */
  constructor(container, title, opts, data, { aspect = 0.42, minHeight = 220, maxHeight = 340, equalScale = null } = {}) {
    this.title = title;
    if (equalScale) opts = withEqualScale(opts, equalScale);
    this.frame = h('figure', { class: 'figure' }, h('figcaption', {}, title));
    this.plotHolder = h('div', { class: 'plot' });
    this.frame.append(this.plotHolder);
    container.append(this.frame);
    this.aspect = aspect;
    this.minHeight = minHeight;
    this.maxHeight = maxHeight;
    const size = this.size();
    this.plot = new uPlot({ ...opts, ...size }, data, this.plotHolder);
    this.observer = new ResizeObserver(() => {
      const s = this.size();
      if (s.width !== this.plot.width || s.height !== this.plot.height) this.plot.setSize(s);
    });
    this.observer.observe(this.plotHolder);
  }

  size() {
    const width = Math.max(260, Math.floor(this.plotHolder.clientWidth || 500));
    const height = Math.round(Math.min(this.maxHeight, Math.max(this.minHeight, width * this.aspect)));
    return { width, height };
  }

  setData(data, resetScales = true) {
    this.plot.setData(data, resetScales);
  }

  /** The figure as a PNG blob: title, the plot's canvas, and a legend line. */
  png() {
    const src = this.plot.ctx.canvas;
    const ratio = src.width / this.plot.width;
    const entries = this.plot.series.slice(1).filter((s) => s.label && s.show !== false && !s.label.startsWith('_'));
    const pad = 12 * ratio;
    const titleH = 26 * ratio;
    const legendH = entries.length ? 24 * ratio : 0;
    const out = document.createElement('canvas');
    out.width = src.width + 2 * pad;
    out.height = src.height + titleH + legendH + 2 * pad;
    const g = out.getContext('2d');
    g.fillStyle = '#fff';
    g.fillRect(0, 0, out.width, out.height);
    g.fillStyle = '#111';
    g.font = `bold ${14 * ratio}px sans-serif`;
    g.textBaseline = 'middle';
    g.fillText(this.title, pad, pad + titleH / 2);
    g.drawImage(src, pad, pad + titleH);
    let x = pad;
    const y = pad + titleH + src.height + legendH / 2;
    g.font = `${12 * ratio}px sans-serif`;
    for (const s of entries) {
      const colour = typeof s._stroke === 'string' ? s._stroke : typeof s.stroke === 'function' ? s.stroke(this.plot, 1) : '#333';
      g.fillStyle = colour;
      g.fillRect(x, y - 4 * ratio, 16 * ratio, 8 * ratio);
      g.fillStyle = '#111';
      g.fillText(s.label, x + 20 * ratio, y);
      x += (28 + g.measureText(s.label).width / ratio) * ratio;
    }
    return new Promise((resolve) => out.toBlob(resolve, 'image/png'));
  }

  destroy() {
    this.observer.disconnect();
    this.plot.destroy();
    this.frame.remove();
  }
}

/**
 * uPlot options whose x and y ranges keep metres square: after every layout the box is
 * centred and the axis with room to spare is widened, so shapes are drawn to scale.
 */
function withEqualScale(opts, box) {
  const keep = (initial) => (u, min, max) => (min == null || max == null ? initial : [min, max]);
  const fit = (u) => {
    const widthPx = u.bbox.width / uPlot.pxRatio;
    const heightPx = u.bbox.height / uPlot.pxRatio;
    if (!(widthPx > 0 && heightPx > 0)) return;
    const [x0, x1] = box.x;
    const [y0, y1] = box.y;
    const metresPerPx = Math.max((x1 - x0) / widthPx, (y1 - y0) / heightPx);
    const cx = (x0 + x1) / 2;
    const cy = (y0 + y1) / 2;
    const halfX = (metresPerPx * widthPx) / 2;
    const halfY = (metresPerPx * heightPx) / 2;
    // Setting a scale can resize the axes and so call this again: stop once it holds.
    const near = (a, b) => a != null && Math.abs(a - b) <= 1e-6 * (1 + Math.abs(b));
    const { x, y } = u.scales;
    if (near(x.min, cx - halfX) && near(x.max, cx + halfX) && near(y.min, cy - halfY) && near(y.max, cy + halfY)) return;
    u.batch(() => {
      u.setScale('x', { min: cx - halfX, max: cx + halfX });
      u.setScale('y', { min: cy - halfY, max: cy + halfY });
    });
  };
  const hooks = opts.hooks ?? {};
  return {
    ...opts,
    scales: {
      x: { time: false, auto: false, range: keep(box.x) },
      y: { auto: false, range: keep(box.y) },
    },
    hooks: { ...hooks, ready: [...(hooks.ready ?? []), fit], setSize: [...(hooks.setSize ?? []), fit] },
  };
}

/**
 * Line chart. `series`: [{label, stroke, width, dash, points}] after the x values;
 * `bands`: [[upperSeriesIdx, lowerSeriesIdx, fill]] (series indices counting x as 0).
 */
export function lineChart(container, { title, xLabel, yLabel, series, bands = [], yRange = null, data, integerX = true }) {
  const opts = {
    scales: { x: { time: false }, y: yRange ? { range: yRange } : {} },
    axes: [
      { ...AXIS, label: xLabel, ...(integerX ? { incrs: INT_INCRS } : {}) },
      { ...AXIS, label: yLabel, size: 60 },
    ],
    legend: { live: true },
    cursor: { drag: { x: true, y: false } },
    series: [
      { label: xLabel },
      ...series.map((s) => ({
        label: s.label,
        stroke: s.stroke,
        width: s.width ?? 1.5,
        dash: s.dash,
        fill: s.fill,
        points: { show: s.points ?? false, size: s.pointSize ?? 4 },
        spanGaps: true,
        show: s.show ?? true,
        value: s.value,
      })),
    ],
    bands: bands.map(([a, b, fill]) => ({ series: [a, b], fill })),
  };
  const empty = data ?? [[], ...series.map(() => [])];
  return new Figure(container, title, opts, empty);
}

/** Bar chart over categories (e.g. test speeds): `categories` label the x axis. */
export function barChart(container, { title, xLabel, yLabel, categories, series, yRange = null }) {
  const bars = uPlot.paths.bars({ size: [0.7 / series.length, 60], gap: 2 });
  const n = series.length;
  const opts = {
    scales: { x: { time: false, range: [-0.6, categories.length - 0.4] }, y: yRange ? { range: yRange } : {} },
    axes: [
      { ...AXIS, label: xLabel, splits: () => categories.map((_, i) => i), values: () => categories, grid: { show: false } },
      { ...AXIS, label: yLabel, size: 60 },
    ],
    legend: { show: n > 1 },
    cursor: { show: false },
    series: [
      { label: xLabel },
      ...series.map((s) => ({ label: s.label, stroke: s.stroke, fill: withAlpha(s.stroke, 0.75), width: 1, paths: bars, points: { show: false } })),
    ],
    hooks: {
      draw: [
        (u) => {
          // Value labels above the bars, so a figure reads like the table.
          const { ctx } = u;
          ctx.save();
          ctx.font = `${11 * devicePixelRatio}px sans-serif`;
          ctx.fillStyle = '#222';
          ctx.textAlign = 'center';
          for (let si = 1; si < u.series.length; si += 1) {
            const ys = u.data[si];
            for (let i = 0; i < ys.length; i += 1) {
              const missing = ys[i] === null || ys[i] === undefined;
              const x = u.valToPos(i, 'x', true);
              const y = u.valToPos(missing ? 0 : ys[i], 'y', true);
              // A missing value (e.g. no successful landing to time) reads as a dash, not as 0.
              const label = missing ? '—' : series[si - 1].format ? series[si - 1].format(ys[i]) : String(ys[i]);
              ctx.fillText(label, x, y - 4 * devicePixelRatio);
            }
          }
          ctx.restore();
        },
      ],
    },
  };
  const data = [categories.map((_, i) => i), ...series.map((s) => s.values)];
  return new Figure(container, title, opts, data, { aspect: 0.55, maxHeight: 300 });
}

function rectangle(halfX, halfY) {
  return [
    [-halfX, halfX, halfX, -halfX, -halfX],
    [-halfY, -halfY, halfY, halfY, -halfY],
  ];
}

function ellipse(cx, cy, rx, ry, n = 73) {
  const xs = [];
  const ys = [];
  for (let i = 0; i < n; i += 1) {
    const a = (2 * Math.PI * i) / (n - 1);
    xs.push(cx + rx * Math.cos(a));
    ys.push(cy + ry * Math.sin(a));
  }
  return [xs, ys];
}

/**
 * The part of the LP frame a landing-point figure shows: the LP with a margin, every point,
 * and both 2-sigma shapes. The report takes the union over its test speeds, so every
 * panel has one scale and one size.
 */
export function landingPointsExtent({ points, sigma, lpLength = 0.8, lpWidth = 0.6 }) {
  const margin = 0.1;
  const xs = [-lpLength / 2 - margin, lpLength / 2 + margin];
  const ys = [-lpWidth / 2 - margin, lpWidth / 2 + margin];
  const spread = pointSpread(points);
  for (const [x, y] of points) {
    xs.push(x);
    ys.push(y);
  }
  if (points.length >= 2) {
    const rx = Math.max(2 * spread.sx, sigma ? 2 * sigma : 0);
    const ry = Math.max(2 * spread.sy, sigma ? 2 * sigma : 0);
    xs.push(spread.mx - rx, spread.mx + rx);
    ys.push(spread.my - ry, spread.my + ry);
  }
  const pad = 0.03;
  return { x: [Math.min(...xs) - pad, Math.max(...xs) + pad], y: [Math.min(...ys) - pad, Math.max(...ys) + pad] };
}

/** Mean and per-axis (population) standard deviation of [x, y] points. */
function pointSpread(points) {
  const n = points.length;
  if (!n) return { mx: 0, my: 0, sx: 0, sy: 0 };
  const mx = points.reduce((a, p) => a + p[0], 0) / n;
  const my = points.reduce((a, p) => a + p[1], 0) / n;
  const sx = Math.sqrt(points.reduce((a, p) => a + (p[0] - mx) ** 2, 0) / n);
  const sy = Math.sqrt(points.reduce((a, p) => a + (p[1] - my) ** 2, 0) / n);
  return { mx, my, sx, sy };
}

/**
 * Landing points in the LP frame (x along the UGV's heading) on the 0.8 m x 0.6 m
 * LP with its safe zone, the 2-sigma ellipse (per-axis std) and the paper's
 * 2-sigma circle (radial sigma), both centred on the mean landing point. Drawn to
 * scale; `extent` (landingPointsExtent's box) defaults to this panel's own.
 */
export function landingPointsChart(container, { title, points, landed = null, sigma, lpLength = 0.8, lpWidth = 0.6, safeFraction = 0.75, extent = null }) {
  // `landed[i]` says whether point i landed; reports stored before it was kept have none.
  const flags = landed && landed.length === points.length ? landed : null;
  const kinds = flags
    ? [
        { label: 'landed', colour: '#1f77b4', pts: points.filter((_, i) => flags[i]) },
        { label: 'off the centre', colour: '#d62728', pts: points.filter((_, i) => !flags[i]) },
      ]
    : [{ label: 'landing points', colour: '#1f77b4', pts: points }];
  const { mx, my, sx, sy } = pointSpread(points);
  const shapes = [
    { label: `LP ${lpLength} × ${lpWidth} m`, stroke: '#333', width: 2, data: rectangle(lpLength / 2, lpWidth / 2) },
    { label: `safe zone (${Math.round(safeFraction * 100)} %)`, stroke: '#2ca02c', width: 1.5, dash: [6, 4], data: rectangle((lpLength * safeFraction) / 2, (lpWidth * safeFraction) / 2) },
  ];
  if (points.length >= 2) {
    shapes.push({ label: '2σ ellipse', stroke: '#ff7f0e', width: 1.5, data: ellipse(mx, my, 2 * sx, 2 * sy) });
    if (sigma) shapes.push({ label: '2σ circle', stroke: '#9467bd', width: 1.5, dash: [3, 3], data: ellipse(mx, my, 2 * sigma, 2 * sigma) });
  }
  const opts = {
    mode: 2,
    axes: [
      { ...AXIS, label: 'x along heading (m)' },
      { ...AXIS, label: 'y (m)', size: 55 },
    ],
    legend: { live: false },
    cursor: { show: false },
    series: [
      {},
      ...kinds.map((k) => ({ label: `${k.label} (${k.pts.length})`, stroke: k.colour, fill: withAlpha(k.colour, 0.6), paths: uPlot.paths.points(), points: { show: false, size: 8, width: 1 } })),
      ...shapes.map((s) => ({ label: s.label, stroke: s.stroke, width: s.width, dash: s.dash, paths: uPlot.paths.linear(), points: { show: false } })),
    ],
  };
  const data = [null, ...kinds.map((k) => [k.pts.map((p) => p[0]), k.pts.map((p) => p[1])]), ...shapes.map((s) => s.data)];
  const box = extent ?? landingPointsExtent({ points, sigma, lpLength, lpWidth });
  return new Figure(container, title, opts, data, { aspect: 0.8, minHeight: 220, maxHeight: 420, equalScale: box });
}

/**
 * Top view (world frame, x east, y north) of the UAV's and the LP's paths in a few
 * episodes: `trajectories` = [{ seed, points: [{ uav_m, ugv_m }] }] from an evaluation report.
 */
export function trajectoriesChart(container, { title, trajectories }) {
  const series = [{}];
  const data = [null];
  trajectories.forEach((tr, i) => {
    const colour = PALETTE[i % PALETTE.length];
    // (Seeds are 64-bit: past JavaScript's exact integers, so they are not shown.)
    series.push({ label: `UAV, episode ${i + 1}`, stroke: colour, width: 2, paths: uPlot.paths.linear(), points: { show: false } });
    data.push([tr.points.map((p) => p.uav_m[0]), tr.points.map((p) => p.uav_m[1])]);
    series.push({ label: `LP, episode ${i + 1} (dashed)`, stroke: withAlpha(colour, 0.55), width: 2, dash: [6, 4], paths: uPlot.paths.linear(), points: { show: false } });
    data.push([tr.points.map((p) => p.ugv_m[0]), tr.points.map((p) => p.ugv_m[1])]);
  });
  const all = trajectories.flatMap((t) => t.points.flatMap((p) => [p.uav_m, p.ugv_m]));
  const xs = all.map((p) => p[0]);
  const ys = all.map((p) => p[1]);
  const pad = 0.3;
  const box = {
    x: [Math.min(...xs) - pad, Math.max(...xs) + pad],
    y: [Math.min(-0.6, ...ys.map((y) => y - pad)), Math.max(0.6, ...ys.map((y) => y + pad))],
  };
  const opts = {
    mode: 2,
    axes: [
      { ...AXIS, label: 'x (m, east)' },
      { ...AXIS, label: 'y (m, north)', size: 55 },
    ],
    legend: { live: false },
    cursor: { show: false },
    series,
  };
  // A top view to scale, in panels of one shape at every speed.
  return new Figure(container, title, opts, data, { aspect: 0.75, minHeight: 220, maxHeight: 380, equalScale: box });
}
