"""Seal-friction compensation of the default self-tuner (issue 22): a per-direction Coulomb feed-forward.

A lip seal opposes motion with a Coulomb force Fc per direction (and holds the load up to a breakaway force
Fs > Fc while stuck; docs/rig.md).  The self-tuner's integrator carries that force as part of its command,
so each reversal needs the integrator to swing by (Fc_up + Fc_down) / A1 kPa: it winds up while the seal
holds, the load breaks away late and slips past.  The compensation adds the Coulomb force of the direction
the law wants to move in to the command, so the linear law sees (nearly) the frictionless plant it models:

    c(t) = +c_up  while the law drives up,   -c_down  while it drives down      (kPa, u' = v + Bp + c)

(the classical Coulomb feed-forward, Armstrong-Helouvry, Dupont & Canudas de Wit 1994, Sec. 5.2; per
direction as Zhu & Barth 2010).  The direction is the one the law's target moves in (the desired velocity's
sign, as Zhu & Barth's feed-forward uses it); with the target at rest, it turns towards the target only once the
load *rests* outside a band of +-``band`` mm: a load still slipping past keeps the direction it slips in (flipping
then pushes it back while the chambers still hold the breakaway force, and the seal hunts about the target: a
1-1.5 mm limit cycle on the nominal lip seal, measured), and a load resting near its target does not switch the
feed-forward back and forth (no chatter of the regulators).  c moves towards its new value by at most ``slew``
kPa per sample (the regulators see a ramp, not a jump).

**From no knowledge** the two levels start at 0 and adapt on line while the load moves in the latched
direction: the law's own output v (balance and compensation excluded) is what the linear law still adds
against the plant, and averaged over a move (where the inertial part integrates to zero) it is the friction
left uncompensated, so

    c_up   += rate x v     while moving up   (y' > gate and driving up)
    c_down -= rate x v     while moving down (y' < -gate and driving down)

each kept within [0, c_max] (Zhu & Barth 2010's adaptive Coulomb law, its sliding variable replaced by the
law's effort).  **With a prior** (``friction_coulomb_n`` over the piston area: a session's fit) the levels
start at ``friction_prior_fraction`` (0.5) of it and, by default, stay (rate 0): the law's effort also
carries the preview's inertial feed-forward, and adapting on it drifted an air bearing's levels off its
~0.1 kPa (the Airpel's sine 8 mm @ 0.1 Hz RMS error went 0.013 -> 0.060 mm).  The full level made the lip seal
hunt about its targets (`controllers.FRICTION_PRIOR_FRACTION`).  On an air bearing the prior is ~0.02 N and the
compensation does next to nothing.

**Tracking** (opt-in, at the end of SelfTuningConfig; issue 22's sines): ``friction_tracking_fraction`` feeds
that fraction of the prior (instead of the prior fraction) while the target has moved in each of the last
`TRACKING_SAMPLES` samples (a sine, a ramp: sliding, where the whole Coulomb level is what the law misses; a
square's jump and the holds keep the prior fraction that does not hunt), and ``friction_lead_samples`` takes the
direction, while the target moves, from its velocity extrapolated that many samples on, d + lead (d - d_prev):
the swing of 2 Fc at a reversal then reaches the seal on time through the regulators' lag (the target is already
the reference 2 + d samples ahead; one more sample is what the twin's own friction fed forward showed best,
`pneutune.experiments.tracking_floor`).  Both 1.0 with a session's prior: the nominal lip seal's sine 30 mm @
0.5 Hz max error 3.1 -> 1.81-1.87 mm (docs/control.md, "Friction").

**Smooth reversal** (``friction_reversal_speed_mm_s`` v0 > 0, at the end of SelfTuningConfig; off by default):
while tracking, the level is scaled by min(|v| / v0, 1), v the target's velocity extrapolated by the lead (the
direction's), so the feed-forward passes through 0 at the previewed reversal instead of flipping by 2 Fc in one
or two samples (the smooth Coulomb model's saturation, Olsson, Åström, Canudas de Wit, Gäfvert & Lischinsky 1998,
Sec. 2; Armstrong-Helouvry et al. 1994, Sec. 4).  The flip is most of the sines' ringing of u' (nominal lip seal,
observer + tracking settings, seeds 0-2: the feed-forward alone rings 2.22-2.24 of u''s 2.36-2.37 kPa on the sine
30 mm @ 0.5 Hz); v0 = 12 mm/s: 1.14-1.22 kPa, max error 1.74-1.91 mm (docs/control.md, "The smooth reversal").
A square's jump (not tracking) keeps the sign.

**Breakaway ramp** (``ramp`` > 0; off by default): while the load is stuck (|y'| < gate) outside the band, a
command towards the target rising by ``ramp`` per sample, dropped the sample the load moves.  It breaks the seal
free sooner, but the chambers still hold the breakaway force when it drops, and the slip that follows
(2 (Fs - Fc) / k, `pneutune.experiments.stick_slip`) carries the load past the band: on the nominal lip seal it
hunts with 0.8-1.5 mm peak to peak.  It is kept for study, not used by default.

The kernel works on one caller-owned float64 array (`N_FR` entries: settings then state), as `_kernels`
does; the C core mirrors it statement for statement (embedded/src/pt_friction.c, pneutune.h "Friction").
"""

