"""Issue 21: the loop's start and preview extensions of the Controller protocol, and the self-tuner's
bumpless, cautious start and reference preview (the C core's lockstep: tests/embedded/test_embedded.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pneutune.control import SelfTuningController, ValveMap
from pneutune.control import _kernels as K
from pneutune.control.controllers import VENTED_KPA, held_balance_kpa
from pneutune.experiments.runs import simulate_run
from pneutune.loop.runner import _ReferenceShaper
from pneutune.measurement import Measurement
from pneutune.reference import Reference
from pneutune.rig import AIRPEL, LIP_SEAL, Rig
from pneutune.simulation import run_closed_loop

#: Issue 21's start and preview: the default (docs/control.md, "Start and preview").
ISSUE21: dict = {}
SOFT_MM = 1.0  #: the runtime's soft limits: 1 mm inside each stop


class Recorder:
    """A controller that holds still and records what the loop hands it."""

    preview_samples = 3

    def __init__(self) -> None:
        self.calls: list[tuple] = []

    def start(self, m: Measurement) -> None:
        self.calls.append(("start", m.position_mm, m.p1_kpa))

    def preview(self, ahead) -> None:
        self.calls.append(("preview", tuple(ahead)))

    def step(self, r: float, y: float) -> float:
        self.calls.append(("step", r))
        return AIRPEL.nominal_balance_kpa


def test_the_loop_starts_a_controller_once_then_previews_the_reference_each_sample():
    rig = Rig(AIRPEL, seed=0)
    m0 = rig.reset(position_mm=19.0)
    c = Recorder()
    vm = ValveMap.for_rig(AIRPEL, choked=False)
    run_closed_loop(rig, c, vm, lambda t: 19.0 + 100.0 * t, 5 * AIRPEL.sample_time)
    kinds = [k[0] for k in c.calls]
    assert kinds == ["start"] + ["preview", "step"] * 5
    assert c.calls[0][1] == m0.position_mm and c.calls[0][2] == m0.p1_kpa
    ts = AIRPEL.sample_time
    for j in range(5):
        ahead, r = c.calls[1 + 2 * j][1], c.calls[2 + 2 * j][1]
        assert r == pytest.approx(19.0 + 100.0 * j * ts)
        assert ahead == pytest.approx([19.0 + 100.0 * (j + i) * ts for i in (1, 2, 3)])


def test_a_controller_without_the_extensions_is_stepped_as_before():
    rig = Rig(AIRPEL, seed=0)
    rig.reset(position_mm=19.0)
    vm = ValveMap.for_rig(AIRPEL, choked=False)

    class Plain:
        def step(self, r: float, y: float) -> float:
            return AIRPEL.nominal_balance_kpa

    tr = run_closed_loop(rig, Plain(), vm, lambda t: 19.0, 0.2)
    assert len(tr) == round(0.2 / AIRPEL.sample_time)


def test_the_preview_is_shaped_as_the_reference_clipped_and_along_the_lift_off_ramp():
    sh = _ReferenceShaper(lambda t: 10.0 * t, lo=1.0, hi=3.0, origin_mm=0.0, rate_mm_s=math.inf)
    sh.observe(0.0)
    assert sh(0.0, False, 0.1) == 1.0
    assert sh.ahead(0.0, 4, 0.1) == (1.0, 2.0, 3.0, 3.0)  # inside [lo, hi], as the reference itself
    ramp = _ReferenceShaper(lambda t: 10.0, lo=1.0, hi=30.0, origin_mm=0.0, rate_mm_s=10.0)
    ramp.observe(0.0)
    assert ramp(0.0, True, 0.1) == pytest.approx(1.0)  # lifting off from the stop at 1 mm per sample
    assert ramp.ahead(0.0, 3, 0.1) == pytest.approx((2.0, 3.0, 4.0))
    assert ramp(0.1, True, 0.1) == pytest.approx(2.0)  # ahead changed nothing


def test_held_balance_from_the_chambers_and_none_when_vented():
    m = Measurement(0.0, 19.0, 300.0, 110.0, 0.0)
    assert held_balance_kpa(m) == pytest.approx(300.0 - 110.0 / 1.1)
    assert math.isnan(held_balance_kpa(Measurement(0.0, 0.0, 2.0, 1.0, 0.0)))  # vented
    assert math.isnan(held_balance_kpa(Measurement(0.0, 19.0, math.nan, 110.0, 0.0)))
    assert VENTED_KPA > 2.0
    c = SelfTuningController(bumpless_start=True)
    c.start(Measurement(0.0, 0.0, 2.0, 1.0, 0.0))  # vented on the stop: the prior balance stays
    assert c.estimate.balance_kpa == c.config.balance0_kpa
    c.start(m)
    assert c.estimate.balance_kpa == pytest.approx(200.0)
    d = SelfTuningController(bumpless_start=False)  # off: start does nothing
    d.start(m)
    assert d.estimate.balance_kpa == d.config.balance0_kpa
    default = SelfTuningController().config
    assert default.bumpless_start and default.preview and default.cautious_rate_mm_s == 10.0  # issue 21


def _first_seconds(params, step_mm: float, seed: int = 0, **kw):
    vm = ValveMap.for_rig(params, choked=False)
    c = SelfTuningController(sample_time_s=params.sample_time, limits_kpa=vm.limits_kpa, **kw)
    tr = simulate_run(params, c, vm, Reference("step", step_mm), 5.0, seed=seed)
    y, t, y0 = tr["true_position_mm"], tr["time_s"], params.mid_stroke_mm
    soft = bool(((y < SOFT_MM) | (y > params.stroke_mm - SOFT_MM)).any())
    before = float(np.max(np.abs(y[t < 1.0] - y0)))
    s = math.copysign(1.0, step_mm)
    overshoot = max(0.0, float(np.max(s * (y[t >= 1.0] - y0 - step_mm)))) / abs(step_mm) * 100.0
    return soft, before, overshoot


@pytest.mark.parametrize("step_mm", [5.0, -5.0, 10.0, -10.0])
def test_from_no_knowledge_the_airpel_stays_inside_the_soft_limits(step_mm):
    soft, before, overshoot = _first_seconds(AIRPEL, step_mm, **ISSUE21)
    assert not soft
    assert before < 0.3  # held where it stood (today: falls 11.5 mm and hits the top stop)
    assert overshoot <= 15.0


def test_the_start_before_issue_21_is_what_it_reports():
    soft, before, _ = _first_seconds(AIRPEL, 10.0, bumpless_start=False, cautious_rate_mm_s=0.0, preview=False)
    assert soft and before > 10.0  # the test above can fail: without the start, mid-span and a fall


@pytest.mark.parametrize("step_mm", [5.0, -5.0, 10.0, -10.0])
def test_from_no_knowledge_the_lip_seal_stays_inside_the_soft_limits(step_mm):
    soft, before, overshoot = _first_seconds(LIP_SEAL, step_mm, **ISSUE21)
    assert not soft
    assert before < 0.3  # before issue 21: 14.7 mm
    assert overshoot <= 15.0  # issue 21's goal (measured 6, 2, 7, 3 %: the slew slowed once the seal sticks)


def test_the_lip_seal_s_first_step_slips_past_at_the_full_slew():
    # the stuck gate off (it skips no update, so the cautious start keeps its full 10 mm/s): the seal breaks
    # away late and slips past (-5 mm, seeds 1-6: up to 77 %), so the test above can fail; without fine
    # positioning (issue 22's mode, the default since: measured on seeds 0, 1 it brings these two back to 4.4 and
    # 0.2 %, so the mode alone would hide what the stuck gate does)
    overshoots = [
        _first_seconds(LIP_SEAL, -5.0, seed=s, stuck_speed_mm_s=0.0, fine_positioning=False)[2] for s in (0, 1)
    ]
    assert max(overshoots) > 25.0
    c = SelfTuningController()
    assert c.config.stuck_speed_mm_s > 0.0 and K.STUCK_SLEW_FACTOR == 0.25


def _tracking(kind: str, amp: float, f: float, seed: int = 0, **kw) -> tuple[float, float]:
    vm = ValveMap.for_rig(AIRPEL, choked=False)
    c = SelfTuningController(sample_time_s=AIRPEL.sample_time, limits_kpa=vm.limits_kpa, **kw)
    tr = simulate_run(AIRPEL, c, vm, Reference(kind, amp, f), 20.0, seed=seed)
    e = (tr["reference_mm"] - tr["true_position_mm"])[tr["time_s"] >= 10.0]
    return float(np.max(np.abs(e))), float(np.sqrt(np.mean(e * e)))


def test_preview_tracks_issue_21_s_sines_after_ten_seconds():
    mx, _ = _tracking("sine", 8.0, 0.5, **ISSUE21)
    assert mx <= 0.15  # today 2.85 mm
    # seeds 51 and 52 are two whose first reading let the sine pass the cautious slew within one sample: before
    # the crossing counted as a meeting (the caution then held to 1.53 s, not 0.69 s) they missed by 0.156 and
    # 0.150 mm; with it 0.097 and 0.093 (docs/control.md, "Start and preview")
    for seed in (51, 52):
        mx, _ = _tracking("sine", 8.0, 0.5, seed=seed, **ISSUE21)
        assert mx <= 0.12
    _, rms = _tracking("sine", 8.0, 0.1, **ISSUE21)
    assert rms <= 0.02  # today 0.41 mm
    mx, _ = _tracking("sine", 5.0, 1.0, **ISSUE21)
    assert mx <= 0.25  # today 3.4 mm


def test_the_cautious_slew_meets_a_target_that_passes_it_within_one_sample():
    """A moving target that crosses the slewed reference between two samples has met it: the law's reference takes
    the target there and, once the travel is in, the caution ends (docs/control.md, "Start and preview")."""
    ts = AIRPEL.sample_time
    # the stuck gate off (the load held at 0 would quarter the slew) and no fine positioning: the slew alone
    c = SelfTuningController(
        sample_time_s=ts, preview=False, cautious_travel_mm=1.0, stuck_speed_mm_s=0.0, fine_positioning=False
    )
    slew = c.config.cautious_rate_mm_s * ts  # 0.365 mm per sample
    # the target runs up 1 mm per sample (the slew follows 0.365 behind it), turns at 3 mm and comes down 1 mm per
    # sample: it passes the slewed reference between two samples, never within one slew of it at a sample
    targets = [1.0, 2.0, 3.0, 2.0, 1.0, 0.0, -1.0]
    slewed = []
    for r in targets:
        c.step(r, 0.0)
        slewed.append(c._hist[K.H_TPREV])
    assert slewed[:4] == pytest.approx([slew, 2 * slew, 3 * slew, 4 * slew])  # still behind: 1.46 < 2.0
    assert slewed[4] == 1.0  # passed between samples 3 and 4 (2.0 > 1.46, then 1.0 < 1.46): met there
    assert c._hist[K.H_CAUTIOUS] == 0.0  # 1.46 + 0.46 mm travelled >= 1 mm, and met: the caution is over
    assert slewed[5:] == [0.0, -1.0]  # the target itself from then on (before: chased down 0.365 per sample)


def test_the_preview_inverts_smooth_references_and_gives_jumps_the_robust_response():
    """A square wave's steps are jumps: the preview's response to them is today's (the setpoint filter's),
    bit for bit once the designs agree; a sine is followed without the closed loop's lag."""
    vm = ValveMap.for_rig(AIRPEL, choked=False)
    # the preview alone (no cautious slew: the steps reach the preview whole)
    kw = dict(sample_time_s=AIRPEL.sample_time, limits_kpa=vm.limits_kpa, cautious_rate_mm_s=0.0)
    ref = Reference("square", 5.0, 0.25)
    today = simulate_run(AIRPEL, SelfTuningController(preview=False, **kw), vm, ref, 30.0, seed=0)
    pre = simulate_run(AIRPEL, SelfTuningController(preview=True, **kw), vm, ref, 30.0, seed=0)
    late = today["time_s"] >= 10.0
    dev = np.max(np.abs(pre["true_position_mm"][late] - today["true_position_mm"][late]))
    assert dev < 0.3  # the same step responses (the estimates differ a little: not bit for bit)
    c = SelfTuningController(preview=True, **kw)
    simulate_run(AIRPEL, c, vm, ref, 3.0, seed=0)
    # every step went to J (and the first reading's noise)
    assert abs(c._hist[K.H_JUMP]) == pytest.approx(5.0, abs=0.01)
    smooth = SelfTuningController(preview=True, **kw)
    ahead = 8.0 * math.sin(2.0 * math.pi * 0.5 * 2 * AIRPEL.sample_time)  # the sine 2 samples ahead
    tr = simulate_run(AIRPEL, smooth, vm, Reference("sine", 8.0, 0.5), 3.0, seed=0)
    # the first sample's offset from the load is the one jump; nothing later of a sine is one
    assert smooth._hist[K.H_JUMP] == pytest.approx(AIRPEL.mid_stroke_mm + ahead - tr["position_mm"][0], abs=1e-9)


