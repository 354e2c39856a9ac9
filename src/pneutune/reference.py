"""Reference (set-point) signals and their command-line spec: ``step:10``, ``sine:8@0.2``, ``square:5@0.25``,
motion profiles ``move:10@100,2000`` (``,J`` for jerk), ``moves:+10,-10@100,2000/0.5`` and ``csv:path``.

A reference is a function of time (s) returning a position (mm) relative to the run's
starting position, so the same spec works on either cylinder.  Every reference is defined at
every time, ahead of its end too (a move holds its target, a trajectory its last point), so a
controller that previews the reference calls it at t + k Ts.  `check_reference` refuses what no rig can
do; `reference_warnings` warns of what a user likely did not mean (a move under the sensor's resolution,
metres typed for mm).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

#: Time (s) at which a step reference steps: the record first shows the load at rest.
STEP_DELAY_S = 1.0

#: The --reference help of `simulate` and `run`: one meaning in both.
REFERENCE_HELP = (
    "step:A | sine:A@F | square:A@F | move:D@V,A(,J) | moves:D1,D2,...@V,A(,J)(/W) | csv:PATH: A, D mm from "
    "the starting position (the twin starts at mid-stroke), F Hz; a move of D mm at V mm/s, A mm/s^2 (J mm/s^3: "
    "S-curve), dwell W s; csv: columns time_s, position_mm; the reference must stay inside the stroke and F below "
    "the Nyquist frequency."
)


@dataclass(frozen=True)
class Reference:
    """A reference signal: ``kind`` is step, sine or square; amplitude in mm, frequency in Hz."""

    kind: str
    amplitude_mm: float
    frequency_hz: float = 0.0
    delay_s: float = STEP_DELAY_S

    def __call__(self, t_s: float) -> float:
        """Offset (mm) from the starting position at time `t_s`."""
        if self.kind == "step":
            return self.amplitude_mm if t_s >= self.delay_s else 0.0
        if self.kind == "sine":
            return self.amplitude_mm * math.sin(2.0 * math.pi * self.frequency_hz * t_s)
        # square: +A for the first half period after the delay, then -A, ...
        if t_s < self.delay_s:
            return 0.0
        phase = ((t_s - self.delay_s) * self.frequency_hz) % 1.0
        return self.amplitude_mm if phase < 0.5 else -self.amplitude_mm

    def values(self, t_s):  # numpy array in, numpy array out (numpy is imported lazily: a base room)
        """`__call__` at every time of the array `t_s`, bit for bit (the C loop's reference, issue 27); None for a
        sine (numpy's sin need not round as math.sin does: the caller evaluates it point by point)."""
        import numpy as np

        t = np.asarray(t_s, dtype=float)
        if self.kind == "step":
            return np.where(t >= self.delay_s, self.amplitude_mm, 0.0)
        if self.kind == "sine":
            return None
        # np.remainder rounds as Python's float % (fmod, then the divisor's sign)
        phase = np.remainder((t - self.delay_s) * self.frequency_hz, 1.0)
        return np.where(t < self.delay_s, 0.0, np.where(phase < 0.5, self.amplitude_mm, -self.amplitude_mm))

    def spec(self) -> str:
        """The spec string this reference parses from."""
        if self.kind == "step":
            return f"step:{self.amplitude_mm:g}"
        return f"{self.kind}:{self.amplitude_mm:g}@{self.frequency_hz:g}"


def parse_reference(spec: str) -> AnyReference:
    """Parse ``step:A``, ``sine:A@F`` or ``square:A@F`` (A in mm, F in Hz), or a motion profile
    (``move:``, ``moves:``, ``csv:``: `parse_profile`); ValueError names the problem.

    A spec that is not a string raises TypeError.  Whether the reference fits the stroke and the
    sample rate is `check_reference`'s question (it needs the rig).
    """
    if not isinstance(spec, str):
        raise TypeError(
            f"reference must be a str such as 'step:10' or 'sine:8@0.2', got {type(spec).__name__} {spec!r}"
        )
    kind, sep, rest = spec.strip().partition(":")
    kind = kind.lower()
    if sep and kind in PROFILE_KINDS:
        return parse_profile(spec)
    if not sep or kind not in ("step", "sine", "square"):
        raise ValueError(
            f"reference {spec!r}: expected step:A, sine:A@F, square:A@F (A in mm, F in Hz), "
            "move:D@V,A[,J], moves:D1,D2@V,A[,J][/W] or csv:PATH"
        )
    amp_s, at, freq_s = rest.partition("@")
    if kind == "step" and at:
        raise ValueError(f"reference {spec!r}: a step takes no frequency (step:A, A in mm)")
    try:
        amp = float(amp_s)
    except ValueError:
        want = "step:A needs a number A (mm)" if kind == "step" else f"{kind}:A@F needs a number A (mm)"
        raise ValueError(f"reference {spec!r}: {want}, got {amp_s.strip()!r}") from None
    try:
        freq = float(freq_s) if at else 0.0
    except ValueError:
        raise ValueError(f"reference {spec!r}: {kind}:A@F needs a number F (Hz), got {freq_s.strip()!r}") from None
    if not math.isfinite(amp):
        raise ValueError(f"reference {spec!r}: the amplitude must be finite (mm)")
    if not math.isfinite(freq):
        raise ValueError(f"reference {spec!r}: the frequency must be finite (Hz)")
    if kind != "step" and not freq > 0:
        raise ValueError(f"reference {spec!r}: {kind} needs a frequency > 0 Hz, e.g. {kind}:8@0.2")
    return Reference(kind, amp, freq)


def reference_span_mm(ref: AnyReference) -> tuple[float, float]:
    """(lowest, highest) offset from the starting position the reference asks for (mm)."""
    if not isinstance(ref, Reference):
        return ref.span_mm()
    a = ref.amplitude_mm
    if ref.kind == "step":
        return min(0.0, a), max(0.0, a)
    return -abs(a), abs(a)


def check_reference(
    ref: AnyReference,
    *,
    stroke_mm: float,
    sample_time_s: float,
    start_mm: float | None = None,
    margin_mm: float = 1.0,
    name: str = "--reference",
) -> AnyReference:
    """`ref` if it is physically meaningful on a rig; else ValueError naming `name` and the accepted range.

    - its frequency is below the Nyquist frequency 1 / (2 Ts) (a sine or square; a motion profile's
      limits were checked when it was built);
    - from `start_mm` (mm above the bottom stop; None when not known before the run, as on
      hardware) it stays within ``[margin, stroke - margin]``; with an unknown start only the
      span is checked (it must fit inside the margins somewhere).
    """
    if isinstance(ref, Reference) and ref.kind != "step":
        nyquist = 0.5 / sample_time_s
        if not ref.frequency_hz < nyquist:
            raise ValueError(
                f"{name} {ref.spec()}: {ref.frequency_hz:g} Hz is not below the Nyquist frequency "
                f"{nyquist:.3g} Hz of the {sample_time_s * 1e3:g} ms sample time"
            )
    lo_off, hi_off = reference_span_mm(ref)
    lo_ok, hi_ok = margin_mm, stroke_mm - margin_mm
    if start_mm is None:
        room = hi_ok - lo_ok
        if hi_off - lo_off > room:
            raise ValueError(
                f"{name} {ref.spec()}: spans {hi_off - lo_off:g} mm, more than the {room:g} mm of the "
                f"{stroke_mm:g} mm stroke inside the {margin_mm:g} mm margins"
            )
        return ref
    lo, hi = start_mm + lo_off, start_mm + hi_off
    if lo < lo_ok - 1e-9 or hi > hi_ok + 1e-9:
        a_lo, a_hi = lo_ok - start_mm, hi_ok - start_mm
        raise ValueError(
            f"{name} {ref.spec()}: reaches {lo:g}..{hi:g} mm, outside the stroke "
            f"[{lo_ok:g}, {hi_ok:g}] mm ({stroke_mm:g} mm less {margin_mm:g} mm margins); from the start "
            f"at {start_mm:g} mm a step or move may go {a_lo:+g}..{a_hi:+g} mm, a sine or square "
            f"+-{min(-a_lo, a_hi):g} mm"
        )
    return ref


#: The largest move distance accepted (mm): far past any stroke, small enough that a profile's arithmetic stays
#: finite (a distance of 1e103 mm overflowed the segment table's cube).
MAX_DISTANCE_MM = 1e6
#: The longest move accepted (s, about 11 days): its limits were mistyped past that, and the segment table's cube
#: of a duration stays finite (the fuzzer's acceleration 2.4e-269 mm/s^2 asked for 4e268 s and overflowed it).
MAX_MOVE_S = 1e6


#: A reference whose largest offset is below this many sensor counts (or noise standard deviations) is
#: warned about: the controller cannot tell such a move from the sensor's own steps and noise.
RESOLVABLE_COUNTS = 3.0


def reference_warnings(
    ref: AnyReference,
    *,
    resolution_mm: float,
    noise_mm: float = 0.0,
    stroke_mm: float | None = None,
    name: str = "--reference",
) -> list[str]:
    """Why `ref` may not be what the user meant (a warning each, one line; [] when none): a move smaller than
    `RESOLVABLE_COUNTS` x the position sensor's resolution `resolution_mm` or noise std `noise_mm`, and, when
    its numbers in metres would be a move of the `stroke_mm` stroke, that it looks typed in metres
    (``step:0.005`` for ``step:5``)."""
    lo, hi = reference_span_mm(ref)
    reach = max(abs(lo), abs(hi))
    floor = RESOLVABLE_COUNTS * max(resolution_mm, noise_mm)
    if not 0.0 < reach < floor:
        return []
    sensor = f"the position sensor's resolution {resolution_mm:.2g} mm" + (
        f" and noise {noise_mm:.2g} mm" if noise_mm > 0 else ""
    )
    msg = f"{name} {ref.spec()} moves at most {reach:.3g} mm: under {RESOLVABLE_COUNTS:g} x {sensor}"
    if stroke_mm is not None and 1e3 * (hi - lo) < stroke_mm:
        msg += f"; typed in metres? {reach:g} m is {reach * 1e3:g} mm (the units are mm)"
    return [msg]


# --- motion profiles (issue 21): point-to-point moves, sequences of them, trajectories from a CSV ------------
#
# A move of D mm under velocity, acceleration and optional jerk limits is the textbook minimum-time profile
# with zero velocity and acceleration at both ends: without a jerk limit the trapezoidal velocity profile
# (Biagiotti & Melchiorri, "Trajectory Planning for Automatic Machines and Robots", Springer 2008,
# Sec. 3.2), with one the double S (seven segments of constant jerk, ibid. Sec. 3.4, the case
# v0 = v1 = 0).  Both are stored as segments of constant jerk with a given acceleration at their start
# (the trapezoid's acceleration jumps), and evaluated by integrating within the segment.

#: The spec kinds of the motion profiles (`parse_profile`).
PROFILE_KINDS = ("move", "moves", "csv")


def _limit(spec: str, what: str, value: float, unit: str) -> float:
    """`value` if it is a finite number > 0, else ValueError naming the field (one line)."""
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"reference {spec!r}: the {what} must be a finite number > 0 {unit}, got {value:g}")
    return value


@dataclass(frozen=True)
class TrapezoidalMove:
    """A point-to-point move of `distance_mm` (signed) from rest to rest, starting at `start_s`.

    Velocity limit `velocity_mm_s`, acceleration limit `accel_mm_s2`; with `jerk_mm_s3` the
    jerk-limited S-curve (double S, Biagiotti & Melchiorri 2008, Sec. 3.4), without it the
    trapezoidal velocity profile (ibid. Sec. 3.2).  The minimum-time profile under the limits:
    a short move does not reach the velocity limit (triangular velocity), a very short jerk-limited
    one not the acceleration limit either.  Before `start_s` the offset is 0, after the end it holds
    `distance_mm`.
    """

    distance_mm: float
    velocity_mm_s: float
    accel_mm_s2: float
    jerk_mm_s3: float | None = None
    start_s: float = STEP_DELAY_S
    #: (duration s, acceleration at its start, jerk, offset at its start, velocity at its start) per segment
    _table: tuple[tuple[float, float, float, float, float], ...] = field(
        init=False, repr=False, compare=False, default=()
    )

    def __post_init__(self) -> None:
        spec = self.spec()
        if not (math.isfinite(self.distance_mm) and 0 < abs(self.distance_mm) <= MAX_DISTANCE_MM):
            raise ValueError(f"reference {spec!r}: the distance D must be a number != 0 within ±{MAX_DISTANCE_MM:g} mm")
        _limit(spec, "velocity V", self.velocity_mm_s, "mm/s")
        _limit(spec, "acceleration A", self.accel_mm_s2, "mm/s^2")
        if self.jerk_mm_s3 is not None:
            _limit(spec, "jerk J", self.jerk_mm_s3, "mm/s^3")
        if not (math.isfinite(self.start_s) and self.start_s >= 0):
            raise ValueError(f"reference {spec!r}: the start time must be a finite number >= 0 s, got {self.start_s:g}")
        try:
            segments = self._segments()
            total_s = sum(seg[0] for seg in segments)
        except OverflowError:  # a power of limits far apart (A^2 / J, squared) leaves the float range
            raise ValueError(
                f"reference {spec!r}: the limits V, A and J lie too far apart to plan the move (an overflow)"
            ) from None
        if not (math.isfinite(total_s) and total_s <= MAX_MOVE_S):
            raise ValueError(
                f"reference {spec!r}: the move would last {total_s:g} s, more than {MAX_MOVE_S:g} s: "
                "raise the velocity V or the acceleration A (or the jerk J)"
            )
        table, p, vel = [], 0.0, 0.0
        for dur, acc, jerk in segments:
            table.append((dur, acc, jerk, p, vel))
            p += vel * dur + acc * dur * dur / 2.0 + jerk * dur**3 / 6.0
            vel += acc * dur + jerk * dur * dur / 2.0
        object.__setattr__(self, "_table", tuple(table))  # evaluated every sample (and ahead): computed once

    def _segments(self) -> list[tuple[float, float, float]]:
        """(duration s, acceleration at its start mm/s^2, jerk mm/s^3) of each segment, for |D|."""
        h, v, a = abs(self.distance_mm), self.velocity_mm_s, self.accel_mm_s2
        if self.jerk_mm_s3 is None:  # trapezoid (Sec. 3.2): accelerate, cruise, decelerate
            if h >= v * v / a:
                ta, tv = v / a, h / v - v / a
            else:  # triangular: the velocity limit is not reached
                ta, tv = math.sqrt(h / a), 0.0
            return [(ta, a, 0.0), (tv, 0.0, 0.0), (ta, -a, 0.0)]
        j = self.jerk_mm_s3
        # double S (Sec. 3.4, v0 = v1 = 0): first assume the velocity limit is reached
        if v * j >= a * a:
            tj, ta = a / j, a / j + v / a
        else:  # the acceleration limit is not reached on the way to v
            tj = math.sqrt(v / j)
            ta = 2.0 * tj
        tv = h / v - ta
        if tv < 0:  # the velocity limit is not reached: no cruise
            tv = 0.0
            tj = a / j
            ta = (a * a / j + math.sqrt((a * a / j) ** 2 + 4.0 * h * a)) / (2.0 * a)
            if ta < 2.0 * tj:  # nor the acceleration limit: jerk phases only, h = 2 j tj^3
                tj = (h / (2.0 * j)) ** (1.0 / 3.0)
                ta = 2.0 * tj
        alim = j * tj
        tc = ta - 2.0 * tj  # constant-acceleration time
        return [
            (tj, 0.0, j),
            (tc, alim, 0.0),
            (tj, alim, -j),
            (tv, 0.0, 0.0),
            (tj, 0.0, -j),
            (tc, -alim, 0.0),
            (tj, -alim, j),
        ]

    @property
    def duration_s(self) -> float:
        """Time (s) from the move's start to its end (at rest on the target)."""
        return sum(row[0] for row in self._table)

    @property
    def end_s(self) -> float:
        """Time (s) at which the profile reaches the target."""
        return self.start_s + self.duration_s

    def offset(self, tau_s: float) -> float:
        """Offset (mm) from where the move starts, `tau_s` after its start (0 before, D after the end)."""
        if not tau_s > 0:
            return 0.0
        sign = 1.0 if self.distance_mm > 0 else -1.0
        for dur, acc, jerk, p, vel in self._table:
            if tau_s <= dur:
                t = tau_s
                return sign * (p + vel * t + acc * t * t / 2.0 + jerk * t**3 / 6.0)
            tau_s -= dur
        return self.distance_mm  # held after the end (exact: no accumulated rounding)

    def __call__(self, t_s: float) -> float:
        """Offset (mm) from the starting position at time `t_s`."""
        return self.offset(t_s - self.start_s)

    def span_mm(self) -> tuple[float, float]:
        """(lowest, highest) offset from the starting position (mm): the move is monotonic."""
        return min(0.0, self.distance_mm), max(0.0, self.distance_mm)

    def limits_spec(self) -> str:
        """``V,A`` or ``V,A,J``: the limits as the spec writes them."""
        j = "" if self.jerk_mm_s3 is None else f",{self.jerk_mm_s3:g}"
        return f"{self.velocity_mm_s:g},{self.accel_mm_s2:g}{j}"

    def spec(self) -> str:
        """The spec string this move parses from (``move:D@V,A[,J]``, starting at `STEP_DELAY_S`)."""
        return f"move:{self.distance_mm:g}@{self.limits_spec()}"


@dataclass(frozen=True)
class MotionProfile:
    """Moves one after the other, each relative to the previous target, with `dwell_s` of rest between them.

    The first move starts at `start_s`; move i + 1 starts `dwell_s` after move i ends.  After the last
    move the profile holds its final target.  `moves` may mix limits (the spec string needs them equal).
    """

    moves: tuple[TrapezoidalMove, ...]
    dwell_s: float = STEP_DELAY_S
    start_s: float = STEP_DELAY_S
    _starts: tuple[float, ...] = field(init=False, repr=False, compare=False, default=())
    _bases: tuple[float, ...] = field(init=False, repr=False, compare=False, default=())

    def __post_init__(self) -> None:
        object.__setattr__(self, "moves", tuple(self.moves))
        if not self.moves or not all(isinstance(m, TrapezoidalMove) for m in self.moves):
            raise ValueError(f"reference {self.spec()!r}: a MotionProfile needs one or more TrapezoidalMove")
        for what, v in (("dwell W", self.dwell_s), ("start time", self.start_s)):
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"reference {self.spec()!r}: the {what} must be a finite number >= 0 s, got {v:g}")
        starts, t = [], self.start_s
        for m in self.moves:
            starts.append(t)
            t += m.duration_s + self.dwell_s
        object.__setattr__(self, "_starts", tuple(starts))
        object.__setattr__(self, "_bases", (0.0, *self.targets_mm()[:-1]))  # where move i starts from

    @property
    def end_s(self) -> float:
        """Time (s) at which the last move reaches its target."""
        return self._starts[-1] + self.moves[-1].duration_s

    def targets_mm(self) -> list[float]:
        """The offset (mm) from the starting position at the end of each move."""
        out, p = [], 0.0
        for m in self.moves:
            p += m.distance_mm
            out.append(p)
        return out

    def __call__(self, t_s: float) -> float:
        """Offset (mm) from the starting position at time `t_s`."""
        i = bisect.bisect_right(self._starts, t_s) - 1  # the last move started by t_s (-1: none yet)
        if i < 0:
            return 0.0
        base = self._bases[i]
        return base + self.moves[i].offset(t_s - self._starts[i])

    def span_mm(self) -> tuple[float, float]:
        """(lowest, highest) offset from the starting position (mm): at the start or a target."""
        pts = [0.0, *self.targets_mm()]
        return min(pts), max(pts)

    def spec(self) -> str:
        """``moves:D1,D2,...@V,A[,J]/W``; moves of mixed limits write each move's spec, joined by ``;``."""
        moves = getattr(self, "moves", ())
        lims = {m.limits_spec() for m in moves if isinstance(m, TrapezoidalMove)}
        ds = ",".join(f"{m.distance_mm:+g}" for m in moves if isinstance(m, TrapezoidalMove))
        if len(lims) == 1:
            return f"moves:{ds}@{lims.pop()}/{self.dwell_s:g}"
        return ";".join(m.spec() for m in moves if isinstance(m, TrapezoidalMove)) or "moves:"


