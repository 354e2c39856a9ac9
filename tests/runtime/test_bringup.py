"""The one bring-up (`pneutune.runtime.bringup`): the backend table, and a DAQ added as one class + one entry.

`LoopbackBackend` below is the whole of a new DAQ: a `Backend` with `from_spec`, registered in `BACKENDS` (here
by monkeypatch).  `pneutune run` reaches it with no other change: `prepare_run` and the CLI build it from the
--backend text, arm it only with --arm (it is hardware), pace it with the real clock, and log what it reads.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence

import numpy as np
import pytest

from pneutune.loop.clock import FakeClock, MonotonicClock
from pneutune.measurement import Measurement
from pneutune.rig import RigParams
from pneutune.runtime import bringup
from pneutune.runtime.config import RigConfig, load_rig_config
from pneutune.runtime.faults import FaultSpec
from pneutune.runtime.log import read_log, read_sidecar
from pneutune.runtime.rig_backend import Backend, measurement_from_volts
from pneutune.runtime.session import prepare_run


class LoopbackBackend(Backend):
    """A DAQ whose two DAC outputs are wired back to its pressure inputs through the regulators: the next read's
    p1 / p2 are the set-points last written, the force their net push on the piston.  The position integrates
    the push over the cap area about the configured balance, (p1 - p2 A2/A1 - balance) * `GAIN_MM_PER_KPA` per
    sample, so the loop closes."""

    hardware = True
    GAIN_MM_PER_KPA = 0.2  # with the paper's Kp 2.5 kPa/mm: the loop's pole at 1 - 0.5 (fast, no overshoot)

    def __init__(self, config: RigConfig, safe_volts: tuple[float, float], params: RigParams, period_s: float):
        super().__init__(config, safe_volts)
        self.params, self.period_s = params, period_s
        self.position_mm = params.mid_stroke_mm
        self.balance_kpa = params.nominal_balance_kpa
        self.held = self.safe_volts
        self.written: list[tuple[float, float]] = []
        self.reads = 0

    @classmethod
    def from_spec(
        cls,
        spec: str,
        config: RigConfig,
        params: RigParams,
        *,
        safe_volts: tuple[float, float],
        period_s: float,
        seed: int = 0,
        faults: Sequence[FaultSpec] = (),
        start_position_mm: float | None = None,
    ) -> LoopbackBackend:
        return cls(config, safe_volts, params, period_s)

    def describe(self) -> str:
        return "loopback"

    def _on_configure(self) -> None:  # a real DAQ connects and checks the device here
        self.reads = 0

    def _read(self) -> Measurement:
        reg = self.config.regulators.regulator()
        p1, p2 = (reg.setpoint_kpa(v) for v in self.held)
        if self.reads:  # the plant moves between samples
            lift_kpa = p1 - p2 * self.params.area_rod_mm2 / self.params.area_cap_mm2  # the push over A1
            step = (lift_kpa - self.balance_kpa) * self.GAIN_MM_PER_KPA
            self.position_mm = min(max(self.position_mm + step, 0.0), self.params.stroke_mm)
        force_n = (p1 * self.params.area_cap_mm2 - p2 * self.params.area_rod_mm2) * 1e-3  # kPa * mm^2 -> N
        values = {"position": self.position_mm, "p1": p1, "p2": p2, "force": force_n}
        volts = {role: self.config.sensors[role].transducer().to_volts(v) for role, v in values.items()}
        m = measurement_from_volts(volts, self.config, self.reads * self.period_s)
        self.reads += 1
        return m

    def _write(self, u1_volts: float, u2_volts: float) -> None:
        self.held = (u1_volts, u2_volts)
        self.written.append(self.held)


@pytest.fixture
def loopback(monkeypatch):
    """`LoopbackBackend` registered in the table as ``loopback`` for the test."""
    monkeypatch.setitem(bringup.BACKENDS, "loopback", LoopbackBackend)
    return LoopbackBackend


def test_the_table_holds_the_two_backends():
    from pneutune.runtime.backends import ModbusBackend, SimBackend

    assert bringup.BACKENDS == {"sim": SimBackend, "modbus": ModbusBackend}
    cfg = load_rig_config(None)
    assert bringup.backend_class("sim", cfg) is SimBackend
    assert bringup.backend_class(" modbus://127.0.0.1:5020 ", cfg) is ModbusBackend


@pytest.mark.parametrize(
    "spec,must",
    [
        ("foo", "--backend 'foo': expected sim or modbus://HOST:PORT"),
        ("simm", "--backend 'simm': expected sim or modbus://HOST:PORT (did you mean 'sim'?)"),
        ("SIM", "(did you mean 'sim'?)"),
        ("modbs://x", "(did you mean 'modbus'?)"),
        ("sim://x", "--backend 'sim://x': expected sim (the twin in process takes no address)"),
        ("modbus://127.0.0.1:99999", "the port must be a number in 1..65535"),
        ("modbus://127.0.0.1:5020/x", "expected modbus://HOST:PORT, e.g. modbus://127.0.0.1:5020"),
        ("modbus://", "expected modbus://HOST:PORT"),
    ],
)
def test_a_backend_the_table_does_not_hold_is_refused_naming_the_choices(spec, must):
    with pytest.raises(ValueError) as err:
        bringup.backend_class(spec, load_rig_config(None))
    assert must in str(err.value) and "\n" not in str(err.value)


def test_the_choices_name_a_registered_backend(loopback):
    with pytest.raises(ValueError, match=r"expected sim, modbus://HOST:PORT or loopback \(did you mean 'loopback'\?\)"):
        bringup.backend_class("lopback", load_rig_config(None))


def test_modbus_takes_the_toml_port_when_the_spec_has_none():
    import dataclasses

    from pneutune.runtime.backends import ModbusBackend

    cfg = load_rig_config(None)
    cfg = dataclasses.replace(cfg, daq=dataclasses.replace(cfg.daq, port=5021))
    be = bringup.bring_up("modbus://10.0.0.7", "airpel", cfg).backend((1.0, 1.0))
    assert isinstance(be, ModbusBackend) and (be.host, be.port) == ("10.0.0.7", 5021)
    assert be.describe() == "modbus://10.0.0.7:5021"


def test_the_bring_up_is_the_preset_with_the_tomls_overrides(tmp_path):
    toml = tmp_path / "rig.toml"
    toml.write_text("[rig]\nstroke_mm = 45.0\nsupply_kpa = 650.0\n[loop]\nsample_time_s = 0.02\n")
    up = bringup.bring_up("sim", "airpel", toml, ["nan:p1@1"])
    assert (up.params.stroke_mm, up.params.supply_kpa, up.period_s) == (45.0, 650.0, 0.02)
    assert [f.spec() for f in up.faults] == ["nan:p1@1"] and not up.hardware
    assert up.armed(False) and isinstance(up.clock(realtime=False), FakeClock)
    assert isinstance(up.clock(realtime=True), MonotonicClock)
    hw = bringup.bring_up("modbus://127.0.0.1:1", "airpel", toml)
    assert hw.hardware and not hw.armed(False) and hw.armed(True)
    assert isinstance(hw.clock(realtime=False), MonotonicClock)  # hardware runs in real time


def test_faults_are_refused_on_a_backend_that_does_not_inject_them(loopback):
    for spec in ("modbus://127.0.0.1:1", "loopback"):
        with pytest.raises(ValueError, match="--fault works with --backend sim"):
            bringup.bring_up(spec, "airpel", None, ["nan:p1@1"])


def test_twin_params_checks_the_options():
    base = bringup.rig_params("airpel", load_rig_config(None))
    assert bringup.twin_params(base, None, None) is base
    twin = bringup.twin_params(base, 6.0, 650.0)
    assert (twin.mass_kg, twin.supply_kpa, twin.stroke_mm) == (6.0, 650.0, base.stroke_mm)
    with pytest.raises(ValueError, match="--mass-kg 0 kg: must be > 0 kg"):
        bringup.twin_params(base, 0.0, None)
    with pytest.raises(ValueError, match="--supply-kpa"):
        bringup.twin_params(base, None, 1500.0)


def test_run_goes_through_a_registered_backend(loopback, tmp_path):
    """`prepare_run(backend="loopback")` builds the table's class; what the runner writes comes back at the
    next read and is logged: row k's pressures are the set-points of row k-1's regulator voltages."""
    log = tmp_path / "lb.csv"
    setup = prepare_run(
        controller="p", backend="loopback", reference="sine:3@0.5", duration_s=2.0, arm=True, clock=FakeClock(),
        log_path=log,
    )  # fmt: skip
    be = setup.backend
    assert isinstance(be, LoopbackBackend) and setup.armed
    res = setup.runner.run()
    setup.runner.logger.close()
    assert res.trip is None and res.samples == round(2.0 / setup.params.sample_time)
    rows = read_log(log)
    reg = setup.config.regulators.regulator()
    for k in range(1, len(rows["time_s"])):
        for p, u in (("p1_kpa", "u1_volts"), ("p2_kpa", "u2_volts")):
            assert rows[p][k] == pytest.approx(reg.setpoint_kpa(rows[u][k - 1]), abs=1e-6)
    # the loop closed through it: the load follows the sine about where it was first read
    r, y = rows["reference_mm"], rows["position_mm"]
    assert np.ptp(r) > 5.0 and np.sqrt(np.mean((r - y) ** 2)) < 0.5 * np.sqrt(np.mean((r - y[0]) ** 2))
    assert read_sidecar(log)["backend"] == "loopback"
    assert len(be.written) >= res.samples  # the safe voltages at activate, then one write per sample


def test_a_registered_hardware_backend_is_dry_without_arm(loopback):
    setup = prepare_run(controller="p", backend="loopback", reference="sine:3@0.5", duration_s=0.5, clock=FakeClock())
    res = setup.runner.run()
    assert not setup.armed and res.trip is None
    assert setup.backend.written == []  # a dry run never activates the outputs
    assert all(math.isclose(v, s) for v, s in zip(setup.backend.held, setup.backend.safe_volts, strict=True))


def test_the_cli_runs_a_registered_backend(loopback, tmp_path, capsys):
    """`pneutune run --backend loopback --arm`: one summary line naming the backend, exit 0."""
    from pneutune.cli import main

    log, cfg = tmp_path / "cli.csv", tmp_path / "patient.toml"
    cfg.write_text("[supervisor]\nwatchdog_timeout_s = 5.0\n")  # the subject is the table, not this host's stalls
    code = main(["run", "--backend", "loopback", "--arm", "--controller", "p", "--reference", "sine:3@0.5",
                 "--duration", "0.5", "--log", str(log), "--quiet", "--config", str(cfg)])  # fmt: skip
    out = capsys.readouterr()
    assert code in (0, None), out.err
    assert "samples (armed) on loopback" in out.out and log.exists()


def test_the_removed_shims_are_deprecated_aliases():
    import pneutune.loop.clock
    import pneutune.loop.runner
    import pneutune.runtime as rt

    with pytest.warns(DeprecationWarning, match="pneutune.runtime.runner is deprecated: use pneutune.loop.runner"):
        assert rt.runner is pneutune.loop.runner
    with pytest.warns(DeprecationWarning, match="use pneutune.loop.clock.probe_timing"):
        assert rt.probe_timing is pneutune.loop.clock.probe_timing
    with pytest.warns(DeprecationWarning):
        from pneutune.runtime import clock
    assert clock is pneutune.loop.clock
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the names the package exports itself are no aliases
        assert rt.Runner is pneutune.loop.runner.Runner and rt.FakeClock is pneutune.loop.clock.FakeClock
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        rt.nothing  # noqa: B018


def test_parse_backend_spec_is_deprecated_and_unchanged():
    from pneutune.runtime.backends import parse_backend_spec

    with pytest.warns(DeprecationWarning):
        assert parse_backend_spec("sim") == ("sim", None, None)
    with pytest.warns(DeprecationWarning):
        assert parse_backend_spec("modbus://h", 5020) == ("modbus", "h", 5020)


def test_the_removed_submodules_import_as_deprecated_aliases():
    """``import pneutune.runtime.supervisor`` / ``from pneutune.runtime.runner import Runner`` (dotted imports
    never ask the package's ``__getattr__``): the new module itself, after a DeprecationWarning naming it."""
    import subprocess
    import sys

    code = (
        "import warnings; warnings.simplefilter('error')\n"
        "import pneutune.loop.supervisor as L, pneutune.loop.runner as R\n"
        "for stmt in ('import pneutune.runtime.supervisor', 'from pneutune.runtime.runner import Runner'):\n"
        "    try:\n"
        "        exec(stmt)\n"
        "    except DeprecationWarning as e:\n"
        "        print(e)\n"
        "    else:\n"
        "        raise SystemExit('no warning: ' + stmt)\n"
        "warnings.simplefilter('ignore')\n"
        "import pneutune.runtime.supervisor as S\n"
        "from pneutune.runtime.runner import Runner\n"
        "assert S is L and S.__spec__.name == 'pneutune.loop.supervisor' and Runner is R.Runner\n"
        "from pneutune.runtime.config import SupervisorConfig\n"
        "assert SupervisorConfig is L.SupervisorConfig\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.splitlines() == [
        "pneutune.runtime.supervisor is deprecated: use pneutune.loop.supervisor",
        "pneutune.runtime.runner is deprecated: use pneutune.loop.runner",
    ]
