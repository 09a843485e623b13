// The page of `pursuit view`: draws what the server pushes on /ws (services/view/page_frames.py).
// Plain JavaScript, no build step, nothing loaded from elsewhere.
"use strict";

const view = {
  // What the page holds; also read by the tests (window.pursuitView).
  gen: null, world: "", palette: null, map: null, trails: {}, trailPoints: 300,
  trailBudget: 30000, trailSpacing: 0.25, frame: null, frames: 0, selected: null, focus: null,
  events: [], lastEventSeq: 0, drawn: [], draws: 0, extent: null, connected: false,
};
window.pursuitView = view;

const arena = document.getElementById("arena");
const ctx = arena.getContext("2d");
const polarCanvas = document.getElementById("polar-canvas");
const $ = (id) => document.getElementById(id);
let socket = null;
let dirty = false;
let lastTable = -Infinity;

// ---------------------------------------------------------------------------- connection

function connect() {
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  socket = new WebSocket(`${scheme}://${location.host}/ws`);
  socket.onopen = () => {
    view.connected = true;
    $("connection").textContent = "live";
    $("connection").className = "ok";
    if (view.selected) send({ select: view.selected });
  };
  socket.onclose = () => {
    view.connected = false;
    $("connection").textContent = "disconnected; retrying…";
    $("connection").className = "bad";
    setTimeout(connect, 1000);
  };
  socket.onmessage = (event) => {
    let message;
    try { message = JSON.parse(event.data); } catch (e) { return; }
    const handler = handlers[message.type];
    if (handler) handler(message);
  };
}

function send(message) {
  if (socket && socket.readyState === WebSocket.OPEN) socket.send(JSON.stringify(message));
}

const handlers = {
  hello: start, reset: start,
  map: (m) => { view.map = m.map; view.extent = null; dirty = true; },
  frame: onFrame,
  focus: (m) => { if (m.robot === view.selected) { view.focus = m.status; drawPolar(); } },
  error: (m) => console.warn("pursuit view:", m.error),
};

// A new connection or a new run: forget everything and take the server's picture.
function start(m) {
  view.gen = m.gen; view.world = m.world; view.palette = m.palette; view.map = m.map;
  view.trails = m.trails || {}; view.trailPoints = m.trail_points; view.trailBudget = m.trail_budget;
  view.trailSpacing = m.trail_spacing;
  view.frame = null; view.events = []; view.lastEventSeq = 0; view.extent = null;
  view.focus = null;
  $("world").textContent = `world ${m.world}`;
  $("events").innerHTML = "";
  document.body.dataset.gen = m.gen;
  legend();
  dirty = true;
  if (view.selected) send({ select: view.selected });
}

function onFrame(f) {
  if (f.gen !== view.gen) return;
  view.frame = f; view.frames += 1;
  const spacing2 = view.trailSpacing * view.trailSpacing;
  const add = (id, x, y) => {
    const trail = view.trails[id] || (view.trails[id] = []);
    const last = trail[trail.length - 1];
    if (last && (x - last[0]) ** 2 + (y - last[1]) ** 2 < spacing2) return;
    trail.push([x, y]);
    if (trail.length > cap) trail.splice(0, trail.length - cap);
  };
  // The server's budget of trail points (page_frames.trail_cap): many robots, short trails.
  const cap = Math.min(view.trailPoints, Math.max(2, Math.floor(view.trailBudget / (f.robots.length + 1))));
  add("goal", f.goal[0], f.goal[1]);
  for (const r of f.robots) add(r[0], r[1], r[2]);
  for (const [seq, kind, robot, stamp, detail] of f.events) {
    if (seq <= view.lastEventSeq) continue;
    view.lastEventSeq = seq;
    const li = document.createElement("li");
    li.textContent = `${stamp.toFixed(2)} s ${kind}${robot ? " " + robot : ""}${detail ? ": " + detail : ""}`;
    $("events").prepend(li);
    while ($("events").children.length > 50) $("events").lastChild.remove();
  }
  $("stamp").textContent = `${f.stamp.toFixed(2)} s`;
  $("tick").textContent = f.tick;
  $("rtf").textContent = f.rtf === null ? "–" : `×${f.rtf.toFixed(2)}`;
  $("rate").textContent = f.states_per_s.toFixed(1);
  $("robots").textContent = f.robots.length;
  const captors = f.captures.map(([id, t]) => `${id} at ${t.toFixed(2)} s`);
  $("captured").textContent = `${f.captured_by.length}` + (captors.length ? ` (${captors.join(", ")})` : "");
  const now = performance.now();
  if (now - lastTable > 500) { table(f); lastTable = now; }
  dirty = true;
}

