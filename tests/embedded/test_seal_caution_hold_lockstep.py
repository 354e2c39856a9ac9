"""The C core holds the estimator while a seal's cautious start slews, as the Python reference does
(`SelfTuningConfig.cautious_seal_hold`, opt-in; embedded/src/pt_str.c): the nominal lip seal's square from no
knowledge, the C self-tuner in the Python loop and the C loop, to 1e-9 in double, with the hold on and off."""

from __future__ import annotations

import numpy as np
import pytest

from _c_core import require_library
from pneutune.control import SelfTuningController, ValveMap
from pneutune.embedded import CSelfTuningController
from pneutune.experiments.runs import simulate_run
from pneutune.reference import parse_reference
from pneutune.rig import LIP_SEAL

require_library("double", module_level=True)


@pytest.mark.parametrize(
    ("spec", "hold"), [("square:5@0.25", True), ("square:-10@0.25", True), ("square:5@0.25", False)]
)
def test_a_seal_s_square_in_lockstep(spec, hold):
    p = LIP_SEAL
    vm = ValveMap.for_rig(p, choked=False)
    kw = dict(sample_time_s=p.sample_time, limits_kpa=vm.limits_kpa, cautious_seal_hold=hold)
    ref = parse_reference(spec)
    u_py = np.asarray(simulate_run(p, SelfTuningController(**kw), vm, ref, 8.0, seed=0)["u_prime_kpa"])
    u_c = np.asarray(simulate_run(p, CSelfTuningController(**kw), vm, ref, 8.0, seed=0)["u_prime_kpa"])
    u_loop = np.asarray(simulate_run(p, CSelfTuningController(**kw), vm, ref, 8.0, seed=0, impl="c")["u_prime_kpa"])
    for u in (u_c, u_loop):
        assert np.max(np.abs(u - u_py) / np.maximum(1.0, np.abs(u_py))) <= 1e-9


def test_the_setting_reaches_the_c_core():
    """On and off part on the same run (the hold changes the nominal lip seal's commands)."""
    p = LIP_SEAL
    vm = ValveMap.for_rig(p, choked=False)
    u = [
        np.asarray(
            simulate_run(
                p,
                CSelfTuningController(sample_time_s=p.sample_time, limits_kpa=vm.limits_kpa, cautious_seal_hold=h),
                vm,
                parse_reference("square:5@0.25"),
                8.0,
                seed=0,
            )["u_prime_kpa"]
        )
        for h in (True, False)
    ]
    assert np.max(np.abs(u[0] - u[1])) > 1.0
