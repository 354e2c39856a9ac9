"""Where the compiled C libraries are: one search order for every binding (cffi ABI mode).

The wheel carries ``libpneutune`` (the controller core, pt_real = double), ``libpneutune_f32``
(float) and ``libpneutune_rig`` (the twin) in the package directory ``pneutune/_lib``, compiled from
``embedded/`` by the build (setup.py). A source checkout has them in ``embedded/build``, built by
``make -C embedded all`` (``make`` does it), and an editable install (``pip install -e .``) also compiles
them into ``src/pneutune/_lib``. They are looked for, in order, in

1. ``$PNEUTUNE_EMBEDDED_LIBDIR``, when set;
2. ``embedded/build`` of the source checkout this package runs from, if it runs from one (so that
   what ``make`` just built wins over anything older);
3. ``pneutune/_lib``, through ``importlib.resources`` (an installed wheel, or an editable install's
   in-place build).

This module imports nothing from the rest of pneutune: the rooms that load a library
(``pneutune.embedded``, ``pneutune.rig.c_path``) stay independent of each other.
"""

from __future__ import annotations

import os
import sys
from importlib import resources
from pathlib import Path

#: The package directory the wheel puts the libraries in (a data directory, not a package).
PACKAGE_DIR = "_lib"

#: The environment variable that names a directory searched first.
ENV_VAR = "PNEUTUNE_EMBEDDED_LIBDIR"


def lib_suffix() -> str:
    """The shared library suffix of this platform (what setup.py and the embedded Makefile produce)."""
    if sys.platform == "win32":
        return ".dll"
    if sys.platform == "darwin":
        return ".dylib"
    return ".so"


def lib_filename(stem: str) -> str:
    """``libpneutune`` -> ``libpneutune.so`` (``.dylib`` on macOS, ``.dll`` on Windows)."""
    return stem + lib_suffix()


def source_root() -> Path | None:
    """The source checkout this package runs from (``src/pneutune`` inside it), or None for an install."""
    root = Path(__file__).resolve().parents[2]
    return root if (root / "embedded" / "include" / "pneutune.h").is_file() else None


def package_dir() -> Path | None:
    """``pneutune/_lib`` as a directory on disk, or None when the package is not on a file system."""
    d = resources.files("pneutune").joinpath(PACKAGE_DIR)
    return Path(str(d)) if isinstance(d, Path) else None


def search_dirs() -> list[Path]:
    """The directories searched for the shared libraries, in order."""
    dirs = []
    env = os.environ.get(ENV_VAR)
    if env:
        dirs.append(Path(env))
    root = source_root()
    if root is not None:
        dirs.append(root / "embedded" / "build")
    pkg = package_dir()
    if pkg is not None:
        dirs.append(pkg)
    return dirs


def find(stem: str) -> Path | None:
    """The first ``stem`` library (e.g. ``libpneutune_loop``) on the search path, or None."""
    name = lib_filename(stem)
    for d in search_dirs():
        if (d / name).is_file():
            return d / name
    return None


class LibraryNotBuilt(ImportError):
    """A compiled C library is missing or out of step; its message is one line that says how to get it.

    The command line prints it as one line and exits 2 (an installation to fix, not an internal error).
    ``pneutune.embedded.LibraryNotBuilt`` and ``pneutune.rig.c_path.LibraryNotBuilt`` are this class.
    """


def not_found_message(stem: str, what: str) -> str:
    """One line for a missing library: where it was looked for and how a user gets it."""
    where = ", ".join(str(d) for d in search_dirs())
    how = (
        "build it with `make -C embedded all` or reinstall with `pip install -e .` (both compile it)"
        if source_root() is not None
        else "reinstall pneutune from a wheel for this platform (`pip install pneutune` builds one from the "
        "sdist with a C compiler)"
    )
    return f"{what} ({lib_filename(stem)}) was not found in {where}; {how}"


def stale(path: Path, sources: list[str]) -> bool:
    """True when `path` is a source checkout's build older than one of `sources` (paths under embedded/)."""
    root = source_root()
    if root is None or not path.resolve().is_relative_to((root / "embedded" / "build").resolve()):
        return False
    newest = max(
        ((root / "embedded" / s).stat().st_mtime for s in sources if (root / "embedded" / s).is_file()), default=0.0
    )
    return newest > path.stat().st_mtime
