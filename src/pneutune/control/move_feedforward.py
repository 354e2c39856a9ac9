"""Issue 21's trapezoidal move, two opt-in aids of the self-tuner (Python only): `MoveHold`, `PneumaticFeedForward`.

**The estimator held through a fast previewed move** (`MoveHold`, ``move_hold_accel_mm_s2``): the fast move
excites dynamics eq. (11) lacks (docs/control.md, "The trapezoidal move: what was measured"), so the estimator
re-fits a1, b2 and the balance on it and the design in use moves mid-move.  While the previewed reference
accelerates by more than the gate (a second difference of the reference ahead, mm/s^2) but not so much that the
law treats it as a jump (``preview_max_accel_mm_s2``), and moves on two consecutive samples by at least the gate
x Ts per sample (a step's motion lasts one sample: steps keep the estimator), and for ``move_hold_s`` after, the
estimator makes no update (its dead zone is infinite for the sample: the update is skipped, so are the redesign
and the balance's re-estimate; `pneutune.control.rls`).  The sines issue 21 tracks reach at most 79 mm/s^2
(8 mm @ 0.5 Hz), the 2000 mm/s^2 trapezoid's sampled second difference about 1500.

**A feed-forward from the pneumatics** (`PneumaticFeedForward`, ``pneumatic_feedforward``): in the gate's window
(and `FF_TAIL_SAMPLES` after), instead of the inverse of eq. (11) (A / b2 on the reference ahead), the command
that makes the chambers give the force the planned profile needs.  Newton (docs/rig.md, mechanics):
M a = A1 (p1 - p2 / 1.1) - M g (the Airpel has ~no friction; the viscous part is left out: 0.03 N at 100 mm/s),
so the effective pressure pe = p1 - p2 / 1.1 sets the acceleration, with M = A1 Bp / g from the balance.  Two
models, fitted on line by recursive least squares from the measured pressures, the set-points and the LVDT (the
loop's `observe`):

- each chamber one sample ahead (docs/rig.md's regulator, a lag into an ISO 6358 restriction that fills from the
  supply for e > 0 and exhausts to atmosphere for e < 0, at different rates; the chamber law's swept-volume
  compression, dp = -n p dV / V):

      p(t+1) - p(t) = k+ max(e, 0) + k- min(e, 0) + l ds - (p + pa) (c dy + c0 dy_prev),   e = s(t) - p(t)

  with s the regulator set-point of eqs. (1)-(2) for the command (s1 = Peq + u'/2, s2 = 1.1 (Peq - u'/2)), ds its
  change from the last sample (the pilot's lag), dy and dy_prev the position change over the sample and the one
  before (the rod side's with the opposite sign);
- the load: y(t+1) - 2 y(t) + y(t-1) = w0 pe'(t-1) + w1 pe'(t) + w2 pe'(t+1) + w3, pe' = pe - Bp (Newton integrated
  twice over two samples; the prior pe linear between samples, (w0, w1, w2) = Ts^2 g / Bp x (1, 4, 1) / 6).

Peq is the valve map's: at rest the regulators hold their set-points, so Peq = (p1 + p2 / 1.1) / 2 from the
first measurement.  The feed-forward for sample t is the u' whose predicted pe(t+1) (the chambers' models from
the measured p1(t), p2(t): filling or exhausting as they are) is the pe wanted: the one that makes the load's
predicted second difference the reference's, or with ``pneumatic_position_gain`` g that share of a dead-beat
landing (the pe that puts the predicted y(t+2) on r(t+2) from the measured positions and pressures).  The law's
feedback (G / F on r - y, the disturbance response of issue 9) acts on what is left.  docs/control.md, "The
estimator held, and a feed-forward from the pneumatics", has what it gives.
"""

from __future__ import annotations

import math

import numpy as np

from pneutune.operating_point import ROD_GAIN

