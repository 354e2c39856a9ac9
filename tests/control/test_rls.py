"""RecursiveLeastSquares: recovery, the textbook update as a special case, safeguards, 10^6 samples."""

import math

import numpy as np
import pytest
from numba import njit

from pneutune.control import RecursiveLeastSquares
from pneutune.control import _kernels as K


def _arx_data(theta_true, n, noise, seed):
    """y(t) = -a1 y(t-1) - a2 y(t-2) + b1 u(t-1) + b2 u(t-2) + e: regressors and targets."""
    rng = np.random.default_rng(seed)
    a1, a2, b1, b2 = theta_true
    u = rng.standard_normal(n)
    y = np.zeros(n)
    for t in range(2, n):
        y[t] = -a1 * y[t - 1] - a2 * y[t - 2] + b1 * u[t - 1] + b2 * u[t - 2] + noise * rng.standard_normal()
    phi = np.column_stack([-y[1:-1], -y[:-2], u[1:-1], u[:-2]])
    return phi, y[2:]


@pytest.mark.parametrize("seed", range(4))
def test_recovers_random_arx_from_noisy_data(seed):
    rng = np.random.default_rng(100 + seed)
    p = rng.uniform(-0.8, 0.8, 2)  # stable real poles
    theta_true = np.array([-(p[0] + p[1]), p[0] * p[1], *rng.uniform(0.5, 2.0, 2)])
    phi, y = _arx_data(theta_true, 4000, 0.05, seed)
    rls = RecursiveLeastSquares(4, forgetting=1.0, covariance0=100.0)
    for row, target in zip(phi, y, strict=True):
        rls.update(row, target)
    np.testing.assert_allclose(rls.theta, theta_true, atol=0.01)
    # with lambda = 1 RLS is least squares regularised by the prior (theta0 = 0, P0 = 100 I)
    batch = np.linalg.solve(phi.T @ phi + np.eye(4) / 100.0, phi.T @ y)
    np.testing.assert_allclose(rls.theta, batch, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(rls.covariance, np.linalg.inv(phi.T @ phi + np.eye(4) / 100.0), rtol=1e-6)
    assert rls.n_updates == len(y) and rls.n_resets == 0


def _textbook(phi, y, lam, theta0, P0):
    """The textbook RLS (Å&W Ch. 2): K = P phi / (lam + phi' P phi), P <- (P - K phi' P) / lam."""
    th = np.array(theta0, dtype=float)
    P = np.array(P0, dtype=float)
    out = []
    for f, t in zip(phi, y, strict=True):
        Pf = P @ f
        Kg = Pf / (lam + f @ Pf)
        e = t - f @ th
        th = th + Kg * e
        P = (P - np.outer(Kg, Pf)) / lam
        out.append((th.copy(), P.copy(), Kg, e))
    return out


def test_without_safeguards_it_is_the_textbook_update():
    phi, y = _arx_data([-1.2, 0.35, 1.0, 0.5], 600, 0.05, 7)
    P0 = np.diag([10.0, 10.0, 0.1, 0.1])
    rls = RecursiveLeastSquares(
        4, 0.99, theta0=[0.1, 0, 0, 0], covariance0=P0, directional=False, max_trace=math.inf, reset_on_indefinite=False
    )
    ref = _textbook(phi, y, 0.99, [0.1, 0, 0, 0], P0)
    for (f, t), (th, P, Kg, e) in zip(zip(phi, y, strict=True), ref, strict=True):
        err = rls.update(f, t)
        assert err == pytest.approx(e, rel=1e-10, abs=1e-12)
        np.testing.assert_allclose(rls.theta, th, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(rls.gain, Kg, rtol=1e-9, atol=1e-13)
        np.testing.assert_allclose(rls.covariance, P, rtol=1e-9, atol=1e-13)


def test_readable_state_after_update():
    rls = RecursiveLeastSquares(3, 0.98, covariance0=[1.0, 0.01, 100.0])
    assert math.isnan(rls.error)
    f = np.array([0.3, 150.0, 1.0])
    P_before = rls.covariance
    e = rls.update(f, 2.0)
    assert rls.error == e == pytest.approx(2.0)
    # K = P(t-1) phi / (lambda + phi' P(t-1) phi) = P(t) phi: the gain identity of RLS
    np.testing.assert_allclose(rls.gain, P_before @ f / (0.98 + f @ P_before @ f), rtol=1e-12)
    np.testing.assert_allclose(rls.gain, rls.covariance @ f, rtol=1e-9)
    np.testing.assert_allclose(rls.theta, rls.gain * e, rtol=1e-12)
    assert np.array_equal(rls.covariance, rls.covariance.T)
    rls.reset()
    assert rls.n_updates == 0 and np.all(rls.theta == 0) and np.allclose(rls.covariance, np.diag([1, 0.01, 100]))


def test_dead_zone_skips_small_errors():
    rls = RecursiveLeastSquares(2, 0.95, theta0=[1.0, 0.0], covariance0=1.0, dead_zone=0.1)
    P0 = rls.covariance
    assert rls.update([1.0, 1.0], 1.05) == pytest.approx(0.05)
    assert rls.n_skipped == 1 and rls.n_updates == 0
    np.testing.assert_array_equal(rls.covariance, P0)
    np.testing.assert_array_equal(rls.gain, [0.0, 0.0])
    rls.update([1.0, 1.0], 2.0)
    assert rls.n_updates == 1


def test_projection_keeps_bounds():
    rls = RecursiveLeastSquares(2, 1.0, theta0=[0.5, 0.5], covariance0=1e3, bounds=([0.0, 0.1], [1.0, 0.9]))
    for _ in range(50):
        rls.update([1.0, 0.0], 5.0)  # pushes theta[0] towards 5
        rls.update([0.0, 1.0], -5.0)
    assert rls.theta[0] == pytest.approx(1.0) and rls.theta[1] == pytest.approx(0.1)


def test_trace_bound_and_reset_on_lost_definiteness():
    rls = RecursiveLeastSquares(2, 0.5, covariance0=1.0, directional=False, max_trace=4.0)
    for _ in range(20):  # exponential forgetting without excitation of the 2nd parameter
        rls.update([1.0, 0.0], 0.0)
    assert np.trace(rls.normalized_covariance) <= 4.0 + 1e-12 and rls.n_trace_clamps > 0
    rls._M[K.M_P] = np.array([[1.0, 2.0], [2.0, 1.0]])  # indefinite (as after a rounding disaster)
    rls.update([0.0, 0.0], 0.0)
    assert rls.n_resets == 1
    np.testing.assert_array_equal(rls.normalized_covariance, np.eye(2))


def test_bad_input_names_the_argument():
    with pytest.raises(ValueError, match="n_params"):
        RecursiveLeastSquares(0)
    with pytest.raises(ValueError, match="forgetting"):
        RecursiveLeastSquares(2, forgetting=1.5)
    with pytest.raises(ValueError, match="covariance0"):
        RecursiveLeastSquares(2, covariance0=[[1, 2], [2, 1]])
    with pytest.raises(ValueError, match="theta0"):
        RecursiveLeastSquares(2, theta0=[1, 2, 3])
    with pytest.raises(ValueError, match="bounds"):
        RecursiveLeastSquares(2, bounds=([1, 1], [0, 0]))
    rls = RecursiveLeastSquares(2)
    with pytest.raises(ValueError, match="regressor"):
        rls.update([1.0], 1.0)
    with pytest.raises(ValueError, match="regressor"):
        rls.update([1.0, np.nan], 1.0)
    with pytest.raises(ValueError, match="target"):
        rls.update([1.0, 1.0], np.inf)


# --- a week of running: 10^6 samples at lambda = 0.98 ---------------------------------------------
@njit(cache=False)
def _long_run(V, M, rcfg, stats, theta_true, n, seed, checks):
    """Excited stretches of 2000 samples alternate with 48000 unexcited ones (regressor constant
    or zero); every 10^4 samples record trace, min LDL pivot, max |theta - truth| and asymmetry."""
    np.random.seed(seed)
    nchk = 0
    for t in range(n):
        phase = (t // 2000) % 25
        if phase == 0:  # excitation: the STR-like regressor with a moving y' and u'
            V[K.V_PHI, 0] = 0.5 * np.random.randn()
            V[K.V_PHI, 1] = 177.0 + 100.0 * np.random.randn()
        elif phase < 13:  # holding still: constant regressor (y' = 0, u' = balance)
            V[K.V_PHI, 0] = 0.0
            V[K.V_PHI, 1] = 177.0
        else:  # nothing at all
            V[K.V_PHI, 0] = 0.0
            V[K.V_PHI, 1] = 0.0
        V[K.V_PHI, 2] = 1.0 if phase < 13 else 0.0
        y = 0.0
        for i in range(3):
            y += V[K.V_PHI, i] * theta_true[i]
        y += 0.01 * np.random.randn()
        K.rls_update(V, M, rcfg, stats, y)
        if t % 10000 == 9999:
            P = M[K.M_P]
            tr = P[0, 0] + P[1, 1] + P[2, 2]
            asym = 0.0
            for i in range(3):
                for j in range(3):
                    asym = max(asym, abs(P[i, j] - P[j, i]))
            dmax = 0.0
            for i in range(3):
                dmax = max(dmax, abs(V[K.V_S, i] * V[K.V_TH, i] - theta_true[i]))
            checks[nchk, 0] = tr
            checks[nchk, 1] = asym
            checks[nchk, 2] = dmax
            # Sylvester's criterion: all leading principal minors > 0
            det = (
                P[0, 0] * (P[1, 1] * P[2, 2] - P[1, 2] * P[2, 1])
                - P[0, 1] * (P[1, 0] * P[2, 2] - P[1, 2] * P[2, 0])
                + P[0, 2] * (P[1, 0] * P[2, 1] - P[1, 1] * P[2, 0])
            )
            checks[nchk, 3] = min(P[0, 0], P[0, 0] * P[1, 1] - P[0, 1] ** 2, det)
            nchk += 1
    return nchk


def _run_week(**kw):
    theta_true = np.array([0.75, 0.0591, -0.0591 * 177.0])
    rls = RecursiveLeastSquares(3, 0.98, theta0=[0.5, 0.03, 0.0], covariance0=[0.25, 0.05**2, 100.0], **kw)
    checks = np.zeros((100, 4))
    n = _long_run(rls._V, rls._M, rls._rcfg, rls._stats, theta_true, 1_000_000, 3, checks)
    return rls, checks[:n], theta_true


def test_a_million_samples_with_long_unexcited_stretches():
    rls, checks, theta_true = _run_week()
    assert len(checks) == 100
    assert np.all(np.isfinite(checks))
    assert np.all(checks[:, 0] <= 3.0 + 1e-12)  # trace bound (normalised covariance)
    assert np.all(checks[:, 1] == 0.0)  # exactly symmetric
    assert np.all(checks[:, 3] > 0.0)  # positive definite (leading minors)
    assert np.all(np.linalg.eigvalsh(rls.normalized_covariance) > 0)
    assert rls.n_resets == 0
    # theta has not drifted: within noise of the truth at every check, including after the
    # 46000-sample stretches without excitation
    assert np.all(checks[:, 2] < 0.05), checks[:, 2].max()
    np.testing.assert_allclose(rls.theta, theta_true, atol=0.02)


def test_the_textbook_update_fails_the_same_week():
    """The same data without safeguards: the covariance overflows or loses definiteness."""
    rls, checks, _ = _run_week(directional=False, max_trace=math.inf, reset_on_indefinite=False)
    broken = ~np.isfinite(checks).all(axis=1) | (checks[:, 3] <= 0) | (checks[:, 0] > 1e6)
    assert broken.any()


def test_kernel_state_is_the_estimators_own_arrays():
    """`kernel_state()` hands a kernel the estimator's arrays themselves (views: what the kernel writes is the
    estimate), in the normalised coordinates `theta` undoes; the C core's pt_str_rls is its mirror."""
    rls = RecursiveLeastSquares(2, forgetting=0.98, theta0=[1.0, 2.0], covariance0=np.diag([4.0, 9.0]))
    ks = rls.kernel_state()
    assert np.array_equal(ks.V[K.V_S] * ks.V[K.V_TH], rls.theta)
    ks.V[K.V_TH, 0] = 0.25  # theta~ = theta / s: theta_0 = 2 * 0.25
    assert rls.theta[0] == 0.5
    ks.V[K.V_PHI] = [1.0, 0.0]
    e, _ = K.rls_update(*ks, 3.0)  # a kernel on the accessor's arrays updates the estimator
    assert rls.n_updates == 1 and rls.error == e
