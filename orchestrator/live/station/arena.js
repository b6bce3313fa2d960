// The arena, like the paper's Fig. 8: grid in m, obstacles hatched, walls thick, trails, goals, and each
// robot's footprint and safety discs with its heading; the own (or, in playback, the shown) robot ringed.
import { S, $ } from "./state.js";
import { prepare } from "./canvas.js";

// the world box (m) the arena shows: the arena, or every start, goal, obstacle and (playback) path
function worldBounds() {
  const b = [Infinity, -Infinity, Infinity, -Infinity];
  const add = (x, y, r = 0) => {
    if (x === null || y === null || !isFinite(x) || !isFinite(y)) return;
    b[0] = Math.min(b[0], x - r); b[1] = Math.max(b[1], x + r);
    b[2] = Math.min(b[2], y - r); b[3] = Math.max(b[3], y + r);
  };
  const world = S.info.world || {};
  if (world.arena) {
    add(world.arena.x[0], world.arena.y[0]);
    add(world.arena.x[1], world.arena.y[1]);
  } else {
    for (const s of world.shapes || []) for (const p of s.points) add(p[0], p[1], s.radius || 0);
    for (const r of S.info.robots) if (r.goal) add(r.goal[0], r.goal[1], r.safety_radius);
  }
  if (S.run) {  // every recorded path (once: the playback's data never changes)
    for (const r of S.info.robots) {
      const d = S.run.robots[r.name];
      if (!d || !d.x) continue;
      for (let i = 0; i < d.x.length; i++) add(d.x[i], d.y[i], r.safety_radius);
    }
  }
  for (const r of S.robots) add(r.x, r.y, (S.byName[r.name] || {}).safety_radius || 0);
  if (!isFinite(b[0])) return [-5, 5, -5, 5];
  const m = 0.05 * Math.max(b[1] - b[0], b[3] - b[2], 1);
  return [b[0] - m, b[1] + m, b[2] - m, b[3] + m];
}

function niceStep(span, count) {
  const raw = span / count, p = Math.pow(10, Math.floor(Math.log10(raw)));
  for (const f of [1, 2, 5, 10]) if (f * p >= raw) return f * p;
  return 10 * p;
}

