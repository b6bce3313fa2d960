// LVCA operator station: one page, two modes chosen by GET /api/session.
//   "live": the lobby (robots free or taken, from the /watch WebSocket), taking a robot over
//           /operator/NAME, and driving it from the keyboard or a gamepad (protocol lvca-live/1,
//           docs/live-protocol.md); the force comes back as the gauge and the gamepad's rumble.
//   "view": playback of a run folder from GET /api/run (lvca view DIR).
// Units: m, rad, s, m/s, rad/s, N.
"use strict";

const RAMP_V = 0.5;        // m/s^2, v_ref ramp of the up/down keys
const RAMP_OMEGA = 4.0;    // rad/s^2, omega_ref ramp of the left/right keys (and back to 0)
const DEAD_ZONE = 0.1;     // of a gamepad stick's travel
const SEND_HZ = 50;        // commands per s while a robot is held
const RUMBLE_EVERY = 0.1;  // s between rumble effects
const TRAIL_STEP = 0.01;   // m, a live trail point every this much motion
const TRAIL_MAX = 20000;   // points per live trail
const CHART_SPAN = 10;     // s of the strip chart
const SPEEDS = [0.25, 0.5, 1, 2, 4, 8];
const COLORS = { v_ref: "#555555", v_new: "#d62728", v: "#1f77b4" };

const $ = (id) => document.getElementById(id);
const S = {
  mode: null, info: null, byName: {}, status: "waiting", t: 0, stamp: null,
  robots: [],            // latest robot entries: {name, x, y, theta, v, v_ref, v_new, force, taken}
  own: null,             // the robot this station drives (live)
  selected: null,        // the robot whose bars are shown (own, or clicked)
  limits: null, deadMan: 0.5, you: null,
  trails: {}, history: [], bounds: null,
  watch: null, op: null, pending: null, ended: null, free: [],
  // view mode
  run: null, frame: 0, playing: false, speed: 1,
};

// ---------------------------------------------------------------- start
window.addEventListener("load", async () => {
  setupCanvas();
  let session;
  try {
    session = await getJSON("/api/session");
  } catch (err) {
    setStatus("ended", `cannot reach the server: ${err.message}`);
    return;
  }
  S.mode = session.mode;
  document.body.dataset.mode = S.mode;
  if (S.mode === "view") startView();
  else startLive(session);
});

async function getJSON(url) {
  const r = await fetch(url, { cache: "no-store" });
  const body = await r.json();
  if (!r.ok) throw new Error(body.error || `${url}: HTTP ${r.status}`);
  return body;
}

function setInfo(info) {
  S.info = info;
  S.byName = {};
  for (const r of info.robots) S.byName[r.name] = r;
  S.bounds = null;
}

function setStatus(kind, text) {
  const el = $("status");
  el.textContent = "";
  const span = document.createElement("span");
  span.className = kind;
  span.textContent = text;
  el.appendChild(span);
}

function showError(text) {
  const box = $("errors");
  const line = document.createElement("div");
  line.textContent = text;
  box.prepend(line);
  while (box.children.length > 4) box.lastChild.remove();
}

function fmt(x, digits = 2) {
  return x === null || x === undefined || !isFinite(x) ? "–" : x.toFixed(digits);
}

// ---------------------------------------------------------------- live mode
function startLive(session) {
  $("mode-name").textContent = "operator station";
  setInfo(session.info);
  S.free = session.free || [];
  S.status = session.status || "waiting";
  renderLobby();
  connectWatch();
  const wanted = new URLSearchParams(location.search).get("robot");
  if (wanted) take(wanted);
  $("start").onclick = () => send(S.op || S.watch, { type: "start" });
  $("done").onclick = sayDone;
  $("release").onclick = release;
  setupKeys();
  setInterval(tick, 1000 / SEND_HZ);
  requestAnimationFrame(drawLoop);
}

function wsURL(path) {
  return (location.protocol === "https:" ? "wss://" : "ws://") + location.host + path;
}

function send(ws, msg) {
  if (ws && ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify(msg));
}

function connectWatch() {
  if (S.watch || S.ended) return;
  const ws = new WebSocket(wsURL("/watch"));
  S.watch = ws;
  ws.onmessage = (e) => onMessage(ws, e);
  ws.onclose = () => {
    if (S.watch === ws) S.watch = null;
    if (!S.op && !S.pending && !S.ended) setTimeout(connectWatch, 1000);  // the server may come back
  };
}

