// The calbench dashboard: the HTTP API and its event stream, drawn. Served by calbenchd from
// its own binary, with Debian's Chart.js; nothing is fetched from anywhere else.
//
// Authentication: the API token is asked for once and exchanged for an HttpOnly session cookie
// (POST /api/v1/session); the page never keeps the token. Requests that change something carry
// the session's CSRF token in the header the daemon names (X-CSRF-Token).
"use strict";

const AXES = ["X", "Y", "Z"];
const ACTIVE = new Set(["idle", "homing", "moving", "settling", "measuring", "paused",
                        "waiting-for-operator"]);
const PAUSABLE = new Set(["homing", "moving", "settling", "measuring", "waiting-for-operator"]);
const RESUMABLE = new Set(["paused", "interrupted", "failed"]);
const BENCH_REFRESH_MS = 10000;
const HELD = new Set(["paused", "waiting-for-operator"]);

const ui = {};
const page = {
  csrf: null,
  csrfHeader: "X-CSRF-Token",
  events: null,
  benchTimer: null,
  sequences: [],
  runId: null,      // the run shown in "Current run" and the figures
  status: null,     // its last status
  state: null,      // its state, as last heard
  positions: {},    // per axis, the position indices already drawn
  charts: {},
  residualCharts: {},
  step: null,
  runsShown: null,  // the runs table's data as last drawn
  eta: null,        // an EtaEstimator (below)
  progress: { done: 0, total: 0 },
};

function $(id) { return document.getElementById(id); }

function text(el, value) { el.textContent = value === undefined || value === null ? "" : String(value); }

function element(tag, attributes, children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attributes || {})) {
    if (k === "text") e.textContent = v; else if (k === "class") e.className = v; else e.setAttribute(k, v);
  }
  for (const c of children || []) e.append(c);
  return e;
}

// Each body cell gets its column's heading as data-label: a collapsed table (narrow screens,
// dashboard.css) shows it before the value.
function labelCells(table) {
  const headings = [...table.tHead.rows[0].cells].map((c) => c.textContent.trim());
  for (const row of table.tBodies[0].rows)
    [...row.cells].forEach((c, k) => { if (c.tagName === "TD" && headings[k]) c.dataset.label = headings[k]; });
}

function number(v, digits) {
  if (typeof v !== "number" || !Number.isFinite(v)) return "\u2014";
  const a = Math.abs(v);
  if (a !== 0 && (a < 1e-3 || a >= 1e5)) return v.toExponential(digits - 1);
  return v.toPrecision(digits);
}

// "value \u00b1 U (k = 2.00)": the expanded uncertainty (95 %) of the parameter's budget with
// its coverage factor, rounded as GUM 7.2.6 (the budget's own `rounded`), as `calbench run` and
// the report print it. Without a budget, the fit's standard uncertainty, labelled so. The
// label goes on a line of its own: [value text, label text].
function withExpanded(v, budget, u, digits) {
  if (typeof v !== "number") return "\u2014";
  if (budget && typeof budget.k === "number" && typeof budget.U === "number") {
    const r = budget.rounded || { value: number(v, digits), U: number(budget.U, 2) };
    return [r.value + " \u00b1 " + r.U, "(k = " + budget.k.toFixed(2) + ")"];
  }
  if (typeof u === "number") return [number(v, digits), "(u = " + number(u, 2) + ", fit only, k = 1)"];
  return number(v, digits);
}

// The ETA from the positions measured while the run ran: the median time between two
// consecutive positions times the positions left. An interval that spans a pause or an
// operator prompt is not counted, nor the homing before the first position (which made the
// daemon's own first estimate twice the run), so the estimate neither jumps after a pause nor
// starts far off. Times in ms (performance.now()), given by the caller.
class EtaEstimator {
  constructor() { this.reset(); }
  reset() { this.last = null; this.intervals_ms = []; this.held = false; }
  // The run is held (paused, waiting for the operator) or runs again.
  hold(held) { this.held = held; this.last = null; }
  progress(done, now_ms) {
    if (!this.held && this.last && done === this.last.done + 1) {
      this.intervals_ms.push(now_ms - this.last.at_ms);
      if (this.intervals_ms.length > 24) this.intervals_ms.shift();
    }
    this.last = this.held ? null : { done, at_ms: now_ms };
  }
  // Seconds left, or null while held or before two intervals were seen.
  remaining_s(done, total) {
    if (this.held || this.intervals_ms.length < 2 || !(total > done)) return null;
    const sorted = this.intervals_ms.slice().sort((a, b) => a - b);
    const mid = sorted.length >> 1;
    const median = sorted.length % 2 ? sorted[mid] : (sorted[mid - 1] + sorted[mid]) / 2;
    return median * (total - done) / 1000;
  }
}
page.eta = new EtaEstimator();
window.calbenchDashboard = { page, EtaEstimator, notifications };  // for the browser test

