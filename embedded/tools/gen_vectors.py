#!/usr/bin/env python3
"""Write embedded/tests/vectors/*.csv from the Python reference (pneutune.control, pneutune.devices).

The C tests (embedded/tests/test_pneutune.c) replay these files and must match them to 1e-9 in the
double build and 1e-4 relative in the float build. Python is the reference (STYLE.md lesson 6): never
edit a vector by hand; change the Python side and run

    .venv/bin/python embedded/tools/gen_vectors.py           # rewrite the vectors
    .venv/bin/python embedded/tools/gen_vectors.py --check   # fail if the committed ones are stale

Every value is written with repr() (shortest round-tripping decimal), so the C side parses the exact
double the reference computed. Inputs are seeded: on one set of library versions the files are reproducible
byte for byte; across numpy / scipy / BLAS releases the last printed digit may move, so `--check` compares by
meaning (`compare_text`): the same comments, header and row count, integers and flags exactly, other numbers
within `CHECK_RTOL` of each other (plus `CHECK_ATOL_SCALE` of the column's largest magnitude, for values that
are zero up to rounding).
"""

from __future__ import annotations

import argparse
import io
import math
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
OUT = HERE.parent / "tests" / "vectors"
SEED = 20240613


def _fmt(v) -> str:
    v = float(v)
    if math.isnan(v):
        return "nan"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return repr(v)


#: `--check`'s tolerance: a committed and a regenerated value agree when |a - b| <= CHECK_RTOL * max(|a|, |b|)
#: + CHECK_ATOL_SCALE * (largest |value| of the column). 1e-9 is the C double build's own tolerance against
#: these files (test_pneutune.c), so a difference the check lets through is one the C tests cannot see; a
#: change of the reference moves values by far more. Integral values in both files compare exactly.
CHECK_RTOL = 1e-9
CHECK_ATOL_SCALE = 1e-12


def compare_text(committed: str, generated: str, rtol: float = CHECK_RTOL, atol_scale: float = CHECK_ATOL_SCALE):
    """Differences between two vector files by meaning (empty: they agree); each a short line.

    Comment lines and the header must be equal; rows must be as many; numbers compare as described at
    CHECK_RTOL (nan equals nan, infinities equal themselves).
    """
    old, new = committed.splitlines(), generated.splitlines()
    old_comments = [ln for ln in old if ln.startswith("#")]
    new_comments = [ln for ln in new if ln.startswith("#")]
    if old_comments != new_comments:
        return ["comment block differs"]
    old_rows = [ln.split(",") for ln in old if not ln.startswith("#")]
    new_rows = [ln.split(",") for ln in new if not ln.startswith("#")]
    if not old_rows or not new_rows or old_rows[0] != new_rows[0]:
        return ["header differs"]
    header, old_rows, new_rows = old_rows[0], old_rows[1:], new_rows[1:]
    if len(old_rows) != len(new_rows):
        return [f"{len(old_rows)} rows committed, {len(new_rows)} generated"]
    try:
        # repr(), "nan", "inf" and "-inf" all parse as float
        a = np.array(old_rows, dtype=float).reshape(len(old_rows), len(header))
        b = np.array(new_rows, dtype=float).reshape(len(new_rows), len(header))
    except ValueError as exc:
        return [f"unparsable or ragged rows: {exc}"]
    scale = np.where(np.isfinite(a), np.abs(a), 0.0).max(axis=0, initial=0.0)
    diffs = []
    for i, j in zip(*np.nonzero(~_agree(a, b, scale, rtol, atol_scale)), strict=True):
        if len(diffs) == 5:
            diffs.append("...")
            break
        diffs.append(f"row {i + 1} {header[j]}: committed {old_rows[i][j]}, generated {new_rows[i][j]}")
    return diffs


def _agree(a, b, scale, rtol: float, atol_scale: float):
    """Elementwise: equal (nan = nan), or both finite, not both integral, and within the tolerance."""
    same = (a == b) | (np.isnan(a) & np.isnan(b))
    finite = np.isfinite(a) & np.isfinite(b)
    with np.errstate(invalid="ignore"):
        both_integral = finite & (a == np.round(a)) & (b == np.round(b))
        close = np.abs(a - b) <= rtol * np.maximum(np.abs(a), np.abs(b)) + atol_scale * scale
    return same | (finite & ~both_integral & close)


class Table:
    """One CSV vector file: a comment block, a header row, rows of numbers."""

    def __init__(self, name: str, columns: list[str], comment: str):
        self.name, self.columns, self.comment = name, list(columns), comment
        self.rows: list[list[float]] = []

    def add(self, **values) -> None:
        missing = set(self.columns) - set(values)
        extra = set(values) - set(self.columns)
        if missing or extra:
            raise KeyError(f"{self.name}: missing {sorted(missing)}, unexpected {sorted(extra)}")
        self.rows.append([values[c] for c in self.columns])

    def text(self) -> str:
        buf = io.StringIO()
        for line in self.comment.strip().splitlines():
            buf.write(f"# {line}\n")
        buf.write("# generated by embedded/tools/gen_vectors.py from the Python reference; do not edit\n")
        buf.write(",".join(self.columns) + "\n")
        for r in self.rows:
            buf.write(",".join(_fmt(v) for v in r) + "\n")
        return buf.getvalue()


# --------------------------------------------------------------------------------------------------
# Valve map, eqs. (1)-(3): pneutune.control.valves.ValveMap
# --------------------------------------------------------------------------------------------------


def valve_vectors() -> Table:
    from pneutune.control.valves import ValveMap

    t = Table(
        "valve_map.csv",
        ["p_eq_kpa", "rod_gain", "supply_kpa", "u_prime_kpa", "u_min_kpa", "u_max_kpa", "u_clip_kpa", "u1_v", "u2_v"],
        "ValveMap(p_eq_kpa, rod_gain, supply_kpa).volts(u_prime_kpa), eqs. (1)-(3); supply_kpa 0 = None",
    )
    rng = np.random.default_rng(SEED)
    maps = [(202.0, 1.1, 700.0), (202.0, 1.1, None), (150.0, 1.0, 300.0), (400.0, 1.1, 600.0), (37.5, 1.25, 880.0)]
    for p_eq, gain, supply in maps:
        vm = ValveMap(p_eq_kpa=p_eq, rod_gain=gain, supply_kpa=supply)
        lo, hi = vm.limits_kpa
        us = [0.0, lo, hi, lo - 1e-9, hi + 1e-9, 2 * lo, 2 * hi, -1e6, 1e6, 177.0, -177.0]
        us += list(rng.uniform(1.5 * lo, 1.5 * hi, 40))
        for u in us:
            v1, v2 = vm.volts(u)
            t.add(
                p_eq_kpa=p_eq,
                rod_gain=gain,
                supply_kpa=0.0 if supply is None else supply,
                u_prime_kpa=u,
                u_min_kpa=lo,
                u_max_kpa=hi,
                u_clip_kpa=vm.clip(u),
                u1_v=v1,
                u2_v=v2,
            )
    return t


# --------------------------------------------------------------------------------------------------
# Supervisor checks (issue 5)
# --------------------------------------------------------------------------------------------------


