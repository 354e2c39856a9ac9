"""One controller factory, one name table (issue 13): a controller name means the same thing in `pneutune sweep`,
`pneutune simulate` (`make_controller`) and `pneutune run` (`runtime.session.build_controller`)."""

import csv
import json
import math
from dataclasses import replace

import numpy as np
import pytest

from _c_core import require_library
from pneutune import factory
from pneutune.control import PAPER_POLES, PolePlacementController, SelfTuningController, ValveMap
from pneutune.factory import commissioning
from pneutune.ident import IntegratingModel
from pneutune.names import ControllerKind
from pneutune.rig import AIRPEL, LIP_SEAL, preset


def test_every_cli_name_is_a_table_name():
    """`simulate` and `run` take every controller of the table (issue 26), by the same names; the enum names the
    built-in ones (the commands read the table: a controller added to it needs no enum member, issue 24)."""
    assert {k.value for k in ControllerKind} <= set(factory.CONTROLLERS)  # the built-in ones (all, as shipped)
    from pneutune.experiments.cli import CONTROLLER_HELP, complete_controller
    from pneutune.runtime.cli import _complete_controller

    assert complete_controller("") == list(factory.CONTROLLERS) == _complete_controller("")
    assert complete_controller("self-tuning-p") == ["self-tuning-paper", "self-tuning-paper-c"]
    assert CONTROLLER_HELP.startswith(" | ".join(factory.CONTROLLERS) + " (aliases: proportional, pp, str, ")


def test_every_alias_names_a_table_entry():
    assert set(factory.CONTROLLER_ALIASES.values()) <= set(factory.CONTROLLERS)
    assert not set(factory.CONTROLLER_ALIASES) & set(factory.CONTROLLERS)


def test_the_old_names_are_the_same_objects():
    from pneutune.experiments import runs
    from pneutune.runtime import run_controller, session

    assert runs.IDENT_EXCITATION is factory.IDENT_EXCITATION
    assert session.CONTROLLER_ALIASES is factory.CONTROLLER_ALIASES
    assert session.canonical_controller is factory.canonical_controller
    assert session.CONTROLLERS is factory.RIG_CONTROLLERS and set(session.CONTROLLERS) == set(factory.CONTROLLERS)
    for name in run_controller.__all__:  # the rig's controller moved out of session.py (issue 24): same objects
        assert getattr(session, name) is getattr(run_controller, name)


def test_canonical_names_and_the_run_restriction():
    from pneutune.runtime.session import CONTROLLERS

    assert factory.canonical_controller(" PP ") == "pole-placement"
    assert factory.canonical_controller("Self_Tuning") == "self-tuning"
    assert factory.canonical_controller("pid") == "pid"  # the whole table by default
    assert factory.canonical_controller("pid", CONTROLLERS) == "pid"  # and `run` takes it too (issue 26)
    with pytest.raises(ValueError, match=r"--controller 'pid': not available here; choose p, pole-placement$"):
        factory.canonical_controller("pid", ("p", "pole-placement"))
    with pytest.raises(ValueError, match=r"aliases: proportional = p, .*paper = self-tuning-paper\)$"):
        factory.canonical_controller("nope", CONTROLLERS)


@pytest.mark.parametrize(
    "typed,hint",
    [
        ("selftuning", "(did you mean 'self-tuning'?)"),
        ("self-tunning-paper", "(did you mean 'self-tuning-paper'?)"),
        ("PID2", "(did you mean 'pid'?)"),
        ("propotional", "(did you mean 'proportional' = 'p'?)"),
    ],
)
def test_an_unknown_name_says_what_was_meant(typed, hint):
    """A typo is answered with the closest name of the table (difflib), or the alias it resembles."""
    with pytest.raises(ValueError) as err:
        factory.canonical_controller(typed)
    msg = str(err.value)
    assert msg.startswith(f"--controller {typed!r}: unknown controller {hint}; choose p, "), msg
    assert "\n" not in msg


def test_no_hint_for_a_name_like_none():
    with pytest.raises(ValueError) as err:
        factory.canonical_controller("xyzzy")
    assert "did you mean" not in str(err.value)


