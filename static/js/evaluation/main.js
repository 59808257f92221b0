// The evaluation page: start dialog → glove source → live measurements → finish dialog →
// outbox → upload. The recording itself (decoder, fusion, angles, maxima, raw log) runs in the
// WebAssembly module (crates/glove-wasm); this script moves bytes and draws.
import init, * as wasm from '/pkg/glove_wasm.js';
import * as outbox from '/static/js/outbox.js';
import { BluetoothSource, SerialSource, BridgeSource, VirtualSource } from './sources.js';
import { uploadEvaluation, refreshSession, Refused, SignedOut, OtherUser } from './upload.js';
import { renderMeasures, renderQuality, renderGloveCheck, Chart, HandView } from './views.js';

const root = document.getElementById('evaluation');
const USER = root.dataset.user;
const THREE_URL = document.querySelector('script[data-three]').dataset.three;
const $ = (id) => document.getElementById(id);
/** How often the raw log recorded so far is written to the outbox, ms. */
const FLUSH_MS = 250;
/** How often finished evaluations are retried while some wait, ms. */
const RETRY_MS = 30000;
/** The continue dialog's stimulation setting: (input name, wire field, kind). */
const DBS_FIELDS = [
  ['dbs.side', 'side', 'choice'], ['dbs.electrode_track', 'electrode_track', 'text'], ['dbs.depth_mm', 'depth_mm', 'number'],
  ['dbs.contact', 'contact', 'integer'], ['dbs.amplitude_ma', 'amplitude_ma', 'number'], ['dbs.pulse_width_us', 'pulse_width_us', 'number'],
  ['dbs.frequency_hz', 'frequency_hz', 'number'],
];
const FIELDS = ['max_flexion', 'max_extension', 'max_pronation', 'max_supination', 'max_radial_deviation', 'max_ulnar_deviation', 'max_rigidity_improvement'];

let ids = null;
let targets = null;
let current = null; // { entry, ev, source, offset, flushing, timer, draft }
let chart = null;
let hand = null;
let frame = 0;
let pendingSince = 0;
let lastChartDraw = 0;
// Figures for benchmark runs and tests: notification → screen latencies, ms (last 2000), split
// into the wait for the display's next frame (`waits`: from the notification to the animation
// frame's start) and the page's work in that frame (`works`: from its start to the DOM written);
// the frames decoded since this page began (or resumed) the current recording; `busy_ms`, the
// main-thread time spent decoding and drawing (the page's own CPU use); `max_bend_deg`, the most
// the 3D view has shown the hand turned from the forearm in this recording.
const probe = { latencies: [], waits: [], works: [], frames: 0, busy_ms: 0, max_bend_deg: 0 };
window.bioglove = {
  probe,
  view: () => (current ? JSON.parse(current.ev.view()) : null),
  kept: () => (current ? current.entry.bytes : 0),
  // What the chart holds and what the 3D view shows, for the page's tests.
  drawn: () => ({
    chart_points: chart && chart.plot ? chart.plot.data[0].length : 0,
    chart_last_flexion_deg: chart && chart.plot ? chart.data[1][chart.data[1].length - 1] : null,
    hand_bend_deg: hand ? hand.bendDeg : null,
  }),
};

function pageStatus(text, kind) {
  const el = $('page-status');
  delete el.dataset.about;
  el.textContent = text;
  el.className = 'notice' + (kind ? ' ' + kind : '');
  el.hidden = !text;
}

function connStatus(text, kind) {
  const el = $('conn-status');
  el.textContent = text;
  el.className = kind || '';
}

function newUuid() {
  if (crypto.randomUUID) { return crypto.randomUUID(); }
  const b = crypto.getRandomValues(new Uint8Array(16));
  b[6] = (b[6] & 0x0f) | 0x40; b[8] = (b[8] & 0x3f) | 0x80;
  const h = [...b].map((x) => x.toString(16).padStart(2, '0')).join('');
  return h.slice(0, 8) + '-' + h.slice(8, 12) + '-' + h.slice(12, 16) + '-' + h.slice(16, 20) + '-' + h.slice(20);
}

async function fetchTargets() {
  try {
    const r = await fetch('/api/v1/preferences', { credentials: 'same-origin' });
    if (r.ok) { return (await r.json()).targets; }
  } catch (e) { /* offline: the defaults */ }
  return null;
}

