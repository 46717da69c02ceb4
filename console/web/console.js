// The operator console's page: the camera's video (WebRTC), the robot's state as plots, the
// drawing input, and drawing with a pen, a mouse or a finger. What the page and the console say to
// each other is console/src/protocol.rs. Times sent to the console are this page's clock in
// milliseconds since the epoch (performance.timeOrigin + a DOMHighResTimeStamp).
'use strict';

const TOUCH = 1, IN_RANGE = 2, STYLUS = 4, ERASER = 16;
const WINDOW_MS = 10000;          // the plots' scrolling window
const REPEAT_MS = 50;             // the pen's last sample again after this long without one, while on or over the pad
const FIXED_PRESSURE = 0.5;       // a mouse or a finger presses this hard
const PHASES = {
  idle: 'idle', calibration: 'calibrating the paper', handshake: 'moving to the first stroke',
  teleoperation: 'drawing', pen_up_hold: 'pen up, holding', stopped: 'stopped', starting: 'starting',
};

const $ = (id) => document.getElementById(id);
const pageNow = () => performance.timeOrigin + performance.now();
const token = new URLSearchParams(location.search).get('token');

// What the tests and the latency bench read (window.avatar): nothing here steers the page.
const avatar = window.avatar = {
  connected: false, role: null, config: null, phase: null, ended: null,
  framesShown: 0, stampedFrames: 0, plotUpdates: 0, statesReceived: 0, penSent: 0, refused: [], errors: [],
  eventTimesReplaced: 0, lastBadEventAgeMs: null, longestFrameGapMs: 0, framesGapsOver200ms: 0, videoRetries: 0,
  video: null, lastState: null, finish: () => finish(), answersSaved: false, questionnaireShown: false,
};

let ws = null, pc = null, config = null, role = 'viewer';
let reconnectDelay = 500;

function notice(text) { $('notice').textContent = text || ''; }
function setBadge(el, text, kind) { el.textContent = text; el.className = 'badge' + (kind ? ' ' + kind : ''); }
function send(msg) {
  if (ws && ws.readyState === WebSocket.OPEN) { ws.send(JSON.stringify(msg)); return true; }
  return false;
}

// ---- The connection --------------------------------------------------------------------------

// A session of drawings on one URL (avatar study human): once this run has ended, ask every second
// for the console's hello, and reload into the next run when one answers (a new run id).
function followSession() {
  const ask = () => {
    const scheme = location.protocol === 'https:' ? 'wss' : 'ws';
    const probe = new WebSocket(`${scheme}://${location.host}/ws` + (token ? `?token=${encodeURIComponent(token)}` : ''));
    probe.onmessage = (e) => {
      let m = null;
      try { m = JSON.parse(e.data); } catch (err) { /* not a hello */ }
      probe.close();
      if (m && m.t === 'hello' && m.config.run !== config.run) location.reload();
      else setTimeout(ask, 1000);
    };
    probe.onerror = () => setTimeout(ask, 1000);
  };
  setTimeout(ask, 1000);
}

function connect() {
  const scheme = location.protocol === 'https:' ? 'wss' : 'ws';
  ws = new WebSocket(`${scheme}://${location.host}/ws` + (token ? `?token=${encodeURIComponent(token)}` : ''));
  ws.onopen = () => { avatar.connected = true; reconnectDelay = 500; setBadge($('link'), 'connected', 'on'); notice(''); };
  ws.onmessage = (e) => {
    let m;
    try { m = JSON.parse(e.data); } catch (err) { avatar.errors.push(String(err)); return; }
    handle(m);
  };
  ws.onclose = () => {
    avatar.connected = false;
    closePeer();
    if (avatar.ended) { setBadge($('link'), 'run ended', 'mid'); return; }
    setBadge($('link'), 'reconnecting', 'off');
    notice('The connection to the robot is lost: the pen lifts and holds; reconnecting.');
    setTimeout(connect, reconnectDelay);
    reconnectDelay = Math.min(reconnectDelay * 2, 5000);
  };
}

