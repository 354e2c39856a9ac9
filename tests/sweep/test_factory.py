"""The controller name table: every entry builds a working controller for a sampled plant."""

from dataclasses import replace

import pytest

from _c_core import require_library
from pneutune import factory
from pneutune.control import ValveMap
from pneutune.rig import AIRPEL, LIP_SEAL


@pytest.mark.parametrize("name", sorted(factory.CONTROLLERS))
def test_every_entry_builds_and_steps(name):
    if name.endswith("-c"):
        require_library()
    params = replace(AIRPEL, mass_kg=6.0, supply_kpa=600.0)
    vm = ValveMap.for_rig(params, choked=False)
    ctrl = factory.build_controller(name, params, vm)
    u = ctrl.step(params.mid_stroke_mm + 1.0, params.mid_stroke_mm)
    assert vm.limits_kpa[0] <= u <= vm.limits_kpa[1]
    assert factory.CONTROLLERS[name].doc
    if name.endswith("-c"):  # the same controller as the Python entry, sample for sample
        py = factory.build_controller(name.removesuffix("-c"), params, vm)
        assert py.step(params.mid_stroke_mm + 1.0, params.mid_stroke_mm) == u


def test_unknown_name_lists_the_choices():
    with pytest.raises(ValueError, match=r"unknown controller 'pi' \(did you mean 'pid'\?\); choose from p, "):
        factory.build_controller("pi", AIRPEL, ValveMap.for_rig(AIRPEL))


def test_commissioning_works_where_no_peq_keeps_the_regulators_choked():
    heavy = replace(LIP_SEAL, mass_kg=11.0, supply_kpa=400.0)
    with pytest.raises(ValueError):
        ValveMap.for_rig(heavy)  # the paper's choked map cannot hold this load
    model = factory.identified_model(heavy)
    assert model.balance_kpa == pytest.approx(heavy.nominal_balance_kpa, rel=0.1)
    assert factory.identified_model(heavy) is model  # cached per plant
