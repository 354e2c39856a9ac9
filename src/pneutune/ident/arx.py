"""General ARX identification by batch least squares, with order selection by AIC.

Model (Ljung, *System Identification*, 2nd ed., Sec. 4.2; MATLAB's arx convention):

    A(q^-1) y(t) = B(q^-1) u(t) + e(t)
    A = 1 + a_1 q^-1 + ... + a_na q^-na
    B = q^-nk (b_0 + b_1 q^-1 + ... + b_(nb-1) q^-(nb-1))

so ``B`` is returned in the project's convention: ascending powers of z^-1 with the delay
as nk leading zeros.  Candidate orders are compared on the same rows by Akaike's criterion
AIC = N ln(sigma^2) + 2 (na + nb) (Akaike 1974), the lowest wins.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from pneutune._typing import FloatArray
from pneutune.ident.models import _as_series

#: Fewest regression rows per parameter for a fit to be attempted.
ROWS_PER_PARAM = 5


@dataclass(frozen=True)
class ArxModel:
    """An identified ARX model A y = B u + e (ascending powers of z^-1, B with its delay)."""

    A: np.ndarray  #: [1, a_1, ..., a_na]
    B: np.ndarray  #: [0]*nk + [b_0, ..., b_(nb-1)]
    na: int  #: number of A coefficients after the leading 1
    nb: int  #: number of B coefficients
    nk: int  #: delay (samples)
    noise_std: float  #: standard deviation of the equation error e (units of y)
    aic: float  #: Akaike's criterion on the comparison rows
    sample_time: float | None = None  #: sample interval (s), when known
    #: ((na, nb, nk, aic), ...) of every order tried
    candidates: tuple[tuple[int, int, int, float], ...] = field(default=(), compare=False)

    def to_control(self) -> Any:
        """The model from u to y as a python-control TransferFunction with its dt (optional extra)."""
        try:
            import control
        except ImportError as exc:  # optional extra
            raise ImportError("to_control() needs python-control: pip install 'pneutune[control]'") from exc
        n = max(len(self.A), len(self.B))
        num = np.zeros(n)
        den = np.zeros(n)
        num[: len(self.B)] = self.B
        den[: len(self.A)] = self.A
        # ascending powers of z^-1 padded to one length n are descending powers of z (times z^(n-1))
        return control.tf(num.tolist(), den.tolist(), self.sample_time or True)


def _orders(name: str, value: int | Iterable[int], minimum: int) -> list[int]:
    vals = [value] if isinstance(value, (int, np.integer)) else list(value)
    if not vals:
        raise ValueError(f"{name} must be an integer or a non-empty sequence of integers")
    out = []
    for v in vals:
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < minimum:
            raise ValueError(f"{name} must hold integers >= {minimum}, got {value!r}")
        out.append(int(v))
    return sorted(set(out))


def _regression(y: FloatArray, u: FloatArray, na: int, nb: int, nk: int, start: int) -> tuple[FloatArray, FloatArray]:
    rows = np.arange(start, len(y))
    cols = [-y[rows - i] for i in range(1, na + 1)] + [u[rows - nk - j] for j in range(nb)]
    return np.column_stack(cols), y[rows]


def _series_and_orders(
    y: npt.ArrayLike, u: npt.ArrayLike, na: int | Iterable[int], nb: int | Iterable[int], nk: int | Iterable[int]
) -> tuple[FloatArray, FloatArray, list[int], list[int], list[int], int]:
    """`fit_arx`'s arguments checked (its ValueErrors): the series, the candidate orders, the first regression
    row."""
    y = _as_series("y", y)
    u = _as_series("u", u)
    if len(y) != len(u):
        raise ValueError(f"y and u differ in length ({len(y)} vs {len(u)})")
    nas = _orders("na", na, 0)
    nbs = _orders("nb", nb, 1)
    nks = _orders("nk", nk, 0)
    start = max(max(nas), max(nks) + max(nbs) - 1)
    n_rows = len(y) - start
    d_max = max(nas) + max(nbs)
    if n_rows < ROWS_PER_PARAM * d_max:
        raise ValueError(
            f"too short to identify: {len(y)} samples leave {n_rows} rows for up to {d_max} parameters, "
            f"need at least {ROWS_PER_PARAM * d_max}"
        )
    if np.ptp(u) == 0.0:
        raise ValueError("the input u is constant: the data do not excite the model")
    return y, u, nas, nbs, nks, start


def _least_aic(
    y: FloatArray, u: FloatArray, nas: list[int], nbs: list[int], nks: list[int], start: int
) -> tuple[tuple[float, int, int, int, FloatArray, float], list[tuple[int, int, int, float]]]:
    """Every candidate order fitted on the same rows: the one of least AIC, (aic, na, nb, nk, theta, sigma^2), and
    the table (na, nb, nk, aic) of all (AIC inf for a rank-deficient regression, not a candidate).  ValueError when
    no order is a candidate."""
    best = None
    table = []
    for a, b, k in itertools.product(nas, nbs, nks):
        X, t = _regression(y, u, a, b, k, start)
        scale = np.maximum(np.abs(X).max(axis=0), 1e-300)
        Xs = X / scale
        theta_s, _, rank, sv = np.linalg.lstsq(Xs, t, rcond=None)
        if rank < X.shape[1] or sv[-1] <= 1e-10 * sv[0]:
            # an order above the data's (noise-free data, or too little excitation): not a candidate
            deficient = (
                f"the regression for na={a}, nb={b}, nk={k} is rank deficient (singular values "
                f"{sv[0]:.3g} .. {sv[-1]:.3g}): not enough excitation, or an order too high for the data"
            )
            table.append((a, b, k, math.inf))
            continue
        theta = theta_s / scale
        resid = t - X @ theta
        sigma2 = float(resid @ resid) / len(t)
        aic = len(t) * math.log(max(sigma2, 1e-300)) + 2.0 * (a + b)
        table.append((a, b, k, aic))
        if best is None or aic < best[0]:
            best = (aic, a, b, k, theta, sigma2)
    if best is None:
        raise ValueError(deficient)
    return best, table


def fit_arx(
    y: npt.ArrayLike,
    u: npt.ArrayLike,
    na: int | Iterable[int],
    nb: int | Iterable[int],
    nk: int | Iterable[int] = 1,
    *,
    sample_time: float | None = None,
) -> ArxModel:
    """Fit A y = B u + e by least squares; orders given as ranges are chosen by AIC.

    Parameters
    ----------
    y, u:
        Output and input series of equal length (any units; the model carries them).
    na:
        Number of A coefficients (>= 0), or a sequence of candidates.
    nb:
        Number of B coefficients (>= 1), or a sequence of candidates.
    nk:
        Input delay in samples (>= 0), or a sequence of candidates.
    sample_time:
        Sample interval (s) stored with the model (used by `ArxModel.to_control`).

    Raises ValueError when the series differ in length, are not finite, are too short for
    the largest order, or do not excite the model (constant input, rank-deficient regression).
    """
    y, u, nas, nbs, nks, start = _series_and_orders(y, u, na, nb, nk)
    best, table = _least_aic(y, u, nas, nbs, nks, start)
    aic, a, b, k, theta, sigma2 = best
    A = np.concatenate([[1.0], theta[:a]])
    B = np.concatenate([np.zeros(k), theta[a:]])
    return ArxModel(
        A=A,
        B=B,
        na=a,
        nb=b,
        nk=k,
        noise_std=math.sqrt(sigma2),
        aic=aic,
        sample_time=sample_time,
        candidates=tuple(table),
    )
