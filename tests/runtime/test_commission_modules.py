"""`pneutune.runtime.commission` split along its seams (issue 24): settings/result, the phases (the movement test
under the `Commissioner`), the fits; every name the module had stays importable from it, and each part stays
within what one reader holds (a module <= 600 lines, a function <= 80)."""

import ast
import importlib
from pathlib import Path

import pytest

import pneutune.runtime.commission as commission

SRC = Path(__file__).resolve().parents[2] / "src" / "pneutune"

#: name -> the module it lives in now: every pneutune name `pneutune.runtime.commission` held before the split
#: (defined there or imported at its top)
OLD_NAMES = {
    "CommissionSettings": "pneutune.runtime.commission_settings",
    "CommissionFault": "pneutune.runtime.commission_settings",
    "CommissionResult": "pneutune.runtime.commission_settings",
    "Commissioner": "pneutune.runtime.commission_phases",
    "_moved": "pneutune.runtime.commission_movement",
    "_mean": "pneutune.runtime.commission_movement",
    "_std": "pneutune.runtime.commission_movement",
    "session_valve_map": "pneutune.runtime.commission_fit",
    "_fit": "pneutune.runtime.commission_fit",
    "_order_selection": "pneutune.runtime.commission_fit",
    "CommissionSetup": "pneutune.runtime.commission",
    "prepare_commission": "pneutune.runtime.commission",
    "PAPER_KP": "pneutune.control",
    "GRAVITY_M_S2": "pneutune.devices",
    "PASS_SPEEDS_MM_S": "pneutune.ident.friction",
    "Output": "pneutune.loop.phases",
    "PhaseRunner": "pneutune.loop.phases",
    "PhaseStopped": "pneutune.loop.phases",
    "hold": "pneutune.loop.phases",
    "Trip": "pneutune.loop.runner",
    "Backend": "pneutune.runtime.backends",
    "Clock": "pneutune.loop.clock",
    "FakeClock": "pneutune.loop.clock",
    "RunLogger": "pneutune.runtime.log",
    "Supervisor": "pneutune.loop.supervisor",
    "implausible_model": "pneutune.loop.supervisor",
}

#: the modules of the split and the identification code whose long functions were split with it
PARTS = [
    "runtime/commission_settings.py",
    "runtime/commission_movement.py",
    "runtime/commission_phases.py",
    "runtime/commission_fit.py",
    "ident/friction.py",
    "ident/arx.py",
]


@pytest.mark.parametrize("name", sorted(OLD_NAMES))
def test_every_old_name_is_the_same_object_from_the_old_module(name):
    home = importlib.import_module(OLD_NAMES[name])
    assert getattr(commission, name) is getattr(home, name)


def test_the_commissioner_runs_the_movement_test_it_inherits():
    from pneutune.runtime.commission_movement import MovementTest

    assert issubclass(commission.Commissioner, MovementTest)
    for step in ("_rest", "_movement_test", "_liftoff", "_begin", "_fault", "_hold"):
        assert step in vars(MovementTest) and step not in vars(commission.Commissioner)


@pytest.mark.parametrize("part", [*PARTS, "runtime/commission.py"])
def test_a_part_is_at_most_600_lines(part):
    assert len((SRC / part).read_text().splitlines()) <= 600


@pytest.mark.parametrize("part", PARTS)
def test_no_function_of_a_part_is_over_80_lines(part):
    tree = ast.parse((SRC / part).read_text())
    long = [
        (n.name, n.end_lineno - n.lineno + 1)
        for n in ast.walk(tree)
        if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef) and n.end_lineno - n.lineno + 1 > 80
    ]
    assert long == []


def test_the_dry_look_reads_through_the_loops_runner_and_writes_nothing(monkeypatch, capsys):
    """Issue 24: `commission` without --arm reads 1 s through `PhaseRunner` (unarmed), not a sample loop of its own;
    the backend is never activated and never written; its one line as before."""
    from pneutune.loop import phases
    from pneutune.runtime.backends import SimBackend
    from pneutune.runtime.bringup import rig_config
    from pneutune.runtime.commission_cli import _dry_look

    writes: list = []
    samples: list = []
    real_sample = phases.PhaseRunner._sample

    def counted(self, *a, **k):
        samples.append(1)
        return real_sample(self, *a, **k)

    monkeypatch.setattr(phases.PhaseRunner, "_sample", counted)
    monkeypatch.setattr(SimBackend, "_write", lambda self, v1, v2: writes.append((v1, v2)))
    monkeypatch.setattr(SimBackend, "activate", lambda self: writes.append("activate"))
    _dry_look("sim", rig_config(None), "airpel")
    out = capsys.readouterr().out.strip()
    from pneutune.runtime.bringup import bring_up

    n = max(1, round(1.0 / bring_up("sim", "airpel", None).period_s))  # 1 s of the loop's samples
    assert len(samples) == n and writes == []
    assert out.startswith("commission: dry run on sim") and "(nothing written): position " in out
    assert f"over {n} samples; pass --arm to commission (the rig will move)" in out
    # the same twin read n times by hand, in order (the sim twin sinks as time passes: each read is one sample)
    from pneutune.runtime.bringup import vent_volts

    cfg = rig_config(None)
    be = bring_up("sim", "airpel", cfg).backend(vent_volts(cfg))
    be.configure()
    ms = [be.read() for _ in range(n)]
    y, p1 = (sum(getattr(m, k) for m in ms) / n for k in ("position_mm", "p1_kpa"))
    assert f"position {y:.2f} mm, p1 {p1:.1f} kPa" in out


def test_a_failed_read_ends_the_dry_look_with_its_error(monkeypatch):
    """A read that fails in the dry look raises its own error (the CLI reports it as any exchange), no line."""
    from pneutune.runtime.backends import BackendIOError, SimBackend
    from pneutune.runtime.bringup import rig_config
    from pneutune.runtime.commission_cli import _dry_look

    def refuse(self):
        raise BackendIOError("no response within 14.6 ms")

    monkeypatch.setattr(SimBackend, "_read", refuse)
    with pytest.raises(BackendIOError, match="no response within"):
        _dry_look("sim", rig_config(None), "airpel")


def test_no_commission_module_keeps_a_sample_loop_of_its_own():
    """Issue 24: every sample of `commission` (the phases and the dry look) is the loop's runner's; no commission
    module schedules samples itself."""
    import pathlib

    import pneutune.runtime as rt

    for path in sorted(pathlib.Path(rt.__file__).parent.glob("commission*.py")):
        text = path.read_text()
        assert "DeadlineScheduler" not in text and "sched.wait()" not in text, path.name
