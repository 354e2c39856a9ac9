"""The live view's loop side (issue 15): rows out to a dashboard process, an operator stop back.

The loop comes first.  `DashboardFeed` starts the dashboard's web server in a **separate
process** (`pneutune.runtime.dashboard_server`: tornado, HTTP + WebSocket, the page and its
vendored uPlot) and talks to it over a Unix datagram socket pair:

- each logged row goes out as one datagram (fixed columns, packed doubles: ~1 µs) with a
  **non-blocking** send into a **bounded** socket buffer (``SO_SNDBUF`` and the kernel's
  datagram queue): when the server or a browser stalls and the buffer is full, the row is
  dropped for the view — never for the log — and counted; the count rides on the next row
  that gets through, so the page says how many it lost;
- the server sends back one-byte commands: ``S`` = operator stop (button or Escape on the
  page), checked by the runner once per sample (`Runner.operator_stop`): the next sample
  trips through the safe state with the reason ``operator-stop``.  With ``--dashboard-control``
  the server also accepts, with the run's token, ``F`` + a double: a new reference (mm,
  absolute), which `ReferenceOverride` holds from the next sample on.

The server process never shares the loop's interpreter (its GIL, its garbage, its JSON
encoding), so a browser costs the loop one send and one poll per sample.  It is told the end
of the run by an ``E`` datagram and exits by itself when this process dies (its stdin closes).
"""

from __future__ import annotations

import json
import math
import os
import secrets
import socket
import struct
import subprocess
import sys
import time
from collections.abc import Callable

from pneutune._json import json_safe
from pneutune.runtime.log import LOG_COLUMNS, TEXT_COLUMNS

#: Supervisor states as they travel (index) and as the page shows them.
STATES = ("ok", "io-miss", "tripped", "stopped")
_STATE_CODE = {s: float(i) for i, s in enumerate(STATES)}

#: The numeric columns of a run's view: the log's numbers plus what the page needs beside them.
RUN_COLUMNS = tuple(c for c in LOG_COLUMNS if c not in TEXT_COLUMNS) + (
    "state",  # supervisor state (index into STATES)
    "io_misses",  # failed exchanges so far (the supervisor's count)
    "true_balance_kpa",  # the twin's true balance (sim backend), NaN on hardware
    "view_dropped",  # rows this feed could not hand to the server so far (buffer full)
    "sent_unix_s",  # time.time() when the row left the loop (view latency: the page compares its clock)
)

#: The rig-server's view: the twin's truth beside what the client wrote.
TWIN_COLUMNS = (
    "time_s",
    "position_mm",
    "velocity_mm_s",
    "acceleration_mm_s2",
    "friction_n",
    "pneumatic_force_n",
    "p1_kpa",
    "p2_kpa",
    "p1_pilot_kpa",
    "p2_pilot_kpa",
    "u1_volts",
    "u2_volts",
    "supply_kpa",
    "true_balance_kpa",
    "position_v",
    "dac_writes",
    "late_ticks",
    "held",
    "state",
    "io_misses",
    "view_dropped",
    "sent_unix_s",
)

#: Bytes of socket buffer between the loop and the server (bounded: a full buffer drops view rows).
SNDBUF_BYTES = 256 * 1024

#: Autoscale never narrows a panel below this many noise standard deviations of its sensor (the twin's
#: `RigParams` noise: LVDT 0.01 mm, pressure transducer 0.1 kPa), so 0.01 mm of LVDT noise on a load at rest is
#: a thin band (±3 sigma = 12 % of the height), not full-height wiggles.
FLOOR_NOISE_STDS = 50.0
#: The smallest step of a regulator command (V): the LabJack T7's DAC, 12 bits over 0-5 V (T7 datasheet).
DAC_STEP_V = 5.0 / 4096
#: Period errors below this (s) are a simulated clock's rounding, not a period: no timing distribution drawn.
PERIOD_FLOOR_S = 1e-6


