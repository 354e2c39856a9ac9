"""The seal's Coulomb level observed from the measured pressures, for the tracking feed-forward (issue 22).

From no knowledge the default self-tuner has no Coulomb level for `friction_comp`'s feed-forward.  The
friction is observable from the chambers: on a sliding load the force they exert over A1, in kPa of u',

    u_held = p1 - p2 / 1.1                                                     (eqs. 1-3 inverted)

balances gravity (a constant), inertia (x a), viscous friction (x y') and the Coulomb level (x sign y'), so a
least-squares fit (forgetting `FORGET` per sliding sample) of u_held on [sign y', y', 1, a] gives the Coulomb
level without the load's mass.  y' and a are the central differences one sample back (the pressures of that
sample).  The samples used are the ones **sliding through both samples**: both one-sided differences beyond
`SPEED_MM_S` and of one sign.  A sample whose central difference passes the gate but which straddles a stop (a
reversal, a stick) holds about half the Coulomb force: on the nominal lip seal's sine 30 mm @ 0.5 Hz (seed 0)
the central-difference gate alone (`FineLaw.observe`'s) fitted 19.3-20.0 kPa against the twin's 21.2-21.7 kPa
(docs/rig.md: 2.5 N + 0.010 N/kPa x (p1 + p2) over A1); the rule here, 21.3 on the same trace.

Once `MIN_SAMPLES` each way are in and the level is >= `MIN_KPA` (an air bearing's fit scatters about 0 by ~2
kPa: it gets no feed-forward), `apply` (each step, before the law) makes it `friction_comp`'s Coulomb level each
way, kept (no adaptation from the law's effort): the fraction a prior gets while tracking
(``friction_tracking_fraction``, else ``friction_prior_fraction``) while the **reference** has moved in each of
the last `friction_comp.TRACKING_SAMPLES` samples (a sine, a ramp), `HOLD_FRACTION` of it otherwise (a square's
jump and its holds).  The direction is `friction_comp`'s, ``friction_lead_samples`` included.

Why not a prior's half at the holds as well: on the lip-seal envelope (`benchmarks/friction_comp.py --envelope 40
--seed 2022 --observer`) the level fitted within -20 ... +30 % (median +2 %) of each plant's, but applied as a
prior is (half at the holds) 33 / 40 plants failed (today's default 28, each plant's own prior 25): the level
comes on mid-run (4-22 s in, once the squares' slips have given `MIN_SAMPLES` sliding samples each way), after
the estimator has learnt the plant without it, and the ±5 mm overshoots rose (e.g. 18 -> 30 %).  With the level
only while the reference tracks: 27 / 40.  The loop feeds it through the self-tuner's per-sample `observe` hook; the
C core's port is embedded/src/pt_observer.c (statement for statement; its solve is `np.linalg.solve`'s LU with
partial pivoting written out), fed by pt_str_observe.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from pneutune._typing import FloatArray
from pneutune.control import friction_comp as FR

SPEED_MM_S = 5.0  #: sliding: both one-sided speeds above this (mm/s), as FineLaw's observe gate
MAX_ACCEL_MM_S2 = 1000.0  #: and |a| below this (mm/s^2): a slip or a jump is not resolved by 3 samples
FORGET = 0.999  #: forgetting factor of the fit per sliding sample (FineLaw's observe_forget)
#: sliding samples each way before the level is applied: 20 (FineLaw's) brought it ~8 s into the fast sine and
#: its switching-on transient after 10 s (max error 1.69-2.42 mm, seeds 0-6); 5: 1.60-1.68 mm
MIN_SAMPLES = 5
#: a fitted level below this is not applied (kPa): the nominal Airpel's fits reach -0.3 ... 2.1 on its squares and
#: sines (seeds 0-6); the lip-seal envelope's Coulomb levels are >= ~10 kPa
MIN_KPA = 3.0
#: the fraction of the level fed forward while the reference does not track (see the module docstring)
HOLD_FRACTION = 0.0


class FrictionObserver:
    """The Coulomb level (kPa of u') fitted on line from the measured pressures and position (module docstring).

    `tracking_fraction`: the fraction fed forward while the reference tracks."""

    def __init__(self, tracking_fraction: float) -> None:
        self.tracking_fraction = tracking_fraction
        self.reset()

    def reset(self) -> None:
        """Nothing seen, no level."""
        self._ys: deque[float] = deque(maxlen=3)
        self._rs: deque[float] = deque(maxlen=FR.TRACKING_SAMPLES + 1)
        self._u = math.nan
        self._R = np.zeros((4, 4))
        self._q = np.zeros(4)
        self._n = {1: 0, -1: 0}
        self.coulomb_kpa = math.nan  #: the fitted Coulomb level (kPa of u'; NaN: not yet)

    @property
    def ready(self) -> bool:
        """True once the fitted level is fed forward (enough samples each way, and at least `MIN_KPA`)."""
        return math.isfinite(self.coulomb_kpa) and self.coulomb_kpa >= MIN_KPA

    def observe(self, u_held_kpa: float, y_mm: float, ts: float) -> None:
        """One reading: `u_held_kpa` (p1 - p2 / 1.1; NaN when vented), `y_mm`, the sample time `ts` (s)."""
        ys = self._ys
        ys.append(y_mm)
        u_prev, self._u = self._u, u_held_kpa
        if len(ys) < 3 or not (math.isfinite(u_prev) and all(map(math.isfinite, ys)) and ts > 0):
            return
        d1 = (ys[1] - ys[0]) / ts
        d2 = (ys[2] - ys[1]) / ts
        if min(abs(d1), abs(d2)) <= SPEED_MM_S or (d1 > 0) != (d2 > 0):
            return  # at rest, slow, or straddling a stop: not sliding through both samples
        v = 0.5 * (d1 + d2)
        a = (d2 - d1) / ts
        if abs(a) > MAX_ACCEL_MM_S2:
            return
        s = 1 if v > 0 else -1
        phi = np.array([float(s), v * 1e-3, 1.0, a * 1e-3])  # mm/s -> m/s: a well-scaled fit
        self._R = FORGET * self._R + np.outer(phi, phi)
        self._q = FORGET * self._q + phi * u_prev
        self._n[s] += 1
        if min(self._n.values()) < MIN_SAMPLES:
            return
        try:
            c = float(np.linalg.solve(self._R, self._q)[0])
        except np.linalg.LinAlgError:
            return
        if math.isfinite(c):
            self.coulomb_kpa = c

    def apply(self, reference_mm: float, fr: FloatArray) -> None:
        """Before this sample's law: the Coulomb levels of `fr` (the owner's `friction_comp` array, its tracking
        gain 1) from the level, by whether the reference tracks (module docstring).  Nothing until `ready`; a fit
        fallen below `MIN_KPA` after it was applied sets the levels to 0."""
        rs = self._rs
        rs.append(reference_mm)
        if not self.ready and fr[FR.FR_ON] == 0.0:
            return
        rl = list(rs)
        tracking = len(rl) == rs.maxlen and all(b != a for a, b in zip(rl, rl[1:], strict=False))
        fraction = self.tracking_fraction if tracking else HOLD_FRACTION
        level = min(fraction * self.coulomb_kpa, float(fr[FR.FR_MAX])) if self.ready else 0.0
        fr[FR.FR_ON] = 1.0
        fr[FR.FR_RATE] = 0.0
        fr[FR.FR_CU] = level
        fr[FR.FR_CD] = level