function duration(s) {
  if (typeof s !== "number" || !Number.isFinite(s)) return "";
  s = Math.max(0, Math.round(s));
  const h = Math.floor(s / 3600), m = Math.floor((s % 3600) / 60), r = s % 60;
  if (h) return h + " h " + m + " min";
  if (m) return m + " min " + r + " s";
  return r + " s";
}

function tumbleAngle(deg) { return ((deg % 360) + 360) % 360; }

// --- the API -------------------------------------------------------------------------------

class Unauthorized extends Error {}

async function api(method, path, body) {
  const headers = {};
  if (method !== "GET" && page.csrf) headers[page.csrfHeader] = page.csrf;
  if (body !== undefined) headers["Content-Type"] = "application/json";
  const res = await fetch(path, { method, headers, body, credentials: "same-origin", cache: "no-store" });
  const type = res.headers.get("Content-Type") || "";
  const data = type.includes("json") ? await res.json().catch(() => null) : await res.text();
  if (res.status === 401 && path !== "/api/v1/session") {
    signedOut("the session has ended: sign in again");
    throw new Unauthorized(data && data.error ? data.error : "401");
  }
  return { status: res.status, data };
}

function errorText(r) {
  if (r.data && typeof r.data === "object" && r.data.error) return r.data.error;
  return "HTTP " + r.status;
}

// --- sign in and out -----------------------------------------------------------------------

async function start() {
  for (const id of ["login", "login-form", "token", "login-error", "dashboard", "connection",
    "logout", "bench-name", "run-id", "run-state", "run-step", "run-axis", "run-angle",
    "run-progress", "run-progress-text", "run-eta", "run-error", "prompt", "prompt-message",
    "ack", "pause", "resume", "abort", "control-error", "bench-table", "bench-probed",
    "calibration-source", "calibration-table", "calibration-notes", "start-form", "shipped",
    "upload", "queue", "start-result", "start-errors", "queue-panel", "queue-list",
    "runs-table", "source-shipped", "source-upload", "events-list", "event-filters",
    "event-search", "events-count", "events-clear", "queue-error", "parameters"])
    ui[id] = $(id);
  page.eventPane = new EventPane(ui["events-list"], ui["event-filters"], ui["event-search"],
    ui["events-count"]);
  ui["events-clear"].addEventListener("click", () => page.eventPane.clear());
  ui["login-form"].addEventListener("submit", signIn);
  ui.logout.addEventListener("click", signOut);
  ui["start-form"].addEventListener("submit", startRun);
  ui.upload.addEventListener("change", async () => {
    ui["source-upload"].checked = true;
    if (ui.upload.files[0]) showParameters(ui.parameters, await readFile(ui.upload.files[0]));
  });
  ui.shipped.addEventListener("change", () => {
    ui["source-shipped"].checked = true;
    showShippedParameters();
  });
  for (const action of ["pause", "resume", "abort", "ack"])
    ui[action].addEventListener("click", () => control(action));
  // Signed out is a 200 {"authenticated_by": null} here, not a 401 (docs/http-api.md).
  const r = await api("GET", "/api/v1/session");
  if (r.status === 200 && r.data.authenticated_by === "session") {
    page.csrf = r.data.csrf_token;
    page.csrfHeader = r.data.csrf_header || page.csrfHeader;
    return signedIn();
  }
  signedOut(r.data && r.data.session_ended ? "the session has ended: sign in again" : "");
}

async function signIn(event) {
  event.preventDefault();
  const token = ui.token.value.trim();
  ui.token.value = "";
  text(ui["login-error"], "");
  const res = await fetch("/api/v1/session", {
    method: "POST", headers: { Authorization: "Bearer " + token }, credentials: "same-origin",
    cache: "no-store" });
  const data = await res.json().catch(() => null);
  if (res.status !== 201) {
    text(ui["login-error"], "The token was refused (HTTP " + res.status + "): " +
      (data && data.error ? data.error : ""));
    return;
  }
  page.csrf = data.csrf_token;
  page.csrfHeader = data.csrf_header || page.csrfHeader;
  signedIn();
}

