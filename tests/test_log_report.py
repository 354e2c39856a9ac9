"""`pneutune report LOG.csv --out DIR` (issue 26): one run log drawn and scored with the report's figures and
`pneutune.metrics`, for a simulated trace and for a rig log (with I/O-miss rows)."""

import json
import math
import re

import numpy as np
import pytest

from pneutune import cli
from pneutune.report.log_report import fmt


@pytest.fixture(scope="module")
def sim_log(tmp_path_factory):
    csv = tmp_path_factory.mktemp("sim") / "run.csv"
    argv = ["simulate", "--reference", "square:5@0.25", "--duration", "10", "--out", str(csv)]
    assert cli.main(argv) == 0
    return csv


@pytest.fixture(scope="module")
def rig_log(tmp_path_factory):
    """A `pneutune run` log (sim backend, so its sidecar says the plant) with rows 60-64 blanked as I/O misses."""
    d = tmp_path_factory.mktemp("rig")
    log = d / "run.csv"
    argv = ["run", "--fast", "--quiet", "--reference", "square:5@0.25", "--duration", "8", "--log", str(log)]
    assert cli.main(argv) == 0
    lines = log.read_text().splitlines()
    cols = lines[0].split(",")
    j = cols.index("position_mm")
    for k in range(61, 66):  # data rows 60..64 (line 0 is the header)
        cells = lines[k].split(",")
        cells[j] = ""
        lines[k] = ",".join(cells)
    log.write_text("\n".join(lines) + "\n")
    return log


def _page_text(index):
    text = index.read_text(encoding="utf-8")
    return re.sub(r"data:image/png;base64,[A-Za-z0-9+/=]+", "", text)


def test_report_of_a_simulated_run(sim_log, tmp_path, capsys):
    """The page's numbers are `pneutune.metrics`' on the log's own columns; every figure is embedded and on disk;
    no cell says nan or None."""
    from pneutune.metrics import SPECS, classify, compute_metrics, move_metrics, start_metrics
    from pneutune.rig import AIRPEL

    out = tmp_path / "r"
    assert cli.main(["report", str(sim_log), "--out", str(out), "--settle", "3"]) == 0
    line = capsys.readouterr().out
    assert line.startswith(f"wrote {out / 'index.html'} (4 figures, metrics.json)"), line
    m = json.loads((out / "metrics.json").read_text())
    data = np.genfromtxt(sim_log, delimiter=",", names=True)
    cols = {k: data[k] for k in data.dtype.names}
    want = compute_metrics(cols, settle_s=3.0, stroke_mm=AIRPEL.stroke_mm)
    for k, v in want.items():
        if isinstance(v, bool):
            assert m[k] is v, k
        elif math.isnan(v):
            assert m[k] is None, k
        else:
            assert m[k] == pytest.approx(v, rel=1e-12), k
    assert m["moves"] == move_metrics(cols, settle_s=3.0)["moves"] > 0
    assert m["start_max_excursion_mm"] == pytest.approx(start_metrics(cols, stroke_mm=38.0)["start_max_excursion_mm"])
    hard, soft, _ = classify(want, SPECS["airpel"])
    assert (m["hard_failure"], m["spec_failure"]) == (hard, soft)
    assert m["balance_error_pct"] is None  # a trace without a sidecar: the plant's balance is not known
    text = _page_text(out / "index.html")
    assert "not recorded with the log; the stroke and spec of the airpel preset" in text
    assert f"<td class='n'>{fmt(want['rms_error_mm'])}</td>" in text
    for name in ("position", "command", "pressures", "estimates"):
        assert (out / f"{name}.png").stat().st_size > 10_000
        assert f"alt='{name}'" in text
    assert text.count("data:image/png;base64") == 0 and (out / "index.html").read_text().count("base64,") == 4
    cells = re.findall(r"<td[^>]*>([^<]*)</td>", text)
    assert cells and not {c for c in cells if c.strip().lower() in ("nan", "none", "false", "true")}


def test_report_of_a_rig_log_with_io_misses(rig_log, tmp_path, capsys):
    """A run log: its sidecar names the controller and the plant (the twin's balance is known on the sim backend),
    the metrics judge the longest stretch with a reading, and the page says which rows were left out."""
    out = tmp_path / "r"
    assert cli.main(["report", str(rig_log), "--out", str(out)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["io_miss_rows"] == 5 and m["first_row"] == 65 and m["samples_scored"] == m["samples"] - 65
    assert m["balance_error_pct"] is not None and abs(m["balance_error_pct"]) < 5.0
    text = _page_text(out / "index.html")
    assert "5 rows without a reading left out" in text
    assert "pneutune run" in text and "self-tuning pole placement" in text and "airpel, 4.5 kg, 700 kPa supply" in text
    assert (out / "timing.png").exists()  # a run log has the loop's timing columns


@pytest.mark.parametrize(
    "args,needle",
    [
        (["no-such.csv", "--out", "{tmp}/r"], "LOG 'no-such.csv': no such file"),
        (["{log}", "--out", "{tmp}/r", "--settle", "-1"], "--settle -1 s: must be >= 0 s"),
        (["{log}", "--out", ""], "--out"),
        (["{bad}", "--out", "{tmp}/r"], "reference_mm"),
    ],
)
def test_report_refuses(args, needle, sim_log, tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("time_s,position_mm\n0,1\n0.1,2\n")
    argv = [a.format(tmp=tmp_path, log=sim_log, bad=bad) for a in args]
    assert cli.main(["report", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err, err


@pytest.mark.parametrize(
    "value,text",
    [
        (0.065623, "0.0656"),
        (0.009329, "0.00933"),
        (177.3, "177"),
        (178.0, "178"),
        (2.0, "2"),
        (-0.0261, "-0.0261"),
        (1.5e-5, "1.5 × 10^-5"),
        (123456.0, "123456"),
        (float("nan"), "—"),
        (None, "—"),
        (True, "yes"),
        (float("inf"), "∞"),
    ],
)
def test_one_number_format(value, text):
    """Every number on the page with the same 3 significant figures; what the run cannot tell is a dash."""
    assert fmt(value) == text
