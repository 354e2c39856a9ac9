"""The C core slews the cautious start at ``cautious_seal_step_mm`` once a seal is known, as the Python reference
does (`SelfTuningConfig.cautious_seal_rate_mm_s`, opt-in; embedded/src/pt_str.c): the nominal lip seal's first
steps from no knowledge, the C self-tuner in the Python loop and the C loop, to 1e-9 in double."""

from __future__ import annotations

import numpy as np
import pytest

from _c_core import require_library
from pneutune.control import SelfTuningController, ValveMap
from pneutune.embedded import CSelfTuningController
from pneutune.experiments.runs import simulate_run
from pneutune.reference import Reference
from pneutune.rig import LIP_SEAL

require_library("double", module_level=True)


@pytest.mark.parametrize(("step_mm", "rate"), [(10.0, 40.0), (-5.0, 40.0), (10.0, 0.0)])
def test_the_first_step_in_lockstep(step_mm, rate):
    p = LIP_SEAL
    vm = ValveMap.for_rig(p, choked=False)
    kw = dict(sample_time_s=p.sample_time, limits_kpa=vm.limits_kpa, cautious_seal_rate_mm_s=rate)
    ref = Reference("step", step_mm)
    u_py = np.asarray(simulate_run(p, SelfTuningController(**kw), vm, ref, 5.0, seed=0).data["u_prime_kpa"])
    u_c = np.asarray(simulate_run(p, CSelfTuningController(**kw), vm, ref, 5.0, seed=0).data["u_prime_kpa"])
    u_loop = np.asarray(
        simulate_run(p, CSelfTuningController(**kw), vm, ref, 5.0, seed=0, impl="c").data["u_prime_kpa"]
    )
    for u in (u_c, u_loop):
        assert np.max(np.abs(u - u_py) / np.maximum(1.0, np.abs(u_py))) <= 1e-9


def test_the_rates_part():
    """The setting reaches the C core: 40 mm/s and 0 part by tens of kPa on the same run."""
    p = LIP_SEAL
    vm = ValveMap.for_rig(p, choked=False)
    ref = Reference("step", 10.0)
    u = [
        np.asarray(
            simulate_run(
                p,
                CSelfTuningController(sample_time_s=p.sample_time, limits_kpa=vm.limits_kpa, cautious_seal_rate_mm_s=r),
                vm,
                ref,
                5.0,
                seed=0,
            ).data["u_prime_kpa"]
        )
        for r in (40.0, 0.0)
    ]
    assert np.max(np.abs(u[0] - u[1])) > 10.0