from __future__ import annotations

import math

from pneutune._typing import FloatArray, njit

# --- settings (set once from SelfTuningConfig) ----------------------------------------------------------
FR_ON = 0  #: 1.0: compensation on; 0.0: friction_step returns 0 and changes nothing
FR_C_UP0 = 1  #: initial Coulomb level driving up (kPa of u': the prior's N / A1, or 0)
FR_C_DN0 = 2  #: initial Coulomb level driving down (kPa, >= 0)
FR_RATE = 3  #: adaptation rate per sample (Ts / tau); 0: the levels stay at the prior
FR_BAND = 4  #: direction latch band on |tgt - y| (mm)
FR_GATE = 5  #: motion gate (mm per sample): adapt only while |y'| exceeds it
FR_MAX = 6  #: bound on each level (kPa)
FR_SLEW = 7  #: most the compensation changes per sample (kPa)
FR_RAMP = 8  #: breakaway ramp (kPa per sample) while stuck off target; 0: none
FR_LEAD = 9  #: samples the target's velocity is extrapolated by for the direction while it moves; 0: none
FR_TGAIN = 10  #: the levels' gain while tracking (the target moved in each of the last `TRACKING_SAMPLES`)
# --- state (reset by friction_reset) ----------------------------------------------------------------------
FR_DIR = 11  #: latched direction: +1 up, -1 down, 0 none yet
FR_CU = 12  #: Coulomb level driving up in use (kPa)
FR_CD = 13  #: Coulomb level driving down in use (kPa)
FR_COMP = 14  #: the compensation of the last sample (kPa)
FR_EXTRA = 15  #: the breakaway ramp's level (kPa, signed)
FR_TPREV = 16  #: the target last sample (mm)
FR_DPREV = 17  #: the target's change last sample (mm; 0 when it did not move)
FR_MOVING = 18  #: consecutive samples the target has moved
# --- settings added after the state (issue 22's ringing; the layout above is kept) --------------------------------
FR_REVERSAL = 19  #: while tracking, the level x min(|previewed velocity| / this, 1) (mm per sample); 0: a sign flip
N_FR = 20

#: Samples the target must have moved in a row for the tracking gain (``FR_TGAIN``) to apply: a sine or a ramp,
#: not a square's jump (the friction observer's rule, `fine_positioning`).
TRACKING_SAMPLES = 4


@njit()
def friction_reset(fr: FloatArray) -> None:
    """The state after construction: no direction yet, the levels at their initial values, no compensation."""
    fr[FR_DIR] = 0.0
    fr[FR_CU] = fr[FR_C_UP0]
    fr[FR_CD] = fr[FR_C_DN0]
    fr[FR_COMP] = 0.0
    fr[FR_EXTRA] = 0.0
    fr[FR_TPREV] = math.nan  # no target yet: the first one is no move
    fr[FR_DPREV] = 0.0
    fr[FR_MOVING] = 0.0


