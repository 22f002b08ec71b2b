// Landing Lab live view: loads the wasm build of the simulator, owns the animation
// loop, the controls and the HUD. All simulation and drawing happen in wasm
// (sim-wasm's LiveView); this file only moves input in and numbers out.

// Imported in main(), so a missing build shows a message instead of a blank page.
let wasm = null;

// winit (inside three-d's own window loop) leaves the JS call stack by throwing this;
// it is not an error. We do not use winit, but a build that does must not look broken.
const CONTROL_FLOW_MESSAGE = "Using exceptions for control flow, don't mind me";
const AUTO_RESET_DELAY_MS = 2000;
// Longest real-time step fed to the simulator per frame, so a stalled tab does not
// fast-forward through an episode when it wakes up.
const MAX_FRAME_DT_S = 0.1;
const KEY_HORIZONTAL_MPS = 1.0;
const KEY_VERTICAL_MPS = 0.5;

function isControlFlowMessage(error) {
  const message = error && typeof error === 'object' && 'message' in error ? error.message : String(error);
  return message === CONTROL_FLOW_MESSAGE;
}

window.addEventListener('error', (event) => {
  if (isControlFlowMessage(event.error ?? event.message)) event.preventDefault();
});
window.addEventListener('unhandledrejection', (event) => {
  if (isControlFlowMessage(event.reason)) event.preventDefault();
});

const params = new URLSearchParams(window.location.search);
const speed = clamp(Number(params.get('speed') ?? '1') || 1, 0.1, 32);

const elements = {
  canvas: document.getElementById('view'),
  overlay: document.getElementById('overlay'),
  loadError: document.getElementById('load-error'),
  scenario: document.getElementById('scenario'),
  pilot: document.getElementById('pilot'),
  seed: document.getElementById('seed'),
  reset: document.getElementById('reset'),
  pause: document.getElementById('pause'),
  outcome: document.getElementById('outcome'),
  episodes: document.getElementById('episodes'),
  statusLine: document.getElementById('status-line'),
};

const state = {
  view: null,
  hud: null,
  paused: false,
  episodeIdx: 1,
  episodesFinished: 0,
  successes: 0,
  lastOutcome: null,
  // The HUD record at the end of the last finished episode.
  lastEpisode: null,
  // Set once the current episode's end has been counted; cleared by a reset.
  endHandled: false,
  autoResetAtMs: null,
  frames: 0,
  lastFrameMs: null,
  keys: new Set(),
  error: null,
};

function clamp(x, lo, hi) {
  return Math.min(hi, Math.max(lo, x));
}

function fmt(x, digits = 2) {
  if (x === null || x === undefined || Number.isNaN(x)) return '—';
  const s = Number(x).toFixed(digits);
  return s === `-${(0).toFixed(digits)}` ? (0).toFixed(digits) : s;
}

function currentSeed() {
  const n = Math.floor(Number(elements.seed.value));
  return Number.isFinite(n) && n >= 0 ? n : 0;
}

function keyboardCommand() {
  const k = state.keys;
  const axis = (plus, minus) => (plus.some((c) => k.has(c)) ? 1 : 0) - (minus.some((c) => k.has(c)) ? 1 : 0);
  // World frame ENU; the UGV starts heading +x, which the chase camera looks along.
  return {
    vx: KEY_HORIZONTAL_MPS * axis(['ArrowUp', 'KeyW'], ['ArrowDown', 'KeyS']),
    vy: KEY_HORIZONTAL_MPS * axis(['ArrowLeft', 'KeyA'], ['ArrowRight', 'KeyD']),
    vz: KEY_VERTICAL_MPS * axis(['KeyR'], ['KeyF']),
  };
}

function applyScenario() {
  state.view.set_config(wasm.scenario_config_json(elements.scenario.value));
  resetEpisode(currentSeed());
}

function resetEpisode(seed) {
  if (state.hud !== null) state.episodeIdx += 1;
  elements.seed.value = String(seed);
  state.view.reset(BigInt(seed));
  state.endHandled = false;
  state.autoResetAtMs = null;
  elements.overlay.hidden = true;
  state.hud = JSON.parse(state.view.hud_json());
}

function setPaused(paused) {
  state.paused = paused;
  elements.pause.textContent = paused ? 'Resume' : 'Pause';
  elements.pause.classList.toggle('active', paused);
}

function onEpisodeEnd(hud, nowMs) {
  state.endHandled = true;
  state.lastEpisode = hud;
  state.episodesFinished += 1;
  state.lastOutcome = hud.outcome ?? 'ended';
  if (hud.success) state.successes += 1;
  elements.overlay.hidden = false;
  elements.overlay.className = hud.success ? 'success' : 'failure';
  elements.overlay.textContent = `${state.lastOutcome.replaceAll('_', ' ')} · return ${fmt(hud.return, 1)}`;
  state.autoResetAtMs = nowMs + AUTO_RESET_DELAY_MS;
}

function updateHud(hud) {
  const set = (id, text) => {
    document.getElementById(id).textContent = text;
  };
  const [dx, dy, dz, dvx, dvy, dt] = hud.observation;
  set('hud-t', fmt(hud.t_s));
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

  const badge = elements.outcome;
  if (hud.done) {
    badge.textContent = (hud.outcome ?? 'ended').replaceAll('_', ' ');
    badge.className = `badge ${hud.success ? 'success' : 'failure'}`;
  } else if (state.paused) {
    badge.textContent = 'paused';
    badge.className = 'badge paused';
  } else {
    badge.textContent = 'flying';
    badge.className = 'badge running';
  }
  elements.episodes.textContent =
    `episode ${state.episodeIdx} · ${state.successes}/${state.episodesFinished} landed`;
  elements.statusLine.textContent = `seed ${hud.seed} · ${hud.pilot} pilot · ×${speed} speed`;
}

