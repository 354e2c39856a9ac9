"""Beyond the paper (issue 9, part 4): every controller on the same plants, against the physical limit.

Controllers (each built fresh for each run, from what a user would know, by
`pneutune.factory.build_controller`; the study's keys are its labels, `FACTORY_NAMES` maps them
to the factory's names):
- ``default`` (factory ``self-tuning``): the default self-tuner, from no knowledge of the plant
  (told ``delay_samples=1`` on the delayed plant only);
- ``paper`` (``self-tuning-paper``): the paper's self-tuner as published, `SelfTuningController.paper()`;
- ``pid`` (``pid``): the PID commissioned once on a twin of the plant (`commission_fixed(kind="pid")`);
- ``pole_placement`` (``pole-placement-commissioned``): fixed pole placement commissioned the same way;
- ``p`` (``p``): P control, Kp = 2.5 kPa/mm, told the plant's true balance (Fig. 5).

Plants: nominal Airpel; Airpel with 9 kg and 2 kg loads; Airpel at 5 bar supply; the lip
seal; the nominal Airpel with one extra sample of transport delay (the baselines are
commissioned on the undelayed plant: `commission_fixed` has no delay option); and the
session change 4.5 -> 7 kg (the load changes at ``T1``; the baselines keep their 4.5 kg
commissioning, P its 4.5 kg balance; metrics from ``T1``).  Square waves at 0.25 Hz about
mid-stroke, +-2.5 and +-5 mm (lip seal +-5 and +-15 mm), metrics after 10 s by
`pneutune.metrics.compute_metrics`; hard failures by `pneutune.metrics.classify` with
`pneutune.metrics.SPECS`.  The rise-time ratio is the median upward 10-90 % rise of the run
(its crossings interpolated, ``compute_metrics(interpolate_rise=True)``, as the bound's are) over
`rise_time_bound_s(plant, step_mm=2 x amplitude, direction="up")`: the 10-90 % rise of the
bang-bang minimum-time step within the valve map's span, from mid-stroke.

The first second (issue 21), per plant and controller, from the same runs: before the square
wave's first step at 1 s the reference is held at mid-stroke and every controller starts from
what it is built with; `pneutune.metrics.start_metrics` counts the stop contacts and the
soft-limit passages (1 mm inside each stop, where the runtime trips) before that step, the
largest excursion from the held reference, and the soft-limit passages over the whole run.

Tracking (issue 21), on the nominal Airpel: a sine of 8 mm at 0.5 Hz about mid-stroke (issue 21's)
and trapezoidal 10 mm moves up and down (100 mm/s, 2000 mm/s^2, 1 s dwell: `TRACKING_MOVES`),
each from no knowledge as above, metrics after 10 s: max and RMS error; for the moves also the
error during the moves, the overshoot past the target and the settling into +-0.02 mm held for
0.1 s (`pneutune.metrics.move_metrics`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from pneutune.control import ValveMap
from pneutune.experiments.base import Context, ExperimentResult
from pneutune.experiments.minimum_time import rise_time_bound_s
from pneutune.experiments.runs import simulate_run
from pneutune.factory import CONTROLLERS as FACTORY_CONTROLLERS
from pneutune.factory import build_controller, c_port_of
from pneutune.metrics import SPECS, Spec, classify, compute_metrics, move_metrics, start_metrics
from pneutune.reference import MotionProfile, Reference, TrapezoidalMove
from pneutune.report.plots import DotPanel, Panel, Series, save_figure
from pneutune.report.tables import Line, Matrix, fmt, fmt_unit
from pneutune.rig import RigParams, preset
from pneutune.simulation import has_c_port

CLAIM = (
    "Beyond the paper: the default self-tuner, from no knowledge of the plant, has no hard failure "
    "on any plant of the comparison, and its RMS error is within 10 % of the best baseline's (PID, fixed pole "
    "placement, P) or better."
)

#: The study's key of each controller (its label in metrics.json, the report and the tests: these
#: keys stay) -> the name of `pneutune.factory.CONTROLLERS` it is built by.  Beware the study's
#: ``pole_placement``: it is the factory's ``pole-placement-commissioned`` (observer pole, designed
#: on a commissioning fit), not the factory alias ``pole_placement`` = ``pole-placement`` (Fig. 7's
#: design on the identified model).
FACTORY_NAMES = {
    "default": "self-tuning",
    "paper": "self-tuning-paper",
    "pid": "pid",
    "pole_placement": "pole-placement-commissioned",
    "p": "p",
}
CONTROLLERS = tuple(FACTORY_NAMES)
BASELINES = ("pid", "pole_placement", "p")
LABELS = {
    "default": "self-tuning (default)",
    "paper": "self-tuning (paper)",
    "pid": "PID (commissioned)",
    "pole_placement": "fixed pole placement (commissioned)",
    "p": "P, Kp = 2.5, true balance",
}
#: The metrics of the table, per controller (names of `pneutune.metrics`, plus the rise ratio and hard flag).
TABLE = (
    "rms_error_mm",
    "overshoot_up_pct",
    "overshoot_down_pct",
    "steady_error_mm",
    "stop_contacts",
    "last_stop_contact_s",
    "refused_redesigns",
    "rise_ratio",
    "hard_failure",
)
#: The first-second columns per controller (names of `pneutune.metrics.start_metrics`).
START_TABLE = (
    "start_stop_contacts",
    "start_soft_limit_passages",
    "start_max_excursion_mm",
    "soft_limit_passages",
)
#: The tracking references on the nominal Airpel (key -> reference) and their columns per controller.
TRACKING_SINE = Reference("sine", 8.0, 0.5)
TRACKING_MOVES = MotionProfile(
    tuple(TrapezoidalMove(d, 100.0, 2000.0) for d in (10.0, -10.0) * 12),
    dwell_s=1.0,
)
TRACKING_TABLE = (
    "sine_max_error_mm",
    "sine_rms_error_mm",
    "move_max_error_mm",
    "move_rms_error_mm",
    "move_error_during_mm",
    "move_overshoot_mm",
    "move_settling_time_s",
    "moves_completed_frac",
)
FREQ_HZ = 0.25
SETTLE_S = 10.0
SESSION_T1_S = 10.0  #: time of the 4.5 -> 7 kg load change
SESSION_NEW_MASS_KG = 7.0


@dataclass(frozen=True)
class Plant:
    """One plant of the comparison."""

    key: str  #: e.g. "nominal"
    label: str
    params: RigParams
    amplitudes_mm: tuple[float, ...]
    delay_samples: int = 0
    session_change: bool = False


def plants(quick: bool) -> list[Plant]:
    """The plants of the comparison (quick: the nominal Airpel and the delayed one, fewer amplitudes)."""
    a = preset("airpel")
    ls = preset("lip-seal")
    if quick:
        return [
            Plant("nominal", "nominal Airpel", a, (2.5, 5.0)),
            Plant("delay1", "Airpel, 1 extra sample of delay", a, (2.5,), delay_samples=1),
        ]
    return [
        Plant("nominal", "nominal Airpel", a, (2.5, 5.0)),
        Plant("mass9", "Airpel 9 kg", replace(a, mass_kg=9.0), (2.5, 5.0)),
        Plant("mass2", "Airpel 2 kg", replace(a, mass_kg=2.0), (2.5, 5.0)),
        Plant("supply5", "Airpel 5 bar supply", replace(a, supply_kpa=500.0), (2.5, 5.0)),
        Plant("lipseal", "lip seal", ls, (5.0, 15.0)),
        Plant("delay1", "Airpel, 1 extra sample of delay", a, (2.5, 5.0), delay_samples=1),
        Plant(
            "session",
            f"Airpel 4.5 → {SESSION_NEW_MASS_KG:g} kg at {SESSION_T1_S:g} s",
            a,
            (2.5, 5.0),
            session_change=True,
        ),
    ]


#: The loop of the study's runs (issue 27): the whole loop in C for a controller with a C port on a plant that does
#: not change during the run (the Python loop's run on the C twin, bit for bit, at a third of the cost); the session
#: change and PID run in the Python loop.
IMPL = "c"


def build(name: str, plant: Plant, vm: ValveMap, seed: int, impl: str = "python"):
    """A fresh controller `name` (a study key) for `plant`, by `build_controller(FACTORY_NAMES[name], ...)`; with
    ``impl="c"`` the self-tuners' C ports (`pneutune.factory.c_port_of`).

    Only the default self-tuner is told the plant's extra delay; the controllers that identify a
    model (the baselines) are commissioned on the undelayed, unchanged twin with the run's `seed`.
    """
    try:
        factory_name = FACTORY_NAMES[name]
    except KeyError:
        raise ValueError(f"unknown controller {name!r}") from None
    if impl == "c":
        factory_name = c_port_of(factory_name)
    kwargs: dict[str, Any] = {}
    if name == "default":
        kwargs["delay_samples"] = plant.delay_samples
    if FACTORY_CONTROLLERS[factory_name].identifies:
        kwargs["seed"] = seed
    return build_controller(factory_name, plant.params, vm, **kwargs)


def _loop(ctrl: Any, impl: str) -> dict[str, Any]:
    """`simulate_run`'s loop arguments for `ctrl`: the C loop where it has a C port (with ``impl="c"``), else the
    Python loop (on the C twin with ``impl="c"``: the same parts)."""
    if impl != "c":
        return {}
    return {"impl": "c" if has_c_port(ctrl) else "python", "integrator": "c"}


def run_one(plant: Plant, name: str, amp: float, duration_s: float, seed: int):
    """(metrics row, trace) of controller `name` on `plant` with the +-`amp` square wave."""
    p = plant.params
    vm = ValveMap.for_rig(p, choked=False)
    impl = "python" if plant.session_change else IMPL  # the plant changes mid-run: the Python loop's on_sample
    ctrl = build(name, plant, vm, seed, impl)
    on_sample, settle, true_bal = None, SETTLE_S, p.nominal_balance_kpa
    if plant.session_change:
        k1 = int(round(SESSION_T1_S / p.sample_time))
        new = replace(p, mass_kg=SESSION_NEW_MASS_KG)

        def on_sample(k, rig):
            if k == k1:
                rig.set_params(replace(rig.params, mass_kg=SESSION_NEW_MASS_KG))

        settle, true_bal = SESSION_T1_S, new.nominal_balance_kpa
    tr = simulate_run(
        p,
        ctrl,
        vm,
        Reference("square", amp, FREQ_HZ),
        duration_s,
        seed=seed,
        on_sample=on_sample,
        delay_samples=plant.delay_samples,
        **_loop(ctrl, impl),
    )
    # the rise interpolated, as the bound's is: the ratio compares one quantity computed one way (issue 24)
    m = compute_metrics(tr, settle_s=settle, stroke_mm=p.stroke_mm, true_balance_kpa=true_bal, interpolate_rise=True)
    hard, _, reasons = classify(m, SPECS.get(p.name, Spec()))
    bound = rise_time_bound_s(p, step_mm=2.0 * amp, direction="up")
    row: dict[str, float | str] = {k: float(m[k]) for k in TABLE if k in m}
    row["rise_ratio"] = float(m["rise_time_up_s"]) / bound if bound > 0 else math.nan
    row["hard_failure"] = float(hard)
    row["_reasons"] = "; ".join(reasons)
    row.update(start_metrics(tr, stroke_mm=p.stroke_mm))
    return row, tr


def run_tracking(name: str, duration_s: float, seed: int) -> dict[str, float]:
    """The tracking columns (`TRACKING_TABLE`) of controller `name` on the nominal Airpel."""
    plant = Plant("nominal", "nominal Airpel", preset("airpel"), ())
    p = plant.params
    vm = ValveMap.for_rig(p, choked=False)
    out: dict[str, float] = {}
    for key, ref in (("sine", TRACKING_SINE), ("move", TRACKING_MOVES)):
        ctrl = build(name, plant, vm, seed, IMPL)
        tr = simulate_run(p, ctrl, vm, ref, duration_s, seed=seed, **_loop(ctrl, IMPL))
        m = compute_metrics(tr, settle_s=SETTLE_S, stroke_mm=p.stroke_mm)
        out[f"{key}_max_error_mm"] = float(m["max_abs_error_mm"])
        out[f"{key}_rms_error_mm"] = float(m["rms_error_mm"])
        if key == "move":
            mv = move_metrics(tr, settle_s=SETTLE_S)
            out.update({k: mv[k] for k in ("move_error_during_mm", "move_overshoot_mm", "move_settling_time_s")})
            out["moves_completed_frac"] = mv["moves_completed"] / mv["moves"] if mv["moves"] else math.nan
    return out


def run(ctx: Context) -> ExperimentResult:
    """Every controller on every plant of `plants(ctx.quick)`."""
    duration = 20.0 if ctx.quick else 30.0
    rows: dict[tuple[str, float], dict[str, dict]] = {}
    traces: dict[str, dict[str, np.ndarray]] = {}
    labels: dict[str, str] = {}
    for plant in plants(ctx.quick):
        for amp in plant.amplitudes_mm:
            labels[_case(plant, amp)] = f"{plant.label}, ±{amp:g} mm"
            for name in CONTROLLERS:
                row, tr = run_one(plant, name, amp, duration, ctx.seed)
                rows.setdefault((plant.key, amp), {})[name] = row
                if plant.key == "nominal" and amp == plant.amplitudes_mm[0]:
                    traces[name] = {k: tr[k] for k in ("time_s", "reference_mm", "position_mm")}

    groups, fails, default_hard, rms_plot = _groups(rows, labels)
    tracking_s = 15.0 if ctx.quick else 20.0
    tracking = {n: run_tracking(n, tracking_s, ctx.seed) for n in CONTROLLERS}
    groups["controllers_tracking"] = {f"{n}_{k}": tracking[n][k] for n in CONTROLLERS for k in TRACKING_TABLE}
    start_bad = [
        f"{labels[f'{pk}_{amp:g}mm']} ({by['default']['start_soft_limit_passages']:g} soft-limit passages, "
        f"{by['default']['start_stop_contacts']:g} stop contacts)"
        for (pk, amp), by in rows.items()
        if by["default"]["start_soft_limit_passages"] or by["default"]["start_stop_contacts"]
    ]
    n_cases = len(rows)
    summary = {
        "cases": float(n_cases),
        "default_within_10pct_cases": float(n_cases - len(fails)),
        "default_hard_failures": float(len(default_hard)),
        "duration_s": duration,
        "settle_s": SETTLE_S,
        "default_start_cases_past_soft_limits": float(len(start_bad)),
        "tracking_duration_s": tracking_s,
    }
    metrics: dict[str, Mapping[str, Any]] = dict(groups)
    metrics["controllers"] = summary
    holds = not default_hard
    worst_case = max(rows, key=lambda c: _rms(rows[c]["default"]) / _rms(rows[c][_best(rows[c])]))
    worst_ratio = _rms(rows[worst_case]["default"]) / _rms(rows[worst_case][_best(rows[worst_case])])
    best_moves = min(BASELINES, key=lambda n: tracking[n]["move_error_during_mm"])
    verdict = (
        f"The default self-tuner fails hard on {len(default_hard) or 'none'} of the {n_cases} cases "
        f"and its RMS error is within 10 % of the best baseline's on {n_cases - len(fails)} of them "
        f"(worst: {fmt(worst_ratio)} × on {labels[_case_key(worst_case)]}). "
        f"Before the first step it stays inside the soft limits on {n_cases - len(start_bad)} of {n_cases}, and "
        f"its largest error during the tracking moves is {fmt_unit(tracking['default']['move_error_during_mm'], 'mm')} "
        f"against {fmt_unit(tracking[best_moves]['move_error_during_mm'], 'mm')} for the best baseline "
        f"({LABELS[best_moves]})."
    )
    tables = _tables(rows, labels, tracking)
    caption = (
        f"Every controller on the same plants: square waves at {FREQ_HZ:g} Hz about mid-stroke, {duration:g} s, "
        f"judged after {SETTLE_S:g} s (the session change: after the 4.5 → {SESSION_NEW_MASS_KG:g} kg change at "
        f"{SESSION_T1_S:g} s). PID and fixed pole placement are commissioned once on a twin of each plant (the "
        "delayed plant's twin without its delay, the session change's at 4.5 kg); P is told the true balance "
        "before any change; only the default self-tuner is told the extra sample of delay. Tracking: the nominal "
        f"Airpel from no knowledge, {tracking_s:g} s, judged after {SETTLE_S:g} s: a sine of 8 mm at 0.5 Hz, and "
        "trapezoidal ±10 mm moves (100 mm/s, 2000 mm/s², 1 s dwell)."
    )
    return ExperimentResult(
        key="controllers",
        title="Beyond the paper — every controller on the same plants, against the minimum-time bound",
        caption=caption,
        claim=CLAIM,
        metrics=metrics,
        holds=holds,
        verdict=verdict,
        traces=traces,
        plot=lambda r, out: _plot(r, out, rms_plot, labels),
        tables=tables,
        captions={
            "controllers": "Top: the nominal runs from each controller's first sample (dashed: the reference). "
            "Bottom: the first table's RMS errors, one row per plant and square wave (log scale)."
        },
    )


def _groups(rows: dict, labels: dict[str, str]) -> tuple[dict[str, dict[str, Any]], list[str], list[str], dict]:
    """(metrics.json's group per case, the cases where the default is not within 10 % of the best baseline, the
    default's hard failures, the RMS errors the plot draws) of the study's rows."""
    groups: dict[str, dict[str, Any]] = {}
    fails: list[str] = []
    default_hard: list[str] = []
    rms_plot = {}
    for (pk, amp), by in rows.items():
        case = f"{pk}_{amp:g}mm"
        g = groups.setdefault(f"controllers_{case}", {})
        for name in CONTROLLERS:
            for k in TABLE:
                g[f"{name}_{k}"] = by[name][k]
        best = min(BASELINES, key=lambda n: _rms(by[n]))
        ratio = _rms(by["default"]) / _rms(by[best])
        for name in CONTROLLERS:
            for k in START_TABLE:
                g[f"{name}_{k}"] = by[name][k]
        g["best_baseline"] = best
        g["default_rms_over_best_baseline"] = ratio
        ok = ratio <= 1.10
        g["default_within_10pct_of_best"] = float(ok)
        rms_plot[case] = {n: _rms(by[n]) for n in CONTROLLERS}
        if not ok:
            fails.append(
                f"{labels[case]}: default {_rms(by['default']):.3f} mm vs {LABELS[best]} "
                f"{_rms(by[best]):.3f} mm ({(ratio - 1) * 100:+.0f} %)"
            )
        if by["default"]["hard_failure"]:
            default_hard.append(f"{labels[case]} ({by['default']['_reasons']})")
    return groups, fails, default_hard, rms_plot


def _case(plant: Plant, amp: float) -> str:
    return f"{plant.key}_{amp:g}mm"


def _rms(row: dict) -> float:
    v = row["rms_error_mm"]
    return v if math.isfinite(v) else math.inf


def _best(by: dict) -> str:
    return min(BASELINES, key=lambda n: _rms(by[n]))


def _case_key(case: tuple[str, float]) -> str:
    return f"{case[0]}_{case[1]:g}mm"


_COLUMNS = [Line(LABELS[n]) for n in CONTROLLERS]
#: The hard failures of `pneutune.metrics.classify` (the start of its reason) -> a table's mark and footnote.
HARD_MARKS = (
    ("limit cycle", "†", "hard failure: a limit cycle on every level"),
    ("stop contact", "‡", "hard failure: a stop contact after settling"),
    ("stuck", "§", "hard failure: stuck, followed none of the steps"),
    ("diverged", "¶", "hard failure: diverged"),
)


#: The tracking table's rows: (label, unit, metric, kind, which is better).
_TRACKING_LINES = [
    ("sine: max error", "mm", "sine_max_error_mm", "number", "lower"),
    ("sine: RMS error", "mm", "sine_rms_error_mm", "number", "lower"),
    ("moves: max error", "mm", "move_max_error_mm", "number", "lower"),
    ("moves: RMS error", "mm", "move_rms_error_mm", "number", "lower"),
    ("moves: max error during the moves", "mm", "move_error_during_mm", "number", "lower"),
    ("moves: overshoot past the target", "mm", "move_overshoot_mm", "number", "lower"),
    ("moves: worst settling into ±0.02 mm held 0.1 s", "s", "move_settling_time_s", "number", "lower"),
    ("moves settled", "%", "moves_completed_frac", "number", "higher"),
]


def _hard_marks(rows: dict, cases: list) -> dict[tuple[int, int], str]:
    """(case row, controller column) -> the marks of its hard failures (`HARD_MARKS`)."""
    hard: dict[tuple[int, int], str] = {}
    for i, c in enumerate(cases):
        for j, n in enumerate(CONTROLLERS):
            if rows[c][n]["hard_failure"]:
                why = str(rows[c][n]["_reasons"])
                hard[i, j] = "".join(m for prefix, m, _ in HARD_MARKS if prefix in why) or HARD_MARKS[-1][1]
    return hard


def _tables(rows: dict, labels: dict[str, str], tracking: dict[str, dict]) -> list[dict]:
    """The study's matrices: cases x controllers for the RMS error (hard failures marked), the tracking
    references' metrics x controllers, and (folded) the other per-case metrics."""
    cases = list(rows)
    row_lines = [Line(labels[_case_key(c)]) for c in cases]
    hard = _hard_marks(rows, cases)

    def per_case(title: str, get, **kw) -> dict:
        cells = [[get(rows[c][n]) for n in CONTROLLERS] for c in cases]
        return Matrix(title, row_lines, _COLUMNS, cells, corner="plant, square wave", **kw).to_json()

    out = [
        per_case(
            "RMS error after settling",
            lambda r: r["rms_error_mm"],
            unit="mm",
            marks=hard,
            notes={m: note for _, m, note in HARD_MARKS if any(m in v for v in hard.values())},
            missing="the run diverged",
        )
    ]
    out.append(
        Matrix(
            "Tracking on the nominal Airpel",
            [Line(label, unit, kind, better) for label, unit, _, kind, better in _TRACKING_LINES],
            _COLUMNS,
            [
                [tracking[n][k] * (100.0 if k == "moves_completed_frac" else 1.0) for n in CONTROLLERS]
                for *_, k, _, _ in _TRACKING_LINES
            ],
            corner="after settling",
            missing="no move settled",
        ).to_json()
    )
    out += [
        per_case(
            "Worst overshoot, up or down",
            lambda r: max(r["overshoot_up_pct"], r["overshoot_down_pct"]),
            unit="%",
            folded=True,
            missing="no step completed",
        ),
        per_case(
            "Rise time over the minimum-time bound",
            lambda r: r["rise_ratio"],
            unit="×",
            better="",  # a ratio to a bound, not a contest
            folded=True,
            missing="the load never rose through 90 % of a step",
            note="median upward 10–90 % rise of the run over the 10–90 % rise of the bang-bang step within the "
            "valve span, from mid-stroke (both crossings interpolated between samples)",
        ),
        per_case(
            "Stop contacts over the whole run",
            lambda r: r["stop_contacts"],
            kind="count",
            folded=True,
            note="from the first sample: a contact before settling is part of the start; one after it is a hard "
            "failure (marked in the first table)",
        ),
        per_case(
            "The first second: soft-limit passages before the first step",
            lambda r: r["start_soft_limit_passages"],
            kind="count",
            folded=True,
            note="soft limits 1 mm inside each stop (where the runtime trips); the reference held at mid-stroke "
            "until the first step at 1 s",
        ),
        per_case(
            "The first second: largest excursion from the held reference",
            lambda r: r["start_max_excursion_mm"],
            unit="mm",
            folded=True,
        ),
    ]
    return out


def _plot(r: ExperimentResult, out: Path, rms_plot: dict, labels: dict[str, str]) -> list[Path]:
    tr = r.traces
    t = tr["default"]["time_s"]
    top = [Series(t, tr["default"]["reference_mm"], "reference", "k--")]
    top += [Series(tr[n]["time_s"], tr[n]["position_mm"], LABELS[n]) for n in CONTROLLERS]
    cases = list(rms_plot)
    dots = DotPanel(
        [labels[c] for c in cases],
        {LABELS[n]: [rms_plot[c][n] for c in cases] for n in CONTROLLERS},
        "RMS error after settling (mm, log scale)",
        title="RMS error per plant and square wave",
        cap=50.0,
        height=0.11 * len(cases) + 0.5,
    )
    first = r.traces["default"]
    amp = float(np.nanmax(first["reference_mm"]) - np.nanmin(first["reference_mm"])) / 2
    return [
        save_figure(
            out / "controllers.png",
            "Every controller on the same plants",
            [Panel(top, "position (mm)", title=f"nominal Airpel, ±{fmt(amp)} mm square wave"), dots],
            width_in=8.0,
        )
    ]
