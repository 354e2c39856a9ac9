"""`pneutune reproduce` (issue 14): --only updates its own sections of a report and keeps the rest;
exit 1 with the failing claims listed; print copies at >= 150 dpi beside the screen PNGs."""

import json
import subprocess
import sys

import pytest

from pneutune.experiments.base import ExperimentResult


def _reproduce(*args):
    return subprocess.run(
        [sys.executable, "-m", "pneutune.cli", "reproduce", "--quick", *args],
        capture_output=True,
        text=True,
        timeout=900,
    )


@pytest.fixture(scope="module")
def full(tmp_path_factory):
    out = tmp_path_factory.mktemp("full")
    r = _reproduce("--out", str(out))
    assert r.returncode == 0, r.stderr
    return out


def test_only_keeps_every_other_section_and_image(full):
    before_metrics = json.loads((full / "metrics.json").read_text())
    pngs = sorted(p.name for p in full.glob("*.png"))
    # a file fig07 once made and no longer makes: removed by the next fig07 run
    sec = full / "sections" / "fig07.json"
    data = json.loads(sec.read_text())
    (full / "fig07_old.png").write_bytes(b"stale")
    data["files"].append("fig07_old.png")
    sec.write_text(json.dumps(data))

    r = _reproduce("--only", "fig07", "--out", str(full))
    assert r.returncode == 0, r.stderr
    assert "kept" in r.stdout
    assert not (full / "fig07_old.png").exists()
    assert sorted(p.name for p in full.glob("*.png")) == pngs
    after = json.loads((full / "metrics.json").read_text())
    assert set(after) == set(before_metrics)  # every group kept (fig07 rewritten, the rest as they were)
    for group in ("fig05", "fig09", "fig13_14", "session_change"):
        assert after[group] == before_metrics[group], group
    assert after["run"]["only"] == ["fig07"]
    page = (full / "index.html").read_text()
    for key in ("fig05", "fig07", "fig09_12", "fig13_14", "fig15_16", "session_change", "controllers"):
        assert f"id='{key}'" in page, key
    assert page.count("<img ") == len(pngs)


def test_print_copies_and_paper_tables(full):
    from PIL import Image

    for name in ("fig05.png", "fig12.png", "fig15.png"):
        screen = Image.open(full / name)
        printed = Image.open(full / "print" / name)
        assert printed.width >= 1.5 * screen.width  # 100 dpi on screen, 200 dpi in print
    page = (full / "index.html").read_text()
    assert page.count("class='paper'") >= 5  # Figs. 5, 7, 9-12, 13-14, 15-16
    assert "0.0591" in page and "0.4 ± 0.1i" in page
    assert "<th>group</th>" not in page and "quick: False" not in page
    assert "overshoot up (%)" in page
    # one caption per figure: Fig. 9's does not describe Fig. 12's lines, Fig. 15's explains the velocity span
    assert "start-up transient" in page and "stick-slip, up to" in page


def test_only_into_an_empty_directory(tmp_path):
    r = _reproduce("--only", "fig05", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "fig05.png").exists() and not (tmp_path / "fig07.png").exists()
    assert set(json.loads((tmp_path / "metrics.json").read_text())) == {"identified", "fig05", "run"}


def test_a_failing_claim_exits_1_and_is_listed(tmp_path, capsys, monkeypatch):
    import pneutune.experiments as ex
    from pneutune import cli

    def fake(name, ctx=None):
        return ExperimentResult(
            key=name,
            title=f"{name} title",
            caption="c",
            claim="a claim",
            metrics={name: {"x": 1.0}},
            holds=False,
            verdict="does not hold here",
        )

    monkeypatch.setattr(ex, "run_experiment", fake)
    rc = cli.main(["reproduce", "--only", "fig07", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 1
    assert "claims not reproduced: fig07" in err
    assert "does not hold" in (tmp_path / "index.html").read_text()


def test_a_crash_keeps_the_experiments_already_done(tmp_path, capsys, monkeypatch):
    import pneutune.experiments as ex
    from pneutune import cli

    real = ex.run_experiment

    def flaky(name, ctx=None):
        if name == "fig07":
            raise RuntimeError("simulated crash")
        return real(name, ctx)

    monkeypatch.setattr(ex, "run_experiment", flaky)
    rc = cli.main(["reproduce", "--quick", "--only", "fig05,fig07", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 4 and "simulated crash" in err and "Traceback" not in err
    assert (tmp_path / "sections" / "fig05.json").exists() and (tmp_path / "fig05.png").exists()
    assert "fig05" in json.loads((tmp_path / "metrics.json").read_text())
    assert "stopped early" in (tmp_path / "index.html").read_text()


def test_ctrl_c_keeps_the_experiments_done_and_says_how_to_finish(tmp_path, capsys, monkeypatch):
    import pneutune.experiments as ex
    from pneutune import cli

    real = ex.run_experiment

    def interrupted(name, ctx=None):
        if name == "fig07":
            raise KeyboardInterrupt
        return real(name, ctx)

    monkeypatch.setattr(ex, "run_experiment", interrupted)
    rc = cli.main(["reproduce", "--quick", "--only", "fig05,fig07,fig09_12", "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip()
    assert rc == 130 and "Traceback" not in err
    assert err == (
        f"interrupted: 1 of 3 experiments kept in {tmp_path} (fig05); "
        f"to finish: pneutune reproduce --out {tmp_path} --quick --only fig07,fig09_12"
    )
    assert (tmp_path / "sections" / "fig05.json").exists()


def test_a_background_study_hands_its_result_or_its_error_to_the_main_thread(monkeypatch):
    # issue 27: reproduce starts the envelope study in a thread; its result, or its exception, arrives at its turn
    import pneutune.experiments as experiments
    from pneutune.experiments import Context
    from pneutune.experiments.cli import _in_background

    with pytest.raises(ValueError, match="unknown experiment 'nope'"):
        _in_background("nope", Context(quick=True))()
    monkeypatch.setattr(experiments, "run_experiment", lambda name, ctx: ("ran", name, ctx.quick))
    assert _in_background("envelope", Context(quick=True))() == ("ran", "envelope", True)
