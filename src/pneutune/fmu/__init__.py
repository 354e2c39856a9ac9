"""FMUs of pneutune (issue 16): the twin (plant) and the self-tuner (controller) as FMI 2.0 / 3.0
co-simulation FMUs in C, for Simulink, OpenModelica, Dymola, TwinCAT, FMPy or any FMI importer.

    from pneutune.fmu import export_fmu
    path = export_fmu("plant", "fmus", cylinder="airpel", fmi_version="2")

or ``pneutune fmu export plant --out fmus``; ``export_system`` / ``pneutune fmu export system`` packs both, as
FMI 2.0 FMUs, into an SSP 1.0 loop (issue 25). docs/fmu.md lists the variables and how they are verified.
"""

from pneutune.fmu.export import FMI_VERSIONS, KINDS, BuildError, export_fmu
from pneutune.fmu.ssp import export_system

__all__ = ["BuildError", "FMI_VERSIONS", "KINDS", "export_fmu", "export_system"]