def span_floors() -> dict[str, float]:
    """Panel id -> the smallest y span autoscale shows (its unit), from the sensors' noise and the DAC step."""
    from pneutune.rig import AIRPEL

    return {
        "position": FLOOR_NOISE_STDS * AIRPEL.position_noise_mm,
        "pressure": FLOOR_NOISE_STDS * AIRPEL.pressure_noise_kpa,
        "balance": FLOOR_NOISE_STDS * AIRPEL.pressure_noise_kpa,
        "volts": FLOOR_NOISE_STDS * DAC_STEP_V,
    }


def run_panels(limits_kpa: tuple[float, float] | None) -> list[dict]:
    """The plots of a run's page: title, y unit, series (column, label), constant lines, and where a sensor
    bounds it, the smallest span autoscale shows (`min_span`, `span_floors`)."""
    lo, hi = limits_kpa if limits_kpa else (math.nan, math.nan)
    consts = [{"label": "u' min", "value": lo}, {"label": "u' max", "value": hi}] if limits_kpa else []
    floors = span_floors()
    panels: list[dict] = [
        {
            "id": "position",
            "title": "Position and reference",
            "unit": "mm",
            "series": [["reference_mm", "reference r"], ["position_mm", "position y"]],
        },
        {
            "id": "pressure",
            "title": "Chamber pressures and command u' (with its limits)",
            "unit": "kPa",
            "series": [["p1_kpa", "p1"], ["p2_kpa", "p2"], ["u_prime_kpa", "u'"]],
            "consts": consts,
        },
        {"id": "volts", "title": "Valve commands", "unit": "V", "series": [["u1_volts", "u1"], ["u2_volts", "u2"]]},
        {"id": "a1", "title": "Estimate a1", "unit": "1", "series": [["a1", "a1"]]},
        {"id": "b2", "title": "Estimate b2", "unit": "mm/kPa/sample²", "series": [["b2", "b2"]]},
        {
            "id": "balance",
            "title": "Balance: estimate, safe state, truth (twin)",
            "unit": "kPa",
            "series": [
                ["balance_kpa", "estimate"],
                ["safe_balance_kpa", "safe state"],
                ["true_balance_kpa", "true (twin)"],
            ],
        },
        {
            "id": "timing",
            "title": "Timing per sample",
            "unit": "µs",
            "scale": 1e6,
            "series": [["period_error_s", "period error"], ["compute_time_s", "compute"], ["io_read_s", "read"]],
        },
    ]
    for p in panels:
        if p["id"] in floors:
            p["min_span"] = floors[p["id"]]
    return panels


def twin_panels() -> list[dict]:
    """The plots of the rig-server's page."""
    return [
        {"id": "position", "title": "True position", "unit": "mm", "series": [["position_mm", "position (true)"]]},
        {"id": "velocity", "title": "True velocity", "unit": "mm/s", "series": [["velocity_mm_s", "velocity"]]},
        {
            "id": "friction",
            "title": "Friction and pneumatic force",
            "unit": "N",
            "series": [["friction_n", "friction"], ["pneumatic_force_n", "pneumatic force"]],
        },
        {
            "id": "pressure",
            "title": "Chambers and regulator set-points (true)",
            "unit": "kPa",
            "series": [
                ["p1_kpa", "p1"],
                ["p2_kpa", "p2"],
                ["p1_pilot_kpa", "p1 set-point"],
                ["p2_pilot_kpa", "p2 set-point"],
                ["true_balance_kpa", "true balance"],
            ],
        },
        {
            "id": "volts",
            "title": "DAC volts the client wrote",
            "unit": "V",
            "series": [["u1_volts", "DAC u1"], ["u2_volts", "DAC u2"]],
        },
    ]


def parse_listen(option: str, spec: str) -> tuple[str, int]:
    """``[HOST:]PORT`` -> (host, port); loopback unless a host is given (one-line ValueError)."""
    text = str(spec).strip()
    host, sep, port_s = text.rpartition(":")
    if not sep:
        host = "127.0.0.1"
    host = host.strip("[]") or "127.0.0.1"
    try:
        port = int(port_s)
    except ValueError:
        raise ValueError(f"{option} {spec!r}: expected [HOST:]PORT, e.g. 8050 or 127.0.0.1:8050") from None
    if not 0 <= port <= 65535:
        raise ValueError(f"{option} {spec!r}: port must be in 0..65535")
    return host, port


