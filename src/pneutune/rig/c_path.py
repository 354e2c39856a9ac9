"""The twin's physics on the C99 port (embedded/include/pt_rig.h), for `Rig(..., integrator="c")`.

The C twin mirrors `pneutune.rig.core` operation for operation; tests/rig/test_c_twin.py holds it in
lockstep with the numba twin. The shared library ``libpneutune_rig`` comes in the wheel
(``pneutune/_lib``) or, in a source checkout, from ``make -C embedded all`` (``embedded/build``);
it is looked for where the controller core's libraries are (``pneutune.native``).
cffi ABI mode: no compiler is needed at import or at run time, and nothing here depends on the
layout of the C structs (the binding allocates the sizes the library reports).

This module imports nothing from the rest of pneutune but ``pneutune.native`` (the rig room stays
independent).
"""

from __future__ import annotations

from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cffi
import numpy as np

from pneutune import native
from pneutune.rig import core

if TYPE_CHECKING:
    from pneutune.rig.params import RigParams

CDEF = """
size_t pt_ffi_rig_sizeof(int what);
int pt_ffi_rig_params(void *params, const double *packed, size_t n);
int pt_ffi_rig_config(const double *fields, size_t n, double *packed);
int pt_ffi_rig_advance(const void *params, void *work, double *y, int *mode, double r1_set_pa, double r2_set_pa,
                       double duration_s, unsigned nsub, double *diag);
int pt_ffi_rig_update_mode(const void *params, double *y, int mode);
void pt_ffi_rig_diagnostics(const void *params, const double *y, int mode, double *diag);
double pt_ffi_rig_setpoint_pa_abs(double volts, double p_top_kpa);
int pt_ffi_rig_channel_read(int which, unsigned adc_bits, double adc_range_v, double value, double *reading,
                            double *volts);
"""

#: pt_ffi_rig_sizeof codes (embedded/src/pt_rig_ffi.c).
SIZEOF_PARAMS, SIZEOF_WORK, SIZEOF_NPARAM, SIZEOF_NSTATE, SIZEOF_NCONFIG = range(5)

#: pt_rig_config's fields in declaration order: the RigParams fields the C twin takes (pt_ffi_rig_config).
CONFIG_FIELDS = (
    "bore_mm",
    "stroke_mm",
    "sample_time",
    "substeps",
    "mass_kg",
    "piston_mass_kg",
    "supply_kpa",
    "temperature_k",
    "polytropic_n",
    "dead_volume_cap_cm3",
    "dead_volume_rod_cm3",
    "regulator_lag_s",
    "sonic_conductance_dm3_s_bar",
    "critical_ratio",
    "opening_band_kpa",
    "stiction",
    "coulomb_n",
    "breakaway_n",
    "coulomb_n_per_kpa",
    "breakaway_n_per_kpa",
    "stribeck_velocity_mm_s",
    "viscous_n_s_m",
    "smooth_velocity_mm_s",
)
#: RigParams fields that are not physics of the C twin: the label and the sensors (noise, DAQ), which
#: Rig keeps in Python (and the plant FMU in its wrapper).
NOT_IN_CONFIG = ("name", "position_noise_mm", "pressure_noise_kpa", "force_noise_n", "adc_bits", "adc_range_v")

LIB_STEM = "libpneutune_rig"
LIB_NAME = native.lib_filename(LIB_STEM)

ffi = cffi.FFI()
ffi.cdef(CDEF)


#: libpneutune_rig is missing or out of step with pneutune.rig (one class for every C library).
LibraryNotBuilt = native.LibraryNotBuilt


def search_dirs() -> list[Path]:
    """Directories searched for the twin's shared library, in order (pneutune.native.search_dirs)."""
    return native.search_dirs()


def library_path() -> Path:
    """Path of libpneutune_rig; LibraryNotBuilt naming the directories searched if absent."""
    for d in search_dirs():
        if (d / LIB_NAME).is_file():
            return d / LIB_NAME
    raise LibraryNotBuilt(native.not_found_message(LIB_STEM, "the C twin's shared library"))


