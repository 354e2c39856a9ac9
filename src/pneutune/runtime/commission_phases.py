"""The phases of `pneutune commission` (described in `pneutune.runtime.commission`'s docstring and
docs/commissioning.md): `Commissioner` runs them as laws on the loop's `PhaseRunner`, each bounded by
`CommissionSettings`, a failed check ending it with a `CommissionFault`.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from typing import Any, NoReturn

import numpy as np

from pneutune.devices import GRAVITY_M_S2
from pneutune.loop.clock import Clock, FakeClock
from pneutune.loop.phases import Output, PhaseRunner, PhaseStopped, hold
from pneutune.runtime.backends import Backend
from pneutune.runtime.commission_fit import _fit, _order_selection, session_valve_map
from pneutune.runtime.commission_settings import CommissionFault, CommissionResult, CommissionSettings
from pneutune.runtime.log import RunLogger
from pneutune.runtime.supervisor import Supervisor, implausible_model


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


class Commissioner:
    """Runs the phases of the module docstring on `backend` (unconfigured), sample by sample.

    Parameters
    ----------
    backend:
        The rig (`SimBackend` or `ModbusBackend`), unconfigured; it is configured,
        activated, and left deactivated in the safe state.
    params:
        The cylinder preset with the rig TOML's overrides (stroke, supply, sample time):
        what the user knows of the rig.  Its mass and balance are **not** used: the
        balance is searched (the nominal balance only chooses the valve map's first Peq).
    config:
        The rig TOML (`RigConfig`): regulators, sensors, supervisor thresholds.
    clock:
        `MonotonicClock` on a rig; `FakeClock` for a twin run as fast as possible.
    logger:
        `RunLogger` for every sample (None: no log).
    on_phase:
        Called with (phase name, one-line description) as each phase starts.
    """

    def __init__(
        self,
        backend: Backend,
        params,
        config,
        *,
        clock: Clock,
        period_s: float,
        settings: CommissionSettings | None = None,
        logger: RunLogger | None = None,
        on_phase: Callable[[str, str], None] | None = None,
        on_sample: Callable[[dict], None] | None = None,
    ) -> None:
        from pneutune.control import ValveMap

        self.backend = backend
        self.params = params
        self.config = config
        self.clock = clock
        self.period_s = float(period_s)
        self.settings = settings or CommissionSettings()
        self.logger = logger
        self.on_phase = on_phase
        self.on_sample = on_sample
        self.regulator = config.regulators.regulator()
        self.rod_gain = config.regulators.rod_gain
        nominal = config.rig.balance_kpa if config.rig.balance_kpa is not None else params.nominal_balance_kpa
        # the first valve map only chooses a Peq; the balance is searched, never taken from it
        self.vm = dataclasses.replace(
            ValveMap.for_rig(params, balance_kpa=nominal, rod_gain=self.rod_gain, choked=False),
            regulator=self.regulator,
        )
        sc = config.supervisor
        # the movement test vents the chambers on purpose and keeps the load on its stop for longer than a run's
        # lift-off
        self._run_sup_config = sc
        self._test_sup_config = dataclasses.replace(
            sc, supply_check_fraction=-1.0, stop_band_mm=max(sc.stop_band_mm, 2.0), liftoff_timeout_s=600.0
        )
        self.sup = Supervisor(
            self._test_sup_config,
            config.transducers(),
            params.stroke_mm,
            self.vm.limits_kpa,
            float(np.clip(nominal, *self.vm.limits_kpa)),
            self.vm.p_eq_kpa,
            self.rod_gain,
        )
        self.vent_volts = (self.regulator.volts(0.0), self.regulator.volts(0.0))
        self.result = CommissionResult()
        self.runner: PhaseRunner | None = None  #: the loop driving the phases (made by `run`)
        self._phase: dict | None = None
        self.p_top_kpa = min(params.supply_kpa, sc.p_max_kpa - self.settings.p_max_margin_kpa, self.regulator.p_max_kpa)
        self.mid_mm = params.mid_stroke_mm
        self._travel_rows: list[dict] = []  #: the last identification travel's rows (the friction fit reuses them)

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

    # ------------------------------------------------------------------ the phases

    def run(self) -> CommissionResult:
        """All phases, driven by the loop's runner; the result holds the session, or the fault / trip that stopped
        it."""
        wall0 = time.monotonic()
        sc = self._run_sup_config
        self.runner = PhaseRunner(
            self.backend,
            self.vm,
            self.sup,
            self._script,
            period_s=self.period_s,
            u_prime_of=self._u_prime_of,
            clock=self.clock,
            # the rig TOML's overrun policy, as for a run (a `skip` only delays the scripted sequence)
            overrun_policy=sc.overrun_policy,
            max_overruns=sc.max_overruns,
            logger=self.logger,
            on_sample=self._on_row,
            freeze_gc=not isinstance(self.clock, FakeClock),  # a twin as fast as possible has no deadline to keep
        )
        self.runner.vent(*self.vent_volts)  # no balance known yet: a trip lets the load down onto its stop
        try:
            out = self.runner.run()
        finally:  # also when an exception ends it: what was logged is counted
            self._close_phase()
            self.result.samples = self.runner.samples
            self.result.wall_s = time.monotonic() - wall0
        self.result.trip = out.trip if self.result.fault is None else None
        self.result.interrupted = out.interrupted
        self.result.safe_state_written = out.safe_state_written
        self.result.hw_watchdog = out.hw_watchdog
        return self.result

    def _script(self, runner: PhaseRunner) -> None:
        """The phases in order (the module docstring); a failed check or a trip ends them, recorded in the result."""
        self.result.device = dict(getattr(self.backend, "device_info", {}) or {})
        try:
            rest = self._rest()
            self._movement_test(rest)
            lift = self._liftoff(rest)
            balance = self._balance_search(lift)
            found = self._identify(balance, rest)
            found["friction"] = self._friction(found, balance)
            found["end"] = self._return_to_mid(found, balance)
            self._close_phase()
            from pneutune.runtime.session_file import build_session

            self.result.session = build_session(
                found,
                config=self.config,
                params=self.params,
                cylinder=self.params.name,
                backend=self.backend.describe(),
                device=self.result.device,
                sample_time_s=self.period_s,
                checks=self.result.checks,
                phases=self.result.phases,
                log_path=str(self.logger.path) if self.logger is not None else None,
            )
        except CommissionFault as exc:
            self.result.fault = exc
        except PhaseStopped:
            pass  # the trip is the runner's (`RunResult.trip`)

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

    def _balance_search(self, lift: dict) -> dict:

        s, sup = self.settings, self.sup
        u_lift = lift["p1_kpa"] - lift["p2_kpa"] / self.rod_gain  # measured differential at the first motion
        p_mean0 = 0.5 * (
            self.regulator.setpoint_kpa(lift["u1_volts"])
            + self.regulator.setpoint_kpa(lift["u2_volts"]) / self.rod_gain
        )
        try:
            vm = session_valve_map(self.params, u_lift, self.rod_gain, self.regulator, self.p_top_kpa)
        except ValueError as exc:
            self._fault(
                "balance",
                f"the load lifted off at u' = {u_lift:.0f} kPa, which the valve map cannot hold ({exc}): "
                "a load too heavy for this supply?",
            )
        self.vm = vm
        lo, hi = vm.limits_kpa
        bal = float(np.clip(u_lift, lo, hi))
        sup.p_eq_kpa = vm.p_eq_kpa
        sup.u_prime_limits_kpa = (float(lo), float(hi))
        sup.safe_balance_kpa = bal
        self._loop.hold_balance(vm)  # from now on a trip or a missed sample holds the balance, not a vent
        margin = sup.config.reference_margin_mm
        r_lo, r_hi = sup.stroke_min_mm + margin, sup.stroke_max_mm - margin
        mid = min(r_hi, max(r_lo, self.mid_mm))
        self._begin(
            "balance",
            f"P control (Kp {s.kp:g}) with an integral on the balance from the lift-off's "
            f"{u_lift:.0f} kPa; to mid-stroke {mid:.1f} mm and held {s.hold_s:g} s",
        )
        ki = s.kp / s.integral_time_s * self.period_s  # kPa per mm per sample
        rate = sup.config.liftoff_rate_mm_s * self.period_s
        r = lift["position_mm"]
        n_blend = self._n(s.blend_s)
        n_hold = self._n(s.hold_s)
        n_max = n_hold + self._n(abs(mid - r) / sup.config.liftoff_rate_mm_s + s.blend_s + 2.0)
        state = {"r": r, "bal": bal, "y_prev": None, "v": 0.0, "arrived": r >= mid, "k": 0, "held": 0}

        def law(row: dict) -> Output:
            st = state
            y = row["position_mm"]
            if st["y_prev"] is not None:
                st["v"] = (y - st["y_prev"]) / self.period_s
            st["y_prev"] = y
            if not st["arrived"]:  # the ramp never pulls a load that is ahead of it back towards the stop
                st["r"] = min(mid, max(st["r"], y) + rate)
                st["arrived"] = st["r"] >= mid
            r_k = st["r"]
            u = float(np.clip(st["bal"] + s.kp * (r_k - y) - s.kd * st["v"], lo, hi))
            a = min(1.0, (st["k"] + 1) / n_blend)
            p_mean = (1 - a) * p_mean0 + a * vm.p_eq_kpa  # the mean pressure moves to Peq
            p1, p2 = p_mean + u / 2.0, self.rod_gain * (p_mean - u / 2.0)
            bal_k = st["bal"]
            st["bal"] = float(np.clip(st["bal"] + ki * (r_k - y), lo, hi))
            st["k"] += 1
            if st["k"] == n_blend:  # the chambers are at Peq: from now on the run's supervisor (supply, stop band)
                sup.config = self._run_sup_config
            sup.safe_balance_kpa = st["bal"]  # the safe state follows the integral (the runner, after the write)
            if st["arrived"] and st["k"] >= n_blend:
                st["held"] += 1
            return Output(*self._volts(p1, p2), u, r_k, bal_k)

        rows = self._loop.drive(law, n_max, lambda row: state["held"] >= n_hold)
        if state["held"] < n_hold:
            self._fault(
                "balance",
                f"the load did not reach and hold mid-stroke ({mid:.1f} mm) in {n_max * self.period_s:.1f} s "
                f"(balance estimate {state['bal']:.0f} kPa)",
            )
        bal = state["bal"]
        win = rows[-self._n(s.balance_window_s) :]
        y = np.array([w.get("position_mm", math.nan) for w in win])
        u_win = np.array([w.get("u_prime_kpa", math.nan) for w in win])
        moved = float(np.nanmax(y) - np.nanmin(y))
        dev = float(abs(np.nanmean(y) - mid))
        band = max(s.still_mm, s.mid_band_fraction * self.params.stroke_mm)
        still = moved <= s.still_mm and dev <= band
        self._check("balance search: held still near mid-stroke", still, moved_mm=moved, deviation_mm=dev)
        if not still:
            self._fault(
                "balance",
                f"the load did not hold still near mid-stroke: it moved {moved:.2f} mm, {dev:.2f} mm from "
                f"{mid:.1f} mm, in the last {s.balance_window_s:g} s (balance estimate {bal:.0f} kPa; "
                "friction hunting? a leak?)",
            )
        hold_bal = float(np.nanmean(u_win))
        sup.safe_balance_kpa = hold_bal
        self._loop.hold_balance(vm)
        return {
            "hold_kpa": hold_bal,
            "liftoff_kpa": u_lift,
            "mid_mm": mid,
            "integral_kpa": bal,
            "deviation_mm": dev,
            "moved_mm": moved,
        }

    # ------------------------------------------------------------------ identification

    def _travel(self, balance_kpa: float, mid: float, amplitude: float) -> list[dict]:
        from pneutune.control import ProportionalController
        from pneutune.reference import Reference

        s, vm = self.settings, self.vm
        ctrl = ProportionalController(s.kp, balance_kpa=balance_kpa, limits_kpa=vm.limits_kpa)
        ref = Reference("square", amplitude, s.frequency_hz, delay_s=0.0)
        t_start = self._loop.last_time_s + self.period_s  # the travel's first sample

        def law(row: dict) -> Output:
            r = mid + ref(row["time_s"] - t_start)
            u = vm.clip(ctrl.step(r, row["position_mm"]))
            return Output(*vm.volts(u), u, r, balance_kpa)

        return self._loop.drive(law, self._n(s.travel_s))

    def _return_to_mid(self, found: dict, balance: dict) -> dict:
        """The last phase: P control with the identified balance brings the load back to mid-stroke along the
        lift-off ramp and holds it there; the safe state then holds that balance (the run starts from it).

        Returns where the load was left (the session's ``end``): the last reading, and the mean and spread of the
        hold's last second.
        """
        from pneutune.control import ProportionalController

        s, sup, vm = self.settings, self.sup, self.vm
        mid = balance["mid_mm"]
        bal = float(found["model"]["balance_kpa"])
        ctrl = ProportionalController(s.kp, balance_kpa=bal, limits_kpa=vm.limits_kpa)
        rate = sup.config.liftoff_rate_mm_s * self.period_s
        y_now = self._loop.last_position_mm
        start = y_now if math.isfinite(y_now) else mid
        self._begin(
            "hold-mid",
            f"P control (Kp {s.kp:g}) with the identified balance {bal:.0f} kPa back to mid-stroke {mid:.1f} mm "
            f"from {start:.1f} mm, held {s.end_hold_s:g} s",
        )
        state = {"r": start}

        def law(row: dict) -> Output:
            st = state
            st["r"] = min(st["r"] + rate, mid) if st["r"] <= mid else max(st["r"] - rate, mid)
            u = vm.clip(ctrl.step(st["r"], row["position_mm"]))
            return Output(*vm.volts(u), u, st["r"], bal)

        rows = self._loop.drive(law, self._n(abs(mid - start) / sup.config.liftoff_rate_mm_s + s.end_hold_s))
        sup.safe_balance_kpa = bal
        self._loop.hold_balance(vm)
        tail = rows[-self._n(1.0) :]
        last = next((r["position_mm"] for r in reversed(rows) if math.isfinite(r.get("position_mm", math.nan))), mid)
        return {
            "position_mm": float(last),
            "hold_mean_mm": _mean(tail, "position_mm"),
            "hold_std_mm": _std(tail, "position_mm"),
            "hold_p1_kpa": _mean(tail, "p1_kpa"),  # the chambers at the balance: the run's operating point
            "hold_p2_kpa": _mean(tail, "p2_kpa"),
            "mid_mm": mid,
            "safe_balance_kpa": bal,
            "left": "the outputs hold the identified balance through the session's valve map (open loop: a load "
            "held only by friction may drift); run --session starts from wherever it is, along the lift-off ramp",
        }

    def _friction(self, found: dict, balance: dict) -> dict:
        """The friction phase (module docstring, 6): the passes under P control with the identified balance, then
        the fit over the last identification travel and the passes (contiguous in time, so one differentiator
        runs over both).  Returns the session's ``friction`` table; a refused fit carries its one-line reason."""
        from pneutune.control import ProportionalController
        from pneutune.ident import FrictionExcitation, fit_friction, implausible_friction

        s, sup, vm, params = self.settings, self.sup, self.vm, self.params
        margin = sup.config.reference_margin_mm
        mid = balance["mid_mm"]
        room = min(mid - (sup.stroke_min_mm + margin), (sup.stroke_max_mm - margin) - mid) - 1.0
        bal = float(found["model"]["balance_kpa"])
        travel = found["identification"]["travels"][-1]
        # the passes as far as the stroke allows: FrictionExcitation.for_stroke's span, inside the soft limits
        span = FrictionExcitation.for_stroke(params.stroke_mm).span_mm
        span = min(span, room) if room >= s.friction_min_span_mm else 0.0
        ex = FrictionExcitation(
            centre_mm=mid,
            span_mm=span,
            square_mm=float(travel["amplitude_mm"]),
            speeds_mm_s=tuple(float(v) for v in s.friction_speeds_mm_s),
            square_s=0.0,  # the identification travel just ran: it is reused, not repeated
            hold_s=s.friction_hold_s,
        )
        # the gain that moved the travel's load, raised so its amplitude of error applies 1.5 x the lift-off's
        # friction (FrictionExcitation.p_gain_kpa_mm): a stiffer loop sticks for a shorter error
        friction_guess_n = max(0.0, float(found["identification"]["friction_kpa"])) * params.area_cap_mm2 * 1e-3
        kp = max(s.kp, ex.p_gain_kpa_mm(friction_guess_n, params.area_cap_mm2, floor_kpa_mm=s.kp))
        rows: list[dict] = []
        if span > 0:
            self._begin(
                "friction",
                f"P control (Kp {kp:g}) with the identified balance {bal:.0f} kPa: constant-speed passes "
                f"+-{span:.1f} mm about {mid:.1f} mm at {', '.join(f'{v:g}' for v in ex.speeds_mm_s)} mm/s "
                f"({ex.passes_s:.1f} s)",
            )
            ctrl = ProportionalController(kp, balance_kpa=bal, limits_kpa=vm.limits_kpa)
            t_start = self._loop.last_time_s + self.period_s

            def law(row: dict) -> Output:
                r = ex(row["time_s"] - t_start)
                u = vm.clip(ctrl.step(r, row["position_mm"]))
                return Output(*vm.volts(u), u, r, bal)

            rows = self._loop.drive(law, self._n(ex.passes_s))
        data = self._travel_rows + rows
        keys = ("position_mm", "p1_kpa", "p2_kpa")
        col = {k: np.array([r.get(k, math.nan) for r in data], dtype=float) for k in keys}
        use_force = "force" in self.config.sensors
        force = np.array([r.get("force_n", math.nan) for r in data], dtype=float) if use_force else None
        if force is not None and not np.isfinite(force).any():
            force, use_force = None, False  # declared but never read: the balance without it
        # without the force channel the whole moving mass enters; the commissioning is not told the load, so it
        # is the one eq. (12)'s balance holds: M g = A1 Bp
        moving_mass = bal * params.area_cap_mm2 * 1e-3 / GRAVITY_M_S2
        table: dict[str, Any] = {
            "fit": None,
            "problem": None,
            "usable": False,
            "kp": kp,
            "passes": {
                "span_mm": span,
                "centre_mm": mid,
                "speeds_mm_s": list(ex.speeds_mm_s),
                "hold_s": ex.hold_s,
                "duration_s": ex.passes_s if span > 0 else 0.0,
                "rows": len(rows),
            },
            "travel_rows": len(self._travel_rows),
            "force_channel": use_force,
            "moving_mass_kg": moving_mass,
            "piston_mass_kg": params.piston_mass_kg,
            "method": "pneutune.ident.fit_friction over the last identification travel and the passes",
        }
        try:
            fit = fit_friction(
                col["position_mm"],
                col["p1_kpa"],
                col["p2_kpa"],
                sample_time=self.period_s,
                area_cap_mm2=params.area_cap_mm2,
                area_rod_mm2=params.area_rod_mm2,
                moving_mass_kg=moving_mass,
                force_n=force,
                piston_mass_kg=params.piston_mass_kg,
            )
        except ValueError as exc:  # too few samples for the differentiator, a non-positive mass
            table["problem"] = str(exc)
            return table
        why = implausible_friction(fit)
        table.update(fit=dataclasses.asdict(fit), problem=why, usable=why is None)
        return table

    def _identify(self, balance: dict, rest: dict) -> dict:
        from pneutune.ident import fit_integrating_model, longest_finite_run

        s, sup = self.settings, self.sup
        margin = sup.config.reference_margin_mm
        mid = balance["mid_mm"]
        room = min(mid - (sup.stroke_min_mm + margin), (sup.stroke_max_mm - margin) - mid) - 1.0
        # friction: the lift-off needed more than the hold; a P-control square wave moves the load once its
        # error kp (r - y) exceeds it, so the first amplitude is 1.5 x friction / kp (the paper's 5 mm at least)
        friction_kpa = max(0.0, balance["liftoff_kpa"] - balance["hold_kpa"])
        amplitude = min(max(s.amplitude_mm, 1.5 * friction_kpa / s.kp), room)
        attempts = []
        model = None
        for attempt in range(s.max_travels):
            self._begin(
                f"identification-{attempt + 1}",
                f"P control (Kp {s.kp:g}) square wave +-{amplitude:.1f} mm "
                f"at {s.frequency_hz:g} Hz about {mid:.1f} mm for {s.travel_s:g} s",
            )
            over0 = self._loop.scheduler.overruns
            rows = self._travel(balance["hold_kpa"], mid, amplitude)
            self._travel_rows = rows  # the friction fit reuses the last travel
            y = np.array([r.get("position_mm", math.nan) for r in rows])
            u = np.array([r.get("u_prime_kpa", math.nan) for r in rows])
            skip = self._n(0.5 / s.frequency_hz)
            yy = y[skip:][np.isfinite(y[skip:])]
            reached = 0.5 * float(np.percentile(yy, 95) - np.percentile(yy, 5)) if yy.size else 0.0
            run = longest_finite_run(y, u)
            perr = np.array([r.get("period_error_s", math.nan) for r in rows], dtype=float)
            info = {
                "amplitude_mm": amplitude,
                "reached_mm": reached,
                "rows": int(run.stop - run.start),
                # late samples put the data off the uniform grid eq. (11) assumes (a stalling machine)
                "overruns": self._loop.scheduler.overruns - over0,
                "max_period_error_s": float(np.nanmax(perr)) if np.isfinite(perr).any() else math.nan,
            }
            attempts.append(info)
            if reached >= s.min_reach_fraction * amplitude:
                try:
                    model, cond, cov = _fit(y[run], u[run], self.period_s, fit_integrating_model)
                except ValueError as exc:
                    self._fault("identification", f"identification refused: {exc}")
                info["condition_number"] = cond
                break
            if amplitude >= room - 1e-9:
                self._fault(
                    "excitation",
                    f"identification refused: the load moved +-{reached:.1f} mm of the +-{amplitude:.1f} mm "
                    "asked, and the soft limits leave no room for more (friction too high for Kp "
                    f"{s.kp:g} kPa/mm? raise the gain)",
                )
            amplitude = min(2.0 * amplitude, room)
        if model is None:
            self._fault(
                "excitation",
                f"identification refused: {s.max_travels} travels never reached "
                f"{s.min_reach_fraction:g} of their amplitude (last +-{attempts[-1]['reached_mm']:.1f} mm)",
            )
        why = implausible_model(float(model.a1), float(model.b2), float(model.balance_kpa), self.vm.limits_kpa)
        if why is not None:
            self._fault("identification", f"identification refused: {why}")
        if cond > s.max_condition:
            self._fault(
                "excitation",
                f"identification refused: the regressor's condition number {cond:.3g} exceeds "
                f"{s.max_condition:g}: not enough excitation",
            )
        gravity_b2 = 1e3 * GRAVITY_M_S2 * self.period_s**2 / model.balance_kpa  # b2 of a free mass M = A1 Bp / g
        ratio = model.b2 / gravity_b2
        lo_r, hi_r = s.scale_band
        self._check("LVDT scale: b2 against gravity's", lo_r <= ratio <= hi_r, ratio=ratio)
        if not lo_r <= ratio <= hi_r:
            self._fault(
                "lvdt-scale",
                f"the identified gain b2 = {model.b2:.4f} is {ratio:.2f} x what gravity predicts from the "
                f"balance (1000 g T^2 / Bp = {gravity_b2:.4f} mm/kPa/sample^2): the position's scale is wrong "
                "([sensors.position] lo/hi, v_lo/v_hi; the AIN range)?",
            )
        order = _order_selection(y[run], u[run], model.balance_kpa)
        # the self-tuner's start: the fit's information over one forgetting window (1/(1 - 0.98) samples)
        vm = self.vm
        return {
            "model": {
                "a1": model.a1,
                "b2": model.b2,
                "d": model.d,
                "balance_kpa": model.balance_kpa,
                "structure": "eq. (11): y'(t) = -a1 y'(t-1) + b2 u'(t-2) + d",
                "residual_std_mm": model.residual_std,
                "condition_number": cond,
                "rows": attempts[-1]["rows"],
                "theta_covariance": cov.tolist(),
                "order": order,
                "b2_over_gravity": ratio,
            },
            "balance": {
                "balance_kpa": model.balance_kpa,
                "hold_kpa": balance["hold_kpa"],
                "liftoff_kpa": balance["liftoff_kpa"],
                "method": "eq. (12) of the identification travel's fit",
            },
            "valve_map": {
                "p_eq_kpa": vm.p_eq_kpa,
                "rod_gain": vm.rod_gain,
                "supply_kpa": vm.supply_kpa,
                "limits_kpa": list(vm.limits_kpa),
            },
            "noise": {f"{k}_std": v for k, v in rest["noise"].items()},
            "identification": {
                "kp": s.kp,
                "friction_kpa": friction_kpa,
                "frequency_hz": s.frequency_hz,
                "travel_s": s.travel_s,
                "mid_mm": mid,
                "travels": attempts,
            },
        }
