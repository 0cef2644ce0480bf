// The dashboard's lab records: the devices under test (GET /api/v1/duts), a DUT's history as
// trend charts (GET /api/v1/duts/{serial}/history: each headline value per axis over time, with
// its expanded uncertainty U as bars; the drift per year and the latest E_n under each chart),
// and the lab's reference equipment with its due dates, past due marked (GET /api/v1/assets).
// Uses dashboard.js's api(), element(), text() and number(), and charts.js's error bars.
"use strict";

const records = {
  shownSerial: null,  // the DUT whose history is drawn
  charts: [],         // its trend charts, destroyed when another DUT is shown
  dutsShown: null,    // the DUT list as last drawn (JSON), so that it is rebuilt only on change
  assetsShown: null,
};
window.calbenchRecords = records;  // for the browser test

function isoDate(ms) { return new Date(ms).toISOString().slice(0, 10); }

// "value \u00b1 U (k = 2.00)", or the value alone where the calibration states no U.
function valueWithU(v) {
  if (!v || typeof v.value !== "number") return "\u2014";
  if (typeof v.U === "number") {
    const k = typeof v.k === "number" ? " (k = " + v.k.toFixed(2) + ")" : "";
    return number(v.value, 7) + " \u00b1 " + number(v.U, 2) + k;
  }
  return number(v.value, 7);
}

async function refreshRecords() {
  await Promise.all([refreshDuts(), refreshAssets()]);
}

async function refreshDuts() {
  const r = await api("GET", "/api/v1/duts");
  const note = document.getElementById("duts-note");
  if (r.status !== 200) { text(note, "the lab's records: " + errorText(r)); return; }
  const duts = r.data.duts || [];
  text(note, duts.length ? "" : "no DUT is registered (calbench dut add SERIAL)");
  const shown = JSON.stringify(duts);
  if (shown !== records.dutsShown) { records.dutsShown = shown; showDuts(duts); }
  // A run recorded since: the history's JSON differs, and only then is it drawn again.
  if (records.shownSerial) await showDutHistory(records.shownSerial);
}

function showDuts(duts) {
  const body = document.getElementById("duts-table").tBodies[0];
  body.replaceChildren();
  for (const d of duts) {
    const open = element("button", { type: "button", class: "link", text: d.serial,
      "data-serial": d.serial });
    open.addEventListener("click", () => showDutHistory(d.serial).catch((e) => console.error(e)));
    body.append(element("tr", { "data-serial": d.serial }, [
      element("td", {}, [open]), element("td", { text: d.manufacturer }),
      element("td", { text: d.model }), element("td", { text: d.owner }),
      element("td", { text: d.customer }),
      element("td", { text: (d.registered || "").slice(0, 10) })]));
  }
  labelCells(document.getElementById("duts-table"));
  for (const row of document.querySelectorAll("#duts-table tbody tr"))
    row.classList.toggle("selected", row.dataset.serial === records.shownSerial);
}

// The trend chart of one value of one axis: a point per calibration at its date, bars of
// \u00b1 U (charts.js's errorBars, which draws each point's `u`).
function trendChart(canvas, title, unit, points) {
  // The value axis spans every bar, not only the points: a U larger than the changes shows so.
  const low = Math.min(...points.map((p) => p.y - (p.u || 0)));
  const high = Math.max(...points.map((p) => p.y + (p.u || 0)));
  const pad = points.length ? (high - low) * 0.05 || Math.abs(high) * 1e-6 || 1 : 0;
  return new Chart(canvas, {
    type: "scatter",
    data: { datasets: [{ label: title, data: points, showLine: true, borderColor: "#1f5fa8",
      backgroundColor: "#1f5fa8", pointRadius: 3, errorBars: true }] },
    options: {
      animation: false, responsive: true, maintainAspectRatio: false,
      plugins: {
        legend: { display: false },
        title: { display: true, text: title },
        tooltip: { callbacks: { label: (c) => isoDate(c.raw.x) + " " + c.raw.run + ": " +
          valueWithU(c.raw.calibrated) + " " + unit } },
      },
      scales: {
        x: { type: "linear", ticks: { callback: (v) => isoDate(v), maxTicksLimit: 6 },
             title: { display: true, text: "date of calibration (UTC)" } },
        y: { min: points.length ? low - pad : undefined, max: points.length ? high + pad : undefined,
             title: { display: true, text: unit + ", bars: \u00b1 U (95 %)" } },
      },
    },
  });
}

function driftText(d, unit) {
  if (!d) return "";
  if (typeof d.drift_per_year !== "number")
    return "drift: not determined (" + (d.not_determined || "") + ")";
  return "drift " + number(d.drift_per_year, 3) + " \u00b1 " + number(d.u_per_year, 2) + " " +
    unit + "/year (u, k = 1, " + d.points + " calibrations)";
}

