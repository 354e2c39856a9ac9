"""Batch least-squares identification of the paper's integrating model, eqs. (4)-(7), (11).

Model (7) with the balance folded in, eq. (11):

    y'(t) = -a1 y'(t-1) + b2 u'(t-2) + d,      y'(t) = y(t) - y(t-1)  (9),   d = -b2 Bp  (12)

so A(z^-1) = (1 - z^-1)(1 + a1 z^-1) and B(z^-1) = b2 z^-2 as in eqs. (5)-(6).

On a sealed cylinder the seal holds the load still for whole stretches of a square wave while the command moves
(stick-slip): eq. (11) has no term for that, and a fit over those samples takes "command changes, no motion" for a
small gain.  `fit_sliding_model` fits eq. (11) with the seal's Coulomb friction as a term (Karnopp's sliding
branch, F = Fc sign(v): Armstrong-Helouvry, Dupont & Canudas de Wit 1994, Sec. 2) on the samples where the load
slides only (`sliding_rows`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from pneutune._typing import FloatArray

#: Fewest usable regression rows for a 3-parameter fit to mean anything.
MIN_ROWS = 20


@dataclass(frozen=True)
class IntegratingModel:
    """The identified plant y = B/A u (eq. 4) with the balance: A = (1 - z^-1)(1 + a1 z^-1), B = b2 z^-2."""

    a1: float  #: real pole of the velocity dynamics is at -a1 (dimensionless)
    b2: float  #: gain (mm per kPa per sample^2)
    d: float  #: offset of eq. (11) (mm per sample), d = -b2 * balance
    balance_kpa: float  #: balance pressure Bp (kPa), eq. (12)
    residual_std: float  #: standard deviation of the eq. (11) residual (mm per sample)
    sample_time: float | None = None  #: sample interval (s) of the data, when known
    coulomb_kpa: float = 0.0  #: the seal's Coulomb friction in u' units (kPa), fitted by `fit_sliding_model` only

    @property
    def A(self) -> FloatArray:
        """A(z^-1) in ascending powers: [1, a1 - 1, -a1] (eq. 5)."""
        return np.array([1.0, self.a1 - 1.0, -self.a1])

    @property
    def B(self) -> FloatArray:
        """B(z^-1) in ascending powers with its delay: [0, 0, b2] (eq. 6)."""
        return np.array([0.0, 0.0, self.b2])

    def to_control(self) -> Any:
        """This model (from u' in kPa to y in mm, balance removed) as a python-control TransferFunction with its
        dt (True when the sample time is unknown) and named signals; ImportError without python-control."""
        try:
            import control
        except ImportError as exc:  # optional extra
            raise ImportError("to_control() needs python-control: pip install 'pneutune[control]'") from exc
        # B and A have equal length n: times z^(n-1), ascending powers of z^-1 become
        # descending powers of z, so the coefficient lists carry over unchanged.
        return control.tf(
            self.B.tolist(),
            self.A.tolist(),
            self.sample_time or True,
            inputs=["u_prime_kpa"],
            outputs=["position_mm"],
            name="integrating_model",  # eq. (11)
        )


def longest_finite_run(*series: npt.ArrayLike) -> slice:
    """The longest stretch of consecutive samples finite in every series (e.g. a log with I/O-miss rows).

    Eq. (11) regresses on consecutive samples, so a gap cannot be skipped over: a fit uses
    one unbroken stretch.  Returns an empty slice when no sample is finite.
    """
    ok = np.logical_and.reduce([np.isfinite(np.asarray(x, dtype=float)) for x in series])
    edges = np.diff(np.concatenate(([0], ok.astype(np.int8), [0])))
    starts, stops = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]
    if starts.size == 0:
        return slice(0, 0)
    k = int(np.argmax(stops - starts))
    return slice(int(starts[k]), int(stops[k]))


def _as_series(name: str, x: npt.ArrayLike) -> FloatArray:
    arr = np.asarray(x, dtype=float).ravel()
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} holds NaN or inf values")
    return arr


def fit_integrating_model(
    y_mm: npt.ArrayLike, u_prime_kpa: npt.ArrayLike, sample_time: float | None = None
) -> IntegratingModel:
    """Fit eq. (11) by batch least squares on a logged run (position y in mm, applied u' in kPa).

    Raises ValueError when the data are too short, of unequal length, not finite, or do
    not excite the model (constant command or no motion): the message says which.
    """
    y = _as_series("y_mm", y_mm)
    u = _as_series("u_prime_kpa", u_prime_kpa)
    if len(y) != len(u):
        raise ValueError(f"y_mm and u_prime_kpa differ in length ({len(y)} vs {len(u)})")
    if len(y) < MIN_ROWS + 3:
        raise ValueError(f"too short to identify: {len(y)} samples, need at least {MIN_ROWS + 3}")
    dy = np.diff(y)  # y'(t), eq. (9); dy[k] = y[k+1] - y[k]
    # rows t = 2..: target y'(t) = dy[t-1]; regressor [y'(t-1), u'(t-2), 1] (eq. 13)
    target = dy[1:]
    phi = np.column_stack([dy[:-1], u[: len(dy) - 1], np.ones(len(dy) - 1)])
    if np.ptp(phi[:, 1]) == 0.0:
        raise ValueError("the command u' is constant: the data do not excite the model")
    if np.ptp(y) == 0.0:
        raise ValueError("the position never moves: the data do not excite the model")
    scale = np.maximum(np.abs(phi).max(axis=0), 1e-300)
    theta_s, *_ = np.linalg.lstsq(phi / scale, target, rcond=None)
    cond = np.linalg.cond(phi / scale)
    if not np.isfinite(cond) or cond > 1e8:
        raise ValueError(f"the regression is ill-conditioned (condition number {cond:.3g}): not enough excitation")
    theta = theta_s / scale
    a1, b2, d = -theta[0], theta[1], theta[2]
    if b2 == 0.0:
        raise ValueError("identified b2 = 0: the command has no visible effect on the position")
    resid = target - phi @ theta
    return IntegratingModel(
        a1=float(a1),
        b2=float(b2),
        d=float(d),
        balance_kpa=float(-d / b2),
        residual_std=float(np.std(resid)),
        sample_time=sample_time,
    )


def sliding_rows(y_mm: npt.ArrayLike, rest_mm: float) -> npt.NDArray[np.bool_]:
    """Which regression rows of eq. (11) (t = 2 .. n-1, aligned with ``np.diff(y)[1:]``) see the load slide: both
    y'(t) and y'(t-1) larger in magnitude than `rest_mm` (mm per sample; a still load's velocity stays below it)."""
    moving = np.abs(np.diff(_as_series("y_mm", y_mm))) > float(rest_mm)
    return np.asarray(moving[1:] & moving[:-1], dtype=bool)


#: A speed (mm/s) above which `fit_sliding_model` can take the sliding rows (``slide_mm``; opt-in: the
#: commissioning and `fit_plant_model` do not pass it, measured and not adopted, docs/control.md "The session's
#: model above the Stribeck regime"), when enough rows slide that fast (`fit_rows`).  Below it a seal's force is
#: not yet its Coulomb level but on the Stribeck curve between the breakaway and Coulomb levels,
#: Fc + (Fs - Fc) exp(-(v / vs)^2) (Armstrong-Helouvry, Dupont & Canudas de Wit 1994, Sec. 2; vs typically 1-10
#: mm/s, the twin's 4 mm/s, docs/rig.md: at 10 mm/s 0.2 % of Fs - Fc is left), which the fit's one Coulomb term
#: cannot carry.  On the nominal lip seal's commissioning (lockstep server, seed 1) the 18 of 88 sliding rows
#: slower than this raised the fitted Coulomb term 26.4 -> 33.8 kPa (the twin's level 21.3 kPa; the term carries
#: some of the viscous force at speed too) and moved a1 -0.55 -> -0.68, b2 0.057 -> 0.047 (residual 0.12 -> 0.46
#: mm per sample); the fast sine's own fit is a1 -0.50, b2 0.055.
SLIDING_SPEED_MM_S = 10.0


def fit_rows(y_mm: npt.ArrayLike, rest_mm: float, slide_mm: float | None = None) -> npt.NDArray[np.bool_]:
    """The rows `fit_sliding_model` fits: `sliding_rows` with `slide_mm` (mm per sample) when it is larger than
    `rest_mm` and at least `MIN_ROWS` rows slide that fast (above the seal's Stribeck regime), else with
    `rest_mm`."""
    rows = sliding_rows(y_mm, rest_mm)
    if slide_mm is not None and slide_mm > rest_mm:
        fast = sliding_rows(y_mm, slide_mm)
        if int(fast.sum()) >= MIN_ROWS:
            return fast
    return rows


def fit_sliding_model(
    y_mm: npt.ArrayLike,
    u_prime_kpa: npt.ArrayLike,
    rest_mm: float,
    sample_time: float | None = None,
    *,
    slide_mm: float | None = None,
) -> tuple[IntegratingModel, FloatArray, FloatArray]:
    """Eq. (11) with a Coulomb term, on the rows where the load slides (`fit_rows`: `sliding_rows` with `rest_mm`,
    or with `slide_mm` (mm per sample, e.g. `SLIDING_SPEED_MM_S` x the sample time) when enough rows slide faster
    than that: the seal's Stribeck regime left out):

        y'(t) = -a1 y'(t-1) + b2 u'(t-2) + d + c sign(y'(t-1)),     Bp = -d / b2,   Fc = -c / b2 (kPa)

    (while it slides the seal's force opposes the motion, Fc sign(v); a stuck row obeys no such law and is left
    out).  Returns (the model, its Coulomb friction in `coulomb_kpa`; the regressor [y'(t-1), u'(t-2), 1, sign] of
    the rows used; their targets).  ValueError as `fit_integrating_model`'s, or when fewer than `MIN_ROWS` slide.
    """
    y = _as_series("y_mm", y_mm)
    u = _as_series("u_prime_kpa", u_prime_kpa)
    if len(y) != len(u):
        raise ValueError(f"y_mm and u_prime_kpa differ in length ({len(y)} vs {len(u)})")
    if len(y) < MIN_ROWS + 3:
        raise ValueError(f"too short to identify: {len(y)} samples, need at least {MIN_ROWS + 3}")
    rows = fit_rows(y, rest_mm, slide_mm)
    if int(rows.sum()) < MIN_ROWS:
        raise ValueError(f"the load slides in {int(rows.sum())} rows only, need at least {MIN_ROWS}")
    dy = np.diff(y)
    target = dy[1:][rows]
    phi = np.column_stack([dy[:-1], u[: len(dy) - 1], np.ones(len(dy) - 1), np.sign(dy[:-1])])[rows]
    if np.ptp(phi[:, 1]) == 0.0:
        raise ValueError("the command u' is constant while the load slides: the data do not excite the model")
    scale = np.maximum(np.abs(phi).max(axis=0), 1e-300)
    cond = np.linalg.cond(phi / scale)
    if not np.isfinite(cond) or cond > 1e8:
        raise ValueError(f"the regression is ill-conditioned (condition number {cond:.3g}): not enough excitation")
    theta = np.linalg.lstsq(phi / scale, target, rcond=None)[0] / scale
    a1, b2, d, c = -theta[0], theta[1], theta[2], theta[3]
    if b2 == 0.0:
        raise ValueError("identified b2 = 0: the command has no visible effect on the position")
    model = IntegratingModel(
        a1=float(a1),
        b2=float(b2),
        d=float(d),
        balance_kpa=float(-d / b2),
        residual_std=float(np.std(target - phi @ theta)),
        sample_time=sample_time,
        coulomb_kpa=float(-c / b2),
    )
    return model, phi, target


#: A load slower than this (mm/s) is still (the commissioning's `rest_speed_mm_s`; the LVDT's noise at rest, a few
#: micrometres per sample, stays below it at every sample time of the envelope).
REST_SPEED_MM_S = 1.0
#: A command this far off the balance would move a free load (kPa): the commissioning's band, its P gain 2.5 kPa/mm
#: (the paper's) times its 0.5 mm of motion; an air bearing's friction (0.28 N over 254 mm^2, ~1.1 kPa) is below it.
HELD_BAND_KPA = 1.25
#: A log whose load the seal held in more than this share of its rows is fitted on the sliding rows (the
#: commissioning's `stick_fraction`).
STICK_FRACTION = 0.1


def held_share(
    y: npt.ArrayLike, u: npt.ArrayLike, hold_kpa: float, rest_mm: float, band_kpa: float = HELD_BAND_KPA
) -> float:
    """The share of eq. (11)'s rows where the seal holds the load: still at t and t-1 (`sliding_rows`' complement,
    both velocities <= `rest_mm`) while the command u'(t-2) is more than `band_kpa` off the balance `hold_kpa` (a
    frictionless load under that command would move)."""
    dy = np.abs(np.diff(np.asarray(y, dtype=float)))
    if dy.size < 2:
        return 0.0
    still = (dy[1:] <= rest_mm) & (dy[:-1] <= rest_mm)
    pushed = np.abs(np.asarray(u, dtype=float)[: dy.size - 1] - hold_kpa) > band_kpa
    return float(np.mean(still & pushed))


class PlantFit(NamedTuple):
    """`fit_plant_model`'s answer."""

    model: IntegratingModel  #: the fitted eq. (11) (with `coulomb_kpa` when `sliding`)
    held_share: float  #: the share of the rows the seal held (`held_share`; 0 without a notion of rest)
    sliding: bool  #: fitted on the sliding rows with a Coulomb term (`fit_sliding_model`)
    note: str = ""  #: "auto" only: why the sliding fit was not used although the load was held still


def fit_plant_model(
    y_mm: npt.ArrayLike,
    u_prime_kpa: npt.ArrayLike,
    sample_time: float | None = None,
    *,
    fit: str = "auto",
    rest_mm: float | None = None,
    stick_fraction: float = STICK_FRACTION,
) -> PlantFit:
    """Eq. (11) fitted the way `pneutune commission` fits it (`PlantFit`: the model, the share of rows the seal
    held, whether the sliding fit was used).

    ``fit="plain"`` is `fit_integrating_model`; ``"sliding"`` is `fit_sliding_model`; ``"auto"`` (the default) fits
    the plain model and, when the seal held the load in more than `stick_fraction` of the rows (`held_share` about
    the plain fit's balance), refits on the sliding rows (the plain fit, with `note` saying why, when too few slide):
    on a sealed cylinder the held rows read as "the command changed and nothing moved" and bias b2 low
    (commissioning's nominal lip seal: plain 0.0261, sliding 0.0480, the seal-free twin 0.0495).  `rest_mm` (mm
    per sample) defaults to `REST_SPEED_MM_S` x `sample_time`; without either, "auto" stays plain."""
    if fit not in ("auto", "plain", "sliding"):
        raise ValueError(f"fit {fit!r}: choose 'auto', 'plain' or 'sliding'")
    y = _as_series("y_mm", y_mm)
    u = _as_series("u_prime_kpa", u_prime_kpa)
    rest = rest_mm if rest_mm is not None else REST_SPEED_MM_S * float(sample_time) if sample_time else None
    if rest is None:
        if fit == "sliding":
            raise ValueError("fit 'sliding' needs rest_mm or sample_time (what counts as a still load)")
        return PlantFit(fit_integrating_model(y, u, sample_time=sample_time), 0.0, False)
    if fit == "sliding":
        model = fit_sliding_model(y, u, rest, sample_time=sample_time)[0]
        return PlantFit(model, held_share(y, u, model.balance_kpa, rest), True)
    plain = fit_integrating_model(y, u, sample_time=sample_time)
    held = held_share(y, u, plain.balance_kpa, rest)
    if fit == "auto" and held > stick_fraction:
        try:
            return PlantFit(fit_sliding_model(y, u, rest, sample_time=sample_time)[0], held, True)
        except ValueError as exc:  # e.g. a load the seal held nearly throughout: the plain fit, told why
            return PlantFit(plain, held, False, f"the load was held still in {100 * held:.0f} % of the rows: {exc}")
    return PlantFit(plain, held, False)


def predict_velocity(model: IntegratingModel, y_mm: npt.ArrayLike, u_prime_kpa: npt.ArrayLike) -> FloatArray:
    """The model's one-step prediction of the velocity y'(t) = y(t) - y(t-1) (mm/sample) from eq. (11):
    y'(t) = -a1 y'(t-1) + b2 u'(t-2) + d, for t = 2 .. n-1 (n - 2 values, aligned with ``np.diff(y)[1:]``)."""
    y = _as_series("y_mm", y_mm)
    u = _as_series("u_prime_kpa", u_prime_kpa)
    dy = np.diff(y)
    return np.asarray(-model.a1 * dy[:-1] + model.b2 * u[: len(dy) - 1] + model.d, dtype=float)


def fit_percent(measured: npt.ArrayLike, predicted: npt.ArrayLike) -> float:
    """The normalised fit 100 (1 - |measured - predicted| / |measured - mean(measured)|) (%, 2-norms): 100 is a
    perfect prediction, 0 no better than the mean (Ljung, "System Identification", 2nd ed., Sec. 16.4; MATLAB's
    ``compare``).  NaN when the measured series is constant."""
    m = np.asarray(measured, dtype=float)
    p = np.asarray(predicted, dtype=float)
    spread = float(np.linalg.norm(m - m.mean()))
    return 100.0 * (1.0 - float(np.linalg.norm(m - p)) / spread) if spread > 0 else float("nan")


#: Share of an identification record `holdout_fit` keeps apart to validate on (the last 30 %).
HOLDOUT_FRACTION = 0.3


@dataclass(frozen=True)
class HoldoutFit:
    """An eq. (11) fit on the first part of a record judged on the rest, which it never saw."""

    model: IntegratingModel  #: fitted to the first `n_fit` samples
    n_fit: int  #: samples it was fitted on
    n_holdout: int  #: samples it is judged on (the record's last ones)
    fit_pct: float  #: `fit_percent` of its one-step velocity prediction on the held-out samples (%)
    fit_pct_train: float  #: the same on the samples it was fitted on (%), for comparison


def holdout_fit(
    y_mm: npt.ArrayLike,
    u_prime_kpa: npt.ArrayLike,
    *,
    holdout: float = HOLDOUT_FRACTION,
    sample_time: float | None = None,
) -> HoldoutFit:
    """Fit eq. (11) to the first ``1 - holdout`` of a record and score its one-step velocity prediction
    (`predict_velocity`, `fit_percent`) on the last `holdout`, which the fit never saw (cross-validation,
    Ljung Sec. 16.4).  ValueError when either part is too short or the first does not excite the model."""
    y = _as_series("y_mm", y_mm)
    u = _as_series("u_prime_kpa", u_prime_kpa)
    if not 0.0 < holdout < 1.0:
        raise ValueError(f"holdout must lie between 0 and 1, got {holdout:g}")
    n_fit = int(round((1.0 - holdout) * len(y)))
    n_test = len(y) - n_fit
    if n_test < MIN_ROWS + 3:
        raise ValueError(f"too short to hold {holdout:.0%} out: {n_test} samples, need at least {MIN_ROWS + 3}")
    model = fit_integrating_model(y[:n_fit], u[:n_fit], sample_time=sample_time)
    # the held-out predictions start 2 samples into the test part's history: y'(t-1) and u'(t-2) are known
    test_y, test_u = y[n_fit - 2 :], u[n_fit - 2 :]
    pred = predict_velocity(model, test_y, test_u)
    train = predict_velocity(model, y[:n_fit], u[:n_fit])
    return HoldoutFit(
        model=model,
        n_fit=n_fit,
        n_holdout=n_test,
        fit_pct=fit_percent(np.diff(test_y)[1:], pred),
        fit_pct_train=fit_percent(np.diff(y[:n_fit])[1:], train),
    )
