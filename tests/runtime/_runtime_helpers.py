"""Helpers of the runtime tests: free ports, the rig server in a subprocess, the CLI."""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys

CLI = [sys.executable, "-m", "pneutune.cli"]


def free_port() -> int:
    """A TCP port free on loopback right now (bind port 0, read it, release it)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class ServerProcess:
    """`pneutune rig-server` in a subprocess on a free loopback port; ready once its first line is printed."""

    def __init__(self, *args: str) -> None:
        # --port 0: the server binds a free port itself and names it in its ready line (no race)
        self.proc = subprocess.Popen(
            [*CLI, "rig-server", "--port", "0", *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        line = self.proc.stdout.readline()
        m = re.search(r" on 127\.0\.0\.1:(\d+) ", line)
        if not m:
            self.proc.kill()
            _, err = self.proc.communicate()
            raise RuntimeError(f"rig-server did not start: {line!r} {err!r}")
        self.port = int(m.group(1))
        self.ready_line = line.strip()

    @property
    def url(self) -> str:
        return f"modbus://127.0.0.1:{self.port}"

    def stop(self, sig: int = signal.SIGINT, timeout_s: float = 10.0) -> tuple[int, str, str]:
        """Send `sig` to this server's pid and wait; returns (returncode, stdout rest, stderr)."""
        if self.proc.poll() is None:
            os.kill(self.proc.pid, sig)
        out, err = self.proc.communicate(timeout=timeout_s)
        return self.proc.returncode, out, err


def run_cli(*args: str, timeout_s: float = 120.0) -> subprocess.CompletedProcess:
    """`pneutune ARGS...` in a subprocess, capturing text output."""
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=timeout_s)


class WriteRecorder:
    """Records every output write of a backend with the number of rows logged at that moment."""

    def __init__(self, setup):
        self.writes = []
        be, logger = setup.backend, setup.runner.logger
        inner = be._write

        def rec(v1, v2):
            self.writes.append((logger.rows if logger else None, v1, v2))
            inner(v1, v2)

        be._write = rec


#: The log's columns this machine measures (perf_counter durations of an exchange): never the same twice.
IO_TIME_COLUMNS = ("io_read_s", "io_write_s")


def log_without_io_times(path) -> str:
    """A run log's CSV text with the measured I/O durations (`IO_TIME_COLUMNS`) cut out, every other byte kept:
    two runs of the same samples give the same text (`FakeClock`: the time, wake and compute columns are its)."""
    import csv
    import io

    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    keep = [i for i, name in enumerate(rows[0]) if name not in IO_TIME_COLUMNS]
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    for r in rows:
        w.writerow([r[i] for i in keep])
    return out.getvalue()