async function signOut() {
  try { await api("DELETE", "/api/v1/session"); } catch (e) { /* signed out either way */ }
  signedOut("");
}

function signedOut(why) {
  page.csrf = null;
  if (page.events) { page.events.close(); page.events = null; }
  if (page.benchTimer) { clearInterval(page.benchTimer); page.benchTimer = null; }
  ui.dashboard.hidden = true;
  ui.logout.hidden = true;
  ui.login.hidden = false;
  text(ui.connection, "not signed in");
  text(ui["login-error"], why);
  ui.token.focus();
}

async function signedIn() {
  ui.login.hidden = true;
  ui.dashboard.hidden = false;
  // Made once the dashboard is shown: a chart made inside a hidden element keeps a wrong size.
  if (!Object.keys(page.charts).length) { makeCharts(); resetCharts(); }
  ui.logout.hidden = false;
  text(ui.connection, "signed in");
  askForNotifications();
  openEvents();
  try {
    await Promise.all([loadSequences(), refreshRuns(), refreshBench(), refreshRecords()]);
  } catch (e) {
    if (!(e instanceof Unauthorized)) throw e;
  }
  page.benchTimer = setInterval(() => {
    refreshBench().catch(() => {});
    refreshRuns().catch(() => {});  // started / ended of runs that have ended meanwhile
    refreshRecords().catch(() => {});  // records.js: a run recorded, a due date passed
  }, BENCH_REFRESH_MS);
}

// --- the event stream ----------------------------------------------------------------------

function openEvents() {
  // Same origin: the session cookie goes with it (EventSource cannot send headers).
  const es = new EventSource("/api/v1/events");
  page.events = es;
  es.addEventListener("open", () => text(ui.connection, "live"));
  es.addEventListener("error", async () => {
    if (page.events !== es) return;
    text(ui.connection, "reconnecting");
    if (es.readyState !== EventSource.CLOSED) return;  // the browser retries by itself
    // Refused (401, 429) or the daemon went away: ask whether the session still holds.
    page.events = null;
    try {
      const r = await api("GET", "/api/v1/session");
      if (r.status === 200 && r.data && r.data.authenticated_by) setTimeout(() => { if (page.csrf && !page.events) openEvents(); }, 2000);
      else signedOut("the session has ended: sign in again");
    } catch (e) {
      setTimeout(() => { if (page.csrf && !page.events) openEvents(); }, 2000);
    }
  });
  for (const type of ["reading", "progress", "state", "calibration", "prompt", "queue", "started",
    "fault", "submitted"])
    es.addEventListener(type, (m) => {
      let data;
      try { data = JSON.parse(m.data); } catch (e) { return; }
      if (data && typeof data === "object") {
        page.eventPane.take(type, data);
        benchEvent(type, data);
        notifyEvent(type, data);
      }
      if (handlers[type]) handlers[type](data);
    });
}

const handlers = {
  reading(e) {
    if (e.run !== page.runId) return showRun(e.run);
    addPoint(e.axis, e.position, e.angle_deg, e.means_v ? e.means_v["u_" + String(e.axis).toLowerCase()] : null);
    text(ui["run-axis"], e.axis || "dwell");
    text(ui["run-angle"], typeof e.angle_deg === "number" ? e.angle_deg.toFixed(1) + " deg" : "dwell");
  },
  progress(e) {
    if (e.run !== page.runId) return showRun(e.run);
    page.eta.progress(e.done, performance.now());
    showProgress(e.done, e.total);
    updateRunRow(e.run, null, e.done, e.total);
    if (e.step !== page.step) refreshStatus();
  },
  state(e) {
    // Another run's state: follow it only when it holds the bench. A queued run that is removed
    // ends "aborted" without ever running: the page stays with the run it shows.
    if (e.run !== page.runId) return ACTIVE.has(e.state) ? showRun(e.run) : refreshRuns();
    showState(e.state);
    updateRunRow(e.run, e.state);
    if (e.error) text(ui["run-error"], e.error);
    if (e.state !== "waiting-for-operator") ui.prompt.hidden = true;
    if (!ACTIVE.has(e.state)) { refreshRuns(); refreshStatus(); refreshCalibration(); }
    else if (e.step !== undefined && e.step !== page.step) refreshStatus();
  },
  calibration(e) {
    if (e.run !== page.runId) return showRun(e.run);
    if (e.calibration) {
      showCalibration(e.calibration, "after step " + e.step + " of run " + e.run);
      drawResiduals(e.run, e.calibration);
    }
  },
  prompt(e) {
    if (e.run !== page.runId) return showRun(e.run);
    showPrompt(e.message);
  },
  queue(e) { showQueue(e.queue); refreshRuns(); },
  // A campaign took the bench (a queued run starting, a resume): follow it.
  started(e) { if (e.run !== page.runId) showRun(e.run); else refreshStatus(); },
};