#: Standard gravity (m/s^2; CGPM 1901).
GRAVITY_M_S2 = 9.80665
#: Samples of reference ahead the aids need (the gate's two samples of motion beside its acceleration; the law still
#: uses the reference 2 + d ahead).
AHEAD_SAMPLES = 4
#: The feed-forward's gate (mm/s^2) when the estimator's hold is off (``move_hold_accel_mm_s2`` 0): the hold's
#: example value, between the sines' 79 mm/s^2 and the 2000 mm/s^2 profile's sampled ~1500.
FF_GATE_MM_S2 = 1000.0
#: Samples the feed-forward from the pneumatics stays on after its gate last saw the move (the chambers' return).
FF_TAIL_SAMPLES = 4
#: Atmospheric pressure (kPa; ISO 2533, the twin's gauge reference, docs/rig.md).
ATMOSPHERE_KPA = 101.325
#: The ``rich`` load model's terms in the command's changes learn only from samples where a change is at least this
#: (kPa of u'): at rest the changes are the landing's answers to the LVDT's noise, which is also in the measured
#: second difference, so there they bias the fit (closed-loop identification; the online weights stayed ~0 against
#: -0.001, -0.0024 mm/kPa fitted on the twin's true positions).  Our choice: 5 kPa, 3x the rest's +-1.5 kPa.
RICH_FIT_DU_KPA = 5.0


class MoveHold:
    """The estimator's hold through a fast previewed move (``move_hold_accel_mm_s2``; module docstring).

    `update(r, ahead)` each sample with the reference now and the reference ahead (mm; element i is i + 1 samples
    ahead) returns True while the estimator must not update.
    """

    def __init__(self, accel_mm_s2: float, jump_accel_mm_s2: float, hold_s: float, sample_time_s: float) -> None:
        ts2 = sample_time_s * sample_time_s
        self._lo = accel_mm_s2 * ts2  # mm per sample^2
        self._hi = jump_accel_mm_s2 * ts2 if jump_accel_mm_s2 > 0 else math.inf
        self._hold = int(math.ceil(hold_s / sample_time_s))
        self.reset()

    def reset(self) -> None:
        """No hold pending."""
        self._left = 0
        #: samples held since reset (each a skipped estimator update)
        self.held = 0

    def update(self, r: float, ahead: list[float] | None) -> bool:
        """True while the estimator must hold: the previewed reference accelerates in (gate, jump] and moves, on two
        consecutive samples, by at least what the gate's acceleration gives in one sample (gate x Ts per sample: a
        move, not a step, whose motion lasts one sample) -- once a move is seen, its acceleration alone keeps the
        hold on (the braking) -- or did so within the hold time.  Without a preview (None) nothing is gated, and a
        pending hold runs out."""
        if ahead is not None:
            seq = [r, *ahead]
            accel = any(self._lo < abs(seq[i + 2] - 2.0 * seq[i + 1] + seq[i]) <= self._hi for i in range(len(seq) - 2))
            if accel and (self._left > 0 or self._moves(seq)):
                self._left = self._hold + 1
        if self._left > 0:
            self._left -= 1
            self.held += 1
            return True
        return False

    def _moves(self, seq: list[float]) -> bool:
        """Two consecutive samples of `seq` moving the same way, each by at least the gate x Ts (`update`)."""
        v = [seq[i + 1] - seq[i] for i in range(len(seq) - 1)]
        return any(v[i] * v[i + 1] > 0 and min(abs(v[i]), abs(v[i + 1])) >= self._lo for i in range(len(v) - 1))


class _Fit:
    """Recursive least squares with exponential forgetting `lam` and the covariance bounded in trace (the
    estimator's form, `pneutune.control.rls`, in numpy: these fits are Python only)."""

    def __init__(self, theta0: tuple[float, ...], p0: tuple[float, ...], lam: float) -> None:
        self.theta0 = np.array(theta0, dtype=float)
        self.p0 = np.diag(np.array(p0, dtype=float))
        self.max_trace = float(np.trace(self.p0))
        self.lam = lam
        self.reset()

    def reset(self) -> None:
        """Back to the prior."""
        self.theta = self.theta0.copy()
        self.P = self.p0.copy()
        self.n = 0

    def update(self, phi: np.ndarray, target: float) -> None:
        """One update on regressor `phi` and `target`."""
        P = self.P
        v = P @ phi
        gain = v / (self.lam + float(phi @ v))
        self.theta = self.theta + gain * (target - float(phi @ self.theta))
        P = (P - np.outer(gain, v)) / self.lam
        P = 0.5 * (P + P.T)
        tr = float(np.trace(P))
        if tr > self.max_trace:
            P *= self.max_trace / tr
        self.P = P
        self.n += 1