class ReferenceOverride:
    """A run's reference that the dashboard may replace (``--dashboard-control`` with the token).

    Called as the runner's ``reference(t) -> offset_mm``; after `set_absolute(mm)` it returns
    that position less the run's start position (the runner still keeps it inside the soft
    stroke limits less the reference margin).
    """

    def __init__(self, reference: Callable[[float], float]) -> None:
        self.reference = reference
        self.start_mm = math.nan
        self.override_mm: float | None = None

    def set_absolute(self, mm: float) -> None:
        if math.isfinite(mm):
            self.override_mm = float(mm)

    def __call__(self, t: float) -> float:
        if self.override_mm is not None and math.isfinite(self.start_mm):
            return self.override_mm - self.start_mm
        return self.reference(t)

    def spec(self) -> str:
        return self.reference.spec() if hasattr(self.reference, "spec") else repr(self.reference)


class DashboardFeed:
    """The loop's end of the dashboard (module docstring).

    ``DashboardFeed(host, port, kind="run", meta=..., panels=..., columns=...)`` then `start()`
    (spawns the server, waits for its URL), `push(row)` once per sample, `poll()` once per
    sample (the operator's command, or None), `close(outcome)` at the end.
    """

    def __init__(
        self,
        host: str,
        port: int,
        *,
        kind: str = "run",
        meta: dict | None = None,
        panels: list[dict] | None = None,
        columns: tuple[str, ...] = RUN_COLUMNS,
        control: bool = False,
        option: str = "--dashboard",
    ) -> None:
        self.host, self.port = host, int(port)
        self.kind = kind
        self.meta = dict(meta or {})
        self.panels = panels if panels is not None else run_panels(None)
        self.columns = tuple(columns)
        self.option = option
        self.token = secrets.token_urlsafe(12) if control else ""
        self.url = ""
        self.dropped = 0  #: rows the buffer refused so far
        self.sent = 0  #: rows handed to the server
        self.stop_requested = False
        self.device: dict = {}
        self.reference: ReferenceOverride | None = None
        self.supervisor = None  # set by `attach`: io_misses per row
        self.true_balance_kpa = math.nan
        self._fmt = struct.Struct(f"<{len(self.columns)}d")
        self._idx = {c: i for i, c in enumerate(self.columns)}
        self._buf = [math.nan] * len(self.columns)
        self._sock: socket.socket | None = None
        self._proc: subprocess.Popen | None = None
        self._first = True
        self._trip_sent = False

    # ------------------------------------------------------------------ lifecycle

    def start(self, timeout_s: float = 20.0) -> str:
        """Spawn the server process, wait until it listens; returns its URL (ValueError if it cannot)."""
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM)
        for s in (ours, theirs):
            s.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SNDBUF_BYTES)
        cmd = [
            sys.executable,
            "-m",
            "pneutune.runtime.dashboard_server",
            "--fd",
            str(theirs.fileno()),
            "--host",
            self.host,
            "--port",
            str(self.port),
            "--kind",
            self.kind,
            f"--option={self.option}",
        ]
        if self.token:
            cmd += ["--token", self.token]
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self._proc = proc = subprocess.Popen(
            cmd,
            pass_fds=(theirs.fileno(),),
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
            start_new_session=True,
        )  # Ctrl-C is the loop's: the view ends with the run
        assert proc.stderr is not None  # stderr=PIPE
        theirs.close()
        line = _read_line(proc, timeout_s)
        if not line.startswith("dashboard: http"):
            err = line.strip() or (proc.stderr.read() if proc.poll() is not None else "no answer")
            self._kill()
            ours.close()
            raise ValueError(" ".join(str(err).split())[-300:] or f"{self.option}: the dashboard did not start")
        self.url = line.split()[1]
        ours.setblocking(False)
        self._sock = ours
        self._send_json(
            "M",
            {
                "kind": self.kind,
                "columns": list(self.columns),
                "states": list(STATES),
                "panels": self.panels,
                "meta": self.meta,
                "control": bool(self.token),
            },
            block=True,
        )
        return self.url

    def _kill(self) -> None:
        if self._proc is not None and self._proc.poll() is None:
            self._proc.kill()
            self._proc.wait(timeout=5)

    def close(self, outcome: dict | None = None, linger_s: float = 3.0) -> None:
        """Tell the server the run ended (it flushes to the pages and exits); wait for it."""
        if self._sock is None:
            return
        proc = self._proc
        assert proc is not None  # start() spawned it before it opened the socket
        self._send_json("E", dict(outcome or {}, view_dropped=self.dropped, view_sent=self.sent), block=True)
        try:
            proc.wait(timeout=linger_s)
        except subprocess.TimeoutExpired:
            proc.terminate()
            try:
                proc.wait(timeout=2)
            except subprocess.TimeoutExpired:
                self._kill()
        for f in (proc.stdin, proc.stdout, proc.stderr):
            if f is None:  # never: all three are pipes
                continue
            try:
                f.close()
            except OSError:
                pass
        self._sock.close()
        self._sock = None

    # ------------------------------------------------------------------ per sample

    def _send(self, data: bytes) -> bool:
        sock = self._sock
        assert sock is not None  # called between start() and close() only
        try:
            sock.send(data)
            return True
        except (BlockingIOError, InterruptedError):
            return False
        except OSError:  # the server died: the loop goes on without a view
            return False

    def _send_json(self, kind: str, obj: dict, block: bool = False) -> bool:
        data = kind.encode() + json.dumps(json_safe(obj)).encode()
        if not block:
            return self._send(data)
        t_end = time.monotonic() + 1.0
        while time.monotonic() < t_end:
            if self._send(data):
                return True
            time.sleep(0.002)
        return False

    def push(self, row: dict) -> None:
        """Hand one logged row to the server without ever blocking (dropped and counted if full)."""
        if self._sock is None:
            return
        if self._first:
            self._first = False
            if self.device:
                self._send_json("D", self.device)
        b, idx = self._buf, self._idx
        for i, c in enumerate(self.columns):
            v = row.get(c, math.nan)
            b[i] = float(v) if isinstance(v, (int, float)) else math.nan
        state = row.get("supervisor_state", "")
        b[idx["state"]] = _STATE_CODE.get(state, math.nan)
        if "io_misses" in idx and self.supervisor is not None:
            b[idx["io_misses"]] = float(self.supervisor.io_misses)
        if "true_balance_kpa" in idx:
            b[idx["true_balance_kpa"]] = self.true_balance_kpa
        if self.reference is not None and not math.isfinite(self.reference.start_mm):
            y = row.get("position_mm", math.nan)
            if isinstance(y, float) and math.isfinite(y):
                self.reference.start_mm = y  # the runner's start position: its first finite reading
        reason = row.get("trip_reason") or ""
        if reason and not self._trip_sent:
            self._trip_sent = self._send_json("T", {"time_s": row.get("time_s"), "reason": reason, "state": state})
        b[idx["view_dropped"]] = float(self.dropped)
        b[idx["sent_unix_s"]] = time.time()
        if self._send(b"R" + self._fmt.pack(*b)):
            self.sent += 1
        else:
            self.dropped += 1

    def poll(self) -> bool:
        """Read the server's commands (non-blocking); True once the operator asked for a stop."""
        if self._sock is None:
            return self.stop_requested
        while True:
            try:
                data = self._sock.recv(64)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                break
            if not data:
                break
            if data[:1] == b"S":
                self.stop_requested = True
            elif data[:1] == b"F" and len(data) == 9 and self.reference is not None:
                self.reference.set_absolute(struct.unpack("<d", data[1:])[0])
        return self.stop_requested


