"""Loading the C core's shared library (cffi ABI mode: no compiler is called at import or at run time).

``libpneutune`` (pt_real = double) and ``libpneutune_f32`` (pt_real = float) come in the wheel
(``pneutune/_lib``, compiled by setup.py) or, in a source checkout, from ``make -C embedded all``
(``embedded/build``, run by the top-level ``make test`` / ``make reproduce``); ``pneutune.native``
has the search order (``$PNEUTUNE_EMBEDDED_LIBDIR`` first). ``load`` checks that the library is the
precision asked for (its ``pt_version`` symbol carries the float build's ``_f32`` suffix), of this
package's version, and of the layout this binding packs.

The library's entry points for Python (embedded/src/pt_ffi.c) take doubles and opaque pointers
only, so nothing here depends on the layout of the C structs.
"""

from __future__ import annotations

import warnings
from functools import cache
from pathlib import Path

import cffi

from pneutune import __version__, native
from pneutune.embedded import config_fields

CDEF = """
long pt_version(void);
long pt_version_f32(void);
size_t pt_ffi_sizeof(int what);
int pt_ffi_str_init(void *params, void *state, const double *am, unsigned n_am, const double *ao, unsigned n_ao,
                    const double *x, unsigned n_x, const int *flags, unsigned n_flags);
void pt_ffi_str_reset(const void *params, void *state);
void pt_ffi_str_gap(void *state);
int pt_ffi_str_step(const void *params, void *state, double reference_mm, double position_mm, double *u_prime_kpa);
int pt_ffi_str_step_preview(const void *params, void *state, double reference_mm, double reference_ahead_mm,
                            double position_mm, double *u_prime_kpa);
int pt_ffi_str_step_preview_n(const void *params, void *state, double reference_mm, const double *reference_ahead_mm,
                              unsigned n_ahead, double position_mm, double *u_prime_kpa);
int pt_ffi_str_start(const void *params, void *state, double position_mm, double balance_kpa);
int pt_ffi_str_end_approach(const void *params, void *state, double p1_kpa, double p2_kpa, int direction,
                            double friction_kpa);
double pt_ffi_held_balance_kpa(double p1_kpa, double p2_kpa);
int pt_ffi_str_observe(const void *params, void *state, double position_mm, double p1_kpa, double p2_kpa);
int pt_ffi_str_run(const void *params, void *state, const double *reference_mm, const double *position_mm, size_t n,
                   double *u_prime_kpa, double *readout, size_t readout_stride);
void pt_ffi_str_read(const void *params, const void *state, double *out);
void pt_ffi_str_params_read(const void *params, double *out);
double pt_bench_str(const void *params, void *state, const double *reference_mm, const double *position_mm,
                    size_t n, size_t repeats, double *checksum);
"""

#: pt_ffi_sizeof codes (embedded/src/pt_ffi.c).
(
    SIZEOF_REAL,
    SIZEOF_STR_PARAMS,
    SIZEOF_STR,
    SIZEOF_RLS_PARAMS,
    SIZEOF_RLS,
    SIZEOF_READOUT,
    SIZEOF_W,
    SIZEOF_MAX_DELAY,
    SIZEOF_N_X,
    SIZEOF_N_FLAGS,
    SIZEOF_PARAMS_READOUT,
    SIZEOF_STR_WORK,
) = range(12)

#: Width of the C core's polynomial and history rows (PT_W); `load` checks the library agrees.
W = 8

#: pt_ffi_str_init's x and flags, in order: the one table (`pneutune.embedded.config_fields`, which also writes
#: embedded/src/pt_config_fields.h, the X_ / FL_ enums pt_ffi.c unpacks with).
STR_X, STR_FLAGS = config_fields.STR_X, config_fields.STR_FLAGS

#: Names of pt_ffi_str_read's output entries, in order (embedded/src/pt_ffi.c, RO_*).
READOUT = (
    ["a1", "b2", "balance_kpa"]
    + [f"f{i}" for i in range(W)]
    + [f"g{i}" for i in range(W)]
    + [f"t{i}" for i in range(W)]
    + ["kappa", "design_ok", "accepted", "rejected", "reason", "samples", "theta0", "theta1", "theta2"]
    + [f"p{i}{j}" for i in range(3) for j in range(3)]
    + [
        "error",
        "prediction",
        "gain0",
        "gain1",
        "gain2",
        "n_updates",
        "n_skipped",
        "n_resets",
        "n_trace_clamps",
        "v0_kpa",
        "last_rejected_sample",
        "window",
        "gated",
        "friction_direction",
        "friction_c_up_kpa",
        "friction_c_down_kpa",
        "friction_comp_kpa",
        "friction_extra_kpa",
        "fine_mode",
        "fine_pulses",
        "fine_h_up_kpa",
        "fine_h_down_kpa",
        "observer_coulomb_kpa",
        "pulse_active",
        "pulse_pulses",
        "pulse_h_up_kpa",
        "pulse_h_down_kpa",
    ]
)
RO = {name: i for i, name in enumerate(READOUT)}

