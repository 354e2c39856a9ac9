"""numba's on-disk cache and the modules a cached kernel calls (`make numba-cache`, the Makefile's NUMBA_DEPS).

numba invalidates a `cache=True` function's cache only when the file defining it changes; control/_kernels.py's
kernels call control/friction_comp.py's jitted functions, so the Makefile lists that dependency and
`make numba-cache` clears the stale cache. Checked on a copy: two small modules in a temporary directory.
"""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from _c_core import require_tools

ROOT = Path(__file__).resolve().parents[1]

CALLER = """
from numba import njit
from callee import twice

@njit(cache=True)
def kernel(x):
    return twice(x) + 1.0
"""
CALLEE = """
from numba import njit

@njit(cache=True)
def twice(x):
    return {factor} * x
"""


def _run(pkg: Path) -> float:
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "NUMBA_DISABLE_JIT")}
    out = subprocess.run(
        [sys.executable, "-c", "from caller import kernel; print(kernel(1.0))"],
        cwd=pkg,
        env={**env, "PYTHONPATH": str(pkg)},
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    return float(out.stdout)


def _edit_callee(pkg: Path, factor: float) -> None:
    """Rewrite the callee after the cache was written: the cache files aged to 10 s ago and the callee to 5 s ago,
    so the callee is newer at any file system's resolution, and a cache written from now on is newer than it
    (a callee dated in the future would make the rebuilt cache look stale too)."""
    now = time.time()
    for f in (pkg / "__pycache__").glob("caller.*.nb?"):
        os.utime(f, (now - 10.0, now - 10.0))
    (pkg / "callee.py").write_text(CALLEE.format(factor=factor))
    os.utime(pkg / "callee.py", (now - 5.0, now - 5.0))


def test_make_numba_cache_clears_a_kernel_whose_callee_changed(tmp_path):
    """Edit the callee of a cached kernel: numba alone keeps the old machine code (the stale result), and after
    `make numba-cache` with the pair in NUMBA_DEPS the kernel computes with the edited callee."""
    require_tools(("make",), "make, as `make test` needs")
    (tmp_path / "caller.py").write_text(CALLER)
    (tmp_path / "callee.py").write_text(CALLEE.format(factor=2.0))
    assert _run(tmp_path) == 3.0
    assert list((tmp_path / "__pycache__").glob("caller.*.nbi"))
    _edit_callee(tmp_path, 5.0)
    assert _run(tmp_path) == 3.0  # numba's limit: the caller's cache does not see the callee's edit
    deps = f"NUMBA_DEPS={tmp_path / 'caller.py'}:{tmp_path / 'callee.py'}"
    res = subprocess.run(["make", "-s", "-C", str(ROOT), "numba-cache", deps], capture_output=True, text=True)
    assert res.returncode == 0 and "is newer than caller's numba cache: cleared" in res.stdout, res.stdout + res.stderr
    assert not list((tmp_path / "__pycache__").glob("caller.*.nb?"))
    assert _run(tmp_path) == 6.0
    # fresh now: a second run clears nothing
    res = subprocess.run(["make", "-s", "-C", str(ROOT), "numba-cache", deps], capture_output=True, text=True)
    assert res.returncode == 0 and res.stdout == "", res.stdout


def _jitted_imports(module: Path) -> set[str]:
    """The pneutune modules whose names `module` imports and that define numba-jitted functions."""
    found = set()
    for node in ast.walk(ast.parse(module.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("pneutune."):
            path = ROOT / "src" / Path(*node.module.split("."))
            path = path / "__init__.py" if path.is_dir() else path.with_suffix(".py")
            if path.name != "_typing.py" and re.search(r"^@njit\(", path.read_text(encoding="utf-8"), re.M):
                found.add(str(path.relative_to(ROOT)))
    return found


@pytest.mark.parametrize("module", ["src/pneutune/control/_kernels.py", "src/pneutune/rig/core.py"])
def test_numba_deps_lists_every_jitted_module_a_cached_module_calls(module):
    """NUMBA_DEPS names, for each module with cached kernels, every pneutune module with jitted functions it
    imports (today: _kernels -> friction_comp; the twin's core imports none)."""
    text = (ROOT / "Makefile").read_text(encoding="utf-8")
    entries = dict(e.split(":", 1) for e in re.search(r"^NUMBA_DEPS := (.*)$", text, re.M).group(1).split())
    listed = set(entries.get(module, "").split(",")) - {""}
    assert listed == _jitted_imports(ROOT / module)
