"""The one closed loop: `run_closed_loop` is the runtime's `Runner` on a `TwinBackend`, so a simulated
run and a rig run share every step from the controller's call to the logged row."""

from __future__ import annotations

import numpy as np
import pytest

from pneutune.control import ProportionalController, SelfTuningController, ValveMap
from pneutune.loop.clock import FakeClock
from pneutune.loop.runner import Runner, Unsupervised
from pneutune.rig import AIRPEL, Rig
from pneutune.runtime.backends import LifecycleState, TwinBackend
from pneutune.simulation import run_closed_loop


def _rig(seed: int = 1) -> Rig:
    rig = Rig(AIRPEL, seed=seed)
    rig.reset(position_mm=AIRPEL.mid_stroke_mm)
    return rig


def test_run_closed_loop_goes_through_the_runner(monkeypatch):
    """Every simulated sample passes through `Runner._sample` (no second loop to drift apart)."""
    calls = []
    real = Runner._sample

    def spy(self, *args):
        calls.append(type(self.backend).__name__)
        return real(self, *args)

    monkeypatch.setattr(Runner, "_sample", spy)
    vm = ValveMap.for_rig(AIRPEL)
    tr = run_closed_loop(_rig(), ProportionalController(2.5, balance_kpa=177.0), vm, lambda t: 19.0, 1.0)
    assert calls == ["TwinBackend"] * len(tr) and len(tr) == 27


def test_the_twin_advances_once_per_command_so_runs_chain():
    """n samples leave the rig n samples on; a second run on the same rig starts where the first stopped."""
    rig = _rig()
    vm = ValveMap.for_rig(AIRPEL)
    ctrl = ProportionalController(2.5, balance_kpa=177.0, limits_kpa=vm.limits_kpa)
    tr1 = run_closed_loop(rig, ctrl, vm, lambda t: 20.0, 2.0)
    assert rig.time == pytest.approx(len(tr1) * AIRPEL.sample_time, abs=1e-12)
    y_end = rig.last_measurement.position_mm
    tr2 = run_closed_loop(rig, ctrl, vm, lambda t: 20.0, 1.0)
    assert tr2["position_mm"][0] == y_end and tr2["time_s"][0] == 0.0


def test_the_same_loop_by_hand_gives_the_same_trace():
    """Runner + TwinBackend + FakeClock + Unsupervised + origin 0 is run_closed_loop, bit for bit."""
    vm = ValveMap.for_rig(AIRPEL)
    ref = lambda t: 19.0 + (2.5 if (t % 4.0) < 2.0 else -2.5)  # noqa: E731
    make = lambda: SelfTuningController(sample_time_s=AIRPEL.sample_time, limits_kpa=vm.limits_kpa)  # noqa: E731
    tr = run_closed_loop(_rig(), make(), vm, ref, 4.0)
    rows: list[dict] = []

    class Sink:
        def write(self, row):
            rows.append(row)

        def close(self, outcome=None):
            pass

    twin = TwinBackend(_rig())
    res = Runner(
        twin,
        make(),
        vm,
        Unsupervised(),
        ref,
        duration_s=4.0,
        period_s=AIRPEL.sample_time,
        clock=FakeClock(),
        logger=Sink(),
        reference_origin_mm=0.0,
    ).run()
    assert res.ok and twin.state is LifecycleState.unconfigured
    u = np.array([r["u_prime_kpa"] for r in rows])
    assert np.array_equal(u, tr["u_prime_kpa"])
    assert np.array_equal(np.array([r["b2"] for r in rows]), tr["b2"])


def test_unsupervised_lets_a_research_run_hit_the_stop():
    """No soft limit, no trip: a reference past the stroke drives the load onto the top stop, logged to the end."""
    vm = ValveMap.for_rig(AIRPEL)
    ctrl = ProportionalController(2.5, balance_kpa=177.0, limits_kpa=vm.limits_kpa)
    tr = run_closed_loop(_rig(), ctrl, vm, lambda t: AIRPEL.stroke_mm + 10.0, 3.0)
    assert len(tr) == round(3.0 / AIRPEL.sample_time)
    assert tr["reference_mm"][0] == AIRPEL.stroke_mm + 10.0  # not clipped to soft limits
    assert tr["true_position_mm"][-1] == pytest.approx(AIRPEL.stroke_mm, abs=0.05)


def test_twin_backend_refuses_a_bad_delay():
    with pytest.raises(ValueError, match="delay_samples"):
        TwinBackend(_rig(), delay_samples=1.5)


def test_a_commissioning_goes_through_the_runner_too(monkeypatch, tmp_path):
    """Every sample of `pneutune commission` passes through `Runner._sample` (its phases are laws the runner
    drives, `pneutune.loop.phases`); the sidecar's phases tile the log's rows."""
    from pneutune.loop.phases import PhaseRunner
    from pneutune.runtime.commission import prepare_commission

    calls = []
    real = Runner._sample

    def spy(self, *args):
        calls.append(type(self).__name__)
        return real(self, *args)

    monkeypatch.setattr(Runner, "_sample", spy)
    st = prepare_commission(realtime=False, log_path=tmp_path / "c.csv")
    result = st.commissioner.run()
    st.logger.close(result.summary())
    assert result.ok and isinstance(st.commissioner.runner, PhaseRunner)
    assert calls == ["PhaseRunner"] * result.samples
    ends = [p["first_row"] + p["rows"] for p in result.phases]
    assert [p["first_row"] for p in result.phases] == [0, *ends[:-1]] and ends[-1] == result.samples
    assert all(p["start_s"] <= p["end_s"] for p in result.phases)
