"""The safety supervisor: every sample's checks, and the balance the safe state holds.

A 4.5 kg load hangs on air: the supervisor's job is to notice, within the sample it is
read, anything that makes the next command untrustworthy, and to name it.  Checks, in
the order they run each sample (thresholds from `SupervisorConfig`, docs/runtime.md):

1. I/O watchdog, reads and writes apart: a failed read or write is tolerated (the
   runner drives the safe balance for that sample) until no successful read has
   happened for ``watchdog_timeout_s`` — or, on an armed run, no write has been accepted
   for that long or ``max_write_failures`` writes in a row have failed; then trip.
   (One timer for both would let good reads hide a DAQ that takes no command.)
2. Sensor validity, per sensor, on its raw voltage: NaN/inf; outside the span widened
   by ``v_margin`` (a 0 V live-zero pressure reading is a broken wire); bit-identical
   for ``stuck_samples`` samples in a row (a frozen conditioner or ADC).
3. Soft stroke limits on the position — except while a load that started resting on an
   end stop lifts off: then the limits apply from the first reading inside them, and the
   lift-off must be done within ``liftoff_timeout_s`` (and the supply check waits, during it,
   for chambers vented on the stop to fill); pressure limits on each chamber; the supply
   check: eqs. (1)-(2) keep the set-points' mean u1/2 + u2/(2*1.1) at Peq whatever the
   command, so a mean chamber pressure (p1 + p2/rod_gain)/2 below
   ``supply_check_fraction`` x Peq means the supply is gone (on the twin it falls from
   Peq to under half of it within one sample of the loss).
4. The reference the controller is given and the command it returns are finite numbers (a NaN
   command would otherwise be clipped to a full-down command with no trip); estimator sanity
   (self-tuning): b2 > 0, |a1| < 1, balance inside the valve span.

The loop crosses into the supervisor twice per sample: `Supervisor.check_input` (a good read for the
watchdog, checks 2-3, the operator's stop, the reference of check 4) and `Supervisor.check_output` (the
command and the estimator of check 4); the watchdog hears of failed exchanges (`io_failed`) and accepted
writes (`io_ok`).  The per-check methods (`check_measurement`, `check_reference`, `check_command`,
`check_estimate`) are the same checks one at a time, kept for outside callers (deprecated).

The first failing check trips: the supervisor latches a `Trip` (its reason, check
name and time) and stays tripped.  The safe state holds "the last validated balance":
the preset's (or configured) balance until the estimator has run
``estimator_warmup_samples`` samples with sane estimates, then the latest sane estimate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pneutune.devices import Transducer
from pneutune.loop.protocols import OPERATOR_STOP, Estimate, Trip
from pneutune.measurement import ROLE_FIELDS, SENSOR_ROLES, Measurement
from pneutune.operating_point import ROD_GAIN


def _num(v: float, spec: str) -> str:
    """`v` in the fixed-point format `spec` while that stays short; 1e+30, not 31 digits, beyond 1e6."""
    return format(v, spec) if math.isfinite(v) and abs(v) < 1e6 else f"{v:g}"


@dataclass(frozen=True)
class SupervisorConfig:
    """Supervisor thresholds (docs/runtime.md, "Supervisor")."""

    stroke_margin_mm: float = 1.0  #: soft stroke limits [margin, stroke - margin] (mm)
    p_min_kpa: float = -20.0  #: lowest valid chamber pressure (kPa gauge); regulators cannot pull a vacuum
    p_max_kpa: float = 580.0  #: highest valid chamber pressure (kPa gauge)
    supply_check_fraction: float = 0.5  #: trip when (p1 + p2/rod_gain)/2 < this x Peq (supply lost)
    stuck_samples: int = 25  #: identical voltage for this many samples = stuck sensor
    watchdog_timeout_s: float = 0.25  #: no valid read, or (armed) no accepted write, for this long = trip (s)
    max_write_failures: int = 3  #: this many failed writes in a row trip (armed runs)
    liftoff_timeout_s: float = 3.0  #: a load starting on a stop must be inside the soft limits by then (s)
    stop_band_mm: float = 0.5  #: a first reading this close to an end stop is a load resting on it (mm)
    liftoff_rate_mm_s: float = 5.0  #: from a stop, the reference ramps at this rate until it meets the run's (mm/s)
    reference_margin_mm: float = 2.0  #: the reference a controller sees is kept this far inside the soft limits (mm)
    estimator_warmup_samples: int = 50  #: samples before an estimated balance is trusted as safe state
    overrun_policy: str = "warn"  #: skip | warn | trip
    max_overruns: int = 0  #: trip after this many overruns (0 = never)


class Supervisor:
    """Per-sample safety checks with a latched trip (see the module docstring).

    Parameters
    ----------
    config:
        Thresholds.
    transducers:
        Role -> volts/units map of each sensor (for the range check).
    stroke_mm:
        Usable stroke (mm); soft limits are ``[margin, stroke - margin]``.
    u_prime_limits_kpa:
        The valve span (u'_min, u'_max) (kPa) a balance estimate must lie in.
    initial_balance_kpa:
        Balance (kPa) the safe state holds until an estimate is validated.
    p_eq_kpa, rod_gain:
        The valve map's Peq (kPa) and rod-side gain, for the supply check.
    """

    def __init__(
        self,
        config: SupervisorConfig,
        transducers: dict[str, Transducer],
        stroke_mm: float,
        u_prime_limits_kpa: tuple[float, float],
        initial_balance_kpa: float,
        p_eq_kpa: float,
        rod_gain: float = ROD_GAIN,
    ) -> None:
        if not (math.isfinite(stroke_mm) and stroke_mm > 2 * config.stroke_margin_mm):
            raise ValueError(f"stroke_mm = {stroke_mm!r} leaves no room inside margins of {config.stroke_margin_mm} mm")
        lo, hi = u_prime_limits_kpa
        if not (math.isfinite(initial_balance_kpa) and lo <= initial_balance_kpa <= hi):
            raise ValueError(
                f"initial balance {initial_balance_kpa!r} kPa is outside the valve span [{lo:.1f}, {hi:.1f}] kPa"
            )
        self.config = config
        self.transducers = transducers
        self.stroke_min_mm = config.stroke_margin_mm
        self.stroke_max_mm = stroke_mm - config.stroke_margin_mm
        self.u_prime_limits_kpa = (float(lo), float(hi))
        self.p_eq_kpa, self.rod_gain = float(p_eq_kpa), float(rod_gain)
        self.safe_balance_kpa = float(initial_balance_kpa)  #: what the safe state holds now
        self.trip: Trip | None = None  #: the latched trip, None while healthy
        self.io_misses = 0  #: failed exchanges so far
        self.write_failures = 0  #: failed writes in a row (reset by an accepted write)
        self._last_good_s: dict[str, float | None] = {"read": None, "write": None}
        self._writes_watched = False  #: a write has been attempted: the write timer runs
        #: lift-off state: None before the first reading, "stop" while a load that started on an end
        #: stop has not yet been inside the soft limits, "free" afterwards (or if it started inside)
        self.liftoff: str | None = None
        self.liftoff_done_s = math.nan  #: run time the load first read inside the soft limits (s)
        self._liftoff_t0 = math.nan
        self._filled = False  #: the mean chamber pressure has reached the supply check's floor
        self._last_volts: dict[str, float] = {}
        self._same_count: dict[str, int] = {r: 0 for r in SENSOR_ROLES}
        self._sane_estimates = 0
        self.armed = True  #: the run writes to the outputs (False: a dry run; said in a frozen-readings trip)

    # ------------------------------------------------------------------ state

    @property
    def tripped(self) -> bool:
        """True once any check has failed (latched)."""
        return self.trip is not None

    @property
    def state(self) -> str:
        """ "ok" or "tripped"."""
        return "tripped" if self.trip else "ok"

    def _trip(self, check: str, reason: str, time_s: float) -> Trip:
        if self.trip is None:
            self.trip = Trip(check, reason, time_s)
        return self.trip

    def force_trip(self, check: str, reason: str, time_s: float) -> Trip:
        """Trip for a reason found outside the supervisor (an overrun, an interrupt)."""
        return self._trip(check, reason, time_s)

    # ------------------------------------------------------------------ I/O watchdog

    def start(self, now_s: float) -> None:
        """Arm the watchdog: both timeouts count from `now_s` (clock s)."""
        self._last_good_s = {"read": now_s, "write": now_s}

    def io_ok(self, now_s: float, kind: str = "read") -> None:
        """Record a successful read or an accepted write (`kind`) at `now_s` (clock s)."""
        self._last_good_s[kind] = now_s
        if kind == "write":
            self._writes_watched = True
            self.write_failures = 0

    def io_failed(self, error: BaseException, now_s: float, time_s: float, kind: str = "read") -> Trip | None:
        """Record a failed read or write (`kind`); trip on the watchdog timeout or too many failed writes in a row."""
        self.io_misses += 1
        if self._last_good_s[kind] is None:
            self._last_good_s[kind] = now_s
        if kind == "write":
            self._writes_watched = True
            self.write_failures += 1
            if self.write_failures >= self.config.max_write_failures:
                return self._trip(
                    "watchdog",
                    f"I/O watchdog: {self.write_failures} DAC writes failed in a row "
                    f"(max_write_failures {self.config.max_write_failures}); last error: {_one_line(error)}",
                    time_s,
                )
        return self.check_silence(now_s, time_s, error)

    def check_silence(self, now_s: float, time_s: float, error: BaseException | None = None) -> Trip | None:
        """Trip if no read succeeded (or, once writes are attempted, none was accepted) for the watchdog timeout."""
        timeout = self.config.watchdog_timeout_s
        for kind, what in (("read", "valid reading"), ("write", "accepted DAC write")):
            last = self._last_good_s[kind]
            if last is None or (kind == "write" and not self._writes_watched):
                continue
            silent = now_s - last
            if silent >= timeout:
                why = f"; last error: {_one_line(error)}" if error is not None else ""
                return self._trip(
                    "watchdog",
                    f"I/O watchdog: no {what} for {silent * 1e3:.0f} ms (timeout {timeout * 1e3:.0f} ms){why}",
                    time_s,
                )
        return None

    # ------------------------------------------------------------------ the two checks of a sample

    def check_input(
        self,
        m: Measurement,
        reference_mm: float,
        time_s: float,
        *,
        read_at_s: float | None = None,
        stop_requested: bool = False,
    ) -> Trip | None:
        """What a sample read, before the controller steps: the good read at clock time `read_at_s` (s; for the
        watchdog, None: not reported here), the reading (sensors, stroke, pressures, supply), the operator's stop,
        then the reference (mm, before the soft limits: a non-finite one passes the shaping unchanged).  The
        first failing check trips."""
        if read_at_s is not None:
            self.io_ok(read_at_s, "read")
        return (
            self._check_reading(m, time_s)
            or (self._trip(*OPERATOR_STOP, time_s) if stop_requested else None)
            or self._check_reference(reference_mm, time_s)
        )

    def check_output(self, u_prime_kpa: float, estimate: Estimate | None, time_s: float) -> Trip | None:
        """What the controller returned: its command u' (kPa, before clipping), then, when it has one, its estimate
        (a1, b2, balance_kpa) — a sane one may become the safe balance.  The first failing check trips."""
        trip = self._check_command(u_prime_kpa, time_s)
        if trip is None and estimate is not None:
            trip = self._check_estimate(*estimate, time_s)
        return trip

    # ------------------------------------------------------------------ the checks one at a time (deprecated)

    def check_measurement(self, m: Measurement, time_s: float) -> Trip | None:
        """Sensor validity (NaN, range, stuck), soft stroke limits, pressure limits and the supply.

        Deprecated: `check_input` runs these with the reference check; kept for outside callers."""
        return self._check_reading(m, time_s)

    def check_reference(self, reference_mm: float, time_s: float) -> Trip | None:
        """The reference must be a finite number.  Deprecated: part of `check_input`."""
        return self._check_reference(reference_mm, time_s)

    def check_command(self, u_prime_kpa: float, time_s: float) -> Trip | None:
        """The controller's command u' (before clipping) must be finite.  Deprecated: part of `check_output`."""
        return self._check_command(u_prime_kpa, time_s)

    def check_estimate(self, a1: float, b2: float, balance_kpa: float, time_s: float) -> Trip | None:
        """Estimator sanity (b2 > 0, |a1| < 1, balance inside the valve span).  Deprecated: part of `check_output`."""
        return self._check_estimate(a1, b2, balance_kpa, time_s)

    # ------------------------------------------------------------------ measurement checks

    def _check_reading(self, m: Measurement, time_s: float) -> Trip | None:
        """Sensor validity (NaN, range, stuck), soft stroke limits and pressure limits."""
        return (
            self._check_sensors(m, time_s)
            or self._check_stroke(m.position_mm, time_s)
            or self._check_pressures(m, time_s)
            or self._check_supply(m, time_s)
        )

    def _check_sensors(self, m: Measurement, time_s: float) -> Trip | None:
        """Step 1 of the reading's checks, sensor by sensor on its raw voltage: NaN/inf, outside the span widened
        by v_margin, bit-identical for stuck_samples samples in a row."""
        for role in SENSOR_ROLES:
            v = getattr(m, ROLE_FIELDS[role][1])  # any reading with the voltage fields, not only a Measurement
            t = self.transducers[role]
            if not math.isfinite(v):
                return self._trip("sensor-nan", f"{role} sensor reads {v!r} V (not a number)", time_s)
            if not t.volts_valid(v):
                lo, hi = sorted((t.v_lo, t.v_hi))
                hint = " (wire break?)" if min(t.v_lo, t.v_hi) > 0 and v < min(t.v_lo, t.v_hi) - t.v_margin else ""
                return self._trip(
                    "sensor-range",
                    f"{role} sensor reads {_num(v, '.3f')} V, outside its valid span "
                    f"[{lo - t.v_margin:.2f}, {hi + t.v_margin:.2f}] V{hint}",
                    time_s,
                )
            if self._last_volts.get(role) == v:
                self._same_count[role] += 1
            else:
                self._same_count[role] = 1
            self._last_volts[role] = v
            if self._same_count[role] >= self.config.stuck_samples:
                return self._trip("sensor-stuck", self._stuck_reason(role, v), time_s)
        return None

    def _stuck_reason(self, role: str, v: float) -> str:
        """One sensor frozen is a sensor fault; all of them at once is a DAQ (or a twin) that is not sampling."""
        n = self._same_count[role]
        if not all(self._same_count[r] >= n - 1 for r in SENSOR_ROLES):
            return f"{role} sensor stuck at {v:.6g} V for {n} samples"
        why = (
            "a dry run (no --arm) against `pneutune rig-server --lockstep` sees this: its twin advances only on "
            "DAC writes (use --arm, or a real-time rig-server)"
            if not self.armed
            else "the DAQ is not sampling (or a lockstep twin gets no DAC writes)"
        )
        return f"readings frozen: every sensor unchanged for {n} samples, not one stuck sensor; {why}"

    def _check_stroke(self, y: float, time_s: float) -> Trip | None:
        """Step 2 of the reading's checks: the soft stroke limits, or, while a load that started on an end stop
        lifts off, the end stops themselves and the lift-off timeout (the first reading decides which)."""
        inside = self.stroke_min_mm <= y <= self.stroke_max_mm
        if self.liftoff is None:  # the first reading: does the load rest on an end stop?
            self.liftoff = "stop" if (not inside and self._on_a_stop(y)) else "free"
            self._liftoff_t0 = time_s
            if self.liftoff == "free":
                self.liftoff_done_s = time_s
        if self.liftoff == "stop":
            if inside:
                self.liftoff = "free"
                self.liftoff_done_s = time_s
            elif not (
                -self.config.stop_band_mm <= y <= self.stroke_min_mm + self.stroke_max_mm + self.config.stop_band_mm
            ):
                return self._trip(
                    "stroke",
                    f"position {_num(y, '.2f')} mm beyond the end stops while lifting off "
                    f"(stroke 0-{self.stroke_min_mm + self.stroke_max_mm:.1f} mm)",
                    time_s,
                )
            elif time_s - self._liftoff_t0 > self.config.liftoff_timeout_s:
                return self._trip(
                    "stroke",
                    f"the load has not left the end stop in {time_s - self._liftoff_t0:.2f} s "
                    f"(position {_num(y, '.2f')} mm; liftoff_timeout_s {self.config.liftoff_timeout_s:g} s)",
                    time_s,
                )
        elif not inside:
            return self._trip(
                "stroke",
                f"position {_num(y, '.2f')} mm outside the soft stroke limits "
                f"[{self.stroke_min_mm:.2f}, {self.stroke_max_mm:.2f}] mm",
                time_s,
            )
        return None

    def _check_pressures(self, m: Measurement, time_s: float) -> Trip | None:
        """Step 3 of the reading's checks: each chamber pressure inside [p_min_kpa, p_max_kpa]."""
        for name, p in (("p1", m.p1_kpa), ("p2", m.p2_kpa)):
            if not (self.config.p_min_kpa <= p <= self.config.p_max_kpa):
                what = "below" if p < self.config.p_min_kpa else "above"
                return self._trip(
                    "pressure",
                    f"{name} = {_num(p, '.1f')} kPa {what} the pressure limits "
                    f"[{self.config.p_min_kpa:.0f}, {self.config.p_max_kpa:.0f}] kPa",
                    time_s,
                )
        return None

    def _check_supply(self, m: Measurement, time_s: float) -> Trip | None:
        """Step 4 of the reading's checks: the mean chamber pressure (p1 + p2/rod_gain)/2 at or above
        supply_check_fraction x Peq (supply lost otherwise), waived while vented chambers fill on a lift-off."""
        p_mean = 0.5 * (m.p1_kpa + m.p2_kpa / self.rod_gain)
        p_floor = self.config.supply_check_fraction * self.p_eq_kpa
        if p_mean >= p_floor:
            self._filled = True
        elif self.lifting_off and not self._filled:
            # chambers vented while the load sat on its stop: they fill after activation; the
            # check applies once they have reached the floor or the load has left the stop
            return None
        if p_mean < p_floor:
            return self._trip(
                "supply",
                f"mean chamber pressure (p1 + p2/{self.rod_gain:g})/2 = {_num(p_mean, '.1f')} kPa below "
                f"{p_floor:.1f} kPa ({self.config.supply_check_fraction:g} x Peq {self.p_eq_kpa:.1f}): supply lost?",
                time_s,
            )
        return None

    def _on_a_stop(self, y: float) -> bool:
        """True when `y` reads within ``stop_band_mm`` of an end stop (either side of it: sensor noise, zero offset)."""
        band = self.config.stop_band_mm
        stroke = self.stroke_min_mm + self.stroke_max_mm  # = stroke_mm
        return math.isfinite(y) and (abs(y) <= band or abs(y - stroke) <= band)

    @property
    def lifting_off(self) -> bool:
        """True while a load that started on an end stop has not yet been inside the soft limits."""
        return self.liftoff == "stop"

    # ------------------------------------------------------------------ command and estimator checks

    def _check_reference(self, reference_mm: float, time_s: float) -> Trip | None:
        """The reference must be a finite number (a NaN would reach the controller, or the lower soft limit)."""
        if math.isfinite(reference_mm):
            return None
        return self._trip("command", f"reference {reference_mm!r} mm is not a finite number", time_s)

    def _check_command(self, u_prime_kpa: float, time_s: float) -> Trip | None:
        """The controller's command u' (before clipping) must be a finite number."""
        if math.isfinite(u_prime_kpa):
            return None
        return self._trip("command", f"controller command u' = {u_prime_kpa!r} kPa is not a finite number", time_s)

    def _check_estimate(self, a1: float, b2: float, balance_kpa: float, time_s: float) -> Trip | None:
        """Estimator sanity: b2 > 0, |a1| < 1, balance inside the valve span; a sane one may become the safe balance."""
        bad = implausible_model(a1, b2, balance_kpa, self.u_prime_limits_kpa)
        if bad:
            return self._trip("estimator", f"estimator insane: {bad}", time_s)
        self._sane_estimates += 1
        if self._sane_estimates > self.config.estimator_warmup_samples:
            self.safe_balance_kpa = float(balance_kpa)
        return None


def implausible_model(a1: float, b2: float, balance_kpa: float, limits_kpa: tuple[float, float]) -> str | None:
    """Why (a1, b2, balance) of eq. (11) cannot be this plant, or None: b2 > 0 (more lifting pressure must raise
    the load), |a1| < 1 (eq. 7's pole inside the unit circle), the balance inside the valve span (deliverable).

    The one rule for a self-tuner's estimate (each sample), a commissioning's fit and a `--model` file.
    """
    lo, hi = limits_kpa
    if not (math.isfinite(b2) and b2 > 0):
        return f"b2 = {b2!r}: must be > 0 (more lifting pressure must raise the load)"
    if not (math.isfinite(a1) and abs(a1) < 1):
        return f"a1 = {a1!r}: |a1| must be < 1 (eq. 7's pole inside the unit circle)"
    if not (math.isfinite(balance_kpa) and lo <= balance_kpa <= hi):
        return f"balance = {balance_kpa!r} kPa: outside the valve span [{lo:.1f}, {hi:.1f}] kPa (not deliverable)"
    return None


def _one_line(exc: BaseException) -> str:
    """An exception as one short line (pymodbus messages can span lines)."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= 160 else text[:157] + "..."
