// The granflow dashboard: jobs, a spec form with the server's validation errors next
// to the fields, and live plots of a job's event stream (uPlot).
"use strict";

const $ = (id) => document.getElementById(id);
const state = {
  token: localStorage.getItem("granflow-token") || "",
  spec: {},
  job: null,
  stream: null,
  stress: [[], [], []],
  q6: [[], []],
  // the latest layer profiles and decimated snapshot, and how many profiles came
  layers: null,
  positions: null,
  profiles: 0,
  dirty: false,
  done: false,
  sweep: null,
  sweepTable: null,
  study: null,
  // the finished jobs' pages back: the `after` of each page shown after the first
  older: [],
};
const plots = {};
window.granflow = { state, plots };

// ---- HTTP
function authHeaders(extra) {
  const h = Object.assign({}, extra);
  if (state.token) h.Authorization = "Bearer " + state.token;
  return h;
}

async function api(path, options = {}) {
  options.headers = authHeaders(options.headers);
  const r = await fetch(path, options);
  const text = await r.text();
  let body = null;
  try { body = JSON.parse(text); } catch (_) { /* not JSON */ }
  return { status: r.status, ok: r.ok, body, text };
}

// ---- spec form: one input per leaf of the spec, named by its path
function leaves(value, prefix, out) {
  if (value && typeof value === "object" && !Array.isArray(value)) {
    for (const [k, v] of Object.entries(value)) leaves(v, prefix ? prefix + "." + k : k, out);
  } else {
    out.push([prefix, value]);
  }
  return out;
}

function setPath(object, path, value) {
  const keys = path.split(".");
  let o = object;
  for (const k of keys.slice(0, -1)) o = o[k] = (o[k] && typeof o[k] === "object") ? o[k] : {};
  o[keys[keys.length - 1]] = value;
}

function parseInput(text, previous) {
  if (typeof previous === "string") return text;
  try { return JSON.parse(text); } catch (_) { return text; }
}

function renderForm() {
  const form = $("form");
  form.replaceChildren();
  for (const [path, value] of leaves(state.spec, "", [])) {
    const label = document.createElement("label");
    label.textContent = path;
    const input = document.createElement("input");
    input.dataset.path = path;
    input.value = typeof value === "string" ? value : JSON.stringify(value);
    input.addEventListener("change", () => {
      setPath(state.spec, path, parseInput(input.value, value));
      $("spec").value = JSON.stringify(state.spec, null, 2);
    });
    label.htmlFor = input.id = "field-" + path;
    form.append(label, input);
  }
  $("spec").value = JSON.stringify(state.spec, null, 2);
}

function clearErrors() {
  document.querySelectorAll("#form .error").forEach((e) => e.remove());
  document.querySelectorAll("#form input.bad").forEach((e) => e.classList.remove("bad"));
  $("spec-errors").replaceChildren();
}

// Each error goes next to the field of its path (or of the nearest enclosing or
// enclosed field); the rest above the buttons.
function showErrors(errors) {
  clearErrors();
  const inputs = [...document.querySelectorAll("#form input")];
  for (const e of errors) {
    const text = (e.value !== undefined ? JSON.stringify(e.value) + ": " : "") + "allowed " + e.allowed;
    const input = inputs.find((i) => i.dataset.path === e.path)
      || inputs.find((i) => i.dataset.path.startsWith(e.path + "."))
      || inputs.find((i) => e.path.startsWith(i.dataset.path + "."));
    const note = document.createElement("div");
    note.className = "error";
    if (input) {
      input.classList.add("bad");
      note.textContent = (input.dataset.path === e.path ? "" : e.path + ": ") + text;
      input.after(note);
    } else {
      note.textContent = e.path + ": " + text;
      $("spec-errors").append(note);
    }
  }
}

function errorsOf(response) {
  if (response.status === 401) return [{ path: "token", allowed: refusal(response) }];
  const b = response.body || {};
  if (b.errors) return b.errors;
  if (b.error === "malformed") return [{ path: b.path, allowed: b.message }];
  return [{ path: "(request)", allowed: b.message || response.text }];
}

