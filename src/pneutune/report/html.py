"""The reproduction's outputs: one self-contained index.html, metrics.json and a CSV per trace."""

from __future__ import annotations

import base64
import html
import json
import math
from pathlib import Path

import numpy as np

from pneutune import __version__
from pneutune.experiments.base import ExperimentResult

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,sans-serif;max-width:1000px;margin:2em auto;padding:0 1em;color:#222}
h1{margin-bottom:.2em} h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}
table{border-collapse:collapse;margin:.5em 0} td,th{border:1px solid #ccc;padding:.25em .6em;text-align:left}
th{background:#f4f4f4} .ok{color:#0a7a2f;font-weight:600} .no{color:#b00020;font-weight:600}
.na{color:#666} figure{margin:1em 0} img{max-width:100%;border:1px solid #eee}
figcaption{font-size:.92em;color:#444} .claim{background:#f7f7fb;border-left:4px solid #88a;padding:.4em .8em}
code{background:#f2f2f2;padding:0 .2em}
"""

DEFINITIONS = (
    "Overshoot: peak excursion past the new reference, in % of the travel from the position at the step. "
    "Rise time: 10 % to 90 % of that travel. Steady-state error: |mean position over the last quarter of the "
    "step's window − reference|. RMS error: root mean square of reference − measured position. "
    "Up = lifting the load (filling the cap-side chamber); down = lowering it. Positions in mm from the bottom "
    "of the stroke, pressures in kPa gauge, forces in N, time in s."
)


def _badge(holds: bool | None) -> str:
    if holds is None:
        return '<span class="na">no claim to test</span>'
    return '<span class="ok">holds</span>' if holds else '<span class="no">does not hold</span>'


def _fmt(v) -> str:
    if isinstance(v, float):
        return "nan" if math.isnan(v) else f"{v:.4g}"
    return html.escape(str(v))


def _json_safe(obj):
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (np.floating, float)):
        return None if not math.isfinite(float(obj)) else float(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def write_traces(results: list[ExperimentResult], out: Path) -> list[Path]:
    """Write each trace as traces/<experiment>_<name>.csv; return the paths."""
    d = out / "traces"
    d.mkdir(parents=True, exist_ok=True)
    paths = []
    for r in results:
        for name, cols in r.traces.items():
            keys = list(cols)
            n = max(len(np.atleast_1d(cols[k])) for k in keys)
            arr = np.full((n, len(keys)), np.nan)  # a shorter column ends in NaN
            for j, k in enumerate(keys):
                col = np.atleast_1d(np.asarray(cols[k], dtype=float))
                arr[: len(col), j] = col
            p = d / f"{r.key}_{name}.csv"
            np.savetxt(p, arr, delimiter=",", header=",".join(keys), comments="", fmt="%.8g")
            paths.append(p)
    return paths


def write_metrics(results: list[ExperimentResult], out: Path, extra: dict | None = None) -> Path:
    """metrics.json: every result's groups merged, plus `extra` (run information)."""
    merged: dict[str, dict] = {}
    for r in results:
        for group, vals in r.metrics.items():
            merged.setdefault(group, {}).update(vals)
    if extra:
        merged["run"] = extra
    p = out / "metrics.json"
    p.write_text(json.dumps(_json_safe(merged), indent=2, sort_keys=False) + "\n")
    return p


def write_index(results: list[ExperimentResult], out: Path, run_info: dict) -> Path:
    """index.html: each figure (embedded, so the page stands alone) with caption, claim, numbers, verdict."""
    parts = [
        "<!doctype html><html lang='en'><head><meta charset='utf-8'>",
        "<title>pneutune — reproduction of Richardson, Plummer &amp; Brown</title>",
        f"<style>{_CSS}</style></head><body>",
        "<h1>pneutune reproduction</h1>",
        "<p>Richardson, Plummer &amp; Brown, <em>Self-Tuning Control of a Low-Friction Pneumatic Actuator "
        "Under the Influence of Gravity</em>: every figure, reproduced on pneutune's physics twin of the rig.</p>",
        f"<p class='na'>pneutune {html.escape(__version__)} · "
        + " · ".join(f"{html.escape(str(k))}: {html.escape(_fmt(v))}" for k, v in run_info.items())
        + "</p>",
        f"<p><strong>Definitions.</strong> {html.escape(DEFINITIONS)}</p>",
        "<h2>Summary</h2><table><tr><th>experiment</th><th>claim</th><th>verdict</th></tr>",
    ]
    for r in results:
        parts.append(
            f"<tr><td><a href='#{r.key}'>{html.escape(r.title)}</a></td><td>{html.escape(r.claim)}</td>"
            f"<td>{_badge(r.holds)}</td></tr>"
        )
    parts.append("</table>")
    for r in results:
        parts.append(f"<h2 id='{r.key}'>{html.escape(r.title)}</h2>")
        parts.append(f"<p class='claim'><strong>Claim.</strong> {html.escape(r.claim)}</p>")
        parts.append(f"<p><strong>Verdict:</strong> {_badge(r.holds)} — {html.escape(r.verdict)}</p>")
        parts.append("<table><tr><th>group</th><th>metric</th><th>value</th></tr>")
        for group, vals in r.metrics.items():
            for k, v in vals.items():
                parts.append(f"<tr><td>{html.escape(group)}</td><td>{html.escape(k)}</td><td>{_fmt(v)}</td></tr>")
        parts.append("</table>")
        for fig in r.figures:
            data = base64.b64encode(Path(fig).read_bytes()).decode("ascii")
            parts.append(
                f"<figure><img alt='{html.escape(fig.stem)}' src='data:image/png;base64,{data}'>"
                f"<figcaption><strong>{html.escape(fig.stem)}.</strong> {html.escape(r.caption)}</figcaption></figure>"
            )
    parts.append("</body></html>\n")
    p = out / "index.html"
    p.write_text("\n".join(parts), encoding="utf-8")
    return p
