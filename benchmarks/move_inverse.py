"""What a feed-forward must do for issue 21's trapezoidal move, measured on the twin; printed, nothing asserted.

Three measurements, nominal Airpel, 10 mm moves at 100 mm/s and 2000 mm/s^2 (`benchmarks/move_diagnosis.py`'s):

1. **The plant's structure.**  The default's closed-loop trace of the moves (22 s, seed 0; the samples after
   10 s), fitted by least squares on the measured position with eq. (11)'s structure (the model the self-tuner
   identifies and inverts: y' = -a1 y'(t-1) + b2 u'(t-2) + d) and with richer ones: a second a-coefficient and
   b1, b3 (u' acting one sample early and one sample late).  Printed: the coefficients, the residual RMS and, for
   the richest, the zeros of B = b1 z^-1 + b2 z^-2 + b3 z^-3.
2. **The command that does the move.**  On the twin without sensor noise, at rest at the balance, a command of
   45 samples found by Gauss-Newton on the tracking error (finite-difference Jacobian): what the plant can do.
3. **How far a feed-forward alone lands.**  The same noise-free twin driven open loop (the loop's feedback does
   only what is left) by: the default's inverse A / b2 on the reference 2 samples ahead (its a1, b2 after the
   closed-loop run), the exact inverse of the richest fit (its stable zero inverted causally, the one outside
   the unit circle as the anticausal series on 3 more samples of reference ahead), and the Gauss-Newton command.
   Both directions, the move starting at four phases of the sample interval.  Printed: the largest error during
   the move and 0.25 s after it, and where the load lands (the error 2.5 s later: the plant integrates, so a
   command that is slightly wrong leaves the load off the target for good).

The settling goal is 0.25 s into +-0.02 mm; the default's disturbance response decays with its slowest observer
pole (tau = 0.22 s, docs/control.md), so a landing error e0 is inside the band by then only if
e0 <= 0.02 mm x exp(0.25 / 0.22), about 0.06 mm: the feed-forward alone must land that close.

    python benchmarks/move_inverse.py [--mass-kg 9] [--sample-time-s 0.025]   (another plant: the Airpel changed)
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

SETTLE_S = 10.0
BAND_MM = 0.02
SETTLE_GOAL_S = 0.25
SLOWEST_OBSERVER_S = 0.22  # SelfTuningConfig.observer_time_constants_s's slower one
N_GN = 45  # samples of the Gauss-Newton command
N0 = 5  # samples of rest before the move in it
EXTRA_AHEAD = 3  # samples of reference ahead for the anticausal series


def closed_loop_trace(params):  # type: ignore[no-untyped-def]
    """The default's ±10 mm moves on `params` (move_diagnosis.py's run) and the controller after it."""
    from pneutune.control import SelfTuningController, ValveMap
    from pneutune.experiments.runs import simulate_run
    from pneutune.reference import MotionProfile, TrapezoidalMove

    vm = ValveMap.for_rig(params, choked=False)
    c = SelfTuningController(sample_time_s=params.sample_time, limits_kpa=vm.limits_kpa)
    moves = tuple(TrapezoidalMove(dist, 100.0, 2000.0) for dist in [-5.0] + [10.0, -10.0] * 6)
    tr = simulate_run(params, c, vm, MotionProfile(moves, dwell_s=1.5), 22.0, seed=0)
    return tr.data, c


def fit_structures(data: dict[str, np.ndarray]) -> dict[str, tuple[np.ndarray, float]]:
    """Least-squares fits of y'(t) on past y' and u' (and a constant) after SETTLE_S: name -> (theta, residual RMS)."""
    t, y, u = data["time_s"], data["position_mm"], data["u_prime_kpa"]
    dy = np.diff(y, prepend=y[0])
    k = np.nonzero(t >= SETTLE_S)[0]
    one = np.ones(len(k))
    structures = {
        "eq. (11): -a1, b2": [dy[k - 1], u[k - 2], one],
        "-a1, -a2, b2": [dy[k - 1], dy[k - 2], u[k - 2], one],
        "-a1, b2, b3": [dy[k - 1], u[k - 2], u[k - 3], one],
        "-a1, -a2, b1, b2, b3": [dy[k - 1], dy[k - 2], u[k - 1], u[k - 2], u[k - 3], one],
    }
    out = {}
    for name, cols in structures.items():
        X = np.column_stack(cols)
        th, *_ = np.linalg.lstsq(X, dy[k], rcond=None)
        out[name] = (th, float(np.sqrt(np.mean((dy[k] - X @ th) ** 2))))
    return out


