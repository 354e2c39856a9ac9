"""Issue 21's trapezoidal move: a predictive landing over a horizon on the identified pneumatic model (opt-in,
Python only): `PredictiveLanding` (``move_landing_samples``).

The feed-forward from the pneumatics (`pneutune.control.move_feedforward`) follows the profile within 0.2 mm but
lands 0.1-0.2 mm off and still moving, and its one-sample dead-beat places y(t+2) only (docs/control.md, "The
estimator held, and a feed-forward from the pneumatics").  Here, each sample of the move's window and of its
landing, the next N commands are chosen (a small nonlinear model-predictive control, receding horizon; e.g.
Rawlings, Mayne & Diehl 2017, ch. 1-2) on the same models, fitted on line from the measured pressures:

- each chamber one sample ahead, p(t+1) = p + k+ e+ + k- e- + l ds - (p + pa)(c dy + c0 dy_prev) (`_ChamberFit`);
- the load, y(t+1) - 2 y(t) + y(t-1) = w0 pe'(t-1) + w1 pe'(t) + w2 pe'(t+1) + w3, pe' = p1 - p2 / 1.1 - Bp
  (`_AccelFit`; Newton, docs/rig.md).

Both in their ``rich`` forms (the feed-forward is built with ``rich_chambers`` when the landing is on): the
chambers' rates and compression times the chamber's growth (the chamber law's 1 / V) and the set-point's change of
the sample before (the pilot's lag); the load's + w4 du(t) + w5 du(t-1), du the command's change (where in the sample
the pressures change).  Compared with the twin per sample (`benchmarks/move_landing_errors.py`), these were what the
braking got wrong (docs/control.md, "Why the model brakes wrong").

The two are linear in the sample's motion dy given the command (the compression term), so one prediction step
solves them together exactly: dy = (y(t) - y(t-1) + w0 pe'(t-1) + w1 pe'(t) + w2 (pe0(t+1) - Bp) + w3) /
(1 - w2 dpe/dy), pe0 the chambers' prediction at dy = 0.  The N commands are followed by `TAIL_SAMPLES` more
samples at the last one held (a blocked horizon: what holds the load at rest must be a constant command), and
the cost is

    J = sum_k (y(t+k) - r(t+k))^2 + VELOCITY_WEIGHT (y(t+H) - y(t+H-1))^2 + MOVE_WEIGHT sum_k (u(k) - u(k-1))^2

over the H = N + TAIL_SAMPLES predictions (mm, kPa): the profile followed AND the load at rest on the target at
the horizon's end.  A few Gauss-Newton steps (Levenberg damped, the Jacobian by finite differences of the
piecewise-linear model: filling and exhausting differ) from the last solution shifted by one sample; the first
command is applied, the problem solved again on the next sample's measurements.

The position in the state is filtered: the last solution's one-sample prediction corrected by a share of the
reading's innovation (the LVDT's noise, differentiated, would be taken for motion and cancelled sample by sample:
the true position then rings at +-0.05 mm about the target).  The filter is a steady-state Kalman filter of the
position and the velocity with the model's acceleration as its input (an alpha-beta filter; Kalata 1984, "The
tracking index", IEEE Trans. Aerospace and Electronic Systems 20(2)): ``move_landing_position_gain`` a and
``move_landing_velocity_gain`` b in the move (0.5 both by default, the filter before them), `STATE_GAIN` both at
rest (from `REST_AFTER_SAMPLES` after the arrival, and while the reference is held before a move).  At rest the
measured pressures are filtered the same way (``move_landing_rest_pressure_gain``; 1: the measurement): the pressure
transducers' 0.1 kPa of noise is about 0.007 mm of predicted second difference per sample, which the landing would
answer with a command; in the move the chambers' model errs by 1-2 kPa and the measurement is taken whole.
``move_landing_overshoot_weight`` weighs a predicted position past the move's target more than one short of it (the
goals are asymmetric: 0.05 mm past, 0.2 mm during).

It starts when the window of the feed-forward's gate opens (a move the gate has not seen yet, further in the
horizon, is held at rest until then: planned from further out its pre-motion threw the load 0.14-0.37 mm before
the move), lands the move and holds the reference at rest after it.  It hands back to the self-tuner's law when
the reference moves outside such a window or a jump (a step) comes into the horizon, or the state is lost (a
gap): the law's memory is then that of a load at rest where it is under the mean of the last
`REST_AVERAGE_SAMPLES` commands that held it (`SelfTuningController._resume`, fine positioning's hand-back), the
estimator told of a gap.  A hand-back at rest, once in the band, was measured and dropped: the law's disturbance
response lets the free load drift 0.05-0.18 mm off after it (noise-free twin; docs/control.md, "A predictive
landing").  While it acts, fine positioning and the pulses do not enter.

**Learning across moves** (``move_landing_learn_gain`` g, 0: off; Arimoto-type iterative learning control,
Bristow, Tharayil & Alleyne 2006, IEEE Control Systems 26(3), the P-type update): the one-sample prediction
errors of a move, by sample relative to the reference's arrival at its target (`LEARN_FROM` .. `LEARN_TO`), are
added times g to a correction of the model's second difference at those samples, used on the next move of the
same size (a repeat: the same signed distance; the profile's limits are the user's and the same in a motion
record).  It corrects the model where the move makes it wrong, the braking's chambers.
"""

