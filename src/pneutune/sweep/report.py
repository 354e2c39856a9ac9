"""A study's summary.json and index.html: failure rates, metric distributions, worst cases.

summary.json, per controller label: ``runs`` (the plants judged), ``infeasible`` (plants no
controller can hold — the valve span lifts them by less than `worker.MIN_LIFT_HEADROOM` of their
balance — recorded but left out of every rate), ``errors``, ``hard_failures`` and
``hard_failure_rate``, ``spec_failures`` and ``spec_failure_rate`` (a hard failure or a crash
counts as a spec failure too), ``reasons`` (how many runs failed each check), ``metrics`` (per
metric over the runs that did not crash: ``median``, ``p05``, ``p95``, ``max``, ``n`` finite
values; for a flag, the fraction true), ``by_group`` (the rates per cylinder and plant delay)
and ``worst`` (the worst runs: crashed first, then hard, then spec failures, then by RMS error,
each with the command that re-runs it alone).
"""

from __future__ import annotations

import base64
import html
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from pneutune import __version__
from pneutune._json import json_safe
from pneutune.metrics import FLAG_NAMES, METRIC_NAMES
from pneutune.runtime.log import write_atomic
from pneutune.sweep.spec import PLANT_EXTRAS, SweepSpec

#: Worst runs listed per controller.
N_WORST = 5
#: Metrics drawn as histograms in index.html.
HISTOGRAMS = (
    "rms_error_mm",
    "overshoot_up_pct",
    "overshoot_down_pct",
    "steady_error_mm",
    "limit_cycle_mm",
    "ringing_kpa",
)
_OUTCOMES = (
    ("ok", "#2e7d32"),
    ("spec failure", "#f9a825"),
    ("hard failure", "#c62828"),
    ("crashed", "#212121"),
    ("infeasible", "#9e9e9e"),
)


def _outcome(row: dict) -> str:
    if row.get("infeasible"):
        return "infeasible"
    if row.get("error"):
        return "crashed"
    if row.get("hard_failure"):
        return "hard failure"
    return "spec failure" if row.get("spec_failure") else "ok"


def _reason_kind(reason: str) -> str:
    """'overshoot up 31 % > 25 %' -> 'overshoot up': the check, without its numbers."""
    return re.split(r"[\d(:]", reason, maxsplit=1)[0].strip()


def _finite(values) -> np.ndarray:
    a = np.array([v for v in values if v is not None], dtype=float)
    return a[np.isfinite(a)]


def _rates(rows: list[dict]) -> dict:
    """Counts and rates; infeasible plants (no controller can hold them) are counted apart, not in the rates."""
    infeasible = sum(1 for r in rows if r.get("infeasible"))
    rows = [r for r in rows if not r.get("infeasible")]
    n = len(rows)
    hard = sum(1 for r in rows if r["hard_failure"])
    spec = sum(1 for r in rows if r["spec_failure"])
    return {
        "runs": n,
        "infeasible": infeasible,
        "errors": sum(1 for r in rows if r.get("error")),
        "hard_failures": hard,
        "hard_failure_rate": hard / n if n else math.nan,
        "spec_failures": spec,
        "spec_failure_rate": spec / n if n else math.nan,
    }


def rerun_command(out_dir, run_id: str) -> str:
    """The shell command that re-runs one row alone and plots it."""
    return f"pneutune sweep --rerun {out_dir} {run_id} --plot {run_id}.png"


def _plant_columns(spec: SweepSpec) -> list[str]:
    cols = []
    for name, d in spec.data["plant"].items():
        if name not in PLANT_EXTRAS or name == "friction_scale":
            cols.append(f"{name}_factor" if d["scale"] else name)
    return cols


def map_axes(spec: SweepSpec) -> list[str]:
    """The two columns of the failure map: [sweep] map, else the first two sampled parameters."""
    plant = spec.data["plant"]
    names = spec.data["sweep"]["map"] or [n for n, d in plant.items() if n != "cylinder" and d["dist"] != "fixed"][:2]
    cols = [f"{n}_factor" if plant[n]["scale"] else n for n in names]
    return (cols + ["plant_id", "plant_id"])[:2] if len(cols) < 2 else cols


