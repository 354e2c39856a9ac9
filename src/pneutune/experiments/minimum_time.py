"""The physical limit: the minimum-time step of the twin, bang-bang with one switch (beyond the paper).

How fast can *any* controller move the load by a step and stop it there?  From rest at
`start_mm` (held at its balance: `Rig.reset`), the regulators get the full command toward
the target, then at the switch time the full command the other way to brake; the switch
is searched so that the load stops — its velocity crosses zero — at the target.  A
controller's rise time is then judged as a ratio to this bound (issue 9).

- **Commands.**  ``span="valve-map"``: u' at the limits of the valve map the controllers
  use, ``ValveMap.for_rig(params, choked=False).limits_kpa`` (eqs. 1-3; about +-404 kPa on
  the nominal rig), so the bound is what a controller could reach inside its own
  saturation.  ``span="full"``: each regulator at 0 or at its top (the supply or the
  VY1100's 880 kPa, whichever is lower) — the regulators' full range, outside eqs. (1)-(3).
- **Time resolution.**  A bang-bang travel is not tied to the controller's samples, so the
  twin is integrated at its own RK4 step, h = sample_time / substeps (0.5 ms nominal):
  a `Rig` on ``replace(params, sample_time=h, substeps=1)`` stepped with the voltages
  held (the same integrator, the same step size as the closed-loop runs).  The switch
  falls between two such steps: the step that contains it is split in two by
  `Rig.set_params` with ``sample_time`` = the remainder, so the switch time is continuous
  and bisection resolves it to 1 microsecond.
- **The stop.**  The first zero crossing of the true velocity after the switch,
  interpolated inside the step (velocity linear over the step).  Stiction counts: a seal
  that sticks stops the load (velocity exactly zero).  Bisection runs on the signed stop
  error until it is below 1e-4 of the step (or the switch bracket is 1 microsecond wide);
  ``converged`` says whether the stop lies within ``tolerance_pct`` of the target (it may
  not when stiction makes the stop position jump with the switch time).
- **After the stop** the command holds the twin's static balance M g / A1 (`Rig.balance_kpa`)
  for one sample interval, for the record only: the bound is the time to the stop, not a
  way to stay there.  The chambers are at the braking pressures at the stop and a
  pressure-regulated cylinder has no position stiffness (physics notes): under the
  balance the load springs back at once (nominal, 5 mm up: ~9 mm back down within the
  sample, at ~400 mm/s, onto the bottom stop ~75 ms after the stop if held longer; 5 mm
  down: ~4 mm back up), and the paper's P control (Kp = 2.5) in place of the balance does
  not catch it either.  Holding at the target would need a
  third phase timed so the pressures reach the balance as the velocity reaches zero, or
  feedback.
- **Metrics** on the true position: 10-90 % rise time of the step (linear interpolation
  between integration steps), time to 90 %, the stop; overshoot is the excursion past the
  target up to the stop (the hold after it excluded).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from pneutune.control import ValveMap
from pneutune.devices import VY1100
from pneutune.metrics import crossing_time
from pneutune.rig import Rig, RigParams
from pneutune.simulation import TRACE_COLUMNS, Trace

#: Command spans of the bang-bang (module docstring).
SPANS = ("valve-map", "full")
#: Longest drive phase tried (s) before the target is declared out of reach; also the
#: longest braking phase before the run is declared broken (a guard, far above the ~0.1 s of a step).
MAX_DRIVE_S = 5.0
#: Bisection stops when the switch bracket is this narrow (s) ...
SWITCH_RESOLUTION_S = 1e-6
#: ... or the stop error is below this fraction of the step.
STOP_RESOLUTION = 1e-4


@dataclass(frozen=True)
class MinimumTimeStep:
    """One bang-bang step on the twin (see the module docstring); times from the step's start (s)."""

    direction: str  #: "up" (lifting) or "down"
    span: str  #: "valve-map" or "full"
    step_mm: float  #: size of the step (mm), > 0
    start_mm: float  #: rest position at the start (mm)
    target_mm: float  #: start +- step (mm)
    switch_time_s: float  #: end of the full drive, start of the full braking (s)
    stop_time_s: float  #: first zero crossing of the velocity after the switch (s)
    stop_mm: float  #: true position at the stop (mm)
    stop_error_pct: float  #: (stop - target) in the step's direction, % of the step (+: past the target)
    overshoot_pct: float  #: largest excursion past the target up to the stop, % of the step
    rise_time_s: float  #: 10-90 % rise time (s) of the true position
    time_to_90_s: float  #: time (s) from the step's start to 90 % of the step
    converged: bool  #: |stop_error_pct| <= the tolerance asked for
    tolerance_pct: float  #: that tolerance (% of the step)
    drive_kpa: float  #: differential command u' (kPa, p1 - p2 / 1.1 of the set-points) while driving
    brake_kpa: float  #: u' (kPa) while braking
    hold_kpa: float  #: u' (kPa) held for one sample interval after the stop: the twin's balance
    trace: Trace  #: the trajectory, one row per integration step (time_s exact, the switch step split), then the hold