async function loadPresets() {
  const r = await api("presets");
  const select = $("preset");
  for (const name of Object.keys(r.body || {})) {
    const option = document.createElement("option");
    option.value = option.textContent = name;
    select.append(option);
  }
  const choose = () => { state.spec = structuredClone(r.body[select.value]); clearErrors(); renderForm(); };
  select.addEventListener("change", choose);
  if (select.options.length) choose();
}

// a refused request's message, pointing at the token box when a token is wanted
function refusal(r) {
  if (r.status === 401) return "this server wants a token: paste it in the token box at the top right";
  return r.body ? r.body.message : r.text;
}

// ---- jobs: the queued and running ones first, then the finished, newest first,
// one page of 50 at a time with "older" to page back
async function refreshJobs() {
  const finishedPage = state.older.length ? `&after=${state.older[state.older.length - 1]}` : "";
  const [active, finished] = await Promise.all([
    api("v1/jobs?status=waiting,queued,running&limit=50"),
    api("v1/jobs?status=succeeded,failed,canceled&limit=50" + finishedPage),
  ]);
  for (const r of [active, finished]) {
    if (!r.ok) { $("jobs-note").textContent = refusal(r); return; }
  }
  $("jobs-note").textContent = "";
  $("older").disabled = !finished.body.next;
  $("newer").disabled = !state.older.length;
  $("older").onclick = () => { state.older.push(finished.body.next); refreshJobs(); };
  $("newer").onclick = () => { state.older.pop(); refreshJobs(); };
  const rows = active.body.results.concat(finished.body.results).map((job) => {
    const progress = job.progress ? (100 * job.progress.fraction).toFixed(1) + " %" : "";
    const tr = tableRow([job.id, job.spec.name || "", job.status, progress]);
    tr.classList.toggle("selected", job.id === state.job);
    tr.addEventListener("click", () => watch(job.id));
    return tr;
  });
  $("jobs").tBodies[0].replaceChildren(...rows);
  refreshSweeps();
  refreshStudies();
}

// the newest sweeps, each opening its table and heat map
async function refreshSweeps() {
  const r = await api("v1/sweeps?limit=20");
  if (!r.ok) return;
  const rows = r.body.results.map((s) => {
    const tr = tableRow([s.id, s.points, s.finished ? "finished" : "running", (100 * s.fraction).toFixed(1) + " %"]);
    tr.classList.toggle("selected", s.id === state.sweep);
    tr.addEventListener("click", () => watchSweep(s.id));
    return tr;
  });
  $("sweeps").tBodies[0].replaceChildren(...rows);
}

// the studies run through a shared store (`granflow study … --store`): each case's
// latest job by status; a study's row opens its cases, a case's row its job
async function refreshStudies() {
  const r = await api("v1/studies");
  if (!r.ok) return;
  const rows = r.body.results.map((s) => {
    const counts = Object.entries(s.status).filter(([, n]) => n > 0).map(([k, n]) => `${n} ${k}`).join(", ");
    const tr = tableRow([s.name, s.cases, counts, s.finished ? "finished" : "running"]);
    tr.classList.toggle("selected", s.name === state.study);
    tr.addEventListener("click", () => { state.study = s.name; refreshStudies(); });
    return tr;
  });
  $("studies").tBodies[0].replaceChildren(...rows);
  const shown = r.body.results.find((s) => s.name === state.study);
  $("study-cases").hidden = !shown;
  if (!shown) return;
  $("study-cases").tBodies[0].replaceChildren(...shown.jobs.map((c) => {
    const status = c.error ? `${c.status} (${c.error})` : c.status;
    const tr = tableRow([c.case, c.job, status, (100 * c.fraction).toFixed(1) + " %"]);
    tr.classList.toggle("selected", c.job === state.job);
    tr.addEventListener("click", () => watch(c.job));
    return tr;
  }));
}

// a row of a table, one cell per text
function tableRow(texts) {
  const tr = document.createElement("tr");
  for (const text of texts) {
    const td = document.createElement("td");
    td.textContent = text;
    tr.append(td);
  }
  return tr;
}

async function submit() {
  clearErrors();
  const r = await api("v1/jobs", { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(state.spec) });
  if (r.status === 202) { watch(r.body.id); refreshJobs(); } else showErrors(errorsOf(r));
}

