// Landing Lab replay page (/replay/<id>): fetches a recording, re-simulates it in wasm
// with the same simulator code as the server, shows whether the final-state hash
// verifies, and plays it with play/pause, scrubbing and speed. All simulation and
// drawing happen in wasm (sim-wasm's ReplayView).

import { buildHud, fmt, loadSimWasm, resizeCanvas, showHudRows, wireOrbit } from '/view-common.js';
import { CameraPanel } from '/camera-view.js';

const MAX_FRAME_DT_S = 0.1;

const el = (id) => document.getElementById(id);
const elements = {
  canvas: el('view'),
  overlay: el('overlay'),
  loadError: el('load-error'),
  verify: el('verify'),
  meta: el('meta'),
  hashes: el('hashes'),
  play: el('play'),
  restart: el('restart'),
  scrub: el('scrub'),
  speed: el('speed'),
  outcome: el('outcome'),
  clock: el('clock'),
};

const state = { view: null, ready: false, recording: null, playing: true, t: 0, duration: 0, lastMs: null, frames: 0, error: null, hud: null };


function recordingId() {
  const parts = window.location.pathname.split('/').filter(Boolean);
  return parts[0] === 'replay' && parts[1] ? decodeURIComponent(parts[1]) : new URLSearchParams(window.location.search).get('id');
}

function setPlaying(playing) {
  state.playing = playing;
  elements.play.textContent = playing ? 'Pause' : 'Play';
}

function seek(t) {
  state.t = Math.min(Math.max(0, t), state.duration);
  state.view.seek(state.t);
}

function showHud() {
  const hud = JSON.parse(state.view.hud_json());
  state.hud = hud;
  showHudRows(hud);
  elements.clock.textContent = `${fmt(state.t)} / ${fmt(state.duration)} s`;
  if (hud.done) {
    elements.outcome.textContent = (hud.outcome ?? 'ended').replaceAll('_', ' ');
    elements.outcome.className = `badge ${hud.success ? 'success' : 'failure'}`;
  } else {
    elements.outcome.textContent = state.playing ? 'playing' : 'paused';
    elements.outcome.className = `badge ${state.playing ? 'running' : 'paused'}`;
  }
  if (document.activeElement !== elements.scrub) elements.scrub.value = String(state.t);
}


function frame(nowMs) {
  const dt = state.lastMs === null ? 0 : Math.min((nowMs - state.lastMs) / 1000, MAX_FRAME_DT_S);
  state.lastMs = nowMs;
  try {
    resizeCanvas(elements.canvas);
    if (state.playing) {
      seek(state.t + dt * Number(elements.speed.value));
      if (state.t >= state.duration) setPlaying(false);
    }
    state.view.render();
    showHud();
    if (state.camera) state.camera.draw(state.view, state.hud);
    state.frames += 1;
  } catch (error) {
    showError(error);
    return;
  }
  requestAnimationFrame(frame);
}

/** Nothing to replay (an unknown link, a recording that failed to load): the page shows only
 * what happened, without the player's controls, which would play nothing. */
function showError(error) {
  state.error = String(error && error.message ? error.message : error);
  document.body.classList.add('no-replay');
  elements.loadError.hidden = false;
  elements.loadError.replaceChildren(
    error?.missing ? 'No such replay' : 'Replay unavailable',
    Object.assign(document.createElement('small'), {
      textContent: error?.missing
        ? `${state.error}: the link may be mistyped, or the recording was deleted with its run.`
        : state.error,
    }),
    Object.assign(document.createElement('a'), { href: '/', textContent: 'open the dashboard' }),
  );
  console.error(error);
}

function wire() {
  elements.play.addEventListener('click', (e) => {
    if (!state.playing && state.t >= state.duration) seek(0);
    setPlaying(!state.playing);
    e.target.blur();
  });
  elements.restart.addEventListener('click', (e) => {
    seek(0);
    setPlaying(true);
    e.target.blur();
  });
  elements.scrub.addEventListener('input', () => {
    setPlaying(false);
    seek(Number(elements.scrub.value));
  });
  window.addEventListener('keydown', (e) => {
    if (e.target instanceof HTMLSelectElement) return;
    if (e.code === 'Space') {
      setPlaying(!state.playing);
      e.preventDefault();
    } else if (e.code === 'ArrowLeft' || e.code === 'ArrowRight') {
      setPlaying(false);
      seek(state.t + (e.code === 'ArrowLeft' ? -0.5 : 0.5));
      e.preventDefault();
    }
  });
  wireOrbit(elements.canvas, () => state.view);
}