function take(name) {
  if (S.op || S.pending || S.ended) return;
  const ws = new WebSocket(wsURL("/operator/" + encodeURIComponent(name)));
  S.pending = ws;
  setStatus(S.status, `taking ${name}...`);
  ws.onmessage = (e) => onMessage(ws, e);
  ws.onclose = (e) => {
    if (S.pending === ws) S.pending = null;
    if (S.op === ws) {
      S.op = null;
      if (!S.ended) {  // after the end, the page keeps showing whose robot it was
        S.own = null;
        S.you = null;
        if (e.code !== 1000) showError(`connection to ${name} lost (code ${e.code}); take it again`);
      }
    }
    renderLobby();
    connectWatch();
  };
}

// a last stop, then done: this station sends no more commands (the run ends once every live operator is done)
function sayDone() {
  if (!S.op || S.doneSent) return;
  S.cmd.v = 0;
  S.cmd.omega = 0;
  S.cmd.seq += 1;
  send(S.op, { type: "command", v_ref: 0, omega_ref: 0, seq: S.cmd.seq, t: now() });
  send(S.op, { type: "done" });
  S.doneSent = true;
  renderLobby();
}

function release() {
  const ws = S.op;
  if (!ws) return;
  S.op = null;
  S.own = null;
  S.you = null;
  connectWatch();
  ws.close(1000);
  renderLobby();
}

function onMessage(ws, e) {
  let msg;
  try {
    msg = JSON.parse(e.data);
  } catch (err) {
    return;
  }
  if (msg.type === "welcome") {
    if (msg.info) setInfo(msg.info);
    if (ws === S.pending && msg.robot) {
      S.pending = null;
      S.op = ws;
      S.own = msg.robot;
      S.selected = msg.robot;
      S.limits = msg.limits;
      S.deadMan = msg.dead_man || 0.5;
      S.cmd = { v: 0, omega: 0, seq: 0, lastInput: -Infinity };
      S.doneSent = false;
      S.history = [];
      if (S.watch) { const w = S.watch; S.watch = null; w.close(1000); }
    }
    if (msg.status) S.status = msg.status;
    renderLobby();
  } else if (msg.type === "state") {
    if (ws !== (S.op || S.watch)) return;  // one stream of states at a time
    onState(msg);
  } else if (msg.type === "error") {
    const field = msg.field ? ` (${msg.field} = ${JSON.stringify(msg.value)})` : "";
    showError(`server: ${msg.message}${field}`);
  } else if (msg.type === "ended") {
    S.ended = msg;
    S.status = "ended";
    renderLobby();
    updateStatus();
  }
}

function onState(msg) {
  S.status = msg.status;
  S.t = msg.t;
  S.stamp = msg.stamp;
  S.robots = msg.robots;
  S.you = msg.you || null;
  for (const r of msg.robots) {
    const trail = S.trails[r.name] || (S.trails[r.name] = []);
    const last = trail[trail.length - 1];
    if (msg.status !== "waiting" && (!last || Math.hypot(r.x - last[0], r.y - last[1]) > TRAIL_STEP)) {
      trail.push([r.x, r.y]);
      if (trail.length > TRAIL_MAX) trail.splice(0, trail.length - TRAIL_MAX);
    }
  }
  const sel = msg.robots.find((r) => r.name === S.selected);
  if (sel) {
    S.history.push([msg.t, sel.v_ref, sel.v_new, sel.v]);
    while (S.history.length && S.history[0][0] < msg.t - CHART_SPAN) S.history.shift();
  }
  S.free = msg.robots.filter((r) => S.byName[r.name] && S.byName[r.name].live && !r.taken).map((r) => r.name);
  S.dirty = true;
  renderLobbyStates();
  updateStatus();
}

function updateStatus() {
  const T = S.info ? S.info.t_end : 0;
  if (S.mode === "view") {
    const run = S.run;
    const st = run.summary ? run.summary.status : "no summary yet";
    setStatus(st === "running" ? "running" : (st === "completed" ? "done" : "ended"),
      `playback of ${S.info.scenario}: t = ${fmt(run.times[S.frame])} s of ${fmt(run.times[run.times.length - 1])} s, ` +
      `run ${st}`);
    return;
  }
  if (S.ended) {
    setStatus("ended", `ended (${S.ended.reason}) at t = ${fmt(S.t)} s; run folder ${S.ended.folder}`);
  } else if (S.status === "waiting") {
    const live = S.info.robots.filter((r) => r.live).length;
    setStatus("waiting", `waiting: ${live - S.free.length} of ${live} live robot(s) taken; ` +
      "the run starts when all are, or on Start");
  } else {
    const you = S.you;
    const ack = you && you.ack && you.ack.t !== null
      ? `, command #${you.ack.seq} acknowledged ${fmt(1000 * (now() - you.ack.t), 0)} ms after sending` : "";
    const who = S.own ? `driving ${S.own} (${you ? you.status : "..."})` : "watching";
    setStatus(S.status, `${S.status}: t = ${fmt(S.t)} s of ${fmt(T, 1)} s, ${who}${ack}`);
  }
}

