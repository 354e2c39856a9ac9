"""Issue 25: the FMUs against the FMI 2.0.4 / 3.0 rules an independent master checks, called through FMPy's
low-level FMU2Slave / FMU3Slave (each FMI call's status seen, each log message captured).

- the InitialUnknowns read in Initialization Mode equal those after its exit (also after a parameter changed);
- the state machine: every getter and setter type, doStep and terminate, in every state (Instantiated,
  Initialization Mode, Step, Step Failed, Terminated, Error): the allowed calls return OK, the others Error with a
  logged reason that names the function;
- the controller's step sizes Ts/2, Ts and 3 Ts: the same samples on the Ts grid, bit for bit;
- NaN and inf inputs refused with Error naming the variable, the Error state kept with its reason; reset;
- two instances of one binary in one process; bad parameters each named with the value; the declarations
  (LogCategories, min/max, kPa_gauge, fixedInternalStepSize, the usage page) and the noise switch.
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")

from fmpy import calloc, extract, free, read_model_description  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import (  # noqa: E402
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.fmi3 import FMU3Slave, fmi3LogMessageCallback  # noqa: E402

from pneutune.fmu import export_fmu  # noqa: E402
from pneutune.rig import AIRPEL  # noqa: E402

TS = AIRPEL.sample_time
OK, DISCARD, ERROR = 0, 2, 3


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    out = tmp_path_factory.mktemp("fmus25")
    return {(k, f): export_fmu(k, out, fmi_version=f) for k in ("plant", "controller") for f in ("2", "3")}


class Raw:
    """One instance, every call's status returned (0 OK, 2 Discard, 3 Error) and every log message kept."""

    def __init__(self, path, name="raw"):
        self.md = read_model_description(str(path))
        self.v3 = self.md.fmiVersion.startswith("3")
        self.dir = str(extract(str(path), unzipdir=tempfile.mkdtemp(prefix="pneutune-fmi25-")))
        self.var = {v.name: v for v in self.md.modelVariables}
        self.log: list[tuple[int, str, str]] = []
        token = self.md.instantiationToken if self.v3 else self.md.guid
        ident = self.md.coSimulation.modelIdentifier
        if self.v3:
            self.fmu = FMU3Slave(guid=token, unzipDirectory=self.dir, modelIdentifier=ident, instanceName=name)
            self._cb = fmi3LogMessageCallback(self._log3)
            self.fmu.instantiate(logMessage=self._log3)
        else:
            self.fmu = FMU2Slave(guid=token, unzipDirectory=self.dir, modelIdentifier=ident, instanceName=name)
            cb = fmi2CallbackFunctions()
            cb.logger = fmi2CallbackLoggerTYPE(self._log2)
            cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            # no fmpy.logging.addLoggerProxy: it keeps one logger for the process (a freed one crashes the next
            # FMU); the FMU passes its message as the format, '%' doubled, which a ctypes callback reads as is
            self._cb = cb
            self.fmu.instantiate(callbacks=cb)
        self.time = 0.0

    def _log2(self, env, name, status, category, message):
        self.log.append((status, category.decode(), message.decode().replace("%%", "%")))

    def _log3(self, env, status, category, message):
        self.log.append((status, category.decode(), message.decode()))

    @staticmethod
    def status(fn, *args):
        try:
            fn(*args)
        except FMICallException as e:
            return e.status
        return OK

    # the calls
    def setup(self):
        """Instantiated -> Initialization Mode."""
        if self.v3:
            return self.status(self.fmu.enterInitializationMode, None, 0.0)
        s = self.status(self.fmu.setupExperiment, None, 0.0)
        return s or self.status(self.fmu.enterInitializationMode)

    def exit_init(self):
        return self.status(self.fmu.exitInitializationMode)

    def start(self, **params):
        assert self.setup() == OK
        for k, v in params.items():
            assert self.set(k, v) == OK, k
        assert self.exit_init() == OK, self.log

    def _fns(self, t):
        f = self.fmu
        if t in ("Real", "Float64"):
            return (f.getFloat64, f.setFloat64) if self.v3 else (f.getReal, f.setReal)
        if t in ("Integer", "Int32"):
            return (f.getInt32, f.setInt32) if self.v3 else (f.getInteger, f.setInteger)
        return f.getBoolean, f.setBoolean

    def get(self, name):
        """(status, value)."""
        v = self.var[name]
        out = []
        s = self.status(lambda: out.append(self._fns(v.type)[0]([v.valueReference])[0]))
        return s, (out[0] if out else None)

    def value(self, name):
        s, x = self.get(name)
        assert s == OK, (name, self.log[-1:])
        return x

    def set(self, name, value):
        v = self.var[name]
        t = v.type
        cast = float if t in ("Real", "Float64") else int if t in ("Integer", "Int32") else bool
        return self.status(self._fns(t)[1], [v.valueReference], [cast(value)])

    def step(self, h):
        s = self.status(self.fmu.doStep, self.time, h)
        if s == OK:
            self.time += h
        return s

    def terminate(self):
        return self.status(self.fmu.terminate)

    def reset(self):
        self.time = 0.0
        return self.status(self.fmu.reset)

    def close(self):
        self.fmu.freeInstance()

    def errors(self):
        return [m for s, c, m in self.log if s >= DISCARD and c == "logStatusError"]


