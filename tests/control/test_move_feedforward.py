"""Issue 21's trapezoid aids (`pneutune.control.move_feedforward`): the estimator's hold through a fast previewed
move and the feed-forward from the pneumatics; opt-in, Python only."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pneutune.control import SelfTuningController
from pneutune.control.move_feedforward import RICH_FIT_DU_KPA, MoveHold, PneumaticFeedForward, _ChamberFit
from pneutune.embedded import pack_config
from pneutune.measurement import Measurement

TS = 0.0365


def test_the_hold_gates_a_fast_previewed_move_but_not_a_sine_nor_a_step() -> None:
    hold = MoveHold(1000.0, 3000.0, 0.1, TS)  # 0.1 s: 3 samples after the last sample that saw the move
    move = [14.0, 14.0, 14.0, 14.38, 17.1, 20.75, 23.56, 24.0] + [24.0] * 10  # issue 21's trapezoid, sampled
    seen = [hold.update(move[k], move[k + 1 : k + 5]) for k in range(len(move) - 5)]
    # seen from the sample whose reference ahead holds its acceleration and two samples of its motion, while the
    # braking is ahead, then 3 samples more
    assert seen == [False] + [True] * 8 + [False] * 4
    hold.reset()
    w = 2 * math.pi * 0.5  # 8 mm @ 0.5 Hz: at most 79 mm/s^2
    sine = [8.0 * math.sin(w * k * TS) for k in range(200)]
    assert not any(hold.update(sine[k], sine[k + 1 : k + 5]) for k in range(len(sine) - 5))
    assert not hold.update(0.0, [2.5, 2.5, 2.5, 2.5])  # a step of 2.5 mm: a move lasting one sample, not gated
    assert not hold.update(0.0, [0.0, 10.0, 10.0, 10.0])  # a step of 10 mm: a jump (7500 mm/s^2 > 3000)
    assert not hold.update(0.0, None)  # no preview, no gate
    assert hold.held == 0


def test_the_chamber_fit_recovers_filling_exhausting_and_compression() -> None:
    true = np.array([0.8, 0.55, 0.1, 0.004, 0.003])  # k+, k-, l, c, c0
    fit = _ChamberFit(0.995)
    rng = np.random.default_rng(3)
    p, s0, dy0 = 200.0, 200.0, 0.0
    for _ in range(1500):
        s = 200.0 + rng.normal(0.0, 30.0)
        dy = rng.normal(0.0, 0.3)
        phi = fit.regressor(s - p, s - s0, p + 101.325, dy, dy0)
        p_next = p + float(phi @ true)
        fit.update(phi, p_next - p)
        p, s0, dy0 = p_next, s, dy
    np.testing.assert_allclose(fit.theta, true, rtol=2e-2)
    assert fit.predict(200.0, 230.0, 220.0, 0.1, 0.2) == pytest.approx(
        200.0 + float(fit.regressor(30.0, 10.0, 301.325, 0.1, 0.2) @ true), abs=0.05
    )


def test_the_feedforward_needs_the_force_of_the_profile() -> None:
    ff = PneumaticFeedForward(TS, 0.0)
    ff.observe(200.0 + 88.5, 1.1 * (200.0 - 88.5), 19.0)  # at rest at the balance 177 kPa: Peq = 200
    assert ff.peq == pytest.approx(200.0)
    ff.p1, ff.p2 = 200.0 + 88.5, 1.1 * (200.0 - 88.5)
    bal = 177.0
    assert ff.needed_pe([19.0, 19.0, 19.0, 19.0], bal) == pytest.approx(bal)  # at rest: the balance
    a = 9.80665e3 * TS * TS  # one g, mm per sample^2
    need = ff.needed_pe([19.0, 19.0, 19.0 + a, 19.0 + 3 * a], bal)  # one g up about t+1 and t+2
    assert need == pytest.approx((6 * 2 * bal - bal - 2 * bal) / 4)
    assert math.isnan(ff.command(19.0, [19.0, 19.0], bal))  # no fitted models yet: no feed-forward


def test_the_settings_are_checked_and_python_only() -> None:
    with pytest.raises(ValueError, match="move_hold_accel_mm_s2 must be >= 0"):
        SelfTuningController(move_hold_accel_mm_s2=-1.0)
    with pytest.raises(ValueError, match="delay_samples=1: its chambers' models have no transport delay"):
        SelfTuningController(pneumatic_feedforward=True, delay_samples=1)
    assert SelfTuningController(pneumatic_feedforward=True).preview_samples == 4  # its own gate, no hold
    with pytest.raises(ValueError, match="pneumatic_position_gain must be in"):
        SelfTuningController(move_hold_accel_mm_s2=1000.0, pneumatic_feedforward=True, pneumatic_position_gain=2.0)
    with pytest.raises(ValueError, match="not with preview=False"):
        SelfTuningController(move_hold_accel_mm_s2=1000.0, preview=False)
    c = SelfTuningController(move_hold_accel_mm_s2=1000.0, pneumatic_feedforward=True)
    assert c.preview_samples == 4
    with pytest.raises(ValueError, match="Python only"):
        pack_config(c.config)
    pack_config(SelfTuningController().config)  # off by default: the C core's settings as before


def _move_run(**kw: float | bool) -> tuple[SelfTuningController, list[float]]:
    """A linear plant of eq. (11) with chambers that follow u' in a sample, a fast previewed move after 2 s."""
    c = SelfTuningController(sample_time_s=TS, limits_kpa=(-400.0, 400.0), **kw)  # type: ignore[arg-type]
    a1, b2, bal = -0.75, 0.059, 150.0
    y = [10.0, 10.0]
    u = [bal, bal]
    ref = [10.0 if k < 55 else min(10.0 + 0.5 * (k - 55) ** 2 * 2.7, 15.0) for k in range(120)]
    pe = bal
    for k in range(len(ref) - 4):
        y.append(y[-1] + (-a1) * (y[-1] - y[-2]) + b2 * (u[-2] - bal))
        c.observe(Measurement(k * TS, y[-1], 200.0 + pe / 2, 1.1 * (200.0 - pe / 2), 0.0))
        c.preview(ref[k + 1 : k + 1 + c.preview_samples])
        u.append(c.step(ref[k], y[-1]))
        pe = u[-1]
    return c, u