def summarize(table: pa.Table, spec: SweepSpec, out_dir=".") -> dict:
    """summary.json's content (module docstring) for the rows of a study."""
    rows = table.to_pylist()
    params = _plant_columns(spec)
    out: dict[str, Any] = {"pneutune": __version__, "spec": spec.source, "plants": spec.runs, "controllers": {}}
    for label in spec.labels:
        mine = [r for r in rows if r["controller"] == label]
        ran = [r for r in mine if not r.get("error")]
        entry = _rates(mine)
        reasons: dict[str, int] = {}
        for r in mine:
            for kind in {_reason_kind(x) for x in (r["reasons"] or "").split("; ") if x}:
                reasons[kind] = reasons.get(kind, 0) + 1
        entry["reasons"] = dict(sorted(reasons.items(), key=lambda kv: (-kv[1], kv[0])))  # ties by name: no set order
        metrics = {}
        for m in METRIC_NAMES:
            if m in FLAG_NAMES:
                flags = [bool(r[m]) for r in ran if r[m] is not None]
                metrics[m] = {"fraction_true": sum(flags) / len(flags) if flags else None, "n": len(flags)}
                continue
            v = _finite(r[m] for r in ran)
            metrics[m] = (
                {
                    "median": float(np.median(v)),
                    "p05": float(np.percentile(v, 5)),
                    "p95": float(np.percentile(v, 95)),
                    "max": float(np.max(v)),
                    "n": int(v.size),
                }
                if v.size
                else {"n": 0}
            )
        entry["metrics"] = metrics
        groups: dict[str, list[dict]] = {}
        for r in mine:
            groups.setdefault(f"{r['cylinder']}, delay {r['delay_samples']}", []).append(r)
        entry["by_group"] = {g: _rates(v) for g, v in sorted(groups.items(), key=lambda kv: str(kv[0]))}

        def badness(r):
            rms = r.get("rms_error_mm")
            rms = math.inf if rms is None or not math.isfinite(rms) else rms
            return (bool(r.get("error")), bool(r["hard_failure"]), bool(r["spec_failure"]), rms)

        worst = sorted([r for r in mine if not r.get("infeasible")], key=badness, reverse=True)[:N_WORST]
        entry["worst"] = [
            {
                "run_id": r["run_id"],
                "outcome": _outcome(r),
                "reasons": r["reasons"],
                "cylinder": r["cylinder"],
                "reference": r["reference"],
                "delay_samples": r["delay_samples"],
                **{p: r.get(p) for p in params},
                "rms_error_mm": r.get("rms_error_mm"),
                "rerun": rerun_command(out_dir, r["run_id"]),
            }
            for r in worst
        ]
        out["controllers"][label] = entry
    return out


# --- figures ----------------------------------------------------------------------------------


def _plots(table: pa.Table, spec: SweepSpec, out_dir: Path) -> list[tuple[Path, str]]:
    """The study's figures, each (PNG, caption): the outcomes per controller, the failure map, the histograms."""
    import matplotlib.pyplot as plt

    from pneutune.report import plots  # noqa: F401 - selects the file-only Agg backend

    rows = table.to_pylist()
    labels = spec.labels
    return [draw(plt, rows, labels, spec, out_dir) for draw in (_outcomes_plot, _failure_map, _histograms)]


def _outcomes_plot(plt, rows: list[dict], labels: list[str], spec: SweepSpec, out_dir: Path) -> tuple[Path, str]:
    """Outcomes per controller, stacked."""
    fig, ax = plt.subplots(figsize=(7.5, 1.4 + 0.45 * len(labels)))  # room for the legend above the bars
    left = np.zeros(len(labels))
    for name, colour in _OUTCOMES:
        frac = np.array(
            [np.mean([float(_outcome(r) == name) for r in rows if r["controller"] == lb] or [0.0]) for lb in labels]
        )
        ax.barh(labels, frac * 100, left=left, color=colour, label=name)
        left += frac * 100
    ax.set_xlabel("runs (%)")
    ax.set_xlim(0, 100)
    ax.legend(fontsize=8, ncol=len(_OUTCOMES), loc="lower center", bbox_to_anchor=(0.5, 1.0), frameon=False)
    ax.invert_yaxis()
    fig.tight_layout()
    p = out_dir / "outcomes.png"
    fig.savefig(p, dpi=100)
    plt.close(fig)
    return (p, "Outcome of every run per controller: ok, spec failure, hard failure, crashed.")