def supervisor_vectors() -> list[Table]:
    """Sensor validity from pneutune.devices (volts_valid, from_volts) on each channel."""
    from pneutune.devices import FORCE, LVDT, PRESSURE

    t = Table(
        "transducer.csv",
        ["channel", "volts", "valid", "value"],
        "pneutune.devices: channel 0 LVDT (mm), 1-2 PRESSURE (kPa), 3 FORCE (N); volts_valid and from_volts",
    )
    rng = np.random.default_rng(SEED + 1)
    for ch, tr in enumerate((LVDT, PRESSURE, PRESSURE, FORCE)):
        lo, hi = sorted((tr.v_lo, tr.v_hi))
        vs = [
            lo,
            hi,
            lo - tr.v_margin,
            hi + tr.v_margin,
            lo - tr.v_margin - 1e-9,
            hi + tr.v_margin + 1e-9,
            0.0,
            -0.0,
            12.0,
            -12.0,
            math.nan,
            math.inf,
            -math.inf,
        ]
        vs += list(rng.uniform(lo - 1.0, hi + 1.0, 30))
        for v in vs:
            t.add(
                channel=ch,
                volts=v,
                valid=float(tr.volts_valid(v)),
                value=tr.from_volts(v) if math.isfinite(v) else math.nan,
            )
    return [t]


# --------------------------------------------------------------------------------------------------
# Diophantine equation (15), conditioning, Schur stability: pneutune.control.polynomials
# --------------------------------------------------------------------------------------------------

DIO_MAX = 9  # coefficient columns per polynomial (PT_DIO_MAX_DEG + 1)