// the lobby: one line per robot; a free live robot can be taken, any robot can be watched
function renderLobby() {
  const ul = $("robots");
  ul.textContent = "";
  for (const r of S.info.robots) {
    const li = document.createElement("li");
    li.dataset.robot = r.name;
    const sw = document.createElement("span");
    sw.className = "swatch";
    sw.style.background = r.color;
    const name = document.createElement("span");
    name.className = "robot-name";
    name.textContent = r.name;
    const state = document.createElement("span");
    state.className = "state";
    li.append(sw, name, state);
    if (S.mode === "live" && r.live) {
      const b = document.createElement("button");
      b.type = "button";
      b.textContent = "Take";
      b.onclick = (ev) => { ev.stopPropagation(); take(r.name); };
      li.appendChild(b);
    }
    li.onclick = () => { S.selected = r.name; S.history = []; renderLobbyStates(); S.dirty = true; };
    ul.appendChild(li);
  }
  const held = !!S.op;
  $("done").hidden = !held;
  $("done").disabled = !!S.doneSent;
  $("release").hidden = !held;
  $("start").hidden = S.mode !== "live";
  renderLobbyStates();
}

function renderLobbyStates() {
  const taken = {};
  for (const r of S.robots) taken[r.name] = r.taken;
  for (const li of $("robots").children) {
    const name = li.dataset.robot;
    const r = S.byName[name];
    const state = li.querySelector(".state");
    const button = li.querySelector("button");
    let text, cls = "state";
    if (S.mode === "view") text = r.live ? "live" : "modelled";
    else if (name === S.own) { text = "yours"; cls += " yours"; }
    else if (!r.live) text = "modelled";
    else if (S.free.includes(name) && !taken[name]) { text = "free"; cls += " free"; }
    else text = "taken";
    state.textContent = text;
    state.className = cls;
    if (button) {
      button.hidden = text !== "free";
      button.disabled = !!(S.op || S.pending || S.ended);
    }
    li.classList.toggle("selected", name === S.selected);
  }
  $("start").disabled = S.status !== "waiting" || !!S.ended;
}

// ---------------------------------------------------------------- input
const KEYS = {
  ArrowUp: "up", KeyW: "up", ArrowDown: "down", KeyS: "down",
  ArrowLeft: "left", KeyA: "left", ArrowRight: "right", KeyD: "right", Space: "stop",
};
const held = new Set();

function setupKeys() {
  window.addEventListener("keydown", (e) => {
    const k = KEYS[e.code];
    if (!k || e.target.tagName === "INPUT" || e.target.tagName === "SELECT") return;
    e.preventDefault();  // arrows and Space would scroll the page
    if (k === "stop") { if (S.cmd) { S.cmd.v = 0; S.cmd.omega = 0; S.cmd.lastInput = now(); } return; }
    held.add(k);
  });
  window.addEventListener("keyup", (e) => { const k = KEYS[e.code]; if (k) held.delete(k); });
  window.addEventListener("blur", () => held.clear());  // a key released in another window
}

function now() { return performance.now() / 1000; }

function stick(a) {
  if (!isFinite(a) || Math.abs(a) < DEAD_ZONE) return 0;
  return Math.sign(a) * Math.min(1, (Math.abs(a) - DEAD_ZONE) / (1 - DEAD_ZONE));
}

function gamepad() {
  const pads = navigator.getGamepads ? navigator.getGamepads() : [];
  for (const p of pads) if (p && p.connected && p.axes.length >= 4) return p;
  return null;
}

function towards(x, target, step) {
  return x < target ? Math.min(target, x + step) : Math.max(target, x - step);
}