def _check_direction(direction: str) -> float:
    if direction not in ("up", "down"):
        raise ValueError(f"direction must be 'up' or 'down', got {direction!r}")
    return 1.0 if direction == "up" else -1.0


def _commands(
    params: RigParams, sign: float, span: str
) -> tuple[tuple[float, float], tuple[float, float], float, float]:
    """(drive volts, brake volts, drive u', brake u') for `span`."""
    vm = ValveMap.for_rig(params, choked=False)
    if span == "valve-map":
        lo, hi = vm.limits_kpa
        v_up, v_down = vm.volts(hi), vm.volts(lo)
    elif span == "full":
        top = min(VY1100.p_max_kpa, params.supply_kpa)
        v_up = (VY1100.volts(top), VY1100.volts(0.0))
        v_down = (VY1100.volts(0.0), VY1100.volts(top))
    else:
        raise ValueError(f"span must be one of {', '.join(SPANS)}, got {span!r}")
    # u' as the trace logs it: what the voltages ask for (p1 - p2 / rod gain of the set-points)
    up, down = vm.u_prime_from_volts(*v_up), vm.u_prime_from_volts(*v_down)
    if sign > 0:
        return v_up, v_down, up, down
    return v_down, v_up, down, up


class _BangBang:
    """Runs the bang-bang on the twin at the integrator's step for a given switch time."""

    def __init__(self, params: RigParams, start_mm: float, target_mm: float, sign: float, span: str, seed: int):
        self.params = params
        self.h = params.sample_time / params.substeps
        self.fine = replace(params, sample_time=self.h, substeps=1)
        self.start_mm, self.target_mm, self.sign = start_mm, target_mm, sign
        self.seed = seed
        self.drive_v, self.brake_v, self.drive_kpa, self.brake_kpa = _commands(params, sign, span)
        self.vm = ValveMap.for_rig(params, choked=False)
        self.hold_kpa = params.nominal_balance_kpa
        self.hold_v = self.vm.volts(self.hold_kpa)

    def run(self, switch_s: float, record: bool = False):
        """(stop_mm, stop_time_s, times, positions, velocities, rows) for `switch_s`."""
        rig = Rig(self.fine, seed=self.seed)
        rig.reset(position_mm=self.start_mm)
        h, sign = self.h, self.sign
        t = 0.0
        tr = rig.truth
        ts, xs, vs = [0.0], [tr.position_mm], [tr.velocity_mm_s]
        rows: list[tuple] = []

        def advance(volts, dt):
            nonlocal t
            if record:
                m = rig.last_measurement
                truth = rig.truth
                rows.append((t, m, truth, volts))
            if dt != h:
                rig.set_params(replace(self.fine, sample_time=dt))
            rig.step(*volts)
            if dt != h:
                rig.set_params(self.fine)
            t += dt
            truth = rig.truth
            ts.append(t)
            xs.append(truth.position_mm)
            vs.append(truth.velocity_mm_s)

        # drive: whole steps, then the part of the step before the switch
        n_whole = int(math.floor(switch_s / h + 1e-9))
        for _ in range(n_whole):
            advance(self.drive_v, h)
        rem = switch_s - n_whole * h
        if rem > 1e-12:
            advance(self.drive_v, rem)
        # brake until the velocity crosses zero; a load not moving toward the target at the
        # switch (never driven, still stuck, on a stop) has stopped there
        limit = t + MAX_DRIVE_S
        while vs[-1] * sign > 0.0:
            advance(self.brake_v, h)
            if t > limit:
                raise RuntimeError(f"the load did not stop within {MAX_DRIVE_S} s of full braking")
        k = len(ts) - 1
        if k > 0 and vs[k - 1] * sign > 0.0 and vs[k] * sign <= 0.0:
            dt = ts[k] - ts[k - 1]
            lam = vs[k - 1] / (vs[k - 1] - vs[k])
            acc = (vs[k] - vs[k - 1]) / dt
            s = lam * dt
            stop_mm = xs[k - 1] + (vs[k - 1] * s + 0.5 * acc * s * s) * 1e-3
            stop_t = ts[k - 1] + s
        else:
            stop_mm, stop_t = xs[k], ts[k]
        if record:
            for _ in range(int(round(self.params.sample_time / h))):  # the balance for one sample interval
                advance(self.hold_v, h)
            rows.append((t, rig.last_measurement, rig.truth, self.hold_v))
        return stop_mm, stop_t, np.array(ts), np.array(xs), np.array(vs), rows

    def error_mm(self, switch_s: float) -> float:
        """Signed stop error (mm) in the step's direction for `switch_s`."""
        return (self.run(switch_s)[0] - self.target_mm) * self.sign

    def trace(self, rows) -> Trace:
        """The recorded rows as a Trace (columns of TRACE_COLUMNS; a1, b2, balance NaN)."""
        n = len(rows)
        data = {c: np.full(n, np.nan) for c in TRACE_COLUMNS}
        for i, (t, m, truth, volts) in enumerate(rows):
            data["time_s"][i] = t
            data["reference_mm"][i] = self.target_mm
            data["position_mm"][i] = m.position_mm
            data["p1_kpa"][i] = m.p1_kpa
            data["p2_kpa"][i] = m.p2_kpa
            data["force_n"][i] = m.force_n
            data["u_prime_kpa"][i] = self.vm.u_prime_from_volts(*volts)
            data["u1_volts"][i], data["u2_volts"][i] = volts
            data["true_position_mm"][i] = truth.position_mm
            data["true_velocity_mm_s"][i] = truth.velocity_mm_s
            data["true_friction_n"][i] = truth.friction_n
        return Trace(data, self.h)


