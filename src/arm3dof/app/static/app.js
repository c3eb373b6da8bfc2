// arm3dof app: the page over the JSON API (src/arm3dof/app/api.py). No framework: the
// controls build a request, /api/simulate answers it, Plotly draws it. One simulation is
// in flight at a time; a change made meanwhile is sent as soon as it returns (the latest
// state wins), so dragging a slider never queues stale runs.
"use strict";

const $ = (id) => document.getElementById(id);
const COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2"];
const STEPS = 1000;
const PLOT_CONFIG = { displaylogo: false, displayModeBar: false }; // slider positions between the log bounds
const state = {
  meta: null, setup: null, gains: {}, a: null, b: null, pinned: null,
  busy: false, pending: false, changedAt: null, tune: null, sims: 0, draws: 0,
};
window.appState = state; // the browser tests read it

// -- helpers ---------------------------------------------------------------------------------
function showMessage(text) {
  const box = $("message");
  box.textContent = text || "";
  box.hidden = !text;
}

async function api(path, body, method) {
  const init = body === undefined ? { method: method || "GET" }
    : { method: method || "POST", headers: { "Content-Type": "application/json" },
        body: JSON.stringify(body) };
  const resp = await fetch(path, init);
  const type = resp.headers.get("Content-Type") || "";
  if (!resp.ok) {
    const err = type.includes("json") ? (await resp.json()).error : await resp.text();
    throw new Error(err || resp.statusText);
  }
  if (type.includes("json")) return resp.json();
  return resp;
}

function fmt(x, digits) {
  if (x === null || x === undefined || Number.isNaN(x)) return "—";
  return Number(x).toFixed(digits);
}

function parseBox(text) {
  // a number if the box holds one, else the text itself (the server names what is wrong)
  const t = String(text).trim();
  return t !== "" && Number.isFinite(Number(t)) ? Number(t) : t;
}

// -- the request ------------------------------------------------------------------------------
function optional(id, out, key) {
  const v = $(id).value.trim();
  if (v !== "") out[key || id] = parseBox(v);
}

function runRequest(gains) {
  const req = { robot: $("robot").value, scenario: $("scenario").value,
                controller: $("controller").value, gains: gains || state.gains };
  optional("h", req);
  optional("duration", req);
  const plant = { payload: 0, mass_scale: 1, friction_scale: 1 };
  for (const k of Object.keys(plant)) {
    const v = $(k).value.trim();
    if (v !== "" && parseBox(v) !== plant[k]) req[k] = parseBox(v);
  }
  const takes = new Set(state.setup ? state.setup.options : []);
  if (takes.has("switching") && $("switching").value !== "tanh") req.switching = $("switching").value;
  if (takes.has("law") && $("law").value !== "thesis") req.law = $("law").value;
  if (takes.has("eps")) optional("eps", req);
  if (takes.has("torque_limit")) optional("torque_limit", req);
  return req;
}

// -- setup: menus, sliders, presets -----------------------------------------------------------
function fillSelect(sel, items, value) {
  sel.innerHTML = "";
  for (const it of items) {
    const o = document.createElement("option");
    o.value = typeof it === "string" ? it : it.value;
    o.textContent = typeof it === "string" ? it : it.label;
    sel.appendChild(o);
  }
  if (value !== undefined) sel.value = value;
}

async function loadSetup(keepGains) {
  const req = runRequest({});
  delete req.gains;
  const setup = await api("/api/setup", req);
  state.setup = setup;
  $("describe").textContent = `${setup.robot} · ${setup.scenario}: ${setup.describe}`;
  if ($("h").value === "") $("h").placeholder = setup.h;
  if ($("duration").value === "") $("duration").placeholder = setup.duration;
  for (const el of document.querySelectorAll("[data-option]")) {
    el.hidden = !setup.options.includes(el.dataset.option);
  }
  const names = Object.keys(setup.presets);
  fillSelect($("preset"), names, names[0]);
  const cmp = [{ value: "", label: "nothing" }, ...names.map((n) => ({ value: n, label: n }))];
  if (state.pinned && state.pinned.controller === setup.controller) {
    cmp.push({ value: "pinned", label: "pinned gains" });
  }
  const before = $("compare").value;
  fillSelect($("compare"), cmp, cmp.some((c) => c.value === before) ? before : "");
  if (!keepGains || !sameGainNames(setup)) state.gains = structuredClone(setup.presets[names[0]]);
  buildSliders();
}

