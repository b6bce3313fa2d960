// The status line and the error box, in both modes.
import { S, $, fmt, now } from "./state.js";

const ERROR_LIFE = 10;  // s an error stays shown (unless closed before)

export function setStatus(kind, text, title = "") {
  const el = $("status");
  el.title = title;
  el.textContent = "";
  const span = document.createElement("span");
  span.className = kind;
  span.textContent = text;
  el.appendChild(span);
}

// a line in the error box, over the page's top right corner, with its own close button
export function showError(text) {
  const box = $("errors");
  const line = document.createElement("div");
  const msg = document.createElement("span");
  msg.textContent = text;
  const close = document.createElement("button");
  close.type = "button";
  close.className = "close";
  close.title = "close";
  close.setAttribute("aria-label", "close this message");
  close.textContent = "×";
  close.onclick = () => line.remove();
  line.append(msg, close);
  box.prepend(line);
  while (box.children.length > 4) box.lastChild.remove();
  setTimeout(() => line.remove(), 1000 * ERROR_LIFE);
}

export function clearErrors() {
  $("errors").textContent = "";
}

export function updateStatus() {
  const T = S.info ? S.info.t_end : 0;
  document.body.classList.toggle("disconnected", !!S.disconnected && !S.ended);
  if (S.mode === "view") {
    const run = S.run;
    const st = run.summary ? run.summary.status : "no summary yet";
    setStatus(st === "running" ? "running" : (st === "completed" ? "done" : "ended"),
      `playback of ${S.info.scenario}: t = ${fmt(run.times[S.frame])} s of ${fmt(run.times[run.times.length - 1])} s, ` +
      `run ${st}`);
    return;
  }
  if (S.ended) {
    setStatus("ended", `ended (${S.ended.reason}) at t = ${fmt(S.t)} s` + (S.ended.folder ? `; run folder ${S.ended.folder}` : ""));
  } else if (S.disconnected) {
    setStatus("ended", "disconnected: lost the server, reconnecting…");
  } else if (S.status === "waiting") {
    const live = S.info.robots.filter((r) => r.live).length;
    setStatus("waiting", `waiting: ${live - S.free.length} of ${live} live robot(s) taken; ` +
      (S.study ? "the experimenter starts the trial" : "the run starts when all are, or on Start"));
  } else {
    const sending = S.op && !S.doneSent && S.lastSent && now() - S.lastSent < 1;
    const ack = sending && S.ack ? `; reply time ${fmt(S.ack.ms, 0)} ms` : "";
    const ackTitle = sending && S.ack ? `command #${S.ack.seq} acknowledged ${fmt(S.ack.ms, 0)} ms after sending` : "";
    const who = S.own ? `${S.own} (yours): ${driving()}` : "watching";
    setStatus(S.status, `${S.status}: t = ${fmt(S.t)} s of ${fmt(T, 1)} s, ${who}${ack}`, ackTitle);
  }
}

// what holds the own robot now, in the operator's words: "driving" only while a command that
// moves it is in force (the server's you.status), never while the page holds it at 0
function driving() {
  const you = S.you;
  if (S.doneSent || (you && you.status === "done")) return "done";
  if (!you) return "...";
  if (you.status === "driving") return "driving";
  if (you.status === "stopped") return "stopped (your command is 0)";
  return `stopped (no command for ${fmt(S.deadMan, 1)} s)`;
}
