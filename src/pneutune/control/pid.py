"""A discrete PID with gravity feed-forward: the baseline a user would pick instead of the self-tuner.

The law (Åström & Hägglund, *Advanced PID Control*, ISA 2006, Ch. 3: the PID with set-point
weighting, a filtered derivative on the measurement, and anti-windup by back-calculation;
its section "Computer implementation" gives the discrete form used here)::

    P(k) = K (b r(k) - y(k))                                   set-point weight b
    D(k) = ad D(k-1) - bd (y(k) - y(k-1)),   ad = Td / (Td + N h),  bd = K Td N / (Td + N h)
    v(k) = P(k) + I(k) + D(k) + Bp                             Bp: the balance, eq. (3)
    u'(k) = sat(v(k))                                          clipped to limits_kpa
    I(k+1) = I(k) + (K h / Ti) (r(k) - y(k)) + (h / Tt) (u'(k) - v(k))

- the derivative acts on the measurement only, D(s) = -K Td s / (1 + s Td / N) y(s), so a
  reference step gives no derivative kick; it is discretised by the backward difference
  (stable for every Td >= 0: 0 <= ad < 1);
- the integral is the forward-difference sum of K h / Ti times the error;
- **anti-windup by back-calculation** (Åström & Hägglund 2006, Ch. 3, "Integrator windup"):
  while the command saturates, the integral is driven by (u' - v) / Tt towards the value
  at which the law would just ask for the limit, with the tracking time constant Tt
  (their rule of thumb Tt = sqrt(Ti Td); for a PI, Td = 0, Tt = Ti, the top of their range
  Td < Tt < Ti).  Unsaturated, u' = v and the law is the plain PID.

**Gravity feed-forward.**  Bp (the balance pressure M g / A1 in kPa) is added to the law's
output as the paper adds it to its controllers' (eq. 3): the integral then only has to
remove the error of Bp, not the whole weight, and starts from 0 at rest.

`PIDController.from_model` tunes it from an identified integrating model of eq. (7) by
Skogestad's SIMC rule for an integrating process with lag (`simc_gains`' docstring states
the rule and the choices).
"""

from __future__ import annotations

import math
from typing import Any, Protocol

from pneutune.control.fixed import _check_step, _finite, _limits

#: Derivative filter N (the derivative's gain at high frequency is N times K): Åström &
#: Hägglund (2006, Ch. 3) give N typically 8-20; 10 is their usual choice.
DEFAULT_DERIVATIVE_FILTER_N = 10.0
#: SIMC closed-loop time constant tauc as a multiple of the effective delay theta:
#: 2, more robust than Skogestad's "tight" tauc = theta (`simc_gains` says why).
DEFAULT_TAUC_PER_DELAY = 2.0
#: Reference-step overshoot (%) `PIDController.from_model` tunes the set-point weight for:
#: the self-tuner's acceptance bound of issue 9 (worst overshoot <= 10 %), so both meet one spec.
DEFAULT_MAX_OVERSHOOT_PCT = 10.0


class IntegratingPlantModel(Protocol):
    """What the SIMC tuning reads of an identified eq. (7) model (`pneutune.ident.IntegratingModel` has it)."""

    @property
    def a1(self) -> float: ...

    @property
    def b2(self) -> float: ...

    @property
    def balance_kpa(self) -> float: ...


def _positive(name: str, value: float) -> float:
    v = _finite(name, value)
    if not v > 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return v


def _model_numbers(model: IntegratingPlantModel, sample_time_s: float | None) -> tuple[float, float, float]:
    """h (s), a1 and b2 of the model `PIDController.from_model` tunes on, checked (ValueError naming the field)."""
    h = sample_time_s if sample_time_s is not None else getattr(model, "sample_time", None)
    if h is None:
        raise ValueError("sample_time_s is needed: the model does not know its sample time")
    h = _positive("sample_time_s", h)
    a1 = _finite("model.a1", model.a1)
    b2 = _finite("model.b2", model.b2)
    if not -1.0 < a1 < 0.0:
        raise ValueError(f"model.a1 must lie in (-1, 0) (a real lag pole -a1 in (0, 1)), got {model.a1!r}")
    if not b2 > 0:
        raise ValueError(f"model.b2 must be > 0 (mm per kPa per sample^2), got {model.b2!r}")
    return h, a1, b2


