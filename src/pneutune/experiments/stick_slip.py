"""The floor a sealed cylinder's stick-slip sets: the smallest repeatable move and the steady error (issue 22).

As `minimum_time` bounds a controller's rise time, this bounds its positioning: what no controller sampled
at the rig's Ts can beat on the twin, whatever its design.  A controller's steady error is then also a ratio
to this floor.

**Derivation.**  A stuck piston holds any net force up to the breakaway level Fs; once free, the seal drops
to its Coulomb level Fc (Stribeck curve, Armstrong-Helouvry, Dupont & Canudas de Wit 1994, Sec. 2.2), and
the excess Fs - Fc accelerates the load.  What stops it within the slip is the air: with both chambers
closed for the slip's duration (the regulators' flow is slow against it), the chamber energy balance of
docs/rig.md (Richer & Hurmuzlu 2000) with qm = 0 gives dp_i = -+ n p_i A_i dx / V_i, i.e. a pneumatic spring

    k = n (p1_abs A1^2 / V1 + p2_abs A2^2 / V2)                        (N/m; V1 = V01 + A1 x, V2 = V02 + A2 (L - x))

A mass released on a spring from a force excess Fs - Fc against a constant Coulomb level travels twice the
static deflection before its velocity returns to zero (the classic stick-slip jump; Armstrong-Helouvry et
al. 1994, Sec. 3.2, eq. for the slip of a spring-driven mass):

    slip = 2 (Fs - Fc) / k

and sticks again there (the force 2 Fc - Fs left is within +-Fs).  That is the move a **slow approach**
makes — a controller raising its force slowly until the load breaks free, then releasing it at once:
its smallest move, whatever its gains.  A move smaller than the slip needs the force taken away *during*
the slip: a **breakaway pulse** — the command raised for whole samples, then back to the balance — whose
move shrinks with its height down to the smallest pulse that still breaks the seal free.

**The floor, by simulation.**  `stick_slip_floor` runs both strategies on the twin at the controller's
sample rate (the command changes only at samples, through the valve map, from the load at rest at
`position_mm` held by the balance), each way: the slow approach as a ramp of `ramp_kpa_s` until the load
has moved, then the balance; the pulses over a grid of heights and of 1 to `max_pulse_samples` samples,
each repeated `repeats` times from where the last left the load.  A pulse is *repeatable* when every
repeat moves the load by within `REPEAT_TOLERANCE` of their median and leaves it stuck.  The smallest
repeatable move is the least median move over the repeatable pulses.

**The steady error the stick-slip allows** (`steady_error_floor_mm`): half the smallest repeatable move —
a controller that corrects an error by one such move can always get within half of it; a smaller error
cannot be corrected by a single move, since no move is smaller.  (Two moves, away and back, of sizes
differing by the error could do better, but only with a map of move size against pulse accurate to that
difference; `repeat_spread_mm` is the variation of the smallest move, what such a map would fight.)

**The check in closed loop** (`pulse_positioning`): a loop on the noisy LVDT, averaged at rest, that applies
the pulse of the floor's table whose move is nearest the error, until none brings the load closer; its final
errors are what a controller that knows the pulses reaches (docs/rig.md has the numbers).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from pneutune.control import ValveMap
from pneutune.devices import P_ATM_KPA_ABS
from pneutune.rig import Rig, RigParams, core

#: A pulse is repeatable when every repeat moves within this fraction of the repeats' median.
REPEAT_TOLERANCE = 0.25
#: A move smaller than this (mm) is no move (the LVDT's ADC step is 4.6 um).
MOVE_FLOOR_MM = 0.001
#: The LVDT's ADC step (mm): 16 bit over +-10 V on the nominal transducer (docs/rig.md, "Sensors").
LVDT_STEP_MM = 0.0046
#: Samples held at the balance after a pulse for the load to come to rest (and to check it stays).
SETTLE_SAMPLES = 30


@dataclass(frozen=True)
class Strategy:
    """One direction's result of one strategy (module docstring)."""

    direction: str  #: "up" or "down"
    move_mm: float  #: median move of the repeats (mm, > 0 in the direction); NaN when none was repeatable
    spread_mm: float  #: largest minus smallest move of the repeats (mm)
    height_kpa: (
        float  #: u' above (up) or below (down) the balance while driving (kPa); the ramp's top for the slow approach
    )
    samples: int  #: samples the pulse lasted (the ramp's samples for the slow approach)


