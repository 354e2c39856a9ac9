"""Recursive least squares with safeguards for a week of unattended running.

The estimator fits  y(t) = phi(t)^T theta + e(t)  (Åström & Wittenmark, *Adaptive Control*,
2nd ed., Ch. 2, recursive least squares with exponential forgetting).  It runs in
*normalised* coordinates: with s = sqrt(diag(covariance0)),

    phi~ = s * phi,   theta~ = theta / s,   P~ = P / (s s^T)

so P~ starts with a unit diagonal whatever the units of the parameters (the paper's regressor
mixes y' ~ 0.1 mm per sample with u' ~ 100s of kPa).  Without safeguards this is exactly the
textbook update in physical coordinates; the safeguards act on P~, where one bound fits all.

Safeguards (each switchable; all on by default except the dead zone):

* **directional forgetting** (Kulhavý 1987, *Automatica* 23(5); Å&W Ch. 11): information is
  forgotten only along the incoming regressor, P~ <- P~ - beta K~ (P~ phi~)^T with
  beta = 1 - (1 - lambda) / (phi~^T P~ phi~).  Without excitation nothing grows (no wind-up);
  along a direction excited over and over, phi~^T P~ phi~ settles at 1 - lambda exactly as
  exponential forgetting would.  ``directional=False`` gives the textbook
  P <- (P - K (P phi)^T) / lambda.
* **trace bound**: trace(P~) <= max_trace (default n, its initial value): P~ is scaled down
  when the bound is exceeded (the constant-trace idea of Å&W Ch. 11, applied only when needed).
* **positive-definiteness check**: an LDL^T factorisation of P~ after each update; a pivot
  <= pd_tol * trace(P~) or a non-finite one resets P~ to its initial value (covariance
  resetting) and counts it in ``n_resets``.
* **dead zone** (off by default): an update whose |prediction error| <= dead_zone is skipped
  entirely, so noise alone cannot drift theta.
* **projection**: theta is clipped into ``bounds`` after each update.

The covariance update is computed on the upper triangle and mirrored, so P~ stays exactly
symmetric.  The per-update algorithm is `pneutune.control._kernels.rls_update`, stated step by
step in docs/control.md for the C core.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from pneutune._typing import FloatArray
from pneutune.control import _kernels as K


class RLSKernelState(NamedTuple):
    """The estimator's state as the kernels take it (`_kernels.rls_update`, `_kernels.str_step`; the C core's
    `pt_rls`): the vectors (s, theta~, gain, phi, bounds), the matrices (P~, P~0), the settings and the counters,
    in the normalised coordinates.  Views, not copies: a kernel updates them in place."""

    V: FloatArray
    M: FloatArray
    rcfg: FloatArray
    stats: FloatArray


def _check_forgetting(forgetting: float) -> float:
    lam = float(forgetting)
    if not (0.0 < lam <= 1.0):
        raise ValueError(f"forgetting must be in (0, 1], got {forgetting!r}")
    return lam


def _covariance_matrix(n: int, covariance0: npt.ArrayLike) -> FloatArray:
    """covariance0 as an n x n matrix (scalar c -> c I, vector -> diag), checked finite, symmetric
    (to 1e-12) and positive definite; not yet symmetrised."""
    c = np.asarray(covariance0, dtype=float)
    if c.ndim == 0:
        P0 = np.eye(n) * float(c)
    elif c.ndim == 1:
        if c.shape != (n,):
            raise ValueError(f"covariance0 as a vector must have length n_params = {n}, got {c.shape}")
        P0 = np.diag(c)
    elif c.shape == (n, n):
        P0 = c.copy()
    else:
        raise ValueError(f"covariance0 must be a scalar, a length-{n} vector or an {n}x{n} matrix, got {c.shape}")
    if not np.all(np.isfinite(P0)):
        raise ValueError("covariance0 holds NaN or inf")
    if not np.allclose(P0, P0.T, rtol=1e-12, atol=0.0):
        raise ValueError("covariance0 must be symmetric")
    try:
        np.linalg.cholesky(P0)
    except np.linalg.LinAlgError:
        raise ValueError("covariance0 must be positive definite") from None
    return P0


def _check_max_trace(n: int, max_trace: float | None) -> float:
    mt = float(n) if max_trace is None else float(max_trace)
    if not mt > 0:
        raise ValueError(f"max_trace must be > 0 (math.inf disables it), got {max_trace!r}")
    return mt


def _check_dead_zone(dead_zone: float) -> float:
    dz = float(dead_zone)
    if not (dz >= 0.0 and math.isfinite(dz)):
        raise ValueError(f"dead_zone must be finite and >= 0, got {dead_zone!r}")
    return dz


class RecursiveLeastSquares:
    """Recursive least squares y = phi^T theta + e with directional forgetting and safeguards.

    Parameters
    ----------
    n_params:
        Number of parameters n (>= 1).
    forgetting:
        Forgetting factor lambda in (0, 1]; 1 is no forgetting.
    theta0:
        Initial estimate (length n), zeros if None.
    covariance0:
        Initial covariance: a scalar c (c I), a length-n vector (diagonal) or an n x n SPD
        matrix.  Its diagonal sets the normalisation of every safeguard (module docstring):
        give each parameter its own prior variance when their units differ.
    directional:
        Directional forgetting (default) instead of exponential forgetting.
    max_trace:
        Bound on trace(P~) of the normalised covariance (P~0 has unit diagonal, trace n);
        None means n, ``math.inf`` disables the bound.
    dead_zone:
        Skip updates whose |prediction error| <= dead_zone (target units); 0 disables.
    bounds:
        ``(lower, upper)`` sequences of length n (use -inf/inf for a free parameter), or None.
    reset_on_indefinite:
        Reset the covariance to covariance0 when the LDL^T check finds it not positive definite.
    pd_tol:
        Relative pivot tolerance of that check.

    After each `update`, ``theta``, ``covariance``, ``gain`` (theta += gain * error) and
    ``error`` hold the new values (physical units; arrays are fresh copies).
    """

    def __init__(
        self,
        n_params: int,
        forgetting: float = 0.98,
        theta0: npt.ArrayLike | None = None,
        covariance0: npt.ArrayLike = 1e3,
        *,
        directional: bool = True,
        max_trace: float | None = None,
        dead_zone: float = 0.0,
        bounds: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
        reset_on_indefinite: bool = True,
        pd_tol: float = 1e-13,
    ) -> None:
        if isinstance(n_params, bool) or not isinstance(n_params, (int, np.integer)) or n_params < 1:
            raise ValueError(f"n_params must be a positive integer, got {n_params!r}")
        n = int(n_params)
        self.n_params = n
        lam = _check_forgetting(forgetting)
        P0 = _covariance_matrix(n, covariance0)
        P0 = 0.5 * (P0 + P0.T)  # exactly symmetric
        s = np.sqrt(np.diag(P0))
        th0 = np.zeros(n) if theta0 is None else np.asarray(theta0, dtype=float).ravel()
        if th0.shape != (n,) or not np.all(np.isfinite(th0)):
            raise ValueError(f"theta0 must be {n} finite numbers, got {theta0!r}")
        mt = _check_max_trace(n, max_trace)
        dz = _check_dead_zone(dead_zone)
        if not (pd_tol >= 0.0 and math.isfinite(pd_tol)):
            raise ValueError(f"pd_tol must be finite and >= 0, got {pd_tol!r}")
        if bounds is None:
            lo = np.full(n, -np.inf)
            hi = np.full(n, np.inf)
        else:
            try:
                lo, hi = (np.asarray(b, dtype=float).ravel() for b in bounds)
            except (TypeError, ValueError):
                raise ValueError(f"bounds must be a pair (lower, upper) of length-{n} sequences") from None
            if lo.shape != (n,) or hi.shape != (n,) or np.any(np.isnan(lo)) or np.any(np.isnan(hi)):
                raise ValueError(f"bounds must be a pair (lower, upper) of length-{n} sequences without NaN")
            if np.any(lo > hi):
                raise ValueError(f"bounds: lower {lo} exceeds upper {hi}")
            if np.any(th0 < lo) or np.any(th0 > hi):
                raise ValueError(f"theta0 {th0} lies outside bounds ({lo}, {hi})")
        self._th0 = th0 / s
        self._V = np.zeros((K.N_VROWS, n))
        self._M = np.zeros((3, n, n))
        self._M[K.M_P0] = P0 / np.outer(s, s)
        self._V[K.V_S] = s
        self._V[K.V_LO] = lo / s
        self._V[K.V_HI] = hi / s
        self._rcfg = np.zeros(K.N_RCFG)
        self._rcfg[K.R_LAMBDA] = lam
        self._rcfg[K.R_DIRECTIONAL] = 1.0 if directional else 0.0
        self._rcfg[K.R_MAX_TRACE] = mt
        self._rcfg[K.R_DEAD_ZONE] = dz
        self._rcfg[K.R_PROJECT] = 0.0 if bounds is None else 1.0
        self._rcfg[K.R_PD_TOL] = float(pd_tol)
        self._rcfg[K.R_RESET] = 1.0 if reset_on_indefinite else 0.0
        self._stats = np.zeros(K.N_STATS)
        self.reset()

    # --- lifecycle ---------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to theta0 and covariance0; counters cleared."""
        self._V[K.V_TH] = self._th0
        self._V[K.V_GAIN] = 0.0
        self._M[K.M_P] = self._M[K.M_P0]
        self._stats[:] = 0.0
        self._stats[K.S_ERROR] = math.nan
        self._stats[K.S_PREDICTION] = math.nan

    def update(self, regressor: npt.ArrayLike, target: float) -> float:
        """Fold in one observation ``target = regressor . theta + e``; returns the prediction error e.

        The error is the a-priori one (with theta before this update).  ValueError when the
        regressor has the wrong length or either argument is not finite.
        """
        phi = np.asarray(regressor, dtype=float).ravel()
        if phi.shape != (self.n_params,):
            raise ValueError(f"regressor must have length {self.n_params}, got {phi.shape}")
        if not np.all(np.isfinite(phi)):
            raise ValueError(f"regressor holds NaN or inf: {phi}")
        y = float(target)
        if not math.isfinite(y):
            raise ValueError(f"target must be finite, got {target!r}")
        self._V[K.V_PHI] = phi
        e, _ = K.rls_update(self._V, self._M, self._rcfg, self._stats, y)
        return float(e)

    def kernel_state(self) -> RLSKernelState:
        """The arrays a kernel steps in place (`RLSKernelState`): the accessor the self-tuner hands its kernel, the
        Python mirror of the C core's pt_rls_read / pt_str_rls (which give the same state in physical units)."""
        return RLSKernelState(self._V, self._M, self._rcfg, self._stats)

    # --- readable state (filterpy style) -------------------------------------------------------
    @property
    def forgetting(self) -> float:
        """Forgetting factor lambda."""
        return float(self._rcfg[K.R_LAMBDA])

    @property
    def theta(self) -> FloatArray:
        """Parameter estimate (physical units), a copy."""
        theta: FloatArray = self._V[K.V_S] * self._V[K.V_TH]
        return theta

    @property
    def covariance(self) -> FloatArray:
        """Covariance P (physical units) = s s^T * P~, a copy."""
        s = self._V[K.V_S]
        covariance: FloatArray = self._M[K.M_P] * np.outer(s, s)
        return covariance

    @property
    def normalized_covariance(self) -> FloatArray:
        """P~ = P / (s s^T): the matrix the safeguards act on, a copy."""
        p: FloatArray = self._M[K.M_P].copy()
        return p

    @property
    def gain(self) -> FloatArray:
        """Gain K of the last update (theta += K * error), physical units; zeros if skipped."""
        gain: FloatArray = self._V[K.V_S] * self._V[K.V_GAIN]
        return gain

    @property
    def error(self) -> float:
        """A-priori prediction error of the last update (NaN before the first)."""
        return float(self._stats[K.S_ERROR])

    @property
    def prediction(self) -> float:
        """Prediction regressor . theta made before the last update."""
        return float(self._stats[K.S_PREDICTION])

    @property
    def n_updates(self) -> int:
        """Updates applied since reset."""
        return int(self._stats[K.S_UPDATES])

    @property
    def n_skipped(self) -> int:
        """Updates skipped by the dead zone since reset."""
        return int(self._stats[K.S_SKIPPED])

    @property
    def n_resets(self) -> int:
        """Covariance resets (positive definiteness lost) since reset."""
        return int(self._stats[K.S_RESETS])

    @property
    def n_trace_clamps(self) -> int:
        """Times the trace bound scaled the covariance down since reset."""
        return int(self._stats[K.S_TRACE_CLAMPS])