// --- the current run -----------------------------------------------------------------------

async function showRun(id) {
  if (!id || id === page.runId) return;
  page.runId = id;
  page.step = null;
  page.eta.reset();
  resetCharts();
  text(ui["run-id"], id);
  text(ui["run-axis"], "");
  text(ui["run-angle"], "");
  text(ui["run-error"], "");
  text(ui["control-error"], "");
  ui.prompt.hidden = true;
  await Promise.all([refreshStatus(), loadReadings(id), refreshCalibration(), refreshRuns()]);
}

async function refreshStatus() {
  const id = page.runId;
  if (!id) return;
  const r = await api("GET", "/api/v1/runs/" + encodeURIComponent(id));
  if (r.status !== 200 || id !== page.runId) return;
  const s = r.data;
  page.status = s;
  page.step = s.current_step;
  showState(s.state);
  if (s.progress) showProgress(s.progress.done, s.progress.total);
  text(ui["run-step"], s.current_step === null || s.current_step === undefined ? "" :
    "/steps/" + s.current_step + (s.current_step_type ? " (" + s.current_step_type + ")" : ""));
  text(ui["run-error"], s.last_error || s.damaged || "");
  if (s.prompt && s.state === "waiting-for-operator") showPrompt(s.prompt); else ui.prompt.hidden = true;
}

function showState(state) {
  ui["run-state"].className = "state " + (PAUSABLE.has(state) ? "running " : "") + state;
  text(ui["run-state"], state);
  page.state = state;
  if (page.status) page.status.state = state;
  ui.pause.disabled = !PAUSABLE.has(state);
  ui.resume.disabled = !RESUMABLE.has(state);
  ui.abort.disabled = !ACTIVE.has(state);
  if (HELD.has(state) !== page.eta.held) page.eta.hold(HELD.has(state));
  showEta();
}

function showProgress(done, total) {
  page.progress = { done: done || 0, total: total || 0 };
  ui["run-progress"].max = Math.max(1, total || 0);
  ui["run-progress"].value = done || 0;
  text(ui["run-progress-text"], (done || 0) + " of " + plural(total || 0, "position"));
  showEta();
}

// Hidden while the run is held or has ended; "estimating" until two positions were timed.
function showEta() {
  const { done, total } = page.progress;
  const state = page.state;
  const running = PAUSABLE.has(state) && !HELD.has(state);
  const left = page.eta.remaining_s(done, total);
  ui["run-eta"].parentElement.hidden = !running || done >= total;
  text(ui["run-eta"], left === null ? "estimating" : duration(left));
}

function plural(n, noun) { return n + " " + noun + (n === 1 ? "" : "s"); }

function showPrompt(message) {
  text(ui["prompt-message"], message);
  ui.prompt.hidden = false;
}

async function control(action) {
  text(ui["control-error"], "");
  if (!page.runId) return;
  const r = await api("POST", "/api/v1/runs/" + encodeURIComponent(page.runId) + "/" + action);
  if (r.status !== 202) text(ui["control-error"], action + ": " + errorText(r));
  else if (action === "ack") ui.prompt.hidden = true;
}

// --- figures -------------------------------------------------------------------------------

