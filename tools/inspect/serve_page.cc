// The page of vtim-inspect serve: one HTML file, no framework. A canvas shows the
// layer over the visible box (one raster pixel per screen pixel or per soil column,
// whichever is coarser), panned by dragging and zoomed by the wheel; a colour bar
// gives the layer's range in its unit; shift-drag draws a line whose profile is
// plotted below; "live" asks about once a second whether the soil version changed
// and redraws when it did. The view is kept in the URL's #fragment (a link shows the
// same view); #...&probe=x,y;x,y writes the canvas colour at those world points into
// #probe (for tests and for reading a colour off exactly); #...&line=x0,y0,x1,y1 draws
// that profile.
#include "serve.h"

namespace vtim::inspect {

const char* const kServePage = R"PAGE(<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>vtim terrain view</title>
<style>
body{font:13px system-ui,sans-serif;margin:0;display:flex;flex-direction:column;height:100vh;background:#f4f4f4}
#bar{padding:6px;display:flex;gap:10px;align-items:center;flex-wrap:wrap;background:#e6e6e6}
#main{flex:1;display:flex;min-height:0}
#map{flex:1;position:relative;min-width:0}
#view{position:absolute;inset:0;width:100%;height:100%;cursor:grab;background:#bbb}
#side{width:300px;padding:6px;overflow:auto;border-left:1px solid #ccc}
#cbar{display:grid;grid-template-columns:auto 1fr auto;gap:2px 6px;margin:4px 0 8px}
#cbar canvas{grid-column:1/4;width:100%}
#cbar canvas{border:1px solid #888;height:16px}
#cbar-unit{text-align:center}
#profile{width:100%;height:170px;border-top:1px solid #ccc;background:#fff}
#status,#probe{display:none}
#error{color:#b00}
table{border-collapse:collapse;font-size:11px}td,th{padding:1px 4px;border-bottom:1px solid #ddd;text-align:left}
</style></head><body>
<div id="bar">
 <label>terrain <select id="terrain"></select></label>
 <label>layer <select id="layer">
  <option value="dz">change in height</option><option value="berm">berm</option>
  <option value="density">density change at depth</option><option value="energy">energy</option>
  <option value="relief">relief (deformed height)</option></select></label>
 <label>depth <input id="depth" type="number" step="0.01" min="0" value="0.05" style="width:5em"> m</label>
 <label>state <select id="state"></select></label>
 <label>minus <select id="compare"><option value="">(nothing)</option></select></label>
 <label><input id="live" type="checkbox" checked> live</label>
 <button id="fit">whole terrain</button> <button id="ruts">disturbed area</button>
 <span>drag: pan, wheel: zoom, shift-drag: profile</span>
</div>
<div id="main"><div id="map"><canvas id="view"></canvas></div>
<div id="side">
 <b id="title"></b>
 <div id="cbar"><canvas id="cbar-canvas" width="280" height="16"></canvas>
  <span id="cbar-min"></span><span id="cbar-unit"></span><span id="cbar-max"></span></div>
 <div id="cursor"></div><div id="error"></div><div id="status"></div><pre id="probe"></pre>
 <b>sessions</b><table id="sessions"></table>
</div></div>
<canvas id="profile"></canvas>
<script>
"use strict";
const $ = id => document.getElementById(id);
const view = $("view"), ctx = view.getContext("2d");
let terrains = [], T = null;          // the terrain shown
let cx = 0, cy = 0, scale = 1;        // world centre of the canvas, m per canvas pixel
let data = null, image = null;        // the last layer answered and its picture
let pending = false, line = null, profileData = null;
const hash = new URLSearchParams(location.hash.slice(1));

// A perceptual ramp (dark blue, teal, green, yellow) for every layer: low values dark.
const STOPS = [[48,18,59],[40,98,210],[28,170,200],[60,200,120],[180,220,60],[250,230,40]];
function colour(t) {
  t = Math.min(1, Math.max(0, t)) * (STOPS.length - 1);
  const i = Math.min(STOPS.length - 2, Math.floor(t)), f = t - i, a = STOPS[i], b = STOPS[i + 1];
  return [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2])];
}
function fmt(v) { return Math.abs(v) < 1e-12 ? "0" : Number(v.toPrecision(4)).toString(); }

function fitCanvas() {
  const r = view.getBoundingClientRect(), p = $("profile"), q = p.getBoundingClientRect();
  if (view.width === Math.round(r.width) && view.height === Math.round(r.height) &&
      p.width === Math.round(q.width) && p.height === Math.round(q.height)) return false;
  view.width = Math.max(1, Math.round(r.width)); view.height = Math.max(1, Math.round(r.height));
  p.width = Math.max(1, Math.round(q.width)); p.height = Math.max(1, Math.round(q.height));
  return true;
}
function fitBox(x0, y0, x1, y1) {
  cx = (x0 + x1) / 2; cy = (y0 + y1) / 2;
  scale = Math.max((x1 - x0) / view.width, (y1 - y0) / view.height) * 1.02;
}
const toScreen = (x, y) => [(x - cx) / scale + view.width / 2, view.height / 2 - (y - cy) / scale];
const toWorld = (sx, sy) => [cx + (sx - view.width / 2) * scale, cy - (sy - view.height / 2) * scale];

function params() {
  const p = new URLSearchParams({terrain: T.name, layer: $("layer").value, snapshot: $("state").value});
  if ($("layer").value === "density") p.set("depth", $("depth").value);
  if ($("compare").value) p.set("compare", $("compare").value);
  return p;
}
function saveHash() {
  const h = new URLSearchParams({terrain: T.name, layer: $("layer").value, state: $("state").value,
                                 view: [cx, cy, scale].map(v => +v.toPrecision(8)).join(",")});
  if ($("layer").value === "density") h.set("depth", $("depth").value);
  if ($("compare").value) h.set("compare", $("compare").value);
  if (hash.get("probe")) h.set("probe", hash.get("probe"));
  if (line) h.set("line", line.map(v => +v.toFixed(3)).join(","));
  history.replaceState(null, "", "#" + h.toString());
}

// The visible box, inside the extent; the raster's pixel is a screen pixel or a column.
function request(since) {
  fitCanvas();
  const e = T.extent;
  const [wx0, wy1] = toWorld(0, 0), [wx1, wy0] = toWorld(view.width, view.height);
  const x0 = Math.max(e[0], wx0), y0 = Math.max(e[1], wy0), x1 = Math.min(e[2], wx1), y1 = Math.min(e[3], wy1);
  if (!(x1 > x0 && y1 > y0)) { data = null; draw(); return Promise.resolve(); }
  const p = params();
  p.set("bbox", [x0, y0, x1, y1].map(v => v.toFixed(4)).join(","));
  p.set("px", Math.max(T.spacing, scale).toPrecision(6));
  const key = p.toString();
  if (since && data && data.key === key) p.set("since", data.version);
  pending = true;
  return fetch("api/layer?" + p).then(r => r.json()).then(j => {
    pending = false;
    if (j.error) { $("error").textContent = j.error; return; }
    $("error").textContent = "";
    if (j.unchanged) return;
    const bytes = Uint8Array.from(atob(j.values), c => c.charCodeAt(0));
    j.values = new Float32Array(bytes.buffer);
    j.key = key;
    data = j; image = picture(j); draw();
    if (line) profile();
  }).catch(err => { pending = false; $("error").textContent = String(err); });
}

function picture(d) {
  const c = document.createElement("canvas"); c.width = d.nx; c.height = d.ny;
  const g = c.getContext("2d"), img = g.createImageData(d.nx, d.ny), span = d.max - d.min;
  for (let j = 0; j < d.ny; ++j) for (let i = 0; i < d.nx; ++i) {
    const v = d.values[j * d.nx + i], rgb = colour(span > 0 ? (v - d.min) / span : 0.5);
    const o = ((d.ny - 1 - j) * d.nx + i) * 4;  // row 0 is the south row: the canvas' bottom
    img.data[o] = rgb[0]; img.data[o + 1] = rgb[1]; img.data[o + 2] = rgb[2]; img.data[o + 3] = 255;
  }
  g.putImageData(img, 0, 0);
  return c;
}

function draw() {
  ctx.fillStyle = "#bbb"; ctx.fillRect(0, 0, view.width, view.height);
  if (!T) return;
  const e = T.extent, [ex0, ey1] = toScreen(e[0], e[3]), [ex1, ey0] = toScreen(e[2], e[1]);
  ctx.fillStyle = "#ddd"; ctx.fillRect(ex0, ey1, ex1 - ex0, ey0 - ey1);
  if (data && image) {
    const [sx0, sy1] = toScreen(data.x0, data.y0 + data.ny * data.px), [sx1, sy0] = toScreen(data.x0 + data.nx * data.px, data.y0);
    ctx.imageSmoothingEnabled = false;
    ctx.drawImage(image, sx0, sy1, sx1 - sx0, sy0 - sy1);
  }
  if (line) {
    const a = toScreen(line[0], line[1]), b = toScreen(line[2], line[3]);
    ctx.strokeStyle = "#f0f"; ctx.lineWidth = 2; ctx.beginPath(); ctx.moveTo(a[0], a[1]); ctx.lineTo(b[0], b[1]); ctx.stroke();
  }
  colourBar(); status(); probe();
}

function colourBar() {
  const c = $("cbar-canvas"), g = c.getContext("2d");
  for (let i = 0; i < c.width; ++i) { const rgb = colour(i / (c.width - 1)); g.fillStyle = `rgb(${rgb})`; g.fillRect(i, 0, 1, c.height); }
  $("cbar-min").textContent = data ? fmt(data.min) : "";
  $("cbar-max").textContent = data ? fmt(data.max) : "";
  $("cbar-unit").textContent = data ? data.unit : "";
  const names = {dz: "change in height", berm: "berm", density: "density change", energy: "energy per area",
                 relief: "relief (height)"};
  $("title").textContent = data ? names[data.layer] + (data.layer === "density" ? " at " + fmt(data.depth) + " m" : "") +
    ", " + data.state + (data.compare ? " minus " + data.compare : "") : "";
}
function status() {
  $("status").textContent = data ? JSON.stringify({layer: data.layer, state: data.state, compare: data.compare,
    version: data.version, min: data.min, max: data.max, unit: data.unit, x0: data.x0, y0: data.y0, nx: data.nx,
    ny: data.ny, px: data.px,
    profile: profileData ? profileData.distance.length : 0, canvas: [view.width, view.height]}) : "";
}
// #probe=x,y;x,y: the colour the canvas shows at those world points.
function probe() {
  const spec = hash.get("probe");
  if (!spec || !data) return;
  const out = [];
  for (const pt of spec.split(";")) {
    const [x, y] = pt.split(",").map(Number), [sx, sy] = toScreen(x, y);
    const px = ctx.getImageData(Math.round(sx), Math.round(sy), 1, 1).data;
    out.push(`${x},${y}: ${px[0]},${px[1]},${px[2]}`);
  }
  $("probe").textContent = out.join("\n");
}

function profile() {
  const p = new URLSearchParams({terrain: T.name, snapshot: $("state").value,
    from: line[0].toFixed(3) + "," + line[1].toFixed(3), to: line[2].toFixed(3) + "," + line[3].toFixed(3)});
  fetch("api/profile?" + p).then(r => r.json()).then(j => {
    if (j.error) { $("error").textContent = j.error; return; }
    profileData = j; plotProfile(); status();
  });
}
function plotProfile() {
  const c = $("profile"), g = c.getContext("2d"), j = profileData;
  g.fillStyle = "#fff"; g.fillRect(0, 0, c.width, c.height);
  if (!j || j.distance.length < 2) return;
  // Left: the surfaces before (grey) and after (black); right: the change, its own scale.
  const L = 60, R = 10, Tp = 18, B = 18, d1 = j.distance[j.distance.length - 1], w = (c.width - L - R - 70) / 2;
  const panel = (x0, keys, styles, unit, title) => {
    const all = keys.flatMap(k => j[k]);
    const lo = Math.min(...all), hi = Math.max(...all), span = Math.max(hi - lo, 1e-6);
    const X = d => x0 + d / d1 * w, Y = z => Tp + (hi - z) / span * (c.height - Tp - B);
    g.fillStyle = "#000"; g.font = "11px sans-serif";
    g.fillText(fmt(hi) + " " + unit, x0 - L + 2, Tp + 4); g.fillText(fmt(lo) + " " + unit, x0 - L + 2, c.height - B);
    g.fillText("0", x0, c.height - 4); g.fillText(fmt(d1) + " m", x0 + w - 40, c.height - 4);
    g.fillText(title, x0, 12);
    g.strokeStyle = "#ccc"; g.strokeRect(x0, Tp, w, c.height - Tp - B);
    keys.forEach((key, n) => {
      g.strokeStyle = styles[n]; g.lineWidth = 1.5; g.beginPath();
      j.distance.forEach((d, i) => i ? g.lineTo(X(d), Y(j[key][i])) : g.moveTo(X(d), Y(j[key][i])));
      g.stroke();
    });
  };
  panel(L, ["before", "after"], ["#999", "#000"], "m", "surface before (grey) and after (black) along the line");
  panel(L + w + 70 + L - 60, ["change"], ["#1a5fd0"], "m",
        "change in height, deepest " + fmt(Math.min(...j.change)) + " m");
}

function sessions() {
  const rows = ["<tr><th>session</th><th>steps</th><th>energy J</th><th>end</th></tr>"];
  for (const s of T.sessions) {
    const esc = t => String(t).replace(/[&<>"]/g, c => ({"&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;"}[c]));
    rows.push(`<tr title="${esc(s.id)} opened ${esc(s.opened)}"><td>${esc(s.name || s.id)}</td><td>${s.steps}</td>` +
              `<td>${fmt(s.energy)}</td><td>${esc(s.end || "open")}</td></tr>`);
  }
  $("sessions").innerHTML = rows.join("");
}
function fillStates(keep) {
  for (const [id, first] of [["state", null], ["compare", ""]]) {
    const sel = $(id), was = keep ? sel.value : (id === "state" ? hash.get("state") || "current" : hash.get("compare") || "");
    sel.innerHTML = first === null ? "" : '<option value="">(nothing)</option>';
    for (const s of T.states) sel.add(new Option(s, s));
    sel.value = [...sel.options].some(o => o.value === was) ? was : (first === null ? "current" : "");
  }
}
function chooseTerrain(name, fromHash) {
  T = terrains.find(t => t.name === name) || terrains[0];
  if (!T) { $("error").textContent = "the database has no terrain"; return; }
  fillStates(!fromHash); sessions();
  const v = fromHash && hash.get("view") ? hash.get("view").split(",").map(Number) : null;
  if (v && v.length === 3 && v.every(Number.isFinite) && v[2] > 0) { [cx, cy, scale] = v; } else { fitBox(...T.extent); }
  data = null; line = null;
  const l = fromHash && hash.get("line") ? hash.get("line").split(",").map(Number) : null;
  if (l && l.length === 4 && l.every(Number.isFinite)) line = l;
  request(false).then(saveHash);
}
function refreshTerrains() {
  return fetch("api/terrains").then(r => r.json()).then(j => {
    terrains = j.terrains || [];
    const now = T && terrains.find(t => t.name === T.name);
    if (now) { T = now; fillStates(true); sessions(); }
    return j;
  });
}

// Pan, zoom, profile line.
let drag = null;
view.addEventListener("mousedown", e => {
  const w = toWorld(e.offsetX, e.offsetY);
  drag = {sx: e.offsetX, sy: e.offsetY, cx, cy, profile: e.shiftKey, w};
  if (e.shiftKey) line = [w[0], w[1], w[0], w[1]];
});
view.addEventListener("mousemove", e => {
  const w = toWorld(e.offsetX, e.offsetY);
  if (data) {
    const i = Math.floor((w[0] - data.x0) / data.px), j = Math.floor((w[1] - data.y0) / data.px);
    const v = i >= 0 && j >= 0 && i < data.nx && j < data.ny ? fmt(data.values[j * data.nx + i]) + " " + data.unit : "";
    $("cursor").textContent = `x ${w[0].toFixed(2)}, y ${w[1].toFixed(2)} m  ${v}`;
  }
  if (!drag) return;
  if (drag.profile) { line[2] = w[0]; line[3] = w[1]; draw(); return; }
  cx = drag.cx - (e.offsetX - drag.sx) * scale; cy = drag.cy + (e.offsetY - drag.sy) * scale; draw();
});
window.addEventListener("mouseup", () => {
  if (!drag) return;
  const wasProfile = drag.profile; drag = null;
  if (wasProfile) { if (Math.hypot(line[2] - line[0], line[3] - line[1]) > 0) { profile(); saveHash(); } return; }
  request(false).then(saveHash);
});
view.addEventListener("wheel", e => {
  e.preventDefault();
  const [wx, wy] = toWorld(e.offsetX, e.offsetY), f = Math.exp(e.deltaY * 0.002);
  scale = Math.max(T.spacing / 8, scale * f);
  cx = wx - (e.offsetX - view.width / 2) * scale; cy = wy + (e.offsetY - view.height / 2) * scale;
  draw(); clearTimeout(view.zoomTimer); view.zoomTimer = setTimeout(() => request(false).then(saveHash), 150);
}, {passive: false});
for (const id of ["layer", "depth", "state", "compare"]) $(id).addEventListener("change", () => request(false).then(saveHash));
$("terrain").addEventListener("change", () => chooseTerrain($("terrain").value, false));
$("fit").addEventListener("click", () => { fitBox(...T.extent); request(false).then(saveHash); });
// The disturbed area: the layer's box with no bbox is the touched columns and 1 m around them.
$("ruts").addEventListener("click", () => {
  const p = params(); p.set("layer", "dz"); p.delete("compare");
  fetch("api/layer?" + p).then(r => r.json()).then(j => {
    if (j.error) { $("error").textContent = j.error; return; }
    fitBox(j.x0, j.y0, j.x0 + j.nx * j.px, j.y0 + j.ny * j.px); request(false).then(saveHash);
  });
});
// The map's box changes with the window and when the tool bar wraps: redraw at the new size.
new ResizeObserver(() => {
  if (!fitCanvas() || !T) return;
  draw(); plotProfile();
  clearTimeout(view.sizeTimer); view.sizeTimer = setTimeout(() => request(false), 100);
}).observe($("map"));

// Live: about once a second, redraw when the soil version changed; the sessions and
// snapshots every few seconds.
let tick = 0;
setInterval(() => {
  if (!$("live").checked || !T || pending || drag) return;
  request(true);
  if (++tick % 5 === 0) refreshTerrains();
}, 1000);

fitCanvas();
if (hash.get("layer")) $("layer").value = hash.get("layer");
if (hash.get("depth")) $("depth").value = hash.get("depth");
if (hash.get("live") === "0") $("live").checked = false;
refreshTerrains().then(() => {
  for (const t of terrains) $("terrain").add(new Option(t.name, t.name));
  $("terrain").value = hash.get("terrain") || (terrains[0] && terrains[0].name);
  chooseTerrain($("terrain").value, true);
}).catch(err => { $("error").textContent = String(err); });
</script></body></html>
)PAGE";

}  // namespace vtim::inspect
