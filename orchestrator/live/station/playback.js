// View mode: playback of a run folder from GET /api/run (lvca view DIR): the time slider, play /
// pause and the speed. Units: s.
import { S, $, fmt, getJSON, setInfo } from "./state.js";
import { setStatus, updateStatus } from "./status.js";
import { renderLobby } from "./lobby.js";

const SPEEDS = [0.25, 0.5, 1, 2, 4, 8];

// true once the run is loaded and shown
export async function startView() {
  $("mode-name").textContent = "playback";
  $("playback").hidden = false;
  $("help-live").hidden = true;
  $("help-view").hidden = false;
  let run;
  try {
    run = await getJSON("/api/run");
  } catch (err) {
    setStatus("ended", err.message);
    return false;
  }
  S.run = run;
  setInfo(run.info);
  const wanted = new URLSearchParams(location.search).get("robot");
  S.selected = wanted && S.byName[wanted] ? wanted : (run.info.robots.find((r) => r.live) || run.info.robots[0] || {}).name;
  renderLobby();
  const slider = $("time");
  slider.max = run.times.length - 1;
  slider.oninput = () => { S.playing = false; showFrame(+slider.value); };
  $("play").onclick = togglePlay;
  $("speed").onchange = () => { S.speed = +$("speed").value; $("speed").blur(); };
  // P, Space, [ and ] work wherever the focus is; the arrows go to a focused slider or select
  window.addEventListener("keydown", (e) => {
    if (e.code === "Space" || e.code === "KeyP") { e.preventDefault(); togglePlay(); }
    else if (e.code === "ArrowLeft" || e.code === "ArrowRight") {
      if (e.target.tagName === "INPUT" || e.target.tagName === "SELECT") return;
      e.preventDefault();
      S.playing = false;
      showFrame(S.frame + (e.code === "ArrowLeft" ? -1 : 1));
    } else if (e.code === "BracketLeft" || e.code === "BracketRight") {
      e.preventDefault();
      const i = SPEEDS.indexOf(S.speed) + (e.code === "BracketLeft" ? -1 : 1);
      S.speed = SPEEDS[Math.max(0, Math.min(SPEEDS.length - 1, i))];
      $("speed").value = String(S.speed);
    }
  });
  renderMarks();
  new ResizeObserver(renderMarks).observe($("playback"));
  showFrame(0);
  return true;
}

// the run's overlaps, obstacle contacts (red) and stalls (amber) as marks under the time slider,
// at their times; a click on one goes there
function renderMarks() {
  const run = S.run, box = $("marks"), slider = $("time");
  const marks = run.marks || [];
  box.hidden = !marks.length;
  if (!marks.length) return;
  const t0 = run.times[0], t1 = run.times[run.times.length - 1], span = Math.max(t1 - t0, 1e-9);
  const left = slider.getBoundingClientRect().left - $("arena-box").getBoundingClientRect().left - 8;
  box.style.marginLeft = `${Math.max(0, left)}px`;
  box.style.width = `${slider.getBoundingClientRect().width}px`;
  box.textContent = "";
  for (const m of marks) {
    const el = document.createElement("span");
    el.className = m.kind === "stall" ? "stall" : "overlap";
    el.style.left = `${100 * (m.t0 - t0) / span}%`;
    el.style.width = `${100 * Math.max(0, m.t1 - m.t0) / span}%`;
    const what = m.kind === "overlap" ? `${m.robots.join(" and ")} overlap`
      : m.kind === "contact" ? `${m.robots[0]} touches ${m.obstacle}`
      : `${m.robots[0]} stalled` + (m.binding ? ` (held back by ${m.binding})` : "");
    el.title = `${what}: ${fmt(m.t0)}–${fmt(m.t1)} s`;
    el.dataset.kind = m.kind;
    el.onclick = () => { S.playing = false; showFrame(frameAt(m.t0)); };
    box.appendChild(el);
  }
}

function togglePlay() {
  const run = S.run;
  if (!S.playing && S.frame >= run.times.length - 1) showFrame(0);  // from the start again
  S.playing = !S.playing;
  S.simT = run.times[S.frame];
  S.wall = null;
  $("play").innerHTML = S.playing ? "&#10074;&#10074;" : "&#9654;";
}

// the frame at or before simulated time t (s)
export function frameAt(t) {
  const times = S.run.times;
  let lo = 0, hi = times.length - 1;
  while (lo < hi) {
    const mid = (lo + hi + 1) >> 1;
    if (times[mid] <= t) lo = mid; else hi = mid - 1;
  }
  return lo;
}

function showFrame(i) {
  const run = S.run;
  S.frame = Math.max(0, Math.min(run.times.length - 1, i));
  $("time").value = S.frame;
  $("time-label").textContent = `${fmt(run.times[S.frame])} s`;
  S.t = run.times[S.frame];
  S.robots = run.info.robots.map((r) => {
    const d = run.robots[r.name];
    const at = (k) => (d[k] ? d[k][S.frame] : null);
    return { name: r.name, x: at("x"), y: at("y"), theta: at("theta"), v: at("v"), v_ref: at("v_ref"),
      v_new: at("v_new"), force: at("force") };
  });
  S.dirty = true;
  updateStatus();
}

// one animation frame at wall time wall (ms): simulated time runs on at the chosen speed
export function playStep(wall) {
  if (!S.playing) return;
  if (S.wall !== null) S.simT += (wall - S.wall) / 1000 * S.speed;
  S.wall = wall;
  const last = S.run.times.length - 1;
  const i = frameAt(S.simT);
  if (i !== S.frame) showFrame(i);
  if (i >= last) togglePlay();
}