class _ChamberFit(_Fit):
    """One chamber's model (module docstring): theta = [k+, k-, l, c, c0], and with ``rich`` (the predictive
    landing's, `pneutune.control.move_landing`) also [k+', k-', c', c0', l']: the first four the change of k+, k-,
    c, c0 per mm of the chamber's own volume (the chamber law's 1 / V: dp/dt = n / V (R T qm - p dV/dt), Richer &
    Hurmuzlu 2000; linear about the position at the first reading), l' the pilot's lag of the set-point's change
    the sample before (its first-order lag, ~20 ms against the 36.5 ms sample, carries into the next sample)."""

    def __init__(self, lam: float, rich: bool = False) -> None:
        # priors: about half a pressure error closes per sample, no lag; compression ~ n / V, 1.2 / 20 cm^3 per mm of
        # a 254 mm^2 piston ~ 0.015 per mm, half of it over this sample's motion and half over the last one's
        theta0: tuple[float, ...] = (0.5, 0.5, 0.0, 0.0075, 0.0075)
        p0: tuple[float, ...] = (0.1, 0.1, 0.1, 1e-5, 1e-5)
        if rich:  # the volume's terms: 1 / V changes ~2.5 % per mm of a 10 cm^3 chamber (254 mm^2 piston)
            theta0 += (0.0, 0.0, 0.0, 0.0, 0.0)
            p0 += (4e-4, 4e-4, 1e-7, 1e-7, 0.01)
        self.rich = rich
        super().__init__(theta0, p0, lam)

    def regressor(
        self,
        e_kpa: float,
        ds_kpa: float,
        p_abs_kpa: float,
        dy_mm: float,
        dy_prev_mm: float,
        y_off_mm: float = 0.0,
        ds_prev_kpa: float = 0.0,
    ) -> np.ndarray:
        """[e+, e-, ds, -(p + pa) dy, -(p + pa) dy_prev]: e = s(t) - p(t), ds = s(t) - s(t-1), dy over the sample
        and dy_prev over the one before (the velocity at both ends of the sample compresses the chamber); with
        ``rich`` also the first four times y_off (the chamber's growth since the first reading, mm, at the
        sample's start) and ds_prev = s(t-1) - s(t-2)."""
        ep, em = max(e_kpa, 0.0), min(e_kpa, 0.0)
        c, c0 = -p_abs_kpa * dy_mm, -p_abs_kpa * dy_prev_mm
        if not self.rich:
            return np.array([ep, em, ds_kpa, c, c0])
        v = y_off_mm
        return np.array([ep, em, ds_kpa, c, c0, ep * v, em * v, c * v, c0 * v, ds_prev_kpa])

    def predict(
        self,
        p_kpa: float,
        s_kpa: float,
        s_prev_kpa: float,
        dy_mm: float,
        dy_prev_mm: float,
        y_off_mm: float = 0.0,
        ds_prev_kpa: float = 0.0,
    ) -> float:
        """p(t+1) for set-point s over the sample (s_prev the one before) and position changes dy, dy_prev (with
        ``rich``: the chamber's growth y_off and the set-point's change the sample before, `regressor`)."""
        phi = self.regressor(
            s_kpa - p_kpa, s_kpa - s_prev_kpa, p_kpa + ATMOSPHERE_KPA, dy_mm, dy_prev_mm, y_off_mm, ds_prev_kpa
        )
        return p_kpa + float(phi @ self.theta)


class _AccelFit(_Fit):
    """The load's second difference from the sampled effective pressure (module docstring):
    y(t+1) - 2 y(t) + y(t-1) = w0 pe(t-1)' + w1 pe(t)' + w2 pe(t+1)' + w3, pe' = pe - Bp; the prior is pe linear
    between samples, (w0, w1, w2) = c (1, 4, 1) / 6 with c = Ts^2 g / Bp (mm per kPa: M = A1 Bp / g).

    With ``rich`` (the predictive landing's) also + w4 du(t) + w5 du(t-1), du the command's change at the sample's
    start (kPa of u'): pe is not linear between samples when the set-points jump, the pilot's lag (~20 ms) and the
    regulator's fill delaying the change within the sample; the sampled pressures do not show where in the sample
    it came (on the default's landings the second difference's residual, true pressures, 0.0083 -> 0.0040 mm RMS,
    max 0.044 -> 0.020 mm; docs/control.md, "Why the model brakes wrong")."""

    def __init__(self, c_mm_kpa: float, lam: float, rich: bool = False) -> None:
        w: tuple[float, ...] = (c_mm_kpa / 6.0, 4.0 * c_mm_kpa / 6.0, c_mm_kpa / 6.0, 0.0)
        sd = 0.5 * c_mm_kpa  # the weights within about their own size; the offset (mm) within 0.1
        p0: tuple[float, ...] = (sd * sd, sd * sd, sd * sd, 0.01)
        if rich:  # the command's changes: within about a tenth of c per kPa (fitted ~0.1 c on the Airpel)
            w += (0.0, 0.0)
            p0 += (1.0 * sd * sd, 1.0 * sd * sd)
        self.rich = rich
        super().__init__(w, p0, lam)


