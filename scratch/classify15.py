"""Classify the judged +-15 mm holds (after 10 s) by what their pulses did (nominal lip seal, default + fine JSON).

    .venv/bin/python scratch/classify15.py FINE_JSON SEEDS(a-b)
Per hold: steady error (true, last quarter), then the class:
  ok      |steady| <= 0.05 mm
  short   every pulse one way, the load never passed the target (the hold ran out)
  past    the load passed the target (a pulse landed past) and the pulses back had not finished
Also: pulses per hold, pulses fired in the judged quarter, unmoving pulses, the error at the quarter's start,
pulses back (against the hold's first direction) and how many of them did not move.
"""

import json
import sys
from collections import defaultdict

import numpy as np

from pneutune.control import SelfTuningController, ValveMap
from pneutune.control import fine_positioning as FP
from pneutune.experiments.runs import simulate_run
from pneutune.metrics import _last_quarter, step_segments
from pneutune.reference import Reference
from pneutune.rig import preset

fine = json.loads(sys.argv[1])
a, _, b = sys.argv[2].partition("-")
seeds = range(int(a), int(b) + 1)
orig_adapt, orig_fine = FP.FineLaw._adapt, FP.FineLaw._fine
log = []
kk = [0]


def fine_(self, r):
    n0 = self.pulses
    u = orig_fine(self, r)
    if self.pulses > n0:
        log.append([kk[0], "pulse", self._dir, self._e0, self._h[self._dir], None])
    return u


def adapt(self, d, move, want):
    for ev in reversed(log):
        if ev[1] == "pulse" and ev[5] is None:
            ev[5] = move
            break
    orig_adapt(self, d, move, want)


orig_step = FP.FineLaw.step


def step(self, owner, r, y, ahead):
    kk[0] += 1
    return orig_step(self, owner, r, y, ahead)


FP.FineLaw._adapt, FP.FineLaw._fine, FP.FineLaw.step = adapt, fine_, step
p = preset("lip-seal")
vm = ValveMap.for_rig(p, choked=False)
stats = defaultdict(list)
for seed in seeds:
    log.clear()
    kk[0] = 0
    ctrl = SelfTuningController(
        sample_time_s=p.sample_time, limits_kpa=vm.limits_kpa, fine_positioning=True, fine_settings=fine
    )
    tr = simulate_run(p, ctrl, vm, Reference("square", 15.0, 0.25), 30.0, seed=seed)
    t = np.asarray(tr.data["time_s"])
    y = np.asarray(tr.data["true_position_mm"])
    r = np.asarray(tr.data["reference_mm"])
    for s in step_segments(tr):
        if s.t_s < 10.0:
            continue
        q = _last_quarter(s)
        qs, qe = (q.start, q.stop) if isinstance(q, slice) else (int(np.min(q)), int(np.max(q)) + 1)
        i0 = int(np.searchsorted(t, s.t_s))
        lev = r[qs]
        ss = float(np.mean(y[q] - r[q]))
        up = lev > r[i0 - 1]
        sgn = 1 if up else -1
        ev = [e for e in log if i0 <= e[0] - 1 < qe]
        passed = bool(np.any(sgn * (y[i0:qe] - lev) > 0.0))
        e_q = float(lev - y[qs]) * sgn  # >0: short at the quarter's start
        cls = "ok" if abs(ss) <= 0.05 else ("past" if passed else "short")
        back = [e for e in ev if e[2] != sgn]
        stats[cls].append(
            dict(
                n=len(ev),
                inq=sum(1 for e in ev if e[0] - 1 >= qs),
                unm=sum(1 for e in ev if e[5] is not None and e[5] < 0.008),
                back=len(back),
                back_unm=sum(1 for e in back if e[5] is not None and e[5] < 0.008),
                eq=e_q,
                ss=abs(ss),
                down=not up,
                first_after=(ev[0][0] - 1 - i0) * p.sample_time if ev else np.nan,
            )
        )
tot = sum(len(v) for v in stats.values())
print(f"fine {sys.argv[1]} seeds {sys.argv[2]}: {tot} holds")
for cls in ("ok", "short", "past"):
    v = stats[cls]
    if not v:
        continue
    f = lambda k: np.mean([x[k] for x in v])  # noqa: E731
    print(
        f"  {cls:5s} {len(v):3d} (down {sum(x['down'] for x in v)}): steady {min(x['ss'] for x in v):.3f}-{max(x['ss'] for x in v):.3f}"
        f" (median {np.median([x['ss'] for x in v]):.3f}); pulses {f('n'):.1f}, in quarter {f('inq'):.2f}, unmoving {f('unm'):.2f};"
        f" back {f('back'):.2f} (unmoving {f('back_unm'):.2f}); short by at the quarter {np.median([x['eq'] for x in v]):+.3f} mm (median)"
    )
