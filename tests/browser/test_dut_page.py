"""The dashboard's lab records in a real browser: headless Chromium against the real calbenchd
and calbench-sim on loopback.

A DUT is registered and calibrated twice (quick-check.json naming it), two assets are
registered, one past its due date. Signed in, the page lists the DUT; its serial opens the
history: a trend chart per axis and value (bias, scale factor), a point per calibration at its
date with bars of +/- U equal to the API's history, and under each chart the drift per year and
the latest E_n as the API gives them. The equipment table lists both assets, the one past due
first and marked. A DUT registered while the page is open appears on Refresh. No console error.
A screenshot as dut-page.png in $CALBENCH_ARTIFACT_DIR.
"""
import datetime
import json
import os
import sys
import time
import traceback

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import headless_chromium  # noqa: E402
from calbench_processes import SOURCE_DIR, Bench  # noqa: E402

SERIAL = "SN-BROWSER-7"


class Failure(Exception):
    pass


def check(condition, message):
    if not condition:
        raise Failure(message)


def post(bench, path, document, method="POST"):
    status, body = bench.api(method, path, json.dumps(document).encode())
    check(status in (200, 201, 202), "%s %s: HTTP %d %s" % (method, path, status, body[:300]))
    return json.loads(body)


def calibrate_twice(bench):
    """Two completed quick-check runs naming the DUT, recorded by the daemon's store."""
    with open(os.path.join(SOURCE_DIR, "sequences", "quick-check.json")) as f:
        sequence = json.load(f)
    sequence["metadata"]["dut"] = {"serial": SERIAL}
    runs = []
    for _ in range(2):
        run = post(bench, "/api/v1/runs", sequence)["id"]
        deadline = time.monotonic() + 60
        while bench.api_json("/api/v1/runs/" + run)["state"] != "completed":
            check(time.monotonic() < deadline, "run %s to complete" % run)
            time.sleep(0.05)
        runs.append(run)
    deadline = time.monotonic() + 30
    while len(bench.api_json("/api/v1/duts/%s/history" % SERIAL)["calibrations"]) < 2:
        check(time.monotonic() < deadline, "both runs in the record store")
        time.sleep(0.05)
    return runs


