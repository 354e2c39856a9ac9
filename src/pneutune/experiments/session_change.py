"""Beyond the paper: the plant changes during a session — why the paper self-tunes, and what it costs.

The paper motivates self-tuning by "the changeable nature of the system (for example due
to variations in system temperature) requiring a new plant model to be identified
periodically" (Section III-B).  Here the Airpel twin's load goes from 4.5 to 7 kg at
T1 and its supply pressure drops from 7 to 5 bar at T2, under three controllers:
- fixed pole placement with the model commissioned at 4.5 kg (old balance);
- fixed pole placement told the new true balance at each change (the best a fixed
  design can do without re-identification);
- the self-tuning controller, converged on the old plant before T1.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from pneutune.control import PAPER_POLES, PolePlacementController
from pneutune.experiments.base import Context, ExperimentResult, rms
from pneutune.experiments.fig09_12 import converged_after_s
from pneutune.experiments.runs import commission, session_str, simulate_run
from pneutune.reference import Reference
from pneutune.report.plots import Panel, Series, save_figure
from pneutune.report.tables import Line, Matrix, fmt_unit

CLAIM = (
    "After the plant changes (load 4.5 → 7 kg, then supply 7 → 5 bar) the self-tuning controller tracks "
    "better than fixed pole placement with the old model (acceptance: STR RMS error below fixed pole "
    "placement's)."
)

NEW_MASS_KG = 7.0  #: the heavier load after T1
NEW_SUPPLY_KPA = 500.0  #: the lower supply after T2 (kPa gauge)
REFERENCE = Reference("square", 5.0, 0.25)


def run(ctx: Context) -> ExperimentResult:
    """Run the three controllers through the same session change."""
    c = commission("airpel", seed=ctx.seed, quick=ctx.quick)
    params, vm, model = c.params, c.valve_map, c.model
    t1, t2, t_end = (10.0, 20.0, 30.0) if ctx.quick else (15.0, 30.0, 45.0)
    ts = params.sample_time
    k1, k2 = int(round(t1 / ts)), int(round(t2 / ts))
    true_bal: dict[int, float] = {}

    def changes(told=None):
        def on_sample(k, rig):
            if k == k1:
                rig.set_params(replace(rig.params, mass_kg=NEW_MASS_KG))
            elif k == k2:
                rig.set_params(replace(rig.params, supply_kpa=NEW_SUPPLY_KPA))
            if k in (k1, k2):
                true_bal[k] = float(rig.balance_kpa)
                if told is not None:
                    told.balance_kpa = true_bal[k]

        return on_sample

    fixed = PolePlacementController.from_model(model, PAPER_POLES, limits_kpa=vm.limits_kpa)
    told = PolePlacementController.from_model(model, PAPER_POLES, limits_kpa=vm.limits_kpa)
    stc = session_str(vm, params.sample_time)
    stc_paper = session_str(vm, params.sample_time, paper=True)
    traces = {
        "fixed": simulate_run(params, fixed, vm, REFERENCE, t_end, seed=ctx.seed, on_sample=changes()),
        "fixed_new_balance": simulate_run(params, told, vm, REFERENCE, t_end, seed=ctx.seed, on_sample=changes(told)),
        "self_tuning": simulate_run(params, stc, vm, REFERENCE, t_end, seed=ctx.seed, on_sample=changes()),
        "self_tuning_paper": simulate_run(params, stc_paper, vm, REFERENCE, t_end, seed=ctx.seed, on_sample=changes()),
    }
    err = {}
    for name, tr in traces.items():
        keep = tr["time_s"] >= t1
        err[name] = rms(tr["reference_mm"][keep] - tr["position_mm"][keep])
    st = traces["self_tuning"]
    seg = (st["time_s"] >= t1) & (st["time_s"] < t2)
    reconv = converged_after_s(st["time_s"][seg], st["balance_kpa"][seg], true_bal[k1]) - t1
    metrics = {
        "rms_error_mm_fixed": err["fixed"],
        "rms_error_mm_fixed_new_balance": err["fixed_new_balance"],
        "rms_error_mm_self_tuning": err["self_tuning"],
        "rms_error_mm_self_tuning_paper": err["self_tuning_paper"],
        "balance_reconverged_after_s": reconv,
        "balance_true_kpa_after_load_change": true_bal[k1],
        "load_change_at_s": t1,
        "supply_change_at_s": t2,
    }
    holds = bool(err["self_tuning"] < err["fixed"])
    return ExperimentResult(
        key="session_change",
        title="Beyond the paper — a session change: load 4.5 → 7 kg, then supply 7 → 5 bar",
        caption=(
            f"Airpel twin, square wave ±5 mm; load 4.5 → {NEW_MASS_KG:g} kg at t = {t1:g} s, supply 700 → "
            f"{NEW_SUPPLY_KPA:g} kPa at t = {t2:g} s. RMS errors from t = {t1:g} s to the end. The balance "
            "re-convergence time is from the load change until the estimate stays within 5 % of the new "
            "true balance."
        ),
        claim=CLAIM,
        metrics={"session_change": metrics},
        holds=holds,
        verdict=(
            f"After the load change the default self-tuner's RMS error is {fmt_unit(err['self_tuning'], 'mm')} "
            f"against {fmt_unit(err['fixed'], 'mm')} for fixed pole placement with the old model. A fixed design "
            f"told the new balance at each change reaches {fmt_unit(err['fixed_new_balance'], 'mm')}, and the "
            f"self-tuner's balance estimate is back within 5 % {fmt_unit(reconv, 's')} after the load change."
        ),
        tables=[_table(err, reconv, t1)],
        traces={k: dict(v.data) for k, v in traces.items()},
        plot=lambda r, out: _plot(r, out, t1, true_bal),
    )


_NAMES = {
    "fixed": "fixed pole placement, old model",
    "fixed_new_balance": "fixed pole placement, told the new balance",
    "self_tuning": "self-tuning (default)",
    "self_tuning_paper": "self-tuning (paper)",
}


def _table(err: dict[str, float], reconv: float, t1: float) -> dict:
    names = list(_NAMES)
    return Matrix(
        "The same session change under four controllers",
        [
            Line(f"RMS error from t = {t1:g} s", "mm"),
            Line(
                "balance estimate back within 5 % after the load change",
                "s",
                better="",
                missing="n/a: a fixed design has no estimate (the paper's self-tuner's is not judged here)",
            ),
        ],
        [Line(_NAMES[n]) for n in names],
        [[err[n] for n in names], [reconv if n == "self_tuning" else None for n in names]],
    ).to_json()


def _plot(r: ExperimentResult, out: Path, t1, true_bal) -> list[Path]:
    tr = r.traces
    t = tr["fixed"]["time_s"]
    bal = np.where(t < t1, np.nan, list(true_bal.values())[0])
    return [
        save_figure(
            out / "session_change.png",
            "Session change: fixed designs against self-tuning",
            [
                Panel(
                    [
                        Series(t, tr["fixed"]["reference_mm"], "reference", "k--"),
                        Series(t, tr["fixed"]["position_mm"], "fixed PP, old model"),
                        Series(t, tr["fixed_new_balance"]["position_mm"], "fixed PP, told new balance"),
                        Series(t, tr["self_tuning"]["position_mm"], "self-tuning (default)"),
                        Series(t, tr["self_tuning_paper"]["position_mm"], "self-tuning (paper)"),
                    ],
                    "position (mm)",
                ),
                Panel(
                    [
                        Series(t, tr["self_tuning"]["balance_kpa"], "self-tuning Bp estimate"),
                        Series(t, bal, "true balance", ":"),
                    ],
                    "balance (kPa)",
                ),
            ],
        )
    ]
