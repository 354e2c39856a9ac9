"""Issue 22: the Coulomb level observed from the pressures in the C core (embedded/src/pt_observer.c) in lockstep
with the Python observer (`SelfTuningController(friction_observer=True)`, `pneutune.control.friction_observer`):
twin runs of the Python controller replayed through the C core, the readings through `observe`, to 1e-9 (commands,
the fitted level, the levels fed forward, estimates and design); on the nominal lip seal it fits and applies, on the
nominal Airpel it stays about 0 and applies nothing; the C closed loop (`run_closed_loop(impl="c")`) calls the
observer as the Python loop does; bad settings refused."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_embedded import Tape, _assert_same_state

from _c_core import require_library
from pneutune.control import SelfTuningController, ValveMap
from pneutune.control import friction_observer as FO
from pneutune.embedded import CSelfTuningController, pack_config
from pneutune.embedded import loop as c_loop
from pneutune.experiments.runs import simulate_run
from pneutune.reference import Reference, parse_reference
from pneutune.rig import LIP_SEAL, Rig, preset
from pneutune.simulation import TRACE_COLUMNS, run_closed_loop

require_library("double", module_level=True)

#: `SEAL_SETTINGS` without ``track_slow`` (the observer's cases on their own; the pulses' lockstep is
#: test_pulse_lockstep.py's and test_seal_lockstep.py's): fine positioning, the observer fed forward whole while
#: tracking, its direction one sample ahead.
SEAL_NO_TRACK = dict(
    fine_positioning=True, friction_observer=True, friction_tracking_fraction=1.0, friction_lead_samples=1.0
)


def _replay(cylinder: str, ref: Reference, duration_s: float, seed: int, settings: dict):
    """A twin run of the Python observer, replayed through a fresh Python and a C controller sample by sample:
    the commands, the fitted levels and the levels fed forward of both, and the run's own commands."""
    p = preset(cylinder)
    vm = ValveMap.for_rig(p, choked=False)
    kw = dict(sample_time_s=p.sample_time, limits_kpa=vm.limits_kpa, **settings)
    tape = Tape(SelfTuningController(**kw))
    tr = simulate_run(p, tape, vm, ref, duration_s, seed=seed)
    c, py = CSelfTuningController(**kw), SelfTuningController(**kw)
    c.start(tape.first)
    py.start(tape.first)
    out: dict[str, list] = {k: [] for k in ("u_c", "u_py", "k_c", "k_py", "f_c", "f_py")}
    assert py.friction_observer is not None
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
        out["f_c"].append(tuple(c.friction))
        out["f_py"].append(tuple(py.friction))
    arrays = {k: np.array(v, dtype=float) for k, v in out.items()}
    return arrays, c, py, np.asarray(tr.data["u_prime_kpa"])


def _rel(a, b):
    return float(np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b))))


@pytest.mark.parametrize(
    ("cylinder", "spec", "duration_s", "seed", "settings"),
    [
        ("lip-seal", "sine:30@0.5", 20.0, 0, SEAL_NO_TRACK),
        ("lip-seal", "square:5@0.25", 30.0, 0, SEAL_NO_TRACK),
        ("lip-seal", "sine:30@0.5", 12.0, 1, {"friction_observer": True}),
        ("airpel", "sine:30@0.5", 20.0, 0, SEAL_NO_TRACK),
        ("airpel", "square:5@0.25", 30.0, 1, SEAL_NO_TRACK),
        ("lip-seal", "sine:30@0.5", 20.0, 2, {**SEAL_NO_TRACK, "friction_reversal_speed_mm_s": 16.0}),
    ],
    ids=["lip-seal-sine", "lip-seal-square", "lip-seal-sine-default", "airpel-sine", "airpel-square", "reversal"],
)
def test_lockstep_on_the_twin(cylinder, spec, duration_s, seed, settings):
    """The C core replays the Python observer's twin run to 1e-9 in double: commands, the fitted level sample by
    sample (NaN until it fits, on the same samples), the levels fed forward, estimates and design.  The lip seal:
    it fits the twin's Coulomb level (docs/rig.md: about 21-22 kPa) and feeds it forward while a sine tracks (the
    square's jumps and holds get HOLD_FRACTION = 0 of it); the Airpel: the fit stays below MIN_KPA, nothing fed."""
    a, c, py, u_run = _replay(cylinder, parse_reference(spec), duration_s, seed, settings)
    np.testing.assert_array_equal(a["u_py"], u_run)  # the replay is the run
    assert _rel(a["u_c"], a["u_py"]) <= 1e-9
    np.testing.assert_array_equal(np.isnan(a["k_c"]), np.isnan(a["k_py"]))
    fitted = ~np.isnan(a["k_py"])
    assert fitted.any()  # both cylinders slide both ways often enough to fit
    assert _rel(a["k_c"][fitted], a["k_py"][fitted]) <= 1e-9
    assert _rel(a["f_c"], a["f_py"]) <= 1e-9
    _assert_same_state(c, py)
    level, fed = a["k_py"][-1], a["f_py"][:, 0]
    if cylinder == "lip-seal":
        assert py.friction_observer.ready and 15.0 <= level <= 30.0
        if spec.startswith("sine"):  # fed forward while tracking: the fraction (1 or the prior's 0.5) of the fit
            assert np.max(fed) >= 0.5 * FO.MIN_KPA
        else:
            assert np.all(fed == 0.0)  # a square's jumps and holds: HOLD_FRACTION
    else:
        assert not py.friction_observer.ready and abs(level) < FO.MIN_KPA
        assert np.all(fed == 0.0) and np.all(a["f_c"] == 0.0)


