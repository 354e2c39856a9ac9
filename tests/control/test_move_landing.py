"""Issue 21's predictive landing (`pneutune.control.move_landing`): the model over the horizon, the Gauss-Newton
solution, the settings, and on the nominal Airpel twin the landing of trapezoidal moves; opt-in, Python only."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pneutune.control import SelfTuningController
from pneutune.control.move_feedforward import PneumaticFeedForward, _AccelFit
from pneutune.control.move_landing import TAIL_SAMPLES, PredictiveLanding
from pneutune.embedded import pack_config

TS = 0.0365
BAL = 177.0
PEQ = 200.0
AIDS = dict(move_hold_accel_mm_s2=1000.0, pneumatic_feedforward=True, pneumatic_position_gain=1.0)
#: the landing's state filter and asymmetric cost as docs/control.md measures them
STATE_SETTINGS = dict(
    move_landing_position_gain=0.9,
    move_landing_velocity_gain=0.3,
    move_landing_rest_pressure_gain=0.25,
    move_landing_overshoot_weight=16.0,
)


def _fitted(theta1: tuple[float, ...], theta2: tuple[float, ...], w: tuple[float, ...]) -> PneumaticFeedForward:
    """A feed-forward whose models are set (as if fitted) and whose state is the load at rest at 19 mm under the
    balance, the regulators at their set-points."""
    ff = PneumaticFeedForward(TS, 1.0)
    p1, p2 = PEQ + BAL / 2, 1.1 * (PEQ - BAL / 2)
    ff.observe(p1, p2, 19.0)
    ff.fits[0].theta = np.array(theta1)
    ff.fits[1].theta = np.array(theta2)
    ff.accel = _AccelFit(TS * TS * 9.80665e3 / BAL, 0.995)
    ff.accel.theta = np.array(w)
    for f in (*ff.fits, ff.accel):
        f.n = 100
    for _ in range(2):  # two samples at rest: the histories filled
        ff.applied(BAL, BAL)
        ff.observe(p1, p2, 19.0)
    return ff


def _model_step(ff: PneumaticFeedForward, state: dict, u: float) -> None:
    """One sample of the two models (module docstring of move_feedforward) by fixed-point iteration on dy, the
    landing's closed form being what is checked against it."""
    s1, s2 = ff.setpoints(u)
    q1, q2 = state["s"]
    w0, w1, w2, w3 = ff.accel.theta  # type: ignore[union-attr]
    dy0 = state["y"][1] - state["y"][0]
    dy = dy0
    for _ in range(200):
        p1 = ff.fits[0].predict(state["p"][0], s1, q1, dy, dy0)
        p2 = ff.fits[1].predict(state["p"][1], s2, q2, -dy, -dy0)
        pe = p1 - p2 / 1.1
        pe_m, pe_0 = state["pe"]
        dy = dy0 + w0 * (pe_m - BAL) + w1 * (pe_0 - BAL) + w2 * (pe - BAL) + w3
    state["p"] = (p1, p2)
    state["pe"] = (state["pe"][1], pe)
    state["y"] = (state["y"][1], state["y"][1] + dy)
    state["s"] = (s1, s2)


THETA1 = (0.75, 0.6, 0.1, 0.004, 0.003)
THETA2 = (0.7, 0.55, 0.05, 0.004, 0.003)
C = TS * TS * 9.80665e3 / BAL
W = (0.13 * C, 0.71 * C, 0.19 * C, 0.0)


def test_the_prediction_is_the_two_models_solved_together() -> None:
    ff = _fitted(THETA1, THETA2, W)
    land = PredictiveLanding(ff, 4, (-400.0, 400.0), TS, 3000.0)
    assert land.horizon == 4 + TAIL_SAMPLES
    us = np.array([BAL + 30.0, BAL - 20.0, BAL + 5.0, BAL])
    ys = land.predict(us, BAL)
    state = dict(p=(ff.p1, ff.p2), pe=ff.pe_hist[1:], y=ff.y_hist[1:], s=ff._s_prev)
    for k in range(land.horizon):
        _model_step(ff, state, float(us[min(k, 3)]))
        assert ys[k] == pytest.approx(state["y"][1], abs=1e-9)
    assert ys[0] > 19.0  # the push acts within the sample (the load's w2)
    at_rest = land.predict(np.full(4, BAL), BAL)  # the balance at the set-points holds the load
    np.testing.assert_allclose(at_rest, 19.0, atol=1e-9)


