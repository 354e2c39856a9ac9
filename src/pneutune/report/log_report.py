"""The report of one run log: `pneutune report LOG.csv --out DIR` (issue 26).

Any log with the loop's columns (`pneutune simulate`'s trace, `pneutune run`'s or `commission`'s log: at least
``time_s``, ``reference_mm`` and ``position_mm``) is drawn with the report's figures (`report.plots`) and scored
with `pneutune.metrics` — the step metrics (`compute_metrics`), "move complete" (`move_metrics`), the start
(`start_metrics`) and the hard / spec failure classes (`classify`) — into ``DIR/index.html`` (self-contained:
the PNGs embedded), the PNGs beside it and ``DIR/metrics.json``.

The page reads the columns it is handed; what the log's reader knows (its sidecar: stroke, cylinder,
controller) comes in as arguments, so this module reads no file format of the runtime's.
"""

from __future__ import annotations

import base64
import html
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pneutune import __version__
from pneutune._json import json_safe
from pneutune.metrics import (
    METRIC_NAMES,
    MOVE_BAND_MM,
    MOVE_MONITORING_S,
    Spec,
    classify,
    compute_metrics,
    move_metrics,
    start_metrics,
)

#: Significant figures of every number on the page (one rule: 0.0656, 177, 2.01).
SIG_FIGS = 3

#: What each metric is called on the page, with its unit, grouped as a reader looks for them.
METRIC_GROUPS: tuple[tuple[str, tuple[tuple[str, str], ...]], ...] = (
    (
        "Tracking (after the settling time)",
        (
            ("rms_error_mm", "RMS error (mm)"),
            ("max_abs_error_mm", "largest |error| (mm)"),
            ("steady_error_mm", "steady error, median over the steps (mm)"),
            ("limit_cycle_mm", "limit cycle, peak-to-peak (mm)"),
            ("ringing_kpa", "command ringing (kPa)"),
        ),
    ),
    (
        "Steps (after the settling time)",
        (
            ("steps_after_settle", "steps"),
            ("steps_followed_frac", "fraction of the steps followed"),
            ("overshoot_up_pct", "overshoot, worst upward step (%)"),
            ("overshoot_down_pct", "overshoot, worst downward step (%)"),
            ("rise_time_up_s", "10-90 % rise time, upward steps (s)"),
            ("rise_time_down_s", "10-90 % rise time, downward steps (s)"),
        ),
    ),
    (
        'Moves ("move complete")',
        (
            ("moves", "moves"),
            ("moves_completed", "moves complete"),
            ("move_error_during_mm", "largest error during a move (mm)"),
            ("move_overshoot_mm", "largest overshoot past the target (mm)"),
            ("move_settling_time_s", "worst settling time after the profile's end (s)"),
        ),
    ),
    (
        "The start and the stops",
        (
            ("start_window_s", "the start: until (s)"),
            ("start_max_excursion_mm", "largest excursion from the held reference (mm)"),
            ("start_stop_contacts", "end-stop contacts during the start"),
            ("start_soft_limit_passages", "soft-limit passages during the start"),
            ("soft_limit_passages", "soft-limit passages, whole run"),
            ("stop_contacts", "end-stop contacts, whole run"),
            ("last_stop_contact_s", "last end-stop contact (s)"),
        ),
    ),
    (
        "The estimator",
        (
            ("refused_redesigns", "redesigns refused"),
            ("refused_after_s", "last refusal (s)"),
            ("balance_error_pct", "balance estimate vs the plant's (%)"),
        ),
    ),
)


def fmt(value: Any, sig: int = SIG_FIGS) -> str:
    """A number as the page shows it: `sig` significant figures, whole numbers as integers, "—" for what the
    run cannot tell (NaN, None), "yes"/"no" for flags."""
    if value is None:
        return "—"
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    v = float(value)
    if not math.isfinite(v):
        return "—" if math.isnan(v) else ("∞" if v > 0 else "−∞")
    if v == int(v) and abs(v) < 1e6:  # counts and whole values as they are
        return str(int(v))
    text = f"{v:.{sig}g}"
    if "e" in text:  # keep the page free of exponents in the usual range
        mant, exp = text.split("e")
        return f"{mant} × 10^{int(exp)}"
    return text