function makeCharts() {
  if (typeof Chart === "undefined") return;
  for (const axis of AXES) {
    page.charts[axis] = new Chart($("chart-" + axis), {
      type: "scatter",
      data: { datasets: [
        { label: "measured (mean of the samples)", data: [], pointRadius: 3,
          backgroundColor: "#1f5fa8", borderColor: "#1f5fa8", showLine: false },
        { label: "fit", data: [], pointRadius: 0, showLine: true, borderColor: "#d07000",
          borderWidth: 1.5, backgroundColor: "#d07000" },
      ] },
      options: {
        animation: false, responsive: true, maintainAspectRatio: false,
        plugins: {
          title: { display: true, text: "Axis " + axis + ": output against angle" },
          tooltip: { callbacks: { label: (c) => c.dataset.label + ": " + c.raw.x.toFixed(1) +
            " deg, " + c.raw.y.toPrecision(7) + " V" } },
        },
        scales: {
          x: { type: "linear", min: 0, max: 360, ticks: { stepSize: 60 },
               title: { display: true, text: "tumble angle (deg)" } },
          y: { title: { display: true, text: "U (V)" } },
        },
      },
    });
    page.residualCharts[axis] = residualChart($("residuals-" + axis), axis);
  }
}

function resetCharts() {
  page.positions = {};
  for (const axis of AXES) {
    page.positions[axis] = new Set();
    const c = page.charts[axis];
    if (c) { c.data.datasets[0].data = []; c.data.datasets[1].data = []; c.update(); }
    if (page.residualCharts[axis]) showResiduals(page.residualCharts[axis], {});
    showPointCount(axis);
  }
}

function addPoint(axis, position, angle, volts) {
  if (!AXES.includes(axis) || typeof angle !== "number" || typeof volts !== "number") return;
  const seen = page.positions[axis];
  if (seen.has(position)) return;
  seen.add(position);
  const c = page.charts[axis];
  if (c) { c.data.datasets[0].data.push({ x: tumbleAngle(angle), y: volts }); c.update("none"); }
  showPointCount(axis);
}

function showPointCount(axis) {
  const n = page.positions[axis].size;
  $("figure-" + axis).classList.toggle("empty", n === 0);
  text($("points-" + axis), axis + ": " + (n ? plural(n, "position") : "not measured yet"));
}

// The readings so far of a run shown after it started (the page opened mid-run): readings.csv's
// rows as JSON (GET /api/v1/runs/{id}/readings), the output in u_x_v, u_y_v, u_z_v.
async function loadReadings(id) {
  const r = await api("GET", "/api/v1/runs/" + encodeURIComponent(id) + "/readings?optional");
  if (r.status !== 200 || id !== page.runId || !r.data || !Array.isArray(r.data.readings)) return;
  for (const row of r.data.readings) {
    if (!AXES.includes(row.axis)) continue;
    addPoint(row.axis, row.position, row.angle_deg, row["u_" + row.axis.toLowerCase() + "_v"]);
  }
}

// The tumble model's harmonics (IEEE 1293 fit), else the paper's U_add + c cos(angle).
function fitCurve(a) {
  const t = a.tumble, p = a.paper;
  const h = t && t.harmonics_v;
  if (!h && !p) return [];
  const curve = [];
  for (let deg = 0; deg <= 360; deg += 2) {
    const th = deg * Math.PI / 180;
    let u = 0;
    if (h) {
      (h.a || []).forEach((c, k) => { if (typeof c === "number") u += c * Math.cos(k * th); });
      (h.b || []).forEach((c, k) => { if (k > 0 && typeof c === "number") u += c * Math.sin(k * th); });
    } else {
      u = p.additive_v + p.multiplicative_v_per_g * Math.cos(th);
    }
    curve.push({ x: deg, y: u });
  }
  return curve;
}

// --- calibration ---------------------------------------------------------------------------

async function refreshCalibration() {
  const id = page.runId;
  if (!id) return;
  const r = await api("GET", "/api/v1/runs/" + encodeURIComponent(id) + "/calibration?optional");
  if (r.status !== 200 || id !== page.runId || !r.data || !r.data.axes) return;
  showCalibration(r.data, "run " + id);
  await drawResiduals(id, r.data);
}

// The residuals need the readings' scatter (not in the reading events): fetched once per
// calibration, at each sweep's end.
async function drawResiduals(id, cal) {
  const r = await api("GET", "/api/v1/runs/" + encodeURIComponent(id) + "/readings?optional");
  if (id !== page.runId) return;
  const rows = r.status === 200 && r.data && Array.isArray(r.data.readings) ? r.data.readings : [];
  for (const axis of AXES)
    if (page.residualCharts[axis]) showResiduals(page.residualCharts[axis], residualsOf(axis, cal, rows));
}

