// What the live view (app.js) and the replay page (replay.js) share: number
// formatting, the canvas's pixel size, mouse orbit/zoom of the chase camera, and
// the HUD rows both pages show. The wasm views (LiveView, ReplayView) have the same
// `orbit`, `zoom` and `render` methods.

export function fmt(x, digits = 2) {
  if (x === null || x === undefined || Number.isNaN(x)) return '—';
  const s = Number(x).toFixed(digits);
  return s === `-${(0).toFixed(digits)}` ? (0).toFixed(digits) : s;
}

/** Keeps the canvas's backing store at its CSS size times the device pixel ratio. */
export function resizeCanvas(canvas) {
  const dpr = window.devicePixelRatio || 1;
  const width = Math.max(1, Math.round(canvas.clientWidth * dpr));
  const height = Math.max(1, Math.round(canvas.clientHeight * dpr));
  if (canvas.width !== width || canvas.height !== height) {
    canvas.width = width;
    canvas.height = height;
  }
}

/** Drag to orbit, wheel to zoom; `getView` returns the current wasm view. */
export function wireOrbit(canvas, getView) {
  let drag = null;
  canvas.addEventListener('pointerdown', (e) => {
    drag = { x: e.clientX, y: e.clientY };
    canvas.setPointerCapture(e.pointerId);
    canvas.focus();
  });
  canvas.addEventListener('pointermove', (e) => {
    if (!drag) return;
    getView().orbit(e.clientX - drag.x, e.clientY - drag.y);
    drag = { x: e.clientX, y: e.clientY };
  });
  canvas.addEventListener('pointerup', () => {
    drag = null;
  });
  canvas.addEventListener(
    'wheel',
    (e) => {
      getView().zoom(Math.exp(Math.min(200, Math.max(-200, e.deltaY)) * 0.001));
      e.preventDefault();
    },
    { passive: false },
  );
}

/** The HUD rows below the clock both pages show: [label, name, unit, separated]; the cells
 * are `hud-<name>`. D_t is the state's sixth component, the warning indicator of III-4. */
const HUD_ROWS = [
  ['dx', 'dx', 'm'],
  ['dy', 'dy', 'm'],
  ['dz', 'dz', 'm'],
  ['dvx', 'dvx', 'm/s'],
  ['dvy', 'dvy', 'm/s'],
  [['D', 't'], 'dt', ''],
  ['reward', 'reward', '', true],
  ['return', 'return', ''],
  ['UAV speed', 'uav-speed', 'm/s', true],
  ['UGV speed', 'ugv-speed', 'm/s'],
  ['command', 'cmd', 'm/s'],
  ['wind', 'wind', 'm/s'],
];

/** Builds the HUD table's rows into `tbody`: the page's clock row `first` ([label, name,
 * unit, initial text]: the live view's time, the replay's step), then [`HUD_ROWS`]. */
export function buildHud(tbody, first) {
  const row = ([label, name, unit, separated], initial = '—') => {
    const tr = document.createElement('tr');
    if (separated) tr.className = 'sep';
    const th = document.createElement('th');
    if (Array.isArray(label)) {
      const sub = document.createElement('sub');
      sub.textContent = label[1];
      th.append(label[0], sub);
    } else {
      th.textContent = label;
    }
    const value = document.createElement('td');
    value.id = `hud-${name}`;
    value.textContent = initial;
    const unitCell = document.createElement('td');
    unitCell.className = 'unit';
    unitCell.textContent = unit;
    tr.append(th, value, unitCell);
    return tr;
  };
  tbody.replaceChildren(row(first.slice(0, 3), first[3]), ...HUD_ROWS.map((r) => row(r)));
}

/** Fills the HUD rows (elements `hud-<name>`) that exist on the page from a HUD record. */
export function showHudRows(hud) {
  const set = (id, text) => {
    const cell = document.getElementById(id);
    if (cell) cell.textContent = text;
  };
  const [dx, dy, dz, dvx, dvy, dt] = hud.observation;
  set('hud-t', fmt(hud.t_s));
  set('hud-step', String(hud.step_idx));
  set('hud-dx', fmt(dx));
  set('hud-dy', fmt(dy));
  set('hud-dz', fmt(dz));
  set('hud-dvx', fmt(dvx));
  set('hud-dvy', fmt(dvy));
  set('hud-dt', fmt(dt, 0));
  set('hud-reward', fmt(hud.reward, 3));
  set('hud-return', fmt(hud.return, 2));
  set('hud-uav-speed', fmt(hud.uav_speed_mps));
  set('hud-ugv-speed', fmt(hud.ugv_speed_mps));
  set('hud-cmd', hud.commanded_velocity_mps.map((v) => fmt(v, 1)).join(' '));
  set('hud-wind', fmt(Math.hypot(...hud.wind_mps)));
}

/**
 * The simulator's wasm package (web/pkg), initialised. scripts/run.sh starts the server
 * before it has built the package on a fresh clone: while /api/health says it is not
 * there yet, `onWaiting(message)` is told and the page reloads itself once it is.
 */
export async function loadSimWasm(onWaiting) {
  let wasm;
  try {
    wasm = await import('/pkg/sim_wasm.js');
  } catch (error) {
    const health = await fetch('/api/health').then((r) => r.json()).catch(() => null);
    if (health && health.wasm_built === false) {
      onWaiting('The simulator for the browser (web/pkg) is still being built: scripts/run.sh compiles it after starting the server, a few minutes on a fresh clone. This page reloads itself when it is ready.');
      // Nothing flies yet: no empty camera frame or episode panel beside the message.
      for (const id of ['camera-panel', 'hud']) {
        const panel = document.getElementById(id);
        if (panel) panel.hidden = true;
      }
      const poll = setInterval(async () => {
        const now = await fetch('/api/health').then((r) => r.json()).catch(() => null);
        if (now?.wasm_built) {
          clearInterval(poll);
          window.location.reload();
        }
      }, 5000);
      return new Promise(() => {});
    }
    throw new Error(`could not load /pkg/sim_wasm.js (build it with scripts/build-wasm.sh): ${error.message ?? error}`);
  }
  try {
    await wasm.default();
  } catch (error) {
    if (!isControlFlowMessage(error)) throw error;
  }
  return wasm;
}

// winit (inside three-d's own window loop) leaves the JS call stack by throwing this;
// it is not an error. We do not use winit, but a build that does must not look broken.
const CONTROL_FLOW_MESSAGE = "Using exceptions for control flow, don't mind me";

export function isControlFlowMessage(error) {
  const message = error && typeof error === 'object' && 'message' in error ? error.message : String(error);
  return message === CONTROL_FLOW_MESSAGE;
}