@njit()
def _reversal_weight(fr: FloatArray, pred_mm: float) -> float:
    """The smooth reversal's weight of the level (``FR_REVERSAL`` > 0, the target moving and about to track:
    `TRACKING_SAMPLES` running with this sample): min(|v| / v0, 1) of the previewed velocity `pred_mm` (mm per
    sample), through 0 at the previewed reversal (a sign flip is a 2 Fc step in u' twice a period: its second
    difference is the sines' ringing; Olsson et al. 1998's smooth Coulomb model); else 1."""
    v0: float = fr[FR_REVERSAL]
    if v0 > 0.0 and fr[FR_MOVING] >= TRACKING_SAMPLES - 1.0 and abs(pred_mm) < v0:
        return abs(pred_mm) / v0
    return 1.0


@njit()
def friction_step(fr: FloatArray, target_mm: float, y_mm: float, dy_mm: float, v_kpa: float) -> float:
    """This sample's compensation c (kPa) from the law's target `target_mm` and the position `y_mm` (e = target
    - y), the motion `dy_mm` = y'(t) and the law's output `v_kpa` (balance and compensation excluded).  Steps
    (module docstring):

      1. off: return 0
      2. direction: the sign of the target's change when it moves; else, with the load at rest (|y'| < gate)
         or no direction yet, +1 when e > band, -1 when e < -band; else the last one
      3. adapt: driving up and y' > gate: c_up += rate v; driving down and y' < -gate: c_down -= rate v;
         each clipped to [0, c_max]
      4. c moves towards +c_up (up), -c_down (down) or 0 (no direction yet) by at most slew
    """
    if fr[FR_ON] == 0.0:
        return 0.0
    band = fr[FR_BAND]
    gate = fr[FR_GATE]
    e_mm = target_mm - y_mm
    moves = target_mm > fr[FR_TPREV] or target_mm < fr[FR_TPREV]
    weight = 1.0
    if moves:  # the target moves: the direction it moves in (the desired velocity's sign)
        d_mm = target_mm - fr[FR_TPREV]
        fr[FR_DIR] = 1.0 if d_mm > 0.0 else -1.0
        pred = d_mm
        if fr[FR_LEAD] > 0.0 and fr[FR_MOVING] > 0.0:
            # moving two samples running: the velocity `lead` samples on (a reversal switches on time)
            pred = d_mm + fr[FR_LEAD] * (d_mm - fr[FR_DPREV])
            if pred > 0.0:
                fr[FR_DIR] = 1.0
            elif pred < 0.0:
                fr[FR_DIR] = -1.0
        weight = _reversal_weight(fr, pred)
        fr[FR_DPREV] = d_mm
        fr[FR_MOVING] += 1.0
    else:
        fr[FR_DPREV] = 0.0
        fr[FR_MOVING] = 0.0
        if fr[FR_DIR] == 0.0 or abs(dy_mm) < gate:
            # the target at rest: towards it once the load rests outside the band (a load still slipping keeps
            # the direction it slips in: flipping then pushes it back while the chambers hold the breakaway
            # force, and the seal hunts about the target)
            if e_mm > band:
                fr[FR_DIR] = 1.0
            elif e_mm < -band:
                fr[FR_DIR] = -1.0
    fr[FR_TPREV] = target_mm
    direction = fr[FR_DIR]
    cmax = fr[FR_MAX]
    if direction > 0.0 and dy_mm > gate:
        fr[FR_CU] = min(max(fr[FR_CU] + fr[FR_RATE] * v_kpa, 0.0), cmax)
    elif direction < 0.0 and dy_mm < -gate:
        fr[FR_CD] = min(max(fr[FR_CD] - fr[FR_RATE] * v_kpa, 0.0), cmax)
    gain = fr[FR_TGAIN] if fr[FR_MOVING] >= TRACKING_SAMPLES else 1.0
    target = 0.0
    if direction > 0.0:
        target = weight * (gain * fr[FR_CU])
    elif direction < 0.0:
        target = -(weight * (gain * fr[FR_CD]))
    c: float = fr[FR_COMP]
    slew = fr[FR_SLEW]
    c += min(max(target - c, -slew), slew)
    fr[FR_COMP] = c
    # breakaway: stuck off target, a ramp towards the target beyond the Coulomb level, dropped once it moves
    extra: float = 0.0
    if abs(dy_mm) < gate and abs(e_mm) > band:
        extra = fr[FR_EXTRA] + (fr[FR_RAMP] if e_mm > 0.0 else -fr[FR_RAMP])
        extra = min(max(extra, -cmax), cmax)
    fr[FR_EXTRA] = extra
    return c + extra
