"""The C core against the Python reference: lockstep, software-in-the-loop, binding, vectors.

The C tests (`make -C embedded check`) replay the committed vectors; these tests run the C core
through its Python binding next to `pneutune.control.SelfTuningController` on fresh data.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from _c_core import require_library
from pneutune.control import SelfTuningConfig, SelfTuningController
from pneutune.control import _kernels as K
from pneutune.embedded import CONFIG_TO_C, CSelfTuningController, LibraryNotBuilt, _ffi, pack_config

ROOT = Path(__file__).resolve().parents[2]


require_library("double", module_level=True)


def integrating_plant_loop(
    ctrl,
    n,
    *,
    a1=-0.75,
    b2=0.0591,
    balance_kpa=177.0,
    noise_mm=0.003,
    seed=0,
    amplitude_mm=5.0,
    period=60,
    hold_from=None,
    delay=0,
    y0=10.0,
    stiction_kpa=0.0,
):
    """Closed loop of `ctrl` on eq. (11) with `delay` further samples of transport delay,
    y'(t) = -a1 y'(t-1) + b2 (u'(t-2-delay) - Bp), and sensor noise, from rest with the balance applied;
    with `stiction_kpa` a slow load (|y'| < 0.05 mm per sample) stays put while |u' - Bp| is below it.
    Returns the (r, y) it saw.

    From sample `hold_from` on the reference holds still (no excitation: the estimator's hard case).
    """
    rng = np.random.default_rng(seed)
    y = [y0, y0]
    u = [balance_kpa] * (2 + delay)
    refs, meas = np.empty(n), np.empty(n)
    for k in range(n):
        r = (
            y0
            if (hold_from is not None and k >= hold_from)
            else y0 + (amplitude_mm if (k // period) % 2 else -amplitude_mm)
        )
        ym = y[-1] + rng.normal(0.0, noise_mm)
        refs[k], meas[k] = r, ym
        u.append(ctrl.step(r, ym))  # u'(t): y(t + 1) = y(t) - a1 y'(t) + b2 (u'(t - 1 - delay) - Bp)
        dy = (-a1) * (y[-1] - y[-2]) + b2 * (u[-2 - delay] - balance_kpa)
        if abs(u[-2 - delay] - balance_kpa) < stiction_kpa and abs(y[-1] - y[-2]) < 0.05:
            dy = 0.0
        y.append(y[-1] + dy)
    return refs, meas


def _pair(kind, kwargs, **extra):
    """(Python, C) controllers: kind "default" = the constructors, "paper" = their .paper()."""
    if kind == "paper":
        return SelfTuningController.paper(**kwargs), CSelfTuningController.paper(**kwargs, **extra)
    return SelfTuningController(**kwargs), CSelfTuningController(**kwargs, **extra)


def _assert_same_state(c, py, rtol=1e-9):
    assert np.allclose(c.estimate, py.estimate, rtol=rtol, atol=1e-12)
    assert len(c.F) == len(py.F) and len(c.G) == len(py.G) and len(c.T) == len(py.T)
    assert np.allclose(c.F, py.F, rtol=rtol) and np.allclose(c.G, py.G, rtol=rtol)
    assert np.allclose(c.T, py.T, rtol=rtol)
    assert np.allclose(c.rls.theta, py.rls.theta, rtol=rtol, atol=1e-15)
    assert np.allclose(c.rls.covariance, py.rls.covariance, rtol=rtol, atol=1e-18)
    assert (
        c.design_ok,
        c.accepted_designs,
        c.rejected_designs,
        c.last_rejection,
        c.last_rejected_sample,
        c.samples,
    ) == (
        py.design_ok,
        py.accepted_designs,
        py.rejected_designs,
        py.last_rejection,
        py.last_rejected_sample,
        py.samples,
    )
    assert c.rls.n_updates == py.rls.n_updates and c.rls.n_skipped == py.rls.n_skipped
    assert c.stuck_skips == py.stuck_skips  # updates the stuck gate skipped


# --- one schema: SelfTuningConfig -> pt_str_config ---------------------------------------------------

#: A valid value other than the default for every SelfTuningConfig argument (the model that allows them all:
#: integral, two samples of delay, the Nyquist zero; n = 8).
NON_DEFAULT = dict(
    poles=None,
    sample_time_s=0.03,
    bandwidth_rad_s=22.0,
    damping=0.8,
    observer_poles=None,
    observer_time_constants_s=(0.06, 0.2, 0.3),
    delay_samples=2,
    integral=True,
    setpoint_filter=False,
    robust_band=(0.6, 1.5),
    stuck_speed_mm_s=0.05,
    limits_kpa=(-300.0, 380.0),
    a1_0=-0.4,
    b2_0=0.025,
    balance0_kpa=40.0,
    covariance0=[0.2, 0.002, 80.0],
    forgetting=0.985,
    directional=True,
    max_trace=2.5,
    dead_zone_mm=0.001,
    a1_bounds=(-0.98, 0.9),
    b2_bounds=(2e-4, 0.9),
    balance_bounds_kpa=(-250.0, 350.0),
    project=True,
    max_condition=1e9,
    controller_radius=0.98,
    nyquist_zero=True,
    anti_windup=False,
    bumpless_start=True,  # issue 21
    cautious_rate_mm_s=5.0,
    cautious_travel_mm=5.0,
    preview=True,
    preview_authority=0.2,
    preview_max_accel_mm_s2=1500.0,
    friction_compensation=True,  # issue 22
    friction_coulomb_n=(5.0, 4.0),
    friction_area_mm2=300.0,
    friction_time_constant_s=1.5,
    friction_band_mm=0.2,
    friction_max_kpa=60.0,
    friction_slew_kpa_s=500.0,
    friction_ramp_kpa_s=30.0,
    friction_prior_fraction=0.8,
    friction_lead_samples=1.5,  # issue 22: the tracking settings (at the end of SelfTuningConfig)
    friction_tracking_fraction=0.9,
    fine_positioning=True,  # issue 22: every setting of pt_fine_params off its default
    fine_settings=dict(
        band_mm=0.04,
        range_mm=2.0,
        exit_mm=2.5,
        rest_samples=5,
        rest_ptp_mm=0.05,
        detect_mm=0.01,
        slew_kpa=5.0,
        pulse_samples=3,
        h0_kpa=20.0,
        grow=0.1,
        step_kpa=0.4,
        max_up_kpa=1.2,
        max_down_kpa=1.5,
        slope_per_kpa=1.2,
        max_kpa=120.0,
        aim=0.5,
        stuck_du_kpa=2.5,
        stuck_evidence=3,
        free_evidence=2,
        free_pass_mm=0.15,
        settle_max_samples=15,
        kick=0.1,
        max_move_mm=0.25,
        far_aim=0.1,
        memory=4,
    ),
    handback_ends_caution=False,  # issue 22: seal_caution
    friction_reversal_speed_mm_s=12.0,  # issue 22: the smooth reversal while tracking
    start_hold_kpa=21.3,  # issue 22: a session's start on a seal
    jump_spread_samples=1,  # issue 22's squares' ringing: the law's jumps spread
    jump_spread_max_mm=8.5,
    cautious_seal_rate_mm_s=25.0,  # the cautious start once a seal is known
    cautious_seal_hold=True,  # no estimator update while a seal's caution slews (opt-in)
)


#: SelfTuningConfig's settings NON_DEFAULT cannot hold with its other values, each with a non-default value checked
#: alone (issue 22: the Coulomb level observed from the pressures excludes NON_DEFAULT's prior friction_coulomb_n).
ALONE = {"friction_observer": True}
#: SelfTuningConfig's settings the C core does not have (issue 21: the trapezoid's aids,
#: `pneutune.control.move_feedforward`), with a non-default value the C class must refuse.
PYTHON_ONLY = {
    "move_hold_accel_mm_s2": 1000.0,
    "move_hold_s": 0.25,
    "pneumatic_feedforward": True,
    "pneumatic_position_gain": 1.0,
    "move_landing_samples": 8,  # issue 21: the predictive landing (pneutune.control.move_landing)
    "move_landing_learn_gain": 0.5,
    "move_landing_position_gain": 0.9,  # issue 21: the landing's state filter and asymmetric cost
    "move_landing_velocity_gain": 0.3,
    "move_landing_rest_pressure_gain": 0.25,
    "move_landing_overshoot_weight": 16.0,
}
#: What a PYTHON_ONLY setting needs beside it (the landing runs on the feed-forward's models).
PYTHON_ONLY_NEEDS = {
    "move_landing_samples": {"pneumatic_feedforward": True},
    "move_landing_learn_gain": {"pneumatic_feedforward": True, "move_landing_samples": 8},
    **{
        name: {"pneumatic_feedforward": True, "move_landing_samples": 8}
        for name in (
            "move_landing_position_gain",
            "move_landing_velocity_gain",
            "move_landing_rest_pressure_gain",
            "move_landing_overshoot_weight",
        )
    },
}


def test_the_c_class_takes_every_config_setting():
    """CSelfTuningController(poles, **kwargs) is SelfTuningConfig(poles, **kwargs): every field, none more."""
    fields = {f.name for f in dataclasses.fields(SelfTuningConfig) if f.init}
    c = inspect.signature(CSelfTuningController.__init__).parameters
    assert {p for p in c if p not in ("self", "precision", "kwargs")} <= fields
    assert set(NON_DEFAULT) | set(ALONE) | set(PYTHON_ONLY) == fields  # a new setting: here and in the C packing
    for name, value in PYTHON_ONLY.items():  # the Python-only settings: the C class refuses them, by name
        kw = {name: value, **PYTHON_ONLY_NEEDS.get(name, {})}
        SelfTuningController(**kw)
        with pytest.raises(ValueError, match=f"{name} is Python only"):
            CSelfTuningController(**kw)
    with pytest.raises(ValueError, match="friction_observer is for no knowledge"):
        SelfTuningController(**NON_DEFAULT, **ALONE)  # why ALONE's settings are checked alone
    singles = [{name: value} for name, value in {**NON_DEFAULT, **ALONE}.items()]
    for kwargs in [NON_DEFAULT] + singles:
        try:
            py = SelfTuningController(**kwargs).config
        except ValueError:  # e.g. three observer poles alone are too many for the default model
            with pytest.raises(ValueError):
                CSelfTuningController(**kwargs)
            continue
        cc = CSelfTuningController(**kwargs).config
        for f in dataclasses.fields(SelfTuningConfig):
            assert np.array_equal(getattr(cc, f.name), getattr(py, f.name)), (kwargs, f.name)
    with pytest.raises(TypeError):
        CSelfTuningController(no_such_setting=1.0)


def test_every_setting_reaches_the_c_struct():
    """CONFIG_TO_C maps every SelfTuningConfig field to pt_str_config entries and covers each entry; the C
    parameters hold the packed numbers (pt_ffi_str_params_read), so a setting cannot be dropped silently."""
    assert set(CONFIG_TO_C) == {f.name for f in dataclasses.fields(SelfTuningConfig)}
    c_entries = set(_ffi.STR_X) | set(_ffi.STR_FLAGS) | {"am", "ao"}
    fed = {e for es in CONFIG_TO_C.values() for e in es}
    assert fed == c_entries
    for kind, kwargs in (("default", NON_DEFAULT), ("default", {}), ("paper", {})):
        py, c = _pair(kind, kwargs)
        packed, back = pack_config(py.config), c.params_readout()
        for name, v in zip(_ffi.STR_X, packed["x"], strict=False):
            if not py.config.project and name in ("a1_lo", "a1_hi", "b2_lo", "b2_hi"):
                continue
            # a1_0, b2_0, the a1/b2 bounds and the covariance are held normalised: back to rounding
            assert back[name] == pytest.approx(v, rel=1e-15, abs=1e-300), name
        for name, v in zip(_ffi.STR_FLAGS, packed["flags"], strict=False):
            assert back[name] == v, name
        for i in range(_ffi.W):
            assert back[f"am{i}"] == (packed["am"][i] if i < len(packed["am"]) else 0.0)
            assert back[f"ao{i}"] == (packed["ao"][i] if i < len(packed["ao"]) else 0.0)
        assert (back["n_f"], back["n_g"]) == (len(py.F), len(py.G))


def test_config_is_the_python_controllers():
    """Both controllers build from one SelfTuningConfig: the same checked settings, defaults included."""
    for kind, kwargs in (
        ("default", {}),
        ("paper", {"observer_poles": (0.3,), "limits_kpa": (-150.0, 260.0), "covariance0": [0.1, 0.001, 50.0]}),
        ("default", {"delay_samples": 1, "robust_band": (0.5, 2.0)}),
    ):
        py, c = _pair(kind, kwargs)
        for f in dataclasses.fields(py.config):
            assert np.array_equal(getattr(c.config, f.name), getattr(py.config, f.name)), f.name


def test_paper_mirrors_the_python_paper():
    py, c = SelfTuningController.paper(), CSelfTuningController.paper()
    assert c.config.integral is False and c.config.setpoint_filter is False and c.config.directional is True
    assert np.array_equal(c.config.Am, py.config.Am) and np.array_equal(c.F, py.F) and np.array_equal(c.G, py.G)
    assert np.array_equal(c.T, c.G)  # error feedback
    cf = CSelfTuningController.paper(precision="float", observer_poles=(0.3,))
    assert cf.precision == "float" and len(cf.Ao) == 2


# --- lockstep -----------------------------------------------------------------------------------------

LOCKSTEP = [  # (constructor, settings, plant: its extra delay and stiction)
    ("default", {}, {}),
    ("default", {"delay_samples": 1}, {"delay": 1}),
    ("paper", {}, {}),
    ("default", {}, {"stiction_kpa": 20.0}),
    ("default", {"delay_samples": 2, "nyquist_zero": True}, {"delay": 2}),
    ("default", {"integral": False, "observer_time_constants_s": (0.07,)}, {}),
    ("default", {"setpoint_filter": False}, {}),
    ("default", {"anti_windup": False, "limits_kpa": (-150.0, 260.0)}, {}),
    ("default", {"robust_band": (0.5, 2.0), "delay_samples": 0}, {"delay": 1}),
    ("paper", {"nyquist_zero": True, "observer_poles": (0.2, 0.1)}, {}),
    ("paper", {"dead_zone_mm": 0.002, "forgetting": 0.99, "balance0_kpa": 100.0}, {}),
]


@pytest.mark.parametrize(
    "kind, kwargs, plant",
    LOCKSTEP,
    ids=[
        "default",
        "delay1",
        "paper",
        "default-stiction-gated",
        "delay2-nyquist",
        "no-integral",
        "error-feedback",
        "no-antiwindup",
        "robust-band-refusals",
        "paper-nyquist",
        "paper-dead-zone",
    ],
)
def test_lockstep_ten_thousand_samples(kind, kwargs, plant):
    """Python and C STR fed the same measurements for 1e4 samples (integrating plant, sensor noise, 4000
    samples without excitation) agree to 1e-9 (double; measured: bit for bit), state included."""
    rec = _pair(kind, kwargs)[0]
    r, y = integrating_plant_loop(rec, 10_000, seed=7, hold_from=6000, **plant)
    py, c = _pair(kind, kwargs)
    u_py = np.array([py.step(ri, yi) for ri, yi in zip(r, y, strict=False)])
    u_c = np.array([c.step(ri, yi) for ri, yi in zip(r, y, strict=False)])
    scale = np.maximum(1.0, np.abs(u_py))
    assert np.max(np.abs(u_c - u_py) / scale) <= 1e-9
    _assert_same_state(c, py)
    if kwargs.get("robust_band"):  # this case is there for its refusals (an untold sample of delay)
        assert py.last_rejection == K.REASONS[K.REASON_FRAGILE] and py.accepted_designs > 0
    if plant.get("stiction_kpa"):  # and this one for the stuck gate
        assert py.stuck_skips > 0


def test_batch_run_equals_per_sample_steps():
    """`run` (one C call for the whole record) gives exactly what `step` calls give."""
    r, y = integrating_plant_loop(SelfTuningController(), 2000, seed=3)
    a, b = CSelfTuningController(), CSelfTuningController()
    u_step = np.array([a.step(ri, yi) for ri, yi in zip(r, y, strict=False)])
    u_run, ro = b.run(r, y, readout=True)
    assert np.array_equal(u_step, u_run)
    assert ro.shape == (2000, len(_ffi.READOUT))
    assert ro[-1, _ffi.RO["samples"]] == 2000


def test_software_in_the_loop_on_the_twin_reproduces_the_python_run():
    """The C STR in run_closed_loop against the physics twin gives the Python run's trace."""
    from pneutune.experiments.runs import make_controller, simulate_run
    from pneutune.reference import Reference

    for kind in ("self-tuning", "self-tuning-paper"):
        traces = {}
        for impl in ("python", "c"):
            ctrl, params, vm = make_controller(kind, "airpel", impl=impl)
            traces[impl] = simulate_run(params, ctrl, vm, Reference("square", 5.0, 0.25), 12.0, seed=5)
        for col in ("u_prime_kpa", "position_mm", "balance_kpa", "a1", "b2"):
            p, c = traces["python"][col], traces["c"][col]
            assert np.max(np.abs(c - p) / np.maximum(1.0, np.abs(p))) <= 1e-9, (kind, col)


#: Float build, free-running 1e4 samples in lockstep (test below; embedded/README.md): the largest |du'| as a
#: fraction of the command range used, and the balance estimate's relative error at the end. Measured over
#: seeds 3, 7, 11: default 4.7e-5 / 1.6e-5, delay_samples=1 3.0e-4 / 2.6e-4, paper 7e-6 / 5e-6.
FLOAT_TOLERANCE = {"default": (1e-3, 1e-3), "paper": (1e-4, 1e-5)}


@pytest.mark.parametrize(
    "kind, kwargs, delay",
    [
        ("default", {}, 0),
        ("default", {"delay_samples": 1}, 1),
        ("paper", {}, 0),
        ("paper", {"observer_poles": (0.3,)}, 0),
    ],
    ids=["default", "delay1", "paper", "paper-observer"],
)
def test_float_build_tracks_the_reference(kind, kwargs, delay):
    """The float core (-DPT_REAL_FLOAT) free-running in lockstep stays within FLOAT_TOLERANCE.

    (The C tests check each float step from the reference's state to 1e-4 relative; this is the
    drift accumulated over 1e4 samples. The default drifts more than the paper's algorithm: its
    integrator and exponential forgetting carry rounding forward, and T r - G y cancels at y ~ 10 mm.)
    """
    require_library("float")
    rec = _pair(kind, kwargs)[0]
    r, y = integrating_plant_loop(rec, 10_000, seed=11, hold_from=6000, delay=delay)
    py, cf = _pair(kind, kwargs, precision="float")
    u_py = np.array([py.step(ri, yi) for ri, yi in zip(r, y, strict=False)])
    u_f = cf.run(r, y)
    span_tol, bal_tol = FLOAT_TOLERANCE[kind]
    assert np.max(np.abs(u_f - u_py)) <= span_tol * np.ptp(u_py)
    assert cf.estimate.balance_kpa == pytest.approx(py.estimate.balance_kpa, rel=bal_tol)
    assert cf.rejected_designs == py.rejected_designs


def test_reset_returns_to_the_constructed_state():
    for kind in ("default", "paper"):
        r, y = integrating_plant_loop(_pair(kind, {})[0], 500, seed=1)
        c = _pair(kind, {})[1]
        u1 = c.run(r, y)
        c.reset()
        assert c.samples == 0 and c.estimate == (-0.5, 0.03, 0.0) and c.design_ok
        assert c.last_rejected_sample is None and c.last_rejection is None
        assert np.array_equal(c.run(r, y), u1)


def test_non_finite_inputs_raise_and_leave_the_state_alone():
    """pt_str_step's PT_ERR_ARG leaves the state alone: the readout, and every later command, are those of a
    controller that never saw the bad sample; `run` stops before the first bad sample."""
    r, y = integrating_plant_loop(SelfTuningController(), 300, seed=2)
    c, ref = CSelfTuningController(), CSelfTuningController()
    c.run(r[:100], y[:100])
    ref.run(r[:100], y[:100])
    before = c._read().copy()
    with pytest.raises(ValueError, match="position_mm"):
        c.step(10.0, math.nan)
    with pytest.raises(ValueError, match="reference_mm"):
        c.step(math.inf, 9.0)
    assert np.array_equal(c._read(), before, equal_nan=True)
    with pytest.raises(ValueError, match="finite"):
        c.run(np.append(r[100:150], math.nan), np.append(y[100:150], 9.0))
    ref.run(r[100:150], y[100:150])
    assert c.samples == 150
    assert np.array_equal(c.run(r[150:], y[150:]), ref.run(r[150:], y[150:]))


def test_last_rejected_sample_and_reason_follow_the_python_class():
    """The robust band's refusals (REASON_FRAGILE, the reason strings of _kernels.REASONS)."""
    kw = {"robust_band": (0.5, 2.0)}
    rec = SelfTuningController(**kw)
    r, y = integrating_plant_loop(rec, 600, seed=4, delay=1, a1=-0.4, b2=0.15, balance_kpa=60.0, period=80)
    py, c = SelfTuningController(**kw), CSelfTuningController(**kw)
    seen = set()
    for ri, yi in zip(r, y, strict=False):
        py.step(ri, yi)
        c.step(ri, yi)
        assert (c.last_rejected_sample, c.last_rejection) == (py.last_rejected_sample, py.last_rejection)
        seen.add(c.last_rejection)
    assert K.REASONS[K.REASON_FRAGILE] in seen and c.rejected_designs > 0 and c.accepted_designs > 0


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"b2_0": 0.0}, "b2_0"),
        ({"limits_kpa": (5.0, -5.0)}, "limits_kpa"),
        ({"forgetting": 1.5}, "forgetting"),
        ({"poles": (1.2,)}, "unit circle"),
        ({"observer_poles": (0.1, 0.2)}, "at most"),
        ({"a1_0": -0.95}, "rejected design"),
        ({"covariance0": [1.0, -1.0, 1.0]}, "covariance0"),
        ({"delay_samples": 3}, "delay_samples"),
        ({"robust_band": (1.5, 2.0)}, "robust_band"),
    ],
)
def test_bad_arguments_raise_value_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        CSelfTuningController.paper(**kwargs)
    with pytest.raises(ValueError):  # the Python reference refuses them too
        SelfTuningController.paper(**kwargs)


