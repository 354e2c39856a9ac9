"""`pneutune commission`'s friction phase (issue 22 item 1): the fit against the twin's own law, through a real
loopback `rig-server --lockstep`; the Airpel near zero; the session file's schema /2 and the /1 files before it."""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from _runtime_helpers import ServerProcess, run_cli

from pneutune.control import SelfTuningController
from pneutune.control.self_tuning_config import (
    FRICTION_PRIOR_FRACTION,
    MIN_PRIOR_KPA,
    SESSION_FINE_SETTINGS,
    SESSION_PRIOR_SETTINGS,
    session_prior_settings,
)
from pneutune.ident import FrictionFit
from pneutune.loop.clock import FakeClock
from pneutune.rig import AIRPEL, LIP_SEAL, RigParams
from pneutune.runtime.commission import prepare_commission
from pneutune.runtime.commission_cli import friction_summary
from pneutune.runtime.log import read_log
from pneutune.runtime.session import Session, friction_prior_n, prepare_run
from pneutune.runtime.session_file import SESSION_FORMAT, load_session, write_session

#: A session file written by `pneutune commission` before issue 22 (schema /1: no friction), on the lip-seal twin.
V1_SESSION = Path(__file__).parent / "data" / "session_v1_lip_seal.json"


def _twin_coulomb(params: RigParams, pressure_sum_kpa: float) -> float:
    """The twin's Coulomb level (N) at p1 + p2 (kPa gauge), as `rig.core.friction_levels` computes it."""
    return params.coulomb_n + params.coulomb_n_per_kpa * pressure_sum_kpa


def _same_fit(a: FrictionFit, b: FrictionFit) -> bool:
    """Field by field, NaN equal to NaN (the file writes it as null)."""
    for f in dataclasses.fields(FrictionFit):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, float) and math.isnan(x):
            if not (isinstance(y, float) and math.isnan(y)):
                return False
        elif x != y:
            return False
    return True


def test_lip_seal_over_lockstep_coulomb_within_25_percent_at_the_runs_pressures(tmp_path):
    """Issue 22's acceptance: commissioning through rig-server --lockstep (lip-seal twin, the protocol real), then
    run --session; the fitted Coulomb friction, each direction, within 25 % of the twin's at the run's chamber
    pressures (their mean after the first 2 s).  The phase is in the session and adds at most 40 s of rig time."""
    srv = ServerProcess("--lockstep", "--cylinder", "lip-seal", "--start-position", "0", "--vented")
    try:
        st = prepare_commission(backend=srv.url, cylinder="lip-seal", clock=FakeClock(), log_path=tmp_path / "c.csv")
        result = st.commissioner.run()
        st.logger.close(result.summary())
        assert result.ok, (result.fault, result.trip)
        s = result.session
        fr = s["friction"]
        assert fr["usable"] and fr["problem"] is None and fr["force_channel"], fr["problem"]
        assert [p["name"] for p in s["phases"]][-2:] == ["friction", "hold-mid"]
        assert 0 < fr["passes"]["duration_s"] <= 40.0 and fr["passes"]["span_mm"] > 10.0
        p = tmp_path / "s.json"
        write_session(p, s)
        setup = prepare_run(
            controller="self-tuning",
            cylinder="lip-seal",
            backend=srv.url,
            arm=True,
            reference="square:5@0.25",
            duration_s=8.0,
            session_path=p,
            clock=FakeClock(),
            log_path=tmp_path / "r.csv",
        )
        assert "session friction" in setup.meta["controller_description"]
        run = setup.runner.run()
        assert run.ok, run.trip
    finally:
        srv.stop()
    d = read_log(tmp_path / "r.csv")
    tail = slice(int(2.0 / LIP_SEAL.sample_time), None)
    p1, p2 = float(np.nanmean(d["p1_kpa"][tail])), float(np.nanmean(d["p2_kpa"][tail]))
    prior = friction_prior_n(load_session(p), p1, p2)
    assert prior is not None
    want = _twin_coulomb(LIP_SEAL, p1 + p2)
    for level in prior:
        assert abs(level / want - 1) < 0.25, (prior, want, p1 + p2)
    # the default pressures: where commissioning held the load, the twin's level there too
    end = s["end"]
    for level in friction_prior_n(load_session(p)) or ():
        assert abs(level / _twin_coulomb(LIP_SEAL, end["hold_p1_kpa"] + end["hold_p2_kpa"]) - 1) < 0.25


