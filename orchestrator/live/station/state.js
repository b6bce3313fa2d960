// The page's shared state and small helpers. Units: m, rad, s, m/s, rad/s, N.

export const S = {
  mode: null, info: null, byName: {}, status: "waiting", t: 0, stamp: null,
  echo: null,            // the stamp of the latest state while no command has echoed it yet, else null
  robots: [],            // latest robot entries: {name, x, y, theta, v, v_ref, v_new, force, taken}
  own: null,             // the robot this station drives (live)
  selected: null,        // the robot whose bars are shown (own, or clicked)
  limits: null, deadMan: 0.5, you: null,
  trails: {}, history: [], bounds: null,
  watch: null, op: null, pending: null, ended: null, free: [],
  disconnected: false,   // a socket closed that the page did not close, until /watch says welcome again
  lostRobot: null,       // the robot whose connection was lost (to say "take it again" once back)
  ack: null,             // {seq, ms}: the latest acknowledged command and its latency, measured once
  lastSent: null,        // s (now()) of the latest command sent
  // the page's own timing: the gaps between its commands (s), the latest "sending late" (late.js)
  sendGap: null, late: null, sends: { n: 0, maxGap: 0, since: null },
  // what the page saw of its robot during the run, for the result screen without the server's
  contacts: 0, inContact: false, minSep: null, arrivedAt: null,
  labelRects: [],        // the robots' name boxes as drawn (CSS px of the arena): {name, x, y, w, h}
  logQueue: [], logOff: false, logSent: null,  // the research log (log.js)
  // view mode
  run: null, frame: 0, playing: false, speed: 1,
};

export const CHART_SPAN = 10;  // s of the strip chart (and of the history a live station keeps for it)

export const $ = (id) => document.getElementById(id);

export function now() { return performance.now() / 1000; }

export function fmt(x, digits = 2) {
  return x === null || x === undefined || !isFinite(x) ? "–" : x.toFixed(digits);
}

// the session token of this page's URL (?token=, as lvca live / lvca view print it): the server
// asks for it on /api calls and WebSocket connections
const TOKEN = new URLSearchParams(location.search).get("token");

export function withToken(path) {
  return TOKEN === null ? path : path + (path.includes("?") ? "&" : "?") + "token=" + encodeURIComponent(TOKEN);
}

export async function getJSON(url) {
  const r = await fetch(withToken(url), { cache: "no-store" });
  const text = await r.text();
  let body = null;
  try { body = JSON.parse(text); } catch (e) { /* a refusal (no token, wrong Host) is plain text */ }
  if (!r.ok) throw new Error((body && body.error) || text.trim() || `${url}: HTTP ${r.status}`);
  if (body === null) throw new Error(`${url}: not JSON`);
  return body;
}

export function setInfo(info) {
  S.info = info;
  S.byName = {};
  for (const r of info.robots) S.byName[r.name] = r;
  S.bounds = null;
}
