"""The dashboard's loop side without a browser (issue 15): the bounded feed, the operator stop, the server's hub."""

from __future__ import annotations

import json
import math
import socket
import struct
import time
import urllib.request

import pytest

from pneutune.loop.clock import FakeClock
from pneutune.runtime import dashboard as d
from pneutune.runtime.log import read_log, read_sidecar
from pneutune.runtime.session import prepare_run


def test_listen_spec_is_loopback_unless_a_host_is_given():
    assert d.parse_listen("--dashboard", "8050") == ("127.0.0.1", 8050)
    assert d.parse_listen("--dashboard", "0.0.0.0:8050") == ("0.0.0.0", 8050)
    assert d.parse_listen("--dashboard", "[::1]:8050") == ("::1", 8050)
    for bad in ("http", "127.0.0.1:", "70000", "a:b"):
        with pytest.raises(ValueError, match="--dashboard"):
            d.parse_listen("--dashboard", bad)


def _feed_without_server(n_cols=None):
    """A feed whose server never reads: the loop's side alone, against a bounded buffer."""
    n_cols = len(d.RUN_COLUMNS) if n_cols is None else n_cols
    feed = d.DashboardFeed("127.0.0.1", 0)
    ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM)
    ours.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, d.SNDBUF_BYTES)
    ours.setblocking(False)
    feed._sock = ours
    return feed, theirs


def test_a_stalled_server_drops_view_rows_never_blocks_the_loop_and_counts_them():
    feed, theirs = _feed_without_server()
    row = {c: 1.0 for c in d.RUN_COLUMNS} | {"supervisor_state": "ok"}
    took = []
    for _ in range(5000):  # nobody reads: the buffer fills, then every row is dropped (a blocking send would hang here)
        t0 = time.perf_counter()
        feed.push(row)
        took.append(time.perf_counter() - t0)
    assert feed.sent > 0 and feed.dropped > 0 and feed.sent + feed.dropped == 5000
    took.sort()
    # the median, not the worst: this VM loses the CPU for ms at a time, whatever the code does
    assert took[len(took) // 2] < 50e-6, f"median push {took[len(took) // 2] * 1e6:.1f} us"
    # what got through says how many were dropped before it: the last row's count is the loss so far
    fmt = struct.Struct(f"<{len(d.RUN_COLUMNS)}d")
    theirs.setblocking(False)
    last = None
    while True:
        try:
            data = theirs.recv(1 << 16)
        except BlockingIOError:
            break
        last = fmt.unpack(data[1:])
    assert last[d.RUN_COLUMNS.index("view_dropped")] == 0.0  # the buffer filled before the first loss
    # drained: one more row after the loss carries the count
    feed.push(row)
    data = theirs.recv(1 << 16)
    assert fmt.unpack(data[1:])[d.RUN_COLUMNS.index("view_dropped")] == float(feed.dropped)


def test_operator_stop_trips_within_one_sample_through_the_safe_state(tmp_path):
    log = tmp_path / "run.csv"
    setup = prepare_run(controller="self-tuning", duration_s=5.0, log_path=log, realtime=False, clock=FakeClock())
    polls = []

    def operator_stop():
        polls.append(len(polls))
        return len(polls) > 40  # the operator presses stop before sample 41

    setup.runner.operator_stop = operator_stop
    result = setup.runner.run()
    assert result.trip is not None and result.trip.check == "operator-stop"
    assert result.samples == 41  # the very sample that saw the stop ended the run
    assert result.safe_state_written
    rows = read_log(log)
    assert rows["supervisor_state"][-1] == "tripped"
    assert rows["trip_reason"][-1].startswith("operator-stop")
    assert rows["u_prime_kpa"][-1] == pytest.approx(setup.supervisor.safe_balance_kpa)
    assert read_sidecar(log)["outcome"]["trip"]["reason"].startswith("operator-stop")


def test_the_live_server_streams_rows_and_forwards_stop(tmp_path):
    """The server process without a browser: /api/state counts the rows, /api/stop reaches the loop."""
    feed = d.DashboardFeed("127.0.0.1", 0, meta={"x": math.nan})
    url = feed.start()
    try:
        row = {c: 0.5 for c in d.RUN_COLUMNS} | {"supervisor_state": "ok"}
        for k in range(200):
            feed.push(dict(row, time_s=k * 0.01))
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            state = json.loads(urllib.request.urlopen(url + "api/state", timeout=5).read())
            if state["rows"] == 200:
                break
            time.sleep(0.05)
        assert state["rows"] == 200 and feed.dropped == 0
        assert not feed.poll()
        r = urllib.request.urlopen(urllib.request.Request(url + "api/stop", data=b"", method="POST"), timeout=5)
        assert json.loads(r.read())["ok"]
        deadline = time.monotonic() + 5
        while not feed.poll() and time.monotonic() < deadline:
            time.sleep(0.01)
        assert feed.stop_requested
        page = urllib.request.urlopen(url, timeout=5).read().decode()
        assert "uPlot.iife.min.js" in page and "http" not in page.split("<body>")[1].split("static/")[0]
    finally:
        feed.close({"samples": 200})
    assert feed._proc.returncode == 0


def test_reference_change_needs_control_and_the_token():
    hub = __import__("pneutune.runtime.dashboard_server", fromlist=["Hub"]).Hub(kind="run", token="")
    sent = []
    hub.commands = sent.append
    assert hub.command({"cmd": "reference", "mm": 20.0})[0] is False
    assert hub.command({"cmd": "stop"})[0] is True and sent == [b"S"]
    hub.token = "secret"
    assert hub.command({"cmd": "reference", "mm": 20.0, "token": "wrong"})[0] is False
    assert hub.command({"cmd": "reference", "mm": 20.0, "token": "secret"})[0] is True
    assert sent[-1] == b"F" + struct.pack("<d", 20.0)


def test_reference_override_holds_the_new_position():
    ref = d.ReferenceOverride(lambda t: 10.0 if t >= 1.0 else 0.0)
    assert ref(2.0) == 10.0
    ref.set_absolute(25.0)
    assert ref(2.0) == 10.0  # no start position yet: the original reference
    ref.start_mm = 19.0
    assert ref(2.0) == pytest.approx(6.0)


def test_a_dashboard_port_in_use_refuses_the_run_in_one_line(tmp_path):
    import subprocess

    from _runtime_helpers import CLI

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        r = subprocess.run(
            [*CLI, "run", "--fast", "--duration", "1", "--log", str(tmp_path / "r.csv"), "--dashboard", str(port)],
            capture_output=True,
            text=True,
            timeout=60,
        )
    assert r.returncode == 2
    assert r.stderr.strip() == f"pneutune: --dashboard 127.0.0.1:{port}: cannot listen (Address already in use)"
    assert not (tmp_path / "r.csv").exists() and not list(tmp_path.iterdir())  # refused before the first sample