@dataclass(frozen=True)
class StickSlipFloor:
    """The stick-slip floor of one plant at one position (module docstring); forces N, moves mm."""

    position_mm: float  #: where the load rests (mm)
    coulomb_n: float  #: the twin's Coulomb level at the resting pressures (N)
    breakaway_n: float  #: the twin's breakaway level at the resting pressures (N)
    stiffness_n_mm: float  #: pneumatic stiffness k of the closed chambers at rest (N/mm)
    slip_mm: float  #: 2 (Fs - Fc) / k, the analytic stick-slip jump (mm)
    slow: tuple[Strategy, Strategy]  #: the slow approach, up and down (simulated)
    pulse: tuple[Strategy, Strategy]  #: the smallest repeatable breakaway pulse, up and down (simulated)
    sample_time: float  #: the controller's sample interval (s)
    #: per direction (up, down): every repeatable pulse found, (samples, height kPa, median move mm)
    pulses: tuple[tuple[tuple[int, float, float], ...], tuple[tuple[int, float, float], ...]] = ((), ())

    @property
    def min_move_mm(self) -> float:
        """The smallest repeatable move (mm): the larger of the two directions' smallest, over both strategies."""
        per_dir = [
            min(s.move_mm, p.move_mm) if p.move_mm == p.move_mm else s.move_mm
            for s, p in zip(self.slow, self.pulse, strict=True)
        ]
        return float(max(per_dir))  # NaN for a plant without stiction (its strategies are NaN)

    @property
    def steady_error_floor_mm(self) -> float:
        """Half the smallest repeatable move (mm): the steady error the stick-slip allows (module docstring)."""
        return 0.5 * self.min_move_mm

    @property
    def repeat_spread_mm(self) -> float:
        """Spread of the smallest repeatable pulse's moves (mm), the larger direction."""
        return float(max(p.spread_mm for p in self.pulse))


def pneumatic_stiffness_n_mm(params: RigParams, position_mm: float, p1_kpa: float, p2_kpa: float) -> float:
    """k = n (p1_abs A1^2 / V1 + p2_abs A2^2 / V2) (N/mm) of the closed chambers at `position_mm` (module docstring)."""
    a1, a2 = params.area_cap_mm2 * 1e-6, params.area_rod_mm2 * 1e-6
    v1 = params.dead_volume_cap_cm3 * 1e-6 + a1 * position_mm * 1e-3
    v2 = params.dead_volume_rod_cm3 * 1e-6 + a2 * (params.stroke_mm - position_mm) * 1e-3
    p1, p2 = (p1_kpa + P_ATM_KPA_ABS) * 1e3, (p2_kpa + P_ATM_KPA_ABS) * 1e3
    return params.polytropic_n * (p1 * a1 * a1 / v1 + p2 * a2 * a2 / v2) * 1e-3


