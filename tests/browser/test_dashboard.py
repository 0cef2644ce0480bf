"""The dashboard in a real browser: headless Chromium against the real calbenchd
and calbench-sim on loopback.

One browser and one bench for every step (Chromium takes seconds to start on a loaded machine):
a wrong token is refused; the right one signs in (an HttpOnly cookie, nothing in the URL); the
bench table lists every instrument; quick-check.json is started from the form, its points
appear per axis as they are measured and are the run's readings.csv, the fit is drawn when a
sweep ends, pause holds the run (a reload then keeps the session and redraws the points from
the readings' JSON endpoint, readings.csv's rows; a run queued behind it is listed in the queue panel and removed from it) and
resume finishes it, the calibration table shows calibration.json; a bad sequence's errors are listed with their JSON pointers; an uploaded
sequence's operator prompt is acknowledged and the run aborted; the report opens from the runs
table; sign-out ends the session. Screenshots go to $CALBENCH_ARTIFACT_DIR.

Also (issues 21 and 25): no console error from the signed-out probe nor from a run before its
first calibration; the ETA hidden while paused and free of paused time; a progress bar of one
width; the calibration table's U with its k as calibration.json's budget rounds it; residuals
per model equal to calibration.json's, with the positions' s/sqrt(n) as error bars; tooltips and
zoom; the bench panel live from the run's events; an injected simulator fault in the event pane
within 1 s of the daemon logging it, filterable and kept across a reload; a bad NPLC typed into
the parameter form refused at its field; notifications for a prompt and a run's end; the queue
reordered with its buttons and started in that order; 390 px without horizontal overflow, the
tables collapsed into labelled blocks, identities whole.

Time scale 0.1 for the simulator: a position takes about 0.1 s, long enough to pause between
positions, short enough for the whole test to stay well under a minute.
"""
import csv
import io
import json
import math
import os
import sys
import tempfile
import time
import traceback

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import headless_chromium  # noqa: E402
from calbench_processes import Bench  # noqa: E402

TIME_SCALE = 0.1

PROMPT_SEQUENCE = {
    "schema": "calbench.sequence/1",
    "name": "browser-prompt",
    "meter": {"range_v": 10, "nplc": 1, "samples_per_position": 1},
    "steps": [
        {"type": "home"},
        {"type": "prompt", "message": "Mount the sensor with X up, then acknowledge"},
        {"type": "move", "stage": "index", "position_deg": 90},
        {"type": "sweep", "stage": "sweep", "axis": "X", "start_deg": 0, "step_deg": 5, "count": 72},
        {"type": "park"},
    ],
}

BAD_SEQUENCE = {
    "schema": "calbench.sequence/1",
    "name": "browser-bad",
    "steps": [{"type": "sweep", "stage": "sweep", "axis": "X", "start_deg": 0, "step_deg": 0, "count": 6}],
}


def tiny_sequence(name):
    """Two positions of Z: a run of a second or two at the test's time scale."""
    return {"schema": "calbench.sequence/1", "name": name,
            "meter": {"range_v": 10, "nplc": 1, "samples_per_position": 1},
            "steps": [{"type": "home"}, {"type": "move", "stage": "index", "position_deg": 0},
                      {"type": "sweep", "stage": "sweep", "axis": "Z", "start_deg": 0,
                       "step_deg": 180, "count": 2}, {"type": "park"}]}


class Failure(Exception):
    pass


def check(condition, message):
    if not condition:
        raise Failure(message)


def narrow_screen(d, wait, width_px=390):
    """At a phone's width: nothing wider than the screen, the tables collapsed into labelled
    blocks, an instrument's identity broken only between its fields. A screenshot as
    dashboard-390.png; the desktop size is restored after."""
    d.execute_cdp_cmd("Emulation.setDeviceMetricsOverride",
                      {"width": width_px, "height": 900, "deviceScaleFactor": 1, "mobile": False})
    try:
        wait(lambda: d.execute_script("return window.innerWidth") == width_px, "the narrow window")
        # Charts resize on the next animation frame: wait for the layout to settle on the width.
        wait(lambda: d.execute_script(
            "return document.documentElement.scrollWidth <= window.innerWidth"),
            "no horizontal overflow at %d px" % width_px, 10)
        def past_the_edge():
            return d.execute_script(
                "return [...document.querySelectorAll('body *')].filter(e => e.offsetParent !== null"
                " && e.getBoundingClientRect().right > window.innerWidth + 0.5).map(e => e.tagName +"
                " '#' + e.id + '.' + e.className).slice(0, 10)")

        try:  # the charts follow their boxes on the next frames
            wait(lambda: not past_the_edge(), "nothing past the right edge", 10)
        except Failure:
            check(False, "elements past the right edge at %d px: %r" % (width_px, past_the_edge()))
        shown = d.execute_script(
            "return ['bench-table', 'calibration-table', 'runs-table'].map(id => {"
            " const c = document.querySelector('#' + id + ' tbody td');"
            " return c ? [id, getComputedStyle(c).display, getComputedStyle(c, '::before').content]"
            " : [id, null, null]; })")
        for table, display, label in shown:
            check(display == "block" and label not in (None, "none", ""),
                  "%s collapses into labelled blocks at %d px: %r %r" % (table, width_px, display, label))
        broken = d.execute_script(
            "return [...document.querySelectorAll('#bench-table .identity .nowrap')]"
            ".filter(s => s.getClientRects().length > 1).map(s => s.textContent)")
        check(not broken, "identity fields broken across lines: %r" % broken)
        headless_chromium.screenshot(d, "dashboard-390.png")
    finally:
        d.execute_cdp_cmd("Emulation.clearDeviceMetricsOverride", {})


