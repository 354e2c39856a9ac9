"""Issue 22: fine positioning at rest, the self-tuner's mode (`SelfTuningController(fine_positioning=True)`,
`pneutune.control.fine_positioning`).

Its settings' checks, the traces the experimental wrapper gave before the mode moved into the self-tuner (recorded
in tests/control/data/fine_wrapper_traces.npz, bit for bit), the pulse heights' adaptation on hand-made moves, and
what it does on the
twins against the self-tuner without it (the default before it became the default; ``fine_positioning=False``
gives that one's recorded traces bit for bit) on the same seeds: the lip seal's steady error (measured
0.012-0.027 mm median on +-2.5 and +-5 mm squares, seeds 0-4, against 0.17-0.99 mm), the +-5 mm overshoot, and the
Airpel and the sines unchanged bit for bit (the law never takes over there).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from pneutune.control import SelfTuningController, ValveMap
from pneutune.control.fine_positioning import FineLaw, FinePositioningConfig
from pneutune.control.pulse_tracking import log_move_fit
from pneutune.experiments.runs import simulate_run
from pneutune.metrics import _last_quarter, compute_metrics, step_segments
from pneutune.reference import Reference
from pneutune.rig import AIRPEL, LIP_SEAL

DATA = Path(__file__).parent / "data" / "fine_wrapper_traces.npz"
DATA_BEFORE = Path(__file__).parent / "data" / "default_before_fine_traces.npz"


#: The runs of this module were recorded and measured before the estimator's hold on a seal's caution
#: (`SelfTuningConfig.cautious_seal_hold`, tests/control/test_seal_caution_hold.py): off, they stay those runs.
RECORDED = {"cautious_seal_hold": False}


def _str(p, fine: bool = False, **settings):
    vm = ValveMap.for_rig(p, choked=False)
    ctrl = SelfTuningController(
        sample_time_s=p.sample_time, limits_kpa=vm.limits_kpa, fine_positioning=fine, fine_settings=settings, **RECORDED
    )
    return ctrl, vm


def _run(p, fine: bool, ref: Reference, seed: int, **settings):
    ctrl, vm = _str(p, fine, **settings)
    tr = simulate_run(p, ctrl, vm, ref, 30.0, seed=seed)
    return tr, compute_metrics(tr, settle_s=10.0, stroke_mm=p.stroke_mm), ctrl


@pytest.mark.parametrize(
    ("kw", "word"),
    [
        ({"pulse_samples": 0}, "fine_settings.pulse_samples must be >= 1"),
        ({"rest_samples": 1}, "fine_settings.rest_samples must be >= 2"),
        ({"memory": 0}, "fine_settings.memory must be 1..8"),
        ({"band_mm": -0.1}, "fine_settings.band_mm must be >= 0"),
        ({"far_up_kpa": -1.0}, "fine_settings.far_up_kpa must be >= 0"),
        ({"far_up_mm": math.nan}, "fine_settings.far_up_mm must be a finite number"),
        ({"h0_kpa": math.nan}, "fine_settings.h0_kpa must be a finite number"),
        ({"pulse_samples": 1.5}, "fine_settings.pulse_samples must be a whole number"),
        ({"free_evidence": 0.5}, "fine_settings.free_evidence must be a whole number"),
        ({"free_pass_mm": -1.0}, "fine_settings.free_pass_mm must be >= 0"),
        ({"aim": 0.0}, "fine_settings.aim must be > 0"),
        ({"range_mm": 7.0}, r"fine_settings.range_mm must be below exit_mm \(6.0\), got 7.0"),
        ({"range_mm": 3.0, "exit_mm": 3.0}, "fine_settings.range_mm must be below exit_mm"),
        ({"observe_forget": 1.5}, "fine_settings.observe_forget must be in"),
        ({"entry_floor": -1.0}, "fine_settings.entry_floor must be >= 0"),
        ({"ramp_samples": 0.5}, "fine_settings.ramp_samples must be a whole number"),
        ({"ramp_samples": -1}, "fine_settings.ramp_samples must be >= 0"),
        ({"ramp_samples": 2_000_000}, "fine_settings.ramp_samples must be <= 1000000"),
        ({"rise_samples": 1.5}, "fine_settings.rise_samples must be a whole number"),
        ({"rise_samples": -1}, "fine_settings.rise_samples must be >= 0"),
        ({"rise_samples": 2_000_000}, "fine_settings.rise_samples must be <= 1000000"),
        ({"rest_samples": 9}, "fine_settings.rest_samples must be <= 8"),
        ({"climb": 0.5}, r"fine_settings.climb must be in \[1, 4.0\], got 0.5"),
        ({"climb": math.inf}, "fine_settings.climb must be a finite number, got inf"),
        ({"jump_balance": 1.5}, "fine_settings.jump_balance must be <= 1.0, got 1.5"),
        ({"jump_balance": -0.5}, "fine_settings.jump_balance must be >= 0"),
        ({"quiet_mm": -0.05}, "fine_settings.quiet_mm must be >= 0, got -0.05"),
        ({"quiet_sigmas": math.nan}, "fine_settings.quiet_sigmas must be a finite number, got nan"),
        ({"wait_target": 3}, "fine_settings.wait_target must be <= 2, got 3"),
        ({"drift_sigmas": -1.0}, "fine_settings.drift_sigmas must be >= 0, got -1.0"),
        ({"drift_sigmas": math.inf}, "fine_settings.drift_sigmas must be a finite number, got inf"),
        ({"wait_target": 0.5}, "fine_settings.wait_target must be a whole number"),
        ({"no_such": 1.0}, "fine_settings has no field 'no_such'"),
    ],
)
def test_bad_settings_are_refused_in_one_line(kw, word):
    with pytest.raises(ValueError, match=word) as err:
        _str(LIP_SEAL, True, **kw)
    assert "\n" not in str(err.value)


def test_the_switch_and_the_settings_are_checked():
    with pytest.raises(ValueError, match="fine_positioning must be True or False, got 'yes'"):
        SelfTuningController(fine_positioning="yes")
    with pytest.raises(ValueError, match="fine_settings must be a FinePositioningConfig or a dict"):
        SelfTuningController(fine_positioning=True, fine_settings=3)
    ctrl = SelfTuningController(fine_positioning=True, fine_settings=FinePositioningConfig(h0_kpa=20.0))
    assert ctrl.config.fine_settings.h0_kpa == 20.0
    assert SelfTuningController().config.fine_settings == FinePositioningConfig()


def test_on_in_the_default_off_in_the_paper_s_algorithm():
    """On in the default since free evidence kept issue 9's envelope free of hard failures (docs/control.md, "Fine
    positioning at rest"); off in the paper's algorithm and with ``fine_positioning=False``."""
    default = SelfTuningController()
    assert default.config.fine_positioning and default.fine_law is not None and not default.fine_law.fine
    assert default.fine_law.heights_kpa == (FinePositioningConfig.h0_kpa,) * 2
    assert not SelfTuningController.paper().config.fine_positioning and SelfTuningController.paper().fine_law is None
    assert SelfTuningController.paper(fine_positioning=True).fine_law is not None  # still a keyword away
    ctrl, _ = _str(LIP_SEAL)
    assert ctrl.fine_law is None


@pytest.mark.parametrize(("name", "amp", "seed"), [("lip5_s0", 5.0, 0), ("lip15_s1", 15.0, 1)])
def test_off_gives_the_default_before_the_mode_became_it(name, amp, seed):
    """``fine_positioning=False`` is the way back: the commands the default gave before fine positioning became
    the default (recorded with main at 64337e4 on the nominal lip seal, 30 s squares at 0.25 Hz, in
    tests/control/data/default_before_fine_traces.npz), bit for bit; the default now differs on them."""
    want = np.load(DATA_BEFORE)[name]
    off, _, _ = _run(LIP_SEAL, False, Reference("square", amp, 0.25), seed)
    np.testing.assert_array_equal(np.asarray(off.data["u_prime_kpa"], dtype=float), want)
    vm = ValveMap.for_rig(LIP_SEAL, choked=False)
    default = SelfTuningController(sample_time_s=LIP_SEAL.sample_time, limits_kpa=vm.limits_kpa)
    now = simulate_run(LIP_SEAL, default, vm, Reference("square", amp, 0.25), 30.0, seed=seed)
    assert not np.array_equal(np.asarray(now.data["u_prime_kpa"], dtype=float), want)
    assert default.fine_law is not None and default.fine_law.pulses > 0


#: The settings the wrapper's traces were recorded with, since changed (docs/control.md, "Entering from farther").
WRAPPER = {
    "range_mm": 2.5,
    "exit_mm": 3.0,
    "max_up_kpa": 1.0,
    "far_aim": 0.0,
    "range_step": 0.0,
    "entry_floor": 0.0,
    "stop_mm": 0.0,
    "first_move_mm": 0.0,
    "climb": 1.0,  # the raise of the time (issue 22's lip-seal sweep made it climb)
    "quiet_mm": 0.0,  # the quiet test came later (issue 22's ringing)
    "wait_target": 0,  # the entry of the time: it did not wait for the cautious start's slewed target (issue 21)
    "level_step_kpa": 0.0,  # the raise of the time at a level unlearnt that way (issue 22's +-15 mm holds)
}