def _failure_map(plt, rows: list[dict], labels: list[str], spec: SweepSpec, out_dir: Path) -> tuple[Path, str]:
    """Every run over the map's two plant axes, coloured by outcome."""
    xcol, ycol = map_axes(spec)
    ncol = min(3, len(labels))
    nrow = math.ceil(len(labels) / ncol)
    legend_in = 1.9  # room on the right for the legend
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.9 * ncol + legend_in, 3.4 * nrow + 0.4), squeeze=False)
    markers = {"airpel": "o", "lip-seal": "s"}
    for ax, lb in zip(axes.flat, labels, strict=False):  # the grid may have spare axes
        mine = [r for r in rows if r["controller"] == lb]
        for name, colour in _OUTCOMES:
            for cyl, mk in markers.items():
                pts = [(r.get(xcol), r.get(ycol)) for r in mine if _outcome(r) == name and r["cylinder"] == cyl]
                pts = [(x, y) for x, y in pts if x is not None and y is not None]
                if pts:
                    x, y = zip(*pts, strict=True)
                    ax.scatter(x, y, s=16, c=colour, marker=mk, label=f"{name}, {cyl}", alpha=0.85, edgecolors="none")
        ax.set_title(lb, fontsize=10)
        ax.set_xlabel(xcol)
        ax.set_ylabel(ycol)
        ax.grid(True, alpha=0.3)
    for ax in list(axes.flat)[len(labels) :]:
        ax.axis("off")
    handles, names = [], []
    for ax in axes.flat:
        for h, n in zip(*ax.get_legend_handles_labels(), strict=True):
            if n not in names:
                handles.append(h)
                names.append(n)
    width = 3.9 * ncol + legend_in
    fig.legend(handles, names, fontsize=8, loc="center right", frameon=False)
    fig.tight_layout(rect=(0, 0, 1 - legend_in / width, 1))
    p = out_dir / "failure_map.png"
    fig.savefig(p, dpi=100)
    plt.close(fig)
    return (
        p,
        f"Failure map: every run over {xcol} and {ycol}, coloured by outcome (circles: Airpel, squares: lip seal).",
    )


def _histograms(plt, rows: list[dict], labels: list[str], spec: SweepSpec, out_dir: Path) -> tuple[Path, str]:
    """The metrics' distributions per controller."""
    fig, axes = plt.subplots(2, 3, figsize=(11, 6.2), squeeze=False)
    for ax, m in zip(axes.flat, HISTOGRAMS, strict=False):  # the grid may have spare axes
        per = {lb: _finite(r[m] for r in rows if r["controller"] == lb and not r.get("error")) for lb in labels}
        everything = np.concatenate([v for v in per.values()] + [np.zeros(0)])
        if everything.size:
            edges = np.histogram_bin_edges(everything, bins=24)
            for lb, v in per.items():
                if v.size:
                    ax.hist(v, bins=edges, histtype="step", lw=1.4, label=lb)
        ax.set_xlabel(m)
        ax.set_ylabel("runs")
        ax.grid(True, alpha=0.3)
    if axes.flat[0].get_legend_handles_labels()[0]:  # nothing to label when no run was judged
        axes.flat[0].legend(fontsize=8)
    fig.tight_layout()
    p = out_dir / "histograms.png"
    fig.savefig(p, dpi=100)
    plt.close(fig)
    return (
        p,
        "Distribution of the metrics over the runs that did not crash, per controller (definitions: pneutune.metrics).",
    )


