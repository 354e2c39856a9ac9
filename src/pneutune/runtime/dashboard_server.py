"""The dashboard's web server (issue 15): tornado, one page, a WebSocket of rows.

Runs **outside the loop's process**: ``python -m pneutune.runtime.dashboard_server --fd N``
is spawned by `pneutune.runtime.dashboard.DashboardFeed` with one end of a Unix datagram
socket pair (rows in, operator commands out), or in-process by `serve_replay` for
``pneutune dashboard LOG.csv`` (no loop to protect there).

The server keeps the run's rows (up to `HISTORY_ROWS`, oldest dropped beyond) so that a page
opened late, or a second tab, gets the whole run, then streams new rows every `FLUSH_S`.  A
page that falls more than `MAX_LAG_ROWS` behind (a stalled tab) skips ahead: the rows it missed
are counted and shown on it ("dropped for this page"); the loop never waits for a page.

WebSocket messages to the page (JSON): ``hello`` (kind, columns, panels, meta, control),
``device``, ``rows`` (``first``: index of the first row, ``rows``: arrays in column order, NaN as
null, ``dropped_page``), ``trip``, ``end`` (the outcome).  From the page: ``{"cmd": "stop"}``
(always accepted), ``{"cmd": "reference", "mm": x, "token": t}`` (only with ``--dashboard-control``
and the run's token).
"""

from __future__ import annotations

import argparse
import asyncio
import io
import json
import math
import os
import signal
import socket
import struct
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, cast

import tornado.ioloop
import tornado.web
import tornado.websocket

#: The page, its script, the vendored uPlot and its licence.
STATIC_DIR = Path(__file__).with_name("dashboard_static")
#: Rows the server keeps for late pages (1 kHz: 5 min; the Airpel's 36.5 ms: 3 h).
HISTORY_ROWS = 300_000
#: How often new rows go out to the pages (s).
FLUSH_S = 0.05
#: A page this many rows behind skips ahead (rows counted as dropped for it).
MAX_LAG_ROWS = 50_000
#: Rows per message when a page catches up.
CHUNK_ROWS = 5_000
#: The live server's niceness (the loop's process keeps its own).
NICE = 10


def _clean(v: float):
    return v if math.isfinite(v) else None


class Hub:
    """What every page is shown: the schema, the rows so far, the device, the trip, the end."""

    def __init__(self, kind: str = "run", token: str = "") -> None:
        self.kind = kind
        self.token = token
        self.hello: dict = {"t": "hello", "kind": kind, "columns": [], "panels": [], "meta": {}, "control": bool(token)}
        self.rows: list[list] = []  # rows as sent (NaN -> None)
        self.offset = 0  # index of rows[0] in the run
        self.device: dict | None = None
        self.trip: dict | None = None
        self.end: dict | None = None
        self.clients: set[PageSocket] = set()
        self.commands: Callable[[bytes], None] | None = None  #: to the loop
        self.received = 0
        self.stop_sent = False
        self._fmt: struct.Struct | None = None

    @property
    def total(self) -> int:
        return self.offset + len(self.rows)

    # ------------------------------------------------------------------ from the loop

    def on_datagram(self, data: bytes) -> None:
        kind, body = data[:1], data[1:]
        if kind == b"R" and self._fmt is not None:
            if len(body) != self._fmt.size:
                return
            self.rows.append([_clean(v) for v in self._fmt.unpack(body)])
            self.received += 1
            if len(self.rows) > HISTORY_ROWS:
                cut = len(self.rows) - HISTORY_ROWS
                del self.rows[:cut]
                self.offset += cut
        elif kind == b"M":
            msg = json.loads(body)
            self.hello.update(msg, t="hello", control=bool(self.token))
            self._fmt = struct.Struct(f"<{len(msg['columns'])}d")
        elif kind == b"D":
            self.device = json.loads(body)
            self.broadcast({"t": "device", "device": self.device})
        elif kind == b"T":
            self.trip = json.loads(body)
            self.flush()
            self.broadcast(dict(self.trip, t="trip"))
        elif kind == b"E":
            self.end = json.loads(body)
            self.flush()
            self.broadcast(dict(self.end, t="end"))

    # ------------------------------------------------------------------ to the pages

    def broadcast(self, msg: dict) -> None:
        text = json.dumps(msg)
        for c in list(self.clients):
            c.send(text)

    def flush(self) -> None:
        for c in list(self.clients):
            c.catch_up()

    def command(self, msg: dict) -> tuple[bool, str]:
        """A page's command -> (accepted, why)."""
        cmd = msg.get("cmd")
        if cmd == "stop":
            if self.kind != "run":
                return False, "this page shows no run to stop"
            if self.commands is not None:
                self.commands(b"S")
                self.stop_sent = True
            return True, "operator stop sent to the loop"
        if cmd == "reference":
            if not self.token:
                return False, "changing the run needs --dashboard-control"
            if msg.get("token") != self.token:
                return False, "wrong or missing token (printed in the terminal of `pneutune run`)"
            raw: Any = msg.get("mm")  # the page's JSON: anything; float() refuses what is not a number
            try:
                mm = float(raw)
            except (TypeError, ValueError):
                return False, "reference: a number of mm, please"
            if not math.isfinite(mm):
                return False, "reference: a finite number of mm, please"
            if self.commands is not None:
                self.commands(b"F" + struct.pack("<d", mm))
            return True, f"reference {mm:g} mm sent"
        return False, f"unknown command {cmd!r}"