def diophantine_vectors() -> list[Table]:
    from pneutune.control.polynomials import (
        DiophantineError,
        conditioning,
        is_schur_stable,
        poly_from_roots,
        polymul,
        solve_diophantine,
    )

    cols = (
        ["case", "n_a", "n_b", "n_am", "max_condition", "status", "kappa"]
        + [f"a{i}" for i in range(DIO_MAX)]
        + [f"b{i}" for i in range(DIO_MAX)]
        + [f"am{i}" for i in range(2 * DIO_MAX)]
        + [f"f{i}" for i in range(DIO_MAX)]
        + [f"g{i}" for i in range(DIO_MAX)]
    )
    t = Table(
        "diophantine.csv",
        cols,
        "solve_diophantine(A, B, Am, max_condition) -> F, G (eq. 15); status 0 ok, -2 DiophantineError "
        "(kappa = conditioning(A, B)), -3 degree of Am too high; -1 other ValueError",
    )
    rng = np.random.default_rng(SEED + 2)

    def add(case, A, B, Am, max_condition=1e10):
        A, B, Am = (np.asarray(x, dtype=float) for x in (A, B, Am))
        row = {c: 0.0 for c in cols}
        row.update(case=case, n_a=len(A), n_b=len(B), n_am=len(Am), max_condition=max_condition)
        for i, v in enumerate(A):
            row[f"a{i}"] = v
        for i, v in enumerate(B):
            row[f"b{i}"] = v
        for i, v in enumerate(Am):
            row[f"am{i}"] = v
        try:
            F, G = solve_diophantine(A, B, Am, max_condition=max_condition)
            row["status"] = 0
            row["kappa"] = conditioning(A, B)
            for i, v in enumerate(F):
                row[f"f{i}"] = v
            for i, v in enumerate(G):
                row[f"g{i}"] = v
        except DiophantineError as exc:
            row["status"], row["kappa"] = -2, exc.condition
        except ValueError as exc:
            row["status"] = -3 if "degree" in str(exc) and "Am" in str(exc) else -1
            row["kappa"] = math.nan
        t.add(**row)

    # The paper: A = 1 - 1.75 z^-1 + 0.75 z^-2, B = 0.0591 z^-2, poles 0.4 +- 0.1i (eqs. 5, 6, 15).
    paper_am = poly_from_roots([0.4 + 0.1j, 0.4 - 0.1j])
    add(0, [1, -1.75, 0.75], [0, 0, 0.0591], paper_am)
    add(1, [1, -1.75, 0.75], [0, 0, 0.0591], polymul(paper_am, [1, -0.3]))  # observer pole 0.3
    add(2, [1, -1.75, 0.75], [0, 0, 0.0591, 0.0591], polymul(paper_am, [1, 0.2, 0.01]))  # (1 + z^-1) in B
    # Common factor (1 - 0.5 z^-1) in A and B: DiophantineError.
    add(3, polymul([1, -0.5], [1, -0.9]), polymul([0, 1], [1, -0.5]), paper_am)
    # Near-common factor: 0.5 vs 0.5 + 1e-7.
    add(4, polymul([1, -0.5], [1, -0.9]), polymul([0, 1], [1, -0.5 - 1e-7]), paper_am)
    # Am of too high a degree: ValueError.
    add(5, [1, -1.75, 0.75], [0, 0, 0.0591], [1, -0.8, 0.17, 0.1, 0.01])
    # The length of A fixes its degree: A = [1, -0.5, 0] has degree 2 (a root at the origin); Am trailing zeros drop.
    add(6, [1, -0.5, 0.0], [0, 1, 0.5], [1, -0.6, 0.0, 0.0])
    # A tight max_condition rejects the paper's design (kappa ~ 40).
    add(7, [1, -1.75, 0.75], [0, 0, 0.0591], paper_am, max_condition=10.0)
    # Random coprime A, B of orders 1-4 with delays 1-3 (issue 3's property test), seeded.
    case = 10
    while case < 70:
        na = int(rng.integers(1, 5))
        nbo = int(rng.integers(0, 4))
        delay = int(rng.integers(1, 4))
        ra = rng.uniform(-0.95, 0.95, na)
        A = np.real(np.poly(ra))
        B = np.concatenate(
            [np.zeros(delay), rng.uniform(0.1, 2.0) * np.atleast_1d(np.real(np.poly(rng.uniform(-0.9, 0.9, nbo))))]
        )
        if len(A) - 1 > DIO_MAX - 1 or len(B) - 1 > DIO_MAX - 1:
            continue
        n = (len(A) - 1) + (len(B) - 1)
        poles = rng.uniform(-0.8, 0.8, int(rng.integers(1, n + 1)))
        add(case, A, B, np.real(np.poly(poles)))
        case += 1

    # conditioning and the Schur-Cohn-Jury test on their own
    tc = Table(
        "conditioning.csv",
        ["n_a", "n_b"] + [f"a{i}" for i in range(5)] + [f"b{i}" for i in range(5)] + ["kappa"],
        "conditioning(A, B): 1-norm condition of the normalised Sylvester matrix",
    )
    for _ in range(40):
        na, nb = int(rng.integers(1, 5)), int(rng.integers(1, 5))
        A = np.concatenate([[1.0], rng.uniform(-2, 2, na)])
        B = np.concatenate([[0.0], rng.uniform(-1, 1, nb)]) * 10 ** rng.uniform(-3, 3)
        row = {c: 0.0 for c in tc.columns}
        row.update(n_a=len(A), n_b=len(B), kappa=conditioning(A, B))
        row.update({f"a{i}": v for i, v in enumerate(A)})
        row.update({f"b{i}": v for i, v in enumerate(B)})
        tc.add(**row)
    ts = Table(
        "schur.csv",
        ["n", "radius"] + [f"c{i}" for i in range(6)] + ["stable"],
        "is_schur_stable(c, radius): all roots of c0 z^m + ... + cm strictly inside |z| < radius",
    )
    for _ in range(120):
        m = int(rng.integers(1, 6))
        roots = rng.uniform(0.0, 1.15, m) * np.exp(1j * rng.uniform(0, np.pi, m))
        roots = np.concatenate(
            [
                roots[: m // 2],
                np.conj(roots[: m // 2]),
                np.abs(roots[m // 2 :]) * np.sign(rng.uniform(-1, 1, m - m // 2)),
            ]
        )[:m]
        c = np.real(np.poly(roots)) * rng.uniform(0.5, 2.0)
        radius = float(rng.choice([1.0, 0.99, 0.9]))
        row = {cname: 0.0 for cname in ts.columns}
        row.update(n=len(c), radius=radius, stable=float(is_schur_stable(c, radius)))
        row.update({f"c{i}": v for i, v in enumerate(c)})
        ts.add(**row)
    return [t, tc, ts]


# --------------------------------------------------------------------------------------------------
# RLS: pneutune.control.RecursiveLeastSquares (kernel _kernels.rls_update)
# --------------------------------------------------------------------------------------------------

RLS_N = 4  # columns per vector (PT_RLS_MAX_N)


def _rls_state(rls) -> dict:
    """Everything the C test compares (and, in the float build, injects) after one update."""
    from pneutune.control import _kernels as K

    n = rls.n_params
    out = {}
    th, P, g = rls._V[K.V_TH], rls._M[K.M_P], rls._V[K.V_GAIN]
    for i in range(RLS_N):
        out[f"thn{i}"] = th[i] if i < n else 0.0
        out[f"gainn{i}"] = g[i] if i < n else 0.0
        out[f"theta{i}"] = rls.theta[i] if i < n else 0.0
        for j in range(RLS_N):
            out[f"pn{i}{j}"] = P[i, j] if i < n and j < n else 0.0
    out.update(
        error=rls.error,
        prediction=rls.prediction,
        n_updates=rls.n_updates,
        n_skipped=rls.n_skipped,
        n_resets=rls.n_resets,
        n_trace_clamps=rls.n_trace_clamps,
    )
    return out


def rls_vectors() -> list[Table]:
    from pneutune.control import RecursiveLeastSquares

    vec = [f"{{}}{i}" for i in range(RLS_N)]
    case_cols = (
        ["case", "n", "forgetting", "directional", "max_trace", "dead_zone", "project", "reset_on_indefinite", "pd_tol"]
        + [v.format("theta0_") for v in vec]
        + [v.format("lower") for v in vec]
        + [v.format("upper") for v in vec]
        + [f"cov{i}{j}" for i in range(RLS_N) for j in range(RLS_N)]
    )
    cases = Table(
        "rls_cases.csv",
        case_cols,
        "RecursiveLeastSquares(n, forgetting, theta0, covariance0, directional, max_trace, dead_zone, "
        "bounds, reset_on_indefinite, pd_tol); max_trace 0 = None; project 0 = bounds None",
    )
    step_cols = (
        ["case", "step"]
        + [v.format("phi") for v in vec]
        + ["target"]
        + [v.format("thn") for v in vec]
        + [v.format("gainn") for v in vec]
        + [v.format("theta") for v in vec]
        + [f"pn{i}{j}" for i in range(RLS_N) for j in range(RLS_N)]
        + ["error", "prediction", "n_updates", "n_skipped", "n_resets", "n_trace_clamps"]
    )
    steps = Table(
        "rls_updates.csv",
        step_cols,
        "one row per update: regressor phi, target; then theta~ (normalised), gain~, theta (physical), "
        "P~ (normalised) and the counters after it",
    )
    rng = np.random.default_rng(SEED + 3)

    def run(case, n, phis, ys, *, forgetting=0.98, theta0=None, covariance0=1e3, **kw):
        cov = np.asarray(covariance0, dtype=float)
        cov = np.eye(n) * float(cov) if cov.ndim == 0 else (np.diag(cov) if cov.ndim == 1 else cov)
        rls = RecursiveLeastSquares(n, forgetting, theta0=theta0, covariance0=cov, **kw)
        th0 = np.zeros(n) if theta0 is None else np.asarray(theta0, dtype=float)
        bounds = kw.get("bounds")
        row = {c: 0.0 for c in case_cols}
        row.update(
            case=case,
            n=n,
            forgetting=forgetting,
            directional=float(kw.get("directional", True)),
            max_trace=0.0 if kw.get("max_trace") is None else kw["max_trace"],
            dead_zone=kw.get("dead_zone", 0.0),
            project=float(bounds is not None),
            reset_on_indefinite=float(kw.get("reset_on_indefinite", True)),
            pd_tol=kw.get("pd_tol", 1e-13),
        )
        for i in range(n):
            row[f"theta0_{i}"] = th0[i]
            row[f"lower{i}"] = bounds[0][i] if bounds is not None else -math.inf
            row[f"upper{i}"] = bounds[1][i] if bounds is not None else math.inf
            for j in range(n):
                row[f"cov{i}{j}"] = cov[i, j]
        cases.add(**row)
        for k, (phi, y) in enumerate(zip(phis, ys, strict=False)):
            rls.update(phi, y)
            srow = {"case": case, "step": k, "target": y}
            for i in range(RLS_N):
                srow[f"phi{i}"] = phi[i] if i < n else 0.0
            srow.update(_rls_state(rls))
            steps.add(**srow)

    # 0: a noisy ARX plant y = 1.5 y1 - 0.7 y2 + 0.5 u1 (n = 3), defaults (directional, trace <= n).
    N = 300
    u = rng.normal(0, 1, N + 3)
    yv = np.zeros(N + 3)
    for k in range(2, N + 3):
        yv[k] = 1.5 * yv[k - 1] - 0.7 * yv[k - 2] + 0.5 * u[k - 1] + rng.normal(0, 0.05)
    phis = [np.array([yv[k - 1], yv[k - 2], u[k - 1]]) for k in range(3, N + 3)]
    run(0, 3, phis, yv[3:], covariance0=100.0)
    # 1: the STR's regressor scales (y' ~ 0.1 mm, u' ~ 100 kPa, 1) with per-parameter covariance,
    #    projection bounds active (b2 floor), exponential forgetting, no excitation in the second half.
    phis, ys = [], []
    for k in range(N):
        excite = k < N // 2
        ph = np.array([rng.normal(0, 0.1) if excite else 0.02, rng.normal(150, 100) if excite else 150.0, 1.0])
        phis.append(ph)
        ys.append(0.75 * ph[0] + 0.0591 * ph[1] - 10.0 + rng.normal(0, 0.01))
    run(
        1,
        3,
        phis,
        ys,
        theta0=[0.5, 0.03, -5.3],
        covariance0=[0.25, 0.0025, 100.0],
        directional=False,
        max_trace=math.inf,
        bounds=([-0.99, 1e-4, -np.inf], [0.99, 0.04, np.inf]),
    )
    # 2: the same data, directional forgetting and the default trace bound (clamps), dead zone on.
    run(2, 3, phis, ys, theta0=[0.5, 0.03, -5.3], covariance0=[0.25, 0.0025, 100.0], dead_zone=0.005)
    # 3: exponential forgetting at lambda = 0.9 with no excitation: P grows until the trace bound clamps.
    phis3 = [np.array([1.0, 0.0]) if k < 5 else np.array([1.0, 0.0]) for k in range(120)]
    run(3, 2, phis3, [2.0] * 120, forgetting=0.9, covariance0=1.0, directional=False, max_trace=10.0)
    # 4: loss of positive definiteness: huge, nearly collinear regressors with lambda = 1 -> resets.
    phis4 = [np.array([1e8, 1e8 * (1 + 1e-9 * k), 1.0]) for k in range(1, 41)]
    run(4, 3, phis4, [float(rng.normal())] * 40, forgetting=1.0, covariance0=1.0, directional=False, max_trace=math.inf)
    # 5: n = 4, a full (non-diagonal) covariance0, default safeguards.
    A = rng.normal(0, 1, (4, 4))
    cov5 = A @ A.T + 4 * np.eye(4)
    cov5 = 0.5 * (cov5 + cov5.T)
    phis5 = [rng.normal(0, 1, 4) for _ in range(200)]
    run(
        5,
        4,
        phis5,
        [float(p @ [0.3, -1.0, 2.0, 0.5] + rng.normal(0, 0.1)) for p in phis5],
        forgetting=0.995,
        covariance0=cov5,
    )
    return [cases, steps]


# --------------------------------------------------------------------------------------------------
# Self-tuning controller: pneutune.control.SelfTuningController (kernel _kernels.str_step)
# --------------------------------------------------------------------------------------------------

W = 8  # polynomial and history row width (_kernels.W, PT_W)


def _str_packing():
    """pt_str_config's packing: the binding's tables (one schema with pt_ffi.c and the C tests)."""
    from pneutune.embedded._ffi import STR_FLAGS, STR_X

    return [n for n in STR_X if not n.startswith("cov")], list(STR_FLAGS)


HH_NAMES = ("hy", "hr", "hua", "hv", "hup", "hj")  # _kernels.HH_Y ... HH_UP, HH_J: pt_str y_mm ... up_kpa, j_mm

STR_STATE_COLS = (
    [
        "a1",
        "b2",
        "balance_kpa",
        "kappa",
        "design_ok",
        "accepted",
        "rejected",
        "reason",
        "last_reject_k",
        "k",
        "window",
        "gated",
        "dy_prev",
        "v0",
    ]
    + [f"{p}{i}" for p in ("f", "g", "fc", "gc", "t") for i in range(W)]
    + [f"{h}{i}" for h in HH_NAMES for i in range(W)]
    + [f"{p}{i}" for p in ("thn", "gainn") for i in range(3)]
    + [f"pn{i}{j}" for i in range(3) for j in range(3)]
    + ["error", "prediction", "n_updates", "n_skipped", "n_resets", "n_trace_clamps", "guard_margin"]
    + ["b2_design", "q", "q_prev", "target_prev", "travel", "cautious", "jump", "previewed", "slew_gap"]  # issue 21
    + ["fr_dir", "fr_cu", "fr_cd", "fr_comp", "fr_extra", "fr_tprev"]  # issue 22: the friction compensation
)


def _guard_margin(c, attempted: bool) -> float:
    """Relative distance of this step's design attempt to the nearest guard threshold (inf: no attempt or no
    threshold near): |log(kappa / max_condition)|, | |root of F'| - radius | / radius, and with the robust band
    | |closed-loop root at b2 x lo, hi| - 1 |.  The float C test lets a verdict differ only where this is small."""
    from pneutune.control import _kernels as K

    if not attempted:
        return math.inf
    cfg, h = c.config, c._hist
    kappa = h[K.H_KAPPA]
    if not math.isfinite(kappa):
        return math.inf
    m = abs(math.log(kappa / cfg.max_condition))
    a1, b2, _ = c.estimate
    # the design again with the radius, condition and band guards off: F' and g as the guards see them
    poly, gj, d = c._poly.copy(), c._gj.copy(), c._dcfg.copy()
    d[K.D_RADIUS], d[K.D_MAX_COND], d[K.D_BAND_LO], d[K.D_BAND_HI] = 1e6, math.inf, 0.0, 0.0
    if K.str_design(a1, b2, poly, d, gj)[0] != K.REASON_OK:
        return m
    F, G = poly[K.P_FC], poly[K.P_GC]
    nf = c._nf
    Fp = np.polydiv(F[:nf], [1.0, -1.0])[0] if cfg.integral else F[:nf]
    if len(Fp) > 1:
        m = min(m, abs(np.max(np.abs(np.roots(Fp))) - cfg.controller_radius) / cfg.controller_radius)
    if cfg.robust_band is not None:
        na, nb = K.degrees(cfg.nyquist_zero, cfg.delay_samples, cfg.integral)
        for kb in cfg.robust_band:
            cl = np.zeros(na + nb)
            cl[: len(c.Am)] = c.Am
            cl[2 + cfg.delay_samples : 2 + cfg.delay_samples + c._ng] += (kb - 1.0) * b2 * G[: c._ng]
            m = min(m, abs(np.max(np.abs(np.roots(np.trim_zeros(cl, "b")))) - 1.0))
    return float(m)


def _str_state(c, attempted: bool) -> dict:
    """The STR's whole state after a step (Python internals: the kernel arrays), for compare and inject."""
    from pneutune.control import _kernels as K
    from pneutune.control import friction_comp as FR

    h, poly, hh, rls = c._hist, c._poly, c._hh, c.rls
    est = c.estimate
    out = {
        "a1": est.a1,
        "b2": est.b2,
        "balance_kpa": est.balance_kpa,
        "kappa": h[K.H_KAPPA],
        "design_ok": h[K.H_DESIGN_OK],
        "accepted": h[K.H_ACCEPTED],
        "rejected": h[K.H_REJECTED],
        "reason": h[K.H_REASON],
        "last_reject_k": h[K.H_LAST_REJECT_K],
        "k": h[K.H_K],
        "window": h[K.H_WINDOW],
        "gated": h[K.H_GATED],
        "dy_prev": h[K.H_DYPREV],
        "v0": h[K.H_V0],
    }
    T = np.zeros(W)
    T[: len(c.T)] = c.T
    for i in range(W):
        out[f"f{i}"] = poly[K.P_F, i]
        out[f"g{i}"] = poly[K.P_G, i]
        out[f"fc{i}"] = poly[K.P_FC, i]
        out[f"gc{i}"] = poly[K.P_GC, i]
        out[f"t{i}"] = T[i]
        for row, name in zip((K.HH_Y, K.HH_R, K.HH_UA, K.HH_V, K.HH_UP, K.HH_J), HH_NAMES, strict=True):
            out[f"{name}{i}"] = hh[row, i]
    for i in range(3):
        out[f"thn{i}"] = rls._V[K.V_TH, i]
        out[f"gainn{i}"] = rls._V[K.V_GAIN, i]
        for j in range(3):
            out[f"pn{i}{j}"] = rls._M[K.M_P, i, j]
    out.update(
        error=rls.error,
        prediction=rls.prediction,
        n_updates=rls.n_updates,
        n_skipped=rls.n_skipped,
        n_resets=rls.n_resets,
        n_trace_clamps=rls.n_trace_clamps,
        guard_margin=_guard_margin(c, attempted),
        b2_design=h[K.H_B2D],
        q=h[K.H_Q],
        q_prev=h[K.H_QPREV],
        target_prev=h[K.H_TPREV],
        travel=h[K.H_TRAVEL],
        cautious=h[K.H_CAUTIOUS],
        jump=h[K.H_JUMP],
        previewed=h[K.H_PREVIEWED],
        slew_gap=h[K.H_GAP],
        fr_dir=c._fr[FR.FR_DIR],
        fr_cu=c._fr[FR.FR_CU],
        fr_cd=c._fr[FR.FR_CD],
        fr_comp=c._fr[FR.FR_COMP],
        fr_extra=c._fr[FR.FR_EXTRA],
        fr_tprev=c._fr[FR.FR_TPREV],
    )
    return out


def str_config_row(cfg) -> dict:
    """pt_str_config of a SelfTuningConfig: the numbers the binding packs (pneutune.embedded.pack_config)."""
    from pneutune.embedded import pack_config
    from pneutune.embedded._ffi import STR_FLAGS, STR_X

    packed = pack_config(cfg)
    row = {"n_am": len(packed["am"]), "n_ao": len(packed["ao"])}
    row.update(zip(STR_X, packed["x"], strict=False))
    row.update(zip(STR_FLAGS, packed["flags"], strict=False))
    for i in range(W):
        row[f"am{i}"] = packed["am"][i] if i < len(packed["am"]) else 0.0
        row[f"ao{i}"] = packed["ao"][i] if i < len(packed["ao"]) else 0.0
    return row


def _square(k: int, y0: float, amplitude_mm: float, period: int) -> float:
    return y0 + (amplitude_mm if (k // period) % 2 else -amplitude_mm)


def _sine(k: int, y0: float, amplitude_mm: float, period: int) -> float:
    return y0 + amplitude_mm * math.sin(2.0 * math.pi * k / period)


def linear_plant_run(
    ctrl,
    n,
    *,
    a1,
    b2,
    balance_kpa,
    noise_mm,
    amplitude_mm,
    period,
    rng,
    y0=10.0,
    delay=0,
    gaps=(),
    stiction_kpa=0.0,
    sine=False,
):
    """Closed loop of `ctrl` on eq. (11) with `delay` further samples of transport delay,
    y'(t) = -a1 y'(t-1) + b2 (u'(t-2-delay) - Bp), and sensor noise, from rest with the balance applied.
    With `stiction_kpa`, a slow load (|y'| < 0.05 mm per sample) stays put while |u' - Bp| is below it.
    Samples in `gaps` go unmeasured (the controller is told, the last command holds).  A controller with
    ``preview_samples`` is given the square wave (with `sine`: a sine of that amplitude and period) that far ahead
    (`preview`).  Returns the recorded
    (reference, measured position, gap flag, reference ahead) the STR saw."""
    y_true = [y0, y0]
    u_hist = [balance_kpa] * (2 + delay)
    refs, meas, gap, ahead = [], [], [], []
    h = int(getattr(ctrl, "preview_samples", 0))
    for k in range(n):
        wave = _sine if sine else _square
        r = wave(k, y0, amplitude_mm, period)
        ra = wave(k + h, y0, amplitude_mm, period)
        ym = y_true[-1] + rng.normal(0, noise_mm)
        refs.append(r)
        meas.append(ym)
        ahead.append(ra)
        gap.append(1.0 if k in gaps else 0.0)
        if k in gaps:
            ctrl.mark_gap()
            u_hist.append(u_hist[-1])
        else:
            if h:
                ctrl.preview([math.nan] * (h - 1) + [ra])
            u_hist.append(ctrl.step(r, ym))
        # u_hist[-1] = u'(t): y'(t + 1) = -a1 y'(t) + b2 (u'(t - 1 - delay) - Bp)
        dy_prev = y_true[-1] - y_true[-2]
        dy = -a1 * dy_prev + b2 * (u_hist[-2 - delay] - balance_kpa)
        if abs(u_hist[-2 - delay] - balance_kpa) < stiction_kpa and abs(dy_prev) < 0.05:
            dy = 0.0
        y_true.append(y_true[-1] + dy)
    return np.array(refs), np.array(meas), np.array(gap), np.array(ahead)


PAPER_PLANT = dict(a1=-0.75, b2=0.0591, balance_kpa=177.0, noise_mm=0.005, amplitude_mm=5.0, period=120)

STR_CASES = [
    # (constructor: "default" = SelfTuningController(**kw), "paper" = SelfTuningController.paper(**kw);
    #  kwargs, plant, steps, gaps, comment)
    ("default", {}, PAPER_PLANT, 200, (), "the default (robust) self-tuner on the paper's plant, Bp = 177 kPa"),
    ("paper", {}, PAPER_PLANT, 200, (), "the paper's algorithm as published (SelfTuningController.paper())"),
    (
        "default",
        dict(delay_samples=1),
        dict(PAPER_PLANT, delay=1),
        200,
        (),
        "one sample of extra delay, told (delay_samples=1)",
    ),
    (
        "default",
        dict(delay_samples=2),
        dict(a1=-0.6, b2=0.04, balance_kpa=120.0, noise_mm=0.004, amplitude_mm=4.0, period=100, delay=2),
        200,
        (40, 41, 97, 150, 152, 170),
        "two samples of extra delay, told, with I/O gaps",
    ),
    (
        "default",
        dict(integral=False, observer_time_constants_s=(0.07,)),
        PAPER_PLANT,
        200,
        (),
        "no integral action (one observer pole), setpoint filter on",
    ),
    ("default", dict(setpoint_filter=False), PAPER_PLANT, 200, (), "integral action, error feedback (T = G)"),
    (
        "default",
        dict(nyquist_zero=True, delay_samples=2),
        dict(a1=-0.6, b2=0.03, balance_kpa=-50.0, noise_mm=0.01, amplitude_mm=4.0, period=100, delay=2),
        200,
        (),
        "nyquist_zero with two samples of delay: n = 8, the largest system",
    ),
    (
        "default",
        dict(robust_band=(0.5, 2.0)),
        dict(a1=-0.4, b2=0.15, balance_kpa=60.0, noise_mm=0.005, amplitude_mm=4.0, period=80, delay=1),
        200,
        (),
        "robust band (0.5, 2) with an untold sample of delay: FRAGILE refusals among accepted designs",
    ),
    (
        "default",
        dict(stuck_speed_mm_s=0.5),
        dict(PAPER_PLANT, period=60, stiction_kpa=25.0),
        200,
        (),
        "the stuck gate on a plant with stiction: no estimator update while friction holds the load",
    ),
    (
        "default",
        dict(anti_windup=False, limits_kpa=(-100.0, 200.0)),
        dict(PAPER_PLANT, balance_kpa=60.0, amplitude_mm=25.0, period=100),
        200,
        (),
        "setpoint filter without anti-windup, saturating",
    ),
    (
        "paper",
        dict(anti_windup=False, limits_kpa=(-150.0, 250.0)),
        dict(a1=-0.75, b2=0.0591, balance_kpa=60.0, noise_mm=0.002, amplitude_mm=12.0, period=150),
        150,
        (),
        "the paper's law, saturating steps without anti-windup",
    ),
    (
        "paper",
        dict(directional=False, max_trace=math.inf, dead_zone_mm=0.003, project=False, forgetting=0.99),
        dict(a1=-0.7, b2=0.05, balance_kpa=120.0, noise_mm=0.003, amplitude_mm=5.0, period=100),
        150,
        (),
        "exponential forgetting, no trace bound, dead zone, no projection",
    ),
    (
        "paper",
        dict(
            poles=[0.7 + 0.1j, 0.7 - 0.1j],
            observer_poles=[0.3],
            controller_radius=0.95,
            max_condition=14.25,
            limits_kpa=(-300.0, 500.0),
            balance0_kpa=100.0,
            covariance0=[0.1, 0.001, 50.0],
        ),
        dict(a1=-0.5, b2=0.08, balance_kpa=150.0, noise_mm=0.004, amplitude_mm=3.0, period=80, delay=1),
        150,
        (),
        "slower poles, tight conditioning and radius guards (CONDITION / UNSTABLE_F rejections)",
    ),
    (
        "paper",
        dict(project=False, b2_0=0.02, a1_0=-0.3),
        dict(a1=-0.4, b2=-0.02, balance_kpa=0.0, noise_mm=0.01, amplitude_mm=2.0, period=60),
        150,
        (),
        "wrong-sign plant without projection: b2 estimate <= 0 (GAIN rejections)",
    ),
    (
        "paper",
        dict(balance_bounds_kpa=(0.0, 60.0), b2_bounds=(0.02, 0.1), b2_0=0.03),
        dict(a1=-0.6, b2=0.01, balance_kpa=150.0, noise_mm=0.005, amplitude_mm=5.0, period=60),
        150,
        (),
        "true balance and b2 outside their bounds: the balance projection's clip and its final d = -b2 L",
    ),
    (
        "default",
        dict(bumpless_start=True, cautious_rate_mm_s=40.0, cautious_travel_mm=12.0),
        PAPER_PLANT,
        200,
        (),
        "issue 21: the bumpless start (pt_str_start at the balance the chambers hold) and the cautious slew",
    ),
    (
        "default",
        dict(bumpless_start=True, cautious_rate_mm_s=40.0, cautious_travel_mm=12.0, stuck_speed_mm_s=0.5),
        dict(PAPER_PLANT, period=60, stiction_kpa=25.0),
        200,
        (),
        "issue 21: the cautious slew on a plant with stiction: a quarter of it once the stuck gate has skipped",
    ),
    (
        "default",
        dict(bumpless_start=True, preview=True, preview_authority=0.1, cautious_rate_mm_s=60.0),
        PAPER_PLANT,
        200,
        (),
        "issue 21: the preview (T = Am / b2 on the reference ahead's smooth part, its jumps by Ao G(1) / Ao(1))",
    ),
    (
        "default",
        dict(preview=True, delay_samples=1, preview_authority=0.0),
        dict(PAPER_PLANT, delay=1),
        200,
        (33, 90),
        "issue 21: the preview with one sample of delay told, no room bound, I/O gaps",
    ),
    (
        "default",
        dict(bumpless_start=True, preview=True, limits_kpa=(-100.0, 190.0)),
        dict(PAPER_PLANT, amplitude_mm=8.0),
        200,
        (),
        "issue 21: the preview with little command room above the balance (13 kPa): moves become jumps",
    ),
    (
        "default",
        dict(
            stuck_speed_mm_s=0.5,
            friction_coulomb_n=(4.0, 3.0),
            friction_area_mm2=200.0,
            friction_ramp_kpa_s=300.0,
            fine_positioning=False,
        ),
        # (the ramp is off by default; on here so the vectors cover it; fine positioning, the default since issue
        # 22, off: with it the mode takes the stuck load over and the ramp would not be covered)
        dict(PAPER_PLANT, period=60, stiction_kpa=25.0),
        150,  # kept short: check-m4 reads str_steps.csv whole into the Cortex-M4 image's RAM
        (70,),
        "issue 22: the friction compensation from a prior (20 / 15 kPa) on a plant with stiction: the breakaway ramp",
    ),
    (
        "default",
        dict(
            bumpless_start=True,
            preview=True,
            friction_compensation=True,
            friction_time_constant_s=0.2,
            friction_band_mm=0.05,
            friction_slew_kpa_s=200.0,
            limits_kpa=(-100.0, 400.0),
        ),
        dict(PAPER_PLANT, period=50, stiction_kpa=15.0, amplitude_mm=3.0),
        150,
        (),
        "issue 22: the friction compensation from no knowledge, adapting, with the preview and a slower slew",
    ),
    (
        "default",
        dict(bumpless_start=True),
        dict(PAPER_PLANT, amplitude_mm=8.0, period=40, sine=True),
        40,  # kept short (check-m4 reads str_steps.csv whole); the crossing is at sample 15
        (),
        "issue 21: the cautious slew met by a sine that passes it between two samples (CROSSING_REACH)",
    ),
    (
        "default",
        dict(bumpless_start=True, preview=True, cautious_travel_mm=1.0, limits_kpa=(-400.0, 220.0)),
        dict(PAPER_PLANT, amplitude_mm=15.0, period=60, stiction_kpa=25.0),
        200,
        (),
        "the +-15 mm lockstep trip: the 3 x rule held while the jump left asks more than the braking room",
    ),
]

#: What pt_str_start is given in the vectors with bumpless_start: the first position and the chambers'
#: balance, p1 - p2 / 1.1 of regulators holding the plant's Bp (eqs. 1-3), as `SelfTuningController.start`.
START_P_EQ_KPA = 300.0


def _start(c, plant) -> tuple[float, float]:
    """Start `c` (a bumpless one) as the loop would; (position, balance) given, (nan, nan) when no start."""
    from pneutune.control.controllers import held_balance_kpa
    from pneutune.measurement import Measurement

    if not c.config.bumpless_start:
        return math.nan, math.nan
    y0, bal = 10.0, plant["balance_kpa"]
    m = Measurement(0.0, y0, START_P_EQ_KPA + bal / 2.0, 1.1 * (START_P_EQ_KPA - bal / 2.0), 0.0)
    c.start(m)
    return y0, held_balance_kpa(m)


def _str_ctor(kind, kwargs):
    from pneutune.control import SelfTuningController

    return SelfTuningController.paper(**kwargs) if kind == "paper" else SelfTuningController(**kwargs)


def str_vectors() -> list[Table]:
    scalars, flags = _str_packing()
    case_cols = (
        ["case", "n_am", "n_ao"]
        + [f"am{i}" for i in range(W)]
        + [f"ao{i}" for i in range(W)]
        + scalars
        + flags
        + [f"cov{i}{j}" for i in range(3) for j in range(3)]
    )
    start_cols = ["start_y_mm", "start_balance_kpa"]  # pt_str_start's arguments, nan: no start
    cases = Table(
        "str_cases.csv",
        case_cols + start_cols,
        "SelfTuningController(**kwargs) / .paper(**kwargs) as pt_str_config (pneutune.embedded.pack_config: "
        "max_trace resolved, robust band 0, 0 = off); cases:\n"
        + "\n".join(f"{i}: {c[5]}" for i, c in enumerate(STR_CASES)),
    )
    steps = Table(
        "str_steps.csv",
        ["case", "gap", "r_mm", "ra_mm", "y_mm", "u_kpa"] + STR_STATE_COLS,
        "one row per SelfTuningController.step(r_mm, y_mm) -> u_kpa, ra_mm the reference 2 + d samples ahead "
        "(pt_str_step_preview; gap 1: mark_gap() instead, no step; "
        "u_kpa nan), with the whole state after it (thn, gainn, pn: the RLS's normalised theta~, gain~, P~; "
        "hy, hr, hua, hv, hup: the history rows newest first; t: T; guard_margin: relative distance of the "
        "step's design attempt to a guard threshold, inf if none)",
    )
    for ci, (kind, kwargs, plant, n, gaps, _) in enumerate(STR_CASES):
        rng = np.random.default_rng(SEED + 10 + ci)
        rec = _str_ctor(kind, kwargs)
        _start(rec, plant)
        refs, meas, gap, ahead = linear_plant_run(rec, n, rng=rng, gaps=set(gaps), **plant)
        c = _str_ctor(kind, kwargs)
        row = str_config_row(c.config)
        row["case"] = ci
        row["start_y_mm"], row["start_balance_kpa"] = _start(c, plant)
        cases.add(**row)
        h = c.preview_samples
        for r, y, g, ra in zip(refs, meas, gap, ahead, strict=False):
            if g:
                c.mark_gap()
                steps.add(case=ci, gap=1.0, r_mm=r, ra_mm=math.nan, y_mm=y, u_kpa=math.nan, **_str_state(c, False))
                continue
            before = c.accepted_designs + c.rejected_designs
            if h:
                c.preview([math.nan] * (h - 1) + [ra])
            u = c.step(r, y)
            steps.add(
                case=ci,
                gap=0.0,
                r_mm=r,
                ra_mm=ra if h else math.nan,  # nan: no preview (pt_str_step)
                y_mm=y,
                u_kpa=u,
                **_str_state(c, c.accepted_designs + c.rejected_designs > before),
            )
    # the C defaults: pt_str_default_config / pt_str_paper_config / pt_str_seal_config at the default limits
    from pneutune.control import SelfTuningConfig
    from pneutune.control.controllers import PAPER_SETTINGS, SEAL_SETTINGS

    defaults = Table(
        "str_defaults.csv",
        ["which"] + case_cols[1:],
        "which 0: SelfTuningConfig() (pt_str_default_config), 1: SelfTuningConfig(**PAPER_SETTINGS) "
        "(pt_str_paper_config), 2: SelfTuningConfig(**SEAL_SETTINGS) (pt_str_seal_config), packed as "
        "pt_str_config at their default limits",
    )
    configs = (SelfTuningConfig(), SelfTuningConfig(**PAPER_SETTINGS), SelfTuningConfig(**SEAL_SETTINGS))
    for which, cfg in enumerate(configs):
        defaults.add(which=which, **str_config_row(cfg))
    return [cases, steps, defaults]


# --------------------------------------------------------------------------------------------------
# Supervisor sequences: pneutune.loop.supervisor.Supervisor
# --------------------------------------------------------------------------------------------------

TRIP_CODES = {
    None: 0,
    "watchdog": 1,
    "sensor-nan": 2,
    "sensor-range": 3,
    "sensor-stuck": 4,
    "stroke": 5,
    "pressure": 6,
    "supply": 7,
    "estimator": 8,
}
#: The supervisor's setting in these vectors: stroke (mm), valve span (kPa), initial balance (kPa), Peq (kPa).
SUP_STROKE_MM, SUP_LIMITS_KPA, SUP_BALANCE_KPA, SUP_PEQ_KPA = 38.0, (-404.0, 404.0), 177.0, 202.0


def supervisor_config_vector() -> Table:
    """SupervisorConfig()'s thresholds as the supervisor derives them, so the C defaults are checked."""
    from pneutune.devices import LVDT, PRESSURE
    from pneutune.loop.supervisor import Supervisor
    from pneutune.runtime.config import SupervisorConfig

    c = SupervisorConfig()
    s = Supervisor(
        c,
        {"position": LVDT, "p1": PRESSURE, "p2": PRESSURE, "force": LVDT},
        SUP_STROKE_MM,
        SUP_LIMITS_KPA,
        SUP_BALANCE_KPA,
        SUP_PEQ_KPA,
    )
    t = Table(
        "supervisor_config.csv",
        [
            "stroke_mm",
            "p_eq_kpa",
            "stroke_min_mm",
            "stroke_max_mm",
            "p_min_kpa",
            "p_max_kpa",
            "supply_check_fraction",
            "stuck_samples",
            "watchdog_timeout_s",
            "estimator_warmup_samples",
            "rod_gain",
        ],
        "SupervisorConfig() defaults and the soft stroke limits Supervisor derives (rod_gain default 1.1)",
    )
    t.add(
        stroke_mm=SUP_STROKE_MM,
        p_eq_kpa=SUP_PEQ_KPA,
        stroke_min_mm=s.stroke_min_mm,
        stroke_max_mm=s.stroke_max_mm,
        p_min_kpa=c.p_min_kpa,
        p_max_kpa=c.p_max_kpa,
        supply_check_fraction=c.supply_check_fraction,
        stuck_samples=c.stuck_samples,
        watchdog_timeout_s=c.watchdog_timeout_s,
        estimator_warmup_samples=c.estimator_warmup_samples,
        rod_gain=s.rod_gain,
    )
    return t


def supervisor_sequences() -> Table:
    """Per-sample measurement and estimate checks through the Python Supervisor, faults injected."""
    t = Table(
        "supervisor.csv",
        [
            "case",
            "kind",
            "time_s",
            "v0",
            "v1",
            "v2",
            "v3",
            "position_mm",
            "p1_kpa",
            "p2_kpa",
            "a1",
            "b2",
            "balance_kpa",
            "trip",
            "safe_balance_kpa",
        ],
        "Supervisor(SupervisorConfig(), devices transducers, stroke 38 mm, limits (-404, 404), balance 177, "
        "Peq 202): "
        "kind 0 = check_measurement(volts v0..v3, position_mm, p1, p2), 1 = check_estimate(a1, b2, balance), "
        "2 = io_failed at time_s (clock), 3 = io_ok at time_s; trip = latched Trip.check code after the call "
        "(0 none, 1 watchdog, 2 sensor-nan, 3 sensor-range, 4 sensor-stuck, 5 stroke, 6 pressure, 7 supply, "
        "8 estimator)",
    )
    c = _SupervisorCases(t)
    # one random stream through all the cases, in this order: the file is reproducible byte for byte
    _sensor_fault_cases(c)
    _limit_cases(c)
    _estimate_cases(c)
    _watchdog_cases(c)
    return t


class _SupervisorCases:
    """The rows of supervisor.csv: a fresh Supervisor per case, one call per row (`meas`, `est`, `io`) with the
    latched trip and the safe balance after it; healthy readings from one seeded random stream."""

    def __init__(self, t: Table):
        from pneutune.devices import FORCE, LVDT, PRESSURE

        self.t = t
        self.trans = {"position": LVDT, "p1": PRESSURE, "p2": PRESSURE, "force": FORCE}
        self.rng = np.random.default_rng(SEED + 4)

    def healthy(self, k, y=19.0, p1=300.0, p2=150.0, f=20.0):
        """Engineering values (position, p1, p2, force) with the sensors' noise."""
        rng = self.rng
        return [y + rng.normal(0, 0.01), p1 + rng.normal(0, 0.5), p2 + rng.normal(0, 0.5), f + rng.normal(0, 0.3)]

    def new(self):
        """A Supervisor as the file's comment describes, its watchdog started at t = 0."""
        from pneutune.loop.supervisor import Supervisor
        from pneutune.runtime.config import SupervisorConfig

        s = Supervisor(SupervisorConfig(), self.trans, SUP_STROKE_MM, SUP_LIMITS_KPA, SUP_BALANCE_KPA, SUP_PEQ_KPA)
        s.start(0.0)
        return s

    def _row(self, s, **values) -> None:
        self.t.add(**values, trip=TRIP_CODES[s.trip.check if s.trip else None], safe_balance_kpa=s.safe_balance_kpa)

    def meas(self, case, s, k, eng, volts=None):
        """Kind 0: check_measurement of sample k (the voltages of `eng` unless `volts` is given)."""
        from pneutune.devices import FORCE, LVDT, PRESSURE

        y, p1, p2, f = eng
        v = (
            volts
            if volts is not None
            else [LVDT.to_volts(y), PRESSURE.to_volts(p1), PRESSURE.to_volts(p2), FORCE.to_volts(f)]
        )

        class M:  # the fields check_measurement reads
            position_mm, p1_kpa, p2_kpa, force_n = y, p1, p2, f
            position_v, p1_v, p2_v, force_v = v

        s.check_measurement(M, k * 0.036)
        self._row(
            s,
            case=case,
            kind=0,
            time_s=k * 0.036,
            v0=v[0],
            v1=v[1],
            v2=v[2],
            v3=v[3],
            position_mm=y,
            p1_kpa=p1,
            p2_kpa=p2,
            a1=0.0,
            b2=0.0,
            balance_kpa=0.0,
        )

    def est(self, case, s, k, a1, b2, bal):
        """Kind 1: check_estimate of sample k."""
        s.check_estimate(a1, b2, bal, k * 0.036)
        self._row(
            s,
            case=case,
            kind=1,
            time_s=k * 0.036,
            v0=0.0,
            v1=0.0,
            v2=0.0,
            v3=0.0,
            position_mm=0.0,
            p1_kpa=0.0,
            p2_kpa=0.0,
            a1=a1,
            b2=b2,
            balance_kpa=bal,
        )

    def io(self, case, s, kind, now):
        """Kind 2: io_failed at clock time `now`; kind 3: io_ok."""
        if kind == 2:
            s.io_failed(OSError("timeout"), now, now)
        else:
            s.io_ok(now)
        self._row(
            s,
            case=case,
            kind=kind,
            time_s=now,
            v0=0.0,
            v1=0.0,
            v2=0.0,
            v3=0.0,
            position_mm=0.0,
            p1_kpa=0.0,
            p2_kpa=0.0,
            a1=0.0,
            b2=0.0,
            balance_kpa=0.0,
        )


def _sensor_fault_cases(c: _SupervisorCases) -> None:
    """Cases 0-2: a NaN reading, a frozen LVDT, a broken pressure wire."""
    from pneutune.devices import FORCE, LVDT, PRESSURE

    # 0: healthy, then a NaN force reading at k = 20
    s = c.new()
    for k in range(25):
        e = c.healthy(k)
        v = None
        if k == 20:
            v = [LVDT.to_volts(e[0]), PRESSURE.to_volts(e[1]), PRESSURE.to_volts(e[2]), math.nan]
        c.meas(0, s, k, e, v)
    # 1: the LVDT freezes at k = 10 (bit-identical voltage): trips after stuck_samples samples
    s = c.new()
    frozen = None
    for k in range(45):
        e = c.healthy(k)
        v = [LVDT.to_volts(e[0]), PRESSURE.to_volts(e[1]), PRESSURE.to_volts(e[2]), FORCE.to_volts(e[3])]
        if k >= 10:
            frozen = frozen or (v[0], e[0])
            v[0], e[0] = frozen
        c.meas(1, s, k, e, v)
    # 2: a broken p1 wire (0 V on the 1-5 V live zero) at k = 5
    s = c.new()
    for k in range(8):
        e = c.healthy(k)
        v = [
            LVDT.to_volts(e[0]),
            0.0 if k >= 5 else PRESSURE.to_volts(e[1]),
            PRESSURE.to_volts(e[2]),
            FORCE.to_volts(e[3]),
        ]
        c.meas(2, s, k, e, v)


def _limit_cases(c: _SupervisorCases) -> None:
    """Cases 3, 4 and 11: the soft stroke limit, a lost supply, a chamber over-pressure."""
    # 3: the load runs past the soft stroke limit (37 mm of 38)
    s = c.new()
    for k in range(30):
        c.meas(3, s, k, c.healthy(k, y=19.0 + 0.7 * k))
    # 4: supply lost: both chamber pressures decay (the supply check trips first)
    s = c.new()
    for k in range(30):
        c.meas(4, s, k, c.healthy(k, p1=300.0 * 0.85**k + 10, p2=150.0 * 0.85**k + 10))
    # 11: a chamber over-pressure (p1 above p_max_kpa, still a valid voltage)
    s = c.new()
    for k in range(10):
        c.meas(11, s, k, c.healthy(k, p1=560.0 + 5.0 * k))


def _estimate_cases(c: _SupervisorCases) -> None:
    """Cases 5-8: the safe balance's warm-up, then insane estimates (a1, b2, balance)."""
    # 5: estimates: warm-up of the safe balance, then an insane a1
    s = c.new()
    for k in range(60):
        c.est(5, s, k, -0.75 + 0.001 * k, 0.05, 170.0 + 0.1 * k)
    c.est(5, s, 60, -1.0, 0.05, 176.0)
    c.est(5, s, 61, -0.75, 0.05, 176.0)
    # 6: b2 <= 0; 7: NaN balance; 8: balance outside the valve span
    for case, args in ((6, (-0.75, 0.0, 177.0)), (7, (-0.75, 0.05, math.nan)), (8, (-0.75, 0.05, 404.5))):
        s = c.new()
        c.est(case, s, 0, -0.75, 0.05, 177.0)
        c.est(case, s, 1, *args)


def _watchdog_cases(c: _SupervisorCases) -> None:
    """Cases 9 and 10: the I/O watchdog."""
    # 9: I/O watchdog: failures from t = 1.0 s trip once 0.25 s pass without a good exchange
    #    (times chosen off the exact 0.25 s tie, which float cannot reproduce)
    s = c.new()
    c.io(9, s, 3, 0.9)
    for k in range(12):
        c.io(9, s, 2, 1.0 + 0.031 * k)
    # 10: failures interleaved with good exchanges never trip
    s = c.new()
    for k in range(20):
        c.io(10, s, 2 if k % 3 else 3, 0.1 * k)


GENERATORS = [
    valve_vectors,
    supervisor_vectors,
    supervisor_config_vector,
    supervisor_sequences,
    diophantine_vectors,
    rls_vectors,
    str_vectors,
]


def build() -> dict[str, str]:
    files: dict[str, str] = {}
    for gen in GENERATORS:
        out = gen()
        for t in out if isinstance(out, list) else [out]:
            files[t.name] = t.text()
    return files


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="compare with the committed files instead of writing")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    files = build()
    if args.check:
        stale = {}
        for n, txt in files.items():
            path = args.out / n
            diffs = ["missing"] if not path.exists() else compare_text(path.read_text(), txt)
            if diffs:
                stale[n] = diffs
        if stale:
            print("stale vectors (run embedded/tools/gen_vectors.py):", ", ".join(stale))
            for n, diffs in stale.items():
                for d in diffs:
                    print(f"  {n}: {d}")
            return 1
        print(f"{len(files)} vector files up to date (within rtol {CHECK_RTOL:g}; integers exact)")
        return 0
    args.out.mkdir(parents=True, exist_ok=True)
    for n, txt in files.items():
        (args.out / n).write_text(txt)
        print(f"wrote {args.out / n} ({txt.count(chr(10))} lines)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
