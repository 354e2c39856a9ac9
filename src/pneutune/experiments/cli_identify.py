"""`pneutune identify`: the paper's integrating model, eq. (11), fitted to a logged run."""

from __future__ import annotations

import enum
import math
from pathlib import Path
from typing import Any

import numpy as np
import typer

from pneutune.ident import HOLDOUT_FRACTION

#: The sample time `identify` states is the median step of the log's time_s rounded to this many decimals of a
#: second (1 µs): the float median of 36.5-ms steps is 0.0365000000000002 s, and a loop's period is set to far
#: coarser than 1 µs (the paper's 36.5 ms; a LabJack T7's stream clock ticks in µs).
SAMPLE_TIME_DECIMALS = 6

_PHASE = typer.Option(
    None,
    "--phase",
    metavar="NAME",
    help="A commissioning log: fit this phase only (names in its sidecar; 'all' = the whole log). "
    "Default (without --start/--end): its last identification phase, the one the session's model was fitted on.",
)
_HOLDOUT = typer.Option(
    HOLDOUT_FRACTION,
    "--holdout",
    metavar="FRACTION",
    help="Share of the samples (the last ones) held out to validate on: the fit % is the model fitted to the "
    "rest predicting their velocity (between 0.05 and 0.9).",
)
_PLOT = typer.Option(
    None,
    "--plot",
    metavar="PNG",
    help="Draw the measured and predicted velocity and the residuals (fitted and held-out samples) into this PNG.",
)


class ModelFit(str, enum.Enum):
    """How `identify` fits eq. (11) (`pneutune.ident.fit_plant_model`)."""

    auto = "auto"  #: plain, or on the sliding rows when a seal held the load (as `pneutune commission` does)
    plain = "plain"  #: every row (`fit_integrating_model`)
    sliding = "sliding"  #: the rows where the load slides, with a Coulomb term (`fit_sliding_model`)


_FIT = typer.Option(
    ModelFit.auto,
    "--fit",
    help="auto: eq. (11) on every row, or, when a seal held the load in more than 10 % of them, on the rows where "
    "it slid with a Coulomb term (as `pneutune commission` fits it); plain: every row; sliding: the sliding rows.",
)
_JSON = typer.Option(
    False, "--json", help="Print the model, the fit % and the transfer function as one JSON object on stdout."
)