@dataclass
class LogReport:
    """What `write_log_report` wrote: the page, the figures and every number on it."""

    index: Path  #: DIR/index.html
    figures: list[Path] = field(default_factory=list)  #: the PNGs, in page order
    metrics: dict[str, Any] = field(default_factory=dict)  #: what metrics.json holds


def _col(cols: Mapping[str, Any], name: str) -> np.ndarray | None:
    if name not in cols:
        return None
    a = np.asarray(cols[name])
    if a.dtype.kind not in "fiub":
        return None
    a = a.astype(float)
    return a if np.isfinite(a).any() else None


def _longest_finite(*series: np.ndarray) -> slice:
    ok = np.logical_and.reduce([np.isfinite(s) for s in series])
    best, start = slice(0, 0), None
    for k, good in enumerate([*ok.tolist(), False]):
        if good and start is None:
            start = k
        elif not good and start is not None:
            if k - start > best.stop - best.start:
                best = slice(start, k)
            start = None
    return best


def score_log(
    cols: Mapping[str, Any],
    *,
    stroke_mm: float,
    settle_s: float = 0.0,
    true_balance_kpa: float | None = None,
    spec: Spec | None = None,
    band_mm: float = MOVE_BAND_MM,
    monitoring_s: float = MOVE_MONITORING_S,
) -> dict[str, Any]:
    """Every metric of a run log's columns: `compute_metrics`, `move_metrics`, `start_metrics` and `classify`, on
    the longest stretch with a finite position and command (an I/O miss leaves a row of NaN: the metrics judge the
    samples the loop had), plus what the stretch is."""
    t = _col(cols, "time_s")
    r = _col(cols, "reference_mm")
    y = _col(cols, "position_mm")
    if t is None or r is None or y is None:
        missing = [n for n, c in (("time_s", t), ("reference_mm", r), ("position_mm", y)) if c is None]
        raise ValueError(f"the log has no numeric {', '.join(missing)} column: not a run log")
    u = _col(cols, "u_prime_kpa")
    run = _longest_finite(t, r, y, *([u] if u is not None else []))
    if run.stop - run.start < 2:
        raise ValueError("the log has fewer than 2 consecutive samples with a finite position")
    part = {k: v[run] for k in cols if (v := _col(cols, k)) is not None}
    m: dict[str, Any] = dict(
        compute_metrics(part, settle_s=settle_s, stroke_mm=stroke_mm, true_balance_kpa=true_balance_kpa)
    )
    m.update(move_metrics(part, band_mm=band_mm, monitoring_s=monitoring_s, settle_s=settle_s))
    m.update(start_metrics(part, stroke_mm=stroke_mm))
    hard, soft, reasons = classify({k: m[k] for k in METRIC_NAMES}, spec)
    m.update(hard_failure=hard, spec_failure=soft, reasons=list(reasons))
    m.update(
        samples=int(len(y)),
        samples_scored=int(run.stop - run.start),
        first_row=int(run.start),
        io_miss_rows=int(np.count_nonzero(~np.isfinite(y))),
        duration_s=float(t[run][-1] - t[run][0]),
        sample_time_s=float(np.median(np.diff(t[run]))),
        settle_s=float(settle_s),
        stroke_mm=float(stroke_mm),
        band_mm=float(band_mm),
        monitoring_s=float(monitoring_s),
    )
    return m