def test_airpel_fits_near_zero_without_failing(tmp_path):
    """The air bearing (0.02 N): the phase runs inside its 38 mm stroke, the fit is usable and near zero, the
    summary prints it; the file round-trips to the same FrictionFit."""
    st = prepare_commission(cylinder="airpel", realtime=False, log_path=tmp_path / "c.csv")
    result = st.commissioner.run()
    st.logger.close(result.summary())
    assert result.ok, (result.fault, result.trip)
    fr = result.session["friction"]
    assert fr["usable"], fr["problem"]
    fit = FrictionFit(**fr["fit"])
    assert abs(fit.coulomb_up_n) < 0.1 and abs(fit.coulomb_down_n) < 0.1
    assert fit.breakaway_n < 1.0  # the force channel's noise, against ~9.6 N on the lip seal
    assert 0 < fr["passes"]["span_mm"] < AIRPEL.stroke_mm / 2
    line, warning = friction_summary(fr)
    assert warning is None and "Coulomb" in line and "\n" not in line
    p = tmp_path / "s.json"
    write_session(p, result.session)
    s = load_session(p)
    assert s["format"] == SESSION_FORMAT == "pneutune-session/2"
    assert s.friction is not None and _same_fit(s.friction, fit)
    up, down = friction_prior_n(s) or (math.nan, math.nan)
    assert abs(up) < 0.1 and abs(down) < 0.1


def test_an_old_session_file_still_loads_and_runs(tmp_path):
    """A pneutune-session/1 file (written before issue 22): loads, no friction (None, no prior), and run
    --session starts from it as before."""
    old = tmp_path / "old.json"
    shutil.copy(V1_SESSION, old)
    s = load_session(old)
    assert s["format"] == "pneutune-session/1" and "friction" not in s
    assert isinstance(s, Session) and s.friction is None and friction_prior_n(s) is None
    r = run_cli(
        "run",
        "--session",
        str(old),
        "--cylinder",
        "lip-seal",
        "--controller",
        "self-tuning",
        "--fast",
        "--duration",
        "1",
        "--log",
        str(tmp_path / "r.csv"),
        "--quiet",
    )
    assert r.returncode == 0, r.stderr
    with pytest.raises(ValueError, match=r"pneutune-session/1 or pneutune-session/2 file \(format 'pneutune-s"):
        bad = tmp_path / "future.json"
        bad.write_text(json.dumps({**json.loads(V1_SESSION.read_text()), "format": "pneutune-session/3"}))
        load_session(bad)


def _with_friction(tmp_path: Path, **fit_changes) -> Path:
    """The /1 file made a /2 one with a usable friction table (its fit changed by `fit_changes`)."""
    data = json.loads(V1_SESSION.read_text())
    fit = {f.name: 1.0 for f in dataclasses.fields(FrictionFit)}
    fit.update(
        coulomb_up_n=6.0,
        coulomb_down_n=5.0,
        coulomb_n_per_kpa=0.01,
        pressure_sum_kpa=400.0,
        stribeck_velocity_mm_s=None,
        pressure_dependent=True,
        samples_up=100,
        samples_down=90,
        onsets=12,
        used_force_channel=True,
        window=3,
        excitation_problem=None,
    )
    fit.update(fit_changes)
    data.update(format=SESSION_FORMAT, friction={"fit": fit, "usable": True, "problem": None})
    data["end"] = {**data["end"], "hold_p1_kpa": 250.0, "hold_p2_kpa": 250.0}
    p = tmp_path / "s2.json"
    p.write_text(json.dumps(data))
    return p


def test_the_prior_follows_the_pressure_slope_and_bad_tables_are_refused_in_one_line(tmp_path):
    s = load_session(_with_friction(tmp_path))
    assert s.friction is not None and math.isnan(s.friction.stribeck_velocity_mm_s)  # null read as NaN
    assert friction_prior_n(s) == pytest.approx((7.0, 6.0))  # at the hold's p1 + p2 = 500 kPa
    assert friction_prior_n(s, 150.0, 150.0) == pytest.approx((5.0, 4.0))
    with pytest.raises(ValueError, match=r"^friction_prior_n: p1_kpa = nan must be a finite number"):
        friction_prior_n(s, math.nan, 100.0)
    for change, words in (
        ({"samples_up": 1.5}, "friction.fit.samples_up = 1.5: must be a whole number"),
        ({"coulomb_up_n": "6"}, "friction.fit.coulomb_up_n = '6': must be a number or null"),
        ({"used_force_channel": 1}, "friction.fit.used_force_channel = 1: must be true or false"),
        ({"extra_n": 1.0}, "friction.fit: extra_n unknown"),
    ):
        with pytest.raises(ValueError, match=r"^--session .*s2\.json: session " + words.replace(".", r"\.")) as exc:
            load_session(_with_friction(tmp_path, **change))
        assert "\n" not in str(exc.value)
    data = json.loads(_with_friction(tmp_path).read_text())
    del data["friction"]["fit"]["breakaway_n"]
    p = tmp_path / "missing.json"
    p.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="friction.fit: breakaway_n missing"):
        load_session(p)
    r = run_cli("run", "--session", str(p), "--cylinder", "lip-seal", "--fast", "--duration", "1", "--quiet")
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2 and len(lines) == 1 and "breakaway_n missing" in lines[0], r.stderr


