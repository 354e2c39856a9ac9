"""Microseconds per full SelfTuningController.step next to padasip's FilterRLS.adapt (issue 3).

Printed, not asserted.  One process, the same machine: the STR step (RLS update with
directional forgetting and safeguards, per-sample Diophantine redesign with its guards,
control law, clipping) against padasip's bare 3-parameter RLS update.  Goal: ratio <= 1.0.

    .venv/bin/pip install padasip   # the 'bench' extra
    .venv/bin/python benchmarks/controller_step.py

It then prints the C core's STR step (benchmarks/controller_step_c.py) next to the Python one.
"""

from __future__ import annotations

import time

import numpy as np

from pneutune.control import RecursiveLeastSquares, SelfTuningController

N = 50_000
REPEATS = 5


def _best_us(fn, n=N, repeats=REPEATS) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(n)
        best = min(best, (time.perf_counter() - t0) / n * 1e6)
    return best


def _plant_measurements(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Reference and LVDT-noisy positions of the paper's plant under a fixed P-like loop."""
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    r = 5.0 * np.where((k // 60) % 2 == 0, 1.0, -1.0)
    y = r - 5.0 * np.exp(-(k % 60) / 5.0) * np.sign(r) + 0.03 * rng.standard_normal(n)
    return r.tolist(), y.tolist()


def bench_str() -> float:
    s = SelfTuningController()
    r, y = _plant_measurements(N)
    step = s.step

    def run(n):
        for i in range(n):
            step(r[i], y[i])

    run(100)  # compile (numba cache) and warm up
    s.reset()
    return _best_us(run)


def bench_rls() -> float:
    rls = RecursiveLeastSquares(3, 0.98, covariance0=[0.25, 0.05**2, 100.0])
    rng = np.random.default_rng(1)
    phis = [np.array([0.3 * rng.standard_normal(), 177.0 + 50.0 * rng.standard_normal(), 1.0]) for _ in range(N)]
    ys = (0.01 * rng.standard_normal(N)).tolist()
    upd = rls.update

    def run(n):
        for i in range(n):
            upd(phis[i], ys[i])

    run(100)
    return _best_us(run)


def bench_padasip() -> float | None:
    try:
        from padasip.filters import FilterRLS
    except ImportError:
        return None
    f = FilterRLS(3, mu=0.98, w="zeros")
    rng = np.random.default_rng(1)
    phis = [np.array([0.3 * rng.standard_normal(), 177.0 + 50.0 * rng.standard_normal(), 1.0]) for _ in range(N)]
    ys = (0.01 * rng.standard_normal(N)).tolist()
    adapt = f.adapt

    def run(n):
        for i in range(n):
            adapt(ys[i], phis[i])

    with np.errstate(all="ignore"):  # padasip's textbook update overflows on long runs (padasip#5)
        run(100)
        return _best_us(run)


def main() -> None:
    t_str = bench_str()
    t_rls = bench_rls()
    t_pad = bench_padasip()
    print(f"SelfTuningController.step (RLS + redesign + law + clip): {t_str:8.2f} us")
    print(f"RecursiveLeastSquares.update (3 params, with checks):    {t_rls:8.2f} us")
    if t_pad is None:
        print("padasip FilterRLS.adapt: not installed (pip install 'pneutune[bench]')")
        return
    print(f"padasip FilterRLS.adapt (3 params, bare RLS):            {t_pad:8.2f} us")
    print(f"ratio STR step / padasip adapt: {t_str / t_pad:.3f}   (goal <= 1.0)")


def main_with_c() -> None:
    """The Python numbers above, then the C core's STR step (issue 6), timed by a loop inside C."""
    main()
    print()
    import controller_step_c  # the sibling script: benchmarks/ is on sys.path when run as a script

    controller_step_c.main()


if __name__ == "__main__":
    main_with_c()