class PIDController:
    """Discrete PID with gravity feed-forward, derivative on the measurement, back-calculation anti-windup.

    The law and its sources are in the module docstring.  Same step protocol as the
    paper's controllers: ``step(reference_mm, position_mm) -> u_prime_kpa`` (balance
    included, eq. 3, clipped to ``limits_kpa``) and ``reset()``.  After each step the
    terms are readable: ``proportional_kpa``, ``integral_kpa`` (the value used in that
    step), ``derivative_kpa`` and ``saturated``.

    Parameters
    ----------
    kp:
        Proportional gain K (kPa per mm), > 0.
    ti_s:
        Integral time Ti (s), > 0; ``None`` for no integral action (a PD).
    td_s:
        Derivative time Td (s), >= 0 (0: a PI).
    derivative_filter_n:
        N of the derivative filter, Tf = Td / N (> 0); default 10 (Åström & Hägglund 2006:
        8-20).
    sample_time_s:
        Sample interval h (s) the controller is stepped at, > 0.
    balance_kpa:
        Balance pressure Bp (kPa) added to the command (eq. 3), the gravity feed-forward.
    limits_kpa:
        (lo, hi) command limits on u' (kPa); default the paper's mapping, about +-404.
    setpoint_weight:
        b of the proportional term K (b r - y), >= 0 (Åström & Hägglund 2006, Ch. 3,
        "set-point weighting"); default 1 (error feedback, as the paper's controllers).
        The integral always acts on the full error r - y, so b changes only the reference
        response, never the steady state.
    tracking_time_s:
        Tt of the back-calculation (s), >= sample_time_s (h / Tt <= 1 keeps the tracking
        itself from overshooting); default sqrt(Ti Td), or Ti for a PI, not below h.
    anti_windup:
        False: no back-calculation (the integral winds up while saturated), for comparison.
    """

    def __init__(
        self,
        kp: float,
        ti_s: float | None,
        td_s: float = 0.0,
        *,
        sample_time_s: float,
        derivative_filter_n: float = DEFAULT_DERIVATIVE_FILTER_N,
        balance_kpa: float = 0.0,
        limits_kpa: tuple[float, float] | None = None,
        setpoint_weight: float = 1.0,
        tracking_time_s: float | None = None,
        anti_windup: bool = True,
    ) -> None:
        self.kp = _positive("kp", kp)
        self.ti_s = None if ti_s is None else _positive("ti_s", ti_s)
        self.td_s = _finite("td_s", td_s)
        if self.td_s < 0:
            raise ValueError(f"td_s must be >= 0, got {td_s!r}")
        self.derivative_filter_n = _positive("derivative_filter_n", derivative_filter_n)
        self.sample_time_s = _positive("sample_time_s", sample_time_s)
        self.balance_kpa = _finite("balance_kpa", balance_kpa)
        self.limits_kpa = _limits(limits_kpa)
        self.setpoint_weight = _finite("setpoint_weight", setpoint_weight)
        if self.setpoint_weight < 0:
            raise ValueError(f"setpoint_weight must be >= 0, got {setpoint_weight!r}")
        h = self.sample_time_s
        if tracking_time_s is None:
            if self.ti_s is None:
                tt = h  # no integral: nothing to track, any valid value
            elif self.td_s > 0:
                tt = max(math.sqrt(self.ti_s * self.td_s), h)
            else:
                tt = max(self.ti_s, h)
        else:
            tt = _finite("tracking_time_s", tracking_time_s)
            if not tt >= h:
                raise ValueError(
                    f"tracking_time_s must be >= sample_time_s ({h!r} s) so that h / Tt <= 1, got {tracking_time_s!r}"
                )
        self.tracking_time_s = tt
        self.anti_windup = bool(anti_windup)
        # discrete coefficients (module docstring)
        n, td = self.derivative_filter_n, self.td_s
        self._ad = td / (td + n * h)
        self._bd = self.kp * td * n / (td + n * h)
        self._bi = 0.0 if self.ti_s is None else self.kp * h / self.ti_s
        self._ao = h / tt if (self.anti_windup and self.ti_s is not None) else 0.0
        self.reset()

    @classmethod
    def from_model(
        cls,
        model: IntegratingPlantModel,
        *,
        sample_time_s: float | None = None,
        limits_kpa: tuple[float, float] | None = None,
        closed_loop_time_s: float | None = None,
        delay_s: float | None = None,
        setpoint_weight: float | None = None,
        max_overshoot_pct: float = DEFAULT_MAX_OVERSHOOT_PCT,
        **kwargs: Any,
    ) -> PIDController:
        """SIMC tuning (Skogestad 2003) from an identified integrating model of eq. (7).

        The rule and its choices (the model reduction, the effective delay theta, tauc = 2 theta) are stated in
        `simc_gains`, which computes the gains.

        SIMC's PI-like integral on an integrating process overshoots a reference step by
        about 30 % with b = 1 (the zero of the integral term).  The set-point weight b is
        therefore part of the rule: the largest b in [0, 1] whose step response *on the
        model* (eq. 11, the law unsaturated) overshoots at most ``max_overshoot_pct``
        (default 10 %, the overshoot the self-tuner's acceptance asks for, issue 9), found by
        bisection (the response is affine in b, so its overshoot is convex in b:
        `setpoint_weight_for_overshoot`).  It does not change the disturbance response.

        The balance feed-forward Bp is the model's ``balance_kpa`` (eq. 12, -d / b2).

        Parameters
        ----------
        model:
            Has ``a1``, ``b2``, ``balance_kpa`` and optionally ``sample_time`` (s).
        sample_time_s:
            h (s); default the model's ``sample_time`` (ValueError if neither is known).
        limits_kpa:
            Command limits (kPa), as the constructor.
        closed_loop_time_s:
            tauc (s); default 2 theta (`simc_gains`).
        delay_s:
            theta (s); default h (`simc_gains`).
        setpoint_weight:
            b; default chosen for ``max_overshoot_pct`` as above.
        max_overshoot_pct:
            Overshoot (%) allowed on the model's step response when b is chosen.
        **kwargs:
            Further constructor arguments (``derivative_filter_n``, ``tracking_time_s``,
            ``anti_windup``; ``balance_kpa`` overrides the model's).
        """
        h, a1, b2 = _model_numbers(model, sample_time_s)
        gains = simc_gains(a1, b2, h, closed_loop_time_s=closed_loop_time_s, delay_s=delay_s)
        kwargs.setdefault("balance_kpa", _finite("model.balance_kpa", model.balance_kpa))
        if setpoint_weight is None:
            setpoint_weight = setpoint_weight_for_overshoot(
                a1,
                b2,
                h,
                gains["kp"],
                gains["ti_s"],
                gains["td_s"],
                max_overshoot_pct=max_overshoot_pct,
                derivative_filter_n=kwargs.get("derivative_filter_n", DEFAULT_DERIVATIVE_FILTER_N),
            )
        return cls(
            gains["kp"],
            gains["ti_s"],
            gains["td_s"],
            sample_time_s=h,
            limits_kpa=limits_kpa,
            setpoint_weight=setpoint_weight,
            **kwargs,
        )

    def reset(self) -> None:
        """Clear the integral, the derivative filter and the previous measurement."""
        self._i = 0.0
        self._d = 0.0
        self._y_prev: float | None = None
        self.proportional_kpa = 0.0
        self.integral_kpa = 0.0
        self.derivative_kpa = 0.0
        self.saturated = False

    def step(self, reference_mm: float, position_mm: float) -> float:
        """u' (kPa) for this sample: P + I + D + balance (eq. 3), clipped; then the integral update."""
        r, y = _check_step(reference_mm, position_mm)
        p = self.kp * (self.setpoint_weight * r - y)
        if self._y_prev is None:
            # first sample after reset: no previous measurement, so no derivative; and a bumpless
            # start for b < 1: the integral takes K (1 - b) r(0), so the law starts as K (r - y)
            # and the weight acts on reference changes only (an absolute reference of ~19 mm
            # would otherwise leave K (1 - b) 19 kPa for the integral to find)
            dy = 0.0
            self._i = self.kp * (1.0 - self.setpoint_weight) * r
        else:
            dy = y - self._y_prev
        self._d = self._ad * self._d - self._bd * dy
        v = p + self._i + self._d + self.balance_kpa
        lo, hi = self.limits_kpa
        u = min(hi, max(lo, v))
        self.proportional_kpa, self.integral_kpa, self.derivative_kpa = p, self._i, self._d
        self.saturated = u != v
        self._i += self._bi * (r - y) + self._ao * (u - v)
        self._y_prev = y
        return u