// ------------------------------------------------------------------------------- drawing

function lawColor(law) {
  const p = view.palette;
  return (p && law && p.laws[law]) || (p ? p.robot : "#2255cc");
}

function legend() {
  // Built node by node: the page's security policy forbids inline style attributes.
  const p = view.palette, box = $("legend");
  box.replaceChildren();
  const item = (color, name) => {
    const span = document.createElement("span"), swatch = document.createElement("i");
    swatch.style.background = color;
    span.append(swatch, name);
    box.append(span);
  };
  for (const [law, color] of Object.entries(p.laws)) item(color, law);
  box.append(document.createElement("br"), "outline: ");
  for (const [mode, color] of Object.entries(p.modes)) item(color, mode);
}

// World extent to fit: the map's bounds, else everything seen so far (grown, never shrunk,
// so the picture does not jitter).
function extent() {
  if (view.map && view.map.bounds) {
    const [[x0, y0], [x1, y1]] = view.map.bounds;
    return [x0, y0, x1, y1];
  }
  let e = view.extent;
  const grow = (x, y, r) => {
    if (!e) e = [x - r, y - r, x + r, y + r];
    e = [Math.min(e[0], x - r), Math.min(e[1], y - r), Math.max(e[2], x + r), Math.max(e[3], y + r)];
  };
  if (view.map) for (const o of view.map.obstacles) grow(o.x, o.y, o.radius);
  const f = view.frame;
  if (f) {
    grow(f.goal[0], f.goal[1], 2);
    for (const r of f.robots) grow(r[1], r[2], 2);
  }
  view.extent = e;
  return e || [-10, -10, 10, 10];
}

function transform() {
  const [x0, y0, x1, y1] = extent();
  const pad = 20;
  const scale = Math.min((arena.width - 2 * pad) / Math.max(x1 - x0, 1e-6),
                         (arena.height - 2 * pad) / Math.max(y1 - y0, 1e-6));
  const ox = (arena.width - scale * (x1 - x0)) / 2, oy = (arena.height - scale * (y1 - y0)) / 2;
  return { scale, px: (x) => ox + (x - x0) * scale, py: (y) => arena.height - oy - (y - y0) * scale };
}

