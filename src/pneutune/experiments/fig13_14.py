"""Figs. 13-14 of the paper: slow sine tracking under pole placement, lip seal and Airpel (Section IV).

Each cylinder is commissioned with its own identified model (P control on a square wave,
eq. 11); the lip seal needs a +-20 mm excitation to break free of its seal friction.
"Sine wave demand signals were used as frictional effects are more evident when a slow
variation in position is required."  These runs also feed Figs. 15-16.
"""

from __future__ import annotations

from pathlib import Path

from pneutune.control import PAPER_POLES, PolePlacementController
from pneutune.experiments.base import Context, ExperimentResult, rms
from pneutune.experiments.runs import commission, simulate_run
from pneutune.reference import Reference
from pneutune.report.plots import Panel, Series, save_figure
from pneutune.report.tables import fmt, fmt_unit

CLAIM = (
    "Under pole placement the Airpel cylinder tracks a slow sine much more smoothly than the conventional "
    "lip-seal cylinder (acceptance: lip-seal / Airpel RMS error ≥ 3)."
)

#: The slow sine of Figs. 13-14: amplitude (mm) and frequency (Hz) about mid-stroke.
SINE = Reference("sine", 8.0, 0.1)
#: Start-up time (s) left out of the RMS error: the first approach from rest.
SETTLE_S = 2.0


def sine_runs(ctx: Context) -> dict[str, dict]:
    """Both cylinders' sine runs under pole placement, each with its identified model (cached on ctx)."""

    def make():
        duration = 15.0 if ctx.quick else 30.0
        out = {}
        for name in ("lip-seal", "airpel"):
            c = commission(name, seed=ctx.seed, quick=ctx.quick)
            params, vm, model = c.params, c.valve_map, c.model
            ctrl = PolePlacementController.from_model(model, PAPER_POLES, limits_kpa=vm.limits_kpa)
            trace = simulate_run(params, ctrl, vm, SINE, duration, seed=ctx.seed)
            out[name] = {"params": params, "model": model, "trace": trace}
        return out

    return ctx.once("sine_runs", make)


def run(ctx: Context) -> ExperimentResult:
    """Run Figs. 13-14."""
    runs = sine_runs(ctx)
    err = {}
    for name, r in runs.items():
        tr = r["trace"]
        keep = tr["time_s"] >= SETTLE_S
        err[name] = rms(tr["reference_mm"][keep] - tr["position_mm"][keep])
    ratio = err["lip-seal"] / err["airpel"]
    metrics = {"rms_error_mm_lip_seal": err["lip-seal"], "rms_error_mm_airpel": err["airpel"], "rms_error_ratio": ratio}
    models = ", ".join(f"{n}: a1 = {r['model'].a1:.3f}, b2 = {r['model'].b2:.4f}" for n, r in runs.items())
    return ExperimentResult(
        key="fig13_14",
        title="Figs. 13–14 — Sine tracking under pole placement: lip seal and Airpel",
        caption=(
            f"Pole placement (0.4 ± 0.1i), each cylinder with its own identified model ({models}); reference "
            f"{SINE.amplitude_mm:g} mm at {SINE.frequency_hz:g} Hz about mid-stroke; RMS error after "
            f"t = {SETTLE_S:g} s."
        ),
        claim=CLAIM,
        metrics={"fig13_14": metrics},
        holds=bool(ratio >= 3.0),
        verdict=(
            f"Tracking the same sine, the lip-seal cylinder's RMS error is {fmt_unit(err['lip-seal'], 'mm')} against "
            f"the Airpel's {fmt_unit(err['airpel'], 'mm')}: {fmt(ratio)} times larger."
        ),
        traces={n.replace("-", "_"): dict(r["trace"].data) for n, r in runs.items()},
        plot=_plot,
        captions={
            "fig13": (
                f"Lip-seal cylinder under pole placement on its own identified model: position and reference "
                f"(top, {SINE.amplitude_mm:g} mm at {SINE.frequency_hz:g} Hz about mid-stroke) and tracking error "
                f"(bottom). The seal's stick-slip shows as flats and jumps; RMS error {err['lip-seal']:.3f} mm "
                f"after t = {SETTLE_S:g} s."
            ),
            "fig14": (
                f"Airpel cylinder, same controller design and sine: the position follows smoothly; RMS error "
                f"{err['airpel']:.3f} mm after t = {SETTLE_S:g} s ({ratio:.1f} times smaller)."
            ),
        },
    )


def _plot(r: ExperimentResult, out: Path) -> list[Path]:
    paths = []
    for key, fig, label in (("lip_seal", "fig13", "Conventional (lip-seal) cylinder"), ("airpel", "fig14", "Airpel")):
        c = r.traces[key]
        t = c["time_s"]
        paths.append(
            save_figure(
                out / f"{fig}.png",
                f"Fig. {fig[3:]} — {label}: sine wave position response",
                [
                    Panel(
                        [Series(t, c["reference_mm"], "reference", "k--"), Series(t, c["position_mm"], "position")],
                        "position (mm)",
                    ),
                    Panel([Series(t, c["reference_mm"] - c["position_mm"], "error")], "error (mm)"),
                ],
            )
        )
    return paths