function handle(m) {
  switch (m.t) {
    case 'hello': config = avatar.config = m.config; setRole(m.role); layout(); break;
    case 'role': setRole(m.role); break;
    case 'offer': answer(m.sdp).catch((err) => { avatar.errors.push(String(err)); notice('No video: ' + err); }); break;
    case 'state': onState(m); break;
    case 'refused': avatar.refused.push(m.why); notice(m.why); break;
    case 'error': avatar.errors.push(m.why); notice(m.why); $('q-status').textContent = m.why; break;
    case 'answers_saved':
      avatar.answersSaved = true; $('q-status').textContent = 'Saved. Thank you.'; $('q-submit').disabled = true;
      setTimeout(() => { $('questionnaire').hidden = true; }, 1500); break;
    case 'ended':
      avatar.ended = m.why; $('finish').hidden = true;
      if (config && config.session) { notice('This drawing is over. The next one starts here in a moment.'); followSession(); }
      else notice(`The run has ended (${m.why}). The video and the plots stop here.`);
      break;
    default: avatar.errors.push('unknown message ' + m.t);
  }
}

function setRole(r) {
  role = avatar.role = r;
  const text = { driver: 'you draw', holder: 'watching: another page draws', viewer: 'watching, read-only' }[r] || r;
  setBadge($('role'), text, r === 'driver' ? 'on' : 'mid');
  const pad = $('pad');
  pad.classList.toggle('watch', r !== 'driver');
  const live = config && config.source === 'the page';
  $('finish').hidden = !(r === 'driver' && live);
  $('pad-help').textContent = r === 'driver'
    ? (live ? 'Draw here with a pen (pressure and tilt are used), a mouse or a finger.'
            : `The robot draws ${config ? config.source : ''}; this page watches.`)
    : (r === 'holder' ? 'Another page with the session token is drawing; this one takes over when it leaves.'
                      : 'This page has no session token: it watches, and cannot draw or steer.');
  $('keys-help').hidden = !(config && config.camera === 'te' && r === 'driver');
}

// ---- Video -------------------------------------------------------------------------------------

async function answer(offer) {
  closePeer();
  pc = new RTCPeerConnection();
  pc.ontrack = (e) => {
    const v = $('video');
    v.srcObject = e.streams[0] || new MediaStream([e.track]);
    v.play().catch(() => {});
  };
  await pc.setRemoteDescription(offer);
  await pc.setLocalDescription(await pc.createAnswer());
  // Not trickled: the answer goes out with its candidates.
  await new Promise((resolve) => {
    if (pc.iceGatheringState === 'complete') return resolve();
    const done = () => { if (pc && pc.iceGatheringState === 'complete') resolve(); };
    pc.addEventListener('icegatheringstatechange', done);
    setTimeout(resolve, 3000);
  });
  send({ t: 'answer', sdp: pc.localDescription.toJSON() });
  // A handshake packet lost past its retries leaves the peer connection hanging: not connected
  // and no frame after 10 s, start over (a new WebSocket, a new offer).
  const shownBefore = avatar.framesShown;
  setTimeout(() => {
    const stuck = pc && pc.connectionState !== 'connected' && avatar.framesShown === shownBefore;
    if (stuck && ws && ws.readyState === WebSocket.OPEN && !avatar.ended) {
      avatar.videoRetries++;
      notice('No video yet: connecting again.');
      ws.close();
    }
  }, 10000);
}

function closePeer() { if (pc) { pc.close(); pc = null; } }

const STAT_KEYS = ['framesDecoded', 'framesDropped', 'framesReceived', 'packetsReceived', 'packetsLost', 'nackCount',
  'pliCount', 'firCount', 'fecPacketsReceived', 'fecPacketsDiscarded', 'retransmittedPacketsReceived', 'freezeCount',
  'totalFreezesDuration', 'jitterBufferDelay', 'jitterBufferEmittedCount', 'framesPerSecond', 'frameWidth',
  'frameHeight', 'keyFramesDecoded', 'bytesReceived'];

