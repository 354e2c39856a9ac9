"""The C99 twin (embedded/src/pt_rig.c) against the numba twin: parameters, sensors, lockstep (issue 16).

The C port mirrors `pneutune.rig.core` operation for operation and both round as IEEE 754 prescribes
(no fastmath, no fused multiply-add), so the lockstep is expected to be exact; the issue's bound is
1e-6 mm and 1e-6 kPa over 10 s of closed loop on both cylinders.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from pneutune.control import SelfTuningController
from pneutune.control.valves import ValveMap
from pneutune.devices import FORCE, GRAVITY_M_S2, LVDT, P_ATM_KPA_ABS, PRESSURE
from pneutune.rig import AIRPEL, LIP_SEAL, Rig, c_path, core
from pneutune.rig.params import AREA_RATIO, R_AIR, RHO_REF_KG_M3, T_REF_K

# The embedded Makefile builds the library (`make test` runs it first): missing, it is a failure.
if not c_path.available():  # pragma: no cover - a build problem, not a test outcome
    pytest.fail("libpneutune_rig.so is not built: run `make -C embedded all`", pytrace=False)


def test_constants_and_fields_match_python():
    text = open(Path(__file__).resolve().parents[2] / "embedded" / "include" / "pt_rig.h").read()
    for macro, value in (
        ("PT_RIG_P_ATM_KPA_ABS", P_ATM_KPA_ABS),
        ("PT_RIG_GRAVITY", GRAVITY_M_S2),
        ("PT_RIG_R_AIR", R_AIR),
        ("PT_RIG_T_REF_K", T_REF_K),
        ("PT_RIG_RHO_REF", RHO_REF_KG_M3),
        ("PT_RIG_AREA_RATIO", AREA_RATIO),
        ("PT_RIG_BLEND_PA", core.BLEND_PA),
        ("PT_RIG_RATIO_LINEAR", core.RATIO_LINEAR),
    ):
        line = next(ln for ln in text.splitlines() if ln.startswith(f"#define {macro} "))
        assert float(line.split()[2]) == value, macro
    names = {f.name for f in dataclasses.fields(AIRPEL)}
    assert set(c_path.CONFIG_FIELDS) | set(c_path.NOT_IN_CONFIG) == names
    assert not set(c_path.CONFIG_FIELDS) & set(c_path.NOT_IN_CONFIG)


@pytest.mark.parametrize(
    "params",
    [
        AIRPEL,
        LIP_SEAL,
        dataclasses.replace(AIRPEL, mass_kg=7.0, supply_kpa=500.0, temperature_k=310.0, substeps=40),
        dataclasses.replace(LIP_SEAL, polytropic_n=1.0, sonic_conductance_dm3_s_bar=0.0, coulomb_n_per_kpa=0.0),
    ],
    ids=["airpel", "lip-seal", "airpel-variant", "lip-seal-variant"],
)
def test_c_parameters_equal_packed_bit_for_bit(params):
    # pt_rig_params_init from the RigParams fields (what the plant FMU does) == RigParams.packed()
    np.testing.assert_array_equal(c_path.packed_from_config(params), params.packed())


def test_c_parameters_refused_like_rigparams():
    lib = c_path.load()
    good = c_path.config_vector(AIRPEL)
    out = np.zeros(core.NPARAM)
    for field, bad in (
        ("bore_mm", 0.0),
        ("critical_ratio", 1.0),
        ("polytropic_n", 1.5),
        ("breakaway_n", 0.01),
        ("substeps", 0.0),
        ("viscous_n_s_m", -1.0),
        ("temperature_k", float("nan")),
    ):
        f = good.copy()
        f[c_path.CONFIG_FIELDS.index(field)] = bad
        assert (
            lib.pt_ffi_rig_config(
                c_path.ffi.from_buffer("double[]", f), len(f), c_path.ffi.from_buffer("double[]", out)
            )
            == -1
        ), field
        with pytest.raises(ValueError):
            dataclasses.replace(AIRPEL, **{field: bad})


def test_sensor_chain_and_setpoint_map_match_rig():
    lib = c_path.load()
    rig = Rig(AIRPEL)
    rng = np.random.default_rng(5)
    reading, volts = c_path.ffi.new("double *"), c_path.ffi.new("double *")
    for which, tr, span in ((0, LVDT, 200.0), (1, PRESSURE, 700.0), (2, FORCE, 1000.0)):
        for value in np.concatenate([rng.uniform(-span, span, 400), [0.0, tr.lo, tr.hi, 1e6, -1e6]]):
            want, want_v = rig._channel(float(value), tr)
            assert lib.pt_ffi_rig_channel_read(which, AIRPEL.adc_bits, AIRPEL.adc_range_v, value, reading, volts) == 0
            assert (reading[0], volts[0]) == (want, want_v)
    for v in np.concatenate([rng.uniform(-1.0, 11.0, 200), [1.0, 5.0, 0.0, 10.0]]):
        assert lib.pt_ffi_rig_setpoint_pa_abs(v, rig._p_top_kpa) == rig._setpoint_pa_abs(float(v))


def _closed_loop(params, integrator, duration_s=10.0, amplitude_mm=10.0, seed=0):
    """10 s of the default self-tuner on a +-amplitude square wave (0.25 Hz) around mid-stroke."""
    vm = ValveMap.for_rig(params)
    rig = Rig(params, seed=seed, integrator=integrator)
    ctrl = SelfTuningController(sample_time_s=params.sample_time, limits_kpa=vm.limits_kpa)
    y0 = params.mid_stroke_mm
    m = rig.reset(y0)
    rows = []
    for k in range(int(round(duration_s / params.sample_time))):
        t = k * params.sample_time
        r = y0 + (amplitude_mm if (t % 4.0) < 2.0 else -amplitude_mm)
        u = vm.clip(ctrl.step(r, m.position_mm))
        m = rig.step(*vm.volts(u))
        tr = rig.truth
        rows.append(
            (
                tr.position_mm,
                tr.velocity_mm_s,
                tr.p1_kpa,
                tr.p2_kpa,
                tr.p1_pilot_kpa,
                tr.friction_n,
                m.position_mm,
                m.p1_kpa,
                m.force_n,
                float(tr.held),
            )
        )
    return np.array(rows)


@pytest.mark.parametrize("params", [AIRPEL, LIP_SEAL], ids=["airpel", "lip-seal"])
def test_lockstep_with_numba_over_10s_closed_loop(params):
    a = _closed_loop(params, "numba")
    b = _closed_loop(params, "c")
    dx = np.abs(a[:, 0] - b[:, 0]).max()
    dp = np.abs(a[:, 2:4] - b[:, 2:4]).max()
    assert dx <= 1e-6 and dp <= 1e-6  # the bound (mm, kPa)
    np.testing.assert_array_equal(a, b)  # measured: bit for bit (no fastmath on either side)
    if params.stiction:  # the run exercised the stick/slip machine: dwells and breakaways
        held = a[:, -1]
        assert 0.2 < held.mean() < 0.95 and np.count_nonzero(np.diff(held)) >= 4


def test_end_stops_and_set_params_in_lockstep():
    out = []
    for integrator in ("numba", "c"):
        rig = Rig(LIP_SEAL, seed=3, integrator=integrator)
        rig.reset(40.0)
        rows = []
        for k in range(120):  # full exhaust of the cap side: onto the bottom stop; then full lift onto the top
            rows.append(rig.truth.position_mm)
            rig.step(1.0 if k < 60 else 5.0, 3.0 if k < 60 else 1.0)
            if k == 90:
                rig.set_params(dataclasses.replace(LIP_SEAL, mass_kg=9.0))
        rows.append(rig.truth.position_mm)
        out.append((np.array(rows), rig.mode, rig.state))
    (xa, ma, ya), (xb, mb, yb) = out
    np.testing.assert_array_equal(xa, xb)
    assert ma == mb and np.array_equal(ya, yb)
    assert xa.min() == 0.0 and xa.max() == LIP_SEAL.stroke_mm  # both stops reached and held


def test_c_integrator_refuses_bad_voltages_like_numba():
    rig = Rig(AIRPEL, integrator="c")
    rig.reset(19.0)
    with pytest.raises(ValueError, match="u1_volts"):
        rig.step(float("nan"), 3.0)
    with pytest.raises(ValueError, match="integrator"):
        Rig(AIRPEL, integrator="C99")