def _unknowns(raw):
    return [v.name for v in raw.md.modelVariables if v.causality in ("output", "calculatedParameter")]


@pytest.mark.parametrize("fmi", ["2", "3"])
@pytest.mark.parametrize("kind", ["plant", "controller"])
def test_initial_unknowns_computed_in_initialization_mode(fmus, kind, fmi):
    """The issue's call: getters in Initialization Mode gave 0; now they equal the values after the exit."""
    raw = Raw(fmus[kind, fmi])
    try:
        assert raw.setup() == OK
        names = _unknowns(raw)
        during = {n: raw.value(n) for n in names}
        if kind == "plant":
            assert raw.set("mass_kg", 5.5) == OK  # a parameter set after a getter: computed again
            during = {n: raw.value(n) for n in names}
            assert during["position_mm"] == pytest.approx(AIRPEL.mid_stroke_mm, abs=0.01)
            assert during["p1_kpa"] > 100.0
        else:
            assert during["u1_volts"] > 1.0 and during["sample_time_s"] == TS and during["p_eq_kpa"] > 100.0
        assert raw.exit_init() == OK
        after = {n: raw.value(n) for n in names}
        assert during == after
        if kind == "plant":
            heavier = dataclasses.replace(AIRPEL, mass_kg=5.5)
            assert after["balance_kpa"] == pytest.approx(heavier.nominal_balance_kpa, rel=1e-12)
    finally:
        raw.close()


def _reach(raw, state, kind):
    """Drive a fresh instance into `state`."""
    if state == "Instantiated":
        if not raw.v3:
            assert raw.status(raw.fmu.setupExperiment, None, 0.0) == OK
        return
    assert raw.setup() == OK
    if state == "Init":
        return
    assert raw.exit_init() == OK
    if state == "Step":
        return
    if state == "Terminated":
        assert raw.terminate() == OK
    elif state == "StepFailed":
        assert raw.set("u1_volts", 12.0) == OK and raw.step(TS) == DISCARD
    elif state == "Error":
        name = "u1_volts" if kind == "plant" else "position_mm"
        assert raw.set(name, float("nan")) == ERROR


#: (state, call) -> allowed, from FMI 2.0.4 section 4.2.4 / FMI 3.0 section 4.2 (co-simulation, no event mode)
ALLOWED = {
    "get": {"Init", "Step", "StepFailed", "Terminated", "Error"},
    "set_input": {"Instantiated", "Init", "Step"},
    "set_parameter": {"Instantiated", "Init"},
    "do_step": {"Step"},
    "terminate": {"Step", "StepFailed"},
}


