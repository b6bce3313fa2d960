// Live mode: the lobby's /watch stream, taking a robot over /operator/NAME, the states, and the
// commands sent at SEND_HZ while a robot is held (protocol lvca-live/2, docs/live-protocol.md).
// Units: m, rad, s, m/s, rad/s, N.
import { S, $, CHART_SPAN, fmt, now, setInfo, withToken } from "./state.js";
import { setStatus, showError, clearErrors, updateStatus } from "./status.js";
import { renderLobby, renderLobbyStates, setTakeHandler } from "./lobby.js";
import { setupKeys, steer, rumble } from "./input.js";
import { setupTouch } from "./touch.js";
import { logEvent, flushLog, logError, setupLog } from "./log.js";
import { renderCues, renderLate, trackState, showResult } from "./cues.js";
import { allowed } from "./panel.js";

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
  $("done").onclick = (e) => { if (e.detail !== 0) sayDone(); };  // a click, not Enter on a focused button
  $("release").onclick = release;
  // a clicked button lets go of the focus, so that Space (stop) and Enter do not press it again
  for (const id of ["start", "done", "release"]) $(id).addEventListener("click", (e) => e.currentTarget.blur());
  setupKeys();
  setupTouch();
  setupLog();
  setInterval(tick, 1000 / SEND_HZ);
}

function wsURL(path) {
  return (location.protocol === "https:" ? "wss://" : "ws://") + location.host + withToken(path);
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
    if (S.watch !== ws) return;  // closed by this page, on a take
    S.watch = null;
    lost();
    if (!S.op && !S.pending && !S.ended) setTimeout(connectWatch, 1000);  // the server may come back
  };
}

// a socket the page did not close has closed: say so until /watch is back (its welcome)
function lost() {
  if (S.ended) return;
  S.disconnected = true;
  S.own = null;
  S.you = null;
  S.ack = null;
  S.dirty = true;
  renderLobby();
  updateStatus();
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
      $("input").textContent = S.doneSent ? "not sending (done)" : S.ended ? "not sending (the run has ended)" : "";
      if (!S.ended) {  // after the end, the page keeps showing whose robot it was
        if (e.code !== 1000) S.lostRobot = name;  // "take it again" once /watch is back
        lost();
      }
    }
    renderLobby();
    connectWatch();
  };
}

// a last stop, then done: this station sends no more commands (the run ends once every live operator is done)
function sayDone() {
  if (!S.op || S.doneSent) return;
  // the page cannot see which other operators are done, only which live robots another station holds
  const others = S.robots.filter((r) => r.taken && r.name !== S.own && (S.byName[r.name] || {}).live);
  const ask = others.length === 0
    ? `Done ends the run for everyone: no other station drives a live robot now. Stop driving ${S.own} and end the run?`
    : `Done is final: this page stops driving ${S.own} for good, and once the other live operators ` +
      `(${others.map((r) => r.name).join(", ")}) are done too, the run ends for everyone. Say done?`;
  if (!window.confirm(ask)) return;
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
  S.ack = null;
  $("input").textContent = "";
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
    if (S.disconnected && ws === S.watch) {
      S.disconnected = false;
      if (S.lostRobot) showError(`the connection to ${S.lostRobot} was lost; take it again`);
      S.lostRobot = null;
    }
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
      S.ack = null;
      S.disconnected = false;
      S.lastSent = null;
      S.contacts = 0; S.inContact = false; S.minSep = null; S.arrivedAt = null;
      $("result").hidden = true;  // a new trial's robot: the last one's result goes
      for (const el of document.querySelectorAll("#dead-man-s, .dead-man-s")) el.textContent = fmt(S.deadMan, 1);
      clearErrors();
      logEvent("ui", { action: "took", robot: msg.robot });
      if (S.watch) { const w = S.watch; S.watch = null; w.close(1000); }
    }
    if (msg.status) S.status = msg.status;
    renderLobby();
    updateStatus();
  } else if (msg.type === "state") {
    if (ws !== (S.op || S.watch)) return;  // one stream of states at a time
    onState(msg);
  } else if (msg.type === "error") {
    if (logError(msg)) return;
    const field = msg.field ? ` (${msg.field} = ${JSON.stringify(msg.value)})` : "";
    showError(`server: ${msg.message}${field}`);
  } else if (msg.type === "ended") {
    S.ended = msg;
    S.status = "ended";
    renderLobby();
    updateStatus();
    renderCues();
    renderLate();
    showResult(msg);
    S.dirty = true;
    // for the modules that act after a run (the study's questionnaire)
    window.dispatchEvent(new CustomEvent("lvca-ended", { detail: msg }));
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
  const ack = S.you && S.you.ack;
  if (ack && ack.t !== null && (!S.ack || S.ack.seq !== ack.seq)) {
    S.ack = { seq: ack.seq, ms: 1000 * (now() - ack.t) };  // measured once: sent -> this state's arrival
  }
  for (const r of msg.robots) {
    const trail = S.trails[r.name] || (S.trails[r.name] = []);
    const last = trail[trail.length - 1];
    if (msg.status !== "waiting" && (!last || Math.hypot(r.x - last[0], r.y - last[1]) > TRAIL_STEP)) {
      trail.push([r.x, r.y]);
      if (trail.length > TRAIL_MAX) trail.dropped = (trail.dropped || 0) + trail.splice(0, trail.length - TRAIL_MAX).length;
    }
  }
  const sel = msg.robots.find((r) => r.name === S.selected);
  if (sel) {
    S.history.push([msg.t, sel.v_ref, allowed(sel.v_new, sel.v_ref), sel.v]);
    while (S.history.length && S.history[0][0] < msg.t - CHART_SPAN) S.history.shift();
  }
  S.free = msg.robots.filter((r) => S.byName[r.name] && S.byName[r.name].live && !r.taken).map((r) => r.name);
  trackState(msg);
  S.dirty = true;
  renderLobbyStates();
  renderCues();
  updateStatus();
}

