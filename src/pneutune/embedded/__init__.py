"""The C99 core (embedded/) driven from Python: software-in-the-loop against the twin.

`CSelfTuningController` takes the same constructor arguments as
`pneutune.control.SelfTuningController` and has the same ``step(reference_mm, position_mm)``,
``reset()`` and readable state (``estimate``, ``F``, ``G``, ``design_ok``, ...), so it drops into
`pneutune.simulation.run_closed_loop`:

    >>> from pneutune.embedded import CSelfTuningController
    >>> ctrl = CSelfTuningController(limits_kpa=vm.limits_kpa)        # doctest: +SKIP

The shared library is built by ``make -C embedded all``; without it, constructing a controller
raises `LibraryNotBuilt` saying so (importing this module never fails). ``precision="float"``
runs the core built with ``-DPT_REAL_FLOAT``.
"""

from __future__ import annotations

import math

import numpy as np

from pneutune.embedded._ffi import RO, STATUS, LibraryNotBuilt, ffi, library_path, load

__all__ = ["CSelfTuningController", "CRLSView", "LibraryNotBuilt", "library_path", "available"]

#: The paper's closed-loop poles (Section III-B), as pneutune.control.PAPER_POLES.
_PAPER_POLES = (0.4 + 0.1j, 0.4 - 0.1j)
#: polynomials.MAX_CONDITION
_MAX_CONDITION = 1e10

_REASONS = {
    0: "ok",
    1: "b2 <= 0 or non-finite estimate",
    2: "singular Sylvester matrix",
    3: "ill-conditioned Sylvester matrix",
    4: "unstable controller polynomial F",
    5: "non-finite design",
}


def available(precision: str = "double") -> bool:
    """True when the shared library for `precision` has been built."""
    try:
        library_path(precision)
    except LibraryNotBuilt:
        return False
    return True


def _pair(name: str, pair) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in pair)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (lo, hi), got {pair!r}") from None
    if not (lo <= hi) or math.isnan(lo) or math.isnan(hi):
        raise ValueError(f"{name} must satisfy lo <= hi, got {pair!r}")
    return lo, hi


def _finite(name: str, value) -> float:
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def _covariance3(covariance0) -> np.ndarray:
    """covariance0 as RecursiveLeastSquares reads it: scalar c -> c I, vector -> diag, or 3 x 3."""
    if covariance0 is None:
        return np.diag([0.5**2, 0.05**2, 10.0**2])
    c = np.asarray(covariance0, dtype=float)
    if c.ndim == 0:
        return np.eye(3) * float(c)
    if c.ndim == 1 and c.shape == (3,):
        return np.diag(c)
    if c.shape == (3, 3):
        return c.copy()
    raise ValueError(f"covariance0 must be a scalar, a length-3 vector or a 3x3 matrix, got {c.shape}")


class CRLSView:
    """Read-only view of the C estimator's state, named as `RecursiveLeastSquares`'s attributes."""

    def __init__(self, owner: "CSelfTuningController") -> None:
        self._owner = owner

    def _r(self):
        return self._owner._read()

    @property
    def n_params(self) -> int:
        return 3

    @property
    def forgetting(self) -> float:
        return self._owner._forgetting

    @property
    def theta(self) -> np.ndarray:
        """[-a1, b2, d] (eq. 14), physical units."""
        r = self._r()
        return r[RO["theta0"] : RO["theta0"] + 3].copy()

    @property
    def covariance(self) -> np.ndarray:
        r = self._r()
        return r[RO["p00"] : RO["p00"] + 9].reshape(3, 3).copy()

    @property
    def gain(self) -> np.ndarray:
        r = self._r()
        return r[RO["gain0"] : RO["gain0"] + 3].copy()

    @property
    def error(self) -> float:
        return float(self._r()[RO["error"]])

    @property
    def prediction(self) -> float:
        return float(self._r()[RO["prediction"]])

    @property
    def n_updates(self) -> int:
        return int(self._r()[RO["n_updates"]])

    @property
    def n_skipped(self) -> int:
        return int(self._r()[RO["n_skipped"]])

    @property
    def n_resets(self) -> int:
        return int(self._r()[RO["n_resets"]])

    @property
    def n_trace_clamps(self) -> int:
        return int(self._r()[RO["n_trace_clamps"]])


