"""`Rig`: the physics twin of the paper's test rig, stepped one sample interval at a time."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

from pneutune.devices import FORCE, GRAVITY_M_S2, LVDT, P_ATM_KPA_ABS, PRESSURE, VY1100, Transducer
from pneutune.measurement import Measurement
from pneutune.operating_point import p_eq_kpa as operating_p_eq_kpa
from pneutune.rig import core
from pneutune.rig.params import AREA_RATIO, RigParams

_NOISE_BLOCK = 4096  # noise draws generated at once (4 channels each)
_INTEGRATORS = ("numba", "scipy", "c")


@dataclass(frozen=True, slots=True)
class RigTruth:
    """The twin's true state at `time` (what no real rig reports): for tests and figures."""

    time: float  #: s since reset
    position_mm: float  #: piston position (mm), 0 at the bottom stop
    velocity_mm_s: float  #: velocity (mm/s), + up
    acceleration_mm_s2: float  #: acceleration (mm/s^2), + up
    friction_n: float  #: friction force (N) opposing + (upward) motion; while stuck, what holds the load
    pneumatic_force_n: float  #: p1g A1 - p2g A2 (N), + up
    rod_force_n: float  #: true force between rod and load (N) = load mass * (g + a), what the force cell sees
    p1_kpa: float  #: cap-side chamber pressure (kPa gauge)
    p2_kpa: float  #: rod-side chamber pressure (kPa gauge)
    p1_kpa_abs: float  #: cap-side chamber pressure (kPa abs)
    p2_kpa_abs: float  #: rod-side chamber pressure (kPa abs)
    p1_pilot_kpa: float  #: cap-side regulator's lagged set-point (kPa gauge)
    p2_pilot_kpa: float  #: rod-side regulator's lagged set-point (kPa gauge)
    held: bool  #: True while stuck by stiction or resting on an end stop (velocity exactly 0)


