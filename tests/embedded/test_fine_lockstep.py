"""Issue 22: fine positioning in the C core (embedded/src/pt_fine.c) in lockstep with the Python mode
(`SelfTuningController(fine_positioning=True)`): twin runs of the Python controller replayed through the C core
to 1e-9 (commands, estimates, design and the mode's state); the C closed loop (`run_closed_loop(impl="c")`)
runs the same mode; the friction observer (Python only) is refused by the C binding; bad settings refused."""

from __future__ import annotations

import itertools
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


def _replay(cylinder: str, amp: float, seed: int, params=None, step: bool = False, seal_hold: bool = True, **settings):
    """A 30 s square (0.25 Hz) twin run of the Python mode (`step`: 5 s, the reference held 1 s then stepped by
    `amp`), replayed through a fresh Python and a C controller (`params`: the plant, else the cylinder's preset;
    `seal_hold`: ``cautious_seal_hold``, False for the runs whose events were found before it)."""
    p = preset(cylinder) if params is None else params
    vm = ValveMap.for_rig(p, choked=False)
    kw = dict(
        sample_time_s=p.sample_time,
        limits_kpa=vm.limits_kpa,
        fine_positioning=True,
        fine_settings=settings,
        cautious_seal_hold=seal_hold,
    )
    py = SelfTuningController(**kw)
    tape = Tape(py)
    ref = Reference("step", amp) if step else Reference("square", amp, 0.25)
    tr = simulate_run(p, tape, vm, ref, 5.0 if step else 30.0, seed=seed)
    c = CSelfTuningController(**kw)
    py2 = SelfTuningController(**kw)
    c.start(tape.first)
    py2.start(tape.first)
    u_c, u_py, fine_c, fine_py = [], [], [], []
    for r, y, ahead, m in tape.tape:
        c.observe(m)  # the readings as the run had them (the default's friction observer)
        py2.observe(m)
        c.preview(ahead)
        py2.preview(ahead)
        u_c.append(c.step(r, y))
        u_py.append(py2.step(r, y))
        fine_c.append(c.fine_state[0])
        fine_py.append(py2.fine_law._mode)
    return np.array(u_c), np.array(u_py), c, py2, np.asarray(tr.data["u_prime_kpa"]), fine_c, fine_py


