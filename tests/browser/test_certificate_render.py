"""The report of a real run printed by headless Chromium, as a draft and as a certificate
(issue 23 item 6): every PDF page carries its identification and "page n of m", the annexes
print, and the certificate's items are on its pages; a PNG of the certificate's first screen
for a person to look at.

The run: calbench-sim on config/sim-bench.json at time scale 0 and calbenchd
(calbench_processes.Bench: 127.0.0.1, ephemeral ports, stopped by pid), running
sequences/paper-3axis.json. Its report.html is the draft; the certificate is the same run's page
made again with a certificate block by write_certificate (the test's helper, CALBENCH_WRITE_CERTIFICATE).
Chromium with the shared flags of headless_chromium.py: --print-to-pdf (--no-pdf-header-footer:
the page's own margin boxes carry the header and the footer), --screenshot, --dump-dom. The PDF's
text by pdftotext (Debian's poppler-utils, in the Makefile's PACKAGES). Exit 77 (skipped, reason
printed) only when Chromium is not installed; anything else that goes wrong is a failure. The
PDFs and the PNG go to CALBENCH_ARTIFACT_DIR (the build tree's tests/browser/artifacts/).
"""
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
from test_report_render import Cells, chromium, fail  # noqa: E402

WRITE_CERTIFICATE = os.environ.get("CALBENCH_WRITE_CERTIFICATE", "")
PDFTOTEXT = "/usr/bin/pdftotext"

CERTIFICATE = {
    "number": "CAL-TEST-0007", "revision": 1, "issued_date": "2026-12-24",
    "signatory": "Dr. A. Quality", "signatory_role": "head of the laboratory",
    "lab_name": "Example Metrology Lab", "lab_address": "1 Gauge Street, Metrotown",
    "customer": "Acme Sensors Ltd", "customer_address": "5 Rue des Capteurs",
    "dut": {"manufacturer": "Analog Devices", "model": "ADXL335 multisensor", "serial": "SN-778"},
    "equipment": [
        {"instrument": "dmm-x", "asset_number": "A-101", "certificate_number": "DKD-K-12345-2026",
         "due_date": "2027-06-30", "budget_uses_certificate": False},
        {"instrument": "sweep", "asset_number": "A-201", "due_date": "2027-03-31"},
    ],
}


def pdf_pages(pdf):
    """Each page's text in reading order (pdftotext's raw mode keeps a table cell's words
    together), with all white space removed: a cell that wraps is still found whole."""
    r = subprocess.run([PDFTOTEXT, pdf, "-"], stdout=subprocess.PIPE,
                       stderr=subprocess.PIPE, timeout=60)
    if r.returncode != 0:
        fail("pdftotext %s exited %d: %s" % (pdf, r.returncode, r.stderr[-1000:]))
    pages = r.stdout.decode("utf-8", "replace").split("\f")
    if pages and not pages[-1].strip():
        pages.pop()
    return ["".join(p.split()) for p in pages]


def has(text, needle):
    return "".join(needle.split()) in text


def check_pages(name, pages, identification, footer, problems):
    """Every page: its identification, the footer, and "page i of N" with N the page count."""
    if len(pages) < 3:
        problems.append("%s: %d pages" % (name, len(pages)))
    for i, text in enumerate(pages, 1):
        if not has(text, "page %d of %d" % (i, len(pages))):
            problems.append("%s page %d: no 'page %d of %d' in %r" % (name, i, i, len(pages), text[-200:]))
        if not has(text, identification):
            problems.append("%s page %d: no %r" % (name, i, identification))
        if not has(text, footer):
            problems.append("%s page %d: no %r" % (name, i, footer))


def check_annex(name, pages, cal, problems):
    """The annexes are in the printed text: their headings and calibration.json's pointers."""
    text = "".join(pages)
    for heading in ("Annex A: every figure of calibration.json", "Annex B: the readings (readings.csv)"):
        if not has(text, heading):
            problems.append("%s: %r not printed" % (name, heading))
    b = cal["axes"]["X"]["tumble"]["uncertainty_budget"]["bias_v"]
    # A row's pointer and its value on one page (the text gives a table's columns in turn).
    for pointer, value in (("/axes/X/tumble/uncertainty_budget/bias_v/U", b["U"]),
                           ("/axes/Z/tumble/residual_rms_v", cal["axes"]["Z"]["tumble"]["residual_rms_v"])):
        if not any(has(p, pointer) and has(p, "%.10g" % value) for p in pages):
            problems.append("%s: annex row %s %.10g not printed" % (name, pointer, value))
    if not has(text, "step,position,axis,angle_deg"):
        problems.append("%s: readings.csv's header not printed" % name)


