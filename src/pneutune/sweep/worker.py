"""What a worker runs: one row per (plant, controller), from the checked spec and the indices only.

`run_chunk(spec, tasks)` is what is sent to a joblib or Dask worker: a module-level function
(pickled by reference, so the worker imports it from its own pneutune), the checked spec as a
plain dict, and a list of ``(plant_id, controller_index)`` pairs.  No closure, no state of the
submitting process.  A run that raises becomes a row with its ``error``; it never ends the study.

Bit-identical rows need the same machine code in every process.  The twin and the controllers'
kernels are numba functions cached on disk (``cache=True``), and a process that compiled them
afresh computes the last bits of some results differently from one that loaded them from the
cache.  So rows are computed only in worker processes started once the cache is warm:
`warm_cache` (``python -m pneutune.sweep.worker SPEC.toml``) compiles and caches every kernel a
spec uses, in a process of its own, before the workers start (docs/sweeps.md).
"""

from __future__ import annotations

import dataclasses
import math
from typing import cast

import pyarrow as pa

from pneutune.metrics import FLAG_NAMES, METRIC_NAMES, classify, compute_metrics
from pneutune.rig.params import RigParams
from pneutune.sweep.spec import PLANT_EXTRAS, sample_plant, spec_for

_ARROW = {"float": pa.float64(), "int": pa.int64(), "bool": pa.bool_()}
_FIELD_TYPES = {f.name: cast(str, f.type) for f in dataclasses.fields(RigParams)}  # "float", "int", "bool"
#: Longest error message kept in a row (characters).
MAX_ERROR_CHARS = 500
#: Smallest lift headroom (u'_max - balance) / balance a plant must have to be judged: below it the
#: supply can barely hold the load up, and no controller can brake a downward step in time.
MIN_LIFT_HEADROOM = 0.10


def infeasible_reason(params) -> str | None:
    """Why no controller can position this plant (the valve span cannot hold or lift the load), or None."""
    from pneutune.control import ValveMap

    bal = params.nominal_balance_kpa
    try:
        vm = ValveMap.for_rig(params, choked=False)
    except ValueError as exc:
        return f"infeasible: {exc}"
    headroom = (vm.u_prime_max_kpa - bal) / abs(bal)
    if headroom < MIN_LIFT_HEADROOM:
        return (
            f"infeasible: the valves lift {vm.u_prime_max_kpa - bal:.0f} kPa above the {bal:.0f} kPa balance "
            f"({100 * headroom:.0f} % < {100 * MIN_LIFT_HEADROOM:.0f} %)"
        )
    return None


def run_id(plant_id: int, label: str) -> str:
    """The row's id: ``<plant_id>-<controller label>`` (e.g. ``17-self-tuning``)."""
    return f"{plant_id}-{label}"


def parse_run_id(text: str, labels: list[str]) -> tuple[int, int]:
    """(plant_id, controller_index) of a run id; ValueError names the id and the labels."""
    head, sep, label = text.partition("-")
    if not sep or not head.isdigit() or label not in labels:
        raise ValueError(f"run id {text!r}: expected <plant number>-<label> with a label of {', '.join(labels)}")
    return int(head), labels.index(label)


def row_schema(data: dict) -> pa.Schema:
    """The Arrow schema of the rows of a checked spec (runs.parquet's columns, in order)."""
    cols = [
        ("run_id", pa.string()),
        ("plant_id", pa.int64()),
        ("controller", pa.string()),
        ("controller_index", pa.int64()),
        ("seed", pa.int64()),
        ("cylinder", pa.string()),
        ("reference", pa.string()),
        ("delay_samples", pa.int64()),
    ]
    if "friction_scale" in data["plant"]:
        cols.append(("friction_scale", pa.float64()))
    for name, d in data["plant"].items():
        if name in PLANT_EXTRAS:
            continue
        cols.append((name, _ARROW[_FIELD_TYPES[name]]))
        if d["scale"]:
            cols.append((f"{name}_factor", pa.float64()))
    cols += [(m, pa.bool_() if m in FLAG_NAMES else pa.float64()) for m in METRIC_NAMES]
    cols += [
        ("hard_failure", pa.bool_()),
        ("spec_failure", pa.bool_()),
        ("reasons", pa.string()),
        ("error", pa.string()),
        ("infeasible", pa.bool_()),
    ]
    return pa.schema(cols)


