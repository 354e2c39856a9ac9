"""No estimator update while a seal's cautious start slews (`SelfTuningConfig.cautious_seal_hold`, opt-in;
docs/control.md, "The estimator held while a seal's caution slews"): behind the slow slew a seal sticks and slips and
those samples taught b2 low, so the first free steps of a square from no knowledge overshot.  Held, an envelope lip
seal's (`benchmarks/early_steps.py`'s draw #9) later steps overshoot far less; the nominal Airpel, which never shows
the seal evidence, runs the same samples either way; off gives the updates as before."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from pneutune.control import SelfTuningController, ValveMap
from pneutune.control import _kernels as K
from pneutune.experiments.runs import make_controller, simulate_run
from pneutune.reference import Reference, parse_reference
from pneutune.rig import AIRPEL

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from early_steps import draw_params, plants


def _square(d: dict, **kw):
    """One envelope draw's square from no knowledge, 12 s: (per-step overshoot %, b2 when the caution ended)."""
    c, p, vm = make_controller("self-tuning", d["cyl"], seed=d["seed"], params=draw_params(d), **kw)
    b2_end: list[float] = []

    def on_sample(_k, _rig):
        if not b2_end and c._hist[K.H_CAUTIOUS] == 0.0:
            b2_end.append(c.estimate.b2)

    tr = simulate_run(p, c, vm, parse_reference(f"square:{d['amp']:g}@0.25"), 12.0, seed=d["seed"], on_sample=on_sample)
    r, y = np.asarray(tr["reference_mm"]), np.asarray(tr["true_position_mm"])
    edges = [*(np.flatnonzero(np.diff(r) != 0) + 1), len(r)]
    ovs = [
        max(0.0, float(np.max((y[a:b] - r[a]) * np.sign(r[a] - r[a - 1])))) / abs(r[a] - r[a - 1]) * 100.0
        for a, b in zip(edges[:-1], edges[1:], strict=True)
    ]
    return ovs, b2_end[0]


def test_a_seal_s_later_steps_overshoot_less():
    """Draw #9 (lip seal, 8.2 kg, -10 mm square): b2 when the caution ends 0.0134 (2.6x below b2_0) and the first
    free step 94 % past without the hold; held, b2 there stays within 20 % of b2_0 and no step passes 30 %
    (measured 21 %); its first step within 1 % either way."""
    d = plants(40)[9]
    assert d["cyl"] == "lip-seal"
    held, b2_held = _square(d, cautious_seal_hold=True)
    old, b2_old = _square(d, cautious_seal_hold=False)
    b2_0 = SelfTuningController(sample_time_s=d["sample_time"]).config.b2_0
    assert max(old[1:]) > 80.0 and b2_old < 0.5 * b2_0
    assert max(held[1:]) < 30.0 and abs(b2_held / b2_0 - 1.0) < 0.2
    assert held[0] < 1.0 and old[0] < 1.0


@pytest.mark.parametrize("step_mm", [5.0, -10.0])
def test_an_air_bearing_runs_the_same_samples(step_mm):
    """The Airpel never shows the seal evidence: u' bit for bit with the hold on and off."""
    vm = ValveMap.for_rig(AIRPEL, choked=False)
    u = []
    for hold in (True, False):
        c = SelfTuningController(sample_time_s=AIRPEL.sample_time, limits_kpa=vm.limits_kpa, cautious_seal_hold=hold)
        u.append(np.asarray(simulate_run(AIRPEL, c, vm, Reference("step", step_mm), 5.0, seed=0)["u_prime_kpa"]))
    assert np.array_equal(u[0], u[1])


@pytest.mark.parametrize("bad", [1, "yes", None])
def test_a_bad_setting_is_refused(bad):
    with pytest.raises(ValueError, match="cautious_seal_hold"):
        SelfTuningController(sample_time_s=AIRPEL.sample_time, cautious_seal_hold=bad)
