"""Deadline logic against a fake clock: absolute deadlines, overrun counting, the three policies.

Deterministic: the fake clock only moves when the test (or a scripted "slow" controller)
moves it, so nothing here depends on how busy the machine is.
"""

import math

import pytest

from pneutune.loop.clock import DeadlineScheduler, FakeClock, MonotonicClock, OverrunPolicy
from pneutune.runtime.log import read_log
from pneutune.runtime.session import prepare_run

T = 0.01


def run_schedule(policy, compute_times, period=T):
    """Drive a scheduler through `compute_times` (s per sample); returns (scheduler, ticks)."""
    clock = FakeClock(100.0)
    sched = DeadlineScheduler(period, clock, policy)
    sched.start()
    ticks = []
    for c in compute_times:
        tick = sched.wait()
        clock.advance(c)
        ticks.append((tick, sched.finish(tick)))
    return sched, ticks


def test_deadlines_are_absolute_not_accumulated():
    # compute time just under the period every sample: a sleep(period) loop would drift by
    # 0.009 s per sample; absolute deadlines keep every wake on start + k*T
    sched, ticks = run_schedule("warn", [0.009] * 50)
    for k, (tick, overran) in enumerate(ticks):
        assert tick.deadline_s == pytest.approx(100.0 + k * T, abs=1e-12)
        assert tick.wake_s == pytest.approx(tick.deadline_s, abs=1e-12)
        assert not overran
    assert sched.overruns == 0
    assert math.isnan(ticks[0][0].period_error_s)
    assert all(abs(t.period_error_s) < 1e-9 for t, _ in ticks[1:])


def test_warn_counts_each_overrun_and_catches_up():
    # sample 3 takes 2.5 periods and ends at 0.055: it overruns; sample 4 (due 0.040) starts
    # at once and ends at 0.056, after its own next deadline (0.050): an overrun too;
    # sample 5 (due 0.050) ends at 0.057, before 0.060: caught up
    compute = [0.001] * 10
    compute[3] = 0.025
    sched, ticks = run_schedule("warn", compute)
    overran = [o for _, o in ticks]
    assert overran == [False, False, False, True, True, False, False, False, False, False]
    assert sched.overruns == 2 and sched.skipped == 0
    lat = [t.wake_latency_s for t, _ in ticks]
    # sample 3 ended at 3T + 0.025 = 0.055 -> samples 4 and 5 run late at once, 6 is on time
    assert lat[4] == pytest.approx(0.015) and lat[5] == pytest.approx(0.006)
    assert lat[6] == pytest.approx(0.0)
    assert [t.index for t, _ in ticks] == list(range(10))  # warn never drops a sample
    assert ticks[4][0].period_error_s == pytest.approx(0.015)  # woke 0.030 then 0.055: 0.025 - T


def test_skip_drops_missed_deadlines_and_keeps_phase():
    compute = [0.001] * 8
    compute[2] = 0.035  # ends at 2T + 0.035 = 0.055: deadlines 3, 4, 5 have passed
    sched, ticks = run_schedule("skip", compute)
    idx = [t.index for t, _ in ticks]
    assert idx == [0, 1, 2, 6, 7, 8, 9, 10]
    assert sched.overruns == 1 and sched.skipped == 3
    # after the skip the loop is back on its grid, not shifted by the overrun
    assert ticks[3][0].deadline_s == pytest.approx(100.0 + 6 * T)
    assert ticks[3][0].wake_latency_s == pytest.approx(0.0)
    assert math.isnan(ticks[3][0].period_error_s)  # a skipped gap is not jitter


def test_skip_on_exact_deadline_boundary():
    # finishing exactly on the next deadline is not an overrun
    sched, ticks = run_schedule("skip", [0.25, 0.25, 0.25], period=0.25)  # exact in binary
    assert sched.overruns == 0 and [t.index for t, _ in ticks] == [0, 1, 2]


def test_policy_names_are_checked():
    with pytest.raises(ValueError, match="overrun policy 'sometimes'"):
        DeadlineScheduler(T, FakeClock(), "sometimes")
    with pytest.raises(ValueError, match="period_s"):
        DeadlineScheduler(0.0, FakeClock())
    assert DeadlineScheduler(T, FakeClock(), "trip").policy is OverrunPolicy.trip


class SlowController:
    """Wraps a controller; every `every`-th step advances the fake clock by `extra_s`."""

    def __init__(self, inner, clock, every, extra_s):
        self.inner, self.clock, self.every, self.extra_s = inner, clock, every, extra_s
        self.n = 0

    def step(self, r, y):
        self.n += 1
        if self.n % self.every == 0:
            self.clock.advance(self.extra_s)
        return self.inner.step(r, y)


def _slow_run(tmp_path, policy, every=10, extra_periods=1.5, duration_s=3.0):
    clock = FakeClock()
    setup = prepare_run(
        controller="p",
        reference="step:2",
        duration_s=duration_s,
        log_path=tmp_path / f"{policy}.csv",
        clock=clock,
        overrun_policy=policy,
    )
    period = setup.runner.scheduler.period_s
    setup.runner.controller = SlowController(setup.controller, clock, every, extra_periods * period)
    return setup, setup.runner.run(), read_log(tmp_path / f"{policy}.csv"), period


def test_runner_warn_policy_logs_every_sample_and_counts(tmp_path):
    setup, res, log, period = _slow_run(tmp_path, "warn")
    n = setup.runner.n_samples
    assert res.ok and res.samples == n == len(log["time_s"])
    assert res.overruns == n // 10
    assert log["overruns"][-1] == res.overruns
    slow = log["compute_time_s"] > period
    assert slow.sum() == n // 10
    # time_s is the schedule, so it stays on the grid even when samples run late
    assert log["time_s"] == pytest.approx([k * period for k in range(n)])


