// The e2eaff dashboard: polls the server's JSON API (docs/DASHBOARD.md) and
// draws the training curves (uPlot), the objects and workers tables, an
// object's affordance map in 3-D (three.js) and the run's configuration.
// Everything it loads comes from the server itself (/static).
import * as THREE from "three";
import { OrbitControls } from "three/addons/OrbitControls.js";

const token = new URLSearchParams(location.search).get("token") || "";
const POLL_MS = 2000;

// Each chart: a title and the curve fields it draws (missing fields are skipped).
const CHARTS = [
  { id: "success", title: "Success (training objects)",
    fields: ["mean_success_train", "episode_success_final", "episode_success_any", "episode_grasp"] },
  { id: "reward", title: "Reward terms (mean per step)",
    fields: ["mean_reward", "reward_terms_mean.dist_term", "reward_terms_mean.q_term", "reward_terms_mean.grip_term",
             "reward_terms_mean.mpr_term"] },
  { id: "losses", title: "Losses",
    fields: ["policy_loss", "value_loss", "cp_loss", "bc_loss", "demo_loss"] },
  { id: "lr", title: "Learning rate (log scale)", fields: ["lr", "cp_lr"], log: true },
  { id: "kl", title: "KL and clip fraction", fields: ["kl", "clip_fraction"] },
  { id: "rate", title: "Environment steps per second", fields: ["env_steps_per_s"] },
  { id: "cores", title: "Core-seconds per 1,000 env steps",
    fields: ["core_seconds_per_1k_steps.physics", "core_seconds_per_1k_steps.inference",
             "core_seconds_per_1k_steps.ppo", "core_seconds_per_1k_steps.cp",
             "core_seconds_per_1k_steps.server_other", "core_seconds_per_1k_steps.idle"] },
];
// Legend labels without the nested fields' prefixes.
const shortName = (f) => f.replace(/^reward_terms_mean\./, "").replace(/^core_seconds_per_1k_steps\./, "");
const tickLabel = (v) => (v === null ? "" : Math.abs(v) >= 1000 ? v.toLocaleString("en") : Number(v.toPrecision(3)).toString());
const COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#17becf"];

const state = {
  curves: null,          // {iteration: [...], field: [...]} as fetched
  lastIteration: -1,
  charts: new Map(),     // id -> {plot, fields}
  objects: [],
  sort: { key: "object_id", dir: 1 },
  selected: null,
  workerSteps: new Map(),  // worker_id -> {steps, t}
};

async function api(path) {
  const headers = token ? { Authorization: "Bearer " + token } : {};
  const res = await fetch(path, { headers, cache: "no-store" });
  const body = await res.json().catch(() => ({}));
  if (!res.ok) throw new Error(path + ": " + (body.error || "HTTP " + res.status));
  return body;
}

function showError(message) {
  const el = document.getElementById("error");
  el.hidden = !message;
  el.textContent = message || "";
}

function fmt(v, digits = 3) {
  if (v === null || v === undefined || Number.isNaN(v)) return "–";
  return Math.abs(v) >= 1000 ? Math.round(v).toLocaleString("en") : Number(v).toFixed(digits);
}

// ---- summary line
function renderSummary(st) {
  const parts = [
    `${st.mode} · task ${String(st.task).replace("TASK_", "").toLowerCase()}`,
    `iteration ${fmt(st.iteration, 0)}`,
    `env steps ${fmt(Number(st.env_steps), 0)}`,
    `${fmt(st.env_steps_per_second, 0)} steps/s`,
    `success ${fmt(st.mean_success_train)}`,
    `workers ${(st.workers || []).length}`,
    `up ${fmt(st.uptime_seconds / 60, 1)} min`,
  ];
  document.getElementById("summary").textContent = parts.join("  |  ");
}

// ---- curves
function mergeCurves(j) {
  const s = j.series;
  if (!state.curves) {
    state.curves = s;
  } else {
    for (const [k, v] of Object.entries(s)) {
      if (!state.curves[k]) state.curves[k] = new Array(state.curves.iteration.length).fill(null);
      state.curves[k].push(...v);
    }
    for (const k of Object.keys(state.curves)) {
      if (!(k in s)) state.curves[k].push(...new Array(s.iteration.length).fill(null));
    }
  }
  if (j.last_iteration !== null) state.lastIteration = j.last_iteration;
}