def paper_inverse(r: np.ndarray, a1: float, b2: float) -> np.ndarray:
    """u'(t) - Bp = A r(t + 2) / b2 with A = (1 - z^-1)(1 + a1 z^-1): the default's preview on the reference ahead."""
    n = len(r) - 2 - EXTRA_AHEAD
    return np.array([(r[i + 2] + (a1 - 1.0) * r[i + 1] - a1 * r[i]) / b2 for i in range(n)])


def rich_inverse(r: np.ndarray, th: np.ndarray) -> np.ndarray:
    """u'(t) - Bp = A / B r(t + 1) for A = (1 - z^-1)(1 - t1 z^-1 - t2 z^-2), B = z^-1 b1 (1 - zs z^-1)(1 - zu z^-1).

    1 / (1 - zs z^-1) is run causally (|zs| < 1); 1 / (1 - zu z^-1) with |zu| > 1 as its anticausal series
    -sum_k zu^-k z^k, k = 1..EXTRA_AHEAD (the reference that many samples further ahead).
    """
    t1, t2, b1, b2, b3 = (float(v) for v in th[:5])
    zs, zu = sorted(np.roots([b1, b2, b3]).real, key=abs)
    n = len(r) - 2 - EXTRA_AHEAD
    s = np.array([-sum(zu ** (-j) * r[i + 1 + j] for j in range(1, EXTRA_AHEAD + 1)) for i in range(n)])
    a = (1.0, -(1.0 + t1), t1 - t2, t2)
    w = np.zeros(n)
    for i in range(n):
        As = sum(a[j] * s[max(i - j, 0)] for j in range(4))
        w[i] = As / b1 + (zs * w[i - 1] if i else 0.0)
    return w


class QuietTwin:
    """`params` without sensor noise, brought to rest at `start_mm` under P control at the true balance."""

    def __init__(self, params) -> None:  # type: ignore[no-untyped-def]
        from pneutune.control import ValveMap
        from pneutune.rig import Rig

        self.params = replace(params, position_noise_mm=0.0, pressure_noise_kpa=0.0, force_noise_n=0.0)
        self.vm = ValveMap.for_rig(self.params, choked=False)
        self.rig = Rig(self.params, seed=0)

    def run(self, start_mm: float, u_ff: np.ndarray, tail: int = 0) -> tuple[float, np.ndarray]:
        """(y0, y): y[i] read after command i (balance + u_ff[i]), then `tail` samples at the balance."""
        rig, vm = self.rig, self.vm
        rig.reset(start_mm)
        bal = rig.balance_kpa
        m = rig.step(*vm.volts(bal))
        for _ in range(150):
            m = rig.step(*vm.volts(vm.clip(2.5 * (start_mm - m.position_mm) + bal)))
        y0 = m.position_mm
        ys = []
        for du in list(u_ff) + [0.0] * tail:
            m = rig.step(*vm.volts(vm.clip(bal + du)))
            ys.append(m.position_mm)
        return y0, np.array(ys)


def sampled_move(distance_mm: float, phase: float, n: int, ts: float) -> np.ndarray:
    """The move's offset at sample i (i - N0 + phase) Ts, 0 before its start."""
    from pneutune.reference import TrapezoidalMove

    mv = TrapezoidalMove(distance_mm, 100.0, 2000.0)
    return np.array([mv.offset((i - N0 + phase) * ts) for i in range(n)])


def gauss_newton(twin: QuietTwin, distance_mm: float, iterations: int = 6) -> tuple[np.ndarray, float]:
    """The command (kPa over the balance) that makes the quiet twin follow the move: (u, largest error mm)."""
    start = 14.0 if distance_mm > 0 else 24.0
    r = sampled_move(distance_mm, 0.0, N_GN + 1, twin.params.sample_time)[1:]  # y[i] is read after command i

    def err(u: np.ndarray) -> np.ndarray:
        y0, y = twin.run(start, u)
        return r - (y - y0)

    u = np.zeros(N_GN)
    for _ in range(iterations):
        e = err(u)
        J = np.zeros((N_GN, N_GN))
        for j in range(N_GN - 1):
            du = u.copy()
            du[j] += 1.0
            J[:, j] = e - err(du)
        u = u + np.linalg.solve(J.T @ J + 1e-4 * np.eye(N_GN), J.T @ e)
    return u, float(np.abs(err(u)).max())