// every 1/SEND_HZ s: keys and sticks -> the ramped command, the dead-man, the command sent, the rumble
function tick() {
  const c = S.cmd;
  if (!c || !S.limits || !S.op) { S.lastTick = null; return; }
  const t = now();
  const dt = S.lastTick ? Math.min(0.1, t - S.lastTick) : 1 / SEND_HZ;
  S.lastTick = t;
  const vMax = S.limits.v_max, wMax = S.limits.omega_max;
  const pad = gamepad();
  const ly = pad ? stick(pad.axes[1]) : 0, rx = pad ? stick(pad.axes[2]) : 0;
  let source = "keys";
  if (ly !== 0 || rx !== 0) {
    c.v = -ly * vMax;  // stick forward is negative
    c.omega = -rx * wMax;  // stick right turns right: omega < 0
    c.lastInput = t;
    source = "gamepad";
  } else {
    const up = held.has("up"), down = held.has("down"), left = held.has("left"), right = held.has("right");
    if (up && !down) c.v = Math.min(vMax, c.v + RAMP_V * dt);
    if (down && !up) c.v = Math.max(-vMax, c.v - RAMP_V * dt);
    const wTarget = left === right ? 0 : (left ? wMax : -wMax);
    c.omega = towards(c.omega, wTarget, RAMP_OMEGA * dt);
    if (up || down || left || right) c.lastInput = t;
  }
  const dead = t - c.lastInput > S.deadMan;
  if (dead) { c.v = 0; c.omega = towards(c.omega, 0, RAMP_OMEGA * dt); }
  if (S.status !== "ended" && !S.ended && !S.doneSent) {
    c.seq += 1;
    const msg = { type: "command", v_ref: c.v, omega_ref: c.omega, seq: c.seq, t: t };
    if (S.stamp !== null) msg.echo = S.stamp;
    send(S.op, msg);
  }
  $("input").textContent = `sent v_ref ${fmt(c.v)} m/s, ω_ref ${fmt(c.omega)} rad/s (${source})` +
    (S.doneSent ? ", done: no more commands" : dead ? ", dead-man: no input" : "");
  rumble(pad, t);
}

function rumble(pad, t) {
  const act = pad && pad.vibrationActuator;
  if (!act || !S.you || !S.limits || !(S.limits.f_max > 0)) return;
  const m = Math.min(1, Math.abs(S.you.force) / S.limits.f_max);
  if (t - (S.lastRumble || 0) < RUMBLE_EVERY || (m === 0 && S.lastMagnitude === 0)) return;
  S.lastRumble = t;
  S.lastMagnitude = m;
  act.playEffect("dual-rumble", { startDelay: 0, duration: 1000 * RUMBLE_EVERY * 1.5, strongMagnitude: m,
    weakMagnitude: m }).catch(() => {});
}

// ---------------------------------------------------------------- view mode
async function startView() {
  $("mode-name").textContent = "playback";
  $("playback").hidden = false;
  $("help-live").hidden = true;
  $("help-view").hidden = false;
  let run;
  try {
    run = await getJSON("/api/run");
  } catch (err) {
    setStatus("ended", err.message);
    return;
  }
  S.run = run;
  setInfo(run.info);
  const wanted = new URLSearchParams(location.search).get("robot");
  S.selected = wanted && S.byName[wanted] ? wanted : (run.info.robots.find((r) => r.live) || run.info.robots[0] || {}).name;
  renderLobby();
  const slider = $("time");
  slider.max = run.times.length - 1;
  slider.oninput = () => { S.playing = false; showFrame(+slider.value); };
  $("play").onclick = togglePlay;
  $("speed").onchange = () => { S.speed = +$("speed").value; };
  window.addEventListener("keydown", (e) => {
    if (e.target.tagName === "SELECT") return;
    if (e.code === "Space" || e.code === "KeyP") { e.preventDefault(); togglePlay(); }
    else if (e.code === "ArrowLeft" || e.code === "ArrowRight") {
      if (e.target.tagName === "INPUT") return;  // the slider moves itself
      e.preventDefault();
      S.playing = false;
      showFrame(S.frame + (e.code === "ArrowLeft" ? -1 : 1));
    } else if (e.code === "BracketLeft" || e.code === "BracketRight") {
      const i = SPEEDS.indexOf(S.speed) + (e.code === "BracketLeft" ? -1 : 1);
      S.speed = SPEEDS[Math.max(0, Math.min(SPEEDS.length - 1, i))];
      $("speed").value = String(S.speed);
    }
  });
  showFrame(0);
  requestAnimationFrame(drawLoop);
}

function togglePlay() {
  const run = S.run;
  if (!S.playing && S.frame >= run.times.length - 1) showFrame(0);  // from the start again
  S.playing = !S.playing;
  S.simT = run.times[S.frame];
  S.wall = null;
  $("play").innerHTML = S.playing ? "&#10074;&#10074;" : "&#9654;";
}

// the frame at or before simulated time t (s)
function frameAt(t) {
  const times = S.run.times;
  let lo = 0, hi = times.length - 1;
  while (lo < hi) {
    const mid = (lo + hi + 1) >> 1;
    if (times[mid] <= t) lo = mid; else hi = mid - 1;
  }
  return lo;
}

