"""The cautious start's rate once a seal is known (`SelfTuningConfig.cautious_seal_rate_mm_s`, opt-in; docs/control.md,
"A sealed cylinder's first step: the caution's rate once a seal is known"): at 40 mm/s the nominal lip seal's first
10 mm step from no knowledge arrives within 5 % in about 2 s instead of 4 s (the quarter slew, 2.5 mm/s, the default
0's), no further past it, and an air bearing, which never shows the seal evidence, runs the same samples either way."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pneutune.control import SelfTuningController, ValveMap
from pneutune.control import _kernels as K
from pneutune.control.seal_caution import SEAL_EVIDENCE_SAMPLES
from pneutune.experiments.runs import simulate_run
from pneutune.reference import Reference
from pneutune.rig import AIRPEL, LIP_SEAL


def _first_step(params, step_mm: float, seed: int, **kw):
    """The first step from no knowledge (at rest at mid-stroke, the step at 1 s, 5 s): (seconds after the step
    to within 5 % of it, overshoot %, u' trace, the controller)."""
    vm = ValveMap.for_rig(params, choked=False)
    c = SelfTuningController(sample_time_s=params.sample_time, limits_kpa=vm.limits_kpa, **kw)
    tr = simulate_run(params, c, vm, Reference("step", step_mm), 5.0, seed=seed)
    y, t = np.asarray(tr.data["true_position_mm"]), np.asarray(tr.data["time_s"])
    target = params.mid_stroke_mm + step_mm
    after = t >= 1.0
    near = np.nonzero(after & (np.abs(y - target) <= 0.05 * abs(step_mm)))[0]
    arrive = float(t[near[0]] - 1.0) if len(near) else math.inf
    over = max(0.0, float(np.max(math.copysign(1.0, step_mm) * (y[after] - target)))) / abs(step_mm) * 100.0
    return arrive, over, np.asarray(tr.data["u_prime_kpa"]), c


@pytest.mark.parametrize("step_mm", [10.0, -10.0])
def test_a_seal_s_first_10_mm_arrives_in_half_the_time(step_mm):
    """Seeds 0-2: within 5 % by 2.5 s after the step at 40 mm/s once a seal is known; behind the quarter slew (0,
    the default) not before 3.0 s (measured 3.16-3.93 s, or never within the 4 s); overshoot at most 6 % (measured
    <= 2.4 %)."""
    for seed in (0, 1, 2):
        fast, over, _, c = _first_step(LIP_SEAL, step_mm, seed, cautious_seal_rate_mm_s=40.0)
        slow, _, _, _ = _first_step(LIP_SEAL, step_mm, seed)
        assert c._hist[K.H_SEAL_RUN] >= SEAL_EVIDENCE_SAMPLES  # the rate applied: a seal was known
        assert fast <= 2.5 < 3.0 <= slow
        assert over <= 6.0


def test_an_air_bearing_runs_the_same_samples():
    """The Airpel never shows the seal evidence, so its first steps are the quarter slew's, bit for bit."""
    for step_mm in (5.0, -10.0):
        _, _, u_new, c = _first_step(AIRPEL, step_mm, 0, cautious_seal_rate_mm_s=40.0)
        _, _, u_old, _ = _first_step(AIRPEL, step_mm, 0)
        assert c._hist[K.H_SEAL_RUN] < SEAL_EVIDENCE_SAMPLES
        np.testing.assert_array_equal(u_new, u_old)


@pytest.mark.parametrize("bad", [-1.0, math.inf, math.nan])
def test_the_rate_is_checked(bad):
    with pytest.raises(ValueError, match="cautious_seal_rate_mm_s"):
        SelfTuningController(sample_time_s=LIP_SEAL.sample_time, cautious_seal_rate_mm_s=bad)