from __future__ import annotations

import math
from collections import deque
from typing import cast

import numpy as np

from pneutune.control.move_feedforward import PneumaticFeedForward

#: Samples of the horizon after the N free commands, the last command held (the landing's rest; our choice:
#: the chambers settle in 2-3 samples, docs/control.md's sag).
TAIL_SAMPLES = 6
#: Weight of the terminal velocity (mm per sample)^2 against the position errors (mm^2): at rest at the end.
VELOCITY_WEIGHT = 4.0
#: Weight of the command's changes (kPa^2): 1e-6 makes 10 kPa of change cost as 0.01 mm of error (small).
MOVE_WEIGHT = 1e-6
#: Gauss-Newton steps per sample (the warm start is the last solution shifted).
GN_STEPS = 4
#: Finite-difference step of the Jacobian (kPa).
FD_KPA = 0.5
#: Levenberg damping (relative to the Hessian's diagonal mean).
DAMPING = 1e-4
#: Share of the measured position's innovation taken into the landing's state each sample (1: the measurement).
STATE_GAIN = 0.5
#: The state filter's rest (`STATE_GAIN` on the position, ``move_landing_rest_pressure_gain`` on the pressures) from
#: this many samples after the reference's arrival on, and while the reference is held at rest before a move (our
#: choice: the braking's model error, up to 1-2 kPa in the chambers, is over 2-3 samples after the arrival).
REST_AFTER_SAMPLES = 4
#: The samples, relative to the reference's arrival at the target, the learnt correction covers.
LEARN_FROM, LEARN_TO = -8, 12
#: The hand-back's hold: the mean of the last this many commands the landing applied with the reference at rest
#: (the balance that kept the load there, its noise averaged; the model's resting command is 0.5-1.5 kPa off).
REST_AVERAGE_SAMPLES = 8