def _read_line(proc: subprocess.Popen, timeout_s: float) -> str:
    """The server's first stdout line, or '' after `timeout_s` / its exit."""
    import selectors

    stdout = proc.stdout
    assert stdout is not None  # the server is started with stdout=PIPE
    sel = selectors.DefaultSelector()
    sel.register(stdout, selectors.EVENT_READ)
    try:
        if sel.select(timeout_s):
            return stdout.readline()
        return ""
    finally:
        sel.close()


def attach(setup, listen: str, *, control: bool = False, option: str = "--dashboard") -> DashboardFeed:
    """Start a dashboard for the run `setup` (`pneutune.runtime.session.RunSetup`) and hook it in.

    The runner's ``on_sample`` (kept, e.g. the CLI's live line) is chained with `push`;
    ``operator_stop`` polls the server; with `control`, the reference can be replaced.
    """
    host, port = parse_listen(option, listen)
    runner = setup.runner
    limits = tuple(setup.meta.get("valve_map", {}).get("limits_kpa", ())) or None
    feed = DashboardFeed(
        host, port, kind="run", meta=setup.meta, panels=run_panels(limits), control=control, option=option
    )
    feed.supervisor = setup.supervisor
    be = setup.backend
    if be.describe() == "sim":
        from pneutune.rig import Rig  # the twin's static balance M g / A1 (what the estimate should find)

        feed.true_balance_kpa = float(Rig(setup.params).balance_kpa)
    if control:
        feed.reference = ReferenceOverride(runner.reference)
        runner.reference = feed.reference
    feed.start()
    previous = runner.on_sample

    def on_sample(row: dict) -> None:
        if feed._first:
            feed.device = dict(getattr(be, "device_info", {}) or {})
        feed.push(row)
        if previous is not None:
            previous(row)

    runner.on_sample = on_sample
    runner.operator_stop = feed.poll
    return feed


