// What the evaluation page draws from the module's view (glove-wasm `View`): the measurement
// cards, the warnings, the quality marks, the live chart (uPlot) and the 3D forearm and hand
// (three.js).

const PAIRS = ['flexion_extension', 'pronation_supination', 'radial_ulnar'];
const fmt = (x) => (Math.round(x * 10) / 10).toFixed(1);

/** Updates the cards and warnings. */
export function renderMeasures(view) {
  const live = view.live;
  for (const name of PAIRS) {
    const pv = live[name];
    const card = document.querySelector('.measure[data-pair="' + name + '"]');
    const toggle = card.querySelector('.toggle');
    setToggle(toggle, pv.mode);
    for (const sideName of ['positive', 'negative']) {
      const side = pv[sideName];
      const el = card.querySelector('.side[data-side="' + sideName + '"]');
      const max = maxOf(view.maxima, side.movement);
      el.querySelector('.value').textContent = fmt(side.value_deg) + '°';
      el.querySelector('.max-value').textContent = fmt(max);
      const pct = max / view.targets[side.movement] * 100 || 0;
      const bar = el.querySelector('.bar');
      bar.querySelector('.fill').style.width = Math.min(100, pct) + '%';
      bar.setAttribute('aria-valuenow', String(Math.round(Math.min(100, pct))));
      bar.classList.toggle('reached', pct >= 100);
      el.querySelector('.pct').textContent = Math.round(pct) + ' % of target';
    }
  }
  const r = live.rigidity;
  setToggle(document.querySelector('.toggle[data-toggle="rigidity"]'), r.mode);
  document.getElementById('rigidity-value').textContent = r.improvement_percent == null ? '—' : fmt(r.improvement_percent) + ' %';
  document.getElementById('rigidity-pending').textContent = r.mode === 'live' ? r.pending_samples + ' samples toward the next window' : '';
  document.getElementById('rigidity-max').textContent = fmt(view.maxima.rigidity_improvement_percent);

  const list = document.getElementById('warnings');
  const text = view.warnings.map((w) => w.message);
  if (list.dataset.shown !== JSON.stringify(text)) {
    list.dataset.shown = JSON.stringify(text);
    list.replaceChildren(...text.map((t) => { const li = document.createElement('li'); li.textContent = t; return li; }));
  }
}

/** Ticks the glove check's poses each sensor was seen still in (`view.glove_check`). */
export function renderGloveCheck(root, check) {
  const key = JSON.stringify(check);
  if (root.dataset.shown === key) { return; }
  root.dataset.shown = key;
  for (const p of check.poses) {
    const row = root.querySelector(`tr[data-pose="${p.pose}"]`);
    if (!row) { continue; }
    for (const imu of ['hand', 'arm']) {
      const cell = row.querySelector(`td[data-imu="${imu}"]`);
      cell.textContent = p[imu] ? '✓ seen' : 'not yet';
      cell.className = p[imu] ? 'seen' : '';
    }
  }
  const done = check.poses.filter((p) => p.hand && p.arm).length;
  const uncorrected = [['hand', 'hand'], ['arm', 'forearm']]
    .filter(([imu]) => !check.compass_corrected[imu])
    .map(([, name]) => name);
  const why = check.compass_corrected.ended
    ? ': the mounting calibration came first (its neutral pose took the compass as it was). Do the check before it next time.'
    : ': the field changed from pose to pose (metal nearby?) or the glove was calibrated since. Repeat the poses away from metal.';
  const compass = uncorrected.length === 0
    ? ' Compass corrected for both.'
    : ' Compass not corrected for the ' + uncorrected.join(' and ') + ' sensor'
      + (uncorrected.length > 1 ? 's' : '') + why;
  root.querySelector('[role=status]').textContent = check.complete
    ? 'Done: both sensors were seen still in all six poses.' + compass
    : done + ' of 6 poses done for both sensors.';
}

/**
 * Fills a quality-marks table (`root` holds a `.doubt-summary` and a `tbody`) with the module's
 * marks (glove-wasm `View.quality`: the detail page's lines), only when they changed.
 */
export function renderQuality(root, shown) {
  const key = JSON.stringify(shown);
  if (root.dataset.shown === key) { return; }
  root.dataset.shown = key;
  const summary = root.querySelector('.doubt-summary');
  summary.hidden = shown.doubts === 0;
  summary.replaceChildren(warningSign(), ' ' + shown.doubts + ' of ' + shown.lines.length + ' marks flagged: check before relying on the angles.');
  root.querySelector('tbody').replaceChildren(...shown.lines.map((l) => {
    const tr = document.createElement('tr');
    if (l.doubt) { tr.className = 'doubt'; }
    const th = document.createElement('th');
    th.scope = 'row';
    th.textContent = l.label;
    const value = document.createElement('td');
    value.textContent = l.value;
    const caution = document.createElement('td');
    if (l.doubt) {
      const strong = document.createElement('strong');
      strong.className = 'doubt-mark';
      strong.append(warningSign(), ' ' + l.doubt);
      caution.append(strong);
    }
    tr.append(th, value, caution);
    return tr;
  }));
}

/** The warning sign before a flagged mark, hidden from screen readers (the words say it). */
function warningSign() {
  const span = document.createElement('span');
  span.setAttribute('aria-hidden', 'true');
  span.textContent = '⚠';
  return span;
}