def _figures(cols: Mapping[str, Any], out: Path, title: str) -> list[tuple[Path, str]]:
    """The run's figures (PNG, caption): position, error, command, pressures, estimates, timing — those the log
    has columns for."""
    from pneutune.report.plots import Panel, Series, save_figure

    t = _col(cols, "time_s")
    assert t is not None  # score_log checked it
    figs: list[tuple[Path, str]] = []

    def have(*names: str) -> list[np.ndarray] | None:
        got = [_col(cols, n) for n in names]
        return None if any(g is None for g in got) else [g for g in got if g is not None]

    r, y = have("reference_mm", "position_mm") or (None, None)
    assert r is not None and y is not None
    tracking = [Series(t, r, "reference", "k--"), Series(t, y, "measured position")]
    truth = _col(cols, "true_position_mm")
    if truth is not None:
        tracking.append(Series(t, truth, "true position (twin)", "-", {"lw": 0.8, "alpha": 0.7}))
    err = Panel([Series(t, r - y, "reference - position")], "error (mm)", hlines=[(0.0, "zero", ":")])
    path = save_figure(out / "position.png", f"{title}: position", [Panel(tracking, "position (mm)"), err])
    figs.append(
        (
            path,
            "The reference and the position the loop measured (and the twin's true position in a "
            "simulation), and the tracking error.",
        )
    )
    cmd = have("u_prime_kpa")
    if cmd is not None:
        panels = [Panel([Series(t, cmd[0], "u' (balance included)")], "command u' (kPa)")]
        bal = _col(cols, "balance_kpa")
        if bal is not None:
            panels.append(Panel([Series(t, bal, "balance estimate")], "balance (kPa)"))
        path = save_figure(out / "command.png", f"{title}: command", panels)
        figs.append(
            (
                path,
                "The differential command u' applied after clipping (eq. 3, the balance included) and "
                "the controller's balance estimate where it has one.",
            )
        )
    pr = have("p1_kpa", "p2_kpa")
    if pr is not None:
        p = Panel([Series(t, pr[0], "p1 (cap side)"), Series(t, pr[1], "p2 (rod side)")], "pressure (kPa gauge)")
        path = save_figure(out / "pressures.png", f"{title}: chamber pressures", [p])
        figs.append((path, "The two chamber pressures as measured (kPa gauge)."))
    est = have("a1", "b2")
    if est is not None:
        panels = [Panel([Series(t, est[0], "a1")], "a1 (-)"), Panel([Series(t, est[1], "b2")], "b2 (mm/kPa/sample²)")]
        path = save_figure(out / "estimates.png", f"{title}: the estimator", panels)
        figs.append((path, "The self-tuner's estimates of eq. (11): a1 (the velocity's pole is at -a1) and b2."))
    timing = have("period_error_s")
    if timing is not None:
        panels = [Panel([Series(t, 1e3 * timing[0], "period error", ".", {"ms": 2})], "period error (ms)")]
        comp = _col(cols, "compute_time_s")
        if comp is not None:
            panels.append(Panel([Series(t, 1e3 * comp, "compute time", ".", {"ms": 2})], "compute time (ms)"))
        path = save_figure(out / "timing.png", f"{title}: loop timing", panels)
        figs.append(
            (
                path,
                "The loop's timing on the host: each period's error against the nominal one, and the "
                "time one sample's read, control and write took.",
            )
        )
    return figs


_CSS = (
    "body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}"
    "table{border-collapse:collapse;margin:0.5em 0 1.2em}th,td{border:1px solid #ccc;padding:3px 8px;"
    "text-align:left}td.n{text-align:right;font-variant-numeric:tabular-nums}th{background:#f2f2f2}"
    "img{max-width:100%}figure{margin:1.2em 0}figcaption{color:#444;font-size:0.92em}"
    ".groups{display:flex;flex-wrap:wrap;gap:0 1.5em;align-items:flex-start}.groups table{margin-top:0}"
    ".ok{color:#1a7f37;font-weight:600}.no{color:#b42318;font-weight:600}.na{color:#666;font-size:0.9em}"
    "@media print{body{max-width:none;margin:0}figure{break-inside:avoid}}"
)