function chartData(fields) {
  const xKey = document.getElementById("x-axis").value;
  const x = state.curves[xKey] || state.curves.iteration;
  return [x.map(Number), ...fields.map((f) => state.curves[f].map((v) => (v === null ? null : Number(v))))];
}

function ensureCharts() {
  const host = document.getElementById("curves");
  for (const c of CHARTS) {
    const fields = c.fields.filter((f) => state.curves && state.curves[f]);
    const have = state.charts.get(c.id);
    if (fields.length === 0 || (have && have.fields.join() === fields.join())) continue;
    if (have) { have.plot.destroy(); have.el.remove(); }
    const el = document.createElement("div");
    el.className = "chart";
    el.id = "chart-" + c.id;
    el.innerHTML = `<h3>${c.title}</h3>`;
    host.appendChild(el);
    const xLabel = document.getElementById("x-axis").selectedOptions[0].text;
    const opts = {
      width: Math.max(380, el.clientWidth || 420), height: 200,
      scales: { x: { time: false }, y: c.log ? { distr: 3 } : {} },
      axes: [{ label: xLabel, values: (u, vals) => vals.map(tickLabel) }, { values: (u, vals) => vals.map(tickLabel), size: 60 }],
      series: [{ label: xLabel },
               ...fields.map((f, i) => ({ label: shortName(f), stroke: COLOURS[i % COLOURS.length], width: 1.5 }))],
      legend: { live: true },
    };
    const plot = new uPlot(opts, chartData(fields), el);
    state.charts.set(c.id, { plot, fields, el });
  }
}

function redrawCharts() {
  for (const { plot, fields } of state.charts.values()) plot.setData(chartData(fields));
}

async function pollCurves() {
  let j;
  try {
    j = await api(`/api/curves?from=${state.lastIteration + 1}&max_points=5000`);
  } catch (e) {
    if (String(e.message).includes("no training curves")) {
      document.getElementById("curves").textContent = "No training curves: this server serves a checkpoint.";
      return;
    }
    throw e;
  }
  if (j.rows === 0) return;
  mergeCurves(j);
  ensureCharts();
  redrawCharts();
}

// ---- objects
function renderObjects() {
  const { key, dir } = state.sort;
  const rows = state.objects.slice().sort((a, b) => {
    const va = a[key], vb = b[key];
    return (typeof va === "number" ? va - vb : String(va).localeCompare(String(vb))) * dir;
  });
  const body = document.querySelector("#objects tbody");
  body.replaceChildren(...rows.map((o) => {
    const tr = document.createElement("tr");
    tr.dataset.objectId = o.object_id;
    if (o.object_id === state.selected) tr.className = "selected";
    const cells = [o.object_id, o.split, o.subcategory, o.handle_kind, fmt(o.success_rate),
                   `${o.buffer_fill} / ${o.buffer_capacity}`];
    cells.forEach((c, i) => {
      const td = document.createElement("td");
      td.textContent = c;
      if (i >= 4) td.className = "num";
      tr.appendChild(td);
    });
    tr.addEventListener("click", () => openMap(o.object_id));
    return tr;
  }));
  for (const th of document.querySelectorAll("#objects th")) {
    th.classList.toggle("sorted-asc", th.dataset.key === key && dir > 0);
    th.classList.toggle("sorted-desc", th.dataset.key === key && dir < 0);
  }
}

async function pollObjects() {
  const j = await api("/api/objects");
  state.objects = j.objects.map((o) => ({
    ...o, buffer_fill: Number(o.buffer_fill), buffer_capacity: Number(o.buffer_capacity),
    buffer_share: o.buffer_capacity > 0 ? o.buffer_fill / o.buffer_capacity : 0,
  }));
  renderObjects();
}

// ---- map view (three.js)
const view = { renderer: null, scene: null, camera: null, controls: null, cloud: null };

function turbo(t) {  // a short blue-to-red ramp (matches .ramp in style.css)
  const stops = [[0.19, 0.07, 0.23], [0.27, 0.53, 0.98], [0.1, 0.89, 0.71], [0.64, 0.99, 0.24],
                 [0.98, 0.73, 0.22], [0.89, 0.27, 0.04], [0.48, 0.02, 0.01]];
  const x = Math.min(0.9999, Math.max(0, t)) * (stops.length - 1);
  const i = Math.floor(x), f = x - i;
  return stops[i].map((c, k) => c + (stops[i + 1][k] - c) * f);
}