/** The maximum of a movement (the core's Maxima field names). */
function maxOf(maxima, movement) {
  const key = {
    flexion: 'flexion_deg', extension: 'extension_deg', pronation: 'pronation_deg', supination: 'supination_deg',
    radial_deviation: 'radial_deg', ulnar_deviation: 'ulnar_deg',
  }[movement];
  return maxima[key] || 0;
}

function setToggle(button, mode) {
  const maximum = mode === 'maximum';
  const label = maximum ? 'Maximum' : 'Live';
  if (button.textContent !== label) {
    button.textContent = label;
    button.setAttribute('aria-pressed', String(maximum));
    button.title = maximum ? 'Showing the maxima (frozen). Press for a new measurement.' : 'Measuring live. Press to freeze the maxima.';
  }
}

/** The live chart: the three angles and the flexion-axis rate over the last 20 s. */
export class Chart {
  constructor(el) {
    this.el = el;
    this.data = [[], [], [], [], []];
    this.plot = null;
    this.dirty = false;
    if (!window.uPlot) { el.textContent = 'The chart library did not load.'; return; }
    const width = Math.max(300, el.clientWidth || 600);
    this.plot = new window.uPlot({
      width, height: 220,
      scales: { x: { time: false }, rate: { auto: true } },
      axes: [{ label: 's' }, { label: '°' }, { side: 1, scale: 'rate', label: '°/s', grid: { show: false } }],
      series: [
        { label: 't' },
        { label: 'Flexion (+)/extension', stroke: '#0a5c8a', width: 2 },
        { label: 'Pronation (+)/supination', stroke: '#a4262c', width: 2 },
        { label: 'Ulnar (+)/radial', stroke: '#1e7a3c', width: 2 },
        { label: 'Flexion-axis rate', stroke: '#6b4500', scale: 'rate', width: 1, show: false },
      ],
    }, this.data, el);
  }

  push(t, view) {
    const a = view.live.angles;
    if (!this.plot || !a) { return; }
    const d = this.data;
    d[0].push(t); d[1].push(a.flexion_extension_deg); d[2].push(a.pronation_supination_deg); d[3].push(a.radial_ulnar_deg);
    d[4].push(view.flexion_rate_dps == null ? null : view.flexion_rate_dps);
    while (d[0].length && d[0][0] < t - 20) { for (const s of d) { s.shift(); } }
    this.dirty = true;
  }

  /** Shows the rate series while rigidity is measured live. */
  showRate(on) { if (this.plot && this.plot.series[4].show !== on) { this.plot.setSeries(4, { show: on }); } }

  draw() { if (this.plot && this.dirty) { this.plot.setData(this.data); this.dirty = false; } }
}

/** The 3D view; without WebGL it says so and stays empty. */
export class HandView {
  constructor(el, threeUrl) {
    this.el = el;
    this.ready = import(threeUrl).then((THREE) => this.build(THREE)).catch((e) => {
      document.getElementById('three-caption').textContent = 'Forearm and hand: 3D view unavailable (' + (e && e.message ? e.message : 'no WebGL') + ').';
    });
  }

  build(THREE) {
    const w = this.el.clientWidth || 300;
    const h = this.el.clientHeight || 240;
    this.renderer = new THREE.WebGLRenderer({ antialias: true });
    this.renderer.setSize(w, h);
    this.el.appendChild(this.renderer.domElement);
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color(0xf5f7fa);
    this.camera = new THREE.PerspectiveCamera(40, w / h, 0.01, 10);
    this.camera.position.set(0.35, 0.3, 0.45);
    this.camera.lookAt(0, 0, 0);
    this.scene.add(new THREE.AmbientLight(0xffffff, 0.6));
    const sun = new THREE.DirectionalLight(0xffffff, 1.2);
    sun.position.set(1, 2, 1);
    this.scene.add(sun);
    this.scene.add(new THREE.GridHelper(0.8, 8, 0x9aa5b4, 0xd5dbe3));
    // Segment frames (profile module): y along the segment toward the fingers, z out of the
    // back; the wrist sits at the origin.
    const segment = (len, wid, thick, color, offset) => {
      const g = new THREE.Group();
      const m = new THREE.Mesh(new THREE.BoxGeometry(wid, len, thick), new THREE.MeshLambertMaterial({ color }));
      m.position.set(0, offset, 0);
      const back = new THREE.Mesh(new THREE.BoxGeometry(wid * 0.6, len * 0.6, 0.004), new THREE.MeshLambertMaterial({ color: 0xffb000 }));
      back.position.set(0, offset, thick / 2 + 0.002);
      g.add(m); g.add(back);
      this.scene.add(g);
      return g;
    };
    this.arm = segment(0.26, 0.07, 0.05, 0x0a5c8a, -0.13);
    this.hand = segment(0.1, 0.085, 0.025, 0xc9d4df, 0.05);
    // Earth NWU (z up) to three's y-up frame: −90° about x.
    this.toThree = new THREE.Quaternion().setFromAxisAngle(new THREE.Vector3(1, 0, 0), -Math.PI / 2);
    this.q = new THREE.Quaternion();
    this.renderer.render(this.scene, this.camera);
  }

  show(segments) {
    if (!this.renderer || !segments) { return; }
    const set = (obj, [w, x, y, z]) => { obj.quaternion.copy(this.toThree).multiply(this.q.set(x, y, z, w)); };
    set(this.arm, segments[0]);
    set(this.hand, segments[1]);
    // How far the drawn hand is turned from the drawn forearm, degrees (for the page's tests).
    this.bendDeg = this.arm.quaternion.angleTo(this.hand.quaternion) * 180 / Math.PI;
    this.renderer.render(this.scene, this.camera);
  }
}
