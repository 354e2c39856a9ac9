"""fit_integrating_model recovers eq. (11) from data of a known linear plant."""

import numpy as np
import pytest

from pneutune.ident import fit_integrating_model


def _simulate(a1, b2, bal, n=600, seed=0, noise=0.0):
    rng = np.random.default_rng(seed)
    u = bal + 40.0 * np.sign(np.sin(np.arange(n) * 2 * np.pi / 80)) + 5.0 * rng.standard_normal(n)
    y = np.zeros(n)
    dy_prev = 0.0
    for t in range(2, n):
        dy = -a1 * dy_prev + b2 * (u[t - 2] - bal)
        y[t] = y[t - 1] + dy
        dy_prev = dy
    return y + noise * rng.standard_normal(n), u


def test_recovers_the_papers_model():
    y, u = _simulate(-0.75, 0.0591, 177.0)
    m = fit_integrating_model(y, u, sample_time=0.036)
    assert m.a1 == pytest.approx(-0.75, abs=1e-9)
    assert m.b2 == pytest.approx(0.0591, rel=1e-9)
    assert m.balance_kpa == pytest.approx(177.0, rel=1e-9)
    np.testing.assert_allclose(m.A, [1, -1.75, 0.75], atol=1e-9)
    np.testing.assert_allclose(m.B, [0, 0, 0.0591], atol=1e-12)


def test_unidentifiable_data_say_why():
    with pytest.raises(ValueError, match="too short"):
        fit_integrating_model(np.zeros(5), np.zeros(5))
    with pytest.raises(ValueError, match="constant"):
        fit_integrating_model(np.arange(100.0), np.full(100, 3.0))
    with pytest.raises(ValueError, match="NaN"):
        fit_integrating_model([np.nan] * 50, np.zeros(50))
    with pytest.raises(ValueError, match="length"):
        fit_integrating_model(np.zeros(50), np.zeros(40))


def test_longest_finite_run_skips_gaps():
    from pneutune.ident import longest_finite_run

    y = np.array([1.0, np.nan, 2, 3, 4, 5, np.nan, 6, 7])
    u = np.array([1.0, 1, 1, 1, 1, 1, 1, np.nan, 1])
    assert longest_finite_run(y, u) == slice(2, 6)
    assert longest_finite_run(np.array([np.nan])) == slice(0, 0)
