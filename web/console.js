/* Softankle therapist's console: single-page app, no framework, no build step.
 * Routes: #/patients, #/patient/CODE, #/setup/CODE, #/live.
 * The E-STOP lives in index.html and does not depend on this file. */
(function () {
  'use strict';

  // ------------------------------------------------------------------ basics
  var TOKEN_KEY = 'softankle-token';
  var HEARTBEAT_MS = 250;
  var LIVE_WINDOW_S = 20;
  var RING_CAPACITY = 2048;          // > 20 s at 50 Hz (and up to ~100 Hz)
  var DEFAULT_RANGE = { dorsiflexion_deg: 25, plantarflexion_deg: 30, inversion_deg: 25, eversion_deg: 25 };
  var DIRS = ['dorsiflexion', 'plantarflexion', 'inversion', 'eversion'];
  var DIR_WORDS = {
    dorsiflexion: 'Dorsiflexion (toe up)',
    plantarflexion: 'Plantarflexion (toe down)',
    inversion: 'Inversion (sole inward)',
    eversion: 'Eversion (sole outward)'
  };
  var ENDED = { completed: 1, stopped: 1, aborted: 1, failed: 1 };
  var KIND_WORDS = { session: 'Session', rom: 'Range-of-motion assessment', stiffness: 'Stiffness assessment' };
  var STATUS_WORDS = {
    starting: 'starting', running: 'running', paused: 'paused', completed: 'completed',
    stopped: 'stopped', aborted: 'aborted', failed: 'failed'
  };

  // Token: the inline script at the top of index.html moved ?token= into sessionStorage (and out of the address bar).
  function token() {
    try { return sessionStorage.getItem(TOKEN_KEY) || ''; } catch (e) { return ''; }
  }

  function makeClientId() {
    try { if (window.crypto && typeof crypto.randomUUID === 'function') return crypto.randomUUID(); } catch (e) {}
    var b = new Uint8Array(16);
    if (window.crypto && crypto.getRandomValues) crypto.getRandomValues(b);
    else for (var i = 0; i < 16; i++) b[i] = Math.floor(Math.random() * 256);
    b[6] = (b[6] & 0x0f) | 0x40; b[8] = (b[8] & 0x3f) | 0x80;
    var h = Array.prototype.map.call(b, function (x) { return (x + 256).toString(16).slice(1); }).join('');
    return h.slice(0, 8) + '-' + h.slice(8, 12) + '-' + h.slice(12, 16) + '-' + h.slice(16, 20) + '-' + h.slice(20);
  }
  var clientId = makeClientId();

  var $ = function (sel, root) { return (root || document).querySelector(sel); };

  /** Builds an element. attrs: class, text, html-free; on* functions become listeners; other keys become attributes. */
  function h(tag, attrs) {
    var el = tag === 'svg' || SVG_TAGS[tag] ? document.createElementNS('http://www.w3.org/2000/svg', tag) : document.createElement(tag);
    if (attrs) {
      for (var k in attrs) {
        if (!Object.prototype.hasOwnProperty.call(attrs, k)) continue;
        var v = attrs[k];
        if (v === null || v === undefined || v === false) continue;
        if (k === 'text') el.textContent = v;
        else if (k === 'class') el.setAttribute('class', v);
        else if (k.slice(0, 2) === 'on' && typeof v === 'function') el.addEventListener(k.slice(2), v);
        else if (k === 'value' && 'value' in el && !SVG_TAGS[tag]) el.value = v;
        else el.setAttribute(k, v === true ? '' : String(v));
      }
    }
    for (var i = 2; i < arguments.length; i++) append(el, arguments[i]);
    return el;
  }
  var SVG_TAGS = { svg: 1, g: 1, path: 1, circle: 1, line: 1, text: 1, rect: 1, polygon: 1, polyline: 1, ellipse: 1, title: 1 };
  function append(el, c) {
    if (c === null || c === undefined || c === false) return;
    if (Array.isArray(c)) { c.forEach(function (x) { append(el, x); }); return; }
    el.appendChild(typeof c === 'object' ? c : document.createTextNode(String(c)));
  }
  function clear(el) { while (el.firstChild) el.removeChild(el.firstChild); }

  function num(v, digits) {
    if (v === null || v === undefined || v === '' || isNaN(Number(v))) return '—';
    var n = Number(v);
    return digits === undefined ? String(n) : n.toFixed(digits);
  }
  function deg(v) { return v === null || v === undefined || v === '' ? '—' : num(v, Number(v) % 1 ? 1 : 0) + '°'; }
  function clamp(v, lo, hi) { return Math.min(hi, Math.max(lo, v)); }
  function fmtDate(s) {
    if (!s) return '—';
    var d = new Date(String(s).replace(' ', 'T'));
    if (isNaN(d.getTime())) return String(s);
    return d.toLocaleDateString(undefined, { year: 'numeric', month: 'short', day: 'numeric' }) + ' ' +
      d.toLocaleTimeString(undefined, { hour: '2-digit', minute: '2-digit' });
  }
  function fmtClock(seconds) {
    if (seconds === null || seconds === undefined || isNaN(Number(seconds))) return '—';
    var s = Math.max(0, Math.round(Number(seconds)));
    var m = Math.floor(s / 60);
    return m + ':' + String(s % 60).padStart(2, '0');
  }
  function words(s) { return String(s || '').replace(/[-_]/g, ' '); }

  // ------------------------------------------------------------------ messages
  var messageTimer = 0;
  /** Shows the last message. kind: 'info' | 'ok' | 'error'. Errors stay until replaced. */
  function say(text, kind) {
    var el = $('#message');
    if (!el) return;
    el.textContent = text;
    el.className = 'message ' + (kind || 'info');
    el.setAttribute('role', kind === 'error' ? 'alert' : 'status');
    el.setAttribute('data-kind', kind || 'info');
    clearTimeout(messageTimer);
    if (kind !== 'error') messageTimer = setTimeout(function () { if (el.textContent === text) { el.textContent = ''; el.className = 'message'; } }, 12000);
  }
  function sayError(err, what) {
    var text = (err && err.message) ? err.message : String(err);
    say(what ? what + ': ' + text : text, 'error');
  }

  // ------------------------------------------------------------------ API
  function ApiError(message, status, data) {
    this.name = 'ApiError';
    this.message = message;
    this.status = status;
    this.data = data || {};
    this.problems = (data && Array.isArray(data.problems)) ? data.problems : [];
  }
  ApiError.prototype = Object.create(Error.prototype);

  function api(method, path, body) {
    var headers = { 'Accept': 'application/json' };
    var t = token();
    if (t) headers['X-Softankle-Token'] = t;
    var opts = { method: method, headers: headers, cache: 'no-store' };
    if (body !== undefined) {
      headers['Content-Type'] = 'application/json';
      opts.body = JSON.stringify(body);
    }
    return fetch(path, opts).then(function (r) {
      return r.text().then(function (txt) {
        var data = null;
        if (txt) { try { data = JSON.parse(txt); } catch (e) { data = null; } }
        if (r.ok) return data || {};
        var msg = (data && data.error) ? String(data.error) : null;
        if (!msg) {
          if (r.status === 401) msg = 'The console needs its access link again (open it with the link that contains the access key).';
          else if (r.status === 404) msg = 'Not found.';
          else msg = 'The server answered with error ' + r.status + '.';
        }
        throw new ApiError(msg, r.status, data);
      });
    }, function () {
      throw new ApiError('Could not reach the robot\'s server. Check that it is running and connected.', 0, null);
    });
  }

  // ------------------------------------------------------------------ heartbeat
  var heartbeatBusy = false, heartbeatFailing = false;
  function heartbeat() {
    if (heartbeatBusy) return;
    heartbeatBusy = true;
    api('POST', '/api/heartbeat', { client: clientId }).then(function () {
      if (heartbeatFailing) { heartbeatFailing = false; say('The robot\'s server answers again.', 'ok'); }
    }, function (err) {
      if (!heartbeatFailing) { heartbeatFailing = true; sayError(err, 'The robot\'s server does not answer this page'); }
    }).then(function () { heartbeatBusy = false; });
  }
  setInterval(heartbeat, HEARTBEAT_MS);
  heartbeat();

  // ------------------------------------------------------------------ status
  var status = null;           // last /api/status
  var statusListeners = [];
  function robotRange() {
    var r = status && status.robot && status.robot.range;
    var out = {};
    DIRS.forEach(function (d) {
      var v = r && Number(r[d + '_deg']);
      out[d] = (v > 0) ? v : DEFAULT_RANGE[d + '_deg'];
    });
    return out;
  }
  function robotPeak(name, fallback) {
    var v = status && status.robot && Number(status.robot[name]);
    return v > 0 ? v : fallback;
  }

  var ROBOT_FALLBACK = { ready: 'ready', moving: 'moving', paused: 'paused', stopping: 'stopping', stopped: 'stopped', fault: 'fault — needs attention' };
  function applyStatus(s) {
    if (!s || typeof s !== 'object') return;
    status = s;
    var robot = $('#robot-state'), safety = $('#safety-state');
    var rtext = s.robot_text || ROBOT_FALLBACK[s.robot_state] || words(s.robot_state) || 'unknown';
    rtext = String(rtext).replace(/^robot:\s*/i, '');
    if (s.session && s.session.id !== undefined && !/session|assess/i.test(rtext) && (s.robot_state === 'moving' || s.robot_state === 'paused')) {
      rtext += ' (' + (s.session.kind && s.session.kind !== 'session' ? KIND_WORDS[s.session.kind].toLowerCase() : 'session') + ' ' + s.session.id + ')';
    }
    robot.textContent = 'Robot: ' + rtext;
    robot.setAttribute('data-state', s.robot_state || 'unknown');
    var sup = s.supervisor || {};
    var stext = sup.text;
    if (!stext) {
      var rule = sup.rule ? ' (' + sup.rule + ')' : '';
      stext = ({ ok: 'all clear', limiting: 'limiting the command' + rule, stopping: 'stopping the robot' + rule,
                 fault: 'fault' + rule, estop: 'STOPPED — emergency stop' })[sup.state] || words(sup.state) || 'unknown';
    }
    safety.textContent = 'Safety: ' + String(stext).replace(/^safety:\s*/i, '');
    safety.setAttribute('data-state', sup.state || 'unknown');
    statusListeners.forEach(function (fn) { try { fn(s); } catch (e) { console.error(e); } });
  }
  api('GET', '/api/status').then(applyStatus, function (err) { sayError(err, 'Could not read the robot\'s state'); });

  // ------------------------------------------------------------------ live data: fixed-size ring buffers
  function Ring(cap) {
    this.cap = cap; this.n = 0; this.head = 0;   // head = next write index
    this.t = new Float64Array(cap);
    this.cols = [];
    for (var i = 0; i < 4; i++) this.cols.push(new Float64Array(cap));
    this.out = [new Float64Array(cap)].concat(this.cols.map(function () { return new Float64Array(cap); }));
  }
  Ring.prototype.clear = function () { this.n = 0; this.head = 0; };
  Ring.prototype.push = function (t, a, b, c, d) {
    var i = this.head;
    this.t[i] = t; this.cols[0][i] = a; this.cols[1][i] = b; this.cols[2][i] = c; this.cols[3][i] = d;
    this.head = (i + 1) % this.cap;
    if (this.n < this.cap) this.n++;
  };
  Ring.prototype.last = function () { return this.n ? this.t[(this.head - 1 + this.cap) % this.cap] : NaN; };
  /** Copies the samples of the last `window` seconds, oldest first, into the preallocated output arrays. */
  Ring.prototype.ordered = function (windowS) {
    var n = this.n, cap = this.cap, start = (this.head - n + cap) % cap;
    var tEnd = this.last(), k = 0;
    for (var j = 0; j < n; j++) {
      var i = (start + j) % cap;
      if (this.t[i] < tEnd - windowS - 0.5) continue;
      this.out[0][k] = this.t[i];
      for (var c = 0; c < 4; c++) this.out[c + 1][k] = this.cols[c][i];
      k++;
    }
    return k;
  };
  var ring = new Ring(RING_CAPACITY);
  var latestSample = null;
  var sampleCount = 0;
  var drawPending = false;
  var liveView = null;           // set while the live page is shown

  function onSample(s) {
    if (!s || typeof s.t_s !== 'number') return;
    var last = ring.last();
    if (ring.n && s.t_s < last - 0.5) ring.clear();     // a new job started its clock again
    var d = s.desired || {}, a = s.actual || {};
    ring.push(s.t_s, val(d.plantarflexion_deg), val(a.plantarflexion_deg), val(d.inversion_deg), val(a.inversion_deg));
    latestSample = s;
    sampleCount++;
    if (!drawPending && liveView) { drawPending = true; requestAnimationFrame(drawFrame); }
  }
  function val(v) { return typeof v === 'number' && isFinite(v) ? v : NaN; }

  var frames = 0, lastReadoutAt = 0;
  // From the robot's sample to the screen [ms]: the sample's age when the server sent it (loop clock) plus its time
  // from the server to this frame (wall clock, same machine). The newest 512 frames, in a fixed array.
  var LATENCY_CAP = 512, latencies = new Float64Array(LATENCY_CAP), latencyN = 0, latencySample = null;
  // At most about 30 frames a second (every second frame of a 60-Hz screen): smooth enough to read, >= the 20 Hz asked
  // for, and half the drawing of every frame, which a browser on the robot's own 2-core computer takes from the loop's
  // caches (docs/performance.md, "The console").
  var MIN_FRAME_MS = 30, lastDrawAt = 0;
  function drawFrame(now) {
    drawPending = false;
    if (!liveView) return;
    if (now - lastDrawAt < MIN_FRAME_MS) { drawPending = true; requestAnimationFrame(drawFrame); return; }
    lastDrawAt = now;
    frames++;
    liveView.draw(now);
    var s = latestSample;
    if (s && s !== latencySample && typeof s.age_ms === 'number' && typeof s.wall_ms === 'number') {
      latencySample = s;  // each sample once: a frame drawn without a new one measures nothing
      latencies[latencyN % LATENCY_CAP] = s.age_ms + (Date.now() - s.wall_ms);
      latencyN++;
    }
  }
  function latencyStats() {
    var n = Math.min(latencyN, LATENCY_CAP);
    var v = Array.prototype.slice.call(latencies, 0, n).sort(function (a, b) { return a - b; });
    var q = function (p) { return n ? v[Math.min(n - 1, Math.floor(p * n))] : null; };
    return { n: n, p50: q(0.5), p95: q(0.95), max: n ? v[n - 1] : null };
  }
  window.__softankleLive = { frames: function () { return frames; }, samples: function () { return sampleCount; },
                             latency: latencyStats };

  // ------------------------------------------------------------------ event stream
  var stream = null, streamWatchdog = 0, lastStreamEvent = 0, streamRetry = 0, streamLost = false;
  function setStreamLost(lost) {
    streamLost = lost;
    var b = $('#stream-banner');
    if (b) b.hidden = !lost;
  }
  function openStream() {
    if (stream) { try { stream.close(); } catch (e) {} stream = null; }
    var t = token();
    var url = '/api/stream' + (t ? '?token=' + encodeURIComponent(t) : '');
    var es;
    try { es = new EventSource(url); } catch (e) { setStreamLost(true); scheduleReopen(); return; }
    stream = es;
    lastStreamEvent = performance.now();
    es.addEventListener('status', function (e) {
      lastStreamEvent = performance.now();
      if (streamLost) setStreamLost(false);
      var s; try { s = JSON.parse(e.data); } catch (x) { return; }
      applyStatus(s);
    });
    es.addEventListener('sample', function (e) {
      lastStreamEvent = performance.now();
      if (streamLost) setStreamLost(false);
      var s; try { s = JSON.parse(e.data); } catch (x) { return; }
      onSample(s);
    });
    es.onerror = function () {
      setStreamLost(true);
      if (es.readyState === 2) { if (stream === es) stream = null; scheduleReopen(); }   // CLOSED: the browser gave up
    };
  }
  function scheduleReopen() {
    clearTimeout(streamRetry);
    streamRetry = setTimeout(openStream, 2000);
  }
  // Status comes 5 times a second; 3 s of silence means the connection is gone even if the browser has not noticed.
  streamWatchdog = setInterval(function () {
    if (performance.now() - lastStreamEvent > 3000) {
      setStreamLost(true);
      lastStreamEvent = performance.now();
      openStream();
    }
  }, 1000);
  openStream();

  // ------------------------------------------------------------------ router
  var renderSeq = 0;
  var cleanup = [];
  function onLeave(fn) { cleanup.push(fn); }
  function route() {
    var hash = location.hash || '#/patients';
    var m;
    cleanup.splice(0).forEach(function (fn) { try { fn(); } catch (e) { console.error(e); } });
    liveView = null;
    var view = $('#view');
    clear(view);
    window.scrollTo(0, 0);
    var seq = ++renderSeq;
    var current = function () { return seq === renderSeq; };
    var navKey = 'patients';
    if ((m = /^#\/patient\/([^/?#]+)/.exec(hash))) renderPatient(view, decodeURIComponent(m[1]), current);
    else if ((m = /^#\/setup\/([^/?#]+)/.exec(hash))) renderSetup(view, decodeURIComponent(m[1]), current);
    else if (/^#\/live/.test(hash)) { navKey = 'live'; renderLive(view, current); }
    else renderPatients(view, current);
    document.querySelectorAll('[data-nav]').forEach(function (a) {
      a.classList.toggle('active', a.getAttribute('data-nav') === navKey);
    });
  }
  function go(hash) {
    if (location.hash === hash) route(); else location.hash = hash;
  }
  window.addEventListener('hashchange', route);

  // ------------------------------------------------------------------ patient fields
  var PATIENT_FIELDS = [
    { group: 'Patient', fields: [
      { name: 'code', label: 'Patient code', type: 'text', hint: '1 to 32 letters, digits, - or _', required: true },
      { name: 'side', label: 'Ankle treated', type: 'select', options: [['right', 'Right'], ['left', 'Left']], required: true }
    ] },
    { group: 'Body', fields: [
      { name: 'mass_kg', label: 'Body mass (kg)', min: 20, max: 250, step: 0.1, hint: '20 to 250 kg', required: true },
      { name: 'height_m', label: 'Height (m)', min: 1, max: 2.3, step: 0.01, hint: '1 to 2.3 m', required: true },
      { name: 'foot_length_m', label: 'Foot length (m)', min: 0, max: 0.35, step: 0.005, hint: 'empty or 0 = estimated from the height, else 0.15 to 0.35 m' }
    ] },
    { group: 'Measured range of motion (degrees)', fields: DIRS.map(function (d) {
      return { name: 'rom_' + d + '_deg', label: DIR_WORDS[d], min: 0, max: 90, step: 0.5,
               hint: '0 to 90°; empty: a typical adult\'s until the range-of-motion assessment measures it' };
    }) },
    { group: 'Therapist\'s limits (degrees) — the robot never moves past these', fields: DIRS.map(function (d) {
      return { name: 'limit_' + d + '_deg', label: DIR_WORDS[d], min: 0, max: 90, step: 0.5, limitOf: d,
               hint: 'leave empty for 80 % of the range of motion' };
    }) },
    { group: 'Robot limits for this patient', fields: [
      { name: 'peak_speed_deg_s', label: 'Peak speed (deg/s)', min: 1, max: 60, step: 0.5, hint: '1 to 60 deg/s', required: true, robot: 'peak_speed_deg_s' },
      { name: 'peak_assistance_nm', label: 'Peak assistance torque (N m)', min: 0, max: 30, step: 0.5, hint: '0 to 30 N m', required: true, robot: 'peak_assistance_nm' },
      { name: 'peak_interaction_nm', label: 'Peak interaction torque (N m)', min: 5, max: 40, step: 0.5, hint: '5 to 40 N m', required: true, robot: 'peak_interaction_nm' }
    ] },
    { group: 'Notes', fields: [{ name: 'notes', label: 'Notes', type: 'textarea' }] }
  ];
  var FIELD_LIST = [];
  PATIENT_FIELDS.forEach(function (g) { g.fields.forEach(function (f) { FIELD_LIST.push(f); }); });
  var FIELD_BY_NAME = {};
  FIELD_LIST.forEach(function (f) { FIELD_BY_NAME[f.name] = f; });
  var FIELD_LABELS = {
    range_fraction: 'Range', peak_speed_deg_s: 'Peak speed', repetitions: 'Repetitions',
    assistance_level: 'Initial assistance', protocol: 'Protocol'
  };
  FIELD_LIST.forEach(function (f) { FIELD_LABELS[f.name] = f.label; });

  /** Shows server problems beside their fields (#err-<field>); returns problems without a field element. */
  function showProblems(root, problems) {
    var rest = [];
    (problems || []).forEach(function (p) {
      var el = p && p.field ? root.querySelector('#err-' + cssEscape(p.field)) : null;
      var text = (p && p.message) || ((p && p.field ? (FIELD_LABELS[p.field] || p.field) + ': ' : '') +
        (p && p.expected ? 'expected ' + p.expected : 'not accepted') + (p && p.value !== undefined ? ' (got ' + p.value + ')' : ''));
      if (el) {
        el.textContent = el.textContent ? el.textContent + ' ' + text : text;
        var f = el.closest('.field, .setup-field');
        if (f) f.classList.add('has-error');
      } else rest.push(text);
    });
    return rest;
  }
  function clearProblems(root) {
    root.querySelectorAll('.field-error').forEach(function (e) { e.textContent = ''; });
    root.querySelectorAll('.has-error').forEach(function (e) { e.classList.remove('has-error'); });
  }
  function cssEscape(s) { return window.CSS && CSS.escape ? CSS.escape(s) : String(s).replace(/[^a-zA-Z0-9_-]/g, '\\$&'); }

  function buildPatientForm(patient, onSaved, onCancel) {
    var editing = !!patient;
    var form = h('form', { id: 'patient-form', class: 'panel', novalidate: true, autocomplete: 'off' });
    form.appendChild(h('h2', { text: editing ? 'Edit patient ' + patient.code : 'Add a patient' }));
    var range = robotRange();
    PATIENT_FIELDS.forEach(function (g) {
      var fs = h('fieldset', null, h('legend', { text: g.group }));
      var grid = h('div', { class: g.fields[0].type === 'textarea' ? '' : 'fields' });
      g.fields.forEach(function (f) {
        var input;
        var id = 'f-' + f.name;
        if (f.type === 'select') {
          input = h('select', { id: id, name: f.name },
            f.options.map(function (o) { return h('option', { value: o[0], text: o[1] }); }));
        } else if (f.type === 'textarea') {
          input = h('textarea', { id: id, name: f.name, rows: 3, maxlength: 2000 });
        } else if (f.type === 'text') {
          input = h('input', { id: id, name: f.name, type: 'text', maxlength: 32, pattern: '[A-Za-z0-9_-]{1,32}', spellcheck: 'false' });
        } else {
          var max = f.max;
          if (f.robot) max = Math.min(max, robotPeak(f.robot, max));
          if (f.limitOf) max = Math.min(max, range[f.limitOf]);
          input = h('input', { id: id, name: f.name, type: 'number', min: f.min, max: max, step: f.step, inputmode: 'decimal' });
          if (f.robot) f.hintNow = f.min + ' to ' + max + ' ' + (f.name === 'peak_speed_deg_s' ? 'deg/s' : 'N m');
        }
        if (f.required) input.setAttribute('aria-required', 'true');
        var hint = f.hintNow || f.hint;
        if (f.limitOf) hint = '0 to the range of motion and at most ' + range[f.limitOf] + '° (the robot). Empty: 80 % of the range of motion';
        var errEl = h('div', { id: 'err-' + f.name, class: 'field-error', 'aria-live': 'polite' });
        grid.appendChild(h('div', { class: 'field' + (f.type === 'textarea' ? ' wide' : '') },
          h('label', { for: id, text: f.label }), input,
          hint ? h('div', { class: 'hint', text: hint }) : null, errEl));
      });
      fs.appendChild(grid);
      form.appendChild(fs);
    });
    var save = h('button', { id: 'patient-save', type: 'submit', class: 'big', text: editing ? 'Save changes' : 'Add patient' });
    var cancel = h('button', { type: 'button', class: 'secondary big', text: 'Cancel', onclick: function () { onCancel && onCancel(); } });
    var general = h('div', { class: 'field-error', id: 'err-form' });
    form.appendChild(h('div', { class: 'form-actions' }, save, cancel, general));

    function input(name) { return form.querySelector('[name="' + name + '"]'); }
    // Limits cannot go past the measured range of motion.
    function syncLimitMax() {
      DIRS.forEach(function (d) {
        var rom = parseFloat(input('rom_' + d + '_deg').value);
        var lim = input('limit_' + d + '_deg');
        var max = Math.min(range[d], isFinite(rom) ? rom : 90);
        lim.max = String(max);
      });
    }
    DIRS.forEach(function (d) { input('rom_' + d + '_deg').addEventListener('input', syncLimitMax); });

    if (editing) {
      FIELD_LIST.forEach(function (f) {
        var el = input(f.name);
        var v = patient[f.name];
        el.value = v === null || v === undefined ? '' : String(v);
      });
      input('code').readOnly = true;
      input('code').setAttribute('aria-readonly', 'true');
    } else {
      input('side').value = 'right';
      input('foot_length_m').value = '0';
      input('peak_speed_deg_s').value = String(Math.min(30, robotPeak('peak_speed_deg_s', 60)));
      input('peak_assistance_nm').value = String(Math.min(10, robotPeak('peak_assistance_nm', 30)));
      input('peak_interaction_nm').value = String(Math.min(25, robotPeak('peak_interaction_nm', 40)));
    }
    syncLimitMax();

    var busy = false;
    form.addEventListener('submit', function (e) {
      e.preventDefault();
      if (busy) return;
      clearProblems(form);
      var body = {}, local = [];
      FIELD_LIST.forEach(function (f) {
        var raw = input(f.name).value;
        if (f.type === 'text' || f.type === 'select' || f.type === 'textarea') {
          raw = f.type === 'textarea' ? raw : raw.trim();
          if (f.required && !raw) local.push({ field: f.name, message: 'Please fill in ' + f.label.toLowerCase() + '.' });
          else if (f.name === 'code' && !/^[A-Za-z0-9_-]{1,32}$/.test(raw)) local.push({ field: f.name, message: 'Use 1 to 32 letters, digits, - or _ (no spaces).' });
          body[f.name] = raw;
          return;
        }
        raw = raw.trim().replace(',', '.');
        if (raw === '') {
          if (f.required) local.push({ field: f.name, message: 'Please fill in ' + f.label.toLowerCase() + '.' });
          return;                          // empty limits: the server uses 80 % of the range of motion
        }
        var n = Number(raw);
        if (!isFinite(n)) { local.push({ field: f.name, message: 'Please enter a number.' }); return; }
        body[f.name] = n;
      });
      if (editing) body.code = patient.code;
      if (local.length) {
        var rest = showProblems(form, local);
        say('Please correct the highlighted fields.', 'error');
        if (rest.length) general.textContent = rest.join(' ');
        var first = form.querySelector('.has-error input, .has-error select');
        if (first) first.focus();
        return;
      }
      busy = true; save.disabled = true;
      var req = editing ? api('PUT', '/api/patients/' + encodeURIComponent(patient.code), body) : api('POST', '/api/patients', body);
      req.then(function (saved) {
        var p = (saved && saved.patient) || saved || body;
        say((editing ? 'Saved the changes for ' : 'Added patient ') + (p.code || body.code) + '.', 'ok');
        onSaved && onSaved(p);
      }, function (err) {
        var rest = showProblems(form, err.problems);
        if (err.status === 409 && !err.problems.length) {
          var ce = form.querySelector('#err-code');
          if (ce) { ce.textContent = err.message; ce.closest('.field').classList.add('has-error'); }
        } else if (rest.length) general.textContent = rest.join(' ');
        sayError(err, editing ? 'The changes were not saved' : 'The patient was not added');
        var first = form.querySelector('.has-error input, .has-error select');
        if (first) first.focus();
      }).then(function () { busy = false; save.disabled = false; });
    });
    return form;
  }

  // ------------------------------------------------------------------ patients page
  function romSummary(p) {
    return 'up ' + deg(p.rom_dorsiflexion_deg) + ' · down ' + deg(p.rom_plantarflexion_deg) +
      ' · in ' + deg(p.rom_inversion_deg) + ' · out ' + deg(p.rom_eversion_deg);
  }
  function renderPatients(view, current) {
    document.title = 'Patients — Softankle';
    var search = h('input', { id: 'patient-search', type: 'search', class: 'search', placeholder: 'Search by patient code or notes',
      'aria-label': 'Search patients', autocomplete: 'off' });
    var tbody = h('tbody', null, h('tr', null, h('td', { class: 'empty', colspan: 4, text: 'Loading patients…' })));
    var table = h('table', { id: 'patients-table', class: 'data' },
      h('thead', null, h('tr', null, h('th', { text: 'Code' }), h('th', { text: 'Side' }),
        h('th', { text: 'Range of motion (up / down / in / out)' }), h('th', { text: 'Last updated' }))), tbody);
    var formSlot = h('div');
    var addBtn = h('button', { id: 'add-patient', type: 'button', class: 'big', text: '+ Add patient', onclick: function () {
      clear(formSlot);
      formSlot.appendChild(buildPatientForm(null, function (p) { go('#/patient/' + encodeURIComponent(p.code)); },
        function () { clear(formSlot); addBtn.hidden = false; }));
      addBtn.hidden = true;
      var first = formSlot.querySelector('#f-code');
      if (first) first.focus();
    } });
    view.appendChild(h('div', { class: 'page-head' }, h('h1', { text: 'Patients' }), addBtn));
    view.appendChild(formSlot);
    view.appendChild(h('div', { class: 'panel' },
      h('div', { class: 'row', style: 'margin-bottom:12px' }, h('label', { for: 'patient-search', class: 'muted', text: 'Find a patient' }), search),
      h('div', { class: 'table-wrap' }, table)));

    var seq = 0;
    function load() {
      var my = ++seq;
      var q = search.value.trim();
      api('GET', '/api/patients?search=' + encodeURIComponent(q)).then(function (data) {
        if (!current() || my !== seq) return;
        var list = (data && data.patients) || [];
        clear(tbody);
        if (!list.length) {
          tbody.appendChild(h('tr', null, h('td', { class: 'empty', colspan: 4,
            text: q ? 'No patient matches "' + q + '".' : 'No patients yet. Press "Add patient" to add the first one.' })));
          return;
        }
        list.forEach(function (p) {
          var href = '#/patient/' + encodeURIComponent(p.code);
          tbody.appendChild(h('tr', { class: 'clickable', tabindex: 0, 'data-code': p.code,
            onclick: function (e) { if (e.target.tagName !== 'A') go(href); },
            onkeydown: function (e) { if (e.key === 'Enter') go(href); } },
            h('td', null, h('a', { href: href, text: p.code })),
            h('td', { text: p.side === 'left' ? 'Left' : p.side === 'right' ? 'Right' : (p.side || '—') }),
            h('td', { text: romSummary(p) }),
            h('td', { text: fmtDate(p.updated_at || p.created_at) })));
        });
      }, function (err) {
        if (!current() || my !== seq) return;
        clear(tbody);
        tbody.appendChild(h('tr', null, h('td', { class: 'empty', colspan: 4, text: 'Could not load the patients: ' + err.message })));
        sayError(err, 'Could not load the patients');
      });
    }
    var timer = 0;
    search.addEventListener('input', function () { clearTimeout(timer); timer = setTimeout(load, 250); });
    search.addEventListener('keydown', function (e) { if (e.key === 'Enter') { clearTimeout(timer); load(); } });
    onLeave(function () { clearTimeout(timer); });
    load();
  }

  // ------------------------------------------------------------------ patient page
  function renderPatient(view, code, current) {
    document.title = code + ' — Softankle';
    view.appendChild(h('a', { class: 'back', href: '#/patients', text: '← All patients' }));
    var body = h('div', null, h('p', { class: 'loading', text: 'Loading patient ' + code + '…' }));
    view.appendChild(body);
    api('GET', '/api/patients/' + encodeURIComponent(code)).then(function (data) {
      if (!current()) return;
      clear(body);
      drawPatient(body, data, current);
    }, function (err) {
      if (!current()) return;
      clear(body);
      body.appendChild(h('div', { class: 'panel' }, h('h1', { text: 'Patient ' + code }),
        h('p', { text: err.status === 404 ? 'There is no patient with the code ' + code + '.' : 'Could not load this patient: ' + err.message })));
      sayError(err, 'Could not load patient ' + code);
    });
  }

  function drawPatient(root, data, current) {
    var p = data.patient || {};
    var code = p.code;
    var enc = encodeURIComponent(code);
    var assessRom = h('button', { id: 'assess-rom', type: 'button', class: 'big', text: 'Assess range of motion' });
    var assessStiff = h('button', { id: 'assess-stiffness', type: 'button', class: 'big secondary', text: 'Assess stiffness' });
    var newSession = h('button', { id: 'new-session', type: 'button', class: 'big', text: 'New session',
      onclick: function () { go('#/setup/' + enc); } });
    var editBtn = h('button', { id: 'edit-patient', type: 'button', class: 'secondary big', text: 'Edit' });
    function startAssess(kind, btn) {
      btn.disabled = true;
      api('POST', '/api/assess/start', { client: clientId, patient: code, kind: kind }).then(function (r) {
        if (r && r.session) watchSession(r.session);
        say((kind === 'rom' ? 'Range-of-motion' : 'Stiffness') + ' assessment started.', 'ok');
        go('#/live');
      }, function (err) {
        btn.disabled = false;
        sayError(err, 'The assessment did not start');
      });
    }
    assessRom.addEventListener('click', function () { startAssess('rom', assessRom); });
    assessStiff.addEventListener('click', function () { startAssess('stiffness', assessStiff); });

    root.appendChild(h('div', { class: 'page-head' },
      h('h1', { text: 'Patient ' + code + ' · ' + (p.side === 'left' ? 'left' : 'right') + ' ankle' }),
      h('div', { class: 'row' }, newSession, assessRom, assessStiff, editBtn)));

    var formSlot = h('div');
    root.appendChild(formSlot);
    editBtn.addEventListener('click', function () {
      clear(formSlot);
      formSlot.appendChild(buildPatientForm(p, function () { route(); }, function () { clear(formSlot); }));
      formSlot.scrollIntoView({ behavior: 'smooth', block: 'start' });
      var first = formSlot.querySelector('#f-side');
      if (first) first.focus();
    });

    // Values
    var dl = h('dl', { class: 'values' });
    function dv(label, value) { dl.appendChild(h('div', null, h('dt', { text: label }), h('dd', { text: value }))); }
    dv('Ankle treated', p.side === 'left' ? 'Left' : 'Right');
    dv('Body mass', num(p.mass_kg) + ' kg');
    dv('Height', num(p.height_m) + ' m');
    dv('Foot length', Number(p.foot_length_m) > 0 ? num(p.foot_length_m) + ' m' : 'estimated from height');
    DIRS.forEach(function (d) {
      dv(DIR_WORDS[d], 'range ' + deg(p['rom_' + d + '_deg']) + ' · limit ' + deg(p['limit_' + d + '_deg']));
    });
    dv('Peak speed', num(p.peak_speed_deg_s) + ' deg/s');
    dv('Peak assistance torque', num(p.peak_assistance_nm) + ' N m');
    dv('Peak interaction torque', num(p.peak_interaction_nm) + ' N m');
    dv('Added', fmtDate(p.created_at));
    dv('Last updated', fmtDate(p.updated_at));
    var valuesPanel = h('div', { class: 'panel' }, h('h2', { text: 'Values' }), dl,
      p.notes ? h('div', { style: 'margin-top:12px' }, h('h3', { text: 'Notes' }), h('div', { class: 'notes', text: p.notes })) : null);

    var footPanel = h('div', { class: 'panel' }, h('h2', { text: 'Range of the foot' }), footRangeSvg(p),
      h('div', { class: 'foot-legend' },
        h('span', null, h('span', { class: 'swatch', style: 'background:#bfe0ea' }), 'measured range of motion'),
        h('span', null, h('span', { class: 'swatch', style: 'background:#1f6f8b' }), 'therapist\'s limits (the robot stays inside)')));
    root.appendChild(valuesPanel);
    root.appendChild(footPanel);

    // Sessions
    var sessions = data.sessions || [];
    var sBody = h('tbody');
    if (!sessions.length) sBody.appendChild(h('tr', null, h('td', { class: 'empty', colspan: 5, text: 'No sessions yet.' })));
    sessions.forEach(function (s) {
      var detail = s.detail || '';
      if (s.rule) detail = (detail ? detail + ' ' : '') + '(safety rule: ' + s.rule + ')';
      var m = metricsText(s.metrics);
      sBody.appendChild(h('tr', null, h('td', { text: s.id }), h('td', { text: fmtDate(s.started_at) }),
        h('td', { text: s.protocol || '—' }), h('td', null, h('span', { class: 'status-tag ' + (s.status || ''), text: s.status || '—' })),
        h('td', null, detail || '—', m ? h('div', { class: 'muted small', text: m }) : null)));
    });
    root.appendChild(h('div', { class: 'panel' }, h('h2', { text: 'Sessions' }),
      h('div', { class: 'table-wrap' }, h('table', { id: 'sessions-table', class: 'data' },
        h('thead', null, h('tr', null, ['Session', 'Date', 'Protocol', 'Status', 'Detail'].map(function (t) { return h('th', { text: t }); }))), sBody))));

    // Assessments
    var assessments = data.assessments || [];
    var aBody = h('tbody');
    if (!assessments.length) aBody.appendChild(h('tr', null, h('td', { class: 'empty', colspan: 4, text: 'No assessments yet.' })));
    assessments.forEach(function (a) {
      aBody.appendChild(h('tr', null, h('td', { text: a.id }), h('td', { text: fmtDate(a.at) }),
        h('td', { text: a.kind === 'rom' ? 'Range of motion' : a.kind === 'stiffness' ? 'Stiffness' : (a.kind || '—') }),
        h('td', { text: metricsText(a.result) || '—' })));
    });
    root.appendChild(h('div', { class: 'panel' }, h('h2', { text: 'Assessments' }),
      h('div', { class: 'table-wrap' }, h('table', { id: 'assessments-table', class: 'data' },
        h('thead', null, h('tr', null, ['No.', 'Date', 'Kind', 'Result'].map(function (t) { return h('th', { text: t }); }))), aBody))));

    // Progress
    var progressPanel = h('div', { class: 'panel', id: 'progress' }, h('h2', { text: 'Progress' }),
      h('p', { class: 'loading', text: 'Loading progress…' }));
    root.appendChild(progressPanel);
    api('GET', '/api/patients/' + enc + '/progress').then(function (prog) {
      if (!current()) return;
      drawProgress(progressPanel, prog || {});
    }, function (err) {
      if (!current()) return;
      clear(progressPanel);
      progressPanel.appendChild(h('h2', { text: 'Progress' }));
      progressPanel.appendChild(h('p', { text: 'Could not load the progress: ' + err.message }));
      sayError(err, 'Could not load the progress');
    });
  }

  function metricsText(m) {
    if (!m || typeof m !== 'object') return '';
    var parts = [];
    Object.keys(m).forEach(function (k) {
      var v = m[k];
      if (v === null || v === undefined) return;
      if (Array.isArray(v)) v = v.map(function (x) { return typeof x === 'number' ? fmtNum(x) : String(x); }).join(' / ');
      else if (typeof v === 'number') v = fmtNum(v);
      else if (typeof v === 'object') return;
      parts.push(words(k).replace(/ deg s$/, ' (deg/s)').replace(/ deg$/, ' (°)').replace(/ nm$/, ' (N m)').replace(/ nm per rad$/, ' (N m/rad)') + ': ' + v);
    });
    return parts.join(' · ');
  }
  function fmtNum(x) { return Number.isInteger(x) ? String(x) : Math.abs(x) >= 100 ? x.toFixed(0) : Math.abs(x) >= 10 ? x.toFixed(1) : x.toFixed(2); }

  // ------------------------------------------------------------------ foot range picture
  function polar(cx, cy, r, a) {
    var t = a * Math.PI / 180;
    return [cx + r * Math.cos(t), cy + r * Math.sin(t)];
  }
  /** Sector from screen angle a0 to a1 (degrees, 0 = right, clockwise positive because y points down). */
  function sectorPath(cx, cy, r, a0, a1) {
    if (Math.abs(a1 - a0) < 0.01) return 'M' + cx + ' ' + cy;
    var p0 = polar(cx, cy, r, a0), p1 = polar(cx, cy, r, a1);
    var large = Math.abs(a1 - a0) > 180 ? 1 : 0;
    return 'M' + cx + ' ' + cy + ' L' + p0[0].toFixed(1) + ' ' + p0[1].toFixed(1) +
      ' A' + r + ' ' + r + ' 0 ' + large + ' 1 ' + p1[0].toFixed(1) + ' ' + p1[1].toFixed(1) + ' Z';
  }
  function n0(v) { var x = Number(v); return isFinite(x) && x > 0 ? Math.min(x, 90) : 0; }

  function footRangeSvg(p) {
    var W = 1040, H = 400;
    var svg = h('svg', { id: 'foot-range', viewBox: '0 0 ' + W + ' ' + H, role: 'img',
      'aria-label': 'Range of the foot: measured range and the therapist\'s limits in both planes' });
    var LIGHT = '#bfe0ea', DARK = '#1f6f8b', INK = '#1c2b36', MUTED = '#566a78', SKIN = '#f3e3d3', SKIN_LINE = '#9b7b62';
    function text(x, y, t, opts) {
      opts = opts || {};
      return h('text', { x: x, y: y, 'font-size': opts.size || 17, 'font-weight': opts.weight || 600, fill: opts.fill || INK,
        'text-anchor': opts.anchor || 'middle', 'font-family': 'system-ui, sans-serif', text: t });
    }
    var romD = n0(p.rom_dorsiflexion_deg), romP = n0(p.rom_plantarflexion_deg);
    var limD = Math.min(n0(p.limit_dorsiflexion_deg), romD || 90), limP = Math.min(n0(p.limit_plantarflexion_deg), romP || 90);
    var romI = n0(p.rom_inversion_deg), romE = n0(p.rom_eversion_deg);
    var limI = Math.min(n0(p.limit_inversion_deg), romI || 90), limE = Math.min(n0(p.limit_eversion_deg), romE || 90);

    // --- side view: dorsi/plantarflexion. Ankle pivot, toes point right; toe up = dorsiflexion.
    var cx = 150, cy = 200, R = 150, r = 118;
    var g1 = h('g');
    g1.appendChild(text(250, 30, 'Side view: toe up / toe down', { size: 19, weight: 700 }));
    // leg and foot outline (neutral position)
    g1.appendChild(h('path', { d: 'M' + (cx - 22) + ' 60 L' + (cx - 20) + ' ' + (cy - 10) + ' Q' + (cx - 48) + ' ' + (cy + 4) + ' ' + (cx - 44) + ' ' + (cy + 26) +
      ' Q' + (cx - 40) + ' ' + (cy + 42) + ' ' + (cx - 14) + ' ' + (cy + 42) + ' L' + (cx + 150) + ' ' + (cy + 42) +
      ' Q' + (cx + 178) + ' ' + (cy + 40) + ' ' + (cx + 176) + ' ' + (cy + 24) + ' Q' + (cx + 172) + ' ' + (cy + 12) + ' ' + (cx + 140) + ' ' + (cy + 6) +
      ' L' + (cx + 40) + ' ' + (cy - 16) + ' Q' + (cx + 22) + ' ' + (cy - 22) + ' ' + (cx + 20) + ' ' + (cy - 40) + ' L' + (cx + 22) + ' 60 Z',
      fill: SKIN, stroke: SKIN_LINE, 'stroke-width': 2, 'fill-opacity': 0.75 }));
    g1.appendChild(h('path', { d: sectorPath(cx, cy, R, -romD, romP), fill: LIGHT, 'fill-opacity': 0.8, stroke: '#8fc3d3', 'stroke-width': 1 }));
    g1.appendChild(h('path', { d: sectorPath(cx, cy, r, -limD, limP), fill: DARK, 'fill-opacity': 0.85 }));
    g1.appendChild(h('line', { x1: cx, y1: cy, x2: cx + R + 14, y2: cy, stroke: MUTED, 'stroke-width': 1.5, 'stroke-dasharray': '6 5' }));
    g1.appendChild(h('circle', { cx: cx, cy: cy, r: 6, fill: INK }));
    var lx = cx + 165;
    g1.appendChild(text(lx, cy - 120, 'Dorsiflexion (toe up)', { anchor: 'start' }));
    g1.appendChild(text(lx, cy - 98, 'range ' + deg(romD) + ' · limit ' + deg(limD), { anchor: 'start', weight: 500, fill: MUTED, size: 16 }));
    g1.appendChild(text(lx, cy + 125, 'Plantarflexion (toe down)', { anchor: 'start' }));
    g1.appendChild(text(lx, cy + 147, 'range ' + deg(romP) + ' · limit ' + deg(limP), { anchor: 'start', weight: 500, fill: MUTED, size: 16 }));
    svg.appendChild(g1);

    // --- front view: inversion/eversion. Looking at the patient: for a right foot the inside (medial) is on the viewer's right.
    var fx = 810, fy = 120, FR = 150, fr = 118;
    var medialRight = p.side !== 'left';
    var g2 = h('g');
    g2.appendChild(text(fx, 30, 'Front view: sole inward / outward', { size: 19, weight: 700 }));
    // sectors hang downward from the ankle: neutral = 90° (straight down)
    var inv0 = medialRight ? 90 - romI : 90, inv1 = medialRight ? 90 : 90 + romI;
    var ev0 = medialRight ? 90 : 90 - romE, ev1 = medialRight ? 90 + romE : 90;
    // leg (front) and foot seen from the front
    g2.appendChild(h('path', { d: 'M' + (fx - 24) + ' 48 L' + (fx - 22) + ' ' + (fy + 10) + ' Q' + (fx - 40) + ' ' + (fy + 40) + ' ' + (fx - 46) + ' ' + (fy + 78) +
      ' L' + (fx + 46) + ' ' + (fy + 78) + ' Q' + (fx + 40) + ' ' + (fy + 40) + ' ' + (fx + 22) + ' ' + (fy + 10) + ' L' + (fx + 24) + ' 48 Z',
      fill: SKIN, stroke: SKIN_LINE, 'stroke-width': 2, 'fill-opacity': 0.75 }));
    g2.appendChild(h('line', { x1: fx - 70, y1: fy + 80, x2: fx + 70, y2: fy + 80, stroke: SKIN_LINE, 'stroke-width': 4, 'stroke-linecap': 'round' }));
    g2.appendChild(h('path', { d: sectorPath(fx, fy, FR, Math.min(inv0, ev0), Math.max(inv1, ev1)), fill: LIGHT, 'fill-opacity': 0.8, stroke: '#8fc3d3', 'stroke-width': 1 }));
    var li0 = medialRight ? 90 - limI : 90 - limE, li1 = medialRight ? 90 + limE : 90 + limI;
    g2.appendChild(h('path', { d: sectorPath(fx, fy, fr, li0, li1), fill: DARK, 'fill-opacity': 0.85 }));
    g2.appendChild(h('line', { x1: fx, y1: fy, x2: fx, y2: fy + FR + 14, stroke: MUTED, 'stroke-width': 1.5, 'stroke-dasharray': '6 5' }));
    g2.appendChild(h('circle', { cx: fx, cy: fy, r: 6, fill: INK }));
    var inSide = medialRight ? 1 : -1;
    g2.appendChild(text(fx + inSide * 125, fy + FR + 50, 'Inversion (inside)', { anchor: 'middle' }));
    g2.appendChild(text(fx + inSide * 125, fy + FR + 72, 'range ' + deg(romI) + ' · limit ' + deg(limI), { weight: 500, fill: MUTED, size: 16 }));
    g2.appendChild(text(fx - inSide * 125, fy + FR + 50, 'Eversion (outside)', { anchor: 'middle' }));
    g2.appendChild(text(fx - inSide * 125, fy + FR + 72, 'range ' + deg(romE) + ' · limit ' + deg(limE), { weight: 500, fill: MUTED, size: 16 }));
    g2.appendChild(text(fx, fy + FR + 100, (medialRight ? 'Right' : 'Left') + ' foot, seen from the front', { weight: 500, fill: MUTED, size: 15 }));
    svg.appendChild(g2);
    return svg;
  }

  // ------------------------------------------------------------------ progress plots
  var COLORS = ['#1f6f8b', '#c0392b', '#2e7d4f', '#8e5ea2', '#b86e00', '#546e7a'];
  function plotWidth(el) { return Math.max(320, Math.floor((el.clientWidth || 800) - 4)); }
  function uplotMissing(el) {
    el.appendChild(h('p', { class: 'nodata', text: 'The plots cannot be drawn: the plot library did not load.' }));
  }
  function timeOf(at, i) { var t = Date.parse(String(at || '').replace(' ', 'T')); return isFinite(t) ? t / 1000 : i; }

  function drawProgress(panel, prog) {
    clear(panel);
    panel.appendChild(h('h2', { text: 'Progress' }));
    var plots = [];
    function box(title, id) {
      var b = h('div', { class: 'plot-box', id: id });
      panel.appendChild(h('h3', { text: title }));
      panel.appendChild(b);
      return b;
    }
    function make(el, opts, data) {
      if (!window.uPlot) { uplotMissing(el); return; }
      opts.width = plotWidth(el); opts.height = 260;
      plots.push({ el: el, plot: new uPlot(opts, data, el) });
    }
    function nodata(el) { el.appendChild(h('p', { class: 'nodata', text: 'No data yet' })); }

    // Range of motion per direction over assessments
    var rom = Array.isArray(prog.rom) ? prog.rom.slice() : [];
    var romBox = box('Range of motion at each assessment (degrees)', 'progress-rom');
    if (!rom.length) nodata(romBox);
    else {
      var xs = rom.map(function (r, i) { return timeOf(r.at, i); });
      var useTime = rom.every(function (r) { return isFinite(Date.parse(String(r.at || '').replace(' ', 'T'))); });
      if (!useTime) xs = rom.map(function (r, i) { return i + 1; });
      var data = [xs].concat(DIRS.map(function (d) { return rom.map(function (r) { var v = Number(r[d + '_deg']); return isFinite(v) ? v : null; }); }));
      make(romBox, {
        scales: { x: { time: useTime } },
        series: [{ label: useTime ? 'Date' : 'Assessment' }].concat(DIRS.map(function (d, i) {
          return { label: DIR_WORDS[d], stroke: COLORS[i], width: 2, points: { show: true, size: 8 }, value: function (u, v) { return v === null ? '—' : v.toFixed(1) + '°'; } };
        })),
        legend: { live: false },
        axes: [{ label: useTime ? '' : 'Assessment' }, { label: 'degrees' }]
      }, data);
    }

    // RMS tracking error per session
    var tr = Array.isArray(prog.tracking) ? prog.tracking.slice() : [];
    var trBox = box('Tracking error per session (RMS, degrees)', 'progress-tracking');
    if (!tr.length) nodata(trBox);
    else {
      var tx = tr.map(function (r, i) { var s = Number(r.session); return isFinite(s) ? s : i + 1; });
      var ok = tx.every(function (v, i) { return i === 0 || v > tx[i - 1]; });
      if (!ok) tx = tr.map(function (r, i) { return i + 1; });
      var e0 = tr.map(function (r) { var v = Array.isArray(r.rms_error_deg) ? Number(r.rms_error_deg[0]) : Number(r.rms_error_deg); return isFinite(v) ? v : null; });
      var e1 = tr.map(function (r) { var v = Array.isArray(r.rms_error_deg) ? Number(r.rms_error_deg[1]) : NaN; return isFinite(v) ? v : null; });
      make(trBox, {
        scales: { x: { time: false } },
        series: [{ label: 'Session' },
          { label: 'Toe up / down', stroke: COLORS[0], width: 2, points: { show: true, size: 8 }, value: function (u, v) { return v === null ? '—' : v.toFixed(2) + '°'; } },
          { label: 'Sole in / out', stroke: COLORS[1], width: 2, points: { show: true, size: 8 }, value: function (u, v) { return v === null ? '—' : v.toFixed(2) + '°'; } }],
        legend: { live: false },
        axes: [{ label: 'Session', incrs: [1, 2, 5, 10, 20, 50, 100], values: function (u, vals) { return vals.map(function (v) { return Number.isInteger(v) ? String(v) : ''; }); } },
          { label: 'RMS error (degrees)' }]
      }, [tx, e0, e1]);
    }

    // Stiffness (format not fixed: draw every numeric field over the assessments)
    var st = Array.isArray(prog.stiffness) ? prog.stiffness : [];
    if (st.length) {
      var keys = [];
      st.forEach(function (r) {
        Object.keys(r || {}).forEach(function (k) {
          if (k === 'at' || k === 'id' || k === 'session') return;
          if (typeof r[k] === 'number' && keys.indexOf(k) < 0) keys.push(k);
          if (Array.isArray(r[k])) r[k].forEach(function (v, j) { var kk = k + '#' + j; if (typeof v === 'number' && keys.indexOf(kk) < 0) keys.push(kk); });
        });
      });
      var stBox = box('Stiffness at each assessment', 'progress-stiffness');
      if (!keys.length) nodata(stBox);
      else {
        var sx = st.map(function (r, i) { return i + 1; });
        var sdata = [sx].concat(keys.map(function (k) {
          return st.map(function (r) {
            var parts = k.split('#'), v = parts.length > 1 ? (r[parts[0]] || [])[Number(parts[1])] : r[k];
            return typeof v === 'number' && isFinite(v) ? v : null;
          });
        }));
        make(stBox, {
          scales: { x: { time: false } },
          series: [{ label: 'Assessment' }].concat(keys.map(function (k, i) {
            var parts = k.split('#');
            return { label: words(parts[0]) + (parts.length > 1 ? ' (' + (parts[1] === '0' ? 'toe up/down' : 'sole in/out') + ')' : ''), stroke: COLORS[i % COLORS.length], width: 2, points: { show: true, size: 8 } };
          })),
          legend: { live: false },
          axes: [{ label: 'Assessment', incrs: [1, 2, 5, 10, 20, 50] }, {}]
        }, sdata);
      }
    }

    function resize() { plots.forEach(function (p) { p.plot.setSize({ width: plotWidth(p.el), height: 260 }); }); }
    window.addEventListener('resize', resize);
    onLeave(function () {
      window.removeEventListener('resize', resize);
      plots.forEach(function (p) { p.plot.destroy(); });
    });
  }

  // ------------------------------------------------------------------ setup page
  function renderSetup(view, code, current) {
    document.title = 'New session for ' + code + ' — Softankle';
    var enc = encodeURIComponent(code);
    view.appendChild(h('a', { class: 'back', href: '#/patient/' + enc, text: '← Back to patient ' + code }));
    var body = h('div', null, h('p', { class: 'loading', text: 'Loading the exercise programmes…' }));
    view.appendChild(body);
    Promise.all([api('GET', '/api/protocols'), api('GET', '/api/patients/' + enc)]).then(function (res) {
      if (!current()) return;
      clear(body);
      drawSetup(body, (res[0] && res[0].protocols) || [], (res[1] && res[1].patient) || { code: code });
    }, function (err) {
      if (!current()) return;
      clear(body);
      body.appendChild(h('div', { class: 'panel' }, h('h1', { text: 'New session for ' + code }),
        h('p', { text: 'The session cannot be set up: ' + err.message })));
      sayError(err, 'Could not prepare the session');
    });
  }

  var AXIS_WORDS = {
    plantarflexion: 'toe up and down', dorsiflexion: 'toe up and down', 'plantar-dorsi': 'toe up and down', sagittal: 'toe up and down',
    inversion: 'sole in and out', eversion: 'sole in and out', 'inversion-eversion': 'sole in and out', frontal: 'sole in and out',
    both: 'both directions', combined: 'both directions', circle: 'both directions (circles)'
  };

  function drawSetup(root, protocols, patient) {
    var code = patient.code;
    root.appendChild(h('h1', { text: 'New session for patient ' + code }));
    var panel = h('form', { class: 'panel', id: 'setup-form', novalidate: true });
    root.appendChild(panel);
    if (!protocols.length) {
      panel.appendChild(h('p', { text: 'No exercise programmes are available on the server.' }));
      return;
    }
    var select = h('select', { id: 'protocol-select', name: 'protocol', style: 'min-width:360px;font-size:1.1rem' },
      protocols.map(function (p) { return h('option', { value: p.name, text: p.name + (p.kind && p.kind !== p.name ? ' — ' + words(p.kind) : '') }); }));
    var desc = h('div', { class: 'protocol-desc' });
    panel.appendChild(h('div', { class: 'field' }, h('label', { for: 'protocol-select', text: 'Exercise programme' }), select,
      h('div', { id: 'err-protocol', class: 'field-error' }), desc));

    var patientPeak = Number(patient.peak_speed_deg_s);
    var robotMax = robotPeak('peak_speed_deg_s', 60);
    var speedMax = isFinite(patientPeak) && patientPeak >= 1 ? Math.min(patientPeak, robotMax) : robotMax;

    function control(name, id, label, unit, min, max, step, hint) {
      var numIn = h('input', { id: id, name: name, type: 'number', min: min, max: max, step: step, inputmode: 'decimal' });
      var slider = h('input', { id: id + '-slider', type: 'range', min: min, max: max, step: step, 'aria-label': label + ' slider', tabindex: -1 });
      numIn.addEventListener('input', function () { if (numIn.value !== '') slider.value = numIn.value; });
      numIn.addEventListener('change', function () {
        var v = Number(numIn.value);
        if (numIn.value === '' || !isFinite(v)) return;
        var c = clamp(v, Number(numIn.min), Number(numIn.max));
        if (c !== v) { numIn.value = String(c); }
        slider.value = numIn.value;
      });
      slider.addEventListener('input', function () { numIn.value = slider.value; });
      var hintEl = h('div', { class: 'hint', text: hint });
      var row = h('div', { class: 'setup-field' }, h('label', { for: id, text: label }), slider,
        h('div', { class: 'unit-input' }, numIn, h('span', { text: unit })), hintEl,
        h('div', { id: 'err-' + name, class: 'field-error' }));
      return { row: row, input: numIn, slider: slider, hint: hintEl,
        set: function (v) { numIn.value = String(v); slider.value = String(v); },
        setRange: function (lo, hi) { numIn.min = slider.min = String(lo); numIn.max = slider.max = String(hi); } };
    }
    var rangeC = control('range_fraction', 'setup-range', 'Range of movement', '%', 10, 100, 1,
      '10 to 100 % of the therapist\'s limits for this patient');
    var speedC = control('peak_speed_deg_s', 'setup-speed', 'Peak speed', 'deg/s', 1, speedMax, 0.5,
      '1 to ' + speedMax + ' deg/s (this patient\'s peak speed)');
    var repC = control('repetitions', 'setup-repetitions', 'Repetitions', 'times', 1, 500, 1, '1 to 500');
    var assistC = control('assistance_level', 'setup-assistance', 'Initial assistance', '%', 0, 100, 1,
      '0 % = the patient moves alone, 100 % = the robot helps fully; it adapts during the session');
    [rangeC, speedC, repC, assistC].forEach(function (c) { panel.appendChild(c.row); });

    var start = h('button', { id: 'start-session', type: 'submit', class: 'big', text: 'Start session' });
    var general = h('div', { class: 'field-error', id: 'err-form' });
    panel.appendChild(h('div', { class: 'form-actions', style: 'margin-top:16px' }, start,
      h('a', { class: 'button secondary big', href: '#/patient/' + encodeURIComponent(code), text: 'Cancel' }), general));

    function chosen() {
      for (var i = 0; i < protocols.length; i++) if (protocols[i].name === select.value) return protocols[i];
      return protocols[0];
    }
    function applyProtocol() {
      var p = chosen();
      clearProblems(panel);
      clear(desc);
      desc.appendChild(h('div', { text: p.description || '' }));
      var facts = [];
      if (p.kind) facts.push('Type: ' + words(p.kind));
      if (p.axis) facts.push('Moves: ' + (AXIS_WORDS[p.axis] || words(p.axis)));
      if (facts.length) desc.appendChild(h('div', { class: 'muted small', text: facts.join(' · ') }));
      var rf = Number(p.range_fraction);
      rangeC.set(isFinite(rf) && rf > 0 ? clamp(Math.round(rf * 100), 10, 100) : 80);
      var sp = Number(p.peak_speed_deg_s);
      speedC.set(isFinite(sp) && sp > 0 ? clamp(sp, 1, speedMax) : Math.min(10, speedMax));
      var reps = Number(p.repetitions);
      repC.set(isFinite(reps) && reps >= 1 ? clamp(Math.round(reps), 1, 500) : 5);
      var assist = p.kind === 'assist-as-needed';
      assistC.row.hidden = !assist;
      assistC.input.disabled = !assist;
      assistC.slider.disabled = !assist;
      var lvl = Number(p.initial_level);
      assistC.set(assist && isFinite(lvl) ? clamp(Math.round(lvl * 100), 0, 100) : 50);
    }
    select.addEventListener('change', applyProtocol);
    applyProtocol();

    function read(c, name, problems, integer) {
      var raw = c.input.value.trim().replace(',', '.');
      var v = Number(raw);
      if (raw === '' || !isFinite(v)) { problems.push({ field: name, message: 'Please enter a number.' }); return NaN; }
      var lo = Number(c.input.min), hi = Number(c.input.max);
      var cl = clamp(integer ? Math.round(v) : v, lo, hi);
      if (cl !== v) { c.set(cl); }
      return cl;
    }
    var busy = false;
    panel.addEventListener('submit', function (e) {
      e.preventDefault();
      if (busy) return;
      clearProblems(panel);
      general.textContent = '';
      var p = chosen(), local = [];
      var rangePct = read(rangeC, 'range_fraction', local, false);
      var speed = read(speedC, 'peak_speed_deg_s', local, false);
      var reps = read(repC, 'repetitions', local, true);
      var body = { client: clientId, patient: code, protocol: p.name,
        range_fraction: Math.round(clamp(rangePct, 10, 100) * 10) / 1000,
        peak_speed_deg_s: speed, repetitions: reps };
      if (p.kind === 'assist-as-needed') {
        var lvl = read(assistC, 'assistance_level', local, false);
        body.assistance_level = Math.round(clamp(lvl, 0, 100) * 10) / 1000;
      }
      if (local.length) { showProblems(panel, local); say('Please correct the highlighted values.', 'error'); return; }
      busy = true; start.disabled = true;
      api('POST', '/api/session/start', body).then(function (r) {
        if (r && r.session) watchSession(r.session);
        say('Session started.', 'ok');
        go('#/live');
      }, function (err) {
        var rest = showProblems(panel, err.problems);
        if (rest.length) general.textContent = rest.join(' ');
        sayError(err, 'The session did not start');
        if (err.status === 409) general.appendChild(h('a', { href: '#/live', text: ' Go to the running session', style: 'margin-left:8px' }));
      }).then(function () { busy = false; start.disabled = false; });
    });
  }

  // ------------------------------------------------------------------ live page
  var watched = null;   // the job this page started or last saw running
  function watchSession(s) { if (s && s.id !== undefined) watched = s; }
  statusListeners.push(function (s) { if (s.session && !ENDED[s.session.status]) watchSession(s.session); });

  function jobName(s) {
    return (KIND_WORDS[s.kind] || 'Session') + ' ' + s.id + (s.kind === 'session' || !s.kind ? (s.protocol ? ' (' + s.protocol + ')' : '') : '');
  }
  function pausedText(s) {
    if (s.paused_reason === 'page-lost') return 'Paused: the console lost this page; press Resume to continue';
    if (s.paused_reason === 'operator') return 'Paused by the therapist; press Resume to continue';
    return 'Paused' + (s.paused_reason ? ': ' + words(s.paused_reason) : '') + '; press Resume to continue';
  }

  function renderLive(view, current) {
    document.title = 'Live session — Softankle';
    var statusEl = h('div', { id: 'live-status', class: 'live-status', 'aria-live': 'polite', text: 'Waiting for the robot…' });
    var patientLink = h('div', { class: 'muted' });
    var repEl = h('div', { id: 'live-repetition', class: 'value', text: '—' });
    var leftEl = h('div', { id: 'live-time-left', class: 'value', text: '—' });
    var pauseBtn = h('button', { id: 'pause', type: 'button', class: 'big warn', text: 'Pause' });
    var resumeBtn = h('button', { id: 'resume', type: 'button', class: 'big', text: 'Resume' });
    var stopBtn = h('button', { id: 'stop', type: 'button', class: 'big danger', text: 'Stop (safe stop)' });
    var pausedBanner = h('div', { id: 'paused-banner', class: 'paused-banner', role: 'alert', hidden: true });
    var result = h('div', { id: 'session-result', class: 'session-result', hidden: true });

    view.appendChild(h('div', { class: 'panel' },
      h('div', { class: 'live-head' },
        h('div', null, statusEl, patientLink),
        h('div', { class: 'live-counters' },
          h('div', { class: 'counter' }, h('div', { class: 'label', text: 'Repetition' }), repEl),
          h('div', { class: 'counter' }, h('div', { class: 'label', text: 'Time left' }), leftEl))),
      pausedBanner, result,
      h('div', { class: 'live-buttons' }, pauseBtn, resumeBtn, stopBtn,
        h('span', { class: 'muted small', style: 'align-self:center', text: 'Stop ends the session gently. For an emergency use the red E-STOP.' }))));

    // plots + readouts
    var plotPD = h('div', { class: 'plot-box', id: 'live-plot-pd' });
    var plotIE = h('div', { class: 'plot-box', id: 'live-plot-ie' });
    var plotsCol = h('div', { class: 'panel' },
      h('h2', { text: 'Toe up / down (degrees)' }),
      h('div', { class: 'muted small', text: '+ plantarflexion (toe down) · − dorsiflexion (toe up)' }), plotPD,
      h('h2', { text: 'Sole in / out (degrees)', style: 'margin-top:16px' }),
      h('div', { class: 'muted small', text: '+ inversion (sole inward) · − eversion (sole outward)' }), plotIE);
    function readout(label, id) {
      var v = h('span', { class: 'value', id: id, text: '—' });
      return { row: h('div', { class: 'readout' }, h('span', { class: 'label', text: label }), v), value: v };
    }
    var rErr = readout('Tracking error', 'live-error');
    var rP = [0, 1, 2].map(function (i) { return readout('Muscle ' + (i + 1), 'live-pressure-' + (i + 1)); });
    var meters = rP.map(function () { return h('span'); });
    var rRT = [readout('Robot torque, up/down', 'live-robot-torque-1'), readout('Robot torque, in/out', 'live-robot-torque-2')];
    var rPT = [readout('Patient torque, up/down', 'live-patient-torque-1'), readout('Patient torque, in/out', 'live-patient-torque-2')];
    var readPanel = h('div', { class: 'panel readouts' }, h('h2', { text: 'Now' }), rErr.row,
      h('h3', { text: 'Pressures (bar)', style: 'margin-top:12px' }),
      rP.map(function (r, i) { return [r.row, h('div', { class: 'meter' }, meters[i])]; }),
      h('h3', { text: 'Torques (N m)', style: 'margin-top:12px' }), rRT[0].row, rRT[1].row, rPT[0].row, rPT[1].row,
      h('div', { class: 'muted small', style: 'margin-top:8px', text: 'Patient torque is estimated by the robot.' }));
    view.appendChild(h('div', { class: 'live-layout' }, plotsCol, readPanel));

    // buttons
    function act(what, btn) {
      btn.disabled = true;
      api('POST', '/api/session/' + what, { client: clientId }).then(function (r) {
        if (r && r.session) { watchSession(r.session); showJob(r.session); }
        say(what === 'pause' ? 'Paused.' : what === 'resume' ? 'Resumed.' : 'Stopping the session safely.', 'ok');
      }, function (err) {
        sayError(err, what === 'pause' ? 'Could not pause' : what === 'resume' ? 'Could not resume' : 'Could not stop');
      }).then(function () { if (status) update(status); else btn.disabled = false; });
    }
    pauseBtn.addEventListener('click', function () { act('pause', pauseBtn); });
    resumeBtn.addEventListener('click', function () { act('resume', resumeBtn); });
    stopBtn.addEventListener('click', function () { act('stop', stopBtn); });

    function showJob(s) {
      var ended = !!ENDED[s.status];
      statusEl.textContent = jobName(s) + ': ' + (STATUS_WORDS[s.status] || words(s.status) || 'unknown');
      statusEl.setAttribute('data-status', s.status || '');
      clear(patientLink);
      if (s.patient) patientLink.appendChild(h('a', { href: '#/patient/' + encodeURIComponent(s.patient), text: 'Patient ' + s.patient }));
      var reps = Number(s.repetitions);
      repEl.textContent = reps > 0 ? Math.min(Number(s.repetition) || 0, reps) + ' of ' + reps : '—';
      leftEl.textContent = s.time_left_s !== undefined && s.time_left_s !== null ? fmtClock(ended ? 0 : s.time_left_s) : '—';
      var paused = s.status === 'paused';
      pausedBanner.hidden = !paused;
      pausedBanner.textContent = paused ? pausedText(s) : '';
      pauseBtn.disabled = ended || paused;
      resumeBtn.disabled = ended || !paused;
      stopBtn.disabled = ended;
      if (ended) showResult(s); else result.hidden = true;
    }
    function showResult(s) {
      clear(result);
      var good = s.status === 'completed';
      result.className = 'session-result ' + (good ? 'good' : 'bad');
      result.setAttribute('data-status', s.status || '');
      var how = { completed: 'completed', stopped: 'was stopped', aborted: 'was aborted by the safety system', failed: 'failed' }[s.status] || words(s.status);
      result.appendChild(h('div', { class: 'result-title', text: jobName(s) + ' ' + how + ' (' + s.status + ')' }));
      var detail = s.detail || '';
      if (s.rule) detail = (detail ? detail + ' ' : '') + '(safety rule: ' + s.rule + ')';
      if (detail) result.appendChild(h('div', { text: detail }));
      if (s.patient) result.appendChild(h('a', { href: '#/patient/' + encodeURIComponent(s.patient), class: 'button secondary', style: 'margin-top:10px',
        text: 'Back to patient ' + s.patient }));
      result.hidden = false;
    }
    function update(s) {
      var job = s.session;
      if (job && ENDED[job.status]) { showJob(job); return; }
      if (job) { showJob(job); return; }
      // nothing runs: show how the last job ended
      if (s.last) { showJob(s.last); return; }
      statusEl.textContent = 'No session is running';
      statusEl.setAttribute('data-status', 'idle');
      clear(patientLink);
      repEl.textContent = '—'; leftEl.textContent = '—';
      pausedBanner.hidden = true; result.hidden = true;
      pauseBtn.disabled = resumeBtn.disabled = stopBtn.disabled = true;
    }
    statusListeners.push(update);
    onLeave(function () { var i = statusListeners.indexOf(update); if (i >= 0) statusListeners.splice(i, 1); });
    if (status) update(status);
    else if (watched) showJob(watched);

    // time plots
    var plots = [];
    function yRange(which) {
      var rr = robotRange();
      return which === 'pd' ? [-(rr.dorsiflexion + 5), rr.plantarflexion + 5] : [-(rr.eversion + 5), rr.inversion + 5];
    }
    function makePlot(el, which) {
      if (!window.uPlot) { uplotMissing(el); return null; }
      var names = which === 'pd' ? ['Desired', 'Actual'] : ['Desired', 'Actual'];
      var opts = {
        width: plotWidth(el), height: 240,
        scales: { x: { time: false }, y: { range: function (u, lo, hi) {
          var r = yRange(which);
          return [Math.min(r[0], isFinite(lo) ? lo : r[0]), Math.max(r[1], isFinite(hi) ? hi : r[1])];
        } } },
        legend: { live: false },
        cursor: { show: false },
        series: [{ label: 'Time (s)' },
          { label: names[0], stroke: '#8a9aa6', width: 2, dash: [8, 5], points: { show: false } },
          { label: names[1], stroke: which === 'pd' ? '#1f6f8b' : '#2e7d4f', width: 3, points: { show: false } }],
        axes: [{ label: 'time (s)' }, { label: which === 'pd' ? '+ toe down / − toe up (°)' : '+ inside / − outside (°)', size: 60 }]
      };
      var empty = [[], [], []];
      var plot = new uPlot(opts, empty, el);
      return { el: el, plot: plot, which: which };
    }
    var pd = makePlot(plotPD, 'pd'), ie = makePlot(plotIE, 'ie');
    if (pd) plots.push(pd);
    if (ie) plots.push(ie);

    function drawPlots() {
      var n = ring.ordered(LIVE_WINDOW_S);
      if (!n) return;
      var o = ring.out;
      var t = o[0].subarray(0, n);
      var tEnd = t[n - 1], tStart = tEnd - LIVE_WINDOW_S;
      if (t[0] > tStart) { tStart = t[0]; tEnd = t[0] + LIVE_WINDOW_S; }   // not 20 s of history yet: fill from the left
      if (pd) {
        pd.plot.setData([t, o[1].subarray(0, n), o[2].subarray(0, n)], false);
        pd.plot.setScale('x', { min: tStart, max: tEnd });
      }
      if (ie) {
        ie.plot.setData([t, o[3].subarray(0, n), o[4].subarray(0, n)], false);
        ie.plot.setScale('x', { min: tStart, max: tEnd });
      }
    }
    function fmt(v, d) { return typeof v === 'number' && isFinite(v) ? v.toFixed(d) : '—'; }
    function drawReadouts() {
      var s = latestSample;
      if (!s) return;
      rErr.value.textContent = fmt(s.error_deg, 1) + '°';
      var pr = Array.isArray(s.pressure_bar) ? s.pressure_bar : [];
      rP.forEach(function (r, i) {
        r.value.textContent = fmt(pr[i], 2) + ' bar';
        meters[i].style.width = (typeof pr[i] === 'number' ? clamp(pr[i] / 6, 0, 1) * 100 : 0) + '%';
      });
      var rt = Array.isArray(s.robot_torque_nm) ? s.robot_torque_nm : [], pt = Array.isArray(s.patient_torque_nm) ? s.patient_torque_nm : [];
      rRT.forEach(function (r, i) { r.value.textContent = fmt(rt[i], 1) + ' N m'; });
      rPT.forEach(function (r, i) { r.value.textContent = fmt(pt[i], 1) + ' N m'; });
    }
    liveView = {
      draw: function (now) {
        drawPlots();
        if (!lastReadoutAt || now - lastReadoutAt > 150) { lastReadoutAt = now; drawReadouts(); }   // numbers readable: ~7 Hz
      }
    };
    if (ring.n) requestAnimationFrame(drawFrame);
    function resize() { plots.forEach(function (p) { p.plot.setSize({ width: plotWidth(p.el), height: 240 }); }); }
    window.addEventListener('resize', resize);
    onLeave(function () {
      window.removeEventListener('resize', resize);
      plots.forEach(function (p) { p.plot.destroy(); });
      liveView = null;
    });
  }

  // ------------------------------------------------------------------ start
  route();
})();