// Seeds are 64-bit, past JavaScript's exact integers: the digits come from the text.
function describe(rec, seedText) {
  const parts = [`${rec.kind} episode`, `seed ${seedText ?? rec.seed}`, `${rec.actions.length} steps`];
  if (rec.run_id !== null) parts.push(`run ${rec.run_id}`);
  // Numbered from 1 for people (the API's episode_idx counts from 0).
  if (rec.episode_idx !== null && rec.kind === 'training') parts.push(`training episode ${rec.episode_idx + 1}`);
  if (rec.evaluation_id !== null) parts.push(`evaluation ${rec.evaluation_id}, trial ${rec.episode_idx + 1}`);
  if (rec.policy_checkpoint_id !== null) parts.push(`policy checkpoint #${rec.policy_checkpoint_id}`);
  parts.push(`recorded ${rec.created_at.replace('T', ' ').slice(0, 19)} UTC`);
  return parts.join(' · ');
}

// What the browser tests can read.
window.landingLabReplay = {
  /** The page is set up: the recording re-simulated, its verdict shown, the controls wired. */
  get ready() {
    return state.ready;
  },
  get error() {
    return state.error;
  },
  get verified() {
    return state.view ? state.view.verified() : null;
  },
  camera: () => JSON.parse(state.view.camera_json()),
  get frames() {
    return state.frames;
  },
  get t() {
    return state.t;
  },
  get duration() {
    return state.duration;
  },
  get playing() {
    return state.playing;
  },
  hud: () => state.hud,
  recording: () => state.recording,
};

// The camera panel always runs the vision pipeline over the recorded flight; what it says
// depends on what the recorded run's pilot flew on (replay.html's text when no run is known).
const CAMERA_HINTS = {
  vision: "The downward camera during this flight, and what the vision pipeline, with the run's own settings, made of it: the estimates this pilot flew on.",
  'ground-truth': "The downward camera during this flight, and what the vision pipeline would make of it. This run's pilot read the exact state (ground truth), not these estimates.",
};

async function main() {
  const id = recordingId();
  if (!id) throw new Error('no recording id in the link');
  const response = await fetch(`/api/recordings/${encodeURIComponent(id)}`);
  if (!response.ok) {
    const body = await response.json().catch(() => ({}));
    if (response.status === 404) throw Object.assign(new Error(`there is no recording ${id}`), { missing: true });
    throw new Error(body.error ?? `HTTP ${response.status}`);
  }
  const text = await response.text();
  state.recording = JSON.parse(text);
  const wasm = await loadSimWasm((message) => {
    elements.loadError.hidden = false;
    elements.loadError.textContent = message;
  });
  state.view = new wasm.ReplayView('view', text);
  // The camera panel runs the recorded run's own pipeline settings (the defaults when the
  // episode has no run, or the run is gone).
  let pilotPerception = null;
  if (state.recording.run_id) {
    const run = await fetch(`/api/runs/${state.recording.run_id}`).then((r) => (r.ok ? r.json() : null)).catch(() => null);
    if (run?.config?.vision) state.view.set_vision_config(JSON.stringify(run.config.vision));
    const hint = CAMERA_HINTS[run?.config?.perception];
    if (hint) {
      document.querySelector('#camera-panel .hint').textContent = hint;
      pilotPerception = run.config.perception;
    }
  }
  state.camera = new CameraPanel(document.getElementById('camera'), document.getElementById('camera-caption'), pilotPerception);
  state.duration = state.view.duration_s();
  elements.scrub.max = String(state.duration);
  elements.meta.textContent = describe(state.recording, text.match(/"seed":\s*(\d+)/)?.[1]);
  const ok = state.view.verified();
  elements.verify.textContent = ok ? 'hash verified' : 'hash mismatch';
  elements.verify.className = `badge ${ok ? 'success' : 'failure'}`;
  elements.hashes.textContent = ok
    ? `re-simulated ${state.view.steps()} steps here; final state ${state.view.replayed_hash()} = recorded`
    : `re-simulated final state ${state.view.replayed_hash()}, recorded ${state.view.recorded_hash()}: this build's simulator differs from the recorder's`;
  wire();
  state.ready = true;
  requestAnimationFrame(frame);
}

buildHud(document.getElementById('hud-rows'), ['step', 'step', '', '0']);
main().catch(showError);
