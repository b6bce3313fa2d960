// The lobby: one line per robot; a free live robot can be taken, any robot can be watched (clicked).
// In a study's trial (S.study, from /api/session's "study", set by questionnaire.js) it shows the
// trial and each seat's participant ("robot1 — P05"), and no Start button: the experimenter starts.
import { S, $ } from "./state.js";

let onTake = () => {};

// what the Take button of a robot does (the live connection's take(name))
export function setTakeHandler(fn) { onTake = fn; }

export function renderLobby() {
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
    const participant = S.study && S.study.seats ? S.study.seats[r.name] : undefined;
    name.textContent = participant === undefined ? r.name : `${r.name} — ${participant}`;
    const state = document.createElement("span");
    state.className = "state";
    li.append(sw, name, state);
    if (S.mode === "live" && r.live) {
      const b = document.createElement("button");
      b.type = "button";
      b.textContent = "Take";
      b.onclick = (ev) => { ev.stopPropagation(); onTake(r.name); };
      li.appendChild(b);
    }
    li.onclick = () => { S.selected = r.name; S.history = []; renderLobbyStates(); S.dirty = true; };
    ul.appendChild(li);
  }
  const held = !!S.op;
  $("done").hidden = !held;
  $("done").disabled = !!S.doneSent;
  $("release").hidden = !held;
  $("start").hidden = S.mode !== "live" || !!S.study;
  renderStudy();
  renderLobbyStates();
}

let shownStatus = null;  // the run status the trial's line was drawn for

// the trial's line above the robots: its label, and who starts it
function renderStudy() {
  shownStatus = S.status;
  let line = $("study-trial");
  if (!S.study) { if (line) line.remove(); return; }
  if (!line) {
    line = document.createElement("div");
    line.id = "study-trial";
    line.style.cssText = "font-size: 14px; margin: 0 0 6px; line-height: 1.35;";
    $("robots").before(line);
  }
  line.textContent = "";
  const label = document.createElement("b");
  label.textContent = S.study.practice ? `${S.study.trial} (practice)` : S.study.trial;
  const how = document.createElement("div");
  how.className = "small";
  how.textContent = S.status === "waiting"
    ? "Take the robot of your seat; the experimenter starts the trial."
    : S.status === "running" ? "The trial is running." : "The trial is over.";
  line.append(label, how);
}

export function renderLobbyStates() {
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
  if (S.study && S.status !== shownStatus) renderStudy();
}
