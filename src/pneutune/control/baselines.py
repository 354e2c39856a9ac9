"""Fixed controllers designed once on an identified model: the baselines a user would pick instead of the self-tuner.

The industrial pattern "identify once, then fixed gains": a commissioning experiment gives
the integrating model of eq. (7) with its balance (eq. 12, Bp = -d / b2), and a fixed
controller is designed on it.  `fixed_controller` holds the two documented designs; the
commissioning run itself (the twin under P control) lives in
`pneutune.factory.commission_fixed` (this room does not run the rig).

- ``"pid"``: `PIDController.from_model`, SIMC for an integrating process with lag
  (Skogestad 2003), theta = h, tauc = 2 theta, set-point weight for <= 10 % model overshoot;
- ``"pole-placement"``: `PolePlacementController.from_model` with the paper's poles
  0.4 +- 0.1i (Section III-B) and an observer pole at 0.7 (`FIXED_POLES`,
  `FIXED_OBSERVER_POLES`), both at the reference sample time `POLES_SAMPLE_TIME_S`.

Poles that scale with the sample time.  The paper gives z-plane poles for its own sample
interval; the twin reproduces its identified b2 at h0 = 36.5 ms (`POLES_SAMPLE_TIME_S`,
docs/rig.md).  A plant sampled at another h gets the same continuous-time poles,
z = exp(ln(z0) h / h0) (`scaled_poles`): identical at h0; at h = 20 ms the z-plane poles
as published ask for a ~1.8x faster loop and overshoot ~35-46 % on the twin (+-5 mm),
the scaled ones ~10 %.

Why the observer pole.  With the observer at the origin (the paper's design) F = 1 +
0.95 z^-1 on the nominal model: the controller pole at -0.95 rings the command at the
Nyquist frequency (RMS sample-to-sample change ~74 kPa on a +-5 mm square wave on the
twin), and the loop is unstable with one extra sample of delay (closed-loop |z| = 1.30) or
with a1 a little below -0.80 (physics notes).  Moving the observer pole to 0.7 keeps the
closed-loop poles the paper asked for and puts F's root at about -0.25: on the nominal
identified model the loop stays stable (largest |z| <= 0.89) over a1 +- 0.1 and b2 x0.5 to
x2, and with one extra sample of delay on the nominal model (|z| = 0.82); on the twin
(+-5 mm square wave) ringing drops to ~14 kPa and the overshoot from ~20 % up / ~47 % down
to ~3 % / ~6 %, for an RMS error ~8 % larger.  Observer poles 0.5-0.7 were tried (the
issue's "settings that helped"); 0.7 is the most robust of them with one sample of delay.
"""

from __future__ import annotations

import cmath
from collections.abc import Iterable
from typing import Any, Protocol

from pneutune.control.fixed import PAPER_POLES, PolePlacementController, PolynomialModel, _finite
from pneutune.control.pid import IntegratingPlantModel, PIDController

#: Closed-loop poles of the fixed pole-placement baseline at `POLES_SAMPLE_TIME_S`: the paper's (Section III-B).
FIXED_POLES = PAPER_POLES
#: Observer pole(s) of the fixed pole-placement baseline at `POLES_SAMPLE_TIME_S` (module docstring: why 0.7).
FIXED_OBSERVER_POLES = (0.7,)
#: Sample interval (s) at which FIXED_POLES and FIXED_OBSERVER_POLES are meant: the twin's
#: Ts calibrated to the paper's b2 = 0.0591 (`RigParams.sample_time`, docs/rig.md).
POLES_SAMPLE_TIME_S = 0.0365
#: The kinds `fixed_controller` designs.
FIXED_KINDS = ("pid", "pole-placement")


def scaled_poles(
    poles: Iterable[complex], sample_time_s: float, reference_sample_time_s: float = POLES_SAMPLE_TIME_S
) -> tuple[complex | float, ...]:
    """z-plane `poles` meant at `reference_sample_time_s`, moved to `sample_time_s` at the same s-plane place.

    z = exp(ln(z0) h / h0) (the map z = exp(s h) both ways); a pole at the origin stays
    there; a negative real pole (no s-plane equivalent) is a ValueError.  Real poles come
    back as floats, complex ones as complex (conjugate pairs stay pairs).
    """
    h = _finite("sample_time_s", sample_time_s)
    h0 = _finite("reference_sample_time_s", reference_sample_time_s)
    if not (h > 0 and h0 > 0):
        raise ValueError(
            f"sample times must be > 0, got sample_time_s={sample_time_s!r}, "
            f"reference_sample_time_s={reference_sample_time_s!r}"
        )
    out = []
    for p in poles:
        z0 = complex(p)
        if z0.imag == 0 and z0.real < 0:
            raise ValueError(f"poles: the negative real pole {p!r} has no continuous-time equivalent to scale")
        out.append(0j if z0 == 0 else cmath.exp(cmath.log(z0) * (h / h0)))
    return tuple(z if z.imag != 0 else z.real for z in out)


class IdentifiedModel(IntegratingPlantModel, PolynomialModel, Protocol):
    """An identified eq. (7) model with its polynomials (`pneutune.ident.IntegratingModel`)."""


def fixed_controller(
    model: IdentifiedModel,
    kind: str = "pid",
    *,
    sample_time_s: float | None = None,
    limits_kpa: tuple[float, float] | None = None,
    poles: Iterable[complex] | None = None,
    observer_poles: Iterable[complex] | None = None,
    **kwargs: Any,
) -> PIDController | PolePlacementController:
    """The fixed baseline of `kind` designed on `model` (an identified `IntegratingModel`).

    Both take their balance feed-forward from the model's ``balance_kpa`` (eq. 12): the
    one-time balance calibration.

    Parameters
    ----------
    model:
        Has ``a1``, ``b2``, ``balance_kpa`` (and ``A``, ``B``, ``sample_time`` as
        `IntegratingModel`).
    kind:
        ``"pid"`` or ``"pole-placement"`` (ValueError otherwise).
    sample_time_s:
        The plant's sample interval (s): the PID's h and where the default poles are
        placed; default the model's ``sample_time``.
    limits_kpa:
        Command limits on u' (kPa), e.g. ``ValveMap.for_rig(params, choked=False).limits_kpa``.
    poles, observer_poles:
        The pole-placement design in the z-plane at the plant's sample time; default
        `FIXED_POLES` and `FIXED_OBSERVER_POLES` moved by `scaled_poles` from
        `POLES_SAMPLE_TIME_S` to ``sample_time_s`` (or the model's).  Ignored for the PID.
    **kwargs:
        Further arguments of `PIDController.from_model` or `PolePlacementController`.
    """
    if kind == "pid":
        return PIDController.from_model(model, sample_time_s=sample_time_s, limits_kpa=limits_kpa, **kwargs)
    if kind == "pole-placement":
        if poles is None or observer_poles is None:
            h = sample_time_s if sample_time_s is not None else getattr(model, "sample_time", None)
            if h is None:
                raise ValueError(
                    "sample_time_s is needed to place the default poles: the model does not know its sample time"
                )
            poles = scaled_poles(FIXED_POLES, h) if poles is None else poles
            observer_poles = scaled_poles(FIXED_OBSERVER_POLES, h) if observer_poles is None else observer_poles
        return PolePlacementController.from_model(
            model, poles, observer_poles=observer_poles, limits_kpa=limits_kpa, **kwargs
        )
    raise ValueError(f"kind must be one of {', '.join(FIXED_KINDS)}, got {kind!r}")