function sameGainNames(setup) {
  const a = Object.keys(state.gains).sort().join(), b = Object.keys(setup.sliders).sort().join();
  return a === b && Object.values(state.gains).every((v) => v.length === setup.joints.length);
}

function toPos(x, lo, hi) {
  if (!(x > 0)) return 0;
  const p = Math.round(STEPS * Math.log(x / lo) / Math.log(hi / lo));
  return Math.min(STEPS, Math.max(0, p));
}

function fromPos(p, lo, hi) {
  return lo * Math.pow(hi / lo, p / STEPS);
}

function buildSliders() {
  const box = $("gains");
  box.innerHTML = "";
  const { sliders, joints } = state.setup;
  for (const [g, spec] of Object.entries(sliders)) {
    const fs = document.createElement("fieldset");
    const lg = document.createElement("legend");
    lg.innerHTML = `<b>${g}</b> <span class="muted small">${spec.doc}</span>`;
    fs.appendChild(lg);
    joints.forEach((joint, j) => {
      const row = document.createElement("div");
      row.className = "gain";
      const lo = spec.lower[j], hi = spec.upper[j];
      row.innerHTML = `<span class="joint">${joint}</span>`;
      const slider = document.createElement("input");
      Object.assign(slider, { type: "range", min: 0, max: STEPS, step: 1 });
      slider.dataset.gain = g;
      slider.dataset.joint = j;
      slider.title = `${g} of ${joint}: ${lo.toPrecision(3)} to ${hi.toPrecision(3)} (log scale)`;
      const num = document.createElement("input");
      Object.assign(num, { type: "text", inputMode: "decimal", size: 8 });
      num.className = "num";
      num.dataset.gain = g;
      num.dataset.joint = j;
      const value = state.gains[g][j];
      slider.value = toPos(value, lo, hi);
      num.value = typeof value === "number" ? String(Number(value.toPrecision(6))) : String(value);
      slider.addEventListener("input", () => {
        const x = Number(fromPos(Number(slider.value), lo, hi).toPrecision(4));
        num.value = String(x);
        num.classList.remove("bad");
        state.gains[g][j] = x;
        changed();
      });
      num.addEventListener("change", () => {
        const x = parseBox(num.value);
        state.gains[g][j] = x;
        if (typeof x === "number" && x >= 0) slider.value = toPos(x, lo, hi);
        changed();
      });
      row.append(slider, num);
      fs.appendChild(row);
    });
    box.appendChild(fs);
  }
}

function setGains(gains) {
  state.gains = structuredClone(gains);
  buildSliders();
  changed();
}

// -- simulation -------------------------------------------------------------------------------
function changed() {
  state.changedAt = performance.now();
  if (state.busy) { state.pending = true; return; }
  simulate();
}

async function simulate() {
  state.busy = true;
  state.pending = false;
  const started = state.changedAt || performance.now();
  const req = runRequest();
  try {
    const a = await api("/api/simulate", req);
    const fetched = performance.now();
    state.sims += 1;
    state.a = a;
    for (const el of document.querySelectorAll("#gains .num.bad")) el.classList.remove("bad");
    showMessage(a.diverged_at !== null ? `the run diverged at t = ${a.diverged_at} s (NaN after it)` : "");
    await updateB();
    const drawStart = performance.now();
    draw();
    const ms = performance.now() - started;
    state.lastLatency = ms;
    state.lastTiming = { request: fetched - started, draw: performance.now() - drawStart };
    $("timing").textContent = `simulated in ${(a.elapsed * 1000).toFixed(0)} ms · change to plot ${ms.toFixed(0)} ms`;
  } catch (err) {
    showMessage(err.message);
    markBadBoxes(err.message);
  } finally {
    state.busy = false;
    if (state.pending) simulate();
  }
}