def test_a_refused_fit_is_kept_with_its_reason_and_no_prior(tmp_path):
    """A fit the checks refuse (here: too little sliding) stays in the file for diagnosis, gives no prior, and the
    summary says why in one line with a warning."""
    data = json.loads(_with_friction(tmp_path).read_text())
    why = "too little sliding: 3 samples up, 2 down (need 20 each way, |v| > 1 mm/s over the whole window)"
    data["friction"].update(usable=False, problem=why, passes={"span_mm": 0.0}, force_channel=True)
    p = tmp_path / "refused.json"
    p.write_text(json.dumps(data))
    s = load_session(p)
    assert s.friction is None and friction_prior_n(s) is None
    line, warning = friction_summary(s["friction"])
    assert why in line and "no room for passes" in line
    assert warning is not None and why in warning and "\n" not in line + warning


@pytest.mark.slow
def test_the_cli_over_lockstep_prints_the_friction_line_on_the_airpel(tmp_path):
    """`pneutune commission` against rig-server --lockstep (Airpel; the CLI's real-time clock: ~50 s): exit 0,
    the summary's second line is the friction fit, near zero, nothing on stderr but (on a loaded machine) the
    real-time clock's overrun warning; the file holds the usable fit."""
    srv = ServerProcess("--lockstep", "--start-position", "0", "--vented")
    try:
        out = tmp_path / "s.json"
        r = run_cli("commission", "--backend", srv.url, "--arm", "--out", str(out), "--quiet", timeout_s=180)
    finally:
        srv.stop()
    # the CLI paces on the wall clock even against a lockstep server: an overrun on a shared machine is said, rightly
    err = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 0 and all("overran their deadline" in ln for ln in err), r.stderr
    lines = r.stdout.strip().splitlines()
    assert len(lines) == 2 and lines[1].startswith("commission: friction (pressures + force channel;"), r.stdout
    s = load_session(out)
    assert s.friction is not None
    assert abs(s.friction.coulomb_up_n) < 0.1 and abs(s.friction.coulomb_down_n) < 0.1
    assert f"Coulomb {s.friction.coulomb_up_n:.2f} N up / {s.friction.coulomb_down_n:.2f} N down" in lines[1]


def test_the_prior_falls_back_to_the_fits_pressure_sum_without_hold_pressures(tmp_path):
    """Hold pressures missing or not finite (an in-memory session whose hold read nothing): the fit's own S0."""
    s = load_session(_with_friction(tmp_path))
    for end in ({}, {"hold_p1_kpa": math.nan, "hold_p2_kpa": 250.0}):
        s["end"] = end
        assert friction_prior_n(s) == pytest.approx((6.0, 5.0))  # at S0 = 400 kPa


def test_run_session_hands_the_fit_to_the_default_self_tuner(tmp_path):
    """`run --session` with a usable fit: the default self-tuner compensates the session's Coulomb levels at the
    commissioned pressures, over this cylinder's piston area, with `SESSION_PRIOR_SETTINGS` (0.6 of it at the
    squares' jumps and holds, all of it while tracking, the direction one sample ahead, no cautious start), fine
    positioning on, its estimator started from the session; the C port gets the same settings; the paper's
    self-tuner is left as published (its caution included)."""
    p = _with_friction(tmp_path)
    prior = friction_prior_n(load_session(p))
    setup = prepare_run(cylinder="lip-seal", reference="step:5", duration_s=1.0, session_path=p, realtime=False)
    cfg = setup.controller.config
    assert cfg.friction_compensation is True and cfg.friction_coulomb_n == pytest.approx(prior)
    assert cfg.friction_area_mm2 == pytest.approx(LIP_SEAL.area_cap_mm2)
    for name, value in SESSION_PRIOR_SETTINGS.items():
        assert getattr(cfg, name) == value, name
    assert cfg.fine_positioning and cfg.a1_0 == pytest.approx(load_session(p)["model"]["a1"])
    # a reference move from the hold drops the hold's offset along it (a seal's session; 0 from no knowledge)
    assert cfg.fine_settings.jump_balance == SESSION_FINE_SETTINGS["jump_balance"] == 1.0
    assert SelfTuningController().config.fine_settings.jump_balance == 0.0
    assert "fed forward (whole while tracking), no cautious start" in setup.meta["controller_description"]
    # the levels in use: the fraction of the prior in kPa of u' (N over mm^2 x 1000), the whole of it while tracking
    fr = setup.controller.friction
    fraction = SESSION_PRIOR_SETTINGS["friction_prior_fraction"]
    assert fr.up_kpa == pytest.approx(fraction * prior[0] / LIP_SEAL.area_cap_mm2 * 1e3)
    assert setup.runner.run().ok
    c = prepare_run(controller="self-tuning-c", cylinder="lip-seal", session_path=p, realtime=False)
    for name, value in SESSION_PRIOR_SETTINGS.items():
        assert getattr(c.controller.config, name) == value, name
    assert c.controller.config.friction_coulomb_n == pytest.approx(prior)
    assert c.controller.params_readout()["fine_jump_balance"] == 1.0
    assert cfg.cautious_rate_mm_s == 0.0 and c.controller.config.cautious_rate_mm_s == 0.0
    # self-tuning-seal: the prior as its level with the same settings but the caution (its slow tracking by pulses)
    seal = prepare_run(controller="self-tuning-seal", cylinder="lip-seal", session_path=p, realtime=False)
    scfg = seal.controller.config
    assert scfg.friction_coulomb_n == pytest.approx(prior) and not scfg.friction_observer
    assert scfg.friction_prior_fraction == SESSION_PRIOR_SETTINGS["friction_prior_fraction"]
    assert scfg.cautious_rate_mm_s == SelfTuningController().config.cautious_rate_mm_s > 0
    assert scfg.fine_settings.track_slow and scfg.fine_settings.jump_balance == 1.0  # over the seal's own
    assert "the cautious start kept" in seal.meta["controller_description"]
    paper = prepare_run(controller="self-tuning-paper", cylinder="lip-seal", session_path=p, realtime=False)
    assert not paper.controller.config.friction_compensation


