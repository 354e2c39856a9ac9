"""The report's envelope study (issue 9, part 5): the default self-tuner over a seeded random sample of plants.

The spec is the shipped `pneutune/data/envelope.toml` (also `examples/sweeps/envelope.toml`): both
cylinders, 1-11 kg, 4-8 bar, regulator conductance x0.5-x2, LVDT noise x0-x3, Ts 20-50 ms; +-5 mm
(the lip seal +-5 or +-15 mm), 30 s, judged after 10 s by `pneutune.metrics`.  It is run twice by
the sweep engine (with ``[sweep] impl = "c"``: the whole loop in C, issue 27): as shipped (no extra
delay), and with one extra sample of transport delay in every plant that the self-tuner is told of
(``delay_samples = 1``).  Issue 9's acceptance: no hard failure without delay, at most 20 % of
the runs failing the spec; at most 5 % hard failures with the delay told.  Plants no controller can
hold (`pneutune.sweep.worker.infeasible_reason`) are listed apart.

This module lives in the sweep room (it runs the sweep engine); `pneutune.sweep` registers it as the
experiment ``envelope`` of `pneutune reproduce` (`pneutune.experiments.register_experiment`).
"""

from __future__ import annotations

import os
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from pneutune.experiments.base import Context, ExperimentResult
from pneutune.report.tables import Line, Matrix, fmt_unit
from pneutune.sweep.engine import run_sweep
from pneutune.sweep.report import _outcome, summarize
from pneutune.sweep.spec import SweepSpec, parse_spec

CLAIM = (
    "The default self-tuner positions every plant of the envelope from no knowledge (acceptance: "
    "no hard failure and <= 20 % spec failures without delay; <= 5 % hard failures with "
    "one extra sample of delay it is told of)."
)
#: Plants per study (full reproduction, quick).
RUNS = (200, 16)
#: The loop the study runs: the whole loop in C (issue 27), the same rows as the Python loop on the C twin with the
#: C self-tuner (tests/sweep) at a third of the cost.
IMPL = "c"
#: Issue 9's goals.
MAX_SPEC_RATE = 0.20
MAX_HARD_RATE_DELAY = 0.05


def envelope_spec(*, delay_told: bool = False, runs: int | None = None, impl: str | None = None) -> SweepSpec:
    """The shipped envelope spec; with `delay_told`, one extra sample of delay in every plant, told to the
    self-tuner; `impl` sets ``[sweep] impl`` (the study runs ``"c"``, `IMPL`)."""
    raw = tomllib.loads(resources.files("pneutune.data").joinpath("envelope.toml").read_text(encoding="utf-8"))
    if runs is not None:
        raw["sweep"]["runs"] = runs
    if impl is not None:
        raw["sweep"]["impl"] = impl
    if delay_told:
        raw["plant"]["delay_samples"] = 1
        raw["controllers"] = [{"name": "self-tuning", "label": "self-tuning-told-delay", "args": {"delay_samples": 1}}]
    return parse_spec(
        raw, source="pneutune/data/envelope.toml" + (" (one sample of delay, told)" if delay_told else "")
    )


def _entry(table, spec: SweepSpec) -> tuple[dict, list[dict]]:
    """(rates, worst runs) of the study's one controller."""
    [entry] = summarize(table, spec)["controllers"].values()
    rates = {
        k: entry[k]
        for k in (
            "runs",
            "infeasible",
            "errors",
            "hard_failures",
            "hard_failure_rate",
            "spec_failures",
            "spec_failure_rate",
        )
    }
    for group, r in entry.get("by_group", {}).items():
        rates[f"spec_failure_rate_{group}"] = r["spec_failure_rate"]
        rates[f"hard_failure_rate_{group}"] = r["hard_failure_rate"]
    return rates, entry["worst"]


def _worst_line(w: dict) -> str:
    """One worst case: its run id, cylinder and drawn plant, and why it failed."""
    keys = ("mass_kg", "supply_kpa", "sample_time", "friction_scale", "stribeck_velocity_mm_s")
    drawn = [f"{k} {w[k]:.3g}" for k in keys if isinstance(w.get(k), (int, float))]
    return f"{w.get('run_id')} ({', '.join([w.get('cylinder', '?'), *drawn])}): {w.get('reasons') or 'ok'}"


