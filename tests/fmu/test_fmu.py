"""The FMUs (issue 16) imported and run by FMPy, a third-party FMI importer.

- FMPy validates every FMU (modelDescription.xml against the FMI schema and its rules);
- the plant FMU against the Python twin, the controller FMU against SelfTuningController (default and
  paper), sample by sample;
- plant + controller co-simulated against `simulate_run` (what `pneutune simulate` runs) with the same
  controller and preset, sensor noise off, over 20 s: measured bit for bit (the issue's bound: 1e-6 mm);
- the source FMU rebuilt from its own sources with FMPy's build (cmake) gives the same result.
"""

from __future__ import annotations

import dataclasses
import glob
import os
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")  # the test extra pins it; a plain install without it skips

from fmpy.validation import validate_fmu  # noqa: E402

from pneutune.control import SelfTuningController  # noqa: E402
from pneutune.control.valves import ValveMap  # noqa: E402
from pneutune.experiments.runs import make_controller, simulate_run  # noqa: E402
from pneutune.fmu import export_fmu  # noqa: E402
from pneutune.fmu.model_description import guid  # noqa: E402
from pneutune.fmu.variables import FIELD_UNITS, FMU_NAMES, UNITS, plant_variables  # noqa: E402
from pneutune.reference import parse_reference  # noqa: E402
from pneutune.rig import AIRPEL, LIP_SEAL, Rig, RigParams, preset  # noqa: E402

from ._master import Slave, cosimulate  # noqa: E402

QUIET = dict(position_noise_mm=0.0, pressure_noise_kpa=0.0, force_noise_n=0.0)
#: Issue 21's start and preview settings (docs/control.md, "Start and preview").
#: (the default's friction observer off: its fit is C's LU against numpy's solve, equal to rounding, not bit for bit)
ISSUE21 = dict(bumpless_start=True, cautious_rate_mm_s=10.0, preview=True, friction_observer=False)
#: Issue 22: the friction compensation from a session's prior (the nominal lip seal's Coulomb level, N).
FRICTION = dict(friction_coulomb_n=(6.7, 6.0), friction_area_mm2=314.16)


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    """Every FMU the tests use, built once: {(kind, cylinder, fmi): path}."""
    out = tmp_path_factory.mktemp("fmus")
    built = {}
    for kind, cyl, fmi in [
        ("plant", "airpel", "2"),
        ("controller", "airpel", "2"),
        ("plant", "lip-seal", "2"),
        ("controller", "lip-seal", "2"),
        ("plant", "airpel", "3"),
        ("controller", "airpel", "3"),
    ]:
        built[kind, cyl, fmi] = export_fmu(kind, out, cylinder=cyl, fmi_version=fmi)
    for cyl, fmi in [("airpel", "3"), ("lip-seal", "2")]:  # issue 21: the start and the preview
        built["controller-issue21", cyl, fmi] = export_fmu(
            "controller", out / "issue21", cylinder=cyl, fmi_version=fmi, str_settings=ISSUE21
        )
    built["controller-friction", "lip-seal", "2"] = export_fmu(
        "controller", out / "issue22", cylinder="lip-seal", fmi_version="2", str_settings=FRICTION
    )
    return built


def test_fmpy_validates_every_fmu(fmus):
    for key, path in fmus.items():
        assert validate_fmu(str(path)) == [], key


def _md(path):
    with zipfile.ZipFile(path) as z:
        return ET.fromstring(z.read("modelDescription.xml")), set(z.namelist())