def test_the_hold_skips_updates_through_the_move_and_off_changes_nothing() -> None:
    base, u0 = _move_run()
    held, u1 = _move_run(move_hold_accel_mm_s2=1000.0, move_hold_s=0.2)
    assert held.move_hold is not None and held.move_hold.held > 0
    k = 55 - 3  # before the move is seen ahead the two runs are the same, bit for bit
    assert u0[:k] == u1[:k]
    assert u0 != u1
    off, u2 = _move_run(move_hold_accel_mm_s2=0.0)
    assert u2 == u0 and off.move_hold is None


def test_the_rich_chamber_fit_follows_a_volume_dependent_chamber_the_base_fit_cannot() -> None:
    # a chamber whose flow and compression scale with 1 / V(y) (the chamber law, dp/dt = n / V (R T qm - p dV/dt)),
    # V from 7.5 to 12.5 cm^3 over the moves, and a pilot whose lag carries a set-point change into the next sample
    def true_step(p: float, s: float, s0: float, sm: float, y: float, dy: float, dy0: float) -> float:
        g = 10.0 / (10.0 + 0.254 * y)  # 1 / V relative to the middle (254 mm^2 piston)
        e = s - p
        flow = 0.8 * max(e, 0.0) + 0.55 * min(e, 0.0)
        return p + g * flow + 0.1 * (s - s0) + 0.15 * (s0 - sm) - (p + 101.325) * g * (0.018 * dy + 0.012 * dy0)

    rng = np.random.default_rng(5)
    fits = (_ChamberFit(0.995), _ChamberFit(0.995, rich=True))
    errs: tuple[list[float], list[float]] = ([], [])
    p, s0, sm, y, dy0 = 200.0, 200.0, 200.0, 0.0, 0.0
    for k in range(3000):
        s = 200.0 + rng.normal(0.0, 30.0)
        y_next = float(np.clip(y + rng.normal(0.0, 1.5), -10.0, 10.0))
        dy = y_next - y
        p_next = true_step(p, s, s0, sm, y, dy, dy0)
        for fit, err in zip(fits, errs, strict=True):
            if k >= 2000:  # judged on the last third (each fit updated on every sample)
                err.append(fit.predict(p, s, s0, dy, dy0, y, s0 - sm) - p_next)
            fit.update(fit.regressor(s - p, s - s0, p + 101.325, dy, dy0, y, s0 - sm), p_next - p)
        p, sm, s0, y, dy0 = p_next, s0, s, y_next, dy
    base, rich = (float(np.sqrt(np.mean(np.square(e)))) for e in errs)
    assert rich < 0.2 * base  # the volume's and the pilot's terms: what the base structure lacks
    assert len(fits[1].theta) == 10 and len(fits[0].theta) == 5


