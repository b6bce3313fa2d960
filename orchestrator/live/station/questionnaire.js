// The study's questionnaire after a trial (lvca study, docs/study.md, docs/live-protocol.md "A study's
// session"): it listens for the "lvca-ended" event that live.js dispatches when a run ends. In a
// study (/api/session's "study" is not null) it shows, over the arena and below the trial's result,
// the six NASA-TLX scales (0-100 sliders in steps of 5), for a weighted TLX the 15 pairwise choices,
// and the study's items (radio buttons), sends the answer over the /answer WebSocket, then says
// "Thank you. Wait for the next trial" and polls /api/session: when the next trial is served (same
// address, same token), the page reloads and takes its seat's robot again (?robot=).
import { S, $, getJSON, withToken } from "./state.js";
import { renderLobby } from "./lobby.js";
import { updateStatus } from "./status.js";

const POLL_MS = 1000;   // ms between two looks for the next trial
const ROBOT = new URLSearchParams(location.search).get("robot");

const STYLE = `
#questionnaire { position: fixed; inset: 0; z-index: 50; background: rgba(30, 38, 46, 0.55); overflow-y: auto;
  -webkit-overflow-scrolling: touch; }
#questionnaire .q-card { box-sizing: border-box; max-width: 760px; margin: 24px auto; background: #fff;
  border-radius: 6px; padding: 16px 20px 20px; font-size: 15px; line-height: 1.4; color: #1d252c; }
#questionnaire h2 { font-size: 19px; margin: 0 0 4px; }
#questionnaire h3 { font-size: 16px; margin: 18px 0 6px; }
#questionnaire .q-result { border: 1px solid #ccc; border-radius: 4px; padding: 6px 10px; margin: 8px 0 12px; }
#questionnaire .q-scale, #questionnaire .q-item, #questionnaire .q-pair { margin: 10px 0 14px; }
#questionnaire .q-scale.q-unset .q-value { color: #9a5b00; }
#questionnaire .q-title { font-weight: 600; }
#questionnaire input[type=range] { width: 100%; margin: 6px 0 0; height: 28px; }
#questionnaire .q-anchors { display: flex; justify-content: space-between; font-size: 13.5px; color: #555; }
#questionnaire .q-choices { display: flex; flex-wrap: wrap; gap: 6px 14px; margin-top: 4px; }
#questionnaire .q-choices label { display: inline-flex; align-items: center; gap: 5px; padding: 4px 2px;
  min-height: 32px; cursor: pointer; }
#questionnaire input[type=radio] { width: 20px; height: 20px; margin: 0; }
#questionnaire .q-bad { outline: 2px solid #c0392b; outline-offset: 3px; border-radius: 3px; }
#questionnaire .q-error { color: #a0281c; margin: 8px 0; font-weight: 600; }
#questionnaire button.q-submit { font-size: 17px; padding: 10px 28px; margin-top: 12px; min-height: 44px; }
#questionnaire .q-thanks { font-size: 19px; font-weight: 600; margin: 18px 0 6px; }
@media (max-width: 760px) {
  #questionnaire .q-card { margin: 0; border-radius: 0; min-height: 100%; padding: 12px 14px 24px; }
}`;

let study = null;          // /api/session's "study" of this page's trial
let definition = null;     // /api/session's "questionnaire" (orchestrator.study.questionnaire.definition)
let polling = false;

window.addEventListener("load", async () => {
  const session = await fetchSession();
  if (!session || session.mode !== "live" || !session.study) return;
  study = S.study = session.study;
  definition = S.questionnaire = session.questionnaire;
  if (S.info) {
    renderLobby();  // the trial's label and each seat's participant
    updateStatus();  // who starts the trial
  }
  // a page reloaded after the run (its robot in the URL) goes on where it was
  if (session.study.phase === "questionnaire" || session.study.phase === "between") afterTrial(ROBOT);
});

window.addEventListener("lvca-ended", (e) => {
  if (!study) return;
  afterTrial(S.own || ROBOT, e.detail);
});

async function fetchSession() {
  try {
    return await getJSON("/api/session");
  } catch (err) {
    return null;  // no server now: between two trials
  }
}

// what follows a trial for this page's robot: its questionnaire, or the wait for the next trial
function afterTrial(robot, ended) {
  if (robot) S.seatRobot = robot;
  const answered = study.answered && study.answered.includes(robot);
  if (definition && robot && study.seats && robot in study.seats && !answered) showForm(robot, ended);
  else showThanks(robot && study.seats && robot in study.seats ? "" : "This page drives no seat of this trial.");
}