@pytest.mark.parametrize(
    ("name", "amp", "seed", "settings"),
    [("lip5_s0", 5.0, 0, {}), ("lip25_s2", 2.5, 2, {}), ("lip15_s3_obs", 15.0, 3, {"observe_friction": True})],
)
def test_the_mode_gives_the_wrappers_traces(name, amp, seed, settings):
    """The commands `FinePositioning(SelfTuningController(...))` gave before the law moved into the self-tuner
    (recorded with that wrapper on the nominal lip seal, 30 s squares at 0.25 Hz), bit for bit; with
    ``handback_ends_caution=False`` (the wrapper's cautious start: the hand-back rule of `seal_caution` came later)
    and the entry settings of the time (`WRAPPER`)."""
    want = np.load(DATA)[name]
    vm = ValveMap.for_rig(LIP_SEAL, choked=False)
    ctrl = SelfTuningController(
        sample_time_s=LIP_SEAL.sample_time,
        limits_kpa=vm.limits_kpa,
        fine_positioning=True,
        fine_settings={**WRAPPER, **settings},
        handback_ends_caution=False,
        **RECORDED,
    )
    tr = simulate_run(LIP_SEAL, ctrl, vm, Reference("square", amp, 0.25), 30.0, seed=seed)
    np.testing.assert_array_equal(np.asarray(tr.data["u_prime_kpa"], dtype=float), want)
    assert ctrl.fine_law is not None and ctrl.fine_law.pulses > 0


def test_reset_and_a_gap_go_back_to_tracking():
    tr, _, ctrl = _run(LIP_SEAL, True, Reference("square", 5.0, 0.25), 0)
    law = ctrl.fine_law
    assert law is not None and law.pulses > 0
    ctrl.mark_gap()
    assert not law.fine
    ctrl.reset()
    assert law.pulses == 0 and law.heights_kpa == (FinePositioningConfig.h0_kpa,) * 2


def test_hold_start_takes_the_hold_from_the_balance_measured_at_rest():
    """`hold_start` 1: the bumpless start's balance (p1 - p2 / 1.1 at rest) is the hold, kept through the run's
    entries; vented chambers say nothing (the first entry's estimate, as with 0, the default)."""
    from types import SimpleNamespace

    at_rest = SimpleNamespace(position_mm=40.0, p1_kpa=280.0, p2_kpa=143.0)
    held = 280.0 - 143.0 / 1.1
    on = SelfTuningController(fine_settings={"hold_start": 1})
    on.start(at_rest)
    assert on.fine_law is not None and on.fine_law._bal == pytest.approx(held)
    off = SelfTuningController(fine_settings={"hold_start": 0})
    off.start(at_rest)
    assert off.fine_law is not None and math.isnan(off.fine_law._bal)
    vented = SelfTuningController(fine_settings={"hold_start": 1})
    vented.start(SimpleNamespace(position_mm=0.0, p1_kpa=2.0, p2_kpa=3.0))
    assert vented.fine_law is not None and math.isnan(vented.fine_law._bal)
    with pytest.raises(ValueError, match="fine_settings.hold_start must be <= 2"):
        SelfTuningController(fine_settings={"hold_start": 3})
    # on the twin from its reset (the chambers holding the load): the mode pulses about that hold, not about the
    # estimate at its first entry (the +-15 mm square's first move has moved it ~4 kPa by then)
    vm = ValveMap.for_rig(LIP_SEAL, choked=False)
    runs = {}
    for hs in (0, 1):
        ctrl = SelfTuningController(
            sample_time_s=LIP_SEAL.sample_time, limits_kpa=vm.limits_kpa, fine_settings={"hold_start": hs}, **RECORDED
        )
        simulate_run(LIP_SEAL, ctrl, vm, Reference("square", 15.0, 0.25), 12.0, seed=0)
        assert ctrl.fine_law is not None and ctrl.fine_law.pulses > 0
        runs[hs] = ctrl.fine_law._bal
    start_bal = LIP_SEAL.nominal_balance_kpa  # the twin's reset holds the load at its balance
    assert abs(runs[1] - start_bal) < 0.5 and abs(runs[0] - start_bal) > 2.0


def test_hold_start_2_takes_the_start_s_balance_after_a_gap_and_the_entry_s_without_one():
    """`hold_start` 2 (the default): a gap before the first entry (the runtime's approach holds the estimator through
    its slide) makes the balance the start measured at rest the hold; a gap after the first entry, or none, leaves
    the first entry's estimate (from the twin's reset: the run of `hold_start` 0, bit for bit)."""
    from types import SimpleNamespace

    assert FinePositioningConfig().hold_start == 2
    at_rest = SimpleNamespace(position_mm=40.0, p1_kpa=280.0, p2_kpa=143.0)
    held = 280.0 - 143.0 / 1.1
    ctrl = SelfTuningController()
    ctrl.start(at_rest)
    assert ctrl.fine_law is not None and math.isnan(ctrl.fine_law._bal)  # no gap yet: nothing chosen
    ctrl.mark_gap()
    assert ctrl.fine_law._bal == pytest.approx(held)
    vented = SelfTuningController()
    vented.start(SimpleNamespace(position_mm=0.0, p1_kpa=2.0, p2_kpa=3.0))
    vented.mark_gap()
    assert vented.fine_law is not None and math.isnan(vented.fine_law._bal)  # no balance read: the entry's
    vm = ValveMap.for_rig(LIP_SEAL, choked=False)
    us, bals = {}, {}
    for hs in (0, 2):
        c = SelfTuningController(
            sample_time_s=LIP_SEAL.sample_time, limits_kpa=vm.limits_kpa, fine_settings={"hold_start": hs}
        )
        tr = simulate_run(LIP_SEAL, c, vm, Reference("square", 15.0, 0.25), 12.0, seed=0)
        assert c.fine_law is not None and c.fine_law.pulses > 0
        us[hs], bals[hs] = np.asarray(tr.data["u_prime_kpa"], dtype=float), c.fine_law._bal
        c.mark_gap()  # after the first entry a gap changes nothing
        assert c.fine_law._bal == bals[hs]
    np.testing.assert_array_equal(us[2], us[0])  # no gap before the first entry: the entry's estimate, as 0


def test_hold_start_2_after_the_approach_holds_at_the_start_s_balance():
    """The runtime's approach (here 35 mm -> the +-2.5 mm square about 40 mm, at 10 mm/s, the estimator held through
    the slide): with `hold_start` 0 the first entry's estimate has learnt the breakaway after the slide as its
    first data and lies ~16 kPa above the twin's balance (docs/control.md, "The start a rig leaves"); with 2, the
    default, the hold is the balance the start measured at rest, within 0.5 kPa of the twin's."""
    from pneutune.rig import Rig
    from pneutune.simulation import run_closed_loop

    vm = ValveMap.for_rig(LIP_SEAL, choked=False)
    ref = Reference("square", 2.5, 0.25)
    bals = {}
    for hs in (0, 2):
        rig = Rig(LIP_SEAL, seed=0)
        rig.reset(35.0)
        c = SelfTuningController(
            sample_time_s=LIP_SEAL.sample_time, limits_kpa=vm.limits_kpa, fine_settings={"hold_start": hs}
        )
        run_closed_loop(rig, c, vm, lambda t: 40.0 + ref(t), 12.0, approach_mm_s=10.0)
        assert c.fine_law is not None and c.fine_law.pulses > 0
        bals[hs] = c.fine_law._bal
    assert abs(bals[2] - LIP_SEAL.nominal_balance_kpa) < 0.5
    assert abs(bals[0] - LIP_SEAL.nominal_balance_kpa) > 5.0


def test_heights_grow_without_a_move_then_aim_from_the_moves_seen():
    ctrl, _ = _str(LIP_SEAL, True, h0_kpa=20.0, grow=0.1, step_kpa=0.5, aim=0.5, max_move_mm=1.0)
    fp = ctrl.fine_law
    assert fp is not None
    fp._adapt(1, 0.0, 0.5)  # no move: x 1.1 before the direction has moved
    assert fp.heights_kpa[0] == pytest.approx(22.0)
    fp._adapt(1, 0.1, 0.5)  # a move at 22 kPa
    fp._h[1] = 23.0
    fp._adapt(1, 0.3, 0.5)  # a move at 23 kPa: ln(move) rises by ln 3 per kPa
    slope = math.log(3.0)
    h = fp._height(1, 0.4)  # aims at 0.2 mm: between the two moves seen
    assert h == pytest.approx(23.0 + (math.log(0.2) - (math.log(0.1) + math.log(0.3)) / 2 - 0.5 * slope) / slope)
    assert 22.0 < h < 23.0
    fp._adapt(1, 0.0, 0.5)  # no move once the direction has moved: the next is a step above
    assert fp._height(1, 0.01) >= fp._h[1]
    assert fp.heights_kpa[1] == 20.0  # the other direction untouched


