"""The whole simulated closed loop in C (embedded/include/pt_loop.h, issue 27): `run_loop`.

`pneutune.simulation.run_closed_loop(..., impl="c")` calls it: the twin (pt_rig), the controller, the valve map
(eqs. 1-3), the sensors and the transport delay of a run of n samples in one C call, the trace written into one
preallocated array. It is the Python loop (`pneutune.loop.Runner` on a `TwinBackend`, unsupervised) sample for
sample, and a run here equals that loop's run with the C twin (``Rig(..., integrator="c")``) bit for bit:

- the reference the loop would give the controller (``0 + reference(k Ts)``, an unsupervised run's shaping) and, for
  a self-tuner with a preview, the reference ahead (``reference(k Ts + n Ts)``) are evaluated here, in Python,
  from the one definition (`pneutune.reference`: steps, sines, squares, motion profiles), before the run;
- the sensor noise comes from the twin's own generator (`Rig.draw_noise`: the draws `Rig.step` would take), so a
  run with one seed is the same run on either path, and the rig continues after it (`Rig.adopt`) as after the
  Python loop: a chain of runs on one rig continues where the last stopped;
- the controllers with a C port: `CSelfTuningController` (its own pt_str blocks stepped in place, start and
  preview as the loop drives them), `ProportionalController` and `PolePlacementController` (their laws in
  pt_loop.c, their memory carried in and out). Other controllers (PID, the Python self-tuner) need the Python loop.

The twin always integrates on the C port here, whichever integrator the `Rig` was built with (numba agrees with it
to rounding: tests/rig/test_c_twin.py).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from typing import Any

import cffi
import numpy as np

from pneutune import native
from pneutune.control import PolePlacementController, ProportionalController
from pneutune.measurement import Measurement

__all__ = [
    "COLUMNS",
    "ApproachPlan",
    "LibraryNotBuilt",
    "available",
    "c_kind",
    "library_path",
    "preview_shape",
    "run_loop",
]

CDEF = """
size_t pt_ffi_loop_sizeof(int what);
int pt_ffi_loop_run(const double *rig_packed, size_t n_packed, const double *setting, size_t n_setting,
                    const void *str_params, void *str, double *twin, size_t n_twin, double *pp_state, size_t n_pp,
                    const double *reference_mm, const double *reference_ahead_mm, const double *noise, size_t n,
                    double *trace, size_t *done, const uint8_t *approach);