function el(tag, props = {}, ...children) {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(props)) {
    if (k === "class") node.className = v;
    else if (k === "text") node.textContent = v;
    else node.setAttribute(k, v);
  }
  node.append(...children);
  return node;
}

function panel() {
  if (!document.getElementById("questionnaire-style")) {
    document.head.append(el("style", { id: "questionnaire-style", text: STYLE }));
  }
  let box = $("questionnaire");
  if (!box) {
    box = el("section", { id: "questionnaire", role: "dialog", "aria-modal": "true", "aria-label": "questionnaire" });
    document.body.append(box);
  }
  box.textContent = "";
  const card = el("div", { class: "q-card" });
  box.append(card);
  return card;
}

// the trial's result as the result screen shows it (cues.js), or the ended message's
function resultBlock(ended) {
  const shown = $("result-body");
  if (shown && shown.childNodes.length) {
    const copy = shown.cloneNode(true);
    copy.removeAttribute("id");
    return el("div", { class: "q-result" }, copy);
  }
  const r = ended && ended.result;
  if (!r) return el("div");
  const parts = [r.arrived ? `You reached the goal after ${r.time_s.toFixed(1)} s.` : "You did not reach the goal.",
    `Contacts: ${r.contacts}.`];
  if (r.min_separation_m !== null) parts.push(`Closest gap to another robot: ${r.min_separation_m.toFixed(2)} m.`);
  return el("div", { class: "q-result", text: parts.join(" ") });
}

function showForm(robot, ended) {
  const card = panel();
  const who = study.seats[robot];
  card.append(el("h2", { text: `${cap(study.trial)} is over` }), resultBlock(ended),
    el("p", { text: `${who}, please answer a few questions about the trial you have just driven ` +
                    `(${robot}). There are no right or wrong answers.` }));
  const form = el("form", { id: "q-form", novalidate: "" });
  const error = el("div", { class: "q-error", role: "alert", id: "q-error" });
  const rated = {};
  if (definition.scales.length) {
    form.append(el("h3", { text: "How was the workload?" }),
      el("p", { class: "small", text: "Move each slider to the point that matches your experience." }));
  }
  for (const s of definition.scales) {
    const value = el("span", { class: "q-value", text: "not set yet" });
    const input = el("input", { type: "range", min: String(s.min), max: String(s.max), step: String(s.step),
                                value: String((s.min + s.max) / 2), id: `q-tlx-${s.key}`, name: s.key,
                                "aria-label": `${s.title}: ${s.question}` });
    const box = el("div", { class: "q-scale q-unset", id: `q-box-tlx-${s.key}` },
      el("div", {}, el("span", { class: "q-title", text: s.title }), " — ", value),
      el("div", { text: s.question }), input,
      el("div", { class: "q-anchors" }, el("span", { text: s.low }), el("span", { text: s.high })));
    input.addEventListener("input", () => {
      rated[s.key] = Number(input.value);
      value.textContent = input.value;
      box.classList.remove("q-unset", "q-bad");
    });
    form.append(box);
  }
  const chosen = {};
  if (definition.pairs.length) {
    const titles = Object.fromEntries(definition.scales.map((s) => [s.key, s.title]));
    form.append(el("h3", { text: "Which of the two contributed more to your workload?" }));
    definition.pairs.forEach(([a, b], i) => {
      const key = `${a}|${b}`;
      const box = el("div", { class: "q-pair", id: `q-box-pairs-${i}` });
      const choices = el("div", { class: "q-choices" });
      for (const k of [a, b]) {
        const radio = el("input", { type: "radio", name: `pair-${i}`, value: k, id: `q-pair-${i}-${k}` });
        radio.addEventListener("change", () => { chosen[key] = k; box.classList.remove("q-bad"); });
        choices.append(el("label", {}, radio, titles[k] || k));
      }
      box.append(el("div", { class: "small", text: `${i + 1} of ${definition.pairs.length}` }), choices);
      form.append(box);
    });
  }
  const items = new Array(definition.items.length).fill(null);
  if (definition.items.length) form.append(el("h3", { text: "How much do you agree?" }));
  for (const item of definition.items) {
    const box = el("div", { class: "q-item", id: `q-box-items-${item.index}` }, el("div", { text: item.text }));
    const choices = el("div", { class: "q-choices" });
    for (let v = item.min; v <= item.max; v++) {
      const radio = el("input", { type: "radio", name: `item-${item.index}`, value: String(v),
                                  id: `q-item-${item.index}-${v}` });
      radio.addEventListener("change", () => { items[item.index] = v; box.classList.remove("q-bad"); });
      choices.append(el("label", {}, radio, String(v)));
    }
    box.append(choices,
      el("div", { class: "q-anchors" }, el("span", { text: `${item.min}: not at all` }),
         el("span", { text: `${item.max}: completely` })));
    form.append(box);
  }
  const submit = el("button", { type: "submit", class: "q-submit", id: "q-submit", text: "Submit" });
  form.append(error, submit);
  card.append(form);
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    error.textContent = "";
    for (const n of form.querySelectorAll(".q-bad")) n.classList.remove("q-bad");
    const missing = [];
    for (const s of definition.scales) if (!(s.key in rated)) missing.push(`q-box-tlx-${s.key}`);
    definition.pairs.forEach(([a, b], i) => { if (!(`${a}|${b}` in chosen)) missing.push(`q-box-pairs-${i}`); });
    definition.items.forEach((item) => { if (items[item.index] === null) missing.push(`q-box-items-${item.index}`); });
    if (missing.length) {
      for (const id of missing) $(id).classList.add("q-bad");
      error.textContent = `Please answer every question (${missing.length} left, marked in red).`;
      $(missing[0]).scrollIntoView({ block: "center" });
      return;
    }
    const answer = { items };
    if (definition.scales.length) answer.tlx = rated;
    if (definition.pairs.length) answer.pairs = chosen;
    submit.disabled = true;
    submit.textContent = "Sending…";
    const reply = await send({ type: "answer", trial: study.id, robot, answer });
    if (reply && reply.type === "answered") {
      S.answered = reply;
      showThanks("");
      return;
    }
    submit.disabled = false;
    submit.textContent = "Submit";
    error.textContent = reply ? `Not accepted: ${reply.message}` : "The answer could not be sent; try again.";
    const bad = reply && typeof reply.field === "string" && fieldBox(reply.field);
    if (bad) { bad.classList.add("q-bad"); bad.scrollIntoView({ block: "center" }); }
  });
  card.scrollIntoView({ block: "start" });
}

