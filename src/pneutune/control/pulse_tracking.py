"""Slow tracking by breakaway pulses on a sealed cylinder (issue 22): a staircase of learnt pulses.

Part of the fine positioning mode (`pneutune.control.fine_positioning`): with ``fine_settings={"track_slow":
true}`` the self-tuner's `FineLaw` hands each sample to `PulseTracker.step` first.  Off by default.  The C core
has the same law statement for statement (embedded/src/pt_pulse.c; its preview through ``pt_str_preview``), in
lockstep (tests/embedded/test_pulse_lockstep.py).

Why: below the seal's Stribeck velocity the lip seal's friction falls as the load speeds up, a negative damping
that makes the nominal 4.5 kg load unstable in ~7 ms, far inside one 36.5 ms sample (docs/control.md, "Tracking
the sines"): no sampled law makes it slide smoothly at the 8 mm @ 0.1 Hz sine's 0-5 mm/s, and every friction
feed-forward tried rides the stick-slip (0.74-1.31 mm RMS).  What the twin allows is to move in steps: a
staircase of breakaway pulses (`pneutune.experiments.tracking_floor.pulse_staircase_tracking`, 0.18 mm RMS on
the twin's true stick state).  This law does it from the sensor alone, from no knowledge of the plant.

The law (per sample; ``y`` the measured position, ``r`` the reference, ``ra`` the preview, element i the
reference i + 1 samples ahead):

1. **slow**: the reference moves (it changed over the last `rest_samples` samples or its preview) and its speed,
   the largest |change per sample| over the last `track_window` samples and the preview, is below
   `track_speed_mm_s`.  A square's jump or the 30 mm @ 0.5 Hz sine (94 mm/s; below 30 mm/s for ~0.1 s about
   each reversal only) stays out: the window remembers the speed.
2. **enter** when slow, the load rests (the last `rest_samples` readings within `track_rest_ptp_mm`), the error to
   the reference `track_lead_samples` ahead exceeds `track_enter_mm` and the self-tuner's command has wound
   towards it by more than `stuck_du_kpa` over those samples (a free load would have moved: this keeps an air
   bearing out, whose tracking error is ~0.01 mm).  The self-tuner's law is no longer stepped (frozen, as fine
   positioning at rest); the command moves by at most `slew_kpa` per sample to the hold, the balance estimate Bp
   (eq. 12) at the first entry, kept (the heights are learnt against it).
3. **stuck** (from the sensor): the pulse's length (`pulse_samples` + 2 `ramp_samples`) + 1 samples after it
   began (its after-slip has ended) and the last 2 readings within `track_rest_ptp_mm` (3 sigma of the LVDT's
   0.01 mm noise + its 4.6 um
   ADC step).  Why the LVDT-read stick state failed before (1.5-3.7 mm RMS): fired on the reading just after a
   pulse, the window still held readings from before the after-slip, so 15-17 pulses a run were stacked on a
   sliding load (1.22-1.53 mm RMS with the floor's table; one sample more: 0.44-0.51 mm, no false "stuck");
   and a longer rest window (3-4 readings) slows the staircase to steps it cannot make (1.17-2.25 mm).  The move
   the last pulse made (the mean of those 2 readings against the one before it) is remembered per direction as
   (h, ln m), as `FineLaw` does; a pulse that did not move raises that direction's next height.
4. **pulse**: stuck and the error e to the reference `track_lead_samples` ahead beyond `track_tol_mm`: hold +
   sign(e) h for `pulse_samples` samples (edges ramped by `ramp_samples`, as `FineLaw`'s), h aimed (ln m fitted
   as a line of h over the moves remembered, at most
   `track_max_up_kpa` above the heights seen) at min(`track_aim` |e|, `track_max_move_mm`); else the hold.  The
   slow sine asks ~0.9 mm per step of 3-5 samples: the floor's table (moves up to ~1.3 mm) tracks at
   0.44-0.51 mm on the sensor's stick state (lead 6; 0.33-0.36 mm with lead 8), learnt heights at 0.22-0.23 mm.
5. **leave** when the reference is no longer slow (fast, or at rest: fine positioning at rest takes it from
   there), or |r - y| > `track_exit_mm` (10 mm; while the heights are first learnt the load lags by up to ~5 mm,
   and handing back at fine positioning's 3 mm threw the slow sine about by up to 10 mm RMS): the self-tuner's
   law steps again, its memory brought to rest at y under the hold (as `FineLaw` leaving), its estimator told
   of the gap.

Measured (`python benchmarks/friction_comp.py --nominal --seeds 0,1,2 --fine '{"track_slow": true}'`):
docs/control.md, "Tracking the slow sine by pulses".
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any, Protocol


def pulse_length(pulse_samples: int, ramp_samples: int, rise_samples: int = 0) -> int:
    """The samples a pulse lasts (`pulse_shape`'s): its rise, its top and its drop."""
    return pulse_samples + 2 * ramp_samples + rise_samples


def pulse_shape(i: int, pulse_samples: int, ramp_samples: int, rise_samples: int = 0) -> float:
    """The fraction of a pulse's height at its `i`-th sample (1 first): n + `rise_samples` steps of 1/(n + rise + 1)
    up (n = `ramp_samples`), `pulse_samples` at 1, n steps down (n 0: a sharp drop; n and rise 0: a square pulse).
    Each edge of a square pulse of height h puts h and -h into u's second difference (the regulators' ringing,
    `ringing_kpa`: sum of squares 4 h^2 per pulse); a ramp of n steps puts h/(n+1) and -h/(n+1) there (4 h^2/(n+1)^2
    per pulse); the breakaway needs the peak force (docs/rig.md, "The stick-slip floor"), which the ramp keeps, and
    the move after it how fast the force is taken back (the drop), which a rise ramp keeps too.  C: `fine_shape`
    (pt_fine.c), `pulse_shape` (pt_pulse.c; no rise)."""
    n = ramp_samples
    n_up = n + rise_samples
    if i <= n_up:
        return i / (n_up + 1.0)
    k = pulse_samples + 2 * n + rise_samples + 1 - i  # samples from the end, 1 the last
    if k <= n:
        return k / (n + 1.0)
    return 1.0


def log_move_fit(obs: Any, slope_per_kpa: float) -> tuple[list[float], float, float, float]:
    """ln(move) against the pulse height over `obs` ((height kPa, ln move mm) pairs) by least squares: (the heights,
    their mean, the mean ln move, the slope per kPa); the slope is `slope_per_kpa` while the heights barely differ,
    and kept within 1/5 .. 2 x it (FineLaw's and the slow tracker's pulse heights; pt_fine.c the same)."""
    hs = [o[0] for o in obs]
    ls = [o[1] for o in obs]
    hm = sum(hs) / len(hs)
    lm = sum(ls) / len(ls)
    sxx = sum((x - hm) ** 2 for x in hs)
    slope = slope_per_kpa
    if sxx > 0.05:
        slope = sum((x - hm) * (y - lm) for x, y in zip(hs, ls, strict=True)) / sxx
        slope = min(max(slope, slope_per_kpa / 5), 2 * slope_per_kpa)
    return hs, hm, lm, slope


class TrackSettings(Protocol):
    """The settings the law reads: `pneutune.control.fine_positioning.FinePositioningConfig`'s (that module
    imports this one for its check, so it is named here by what it has; read only, as a frozen dataclass)."""

    @property
    def track_slow(self) -> bool: ...

    @property
    def track_speed_mm_s(self) -> float: ...

    @property
    def track_window(self) -> int: ...

    @property
    def track_lead_samples(self) -> int: ...

    @property
    def track_enter_mm(self) -> float: ...

    @property
    def track_tol_mm(self) -> float: ...

    @property
    def track_rest_ptp_mm(self) -> float: ...

    @property
    def track_aim(self) -> float: ...

    @property
    def track_max_move_mm(self) -> float: ...

    @property
    def track_exit_mm(self) -> float: ...

    @property
    def track_max_up_kpa(self) -> float: ...

    @property
    def rest_samples(self) -> int: ...

    @property
    def memory(self) -> int: ...

    @property
    def pulse_samples(self) -> int: ...

    @property
    def ramp_samples(self) -> int: ...

    @property
    def h0_kpa(self) -> float: ...

    @property
    def grow(self) -> float: ...

    @property
    def step_kpa(self) -> float: ...

    @property
    def max_down_kpa(self) -> float: ...

    @property
    def slope_per_kpa(self) -> float: ...

    @property
    def max_kpa(self) -> float: ...

    @property
    def detect_mm(self) -> float: ...

    @property
    def slew_kpa(self) -> float: ...

    @property
    def stuck_du_kpa(self) -> float: ...


#: The track_* settings of `FinePositioningConfig` (all numbers; `track_slow` is the switch).
TRACK_FIELDS = (
    "track_speed_mm_s",
    "track_window",
    "track_lead_samples",
    "track_enter_mm",
    "track_tol_mm",
    "track_rest_ptp_mm",
    "track_aim",
    "track_max_move_mm",
    "track_exit_mm",
    "track_max_up_kpa",
)
#: The whole-number settings among them.
TRACK_WHOLE = ("track_window", "track_lead_samples")


def check_track(cfg: TrackSettings) -> None:
    """Refuse a bad track_* setting of `cfg` (a `FinePositioningConfig`): ValueError naming
    ``fine_settings.<field>`` and the value."""
    if not isinstance(cfg.track_slow, bool):
        raise ValueError(f"fine_settings.track_slow must be true or false, got {cfg.track_slow!r}")
    for name in TRACK_FIELDS:
        v = getattr(cfg, name)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ValueError(f"fine_settings.{name} must be a finite number, got {v!r}")
        if name in TRACK_WHOLE and int(v) != v:
            raise ValueError(f"fine_settings.{name} must be a whole number, got {v!r}")
        if not v > 0:
            raise ValueError(f"fine_settings.{name} must be > 0, got {v!r}")


class PulseTracker:
    """The slow-tracking law's state and step (module docstring), owned by a `FineLaw`."""

    def __init__(self, config: TrackSettings, sample_time_s: float) -> None:
        self.config = config
        self.ts = float(sample_time_s)  #: the sample time (s): speeds per sample
        self.reset()

    def reset(self) -> None:
        """Not tracking, heights at `h0_kpa`, nothing learnt."""
        cfg = self.config
        self._window = int(cfg.track_window) + 1
        self._rs: deque[float] = deque(maxlen=self._window)
        self._ys: deque[float] = deque(maxlen=cfg.rest_samples)
        self._us: deque[float] = deque(maxlen=cfg.rest_samples)
        self.active = False  #: True while the staircase holds the command (the self-tuner's law frozen)
        self._bal = math.nan
        self._hold = math.nan
        self._h = {1: cfg.h0_kpa, -1: cfg.h0_kpa}
        self._obs: dict[int, deque[tuple[float, float]]] = {1: deque(maxlen=cfg.memory), -1: deque(maxlen=cfg.memory)}
        self._nomove = {1: False, -1: False}
        self._since = 0  # samples since the last pulse began
        self._dir = 0  # the last pulse's direction (0: none to learn from)
        self._y0 = 0.0
        self._target = math.nan
        self._slow_now = False
        self.pulses = 0  #: pulses applied since reset

    @property
    def heights_kpa(self) -> tuple[float, float]:
        """The pulse heights learnt (up, down), kPa of u'."""
        return self._h[1], self._h[-1]

    def _slow(self, r: float, ra: Any) -> tuple[bool, float]:
        """(slow, the reference `track_lead_samples` ahead) from the history and the preview `ra` (None: none)."""
        cfg = self.config
        rs = list(self._rs)
        ahead = [float(x) for x in ra] if ra is not None else []
        target = ahead[min(int(cfg.track_lead_samples), len(ahead)) - 1] if ahead else r
        if len(rs) < self._window:
            return False, target
        seq = rs + ahead
        recent = rs[-cfg.rest_samples :] + ahead
        moving = max(recent) != min(recent)
        fastest = max(abs(b - a) for a, b in zip(seq, seq[1:], strict=False))
        return moving and fastest < cfg.track_speed_mm_s * self.ts, target

    def step(self, owner: Any, r: float, y: float, ra: Any) -> float:
        """u' (kPa) while tracking by pulses, or NaN (the owner's law, or fine positioning, gives this sample's;
        then `record` it).  `owner` the `SelfTuningController`; `ra` the reference previewed (None: none)."""
        cfg = self.config
        self._rs.append(r)
        self._ys.append(y)
        slow, self._target = self._slow(r, ra)
        self._slow_now = slow
        if self.active:
            if not slow or abs(r - y) > cfg.track_exit_mm:
                self.active = False
                self._dir = 0
                self._us.clear()
                owner._resume(y, self._hold, 0.0)
                return math.nan
            return self._pulse(self._target)
        return math.nan

    def record(self, owner: Any, u: float, at_rest_mode: bool) -> None:
        """The command `u` the owner gave this sample (`step` returned NaN); `at_rest_mode` True while fine
        positioning at rest holds it.  Enters (module docstring, 2) from the next sample."""
        cfg = self.config
        self._us.append(u)
        ys = self._ys
        n = cfg.rest_samples
        if at_rest_mode or not self._slow_now or len(ys) < n or len(self._us) < n:
            return
        e = self._target - sum(ys) / len(ys)
        rest = max(ys) - min(ys) < cfg.track_rest_ptp_mm
        winding = math.copysign(1.0, e) * (u - self._us[0]) > cfg.stuck_du_kpa
        if rest and abs(e) > cfg.track_enter_mm and winding:
            self.active = True
            self._hold = u
            if math.isnan(self._bal):  # the hold: the balance at the first entry, kept (as FineLaw's)
                self._bal = float(owner.estimate[2])
            # stuck now: the first pulse fires at once
            self._since = pulse_length(cfg.pulse_samples, cfg.ramp_samples) + 1
            self._dir = 0

    def _pulse(self, target: float) -> float:
        cfg = self.config
        gap = self._bal - self._hold
        self._hold = self._bal if abs(gap) <= cfg.slew_kpa else self._hold + math.copysign(cfg.slew_kpa, gap)
        self._since += 1
        n = pulse_length(cfg.pulse_samples, cfg.ramp_samples)
        if self._since <= n:
            return self._hold + self._dir * self._h[self._dir] * self._shape(self._since)
        if self._hold != self._bal or self._since <= n + 1:
            return self._hold
        last2 = list(self._ys)[-2:]
        if max(last2) - min(last2) >= cfg.track_rest_ptp_mm:
            return self._hold  # still sliding
        ym = 0.5 * (last2[0] + last2[1])
        if self._dir != 0:
            self._adapt(self._dir, self._dir * (ym - self._y0))
            self._dir = 0
        e = target - ym
        if abs(e) <= cfg.track_tol_mm:
            return self._hold
        d = 1 if e > 0 else -1
        self._h[d] = self._height(d, abs(e))
        self._dir = d
        self._y0 = ym
        self._since = 1
        self.pulses += 1
        return self._hold + d * self._h[d] * self._shape(1)

    def _shape(self, i: int) -> float:
        """`pulse_shape` with fine positioning's `pulse_samples` and `ramp_samples` (the pulses are FineLaw's)."""
        return pulse_shape(i, self.config.pulse_samples, self.config.ramp_samples)

    def _adapt(self, d: int, move: float) -> None:
        cfg = self.config
        h = self._h[d]
        if move < cfg.detect_mm:  # did not break free: higher next time
            self._nomove[d] = True
            self._h[d] = min(h * (1.0 + cfg.grow) if not self._obs[d] else h + cfg.step_kpa, cfg.max_kpa)
            return
        self._nomove[d] = False
        self._obs[d].append((h, math.log(move)))

    def _height(self, d: int, err: float) -> float:
        """The height for a move of min(`track_aim` err, `track_max_move_mm`): ln(move) a line of the height
        over the moves remembered (least squares; one move: `slope_per_kpa`), bounded near the heights seen."""
        cfg = self.config
        obs = self._obs[d]
        h_last = self._h[d]
        if not obs:
            return h_last
        hs, hm, lm, slope = log_move_fit(obs, cfg.slope_per_kpa)
        h = hm + (math.log(min(cfg.track_aim * err, cfg.track_max_move_mm)) - lm) / slope
        h = min(max(h, min(hs) - cfg.max_down_kpa), max(hs) + cfg.track_max_up_kpa)
        if self._nomove[d]:
            h = max(h, h_last + cfg.step_kpa)
        return min(max(h, 0.0), cfg.max_kpa)

    def gap(self) -> None:
        """A sample without a measurement: back to the owner's law (as `FineLaw.gap`)."""
        self.active = False
        self._dir = 0
        self._us.clear()
