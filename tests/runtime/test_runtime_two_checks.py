"""Issue 24: the two checks per sample (`check_input`, `check_output`) trip exactly where the old sequence of
six to eight crossings did — same check, same reason, same sample, and every logged row the same.

The oracle is the old sample, restated here from the deprecated per-check methods (`read_row`,
`check_measurement`, the operator's poll, `check_reference`, `check_command`, `check_estimate`), run on the same
seeded twin with the same faults."""

from __future__ import annotations

import math

import pytest

from pneutune.loop import FakeClock, Runner, read_row
from pneutune.runtime.backends import SimBackend
from pneutune.runtime.session import prepare_run


class _OldSequence(Runner):
    """The sample as it was before issue 24: each check its own crossing into the supervisor."""

    def _read(self, row, t, shaper, result):
        m, trip = read_row(self.backend, self.supervisor, self.clock, row, t)  # io_ok + check_measurement
        if m is not None and shaper.observe(m.position_mm) and self.reference_origin_mm is None:
            result.start_position_mm = m.position_mm
        if trip is None and self.operator_stop is not None and not self.supervisor.tripped and self.operator_stop():
            trip = self.supervisor.force_trip("operator-stop", "operator-stop (dashboard)", t)
        return m, math.nan, trip

    def _update(self, m, r_raw, t, row, shaper):
        sup = self.supervisor
        r = shaper(t, sup.lifting_off, self.scheduler.period_s)
        row["reference_mm"] = r
        trip = sup.check_reference(r, t)
        if trip is not None:
            return math.nan, trip
        if not self._started:
            self._start_controller(m)
        if sup.lifting_off:
            self._mark_gap()
        self._preview(shaper, t)
        u_raw = self.controller.step(r, m.position_mm)
        trip = sup.check_command(u_raw, t)
        if trip is not None:
            return math.nan, trip
        u = self.valve_map.clip(u_raw)
        row["u_prime_kpa"] = u
        rejected = getattr(self.controller, "rejected_designs", None)
        if rejected is not None:
            row["rejected_designs"] = rejected
        est = getattr(self.controller, "estimate", None)
        if est is None:
            return u, None
        a1, b2, bal = float(est[0]), float(est[1]), float(est[2])
        row["a1"], row["b2"], row["balance_kpa"] = a1, b2, bal
        return u, sup.check_estimate(a1, b2, bal, t)


class _GoesWrong:
    """A controller that turns bad from sample `k` on: a NaN command, or an estimate with b2 < 0."""

    def __init__(self, inner, k: int, what: str):
        self.inner, self.k, self.what, self.n = inner, k, what, 0

    def step(self, reference_mm, position_mm):
        self.n += 1
        u = self.inner.step(reference_mm, position_mm)
        return math.nan if (self.what == "command" and self.n > self.k) else u

    @property
    def estimate(self):
        a1, b2, bal = self.inner.estimate
        return (a1, -b2 if (self.what == "estimator" and self.n > self.k) else b2, bal)

    @property
    def rejected_designs(self):
        return self.inner.rejected_designs


def _stop_after(n: int):
    polls = []

    def poll() -> bool:
        polls.append(1)
        return len(polls) > n

    return poll


#: name -> (prepare_run options, what to change on the runner)
CASES = {
    "nan-sensor": (dict(controller="p", faults=["nan:p1@1.0"]), None),
    "stuck-sensor": (dict(controller="self-tuning", faults=["stuck:position@0.5"]), None),
    "wire-break": (dict(controller="p", faults=["wire-break:p2@0.8"]), None),
    "supply-loss": (dict(controller="self-tuning", faults=["supply-loss@0.7"]), None),
    "nan-reference": (dict(controller="self-tuning"), lambda r: setattr(r, "reference", _nan_after(0.3))),
    "nan-command": (dict(controller="self-tuning"), lambda r: setattr(r, "controller", _wrap(r, 12, "command"))),
    "insane-estimate": (
        dict(controller="self-tuning"),
        lambda r: setattr(r, "controller", _wrap(r, 20, "estimator")),
    ),
    "operator-stop": (dict(controller="p"), lambda r: setattr(r, "operator_stop", _stop_after(25))),
    # a load on the bottom stop: the lift-off ramp, then free (no trip)
    "lift-off": (dict(controller="self-tuning"), lambda r: _on_the_bottom_stop(r)),
}


def _nan_after(t0: float):
    return lambda t: math.nan if t > t0 else 2.0


def _on_the_bottom_stop(runner) -> None:
    be = runner.backend
    runner.backend = SimBackend(be.params, be.config, be.safe_volts, start_position_mm=0.0)
    runner.reference = lambda t: 15.0  # from the first reading (0 mm): 15 mm up, along the lift-off ramp


def _wrap(runner, k: int, what: str):
    return _GoesWrong(runner.controller, k, what)


def _run(case: str, old: bool):
    opts, change = CASES[case]
    setup = prepare_run(reference=opts.pop("reference", "step:3"), duration_s=2.5, clock=FakeClock(), **opts)
    runner = setup.runner
    if old:
        runner.__class__ = _OldSequence
    if change is not None:
        change(runner)
    rows: list[dict] = []
    runner.on_sample = lambda row: rows.append(dict(row))
    return runner.run(), rows


#: wall-clock durations of the backend's own calls (perf_counter), not the loop's clock
_WALL = ("io_read_s", "io_write_s")


def _same(a, b) -> bool:
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_two_checks_trip_where_the_old_sequence_did(case):
    new, new_rows = _run(case, old=False)
    old, old_rows = _run(case, old=True)
    if case != "lift-off":  # a run that completes is compared too
        assert new.trip is not None, f"{case}: the fault should trip"
    assert new.trip == old.trip  # the same check, reason and sample time
    assert len(new_rows) == len(old_rows)
    for k, (a, b) in enumerate(zip(new_rows, old_rows, strict=True)):
        assert a.keys() == b.keys(), f"{case} row {k}: columns {set(a) ^ set(b)}"
        diff = [c for c in a if c not in _WALL and not _same(a[c], b[c])]
        assert not diff, f"{case} row {k}: {[(c, a[c], b[c]) for c in diff]}"
    sa, sb = new.summary(), old.summary()
    assert [k for k in sa if not _same(sa[k], sb[k])] == []