def test_model_description_fmi2(fmus):
    root, names = _md(fmus["plant", "lip-seal", "2"])
    assert root.get("fmiVersion") == "2.0" and root.get("guid").startswith("{")
    cs = root.find("CoSimulation")
    ident = cs.get("modelIdentifier")
    assert ident == "pneutune_plant_lip_seal"
    assert f"binaries/linux64/{ident}.so" in names
    srcs = [f.get("name") for f in cs.iter("File")]
    assert {"pt_rig.c", "plant_model.c", "fmi2_wrapper.c"} <= set(srcs) and all(f"sources/{s}" in names for s in srcs)
    assert {
        "sources/fmi2Functions.h",
        "sources/fmi2FunctionTypes.h",
        "sources/fmi2TypesPlatform.h",
        "sources/LICENSE-FMI2.txt",
        "sources/model_vars.h",
    } <= names
    units = {u.get("name") for u in root.iter("Unit")}
    assert units <= set(UNITS)
    svs = {sv.get("name"): sv for sv in root.iter("ScalarVariable")}
    # every RigParams field is a fixed parameter with the preset's value and its unit
    for f in dataclasses.fields(RigParams):
        if f.name == "name":
            continue
        sv = svs[FMU_NAMES.get(f.name, f.name)]  # one naming rule: sample_time_s
        assert (sv.get("causality"), sv.get("variability"), sv.get("initial")) == ("parameter", "fixed", "exact")
        typed = sv[0]
        value = getattr(LIP_SEAL, f.name)
        start = typed.get("start")
        assert (start == ("true" if value else "false")) if isinstance(value, bool) else float(start) == value, f.name
        assert typed.get("unit") == FIELD_UNITS[f.name], f.name
    assert svs["bore_mm"][0].get("unit") == "mm" and svs["supply_kpa"][0].get("unit") == "kPa_gauge"
    assert svs["viscous_n_s_m"][0].get("unit") == "N.s/m"
    for name in ("u1_volts", "u2_volts"):
        assert svs[name].get("causality") == "input" and svs[name][0].get("unit") == "V"
    for name in ("position_mm", "p1_kpa", "p2_kpa", "force_n"):
        assert (svs[name].get("causality"), svs[name].get("variability")) == ("output", "discrete")
    assert svs["true_position_mm"].get("variability") == "continuous"
    assert svs["time"].get("causality") == "independent"
    # outputs: no direct feedthrough in the plant; the controller's depend on both inputs
    assert all(u.get("dependencies") == "" for u in root.find("ModelStructure/Outputs"))
    croot, _ = _md(fmus["controller", "airpel", "2"])
    index = {sv.get("name"): str(i + 1) for i, sv in enumerate(croot.iter("ScalarVariable"))}
    deps = {u.get("dependencies") for u in croot.find("ModelStructure/Outputs")}
    inputs = ("reference_mm", "position_mm", "reference_ahead_mm", "p1_kpa", "p2_kpa", "reference_lead_mm")
    assert deps == {" ".join(index[name] for name in inputs)}
    assert croot.find("DefaultExperiment").get("stepSize") == repr(AIRPEL.sample_time)


def test_model_description_fmi3(fmus):
    root, names = _md(fmus["controller", "airpel", "3"])
    assert root.get("fmiVersion") == "3.0" and root.get("instantiationToken").startswith("{")
    ident = root.find("CoSimulation").get("modelIdentifier")
    assert f"binaries/x86_64-linux/{ident}.so" in names and "sources/buildDescription.xml" in names
    kinds = {el.get("name"): el.tag for el in root.find("ModelVariables")}
    assert kinds["paper"] == "Boolean" and kinds["u_prime_kpa"] == "Float64" and kinds["rejected_designs"] == "Int32"
    indep = [el for el in root.find("ModelVariables") if el.get("causality") == "independent"]
    assert [el.get("name") for el in indep] == ["time"]


def test_guid_changes_with_the_parameters_defaults():
    vm = ValveMap.for_rig(AIRPEL, choked=False)
    volts = ValveMap.for_rig(AIRPEL).volts(AIRPEL.nominal_balance_kpa)
    base = guid("plant", "2", plant_variables(AIRPEL, vm.p_eq_kpa, volts), {}, "0")
    assert base == guid("plant", "2", plant_variables(AIRPEL, vm.p_eq_kpa, volts), {}, "0")  # deterministic
    heavier = dataclasses.replace(AIRPEL, mass_kg=4.6)
    assert base != guid("plant", "2", plant_variables(heavier, vm.p_eq_kpa, volts), {}, "0")
    assert base != guid("plant", "3", plant_variables(AIRPEL, vm.p_eq_kpa, volts), {}, "0")


