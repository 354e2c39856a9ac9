"""The phases of `pneutune commission` (described in `pneutune.runtime.commission`'s docstring and
docs/commissioning.md): `Commissioner` runs them as laws on the loop's `PhaseRunner`, each bounded by
`CommissionSettings`, a failed check ending it with a `CommissionFault`.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from pneutune.devices import GRAVITY_M_S2
from pneutune.ident import held_share
from pneutune.loop.clock import Clock, FakeClock
from pneutune.loop.phases import Law, Output, PhaseRunner, PhaseStopped
from pneutune.loop.supervisor import Supervisor, implausible_model
from pneutune.runtime.backends import Backend
from pneutune.runtime.commission_fit import (
    _fit,
    _fit_sliding,
    _order_selection,
    friction_passes,
    friction_table,
    rest_step_mm,
    session_tables,
    session_valve_map,
    travel_summary,
)
from pneutune.runtime.commission_movement import MovementTest, _mean, _std
from pneutune.runtime.commission_settings import CommissionFault, CommissionResult, CommissionSettings
from pneutune.runtime.log import RunLogger


class Commissioner(MovementTest):
    """Runs the phases of `pneutune.runtime.commission` on `backend` (unconfigured), sample by sample.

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
        """The phases in order (`pneutune.runtime.commission`); a failed check or a trip ends them, recorded in the
        result."""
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

    def _balance_search(self, lift: dict) -> dict:
        """Phase 4 (`pneutune.runtime.commission`): the session's valve map for the lift-off's differential, then P
        control with an integral on the balance to mid-stroke and held there; the balance is the mean command over
        the hold's last `balance_window_s`."""
        s, sup = self.settings, self.sup
        vm, u_lift, bal = self._balance_valve_map(lift)
        margin = sup.config.reference_margin_mm
        r_lo, r_hi = sup.stroke_min_mm + margin, sup.stroke_max_mm - margin
        mid = min(r_hi, max(r_lo, self.mid_mm))
        self._begin(
            "balance",
            f"P control (Kp {s.kp:g}) with an integral on the balance from the lift-off's "
            f"{u_lift:.0f} kPa; to mid-stroke {mid:.1f} mm and held {s.hold_s:g} s",
        )
        law, state, n_hold, n_max = self._balance_law(lift, vm, bal, mid)
        rows = self._loop.drive(law, n_max, lambda row: state["held"] >= n_hold)
        return self._balance_held(rows, state, vm, mid, u_lift, n_hold, n_max)

    def _balance_valve_map(self, lift: dict) -> tuple[Any, float, float]:
        """The session's valve map for the differential measured at the first motion, handed to the supervisor and
        the runner's safe state: (valve map, that differential u' (kPa), the first balance: u' inside the span)."""
        sup = self.sup
        u_lift = lift["p1_kpa"] - lift["p2_kpa"] / self.rod_gain  # measured differential at the first motion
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
        return vm, u_lift, bal

    def _balance_law(self, lift: dict, vm, bal: float, mid: float) -> tuple[Law, dict, int, int]:
        """The balance search's law (P + velocity feedback + an integral on the balance, the mean pressure blended
        from the lift-off's to Peq, the reference ramped to `mid`) with its state, the hold's samples and the
        phase's most samples."""
        s, sup = self.settings, self.sup
        lo, hi = vm.limits_kpa
        p_mean0 = 0.5 * (
            self.regulator.setpoint_kpa(lift["u1_volts"])
            + self.regulator.setpoint_kpa(lift["u2_volts"]) / self.rod_gain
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

        return law, state, n_hold, n_max

    def _balance_held(
        self, rows: list[dict], state: dict, vm, mid: float, u_lift: float, n_hold: int, n_max: int
    ) -> dict:
        """The balance search's checks (the load reached mid-stroke and held still near it) and its result; the
        safe state then holds the balance found."""
        s, sup = self.settings, self.sup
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

    def _room(self, mid: float) -> float:
        """Half the travel the soft limits leave about `mid`, less 1 mm (mm): how far a travel or a pass may go."""
        sup = self.sup
        margin = sup.config.reference_margin_mm
        return min(mid - (sup.stroke_min_mm + margin), (sup.stroke_max_mm - margin) - mid) - 1.0

    def _friction(self, found: dict, balance: dict) -> dict:
        """The friction phase (`pneutune.runtime.commission`, 6): the passes under P control with the identified
        balance, then the fit over the last identification travel and the passes (contiguous in time, so one
        differentiator runs over both).  Returns the session's ``friction`` table; a refused fit carries its one-line
        reason."""
        params = self.params
        mid = balance["mid_mm"]
        bal = float(found["model"]["balance_kpa"])
        travel = found["identification"]["travels"][-1]
        ex, span, kp = friction_passes(
            self.settings,
            params,
            mid,
            self._room(mid),
            float(travel["amplitude_mm"]),
            float(found["identification"]["friction_kpa"]),
        )
        rows = self._friction_passes(ex, span, kp, bal, mid)
        return friction_table(
            self._travel_rows,
            rows,
            config=self.config,
            params=params,
            period_s=self.period_s,
            balance_kpa=bal,
            kp=kp,
            span_mm=span,
            mid_mm=mid,
            excitation=ex,
        )

    def _friction_passes(self, ex, span: float, kp: float, bal: float, mid: float) -> list[dict]:
        """Drive `FrictionExcitation` `ex`'s passes under P control (gain `kp`, balance `bal`); none when `span` is
        0 (the soft limits leave too little room)."""
        from pneutune.control import ProportionalController

        vm = self.vm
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
        return rows

    def _identify(self, balance: dict, rest: dict) -> dict:
        """Phase 5 (`pneutune.runtime.commission`): the identification travels and the fit of eq. (11), refused when
        implausible; returns the session's model, balance, valve map, noise and identification tables."""
        s = self.settings
        mid = balance["mid_mm"]
        # friction: the lift-off needed more than the hold; a P-control square wave moves the load once its
        # error kp (r - y) exceeds it, so the first amplitude is 1.5 x friction / kp (the paper's 5 mm at least)
        friction_kpa = max(0.0, balance["liftoff_kpa"] - balance["hold_kpa"])
        rest_mm = rest_step_mm(s, self.period_s, float(rest["noise"]["position_mm"]))
        model, cond, cov, y, u, attempts = self._travels(balance["hold_kpa"], mid, friction_kpa, rest_mm)
        ratio = self._check_model(model, cond)
        order = _order_selection(y, u, model.balance_kpa)
        return session_tables(
            model,
            cond,
            cov,
            order=order,
            b2_over_gravity=ratio,
            attempts=attempts,
            balance=balance,
            rest=rest,
            valve_map=self.vm,
            settings=s,
            friction_kpa=friction_kpa,
            mid_mm=mid,
        )

    def _travels(
        self, hold_kpa: float, mid: float, friction_kpa: float, rest_mm: float
    ) -> tuple[Any, float, Any, Any, Any, list]:
        """The identification travels, each larger until the load reaches `min_reach_fraction` of the amplitude,
        then the fit of eq. (11) on the last: (model, condition number, covariance, the fitted y and u, the
        travels' table).  When the seal held the load for more than `stick_fraction` of the rows (`held_share`:
        still, `rest_mm` per sample at most, under a command `kp` x `motion_mm` off the balance), eq. (11) is fitted
        on the sliding rows with a Coulomb term (`_fit_sliding`): on the held rows it would see a command with no
        motion and take it for a small gain."""
        from pneutune.ident import fit_integrating_model

        s = self.settings
        room = self._room(mid)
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
            rows = self._travel(hold_kpa, mid, amplitude)
            self._travel_rows = rows  # the friction fit reuses the last travel
            y, u, run, info = travel_summary(
                rows, self._n(0.5 / s.frequency_hz), amplitude, self._loop.scheduler.overruns - over0
            )
            attempts.append(info)
            reached = info["reached_mm"]
            if reached >= s.min_reach_fraction * amplitude:
                held = held_share(y[run], u[run], hold_kpa, rest_mm, s.kp * s.motion_mm)
                try:
                    if held > s.stick_fraction:
                        model, cond, cov = _fit_sliding(y[run], u[run], self.period_s, rest_mm)
                        info.update(held_share=held, rest_step_mm=rest_mm, sliding_rows=self._sliding(y[run], rest_mm))
                    else:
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
        return model, cond, cov, y[run], u[run], attempts

    @staticmethod
    def _sliding(y, rest_mm: float) -> int:
        """How many of eq. (11)'s rows of `y` see the load slide (`pneutune.ident.sliding_rows`)."""
        from pneutune.ident import sliding_rows

        return int(sliding_rows(y, rest_mm).sum())

    def _check_model(self, model, cond: float) -> float:
        """Refuse an implausible fit (b2 <= 0, |a1| >= 1, the balance outside the valve span), too little excitation
        and a gain b2 far from what gravity predicts (the LVDT's scale); returns b2 over gravity's."""
        s = self.settings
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
        return ratio