def identify(
    log: Path = typer.Argument(..., help="CSV of a run (from `simulate`, `run` or `commission`)."),
    start: float | None = typer.Option(None, "--start", help="Fit only samples at time_s >= this (s)."),
    end: float | None = typer.Option(None, "--end", help="Fit only samples at time_s < this (s)."),
    phase: str | None = _PHASE,
    holdout: float = _HOLDOUT,
    plot: str | None = _PLOT,
    as_json: bool = _JSON,
    fit: ModelFit = _FIT,
) -> None:
    """Fit the paper's integrating model, eq. (11), to a logged run and print it; warn when the fit is poor.

    Also prints the fit % on held-out data (the model fitted to the first part of the samples
    predicting the velocity of the last --holdout, which it never saw) and, with the `control`
    extra installed, the model as a python-control TransferFunction from u' (kPa) to y (mm).
    """
    from pneutune.ident import fit_plant_model, holdout_fit
    from pneutune.runtime.log import read_log_lines
    from pneutune.validate import nonempty_path, number

    for flag, v in (("--start", start), ("--end", end)):
        if v is not None:
            number(flag, v, unit="s")
    if start is not None and end is not None and not end > start:
        raise ValueError(f"--end {end:g} s: must be after --start {start:g} s")
    number("--holdout", holdout, ge=0.05, le=0.9)
    plot_path = Path(nonempty_path("--plot", plot)) if plot is not None else None
    if plot_path is not None and not plot_path.parent.exists():
        raise OSError(f"cannot write --plot {plot_path}: directory {plot_path.parent} does not exist")
    cols, lines = read_log_lines(log, numeric=("position_mm", "u_prime_kpa"), numeric_if_present=("time_s",))
    y_all, u_all = cols["position_mm"], cols["u_prime_kpa"]
    t = cols.get("time_s")
    breaks = np.zeros(len(y_all), dtype=bool)  # breaks[k]: sample k does not follow sample k-1
    ts = None
    if t is not None:
        ts, breaks = _timebase(log, t, lines)
    sel, what = _selection(log, len(y_all), t, start, end, phase)
    ok = np.isfinite(y_all) & np.isfinite(u_all) & sel
    run = _longest_stretch(ok, breaks)  # skip I/O misses and skipped deadlines
    y, u = y_all[run], u_all[run]
    try:
        plant = fit_plant_model(y, u, sample_time=ts, fit=ModelFit(fit).value)
    except ValueError as exc:
        where = f"lines {lines[run.start]}-{lines[run.stop - 1]}" if run.stop > run.start else "no usable rows"
        raise ValueError(f"{log}: {where}{f' of {what}' if what else ''}: {exc}") from None
    m = plant.model
    try:
        held = holdout_fit(y, u, holdout=holdout, sample_time=ts)
        held_note = ""
    except ValueError as exc:  # too short to hold a part out, or its first part does not excite the model
        held, held_note = None, str(exc)
    n_all = int(sel.sum())
    warnings = _fit_warnings(log, plant, y, u, ts) + ([f"plain fit: {plant.note}"] if plant.note else [])
    tf, tf_note = _transfer_function(m)
    stretch = (
        f" (longest unbroken stretch of {n_all}, lines {lines[run.start]}-{lines[run.stop - 1]})"
        if len(y) < n_all
        else ""
    )
    if as_json:
        typer.echo(_identify_json(log, plant, y, ts, what, stretch, held, held_note, tf, tf_note, warnings))
    else:
        _identify_text(plant, y, ts, what, stretch, held, held_note, tf, tf_note)
    for warning in warnings:
        typer.echo(f"warning: {warning}", err=True)
    if plot_path is not None:
        t_run = t[run] if t is not None else np.arange(len(y)) * (ts or 1.0)
        _plot_residuals(plot_path, log, m, y, u, t_run, held, ts)
        if not as_json:
            typer.echo(f"wrote {plot_path}")


def _transfer_function(m) -> tuple[Any, str]:
    """(the python-control TransferFunction of `m`, "") or (None, why not: the extra is not installed)."""
    try:
        return m.to_control(), ""
    except ImportError:
        return None, "install the control extra (pip install 'pneutune[control]') for a python-control TransferFunction"


def _ms(ts: float) -> str:
    """A sample time (s) in ms to its resolution (1 µs, `SAMPLE_TIME_DECIMALS`), trailing zeros dropped: 36.5, 30.0."""
    text = f"{ts * 1e3:.{SAMPLE_TIME_DECIMALS - 3}f}".rstrip("0")
    return text + "0" if text.endswith(".") else text


def _identify_text(plant, y, ts, what, stretch, held, held_note, tf, tf_note) -> None:
    """`identify`'s printout: the selection, the parameters, the polynomials, the fit % and the transfer function."""
    m = plant.model
    if what:
        typer.echo(f"selection    {what}")
    typer.echo(f"samples      {len(y)}" + (f" at {_ms(ts)} ms" if ts else "") + stretch)
    typer.echo(f"a1           {m.a1:.4f}")
    typer.echo(f"b2           {m.b2:.5f} mm/kPa/sample²")
    typer.echo(f"balance      {m.balance_kpa:.2f} kPa")
    typer.echo(f"residual std {m.residual_std:.4g} mm/sample")
    if plant.sliding:
        typer.echo(
            f"held         fitted on the rows where the load slid, with a Coulomb term {m.coulomb_kpa:.2f} kPa: the "
            f"load was held still (by a seal, or on a stop) in {100 * plant.held_share:.0f} % of the rows "
            "(--fit plain: every row)"
        )
    typer.echo(f"A(z^-1)      {_poly(m.A, 4)}")
    typer.echo(f"B(z^-1)      {_poly(m.B, 5)}")
    typer.echo(
        f"model        A(z^-1) y(k) = B(z^-1) u'(k) + d, d = {m.d:.4g} mm"
        + (f", Ts = {_ms(ts)} ms" if ts else "")
        + " (eq. 11)"
    )
    if held is not None:
        typer.echo(
            f"fit          {held.fit_pct:.1f} % on held-out data: the model fitted to the first {held.n_fit} samples "
            f"predicts the velocity of the last {held.n_holdout} one step ahead ({held.fit_pct_train:.1f} % on "
            "those it was fitted on; 100 % = exact, 0 % = no better than their mean)"
            + (" — of eq. (11) fitted on every row" if plant.sliding else "")
        )
    else:
        typer.echo(f"fit          no held-out fit: {held_note}")
    if tf is not None:
        body = str(tf).split("\n\n", 1)[-1]  # the fraction, without python-control's header of signal names
        where = f", Ts {_ms(ts)} ms" if ts else ""
        typer.echo(f"transfer fn  python-control TransferFunction from u' (kPa) to y (mm), balance removed{where}:")
        typer.echo(body.rstrip("\n"))
    else:
        typer.echo(f"transfer fn  {tf_note}")