async function pollStats() {
  if (!pc) return;
  const report = await pc.getStats();
  report.forEach((s) => {
    if (s.type !== 'inbound-rtp' || s.kind !== 'video') return;
    const o = {};
    for (const k of STAT_KEYS) if (s[k] !== undefined) o[k] = s[k];
    avatar.video = o;
    send({ t: 'stats', s: o });
    const jb = o.jitterBufferEmittedCount ? (1000 * o.jitterBufferDelay / o.jitterBufferEmittedCount).toFixed(0) : '-';
    $('video-stats').textContent = `${o.frameWidth || '-'} x ${o.frameHeight || '-'}, ${o.framesPerSecond || 0} fps; ` +
      `decoded ${o.framesDecoded || 0}, dropped ${o.framesDropped || 0}, freezes ${o.freezeCount || 0}; packets lost ` +
      `${o.packetsLost || 0}, NACKs ${o.nackCount || 0}, retransmitted ${o.retransmittedPacketsReceived || 0}, ` +
      `FEC ${o.fecPacketsReceived || 0}; jitter buffer ${jb} ms`;
  });
}

// The frame number the camera stamps (camera/src/stamp.rs: a white and a black cell, then 20 bits,
// a 64th of the width each), read from the frame the page presents.
const STAMP_BITS = 20;
const stampCanvas = document.createElement('canvas');
let shown = [];

function readFrameNumber(video) {
  const w = video.videoWidth, h = video.videoHeight;
  const c = Math.max(4, Math.floor(w / 64)), cells = 2 + STAMP_BITS;
  if (!w || cells * c > w || c > h) return null;
  stampCanvas.width = cells * c; stampCanvas.height = c;
  const g = stampCanvas.getContext('2d', { willReadFrequently: true });
  g.drawImage(video, 0, 0, cells * c, c, 0, 0, cells * c, c);
  const px = g.getImageData(0, 0, cells * c, c).data;
  const luma = (i) => { const p = ((c >> 1) * cells * c + i * c + (c >> 1)) * 4; return (px[p] + px[p + 1] + px[p + 2]) / 3; };
  const white = luma(0), black = luma(1);
  if (white < black + 96) return null;
  const mid = (white + black) / 2;
  let n = 0;
  for (let i = 2; i < cells; i++) n = n * 2 + (luma(i) > mid ? 1 : 0);
  return n;
}

function watchFrames() {
  const v = $('video');
  if (!('requestVideoFrameCallback' in HTMLVideoElement.prototype)) return;
  let last = null;
  const onFrame = (now, meta) => {
    avatar.framesShown++;
    $('video-wait').hidden = true;
    // The longest time between two frames presented: a freeze as the person sees it.
    if (last !== null) {
      const gap = meta.presentationTime - last;
      avatar.longestFrameGapMs = Math.max(avatar.longestFrameGapMs, gap);
      if (gap > 200) avatar.framesGapsOver200ms++;
    }
    last = meta.presentationTime;
    if (config && config.frame_stamp) {
      const n = readFrameNumber(v);
      if (n !== null) { avatar.stampedFrames++; shown.push([n, performance.timeOrigin + meta.presentationTime]); }
    }
    v.requestVideoFrameCallback(onFrame);
  };
  v.requestVideoFrameCallback(onFrame);
}

// ---- The robot's state -------------------------------------------------------------------------