def _load_run(du_kpa: float, w_true: tuple[float, ...]) -> PneumaticFeedForward:
    """A rich feed-forward observing 1500 samples of a load that obeys its model with the command-change terms
    (`_AccelFit` rich), the commands within +-`du_kpa` of the balance (their changes within twice that)."""
    ff = PneumaticFeedForward(TS, 1.0, rich_chambers=True)
    bal, peq = 177.0, 200.0
    ff.observe(peq + bal / 2, 1.1 * (peq - bal / 2), 19.0)
    rng = np.random.default_rng(11)
    w0, w1, w2, w3, w4, w5 = w_true
    pe = [bal, bal, bal]
    ys = [19.0, 19.0]
    us = [bal, bal]
    for _ in range(1500):
        u = bal + rng.uniform(-du_kpa, du_kpa)
        ff.applied(u, bal)
        pe_next = u + rng.normal(0.0, 2.0)  # the chambers near the set-points (their fit is not judged here)
        d2 = w0 * (pe[-2] - bal) + w1 * (pe[-1] - bal) + w2 * (pe_next - bal) + w3
        d2 += w4 * (u - us[-1]) + w5 * (us[-1] - us[-2])
        y_next = 2.0 * ys[-1] - ys[-2] + d2
        pm = 0.5 * (pe_next + 2.0 * peq)  # p1, p2 with p1 - p2 / 1.1 = pe_next about Peq
        ff.observe(pm, 1.1 * (pm - pe_next), y_next)
        pe.append(pe_next)
        ys.append(y_next)
        us.append(u)
    return ff


def test_the_rich_load_fit_learns_the_command_changes_but_not_from_the_rest() -> None:
    c = TS * TS * 9.80665e3 / 177.0
    w_true = (0.13 * c, 0.71 * c, 0.19 * c, 0.0, -0.02 * c, -0.04 * c)
    ff = _load_run(40.0, w_true)  # changes of tens of kPa: a move's
    w4, w5 = ff.command_weights()
    assert w4 == pytest.approx(w_true[4], abs=0.1 * abs(w_true[5]))
    assert w5 == pytest.approx(w_true[5], abs=0.1 * abs(w_true[5]))
    np.testing.assert_allclose(ff.weights(177.0)[:3], w_true[:3], rtol=0.05)
    # changes below the gate (at rest they are the answers to the LVDT's noise): those terms learn nothing
    quiet = _load_run(0.45 * RICH_FIT_DU_KPA, w_true)
    assert quiet.command_weights() == (0.0, 0.0)
    assert PneumaticFeedForward(TS, 1.0).command_weights() == (0.0, 0.0)  # the base model has none