function showFrame(i) {
  const run = S.run;
  S.frame = Math.max(0, Math.min(run.times.length - 1, i));
  $("time").value = S.frame;
  $("time-label").textContent = `${fmt(run.times[S.frame])} s`;
  S.t = run.times[S.frame];
  S.robots = run.info.robots.map((r) => {
    const d = run.robots[r.name];
    const at = (k) => (d[k] ? d[k][S.frame] : null);
    return { name: r.name, x: at("x"), y: at("y"), theta: at("theta"), v: at("v"), v_ref: at("v_ref"),
      v_new: at("v_new"), force: at("force") };
  });
  S.dirty = true;
  updateStatus();
}

function playStep(wall) {
  if (!S.playing) return;
  if (S.wall !== null) S.simT += (wall - S.wall) / 1000 * S.speed;
  S.wall = wall;
  const last = S.run.times.length - 1;
  const i = frameAt(S.simT);
  if (i !== S.frame) showFrame(i);
  if (i >= last) togglePlay();
}

// ---------------------------------------------------------------- drawing
function setupCanvas() {
  const fit = () => { S.dirty = true; };
  new ResizeObserver(fit).observe($("arena"));
  new ResizeObserver(fit).observe($("gauge"));
}

function drawLoop(wall) {
  if (S.mode === "view") playStep(wall);
  if (S.dirty && S.info) {
    S.dirty = false;
    drawArena();
    drawBars();
    drawGauge();
    drawChart();
  }
  requestAnimationFrame(drawLoop);
}

// a canvas sized to its CSS box at the screen's pixel density; returns [ctx, width, height] in CSS px
function prepare(canvas) {
  const dpr = window.devicePixelRatio || 1;
  const w = canvas.clientWidth, h = canvas.clientHeight;
  if (canvas.width !== Math.round(w * dpr) || canvas.height !== Math.round(h * dpr)) {
    canvas.width = Math.round(w * dpr);
    canvas.height = Math.round(h * dpr);
  }
  const ctx = canvas.getContext("2d");
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.clearRect(0, 0, w, h);
  return [ctx, w, h];
}

// the world box (m) the arena shows: the arena, or every start, goal, obstacle and (playback) path
function worldBounds() {
  const b = [Infinity, -Infinity, Infinity, -Infinity];
  const add = (x, y, r = 0) => {
    if (x === null || y === null || !isFinite(x) || !isFinite(y)) return;
    b[0] = Math.min(b[0], x - r); b[1] = Math.max(b[1], x + r);
    b[2] = Math.min(b[2], y - r); b[3] = Math.max(b[3], y + r);
  };
  const world = S.info.world || {};
  if (world.arena) {
    add(world.arena.x[0], world.arena.y[0]);
    add(world.arena.x[1], world.arena.y[1]);
  } else {
    for (const s of world.shapes || []) for (const p of s.points) add(p[0], p[1], s.radius || 0);
    for (const r of S.info.robots) if (r.goal) add(r.goal[0], r.goal[1], r.safety_radius);
    if (S.run) {
      for (const r of S.info.robots) {
        const d = S.run.robots[r.name];
        if (!d || !d.x) continue;
        for (let i = 0; i < d.x.length; i++) add(d.x[i], d.y[i], r.safety_radius);
      }
    }
  }
  for (const r of S.robots) add(r.x, r.y, (S.byName[r.name] || {}).safety_radius || 0);
  if (!isFinite(b[0])) return [-5, 5, -5, 5];
  const m = 0.05 * Math.max(b[1] - b[0], b[3] - b[2], 1);
  return [b[0] - m, b[1] + m, b[2] - m, b[3] + m];
}

function niceStep(span, count) {
  const raw = span / count, p = Math.pow(10, Math.floor(Math.log10(raw)));
  for (const f of [1, 2, 5, 10]) if (f * p >= raw) return f * p;
  return 10 * p;
}