// --- start, resume ------------------------------------------------------------------------

function showStart() {
  $('record').hidden = true;
  $('start').hidden = false;
  $('start-form').reset();
  $('patient_id').focus();
}

$('start-form').addEventListener('submit', async (e) => {
  e.preventDefault();
  const f = e.target;
  const patient = f.patient_id.value;
  const problem = patient === '' ? 'Enter the patient\'s pseudonymous code.' : wasm.patient_id_problem(patient);
  $('patient_id-error').textContent = problem ? (patient === '' ? problem : 'Patient ID ' + problem) : '';
  f.patient_id.setAttribute('aria-invalid', String(!!problem));
  if (problem) { f.patient_id.focus(); return; }
  const start = { patient_id: patient, limb: f.limb.value, sensor_position: f.sensor_position.value };
  if (targets) { start.targets = targets; }
  const started = Date.now();
  let ev;
  try { ev = new wasm.Evaluation(JSON.stringify(start), started); } catch (err) {
    $('patient_id-error').textContent = String(err.message || err);
    return;
  }
  const entry = { id: newUuid(), user: USER, state: 'recording', start, started_unix_ms: started, seq: 0, bytes: 0 };
  try { await outbox.putEntry(entry); } catch (err) {
    ev.free();
    pageStatus('This browser cannot keep the recording (' + err.message + '): nothing was started.', 'error');
    return;
  }
  beginRecording(entry, ev, 0);
  connStatus('Not connected: choose the glove\'s source.', 'info');
  $('connect-ble').focus();
});

function offerResume(entry) {
  const when = new Date(entry.started_unix_ms).toLocaleString();
  $('resume-text').textContent = 'The evaluation of ' + entry.start.patient_id + ' started ' + when + ' was interrupted (' +
    Math.round(entry.bytes / 1024) + ' KB recorded). Resume it to go on measuring and finish it; nothing recorded is lost.';
  $('resume').hidden = false;
  $('resume').dataset.id = entry.id;
  $('resume-continue').focus();
}

$('resume-continue').addEventListener('click', async () => {
  $('resume').hidden = true;
  const entry = await outbox.getEntry($('resume').dataset.id);
  if (entry) { await resume(entry); } else { showStart(); }
});
$('resume-later').addEventListener('click', () => { $('resume').hidden = true; showStart(); });

async function resume(entry) {
  if (current) { connStatus('Finish the current evaluation before resuming another.', 'warn'); return; }
  const log = await outbox.rawLogOf(entry.id);
  let ev;
  try {
    ev = log.length ? wasm.Evaluation.resume(JSON.stringify(entry.start), entry.started_unix_ms, log, JSON.stringify(entry.presses || []))
      : new wasm.Evaluation(JSON.stringify(entry.start), entry.started_unix_ms);
    if (!log.length) { for (const p of entry.presses || []) { if (p.button !== 'neutral') { ev.toggle(p.button); } } }
  } catch (err) {
    pageStatus('The interrupted recording could not be read back (' + (err.message || err) + '); it stays in the outbox.', 'error');
    showStart();
    return;
  }
  $('start').hidden = true;
  $('resume').hidden = true;
  beginRecording(entry, ev, ev.raw_log_len());
  connStatus('Resumed (' + Math.round(log.length / 1024) + ' KB recorded before). Connect the glove to go on.', 'info');
  $('connect-ble').focus();
}

// --- recording ------------------------------------------------------------------------------

function beginRecording(entry, ev, offset) {
  current = { entry, ev, source: null, offset, flushing: Promise.resolve(), timer: setInterval(flush, FLUSH_MS) };
  probe.frames = 0;
  probe.max_bend_deg = 0;
  $('start').hidden = true;
  $('record').hidden = false;
  $('record-patient').textContent = 'Patient ' + entry.start.patient_id;
  $('record-limb').textContent = (entry.start.limb === 'left' ? 'Left' : 'Right') + ' wrist, sensor on the ' + (entry.start.sensor_position === 'palm' ? 'palm' : 'back of the hand');
  if (!chart) { chart = new Chart($('chart')); }
  if (!hand) { hand = new HandView($('three'), THREE_URL); }
  draw();
  refreshOutbox();
}

