// SPDX-License-Identifier: Apache-2.0
// pkm-web's page: the live view of pkmd from /api/stream (Server-Sent Events), plain JavaScript
// without a build step. Libraries: three.js (global THREE, r111) for the 3D view and dygraphs
// (global Dygraph) for the strip charts, both served by pkm-web from Debian's packages; the page
// works, degraded, without either.
//
// window.pkmWeb is kept current for tests and for a curious operator (docs/web.md lists it).
'use strict';

(function () {
  const WINDOW_S = 10;          // strip charts show the last 10 s of machine time
  const MAX_CHART_ROWS = 1000;  // per chart and window: faster streams are thinned for drawing
  const TRACK_LEN = 4000;       // platformTrack entries kept
  const DRIVES = 6;
  const COLORS = ['#1f77b4', '#ff7f0e', '#2ca02c', '#d62728', '#9467bd', '#8c564b'];

  const W = {
    connected: false, rateHz: null, decimation: null, cycleRateHz: null,
    samples: 0, firstCycle: null, lastCycle: null, lost: 0, webLost: 0,
    chartPoints: { error: 0, current: 0, inertia: 0 },
    platform: { x: 0, y: 0, z: 0 }, platformTrack: [],
    banner: { visible: false, text: '', shownAtMs: null },
    state: '', mode: '', progress: null, timingBins: 0,
    upstreamConnected: false, commands: false, view3d: 'none', hellos: 0,
  };
  window.pkmWeb = W;

  const $ = (id) => document.getElementById(id);

  // ---- token (for commands): typed once, or from the URL fragment; sessionStorage only ----
  const TOKEN_KEY = 'pkm-web-token';
  function takeFragmentToken() {
    const h = window.location.hash || '';
    const m = /^#(?:.*&)?token=([^&]*)/.exec(h);
    if (m) {
      try { sessionStorage.setItem(TOKEN_KEY, decodeURIComponent(m[1])); } catch (e) { /* storage disabled */ }
      // The fragment never reaches a server; still, take it out of the address bar and history.
      history.replaceState(null, '', window.location.pathname);
    }
  }
  function token() {
    try { return sessionStorage.getItem(TOKEN_KEY) || ''; } catch (e) { return ''; }
  }
  function setToken(t) {
    try {
      if (t) sessionStorage.setItem(TOKEN_KEY, t); else sessionStorage.removeItem(TOKEN_KEY);
    } catch (e) { /* storage disabled */ }
    renderTokenBox();
  }

  // ---- state, mode, progress, banner ----
  function setText(id, text) {
    const el = $(id);
    if (el && el.textContent !== text) el.textContent = text;
  }
  function setState(s) {
    if (typeof s !== 'string' || s === W.state) return;
    W.state = s;
    setText('state', s);
    const el = $('state');
    if (el) el.className = 'state state-' + s.replace(/[^a-z_-]/gi, '');
    updateControls();
  }
  function setMode(m) {
    if (typeof m !== 'string' || m === W.mode) return;
    W.mode = m;
    setText('mode', m);
    const sel = $('mode-select');
    if (sel && document.activeElement !== sel) sel.value = m;
  }
  function setProgress(motion) {
    const bar = $('motion-progress');
    if (motion && typeof motion.t === 'number' && typeof motion.duration === 'number' && motion.duration > 0) {
      const p = Math.min(1, Math.max(0, motion.t / motion.duration));
      W.progress = p;
      if (bar) bar.value = p;
      setText('motion-text', (motion.name ? motion.name + ' ' : '') + motion.t.toFixed(1) + ' / ' +
        motion.duration.toFixed(1) + ' s');
    } else {
      W.progress = null;
      if (bar) bar.value = 0;
      setText('motion-text', 'none');
    }
  }

  let faultCycle = -1;  // the cycle of the fault the banner shows
  function showFault(text, cycle) {
    const el = $('fault-banner');
    if (!W.banner.visible) {
      W.banner.visible = true;
      W.banner.shownAtMs = Date.now();
    }
    if (text && (W.banner.text !== text)) W.banner.text = text;
    if (typeof cycle === 'number') faultCycle = Math.max(faultCycle, cycle);
    if (el) {
      el.textContent = W.banner.text;
      el.hidden = false;
    }
  }
  function clearFault() {
    if (!W.banner.visible) return;
    W.banner.visible = false;
    W.banner.text = '';
    W.banner.shownAtMs = null;
    faultCycle = -1;
    const el = $('fault-banner');
    if (el) { el.hidden = true; el.textContent = ''; }
  }
  function faultText(code, message, stop) {
    let t = 'FAULT ' + (code || '');
    if (stop) t += ' (' + stop + ' stop)';
    if (message) t += ': ' + message;
    return t;
  }

  // ---- strip charts ----
  function makeChart(id, unit, key) {
    return { id, unit, key, rows: [], graph: null, pending: 0, lastT: -Infinity };
  }
  const charts = {
    error: makeChart('chart-error', 'um', 'error'),
    current: makeChart('chart-current', 'A', 'current'),
    inertia: makeChart('chart-inertia', 'kg', 'inertia'),
  };
  function chartPush(c, t, values, scale) {
    if (!Array.isArray(values) || values.length < DRIVES) return;
    if (t < c.lastT) c.rows = [];  // machine time went back: pkmd restarted
    if (t - c.lastT < WINDOW_S / MAX_CHART_ROWS && c.rows.length) return;
    c.lastT = t;
    const row = [t];
    for (let j = 0; j < DRIVES; ++j) row.push(typeof values[j] === 'number' ? values[j] * scale : null);
    c.rows.push(row);
    while (c.rows.length && c.rows[0][0] < t - WINDOW_S) c.rows.shift();
    c.pending += 1;
  }
  // The legend as class names, not inline styles: the page's Content-Security-Policy
  // (style-src 'self') drops the style attributes dygraphs' own legend would carry.
  function legendFormatter(data) {
    const parts = [];
    if (data.x != null) parts.push('t ' + data.xHTML);
    for (let j = 0; j < data.series.length; ++j) {
      const s = data.series[j];
      const v = data.x != null && s.yHTML !== undefined ? ' ' + s.yHTML : '';
      parts.push('<span class="legend-d' + (j + 1) + '">' + s.label + v + '</span>');
    }
    return parts.join('  ');
  }
  function chartDraw(c) {
    if (!c.pending || !c.rows.length) return;
    const el = $(c.id);
    if (!el || typeof window.Dygraph !== 'function') {
      if (el && !el.dataset.unavailable) {
        el.dataset.unavailable = '1';
        el.textContent = 'charts unavailable (dygraphs not installed: apt-get install libjs-dygraphs)';
      }
      c.pending = 0;
      return;
    }
    const labels = ['t'];
    for (let j = 1; j <= DRIVES; ++j) labels.push('drive ' + j);
    try {
      if (!c.graph) {
        el.textContent = '';
        // The legend (the values under the cursor, or the latest) below the chart, not over it.
        let legend = document.getElementById(c.id + '-legend');
        if (!legend) {
          legend = document.createElement('div');
          legend.id = c.id + '-legend';
          legend.className = 'legend';
          el.insertAdjacentElement('afterend', legend);
        }
        c.graph = new window.Dygraph(el, c.rows, {
          labels, colors: COLORS, xlabel: 't [s]', ylabel: c.unit, legend: 'always', labelsDiv: legend,
          labelsSeparateLines: false, legendFormatter,
          strokeWidth: 1.2, animatedZooms: false, interactionModel: {}, labelsKMB: false,
          axes: { x: { valueFormatter: (v) => v.toFixed(3) + ' s' } },
        });
      } else {
        c.graph.updateOptions({ file: c.rows });
      }
      W.chartPoints[c.key] += c.pending;
    } catch (e) {
      console.error('chart', c.id, e);
    }
    c.pending = 0;
  }

  // ---- 3D view ----
  const V = { scene: null, renderer: null, camera: null, platform: null, struts: [], base: [], pj: [], dirty: false,
    geomKey: '', az: -0.7, el: 0.45, dist: 3, target: null, homeZ: 0.8 };

  function sortByAngle(points) {
    return points.slice().sort((p, q) => Math.atan2(p[1], p[0]) - Math.atan2(q[1], q[0]));
  }
  function set3dNote(text) {
    const box = $('view3d');
    if (!box) return;
    let note = box.querySelector('.note');
    if (!note) {
      note = document.createElement('div');
      note.className = 'note';
      box.appendChild(note);
    }
    note.textContent = text;
  }

  function build3d(geom) {
    if (!geom || !Array.isArray(geom.base_joints) || !Array.isArray(geom.platform_joints) ||
        geom.base_joints.length !== DRIVES || geom.platform_joints.length !== DRIVES) return;
    const key = JSON.stringify([geom.base_joints, geom.platform_joints]);
    if (key === V.geomKey) return;
    V.geomKey = key;
    const home = Array.isArray(geom.home_pose) ? geom.home_pose : [0, 0, 0.8, 0, 0, 0];
    V.homeZ = home[2];
    V.pj = geom.platform_joints.map((p) => p.slice());
    V.base = geom.base_joints.map((p) => p.slice());
    if (typeof window.THREE !== 'object') {
      W.view3d = 'unavailable';
      set3dNote('3D view unavailable (three.js not installed: apt-get install libjs-three)');
      return;
    }
    const T = window.THREE;
    const scene = new T.Scene();
    scene.background = new T.Color(0xf4f6f8);
    scene.add(new T.AmbientLight(0xffffff, 0.55));
    const sun = new T.DirectionalLight(0xffffff, 0.7);
    sun.position.set(2, -3, 5);
    scene.add(sun);
    const radius = Math.max(0.1, ...V.base.map((a) => Math.hypot(a[0], a[1])));
    const grid = new T.GridHelper(radius * 4, 20, 0xb0b8c0, 0xd8dde2);
    grid.rotation.x = Math.PI / 2;  // GridHelper lies in x-z; the machine's floor is x-y
    scene.add(grid);
    scene.add(new T.AxesHelper(radius * 0.5));
    // Base: joints and the polygon through them.
    const jointGeo = new T.SphereBufferGeometry(radius * 0.035, 16, 12);
    const baseMat = new T.MeshLambertMaterial({ color: 0x37474f });
    for (const a of V.base) {
      const s = new T.Mesh(jointGeo, baseMat);
      s.position.set(a[0], a[1], a[2]);
      scene.add(s);
    }
    const ring = sortByAngle(V.base).map((a) => new T.Vector3(a[0], a[1], a[2]));
    ring.push(ring[0].clone());
    scene.add(new T.Line(new T.BufferGeometry().setFromPoints(ring), new T.LineBasicMaterial({ color: 0x37474f })));
    // Platform: a group at the pose; the plate through its joints, in its own frame.
    const platform = new T.Group();
    const poly = sortByAngle(V.pj);
    const cz = poly.reduce((s, p) => s + p[2], 0) / poly.length;
    const verts = [];
    for (let i = 0; i < poly.length; ++i) {
      const p = poly[i], q = poly[(i + 1) % poly.length];
      verts.push(0, 0, cz, p[0], p[1], p[2], q[0], q[1], q[2]);
    }
    const plateGeo = new T.BufferGeometry();
    plateGeo.setAttribute('position', new T.Float32BufferAttribute(verts, 3));
    plateGeo.computeVertexNormals();
    const plate = new T.Mesh(plateGeo, new T.MeshLambertMaterial({ color: 0x90a4ae, side: T.DoubleSide,
      transparent: true, opacity: 0.85 }));
    platform.add(plate);
    const platMat = new T.MeshLambertMaterial({ color: 0x455a64 });
    for (const p of V.pj) {
      const s = new T.Mesh(jointGeo, platMat);
      s.position.set(p[0], p[1], p[2]);
      platform.add(s);
    }
    platform.add(new T.AxesHelper(radius * 0.25));
    scene.add(platform);
    // Struts: unit cylinders along y, stretched and turned onto a_j -> r + R p_j every update.
    const strutGeo = new T.CylinderBufferGeometry(radius * 0.015, radius * 0.015, 1, 10);
    V.struts = V.base.map((a, j) => {
      const m = new T.Mesh(strutGeo, new T.MeshLambertMaterial({ color: COLORS[j] }));
      scene.add(m);
      return m;
    });
    V.scene = scene;
    V.platform = platform;
    V.target = new T.Vector3(0, 0, V.homeZ * 0.5);
    V.dist = Math.max(radius * 4.5, V.homeZ * 2.5);
    V.camera = new T.PerspectiveCamera(40, 1.5, 0.01, 100);
    V.camera.up.set(0, 0, 1);
    placeCamera();
    setPose(home, null, false);
    // Rendering needs WebGL; without it (a headless browser without GPU) the scene graph above is
    // still built and kept at the measured pose.
    if (!V.renderer && W.view3d !== 'unavailable') {
      try {
        V.renderer = new T.WebGLRenderer({ antialias: true });
        V.renderer.setPixelRatio(window.devicePixelRatio || 1);
        $('view3d').appendChild(V.renderer.domElement);
        hookMouse(V.renderer.domElement);
        W.view3d = 'webgl';
        resize3d();
      } catch (e) {
        V.renderer = null;
        W.view3d = 'unavailable';
        set3dNote('3D view unavailable (no WebGL in this browser); the pose is shown below');
      }
    }
    V.dirty = true;
  }

  function placeCamera() {
    if (!V.camera) return;
    const c = Math.cos(V.el);
    V.camera.position.set(V.target.x + V.dist * c * Math.cos(V.az), V.target.y + V.dist * c * Math.sin(V.az),
      V.target.z + V.dist * Math.sin(V.el));
    V.camera.lookAt(V.target);
    V.dirty = true;
  }
  function hookMouse(canvas) {
    let drag = null;
    canvas.addEventListener('pointerdown', (e) => { drag = { x: e.clientX, y: e.clientY }; canvas.setPointerCapture(e.pointerId); });
    canvas.addEventListener('pointerup', () => { drag = null; });
    canvas.addEventListener('pointermove', (e) => {
      if (!drag) return;
      V.az -= (e.clientX - drag.x) * 0.008;
      V.el = Math.min(1.5, Math.max(-0.2, V.el + (e.clientY - drag.y) * 0.008));
      drag = { x: e.clientX, y: e.clientY };
      placeCamera();
    });
    canvas.addEventListener('wheel', (e) => {
      e.preventDefault();
      V.dist = Math.min(50, Math.max(0.2, V.dist * (e.deltaY > 0 ? 1.1 : 1 / 1.1)));
      placeCamera();
    }, { passive: false });
  }
  function resize3d() {
    if (!V.renderer || !V.camera) return;
    const box = $('view3d');
    const w = Math.max(200, box.clientWidth), h = Math.max(200, Math.round(w * 0.66));
    V.renderer.setSize(w, h);
    V.camera.aspect = w / h;
    V.camera.updateProjectionMatrix();
    V.dirty = true;
  }

  // The platform object at pose [x, y, z, a, b, c], R = Rz(c) Ry(b) Rx(a): three.js's Euler
  // order 'ZYX' is exactly that product.
  function setPose(pose, cycle, record) {
    if (!Array.isArray(pose) || pose.length < 6 || pose.some((v) => typeof v !== 'number')) return;
    if (V.platform) {
      const T = window.THREE;
      V.platform.position.set(pose[0], pose[1], pose[2]);
      V.platform.rotation.set(pose[3], pose[4], pose[5], 'ZYX');
      V.platform.updateMatrixWorld(true);
      const up = new T.Vector3(0, 1, 0);
      for (let j = 0; j < DRIVES; ++j) {
        const a = new T.Vector3(V.base[j][0], V.base[j][1], V.base[j][2]);
        const b = V.platform.localToWorld(new T.Vector3(V.pj[j][0], V.pj[j][1], V.pj[j][2]));
        const d = b.clone().sub(a);
        const len = d.length();
        const s = V.struts[j];
        s.position.copy(a).addScaledVector(d, 0.5);
        s.scale.set(1, Math.max(len, 1e-6), 1);
        if (len > 1e-9) s.quaternion.setFromUnitVectors(up, d.multiplyScalar(1 / len));
      }
      W.platform = { x: V.platform.position.x, y: V.platform.position.y, z: V.platform.position.z };
      V.dirty = true;
    } else {
      W.platform = { x: pose[0], y: pose[1], z: pose[2] };
    }
    if (record) {
      W.platformTrack.push([cycle, W.platform.x, W.platform.y, W.platform.z]);
      if (W.platformTrack.length > TRACK_LEN) W.platformTrack.splice(0, W.platformTrack.length - TRACK_LEN);
      setText('pose-text', 'x ' + (pose[0] * 1e3).toFixed(3) + '  y ' + (pose[1] * 1e3).toFixed(3) + '  z ' +
        (pose[2] * 1e3).toFixed(3) + ' mm   a ' + deg(pose[3]) + '  b ' + deg(pose[4]) + '  c ' + deg(pose[5]) + ' deg');
    }
  }
  function deg(r) { return (r * 180 / Math.PI).toFixed(3); }

  function frame() {
    if (V.renderer && V.dirty && V.scene && V.camera) {
      V.renderer.render(V.scene, V.camera);
      V.dirty = false;
    }
    window.requestAnimationFrame(frame);
  }

  // ---- timing histogram ----
  function drawTiming(m) {
    const bins = Array.isArray(m.latency_histogram) ? m.latency_histogram : [];
    W.timingBins = bins.length;
    const canvas = $('timing');
    const text = [];
    const f = (v) => (typeof v === 'number' ? v.toFixed(1) : '-');
    if (m.wake_latency) text.push('wake-up latency max ' + f(m.wake_latency.max_us) + ' us');
    text.push('p50 ' + f(m.latency_p50_us) + '  p99 ' + f(m.latency_p99_us) + '  p99.9 ' + f(m.latency_p999_us) + ' us');
    if (m.compute_time) text.push('compute max ' + f(m.compute_time.max_us) + ' us');
    text.push('overruns ' + (m.overruns ?? '-') + ', missed ' + (m.missed_cycles ?? '-') + ', beyond range ' +
      (m.latency_overflow ?? '-'));
    setText('timing-text', text.join('  |  '));
    if (!canvas || !canvas.getContext) return;
    const w = canvas.clientWidth || 600, h = canvas.clientHeight || 140;
    if (canvas.width !== w) canvas.width = w;
    if (canvas.height !== h) canvas.height = h;
    const g = canvas.getContext('2d');
    if (!g) return;
    g.clearRect(0, 0, w, h);
    if (!bins.length) return;
    const range = typeof m.histogram_range_us === 'number' && m.histogram_range_us > 0 ? m.histogram_range_us
      : bins[bins.length - 1].upper_us;
    const maxLog = Math.max(...bins.map((b) => Math.log10(1 + b.count)));
    const pad = 18;
    g.fillStyle = '#1f77b4';
    for (const b of bins) {
      const x0 = pad + (b.lower_us / range) * (w - 2 * pad), x1 = pad + (b.upper_us / range) * (w - 2 * pad);
      const bh = maxLog > 0 ? (Math.log10(1 + b.count) / maxLog) * (h - 2 * pad) : 0;
      g.fillRect(x0, h - pad - bh, Math.max(1, x1 - x0 - 1), bh);
    }
    g.fillStyle = '#333';
    g.font = '11px sans-serif';
    g.fillText('0', pad, h - 4);
    g.fillText(range.toFixed(0) + ' us', w - pad - 40, h - 4);
    g.fillText('count (log)', pad, 12);
  }

  // ---- commands ----
  function renderTokenBox() {
    const box = $('token-box');
    if (!box) return;
    box.hidden = !W.commands || !!token();
  }
  let armed = null;  // {name, until}: enable and run need a second click within 3 s
  function updateControls() {
    const moving = W.state === 'moving' || W.state === 'stopping';
    for (const [id, ok] of [['btn-enable', !moving], ['btn-run', W.state === 'enabled'],
      ['btn-mode', W.state !== 'moving' && W.state !== 'stopping']]) {
      const b = $(id);
      if (b) b.disabled = !ok;
    }
  }
  function buildControls() {
    const box = $('controls');
    if (!box || box.dataset.built) return;
    box.dataset.built = '1';
    box.hidden = false;
    const add = (id, label, cls, onclick) => {
      const b = document.createElement('button');
      b.id = id;
      b.type = 'button';
      b.textContent = label;
      b.className = cls;
      b.addEventListener('click', onclick);
      box.appendChild(b);
      return b;
    };
    // Stop: always there, always one click, never disabled.
    add('btn-stop', 'STOP', 'stop', () => send({ cmd: 'stop' }));
    add('btn-disable', 'Disable', '', () => send({ cmd: 'disable' }));
    add('btn-enable', 'Enable', '', (e) => confirmThen(e.target, 'enable', 'Confirm enable', { cmd: 'enable' }));
    add('btn-run', 'Run benchmark', '', (e) => confirmThen(e.target, 'run', 'Confirm run', { cmd: 'run', trajectory: 'benchmark' }));
    const sel = document.createElement('select');
    sel.id = 'mode-select';
    for (const m of ['pid', 'feedforward', 'decoupled']) {
      const o = document.createElement('option');
      o.value = m;
      o.textContent = m;
      sel.appendChild(o);
    }
    if (W.mode) sel.value = W.mode;
    box.appendChild(sel);
    add('btn-mode', 'Set mode', '', () => send({ cmd: 'mode', mode: sel.value }));
    const tb = $('token-box');
    if (tb) {
      $('token-save').addEventListener('click', () => {
        const v = $('token-input').value.trim();
        $('token-input').value = '';
        setToken(v);
      });
      $('token-forget').addEventListener('click', () => setToken(''));
    }
    renderTokenBox();
    updateControls();
  }
  function confirmThen(button, name, label, body) {
    const now = Date.now();
    if (armed && armed.name === name && now < armed.until) {
      armed = null;
      button.textContent = button.dataset.label;
      send(body);
      return;
    }
    button.dataset.label = button.dataset.label || button.textContent;
    armed = { name, until: now + 3000 };
    button.textContent = label;
    setTimeout(() => { if (armed && armed.name === name && Date.now() >= armed.until) { armed = null; button.textContent = button.dataset.label; } }, 3100);
  }
  async function send(body) {
    const t = token();
    if (!t) {
      setText('cmd-result', 'enter the token first');
      renderTokenBox();
      const input = $('token-input');
      if (input) input.focus();
      return;
    }
    setText('cmd-result', body.cmd + ' ...');
    try {
      const r = await fetch('/api/command', {
        method: 'POST', cache: 'no-store', credentials: 'omit',
        headers: { 'Content-Type': 'application/json', 'Authorization': 'Bearer ' + t },
        body: JSON.stringify(body),
      });
      let reply = null;
      try { reply = await r.json(); } catch (e) { reply = null; }
      if (r.status === 403 && reply && reply.error && reply.error.message === 'wrong token') setToken('');
      let msg = body.cmd + ': ';
      if (reply && reply.ok) msg += 'ok' + (reply.message ? ' (' + reply.message + ')' : '');
      else if (reply && reply.error) msg += (reply.error.code || 'error') + ': ' + (reply.error.message || '');
      else msg += 'HTTP ' + r.status;
      setText('cmd-result', msg);
    } catch (e) {
      setText('cmd-result', body.cmd + ': ' + e);
    }
  }

  // ---- the stream ----
  function onHello(m) {
    W.hellos += 1;
    W.rateHz = m.rate_hz ?? null;
    W.decimation = m.decimation ?? null;
    W.cycleRateHz = m.cycle_rate_hz ?? null;
    W.upstreamConnected = !!m.upstream_connected;
    W.commands = !!m.commands;
    setUpstream(W.upstreamConnected);
    if (m.geometry) build3d(m.geometry);
    const s = m.status;
    if (s && typeof s === 'object') {
      setState(s.state);
      setMode(s.mode);
      if (s.fault && typeof s.fault === 'object') showFault(faultText(s.fault.code, s.fault.message, s.fault.stop), null);
      else if (s.state !== 'faulted') clearFault();
      if (s.motion) setProgress(s.motion); else setProgress(null);
      if (Array.isArray(s.pose)) setPose(s.pose, null, false);
    }
    if (W.commands) buildControls();
    setText('rate', W.rateHz ? (+W.rateHz).toPrecision(4) + ' Hz (every ' + W.decimation + '. of ' +
      W.cycleRateHz + ' Hz)' : '-');
  }
  function setUpstream(ok) {
    W.upstreamConnected = ok;
    const b = $('upstream-banner');
    if (b) b.hidden = ok || !W.connected;
    updateConn();
  }
  function updateConn() {
    const el = $('conn');
    if (!el) return;
    let text = 'live', cls = 'pill ok';
    if (!W.connected) { text = 'no connection to pkm-web'; cls = 'pill bad'; }
    else if (!W.upstreamConnected) { text = 'pkmd not reachable'; cls = 'pill bad'; }
    el.textContent = text;
    el.className = cls;
  }
  function onSample(m) {
    W.samples += 1;
    if (typeof m.cycle === 'number') {
      if (W.firstCycle === null) W.firstCycle = m.cycle;
      W.lastCycle = m.cycle;
    }
    setState(m.state);
    setMode(m.mode);
    setProgress(m.motion);
    if (m.fault) {
      showFault(W.banner.visible && W.banner.text ? W.banner.text : faultText(m.fault), m.cycle);
    } else if (W.banner.visible && m.state !== 'faulted' && typeof m.cycle === 'number' && m.cycle > faultCycle) {
      clearFault();
    }
    const t = typeof m.t === 'number' ? m.t : 0;
    chartPush(charts.error, t, m.error, 1e6);
    chartPush(charts.current, t, m.current, 1);
    chartPush(charts.inertia, t, m.inertia, 1);
    if (Array.isArray(m.pose)) setPose(m.pose, m.cycle, true);
  }
  function onEvent(m) {
    switch (m.event) {
      case 'state':
        setState(m.state);
        if (m.state !== 'faulted' && m.state !== 'stopping') clearFault();
        break;
      case 'fault': showFault(faultText(m.code, m.message, m.stop), m.cycle); break;
      case 'mode': setMode(m.mode); break;
      case 'motion_started': setText('last-event', 'motion ' + (m.name || m.id) + ' started'); break;
      case 'motion_ended':
        setText('last-event', 'motion ' + (m.name || m.id) + ' ' + (m.outcome || 'ended') +
          (typeof m.max_error_um === 'number' ? ', max error ' + m.max_error_um.toFixed(1) + ' um' : ''));
        break;
      default:
        setText('last-event', m.event + (m.message ? ': ' + m.message : '') + (m.file ? ': ' + m.file : ''));
    }
  }
  function dispatch(m) {
    if (!m || typeof m !== 'object') return;
    switch (m.stream) {
      case 'hello': onHello(m); break;
      case 'sample': onSample(m); break;
      case 'event': onEvent(m); break;
      case 'timing': drawTiming(m); break;
      case 'lost':
        if (m.by === 'pkm-web') W.webLost += (m.lines || 0);
        else W.lost += (m.samples || 0);
        break;
      case 'upstream': setUpstream(!!m.connected); break;
      default: break;
    }
  }

  function connect() {
    const es = new EventSource('/api/stream');
    es.onopen = () => { W.connected = true; updateConn(); };
    es.onerror = () => {
      W.connected = false;  // EventSource retries by itself (pkm-web asks for 2 s)
      updateConn();
    };
    es.onmessage = (ev) => {
      let m;
      try { m = JSON.parse(ev.data); } catch (e) { return; }
      try { dispatch(m); } catch (e) { console.error('pkm-web: line not handled', e); }
    };
  }

  function tick() {
    for (const c of Object.values(charts)) chartDraw(c);
    setText('stats', 'samples ' + W.samples + (W.lastCycle !== null ? ', cycle ' + W.lastCycle : '') +
      ', lost by pkmd ' + W.lost + ', lost by pkm-web ' + W.webLost);
  }

  function start() {
    takeFragmentToken();
    updateConn();
    setProgress(null);
    window.addEventListener('resize', resize3d);
    // A timer, not animation frames: the charts' counters advance in a hidden tab too.
    setInterval(tick, 100);
    window.requestAnimationFrame(frame);
    connect();
  }
  if (document.readyState === 'loading') document.addEventListener('DOMContentLoaded', start); else start();
})();