@pytest.mark.parametrize("cylinder", ["airpel", "lip-seal"])
@pytest.mark.parametrize("seed", [0, 1])
def test_make_controller_and_the_factory_identify_the_same_model(cylinder, seed):
    """`identify_preset` (the figures) and `factory.identified_model` (the table's pole placement) are one
    computation on the presets: the same numbers, bit for bit."""
    from pneutune.experiments.runs import identify_preset, make_controller

    model, _ = identify_preset(cylinder, seed=seed)
    assert factory.identified_model(preset(cylinder), seed) == model
    ctrl, params, vm = make_controller("pole-placement", cylinder, seed=seed)
    ref = PolePlacementController.from_model(model, PAPER_POLES, limits_kpa=vm.limits_kpa)
    assert np.array_equal(ctrl.F, ref.F) and np.array_equal(ctrl.G, ref.G)
    assert ctrl.balance_kpa == ref.balance_kpa and ctrl.limits_kpa == ref.limits_kpa


def test_a_given_model_is_used_as_is():
    """On a rig the twin is not the plant: a model given to pole placement is not replaced by an identification."""
    model = IntegratingModel(a1=-0.6, b2=0.05, d=-0.05 * 150.0, balance_kpa=150.0, residual_std=math.nan)
    vm = ValveMap.for_rig(AIRPEL)
    before = commissioning._identified.cache_info()
    ctrl = factory.build_controller("pole-placement", AIRPEL, vm, model=model, observer_poles=(0.5,))
    assert commissioning._identified.cache_info().misses == before.misses
    ref = PolePlacementController.from_model(model, PAPER_POLES, observer_poles=(0.5,), limits_kpa=vm.limits_kpa)
    assert np.array_equal(ctrl.F, ref.F) and np.array_equal(ctrl.G, ref.G) and ctrl.balance_kpa == 150.0


def test_self_tuner_overrides():
    vm = ValveMap.for_rig(LIP_SEAL)
    ctrl = factory.build_controller("self-tuning", LIP_SEAL, vm, sample_time_s=0.02, balance0_kpa=140.0)
    assert ctrl.config.sample_time_s == 0.02 and ctrl.estimate[2] == 140.0
    assert factory.build_controller("self-tuning", LIP_SEAL, vm).config.sample_time_s == LIP_SEAL.sample_time
    paper = factory.build_controller("self-tuning-paper", LIP_SEAL, vm, a1_0=-0.3, b2_0=0.02, balance0_kpa=100.0)
    assert paper.estimate == pytest.approx((-0.3, 0.02, 100.0))


def test_the_runtime_builds_through_the_factory(monkeypatch):
    from pneutune.runtime import run_controller, session

    calls = []
    real = factory.build_controller

    def spy(name, params, vm, **kwargs):
        calls.append((name, params, sorted(kwargs)))
        return real(name, params, vm, **kwargs)

    monkeypatch.setattr(run_controller, "factory_build", spy)
    params = replace(AIRPEL, stroke_mm=90.0)
    vm = ValveMap.for_rig(params, choked=False)
    for kind in ("p", "pp", "str", "paper"):
        session.build_controller(kind, vm, 170.0, 0.03, params=params)
    assert [c[0] for c in calls] == ["p", "pole-placement", "self-tuning", "self-tuning-paper"]
    assert all(c[1] is params for c in calls)
    assert calls[1][2] == ["model", "poles"] and calls[2][2] == ["balance0_kpa", "sample_time_s"]
    ctrl, desc = session.build_controller("str", vm, 170.0, 0.03)  # params default: the Airpel preset
    assert isinstance(ctrl, SelfTuningController) and ctrl.config.sample_time_s == 0.03 and "170.0 kPa" in desc


@pytest.mark.parametrize("kind", ["self-tuning", "self-tuning-paper"])
def test_impl_c_builds_the_c_port_with_the_same_trace(kind):
    require_library()
    from pneutune.embedded import CSelfTuningController
    from pneutune.experiments.runs import make_controller, simulate_run
    from pneutune.reference import parse_reference

    c, params, vm = make_controller(kind, "airpel", impl="c")
    py, _, _ = make_controller(kind, "airpel")
    assert isinstance(c, CSelfTuningController) and isinstance(py, SelfTuningController)
    ref = parse_reference("step:10")
    tc, tp = simulate_run(params, c, vm, ref, 4.0), simulate_run(params, py, vm, ref, 4.0)
    assert np.array_equal(tc["u_prime_kpa"], tp["u_prime_kpa"])


def test_make_controller_reaches_every_table_name():
    from pneutune.experiments.runs import make_controller

    for name in ("pid", "pole-placement-commissioned"):
        ctrl, params, vm = make_controller(name, "airpel", seed=1)
        assert vm.limits_kpa[0] <= ctrl.step(params.mid_stroke_mm + 1.0, params.mid_stroke_mm) <= vm.limits_kpa[1]
    with pytest.raises(ValueError, match=r"unknown controller 'pi' \(did you mean 'pid'\?\); choose from p, "):
        make_controller("pi", "airpel")