function drawArena() {
  const [ctx, W, H] = prepare($("arena"));
  // the box only grows (a live robot leaving it), so the picture does not jump
  const nb = worldBounds();
  const ob = S.bounds;
  S.bounds = ob ? [Math.min(ob[0], nb[0]), Math.max(ob[1], nb[1]), Math.min(ob[2], nb[2]), Math.max(ob[3], nb[3])] : nb;
  const [x0, x1, y0, y1] = S.bounds;
  const padL = 52, padR = 14, padT = 14, padB = 40;
  const k = Math.min((W - padL - padR) / (x1 - x0), (H - padT - padB) / (y1 - y0));
  if (!(k > 0)) return;
  const ox = padL + ((W - padL - padR) - k * (x1 - x0)) / 2, oy = padT + ((H - padT - padB) - k * (y1 - y0)) / 2;
  const X = (x) => ox + k * (x - x0), Y = (y) => oy + k * (y1 - y);

  // grid and axes in m
  const step = niceStep(Math.max(x1 - x0, y1 - y0), 8);
  ctx.font = "12px system-ui, sans-serif";
  ctx.fillStyle = "#444";
  ctx.strokeStyle = "#e6e6e6";
  ctx.lineWidth = 1;
  ctx.textAlign = "center";
  ctx.textBaseline = "top";
  for (let x = Math.ceil(x0 / step) * step; x <= x1 + 1e-9; x += step) {
    ctx.beginPath(); ctx.moveTo(X(x), Y(y0)); ctx.lineTo(X(x), Y(y1)); ctx.stroke();
    ctx.fillText(label(x, step), X(x), Y(y0) + 4);
  }
  ctx.textAlign = "right";
  ctx.textBaseline = "middle";
  for (let y = Math.ceil(y0 / step) * step; y <= y1 + 1e-9; y += step) {
    ctx.beginPath(); ctx.moveTo(X(x0), Y(y)); ctx.lineTo(X(x1), Y(y)); ctx.stroke();
    ctx.fillText(label(y, step), X(x0) - 5, Y(y));
  }
  ctx.strokeStyle = "#999";
  ctx.strokeRect(X(x0), Y(y1), k * (x1 - x0), k * (y1 - y0));
  ctx.textAlign = "center";
  ctx.textBaseline = "top";
  ctx.fillText("x (m)", X((x0 + x1) / 2), Y(y0) + 20);
  ctx.save();
  ctx.translate(14, Y((y0 + y1) / 2));
  ctx.rotate(-Math.PI / 2);
  ctx.fillText("y (m)", 0, -6);
  ctx.restore();

  // obstacles grey, walls thick and dark (as the run's figures draw them)
  for (const s of (S.info.world || {}).shapes || []) {
    ctx.beginPath();
    if (s.kind === "circle") {
      ctx.arc(X(s.points[0][0]), Y(s.points[0][1]), k * s.radius, 0, 2 * Math.PI);
      ctx.fillStyle = "#b8b8b8"; ctx.strokeStyle = "#595959"; ctx.lineWidth = 1;
      ctx.fill(); ctx.stroke();
    } else if (s.kind === "polygon") {
      s.points.forEach((p, i) => (i ? ctx.lineTo(X(p[0]), Y(p[1])) : ctx.moveTo(X(p[0]), Y(p[1]))));
      ctx.closePath();
      ctx.fillStyle = "#b8b8b8"; ctx.strokeStyle = "#595959"; ctx.lineWidth = 1;
      ctx.fill(); ctx.stroke();
    } else {
      const [a, b] = s.points;
      ctx.moveTo(X(a[0]), Y(a[1])); ctx.lineTo(X(b[0]), Y(b[1]));
      ctx.strokeStyle = s.kind === "wall" ? "#262626" : "#595959";
      ctx.lineWidth = s.kind === "wall" ? 5 : 3.5;
      ctx.lineCap = "round";
      ctx.stroke();
      ctx.lineCap = "butt";
    }
  }

  // trails
  ctx.lineWidth = 1.5;
  for (const r of S.info.robots) {
    ctx.strokeStyle = r.color;
    ctx.globalAlpha = 0.8;
    ctx.beginPath();
    if (S.run) {
      const d = S.run.robots[r.name];
      if (d && d.x) for (let i = 0; i <= S.frame; i++) {
        if (d.x[i] === null) continue;
        i ? ctx.lineTo(X(d.x[i]), Y(d.y[i])) : ctx.moveTo(X(d.x[i]), Y(d.y[i]));
      }
    } else {
      (S.trails[r.name] || []).forEach((p, i) => (i ? ctx.lineTo(X(p[0]), Y(p[1])) : ctx.moveTo(X(p[0]), Y(p[1]))));
    }
    ctx.stroke();
    ctx.globalAlpha = 1;
  }

  // goals as crosses
  for (const r of S.info.robots) {
    if (!r.goal) continue;
    const gx = X(r.goal[0]), gy = Y(r.goal[1]), c = r.name === S.own ? 9 : 6;
    ctx.strokeStyle = r.color;
    ctx.lineWidth = r.name === S.own ? 3 : 2;
    ctx.beginPath();
    ctx.moveTo(gx - c, gy - c); ctx.lineTo(gx + c, gy + c);
    ctx.moveTo(gx - c, gy + c); ctx.lineTo(gx + c, gy - c);
    ctx.stroke();
  }

  // robots: footprint disc, dashed safety disc, heading, name; the own robot ringed in black
  for (const s of S.robots) {
    const r = S.byName[s.name];
    if (!r || s.x === null || s.y === null) continue;
    const cx = X(s.x), cy = Y(s.y), fr = k * (s.footprint_radius || r.footprint_radius);
    const mine = s.name === S.own || (S.mode === "view" && s.name === S.selected);
    ctx.setLineDash([6, 4]);
    ctx.strokeStyle = r.color;
    ctx.lineWidth = 1.2;
    ctx.beginPath(); ctx.arc(cx, cy, k * r.safety_radius, 0, 2 * Math.PI); ctx.stroke();
    ctx.setLineDash([]);
    ctx.globalAlpha = 0.45;
    ctx.fillStyle = r.color;
    ctx.beginPath(); ctx.arc(cx, cy, fr, 0, 2 * Math.PI); ctx.fill();
    ctx.globalAlpha = 1;
    ctx.lineWidth = mine ? 3 : 1.2;
    ctx.strokeStyle = mine ? "#000" : r.color;
    ctx.stroke();
    if (s.theta !== null) {
      ctx.beginPath();
      ctx.moveTo(cx, cy);
      ctx.lineTo(cx + 1.3 * fr * Math.cos(s.theta), cy - 1.3 * fr * Math.sin(s.theta));
      ctx.strokeStyle = "#000";
      ctx.lineWidth = mine ? 3 : 2;
      ctx.stroke();
    }
    ctx.font = mine ? "bold 13px system-ui, sans-serif" : "12px system-ui, sans-serif";
    ctx.fillStyle = "#111";
    ctx.textAlign = "center";
    ctx.textBaseline = "bottom";
    ctx.fillText(s.name + (mine && S.own ? " (you)" : ""), cx, cy - Math.max(fr, k * r.safety_radius) - 2);
  }
}

