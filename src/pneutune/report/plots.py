"""Matplotlib figures for the report: one small helper, so every figure looks alike.

`save_figure` writes the screen PNG (100 dpi, embedded in index.html); inside
``with print_copies():`` it also writes a print copy at `PRINT_DPI` into ``print/`` beside it.
Two habits keep the interesting range in view:

- a start-up transient that leaves both the series' starting value and its later range far
  behind (Fig. 12's first samples) is clipped, and the clipping is marked on the axes (not on
  position axes: the stroke bounds them, and a run into a stop is part of the story);
- horizontal reference lines that coincide (the batch estimate on the true balance) are drawn
  so both stay visible — the first wide and pale, the next thin on top — each label with its value;
- every legend sits outside the axes, to their right, so it never hides a line; the clipping
  note is an entry of that legend, not a label on the curves.

A `Panel` may fix its own ranges (`ylim`, `xlim`: a zoomed panel on what a figure exists for);
a `DotPanel` is a per-case comparison: one row per case, one marker per series (a dot chart).
"""

from __future__ import annotations

import contextlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only: no display on CI or a headless rig PC
import matplotlib.pyplot as plt
import numpy as np

from pneutune.report.tables import fmt

#: Resolution of the screen PNGs (embedded in the report) and of the print copies (dpi).
SCREEN_DPI = 100
PRINT_DPI = 200
#: Leading fraction of a time axis where a start-up transient may be clipped.
STARTUP_FRACTION = 0.08
#: A start-up excursion is clipped when it leaves the kept range by more than this many times its span.
SPIKE_FACTOR = 0.75

_print_dir: list[str] = []  # non-empty inside `print_copies`: the subdirectory of the print copies
_HLINE_COLORS = ("k", "tab:red", "tab:green", "tab:purple")


@dataclass
class Series:
    """One line of a plot."""

    x: object
    y: object
    label: str
    style: str = "-"
    kwargs: dict = field(default_factory=dict)


@dataclass
class Panel:
    """One set of axes: lines, horizontal reference lines (value, label, style), labels."""

    series: list[Series]
    ylabel: str
    xlabel: str = "time (s)"
    hlines: list[tuple[float, str, str]] = field(default_factory=list)
    title: str = ""
    ylim: tuple[float, float] | None = None  #: fixed y range (a zoomed panel); None: the data's (clipped)
    xlim: tuple[float, float] | None = None
    height: float = 1.0  #: relative height of the panel in its figure


@dataclass
class DotPanel:
    """A per-case comparison: `cases` down the y axis, one marker per series (label -> one value per
    case) along x; values beyond `cap` are drawn at the cap as an open marker and said so in the legend."""

    cases: list[str]
    values: dict[str, list[float]]
    xlabel: str
    title: str = ""
    log: bool = True
    cap: float | None = None
    height: float = 1.0


@contextlib.contextmanager
def print_copies(subdir: str = "print"):
    """Inside this block every `save_figure` also writes ``<dir>/<subdir>/<name>`` at `PRINT_DPI`."""
    _print_dir.append(subdir)
    try:
        yield
    finally:
        _print_dir.pop()


def print_copy_path(path: Path) -> Path:
    """Where the print copy of the screen PNG `path` goes."""
    return Path(path).parent / "print" / Path(path).name


def _clip_startup(ax, p: Panel) -> None:
    """Clip (and mark) a start-up spike on a time axis; leave every other axis alone."""
    if not p.xlabel.startswith("time") or p.ylabel.startswith("position"):
        return  # positions are bounded by the stroke: an excursion to a stop is news, not a squashed axis
    xs, ys = [], []
    for s in p.series:
        x = np.asarray(s.x, dtype=float).ravel()
        y = np.asarray(s.y, dtype=float).ravel()
        if x.size != y.size or x.size < 20:
            return
        xs.append(x)
        ys.append(y)
    if not xs:
        return
    t0 = min(np.nanmin(x) for x in xs)
    t1 = max(np.nanmax(x) for x in xs)
    cut = t0 + STARTUP_FRACTION * (t1 - t0)
    keep, early = [], []
    for x, y in zip(xs, ys, strict=True):
        fin = np.isfinite(y)
        if not fin.any():
            continue
        keep.append(y[fin][0])  # where the series starts is part of its story (an initial guess)
        late = fin & (x > cut)
        keep.extend(y[late].tolist())
        early.extend(y[fin & (x <= cut)].tolist())
    keep.extend(v for v, _, _ in p.hlines)
    if not keep or not early:
        return
    lo, hi = float(np.min(keep)), float(np.max(keep))
    span = max(hi - lo, 1e-12 + 1e-6 * max(abs(lo), abs(hi)))
    e_lo, e_hi = float(np.min(early)), float(np.max(early))
    if e_hi <= hi + SPIKE_FACTOR * span and e_lo >= lo - SPIKE_FACTOR * span:
        return
    pad = 0.1 * span
    ax.set_ylim(lo - pad, hi + pad)
    peak = e_hi if e_hi - hi >= lo - e_lo else e_lo
    where = "top" if peak > hi else "bottom"
    arrow = "↑" if where == "top" else "↓"
    # an entry of the legend (outside the axes), not a label on the curves
    ax.plot([], [], " ", label=f"{arrow} start-up transient to {fmt(peak)} clipped")


