// The operator console's painter: a dedicated worker that draws the robot's state as plots and the
// drawing pad, on the canvases the page hands it (OffscreenCanvas). The page's own thread is thus
// left to the pen's events, the socket and the video: with the plots and the pad drawn there, a
// pointer event waited behind them on its way to the robot. (The stamped frame numbers of the
// latency bench are read on the page's thread, which copies out only the stamp's rows: handing
// the worker each presented frame, as a VideoFrame, held the decoder's frames and made glass to
// glass 50 % longer.) What the page and the painter say to each other:
//
//   page -> painter  {t: 'canvases', c: {id: OffscreenCanvas}}    once, transferred
//                    {t: 'size', id, w, h, dpr}                   a canvas's size in device pixels
//                    {t: 'reference', url}                        the reference shape under the pad
//                    the text of a state message                  as the console sent it
//   painter -> page  {t: 'status', phase, lat, quality, visible_ink, view, followed, states, plotUpdates}
//                    {t: 'measured', plot: [ms], errors: [text]}
//
// Times are milliseconds since the Unix epoch (performance.timeOrigin + performance.now(), the
// same base as the page's and the console's).
'use strict';

const IN_RANGE = 2;
const WINDOW_MS = 10000;          // the plots' scrolling window
const STATUS_MS = 200;            // the page hears the phase at once, the rest this often
// The plots are drawn 30 times a second, every other display frame at 60 Hz (the pad every frame
// it changes): each drawing hands the compositor the plots' pixels anew, work a machine without a
// GPU does on its processor. The time from a sample to its point on screen grows by 8 ms on
// average (the target allows 50 ms at the 95th percentile).
const PLOT_PERIOD_MS = 1000 / 30 - 4;
const C = ['#4f9de0', '#e0a43a', '#3fb37f', '#c678dd', '#e05a4f', '#56b6c2'];
const now = () => performance.timeOrigin + performance.now();

// A canvas handed over by the page, with the size the page last saw it at.
class Surface {
  constructor() { this.canvas = null; this.g = null; this.W = 1; this.H = 1; this.dpr = 1; this.resized = true; }
  attach(canvas) { this.canvas = canvas; this.g = canvas.getContext('2d'); this.resized = true; }
  size(w, h, dpr) {
    this.W = Math.max(1, w); this.H = Math.max(1, h); this.dpr = dpr || 1; this.resized = true;
  }
  // Whether there is something to draw on; the canvas takes its new size here.
  ready() {
    if (!this.canvas) return false;
    if (this.canvas.width !== this.W || this.canvas.height !== this.H) { this.canvas.width = this.W; this.canvas.height = this.H; }
    return true;
  }
}