def test_a_seal_free_session_is_handed_over_as_before(tmp_path):
    """An air bearing's commissioned fit (0.02-0.05 N at 2-9 kg, ~0.1-0.2 kPa of u'): below `MIN_PRIOR_KPA`, so
    `run --session`'s default self-tuner gets the prior without `SESSION_PRIOR_SETTINGS` (half of it, no tracking
    settings, the caution kept: the hand-off before them, which the Airpel's slow sine needs), and its description
    says so."""
    p = _with_friction(tmp_path, coulomb_up_n=0.03, coulomb_down_n=0.02, coulomb_n_per_kpa=0.0)
    prior = friction_prior_n(load_session(p))
    assert prior == pytest.approx((0.03, 0.02))
    setup = prepare_run(cylinder="lip-seal", reference="step:5", duration_s=1.0, session_path=p, realtime=False)
    cfg = setup.controller.config
    assert cfg.friction_compensation is True and cfg.friction_coulomb_n == pytest.approx(prior)
    assert cfg.friction_prior_fraction == FRICTION_PRIOR_FRACTION == 0.5
    assert cfg.fine_settings.jump_balance == 0.0
    assert cfg.friction_tracking_fraction is None and cfg.friction_lead_samples == 0.0
    assert cfg.cautious_rate_mm_s == SelfTuningController().config.cautious_rate_mm_s > 0  # the caution kept
    assert "no seal: half" in setup.meta["controller_description"]


def test_session_prior_settings_threshold_and_bad_area():
    """`session_prior_settings`: nothing without a prior; the prior alone below `MIN_PRIOR_KPA` both ways, with the
    settings at or above it in either direction; a bad area refused in one line naming it."""
    area = LIP_SEAL.area_cap_mm2
    at = MIN_PRIOR_KPA * area / 1e3  # N
    assert session_prior_settings(None, area) == {}
    low = session_prior_settings((0.99 * at, 0.5 * at), area)
    assert low == {"friction_coulomb_n": (0.99 * at, 0.5 * at), "friction_area_mm2": area}
    got = session_prior_settings((0.1, at), area)
    assert got["friction_coulomb_n"] == (0.1, at) and got["friction_area_mm2"] == area
    assert {k: got[k] for k in SESSION_PRIOR_SETTINGS} == SESSION_PRIOR_SETTINGS
    assert got["start_hold_kpa"] == pytest.approx(MIN_PRIOR_KPA)  # the larger level, kPa of u'
    SelfTuningController(**got)  # a valid configuration
    for bad in (0.0, -1.0, math.nan):
        with pytest.raises(ValueError, match="area_mm2") as exc:
            session_prior_settings((6.0, 6.0), bad)
        assert "\n" not in str(exc.value)


def test_a_seal_free_fit_scattered_below_zero_is_a_zero_prior(tmp_path):
    """An air bearing's fit scatters about 0 N (-0.006 N seen on an Airpel at 700 kPa): the prior is a magnitude, 0."""
    s = load_session(_with_friction(tmp_path, coulomb_up_n=-0.006, coulomb_down_n=0.011, coulomb_n_per_kpa=0.0))
    assert friction_prior_n(s) == (0.0, pytest.approx(0.011))
