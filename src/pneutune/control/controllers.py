"""The paper's three controllers: proportional (Fig. 4), pole placement (Fig. 6), self-tuning (Fig. 8).

One step protocol: ``step(reference_mm, position_mm) -> u_prime_kpa``, the differential
command **including** the balance pressure (eq. 3, u' = u + Bp), already clipped to the
command limits (the valves' span).  ``reset()`` returns to the state after construction.

Control structure (the paper's Fig. 6, error feedback)::

    F(z^-1) u(t) = G(z^-1) (r(t) - y(t)),      u'(t) = sat(u(t) + Bp)

With the plant y = B/A u (eq. 4) the closed loop is y = G B / (F A + G B) r = G B / Am r,
so the Diophantine equation F A + G B = Am (eq. 15) places every closed-loop pole.  There
is no T polynomial: the zeros of G appear in the reference response, as in the paper.

**Integral action comes from the plant.**  A = (1 - z^-1)(1 + a1 z^-1) contains the
integrator, so A(1) = 0 and Am(1) = G(1) B(1): a constant reference is followed with zero
steady-state error.  F(1) != 0, however, so a constant *input* offset (a balance error of
Delta kPa) is not integrated out: it leaves y(inf) - r = Delta F(1) / G(1) mm (0.31 mm per
kPa for the paper's design).  That is why the balance is estimated (eq. 12).

**Saturation and anti-windup** (Åström & Wittenmark, *Adaptive Control*, 2nd ed., Ch. 11,
"integrator windup"): the law is run in the form

    Ao v(t) = G e(t) + (Ao - F) u_a(t),     u'(t) = sat(v(t) + Bp),     u_a = u' - Bp

where u_a is the command actually applied (without the balance) and Ao the (monic) observer
polynomial.  Unsaturated, v = u_a and this is F u = G e exactly; saturated, the law's own
memory evolves with the stable Ao (with Ao = 1, the paper's default, it holds only applied
commands).  ``anti_windup=False`` gives the unprotected law F v = G e, sat afterwards.
The self-tuning estimator's regressor, too, uses the applied u'.
"""

from __future__ import annotations

import math
from collections import namedtuple
from collections.abc import Iterable
from dataclasses import KW_ONLY, dataclass, field
from typing import Any, Protocol, cast

import numpy as np
import numpy.typing as npt

from pneutune._typing import FloatArray
from pneutune.control import _kernels as K
from pneutune.control import friction_comp as FR
from pneutune.control.polynomials import (
    MAX_CONDITION,
    as_poly,
    is_schur_stable,
    poly_from_roots,
    polymul,
    solve_diophantine,
)
from pneutune.control.rls import (
    RecursiveLeastSquares,
    _check_dead_zone,
    _check_forgetting,
    _check_max_trace,
    _covariance_matrix,
)
from pneutune.control.valves import ValveMap
from pneutune.operating_point import ROD_GAIN

#: The paper's closed-loop poles (Section III-B): 0.4 +- 0.1i.
PAPER_POLES = (0.4 + 0.1j, 0.4 - 0.1j)
#: The paper's proportional gain (Fig. 5: "the smallest steady-state error and fastest response"), kPa/mm.
PAPER_KP = 2.5
#: The paper's identified model, eqs. (5)-(6): A = 1 - 1.75 z^-1 + 0.75 z^-2 = (1 - z^-1)(1 - 0.75 z^-1),
#: B = 0.0591 z^-2: a1 and b2 (mm/kPa/sample^2) of eq. (11).
PAPER_A1, PAPER_B2 = -0.75, 0.0591
#: Default command limits (kPa): the paper's mapping with Peq = 202 kPa and a 7 bar supply, about +-404.
DEFAULT_LIMITS_KPA = ValveMap(p_eq_kpa=202.0, supply_kpa=700.0).limits_kpa

#: What the self-tuning controller knows of the plant: a1, b2 (mm per kPa per sample^2), balance (kPa).
Estimate = namedtuple("Estimate", ["a1", "b2", "balance_kpa"])
Estimate.__doc__ = "The self-tuning controller's plant estimate (a1, b2, balance_kpa), eqs. (7), (12)."
#: The friction compensation's state (issue 22): the Coulomb levels driving up and down and the last output (kPa).
FrictionState = namedtuple("FrictionState", ["up_kpa", "down_kpa", "applied_kpa"])
FrictionState.__doc__ = (
    "The friction compensation's Coulomb levels (up_kpa, down_kpa) and the last compensation applied (kPa of u')."
)


class PolynomialModel(Protocol):
    """A plant model as its polynomials in z^-1 (ascending powers): `pneutune.ident.IntegratingModel`, `ArxModel`."""

    @property
    def A(self) -> npt.ArrayLike: ...

    @property
    def B(self) -> npt.ArrayLike: ...


