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

from pneutune.control.controllers import PAPER_POLES, Estimate, SelfTuningConfig
from pneutune.control.polynomials import MAX_CONDITION
from pneutune.embedded._ffi import RO, STATUS, LibraryNotBuilt, ffi, library_path, load

__all__ = ["CSelfTuningController", "CRLSView", "LibraryNotBuilt", "library_path", "available"]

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


class CRLSView:
    """Read-only view of the C estimator's state, named as `RecursiveLeastSquares`'s attributes."""

    def __init__(self, owner: "CSelfTuningController") -> None:
        self._owner = owner

    def _r(self):
        return self._owner._read()

    @property
    def n_params(self) -> int:
        """Number of estimated parameters: 3 ([-a1, b2, d], eq. 14)."""
        return 3

    @property
    def forgetting(self) -> float:
        """Forgetting factor lambda of the estimator."""
        return self._owner.config.forgetting

    @property
    def theta(self) -> np.ndarray:
        """[-a1, b2, d] (eq. 14), physical units."""
        r = self._r()
        return r[RO["theta0"] : RO["theta0"] + 3].copy()

    @property
    def covariance(self) -> np.ndarray:
        """Covariance P of theta (3x3), as `RecursiveLeastSquares.covariance`."""
        r = self._r()
        return r[RO["p00"] : RO["p00"] + 9].reshape(3, 3).copy()

    @property
    def gain(self) -> np.ndarray:
        """Gain vector of the last update."""
        r = self._r()
        return r[RO["gain0"] : RO["gain0"] + 3].copy()

    @property
    def error(self) -> float:
        """Prediction error of the last update (mm per sample)."""
        return float(self._r()[RO["error"]])

    @property
    def prediction(self) -> float:
        """Prediction psi^T theta of the last update (mm per sample)."""
        return float(self._r()[RO["prediction"]])

    @property
    def n_updates(self) -> int:
        """Updates applied so far."""
        return int(self._r()[RO["n_updates"]])

    @property
    def n_skipped(self) -> int:
        """Updates skipped by the dead zone since reset."""
        return int(self._r()[RO["n_skipped"]])

    @property
    def n_resets(self) -> int:
        """Covariance resets after a loss of positive definiteness."""
        return int(self._r()[RO["n_resets"]])

    @property
    def n_trace_clamps(self) -> int:
        """Times the trace bound clamped the covariance."""
        return int(self._r()[RO["n_trace_clamps"]])


class CSelfTuningController:
    """The C core's self-tuning controller (pt_str_*), with SelfTuningController's interface.

    Every keyword argument means what it means for `pneutune.control.SelfTuningController`
    (same defaults, checked by the same `SelfTuningConfig`, held as ``config``); ``precision``
    ("double" or "float") picks the build of the core.
    """

    def __init__(
        self,
        poles=PAPER_POLES,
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
        max_condition: float = MAX_CONDITION,
        controller_radius: float = 0.99,
        nyquist_zero: bool = False,
        anti_windup: bool = True,
        precision: str = "double",
    ) -> None:
        self._lib = load(precision)
        self.precision = precision
        # locals() is still just the arguments; all but precision are SelfTuningController's (the signature
        # test keeps them so), and SelfTuningConfig checks them
        cfg = SelfTuningConfig(**{k: v for k, v in locals().items() if k not in ("self", "precision")})
        self.config = cfg
        self.limits_kpa = cfg.limits_kpa
        self.nyquist_zero = cfg.nyquist_zero
        self.Ac, self.Ao, self.Am = cfg.Ac, cfg.Ao, cfg.Am
        # pt_ffi_str_init's x and flags, in the order embedded/src/pt_ffi.c documents
        self._x = ffi.new(
            "double[]",
            [*cfg.limits_kpa, cfg.a1_0, cfg.b2_0, cfg.balance0_kpa, cfg.forgetting, cfg.max_trace, cfg.dead_zone_mm,
             *cfg.a1_bounds, *cfg.b2_bounds, *cfg.balance_bounds_kpa, cfg.max_condition, cfg.controller_radius]
            + cfg.covariance0.ravel().tolist(),
        )
        self._flags = ffi.new("int[]", [int(cfg.directional), int(cfg.project), int(cfg.nyquist_zero),
                                        int(cfg.anti_windup)])
        lib = self._lib
        self._params = ffi.new("char[]", lib.pt_ffi_sizeof(1))
        self._state = ffi.new("char[]", lib.pt_ffi_sizeof(2))
        self._readout = np.zeros(lib.pt_ffi_sizeof(5))
        self._u = ffi.new("double *")
        am = ffi.new("double[]", cfg.Am.tolist())
        ao = ffi.new("double[]", cfg.Ao.tolist())
        st = lib.pt_ffi_str_init(self._params, self._state, am, len(self.Am), ao, len(self.Ao), self._x, self._flags)
        if st == -4:
            raise ValueError("the initial estimates give a rejected design (C core: PT_ERR_DESIGN)")
        if st != 0:  # checked in double above; the float build can still refuse values narrowed to float
            raise ValueError(f"the C core rejected the configuration ({STATUS.get(st, st)})")
        self.rls = CRLSView(self)

    # --- lifecycle ---------------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to the initial estimates, covariance and design; histories and counters cleared."""
        self._lib.pt_ffi_str_reset(self._params, self._state)

    def mark_gap(self) -> None:
        """A sample passed without a measurement: as `SelfTuningController.mark_gap` (pt_str_gap)."""
        self._lib.pt_ffi_str_gap(self._state)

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
        """Redesigns refused by the guard (unstable F, ill-conditioned Sylvester matrix, b2 <= 0)."""
        return int(self._read()[RO["rejected"]])

    @property
    def accepted_designs(self) -> int:
        """Redesigns applied."""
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
        """Samples stepped since the last reset."""
        return int(self._read()[RO["samples"]])