def write_log_report(
    cols: Mapping[str, Any],
    out: Path,
    *,
    title: str,
    stroke_mm: float,
    settle_s: float = 0.0,
    true_balance_kpa: float | None = None,
    spec: Spec | None = None,
    band_mm: float = MOVE_BAND_MM,
    monitoring_s: float = MOVE_MONITORING_S,
    about: Sequence[tuple[str, str]] = (),
    figure_title: str | None = None,
) -> LogReport:
    """Score and draw one run log's columns into `out`: index.html, the PNGs, metrics.json.

    `about` are (what, value) rows of where the log came from (file, controller, cylinder...), shown once at the
    top; `figure_title` heads the figures (default `title`).  ValueError when the columns are not a run log's
    (no time, reference or position).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    m = score_log(
        cols,
        stroke_mm=stroke_mm,
        settle_s=settle_s,
        true_balance_kpa=true_balance_kpa,
        spec=spec,
        band_mm=band_mm,
        monitoring_s=monitoring_s,
    )
    figs = _figures(cols, out, figure_title or title)
    metrics_path = out / "metrics.json"
    metrics_path.write_text(json.dumps(json_safe(m), indent=2, allow_nan=False) + "\n", encoding="utf-8")
    page = _page(m, figs, title, about)
    index = out / "index.html"
    part = out / ".index.html.part"
    part.write_text(page, encoding="utf-8")
    part.replace(index)  # never a half-written page
    return LogReport(index, [p for p, _ in figs], m)


def _verdict(m: Mapping[str, Any]) -> str:
    if m["hard_failure"]:
        return "<span class='no'>hard failure</span>: " + html.escape("; ".join(m["reasons"]))
    if m["spec_failure"]:
        return "<span class='no'>outside the spec</span>: " + html.escape("; ".join(m["reasons"]))
    return "<span class='ok'>within the spec</span>"


def _page(m: Mapping[str, Any], figs: list[tuple[Path, str]], title: str, about: Sequence[tuple[str, str]]) -> str:
    rows = [
        *about,
        ("samples", f"{m['samples']} at {fmt(1e3 * m['sample_time_s'])} ms"),
        (
            "scored",
            f"{m['samples_scored']} consecutive samples from row {m['first_row'] + 1}"
            + (f" ({m['io_miss_rows']} rows without a reading left out)" if m["io_miss_rows"] else ""),
        ),
        ("settling time", f"{fmt(m['settle_s'])} s (tracking and step metrics judge the run after it)"),
        ("move complete", f"±{fmt(m['band_mm'])} mm held {fmt(m['monitoring_s'])} s"),
        ("stroke", f"{fmt(m['stroke_mm'])} mm"),
    ]
    parts = [
        "<!doctype html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
        f"<p><strong>Verdict:</strong> {_verdict(m)}.</p>",
        "<table>",
        *(f"<tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>" for k, v in rows),
        "</table>",
    ]
    blank = False
    parts.append("<h2>Metrics</h2><div class='groups'>")  # the groups side by side: one screen, not five
    for group, names in METRIC_GROUPS:
        parts.append(f"<table><tr><th colspan='2'>{html.escape(group)}</th></tr>")
        for key, label in names:
            text = fmt(m.get(key))
            blank |= text == "—"
            parts.append(f"<tr><td>{html.escape(label)}</td><td class='n'>{html.escape(text)}</td></tr>")
        parts.append("</table>")
    parts.append("</div>")
    if blank:
        parts.append(
            "<p class='na'>— : the run cannot tell (no step or move after the settling time, no estimator, "
            "no end-stop contact, or no known plant balance). Definitions: pneutune.metrics, docs/sweeps.md.</p>"
        )
    for path, caption in figs:
        data = base64.b64encode(path.read_bytes()).decode("ascii")
        parts.append(
            f"<figure><img alt='{html.escape(path.stem)}' src='data:image/png;base64,{data}'>"
            f"<figcaption><strong>{html.escape(path.stem)}.</strong> {html.escape(caption)}</figcaption></figure>"
        )
    parts.append(f"<p class='na'>pneutune {html.escape(__version__)} · metrics.json holds every number.</p>")
    parts.append("</body></html>\n")
    return "\n".join(parts)