THETA1_RICH = (*THETA1, -0.02, -0.015, -1e-4, -8e-5, 0.12)  # the volume's terms and the pilot's lag
THETA2_RICH = (*THETA2, -0.02, -0.015, -1e-4, -8e-5, 0.1)
W_RICH = (*W, -0.02 * C, -0.04 * C)  # the command's changes


def test_the_rich_models_prediction_is_the_two_models_solved_together() -> None:
    ff = PneumaticFeedForward(TS, 1.0, rich_chambers=True)
    p1, p2 = PEQ + BAL / 2, 1.1 * (PEQ - BAL / 2)
    ff.observe(p1, p2, 19.0)
    for u in (BAL + 12.0, BAL):  # the last two commands differ: the pilot's lag and du(t-1) start nonzero
        ff.applied(u, BAL)
        ff.observe(p1, p2, 19.0)
    ff.fits[0].theta = np.array(THETA1_RICH)  # the models set (as if fitted) after those samples
    ff.fits[1].theta = np.array(THETA2_RICH)
    ff.accel = _AccelFit(C, 0.995, rich=True)
    ff.accel.theta = np.array(W_RICH)
    for f in (*ff.fits, ff.accel):
        f.n = 100
    land = PredictiveLanding(ff, 4, (-400.0, 400.0), TS, 3000.0)
    us = np.array([BAL + 30.0, BAL - 20.0, BAL + 5.0, BAL])
    ys = land.predict(us, BAL)
    # the models stepped one sample at a time, dy by fixed-point iteration (the landing solves it in closed form)
    p = [ff.p1, ff.p2]
    pe = list(ff.pe_hist[1:])
    y = [19.0, 19.0]
    s_hist = [ff.setpoints(BAL + 12.0), ff.setpoints(BAL)]
    u_hist = [BAL + 12.0, BAL]
    w0, w1, w2, w3, w4, w5 = W_RICH
    for k in range(land.horizon):
        u = float(us[min(k, 3)])
        s = ff.setpoints(u)
        dy0, yv = y[1] - y[0], y[1] - 19.0
        lag = [s_hist[1][i] - s_hist[0][i] for i in range(2)]
        dy = dy0
        for _ in range(200):
            q1 = ff.fits[0].predict(p[0], s[0], s_hist[1][0], dy, dy0, yv, lag[0])
            q2 = ff.fits[1].predict(p[1], s[1], s_hist[1][1], -dy, -dy0, -yv, lag[1])
            pe_next = q1 - q2 / 1.1
            d2 = w0 * (pe[0] - BAL) + w1 * (pe[1] - BAL) + w2 * (pe_next - BAL) + w3
            d2 += w4 * (u - u_hist[1]) + w5 * (u_hist[1] - u_hist[0])
            dy = dy0 + d2
        p, pe, y = [q1, q2], [pe[1], pe_next], [y[1], y[1] + dy]
        s_hist, u_hist = [s_hist[1], s], [u_hist[1], u]
        assert ys[k] == pytest.approx(y[1], abs=1e-9)
    base = PredictiveLanding(_fitted(THETA1, THETA2, W), 4, (-400.0, 400.0), TS, 3000.0).predict(us, BAL)
    assert np.max(np.abs(ys - base)) > 0.01  # the rich terms act (mm)


def test_the_solution_follows_the_profile_and_ends_at_rest() -> None:
    ff = _fitted(THETA1, THETA2, W)
    land = PredictiveLanding(ff, 6, (-400.0, 400.0), TS, 3000.0)
    ref = 19.0 + np.array([0.0, 0.05, 0.2, 0.4, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5])
    us = land.solve(ref, np.full(6, BAL), BAL, BAL)
    ys = land.predict(us, BAL)
    assert np.max(np.abs(ys - ref)) < 0.03  # about the move-complete band over the whole horizon (optimum 0.022)
    cost = float(np.sum(land._residuals(us, ref, BAL, BAL) ** 2))
    monkey = pytest.MonkeyPatch()
    monkey.setattr("pneutune.control.move_landing.GN_STEPS", 30)
    try:  # the few steps taken on line are as good as many (the model is piecewise linear: nearly quadratic)
        best = land.solve(ref, np.full(6, BAL), BAL, BAL)
    finally:
        monkey.undo()
    assert cost <= 1.01 * float(np.sum(land._residuals(best, ref, BAL, BAL) ** 2))
    assert abs(ys[-1] - ys[-2]) < 0.01  # nearly at rest at its end (mm per sample; the move's peak 0.1)
    assert np.max(np.abs(land.predict(np.full(6, BAL), BAL) - ref)) > 0.4  # the balance alone would not move