class Strip {
  // A scrolling plot of the last WINDOW_MS of `series` (name, colour, dashed) against page time;
  // `fixed` is a range the axis always shows; with `centre`, series i is drawn less the mean of
  // series centre[i] when the axis was last set (a position's few millimetres of motion, not its
  // place in the cell).
  //
  // Drawn incrementally: the traces live on their own layer, which each frame scrolls left by
  // whole pixels and gets only the segments new since the last frame; the visible canvas is that
  // layer and the labels. Redrawing every point of every series each frame cost a machine without
  // a GPU more than half a core (16 series of 1 000 points, 60 times a second). The whole layer is
  // redrawn only when the axis must change: the data left it, or uses under 45 % of it, or the
  // canvas was resized, or (a centred plot) the mean moved off the axis's middle.
  constructor(series, fixed, centre) {
    this.surface = new Surface(); this.series = series; this.fixed = fixed; this.centre = centre;
    this.t = []; this.v = []; this.head = 0; this.base = 0;
    this.offset = new Float64Array(series.length);
    this.layer = null; this.lo = 0; this.hi = 1; this.t0 = 0;
    // The next sample to draw (counted over all pushed) and each series' dash phase.
    this.next = 0; this.dash = new Float64Array(series.length);
  }
  push(t, values) { this.t.push(t); this.v.push(values); }
  // The window's range with the offsets now in force.
  range(from) {
    let lo = Infinity, hi = -Infinity;
    const off = this.offset;
    for (let k = from; k < this.t.length; k++) {
      const v = this.v[k];
      for (let i = 0; i < v.length; i++) {
        const x = v[i] - off[i];
        if (Number.isFinite(x)) { if (x < lo) lo = x; if (x > hi) hi = x; }
      }
    }
    if (this.fixed) { lo = Math.min(lo, this.fixed[0]); hi = Math.max(hi, this.fixed[1]); }
    return [lo, hi];
  }
  draw(at) {
    const s = this.surface;
    if (!s.ready()) return;
    const cut = at - WINDOW_MS;
    while (this.head < this.t.length && this.t[this.head] < cut) this.head++;
    if (this.head > 2048) {
      this.t = this.t.slice(this.head); this.v = this.v.slice(this.head); this.base += this.head; this.head = 0;
    }
    const [lo, hi] = this.range(this.head);
    const span = this.hi - this.lo, mean = this.means();
    // A centred series' window mean more than a sixth of the axis off the offset it is drawn less.
    const drifted = mean !== null && this.centre.some((c, i) => Math.abs(mean[c] - this.offset[i]) > 0.15 * span);
    const rescale = s.resized || !this.layer || (Number.isFinite(lo) &&
      (lo < this.lo || hi > this.hi || (hi - lo) < 0.45 * span || drifted));
    if (rescale) this.redraw(at, lo, hi, mean); else this.scroll(at);
    this.label();
  }
  // Each series' mean over the window, for a centred plot with samples in it (else null).
  means() {
    const n = this.t.length - this.head;
    if (!this.centre || !n) return null;
    const sum = new Float64Array(this.series.length);
    for (let k = this.head; k < this.t.length; k++) for (let j = 0; j < sum.length; j++) sum[j] += this.v[k][j];
    for (let j = 0; j < sum.length; j++) sum[j] /= n;
    return sum;
  }
  // The whole layer anew: the offsets (from the window's `mean`, if centred), the axis (a quarter
  // of the data's range spare on each side, so that a drifting signal rescales seldom) and every
  // point in the window.
  redraw(at, lo, hi, mean) {
    const s = this.surface, { W, H } = s;
    s.resized = false;
    const off = this.offset;
    off.fill(0);
    if (mean !== null) {
      for (let i = 0; i < off.length; i++) off[i] = mean[this.centre[i]];
      [lo, hi] = this.range(this.head);
    }
    if (!Number.isFinite(lo)) { lo = 0; hi = 1; }
    if (hi - lo < 1e-6) { hi += 0.5; lo -= 0.5; }
    const pad = 0.25 * (hi - lo);
    this.lo = lo - pad; this.hi = hi + pad;
    if (!this.layer || this.layer.width !== W || this.layer.height !== H) this.layer = new OffscreenCanvas(W, H);
    const g = this.layer.getContext('2d');
    g.clearRect(0, 0, W, H);
    // The layer's left edge: the window's start, on a whole pixel of time.
    const msPerPx = WINDOW_MS / W;
    this.t0 = Math.floor((at - WINDOW_MS) / msPerPx) * msPerPx;
    this.zero(g, 0, W);
    this.dash.fill(0);
    this.next = this.base + this.head;
    this.segments(g);
  }
  // The layer moved left by the whole pixels the time has advanced, and the new segments drawn.
  scroll(at) {
    const { W, H } = this.surface, g = this.layer.getContext('2d');
    const msPerPx = WINDOW_MS / W;
    const shift = Math.floor((at - WINDOW_MS - this.t0) / msPerPx);
    if (shift > 0) {
      if (shift < W) {
        g.globalCompositeOperation = 'copy';
        g.drawImage(this.layer, -shift, 0);
        g.globalCompositeOperation = 'source-over';
      } else {
        g.clearRect(0, 0, W, H);
      }
      this.t0 += shift * msPerPx;
      this.zero(g, Math.max(0, W - shift), W);
    }
    this.segments(g);
  }
  // The zero line between x0 and x1, if the axis holds zero.
  zero(g, x0, x1) {
    if (!(this.lo < 0 && this.hi > 0)) return;
    const y = this.Y(0);
    g.strokeStyle = '#2c313a'; g.lineWidth = 1; g.setLineDash([]);
    g.beginPath(); g.moveTo(x0, y); g.lineTo(x1, y); g.stroke();
  }
  Y(v) { return this.surface.H - (v - this.lo) / (this.hi - this.lo) * this.surface.H; }
  // Every series from its last drawn sample to the newest (joined to the one before).
  segments(g) {
    const { W, dpr } = this.surface, off = this.offset, t0 = this.t0;
    const X = (t) => (t - t0) / WINDOW_MS * W;
    const from = Math.max(this.head, this.next - this.base - 1), to = this.t.length;
    if (to - from < 2) return;
    this.series.forEach((sr, i) => {
      g.strokeStyle = sr.colour; g.lineWidth = 1.5 * dpr;
      g.setLineDash(sr.dashed ? [4 * dpr, 3 * dpr] : []);
      g.lineDashOffset = this.dash[i];
      g.beginPath();
      let started = false, px = 0, py = 0, len = 0;
      for (let k = from; k < to; k++) {
        const x = this.v[k][i] - off[i];
        if (!Number.isFinite(x)) { started = false; continue; }
        const cx = X(this.t[k]), cy = this.Y(x);
        if (started) { g.lineTo(cx, cy); len += Math.hypot(cx - px, cy - py); } else { g.moveTo(cx, cy); started = true; }
        px = cx; py = cy;
      }
      g.stroke();
      this.dash[i] += len;
    });
    g.setLineDash([]);
    this.next = this.base + to;
  }
  // The visible canvas: the layer, the axis's ends and the legend.
  label() {
    const { g, W, H, dpr } = this.surface;
    g.clearRect(0, 0, W, H);
    g.drawImage(this.layer, 0, 0);
    g.fillStyle = '#8a919c'; g.font = `${10 * dpr}px system-ui, sans-serif`;
    g.fillText(this.hi.toPrecision(3), W - 48 * dpr, 12 * dpr); g.fillText(this.lo.toPrecision(3), W - 48 * dpr, H - 4 * dpr);
    let x = 6 * dpr;
    for (const sr of this.series) { g.fillStyle = sr.colour; g.fillText(sr.name, x, H - 4 * dpr); x += (sr.name.length * 6 + 10) * dpr; }
  }
}

