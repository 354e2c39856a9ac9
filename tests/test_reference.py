"""Reference specs: parse, evaluate, reject."""

import pytest

from pneutune.reference import parse_reference


def test_step_and_sine():
    s = parse_reference("step:10")
    assert s(0.5) == 0.0 and s(1.0) == 10.0
    w = parse_reference("sine:8@0.2")
    assert w(1.25) == pytest.approx(8.0)
    q = parse_reference("square:5@0.5")
    assert q(1.5) == 5.0 and q(2.5) == -5.0
    assert parse_reference(w.spec()) == w


@pytest.mark.parametrize("bad", ["ramp:3", "step", "sine:8", "sine:x@1", "step:1@2", "sine:1@-2", "sine:nan@1"])
def test_bad_specs_name_the_problem(bad):
    with pytest.raises(ValueError, match="reference"):
        parse_reference(bad)


# --- motion profiles (issue 21) ------------------------------------------------------------------

import math  # noqa: E402

import numpy as np  # noqa: E402
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from pneutune.reference import (  # noqa: E402
    STEP_DELAY_S,
    MotionProfile,
    Trajectory,
    TrapezoidalMove,
    check_reference,
    reference_span_mm,
)


def _derivatives(move: TrapezoidalMove, n: int = 40001):
    """Velocity, acceleration and jerk of a move by central differences on a fine grid."""
    t = np.linspace(move.start_s - 0.01, move.end_s + 0.01, n)
    dt = t[1] - t[0]
    p = np.array([move(x) for x in t])
    v = np.gradient(p, dt)
    a = np.gradient(v, dt)
    return t, p, v, a


def test_trapezoidal_move_closed_form():
    m = parse_reference("move:10@100,2000")
    assert isinstance(m, TrapezoidalMove) and m.start_s == STEP_DELAY_S
    # h = 10 mm >= v^2/a = 5 mm: Ta = v/a = 0.05 s, T = h/v + v/a = 0.15 s (B&M Sec. 3.2)
    assert m.duration_s == pytest.approx(0.15)
    assert m(STEP_DELAY_S) == 0.0 and m(m.end_s) == pytest.approx(10.0)
    assert m(STEP_DELAY_S + 0.05) == pytest.approx(0.5 * 2000 * 0.05**2)  # end of the acceleration
    assert m(STEP_DELAY_S + 0.075) == pytest.approx(5.0)  # symmetric: half way at half time
    # evaluated ahead, beyond the end: holds the target exactly (a previewing controller calls r(t + k Ts))
    assert m(m.end_s + 1e6) == 10.0 and m(-5.0) == 0.0
    # triangular: 2 mm at the same limits never reaches 100 mm/s; T = 2 sqrt(h/a)
    tri = parse_reference("move:-2@100,2000")
    assert tri.duration_s == pytest.approx(2 * math.sqrt(2 / 2000))
    _, _, v, _ = _derivatives(tri)
    assert np.max(np.abs(v)) == pytest.approx(math.sqrt(2 * 2000), rel=1e-3)
    assert parse_reference(m.spec()) == m


@pytest.mark.parametrize(
    "spec",
    [
        "move:20@100,2000,50000",  # reaches V and A
        "move:10@100,2000,20000",  # reaches A, not V
        "move:0.2@100,2000,50000",  # jerk phases only
        "move:-15@50,5000,40000",  # V reached without A (v j < a^2)
    ],
)
def test_s_curve_respects_every_limit(spec):
    m = parse_reference(spec)
    assert m.jerk_mm_s3 is not None
    t, p, v, a = _derivatives(m)
    assert p[-1] == m.distance_mm and m(m.end_s) == pytest.approx(m.distance_mm, abs=1e-9)
    assert np.max(np.abs(v)) <= m.velocity_mm_s * (1 + 1e-3)
    assert np.max(np.abs(a)) <= m.accel_mm_s2 * (1 + 2e-2)
    dt = t[1] - t[0]
    jerk = np.diff(a) / dt
    # the jerk is bounded inside the segments (its steps at the segment joins are the S-curve's)
    assert np.median(np.abs(jerk)) <= m.jerk_mm_s3 * 1.01
    # monotonic, continuous velocity (no jump between grid points beyond a * dt)
    assert np.all(np.sign(m.distance_mm) * np.diff(p) >= -1e-12)
    assert np.max(np.abs(np.diff(v))) <= 1.05 * m.accel_mm_s2 * dt + 1e-9
    # the S-curve is slower than the trapezoid at the same V, A
    assert m.duration_s >= TrapezoidalMove(m.distance_mm, m.velocity_mm_s, m.accel_mm_s2).duration_s


@settings(max_examples=60, deadline=None)
@given(
    st.floats(-30, 30).filter(lambda d: abs(d) > 1e-3),
    st.floats(1, 1000),
    st.floats(10, 1e5),
    st.one_of(st.none(), st.floats(100, 1e7)),
)
def test_any_move_ends_on_target_within_limits(d, v, a, j):
    m = TrapezoidalMove(d, v, a, j, start_s=0.0)
    t = np.linspace(0, m.duration_s, 2001)
    p = np.array([m(x) for x in t])
    assert p[-1] == pytest.approx(d, rel=1e-9, abs=1e-9) and m(m.duration_s * 2 + 1) == d
    assert np.all(np.sign(d) * np.diff(p) >= -1e-9 * max(1, abs(d)))
    dt = t[1] - t[0]
    assert np.max(np.abs(np.diff(p))) / dt <= v * (1 + 1e-6)