function showCalibration(cal, source) {
  const body = ui["calibration-table"].tBodies[0];
  body.replaceChildren();
  for (const axis of AXES) {
    const a = cal.axes && cal.axes[axis];
    const c = page.charts[axis];
    if (c) { c.data.datasets[1].data = a ? fitCurve(a) : []; c.update("none"); }
    if (!a) continue;
    const p = a.paper || {}, t = a.tumble || {}, u = t.uncertainty || {}, b = t.uncertainty_budget || {};
    const cells = [a.positions, number(p.additive_v, 6), number(p.multiplicative_v_per_g, 6),
      withExpanded(t.scale_factor_v_per_g, b.scale_factor_v_per_g, u.scale_factor_v_per_g, 6),
      withExpanded(t.bias_v, b.bias_v, u.bias_v, 6), withExpanded(t.k2_g_per_g2, b.k2_g_per_g2, u.k2_g_per_g2, 3),
      withExpanded(t.misalignment_p_rad, b.misalignment_p_rad, u.misalignment_p_rad, 3), number(t.residual_rms_v, 3)];
    body.append(element("tr", { "data-axis": axis }, [element("th", { text: axis }),
      ...cells.map((v) => Array.isArray(v)
        ? element("td", { class: "num" }, [v[0], element("span", { class: "coverage", text: v[1] })])
        : element("td", { class: "num", text: v === undefined ? "\u2014" : String(v) }))]));
  }
  labelCells(ui["calibration-table"]);
  const notes = [];
  if (cal.partial) notes.push("partial: " + cal.positions_used + " of " + plural(cal.positions_planned, "position"));
  for (const n of cal.not_computed || []) notes.push("not computed: " + n.method + ": " + n.reason);
  if (cal.three_axis_model && cal.three_axis_model.trusted)
    notes.push("three-axis model to trust: " + cal.three_axis_model.trusted);
  text(ui["calibration-notes"], notes.join("; "));
  text(ui["calibration-source"], "latest calibration: " + source);
}

// --- bench ---------------------------------------------------------------------------------

// --- runs, queue, start --------------------------------------------------------------------

function link(href, label, download) {
  const a = element("a", { href, text: label, target: "_blank", rel: "noopener" });
  if (download) a.setAttribute("download", download);
  return a;
}

async function refreshRuns() {
  const r = await api("GET", "/api/v1/runs");
  if (r.status !== 200) return;
  const runs = r.data.runs || [];
  showQueue(r.data.queue);
  // Rebuilt only when something changed: links under the pointer stay where they are.
  const shown = JSON.stringify(runs);
  if (shown !== page.runsShown) {
    page.runsShown = shown;
    showRuns(runs);
  }
  if (!page.runId && runs.length) {
    const active = runs.find((s) => ACTIVE.has(s.state));
    await showRun((active || runs[runs.length - 1]).id);
  }
}

function showRuns(runs) {
  const body = ui["runs-table"].tBodies[0];
  body.replaceChildren();
  for (const s of runs.slice().reverse()) {
    const base = "/api/v1/runs/" + encodeURIComponent(s.id);
    const files = element("td", {}, s.state === "queued"
      ? ["number " + (s.queue_position + 1) + " in the queue"]
      : [link(base + "/report", "report"), " ",
        link(base + "/readings.csv", "readings.csv", s.id + "-readings.csv"), " ",
        link(base + "/calibration", "calibration.json", s.id + "-calibration.json")]);
    body.append(element("tr", { "data-run": s.id }, [
      element("td", { text: s.id }),
      element("td", {}, [element("span", { class: "state " + s.state, text: s.state })]),
      element("td", { class: "num", text: s.progress ? s.progress.done + " / " + s.progress.total : "" }),
      element("td", { text: s.started || "" }), element("td", { text: s.ended || "" }), files]));
  }
  labelCells(ui["runs-table"]);
}