def test_far_off_the_raise_climbs_near_it_stays_a_step():
    """`climb` (2, the default): once the direction has moved `CLIMB_MOVES` (3) times, unmoving pulses far off (aimed
    beyond 2 `max_move_mm`) raise the height by step_kpa, then x climb that each time; near the target, after a
    move, and while the direction has moved fewer times (its heights still being learnt), by step_kpa."""
    from pneutune.control.fine_positioning import CLIMB_MOVES

    # level_step_kpa 0: these moves have no hold level (no entry), which that rule would take as a level unlearnt
    ctrl, _ = _str(LIP_SEAL, True, h0_kpa=40.0, step_kpa=0.5, level_step_kpa=0.0)
    fp = ctrl.fine_law
    assert fp is not None and fp.config.climb == 2.0 and CLIMB_MOVES == 3
    fp._adapt(1, 0.1, 1.0)  # a move at 40 kPa: the direction has moved once
    for _ in range(3):
        h = fp._h[1]
        fp._adapt(1, 0.0, 1.0)
        assert fp._h[1] - h == pytest.approx(0.5)  # one or two moves: not yet
    fp._adapt(1, 0.1, 1.0)
    fp._adapt(1, 0.1, 1.0)  # three moves
    rises = []
    for want in (1.0, 1.0, 1.0, 1.0, 0.3, 1.0):  # far, far, far, far, near (< 0.4 mm), far
        h = fp._h[1]
        fp._adapt(1, 0.0, want)
        rises.append(fp._h[1] - h)
    assert rises == pytest.approx([0.5, 1.0, 2.0, 4.0, 0.5, 1.0])
    fp._adapt(1, 0.2, 1.0)  # a move: the climb starts again
    h = fp._h[1]
    fp._adapt(1, 0.0, 1.0)
    assert fp._h[1] - h == pytest.approx(0.5)
    off, _ = _str(LIP_SEAL, True, h0_kpa=40.0, step_kpa=0.5, climb=1.0, level_step_kpa=0.0)  # climb 1: step_kpa
    law = off.fine_law
    assert law is not None
    for _ in range(3):
        law._adapt(1, 0.1, 1.0)
    for _ in range(4):
        law._adapt(1, 0.0, 1.0)
    assert law._h[1] == pytest.approx(42.0)


def test_the_climb_ends_the_lip_seal_sweep_s_limit_cycle():
    """Run 42 of examples/sweeps/envelope-lipseal.toml (5.1 kg, 431 kPa, friction x1.72, Stribeck 1.4 mm/s, Ts 30
    ms, +-15 mm): its holds land 2.7-4.8 mm short and, at +1 kPa per unmoving pulse from 65-70 kPa, were still
    pulsing 0.4 mm moves in their last quarters (a 0.414 mm limit cycle on every level: a hard failure); with
    ``climb`` 2 (the default) the far pulses find the breakaway within the hold.  The "before" is the law without
    the climb and without ``first_move_mm`` (which alone takes the cycle to ~0.19 mm here).  Both without the far
    pulses' width (`far_wide_samples` 0; with it, the default, this run's wider far pulses finish the landings
    without the climb too, and with it the run ends 0.63 mm off: docs/control.md, "The far pulses' width")."""
    p, ref, seed = _sweep_plant(42)
    out = {}
    for name, kw in (("before", {"climb": 1.0, "first_move_mm": 0.0}), ("now", {})):
        kw = {**kw, "far_wide_samples": 0}
        ctrl, vm = _str(p, True, **kw)
        tr = simulate_run(p, ctrl, vm, ref, 30.0, seed=seed)
        out[name] = compute_metrics(tr, settle_s=10.0, stroke_mm=p.stroke_mm)
    assert out["before"]["limit_cycle_min_level_mm"] > 0.4 > out["now"]["limit_cycle_min_level_mm"]
    assert out["now"]["steady_error_mm"] <= 0.2
    assert max(out["now"]["overshoot_up_pct"], out["now"]["overshoot_down_pct"]) <= 25.0


def _sweep_plant(pid: int):
    """Plant `pid` of examples/sweeps/envelope-lipseal.toml (issue 22's 200-plant lip-seal sweep) and its reference."""
    from pathlib import Path

    from pneutune.reference import parse_reference
    from pneutune.sweep.spec import load_spec, sample_plant

    spec = load_spec(Path(__file__).resolve().parents[2] / "examples" / "sweeps" / "envelope-lipseal.toml")
    plant = sample_plant(spec.data, pid)
    return plant.params(), parse_reference(plant.reference), plant.seed


def test_a_noisy_seal_s_done_hold_is_no_free_evidence():
    """Run 49 of the lip-seal sweep (6.4 kg, friction x0.80, LVDT noise x2.0, Ts 29 ms, +-15 mm): a hold done 0.02 mm
    off by its 4-reading mean (0.039 mm in the twin's truth) read 0.061 mm off 15 samples later with the seal holding
    the load still; the drift test counted from the target (2 `band_mm`) handed back as free evidence and the mode was
    off for the run (median steady error 0.213 mm).  Counted from where the hold was done it stays on."""
    p, ref, seed = _sweep_plant(49)
    ctrl, vm = _str(p, True)
    tr = simulate_run(p, ctrl, vm, ref, 30.0, seed=seed)
    m = compute_metrics(tr, settle_s=10.0, stroke_mm=p.stroke_mm)
    law = ctrl.fine_law
    assert law is not None and law.free_seen == 0
    assert m["steady_error_mm"] <= 0.2


def _pulse_commands(p, amp: float, seed: int, **settings):
    """A 30 s square twin run's u' and, per sample, the mode's (mode, count, hold) after the step."""
    ctrl, vm = _str(p, True, **settings)
    state: list[tuple[int, int, float]] = []
    step = ctrl.step

    def stepped(*a, **k):
        u = step(*a, **k)
        law = ctrl.fine_law
        state.append((law._mode, law._count, law._hold))
        return u

    ctrl.step = stepped  # type: ignore[method-assign]
    tr = simulate_run(p, ctrl, vm, Reference("square", amp, 0.25), 30.0, seed=seed)
    return tr, np.asarray(tr.data["u_prime_kpa"]), state, ctrl


def test_ramped_pulse_edges_keep_the_peak_and_cut_the_ringing():
    """`ramp_samples` n: the pulse's edges in n steps of h/(n+1) (`FineLaw._shape`); on the twin each pulse above
    the hold is (h/2, h, h/2) with ``pulse_samples`` 1 and ``ramp_samples`` 1, and the +-2.5 mm square's ringing
    after the tuning falls below the square pulse's on the same seed while the holds still end in the band."""
    law = _str(LIP_SEAL, True, pulse_samples=2, ramp_samples=2)[0].fine_law
    assert [law._shape(i) for i in range(1, 7)] == [1 / 3, 2 / 3, 1.0, 1.0, 2 / 3, 1 / 3]
    square = _str(LIP_SEAL, True)[0].fine_law
    assert [square._shape(i) for i in (1, 2)] == [1.0, 1.0]
    out = {}
    for ramp in (0, 1):
        tr, u, state, ctrl = _pulse_commands(LIP_SEAL, 2.5, 0, pulse_samples=1, ramp_samples=ramp)
        m = compute_metrics(tr, settle_s=10.0, stroke_mm=LIP_SEAL.stroke_mm)
        out[ramp] = m["ringing_kpa"]
        assert ctrl.fine_law.pulses > 10 and m["steady_error_mm"] <= 0.05
        if ramp:  # each pulse fired (PULSE, count 1): h/2, h, h/2 above the hold (at the balance by then)
            fired = [i for i, (mode, count, _) in enumerate(state) if mode == 2 and count == 1]
            assert len(fired) == ctrl.fine_law.pulses
            whole = [i for i in fired if state[i + 1][0] == 2 and state[i + 2][0] == 1]  # not cut short by a step
            assert len(whole) > 10
            for i in whole:
                off = [u[i + j] - state[i + j][2] for j in range(3)]
                assert off[1] == pytest.approx(2.0 * off[0], rel=1e-9) and off[2] == pytest.approx(off[0], rel=1e-9)
                assert abs(off[1]) > 1.0
    assert out[1] < out[0] - 0.5


def test_a_ramped_rise_with_a_sharp_drop_cuts_the_ringing_and_keeps_the_holds():
    """`rise_samples` n: n more steps on the pulse's rising edge only, the drop to the hold sharp (`FineLaw._shape`;
    the move after the breakaway is set by how fast the force is taken back).  On the twin each whole pulse above
    the hold is (h/2, h, h) and the next sample is the hold again; the +-2.5 mm square's ringing after the tuning
    falls below the square pulse's on the same seed, the holds still within issue 22's 0.05 mm median."""
    law = _str(LIP_SEAL, True, pulse_samples=1, ramp_samples=1, rise_samples=1)[0].fine_law
    assert [law._shape(i) for i in range(1, 5)] == [1 / 3, 2 / 3, 1.0, 0.5]
    out = {}
    for rise in (0, 1):
        tr, u, state, ctrl = _pulse_commands(LIP_SEAL, 2.5, 0, rise_samples=rise)
        m = compute_metrics(tr, settle_s=10.0, stroke_mm=LIP_SEAL.stroke_mm)
        out[rise] = m["ringing_kpa"]
        assert ctrl.fine_law.pulses > 10 and m["steady_error_mm"] <= 0.05
        if rise:
            fired = [i for i, (mode, count, _) in enumerate(state) if mode == 2 and count == 1]
            assert len(fired) == ctrl.fine_law.pulses
            # whole: not cut short by a step
            whole = [i for i in fired if i + 3 < len(state) and state[i + 2][0] == state[i + 3][0] == 1]
            assert len(whole) > 10
            for i in whole:
                off = [u[i + j] - state[i + j][2] for j in range(4)]
                assert off[1] == pytest.approx(2.0 * off[0], rel=1e-9) and off[2] == pytest.approx(off[1], rel=1e-9)
                assert abs(off[1]) > 1.0 and off[3] == 0.0  # the drop: back at the hold in one sample
    assert out[1] < out[0] - 0.2  # with the height bracket (the default) 7.60 -> 7.34 kPa


