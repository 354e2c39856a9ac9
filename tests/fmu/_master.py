"""A fixed-step co-simulation master over FMPy's FMI 2 / FMI 3 slave classes (Gauss-Seidel, controller first)."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave


class Slave:
    """One instantiated co-simulation FMU with values by name."""

    def __init__(self, path, start_values: dict | None = None, name: str = "instance", guid: str | None = None):
        self.md = read_model_description(path)
        self._own = not Path(path).is_dir()  # an .fmu is extracted to a scratch directory; a directory is used
        self.dir = str(extract(path, unzipdir=tempfile.mkdtemp(prefix="pneutune-fmpy-"))) if self._own else str(path)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.v3 = self.md.fmiVersion.startswith("3")
        cls = FMU3Slave if self.v3 else FMU2Slave
        token = guid or (self.md.guid if not self.v3 else self.md.instantiationToken)
        self.fmu = cls(
            guid=token, unzipDirectory=self.dir, modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name
        )
        self.fmu.instantiate()
        if not self.v3:
            self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode(startTime=0.0) if self.v3 else self.fmu.enterInitializationMode()
        for k, value in (start_values or {}).items():
            self.set(k, value)
        self.fmu.exitInitializationMode()
        self.time = 0.0

    def _kind(self, name):
        v = self.vars[name]
        return v.type, [v.valueReference]

    def get(self, name):
        t, vr = self._kind(name)
        if t in ("Real", "Float64"):
            return (self.fmu.getFloat64 if self.v3 else self.fmu.getReal)(vr)[0]
        if t in ("Integer", "Int32"):
            return (self.fmu.getInt32 if self.v3 else self.fmu.getInteger)(vr)[0]
        return bool(self.fmu.getBoolean(vr)[0])

    def set(self, name, value):
        t, vr = self._kind(name)
        if t in ("Real", "Float64"):
            (self.fmu.setFloat64 if self.v3 else self.fmu.setReal)(vr, [float(value)])
        elif t in ("Integer", "Int32"):
            (self.fmu.setInt32 if self.v3 else self.fmu.setInteger)(vr, [int(value)])
        else:
            self.fmu.setBoolean(vr, [bool(value)])

    def step(self, h):
        self.fmu.doStep(currentCommunicationPoint=self.time, communicationStepSize=h)
        self.time += h

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()
        if self._own:
            shutil.rmtree(self.dir, ignore_errors=True)


def cosimulate(plant_path, controller_path, reference, n, ts, plant_start=None, controller_start=None):
    """n samples of plant + controller: read the plant, the controller's command for (r, y), hold it one step.

    Returns a dict of arrays: time_s, reference_mm, position_mm, u_prime_kpa, u1_volts, u2_volts,
    true_position_mm, p1_kpa, p2_kpa, a1, b2, balance_kpa.
    """
    plant = Slave(plant_path, plant_start, "plant")
    ctrl = Slave(controller_path, controller_start, "controller")
    cols = {
        c: np.empty(n)
        for c in (
            "time_s",
            "reference_mm",
            "position_mm",
            "u_prime_kpa",
            "u1_volts",
            "u2_volts",
            "true_position_mm",
            "p1_kpa",
            "p2_kpa",
            "a1",
            "b2",
            "balance_kpa",
        )
    }
    h = ctrl.get("preview_samples") if "preview_samples" in ctrl.vars else 0
    lead = ctrl.get("lead_samples") if "lead_samples" in ctrl.vars else 0  # issue 22: slow tracking by pulses
    try:
        for k in range(n):
            t = k * ts
            r = reference(t)
            y = plant.get("position_mm")
            ctrl.set("reference_mm", r)
            ctrl.set("position_mm", y)
            if "p1_kpa" in ctrl.vars:  # issue 21: the chambers (the bumpless start) and the reference ahead
                ctrl.set("p1_kpa", plant.get("p1_kpa"))
                ctrl.set("p2_kpa", plant.get("p2_kpa"))
            if h:
                ctrl.set("reference_ahead_mm", reference(t + h * ts))
            if lead:
                ctrl.set("reference_lead_mm", reference(t + lead * ts))
            u, v1, v2 = ctrl.get("u_prime_kpa"), ctrl.get("u1_volts"), ctrl.get("u2_volts")
            row = dict(
                time_s=t,
                reference_mm=r,
                position_mm=y,
                u_prime_kpa=u,
                u1_volts=v1,
                u2_volts=v2,
                true_position_mm=plant.get("true_position_mm"),
                p1_kpa=plant.get("p1_kpa"),
                p2_kpa=plant.get("p2_kpa"),
                a1=ctrl.get("a1"),
                b2=ctrl.get("b2"),
                balance_kpa=ctrl.get("balance_kpa"),
            )
            for c, value in row.items():
                cols[c][k] = value
            plant.set("u1_volts", v1)
            plant.set("u2_volts", v2)
            ctrl.step(ts)
            plant.step(ts)
    finally:
        plant.close()
        ctrl.close()
    return cols