@pytest.mark.parametrize(
    ("cylinder", "amp", "seed", "settings"),
    [
        ("lip-seal", 5.0, 0, {}),
        ("lip-seal", 2.5, 2, {}),
        ("lip-seal", 15.0, 3, {"pulse_samples": 1, "kick": 0.3, "far_aim": 0.3, "memory": 3}),
        ("airpel", 5.0, 1, {}),
        ("lip-seal", 15.0, 1, {"range_mm": 5.0, "exit_mm": 6.0, "range_step": 0.5, "far_aim": 0.6}),
        ("lip-seal", 2.5, 1, {"range_mm": 5.0, "exit_mm": 6.0, "range_step": 0.5, "far_aim": 0.6}),
        ("lip-seal", 15.0, 0, {}),  # the stop short of the band (stop_mm) on, the default
        ("lip-seal", 2.5, 0, {"pulse_samples": 1, "ramp_samples": 1}),  # ramped edges: (h/2, h, h/2)
        ("lip-seal", 5.0, 1, {"pulse_samples": 2, "ramp_samples": 2}),  # (h/3, 2h/3, h, h, 2h/3, h/3)
        ("lip-seal", 15.0, 4, {"far_up_kpa": 6.0}),  # the far pulses' rise (opt-in)
        ("lip-seal", 15.0, 9, {}),  # a noise "move" forgotten in the first search (first_move_mm, the default)
        ("lip-seal", 15.0, 2, {"max_move_mm": 0.05, "detect_mm": 0.05}),  # the raise climbs (climb 2: x2 once)
        ("lip-seal", 2.5, 1, {"rise_samples": 1}),  # the rise ramped, the drop sharp: (h/2, h, h)
        ("lip-seal", 15.0, 2, {"rise_samples": 2, "ramp_samples": 1, "pulse_samples": 1}),  # (h/4, h/2, 3h/4, h, h/2)
        ("lip-seal", 15.0, 0, {"bracket_mm": 0.0}),  # the height bracket off (bracket_mm 0: the law before it)
        ("lip-seal", 5.0, 0, {"jump_balance": 0.5}),  # half the hold's offset along a move dropped (0: the default)
        ("lip-seal", 5.0, 0, {"jump_balance": 1.0}),  # the whole of it (a seal's session: session_prior_settings)
        ("lip-seal", 2.5, 0, {"quiet_mm": 0.05}),  # holds inside the goal's band done on the pooled noise
        # a narrower margin, the far landings (found before cautious_seal_hold: with it no hold is quiet)
        ("lip-seal", 15.0, 0, {"quiet_mm": 0.05, "quiet_sigmas": 1.0, "seal_hold": False}),
        ("lip-seal", 5.0, 1, {"quiet_mm": 0.0}),  # the quiet test off (0: the law before it)
        ("lip-seal", 2.5, 0, {"wait_target": 2}),  # the entry only with a seal known (the stuck gate's evidence)
        ("lip-seal", 2.5, 0, {"hold_start": 1}),  # the hold from the balance the start measured at rest (opt-in)
    ],
    ids=[
        "lip-seal-5",
        "lip-seal-2.5",
        "lip-seal-15-settings",
        "airpel-5",
        "lip-seal-15-reach",
        "lip-seal-2.5-reach",
        "lip-seal-15-stop",
        "lip-seal-2.5-ramp",
        "lip-seal-5-ramp2",
        "lip-seal-15-far-up",
        "lip-seal-15-first-search",
        "lip-seal-15-climb",
        "lip-seal-2.5-rise",
        "lip-seal-15-rise2-ramp",
        "lip-seal-15-no-bracket",
        "lip-seal-5-jump-half",
        "lip-seal-5-jump-whole",
        "lip-seal-2.5-quiet",
        "lip-seal-15-quiet-1-sigma",
        "lip-seal-5-no-quiet",
        "lip-seal-2.5-seal-only",
        "lip-seal-2.5-hold-start",
    ],
)
def test_lockstep_on_the_twin(cylinder, amp, seed, settings):
    """The C core replays the Python mode's twin run to 1e-9 in double: commands, estimates, design, the mode's
    state and pulses; on the lip seal it pulses (the mode acts), on the Airpel it never takes over."""
    u_c, u_py, c, py2, u_run, fine_c, fine_py = _replay(cylinder, amp, seed, **settings)
    np.testing.assert_array_equal(u_py, u_run)  # the replay is the run
    assert np.max(np.abs(u_c - u_py) / np.maximum(1.0, np.abs(u_py))) <= 1e-9
    assert fine_c == fine_py
    _assert_same_state(c, py2)
    mode, pulses, h_up, h_dn = c.fine_state
    law = py2.fine_law
    assert pulses == law.pulses
    assert (h_up, h_dn) == pytest.approx(law.heights_kpa, rel=1e-9)
    if cylinder == "lip-seal":
        assert pulses > 0
    else:
        assert pulses == 0
    if settings.get("quiet_mm", 0.0) > 0:  # the quiet test acts in the run replayed
        assert law.quiet_holds > 0


def test_lockstep_on_a_noisy_seal_s_done_holds():
    """The drift tolerance from the pooled noise (`drift_sigmas`, the default): the lip-seal sweep's #81 (LVDT noise
    x2.96), whose done holds the noise handed back as free before (`drift_sigmas` 0 on main's defaults then: free
    evidence, the mode off for the run; tests/control/test_fine_positioning.py holds that contrast), replayed through
    the C core to 1e-9; no free evidence in either."""
    from pathlib import Path

    from pneutune.sweep.spec import load_spec, sample_plant

    spec = load_spec(Path(__file__).resolve().parents[2] / "examples" / "sweeps" / "envelope-lipseal.toml")
    plant = sample_plant(spec.data, 81)
    assert plant.reference == "square:5@0.25"
    u_c, u_py, c, py2, u_run, fine_c, fine_py = _replay("lip-seal", 5.0, plant.seed, params=plant.params())
    np.testing.assert_array_equal(u_py, u_run)
    assert np.max(np.abs(u_c - u_py) / np.maximum(1.0, np.abs(u_py))) <= 1e-9
    assert fine_c == fine_py
    _assert_same_state(c, py2)
    assert py2.fine_law.free_seen == 0 and py2.fine_law.pulses > 0
    assert c.fine_state[1] == py2.fine_law.pulses