"""

#: pt_ffi_loop_sizeof codes (embedded/src/pt_loop_ffi.c LFFI_*).
SIZEOF_STR_PARAMS, SIZEOF_STR, SIZEOF_NSETTING, SIZEOF_NTWIN, SIZEOF_NPP, SIZEOF_NCOL, SIZEOF_PP_MAX = range(7)
#: Longest F, G, Ao of the pole-placement law in C (PT_LOOP_PP_MAX).
PP_MAX = 16
#: pt_ffi_loop_run's setting vector, in order (embedded/src/pt_loop_ffi.c S_*).
SETTING = (
    (
        "sample_time_s",
        "substeps",
        "p_top_kpa",
        "adc_bits",
        "adc_range_v",
        "noise_position_mm",
        "noise_p1_kpa",
        "noise_p2_kpa",
        "noise_force_n",
        "mass_kg",
        "valve_p_eq_kpa",
        "valve_rod_gain",
        "valve_p_top_kpa",
        "valve_u_min_kpa",
        "valve_u_max_kpa",
        "regulator_v_min",
        "regulator_v_max",
        "regulator_p_max_kpa",
        "delay_samples",
        "kind",
        "preview_samples",
        "bumpless_start",
        "kp",
        "balance_kpa",
        "u_min_kpa",
        "u_max_kpa",
        "n_f",
        "n_g",
        "n_ao",
        "anti_windup",
    )
    + tuple(f"f{i}" for i in range(PP_MAX))
    + tuple(f"g{i}" for i in range(PP_MAX))
    + tuple(f"ao{i}" for i in range(PP_MAX))
    + ("preview_full",)  # issue 22: reference_ahead_mm holds the whole preview (slow tracking by pulses)
    + ("approach_friction_up_kpa", "approach_friction_down_kpa")  # an approach's end_approach (ApproachPlan)
)
_S = {name: i for i, name in enumerate(SETTING)}
#: The twin's state vector: y (6), mode, diag (3), k, the last reading (8: Measurement's fields but the time).
NTWIN = 6 + 1 + 3 + 1 + 8
#: The trace's columns, in pneutune.simulation.TRACE_COLUMNS' order (pt_loop.h PT_LOOP_*; checked there).
COLUMNS = (
    "time_s",
    "reference_mm",
    "position_mm",
    "p1_kpa",
    "p2_kpa",
    "force_n",
    "u_prime_kpa",
    "u1_volts",
    "u2_volts",
    "true_position_mm",
    "true_velocity_mm_s",
    "true_friction_n",
    "a1",
    "b2",
    "balance_kpa",
    "rejected_designs",
)
#: pt_loop_kind.
KIND_STR, KIND_P, KIND_PP = 0, 1, 2
#: An approach's per-sample flags (pt_loop.h PT_LOOP_APPROACH_*; `pneutune.loop.approach.ApproachStep`): the sample
#: is on the slide, its estimator held (pt_str_gap), the approach ends here upwards / downwards (pt_str_end_approach).
APPROACH_SLIDE, APPROACH_GAP, APPROACH_END_UP, APPROACH_END_DOWN = 1, 2, 4, 8


@dataclass(frozen=True)
class ApproachPlan:
    """A run's approach, planned before it by the Python loop's rule (`pneutune.simulation.plan_approach`)."""

    reference_mm: np.ndarray  #: the shaped reference the controller gets at each sample (the slide, then the run's)
    reference_ahead_mm: np.ndarray | None  #: what its preview passes (as `references` lays it out), or None
    steps: np.ndarray  #: uint8, one per sample: APPROACH_* flags
    friction_kpa: tuple[float, float]  #: the sliding friction (up, down; kPa of u'), NaN when not known


LIB_STEM = "libpneutune_loop"
LIB_NAME = native.lib_filename(LIB_STEM)

ffi = cffi.FFI()
ffi.cdef(CDEF)

#: libpneutune_loop is missing or out of step with this binding (one class for every C library).
LibraryNotBuilt = native.LibraryNotBuilt


def library_path():
    """Path of libpneutune_loop; LibraryNotBuilt naming the directories searched if absent."""
    path = native.find(LIB_STEM)
    if path is None:
        raise LibraryNotBuilt(native.not_found_message(LIB_STEM, "the C closed loop's shared library"))
    return path


def available() -> bool:
    """True when libpneutune_loop has been built."""
    return native.find(LIB_STEM) is not None


@cache
def load() -> Any:  # cffi's library object: its functions come from CDEF, untyped
    """The loaded library (cached); checks its layout against this binding and the self-tuner's blocks against
    libpneutune's (CSelfTuningController allocates them; the loop steps them in place)."""
    from pneutune.embedded import _ffi as core_ffi

    path = library_path()
    lib = ffi.dlopen(str(path))
    core = core_ffi.load("double")
    for what, code, want in (
        ("setting", SIZEOF_NSETTING, len(SETTING)),
        ("twin state", SIZEOF_NTWIN, NTWIN),
        ("pole placement state", SIZEOF_NPP, 3 * PP_MAX),
        ("trace columns", SIZEOF_NCOL, len(COLUMNS)),
        ("pole placement length", SIZEOF_PP_MAX, PP_MAX),
        ("pt_str_params", SIZEOF_STR_PARAMS, core.pt_ffi_sizeof(core_ffi.SIZEOF_STR_PARAMS)),
        ("pt_str", SIZEOF_STR, core.pt_ffi_sizeof(core_ffi.SIZEOF_STR)),
    ):
        got = lib.pt_ffi_loop_sizeof(code)
        if got != want:
            raise LibraryNotBuilt(
                f"{path} is out of step with pneutune ({what}: {got} in the loop, {want} here): "
                "rebuild it with `make -C embedded all`"
            )
    return lib


