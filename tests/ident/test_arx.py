"""fit_arx recovers ARX plants and picks their order by AIC; to_control on both model types."""

import numpy as np
import pytest
from scipy.signal import lfilter

from pneutune.ident import IntegratingModel, fit_arx


def _data(A, B, n=3000, noise=0.02, seed=0):
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    e = noise * rng.standard_normal(n)
    return lfilter(B, A, u) + lfilter([1.0], A, e), u  # A y = B u + e


@pytest.mark.parametrize("seed", range(3))
def test_recovers_a_random_arx_plant(seed):
    rng = np.random.default_rng(seed)
    p = rng.uniform(0.1, 0.9, 2)  # positive poles: far from B's zero (negative), no near-cancellation
    A = np.poly(p)
    B = np.array([0.0, 0.0, *rng.uniform(0.5, 2.0, 2)])  # nk = 2, nb = 2
    y, u = _data(A, B, seed=seed)
    m = fit_arx(y, u, 2, 2, 2, sample_time=0.036)
    np.testing.assert_allclose(m.A, A, atol=0.01)
    np.testing.assert_allclose(m.B, B, atol=0.01)
    assert m.noise_std == pytest.approx(0.02, rel=0.1)
    assert (m.na, m.nb, m.nk) == (2, 2, 2)


def test_aic_selects_the_true_order():
    A = np.poly([0.7, 0.3])
    B = [0.0, 1.0, 0.5]
    y, u = _data(A, B, n=4000, noise=0.05, seed=4)
    m = fit_arx(y, u, range(1, 5), range(1, 4), range(0, 3))
    assert (m.na, m.nb, m.nk) == (2, 2, 1)
    assert len(m.candidates) == 4 * 3 * 3
    assert m.aic == min(c[3] for c in m.candidates)


def test_to_control():
    control = pytest.importorskip("control")
    A = np.poly([0.5])
    y, u = _data(A, [0.0, 2.0], n=1000, noise=0.01)
    m = fit_arx(y, u, 1, 1, 1, sample_time=0.05)
    tf = m.to_control()
    assert tf.dt == 0.05
    assert control.dcgain(tf) == pytest.approx(4.0, rel=0.02)
    im = IntegratingModel(a1=-0.75, b2=0.0591, d=-10.0, balance_kpa=169.2, residual_std=0.0, sample_time=0.036)
    tfi = im.to_control()
    assert tfi.dt == 0.036
    np.testing.assert_allclose(np.sort(np.abs(control.poles(tfi))), [0.75, 1.0], atol=1e-12)


def test_unidentifiable_data_say_why():
    with pytest.raises(ValueError, match="too short"):
        fit_arx(np.zeros(10), np.ones(10), 2, 2, 1)
    with pytest.raises(ValueError, match="constant"):
        fit_arx(np.arange(200.0), np.full(200, 3.0), 1, 1, 1)
    with pytest.raises(ValueError, match="length"):
        fit_arx(np.zeros(50), np.zeros(40), 1, 1)
    with pytest.raises(ValueError, match="NaN"):
        fit_arx([np.nan] * 50, np.zeros(50), 1, 1)
    with pytest.raises(ValueError, match="nb"):
        fit_arx(np.zeros(100), np.arange(100.0), 1, 0)
    with pytest.raises(ValueError, match="rank deficient"):
        u = np.zeros(300)
        u[5] = 1.0  # a single impulse: almost no excitation for 3 + 3 parameters
        fit_arx(np.zeros(300), u, 3, 3, 1)