const plots = {
  'plot-force': new Strip([{ name: 'measured', colour: C[0] }, { name: 'desired', colour: C[1], dashed: true },
    { name: 'contact', colour: C[2] }], [0, 1]),
  'plot-wrench': new Strip(['fx', 'fy', 'fz', 'tx', 'ty', 'tz'].map((n, i) => ({ name: n, colour: C[i] }))),
  'plot-pose': new Strip([
    { name: 'x', colour: C[0] }, { name: 'y', colour: C[1] }, { name: 'z', colour: C[2] },
    { name: 'x_d', colour: C[0], dashed: true }, { name: 'y_d', colour: C[1], dashed: true }, { name: 'z_d', colour: C[2], dashed: true }],
    null, [0, 1, 2, 0, 1, 2]),
  'plot-tank': new Strip([{ name: 'energy', colour: C[3] }]),
};

// The drawing pad: the reference shape faintly, the strokes the tablet's samples drew (kept on an
// ink layer that only ever gets the new segments), and the pen now (hover a ring, contact a disc,
// its size the pressure). Redrawn only when something on it changed.
const pad = {
  surface: new Surface(), reference: null, strokes: [], penNow: null, dirty: true,
  ink: null, inkStroke: 0, inkPoint: 1,
};

function drawPad() {
  const s = pad.surface;
  if (!s.ready()) return;
  const { W, H, dpr } = s;
  if (s.resized || !pad.ink) {
    pad.ink = new OffscreenCanvas(W, H); pad.inkStroke = 0; pad.inkPoint = 1; s.resized = false; pad.dirty = true;
  }
  const ink = pad.ink.getContext('2d');
  ink.strokeStyle = '#1b2a44'; ink.lineCap = 'round'; ink.lineJoin = 'round';
  for (; pad.inkStroke < pad.strokes.length; pad.inkStroke++, pad.inkPoint = 1) {
    const st = pad.strokes[pad.inkStroke];
    for (; pad.inkPoint < st.length; pad.inkPoint++) {
      const a = st[pad.inkPoint - 1], b = st[pad.inkPoint];
      ink.lineWidth = (1 + 3 * b[2]) * dpr;
      ink.beginPath(); ink.moveTo(a[0] * W, a[1] * H); ink.lineTo(b[0] * W, b[1] * H); ink.stroke();
      pad.dirty = true;
    }
    // The stroke the pen is drawing now: more of it comes.
    if (pad.inkStroke === pad.strokes.length - 1) break;
  }
  if (!pad.dirty) return;
  pad.dirty = false;
  const g = s.g;
  g.clearRect(0, 0, W, H);
  if (pad.reference) { g.globalAlpha = 0.3; g.drawImage(pad.reference, 0, 0, W, H); g.globalAlpha = 1; }
  g.drawImage(pad.ink, 0, 0);
  const p = pad.penNow;
  if (p && (p[3] & IN_RANGE)) {
    const r = (4 + 14 * p[2]) * dpr;
    g.beginPath(); g.arc(p[0] * W, p[1] * H, r, 0, 2 * Math.PI);
    if (p[4] === 1) { g.fillStyle = 'rgba(224, 90, 79, 0.55)'; g.fill(); }
    else { g.strokeStyle = '#e05a4f'; g.lineWidth = 1.5 * dpr; g.stroke(); }
  }
}