def _identify_json(log, plant, y, ts, what, stretch, held, held_note, tf, tf_note, warnings) -> str:
    """`identify --json`: one object (strict JSON: NaN as null) with the model, the fit and the transfer function."""
    m = plant.model
    import json

    from pneutune._json import json_safe

    out: dict[str, Any] = {
        "log": str(log),
        "selection": what or None,
        "samples": len(y),
        "stretch": stretch.strip(" ()") or None,
        "sample_time_s": ts,
        "model": {
            "a1": m.a1,
            "b2": m.b2,
            "d": m.d,
            "balance_kpa": m.balance_kpa,
            "residual_std": m.residual_std,
            "coulomb_kpa": m.coulomb_kpa if plant.sliding else None,
            "A": [float(c) for c in m.A],
            "B": [float(c) for c in m.B],
        },
        "fit": "sliding" if plant.sliding else "plain",
        "held_share": plant.held_share,
        "fit_pct_holdout": None if held is None else held.fit_pct,
        "fit_pct_train": None if held is None else held.fit_pct_train,
        "holdout_samples": None if held is None else held.n_holdout,
        "holdout_note": held_note or None,
        "transfer_function": None
        if tf is None
        else {
            "num": [float(c) for c in np.ravel(tf.num[0][0])],
            "den": [float(c) for c in np.ravel(tf.den[0][0])],
            "dt": ts,
            "input": "u_prime_kpa",
            "output": "position_mm",
        },
        "transfer_function_note": tf_note or None,
        "warnings": list(warnings),
    }
    return json.dumps(json_safe(out), indent=2, allow_nan=False)


def _plot_residuals(path: Path, log: Path, m, y, u, t, held, ts) -> None:
    """The measured and predicted velocity (one step ahead, eq. 11) and the residuals, fitted and held-out apart."""
    from pneutune.ident import predict_velocity
    from pneutune.report.plots import Panel, Series, save_figure

    dy = np.diff(y)[1:]
    pred = predict_velocity(m, y, u)
    tt = np.asarray(t, dtype=float)[2:]
    per = " / sample"
    split = None if held is None else held.n_fit - 2  # index of the first held-out prediction
    resid = dy - pred
    panels = [
        Panel(
            [Series(tt, dy, "measured y(k) - y(k-1)"), Series(tt, pred, "predicted (eq. 11, one step)", "--")],
            f"velocity (mm{per})",
        )
    ]
    dots = {"ms": 3}
    if held is not None and split is not None:
        r_held = dy - predict_velocity(held.model, y, u)  # the model that never saw the held-out part
        panels.append(
            Panel(
                [
                    Series(tt[:split], r_held[:split], f"fitted samples ({held.fit_pct_train:.1f} % fit)", ".", dots),
                    Series(tt[split:], r_held[split:], f"held-out samples ({held.fit_pct:.1f} % fit)", ".", dots),
                ],
                f"residual, held-out fit (mm{per})",
                hlines=[(0.0, "zero", ":")],
            )
        )
    panels.append(Panel([Series(tt, resid, "residual of the printed model", ".", dots)], f"residual (mm{per})"))
    title = f"identify {Path(log).name}: a1 {m.a1:.3f}, b2 {m.b2:.4f}, balance {m.balance_kpa:.1f} kPa"
    save_figure(path, title, panels)


#: The share of the velocity's variance a usable eq. (11) fit explains at least: the commissioning's own
#: identification travel on the twin reaches 0.997, a fit across a whole commissioning log (rest, lift-off,
#: balance search and travel together) 0.86 with b2 a hundredth of the travel's (measured, issue 23).
MIN_EXPLAINED = 0.95