# --- one table for every command (issue 24) ---------------------------------------------------------------------


#: The table's self-tuners, in its order: the Python ones, then their C ports (the C loop runs them all, the
#: controller FMU packs each one's configuration).
SELF_TUNERS = (
    "self-tuning",
    "self-tuning-seal",
    "self-tuning-paper",
    "self-tuning-c",
    "self-tuning-seal-c",
    "self-tuning-paper-c",
)


def test_the_table_says_what_every_command_needs():
    """C ports name entries that run in the C loop; the fixed designs need a model; every entry runs on a rig."""
    for entry in factory.CONTROLLERS.values():
        if entry.c_port is not None:
            assert factory.CONTROLLERS[entry.c_port].c_loop and factory.CONTROLLERS[entry.c_port].c_port is None
        assert entry.run in factory.RIG_RECIPES
        assert entry.needs_model is entry.identifies
    assert factory.c_port_of("self-tuning") == "self-tuning-c" and factory.c_port_of("pid") == "pid"
    assert tuple(factory.C_LOOP_CONTROLLERS) == ("p", "pole-placement", *SELF_TUNERS)
    assert set(factory.RIG_CONTROLLERS) == set(factory.CONTROLLERS)
    with pytest.raises(ValueError, match=r"ControllerEntry.run = 'rig': choose one of plant, p, "):
        factory.ControllerEntry(lambda p, vm: None, "x", run="rig")


def test_the_old_lists_are_table_reads():
    from pneutune.experiments.runs import C_PORTS
    from pneutune.sweep import engine

    assert C_PORTS == {
        "self-tuning": "self-tuning-c",
        "self-tuning-seal": "self-tuning-seal-c",
        "self-tuning-paper": "self-tuning-paper-c",
    }
    assert set(engine.C_LOOP_ONLY) == {*SELF_TUNERS, "p"}


def test_the_fmu_holds_the_configurations_the_table_names():
    """`pneutune fmu export controller` (floor 5, below the table) packs the configurations the table's `fmu`
    names: the default self-tuner, the paper's and the sealed cylinder's, for the Python and the C entries alike."""
    require_library()
    from pneutune.fmu.export import _str_configs_header

    vm = ValveMap.for_rig(AIRPEL)
    _, packed = _str_configs_header(AIRPEL, vm)
    assert {e.fmu for e in factory.CONTROLLERS.values() if e.fmu} == set(packed)
    assert tuple(factory.FMU_CONTROLLERS) == SELF_TUNERS


def test_an_unknown_name_is_refused_by_the_run_never_built_as_a_self_tuner():
    from pneutune.runtime import session

    vm = ValveMap.for_rig(AIRPEL)
    with pytest.raises(ValueError) as err:
        session.build_controller("self-tuning-fast", vm, 170.0, 0.0365)
    msg = str(err.value)
    assert msg.startswith("--controller 'self-tuning-fast': unknown controller (did you mean 'self-tuning") and (
        "\n" not in msg
    )
    with pytest.raises(ValueError, match=r"unknown controller 'nope'"):
        factory.controller_entry("nope")


def test_a_controller_off_the_rig_is_refused_by_run(monkeypatch):
    """An entry with ``run=None`` is not built on a rig: refused by name, in one line."""
    from pneutune.runtime import session

    monkeypatch.setitem(factory.CONTROLLERS, "sim-only", factory.ControllerEntry(_build_toy, "twin only", run=None))
    assert "sim-only" not in factory.RIG_CONTROLLERS and "sim-only" not in session.CONTROLLERS
    with pytest.raises(ValueError, match=r"^--controller 'sim-only': not available here; choose p, "):
        session.build_controller("sim-only", ValveMap.for_rig(AIRPEL), 170.0, 0.0365)


def test_simulate_and_run_take_pid(tmp_path, capsys):
    """`pneutune simulate --controller pid` and `pneutune run --controller pid` (sim backend) work (issue 24)."""
    from pneutune import cli

    sim = tmp_path / "sim.csv"
    assert cli.main(["simulate", "--controller", "pid", "--duration", "3", "--out", str(sim)]) == 0
    log = tmp_path / "run.csv"
    argv = ["run", "--controller", "pid", "--backend", "sim", "--fast", "--duration", "3", "--log", str(log)]
    assert cli.main(argv) == 0
    capsys.readouterr()
    meta = json.loads(log.with_suffix(".json").read_text())
    assert meta["controller"] == "pid" and "designed once on the paper's model" in meta["controller_description"]
    for path in (sim, log):
        rows = list(csv.DictReader(path.open()))
        ref, pos = (np.array([float(r[k]) for r in rows[-10:]]) for k in ("reference_mm", "position_mm"))
        assert np.all(np.abs(pos - ref) < 1.5), (path, pos - ref)  # the PID holds the step's target


