// The lobby: one line per robot; a free live robot can be taken, any robot can be watched (clicked).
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
    name.textContent = r.name;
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
  $("start").hidden = S.mode !== "live";
  renderLobbyStates();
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
}