function label(v, step) {
  const d = step >= 1 ? 0 : Math.min(3, Math.ceil(-Math.log10(step)));
  return (Math.abs(v) < step / 1e6 ? 0 : v).toFixed(d);
}

function selectedEntry() {
  return S.robots.find((r) => r.name === S.selected) || null;
}

function vMaxOf(name) {
  if (name === S.own && S.limits) return S.limits.v_max;
  return (S.byName[name] || {}).v_max || 1;
}

function fMaxOf(name) {
  if (name === S.own && S.limits && S.limits.f_max > 0) return S.limits.f_max;
  const r = S.byName[name] || {};
  return (S.info.filter.k_v * r.v_max) || 1;
}

function drawBars() {
  const r = selectedEntry();
  $("own-title").textContent = !S.selected ? (S.mode === "live" ? "Take a free robot to drive it" : "No robot selected")
    : `${S.selected}${S.selected === S.own ? " (yours)" : ""}`;
  const vMax = S.selected ? vMaxOf(S.selected) : 1;
  $("scale-min").textContent = `−${fmt(vMax)}`;
  $("scale-max").textContent = `+${fmt(vMax)}`;
  for (const key of ["v_ref", "v_new", "v"]) {
    const bar = $("bar-" + key);
    const v = r ? r[key] : null;
    const fill = bar.querySelector(".fill");
    const frac = v === null || !isFinite(v) ? 0 : Math.max(-1, Math.min(1, v / vMax));
    fill.style.left = (50 + Math.min(0, frac) * 50) + "%";
    fill.style.width = (Math.abs(frac) * 50) + "%";
    bar.querySelector(".value").textContent = `${fmt(v)} m/s`;
  }
  const mark = $("bar-v_ref").querySelector(".mark");
  if (S.cmd && S.own && S.own === S.selected) {
    mark.style.display = "block";
    mark.style.left = (50 + 50 * Math.max(-1, Math.min(1, S.cmd.v / vMax))) + "%";
  } else {
    mark.style.display = "none";
  }
}

