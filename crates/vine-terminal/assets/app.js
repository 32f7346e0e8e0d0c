// vine terminal: the page's client of the WebSocket API in docs/terminal.md.
//
// Plain ES2020, no dependencies. One WebSocket at /ws (the page's token, if
// any, carried over); the server sends `welcome` on connect, telemetry 20
// times a second, and answers commands with `ack` / `error` / `plan`.
//
// Safety-relevant behaviour, all in this file:
//  - E-STOP is sent on pointerdown of #btn-estop and on Space anywhere on the
//    page (capture phase, so no focused control can swallow it).
//  - Jog buttons are hold-to-run: a jog now and every jog_ms while held; a
//    single `stop` on release, cancel, lost capture, page hidden, blur or
//    pagehide. The jog timer is cleared when the socket closes or control is
//    lost. The server (300 ms) and the device (100 ms) have watchdogs too.
//  - Heartbeats every heartbeat_ms keep control; when the page cannot send
//    them the server frees control and stops the robot.
'use strict';

(() => {
  const $ = (id) => document.getElementById(id);

  // ------------------------------------------------------------------
  // State
  // ------------------------------------------------------------------

  const DEFAULT_LIMITS = {
    main_max_kpa: 49.2, locking_max_kpa: 60, growth_threshold_kpa: 34.5,
    grow_kpa: 41, hold_kpa: 28, locking_kpa: 40,
  };
  const DEFAULT_REELS = ['tendon-a', 'tendon-b', 'main', 'locking-a', 'locking-b'];
  // The Drive card's commands: a refusal of one is said on the card.
  const DRIVE_TYPES = new Set(['jog', 'stop', 'lock', 'unlock', 'clear_fault', 'reset_sim']);
  // How long a refusal stays on its card (a success of the same card
  // clears it sooner).
  const WHY_MS = 20000;

  const S = {
    ws: null,
    connected: false,        // socket open
    welcomed: false,         // welcome received on this socket
    reconnectTimer: null,
    heartbeatTimer: null,
    nextId: 0,
    sent: new Map(),         // id -> type, for matching ack / error replies
    clientId: null,
    role: 'watcher',         // 'controller' | 'watcher'
    canControl: false,
    controller: null,
    takePending: false,
    note: null,              // the newest log line, for the band: {text, kind, at}
    lastRun: null,           // how the last run ended (a `run` event, kept by the server)
    device: null,
    robot: { name: '', max_length_mm: 600, diameter_mm: 30 },
    scene: { name: '', base: { x_mm: 0, y_mm: 0, phi_deg: 0 }, obstacles: [], region: null },
    limits: { ...DEFAULT_LIMITS },
    heartbeatMs: 250,
    jogMs: 100,
    telemetry: null,
    telemetryAt: 0,          // performance.now() of the last telemetry
    rttMs: null,
    plan: null,              // the last `plan` reply to us
    planRequestId: null,
    planMode: false,
    planPhi: 0,              // last approach angle (deg), kept across plans
    draft: null,             // {x, y, phi, dragging} target being placed
    run: null,               // see freshRun()
    runPlan: null,           // the plan we asked to execute (S.plan may be newer)
    executeId: null,
    reels: [...DEFAULT_REELS], // the device's reels by name, in the order of reels_mm
    unhomedJogMm: 20,        // the most one press moves an unhomed reel
    driveWhy: null,          // {text, at}: why the device refused the last drive command
    homeWhy: null,           // {text, at}: why a Home here was refused
    homeAsk: null,           // the reel the Home here dialog asks about
    homeKey: '',             // the unhomed reels the Homing card lists now
  };

  function freshRun() {
    // base: how the server counts `step` (0 or 1), null until known.
    // ended: a run event ended it; telemetry may still show it for a moment.
    return { active: false, ours: false, index: -1, of: 0, note: '', paused: false, base: null, ended: false, reached: new Map() };
  }
  S.run = freshRun();

  const isController = () => S.connected && S.welcomed && S.role === 'controller';

  // ------------------------------------------------------------------
  // Small helpers
  // ------------------------------------------------------------------

  const num = (v) => (typeof v === 'number' && Number.isFinite(v) ? v : null);
  const fmt = (v, digits = 1) => (num(v) === null ? '—' : v.toFixed(digits));
  const isPoint = (p) => Array.isArray(p) && p.length >= 2 && num(p[0]) !== null && num(p[1]) !== null;
  const points = (a) => (Array.isArray(a) ? a.filter(isPoint) : []);
  const pose = (p) => (p && num(p.x_mm) !== null && num(p.y_mm) !== null
    ? { x_mm: p.x_mm, y_mm: p.y_mm, phi_deg: num(p.phi_deg) ?? 0 } : null);
  const deg2rad = (d) => (d * Math.PI) / 180;

  function setText(el, text) {
    if (el && el.textContent !== text) el.textContent = text;
  }

  function clockText() {
    const d = new Date();
    return d.toTimeString().slice(0, 8);
  }

  // ------------------------------------------------------------------
  // The log (#log, outside the canvas): newest first, a message repeated
  // at once counted on its line, at most MAX_LOG lines. The newest shows
  // in the log's summary and, for a while, on the status band.
  // ------------------------------------------------------------------

  const MAX_LOG = 100;

  function toast(text, kind = 'info') {
    text = String(text);
    const ol = $('log');
    const first = ol.firstElementChild;
    let n = 1;
    if (first && first.dataset.text === text && first.dataset.kind === kind) {
      n = Number(first.dataset.n) + 1;
      first.dataset.n = String(n);
      setText(first.querySelector('time'), clockText());
      setText(first.querySelector('.times'), '×' + n);
    } else {
      const li = document.createElement('li');
      li.className = kind;
      li.dataset.text = text;
      li.dataset.kind = kind;
      li.dataset.n = '1';
      const time = document.createElement('time');
      time.textContent = clockText();
      const span = document.createElement('span');
      span.textContent = text;
      const times = document.createElement('span');
      times.className = 'times';
      li.append(time, span, times);
      ol.prepend(li);
      while (ol.children.length > MAX_LOG) ol.lastElementChild.remove();
    }
    const latest = $('log-latest');
    setText(latest, text + (n > 1 ? ' ×' + n : ''));
    latest.className = 'log-latest ' + kind;
    S.note = { text: text + (n > 1 ? ' ×' + n : ''), kind, at: performance.now() };
    renderBand();
  }

  // ------------------------------------------------------------------
  // Socket
  // ------------------------------------------------------------------

  const token = new URLSearchParams(location.search).get('token');

  function socketUrl() {
    const proto = location.protocol === 'https:' ? 'wss:' : 'ws:';
    return proto + '//' + location.host + '/ws' + (token !== null ? '?token=' + encodeURIComponent(token) : '');
  }

  // Send one message with a fresh id; returns the id, or null when not open.
  function send(msg) {
    const ws = S.ws;
    if (!ws || ws.readyState !== WebSocket.OPEN) return null;
    const id = ++S.nextId;
    msg.id = id;
    try {
      ws.send(JSON.stringify(msg));
    } catch (e) {
      return null;
    }
    if (msg.type !== 'heartbeat') {
      S.sent.set(id, msg.type);
      if (S.sent.size > 200) S.sent.delete(S.sent.keys().next().value);
    }
    return id;
  }

  function connect() {
    S.reconnectTimer = null;
    let ws;
    try {
      ws = new WebSocket(socketUrl());
    } catch (e) {
      scheduleReconnect();
      return;
    }
    S.ws = ws;
    ws.addEventListener('open', () => {
      if (S.ws !== ws) return;
      S.connected = true;
      // Nothing to send first: the server sends welcome.
      render();
    });
    ws.addEventListener('message', (ev) => {
      if (S.ws !== ws) return;
      // Never throw out of the message handler.
      try {
        handleMessage(ev.data);
      } catch (e) {
        console.error('vine: message handling failed', e);
      }
    });
    ws.addEventListener('close', () => {
      if (S.ws !== ws) return;
      onDisconnect();
    });
    ws.addEventListener('error', () => { /* close follows */ });
  }

  function scheduleReconnect() {
    if (S.reconnectTimer === null) S.reconnectTimer = setTimeout(connect, 2000);
  }

  function onDisconnect() {
    const was = S.connected;
    S.ws = null;
    S.connected = false;
    S.welcomed = false;
    // The server stops the robot when a controller's socket closes; here
    // the jog timer must not keep running against a dead socket.
    cancelJog();
    clearInterval(S.heartbeatTimer);
    S.heartbeatTimer = null;
    S.rttMs = null;
    S.role = 'watcher';
    S.takePending = false;
    hideRequest();
    hideHome();
    if (was) toast('disconnected from the server; reconnecting every 2 s', 'error');
    scheduleReconnect();
    render();
    scheduleDraw();
  }

  // ------------------------------------------------------------------
  // Incoming messages
  // ------------------------------------------------------------------

  function handleMessage(data) {
    if (typeof data !== 'string') return;
    let m;
    try {
      m = JSON.parse(data);
    } catch (e) {
      return;
    }
    if (!m || typeof m !== 'object' || typeof m.type !== 'string') return;
    switch (m.type) {
      case 'welcome': onWelcome(m); break;
      case 'telemetry': onTelemetry(m); break;
      case 'control': onControl(m); break;
      case 'control_request': onControlRequest(m); break;
      case 'ack': onAck(m); break;
      case 'error': onError(m); break;
      case 'heartbeat_ack': onHeartbeatAck(m); break;
      case 'plan': onPlan(m); break;
      case 'run': onRun(m); break;
      default: break; // unknown types are ignored
    }
  }

  function onWelcome(m) {
    S.welcomed = true;
    S.clientId = num(m.client);
    S.role = m.role === 'controller' ? 'controller' : 'watcher';
    S.canControl = m.can_control !== false;
    S.controller = num(m.controller);
    S.device = typeof m.device === 'string' ? m.device : null;
    const r = m.robot || {};
    S.robot = {
      name: typeof r.name === 'string' ? r.name : '',
      max_length_mm: num(r.max_length_mm) > 0 ? r.max_length_mm : 600,
      diameter_mm: num(r.diameter_mm) > 0 ? r.diameter_mm : 30,
    };
    const sc = m.scene || {};
    S.scene = {
      name: typeof sc.name === 'string' ? sc.name : '',
      base: pose(sc.base) || { x_mm: 0, y_mm: 0, phi_deg: 0 },
      obstacles: Array.isArray(sc.obstacles) ? sc.obstacles.map(points).filter((p) => p.length > 0) : [],
      region: sc.region ?? null,
    };
    S.limits = { ...DEFAULT_LIMITS };
    const lim = m.limits || {};
    for (const k of Object.keys(DEFAULT_LIMITS)) if (num(lim[k]) !== null) S.limits[k] = lim[k];
    S.reels = Array.isArray(m.reels) && m.reels.length && m.reels.every((n) => typeof n === 'string')
      ? m.reels.slice(0, 16) : [...DEFAULT_REELS];
    S.unhomedJogMm = num(lim.unhomed_jog_mm) > 0 ? lim.unhomed_jog_mm : 20;
    S.driveWhy = null;
    S.homeWhy = null;
    S.homeKey = '';
    hideHome();
    buildReels();
    S.heartbeatMs = num(m.heartbeat_ms) > 0 ? m.heartbeat_ms : 250;
    S.jogMs = num(m.jog_ms) > 0 ? m.jog_ms : 100;
    // A new connection starts over: no plan (the server keeps the asker's
    // last plan per connection), no run of ours, no telemetry yet.
    S.plan = null;
    S.runPlan = null;
    S.planRequestId = null;
    S.draft = null;
    S.run = freshRun();
    S.telemetry = null;
    S.telemetryAt = 0;
    S.takePending = false;
    setupSetpoints();
    setText($('plan-status'), 'no plan');
    $('plan-status').className = 'status-line';
    setText($('run-progress'), 'no run');
    setRunBar(0, '');
    // What the server remembers: a run going on (its plan is drawn and
    // listed) and how the last one ended, so a reload loses neither.
    const run = m.run && typeof m.run === 'object' ? m.run : {};
    S.lastRun = run.last && typeof run.last === 'object' ? run.last : null;
    if (S.lastRun) showLastRun(S.lastRun);
    if (run.plan && typeof run.plan === 'object') {
      S.plan = parsePlan(run.plan);
      S.runPlan = S.plan;
      S.run = freshRun();
      S.run.active = true;
      S.run.ours = S.clientId !== null && num(run.by) === S.clientId;
      setText($('plan-status'), 'running the plan client ' + (num(run.by) ?? '?') + ' started');
    }
    renderPlan();

    clearInterval(S.heartbeatTimer);
    heartbeat();
    S.heartbeatTimer = setInterval(heartbeat, S.heartbeatMs);

    computeView();
    toast('connected as client ' + (S.clientId ?? '?') + ' to ' + (S.device || 'device') +
      (S.scene.name ? ' · scene ' + S.scene.name : '') + (S.robot.name ? ' · robot ' + S.robot.name : ''), 'ok');
    render();
    scheduleDraw();
  }

  function heartbeat() {
    send({ type: 'heartbeat', t: performance.now() });
  }

  function onHeartbeatAck(m) {
    const t = num(m.t);
    if (t !== null) S.rttMs = Math.max(0, performance.now() - t);
    renderLink();
  }

  function onTelemetry(m) {
    S.telemetry = m;
    S.telemetryAt = performance.now();
    // Controller as the server sees it: keeps the role right even if a
    // `control` message was missed.
    if ('controller' in m) {
      S.controller = num(m.controller);
      if (S.clientId !== null) setRole(S.controller === S.clientId ? 'controller' : 'watcher');
    }
    const canvas = $('body-canvas');
    const len = num(m.length_mm);
    canvas.dataset.lengthMm = len === null ? '' : len.toFixed(1);
    canvas.dataset.state = typeof m.state === 'string' ? m.state : '';

    // Run progress from telemetry (null outside a run).
    const r = m.run;
    if (r && typeof r === 'object' && num(r.step) !== null) {
      // A run that a `run` event ended stays ended until telemetry has
      // shown no run (a snapshot may be older than the event).
      if (!S.run.ended) {
        if (!S.run.active) { S.run = freshRun(); S.run.ours = S.executeId !== null; }
        S.run.active = true;
        setRunStep(r.step, num(r.of) ?? S.run.of, typeof r.note === 'string' ? r.note : S.run.note, r.paused === true);
      }
    } else if (r === null || r === undefined) {
      S.run.ended = false;
      if (S.run.active) {
        // Ended without an event (yet): the outcome comes as a `run` event.
        S.run.active = false;
        S.run.paused = false;
      }
    }
    renderTelemetry();
    render();
    scheduleDraw();
  }

  function setRole(role, quiet) {
    if (role === S.role) return;
    S.role = role;
    S.takePending = false;
    // Control lost: a held jog must stop repeating (the server already
    // refuses a watcher's jog and stops the robot on a change of control).
    if (role !== 'controller') { cancelJog(); hideRequest(); hideHome(); }
    if (!quiet) toast(role === 'controller' ? 'you have control' : 'you are watching', role === 'controller' ? 'ok' : 'info');
    render();
  }

  function onControl(m) {
    const before = S.controller;
    S.controller = num(m.controller);
    let role;
    if (typeof m.you === 'string') role = m.you === 'controller' ? 'controller' : 'watcher';
    else if (S.clientId !== null) role = S.controller === S.clientId ? 'controller' : 'watcher';
    else role = S.role;
    S.takePending = false;
    let note;
    if (role === 'controller') note = S.role === 'controller' ? null : 'you have control';
    else if (S.controller === null) note = S.role === 'controller' ? 'you released control; the robot was told to stop' : 'control is free';
    else note = S.controller !== before || S.role === 'controller' ? 'client ' + S.controller + ' has control' : null;
    if (note) toast(note, role === 'controller' ? 'ok' : 'info');
    setRole(role, true);
    render();
  }

  let requestTimer = null;

  function onControlRequest(m) {
    const from = num(m.from);
    const who = from === null ? 'another client' : 'client ' + from;
    toast(who + ' asks for control', 'ask');
    setText($('request-text'), who.charAt(0).toUpperCase() + who.slice(1) + ' asks for control. Hand it over?');
    $('request-dialog').hidden = false;
    // The server lets an unanswered request lapse after 10 s (refused).
    clearTimeout(requestTimer);
    requestTimer = setTimeout(hideRequest, 10000);
  }

  function hideRequest() {
    clearTimeout(requestTimer);
    requestTimer = null;
    $('request-dialog').hidden = true;
  }

  function onAck(m) {
    const what = S.sent.get(num(m.id)) || m.what;
    if (what === 'execute') {
      S.executeId = num(m.id);
      S.run.ours = true;
    }
    // A request the holder must answer stays pending until `control` or
    // `error` ends it.
    if (what === 'take_control') S.takePending = m.pending === true;
    if (what === 'release_control') S.takePending = false;
    // A drive command done: an older refusal no longer says why (a stop
    // goes out on every release, so it clears nothing).
    if (DRIVE_TYPES.has(what) && what !== 'stop') S.driveWhy = null;
    if (what === 'home') {
      // Homed: what the device refused for want of it may go now.
      S.homeWhy = null;
      S.driveWhy = null;
      if (typeof m.what === 'string') toast(m.what, 'ok');
    }
    render();
  }

  function onError(m) {
    const id = num(m.id);
    const what = id !== null ? S.sent.get(id) : undefined;
    const text = typeof m.message === 'string' ? m.message : 'error';
    toast(text, 'error');
    if (what === 'take_control' || what === 'release_control') S.takePending = false;
    if (what === 'plan' && id === S.planRequestId) {
      S.planRequestId = null;
      S.draft = null;
      const st = $('plan-status');
      st.className = 'status-line bad';
      setText(st, 'plan refused: ' + text);
      scheduleDraw();
    }
    if (what === 'execute') S.executeId = null;
    if (DRIVE_TYPES.has(what)) S.driveWhy = { text, at: performance.now() };
    if (what === 'home') S.homeWhy = { text, at: performance.now() };
    render();
  }

  function parsePlan(m) {
    const id = num(m.id);
    return {
      id,
      ok: m.ok === true,
      message: typeof m.message === 'string' ? m.message : '',
      target: pose(m.target),
      tip: pose(m.tip),
      nearest: pose(m.nearest),
      body: points(m.body),
      steps: Array.isArray(m.steps) ? m.steps.filter((s) => s && typeof s === 'object').map((s, i) => ({
        index: num(s.index) ?? i,
        action: typeof s.action === 'string' ? s.action : '',
        note: typeof s.note === 'string' ? s.note : '',
        duration_s: num(s.duration_s),
        body: points(s.body),
      })) : [],
      raw: m,
    };
  }

  function onPlan(m) {
    const id = num(m.id);
    // Only the answer to the latest request counts.
    if (id !== null && S.planRequestId !== null && id !== S.planRequestId) return;
    S.planRequestId = null;
    S.draft = null;
    S.plan = parsePlan(m);
    if (S.plan.target) S.planPhi = S.plan.target.phi_deg;
    const st = $('plan-status');
    if (S.plan.ok) {
      let err = '';
      if (S.plan.tip && S.plan.target) {
        const e = Math.hypot(S.plan.tip.x_mm - S.plan.target.x_mm, S.plan.tip.y_mm - S.plan.target.y_mm);
        err = ', tip error ' + e.toFixed(1) + ' mm';
      }
      const n = S.plan.steps.length;
      st.className = 'status-line good';
      setText(st, 'planned: ' + n + ' step' + (n === 1 ? '' : 's') + err);
    } else {
      st.className = 'status-line bad';
      setText(st, S.plan.message.split('\n')[0] || 'not reachable');
    }
    renderPlan();
    render();
    scheduleDraw();
  }

  // A run's step number: the server counts `step` from 0 like a plan's
  // step `index` (the doc's examples could be read as counting from 1).
  // Where our own plan runs, the step's note tells which; a step 0 means
  // from 0, a step equal to `of` from 1; until something tells, from 0.
  // Returns the step's index (from 0); the page shows index + 1.
  function resolveStepIndex(step, note, of) {
    const r = S.run;
    if (r.base === null) {
      if (step === 0) r.base = 0;
      else if (of && step === of) r.base = 1;
      else {
        const steps = r.ours && S.runPlan ? S.runPlan.steps : null;
        if (steps && note) {
          const one = !!steps[step - 1] && steps[step - 1].note === note;
          const zero = !!steps[step] && steps[step].note === note;
          if (one && !zero) r.base = 1;
          else if (zero && !one) r.base = 0;
        }
      }
    }
    return Math.max(0, step - (r.base ?? 0));
  }

  function setRunStep(step, of, note, paused) {
    const idx = resolveStepIndex(step, note, of);
    const r = S.run;
    const changed = idx !== r.index || of !== r.of || note !== r.note || paused !== r.paused;
    r.index = idx;
    r.of = of;
    r.note = note;
    r.paused = paused;
    if (changed) renderRun();
  }

  function onRun(m) {
    const ev = m.event;
    const st = $('plan-status');
    switch (ev) {
      case 'step':
        // Events come in order: a step after an end is a new run.
        if (!S.run.active) { S.run = freshRun(); S.run.ours = S.executeId !== null; S.lastRun = null; }
        S.run.active = true;
        if (num(m.step) !== null) setRunStep(m.step, num(m.of) ?? S.run.of, typeof m.note === 'string' ? m.note : '', S.run.paused);
        renderRun();
        break;
      case 'reached': {
        const idx = num(m.step) !== null ? resolveStepIndex(m.step, null, num(m.of)) : S.run.index;
        S.run.reached.set(idx, num(m.tip_error_mm));
        renderRun(idx + 1);
        break;
      }
      case 'paused':
        S.run.paused = true;
        renderRun();
        toast('run paused', 'info');
        break;
      case 'resumed':
        S.run.paused = false;
        renderRun();
        toast('run resumed', 'info');
        break;
      case 'done': {
        const e = num(m.tip_error_mm), s = num(m.seconds);
        S.lastRun = { ...m, step: S.run.index, of: S.run.of };
        endRun('done');
        st.className = 'status-line good';
        setText(st, 'done: tip error ' + fmt(e) + ' mm in ' + fmt(s) + ' s');
        break;
      }
      case 'failed':
      case 'aborted': {
        const msg = typeof m.message === 'string' && m.message ? m.message : ev;
        // The server's messages may already start with "aborted: ...".
        const text = msg.startsWith(ev) ? msg : ev + ': ' + msg;
        S.lastRun = { ...m, step: S.run.index, of: S.run.of };
        endRun(ev);
        st.className = 'status-line bad';
        setText(st, text);
        toast('run ' + text, 'error');
        break;
      }
      default:
        return;
    }
    render();
    scheduleDraw();
  }

  // The last run's end as the server kept it (after a reload).
  function showLastRun(l) {
    const ev = typeof l.event === 'string' ? l.event : 'ended';
    const step = num(l.step), of = num(l.of);
    const at = step !== null && of ? ' at step ' + (step + 1) + ' of ' + of : '';
    const msg = typeof l.message === 'string' && l.message ? l.message : '';
    const st = $('plan-status');
    if (ev === 'done') {
      st.className = 'status-line good';
      setText(st, 'last run done: tip error ' + fmt(num(l.tip_error_mm)) + ' mm in ' + fmt(num(l.seconds)) + ' s');
      setText($('run-progress'), 'last run done');
      setRunBar(1, 'done');
    } else {
      st.className = 'status-line bad';
      setText(st, 'last run ' + ev + at + (msg ? ': ' + msg.replace(/^(aborted|failed): /, '') : ''));
      setText($('run-progress'), 'last run ' + ev + at);
      setRunBar(of ? (step ?? 0) / of : 0, 'failed');
    }
  }

  function endRun(outcome) {
    const at = S.run.of ? ' at step ' + (S.run.index + 1) + ' of ' + S.run.of : '';
    S.run.active = false;
    S.run.paused = false;
    S.run.ended = true;
    S.executeId = null;
    if (outcome === 'done') {
      setText($('run-progress'), 'run done' + (S.run.of ? ': ' + S.run.of + ' of ' + S.run.of + ' steps' : ''));
      setRunBar(1, 'done');
    } else {
      setText($('run-progress'), 'run ' + outcome + at);
      setRunBar(S.run.of ? S.run.index / S.run.of : 0, 'failed');
    }
    if (S.plan === S.runPlan) markSteps(outcome === 'done' ? Infinity : S.run.index, -1);
  }

  // ------------------------------------------------------------------
  // Rendering of the DOM (cheap; called on every change)
  // ------------------------------------------------------------------

  const JOG_BUTTONS = ['btn-grow', 'btn-retract', 'btn-left', 'btn-right'];
  const CONTROLLER_BUTTONS = [...JOG_BUTTONS, 'btn-stop', 'btn-lock', 'btn-unlock', 'btn-clear', 'btn-reset',
    'btn-set-main', 'btn-set-locking', 'set-main', 'set-locking'];

  function render() {
    const ctl = isController();
    for (const id of CONTROLLER_BUTTONS) $(id).disabled = !ctl;
    for (const b of document.querySelectorAll('.stepper .step')) b.disabled = !ctl;
    $('btn-reset').hidden = S.device !== 'sim';
    setText($('device'), S.device || '—');

    // Role and the take / release button.
    const role = $('role');
    setText(role, S.role === 'controller' ? 'controller' : 'watching');
    role.classList.toggle('is-controller', S.role === 'controller');
    role.title = S.controller === null ? 'control is free' : 'client ' + S.controller + ' has control' +
      (S.clientId !== null ? ' (you are client ' + S.clientId + ')' : '');
    const take = $('btn-take');
    setText(take, S.role === 'controller' ? 'Release control' : S.takePending ? 'Asking…' : 'Take control');
    take.disabled = !(S.connected && S.welcomed && S.canControl) || S.takePending;

    // Plan controls: planning is open to every authenticated client;
    // execute / pause / abort need control.
    const canPlan = S.connected && S.welcomed && S.canControl;
    $('btn-plan-mode').disabled = !canPlan;
    $('max-locks').disabled = !canPlan;
    if (!canPlan && S.planMode) setPlanMode(false);
    $('btn-execute').disabled = !(ctl && S.plan && S.plan.ok && !S.run.active);
    const pause = $('btn-pause');
    pause.disabled = !(ctl && S.run.active);
    setText(pause, S.run.paused ? 'Resume' : 'Pause');
    $('btn-abort').disabled = !(ctl && S.run.active);

    // Clear fault draws attention when there is something to clear.
    const st = S.telemetry && S.telemetry.state;
    $('btn-clear').classList.toggle('attention', st === 'fault' || st === 'estopped');

    const est = $('btn-estop');
    est.classList.toggle('no-link', !S.connected);
    est.dataset.hint = S.connected ? 'press or Space' : 'not connected';
    renderState();
    renderLink();
    renderDrive();
    renderHome();
  }

  // The reels the last telemetry names as not homed (none without it).
  function unhomedNow() {
    const t = S.telemetry;
    if (!t || !Array.isArray(t.unhomed)) return [];
    return t.unhomed.filter((n) => typeof n === 'string');
  }

  // A refusal or hint line: shown with `text`, hidden without.
  function setWhy(el, text, refused) {
    setText(el, text || '');
    el.hidden = !text;
    el.classList.toggle('refused', !!refused);
  }

  // The Drive card's foot: why the device refused the last drive command
  // (for a while), else what waits for homing.
  function renderDrive() {
    const w = S.driveWhy;
    const el = $('drive-why');
    if (w && performance.now() - w.at < WHY_MS) return setWhy(el, w.text, true);
    const unhomed = S.connected ? unhomedNow() : [];
    if (unhomed.length) {
      return setWhy(el, 'Not homed: Grow, Lock, Unlock and the set points wait until every reel is homed; ' +
        'steering and retracting move an unhomed reel at most ' + fmt(S.unhomedJogMm, 0) + ' mm a press.', false);
    }
    setWhy(el, '', false);
  }

  // What a reel's zero is, for the person who confirms it.
  function zeroText(name) {
    if (name.startsWith('tendon')) return 'A tendon\'s zero: slack, not pulled at all.';
    if (name === 'main') return 'The main reel\'s zero: wound in, the body fully retracted.';
    if (name.startsWith('locking')) return 'A locking reel\'s zero: wound in, its locking body fully retracted.';
    return 'Its zero.';
  }

  // The Homing card: one row per unhomed reel, each with Home here. The
  // rows are made again only when the list changes (a button made anew
  // under a finger would lose its tap).
  function renderHome() {
    const card = $('card-home');
    const unhomed = S.connected ? unhomedNow() : [];
    card.hidden = unhomed.length === 0;
    const key = unhomed.join(',');
    const list = $('home-list');
    if (key !== S.homeKey) {
      S.homeKey = key;
      list.textContent = '';
      for (const name of unhomed) {
        const li = document.createElement('li');
        li.dataset.reel = name;
        const n = document.createElement('span');
        n.className = 'name';
        n.textContent = name;
        const pos = document.createElement('span');
        pos.className = 'pos';
        const b = document.createElement('button');
        b.type = 'button';
        b.className = 'btn btn-home';
        b.dataset.reel = name;
        b.textContent = 'Home here';
        b.addEventListener('click', (ev) => { ev.preventDefault(); openHome(name); });
        li.append(n, pos, b);
        list.append(li);
      }
      if (S.homeAsk !== null && !unhomed.includes(S.homeAsk)) hideHome();
    }
    const reels = S.telemetry && Array.isArray(S.telemetry.reels_mm) ? S.telemetry.reels_mm : [];
    const can = isController() && !S.run.active;
    for (const li of list.children) {
      const i = S.reels.indexOf(li.dataset.reel);
      setText(li.querySelector('.pos'), fmt(num(reels[i])) + ' mm');
      li.querySelector('button').disabled = !can;
    }
    setText($('home-count'), unhomed.length + ' not homed');
    const w = S.homeWhy;
    setWhy($('home-why'), w && performance.now() - w.at < WHY_MS ? w.text : '', true);
  }

  function openHome(name) {
    if (!isController()) return;
    S.homeAsk = name;
    setText($('home-text'), 'Is ' + name + ' at its zero?');
    setText($('home-detail'), zeroText(name) + ' Its position now becomes 0 mm and its travel limits count from ' +
      'there. Nothing moves.');
    setText($('btn-home-yes'), 'Yes, ' + name + ' is at its zero');
    $('home-dialog').hidden = false;
  }

  function hideHome() {
    S.homeAsk = null;
    $('home-dialog').hidden = true;
  }

  function renderState() {
    const badge = $('state');
    const t = S.telemetry;
    const stale = !t || performance.now() - S.telemetryAt > 1000;
    // Disconnected or no telemetry for a second: say offline rather than
    // keep showing a state that may no longer hold.
    let state = (!S.connected || stale) ? 'offline' : (typeof t.state === 'string' ? t.state : 'offline');
    setText(badge, state);
    const known = ['idle', 'running', 'holding', 'fault', 'estopped', 'homing', 'offline'];
    badge.className = 'badge state-' + (known.includes(state) ? state : 'offline');
    badge.title = 'device state' + (t && typeof t.faults === 'string' && t.faults !== 'none' ? '; faults: ' + t.faults : '');
    renderBand();
  }

  // What the band says now: [kind, the state line, the note line].
  function bandText() {
    const t = S.telemetry;
    const ctl = isController();
    const age = t ? Math.round(performance.now() - S.telemetryAt) : null;
    const unsure = t && t.certain === false && Array.isArray(t.uncertain)
      ? t.uncertain.filter((r) => typeof r === 'string') : [];
    const clear = ctl ? 'Press Clear fault.' : 'The controller presses Clear fault.';
    let kind, state;
    if (!S.connected) {
      kind = 'danger';
      state = 'NOT CONNECTED to the terminal: reconnecting every 2 s (the robot stops when its controller goes)';
    } else if (!S.welcomed || !t) {
      kind = 'info';
      state = 'connected; waiting for the device';
    } else if (age > 1000 || t.state === 'offline') {
      kind = 'danger';
      state = 'OFFLINE: no telemetry for ' + (t.age_ms > age ? t.age_ms : age) + ' ms; the body is drawn as last reported';
    } else if (t.state === 'estopped') {
      kind = 'danger';
      state = 'E-STOPPED: motors off, pressures vented. ' + clear;
    } else if (t.state === 'fault') {
      kind = 'danger';
      state = 'FAULT: ' + (typeof t.faults === 'string' ? t.faults : 'latched') + '; motion stopped. ' + clear;
    } else if (t.state === 'homing') {
      kind = 'warn';
      state = 'HOMING: the device is seeking a reel\'s stop; Stop ends it (that reel stays not homed)';
    } else if (unhomedNow().length) {
      kind = 'warn';
      state = 'NOT HOMED: ' + unhomedNow().join(', ') + ': their positions count from power-up, so the drawn body ' +
        'may be wrong. ' + (ctl ? 'Home each on the Homing card once it is at its zero.' : 'The controller homes them.');
    } else if (S.run.active) {
      kind = 'info';
      const r = S.run;
      state = 'RUNNING the plan: step ' + (r.index + 1) + ' of ' + (r.of || '?') + (r.note ? ': ' + r.note : '') +
        (r.paused ? ' (paused: Resume goes on)' : '');
    } else if (unsure.length) {
      kind = 'warn';
      state = 'SHAPE UNCERTAIN: ' + unsure.join('; ');
    } else if (S.lastRun && S.lastRun.event !== 'done') {
      kind = 'warn';
      const l = S.lastRun, step = num(l.step), of = num(l.of);
      state = 'LAST RUN ' + String(l.event).toUpperCase() + (step !== null && of ? ' at step ' + (step + 1) + ' of ' + of : '') +
        (typeof l.message === 'string' && l.message ? ': ' + l.message.replace(/^(aborted|failed): /, '') : '');
    } else {
      kind = 'ok';
      const who = ctl ? 'you have control' : S.controller === null
        ? (S.canControl ? 'control is free: Take control to drive' : 'watching (no token: watch only)')
        : 'client ' + S.controller + ' has control';
      state = (typeof t.state === 'string' ? t.state : '') + ' · ' + who;
    }
    // The note: the newest message while it is fresh (errors longer), else
    // what the state line leaves out of an uncertain shape.
    let note = '', noteKind = '';
    const n = S.note;
    if (n && performance.now() - n.at < (n.kind === 'error' || n.kind === 'ask' ? 12000 : 5000)) {
      note = n.text;
      noteKind = n.kind;
    } else if (unsure.length && kind !== 'warn') {
      note = 'shape uncertain: ' + unsure.filter((r) => !state.toLowerCase().startsWith(r.split(':')[0])).join('; ');
      if (note === 'shape uncertain: ') note = 'shape uncertain';
    }
    return [kind, state, note, noteKind];
  }

  function renderBand() {
    const [kind, state, note, noteKind] = bandText();
    const band = $('band');
    const cls = 'band band-' + kind;
    if (band.className !== cls) band.className = cls;
    setText($('band-state'), state);
    $('band-state').title = state;
    const n = $('band-note');
    setText(n, note);
    n.title = note;
    n.classList.toggle('is-error', noteKind === 'error');
  }

  function renderLink() {
    const el = $('link');
    if (!S.connected) {
      setText(el, 'disconnected');
      el.className = 'chip link-down';
      return;
    }
    const t = S.telemetry;
    const link = t && typeof t.link === 'string' ? t.link : '…';
    const rtt = S.rttMs === null ? '— ms' : Math.round(S.rttMs) + ' ms';
    const age = t ? Math.round(performance.now() - S.telemetryAt) : null;
    const ageText = age === null ? 'no telemetry yet' : 'telemetry ' + age + ' ms ago';
    setText(el, 'link ' + link + ' · ' + rtt + ' · ' + ageText);
    const bad = !t || link !== 'ok' || age > 500;
    el.className = 'chip ' + (bad ? 'link-warn' : 'link-ok');
  }

  // The track runs to a quarter past the cap: the cap is its own mark
  // (the hatched zone past it), apart from the marked value even when the
  // two are equal.
  const GAUGE_SPAN = 1.25;

  function setGauge(id, value, max, mark, markText) {
    const g = $(id);
    const v = num(value);
    const full = max * GAUGE_SPAN;
    setText(g.querySelector('.gauge-value'), v === null ? '— kPa' : v.toFixed(1) + ' kPa');
    const frac = v === null || !(full > 0) ? 0 : Math.min(1, Math.max(0, v / full));
    g.querySelector('.gauge-fill').style.width = (frac * 100).toFixed(1) + '%';
    g.classList.toggle('over', v !== null && v > max);
    const capf = 1 / GAUGE_SPAN;
    g.querySelector('.gauge-over').style.width = ((1 - capf) * 100).toFixed(1) + '%';
    const mf = full > 0 ? Math.min(1, Math.max(0, mark / full)) : 0;
    g.querySelector('.gauge-mark').style.left = (mf * 100).toFixed(1) + '%';
    const tw = g.clientWidth;
    // A label centred on its place, kept inside the gauge.
    const place = (el, f) => {
      const lw = el.offsetWidth;
      const x = tw > lw ? Math.min(tw - lw / 2, Math.max(lw / 2, f * tw)) : tw / 2;
      el.style.left = x.toFixed(1) + 'px';
    };
    const ml = g.querySelector('.gauge-mark-label');
    setText(ml, markText + ' ' + fmt(mark) + ' kPa' + (Math.abs(mark - max) < 0.05 ? ' (the cap)' : ''));
    place(ml, mf);
    const cap = g.querySelector('.gauge-cap');
    setText(cap, 'cap ' + fmt(max) + ' kPa');
    place(cap, capf);
  }

  function renderTelemetry() {
    const t = S.telemetry;
    const L = S.limits;
    setGauge('main-gauge', t && t.main_kpa, L.main_max_kpa, L.growth_threshold_kpa, 'growth');
    setGauge('locking-gauge', t && t.locking_kpa, L.locking_max_kpa, L.locking_kpa, 'locks at');
    const reels = t && Array.isArray(t.reels_mm) ? t.reels_mm : [];
    const unhomed = unhomedNow();
    $('reels').querySelectorAll('div').forEach((div, i) => {
      setText(div.querySelector('dd'), fmt(num(reels[i])) + ' mm');
      const not = unhomed.includes(S.reels[i]);
      div.classList.toggle('unhomed', not);
      setText(div.querySelector('.mark'), not ? 'not homed' : '');
      div.title = not ? S.reels[i] + ': not homed; its position counts from power-up' : S.reels[i];
    });
    renderLinkStats();
    setText($('length'), t && num(t.length_mm) !== null ? t.length_mm.toFixed(1) + ' mm' : '— mm');
    const tip = t ? pose(t.tip) : null;
    const unsure = !t || t.certain === false || performance.now() - S.telemetryAt > 1000;
    const cells = [['tip-x', tip && fmt(tip.x_mm) + ' mm'], ['tip-y', tip && fmt(tip.y_mm) + ' mm'],
      ['tip-phi', tip && fmt(tip.phi_deg) + ' deg']];
    for (const [id, text] of cells) {
      const dd = $(id);
      setText(dd, text || '—');
      dd.classList.toggle('uncertain', !!tip && unsure);
    }
  }

  // The reels' boxes, named as the device names them.
  function buildReels() {
    const dl = $('reels');
    dl.textContent = '';
    for (const name of S.reels) {
      const div = document.createElement('div');
      const dt = document.createElement('dt');
      dt.textContent = name;
      const dd = document.createElement('dd');
      dd.textContent = '— mm';
      const mark = document.createElement('span');
      mark.className = 'mark';
      div.append(dt, dd, mark);
      dl.append(div);
    }
  }

  // The Link card: the link's age and round trip, the device's control
  // step (longest and mean over the last telemetry period) and its counts
  // since it started.
  function renderLinkStats() {
    const t = S.telemetry;
    const age = t && S.connected ? Math.round(performance.now() - S.telemetryAt) : null;
    setText($('ls-age'), age === null ? '—' : age + ' ms ago');
    $('ls-age').classList.toggle('warn', age === null || age > 500 || t.link !== 'ok');
    setText($('ls-rtt'), S.rttMs === null ? '—' : Math.round(S.rttMs) + ' ms');
    const st = t && t.stats && typeof t.stats === 'object' ? t.stats : {};
    const cells = [['ls-step-max', 'step_max_us', ' µs', false], ['ls-step-mean', 'step_mean_us', ' µs', false],
      ['ls-late', 'late_steps', '', true], ['ls-bad', 'bad_frames', '', true], ['ls-dropped', 'dropped_frames', '', true]];
    for (const [id, key, unit, count] of cells) {
      const v = num(st[key]);
      const dd = $(id);
      setText(dd, v === null ? '—' : String(v) + unit);
      dd.classList.toggle('warn', count && v !== null && v > 0);
    }
  }

  function renderPlan() {
    const ol = $('plan-steps');
    ol.textContent = '';
    if (!S.plan || !S.plan.ok) return;
    for (const s of S.plan.steps) {
      const li = document.createElement('li');
      const a = document.createElement('span');
      a.className = 'action';
      a.textContent = s.action || 'step';
      const n = document.createElement('span');
      n.className = 'note';
      n.textContent = s.note ? ' — ' + s.note : '';
      const d = document.createElement('span');
      d.className = 'dur';
      d.textContent = s.duration_s === null ? '' : ' · ' + s.duration_s.toFixed(1) + ' s';
      const r = document.createElement('span');
      r.className = 'reached';
      li.append(a, n, d, r);
      ol.append(li);
    }
  }

  // Mark steps before `doneBefore` done and `current` as the current one.
  function markSteps(doneBefore, current) {
    const items = $('plan-steps').children;
    for (let i = 0; i < items.length; i++) {
      const li = items[i];
      li.classList.toggle('done', i < doneBefore);
      li.classList.toggle('current', i === current);
      const e = S.run.reached.get(i);
      setText(li.querySelector('.reached'), e === undefined ? '' : ' · reached' + (e === null ? '' : ', ' + e.toFixed(1) + ' mm'));
    }
    // Keep the current step in view inside the list only (scrollIntoView
    // would also scroll the panel under the operator's finger).
    const cur = items[current];
    const ol = $('plan-steps');
    if (cur) {
      if (cur.offsetTop < ol.scrollTop) ol.scrollTop = cur.offsetTop;
      else if (cur.offsetTop + cur.offsetHeight > ol.scrollTop + ol.clientHeight) ol.scrollTop = cur.offsetTop + cur.offsetHeight - ol.clientHeight;
    }
  }

  function setRunBar(frac, kind) {
    const bar = $('run-bar');
    const f = Math.min(1, Math.max(0, frac || 0));
    bar.querySelector('.bar-fill').style.width = (f * 100).toFixed(1) + '%';
    bar.setAttribute('aria-valuenow', String(Math.round(f * 100)));
    bar.classList.toggle('done', kind === 'done');
    bar.classList.toggle('failed', kind === 'failed');
  }

  function renderRun(doneThrough) {
    const r = S.run;
    if (!r.active) return;
    const n = r.index + 1;
    setText($('run-progress'), 'step ' + n + ' of ' + (r.of || '?') + (r.note ? ': ' + r.note : '') + (r.paused ? ' (paused)' : ''));
    const done = doneThrough !== undefined ? doneThrough : r.index;
    setRunBar(r.of ? done / r.of : 0, '');
    if (S.plan === S.runPlan) markSteps(done, r.index);
  }

  // ------------------------------------------------------------------
  // Jogging: hold to run (safety-relevant)
  // ------------------------------------------------------------------

  let jog = null; // {what, button, pointerId, timer}

  function startJog(button, ev) {
    const what = button.dataset.jog;
    if (!isController() || !what) return;
    if (jog) endJog(); // another jog button: stop the first one
    try { button.setPointerCapture(ev.pointerId); } catch (e) { /* no capture: pointerleave ends it */ }
    if (send({ type: 'jog', what }) === null) return;
    jog = { what, button, pointerId: ev.pointerId, timer: null };
    jog.timer = setInterval(() => {
      // Repeat while held; the server stops the robot 300 ms after the last.
      if (!isController() || send({ type: 'jog', what }) === null) cancelJog();
    }, S.jogMs);
    button.classList.add('held');
  }

  // Release: clear the timer and send stop, once.
  function endJog() {
    if (!jog) return;
    const j = jog;
    jog = null;
    clearInterval(j.timer);
    j.button.classList.remove('held');
    send({ type: 'stop' });
  }

  // The socket or control is gone: just stop repeating.
  function cancelJog() {
    if (!jog) return;
    clearInterval(jog.timer);
    jog.button.classList.remove('held');
    jog = null;
  }

  for (const id of JOG_BUTTONS) {
    const b = $(id);
    b.addEventListener('pointerdown', (ev) => {
      if (ev.button !== undefined && ev.button !== 0 && ev.pointerType === 'mouse') return;
      ev.preventDefault();
      startJog(b, ev);
    });
    const release = (ev) => {
      if (jog && jog.button === b && (ev.pointerId === undefined || ev.pointerId === jog.pointerId)) endJog();
    };
    for (const type of ['pointerup', 'pointercancel', 'pointerleave', 'lostpointercapture']) b.addEventListener(type, release);
    b.addEventListener('contextmenu', (ev) => ev.preventDefault()); // long press on touch
  }
  document.addEventListener('visibilitychange', () => { if (document.visibilityState === 'hidden') endJog(); });
  // Leaving (or reloading) during a run: the browser asks first. The run
  // goes on without the page; a page loaded later is told of it.
  window.addEventListener('beforeunload', (ev) => {
    if (!S.run.active) return;
    ev.preventDefault();
    ev.returnValue = '';
  });
  window.addEventListener('blur', endJog);
  window.addEventListener('pagehide', endJog);

  // ------------------------------------------------------------------
  // E-STOP (safety-relevant): pointerdown, Space anywhere, click fallback
  // ------------------------------------------------------------------

  function estop(source) {
    const id = send({ type: 'estop' });
    cancelJog(); // no stop after an e-stop: nothing may follow it
    const b = $('btn-estop');
    b.classList.add('fired');
    setTimeout(() => b.classList.remove('fired'), 300);
    if (id === null) toast('E-STOP NOT SENT: not connected to the server (' + source + ')', 'error');
  }

  const estopBtn = $('btn-estop');
  estopBtn.addEventListener('pointerdown', (ev) => { ev.preventDefault(); estop('button'); });
  estopBtn.addEventListener('contextmenu', (ev) => ev.preventDefault());
  // Keyboard activation (Enter): a click with detail 0 and no pointerdown.
  estopBtn.addEventListener('click', (ev) => { if (ev.detail === 0) estop('button'); });

  const isSpace = (ev) => ev.code === 'Space' || ev.key === ' ' || ev.key === 'Spacebar';
  // Capture phase on window: runs before any focused control sees the key.
  // Auto-repeat is ignored, but a press always sends at least once.
  let spaceSent = false;
  window.addEventListener('keydown', (ev) => {
    if (!isSpace(ev)) return;
    ev.preventDefault();
    ev.stopPropagation();
    if (!ev.repeat || !spaceSent) { spaceSent = true; estop('Space'); }
  }, true);
  // Space must not also "click" a focused button on release.
  window.addEventListener('keyup', (ev) => {
    if (!isSpace(ev)) return;
    spaceSent = false;
    ev.preventDefault();
    ev.stopPropagation();
  }, true);
  window.addEventListener('keypress', (ev) => { if (isSpace(ev)) ev.preventDefault(); }, true);

  // ------------------------------------------------------------------
  // Other controls
  // ------------------------------------------------------------------

  function onTap(id, fn) {
    $(id).addEventListener('click', (ev) => { ev.preventDefault(); try { fn(); } catch (e) { console.error(e); } });
  }

  // Stopping things acts on the press, not on the release (like the e-stop);
  // a keyboard click (Enter: detail 0, no pointer before it) acts too.
  function onPress(id, fn) {
    const b = $(id);
    const run = () => { try { fn(); } catch (e) { console.error(e); } };
    b.addEventListener('pointerdown', (ev) => {
      if (b.disabled || (ev.pointerType === 'mouse' && ev.button !== 0)) return;
      run();
    });
    b.addEventListener('click', (ev) => { ev.preventDefault(); if (ev.detail === 0) run(); });
  }

  onPress('btn-stop', () => { if (jog) endJog(); else send({ type: 'stop' }); }); // endJog sends the stop
  onTap('btn-lock', () => send({ type: 'lock' }));
  onTap('btn-unlock', () => send({ type: 'unlock' }));
  onTap('btn-clear', () => send({ type: 'clear_fault' }));
  onTap('btn-reset', () => send({ type: 'reset_sim' }));
  onTap('btn-take', () => {
    if (S.role === 'controller') {
      cancelJog();
      send({ type: 'release_control' });
    } else if (send({ type: 'take_control' }) !== null) {
      S.takePending = true;
      if (S.controller !== null) toast('asked client ' + S.controller + ' for control', 'info');
      // A request lapses after 10 s; never leave the button stuck.
      setTimeout(() => { if (S.takePending) { S.takePending = false; render(); } }, 11000);
    }
    render();
  });
  onTap('btn-home-yes', () => {
    const reel = S.homeAsk;
    hideHome();
    if (reel !== null && isController()) send({ type: 'home', reel, at_zero: true });
  });
  onTap('btn-home-no', hideHome);
  onTap('btn-allow', () => { send({ type: 'answer_request', allow: true }); hideRequest(); });
  onTap('btn-refuse', () => { send({ type: 'answer_request', allow: false }); hideRequest(); });
  onTap('btn-execute', () => {
    if (!(S.plan && S.plan.ok)) return;
    const id = send({ type: 'execute' });
    if (id !== null) { S.executeId = id; S.runPlan = S.plan; S.run = freshRun(); S.run.ours = true; }
  });
  onTap('btn-pause', () => send({ type: S.run.paused ? 'resume' : 'pause' }));
  onPress('btn-abort', () => send({ type: 'abort' }));
  onTap('btn-plan-mode', () => setPlanMode(!S.planMode));

  // Pressure set points: checked here against the limits, and again by the server.
  function setpointMax(which) {
    return which === 'main' ? S.limits.growth_threshold_kpa : S.limits.locking_max_kpa;
  }

  function setupSetpoints() {
    for (const which of ['main', 'locking']) {
      const input = $('set-' + which);
      const max = setpointMax(which);
      input.min = '0';
      input.max = String(max);
      const v = which === 'main' ? S.limits.hold_kpa : S.limits.locking_kpa;
      input.value = String(Math.min(max, v));
      input.classList.remove('invalid');
      setText($('range-' + which), '0–' + fmt(max) + ' kPa');
    }
  }

  function readSetpoint(which) {
    const input = $('set-' + which);
    const v = input.value.trim() === '' ? NaN : Number(input.value);
    const max = setpointMax(which);
    const ok = Number.isFinite(v) && v >= 0 && v <= max;
    input.classList.toggle('invalid', !ok);
    return ok ? v : null;
  }

  for (const which of ['main', 'locking']) {
    onTap('btn-set-' + which, () => {
      const v = readSetpoint(which);
      if (v === null) {
        toast(which + ' set point must be from 0 to ' + fmt(setpointMax(which)) + ' kPa; not sent', 'error');
        return;
      }
      send({ type: 'set_pressure', which, kpa: v });
    });
    $('set-' + which).addEventListener('input', () => readSetpoint(which));
  }
  for (const b of document.querySelectorAll('.stepper .step')) {
    b.addEventListener('click', () => {
      const input = $(b.dataset.for);
      const which = b.dataset.for === 'set-main' ? 'main' : 'locking';
      const cur = Number(input.value);
      const next = (Number.isFinite(cur) ? cur : 0) + Number(b.dataset.delta);
      input.value = String(Math.round(Math.min(setpointMax(which), Math.max(0, next)) * 10) / 10);
      readSetpoint(which);
    });
  }

  // ------------------------------------------------------------------
  // Canvas: view transform (to scale, world y up)
  // ------------------------------------------------------------------

  const canvas = $('body-canvas');
  const ctx = canvas.getContext('2d');
  const view = { w: 1, h: 1, dpr: 1, s: 1, cx: 0, cy: 0 };
  let draws = 0;

  // Fit a square of side 2 L centred on the base's x, from base.y - 0.15 L
  // to base.y + 1.85 L; equal mm per pixel on both axes.
  function computeView() {
    const rect = canvas.getBoundingClientRect();
    view.w = Math.max(1, rect.width);
    view.h = Math.max(1, rect.height);
    view.dpr = window.devicePixelRatio || 1;
    const pw = Math.max(1, Math.round(view.w * view.dpr));
    const ph = Math.max(1, Math.round(view.h * view.dpr));
    if (canvas.width !== pw) canvas.width = pw;
    if (canvas.height !== ph) canvas.height = ph;
    const L = S.robot.max_length_mm;
    const b = S.scene.base;
    const pad = 10;
    view.cx = b.x_mm;
    view.cy = b.y_mm + 0.85 * L;
    view.s = Math.max(1e-6, Math.min((view.w - 2 * pad) / (2 * L), (view.h - 2 * pad) / (2 * L)));
  }

  function toCanvas(x, y) {
    return { x: view.w / 2 + (x - view.cx) * view.s, y: view.h / 2 - (y - view.cy) * view.s };
  }

  function toWorld(px, py) {
    return { x: view.cx + (px - view.w / 2) / view.s, y: view.cy - (py - view.h / 2) / view.s };
  }

  let drawPending = false;
  function scheduleDraw() {
    if (drawPending) return;
    drawPending = true;
    requestAnimationFrame(() => { drawPending = false; try { draw(); } catch (e) { console.error('vine: draw failed', e); } });
  }

  new ResizeObserver(() => { computeView(); draw(); }).observe(canvas);
  window.addEventListener('resize', () => { computeView(); scheduleDraw(); });

  // ------------------------------------------------------------------
  // Canvas: drawing
  // ------------------------------------------------------------------

  function polyline(pts) {
    ctx.beginPath();
    pts.forEach((p, i) => {
      const c = toCanvas(p[0], p[1]);
      if (i === 0) ctx.moveTo(c.x, c.y); else ctx.lineTo(c.x, c.y);
    });
  }

  // A body as a band of the robot's diameter, to scale, with a dark edge
  // (dashed: a shape that is not certain).
  function band(pts, fill, edge, dashed) {
    if (pts.length < 1) return;
    const w = Math.max(2, S.robot.diameter_mm * view.s);
    ctx.save();
    ctx.lineCap = dashed ? 'butt' : 'round';
    ctx.lineJoin = 'round';
    if (pts.length === 1) pts = [pts[0], pts[0]];
    if (edge) {
      polyline(pts);
      if (dashed) ctx.setLineDash([10, 7]);
      ctx.strokeStyle = edge;
      ctx.lineWidth = w + (dashed ? 5 : 3);
      ctx.stroke();
      ctx.setLineDash([]);
    }
    polyline(pts);
    ctx.strokeStyle = fill;
    ctx.lineWidth = w;
    ctx.stroke();
    ctx.restore();
  }

  function drawGrid() {
    const a = toWorld(0, view.h), b = toWorld(view.w, 0);
    const step = 50;
    ctx.lineWidth = 1;
    ctx.strokeStyle = '#e3e7ec';
    ctx.beginPath();
    for (let x = Math.ceil(a.x / step) * step; x <= b.x; x += step) {
      const px = Math.round(toCanvas(x, 0).x) + 0.5;
      ctx.moveTo(px, 0); ctx.lineTo(px, view.h);
    }
    for (let y = Math.ceil(a.y / step) * step; y <= b.y; y += step) {
      const py = Math.round(toCanvas(0, y).y) + 0.5;
      ctx.moveTo(0, py); ctx.lineTo(view.w, py);
    }
    ctx.stroke();
    // The base's axes, a little darker.
    const o = toCanvas(S.scene.base.x_mm, S.scene.base.y_mm);
    ctx.strokeStyle = '#cdd3da';
    ctx.beginPath();
    ctx.moveTo(Math.round(o.x) + 0.5, 0); ctx.lineTo(Math.round(o.x) + 0.5, view.h);
    ctx.moveTo(0, Math.round(o.y) + 0.5); ctx.lineTo(view.w, Math.round(o.y) + 0.5);
    ctx.stroke();
  }

  function drawScaleBar() {
    const len = 100 * view.s; // 100 mm
    const x0 = 14, y0 = view.h - 16;
    ctx.fillStyle = 'rgba(255,255,255,0.85)';
    ctx.fillRect(x0 - 6, y0 - 26, len + 12, 34);
    ctx.strokeStyle = '#111';
    ctx.lineWidth = 3;
    ctx.lineCap = 'butt';
    ctx.beginPath();
    ctx.moveTo(x0, y0 - 6); ctx.lineTo(x0, y0); ctx.lineTo(x0 + len, y0); ctx.lineTo(x0 + len, y0 - 6);
    ctx.stroke();
    ctx.fillStyle = '#111';
    ctx.font = '600 13px system-ui, sans-serif';
    ctx.textAlign = 'left';
    ctx.textBaseline = 'bottom';
    ctx.fillText('100 mm', x0, y0 - 7);
  }

  function drawObstacles() {
    ctx.strokeStyle = '#3d4248';
    ctx.lineWidth = Math.max(4, 6 * view.s);
    ctx.lineCap = 'round';
    ctx.lineJoin = 'round';
    for (const line of S.scene.obstacles) {
      if (line.length === 1) { const c = toCanvas(line[0][0], line[0][1]); ctx.fillStyle = '#3d4248'; ctx.fillRect(c.x - 3, c.y - 3, 6, 6); continue; }
      polyline(line);
      ctx.stroke();
    }
  }

  // The region of interest, when the server sends it in a shape we know:
  // a polygon (points), polylines, or a box with x/y min/max (mm).
  function drawRegion() {
    const r = S.scene.region;
    if (!r) return;
    let lines = [];
    if (Array.isArray(r)) {
      if (r.length && isPoint(r[0])) lines = [points(r)];
      else lines = r.map(points).filter((p) => p.length > 1);
    } else if (typeof r === 'object') {
      const g = (k) => num(r[k + '_mm']) ?? num(r[k]);
      const x0 = g('x_min'), x1 = g('x_max'), y0 = g('y_min'), y1 = g('y_max');
      if (Array.isArray(r.points)) lines = [points(r.points)];
      else if (x0 !== null || x1 !== null || y0 !== null || y1 !== null) {
        const big = 1e5;
        const X0 = x0 ?? -big, X1 = x1 ?? big, Y0 = y0 ?? -big, Y1 = y1 ?? big;
        lines = [[[X0, Y0], [X1, Y0], [X1, Y1], [X0, Y1], [X0, Y0]]];
      }
    }
    ctx.save();
    ctx.setLineDash([6, 6]);
    ctx.strokeStyle = '#2c8a6e';
    ctx.lineWidth = 2;
    ctx.fillStyle = 'rgba(44,138,110,0.06)';
    for (const l of lines) {
      if (l.length < 2) continue;
      polyline(l);
      ctx.fill();
      ctx.stroke();
    }
    ctx.restore();
  }

  function drawBase() {
    const b = S.scene.base;
    const c = toCanvas(b.x_mm, b.y_mm);
    const a = deg2rad(b.phi_deg);
    const dx = Math.sin(a), dy = -Math.cos(a); // screen direction of the heading
    const size = 16;
    ctx.beginPath();
    ctx.moveTo(c.x + dx * size, c.y + dy * size);
    ctx.lineTo(c.x - dx * size * 0.5 - dy * size * 0.6, c.y - dy * size * 0.5 + dx * size * 0.6);
    ctx.lineTo(c.x - dx * size * 0.5 + dy * size * 0.6, c.y - dy * size * 0.5 - dx * size * 0.6);
    ctx.closePath();
    ctx.fillStyle = '#2d3238';
    ctx.fill();
    ctx.strokeStyle = '#fff';
    ctx.lineWidth = 1.5;
    ctx.stroke();
  }

  // A pose marker: crosshair and an arrow along the heading.
  function drawPoseMarker(p, color, label) {
    const c = toCanvas(p.x_mm, p.y_mm);
    const a = deg2rad(p.phi_deg);
    const dx = Math.sin(a), dy = -Math.cos(a);
    ctx.save();
    ctx.strokeStyle = color;
    ctx.fillStyle = color;
    ctx.lineWidth = 2.5;
    ctx.lineCap = 'round';
    ctx.beginPath();
    ctx.moveTo(c.x - 16, c.y); ctx.lineTo(c.x + 16, c.y);
    ctx.moveTo(c.x, c.y - 16); ctx.lineTo(c.x, c.y + 16);
    ctx.stroke();
    ctx.beginPath();
    ctx.arc(c.x, c.y, 9, 0, 2 * Math.PI);
    ctx.stroke();
    const len = Math.max(44, 60 * view.s);
    const ex = c.x + dx * len, ey = c.y + dy * len;
    ctx.lineWidth = 3;
    ctx.beginPath();
    ctx.moveTo(c.x, c.y); ctx.lineTo(ex, ey);
    ctx.stroke();
    ctx.beginPath();
    ctx.moveTo(ex + dx * 4, ey + dy * 4);
    ctx.lineTo(ex - dx * 10 - dy * 7, ey - dy * 10 + dx * 7);
    ctx.lineTo(ex - dx * 10 + dy * 7, ey - dy * 10 - dx * 7);
    ctx.closePath();
    ctx.fill();
    if (label) {
      ctx.font = '700 13px system-ui, sans-serif';
      ctx.textAlign = 'left';
      ctx.textBaseline = 'top';
      const tx = c.x + 14, ty = c.y + 12;
      const w = ctx.measureText(label).width;
      ctx.fillStyle = 'rgba(255,255,255,0.9)';
      ctx.fillRect(tx - 3, ty - 2, w + 6, 18);
      ctx.fillStyle = color;
      ctx.fillText(label, tx, ty);
    }
    ctx.restore();
  }

  // The locking bodies: each a line along its side of the body (A on the
  // -x side at the base, B on the +x side), just outside the body's width,
  // from the base to as far along the body as it reaches (locking_mm).
  function drawLockingBodies(body, reach) {
    if (body.length < 2) return;
    const off = S.robot.diameter_mm / 2 + 4;
    ctx.save();
    ctx.lineCap = 'round';
    ctx.strokeStyle = '#8a5a00';
    ctx.lineWidth = Math.max(2, 0.2 * S.robot.diameter_mm * view.s);
    reach.slice(0, 2).forEach((len, k) => {
      if (!(Number.isFinite(len) && len > 0.5)) return;
      const side = k === 0 ? -1 : 1;
      const pts = [];
      let s = 0;
      for (let i = 0; i < body.length; i++) {
        const a = body[Math.max(0, i - 1)], b = body[Math.min(body.length - 1, i + 1)];
        const dx = b[0] - a[0], dy = b[1] - a[1];
        const n = Math.hypot(dx, dy) || 1;
        // The normal to the right of the direction of growth is (dy, -dx).
        if (i > 0) s += Math.hypot(body[i][0] - body[i - 1][0], body[i][1] - body[i - 1][1]);
        pts.push([body[i][0] + side * off * dy / n, body[i][1] - side * off * dx / n]);
        if (s >= len) break;
      }
      if (pts.length > 1) { polyline(pts); ctx.stroke(); }
    });
    ctx.restore();
  }

  // The predicted shape: a translucent band with a dashed centre line.
  function drawPredicted(pts, rgb) {
    if (pts.length < 2) return;
    ctx.save();
    band(pts, 'rgba(' + rgb + ',0.22)', null);
    polyline(pts);
    ctx.setLineDash([9, 7]);
    ctx.strokeStyle = 'rgba(' + rgb + ',0.95)';
    ctx.lineWidth = 2.5;
    ctx.stroke();
    ctx.restore();
  }

  function draw() {
    const d = view.dpr;
    ctx.setTransform(d, 0, 0, d, 0, 0);
    ctx.clearRect(0, 0, view.w, view.h);
    ctx.fillStyle = '#fbfcfd';
    ctx.fillRect(0, 0, view.w, view.h);
    drawGrid();
    drawRegion();
    drawObstacles();

    // The plan's predicted shape; while our run goes on, the shape its
    // current step should end in.
    const p = S.plan;
    const rp = S.run.active && S.runPlan ? S.runPlan : null;
    if (p && p !== rp) drawPredicted(p.body, p.ok ? '122,63,196' : '224,123,0');
    if (rp) {
      const s = rp.steps[S.run.index];
      drawPredicted(s && s.body.length > 1 ? s.body : rp.body, '122,63,196');
    }

    // The base under the body: the body's first centimetres matter more.
    drawBase();

    const t = S.telemetry;
    if (t) {
      // A body the device cannot be sure of is drawn as such: grey, a
      // dashed edge; a locked part that is not held, pale and dashed.
      const unsure = t.certain === false || !S.connected || performance.now() - S.telemetryAt > 1000;
      canvas.dataset.certain = unsure ? 'false' : 'true';
      band(points(t.body), unsure ? '#a9b4c0' : '#2b7bd6', unsure ? '#3f4750' : '#174a85', unsure);
      const held = t.locked_held !== false && !unsure;
      band(points(t.locked), held ? '#d6452b' : '#e6b3a9', '#7e2213', !held);
      drawLockingBodies(points(t.body), Array.isArray(t.locking_mm) ? t.locking_mm : []);
      const r = Math.max(5, Math.min(12, 0.25 * S.robot.diameter_mm * view.s));
      for (const lp of points(t.lock_points)) {
        const c = toCanvas(lp[0], lp[1]);
        ctx.beginPath();
        ctx.arc(c.x, c.y, r, 0, 2 * Math.PI);
        ctx.fillStyle = '#fff';
        ctx.fill();
        ctx.strokeStyle = '#111';
        ctx.lineWidth = 2.5;
        ctx.stroke();
      }
      const tip = pose(t.tip);
      if (tip) {
        const c = toCanvas(tip.x_mm, tip.y_mm);
        ctx.beginPath();
        ctx.arc(c.x, c.y, 6, 0, 2 * Math.PI);
        ctx.fillStyle = unsure ? '#8a6d00' : '#111';
        ctx.fill();
        ctx.strokeStyle = '#fff';
        ctx.lineWidth = 2;
        ctx.stroke();
        if (unsure) {
          ctx.font = '700 13px system-ui, sans-serif';
          ctx.textAlign = 'left';
          ctx.textBaseline = 'middle';
          const label = 'shape uncertain';
          const tw = ctx.measureText(label).width;
          const x = Math.min(view.w - tw - 8, c.x + 14), y = Math.max(12, c.y - 14);
          ctx.fillStyle = 'rgba(255,236,179,0.95)';
          ctx.fillRect(x - 4, y - 10, tw + 8, 20);
          ctx.fillStyle = '#6e3900';
          ctx.fillText(label, x, y);
        }
      }
    }

    if (S.draft) {
      drawPoseMarker({ x_mm: S.draft.x, y_mm: S.draft.y, phi_deg: S.draft.phi }, '#c2187a',
        S.draft.x.toFixed(0) + ', ' + S.draft.y.toFixed(0) + ' mm · ' + S.draft.phi.toFixed(0) + ' deg' +
        (S.draft.dragging ? '' : ' · planning…'));
    } else if (p) {
      if (p.target) drawPoseMarker(p.target, '#c2187a', 'target');
      if (!p.ok && p.nearest) drawPoseMarker(p.nearest, '#b35f00', 'nearest');
    }
    drawScaleBar();

    draws += 1;
    canvas.dataset.draws = String(draws);
  }

  // ------------------------------------------------------------------
  // Plan mode: touch sets the target, drag sets the approach angle
  // ------------------------------------------------------------------

  function setPlanMode(on) {
    S.planMode = on;
    const b = $('btn-plan-mode');
    b.setAttribute('aria-pressed', on ? 'true' : 'false');
    $('view').classList.toggle('plan-mode', on);
    $('plan-hint').hidden = !on;
    if (!on && S.draft && S.draft.dragging) { S.draft = null; scheduleDraw(); }
  }

  let drag = null; // {pointerId, px, py}

  function localPoint(ev) {
    const r = canvas.getBoundingClientRect();
    return { x: ev.clientX - r.left, y: ev.clientY - r.top };
  }

  canvas.addEventListener('pointerdown', (ev) => {
    if (!S.planMode || drag) return;
    ev.preventDefault();
    const q = localPoint(ev);
    const w = toWorld(q.x, q.y);
    drag = { pointerId: ev.pointerId, px: q.x, py: q.y };
    try { canvas.setPointerCapture(ev.pointerId); } catch (e) { /* ignore */ }
    S.draft = { x: w.x, y: w.y, phi: S.planPhi, dragging: true };
    scheduleDraw();
  });

  function dragAngle(ev) {
    const q = localPoint(ev);
    const dx = q.x - drag.px, dy = q.y - drag.py;
    // Shorter than 10 px: keep the previous angle.
    if (Math.hypot(dx, dy) < 10) return null;
    // Screen y is down; world heading is clockwise from +y: (sin, cos).
    let phi = (Math.atan2(dx, -dy) * 180) / Math.PI;
    if (phi <= -180) phi += 360;
    return phi;
  }

  canvas.addEventListener('pointermove', (ev) => {
    if (!drag || ev.pointerId !== drag.pointerId || !S.draft) return;
    const phi = dragAngle(ev);
    S.draft.phi = phi === null ? S.planPhi : phi;
    scheduleDraw();
  });

  canvas.addEventListener('pointerup', (ev) => {
    if (!drag || ev.pointerId !== drag.pointerId || !S.draft) return;
    const phi = dragAngle(ev);
    drag = null;
    if (phi !== null) S.planPhi = phi;
    const d = S.draft;
    d.phi = S.planPhi;
    d.dragging = false;
    const maxLocks = Number($('max-locks').value);
    const id = send({
      type: 'plan',
      x_mm: Math.round(d.x * 10) / 10,
      y_mm: Math.round(d.y * 10) / 10,
      phi_deg: Math.round(d.phi * 10) / 10,
      max_locks: [0, 1, 2].includes(maxLocks) ? maxLocks : 1,
    });
    const st = $('plan-status');
    if (id === null) {
      S.draft = null;
      st.className = 'status-line bad';
      setText(st, 'not connected: plan not sent');
    } else {
      S.planRequestId = id;
      st.className = 'status-line';
      setText(st, 'planning to ' + d.x.toFixed(1) + ', ' + d.y.toFixed(1) + ' mm, ' + d.phi.toFixed(1) + ' deg…');
    }
    scheduleDraw();
  });

  canvas.addEventListener('pointercancel', (ev) => {
    if (!drag || ev.pointerId !== drag.pointerId) return;
    drag = null;
    S.draft = null; // a cancelled touch plans nothing
    scheduleDraw();
  });
  canvas.addEventListener('contextmenu', (ev) => ev.preventDefault());

  // ------------------------------------------------------------------
  // Test hooks and start
  // ------------------------------------------------------------------

  window.vine = {
    get state() { return S.telemetry && typeof S.telemetry.state === 'string' ? S.telemetry.state : null; },
    get role() { return S.role; },
    get lastPlan() { return S.plan ? S.plan.raw : null; },
    get lastTelemetry() { return S.telemetry; },
    toCanvas(x_mm, y_mm) { return toCanvas(x_mm, y_mm); },
  };

  // Link and staleness text age with time, not only with messages.
  setInterval(() => { renderState(); renderLink(); renderTelemetry(); renderDrive(); renderHome(); }, 200);

  buildReels();
  computeView();
  render();
  renderTelemetry();
  draw();
  connect();
})();