def c_kind(controller: Any) -> int | None:
    """The C port of `controller` (KIND_STR, KIND_P, KIND_PP), or None when it has none."""
    from pneutune.embedded import CSelfTuningController

    if isinstance(controller, CSelfTuningController):
        return KIND_STR if controller.precision == "double" else None
    if type(controller) is ProportionalController:
        return KIND_P
    if type(controller) is PolePlacementController:
        return KIND_PP
    return None


def _pointer(cdata: Any) -> Any:
    """A pointer of another cffi instance (libpneutune's blocks) as this binding's ``void *``."""
    from pneutune.embedded._ffi import ffi as core_ffi

    return ffi.cast("void *", int(core_ffi.cast("uintptr_t", cdata)))


def _setting(rig: Any, controller: Any, kind: int, valve_map: Any, delay_samples: int) -> np.ndarray:
    """The setting vector of one run (SETTING's order)."""
    p = rig.params
    reg = valve_map.regulator
    s = np.zeros(len(SETTING))
    vals: dict[str, float] = {
        "sample_time_s": p.sample_time,
        "substeps": p.substeps,
        "p_top_kpa": rig._p_top_kpa,
        "adc_bits": p.adc_bits,
        "adc_range_v": p.adc_range_v,
        "noise_position_mm": rig._sig[0],
        "noise_p1_kpa": rig._sig[1],
        "noise_p2_kpa": rig._sig[2],
        "noise_force_n": rig._sig[3],
        "mass_kg": p.mass_kg,
        "valve_p_eq_kpa": valve_map.p_eq_kpa,
        "valve_rod_gain": valve_map.rod_gain,
        "valve_p_top_kpa": valve_map._p_top,
        "valve_u_min_kpa": valve_map.u_prime_min_kpa,
        "valve_u_max_kpa": valve_map.u_prime_max_kpa,
        "regulator_v_min": reg.v_min,
        "regulator_v_max": reg.v_max,
        "regulator_p_max_kpa": reg.p_max_kpa,
        "delay_samples": delay_samples,
        "kind": kind,
    }
    if kind == KIND_STR:
        vals["preview_samples"] = controller.preview_samples
        vals["bumpless_start"] = float(bool(controller.config.bumpless_start))
        vals["preview_full"] = float(_full_preview(controller))
    else:
        vals["balance_kpa"] = controller.balance_kpa
        vals["u_min_kpa"], vals["u_max_kpa"] = controller.limits_kpa
    if kind == KIND_P:
        vals["kp"] = controller.kp
    if kind == KIND_PP:
        f, g, ao = controller._f, controller._g, controller._ao
        if max(len(f), len(g), len(ao)) > PP_MAX:
            raise ValueError(f"impl='c' runs pole placement with F, G, Ao of at most {PP_MAX} coefficients")
        vals.update(n_f=len(f), n_g=len(g), n_ao=len(ao), anti_windup=float(controller.anti_windup))
        for name, poly in (("f", f), ("g", g), ("ao", ao)):
            for i, v in enumerate(poly):
                vals[f"{name}{i}"] = float(v)
    for name, v in vals.items():
        s[_S[name]] = v
    return s


def _pp_state(controller: Any) -> np.ndarray:
    """PolePlacementController's memory (_e, _ua, _v) as pt_loop_pp_state."""
    out = np.zeros(3 * PP_MAX)
    for j, hist in enumerate((controller._e, controller._ua, controller._v)):
        out[j * PP_MAX : j * PP_MAX + len(hist)] = hist
    return out


def _pp_restore(controller: Any, state: np.ndarray) -> None:
    """The memory the run left back into the PolePlacementController (lists of floats, as its own step keeps)."""
    for j, name in enumerate(("_e", "_ua", "_v")):
        hist = getattr(controller, name)
        hist[:] = state[j * PP_MAX : j * PP_MAX + len(hist)].tolist()