class CSelfTuningController:
    """The C core's self-tuning controller (pt_str_*), with SelfTuningController's interface.

    Every keyword argument means what it means for `pneutune.control.SelfTuningController`
    (same defaults); ``precision`` ("double" or "float") picks the build of the core.
    """

    def __init__(
        self,
        poles=_PAPER_POLES,
        *,
        observer_poles=(),
        limits_kpa=None,
        a1_0: float = -0.5,
        b2_0: float = 0.03,
        balance0_kpa: float | None = None,
        covariance0=None,
        forgetting: float = 0.98,
        directional: bool = True,
        max_trace: float | None = None,
        dead_zone_mm: float = 0.0,
        a1_bounds=(-0.99, 0.99),
        b2_bounds=(1e-4, 1.0),
        balance_bounds_kpa=None,
        project: bool = True,
        max_condition: float = _MAX_CONDITION,
        controller_radius: float = 0.99,
        nyquist_zero: bool = False,
        anti_windup: bool = True,
        precision: str = "double",
    ) -> None:
        # Polynomials exactly as the Python class forms them, so both designs start from the same bits.
        from pneutune.control.polynomials import poly_from_roots, polymul

        self._lib = load(precision)
        self.precision = precision
        if limits_kpa is None:
            from pneutune.control.valves import ValveMap

            # controllers.DEFAULT_LIMITS_KPA: the paper's mapping with Peq = 202 kPa and a 7 bar supply
            limits_kpa = ValveMap(p_eq_kpa=202.0, supply_kpa=700.0).limits_kpa
        try:
            lo_u, hi_u = (float(v) for v in limits_kpa)
        except (TypeError, ValueError):
            raise ValueError(f"limits_kpa must be a pair (lo, hi) of numbers, got {limits_kpa!r}") from None
        if not (math.isfinite(lo_u) and math.isfinite(hi_u) and lo_u < hi_u):
            raise ValueError(f"limits_kpa must be finite with lo < hi, got {limits_kpa!r}")
        self.limits_kpa = (lo_u, hi_u)
        self.nyquist_zero = bool(nyquist_zero)
        n = 5 if self.nyquist_zero else 4
        self.Ac = poly_from_roots(poles, "poles")
        if len(self.Ac) < 2:
            raise ValueError("poles must hold at least one closed-loop pole")
        self.Ao = poly_from_roots(observer_poles, "observer_poles")
        self.Am = polymul(self.Ac, self.Ao)
        if len(self.Am) > n:
            raise ValueError(f"poles plus observer_poles number {len(self.Am) - 1}; the integrating model allows "
                             f"at most {n - 1}")
        if len(self.Ao) > 3:
            raise ValueError("the C core's law holds an observer polynomial of degree <= 2")
        a1_0 = _finite("a1_0", a1_0)
        b2_0 = _finite("b2_0", b2_0)
        if b2_0 <= 0:
            raise ValueError(f"b2_0 must be > 0 (mm per kPa per sample^2), got {b2_0!r}")
        bal0 = 0.5 * (lo_u + hi_u) if balance0_kpa is None else _finite("balance0_kpa", balance0_kpa)
        a1_lo, a1_hi = _pair("a1_bounds", a1_bounds)
        b2_lo, b2_hi = _pair("b2_bounds", b2_bounds)
        if b2_lo <= 0:
            raise ValueError(f"b2_bounds must be positive (the sign of the gain is known), got {b2_bounds!r}")
        b_lo, b_hi = (lo_u, hi_u) if balance_bounds_kpa is None else _pair("balance_bounds_kpa", balance_bounds_kpa)
        if project and not (a1_lo <= a1_0 <= a1_hi and b2_lo <= b2_0 <= b2_hi and b_lo <= bal0 <= b_hi):
            raise ValueError("the initial estimates a1_0, b2_0, balance0_kpa lie outside their bounds")
        lam = float(forgetting)
        if not (0.0 < lam <= 1.0):
            raise ValueError(f"forgetting must be in (0, 1], got {forgetting!r}")
        if max_trace is None:
            mt = 0.0  # PT_RLS_TRACE_N: the bound n = 3
        else:
            mt = float(max_trace)
            if not mt > 0:
                raise ValueError(f"max_trace must be > 0 (math.inf disables it), got {max_trace!r}")
        cov = _covariance3(covariance0)
        self._forgetting = lam
        self._x = ffi.new(
            "double[]",
            [lo_u, hi_u, a1_0, b2_0, bal0, lam, mt, float(dead_zone_mm), a1_lo, a1_hi, b2_lo, b2_hi, b_lo, b_hi,
             float(max_condition), float(controller_radius)] + [float(v) for v in cov.ravel()],
        )
        self._flags = ffi.new("int[]", [int(bool(directional)), int(bool(project)), int(self.nyquist_zero),
                                        int(bool(anti_windup))])
        lib = self._lib
        self._params = ffi.new("char[]", lib.pt_ffi_sizeof(1))
        self._state = ffi.new("char[]", lib.pt_ffi_sizeof(2))
        self._readout = np.zeros(lib.pt_ffi_sizeof(5))
        self._u = ffi.new("double *")
        am = ffi.new("double[]", [float(v) for v in self.Am])
        ao = ffi.new("double[]", [float(v) for v in self.Ao])
        st = lib.pt_ffi_str_init(self._params, self._state, am, len(self.Am), ao, len(self.Ao), self._x, self._flags)
        if st == -4:
            raise ValueError("the initial estimates give a rejected design (C core: PT_ERR_DESIGN)")
        if st != 0:
            raise ValueError(
                f"the C core rejected the SelfTuningController arguments ({STATUS.get(st, st)}): check "
                "covariance0 (symmetric positive definite, finite), dead_zone_mm (>= 0), max_condition (> 0), "
                "controller_radius (in (0, 1])"
            )
        self.rls = CRLSView(self)

    # --- lifecycle ---------------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to the initial estimates, covariance and design; histories and counters cleared."""
        self._lib.pt_ffi_str_reset(self._params, self._state)

    def step(self, reference_mm: float, position_mm: float) -> float:
        """u' (kPa) for this sample: estimate, redesign, law, balance (eq. 3), clip (pt_str_step)."""
        r = float(reference_mm)
        y = float(position_mm)
        st = self._lib.pt_ffi_str_step(self._params, self._state, r, y, self._u)
        if st != 0:
            if not math.isfinite(r):
                raise ValueError(f"reference_mm must be finite, got {reference_mm!r}")
            raise ValueError(f"position_mm must be finite, got {position_mm!r}")
        return self._u[0]

    def run(self, reference_mm, position_mm, *, readout: bool = False):
        """Step through recorded r, y (mm) in one C call: the commands u' (kPa), and with `readout`
        a (n, len(READOUT)) array of the state after every step (columns: pneutune.embedded._ffi.READOUT)."""
        r = np.ascontiguousarray(reference_mm, dtype=float)
        y = np.ascontiguousarray(position_mm, dtype=float)
        if r.shape != y.shape or r.ndim != 1:
            raise ValueError("reference_mm and position_mm must be 1-D of equal length")
        u = np.empty_like(r)
        width = len(self._readout)
        ro = np.empty((len(r), width)) if readout else None
        st = self._lib.pt_ffi_str_run(
            self._params, self._state, ffi.from_buffer("double[]", r), ffi.from_buffer("double[]", y), len(r),
            ffi.from_buffer("double[]", u), ffi.from_buffer("double[]", ro) if readout else ffi.NULL, width,
        )
        if st != 0:
            raise ValueError("reference_mm and position_mm must be finite")
        return (u, ro) if readout else u

    def bench(self, reference_mm, position_mm, repeats: int = 1) -> float:
        """Mean ns per pt_str_step, timed inside C over `repeats` passes of the recorded r, y (resets first)."""
        r = np.ascontiguousarray(reference_mm, dtype=float)
        y = np.ascontiguousarray(position_mm, dtype=float)
        chk = ffi.new("double *")
        ns = self._lib.pt_bench_str(self._params, self._state, ffi.from_buffer("double[]", r),
                                    ffi.from_buffer("double[]", y), len(r), int(repeats), chk)
        self.reset()
        return float(ns)

    # --- readable state ------------------------------------------------------------------------------
    def _read(self) -> np.ndarray:
        self._lib.pt_ffi_str_read(self._params, self._state, ffi.from_buffer("double[]", self._readout))
        return self._readout

    @property
    def estimate(self):
        """(a1, b2, balance_kpa): the current plant estimate, eqs. (7), (12); the balance is the one in use."""
        from pneutune.control.controllers import Estimate

        r = self._read()
        return Estimate(float(r[RO["a1"]]), float(r[RO["b2"]]), float(r[RO["balance_kpa"]]))

    @property
    def F(self) -> np.ndarray:
        """F of the design in use (ascending powers of z^-1)."""
        r = self._read()
        return r[RO["f0"] : RO["f0"] + (3 if self.nyquist_zero else 2)].copy()

    @property
    def G(self) -> np.ndarray:
        """G of the design in use (ascending powers of z^-1)."""
        r = self._read()
        return r[RO["g0"] : RO["g0"] + (3 if self.nyquist_zero else 2)].copy()

    @property
    def design_ok(self) -> bool:
        """True when the last design attempt was accepted (also before the first)."""
        return bool(self._read()[RO["design_ok"]])

    @property
    def rejected_designs(self) -> int:
        return int(self._read()[RO["rejected"]])

    @property
    def accepted_designs(self) -> int:
        return int(self._read()[RO["accepted"]])

    @property
    def last_rejection(self) -> str | None:
        """Why the most recent rejected design was rejected, or None if none was."""
        code = int(self._read()[RO["reason"]])
        return None if code == 0 else _REASONS[code]

    @property
    def condition(self) -> float:
        """Conditioning measure of the last design attempt (NaN before the first)."""
        return float(self._read()[RO["kappa"]])

    @property
    def samples(self) -> int:
        return int(self._read()[RO["samples"]])
