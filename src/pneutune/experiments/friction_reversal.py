"""The figure a user looks at for seal friction (issue 22): position and friction through stick-slip reversals.

On the lip-seal twin, a square wave about mid-stroke run twice from the same seed: with today's default
self-tuner (no compensation) and with the friction compensation of `pneutune.control.friction_comp` started
from a prior (``friction_coulomb_n``, the Coulomb level a session's fit gives: by default the twin's own level
at the first run's mean chamber pressures, Fc0 + kc (p1 + p2), docs/rig.md).  The figure stacks the position
against the reference and, below, the twin's friction force against the compensation's estimate (the
feed-forward plus the breakaway ramp, in N = kPa x A1 / 1000), over a window after the tuning transient.

`friction_reversal` computes the runs (numbers only); `plot_friction_reversal` draws them with the report's
plot kit.  The report hooks it in.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pneutune.control import SelfTuningController, ValveMap
from pneutune.experiments.runs import simulate_run
from pneutune.metrics import compute_metrics
from pneutune.reference import Reference
from pneutune.report.plots import Panel, Series, save_figure
from pneutune.rig import LIP_SEAL, RigParams


class _Recording(SelfTuningController):
    """The default self-tuner logging its friction compensation's output (kPa) after every step."""

    def __init__(self, **kwargs: object) -> None:
        self.applied_kpa: list[float] = []
        super().__init__(**kwargs)  # type: ignore[arg-type]

    def step(self, reference_mm: float, position_mm: float) -> float:
        """`SelfTuningController.step`, then the compensation's output logged."""
        u = super().step(reference_mm, position_mm)
        self.applied_kpa.append(self.friction.applied_kpa)
        return u


@dataclass(frozen=True)
class ReversalRun:
    """One run of `friction_reversal`, cut to its window (arrays per sample)."""

    label: str  #: "no compensation" or "compensation (prior ...)"
    time_s: np.ndarray  #: sample times (s)
    reference_mm: np.ndarray  #: the reference (mm)
    position_mm: np.ndarray  #: the twin's true position (mm)
    true_friction_n: np.ndarray  #: the twin's friction force (N, opposing upward motion; while stuck what holds)
    estimated_friction_n: np.ndarray  #: the compensation's output (N; zeros without it)
    u_prime_kpa: np.ndarray  #: the command applied (kPa)
    overshoot_pct: float  #: worst overshoot after `settle_s` (%, both ways)
    steady_error_mm: float  #: median steady error after `settle_s` (mm)


def friction_reversal(
    params: RigParams = LIP_SEAL,
    *,
    amplitude_mm: float = 2.5,
    frequency_hz: float = 0.25,
    duration_s: float = 16.0,
    window_s: tuple[float, float] = (12.0, 16.0),
    settle_s: float = 10.0,
    seed: int = 0,
    prior_n: tuple[float, float] | None = None,
) -> list[ReversalRun]:
    """The two runs (without, with the compensation) of the module docstring, each cut to `window_s`.

    `prior_n`: the (up, down) Coulomb prior in N; default the twin's level at the first run's mean p1 + p2.
    """
    vm = ValveMap.for_rig(params, choked=False)
    ref = Reference("square", amplitude_mm, frequency_hz)
    area = params.area_cap_mm2
    runs: list[ReversalRun] = []
    psum_kpa = 0.0  # mean p1 + p2 of the run without the compensation (kPa gauge)
    for with_comp in (False, True):
        kw: dict = dict(sample_time_s=params.sample_time, limits_kpa=vm.limits_kpa)
        if with_comp:
            if prior_n is None:  # the twin's Coulomb level at the pressures of the run without it (docs/rig.md)
                fc = params.coulomb_n + params.coulomb_n_per_kpa * psum_kpa
                prior_n = (fc, fc)
            kw.update(friction_coulomb_n=prior_n, friction_area_mm2=area)
        ctrl = _Recording(**kw)
        tr = simulate_run(params, ctrl, vm, ref, duration_s, seed=seed)
        applied = [kpa * area / 1e3 for kpa in ctrl.applied_kpa]
        d = tr.data
        t = np.arange(len(d["reference_mm"])) * params.sample_time
        if not with_comp:
            psum_kpa = float(np.mean(np.asarray(d["p1_kpa"]) + np.asarray(d["p2_kpa"])))
        m = compute_metrics(tr, settle_s=settle_s, stroke_mm=params.stroke_mm)
        keep = (t >= window_s[0]) & (t <= window_s[1])
        est = np.asarray(applied[: len(t)], dtype=float)
        if len(est) < len(t):
            est = np.concatenate([est, np.full(len(t) - len(est), np.nan)])
        label = (
            "no compensation (today's default)"
            if not with_comp
            else f"compensation, prior {prior_n[0]:.1f} / {prior_n[1]:.1f} N"  # type: ignore[index]
        )
        runs.append(
            ReversalRun(
                label=label,
                time_s=t[keep],
                reference_mm=np.asarray(d["reference_mm"])[keep],
                position_mm=np.asarray(d["true_position_mm"])[keep],
                true_friction_n=np.asarray(d["true_friction_n"])[keep],
                estimated_friction_n=est[keep],
                u_prime_kpa=np.asarray(d["u_prime_kpa"])[keep],
                overshoot_pct=float(max(m["overshoot_up_pct"], m["overshoot_down_pct"])),
                steady_error_mm=float(m["steady_error_mm"]),
            )
        )
    return runs


def plot_friction_reversal(runs: list[ReversalRun], path: Path) -> Path:
    """Position against the reference, and the twin's friction against the compensation's estimate, per run."""
    pos = [Series(runs[0].time_s, runs[0].reference_mm, "reference", "k--")]
    fric = []
    for run, color in zip(runs, ("tab:red", "tab:blue"), strict=False):
        tag = f"{run.label}: overshoot {run.overshoot_pct:.0f} %, steady {run.steady_error_mm:.2f} mm"
        pos.append(Series(run.time_s, run.position_mm, tag, "-", {"color": color}))
        fric.append(Series(run.time_s, run.true_friction_n, f"twin's friction, {run.label}", "-", {"color": color}))
    comp = runs[-1]
    fric.append(Series(comp.time_s, comp.estimated_friction_n, "compensation applied (N)", "--", {"color": "k"}))
    return save_figure(
        Path(path),
        "Lip seal: position and friction through stick-slip reversals",
        [Panel(pos, "position (mm)"), Panel(fric, "friction (N)")],
    )
