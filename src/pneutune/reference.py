"""Reference (set-point) signals and their command-line spec: ``step:10``, ``sine:8@0.2``, ``square:5@0.25``.

A reference is a function of time (s) returning a position (mm) relative to the run's
starting position, so the same spec works on either cylinder.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: Time (s) at which a step reference steps: the record first shows the load at rest.
STEP_DELAY_S = 1.0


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

    def spec(self) -> str:
        """The spec string this reference parses from."""
        if self.kind == "step":
            return f"step:{self.amplitude_mm:g}"
        return f"{self.kind}:{self.amplitude_mm:g}@{self.frequency_hz:g}"


def parse_reference(spec: str) -> Reference:
    """Parse ``step:A``, ``sine:A@F`` or ``square:A@F`` (A in mm, F in Hz); ValueError names the problem."""
    kind, sep, rest = spec.strip().partition(":")
    kind = kind.lower()
    if not sep or kind not in ("step", "sine", "square"):
        raise ValueError(f"reference {spec!r}: expected step:A, sine:A@F or square:A@F")
    amp_s, at, freq_s = rest.partition("@")
    try:
        amp = float(amp_s)
        freq = float(freq_s) if at else 0.0
    except ValueError:
        raise ValueError(f"reference {spec!r}: amplitude and frequency must be numbers") from None
    if not (math.isfinite(amp) and math.isfinite(freq)):
        raise ValueError(f"reference {spec!r}: amplitude and frequency must be finite")
    if kind == "step" and at:
        raise ValueError(f"reference {spec!r}: a step takes no frequency")
    if kind != "step" and not freq > 0:
        raise ValueError(f"reference {spec!r}: {kind} needs a frequency > 0 Hz, e.g. {kind}:8@0.2")
    return Reference(kind, amp, freq)
