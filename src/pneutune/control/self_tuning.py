"""The self-tuning controller (the paper's Section III-C, Fig. 8, made robust): `SelfTuningController`.

Its per-sample path is the numba kernel `pneutune.control._kernels.str_step` (the spec the C core follows,
docs/control.md); its settings are checked by `pneutune.control.self_tuning_config.SelfTuningConfig`.
The law's anti-windup form is the one of `pneutune.control.fixed` (its module docstring).
"""

from __future__ import annotations

import math
from collections import namedtuple
from types import SimpleNamespace
from typing import Any, cast

import numpy as np

from pneutune._typing import FloatArray
from pneutune.control import _kernels as K
from pneutune.control import friction_comp as FR
from pneutune.control.fine_positioning import FineLaw, FinePositioningConfig
from pneutune.control.fixed import PAPER_POLES, _check_step
from pneutune.control.friction_observer import FrictionObserver
from pneutune.control.move_feedforward import (
    AHEAD_SAMPLES,
    FF_GATE_MM_S2,
    FF_TAIL_SAMPLES,
    MoveHold,
    PneumaticFeedForward,
)
from pneutune.control.move_landing import PredictiveLanding
from pneutune.control.pulse_tracking import PulseTracker
from pneutune.control.rls import RecursiveLeastSquares
from pneutune.control.self_tuning_config import (
    PAPER_SETTINGS,
    SelfTuningConfig,
    friction_array,
    seal_settings,
)
from pneutune.operating_point import ROD_GAIN

#: What the self-tuning controller knows of the plant: a1, b2 (mm per kPa per sample^2), balance (kPa).
Estimate = namedtuple("Estimate", ["a1", "b2", "balance_kpa"])
Estimate.__doc__ = "The self-tuning controller's plant estimate (a1, b2, balance_kpa), eqs. (7), (12)."
#: The friction compensation's state (issue 22): the Coulomb levels driving up and down and the last output (kPa).
FrictionState = namedtuple("FrictionState", ["up_kpa", "down_kpa", "applied_kpa"])
FrictionState.__doc__ = (
    "The friction compensation's Coulomb levels (up_kpa, down_kpa) and the last compensation applied (kPa of u')."
)


#: Chambers below this gauge pressure (kPa) on both sides are vented: their reading says nothing of the
#: balance (a regulator's set-point resolution is ~2 kPa, VY1100 datasheet; a loaded rod needs far more).
VENTED_KPA = 10.0


def held_balance_kpa(measurement: Any) -> float:
    """The u' (kPa) the chambers hold now: p1 - p2 / 1.1 (eqs. 1-3 inverted; NaN when vented or not finite).

    At rest, with the regulators settled, that is the command that holds the load: the balance.
    """
    p1 = float(getattr(measurement, "p1_kpa", math.nan))
    p2 = float(getattr(measurement, "p2_kpa", math.nan))
    if not (math.isfinite(p1) and math.isfinite(p2)) or max(p1, p2) < VENTED_KPA:
        return math.nan
    return p1 - p2 / ROD_GAIN