_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}
h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}
table{border-collapse:collapse;margin:.5em 0;font-size:.92em}
td,th{border:1px solid #ccc;padding:.25em .5em;text-align:left}
th{background:#f4f4f4} img{max-width:100%;border:1px solid #eee} figcaption{font-size:.92em;color:#444}
code{background:#f2f2f2;padding:0 .2em;font-size:.9em} .na{color:#666}
"""


def _fmt(v) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else f"{v:.4g}"
    return html.escape(str(v))


def write_report(out_dir, table: pa.Table, spec: SweepSpec) -> Path:
    """Write summary.json, the PNGs and index.html of a study into `out_dir`; return index.html."""
    out_dir = Path(out_dir)
    summary = summarize(table, spec, out_dir)
    write_atomic(out_dir / "summary.json", json.dumps(json_safe(summary), indent=2) + "\n")
    figs = _plots(table, spec, out_dir)
    sw = spec.data["sweep"]
    parts = [
        "<!doctype html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>pneutune sweep — {html.escape(spec.source)}</title><style>{_CSS}</style></head><body>",
        f"<h1>Sweep: {html.escape(Path(spec.source).name)}</h1>",
        f"<p class='na'>pneutune {html.escape(__version__)} · {spec.runs} plants × {len(spec.labels)} controllers · "
        f"{sw['duration_s']:g} s per run, metrics after {sw['settle_s']:g} s · master seed {sw['seed']}</p>",
        "<p>Definitions of every metric and of hard and spec failures: the docstring of <code>pneutune.metrics</code> "
        "(docs/sweeps.md).</p>",
        "<h2>Failure rates</h2><table><tr><th>controller</th><th>runs</th><th>hard failures</th>"
        "<th>spec failures</th><th>crashed</th><th>median RMS error (mm)</th>"
        "<th>worst overshoot up / down, median (%)</th>"
        "<th>median steady error (mm)</th></tr>",
    ]
    for lb, e in summary["controllers"].items():
        med = {
            m: e["metrics"][m].get("median")
            for m in ("rms_error_mm", "overshoot_up_pct", "overshoot_down_pct", "steady_error_mm")
        }
        parts.append(
            f"<tr><td>{html.escape(lb)}</td><td>{e['runs']}</td>"
            f"<td>{e['hard_failures']} ({_fmt(100 * e['hard_failure_rate'])} %)</td>"
            f"<td>{e['spec_failures']} ({_fmt(100 * e['spec_failure_rate'])} %)</td><td>{e['errors']}</td>"
            f"<td>{_fmt(med['rms_error_mm'])}</td>"
            f"<td>{_fmt(med['overshoot_up_pct'])} / {_fmt(med['overshoot_down_pct'])}</td>"
            f"<td>{_fmt(med['steady_error_mm'])}</td></tr>"
        )
    parts.append("</table>")
    for p, caption in figs:
        data = base64.b64encode(p.read_bytes()).decode("ascii")
        parts.append(
            f"<figure><img alt='{html.escape(p.stem)}' src='data:image/png;base64,{data}'>"
            f"<figcaption>{html.escape(caption)}</figcaption></figure>"
        )
    parts.append(
        "<h2>By cylinder and plant delay</h2><table><tr><th>controller</th><th>group</th><th>runs</th>"
        "<th>hard failure rate</th><th>spec failure rate</th></tr>"
    )
    for lb, e in summary["controllers"].items():
        for g, r in e["by_group"].items():
            parts.append(
                f"<tr><td>{html.escape(lb)}</td><td>{html.escape(g)}</td><td>{r['runs']}</td>"
                f"<td>{_fmt(100 * r['hard_failure_rate'])} %</td><td>{_fmt(100 * r['spec_failure_rate'])} %</td></tr>"
            )
    parts.append("</table><h2>Worst cases</h2>")
    params = _plant_columns(spec)
    for lb, e in summary["controllers"].items():
        parts.append(
            f"<h3>{html.escape(lb)}</h3><table><tr><th>run</th><th>outcome</th><th>cylinder</th>"
            + "".join(f"<th>{html.escape(p)}</th>" for p in params)
            + "<th>why</th><th>re-run it alone</th></tr>"
        )
        for w in e["worst"]:
            parts.append(
                f"<tr><td>{html.escape(w['run_id'])}</td><td>{html.escape(w['outcome'])}</td>"
                f"<td>{html.escape(str(w['cylinder']))}</td>"
                + "".join(f"<td>{_fmt(w.get(p))}</td>" for p in params)
                + f"<td>{_fmt(w['reasons'] or '')}</td><td><code>{html.escape(w['rerun'])}</code></td></tr>"
            )
        parts.append("</table>")
    parts.append("</body></html>\n")
    index = out_dir / "index.html"
    write_atomic(index, "\n".join(parts))
    return index
