"""The whole closed loop in C (embedded/src/pt_loop.c, issue 27) against the Python loop, bit for bit.

`run_closed_loop(..., impl="c")` must be the run of `run_closed_loop(..., impl="python")` on the C twin
(``Rig(integrator="c")``) with the same controller's C port: every trace column identical (NaN where NaN), the rig
and the controller left in the same state (a chain of runs continues alike), for each controller with a C port,
with a transport delay, on both cylinders, with motion profiles; within the numba twin's tolerance (1e-6 mm, 1e-6
kPa, tests/rig/test_c_twin.py) of the Python loop on the numba twin with the Python controllers.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from _c_core import require_library
from pneutune.control import PAPER_POLES, PolePlacementController, ProportionalController, SelfTuningController
from pneutune.control.valves import ValveMap
from pneutune.embedded import CSelfTuningController
from pneutune.embedded import loop as c_loop
from pneutune.reference import parse_reference
from pneutune.rig import AIRPEL, LIP_SEAL, Rig
from pneutune.simulation import IMPLS, TRACE_COLUMNS, run_closed_loop

require_library("double", module_level=True)
if not c_loop.available():  # pragma: no cover - a build problem, not a test outcome
    pytest.fail("libpneutune_loop.so is not built: run `make -C embedded all`", pytrace=False)


def _controller(kind, params, vm):
    if kind == "str":
        return CSelfTuningController(sample_time_s=params.sample_time, limits_kpa=vm.limits_kpa)
    if kind == "str-paper":
        return CSelfTuningController.paper(limits_kpa=vm.limits_kpa)
    if kind == "p":
        return ProportionalController(2.5, balance_kpa=params.nominal_balance_kpa, limits_kpa=vm.limits_kpa)
    if kind == "pp":
        return PolePlacementController(
            [1.0, -1.75, 0.75], [0.0, 0.0, 0.0591], PAPER_POLES, balance_kpa=params.nominal_balance_kpa
        )
    if kind == "pp-observer":
        return PolePlacementController(
            [1.0, -1.75, 0.75],
            [0.0, 0.0, 0.0591],
            PAPER_POLES,
            observer_poles=(0.5, 0.3),
            nyquist_zero=True,
            balance_kpa=params.nominal_balance_kpa,
            limits_kpa=vm.limits_kpa,
        )
    if kind == "pp-no-antiwindup":
        return PolePlacementController(
            [1.0, -1.75, 0.75], [0.0, 0.0, 0.0591], PAPER_POLES, balance_kpa=150.0, anti_windup=False
        )
    raise AssertionError(kind)


def _both(params, kind, spec, duration_s, *, seed=5, delay=0, start_mm=None, chain=1, centre_mm=None, **run_kw):
    """The same run(s) on both paths: {impl: (traces, rig, controller)}; the reference about `centre_mm` (the start
    by default), `run_kw` to `run_closed_loop`."""
    vm = ValveMap.for_rig(params, choked=False)
    ref = parse_reference(spec)
    y0 = params.mid_stroke_mm if start_mm is None else start_mm
    centre = y0 if centre_mm is None else centre_mm
    out = {}
    for impl in ("python", "c"):
        rig = Rig(params, seed=seed, integrator="c")
        rig.reset(y0)
        ctrl = _controller(kind, params, vm)
        traces = [
            run_closed_loop(
                rig, ctrl, vm, lambda t: centre + ref(t), duration_s, delay_samples=delay, impl=impl, **run_kw
            )
            for _ in range(chain)
        ]
        out[impl] = (traces, rig, ctrl)
    return out


def _assert_same(out):
    (tp, rp, cp), (tc, rc, cc) = out["python"], out["c"]
    for a, b in zip(tp, tc, strict=True):
        assert len(a) == len(b)
        for col in TRACE_COLUMNS:
            np.testing.assert_array_equal(a[col], b[col], err_msg=col)  # NaN == NaN here
    np.testing.assert_array_equal(rp.state, rc.state)
    assert (rp.mode, rp.time, rp.last_measurement) == (rc.mode, rc.time, rc.last_measurement)
    np.testing.assert_array_equal(rp.draw_noise(3), rc.draw_noise(3))  # the noise stream goes on alike
    return cp, cc


@pytest.mark.parametrize("kind", ["str", "str-paper", "p", "pp", "pp-observer", "pp-no-antiwindup"])
def test_c_loop_bit_for_bit_with_the_python_loop(kind):
    cp, cc = _assert_same(_both(AIRPEL, kind, "square:5@0.25", 12.0))
    if kind.startswith("str"):
        assert cp.estimate == cc.estimate and cp.rejected_designs == cc.rejected_designs
    if kind.startswith("pp"):
        assert (cp._e, cp._ua, cp._v) == (cc._e, cc._ua, cc._v)


@pytest.mark.parametrize(
    "params, spec, delay",
    [
        (LIP_SEAL, "square:15@0.25", 0),
        (LIP_SEAL, "step:10", 2),
        (AIRPEL, "sine:8@0.2", 1),
        (AIRPEL, "move:10@100,2000", 0),
        (AIRPEL, "moves:8,-8@80,1500/0.5", 0),
        (dataclasses.replace(AIRPEL, sample_time=0.02, substeps=40, mass_kg=8.0, position_noise_mm=0.03), "step:10", 0),
    ],
    ids=["lip-seal-square", "lip-seal-delay2", "airpel-sine-delay1", "move", "moves", "variant"],
)
def test_c_loop_bit_for_bit_across_plants_references_and_delays(params, spec, delay):
    cp, cc = _assert_same(_both(params, "str", spec, 8.0, delay=delay))
    assert cp.estimate == cc.estimate


def test_a_chain_of_runs_continues_alike():
    # three runs on one rig and one controller: each continues where the last stopped, on both paths
    _assert_same(_both(LIP_SEAL, "str", "square:5@0.5", 3.0, chain=3))
    _assert_same(_both(AIRPEL, "pp", "step:5", 2.0, chain=3))


@pytest.mark.parametrize(
    ("kind", "friction"), [("str", (5.0, 5.0)), ("str", None), ("p", None), ("pp", (5.0, 5.0))], ids=str
)
def test_c_loop_takes_the_approach_bit_for_bit(kind, friction):
    # an approach (the runtime's slide to the run's start, here 6 mm at 5 mm/s) on both paths: the same shaped
    # reference to every controller; the self-tuner's estimator held, or its balance restarted, at the same samples
    # (the lip seal's case, with the Python seal controller too: tests/embedded/test_seal_lockstep.py)
    out = _both(
        AIRPEL, kind, "step:4", 3.0, start_mm=25.0, centre_mm=19.0, approach_mm_s=5.0, approach_friction_kpa=friction
    )
    _assert_same(out)
    tr = out["c"][0][0]
    r, first, dr = tr["reference_mm"], tr["position_mm"][0], 5.0 * AIRPEL.sample_time
    assert r[0] == pytest.approx(first - dr) and r[10] == pytest.approx(first - 11 * dr)  # from the first reading
    assert r[-1] == 23.0


def test_an_approach_is_refused_with_a_bad_setting():
    params, vm = AIRPEL, ValveMap.for_rig(AIRPEL)
    rig = Rig(params)
    rig.reset(19.0)
    ctrl = ProportionalController(2.5, balance_kpa=177.0, limits_kpa=vm.limits_kpa)
    for impl in IMPLS:
        with pytest.raises(ValueError, match="approach_mm_s"):
            run_closed_loop(rig, ctrl, vm, lambda t: 19.0, 1.0, impl=impl, approach_mm_s=0.0)
        with pytest.raises(ValueError, match="approach_friction_kpa needs approach_mm_s"):
            run_closed_loop(rig, ctrl, vm, lambda t: 19.0, 1.0, impl=impl, approach_friction_kpa=(5.0, 5.0))
        with pytest.raises(ValueError, match=r"approach_friction_kpa \(down\)"):
            run_closed_loop(
                rig, ctrl, vm, lambda t: 19.0, 1.0, impl=impl, approach_mm_s=5.0, approach_friction_kpa=(5.0, math.nan)
            )
        with pytest.raises(ValueError, match="two numbers"):
            run_closed_loop(rig, ctrl, vm, lambda t: 19.0, 1.0, impl=impl, approach_mm_s=5.0, approach_friction_kpa=5.0)
    assert rig.time == 0.0  # nothing ran


def test_c_loop_within_the_numba_tolerance_of_the_python_controllers():
    # the default path: the numba twin and the Python self-tuner (the numba and C twins agree to rounding,
    # tests/rig/test_c_twin.py: 1e-6 mm and 1e-6 kPa over a closed loop)
    params, vm = AIRPEL, ValveMap.for_rig(AIRPEL)
    ref = parse_reference("square:5@0.25")
    y0 = params.mid_stroke_mm
    rig = Rig(params, seed=2)
    rig.reset(y0)
    py = run_closed_loop(
        rig,
        SelfTuningController(sample_time_s=params.sample_time, limits_kpa=vm.limits_kpa),
        vm,
        lambda t: y0 + ref(t),
        10.0,
    )
    rig = Rig(params, seed=2)
    rig.reset(y0)
    c = run_closed_loop(
        rig,
        CSelfTuningController(sample_time_s=params.sample_time, limits_kpa=vm.limits_kpa),
        vm,
        lambda t: y0 + ref(t),
        10.0,
        impl="c",
    )
    assert np.max(np.abs(py["position_mm"] - c["position_mm"])) <= 1e-6
    assert np.max(np.abs(py["true_position_mm"] - c["true_position_mm"])) <= 1e-6
    assert np.max(np.abs(py["p1_kpa"] - c["p1_kpa"])) <= 1e-6
    assert np.max(np.abs(py["u_prime_kpa"] - c["u_prime_kpa"])) <= 1e-3


def test_c_loop_refuses_what_it_cannot_run():
    params, vm = AIRPEL, ValveMap.for_rig(AIRPEL)
    rig = Rig(params)
    rig.reset(19.0)
    with pytest.raises(TypeError, match="impl='python'"):
        run_closed_loop(rig, SelfTuningController(limits_kpa=vm.limits_kpa), vm, lambda t: 19.0, 1.0, impl="c")
    ctrl = ProportionalController(2.5, balance_kpa=177.0, limits_kpa=vm.limits_kpa)
    with pytest.raises(ValueError, match="on_sample"):
        run_closed_loop(rig, ctrl, vm, lambda t: 19.0, 1.0, impl="c", on_sample=lambda k, r: None)
    with pytest.raises(ValueError, match="impl must be one of python, c"):
        run_closed_loop(rig, ctrl, vm, lambda t: 19.0, 1.0, impl="numba")
    with pytest.raises(ValueError, match="delay_samples"):
        run_closed_loop(rig, ctrl, vm, lambda t: 19.0, 1.0, impl="c", delay_samples=-1)
    assert rig.time == 0.0  # nothing ran


def test_a_nan_reference_stops_both_paths_at_the_same_sample():
    params, vm = AIRPEL, ValveMap.for_rig(AIRPEL)
    times = {}
    for impl in ("python", "c"):
        rig = Rig(params, seed=1, integrator="c")
        rig.reset(19.0)
        ctrl = ProportionalController(2.5, balance_kpa=177.0, limits_kpa=vm.limits_kpa)
        with pytest.raises(ValueError, match="reference_mm must be finite"):
            run_closed_loop(rig, ctrl, vm, lambda t: 19.0 if t < 0.5 else math.nan, 2.0, impl=impl)
        times[impl] = (rig.time, rig.last_measurement)
    assert times["python"] == times["c"]


def test_the_c_loop_is_faster_than_the_python_loop():
    # the acceptance's ratio, loosely (benchmarks/closed_loop.py measures it): the same run, CPU time
    import time

    params, vm = AIRPEL, ValveMap.for_rig(AIRPEL)
    cost = {}
    for impl in ("python", "c"):
        best = math.inf
        for _ in range(3):
            rig = Rig(params, seed=0, integrator="c")
            rig.reset(19.0)
            ctrl = CSelfTuningController(sample_time_s=params.sample_time, limits_kpa=vm.limits_kpa)
            t0 = time.process_time()
            run_closed_loop(rig, ctrl, vm, lambda t: 19.0 + (5.0 if t > 1.0 else 0.0), 10.0, impl=impl)
            best = min(best, time.process_time() - t0)
        cost[impl] = best
    assert cost["c"] * 1.5 < cost["python"], cost


@pytest.mark.parametrize("spec", ["square:5@0.25", "step:10", "sine:8@0.2", "move:10@100,2000"])
def test_simulate_run_c_equals_the_python_loop_on_the_c_parts(spec):
    # simulate_run hands the C loop its reference evaluated at once where the reference can (Reference.values)
    from pneutune.experiments.runs import simulate_run

    params, vm = LIP_SEAL, ValveMap.for_rig(LIP_SEAL)
    ref = parse_reference(spec)
    traces = {}
    for impl in ("python", "c"):
        ctrl = CSelfTuningController(sample_time_s=params.sample_time, limits_kpa=vm.limits_kpa)
        traces[impl] = simulate_run(params, ctrl, vm, ref, 6.0, seed=4, impl=impl, integrator="c")
    for col in TRACE_COLUMNS:
        np.testing.assert_array_equal(traces["python"][col], traces["c"][col], err_msg=col)