/** Writes the raw log recorded since the last call to the outbox (one at a time). */
function flush() {
  const c = current;
  if (!c) { return Promise.resolve(); }
  c.flushing = c.flushing.then(async () => {
    const bytes = c.ev.raw_log_since(c.offset);
    if (!bytes.length) { return; }
    try {
      c.entry = await outbox.appendChunk(c.entry.id, bytes);
      c.offset += bytes.length;
    } catch (err) {
      pageStatus('Could not keep the recording in this browser: ' + err.message + '. Do not close the page.', 'error');
    }
  });
  return c.flushing;
}

const events = {
  onBytes(bytes) {
    if (!current) { return; }
    const t0 = performance.now();
    if (!pendingSince) { pendingSince = t0; }
    probe.frames += current.ev.push(bytes, (Date.now() - current.entry.started_unix_ms) / 1000);
    if (!frame) { frame = requestAnimationFrame(draw); }
    probe.busy_ms += performance.now() - t0;
  },
  onNewConnection() { if (current) { current.ev.reset_decoder(); } },
  onState(text, kind) { connStatus(text, kind); },
};

function draw(frameStart = performance.now()) {
  frame = 0;
  if (!current) { return; }
  const t0 = performance.now();
  const view = JSON.parse(current.ev.view());
  renderMeasures(view);
  renderQuality($('live-quality'), view.quality);
  renderGloveCheck($('glove-check'), view.glove_check);
  const now = performance.now();
  chart.push((Date.now() - current.entry.started_unix_ms) / 1000, view);
  chart.showRate(view.live.rigidity.mode === 'live');
  if (now - lastChartDraw > 100) { chart.draw(); lastChartDraw = now; }
  hand.show(view.segments);
  if (hand.bendDeg > probe.max_bend_deg) { probe.max_bend_deg = hand.bendDeg; }
  showMounting(view.mounting);
  const t1 = performance.now();
  probe.busy_ms += t1 - t0;
  if (pendingSince) {
    probe.latencies.push(t1 - pendingSince);
    probe.waits.push(Math.max(0, frameStart - pendingSince));
    probe.works.push(t1 - frameStart);
    for (const a of [probe.latencies, probe.waits, probe.works]) { if (a.length > 2000) { a.shift(); } }
    pendingSince = 0;
  }
}

async function connectWith(makeSource) {
  if (!current) { return; }
  if (current.source) { current.source.close(); current.source = null; }
  const source = makeSource();
  try {
    await source.connect();
    current.source = source;
    $('disconnect').disabled = false;
    if ($('page-status').dataset.about === 'bluetooth') { pageStatus('', ''); }
  } catch (err) {
    source.close();
    const cancelled = err && err.name === 'NotFoundError';
    connStatus(cancelled ? 'No glove was chosen.' : String(err.message || err), cancelled ? 'warn' : 'error');
  }
}

$('connect-ble').addEventListener('click', () => connectWith(() => new BluetoothSource(ids, events)));
$('connect-serial').addEventListener('click', () => connectWith(() => new SerialSource(events)));
$('connect-bridge').addEventListener('click', () => connectWith(() => new BridgeSource($('bridge-url').value.trim(), events)));
$('connect-virtual').addEventListener('click', () => connectWith(() => new VirtualSource(wasm, $('scenario').value, current.entry.start, events)));
$('disconnect').addEventListener('click', () => {
  if (current && current.source) { current.source.close(); current.source = null; }
  $('disconnect').disabled = true;
  connStatus('Disconnected. The recording is kept; connect again to go on.', 'info');
});

/** Keeps a button press with the recording (the raw log holds only samples), so a resumed
 *  evaluation gets its modes and neutral pose back; queued after the appends so far. */
function keepPress(button) {
  const c = current;
  const press = { at_sample: c.ev.samples(), button };
  c.flushing = c.flushing.then(async () => {
    try {
      c.entry = await outbox.patchEntry(c.entry.id, (e) => ({ presses: [...(e.presses || []), press] }));
    } catch (err) {
      pageStatus('Could not keep the button press in this browser: ' + err.message + '.', 'error');
    }
  });
}

