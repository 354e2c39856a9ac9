"""Trace the +-15 mm holds (nominal lip seal, default fine positioning): per judged hold, its pulses and end.

.venv/bin/python scratch/trace15.py SEED [fine-json]
"""

import json
import sys

import numpy as np

from pneutune.control import SelfTuningController, ValveMap
from pneutune.control import fine_positioning as FP
from pneutune.experiments.runs import simulate_run
from pneutune.metrics import _last_quarter, step_segments
from pneutune.reference import Reference
from pneutune.rig import preset

seed = int(sys.argv[1])
fine = json.loads(sys.argv[2]) if len(sys.argv) > 2 else {}
amp = float(sys.argv[3]) if len(sys.argv) > 3 else 15.0
log = []
k = [0]
orig_step, orig_adapt, orig_fine = FP.FineLaw.step, FP.FineLaw._adapt, FP.FineLaw._fine


def step(self, owner, r, y, ahead):
    k[0] += 1
    m0 = self._mode
    u = orig_step(self, owner, r, y, ahead)
    if m0 == FP.TRACK and self._mode != FP.TRACK:
        log.append((k[0], "enter", r - y, u))
    return u


def fine_(self, r):
    m0, n0 = self._mode, self.pulses
    u = orig_fine(self, r)
    if self.pulses > n0:
        log.append((k[0], "pulse", self._e0, self._dir * self._h[self._dir], self._width))
    if m0 != FP.DONE and self._mode == FP.DONE:
        log.append((k[0], "done", r - self._mean_y()))
    return u


def adapt(self, d, move, want):
    log.append((k[0], "move", d * move))
    orig_adapt(self, d, move, want)


FP.FineLaw.step, FP.FineLaw._adapt, FP.FineLaw._fine = step, adapt, fine_
p = preset("lip-seal")
vm = ValveMap.for_rig(p, choked=False)
ctrl = SelfTuningController(
    sample_time_s=p.sample_time, limits_kpa=vm.limits_kpa, fine_positioning=True, fine_settings=fine
)
tr = simulate_run(p, ctrl, vm, Reference("square", amp, 0.25), 30.0, seed=seed)
t = np.asarray(tr.data["time_s"])
y = np.asarray(tr.data["true_position_mm"])
r = np.asarray(tr.data["reference_mm"])
errs = []
for s in step_segments(tr):
    if s.t_s < 10.0:
        continue
    q = _last_quarter(s)
    ss = float(np.mean(y[q] - r[q]))
    errs.append(abs(ss))
    i0 = int(np.searchsorted(t, s.t_s))
    i1 = q.stop if isinstance(q, slice) else int(np.max(q)) + 1
    qs = q.start if isinstance(q, slice) else int(np.min(q))
    lev = r[i0 + 1]
    print(
        f"hold t={s.t_s:6.2f} r={lev:5.1f}  steady(y-r)={ss:+.4f}  end(y-r)={y[i1 - 1] - lev:+.4f}  q@{t[qs] - s.t_s:.2f}s"
    )
    for ev in log:
        # log k is 1-based sample count; sample index = k-1
        ti = ev[0] - 1
        if i0 <= ti < i1 + 2:
            tt = t[ti] - s.t_s if ti < len(t) else float("nan")
            rest = " ".join(f"{v:+.3f}" if isinstance(v, float) else str(v) for v in ev[2:])
            print(f"    {tt:5.2f}s {ev[1]:5s} {rest}")
print(f"seed {seed}: median {np.median(errs):.4f} max {np.max(errs):.4f}  n={len(errs)}")