function ensureView() {
  if (view.renderer) return;
  const host = document.getElementById("map-view");
  view.renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  view.renderer.setPixelRatio(window.devicePixelRatio || 1);
  view.renderer.setSize(host.clientWidth, host.clientHeight);
  host.appendChild(view.renderer.domElement);
  view.scene = new THREE.Scene();
  view.camera = new THREE.PerspectiveCamera(45, host.clientWidth / host.clientHeight, 0.01, 100);
  view.controls = new OrbitControls(view.camera, view.renderer.domElement);
  view.controls.addEventListener("change", () => view.renderer.render(view.scene, view.camera));
}

async function openMap(objectId) {
  state.selected = objectId;
  renderObjects();
  const panel = document.getElementById("map-panel");
  panel.hidden = false;
  document.getElementById("map-title").textContent = objectId + " (loading…)";
  const m = await api(`/api/objects/${encodeURIComponent(objectId)}/map`);
  ensureView();
  view.scene.clear();
  const n = m.points.length;
  const pos = new Float32Array(n * 3), col = new Float32Array(n * 3);
  const box = new THREE.Box3();
  m.points.forEach((p, i) => {
    // Object frame is z-up; three.js is y-up.
    pos.set([p[0], p[2], -p[1]], i * 3);
    const onTarget = m.target_mask[i] > 0.5;
    col.set(onTarget ? turbo(m.scores[i]) : [0.45, 0.47, 0.5], i * 3);
    if (onTarget) box.expandByPoint(new THREE.Vector3(p[0], p[2], -p[1]));
  });
  const geom = new THREE.BufferGeometry();
  geom.setAttribute("position", new THREE.BufferAttribute(pos, 3));
  geom.setAttribute("color", new THREE.BufferAttribute(col, 3));
  geom.computeBoundingSphere();
  view.scene.add(new THREE.Points(geom, new THREE.PointsMaterial({ size: 0.025, vertexColors: true })));
  if (!box.isEmpty()) view.scene.add(new THREE.Box3Helper(box, new THREE.Color(0xffffff)));
  const s = geom.boundingSphere;
  view.controls.target.copy(s.center);
  view.camera.position.set(s.center.x + 2.2 * s.radius, s.center.y + 0.8 * s.radius, s.center.z + 1.6 * s.radius);
  view.controls.update();
  view.renderer.render(view.scene, view.camera);
  const maxScore = Math.max(0, ...m.scores);
  document.getElementById("map-title").textContent =
    `${objectId} (model version ${m.model_version}, ${n} points, highest score ${fmt(maxScore)})`;
  document.getElementById("map-view").dataset.points = String(n);
}

// ---- workers
async function pollWorkers() {
  const j = await api("/api/workers");
  const now = performance.now();
  const body = document.querySelector("#workers tbody");
  body.replaceChildren(...j.workers.map((w) => {
    const steps = Number(w.env_steps);
    const prev = state.workerSteps.get(w.worker_id);
    const rate = prev && now > prev.t ? ((steps - prev.steps) * 1000) / (now - prev.t) : null;
    state.workerSteps.set(w.worker_id, { steps, t: now });
    const tr = document.createElement("tr");
    [w.worker_name || w.worker_id, w.hostname, w.slots, fmt(rate, 0), fmt(w.seconds_since_heard, 1)].forEach((c, i) => {
      const td = document.createElement("td");
      td.textContent = c;
      if (i >= 2) td.className = "num";
      tr.appendChild(td);
    });
    return tr;
  }));
}

// ---- main loop
async function tick() {
  try {
    const st = await api("/api/status");
    renderSummary(st);
    await Promise.all([pollCurves(), pollObjects(), pollWorkers()]);
    showError("");
  } catch (e) {
    showError(String(e.message || e));
  }
}

async function main() {
  for (const th of document.querySelectorAll("#objects th[data-key]")) {
    th.addEventListener("click", () => {
      const key = th.dataset.key;
      state.sort = { key, dir: state.sort.key === key ? -state.sort.dir : 1 };
      renderObjects();
    });
  }
  document.getElementById("x-axis").addEventListener("change", () => {
    for (const { plot, el } of state.charts.values()) { plot.destroy(); el.remove(); }
    state.charts.clear();
    if (state.curves) { ensureCharts(); redrawCharts(); }
  });
  try {
    document.getElementById("config").textContent = JSON.stringify(await api("/api/config"), null, 2);
  } catch (e) {
    showError(String(e.message || e));
  }
  await tick();
  document.body.dataset.ready = "1";  // the browser test waits for the first full poll
  setInterval(tick, POLL_MS);
}

main();