function draw() {
  requestAnimationFrame(draw);
  if (!dirty || !view.palette) return;
  dirty = false;
  const p = view.palette, t = transform();
  ctx.clearRect(0, 0, arena.width, arena.height);
  if (view.map && view.map.bounds) {
    const [[x0, y0], [x1, y1]] = view.map.bounds;
    ctx.strokeStyle = p.bounds; ctx.lineWidth = 1;
    ctx.strokeRect(t.px(x0), t.py(y1), (x1 - x0) * t.scale, (y1 - y0) * t.scale);
  }
  ctx.fillStyle = p.obstacle;
  for (const o of (view.map ? view.map.obstacles : [])) {
    ctx.beginPath();
    if (o.kind === "polygon") {
      o.points.forEach(([x, y], i) => (i ? ctx.lineTo(t.px(x), t.py(y)) : ctx.moveTo(t.px(x), t.py(y))));
      ctx.closePath();
    } else {
      ctx.arc(t.px(o.x), t.py(o.y), o.radius * t.scale, 0, 2 * Math.PI);
    }
    ctx.fill();
  }
  const f = view.frame;
  const laws = {};
  if (f) for (const r of f.robots) laws[r[0]] = r[5];
  ctx.lineWidth = 1;
  for (const [id, trail] of Object.entries(view.trails)) {
    if (trail.length < 2) continue;
    ctx.strokeStyle = id === "goal" ? p.goal : lawColor(laws[id]);
    ctx.globalAlpha = 0.45;
    ctx.setLineDash(id === "goal" ? [4, 3] : []);
    ctx.beginPath();
    trail.forEach(([x, y], i) => (i ? ctx.lineTo(t.px(x), t.py(y)) : ctx.moveTo(t.px(x), t.py(y))));
    ctx.stroke();
  }
  ctx.globalAlpha = 1; ctx.setLineDash([]);
  view.drawn = [];
  if (!f) { view.draws += 1; return; }
  const [gx, gy] = f.goal;
  const capture = view.map ? view.map.capture_radius : 0;
  ctx.strokeStyle = p.goal;
  ctx.beginPath(); ctx.arc(t.px(gx), t.py(gy), Math.max(capture * t.scale, 2), 0, 2 * Math.PI); ctx.stroke();
  ctx.fillStyle = p.goal;
  ctx.beginPath(); ctx.arc(t.px(gx), t.py(gy), 4, 0, 2 * Math.PI); ctx.fill();
  const captors = new Set(f.captured_by);
  const size = Math.max(4, Math.min(10, 0.3 * t.scale));
  for (const [id, x, y, theta, radius, law, mode] of f.robots) {
    const X = t.px(x), Y = t.py(y), r = Math.max(size, radius * t.scale);
    ctx.save();
    ctx.translate(X, Y); ctx.rotate(-theta);
    ctx.beginPath(); ctx.moveTo(1.8 * r, 0); ctx.lineTo(-r, 0.9 * r); ctx.lineTo(-r, -0.9 * r); ctx.closePath();
    ctx.fillStyle = lawColor(law); ctx.fill();
    const outline = captors.has(id) ? "captured" : mode;
    ctx.lineWidth = outline === "avoidance" || outline === "captured" ? 2.5 : 1;
    ctx.strokeStyle = (outline && p.modes[outline]) || "#000";
    ctx.stroke();
    ctx.restore();
    if (id === view.selected) {
      ctx.strokeStyle = "#ff6f00"; ctx.lineWidth = 2;
      ctx.beginPath(); ctx.arc(X, Y, 2.6 * r, 0, 2 * Math.PI); ctx.stroke();
    }
    if (f.robots.length <= 60) { ctx.fillStyle = "#333"; ctx.font = "11px sans-serif"; ctx.fillText(id, X + r + 2, Y - r); }
    view.drawn.push([id, X, Y]);
  }
  if (view.selected && view.focus && view.focus.waypoint) {
    const me = f.robots.find((r) => r[0] === view.selected);
    if (me) {
      const [ax, ay] = view.focus.waypoint;
      ctx.strokeStyle = p.modes.avoidance; ctx.setLineDash([3, 3]); ctx.lineWidth = 1.5;
      ctx.beginPath(); ctx.moveTo(t.px(me[1]), t.py(me[2])); ctx.lineTo(t.px(ax), t.py(ay)); ctx.stroke();
      ctx.setLineDash([]); ctx.fillStyle = p.modes.avoidance; ctx.fillText("A", t.px(ax) + 4, t.py(ay) - 4);
    }
  }
  view.draws += 1;
}

