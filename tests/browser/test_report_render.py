"""The report of a real run, rendered by headless Chromium (Debian's chromium): the page renders,
holds every number of calibration.json (its annex by JSON pointer, and the result tables rounded
as the report rounds them: GUM 7.2.6), and prints to PDF.

The run: calbench-sim on config/sim-multisensor.json (nine ADXL335, a reference meter per axis)
at time scale 0 and calbenchd (calbench_processes.Bench: 127.0.0.1, ephemeral ports, stopped by
pid), running sequences/multisensor-noise.json. Chromium with the shared flags of
headless_chromium.py, as --dump-dom and --print-to-pdf (no driver needed). Exit 77 (skipped, reason printed) only when Chromium
is not installed; anything else that goes wrong is a failure. Set CALBENCH_ARTIFACT_DIR to keep
the report, its DOM and the PDF.
"""
import html.parser
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from calbench_processes import SOURCE_DIR, Bench  # noqa: E402 (tests/browser, shared)
from headless_chromium import CHROMIUM, FLAGS, SKIP_RETURN_CODE  # noqa: E402


def fail(message):
    print("FAIL: " + message, flush=True)
    sys.exit(1)


def chromium(profile, *args, timeout_s=90):
    r = subprocess.run([CHROMIUM] + FLAGS + ["--user-data-dir=" + profile] + list(args),
                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, timeout=timeout_s)
    if r.returncode != 0:
        fail("chromium %s exited %d: %s" % (" ".join(args), r.returncode, r.stderr[-2000:]))
    return r.stdout.decode("utf-8", "replace")


class Cells(html.parser.HTMLParser):
    """Table rows as lists of cell texts, and the page's whole text."""

    def __init__(self):
        super().__init__()
        self.rows, self.row, self.cell, self.text, self.svgs, self.scripts = [], None, None, [], 0, 0

    def handle_starttag(self, tag, attrs):
        if tag == "tr":
            self.row = []
        elif tag in ("td", "th") and self.row is not None:
            self.cell = []
        elif tag == "svg":
            self.svgs += 1
        elif tag == "script":
            self.scripts += 1

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self.cell is not None and self.row is not None:
            self.row.append(" ".join("".join(self.cell).split()))
            self.cell = None
        elif tag == "tr" and self.row is not None:
            self.rows.append(self.row)
            self.row = None

    def handle_data(self, data):
        if self.cell is not None:
            self.cell.append(data)
        self.text.append(data)


def numbers(j, pointer=""):
    if isinstance(j, dict):
        for k, v in j.items():
            yield from numbers(v, pointer + "/" + k)
    elif isinstance(j, list):
        for i, v in enumerate(j):
            yield from numbers(v, "%s/%d" % (pointer, i))
    elif isinstance(j, (int, float)) and not isinstance(j, bool):
        yield pointer, j