def _limits(limits_kpa: Iterable[float] | None) -> tuple[float, float]:
    if limits_kpa is None:
        return DEFAULT_LIMITS_KPA
    try:
        lo, hi = (float(v) for v in limits_kpa)
    except (TypeError, ValueError):
        raise ValueError(f"limits_kpa must be a pair (lo, hi) of numbers, got {limits_kpa!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValueError(f"limits_kpa must be finite with lo < hi, got {limits_kpa!r}")
    return lo, hi


def _finite(name: str, value: Any) -> float:
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def _pair(name: str, pair: Iterable[float]) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in pair)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (lo, hi), got {pair!r}") from None
    if not (lo <= hi) or math.isnan(lo) or math.isnan(hi):
        raise ValueError(f"{name} must satisfy lo <= hi, got {pair!r}")
    return lo, hi


def _closed_loop(
    poles: Iterable[complex], observer_poles: Iterable[complex]
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(Ac, Ao, Am = Ac Ao) from the closed-loop and observer poles."""
    Ac = poly_from_roots(poles, "poles")
    if len(Ac) < 2:
        raise ValueError("poles must hold at least one closed-loop pole")
    Ao = poly_from_roots(observer_poles, "observer_poles")
    return Ac, Ao, polymul(Ac, Ao)


def _check_step(reference_mm: float, position_mm: float) -> tuple[float, float]:
    r = float(reference_mm)
    y = float(position_mm)
    if not math.isfinite(r):
        raise ValueError(f"reference_mm must be finite, got {reference_mm!r}")
    if not math.isfinite(y):
        raise ValueError(f"position_mm must be finite, got {position_mm!r}")
    return r, y


class ProportionalController:
    """Proportional control (the paper's Fig. 4): u' = sat(kp (r - y) + Bp).

    Parameters
    ----------
    kp:
        Gain (kPa per mm), > 0; the paper uses 2.5 (Fig. 5).
    balance_kpa:
        Balance pressure Bp added to the command (eq. 3).
    limits_kpa:
        (lo, hi) command limits on u' (kPa); default the paper's mapping, about +-404.
    """

    def __init__(self, kp: float, *, balance_kpa: float = 0.0, limits_kpa: tuple[float, float] | None = None) -> None:
        self.kp = _finite("kp", kp)
        if self.kp <= 0:
            raise ValueError(f"kp must be > 0 (kPa per mm), got {kp!r}")
        self.balance_kpa = _finite("balance_kpa", balance_kpa)
        self.limits_kpa = _limits(limits_kpa)

    def reset(self) -> None:
        """Nothing to forget: a proportional law has no memory."""

    def step(self, reference_mm: float, position_mm: float) -> float:
        """u' (kPa) for this sample, balance included and clipped to the limits."""
        r, y = _check_step(reference_mm, position_mm)
        lo, hi = self.limits_kpa
        return min(hi, max(lo, self.kp * (r - y) + self.balance_kpa))


class PolePlacementController:
    """Fixed pole placement (the paper's Fig. 6): F u = G (r - y), F A + G B = Am (eq. 15).

    Parameters
    ----------
    A, B:
        Plant polynomials in ascending powers of z^-1, B with its delay as leading zeros
        (the paper's eqs. 5-6: ``[1, -1.75, 0.75]``, ``[0, 0, 0.0591]``).
    poles:
        Desired closed-loop poles (z-plane, conjugate pairs), e.g. ``(0.4+0.1j, 0.4-0.1j)``.
    observer_poles:
        Further closed-loop poles Ao; the rest of Am's degree is padded with poles at the
        origin (the paper's design: none).
    balance_kpa:
        Balance pressure Bp added to the command (eq. 3); the design is told it.
    limits_kpa:
        (lo, hi) command limits on u' (kPa); default the paper's mapping, about +-404.
    nyquist_zero:
        Put a fixed factor (1 + z^-1) in G, so the controller has zero gain at the Nyquist
        frequency (sensor noise does not chatter the valves); needs one more Am degree.
    anti_windup:
        Run the law in the anti-windup form (module docstring); False: unprotected.
    allow_unstable_controller:
        Accept a design whose F has a root on or outside the unit circle (else ValueError).
    max_condition:
        Passed to `solve_diophantine`.
    """

    def __init__(
        self,
        A: npt.ArrayLike,
        B: npt.ArrayLike,
        poles: Iterable[complex],
        *,
        observer_poles: Iterable[complex] = (),
        balance_kpa: float = 0.0,
        limits_kpa: tuple[float, float] | None = None,
        nyquist_zero: bool = False,
        anti_windup: bool = True,
        allow_unstable_controller: bool = False,
        max_condition: float = MAX_CONDITION,
    ) -> None:
        self.A = as_poly("A", A)
        self.B = as_poly("B", B)
        self.Ac, self.Ao, self.Am = _closed_loop(poles, observer_poles)
        self.nyquist_zero = bool(nyquist_zero)
        Bd = polymul(self.B, [1.0, 1.0]) if self.nyquist_zero else self.B
        F, g = solve_diophantine(self.A, Bd, self.Am, max_condition=max_condition)
        G = polymul(g, [1.0, 1.0]) if self.nyquist_zero else g
        if not allow_unstable_controller and not is_schur_stable(F):
            raise ValueError(
                f"the design has an unstable controller polynomial F = {F} (roots {np.roots(F)}); "
                "choose other poles, add observer_poles, or pass allow_unstable_controller=True"
            )
        self.F = F
        self.G = G
        self.balance_kpa = _finite("balance_kpa", balance_kpa)
        self.limits_kpa = _limits(limits_kpa)
        self.anti_windup = bool(anti_windup)
        # the law with F monic (F and G divided by F[0]: the same controller)
        self._f = F / F[0]
        self._g = G / F[0]
        self._ao = self.Ao
        self.reset()

    @classmethod
    def from_model(cls, model: PolynomialModel, poles: Iterable[complex], **kwargs: Any) -> PolePlacementController:
        """A design on an identified model (e.g. `IntegratingModel`): its A, B and balance_kpa.

        Keyword arguments go to the constructor and override the model's balance.
        """
        kwargs.setdefault("balance_kpa", float(getattr(model, "balance_kpa", 0.0)))
        return cls(model.A, model.B, poles, **kwargs)

    @property
    def controller_poles(self) -> np.ndarray:
        """Roots of F (z-plane): the controller's own poles."""
        return np.roots(self.F) if len(self.F) > 1 else np.array([])

    def reset(self) -> None:
        """Clear the law's memory (past errors, applied commands, law outputs)."""
        m = max(len(self._f), len(self._ao)) - 1
        self._e = [0.0] * len(self._g)  # e(t), e(t-1), ... once this sample's error is in
        self._ua = [0.0] * m  # u_a(t-1), u_a(t-2), ...: applied commands without the balance
        self._v = [0.0] * m  # v(t-1), v(t-2), ...: law outputs before saturation

    def step(self, reference_mm: float, position_mm: float) -> float:
        """u' (kPa) for this sample: the law, balance added (eq. 3), clipped to the limits."""
        r, y = _check_step(reference_mm, position_mm)
        e_hist = self._e
        e_hist.insert(0, r - y)
        e_hist.pop()
        f, g, ao = self._f, self._g, self._ao
        v = 0.0
        for i in range(len(g)):
            v += g[i] * e_hist[i]
        if self.anti_windup:  # Ao v = G e + (Ao - F) u_a
            for i in range(1, len(self._ua) + 1):
                fi = f[i] if i < len(f) else 0.0
                ai = ao[i] if i < len(ao) else 0.0
                v += (ai - fi) * self._ua[i - 1] - ai * self._v[i - 1]
        else:  # F v = G e, saturated afterwards
            for i in range(1, len(f)):
                v -= f[i] * self._v[i - 1]
        lo, hi = self.limits_kpa
        up = min(hi, max(lo, v + self.balance_kpa))
        if self._v:
            self._v.insert(0, v)
            self._v.pop()
            self._ua.insert(0, up - self.balance_kpa)
            self._ua.pop()
        return up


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


def _read_only(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


#: The paper's piston area A1 (mm^2): bore 18 mm (Table I); converts a friction prior in N to kPa of u'.
PAPER_AREA_MM2 = math.pi * 18.0**2 / 4.0
#: Fraction of a friction prior the compensation applies (issue 22).  The full Coulomb level made the nominal lip
#: seal hunt about its targets (1.1-1.25 mm peak to peak in 4 of 9 square-wave runs: a reversal at rest swings
#: 2 Fc at once, the seal breaks away with the chambers charged and slips past); half of it did not in 9 of 9
#: and kept most of the gain in overshoot (docs/control.md, "Friction").  Under-compensating Coulomb friction is
#: the safe side (Armstrong-Helouvry, Dupont & Canudas de Wit 1994, Sec. 5.2).
FRICTION_PRIOR_FRACTION = 0.5
#: Time constant (s) of the friction levels' on-line adaptation from no knowledge (issue 22; with a prior: none).
FRICTION_TIME_CONSTANT_S = 2.0
#: Largest Coulomb level the friction compensation adapts to, as a fraction of half the command span.
#: The lip-seal envelope's largest (x2 friction at 8 bar, ~21 N on 314 mm^2, ~67 kPa) is within 0.25 x 404.
FRICTION_MAX_FRACTION = 0.25

#: The twin's calibrated sample interval (s, docs/rig.md: b2 = 0.0591 at 36.5 ms); the self-tuner's
#: sample time when none is given.
DEFAULT_SAMPLE_TIME_S = 0.0365
#: The default closed-loop bandwidth wn (rad/s) and damping for the model's own two-sample dead time.
#: Told d more samples of delay, the default is slower and better damped: wn x sqrt(2 / (2 + d)) and
#: damping + 0.3 d.  Chosen over the envelope of plants (docs/control.md, "The default self-tuner").
DEFAULT_BANDWIDTH_RAD_S = 25.0
DEFAULT_DAMPING = 0.9


def _poles_from_bandwidth(bandwidth_rad_s: float, damping: float, ts: float) -> tuple[complex, ...]:
    """z = exp(s Ts) for the roots s of s^2 + 2 zeta wn s + wn^2 (Åström & Wittenmark, *Computer-Controlled
    Systems*, 3rd ed., Sec. 2.6: pole mapping under zero-order hold)."""
    if damping < 1.0:
        s = complex(-damping * bandwidth_rad_s, bandwidth_rad_s * math.sqrt(1.0 - damping * damping))
        z = complex(np.exp(s * ts))
        return (z, z.conjugate())
    root = math.sqrt(damping * damping - 1.0)
    return (
        complex(math.exp(-bandwidth_rad_s * (damping - root) * ts)),
        complex(math.exp(-bandwidth_rad_s * (damping + root) * ts)),
    )


@dataclass(frozen=True, eq=False)
class SelfTuningConfig:
    """The self-tuning controller's settings, checked, with the values derived from them.

    The one place where the arguments of `SelfTuningController` and of its C twin
    `pneutune.embedded.CSelfTuningController` are validated: the constructor takes their
    arguments (same names, same defaults, meanings as in `SelfTuningController`) and raises
    ValueError naming a bad one.  After construction every field holds the checked value,
    defaults resolved:

    - ``sample_time_s``: float (`DEFAULT_SAMPLE_TIME_S` unless given);
    - ``bandwidth_rad_s``, ``damping``: floats (`DEFAULT_BANDWIDTH_RAD_S` x sqrt(2 / (2 + delay_samples))
      and `DEFAULT_DAMPING` + 0.3 delay_samples unless given);
    - ``poles``, ``observer_poles``: tuples of complex z-plane poles (from the bandwidth, damping
      and observer time constants unless given);
    - ``limits_kpa``, ``a1_bounds``, ``b2_bounds``, ``balance_bounds_kpa``: (lo, hi) floats
      (the balance bounds the command limits unless given);
    - ``b2_0``, ``balance0_kpa``: floats (b2 scaled with Ts^2, balance at mid-span, unless given);
    - ``covariance0``: 3x3 array, checked finite, symmetric (to 1e-12) and positive definite
      (the estimators use 0.5 (P + P^T));
    - ``max_trace``: float (3 unless given); ``robust_band``: (lo, hi) or None;
      ``stuck_speed_mm_s``: float (the kernel's gate is stuck_speed_mm_s x sample_time_s, mm per sample);
    - ``Ac``, ``Ao``, ``Am`` (derived): prod (1 - p z^-1) over ``poles``, over
      ``observer_poles``, and Am = Ac Ao, ascending powers of z^-1.

    Arrays are read-only.  ``dataclasses.replace(config, forgetting=0.99)`` checks again.
    """

    poles: tuple[complex, ...] | None = None
    _: KW_ONLY
    sample_time_s: float | None = None
    bandwidth_rad_s: float | None = None
    damping: float | None = None
    observer_poles: tuple[complex, ...] | None = None
    observer_time_constants_s: tuple[float, ...] = (0.07, 0.22)
    delay_samples: int = 0
    integral: bool = True
    setpoint_filter: bool = True
    robust_band: tuple[float, float] | None = None
    stuck_speed_mm_s: float = 3.0
    limits_kpa: tuple[float, float] | None = None
    a1_0: float = -0.5
    b2_0: float | None = None
    balance0_kpa: float | None = None
    covariance0: np.ndarray | None = None
    forgetting: float = 0.98
    directional: bool = False
    max_trace: float | None = None
    dead_zone_mm: float = 0.0
    a1_bounds: tuple[float, float] = (-0.99, 0.99)
    b2_bounds: tuple[float, float] = (1e-4, 1.0)
    balance_bounds_kpa: tuple[float, float] | None = None
    project: bool = True
    max_condition: float = MAX_CONDITION
    controller_radius: float = 0.99
    nyquist_zero: bool = False
    anti_windup: bool = True
    bumpless_start: bool = True
    cautious_rate_mm_s: float = 10.0
    cautious_travel_mm: float = 5.0
    preview: bool = True
    preview_authority: float = 0.5
    preview_max_accel_mm_s2: float = 3000.0
    friction_compensation: bool | None = None
    friction_coulomb_n: tuple[float, float] | None = None
    friction_area_mm2: float | None = None
    friction_time_constant_s: float | None = None
    friction_band_mm: float = 0.1
    friction_max_kpa: float | None = None
    friction_slew_kpa_s: float = 1000.0
    friction_ramp_kpa_s: float = 0.0
    friction_prior_fraction: float = FRICTION_PRIOR_FRACTION
    Ac: np.ndarray = field(init=False)
    Ao: np.ndarray = field(init=False)
    Am: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        limits = _limits(self.limits_kpa)
        ts, gain_scale = self._check_timing()
        nyquist_zero = bool(self.nyquist_zero)
        integral = bool(self.integral)
        delay = self._check_delay()
        bandwidth, damping, poles, observer_poles = self._check_design(ts, delay)
        Ac, Ao, Am = _closed_loop(poles, observer_poles)
        na, nb = K.degrees(nyquist_zero, delay, integral)
        if len(Am) > na + nb:
            raise ValueError(
                f"poles plus observer_poles number {len(Am) - 1}; this model (integral={integral}, "
                f"delay_samples={delay}, nyquist_zero={nyquist_zero}) allows at most {na + nb - 1}"
            )
        a1_0, b2_0, bal0, (a1_lo, a1_hi), (b2_lo, b2_hi), (b_lo, b_hi), project = self._check_estimates(
            limits, gain_scale
        )
        band = self._check_robust_band()
        stuck_speed = _finite("stuck_speed_mm_s", self.stuck_speed_mm_s)
        if stuck_speed < 0:
            raise ValueError(f"stuck_speed_mm_s must be >= 0 (mm/s), got {self.stuck_speed_mm_s!r}")
        forgetting = _check_forgetting(self.forgetting)
        cov0: npt.ArrayLike
        if self.covariance0 is None:
            s = gain_scale
            cov0 = (0.5**2, (0.05 * s) ** 2, (10.0 * s) ** 2)  # per parameter: y' ~ 0.1 mm vs u' ~ 100 kPa
        else:
            cov0 = self.covariance0
        cov = _covariance_matrix(3, cov0)
        max_trace = _check_max_trace(3, self.max_trace)
        dead_zone = _check_dead_zone(self.dead_zone_mm)
        max_condition = float(self.max_condition)
        if not max_condition > 0:
            raise ValueError(f"max_condition must be > 0, got {self.max_condition!r}")
        radius = _finite("controller_radius", self.controller_radius)
        if not 0 < radius <= 1:
            raise ValueError(f"controller_radius must be in (0, 1], got {self.controller_radius!r}")
        rate = _finite("cautious_rate_mm_s", self.cautious_rate_mm_s)
        if rate < 0:
            raise ValueError(f"cautious_rate_mm_s must be >= 0 (mm/s; 0 = off), got {self.cautious_rate_mm_s!r}")
        travel = _finite("cautious_travel_mm", self.cautious_travel_mm)
        if travel < 0:
            raise ValueError(f"cautious_travel_mm must be >= 0 (mm), got {self.cautious_travel_mm!r}")
        if self.preview and len(Ao) + 2 + delay > K.W:
            raise ValueError(
                f"preview with {len(Ao) - 1} observer poles and delay_samples={delay}: at most {K.W - 3 - delay} "
                "observer poles (the jumps' history is W samples)"
            )
        authority = _finite("preview_authority", self.preview_authority)
        if not 0 <= authority <= 1:
            raise ValueError(f"preview_authority must be in [0, 1] (0 = no limit), got {self.preview_authority!r}")
        amax = _finite("preview_max_accel_mm_s2", self.preview_max_accel_mm_s2)
        if amax < 0:
            raise ValueError(f"preview_max_accel_mm_s2 must be >= 0 (mm/s^2; 0 = no bound), got {amax!r}")
        checked = dict(
            poles=poles,
            sample_time_s=ts,
            bandwidth_rad_s=bandwidth,
            damping=damping,
            observer_poles=observer_poles,
            delay_samples=delay,
            integral=integral,
            setpoint_filter=bool(self.setpoint_filter),
            robust_band=band,
            stuck_speed_mm_s=stuck_speed,
            limits_kpa=limits,
            a1_0=a1_0,
            b2_0=b2_0,
            balance0_kpa=bal0,
            covariance0=_read_only(cov),
            forgetting=forgetting,
            directional=bool(self.directional),
            max_trace=max_trace,
            dead_zone_mm=dead_zone,
            a1_bounds=(a1_lo, a1_hi),
            b2_bounds=(b2_lo, b2_hi),
            balance_bounds_kpa=(b_lo, b_hi),
            project=project,
            max_condition=max_condition,
            controller_radius=radius,
            nyquist_zero=nyquist_zero,
            anti_windup=bool(self.anti_windup),
            bumpless_start=bool(self.bumpless_start),
            cautious_rate_mm_s=rate,
            cautious_travel_mm=travel,
            preview=bool(self.preview),
            preview_authority=authority,
            preview_max_accel_mm_s2=amax,
            **self._check_friction(limits),
            Ac=_read_only(Ac),
            Ao=_read_only(Ao),
            Am=_read_only(Am),
        )
        for name, value in checked.items():
            object.__setattr__(self, name, value)  # frozen: set once, here

    def _check_friction(self, limits: tuple[float, float]) -> dict[str, Any]:
        """The friction compensation's settings (issue 22, `pneutune.control.friction_comp`), defaults resolved."""
        prior = self.friction_coulomb_n
        coulomb: tuple[float, float] | None = None
        if prior is not None:
            try:
                up, down = (float(v) for v in prior)
            except (TypeError, ValueError):
                raise ValueError(f"friction_coulomb_n must be a pair (up, down) in N, got {prior!r}") from None
            if not (math.isfinite(up) and math.isfinite(down) and up >= 0 and down >= 0):
                raise ValueError(f"friction_coulomb_n must be finite and >= 0 (N), got {prior!r}")
            coulomb = (up, down)
        area_given = self.friction_area_mm2
        area = PAPER_AREA_MM2 if area_given is None else _finite("friction_area_mm2", area_given)
        if not area > 0:
            raise ValueError(f"friction_area_mm2 must be > 0 (mm^2), got {self.friction_area_mm2!r}")
        if self.friction_time_constant_s is None:  # a session's fit is trusted; from no knowledge it is learnt
            tau = 0.0 if coulomb is not None else FRICTION_TIME_CONSTANT_S
        else:
            tau = _finite("friction_time_constant_s", self.friction_time_constant_s)
        if tau < 0:
            raise ValueError(f"friction_time_constant_s must be >= 0 (s; 0 = no adaptation), got {tau!r}")
        band = _finite("friction_band_mm", self.friction_band_mm)
        if band < 0:
            raise ValueError(f"friction_band_mm must be >= 0 (mm), got {band!r}")
        half_span = 0.5 * (limits[1] - limits[0])
        cmax = (
            FRICTION_MAX_FRACTION * half_span
            if self.friction_max_kpa is None
            else _finite("friction_max_kpa", self.friction_max_kpa)
        )
        if cmax < 0:
            raise ValueError(f"friction_max_kpa must be >= 0 (kPa), got {self.friction_max_kpa!r}")
        slew = _finite("friction_slew_kpa_s", self.friction_slew_kpa_s)
        if not slew > 0:
            raise ValueError(f"friction_slew_kpa_s must be > 0 (kPa/s), got {slew!r}")
        ramp = _finite("friction_ramp_kpa_s", self.friction_ramp_kpa_s)
        if ramp < 0:
            raise ValueError(f"friction_ramp_kpa_s must be >= 0 (kPa/s; 0 = none), got {ramp!r}")
        fraction = _finite("friction_prior_fraction", self.friction_prior_fraction)
        if not 0 <= fraction <= 1:
            raise ValueError(f"friction_prior_fraction must be in [0, 1], got {self.friction_prior_fraction!r}")
        return dict(
            # None: on exactly when a prior is given (a session's fit); no prior, no compensation
            friction_compensation=(coulomb is not None)
            if self.friction_compensation is None
            else bool(self.friction_compensation),
            friction_coulomb_n=coulomb,
            friction_area_mm2=area,
            friction_time_constant_s=tau,
            friction_band_mm=band,
            friction_max_kpa=cmax,
            friction_slew_kpa_s=slew,
            friction_ramp_kpa_s=ramp,
            friction_prior_fraction=fraction,
        )

    def _check_timing(self) -> tuple[float, float]:
        """The sample time (s) and the scale of b2's prior with it."""
        ts = DEFAULT_SAMPLE_TIME_S if self.sample_time_s is None else _finite("sample_time_s", self.sample_time_s)
        if not ts > 0:
            raise ValueError(f"sample_time_s must be > 0 (s), got {self.sample_time_s!r}")
        # the paper's b2 (eq. 6) grows with Ts^2 (physics notes): priors and their spread follow
        gain_scale = (ts / DEFAULT_SAMPLE_TIME_S) ** 2
        return ts, gain_scale

    def _check_delay(self) -> int:
        """The dead time in whole samples, 0..MAX_DELAY."""
        delay = self.delay_samples
        if isinstance(delay, bool) or not isinstance(delay, (int, np.integer)) or not 0 <= delay <= K.MAX_DELAY:
            raise ValueError(f"delay_samples must be an integer 0..{K.MAX_DELAY}, got {delay!r}")
        delay = int(delay)
        return delay

    def _check_design(self, ts: float, delay: int) -> tuple[float, float, tuple[complex, ...], tuple[complex, ...]]:
        """Bandwidth, damping, the closed-loop poles and the observer poles (defaults resolved)."""
        if self.bandwidth_rad_s is None:
            bandwidth = DEFAULT_BANDWIDTH_RAD_S * math.sqrt(2.0 / (2.0 + delay))
        else:
            bandwidth = _finite("bandwidth_rad_s", self.bandwidth_rad_s)
        damping = DEFAULT_DAMPING + 0.3 * delay if self.damping is None else _finite("damping", self.damping)
        if self.poles is None:
            wn = bandwidth
            zeta = damping
            if not wn > 0:
                raise ValueError(f"bandwidth_rad_s must be > 0, got {self.bandwidth_rad_s!r}")
            if not zeta > 0:
                raise ValueError(f"damping must be > 0, got {self.damping!r}")
            poles = _poles_from_bandwidth(wn, zeta, ts)
        else:
            poles = tuple(complex(p) for p in self.poles)
        if self.observer_poles is None:
            try:
                taus = tuple(_finite("observer_time_constants_s", t) for t in self.observer_time_constants_s)
            except TypeError:
                raise ValueError(
                    f"observer_time_constants_s must be a sequence of times (s), got {self.observer_time_constants_s!r}"
                ) from None
            if any(t <= 0 for t in taus):
                raise ValueError(f"observer_time_constants_s must be > 0 (s), got {self.observer_time_constants_s!r}")
            observer_poles = tuple(complex(math.exp(-ts / t)) for t in taus)
        else:
            observer_poles = tuple(complex(p) for p in self.observer_poles)
        return bandwidth, damping, poles, observer_poles

    def _check_estimates(
        self, limits: tuple[float, float], gain_scale: float
    ) -> tuple[float, float, float, tuple[float, float], tuple[float, float], tuple[float, float], bool]:
        """The RLS start (a1_0, b2_0, balance0_kpa), the projection bounds and whether they hold the start."""
        a1_0 = _finite("a1_0", self.a1_0)
        b2_0 = 0.03 * gain_scale if self.b2_0 is None else _finite("b2_0", self.b2_0)
        if b2_0 <= 0:
            raise ValueError(f"b2_0 must be > 0 (mm per kPa per sample^2), got {self.b2_0!r}")
        lo_u, hi_u = limits
        bal0 = 0.5 * (lo_u + hi_u) if self.balance0_kpa is None else _finite("balance0_kpa", self.balance0_kpa)
        a1_lo, a1_hi = _pair("a1_bounds", self.a1_bounds)
        b2_lo, b2_hi = _pair("b2_bounds", self.b2_bounds)
        if b2_lo <= 0:
            raise ValueError(f"b2_bounds must be positive (the sign of the gain is known), got {self.b2_bounds!r}")
        bb = self.balance_bounds_kpa
        b_lo, b_hi = limits if bb is None else _pair("balance_bounds_kpa", bb)
        project = bool(self.project)
        if project and not (a1_lo <= a1_0 <= a1_hi and b2_lo <= b2_0 <= b2_hi and b_lo <= bal0 <= b_hi):
            raise ValueError("the initial estimates a1_0, b2_0, balance0_kpa lie outside their bounds")
        return a1_0, b2_0, bal0, (a1_lo, a1_hi), (b2_lo, b2_hi), (b_lo, b_hi), project

    def _check_robust_band(self) -> tuple[float, float] | None:
        """The gain band the design must stay stable over, or None."""
        band = None
        if self.robust_band is not None:
            band = _pair("robust_band", self.robust_band)
            if not (0 < band[0] <= 1.0 <= band[1] and math.isfinite(band[1])):
                raise ValueError(f"robust_band must satisfy 0 < lo <= 1 <= hi < inf, got {self.robust_band!r}")
        return band


def friction_array(cfg: SelfTuningConfig) -> FloatArray:
    """The friction compensation's kernel array (`friction_comp`, settings set, state reset) for a config."""
    fr = np.zeros(FR.N_FR)
    ts = cast(float, cfg.sample_time_s)
    fr[FR.FR_ON] = 1.0 if cfg.friction_compensation else 0.0
    if cfg.friction_coulomb_n is not None:  # N over mm^2 is MPa: x 1000 for kPa of u' (force = A1 u', eqs. 1-3)
        area = cast(float, cfg.friction_area_mm2)
        k = cfg.friction_prior_fraction * 1e3
        fr[FR.FR_C_UP0] = cfg.friction_coulomb_n[0] / area * k
        fr[FR.FR_C_DN0] = cfg.friction_coulomb_n[1] / area * k
    cmax = cast(float, cfg.friction_max_kpa)
    fr[FR.FR_C_UP0] = min(fr[FR.FR_C_UP0], cmax)
    fr[FR.FR_C_DN0] = min(fr[FR.FR_C_DN0], cmax)
    tau = cast(float, cfg.friction_time_constant_s)  # resolved by the config: never None
    fr[FR.FR_RATE] = 0.0 if tau == 0 else min(1.0, ts / tau)
    fr[FR.FR_BAND] = cfg.friction_band_mm
    fr[FR.FR_GATE] = cfg.stuck_speed_mm_s * ts  # mm per sample: the stuck gate's speed
    fr[FR.FR_MAX] = cmax
    fr[FR.FR_SLEW] = cfg.friction_slew_kpa_s * ts
    fr[FR.FR_RAMP] = cfg.friction_ramp_kpa_s * ts
    FR.friction_reset(fr)
    return fr


#: The paper's algorithm as published (Section III-C) with the safeguards of the first release:
#: its poles, no observer, error feedback (no T), no integrator, directional forgetting, b2_0 = 0.03.
PAPER_SETTINGS = dict(
    poles=PAPER_POLES,
    observer_poles=(),
    integral=False,
    setpoint_filter=False,
    directional=True,
    robust_band=None,
    stuck_speed_mm_s=0.0,
    b2_0=0.03,
    bumpless_start=False,
    cautious_rate_mm_s=0.0,
    preview=False,
)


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
       form of the module docstring, plus the balance estimate, clipped to the limits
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
    preview").  `SelfTuningController.paper` is the paper's algorithm as published.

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
        ``cautious_travel_mm`` (default 5 mm) and met the reference given, or has travelled three times
        as far (small moves before large ones, on data it has identified on the way).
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
        dcfg[K.D_AUTHORITY] = cfg.preview_authority
        ts = cast(float, cfg.sample_time_s)
        dcfg[K.D_AMAX] = cfg.preview_max_accel_mm_s2 * ts * ts  # mm per sample^2
        #: samples of reference ahead the law uses (the loop's `preview` call): 2 + d with the preview, else 0
        self.preview_samples = 2 + cfg.delay_samples if cfg.preview else 0
        self._ahead = math.nan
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
        self.reset()

    @classmethod
    def paper(cls, poles: tuple[complex, ...] = PAPER_POLES, **kwargs: Any) -> SelfTuningController:
        """The paper's self-tuner as published (Section III-C): its poles 0.4 +- 0.1i, no observer,
        error feedback, no integrator (`PAPER_SETTINGS`); keyword arguments override."""
        return cls(**{**PAPER_SETTINGS, **kwargs, "poles": poles})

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
        self._poly[K.P_F] = self._F0
        self._poly[K.P_G] = self._G0
        self._ahead = math.nan
        FR.friction_reset(self._fr)

    def start(self, measurement: Any) -> None:
        """The loop's first measurement, before the first `step` (the `pneutune.loop.Controller` extension).

        With ``bumpless_start``: the histories start at the measured position (at rest there), and the
        balance in use is the u' the chambers hold now, p1 - p2 / rod gain (eqs. 1-3: the set-points of
        u' give p1 - p2 / 1.1 = u'), so the first command holds the load where it is; the estimator's
        d = -b2 Bp (eq. 12) starts there too.  Vented chambers (p1 and p2 below `VENTED_KPA`: no
        pressure information) or a non-finite reading keep the initial balance.  Without
        ``bumpless_start``, or after the first step, nothing happens.
        """
        if not self.config.bumpless_start or self._hist[K.H_K] != 0.0:
            return
        y = float(getattr(measurement, "position_mm", math.nan))
        if not math.isfinite(y):
            return
        bal = held_balance_kpa(measurement)
        K.str_start(self._hist, self._hh, self._dcfg, y, bal)
        if math.isfinite(bal):
            V = self.rls.kernel_state().V
            b2 = V[K.V_S, 1] * V[K.V_TH, 1]
            V[K.V_TH, 2] = -b2 * self._hist[K.H_BAL] / V[K.V_S, 2]

    def preview(self, reference_ahead_mm: Any) -> None:
        """The reference of the next samples (mm; element i is i + 1 samples ahead), before this sample's
        `step` (the `pneutune.loop.Controller` extension); the law uses element ``preview_samples - 1``."""
        n = self.preview_samples
        if n:
            self._ahead = float(reference_ahead_mm[n - 1])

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
        V, M, rcfg, stats = self.rls.kernel_state()
        return K.str_step(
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

    def mark_gap(self) -> None:
        """Tell the controller a sample passed without a measurement (e.g. an I/O miss on a rig).

        Eq. (11) regresses on consecutive samples: the next 2 + delay_samples steps make no
        estimator update, the one after resumes; estimates, covariance, design and the law's
        memory are kept.  Without it the first step after a gap would regress a two-sample y'
        on the wrong command.
        """
        K.str_gap(self._hist)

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