def test_lockstep_where_the_bracket_caps_a_pulse():
    """The height bracket (`bracket_mm`, the default): on the nominal lip seal's +-15 mm square (seed 0, the far
    pulses' width off: with it this 30 s run's holds need no cap) it lowers pulses the fit asked too high for, and
    the C core replays those holds to 1e-9 (the targets the moves were fired at kept through the memory's forgetting
    and length); off, the same run pulses differently."""
    u_c, u_py, c, py2, u_run, fine_c, fine_py = _replay("lip-seal", 15.0, 0, far_wide_samples=0)
    law = py2.fine_law
    assert law.config.bracket_mm == 1.0 and law.brackets > 0
    assert np.max(np.abs(u_c - u_py) / np.maximum(1.0, np.abs(u_py))) <= 1e-9
    assert fine_c == fine_py
    _assert_same_state(c, py2)
    assert c.fine_state[1] == law.pulses
    assert c.fine_state[2:] == pytest.approx(law.heights_kpa, rel=1e-9)
    u_off = _replay("lip-seal", 15.0, 0, bracket_mm=0.0, far_wide_samples=0)[1]
    assert np.max(np.abs(u_off - u_py)) > 1.0  # the capped pulses changed the run
    # each move remembered carries the target it was fired at: the square's levels, 30 mm apart
    tags = sorted({o[2] for d in (1, -1) for o in law._obs[d]})
    assert tags and all(b - a == pytest.approx(30.0) for a, b in zip(tags, tags[1:], strict=False))


@pytest.mark.parametrize(("seed", "settings"), [(8, {}), (3, {"far_wide_samples": 2, "ramp_samples": 1})])
def test_lockstep_where_far_pulses_are_wide(seed, settings):
    """The far pulses' width (`far_wide_samples`, the default 1): on the nominal lip seal's +-15 mm square a far pulse
    stays at full height `far_wide_samples` samples longer (its move not remembered), and the C core replays those
    holds to 1e-9; each wide pulse is hold + h for `pulse_samples` + `far_wide_samples` samples (with ramped edges
    too); off, the same run pulses differently."""
    u_c, u_py, c, py2, u_run, fine_c, fine_py = _replay("lip-seal", 15.0, seed, **settings)
    law = py2.fine_law
    assert law.wide_pulses > 0
    assert np.max(np.abs(u_c - u_py) / np.maximum(1.0, np.abs(u_py))) <= 1e-9
    assert fine_c == fine_py
    _assert_same_state(c, py2)
    assert c.fine_state[1] == law.pulses
    assert c.fine_state[2:] == pytest.approx(law.heights_kpa, rel=1e-9)
    cfg = law.config
    top = cfg.pulse_samples + cfg.far_wide_samples
    runs = [len(list(g)) for k, g in itertools.groupby(fine_py) if k == 2]  # samples in PULSE
    assert top + 2 * cfg.ramp_samples - 1 in runs  # a wide pulse (its first sample is fired from SETTLE)
    u_off = _replay("lip-seal", 15.0, seed, **{**settings, "far_wide_samples": 0})[1]
    assert np.max(np.abs(u_off - u_py)) > 1.0


def test_lockstep_where_a_wide_pulse_creeps():
    """Noise seed 502's +-15 mm square (docs/control.md, "A wide pulse that creeps"): the down holds' wide pulses
    crept less than a quarter of their aim and raise the height as unmoving pulses do; the C core replays the run,
    wide pulses and all, to 1e-9."""
    u_c, u_py, c, py2, u_run, fine_c, fine_py = _replay("lip-seal", 15.0, 502)
    assert np.max(np.abs(u_c - u_py) / np.maximum(1.0, np.abs(u_py))) <= 1e-9
    assert fine_c == fine_py
    _assert_same_state(c, py2)
    assert c.fine_state[2:] == pytest.approx(py2.fine_law.heights_kpa, rel=1e-9)
    assert py2.fine_law.wide_pulses > 0