class Trajectory:
    """A trajectory (time s, offset mm from the starting position), interpolated linearly in between.

    Before the first time it holds the first position, after the last the last one.  Times are
    strictly increasing, finite and >= 0; positions finite (`check_reference` checks the stroke).
    `source` is the CSV path the spec names (`Trajectory.from_csv`).
    """

    def __init__(self, times_s, positions_mm, source: str = "") -> None:
        import numpy as np

        self.source = str(source)
        where = f"reference {self.spec()!r}"
        t = np.asarray(times_s, dtype=float).ravel()
        y = np.asarray(positions_mm, dtype=float).ravel()
        if t.shape != y.shape:
            raise ValueError(f"{where}: {t.size} times but {y.size} positions")
        if t.size < 2:
            raise ValueError(f"{where}: needs at least 2 points (time_s, position_mm), got {t.size}")
        for name, a, unit in (("time_s", t, "s"), ("position_mm", y, "mm")):
            bad = np.nonzero(~np.isfinite(a))[0]
            if bad.size:
                raise ValueError(f"{where}: point {bad[0] + 1}: {name} must be finite {unit}, got {a[bad[0]]}")
        if t[0] < 0:
            raise ValueError(f"{where}: point 1: time_s must be >= 0 s, got {t[0]:g}")
        back = np.nonzero(np.diff(t) <= 0)[0]
        if back.size:
            k = int(back[0]) + 2
            raise ValueError(
                f"{where}: point {k}: time_s must increase strictly, got {t[k - 1]:g} s after {t[k - 2]:g} s"
            )
        self.times_s = t
        self.positions_mm = y

    @classmethod
    def from_csv(cls, path: str) -> Trajectory:
        """Read ``time_s,position_mm`` rows (a header line naming them is optional; ``#`` comments)."""
        where = f"reference 'csv:{path}'"
        if not str(path).strip():
            raise ValueError(f"{where}: expected csv:PATH, a CSV file of time_s,position_mm")
        try:
            with open(path, encoding="utf-8") as fh:
                lines = fh.read().splitlines()
        except (OSError, UnicodeDecodeError) as exc:
            why = getattr(exc, "strerror", None) or str(exc)
            raise ValueError(f"{where}: cannot read {path}: {why}") from None
        times: list[float] = []
        positions: list[float] = []
        header_seen = False
        for no, line in enumerate(lines, 1):
            text = line.split("#", 1)[0].strip()
            if not text:
                continue
            cells = [c.strip() for c in text.split(",")]
            if len(cells) != 2:
                raise ValueError(f"{where}: {path} line {no}: expected 2 columns time_s,position_mm, got {len(cells)}")
            if not times and not header_seen and not _is_number(cells[0]):
                if [c.lower() for c in cells] != ["time_s", "position_mm"]:
                    raise ValueError(f"{where}: {path} line {no}: expected the header time_s,position_mm, got {text!r}")
                header_seen = True
                continue
            for col, cell in zip(("time_s", "position_mm"), cells, strict=True):
                if not _is_number(cell):
                    raise ValueError(f"{where}: {path} line {no}: {col} {cell!r} is not a number")
            times.append(float(cells[0]))
            positions.append(float(cells[1]))
        return cls(times, positions, source=str(path))

    @property
    def end_s(self) -> float:
        """Time (s) of the last point: the trajectory holds its last position after it."""
        return float(self.times_s[-1])

    def __call__(self, t_s: float) -> float:
        """Offset (mm) from the starting position at time `t_s` (linear interpolation, ends held)."""
        import numpy as np

        return float(np.interp(t_s, self.times_s, self.positions_mm))

    def span_mm(self) -> tuple[float, float]:
        """(lowest, highest) offset from the starting position (mm) over the points."""
        return float(self.positions_mm.min()), float(self.positions_mm.max())

    def spec(self) -> str:
        """``csv:PATH``."""
        return f"csv:{self.source}"

    def __repr__(self) -> str:
        return f"Trajectory({self.spec()!r}, {getattr(self, 'times_s', ()).__len__()} points)"


