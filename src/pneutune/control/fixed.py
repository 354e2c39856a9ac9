"""The paper's fixed controllers: proportional (Fig. 4) and pole placement (Fig. 6), and what every controller shares.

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
from collections.abc import Iterable
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from pneutune._typing import FloatArray
from pneutune.control.polynomials import (
    MAX_CONDITION,
    as_poly,
    is_schur_stable,
    poly_from_roots,
    polymul,
    solve_diophantine,
)
from pneutune.control.valves import ValveMap

#: The paper's closed-loop poles (Section III-B): 0.4 +- 0.1i.
PAPER_POLES = (0.4 + 0.1j, 0.4 - 0.1j)
#: The paper's proportional gain (Fig. 5: "the smallest steady-state error and fastest response"), kPa/mm.
PAPER_KP = 2.5
#: The paper's identified model, eqs. (5)-(6): A = 1 - 1.75 z^-1 + 0.75 z^-2 = (1 - z^-1)(1 - 0.75 z^-1),
#: B = 0.0591 z^-2: a1 and b2 (mm/kPa/sample^2) of eq. (11).
PAPER_A1, PAPER_B2 = -0.75, 0.0591
#: Default command limits (kPa): the paper's mapping with Peq = 202 kPa and a 7 bar supply, about +-404.
DEFAULT_LIMITS_KPA = ValveMap(p_eq_kpa=202.0, supply_kpa=700.0).limits_kpa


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