@cache
def load() -> Any:  # cffi's library object: its functions come from CDEF, untyped
    """The loaded library (cached); checks that its layout matches pneutune.rig.core."""
    path = library_path()
    lib = ffi.dlopen(str(path))
    for what, code, want in (
        ("NPARAM", SIZEOF_NPARAM, core.NPARAM),
        ("NSTATE", SIZEOF_NSTATE, core.NSTATE),
        ("config fields", SIZEOF_NCONFIG, len(CONFIG_FIELDS)),
    ):
        got = lib.pt_ffi_rig_sizeof(code)
        if got != want:
            raise LibraryNotBuilt(
                f"{path} is out of step with pneutune.rig ({what}: {got} in C, {want} here): "
                "rebuild it with `make -C embedded all`"
            )
    return lib


def available() -> bool:
    """True when libpneutune_rig.so has been built."""
    try:
        library_path()
    except LibraryNotBuilt:
        return False
    return True


def config_vector(params: RigParams) -> np.ndarray:
    """The RigParams fields pt_rig_config holds, in its order (CONFIG_FIELDS), as doubles."""
    return np.array([float(getattr(params, name)) for name in CONFIG_FIELDS])


def packed_from_config(params: RigParams) -> np.ndarray:
    """RigParams.packed() as the C twin computes it from the fields (pt_rig_params_init)."""
    lib = load()
    f = config_vector(params)
    out = np.zeros(core.NPARAM)
    st = lib.pt_ffi_rig_config(ffi.from_buffer("double[]", f), len(f), ffi.from_buffer("double[]", out))
    if st != 0:
        raise ValueError(f"the C twin refused the parameters (status {st})")
    return out


class CPhysics:
    """The twin's physics on the C library, with core's calling convention (y, mode, P arrays).

    One per Rig: it owns the C parameter block (set from `RigParams.packed()`) and the RK4 scratch.
    """

    def __init__(self) -> None:
        self._lib = lib = load()
        self._params = ffi.new("char[]", lib.pt_ffi_rig_sizeof(SIZEOF_PARAMS))
        self._work = ffi.new("char[]", lib.pt_ffi_rig_sizeof(SIZEOF_WORK))
        self._mode = ffi.new("int *")

    def set_params(self, packed: np.ndarray) -> None:
        """Load a RigParams.packed() vector into the C parameter block."""
        p = np.ascontiguousarray(packed, dtype=float)
        st = self._lib.pt_ffi_rig_params(self._params, ffi.from_buffer("double[]", p), len(p))
        if st != 0:
            raise ValueError("the C twin refused the packed parameters (non-finite or wrong length)")

    def advance(
        self, y: np.ndarray, mode: int, r1_set: float, r2_set: float, duration: float, nsub: int, diag: np.ndarray
    ) -> int:
        """core.advance on the C twin: y and diag updated in place; returns the new mode."""
        self._mode[0] = mode
        st = self._lib.pt_ffi_rig_advance(
            self._params,
            self._work,
            ffi.from_buffer("double[]", y),
            self._mode,
            r1_set,
            r2_set,
            duration,
            nsub,
            ffi.from_buffer("double[]", diag),
        )
        if st != 0:
            raise ValueError(
                f"pt_rig_advance refused its arguments (set-points {r1_set!r}, {r2_set!r} Pa, "
                f"duration {duration!r} s, {nsub!r} sub-steps)"
            )
        return int(self._mode[0])

    def update_mode(self, y: np.ndarray, mode: int) -> int:
        """core.update_mode on the C twin (y updated in place)."""
        return int(self._lib.pt_ffi_rig_update_mode(self._params, ffi.from_buffer("double[]", y), int(mode)))

    def diagnostics(self, y: np.ndarray, mode: int, diag: np.ndarray) -> None:
        """core.diagnostics on the C twin."""
        self._lib.pt_ffi_rig_diagnostics(
            self._params, ffi.from_buffer("double[]", y), int(mode), ffi.from_buffer("double[]", diag)
        )