class PneumaticFeedForward:
    """The feed-forward from the pneumatics (``pneumatic_feedforward``; module docstring).

    Each sample: `observe(p1, p2, y)` with the measurement (fits the chambers' and the load's models on the sample
    just ended), `command(r, ahead, balance_kpa)` the feed-forward u' (kPa) for this sample, or NaN while the
    models are not fitted or the pressures are unknown, and `applied(u)` with the command applied.
    """

    #: samples of data before the feed-forward is used (the fits from their priors)
    MIN_SAMPLES = 40

    def __init__(
        self,
        sample_time_s: float,
        position_gain: float,
        fit_accel: bool = True,
        lam: float = 0.995,
        rich_chambers: bool = False,
    ) -> None:
        self.ts = sample_time_s
        self.position_gain = position_gain
        self.fit_accel = fit_accel
        self.lam = lam
        #: the chambers' models with the volume's terms and the pilot's lag (`_ChamberFit` ``rich``; the landing's)
        self.rich_chambers = rich_chambers
        self.fits = (_ChamberFit(lam, rich_chambers), _ChamberFit(lam, rich_chambers))
        self.reset()

    def reset(self) -> None:
        """Models back to their priors, no measurement seen."""
        for f in self.fits:
            f.reset()
        #: the load's model (`_AccelFit`), made on the first measurement (its prior needs the balance held)
        self.accel: _AccelFit | None = None
        self.peq = math.nan
        self.balance_kpa = math.nan  # the controller's balance at the last command
        self._s: tuple[float, float] | None = None  # set-points applied since the last sample
        self._s_prev: tuple[float, float] | None = None  # and those of the sample before
        self._s_prev2: tuple[float, float] | None = None  # and the one before that (the pilot's lag, ``rich``)
        #: the position (mm) the chambers' volume terms are taken about: the first reading's
        self.y_center = math.nan
        self.p1 = self.p2 = math.nan
        self.pe_hist = (math.nan, math.nan, math.nan)  # pe(t-2), pe(t-1), pe(t) measured
        self.y_hist = (math.nan, math.nan, math.nan)  # y(t-2), y(t-1), y(t) measured

    def setpoints(self, u_kpa: float) -> tuple[float, float]:
        """Eqs. (1)-(2): the regulators' set-points (kPa gauge) for u', the rod side with the rod gain."""
        return self.peq + 0.5 * u_kpa, ROD_GAIN * (self.peq - 0.5 * u_kpa)

    def observe(self, p1_kpa: float, p2_kpa: float, y_mm: float) -> None:
        """This sample's pressures and position: the fits on the sample just ended."""
        if not (math.isfinite(p1_kpa) and math.isfinite(p2_kpa) and math.isfinite(y_mm)):
            self.reset_history()
            return
        pe = p1_kpa - p2_kpa / ROD_GAIN
        if math.isnan(self.peq):  # at rest at the start: the regulators at their set-points, pe the balance
            self.peq = 0.5 * (p1_kpa + p2_kpa / ROD_GAIN)
            self.y_center = y_mm
            if pe > 1.0:
                self.accel = _AccelFit(self.ts * self.ts * GRAVITY_M_S2 * 1e3 / pe, self.lam, self.rich_chambers)
        if self._s is not None and self._s_prev is not None and math.isfinite(self.y_hist[1] + self.y_hist[2]):
            dy, dy0 = y_mm - self.y_hist[2], self.y_hist[2] - self.y_hist[1]
            yv = self.y_hist[2] - self.y_center
            s2 = self._s_prev2 if self._s_prev2 is not None else self._s_prev
            for fit, p0, p, s, s0, sm, sign in zip(
                self.fits, (self.p1, self.p2), (p1_kpa, p2_kpa), self._s, self._s_prev, s2, (1.0, -1.0), strict=True
            ):  # the rod side's volume shrinks as y rises: its compression and volume terms have the opposite sign
                phi = fit.regressor(s - p0, s - s0, p0 + ATMOSPHERE_KPA, sign * dy, sign * dy0, sign * yv, s0 - sm)
                fit.update(phi, p - p0)
        (_, pe1, pe2), (_, y1, y2) = self.pe_hist, self.y_hist
        bal = self.balance_kpa
        if self.accel is not None and all(map(math.isfinite, (pe1, pe2, y1, y2, bal))):
            phi = np.array([pe1 - bal, pe2 - bal, pe - bal, 1.0])
            if self.accel.rich:  # the command's changes at the two samples' starts (`_AccelFit`)
                du = self._command_changes(self._s, self._s_prev, self._s_prev2)
                if max(abs(du[0]), abs(du[1])) < RICH_FIT_DU_KPA:  # at rest they follow the LVDT's noise (below)
                    du = (0.0, 0.0)
                phi = np.concatenate((phi, du))
            self.accel.update(phi, y_mm - 2.0 * y2 + y1)
        self.p1, self.p2 = p1_kpa, p2_kpa
        self._s_prev2, self._s_prev, self._s = self._s_prev, self._s, None
        self.pe_hist = (pe1, pe2, pe)
        self.y_hist = (y1, y2, y_mm)

    def reset_history(self) -> None:
        """A sample without a reading: the fits restart their data (the models are kept)."""
        self._s = self._s_prev = self._s_prev2 = None
        self.p1 = self.p2 = math.nan
        self.pe_hist = (math.nan, math.nan, math.nan)
        self.y_hist = (math.nan, math.nan, math.nan)

    def setpoint_lag(self) -> tuple[float, float]:
        """The set-points' change over the sample before this one (kPa, per chamber; 0 when unknown): the pilot's
        lag term of the ``rich`` chambers' models."""
        if self._s_prev is None or self._s_prev2 is None:
            return 0.0, 0.0
        return self._s_prev[0] - self._s_prev2[0], self._s_prev[1] - self._s_prev2[1]

    def applied(self, u_kpa: float, balance_kpa: float) -> None:
        """The command applied this sample (its set-points act until the next `observe`) and the balance then."""
        self.balance_kpa = balance_kpa
        if math.isfinite(self.peq) and math.isfinite(u_kpa):
            self._s = self.setpoints(u_kpa)

    def effective_pressure(self, u_kpa: float, dy_mm: float) -> float:
        """pe(t+1) = p1 - p2 / 1.1 predicted for command u' over this sample and position change dy (the last
        sample's from the measured positions)."""
        s1, s2 = self.setpoints(u_kpa)
        q1, q2 = (s1, s2) if self._s_prev is None else self._s_prev
        dy0 = self.y_hist[2] - self.y_hist[1]
        yv = self.y_hist[2] - self.y_center
        l1, l2 = self.setpoint_lag()
        p1 = self.fits[0].predict(self.p1, s1, q1, dy_mm, dy0, yv, l1)
        p2 = self.fits[1].predict(self.p2, s2, q2, -dy_mm, -dy0, -yv, l2)
        return p1 - p2 / ROD_GAIN

    @staticmethod
    def _command_changes(*s: tuple[float, float] | None) -> tuple[float, float]:
        """(du(t), du(t-1)) from the set-points of three samples, newest first (u' = s1 - s2 / 1.1, eqs. 1-2); 0 where
        one is unknown."""
        u = [math.nan if x is None else x[0] - x[1] / ROD_GAIN for x in s]
        d = (u[0] - u[1], u[1] - u[2])
        return (d[0] if math.isfinite(d[0]) else 0.0, d[1] if math.isfinite(d[1]) else 0.0)

    def last_commands(self) -> tuple[float, float]:
        """(u'(t-1), u'(t-2)): the commands of the last two samples (from their set-points; NaN unknown)."""
        u = [math.nan if x is None else x[0] - x[1] / ROD_GAIN for x in (self._s_prev, self._s_prev2)]
        return u[0], u[1]

    def command_weights(self) -> tuple[float, float]:
        """(w4, w5) of the ``rich`` load's model (the command's changes, `_AccelFit`); (0, 0) without."""
        a = self.accel
        if self.fit_accel and a is not None and a.rich:
            return float(a.theta[4]), float(a.theta[5])
        return 0.0, 0.0

    def weights(self, balance_kpa: float) -> np.ndarray:
        """(w0, w1, w2, w3) of the load's model: fitted (``fit_accel``), else pe linear between samples."""
        if self.fit_accel and self.accel is not None:
            return self.accel.theta[:4]
        c = self.ts * self.ts * GRAVITY_M_S2 * 1e3 / balance_kpa  # mm of second difference per kPa: M = A1 Bp / g
        return np.array([c / 6.0, 4.0 * c / 6.0, c / 6.0, 0.0])

    def needed_pe(self, seq: list[float], balance_kpa: float) -> float:
        """The effective pressure pe(t+1) the profile needs (`seq`: the reference now and ahead).

        The load's model (Newton, docs/rig.md, integrated twice over two samples; pe' = pe - Bp) gives the second
        difference about t+1 as w0 pe'(t) + w1 pe'(t+1) + w2 pe'(t+2) + w3; it is the reference's, D(t+1), with
        pe(t) measured and pe'(t+2) the steady need n(t+2) = (D(t+2) - w3) / (w0 + w1 + w2).  With
        ``position_gain`` g > 0, that share of the dead-beat landing on the measured state instead: pe(t+1) that
        puts the predicted y(t+2) on r(t+2) (y(t+1) predicted from the measured y and pe).
        """
        w0, w1, w2, w3 = (float(v) for v in self.weights(balance_kpa))

        def d2(k: int) -> float:
            j = min(max(k, 1), len(seq) - 2)
            return seq[j + 1] - 2.0 * seq[j] + seq[j - 1]

        n2 = (d2(2) - w3) / (w0 + w1 + w2)
        (_, pe0, pe1), (_, y0, y1) = self.pe_hist, self.y_hist
        pe1 -= balance_kpa
        pe_ff = (d2(1) - w3 - w0 * pe1 - w2 * n2) / w1
        if self.position_gain == 0.0 or not all(map(math.isfinite, (pe0, y0, y1))):
            return balance_kpa + pe_ff
        pe0 -= balance_kpa
        # y(t+1) = 2 y(t) - y(t-1) + w0 pe'(t-1) + w1 pe'(t) + w2 pe'(t+1) + w3
        # y(t+2) = 2 y(t+1) - y(t) + w0 pe'(t) + w1 pe'(t+1) + w2 n(t+2) + w3: pe'(t+1) enters with 2 w2 + w1
        y_next0 = 2.0 * y1 - y0 + w0 * pe0 + w1 * pe1 + w3
        rest = 2.0 * y_next0 - y1 + w0 * pe1 + w2 * n2 + w3
        pe_db = (seq[2] - rest) / (2.0 * w2 + w1)
        return balance_kpa + (1.0 - self.position_gain) * pe_ff + self.position_gain * pe_db

    def command(self, r: float, ahead: list[float] | None, balance_kpa: float) -> float:
        """The feed-forward u' (kPa) for this sample: the u' whose predicted pe(t+1) is the profile's; NaN without
        a preview, pressures or fitted models."""
        if ahead is None or len(ahead) < 2 or not math.isfinite(self.p1) or math.isnan(self.peq):
            return math.nan
        if min(f.n for f in self.fits) < self.MIN_SAMPLES:
            return math.nan
        if self.fit_accel and (self.accel is None or self.accel.n < self.MIN_SAMPLES):
            return math.nan
        if not math.isfinite(self.y_hist[1] + self.y_hist[2] + self.pe_hist[1]):
            return math.nan
        seq = [r, *ahead]
        target = self.needed_pe(seq, balance_kpa)
        # the load's motion over this sample, by its model with pe(t+1) on target (its share in it is small)
        w0, w1, w2, w3 = (float(v) for v in self.weights(balance_kpa))
        (_, pe0, pe1), (_, y0, y1) = self.pe_hist, self.y_hist
        dy = y1 - y0 + w0 * (pe0 - balance_kpa) + w1 * (pe1 - balance_kpa) + w2 * (target - balance_kpa) + w3
        # pe(t+1) rises with u' (both chambers' set-points move the right way): bisection on the command
        lo, hi = -2000.0, 2000.0
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if self.effective_pressure(mid, dy) < target:
                lo = mid
            else:
                hi = mid
        return 0.5 * (lo + hi)