function agreementText(a) {
  if (!a) return "";
  if (typeof a.en !== "number") return "E_n: not determined (" + (a.not_determined || "") + ")";
  return "latest against previous: E_n = " + a.en.toFixed(2) +
    (a.agrees ? " (agrees, |E_n| \u2264 1)" : " (DOES NOT AGREE, |E_n| > 1)");
}

async function showDutHistory(serial) {
  const r = await api("GET", "/api/v1/duts/" + encodeURIComponent(serial) + "/history");
  const panel = document.getElementById("dut-history");
  const summary = document.getElementById("dut-summary");
  if (r.status !== 200) { panel.hidden = false; text(summary, errorText(r)); return; }
  const h = r.data;
  const shown = JSON.stringify(h);
  if (serial === records.shownSerial && shown === records.historyShown) return;
  records.shownSerial = serial;
  records.historyShown = shown;
  for (const row of document.querySelectorAll("#duts-table tbody tr"))
    row.classList.toggle("selected", row.dataset.serial === serial);
  panel.hidden = false;
  const dut = h.dut || {};
  const n = (h.calibrations || []).length;
  text(summary, "DUT " + dut.serial + [dut.manufacturer, dut.model].filter(Boolean).map((s) => " " + s).join("") +
    ": " + n + (n === 1 ? " calibration" : " calibrations") +
    ((h.other_runs || []).length ? ", " + h.other_runs.length + " runs that did not complete" : ""));
  for (const c of records.charts) c.destroy();
  records.charts = [];
  const box = document.getElementById("dut-charts");
  box.replaceChildren();
  const agreement = h.agreement && h.agreement.axes ? h.agreement.axes : {};
  for (const q of h.quantities || []) {
    for (const axis of h.axes || []) {
      const points = [];
      for (const c of h.calibrations || []) {
        const v = c.values && c.values[axis] && c.values[axis][q.quantity];
        const t = Date.parse(c.ended || c.started);
        if (!v || typeof v.value !== "number" || !Number.isFinite(t)) continue;
        points.push({ x: t, y: v.value, u: typeof v.U === "number" ? v.U : undefined,
          run: c.run, calibrated: v });
      }
      const id = "trend-" + axis + "-" + q.quantity;
      const canvas = element("canvas", { id });
      const caption = element("figcaption", {}, [
        element("span", { class: "drift", text: driftText(h.drift && h.drift[axis] && h.drift[axis][q.quantity], q.unit) }),
        element("br"),
        element("span", { class: "agreement", text: agreementText(agreement[axis] && agreement[axis][q.quantity]) })]);
      const figure = element("figure", { id: "figure-" + id, "data-axis": axis, "data-quantity": q.quantity },
        [element("div", { class: "chart-box" }, [canvas]), caption]);
      const en = agreement[axis] && agreement[axis][q.quantity];
      if (en && en.agrees === false) figure.classList.add("disagrees");
      box.append(figure);
      const chart = trendChart(canvas, "Axis " + axis + ": " + q.label + " (" + q.model + ")", q.unit, points);
      chart.$points = points;
      records.charts.push(chart);
    }
  }
}

async function refreshAssets() {
  const r = await api("GET", "/api/v1/assets");
  const note = document.getElementById("assets-note");
  if (r.status !== 200) { text(note, "the lab's equipment: " + errorText(r)); return; }
  const assets = r.data.assets || [];
  text(note, assets.length ? "" : "no reference equipment is registered (calbench asset add NUMBER)");
  const shown = JSON.stringify(assets);
  if (shown === records.assetsShown) return;
  records.assetsShown = shown;
  const body = document.getElementById("assets-table").tBodies[0];
  body.replaceChildren();
  // Past due first, then by due date: what needs the lab's attention on top.
  const sorted = assets.slice().sort((a, b) => (b.past_due === true) - (a.past_due === true) ||
    String(a.due_date).localeCompare(String(b.due_date)));
  for (const a of sorted) {
    let status = "";
    if (typeof a.days_to_due === "number")
      status = a.past_due ? "PAST DUE by " + (-a.days_to_due) + " days"
        : a.days_to_due === 0 ? "due today" : "due in " + a.days_to_due + " days";
    const row = element("tr", { "data-asset": a.asset_number }, [
      element("td", { text: a.asset_number }), element("td", { text: a.kind }),
      element("td", { text: [a.manufacturer, a.model].filter(Boolean).join(" ") }),
      element("td", { text: a.serial }), element("td", { text: a.certificate_number }),
      element("td", { text: a.issued_date }), element("td", { class: "due", text: a.due_date }),
      element("td", { class: a.past_due ? "bad status" : "status", text: status })]);
    if (a.past_due) row.classList.add("past-due");
    body.append(row);
  }
  labelCells(document.getElementById("assets-table"));
}

document.addEventListener("DOMContentLoaded", () => {
  const refresh = document.getElementById("records-refresh");
  if (refresh) refresh.addEventListener("click", () => refreshRecords().catch((e) => console.error(e)));
});
