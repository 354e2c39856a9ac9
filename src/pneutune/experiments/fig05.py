"""Fig. 5 of the paper: proportional control, Kp = 2.5 kPa/mm, Airpel cylinder.

The run is also the paper's commissioning data (Section III-B: "using data obtained from
proportional control, a plant model was calculated using least squares"): a square
wave of +-5 mm about mid-stroke, from which eq. (11) is fitted (the `identified` group
of metrics.json, used by Fig. 7).
"""

from __future__ import annotations

from pathlib import Path
from typing import TypedDict

from pneutune.experiments.base import Context, ExperimentResult, step_metrics
from pneutune.experiments.runs import IDENT_EXCITATION, commission
from pneutune.reference import STEP_DELAY_S
from pneutune.report.plots import Panel, Series, save_figure
from pneutune.report.tables import fmt, fmt_unit
from pneutune.simulation import Trace

CLAIM = (
    "P control with Kp = 2.5 gives the smallest steady-state error and fastest response of the gains tried, "
    "but a large overshoot (acceptance: overshoot > 30 %); least squares on its data gives "
    "A = 1 − 1.75z⁻¹ + 0.75z⁻², B = 0.0591z⁻² (eqs. 5–6; acceptance: a1 ∈ [−0.80, −0.70], b2 ∈ [0.047, 0.071])."
)


def square_steps(name: str) -> tuple[float, float]:
    """(first step time, half period) of the identification square wave (s)."""
    _amp, freq, _dur = IDENT_EXCITATION[name]
    return STEP_DELAY_S, 0.5 / freq


class UpDownMetrics(TypedDict):
    """`updown_metrics`: the first upward step and the downward step after it."""

    step_direction: str
    overshoot_pct: float
    rise_time_s: float
    steady_state_error_mm: float
    overshoot_pct_down: float
    rise_time_s_down: float
    steady_state_error_mm_down: float


def updown_metrics(trace: Trace, t_up: float, half: float) -> UpDownMetrics:
    """Metrics of the first upward step (at t_up) and the downward step after it, keyed for metrics.json."""
    t, y, r = trace["time_s"], trace["position_mm"], trace["reference_mm"]
    up = step_metrics(t, y, r, t_up, t_up + half)
    down = step_metrics(t, y, r, t_up + half, t_up + 2 * half)
    return {
        "step_direction": up.direction,
        "overshoot_pct": up.overshoot_pct,
        "rise_time_s": up.rise_time_s,
        "steady_state_error_mm": up.steady_state_error_mm,
        "overshoot_pct_down": down.overshoot_pct,
        "rise_time_s_down": down.rise_time_s,
        "steady_state_error_mm_down": down.steady_state_error_mm,
    }


def run(ctx: Context) -> ExperimentResult:
    """Run Fig. 5 (and the identification it feeds)."""
    c = commission("airpel", seed=ctx.seed, quick=ctx.quick)
    params, model, trace = c.params, c.model, c.trace
    t_up, half = square_steps("airpel")
    m = updown_metrics(trace, t_up, half)
    bal_true = params.nominal_balance_kpa  # the twin's true balance, M g / A1
    ident = {
        "a1": model.a1,
        "b2": model.b2,
        "balance_kpa": model.balance_kpa,
        "balance_true_kpa": bal_true,
        "sample_time_s": params.sample_time,
    }
    holds = (
        m["overshoot_pct"] > 30.0
        and -0.80 <= model.a1 <= -0.70
        and 0.047 <= model.b2 <= 0.071
        and abs(model.balance_kpa - bal_true) <= 0.05 * abs(bal_true)
    )
    verdict = (
        f"P control overshoots by {fmt_unit(m['overshoot_pct'], '%')} up and {fmt_unit(m['overshoot_pct_down'], '%')} "
        f"down with a rise time of {fmt_unit(m['rise_time_s'], 's')} up. Least squares on its data gives "
        f"a1 = {fmt(model.a1)}, b2 = {fmt(model.b2)} mm/kPa/sample² and a balance of "
        f"{fmt_unit(model.balance_kpa, 'kPa')} (true {fmt_unit(bal_true, 'kPa')}) at "
        f"Ts = {fmt_unit(params.sample_time * 1e3, 'ms')}."
    )
    return ExperimentResult(
        key="fig05",
        title="Fig. 5 — Proportional control (Kp = 2.5 kPa/mm), Airpel",
        caption=(
            "Airpel twin under P control, Kp = 2.5 kPa/mm, told the static balance; square-wave reference "
            "±5 mm about mid-stroke (the first step is upward, 5 mm; the next downward, 10 mm). The logged "
            "run is the identification data of eq. (11)."
        ),
        claim=CLAIM,
        metrics={"identified": ident, "fig05": m},
        holds=holds,
        verdict=verdict,
        traces={"p_control": dict(trace.data)},
        plot=_plot,
    )


def _plot(r: ExperimentResult, out: Path) -> list[Path]:
    c = r.traces["p_control"]
    t = c["time_s"]
    keep = t <= 9.0
    return [
        save_figure(
            out / "fig05.png",
            "Fig. 5 — P control, Kp = 2.5 kPa/mm (Airpel twin)",
            [
                Panel(
                    [
                        Series(t[keep], c["reference_mm"][keep], "reference", "k--"),
                        Series(t[keep], c["position_mm"][keep], "position (LVDT)"),
                    ],
                    "position (mm)",
                ),
                Panel([Series(t[keep], c["u_prime_kpa"][keep], "u' (balance included)")], "command u' (kPa)"),
            ],
        )
    ]