def test_a_hold_stops_short_when_the_least_pulse_would_overshoot():
    """`stop_mm` (`FineLaw._stop`): within it, the hold is done when the move the fit gives at the lowest height the
    law may fire that way (the least height seen less `max_down_kpa`) exceeds 2 |e|; not beyond it, not in a
    direction without moves, not with `stop_mm` 0 (here 0.15 mm: the far moves' least pulse lands 0.19 mm off)."""
    ctrl, _ = _str(LIP_SEAL, True, stop_mm=0.15)
    fp = ctrl.fine_law
    assert fp is not None
    for h, move in ((48.0, 1.5), (46.0, 1.1), (42.0, 0.5)):  # far pulses down: 0.5-1.5 mm
        fp._h[-1] = h
        fp._adapt(-1, move, 2.0)
    hs, hm, lm, slope = log_move_fit(fp._obs[-1], FinePositioningConfig.slope_per_kpa)
    least = math.exp(lm + slope * (min(hs) - FinePositioningConfig.max_down_kpa - hm))
    assert least == pytest.approx(0.189, abs=0.001)  # slope clipped at 1.5 / 5: exp(ln-mean + 0.3 (40 - 45.3))
    assert fp._stop(-0.99 * least / 2) and not fp._stop(-1.01 * least / 2)
    assert not fp._stop(0.05)  # up: no moves seen
    fp._h[-1] = 41.0
    fp._adapt(-1, 0.01, 0.05)  # a small move seen down: the least pulse moves little, pulse on
    assert not fp._stop(-0.05)
    off, _ = _str(LIP_SEAL, True, stop_mm=0.0)
    assert off.fine_law is not None and not off.fine_law._stop(-1e-6)


def test_the_stop_cuts_the_15mm_holds_pulsing():
    """Nominal lip seal, +-15 mm, seed 7: with `stop_mm` 0.08 (the default) 3 of the 9 judged holds still pulse in
    their last quarter, against 8 of 9 with `stop_mm` 0; no hand-back on free evidence (the done hold's drift
    tolerance is |e| + 2 `band_mm` when stopped short).  (Stick-slip makes single seeds chaotic: seeds 1-3 give
    6-7 against 4-6; the benchmark's ten seeds say more.)  The stop alone, as measured: without the height bracket
    (`bracket_mm` 0; with it, seed 7's holds part at a capped pulse and give 7 against 7) and without the far pulses'
    width (`far_wide_samples` 0; with it, 6 against 6), and without the pulses back's raise at a level unlearnt
    (`level_step_kpa` 0; with it, 6 against 3)."""
    from pneutune.metrics import _last_quarter, step_segments

    noisy = {}
    for stop in (0.0, 0.08):
        tr, _, ctrl = _run(
            LIP_SEAL,
            True,
            Reference("square", 15.0, 0.25),
            7,
            stop_mm=stop,
            bracket_mm=0.0,
            far_wide_samples=0,
            level_step_kpa=0.0,
        )
        u = np.asarray(tr.data["u_prime_kpa"])
        holds = [s for s in step_segments(tr) if s.t_s >= 10.0]
        noisy[stop] = sum(float(np.sqrt(np.mean(np.diff(u[_last_quarter(s)]) ** 2))) > 2.0 for s in holds)
        assert len(holds) == 9 and ctrl.fine_law is not None and ctrl.fine_law.free_seen == 0
    assert noisy == {0.0: 8, 0.08: 3}


@pytest.mark.parametrize("amp", [2.5, 5.0])
def test_lip_seal_steady_error_within_the_issue_goal(amp):
    """Measured (seeds 0-4): +-2.5 mm 0.011-0.024 mm, +-5 mm 0.004-0.020 mm median steady error, against the mode off's
    0.34-0.99 and 0.17-0.36 mm; the goal is 0.05 mm."""
    for seed in (0, 2):
        _, today, _ = _run(LIP_SEAL, False, Reference("square", amp, 0.25), seed)
        _, fine, ctrl = _run(LIP_SEAL, True, Reference("square", amp, 0.25), seed)
        fp = ctrl.fine_law
        assert fine["steady_error_mm"] <= 0.05 < today["steady_error_mm"]
        assert fine["limit_cycle_mm"] < 0.05
        assert fine["overshoot_up_pct"] < today["overshoot_up_pct"] or fine["overshoot_down_pct"] < 10.0
        assert fp.pulses > 0


def test_lip_seal_5mm_overshoot_and_15mm_steady_error():
    """Measured (seeds 0-4): +-5 mm worst overshoot 0.6-1.6 % against the mode off's 40-45 %; +-15 mm median steady
    error 0.046-0.071 mm against the mode off's 0.75-0.85 mm (0.08-0.27 mm before `range_step` and the entry from
    5 mm)."""
    _, m5, _ = _run(LIP_SEAL, True, Reference("square", 5.0, 0.25), 0)
    assert max(m5["overshoot_up_pct"], m5["overshoot_down_pct"]) <= 10.0
    _, today, _ = _run(LIP_SEAL, False, Reference("square", 15.0, 0.25), 3)
    _, m15, _ = _run(LIP_SEAL, True, Reference("square", 15.0, 0.25), 3)
    assert m15["steady_error_mm"] < 0.5 * today["steady_error_mm"]
    assert m15["steady_error_mm"] <= 0.1  # 0.046 on seed 3 (0.118 before)


#: A high-friction lip seal of issue 22's lip-seal envelope (benchmarks/friction_comp.py --envelope 40 --seed 2022,
#: draw 12: 6.5 kg, 565 kPa, conductance x1.43, friction x1.76, Stribeck 2.1 mm/s, noise x2.24, Ts 36.8 ms, +-15 mm).
HIGH_FRICTION = dict(
    mass_kg=6.494494033674496,
    supply_kpa=565.3819975894219,
    conductance_x=1.4262494784946445,
    friction_x=1.7557233661157525,
    stribeck_velocity_mm_s=2.1053054102599824,
    noise_x=2.2366806631253775,
    ts=0.036839919888405986,
    seed=1398429710,
)


def high_friction_lip_seal(mass_kg, supply_kpa, conductance_x, friction_x, stribeck_velocity_mm_s, noise_x, ts, seed):
    """(RigParams, seed) of a lip-seal envelope draw (as benchmarks/friction_comp.py builds them)."""
    from dataclasses import replace

    from pneutune.sweep.spec import scale_friction

    p = replace(
        scale_friction(LIP_SEAL, friction_x),
        mass_kg=mass_kg,
        supply_kpa=supply_kpa,
        sonic_conductance_dm3_s_bar=LIP_SEAL.sonic_conductance_dm3_s_bar * conductance_x,
        stribeck_velocity_mm_s=stribeck_velocity_mm_s,
        position_noise_mm=LIP_SEAL.position_noise_mm * noise_x,
        sample_time=ts,
        substeps=max(1, round(ts / 0.0005)),
    )
    return p, seed


def test_a_pulse_back_at_a_level_unlearnt_climbs_level_step_kpa_more():
    """`level_step_kpa` (1, the default): once a direction has moved `first_move_mm`, an unmoving pulse with no move
    remembered that way within `bracket_mm` of this hold's target raises `step_kpa` + `level_step_kpa`; with a move
    of this level remembered, or with 0, `step_kpa` (the law before)."""
    for step, other, want in ((1.0, True, 33.0 + 0.5 + 1.0), (1.0, False, 33.0 + 0.5), (0.0, True, 33.0 + 0.5)):
        law = FineLaw(FinePositioningConfig(level_step_kpa=step))
        law._h[1] = 33.0
        law._r = 25.0 if other else 55.0  # the up direction's move fired at the other level (25 mm) or at this one
        law._adapt(1, 0.3, 1.0)  # a clear move (>= first_move_mm)
        law._r = 55.0
        law._adapt(1, 0.0, 0.1)  # a near pulse at 55 mm that did not move
        assert law._h[1] == pytest.approx(want)
        assert law.level_raises == (1 if step and other else 0)