def test_binary_refuses_another_guid(fmus):
    with pytest.raises(Exception):  # noqa: B017 - FMPy raises a plain Exception for these
        Slave(fmus["plant", "airpel", "2"], guid="{00000000-0000-0000-0000-000000000000}")


def test_parameters_fixed_after_initialization(fmus):
    s = Slave(fmus["plant", "airpel", "2"])
    try:
        with pytest.raises(Exception):  # noqa: B017 - FMPy raises a plain Exception for these
            s.set("mass_kg", 7.0)
    finally:
        s.close()


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_plant_fmu_equals_the_python_twin(fmus, fmi):
    """Random voltage steps (end stops included), noise off, a heavier load set as a parameter."""
    params = dataclasses.replace(AIRPEL, mass_kg=5.5, **QUIET)
    p_eq = ValveMap.for_rig(AIRPEL, choked=False).p_eq_kpa  # the FMU's default Peq
    rig = Rig(params)
    m = rig.reset(19.0, p_eq_kpa=p_eq)
    s = Slave(fmus["plant", "airpel", fmi], dict(mass_kg=5.5, **QUIET))
    rng = np.random.default_rng(2)
    try:
        for k in range(300):
            t = rig.truth
            got = [
                s.get(n)
                for n in (
                    "position_mm",
                    "p1_kpa",
                    "p2_kpa",
                    "force_n",
                    "true_position_mm",
                    "true_velocity_mm_s",
                    "true_friction_n",
                    "true_p1_kpa",
                    "true_p2_kpa",
                    "rod_force_n",
                    "held",
                )
            ]
            want = [
                m.position_mm,
                m.p1_kpa,
                m.p2_kpa,
                m.force_n,
                t.position_mm,
                t.velocity_mm_s,
                t.friction_n,
                t.p1_kpa,
                t.p2_kpa,
                t.rod_force_n,
                t.held,
            ]
            assert got == want, k
            if k % 15 == 0:
                v1, v2 = rng.uniform(1.0, 4.0, 2)
            s.set("u1_volts", v1)
            s.set("u2_volts", v2)
            s.step(params.sample_time)
            m = rig.step(v1, v2)
        assert s.get("balance_kpa") == params.nominal_balance_kpa
    finally:
        s.close()


