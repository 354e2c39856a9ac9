"""Beyond the paper: the design's stability margin, observer at the origin against an observer polynomial.

For a1 = -0.75 and poles 0.4 +- 0.1i the minimal Diophantine solution has F = 1 + 0.95 z^-1:
a controller pole at -0.95, so the command rings at the Nyquist frequency and sensor noise
becomes valve chatter (docs/control.md).  The same poles with an observer polynomial
(a pole at OBSERVER_POLE instead of the origin) move that root inward.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pneutune.control import PAPER_POLES, PolePlacementController
from pneutune.experiments.base import Context, ExperimentResult, rms
from pneutune.experiments.fig05 import square_steps, updown_metrics
from pneutune.experiments.runs import IDENT_EXCITATION, commission, poor_initial_str, simulate_run
from pneutune.reference import Reference
from pneutune.report.plots import Panel, Series, save_figure
from pneutune.report.tables import Line, Matrix, fmt, fmt_unit

#: The observer pole of the alternative design (z-plane, real).
OBSERVER_POLE = 0.5

CLAIM = (
    "Question beyond the paper: does an observer polynomial calm the paper's Nyquist-ringing command "
    "(RMS of the command's sample-to-sample change) without spoiling the response?"
)


def run(ctx: Context) -> ExperimentResult:
    """Run both designs on the same reference and compare command ringing and response."""
    c = commission("airpel", seed=ctx.seed, quick=ctx.quick)
    params, vm, model = c.params, c.valve_map, c.model
    amp, freq, _ = IDENT_EXCITATION["airpel"]
    t_up, half = square_steps("airpel")
    duration = t_up + 4 * half
    designs = {"origin": (), "observer": (OBSERVER_POLE,)}
    traces, metrics = {}, {}
    for name, obs in designs.items():
        ctrl = PolePlacementController.from_model(model, PAPER_POLES, observer_poles=obs, limits_kpa=vm.limits_kpa)
        tr = simulate_run(params, ctrl, vm, Reference("square", amp, freq), duration, seed=ctx.seed)
        traces[name] = tr
        m = updown_metrics(tr, t_up, half)
        metrics[f"command_ringing_rms_kpa_{name}"] = rms(np.diff(tr["u_prime_kpa"]))
        metrics[f"overshoot_pct_{name}"] = m["overshoot_pct"]
        metrics[f"rise_time_s_{name}"] = m["rise_time_s"]
        metrics[f"overshoot_pct_down_{name}"] = m["overshoot_pct_down"]
        metrics[f"controller_pole_{name}"] = float(-ctrl.F[1]) if len(ctrl.F) == 2 else float("nan")
    metrics["observer_pole"] = OBSERVER_POLE
    # The same question for the self-tuner: at the paper's design its a1 estimate drifts past
    # the margin (-0.80) on this plant and redesigns are refused; with the observer they are not.
    for name, obs in designs.items():
        stc = poor_initial_str(vm, observer_poles=obs)
        tr = simulate_run(params, stc, vm, Reference("square", amp, freq), 2 * duration, seed=ctx.seed)
        traces[f"self_tuning_{name}"] = tr
        m = updown_metrics(tr, t_up + 4 * half, half)
        metrics[f"str_command_ringing_rms_kpa_{name}"] = rms(np.diff(tr["u_prime_kpa"]))
        metrics[f"str_overshoot_pct_down_{name}"] = m["overshoot_pct_down"]
        metrics[f"str_a1_final_{name}"] = float(tr["a1"][-1])
        metrics[f"str_rejected_designs_{name}"] = int(stc.rejected_designs)
    calmer = metrics["command_ringing_rms_kpa_observer"] < metrics["command_ringing_rms_kpa_origin"]
    return ExperimentResult(
        key="design_margin",
        title="Beyond the paper — design margin: observer at the origin vs an observer polynomial",
        caption=(
            f"Pole placement at 0.4 ± 0.1i on the identified Airpel model, observer pole at the origin (the "
            f"paper) and at {OBSERVER_POLE:g}; square wave ±5 mm. Ringing = RMS of the command's "
            "sample-to-sample change over the whole run. Step numbers are for the first upward step; the "
            "self-tuning rows start from Figs. 9-12's poor guess and are measured on the last cycle."
        ),
        claim=CLAIM,
        metrics={"design_margin": metrics},
        holds=None,
        verdict=(
            f"The observer pole at {OBSERVER_POLE:g} calms the fixed design's command ringing from "
            f"{fmt_unit(metrics['command_ringing_rms_kpa_origin'], 'kPa')} to "
            f"{fmt_unit(metrics['command_ringing_rms_kpa_observer'], 'kPa')}"
            f"{'' if calmer else ' — it does not: the ringing is not lower'}, for an upward overshoot of "
            f"{fmt_unit(metrics['overshoot_pct_observer'], '%')} against "
            f"{fmt_unit(metrics['overshoot_pct_origin'], '%')}. "
            f"On the self-tuner from the poor guess it takes the refused redesigns from "
            f"{fmt(metrics['str_rejected_designs_origin'])} to {fmt(metrics['str_rejected_designs_observer'])}."
        ),
        tables=[_table(metrics)],
        traces={k: dict(v.data) for k, v in traces.items()},
        plot=_plot,
    )


def _table(m: dict) -> dict:
    rows = [
        (Line("fixed design: command ringing", "kPa"), "command_ringing_rms_kpa"),
        (Line("fixed design: overshoot, first step up", "%"), "overshoot_pct"),
        (Line("fixed design: overshoot, first step down", "%"), "overshoot_pct_down"),
        (Line("fixed design: rise time, first step up", "s"), "rise_time_s"),
        (
            Line("fixed design: controller pole (root of F)", better="", missing="F has no single root"),
            "controller_pole",
        ),
        (Line("self-tuner: command ringing", "kPa"), "str_command_ringing_rms_kpa"),
        (Line("self-tuner: overshoot down, last cycle", "%"), "str_overshoot_pct_down"),
        (Line("self-tuner: redesigns refused", kind="count"), "str_rejected_designs"),
        (Line("self-tuner: a1 at the end", better=""), "str_a1_final"),
    ]
    return Matrix(
        "Observer at the origin against an observer polynomial",
        [r for r, _ in rows],
        [Line("observer at the origin (the paper)"), Line(f"observer pole at {OBSERVER_POLE:g}")],
        [[m[f"{k}_origin"], m[f"{k}_observer"]] for _, k in rows],
    ).to_json()


def _plot(r: ExperimentResult, out: Path) -> list[Path]:
    o, b = r.traces["origin"], r.traces["observer"]
    t = o["time_s"]
    return [
        save_figure(
            out / "design_margin.png",
            "Design margin: observer at the origin vs observer polynomial",
            [
                Panel(
                    [
                        Series(t, o["reference_mm"], "reference", "k--"),
                        Series(t, o["position_mm"], "observer at origin"),
                        Series(t, b["position_mm"], f"observer at {OBSERVER_POLE:g}"),
                    ],
                    "position (mm)",
                ),
                Panel(
                    [
                        Series(t, o["u_prime_kpa"], "observer at origin"),
                        Series(t, b["u_prime_kpa"], f"observer at {OBSERVER_POLE:g}"),
                    ],
                    "command u' (kPa)",
                ),
            ],
        )
    ]