class TwinFeed:
    """The rig-server's hook: one row of the twin's truth per tick (`RigServer.on_step`)."""

    def __init__(self, feed: DashboardFeed) -> None:
        self.feed = feed
        self.row: dict = {}

    def __call__(self, server) -> None:
        tr = server.rig.truth
        u1 = server.dac_volts[server.config.regulators.u1_dac]
        u2 = server.dac_volts[server.config.regulators.u2_dac]
        m = server.rig.last_measurement
        self.feed.true_balance_kpa = float(server.rig.balance_kpa)
        self.feed.push(
            {
                "time_s": server.twin_time_s,
                "position_mm": tr.position_mm,
                "velocity_mm_s": tr.velocity_mm_s,
                "acceleration_mm_s2": tr.acceleration_mm_s2,
                "friction_n": tr.friction_n,
                "pneumatic_force_n": tr.pneumatic_force_n,
                "p1_kpa": tr.p1_kpa,
                "p2_kpa": tr.p2_kpa,
                "p1_pilot_kpa": tr.p1_pilot_kpa,
                "p2_pilot_kpa": tr.p2_pilot_kpa,
                "u1_volts": u1,
                "u2_volts": u2,
                "supply_kpa": server.supply_kpa,
                "position_v": m.position_v,
                "dac_writes": float(server.dac_writes),
                "late_ticks": float(server.late_ticks),
                "held": 1.0 if tr.held else 0.0,
                "supervisor_state": "ok",
            }
        )


def attach_rig_server(server, listen: str) -> DashboardFeed:
    """Start a dashboard of `server`'s twin (`pneutune rig-server --dashboard`); sets ``server.on_step``."""
    host, port = parse_listen("--dashboard", listen)
    meta = {
        "command": "pneutune rig-server",
        "argv": sys.argv[1:],
        "cylinder": server.params.name,
        "lockstep": server.lockstep,
        "tick_s": server.tick_s,
        "modbus": f"{server.host}:{server.port}",
        "faults": [f.spec() for f in server.schedule],
        "params": _params_dict(server.params),
    }
    feed = DashboardFeed(host, port, kind="twin", meta=meta, panels=twin_panels(), columns=TWIN_COLUMNS)
    feed.start()
    server.on_step = TwinFeed(feed)
    return feed


def _params_dict(params) -> dict:
    import dataclasses

    try:
        return dataclasses.asdict(params)
    except TypeError:
        return {}
