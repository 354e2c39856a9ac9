"""The experiments' registry (issue 24): every entry a plain import the floor test sees, the sweep room's study
registered from above, and the removed shim's names reachable as deprecated aliases."""

import subprocess
import sys
import warnings

import pytest

import pneutune.experiments as ex
from pneutune import factory


def test_the_report_order_and_the_envelope_registered_by_the_sweep_room():
    import pneutune.sweep  # noqa: F401 - registers the envelope study

    assert list(ex.EXPERIMENTS) == [
        "fig05",
        "fig07",
        "fig09_12",
        "fig13_14",
        "fig15_16",
        "session_change",
        "design_margin",
        "controllers",
        "envelope",
    ]
    assert ex.BACKGROUND == {"envelope"}


def test_importing_the_experiments_loads_no_experiment_and_no_sweep():
    code = (
        "import sys, pneutune.experiments as ex; "
        "print(sorted(m for m in sys.modules if m.startswith(('pneutune.experiments.', 'pneutune.sweep'))))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "['pneutune.experiments.base']"


def test_an_unknown_experiment_is_refused_by_name():
    with pytest.raises(ValueError, match="unknown experiment 'fig99'; choose from fig05, fig07"):
        ex.run_experiment("fig99")


def test_register_experiment_appends_and_replaces(monkeypatch):
    monkeypatch.setattr(ex, "EXPERIMENTS", dict(ex.EXPERIMENTS))
    monkeypatch.setattr(ex, "BACKGROUND", set(ex.BACKGROUND))
    ex.register_experiment("mine", lambda ctx: ("ran", ctx.seed), background=True)
    assert list(ex.EXPERIMENTS)[-1] == "mine" and "mine" in ex.BACKGROUND
    assert ex.run_experiment("mine", ex.Context(seed=3)) == ("ran", 3)
    ex.register_experiment("mine", lambda ctx: "again")
    assert ex.run_experiment("mine") == "again" and "mine" not in ex.BACKGROUND


@pytest.mark.parametrize(
    "name", ["IDENT_EXCITATION", "commission_fixed", "identification_excitation", "identify_plant"]
)
def test_the_removed_baselines_shim_names_are_deprecated_aliases(name):
    with pytest.warns(DeprecationWarning, match=f"pneutune.experiments.{name} .*pneutune.factory"):
        value = getattr(ex, name)
    assert value is getattr(factory, name)


def test_other_names_are_still_attribute_errors_and_submodules_import():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(AttributeError, match="no attribute 'nope'"):
            _ = ex.nope
        from pneutune.experiments import fig05

    assert callable(fig05.run)
    with pytest.raises(ModuleNotFoundError):
        import pneutune.experiments.baselines  # noqa: F401