def preview_shape(controller: Any) -> tuple[int, bool]:
    """(samples ahead, whole): the preview the loop hands `controller` at each sample — none (0) but for a
    self-tuner; with ``whole`` all of it (`references`' ``full``), else the one value `ahead` samples on."""
    if c_kind(controller) != KIND_STR:
        return 0, False
    return int(controller.preview_samples), _full_preview(controller)


def _full_preview(controller: Any) -> bool:
    """True when the self-tuner reads its whole preview (slow tracking by pulses, issue 22): the loop then hands it
    the reference 1 .. preview_samples samples ahead at each sample (`references` with ``full``)."""
    return bool(getattr(controller, "_track", False)) and int(controller.preview_samples) > 0


def references(
    reference_mm: Callable[[float], float], n: int, ts: float, ahead: int, full: bool = False
) -> tuple[np.ndarray, Any]:
    """(r, r_ahead): the reference the Python loop gives the controller at each of `n` samples, ``0 + reference(k
    Ts)`` (an unsupervised run: origin 0 mm, no soft limits, no lift-off), and with `ahead` > 0 the one `ahead`
    samples later that its preview passes (``reference(k Ts + ahead Ts)``, as `_ReferenceShaper.ahead`); else None.
    With `full` the whole preview instead: row k the references ``reference(k Ts + i Ts)``, i = 1 .. `ahead`
    (n x ahead, row-major)."""
    origin = 0.0
    vals = getattr(reference_mm, "values", None)  # a reference that evaluates arrays bit for bit (Reference.values)
    t = np.arange(n) * ts  # k * Ts, as float(k) * Ts
    r = vals(t) if vals is not None else None
    if r is None:
        r = np.fromiter((origin + reference_mm(k * ts) for k in range(n)), dtype=float, count=n)
    else:
        r = origin + r
    if not ahead:
        return r, None
    if full:
        cols = [_ahead_column(reference_mm, vals, t, n, ts, i, origin) for i in range(1, ahead + 1)]
        return r, np.ascontiguousarray(np.column_stack(cols))
    ra = vals(t + ahead * ts) if vals is not None else None
    if ra is None:
        ra = np.fromiter((origin + reference_mm(k * ts + ahead * ts) for k in range(n)), dtype=float, count=n)
    else:
        ra = origin + ra
    return r, ra


def _ahead_column(reference_mm: Any, vals: Any, t: np.ndarray, n: int, ts: float, i: int, origin: float) -> np.ndarray:
    """The reference `i` samples after each of the `n` samples, as `references` evaluates its one column."""
    ra = vals(t + i * ts) if vals is not None else None
    if ra is None:
        return np.fromiter((origin + reference_mm(k * ts + i * ts) for k in range(n)), dtype=float, count=n)
    return np.asarray(origin + ra, dtype=float)


