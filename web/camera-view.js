// The downward camera panel of the live view: the wasm pipeline's grey frame, scaled up,
// with the detector's box (solid) and the true box (dashed), and the estimate beside the
// truth. The pixels and boxes come from sim-wasm (the same code the server trains with).

const fmt = (x, digits = 2) => (x === null || x === undefined || !Number.isFinite(x) ? '—' : x.toFixed(digits));

export class CameraPanel {
  /**
   * @param canvas a <canvas> for the image
   * @param caption an element for the estimate's text
   * @param pilotPerception what the pilot flew on, where it differs from what the view runs:
   *   a replay runs the pipeline beside every recorded flight, a ground-truth run's too
   */
  constructor(canvas, caption, pilotPerception = null) {
    this.canvas = canvas;
    this.caption = caption;
    this.ctx = canvas.getContext('2d');
    this.image = null;
    this.scratch = document.createElement('canvas');
    this.pilotPerception = pilotPerception;
  }

  /** Draws the camera now; `truth` is the HUD's observation when the pilot sees the truth. */
  draw(view, hud) {
    const info = JSON.parse(view.camera_json());
    const pixels = view.camera_pixels();
    const { width_px: w, height_px: h } = info;
    if (!this.image || this.image.width !== w || this.image.height !== h) {
      this.image = new ImageData(w, h);
      this.scratch.width = w;
      this.scratch.height = h;
    }
    const rgba = this.image.data;
    for (let i = 0; i < w * h; i += 1) {
      const v = pixels[i];
      rgba[4 * i] = v;
      rgba[4 * i + 1] = v;
      rgba[4 * i + 2] = v;
      rgba[4 * i + 3] = 255;
    }
    this.scratch.getContext('2d').putImageData(this.image, 0, 0);
    const scale = this.canvas.width / w;
    // Resizing a canvas clears and reallocates it: only when the frame's shape changes.
    const height = Math.round(h * scale);
    if (this.canvas.height !== height) this.canvas.height = height;
    const ctx = this.ctx;
    ctx.imageSmoothingEnabled = false;
    ctx.drawImage(this.scratch, 0, 0, this.canvas.width, this.canvas.height);
    const box = (b, colour, dash) => {
      if (!b) return;
      ctx.setLineDash(dash);
      ctx.strokeStyle = colour;
      ctx.lineWidth = 2;
      ctx.strokeRect(b.x_min_px * scale, b.y_min_px * scale, (b.x_max_px - b.x_min_px) * scale, (b.y_max_px - b.y_min_px) * scale);
    };
    box(info.true_box_px, '#7fdc7f', [5, 4]);
    box(info.detection_px, '#ffb000', []);
    ctx.setLineDash([]);
    const e = info.estimate;
    if (info.perception !== 'vision') {
      this.caption.textContent = 'perception: ground-truth · the pilot reads the exact state (dashed: the LP\'s true box)';
    } else if (e) {
      const truth = hud?.truth;
      const lost = info.track_lost ? ' · track lost: predicting' : '';
      const flewOn = this.pilotPerception ?? info.perception;
      const estimate = flewOn === 'vision' ? 'estimate' : 'pipeline estimate (not flown)';
      this.caption.textContent =
        `perception: ${flewOn}${lost} · ${estimate} dx ${fmt(e.dx_m)} dy ${fmt(e.dy_m)} dz ${fmt(e.dz_m)} m, LP ${fmt(e.lp_velocity_mps[0])}, ${fmt(e.lp_velocity_mps[1])} m/s` +
        (truth ? ` · truth dx ${fmt(truth.dx_m)} dy ${fmt(truth.dy_m)} dz ${fmt(truth.dz_m)} m` : '');
    }
    return info;
  }
}
