// Landing Lab live view: loads the wasm build of the simulator, owns the animation
// loop, the controls and the HUD. All simulation and drawing happen in wasm
// (sim-wasm's LiveView); this file only moves input in and numbers out.

import { api, parseJson } from './dashboard/api.js';
import { RunLink, shareRecording } from './live-run.js';
import { CameraPanel } from './camera-view.js';
import { buildHud, fmt, isControlFlowMessage, loadSimWasm, resizeCanvas, showHudRows, wireOrbit } from './view-common.js';

// Imported in main(), so a missing build shows a message instead of a blank page.
let wasm = null;

const AUTO_RESET_DELAY_MS = 2000;
// Longest real-time step fed to the simulator per frame, so a stalled tab does not
// fast-forward through an episode when it wakes up.
const MAX_FRAME_DT_S = 0.1;
const KEY_HORIZONTAL_MPS = 1.0;
const KEY_VERTICAL_MPS = 0.5;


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
  perception: document.getElementById('perception'),
  camera: document.getElementById('camera'),
  cameraCaption: document.getElementById('camera-caption'),
  pilot: document.getElementById('pilot'),
  seed: document.getElementById('seed'),
  reset: document.getElementById('reset'),
  pause: document.getElementById('pause'),
  outcome: document.getElementById('outcome'),
  episodes: document.getElementById('episodes'),
  statusLine: document.getElementById('status-line'),
  runForm: document.getElementById('run-form'),
  runId: document.getElementById('run-id'),
  runInfo: document.getElementById('run-info'),
  advice: document.getElementById('advice'),
  adviceBadge: document.getElementById('advice-badge'),
  adviceCount: document.getElementById('advice-count'),
  adviceUpload: document.getElementById('advice-upload'),
  share: document.getElementById('share-replay'),
  shareLink: document.getElementById('share-link'),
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
  // Keys held through the on-screen advice buttons.
  buttonKeys: new Set(),
  error: null,
  run: null, // RunLink once the page has the view
  // The `POST /api/recordings` body of the last finished episode (for sharing).
  lastRecordingJson: null,
  lastShareUrl: null,
  // The linked run's SimConfig JSON (the `run` scenario).
  runSimJson: null,
  shownPending: null,
  // Set when a run is linked (the Policy pilot is what a linked run is for), cleared when
  // the user picks a pilot: the run's first checkpoint then takes over from the baseline.
  wantPolicy: false,
  // The checkpoint and pilot the run panel last described.
  shownFlying: null,
};

function clamp(x, lo, hi) {
  return Math.min(hi, Math.max(lo, x));
}

/** Seeds are u64: one past the largest. */
const SEED_END = 2n ** 64n;

/** A seed as typed (the seed box, the link's `seed`): a u64 as a BigInt, so that a training
 * episode's 19-digit seed flies exactly that episode; 0 for anything else. */
function parseSeed(text) {
  const t = String(text).trim();
  if (/^\d+$/.test(t)) {
    const n = BigInt(t);
    return n < SEED_END ? n : 0n;
  }
  const n = Math.floor(Number(t));
  return Number.isSafeInteger(n) && n >= 0 ? BigInt(n) : 0n;
}

function currentSeed() {
  return parseSeed(elements.seed.value);
}

function keyboardCommand() {
  const k = new Set([...state.keys, ...state.buttonKeys]);
  const axis = (plus, minus) => (plus.some((c) => k.has(c)) ? 1 : 0) - (minus.some((c) => k.has(c)) ? 1 : 0);
  // World frame ENU; the UGV starts heading +x, which the chase camera looks along.
  return {
    vx: KEY_HORIZONTAL_MPS * axis(['ArrowUp', 'KeyW'], ['ArrowDown', 'KeyS']),
    vy: KEY_HORIZONTAL_MPS * axis(['ArrowLeft', 'KeyA'], ['ArrowRight', 'KeyD']),
    vz: KEY_VERTICAL_MPS * axis(['KeyR'], ['KeyF']),
  };
}