def test_an_initial_design_outside_the_robust_band_is_refused_by_both():
    with pytest.raises(ValueError, match="rejected design"):
        CSelfTuningController(robust_band=(0.3, 3.0))
    with pytest.raises(ValueError, match="rejected design"):
        SelfTuningController(robust_band=(0.3, 3.0))


def test_missing_library_says_run_make(monkeypatch, tmp_path):
    monkeypatch.setattr(_ffi, "search_dirs", lambda: [tmp_path])
    _ffi.load.cache_clear()
    try:
        with pytest.raises(LibraryNotBuilt, match="make -C embedded all"):
            CSelfTuningController()
    finally:
        _ffi.load.cache_clear()


def test_bench_loop_runs_inside_c():
    r, y = integrating_plant_loop(SelfTuningController(), 1000, seed=2)
    c = CSelfTuningController()
    ns = c.bench(r, y, repeats=2)
    assert 0.0 < ns < 1e6
    assert c.samples == 0  # bench leaves the controller reset


def test_committed_vectors_are_current():
    """embedded/tests/vectors match what the Python reference produces now (else regenerate them)."""
    out = subprocess.run(
        [sys.executable, str(ROOT / "embedded" / "tools" / "gen_vectors.py"), "--check"],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert out.returncode == 0, out.stdout + out.stderr


@pytest.mark.parametrize(
    "kind, kwargs, delay",
    [("paper", {}, 0), ("default", {}, 0), ("default", {"delay_samples": 2}, 2)],
    ids=["paper", "default", "delay2"],
)
def test_lockstep_with_gaps(kind, kwargs, delay):
    """I/O misses (mark_gap, pt_str_gap) at random samples: Python and C still agree to 1e-9."""
    rec = _pair(kind, kwargs)[0]
    r, y = integrating_plant_loop(rec, 4000, seed=11, hold_from=3000, delay=delay)
    gaps = set(np.random.default_rng(3).choice(np.arange(10, 4000), size=60, replace=False).tolist())
    py, c = _pair(kind, kwargs)
    u_py, u_c = [], []
    for k, (ri, yi) in enumerate(zip(r, y, strict=False)):
        if k in gaps:  # a sample without a measurement: no step, the controller is told
            py.mark_gap()
            c.mark_gap()
            continue
        u_py.append(py.step(ri, yi))
        u_c.append(c.step(ri, yi))
    u_py, u_c = np.array(u_py), np.array(u_c)
    assert np.max(np.abs(u_c - u_py) / np.maximum(1.0, np.abs(u_py))) <= 1e-9
    _assert_same_state(c, py)


def test_the_library_and_the_header_state_this_package_version():
    """One version: pneutune.__version__ (pyproject reads it), PT_VERSION_* in pneutune.h, pt_version()."""
    from pneutune import __version__

    text = (ROOT / "embedded" / "include" / "pneutune.h").read_text()
    macros = {k: int(v) for k, v in re.findall(r"#define PT_VERSION_(MAJOR|MINOR|PATCH) (\d+)", text)}
    assert f"{macros['MAJOR']}.{macros['MINOR']}.{macros['PATCH']}" == __version__.split("+")[0]
    assert (
        _ffi.load("double").pt_version()
        == _ffi.version_number()
        == (macros["MAJOR"] * 10000 + macros["MINOR"] * 100 + macros["PATCH"])
    )


def test_the_core_is_one_file_per_group_listed_alike_everywhere():
    """The C core's files (one per group, issue 24) are the same list in embedded/Makefile's CORE_SRC, setup.py's
    CORE_SRC and `_ffi.CORE_SOURCES` (the controller FMU's sources), and every one exists: a file added to one
    list and not the others would build a library or an FMU without it."""
    make = (ROOT / "embedded" / "Makefile").read_text()
    m = re.search(r"^CORE_SRC := ((?:.*\\\n)*.*)$", make, re.MULTILINE)
    assert m is not None
    in_make = [Path(s).name for s in m.group(1).replace("\\\n", " ").split()]
    setup = (ROOT / "setup.py").read_text()
    s = re.search(r"for name in \(([^)]*)\)", setup)
    assert s is not None
    in_setup = [f"{n.strip().strip(chr(34))}.c" for n in s.group(1).split(",") if n.strip()]
    assert in_make == in_setup == list(_ffi.CORE_SOURCES)
    for name in _ffi.CORE_SOURCES:
        assert (ROOT / "embedded" / "src" / name).is_file(), name
    assert not (ROOT / "embedded" / "src" / "pneutune.c").exists()  # split: nothing left behind


def _struct_members(header: str, name: str) -> dict[str, str]:
    """`typedef struct name {...} name;` of a C header: member -> its type (comments dropped)."""
    m = re.search(rf"typedef struct {name} \{{(.*?)\}} {name};", header, re.S)
    assert m is not None, name
    out = {}
    for decl in re.sub(r"/\*.*?\*/", "", m.group(1), flags=re.S).split(";"):
        if decl.strip():
            ctype, names = decl.split(None, 1)
            out.update({n.strip(): ctype for n in names.split(",")})
    return out


def test_the_config_header_is_generated_from_the_python_table():
    """embedded/src/pt_config_fields.h (pt_ffi.c's X_ / FL_ enums and the X-macros that unpack x[] and flags[]) is
    what `config_fields.c_header` writes from the table now: run embedded/tools/gen_config_fields.py when not."""
    from pneutune.embedded import config_fields as CF

    assert (ROOT / "embedded" / CF.HEADER_PATH).read_text() == CF.c_header()
    assert (_ffi.STR_X, _ffi.STR_FLAGS) == (CF.STR_X, CF.STR_FLAGS)  # the binding packs in the table's order


def test_the_table_covers_pt_str_config_member_for_member():
    """Each row of the table sets a pt_str_config member of its type, and every member is set by a row or is Am/Ao:
    pt_ffi_str_init zeroes the struct and unpacks the table, so a member left out would be 0, not a default."""
    from pneutune.embedded import config_fields as CF

    header = (ROOT / "embedded" / "include" / "pneutune.h").read_text()
    members: dict[str, str] = {}
    for name, ctype in _struct_members(header, "pt_str_config").items():
        base = name.split("[")[0]
        if base == "covariance0":
            members.update({f"covariance0[{i}][{j}]": ctype for i in range(3) for j in range(3)})
        elif ctype in (
            "pt_friction_params",
            "pt_fine_params",
            "pt_observer_params",
            "pt_pulse_params",
        ):  # issue 22: nested settings
            inner = _struct_members(header, ctype)
            members.update({f"{base}.{m}": t for m, t in inner.items()})
        else:
            members[base] = ctype
    rows = {f.member: f.ctype for f in CF.X_FIELDS + CF.FLAG_FIELDS}
    assert len(rows) == len(CF.X_FIELDS) + len(CF.FLAG_FIELDS)  # no member set twice
    assert set(rows) | set(CF.POLY_MEMBERS) == set(members)
    assert {m: members[m] for m in rows} == rows
    assert CF.c_member("friction_rate") == "friction.rate"
    with pytest.raises(KeyError, match="not a packed"):
        CF.c_member("no_such_setting")


def test_a_library_of_the_other_precision_is_refused():
    """The float build's symbols carry _f32: asked for double, the float library is named as such."""
    require_library("float")
    lib_f = _ffi.ffi.dlopen(str(_ffi.library_path("float")))
    lib_d = _ffi.ffi.dlopen(str(_ffi.library_path("double")))
    with pytest.raises(LibraryNotBuilt, match="float build"):
        _ffi._library_version(lib_f, "double")
    with pytest.raises(LibraryNotBuilt, match="double build"):
        _ffi._library_version(lib_d, "float")
    assert _ffi._library_version(lib_f, "float") == _ffi.version_number()


def test_a_library_of_another_version_is_refused(monkeypatch):
    built = _ffi.version_number()
    monkeypatch.setattr(_ffi, "version_number", lambda version=None: built + 1)
    _ffi.load.cache_clear()
    try:
        with pytest.raises(LibraryNotBuilt, match=f"version {built} of the C core"):
            _ffi.load("double")
    finally:
        _ffi.load.cache_clear()


def _gen_vectors():
    import importlib.util

    spec = importlib.util.spec_from_file_location("gen_vectors", ROOT / "embedded" / "tools" / "gen_vectors.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_staleness_check_compares_by_meaning():
    """Last-digit noise of a new numpy passes; a moved value, a flipped flag or a lost row does not."""
    compare = _gen_vectors().compare_text
    committed = "# c\nstatus,kappa,f0,g0\n0.0,12.56607837280406,1e-17,nan\n-2.0,1.5,0.75,2.0\n"
    assert compare(committed, committed.replace("12.56607837280406", "12.566078372804057")) == []
    assert compare(committed, committed.replace("1e-17", "-3e-18")) == []  # zero up to rounding (column ~0.75)
    assert compare(committed, committed.replace("1.5", "1.5000001")) != []
    assert compare(committed, committed.replace("-2.0", "-1.0")) != []
    assert compare(committed, committed.replace("nan", "0.0")) != []
    assert compare(committed, committed.replace("# c", "# d")) != []
    assert compare(committed, committed.rsplit("\n", 2)[0] + "\n") != []
    # an integral flag equals itself only exactly, however large the tolerance
    assert compare("h\n3.0\n", "h\n4.0\n", rtol=0.5) != []


# --- issue 21: the start and the preview -------------------------------------------------------------


class Tape:
    """A controller in the loop recording what the loop hands it, for a replay: the first reading (`first`), then
    per sample (r, y, the whole preview or None, the last reading `observe` had or None) in `tape`."""

    def __init__(self, inner) -> None:
        self.inner = inner
        self.preview_samples = inner.preview_samples
        self.first = None
        self.tape: list[tuple[float, float, list[float] | None, object]] = []
        self._ahead: list[float] | None = None
        self._m = None

    @property
    def estimate(self):
        return self.inner.estimate

    def start(self, m) -> None:
        self.first = m
        self.inner.start(m)

    def observe(self, m) -> None:
        self._m = m
        if hasattr(self.inner, "observe"):
            self.inner.observe(m)

    def preview(self, ahead) -> None:
        self._ahead = [float(x) for x in ahead]
        self.inner.preview(ahead)

    def step(self, r: float, y: float) -> float:
        self.tape.append((r, y, self._ahead, self._m))
        self._ahead = None
        return self.inner.step(r, y)


@pytest.mark.parametrize(
    "kwargs, reference, cylinder",
    [
        ({"bumpless_start": True, "cautious_rate_mm_s": 10.0}, "step", "airpel"),
        (
            {"bumpless_start": True, "cautious_rate_mm_s": 10.0, "preview": True},
            "square",
            "airpel",
        ),
        ({"bumpless_start": True, "preview": True, "delay_samples": 1}, "sine", "lip-seal"),
        ({"preview": True, "preview_authority": 0.0}, "sine", "airpel"),
        # issue 22: the friction compensation from a session's prior and from no knowledge
        ({"friction_coulomb_n": (6.7, 6.0), "friction_area_mm2": 314.16}, "square", "lip-seal"),
        ({"friction_compensation": True}, "square", "lip-seal"),
        ({"friction_compensation": True}, "sine", "airpel"),
        (
            {
                "friction_coulomb_n": (6.7, 6.0),
                "friction_area_mm2": 314.16,
                "friction_lead_samples": 1.0,
                "friction_tracking_fraction": 1.0,
            },
            "sine",
            "lip-seal",
        ),
        (
            {
                "friction_coulomb_n": (6.7, 6.0),
                "friction_area_mm2": 314.16,
                "friction_lead_samples": 1.0,
                "friction_tracking_fraction": 1.0,
                "friction_reversal_speed_mm_s": 16.0,
            },
            "sine",
            "lip-seal",
        ),
        # issue 22's squares' ringing: the law's jumps spread once a seal is known
        ({"jump_spread_samples": 1}, "square", "lip-seal"),
        ({"jump_spread_samples": 2, "jump_spread_max_mm": math.inf, "delay_samples": 1}, "square", "lip-seal"),
    ],
    ids=[
        "start",
        "start-preview-square",
        "preview-delay1-lip-seal",
        "preview-ungoverned",
        "friction-prior-lip-seal",
        "friction-adapting-lip-seal",
        "friction-adapting-airpel",
        "friction-tracking-lip-seal",
        "friction-reversal-lip-seal",
        "jump-spread-lip-seal",
        "jump-spread2-delay1-lip-seal",
    ],
)
def test_lockstep_start_and_preview_on_the_twin(kwargs, reference, cylinder):
    """Issue 21: the start (pt_str_start from the first reading) and the preview (pt_str_step_preview) of the
    C core replay a twin run of the Python controller in the loop to 1e-9, state included."""
    from pneutune.control import ValveMap
    from pneutune.experiments.runs import simulate_run
    from pneutune.reference import Reference
    from pneutune.rig import preset

    p = preset(cylinder)
    vm = ValveMap.for_rig(p, choked=False)
    # the replay hands no pressures: the default's observer is off here (tests/embedded/test_observer_lockstep.py)
    kw = dict(sample_time_s=p.sample_time, limits_kpa=vm.limits_kpa, **{"friction_observer": False, **kwargs})
    py = SelfTuningController(**kw)
    tape = Tape(py)
    ref = Reference(reference, 5.0, 0.5 if reference != "step" else 0.0)
    simulate_run(p, tape, vm, ref, 12.0, seed=3)
    c = CSelfTuningController(**kw)
    assert c.preview_samples == py.preview_samples
    c.start(tape.first)
    u_c, u_py = [], []
    py2 = SelfTuningController(**kw)
    py2.start(tape.first)
    for r, y, ahead, m in tape.tape:
        c.observe(m)  # the readings as the run had them
        py2.observe(m)
        if ahead is not None:
            c.preview(ahead)
            py2.preview(ahead)
        u_c.append(c.step(r, y))
        u_py.append(py2.step(r, y))
    u_c, u_py = np.array(u_c), np.array(u_py)
    assert np.max(np.abs(u_c - u_py) / np.maximum(1.0, np.abs(u_py))) <= 1e-9
    _assert_same_state(c, py2)
    assert py2.estimate == py.estimate  # the replay is the run
    assert np.allclose(c.friction, py2.friction, rtol=1e-9, atol=1e-12)
    if any(k.startswith("friction") for k in kwargs):  # the compensation acted
        assert py2.config.friction_compensation and np.any(np.abs(py2.friction) > 0)
    if kwargs.get("bumpless_start"):
        assert c.estimate.balance_kpa != c.config.balance0_kpa or c.samples > 0
    if kwargs.get("jump_spread_samples"):  # a seal was known and the jumps were spread
        off = SelfTuningController(**{**kw, "jump_spread_samples": 0})
        off.start(tape.first)
        u_off = []
        for r, y, ahead, m in tape.tape:
            off.observe(m)
            if ahead is not None:
                off.preview(ahead)
            u_off.append(off.step(r, y))
        assert np.max(np.abs(np.array(u_off) - u_py)) > 1.0


def test_c_held_balance_and_start_match_python():
    from pneutune.control.controllers import held_balance_kpa
    from pneutune.measurement import Measurement

    c = CSelfTuningController(bumpless_start=True)
    py = SelfTuningController(bumpless_start=True)
    for m in (Measurement(0.0, 19.0, 300.0, 110.0, 0.0), Measurement(0.0, 0.0, 2.0, 1.0, 0.0)):
        want = held_balance_kpa(m)
        got = c._lib.pt_ffi_held_balance_kpa(m.p1_kpa, m.p2_kpa)
        assert (math.isnan(want) and math.isnan(got)) or got == want
    m = Measurement(0.0, 19.0, 300.0, 110.0, 0.0)
    c.start(m)
    py.start(m)
    assert c.estimate == pytest.approx(py.estimate, rel=1e-15)
    assert c.step(19.0, 19.0) == pytest.approx(py.step(19.0, 19.0), rel=1e-12)