def test_moves_sequence_with_dwell():
    p = parse_reference("moves:+10,-4,-6@100,2000/0.5")
    assert isinstance(p, MotionProfile) and p.targets_mm() == [10.0, 6.0, 0.0]
    m = p.moves[0]
    assert p(STEP_DELAY_S + m.duration_s + 0.25) == pytest.approx(10.0)  # dwelling on the first target
    t2 = STEP_DELAY_S + m.duration_s + 0.5  # the second move starts after the dwell
    assert p(t2) == pytest.approx(10.0) and p(t2 + 0.01) < 10.0
    assert p(p.end_s) == pytest.approx(0.0) and p(p.end_s + 100) == 0.0
    assert reference_span_mm(p) == (0.0, 10.0)
    assert parse_reference(p.spec()) == p
    # default dwell: STEP_DELAY_S
    assert parse_reference("moves:5,-5@100,2000").dwell_s == STEP_DELAY_S


def test_trajectory_from_csv(tmp_path):
    f = tmp_path / "traj.csv"
    f.write_text("# a ramp and back\ntime_s,position_mm\n0,0\n1,0\n2,5\n3,5\n4,-2\n")
    tr = parse_reference(f"csv:{f}")
    assert isinstance(tr, Trajectory) and tr.spec() == f"csv:{f}"
    assert tr(1.5) == pytest.approx(2.5) and tr(0.5) == 0.0 and tr(3.5) == pytest.approx(1.5)
    assert tr(100.0) == -2.0 and tr(tr.end_s + 1e-3) == -2.0  # holds the last point ahead of the end
    assert reference_span_mm(tr) == (-2.0, 5.0)
    # no header
    g = tmp_path / "bare.csv"
    g.write_text("0,0\n0.5,1\n")
    assert parse_reference(f"csv:{g}")(0.25) == pytest.approx(0.5)


def test_profiles_checked_against_the_stroke(tmp_path):
    kw = dict(stroke_mm=38.0, sample_time_s=0.0365, start_mm=19.0)
    assert check_reference(parse_reference("move:18@100,2000"), **kw)
    assert check_reference(parse_reference("moves:+18,-36@100,2000"), **kw)
    for bad in ("move:18.5@100,2000", "moves:+10,+10@100,2000", "moves:-10,-9,+30@100,2000,1e5"):
        with pytest.raises(ValueError, match="--reference .* outside the stroke"):
            check_reference(parse_reference(bad), **kw)
    f = tmp_path / "t.csv"
    f.write_text("0,0\n1,25\n")
    with pytest.raises(ValueError, match="--reference csv:.*outside the stroke"):
        check_reference(parse_reference(f"csv:{f}"), **kw)
    # unknown start (hardware): the span must fit
    with pytest.raises(ValueError, match="spans 40 mm"):
        check_reference(parse_reference("moves:+20,-40@100,2000"), stroke_mm=38.0, sample_time_s=0.0365)


def test_a_move_past_any_stroke_is_refused_not_overflowed():
    # 1e103 mm once overflowed the segment table (an OverflowError, not the one-line ValueError of a bad spec)
    with pytest.raises(ValueError, match=r"the distance D must be a number != 0 within"):
        parse_reference("move:10e102@1,1")


def test_values_evaluate_step_and_square_bit_for_bit():
    # Reference.values (the C loop's reference, issue 27) equals __call__ at every time, on the edges too
    import numpy as np

    from pneutune.reference import Reference

    ts = 0.0365
    t = np.concatenate([np.arange(3000) * ts, np.arange(3000) * 0.02 + 2 * 0.02, [1.0, 3.0, 5.0, 0.999999999, 7.0]])
    for ref in (
        Reference("step", 10.0),
        Reference("step", -3.5),
        Reference("square", 5.0, 0.25),
        Reference("square", 15.0, 0.5),
        Reference("square", 2.5, 0.3),
    ):
        got = ref.values(t)
        want = np.array([ref(float(x)) for x in t])
        assert np.array_equal(got, want), ref
    assert Reference("sine", 8.0, 0.2).values(t) is None  # evaluated point by point


@pytest.mark.parametrize(
    "spec", ["moves:1@1,2.3619334212217133e-269/0", "move:10@1e-300,2000", "move:5@100,2000,1e-290"]
)
def test_a_move_that_would_last_past_the_bound_is_refused_in_one_line(spec):
    """Limits so small that the move would last beyond `MAX_MOVE_S` (the fuzzer's acceleration 2.4e-269 mm/s^2
    overflowed the segment table): one ValueError naming the duration, not an OverflowError."""
    from pneutune.reference import MAX_MOVE_S

    with pytest.raises(ValueError, match=r"the move would last .* s, more than|too far apart") as err:
        parse_reference(spec)
    assert "\n" not in str(err.value)
    assert f"{MAX_MOVE_S:g} s" in str(err.value) or "overflow" in str(err.value)