async function validate() {
  clearErrors();
  const r = await api("v1/jobs:validate", { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(state.spec) });
  $("derived").textContent = r.ok ? JSON.stringify(r.body, null, 2) : "";
  if (!r.ok) showErrors(errorsOf(r));
}

// ---- the live stream: SSE read with fetch (so it can carry the token), resumed
// from the last event id after a dropped connection
function watch(id) {
  if (state.stream) state.stream.abort();
  Object.assign(state, { job: id, stress: [[], [], []], q6: [[], []], layers: null, positions: null, profiles: 0, dirty: true, done: false });
  $("profile-time").textContent = "none yet";
  $("positions-time").textContent = "none: set observe.profiles.positions";
  $("job-id").textContent = id;
  // the job's own address: a link to /#job-… opens it with its plots
  if (location.hash !== "#" + id) history.replaceState(null, "", "#" + id);
  $("final").hidden = true;
  $("cancel").disabled = false;
  setStatus("");
  stream(id, 0);
}

async function stream(id, after) {
  const controller = new AbortController();
  state.stream = controller;
  let last = after;
  try {
    const r = await fetch(`v1/jobs/${id}/events`, { headers: authHeaders({ "Last-Event-ID": String(after) }), signal: controller.signal });
    if (!r.ok) { setStatus("error " + r.status); return; }
    const reader = r.body.pipeThrough(new TextDecoderStream()).getReader();
    let buffer = "";
    for (;;) {
      const { value, done } = await reader.read();
      if (done) break;
      buffer += value;
      let end;
      while ((end = buffer.indexOf("\n\n")) >= 0) {
        const block = buffer.slice(0, end);
        buffer = buffer.slice(end + 2);
        const event = { id: null, kind: "message", data: "" };
        for (const line of block.split("\n")) {
          const colon = line.indexOf(":");
          const field = line.slice(0, colon), text = line.slice(colon + 1).replace(/^ /, "");
          if (field === "id") event.id = Number(text);
          else if (field === "event") event.kind = text;
          else if (field === "data") event.data += text;
        }
        if (event.id === null) continue; // keep-alive comment
        last = event.id;
        handle(event.kind, JSON.parse(event.data));
      }
    }
  } catch (e) {
    if (controller.signal.aborted) return;
  }
  if (!state.done && state.job === id && !controller.signal.aborted) setTimeout(() => stream(id, last), 1000);
}

function setStatus(status) {
  const s = $("job-status");
  s.textContent = status;
  s.className = "status " + status;
}

function handle(kind, data) {
  if (kind === "stress") {
    for (const [t, top, bottom] of data.rows) {
      state.stress[0].push(t); state.stress[1].push(top); state.stress[2].push(bottom);
    }
    state.dirty = true;
  } else if (kind === "q6") {
    state.q6[0].push(data.t_star); state.q6[1].push(data.q6);
    state.dirty = true;
  } else if (kind === "profile") {
    state.layers = data;
    state.profiles += 1;
    state.dirty = true;
  } else if (kind === "positions") {
    state.positions = data;
    state.dirty = true;
  } else if (kind === "progress") {
    const eta = data.eta_seconds == null ? "" : ` · ETA ${data.eta_seconds.toFixed(0)} s`;
    const t = data.t_star == null ? `t ${data.t.toPrecision(4)}` : `t* ${data.t_star.toFixed(3)}`;
    $("job-progress").textContent = `${t} · ${(100 * data.fraction).toFixed(1)} % · ${data.events} events · ${data.events_per_second.toExponential(2)} events/s${eta}`;
  } else if (kind === "status") {
    setStatus(data.status);
    if (data.error) $("job-progress").textContent = `${data.error.code}: ${data.error.message}`;
  } else if (kind === "done") {
    state.done = true;
    $("cancel").disabled = true;
    showFinal(state.job);
  }
}