def arm_fault(bench):
    """Garbage for dmm-x's next answer: the engine retries it after a reconnect."""
    state = bench.control({"op": "state"})
    served = state["meters"]["dmm-x"]["requests"]
    added = bench.control({"op": "add_fault", "fault": {
        "target": "dmm-x", "kind": "garbage", "when": {"after_requests": served}, "count": 1}})
    check(added.get("ok"), "the simulator armed the fault: %r" % added)


def event_pane(d, bench, wait, el, run_id):
    """The fault arm_fault() injected is in the event pane, with instrument, command and error,
    within 1 s of the daemon logging it; the kind and text filters hide and show it; a reload
    keeps it."""
    from datetime import datetime, timezone
    selector = "#events-list li[data-kind='retry'][data-instrument='dmm-x']"

    def entries():
        return d.execute_script(
            "return window.calbenchDashboard.page.eventPane.entries.filter(e => e.kind === 'retry'"
            " && e.instrument === 'dmm-x')")

    wait(lambda: d.find_elements("css selector", selector), "the fault in the event pane")
    # Held while the pane is looked at, so that the sweep is still running when the caller
    # aborts it.
    el("pause").click()
    entry = entries()[0]
    check(entry["run"] == run_id and entry["command"] and "dmm-x" in entry["text"]
          and "attempt 1" in entry["text"] and "retrying" in entry["text"], "the entry: %r" % entry)
    logged = [line for line in bench.daemon_log_lines() if " fault: dmm-x" in line]
    check(logged, "the daemon logged the fault")
    at = datetime.strptime(logged[0].split(" ", 1)[0], "%Y-%m-%dT%H:%M:%S.%fZ")
    logged_ms = at.replace(tzinfo=timezone.utc).timestamp() * 1000
    delay_ms = entry["at_ms"] - logged_ms
    print("fault logged by the daemon -> shown in the pane: %.0f ms" % delay_ms, flush=True)
    check(-50 <= delay_ms <= 1000, "the fault reached the pane %.0f ms after the daemon logged it" % delay_ms)
    wait(lambda: el("run-state").text == "paused", "the paused state", 30)
    # The filters: the kind's box hides it, the text filter keeps only matching entries.
    d.find_element("css selector", "#event-filters input[value='retry']").click()
    check(not d.find_elements("css selector", selector), "unticking retry hides the entry")
    d.find_element("css selector", "#event-filters input[value='retry']").click()
    search = el("event-search")
    search.send_keys("no-such-instrument")
    check(not d.find_elements("css selector", "#events-list li"), "a text that matches nothing hides all")
    search.clear()
    search.send_keys("dmm-x")
    check(d.find_elements("css selector", selector), "a text filter that matches shows it")
    search.clear()
    d.execute_script("arguments[0].dispatchEvent(new Event('input'))", search)
    # Kept across a reload (the browser's localStorage).
    d.refresh()
    wait(lambda: el("dashboard").is_displayed(), "the dashboard after a reload")
    wait(lambda: d.find_elements("css selector", selector), "the fault in the pane after a reload")
    check(entries()[0]["at_ms"] == entry["at_ms"], "the same entry after a reload")
    states = d.execute_script("return [...document.querySelectorAll('#events-list li[data-kind=state],"
                              " #events-list li[data-kind=prompt]')].map(l => l.textContent)")
    check(any("waiting for the operator" in t for t in states), "the prompt is listed: %r" % states)