def test_a_move_that_cuts_a_pulse_in_lockstep():
    """Nominal lip seal +-15 mm, seed 1: the reference's preview moves while the mode is pulsing (the pulse cut
    short, PULSE straight to TRACK, more than once), the law resumed with the hold's offset along the move dropped
    (`jump_balance` 1, a seal's session's): the C core replays it to 1e-9, and the commands after differ from the
    hand-back without it (``jump_balance`` 0, the default), which the C core replays as well."""
    runs = {}
    for jb in (1.0, 0.0):
        u_c, u_py, c, py2, u_run, fine_c, fine_py = _replay("lip-seal", 15.0, 1, seal_hold=False, jump_balance=jb)
        np.testing.assert_array_equal(u_py, u_run)
        assert np.max(np.abs(u_c - u_py) / np.maximum(1.0, np.abs(u_py))) <= 1e-9
        assert fine_c == fine_py
        _assert_same_state(c, py2)
        runs[jb] = (u_py, [k for k in range(1, len(fine_py)) if fine_py[k - 1] == 2 and fine_py[k] == 0])
    u1, cuts = runs[1.0]
    assert len(cuts) >= 2  # PULSE (2) to TRACK (0): a move cut the pulse short
    first = cuts[0]
    u0 = runs[0.0][0]
    np.testing.assert_array_equal(u1[:first], u0[:first])  # the same commands up to the first cut
    assert not np.array_equal(u1, u0)


@pytest.mark.parametrize("wait", [2, 1, 0])
def test_the_start_s_entry_waits_for_the_slewed_target_in_lockstep(wait):
    """Issue 21's start acceptance: the nominal Airpel from no knowledge, the reference held 1 s then +5 mm (seed 52).
    The C core replays the Python run to 1e-9 with the entry's wait for the law's own target (`wait_target` 1, the
    default: the mode never enters, no pulse; 2: only with a seal known, the same here) and without it (0: it enters
    behind the cautious start's slewed target and pulses once, the throw); the C closed loop gives each its
    overshoot (<= 15 % against > 100 %)."""
    u_c, u_py, c, py2, u_run, fine_c, fine_py = _replay("airpel", 5.0, 52, step=True, wait_target=wait)
    np.testing.assert_array_equal(u_py, u_run)
    assert np.max(np.abs(u_c - u_py) / np.maximum(1.0, np.abs(u_py))) <= 1e-9
    assert fine_c == fine_py
    _assert_same_state(c, py2)
    assert c.fine_state[1] == py2.fine_law.pulses == (0 if wait else 1)
    p = preset("airpel")
    vm = ValveMap.for_rig(p, choked=False)
    ctrl = CSelfTuningController(
        sample_time_s=p.sample_time, limits_kpa=vm.limits_kpa, fine_settings={"wait_target": wait}
    )
    tr = simulate_run(p, ctrl, vm, Reference("step", 5.0), 5.0, seed=52, impl="c")
    y, t = np.asarray(tr["true_position_mm"]), np.asarray(tr["time_s"])
    overshoot = float(np.max(y[t >= 1.0] - p.mid_stroke_mm - 5.0)) / 5.0 * 100.0
    assert (overshoot <= 15.0) if wait else (overshoot > 100.0)


def test_the_c_loop_runs_the_mode():
    """`run_closed_loop(impl="c")` runs the C self-tuner, fine positioning included: on the nominal lip seal its
    steady error is the mode's (<= 0.05 mm median), not the self-tuner's without it, and it pulsed."""
    from pneutune.metrics import compute_metrics

    p = preset("lip-seal")
    vm = ValveMap.for_rig(p, choked=False)
    out = {}
    for fine in (False, True):
        ctrl = CSelfTuningController(sample_time_s=p.sample_time, limits_kpa=vm.limits_kpa, fine_positioning=fine)
        tr = simulate_run(p, ctrl, vm, Reference("square", 5.0, 0.25), 30.0, seed=0, impl="c")
        out[fine] = compute_metrics(tr, settle_s=10.0, stroke_mm=p.stroke_mm)["steady_error_mm"]
        assert (ctrl.fine_state[1] > 0) == fine
    assert out[True] <= 0.05 < out[False]