@pytest.mark.parametrize("fmi", ["2", "3"])
@pytest.mark.parametrize("kind", ["plant", "controller"])
def test_state_machine_every_getter_and_setter_in_every_state(fmus, kind, fmi):
    # Step Failed: FMI 2 after a discarded step; FMI 3 stays in Step Mode after a Discard (section 2.2.3)
    states = ["Instantiated", "Init", "Step", "Terminated", "Error"] + (
        ["StepFailed"] if (kind, fmi) == ("plant", "2") else []
    )
    for state in states:
        raw = Raw(fmus[kind, fmi], f"{kind}-{state}")
        try:
            _reach(raw, state, kind)
            n_err = len(raw.errors())
            probes = []
            by_type = {}
            for v in raw.md.modelVariables:  # one variable of each type and causality
                by_type.setdefault((v.type, v.causality), v)
            for (t, caus), v in sorted(by_type.items()):
                probes.append(("get", f"get {t} {v.name}", lambda v=v, r=raw: r.get(v.name)[0]))
                if caus in ("input", "parameter"):
                    ok_value = v.start if v.start is not None else 0
                    start = {"true": True, "false": False}.get(str(ok_value), ok_value)
                    call = "set_input" if caus == "input" else "set_parameter"
                    probes.append((call, f"set {t} {v.name}", lambda v=v, s=start, r=raw: r.set(v.name, s)))
                elif caus in ("output", "calculatedParameter"):  # never settable
                    probes.append((None, f"set {t} {v.name}", lambda v=v, r=raw: r.set(v.name, 0)))
            probes.append(("do_step", "doStep", lambda r=raw: r.step(TS)))
            probes.append(("terminate", "terminate", raw.terminate))
            for call, what, fn in probes:
                want = OK if call is not None and state in ALLOWED[call] else ERROR
                got = fn()
                assert got == want, (kind, fmi, state, what, got, raw.log[-1:])
                if want == ERROR:  # refused with a reason in the log
                    errs = raw.errors()
                    assert len(errs) > n_err, (state, what)
                    n_err = len(errs)
        finally:
            raw.close()


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_getters_before_initialization_return_error_and_say_why(fmus, fmi):
    raw = Raw(fmus["controller", fmi])
    try:
        assert raw.get("u1_volts")[0] == ERROR
        assert "Instantiated" in raw.errors()[-1] and "Get" in raw.errors()[-1]
        if fmi == "3":
            raw.start()
            assert raw.status(raw.fmu.enterStepMode) == ERROR  # no event mode: exit init enters Step Mode
            assert "no event mode" in raw.errors()[-1]
    finally:
        raw.close()


