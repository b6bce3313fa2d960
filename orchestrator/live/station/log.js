// The research log (docs/live-protocol.md, "log"): the page's key, touch and UI events, tab
// visibility, its send rate and measured latency, sent to the server at most once a second in
// "log" frames of at most LOG_MAX events. Units: s (the page clock, performance.now()), ms.
import { S, now } from "./state.js";

const LOG_EVERY = 1.0;     // s between two log frames
const LOG_MAX = 200;       // events per frame
const LOG_KEEP = 5000;     // events kept while they cannot be sent (no robot held yet)

export function logEvent(kind, detail = {}) {
  if (S.logOff) return;
  S.logQueue.push({ t: now(), kind, detail });
  if (S.logQueue.length > LOG_KEEP) S.logQueue.splice(0, S.logQueue.length - LOG_KEEP);
}

// every tick: a log frame through ws (the operator connection) once LOG_EVERY s have passed
export function flushLog(ws, t) {
  if (S.logOff || !ws || ws.readyState !== WebSocket.OPEN || !S.logQueue.length) return;
  if (S.logSent !== null && t - S.logSent < LOG_EVERY) return;
  S.logSent = t;
  ws.send(JSON.stringify({ type: "log", events: S.logQueue.splice(0, LOG_MAX) }));
}

// an error the server sent about a log frame: a server that takes no log stops the logging,
// and neither is the operator's business (the console has it)
export function logError(msg) {
  if (msg.field === "type" && msg.value === "log") { S.logOff = true; S.logQueue = []; return true; }
  if (typeof msg.field === "string" && msg.field.startsWith("events")) { console.warn("log:", msg.message); return true; }
  return false;
}

export function setupLog() {
  document.addEventListener("visibilitychange", () => logEvent("visibility", { state: document.visibilityState }));
  window.addEventListener("blur", () => logEvent("visibility", { state: "blur" }));
  window.addEventListener("focus", () => logEvent("visibility", { state: "focus" }));
  // every click on a button (take, start, done, release, the questionnaire's) as a UI event
  document.addEventListener("click", (e) => {
    const b = e.target.closest && e.target.closest("button");
    if (b && !b.closest("#touch")) logEvent("ui", { button: b.id || b.textContent.trim().slice(0, 40) });
  }, true);
}
