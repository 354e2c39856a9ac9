"""Issue 22: slow tracking by pulses in the C core (embedded/src/pt_pulse.c) in lockstep with the Python law
(`SelfTuningController(fine_positioning=True, fine_settings={"track_slow": True})`, `PulseTracker`): twin runs of
the Python controller, the whole preview the loop handed it recorded, replayed through the C core (its preview by
pt_str_step_preview_n) to 1e-9 in double (commands, estimates, design, the tracker's state); the slow sine engages
it, the square and the fast sine must not; the C closed loop (`run_closed_loop(impl="c")`) runs it; bad settings
refused."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_embedded import Tape, _assert_same_state

from _c_core import require_library
from pneutune.control import SelfTuningController, ValveMap
from pneutune.embedded import CSelfTuningController
from pneutune.experiments.runs import simulate_run
from pneutune.reference import Reference
from pneutune.rig import preset

require_library("double", module_level=True)

SLOW_SINE = Reference("sine", 8.0, 0.1)  # issue 22's slow sine: the tracker engages
SQUARE = Reference("square", 5.0, 0.25)  # fine positioning at rest takes the holds: the tracker must not
FAST_SINE = Reference("sine", 30.0, 0.5)  # 94 mm/s: never slow


def _kw(cylinder: str, **kwargs):
    p = preset(cylinder)
    vm = ValveMap.for_rig(p, choked=False)
    settings = {"track_slow": True, **kwargs.pop("fine", {})}
    return (
        p,
        vm,
        dict(
            sample_time_s=p.sample_time,
            limits_kpa=vm.limits_kpa,
            fine_positioning=True,
            fine_settings=settings,
            **kwargs,
        ),
    )


def _replay(cylinder: str, reference: Reference, duration_s: float, seed: int, gaps: int = 0, **kwargs):
    """A twin run of the Python law, replayed through a fresh Python and a C controller (a gap every `gaps`
    samples in both when > 0): (u C, u Python, the run's u, C, Python, tracker states C, Python)."""
    p, vm, kw = _kw(cylinder, **kwargs)
    tape = Tape(SelfTuningController(**kw))
    tr = simulate_run(p, tape, vm, reference, duration_s, seed=seed)
    c = CSelfTuningController(**kw)
    py2 = SelfTuningController(**kw)
    assert c.preview_samples == py2.preview_samples
    c.start(tape.first)
    py2.start(tape.first)
    u_c, u_py, st_c, st_py = [], [], [], []
    for k, (r, y, ahead, m) in enumerate(tape.tape):
        c.observe(m)  # the readings as the run had them (the default's friction observer)
        py2.observe(m)
        if gaps and k and k % gaps == 0:
            c.mark_gap()
            py2.mark_gap()
        if ahead is not None:
            c.preview(ahead)
            py2.preview(ahead)
        u_c.append(c.step(r, y))
        u_py.append(py2.step(r, y))
        st_c.append(c.pulse_state[:2])
        tracker = py2.pulse_tracker
        st_py.append((tracker.active, tracker.pulses))
    return np.array(u_c), np.array(u_py), np.asarray(tr.data["u_prime_kpa"]), c, py2, st_c, st_py


@pytest.mark.parametrize(
    ("cylinder", "reference", "duration_s", "seed", "kwargs", "engages"),
    [
        ("lip-seal", SLOW_SINE, 30.0, 0, {}, True),
        ("lip-seal", SLOW_SINE, 20.0, 3, {"fine": {"memory": 3, "track_lead_samples": 8, "track_window": 10}}, True),
        ("lip-seal", SLOW_SINE, 20.0, 1, {"delay_samples": 1, "fine": {"track_lead_samples": 2}}, True),
        ("lip-seal", SQUARE, 20.0, 1, {}, False),
        ("lip-seal", FAST_SINE, 20.0, 2, {}, False),
        ("airpel", SLOW_SINE, 20.0, 0, {}, False),
        ("airpel", SQUARE, 20.0, 1, {}, False),
        ("lip-seal", SLOW_SINE, 20.0, 2, {"fine": {"ramp_samples": 1, "pulse_samples": 1}}, True),
    ],
    ids=[
        "lip-seal-slow",
        "lip-seal-slow-settings",
        "lip-seal-slow-delay",
        "lip-seal-square",
        "lip-seal-fast",
        "airpel-slow",
        "airpel-square",
        "lip-seal-slow-ramp",
    ],
)
def test_lockstep_on_the_twin(cylinder, reference, duration_s, seed, kwargs, engages):
    """The C core replays the Python law's twin run to 1e-9 in double: commands, estimates, design, the tracker's
    state sample by sample, its pulses and learnt heights; it engages on the lip seal's slow sine only."""
    u_c, u_py, u_run, c, py2, st_c, st_py = _replay(cylinder, reference, duration_s, seed, **kwargs)
    np.testing.assert_array_equal(u_py, u_run)  # the replay is the run
    assert np.max(np.abs(u_c - u_py) / np.maximum(1.0, np.abs(u_py))) <= 1e-9
    assert st_c == st_py
    _assert_same_state(c, py2)
    tracker = py2.pulse_tracker
    active, pulses, h_up, h_dn = c.pulse_state
    assert (active, pulses) == (tracker.active, tracker.pulses)
    assert (h_up, h_dn) == pytest.approx(tracker.heights_kpa, rel=1e-9)
    assert (pulses > 50) == engages and (pulses == 0) == (not engages)
    assert c.fine_state[:2] == (py2.fine_law._mode, py2.fine_law.pulses)


def test_lockstep_with_gaps():
    """Samples without a measurement (mark_gap every 97 samples) hand back to the law alike in both."""
    u_c, u_py, u_run, c, py2, st_c, st_py = _replay("lip-seal", SLOW_SINE, 20.0, 4, gaps=97)
    assert np.max(np.abs(u_c - u_py) / np.maximum(1.0, np.abs(u_py))) <= 1e-9
    assert st_c == st_py and c.pulse_state[1] > 0
    _assert_same_state(c, py2)


def test_without_the_preview_it_aims_at_the_reference_now():
    """With the preview off the tracker has no reference ahead (it aims at r): still in lockstep."""
    u_c, u_py, u_run, c, py2, st_c, st_py = _replay("lip-seal", SLOW_SINE, 20.0, 0, preview=False)
    assert c.preview_samples == 0
    assert np.max(np.abs(u_c - u_py) / np.maximum(1.0, np.abs(u_py))) <= 1e-9
    assert st_c == st_py and c.pulse_state[1] > 0


def test_the_float_build_tracks_by_pulses():
    """The float build (-DPT_REAL_FLOAT) runs the same law: on the replayed slow sine it engages and pulses too."""
    require_library("float")
    p, vm, kw = _kw("lip-seal")
    tape = Tape(SelfTuningController(**kw))
    simulate_run(p, tape, vm, SLOW_SINE, 20.0, seed=0)
    c = CSelfTuningController(precision="float", **kw)
    c.start(tape.first)
    for r, y, ahead, m in tape.tape:
        c.observe(m)
        if ahead is not None:
            c.preview(ahead)
        assert math.isfinite(c.step(r, y))
    assert c.pulse_state[1] > 50


def test_the_c_loop_runs_the_tracker():
    """`run_closed_loop(impl="c")` runs the C self-tuner with the tracker, the whole preview passed per sample:
    the run is the Python loop's run on the C twin (the C controller in the Python loop) to 1e-9."""
    p, vm, kw = _kw("lip-seal")
    runs = {}
    for impl in ("python", "c"):
        ctrl = CSelfTuningController(**kw)
        tr = simulate_run(p, ctrl, vm, SLOW_SINE, 20.0, seed=0, impl=impl)
        runs[impl] = (np.asarray(tr.data["u_prime_kpa"]), ctrl.pulse_state)
    u_py, u_c = runs["python"][0], runs["c"][0]
    assert np.max(np.abs(u_c - u_py) / np.maximum(1.0, np.abs(u_py))) <= 1e-9
    assert runs["c"][1][:2] == runs["python"][1][:2] and runs["c"][1][1] > 50


def test_the_c_binding_takes_track_slow_and_refuses_what_its_arrays_cannot_hold():
    on = CSelfTuningController(fine_positioning=True, fine_settings={"track_slow": True, "track_lead_samples": 7})
    pr = on.params_readout()
    assert pr["track_slow"] == 1.0 and pr["fine_track_lead_samples"] == 7.0 and pr["fine_track_window"] == 16.0
    assert pr["fine_track_speed_mm"] == 10.0 * on.config.sample_time_s
    assert on.preview_samples == SelfTuningController(**dict(on_kwargs())).preview_samples == 7
    assert on.pulse_state == (False, 0, 25.0, 25.0)
    assert CSelfTuningController().params_readout()["track_slow"] == 0.0  # off by default, as in Python
    off = CSelfTuningController(fine_positioning=False, fine_settings={"track_slow": True})  # a part of the mode
    assert off.params_readout()["track_slow"] == 0.0 and off.preview_samples == 2
    with pytest.raises(ValueError, match=r"fine_settings.track_window must be <= 32 in the C core, got 33"):
        CSelfTuningController(fine_positioning=True, fine_settings={"track_slow": True, "track_window": 33})
    with pytest.raises(ValueError, match=r"fine_settings.track_lead_samples must be <= 16 in the C core, got 17"):
        CSelfTuningController(fine_positioning=True, fine_settings={"track_slow": True, "track_lead_samples": 17})
    with pytest.raises(ValueError, match=r"fine_settings.track_aim must be > 0"):
        CSelfTuningController(fine_positioning=True, fine_settings={"track_slow": True, "track_aim": 0.0})


def on_kwargs():
    return {"fine_positioning": True, "fine_settings": {"track_slow": True, "track_lead_samples": 7}}


def test_a_refused_preview_leaves_the_state_alone():
    """An infinite element of the preview is refused in one line, nothing stepped; the next good sample goes on."""
    c = CSelfTuningController(**on_kwargs())
    c.preview([1.0] * c.preview_samples)
    c.step(1.0, 0.0)
    before = c.samples
    bad = [1.0] * c.preview_samples
    bad[4] = math.inf
    c.preview(bad)
    with pytest.raises(ValueError, match="the reference previewed must be finite, got inf"):
        c.step(1.0, 0.0)
    assert c.samples == before
    c.preview([1.0] * c.preview_samples)
    assert math.isfinite(c.step(1.0, 0.0)) and c.samples == before + 1