def run_loop(
    rig: Any,
    controller: Any,
    valve_map: Any,
    reference_mm: Callable[[float], float],
    n: int,
    *,
    delay_samples: int = 0,
    plan: ApproachPlan | None = None,
) -> dict[str, np.ndarray]:
    """`n` samples of the closed loop in C from the rig's current state: the trace's columns (`COLUMNS`).

    `controller` must have a C port (`c_kind`): TypeError otherwise. The rig and the controller are left as the
    Python loop leaves them. ValueError, as the controller's own step raises it, for a non-finite reference.
    `plan`: an approach (`pneutune.simulation.plan_approach`): its shaped references replace `reference_mm`'s, and
    its steps hold the self-tuner's estimator and restart its balance at the samples the Python loop does.
    """
    kind = c_kind(controller)
    if kind is None:
        raise TypeError(
            "impl='c' runs CSelfTuningController (double), ProportionalController or PolePlacementController, "
            f"got {type(controller).__name__}: use impl='python'"
        )
    if isinstance(delay_samples, bool) or int(delay_samples) != delay_samples or delay_samples < 0:
        raise ValueError(f"delay_samples must be a whole number >= 0, got {delay_samples!r}")
    lib = load()
    ts = float(rig.params.sample_time)
    last = rig.last_measurement
    ahead, full = preview_shape(controller)
    if plan is None:
        r, ra = references(reference_mm, n, ts, ahead, full=full)
    else:
        r, ra = plan.reference_mm, plan.reference_ahead_mm
        if len(r) != n or len(plan.steps) != n:
            raise ValueError(f"the approach's plan is for {len(r)} samples, the run has {n}")
    setting = _setting(rig, controller, kind, valve_map, int(delay_samples))
    if plan is not None:
        setting[_S["approach_friction_up_kpa"]], setting[_S["approach_friction_down_kpa"]] = plan.friction_kpa
        steps = np.ascontiguousarray(plan.steps, dtype=np.uint8)
    packed = np.ascontiguousarray(rig._P, dtype=float)
    twin = _twin_state(rig, last)
    k0 = rig._k
    pp = _pp_state(controller) if kind == KIND_PP else np.zeros(3 * PP_MAX)
    noise = rig.draw_noise(n)
    trace = np.empty((len(COLUMNS), n))
    done = ffi.new("size_t *")
    if kind == KIND_STR:
        sp, st = _pointer(controller._params), _pointer(controller._state)
    else:
        sp = st = ffi.NULL
    status = lib.pt_ffi_loop_run(
        ffi.from_buffer("double[]", packed),
        len(packed),
        ffi.from_buffer("double[]", setting),
        len(setting),
        sp,
        st,
        ffi.from_buffer("double[]", twin),
        NTWIN,
        ffi.from_buffer("double[]", pp),
        len(pp),
        ffi.from_buffer("double[]", r),
        ffi.from_buffer("double[]", ra) if ra is not None else ffi.NULL,
        ffi.from_buffer("double[]", noise),
        n,
        ffi.from_buffer("double[]", trace),
        done,
        ffi.from_buffer("uint8_t[]", steps) if plan is not None else ffi.NULL,
    )
    k = int(done[0])
    if kind == KIND_PP:
        _pp_restore(controller, pp)
    steps = int(twin[10]) - k0
    reading = Measurement((k0 + steps) * ts, *(float(v) for v in twin[11:19]))
    rig.adopt(twin[0:6], int(twin[6]), twin[7:10], steps, reading)
    if status != 0:  # the controller refused sample k (as its Python step raises), or the setting
        _raise_refusal(status, k, n, r, ra, twin)
    return {c: trace[i] for i, c in enumerate(COLUMNS)}


def _twin_state(rig: Any, last: Any) -> np.ndarray:
    """pt_ffi_loop_run's twin block: the state, mode, diagnostics, sample count and last reading of `rig`."""
    twin = np.empty(NTWIN)
    twin[0:6] = rig._y
    twin[6] = rig._mode
    twin[7:10] = rig._diag
    twin[10] = rig._k
    twin[11:19] = (
        last.position_mm,
        last.p1_kpa,
        last.p2_kpa,
        last.force_n,
        last.position_v,
        last.p1_v,
        last.p2_v,
        last.force_v,
    )
    return twin


def _raise_refusal(status: int, k: int, n: int, r: np.ndarray, ra: np.ndarray | None, twin: np.ndarray) -> None:
    """The error the Python step would have raised at sample k, or a RuntimeError for a refused setting."""
    if k < n and not math.isfinite(r[k]):
        raise ValueError(f"reference_mm must be finite, got {float(r[k])!r}")
    if k < n and ra is not None:  # one value per sample, or the whole preview's row (issue 22)
        bad = [float(v) for v in np.atleast_1d(ra[k]) if not math.isfinite(v)]
        if bad:
            raise ValueError(f"the reference previewed must be finite, got {bad[0]!r}")
    if k < n and not math.isfinite(twin[11]):
        raise ValueError(f"position_mm must be finite, got {float(twin[11])!r}")
    raise RuntimeError(f"pt_loop_run refused its setting (status {status})")  # a bug of this binding