class PageSocket(tornado.websocket.WebSocketHandler):
    """One page's stream."""

    def initialize(self, hub: Hub) -> None:
        self.hub = hub
        self.sent_upto = 0
        self.dropped = 0
        self.inflight = 0

    def check_origin(self, origin: str) -> bool:  # only the page this server served
        from urllib.parse import urlparse

        return urlparse(origin).netloc == self.request.host

    def open(self) -> None:
        hub = self.hub
        hub.clients.add(self)
        self.set_nodelay(True)
        self.send(json.dumps(hub.hello))
        if hub.device is not None:
            self.send(json.dumps({"t": "device", "device": hub.device}))
        self.sent_upto = hub.offset
        self.catch_up()
        if hub.trip is not None:
            self.send(json.dumps(dict(hub.trip, t="trip")))
        if hub.end is not None:
            self.send(json.dumps(dict(hub.end, t="end")))

    def send(self, text: str) -> None:
        if self.ws_connection is None:
            return
        self.inflight += 1
        try:
            fut = self.write_message(text)
        except tornado.websocket.WebSocketClosedError:
            self.inflight -= 1
            return
        fut.add_done_callback(self._written)

    def _written(self, fut) -> None:
        self.inflight -= 1

    def catch_up(self) -> None:
        hub = self.hub
        if self.sent_upto < hub.offset:  # trimmed from the history before this page got them
            self.dropped += hub.offset - self.sent_upto
            self.sent_upto = hub.offset
        if hub.total - self.sent_upto > MAX_LAG_ROWS and self.inflight > 4:  # a stalled page: skip ahead
            skip = hub.total - self.sent_upto - CHUNK_ROWS
            self.dropped += skip
            self.sent_upto += skip
        while self.sent_upto < hub.total and self.inflight < 16:
            lo = self.sent_upto - hub.offset
            chunk = hub.rows[lo : lo + CHUNK_ROWS]
            self.send(json.dumps({"t": "rows", "first": self.sent_upto, "rows": chunk, "dropped_page": self.dropped}))
            self.sent_upto += len(chunk)

    def on_message(self, message) -> None:
        try:
            msg = json.loads(message)
        except ValueError:
            return
        ok, why = self.hub.command(msg if isinstance(msg, dict) else {})
        self.send(
            json.dumps({"t": "ack", "cmd": msg.get("cmd") if isinstance(msg, dict) else None, "ok": ok, "why": why})
        )

    def on_close(self) -> None:
        self.hub.clients.discard(self)


class StopHandler(tornado.web.RequestHandler):
    """``POST /api/stop``: the operator stop without a WebSocket (curl, another tool)."""

    def initialize(self, hub: Hub) -> None:
        self.hub = hub

    def check_xsrf_cookie(self) -> None:  # a JSON API: no cookies are used
        pass

    def post(self) -> None:
        ok, why = self.hub.command({"cmd": "stop"})
        self.set_status(200 if ok else 409)
        self.write({"ok": ok, "why": why})


class StateHandler(tornado.web.RequestHandler):
    """``GET /api/state``: rows received, pages connected, trip and end (for scripts and tests)."""

    def initialize(self, hub: Hub) -> None:
        self.hub = hub

    def get(self) -> None:
        h = self.hub
        self.write(
            {
                "kind": h.kind,
                "rows": h.total,
                "pages": len(h.clients),
                "trip": h.trip,
                "end": h.end,
                "stop_sent": h.stop_sent,
            }
        )