def test_a_noise_move_does_not_end_a_direction_s_search():
    """`first_move_mm`: until a direction has once moved that far, a pulse that does not move forgets the moves
    remembered at its height or lower (the twin's seal has no pre-sliding: they were the LVDT's noise between two
    averages) and the search goes on x (1 + `grow`); with 0 the law before (+`step_kpa` once anything moved)."""
    for first, want in ((0.024, 33.0 * 1.12), (0.0, 33.0 + 0.5)):
        law = FineLaw(FinePositioningConfig(first_move_mm=first, level_step_kpa=0.0))  # no hold level here
        law._h[-1] = 30.0
        law._adapt(-1, 0.011, 4.2)  # a "move" of 0.011 mm at 30 kPa: LVDT noise (0.01 mm a reading)
        assert len(law._obs[-1]) == 1
        law._h[-1] = 33.0
        law._adapt(-1, 0.002, 4.2)  # 33 kPa did not move
        assert law._h[-1] == pytest.approx(want)
        assert len(law._obs[-1]) == (0 if first else 1)
    law = FineLaw(FinePositioningConfig(level_step_kpa=0.0))
    law._h[1] = 30.0
    law._adapt(1, 0.05, 1.0)  # a clear move ends the search: later unmoving pulses keep it, + step_kpa
    law._h[1] = 31.0
    law._adapt(1, 0.0, 1.0)
    assert len(law._obs[1]) == 1 and law._h[1] == pytest.approx(31.5)


def test_the_first_search_lets_seed_9_s_first_hold_finish():
    """Nominal lip seal, +-15 mm, seed 9: the first judged hold's down direction had never moved; its first pulse
    "moved" 0.011 mm (noise), so the heights rose +1 kPa a pulse and the hold ended 3.8 mm off (max steady error
    3.75 mm); with `first_move_mm` the search goes on x1.12 and the worst hold ends 1.94 mm off."""
    ref = Reference("square", 15.0, 0.25)
    before, _, _ = _run(LIP_SEAL, True, ref, 9, first_move_mm=0.0)
    now, m, ctrl = _run(LIP_SEAL, True, ref, 9)
    assert _worst_hold(now) < 2.0 < 3.0 < _worst_hold(before)
    assert max(m["overshoot_up_pct"], m["overshoot_down_pct"]) <= 10.0
    assert ctrl.fine_law is not None and ctrl.fine_law.free_seen == 0


def _worst_hold(tr) -> float:
    """The largest |mean error| over a judged hold's last quarter (after 10 s; the twin's true position)."""
    y, r = np.asarray(tr.data["true_position_mm"]), np.asarray(tr.data["reference_mm"])
    return max(abs(float(np.mean(y[q] - r[q]))) for s in step_segments(tr) if s.t_s >= 10.0 for q in [_last_quarter(s)])


def test_the_far_rise_lets_the_15_mm_landings_finish():
    """`far_up_kpa` (opt-in): a far pulse (error beyond `far_up_mm`, aim beyond every move remembered that way) may
    rise that far above the heights seen instead of `max_up_kpa` 3 kPa.  On the nominal lip seal's +-15 mm square
    (seed 4) the 4.4 mm landings' far pulses stayed at 0.5-1.2 mm a pulse and the first judged hold ended 0.97 mm
    off; with 6 kPa every judged hold ends within 0.2 mm (docs/control.md, "The far pulses' rise").  As measured:
    first_move_mm, the bracket and the far pulses' width came later."""
    ref = Reference("square", 15.0, 0.25)
    was = dict(first_move_mm=0.0, bracket_mm=0.0, far_wide_samples=0)
    before, _, _ = _run(LIP_SEAL, True, ref, 4, **was)
    now, m, ctrl = _run(LIP_SEAL, True, ref, 4, far_up_kpa=6.0, **was)
    assert _worst_hold(now) <= 0.2 < _worst_hold(before)
    assert max(m["overshoot_up_pct"], m["overshoot_down_pct"]) <= 10.0
    assert ctrl.fine_law is not None and ctrl.fine_law.free_seen == 0


def test_the_entry_floor_lets_a_high_friction_seal_finish_its_holds():
    """`entry_floor`: the seal held the load still against the law's wound command, so the mode's first pulse each
    way starts at least there, not at `h0_kpa` 25 kPa (this seal needs 50-80 kPa; from 25 kPa at +0.5-1 kPa per
    unmoving pulse the holds ended where they landed, 2-3 mm short).  Measured: median steady error 0.101 mm
    against 1.045 mm with ``entry_floor=0`` (the mode before) and 1.487 mm without the mode."""
    p, seed = high_friction_lip_seal(**HIGH_FRICTION)
    ref = Reference("square", 15.0, 0.25)
    _, now, ctrl = _run(p, True, ref, seed)
    _, before, ctrl0 = _run(p, True, ref, seed, entry_floor=0.0, first_move_mm=0.0, climb=1.0)  # the mode before all
    assert now["steady_error_mm"] <= 0.2 < before["steady_error_mm"]
    assert max(now["overshoot_up_pct"], now["overshoot_down_pct"]) <= 25.0
    law, law0 = ctrl.fine_law, ctrl0.fine_law
    assert law is not None and law0 is not None
    assert min(law.heights_kpa) > 50.0 and law.free_seen == 0


#: A heavy lip seal of the lip-seal envelope sampled at 24 ms (benchmarks/friction_comp.py --envelope 40 --seed 7,
#: draw 30: 4.8 kg, 501 kPa, conductance x0.94, friction x1.24, Stribeck 1.35 mm/s, noise x1.14, +-5 mm).
FAST_SEAL = dict(
    mass_kg=4.793196242525677,
    supply_kpa=501.1098201537227,
    conductance_x=0.9414915815039927,
    friction_x=1.243570093129147,
    stribeck_velocity_mm_s=1.3537322950857555,
    noise_x=1.1417542905016282,
    ts=0.02401163566515568,
    seed=1422592428,
)


def test_a_seal_s_slip_after_moves_at_rest_is_no_free_evidence():
    """The throw test (thrown past the target, speeding up) counts as free evidence only until a pulse's move has
    come to rest under the hold: on this seal a pulse at 16.4 s, after 73 pulses whose moves came to rest, slipped
    the load 0.15 mm past with its steps growing over three readings; that turned the mode off for the run (median
    steady error 0.287 mm, measured before the rule).  Now the mode stays on (0.020 mm); a first pulse's throw
    (the heavy Airpel's) still hands back (tests/embedded/test_fine_lockstep.py::test_lockstep_on_free_evidence)."""
    p, seed = high_friction_lip_seal(**FAST_SEAL)
    ref = Reference("square", 5.0, 0.25)
    _, now, ctrl = _run(p, True, ref, seed, first_move_mm=0.0)  # the run traced (first_move_mm came later)
    law = ctrl.fine_law
    assert law is not None and law.free_seen == 0 and law.pulses > 100
    assert now["steady_error_mm"] <= 0.05 and max(now["overshoot_up_pct"], now["overshoot_down_pct"]) <= 10.0


def test_a_short_step_is_the_laws_to_make(monkeypatch):
    """`range_step`: with `range_mm` 5 the mode took a +-2.5 mm square's 5 mm steps whole, entering before the law
    had moved the load (the reference had stood 4 samples, the load not yet moving: 2.6 mm off; the worst overshoot
    then 45 %, seed 1); with `range_step` 0.5 it enters only within half the reference's last step."""
    from pneutune.control import fine_positioning as fpm

    entries: list[float] = []
    step = fpm.FineLaw.step

    def spy(self, owner, r, y, ahead):
        was = self._mode
        u = step(self, owner, r, y, ahead)
        if was == fpm.TRACK and self._mode != fpm.TRACK:
            entries.append(abs(r - y))
        return u

    monkeypatch.setattr(fpm.FineLaw, "step", spy)
    far = {"range_mm": 5.0, "exit_mm": 6.0, "far_aim": 0.6, "max_up_kpa": 3.0}
    _run(LIP_SEAL, True, Reference("square", 2.5, 0.25), 1, range_step=0.0, **far)
    assert max(entries) > 2.5
    entries.clear()
    _run(LIP_SEAL, True, Reference("square", 2.5, 0.25), 1, range_step=0.5, **far)
    assert entries and max(entries) < 2.5 + 0.03  # the averaged error below 2.5 (one reading's noise on it)


@pytest.mark.parametrize(
    ("params", "ref"),
    [
        (AIRPEL, Reference("square", 2.5, 0.25)),
        (AIRPEL, Reference("square", 15.0, 0.25)),
        (LIP_SEAL, Reference("sine", 8.0, 0.1)),
    ],
)
def test_never_takes_over_on_an_air_bearing_or_a_moving_reference(params, ref):
    """The Airpel never sticks off target with its command winding, and a sine never stands still: the commands
    are the mode off's, bit for bit."""
    today, _, _ = _run(params, False, ref, 1)
    fine, _, ctrl = _run(params, True, ref, 1)
    np.testing.assert_array_equal(np.asarray(fine.data["u_prime_kpa"]), np.asarray(today.data["u_prime_kpa"]))
    assert ctrl.fine_law.pulses == 0


#: Heavy air-bearing draws of issue 9's envelope (benchmarks/envelope.py, seed 2024: #56 and #36; mass kg, supply
#: kPa, conductance x, noise x, sample time s, seed) on which the mode, with only the winding test and the
#: `stuck_evidence` shortcut, held and pulsed a free load into a 1.3-2.4 mm limit cycle (#56) or threw it 5 mm past
#: with its first pulse (#36: 49 % overshoot).
HEAVY_AIRPEL = {
    "drift-56": (
        8.339403779246592,
        677.0935267251482,
        0.6350505196289583,
        0.7113941697591981,
        0.029307037085059294,
        274683347,
    ),
    "throw-36": (
        7.4340963933221325,
        661.8262832490633,
        1.6136130387198557,
        0.5032893736372531,
        0.026795888934252145,
        1188222492,
    ),
}