// the force as a dial: 0 up, -f_max to the left (the filter cuts forward motion: f < 0), +f_max right
function drawGauge() {
  const [ctx, W, H] = prepare($("gauge"));
  const r = selectedEntry();
  const fMax = S.selected ? fMaxOf(S.selected) : 1;
  const f = r && r.force !== null ? r.force : 0;
  const cx = W / 2, cy = H - 36, R = Math.min(W / 2 - 40, cy - 26);
  const ang = (x) => -Math.PI / 2 + (Math.PI / 2) * Math.max(-1, Math.min(1, x / fMax));
  ctx.lineWidth = 12;
  ctx.strokeStyle = "#e6e6e6";
  ctx.beginPath(); ctx.arc(cx, cy, R, Math.PI, 2 * Math.PI); ctx.stroke();
  const m = Math.min(1, Math.abs(f) / fMax);
  ctx.strokeStyle = `hsl(${120 * (1 - m)}, 75%, 45%)`;
  ctx.beginPath();
  if (f < 0) ctx.arc(cx, cy, R, ang(f), -Math.PI / 2); else ctx.arc(cx, cy, R, -Math.PI / 2, ang(f));
  ctx.stroke();
  ctx.strokeStyle = "#222";
  ctx.lineWidth = 2.5;
  ctx.beginPath();
  ctx.moveTo(cx, cy);
  ctx.lineTo(cx + (R - 2) * Math.cos(ang(f)), cy + (R - 2) * Math.sin(ang(f)));
  ctx.stroke();
  ctx.fillStyle = "#222";
  ctx.beginPath(); ctx.arc(cx, cy, 4, 0, 2 * Math.PI); ctx.fill();
  ctx.font = "11px system-ui, sans-serif";
  ctx.fillStyle = "#555";
  ctx.textBaseline = "top";
  ctx.textAlign = "center";
  ctx.fillText(`−${fmt(fMax, 1)}`, cx - R, cy + 8);
  ctx.fillText(`+${fmt(fMax, 1)}`, cx + R, cy + 8);
  ctx.fillText("0 N", cx, cy - R - 20);
  ctx.font = "13px system-ui, sans-serif";
  ctx.fillStyle = "#222";
  ctx.fillText(`force f = ${fmt(f)} N,  |f|/f_max = ${fmt(m)}`, cx, cy + 22);
}

// the last CHART_SPAN s of v_ref, v_new and v of the shown robot
function drawChart() {
  const [ctx, W, H] = prepare($("chart"));
  let rows;
  if (S.run && S.selected) {
    const d = S.run.robots[S.selected];
    const t = S.run.times;
    rows = [];
    const lo = frameAt(t[S.frame] - CHART_SPAN);
    for (let i = lo; i <= S.frame; i++) rows.push([t[i], d.v_ref[i], d.v_new[i], d.v[i]]);
  } else {
    rows = S.history;
  }
  const vMax = S.selected ? vMaxOf(S.selected) : 1;
  const left = 34, right = W - 6, top = 6, bottom = H - 18;
  const tEnd = rows.length ? rows[rows.length - 1][0] : 0;
  const tLeft = rows.length ? Math.max(rows[0][0], tEnd - CHART_SPAN) : 0;  // the first 10 s fill from the left
  const T = (t) => left + (t - tLeft) / CHART_SPAN * (right - left);
  const V = (v) => top + (1 - (v + vMax) / (2 * vMax)) * (bottom - top);
  ctx.strokeStyle = "#ccc";
  ctx.lineWidth = 1;
  ctx.strokeRect(left, top, right - left, bottom - top);
  ctx.beginPath(); ctx.moveTo(left, V(0)); ctx.lineTo(right, V(0)); ctx.stroke();
  ctx.font = "10px system-ui, sans-serif";
  ctx.fillStyle = "#666";
  ctx.textAlign = "right";
  ctx.textBaseline = "middle";
  ctx.fillText(fmt(vMax, 1), left - 3, V(vMax));
  ctx.fillText("0", left - 3, V(0));
  ctx.fillText(fmt(-vMax, 1), left - 3, V(-vMax));
  ctx.textAlign = "left";
  ctx.textBaseline = "top";
  ctx.fillText(`last ${CHART_SPAN} s (m/s)`, left, bottom + 3);
  let lx = right;
  ctx.textAlign = "right";
  for (const [j, key] of [[3, "v"], [2, "v_new"], [1, "v_ref"]]) {
    ctx.strokeStyle = COLORS[key];
    ctx.lineWidth = key === "v_ref" ? 2 : 1.5;
    ctx.setLineDash(key === "v_ref" ? [5, 3] : []);
    ctx.beginPath();
    let first = true;
    for (const row of rows) {
      if (row[j] === null || row[j] === undefined) continue;
      const x = T(row[0]), y = V(Math.max(-vMax, Math.min(vMax, row[j])));
      first ? ctx.moveTo(x, y) : ctx.lineTo(x, y);
      first = false;
    }
    ctx.stroke();
    ctx.setLineDash([]);
    ctx.fillStyle = COLORS[key];
    ctx.fillText(key, lx, bottom + 3);
    lx -= ctx.measureText(key).width + 12;
  }
}