class PredictiveLanding:
    """The predictive landing (module docstring) on a `PneumaticFeedForward`'s fitted models.

    `active` while it holds the command; `command(r, ahead, balance_kpa, u_last, y, window)` each sample (after
    the feed-forward's `observe`): the command u' (kPa), or NaN when it does not act (no window, models not
    fitted, no preview, or it has just handed back: then `handed_back` is True for that sample).
    """

    def __init__(
        self,
        ff: PneumaticFeedForward,
        samples: int,
        limits_kpa: tuple[float, float],
        sample_time_s: float,
        jump_accel_mm_s2: float,
        learn_gain: float = 0.0,
        position_gain: float = STATE_GAIN,
        velocity_gain: float = STATE_GAIN,
        rest_pressure_gain: float = 1.0,
        overshoot_weight: float = 1.0,
    ) -> None:
        self.ff = ff
        #: learning across moves (``move_landing_learn_gain``; `_learn`): the share of a move's one-sample
        #: prediction errors added to the next same move's correction (0: off)
        self.learn_gain = float(learn_gain)
        #: a second difference of the reference beyond this (mm per sample^2) is a jump
        self.jump_mm = jump_accel_mm_s2 * sample_time_s**2 if jump_accel_mm_s2 > 0 else math.inf
        self.n = int(samples)
        self.tail = int(TAIL_SAMPLES)
        self.horizon = self.n + self.tail
        self.limits = (float(limits_kpa[0]), float(limits_kpa[1]))
        self.velocity_weight = VELOCITY_WEIGHT
        self.move_weight = MOVE_WEIGHT
        #: the state filter's gains on the position's innovation (``move_landing_position_gain``,
        #: ``move_landing_velocity_gain``): the share taken into the position and into the velocity (mm per sample)
        #: in the move, until `rest_after` samples after the arrival; at rest `STATE_GAIN` both
        self.state_gain = float(position_gain)
        self.velocity_gain = float(velocity_gain)
        self.rest_state_gain = STATE_GAIN
        self.rest_velocity_gain = STATE_GAIN
        self.rest_after = REST_AFTER_SAMPLES
        #: at rest, the state's pressures: the last solution's one-sample prediction corrected by this share of the
        #: measured pressures' innovation (``move_landing_rest_pressure_gain``; 1: the measurement, as in the move)
        self.rest_pressure_gain = float(rest_pressure_gain)
        #: the weight of a predicted position past the move's target against one short of it
        #: (``move_landing_overshoot_weight``; 1: symmetric)
        self.overshoot_weight = float(overshoot_weight)
        self.reset()

    def reset(self) -> None:
        """Not landing, no solution kept."""
        self.active = False
        self.handed_back = False
        self._u: np.ndarray | None = None
        #: samples it held the command since reset; moves landed (hand-backs)
        self.samples_held = 0
        self.landings = 0
        #: the last solution's predicted positions (mm), for the hand-back and diagnosis
        self.predicted: np.ndarray | None = None
        #: the last solution's held command (kPa): what holds the load at rest on the model; the hand-back's
        self.rest_command = math.nan
        self._yf: tuple[float, float] | None = None  # y(t-1), y(t) filtered while landing
        self._pf: tuple[float, float, float, float] | None = None  # p1(t), p2(t), pe(t-1), pe(t) filtered
        self._p_next = (math.nan, math.nan)  # the last prediction's p1(t+1), p2(t+1)
        self._rest_target = math.nan  # the reference the landing last held at rest
        self._rest_us: deque[float] = deque(maxlen=REST_AVERAGE_SAMPLES)  # commands applied at rest, landing
        #: the learnt corrections of the second difference per move (its size, mm), by phase (`LEARN_FROM` ..)
        self.learnt: dict[float, np.ndarray] = {}
        self._phase: int | None = None  # this sample's phase relative to the arrival, None: no move in sight
        self._key: float | None = None  # the move's size (mm): the repeat's key
        self._from = math.nan  # the reference's level before the move
        self._errs = np.full(LEARN_TO - LEARN_FROM, np.nan)  # this move's one-sample errors by phase

    # --- the model over the horizon ---------------------------------------------------------------
    def predict(self, us: np.ndarray, balance_kpa: float) -> np.ndarray:
        """Positions y(t+1) .. y(t+H) predicted for the commands `us` (N of them, the last held for the tail) from
        the feed-forward's measured state (module docstring's step, exact in dy)."""
        ff = self.ff
        f1, f2 = ff.fits
        w0, w1, w2, w3 = (float(v) for v in ff.weights(balance_kpa))
        p1, p2 = ff.p1, ff.p2
        (_, pe_m, pe_0), (_, y_m, y_0) = ff.pe_hist, ff.y_hist
        if self._yf is not None:  # the positions filtered (`command`): the LVDT's noise differentiated is no motion
            y_m, y_0 = self._yf
        if self._pf is not None:  # the pressures filtered (`command`)
            p1, p2, pe_m, pe_0 = self._pf
        s_prev = ff._s_prev
        l1, l2 = ff.setpoint_lag()  # the set-points' change the sample before (the pilot's lag, rich chambers)
        y_c = ff.y_center
        w4, w5 = ff.command_weights()  # the load's terms in the command's changes (rich, `_AccelFit`)
        u_m, u_mm = ff.last_commands()
        corr = self.learnt.get(self._key) if self._key is not None else None
        out = np.empty(self.horizon)
        for k in range(self.horizon):
            u = float(us[min(k, self.n - 1)])
            s1, s2 = ff.setpoints(u)
            q1, q2 = (s1, s2) if s_prev is None else s_prev
            dy0, yv = y_0 - y_m, y_0 - y_c
            a1 = f1.predict(p1, s1, q1, 0.0, dy0, yv, l1)
            a2 = f2.predict(p2, s2, q2, 0.0, -dy0, -yv, l2)
            # linear in dy: the slope of p(t+1) in dy is -(p + pa) c, the rod side's with dy's opposite sign
            g1 = f1.predict(p1, s1, q1, 1.0, dy0, yv, l1) - a1
            g2 = f2.predict(p2, s2, q2, -1.0, -dy0, -yv, l2) - a2
            pe_a, pe_g = a1 - a2 / 1.1, g1 - g2 / 1.1
            base = dy0 + w0 * (pe_m - balance_kpa) + w1 * (pe_0 - balance_kpa) + w2 * (pe_a - balance_kpa) + w3
            if w4 or w5:
                du, du0 = u - u_m, u_m - u_mm
                base += w4 * (du if math.isfinite(du) else 0.0) + w5 * (du0 if math.isfinite(du0) else 0.0)
            den = 1.0 - w2 * pe_g
            dy = base / den if abs(den) > 1e-6 else base
            if corr is not None and self._phase is not None:  # the correction learnt for the sample predicted
                j = self._phase + k + 1 - LEARN_FROM
                if 0 <= j < len(corr):
                    dy += float(corr[j])
            p1, p2 = a1 + g1 * dy, a2 + g2 * dy
            if k == 0:
                self._p_next = (p1, p2)
            pe_m, pe_0 = pe_0, p1 - p2 / 1.1
            y_m, y_0 = y_0, y_0 + dy
            l1, l2 = s1 - q1, s2 - q2  # this sample's change: the next one's pilot lag
            u_m, u_mm = u, u_m
            s_prev = (s1, s2)
            out[k] = y_0
        return out

    def _residuals(self, us: np.ndarray, ref: np.ndarray, u_last: float, balance_kpa: float) -> np.ndarray:
        ys = self.predict(us, balance_kpa)
        du = np.diff(np.concatenate(([u_last], us)))
        err = ys - ref
        if self.overshoot_weight != 1.0 and self._phase is not None and self._key:
            past = math.copysign(1.0, self._key) * (ys - ref[-1]) > 0.0
            err = np.where(past, math.sqrt(self.overshoot_weight) * err, err)
        return np.concatenate(
            (err, [math.sqrt(self.velocity_weight) * (ys[-1] - ys[-2])], math.sqrt(self.move_weight) * du)
        )

    def solve(self, ref: np.ndarray, u0: np.ndarray, u_last: float, balance_kpa: float) -> np.ndarray:
        """The N commands minimising the cost (module docstring) for the reference `ref` (H positions ahead), from
        `u0`, by damped Gauss-Newton within the limits."""
        lo, hi = self.limits
        us: np.ndarray = np.clip(u0.astype(float), lo, hi)
        res = self._residuals(us, ref, u_last, balance_kpa)
        cost = float(res @ res)
        for _ in range(GN_STEPS):
            J = np.empty((len(res), self.n))
            for j in range(self.n):
                up = us.copy()
                up[j] += FD_KPA
                J[:, j] = (self._residuals(up, ref, u_last, balance_kpa) - res) / FD_KPA
            H = J.T @ J
            H[np.diag_indices_from(H)] += DAMPING * max(float(np.mean(np.diag(H))), 1e-12)
            step = np.linalg.solve(H, -J.T @ res)
            trial = np.clip(us + step, lo, hi)
            r_trial = self._residuals(trial, ref, u_last, balance_kpa)
            c_trial = float(r_trial @ r_trial)
            if c_trial < cost:
                us, res, cost = trial, r_trial, c_trial
            else:  # a half step, then stop: the piecewise-linear model's kink
                trial = np.clip(us + 0.5 * step, lo, hi)
                r_trial = self._residuals(trial, ref, u_last, balance_kpa)
                c_trial = float(r_trial @ r_trial)
                if c_trial < cost:
                    us, res, cost = trial, r_trial, c_trial
                break
        return us

    # --- per sample -------------------------------------------------------------------------------
    def ready(self, ahead: list[float] | None) -> bool:
        """The models fitted and the state measured, with the reference far enough ahead."""
        ff = self.ff
        if ahead is None or len(ahead) < self.horizon or not math.isfinite(ff.p1) or math.isnan(ff.peq):
            return False
        if min(f.n for f in ff.fits) < ff.MIN_SAMPLES or ff.accel is None or ff.accel.n < ff.MIN_SAMPLES:
            return False
        return all(map(math.isfinite, (*ff.pe_hist[1:], *ff.y_hist[1:]))) and ff._s_prev is not None

    def command(
        self, r: float, ahead: list[float] | None, balance_kpa: float, u_last: float, y: float, window: bool
    ) -> float:
        """u' (kPa) for this sample while landing (class docstring), else NaN."""
        self.handed_back = False
        if not self.active and not window:
            return math.nan
        if not self.ready(ahead) or not math.isfinite(u_last):
            if self.active:  # the state lost mid-landing (a gap): the law takes over
                self._hand_back()
            return math.nan
        ref = np.asarray(cast(list[float], ahead)[: self.horizon], dtype=float)
        target = float(ref[-1])
        if not self.active:
            self.active = True
            self._u = np.full(self.n, u_last)
            self._yf = None
            self.predicted = None
        # the state: the last solution's one-sample prediction (the model's acceleration the input) corrected by a
        # share of the measurement's innovation, a steady-state Kalman (alpha-beta) filter: the position takes a, the
        # velocity b (y(t-1) moved by a - b; a = b the earlier filter). The LVDT's noise, differentiated, would
        # otherwise be taken for motion and cancelled sample by sample. At rest the pressures too (module docstring).
        if self._yf is not None and self.predicted is not None:
            y_pred = float(self.predicted[0])
            innov = y - y_pred
            rest = (self._phase is not None and self._phase + 1 >= self.rest_after) or (
                self._phase is None and self._rest_target == r
            )
            a, b = (self.rest_state_gain, self.rest_velocity_gain) if rest else (self.state_gain, self.velocity_gain)
            self._yf = (self._yf[1] + (a - b) * innov, y_pred + a * innov)
            self._record(innov)
            kp = self.rest_pressure_gain if rest else 1.0  # in the move the chambers' model errs by 1-2 kPa
            if kp < 1.0 and all(map(math.isfinite, self._p_next)):
                ff = self.ff
                pn1, pn2 = self._p_next
                f1, f2 = pn1 + kp * (ff.p1 - pn1), pn2 + kp * (ff.p2 - pn2)
                pe_prev = self._pf[3] if self._pf is not None else float(ff.pe_hist[1])
                self._pf = (f1, f2, pe_prev, f1 - f2 / 1.1)
            else:
                self._pf = None
        else:
            self._yf = (float(self.ff.y_hist[1]), float(self.ff.y_hist[2]))
            self._pf = None
        if bool(np.all(ref == target)) and r == target:  # the reference at rest over the horizon: holding it
            self._rest_us.append(u_last)
            self._rest_target = target
        elif not window:
            if r != self._rest_target or self._jumps(r, ref):
                # the reference moves outside a fast move's window, or a step is coming: the law's
                self._hand_back()
                return math.nan
            # a move in the horizon that the window's gate has not seen yet: held at rest until the window opens
            # (planned from further out, its pre-motion throws the load 0.14-0.37 mm before the move)
            ref = np.full(self.horizon, r)
        else:
            self._rest_us.clear()
        self._track_phase(r, ref, window)
        u0 = cast(np.ndarray, self._u)
        us = self.solve(ref, u0, u_last, balance_kpa)
        self.predicted = self.predict(us, balance_kpa)
        self._u = np.concatenate((us[1:], us[-1:]))  # the warm start of the next sample
        self.rest_command = float(us[-1])  # the command the model holds at rest at the horizon's end
        self.samples_held += 1
        return float(us[0])

    def _track_phase(self, r: float, ref: np.ndarray, window: bool) -> None:
        """This sample's phase relative to the reference's arrival at its target (negative before), and the move's
        key; a move's errors are learnt when its phases are over (`_learn`)."""
        seq = np.concatenate(([r], ref))
        target = float(seq[-1])
        moving = np.nonzero(seq != target)[0]
        if window and len(moving):  # the arrival in sight: its phase from the reference ahead
            if self._phase is None or self._phase >= 0:  # a new move
                self._learn()
                self._from = r
            self._phase = -int(moving[-1]) - 1
            self._key = round(target - self._from, 6)
        elif self._phase is not None:
            self._phase += 1
            if self._phase >= LEARN_TO:
                self._learn()

    def _record(self, err_mm: float) -> None:
        """The one-sample prediction error of the sample now (phase one past the last solution's)."""
        if self._phase is None:
            return
        j = self._phase + 1 - LEARN_FROM
        if 0 <= j < len(self._errs):
            self._errs[j] = err_mm

    def _learn(self) -> None:
        """The move's errors into its correction (Arimoto: c <- c + gain e), then no move in sight."""
        if self.learn_gain > 0 and self._key is not None and np.isfinite(self._errs).any():
            c = self.learnt.setdefault(self._key, np.zeros(len(self._errs)))
            c += self.learn_gain * np.nan_to_num(self._errs)
        self._errs[:] = np.nan
        self._phase = None

    def _jumps(self, r: float, ref: np.ndarray) -> bool:
        """A jump (a step: a second difference beyond ``preview_max_accel_mm_s2``) in the reference ahead."""
        seq = np.concatenate(([r], ref))
        return bool(np.any(np.abs(np.diff(seq, 2)) > self.jump_mm))

    def _hand_back(self) -> None:
        self._learn()
        if self._rest_us:  # the commands that held the load at rest, averaged: the law's hold from here
            self.rest_command = float(np.mean(self._rest_us))
        self._rest_us.clear()
        self.active = False
        self._yf = None
        self._pf = None
        self.predicted = None
        self.handed_back = True
        self._u = None
        self.landings += 1
