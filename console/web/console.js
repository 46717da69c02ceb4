// The operator console's page: the camera's video (WebRTC), the robot's state as plots, the
// drawing input, and drawing with a pen, a mouse or a finger. What the page and the console say to
// each other is console/src/protocol.rs. Times sent to the console are this page's clock in
// milliseconds since the epoch (performance.timeOrigin + a DOMHighResTimeStamp). The plots and the
// pad are drawn by a worker (painter.js), so that this thread answers the pen's events at once.
'use strict';

const TOUCH = 1, IN_RANGE = 2, STYLUS = 4, ERASER = 16;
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
  eventTimesReplaced: 0, lastBadEventAgeMs: null, longestFrameGapMs: 0, framesGapsOver200ms: 0, longestFrameGapEndedAtMs: null,
  videoRetries: 0, closes: [],
  video: null, lastState: null, followedMs: null, finish: () => finish(), answersSaved: false, questionnaireShown: false,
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
    // A state message (it starts with its tag, protocol.rs StateMessage) is the painter's to parse.
    if (typeof e.data === 'string' && e.data.startsWith(STATE_PREFIX)) { if (painter) painter.postMessage(e.data); return; }
    let m;
    try { m = JSON.parse(e.data); } catch (err) { avatar.errors.push(String(err)); return; }
    handle(m);
  };
  ws.onclose = (e) => {
    // Why, for the bench and for a person's bug report (the page's `avatar.closes`).
    avatar.closes.push({ atMs: Math.round(performance.now()), code: e.code, reason: e.reason, framesShown: avatar.framesShown });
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
let shown = [];

// Where the stamp's cells are in a frame w x h: the cell's side and the cell count.
function stampCells(w, h) {
  const c = Math.max(4, Math.floor(w / 64)), cells = 2 + STAMP_BITS;
  return (!w || cells * c > w || c > h) ? null : { c, cells };
}

// The number from a luma reader luma(x, y) over the stamp's cells, or null.
function stampNumber({ c, cells }, luma) {
  const at = (i) => luma(i * c + (c >> 1), c >> 1);
  const white = at(0), black = at(1);
  if (white < black + 96) return null;
  const mid = (white + black) / 2;
  let n = 0;
  for (let i = 2; i < cells; i++) n = n * 2 + (at(i) > mid ? 1 : 0);
  return n;
}

// The stamp read through WebCodecs: a VideoFrame wraps the presented frame without a copy, and
// copies out only the stamp's rows. A 2-D canvas's drawImage converts the whole frame to RGB
// first, on the thread that also handles the pen: 8 ms a frame at 1280 x 720 on this project's
// test machine, a quarter of that thread's time, and the pen's events waited behind it.
const stampCopy = { buffer: new Uint8Array(0), busy: false };
const YUV = new Set(['I420', 'I420A', 'I422', 'I444', 'NV12']);
const RGB = new Set(['RGBA', 'RGBX', 'BGRA', 'BGRX']);

async function readFrameNumber(video) {
  const at = stampCells(video.videoWidth, video.videoHeight);
  if (!at) return null;
  if (typeof VideoFrame === 'undefined') return readFrameNumberByCanvas(video, at);
  if (stampCopy.busy) { avatar.stampsSkipped = (avatar.stampsSkipped || 0) + 1; return null; }
  let frame;
  try { frame = new VideoFrame(video); } catch { return readFrameNumberByCanvas(video, at); }
  stampCopy.busy = true;
  try {
    const v = frame.visibleRect, even = (x) => (x + 1) & ~1;
    const yuv = YUV.has(frame.format), rgb = RGB.has(frame.format);
    if (!yuv && !rgb) return readFrameNumberByCanvas(video, at);
    const rect = { x: v.x, y: v.y, width: Math.min(even(at.cells * at.c), v.width & ~1), height: Math.min(even(at.c), v.height & ~1) };
    const size = frame.allocationSize({ rect });
    if (stampCopy.buffer.length < size) stampCopy.buffer = new Uint8Array(size);
    const [plane] = await frame.copyTo(stampCopy.buffer, { rect });
    const px = stampCopy.buffer;
    // The Y plane's value, or the mean of R, G and B.
    return stampNumber(at, yuv
      ? (x, y) => px[plane.offset + y * plane.stride + x]
      : (x, y) => { const p = plane.offset + y * plane.stride + 4 * x; return (px[p] + px[p + 1] + px[p + 2]) / 3; });
  } catch {
    return null;
  } finally {
    frame.close();
    stampCopy.busy = false;
  }
}

// Without WebCodecs (or for a frame it cannot copy): the canvas, at its cost.
const stampCanvas = document.createElement('canvas');
function readFrameNumberByCanvas(video, at) {
  const { c, cells } = at;
  stampCanvas.width = cells * c; stampCanvas.height = c;
  const g = stampCanvas.getContext('2d', { willReadFrequently: true });
  g.drawImage(video, 0, 0, cells * c, c, 0, 0, cells * c, c);
  const px = g.getImageData(0, 0, cells * c, c).data;
  return stampNumber(at, (x, y) => { const p = (y * cells * c + x) * 4; return (px[p] + px[p + 1] + px[p + 2]) / 3; });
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
      if (gap > avatar.longestFrameGapMs) { avatar.longestFrameGapMs = gap; avatar.longestFrameGapEndedAtMs = Math.round(now); }
      if (gap > 200) avatar.framesGapsOver200ms++;
    }
    last = meta.presentationTime;
    if (config && config.frame_stamp) {
      const presented = performance.timeOrigin + meta.presentationTime;
      readFrameNumber(v).then((n) => { if (n !== null) { avatar.stampedFrames++; shown.push([n, presented]); } });
    }
    v.requestVideoFrameCallback(onFrame);
  };
  v.requestVideoFrameCallback(onFrame);
}

