"""One controller factory, one name table (issue 13): a controller name means the same thing in `pneutune sweep`,
`pneutune simulate` (`make_controller`) and `pneutune run` (`runtime.session.build_controller`)."""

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
    """`simulate` and `run` take every controller of the table (issue 26), by the same names."""
    assert {k.value for k in ControllerKind} == set(factory.CONTROLLERS)


def test_every_alias_names_a_table_entry():
    assert set(factory.CONTROLLER_ALIASES.values()) <= set(factory.CONTROLLERS)
    assert not set(factory.CONTROLLER_ALIASES) & set(factory.CONTROLLERS)


def test_the_old_names_are_the_same_objects():
    from pneutune.experiments import runs
    from pneutune.runtime import session

    assert runs.IDENT_EXCITATION is factory.IDENT_EXCITATION
    assert session.CONTROLLER_ALIASES is factory.CONTROLLER_ALIASES
    assert session.canonical_controller is factory.canonical_controller
    assert set(session.CONTROLLERS) == {k.value for k in ControllerKind}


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
    from pneutune.runtime import session

    calls = []
    real = factory.build_controller

    def spy(name, params, vm, **kwargs):
        calls.append((name, params, sorted(kwargs)))
        return real(name, params, vm, **kwargs)

    monkeypatch.setattr(session, "factory_build", spy)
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
