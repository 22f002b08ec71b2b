// The live view's link to a training run: loads the run's latest policy checkpoint
// into the wasm simulator, picks up newer ones while the run trains (SSE `checkpoint`
// events), sends advised episodes to the run, and keeps the advised-episode count.
// The page (app.js) owns the animation loop; this module only talks to the server.

import { api, runEvents } from './dashboard/api.js';

export class RunLink {
  /**
   * @param view the wasm LiveView
   * @param onChange called after anything shown in the run panel changed
   */
  constructor(view, onChange) {
    this.view = view;
    this.onChange = onChange;
    this.run = null;
    this.policy = null; // PolicyInfo of the newest loaded checkpoint
    this.accepted = null; // advised episodes the run has received
    this.rejected = null;
    this.message = '';
    this.lastUpload = null; // { ok, text, recordingId }
    this.events = null;
    this.loading = null;
  }

  /** Links the view to run `id`: its ACOACH settings, its latest checkpoint, its live events. */
  async connect(id) {
    this.disconnect();
    this.run = await api.getRun(id);
    this.view.set_acoach_json(JSON.stringify(this.run.config.acoach ?? {}));
    await this.refreshCounts();
    // The latest periodic checkpoint: the policy as it trains (validation's best may be older).
    const checkpoints = (await api.checkpoints(id)).filter((c) => c.source !== 'validation');
    // Without one, the run panel says what flies until the first checkpoint event.
    if (checkpoints.length > 0) await this.loadCheckpoint(checkpoints[checkpoints.length - 1]);
    this.events = runEvents(id, {
      checkpoint: (e) => {
        if (this.run) this.run.episodes_done = Math.max(this.run.episodes_done, e.episode_idx);
        this.loadCheckpoint({ id: e.checkpoint_id, episode_idx: e.episode_idx }).catch((err) => this.fail(err));
      },
      status: (e) => {
        if (this.run) this.run.status = e.status;
        this.onChange();
      },
    });
    this.onChange();
  }

  disconnect() {
    if (this.events) this.events.close();
    this.events = null;
    this.run = null;
    this.policy = null;
  }

  get acceptsAdvice() {
    return Boolean(this.run && this.run.accepts_web_advice && ['queued', 'running'].includes(this.run.status));
  }

  async loadCheckpoint(meta) {
    if (this.policy && meta.id <= this.policy.checkpoint_id) return;
    const bytes = await api.checkpointBytes(meta.id);
    const info = JSON.parse(this.view.load_policy(bytes, meta.id));
    this.policy = { ...info, episode_idx: meta.episode_idx };
    this.message = '';
    this.onChange();
  }

  async refreshCounts() {
    if (!this.run) return;
    const c = await api.adviceCounts(this.run.id);
    this.accepted = c.accepted_episodes;
    this.rejected = c.rejected_episodes;
  }

  /** Sends a finished, policy-flown episode with advice to the run. */
  async sendAdvisedEpisode() {
    if (!this.acceptsAdvice) return;
    let body;
    try {
      body = this.view.advised_episode_json();
    } catch (error) {
      this.lastUpload = { ok: false, text: String(error.message ?? error) };
      this.onChange();
      return;
    }
    try {
      const r = await api.submitAdvice(this.run.id, body);
      this.accepted = r.accepted_episodes;
      this.lastUpload = {
        ok: true,
        text: `sent: ${r.advised_steps} advised steps, ${r.transitions} transitions`,
        recordingId: r.recording_id,
      };
    } catch (error) {
      this.lastUpload = { ok: false, text: `not accepted: ${error.message}` };
      await this.refreshCounts().catch(() => {});
    }
    this.onChange();
  }

  fail(error) {
    this.message = `error: ${error.message ?? error}`;
    this.onChange();
  }
}

/** Shares a finished episode: stores it on the server and returns its replay URL. */
export async function shareRecording(recordingJson, runId) {
  const body = JSON.parse(recordingJson);
  if (runId !== undefined && runId !== null) body.run_id = runId;
  // Re-serialised here: numbers printed by serde as shortest f32 survive a JS round trip.
  const r = await api.createRecording(JSON.stringify(body));
  return new URL(r.url, window.location.href).href;
}