document.querySelectorAll('[data-toggle]').forEach((b) => b.addEventListener('click', () => {
  if (!current) { return; }
  current.ev.toggle(b.dataset.toggle);
  keepPress(b.dataset.toggle);
  draw();
}));

$('set-neutral').addEventListener('click', () => {
  if (!current) { return; }
  try {
    current.ev.set_neutral();
    keepPress('neutral');
    connStatus('Neutral set: forearm thumb-up and the wrist straight read 0° now.', 'ok');
  } catch (err) {
    connStatus('No orientation yet: connect the glove first.', 'warn');
  }
});

// --- magnetometer calibration (the core's exchange: `cal` with retries, ACK1–ACK3) -----------

$('calibrate').addEventListener('click', () => {
  if (!current || !current.source) { connStatus('Connect the glove first: the calibration runs on the glove.', 'warn'); return; }
  current.ev.start_calibration();
  $('calibration').hidden = false;
  $('cal-cancel').hidden = false;
  $('cal-status').textContent = 'Starting…';
  calibrationLoop();
});

$('cal-cancel').addEventListener('click', () => {
  if (current) { current.ev.cancel_calibration((Date.now() - current.entry.started_unix_ms) / 1000); }
});

async function calibrationLoop() {
  const c = current;
  if (!c) { return; }
  const t = (Date.now() - c.entry.started_unix_ms) / 1000;
  const step = JSON.parse(c.ev.calibration_step(t));
  if (!step) { return; }
  const p = step.progress;
  for (const li of document.querySelectorAll('.cal-stages li')) {
    if (li.dataset.phase === p.phase) { li.setAttribute('aria-current', 'step'); } else { li.removeAttribute('aria-current'); }
  }
  $('cal-progress').value = p.fraction;
  const status = $('cal-status');
  switch (step.action) {
    case 'send':
      try { await c.source.write(new Uint8Array([step.byte])); } catch (err) { status.textContent = 'Could not write to the glove: ' + err.message; }
      setTimeout(calibrationLoop, 0);
      return;
    case 'wait':
      if (p.phase !== 'requesting') { status.textContent = Math.ceil(p.remaining_s) + ' s left in this stage.'; } else { status.textContent = 'Waiting for the glove (attempt ' + p.attempts + ' of 10)…'; }
      setTimeout(calibrationLoop, Math.max(20, Math.min(250, (step.until_s - t) * 1000)));
      return;
    case 'finished':
      status.textContent = 'Calibration done: the glove stored the new magnetometer biases.';
      $('cal-cancel').hidden = true;
      return;
    default:
      status.textContent = 'Calibration failed: ' + step.message + '. Check the connection and try again.';
      $('cal-cancel').hidden = true;
  }
}

// --- mounting calibration (the core's guided procedure, timed on the samples' receive times) ---

$('calibrate-mounting').addEventListener('click', () => {
  if (!current) { return; }
  try {
    current.ev.start_mounting_calibration((Date.now() - current.entry.started_unix_ms) / 1000);
  } catch (err) {
    connStatus(String(err.message || err), 'warn');
    return;
  }
  $('mounting').hidden = false;
  $('mount-cancel').hidden = false;
  draw();
  $('mount-cancel').focus();
});

$('mount-cancel').addEventListener('click', () => {
  if (!current) { return; }
  current.ev.cancel_mounting_calibration();
  draw();
  $('calibrate-mounting').focus();
});

/** Draws the procedure's step, countdown and outcome (`view.mounting`, null before the first). */
function showMounting(m) {
  if (!m) { return; }
  $('mounting').hidden = false;
  const running = m.state === 'running';
  for (const li of document.querySelectorAll('#mounting .cal-stages li')) {
    if (running && li.dataset.phase === m.phase) { li.setAttribute('aria-current', 'step'); } else { li.removeAttribute('aria-current'); }
  }
  $('mount-instruction').textContent = running ? m.instruction : '';
  $('mount-progress').value = running ? m.done : (m.state === 'succeeded' ? 1 : 0);
  // Changed once a second at most, so the live region is not read out on every frame.
  const status = running ? Math.ceil(m.phase_left_s) + ' s left in this step, ' + Math.ceil(m.left_s) + ' s in all.' : m.outcome;
  if ($('mount-status').textContent !== status) { $('mount-status').textContent = status; }
  $('mount-status').className = m.state === 'failed' ? 'error' : '';
  $('mount-cancel').hidden = !running;
  if (!running && document.activeElement === $('mount-cancel')) { $('calibrate-mounting').focus(); }
}