export function drawArena() {
  const [ctx, W, H] = prepare($("arena"));
  // the box only grows (a live robot leaving it), so the picture does not jump; a playback's box
  // holds every recorded path from the start
  if (!(S.run && S.bounds)) {
    const nb = worldBounds();
    const ob = S.bounds;
    S.bounds = ob ? [Math.min(ob[0], nb[0]), Math.max(ob[1], nb[1]), Math.min(ob[2], nb[2]), Math.max(ob[3], nb[3])] : nb;
  }
  const [x0, x1, y0, y1] = S.bounds;
  const padL = 52, padR = 14, padT = 14, padB = 40;
  const k = Math.min((W - padL - padR) / (x1 - x0), (H - padT - padB) / (y1 - y0));
  if (!(k > 0)) return;
  const ox = padL + ((W - padL - padR) - k * (x1 - x0)) / 2, oy = padT + ((H - padT - padB) - k * (y1 - y0)) / 2;
  const X = (x) => ox + k * (x - x0), Y = (y) => oy + k * (y1 - y);

  // grid and axes in m
  const step = niceStep(Math.max(x1 - x0, y1 - y0), 8);
  ctx.font = "12px system-ui, sans-serif";
  ctx.fillStyle = "#444";
  ctx.strokeStyle = "#e6e6e6";
  ctx.lineWidth = 1;
  ctx.textAlign = "center";
  ctx.textBaseline = "top";
  for (let x = Math.ceil(x0 / step) * step; x <= x1 + 1e-9; x += step) {
    ctx.beginPath(); ctx.moveTo(X(x), Y(y0)); ctx.lineTo(X(x), Y(y1)); ctx.stroke();
    ctx.fillText(label(x, step), X(x), Y(y0) + 4);
  }
  ctx.textAlign = "right";
  ctx.textBaseline = "middle";
  for (let y = Math.ceil(y0 / step) * step; y <= y1 + 1e-9; y += step) {
    ctx.beginPath(); ctx.moveTo(X(x0), Y(y)); ctx.lineTo(X(x1), Y(y)); ctx.stroke();
    ctx.fillText(label(y, step), X(x0) - 5, Y(y));
  }
  ctx.strokeStyle = "#999";
  ctx.strokeRect(X(x0), Y(y1), k * (x1 - x0), k * (y1 - y0));
  ctx.textAlign = "center";
  ctx.textBaseline = "top";
  ctx.fillText("x (m)", X((x0 + x1) / 2), Y(y0) + 20);
  ctx.save();
  ctx.translate(14, Y((y0 + y1) / 2));
  ctx.rotate(-Math.PI / 2);
  ctx.fillText("y (m)", 0, -6);
  ctx.restore();

  // obstacles hatched with a dark outline (no robot's colour, grey included, looks like them),
  // walls thick and dark (as the run's figures draw them)
  for (const s of (S.info.world || {}).shapes || []) {
    ctx.beginPath();
    if (s.kind === "circle" || s.kind === "polygon") {
      if (s.kind === "circle") ctx.arc(X(s.points[0][0]), Y(s.points[0][1]), k * s.radius, 0, 2 * Math.PI);
      else s.points.forEach((p, i) => (i ? ctx.lineTo(X(p[0]), Y(p[1])) : ctx.moveTo(X(p[0]), Y(p[1]))));
      ctx.closePath();
      ctx.fillStyle = hatch(ctx);
      ctx.strokeStyle = OBSTACLE_EDGE; ctx.lineWidth = 2;
      ctx.fill(); ctx.stroke();
    } else {
      const [a, b] = s.points;
      ctx.moveTo(X(a[0]), Y(a[1])); ctx.lineTo(X(b[0]), Y(b[1]));
      ctx.strokeStyle = s.kind === "wall" ? "#262626" : "#595959";
      ctx.lineWidth = s.kind === "wall" ? 5 : 3.5;
      ctx.lineCap = "round";
      ctx.stroke();
      ctx.lineCap = "butt";
    }
  }

  drawTrails(ctx, W, H, X, Y);

  // goals as crosses
  for (const r of S.info.robots) {
    if (!r.goal) continue;
    const gx = X(r.goal[0]), gy = Y(r.goal[1]), c = r.name === S.own ? 9 : 6;
    ctx.strokeStyle = r.color;
    ctx.lineWidth = r.name === S.own ? 3 : 2;
    ctx.beginPath();
    ctx.moveTo(gx - c, gy - c); ctx.lineTo(gx + c, gy + c);
    ctx.moveTo(gx - c, gy + c); ctx.lineTo(gx + c, gy - c);
    ctx.stroke();
  }

  // robots: footprint disc, dashed safety disc, heading; the own robot ringed in black
  const labels = [];
  S.arenaAt = {};  // each robot's centre on the canvas (CSS px), for the tests
  for (const s of S.robots) {
    const r = S.byName[s.name];
    if (!r || s.x === null || s.y === null) continue;
    const cx = X(s.x), cy = Y(s.y), fr = k * (s.footprint_radius || r.footprint_radius);
    const mine = s.name === S.own || (S.mode === "view" && s.name === S.selected);
    S.arenaAt[s.name] = [cx, cy];
    ctx.setLineDash([6, 4]);
    ctx.strokeStyle = r.color;
    ctx.lineWidth = 1.2;
    ctx.beginPath(); ctx.arc(cx, cy, k * r.safety_radius, 0, 2 * Math.PI); ctx.stroke();
    ctx.setLineDash([]);
    ctx.globalAlpha = 0.45;
    ctx.fillStyle = r.color;
    ctx.beginPath(); ctx.arc(cx, cy, fr, 0, 2 * Math.PI); ctx.fill();
    ctx.globalAlpha = 1;
    ctx.lineWidth = mine ? 3 : 1.2;
    ctx.strokeStyle = mine ? "#000" : r.color;
    ctx.stroke();
    if (s.theta !== null) {
      ctx.beginPath();
      ctx.moveTo(cx, cy);
      ctx.lineTo(cx + 1.3 * fr * Math.cos(s.theta), cy - 1.3 * fr * Math.sin(s.theta));
      ctx.strokeStyle = "#000";
      ctx.lineWidth = mine ? 3 : 2;
      ctx.stroke();
    }
    labels.push([s.name + (mine && S.own ? " (you)" : "") + (s.arrived ? " ✓" : ""), cx, cy, fr + 2, mine, fr]);
  }
  drawCues(ctx, X, Y, k);
  placeLabels(ctx, labels, W, H);
}