// every 1/SEND_HZ s: keys and sticks -> the ramped command, the dead-man, the command sent, the
// rumble; the page's own send gaps (the "sending late" warning) and the research log
function tick() {
  const c = S.cmd;
  if (!c || !S.limits || !S.op) { S.lastTick = null; S.lastSent = null; renderLate(); return; }
  const t = now();
  const dt = S.lastTick ? Math.min(0.1, t - S.lastTick) : 1 / SEND_HZ;
  S.lastTick = t;
  const waiting = S.status === "waiting";
  // before the start the command stays at 0, so that a key held then ramps from 0 at the start
  const { pad, source, dead } = waiting ? { pad: null, source: "keys", dead: false } : steer(c, t, dt);
  if (waiting) { c.v = 0; c.omega = 0; }
  const input = $("input");
  if (S.status === "ended" || S.ended || S.doneSent) {
    input.textContent = `not sending (${S.doneSent ? "done" : "the run has ended"})`;
    S.lastSent = null;
    flushLog(S.op, t);
    renderLate(t);
    return;
  }
  c.seq += 1;
  const msg = { type: "command", v_ref: c.v, omega_ref: c.omega, seq: c.seq, t: t };
  if (S.echo !== null) { msg.echo = S.echo; S.echo = null; }
  send(S.op, msg);
  measureGap(t);
  S.lastSent = t;
  S.dead = dead;
  input.textContent = `sending: your command ${fmt(c.v)} m/s, turn ${fmt(c.omega)} rad/s (${source})` +
    (waiting ? ", held at 0 until the run starts" : dead ? ", nothing held: the robot stops" : "");
  rumble(pad, t);
  flushLog(S.op, t);
  renderLate(t);
}

// the gap (s) since the page's previous command: late past half the dead-man time; each second
// the send rate, the largest gap and the latest measured latency go to the research log
function measureGap(t) {
  const sends = S.sends;
  if (sends.since === null) { sends.since = t; sends.n = 0; sends.maxGap = 0; }
  if (S.lastSent !== null) {
    const gap = t - S.lastSent;
    S.sendGap = gap;
    sends.maxGap = Math.max(sends.maxGap, gap);
    if (gap > S.deadMan / 2) {
      S.late = { at: t, gap_ms: 1000 * gap };
      logEvent("late_sending", { gap_ms: Math.round(1000 * gap), dead_man_ms: Math.round(1000 * S.deadMan) });
    }
  }
  sends.n += 1;
  if (t - sends.since >= 1) {
    logEvent("send_rate", { hz: +(sends.n / (t - sends.since)).toFixed(2), max_gap_ms: Math.round(1000 * sends.maxGap) });
    if (S.ack) logEvent("latency", { ms: Math.round(S.ack.ms), seq: S.ack.seq });
    sends.since = t; sends.n = 0; sends.maxGap = 0;
  }
}