def _selection(
    log: Path, n: int, t: np.ndarray | None, start: float | None, end: float | None, phase: str | None
) -> tuple[np.ndarray, str]:
    """(rows to fit, what they are): the --phase (or a commissioning log's identification phase) within the
    --start / --end window."""
    from pneutune.runtime.log import read_sidecar, sidecar_path

    sel = np.ones(n, dtype=bool)
    what: list[str] = []
    phases: list[dict] = []
    if sidecar_path(log).exists():
        try:
            meta = read_sidecar(log)
            found = (meta.get("outcome") or {}).get("phases") or meta.get("phases") or []
            phases = [p for p in found if isinstance(p, dict) and "name" in p and "first_row" in p]
        except (OSError, ValueError, AttributeError):
            phases = []
    names = [str(p["name"]) for p in phases]
    if phase is None:  # a time window alone selects from the whole log
        ident = [p for p in phases if str(p["name"]).startswith("identification")]
        chosen = ident[-1] if ident and start is None and end is None else None
    elif phase == "all":
        chosen = None
        what.append("the whole log (--phase all)")
    else:
        if not phases:
            raise ValueError(
                f"--phase {phase!r}: {log} has no phases (its sidecar lists none: not a commissioning log)"
            )
        if phase not in names:
            raise ValueError(f"--phase {phase!r}: not a phase of {log} (its phases: {', '.join(names)}, or all)")
        chosen = phases[len(names) - 1 - names[::-1].index(phase)]
    if chosen is not None:
        first = int(chosen["first_row"])
        rows = int(chosen.get("rows", n - first))
        sel[:] = False
        sel[first : first + rows] = True
        default = " (the commissioning's fit; --phase all for the whole log)" if phase is None else ""
        what.append(f"phase {chosen['name']}, rows {first + 1}-{first + rows} of {n}{default}")
    if start is not None or end is not None:
        if t is None:
            raise ValueError(f"--start / --end: {log} has no time_s column")
        lo = -np.inf if start is None else start
        hi = np.inf if end is None else end
        sel &= (t >= lo) & (t < hi)
        what.append(f"time {lo:g}-{hi:g} s")
        if not sel.any():
            raise ValueError(f"--start / --end: no sample of {log} lies in {lo:g}-{hi:g} s")
    return sel, ", ".join(what)


def _fit_warnings(log: Path, plant, y: np.ndarray, u: np.ndarray, ts: float | None) -> list[str]:
    """Why the fit may not be the plant's: implausible (`loop.supervisor.implausible_model`), b2 far from what
    gravity predicts, little of the velocity explained (over the rows fitted), an ill-conditioned regressor (the
    commissioning's bounds)."""
    from pneutune.devices import GRAVITY_M_S2
    from pneutune.ident import sliding_rows
    from pneutune.ident.models import REST_SPEED_MM_S
    from pneutune.loop.supervisor import implausible_model
    from pneutune.runtime.commission import CommissionSettings
    from pneutune.runtime.log import read_sidecar, sidecar_path

    m = plant.model

    settings = CommissionSettings()
    limits = (-math.inf, math.inf)
    if sidecar_path(log).exists():
        try:
            lim = (read_sidecar(log).get("valve_map") or {}).get("limits_kpa")
            limits = (float(lim[0]), float(lim[1])) if lim else limits
        except (OSError, ValueError, TypeError, AttributeError, IndexError):
            pass
    out = []
    why = implausible_model(float(m.a1), float(m.b2), float(m.balance_kpa), limits)
    if why is not None:
        out.append(f"implausible model: {why}")
    if ts and m.b2 > 0 and m.balance_kpa > 0:
        gravity_b2 = 1e3 * GRAVITY_M_S2 * ts**2 / m.balance_kpa  # a free mass M = A1 Bp / g
        lo, hi = settings.scale_band
        if not lo <= m.b2 / gravity_b2 <= hi:
            out.append(
                f"b2 = {m.b2:.5f} is {m.b2 / gravity_b2:.3g} x what gravity predicts from the fitted balance "
                f"({gravity_b2:.4f} mm/kPa/sample^2; outside {lo:g}-{hi:g} x): not this plant's gain?"
            )
    dy = np.diff(y)
    fitted = dy[1:][sliding_rows(y, REST_SPEED_MM_S * ts)] if plant.sliding and ts else dy[1:]
    var = float(np.var(fitted)) if fitted.size > 1 else 0.0
    explained = 1.0 - m.residual_std**2 / var if var > 0 else math.nan
    if math.isfinite(explained) and explained < MIN_EXPLAINED:
        out.append(
            f"poor fit: the model explains {100 * explained:.0f} % of the velocity's variance (residual std "
            f"{m.residual_std:.3g} mm/sample; a usable fit explains >= {100 * MIN_EXPLAINED:.0f} %): "
            "does the data mix phases? (--phase, --start/--end)"
        )
    if dy.size > 2:
        phi = np.column_stack([dy[:-1], u[: len(dy) - 1], np.ones(len(dy) - 1)])
        cond = float(np.linalg.cond(phi / np.maximum(np.abs(phi).max(axis=0), 1e-300)))
        if not cond <= settings.max_condition:
            out.append(
                f"ill-conditioned: the regressor's condition number {cond:.3g} exceeds {settings.max_condition:g} "
                "(not enough excitation)"
            )
    return out