def _hlines(ax, p: Panel) -> None:
    drawn: list[float] = []
    lo, hi = ax.get_ylim()
    near = 0.01 * (hi - lo)
    for i, (value, label, style) in enumerate(p.hlines):
        color = _HLINE_COLORS[i % len(_HLINE_COLORS)]
        under = any(abs(value - d) <= near for d in drawn)
        # a line on top of an earlier one is drawn thin over it; the first is wide and pale when one follows
        follows = any(abs(value - v) <= near for v, _, _ in p.hlines[i + 1 :])
        lw, alpha = (0.9, 1.0) if under or not follows else (3.0, 0.45)
        ax.axhline(
            value, ls=style, color=color, lw=lw, alpha=alpha, label=f"{label} ({fmt(value)})", zorder=3 if under else 2
        )
        drawn.append(value)


_MARKERS = ("o", "s", "^", "v", "D", "x", "P", "*")


def _dots(ax, p: DotPanel) -> None:
    """A dot chart: cases top to bottom, the series side by side within each case's row."""
    n = len(p.values)
    y = np.arange(len(p.cases), dtype=float)
    for k, (label, vals) in enumerate(p.values.items()):
        v = np.asarray(vals, dtype=float)
        off = (k - (n - 1) / 2) * min(0.6 / max(n, 1), 0.15)
        capped = np.zeros(v.shape, dtype=bool) if p.cap is None else v > p.cap
        shown = np.where(capped, p.cap if p.cap is not None else v, v)
        color = f"C{k}"
        ax.plot(shown[~capped], y[~capped] + off, _MARKERS[k % len(_MARKERS)], color=color, ms=5.5, label=label)
        if capped.any():
            ax.plot(shown[capped], y[capped] + off, _MARKERS[k % len(_MARKERS)], mfc="none", color=color, ms=7)
    if p.cap is not None and any((np.asarray(v, dtype=float) > p.cap).any() for v in p.values.values()):
        ax.plot([], [], "o", mfc="none", color="0.3", label=f"open: beyond {fmt(p.cap)}, drawn at it")
    ax.set_yticks(y, p.cases, fontsize=8)
    ax.set_ylim(len(p.cases) - 0.5, -0.5)  # the first case on top, as in the table
    for k in range(1, len(p.cases)):
        ax.axhline(k - 0.5, color="0.88", lw=0.6)
    if p.log:
        ax.set_xscale("log")
    ax.set_xlabel(p.xlabel)
    ax.grid(True, axis="x", which="both", alpha=0.3)


def save_figure(path: Path, title: str, panels: Sequence[Panel | DotPanel], width_in: float = 7.5) -> Path:
    """Draw `panels` stacked vertically under `title` and save a PNG at `path` (and a print copy
    inside `print_copies`).  `width_in` is the plotting width; the legends go outside, to its right."""
    heights = [p.height for p in panels]
    fig, axes = plt.subplots(
        len(panels),
        1,
        figsize=(width_in + 2.6, 2.6 * sum(heights) + 0.6),
        squeeze=False,
        layout="constrained",
        gridspec_kw={"height_ratios": heights},
    )
    for ax, p in zip(axes[:, 0], panels, strict=True):
        if isinstance(p, DotPanel):
            _dots(ax, p)
        else:
            for s in p.series:
                ax.plot(s.x, s.y, s.style, label=s.label, **({"lw": 1.2} | s.kwargs))
            if p.ylim is None:
                _clip_startup(ax, p)
            else:
                ax.set_ylim(*p.ylim)
            if p.xlim is not None:
                ax.set_xlim(*p.xlim)
            _hlines(ax, p)
            ax.set_ylabel(p.ylabel)
            ax.set_xlabel(p.xlabel)
            ax.grid(True, alpha=0.3)
        if p.title:
            ax.set_title(p.title, fontsize=10)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, frameon=False)
    fig.suptitle(title, fontsize=11)
    path = Path(path)
    fig.savefig(path, dpi=SCREEN_DPI)
    if _print_dir:
        pp = path.parent / _print_dir[-1] / path.name
        pp.parent.mkdir(parents=True, exist_ok=True)
        fig.set_layout_engine("none")  # the layout is in inches: the screen copy's holds at any dpi, not redone
        fig.savefig(pp, dpi=PRINT_DPI)
    plt.close(fig)
    return path