def test_the_observer_changes_nothing_when_off():
    """Off (``friction_observer=False``; the default has it on): `observe` is a no-op, the level NaN, and the
    packing's observer settings are those the Python controller would use (the prior fraction while tracking, the
    sample time)."""
    p = preset("lip-seal")
    vm = ValveMap.for_rig(p, choked=False)
    kw = dict(sample_time_s=p.sample_time, limits_kpa=vm.limits_kpa)
    on = CSelfTuningController(**kw, friction_observer=True, friction_tracking_fraction=0.8)
    pr = on.params_readout()
    assert (pr["friction_observer"], pr["observer_fraction"], pr["observer_sample_time_s"]) == (1.0, 0.8, 0.0365)
    kw["friction_observer"] = False
    off = CSelfTuningController(**kw)
    assert off.params_readout()["friction_observer"] == 0.0 and math.isnan(off.observed_coulomb_kpa)
    packed = pack_config(off.config)
    assert packed == pack_config(SelfTuningController(**kw).config)
    assert CSelfTuningController(**{**kw, "friction_observer": None}).params_readout()["friction_observer"] == 1.0
    ref = Reference("sine", 30.0, 0.5)
    plain = simulate_run(p, CSelfTuningController(**kw), vm, ref, 6.0, seed=0)
    observed = simulate_run(p, off, vm, ref, 6.0, seed=0)  # the loop calls observe each sample: nothing happens
    np.testing.assert_array_equal(plain.data["u_prime_kpa"], observed.data["u_prime_kpa"])
    assert math.isnan(off.observed_coulomb_kpa)


def test_the_c_loop_observes_as_the_python_loop():
    """`run_closed_loop(impl="c")` hands the observer each sample's reading as the Python loop's `observe` does:
    the C loop and the Python loop with the C controller on the C twin are the same run bit for bit (every trace
    column, the twin's state, the fitted level); the run fits the lip seal's level and feeds it forward; and the
    Python controller on the same C twin is within 1e-9 of it (the fits' rounding)."""
    if not c_loop.available():  # pragma: no cover - a build problem, not a test outcome
        pytest.fail("libpneutune_loop.so is not built: run `make -C embedded all`", pytrace=False)
    params = LIP_SEAL
    vm = ValveMap.for_rig(params, choked=False)
    ref = parse_reference("sine:30@0.5")
    y0 = params.mid_stroke_mm
    kw = dict(sample_time_s=params.sample_time, limits_kpa=vm.limits_kpa, **SEAL_NO_TRACK)
    out = {}
    for name, impl, make in (
        ("c", "c", CSelfTuningController),
        ("python-loop", "python", CSelfTuningController),
        ("python", "python", SelfTuningController),
    ):
        rig = Rig(params, seed=3, integrator="c")
        rig.reset(y0)
        ctrl = make(**kw)
        out[name] = (run_closed_loop(rig, ctrl, vm, lambda t: y0 + ref(t), 14.0, impl=impl), rig, ctrl)
    (tc, rc, cc), (tp, rp, cp) = out["c"], out["python-loop"]
    for col in TRACE_COLUMNS:
        np.testing.assert_array_equal(tc[col], tp[col], err_msg=col)
    np.testing.assert_array_equal(rc.state, rp.state)
    assert cc.observed_coulomb_kpa == cp.observed_coulomb_kpa and 15.0 <= cc.observed_coulomb_kpa <= 30.0
    assert cc.friction == cp.friction and cc.friction.up_kpa > FO.MIN_KPA  # fed forward (tracking at the end)
    ty, _, py = out["python"]
    assert _rel(tc["u_prime_kpa"], ty["u_prime_kpa"]) <= 1e-9
    assert np.max(np.abs(tc["position_mm"] - ty["position_mm"])) <= 1e-9
    assert cc.observed_coulomb_kpa == pytest.approx(py.friction_observer.coulomb_kpa, rel=1e-9)


