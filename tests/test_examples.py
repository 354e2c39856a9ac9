"""The worked examples in examples/ run as a user runs them (issue 26), so they cannot rot: each Python script
in a fresh process, the notebook through a real Jupyter kernel (nbclient)."""

import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"

#: Each script, and lines its output must hold (numbers it computes, matched by pattern).
SCRIPTS = {
    "simulate.py": [
        r"^7 kg, 5 bar +RMS error \d+\.\d+ mm",
        r"balance estimate 27\d\.\d kPa \(true 273\.6",
        r"wrote .*simulate\.png",
    ],
    "compare_controllers.py": [r"^p +\d+\.\d / \d+\.\d", r"^pid +", r"^self-tuning +\d+\.\d / \d+\.\d"],
    "identify.py": [r"^a1 = -0\.7\d+, b2 = 0\.05\d+", r"^fit on held-out data: \d+\.\d %", r"z\^2 - 1\.7\d* z"],
    "sweep.py": [r"^p +hard failures \d/4, spec failures 4/4", r"^self-tuning +hard failures 0/4"],
}


def test_every_example_is_tested():
    assert {p.name for p in EXAMPLES.glob("*.py")} == set(SCRIPTS)
    assert [p.name for p in EXAMPLES.glob("*.ipynb")] == ["tour.ipynb"]


@pytest.mark.parametrize("script", sorted(SCRIPTS))
def test_example_script_runs(script, tmp_path):
    t0 = time.perf_counter()
    r = subprocess.run(
        [sys.executable, str(EXAMPLES / script), str(tmp_path)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    wall = time.perf_counter() - t0
    assert r.returncode == 0, r.stderr[-3000:]
    for pattern in SCRIPTS[script]:
        assert re.search(pattern, r.stdout, flags=re.M), (pattern, r.stdout)
    print(f"{script}: {wall:.1f} s")


def test_the_notebook_runs(tmp_path):
    """tour.ipynb executed cell by cell in a python3 kernel: no error, a figure drawn, the numbers printed."""
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    from jupyter_client.manager import KernelManager

    nb = nbformat.read(EXAMPLES / "tour.ipynb", as_version=4)
    nbformat.validate(nb)
    km = KernelManager(kernel_name="python3", transport="ipc", ip=str(tmp_path / "kernel"))  # no TCP port at all
    t0 = time.perf_counter()
    nbclient.NotebookClient(nb, km=km, timeout=240, resources={"metadata": {"path": str(tmp_path)}}).execute()
    print(f"tour.ipynb: {time.perf_counter() - t0:.1f} s")
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    assert re.search(r"fit on held-out data \d+\.\d %", text), text
    assert re.search(r"^self-tuning +\d+\.\d", text, flags=re.M) and re.search(r"^pid +\d+\.\d", text, flags=re.M)
    assert any("image/png" in o.get("data", {}) for o in outputs)