window.addEventListener('pagehide', () => { flush(); });

// --- finish dialog --------------------------------------------------------------------------

$('finish').addEventListener('click', async () => {
  if (!current) { return; }
  await flush();
  const d = JSON.parse(current.ev.draft(current.entry.id));
  current.draft = d;
  const f = $('finish-form');
  for (const name of FIELDS) { f.elements[name].value = String(d[name]); f.elements[name].removeAttribute('aria-invalid'); }
  f.elements.methodology.value = d.methodology;
  f.elements.patient_id.value = d.patient_id;
  f.elements.notes.value = current.notes || '';
  // The last trial's setting (kept with the recording, so a reload keeps it too).
  const dbs = current.entry.dbs || { on: false, values: {}, sessions: {} };
  f.elements.dbs_on.checked = dbs.on;
  for (const [name, key] of DBS_FIELDS) { f.elements[name].value = dbs.values[key] == null ? '' : String(dbs.values[key]); f.elements[name].removeAttribute('aria-invalid'); }
  showDbs();
  $('finish-errors').textContent = '';
  // The marks that go with the upload, in the words the detail page will show.
  renderQuality($('finish-quality'), JSON.parse(current.ev.view()).quality);
  $('finish-dialog').showModal();
});

function showDbs() {
  const f = $('finish-form');
  $('dbs-fields').hidden = !f.elements.dbs_on.checked;
  const dbs = current && current.entry.dbs;
  const side = f.elements['dbs.side'].value;
  const uuid = dbs && dbs.sessions && dbs.sessions[side];
  $('dbs-session-text').textContent = uuid ? ' (session ' + uuid.slice(0, 8) + '…)' : '';
}
$('f-dbs-on').addEventListener('change', showDbs);
$('f-dbs-side').addEventListener('change', showDbs);

/** The stimulation setting from the dialog: put in `d` as `d.dbs` when the box is ticked, its
 *  problems added to `errors`. Returns what the next trial's dialog starts from (the box, the
 *  values, the session UUID of each side). */
function formDbs(d, errors) {
  const f = $('finish-form');
  const kept = current.entry.dbs || { on: false, values: {}, sessions: {} };
  const values = {};
  for (const [name, key] of DBS_FIELDS) { values[key] = f.elements[name].value.trim(); }
  const on = f.elements.dbs_on.checked;
  if (!on) { delete d.dbs; return { on, values, sessions: kept.sessions }; }
  const trial = {};
  for (const [name, key, kind] of DBS_FIELDS) {
    const text = values[key];
    if (kind === 'choice' || kind === 'text') {
      trial[key] = text;
      if (text === '') { errors.push({ field: name, message: kind === 'choice' ? 'must be chosen' : 'is required' }); }
      continue;
    }
    trial[key] = Number(text);
    if (text === '' || !isFinite(trial[key])) { errors.push({ field: name, message: 'must be a number' }); } else if (kind === 'integer' && !Number.isInteger(trial[key])) { errors.push({ field: name, message: 'must be a whole number' }); }
  }
  // One session per recording and side: a surgery keeps its UUID from trial to trial.
  const sessions = { ...kept.sessions };
  if (trial.side && !sessions[trial.side]) { sessions[trial.side] = newUuid(); }
  trial.session_uuid = sessions[trial.side] || newUuid();
  d.dbs = trial;
  return { on, values, sessions };
}

/** The upload from the dialog, or null (with the errors shown) when the server would refuse it. */
function formUpload() {
  const f = $('finish-form');
  const d = { ...current.draft };
  const errors = [];
  for (const name of FIELDS) {
    const text = f.elements[name].value.trim();
    d[name] = Number(text);
    if (text === '' || !isFinite(d[name])) { errors.push({ field: name, message: 'must be a number' }); }
  }
  d.methodology = f.elements.methodology.value;
  d.patient_id = f.elements.patient_id.value;
  const notes = f.elements.notes.value;
  if (notes.trim()) { d.notes = notes; } else { delete d.notes; }
  const dbs = formDbs(d, errors);
  if (!errors.length) { errors.push(...JSON.parse(wasm.upload_errors(JSON.stringify(d)))); }
  for (const el of f.querySelectorAll('input, textarea, select')) { el.removeAttribute('aria-invalid'); }
  if (errors.length) {
    for (const e of errors) { if (f.elements[e.field]) { f.elements[e.field].setAttribute('aria-invalid', 'true'); } }
    $('finish-errors').textContent = errors.map((e) => labelOf(e.field) + ' ' + e.message).join('. ') + '.';
    const first = errors.find((e) => f.elements[e.field]);
    if (first) { f.elements[first.field].focus(); }
    return null;
  }
  current.notes = notes;
  current.dbsKept = dbs;
  return d;
}

