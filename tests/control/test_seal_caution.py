"""Issue 22: the cautious start on a sealed cylinder ends when fine positioning hands a held load back
(`pneutune.control.seal_caution`).

The seal evidence (the stuck gate's consecutive skips, latched) and the rule on hand-made states; on the nominal
lip-seal twin with ``fine_positioning=True`` from no knowledge, the caution now ends within the first seconds
instead of at 11.8-15.2 s (measured, seeds 0-9), and the +-2.5 / +-5 mm squares judged after 10 s meet issue 22's
overshoot and steady-error goals (measured seeds 0-4: worst overshoot 0.8-8.3 % / 0.8-1.3 %, median steady error
0.008-0.023 mm, max 0.022-0.12 mm); an air bearing never shows the evidence, so the rule never acts on it.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from pneutune.control import SelfTuningController, ValveMap
from pneutune.control import _kernels as K
from pneutune.control.seal_caution import SEAL_EVIDENCE_SAMPLES, caution_after_fill, seal_evidence
from pneutune.experiments.runs import simulate_run
from pneutune.metrics import compute_metrics, step_segments
from pneutune.reference import Reference
from pneutune.rig import AIRPEL, LIP_SEAL


def test_the_evidence_counts_consecutive_skips_and_latches():
    run = 0.0
    for _ in range(SEAL_EVIDENCE_SAMPLES - 1):
        run = seal_evidence(run, True)
    assert run == SEAL_EVIDENCE_SAMPLES - 1
    assert seal_evidence(run, False) == 0.0  # a sample the gate did not skip: no seal yet
    run = seal_evidence(run, True)
    assert run == SEAL_EVIDENCE_SAMPLES
    assert seal_evidence(run, False) == SEAL_EVIDENCE_SAMPLES  # latched: a seal is known for good


@pytest.mark.parametrize(
    ("cautious", "samples", "run", "after"),
    [
        (1.0, 120.0, SEAL_EVIDENCE_SAMPLES, 0.0),  # a hand-back with a seal known: the caution ends
        (1.0, 120.0, SEAL_EVIDENCE_SAMPLES - 1, 1.0),  # no seal known: kept
        (1.0, 0.0, SEAL_EVIDENCE_SAMPLES, 1.0),  # the fill before the first step (the start): kept
        (0.0, 120.0, 0.0, 0.0),  # ended before: stays ended
    ],
)
def test_a_fill_ends_the_caution_only_after_the_start_with_a_seal_known(cautious, samples, run, after):
    assert caution_after_fill(cautious, samples, run) == after


def _run(p, amp, seed, fine=True, **kw):
    vm = ValveMap.for_rig(p, choked=False)
    ctrl = SelfTuningController(sample_time_s=p.sample_time, limits_kpa=vm.limits_kpa, fine_positioning=fine, **kw)
    cautious, evidence = [], []
    step = ctrl.step

    def recorded(r, y):
        u = step(r, y)
        cautious.append(ctrl._hist[K.H_CAUTIOUS])
        evidence.append(ctrl._hist[K.H_SEAL_RUN])
        return u

    ctrl.step = recorded  # type: ignore[method-assign]
    tr = simulate_run(p, ctrl, vm, Reference("square", amp, 0.25), 30.0, seed=seed)
    return tr, ctrl, np.asarray(cautious), np.asarray(evidence)


def _steady_max(tr) -> float:
    y = np.asarray(tr.data["true_position_mm"])
    r = np.asarray(tr.data["reference_mm"])
    out = []
    for s in step_segments(tr):
        if s.t_s >= 10.0:
            m = max(2, (s.k_end - s.k) // 4)
            out.append(abs(float(np.mean(y[s.k_end - m : s.k_end] - r[s.k_end - m : s.k_end]))))
    return max(out)


@pytest.mark.parametrize(("amp", "seed"), [(2.5, 0), (2.5, 3), (5.0, 1)])
def test_lip_seal_short_squares_meet_the_issue_goals(amp, seed):
    """The nominal lip seal from no knowledge with fine positioning: the caution ends at a hand-back in the first
    seconds (without the rule: 13.6-13.7 s on +-2.5 mm and 7.7 s on +-5 mm, seeds 0, 3, 1), and after 10 s the worst
    overshoot is <= 10 % both ways (without the rule 37 %, 41 %, 50 %), the median steady error <= 0.05 mm and the
    largest <= 0.2 mm."""
    tr, ctrl, cautious, evidence = _run(LIP_SEAL, amp, seed)
    ends = int(np.nonzero(cautious == 0.0)[0][0])
    assert ends * LIP_SEAL.sample_time < 7.0
    assert evidence[ends] >= SEAL_EVIDENCE_SAMPLES
    assert ctrl.fine_law is not None and ctrl.fine_law.pulses > 0
    m = compute_metrics(tr, settle_s=10.0, stroke_mm=LIP_SEAL.stroke_mm)
    assert max(m["overshoot_up_pct"], m["overshoot_down_pct"]) <= 10.0
    assert m["steady_error_mm"] <= 0.05
    assert _steady_max(tr) <= 0.2


@pytest.mark.parametrize("p", [AIRPEL, replace(AIRPEL, mass_kg=10.0)], ids=["nominal", "10kg"])
def test_an_air_bearing_never_shows_the_evidence(p):
    """The Airpel's stuck gate skips at most a sample or two in a row (its load passes slowly through a reversal):
    the evidence never latches, so the rule never acts there and its commands are the fine mode's without it."""
    _, _, _, evidence = _run(p, 5.0, 1)
    assert evidence.max() < SEAL_EVIDENCE_SAMPLES


def test_the_default_is_untouched():
    """Without fine positioning nothing fills the law's memory after the start: the caution ends as it did."""
    _, _, cautious, evidence = _run(LIP_SEAL, 2.5, 0, fine=False)
    assert evidence.max() >= SEAL_EVIDENCE_SAMPLES
    assert int(np.nonzero(cautious == 0.0)[0][0]) * LIP_SEAL.sample_time == pytest.approx(6.9, abs=0.1)


def test_the_switch_off_keeps_the_caution_behind_the_holds():
    """``handback_ends_caution=False``: the fine mode's frozen holds keep the caution past 10 s on +-2.5 mm (measured
    13.7 s on seed 0), as before the rule; a bad value is refused in one line."""
    # the estimator's hold on a seal's caution (cautious_seal_hold) came later: off, the run measured
    _, _, cautious, _ = _run(LIP_SEAL, 2.5, 0, handback_ends_caution=False, cautious_seal_hold=False)
    assert int(np.nonzero(cautious == 0.0)[0][0]) * LIP_SEAL.sample_time > 10.0
    with pytest.raises(ValueError, match="handback_ends_caution must be True or False, got 1"):
        SelfTuningController(handback_ends_caution=1)
