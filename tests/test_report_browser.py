"""The report as a browser shows it: Debian's chromium loads report.html
headless, takes a screenshot, and the page must have rendered its plots with
no console errors. Under CI=true a missing browser is a failure, not a skip."""

import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import html5lib
import pytest
from PIL import Image

BIN = os.environ.get("BODYCAL_RS", str(Path(__file__).parents[1] / "target/release/bodycal-rs"))


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    subprocess.run([BIN, "solve", "--demo", "--quiet", "--out", str(out)], check=True)
    return out / "report.html"


def chromium():
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        if os.environ.get("CI") == "true":
            pytest.fail("chromium is not installed (CI installs Debian's chromium package)")
        pytest.skip("chromium is not installed")
    return exe


def run_chromium(args):
    with tempfile.TemporaryDirectory() as profile:
        return subprocess.run(
            [chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
             "--disable-component-update", "--no-first-run", f"--user-data-dir={profile}",
             "--enable-logging=stderr", "--v=0", *args],
            capture_output=True, text=True, timeout=120,
        )


def test_html_is_valid_and_self_contained(report):
    text = report.read_text()
    parser = html5lib.HTMLParser(strict=True)
    parser.parse(text)  # raises on any parse error
    assert not re.search(r"(https?:)?//[a-z0-9.-]+\.[a-z]{2,}", text, re.I), "external URL in the report"
    assert "<script" not in text and "<link" not in text and "<img" not in text


def test_report_renders_in_chromium(report, tmp_path):
    png = tmp_path / "report.png"
    r = run_chromium([f"--screenshot={png}", "--window-size=1400,4200", report.as_uri()])
    assert png.exists(), r.stderr
    console = [line for line in r.stderr.splitlines() if "CONSOLE" in line or "Uncaught" in line]
    assert not console, console
    img = Image.open(png).convert("RGB")
    w, h = img.size
    assert (w, h) == (1400, 4200)
    px = img.load()

    def share(box, pred):
        x0, y0, x1, y1 = box
        n = hits = 0
        for y in range(y0, y1, 3):
            for x in range(x0, x1, 3):
                n += 1
                hits += pred(px[x, y])
        return hits / n

    dark = lambda p: sum(p) < 300          # bones, text
    red = lambda p: p[0] > 150 and p[1] < 110 and p[2] < 110   # gaps, cold-start curve
    blue = lambda p: p[2] > 120 and p[0] < 90                  # warm-start curve, relaxed gaps
    # the page is not blank anywhere in its first 4200 px, band by band
    for y in range(0, 3600, 600):
        assert share((0, y, w, y + 600), lambda p: p != (255, 255, 255)) > 0.02, f"blank band at y={y}"
    # the verdict (first screen) and the skeleton panels below it show text and bones; the
    # plots show both curves
    green = lambda p: p[1] > 200 and p[0] < 235 and p[2] < 235 and p[1] - p[0] > 12   # good cells
    assert share((0, 0, w, 1200), green) > 0.01
    assert share((0, 400, w, 2400), dark) > 0.005
    assert share((0, 0, w, h), red) > 0.0005
    assert share((0, 0, w, h), blue) > 0.00005


def test_dom_holds_every_plot(report):
    r = run_chromium(["--dump-dom", report.as_uri()])
    assert r.returncode == 0, r.stderr
    dom = r.stdout
    # 10 Fig. 5 panels, Fig. 3, the body diagram, one gap plot per fitted joint (14)
    assert dom.count("<svg") == 12 + 14
    for title in ["Verdict: good", "Look at first", "Verdict per joint", "error vs truth (mm, median)",
                  "Sum of the end errors (l_foot, r_foot, skull, l_hand, r_hand)", "Gaps over time, per joint",
                  "l_knee (", "Rest pose (front)"]:
        assert title in dom, title
    assert "hand, foot and head" not in dom