class Strip {
  // A scrolling plot of the last WINDOW_MS of `series` (name, colour, dashed) against page time;
  // `fixed` is a range the axis always shows; with `centre`, series i is drawn less the window's
  // mean of series centre[i] (a position's few millimetres of motion, not its place in the cell).
  constructor(canvas, series, fixed, centre) {
    this.canvas = canvas; this.series = series; this.fixed = fixed; this.centre = centre; this.rows = [];
  }
  push(t, values) { this.rows.push([t, values]); }
  draw(now) {
    const cut = now - WINDOW_MS;
    while (this.rows.length && this.rows[0][0] < cut) this.rows.shift();
    let rows = this.rows;
    if (this.centre && rows.length) {
      const mean = this.series.map((_, j) => rows.reduce((a, [, v]) => a + v[j], 0) / rows.length);
      rows = rows.map(([t, v]) => [t, v.map((x, i) => x - mean[this.centre[i]])]);
    }
    const c = this.canvas, dpr = window.devicePixelRatio || 1;
    const W = Math.max(1, Math.round(c.clientWidth * dpr)), H = Math.max(1, Math.round(c.clientHeight * dpr));
    if (c.width !== W || c.height !== H) { c.width = W; c.height = H; }
    const g = c.getContext('2d');
    g.clearRect(0, 0, W, H);
    let lo = Infinity, hi = -Infinity;
    for (const [, v] of rows) for (const x of v) if (Number.isFinite(x)) { lo = Math.min(lo, x); hi = Math.max(hi, x); }
    if (this.fixed) { lo = Math.min(lo, this.fixed[0]); hi = Math.max(hi, this.fixed[1]); }
    if (!Number.isFinite(lo)) { lo = 0; hi = 1; }
    if (hi - lo < 1e-6) { hi += 0.5; lo -= 0.5; }
    const pad = 0.08 * (hi - lo); lo -= pad; hi += pad;
    const X = (t) => (t - cut) / WINDOW_MS * W, Y = (v) => H - (v - lo) / (hi - lo) * H;
    g.strokeStyle = '#2c313a'; g.lineWidth = 1;
    if (lo < 0 && hi > 0) { g.beginPath(); g.moveTo(0, Y(0)); g.lineTo(W, Y(0)); g.stroke(); }
    this.series.forEach((s, i) => {
      g.strokeStyle = s.colour; g.lineWidth = 1.5 * dpr; g.setLineDash(s.dashed ? [4 * dpr, 3 * dpr] : []);
      g.beginPath();
      let started = false;
      for (const [t, v] of rows) {
        const y = Y(v[i]);
        if (!Number.isFinite(v[i])) { started = false; continue; }
        if (started) g.lineTo(X(t), y); else { g.moveTo(X(t), y); started = true; }
      }
      g.stroke();
    });
    g.setLineDash([]);
    g.fillStyle = '#8a919c'; g.font = `${10 * dpr}px system-ui`;
    g.fillText(hi.toPrecision(3), W - 48 * dpr, 12 * dpr); g.fillText(lo.toPrecision(3), W - 48 * dpr, H - 4 * dpr);
    let x = 6 * dpr;
    for (const s of this.series) { g.fillStyle = s.colour; g.fillText(s.name, x, H - 4 * dpr); x += (s.name.length * 6 + 10) * dpr; }
  }
}

const C = ['#4f9de0', '#e0a43a', '#3fb37f', '#c678dd', '#e05a4f', '#56b6c2'];
const plots = {
  force: new Strip($('plot-force'), [{ name: 'measured', colour: C[0] }, { name: 'desired', colour: C[1], dashed: true },
    { name: 'contact', colour: C[2] }], [0, 1]),
  wrench: new Strip($('plot-wrench'), ['fx', 'fy', 'fz', 'tx', 'ty', 'tz'].map((n, i) => ({ name: n, colour: C[i] }))),
  pose: new Strip($('plot-pose'), [
    { name: 'x', colour: C[0] }, { name: 'y', colour: C[1] }, { name: 'z', colour: C[2] },
    { name: 'x_d', colour: C[0], dashed: true }, { name: 'y_d', colour: C[1], dashed: true }, { name: 'z_d', colour: C[2], dashed: true }],
    null, [0, 1, 2, 0, 1, 2]),
  tank: new Strip($('plot-tank'), [{ name: 'energy', colour: C[3] }]),
};
let newestRow = null, plotLatencies = [];
const strokes = [];   // [[x, y, pressure], ...] per pen-down stroke, fractions of the pad
let penNow = null;    // [x, y, pressure, buttons, pen_down, source]