/** Keeps the dialog's stimulation setting with the recording (after the appends queued so far). */
function keepDbs() {
  const c = current;
  c.flushing = c.flushing.then(async () => {
    // Not kept in the browser: the next dialog still shows it (a reload would not).
    try { c.entry = await outbox.patchEntry(c.entry.id, () => ({ dbs: c.dbsKept })); } catch (err) { c.entry.dbs = c.dbsKept; }
  });
  return c.flushing;
}

function labelOf(field) {
  const input = $('finish-form').elements[field];
  const label = input && document.querySelector('label[for="' + input.id + '"]');
  return label ? label.textContent : field;
}

$('finish-dismiss').addEventListener('click', () => $('finish-dialog').close());

$('finish-continue').addEventListener('click', async () => {
  const up = formUpload();
  if (!up) { return; }
  up.uuid = newUuid();
  await flush();
  const e = current.entry;
  await outbox.copyAs(e.id, { id: up.uuid, user: USER, state: 'ready', start: e.start, started_unix_ms: e.started_unix_ms, upload: up });
  await keepDbs();
  $('finish-dialog').close();
  connStatus('Saved; measuring goes on.', 'ok');
  await refreshOutbox();
  sendAll(true);
});

$('finish-save').addEventListener('click', async () => {
  const up = formUpload();
  if (!up) { return; }
  await flush();
  const c = current;
  const entry = { ...(await outbox.getEntry(c.entry.id)), state: 'ready', upload: up };
  await outbox.putEntry(entry);
  stopRecording();
  $('finish-dialog').close();
  pageStatus('Evaluation of ' + up.patient_id + ' saved.', '');
  showStart();
  await refreshOutbox();
  sendAll(true);
});

function stopRecording() {
  const c = current;
  if (!c) { return; }
  current = null;
  clearInterval(c.timer);
  if (c.source) { c.source.close(); }
  $('disconnect').disabled = true;
  c.ev.free();
}

// --- outbox and uploads -------------------------------------------------------------------

let sending = false;
/** A send was asked for while one ran (`true`: by hand): it runs once the current one ends, so an
 *  `online` event during a send that failed offline is not lost until the next periodic retry. */
let sendAgain = null;
/** The server answered that the sign-in has ended: nothing is sent until the user signs in again. */
let signInNeeded = false;

/** Shows or hides the "sign in again" notice; `other` explains a sign-in as someone else. */
function askToSignIn(on, other) {
  signInNeeded = on;
  $('sign-in-again').hidden = !on;
  $('sign-in-other').hidden = !other;
  $('sign-in-other').textContent = other || '';
}

/** What the sign-in notice adds when another user has signed in in this browser since. */
function otherUserText() {
  return 'This browser is now signed in as someone else. These evaluations belong to ' +
    ($('sign-in-again').dataset.name || 'the user who recorded them') + ': sign out and sign in as them to send them.';
}