#: Names of pt_ffi_str_params_read's output: the packing as the C parameters hold it, Am, Ao, len F, len G.
PARAMS_READOUT = (
    list(STR_X) + list(STR_FLAGS) + [f"am{i}" for i in range(W)] + [f"ao{i}" for i in range(W)] + ["n_f", "n_g"]
)
PR = {name: i for i, name in enumerate(PARAMS_READOUT)}

#: pt_status codes (include/pneutune.h).
STATUS = {0: "PT_OK", -1: "PT_ERR_ARG", -2: "PT_ERR_SINGULAR", -3: "PT_ERR_DEGREE", -4: "PT_ERR_DESIGN"}

#: Library stems per precision (pneutune.native adds the platform's suffix).
LIB_STEMS = {"double": "libpneutune", "float": "libpneutune_f32"}
LIB_NAMES = {k: native.lib_filename(v) for k, v in LIB_STEMS.items()}
#: The C core's files under embedded/src, one per group (embedded/Makefile CORE_SRC, setup.py CORE_SRC; the
#: controller FMU's sources): version and status names, valve map, polynomials, estimator, self-tuner,
#: friction compensation, supervisor, fine positioning and the friction observer (issue 22); src/pt_internal.h is
#: what they share.
CORE_SOURCES = (
    "pt_util.c",
    "pt_valves.c",
    "pt_poly.c",
    "pt_rls.c",
    "pt_str.c",
    "pt_friction.c",
    "pt_supervisor.c",
    "pt_fine.c",
    "pt_observer.c",
    "pt_pulse.c",
)
#: The C sources the libraries are built from (for the stale-build warning in a source checkout).
SOURCES = [f"src/{name}" for name in CORE_SOURCES] + [
    "src/pt_internal.h",
    "include/pneutune.h",
    "src/pt_ffi.c",
    config_fields.HEADER_PATH,
]


def version_number(version: str = __version__) -> int:
    """PT_VERSION_NUMBER for a version string: "0.2.0" -> 200 (major * 10000 + minor * 100 + patch)."""
    major, minor, patch = (int(x) for x in version.split("+")[0].split(".")[:3])
    return major * 10000 + minor * 100 + patch


ffi = cffi.FFI()
ffi.cdef(CDEF)


#: The C core's shared library is missing or of the other precision (one class for every C library).
LibraryNotBuilt = native.LibraryNotBuilt


def search_dirs() -> list[Path]:
    """Directories searched for the shared libraries, in order (pneutune.native.search_dirs)."""
    return native.search_dirs()


def library_path(precision: str = "double") -> Path:
    """Path of the shared library for `precision` ("double" or "float"); LibraryNotBuilt if absent."""
    if precision not in LIB_NAMES:
        raise ValueError(f"precision must be 'double' or 'float', got {precision!r}")
    name = LIB_NAMES[precision]
    for d in search_dirs():
        if (d / name).is_file():
            return d / name
    raise LibraryNotBuilt(native.not_found_message(LIB_STEMS[precision], "the C core's shared library"))


def _library_version(lib, precision: str) -> int:
    """pt_version() of a loaded library; LibraryNotBuilt when it is the other precision's build."""
    try:
        return int(lib.pt_version() if precision == "double" else lib.pt_version_f32())
    except AttributeError:  # cffi: the symbol is not in this library
        other = "float" if precision == "double" else "double"
        raise LibraryNotBuilt(
            f"the {precision} C core was asked for, but this library is the {other} build "
            "(its symbols carry the other precision's names)"
        ) from None


@cache
def load(precision: str = "double"):
    """The loaded library (cached per precision). Warns when it is older than the C sources."""
    path = library_path(precision)
    if native.stale(path, SOURCES):
        warnings.warn(f"{path} is older than the C sources: run `make -C embedded all`", RuntimeWarning, stacklevel=3)
    lib = ffi.dlopen(str(path))
    version = _library_version(lib, precision)
    if version != version_number():
        raise LibraryNotBuilt(
            f"{path} is version {version} of the C core, this package is {__version__} "
            f"({version_number()}): rebuild it (`make -C embedded all`) or reinstall"
        )
    want = 8 if precision == "double" else 4
    got = lib.pt_ffi_sizeof(SIZEOF_REAL)
    if got != want:
        raise LibraryNotBuilt(f"{path} has pt_real of {got} bytes, expected {want} ({precision})")
    layout = {
        "PT_W": (SIZEOF_W, W),
        "x": (SIZEOF_N_X, len(STR_X)),
        "flags": (SIZEOF_N_FLAGS, len(STR_FLAGS)),
        "readout": (SIZEOF_READOUT, len(READOUT)),
        "params readout": (SIZEOF_PARAMS_READOUT, len(PARAMS_READOUT)),
    }
    for what, (code, n) in layout.items():
        if lib.pt_ffi_sizeof(code) != n:
            raise LibraryNotBuilt(
                f"{path} is out of step with this binding ({what}: {lib.pt_ffi_sizeof(code)} "
                f"in C, {n} here): rebuild it with `make -C embedded all`"
            )
    return lib
