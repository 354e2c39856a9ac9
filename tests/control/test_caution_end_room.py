"""Issue 36: the cautious start's "three times `cautious_travel_mm`" end on the lip seal's ±15 mm square from no
knowledge (the lockstep trip of `benchmarks/session_path.py --seeds 1`, rebuilt in process).

On the lockstep path the run starts where the last one left the load, 44.998 mm, and the approach to the centre
(40 mm) covers 4.998 mm: 2 µm short of `cautious_travel_mm` (5 mm), so the caution does not end at the approach's
end (in process from 45.003 mm it did).  It goes on through the square's first step up and, on the way down to
25 mm with the seal holding the load near 41.6 mm, the 3x rule fired with the law's target 16.1 mm from the
reference given: one jump, its robust response u' 127 -> -196 kPa two samples later with b2 at 0.019 (2.5x low),
and the load fell onto the bottom stop.  The same start from 44.95 mm in process: the 3x end at 41.0 mm, the load
down to 2.8 mm.  Now that end waits until the jump's first command step fits the
command room the braking after it needs (above the balance for a step down)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pneutune.control import _kernels as K
from pneutune.control import self_tuning as st


def _run(tmp_path: Path, start_mm: float, monkeypatch: pytest.MonkeyPatch) -> tuple[dict, list[tuple]]:
    """The ±15 mm square about 40 mm from rest at `start_mm` (`prepare_run` in process, `run --centre 40` as the
    session path runs it without a session), seed 1, 8 s; (the log, per law step (caution before, after,
    travel, the law's target before, the reference given ahead, u', the command room below and above the
    balance))."""
    from pneutune.loop.clock import FakeClock
    from pneutune.runtime.log import read_log
    from pneutune.runtime.session import prepare_run

    rec: list[tuple] = []
    law = st.SelfTuningController._law

    def recording_law(self, r, y, ra):
        h = self._hist
        c0, tp0 = float(h[K.H_CAUTIOUS]), float(h[K.H_TPREV])
        u = law(self, r, y, ra)
        bal = float(h[K.H_BAL])
        rec.append(
            (
                c0,
                float(h[K.H_CAUTIOUS]),
                float(h[K.H_TRAVEL]),
                tp0,
                ra,
                u,
                bal - self._dcfg[K.D_ULO],
                self._dcfg[K.D_UHI] - bal,
            )
        )
        return u

    monkeypatch.setattr(st.SelfTuningController, "_law", recording_law)
    log = tmp_path / "run.csv"
    setup = prepare_run(
        controller="self-tuning",
        cylinder="lip-seal",
        backend="sim",
        reference="square:15@0.25",
        duration_s=8.0,
        realtime=False,
        seed=1,
        start_position_mm=start_mm,
        centre_mm=40.0,
        clock=FakeClock(),
        log_path=log,
    )
    res = setup.runner.run()
    assert res.ok, res.trip
    return read_log(log), rec


@pytest.mark.parametrize("start_mm", [44.99, 44.95])
def test_the_3x_end_waits_for_a_jump_the_valves_can_give(tmp_path, monkeypatch, start_mm):
    d, rec = _run(tmp_path, start_mm, monkeypatch)
    cautious = np.array([r[1] for r in rec])
    travel = np.array([r[2] for r in rec])
    k_end = int(np.argmax(cautious == 0.0))
    assert cautious[k_end - 1] == 1.0 and travel[k_end] >= 15.0  # the caution ended by the 3x rule, not met
    u = np.array([r[5] for r in rec])
    # the jump handed over takes the robust response two samples later (2 + d): its step within the room the
    # braking after it needs, on the other side of the balance, to the feedback's own change over the two samples
    # (a few kPa; before this rule: -314 and -318 kPa against 258 above)
    du = u[k_end + 3] - u[k_end + 2]
    brake = rec[k_end + 3][6] if du > 0.0 else rec[k_end + 3][7]
    assert abs(du) <= brake + 10.0
    y = np.asarray(d["position_mm"], dtype=float)
    assert np.nanmin(y) > 15.0  # far from the bottom stop (before this rule: 2.8 mm from 44.95 mm)