def _heavy_airpel(name: str):
    from dataclasses import replace

    m, supply, cx, nx, ts, seed = HEAVY_AIRPEL[name]
    p = replace(
        AIRPEL,
        mass_kg=m,
        supply_kpa=supply,
        sonic_conductance_dm3_s_bar=AIRPEL.sonic_conductance_dm3_s_bar * cx,
        position_noise_mm=AIRPEL.position_noise_mm * nx,
        sample_time=ts,
        substeps=max(1, round(ts / 0.0005)),
    )
    return p, seed


@pytest.mark.parametrize("name", sorted(HEAVY_AIRPEL))
def test_free_evidence_turns_the_mode_off_on_a_heavy_air_bearing(name):
    """With the entry before (`wait_target` 1: no seal needed once the target stands), a load that drifts off under
    the hold, or that a pulse throws past the target ever faster, is free (no seal holds it): the mode hands back
    once and stays off: no hard failure, no limit cycle, and on #56 the Airpel's whole spec
    (`pneutune.metrics.SPECS`), as the self-tuner without the mode meets it."""
    from pneutune.metrics import SPECS, classify

    p, seed = _heavy_airpel(name)
    _, met, ctrl = _run(p, True, Reference("square", 5.0, 0.25), seed, wait_target=1)
    hard, spec, reasons = classify(met, SPECS["airpel"])
    assert not hard, reasons
    assert met["limit_cycle_mm"] <= 0.4
    if name.startswith("drift"):  # #36's one throw (handed back 2.4 mm past) still overshoots 42 % > 25 %
        assert not spec, reasons
    assert ctrl.fine_law.free_seen == 1


@pytest.mark.parametrize("name", sorted(HEAVY_AIRPEL))
def test_without_a_seal_known_the_mode_never_enters_on_a_heavy_air_bearing(name):
    """The default (`wait_target` 2): the mode enters only once the stuck gate has told a seal.  On these heavy
    air bearings no seal is ever told, so the run is the self-tuner's without the mode, bit for bit, and #36's
    throw is gone: 41.7 % -> 0.8 % overshoot (benchmarks/envelope.py, seed 2024), the Airpel's whole spec met."""
    from pneutune.metrics import SPECS, classify

    p, seed = _heavy_airpel(name)
    tr, met, ctrl = _run(p, True, Reference("square", 5.0, 0.25), seed)
    off, _, _ = _run(p, False, Reference("square", 5.0, 0.25), seed)
    assert ctrl.fine_law.config.wait_target == 2
    np.testing.assert_array_equal(np.asarray(tr["u_prime_kpa"]), np.asarray(off["u_prime_kpa"]))
    assert ctrl.fine_law.pulses == 0 and ctrl.fine_law.free_seen == 0
    hard, spec, reasons = classify(met, SPECS["airpel"])
    assert not hard and not spec, reasons


def test_a_known_seal_is_needed_for_every_entry(monkeypatch):
    """`wait_target` 2 on the nominal lip seal (+-2.5 mm square, seed 0): every entry is made with a seal known, and
    the run is the one `wait_target` 1 gives (there each entry with the target standing found a seal known too)."""
    seen = _entries(monkeypatch)
    tr2, _, c2 = _run(LIP_SEAL, True, Reference("square", 2.5, 0.25), 0, wait_target=2)
    assert seen and all(sealed for _, sealed in seen)
    tr1, _, _ = _run(LIP_SEAL, True, Reference("square", 2.5, 0.25), 0, wait_target=1)
    np.testing.assert_array_equal(np.asarray(tr2["u_prime_kpa"]), np.asarray(tr1["u_prime_kpa"]))
    assert c2.fine_law.pulses > 0


def test_friction_observed_from_the_pressures_feeds_the_sine_forward():
    """``observe_friction`` (off by default): the Coulomb level fitted on line from the pressures the loop hands
    `observe`, from no knowledge.  Measured on the nominal lip seal, sine 30 mm @ 0.5 Hz, seeds 0-2: fitted 21.7-22.5
    kPa against the twin's 21.3 kPa, max error 4.45-4.50 -> 1.94-2.31 mm, RMS 1.78 -> 0.56-0.60 mm."""
    ref = Reference("sine", 30.0, 0.5)
    vm0 = ValveMap.for_rig(LIP_SEAL, choked=False)  # the default without its own observer (friction_observer)
    base = SelfTuningController(
        sample_time_s=LIP_SEAL.sample_time, limits_kpa=vm0.limits_kpa, fine_positioning=False, friction_observer=False
    )
    m_today = compute_metrics(simulate_run(LIP_SEAL, base, vm0, ref, 30.0, seed=0), settle_s=10.0)
    ctrl, vm = _str(LIP_SEAL, True, observe_friction=True)
    fp = ctrl.fine_law
    tr = simulate_run(LIP_SEAL, ctrl, vm, ref, 30.0, seed=0)
    m = compute_metrics(tr, settle_s=10.0, stroke_mm=LIP_SEAL.stroke_mm)
    psum = float(np.mean(np.asarray(tr.data["p1_kpa"]) + np.asarray(tr.data["p2_kpa"])))
    twin_kpa = (LIP_SEAL.coulomb_n + LIP_SEAL.coulomb_n_per_kpa * psum) / LIP_SEAL.area_cap_mm2 * 1e3
    assert fp.coulomb_kpa == pytest.approx(twin_kpa, rel=0.1)
    assert m["max_abs_error_mm"] < 0.6 * m_today["max_abs_error_mm"]
    assert m["rms_error_mm"] < 0.5 * m_today["rms_error_mm"]
    assert ctrl.friction.up_kpa == pytest.approx(fp.coulomb_kpa)


def test_friction_observer_leaves_an_air_bearing_alone():
    """The Airpel's fitted level (-0.6-0.9 kPa on squares) stays below ``observe_min_kpa``: commands bit for bit."""
    ref = Reference("square", 15.0, 0.25)
    today, _, _ = _run(AIRPEL, False, ref, 1)
    ctrl, vm = _str(AIRPEL, True, observe_friction=True)
    fp = ctrl.fine_law
    tr = simulate_run(AIRPEL, ctrl, vm, ref, 30.0, seed=1)
    assert math.isfinite(fp.coulomb_kpa) and abs(fp.coulomb_kpa) < 2.0
    np.testing.assert_array_equal(np.asarray(tr.data["u_prime_kpa"]), np.asarray(today.data["u_prime_kpa"]))


def test_the_loop_hands_an_observing_controller_each_reading_before_its_step():
    """The loop's optional ``observe(measurement)`` (issue 22): every stepped sample, after ``start``, before
    ``preview`` and ``step``, with that sample's reading."""
    from pneutune.rig import Rig
    from pneutune.simulation import run_closed_loop

    class Observer:
        preview_samples = 2

        def __init__(self) -> None:
            self.calls: list[tuple] = []

        def start(self, m) -> None:
            self.calls.append(("start", m.position_mm))

        def observe(self, m) -> None:
            self.calls.append(("observe", m.position_mm))

        def preview(self, ahead) -> None:
            self.calls.append(("preview",))

        def step(self, r: float, y: float) -> float:
            self.calls.append(("step", y))
            return AIRPEL.nominal_balance_kpa

    rig = Rig(AIRPEL, seed=0)
    rig.reset(position_mm=19.0)
    c = Observer()
    run_closed_loop(rig, c, ValveMap.for_rig(AIRPEL, choked=False), lambda t: 19.0, 4 * AIRPEL.sample_time)
    assert [k[0] for k in c.calls] == ["start"] + ["observe", "preview", "step"] * 4
    for j in range(4):
        assert c.calls[1 + 3 * j][1] == c.calls[3 + 3 * j][1]  # the reading observed is the one stepped on


def test_the_far_pulses_width_lets_the_15_mm_landings_finish():
    """`far_wide_samples` 1 (the default): on the nominal lip seal's +-15 mm square (seed 8) the first judged hold's
    2-sample far pulses moved 0.73-0.85 mm each and it ended 0.53 mm off (the bracket alone); a sample more at full
    height moves ~3x as far, and every judged hold ends within issue 22's 0.2 mm, with the median within 0.05 mm and
    the worst overshoot below 1 % (docs/control.md, "The far pulses' width")."""
    ref = Reference("square", 15.0, 0.25)
    before, _, _ = _run(LIP_SEAL, True, ref, 8, far_wide_samples=0)
    now, m, ctrl = _run(LIP_SEAL, True, ref, 8)
    assert _worst_hold(now) <= 0.2 < 0.5 < _worst_hold(before)
    assert m["steady_error_mm"] <= 0.05 and max(m["overshoot_up_pct"], m["overshoot_down_pct"]) <= 1.0
    law = ctrl.fine_law
    assert law is not None and law.wide_pulses > 0 and law.free_seen == 0