def run(ctx: Context) -> ExperimentResult:
    """Run both envelope studies on a local process pool and report rates and worst cases."""
    runs = RUNS[1] if ctx.quick else RUNS[0]
    workers = max(1, min(2, os.cpu_count() or 1))
    results = {}
    rows = {}
    for told in (False, True):
        spec = envelope_spec(delay_told=told, runs=runs, impl=IMPL)
        table = run_sweep(spec, workers=workers, report=False)
        rates, worst = _entry(table, spec)
        key = "envelope_delay_told" if told else "envelope"
        results[key] = (rates, worst)
        rows[key] = table.to_pylist()
    (r0, w0), (r1, w1) = results["envelope"], results["envelope_delay_told"]
    # a spec rate over the quick run's 16 plants has a spread of +-12 %: judged on the full study only
    holds = bool(
        r0["hard_failures"] == 0
        and (ctx.quick or r0["spec_failure_rate"] <= MAX_SPEC_RATE)
        and r1["hard_failure_rate"] <= MAX_HARD_RATE_DELAY
    )
    worst_bad = [w for w in w0 + w1 if w.get("reasons")][:6]
    verdict = (
        f"Without delay the default self-tuner fails hard on {r0['hard_failures']} of {r0['runs']} plants and "
        f"misses the spec on {fmt_unit(100 * r0['spec_failure_rate'], '%')} of them (goals: 0 and 20 %"
        f"{', the rate judged on the full study only' if ctx.quick else ''}). With one sample of delay it is "
        f"told of it fails hard on {fmt_unit(100 * r1['hard_failure_rate'], '%')} (goal: 5 %), and "
        f"{r0['infeasible']} plant{'' if r0['infeasible'] == 1 else 's'} no controller can hold "
        f"{'was' if r0['infeasible'] == 1 else 'were'} left out."
    )
    tables = [_rates_table(r0, r1), _worst_table(worst_bad)]
    metrics: dict[str, Any] = {"envelope": r0, "envelope_delay_told": r1}
    return ExperimentResult(
        key="envelope",
        title="Beyond the paper — the default self-tuner over the envelope of plants",
        caption=(
            f"{runs} plants drawn from the envelope (both cylinders, 1–11 kg, 4–8 bar, regulator "
            "conductance ×0.5–×2, LVDT noise ×0–×3, Ts 20–50 ms; ±5 mm, the lip seal ±5 or ±15 mm; 30 s), run "
            "by pneutune sweep with the shipped envelope.toml, as is and with one extra sample of delay the "
            "self-tuner is told of. Judged after 10 s; hard failure: diverged, stuck, stop "
            "contact after settling or a limit cycle on every level; spec: worst overshoot ≤ 25 %, median "
            "steady error ≤ 0.2 mm (Airpel) / 1.0 mm (lip seal)."
        ),
        claim=CLAIM,
        metrics=metrics,
        holds=holds,
        verdict=verdict,
        plot=lambda r, out: _plot(rows, out),
        tables=tables,
    )


def _rates_table(r0: dict, r1: dict) -> dict:
    cols = [
        Line("plants run", kind="count", better=""),
        Line("hard failures", kind="count"),
        Line("hard failures", "%"),
        Line("spec failures", kind="count"),
        Line("spec failures", "%"),
        Line("infeasible, left out", kind="count", better=""),
    ]
    cells = [
        [
            r["runs"],
            r["hard_failures"],
            100 * r["hard_failure_rate"],
            r["spec_failures"],
            100 * r["spec_failure_rate"],
            r["infeasible"],
        ]
        for r in (r0, r1)
    ]
    return Matrix(
        "The envelope's outcomes",
        [Line("no extra delay"), Line("one sample of delay, told")],
        cols,
        cells,
        better="",
        missing="no plant run",
    ).to_json()


def _worst_table(worst: list[dict]) -> dict:
    def num(w: dict, k: str, scale: float = 1.0):
        v = w.get(k)
        return v * scale if isinstance(v, (int, float)) else None

    return Matrix(
        "The worst plants, and why",
        [
            Line(
                f"run {str(w.get('run_id', '')).split('-', 1)[0]}"
                + (", delay told" if "told" in str(w.get("run_id")) else "")
            )
            for w in worst
        ],
        [
            Line("cylinder", kind="text"),
            Line("load", "kg"),
            Line("supply", "kPa"),
            Line("sample time", "ms"),
            Line("why", kind="text"),
        ],
        [
            [
                w.get("cylinder") or None,
                num(w, "mass_kg"),
                num(w, "supply_kpa"),
                num(w, "sample_time", 1e3),
                w.get("reasons") or None,
            ]
            for w in worst
        ],
        better="",
        missing="not drawn for this plant",
        folded=True,
    ).to_json()


def _plot(tables: dict[str, list[dict]], out: Path) -> list[Path]:
    import matplotlib.pyplot as plt

    from pneutune.report import plots  # noqa: F401 - selects the file-only Agg backend

    colours = {
        "ok": "#2e7d32",
        "spec failure": "#f9a825",
        "hard failure": "#c62828",
        "crashed": "#212121",
        "infeasible": "#9e9e9e",
    }
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    for ax, (key, title) in zip(
        axes, (("envelope", "no extra delay"), ("envelope_delay_told", "one sample of delay, told")), strict=True
    ):
        for outcome, colour in colours.items():
            pts = [r for r in tables[key] if _outcome(r) == outcome]
            for cyl, marker in (("airpel", "o"), ("lip-seal", "^")):
                sel = [r for r in pts if r.get("cylinder") == cyl]
                if sel:
                    ax.scatter(
                        [r["sample_time"] * 1e3 for r in sel],
                        [r["mass_kg"] for r in sel],
                        c=colour,
                        marker=marker,
                        s=22,
                        label=f"{outcome} ({cyl})",
                        edgecolors="none",
                    )
        ax.set_title(title)
        ax.set_xlabel("sample time (ms)")
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("load (kg)")
    axes[1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.suptitle("Envelope study: outcome per plant (circle: Airpel, triangle: lip seal)")
    fig.tight_layout()
    p = Path(out) / "envelope.png"
    fig.savefig(p, dpi=100)
    plt.close(fig)
    return [p]
