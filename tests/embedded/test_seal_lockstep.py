"""Issue 22: the sealed cylinder's self-tuner whole in the C core: the table's ``self-tuning-seal-c``
(`CSelfTuningController.for_seal`, pt_str_seal_config) in lockstep with ``self-tuning-seal``
(`SelfTuningController.for_seal`) on the nominal lip seal: twin runs of the Python controller, the readings the loop
handed it (``observe``: the pressures) and its whole preview (slow tracking by pulses) recorded, replayed through a
fresh Python and a C controller to 1e-9 in double; the C closed loop runs it as the Python loop; and
`end_approach` (pt_str_end_approach) in lockstep with the Python one, through the Runner's approach too."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_embedded import Tape, _assert_same_state

from _c_core import require_library
from pneutune.control import SEAL_SETTINGS, SelfTuningController, ValveMap
from pneutune.embedded import CSelfTuningController, pack_config
from pneutune.embedded import loop as c_loop
from pneutune.experiments.runs import simulate_run
from pneutune.factory import C_LOOP_CONTROLLERS, CONTROLLERS, RIG_CONTROLLERS, build_controller, c_port_of
from pneutune.reference import Reference, parse_reference
from pneutune.rig import LIP_SEAL, Rig
from pneutune.simulation import TRACE_COLUMNS, run_closed_loop

require_library("double", module_level=True)

SQUARE = Reference("square", 2.5, 0.25)  # issue 22's hardest square (+-2.5 mm): fine positioning's pulses at rest
SLOW_SINE = Reference("sine", 8.0, 0.1)  # issue 22's slow sine: slow tracking by pulses engages


def _rel(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b))))


def test_the_table_builds_the_seal_controller_in_c_with_the_python_settings():
    """``self-tuning-seal``'s C port is ``self-tuning-seal-c``: the C loop and a rig run it; its packed settings
    are those of the Python one, whole (the C core's parameters read back too), and a prior replaces the observer
    in both."""
    assert c_port_of("self-tuning-seal") == "self-tuning-seal-c" and CONTROLLERS["self-tuning-seal-c"].c_loop
    assert "self-tuning-seal" in C_LOOP_CONTROLLERS and "self-tuning-seal-c" in RIG_CONTROLLERS
    vm = ValveMap.for_rig(LIP_SEAL, choked=False)
    c = build_controller("self-tuning-seal-c", LIP_SEAL, vm)
    py = build_controller("self-tuning-seal", LIP_SEAL, vm)
    assert isinstance(c, CSelfTuningController) and isinstance(py, SelfTuningController)
    assert pack_config(c.config) == pack_config(py.config)
    pr = c.params_readout()
    assert (pr["fine_positioning"], pr["track_slow"], pr["friction_observer"]) == (1.0, 1.0, 1.0)
    assert c.preview_samples == py.preview_samples > 2  # the tracker's preview, longer than the law's 2 + d
    kw = dict(friction_coulomb_n=(6.7, 6.0), friction_area_mm2=LIP_SEAL.area_cap_mm2)
    prior_c, prior_py = CSelfTuningController.for_seal(**kw), SelfTuningController.for_seal(**kw)
    assert not prior_c.config.friction_observer and pack_config(prior_c.config) == pack_config(prior_py.config)
    assert CSelfTuningController.for_seal(fine_positioning=False).params_readout()["track_slow"] == 0.0


def _replay(ref: Reference, duration_s: float, seed: int):
    """A twin run of ``self-tuning-seal`` on the nominal lip seal, replayed through fresh Python and C seal
    controllers sample by sample: the commands of both, the tracker's and fine positioning's states, the observed
    levels, the run's own commands, and the two controllers."""
    vm = ValveMap.for_rig(LIP_SEAL, choked=False)
    tape = Tape(build_controller("self-tuning-seal", LIP_SEAL, vm))
    tr = simulate_run(LIP_SEAL, tape, vm, ref, duration_s, seed=seed)
    c = build_controller("self-tuning-seal-c", LIP_SEAL, vm)
    py = build_controller("self-tuning-seal", LIP_SEAL, vm)
    c.start(tape.first)
    py.start(tape.first)
    out: dict[str, list] = {k: [] for k in ("u_c", "u_py", "k_c", "k_py", "pulse_c", "pulse_py", "fine_c", "fine_py")}
    for r, y, ahead, m in tape.tape:
        c.observe(m)
        py.observe(m)
        if ahead is not None:
            c.preview(ahead)
            py.preview(ahead)
        out["u_c"].append(c.step(r, y))
        out["u_py"].append(py.step(r, y))
        out["k_c"].append(c.observed_coulomb_kpa)
        out["k_py"].append(py.friction_observer.coulomb_kpa)
        out["pulse_c"].append(c.pulse_state[:2])
        out["pulse_py"].append((py.pulse_tracker.active, py.pulse_tracker.pulses))
        out["fine_c"].append(c.fine_state[:2])
        out["fine_py"].append((py.fine_law._mode, py.fine_law.pulses))
    return out, c, py, np.asarray(tr.data["u_prime_kpa"])


@pytest.mark.parametrize(
    ("ref", "duration_s", "seed", "tracks"),
    [(SQUARE, 24.0, 0, False), (SLOW_SINE, 30.0, 1, True)],
    ids=["square-2.5", "slow-sine"],
)
def test_lockstep_with_the_python_seal_controller(ref, duration_s, seed, tracks):
    """The C core replays ``self-tuning-seal``'s twin run to 1e-9 in double: commands, estimates and design, the
    observed Coulomb level (NaN on the same samples), fine positioning's and the tracker's states sample by
    sample.  The square is held by fine positioning's pulses at rest (the tracker idle); the slow sine is tracked
    by pulses (its load never slides long enough for the observer to fit); on the square the observer fits the lip
    seal's level (docs/rig.md: about 21-22 kPa)."""
    a, c, py, u_run = _replay(ref, duration_s, seed)
    np.testing.assert_array_equal(a["u_py"], u_run)  # the replay is the run
    assert _rel(a["u_c"], a["u_py"]) <= 1e-9
    k_c, k_py = np.array(a["k_c"]), np.array(a["k_py"])
    np.testing.assert_array_equal(np.isnan(k_c), np.isnan(k_py))
    fitted = ~np.isnan(k_py)
    if fitted.any():
        assert _rel(k_c[fitted], k_py[fitted]) <= 1e-9
    if not tracks:  # the square's jumps slide the load: the level fitted; the staircase's pulses never slide long
        assert 15.0 <= k_py[-1] <= 30.0
    assert a["pulse_c"] == a["pulse_py"] and a["fine_c"] == a["fine_py"]
    _assert_same_state(c, py)
    assert c.friction == pytest.approx(tuple(py.friction), rel=1e-9, abs=1e-12)
    pulses = c.pulse_state[1]
    assert (pulses > 50) if tracks else (pulses == 0 and c.fine_state[1] > 0)


def test_the_c_loop_runs_it_as_the_python_loop():
    """``run_closed_loop(impl="c")`` with ``self-tuning-seal-c`` (what ``simulate --controller self-tuning-seal
    --impl c`` runs) is the Python loop with the same C controller on the C twin, bit for bit; and within 1e-9 of
    the Python seal controller there (the observer's fits' rounding)."""
    if not c_loop.available():  # pragma: no cover - a build problem, not a test outcome
        pytest.fail("libpneutune_loop.so is not built: run `make -C embedded all`", pytrace=False)
    vm = ValveMap.for_rig(LIP_SEAL, choked=False)
    ref = parse_reference("sine:8@0.1")
    y0 = LIP_SEAL.mid_stroke_mm
    out = {}
    for name, impl, table in (
        ("c", "c", "self-tuning-seal-c"),
        ("python-loop", "python", "self-tuning-seal-c"),
        ("python", "python", "self-tuning-seal"),
    ):
        rig = Rig(LIP_SEAL, seed=2, integrator="c")
        rig.reset(y0)
        ctrl = build_controller(table, LIP_SEAL, vm)
        out[name] = (run_closed_loop(rig, ctrl, vm, lambda t: y0 + ref(t), 16.0, impl=impl), rig, ctrl)
    (tc, rc, cc), (tp, rp, cp) = out["c"], out["python-loop"]
    for col in TRACE_COLUMNS:
        np.testing.assert_array_equal(tc[col], tp[col], err_msg=col)
    np.testing.assert_array_equal(rc.state, rp.state)
    assert cc.pulse_state == cp.pulse_state and cc.pulse_state[1] > 0  # the slow sine tracked by pulses
    ty, _, py = out["python"]
    assert _rel(tc["u_prime_kpa"], ty["u_prime_kpa"]) <= 1e-9
    assert np.max(np.abs(tc["position_mm"] - ty["position_mm"])) <= 1e-9


# --- end_approach: pt_str_end_approach -----------------------------------------------------------------------


def _pair(**kwargs):
    kw = dict(sample_time_s=LIP_SEAL.sample_time, limits_kpa=(-404.0, 404.0), **kwargs)
    return CSelfTuningController.for_seal(**kw), SelfTuningController.for_seal(**kw)


@pytest.mark.parametrize(
    ("p1", "p2", "direction", "friction"),
    [
        (260.0, 95.0, 1, 21.5),
        (240.0, 110.0, -1, 21.5),
        (260.0, 95.0, 1.0, 3.0),  # a float +-1 counts as Python's `in (-1, 1)` counts it
        (900.0, 0.0, -1, 50.0),  # beyond the balance's bound: clipped in both
        (5.0, 3.0, 1, 21.5),  # vented: nothing changes
        (math.nan, 95.0, 1, 21.5),
        (260.0, 95.0, 1, math.nan),
        (260.0, 95.0, 0, 21.5),  # no direction: nothing changes
        (260.0, 95.0, 2, 21.5),
    ],
)
def test_end_approach_in_lockstep(p1, p2, direction, friction):
    """After a few samples of motion, `end_approach` sets the same balance and estimator d (eq. 12) in C as in
    Python (1e-12), or changes nothing in both; the runs that follow stay in lockstep (1e-9)."""
    c, py = _pair()
    for k in range(40):  # some motion first: the estimator away from its initial values
        y = 19.0 + 0.02 * k
        c.step(20.0, y)
        py.step(20.0, y)
    before = c.estimate
    c.end_approach(p1, p2, direction, friction)
    py.end_approach(p1, p2, direction, friction)
    assert c.estimate == pytest.approx(tuple(py.estimate), rel=1e-12, abs=1e-12)
    assert np.allclose(c.rls.theta, py.rls.theta, rtol=1e-12, atol=1e-15)
    held = p1 - p2 / 1.1
    moved = math.isfinite(held) and max(p1, p2) >= 10.0 and math.isfinite(friction) and direction in (-1, 1)
    assert (c.estimate.balance_kpa != before.balance_kpa) == moved
    if moved:
        assert py.estimate.balance_kpa == min(max(held - direction * friction, -404.0), 404.0)
    u_c = [c.step(20.0, 19.8 + 0.01 * k) for k in range(60)]
    u_py = [py.step(20.0, 19.8 + 0.01 * k) for k in range(60)]
    assert _rel(u_c, u_py) <= 1e-9


def test_end_approach_through_the_runner_on_the_c_controller(tmp_path):
    """`pneutune run`'s path (`prepare_run`: the Runner's approach from off centre on the lip-seal twin, a session's
    sliding friction known) calls ``end_approach`` on the C seal controller as on the Python one: once, at the
    slide's end, with the same pressures; the runs' commands within 1e-9 throughout."""
    from pneutune.loop.clock import FakeClock
    from pneutune.runtime.log import read_log
    from pneutune.runtime.session import prepare_run

    out = {}
    for name in ("self-tuning-seal", "self-tuning-seal-c"):
        log = tmp_path / f"{name}.csv"
        setup = prepare_run(
            cylinder="lip-seal",
            reference="square:2.5@0.25",
            controller=name,
            duration_s=4.0,
            clock=FakeClock(),
            start_position_mm=44.3,
            centre_mm=40.0,
            log_path=log,
        )
        inner = setup.runner.controller
        calls: list[tuple] = []

        def spy(*args, _end=inner.end_approach, _calls=calls):
            _calls.append(args)
            _end(*args)

        inner.end_approach = spy  # the Runner looks the method up on the controller it holds
        setup.runner.approach_friction_kpa = (24.0, 23.0)
        assert setup.runner.run().ok
        out[name] = (calls, np.asarray(read_log(log)["u_prime_kpa"], dtype=float), inner)
    (calls_py, u_py, py), (calls_c, u_c, c) = out["self-tuning-seal"], out["self-tuning-seal-c"]
    assert isinstance(c, CSelfTuningController) and isinstance(py, SelfTuningController)
    assert len(calls_py) == len(calls_c) == 1 and calls_c[0][2:] == (-1, 23.0)  # sliding down, the down friction
    assert calls_c[0] == pytest.approx(calls_py[0], rel=1e-9)
    assert len(u_c) == len(u_py) and _rel(u_c, u_py) <= 1e-9
    assert c.estimate.balance_kpa == pytest.approx(py.estimate.balance_kpa, rel=1e-9)


def _spy(method, calls: list):
    """`method`, each call's arguments appended to `calls` first."""

    def spy(*args):
        calls.append(args)
        method(*args)

    return spy


@pytest.mark.parametrize(
    ("spec", "friction", "ends", "gaps"),
    [
        ("square:2.5@0.25", (24.0, 23.0), 1, False),  # onto the square's first level: end_approach at the slide's end
        ("square:2.5@0.25", None, 0, True),  # the friction unknown: the estimator held through the slide
        ("sine:8@0.1", (24.0, 23.0), 0, False),  # onto a moving reference: tracked at once, no restart
    ],
    ids=["square-friction-known", "square-held", "sine"],
)
def test_the_c_loop_takes_the_approach_as_the_python_loop(spec, friction, ends, gaps):
    """``run_closed_loop(approach_mm_s=...)`` (the runtime's slide from 44.3 mm to a run about 40 mm, at 5 mm/s) in
    C is the Python loop's run with the same C seal controller bit for bit — the same shaped reference, the
    estimator held on the same samples, ``end_approach`` at the same sample from the same pressures — and within
    1e-9 of the Python seal controller; without the approach the C run is another run."""
    vm = ValveMap.for_rig(LIP_SEAL, choked=False)
    ref = parse_reference(spec)
    runs = {}
    for name, impl, table, approach in (
        ("c", "c", "self-tuning-seal-c", 5.0),
        ("python-loop", "python", "self-tuning-seal-c", 5.0),
        ("python", "python", "self-tuning-seal", 5.0),
        ("c-no-approach", "c", "self-tuning-seal-c", None),
    ):
        rig = Rig(LIP_SEAL, seed=3, integrator="c")
        rig.reset(44.3)
        ctrl = build_controller(table, LIP_SEAL, vm)
        calls: dict[str, list] = {"end": [], "gap": []}
        if impl == "python":  # the Runner looks the methods up on the controller it holds
            for method, key in (("end_approach", "end"), ("mark_gap", "gap")):
                setattr(ctrl, method, _spy(getattr(ctrl, method), calls[key]))
        kw = {} if approach is None else dict(approach_mm_s=approach, approach_friction_kpa=friction)
        tr = run_closed_loop(rig, ctrl, vm, lambda t: 40.0 + ref(t), 6.0, impl=impl, **kw)
        runs[name] = (tr, rig, ctrl, calls)
    (tc, rc, cc, _), (tp, rp, cp, calls), (ty, _, py, calls_py) = runs["c"], runs["python-loop"], runs["python"]
    raw = 40.0 + np.array([ref(k * LIP_SEAL.sample_time) for k in range(len(tc))])
    slide = int(np.argmax(tc["reference_mm"] == raw))  # the first sample on the run's own reference
    assert 5 <= slide <= 40 and tc["reference_mm"][0] < 44.3  # 1-7 mm at 5 mm/s: the slide is in the run
    for col in TRACE_COLUMNS:
        np.testing.assert_array_equal(tc[col], tp[col], err_msg=col)
    np.testing.assert_array_equal(rc.state, rp.state)
    assert cc.estimate == cp.estimate and cc.fine_state == cp.fine_state
    assert len(calls["end"]) == len(calls_py["end"]) == ends
    if ends:
        assert calls["end"][0][2:] == (-1, 23.0) and calls["end"][0] == pytest.approx(calls_py["end"][0], rel=1e-9)
    assert (len(calls["gap"]) > 10) == gaps and len(calls["gap"]) == len(calls_py["gap"])
    assert _rel(tc["u_prime_kpa"], ty["u_prime_kpa"]) <= 1e-9
    assert np.max(np.abs(tc["position_mm"] - ty["position_mm"])) <= 1e-9
    _assert_same_state(cc, py)
    tn = runs["c-no-approach"][0]
    assert tn["reference_mm"][0] != tc["reference_mm"][0] and not np.array_equal(tn["u_prime_kpa"], tc["u_prime_kpa"])


def test_seal_settings_are_the_python_ones():
    """`SEAL_SETTINGS` is what both `for_seal`s start from (one rule, `seal_settings`)."""
    assert pack_config(CSelfTuningController.for_seal().config) == pack_config(
        SelfTuningController(**SEAL_SETTINGS).config
    )


# --- start_hold_kpa: a session's start on a seal (pt_str_start) ------------------------------------------------


@pytest.mark.parametrize(
    ("p1", "p2", "kept"),
    [
        (279.5, 139.3, True),  # held 152.9 kPa, 8 kPa above the commissioned 144.9: within the seal's 21.3
        (250.0, 139.3, False),  # held 123.4, 21.5 below: beyond it (the load has changed): the held balance
        (290.0, 110.0, False),  # held 190.0, 45 above
        (5.0, 3.0, True),  # vented: balance0_kpa, as without the setting
    ],
    ids=["within", "below-beyond", "above-beyond", "vented"],
)
def test_start_hold_in_lockstep(p1, p2, kept):
    """``start_hold_kpa``: a held balance within it of ``balance0_kpa`` keeps ``balance0_kpa`` at the bumpless start
    (a seal holds the difference), farther off the held one; the same in C (pt_str_start) as in Python, and the
    runs that follow within 1e-9."""
    from types import SimpleNamespace

    held = p1 - p2 / 1.1
    kw = dict(sample_time_s=LIP_SEAL.sample_time, limits_kpa=(-404.0, 404.0), balance0_kpa=144.9, start_hold_kpa=21.3)
    c, py = CSelfTuningController(**kw), SelfTuningController(**kw)
    m = SimpleNamespace(position_mm=40.0, p1_kpa=p1, p2_kpa=p2, force_n=0.0)
    c.start(m)
    py.start(m)
    want = 144.9 if kept else held
    assert py.estimate.balance_kpa == pytest.approx(want, abs=1e-12)
    assert c.estimate.balance_kpa == pytest.approx(want, abs=1e-12)
    u_c = [c.step(40.0 + (k > 20), 40.0 + 0.004 * k) for k in range(60)]
    u_py = [py.step(40.0 + (k > 20), 40.0 + 0.004 * k) for k in range(60)]
    assert _rel(u_c, u_py) <= 1e-9
    with pytest.raises(ValueError, match="start_hold_kpa"):
        SelfTuningController(**{**kw, "start_hold_kpa": -1.0})