function onState(m) {
  avatar.statesReceived++;
  avatar.lastState = m;
  avatar.phase = m.phase;
  setBadge($('phase'), PHASES[m.phase] || m.phase, m.phase === 'teleoperation' ? 'on' : (m.phase === 'stopped' ? 'off' : 'mid'));
  for (const r of m.fb) {
    const [t, , contact, fn, fd, tank, px, py, pz, dx, dy, dz] = r;
    plots.force.push(t, [fn, fd, contact]);
    plots.pose.push(t, [px, py, pz, dx, dy, dz].map((v) => v * 1000));
    plots.tank.push(t, [tank]);
    newestRow = t;
  }
  for (const r of m.wrench) plots.wrench.push(r[0], r.slice(1));
  for (const p of m.pen) {
    const down = p[4] === 1;
    const last = strokes[strokes.length - 1];
    if (down) {
      if (!penNow || penNow[4] !== 1 || !last) strokes.push([]);
      strokes[strokes.length - 1].push([p[0], p[1], p[2]]);
    }
    penNow = p;
  }
  const lat = m.pen_to_target_ms;
  if (lat && lat.count) $('latency').textContent = `pen to robot p50 ${lat.p50.toFixed(1)} ms, p99 ${lat.p99.toFixed(1)} ms`;
  if (m.quality !== null && m.quality !== undefined) {
    $('video-info').textContent = `viewpoint quality ${m.quality.toFixed(2)}` +
      (m.visible_ink !== null && m.visible_ink !== undefined ? `, ink visible ${(100 * m.visible_ink).toFixed(0)} %` : '');
  }
}

function drawPlots() {
  const now = pageNow();
  for (const p of Object.values(plots)) p.draw(now);
  if (newestRow !== null) {
    // The newest feedback now on screen: its age is the feedback-to-plot latency.
    plotLatencies.push(now - newestRow);
    newestRow = null;
    avatar.plotUpdates++;
  }
}

// ---- The drawing input -------------------------------------------------------------------------

// The reference shape the person copies, faintly under their strokes.
let referenceImage = null;

// The questionnaire after the drawing: each item a row of choices between its anchors.
function showQuestionnaire() {
  const q = config && config.questionnaire;
  if (!q || avatar.questionnaireShown || role !== 'driver') return;
  avatar.questionnaireShown = true;
  $('q-title').textContent = q.title;
  const box = $('q-items');
  box.textContent = '';
  for (const item of q.items) {
    const div = document.createElement('div');
    div.className = 'q-item';
    const p = document.createElement('p');
    p.textContent = item.text;
    div.appendChild(p);
    const scale = document.createElement('div');
    scale.className = 'q-scale';
    const low = document.createElement('span'); low.className = 'q-anchor'; low.textContent = item.low;
    scale.appendChild(low);
    for (let v = item.min; v <= item.max; v += item.step) {
      const l = document.createElement('label');
      const r = document.createElement('input');
      r.type = 'radio'; r.name = item.id; r.value = String(v);
      r.addEventListener('change', checkAnswered);
      l.appendChild(r); l.appendChild(document.createTextNode(String(v)));
      scale.appendChild(l);
    }
    const high = document.createElement('span'); high.className = 'q-anchor high'; high.textContent = item.high;
    scale.appendChild(high);
    div.appendChild(scale);
    box.appendChild(div);
  }
  $('questionnaire').hidden = false;
}

function answers() {
  const a = {};
  for (const item of config.questionnaire.items) {
    const r = document.querySelector(`input[name="${item.id}"]:checked`);
    if (r) a[item.id] = Number(r.value);
  }
  return a;
}

function checkAnswered() {
  $('q-submit').disabled = Object.keys(answers()).length !== config.questionnaire.items.length;
}