def test_the_settings_are_checked_and_python_only() -> None:
    with pytest.raises(ValueError, match="needs pneumatic_feedforward=True"):
        SelfTuningController(move_landing_samples=6)
    for bad in (-1, 17, 2.5, True):
        with pytest.raises(ValueError, match="move_landing_samples must be an integer in"):
            SelfTuningController(move_landing_samples=bad, **AIDS)  # type: ignore[arg-type]
    c = SelfTuningController(move_landing_samples=8, **AIDS)  # type: ignore[arg-type]
    assert c.landing is not None and c.preview_samples == 8 + TAIL_SAMPLES
    with pytest.raises(ValueError, match="Python only"):
        pack_config(c.config)
    assert SelfTuningController().landing is None


def _run(duration_s: float, reference: object, **kw: object) -> tuple[SelfTuningController, object]:
    from pneutune.control import ValveMap
    from pneutune.experiments.runs import simulate_run
    from pneutune.rig import AIRPEL

    vm = ValveMap.for_rig(AIRPEL, choked=False)
    c = SelfTuningController(sample_time_s=AIRPEL.sample_time, limits_kpa=vm.limits_kpa, **kw)  # type: ignore[arg-type]
    return c, simulate_run(AIRPEL, c, vm, reference, duration_s, seed=0)


def test_on_the_twin_it_lands_the_trapezoids_and_leaves_steps_alone() -> None:
    from pneutune.metrics import move_results
    from pneutune.reference import MotionProfile, TrapezoidalMove

    moves = tuple(TrapezoidalMove(d, 100.0, 2000.0) for d in [-5.0] + [10.0, -10.0] * 3)
    profile = MotionProfile(moves, dwell_s=1.5)
    c, tr = _run(12.0, profile, move_landing_samples=8, **AIDS)
    base_c, base = _run(12.0, profile, **AIDS)
    assert c.landing is not None and c.landing.samples_held > 100
    late = [r for r in move_results(tr) if r.move.t_start_s > 5.0]
    late0 = [r for r in move_results(base) if r.move.t_start_s > 5.0]
    assert len(late) == len(late0) == 4
    # the landing against the feed-forward's dead-beat alone, same seed (measured 0.05-0.10 against 0.08-0.14 mm;
    # before fine positioning needed a seal known to enter, a free-load throw of 9 mm hid in the latter)
    worst, worst0 = max(r.overshoot_mm for r in late), max(r.overshoot_mm for r in late0)
    assert worst < 0.15 and worst < 0.8 * worst0
    assert max(r.error_max_mm for r in late) < 0.25
    # a square of steps: no window, so the landing never acts, and the run is the feed-forward's bit for bit
    from pneutune.reference import Reference

    sq = Reference("square", 5.0, 0.25)
    c2, tr2 = _run(6.0, sq, move_landing_samples=8, **AIDS)
    _, tr3 = _run(6.0, sq, **AIDS)
    assert c2.landing is not None and c2.landing.samples_held == 0
    assert np.array_equal(tr2.data["u_prime_kpa"], tr3.data["u_prime_kpa"])
    c4, tr4 = _run(6.0, sq, move_landing_samples=8, **STATE_SETTINGS, **AIDS)  # its state filter and cost: the same
    assert c4.landing is not None and c4.landing.samples_held == 0
    assert np.array_equal(tr4.data["u_prime_kpa"], tr3.data["u_prime_kpa"])
    assert not math.isnan(float(np.sum(tr2.data["u_prime_kpa"])))


