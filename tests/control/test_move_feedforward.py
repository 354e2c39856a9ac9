"""Issue 21's trapezoid aids (`pneutune.control.move_feedforward`): the estimator's hold through a fast previewed
move and the feed-forward from the pneumatics; opt-in, Python only."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pneutune.control import SelfTuningController
from pneutune.control.move_feedforward import MoveHold, PneumaticFeedForward, _ChamberFit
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