// the box of an error's field: "answer.tlx.mental", "answer.items[0]", "answer.pairs.a|b"
function fieldBox(field) {
  let m = field.match(/^answer\.tlx\.(\w+)/);
  if (m) return $(`q-box-tlx-${m[1]}`);
  m = field.match(/^answer\.items\[(\d+)\]/);
  if (m) return $(`q-box-items-${m[1]}`);
  m = field.match(/^answer\.pairs\.(\w+)\|(\w+)/);
  if (m) {
    const i = definition.pairs.findIndex(([a, b]) => a === m[1] && b === m[2]);
    return i >= 0 ? $(`q-box-pairs-${i}`) : null;
  }
  return null;
}

// one answer frame over /answer: its reply (answered or error), or null if the server cannot be reached
function send(message) {
  return new Promise((resolve) => {
    let ws;
    try {
      ws = new WebSocket((location.protocol === "https:" ? "wss://" : "ws://") + location.host + withToken("/answer"));
    } catch (err) {
      resolve(null);
      return;
    }
    let done = false;
    const finish = (value) => { if (!done) { done = true; resolve(value); ws.close(1000); } };
    ws.onopen = () => ws.send(JSON.stringify(message));
    ws.onmessage = (e) => { try { finish(JSON.parse(e.data)); } catch (err) { finish(null); } };
    ws.onerror = () => finish(null);
    ws.onclose = () => finish(null);
  });
}

function showThanks(note) {
  const card = panel();
  card.append(el("h2", { text: `${cap(study.trial)} is over` }));
  if (!S.answered && !definition) card.append(resultBlock(S.ended));
  card.append(el("div", { class: "q-thanks", id: "q-thanks", text: "Thank you. Wait for the next trial." }));
  card.append(el("p", { class: "small", text: (note ? note + " " : "") +
    "This page joins the next trial by itself: leave it open." }));
  poll();
}

// look for the next trial: a new trial id, or this one served again (a rerun after a stop)
function poll() {
  if (polling) return;
  polling = true;
  const look = async () => {
    const session = await fetchSession();
    const next = session && session.study;
    if (next && (next.id !== study.id || next.phase === "lobby")) {
      const url = new URL(location.href);
      const robot = S.seatRobot || S.own || ROBOT;
      if (robot) url.searchParams.set("robot", robot);
      location.replace(url.toString());  // same token (it is in the URL): the page takes its seat again
      return;
    }
    setTimeout(look, POLL_MS);
  };
  setTimeout(look, POLL_MS);
}

function cap(text) { return text.charAt(0).toUpperCase() + text.slice(1); }