function scenarioConfigJson(name) {
  return name === 'run' && state.runSimJson ? state.runSimJson : wasm.scenario_config_json(name);
}

function applyPerception() {
  state.view.set_perception(elements.perception.value);
  resetEpisode(currentSeed());
}

function applyScenario() {
  state.view.set_config(scenarioConfigJson(elements.scenario.value));
  resetEpisode(currentSeed());
}

/** Offers (and selects) the linked run's own training config as the scenario. */
function useRunScenario(run) {
  state.runSimJson = run.config.sim ? JSON.stringify(run.config.sim) : wasm.scenario_config_json(run.config.scenario);
  let option = [...elements.scenario.options].find((o) => o.value === 'run');
  if (!option) {
    option = document.createElement('option');
    option.value = 'run';
    elements.scenario.prepend(option);
  }
  option.textContent = `Run ${run.id}: its training config`;
  elements.scenario.value = 'run';
  applyScenario();
}

function resetEpisode(seed) {
  // A reset before the first step (a new scenario, a new pilot) starts no new episode.
  if (state.hud !== null && state.hud.step_idx > 0) state.episodeIdx += 1;
  elements.seed.value = String(seed);
  state.view.reset(seed);
  state.endHandled = false;
  state.autoResetAtMs = null;
  elements.overlay.hidden = true;
  state.hud = parseJson(state.view.hud_json());
}

/** Counts episodes from 1 again: the episode in flight is the first. */
function restartTally() {
  state.episodeIdx = 1;
  state.episodesFinished = 0;
  state.successes = 0;
}

function setPaused(paused) {
  state.paused = paused;
  elements.pause.textContent = paused ? 'Resume' : 'Pause';
  elements.pause.classList.toggle('active', paused);
}

function onEpisodeEnd(hud, nowMs) {
  state.endHandled = true;
  try {
    state.lastRecordingJson = state.view.recording_json();
    elements.share.disabled = false;
    elements.shareLink.textContent = '';
  } catch (error) {
    state.lastRecordingJson = null;
  }
  // Sent before the auto-reset: the log is read synchronously here.
  if (hud.pilot === 'policy' && hud.advised_steps > 0 && state.run.acceptsAdvice) state.run.sendAdvisedEpisode();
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
  showHudRows(hud);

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
  const flying = `${hud.pilot}:${hud.policy_checkpoint_id}`;
  if (hud.policy_pending !== state.shownPending || flying !== state.shownFlying) {
    state.shownPending = hud.policy_pending;
    state.shownFlying = flying;
    updateRunPanel();
  }
  if (hud.pilot === 'policy') {
    const advising = hud.advice_active && !hud.done;
    elements.adviceBadge.textContent = advising ? 'advice active' : `${hud.advised_steps} advised steps`;
    elements.adviceBadge.className = `badge ${advising ? 'advising' : 'idle'}`;
  }
}