async function showFinal(id) {
  const r = await api(`v1/jobs/${id}/results/profiles_mean.csv`);
  if (r.ok) {
    // an empty field (a layer without centres has no Vx* and no Q6) is a gap, not 0
    const lines = r.text.trim().split("\n").slice(1).map((l) => l.split(",").map((x) => (x === "" ? null : Number(x))));
    $("final").hidden = false;
    ensurePlot("profiles", "plot-profiles", [
      { label: "Z*" },
      { label: "solid fraction", stroke: "#2a9d8f", scale: "phi" },
      { label: "Vx*", stroke: "#e76f51", scale: "v" },
      { label: "Q6", stroke: "#264653", scale: "phi" },
    ], [{ label: "Z* = z/Lx" }, { scale: "phi", label: "φ, Q6" }, { scale: "v", side: 1, label: "Vx*" }]);
    plots.profiles.setData([0, 1, 2, 3].map((k) => lines.map((l) => l[k])));
  }
  const png = await fetch(`v1/jobs/${id}/results/wavelet.png`, { headers: authHeaders() });
  if (png.ok) {
    $("final").hidden = false;
    $("scalogram").src = URL.createObjectURL(await png.blob());
  }
  showFiles(id);
}

// A finished job's figures (the PNGs it wrote, fetched with the token) and links to
// every result file.
async function showFiles(id) {
  const r = await api(`v1/jobs/${id}/files`);
  if (!r.ok || state.job !== id) return;
  $("final").hidden = false;
  const blob = async (name) => {
    const r = await fetch(`v1/jobs/${id}/results/${encodeURIComponent(name)}`, { headers: authHeaders() });
    return r.ok ? URL.createObjectURL(await r.blob()) : "";
  };
  const figures = r.body.files.filter((f) => f.kind === "figure" && f.name !== "wavelet.png");
  $("figures").replaceChildren(...await Promise.all(figures.map(async (f) => {
    const figure = document.createElement("figure");
    const img = document.createElement("img");
    img.alt = f.name;
    img.src = await blob(f.name);
    const caption = document.createElement("figcaption");
    caption.textContent = f.name;
    figure.append(img, caption);
    return figure;
  })));
  $("files").replaceChildren(...r.body.files.map((f) => {
    const li = document.createElement("li");
    const a = document.createElement("a");
    a.href = `v1/jobs/${id}/results/${f.name}`;
    a.textContent = f.name;
    a.download = f.name;
    // the link carries no token: fetch the file with it, then hand the bytes over
    a.addEventListener("click", async (e) => {
      e.preventDefault();
      const save = document.createElement("a");
      save.href = await blob(f.name);
      save.download = f.name;
      save.click();
    });
    li.append(a, ` ${f.kind}, ${f.bytes.toLocaleString()} bytes`);
    return li;
  }));
}

// ---- plots
function ensurePlot(name, element, series, axes) {
  if (plots[name]) return plots[name];
  const el = $(element);
  const opts = {
    width: Math.max(300, el.clientWidth || 600),
    height: 220,
    scales: { x: { time: false } },
    series,
    axes: axes.map((a) => Object.assign({ size: 60, labelSize: 20 }, a)),
  };
  plots[name] = new uPlot(opts, series.map(() => []), el);
  return plots[name];
}

// histogram density of both plates' P* over the samples so far
function pdf(top, bottom, bins) {
  const all = top.concat(bottom);
  if (!all.length) return [[], [], []];
  let lo = Infinity, hi = -Infinity;
  for (const x of all) { if (x < lo) lo = x; if (x > hi) hi = x; }
  const width = (hi - lo) / bins || 1;
  const count = (xs) => {
    const h = new Array(bins).fill(0);
    for (const x of xs) h[Math.min(bins - 1, Math.floor((x - lo) / width))] += 1;
    return h.map((n) => n / (xs.length * width));
  };
  return [Array.from({ length: bins }, (_, i) => lo + (i + 0.5) * width), count(top), count(bottom)];
}