@pytest.mark.parametrize("paper", [False, True], ids=["default", "paper"])
def test_controller_fmu_equals_self_tuning_controller(fmus, paper):
    """The same recorded (r, y) into the FMU and into the Python class: u', volts and estimates bit for bit."""
    params = AIRPEL
    vm = ValveMap.for_rig(params)
    py = (
        SelfTuningController.paper(limits_kpa=vm.limits_kpa)
        if paper
        else SelfTuningController(sample_time_s=params.sample_time, limits_kpa=vm.limits_kpa)
    )
    s = Slave(fmus["controller", "airpel", "2"], {"paper": paper})
    off = Slave(fmus["controller", "airpel", "2"], {"use_preview": False}, "no-preview")
    plain = SelfTuningController(sample_time_s=params.sample_time, limits_kpa=vm.limits_kpa)
    try:  # a master without the reference ahead: the law without the preview, as a step() without preview()
        assert off.get("preview_samples") == 0
        for k in range(200):
            r = 19.0 + (5.0 if (k // 60) % 2 else -5.0)
            off.set("reference_mm", r)
            off.set("position_mm", 19.0)
            assert off.get("u_prime_kpa") == vm.clip(plain.step(r, 19.0)), k
            off.step(params.sample_time)
    finally:
        off.close()
    rng = np.random.default_rng(4)
    y = 19.0
    try:
        assert (s.get("u_min_kpa"), s.get("u_max_kpa")) == vm.limits_kpa
        assert s.get("sample_time_s") == params.sample_time
        h = s.get("preview_samples")
        assert h == py.preview_samples == (0 if paper else 2)
        for k in range(1500):
            r = 19.0 + (5.0 if (k // 60) % 2 else -5.0)
            y += 0.3 * (r - y) * 0.2 + rng.normal(0.0, 0.01)  # any plausible measurement stream
            s.set("reference_mm", r)
            s.set("position_mm", y)
            if h:  # the preview (issue 21): the square wave h samples ahead
                ahead = 19.0 + (5.0 if ((k + h) // 60) % 2 else -5.0)
                s.set("reference_ahead_mm", ahead)
                py.preview([ahead] * h)
            u = vm.clip(py.step(r, y))
            assert s.get("u_prime_kpa") == u, k
            assert (s.get("u1_volts"), s.get("u2_volts")) == vm.volts(u)
            assert (s.get("a1"), s.get("b2"), s.get("balance_kpa")) == tuple(py.estimate)
            assert s.get("rejected_designs") == py.rejected_designs
            s.step(params.sample_time)
    finally:
        s.close()


@pytest.mark.parametrize(
    "cylinder,fmi,kind",
    [
        ("airpel", "2", "self-tuning"),
        ("lip-seal", "2", "self-tuning"),
        ("airpel", "2", "self-tuning-paper"),
        ("airpel", "3", "self-tuning"),
    ],
)
def test_cosimulation_matches_pneutune_simulate(fmus, cylinder, fmi, kind):
    """Plant + controller FMUs in a loop vs simulate_run with the same controller and preset, 20 s, noise off."""
    controller, params, vm = make_controller(kind, cylinder)
    quiet = dataclasses.replace(params, **QUIET)
    ref = parse_reference("square:10@0.25")
    n = int(round(20.0 / params.sample_time))
    trace = simulate_run(quiet, controller, vm, ref, 20.0)
    y0 = params.mid_stroke_mm
    co = cosimulate(
        fmus["plant", cylinder, fmi],
        fmus["controller", cylinder, fmi],
        lambda t: y0 + ref(t),
        n,
        params.sample_time,
        plant_start=QUIET,
        controller_start={"paper": kind.endswith("paper")},
    )
    dx = np.abs(co["true_position_mm"] - trace["true_position_mm"]).max()
    assert dx <= 1e-6  # the issue's bound
    for col in (
        "position_mm",
        "true_position_mm",
        "u_prime_kpa",
        "u1_volts",
        "u2_volts",
        "p1_kpa",
        "p2_kpa",
        "a1",
        "b2",
        "balance_kpa",
    ):
        np.testing.assert_array_equal(co[col], trace[col], err_msg=col)  # measured: bit for bit
    assert np.ptp(trace["true_position_mm"]) > 10.0  # it moved


def test_source_fmu_rebuilds_from_its_sources(fmus, tmp_path):
    """FMPy's build (cmake over sources/ as modelDescription / buildDescription lists them) gives the same run."""
    pytest.importorskip("cmake")
    from fmpy import extract
    from fmpy.build import build_platform_binary

    dirs = {}
    for kind in ("plant", "controller"):
        d = str(extract(fmus[kind, "lip-seal", "2"], unzipdir=str(tmp_path / kind)))
        for b in glob.glob(os.path.join(d, "binaries", "*", "*")):
            os.remove(b)
        build_platform_binary(d, build_dir=None)
        assert glob.glob(os.path.join(d, "binaries", "linux64", "*.so"))
        dirs[kind] = d
    ref = parse_reference("square:10@0.25")
    y0 = LIP_SEAL.mid_stroke_mm
    n = 200
    a = cosimulate(
        fmus["plant", "lip-seal", "2"],
        fmus["controller", "lip-seal", "2"],
        lambda t: y0 + ref(t),
        n,
        LIP_SEAL.sample_time,
        plant_start=QUIET,
    )
    b = cosimulate(dirs["plant"], dirs["controller"], lambda t: y0 + ref(t), n, LIP_SEAL.sample_time, plant_start=QUIET)
    for col in a:
        np.testing.assert_array_equal(a[col], b[col], err_msg=col)


def test_fmpy_simulate_fmu_runs_the_plant_alone(fmus):
    """FMPy's own driver: the plant held at its start inputs (the balance volts) stays put, as the twin does."""
    res = fmpy.simulate_fmu(
        str(fmus["plant", "airpel", "2"]),
        stop_time=2.0,
        output_interval=AIRPEL.sample_time,
        start_values=QUIET,
        output=["true_position_mm", "position_mm"],
    )
    rig = Rig(dataclasses.replace(AIRPEL, **QUIET))
    rig.reset(AIRPEL.mid_stroke_mm)
    volts = ValveMap.for_rig(AIRPEL).volts(AIRPEL.nominal_balance_kpa)
    for _ in range(len(res) - 1):
        rig.step(*volts)
    assert abs(res["true_position_mm"][-1] - rig.truth.position_mm) <= 1e-9
    assert abs(res["true_position_mm"][-1] - AIRPEL.mid_stroke_mm) < 1e-3


def test_noise_parameters_take_effect(fmus):
    s = Slave(fmus["plant", "airpel", "2"], {"noise_seed": 7})
    try:
        reads = []
        for _ in range(50):
            reads.append(s.get("position_mm") - s.get("true_position_mm"))
            s.step(AIRPEL.sample_time)
        assert 0.003 < np.std(reads) < 0.03  # 0.01 mm noise through a 4.6 um ADC
    finally:
        s.close()


def test_cli_export(tmp_path):
    from pneutune import cli

    assert (
        cli.main(["fmu", "export", "controller", "--out", str(tmp_path), "--cylinder", "lip-seal", "--fmi", "3"]) == 0
    )
    assert (tmp_path / "pneutune_controller_lip_seal_fmi3.fmu").is_file()
    assert cli.main(["fmu", "export", "plant", "--out", str(tmp_path), "--cylinder", "nope"]) == 2
    assert preset("lip-seal") is LIP_SEAL


def _fmusim():
    import shutil
    import sys
    from pathlib import Path

    beside = Path(sys.executable).parent / "fmusim"  # e.g. .venv/bin/fmusim
    return os.environ.get("FMUSIM") or shutil.which("fmusim") or (str(beside) if beside.is_file() else None)


@pytest.mark.skipif(_fmusim() is None, reason="fmusim (Reference-FMUs) not built: docs/fmu.md says how")
def test_reference_fmus_fmusim_accepts_every_fmu(fmus, tmp_path):
    """The Modelica Association's fmusim (built from the Reference-FMUs sources) loads, checks and runs each FMU."""
    import subprocess

    for key, path in fmus.items():
        out = tmp_path / (path.stem + ".csv")
        r = subprocess.run(
            [
                _fmusim(),
                "--interface-type",
                "cs",
                "--stop-time",
                "2",
                "--output-interval",
                repr(AIRPEL.sample_time),
                "--log-level",
                "warning",
                "--output-file",
                str(out),
                str(path),
            ],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert r.returncode == 0 and not r.stdout.strip() and not r.stderr.strip(), (key, r.stdout, r.stderr)
        rows = np.genfromtxt(out, delimiter=",", names=True)
        assert len(rows) >= 50 and rows["time"][-1] == pytest.approx(2.0, abs=AIRPEL.sample_time)
        if key[0] == "plant":  # held at the balance volts (its start inputs) the load stays at mid-stroke
            mid = preset(key[1]).mid_stroke_mm
            assert np.abs(rows["true_position_mm"] - mid).max() < 1e-3, key


def test_exported_sources_compile_strictly(fmus, tmp_path):
    """What a source-FMU importer compiles: C99, pedantic, every warning an error, both FMI versions."""
    import shutil
    import subprocess

    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    for key in (
        ("plant", "airpel", "2"),
        ("controller", "airpel", "2"),
        ("plant", "airpel", "3"),
        ("controller", "airpel", "3"),
    ):
        d = tmp_path / "-".join(key)
        with zipfile.ZipFile(fmus[key]) as z:
            z.extractall(d)
        srcs = sorted(str(p) for p in (d / "sources").glob("*.c"))
        r = subprocess.run(
            [
                cc,
                "-std=c99",
                "-pedantic",
                "-Wall",
                "-Wextra",
                "-Werror",
                "-Wshadow",
                "-O2",
                "-ffp-contract=off",
                "-fPIC",
                "-shared",
                f"-I{d / 'sources'}",
                "-o",
                str(d / "x.so"),
                *srcs,
                "-lm",
            ],
            capture_output=True,
            text=True,
        )
        assert r.returncode == 0, (key, r.stderr)


def test_missing_sources_are_one_clear_error(monkeypatch, tmp_path):
    from pneutune.fmu import BuildError
    from pneutune.fmu import export as ex

    monkeypatch.setattr(ex, "embedded_dir", lambda: tmp_path / "nowhere")
    with pytest.raises(BuildError, match="source checkout"):
        ex.export_fmu("plant", tmp_path)


@pytest.mark.parametrize("cylinder,fmi", [("airpel", "3"), ("lip-seal", "2")])
def test_cosimulation_with_start_and_preview_matches_pneutune_simulate(fmus, cylinder, fmi):
    """Issue 21: the controller FMU with the bumpless start (p1_kpa, p2_kpa at the first step) and the preview
    (reference_ahead_mm, preview_samples ahead) co-simulated against simulate_run: bit for bit, 12 s, noise off."""
    params = preset(cylinder)
    vm = ValveMap.for_rig(params)
    controller = SelfTuningController(sample_time_s=params.sample_time, limits_kpa=vm.limits_kpa, **ISSUE21)
    quiet = dataclasses.replace(params, **QUIET)
    ref = parse_reference("sine:5@0.5")
    n = int(round(12.0 / params.sample_time))
    trace = simulate_run(quiet, controller, vm, ref, 12.0)
    y0 = params.mid_stroke_mm
    path = fmus["controller-issue21", cylinder, fmi]
    s = Slave(path)
    try:
        assert s.get("preview_samples") == 2
    finally:
        s.close()
    co = cosimulate(fmus["plant", cylinder, fmi], path, lambda t: y0 + ref(t), n, params.sample_time, QUIET)
    for col in ("true_position_mm", "u_prime_kpa", "a1", "b2", "balance_kpa"):
        np.testing.assert_array_equal(co[col], trace[col], err_msg=col)
    assert abs(trace["balance_kpa"][0] - params.nominal_balance_kpa) < 2.0  # it started from the chambers


def test_cosimulation_with_friction_compensation_matches_pneutune_simulate(fmus):
    """Issue 22: the controller FMU exported with a friction prior co-simulated against simulate_run on the lip
    seal: bit for bit, 12 s of a +-2.5 mm square wave (stick-slip, reversals, breakaway ramps), noise off."""
    params = preset("lip-seal")
    vm = ValveMap.for_rig(params)
    controller = SelfTuningController(sample_time_s=params.sample_time, limits_kpa=vm.limits_kpa, **FRICTION)
    assert controller.config.friction_compensation
    quiet = dataclasses.replace(params, **QUIET)
    ref = parse_reference("square:2.5@0.25")
    n = int(round(12.0 / params.sample_time))
    trace = simulate_run(quiet, controller, vm, ref, 12.0)
    y0 = params.mid_stroke_mm
    co = cosimulate(
        fmus["plant", "lip-seal", "2"],
        fmus["controller-friction", "lip-seal", "2"],
        lambda t: y0 + ref(t),
        n,
        params.sample_time,
        QUIET,
    )
    for col in ("true_position_mm", "u_prime_kpa", "a1", "b2", "balance_kpa"):
        np.testing.assert_array_equal(co[col], trace[col], err_msg=col)
    assert controller.friction.up_kpa > 0 and controller.friction.down_kpa > 0  # it compensated


class _LipSealCosim:
    """The lip-seal plant and controller FMUs (FMI 2) co-simulated against `simulate_run` on the noise-free twin: the
    reference `spec` about mid-stroke for `duration_s` (issue 22's controller parameters, one test each)."""

    def __init__(self, fmus, spec: str, duration_s: float) -> None:
        self.fmus = fmus
        self.params = preset("lip-seal")
        self.vm = ValveMap.for_rig(self.params)
        self.quiet = dataclasses.replace(self.params, **QUIET)
        self.ref = parse_reference(spec)
        self.duration_s = duration_s
        self.path = fmus["controller", "lip-seal", "2"]
        root, _ = _md(self.path)
        self.variables = {v.get("name"): v for v in root.iter("ScalarVariable")}

    def parameter(self, name: str) -> tuple[str, str]:
        """A Boolean variable's causality and start, as modelDescription.xml declares them."""
        sv = self.variables[name]
        return sv.get("causality"), sv.find("Boolean").get("start")

    def simulate(self, controller):
        """`simulate_run` of `controller` (what `pneutune simulate` runs) on the noise-free twin."""
        return simulate_run(self.quiet, controller, self.vm, self.ref, self.duration_s)

    def cosimulate(self, controller_start):
        """The plant and controller FMUs co-simulated, the controller's parameters `controller_start`."""
        y0, ts = self.params.mid_stroke_mm, self.params.sample_time
        n = int(round(self.duration_s / ts))
        plant = self.fmus["plant", "lip-seal", "2"]
        return cosimulate(plant, self.path, lambda t: y0 + self.ref(t), n, ts, QUIET, controller_start)


#: The columns a co-simulation is held to.
COSIM_COLUMNS = ("true_position_mm", "u_prime_kpa", "a1", "b2", "balance_kpa")


def _assert_cosim(co, exact, close=None, label: str = "") -> None:
    """`co`'s columns bit for bit with the trace `exact`, and within 1e-9 of the trace `close` if given."""
    for col in COSIM_COLUMNS:
        np.testing.assert_array_equal(co[col], exact[col], err_msg=f"{label} {col}")
        if close is not None:
            np.testing.assert_allclose(co[col], close[col], rtol=1e-9, atol=1e-9, err_msg=f"{label} {col}")


def test_cosimulation_with_fine_positioning_matches_pneutune_simulate(fmus):
    """Issue 22: the lip-seal controller FMU co-simulated against simulate_run, bit for bit, 20 s of a +-5 mm
    square wave, noise off: its parameter fine_positioning starts true (the product default's, the mode on: it
    freezes the law and pulses) and equals SelfTuningController(); false equals fine_positioning=False (the default
    before); with paper = true the parameter is ignored (SelfTuningController.paper() has no fine positioning,
    and the mode would pulse it on this seal)."""
    cs = _LipSealCosim(fmus, "square:5@0.25", 20.0)
    assert cs.parameter("fine_positioning") == ("parameter", "true")
    ts, limits = cs.params.sample_time, cs.vm.limits_kpa
    cases = [
        ({}, SelfTuningController(sample_time_s=ts, limits_kpa=limits), True),
        (
            {"fine_positioning": False},
            SelfTuningController(sample_time_s=ts, limits_kpa=limits, fine_positioning=False),
            False,
        ),
        ({"paper": True}, SelfTuningController.paper(limits_kpa=limits), False),
    ]
    for start, controller, pulses in cases:
        _assert_cosim(cs.cosimulate(start), cs.simulate(controller), label=str(start))
        law = controller.fine_law
        assert (law is not None and law.pulses > 0) == pulses, start  # the default pulsed


def test_cosimulation_with_the_friction_observer_matches_the_c_core(fmus):
    """Issue 22: the lip-seal controller FMU's parameter friction_observer (start true: the default's) keeps on the
    Coulomb level observed from its inputs p1_kpa, p2_kpa (pt_observer.c), fed by the master each step: co-simulated
    against simulate_run, 16 s of the fast sine 30 mm @ 0.5 Hz, noise off, it is
    CSelfTuningController(friction_observer=True) bit for bit and SelfTuningController(friction_observer=True) within
    1e-9 (the fits' rounding); it fitted the seal's level and fed it forward (the run differs from the one without)."""
    from _c_core import require_library
    from pneutune.embedded import CSelfTuningController

    require_library("double")
    cs = _LipSealCosim(fmus, "sine:30@0.5", 16.0)
    assert cs.parameter("friction_observer") == ("parameter", "true")
    kw = dict(sample_time_s=cs.params.sample_time, limits_kpa=cs.vm.limits_kpa, friction_observer=True)
    c = CSelfTuningController(**kw)
    py = SelfTuningController(**kw)
    trace_c, trace_py = cs.simulate(c), cs.simulate(py)
    co = cs.cosimulate({"friction_observer": True})
    _assert_cosim(co, trace_c, trace_py)
    assert py.friction_observer is not None and py.friction_observer.ready
    assert c.observed_coulomb_kpa == pytest.approx(py.friction_observer.coulomb_kpa, rel=1e-9)
    assert c.friction.up_kpa > 0  # fed forward while the sine tracks
    off = cs.simulate(CSelfTuningController(**{**kw, "friction_observer": False}))
    assert np.max(np.abs(np.asarray(off["u_prime_kpa"]) - np.asarray(co["u_prime_kpa"]))) > 1.0


def test_cosimulation_with_slow_tracking_by_pulses_matches_pneutune_simulate(fmus):
    """Issue 22: the lip-seal controller FMU with track_slow (slow tracking by pulses, pt_pulse.c) co-simulated
    against simulate_run of SelfTuningController(fine_settings={"track_slow": True}), 20 s of the slow sine
    (8 mm @ 0.1 Hz, where it engages), noise off: the master sets reference_lead_mm (lead_samples ahead), the FMU
    keeps them as the tracker's preview; commands and estimates to 1e-9. Off by default (the parameter's start)."""
    cs = _LipSealCosim(fmus, "sine:8@0.1", 20.0)
    assert cs.parameter("track_slow") == ("parameter", "false")
    assert cs.variables["reference_lead_mm"].get("causality") == "input"
    controller = SelfTuningController(
        sample_time_s=cs.params.sample_time, limits_kpa=cs.vm.limits_kpa, fine_settings={"track_slow": True}
    )
    trace = cs.simulate(controller)
    co = cs.cosimulate({"track_slow": True})
    assert controller.pulse_tracker is not None and controller.pulse_tracker.pulses > 50  # it engaged
    for col in ("u_prime_kpa", "a1", "b2", "balance_kpa"):
        u_fmu, u_py = np.asarray(co[col]), np.asarray(trace[col])
        assert np.max(np.abs(u_fmu - u_py) / np.maximum(1.0, np.abs(u_py))) <= 1e-9, col
    np.testing.assert_allclose(co["true_position_mm"], trace["true_position_mm"], rtol=0, atol=1e-9)
    lead = Slave(cs.path, {"track_slow": True}, "lead")
    try:
        assert lead.get("lead_samples") == controller.preview_samples == 6
    finally:
        lead.close()
    off = Slave(cs.path, {}, "off")
    try:
        assert off.get("lead_samples") == 0  # off by default, as in Python
    finally:
        off.close()


def test_cosimulation_of_the_seal_controller_matches_self_tuning_seal_c(fmus):
    """Issue 22: the lip-seal controller FMU's parameter seal (start false) holds the factory's self-tuning-seal:
    co-simulated against simulate_run, 20 s of the slow sine (8 mm @ 0.1 Hz, where slow tracking by pulses
    engages), noise off, the master feeding the pressures and the lead each step, it is ``self-tuning-seal-c``
    bit for bit and ``self-tuning-seal`` (Python) within 1e-9; track_slow is not needed with it."""
    from _c_core import require_library
    from pneutune.factory import build_controller

    require_library("double")
    cs = _LipSealCosim(fmus, "sine:8@0.1", 20.0)
    assert cs.parameter("seal") == ("parameter", "false")
    c = build_controller("self-tuning-seal-c", cs.params, cs.vm)
    py = build_controller("self-tuning-seal", cs.params, cs.vm)
    trace_c, trace_py = cs.simulate(c), cs.simulate(py)
    _assert_cosim(cs.cosimulate({"seal": True}), trace_c, trace_py)
    assert c.pulse_state[1] > 50  # slow tracking by pulses engaged
    s = Slave(cs.path, {"seal": True}, "seal")
    try:
        assert s.get("lead_samples") == c.preview_samples == 6
    finally:
        s.close()