def test_the_c_binding_refuses_the_python_only_observer_and_bad_settings():
    with pytest.raises(ValueError, match="fine_settings.observe_friction is Python only"):
        CSelfTuningController(fine_positioning=True, fine_settings={"observe_friction": True})
    with pytest.raises(ValueError, match="fine_settings.memory must be 1..8"):
        CSelfTuningController(fine_positioning=True, fine_settings={"memory": 9})
    default = CSelfTuningController()  # issue 22: on in the default (as SelfTuningController()), off in the paper's
    assert default.fine_state[:2] == (0, 0) and default.params_readout()["fine_positioning"] == 1.0
    assert CSelfTuningController.paper().params_readout()["fine_positioning"] == 0.0
    off = CSelfTuningController(fine_positioning=False)
    assert off.fine_state[:2] == (0, 0) and off.params_readout()["fine_positioning"] == 0.0
    on = CSelfTuningController(fine_positioning=True, fine_settings={"h0_kpa": 20.0})
    pr = on.params_readout()
    assert pr["fine_positioning"] == 1.0 and pr["fine_h0_kpa"] == 20.0 and pr["fine_rest_samples"] == 4.0
    assert pr["fine_wait_target"] == 2.0  # issue 21's start acceptance: the entry only with a seal known
    assert pr["fine_hold_start"] == 2.0  # the start's balance after a gap before the first entry, else the entry's
    assert on.fine_state == (0, 0, 20.0, 20.0)


class _GapTape(Tape):
    """A `Tape` that records the loop's gaps too (``mark_gap``: the runtime's approach holds the estimator through
    its slide) as a ``None`` entry, and passes them on."""

    def mark_gap(self) -> None:
        self.tape.append(None)  # type: ignore[arg-type]
        self.inner.mark_gap()


@pytest.mark.parametrize("hold_start", [2, 0])
def test_lockstep_after_an_approach_s_gaps(hold_start):
    """`hold_start` 2 (the default): the runtime's approach (35 mm -> the +-2.5 mm square about 40 mm, the
    estimator held through the slide: a gap a sample) before the first entry makes the start's balance the hold;
    the C core replays the run, gaps and all, to 1e-9 in double (0: the first entry's estimate, the same way)."""
    from pneutune.rig import Rig
    from pneutune.simulation import run_closed_loop

    p = preset("lip-seal")
    vm = ValveMap.for_rig(p, choked=False)
    kw = dict(
        sample_time_s=p.sample_time,
        limits_kpa=vm.limits_kpa,
        fine_positioning=True,
        fine_settings={"hold_start": hold_start},
    )
    tape = _GapTape(SelfTuningController(**kw))
    rig = Rig(p, seed=0)
    rig.reset(35.0)
    ref = Reference("square", 2.5, 0.25)
    run_closed_loop(rig, tape, vm, lambda t: 40.0 + ref(t), 12.0, approach_mm_s=10.0)
    assert any(e is None for e in tape.tape)
    c, py2 = CSelfTuningController(**kw), SelfTuningController(**kw)
    c.start(tape.first)
    py2.start(tape.first)
    u_c, u_py = [], []
    for entry in tape.tape:
        if entry is None:
            c.mark_gap()
            py2.mark_gap()
            continue
        r, y, ahead, m = entry
        c.observe(m)
        py2.observe(m)
        if ahead is not None:
            c.preview(ahead)
            py2.preview(ahead)
        u_c.append(c.step(r, y))
        u_py.append(py2.step(r, y))
    u_c, u_py = np.array(u_c), np.array(u_py)
    assert np.max(np.abs(u_c - u_py) / np.maximum(1.0, np.abs(u_py))) <= 1e-9
    _assert_same_state(c, py2)
    law = py2.fine_law
    assert law.pulses > 0 and c.fine_state[1] == law.pulses
    start_bal = law._bal_start if hold_start == 2 else math.nan
    assert (abs(law._bal - start_bal) < 1e-12) == (hold_start == 2)