def run_one(
    data: dict,
    plant_id: int,
    controller_index: int,
    *,
    keep_trace: bool = False,
    impl: str | None = None,
    c_parts: bool = False,
):
    """Run controller `controller_index` on plant `plant_id` of the checked spec `data`.

    Returns the row (a dict keyed as `row_schema`), or ``(row, trace)`` with `keep_trace`
    (the trace is None when the run crashed). `impl` overrides the spec's ``[sweep] impl``; `c_parts` runs the
    Python loop on the parts the C loop uses (the C twin, the self-tuners' C ports): what ``impl = "c"`` must equal
    bit for bit (tests/sweep, benchmarks/sweep_scaling.py).
    """
    impl = data["sweep"].get("impl", "python") if impl is None else impl

    c = data["controllers"][controller_index]
    row: dict = {
        "run_id": run_id(plant_id, c["label"]),
        "plant_id": plant_id,
        "controller": c["label"],
        "controller_index": controller_index,
    }
    trace = None
    try:
        plant = sample_plant(data, plant_id)
        row.update(
            seed=plant.seed,
            cylinder=plant.cylinder,
            reference=plant.reference,
            delay_samples=plant.delay_samples,
            **plant.values,
        )
        row.update({f"{k}_factor": v for k, v in plant.factors.items()})
        if "friction_scale" in data["plant"]:
            row["friction_scale"] = plant.friction_scale
        params = plant.params()
        why = infeasible_reason(params)
        if why is not None:  # a plant no controller can hold is not a controller's failure: kept, not counted
            row.update({m: (None if m in FLAG_NAMES else math.nan) for m in METRIC_NAMES})
            row.update(hard_failure=False, spec_failure=False, reasons=why, error=None, infeasible=True)
            return (row, None) if keep_trace else row
        trace, m = _simulate(data, plant, params, c, impl, c_parts)
        hard, soft, reasons = classify(m, spec_for(data, plant.cylinder))
        row.update(m)
        row.update(hard_failure=hard, spec_failure=soft, reasons="; ".join(reasons), error=None, infeasible=False)
    except Exception as exc:  # noqa: BLE001 - any failure of one run is that run's row, not the study's end
        msg = f"{type(exc).__name__}: {exc}".splitlines()[0][:MAX_ERROR_CHARS]
        row.update({m: (None if m in FLAG_NAMES else math.nan) for m in METRIC_NAMES})
        row.update(hard_failure=True, spec_failure=True, reasons=f"crashed: {msg}", error=msg, infeasible=False)
        trace = None
    return (row, trace) if keep_trace else row


def _simulate(data: dict, plant, params, c: dict, impl: str, c_parts: bool) -> tuple:
    """(trace, metrics) of controller entry `c` on one sampled plant: built by the factory (its C port where the
    loop is C), run, and judged by `pneutune.metrics.compute_metrics`."""
    from pneutune.control import ValveMap
    from pneutune.experiments.runs import simulate_run
    from pneutune.factory import build_controller, c_port_of
    from pneutune.reference import parse_reference
    from pneutune.simulation import has_c_port

    vm = ValveMap.for_rig(params, choked=False)
    c_build = impl == "c" or c_parts
    name = c_port_of(c["name"]) if c_build else c["name"]
    ctrl = build_controller(name, params, vm, **c["args"])
    # impl = "c": the whole loop in C for a controller with a C port, the Python loop over the C twin otherwise
    loop = "c" if impl == "c" and has_c_port(ctrl) else "python"
    trace = simulate_run(
        params,
        ctrl,
        vm,
        parse_reference(plant.reference),
        data["sweep"]["duration_s"],
        seed=plant.seed,
        delay_samples=plant.delay_samples,
        impl=loop,
        integrator="c" if c_build else None,
    )
    m = compute_metrics(
        trace,
        settle_s=data["sweep"]["settle_s"],
        stroke_mm=params.stroke_mm,
        true_balance_kpa=params.nominal_balance_kpa,
    )
    return trace, m


def run_chunk(data: dict, tasks: list) -> list[dict]:
    """Rows of several runs: `tasks` is a list of ``(plant_id, controller_index)``."""
    return [run_one(data, int(i), int(j)) for i, j in tasks]


def warm_cache(data: dict) -> None:
    """Compile (or load) every numba kernel the spec's runs use, so numba's disk cache holds them.

    Meant for a process of its own (`main`): its code is then fresh-compiled, but every process
    started afterwards loads the cached code, the same in all of them.
    """
    short = dict(data, sweep=dict(data["sweep"], duration_s=0.2, settle_s=0.0))
    for j in range(len(data["controllers"])):
        run_one(short, 0, j)


def main(argv: list[str] | None = None) -> int:
    """``python -m pneutune.sweep.worker SPEC.toml``: warm numba's cache for a spec (or, with ``-``,
    for the checked spec as JSON on stdin).  Run it once per machine before starting Dask workers."""
    import json
    import sys

    from pneutune.sweep.spec import load_spec

    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m pneutune.sweep.worker SPEC.toml | -", file=sys.stderr)
        return 2
    data = json.load(sys.stdin) if args[0] == "-" else load_spec(args[0]).data
    warm_cache(data)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