// The runs waiting for the bench, first to start first, each with its sequence's name: move
// up / down (POST .../move {"queue_position"}) and remove (abort of a queued run removes it).
function showQueue(queue) {
  ui["queue-panel"].hidden = !Array.isArray(queue) || !queue.length;
  if (!Array.isArray(queue)) return;
  const act = async (q, what, request) => {
    const r = await request();
    if (r.status !== 200 && r.status !== 202) text(ui["queue-error"], what + " " + q.id + ": " + errorText(r));
    else text(ui["queue-error"], "");
    await refreshRuns();
  };
  const button = (label, cls, disabled, onClick) => {
    const b = element("button", { type: "button", class: cls, text: label });
    b.disabled = disabled;
    b.addEventListener("click", onClick);
    return b;
  };
  const move = (q, to) => () => act(q, "move", () => api("POST",
    "/api/v1/runs/" + encodeURIComponent(q.id) + "/move", JSON.stringify({ queue_position: to })));
  ui["queue-list"].replaceChildren(...queue.map((q, k) => element("li", { "data-run": q.id }, [
    element("span", { class: "queue-name", text: q.name || "(no name)" }), " ",
    element("span", { class: "queue-id hint", text: q.id + (q.total_positions ? ", " +
      plural(q.total_positions, "position") : "") + (q.queued ? ", queued " + q.queued : "") }), " ",
    element("span", { class: "queue-actions" }, [
      button("\u2191", "up", k === 0, move(q, k - 1)),
      button("\u2193", "down", k + 1 === queue.length, move(q, k + 1)),
      button("remove", "remove", false, () => act(q, "remove", () =>
        api("POST", "/api/v1/runs/" + encodeURIComponent(q.id) + "/abort")))]),
  ])));
  for (const li of ui["queue-list"].children) {
    li.querySelector(".up").setAttribute("aria-label", "move up");
    li.querySelector(".down").setAttribute("aria-label", "move down");
  }
}

// The current run's row in the runs table follows its events (the table is fetched again only
// when a run ends).
function updateRunRow(id, state, done, total) {
  const row = ui["runs-table"].querySelector("tr[data-run='" + CSS.escape(id) + "']");
  if (!row) return;
  if (state) {
    const badge = row.cells[1].firstChild;
    badge.className = "state " + state;
    text(badge, state);
  }
  if (typeof done === "number") text(row.cells[2], done + " / " + total);
}

async function loadSequences() {
  const r = await api("GET", "/api/v1/sequences");
  if (r.status !== 200) return;
  page.sequences = r.data.sequences || [];
  ui.shipped.replaceChildren(...page.sequences.map((q) => element("option", { value: q.name, text: q.name })));
  const quick = page.sequences.findIndex((q) => q.name === "quick-check.json");
  if (quick >= 0) ui.shipped.selectedIndex = quick;
  showShippedParameters();
}

function showShippedParameters() {
  const q = page.sequences.find((s) => s.name === ui.shipped.value);
  if (q) showParameters(ui.parameters, q.text);
}

function readFile(file) {
  return new Promise((resolve, reject) => {
    const reader = new FileReader();
    reader.onload = () => resolve(reader.result);
    reader.onerror = () => reject(reader.error);
    reader.readAsText(file);
  });
}

async function startRun(event) {
  event.preventDefault();
  text(ui["start-result"], "");
  ui["start-errors"].replaceChildren();
  let body, source;
  if (ui["source-upload"].checked) {
    const file = ui.upload.files[0];
    if (!file) return text(ui["start-result"], "choose a sequence file first");
    source = file.name;
    body = await readFile(file);
  } else {
    const q = page.sequences.find((s) => s.name === ui.shipped.value);
    if (!q) return text(ui["start-result"], "no shipped sequence selected");
    source = q.name;
    body = q.text;
  }
  body = sequenceWithParameters(ui.parameters, body);
  if (ui.queue.checked) {
    // The queue flag travels in the request body, beside the sequence's keys.
    try {
      const doc = JSON.parse(body);
      if (doc && typeof doc === "object" && !Array.isArray(doc)) { doc.queue = true; body = JSON.stringify(doc); }
    } catch (e) { /* not JSON: the daemon says where */ }
  }
  const r = await api("POST", "/api/v1/runs", body);
  if (r.status === 201 || r.status === 202) {
    showFieldErrors(ui.parameters, []);
    text(ui["start-result"], r.data.queued
      ? "queued " + r.data.id + " (" + source + ", number " + (r.data.queue_position + 1) + " in the queue)"
      : "started " + r.data.id + " (" + source + ", " + plural(r.data.total_positions, "position") + ")");
    if (!r.data.queued) await showRun(r.data.id);
    await refreshRuns();
    return;
  }
  text(ui["start-result"], source + " was refused: " + errorText(r));
  showFieldErrors(ui.parameters, r.data && r.data.errors);
  for (const e of (r.data && r.data.errors) || [])
    ui["start-errors"].append(element("li", { class: "validation-error",
      text: (e.source ? e.source + ": " : "") + (e.pointer || "/") + ": " + e.reason }));
}

document.addEventListener("DOMContentLoaded", () => { start().catch((e) => console.error(e)); });
