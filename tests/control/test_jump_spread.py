"""Issue 22's squares' ringing: the law's jumps spread once a seal is known (``jump_spread_samples``; docs/control.md,
"The law's jumps spread"; the C core's lockstep: tests/embedded/test_embedded.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pneutune.control import SelfTuningController, ValveMap
from pneutune.experiments.runs import simulate_run
from pneutune.metrics import compute_metrics
from pneutune.reference import Reference
from pneutune.rig import preset


def _run(cylinder: str, case: tuple, seed: int = 0, **kwargs):
    p = preset(cylinder)
    vm = ValveMap.for_rig(p, choked=False)
    ctrl = SelfTuningController(sample_time_s=p.sample_time, limits_kpa=vm.limits_kpa, **kwargs)
    tr = simulate_run(p, ctrl, vm, Reference(*case), 30.0, seed=seed)
    return np.asarray(tr.data["u_prime_kpa"]), compute_metrics(tr, settle_s=10.0, stroke_mm=p.stroke_mm)


def test_spread_cuts_the_lip_seal_square_s_ringing_below_the_law_before_fine_positioning():
    """Nominal lip seal, +-2.5 mm square, seed 0: with the spread the ringing after 10 s is below the default's
    and below the law's without fine positioning (issue 22's goal, 6.42 kPa measured), the steady error kept."""
    _, today = _run("lip-seal", ("square", 2.5, 0.25))
    _, spread = _run("lip-seal", ("square", 2.5, 0.25), jump_spread_samples=1)
    _, before = _run("lip-seal", ("square", 2.5, 0.25), fine_positioning=False)
    assert spread["ringing_kpa"] < before["ringing_kpa"] < today["ringing_kpa"]
    assert spread["steady_error_mm"] <= 0.05


@pytest.mark.parametrize(
    "cylinder, case",
    [("airpel", ("square", 5.0, 0.25)), ("lip-seal", ("sine", 30.0, 0.5))],
    ids=["airpel-square", "lip-seal-fast-sine"],
)
def test_spread_leaves_runs_without_a_seal_s_step_bit_for_bit(cylinder, case):
    """No seal known (the Airpel) or no jump from a standing reference (a sine): the commands are the default's,
    bit for bit."""
    u0, _ = _run(cylinder, case, seed=1)
    u1, _ = _run(cylinder, case, seed=1, jump_spread_samples=1)
    assert np.array_equal(u0, u1)


def test_spread_only_jumps_up_to_the_size_bound():
    """A bound of 0 spreads no jump: the default's commands, bit for bit; one above the square's 10 mm jumps
    (the law's target from the load's rest after a hand-back: about 10 mm) they differ."""
    u0, _ = _run("lip-seal", ("square", 5.0, 0.25))
    u_small, _ = _run("lip-seal", ("square", 5.0, 0.25), jump_spread_samples=1, jump_spread_max_mm=0.0)
    u_big, _ = _run("lip-seal", ("square", 5.0, 0.25), jump_spread_samples=1, jump_spread_max_mm=12.0)
    assert np.array_equal(u0, u_small)
    assert np.max(np.abs(u_big - u0)) > 1.0


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"jump_spread_samples": 3}, "jump_spread_samples"),
        ({"jump_spread_samples": -1}, "jump_spread_samples"),
        ({"jump_spread_samples": 1.5}, "jump_spread_samples"),
        ({"jump_spread_max_mm": math.nan}, "jump_spread_max_mm"),
        ({"jump_spread_max_mm": -1.0}, "jump_spread_max_mm"),
    ],
)
def test_spread_settings_are_checked(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SelfTuningController(**kwargs)
