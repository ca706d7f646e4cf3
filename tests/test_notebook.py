"""docs/examples/quickstart.ipynb runs headless (`jupyter nbconvert --execute`)
and its outputs show the reprs and a DataFrame table."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).parents[1]
NOTEBOOK = ROOT / "docs/examples/quickstart.ipynb"


def test_quickstart_notebook_runs_and_shows_reprs_and_a_dataframe(tmp_path):
    out = tmp_path / "executed.ipynb"
    r = subprocess.run(
        [sys.executable, "-m", "jupyter", "nbconvert", "--to", "notebook", "--execute", str(NOTEBOOK),
         "--output", str(out), "--ExecutePreprocessor.timeout=600"],
        capture_output=True, text=True, cwd=NOTEBOOK.parent,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    nb = json.loads(out.read_text())
    outputs = [o for c in nb["cells"] if c["cell_type"] == "code" for o in c.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"], outputs
    text = "".join("".join(o.get("data", {}).get("text/plain", "")) for o in outputs)
    html = "".join("".join(o.get("data", {}).get("text/html", "")) for o in outputs)
    assert "<bodycal.Take>" in text and "600 frames at" in text and "<bodycal.Motion>" in text, text
    assert "<bodycal.Calibration>" in text
    assert "<table class='bodycal-joints'>" in html and "ROM (deg)" in html
    assert 'class="dataframe"' in html and "<th>qw</th>" in html, html[-2000:]