$('q-form').addEventListener('submit', (e) => {
  e.preventDefault();
  $('q-status').textContent = 'Sending';
  if (!send({ t: 'answers', a: answers() })) $('q-status').textContent = 'Not connected: try again in a moment.';
});

function layout() {
  const pad = $('pad');
  const [w, h] = config.paper_m;
  pad.style.aspectRatio = `${w} / ${h}`;
  $('pad-info').textContent = `${(w * 1000).toFixed(0)} x ${(h * 1000).toFixed(0)} mm of paper`;
  $('what').textContent = `${config.source}, camera ${config.camera}, ${config.mode}` + (config.fec ? ', FEC on' : '');
  if (config.reference && !referenceImage) { referenceImage = new Image(); referenceImage.src = config.reference; }
  setRole(role);
}

function drawPad() {
  const c = $('pad'), dpr = window.devicePixelRatio || 1;
  const W = Math.max(1, Math.round(c.clientWidth * dpr)), H = Math.max(1, Math.round(c.clientHeight * dpr));
  if (c.width !== W || c.height !== H) { c.width = W; c.height = H; }
  const g = c.getContext('2d');
  g.clearRect(0, 0, W, H);
  if (referenceImage && referenceImage.complete) {
    g.globalAlpha = 0.3; g.drawImage(referenceImage, 0, 0, W, H); g.globalAlpha = 1;
  }
  g.strokeStyle = '#1b2a44'; g.lineCap = 'round'; g.lineJoin = 'round';
  for (const s of strokes) {
    for (let i = 1; i < s.length; i++) {
      g.lineWidth = (1 + 3 * s[i][2]) * dpr;
      g.beginPath(); g.moveTo(s[i - 1][0] * W, s[i - 1][1] * H); g.lineTo(s[i][0] * W, s[i][1] * H); g.stroke();
    }
  }
  const p = penNow;
  if (p && (p[3] & IN_RANGE)) {
    const r = (4 + 14 * p[2]) * dpr;
    g.beginPath(); g.arc(p[0] * W, p[1] * H, r, 0, 2 * Math.PI);
    if (p[4] === 1) { g.fillStyle = 'rgba(224, 90, 79, 0.55)'; g.fill(); }
    else { g.strokeStyle = '#e05a4f'; g.lineWidth = 1.5 * dpr; g.stroke(); }
  }
}

let seq = 0, lastSample = null, lastSentAt = 0;

function sampleOf(e, rect) {
  const x = (e.clientX - rect.left) / rect.width, y = (e.clientY - rect.top) / rect.height;
  const inside = x >= 0 && x <= 1 && y >= 0 && y <= 1;
  const pressing = (e.buttons & 1) !== 0 && inside;
  const pen = e.pointerType === 'pen';
  let buttons = inside ? IN_RANGE : 0;
  if (pressing) buttons |= TOUCH;
  if (pen && (e.buttons & 2)) buttons |= STYLUS;
  if (pen && (e.buttons & 32)) buttons |= ERASER;
  const pressure = pressing ? (pen ? e.pressure : FIXED_PRESSURE) : 0;
  const altitude = pen && Number.isFinite(e.altitudeAngle) ? e.altitudeAngle : Math.PI / 2;
  let azimuth = pen && Number.isFinite(e.azimuthAngle) ? e.azimuthAngle : 0;
  if (azimuth >= 2 * Math.PI) azimuth -= 2 * Math.PI;
  const clamp = (v) => Math.min(1, Math.max(0, v));
  // An event's time is its timeStamp on the page's clock; one that is not (a synthesised event
  // whose time is on another base) is taken as now, and counted.
  let t = performance.timeOrigin + e.timeStamp;
  const age = pageNow() - t;
  if (!(age > -5 && age < 1000)) { t = pageNow(); avatar.eventTimesReplaced++; avatar.lastBadEventAgeMs = age; }
  return [++seq, t, clamp(x), clamp(y), pressure, altitude, azimuth, buttons];
}

