// The status line and the error box, in both modes.
import { S, $, fmt, now } from "./state.js";

export function setStatus(kind, text) {
  const el = $("status");
  el.textContent = "";
  const span = document.createElement("span");
  span.className = kind;
  span.textContent = text;
  el.appendChild(span);
}

export function showError(text) {
  const box = $("errors");
  const line = document.createElement("div");
  line.textContent = text;
  box.prepend(line);
  while (box.children.length > 4) box.lastChild.remove();
}

export function updateStatus() {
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
