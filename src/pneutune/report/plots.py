"""Matplotlib figures for the report: one small helper, so every figure looks alike."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only: no display on CI or a headless rig PC
import matplotlib.pyplot as plt  # noqa: E402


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


def save_figure(path: Path, title: str, panels: list[Panel], width_in: float = 7.5) -> Path:
    """Draw `panels` stacked vertically under `title` and save a PNG at `path`."""
    fig, axes = plt.subplots(len(panels), 1, figsize=(width_in, 2.6 * len(panels) + 0.6), squeeze=False)
    for ax, p in zip(axes[:, 0], panels):
        for s in p.series:
            ax.plot(s.x, s.y, s.style, label=s.label, **({"lw": 1.2} | s.kwargs))
        for value, label, style in p.hlines:
            ax.axhline(value, ls=style, color="k", lw=0.9, label=label)
        ax.set_ylabel(p.ylabel)
        ax.set_xlabel(p.xlabel)
        if p.title:
            ax.set_title(p.title, fontsize=10)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