#: Two heavy air-bearing plants of issue 9's envelope (benchmarks/envelope.py, seed 2024, draws 36 and 56) on which
#: the mode enters once on a winding command: on 36 its first pulse throws the load past the target, faster and
#: faster; on 56 the load drifts off under the hold (docs/control.md, "Fine positioning at rest").
HEAVY_AIRPEL = {
    "throw-36": dict(
        mass_kg=7.4340963933221325,
        supply_kpa=661.8262832490633,
        conductance_x=1.6136130387198557,
        noise_x=0.5032893736372531,
        ts=0.026795888934252145,
        seed=1188222492,
    ),
    "drift-56": dict(
        mass_kg=8.339403779246592,
        supply_kpa=677.0935267251482,
        conductance_x=0.6350505196289583,
        noise_x=0.7113941697591981,
        ts=0.029307037085059294,
        seed=274683347,
    ),
}


def heavy_airpel(mass_kg, supply_kpa, conductance_x, noise_x, ts, seed):
    """(RigParams, seed) of a heavy Airpel draw (as benchmarks/envelope.py builds them)."""
    from dataclasses import replace

    base = preset("airpel")
    p = replace(
        base,
        mass_kg=mass_kg,
        supply_kpa=supply_kpa,
        sonic_conductance_dm3_s_bar=base.sonic_conductance_dm3_s_bar * conductance_x,
        position_noise_mm=base.position_noise_mm * noise_x,
        sample_time=ts,
        substeps=max(1, round(ts / 0.0005)),
    )
    return p, seed


@pytest.mark.parametrize("name", sorted(HEAVY_AIRPEL))
def test_lockstep_on_free_evidence(name):
    """On a heavy air bearing the mode, entering without a seal known (`wait_target` 1, the entry before 2 became
    the default), hands back on free evidence and stays off: the C core replays it to 1e-9 (commands, the mode's
    state trace, estimates and design)."""
    p, seed = heavy_airpel(**HEAVY_AIRPEL[name])
    u_c, u_py, c, py2, u_run, fine_c, fine_py = _replay("airpel", 5.0, seed, params=p, wait_target=1)
    np.testing.assert_array_equal(u_py, u_run)
    assert np.max(np.abs(u_c - u_py) / np.maximum(1.0, np.abs(u_py))) <= 1e-9
    assert fine_c == fine_py
    _assert_same_state(c, py2)
    law = py2.fine_law
    assert law.free_seen == 1  # free evidence seen once (free_evidence 1): the mode is off for the rest of the run
    # 36: handed back after its one pulse (thrown); 56: from the hold, before any pulse (drifted off)
    assert law.pulses == (1 if name.startswith("throw") else 0) == c.fine_state[1]
    last_fine = max(i for i, m in enumerate(fine_py) if m != 0)
    assert all(m == 0 for m in fine_c[last_fine + 1 :])


#: Lip-seal envelope draws (benchmarks/friction_comp.py --envelope 40): seed 2022's draw 12 (friction x1.76, 6.5 kg,
#: +-15 mm: `entry_floor` raises its heights at entry) and seed 7's draw 30 (4.8 kg at 24 ms, +-5 mm: a seal's slip
#: after moves at rest, which the throw test no longer counts as free evidence).
SEALS = {
    "high-friction-12": (
        dict(
            mass_kg=6.494494033674496,
            supply_kpa=565.3819975894219,
            conductance_x=1.4262494784946445,
            friction_x=1.7557233661157525,
            stribeck_velocity_mm_s=2.1053054102599824,
            noise_x=2.2366806631253775,
            ts=0.036839919888405986,
        ),
        15.0,
        1398429710,
    ),
    "fast-seal-30": (
        dict(
            mass_kg=4.793196242525677,
            supply_kpa=501.1098201537227,
            conductance_x=0.9414915815039927,
            friction_x=1.243570093129147,
            stribeck_velocity_mm_s=1.3537322950857555,
            noise_x=1.1417542905016282,
            ts=0.02401163566515568,
        ),
        5.0,
        1422592428,
    ),
}


def envelope_seal(mass_kg, supply_kpa, conductance_x, friction_x, stribeck_velocity_mm_s, noise_x, ts):
    """The RigParams of a lip-seal envelope draw (as benchmarks/friction_comp.py builds them)."""
    from dataclasses import replace

    from pneutune.sweep.spec import scale_friction

    base = preset("lip-seal")
    return replace(
        scale_friction(base, friction_x),
        mass_kg=mass_kg,
        supply_kpa=supply_kpa,
        sonic_conductance_dm3_s_bar=base.sonic_conductance_dm3_s_bar * conductance_x,
        stribeck_velocity_mm_s=stribeck_velocity_mm_s,
        position_noise_mm=base.position_noise_mm * noise_x,
        sample_time=ts,
        substeps=max(1, round(ts / 0.0005)),
    )