class _Plant:
    """The twin at rest at a position under the balance, driven at the controller's samples."""

    def __init__(self, params: RigParams, position_mm: float) -> None:
        self.vm = ValveMap.for_rig(params, choked=False)
        self.rig = Rig(params, seed=0)
        self.rig.reset(position_mm=position_mm)
        self.hold = self.rig.balance_kpa

    def step(self, u_kpa: float) -> Any:
        """One sample at `u_kpa`; the reading (the LVDT's noisy position among it)."""
        return self.rig.step(*self.vm.volts(u_kpa))

    def settle(self) -> bool:
        """Hold the balance `SETTLE_SAMPLES` samples; True when the load ends stuck, unmoved over the last third."""
        xs = []
        for _ in range(SETTLE_SAMPLES):
            self.step(self.hold)
            xs.append(self.rig.truth.position_mm)
        tail = xs[-SETTLE_SAMPLES // 3 :]
        return self.rig.mode == 0 and max(tail) - min(tail) < 1e-9


def _pulse(params: RigParams, position_mm: float, sign: float, height: float, samples: int, repeats: int):
    """Moves (mm, signed by the direction) of `repeats` identical pulses, or None if one did not settle."""
    plant = _Plant(params, position_mm)
    moves = []
    for _ in range(repeats):
        x0 = plant.rig.truth.position_mm
        for _ in range(samples):
            plant.step(plant.hold + sign * height)
        if not plant.settle():
            return None
        moves.append(sign * (plant.rig.truth.position_mm - x0))
    return moves


def _slow(
    params: RigParams, position_mm: float, sign: float, ramp_kpa_s: float, repeats: int, detect_mm: float
) -> Strategy:
    """The slow approach (module docstring), `repeats` times from where the last left the load: the ramp stops
    when the *measured* position has moved `detect_mm` from its reading at the start (what a controller sees)."""
    plant = _Plant(params, position_mm)
    ts = params.sample_time
    moves, tops, counts = [], [], []
    for _ in range(repeats):
        x0 = plant.rig.truth.position_mm
        y0 = plant.rig.last_measurement.position_mm
        k = 0
        while abs(plant.rig.last_measurement.position_mm - y0) < detect_mm and k < int(60.0 / ts):
            k += 1
            plant.step(plant.hold + sign * ramp_kpa_s * ts * k)
        tops.append(ramp_kpa_s * ts * k)
        counts.append(k)
        plant.settle()
        moves.append(sign * (plant.rig.truth.position_mm - x0))
    return Strategy(
        "up" if sign > 0 else "down",
        float(np.median(moves)),
        float(max(moves) - min(moves)),
        float(np.median(tops)),
        int(np.median(counts)),
    )


def _scan(
    params: RigParams,
    position_mm: float,
    sign: float,
    heights: np.ndarray,
    max_samples: int,
    repeats: int,
    table_heights: int,
) -> tuple[Strategy, list[tuple[int, float, float]]]:
    """(the smallest repeatable pulse, the table of repeatable pulses (samples, height kPa, median move mm)):
    per pulse width, the heights upward from the grid's bottom until `table_heights` repeatable ones."""
    best = Strategy("up" if sign > 0 else "down", math.nan, math.nan, math.nan, 0)
    table: list[tuple[int, float, float]] = []
    for samples in range(1, max_samples + 1):
        first = True
        for h in heights:
            moves = _pulse(params, position_mm, sign, float(h), samples, repeats)
            if moves is None or min(moves) < MOVE_FLOOR_MM:
                if first:
                    continue
                break  # past the repeatable range (the load no longer settles within the hold)
            med = float(np.median(moves))
            if max(abs(m - med) for m in moves) > REPEAT_TOLERANCE * med:
                continue
            table.append((samples, float(h), med))
            if first and not med >= best.move_mm:  # NaN-safe: the first repeatable pulse, then smaller moves
                best = Strategy(best.direction, med, float(max(moves) - min(moves)), float(h), samples)
            first = False
            if len([t for t in table if t[0] == samples]) >= table_heights:
                break
    return best, table


def stick_slip_floor(
    params: RigParams,
    position_mm: float | None = None,
    *,
    ramp_kpa_s: float = 20.0,
    max_pulse_samples: int = 3,
    repeats: int = 4,
    command_step_kpa: float = 0.5,
    table_heights: int = 8,
    detect_mm: float | None = None,
) -> StickSlipFloor:
    """The stick-slip floor of `params` at `position_mm` (default mid-stroke): module docstring.

    The pulse heights step by `command_step_kpa` (the command's resolution: a 12-bit DAC over 0-5 V through
    the VY1100's 220 kPa/V is 0.27 kPa; 0.5 kPa leaves a factor of two for the regulator's own
    repeatability) upward from 0.8 x the static threshold Fs / A1 (the u' step that would just break the seal
    free at steady state), `table_heights` repeatable heights per width kept in `pulses`.  The slow approach
    releases when the measured position has moved `detect_mm` (default three LVDT noise deviations plus
    one ADC step: what a controller can tell from noise).  ValueError names a
    bad argument; a plant without stiction gets NaN levels and moves (no floor from friction).
    """
    pos = params.mid_stroke_mm if position_mm is None else float(position_mm)
    if not (math.isfinite(pos) and 0.0 < pos < params.stroke_mm):
        raise ValueError(f"position_mm must lie inside the stroke 0-{params.stroke_mm:g} mm, got {position_mm!r}")
    for name, value in (("ramp_kpa_s", ramp_kpa_s), ("command_step_kpa", command_step_kpa)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    for name, whole in (
        ("max_pulse_samples", max_pulse_samples),
        ("repeats", repeats),
        ("table_heights", table_heights),
    ):
        if isinstance(whole, bool) or int(whole) != whole or whole < 1:
            raise ValueError(f"{name} must be a whole number >= 1, got {whole!r}")
    plant = _Plant(params, pos)
    truth = plant.rig.truth
    state = plant.rig.state
    p1 = state[core.P1] * 1e-3 - P_ATM_KPA_ABS  # the true chamber pressures (gauge), not the noisy reading
    p2 = state[core.P2] * 1e-3 - P_ATM_KPA_ABS
    s = float(p1 + p2)
    fc = params.coulomb_n + params.coulomb_n_per_kpa * s
    fs = params.breakaway_n + params.breakaway_n_per_kpa * s
    k = float(pneumatic_stiffness_n_mm(params, truth.position_mm, p1, p2))
    if not params.stiction:
        nan = Strategy("up", math.nan, math.nan, math.nan, 0)
        return StickSlipFloor(pos, fc, fs, k, 0.0, (nan, nan), (nan, nan), params.sample_time)
    threshold = fs / params.area_cap_mm2 * 1e3
    grid = np.arange(0.8 * threshold, 8.0 * threshold, command_step_kpa)
    detect = 3.0 * params.position_noise_mm + LVDT_STEP_MM if detect_mm is None else float(detect_mm)
    slow = tuple(_slow(params, pos, sg, ramp_kpa_s, repeats, detect) for sg in (1.0, -1.0))
    scans = [_scan(params, pos, sg, grid, int(max_pulse_samples), repeats, int(table_heights)) for sg in (1.0, -1.0)]
    pulse = (scans[0][0], scans[1][0])
    tables = (tuple(scans[0][1]), tuple(scans[1][1]))
    return StickSlipFloor(pos, fc, fs, k, 2.0 * (fs - fc) / k, slow, pulse, params.sample_time, tables)  # type: ignore[arg-type]


@dataclass(frozen=True)
class Positioning:
    """The closed-loop check of the floor (`pulse_positioning`): one target."""

    offset_mm: float  #: target relative to the start (mm)
    error_mm: float  #: true final error, target - true position (mm)
    measured_error_mm: float  #: the final error as the averaged LVDT reads it (mm)
    moves: int  #: pulses applied


def pulse_positioning(
    params: RigParams,
    floor: StickSlipFloor,
    offsets_mm: tuple[float, ...] = (0.5, -0.2, 0.05, -0.02, 0.01, 0.3),
    *,
    average: int = 8,
    max_moves: int = 40,
    seed: int = 1,
) -> list[Positioning]:
    """Closed loop on the LVDT with the floor's pulses: from rest at the floor's position, for each target in
    turn (offsets from the start), read the position averaged over `average` samples at rest; while a pulse of
    `floor.pulses` would bring the load closer, apply the one whose move is nearest the error (overshooting
    by less than the error is allowed), hold the balance until the load rests, read again.  The final true errors
    check the floor by simulation: what a controller that knows the pulses reaches, with the sensor's noise.
    """
    if not floor.pulses[0] or not floor.pulses[1]:
        raise ValueError("pulse_positioning needs a floor with pulses each way (a plant with stiction)")
    if isinstance(average, bool) or int(average) != average or average < 1:
        raise ValueError(f"average must be a whole number >= 1, got {average!r}")
    plant = _Plant(params, floor.position_mm)
    plant.rig.reset(position_mm=floor.position_mm, seed=seed)
    start = plant.rig.truth.position_mm
    tables = {1: floor.pulses[0], -1: floor.pulses[1]}

    def read() -> float:
        ys = []
        for _ in range(int(average)):
            plant.step(plant.hold)
            ys.append(plant.rig.last_measurement.position_mm)
        return float(np.mean(ys))

    out = []
    for off in offsets_mm:
        target = start + off
        moves = 0
        while True:
            e = target - read()
            sign = 1 if e > 0 else -1
            samples, height, move = min(tables[sign], key=lambda t: abs(abs(e) - t[2]))
            if not abs(abs(e) - move) < abs(e) or moves >= max_moves:  # no pulse brings the load closer
                break
            for _ in range(samples):
                plant.step(plant.hold + sign * height)
            plant.settle()
            moves += 1
        out.append(Positioning(off, target - plant.rig.truth.position_mm, e, moves))
    return out