// the own robot's cues: what slows it ringed (or outlined) in amber, an arrow to its free side,
// and red rings on whatever its footprint overlaps
function drawCues(ctx, X, Y, k) {
  const you = S.you;
  if (!you || !S.own || S.mode !== "live" || S.ended) { S.freeArrow = null; return; }
  const me = S.robots.find((r) => r.name === S.own);
  if (!me || me.x === null) return;
  const meInfo = S.byName[S.own] || {};
  const fp = k * (me.footprint_radius || meInfo.footprint_radius || 0.3);
  const ring = (name, color, width, dash) => {
    const r = S.robots.find((q) => q.name === name);
    if (r && r.x !== null) {
      ctx.beginPath();
      ctx.arc(X(r.x), Y(r.y), k * (r.footprint_radius || (S.byName[name] || {}).footprint_radius || 0.3) + 5, 0, 2 * Math.PI);
    } else {
      const shape = ((S.info.world || {}).shapes || []).find((q) => q.name === name);
      if (!shape) return;
      ctx.beginPath();
      if (shape.kind === "circle") ctx.arc(X(shape.points[0][0]), Y(shape.points[0][1]), k * shape.radius + 3, 0, 2 * Math.PI);
      else {
        shape.points.forEach((p, i) => (i ? ctx.lineTo(X(p[0]), Y(p[1])) : ctx.moveTo(X(p[0]), Y(p[1]))));
        if (shape.kind === "polygon") ctx.closePath();
      }
    }
    ctx.save();
    ctx.strokeStyle = color; ctx.lineWidth = width; ctx.setLineDash(dash); ctx.lineCap = "round";
    ctx.stroke();
    ctx.restore();
  };
  S.highlight = null;
  if (you.slowed_by) {
    S.highlight = you.slowed_by.name;
    ring(you.slowed_by.name, "#f0a000", 5, [8, 5]);
  }
  for (const name of you.overlap || []) ring(name, "#d0021b", 4, []);
  if ((you.overlap || []).length) ring(S.own, "#d0021b", 4, []);
  if (you.slowed_by && you.free_side && me.theta !== null) {
    // an arrow beside the robot, on its free side, pointing ahead and outward
    const sgn = (me.v_ref || 0) < 0 ? -1 : 1;
    const hx = sgn * Math.cos(me.theta), hy = -sgn * Math.sin(me.theta);  // canvas y is down
    const side = you.free_side === "left" ? 1 : -1;
    const nx = side * hy, ny = -side * hx;  // the left normal of (hx, hy) in canvas coordinates is (hy, -hx)
    const cx = X(me.x), cy = Y(me.y), d = fp + 14, L = Math.max(26, 1.6 * fp);
    const x0 = cx + nx * d, y0 = cy + ny * d;
    const x1 = x0 + hx * L * 0.6 + nx * L * 0.6, y1 = y0 + hy * L * 0.6 + ny * L * 0.6;
    ctx.save();
    ctx.strokeStyle = ctx.fillStyle = "#0a7d2c";
    ctx.lineWidth = 5; ctx.lineCap = "round";
    ctx.beginPath(); ctx.moveTo(x0, y0); ctx.quadraticCurveTo(x0 + hx * L * 0.6, y0 + hy * L * 0.6, x1, y1); ctx.stroke();
    const ax = x1 - (x0 + hx * L * 0.6), ay = y1 - (y0 + hy * L * 0.6), an = Math.hypot(ax, ay) || 1;
    const ux = ax / an, uy = ay / an;
    ctx.beginPath();
    ctx.moveTo(x1 + ux * 10, y1 + uy * 10);
    ctx.lineTo(x1 - uy * 8, y1 + ux * 8);
    ctx.lineTo(x1 + uy * 8, y1 - ux * 8);
    ctx.closePath(); ctx.fill();
    ctx.restore();
    S.freeArrow = { side: you.free_side, x0, y0, x1, y1 };
  } else {
    S.freeArrow = null;
  }
}

