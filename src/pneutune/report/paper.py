"""The report beside the paper: what the paper states for each figure, next to our number.

`PAPER_ROWS[experiment]` lists (what, the paper, ours) rows: the paper's column quotes a
number or a qualitative claim of Richardson, Plummer & Brown as this project cites it (eqs.
5-6, the gains and poles of Sections III-IV, the figures' claims); the "ours" column is a
function of metrics.json.  Beyond-the-paper studies have no rows.

`FIGURE_CAPTIONS` gives one caption per figure where an experiment draws several figures under
one description (Figs. 9-12); `metric_label` turns a metrics.json key into a readable name
with its unit.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable

from pneutune.control import PAPER_A1, PAPER_B2, PAPER_KP
from pneutune.report.tables import fmt_unit

Metrics = dict[str, dict]


def _g(m: Metrics, group: str, key: str):
    v = m.get(group, {}).get(key)
    return v if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) else None


def _num(m: Metrics, group: str, key: str, fmt: str = "", unit: str = "") -> str:
    """A number of metrics.json as the report shows every number (`pneutune.report.tables.fmt`), with its
    unit; `fmt` ("d": a count) is the kind of number, not its precision."""
    return fmt_unit(_g(m, group, key), unit, "count" if fmt.endswith("d") else "number")


def _both(m: Metrics, group: str, up: str, down: str, fmt: str, unit: str) -> str:
    return f"{_num(m, group, up, fmt, unit)} up, {_num(m, group, down, fmt, unit)} down"


Row = tuple[str, str, Callable[[Metrics], str]]

#: experiment key -> rows (what, what the paper states, ours from metrics.json)
PAPER_ROWS: dict[str, list[Row]] = {
    "fig05": [
        ("P gain Kp", "2.5 kPa/mm", lambda m: f"{PAPER_KP:g} kPa/mm"),
        ("overshoot", "large", lambda m: _both(m, "fig05", "overshoot_pct", "overshoot_pct_down", ".0f", "%")),
        (
            "rise time (10–90 %)",
            "fastest of the gains tried",
            lambda m: _both(m, "fig05", "rise_time_s", "rise_time_s_down", ".3f", "s"),
        ),
        (
            "identified A(z⁻¹) = 1 + (a1 − 1) z⁻¹ − a1 z⁻²",
            f"a1 = {PAPER_A1:g} (eq. 5: 1 − 1.75 z⁻¹ + 0.75 z⁻²)",
            lambda m: f"a1 = {_num(m, 'identified', 'a1', '.3f')}",
        ),
        (
            "identified B(z⁻¹) = b2 z⁻²",
            f"b2 = {PAPER_B2:g} mm/kPa/sample² (eq. 6)",
            lambda m: f"b2 = {_num(m, 'identified', 'b2', '.4f', 'mm/kPa/sample²')}",
        ),
    ],
    "fig07": [
        ("closed-loop poles", "0.4 ± 0.1i", lambda m: "0.4 ± 0.1i, designed on our identified model"),
        (
            "overshoot",
            "less than P control's (Fig. 5)",
            lambda m: (
                f"{_both(m, 'fig07', 'overshoot_pct', 'overshoot_pct_down', '.1f', '%')} "
                f"(P: {_both(m, 'fig05', 'overshoot_pct', 'overshoot_pct_down', '.1f', '%')})"
            ),
        ),
        (
            "rise time (10–90 %, up)",
            "shorter than P control's",
            lambda m: (
                f"{_num(m, 'fig07', 'rise_time_s', '.3f', 's')} (P: {_num(m, 'fig05', 'rise_time_s', '.3f', 's')})"
            ),
        ),
    ],
    "fig09_12": [
        (
            "initial guess",
            "poor (the figures start far from the batch values)",
            lambda m: (
                f"a1 = {_num(m, 'fig10_12', 'a1_initial', '.2f')}, b2 = {_num(m, 'fig10_12', 'b2_initial', '.3f')}, "
                f"Bp = {_num(m, 'fig10_12', 'balance_initial_kpa', '.0f', 'kPa')}"
            ),
        ),
        (
            "convergence",
            "converges after an initial tuning transient",
            lambda m: (
                f"balance within 5 % after {_num(m, 'fig10_12', 'converged_after_s', '.2f', 's')} "
                f"(default self-tuner: {_num(m, 'fig10_12', 'default_converged_after_s', '.2f', 's')})"
            ),
        ),
        (
            "final a1 (Fig. 10)",
            "converges; batch value −0.75 (eq. 5)",
            lambda m: (
                f"{_num(m, 'fig10_12', 'a1_final', '.3f')} (batch on Fig. 5's data "
                f"{_num(m, 'identified', 'a1', '.3f')}; on the run's own data "
                f"{_num(m, 'fig10_12', 'a1_batch_on_own_data', '.3f')})"
            ),
        ),
        (
            "final b2 (Fig. 11)",
            f"converges; batch value {PAPER_B2:g} mm/kPa/sample² (eq. 6)",
            lambda m: f"{_num(m, 'fig10_12', 'b2_final', '.4f')} (batch {_num(m, 'identified', 'b2', '.4f')})",
        ),
        (
            "final balance Bp (Fig. 12)",
            "converges to the load's balance pressure",
            lambda m: (
                f"{_num(m, 'fig10_12', 'balance_final_kpa', '.1f', 'kPa')} "
                f"(true {_num(m, 'fig10_12', 'balance_true_kpa', '.1f', 'kPa')})"
            ),
        ),
        (
            "what a user sees (Fig. 9, after the first steps)",
            "—",
            lambda m: (
                f"overshoot {_both(m, 'fig09', 'overshoot_up_pct', 'overshoot_down_pct', '.0f', '%')}, "
                f"{_num(m, 'fig09', 'refused_redesigns', 'd')} redesigns refused"
            ),
        ),
    ],
    "fig13_14": [
        (
            "sine tracking",
            "the Airpel tracks much more smoothly than the lip-seal cylinder",
            lambda m: (
                f"RMS error {_num(m, 'fig13_14', 'rms_error_mm_lip_seal', '.3f', 'mm')} (lip seal) vs "
                f"{_num(m, 'fig13_14', 'rms_error_mm_airpel', '.3f', 'mm')} (Airpel), ratio "
                f"{_num(m, 'fig13_14', 'rms_error_ratio', '.1f')}"
            ),
        ),
    ],
    "fig15_16": [
        (
            "friction, lip seal (Fig. 15)",
            "large, with stick-slip at low speed",
            lambda m: (
                f"peak {_num(m, 'fig15_16', 'peak_friction_n_lip_seal', '.2f', 'N')} filtered "
                f"(true {_num(m, 'fig15_16', 'true_peak_friction_n_lip_seal', '.2f', 'N')})"
            ),
        ),
        (
            "friction, Airpel (Fig. 16)",
            "much smaller",
            lambda m: (
                f"peak {_num(m, 'fig15_16', 'peak_friction_n_airpel', '.3f', 'N')} filtered "
                f"(true {_num(m, 'fig15_16', 'true_peak_friction_n_airpel', '.3f', 'N')}; the force transducer's "
                f"accuracy is ±{_num(m, 'fig15_16', 'force_transducer_accuracy_n', '.2f', 'N')})"
            ),
        ),
    ],
}

#: Figure stem -> its own caption, where the experiment gives one description for several figures.
FIGURE_CAPTIONS: dict[str, str] = {
    "fig09": (
        "Position (top) and command u' (bottom) of the paper's self-tuner from the poor initial guess and of "
        "pneutune's default self-tuner from no plant knowledge, on the same ±5 mm square wave (dashed: the "
        "reference)."
    ),
    "fig10": (
        "The a1 estimate of both self-tuners against time; the horizontal line is the batch least-squares "
        "a1 from Fig. 5's data. The paper's estimate starts at the poor guess −0.30."
    ),
    "fig11": (
        "The b2 estimate (mm/kPa per sample²) of both self-tuners; the horizontal line is the batch value "
        "from Fig. 5's data."
    ),
    "fig12": (
        "The balance estimate Bp of both self-tuners. Horizontal lines: the batch least-squares balance from "
        "Fig. 5's data (wide, pale) and the twin's true balance (thin, on top) — they nearly coincide. Top: the "
        "whole run (a start-up transient of the estimate, if any, clipped and said so in the legend); bottom: "
        "the convergence, ±10 % about the true balance, with the ±5 % band the estimate must stay in."
    ),
}

_UNITS = {"pct": "%", "mm": "mm", "s": "s", "kpa": "kPa", "n": "N", "hz": "Hz", "v": "V", "mm_s": "mm/s"}
_WORDS = {"rms": "RMS", "str": "STR", "ls": "LS", "lip": "lip", "a1": "a1", "b2": "b2", "pct": "%"}


def metric_label(key: str) -> str:
    """A metrics.json key as a readable name with its unit: ``overshoot_up_pct`` -> ``overshoot up (%)``."""
    tokens = key.split("_")
    unit = None
    rest: list[str] = []
    i = 0
    while i < len(tokens):
        t = tokens[i].lower()
        if t == "mm" and i + 1 < len(tokens) and tokens[i + 1] == "s" and unit is None:
            unit, i = "mm/s", i + 2
            continue
        if t in _UNITS and unit is None and t not in ("v",) and not (t == "n" and i == 0):
            unit = _UNITS[t]
            i += 1
            continue
        rest.append(_WORDS.get(t, t))
        i += 1
    words = " ".join(rest)
    words = re.sub(r"\bafter (\d+)s\b", r"after \1 s", words)
    return f"{words} ({unit})" if unit else words
