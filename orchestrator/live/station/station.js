// LVCA operator station: one page, two modes chosen by GET /api/session.
//   "live": the lobby (robots free or taken, from the /watch WebSocket), taking a robot over
//           /operator/NAME, and driving it from the keyboard or a gamepad (protocol lvca-live/2,
//           docs/live-protocol.md); the force comes back as the gauge and the gamepad's rumble.
//   "view": playback of a run folder from GET /api/run (lvca view DIR).
// Modules (ES, no bundler): state (shared S), status, lobby, input (keys, gamepad), touch (the
// hold-buttons of a phone), live, log (the research log), cues (the banner, goal, "sending late"
// and the result screen), playback, canvas, arena, panel (bars, gauge, strip chart), and this
// one, which starts the mode and the draw loop; questionnaire (a study's) loads on its own.
import { S, $, getJSON } from "./state.js";
import { setStatus } from "./status.js";
import { startLive } from "./live.js";
import { startView, playStep } from "./playback.js";
import { drawArena } from "./arena.js";
import { drawBars, drawGauge, drawChart } from "./panel.js";

window.S = S;  // for the console and the browser tests

window.addEventListener("load", async () => {
  setupCanvas();
  let session;
  try {
    session = await getJSON("/api/session");
  } catch (err) {
    setStatus("ended", `cannot reach the server: ${err.message}`);
    return;
  }
  S.mode = session.mode;
  document.body.dataset.mode = S.mode;
  if (S.mode === "view") {
    if (await startView()) requestAnimationFrame(drawLoop);
  } else {
    startLive(session);
    requestAnimationFrame(drawLoop);
  }
});

function setupCanvas() {
  const fit = () => { S.dirty = true; };
  new ResizeObserver(fit).observe($("arena"));
  new ResizeObserver(fit).observe($("gauge"));
}

function drawLoop(wall) {
  if (S.mode === "view") playStep(wall);
  if (S.dirty && S.info) {
    S.dirty = false;
    drawArena();
    drawBars();
    drawGauge();
    drawChart();
  }
  requestAnimationFrame(drawLoop);
}
