"""Issue 22's figure: position and friction through stick-slip reversals on the lip seal (`friction_reversal`)."""

from __future__ import annotations

import numpy as np

from pneutune.experiments.friction_reversal import friction_reversal, plot_friction_reversal
from pneutune.rig import LIP_SEAL


def test_friction_reversal_runs_and_draws(tmp_path):
    runs = friction_reversal(duration_s=14.0, window_s=(10.0, 14.0))
    assert [r.label.split(",")[0] for r in runs] == ["no compensation (today's default)", "compensation"]
    base, comp = runs
    assert len(base.time_s) == len(comp.time_s) > 50 and base.time_s[0] >= 10.0
    assert not np.any(base.estimated_friction_n)  # no compensation, no estimate
    # the estimate changes sign with the reversals and stays within the twin's friction range
    est = comp.estimated_friction_n
    assert est.max() > 0 > est.min()
    assert np.max(np.abs(est)) <= np.max(np.abs(comp.true_friction_n)) + 1e-9
    # the default prior is the twin's own level at the pressures of the run (2.5 N + 0.010 N/kPa x (p1 + p2))
    fc = float(comp.label.split("prior ")[1].split(" /")[0])
    assert LIP_SEAL.coulomb_n < fc < LIP_SEAL.coulomb_n + LIP_SEAL.coulomb_n_per_kpa * 1000.0
    png = plot_friction_reversal(runs, tmp_path / "friction_reversal.png")
    assert png.is_file() and png.stat().st_size > 10_000