def test_a_wide_pulse_that_creeps_raises_the_height():
    """The nominal lip seal's +-15 mm square on noise seed 502: the down holds' wide far pulses crept 0.04-0.13 mm
    each at 36.9 kPa (the fit's bound over the one 2-sample move remembered that way), so the height never rose
    and every down hold ended 4.3-4.5 mm short (median steady error 4.3 mm); counted as unmoving, the height
    climbs and every judged hold ends within issue 22's 0.2 mm (docs/control.md, "A wide pulse that creeps")."""
    tr, _, ctrl = _run(LIP_SEAL, True, Reference("square", 15.0, 0.25), 502)
    assert _worst_hold(tr) <= 0.2
    assert ctrl.fine_law is not None and ctrl.fine_law.wide_pulses > 0


def test_the_far_width_rule():
    """`FineLaw._far_width`: `pulse_samples` + `far_wide_samples` only beyond `far_wide_mm` with the aim beyond every
    move of this hold level (fired within `bracket_mm` of the target; at least one); a wide pulse's move is not
    remembered, an unmoving one raises the height as any other."""
    ctrl, _ = _str(LIP_SEAL, True)
    law = ctrl.fine_law
    assert law is not None
    law._r = 25.0
    assert law._far_width(-1, 4.0) == 2  # no move of this level yet
    law._h[-1] = 40.0
    law._adapt(-1, 0.4, 4.0)  # a 2-sample move of 0.4 mm at 25 mm
    assert law._far_width(-1, 4.0) == 3  # aim 2.4 mm beyond it
    assert law._far_width(-1, 2.9) == 2  # within far_wide_mm
    law._r = 55.0
    assert law._far_width(-1, 4.0) == 2  # the other level: its moves not this one's
    law._r = 25.0
    law._h[-1] = 44.0
    law._adapt(-1, 3.0, 4.0)  # a move of 3 mm: the aim (2.4 mm) within it
    assert law._far_width(-1, 4.0) == 2
    law._width = 3  # a wide pulse: its move not remembered, its no-move raises the height
    n = len(law._obs[-1])
    law._adapt(-1, 2.0, 4.0)
    assert len(law._obs[-1]) == n
    law._adapt(-1, 0.0, 4.0)
    assert law._h[-1] == pytest.approx(44.5) and len(law._obs[-1]) == n
    law._adapt(-1, 0.1, 4.0)  # a wide pulse that crept 0.1 mm (< max_move_mm): raised as an unmoving one
    assert law._h[-1] == pytest.approx(45.0) and law._nomove[-1] and len(law._obs[-1]) == n
    law._width = 2  # a 2-sample pulse's 0.1 mm is a move: remembered, the height kept
    law._adapt(-1, 0.1, 4.0)
    assert law._h[-1] == pytest.approx(45.0) and not law._nomove[-1] and len(law._obs[-1]) == n + 1
    off, _ = _str(LIP_SEAL, True, far_wide_samples=0)
    assert off.fine_law is not None and off.fine_law._far_width(-1, 10.0) == 2
    with pytest.raises(ValueError, match="fine_settings.far_wide_samples must be a whole number"):
        _str(LIP_SEAL, True, far_wide_samples=1.5)
    with pytest.raises(ValueError, match="fine_settings.far_wide_mm must be >= 0"):
        _str(LIP_SEAL, True, far_wide_mm=-1.0)


def test_the_bracket_rule():
    """`FineLaw._bracket`: with a move of this hold level at or below the fit's height that was at least the error,
    the height is capped at the secant (ln move) between the lowest height that moved at least the aim and the
    highest lower one that moved less; moves of the other level are not used; `bracket_mm` 0 uses the moves fired at
    this very target only."""
    ctrl, _ = _str(LIP_SEAL, True)
    law = ctrl.fine_law
    assert law is not None
    law._r = 25.0
    for h, move in ((40.0, 0.05), (42.0, 0.5)):
        law._h[1] = h
        law._adapt(1, move, 1.0)
    # error 0.4 mm, aim 0.24 mm: 42 kPa moved 0.5 >= 0.4; the secant between (40, ln 0.05) and (42, ln 0.5)
    cap = 40.0 + (math.log(0.24) - math.log(0.05)) * 2.0 / (math.log(0.5) - math.log(0.05))
    assert law._bracket(1, 45.0, 0.4, 0.24) == pytest.approx(cap) and law.brackets == 1
    assert law._bracket(1, 41.0, 0.4, 0.24) == 41.0  # the move >= the error was above the height: no cap
    assert law._bracket(1, 45.0, 0.6, 0.36) == 45.0  # no move reached the error
    law._r = 55.0
    assert law._bracket(1, 45.0, 0.4, 0.24) == 45.0  # the other level's moves
    law._r = 25.0
    law._obs[1].popleft()  # none lower that moved less: the lowest height that moved at least the aim
    assert law._bracket(1, 45.0, 0.4, 0.24) == 42.0


def test_a_move_from_the_hold_drops_its_offset_along_the_move(monkeypatch):
    """At a reference move the law resumes with `jump_balance` x the hold's offset from the balance dropped from
    its memory where the offset points along the move (u_a = v = hold - Bp less that), kept whole against it; the
    regressor's u' is the hold either way.  Nominal lip seal +-5 mm, seed 0: moves both ways happen (the kept hold
    up to 1.9 kPa off the balance); 0 (the default from no knowledge) is the law before, bit for bit (the
    wrapper's traces above), 1 what a seal's session sets (`session_prior_settings`)."""
    from pneutune.control import _kernels as K

    seen = []
    resume = FineLaw._resume

    def spy(self, owner, y, d, move=False):
        off = self._hold - float(owner.estimate[2])
        resume(self, owner, y, d, move)
        seen.append((move, d, off, self._hold, float(owner._hh[K.HH_UA, 0]), float(owner._hh[K.HH_UP, 0])))

    monkeypatch.setattr(FineLaw, "_resume", spy)
    for jb in (1.0, 0.5, 0.0):
        seen.clear()
        _run(LIP_SEAL, True, Reference("square", 5.0, 0.25), 0, jump_balance=jb)
        along = [s for s in seen if s[0] and s[1] * s[2] > 0]
        against = [s for s in seen if s[0] and s[1] * s[2] < 0]
        assert len(along) >= 3 and len(against) >= 3
        for _, _, off, hold, ua, up in along:
            assert ua == pytest.approx((1.0 - jb) * off, abs=1e-9) and up == hold
        for _, _, off, hold, ua, up in against:
            assert ua == pytest.approx(off, abs=1e-9) and up == hold


def test_the_quiet_test_reads_the_error_beyond_the_pooled_noise():
    """`FineLaw._quiet` (`quiet_mm`): done when |e| + `quiet_sigmas` x the rest mean's standard deviation is within
    `quiet_mm`, the deviation sigma / sqrt(`rest_samples`) with sigma pooled over the rest windows (3 at least)."""
    law = FineLaw(FinePositioningConfig(quiet_mm=0.05))
    law._noise_ss, law._noise_n = 3 * 3 * 0.01**2, 3  # sigma 0.01 mm on 9 degrees of freedom: the mean's 0.005
    assert law._quiet(0.0399) and law._quiet(-0.0399)
    assert not law._quiet(0.0401) and not law._quiet(-0.0401)
    law._noise_ss = 3 * 3 * 0.02**2  # noisier readings (0.02 mm): the mean's 0.01, a margin of 0.02 mm
    assert law._quiet(0.0299) and not law._quiet(0.0301)
    law._noise_n, law._noise_ss = 2, 2 * 3 * 0.01**2  # too few windows pooled: no quiet test yet
    assert not law._quiet(0.0)
    off = FineLaw(FinePositioningConfig(quiet_mm=0.0))  # 0: off
    off._noise_ss, off._noise_n = 3 * 3 * 0.01**2, 3
    assert not off._quiet(0.0)


def test_a_hold_inside_the_goal_band_stops_pulsing(monkeypatch):
    """`quiet_mm` 0.05 (the default) on the nominal lip seal's +-2.5 mm square (seed 0): holds are done inside the
    band the quiet test allows (no pulse fired once the pool is ready at an error that test calls quiet), the
    pooled noise is the twin's LVDT noise (0.01 mm, docs/rig.md) within 25 %, fewer pulses fire than with it off
    (`quiet_mm` 0: the law before it), and every steady error stays inside issue 22's goal (0.05 mm)."""
    fired = []
    height = FineLaw._height

    def spy(self, d, want):
        fired.append((want, self._quiet(want)))
        return height(self, d, want)

    monkeypatch.setattr(FineLaw, "_height", spy)
    ref = Reference("square", 2.5, 0.25)
    _, m_off, c_off = _run(LIP_SEAL, True, ref, 0, quiet_mm=0.0)
    fired.clear()
    tr, m, ctrl = _run(LIP_SEAL, True, ref, 0)
    assert ctrl.fine_law.config.quiet_mm == 0.05
    law = ctrl.fine_law
    assert law.quiet_holds >= 3 and c_off.fine_law.quiet_holds == 0
    assert not any(q for _, q in fired)
    sigma = math.sqrt(law._noise_ss / (law._noise_n * (law.config.rest_samples - 1)))
    assert sigma == pytest.approx(LIP_SEAL.position_noise_mm, rel=0.25)
    assert law.pulses < c_off.fine_law.pulses
    assert m["steady_error_mm"] <= 0.05 and m_off["steady_error_mm"] <= 0.05