def simc_gains(
    a1: float, b2: float, sample_time_s: float, *, closed_loop_time_s: float | None = None, delay_s: float | None = None
) -> dict[str, float]:
    """The SIMC numbers of `PIDController.from_model` for a1, b2 at sample time h.

    The model: A = (1 - z^-1)(1 + a1 z^-1), B = b2 z^-2 (mm per kPa per sample^2), with
    0 < -a1 < 1 (`pneutune.ident.IntegratingModel`).  Its continuous equivalent is an
    integrator with a lag and a delay, g(s) = k' e^(-theta s) / (s (tau s + 1)):

    - tau = -h / ln(-a1) (s): the discrete pole -a1 = e^(-h / tau);
    - k' = b2 / ((1 + a1) h) (mm/s per kPa): the steady velocity per kPa, B(1) / A'(1) / h
      with A' = 1 + a1 z^-1;
    - theta = h by default: sampled with a zero-order hold, g with theta = h/2 has the
      step response of b2 z^-2 / A (its late asymptote matches: B = b2 z^-2 carries half
      a sample of delay beyond b1 z^-1 + b2 z^-2), and Skogestad adds h/2 for the
      controller's own hold in a digital implementation (his half rule, Sec. 3: the
      effective delay includes h/2 for a digital implementation with sample time h).

    The rule (Skogestad, "Simple analytic rules for model reduction and PID controller
    tuning", J. Process Control 13 (2003) 291-309, Table 1, integrating process with
    lag; series form c(s) = Kc (1 + 1/(tauI s)) (1 + tauD s))::

        Kc = 1 / (k' (tauc + theta)),   tauI = 4 (tauc + theta),   tauD = tau

    with **tauc = 2 theta** (`DEFAULT_TAUC_PER_DELAY`), converted to this class's ideal
    (parallel) form (Skogestad 2003, the series-to-ideal conversion)::

        K = Kc (1 + tauD / tauI),   Ti = tauI + tauD,   Td = tauI tauD / (tauI + tauD)

    Why tauc = 2 theta and not Skogestad's "tight" tauc = theta: the model does not see
    all of the plant.  It misses the regulators' ~20 ms lag (at h = 20 ms its theta = h
    is too short: with tauc = theta the twin's loop is unstable there), and on a seal
    with stiction the fit of stick-slip data gives a b2 about 4x below the sliding gain
    (lip-seal twin: 0.020 against ~0.08 from A1/M, physics notes): with tauc = theta
    that loop is unstable on a +-15 mm square wave.  With tauc = 2 theta (half the gain,
    twice the integral time) both stay stable; on the nominal Airpel twin it costs ~10 %
    of RMS error on a +-5 mm square wave (2.75 against 2.50 mm).

    Returns ``tau_s``, ``k_mm_s_per_kpa`` (k'), ``theta_s``, ``tauc_s``, the series form
    ``kc``, ``taui_s``, ``taud_s`` and the ideal form ``kp`` (kPa/mm), ``ti_s``, ``td_s``.
    """
    h = _positive("sample_time_s", sample_time_s)
    a1 = _finite("a1", a1)
    b2 = _finite("b2", b2)
    if not -1.0 < a1 < 0.0:
        raise ValueError(f"a1 must lie in (-1, 0) (a real lag pole -a1 in (0, 1)), got {a1!r}")
    if not b2 > 0:
        raise ValueError(f"b2 must be > 0 (mm per kPa per sample^2), got {b2!r}")
    tau = -h / math.log(-a1)
    k = b2 / ((1.0 + a1) * h)
    theta = h if delay_s is None else _positive("delay_s", delay_s)
    tauc = (
        DEFAULT_TAUC_PER_DELAY * theta
        if closed_loop_time_s is None
        else _positive("closed_loop_time_s", closed_loop_time_s)
    )
    kc = 1.0 / (k * (tauc + theta))
    taui = 4.0 * (tauc + theta)
    taud = tau
    return {
        "tau_s": tau,
        "k_mm_s_per_kpa": k,
        "theta_s": theta,
        "tauc_s": tauc,
        "kc": kc,
        "taui_s": taui,
        "taud_s": taud,
        "kp": kc * (1.0 + taud / taui),
        "ti_s": taui + taud,
        "td_s": taui * taud / (taui + taud),
    }


