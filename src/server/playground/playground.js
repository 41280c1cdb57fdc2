"use strict";
// The request is the one source of truth: every control writes its JSON
// path into it, the textarea shows it, and the preview is its POST.
const NS_MIN = 1, NS_MAX = 10000;
const state = {
  geometry: "sphere", floor: true, shadows: false, width: 480, height: 360, samples: 1,
  camera: { position: [0, 1, 4.5], target: [0, 0, 0] },
  material: { ka: "#cc3322", kd: "#cc3322", ks: 0.5, ns: 64 },
  lights: [
    { kind: "point", position: [3, 3, 4], intensity: 1 },
    { kind: "point", position: [-4, 2, 2], intensity: 0.3 }
  ]
};
const $ = (id) => document.getElementById(id);
const preview = $("preview"), requestBox = $("request"), errorBox = $("error"), statusBox = $("status");

// JSON paths in the contract's notation: "lights[1].cutoff_deg".
function pathParts(path) { return path.replace(/\[(\d+)\]/g, ".$1").split(".").filter(Boolean); }
function getPath(obj, path) { return pathParts(path).reduce((o, k) => (o == null ? undefined : o[k]), obj); }
function setPath(obj, path, value) {
  const parts = pathParts(path); let o = obj;
  for (const k of parts.slice(0, -1)) { if (o[k] == null) o[k] = {}; o = o[k]; }
  o[parts[parts.length - 1]] = value;
}
const nsToSlider = (ns) => Math.round(1000 * Math.log(Math.min(Math.max(ns, NS_MIN), NS_MAX) / NS_MIN) / Math.log(NS_MAX / NS_MIN));
const sliderToNs = (v) => Math.round(NS_MIN * Math.pow(NS_MAX / NS_MIN, v / 1000) * 10) / 10;
// A colour as the contract's sRGB hex, for the colour picker; a number or a
// linear triple shows as its nearest hex only if it is one.
const isHex = (c) => typeof c === "string" && /^#[0-9a-fA-F]{6}$/.test(c);
const hexOf = (c) => isHex(c) ? c.toLowerCase() : (typeof c === "string" && /^#[0-9a-fA-F]{3}$/.test(c) ? "#" + [...c.slice(1)].map(d => d + d).join("").toLowerCase() : "#808080");

function lightRow(i, light) {
  const kind = light.kind || "point";
  const pos = light.position || [3, 3, 4];
  const div = document.createElement("fieldset");
  div.className = "light";
  div.innerHTML = `<legend>light ${i}</legend>
    <div class="row"><label for="l${i}-kind">kind</label>
      <select id="l${i}-kind" name="lights[${i}].kind"><option>point</option><option>spot</option><option>directional</option></select></div>
    <div class="row"><label for="l${i}-int">intensity</label>
      <div class="wide"><input id="l${i}-int" name="lights[${i}].intensity" type="range" min="0" max="4" step="0.05"><output for="l${i}-int"></output></div></div>
    ${kind === "directional" ? "" : `<div class="row"><span id="l${i}-pos-label">position</span><div class="xyz" role="group" aria-labelledby="l${i}-pos-label">
      ${[0, 1, 2].map(k => `<input aria-label="position ${"xyz"[k]}" name="lights[${i}].position[${k}]" type="number" step="0.5" value="${pos[k]}">`).join("")}</div></div>`}
    ${kind === "spot" ? `<div class="row"><label for="l${i}-cut">cone (deg)</label>
      <div class="wide"><input id="l${i}-cut" name="lights[${i}].cutoff_deg" type="range" min="1" max="90" step="1"><output for="l${i}-cut"></output></div></div>` : ""}
    <button type="button" data-remove="${i}">Remove light ${i}</button>`;
  return div;
}

// Controls from the state (after an edit of the textarea, or a light added).
function syncControls() {
  $("c-rig").value = typeof state.lights === "string" ? state.lights : "";
  const list = $("light-list"); list.innerHTML = "";
  (Array.isArray(state.lights) ? state.lights : []).forEach((l, i) => list.appendChild(lightRow(i, l || {})));
  for (const el of document.querySelectorAll("#controls [name]")) {
    const name = el.name; let v = getPath(state, name);
    if (el.type === "checkbox") el.checked = v === true || (name === "floor" && v != null && v !== false);
    else if (name === "material.ns") el.value = nsToSlider(typeof v === "number" ? v : 64);
    else if (el.type === "color") el.value = hexOf(v);
    else if (name === "samples") el.value = v === "auto" ? "auto" : "1";
    else if (name === "output.view") el.value = v || "standard";
    else if (name === "output.space") el.value = v || "srgb";
    else if (name.endsWith(".kind")) el.value = v || "point";
    else if (name.endsWith(".cutoff_deg")) el.value = typeof v === "number" ? v : 30;
    else if (name.endsWith(".intensity")) el.value = typeof v === "number" ? v : 1;
    else if (v != null && typeof v !== "object") el.value = v;
    showOutput(el);
  }
}
function showOutput(el) {
  const out = el.parentElement && el.parentElement.querySelector("output");
  if (!out) return;
  // ns shows the request's value: the slider's steps are log-spaced.
  out.textContent = el.name === "material.ns" ? "ns " + getPath(state, "material.ns") : el.value;
}
// A control's value into the state.
function readControl(el) {
  const name = el.name;
  let v;
  if (el.type === "checkbox") v = el.checked;
  else if (name === "material.ns") v = sliderToNs(Number(el.value));
  else if (name === "samples") v = el.value === "auto" ? "auto" : 1;
  else if (name === "output.view" || name === "output.space") {
    // The defaults leave the field out: the request stays the one it was.
    const dflt = name === "output.view" ? "standard" : "srgb";
    if (el.value === dflt) { if (state.output) delete state.output[name.slice(7)]; if (state.output && !Object.keys(state.output).length) delete state.output; showOutput(el); changed(); return; }
    v = el.value;
  }
  else if (el.type === "range" || el.type === "number") v = Number(el.value);
  else v = el.value;
  if (name.endsWith(".kind")) {
    // A kind takes the fields it allows (contract: position for point and
    // spot, direction for spot and directional, a cone for spot).
    const i = Number(name.match(/\d+/)[0]), old = state.lights[i] || {};
    const light = { kind: v, intensity: old.intensity == null ? 1 : old.intensity };
    if (v !== "directional") light.position = old.position || [3, 3, 4];
    if (v === "spot") { light.direction = [-light.position[0], -light.position[1], -light.position[2]]; light.cutoff_deg = 30; }
    if (v === "directional") light.direction = [0, -1, -1];
    state.lights[i] = light;
    syncControls();
  } else {
    setPath(state, name, v);
  }
  showOutput(el);
  changed();
}

function bodyText(format) {
  const request = format ? Object.assign({}, state, { output: Object.assign({}, state.output, { format }) }) : state;
  return JSON.stringify(request);
}
function changed() {
  requestBox.value = JSON.stringify(state, null, 2);
  updateCurl();
  schedule();
}
function updateCurl() {
  const body = bodyText().replace(/'/g, "'\\''");
  // The key itself is never shown: the command reads it from the shell.
  const auth = apiKey() ? `-H "Authorization: Bearer $SWATCH_API_KEY" ` : "";
  $("curl").textContent = `curl -s ${auth}-H 'Content-Type: application/json' --data-binary '${body}' ${location.origin}/v1/render -o preview.png`;
}

// Rendering: debounced, and a newer request aborts the one in flight.
let timer = 0, inFlight = null, shown = null;
function schedule() { clearTimeout(timer); timer = setTimeout(render, 120); }
function markErrors(path) {
  for (const el of document.querySelectorAll("[aria-invalid=true]")) el.removeAttribute("aria-invalid");
  for (const el of document.querySelectorAll(".field-error")) el.remove();
  if (!path) return;
  // The control of the path, or of the nearest enclosing path that has one.
  let parts = path, el = null;
  while (parts && !(el = document.querySelector(`#controls [name="${CSS.escape(parts)}"]`))) {
    parts = parts.replace(/(\[\d+\]|\.[^.[\]]+)$/, "");
  }
  if (!el) return;
  el.setAttribute("aria-invalid", "true");
  const note = document.createElement("div");
  note.className = "field-error"; note.textContent = path;
  el.closest(".row") ? el.closest(".row").appendChild(note) : el.after(note);
}
// With keys set on the service (contract 7.5) the render route answers 401:
// the page then asks for a key, keeps it for this tab only (sessionStorage,
// gone when the tab closes) and sends it as a bearer key.
const KEY_ITEM = "swatch-api-key";
function apiKey() { try { return sessionStorage.getItem(KEY_ITEM) || ""; } catch (_) { return ""; } }
function renderHeaders(accept) {
  const headers = { "Content-Type": "application/json" };
  if (accept) headers.Accept = accept;
  const key = apiKey();
  if (key) headers.Authorization = "Bearer " + key;
  return headers;
}
function askForKey() {
  $("key-form").hidden = false;
  $("api-key").focus();
}
$("key-form").addEventListener("submit", (e) => {
  e.preventDefault();
  const key = $("api-key").value.trim();
  try { sessionStorage.setItem(KEY_ITEM, key); } catch (_) {}
  $("api-key").value = "";
  $("key-form").hidden = true;
  updateCurl(); render();
});
$("controls").addEventListener("submit", (e) => e.preventDefault());
async function render() {
  if (inFlight) inFlight.abort();
  const controller = new AbortController(); inFlight = controller;
  const body = bodyText();
  statusBox.textContent = "rendering…";
  try {
    const response = await fetch("/v1/render", {
      method: "POST", headers: renderHeaders("image/png"),
      body, signal: controller.signal
    });
    if (response.status === 401) askForKey();
    if (!response.ok) {
      let e = { error: response.statusText };
      try { e = await response.json(); } catch (_) {}
      errorBox.textContent = e.path ? `${e.path}: ${e.error}` : e.error;
      markErrors(e.path);
      statusBox.textContent = `HTTP ${response.status}`;
      return;
    }
    const blob = await response.blob();
    if (controller.signal.aborted) return;
    const timing = response.headers.get("server-timing") || "";
    const ms = [...timing.matchAll(/dur=([0-9.]+)/g)].reduce((s, m) => s + Number(m[1]), 0);
    const url = URL.createObjectURL(blob);
    preview.onload = () => { if (shown) URL.revokeObjectURL(shown); shown = url; };
    preview.src = url;
    const last = preview.dataset.body;
    preview.dataset.body = body;
    if (last && last !== body) compareWith(last, body);
    errorBox.textContent = ""; markErrors(null);
    statusBox.textContent = `rendered in ${ms.toFixed(1)} ms (Server-Timing: ${timing})`;
  } catch (e) {
    if (e.name !== "AbortError") { errorBox.textContent = String(e); statusBox.textContent = ""; }
  } finally {
    if (inFlight === controller) inFlight = null;
  }
}

// "Compare with the last render" (contract 8.1): the previous request
// against this one, the heat map beside the preview and the Delta-E
// header's summary under it.
let shownHeat = null;
async function compareWith(previous, current) {
  if (!$("compare-last").checked) return;
  const summary = $("compare-summary");
  const response = await fetch("/v1/compare", {
    method: "POST", headers: renderHeaders("image/png"),
    body: `{"a":${previous},"b":${current}}`
  });
  if (!response.ok) {
    let e = { error: response.statusText };
    try { e = await response.json(); } catch (_) {}
    summary.textContent = `not compared: ${e.path ? e.path + ": " : ""}${e.error}`;
    $("compare-box").hidden = false;
    return;
  }
  const url = URL.createObjectURL(await response.blob());
  const heat = $("heat-map");
  heat.onload = () => { if (shownHeat) URL.revokeObjectURL(shownHeat); shownHeat = url; };
  heat.src = url;
  heat.dataset.a = previous; heat.dataset.b = current;
  summary.textContent = (response.headers.get("delta-e") || "").replaceAll("; ", ", ");
  $("compare-box").hidden = false;
}
$("compare-last").addEventListener("change", (e) => { if (!e.target.checked) $("compare-box").hidden = true; });

// The camera orbits its target: drag, or arrow keys on the focused preview.
function orbit(dAzimuth, dElevation) {
  const cam = state.camera || (state.camera = {});
  const t = cam.target || [0, 0, 0], p = cam.position || [0, 0, 4];
  const v = [p[0] - t[0], p[1] - t[1], p[2] - t[2]];
  const r = Math.hypot(v[0], v[1], v[2]) || 4;
  let az = Math.atan2(v[0], v[2]) + dAzimuth;
  let el = Math.asin(Math.max(-1, Math.min(1, v[1] / r))) + dElevation;
  el = Math.max(-1.45, Math.min(1.45, el)); // never through the pole: up stays valid
  const round = (x) => Math.round(x * 1000) / 1000;
  cam.position = [round(t[0] + r * Math.cos(el) * Math.sin(az)), round(t[1] + r * Math.sin(el)), round(t[2] + r * Math.cos(el) * Math.cos(az))];
  changed();
}
let drag = null;
preview.addEventListener("pointerdown", (e) => { drag = { x: e.clientX, y: e.clientY }; preview.setPointerCapture(e.pointerId); });
preview.addEventListener("pointermove", (e) => {
  if (!drag) return;
  const dx = e.clientX - drag.x, dy = e.clientY - drag.y; drag = { x: e.clientX, y: e.clientY };
  orbit(-dx * 0.01, dy * 0.01);
});
preview.addEventListener("pointerup", () => { drag = null; });
preview.addEventListener("keydown", (e) => {
  const step = 0.1, moves = { ArrowLeft: [step, 0], ArrowRight: [-step, 0], ArrowUp: [0, step], ArrowDown: [0, -step] };
  if (moves[e.key]) { e.preventDefault(); orbit(...moves[e.key]); }
});

$("controls").addEventListener("input", (e) => { if (e.target.name) readControl(e.target); });
$("controls").addEventListener("click", (e) => {
  const i = e.target.dataset && e.target.dataset.remove;
  if (i !== undefined) { state.lights.splice(Number(i), 1); syncControls(); changed(); }
});
// Lighting rigs (contract 7.2): the names and lights come from /v1/rigs. A
// rig replaces the list by its name; "custom" writes the rig's lights out,
// to be edited one by one.
let rigs = {};
fetch("/v1/rigs").then((r) => r.json()).then((listing) => {
  for (const rig of listing.rigs) {
    rigs[rig.name] = rig.lights;
    const option = document.createElement("option");
    option.value = option.textContent = rig.name;
    $("c-rig").appendChild(option);
  }
  syncControls();
}).catch(() => {});
$("c-rig").addEventListener("change", (e) => {
  const name = e.target.value;
  if (name) state.lights = name;
  else state.lights = JSON.parse(JSON.stringify(rigs[state.lights] || rigs.default || []));
  syncControls(); changed();
});
$("add-light").addEventListener("click", () => {
  if (!Array.isArray(state.lights)) state.lights = [];
  state.lights.push({ kind: "point", position: [-3, 3, 3], intensity: 0.5 });
  syncControls(); changed();
});
requestBox.addEventListener("input", () => {
  let parsed;
  try { parsed = JSON.parse(requestBox.value); } catch (e) { errorBox.textContent = "not JSON: " + e.message; return; }
  if (parsed === null || typeof parsed !== "object" || Array.isArray(parsed)) { errorBox.textContent = "the request is a JSON object"; return; }
  for (const k of Object.keys(state)) delete state[k];
  Object.assign(state, parsed);
  syncControls(); updateCurl(); schedule();
});
async function download(format) {
  const response = await fetch("/v1/render", { method: "POST", headers: renderHeaders(), body: bodyText(format) });
  if (response.status === 401) askForKey();
  if (!response.ok) { const e = await response.json(); errorBox.textContent = e.path ? `${e.path}: ${e.error}` : e.error; return; }
  const a = document.createElement("a");
  a.href = URL.createObjectURL(await response.blob()); a.download = "swatch." + format; a.click();
  setTimeout(() => URL.revokeObjectURL(a.href), 1000);
}
// A turntable (contract 7.4) of the request as it is: 36 frames orbiting
// the camera about its target, at a third of the preview's size, shown as
// an animated PNG that the browser plays.
const TURNTABLE_FRAMES = 36;
async function turntable() {
  const request = JSON.parse(JSON.stringify(state));
  request.width = Math.max(1, Math.round((state.width || 512) / 3));
  request.height = Math.max(1, Math.round((state.height || 512) / 3));
  request.output = Object.assign({}, state.output, { format: "png", frames: TURNTABLE_FRAMES, fps: 24 });
  const body = JSON.stringify(request);
  $("turntable-box").hidden = false;
  $("turntable-status").textContent = "rendering " + TURNTABLE_FRAMES + " frames…";
  const response = await fetch("/v1/render", { method: "POST", headers: renderHeaders("image/png"), body });
  if (response.status === 401) askForKey();
  if (!response.ok) {
    let e = { error: response.statusText };
    try { e = await response.json(); } catch (_) {}
    $("turntable-status").textContent = e.path ? `${e.path}: ${e.error}` : e.error;
    return;
  }
  const img = $("turntable"), old = img.src;
  img.src = URL.createObjectURL(await response.blob());
  img.dataset.body = body;
  if (old) URL.revokeObjectURL(old);
  $("turntable-status").textContent = `${TURNTABLE_FRAMES} frames at 24 fps`;
}
$("make-turntable").addEventListener("click", () => { turntable().catch((e) => { $("turntable-status").textContent = String(e); }); });
$("download-png").addEventListener("click", () => download("png"));
$("download-exr").addEventListener("click", () => download("exr"));
$("show-curl").addEventListener("click", (e) => {
  const box = $("curl-box"); box.hidden = !box.hidden; e.target.setAttribute("aria-expanded", String(!box.hidden));
});
$("copy-curl").addEventListener("click", () => navigator.clipboard && navigator.clipboard.writeText($("curl").textContent));

syncControls();
changed();