def minimum_time_step(
    params: RigParams,
    *,
    step_mm: float = 5.0,
    start_mm: float | None = None,
    direction: str = "up",
    seed: int | None = None,
    tolerance_pct: float = 2.0,
    span: str = "valve-map",
) -> MinimumTimeStep:
    """The minimum-time (bang-bang, one switch) step of `step_mm` on a twin of `params`.

    Parameters
    ----------
    params:
        Any `RigParams` (preset or variant).
    step_mm:
        Step size (mm), > 0; default 5 mm, the issue's reference step.
    start_mm:
        Rest position at the start (mm); default mid-stroke.  The target start +- step must
        lie inside the stroke.
    direction:
        ``"up"`` (lifting, filling the cap side) or ``"down"``.
    seed:
        Sensor-noise seed of the twin (the metrics use the true state; the trace's measured
        columns carry the noise); default 0.
    tolerance_pct:
        How close to the target (% of the step) the stop must lie for ``converged``.
    span:
        ``"valve-map"`` (the controllers' valve map limits) or ``"full"`` (each regulator
        0 or its top).

    Raises ValueError for bad arguments, or when the load cannot reach the target (e.g.
    too heavy to lift with the span's drive).
    """
    sign, step, y0, target, tol = _check_step(params, step_mm, start_mm, direction, tolerance_pct, span)
    bb = _BangBang(params, y0, target, sign, span, 0 if seed is None else int(seed))
    switch = _switch_time(bb, params, step, target, direction, step_mm)

    stop_mm, stop_t, ts, xs, _vs, rows = bb.run(switch, record=True)
    trace = bb.trace(rows)
    s_norm = (xs - y0) / (target - y0)
    t10 = crossing_time(ts, s_norm, 0.1, interpolate=True)
    t90 = crossing_time(ts, s_norm, 0.9, interpolate=True)
    stop_err = (stop_mm - target) * sign / step * 100.0
    upto = ts <= stop_t
    past = max(0.0, float(np.max((xs[upto] - target) * sign)), (stop_mm - target) * sign)
    return MinimumTimeStep(
        direction=direction,
        span=span,
        step_mm=step,
        start_mm=y0,
        target_mm=target,
        switch_time_s=switch,
        stop_time_s=stop_t,
        stop_mm=stop_mm,
        stop_error_pct=stop_err,
        overshoot_pct=past / step * 100.0,
        rise_time_s=t90 - t10,
        time_to_90_s=t90,
        converged=abs(stop_err) <= tol,
        tolerance_pct=tol,
        drive_kpa=bb.drive_kpa,
        brake_kpa=bb.brake_kpa,
        hold_kpa=bb.hold_kpa,
        trace=trace,
    )


