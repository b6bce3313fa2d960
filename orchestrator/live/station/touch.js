// Touch controls (phones, tablets): hold-buttons forward / back / left / right and stop, with
// pointer events, several at once (forward and left together turn while driving). They press
// the same "keys" as the keyboard (input.js), so the ramps and the dead-man are the same.
import { $ } from "./state.js";
import { press, unpress } from "./input.js";
import { logEvent } from "./log.js";

export function isTouch() {
  return (window.matchMedia && matchMedia("(pointer: coarse)").matches) || navigator.maxTouchPoints > 0;
}

export function setupTouch() {
  const touch = isTouch();
  document.body.classList.toggle("touch-device", touch);
  $("touch").hidden = !touch;
  $("help-touch").hidden = !touch;
  for (const b of document.querySelectorAll("#touch [data-key]")) {
    const key = b.dataset.key;
    const pointers = new Set();  // the fingers on this button
    b.addEventListener("pointerdown", (e) => {
      e.preventDefault();
      if (b.setPointerCapture) try { b.setPointerCapture(e.pointerId); } catch (err) { /* a synthetic pointer */ }
      pointers.add(e.pointerId);
      b.classList.add("held");
      press(key, "touch");
      logEvent("touch", { key, action: "down", pointer: e.pointerType });
    });
    const up = (e) => {
      if (!pointers.delete(e.pointerId)) return;
      if (pointers.size) return;
      b.classList.remove("held");
      unpress(key, "touch");
      logEvent("touch", { key, action: "up", pointer: e.pointerType });
    };
    for (const ev of ["pointerup", "pointercancel", "lostpointercapture"]) b.addEventListener(ev, up);
    b.addEventListener("contextmenu", (e) => e.preventDefault());  // a long press is a hold, not a menu
  }
}
