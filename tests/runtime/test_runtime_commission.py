"""`pneutune commission` on the twin: the movement test names each wiring fault, the balance and the model are found.

In process (`SimBackend`, as fast as possible) and through a real loopback `pneutune rig-server --lockstep`
(the client's loop on a `FakeClock`: the protocol is real, the physics does not depend on this VM's stalls).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from _runtime_helpers import ServerProcess, run_cli

from pneutune.control import ValveMap
from pneutune.experiments.calibration import identify_under_p_control
from pneutune.loop.clock import FakeClock
from pneutune.rig import AIRPEL, preset
from pneutune.runtime.commission import CommissionSettings, prepare_commission
from pneutune.runtime.log import read_log, read_sidecar
from pneutune.runtime.session import prepare_run
from pneutune.runtime.session_file import check_device, load_session, self_tuning_init, write_session

#: Each wiring fault and the check that must name it, with words its message must hold.
FAULTS = {
    "swap-pressure-sensors": ("pressure-sensors", "transducers swapped"),
    "unplugged-regulator:1": ("regulator-1", "regulator 1 unplugged"),
    "unplugged-regulator:2": ("regulator-2", "regulator 2 unplugged"),
    "swap-cylinder-lines": ("cylinder-lines", "cylinder lines swapped"),
    "blocked": ("blocked", "blocked"),
    "lvdt-reversed": ("lvdt-sign", "LVDT reads reversed"),
}
#: Phases that come before the identification travel.
BEFORE_TRAVEL = ("rest", "regulator-2", "regulator-1", "lift-off", "lift-off-p2")


def commission_sim(tmp_path, cylinder="airpel", twin=None, faults=()):
    st = prepare_commission(
        cylinder=cylinder, realtime=False, twin_params=twin, faults=faults, log_path=tmp_path / "c.csv"
    )
    result = st.commissioner.run()
    st.logger.close(result.summary())
    return result, tmp_path / "c.csv"


@pytest.mark.parametrize("cylinder,mass_kg", [("airpel", 4.5), ("airpel", 2.0), ("airpel", 9.0), ("lip-seal", 4.5)])
def test_commission_finds_the_balance_and_the_model(tmp_path, cylinder, mass_kg):
    twin = dataclasses.replace(preset(cylinder), mass_kg=mass_kg)
    result, log = commission_sim(tmp_path, cylinder, twin)
    assert result.ok, (result.fault, result.trip)
    s = result.session
    true = twin.nominal_balance_kpa
    assert s["model"]["balance_kpa"] == pytest.approx(true, rel=0.02)
    assert s["balance"]["liftoff_kpa"] > true  # the lift-off needs more than the balance (acceleration, friction)
    m = s["model"]
    if (cylinder, mass_kg) == ("airpel", 4.5):  # the calibration check's bounds for the nominal plant
        assert -0.80 <= m["a1"] <= -0.70 and 0.047 <= m["b2"] <= 0.071
    elif cylinder == "airpel":  # the paper's identification repeated on the same twin, told the true balance
        vm = ValveMap.for_rig(twin, choked=False)
        amplitude = s["identification"]["travels"][-1]["amplitude_mm"]
        ref, _ = identify_under_p_control(twin, valve_map=vm, amplitude_mm=amplitude, duration_s=20.0)
        assert m["a1"] == pytest.approx(ref.a1, abs=0.05)
        assert m["b2"] == pytest.approx(ref.b2, rel=0.1)
        assert "sliding_rows" not in s["identification"]["travels"][-1]  # no stick-slip: the plain eq. (11) fit
    else:  # the seal held the load: the sliding rows' fit against the same twin without its seal's friction
        _assert_sliding_model(s, twin)
        _assert_identify_returns_the_session_model(log, m)
    passes = s["friction"]["passes"]["duration_s"]  # the friction phase's passes (issue 22): at most 40 s
    assert passes <= 40.0 and s["duration_s"] - passes < 60.0  # bounded: seconds of rig time
    d = read_log(log)
    assert len(d["time_s"]) == result.samples and set(d["supervisor_state"]) == {"ok"}
    assert d["position_mm"][0] == pytest.approx(0.0, abs=0.5)  # it started on the bottom stop
    assert np.nanmin(d["p1_kpa"]) > -20 and np.nanmax(d["p1_kpa"]) < 580  # bounded in pressure


def _assert_identify_returns_the_session_model(log, model: dict) -> None:
    """`pneutune identify` on the commissioning log (its last identification phase, by default) fits it as the
    commissioning did, on the sliding rows: the run's `--model LOG` and the session agree."""
    import json
    import subprocess
    import sys

    r = subprocess.run(
        [sys.executable, "-m", "pneutune.cli", "identify", str(log), "--json"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    fit = json.loads(r.stdout)
    assert fit["fit"] == "sliding"
    for k in ("a1", "b2", "balance_kpa", "coulomb_kpa"):
        assert fit["model"][k] == pytest.approx(model[k], rel=1e-9), k


def _assert_sliding_model(session: dict, twin, b2_rel: float = 0.1) -> None:
    """The session's model is the sliding rows' fit, its gain within `b2_rel` of the paper's identification on the
    same twin with no seal friction (what eq. (11) describes while the load slides)."""
    from pneutune.sweep.spec import scale_friction

    m, travel = session["model"], session["identification"]["travels"][-1]
    assert travel["held_share"] > CommissionSettings().stick_fraction and travel["sliding_rows"] >= 20
    assert "where the load slides" in m["structure"] and m["coulomb_kpa"] > 0
    free = scale_friction(twin, 0.0)
    ref, _ = identify_under_p_control(free, valve_map=ValveMap.for_rig(free, choked=False), duration_s=20.0)
    assert m["b2"] == pytest.approx(ref.b2, rel=b2_rel)
    assert m["a1"] == pytest.approx(ref.a1, abs=0.15)
    assert m["balance_kpa"] == pytest.approx(twin.nominal_balance_kpa, rel=0.02)


#: Seeded lip-seal envelope plants the plain eq. (11) fit refused at the lvdt-scale check (b2 0.17 x and 0.12 x
#: gravity's: the seal held the load for most of the travel), as tests/ident/test_friction_fit.py draws them.
SEALED = {
    "x2-9kg": dict(friction=2.0, mass_kg=9.0, stribeck_velocity_mm_s=1.5),
    "x1.4-5bar-25ms": dict(friction=1.4, mass_kg=6.0, stribeck_velocity_mm_s=8.0, supply_kpa=500.0, sample_time=0.025),
}


@pytest.mark.parametrize("name", list(SEALED))
def test_a_sealed_cylinder_in_stick_slip_is_fitted_on_its_sliding_rows(tmp_path, name):
    from pneutune.sweep.spec import scale_friction

    kw = dict(SEALED[name])
    twin = dataclasses.replace(scale_friction(preset("lip-seal"), kw.pop("friction")), **kw)
    cfg = tmp_path / "rig.toml"
    cfg.write_text(f"[rig]\nsupply_kpa = {twin.supply_kpa}\n[loop]\nsample_time_s = {twin.sample_time}\n")
    st = prepare_commission(cylinder="lip-seal", realtime=False, twin_params=twin, config=cfg)
    result = st.commissioner.run()
    assert result.ok, (result.fault, result.trip)
    _assert_sliding_model(result.session, twin, b2_rel=0.15)


def test_the_scale_check_still_refuses_a_sliding_fit_of_a_wrong_lvdt_scale(monkeypatch):
    """A position read 10 x too large scales b2 by 10 and leaves the balance: the sliding fit is judged as the plain
    one was (the band is not widened)."""
    from pneutune.runtime import commission_phases

    real = commission_phases._fit_sliding

    def scaled(y, u, period_s, rest_mm):
        model, cond, cov = real(y, u, period_s, rest_mm)
        return dataclasses.replace(model, b2=10.0 * model.b2, d=10.0 * model.d), cond, cov

    monkeypatch.setattr(commission_phases, "_fit_sliding", scaled)
    result = prepare_commission(cylinder="lip-seal", realtime=False).commissioner.run()
    assert result.fault is not None and result.fault.check == "lvdt-scale", (result.fault, result.trip)
    assert "what gravity predicts" in result.fault.message and result.safe_state_written


@pytest.mark.parametrize("fault", list(FAULTS))
def test_each_wiring_fault_is_named_before_the_travel(tmp_path, fault):
    check, words = FAULTS[fault]
    result, log = commission_sim(tmp_path, faults=[fault])
    assert result.session is None and result.trip is None
    assert result.fault is not None and result.fault.check == check, result.fault
    assert words in result.fault.message and "\n" not in result.fault.message
    assert result.safe_state_written
    assert all(p["name"] in BEFORE_TRAVEL for p in result.phases), result.phases
    d = read_log(log)  # the log is intact: every sample, the last row the fault
    assert len(d["time_s"]) == result.samples
    assert d["supervisor_state"][-1] == "tripped" and words in d["trip_reason"][-1]
    side = read_sidecar(log)
    assert side["outcome"]["fault"]["check"] == check


def test_session_file_round_trip_and_self_tuning_start(tmp_path):
    result, _ = commission_sim(tmp_path)
    p = tmp_path / "s.json"
    write_session(p, result.session)
    s = load_session(p)
    assert s["format"] == "pneutune-session/2" and len(s["rig"]["rig_config_sha256"]) == 64
    init = self_tuning_init(s)
    assert set(init) == {"a1_0", "b2_0", "balance0_kpa", "covariance0"}
    assert np.all(np.linalg.eigvalsh(init["covariance0"]) > 0)
    with pytest.raises(ValueError, match="device serial 470010000, this is serial 1"):
        check_device({"rig": {"device": {"serial_number": 470010000}}}, {"serial_number": 1}, p)


def test_run_from_a_session_refuses_another_rig_config(tmp_path):
    result, _ = commission_sim(tmp_path)
    p = tmp_path / "s.json"
    write_session(p, result.session)
    other = tmp_path / "other.toml"
    other.write_text("[supervisor]\nstroke_margin_mm = 1.5\n")
    r = run_cli(
        "run",
        "--session",
        str(p),
        "--controller",
        "pole-placement",
        "--fast",
        "--duration",
        "1",
        "--config",
        str(other),
        "--log",
        str(tmp_path / "r.csv"),
        "--quiet",
    )
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert "another rig config" in lines[0] and "--force" in lines[0]
    r = run_cli(
        "run",
        "--session",
        str(p),
        "--controller",
        "pole-placement",
        "--fast",
        "--duration",
        "1",
        "--config",
        str(other),
        "--log",
        str(tmp_path / "r.csv"),
        "--quiet",
        "--force",
    )
    assert r.returncode == 0, r.stderr
    assert read_sidecar(tmp_path / "r.csv")["session_forced"]


# ---------------------------------------------------------------------- through a real rig-server


def _commission_modbus(srv, tmp_path, config=None):
    st = prepare_commission(backend=srv.url, config=config, clock=FakeClock(), log_path=tmp_path / "c.csv")
    result = st.commissioner.run()
    st.logger.close(result.summary())
    return result


@pytest.mark.parametrize("mass_kg", [2.0, 4.5, 9.0])
@pytest.mark.parametrize("supply_kpa", [500.0, 700.0])
def test_commission_over_modbus_then_run_from_the_session(tmp_path, mass_kg, supply_kpa):
    """An unknown load through rig-server --lockstep: the session's balance within 2 %; both controllers then track
    a +-5 mm square wave from it without a stop contact.  The supply is the rig TOML's ([rig] supply_kpa)."""
    cfg = tmp_path / "rig.toml"
    cfg.write_text(f"[rig]\nsupply_kpa = {supply_kpa:g}\n")
    srv = ServerProcess(
        "--lockstep", "--start-position", "0", "--vented", "--mass-kg", str(mass_kg), "--supply-kpa", str(supply_kpa)
    )
    try:
        result = _commission_modbus(srv, tmp_path, cfg)
        assert result.ok, (result.fault, result.trip)
        s = result.session
        true = dataclasses.replace(AIRPEL, mass_kg=mass_kg).nominal_balance_kpa
        assert s["model"]["balance_kpa"] == pytest.approx(true, rel=0.02)
        if mass_kg == 4.5:  # the calibration check's bounds for the nominal plant
            assert -0.80 <= s["model"]["a1"] <= -0.70 and 0.047 <= s["model"]["b2"] <= 0.071
        assert s["rig"]["device"]["serial_number"] == 470010000
        p = tmp_path / "s.json"
        write_session(p, s)
        for controller in ("pole-placement", "self-tuning"):
            setup = prepare_run(
                controller=controller,
                backend=srv.url,
                arm=True,
                reference="square:5@0.25",
                duration_s=12.0,
                config=cfg,
                session_path=p,
                clock=FakeClock(),
                log_path=tmp_path / f"{controller}.csv",
            )
            run = setup.runner.run()
            assert run.ok, run.trip
            d = read_log(tmp_path / f"{controller}.csv")
            y, r = d["position_mm"], d["reference_mm"]
            assert np.nanmin(y) > AIRPEL.stroke_mm * 0.05 and np.nanmax(y) < AIRPEL.stroke_mm * 0.95  # no stop contact
            # about the session's centre (not wherever the load stood), reached along the lift-off ramp
            mid = s["end"]["mid_mm"]
            assert setup.meta["reference_centre_mm"] == mid
            assert np.nanmax(r) == pytest.approx(mid + 5.0) and np.nanmin(r) == pytest.approx(mid - 5.0)
            assert r[0] == pytest.approx(y[0], abs=0.2)
            last = slice(-int(2.0 / AIRPEL.sample_time), None)
            assert np.mean(np.abs(r[last] - y[last])) < 1.0
    finally:
        srv.stop()


def test_faults_over_modbus_stop_with_one_line(tmp_path):
    """The CLI against rig-server --lockstep --fault: its own message, exit 3, the safe state written, the log
    intact."""
    for fault in ("swap-pressure-sensors", "lvdt-reversed"):
        check, words = FAULTS[fault]
        srv = ServerProcess("--lockstep", "--start-position", "0", "--vented", "--fault", fault)
        try:
            out = tmp_path / f"{check}.json"
            r = run_cli("commission", "--backend", srv.url, "--arm", "--out", str(out), "--quiet", timeout_s=120)
        finally:
            srv.stop()
        lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
        assert r.returncode == 3 and len(lines) == 1, r.stderr
        assert words in lines[0] and "safe state held" in lines[0]
        assert not out.exists()
        log = tmp_path / f"{check}.log.csv"
        d = read_log(log)
        assert d["supervisor_state"][-1] == "tripped"
        assert read_sidecar(log)["outcome"]["fault"]["check"] == check


class _SlowClock(FakeClock):
    """A fake clock on which every sample's work takes 1.5 periods: each sample overruns."""

    def __init__(self, period_s: float) -> None:
        super().__init__()
        self.period_s = period_s

    def sleep_until(self, deadline_s: float) -> None:
        super().sleep_until(deadline_s)
        self.advance(1.5 * self.period_s)


def test_commissioning_keeps_the_rig_tomls_overrun_policy(tmp_path):
    """`overrun_policy = "trip"` stops a commissioning at its first overrun, through the safe state, as a run."""
    from pneutune.runtime.config import load_rig_config

    cfg = load_rig_config()
    cfg = dataclasses.replace(cfg, supervisor=dataclasses.replace(cfg.supervisor, overrun_policy="trip"))
    st = prepare_commission(config=cfg, clock=_SlowClock(preset("airpel").sample_time), log_path=tmp_path / "o.csv")
    result = st.commissioner.run()
    st.logger.close(result.summary())
    assert not result.ok and result.trip is not None and result.trip.check == "overrun"
    assert result.safe_state_written


# ---------------------------------------------------------------------- one sample engine: misses as in a run


class _MissingWrites:
    """Wraps a backend's `_write`: the writes numbered in `miss` fail (a late reply), or every write after `after`."""

    def __init__(self, backend, miss=(), after=None):
        from pneutune.runtime.backends import BackendIOError

        self.n, real = 0, backend._write

        def write(v1, v2):
            self.n += 1
            if self.n in miss or (after is not None and self.n > after):
                raise BackendIOError("DAC write from sim failed: no response within 14.6 ms")
            real(v1, v2)

        backend._write = write


def test_commissioning_rides_through_sparse_missed_writes_as_a_run_does(tmp_path):
    """One write in 40 lost (never two in a row): the commissioning completes; each miss is logged as an io-miss
    row holding the safe state, exactly as `Runner` logs one."""
    st = prepare_commission(realtime=False, log_path=tmp_path / "m.csv")
    _MissingWrites(st.backend, miss=set(range(40, 5000, 40)))
    result = st.commissioner.run()
    st.logger.close(result.summary())
    assert result.ok, (result.fault, result.trip)
    d = read_log(tmp_path / "m.csv")
    miss = d["supervisor_state"] == "io-miss"
    assert miss.sum() >= 20 and len(d["time_s"]) == result.samples
    assert set(d["supervisor_state"]) == {"ok", "io-miss"}
    # a missed row logs what the safe state put on the valves (vented before the balance, the balance after)
    assert np.isfinite(d["u1_volts"][miss]).all()
    assert [p["name"] for p in result.phases][-1] == "hold-mid"


def test_commissioning_trips_after_max_write_failures_in_a_row(tmp_path):
    """Every write refused from the 60th on: the third refusal in a row trips the watchdog (as in a run), the safe
    state is tried in each missed sample, and the log keeps every row."""
    st = prepare_commission(realtime=False, log_path=tmp_path / "t.csv")
    _MissingWrites(st.backend, after=60)
    result = st.commissioner.run()
    st.logger.close(result.summary())
    assert result.trip is not None and result.trip.check == "watchdog" and "failed in a row" in result.trip.reason
    assert result.fault is None and result.session is None
    d = read_log(tmp_path / "t.csv")
    n = st.config.supervisor.max_write_failures
    assert list(d["supervisor_state"][-n:]) == ["io-miss"] * (n - 1) + ["tripped"]
    # write 1 is the activation's safe state, 2-60 the first 59 samples': the 60th sample is the first refused
    assert len(d["time_s"]) == result.samples == 59 + n
    assert not result.safe_state_written  # every write refused: the sidecar says so


def test_commission_cli_rig_fault_exits_3_not_2(tmp_path):
    """A device that stops answering during setup is a rig fault: exit 3 with one line; nothing listening stays a
    usage error (exit 2). Every reply 600 ms late: beyond the patient setup timeout (0.5 s) too."""
    from _runtime_helpers import free_port

    srv = ServerProcess("--lockstep", "--start-position", "0", "--vented", "--reply-delay", "600:1")
    try:
        r = run_cli("commission", "--backend", srv.url, "--arm", "--out", str(tmp_path / "s.json"), "--quiet")
    finally:
        srv.stop()
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 3 and len(lines) == 1 and "rig fault" in lines[0] and "no response" in lines[0], r.stderr
    r = run_cli(
        "commission", "--backend", f"modbus://127.0.0.1:{free_port()}", "--arm", "--out", str(tmp_path / "t.json")
    )
    assert r.returncode == 2 and "cannot connect" in r.stderr


def test_run_cli_rig_fault_exits_3_not_2(tmp_path):
    """`run` against a device whose every reply is late (600 ms: beyond the setup timeout too): a rig fault, exit 3
    and one line; no sample was logged, so no log is written (a failed start never replaces a file)."""
    srv = ServerProcess("--lockstep", "--reply-delay", "600:1")
    try:
        log = tmp_path / "r.csv"
        r = run_cli("run", "--backend", srv.url, "--arm", "--duration", "2", "--log", str(log), "--quiet")
    finally:
        srv.stop()
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 3 and len(lines) == 1 and "rig fault" in lines[0] and "no response" in lines[0], r.stderr
    assert "no response" in lines[0] and not log.exists()  # the device check timed out: not a wrong device


# ---------------------------------------------------------------------- the hand-off: an absolute centre, an approach


def test_reference_about_an_absolute_centre_starts_with_the_liftoff_ramp(tmp_path):
    """--centre 25 with the load at 10 mm: the reference starts where the load is, climbs at the lift-off rate
    (never faster) until it meets the square about 25 mm, then is that square; no trip."""
    setup = prepare_run(
        controller="p",
        reference="square:5@0.25",
        duration_s=8.0,
        clock=FakeClock(),
        start_position_mm=10.0,
        centre_mm=25.0,
        log_path=tmp_path / "c.csv",
    )
    res = setup.runner.run()
    assert res.ok, res.trip
    d = read_log(tmp_path / "c.csv")
    r, t = d["reference_mm"], d["time_s"]
    rate = setup.config.supervisor.liftoff_rate_mm_s * setup.runner.scheduler.period_s
    assert r[0] == pytest.approx(d["position_mm"][0] + rate, abs=1e-9)
    assert np.all(np.diff(r[: int(1.0 / setup.runner.scheduler.period_s)]) <= rate + 1e-9)  # bounded approach
    after = t > 6.0
    assert set(np.round(r[after], 6)) <= {20.0, 30.0}  # then the square about the absolute centre
    with pytest.raises(ValueError, match="--centre"):
        prepare_run(controller="p", reference="square:5@0.25", duration_s=1.0, centre_mm=100.0)


def test_commission_through_late_replies_completes_or_exits_3(tmp_path):
    """The acceptance of issue 23: through `rig-server --lockstep --reply-delay 30:0.05` (one reply in twenty 30 ms
    late, twice the per-sample timeout) the commissioning completes, or stops on a rig fault or a trip with exit 3
    and one line — never exit 2 (a usage error)."""
    srv = ServerProcess("--lockstep", "--start-position", "0", "--vented", "--reply-delay", "30:0.05")
    try:
        out = tmp_path / "s.json"
        r = run_cli("commission", "--backend", srv.url, "--arm", "--out", str(out), "--quiet", timeout_s=180)
    finally:
        srv.stop()
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode in (0, 3), r.stderr
    if r.returncode == 3:
        assert len(lines) == 1 and ("rig fault" in lines[0] or "tripped" in lines[0]), r.stderr
    else:
        assert out.exists() and all("warning:" in ln for ln in lines), r.stderr  # e.g. an overrun, said
        d = read_log(tmp_path / "s.log.csv")
        assert set(d["supervisor_state"]) <= {"ok", "io-miss"}


@pytest.mark.parametrize("reference", ["step:10", "step:-10"])
def test_pole_placement_from_a_session_keeps_the_soft_limits_on_a_10_mm_step(tmp_path, reference):
    """A 10 mm step either way about the session's centre: pole placement on the session's model stays inside the
    soft limits (the downward step undershoots ~5 mm: the paper's design does so on the true model too)."""
    result, _ = commission_sim(tmp_path)
    p = tmp_path / "s.json"
    write_session(p, result.session)
    setup = prepare_run(
        controller="pole-placement",
        reference=reference,
        duration_s=10.0,
        clock=FakeClock(),
        session_path=p,
        log_path=tmp_path / "r.csv",
    )
    run = setup.runner.run()
    assert run.ok, run.trip
    y = read_log(tmp_path / "r.csv")["position_mm"]
    margin = setup.config.supervisor.stroke_margin_mm
    assert margin < np.nanmin(y) and np.nanmax(y) < AIRPEL.stroke_mm - margin
    target = result.session["end"]["mid_mm"] + float(reference.split(":")[1])
    assert abs(np.mean(y[-27:]) - target) < 0.5  # and it settles on the step about the session's centre


def test_the_dry_look_over_modbus_reads_one_second_and_writes_no_session(tmp_path):
    """`commission` on hardware without --arm (issue 24: through the loop's runner, unarmed): one line, exit 0, no
    session file, the server's outputs never written (its twin left vented: the load stays on its stop)."""
    srv = ServerProcess("--start-position", "0", "--vented")
    try:
        out = tmp_path / "s.json"
        r = run_cli("commission", "--backend", srv.url, "--out", str(out), timeout_s=60)
    finally:
        srv.stop()
    assert r.returncode == 0, r.stderr
    line = r.stdout.strip()
    assert line.startswith(f"commission: dry run on {srv.url} (nothing written): position ")
    assert line.endswith(" samples; pass --arm to commission (the rig will move)") and len(r.stdout.splitlines()) == 1
    y = float(line.split("position ")[1].split(" mm")[0])
    assert abs(y) < 0.5 and not out.exists()


def test_the_cli_says_when_the_fit_is_the_sliding_rows(tmp_path):
    """The lip seal's summary line names the sliding rows' fit with the session's numbers."""
    import json

    out = tmp_path / "s.json"
    r = run_cli("commission", "--backend", "sim", "--cylinder", "lip-seal", "--fast", "--quiet", "--out", str(out))
    assert r.returncode == 0, r.stderr
    travel = json.loads(out.read_text())["identification"]["travels"][-1]
    words = f"(on the {travel['sliding_rows']} rows where the load slid: the seal held it in "
    assert words in r.stdout and f"{100 * travel['held_share']:.0f} % of the travel)" in r.stdout
