"""The floor a sealed cylinder's stick-slip sets on tracking a sine (issue 22, item 4), and where its error lies.

`stick_slip` bounds positioning at rest; this bounds tracking: what the twin's physics lets the best command
found reach on issue 22's sines (8 mm @ 0.1 Hz, RMS goal 0.3 mm; 30 mm @ 0.5 Hz, max goal 2.0 mm), so a
controller's tracking error is also a ratio to it (`ratio_to_floor`).  Two strategies, both with knowledge no
controller has (the twin's own friction law, or its true position and stick state), so they bound from below
what a controller of the same kind reaches:

**The twin's own friction fed forward** (`oracle_feedforward_tracking`): the default self-tuner (from no
knowledge, the preview of issue 21), plus, each sample, the twin's friction law at the reference's velocity
one sample beyond the law's preview and the measured pressures (docs/rig.md: Coulomb + Stribeck + viscous,
Armstrong-Helouvry, Dupont & Canudas de Wit 1994, Sec. 2), over A1, in the direction of that velocity (the
classical model-based feed-forward, ibid. Sec. 5.2).  It is what any friction feed-forward can hope for: its
level and timing are the twin's.

**A staircase of breakaway pulses** (`pulse_staircase_tracking`): below the Stribeck velocity the seal's
friction falls as the load speeds up (slope up to 2 (Fs - Fc) / (vs sqrt(2e)) ~ 0.6 N s/mm on the nominal lip
seal, against 0.04 N s/mm of viscous friction), a negative damping that makes a 4.5 kg load unstable in
~7 ms, far inside one 36.5 ms sample: no sampled law can make it slide smoothly at the slow sine's 0-5 mm/s,
and a feed-forward rides the stick-slip.  What is left is to move in steps: from rest under the balance, the
pulse of the floor's table (`stick_slip.stick_slip_floor`'s `pulses`: 1-3 samples, moves of 2 um to ~1.3 mm)
whose move is nearest the error to the reference `lead_samples` ahead, whenever the load is stuck and that
error exceeds `tolerance_mm`; the balance otherwise.  It knows the true position and whether the seal is stuck.

Measured (`python benchmarks/tracking_floor.py`, the nominal lip seal, after 10 s of 30 s): docs/control.md,
"Friction", "The tracking floor".
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, cast

import numpy as np

from pneutune.control import SelfTuningController, ValveMap
from pneutune.experiments.runs import simulate_run
from pneutune.experiments.stick_slip import LVDT_STEP_MM, StickSlipFloor, _Plant
from pneutune.metrics import compute_metrics
from pneutune.reference import Reference
from pneutune.rig import RigParams


@dataclass(frozen=True)
class Tracking:
    """One strategy's tracking of one sine after `settle_s` (mm; the twin's true position against r)."""

    strategy: str  #: "oracle feed-forward" or "pulse staircase"
    amplitude_mm: float
    frequency_hz: float
    rms_error_mm: float
    max_error_mm: float
    sliding_pulses: int = 0  #: pulses fired while the load was in fact sliding (a wrong "stuck"; sensor only)


class _OracleFeedForward:
    """The default self-tuner plus the twin's own friction at the reference velocity (module docstring); the
    loop's Controller (start, observe, preview, step, mark_gap)."""

    def __init__(self, params: RigParams, inner: SelfTuningController) -> None:
        self.p = params
        self.inner = inner
        self.n = inner.preview_samples
        self.preview_samples = self.n + 1  # one sample beyond the law's: the velocity there
        self.psum_kpa = 0.0
        self.v_mm_s = 0.0
        self.limits = cast(tuple[float, float], inner.config.limits_kpa)  # resolved by the config

    def start(self, measurement: Any) -> None:
        self.inner.start(measurement)

    def observe(self, measurement: Any) -> None:
        self.psum_kpa = float(measurement.p1_kpa + measurement.p2_kpa)

    def preview(self, reference_ahead_mm: Any) -> None:
        ra = np.asarray(reference_ahead_mm, dtype=float)
        self.inner.preview(ra[: self.n])
        self.v_mm_s = float(ra[self.n] - ra[self.n - 1]) / self.p.sample_time if self.n else 0.0

    def mark_gap(self) -> None:
        self.inner.mark_gap()

    def step(self, reference_mm: float, position_mm: float) -> float:
        p = self.p
        u = self.inner.step(reference_mm, position_mm)
        v = abs(self.v_mm_s)
        if v == 0.0:
            return u
        fc = p.coulomb_n + p.coulomb_n_per_kpa * self.psum_kpa  # docs/rig.md, "Friction"
        fs = p.breakaway_n + p.breakaway_n_per_kpa * self.psum_kpa
        f_n = fc + (fs - fc) * math.exp(-((v / p.stribeck_velocity_mm_s) ** 2)) + p.viscous_n_s_m * v * 1e-3
        c = math.copysign(f_n / p.area_cap_mm2 * 1e3, self.v_mm_s)  # N over mm^2 -> kPa of u' (eqs. 1-3)
        lo, hi = self.limits
        return min(max(u + c, lo), hi)


