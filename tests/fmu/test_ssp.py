"""Issue 25: `pneutune fmu export system`, the closed loop as an SSP 1.0 package.

- FMPy reads it with schema validation (SystemStructureDescription.xsd of SSP 1.0);
- its FMUs, wired as its connections say, in a sequential master (plant read, controller, plant: the order the
  FMUs' ModelStructure gives, the controller having direct feedthrough) reproduce `pneutune simulate --noise off`
  bit for bit;
- FMPy's own `simulate_ssp` runs it; it is a Jacobi master (every connection one step late, every connector
  starting at 0.0), so it runs another loop, measured here and in docs/fmu.md.
"""

from __future__ import annotations

import zipfile

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")

from fmpy.ssp.simulation import simulate_ssp  # noqa: E402
from fmpy.ssp.ssd import read_ssd  # noqa: E402

from pneutune.fmu import export_system  # noqa: E402
from pneutune.fmu.ssp import CONNECTIONS  # noqa: E402
from pneutune.reference import parse_reference  # noqa: E402
from pneutune.rig import AIRPEL  # noqa: E402

from ._master import cosimulate  # noqa: E402

TS = AIRPEL.sample_time
Y0 = AIRPEL.mid_stroke_mm


@pytest.fixture(scope="module")
def ssp(tmp_path_factory):
    return export_system(tmp_path_factory.mktemp("ssp"))


def test_fmpy_reads_the_ssp_with_schema_validation(ssp):
    ssd = read_ssd(str(ssp), validate=True)
    assert ssd.version == "1.0"
    assert [e.name for e in ssd.system.elements] == ["controller", "plant"]
    wired = {(c.startElement or "", c.startConnector, c.endElement, c.endConnector) for c in ssd.system.connections}
    assert wired == set(CONNECTIONS)
    with zipfile.ZipFile(ssp) as z:
        assert {"SystemStructure.ssd", "resources/plant.fmu", "resources/controller.fmu"} <= set(z.namelist())


def test_cli_export_system(tmp_path):
    from pneutune import cli

    assert cli.main(["fmu", "export", "system", "--out", str(tmp_path), "--cylinder", "lip-seal"]) == 0
    assert [p.name for p in tmp_path.iterdir()] == ["pneutune_system_lip_seal.ssp"]  # only the package
    assert cli.main(["fmu", "export", "system", "--out", str(tmp_path), "--fmi", "3"]) == 2


def test_the_ssp_loop_reproduces_pneutune_simulate_noise_off(ssp, tmp_path):
    """The SSP's own FMUs (the plant starting noise-free) in the loop its connections describe vs the CSV of
    `pneutune simulate --noise off`: bit for bit over 20 s (the issue's bound: 1e-9 mm)."""
    from pneutune import cli

    with zipfile.ZipFile(ssp) as z:
        z.extractall(tmp_path / "ssp")
    csv = tmp_path / "run.csv"
    assert cli.main(["simulate", "--noise", "off", "--duration", "20", "--out", str(csv)]) == 0
    run = np.genfromtxt(csv, delimiter=",", names=True)
    ref = parse_reference("step:10")
    res = tmp_path / "ssp" / "resources"
    co = cosimulate(res / "plant.fmu", res / "controller.fmu", lambda t: Y0 + ref(t), len(run), TS)
    assert np.abs(co["true_position_mm"] - run["true_position_mm"]).max() <= 1e-9
    for col in ("position_mm", "true_position_mm", "u_prime_kpa", "u1_volts", "u2_volts", "p1_kpa", "a1", "b2"):
        np.testing.assert_array_equal(co[col], run[col], err_msg=col)  # measured: bit for bit
    assert np.ptp(run["true_position_mm"]) > 5.0


def test_fmpy_simulate_ssp_runs_it_as_a_jacobi_master(ssp):
    """FMPy 0.3's simulate_ssp runs the package (every FMI call OK) but starts each connector at 0.0 and hands
    each output over after all the steps: the regulators get 0 V in the first step and every command arrives
    one sample late, so it is not `pneutune simulate`'s loop (docs/fmu.md, "FMPy")."""
    ref = parse_reference("step:10")
    res = simulate_ssp(
        str(ssp),
        stop_time=2.0,
        step_size=TS,
        input={"reference_mm": lambda t: Y0 + ref(t), "reference_ahead_mm": lambda t: Y0 + ref(t + 2 * TS)},
    )
    assert len(res) == int(np.ceil(2.0 / TS))
    assert np.isfinite(res["plant.true_position_mm"]).all()
    first_volts = res["plant.u1_volts"][0]  # the connector after the first step: the controller's first command
    assert first_volts > 1.0
    # the first step ran with both regulators at FMPy's start value 0 V: the load sank
    assert res["plant.true_position_mm"][0] < Y0 - 1.0