// ---- The robot's state -------------------------------------------------------------------------

let newestRow = null, states = 0, plotUpdates = 0, plotLatencies = [], errors = [];
let status = { phase: null, lat: null, quality: null, visible_ink: null, view: null, followed: null }, statusSentAt = 0;

function onState(text) {
  let m;
  try { m = JSON.parse(text); } catch (err) { errors.push('a state message: ' + err); return; }
  states++;
  for (const r of m.fb) {
    const [t, , contact, fn, fd, tank, px, py, pz, dx, dy, dz] = r;
    plots['plot-force'].push(t, [fn, fd, contact]);
    plots['plot-pose'].push(t, [px * 1000, py * 1000, pz * 1000, dx * 1000, dy * 1000, dz * 1000]);
    plots['plot-tank'].push(t, [tank]);
    newestRow = t;
  }
  for (const r of m.wrench) plots['plot-wrench'].push(r[0], r.slice(1));
  for (const p of m.pen) {
    const down = p[4] === 1;
    const strokes = pad.strokes, last = strokes[strokes.length - 1];
    if (down) {
      if (!pad.penNow || pad.penNow[4] !== 1 || !last) strokes.push([]);
      strokes[strokes.length - 1].push([p[0], p[1], p[2]]);
    }
    pad.penNow = p;
    pad.dirty = true;
  }
  const changed = m.phase !== status.phase;
  status = { phase: m.phase, lat: m.pen_to_target_ms, quality: m.quality, visible_ink: m.visible_ink, view: m.view, followed: m.followed_ms };
  if (changed || performance.now() - statusSentAt >= STATUS_MS) sendStatus();
}

function sendStatus() {
  statusSentAt = performance.now();
  postMessage({ t: 'status', ...status, states, plotUpdates });
}

// ---- The loop ----------------------------------------------------------------------------------

onmessage = (e) => {
  const m = e.data;
  if (typeof m === 'string') { onState(m); return; }
  switch (m.t) {
    case 'canvases':
      for (const [id, canvas] of Object.entries(m.c)) (id === 'pad' ? pad.surface : plots[id].surface).attach(canvas);
      break;
    case 'size': (m.id === 'pad' ? pad.surface : plots[m.id].surface).size(m.w, m.h, m.dpr); break;
    case 'reference':
      fetch(m.url).then((r) => r.blob()).then((b) => createImageBitmap(b))
        .then((img) => { pad.reference = img; pad.dirty = true; })
        .catch((err) => errors.push('the reference shape: ' + err));
      break;
    default: errors.push('the painter does not know ' + m.t);
  }
};

let plotsDrawnAt = 0;
function paint() {
  const at = now();
  drawPad();
  if (at - plotsDrawnAt >= PLOT_PERIOD_MS) {
    plotsDrawnAt = at;
    for (const p of Object.values(plots)) p.draw(at);
  }
  if (newestRow !== null && plotsDrawnAt === at) {
    // The newest feedback now on screen: its age is the feedback-to-plot latency.
    plotLatencies.push(at - newestRow);
    newestRow = null;
    plotUpdates++;
  }
  next(paint);
}

// A worker's requestAnimationFrame runs with the display's frames, as the page's does.
const next = self.requestAnimationFrame ? (f) => self.requestAnimationFrame(f) : (f) => setTimeout(f, 16);
next(paint);
setInterval(() => {
  if (plotLatencies.length || errors.length) {
    postMessage({ t: 'measured', plot: plotLatencies, errors });
    plotLatencies = []; errors = [];
  }
  sendStatus();
}, 500);
