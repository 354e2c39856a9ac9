"""The C libraries in the wheel: setuptools compiles embedded/ into pneutune/_lib (metadata: pyproject.toml).

Four plain shared libraries, loaded by cffi in ABI mode (no Python C API, no compiler at run time):

  libpneutune       the controller core + FFI shim, pt_real = double  (embedded/src/pt_*.c: CORE_SRC, pt_ffi.c)
  libpneutune_f32   the same with -DPT_REAL_FLOAT                      (symbols suffixed _f32)
  libpneutune_rig   the twin + its FFI shim, double                    (embedded/src/pt_rig.c, pt_rig_ffi.c)
  libpneutune_loop  the whole closed loop (issue 27), double: the core, the twin, the loop and its FFI shim
                    (CORE_SRC, pt_rig.c, pt_loop.c, pt_loop_ffi.c)

Flags as embedded/Makefile's: C99, -O3, -ffp-contract=off and never -ffast-math, so that the wheel's
libraries round exactly as the Python reference does (the lockstep tests hold the make build bit for bit).
The libraries do not depend on the Python ABI, so the wheel is tagged py3-none-<platform>.

An editable install (`pip install -e .`, what `make test` does) compiles the same four libraries into the
source tree, src/pneutune/_lib (setuptools builds extensions in place in editable mode), so `pneutune
simulate --impl c` works after a bare `pip install -e .`; `make -C embedded all` builds embedded/build, which
pneutune.native searches first (the C tests' own build, rebuilt on every change to the sources).
"""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext
from setuptools.command.build_py import build_py

try:
    from setuptools.command.bdist_wheel import bdist_wheel
except ImportError:  # setuptools < 70.1
    from wheel.bdist_wheel import bdist_wheel

SUFFIX = ".dll" if sys.platform == "win32" else ".dylib" if sys.platform == "darwin" else ".so"
#: The C core, one file per group (embedded/Makefile CORE_SRC, pneutune.embedded._ffi.CORE_SOURCES; a test checks
#: the three agree).
CORE_SRC = [
    f"embedded/src/{name}.c"
    for name in (
        "pt_util",
        "pt_valves",
        "pt_poly",
        "pt_rls",
        "pt_str",
        "pt_friction",
        "pt_supervisor",
        "pt_fine",
        "pt_observer",
        "pt_pulse",
    )
]
CORE = [*CORE_SRC, "embedded/src/pt_ffi.c"]
TWIN = ["embedded/src/pt_rig.c", "embedded/src/pt_rig_ffi.c"]
LOOP = [*CORE_SRC, "embedded/src/pt_rig.c", "embedded/src/pt_loop.c", "embedded/src/pt_loop_ffi.c"]
HEADERS = [
    "embedded/include/pneutune.h",
    "embedded/include/pt_rig.h",
    "embedded/include/pt_loop.h",
    "embedded/src/pt_internal.h",
    "embedded/src/pt_config_fields.h",
]


class CLibrary(Extension):
    """A plain C shared library (no Python module init), installed as pneutune/_lib/<name><SUFFIX>."""

    def __init__(self, name: str, sources: list[str], macros: list[tuple[str, str | None]] | None = None):
        super().__init__(
            f"pneutune._lib.{name}",
            sources=sources,
            include_dirs=["embedded/include"],
            define_macros=macros or [],
            libraries=[] if sys.platform == "win32" else ["m"],
            depends=HEADERS,
        )


class BuildCLibraries(build_ext):
    """build_ext for CLibrary: the embedded Makefile's flags, no PyInit export, no libpython."""

    def get_ext_filename(self, fullname: str) -> str:
        return os.path.join(*fullname.split(".")) + SUFFIX

    def get_export_symbols(self, ext: Extension) -> list[str]:
        return []  # every non-static function is exported; there is no PyInit_<name>

    def get_libraries(self, ext: Extension) -> list[str]:
        return list(ext.libraries)  # never libpython: cffi dlopens these from any interpreter

    def run(self) -> None:
        if getattr(self, "editable_mode", False):
            # the in-place copy of an editable install needs the directory: _lib is not a Python package
            Path("src/pneutune/_lib").mkdir(exist_ok=True)
        super().run()

    def build_extension(self, ext: Extension) -> None:
        if self.compiler.compiler_type == "msvc":
            ext.extra_compile_args = ["/fp:precise", "/O2"]
        else:
            ext.extra_compile_args = ["-std=c99", "-O3", "-g0", "-ffp-contract=off", "-fno-fast-math"]
        super().build_extension(ext)


#: The C sources `pneutune fmu export` compiles into an FMU (copied to pneutune/_csrc in the wheel, in
#: the layout of embedded/: include/, src/, fmu/, fmu/include/), and the licence it carries.
FMU_SOURCES = [
    "embedded/include/pneutune.h",
    "embedded/include/pt_rig.h",
    *CORE_SRC,
    "embedded/src/pt_internal.h",
    "embedded/src/pt_rig.c",
    "embedded/fmu/*.c",
    "embedded/fmu/*.h",
    "embedded/fmu/include/*",
]


class BuildPyWithCSources(build_py):
    """build_py, plus the FMU's C sources into pneutune/_csrc (not in an editable install: the checkout has them)."""

    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):
            return
        dest = Path(self.build_lib) / "pneutune" / "_csrc"
        for pattern in FMU_SOURCES:
            for f in sorted(Path().glob(pattern)):
                if f.is_file():
                    target = dest / f.relative_to("embedded")
                    target.parent.mkdir(parents=True, exist_ok=True)
                    shutil.copy2(f, target)
        shutil.copy2("LICENSE", dest / "LICENSE")


class PlatformWheel(bdist_wheel):
    """py3-none-<platform>: the libraries are C, not CPython extension modules."""

    def get_tag(self) -> tuple[str, str, str]:
        _, _, plat = super().get_tag()
        return "py3", "none", plat


setup(
    ext_modules=[
        CLibrary("libpneutune", CORE),
        CLibrary("libpneutune_f32", CORE, [("PT_REAL_FLOAT", None)]),
        CLibrary("libpneutune_rig", TWIN),
        CLibrary("libpneutune_loop", LOOP),
    ],
    cmdclass={"build_ext": BuildCLibraries, "build_py": BuildPyWithCSources, "bdist_wheel": PlatformWheel},
)