function updateRunPanel() {
  const link = state.run;
  const policyOption = [...elements.pilot.options].find((o) => o.value === 'policy');
  policyOption.disabled = !(link && link.policy);
  if (!link || !link.run) {
    elements.advice.hidden = true;
    return;
  }
  const r = link.run;
  const p = link.policy;
  // The run's first checkpoint takes over from the baseline once it arrives.
  if (p && state.wantPolicy && elements.pilot.value !== 'policy') {
    state.wantPolicy = false;
    elements.pilot.value = 'policy';
    resetEpisode(currentSeed());
    // Another pilot from here on: the baseline's episodes (and the one cut short) are not its.
    restartTally();
  }
  const parts = [`run ${r.id}: ${r.algo}, scenario ${r.scenario.toUpperCase()}, ${r.status}, ${r.episodes_done}/${r.episodes_total} episodes`];
  const hud = state.hud;
  const after = (c) => `#${c.checkpoint_id} (after ${c.episode_idx} episodes)`;
  const pilotName = elements.pilot.selectedOptions[0]?.textContent ?? elements.pilot.value;
  const flyingId = hud?.pilot === 'policy' ? hud.policy_checkpoint_id : null;
  if (p && flyingId !== null && flyingId !== undefined && hud.policy_pending) parts.push(`flying checkpoint #${flyingId}; ${after(p)} takes over at the next episode`);
  else if (p && flyingId !== null && flyingId !== undefined) parts.push(`flying checkpoint ${after(p)}`);
  else if (p) parts.push(`checkpoint ${after(p)} loaded; ${pilotName} flies (pick the Policy pilot to fly it)`);
  else if (['queued', 'running'].includes(r.status)) parts.push(`no policy checkpoint yet: ${pilotName} flies until the first one arrives, after a few episodes`);
  else parts.push(`the run stored no policy checkpoint: ${pilotName} flies`);
  if (link.message) parts.push(link.message);
  parts.push(link.acceptsAdvice ? 'accepts web advice' : 'takes no web advice (advice is flown, not sent)');
  elements.runInfo.textContent = parts.join(' · ');
  elements.advice.hidden = !p;
  elements.adviceCount.textContent = `advised episodes received: ${link.accepted ?? '—'}`;
  const u = link.lastUpload;
  elements.adviceUpload.className = `run-info ${u ? (u.ok ? 'ok' : 'bad') : ''}`;
  elements.adviceUpload.replaceChildren();
  if (u) {
    elements.adviceUpload.append(u.text);
    if (u.recordingId) {
      const a = document.createElement('a');
      a.href = `/replay/${u.recordingId}`;
      a.textContent = ' replay';
      elements.adviceUpload.append(' ·', a);
    }
  }
}

async function linkRun(id) {
  elements.runInfo.textContent = `loading run ${id}…`;
  state.wantPolicy = true; // switched to as soon as the run has a checkpoint (updateRunPanel)
  try {
    await state.run.connect(id);
    if (!params.get('scenario')) useRunScenario(state.run.run);
    // The camera pipeline the run trained with (its detector, depth and velocity stages).
    state.view.set_vision_config(JSON.stringify(state.run.run.config?.vision ?? {}));
    // The run's policy flies with what it was trained with, unless the URL says otherwise.
    if (!params.get('perception')) {
      elements.perception.value = state.run.run.config?.perception ?? 'ground-truth';
      applyPerception();
    }
    // A linked run is a new setup (its scenario, its pilot): the tally starts again.
    restartTally();
  } catch (error) {
    elements.runInfo.textContent = `cannot link run ${id}: ${error.message ?? error}`;
  }
  updateRunPanel();
}