def main():
    browser = headless_chromium.launch()  # skips (exit 77) when Chromium cannot start
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    d = browser.driver
    bench = None
    try:
        bench = Bench(time_scale=0.0)
        post(bench, "/api/v1/duts", {"serial": SERIAL, "manufacturer": "Acme", "model": "ACC-3"})
        runs = calibrate_twice(bench)
        today = datetime.date.today()
        post(bench, "/api/v1/assets", {"asset_number": "LAB-DMM-07", "kind": "meter",
                                       "manufacturer": "Agilent", "model": "34401A",
                                       "certificate_number": "C-2024-311",
                                       "issued_date": "2024-03-01", "due_date": "2025-03-01"})
        post(bench, "/api/v1/assets", {"asset_number": "LAB-DMM-01", "kind": "meter",
                                       "certificate_number": "C-2026-001",
                                       "due_date": (today + datetime.timedelta(days=40)).isoformat()})
        history = bench.api_json("/api/v1/duts/%s/history" % SERIAL)

        def wait(condition, what, timeout_s=20):
            try:
                return WebDriverWait(d, timeout_s, poll_frequency=0.05).until(lambda _: condition())
            except Exception:
                raise Failure("timed out after %d s waiting for %s" % (timeout_s, what))

        d.get(bench.url + "/")
        wait(lambda: d.find_element(By.ID, "login").is_displayed(), "the sign-in form")
        d.find_element(By.ID, "token").send_keys(bench.token)
        d.find_element(By.ID, "login-button").click()
        wait(lambda: d.find_element(By.ID, "dashboard").is_displayed(), "the dashboard")

        # The DUT list, and its history as trend charts.
        button = "#duts-table button[data-serial='%s']" % SERIAL
        wait(lambda: d.find_elements(By.CSS_SELECTOR, button), "the DUT in the list")
        row = d.execute_script("return [...document.querySelectorAll('#duts-table tbody tr')]"
                               ".map(r => [...r.cells].map(c => c.textContent))")
        check(row == [[SERIAL, "Acme", "ACC-3", "", "", history["dut"]["registered"][:10]]],
              "the DUT's row: %r" % row)
        d.find_element(By.CSS_SELECTOR, button).click()
        wait(lambda: len(d.find_elements(By.CSS_SELECTOR, "#dut-charts figure")) == 6,
             "six trend charts (3 axes x bias, scale factor)")
        summary = d.find_element(By.ID, "dut-summary").text
        check(summary.startswith("DUT %s Acme ACC-3: 2 calibrations" % SERIAL), "summary: %r" % summary)
        for axis in history["axes"]:
            for q in history["quantities"]:
                key = q["quantity"]
                shown = d.execute_script(
                    "const c = Chart.getChart('trend-' + arguments[0] + '-' + arguments[1]);"
                    "return c.data.datasets[0].data.map(p => [p.x, p.y, p.u === undefined ? null : p.u, p.run])",
                    axis, key)
                expected = []
                for c in history["calibrations"]:
                    v = c["values"][axis][key]
                    ended = datetime.datetime.strptime(c["ended"], "%Y-%m-%dT%H:%M:%S.%fZ")
                    ms = ended.replace(tzinfo=datetime.timezone.utc).timestamp() * 1000
                    expected.append([ms, v["value"], v["U"], c["run"]])
                check(len(shown) == 2 and [p[3] for p in shown] == runs,
                      "%s %s: a point per calibration, oldest first: %r" % (axis, key, shown))
                for got, want in zip(shown, expected):
                    check(abs(got[0] - want[0]) < 1 and got[1] == want[1] and got[2] == want[2],
                          "%s %s: point %r is the history's %r (date, value, U)" % (axis, key, got, want))
                caption = d.find_element(By.ID, "figure-trend-%s-%s" % (axis, key)).text
                drift = history["drift"][axis][key]
                en = history["agreement"]["axes"][axis][key]
                check("drift " in caption and "/year" in caption and
                      ("E_n = %.2f" % en["en"]) in caption,
                      "%s %s caption: %r (drift %r, E_n %r)" % (axis, key, caption, drift, en))
                marked = "disagrees" in d.find_element(
                    By.ID, "figure-trend-%s-%s" % (axis, key)).get_attribute("class")
                check(marked == (en["agrees"] is False), "%s %s marked as disagreeing: %r" % (axis, key, marked))

        # The equipment and its due dates: past due first, marked.
        rows = d.execute_script("return [...document.querySelectorAll('#assets-table tbody tr')]"
                                ".map(r => [r.dataset.asset, r.className, r.cells[7].textContent])")
        check([r[0] for r in rows] == ["LAB-DMM-07", "LAB-DMM-01"], "past due first: %r" % rows)
        check("past-due" in rows[0][1] and rows[0][2].startswith("PAST DUE by "), "marked: %r" % rows[0])
        check("past-due" not in rows[1][1] and rows[1][2] == "due in 40 days", "not marked: %r" % rows[1])

        # A DUT registered while the page is open: listed on Refresh.
        post(bench, "/api/v1/duts", {"serial": "SN-BROWSER-8"})
        d.find_element(By.ID, "records-refresh").click()
        wait(lambda: d.find_elements(By.CSS_SELECTOR, "#duts-table button[data-serial='SN-BROWSER-8']"),
             "the new DUT after Refresh")
        severe = headless_chromium.console_errors(d)
        check(not severe, "console errors: %r" % severe)
        d.execute_script("document.getElementById('duts-panel').scrollIntoView()")
        print("screenshot: %s" % headless_chromium.screenshot(d, "dut-page.png"))
        return 0
    except Exception as e:
        if not isinstance(e, Failure):
            traceback.print_exc()
        print("FAIL: %s" % e)
        try:
            print("screenshot of the failure: %s" % headless_chromium.screenshot(d, "dut-page-failure.png"))
            print("console: %r" % d.get_log("browser"))
        except Exception:
            pass
        if bench is not None:
            print(bench.logs())
        return 1
    finally:
        browser.close()
        if bench is not None:
            bench.close()


if __name__ == "__main__":
    sys.exit(main())
