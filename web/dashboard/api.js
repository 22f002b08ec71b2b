// The dashboard's one door to the server's JSON API (/api). Errors come back as
// `ApiError { status, message, field }` so forms can put the message next to the field.

const TOKEN_KEY = 'landingLab.token';

export class ApiError extends Error {
  constructor(status, message, field) {
    super(message);
    this.status = status;
    this.field = field ?? null;
  }
}

/** JSON.parse that keeps integers beyond 2^53 (u64 seeds: a run's, an episode's) as their
 * exact decimal text instead of the nearest double (the reviver's source text, Chromium 114+). */
export function parseJson(text) {
  return JSON.parse(text, (_key, value, context) =>
    typeof value === 'number' && !Number.isSafeInteger(value) && Number.isInteger(value) && context?.source ? context.source : value);
}

/** A whole number typed into a form, for a JSON body: a Number while doubles hold it exactly,
 * beyond 2^53 its own digits (JSON.rawJSON), so a u64 seed arrives as typed; anything else as
 * `Number` reads it, for the server to refuse with its message. */
export function exactInteger(text) {
  const t = text.trim();
  const n = Number(t);
  if (/^\d+$/.test(t) && !Number.isSafeInteger(n) && typeof JSON.rawJSON === 'function') return JSON.rawJSON(BigInt(t).toString());
  return n;
}

export function token() {
  return localStorage.getItem(TOKEN_KEY) ?? '';
}

export function setToken(value) {
  if (value) localStorage.setItem(TOKEN_KEY, value);
  else localStorage.removeItem(TOKEN_KEY);
}

// `body` is an object to serialise, or a string that already is JSON (the wasm
// simulator's logs, sent byte for byte so no float is re-printed on the way). The server
// takes a mutating request (POST, PATCH, DELETE) only when it says JSON, with a body or without.
async function request(method, path, body) {
  const headers = {};
  if (body !== undefined || method !== 'GET') headers['Content-Type'] = 'application/json';
  if (token()) headers.Authorization = `Bearer ${token()}`;
  const payload = body === undefined ? undefined : typeof body === 'string' ? body : JSON.stringify(body);
  const response = await fetch(path, { method, headers, body: payload });
  if (response.status === 204) return null;
  const text = await response.text();
  let data = null;
  try {
    data = text ? parseJson(text) : null;
  } catch {
    data = null;
  }
  if (!response.ok) {
    const message = data?.error ?? `${method} ${path}: HTTP ${response.status}`;
    throw new ApiError(response.status, message, data?.field);
  }
  return data;
}

/** Where a run's files are downloaded from (each an attachment with its file name). */
export const downloads = {
  config: (id) => `/api/runs/${id}/config.json`,
  metricsCsv: (id) => `/api/runs/${id}/metrics.csv`,
  metricsJsonl: (id) => `/api/runs/${id}/metrics.jsonl`,
  checkpoint: (id) => `/api/checkpoints/${id}`,
  recording: (id) => `/api/recordings/${encodeURIComponent(id)}`,
};

export const api = {
  listRuns: (filter = {}) => {
    const q = new URLSearchParams({ limit: '500' });
    for (const [k, v] of Object.entries(filter)) if (v) q.set(k, v);
    return request('GET', `/api/runs?${q}`);
  },
  getRun: (id) => request('GET', `/api/runs/${id}`),
  createRun: (body) => request('POST', '/api/runs', body),
  cancelRun: (id) => request('POST', `/api/runs/${id}/cancel`),
  resumeRun: (id) => request('POST', `/api/runs/${id}/resume`),
  deleteRun: (id) => request('DELETE', `/api/runs/${id}`),
  /** Changes what `changes` names of a run's name, tags and notes. */
  updateRun: (id, changes) => request('PATCH', `/api/runs/${id}`, changes),
  episodes: (id, offset = 0, limit = 5000) => request('GET', `/api/runs/${id}/episodes?offset=${offset}&limit=${limit}`),
  /** Every episode of a run, paging through the API's 5000-row limit. */
  allEpisodes: async (id) => {
    const out = [];
    for (;;) {
      const page = await api.episodes(id, out.length, 5000);
      out.push(...page);
      if (page.length < 5000) return out;
    }
  },
  checkpoints: (id) => request('GET', `/api/runs/${id}/checkpoints`),
  /** A checkpoint's bytes (burn record + header), for the wasm policy. */
  checkpointBytes: async (id) => {
    const response = await fetch(`/api/checkpoints/${id}`);
    if (!response.ok) throw new ApiError(response.status, `checkpoint ${id}: HTTP ${response.status}`);
    return new Uint8Array(await response.arrayBuffer());
  },
  adviceCounts: (id) => request('GET', `/api/runs/${id}/advice`),
  submitAdvice: (id, json) => request('POST', `/api/runs/${id}/advice`, json),
  createRecording: (json) => request('POST', '/api/recordings', json),
  getRecording: (id) => request('GET', `/api/recordings/${encodeURIComponent(id)}`),
  evaluationRecordings: (id) => request('GET', `/api/evaluations/${id}/recordings`),
  evaluations: (id) => request('GET', `/api/runs/${id}/evaluations`),
  getEvaluation: (id) => request('GET', `/api/evaluations/${id}`),
  startEvaluation: (id, body) => request('POST', `/api/runs/${id}/evaluations`, body),
  compare: (groups) => request('GET', `/api/compare?groups=${encodeURIComponent(groups)}`),
  defaultConfig: () => request('GET', '/api/sim/default-config'),
  health: () => request('GET', '/api/health'),
  listStudies: () => request('GET', '/api/studies'),
  getStudy: (id) => request('GET', `/api/studies/${id}`),
  studyCells: (id) => request('GET', `/api/studies/${id}/cells`),
  createStudy: (body) => request('POST', '/api/studies', body),
  cancelStudy: (id) => request('POST', `/api/studies/${id}/cancel`),
  /** Deletes an ended study and, unless `keepRuns`, its runs. */
  deleteStudy: (id, keepRuns) => request('DELETE', `/api/studies/${id}${keepRuns ? '?keep_runs=true' : ''}`),
};

/** A run in one of these states trains no more: its event stream ends. */
export const FINAL_STATUSES = ['completed', 'failed', 'cancelled', 'interrupted'];

/**
 * Live events of a run (SSE): handlers for `snapshot`, `episode`, `checkpoint`, `best_policy`,
 * `status`. The server ends the stream once the run is final (after the snapshot, or after the
 * final `status`); EventSource would reconnect to an ended stream, so the source is closed
 * then, after the handler has seen the event. (A failed run that is resumed needs a new call.)
 */
export function runEvents(id, handlers) {
  const source = new EventSource(`/api/runs/${id}/events`);
  for (const name of new Set([...Object.keys(handlers), 'snapshot', 'status'])) {
    source.addEventListener(name, (event) => {
      const data = parseJson(event.data);
      handlers[name]?.(data);
      if ((name === 'snapshot' || name === 'status') && FINAL_STATUSES.includes(data?.status)) source.close();
    });
  }
  return source;
}
