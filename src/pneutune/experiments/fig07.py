"""Fig. 7 of the paper: pole placement at 0.4 +- 0.1i with the model identified from Fig. 5's data.

The design solves the Diophantine equation F A + G B = Am (eq. 15) for the identified
A and B (eqs. 4-6), the paper's poles and the observer pole at the origin; the law is
the paper's error feedback of Fig. 6, told the identified balance (eq. 3).
"""

from __future__ import annotations

from pathlib import Path

from pneutune.control import PAPER_POLES, PolePlacementController
from pneutune.experiments.base import Context, ExperimentResult
from pneutune.experiments.fig05 import square_steps, updown_metrics
from pneutune.experiments.runs import IDENT_EXCITATION, commission, simulate_run
from pneutune.reference import Reference
from pneutune.report.plots import Panel, Series, save_figure
from pneutune.report.tables import fmt, fmt_unit

CLAIM = "Pole placement (poles 0.4 ± 0.1i) gives less overshoot and a shorter rise time than P control (Fig. 5)."


def run(ctx: Context) -> ExperimentResult:
    """Run Fig. 7 and compare it with Fig. 5 on the same reference."""
    c = commission("airpel", seed=ctx.seed, quick=ctx.quick)
    params, vm, model, p_trace = c.params, c.valve_map, c.model, c.trace
    ctrl = PolePlacementController.from_model(model, PAPER_POLES, limits_kpa=vm.limits_kpa)
    amp, freq, dur = IDENT_EXCITATION["airpel"]
    t_up, half = square_steps("airpel")
    duration = t_up + 2 * half + 1.0
    trace = simulate_run(params, ctrl, vm, Reference("square", amp, freq), duration, seed=ctx.seed)
    m = updown_metrics(trace, t_up, half)
    p = updown_metrics(p_trace, t_up, half)
    holds = m["overshoot_pct"] < p["overshoot_pct"] and m["rise_time_s"] < p["rise_time_s"]
    verdict = (
        f"On the upward step pole placement overshoots by {fmt_unit(m['overshoot_pct'], '%')} against P's "
        f"{fmt_unit(p['overshoot_pct'], '%')}, with a rise time of {fmt_unit(m['rise_time_s'], 's')} against "
        f"{fmt_unit(p['rise_time_s'], 's')}. Downwards it overshoots by {fmt_unit(m['overshoot_pct_down'], '%')} "
        f"against {fmt_unit(p['overshoot_pct_down'], '%')}."
    )
    return ExperimentResult(
        key="fig07",
        title="Fig. 7 — Pole placement (0.4 ± 0.1i), Airpel",
        caption=(
            f"Pole placement designed on the model identified from Fig. 5's data (a1 = {fmt(model.a1)}, "
            f"b2 = {fmt(model.b2)}, balance {fmt_unit(model.balance_kpa, 'kPa')}), observer pole at the origin, "
            "same square-wave reference as Fig. 5 (first step upward 5 mm, then downward 10 mm); "
            "P control drawn for comparison."
        ),
        claim=CLAIM,
        metrics={"fig07": m},
        holds=holds,
        verdict=verdict,
        traces={"pole_placement": dict(trace.data)},
        plot=lambda r, out: _plot(r, out, p_trace),
    )


def _plot(r: ExperimentResult, out: Path, p_trace) -> list[Path]:
    c = r.traces["pole_placement"]
    t = c["time_s"]
    tp = p_trace["time_s"]
    kp = tp <= t[-1]
    return [
        save_figure(
            out / "fig07.png",
            "Fig. 7 — Pole placement at 0.4 ± 0.1i (Airpel twin)",
            [
                Panel(
                    [
                        Series(t, c["reference_mm"], "reference", "k--"),
                        Series(t, c["position_mm"], "pole placement"),
                        Series(tp[kp], p_trace["position_mm"][kp], "P control (Fig. 5)", ":"),
                    ],
                    "position (mm)",
                ),
                Panel([Series(t, c["u_prime_kpa"], "u' pole placement")], "command u' (kPa)"),
            ],
        )
    ]