def landing(twin: QuietTwin, distance_mm: float, u_ff: np.ndarray, r: np.ndarray) -> tuple[float, float]:
    """(largest |error| from the move's start to 0.25 s after its end, the error 2.5 s later), open loop."""
    from pneutune.reference import TrapezoidalMove

    ts = twin.params.sample_time
    start = 14.0 if distance_mm > 0 else 24.0
    tail = int(round(2.5 / ts))
    y0, y = twin.run(start, u_ff, tail=tail)
    rr = np.concatenate([r[1 : len(u_ff) + 1], np.full(tail, distance_mm)])
    e = rr - (y - y0)
    n_end = N0 + int(math.ceil(TrapezoidalMove(distance_mm, 100.0, 2000.0).duration_s / ts + SETTLE_GOAL_S / ts)) + 1
    return float(np.abs(e[:n_end]).max()), float(e[-1])


def main() -> None:
    import argparse

    from pneutune.rig import AIRPEL

    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--mass-kg", type=float, default=AIRPEL.mass_kg, help="load mass (default the Airpel's)")
    ap.add_argument("--sample-time-s", type=float, default=AIRPEL.sample_time, help="sample interval Ts")
    args = ap.parse_args()
    params = replace(AIRPEL, mass_kg=args.mass_kg, sample_time=args.sample_time_s)
    print(
        f"issue 21's trapezoid (10 mm, 100 mm/s, 2000 mm/s^2) on the Airpel, {params.mass_kg:g} kg, "
        f"Ts {1000 * params.sample_time:g} ms"
    )
    data, c = closed_loop_trace(params)
    a1, b2, _ = c.estimate
    print(f"1. structure of the default's closed-loop moves after {SETTLE_S:g} s (measured position):")
    fits = fit_structures(data)
    for name, (th, rms) in fits.items():
        print(f"   {name:24s} theta {np.array2string(th[:-1], precision=4)}, residual RMS {rms:.4f} mm")
    th_rich = fits["-a1, -a2, b1, b2, b3"][0]
    zeros = np.roots(th_rich[2:5])
    print(f"   B's zeros (richest): {np.array2string(zeros.real, precision=3)} (|z| > 1: the inverse is not causal)")

    twin = QuietTwin(params)
    print("2. the command that does the move on the noise-free twin (Gauss-Newton, kPa over the balance):")
    best = {}
    for dist in (10.0, -10.0):
        u, emax = gauss_newton(twin, dist)
        best[dist] = u
        print(f"   {dist:+.0f} mm: {np.array2string(u[2:12], precision=1)} ... largest error {emax:.3f} mm")

    bound = BAND_MM * math.exp(SETTLE_GOAL_S / SLOWEST_OBSERVER_S)
    print(
        f"3. a feed-forward alone, open loop on the noise-free twin: largest error during + {SETTLE_GOAL_S:g} s / "
        f"where it lands (mm); landing within about {bound:.2f} mm is what the settling goal needs"
    )
    print(f"   (the default's inverse with its a1 = {a1:.3f}, b2 = {b2:.4f} after the run)")
    n = N_GN + 2 + EXTRA_AHEAD
    for dist in (10.0, -10.0):
        for phase in (0.0, 0.25, 0.5, 0.75):
            r = sampled_move(dist, phase, n, params.sample_time)
            cols = []
            for u_ff in (paper_inverse(r, a1, b2), rich_inverse(r, th_rich)):
                during, land = landing(twin, dist, u_ff, r)
                cols.append(f"{during:5.2f} / {land:+6.3f}")
            gn = ""
            if phase == 0.0:
                during, land = landing(twin, dist, best[dist], r)
                gn = f"   Gauss-Newton {during:5.3f} / {land:+6.3f}"
            print(f"   {dist:+.0f} mm, phase {phase:4.2f}: default's inverse {cols[0]}   richest fit's {cols[1]}{gn}")


if __name__ == "__main__":
    main()