def _check_sine(amplitude_mm: float, frequency_hz: float, duration_s: float, settle_s: float) -> None:
    for name, value in (("amplitude_mm", amplitude_mm), ("frequency_hz", frequency_hz)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    if not (math.isfinite(duration_s) and math.isfinite(settle_s) and 0 <= settle_s < duration_s):
        raise ValueError(f"settle_s must lie in [0, duration_s), got settle_s={settle_s!r}, duration_s={duration_s!r}")


def oracle_feedforward_tracking(
    params: RigParams,
    amplitude_mm: float,
    frequency_hz: float,
    *,
    seed: int = 0,
    duration_s: float = 30.0,
    settle_s: float = 10.0,
) -> Tracking:
    """The default self-tuner with the twin's own friction fed forward on a sine (module docstring)."""
    _check_sine(amplitude_mm, frequency_hz, duration_s, settle_s)
    vm = ValveMap.for_rig(params, choked=False)
    # the twin's friction replaces the default's own observed level (one feed-forward, the oracle's)
    inner = SelfTuningController(sample_time_s=params.sample_time, limits_kpa=vm.limits_kpa, friction_observer=False)
    ctrl = _OracleFeedForward(params, inner)
    tr = simulate_run(params, ctrl, vm, Reference("sine", amplitude_mm, frequency_hz), duration_s, seed=seed)
    m = compute_metrics(tr, settle_s=settle_s, stroke_mm=params.stroke_mm)
    return Tracking(
        "oracle feed-forward", amplitude_mm, frequency_hz, float(m["rms_error_mm"]), float(m["max_abs_error_mm"])
    )


def pulse_staircase_tracking(
    params: RigParams,
    floor: StickSlipFloor,
    amplitude_mm: float,
    frequency_hz: float,
    *,
    lead_samples: int = 6,
    tolerance_mm: float = 0.1,
    duration_s: float = 30.0,
    settle_s: float = 10.0,
    delay_s: float = 1.0,
    stick_from: str = "truth",
    seed: int = 0,
    rest_readings: int = 2,
    wait_samples: int = 1,
) -> Tracking:
    """A sine about `floor.position_mm` (starting after `delay_s`, as `Reference`) tracked by breakaway pulses
    of `floor`'s table (module docstring); with `stick_from` "truth" the twin's true position and stick state
    are used (the bound).  With "sensor" (issue 22: what a controller can do), both come from the noisy LVDT
    (noise `seed`): stuck when `wait_samples` samples have passed since the last pulse ended and the last
    `rest_readings` readings lie within 3 sigma of the noise + one ADC step, the position their mean.
    Measured (seeds 0-2, lead 6): `wait_samples` 0 fires 15-17 pulses a run on a load still sliding out of the
    last one (1.22-1.53 mm RMS), 1 none (0.44-0.51 mm); `rest_readings` 3-4 slows the staircase (1.17-2.25 mm)."""
    _check_sine(amplitude_mm, frequency_hz, duration_s, settle_s)
    if stick_from not in ("truth", "sensor"):
        raise ValueError(f"stick_from must be 'truth' or 'sensor', got {stick_from!r}")
    for name, v, lo in (("rest_readings", rest_readings, 1), ("wait_samples", wait_samples, 0)):
        if isinstance(v, bool) or int(v) != v or v < lo:
            raise ValueError(f"{name} must be a whole number >= {lo}, got {v!r}")
    if not floor.pulses[0] or not floor.pulses[1]:
        raise ValueError("pulse_staircase_tracking needs a floor with pulses each way (a plant with stiction)")
    if isinstance(lead_samples, bool) or int(lead_samples) != lead_samples or lead_samples < 0:
        raise ValueError(f"lead_samples must be a whole number >= 0, got {lead_samples!r}")
    if not (math.isfinite(tolerance_mm) and tolerance_mm >= 0):
        raise ValueError(f"tolerance_mm must be a finite number >= 0, got {tolerance_mm!r}")
    plant = _Plant(params, floor.position_mm)
    sensor = stick_from == "sensor"
    reading = plant.rig.reset(position_mm=floor.position_mm, seed=seed).position_mm if sensor else math.nan
    still_mm = 3.0 * params.position_noise_mm + LVDT_STEP_MM
    readings: list[float] = []
    since = wait_samples  # samples since the last pulse ended
    sliding = 0
    ts = params.sample_time
    tables = {1: floor.pulses[0], -1: floor.pulses[1]}
    w = 2.0 * math.pi * frequency_hz

    def ref(t: float) -> float:
        return floor.position_mm + (amplitude_mm * math.sin(w * (t - delay_s)) if t > delay_s else 0.0)

    n = int(round(duration_s / ts))
    errors = np.empty(n)
    queue: list[float] = []
    for k in range(n):
        y = plant.rig.truth.position_mm
        readings = (readings + [reading])[-rest_readings:]
        if sensor:
            stuck = since >= wait_samples and len(readings) == rest_readings
            stuck = stuck and max(readings) - min(readings) < still_mm
            y = sum(readings) / len(readings)
        else:
            stuck = plant.rig.mode == 0
        if not queue and stuck:  # stuck: the next step of the staircase
            e = ref((k + lead_samples) * ts) - y
            if abs(e) > tolerance_mm:
                sign = 1 if e > 0 else -1
                samples, height, _ = min(tables[sign], key=lambda q: abs(abs(e) - q[2]))
                queue = [plant.hold + sign * height] * samples
                sliding += plant.rig.mode != 0
        since = 0 if queue else since + 1
        reading = plant.step(queue.pop(0) if queue else plant.hold).position_mm
        errors[k] = plant.rig.truth.position_mm - ref((k + 1) * ts)
    after = errors[np.arange(1, n + 1) * ts >= settle_s]
    return Tracking(
        "pulse staircase",
        amplitude_mm,
        frequency_hz,
        float(np.sqrt(np.mean(after * after))),
        float(np.max(np.abs(after))),
        sliding,
    )


def ratio_to_floor(value_mm: float, floor_mm: float) -> float:
    """A tracking error as a multiple of the floor's (`value_mm` / `floor_mm`); NaN when the floor is not > 0."""
    return float(value_mm / floor_mm) if floor_mm > 0 else math.nan


def error_by_phase(
    trace: Any, frequency_hz: float, *, delay_s: float = 1.0, settle_s: float = 10.0, bins: int = 20
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(phase bin starts, RMS error mm, mean error mm) of a sine run's y - r after `settle_s`, by the reference's
    phase (0 at its rising zero crossing, `delay_s` after the start as `Reference`; the reversals at 0.25 and
    0.75): where on the sine the error lies (issue 22's question 1: at the reversals, or all along)."""
    if isinstance(bins, bool) or int(bins) != bins or bins < 1:
        raise ValueError(f"bins must be a whole number >= 1, got {bins!r}")
    t = np.asarray(trace.data["time_s"])
    e = np.asarray(trace.data["true_position_mm"]) - np.asarray(trace.data["reference_mm"])
    keep = t >= settle_s
    phase = ((t[keep] - delay_s) * frequency_hz) % 1.0
    idx = np.minimum((phase * bins).astype(int), bins - 1)
    ek = e[keep]
    rms = np.array([np.sqrt(np.mean(ek[idx == b] ** 2)) if np.any(idx == b) else math.nan for b in range(bins)])
    mean = np.array([np.mean(ek[idx == b]) if np.any(idx == b) else math.nan for b in range(bins)])
    return np.arange(bins) / bins, rms, mean
