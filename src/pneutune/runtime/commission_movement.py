"""The start of a commissioning (phases 1-3 of `pneutune.runtime.commission`'s docstring): the load at rest, each
regulator alone, the lift-off — the wiring checks before any balance is known — and the steps every phase is made
of on the loop's `PhaseRunner` (begin, hold, check, fault).  `MovementTest` is the part of
`pneutune.runtime.commission_phases.Commissioner` that owns them; the later phases are the `Commissioner`'s.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, NoReturn

import numpy as np

from pneutune.loop.phases import Output, PhaseRunner, hold
from pneutune.runtime.commission_settings import CommissionFault, CommissionResult, CommissionSettings

if TYPE_CHECKING:
    from pneutune.devices import Regulator
    from pneutune.runtime.config import RigConfig, SupervisorConfig


def _moved(mm: float, y0: float = math.nan) -> Callable[[dict], bool]:
    """A phase's stop: the position has moved more than `mm` from `y0` (default: its first finite reading)."""
    first = [y0]

    def until(row: dict) -> bool:
        y = row.get("position_mm", math.nan)
        if not math.isfinite(y):
            return False
        if math.isnan(first[0]):
            first[0] = y
            return False
        return abs(y - first[0]) > mm

    return until


def _mean(rows: list[dict], key: str) -> float:
    v = np.array([r.get(key, math.nan) for r in rows], dtype=float)
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else math.nan


def _std(rows: list[dict], key: str) -> float:
    v = np.array([r.get(key, math.nan) for r in rows], dtype=float)
    v = v[np.isfinite(v)]
    return float(v.std()) if v.size > 1 else math.nan