// Names last, over walls and discs, with a white halo. Greedy: the own robot's first, each at
// the first place around its robot (above, below, right, left, the corners; then farther out)
// whose box stays inside the canvas and clear of the boxes placed so far, else where it overlaps
// them least. The boxes are kept in S.labelRects (CSS px) for the tests.
const LABEL_H = 15;

function placeLabels(ctx, labels, W, H) {
  ctx.save();
  ctx.textAlign = "center";
  ctx.textBaseline = "middle";
  ctx.lineJoin = "round";
  labels.sort((a, b) => (b[4] ? 1 : 0) - (a[4] ? 1 : 0));
  const placed = [];
  const overlapArea = (a, b) => Math.max(0, Math.min(a.x + a.w, b.x + b.w) - Math.max(a.x, b.x)) *
    Math.max(0, Math.min(a.y + a.h, b.y + b.h) - Math.max(a.y, b.y));
  // the robots' footprints as boxes a label should not hide either (a lesser fault than a label)
  const discs = labels.map(([, cx, cy, , , fr]) => ({ x: cx - fr, y: cy - fr, w: 2 * fr, h: 2 * fr }));
  for (const [text, cx, cy, off, mine] of labels) {
    ctx.font = mine ? "bold 13px system-ui, sans-serif" : "12px system-ui, sans-serif";
    const w = ctx.measureText(text).width + 6, h = LABEL_H;
    let best = null, bestCost = Infinity;
    for (const far of [1, 1.7, 2.6]) {
      const o = off * far;
      const spots = [[0, -o - h / 2], [0, o + h / 2], [o + w / 2, 0], [-o - w / 2, 0],
        [o * 0.75 + w / 2, -o * 0.75 - h / 2], [-o * 0.75 - w / 2, -o * 0.75 - h / 2],
        [o * 0.75 + w / 2, o * 0.75 + h / 2], [-o * 0.75 - w / 2, o * 0.75 + h / 2]];
      for (const [dx, dy] of spots) {
        const box = { x: cx + dx - w / 2, y: cy + dy - h / 2, w, h };
        if (box.x < 0 || box.y < 0 || box.x + w > W || box.y + h > H) continue;
        let cost = 0;
        for (const p of placed) cost += 1000 * overlapArea(box, p);
        for (const d of discs) cost += overlapArea(box, d);
        cost += far;  // nearer is better
        if (cost < bestCost) { best = box; bestCost = cost; }
        if (cost <= far) break;
      }
      if (bestCost <= far) break;
    }
    if (!best) best = { x: Math.max(0, Math.min(W - w, cx - w / 2)), y: Math.max(0, Math.min(H - h, cy - off - h)), w, h };
    placed.push({ ...best, name: text });
    const x = best.x + w / 2, y = best.y + h / 2;
    if (Math.hypot(x - cx, y - cy) > off * 1.5 + w / 2) {  // far from its robot: a leader line
      ctx.strokeStyle = "rgba(60, 60, 60, 0.6)";
      ctx.lineWidth = 1;
      ctx.beginPath(); ctx.moveTo(cx, cy); ctx.lineTo(x, y); ctx.stroke();
    }
    ctx.strokeStyle = "rgba(255, 255, 255, 0.9)";
    ctx.lineWidth = 4;
    ctx.strokeText(text, x, y);
    ctx.fillStyle = "#111";
    ctx.fillText(text, x, y);
  }
  S.labelRects = placed;
  ctx.restore();
}

