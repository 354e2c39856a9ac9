"""Fault injection shared by the in-process sim backend and the rig server.

A fault spec on the command line is ``KIND[:SENSOR][@T]``:

- ``nan:p1@5``         the p1 sensor's voltage reads NaN from t = 5 s;
- ``stuck:position@3`` the position voltage freezes at its value at t = 3 s;
- ``wire-break:p2@4``  the p2 input reads 0 V (an open 4-20 mA loop on its 250 ohm
  shunt: below the 1 V live zero, so detectable; on a +-10 V sensor 0 V is in range
  and only the stuck check can see it);
- ``supply-loss@6``    the twin's supply pressure drops to 0 kPa gauge;
- ``clear:p1@8``       removes a sensor fault.

Wiring and plant faults, the ones `pneutune commission`'s movement test must catch
(docs/commissioning.md); they take no sensor and stay until the twin is reset:

- ``swap-cylinder-lines``   the tubing from the regulators to the cylinder is crossed:
  regulator 1 (and the p1 transducer on its line) feeds the rod-side chamber, regulator 2
  (and p2) the cap side — each pressure follows its own regulator, the motion is reversed;
- ``swap-pressure-sensors`` the p1 and p2 transducers are swapped (p1 reads the rod side);
- ``unplugged-regulator:1`` (or ``:2``) that regulator's command never arrives: it sees
  0 V, its set-point is 0 kPa gauge and it vents its chamber;
- ``blocked``               the load is clamped: a breakaway force of `BLOCKED_BREAKAWAY_N`
  (the twin's stick/slip friction) that no pressure can overcome;
- ``lvdt-reversed``         the position voltage has the wrong sign (the LVDT wired or
  configured reversed): the load rising reads as falling.

T is seconds since the twin started (server) or since the run started (sim backend);
omitted, it is 0.  The rig server exposes the same faults as registers (docs/runtime.md).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from pneutune.runtime.config import SENSOR_ROLES

#: Sensor fault modes and their register codes (rig server FAULT_<sensor> registers).
FAULT_CODES = {"none": 0, "nan": 1, "stuck": 2, "wire-break": 3}
#: Voltage an input reads with its wire broken (V): see the module docstring.
WIRE_BREAK_V = 0.0
#: Supply pressure (kPa gauge) a twin gets when its supply is "lost" (RigParams needs > 0).
SUPPLY_LOST_KPA = 1e-3
#: Wiring and plant faults (no sensor; unplugged-regulator takes 1 or 2).
PLANT_FAULTS = ("swap-cylinder-lines", "swap-pressure-sensors", "unplugged-regulator", "blocked", "lvdt-reversed")
#: Static and Coulomb friction (N) of a blocked (clamped) load: no pressure of the rig overcomes it.
BLOCKED_BREAKAWAY_N = 1.0e5
_KINDS = ("nan", "stuck", "wire-break", "supply-loss", "clear", *PLANT_FAULTS)


@dataclass(frozen=True)
class FaultSpec:
    """One scheduled fault: kind, sensor role (the regulator "1" / "2" for unplugged-regulator; None for
    supply-loss and the other plant faults), start time (s)."""

    kind: str
    sensor: str | None = None
    at_s: float = 0.0

    def spec(self) -> str:
        """The spec string this parses from."""
        s = self.kind + (f":{self.sensor}" if self.sensor else "")
        return s + (f"@{self.at_s:g}" if self.at_s else "")


def parse_fault(spec: str) -> FaultSpec:
    """Parse ``KIND[:SENSOR][@T]``; ValueError names what is wrong."""
    text = spec.strip()
    body, at, t_s = text.partition("@")
    kind, colon, sensor = body.partition(":")
    kind = kind.strip().lower()
    if kind not in _KINDS:
        raise ValueError(f"--fault {spec!r}: unknown kind {kind!r}; choose {', '.join(_KINDS)}")
    try:
        t = float(t_s) if at else 0.0
    except ValueError:
        raise ValueError(f"--fault {spec!r}: time {t_s!r} is not a number of seconds") from None
    if not (math.isfinite(t) and t >= 0):
        raise ValueError(f"--fault {spec!r}: time must be >= 0 s")
    if kind == "unplugged-regulator":
        reg = sensor.strip()
        if reg not in ("1", "2"):
            raise ValueError(
                f"--fault {spec!r}: unplugged-regulator takes the regulator, 1 or 2 (unplugged-regulator:1)"
            )
        return FaultSpec(kind, reg, t)
    if kind == "supply-loss" or kind in PLANT_FAULTS:
        if colon:
            raise ValueError(f"--fault {spec!r}: {kind} takes no sensor")
        return FaultSpec(kind, None, t)
    sensor = sensor.strip()
    if sensor not in SENSOR_ROLES:
        raise ValueError(f"--fault {spec!r}: sensor {sensor!r}; choose {', '.join(SENSOR_ROLES)}")
    return FaultSpec(kind, sensor, t)


class FaultInjector:
    """Current fault state; `apply_volts` corrupts a dict of sensor voltages accordingly.

    `schedule` faults fire when `advance(t_s)` passes their time; `set_mode` changes a
    sensor's fault immediately (the server's fault registers use it).
    """

    def __init__(self, schedule: list[FaultSpec] | tuple[FaultSpec, ...] = ()) -> None:
        self.modes: dict[str, str] = {r: "none" for r in SENSOR_ROLES}
        self.supply_lost = False
        self.plant: set[str] = set()  #: active wiring / plant faults ("unplugged-regulator:1" with its number)
        self._stuck_v: dict[str, float] = {}
        self._pending = sorted(schedule, key=lambda f: f.at_s)

    def set_mode(self, sensor: str, mode: str) -> None:
        """Set `sensor`'s fault mode (none, nan, stuck, wire-break); stuck freezes at the next reading."""
        if sensor not in self.modes:
            raise ValueError(f"unknown sensor {sensor!r}")
        if mode not in FAULT_CODES:
            raise ValueError(f"unknown fault mode {mode!r}")
        if mode != "stuck" or self.modes[sensor] != "stuck":
            self._stuck_v.pop(sensor, None)
        self.modes[sensor] = mode

    def advance(self, t_s: float) -> list[FaultSpec]:
        """Fire the scheduled faults due by `t_s`; returns those fired (for logging)."""
        fired = []
        while self._pending and self._pending[0].at_s <= t_s:
            f = self._pending.pop(0)
            if f.kind == "supply-loss":
                self.supply_lost = True
            elif f.kind in PLANT_FAULTS:
                self.plant.add(f.kind + (f":{f.sensor}" if f.sensor else ""))
            elif f.kind == "clear":
                self.set_mode(_sensor_of(f), "none")
            else:
                self.set_mode(_sensor_of(f), f.kind)
            fired.append(f)
        return fired

    def apply_volts(self, volts: dict[str, float]) -> dict[str, float]:
        """The voltages a faulty DAQ would read, given the healthy ones (role -> V)."""
        out = dict(volts)
        if "swap-cylinder-lines" in self.plant:  # each transducer sits on its regulator's (crossed) line
            out["p1"], out["p2"] = out["p2"], out["p1"]
        if "swap-pressure-sensors" in self.plant:
            out["p1"], out["p2"] = out["p2"], out["p1"]
        if "lvdt-reversed" in self.plant:
            out["position"] = -out["position"]
        for role, mode in self.modes.items():
            if mode == "nan":
                out[role] = math.nan
            elif mode == "wire-break":
                out[role] = WIRE_BREAK_V
            elif mode == "stuck":
                out[role] = self._stuck_v.setdefault(role, volts[role])
        return out

    @property
    def blocked(self) -> bool:
        """True once the ``blocked`` fault has fired (the twin's friction must be made a clamp: `set_blocked`)."""
        return "blocked" in self.plant

    def apply_dacs(self, u1_volts: float, u2_volts: float) -> tuple[float, float]:
        """The regulator commands (u1 to the cap-side chamber's regulator, u2 to the rod side's) the twin gets."""
        if "unplugged-regulator:1" in self.plant:
            u1_volts = 0.0
        if "unplugged-regulator:2" in self.plant:
            u2_volts = 0.0
        if "swap-cylinder-lines" in self.plant:  # regulator 1 feeds the rod side, 2 the cap side
            u1_volts, u2_volts = u2_volts, u1_volts
        return u1_volts, u2_volts


def _sensor_of(f: FaultSpec) -> str:
    """The sensor of a sensor fault; parse_fault gives each one, a hand-made spec without one is refused as
    `FaultInjector.set_mode` refuses an unknown sensor."""
    if f.sensor is None:
        raise ValueError(f"unknown sensor {f.sensor!r}")
    return f.sensor


def set_blocked(rig) -> None:
    """Clamp a twin's load: stick/slip friction of `BLOCKED_BREAKAWAY_N` (through `rig.set_params`)."""
    rig.set_params(
        dataclasses.replace(rig.params, stiction=True, coulomb_n=BLOCKED_BREAKAWAY_N, breakaway_n=BLOCKED_BREAKAWAY_N)
    )


def set_supply(rig, supply_kpa: float) -> None:
    """Change a twin's supply pressure mid-run (kPa gauge; 0 = lost), through `rig.set_params`."""
    rig.set_params(dataclasses.replace(rig.params, supply_kpa=max(SUPPLY_LOST_KPA, float(supply_kpa))))