def _stream(n, seed=4):
    """A reference square wave and a plausible measurement stream (r_k, y_k)."""
    rng = np.random.default_rng(seed)
    y, out = 19.0, []
    for k in range(n):
        r = 19.0 + (5.0 if (k // 60) % 2 else -5.0)
        y += 0.3 * (r - y) * 0.2 + rng.normal(0.0, 0.01)
        out.append((r, y))
    return out


OUTS = ("u_prime_kpa", "u1_volts", "u2_volts", "a1", "b2", "balance_kpa")


def _run_controller(path, stream, h, hold=1):
    """Samples of the controller driven at step h; inputs set on the Ts grid (every `hold`-th sample), garbage
    between grid points. Returns the outputs read at each grid point (before its step)."""
    raw = Raw(path)
    raw.start(use_preview=False)
    rows = []
    per = round(TS / h) if h < TS else 1
    try:
        k = 0
        while k < len(stream):
            if k % hold == 0:
                r, y = stream[k]
                assert raw.set("reference_mm", r) == OK and raw.set("position_mm", y) == OK
            rows.append(tuple(raw.value(n) for n in OUTS))
            if h < TS:
                assert raw.step(h) == OK
                for _ in range(per - 1):  # between grid points: inputs changed, outputs held
                    held = tuple(raw.value(n) for n in OUTS)
                    assert raw.set("position_mm", stream[k][1] + 3.0) == OK
                    assert tuple(raw.value(n) for n in OUTS) == held
                    assert raw.step(h) == OK
                k += 1
            else:
                assert raw.step(h) == OK
                k += round(h / TS)
                rows.extend([None] * (round(h / TS) - 1))
        return rows
    finally:
        raw.close()


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_controller_step_sizes_sample_on_the_ts_grid(fmus, fmi):
    """h = Ts/2: identical to h = Ts on the grid; h = 3 Ts: identical to h = Ts with the inputs held 3 samples."""
    path = fmus["controller", fmi]
    stream = _stream(600)
    base = _run_controller(path, stream, TS)
    half = _run_controller(path, stream, TS / 2)
    assert half == base
    held = _run_controller(path, stream, TS, hold=3)
    triple = _run_controller(path, stream, 3 * TS)
    assert [row for row in triple if row is not None] == held[::3]
    assert held != base  # the inputs held made a difference: the comparison is not vacuous
    assert len({row[0] for row in base}) > 50  # u moved: 73 distinct commands measured


@pytest.mark.parametrize("fmi", ["2", "3"])
@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")], ids=["nan", "inf", "-inf"])
def test_non_finite_inputs_refused_and_the_error_state_kept(fmus, fmi, bad):
    raw = Raw(fmus["controller", fmi])
    try:
        raw.start()
        assert raw.step(TS) == OK
        before, y = raw.value("u1_volts"), raw.value("position_mm")
        assert raw.set("position_mm", bad) == ERROR
        assert f"position_mm = {bad:g}" in raw.errors()[-1]
        assert raw.value("position_mm") == y  # the value not taken
        assert raw.value("u1_volts") == before  # the last command still readable, finite
        assert raw.step(TS) == ERROR
        assert "position_mm" in raw.errors()[-1] and "Reset" in raw.errors()[-1]  # the reason kept
        assert raw.reset() == OK
        raw.start()
        assert raw.step(TS) == OK and math.isfinite(raw.value("u1_volts"))
    finally:
        raw.close()


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_plant_input_outside_its_range_discards_the_step(fmus, fmi):
    raw = Raw(fmus["plant", fmi])
    try:
        raw.start()
        assert raw.step(TS) == OK
        x = raw.value("true_position_mm")
        assert raw.set("u1_volts", 12.0) == OK  # declared max 10 V: checked at the step
        assert raw.step(TS) == DISCARD
        assert "u1_volts = 12" in raw.errors()[-1] and "[0, 10]" in raw.errors()[-1]
        assert raw.value("true_position_mm") == x  # nothing moved
        if fmi == "2":  # Step Failed: the last successful time, then only terminate or reset
            assert raw.fmu.getRealStatus(2) == pytest.approx(TS)  # fmi2LastSuccessfulTime
            assert raw.fmu.getBooleanStatus(3)  # fmi2Terminated: the slave asks to terminate
            assert raw.step(TS) == ERROR and "discarded" in raw.errors()[-1]
        else:  # FMI 3: as before the call, in Step Mode: the input corrected, the step repeated
            assert raw.set("u1_volts", 2.0) == OK and raw.step(TS) == OK
            assert raw.value("true_position_mm") != x
        assert raw.terminate() == OK
    finally:
        raw.close()


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_reset_and_two_instances(fmus, fmi):
    """Two instances of one binary interleaved give each its solo run; after fmiReset a run repeats exactly."""
    path = fmus["controller", fmi]
    stream = _stream(200)

    def drive(raws, params):
        rows = {id(r): [] for r in raws}
        for r, p in zip(raws, params, strict=True):
            r.start(use_preview=False, **p)
        for ref, y in stream:
            for r in raws:
                r.set("reference_mm", ref)
                r.set("position_mm", y)
                rows[id(r)].append(tuple(r.value(n) for n in OUTS))
                assert r.step(TS) == OK
        return [rows[id(r)] for r in raws]

    a, b = Raw(path, "a"), Raw(path, "b")
    try:
        both = drive([a, b], [{}, {"paper": True}])
        assert both[0] != both[1]
        for r in (a, b):
            assert r.terminate() == OK and r.reset() == OK
        assert drive([a], [{}])[0] == both[0]
        assert drive([b], [{"paper": True}])[0] == both[1]
    finally:
        a.close()
        b.close()


@pytest.mark.parametrize("fmi", ["2", "3"])
@pytest.mark.parametrize(
    "name,value,says",
    [
        ("mass_kg", -1.0, "mass_kg = -1 is outside its range (0, inf"),
        ("bore_mm", 0.0, "bore_mm = 0 is outside"),
        ("critical_ratio", 1.0, "critical_ratio = 1 is outside its range (0, 1)"),
        ("polytropic_n", 1.5, "polytropic_n = 1.5 is outside its range [1, 1.4]"),
        ("noise_seed", -1, "noise_seed = -1 is outside its range [0, 2147483647]"),
        ("substeps", 0, "substeps = 0 is outside"),
        ("adc_bits", 40, "adc_bits = 40 is outside its range [1, 32]"),
        ("position_noise_mm", -0.1, "position_noise_mm = -0.1 is outside"),
        ("breakaway_n", 0.01, "breakaway_n = 0.01 must be >= coulomb_n = 0.02"),
        ("initial_position_mm", 500.0, "initial_position_mm = 500 must lie inside the stroke"),
        ("p_eq_kpa", 900.0, "p_eq_kpa = 900 puts a balance set-point"),
    ],
)
def test_each_bad_plant_parameter_named_with_its_value(fmus, fmi, name, value, says):
    raw = Raw(fmus["plant", fmi])
    try:
        assert raw.setup() == OK
        st = raw.set(name, value)
        if st == OK:  # a check across fields: at the first getter (or the exit) of Initialization Mode
            st = raw.get("position_mm")[0]
        assert st == ERROR
        assert says in raw.errors()[-1], raw.errors()
        assert raw.exit_init() == ERROR  # the instance stays in the error state, with the reason
    finally:
        raw.close()


def _md(path):
    with zipfile.ZipFile(path) as z:
        return ET.fromstring(z.read("modelDescription.xml")), z.read("documentation/index.html").decode()


def test_declarations(fmus):
    root2, page = _md(fmus["plant", "2"])
    assert {c.get("name") for c in root2.iter("Category")} == {"logStatusError", "logStatusWarning", "logAll"}
    svs = {sv.get("name"): sv for sv in root2.iter("ScalarVariable")}
    assert (svs["u1_volts"][0].get("min"), svs["u1_volts"][0].get("max")) == ("0.0", "10.0")
    assert svs["p1_kpa"][0].get("unit") == "kPa_gauge" and svs["balance_kpa"][0].get("unit") == "kPa"
    gauge = next(u for u in root2.iter("Unit") if u.get("name") == "kPa_gauge")[0]
    assert (gauge.get("factor"), gauge.get("offset")) == ("1000.0", "101325.0")
    assert "sample_time_s" in svs and "sample_time" not in svs and svs["noise"][0].get("start") == "true"
    assert svs["noise_seed"][0].get("min") == "0"
    assert "noise_seed" in page and "Discard" in page and "bit for bit" in page
    root3, page3 = _md(fmus["controller", "3"])
    assert root3.find("CoSimulation").get("fixedInternalStepSize") == repr(TS)
    assert "Ts/2" in page3 and "<code>reference_ahead_mm</code>" in page3
    assert {c.get("name") for c in root3.iter("Category")} == {"logStatusError", "logStatusWarning", "logAll"}


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_noise_switch(fmus, fmi):
    """noise = false reads as the noise parameters set to 0, bit for bit; noise = true (default) is noisy."""
    quiet, off, noisy = (Raw(fmus["plant", fmi], n) for n in ("quiet", "off", "noisy"))
    try:
        quiet.start(position_noise_mm=0.0, pressure_noise_kpa=0.0, force_noise_n=0.0)
        off.start(noise=False)
        noisy.start(noise_seed=3)
        diff = []
        for k in range(100):
            v = 2.0 + 0.5 * (k // 20 % 2)
            for r in (quiet, off, noisy):
                r.set("u1_volts", v)
            assert [quiet.value(n) for n in ("position_mm", "p1_kpa", "force_n")] == [
                off.value(n) for n in ("position_mm", "p1_kpa", "force_n")
            ]
            diff.append(noisy.value("position_mm") - noisy.value("true_position_mm"))
            for r in (quiet, off, noisy):
                assert r.step(TS) == OK
        assert np.std(diff) > 0.003
    finally:
        for r in (quiet, off, noisy):
            r.close()


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_fmu_loop_reproduces_pneutune_simulate_noise_off(fmus, fmi, tmp_path):
    """`pneutune simulate --noise off` (its CSV, every double written exactly) against the plant FMU with
    noise = false and the controller FMU in a master (tests/fmu/_master.py): bit for bit, 20 s."""
    from pneutune import cli
    from pneutune.reference import parse_reference

    from ._master import cosimulate

    csv = tmp_path / "run.csv"
    assert cli.main(["simulate", "--noise", "off", "--duration", "20", "--out", str(csv)]) == 0
    run = np.genfromtxt(csv, delimiter=",", names=True)
    ref = parse_reference("step:10")  # simulate's default reference, from mid-stroke
    y0 = AIRPEL.mid_stroke_mm
    co = cosimulate(
        fmus["plant", fmi], fmus["controller", fmi], lambda t: y0 + ref(t), len(run), TS, plant_start={"noise": False}
    )
    for col in ("position_mm", "true_position_mm", "u_prime_kpa", "u1_volts", "p1_kpa", "a1", "balance_kpa"):
        np.testing.assert_array_equal(co[col], run[col], err_msg=col)
    assert np.ptp(run["true_position_mm"]) > 5.0  # it moved


def test_fmpy_simulate_fmu_stops_cleanly_at_a_discarded_step(fmus, capfd):
    """FMPy's own driver ramps u1 past 10 V: the FMU discards that step, FMPy reads fmi2Terminated and the last
    successful time and ends the run there with every earlier sample kept."""
    sig = np.array([(0.0, 2.0), (0.5, 12.0)], dtype=[("time", float), ("u1_volts", float)])
    res = fmpy.simulate_fmu(
        str(fmus["plant", "2"]), stop_time=1.0, output_interval=TS, input=sig, output=["true_position_mm", "u1_volts"]
    )
    assert res["time"][-1] < 0.5 and res["u1_volts"][-1] > 10.0 and len(res) > 5
    assert "u1_volts = 10.03 is outside its range [0, 10]" in capfd.readouterr().out