class NoCacheStatic(tornado.web.StaticFileHandler):
    def set_extra_headers(self, path: str) -> None:
        self.set_header("Cache-Control", "no-store")


def make_app(hub: Hub) -> tornado.web.Application:
    if not (STATIC_DIR / "index.html").is_file() or not (STATIC_DIR / "uPlot.iife.min.js").is_file():
        raise ValueError(
            f"the dashboard's page is missing from this install ({STATIC_DIR}): "
            "reinstall pneutune with its package data"
        )
    return tornado.web.Application(
        [
            (r"/ws", PageSocket, {"hub": hub}),
            (r"/api/stop", StopHandler, {"hub": hub}),
            (r"/api/state", StateHandler, {"hub": hub}),
            (r"/()", NoCacheStatic, {"path": str(STATIC_DIR), "default_filename": "index.html"}),
            (r"/static/(.*)", NoCacheStatic, {"path": str(STATIC_DIR)}),
        ],
        websocket_ping_interval=5,
    )


def _listen(app, host: str, port: int, option: str):
    try:
        server = app.listen(port, address=host)
    except OSError as exc:
        raise ValueError(f"{option} {host}:{port}: cannot listen ({exc.strerror or exc})") from None
    bound = next(iter(server._sockets.values())).getsockname()[1]
    return server, bound


def _url(host: str, port: int) -> str:
    h = f"[{host}]" if ":" in host else host
    return f"http://{h}:{port}/"


# ---------------------------------------------------------------------- the live server (child process)


def _stdin_readable(stdin: io.BufferedReader, done: asyncio.Event) -> None:
    """End the child when the parent closes its stdin (the run ended, or the parent died)."""
    if not stdin.read1(1 << 16):
        done.set()


def _child_main(args) -> int:
    try:  # the loop comes first: on a busy machine the scheduler prefers it to the view
        os.nice(NICE)
    except OSError:
        pass
    sock = socket.socket(fileno=args.fd)
    sock.setblocking(False)
    hub = Hub(kind=args.kind, token=args.token)

    def to_loop(data: bytes) -> None:
        try:
            sock.send(data)
        except OSError:
            pass

    hub.commands = to_loop

    async def main() -> None:
        loop = asyncio.get_running_loop()
        done = asyncio.Event()
        try:
            server, port = _listen(make_app(hub), args.host, args.port, args.option)
        except ValueError as exc:
            print(str(exc), flush=True)
            return
        print(f"dashboard: {_url(args.host, port)}", flush=True)

        def readable() -> None:
            while True:
                try:
                    data = sock.recv(1 << 20)
                except (BlockingIOError, InterruptedError):
                    return
                except OSError:
                    done.set()
                    return
                if not data:
                    return
                hub.on_datagram(data)
                if hub.end is not None:
                    done.set()

        # typeshed says BinaryIO (no read1); stdin is a pipe from the parent, a BufferedReader
        stdin = cast(io.BufferedReader, sys.stdin.buffer)
        loop.add_reader(sock.fileno(), readable)
        loop.add_reader(sys.stdin.fileno(), _stdin_readable, stdin, done)
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, done.set)
        flusher = tornado.ioloop.PeriodicCallback(hub.flush, FLUSH_S * 1e3)
        flusher.start()
        await done.wait()
        hub.flush()
        # let the pages take the last rows and the end (bounded)
        t_end = time.monotonic() + 2.0
        while time.monotonic() < t_end and any(c.inflight for c in hub.clients):
            await asyncio.sleep(0.02)
        flusher.stop()
        server.stop()
        for c in list(hub.clients):
            c.close(1001, "run ended")

    asyncio.run(main())
    return 0


# ---------------------------------------------------------------------- replay of a log (in process)


