"""The dashboard in a real browser (issue 15): Playwright driving the system's Chromium.

The Debian package's Chromium, launched by its path (no browser download).  Each test runs
`pneutune` as a user would, opens the page it prints, and checks the page against the log:
every sample arrives, the last plotted values are the log's, the estimates converge, the stop
button and Escape end the run in the safe state (``operator-stop``, exit 3), a second tab sees
the same run, the replay shows the same data, and no page logs an error.
"""

from __future__ import annotations

import math
import re
import shutil
import subprocess
import time

import numpy as np
import pytest
from _runtime_helpers import CLI, ServerProcess

from pneutune.runtime.log import read_log, read_sidecar

sync_api = pytest.importorskip("playwright.sync_api", reason="playwright not installed (the test extra)")
CHROMIUM = next((p for p in map(shutil.which, ("chromium", "chromium-browser")) if p), None)
pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(CHROMIUM is None, reason="headless Chromium not installed (.ci/run installs it)"),
]


@pytest.fixture(scope="module")
def browser():
    with sync_api.sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox", "--disable-gpu"])
        try:
            yield b
        finally:
            b.close()


class Cli:
    """`pneutune ARGS` in a subprocess; `url` is the dashboard it printed."""

    def __init__(self, *args: str) -> None:
        self.proc = subprocess.Popen([*CLI, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.url = None
        self.lines = []
        stream = self.proc.stderr if args[0] != "dashboard" else self.proc.stdout
        for line in stream:
            self.lines.append(line)
            m = re.search(r"dashboard: (http\S+)", line)
            if m:
                self.url = m.group(1)
                break
        if self.url is None:
            self.proc.kill()
            raise RuntimeError(f"no dashboard URL: {self.lines} {self.proc.communicate()}")

    def wait(self, timeout_s: float = 60.0) -> tuple[int, str, str]:
        out, err = self.proc.communicate(timeout=timeout_s)
        return self.proc.returncode, out, "".join(self.lines) + err


def open_page(context, url: str):
    page = context.new_page()
    page.errors = []
    page.on("console", lambda m: page.errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: page.errors.append(str(e)))
    page.goto(url)
    page.wait_for_function(
        "window.__dash && (window.__dash.rows() > 0 || window.__dash.ended() !== null)", timeout=30_000
    )
    return page


def wait_ended(page, timeout_ms: int = 60_000) -> None:
    page.wait_for_function("window.__dash.ended() !== null", timeout=timeout_ms)
    page.evaluate("window.__dash.redraw()")


def plotted_last(page, panel: str, series: int = 1) -> tuple[float, float]:
    data = page.evaluate(f"window.__dash.plotted('{panel}')")
    return data[0][-1], data[series][-1]


def test_live_run_every_sample_last_values_estimates_and_a_second_tab(browser, tmp_path):
    log = tmp_path / "run.csv"
    cli = Cli(
        "run", "--controller", "self-tuning", "--duration", "10", "--log", str(log), "--dashboard", "0", "--quiet"
    )
    context = browser.new_context()
    first = open_page(context, cli.url)
    first.wait_for_function("window.__dash.rows() > 100", timeout=30_000)
    second = open_page(context, cli.url)  # a second tab, opened mid-run: the history, then the stream
    code, out, err = cli.wait()
    assert code == 0, err
    rows = read_log(log)
    n = len(rows["time_s"])
    assert n == 274  # 10 s at the Airpel's 36.5 ms
    for page in (first, second):
        wait_ended(page)
        assert page.evaluate("window.__dash.rows()") == n  # every sample, none twice
        assert page.evaluate("window.__dash.droppedPage()") == 0
        assert page.evaluate("window.__dash.last('view_dropped')") == 0
        t, y = plotted_last(page, "position", 2)
        assert t == pytest.approx(rows["time_s"][-1]) and y == pytest.approx(rows["position_mm"][-1])
        _, r = plotted_last(page, "position", 1)
        assert r == pytest.approx(rows["reference_mm"][-1])
        for panel, col in (("a1", "a1"), ("b2", "b2"), ("balance", "balance_kpa")):
            assert plotted_last(page, panel)[1] == pytest.approx(rows[col][-1])
        # the estimates panel converges with the run: a1 moves after the step, then settles; the
        # balance estimate ends at the twin's truth
        a1 = page.evaluate("window.__dash.plotted('a1')")[1]
        assert max(a1) - min(a1) > 0.1 and max(a1[-80:]) - min(a1[-80:]) < 0.1 * (max(a1) - min(a1))
        true_bal = page.evaluate("window.__dash.last('true_balance_kpa')")
        assert abs(page.evaluate("window.__dash.last('balance_kpa')") - true_bal) < 1.0
        assert page.evaluate("window.__dash.last('b2')") > 0
        assert "mm" in page.inner_text("#panel-position") and "kPa" in page.inner_text("#panel-pressure")
        assert page.evaluate("window.__dash.state.latencies.length") > 0
        assert page.errors == []
    context.close()


@pytest.mark.parametrize("how", ["button", "escape"])
def test_operator_stop_ends_the_run_in_the_safe_state(browser, tmp_path, how):
    log = tmp_path / "run.csv"
    cli = Cli("run", "--controller", "p", "--duration", "60", "--log", str(log), "--dashboard", "0", "--quiet")
    context = browser.new_context()
    page = open_page(context, cli.url)
    page.wait_for_function("window.__dash.rows() > 20", timeout=30_000)
    if how == "button":  # the view's controls, while the loop goes on
        page.click("#pause")
        page.evaluate("window.__dash.redraw()")
        frozen_t, n = plotted_last(page, "position")[0], page.evaluate("window.__dash.rows()")
        page.wait_for_function(f"window.__dash.rows() > {n + 10}", timeout=10_000)
        page.evaluate("window.__dash.redraw()")
        assert plotted_last(page, "position")[0] == frozen_t  # paused: the view stays, rows still arrive
        page.click("#pause")
        page.fill("#window", "0.5")
        page.evaluate("window.__dash.redraw()")
        x = page.evaluate("window.__dash.plotted('position')")[0]
        assert x[-1] > frozen_t and x[-1] - x[0] <= 0.5 + 1e-9  # resumed, and the window is 0.5 s
        page.uncheck("#autoscale")
        y_range = page.evaluate(
            "[window.__dash.state.charts[0].u.scales.y.min, window.__dash.state.charts[0].u.scales.y.max]"
        )
        page.wait_for_function(f"window.__dash.rows() > {n + 20}", timeout=10_000)
        page.evaluate("window.__dash.redraw()")
        assert (
            page.evaluate(
                "[window.__dash.state.charts[0].u.scales.y.min, window.__dash.state.charts[0].u.scales.y.max]"
            )
            == y_range
        )
    t_press = time.monotonic()
    if how == "button":
        page.click("#stop")
    else:
        page.keyboard.press("Escape")
    code, out, err = cli.wait(timeout_s=30)
    assert code == 3, err
    assert time.monotonic() - t_press < 10
    assert "operator-stop" in err
    rows = read_log(log)
    assert rows["supervisor_state"][-1] == "tripped" and rows["trip_reason"][-1].startswith("operator-stop")
    assert (rows["trip_reason"][:-1] == "").all()
    outcome = read_sidecar(log)["outcome"]
    assert outcome["trip"]["check"] == "operator-stop" and outcome["safe_state_written"]
    wait_ended(page)
    assert "operator-stop" in page.inner_text("#trip")
    assert page.evaluate("window.__dash.rows()") == len(rows["time_s"])
    assert page.is_disabled("#stop")
    assert page.errors == []
    context.close()


def test_through_a_lockstep_rig_server_run_page_and_twin_page(browser, tmp_path, patient_config):
    srv = ServerProcess("--lockstep", "--dashboard", "0")
    twin_url = None
    for line in srv.proc.stderr:
        m = re.search(r"dashboard: (http\S+)", line)
        if m:
            twin_url = m.group(1)
            break
    assert twin_url
    log = tmp_path / "run.csv"
    try:
        context = browser.new_context()
        cli = Cli(
            "run",
            "--controller",
            "self-tuning",
            "--backend",
            srv.url,
            "--arm",
            "--reference",
            "step:5",
            "--duration",
            "10",
            "--config",
            str(patient_config),
            "--log",
            str(log),
            "--dashboard",
            "0",
            "--quiet",
        )
        run = open_page(context, cli.url)
        twin = open_page(context, twin_url)  # lockstep: the twin steps once the client writes
        code, out, err = cli.wait()
        assert code == 0, err
        rows = read_log(log)
        wait_ended(run)
        assert run.evaluate("window.__dash.rows()") == len(rows["time_s"]) == 274
        t, y = plotted_last(run, "position", 2)
        assert y == pytest.approx(rows["position_mm"][-1])
        assert math.isnan(rows["a1"][0]) is False and plotted_last(run, "a1")[1] == pytest.approx(rows["a1"][-1])
        assert run.evaluate("window.__dash.last('true_balance_kpa')") is None  # hardware: no truth told
        # the twin's page: its truth beside what the client wrote (FLOAT32 over Modbus)
        twin.wait_for_function(f"window.__dash.last('dac_writes') >= {len(rows['time_s'])}", timeout=30_000)
        twin.evaluate("window.__dash.redraw()")
        # the client's last commands are the twin's last ticks, but the last: in lockstep a command is held over the
        # tick of the next sensor read, and none follows the run's last write (as in process: `SimBackend`)
        u1 = twin.evaluate("window.__dash.column('u1_volts')")
        u2 = twin.evaluate("window.__dash.column('u2_volts')")
        for k in range(2, 22):
            assert any(
                abs(a - rows["u1_volts"][-k]) < 1e-5 and abs(b - rows["u2_volts"][-k]) < 1e-5
                for a, b in zip(u1[-k - 3 :], u2[-k - 3 :], strict=False)
            ), k
        assert abs(plotted_last(twin, "position")[1] - rows["position_mm"][-1]) < 0.5  # truth vs the LVDT
        assert twin.evaluate("window.__dash.column('friction_n').length") > 0
        assert "mm/s" in twin.inner_text("#panel-velocity") and "N" in twin.inner_text("#panel-friction")
        assert run.errors == [] and twin.errors == []
        context.close()
    finally:
        srv.stop()


def test_replay_of_a_log_shows_the_same_data_with_a_time_slider(browser, tmp_path):
    log = tmp_path / "run.csv"
    r = subprocess.run(
        [*CLI, "run", "--fast", "--duration", "10", "--log", str(log), "--quiet"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    rows = read_log(log)
    cli = Cli("dashboard", str(log), "--port", "0", "--duration", "60")
    try:
        context = browser.new_context()
        page = open_page(context, cli.url)
        wait_ended(page)
        assert page.evaluate("window.__dash.rows()") == len(rows["time_s"])
        t, y = plotted_last(page, "position", 2)
        assert t == pytest.approx(rows["time_s"][-1]) and y == pytest.approx(rows["position_mm"][-1])
        # the slider: the view ends where it is set
        page.eval_on_selector("#slider", "(s) => { s.value = 5; s.dispatchEvent(new Event('input')); }")
        page.evaluate("window.__dash.redraw()")
        t, y = plotted_last(page, "position", 2)
        k = int((rows["time_s"] <= 5.0 + 1e-9).nonzero()[0][-1])
        assert t == pytest.approx(rows["time_s"][k]) and y == pytest.approx(rows["position_mm"][k])
        assert page.is_visible("#slider")
        assert page.errors == []
        context.close()
    finally:
        cli.proc.terminate()
        cli.proc.wait(timeout=10)


def ticks(page, panel: str) -> tuple[list[float], list[float]]:
    """The x and y ticks uPlot drew on a panel."""
    return tuple(page.evaluate(f"window.__dash.ticks('{panel}')"))


def test_replay_opens_on_the_whole_run_with_ticks_on_every_axis_and_a_noise_floor(browser, tmp_path):
    """Issue 26: the replay shows the whole run (its transient); every axis has ticks (the pressure axis had one,
    "0"); autoscale on a load at rest is no narrower than the sensor's noise floor; a simulated clock's period
    errors (1e-16 s) draw no period panel."""
    log = tmp_path / "run.csv"
    r = subprocess.run(
        [*CLI, "run", "--fast", "--duration", "10", "--reference", "step:10", "--log", str(log), "--quiet"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    rows = read_log(log)
    assert np.nanmax(np.abs(rows["period_error_s"])) < 1e-9  # --fast: a simulated clock
    cli = Cli("dashboard", str(log), "--port", "0", "--duration", "60")
    try:
        page = open_page(browser.new_context(), cli.url)
        wait_ended(page)
        x = page.evaluate("window.__dash.plotted('position')[0]")
        assert x[0] == pytest.approx(rows["time_s"][0]) and x[-1] == pytest.approx(rows["time_s"][-1])
        panels = page.evaluate("window.__dash.state.hello.panels.map((p) => p.id)")
        assert {"position", "pressure", "volts", "balance"} <= set(panels)
        for panel in panels:
            xt, yt = ticks(page, panel)
            assert len(xt) >= 3 and len(yt) >= 3, (panel, xt, yt)
        lo, hi = page.evaluate("window.__dash.yRange('pressure')")
        assert sum(lo <= v <= hi for v in ticks(page, "pressure")[1]) >= 3
        # the load at rest after the step: the last second of the run
        page.fill("#window", "1")
        page.evaluate("window.__dash.redraw()")
        floor = page.evaluate("window.__dash.state.hello.panels.find((p) => p.id === 'position').min_span")
        from pneutune.rig import AIRPEL

        assert floor == pytest.approx(50 * AIRPEL.position_noise_mm)
        lo, hi = page.evaluate("window.__dash.yRange('position')")
        tail = rows["position_mm"][rows["time_s"] >= rows["time_s"][-1] - 1.0]
        assert np.ptp(tail) < floor  # the noise alone would fill a bare autoscale
        assert hi - lo == pytest.approx(floor) and lo <= tail.min() and tail.max() <= hi
        # no periods: no period series, no distribution
        timing = page.evaluate("window.__dash.state.hello.panels.find((p) => p.id === 'timing')")
        assert timing is None or "period_error_s" not in [s[0] for s in timing["series"]]
        assert page.evaluate("document.getElementById('histpanel').hidden")
        assert page.errors == []
    finally:
        cli.proc.terminate()
        cli.proc.wait(timeout=10)


def test_timing_statistics_p99_never_above_max_and_numbers_keep_their_zeros(browser, tmp_path):
    """Issue 26: the live caption read "p99 5782.4 µs, max 3159 µs": fmt stripped the zero of 31590.  The page's
    own functions on random samples, and the caption of a real-clock run's distribution."""
    log = tmp_path / "run.csv"
    r = subprocess.run(
        [*CLI, "run", "--duration", "4", "--log", str(log), "--quiet"], capture_output=True, text=True, timeout=120
    )
    assert r.returncode == 0, r.stderr
    cli = Cli("dashboard", str(log), "--port", "0", "--duration", "60")
    try:
        page = open_page(browser.new_context(), cli.url)
        wait_ended(page)
        for v, text in ((31590, "31590"), (100, "100"), (0.5, "0.5"), (12.30, "12.3"), (-0.0012345, "-0.0012345")):
            assert page.evaluate(f"window.__dash.fmt({v})") == text
        rng = np.random.default_rng(0)
        for _ in range(20):
            v = list(rng.standard_exponential(int(rng.integers(1, 400))) * 10 ** rng.uniform(0, 5))
            st = page.evaluate("(v) => window.__dash.stats(v)", v)
            assert st["min"] <= st["p50"] <= st["p99"] <= st["max"] == max(v)
            assert st["p99"] == pytest.approx(np.percentile(v, 99, method="inverted_cdf"))
        rows = read_log(log)
        assert np.nanmax(np.abs(rows["period_error_s"])) > 1e-6  # a real clock: the distribution is drawn
        page.wait_for_function("document.getElementById('histtext').textContent.includes('max')", timeout=10_000)
        assert not page.evaluate("document.getElementById('histpanel').hidden")
        text = page.inner_text("#histtext")
        p99, mx = (float(re.search(rf"{k} (-?[\d.e+-]+) µs", text).group(1)) for k in ("p99", "max"))
        pe = rows["period_error_s"][np.isfinite(rows["period_error_s"])] * 1e6
        assert p99 <= mx and mx == pytest.approx(pe.max(), rel=1e-4), text
        assert page.errors == []
    finally:
        cli.proc.terminate()
        cli.proc.wait(timeout=10)


def test_dashboard_control_sets_a_reference_only_with_the_token(browser, tmp_path):
    log = tmp_path / "run.csv"
    cli = Cli(
        "run",
        "--controller",
        "p",
        "--duration",
        "60",
        "--log",
        str(log),
        "--dashboard",
        "0",
        "--dashboard-control",
        "--quiet",
    )
    token = re.search(r"control token (\S+)\)", cli.lines[-1]).group(1)
    context = browser.new_context()
    page = open_page(context, cli.url)
    page.wait_for_function("window.__dash.rows() > 10", timeout=30_000)
    assert page.is_visible("#setref")
    page.fill("#refmm", "25")
    page.fill("#token", "not-the-token")
    page.click("#setref")
    page.wait_for_function("document.getElementById('ack').textContent.includes('token')", timeout=10_000)
    assert page.inner_text("#ack").startswith("✗")
    page.fill("#token", token)
    page.click("#setref")
    page.wait_for_function("Math.abs(window.__dash.last('reference_mm') - 25) < 1e-9", timeout=10_000)
    page.click("#stop")
    code, out, err = cli.wait(timeout_s=30)
    assert code == 3, err
    rows = read_log(log)
    assert rows["reference_mm"][-2] == pytest.approx(25.0)
    k = int((abs(rows["reference_mm"] - 25.0) < 1e-9).nonzero()[0][0])
    assert (abs(rows["reference_mm"][:k] - 25.0) > 1).all()  # nothing moved it before the token did
    assert page.errors == []
    context.close()


def test_replay_of_a_commissioning_log(browser, tmp_path):
    out = tmp_path / "session.json"
    r = subprocess.run(
        [*CLI, "commission", "--backend", "sim", "--fast", "--quiet", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    if r.returncode == 2 and "No such command" in r.stderr:
        pytest.skip("no pneutune commission here")
    assert r.returncode == 0, r.stderr
    log = tmp_path / "session.log.csv"
    rows = read_log(log)
    cli = Cli("dashboard", str(log), "--port", "0", "--duration", "60")
    try:
        context = browser.new_context()
        page = open_page(context, cli.url)
        wait_ended(page)
        assert page.evaluate("window.__dash.rows()") == len(rows["time_s"])
        t, y = plotted_last(page, "position", 2)
        assert t == pytest.approx(rows["time_s"][-1]) and y == pytest.approx(rows["position_mm"][-1])
        ids = page.evaluate("window.__dash.state.hello.panels.map((p) => p.id)")
        assert "position" in ids and ("a1" in ids) == bool(np.isfinite(rows["a1"]).any())
        assert page.errors == []
        context.close()
    finally:
        cli.proc.terminate()
        cli.proc.wait(timeout=10)