def _check_step(
    params: RigParams, step_mm: float, start_mm: float | None, direction: str, tolerance_pct: float, span: str
) -> tuple[float, float, float, float, float]:
    """(sign, step, start, target, tolerance) of `minimum_time_step`'s arguments; TypeError / ValueError naming
    the bad one."""
    sign = _check_direction(direction)
    if not isinstance(params, RigParams):
        raise TypeError(f"params must be a RigParams, got {type(params).__name__}")
    step = float(step_mm)
    if not (math.isfinite(step) and step > 0):
        raise ValueError(f"step_mm must be finite and > 0, got {step_mm!r}")
    y0 = params.mid_stroke_mm if start_mm is None else float(start_mm)
    if not (math.isfinite(y0) and 0.0 <= y0 <= params.stroke_mm):
        raise ValueError(f"start_mm={start_mm!r} lies outside the stroke 0-{params.stroke_mm} mm")
    target = y0 + sign * step
    if not 0.0 < target < params.stroke_mm:
        raise ValueError(f"step_mm={step_mm!r} {direction} from {y0} mm leaves the stroke 0-{params.stroke_mm} mm")
    tol = float(tolerance_pct)
    if not (math.isfinite(tol) and tol > 0):
        raise ValueError(f"tolerance_pct must be finite and > 0, got {tolerance_pct!r}")
    if span not in SPANS:
        raise ValueError(f"span must be one of {', '.join(SPANS)}, got {span!r}")
    return sign, step, y0, target, tol


def _switch_time(bb: _BangBang, params: RigParams, step: float, target: float, direction: str, step_mm: float) -> float:
    """The switch time (s) whose stop lies closest to the target: bracketed (no switch stops short of the target,
    error < 0; the switch time doubled until it does not), then bisected."""
    lo, f_lo = 0.0, bb.error_mm(0.0)
    if f_lo >= 0.0:
        raise ValueError(f"the load moves past the target without driving: check step_mm={step_mm!r}")
    hi = 10.0 * bb.h
    f_hi = bb.error_mm(hi)
    while f_hi < 0.0:
        lo, f_lo = hi, f_hi
        hi *= 2.0
        if hi > MAX_DRIVE_S:
            raise ValueError(
                f"{params.name}: the load cannot reach {target:.2f} mm ({direction}) within {MAX_DRIVE_S} s of full "
                f"drive (u' = {bb.drive_kpa:.0f} kPa against a balance of {params.nominal_balance_kpa:.0f} kPa)"
            )
        f_hi = bb.error_mm(hi)
    while hi - lo > SWITCH_RESOLUTION_S and min(-f_lo, f_hi) > STOP_RESOLUTION * step:
        mid = 0.5 * (lo + hi)
        f_mid = bb.error_mm(mid)
        if f_mid < 0.0:
            lo, f_lo = mid, f_mid
        else:
            hi, f_hi = mid, f_mid
    return hi if f_hi <= -f_lo else lo


def rise_time_bound_s(
    params: RigParams, step_mm: float = 5.0, direction: str = "up", *, span: str = "valve-map"
) -> float:
    """The minimum-time 10-90 % rise time (s) of `minimum_time_step` from mid-stroke, cached per arguments.

    `params` is a frozen (hashable) `RigParams`, so the bound is computed once per plant,
    step, direction and span in a process.
    """
    return _rise_time_bound_cached(params, float(step_mm), direction, span)


@lru_cache(maxsize=64)
def _rise_time_bound_cached(params: RigParams, step_mm: float, direction: str, span: str) -> float:
    return minimum_time_step(params, step_mm=step_mm, direction=direction, span=span).rise_time_s