#: Every reference `parse_reference` returns: a function of time (s) -> offset (mm), with ``spec()``.
AnyReference = Reference | TrapezoidalMove | MotionProfile | Trajectory


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _numbers(spec: str, text: str, what: str) -> list[float]:
    out = []
    for cell in text.split(","):
        try:
            out.append(float(cell))
        except ValueError:
            raise ValueError(f"reference {spec!r}: {what} needs numbers, got {cell.strip()!r}") from None
    return out


def parse_profile(spec: str) -> TrapezoidalMove | MotionProfile | Trajectory:
    """Parse ``move:D@V,A[,J]``, ``moves:D1,D2,...@V,A[,J][/W]`` or ``csv:PATH``; ValueError names the field.

    D in mm (signed; in `moves` each relative to the previous target), V mm/s, A mm/s^2, J mm/s^3
    (given: the S-curve), W the dwell (s) between moves (default `STEP_DELAY_S`).  The first move
    starts at `STEP_DELAY_S`.  ``csv:PATH`` reads `Trajectory.from_csv`.
    """
    kind, _, rest = spec.strip().partition(":")
    kind = kind.lower()
    if kind == "csv":
        return Trajectory.from_csv(rest.strip())
    form = "move:D@V,A[,J]" if kind == "move" else "moves:D1,D2,...@V,A[,J][/W]"
    dist_s, at, lim_s = rest.partition("@")
    if not at:
        raise ValueError(f"reference {spec!r}: expected {form} (D mm, V mm/s, A mm/s^2, J mm/s^3)")
    dwell = STEP_DELAY_S
    if kind == "moves":
        lim_s, slash, dwell_s = lim_s.partition("/")
        if slash:
            try:
                dwell = float(dwell_s)
            except ValueError:
                raise ValueError(
                    f"reference {spec!r}: the dwell W needs a number (s), got {dwell_s.strip()!r}"
                ) from None
    lims = _numbers(spec, lim_s, f"{form}: V,A[,J]")
    if len(lims) not in (2, 3):
        raise ValueError(f"reference {spec!r}: {form} takes 2 or 3 limits V,A[,J], got {len(lims)}")
    dists = _numbers(spec, dist_s, f"{form}: D")
    if kind == "move" and len(dists) != 1:
        raise ValueError(f"reference {spec!r}: a move takes one distance D; use moves:D1,D2,...@V,A for several")
    jerk = lims[2] if len(lims) == 3 else None
    moves = tuple(TrapezoidalMove(d, lims[0], lims[1], jerk) for d in dists)
    if kind == "move":
        return moves[0]
    if not (math.isfinite(dwell) and dwell >= 0):
        raise ValueError(f"reference {spec!r}: the dwell W must be a finite number >= 0 s, got {dwell:g}")
    return MotionProfile(moves, dwell_s=dwell)