const OBSTACLE_EDGE = "#3b2f1e";
let hatchPattern = null;

// a diagonal brown hatch on a pale ground: the fill of the obstacles
function hatch(ctx) {
  if (!hatchPattern) {
    const tile = document.createElement("canvas");
    tile.width = tile.height = 8;
    const t = tile.getContext("2d");
    t.fillStyle = "#efe6d6";
    t.fillRect(0, 0, 8, 8);
    t.strokeStyle = "#8a6d45";
    t.lineWidth = 1.5;
    t.beginPath();
    t.moveTo(-2, 10); t.lineTo(10, -2);
    t.moveTo(-2, 2); t.lineTo(2, -2);
    t.moveTo(6, 10); t.lineTo(10, 6);
    t.stroke();
    hatchPattern = ctx.createPattern(tile, "repeat");
  }
  return hatchPattern;
}

// The trails live on their own canvas, drawn on incrementally: each frame adds the points since the
// last one; a new size, a grown box or a seek backwards in a playback starts it again.
const trails = { canvas: null, key: null, frame: -1, drawn: {} };

// the points of robot name's trail: [count of every point so far, getter of point j (m) or null]
function trailPoints(name) {
  if (S.run) {
    const d = S.run.robots[name];
    if (!d || !d.x) return [0, null];
    return [S.frame + 1, (j) => (d.x[j] === null || d.y[j] === null ? null : [d.x[j], d.y[j]])];
  }
  const t = S.trails[name] || [];
  const dropped = t.dropped || 0;
  return [dropped + t.length, (j) => (j < dropped ? null : t[j - dropped])];
}

function drawTrails(ctx, W, H, X, Y) {
  const dpr = window.devicePixelRatio || 1;
  const key = [W, H, dpr, ...S.bounds].join(",");
  if (!trails.canvas) trails.canvas = document.createElement("canvas");
  const c = trails.canvas;
  if (key !== trails.key || (S.run && S.frame < trails.frame)) {
    c.width = Math.round(W * dpr);
    c.height = Math.round(H * dpr);
    trails.key = key;
    trails.drawn = {};
  }
  trails.frame = S.run ? S.frame : -1;
  const tc = c.getContext("2d");
  tc.setTransform(dpr, 0, 0, dpr, 0, 0);
  tc.lineWidth = 1.5;
  tc.lineJoin = tc.lineCap = "round";  // the pieces of a trail drawn frame by frame meet smoothly
  for (const r of S.info.robots) {
    const [n, at] = trailPoints(r.name);
    const seen = trails.drawn[r.name] || { n: 0, last: null };
    if (!at || n <= seen.n) continue;
    tc.strokeStyle = r.color;
    tc.beginPath();
    let last = seen.last;
    if (last) tc.moveTo(X(last[0]), Y(last[1]));
    for (let j = seen.n; j < n; j++) {
      const p = at(j);
      if (!p) continue;
      last ? tc.lineTo(X(p[0]), Y(p[1])) : tc.moveTo(X(p[0]), Y(p[1]));
      last = p;
    }
    tc.stroke();
    trails.drawn[r.name] = { n, last };
  }
  ctx.globalAlpha = 0.8;
  ctx.drawImage(c, 0, 0, W, H);
  ctx.globalAlpha = 1;
}

function label(v, step) {
  const d = step >= 1 ? 0 : Math.min(3, Math.ceil(-Math.log10(step)));
  return (Math.abs(v) < step / 1e6 ? 0 : v).toFixed(d);
}