function markBadBoxes(message) {
  for (const el of document.querySelectorAll("#gains .num")) {
    const x = parseBox(el.value);
    el.classList.toggle("bad", typeof x !== "number" || x < 0);
  }
  return message;
}

async function updateB() {
  const which = $("compare").value;
  if (!which) { state.b = null; return; }
  let gains;
  if (which === "pinned") {
    if (!state.pinned || state.pinned.controller !== $("controller").value) { state.b = null; return; }
    gains = state.pinned.gains;
  } else {
    gains = state.setup.presets[which];
  }
  const key = JSON.stringify(runRequest(gains));
  if (state.b && state.b.key === key) return;
  const b = await api("/api/simulate", runRequest(gains));
  b.key = key;
  b.name = which === "pinned" ? "pinned" : which;
  state.b = b;
}

// -- drawing ----------------------------------------------------------------------------------
function shownCount(run) {
  // samples up to the end of the shown span: the transient zoom draws only what it shows
  if ($("whole").checked || !run.zoom) return run.t.length;
  const end = run.zoom[1];
  let k = run.t.findIndex((t) => t > end);
  return k < 0 ? run.t.length : Math.min(run.t.length, k + 2);
}

function series(run, what, j) {
  const n = shownCount(run);
  const out = new Array(n);
  for (let k = 0; k < n; k++) out[k] = run[what][k] === null ? null : run[what][k][j];
  return out;
}

function times(run) {
  return run.t.slice(0, shownCount(run));
}

function panel(div, title, ylabel, what, withRef) {
  const a = state.a, b = state.b;
  const traces = [];
  if (a[what] === null) {
    Plotly.react(div, [], { title: { text: `${title}: this law has no sliding variable`, font: { size: 13 } },
      margin: { t: 30, l: 50, r: 10, b: 35 } }, { displaylogo: false, responsive: true });
    return;
  }
  a.joints.forEach((joint, j) => {
    const color = COLORS[j % COLORS.length];
    traces.push({ x: times(a), y: series(a, what, j), name: `${joint}`, legendgroup: joint,
                  line: { color, width: 1.6 }, type: "scattergl", mode: "lines" });
    if (b && b[what] !== null) {
      traces.push({ x: times(b), y: series(b, what, j), name: `${joint} · B`, legendgroup: joint,
                    line: { color, width: 1.3, dash: "dash" }, type: "scattergl", mode: "lines",
                    showlegend: false });
    }
    if (withRef) {
      traces.push({ x: times(a), y: series(a, "q_ref", j), name: `${joint} ref`, legendgroup: joint,
                    line: { color, width: 1, dash: "dot" }, opacity: 0.7, type: "scattergl",
                    mode: "lines", showlegend: false });
    }
  });
  const zoom = !$("whole").checked && a.zoom ? a.zoom : [a.t[0], a.t[a.t.length - 1]];
  const layout = {
    title: { text: title, font: { size: 13 }, x: 0.02 }, uirevision: what,
    showlegend: withRef, hovermode: "x",
    margin: { t: 28, l: 52, r: 10, b: 34 }, legend: { orientation: "h", y: 1.12, x: 1, xanchor: "right", font: { size: 11 } },
    xaxis: { title: { text: "t [s]", standoff: 4 }, range: zoom, autorange: false },
    yaxis: { title: { text: ylabel }, autorange: true }, font: { size: 11 },
    width: $(div).clientWidth, height: $(div).clientHeight,
  };
  layout.xaxis.uirevision = JSON.stringify(zoom);
  Plotly.react(div, traces, layout, PLOT_CONFIG);
}