def main():
    launched = time.monotonic()
    browser = headless_chromium.launch()  # skips (exit 77) when Chromium cannot start
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select, WebDriverWait

    started = time.monotonic()
    print("chromium started in %.1f s" % (time.monotonic() - launched), flush=True)
    bench = None
    d = browser.driver
    try:
        bench = Bench(time_scale=TIME_SCALE, timed_log=True)
        files = tempfile.TemporaryDirectory(prefix="calbench-browser-files-")

        def phase(name):
            print("%6.1f s  %s" % (time.monotonic() - started, name), flush=True)

        def wait(condition, what, timeout_s=20):
            try:
                return WebDriverWait(d, timeout_s, poll_frequency=0.05).until(lambda _: condition())
            except Exception:
                raise Failure("timed out after %d s waiting for %s" % (timeout_s, what))

        def el(id_):
            return d.find_element(By.ID, id_)

        def texts(selector):
            """The text of every match, read in one script (tables are redrawn as data come)."""
            return d.execute_script("return [...document.querySelectorAll(arguments[0])]"
                                    ".map(e => e.innerText)", selector)

        def click(by, selector):
            """True once the element was clicked; False when it was redrawn under the click."""
            from selenium.common.exceptions import StaleElementReferenceException
            try:
                d.find_element(by, selector).click()
                return True
            except StaleElementReferenceException:
                return False

        def text_of(id_):
            return el(id_).text

        def points(axis):
            return d.execute_script("return Chart.getChart('chart-%s').data.datasets[0].data"
                                    ".map(p => [p.x, p.y])" % axis)

        def residuals(axis, model):
            return d.execute_script(
                "const c = Chart.getChart('residuals-%s');"
                "return c.data.datasets.find(s => s.model === arguments[0]).data"
                ".map(p => [p.x, p.y, p.u === undefined ? null : p.u])" % axis, model)

        def fit_length(axis):
            return d.execute_script("return Chart.getChart('chart-%s').data.datasets[1].data.length" % axis)

        def page_fetch_status(path):
            # The page's own fetch: what the browser's cookie jar holds decides.
            return d.execute_async_script(
                "const done = arguments[arguments.length - 1];"
                "fetch(arguments[0], {credentials: 'same-origin', cache: 'no-store'})"
                ".then(r => done(r.status), e => done(String(e)))", path)

        def sign_in(token):
            field = el("token")
            field.clear()
            field.send_keys(token)
            el("login-button").click()

        def upload(name, document):
            path = os.path.join(files.name, name)
            with open(path, "w") as f:
                json.dump(document, f)
            el("upload").send_keys(path)
            el("start").click()

        def no_console_errors(what):
            """Every SEVERE console message since the last call (get_log drains the log),
            the network's "Failed to load resource" of a 4xx answer included."""
            severe = headless_chromium.console_errors(d)
            check(not severe, "console errors %s: %r" % (what, severe))

        def drain_console():
            """A step whose refusal is the point (a wrong token, a bad sequence) logs the
            network's error for it: what it logged is not held against the next steps."""
            headless_chromium.console_errors(d)

        phase("bench up")
        # --- sign in: a wrong token first ---------------------------------------------------
        d.get(bench.url + "/")
        wait(lambda: el("login").is_displayed(), "the sign-in form")
        check(not el("dashboard").is_displayed(), "the dashboard is hidden before signing in")
        # The signed-out probe (GET /api/v1/session) is an answer, not an error.
        no_console_errors("from the signed-out page")
        sign_in("not-the-token")
        wait(lambda: "refused" in text_of("login-error"), "the wrong token's refusal")
        check("401" in text_of("login-error"), "the refusal says 401: %r" % text_of("login-error"))
        check(not el("dashboard").is_displayed(), "a wrong token does not open the dashboard")
        check(page_fetch_status("/api/v1/runs") == 401, "no session after a wrong token")
        drain_console()  # the refusals (the sign-in's and this fetch's 401) are the point

        sign_in(bench.token)
        wait(lambda: el("dashboard").is_displayed(), "the dashboard after signing in")
        check(bench.token not in d.current_url, "no token in the URL")
        check(d.execute_script("return document.cookie") == "", "the session cookie is HttpOnly")
        check(el("token").get_attribute("value") == "", "the token is not kept in the form")
        cookies = {c["name"]: c for c in d.get_cookies()}
        check("calbench_session" in cookies, "a session cookie: %r" % cookies)
        c = cookies["calbench_session"]
        check(c.get("httpOnly") and c.get("sameSite") == "Strict", "HttpOnly, SameSite=Strict: %r" % c)
        check(c["value"] != bench.token, "the cookie is not the token")

        phase("signed in")
        # --- the bench ------------------------------------------------------------------------
        instruments = {i["name"] for i in bench.api_json("/api/v1/bench")["instruments"]}
        wait(lambda: len(texts("#bench-table tbody tr")) == len(instruments), "a bench row per instrument")
        rows = d.execute_script("return [...document.querySelectorAll('#bench-table tbody tr')]"
                                ".map(r => r.dataset.instrument)")
        check(set(rows) == instruments, "bench rows %r, instruments %r" % (set(rows), instruments))
        wait(lambda: "34401A" in "".join(texts("#bench-table tr[data-instrument='dmm-x']")),
             "dmm-x's identity")
        check(all("yes" in t for t in texts("#bench-table tbody tr")), "every instrument connected")

        phase("bench table checked")
        # --- quick-check.json: points, pause, resume, fit, calibration --------------------------
        Select(el("shipped")).select_by_value("quick-check.json")
        field = d.find_element(By.CSS_SELECTOR, "#parameters input[data-pointer='/metadata/operator']")
        field.send_keys("A. Operator")
        el("start").click()
        wait(lambda: text_of("start-result").startswith("started "), "the run to start")
        run_id = text_of("start-result").split()[1]
        with open(os.path.join(bench.data_dir, "runs", run_id, "run.json")) as f:
            stored = json.loads(json.load(f)["sequence_text"])
        check(stored["metadata"]["operator"] == "A. Operator" and stored["meter"]["nplc"] == 1,
              "the form's operator is in the run's sequence: %r" % stored.get("metadata"))
        check(text_of("run-id") == run_id, "the current run is the new one")
        wait(lambda: len(points("X")) >= 2, "the first X points")
        check(len(points("X")) < 6, "points appear while the sweep runs (not all at its end)")
        bar_width = el("run-progress").rect["width"]
        # An axis not measured yet shows a note, no chart. Checked while the X sweep runs: the X
        # sweep's calibration (its residuals, below) runs in the background, and on a loaded
        # machine it may come when the Z sweep has begun.
        check(not residuals("Z", "tumble") and el("residual-figure-Z").get_attribute("class") == "empty",
              "no Z residuals before the Z sweep")
        check(text_of("points-Z") == "Z: not measured yet" and "not measured yet" in
              d.find_element(By.CSS_SELECTOR, "#figure-Z .empty-note").text,
              "the Z figure says it is not measured yet: %r" % text_of("points-Z"))
        wait(lambda: len(points("X")) == 6 and fit_length("X") > 0, "the X sweep's points and fit")
        check(fit_length("Y") == 0, "no Y fit before the Y sweep ends")
        # Residuals live at the sweep's end.
        wait(lambda: len(residuals("X", "tumble")) == 6, "the X residuals at the X sweep's end")
        wait(lambda: len(points("Y")) >= 1, "the first Y point")
        el("pause").click()
        wait(lambda: text_of("run-state") == "paused", "the paused state", 30)
        check(not el("eta-row").is_displayed(), "no ETA while paused: %r" % text_of("run-eta"))
        check(el("run-progress").rect["width"] == bar_width, "the progress bar keeps its width")
        held = len(points("Y"))
        progress = text_of("run-progress-text")
        # The pause takes effect at the next position: on a loaded machine the Y sweep (step 4,
        # six positions) may have ended by then, and the run pauses in the Z sweep (step 5).
        step_axis = {"/steps/4": "Y", "/steps/5": "Z"}
        step = text_of("run-step").split(" ")[0]
        check(step in step_axis, "step shown: %r" % text_of("run-step"))
        check(text_of("run-axis") == step_axis[step], "axis shown: %r" % text_of("run-axis"))
        check(text_of("run-angle").endswith(" deg"), "angle shown: %r" % text_of("run-angle"))
        shot_run = headless_chromium.screenshot(d, "dashboard-during-run.png")
        time.sleep(1.0)  # ten positions' worth at this time scale
        check(len(points("Y")) == held and text_of("run-progress-text") == progress,
              "nothing measured while paused (%d -> %d points)" % (held, len(points("Y"))))
        check(bench.api_json("/api/v1/runs/" + run_id)["state"] == "paused", "the daemon says paused")
        # The bench panel during the run: the run's own events, not the pre-run probe.
        wait(lambda: ("live from run %s" % run_id) in text_of("bench-probed"), "the bench panel live from the run")
        last = bench.api_json("/api/v1/runs/%s/readings" % run_id)["readings"][-1]
        live = d.execute_script(
            "return Object.fromEntries([...document.querySelectorAll('#bench-table tr[data-instrument]')]"
            ".map(r => [r.dataset.instrument, [r.querySelector('.live-value').textContent,"
            " r.querySelector('.live-value').dataset.source, r.querySelector('.doing').textContent]]))")
        for stage, key in (("sweep", "sweep_deg"), ("index", "index_deg")):
            shown, source, doing = live[stage]
            check(source == "run" and abs(float(shown.split()[0]) - last[key]) < 0.05 and doing == "held",
                  "%s from the run: %r, the last reading at %r" % (stage, live[stage], last[key]))
        for meter in ("dmm-x", "dmm-y", "dmm-z"):
            shown, source, doing = live[meter]
            value = last["u_%s_v" % meter[-1]]
            check(source == "run" and abs(float(shown.split()[0]) - value) <= 1e-6 * max(1, abs(value)),
                  "%s from the run: %r, the last reading %r" % (meter, live[meter], value))
        # The ETA's estimator with given times (ms): neither the homing before the first
        # position nor a 10 s pause enters it, and it says nothing while the run is held.
        eta = d.execute_script("""
          const e = new window.calbenchDashboard.EtaEstimator(), out = {};
          e.progress(1, 30000); out.after_homing = e.remaining_s(1, 10);
          e.progress(2, 31000); e.progress(3, 32000); out.running = e.remaining_s(3, 10);
          e.hold(true); out.held = e.remaining_s(3, 10);
          e.progress(4, 33000); e.hold(false);
          e.progress(5, 43000); e.progress(6, 44000); out.resumed = e.remaining_s(6, 10);
          out.intervals = e.intervals_ms; return out;""")
        check(eta["after_homing"] is None, "no estimate from the homing alone: %r" % eta)
        check(eta["running"] == 7 and eta["held"] is None and eta["resumed"] == 4,
              "1 s a position, 7 then 4 left, nothing while held: %r" % eta)
        check(max(eta["intervals"]) == 1000, "the pause is not an interval: %r" % eta)
        # A reload mid-run: the cookie still holds (no token asked), the points so far come back
        # from the readings as JSON (GET .../readings, not readings.csv parsed by the page), the
        # state from the run's status.
        x_before = sorted(points("X"))
        d.refresh()
        wait(lambda: el("dashboard").is_displayed(), "the dashboard after a reload")
        check(not el("login").is_displayed(), "no sign-in after a reload")
        wait(lambda: len(points("X")) == 6 and len(points("Y")) == held and fit_length("X") > 0,
             "the points and the X fit after a reload")
        check(all(abs(a[0] - b[0]) < 1e-9 and abs(a[1] - b[1]) < 1e-6
                  for a, b in zip(sorted(points("X")), x_before)),
              "the reloaded points are those drawn live")
        fetched = d.execute_script("return performance.getEntriesByType('resource')"
                                   ".map(e => new URL(e.name).pathname)")
        readings_path = "/api/v1/runs/%s/readings" % run_id
        check(readings_path in fetched, "the page asked for %s: %r" % (readings_path, fetched))
        check(not any(p.endswith(".csv") for p in fetched), "the page fetched no CSV: %r" % fetched)
        wait(lambda: text_of("run-state") == "paused", "the paused state after a reload")

        # The queue: a run queued behind the paused one is listed, then removed from the page.
        el("queue").click()
        upload("queued.json", PROMPT_SEQUENCE)
        wait(lambda: text_of("start-result").startswith("queued "), "the run to be queued")
        queued_id = text_of("start-result").split()[1]
        check("number 1 in the queue" in text_of("start-result"), text_of("start-result"))
        wait(lambda: el("queue-panel").is_displayed()
             and queued_id in " ".join(texts("#queue-list li")), "the queue panel with the queued run")
        check([q["id"] for q in bench.api_json("/api/v1/runs")["queue"]] == [queued_id],
              "the daemon's queue")
        check(text_of("run-id") == run_id, "a queued run does not replace the current one")
        wait(lambda: click(By.CSS_SELECTOR, "#queue-list li[data-run='%s'] button.remove" % queued_id),
             "a click on the queued run's remove button")
        wait(lambda: not el("queue-panel").is_displayed(), "the queue to empty")
        check(bench.api_json("/api/v1/runs")["queue"] == [], "the daemon's queue is empty")
        el("queue").click()
        el("resume").click()
        wait(lambda: text_of("run-state") == "completed", "the run to complete after resume", 40)
        wait(lambda: all(len(points(a)) == 6 and fit_length(a) > 0 for a in "XYZ"), "every axis' points and fit")
        wait(lambda: text_of("run-progress-text") == "18 of 18 positions", "the progress at the end")
        check(el("run-progress").rect["width"] == bar_width, "the progress bar keeps its width")
        check(not el("eta-row").is_displayed(), "no ETA once the run has ended")
        wait(lambda: any(n["title"] == "calbench: run %s completed" % run_id for n in d.execute_script(
            "return window.calbenchDashboard.notifications.shown")), "the run's end notified")
        # Before the first sweep's calibration the page asked for it and for the readings: no
        # 404 logged for either.
        no_console_errors("during a run")

        # The points are the run's readings.csv (and its rows as JSON), the table its
        # calibration.json.
        status, body = bench.api("GET", "/api/v1/runs/%s/readings.csv" % run_id)
        check(status == 200, "readings.csv: %d" % status)
        rows = list(csv.DictReader(io.StringIO(body.decode())))
        as_json = bench.api_json("/api/v1/runs/%s/readings" % run_id)["readings"]
        check(len(as_json) == len(rows), "%d JSON rows, %d CSV rows" % (len(as_json), len(rows)))
        for r, j in zip(rows, as_json):
            check(j["axis"] == (r["axis"] or None) and int(r["position"]) == j["position"]
                  and all(math.isclose(float(r["u_" + c]), j["u_%s_v" % c], rel_tol=1e-12)
                          for c in "xyz"), "a JSON row is its CSV row: %r %r" % (j, r))
        for axis in "XYZ":
            expected = sorted((float(r["angle_deg"]) % 360, float(r["u_" + axis.lower()]))
                              for r in rows if r["axis"] == axis)
            shown = sorted((x, y) for x, y in points(axis))
            check(len(shown) == len(expected) == 6, "%s: %d points, %d readings" % (axis, len(shown), len(expected)))
            for (ex, ey), (sx, sy) in zip(expected, shown):
                check(abs(ex - sx) < 1e-6 and abs(ey - sy) < 1e-6,
                      "%s point (%g, %.9f) is the reading (%g, %.9f)" % (axis, sx, sy, ex, ey))
        calibration = bench.api_json("/api/v1/runs/%s/calibration" % run_id)
        for axis in "XYZ":
            cells = texts("#calibration-table tr[data-axis='%s'] td" % axis)
            paper = calibration["axes"][axis]["paper"]
            check(math.isclose(float(cells[1]), paper["additive_v"], rel_tol=1e-5),
                  "%s additive %s vs %r" % (axis, cells[1], paper["additive_v"]))
            check(math.isclose(float(cells[2]), paper["multiplicative_v_per_g"], rel_tol=1e-5),
                  "%s multiplicative %s vs %r" % (axis, cells[2], paper["multiplicative_v_per_g"]))
            # The tumble parameters: the expanded U with its k, as calibration.json's budget
            # rounds them (what `calbench run` and the report print), never the fit-only u.
            budget = calibration["axes"][axis]["tumble"]["uncertainty_budget"]
            for cell, key in zip(cells[3:7], ("scale_factor_v_per_g", "bias_v", "k2_g_per_g2",
                                              "misalignment_p_rad")):
                b = budget[key]
                expected = "%s \u00b1 %s (k = %.2f)" % (b["rounded"]["value"], b["rounded"]["U"], b["k"])
                check(" ".join(cell.split()) == expected, "%s %s: %r, the budget's %r" % (axis, key, cell, expected))
            # The fit through the points: the curve at a measured angle is near the reading there.
            curve = d.execute_script("return Chart.getChart('chart-%s').data.datasets[1].data"
                                     ".map(p => [p.x, p.y])" % axis)
            for x, y in points(axis):
                nearest = min(curve, key=lambda p: abs(p[0] - x))
                check(abs(nearest[0] - x) < 1e-9 and abs(nearest[1] - y) < 0.01,
                      "%s fit at %g deg: %g V, reading %g V" % (axis, x, nearest[1], y))
        # The residuals: the tumble model's are calibration.json's, the paper's the readings
        # minus U_add + c cos(angle); the error bars the position's s / sqrt(n).
        for axis in "XYZ":
            own = [r for r in as_json if r["axis"] == axis]
            bar = {round(r["angle_deg"] % 360, 6): r["u_%s_sd_v" % axis.lower()] / math.sqrt(r["samples"])
                   for r in own}
            expected = [(r["angle_deg"], r["residual_v"], bar[round(r["angle_deg"], 6)])
                        for r in calibration["axes"][axis]["tumble"]["residuals"]]
            shown = residuals(axis, "tumble")
            check(len(shown) == len(expected) == 6, "%s: %d residuals shown, %d in calibration.json"
                  % (axis, len(shown), len(expected)))
            for (ex, ey, eu), (sx, sy, su) in zip(expected, shown):
                check(ex == sx and ey == sy and su is not None and math.isclose(eu, su, rel_tol=1e-12),
                      "%s residual (%r, %r +/- %r) is calibration.json's (%r, %r +/- %r)"
                      % (axis, sx, sy, su, ex, ey, eu))
            paper = calibration["axes"][axis]["paper"]
            for (sx, sy, su), r in zip(residuals(axis, "paper"), own):
                model = paper["additive_v"] + paper["multiplicative_v_per_g"] * math.cos(math.radians(r["angle_deg"]))
                check(abs(sy - (r["u_%s_v" % axis.lower()] - model)) < 1e-12,
                      "%s paper residual at %g deg: %r" % (axis, sx, sy))
        check(residuals("X", "matrix"), "the matrix model's residuals are drawn")
        # Tooltips and zoom on every chart: the wheel narrows the angle axis, a double click
        # shows the whole turn again.
        for chart in ("chart-X", "residuals-Y"):
            lines = d.execute_script(
                "const c = Chart.getChart(arguments[0]);"
                "c.tooltip.setActiveElements([{datasetIndex: 0, index: 0}], {x: 0, y: 0}); c.update();"
                "return c.tooltip.body.map(b => b.lines).flat()", chart)
            check(lines and " deg, " in lines[0] and " V" in lines[0], "%s tooltip: %r" % (chart, lines))
            span = d.execute_script(
                "const c = Chart.getChart(arguments[0]), a = c.chartArea, r = c.canvas.getBoundingClientRect();"
                "c.canvas.dispatchEvent(new WheelEvent('wheel', {deltaY: -100, bubbles: true, cancelable: true,"
                " clientX: r.left + (a.left + a.right) / 2, clientY: r.top + (a.top + a.bottom) / 2}));"
                "return [c.scales.x.min, c.scales.x.max]", chart)
            check(span[1] - span[0] < 360 and span[0] >= 0 and span[1] <= 360, "%s zoomed in: %r" % (chart, span))
            span = d.execute_script(
                "const c = Chart.getChart(arguments[0]);"
                "c.canvas.dispatchEvent(new MouseEvent('dblclick', {bubbles: true}));"
                "return [c.scales.x.min, c.scales.x.max]", chart)
            check(span == [0, 360], "%s whole turn after a double click: %r" % (chart, span))
        shot_done = headless_chromium.screenshot(d, "dashboard-completed.png")

        narrow_screen(d, wait)
        phase("quick-check completed and checked")
        # --- a bad sequence: every error with its pointer -------------------------------------
        upload("bad.json", BAD_SEQUENCE)
        wait(lambda: texts("#start-errors li"), "the validation errors")
        drain_console()  # the 400 that carries the errors
        errors = texts("#start-errors li")
        check(any("/steps/0/step_deg" in e for e in errors), "the pointer of step_deg: %r" % errors)
        check("refused" in text_of("start-result"), "refused: %r" % text_of("start-result"))
        check(text_of("run-id") == run_id, "a refused sequence starts nothing")
        # A bad NPLC typed into the form: its error beside the field, nothing starts.
        runs_before = len(bench.api_json("/api/v1/runs")["runs"])
        el("source-shipped").click()
        Select(el("shipped")).select_by_value("quick-check.json")
        nplc = d.find_element(By.CSS_SELECTOR, "#parameters input[data-pointer='/meter/nplc']")
        nplc.clear()
        nplc.send_keys("3")
        el("start").click()
        at_field = "#parameters input[data-pointer='/meter/nplc'] + .field-error"
        wait(lambda: d.find_element(By.CSS_SELECTOR, at_field).text, "the NPLC error beside its field")
        drain_console()  # the 400 that carries it
        check(nplc.get_attribute("aria-invalid") == "true", "the field is marked invalid")
        check("refused" in text_of("start-result") and text_of("run-id") == run_id,
              "nothing starts: %r" % text_of("start-result"))
        check(len(bench.api_json("/api/v1/runs")["runs"]) == runs_before, "no run was made")
        nplc.clear()
        nplc.send_keys("1")

        phase("validation errors checked")
        # --- an operator prompt, acknowledged; then abort --------------------------------------
        upload("prompt.json", PROMPT_SEQUENCE)
        wait(lambda: text_of("start-result").startswith("started "), "the prompt run to start")
        prompt_run = text_of("start-result").split()[1]
        wait(lambda: el("prompt").is_displayed(), "the operator prompt")
        check(text_of("prompt-message") == PROMPT_SEQUENCE["steps"][1]["message"],
              "the prompt's message: %r" % text_of("prompt-message"))
        check(text_of("run-state") == "waiting-for-operator", "state %r" % text_of("run-state"))
        check(len(points("X")) == 0, "the figures restart with the new run")
        # The prompt raised a browser notification (granted in this browser's preferences).
        check(d.execute_script("return Notification.permission") == "granted", "notifications granted")
        wait(lambda: any(PROMPT_SEQUENCE["steps"][1]["message"] in n["body"] for n in d.execute_script(
            "return window.calbenchDashboard.notifications.shown")), "the prompt's notification")
        headless_chromium.screenshot(d, "dashboard-prompt.png")
        el("ack").click()
        wait(lambda: not el("prompt").is_displayed(), "the prompt to go")
        wait(lambda: len(points("X")) >= 1, "points after the acknowledgement")
        arm_fault(bench)  # while the meters measure: dmm-x's next answer is a reading's
        event_pane(d, bench, wait, el, prompt_run)
        el("abort").click()
        wait(lambda: text_of("run-state") == "aborted", "the aborted state", 30)
        final = bench.api_json("/api/v1/runs/" + prompt_run)
        check(final["state"] == "aborted", "the daemon says aborted: %r" % final)
        check(final["progress"]["done"] < 72, "aborted before the sweep's end: %r" % final["progress"])

        phase("prompt acknowledged, run aborted")
        # --- the report, from the runs table -----------------------------------------------------
        row = "#runs-table tr[data-run='%s']" % run_id
        wait(lambda: d.find_elements(By.CSS_SELECTOR, row + " a"), "the run's links")
        # Read in one script: the table may be redrawn between two WebDriver calls.
        links = d.execute_script("return [...document.querySelectorAll(arguments[0])]"
                                 ".map(a => [a.textContent, a.getAttribute('href')])", row + " a")
        base = "/api/v1/runs/" + run_id
        check(sorted(map(tuple, links)) == [("calibration.json", base + "/calibration"),
                                            ("readings.csv", base + "/readings.csv"),
                                            ("report", base + "/report")], "links %r" % links)
        main_window = d.current_window_handle
        wait(lambda: click(By.CSS_SELECTOR, row + " a[href$='/report']"), "a click on the report link")
        wait(lambda: len(d.window_handles) == 2, "the report's tab")
        d.switch_to.window([h for h in d.window_handles if h != main_window][0])
        wait(lambda: d.find_elements(By.TAG_NAME, "h1"), "the report's heading")
        heading = d.find_element(By.TAG_NAME, "h1").text
        check(heading == "Calibration report (draft): run " + run_id, "report heading %r" % heading)
        check(len(d.find_elements(By.TAG_NAME, "svg")) >= 9, "the report's figures")
        shot_report = headless_chromium.screenshot(d, "report.png", full_page=False)
        d.execute_script("document.querySelectorAll('h2').forEach(h => {"
                         " if (h.textContent.startsWith('Axis X')) h.scrollIntoView(); })")
        shot_figures = headless_chromium.screenshot(d, "report-figures.png", full_page=False)
        d.close()
        d.switch_to.window(main_window)

        # Script errors, CSP violations and the network's errors for 4xx answers alike.
        no_console_errors("after the prompt run and the report")

        phase("report checked")
        # --- the queue as a list: reordered with its buttons, started in that order ------------
        upload("prompt.json", PROMPT_SEQUENCE)  # holds the bench at its prompt
        wait(lambda: text_of("start-result").startswith("started "), "the prompt run to start")
        holder = text_of("start-result").split()[1]
        wait(lambda: el("prompt").is_displayed(), "the operator prompt")
        el("queue").click()
        queued = []
        for name in ("tiny-a", "tiny-b", "tiny-c"):
            upload(name + ".json", tiny_sequence(name))
            wait(lambda: text_of("start-result").startswith("queued ") and
                 text_of("start-result").split()[1] not in queued, "%s to be queued" % name)
            queued.append(text_of("start-result").split()[1])
        el("queue").click()

        def listed():
            return d.execute_script("return [...document.querySelectorAll('#queue-list li')]"
                                    ".map(l => [l.dataset.run, l.querySelector('.queue-name').textContent])")

        wait(lambda: [r for r, _ in listed()] == queued, "the three queued runs listed")
        check([n for _, n in listed()] == ["tiny-a", "tiny-b", "tiny-c"], "named: %r" % listed())
        check(d.find_element(By.CSS_SELECTOR, "#queue-list li:first-child button.up").get_attribute("disabled"),
              "the first cannot move up")
        wait(lambda: click(By.CSS_SELECTOR, "#queue-list li[data-run='%s'] button.down" % queued[0]),
             "a click on tiny-a's down")
        wait(lambda: [r for r, _ in listed()] == [queued[1], queued[0], queued[2]], "tiny-a moved down")
        wait(lambda: click(By.CSS_SELECTOR, "#queue-list li[data-run='%s'] button.up" % queued[2]),
             "a click on tiny-c's up")
        order = [queued[1], queued[2], queued[0]]
        wait(lambda: [r for r, _ in listed()] == order, "tiny-c moved up")
        check([q["id"] for q in bench.api_json("/api/v1/runs")["queue"]] == order, "the daemon's order")
        el("abort").click()  # the bench frees: the queue starts, in its new order
        wait(lambda: all(bench.api_json("/api/v1/runs/" + r)["state"] == "completed" for r in order),
             "the three queued runs to complete", 60)
        start_order = d.execute_script(
            "return window.calbenchDashboard.page.eventPane.entries.filter(e => e.kind === 'state'"
            " && e.text.startsWith('started')).map(e => e.run)")
        check([r for r in start_order if r in order] == order,
              "the queued runs started in the queue's order: %r, expected %r" % (start_order, order))
        check(bench.api_json("/api/v1/runs/" + holder)["state"] == "aborted", "the holder aborted")
        no_console_errors("after the queue")

        phase("queue reordered and run in that order")
        # --- sign out ------------------------------------------------------------------------------
        el("logout").click()
        wait(lambda: el("login").is_displayed(), "the sign-in form after signing out")
        check(page_fetch_status("/api/v1/runs") == 401, "the cookie no longer works after sign-out")

        print("screenshots: %s" % ", ".join((shot_run, shot_done, shot_report, shot_figures)))
        print("browser test took %.1f s" % (time.monotonic() - started))
        files.cleanup()
        return 0
    except Exception as e:
        if not isinstance(e, Failure):
            traceback.print_exc()
        print("FAIL: %s" % e)
        try:
            print("screenshot of the failure: %s" % headless_chromium.screenshot(d, "failure.png"))
            print("console: %r" % d.get_log("browser"))
        except Exception:
            pass
        if bench is not None:
            print(bench.logs())
        return 1
    finally:
        closing = time.monotonic()
        browser.close()
        print("chromium closed in %.1f s" % (time.monotonic() - closing), flush=True)
        if bench is not None:
            bench.close()


if __name__ == "__main__":
    sys.exit(main())
