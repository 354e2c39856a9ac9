"""Monte Carlo robustness studies: any controller of `pneutune.factory` over a sampled plant envelope.

    >>> from pneutune.sweep import load_spec, run_sweep
    >>> table = run_sweep(load_spec("examples/sweeps/quick.toml"), "out/quick", workers=2)  # doctest: +SKIP

- `load_spec` / `parse_spec`: the TOML spec, checked (`pneutune.sweep.spec`);
- `run_sweep`: run it in this process, on a joblib/loky pool or on a Dask cluster, resumable in
  an output directory (`pneutune.sweep.engine`); rows are judged by `pneutune.metrics`;
- `sample_plant`, `run_one`: one run's plant and row, as a worker computes them;
- `rerun`: one row of a study again, with its trace.

Importing this package registers the report's envelope study (`pneutune.sweep.study`) as the experiment
``envelope`` of `pneutune reproduce` (`pneutune.experiments.register_experiment`; the experiments room stands
below this one and cannot import it).

docs/sweeps.md has the spec format, the outputs and how to run on a Dask cluster.
"""

from pneutune.experiments import Context, ExperimentResult, register_experiment
from pneutune.sweep.engine import Journal, load_runs, rerun, run_sweep
from pneutune.sweep.spec import PlantSample, SweepSpec, load_spec, parse_spec, sample_plant
from pneutune.sweep.worker import row_schema, run_chunk, run_id, run_one


def _envelope(ctx: Context) -> ExperimentResult:
    """The envelope study (imported when it runs: the reproduction's other experiments need none of it)."""
    from pneutune.sweep import study

    return study.run(ctx)


# its sweep computes on worker processes: `pneutune reproduce` starts it first, in a thread
register_experiment("envelope", _envelope, background=True)

__all__ = [
    "Journal",
    "PlantSample",
    "SweepSpec",
    "load_runs",
    "load_spec",
    "parse_spec",
    "rerun",
    "row_schema",
    "run_chunk",
    "run_id",
    "run_one",
    "run_sweep",
    "sample_plant",
]
