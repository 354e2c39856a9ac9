"""Issue 22: the C core ends the cautious start at fine positioning's hand-back once a seal is known, as the Python
reference does (`pneutune.control.seal_caution`; embedded/src/pt_str.c `pt_str_fill`, the stuck gate's
`seal_run`): lip-seal twin runs where the caution ends that way, replayed through the C core to 1e-9 in double,
and the C closed loop (`run_closed_loop(impl="c")`) runs the same samples as the Python loop."""

from __future__ import annotations

import numpy as np
import pytest
from test_embedded import _assert_same_state
from test_fine_lockstep import _replay

from _c_core import require_library
from pneutune.control import SelfTuningController, ValveMap
from pneutune.control import _kernels as K
from pneutune.embedded import CSelfTuningController
from pneutune.experiments.runs import simulate_run
from pneutune.reference import Reference
from pneutune.rig import LIP_SEAL

require_library("double", module_level=True)


@pytest.mark.parametrize(("amp", "seed"), [(2.5, 0), (5.0, 1)])
def test_lockstep_where_the_hand_back_ends_the_caution(amp, seed):
    """The Python run's caution ends at a hand-back (before 7 s; without the rule 13.7 s / 7.7 s), and the C core
    replays the run to 1e-9: a C core without the rule would slew 6-7 s longer and part by tens of kPa."""
    u_c, u_py, c, py2, u_run, fine_c, fine_py = _replay("lip-seal", amp, seed)
    assert py2._hist[K.H_CAUTIOUS] == 0.0 and py2._hist[K.H_SEAL_RUN] >= 5
    np.testing.assert_array_equal(u_py, u_run)
    assert np.max(np.abs(u_c - u_py) / np.maximum(1.0, np.abs(u_py))) <= 1e-9
    assert fine_c == fine_py
    _assert_same_state(c, py2)


def test_the_c_loop_runs_the_rule():
    """`run_closed_loop(impl="c")` with the C self-tuner in fine positioning gives the Python loop's commands."""
    p = LIP_SEAL
    vm = ValveMap.for_rig(p, choked=False)
    kw = dict(sample_time_s=p.sample_time, limits_kpa=vm.limits_kpa, fine_positioning=True)
    ref = Reference("square", 2.5, 0.25)
    tr_py = simulate_run(p, SelfTuningController(**kw), vm, ref, 12.0, seed=0)
    tr_c = simulate_run(p, CSelfTuningController(**kw), vm, ref, 12.0, seed=0, impl="c")
    u_py = np.asarray(tr_py.data["u_prime_kpa"])
    u_c = np.asarray(tr_c.data["u_prime_kpa"])
    assert np.max(np.abs(u_c - u_py) / np.maximum(1.0, np.abs(u_py))) <= 1e-9