function draw() {
  panel("plot-q", "q(t) and the reference", "q [rad]", "q", true);
  panel("plot-e", "e(t) = q − q_ref", "e [rad]", "e", false);
  panel("plot-u", "u(t)", "u [N·m]", "u", false);
  panel("plot-s", "s(t), the sliding variable", "s [rad/s]", "s", false);
  metricsTable();
  state.draws += 1;
}

const METRICS = [
  ["rise [s]", (m, j) => m.step[j].rise_time, 4, "rise_time"],
  ["settling [s]", (m, j) => m.step[j].settling_time, 4, "settling_time"],
  ["overshoot [%]", (m, j) => m.step[j].overshoot, 3, "overshoot"],
  ["undershoot [%]", (m, j) => m.step[j].undershoot, 3, "undershoot"],
  ["IAE [rad·s]", (m, j) => m.iae[j], 4, null],
  ["peak |u| [N·m]", (m, j) => m.peak_torque[j], 2, null],
  ["TV(u) [N·m/s]", (m, j) => m.chattering[j], 1, null],
];

function metricsTable() {
  const a = state.a, b = state.b;
  const rep = a.reported && a.reported.metrics ? a.reported : null;
  const head = ["joint", "gains", ...METRICS.map((m) => m[0])];
  const rows = [];
  a.joints.forEach((joint, j) => {
    rows.push([joint, "A", ...METRICS.map(([, f, d]) => fmt(f(a.metrics, j), d))]);
    if (b) {
      rows.push(["", `B (${b.name})`, ...METRICS.map(([, f, d]) => fmt(f(b.metrics, j), d))]);
      rows.push(["", "A − B", ...METRICS.map(([, f, d]) => {
        const x = f(a.metrics, j), y = f(b.metrics, j);
        return x === null || y === null ? "—" : (x - y >= 0 ? "+" : "") + (x - y).toFixed(d);
      })]);
    }
    if (rep) {
      rows.push(["", `${rep.label} reports`, ...METRICS.map(([, , d, key]) =>
        key && rep.metrics[key] ? fmt(rep.metrics[key][j], d) : "")]);
    }
  });
  let html = `<table><thead><tr>${head.map((h) => `<th>${h}</th>`).join("")}</tr></thead><tbody>`;
  for (const r of rows) {
    const cls = r[1] === "A" ? ' class="first"' : "";
    html += `<tr${cls}>${r.map((c, i) => `<td${i > 1 ? ' class="n"' : ""}>${c}</td>`).join("")}</tr>`;
  }
  html += "</tbody></table>";
  let cost = `<p id="cost">cost J (4.25), w = ${a.w}: <b>${fmt(a.cost, 4)}</b> (${a.label}, A)`;
  if (b) cost += ` · B: ${fmt(b.cost, 4)} · A − B: ${fmt(a.cost - b.cost, 4)}`;
  cost += "</p>";
  if (rep) cost += `<p class="muted small">${rep.note}</p>`;
  $("metrics").innerHTML = html + cost;
}

// -- tune -------------------------------------------------------------------------------------
async function startTune() {
  const req = runRequest();
  delete req.gains;
  const swarm = $("swarm").value.trim(), iters = $("iters").value.trim();
  if (swarm) req.swarm = parseBox(swarm);
  if (iters) req.iters = parseBox(iters);
  try {
    state.tune = await api("/api/tune", req);
    $("tune-cancel").disabled = false;
    $("tune-start").disabled = true;
    pollTune();
  } catch (err) {
    showMessage(err.message);
  }
}