def main():
    if not os.access(CHROMIUM, os.X_OK):
        print("SKIPPED: %s is not installed (Debian package chromium)" % CHROMIUM)
        return SKIP_RETURN_CODE
    for tool, what in ((PDFTOTEXT, "Debian package poppler-utils"), (WRITE_CERTIFICATE, "CALBENCH_WRITE_CERTIFICATE")):
        if not os.access(tool, os.X_OK):
            fail("%s is not there (%s)" % (tool, what))
    work = tempfile.mkdtemp(prefix="calbench-certificate-render-")
    bench = None
    try:
        bench = Bench(time_scale=0.0)
        with open(os.path.join(SOURCE_DIR, "sequences", "paper-3axis.json"), "rb") as f:
            status, body = bench.api("POST", "/api/v1/runs", f.read())
        if status != 201:
            fail("POST /api/v1/runs: %d %s" % (status, body[:500]))
        run_id = json.loads(body)["id"]
        deadline = time.monotonic() + 120
        while True:
            state = bench.api_json("/api/v1/runs/" + run_id)["state"]
            if state in ("completed", "failed", "aborted", "interrupted"):
                break
            if time.monotonic() > deadline:
                fail("the run did not end within 120 s (state %s)" % state)
            time.sleep(0.1)
        if state != "completed":
            fail("the run ended %s:\n%s" % (state, bench.logs()))
        run_dir = os.path.join(bench.data_dir, "runs", run_id)
        cal = json.load(open(os.path.join(run_dir, "calibration.json")))
        draft = os.path.join(run_dir, "report.html")
        cert_json = os.path.join(work, "certificate.json")
        with open(cert_json, "w") as f:
            json.dump(CERTIFICATE, f)
        certificate = os.path.join(work, "certificate.html")
        r = subprocess.run([WRITE_CERTIFICATE, run_dir, cert_json, certificate],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, timeout=60)
        if r.returncode != 0:
            fail("write_certificate exited %d: %s" % (r.returncode, r.stderr.decode()[-1000:]))

        profile = os.path.join(work, "profile")
        draft_pdf, cert_pdf = os.path.join(work, "draft.pdf"), os.path.join(work, "certificate.pdf")
        png = os.path.join(work, "certificate.png")
        chromium(profile, "--no-pdf-header-footer", "--print-to-pdf=" + draft_pdf, "file://" + draft)
        chromium(profile, "--no-pdf-header-footer", "--print-to-pdf=" + cert_pdf, "file://" + certificate)
        chromium(profile, "--window-size=1100,1500", "--screenshot=" + png, "file://" + certificate)
        dom = chromium(profile, "--dump-dom", "file://" + certificate)
        artifacts = os.environ.get("CALBENCH_ARTIFACT_DIR")
        if artifacts:
            os.makedirs(artifacts, exist_ok=True)
            for path in (draft_pdf, cert_pdf, png, certificate):
                shutil.copy(path, os.path.join(artifacts, os.path.basename(path)))

        problems = []
        draft_pages = pdf_pages(draft_pdf)
        check_pages("draft", draft_pages, "DRAFT, not a certificate: run " + run_id,
                    "Draft: not a certificate.", problems)
        check_annex("draft", draft_pages, cal, problems)
        cert_pages = pdf_pages(cert_pdf)
        check_pages("certificate", cert_pages, "Calibration certificate CAL-TEST-0007, revision 1",
                    "Not to be reproduced except in full.", problems)
        check_annex("certificate", cert_pages, cal, problems)
        if any("DRAFT" in p for p in cert_pages):
            problems.append("the certificate says DRAFT")
        first = cert_pages[0] if cert_pages else ""
        for item in ("Calibration certificate CAL-TEST-0007", "Example Metrology Lab", "Acme Sensors Ltd",
                     "manufacturer Analog Devices, model ADXL335 multisensor, serial SN-778",
                     "2026-12-24", "Reference equipment", "DKD-K-12345-2026", "data-sheet fallback",
                     "not recorded (no environment sensor on the bench)", "the results hold at"):
            if not has(first, item):
                problems.append("the certificate's first page has no %r" % item)
        whole = "".join(cert_pages)
        for item in ("Traceability", "The results relate only to the item calibrated",
                     "shall not be reproduced except in full", "Dr. A. Quality, head of the laboratory"):
            if not has(whole, item):
                problems.append("the certificate has no %r" % item)
        # Every budgeted value with its U and k as calibration.json rounds it, in the page.
        page = Cells()
        page.feed(dom)
        text = " ".join("".join(page.text).split())
        for axis, a in cal["axes"].items():
            for key, b in a["tumble"]["uncertainty_budget"].items():
                if isinstance(b, dict) and "rounded" in b:
                    shown = "%s ± %s" % (b["rounded"]["value"], b["rounded"]["U"])
                    if shown not in text:
                        problems.append("%s %s: %s not on the page" % (axis, key, shown))
                    if "k = %.2f" % b["k"] not in text:
                        problems.append("%s %s: k = %.2f not on the page" % (axis, key, b["k"]))
        with open(png, "rb") as f:
            head = f.read(24)
        if not head.startswith(b"\x89PNG") or int.from_bytes(head[16:20], "big") < 800:
            problems.append("the screenshot is not a PNG of the page")
        if problems:
            fail("\n".join(problems[:40]))
        print("ok: draft %d pages, certificate %d pages, each with its identification and page n of m, "
              "the annexes printed; PNG %s" % (len(draft_pages), len(cert_pages),
                                              os.path.join(artifacts or work, "certificate.png")))
        return 0
    finally:
        if bench is not None:
            bench.close()
        if not os.environ.get("CALBENCH_KEEP_TEST_DIRS"):
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
