// Live mode: the lobby's /watch stream, taking a robot over /operator/NAME, the states, and the
// commands sent at SEND_HZ while a robot is held (protocol lvca-live/1, docs/live-protocol.md).
// Units: m, rad, s, m/s, rad/s, N.
import { S, $, CHART_SPAN, fmt, now, setInfo } from "./state.js";
import { setStatus, showError, updateStatus } from "./status.js";
import { renderLobby, renderLobbyStates, setTakeHandler } from "./lobby.js";
import { setupKeys, steer, rumble } from "./input.js";

const SEND_HZ = 50;        // commands per s while a robot is held
const TRAIL_STEP = 0.01;   // m, a live trail point every this much motion
const TRAIL_MAX = 20000;   // points per live trail

export function startLive(session) {
  $("mode-name").textContent = "operator station";
  setInfo(session.info);
  S.free = session.free || [];
  S.status = session.status || "waiting";
  setTakeHandler(take);
  renderLobby();
  connectWatch();
  const wanted = new URLSearchParams(location.search).get("robot");
  if (wanted) take(wanted);
  $("start").onclick = () => send(S.op || S.watch, { type: "start" });
  $("done").onclick = sayDone;
  $("release").onclick = release;
  setupKeys();
  setInterval(tick, 1000 / SEND_HZ);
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
      S.echo = null;  // a state of the watch stream, received before the take, is no round trip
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
  // the round trip counts from a state's publication: echo each stamp once, and none of the run's
  // wait (the server resends an old state, same stamp, while the run waits or is stuck)
  if (msg.status === "running" && msg.stamp !== S.stamp) S.echo = msg.stamp;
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

// every 1/SEND_HZ s: keys and sticks -> the ramped command, the dead-man, the command sent, the rumble
function tick() {
  const c = S.cmd;
  if (!c || !S.limits || !S.op) { S.lastTick = null; return; }
  const t = now();
  const dt = S.lastTick ? Math.min(0.1, t - S.lastTick) : 1 / SEND_HZ;
  S.lastTick = t;
  const { pad, source, dead } = steer(c, t, dt);
  if (S.status !== "ended" && !S.ended && !S.doneSent) {
    c.seq += 1;
    const msg = { type: "command", v_ref: c.v, omega_ref: c.omega, seq: c.seq, t: t };
    if (S.echo !== null) { msg.echo = S.echo; S.echo = null; }
    send(S.op, msg);
  }
  $("input").textContent = `sent v_ref ${fmt(c.v)} m/s, ω_ref ${fmt(c.omega)} rad/s (${source})` +
    (S.doneSent ? ", done: no more commands" : dead ? ", dead-man: no input" : "");
  rumble(pad, t);
}
