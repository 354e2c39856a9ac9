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
from pneutune.experiments.fig05 import square_steps, true_balance_kpa, updown_metrics
from pneutune.experiments.runs import IDENT_EXCITATION, commission, poor_initial_str, simulate_run
from pneutune.ident import fit_integrating_model
from pneutune.reference import Reference
from pneutune.report.plots import Panel, Series, save_figure

CLAIM = ("From a poor initial guess the self-tuning controller converges after an initial tuning transient "
         "(acceptance: balance estimate within 5 % of the true balance, converged within 10 s).")

#: Band (fraction of the true balance) the estimate must enter and stay in to count as converged.
CONVERGED_BAND = 0.05


def converged_after_s(t, estimate, true_value, band: float = CONVERGED_BAND) -> float:
    """First time after which |estimate - true| <= band*|true| for the rest of the run (nan if never)."""
    ok = np.abs(np.asarray(estimate) - true_value) <= band * abs(true_value)
    if not ok[-1]:
        return float("nan")
    bad = np.nonzero(~ok)[0]
    return float(t[0] if bad.size == 0 else t[min(bad[-1] + 1, len(t) - 1)])


def run(ctx: Context) -> ExperimentResult:
    """Run the self-tuning experiment of Figs. 9-12."""
    c = commission("airpel", seed=ctx.seed, quick=ctx.quick)
    params, vm, model = c.params, c.valve_map, c.model
    amp, freq, _ = IDENT_EXCITATION["airpel"]
    t_up, half = square_steps("airpel")
    duration = 24.0 if ctx.quick else 40.0
    ctrl = poor_initial_str(vm)
    guess = ctrl.estimate
    trace = simulate_run(params, ctrl, vm, Reference("square", amp, freq), duration, seed=ctx.seed)
    t = trace["time_s"]
    bal_true = true_balance_kpa(params, ctx.seed)
    conv = converged_after_s(t, trace["balance_kpa"], bal_true)
    # Fig. 9's numbers: the last full up/down cycle of the run, after convergence.
    k_last = int((duration - t_up - 2 * half) // (2 * half))
    m9 = updown_metrics(trace, t_up + 2 * half * k_last, half)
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
    }
    # The same batch least squares on the STR's own closed-loop data (after the first 5 s):
    # tells estimator error apart from what the model structure makes of this excitation.
    late = t >= 5.0
    own = fit_integrating_model(trace["position_mm"][late], trace["u_prime_kpa"][late])
    final["a1_batch_on_own_data"] = own.a1
    final["b2_batch_on_own_data"] = own.b2
    err_pct = 100.0 * abs(final["balance_final_kpa"] - bal_true) / abs(bal_true)
    holds = bool(err_pct <= 5.0 and np.isfinite(conv) and conv <= 10.0)
    verdict = (f"from a1 = {guess[0]:.2f}, b2 = {guess[1]:.3f}, Bp = {guess[2]:.0f} kPa: balance "
               f"{final['balance_final_kpa']:.1f} kPa vs true {bal_true:.1f} ({err_pct:.2f} % off), within 5 % "
               f"from t = {conv:.2f} s; a1 → {final['a1_final']:.3f} (batch {model.a1:.3f}), b2 → "
               f"{final['b2_final']:.4f} (batch {model.b2:.4f}); last upward step overshoot "
               f"{m9['overshoot_pct']:.1f} % (downward {m9['overshoot_pct_down']:.0f} %), rise {m9['rise_time_s']:.3f} s; "
               f"{ctrl.rejected_designs} of {ctrl.rejected_designs + ctrl.accepted_designs} redesigns refused "
               "(unstable F: the a1 estimate passed the design's margin at -0.80). Batch least squares on the "
               f"STR's own closed-loop data gives a1 = {own.a1:.3f}, b2 = {own.b2:.4f}: the estimator is right, "
               "the second-order model (7) fits this plant differently under closed-loop excitation.")
    return ExperimentResult(
        key="fig09_12",
        title="Figs. 9–12 — Self-tuning control from a poor initial guess, Airpel",
        caption=("Self-tuning controller (RLS on eq. 13, redesign by eq. 15 every sample, poles 0.4 ± 0.1i) on "
                 "the Airpel twin, square-wave reference ±5 mm about mid-stroke. Fig. 9's numbers are those of "
                 "the last upward step, after convergence. Dashed: batch least-squares values from Fig. 5's "
                 "data; dotted: the twin's true balance."),
        claim=CLAIM,
        metrics={"fig09": m9, "fig10_12": final},
        holds=holds,
        verdict=verdict,
        traces={"self_tuning": dict(trace.data)},
        plot=lambda r, out: _plot(r, out, model, bal_true),
    )


def _plot(r: ExperimentResult, out: Path, model, bal_true: float) -> list[Path]:
    c = r.traces["self_tuning"]
    t = c["time_s"]
    return [
        save_figure(out / "fig09.png", "Fig. 9 — Self-tuning position response (Airpel twin)", [
            Panel([Series(t, c["reference_mm"], "reference", "k--"), Series(t, c["position_mm"], "position")],
                  "position (mm)"),
            Panel([Series(t, c["u_prime_kpa"], "u' (balance included)")], "command u' (kPa)"),
        ]),
        save_figure(out / "fig10.png", "Fig. 10 — Self-tuning parameter a1", [
            Panel([Series(t, c["a1"], "a1 estimate")], "a1", hlines=[(model.a1, "batch LS (Fig. 5 data)", "--")])]),
        save_figure(out / "fig11.png", "Fig. 11 — Self-tuning parameter b2", [
            Panel([Series(t, c["b2"], "b2 estimate")], "b2 (mm/kPa)",
                  hlines=[(model.b2, "batch LS (Fig. 5 data)", "--")])]),
        save_figure(out / "fig12.png", "Fig. 12 — Self-tuning parameter Bp", [
            Panel([Series(t, c["balance_kpa"], "Bp estimate")], "balance Bp (kPa)",
                  hlines=[(model.balance_kpa, "batch LS (Fig. 5 data)", "--"), (bal_true, "true balance", ":")])]),
    ]