function draw() {
  if (!state.dirty) return;
  state.dirty = false;
  ensurePlot("stress", "plot-stress", [
    { label: "t*" }, { label: "P* top", stroke: "#d62828" }, { label: "P* bottom", stroke: "#1d3557" },
  ], [{ label: "t* = tγ/2" }, { label: "P* = P/(ρσ²γ²)" }]).setData(state.stress);
  ensurePlot("q6", "plot-q6", [{ label: "t*" }, { label: "Q6", stroke: "#6a4c93", points: { show: true } }],
    [{ label: "t* = tγ/2" }, { label: "Q6" }]).setData(state.q6);
  ensurePlot("pdf", "plot-pdf", [
    { label: "P*" }, { label: "top", stroke: "#d62828" }, { label: "bottom", stroke: "#1d3557" },
  ], [{ label: "P*" }, { label: "probability density" }]).setData(pdf(state.stress[1], state.stress[2], 60));
  $("stress-count").textContent = state.stress[0].length;
  $("q6-count").textContent = state.q6[0].length;
  drawLayers();
  drawProjection();
}

// the latest profile event's layers: φ and Q6 on one scale, V*x on the other
function drawLayers() {
  const p = state.layers;
  if (!p) return;
  const column = (name) => { const k = p.columns.indexOf(name); return p.rows.map((r) => r[k]); };
  ensurePlot("layers", "plot-layers", [
    { label: "Z*" },
    { label: "solid fraction", stroke: "#2a9d8f", scale: "phi" },
    { label: "V*x", stroke: "#e76f51", scale: "v" },
    { label: "Q6", stroke: "#264653", scale: "phi" },
  ], [{ label: "Z* = z/Lx (from mid-gap)" }, { scale: "phi", label: "φ, Q6 (dimensionless)" }, { scale: "v", side: 1, label: "V*x = vx/U" }])
    .setData([column("z_star"), column("solid_fraction"), column("vx_star"), column("q6")]);
  $("profile-time").textContent = `t* = ${p.t_star.toFixed(2)}, ${p.rows.length} layers, profile ${state.profiles}`;
}

// V*x from −1 (blue) through 0 (white) to +1 (red)
function velocityColour(v) {
  const f = Math.max(-1, Math.min(1, v));
  const [r, g, b] = f >= 0 ? [255, 255 * (1 - f), 255 * (1 - f)] : [255 * (1 + f), 255 * (1 + f), 255];
  return `rgb(${Math.round(r)}, ${Math.round(g)}, ${Math.round(b)})`;
}

// The snapshot's centres in the Y–Z plane (the paper's fig. 3): Y* = y/Lx across,
// Z* up, each dot coloured by V*x or by whether it is solid-like.
function drawProjection() {
  const s = state.positions;
  const canvas = $("projection");
  const g = canvas.getContext("2d");
  g.clearRect(0, 0, canvas.width, canvas.height);
  if (!s) return;
  const [left, bottom, top, right] = [56, 58, 8, 12];
  const zs = s.z_star, ys = s.y_star;
  let [zlo, zhi] = [Math.min(...zs), Math.max(...zs)];
  const margin = 0.02 * (zhi - zlo || 1);
  [zlo, zhi] = [zlo - margin, zhi + margin];
  const ylo = 0, yhi = Math.max(1, ...ys);
  // one scale for both axes: the cell as it is, its layers undistorted
  const scale = Math.min((canvas.width - left - right) / (yhi - ylo), (canvas.height - top - bottom) / (zhi - zlo));
  const [w, h] = [scale * (yhi - ylo), scale * (zhi - zlo)];
  const px = (y) => left + scale * (y - ylo);
  const pz = (z) => top + h - scale * (z - zlo);
  const tick = (x) => (Math.abs(x) < 5e-4 ? 0 : x).toFixed(3);
  const bySolid = $("colour-by").value === "solid";
  for (let k = 0; k < zs.length; k++) {
    g.fillStyle = bySolid ? (s.solid_like[k] ? "#1d3557" : "#c9ccd1") : velocityColour(s.vx_star[k]);
    g.beginPath();
    g.arc(px(ys[k]), pz(zs[k]), 2.6, 0, 2 * Math.PI);
    g.fill();
  }
  g.strokeStyle = "#888";
  g.strokeRect(left, top, w, h);
  g.fillStyle = "#333";
  g.font = "12px system-ui";
  g.textAlign = "center";
  for (const y of [ylo, (ylo + yhi) / 2, yhi]) g.fillText(y.toFixed(2), px(y), top + h + 14);
  g.fillText("Y* = y/Lx", left + w / 2, top + h + 32);
  g.textAlign = "right";
  for (const z of [zlo, (zlo + zhi) / 2, zhi]) g.fillText(tick(z), left - 4, pz(z) + 4);
  g.save();
  g.translate(12, top + h / 2);
  g.rotate(-Math.PI / 2);
  g.textAlign = "center";
  g.fillText("Z* = z/Lx", 0, 0);
  g.restore();
  g.textAlign = "left";
  const legend = bySolid ? "dark: solid-like, grey: fluid" : "V*x = vx/U: blue −1, white 0, red +1";
  g.fillText(legend, left, top + h + 50);
  $("positions-time").textContent = `t* = ${s.t_star.toFixed(2)}, ${zs.length} centres, 1 in ${s.every}`;
  const solid = s.solid_like.filter(Boolean).length;
  window.granflow.projection = { t_star: s.t_star, drawn: zs.length, solid_like: solid / zs.length };
}