async function pollTune() {
  const t = await api(`/api/tune/${state.tune.id}`);
  state.tune = t;
  const eta = t.eta === null ? "" : ` · about ${t.eta.toFixed(1)} s left`;
  const best = t.best === null ? "" : ` · best J = ${t.best.toPrecision(6)}`;
  $("tune-status").textContent = `${t.state}: iteration ${t.iteration} of ${t.iters}${best}` +
    ` · ${t.elapsed.toFixed(1)} s${eta}` + (t.error ? ` · ${t.error}` : "");
  Plotly.react("plot-tune", [{ x: t.history.map((_, i) => i + 1), y: t.history, mode: "lines+markers",
    marker: { size: 4 }, line: { color: "#1f77b4" }, name: "best J" }],
  { margin: { t: 10, l: 50, r: 10, b: 34 }, xaxis: { title: { text: "iteration", standoff: 4 }, range: [0, t.iters + 1] },
    yaxis: { title: { text: "best J" } }, font: { size: 11 } }, { displaylogo: false, responsive: true });
  if (t.state === "starting" || t.state === "running") {
    setTimeout(pollTune, 300);
    return;
  }
  $("tune-cancel").disabled = true;
  $("tune-start").disabled = false;
  if (t.state === "done" && t.gains) {
    if ($("controller").value === t.controller) {
      await loadSetup(true);
      setGains(Object.fromEntries(Object.entries(t.gains).map(([g, v]) =>
        [g, v.length === 1 ? state.setup.joints.map(() => v[0]) : v])));
      $("tune-status").textContent += ` · tuned gains loaded (J = ${t.cost.toPrecision(6)}; written to ${t.out})`;
    }
  }
}

async function cancelTune() {
  if (state.tune) await api(`/api/tune/${state.tune.id}`, undefined, "DELETE");
}

// -- certificate ------------------------------------------------------------------------------
async function certificate() {
  const req = runRequest();
  req.samples = parseBox($("cert-samples").value);
  $("cert-status").textContent = `checking on ${req.samples} sampled plants and the nominal one …`;
  try {
    const c = await api("/api/certificate", req);
    $("cert-status").textContent = c.method;
    drawCertificate(c);
  } catch (err) {
    $("cert-status").textContent = "";
    showMessage(err.message);
  }
}

function verdict(v) {
  // as `arm3dof certify` prints it: in, +m % (a bound m % larger is tolerated) or out, ×f
  if (v.margin === null) return v.inside ? "in" : "out";
  if (v.inside) return `in, +${(100 * v.margin).toFixed(0)} %`;
  return v.margin > -1 ? `out, ×${(1 / (1 + v.margin)).toPrecision(2)}` : "out";
}

function drawCertificate(c) {
  const box = $("cert-plots");
  box.innerHTML = "";
  const [gx, gy] = c.axes;
  let table = `<table><thead><tr><th>joint</th><th>${c.axes.join(", ")}</th><th>L</th>` +
    `${c.joints[0].verdicts.map((v) => `<th title="${v.source}">${v.name}</th>`).join("")}</tr></thead><tbody>`;
  c.joints.forEach((j) => {
    table += `<tr><td>${j.joint}</td><td>${c.axes.map((g) => fmt(j.gains[g], 4)).join(", ")}</td>` +
      `<td>${j.bound === null ? "—" : j.bound.toPrecision(3)}</td>` +
      j.verdicts.map((v) => `<td class="${v.inside ? "in" : "out"}">${verdict(v)}</td>`).join("") +
      "</tr>";
    if (!j.region || !gy) return;
    const div = document.createElement("div");
    div.className = "cert-plot";
    box.appendChild(div);
    const r = j.region;
    const xmax = Math.max(...r.k1, j.gains[gx]) * 50;
    Plotly.react(div, [
      { x: [...r.k1, xmax, xmax], y: [...r.k2, r.k2[r.k2.length - 1], r.k2[0]], fill: "toself",
        fillcolor: "rgba(44,160,44,0.15)", line: { color: "#2ca02c" }, mode: "lines",
        name: "stable region (Seeber & Horn)" },
      { x: [r.levant[0]], y: [r.levant[1]], mode: "markers", marker: { symbol: "diamond", color: "#ff7f0e" },
        name: "Levant's setting" },
      { x: [j.gains[gx]], y: [j.gains[gy]], mode: "markers", marker: { symbol: "star", size: 13, color: "black" },
        name: "these gains" },
    ], { title: { text: j.joint, font: { size: 12 } }, showlegend: false,
         margin: { t: 26, l: 48, r: 8, b: 36 }, font: { size: 10 },
         width: div.clientWidth, height: div.clientHeight,
         xaxis: { type: "log", dtick: 1, title: { text: gx, standoff: 2 } },
         yaxis: { type: "log", dtick: 1, exponentformat: "power", title: { text: gy } } },
    { displaylogo: false, responsive: true });
  });
  $("cert-table").innerHTML = table + "</tbody></table>";
}