def main():
    if not os.access(CHROMIUM, os.X_OK):
        print("SKIPPED: %s is not installed (Debian package chromium)" % CHROMIUM)
        return SKIP_RETURN_CODE
    with open(os.path.join(SOURCE_DIR, "config", "sim-multisensor.json")) as f:
        bench_config = json.load(f)
    work = tempfile.mkdtemp(prefix="calbench-report-render-")
    bench = None
    try:
        bench = Bench(time_scale=0.0, bench=bench_config)
        with open(os.path.join(SOURCE_DIR, "sequences", "multisensor-noise.json"), "rb") as f:
            status, body = bench.api("POST", "/api/v1/runs", f.read())
        if status != 201:
            fail("POST /api/v1/runs: %d %s" % (status, body[:500]))
        run_id = json.loads(body)["id"]
        deadline = time.monotonic() + 90
        while True:
            state = bench.api_json("/api/v1/runs/" + run_id)["state"]
            if state in ("completed", "failed", "aborted", "interrupted"):
                break
            if time.monotonic() > deadline:
                fail("the run did not end within 90 s (state %s)" % state)
            time.sleep(0.1)
        if state != "completed":
            fail("the run ended %s:\n%s" % (state, bench.logs()))
        data = bench.data_dir
        run_dir = os.path.join(data, "runs", run_id)
        cal = json.load(open(os.path.join(run_dir, "calibration.json")))
        report = os.path.join(run_dir, "report.html")

        # Rendered by Chromium: the DOM it built, and the page printed to PDF.
        profile = os.path.join(work, "profile")
        dom = chromium(profile, "--dump-dom", "file://" + report)
        pdf = os.path.join(work, "report.pdf")
        chromium(profile, "--no-pdf-header-footer", "--print-to-pdf=" + pdf, "file://" + report)
        artifacts = os.environ.get("CALBENCH_ARTIFACT_DIR")
        if artifacts:
            os.makedirs(artifacts, exist_ok=True)
            shutil.copy(report, os.path.join(artifacts, "report.html"))
            shutil.copy(pdf, os.path.join(artifacts, "report.pdf"))
            open(os.path.join(artifacts, "report.dom.html"), "w").write(dom)

        page = Cells()
        page.feed(dom)
        text = " ".join("".join(page.text).split())
        problems = []
        if page.scripts:
            problems.append("the report runs scripts")
        if page.svgs < 20:
            problems.append("only %d figures rendered" % page.svgs)
        # 1. Every number of calibration.json, by its pointer, in the annex (%.10g).
        annex = {r[0]: r[1] for r in page.rows if len(r) == 2 and r[0].startswith("/")}
        count = 0
        for pointer, value in numbers(cal):
            count += 1
            if annex.get(pointer) != "%.10g" % value:
                problems.append("annex: %s is %r, not %s" % (pointer, annex.get(pointer), "%.10g" % value))
        if count < 500:
            problems.append("calibration.json has only %d numbers" % count)
        # 2. The results as the report rounds them: value +/- U (GUM 7.2.6) for every budgeted
        # parameter, the paper's constants to 5 decimals, the lack-of-fit statistics to 3 digits.
        for axis, a in cal["axes"].items():
            for key, b in a["tumble"]["uncertainty_budget"].items():
                if isinstance(b, dict) and "rounded" in b:
                    shown = "%s ± %s" % (b["rounded"]["value"], b["rounded"]["U"])
                    if shown not in text:
                        problems.append("%s %s: %s not on the page" % (axis, key, shown))
            for key in ("additive_v", "multiplicative_v_per_g"):
                if "%.5f" % a["paper"][key] not in text:
                    problems.append("%s paper %s %.5f not on the page" % (axis, key, a["paper"][key]))
        for where in [cal["axes"][x]["tumble"] for x in cal["axes"]] + [cal[m] for m in ("matrix", "matrix_extended")]:
            lof = where["lack_of_fit"]
            shown = "reduced χ² %s, p = %s" % (c_g(lof["statistic"], 3), c_g(lof["p_value"], 3))
            if shown not in text:
                problems.append("lack of fit %s not on the page" % shown)
        # 3. The noise: the measured gain per axis beside 10 log10(9), and each channel's meter floor.
        gains = [r for r in page.rows if len(r) == 7 and r[1] in ("X", "Y", "Z") and r[4].startswith("9.54")]
        if sorted(r[1] for r in gains) != ["X", "Y", "Z"]:
            problems.append("the SNR gain table has rows %s" % [r[:2] for r in gains])
        for r in gains:
            gain = float(r[2])
            low, high = (float(x) for x in r[3].strip("[]").split(","))
            if not (low < gain < high and 8 < gain < 11):
                problems.append("gain row %s" % r)
        floors = [r for r in page.rows if len(r) == 11 and "(10 V, NPLC 10)" in r[9]]
        if len(floors) != 6:
            problems.append("%d channels show the meter floor at (10 V, NPLC 10), not 6" % len(floors))
        # 4. Printable: a PDF of A4 pages.
        with open(pdf, "rb") as f:
            blob = f.read()
        pages = len(re.findall(rb"/Type\s*/Page[^s]", blob))
        if not blob.startswith(b"%PDF") or not 3 <= pages <= 150:
            problems.append("the PDF has %d pages" % pages)
        boxes = re.findall(rb"/MediaBox\s*\[\s*0\s+0\s+([0-9.]+)\s+([0-9.]+)\s*\]", blob)
        if not boxes or any(abs(float(w) - 595.3) > 2 or abs(float(h) - 841.9) > 2 for w, h in boxes):
            problems.append("the PDF's pages are not A4 (595 x 842 pt): %s" % boxes[:3])
        if problems:
            fail("\n".join(problems[:40]))
        print("ok: %d numbers of calibration.json in the page, %d figures, %d PDF pages"
              % (count, page.svgs, pages))
        return 0
    finally:
        if bench is not None:
            bench.close()
        if not os.environ.get("CALBENCH_KEEP_TEST_DIRS"):
            shutil.rmtree(work, ignore_errors=True)


def c_g(value, digits):
    """C's %.*g, which the report uses (Python's %g is the same)."""
    return "%.*g" % (digits, value)


if __name__ == "__main__":
    sys.exit(main())
