// The operator's input: keyboard (arrows + WASD, Space), gamepad sticks with a dead zone, the ramps,
// the dead-man rule, and the gamepad's rumble. Units: m/s, rad/s, s.
import { S, now } from "./state.js";
import { logEvent } from "./log.js";

const RAMP_V = 0.5;        // m/s^2, v_ref ramp of the up/down keys
const RAMP_OMEGA = 4.0;    // rad/s^2, omega_ref ramp of the left/right keys (and back to 0)
const DEAD_ZONE = 0.1;     // of a gamepad stick's travel
const RUMBLE_EVERY = 0.1;  // s between rumble effects

const KEYS = {
  ArrowUp: "up", KeyW: "up", ArrowDown: "down", KeyS: "down",
  ArrowLeft: "left", KeyA: "left", ArrowRight: "right", KeyD: "right", Space: "stop",
};
const held = new Set();     // keyboard keys held now
const touched = new Set();  // touch buttons held now (touch.js)

export function setupKeys() {
  window.addEventListener("keydown", (e) => {
    const k = KEYS[e.code];
    if (!k || e.target.tagName === "INPUT" || e.target.tagName === "SELECT" || e.target.tagName === "TEXTAREA") return;
    e.preventDefault();  // arrows and Space would scroll the page
    if (!e.repeat) logEvent("key", { code: e.code, action: "down" });
    press(k, "keys");
  });
  window.addEventListener("keyup", (e) => {
    const k = KEYS[e.code];
    if (!k) return;
    logEvent("key", { code: e.code, action: "up" });
    unpress(k, "keys");
  });
  window.addEventListener("blur", () => held.clear());  // a key released in another window
}

// a key or touch button ("up", "down", "left", "right", "stop") goes down / up
export function press(k, source) {
  if (k === "stop") { if (S.cmd) { S.cmd.v = 0; S.cmd.omega = 0; S.cmd.lastInput = now(); } return; }
  (source === "touch" ? touched : held).add(k);
}

export function unpress(k, source) {
  (source === "touch" ? touched : held).delete(k);
}

// whether a key or a touch button is held now (a stick out of its dead zone counts in steer)
export function anyHeld() {
  return held.size > 0 || touched.size > 0;
}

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

// keys and sticks at wall time t (s), dt (s) after the last call -> the ramped command c (c.v, c.omega),
// then the dead-man; returns {pad, source, dead}
export function steer(c, t, dt) {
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
    const has = (k) => held.has(k) || touched.has(k);
    const up = has("up"), down = has("down"), left = has("left"), right = has("right");
    if (touched.size) source = "touch";
    if (up && !down) c.v = Math.min(vMax, c.v + RAMP_V * dt);
    if (down && !up) c.v = Math.max(-vMax, c.v - RAMP_V * dt);
    const wTarget = left === right ? 0 : (left ? wMax : -wMax);
    c.omega = towards(c.omega, wTarget, RAMP_OMEGA * dt);
    if (up || down || left || right) c.lastInput = t;
  }
  const dead = t - c.lastInput > S.deadMan;
  if (dead) { c.v = 0; c.omega = towards(c.omega, 0, RAMP_OMEGA * dt); }
  return { pad, source, dead };
}

// the pad vibrates with |f|/f_max of the own robot's force (f_max: its device limit, else k_v v_max), one effect every RUMBLE_EVERY s at most
export function rumble(pad, t) {
  const act = pad && pad.vibrationActuator;
  if (!act || !S.you || !S.limits || !(S.limits.f_max > 0)) return;
  const m = Math.min(1, Math.abs(S.you.force) / S.limits.f_max);
  if (t - (S.lastRumble || 0) < RUMBLE_EVERY || (m === 0 && S.lastMagnitude === 0)) return;
  S.lastRumble = t;
  S.lastMagnitude = m;
  act.playEffect("dual-rumble", { startDelay: 0, duration: 1000 * RUMBLE_EVERY * 1.5, strongMagnitude: m,
    weakMagnitude: m }).catch(() => {});
}