def _plant_run(learn_gain: float, bias_mm: float) -> tuple[PredictiveLanding, list[float]]:
    """The landing on a plant that is its own model (fits frozen) but for a position error `bias_mm` on the two
    samples after an upward move's arrival (the braking the model gets wrong): 0.5 mm up and down, five times;
    the worst |y - r| of each upward landing (12 samples from the arrival)."""
    ff = _fitted(THETA1, THETA2, W)
    for f in (*ff.fits, ff.accel):
        f.update = lambda phi, target: None  # type: ignore[method-assign,union-attr]
    land = PredictiveLanding(ff, 6, (-400.0, 400.0), TS, 3000.0, learn_gain)
    shape = [0.05, 0.2, 0.4]
    refs: list[float] = []
    for _ in range(5):
        refs += [19.0] * 20 + [19.0 + x for x in shape] + [19.5] * 20 + [19.5 - x for x in shape]
    refs += [19.0] * 30
    state = dict(p=(ff.p1, ff.p2), pe=ff.pe_hist[1:], y=ff.y_hist[1:], s=ff._s_prev)
    u_last, worst, arrival = BAL, [], -100
    for k in range(len(refs) - land.horizon - 1):
        window = any(x != refs[k] for x in refs[k : k + 5])
        u = land.command(refs[k], refs[k + 1 : k + 1 + land.horizon], BAL, u_last, state["y"][1], window)
        u = BAL if math.isnan(u) else u
        _model_step(ff, state, u)  # y(k + 1)
        if refs[k + 1] == 19.5 and refs[k] < 19.5:
            arrival = k + 1
            worst.append(0.0)
        if k + 1 - arrival in (0, 1):
            state["y"] = (state["y"][0], state["y"][1] + bias_mm)
        if 0 <= k + 1 - arrival < 12:
            worst[-1] = max(worst[-1], abs(state["y"][1] - 19.5))
        ff.applied(u, BAL)
        ff.observe(state["p"][0], state["p"][1], state["y"][1])
        u_last = u
    return land, worst


def test_learning_across_moves_corrects_a_repeated_landing_error() -> None:
    land, worst = _plant_run(0.0, 0.0)
    assert len(worst) == 5 and max(worst) < 0.02  # the plant its own model: it lands in the band
    assert land.samples_held > 200 and land.landings == 0  # it held the rests, never handed back
    off, w_off = _plant_run(0.0, 0.03)
    on, w_on = _plant_run(0.5, 0.03)
    assert min(w_off) > 0.03  # unlearnt, every landing misses by the plant's error
    assert w_on[0] == pytest.approx(w_off[0], abs=1e-12)  # the first move: nothing learnt yet
    assert w_on[-1] < 0.5 * w_off[-1]  # the fifth: the correction learnt from the four before
    assert not off.learnt and set(on.learnt) == {0.5, -0.5}  # one correction per move (its signed size)


def test_a_step_hands_back_to_the_law_at_rest() -> None:
    ff = _fitted(THETA1, THETA2, W)
    land = PredictiveLanding(ff, 6, (-400.0, 400.0), TS, 3000.0)
    h = land.horizon
    assert math.isnan(land.command(19.0, [19.0] * h, BAL, BAL, 19.0, False))  # no window: not its to act
    assert not land.active
    u = land.command(19.0, [19.0] * (h - 2) + [19.05, 19.1], BAL, BAL, 19.0, True)  # a move's window opens
    assert land.active and math.isfinite(u)
    for _ in range(3):  # back at rest: it holds (the plant does not move here: the state as measured)
        u = land.command(19.0, [19.0] * h, BAL, u, 19.0, False)
        assert math.isfinite(u)
    held = list(land._rest_us)
    assert math.isnan(land.command(19.0, [19.0] + [24.0] * (h - 1), BAL, u, 19.0, False))  # a step ahead
    assert land.handed_back and not land.active
    assert land.rest_command == pytest.approx(float(np.mean(held)))


def test_the_state_filter_and_cost_settings_are_checked_and_python_only() -> None:
    for name, bad in (
        ("move_landing_position_gain", 0.0),
        ("move_landing_velocity_gain", 1.5),
        ("move_landing_rest_pressure_gain", -0.1),
        ("move_landing_overshoot_weight", 0.5),
        ("move_landing_velocity_gain", math.nan),
    ):
        with pytest.raises(ValueError, match=name):
            SelfTuningController(move_landing_samples=8, **{name: bad}, **AIDS)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="move_landing_rest_pressure_gain=0.25 needs move_landing_samples > 0"):
        SelfTuningController(move_landing_rest_pressure_gain=0.25, **AIDS)  # type: ignore[arg-type]
    c = SelfTuningController(move_landing_samples=8, move_landing_overshoot_weight=16.0, **AIDS)  # type: ignore[arg-type]
    assert c.landing is not None and c.landing.overshoot_weight == 16.0
    with pytest.raises(ValueError, match="move_landing_overshoot_weight is Python only"):
        pack_config(c.config)
    pack_config(SelfTuningController().config)  # the defaults pack as before