// Moves come from pointerrawupdate where the browser has it (a secure context: https, or this
// host): it fires as each report arrives, where pointermove waits for the next animation frame
// (up to 17 ms more between the pen and the robot). Either way with the coalesced events.
const RAW_MOVES = 'onpointerrawupdate' in window;

function onPointer(e) {
  if (RAW_MOVES && e.type === 'pointermove') return;
  // A shape or a recording draws itself: the pad only shows it.
  if (!config || config.source !== 'the page') return;
  if (role !== 'driver') {
    if (e.type === 'pointerdown') send({ t: 'pen', sent: pageNow(), s: [sampleOf(e, $('pad').getBoundingClientRect())] });
    return;
  }
  e.preventDefault();
  const pad = $('pad');
  if (e.type === 'pointerdown') pad.setPointerCapture(e.pointerId);
  const rect = pad.getBoundingClientRect();
  const move = e.type === 'pointermove' || e.type === 'pointerrawupdate';
  const events = (move && e.getCoalescedEvents) ? e.getCoalescedEvents() : [];
  const samples = (events.length ? events : [e]).map((ev) => sampleOf(ev, rect));
  if (e.type === 'pointerup' || e.type === 'pointercancel') samples[samples.length - 1][7] &= ~TOUCH;
  if (e.type === 'pointerleave' && !(e.buttons & 1)) samples[samples.length - 1][7] = 0;
  for (const s of samples) if (!(s[7] & TOUCH)) s[4] = 0;
  lastSample = samples[samples.length - 1];
  if (send({ t: 'pen', sent: pageNow(), s: samples })) { avatar.penSent += samples.length; lastSentAt = performance.now(); }
}

// A pen held still sends nothing: repeat its last sample, so that silence means a lost connection.
function repeatPen() {
  if (role !== 'driver' || !lastSample || !(lastSample[7] & IN_RANGE)) return;
  if (performance.now() - lastSentAt < REPEAT_MS) return;
  const s = lastSample.slice();
  s[0] = ++seq; s[1] = pageNow();
  if (send({ t: 'pen', sent: pageNow(), s: [s] })) { avatar.penSent++; lastSentAt = performance.now(); }
}

function onKey(e) {
  if (!config || config.camera !== 'te' || e.ctrlKey || e.metaKey || e.altKey) return;
  const k = e.key.toLowerCase();
  if (k.length !== 1 || !config.camera_keys.includes(k)) return;
  e.preventDefault();
  send({ t: 'key', k });
}

let finishArmed = null;
function finish() {
  const b = $('finish');
  if (finishArmed === null) {
    b.textContent = 'Click again to end the drawing'; b.classList.add('armed');
    finishArmed = setTimeout(() => { b.textContent = 'Finish drawing'; b.classList.remove('armed'); finishArmed = null; }, 3000);
    return false;
  }
  clearTimeout(finishArmed); finishArmed = null;
  b.textContent = 'Finishing'; b.disabled = true;
  const sent = send({ t: 'finish' });
  if (sent) showQuestionnaire();
  return sent;
}

// ---- Start -------------------------------------------------------------------------------------

for (const t of ['pointerdown', 'pointermove', 'pointerrawupdate', 'pointerup', 'pointercancel', 'pointerleave', 'pointerenter']) {
  $('pad').addEventListener(t, onPointer);
}
$('finish').addEventListener('click', () => finish());
document.addEventListener('keydown', onKey);
setInterval(repeatPen, 10);
setInterval(() => { pollStats().catch((err) => avatar.errors.push(String(err))); }, 1000);
setInterval(() => {
  if (shown.length) { if (send({ t: 'frames', f: shown })) shown = []; }
  if (plotLatencies.length) { if (send({ t: 'plot', ms: plotLatencies })) plotLatencies = []; }
  if (shown.length > 10000) shown = [];
  if (plotLatencies.length > 10000) plotLatencies = [];
}, 500);
function frame() { drawPlots(); drawPad(); requestAnimationFrame(frame); }
requestAnimationFrame(frame);
watchFrames();
connect();