// ---- The robot's state -------------------------------------------------------------------------

// The painter (painter.js) draws the plots and the pad on the canvases handed to it, and tells
// this page the phase and what it measured.
const STATE_PREFIX = '{"t":"state",';
// A browser without OffscreenCanvas (before Chrome 69, Firefox 105, Safari 16.4) still draws and
// watches the video; only the plots and the pad stay empty, and the page says so.
const painter = ('transferControlToOffscreen' in HTMLCanvasElement.prototype) ? new Worker('/painter.js') : null;
const CANVASES = ['plot-force', 'plot-wrench', 'plot-pose', 'plot-tank', 'pad'];
let plotLatencies = [];

function startPainter() {
  if (!painter) { notice('This browser cannot draw the plots and the pad (no OffscreenCanvas): use a current Chrome, Edge, Firefox or Safari.'); return; }
  const c = {};
  for (const id of CANVASES) c[id] = $(id).transferControlToOffscreen();
  painter.postMessage({ t: 'canvases', c }, Object.values(c));
  const sizes = new ResizeObserver((entries) => {
    const dpr = window.devicePixelRatio || 1;
    for (const e of entries) {
      const r = e.contentRect;
      painter.postMessage({ t: 'size', id: e.target.id, w: Math.round(r.width * dpr), h: Math.round(r.height * dpr), dpr });
    }
  });
  for (const id of CANVASES) sizes.observe($(id));
  painter.onmessage = (e) => {
    const m = e.data;
    if (m.t === 'status') onStatus(m);
    else if (m.t === 'measured') {
      plotLatencies.push(...m.plot);
      avatar.errors.push(...m.errors);
    }
  };
  painter.onerror = (e) => { avatar.errors.push('the painter: ' + e.message); notice('The plots stopped: ' + e.message); };
}

function onStatus(m) {
  avatar.statesReceived = m.states;
  avatar.plotUpdates = m.plotUpdates;
  if (m.phase === null) return;
  avatar.lastState = m;
  avatar.phase = m.phase;
  setBadge($('phase'), PHASES[m.phase] || m.phase, m.phase === 'teleoperation' ? 'on' : (m.phase === 'stopped' ? 'off' : 'mid'));
  // How far behind the pen the arm draws: the person's time its goal follows, against now (the
  // arm slows below the person's speed where its limits require, and never makes it up on paper).
  avatar.followedMs = m.followed;
  const lat = m.lat, parts = [];
  if (m.followed !== null && m.followed !== undefined) parts.push(`the arm draws ${((pageNow() - m.followed) / 1000).toFixed(1)} s behind the pen`);
  if (lat && lat.count) parts.push(`pen to robot p50 ${lat.p50.toFixed(1)} ms, p99 ${lat.p99.toFixed(1)} ms`);
  $('latency').textContent = parts.join('; ');
  // What the picture shows the person first (how large the drawing appears and how much of it is
  // legible), the planner's viewpoint quality beside it, never alone.
  avatar.view = m.view || null;
  const info = [];
  if (m.view) {
    const v = m.view;
    info.push(v.px_per_mm_ink > 0 ? `the drawing at ${v.px_per_mm_ink.toFixed(1)} px/mm, ${(100 * v.legible_ink).toFixed(0)} % of it legible`
      : `the pen tip at ${v.px_per_mm_tip.toFixed(1)} px/mm`);
    info.push(`the sheet ${(100 * v.sheet_share).toFixed(0)} % of the frame`);
  }
  if (m.quality !== null && m.quality !== undefined) info.push(`viewpoint quality ${m.quality.toFixed(2)}`);
  if (info.length) $('video-info').textContent = info.join(' · ');
}

// ---- The drawing input -------------------------------------------------------------------------

// The reference shape the person copies, faintly under their strokes (drawn by the painter).
let referenceSent = false;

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
  if (config.reference && !referenceSent && painter) { painter.postMessage({ t: 'reference', url: config.reference }); referenceSent = true; }
  setRole(role);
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
startPainter();
watchFrames();
connect();