class MovementTest:
    """The phase steps and the movement test (module docstring); `Commissioner.__init__` sets the attributes below."""

    params: Any  #: the cylinder preset with the rig TOML's overrides (`RigParams`)
    config: RigConfig  #: the rig TOML
    period_s: float  #: the sample time (s)
    settings: CommissionSettings
    regulator: Regulator  #: the regulators' volts <-> set-point map
    rod_gain: float  #: the rod gain of eq. (3): u' = p1 - p2 / rod gain
    p_top_kpa: float  #: the ramps' top set-point (kPa)
    result: CommissionResult
    runner: PhaseRunner | None  #: the loop driving the phases (made by `run`)
    on_phase: Callable[[str, str], None] | None
    on_sample: Callable[[dict], None] | None
    _phase: dict | None  #: the phase running (its entry of `result.phases`)
    _run_sup_config: SupervisorConfig  #: the rig TOML's supervisor settings (a run's)

    # ------------------------------------------------------------------ the phases on the loop's runner

    @property
    def _loop(self) -> PhaseRunner:
        assert self.runner is not None, "the phases run inside Commissioner.run"
        return self.runner

    def _begin(self, name: str, what: str) -> None:
        self._close_phase()
        n = self._loop.samples
        self._phase = {
            "name": name,
            "start_s": self._loop.last_time_s + self.period_s if n else 0.0,
            "first_row": n,
            "what": what,
        }
        self.result.phases.append(self._phase)
        if self.on_phase is not None:
            self.on_phase(name, what)

    def _close_phase(self) -> None:
        if self._phase is not None:
            self._phase["end_s"] = self._loop.last_time_s
            self._phase["rows"] = self._loop.samples - self._phase["first_row"]

    def _on_row(self, row: dict) -> None:
        if self._phase is not None:
            self._phase["rows"] = self._loop.samples - self._phase["first_row"]
        if self.on_sample is not None:
            self.on_sample(row)

    def _fault(self, check: str, message: str) -> NoReturn:
        """Stop at the safe state with `message` (the same sample's outputs), logged as the last row."""
        self._loop.abort(message)
        raise CommissionFault(check, message)

    def _volts(self, p1_kpa: float, p2_kpa: float) -> tuple[float, float]:
        reg = self.regulator
        return reg.volts(min(max(p1_kpa, 0.0), reg.p_max_kpa)), reg.volts(min(max(p2_kpa, 0.0), reg.p_max_kpa))

    def _u_prime_of(self, u1_volts: float, u2_volts: float) -> float:
        """The differential set-point u' = p1 - p2 / rod gain (eq. 3) two regulator voltages ask for (kPa)."""
        return self.regulator.setpoint_kpa(u1_volts) - self.regulator.setpoint_kpa(u2_volts) / self.rod_gain

    def _n(self, seconds: float) -> int:
        return max(1, int(round(seconds / self.period_s)))

    def _hold(self, p1_kpa: float, p2_kpa: float, seconds: float, watch_mm: float | None = None) -> list[dict]:
        """Hold two set-points for `seconds`; with `watch_mm`, stop early (returning) once the position moves that
        far."""
        return self._loop.drive(
            hold(*self._volts(p1_kpa, p2_kpa)), self._n(seconds), None if watch_mm is None else _moved(watch_mm)
        )

    def _check(self, name: str, ok: bool, **numbers) -> None:
        self.result.checks.append({"check": name, "ok": bool(ok), **{k: float(v) for k, v in numbers.items()}})

    def _rest(self) -> dict:
        s = self.settings
        self._begin("rest", "both regulators vented; the load must rest on its bottom stop; sensor noise")
        rows = self._hold(0.0, 0.0, s.rest_s)
        tail = rows[len(rows) // 2 :]
        y = _mean(tail, "position_mm")
        band = self._run_sup_config.stop_band_mm
        if not (math.isfinite(y) and abs(y) <= max(band, s.motion_mm)):
            self._fault(
                "rest",
                f"the load reads {y:.2f} mm with both regulators vented, not on its bottom stop (0 mm): "
                "commissioning starts with the load at rest on the bottom stop; check the LVDT's zero "
                "([sensors.position] lo/hi, v_lo/v_hi) or lower the load",
            )
        out = {
            "position_mm": y,
            "p1_kpa": _mean(tail, "p1_kpa"),
            "p2_kpa": _mean(tail, "p2_kpa"),
            "noise": {
                "position_mm": _std(tail, "position_mm"),
                "p1_kpa": _std(tail, "p1_kpa"),
                "p2_kpa": _std(tail, "p2_kpa"),
                "force_n": _std(tail, "force_n"),
            },
        }
        self._check("rest on the bottom stop", True, position_mm=y)
        return out

    def _pressure_step(self, reg: int, base: tuple[float, float], before: dict) -> dict:
        """Step regulator `reg` (1 or 2) by test_kpa from the set-points `base`; check its own chamber follows."""
        s = self.settings
        p = list(base)
        p[reg - 1] += s.test_kpa
        rows = self._hold(p[0], p[1], s.settle_s, watch_mm=s.motion_mm)
        tail = rows[-max(1, self._n(0.25)) :]
        after = {
            "p1_kpa": _mean(tail, "p1_kpa"),
            "p2_kpa": _mean(tail, "p2_kpa"),
            "position_mm": _mean(tail, "position_mm"),
        }
        own, other = (f"p{reg}", f"p{3 - reg}")
        d_own = after[f"{own}_kpa"] - before[f"{own}_kpa"]
        d_other = after[f"{other}_kpa"] - before[f"{other}_kpa"]
        dy = rows[-1].get("position_mm", math.nan) - before["position_mm"]
        step = s.test_kpa
        follows, crosses = d_own >= s.follow_fraction * step, d_other >= s.cross_fraction * step
        self._check(
            f"regulator {reg} alone",
            follows and not crosses and abs(dy) <= s.motion_mm,
            step_kpa=step,
            **{f"d{own}_kpa": d_own, f"d{other}_kpa": d_other},
            dy_mm=dy,
        )
        what = f"raising regulator {reg} alone by {step:g} kPa"
        nums = f"({own} {d_own:+.0f} kPa, {other} {d_other:+.0f} kPa)"
        if abs(dy) > s.motion_mm:
            if reg == 2 and dy > 0:
                self._fault(
                    "cylinder-lines",
                    f"{what} lifted the load {dy:+.1f} mm: raising P2 must press it down — "
                    "cylinder lines swapped (cap and rod tubing crossed)?",
                )
            self._fault(
                "motion",
                f"{what} moved the load {dy:+.1f} mm with a differential far below any balance: "
                "cylinder lines crossed or a transducer on the wrong port?",
            )
        if crosses and not follows:
            self._fault(
                "pressure-sensors",
                f"{what} raised {other}, not {own} {nums}: pressure transducers swapped "
                f"(the p1 and p2 inputs, [sensors.p1] / [sensors.p2] ain) or the lines at the regulators crossed?",
            )
        if not follows:
            self._fault(
                f"regulator-{reg}",
                f"{what} raised neither chamber {nums}: regulator {reg} unplugged or "
                f"unpowered (DAC{self.config.regulators.u1_dac if reg == 1 else self.config.regulators.u2_dac} "
                f"wiring, [regulators] u{reg}_dac), its line off, or no supply?",
            )
        if crosses:
            self._fault(
                "pressure-sensors",
                f"{what} raised both chambers {nums}: the lines teed together, a leak "
                "across the piston, or both transducers on one line?",
            )
        return after

    def _movement_test(self, rest: dict) -> None:
        s = self.settings
        self._begin("regulator-2", f"regulator 2 alone: +{s.test_kpa:g} kPa; p2 must follow, p1 not")
        after2 = self._pressure_step(2, (0.0, 0.0), rest)
        self._begin("regulator-1", f"regulator 1 alone: +{s.test_kpa:g} kPa; p1 must follow, p2 not")
        self._pressure_step(1, (0.0, s.test_kpa), after2)

    def _ramp(self, reg: int, hold_kpa: float, y0: float) -> tuple[dict | None, float]:
        """Ramp regulator `reg`'s set-point from hold_kpa up to p_top with the other held; stop at motion.

        Returns (the row where the load moved, or None) and the set-point reached (kPa).  The set-point climbs
        one step per sample read (a missed read holds the safe state, and the ramp waits).
        """
        s = self.settings
        dp = s.ramp_kpa_s * self.period_s
        state = {"sp": hold_kpa}

        def law(row: dict) -> Output:
            state["sp"] = min(state["sp"] + dp, self.p_top_kpa)
            p = [hold_kpa, hold_kpa]
            p[reg - 1] = state["sp"]
            return Output(*self._volts(*p))

        moved = _moved(s.motion_mm, y0)
        steps = int(math.ceil((self.p_top_kpa - hold_kpa) / dp)) + 1
        rows = self._loop.drive(law, 2 * steps + self._n(1.0), lambda row: moved(row) or state["sp"] >= self.p_top_kpa)
        if rows and moved(rows[-1]):
            return rows[-1], state["sp"]
        # give the chamber time to reach the top set-point before calling it blocked
        p = [hold_kpa, hold_kpa]
        p[reg - 1] = state["sp"]
        rows = self._loop.drive(hold(*self._volts(*p)), self._n(s.settle_s), moved)
        if rows and moved(rows[-1]):
            return rows[-1], state["sp"]
        return None, state["sp"]

    def _liftoff(self, rest: dict) -> dict:
        s = self.settings
        y0 = rest["position_mm"]
        self._begin(
            "lift-off",
            f"regulator 1 ramps alone at {s.ramp_kpa_s:g} kPa/s (regulator 2 at {s.test_kpa:g} kPa) "
            "until the load moves: up, and read up",
        )
        row, sp = self._ramp(1, s.test_kpa, y0)
        if row is not None:
            dy = row["position_mm"] - y0
            self._check("raising P1 lifts the load", dy > 0, dy_mm=dy, p1_setpoint_kpa=sp)
            if dy < 0:
                self._fault(
                    "lvdt-sign",
                    f"raising P1 made the position read {dy:+.2f} mm, below the bottom stop the load "
                    "rests on: the LVDT reads reversed (its sign: [sensors.position] lo/hi or v_lo/v_hi swapped, "
                    "or its wiring)?",
                )
            return row
        self._check("raising P1 lifts the load", False, p1_setpoint_kpa=sp)
        # nothing moved: the lines crossed (P1 presses the load down), or the load blocked
        self._begin(
            "lift-off-p2",
            f"regulator 1 reached {sp:.0f} kPa without motion: regulator 2 ramps alone "
            "(crossed cylinder lines lift the load now)",
        )
        self._hold(s.test_kpa, s.test_kpa, s.settle_s)
        row2, sp2 = self._ramp(2, s.test_kpa, y0)
        if row2 is not None:
            dy = row2["position_mm"] - y0
            self._check("raising P2 moves the load down", False, dy_mm=dy, p2_setpoint_kpa=sp2)
            self._fault(
                "cylinder-lines",
                f"raising P1 to {sp:.0f} kPa did not lift the load but raising P2 to {sp2:.0f} kPa "
                f"moved it ({dy:+.2f} mm): cylinder lines swapped (cap and rod tubing crossed)?"
                + (" The position also read below the stop: LVDT reversed too?" if dy < 0 else ""),
            )
        lift_n = (sp - s.test_kpa / self.rod_gain) * self.params.area_cap_mm2 * 1e-3
        self._fault(
            "blocked",
            f"the load did not move with P1 at {sp:.0f} kPa against P2 at {s.test_kpa:g} kPa "
            f"(a net lift of {lift_n:.0f} N), nor with P2 raised to {sp2:.0f} kPa: the load is blocked "
            "(clamp, lock, end-stop screw), the supply too low, or the LVDT not coupled to the rod?",
        )
        raise AssertionError("unreachable")  # pragma: no cover
