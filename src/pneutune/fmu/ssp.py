"""`pneutune fmu export system`: the closed loop as an SSP 1.0 package (Modelica Association, System Structure
and Parameterization 1.0, 2019): ``SystemStructure.ssd`` and the plant and controller FMUs (FMI 2.0
co-simulation) in ``resources/``, connected as `pneutune simulate` connects the twin and the controller.

The system has two inputs, ``reference_mm`` and ``reference_ahead_mm`` (the reference ``preview_samples``
samples ahead, issue 21's preview), which the master drives; the plant's sensor noise is off (its ``noise``
parameter starts false) so a run compares with ``pneutune simulate --noise off``. docs/fmu.md says how FMPy,
OMSimulator and Simulink run it, and what each master's step order gives.
"""

from __future__ import annotations

import os
import tempfile
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

from pneutune.fmu.export import export_fmu

SSD_NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
}

#: (start element, start connector, end element, end connector); "" is the system itself. The controller reads
#: the plant's position and chamber pressures and drives its two regulators, as the loop of pneutune.loop does.
CONNECTIONS = (
    ("", "reference_mm", "controller", "reference_mm"),
    ("", "reference_ahead_mm", "controller", "reference_ahead_mm"),
    ("plant", "position_mm", "controller", "position_mm"),
    ("plant", "p1_kpa", "controller", "p1_kpa"),
    ("plant", "p2_kpa", "controller", "p2_kpa"),
    ("controller", "u1_volts", "plant", "u1_volts"),
    ("controller", "u2_volts", "plant", "u2_volts"),
)

#: The connectors of each component: the connected ones and the outputs a user plots.
CONNECTORS = {
    "controller": (
        ("reference_mm", "input", "mm"),
        ("reference_ahead_mm", "input", "mm"),
        ("position_mm", "input", "mm"),
        ("p1_kpa", "input", "kPa_gauge"),
        ("p2_kpa", "input", "kPa_gauge"),
        ("u_prime_kpa", "output", "kPa"),
        ("u1_volts", "output", "V"),
        ("u2_volts", "output", "V"),
        ("a1", "output", None),
        ("b2", "output", None),
        ("balance_kpa", "output", "kPa"),
    ),
    "plant": (
        ("u1_volts", "input", "V"),
        ("u2_volts", "input", "V"),
        ("position_mm", "output", "mm"),
        ("p1_kpa", "output", "kPa_gauge"),
        ("p2_kpa", "output", "kPa_gauge"),
        ("true_position_mm", "output", "mm"),
    ),
}

#: SSP units (ssc:BaseUnit, as the FMUs declare them): value_SI = factor * value + offset.
SSP_UNITS = {
    "mm": 'm="1" factor="0.001"',
    "V": 'kg="1" m="2" s="-3" A="-1"',
    "kPa": 'kg="1" m="-1" s="-2" factor="1000.0"',
    "kPa_gauge": 'kg="1" m="-1" s="-2" factor="1000.0" offset="101325.0"',
}


def _connector(name: str, kind: str, unit: str | None) -> str:
    u = f" unit={quoteattr(unit)}" if unit else ""
    return f'          <ssd:Connector name="{name}" kind="{kind}"><ssc:Real{u}/></ssd:Connector>'


def system_structure(name: str, description: str, stop_time_s: float) -> str:
    """SystemStructure.ssd (SSP 1.0) of the loop; the FMUs at resources/controller.fmu and resources/plant.fmu."""
    x = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<ssd:SystemStructureDescription xmlns:ssd="{SSD_NS["ssd"]}" xmlns:ssc="{SSD_NS["ssc"]}" version="1.0" '
        f'name={quoteattr(name)} generationTool="pneutune">',
        f'  <ssd:System name="loop" description={quoteattr(description)}>',
        "    <ssd:Connectors>",
        '      <ssd:Connector name="reference_mm" kind="input"><ssc:Real unit="mm"/></ssd:Connector>',
        '      <ssd:Connector name="reference_ahead_mm" kind="input"><ssc:Real unit="mm"/></ssd:Connector>',
        "    </ssd:Connectors>",
        "    <ssd:Elements>",
    ]
    for comp in ("controller", "plant"):  # the controller first: a sequential master reads it after the plant
        x.append(
            f'      <ssd:Component name="{comp}" source="resources/{comp}.fmu" type="application/x-fmu-sharedlibrary">'
        )
        x.append("        <ssd:Connectors>")
        x += [_connector(*c) for c in CONNECTORS[comp]]
        x.append("        </ssd:Connectors>")
        x.append("      </ssd:Component>")
    x += ["    </ssd:Elements>", "    <ssd:Connections>"]
    for se, sc, ee, ec in CONNECTIONS:
        start = f'startElement="{se}" ' if se else ""
        x.append(f'      <ssd:Connection {start}startConnector="{sc}" endElement="{ee}" endConnector="{ec}"/>')
    x += ["    </ssd:Connections>", "  </ssd:System>", "  <ssd:Units>"]
    for unit, base in SSP_UNITS.items():
        x.append(f'    <ssc:Unit name="{unit}"><ssc:BaseUnit {base}/></ssc:Unit>')
    x += [
        "  </ssd:Units>",
        f'  <ssd:DefaultExperiment startTime="0.0" stopTime="{stop_time_s!r}"/>',
        "</ssd:SystemStructureDescription>",
        "",
    ]
    return "\n".join(x)


def export_system(out_dir, *, cylinder: str = "airpel", cc: str | None = None, stop_time_s: float = 20.0) -> Path:
    """Build ``pneutune_system_<cylinder>.ssp`` in `out_dir`: the plant (noise off) and the default self-tuner
    as FMI 2.0 co-simulation FMUs, connected; its path. Only the .ssp is written (the system's plant starts
    noise-free, so it must not replace a plant FMU exported beside it)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    ident = cylinder.replace("-", "_")
    with tempfile.TemporaryDirectory(prefix="pneutune-ssp-") as tmp:
        return _pack(out_dir, Path(tmp), ident, cylinder, cc, stop_time_s)


def _pack(out_dir: Path, tmp: Path, ident: str, cylinder: str, cc: str | None, stop_time_s: float) -> Path:
    plant = export_fmu("plant", tmp, cylinder=cylinder, fmi_version="2", cc=cc, starts={"noise": False})
    ctrl = export_fmu("controller", tmp, cylinder=cylinder, fmi_version="2", cc=cc)
    ssd = system_structure(
        f"pneutune_system_{ident}",
        f"pneutune closed loop, {cylinder} cylinder: the physics twin (sensor noise off) under the default "
        "self-tuning controller; drive reference_mm and reference_ahead_mm",
        stop_time_s,
    )
    path = out_dir / f"pneutune_system_{ident}.ssp"
    fd, part = tempfile.mkstemp(prefix=path.name, suffix=".part", dir=out_dir)
    os.close(fd)
    try:
        with zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("SystemStructure.ssd", ssd)
            z.write(ctrl, "resources/controller.fmu")
            z.write(plant, "resources/plant.fmu")
        os.replace(part, path)
    finally:
        Path(part).unlink(missing_ok=True)
    return path