def test_paper_keeps_the_paper_s_algorithm_and_settings_are_checked():
    cfg = SelfTuningController.paper(bumpless_start=True).config
    assert cfg.bumpless_start  # keyword arguments override, as before
    p = SelfTuningController.paper().config
    assert not (p.bumpless_start or p.preview or p.cautious_rate_mm_s)
    assert SelfTuningController.paper().preview_samples == 0
    assert SelfTuningController(preview=True, delay_samples=1).preview_samples == 3
    with pytest.raises(ValueError, match="cautious_rate_mm_s"):
        SelfTuningController(cautious_rate_mm_s=-1.0)
    with pytest.raises(ValueError, match="preview_authority"):
        SelfTuningController(preview_authority=1.5)
    with pytest.raises(ValueError, match="preview_max_accel_mm_s2"):
        SelfTuningController(preview_max_accel_mm_s2=-1.0)
    with pytest.raises(ValueError, match="observer poles"):
        SelfTuningController(preview=True, delay_samples=2, observer_time_constants_s=(0.05, 0.1, 0.2, 0.3))


def test_no_start_and_no_preview_while_the_load_lifts_off_a_stop():
    """A load that starts on an end stop: the stop carries part of it, so `start` is not called, and the
    preview waits until the load is free (the runtime's lift-off; tests/runtime/test_runtime_t7.py runs it)."""
    from pneutune.loop import FakeClock, Runner, TwinBackend, Unsupervised

    class LiftingOff(Unsupervised):
        samples = 0

        @property
        def lifting_off(self) -> bool:  # the first three samples
            return self.samples < 3

        def check_measurement(self, m, time_s):
            self.samples += 1
            return None

    rig = Rig(AIRPEL, seed=0)
    rig.reset(position_mm=0.0)
    c = Recorder()
    vm = ValveMap.for_rig(AIRPEL, choked=False)
    ts = AIRPEL.sample_time
    sup = LiftingOff()
    runner = Runner(
        TwinBackend(rig),
        c,
        vm,
        sup,
        lambda t: 5.0,
        duration_s=6 * ts,
        period_s=ts,
        clock=FakeClock(),
        reference_origin_mm=0.0,
        freeze_gc=False,
    )
    runner.run()
    kinds = [k[0] for k in c.calls]
    assert "start" not in kinds
    assert kinds == ["step"] * 2 + ["preview", "step"] * 4  # lifting off while samples 1-2 are stepped