def test_bad_observer_settings_are_refused():
    """The config's checks hold for the C binding; the C core refuses a bad observer setting of its own."""
    with pytest.raises(ValueError, match="friction_observer and fine_settings.observe_friction are exclusive"):
        CSelfTuningController(friction_observer=True, fine_settings={"observe_friction": True})
    with pytest.raises(ValueError, match="friction_observer is for no knowledge"):
        CSelfTuningController(friction_observer=True, friction_coulomb_n=(6.7, 6.0), friction_area_mm2=314.16)
    with pytest.raises(ValueError, match="friction_observer must be True or False"):
        CSelfTuningController(friction_observer="yes")


@pytest.mark.parametrize(
    ("name", "value"), [("observer_fraction", -0.1), ("observer_fraction", math.inf), ("observer_sample_time_s", 0.0)]
)
def test_the_c_core_refuses_a_bad_observer_setting(name, value):
    """pt_str_init refuses, with the observer on, a negative or infinite fraction and a sample time <= 0 (PT_ERR_ARG,
    -1); the same numbers with the observer off are not used and pass."""
    from pneutune.control.self_tuning_config import SelfTuningConfig
    from pneutune.embedded._ffi import STR_FLAGS, STR_X, ffi, load

    lib = load("double")

    def init(observer: bool) -> int:
        packed = pack_config(SelfTuningConfig(friction_observer=observer))
        x = list(packed["x"])
        x[STR_X.index(name)] = value
        params = ffi.new("char[]", lib.pt_ffi_sizeof(1))
        state = ffi.new("char[]", lib.pt_ffi_sizeof(2))
        am, ao = packed["am"], packed["ao"]
        return lib.pt_ffi_str_init(
            params,
            state,
            ffi.new("double[]", am),
            len(am),
            ffi.new("double[]", ao),
            len(ao),
            ffi.new("double[]", x),
            len(STR_X),
            ffi.new("int[]", packed["flags"]),
            len(STR_FLAGS),
        )

    assert init(True) == -1
    assert init(False) == 0


def test_the_float_build_fits_the_same_level():
    """The float build (-DPT_REAL_FLOAT, the Cortex-M4F's) replays the lip seal's fast sine with the observer: its
    fitted level and the level fed forward within 1e-3 of the double build's (measured 5.6e-5)."""
    require_library("float")
    p = preset("lip-seal")
    vm = ValveMap.for_rig(p, choked=False)
    kw = dict(sample_time_s=p.sample_time, limits_kpa=vm.limits_kpa, **SEAL_NO_TRACK)
    tape = Tape(SelfTuningController(**kw))
    simulate_run(p, tape, vm, parse_reference("sine:30@0.5"), 20.0, seed=0)
    out = {}
    for precision in ("double", "float"):
        c = CSelfTuningController(precision=precision, **kw)
        c.start(tape.first)
        for r, y, ahead, m in tape.tape:
            c.observe(m)
            if ahead is not None:
                c.preview(ahead)
            c.step(r, y)
        out[precision] = (c.observed_coulomb_kpa, c.friction.up_kpa)
    assert out["double"][0] >= FO.MIN_KPA and out["double"][1] > 0.0
    assert out["float"] == pytest.approx(out["double"], rel=1e-3)