// ---- sweeps: the spec above as the base, a table of the points, and a heat map of
// one scalar over two axes (the mean over the other axes, e.g. seeds)
const SWEEP_COLUMNS = "q6.final,stress.top.mean,stress.top.std,stress.bottom.mean,collisions,wall_seconds";

async function submitSweep() {
  $("sweep-errors").replaceChildren();
  let axes;
  try { axes = JSON.parse($("axes").value); } catch (e) {
    return showSweepErrors([{ path: "axes", allowed: "valid JSON: " + e.message }]);
  }
  const r = await api("v1/sweeps", {
    method: "POST", headers: { "Content-Type": "application/json" },
    body: JSON.stringify({ base: state.spec, axes }),
  });
  if (!r.ok) return showSweepErrors(errorsOf(r));
  watchSweep(r.body.id);
}

function showSweepErrors(errors) {
  for (const e of errors) {
    const note = document.createElement("div");
    note.className = "error";
    note.textContent = e.path + ": " + (e.value !== undefined ? JSON.stringify(e.value) + ": " : "") + "allowed " + e.allowed;
    $("sweep-errors").append(note);
  }
}

async function watchSweep(id) {
  state.sweep = id;
  $("sweep-panel").hidden = false;
  $("sweep-id").textContent = id;
  let seen = "";
  while (state.sweep === id) {
    const r = await api(`v1/sweeps/${id}`);
    if (!r.ok) { $("sweep-progress").textContent = r.body ? r.body.message : r.text; return; }
    const s = r.body;
    const counts = Object.entries(s.status).filter(([, n]) => n > 0).map(([k, n]) => `${n} ${k}`).join(", ");
    $("sweep-progress").textContent = `${s.points} points: ${counts} · ${(100 * s.fraction).toFixed(1)} %`;
    $("sweep-status").textContent = s.finished ? "finished" : "running";
    $("sweep-status").className = "status " + (s.finished ? "succeeded" : "running");
    const now = JSON.stringify(s.status);
    if (now !== seen) { seen = now; await loadSweepTable(id); }
    if (s.finished) return;
    await new Promise((done) => setTimeout(done, 1000));
  }
}

async function loadSweepTable(id) {
  const r = await api(`v1/sweeps/${id}/table?columns=${SWEEP_COLUMNS}`);
  if (!r.ok) return;
  state.sweepTable = r.body;
  const { columns, rows } = r.body;
  const head = document.createElement("tr");
  for (const c of columns) { const th = document.createElement("th"); th.textContent = c; head.append(th); }
  $("sweep-table").tHead.replaceChildren(head);
  $("sweep-table").tBodies[0].replaceChildren(...rows.map((row) => {
    const tr = document.createElement("tr");
    for (const v of row) {
      const td = document.createElement("td");
      td.textContent = typeof v === "number" && !Number.isInteger(v) ? v.toPrecision(4) : (v ?? "");
      tr.append(td);
    }
    tr.addEventListener("click", () => watch(row[1]));
    return tr;
  }));
  // the axes are the columns between `status` and the summary fields
  const axes = columns.slice(3, columns.length - SWEEP_COLUMNS.split(",").length);
  fillSelect("heat-x", axes, 0);
  fillSelect("heat-y", ["(none)", ...axes], axes.length > 1 ? 2 : 0);
  fillSelect("heat-value", SWEEP_COLUMNS.split(","), 0);
  drawHeatmap();
}