function resizeCanvas() {
  const canvas = elements.canvas;
  const dpr = window.devicePixelRatio || 1;
  const width = Math.max(1, Math.round(canvas.clientWidth * dpr));
  const height = Math.max(1, Math.round(canvas.clientHeight * dpr));
  if (canvas.width !== width || canvas.height !== height) {
    canvas.width = width;
    canvas.height = height;
  }
}

function frame(nowMs) {
  const dtS = state.lastFrameMs === null ? 0 : Math.min((nowMs - state.lastFrameMs) / 1000, MAX_FRAME_DT_S);
  state.lastFrameMs = nowMs;
  try {
    resizeCanvas();
    if (!state.paused) {
      const cmd = keyboardCommand();
      state.view.advance(dtS * speed, elements.pilot.value, cmd.vx, cmd.vy, cmd.vz);
    }
    state.view.render();
    const hud = JSON.parse(state.view.hud_json());
    state.hud = hud;
    if (hud.done && !state.endHandled) onEpisodeEnd(hud, nowMs);
    if (state.autoResetAtMs !== null && !state.paused && nowMs >= state.autoResetAtMs) {
      resetEpisode(currentSeed() + 1);
    }
    updateHud(state.hud);
    state.frames += 1;
  } catch (error) {
    if (!isControlFlowMessage(error)) {
      showError(error);
      return;
    }
  }
  requestAnimationFrame(frame);
}

function showError(error) {
  state.error = String(error && error.message ? error.message : error);
  elements.loadError.hidden = false;
  elements.loadError.textContent = `Live view stopped: ${state.error}`;
  console.error(error);
}

function wireControls() {
  elements.scenario.addEventListener('change', (e) => {
    applyScenario();
    e.target.blur();
  });
  elements.pilot.addEventListener('change', (e) => {
    state.keys.clear();
    e.target.blur();
  });
  elements.seed.addEventListener('change', () => resetEpisode(currentSeed()));
  elements.reset.addEventListener('click', (e) => {
    resetEpisode(currentSeed());
    e.target.blur();
  });
  elements.pause.addEventListener('click', (e) => {
    setPaused(!state.paused);
    e.target.blur();
  });

  const typing = (e) => e.target instanceof HTMLInputElement || e.target instanceof HTMLSelectElement;
  const driving = new Set(['ArrowUp', 'ArrowDown', 'ArrowLeft', 'ArrowRight', 'KeyW', 'KeyA', 'KeyS', 'KeyD', 'KeyR', 'KeyF']);
  window.addEventListener('keydown', (e) => {
    if (typing(e)) return;
    if (e.code === 'Space') {
      setPaused(!state.paused);
      e.preventDefault();
    } else if (driving.has(e.code)) {
      state.keys.add(e.code);
      e.preventDefault();
    }
  });
  window.addEventListener('keyup', (e) => state.keys.delete(e.code));
  window.addEventListener('blur', () => state.keys.clear());

  let drag = null;
  elements.canvas.addEventListener('pointerdown', (e) => {
    drag = { x: e.clientX, y: e.clientY };
    elements.canvas.setPointerCapture(e.pointerId);
    elements.canvas.focus();
  });
  elements.canvas.addEventListener('pointermove', (e) => {
    if (!drag) return;
    state.view.orbit(e.clientX - drag.x, e.clientY - drag.y);
    drag = { x: e.clientX, y: e.clientY };
  });
  elements.canvas.addEventListener('pointerup', () => {
    drag = null;
  });
  elements.canvas.addEventListener(
    'wheel',
    (e) => {
      state.view.zoom(Math.exp(clamp(e.deltaY, -200, 200) * 0.001));
      e.preventDefault();
    },
    { passive: false },
  );
}

function applyUrlParams() {
  const scenario = params.get('scenario');
  if (scenario && [...elements.scenario.options].some((o) => o.value === scenario)) elements.scenario.value = scenario;
  const pilot = params.get('pilot');
  if (pilot && [...elements.pilot.options].some((o) => o.value === pilot)) elements.pilot.value = pilot;
  const seed = params.get('seed');
  if (seed !== null && Number.isFinite(Number(seed))) elements.seed.value = String(Math.max(0, Math.floor(Number(seed))));
}

// What the browser tests (and a curious person in the console) can read.
window.landingLab = {
  get ready() {
    return state.view !== null;
  },
  get error() {
    return state.error;
  },
  hud: () => state.hud,
  get episodesFinished() {
    return state.episodesFinished;
  },
  get successes() {
    return state.successes;
  },
  get lastOutcome() {
    return state.lastOutcome;
  },
  get lastEpisode() {
    return state.lastEpisode;
  },
  get frames() {
    return state.frames;
  },
  get paused() {
    return state.paused;
  },
  speed,
  episodeLog: () => JSON.parse(state.view.episode_log_json()),
  bench: (nSteps) => wasm.bench_steps_per_second(nSteps),
};

async function main() {
  try {
    wasm = await import('./pkg/sim_wasm.js');
  } catch (error) {
    throw new Error(`could not load ./pkg/sim_wasm.js (build it with scripts/build-wasm.sh): ${error.message ?? error}`);
  }
  try {
    await wasm.default();
  } catch (error) {
    if (!isControlFlowMessage(error)) throw error;
  }
  applyUrlParams();
  state.view = new wasm.LiveView('view', wasm.scenario_config_json(elements.scenario.value));
  resetEpisode(currentSeed());
  wireControls();
  requestAnimationFrame(frame);
}

main().catch(showError);
