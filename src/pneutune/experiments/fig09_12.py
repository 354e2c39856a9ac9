"""Figs. 9-12 of the paper: the self-tuning controller from a poor initial guess (Section III-C).

Recursive least squares on psi = [y'(t-1), u'(t-2), 1] (eq. 13) estimates
theta = [-a1, b2, d] (eq. 14); the balance is Bp = -d/b2 (eq. 12); the pole-placement
design (eq. 15) is redone every sample.  Fig. 9 is the position, Figs. 10-12 the
estimates of a1, b2 and Bp against time, drawn with the batch-identified values of
Fig. 5's data and the twin's true balance.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pneutune.experiments.base import Context, ExperimentResult
from pneutune.experiments.runs import IDENT_EXCITATION, commission, poor_initial_str, simulate_run
from pneutune.factory import build_controller
from pneutune.ident import fit_integrating_model
from pneutune.metrics import compute_metrics
from pneutune.reference import Reference
from pneutune.report.plots import Panel, Series, save_figure
from pneutune.report.tables import Line, Matrix, fmt, fmt_unit

CLAIM = (
    "From a poor initial guess the self-tuning controller converges after an initial tuning transient "
    "(acceptance: balance estimate within 5 % of the true balance, converged within 10 s)."
)

#: Band (fraction of the true balance) the estimate must enter and stay in to count as converged.
CONVERGED_BAND = 0.05


def converged_after_s(t, estimate, true_value, band: float = CONVERGED_BAND) -> float:
    """First time after which |estimate - true| <= band*|true| for the rest of the run (nan if never)."""
    ok = np.abs(np.asarray(estimate) - true_value) <= band * abs(true_value)
    if not ok[-1]:
        return float("nan")
    bad = np.nonzero(~ok)[0]
    return float(t[0] if bad.size == 0 else t[min(bad[-1] + 1, len(t) - 1)])


#: What a user sees, judged on the default self-tuner after `SETTLE_S` (issue 9's nominal acceptance).
SETTLE_S = 10.0
MAX_OVERSHOOT_PCT = 10.0
GOAL = (
    "; the goal: within 10 s, and for the default at most 10 % overshoot, no stop contact after 2 s and no "
    "refused redesign after 5 s"
)


def _user_view(trace, params, bal_true: float, ctrl) -> dict[str, float]:
    """The metrics a user sees (pneutune.metrics; the rise interpolated between samples, as every figure's) plus the
    stop contacts after 2 s (`compute_metrics`' stop contact after a settle of 2 s) and refusals after 5 s."""
    m = compute_metrics(
        trace, settle_s=SETTLE_S, stroke_mm=params.stroke_mm, true_balance_kpa=bal_true, interpolate_rise=True
    )
    early = compute_metrics(trace, settle_s=2.0, stroke_mm=params.stroke_mm)
    rej_at = ctrl.last_rejected_sample
    return {
        "overshoot_up_pct": float(m["overshoot_up_pct"]),
        "overshoot_down_pct": float(m["overshoot_down_pct"]),
        "steady_error_mm": float(m["steady_error_mm"]),
        "rms_error_mm": float(m["rms_error_mm"]),
        "rise_time_s": float(m["rise_time_s"]),
        "ringing_kpa": float(m["ringing_kpa"]),
        "stop_contact_after_2s": bool(early["stop_contact_after_settle"]),
        "refused_redesigns": int(ctrl.rejected_designs),
        "refused_after_5s": int(rej_at is not None and rej_at * params.sample_time > 5.0),
        "accepted_designs": int(ctrl.accepted_designs),
    }


def run(ctx: Context) -> ExperimentResult:
    """Run the self-tuning experiment of Figs. 9-12: the paper's algorithm from its poor guess, the default beside
    it."""
    c = commission("airpel", seed=ctx.seed, quick=ctx.quick)
    params, vm, model = c.params, c.valve_map, c.model
    amp, freq, _ = IDENT_EXCITATION["airpel"]
    duration = 24.0 if ctx.quick else 40.0
    ref = Reference("square", amp, freq)
    bal_true = params.nominal_balance_kpa  # the twin's true balance, M g / A1
    ctrl = poor_initial_str(vm)
    guess = ctrl.estimate
    trace = simulate_run(params, ctrl, vm, ref, duration, seed=ctx.seed)
    default = build_controller("self-tuning", params, vm)
    trace_d = simulate_run(params, default, vm, ref, duration, seed=ctx.seed)
    paper_view = _user_view(trace, params, bal_true, ctrl)
    default_view = _user_view(trace_d, params, bal_true, default)
    final, own = _estimates(trace, trace_d, ctrl, guess, bal_true)
    conv, conv_d = final["converged_after_s"], final["default_converged_after_s"]
    err_pct = 100.0 * abs(final["balance_final_kpa"] - bal_true) / abs(bal_true)
    d = default_view
    worst_d = max(d["overshoot_up_pct"], d["overshoot_down_pct"])
    # The claim (convergence from a poor guess) and what a user sees of the default: overshoot both
    # ways, stop contact, refused redesigns.  The paper's variant is reported, not excused.
    holds = bool(
        err_pct <= 5.0
        and np.isfinite(conv)
        and conv <= 10.0
        and np.isfinite(conv_d)
        and conv_d <= 10.0
        and worst_d <= MAX_OVERSHOOT_PCT
        and not d["stop_contact_after_2s"]
        and d["refused_after_5s"] == 0
    )
    p = paper_view
    worst_p = max(p["overshoot_up_pct"], p["overshoot_down_pct"])
    verdict = (
        f"From its poor guess the paper's algorithm brings the balance estimate within 5 % of the true balance "
        f"after {fmt_unit(conv, 's')}, the default self-tuner from no knowledge "
        f"{'from its first sample' if conv_d == 0 else 'after ' + fmt_unit(conv_d, 's')}"
        f"{' (the goal: 10 s)' if holds else GOAL}. "
        f"What a user sees after {SETTLE_S:g} s differs: up to {fmt_unit(worst_p, '%')} overshoot and "
        f"{fmt(p['refused_redesigns'])} refused redesigns for the paper's algorithm, "
        f"{fmt_unit(worst_d, '%')} and {fmt(d['refused_redesigns'])} for the default."
    )
    tables = [_table(p, d, final, bal_true, model, own).to_json()]
    return ExperimentResult(
        key="fig09_12",
        title="Figs. 9–12 — Self-tuning control from a poor initial guess, Airpel",
        caption=(
            "The paper's self-tuning controller as published (RLS on eq. 13, redesign by eq. 15 every sample, "
            "poles 0.4 ± 0.1i, error feedback) from a poor initial guess, and beside it pneutune's default "
            "self-tuner from no knowledge of the plant (poles from 25 rad/s and damping 0.9, observer and "
            "integrator poles, setpoint filter), on the Airpel twin, square-wave reference ±5 mm about "
            f"mid-stroke. Overshoot, steady error and ringing are over the steps after {SETTLE_S:g} s "
            "(the definitions above). Dashed: batch least-squares values from Fig. 5's data; dotted: the twin's "
            "true balance."
        ),
        claim=CLAIM,
        metrics={"fig09": p, "fig09_default": d, "fig10_12": final},
        holds=holds,
        verdict=verdict,
        traces={"self_tuning": dict(trace.data), "self_tuning_default": dict(trace_d.data)},
        plot=lambda r, out: _plot(r, out, model, bal_true),
        tables=tables,
    )


def _estimates(trace, trace_d, ctrl, guess, bal_true: float) -> tuple[dict, object]:
    """Figs. 10-12's numbers: the final and initial estimates of both self-tuners, when their balance converged,
    and the batch least squares on the paper's STR's own closed-loop data (returned too, for the table)."""
    t = trace["time_s"]
    conv = converged_after_s(t, trace["balance_kpa"], bal_true)
    conv_d = converged_after_s(t, trace_d["balance_kpa"], bal_true)
    final = {
        "a1_final": float(trace["a1"][-1]),
        "b2_final": float(trace["b2"][-1]),
        "balance_final_kpa": float(trace["balance_kpa"][-1]),
        "balance_true_kpa": bal_true,
        "converged_after_s": conv,
        "a1_initial": guess[0],
        "b2_initial": guess[1],
        "balance_initial_kpa": guess[2],
        "rejected_designs": int(ctrl.rejected_designs),
        "accepted_designs": int(ctrl.accepted_designs),
        "default_a1_final": float(trace_d["a1"][-1]),
        "default_b2_final": float(trace_d["b2"][-1]),
        "default_balance_final_kpa": float(trace_d["balance_kpa"][-1]),
        "default_converged_after_s": conv_d,
    }
    # The same batch least squares on the STR's own closed-loop data (after the first 5 s):
    # tells estimator error apart from what the model structure makes of this excitation.
    late = t >= 5.0
    own = fit_integrating_model(trace["position_mm"][late], trace["u_prime_kpa"][late])
    final["a1_batch_on_own_data"] = own.a1
    final["b2_batch_on_own_data"] = own.b2
    return final, own


def _table(p: dict, d: dict, final: dict, bal_true: float, model, own) -> Matrix:
    """The numbers behind the verdict: the paper's self-tuner beside the default, metric by metric."""
    bal_err = [
        100.0 * abs(final[k] - bal_true) / abs(bal_true) for k in ("balance_final_kpa", "default_balance_final_kpa")
    ]
    rows = [
        (
            Line("balance within 5 % of the true balance after", "s"),
            [final["converged_after_s"], final["default_converged_after_s"]],
        ),
        (Line("balance estimate at the end, off the true balance", "%"), bal_err),
        (
            Line(f"a1 at the end (batch on Fig. 5's data {fmt(model.a1)}, on the run's own {fmt(own.a1)})", better=""),
            [final["a1_final"], final["default_a1_final"]],
        ),
        (
            Line(f"b2 at the end (batch {fmt(model.b2)})", "mm/kPa/sample²", better=""),
            [final["b2_final"], final["default_b2_final"]],
        ),
        (Line("overshoot up", "%"), [p["overshoot_up_pct"], d["overshoot_up_pct"]]),
        (Line("overshoot down", "%"), [p["overshoot_down_pct"], d["overshoot_down_pct"]]),
        (Line("steady error", "mm"), [p["steady_error_mm"], d["steady_error_mm"]]),
        (Line("RMS error", "mm"), [p["rms_error_mm"], d["rms_error_mm"]]),
        (Line("command ringing", "kPa"), [p["ringing_kpa"], d["ringing_kpa"]]),
        (Line("redesigns refused", kind="count"), [p["refused_redesigns"], d["refused_redesigns"]]),
        (
            Line("stop contact after 2 s", kind="flag", better=""),
            [p["stop_contact_after_2s"], d["stop_contact_after_2s"]],
        ),
    ]
    return Matrix(
        title="The two self-tuners on the same square wave",
        corner=f"after {SETTLE_S:g} s, unless said",
        rows=[r for r, _ in rows],
        columns=[Line("the paper's, from the poor guess"), Line("the default, from no knowledge")],
        cells=[v for _, v in rows],
        missing="never within the band to the end of the run",
        note=f"The true balance: {fmt(bal_true)} kPa (M g / A1); the estimates' starting values in the table above.",
    )


def _plot(r: ExperimentResult, out: Path, model, bal_true: float) -> list[Path]:
    c = r.traces["self_tuning"]
    dft = r.traces["self_tuning_default"]
    t = c["time_s"]
    return [
        save_figure(
            out / "fig09.png",
            "Fig. 9 — Self-tuning position response (Airpel twin)",
            [
                Panel(
                    [
                        Series(t, c["reference_mm"], "reference", "k--"),
                        Series(t, c["position_mm"], "paper's STR"),
                        Series(t, dft["position_mm"], "default STR"),
                    ],
                    "position (mm)",
                ),
                Panel(
                    [Series(t, c["u_prime_kpa"], "paper's STR"), Series(t, dft["u_prime_kpa"], "default STR")],
                    "command u' (kPa)",
                ),
            ],
        ),
        save_figure(
            out / "fig10.png",
            "Fig. 10 — Self-tuning parameter a1",
            [
                Panel(
                    [Series(t, c["a1"], "a1 estimate (paper's STR)"), Series(t, dft["a1"], "a1 estimate (default)")],
                    "a1",
                    hlines=[(model.a1, "batch LS (Fig. 5 data)", "--")],
                )
            ],
        ),
        save_figure(
            out / "fig11.png",
            "Fig. 11 — Self-tuning parameter b2",
            [
                Panel(
                    [Series(t, c["b2"], "b2 estimate (paper's STR)"), Series(t, dft["b2"], "b2 estimate (default)")],
                    "b2 (mm/kPa/sample²)",
                    hlines=[(model.b2, "batch LS (Fig. 5 data)", "--")],
                )
            ],
        ),
        save_figure(
            out / "fig12.png",
            "Fig. 12 — Self-tuning parameter Bp",
            [
                Panel(
                    [
                        Series(t, c["balance_kpa"], "Bp estimate (paper's STR)"),
                        Series(t, dft["balance_kpa"], "Bp estimate (default)"),
                    ],
                    "balance Bp (kPa)",
                    hlines=[(model.balance_kpa, "batch LS (Fig. 5 data)", "--"), (bal_true, "true balance", ":")],
                    title="the whole run",
                    height=0.8,
                ),
                Panel(
                    [
                        Series(t, c["balance_kpa"], "Bp estimate (paper's STR)"),
                        Series(t, dft["balance_kpa"], "Bp estimate (default)"),
                    ],
                    "balance Bp (kPa)",
                    hlines=[
                        (bal_true, "true balance", ":"),
                        (bal_true * (1 + CONVERGED_BAND), f"+{CONVERGED_BAND * 100:g} %", "-."),
                        (bal_true * (1 - CONVERGED_BAND), f"−{CONVERGED_BAND * 100:g} %", "-."),
                    ],
                    title=f"the convergence: ±{2 * CONVERGED_BAND * 100:g} % of the true balance",
                    ylim=(bal_true * (1 - 2 * CONVERGED_BAND), bal_true * (1 + 2 * CONVERGED_BAND)),
                ),
            ],
        ),
    ]