function fillSelect(id, options, preferred) {
  const select = $(id);
  const keep = select.value;
  select.replaceChildren(...options.map((o) => { const e = document.createElement("option"); e.value = e.textContent = o; return e; }));
  select.value = options.includes(keep) ? keep : options[Math.min(preferred, options.length - 1)];
}

// Cells of the mean value over the points sharing an (x, y); blue (low) to yellow (high).
function drawHeatmap() {
  const table = state.sweepTable;
  if (!table) return;
  const col = (name) => table.columns.indexOf(name);
  const [vx, vy, vz] = [col($("heat-x").value), col($("heat-y").value), col($("heat-value").value)];
  const key = (v) => JSON.stringify(v);
  const xs = [...new Set(table.rows.map((r) => key(r[vx])))];
  const ys = vy < 0 ? ["–"] : [...new Set(table.rows.map((r) => key(r[vy])))];
  const sums = new Map();
  for (const r of table.rows) {
    if (typeof r[vz] !== "number") continue;
    const k = xs.indexOf(key(r[vx])) + "," + (vy < 0 ? 0 : ys.indexOf(key(r[vy])));
    const [s, n] = sums.get(k) || [0, 0];
    sums.set(k, [s + r[vz], n + 1]);
  }
  const values = [...sums.values()].map(([s, n]) => s / n);
  const [lo, hi] = [Math.min(...values), Math.max(...values)];
  const canvas = $("heatmap");
  const g = canvas.getContext("2d");
  g.clearRect(0, 0, canvas.width, canvas.height);
  const [left, bottom] = [90, 30];
  const [w, h] = [(canvas.width - left) / xs.length, (canvas.height - bottom) / ys.length];
  g.font = "12px system-ui";
  g.textAlign = "center";
  g.textBaseline = "middle";
  const cells = [];
  for (const [k, [s, n]] of sums) {
    const [i, j] = k.split(",").map(Number);
    const v = s / n;
    const f = hi > lo ? (v - lo) / (hi - lo) : 0.5;
    g.fillStyle = `rgb(${Math.round(40 + 213 * f)}, ${Math.round(60 + 171 * f)}, ${Math.round(140 - 110 * f)})`;
    const [x, y] = [left + i * w, (ys.length - 1 - j) * h];
    g.fillRect(x, y, w - 1, h - 1);
    g.fillStyle = f > 0.6 ? "#000" : "#fff";
    g.fillText(v.toPrecision(3), x + w / 2, y + h / 2);
    cells.push({ i, j, value: v, points: n });
  }
  g.fillStyle = "#333";
  xs.forEach((x, i) => g.fillText(x, left + (i + 0.5) * w, canvas.height - bottom / 2));
  g.textAlign = "right";
  ys.forEach((y, j) => g.fillText(y, left - 6, (ys.length - 0.5 - j) * h));
  window.granflow.heatmap = { xs, ys, cells };
}

// ---- wiring
$("token").value = state.token;
$("token").addEventListener("change", () => {
  state.token = $("token").value.trim();
  localStorage.setItem("granflow-token", state.token);
  refreshJobs();
});
$("spec").addEventListener("change", () => {
  try { state.spec = JSON.parse($("spec").value); clearErrors(); renderForm(); } catch (e) {
    showErrors([{ path: "(JSON)", allowed: "valid JSON: " + e.message }]);
  }
});
$("submit").addEventListener("click", submit);
$("validate").addEventListener("click", validate);
$("submit-sweep").addEventListener("click", submitSweep);
for (const id of ["heat-value", "heat-x", "heat-y"]) $(id).addEventListener("change", drawHeatmap);
$("colour-by").addEventListener("change", drawProjection);
$("cancel").addEventListener("click", () => state.job && api(`v1/jobs/${state.job}/cancel`, { method: "POST" }));
setInterval(draw, 250);
setInterval(refreshJobs, 2000);
loadPresets();
refreshJobs();
const linked = () => /^#job-[0-9]+$/.test(location.hash) && location.hash.slice(1) !== state.job;
window.addEventListener("hashchange", () => linked() && watch(location.hash.slice(1)));
if (linked()) watch(location.hash.slice(1));
