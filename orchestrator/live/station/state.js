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
  // view mode
  run: null, frame: 0, playing: false, speed: 1,
};

export const CHART_SPAN = 10;  // s of the strip chart (and of the history a live station keeps for it)

export const $ = (id) => document.getElementById(id);

export function now() { return performance.now() / 1000; }

export function fmt(x, digits = 2) {
  return x === null || x === undefined || !isFinite(x) ? "–" : x.toFixed(digits);
}

export async function getJSON(url) {
  const r = await fetch(url, { cache: "no-store" });
  const body = await r.json();
  if (!r.ok) throw new Error(body.error || `${url}: HTTP ${r.status}`);
  return body;
}

export function setInfo(info) {
  S.info = info;
  S.byName = {};
  for (const r of info.robots) S.byName[r.name] = r;
  S.bounds = null;
}