function frame(nowMs) {
  const dtS = state.lastFrameMs === null ? 0 : Math.min((nowMs - state.lastFrameMs) / 1000, MAX_FRAME_DT_S);
  state.lastFrameMs = nowMs;
  try {
    resizeCanvas(elements.canvas);
    if (!state.paused) {
      const cmd = keyboardCommand();
      state.view.advance(dtS * speed, elements.pilot.value, cmd.vx, cmd.vy, cmd.vz);
    }
    state.view.render();
    const hud = parseJson(state.view.hud_json());
    state.hud = hud;
    state.camera.draw(state.view, hud);
    if (hud.done && !state.endHandled) onEpisodeEnd(hud, nowMs);
    if (state.autoResetAtMs !== null && !state.paused && nowMs >= state.autoResetAtMs) {
      resetEpisode((currentSeed() + 1n) % SEED_END);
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
  elements.perception.addEventListener('change', (e) => {
    applyPerception();
    e.target.blur();
  });
  elements.pilot.addEventListener('change', (e) => {
    state.wantPolicy = false; // the user's choice stands
    state.keys.clear();
    updateRunPanel();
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

  elements.runForm.addEventListener('submit', (e) => {
    e.preventDefault();
    const id = Math.floor(Number(elements.runId.value));
    if (Number.isFinite(id) && id > 0) linkRun(id);
    elements.runId.blur();
  });
  for (const button of elements.advice.querySelectorAll('button[data-key]')) {
    const key = button.dataset.key;
    const release = () => {
      state.buttonKeys.delete(key);
      button.classList.remove('held');
    };
    button.addEventListener('pointerdown', (e) => {
      state.buttonKeys.add(key);
      button.classList.add('held');
      button.setPointerCapture(e.pointerId);
    });
    button.addEventListener('pointerup', release);
    button.addEventListener('pointercancel', release);
  }
  elements.share.addEventListener('click', async () => {
    if (!state.lastRecordingJson) return;
    elements.share.disabled = true;
    try {
      const url = await shareRecording(state.lastRecordingJson, state.run.run?.id);
      state.lastShareUrl = url;
      elements.shareLink.className = 'run-info ok';
      elements.shareLink.replaceChildren();
      const a = document.createElement('a');
      a.href = url;
      a.textContent = url;
      elements.shareLink.append('replay link: ', a);
    } catch (error) {
      elements.shareLink.className = 'run-info bad';
      elements.shareLink.textContent = `could not share: ${error.message ?? error}`;
      elements.share.disabled = false;
    }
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

  wireOrbit(elements.canvas, () => state.view);
}

function applyUrlParams() {
  const scenario = params.get('scenario');
  if (scenario && [...elements.scenario.options].some((o) => o.value === scenario)) elements.scenario.value = scenario;
  const pilot = params.get('pilot');
  if (pilot && [...elements.pilot.options].some((o) => o.value === pilot && !o.disabled)) elements.pilot.value = pilot;
  const seed = params.get('seed');
  if (seed !== null) elements.seed.value = String(parseSeed(seed));
  const perception = params.get('perception');
  if (perception && [...elements.perception.options].some((o) => o.value === perception)) elements.perception.value = perception;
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
  camera: () => JSON.parse(state.view.camera_json()),
  visionConfig: () => JSON.parse(state.view.vision_config_json()),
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
  episodeLog: () => parseJson(state.view.episode_log_json()),
  get run() {
    const link = state.run;
    return link && { runId: link.run?.id ?? null, policy: link.policy, accepted: link.accepted, lastUpload: link.lastUpload };
  },
  get lastShareUrl() {
    return state.lastShareUrl;
  },
  bench: (nSteps) => wasm.bench_steps_per_second(nSteps),
  /** Steps/s with the linked run's policy flying (simulation + actor forward pass). */
  benchPolicy: async (nSteps) => {
    const id = state.run?.policy?.checkpoint_id;
    if (id === undefined) throw new Error('no policy loaded');
    return wasm.bench_policy_steps_per_second(await api.checkpointBytes(id), nSteps);
  },
};

async function main() {
  wasm = await loadSimWasm((message) => {
    elements.loadError.hidden = false;
    elements.loadError.textContent = message;
  });
  applyUrlParams();
  state.view = new wasm.LiveView('view', wasm.scenario_config_json(elements.scenario.value));
  state.run = new RunLink(state.view, updateRunPanel);
  state.camera = new CameraPanel(elements.camera, elements.cameraCaption);
  if (elements.perception.value !== 'ground-truth') state.view.set_perception(elements.perception.value);
  resetEpisode(currentSeed());
  wireControls();
  requestAnimationFrame(frame);
  const runId = Math.floor(Number(params.get('run')));
  if (Number.isFinite(runId) && runId > 0) {
    elements.runId.value = String(runId);
    await linkRun(runId);
  }
}

buildHud(document.getElementById('hud-rows'), ['t', 't', 's', '0.00']);
main().catch(showError);