def replay_hub(log_path: str | Path) -> Hub:
    """A hub holding a logged run (a run log or any CSV of numbers with a time_s column)."""
    import numpy as np

    from pneutune.runtime import dashboard as d
    from pneutune.runtime.log import read_log, read_sidecar, sidecar_path

    path = Path(log_path)
    data = read_log(path)
    if "time_s" not in data:
        raise ValueError(f"{path}: no time_s column: not a pneutune log")
    meta = read_sidecar(path) if sidecar_path(path).exists() else {}
    n = len(data["time_s"])
    numeric = [c for c, v in data.items() if v.dtype.kind == "f"]
    known = list(d.RUN_COLUMNS)
    columns = [c for c in known if c in numeric] + [c for c in numeric if c not in known]
    cols = {c: data[c].astype(float) for c in columns}
    if "supervisor_state" in data:
        codes = {s: float(i) for i, s in enumerate(d.STATES)}
        cols["state"] = np.array([codes.get(s, math.nan) for s in data["supervisor_state"]])
        if "state" not in columns:
            columns.append("state")
    limits = tuple((meta.get("valve_map") or {}).get("limits_kpa", ())) or None
    panels = []
    for p in d.run_panels(limits):  # a column without a single number (a1 of a fixed controller) draws no empty panel
        series = [s for s in p["series"] if s[0] in cols and np.isfinite(cols[s[0]]).any()]
        if p["id"] == "timing" and not _has_periods(cols.get("period_error_s")):
            series = [s for s in series if s[0] != "period_error_s"]  # a simulated clock's: no periods to show
        if series:
            panels.append(dict(p, series=series))
    shown = {s[0] for p in panels for s in p["series"]} | {"time_s", "state"}
    for c in columns:  # a commissioning log or another CSV: one panel per other column
        if c not in shown and c not in d.RUN_COLUMNS and len(panels) < 24:
            panels.append({"id": c, "title": c, "unit": _unit_of(c), "series": [[c, c]]})
    hub = Hub(kind="replay")
    hub.hello.update(columns=columns, states=list(d.STATES), panels=panels, meta=meta, log=str(path))
    mat = np.column_stack([cols[c] for c in columns]) if n else np.zeros((0, len(columns)))
    hub.rows = [[_clean(float(v)) for v in r] for r in mat]
    hub.device = (meta.get("outcome") or {}).get("device") or None
    reasons = [(float(t), r) for t, r in zip(data["time_s"], data.get("trip_reason", []), strict=False) if r]
    if reasons:
        hub.trip = {"time_s": reasons[0][0], "reason": reasons[0][1], "state": "tripped"}
    hub.end = dict(meta.get("outcome") or {}, replay=True, rows_in_log=n)
    return hub


def _has_periods(period_error_s) -> bool:
    """Whether a log's period errors are a real clock's (some beyond `dashboard.PERIOD_FLOOR_S`), not a
    simulated clock's rounding."""
    import numpy as np

    from pneutune.runtime.dashboard import PERIOD_FLOOR_S

    if period_error_s is None:
        return False
    v = np.asarray(period_error_s, dtype=float)
    v = v[np.isfinite(v)]
    return bool(v.size and np.max(np.abs(v)) >= PERIOD_FLOOR_S)


def _unit_of(col: str) -> str:
    for suffix, unit in (
        ("_mm_s", "mm/s"),
        ("_mm", "mm"),
        ("_kpa", "kPa"),
        ("_volts", "V"),
        ("_v", "V"),
        ("_n", "N"),
        ("_s", "s"),
        ("_hz", "Hz"),
    ):
        if col.endswith(suffix):
            return unit
    return "1"


def serve_replay(log_path: str | Path, host: str, port: int, *, duration_s: float | None = None, out=sys.stdout) -> int:
    """``pneutune dashboard LOG.csv``: serve the log's page until SIGINT/SIGTERM (or `duration_s`)."""
    hub = replay_hub(log_path)

    async def main() -> None:
        loop = asyncio.get_running_loop()
        done = asyncio.Event()
        server, bound = _listen(make_app(hub), host, port, "--port")
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, done.set)
        print(
            f"dashboard: {_url(host, bound)} replaying {log_path} ({hub.total} rows); Ctrl-C stops",
            file=out,
            flush=True,
        )
        try:
            await asyncio.wait_for(done.wait(), timeout=duration_s)
        except TimeoutError:
            pass
        server.stop()

    asyncio.run(main())
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="pneutune.runtime.dashboard_server")
    ap.add_argument("--fd", type=int, required=True)
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=0)
    ap.add_argument("--kind", default="run")
    ap.add_argument("--token", default="")
    ap.add_argument("--option", default="--dashboard")
    return _child_main(ap.parse_args(argv))


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    sys.exit(main())
