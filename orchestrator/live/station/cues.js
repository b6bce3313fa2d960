// What the operator reads beside the bars, in plain words: the banner over the arena (slowed by
// whom and which way is free, a contact, arrived), the goal line, the "sending late" warning and
// the result screen at the end of a trial. The cues come from the server (state.you, see
// docs/live-protocol.md "state"); the result from the ended message, else from what the page saw.
import { S, $, fmt, now } from "./state.js";

const LATE_SHOWN = 3;  // s the "sending late" warning stays after the latest late command

// an obstacle's or a robot's name as an operator reads it
export function thingName(name, kind) {
  if (kind === "robot" || S.byName[name]) return name;
  if (name.startsWith("arena.")) return `the arena's ${name.slice(6)} wall`;
  const shape = ((S.info.world || {}).shapes || []).find((s) => s.name === name);
  return shape && shape.kind === "wall" ? `the wall '${name}'` : `the obstacle '${name}'`;
}

function setCue(kind, html) {
  const el = $("cue");
  el.className = "cue " + kind;
  el.innerHTML = html;
  el.hidden = false;
}

function esc(text) {
  const d = document.createElement("span");
  d.textContent = text;
  return d.innerHTML;
}

export function renderCues() {
  const you = S.mode === "live" && S.own && !S.ended ? S.you : null;
  const overlap = you ? you.overlap || [] : [];
  document.body.classList.toggle("alarm", overlap.length > 0);
  if (!you) {
    $("cue").hidden = true;
  } else if (overlap.length) {
    setCue("contact", `Contact with ${esc(overlap.map((n) => thingName(n)).join(" and "))}`);
  } else if (you.slowed_by) {
    const who = esc(thingName(you.slowed_by.name, you.slowed_by.kind));
    const side = you.free_side === "left" ? ' — <span class="arrow">&#8630;</span>turn left to get past'
      : you.free_side === "right" ? ' — turn right to get past<span class="arrow">&#8631;</span>' : "";
    setCue("slowed", `Slowed by ${who}${side}`);
  } else if (you.arrived) {
    setCue("arrived", "Arrived at your goal");
  } else {
    $("cue").hidden = true;
  }
  const goal = $("goal");
  const mine = S.own ? S.byName[S.own] : null;
  if (!you || !mine || !mine.goal) {
    goal.textContent = "";
    goal.className = "goal";
  } else if (you.arrived) {
    goal.textContent = `Arrived (within ${fmt(S.info.goal_tolerance || 0.2, 2)} m of your goal)` +
      (you.goal_distance !== null ? `; now ${fmt(you.goal_distance, 1)} m from it` : "");
    goal.className = "goal arrived";
  } else {
    goal.textContent = you.goal_distance === null ? "" : `Goal: ${fmt(you.goal_distance, 1)} m away`;
    goal.className = "goal";
  }
}

// the warning when the page's own sending lags: shown LATE_SHOWN s after the latest late command
export function renderLate(t = now()) {
  const el = $("late");
  const late = S.late && t - S.late.at < LATE_SHOWN && !S.ended && S.op;
  el.hidden = !late;
  if (late) {
    el.textContent = `Your browser is sending late: ${fmt(S.late.gap_ms, 0)} ms between two commands ` +
      `(the robot stops after ${fmt(1000 * S.deadMan, 0)} ms without one). Keep this tab in front and ` +
      "close other busy tabs or programs.";
  }
}

// every state: what the page keeps for its own result screen (contacts, closest approach, arrival)
export function trackState(msg) {
  const you = msg.you;
  if (!you || !S.own || msg.status !== "running") return;
  const touching = (you.overlap || []).length > 0;
  if (touching && !S.inContact) S.contacts += 1;
  S.inContact = touching;
  if (you.arrived && S.arrivedAt === null) S.arrivedAt = msg.t;
  const me = msg.robots.find((r) => r.name === S.own);
  if (!me || me.x === null) return;
  for (const r of msg.robots) {
    if (r.name === S.own || r.x === null) continue;
    const gap = Math.hypot(r.x - me.x, r.y - me.y) - r.footprint_radius - me.footprint_radius;
    if (S.minSep === null || gap < S.minSep) S.minSep = gap;
  }
}

// the result screen of the trial that has just ended (the ended message's result, else the page's own)
export function showResult(msg) {
  if (!S.own && !msg.result) return;
  const res = msg.result || {
    robot: S.own, arrived: !!(S.you && S.you.arrived), time_s: S.arrivedAt,
    goal_distance_m: S.you ? S.you.goal_distance : null, contacts: S.contacts, min_separation_m: S.minSep,
  };
  const rows = [];
  const head = res.arrived
    ? `You arrived${res.time_s !== null && res.time_s !== undefined ? ` in ${fmt(res.time_s, 1)} s` : ""}.`
    : "You did not reach your goal" + (res.goal_distance_m !== null && res.goal_distance_m !== undefined
      ? `: ${fmt(res.goal_distance_m, 2)} m from it.` : ".");
  rows.push(["Robot", res.robot]);
  if (res.goal_distance_m !== null && res.goal_distance_m !== undefined) rows.push(["Distance to the goal at the end", `${fmt(res.goal_distance_m, 2)} m`]);
  rows.push(["Contacts", String(res.contacts)]);
  if (res.min_separation_m !== null && res.min_separation_m !== undefined) {
    rows.push(["Closest gap to another robot", res.min_separation_m < 0
      ? `${fmt(-res.min_separation_m, 2)} m overlap` : `${fmt(res.min_separation_m, 2)} m`]);
  }
  const body = $("result-body");
  body.textContent = "";
  const big = document.createElement("div");
  big.className = "big";
  big.textContent = head;
  const table = document.createElement("table");
  for (const [k, v] of rows) {
    const tr = table.insertRow();
    tr.insertCell().textContent = k;
    tr.insertCell().textContent = v;
  }
  body.append(big, table);
  $("result").hidden = false;
  S.result = res;
}