class Rig:
    """Physics twin of one cylinder rig: two regulators, two chambers, piston + load, sensors.

    `Rig(params, seed=0, integrator="numba")`; `integrator="scipy"` uses the solve_ivp
    reference path on the same right-hand side (slow; for accuracy checks); `integrator="c"`
    runs the same RK4 and events on the C99 port (embedded/include/pt_rig.h, `c_path`), in
    lockstep with numba to rounding.  Sensors, noise and the set-point map stay here.  Call
    `reset` before `step`.
    """

    def __init__(self, params: RigParams, seed: int = 0, integrator: str = "numba", scipy_method: str = "Radau"):
        if not isinstance(params, RigParams):
            raise TypeError(f"params must be a RigParams, got {type(params).__name__}")
        if integrator not in _INTEGRATORS:
            raise ValueError(f"integrator must be one of {_INTEGRATORS}, got {integrator!r}")
        self.integrator = integrator
        self.scipy_method = scipy_method
        if integrator == "c":
            from pneutune.rig.c_path import CPhysics

            self._phys = CPhysics()  # LibraryNotBuilt (an ImportError) says how to build it
        self.seed = seed
        self._rng = np.random.default_rng(seed)
        self._noise = self._rng.standard_normal((_NOISE_BLOCK, 4))
        self._noise_i = 0
        self._y = np.zeros(core.NSTATE)
        self._work = core.new_work()
        self._diag = np.zeros(core.NDIAG)
        self._mode = 0
        self._k = 0
        self._last: Measurement | None = None
        self._set_params(params)

    # --- parameters ------------------------------------------------------------------
    def _set_params(self, params: RigParams) -> None:
        self._params = params
        self._P = params.packed()
        if self.integrator == "c":
            self._phys.set_params(self._P)
        self._ts = float(params.sample_time)
        self._nsub = int(params.substeps)
        self._p_top_kpa = min(VY1100.p_max_kpa, params.supply_kpa)
        self._lsb_v = 2.0 * params.adc_range_v / 2.0**params.adc_bits
        self._sig = (
            params.position_noise_mm,
            params.pressure_noise_kpa,
            params.pressure_noise_kpa,
            params.force_noise_n,
        )

    @property
    def params(self) -> RigParams:
        """The current parameters (frozen)."""
        return self._params

    def set_params(self, params: RigParams) -> None:
        """Change the plant mid-run (load, supply, temperature, ...) keeping the state.

        The piston must lie inside the new stroke.  New set-point limits apply from the
        next `step`.
        """
        if not isinstance(params, RigParams):
            raise TypeError(f"params must be a RigParams, got {type(params).__name__}")
        if self._last is not None and not 0.0 <= self._y[core.X] * 1e3 <= params.stroke_mm:
            raise ValueError(f"set_params: position {self._y[core.X] * 1e3:.3f} mm lies outside the new stroke")
        self._set_params(params)
        if self._last is not None:
            self._mode = self._events(self._mode)

    @property
    def balance_kpa(self) -> float:
        """The differential command u' (kPa, eqs. 1-3) that holds the load still: M g / A1.

        Exact for this twin: the regulators deliver their set-points at steady state,
        friction is zero at rest, and A2 = A1/1.1 makes the held force A1 u' for any Peq.
        """
        return self._params.nominal_balance_kpa

    # --- running -----------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Time (s) since the last reset."""
        return self._k * self._ts

    @property
    def last_measurement(self) -> Measurement:
        """The most recent sensor reading (from `reset` or `step`)."""
        if self._last is None:
            raise RuntimeError("the rig has not been reset")
        return self._last

    def reset(self, position_mm: float, p_eq_kpa: float | None = None, seed: int | None = None) -> Measurement:
        """Put the load at rest at `position_mm`, chambers at the pressures that hold it.

        The regulators are settled at the set-points of eqs. (1)-(2) for u' =
        `balance_kpa` around `p_eq_kpa` (default: the middle of the choked range, as
        `ValveMap.for_rig`; if no Peq keeps both choked, the middle of the deliverable span).  `seed` restarts the
        sensor noise.  Returns the reading.
        """
        if not isinstance(position_mm, numbers.Real) or not math.isfinite(position_mm):
            raise ValueError(f"position_mm must be a finite number, got {position_mm!r}")
        position_mm = float(position_mm)  # numpy scalars too
        if not 0.0 <= position_mm <= self._params.stroke_mm:
            raise ValueError(f"position_mm={position_mm!r} lies outside the stroke 0-{self._params.stroke_mm} mm")
        bal = self.balance_kpa
        if p_eq_kpa is None:
            # no choked Peq (heavy load, low supply): the middle of the deliverable range (as ValveMap.for_rig)
            p_eq_kpa = operating_p_eq_kpa(self._params.nominal_balance_kpa, self._params.supply_kpa, choked=False)
        sp1 = p_eq_kpa + bal / 2.0
        sp2 = AREA_RATIO * (p_eq_kpa - bal / 2.0)
        for name, sp in (("cap-side", sp1), ("rod-side", sp2)):
            if not (math.isfinite(sp) and 0.0 <= sp <= self._p_top_kpa):
                raise ValueError(
                    f"p_eq_kpa={p_eq_kpa!r} puts the {name} set-point at {sp:.1f} kPa, outside 0-{self._p_top_kpa:g}"
                )
        if seed is not None:
            self.seed = seed
            self._rng = np.random.default_rng(seed)
            self._noise = self._rng.standard_normal((_NOISE_BLOCK, 4))
            self._noise_i = 0
        pa = P_ATM_KPA_ABS * 1e3
        y = self._y
        y[core.X] = position_mm * 1e-3
        y[core.V] = 0.0
        y[core.P1] = y[core.R1] = sp1 * 1e3 + pa
        y[core.P2] = y[core.R2] = sp2 * 1e3 + pa
        self._mode = self._events(0)
        self._k = 0
        self._last = self._read()
        return self._last

    def _events(self, mode: int) -> int:
        # stops and stick/slip (core.update_mode) and the diagnostics, on the integrator's physics
        if self.integrator == "c":
            mode = self._phys.update_mode(self._y, mode)
            self._phys.diagnostics(self._y, mode, self._diag)
        else:
            mode = int(core.update_mode(self._y, mode, self._P))
            core.diagnostics(self._y, mode, self._P, self._diag)
        return mode

    def _setpoint_pa_abs(self, volts: float) -> float:
        # the VY1100's map, limited by the supply
        return (min(VY1100.setpoint_kpa(volts), self._p_top_kpa) + P_ATM_KPA_ABS) * 1e3

    def step(self, u1_volts: float, u2_volts: float) -> Measurement:
        """Hold the two regulator voltages (V) for one sample_time; return the reading at its end."""
        for name, v in (("u1_volts", u1_volts), ("u2_volts", u2_volts)):
            if not (math.isfinite(v) and 0.0 <= v <= 10.0):
                raise ValueError(f"{name} must be finite and within 0-10 V, got {v!r}")
        if self._last is None:
            raise RuntimeError("call reset() before step()")
        r1 = self._setpoint_pa_abs(u1_volts)
        r2 = self._setpoint_pa_abs(u2_volts)
        if self.integrator == "numba":
            self._mode = core.advance(
                self._y, self._mode, r1, r2, self._P, self._ts, self._nsub, self._work, self._diag
            )
        elif self.integrator == "c":
            self._mode = self._phys.advance(self._y, self._mode, r1, r2, self._ts, self._nsub, self._diag)
        else:
            from pneutune.rig.scipy_path import advance_scipy

            self._mode = advance_scipy(self._y, self._mode, r1, r2, self._P, self._ts, method=self.scipy_method)
            core.diagnostics(self._y, self._mode, self._P, self._diag)
        self._k += 1
        self._last = self._read()
        return self._last

    # --- runs stepped outside Python (the C closed loop, pneutune.embedded.loop) -------------------------
    def draw_noise(self, n: int) -> np.ndarray:
        """The sensor noise of the next `n` readings: (n, 4) standard normal draws (position, p1, p2, force), taken
        from this twin's stream exactly as `n` calls of `step` take them (the same blocks, the same order), so a
        loop that steps the twin elsewhere reads with the noise this twin would have read; the stream goes on
        after them."""
        n = int(n)
        if n < 0:
            raise ValueError(f"n must be >= 0, got {n!r}")
        out = np.empty((n, 4))
        k = 0
        while k < n:
            if self._noise_i >= _NOISE_BLOCK:  # as _read: a new block once this one is used up
                self._noise = self._rng.standard_normal((_NOISE_BLOCK, 4))
                self._noise_i = 0
            take = min(n - k, _NOISE_BLOCK - self._noise_i)
            out[k : k + take] = self._noise[self._noise_i : self._noise_i + take]
            self._noise_i += take
            k += take
        return out

    def adopt(self, y: np.ndarray, mode: int, diag: np.ndarray, samples: int, reading: Measurement) -> None:
        """Take the state a run stepped outside Python left (after `draw_noise` gave it the noise): the continuous
        state `y`, the `mode`, the diagnostics, `samples` more samples since the reset and the last reading."""
        if self._last is None:
            raise RuntimeError("the rig has not been reset")
        self._y[:] = y
        self._mode = int(mode)
        self._diag[:] = diag
        self._k += int(samples)
        self._last = reading

    # --- sensors ------------------------------------------------------------------------
    def _channel(self, value: float, tr: Transducer) -> tuple[float, float]:
        # transducer -> conditioner saturation -> DAQ range -> ADC quantization -> units
        v = tr.v_lo + (value - tr.lo) * (tr.v_hi - tr.v_lo) / (tr.hi - tr.lo)
        lo, hi = (tr.v_lo, tr.v_hi) if tr.v_lo < tr.v_hi else (tr.v_hi, tr.v_lo)
        v = min(max(v, lo - tr.v_margin, -self._params.adc_range_v), hi + tr.v_margin, self._params.adc_range_v)
        v = round(v / self._lsb_v) * self._lsb_v
        return tr.lo + (v - tr.v_lo) * (tr.hi - tr.lo) / (tr.v_hi - tr.v_lo), v

    def _read(self) -> Measurement:
        if self._noise_i >= _NOISE_BLOCK:
            self._noise = self._rng.standard_normal((_NOISE_BLOCK, 4))
            self._noise_i = 0
        n0, n1, n2, n3 = self._noise[self._noise_i].tolist()
        self._noise_i += 1
        x, _, p1, p2, _, _ = self._y.tolist()
        acc = float(self._diag[core.D_ACC])
        s = self._sig
        pa = P_ATM_KPA_ABS * 1e3
        pos, pos_v = self._channel(x * 1e3 + s[0] * n0, LVDT)
        q1, q1_v = self._channel((p1 - pa) * 1e-3 + s[1] * n1, PRESSURE)
        q2, q2_v = self._channel((p2 - pa) * 1e-3 + s[2] * n2, PRESSURE)
        fr, fr_v = self._channel(self._params.mass_kg * (GRAVITY_M_S2 + acc) + s[3] * n3, FORCE)
        return Measurement(self.time, pos, q1, q2, fr, pos_v, q1_v, q2_v, fr_v)

    @property
    def truth(self) -> RigTruth:
        """The true state now (see `RigTruth`)."""
        x, v, p1, p2, r1, r2 = self._y.tolist()
        fapp, fric, acc = self._diag.tolist()
        pa = P_ATM_KPA_ABS * 1e3
        weight = self._params.moving_mass_kg * GRAVITY_M_S2
        return RigTruth(
            time=self.time,
            position_mm=x * 1e3,
            velocity_mm_s=v * 1e3,
            acceleration_mm_s2=acc * 1e3,
            friction_n=fric,
            pneumatic_force_n=fapp + weight,
            rod_force_n=self._params.mass_kg * (GRAVITY_M_S2 + acc),
            p1_kpa=(p1 - pa) * 1e-3,
            p2_kpa=(p2 - pa) * 1e-3,
            p1_kpa_abs=p1 * 1e-3,
            p2_kpa_abs=p2 * 1e-3,
            p1_pilot_kpa=(r1 - pa) * 1e-3,
            p2_pilot_kpa=(r2 - pa) * 1e-3,
            held=self._mode == 0,
        )

    @property
    def state(self) -> np.ndarray:
        """A copy of the continuous state [x m, v m/s, p1 Pa abs, p2 Pa abs, r1 Pa abs, r2 Pa abs]."""
        return self._y.copy()

    @property
    def mode(self) -> int:
        """Discrete friction/stop mode: 0 held, +1/-1 sliding up/down."""
        return self._mode