/** Sends every finished evaluation of this user; `byHand` also retries refused ones. */
async function sendAll(byHand) {
  if (sending) { sendAgain = sendAgain === true || byHand === true; return; }
  sending = true;
  try {
    if (signInNeeded) {
      // Signed in again since (another tab)? Then this page takes the new session's token.
      const now = await refreshSession(USER);
      if (now === 'other-user') { askToSignIn(true, otherUserText()); }
      if (now !== 'signed-in') { return; }
      askToSignIn(false);
    }
    for (const e of await outbox.entriesOf(USER)) {
      if (e.state !== 'ready' || (e.refused && byHand !== true)) { continue; }
      try {
        await uploadEvaluation(USER, e.upload, await outbox.rawLogOf(e.id));
        await outbox.removeEntry(e.id);
        pageStatus('Evaluation of ' + e.upload.patient_id + ' uploaded.', '');
      } catch (err) {
        await outbox.putEntry({ ...e, attempts: (e.attempts || 0) + 1, last_error: err.message, refused: err instanceof Refused });
        if (err instanceof SignedOut) { askToSignIn(true, err instanceof OtherUser ? otherUserText() : undefined); $('sign-in-link').focus(); }
        if (!(err instanceof Refused)) { break; } // no network or no sign-in: the others would fail as well
      }
    }
  } catch (err) {
    pageStatus('The outbox could not be read: ' + err.message, 'error');
  } finally {
    sending = false;
    await refreshOutbox();
    if (sendAgain !== null) { const hand = sendAgain; sendAgain = null; sendAll(hand); }
  }
}

async function refreshOutbox() {
  let entries;
  try { entries = await outbox.entriesOf(USER); } catch (err) { return; }
  entries = entries.filter((e) => !current || e.id !== current.entry.id);
  $('outbox-empty').hidden = entries.length > 0;
  const items = entries.map((e) => {
    const li = document.createElement('li');
    li.dataset.id = e.id;
    const what = document.createElement('span');
    what.textContent = e.start.patient_id + ' · ' + new Date(e.started_unix_ms).toLocaleString() + ' · ' + Math.round(e.bytes / 1024) + ' KB';
    const state = document.createElement('span');
    state.className = 'state' + (e.last_error ? ' error' : '');
    state.textContent = e.state === 'recording' ? 'interrupted while measuring' : (e.last_error || 'waiting to be uploaded');
    li.append(what, state);
    const button = (text, onClick) => {
      const b = document.createElement('button');
      b.type = 'button'; b.className = 'btn small'; b.textContent = text;
      b.setAttribute('aria-label', text + ': ' + e.start.patient_id);
      b.addEventListener('click', onClick);
      li.append(b);
    };
    if (e.state === 'ready') { button('Upload now', () => sendAll(true)); } else { button('Resume', () => resume(e)); }
    button('Discard', async () => {
      if (!confirm('Discard the evaluation of ' + e.start.patient_id + '? It has not reached the server; this cannot be undone.')) { return; }
      await outbox.removeEntry(e.id);
      refreshOutbox();
    });
    return li;
  });
  $('outbox-list').replaceChildren(...items);
}

// --- boot -----------------------------------------------------------------------------------

async function boot() {
  try {
    await init();
  } catch (err) {
    pageStatus('The evaluation module could not be loaded (' + (err.message || err) + '). Reload the page.', 'error');
    return;
  }
  ids = JSON.parse(wasm.ble_ids());
  const select = $('scenario');
  for (const s of JSON.parse(wasm.scenarios())) {
    const o = document.createElement('option');
    o.value = s.name; o.textContent = s.name; o.title = s.description;
    select.append(o);
  }
  select.value = 'random';
  targets = await fetchTargets();
  try {
    await outbox.open();
  } catch (err) {
    pageStatus(err.message, 'error');
    return;
  }
  if (!BluetoothSource.available()) {
    pageStatus('This browser has no Web Bluetooth: connect the glove by serial, through the bridge, or use the virtual glove.', 'info');
    $('page-status').dataset.about = 'bluetooth';
  } else {
    pageStatus('', '');
  }
  const interrupted = (await outbox.entriesOf(USER)).filter((e) => e.state === 'recording');
  await refreshOutbox();
  if (interrupted.length) { offerResume(interrupted[interrupted.length - 1]); } else { showStart(); }
  window.addEventListener('online', () => sendAll());
  // A sign-in in another tab (app.js notes each signed-in page view), or coming back to this tab.
  window.addEventListener('storage', (e) => { if (e.key === 'bioglove-signed-in' && signInNeeded) { sendAll(); } });
  window.addEventListener('focus', () => { if (signInNeeded) { sendAll(); } });
  document.addEventListener('visibilitychange', () => { if (signInNeeded && document.visibilityState === 'visible') { sendAll(); } });
  setInterval(() => sendAll(), RETRY_MS);
  sendAll();
  root.dataset.ready = '1';
}

boot();