class SelfTuningController:
    """Self-tuning pole placement with balance estimation (the paper's Section III-C, Fig. 8), made robust.

    Each sample (docs/control.md states it step by step for the C core):

    1. RLS on eq. (11): psi = [y'(t-1), u'(t-2-d), 1] (eq. 13; d the told extra delay),
       theta = [-a1, b2, d] (eq. 14), y' = y(t) - y(t-1) (eq. 9), with the command u' actually applied;
    2. projection (covariance-weighted): |a1|, b2 and the balance Bp = -d / b2 (eq. 12) kept within bounds;
    3. redesign: F A + G B = Am (eq. 15) for A = (1 - z^-1)(1 + a1 z^-1), B = b2 z^-(2+d) (eq. 7),
       with F = F' (1 - z^-1) when ``integral`` (the Diophantine is then solved for A (1 - z^-1));
       the design is applied only when it passes every guard (b2 > 0, conditioning, F' inside
       ``controller_radius``, and with ``robust_band`` a stable loop for b2 off by that factor) —
       otherwise the last accepted design stays (``rejected_designs`` counts it);
    4. the two-degree-of-freedom law F u = T r - G y with T = Ao G(1) / Ao(1), in the anti-windup
       form of `pneutune.control.fixed`'s docstring, plus the balance estimate, clipped to the limits
       (``setpoint_filter=False``: the paper's error feedback F u = G (r - y)).

    **The default** is the robust design of issue 9, measured over an envelope of plants
    (docs/control.md, "The default self-tuner"): closed-loop poles from a continuous-time
    bandwidth and damping (so it scales with the sample time), two observer poles given as
    time constants, integral action (seal friction and balance errors are integrated out rather
    than left to the estimator), the setpoint filter T (the reference response is
    z^-(2+d) Ac(1) / Ac: the observer and integrator poles act on disturbances only),
    exponential forgetting (directional forgetting keeps the initial a1 guess forever in closed
    loop, where y'(t-1) and u'(t-2) are nearly collinear), and the stuck gate (no estimator
    update while a seal holds the load); since issue 21 also the bumpless, cautious start from the
    first measurement (`start`) and the reference preview (`preview`; docs/control.md, "Start and
    preview"); since issue 22 fine positioning at rest on sealed cylinders (`fine_positioning`; docs/control.md,
    "Fine positioning at rest").  `SelfTuningController.paper` is the paper's algorithm as published.

    The arguments are checked by `SelfTuningConfig` (shared with the C core's binding);
    ``config`` holds the result, read-only, every default resolved.

    Parameters
    ----------
    poles:
        Closed-loop poles (z-plane, conjugate pairs); default None: from ``bandwidth_rad_s`` and
        ``damping`` at ``sample_time_s``.
    sample_time_s:
        The loop's sample interval (s); default `DEFAULT_SAMPLE_TIME_S` (the twin's 36.5 ms).
    bandwidth_rad_s, damping:
        Natural frequency wn (rad/s) and damping zeta of the closed-loop pole pair; default
        25 rad/s x sqrt(2 / (2 + delay_samples)) and 0.9 + 0.3 delay_samples (chosen over the envelope
        of plants, docs/control.md).
    observer_poles:
        Further poles Ao (z-plane); default None: exp(-Ts / tau) for each of
        ``observer_time_constants_s`` (default 0.07 s and 0.22 s).
    delay_samples:
        Extra transport delay the loop is known to have (samples, 0..2): B = b2 z^-(2+d).
    integral:
        Integral action, a fixed factor (1 - z^-1) in F (default True).
    setpoint_filter:
        Two-degree-of-freedom law with T = Ao G(1) / Ao(1) (default True); False: error feedback.
    robust_band:
        (lo, hi): accept a design only if the loop stays stable for b2 x lo and b2 x hi (default None: off).
    stuck_speed_mm_s:
        Stuck gate (mm/s; default 3, 0 = off): no estimator update while the load moved slower than this
        over both samples of the regression although the model predicted faster motion — a seal
        holding the load (stick-slip) fits no linear model, and fitting it drove b2 3x low on the lip seal.
    limits_kpa:
        (lo, hi) command limits on u' (kPa); default the paper's mapping, about +-404.
    a1_0, b2_0, balance0_kpa:
        Initial estimates; defaults a1 = -0.5, b2 = 0.03 (Ts / 36.5 ms)^2 mm/kPa/sample^2 (half the
        paper's, scaled with the sample time), balance at mid-span of the limits.
    covariance0:
        Initial covariance of theta = [-a1, b2, d] (scalar, length-3 diagonal or 3x3); default
        diag(0.5^2, (0.05 s)^2, (10 s)^2) with s = (Ts / 36.5 ms)^2.
    forgetting, directional, max_trace, dead_zone_mm:
        The estimator's settings (`RecursiveLeastSquares`): default lambda = 0.98, exponential
        forgetting, trace bound 3, no dead zone (mm per sample).
    a1_bounds, b2_bounds, balance_bounds_kpa:
        Projection bounds; defaults (-0.99, 0.99), (1e-4, 1.0) and the command limits.
    project:
        Apply the projection (default True).
    max_condition:
        Largest conditioning measure of the Sylvester matrix accepted (default 1e10).
    controller_radius:
        Every root of F' must lie strictly inside this radius (default 0.99).
    nyquist_zero:
        Fixed factor (1 + z^-1) in G (no controller gain at the Nyquist frequency).
    anti_windup:
        Anti-windup form of the law (default True).
    bumpless_start:
        Start from the first measurement (`start`, issue 21): the balance in use is what the valves hold
        now, p1 - p2 / 1.1 (eqs. 1-3 at rest: the u' that holds a free load), not mid-span; vented chambers
        (both pressures below `VENTED_KPA`) or a non-finite reading keep ``balance0_kpa`` (default True;
        docs/control.md, "Start and preview", says what it costs the lip seal).
    cautious_rate_mm_s, cautious_travel_mm:
        Cautious start (issue 21): until its estimates have seen motion, the controller's authority is
        limited — the reference it acts on moves at most ``cautious_rate_mm_s`` (mm/s; default 10; 0: off;
        a quarter of it once the stuck gate has skipped an update: a seal that sticks breaks away behind a
        slow reference and slips less far past it), and the limit ends once that reference has travelled
        ``cautious_travel_mm`` (default 5 mm) and met the reference given (a moving reference that passes it
        between two samples, within two of its steps, has met it: `_kernels.CROSSING_REACH`), or has travelled
        three times as far (small moves before large ones, on data it has identified on the way); the latter only
        once the jump it hands the law asks for a first command step within the room the braking after it needs,
        on the other side of the balance (the ±15 mm lockstep trip of issues 21/22; the full slew until then).
    cautious_seal_rate_mm_s:
        The cautious start's rate once a seal is known (mm/s, >= 0; default 0: off, the quarter slew kept; 40
        measured, opt-in until its costs on issue 22's squares are traced):
        once the stuck gate has skipped `seal_caution.SEAL_EVIDENCE_SAMPLES` updates in a row (a seal held the
        load while the model expected motion; never on an air bearing), the law's reference moves at this rate
        instead of a quarter of ``cautious_rate_mm_s``, until three times ``cautious_travel_mm`` as before.  The
        quarter slew (2.5 mm/s) made a sealed cylinder's first 10 mm step from no knowledge take 4 s: the seal
        stuck and slipped behind the slow reference, and fine positioning pulsed the rest (docs/control.md, "A
        sealed cylinder's first step: the caution's rate once a seal is known").
    cautious_seal_hold:
        No estimator update while the cautious start goes on once a seal is known (default False: opt-in, since
        on envelope lip seals' +-15 mm squares 7 of 102 loads touched the top stop at 7-8 s with it, 1 without;
        docs/control.md, "The estimator held while a seal's caution slews").  Behind the slow slew the seal sticks
        and slips, and those samples taught b2 low
        (0.019-0.024 on the nominal lip seal against 0.026-0.039 later), so the law's gain was high when the
        caution ended and the first free steps of a square overshot (envelope lip seals: 50 % median, 77 % p90
        within 12 s).  Held, the estimates stand where the seal was found until the caution ends; an air bearing
        never shows the evidence and is stepped as before (docs/control.md, "The estimator held while a seal's
        caution slews").
    preview:
        Reference preview (issue 21, default True): T = Am / b2 of the design in use acting on the
        reference 2 + d samples ahead (`preview_samples`; the loop passes it to `preview`), so y
        follows r without the closed loop's lag when the model is right (B = b2 z^-(2+d) has no zeros:
        the inverse is exact, Tomizuka 1987's ZPETC with nothing to cancel); the disturbance response (F, G)
        is unchanged.  A sample without a `preview` call gets the law without it (the setpoint filter).
    preview_authority, preview_max_accel_mm_s2:
        With the preview, a change of the reference ahead beyond its smooth part's own motion by more than
        ``preview_authority`` (default 0.5; 0: no such bound) x b2 x the command room min(hi - Bp, Bp - lo)
        (mm per sample^2: what the valves can give by the model) or more than ``preview_max_accel_mm_s2``
        (default 3000 mm/s^2; 0: no such bound: what the model is trusted with) is a jump: jumps are summed
        into J and get the setpoint filter's robust response (the default's without preview), the rest
        (q = target - J) the model's inverse.  A step is a jump; a sine or a 2000 mm/s^2 profile is not.
    jump_spread_samples, jump_spread_max_mm:
        With the preview and a seal known (the stuck gate's evidence, `seal_caution.seal_evidence`): a jump of
        at most ``jump_spread_max_mm`` (default 12 mm) from a standing smooth reference (a square's step) takes its
        robust response spread over ``jump_spread_samples`` more samples (the mean of that many + 1 shifted
        copies, the first (n + 1) // 2 samples early: the preview knows the jump that far ahead), so the command's
        step at the jump, and its second difference (u' ringing), is split (issue 22's squares' ringing; docs/
        control.md, "The law's jumps spread").  Default 0: off (a trade: see there).
    friction_compensation:
        Seal-friction compensation (issue 22, `pneutune.control.friction_comp`; docs/control.md, "Friction"):
        a per-direction Coulomb feed-forward added to u' in the direction the law drives (the target's
        motion), adapted on line from no knowledge.  Default None: on exactly when
        ``friction_coulomb_n`` is given (a session's fit), off otherwise (the default from no knowledge is
        the controller without it); True / False force it.
    friction_coulomb_n:
        (up, down): the Coulomb friction (N) driving up and down, a prior from a session's friction fit
        (`pneutune.ident.fit_friction`); default None: the levels start at 0.
    friction_prior_fraction:
        The fraction of the prior the levels start at (default `FRICTION_PRIOR_FRACTION`, 0.5: the full level
        made the lip seal hunt about its targets).
    friction_area_mm2:
        Cap-side piston area A1 (mm^2) converting N to kPa of u' (force = A1 u', eqs. 1-3); default the
        paper's 18 mm bore (Table I), `PAPER_AREA_MM2`.
    friction_time_constant_s:
        Time constant (s) of the levels' on-line adaptation from the law's effort while the load moves
        (0: the levels stay at the prior); default None: 0 with ``friction_coulomb_n`` (the session's fit is
        trusted: adapting on the law's effort, which carries the preview's inertial feed-forward, drifted the
        Airpel's levels off zero and cost it its sine tracking), `FRICTION_TIME_CONSTANT_S` (2 s) without.
    friction_band_mm:
        The direction latch's band (mm, default 0.1): with the target at rest, the feed-forward turns towards
        it only once the load rests outside +-band (a load resting near its target does not switch it); the
        breakaway ramp acts only outside it.  While the target moves, the direction is the target's.
    friction_max_kpa:
        Bound on each Coulomb level and on the ramp (kPa); default a quarter of half the command span.
    friction_slew_kpa_s:
        Most the feed-forward changes per second (kPa/s, default 1000): a reversal is a ramp, not a jump.
    friction_ramp_kpa_s:
        Breakaway ramp (kPa/s; default 0: none): while the load is stuck (|y'| below the stuck gate's speed)
        outside the band, a command added towards the target rising at this rate, dropped the sample the load
        moves.  It cuts the time stuck but makes the seal hunt (docs/control.md, "Friction"): for study.
    fine_positioning:
        Fine positioning at rest (issue 22, `pneutune.control.fine_positioning`; docs/control.md, "Fine
        positioning at rest"): with the reference at rest and a seal holding the load off target while the law
        winds, the law is frozen and the load moved by breakaway pulses learnt on line (default True since issue
        22's free evidence; False: the previous default, bit for bit; `paper`: off).  The C core has it too
        (pt_fine.c); its friction observer (``fine_settings`` ``observe_friction``) is Python only.  Its slow
        tracking by pulses (``fine_settings`` ``track_slow``, `pneutune.control.pulse_tracking`: a slow
        reference tracked by a staircase of learnt breakaway pulses; the loop then previews
        ``track_lead_samples`` samples, the law still uses the reference 2 + d ahead) is in C too (pt_pulse.c).
    fine_settings:
        Its settings: a `FinePositioningConfig` or a dict of its fields (default None: its defaults).
    friction_lead_samples:
        While the target moves, the friction feed-forward's direction is the sign of its velocity extrapolated
        by this many samples, so the reversal's swing reaches the seal on time (issue 22; docs/control.md,
        "Friction").  In [0, 4]; default None: 1.0 with the observer (``friction_observer``, the default's:
        `OBSERVER_TRACKING`), else 0 (its velocity now).
    friction_tracking_fraction:
        The fraction of a prior fed forward while tracking (the target moved in each of the last
        `friction_comp.TRACKING_SAMPLES` samples), in [0, 1]; default None: 1.0 with the observer (the
        default's), else ``friction_prior_fraction`` throughout.
    handback_ends_caution:
        With fine positioning: its hand-back ends the cautious start once a seal is known (issue 22,
        `pneutune.control.seal_caution`; docs/control.md, "Short steps on the lip seal"; default True).  Without
        fine positioning, or on a load no seal holds, it never acts.
    friction_observer:
        The Coulomb level from no knowledge: fitted on line from the measured pressures (the loop's `observe`
        hook; `pneutune.control.friction_observer`) and fed forward, as a prior would be while tracking, while the
        reference moves (the tracking settings act on it; none at the holds).  Not with a prior
        ``friction_coulomb_n`` (refused: one level, one source).  Issue 22; docs/control.md, "Tracking the
        sines".  Default None: on from no knowledge, off with a prior, with fine positioning's own observer and in
        `paper` (an air bearing's level stays below `friction_observer.MIN_KPA`: nothing applied).  The C core has
        it too (pt_observer.c, fed by `CSelfTuningController.observe`, the C loop and the controller FMU).
    friction_reversal_speed_mm_s:
        The smooth reversal (issue 22; docs/control.md, "The smooth reversal"): while tracking, the feed-forward
        level x min(|v| / v0, 1) of the previewed target speed v, so it passes through 0 at a reversal instead of
        flipping sign (mm/s, >= 0; 0: the sign flip).  Default None: 12 mm/s with the observer (the default's),
        else 0.
    move_hold_accel_mm_s2, move_hold_s:
        The estimator held through a fast previewed move (issue 21's trapezoid, `pneutune.control.move_feedforward`):
        while the reference ahead accelerates by more than ``move_hold_accel_mm_s2`` (mm/s^2; default 0: off) but
        is no jump (``preview_max_accel_mm_s2``), and ``move_hold_s`` (default 0.5 s) after, no estimator update.
        Opt-in; Python only (the C binding refuses it).
    pneumatic_feedforward, pneumatic_position_gain:
        The feed-forward from the pneumatics through such a move (`pneutune.control.move_feedforward`): in place of
        the inverse of eq. (11), the command whose predicted chamber pressures (per-chamber models fitted on line
        from the measured pressures) give the force the profile needs; with ``pneumatic_position_gain`` (in [0, 1],
        default 0) that share of a dead-beat landing on the measured position.  Its window is the gate of
        ``move_hold_accel_mm_s2`` (without the hold, `FF_GATE_MM_S2`); ``delay_samples`` 0 only.  Opt-in, default
        False; Python only (docs/control.md, "The estimator held, and a feed-forward from the pneumatics": with the
        hold and g = 1 the trapezoid's error during the move meets its goal, its overshoot and settling do not).
    move_landing_samples:
        The predictive landing on the feed-forward's models (`pneutune.control.move_landing`; needs
        ``pneumatic_feedforward``): from the window of a fast previewed move on, the next N commands (N this
        setting, 0..16; default 0: off) chosen each sample by Gauss-Newton so that the predicted position follows
        the profile and ends at rest on the target, the first applied; it holds the reference at rest after the move
        and hands back to the law (its memory at rest under the mean command that held the load) when the
        reference moves outside such a window.  Opt-in; Python only (docs/control.md, "A predictive landing").
    move_landing_learn_gain:
        Learning across moves for the landing (in [0, 1]; default 0: off): that share of each move's one-sample
        prediction errors, by sample relative to the reference's arrival, added to the model's second difference
        on the next move of the same size (an Arimoto-type update; `pneutune.control.move_landing`).
    start_hold_kpa:
        At the bumpless start, a held balance (p1 - p2 / 1.1) within this of ``balance0_kpa`` keeps
        ``balance0_kpa`` (kPa, >= 0; default 0: off): a seal holds a load at rest anywhere within its breakaway, so
        the chambers' pressures say the balance only to within the seal's friction, and a commissioned balance is
        the better start (issue 22: `run --session` sets the session's Coulomb level here; a run that followed
        another on the lip seal started 8 kPa off and its fast sine missed by 2.2-2.5 mm until the estimate had
        moved, 14 s).  Farther off, the load has changed since: the held balance, as without it.
    move_landing_position_gain, move_landing_velocity_gain:
        The landing's state filter in the move (`pneutune.control.move_landing`; in (0, 1], default 0.5 both: the
        filter before them): the shares of the LVDT's innovation taken into the position and into the velocity
        (a steady-state Kalman, alpha-beta, filter on the model's prediction).  Opt-in; Python only.
    move_landing_rest_pressure_gain:
        At rest, the share of the measured pressures' innovation the landing's state takes (in (0, 1]; default 1: the
        measurement): the transducers' noise otherwise moves the hold.  Opt-in; Python only.
    move_landing_overshoot_weight:
        The weight of a predicted position past the move's target against one short of it in the landing's cost
        (>= 1; default 1: symmetric).  Opt-in; Python only (docs/control.md, "The landing's state filter, and an
        asymmetric landing").
    """

    def __init__(self, poles: tuple[complex, ...] | None = None, **kwargs: Any) -> None:
        cfg = SelfTuningConfig(poles, **kwargs)
        # __post_init__ resolved every default: these are numbers and pairs now, never None
        b2_0, bal0 = cast(float, cfg.b2_0), cast(float, cfg.balance0_kpa)
        limits = cast(tuple[float, float], cfg.limits_kpa)
        self.config = cfg
        self.limits_kpa = cfg.limits_kpa
        self.nyquist_zero = cfg.nyquist_zero
        self.Ac, self.Ao, self.Am = cfg.Ac, cfg.Ao, cfg.Am
        (a1_lo, a1_hi), (b2_lo, b2_hi) = cfg.a1_bounds, cfg.b2_bounds
        bounds = ((-a1_hi, b2_lo, -np.inf), (-a1_lo, b2_hi, np.inf)) if cfg.project else None
        self.rls = RecursiveLeastSquares(
            3,
            cfg.forgetting,
            theta0=[-cfg.a1_0, b2_0, -b2_0 * bal0],
            covariance0=cast(FloatArray, cfg.covariance0),
            directional=cfg.directional,
            max_trace=cfg.max_trace,
            dead_zone=cfg.dead_zone_mm,
            bounds=bounds,
        )
        self._dcfg = dcfg = np.zeros(K.N_DCFG)
        dcfg[K.D_NYQ] = 1.0 if self.nyquist_zero else 0.0
        dcfg[K.D_MAX_COND] = cfg.max_condition
        dcfg[K.D_RADIUS] = cfg.controller_radius
        dcfg[K.D_ULO], dcfg[K.D_UHI] = limits
        dcfg[K.D_BLO], dcfg[K.D_BHI] = cast(tuple[float, float], cfg.balance_bounds_kpa)
        dcfg[K.D_PROJECT_BAL] = 1.0 if cfg.project else 0.0
        dcfg[K.D_ANTIWINDUP] = 1.0 if cfg.anti_windup else 0.0
        dcfg[K.D_DELAY] = float(cfg.delay_samples)
        dcfg[K.D_INTEGRAL] = 1.0 if cfg.integral else 0.0
        dcfg[K.D_SETPOINT] = 1.0 if cfg.setpoint_filter else 0.0
        if cfg.robust_band is not None:
            dcfg[K.D_BAND_LO], dcfg[K.D_BAND_HI] = cfg.robust_band
        dcfg[K.D_MOTION] = cfg.stuck_speed_mm_s * cast(float, cfg.sample_time_s)  # mm per sample
        dcfg[K.D_PREVIEW] = 1.0 if cfg.preview else 0.0
        dcfg[K.D_SLEW] = cfg.cautious_rate_mm_s * cast(float, cfg.sample_time_s)  # mm per sample
        dcfg[K.D_TRUST_TRAVEL] = cfg.cautious_travel_mm
        dcfg[K.D_SEAL_SLEW] = cfg.cautious_seal_rate_mm_s * cast(float, cfg.sample_time_s)  # mm per sample
        dcfg[K.D_SEAL_HOLD] = 1.0 if cfg.cautious_seal_hold else 0.0
        dcfg[K.D_AUTHORITY] = cfg.preview_authority
        ts = cast(float, cfg.sample_time_s)
        dcfg[K.D_AMAX] = cfg.preview_max_accel_mm_s2 * ts * ts  # mm per sample^2
        dcfg[K.D_JUMP_SPREAD] = float(cfg.jump_spread_samples)
        dcfg[K.D_JUMP_SPREAD_MAX] = cfg.jump_spread_max_mm
        #: samples of reference ahead the law uses (the loop's `preview` call): 2 + d with the preview, else 0
        self.preview_samples = 2 + cfg.delay_samples if cfg.preview else 0
        self._law_preview = self.preview_samples  # the element the law uses is this one's last
        self._ahead = math.nan
        self._ahead_all: Any = None
        self._poly = np.zeros((K.N_PROWS, K.W))
        self._poly[K.P_AM, : len(self.Am)] = self.Am
        self._poly[K.P_AO, : len(self.Ao)] = self.Ao
        self._gj = np.zeros((K.W + 3, 2 * K.W + 1))
        self._hist = np.zeros(K.N_HIST)
        self._hh = np.zeros((K.N_HH, K.W))
        self._fr = friction_array(cfg)
        code, _ = K.str_design(cfg.a1_0, b2_0, self._poly, self._dcfg, self._gj)
        if code != K.REASON_OK:
            raise ValueError(f"the initial estimates give a rejected design: {K.REASONS[code]}")
        self._F0 = self._poly[K.P_FC].copy()
        self._G0 = self._poly[K.P_GC].copy()
        self._bal0 = cfg.balance0_kpa
        na, nb = K.degrees(cfg.nyquist_zero, cfg.delay_samples, cfg.integral)
        self._nf = nb + (1 if cfg.integral else 0)  # coefficients of F (integrator included)
        self._ng = na + (1 if cfg.nyquist_zero else 0)  # coefficients of G (Nyquist factor included)
        fine_cfg = cast(FinePositioningConfig, cfg.fine_settings)  # resolved by the config: never None
        #: the fine positioning law (``fine_positioning``), or None
        self.fine_law: FineLaw | None = FineLaw(fine_cfg) if cfg.fine_positioning else None
        #: slow tracking by pulses (``fine_settings`` ``track_slow``; `pneutune.control.pulse_tracking`), or None
        self.pulse_tracker: PulseTracker | None = None
        if cfg.fine_positioning and fine_cfg.track_slow:
            self.pulse_tracker = PulseTracker(fine_cfg, ts)
            if cfg.preview:  # it aims at the reference track_lead_samples ahead: the loop previews that far
                self.preview_samples = max(self.preview_samples, int(fine_cfg.track_lead_samples))
        #: the Coulomb level's observer (``friction_observer``), or None
        self.friction_observer: FrictionObserver | None = None
        #: the estimator's hold through a fast previewed move (``move_hold_accel_mm_s2``), or None
        self.move_hold: MoveHold | None = None
        #: the feed-forward from the pneumatics (``pneumatic_feedforward``), or None; its window's gate
        self.pneumatic: PneumaticFeedForward | None = None
        self._ff_gate: MoveHold | None = None
        self._move_ahead: list[float] | None = None
        self._tracker_samples = self.preview_samples  # the pulse tracker's share of the reference ahead
        if cfg.move_hold_accel_mm_s2 > 0:
            self.move_hold = MoveHold(cfg.move_hold_accel_mm_s2, cfg.preview_max_accel_mm_s2, cfg.move_hold_s, ts)
        if self.move_hold is not None or cfg.pneumatic_feedforward:
            self.preview_samples = max(self.preview_samples, AHEAD_SAMPLES)  # the gate looks further than the law
        if cfg.pneumatic_feedforward:
            self.pneumatic = PneumaticFeedForward(
                ts, cfg.pneumatic_position_gain, rich_chambers=cfg.move_landing_samples > 0
            )
            gate = cfg.move_hold_accel_mm_s2 if cfg.move_hold_accel_mm_s2 > 0 else FF_GATE_MM_S2
            self._ff_gate = MoveHold(gate, cfg.preview_max_accel_mm_s2, FF_TAIL_SAMPLES * ts, ts)
        #: the predictive landing on the feed-forward's models (``move_landing_samples``), or None
        self.landing: PredictiveLanding | None = None
        if cfg.move_landing_samples:
            pff = cast(PneumaticFeedForward, self.pneumatic)  # the config requires pneumatic_feedforward
            lim = cast(tuple[float, float], cfg.limits_kpa)
            self.landing = PredictiveLanding(
                pff,
                cfg.move_landing_samples,
                lim,
                ts,
                cfg.preview_max_accel_mm_s2,
                cfg.move_landing_learn_gain,
                position_gain=cfg.move_landing_position_gain,
                velocity_gain=cfg.move_landing_velocity_gain,
                rest_pressure_gain=cfg.move_landing_rest_pressure_gain,
                overshoot_weight=cfg.move_landing_overshoot_weight,
            )
            self.preview_samples = max(self.preview_samples, self.landing.horizon)  # it predicts that far
        if cfg.friction_observer:  # while tracking, the fraction a prior gets then
            track = cfg.friction_tracking_fraction
            self.friction_observer = FrictionObserver(cfg.friction_prior_fraction if track is None else track)
        self.reset()

    @classmethod
    def paper(cls, poles: tuple[complex, ...] = PAPER_POLES, **kwargs: Any) -> SelfTuningController:
        """The paper's self-tuner as published (Section III-C): its poles 0.4 +- 0.1i, no observer,
        error feedback, no integrator (`PAPER_SETTINGS`); keyword arguments override."""
        return cls(**{**PAPER_SETTINGS, **kwargs, "poles": poles})

    @classmethod
    def for_seal(cls, **kwargs: Any) -> SelfTuningController:
        """The default self-tuner with `SEAL_SETTINGS`, for a sealed (lip-seal) cylinder; keyword arguments override.

        Given a session's friction prior (``friction_coulomb_n``), the prior is the level and the observer is
        left out (one level, one source).  The C core has both parts (pt_observer.c, pt_pulse.c)."""
        return cls(**seal_settings(**kwargs))

    def reset(self) -> None:
        """Back to the initial estimates, covariance and design; histories and counters cleared."""
        self.rls.reset()
        self._hist[:] = 0.0
        self._hh[:] = 0.0
        self._hist[K.H_BAL] = self._bal0
        self._hist[K.H_DESIGN_OK] = 1.0
        self._hist[K.H_KAPPA] = math.nan
        self._hist[K.H_LAST_REJECT_K] = -1.0
        self._hist[K.H_B2D] = self.config.b2_0
        self._hist[K.H_CAUTIOUS] = 1.0 if self.config.cautious_rate_mm_s > 0 else 0.0
        self._hist[K.H_HANDBACK] = 1.0 if self.config.handback_ends_caution else 0.0
        self._poly[K.P_F] = self._F0
        self._poly[K.P_G] = self._G0
        self._ahead = math.nan
        FR.friction_reset(self._fr)
        if self.fine_law is not None:
            self.fine_law.reset()
        if self.pulse_tracker is not None:
            self.pulse_tracker.reset()
        self._ahead_all = None
        self._move_ahead = None
        self._landing_last = (-1.0, math.nan)  # (the kernel's step count, the law's command) at the last step
        for aid in (self.move_hold, self.pneumatic, self._ff_gate, self.landing):
            if aid is not None:
                aid.reset()
        if self.friction_observer is not None:  # it sets the array's levels itself: back to the config's, gain 1
            self.friction_observer.reset()
            self._fr[:] = friction_array(self.config)
            self._fr[FR.FR_TGAIN] = 1.0

    def start(self, measurement: Any) -> None:
        """The loop's first measurement, before the first `step` (the `pneutune.loop.Controller` extension).

        With ``bumpless_start``: the histories start at the measured position (at rest there), and the
        balance in use is the u' the chambers hold now, p1 - p2 / rod gain (eqs. 1-3: the set-points of
        u' give p1 - p2 / 1.1 = u'), so the first command holds the load where it is; the estimator's
        d = -b2 Bp (eq. 12) starts there too.  Vented chambers (p1 and p2 below `VENTED_KPA`: no
        pressure information) or a non-finite reading keep the initial balance, and so does a held balance within
        ``start_hold_kpa`` of it (a seal holds the difference).  Without ``bumpless_start``, or after the first
        step, nothing happens.
        """
        if not self.config.bumpless_start or self._hist[K.H_K] != 0.0:
            return
        y = float(getattr(measurement, "position_mm", math.nan))
        if not math.isfinite(y):
            return
        bal = held_balance_kpa(measurement)
        hold, bal0 = self.config.start_hold_kpa, cast(float, self.config.balance0_kpa)
        if hold > 0 and abs(bal - bal0) <= hold:  # a seal holds the difference: the commissioned balance (NaN: no)
            bal = bal0
        K.str_start(self._hist, self._hh, self._dcfg, y, bal)
        if math.isfinite(bal):
            V = self.rls.kernel_state().V
            b2 = V[K.V_S, 1] * V[K.V_TH, 1]
            V[K.V_TH, 2] = -b2 * self._hist[K.H_BAL] / V[K.V_S, 2]
            if self.fine_law is not None:  # the hold from the balance measured at rest (`hold_start`)
                self.fine_law.start(float(self._hist[K.H_BAL]))

    def end_approach(self, p1_kpa: float, p2_kpa: float, direction: int, friction_kpa: float) -> None:
        """An approach ends (the loop's optional extension, `pneutune.loop.Runner`): the load slid to the run's
        start at constant speed, `direction` +1 up / -1 down, the chambers at `p1_kpa`, `p2_kpa` on average over
        the slide; `friction_kpa` the seal's sliding friction at that
        speed (kPa of u', a magnitude: a session's fit, `FrictionFit.friction_at` over the cap-side area).

        At constant speed the chambers carry the load and the friction against the motion (eqs. 1-3 with the
        friction force over A1): held_balance_kpa = Bp + direction * friction_kpa, so the balance in use (and
        the estimator's d = -b2 Bp, eq. 12, as in `start`) becomes held - direction * friction_kpa — whatever
        the chambers held at rest before (a seal holds a load anywhere within its breakaway).  Vented or
        non-finite pressures, a non-finite friction or a zero `direction`: nothing changes.  The C core's twin is
        pt_str_end_approach (`CSelfTuningController.end_approach`); the C closed loop (`impl="c"`) calls it at the
        sample the Runner does (pt_loop.h, `pneutune.loop.approach`).
        """
        held = held_balance_kpa(SimpleNamespace(p1_kpa=p1_kpa, p2_kpa=p2_kpa))
        if not (math.isfinite(held) and math.isfinite(friction_kpa) and direction in (-1, 1)):
            return
        b = held - direction * friction_kpa
        if self._dcfg[K.D_PROJECT_BAL] != 0.0:
            b = min(max(b, self._dcfg[K.D_BLO]), self._dcfg[K.D_BHI])
        self._hist[K.H_BAL] = b
        V = self.rls.kernel_state().V
        V[K.V_TH, 2] = -V[K.V_S, 1] * V[K.V_TH, 1] * b / V[K.V_S, 2]

    def preview(self, reference_ahead_mm: Any) -> None:
        """The reference of the next samples (mm; element i is i + 1 samples ahead), before this sample's
        `step` (the `pneutune.loop.Controller` extension); the law uses element 2 + d - 1 (``preview_samples - 1``
        unless slow tracking by pulses previews further), the pulse tracker all of them."""
        n = self._law_preview
        if n:
            self._ahead = float(reference_ahead_mm[n - 1])
        if self.pulse_tracker is not None and self.preview_samples:
            self._ahead_all = [float(x) for x in reference_ahead_mm[: self._tracker_samples]]
        if (self.move_hold is not None or self.pneumatic is not None) and self.preview_samples:
            self._move_ahead = [float(x) for x in reference_ahead_mm[: self.preview_samples]]

    def step(self, reference_mm: float, position_mm: float) -> float:
        """u' (kPa) for this sample: estimate, redesign, law, balance (eq. 3), clip."""
        r = float(reference_mm)
        y = float(position_mm)
        if not (math.isfinite(r) and math.isfinite(y)):
            _check_step(reference_mm, position_mm)
        ra = self._ahead  # NaN: no preview this sample (the law without it)
        if math.isinf(ra):
            raise ValueError(f"the reference previewed must be finite, got {ra!r}")
        self._ahead = math.nan
        if self.friction_observer is not None:
            self.friction_observer.apply(r, self._fr)
        if self.landing is not None and self.landing.active:  # issue 21: the predictive landing holds the command
            self._ahead_all = None  # until it hands back: neither fine positioning nor the pulses enter meanwhile
            return self._law(r, y, ra)
        tracker = self.pulse_tracker
        if tracker is not None:  # slow tracking by pulses first: NaN when it does not hold the command
            ahead_all, self._ahead_all = self._ahead_all, None
            u_pulse = tracker.step(self, r, y, ahead_all)
            if not math.isnan(u_pulse):
                return u_pulse
        if self.fine_law is not None:
            u = self.fine_law.step(self, r, y, ra)
            if tracker is not None:
                tracker.record(self, u, self.fine_law.fine)
            return u
        return self._law(r, y, ra)

    def observe(self, measurement: Any) -> None:
        """This sample's reading, before `step` (the loop's optional per-sample extension): with
        ``friction_observer``, the Coulomb level's observer's input (`FrictionObserver.observe`); with fine
        positioning and its ``observe_friction``, that observer's input (`FineLaw.observe`, Python only); else
        nothing.  The C core's is pt_str_observe (`CSelfTuningController.observe`)."""
        if self.friction_observer is not None:
            y = float(getattr(measurement, "position_mm", math.nan))
            ts = cast(float, self.config.sample_time_s)
            self.friction_observer.observe(held_balance_kpa(measurement), y, ts)
        if self.pneumatic is not None:  # the chambers' models fitted on the sample just ended
            self.pneumatic.observe(
                float(getattr(measurement, "p1_kpa", math.nan)),
                float(getattr(measurement, "p2_kpa", math.nan)),
                float(getattr(measurement, "position_mm", math.nan)),
            )
        law = self.fine_law
        if law is None or not law.config.observe_friction:
            return
        y = float(getattr(measurement, "position_mm", math.nan))
        law.observe(held_balance_kpa(measurement), y, cast(float, self.config.sample_time_s), self._fr)

    def _law(self, r: float, y: float, ra: float) -> float:
        """One step of the self-tuner's law (the numba kernel `str_step`): r, y (mm), ra the reference ahead."""
        V, M, rcfg, stats = self.rls.kernel_state()
        ahead_all, self._move_ahead = self._move_ahead, None
        ahead = None if ahead_all is None else ahead_all[:AHEAD_SAMPLES]  # the gates look as far as before
        hold = self.move_hold is not None and self.move_hold.update(r, ahead)
        window = self._ff_gate is not None and self._ff_gate.update(r, ahead)
        dead_zone = rcfg[K.R_DEAD_ZONE]
        if hold:  # issue 21: no estimator update through a fast previewed move (an infinite dead zone skips it)
            rcfg[K.R_DEAD_ZONE] = math.inf
        try:
            u = K.str_step(
                V,
                M,
                rcfg,
                stats,
                self._dcfg,
                self._poly,
                self._gj,
                self._hist,
                self._hh,
                r,
                y,
                ra,
                self._fr,
            )
        finally:
            rcfg[K.R_DEAD_ZONE] = dead_zone
        if self.landing is not None:
            u_land = self._landing_step(u, r, y, ahead_all, window)
            if not math.isnan(u_land):
                self._landing_last = (float(self._hist[K.H_K]), u_land)
                return u_land
        if self.pneumatic is not None:
            u = self._pneumatic_step(u, r, ahead, window)
        if self.landing is not None:
            self._landing_last = (float(self._hist[K.H_K]), u)
        return u

    def _landing_step(self, u: float, r: float, y: float, ahead: list[float] | None, window: bool) -> float:
        """The predictive landing's command (`PredictiveLanding`) in place of the law's and the feed-forward's, or NaN
        when it does not act.  While it acts the law's regressor records the command applied; when it hands back,
        the law's memory is that of a load at rest at `y` under the last command applied (`_resume`, fine
        positioning's hand-back) and the estimator is told of a gap."""
        land = cast(PredictiveLanding, self.landing)
        ff = cast(PneumaticFeedForward, self.pneumatic)
        bal = float(self._hist[K.H_BAL])
        k, u_prev = self._landing_last
        # the command applied last sample: the law's output then (the kernel counts its steps in H_K)
        u_last = u_prev if k == self._hist[K.H_K] - 1.0 else float(self._hh[K.HH_UP, 1])
        u_mpc = land.command(r, ahead, bal, u_last, y, window)
        if land.handed_back:  # at rest under the model's resting command (the last one applied without it)
            u_hold = land.rest_command if math.isfinite(land.rest_command) else u_last
            self._resume(y, u_hold, 0.0)
            ff.applied(u_hold, bal)
            return u_hold
        if math.isnan(u_mpc):
            return math.nan
        self._hh[K.HH_UP, 0] += u_mpc - u
        ff.applied(u_mpc, bal)
        return u_mpc

    def _pneumatic_step(self, u: float, r: float, ahead: list[float] | None, window: bool) -> float:
        """Within a fast previewed move's `window`: the law's inverse of eq. (11), A / b2 on the reference ahead,
        replaced by the feed-forward from the pneumatics (`PneumaticFeedForward`); the regressor's command is the
        one applied."""
        ff = cast(PneumaticFeedForward, self.pneumatic)
        u_out = u
        if window:
            w = ff.command(r, ahead, float(self._hist[K.H_BAL]))
            if math.isfinite(w):
                hr = self._hh[K.HH_R]
                a1 = float(-self.rls.theta[0])
                inverse = (hr[0] + (a1 - 1.0) * hr[1] - a1 * hr[2]) / self._hist[K.H_B2D]
                lo, hi = cast(tuple[float, float], self.limits_kpa)
                u_out = min(max(u + w - self._hist[K.H_BAL] - inverse, lo), hi)
                self._hh[K.HH_UP, 0] += u_out - u
        ff.applied(u_out, float(self._hist[K.H_BAL]))
        return u_out

    def mark_gap(self) -> None:
        """Tell the controller a sample passed without a measurement (e.g. an I/O miss on a rig).

        Eq. (11) regresses on consecutive samples: the next 2 + delay_samples steps make no
        estimator update, the one after resumes; estimates, covariance, design and the law's
        memory are kept.  Without it the first step after a gap would regress a two-sample y'
        on the wrong command.
        """
        K.str_gap(self._hist)
        if self.fine_law is not None:
            self.fine_law.gap()
        if self.pneumatic is not None:
            self.pneumatic.reset_history()
        if self.pulse_tracker is not None:
            self.pulse_tracker.gap()

    def _resume(self, y: float, hold_kpa: float, kick_kpa: float) -> None:
        """Fine positioning hands back (`FineLaw`): the estimator told of the gap (the frozen samples are no
        regression data), the law's memory at rest at `y` under the hold `hold_kpa` (u_a = v = hold - Bp +
        `kick_kpa`, u' = hold): it resumes from the hold, not from the integral it had wound up when frozen."""
        K.str_gap(self._hist)
        if not math.isfinite(hold_kpa):
            return
        hist, hh = self._hist, self._hh
        K.str_fill(hist, hh, y)
        rest = hold_kpa - hist[K.H_BAL] + kick_kpa
        hh[K.HH_UA, :] = rest
        hh[K.HH_V, :] = rest
        hh[K.HH_UP, :] = hold_kpa

    # --- readable state ---------------------------------------------------------------------------
    @property
    def estimate(self) -> Estimate:
        """(a1, b2, balance_kpa): the current plant estimate, eqs. (7), (12); the balance is the one in use."""
        th = self.rls.theta
        return Estimate(float(-th[0]), float(th[1]), float(self._hist[K.H_BAL]))

    @property
    def F(self) -> np.ndarray:
        """F of the design in use (ascending powers of z^-1; the integrator factor included)."""
        return self._poly[K.P_F, : self._nf].copy()

    @property
    def G(self) -> np.ndarray:
        """G of the design in use (ascending powers of z^-1; the Nyquist factor included)."""
        return self._poly[K.P_G, : self._ng].copy()

    @property
    def T(self) -> np.ndarray:
        """T of the design in use: Am / b2 with the preview (acting on the reference ahead), else Ao G(1) / Ao(1)
        with the setpoint filter, else G."""
        if self.config.preview:
            tp: FloatArray = self.Am * (1.0 / self._hist[K.H_B2D])
            return tp
        if not self.config.setpoint_filter:
            return self.G
        t: FloatArray = self.Ao * (self.G.sum() / self.Ao.sum())
        return t

    @property
    def design_ok(self) -> bool:
        """True when the last design attempt was accepted (also before the first attempt)."""
        return bool(self._hist[K.H_DESIGN_OK])

    @property
    def rejected_designs(self) -> int:
        """Design attempts rejected by the guard since reset."""
        return int(self._hist[K.H_REJECTED])

    @property
    def last_rejected_sample(self) -> int | None:
        """Sample index (since reset) of the most recent rejected design, or None if none was."""
        k = int(self._hist[K.H_LAST_REJECT_K])
        return None if k < 0 else k

    @property
    def accepted_designs(self) -> int:
        """Design attempts accepted since reset."""
        return int(self._hist[K.H_ACCEPTED])

    @property
    def stuck_skips(self) -> int:
        """Estimator updates skipped by the stuck gate since reset (``stuck_speed_mm_s``)."""
        return int(self._hist[K.H_GATED])

    @property
    def friction(self) -> FrictionState:
        """The friction compensation's Coulomb levels and its last output, breakaway ramp included (kPa of u';
        x ``config.friction_area_mm2`` / 1000 for N); zeros when it is off."""
        fr = self._fr
        return FrictionState(float(fr[FR.FR_CU]), float(fr[FR.FR_CD]), float(fr[FR.FR_COMP] + fr[FR.FR_EXTRA]))

    @property
    def last_rejection(self) -> str | None:
        """Why the most recent rejected design was rejected, or None if none was."""
        code = int(self._hist[K.H_REASON])
        return None if code == K.REASON_OK else K.REASONS[code]

    @property
    def condition(self) -> float:
        """Conditioning measure of the last design attempt (NaN before the first)."""
        return float(self._hist[K.H_KAPPA])

    @property
    def samples(self) -> int:
        """Samples stepped since reset."""
        return int(self._hist[K.H_K])
