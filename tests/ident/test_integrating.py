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


# --- issue 26: the fit % on held-out data ------------------------------------------------------------------


def _simulate_eq11(n=400, a1=-0.75, b2=0.0591, balance=177.0, noise=0.0, seed=0):
    """y from eq. (11) under a square-wave command about the balance, with white noise on the velocity."""
    import numpy as np

    rng = np.random.default_rng(seed)
    u = balance + 15.0 * np.sign(np.sin(np.arange(n) / 9.0)) + rng.normal(0, 2.0, n)
    y = np.zeros(n)
    d = -b2 * balance
    for k in range(2, n):
        v = -a1 * (y[k - 1] - y[k - 2]) + b2 * u[k - 2] + d + noise * rng.standard_normal()
        y[k] = y[k - 1] + v
    return y, u


def test_holdout_fit_of_an_exact_model_is_100_percent():
    from pneutune.ident import holdout_fit

    y, u = _simulate_eq11()
    h = holdout_fit(y, u, sample_time=0.0365)
    assert h.n_fit == 280 and h.n_holdout == 120
    assert h.fit_pct == pytest.approx(100.0, abs=1e-6) and h.fit_pct_train == pytest.approx(100.0, abs=1e-6)
    assert h.model.a1 == pytest.approx(-0.75, abs=1e-9) and h.model.b2 == pytest.approx(0.0591, rel=1e-9)


def test_holdout_fit_is_the_normalised_error_on_the_unseen_part():
    """With noise the held-out fit is below 100 %, and equals the formula computed by hand on the last 30 %
    from a model fitted to the first 70 % only."""
    import numpy as np

    from pneutune.ident import fit_integrating_model, holdout_fit

    y, u = _simulate_eq11(noise=0.3, seed=3)
    h = holdout_fit(y, u)
    m = fit_integrating_model(y[:280], u[:280])
    assert h.model == m
    v = np.diff(y[278:])[1:]
    pred = -m.a1 * np.diff(y[278:])[:-1] + m.b2 * u[278:-2] + m.d
    want = 100 * (1 - np.linalg.norm(v - pred) / np.linalg.norm(v - v.mean()))
    assert h.fit_pct == pytest.approx(want, rel=1e-12)
    assert 0 < h.fit_pct < 99.0


def test_holdout_fit_refuses_too_little_data():
    from pneutune.ident import holdout_fit

    y, u = _simulate_eq11(n=60)
    with pytest.raises(ValueError, match="too short to hold 30% out: 18 samples"):
        holdout_fit(y, u)
    with pytest.raises(ValueError, match="holdout must lie between 0 and 1"):
        holdout_fit(y, u, holdout=1.0)


def test_to_control_names_the_signals():
    pytest.importorskip("control")
    from pneutune.ident import IntegratingModel

    m = IntegratingModel(a1=-0.75, b2=0.0591, d=-0.0591 * 177, balance_kpa=177.0, residual_std=0.0, sample_time=0.0365)
    tf = m.to_control()
    assert tf.input_labels == ["u_prime_kpa"] and tf.output_labels == ["position_mm"] and tf.dt == 0.0365
    assert list(tf.den[0][0]) == [1.0, -1.75, 0.75]