def _poly(c, digits: int) -> str:
    """A polynomial in z^-1 as text: ``1 - 1.75 z^-1 + 0.75 z^-2``."""
    terms: list[str] = []
    for i, v in enumerate(np.asarray(c, dtype=float)):
        if v == 0:
            continue
        mag = f"{abs(v):.{digits}g}"
        term = mag if i == 0 else f"{mag} z^-{i}"
        terms.append((("-" if v < 0 else "") if not terms else (" - " if v < 0 else " + ")) + term)
    return "".join(terms) or "0"


def _timebase(log: Path, t: np.ndarray, lines: np.ndarray) -> tuple[float | None, np.ndarray]:
    """(sample time, breaks) of a log's time column; ValueError names the line of a bad step.

    The sample time is the median step rounded to 1 µs (`SAMPLE_TIME_DECIMALS`).

    A step of a whole number of sample times (a deadline the runner skipped) breaks the data
    like an I/O miss; a time that does not increase, or a step that is not a whole number of
    sample times, is refused: eq. (11) needs a fixed sample time.
    """
    breaks = np.zeros(len(t), dtype=bool)
    if len(t) < 2:
        return None, breaks
    bad = np.nonzero(~np.isfinite(t))[0]
    if bad.size:
        raise ValueError(f"{log}: line {lines[bad[0]]}, column 'time_s': {t[bad[0]]} is not a finite time")
    dt = np.diff(t)
    back = np.nonzero(dt <= 0)[0]
    if back.size:
        k = back[0] + 1
        raise ValueError(
            f"{log}: line {lines[k]}, column 'time_s': {t[k]:g} s does not increase from "
            f"{t[k - 1]:g} s on line {lines[k - 1]} (time must run forwards)"
        )
    median = float(np.median(dt))
    ts = round(median, SAMPLE_TIME_DECIMALS) or median  # to 1 µs (a sub-µs step kept as it is)
    ratio = dt / ts
    whole_steps = np.round(ratio)
    off = np.nonzero(np.abs(ratio - whole_steps) > 0.02)[0]
    if off.size:
        k = off[0] + 1
        raise ValueError(
            f"{log}: line {lines[k]}, column 'time_s': a step of {dt[k - 1] * 1e3:.4g} ms where the "
            f"sample time is {ts * 1e3:.4g} ms (the median step): eq. (11) needs uniform samples"
        )
    breaks[1:] = whole_steps > 1
    return ts, breaks


def _longest_stretch(ok: np.ndarray, breaks: np.ndarray) -> slice:
    """The longest run of consecutive `ok` samples none of which (after its first) `breaks` the data."""
    best, start = slice(0, 0), None

    def close(stop: int) -> None:
        nonlocal best
        if start is not None and stop - start > best.stop - best.start:
            best = slice(start, stop)

    for k in range(len(ok)):
        if not ok[k]:
            close(k)
            start = None
        elif start is None:
            start = k
        elif breaks[k]:
            close(k)
            start = k
    close(len(ok))
    return best