def model_step_response(
    a1: float, b2: float, controller: PIDController, n_samples: int, *, lead_samples: int = 5
) -> list[float]:
    """Position (mm) of the model of eq. (11) under `controller` for a unit (1 mm) reference step.

    The model without its balance: y'(t) = -a1 y'(t-1) + b2 u(t-2), at rest at 0 with r = 0
    for `lead_samples` samples, then r = 1 for `n_samples`; `controller` is reset first and
    should have wide limits (the law unsaturated) and no balance.  Returns the positions
    after the step (n_samples values).
    """
    controller.reset()
    y, dy, u1, u2 = 0.0, 0.0, 0.0, 0.0  # y(t), y'(t), u(t-1), u(t-2)
    out = []
    for t in range(lead_samples + n_samples):
        r = 0.0 if t < lead_samples else 1.0
        if t >= lead_samples:
            out.append(y)
        u = controller.step(r, y)
        u2, u1 = u1, u
        dy = -a1 * dy + b2 * u2
        y += dy
    return out


def setpoint_weight_for_overshoot(
    a1: float,
    b2: float,
    sample_time_s: float,
    kp: float,
    ti_s: float | None,
    td_s: float,
    *,
    max_overshoot_pct: float = DEFAULT_MAX_OVERSHOOT_PCT,
    derivative_filter_n: float = DEFAULT_DERIVATIVE_FILTER_N,
) -> float:
    """The largest set-point weight b in [0, 1] whose model step response overshoots <= max_overshoot_pct.

    The PID (kp, ti_s, td_s, derivative_filter_n) runs unsaturated on the model of eq. (11)
    (`model_step_response`) for 10 (Ti + Td) / h + 50 samples (at most 20000).  The
    response is affine in b, so its overshoot is convex in b and bisection (to 1e-4) finds
    the edge.  Returns 1.0 if b = 1 meets the bound, 0.0 if b = 0 does not.
    """
    limit = _finite("max_overshoot_pct", max_overshoot_pct)
    if limit < 0:
        raise ValueError(f"max_overshoot_pct must be >= 0, got {max_overshoot_pct!r}")
    h = _positive("sample_time_s", sample_time_s)
    n = min(20000, int(math.ceil(10.0 * ((ti_s or 0.0) + td_s) / h)) + 50)
    wide = (-1e300, 1e300)

    def overshoot(b: float) -> float:
        pid = PIDController(
            kp, ti_s, td_s, sample_time_s=h, derivative_filter_n=derivative_filter_n, limits_kpa=wide, setpoint_weight=b
        )
        return 100.0 * (max(model_step_response(a1, b2, pid, n)) - 1.0)

    if overshoot(1.0) <= limit:
        return 1.0
    if overshoot(0.0) > limit:
        return 0.0
    lo, hi = 0.0, 1.0
    while hi - lo > 1e-4:
        mid = 0.5 * (lo + hi)
        if overshoot(mid) <= limit:
            lo = mid
        else:
            hi = mid
    return lo