// Text from the wire goes into HTML escaped (a robot id is any string in a WorldState).
const esc = (v) => String(v ?? "–").replace(/[&<>"']/g, (c) => `&#${c.charCodeAt(0)};`);

function table(f) {
  const rows = f.robots.slice().sort((a, b) => (a[8] ?? 1e9) - (b[8] ?? 1e9));
  const shown = rows.slice(0, 200);
  $("table-note").textContent = rows.length > shown.length ? `(nearest ${shown.length} of ${rows.length})` : "";
  const fmt = (v, d) => (v === null || v === undefined ? "–" : v.toFixed(d));
  $("table").tBodies[0].innerHTML = shown.map(([id, , , , , law, mode, alpha, range]) =>
    `<tr data-robot="${esc(id)}"${id === view.selected ? ' class="selected"' : ""}><td>${esc(id)}</td>` +
    `<td>${esc(law)}</td><td>${fmt(alpha, 3)}</td><td>${esc(mode)}</td><td>${fmt(range, 2)}</td></tr>`).join("");
}

// ------------------------------------------------------------------------- polar diagram

// H1: directions blocked by obstacles on the goal's side; H2: the escape half, directions
// more than π/2 from the line of sight λ; H = H1 ∪ H2. The same rule as `pursuit plot`
// (services/plot/command.py, polar_histograms), from the blocked sectors of the AgentStatus.
const BINS = 180;

function covered(sectors) {
  const bins = new Array(BINS).fill(false), step = 2 * Math.PI / BINS, tau = 2 * Math.PI;
  for (const [start, end] of sectors) {
    let width = ((end - start) % tau + tau) % tau;
    if (width === 0 && end !== start) width = tau;
    for (let i = 0; i < BINS; i++) {
      const c = (i + 0.5) * step;
      if ((((c - start) % tau) + tau) % tau < width) bins[i] = true;
    }
  }
  return bins;
}

function drawPolar() {
  const box = $("polar");
  if (!view.selected) { box.hidden = true; return; }
  box.hidden = false;
  box.dataset.robot = view.selected;
  $("polar-robot").textContent = view.selected;
  const g = polarCanvas.getContext("2d"), W = polarCanvas.width, H = polarCanvas.height;
  g.clearRect(0, 0, W, H);
  const s = view.focus;
  box.dataset.blocked = s ? s.blocked.length : "";
  if (!s) { $("polar-info").textContent = "no status from this robot's agent yet"; return; }
  const escape = covered([[s.los + Math.PI / 2, s.los + 3 * Math.PI / 2]]);
  const blocked = covered(s.blocked);
  const diagrams = {
    H1: blocked.map((b, i) => b && !escape[i]), H2: escape, H: blocked.map((b, i) => b || escape[i]),
  };
  const R = Math.min(W / 3, H) / 2 - 14, step = 2 * Math.PI / BINS;
  Object.entries(diagrams).forEach(([name, bins], k) => {
    const cx = W / 6 + k * W / 3, cy = H / 2 + 6;
    g.strokeStyle = "#bbb"; g.lineWidth = 1;
    g.beginPath(); g.arc(cx, cy, R, 0, 2 * Math.PI); g.stroke();
    g.fillStyle = view.palette.blocked;
    bins.forEach((on, i) => {
      if (!on) return;
      g.beginPath(); g.moveTo(cx, cy); g.arc(cx, cy, R, -(i + 1) * step, -i * step); g.closePath(); g.fill();
    });
    const ray = (angle, color) => {
      g.strokeStyle = color; g.lineWidth = 2;
      g.beginPath(); g.moveTo(cx, cy); g.lineTo(cx + R * Math.cos(angle), cy - R * Math.sin(angle)); g.stroke();
    };
    ray(s.los, view.palette.goal);
    ray(s.theta_star, "#1565c0");
    g.fillStyle = "#222"; g.font = "12px sans-serif"; g.fillText(name, cx - R, 12);
  });
  $("polar-info").textContent =
    `mode ${s.mode}, law ${s.law}, α ${s.alpha.toFixed(3)} rad, range ${s.range.toFixed(2)} m, ` +
    `λ ${s.los.toFixed(2)} (red), θ* ${s.theta_star.toFixed(2)} (blue), λ̇ ${s.los_rate.toFixed(3)} rad/s` +
    (s.detour ? `, detour ${s.detour}` : "") + `; ${s.blocked.length} blocked sectors`;
  view.polarDraws = (view.polarDraws || 0) + 1;
}

function select(id) {
  view.selected = id; view.focus = null;
  send({ select: id });
  drawPolar();
  if (view.frame) table(view.frame);
  dirty = true;
}

arena.addEventListener("click", (event) => {
  const rect = arena.getBoundingClientRect();
  const x = (event.clientX - rect.left) * arena.width / rect.width;
  const y = (event.clientY - rect.top) * arena.height / rect.height;
  let best = null, bestD = 15 * 15;
  for (const [id, X, Y] of view.drawn) {
    const d = (X - x) ** 2 + (Y - y) ** 2;
    if (d < bestD) { best = id; bestD = d; }
  }
  if (best) select(best);
});
$("table").addEventListener("click", (event) => {
  const row = event.target.closest("tr[data-robot]");
  if (row) select(row.dataset.robot);
});
$("polar-close").addEventListener("click", () => select(null));

connect();
requestAnimationFrame(draw);