// -- downloads and the scene -------------------------------------------------------------------
async function download(path, body, name) {
  try {
    const resp = await api(path, body);
    const url = URL.createObjectURL(await resp.blob());
    const a = document.createElement("a");
    Object.assign(a, { href: url, download: name });
    document.body.appendChild(a);
    a.click();
    a.remove();
    setTimeout(() => URL.revokeObjectURL(url), 10000);
  } catch (err) {
    showMessage(err.message);
  }
}

async function showScene() {
  const frame = $("scene");
  $("scene-show").disabled = true;
  try {
    const resp = await api("/api/scene.html", runRequest());
    frame.srcdoc = await resp.text();
    frame.hidden = false;
  } catch (err) {
    showMessage(err.message);
  } finally {
    $("scene-show").disabled = false;
  }
}

// -- start ------------------------------------------------------------------------------------
async function start() {
  try {
    const meta = await api("/api/meta");
    state.meta = meta;
    fillSelect($("robot"), meta.robots, meta.robot);
    fillSelect($("scenario"), meta.scenarios, "step");
    fillSelect($("controller"), meta.controllers.map((c) => ({ value: c.name, label: `${c.label} (${c.name})` })), meta.controller);
    await loadSetup(false);
    changed();
  } catch (err) {
    showMessage(err.message);
  }
  const reload = async () => {
    try { await loadSetup(false); changed(); } catch (err) { showMessage(err.message); }
  };
  for (const id of ["robot", "scenario", "controller"]) $(id).addEventListener("change", reload);
  for (const id of ["h", "duration", "payload", "mass_scale", "friction_scale", "eps",
                    "torque_limit", "switching", "law"]) $(id).addEventListener("change", changed);
  $("whole").addEventListener("change", () => state.a && draw());
  let resizing = null;
  window.addEventListener("resize", () => {
    clearTimeout(resizing);
    resizing = setTimeout(() => state.a && draw(), 150);
  });
  $("compare").addEventListener("change", changed);
  $("load-preset").addEventListener("click", () => setGains(state.setup.presets[$("preset").value]));
  $("pin").addEventListener("click", () => {
    state.pinned = { controller: $("controller").value, gains: structuredClone(state.gains) };
    if (![...$("compare").options].some((o) => o.value === "pinned")) {
      const o = document.createElement("option");
      Object.assign(o, { value: "pinned", textContent: "pinned gains" });
      $("compare").appendChild(o);
    }
    $("compare").value = "pinned";
    state.b = null;
    changed();
  });
  $("dl-gains").addEventListener("click", () => download("/api/gains.toml", runRequest(), "gains.toml"));
  $("dl-run").addEventListener("click", () => download("/api/run.zip", runRequest(), "run.zip"));
  $("tune-start").addEventListener("click", startTune);
  $("tune-cancel").addEventListener("click", cancelTune);
  $("cert-run").addEventListener("click", certificate);
  $("scene-show").addEventListener("click", showScene);
}

if (typeof Plotly === "undefined") {
  showMessage("Plotly.js did not load: install the app extra, pip install 'arm3dof[app]'");
} else {
  start();
}