def test_runner_skip_policy_leaves_gaps_of_skipped_samples(tmp_path):
    setup, res, log, period = _slow_run(tmp_path, "skip")
    n = setup.runner.n_samples
    assert res.ok and res.skipped > 0
    steps = log["time_s"][1:] - log["time_s"][:-1]
    gaps = steps[steps > 1.5 * period]
    # each 1.5-period overrun ends past one deadline: exactly one sample dropped per overrun
    assert len(gaps) == res.overruns == res.skipped
    assert gaps == pytest.approx([2 * period] * len(gaps))
    assert len(log["time_s"]) + res.skipped == n


def test_runner_trip_policy_stops_through_safe_state(tmp_path):
    setup, res, log, period = _slow_run(tmp_path, "trip")
    assert res.trip is not None and res.trip.check == "overrun"
    assert res.samples == 10  # the 10th sample overran and tripped
    assert log["supervisor_state"][-1] == "tripped" and "overran" in log["trip_reason"][-1]
    assert res.safe_state_written
    safe = setup.valve_map.volts(setup.balance_kpa)
    assert (log["u1_volts"][-1], log["u2_volts"][-1]) == pytest.approx(safe)
    assert setup.backend.rig is None  # cleaned up


def test_max_overruns_trips_under_warn(tmp_path, monkeypatch):
    import dataclasses

    from pneutune.runtime.config import load_rig_config

    cfg = load_rig_config()
    cfg = dataclasses.replace(cfg, supervisor=dataclasses.replace(cfg.supervisor, max_overruns=3))
    clock = FakeClock()
    setup = prepare_run(controller="p", duration_s=3.0, clock=clock, config=cfg)
    setup.runner.controller = SlowController(setup.controller, clock, 5, 1.5 * setup.runner.scheduler.period_s)
    res = setup.runner.run()
    assert res.trip is not None and res.trip.check == "overrun" and res.overruns == 3
    assert res.samples == 15


def test_monotonic_clock_sleeps_until_deadline():
    c = MonotonicClock(spin_s=1e-3)
    t = c.now() + 0.003
    c.sleep_until(t)
    assert c.now() >= t  # never early (how late is the benchmark's business)
    with pytest.raises(ValueError):
        MonotonicClock(spin_s=-1)


# ---- issue 23: the host's timing, probed before arming ------------------------------------------------


class _StallingClock(FakeClock):
    """A fake clock whose `stall_at`-th sleep wakes `stall_s` late (a busy host), the others on time."""

    def __init__(self, stall_at: int, stall_s: float):
        super().__init__(0.0)
        self.n, self.stall_at, self.stall_s = 0, stall_at, stall_s

    def sleep_until(self, deadline_s):
        super().sleep_until(deadline_s)
        self.n += 1
        if self.n == self.stall_at:
            self.advance(self.stall_s)


def test_probe_timing_measures_a_stall():
    from pneutune.loop.clock import probe_timing

    quiet = probe_timing(FakeClock(), 0.0365)
    assert quiet.samples == 28 and quiet.p99_s < 1e-12 and quiet.max_s < 1e-12  # ceil(1 / 0.0365) = 28 periods
    busy = probe_timing(_StallingClock(10, 0.120), 0.0365)
    # one period 120 ms long, then the missed deadlines caught up at once (each period 36.5 ms short): with 28
    # periods the p99 lies between the two largest errors
    assert busy.max_s == pytest.approx(0.120) and 0.0365 < busy.p99_s < 0.120 and busy.p50_s < 1e-12
    assert probe_timing(FakeClock(), 0.001, duration_s=0.001).samples == 3  # at least 3 periods
    with pytest.raises(ValueError, match="duration_s"):
        probe_timing(FakeClock(), 0.01, duration_s=0.0)


def test_armed_hardware_run_probes_the_host_and_warns(tmp_path, shared_server):
    from _runtime_helpers import run_cli
    from test_runtime_modbus import write_float

    from pneutune.runtime.log import read_sidecar
    from pneutune.runtime.server import REG_COMMAND

    write_float(shared_server.port, REG_COMMAND, 1.0)
    log = tmp_path / "run.csv"
    cfg = tmp_path / "fussy.toml"  # an I/O watchdog no host meets: the probe must warn (and the run trips)
    cfg.write_text("[daq]\ntimeout_s = 1.0\n[supervisor]\nwatchdog_timeout_s = 1e-7\n")
    r = run_cli("run", "--backend", shared_server.url, "--arm", "--controller", "p", "--duration", "1",
                "--log", str(log), "--quiet", "--config", str(cfg))  # fmt: skip
    assert "pneutune: warning: this host's timing: period error p99" in r.stderr, r.stderr
    assert "above 0.25 x the I/O watchdog's 0.0001 ms" in r.stderr
    probe = read_sidecar(log)["timing_probe"]
    assert probe["samples"] == 28 and probe["p99_s"] > probe["warn_above_s"] == pytest.approx(0.25e-7)


def test_a_run_whose_stdout_is_not_a_terminal_prints_a_status_line(tmp_path):
    from _runtime_helpers import run_cli

    r = run_cli("run", "--fast", "--controller", "p", "--duration", "12", "--log", str(tmp_path / "r.csv"))
    assert r.returncode == 0, r.stderr
    status = [ln for ln in r.stdout.splitlines() if ln.startswith("run: t ")]
    assert [ln.split()[2] for ln in status] == ["5.0", "10.0"] and "mm  r " in status[0] and "[ok]" in status[0]
    quiet = run_cli("run", "--fast", "--duration", "6", "--log", str(tmp_path / "q.csv"), "--quiet")
    assert not [ln for ln in quiet.stdout.splitlines() if ln.startswith("run: t ")]