@pytest.mark.parametrize(
    ("name", "settings"),
    [("high-friction-12", {}), ("high-friction-12", {"entry_floor": 0.0}), ("fast-seal-30", {})],
    ids=["high-friction-floor", "high-friction-floor-off", "fast-seal"],
)
def test_lockstep_on_envelope_seals(name, settings):
    """Lip-seal envelope draws: `entry_floor` raising the heights at entry (1, the default) or not (0), and a seal's
    slip after moves at rest kept in the mode (no free evidence); the C core replays each to 1e-9."""
    plant, amp, seed = SEALS[name]
    p = envelope_seal(**plant)
    u_c, u_py, c, py2, u_run, fine_c, fine_py = _replay("lip-seal", amp, seed, params=p, **settings)
    np.testing.assert_array_equal(u_py, u_run)
    assert np.max(np.abs(u_c - u_py) / np.maximum(1.0, np.abs(u_py))) <= 1e-9
    assert fine_c == fine_py
    _assert_same_state(c, py2)
    law = py2.fine_law
    assert c.fine_state[1] == law.pulses > 0
    assert c.fine_state[2:] == pytest.approx(law.heights_kpa, rel=1e-9)
    if name.startswith("fast"):
        assert law.free_seen == 0


@pytest.mark.parametrize("lim", [6.0, 0.0])
def test_lockstep_where_the_entry_s_hold_is_bounded(lim):
    """The entry's hold within `entry_jump_kpa` of the law's command the sample before (6, the default; 0: off, the
    entry before): an envelope lip seal (4242 #2 of the squares from the first sample, `plant_from_options`' plant)
    whose cautious start ends with a ~5 mm jump of the law's target, the mode entering on the law's response.  The C
    core replays the Python run to 1e-9 either way, and the bound acts in the run with it."""
    from pneutune.experiments.cli_simulate import plant_from_options

    p, _, _ = plant_from_options(
        "lip-seal", mass_kg=6.12, supply_kpa=663.0, conductance_scale=1.86, noise_scale=2.75, sample_time_s=0.0416
    )
    u_c, u_py, c, py2, u_run, fine_c, fine_py = _replay(
        "lip-seal", 10.0, 404, params=p, seal_hold=False, entry_jump_kpa=lim
    )
    np.testing.assert_array_equal(u_py, u_run)
    assert np.max(np.abs(u_c - u_py) / np.maximum(1.0, np.abs(u_py))) <= 1e-9
    assert fine_c == fine_py
    _assert_same_state(c, py2)
    assert c.fine_state[1] == py2.fine_law.pulses
    assert (py2.fine_law.entry_bounds >= 1) if lim else (py2.fine_law.entry_bounds == 0)
    assert c.params_readout()["fine_entry_jump_kpa"] == lim


@pytest.mark.parametrize("step_kpa", [1.0, 0.0])
def test_lockstep_where_pulses_back_climb_at_a_level_unlearnt(step_kpa):
    """An unmoving pulse whose direction has no move remembered at this hold level raises `level_step_kpa` more
    (1, the default; 0: off, the law before): the nominal lip seal's +-15 mm square (seed 404), whose pulses back
    start from heights learnt at the other level.  The C core replays the Python run to 1e-9 either way, and the
    raise acts in the run with it."""
    u_c, u_py, c, py2, u_run, fine_c, fine_py = _replay("lip-seal", 15.0, 404, level_step_kpa=step_kpa)
    np.testing.assert_array_equal(u_py, u_run)
    assert np.max(np.abs(u_c - u_py) / np.maximum(1.0, np.abs(u_py))) <= 1e-9
    assert fine_c == fine_py
    _assert_same_state(c, py2)
    assert c.fine_state[1] == py2.fine_law.pulses
    assert c.fine_state[2:] == pytest.approx(py2.fine_law.heights_kpa, rel=1e-9)
    assert (py2.fine_law.level_raises >= 1) if step_kpa else (py2.fine_law.level_raises == 0)
    assert c.params_readout()["fine_level_step_kpa"] == step_kpa