def test_the_velocity_gain_splits_the_innovation() -> None:
    """The alpha-beta filter: an innovation e moves the position by a e and the velocity by b e (y(t-1) by (a - b) e);
    a = b is the filter before the setting."""
    out = []
    for a, b in ((0.5, 0.5), (0.9, 0.3)):
        ff = _fitted(THETA1, THETA2, W)
        land = PredictiveLanding(ff, 6, (-400.0, 400.0), TS, 3000.0, position_gain=a, velocity_gain=b)
        h = land.horizon
        u = land.command(19.0, [19.0] * (h - 2) + [19.05, 19.1], BAL, BAL, 19.0, True)  # the window opens
        pred = float(cast_array(land.predicted)[0])
        land.command(19.0, [19.0] * (h - 3) + [19.05, 19.1, 19.2], BAL, u, pred + 0.01, True)  # e = 0.01 mm
        assert land._yf is not None
        out.append(land._yf)
        assert land._yf[1] == pytest.approx(pred + a * 0.01, abs=1e-12)
        assert land._yf[1] - land._yf[0] == pytest.approx(pred - 19.0 + b * 0.01, abs=1e-12)
    assert out[0] != out[1]


def cast_array(x: object) -> np.ndarray:
    assert isinstance(x, np.ndarray)
    return x


def _noisy_hold(rest_pressure_gain: float) -> tuple[float, float]:
    """The landing holding a load at rest on a plant that is its own model (fits frozen), the pressures read with
    the Airpel's transducer noise (0.1 kPa std): the spread (std) of its commands and of the true position."""
    ff = _fitted(THETA1, THETA2, W)
    for f in (*ff.fits, ff.accel):
        f.update = lambda phi, target: None  # type: ignore[method-assign,union-attr]
    land = PredictiveLanding(ff, 6, (-400.0, 400.0), TS, 3000.0, rest_pressure_gain=rest_pressure_gain)
    rng = np.random.default_rng(7)
    h = land.horizon
    refs = [19.0] * 3 + [19.05, 19.2, 19.4, 19.5] + [19.5] * 150
    state = dict(p=(ff.p1, ff.p2), pe=ff.pe_hist[1:], y=ff.y_hist[1:], s=ff._s_prev)
    us, ys, u_last = [], [], BAL
    for k in range(len(refs) - h - 1):
        window = any(x != refs[k] for x in refs[k : k + 5])
        u = land.command(refs[k], refs[k + 1 : k + 1 + h], BAL, u_last, state["y"][1], window)
        assert math.isfinite(u)
        _model_step(ff, state, u)
        ff.applied(u, BAL)
        noise = rng.normal(0.0, 0.1, 2)
        ff.observe(state["p"][0] + noise[0], state["p"][1] + noise[1], state["y"][1])
        u_last = u
        if k > 40:  # at rest
            us.append(u)
            ys.append(state["y"][1])
    return float(np.std(us)), float(np.std(ys))


def test_filtering_the_pressures_at_rest_quiets_the_hold() -> None:
    u_raw, y_raw = _noisy_hold(1.0)
    u_f, y_f = _noisy_hold(0.25)
    assert u_raw > 0.1  # the measured pressures' noise moves the hold's command (kPa)
    assert u_f < 0.6 * u_raw and y_f < 0.8 * y_raw


def test_the_overshoot_weight_lands_short_rather_than_past() -> None:
    ref = 19.0 + np.array([0.05, 0.2, 0.4, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5])
    past = []
    for weight in (1.0, 16.0):
        ff = _fitted(THETA1, THETA2, W)
        land = PredictiveLanding(ff, 6, (-400.0, 400.0), TS, 3000.0, overshoot_weight=weight)
        land._phase, land._key = -4, 0.5  # an upward move of 0.5 mm in sight (as `_track_phase` sets them)
        us = land.solve(ref, np.full(6, BAL + 40.0), BAL, BAL)  # from a push too strong: the optimum is near a kink
        past.append(float(np.max(land.predict(us, BAL) - 19.5)))
    assert past[0] > 5e-4  # symmetric: the plan goes past the target (measured 0.0012 mm)
    assert past[1] < 0.7 * past[0]  # weighted: less far past (measured 0.0006 mm)