def _entries(monkeypatch) -> list[tuple[bool, bool]]:
    """Spy on the mode's entries: (the law's slewed target stood at r, a seal was known) at each."""
    from pneutune.control import _kernels as K
    from pneutune.control import fine_positioning as fpm
    from pneutune.control.seal_caution import SEAL_EVIDENCE_SAMPLES

    seen: list[tuple[bool, bool]] = []
    step = fpm.FineLaw.step

    def spy(self, owner, r, y, ahead):
        was = self._mode
        u = step(self, owner, r, y, ahead)
        if was == fpm.TRACK and self._mode != fpm.TRACK:
            seen.append((owner._hist[K.H_TPREV] == r, owner._hist[K.H_SEAL_RUN] >= SEAL_EVIDENCE_SAMPLES))
        return u

    monkeypatch.setattr(fpm.FineLaw, "step", spy)
    return seen


@pytest.mark.parametrize(("step_mm", "seed"), [(5.0, 52), (-5.0, 62)])
def test_no_entry_behind_the_cautious_start_s_slewing_target_on_an_air_bearing(monkeypatch, step_mm, seed):
    """Issue 21's start acceptance on the product's path (`make_controller`): the nominal Airpel from no knowledge,
    at rest at mid-stroke, the reference held 1 s then stepped.  On these seeds the load paused while the cautious
    start's slewed target still moved, and the mode entered (it saw the step reference standing), held, let the
    free load coast short and its first 25 kPa pulse threw it 143-147 % past (a ~7 mm throw).  It enters only once
    the law's own target stands at r, or with a seal known: the first step overshoots <= 15 % (measured 3.6 % and
    2.7 %; 2.2 % and 1.3 % with the mode off)."""
    from pneutune.experiments.runs import make_controller

    seen = _entries(monkeypatch)
    c, p, vm = make_controller("self-tuning", "airpel")
    tr = simulate_run(p, c, vm, Reference("step", step_mm), 5.0, seed=seed)
    y, t = np.asarray(tr["true_position_mm"]), np.asarray(tr["time_s"])
    s = math.copysign(1.0, step_mm)
    overshoot = max(0.0, float(np.max(s * (y[t >= 1.0] - p.mid_stroke_mm - step_mm)))) / abs(step_mm) * 100.0
    assert overshoot <= 15.0
    assert all(standing or sealed for standing, sealed in seen)
    assert c.fine_law.pulses == 0


def test_a_known_seal_still_enters_behind_the_slewing_target(monkeypatch):
    """On a sealed cylinder the stuck gate's evidence (`seal_caution.seal_evidence`) tells a seal holds the load:
    the mode still enters behind the cautious start's slewed target (its hand-back ends the caution, issue 22),
    as before the rule (the wrapper's traces above, bit for bit).  Nominal lip seal, +-2.5 mm square, seed 0."""
    seen = _entries(monkeypatch)
    _run(LIP_SEAL, True, Reference("square", 2.5, 0.25), 0)
    assert any(sealed and not standing for standing, sealed in seen)
    assert all(standing or sealed for standing, sealed in seen)


#: Two lip-seal envelope draws of an independent check's squares from the first sample (numpy seeds 4242 #2 and
#: 777 #29, `pneutune simulate`'s plant options, rounded): the cautious start ends with a ~5 mm jump of the law's
#: target while the seal holds the load 3.6-3.7 mm short, and the mode enters on the sample the law's response
#: (+91 / -123 kPa) arrives.  (plant options, square amplitude mm, noise seed)
JUMP_SEALS = {
    "4242-2": (
        dict(mass_kg=6.12, supply_kpa=663.0, conductance_scale=1.86, noise_scale=2.75, sample_time_s=0.0416),
        10.0,
        404,
    ),
    "777-29": (
        dict(mass_kg=6.64, supply_kpa=493.0, conductance_scale=1.88, noise_scale=0.52, sample_time_s=0.031),
        -10.0,
        406,
    ),
}


@pytest.mark.parametrize("name", sorted(JUMP_SEALS))
def test_an_entry_on_the_law_s_jump_throws_no_load_past_the_soft_limits(name):
    """The entry's hold from a command that has acted (`entry_jump_kpa` 6, the default): 12 s of the square from
    the first sample on the product's path (`make_controller("self-tuning")`, the plant from `plant_from_options`),
    judged on the twin's true position: no stop contact (within 0.05 mm) and no soft-limit passage (1 mm inside the
    stops), and the bound acted.  Without it (0: the entry before) the hold slewed from the law's jump, a 4-sample
    ~85 kPa pulse, and the load went onto the bottom stop (4242 #2) or past the top soft limit (777 #29)."""
    from pneutune.experiments.cli_simulate import plant_from_options
    from pneutune.experiments.runs import make_controller
    from pneutune.reference import parse_reference

    options, amp, seed = JUMP_SEALS[name]
    p, _, _ = plant_from_options("lip-seal", **options)
    spans = {}
    for lim in (6.0, 0.0):
        c, p2, vm = make_controller(
            "self-tuning", "lip-seal", seed=seed, params=p, fine_settings={"entry_jump_kpa": lim}, **RECORDED
        )
        tr = simulate_run(p2, c, vm, parse_reference(f"square:{amp:g}@0.25"), 12.0, seed=seed)
        y = np.asarray(tr["true_position_mm"])
        spans[lim] = (float(y.min()), float(y.max()), c.fine_law.entry_bounds)
    lo, hi, bounded = spans[6.0]
    assert 1.0 < lo and hi < p.stroke_mm - 1.0
    assert bounded >= 1
    lo0, hi0, bounded0 = spans[0.0]
    assert lo0 < 1.0 or hi0 > p.stroke_mm - 1.0
    assert bounded0 == 0


def _sweep_plant(plant_id: int):
    """Plant `plant_id` of examples/sweeps/envelope-lipseal.toml (its reference and seed)."""
    from pneutune.reference import parse_reference
    from pneutune.sweep.spec import load_spec, sample_plant

    root = Path(__file__).resolve().parents[2]
    plant = sample_plant(load_spec(root / "examples" / "sweeps" / "envelope-lipseal.toml").data, plant_id)
    return plant.params(), parse_reference(plant.reference), plant.seed


def test_a_noisy_seal_s_done_hold_is_not_taken_for_a_free_load():
    """`drift_sigmas` (6, the default): the lip-seal sweep's #81 (10.2 kg, LVDT noise x2.96, +-5 mm square): a hold
    done reading 0.025 mm off, the seal holding the load still 0.066 mm off, read 0.088 mm off by the noise alone
    0.77 s later; with the drift tolerance 2 `band_mm` alone (0: the law before) that was free evidence and the mode
    was off for the rest of the run (steady error 0.436 mm); with it scaled by the pooled noise, no free evidence
    and the holds finish (0.095 mm measured)."""
    p, ref, seed = _sweep_plant(81)
    res = {}
    for k in (0.0, 6.0):
        ctrl, vm = _str(p, True, drift_sigmas=k)
        tr = simulate_run(p, ctrl, vm, ref, 30.0, seed=seed)
        res[k] = (ctrl.fine_law.free_seen, compute_metrics(tr, settle_s=10.0, stroke_mm=p.stroke_mm))
    assert res[0.0][0] == 1 and res[0.0][1]["steady_error_mm"] > 0.3  # the false free evidence, before
    assert res[6.0][0] == 0 and res[6.0][1]["steady_error_mm"] < 0.2  # the issue's tolerance


def test_the_drift_tolerance_follows_the_pooled_noise():
    """`FineLaw._drift_tol`: |e| when done + the larger of 2 `band_mm` and `drift_sigmas` x the rest mean's pooled
    standard deviation, once `QUIET_WINDOWS` windows are pooled; before that, and with `drift_sigmas` 0, 2
    `band_mm` alone; a free load's drift beyond it still hands back."""
    law = FineLaw(FinePositioningConfig())
    law._done_e, law._done_tol = 0.02, 0.02 + 0.06
    law._noise_ss, law._noise_n = 2 * 3 * 0.03**2, 2  # 2 windows of 4 readings, sigma 0.03 mm
    assert law._drift_tol() == 0.08  # too few windows yet
    law._noise_ss, law._noise_n = 3 * 3 * 0.03**2, 3
    assert law._rest_sd() == pytest.approx(0.015)
    assert law._drift_tol() == pytest.approx(0.02 + 6 * 0.015)
    law._noise_ss = 3 * 3 * 0.01**2  # the nominal LVDT's sigma 0.01 mm: 6 x 0.005 < 0.06, 2 band_mm rules
    assert law._drift_tol() == 0.08
    off = FineLaw(FinePositioningConfig(drift_sigmas=0.0))
    off._done_e, off._done_tol, off._noise_ss, off._noise_n = 0.02, 0.08, 3 * 3 * 0.03**2, 3
    assert off._drift_tol() == 0.08
