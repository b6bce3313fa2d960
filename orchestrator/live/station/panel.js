// The shown robot's bars (your command v_ref, allowed v_new, actual speed v), force gauge and
// strip chart, and a note when the actual speed is far from the allowed one. Units: m/s, N, s.
import { S, $, CHART_SPAN, fmt } from "./state.js";
import { prepare } from "./canvas.js";
import { frameAt } from "./playback.js";

const COLORS = { v_ref: "#555555", v_new: "#d62728", v: "#1f77b4" };
const WORDS = { v_ref: "your command", v_new: "allowed", v: "actual" };
// m/s: an actual speed this far beyond the allowed one is the plant still braking (said in words)
const BRAKING = 0.05;

function selectedEntry() {
  return S.robots.find((r) => r.name === S.selected) || null;
}

// m/s: the shown robot's v_max; with none shown, the largest of the robots'
function vMaxOf(name) {
  if (name === S.own && S.limits) return S.limits.v_max;
  if (!name) return Math.max(0, ...S.info.robots.map((r) => r.v_max || 0)) || 1;
  return (S.byName[name] || {}).v_max || 1;
}

// N: your robot's f_max from the welcome (its haptic device limit, else the filter's k_v v_max);
// another robot's k_v v_max (or that of the largest v_max)
function fMaxOf(name) {
  if (name === S.own && S.limits && S.limits.f_max > 0) return S.limits.f_max;
  return (S.info.filter.k_v * vMaxOf(name)) || 1;
}

function title() {
  if (S.selected) return `${S.selected}${S.selected === S.own ? " (yours)" : ""}`;
  if (S.mode !== "live") return "No robot selected";
  return S.free.length ? "Take a free robot to drive it" : "No free robot: click a robot to follow it";
}

export function drawBars() {
  const r = selectedEntry();
  $("own-title").textContent = title();
  const vMax = vMaxOf(S.selected);
  $("scale-min").textContent = `−${fmt(vMax)}`;
  $("scale-max").textContent = `+${fmt(vMax)}`;
  for (const key of ["v_ref", "v_new", "v"]) {
    const bar = $("bar-" + key);
    const v = !r ? null : key === "v_new" ? allowed(r.v_new, r.v_ref) : r[key];
    const fill = bar.querySelector(".fill");
    const frac = v === null || !isFinite(v) ? 0 : Math.max(-1, Math.min(1, v / vMax));
    fill.style.left = (50 + Math.min(0, frac) * 50) + "%";
    fill.style.width = (Math.abs(frac) * 50) + "%";
    bar.querySelector(".value").textContent = `${fmt(v)} m/s`;
  }
  note(r);
  const mark = $("bar-v_ref").querySelector(".mark");
  if (S.cmd && S.own && S.own === S.selected) {
    mark.style.display = "block";
    mark.style.left = (50 + 50 * Math.max(-1, Math.min(1, S.cmd.v / vMax))) + "%";
  } else {
    mark.style.display = "none";
  }
}

// the force as a dial: 0 up, -f_max to the left (the filter cuts forward motion: f < 0), +f_max right
export function drawGauge() {
  const [ctx, W, H] = prepare($("gauge"));
  const r = selectedEntry();
  const fMax = fMaxOf(S.selected);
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
  ctx.fillText(`force ${fmt(f, 1)} N: ${fmt(100 * m, 0)} % of the force limit`, cx, cy + 22);
}

// the last CHART_SPAN s of v_ref, v_new and v of the shown robot
export function drawChart() {
  const [ctx, W, H] = prepare($("chart"));
  let rows;
  if (S.run && S.selected) {
    const d = S.run.robots[S.selected];
    const t = S.run.times;
    rows = [];
    const lo = frameAt(t[S.frame] - CHART_SPAN);
    for (let i = lo; i <= S.frame; i++) rows.push([t[i], d.v_ref[i], allowed(d.v_new[i], d.v_ref[i]), d.v[i]]);
  } else {
    rows = S.history;
  }
  const vMax = vMaxOf(S.selected);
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
    ctx.fillText(WORDS[key], lx, bottom + 3);
    lx -= ctx.measureText(WORDS[key]).width + 12;
  }
}

// m/s: the speed the filter allows, v_new kept between 0 and the command v_ref. The paper's cut
// never leaves that interval; the safe variant's hold does, to brake: it commands against the
// motion (v_new = -0.4 m/s while the robot still rolls forward at 0.25 m/s after a stop), which
// is no speed the operator is allowed but the brake. The tooltip keeps the raw v_new.
export function allowed(vNew, vRef) {
  if (vNew === null || vNew === undefined || vRef === null || vRef === undefined) return vNew;
  return Math.max(Math.min(0, vRef), Math.min(Math.max(0, vRef), vNew));
}

// Why the actual speed can read 0.5 m/s while the allowed one reads 0: the robot's motors brake
// at their limit (the paper's plant takes some 1.4 s from 0.5 m/s to rest), so after a stop, a
// cut or the dead-man the actual speed lags (and the safe variant commands the brake, above);
// once the run has ended the bars keep its last state, which Done (a last stop, then the end at
// the next step) leaves mid-brake. Say which.
function note(r) {
  const el = $("note");
  let text = "";
  $("bar-v_new").title = "v_new: the speed the filter allows (LVCA's output, the robot's input)" +
    (r && r.v_new !== null && r.v_new !== allowed(r.v_new, r.v_ref) ? `; now v_new = ${fmt(r.v_new)} m/s: the filter brakes` : "");
  if (r && r.v !== null && r.v_new !== null && isFinite(r.v) && isFinite(r.v_new)) {
    const a = allowed(r.v_new, r.v_ref);
    // faster than allowed, or moving against the allowed direction
    const braking = Math.abs(r.v) > Math.abs(a) + BRAKING || (r.v * a < 0 && Math.abs(r.v) > BRAKING);
    if (S.ended && S.mode === "live") {
      text = `The run has ended: the bars show its last state (t = ${fmt(S.t)} s)` +
        (braking ? `, when the robot was still braking from ${fmt(r.v)} m/s.` : ".");
    } else if (braking) {
      text = `Still slowing down: allowed ${fmt(a)} m/s, actual ${fmt(r.v)} m/s (the robot brakes as hard as its motors can).`;
    }
  }
  el.textContent = text;
  el.hidden = !text;
}