def test_the_rig_pid_is_the_fixed_design_on_the_rig_model():
    """On a rig `pid` is `fixed_controller` on the rig's model at the loop's period (not a twin's fit)."""
    from pneutune.control.baselines import fixed_controller
    from pneutune.runtime import session

    vm = ValveMap.for_rig(AIRPEL)
    ctrl, desc = session.build_controller("pid", vm, 170.0, 0.02, params=AIRPEL)
    model = IntegratingModel(
        a1=-0.75, b2=0.0591, d=-0.0591 * 170.0, balance_kpa=170.0, residual_std=math.nan, sample_time=0.02
    )
    ref = fixed_controller(model, "pid", sample_time_s=0.02, limits_kpa=vm.limits_kpa)
    assert (ctrl.kp, ctrl.ti_s, ctrl.td_s, ctrl.setpoint_weight, ctrl.balance_kpa) == (
        ref.kp,
        ref.ti_s,
        ref.td_s,
        ref.setpoint_weight,
        ref.balance_kpa,
    )
    assert desc.startswith("pid designed once on the paper's model, eqs. (5)-(6) (a1 = -0.750")


class _Toy:
    """A controller a user adds: u' = balance + k (r - y), clipped; with a sample counter to see it ran."""

    def __init__(self, balance_kpa: float, limits_kpa: tuple[float, float], k: float, sample_time_s: float) -> None:
        self.balance_kpa, self.limits_kpa, self.k, self.sample_time_s = balance_kpa, limits_kpa, k, sample_time_s
        self.steps = 0

    def reset(self) -> None:
        self.steps = 0

    def step(self, reference_mm: float, position_mm: float) -> float:
        self.steps += 1
        lo, hi = self.limits_kpa
        return min(hi, max(lo, self.balance_kpa + self.k * (reference_mm - position_mm)))


def _build_toy(params, vm, *, k: float = 2.0):
    return _Toy(params.nominal_balance_kpa, vm.limits_kpa, k, params.sample_time)


def test_a_new_controller_is_its_module_and_one_table_entry(monkeypatch, tmp_path, capsys):
    """ARCHITECTURE.md's steps to add a controller: its module (here `_Toy`), one entry of the table, a test —
    and it runs from `simulate`, `run` (sim backend) and a sweep, with nothing else edited (issue 24)."""
    from pneutune import cli
    from pneutune.runtime.session import prepare_run
    from pneutune.sweep import parse_spec
    from pneutune.sweep.worker import run_one

    monkeypatch.setitem(factory.CONTROLLERS, "toy", factory.ControllerEntry(_build_toy, "a toy P law about M g / A1"))
    # simulate: the CLI in this process (the table as patched)
    out = tmp_path / "toy.csv"
    assert cli.main(["simulate", "--controller", "toy", "--duration", "2", "--out", str(out)]) == 0
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == round(2.0 / AIRPEL.sample_time) and float(rows[-1]["u_prime_kpa"]) != 0.0
    # its --impl c is refused by the table, naming the controllers that have a C port
    capsys.readouterr()
    assert cli.main(["simulate", "--controller", "toy", "--impl", "c", "--duration", "2", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("pneutune: --impl c: --controller toy has no C port (p, pole-placement, self-tuning,"), err
    assert "\n" not in err
    # run on the sim backend, at a loop period other than the preset's: the builder gets the rig's plant at it
    setup = prepare_run(controller="toy", backend="sim", realtime=False, duration_s=2.0, sample_time_s=0.02)
    assert isinstance(setup.controller, _Toy) and setup.controller.sample_time_s == 0.02
    assert setup.meta["controller_description"] == "toy: a toy P law about M g / A1"
    assert setup.runner.run().ok and setup.controller.steps == 100
    # a one-row sweep: the spec checked against the table, the row computed by the worker (in this process)
    spec = parse_spec(
        '[sweep]\nruns = 1\nseed = 3\nduration_s = 2.0\nsettle_s = 0.5\n[plant]\ncylinder = "airpel"\n'
        '[reference]\ndefault = "square:5@0.5"\n[[controllers]]\nname = "toy"\nargs = { k = 1.5 }\n'
    )
    row = run_one(spec.data, 0, 0)
    assert row["controller"] == "toy" and row["error"] is None and math.isfinite(row["rms_error_mm"])
