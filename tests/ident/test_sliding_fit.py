"""`fit_sliding_model` (a sealed cylinder's stick-slip, issue 22): eq. (11) with a Coulomb term on the rows where
the load slides, against synthetic data that obey it exactly."""

from __future__ import annotations

import numpy as np
import pytest

from pneutune.ident import fit_integrating_model, fit_sliding_model, sliding_rows


def _stick_slip(a1=-0.6, b2=0.05, balance=145.0, coulomb=20.0, excess=0.0, vs_mm=1.0, n=600, seed=0):
    """A load that obeys eq. (11) + F sign(v) while it slides and is held still while |u' - Bp| <= Fc + excess (kPa).

    The sliding force F is on a Stribeck curve, Fc + excess exp(-(v / vs)^2) (Armstrong-Helouvry et al. 1994,
    Sec. 2), `vs_mm` in mm per sample; `excess` 0 is a pure Coulomb seal."""
    rng = np.random.default_rng(seed)
    u = balance + 60.0 * np.sign(np.sin(np.arange(n) * 2 * np.pi / 80)) + rng.normal(0.0, 8.0, n)
    y = np.zeros(n)
    v = 0.0
    for t in range(2, n):
        drive = u[t - 2] - balance
        if v != 0.0 or abs(drive) > coulomb + excess:  # else stuck: the seal holds it up to its breakaway level
            s = np.sign(v) if v != 0.0 else np.sign(drive)
            friction = coulomb + excess * np.exp(-((v / vs_mm) ** 2))
            v_new = -a1 * v + b2 * (drive - friction * s)
            v = 0.0 if v != 0.0 and np.sign(v_new) != np.sign(v) else v_new  # the seal catches it as it stops
        y[t] = y[t - 1] + v
    return y, u


def test_the_sliding_fit_recovers_the_model_and_the_plain_fit_does_not():
    y, u = _stick_slip()
    model, phi, target = fit_sliding_model(y, u, rest_mm=1e-9, sample_time=0.02)
    assert model.a1 == pytest.approx(-0.6, abs=1e-6) and model.b2 == pytest.approx(0.05, rel=1e-6)
    assert model.balance_kpa == pytest.approx(145.0, rel=1e-6) and model.coulomb_kpa == pytest.approx(20.0, rel=1e-6)
    assert phi.shape == (len(target), 4) and len(target) == int(sliding_rows(y, 1e-9).sum())
    plain = fit_integrating_model(y, u)
    assert plain.b2 < 0.9 * 0.05  # the held rows: "command changes, no motion" read as a smaller gain


def test_too_few_sliding_rows_are_refused_in_one_line():
    y, u = _stick_slip()
    with pytest.raises(ValueError, match="slides in 0 rows only"):
        fit_sliding_model(y, u, rest_mm=1e6)


def test_fit_plant_model_fits_the_sliding_rows_when_a_seal_held_the_load():
    """`fit_plant_model` ("auto", as the commissioning fits): stick-slip data get the sliding fit and its Coulomb
    term; "plain" forces eq. (11) on every row; a load that is never held gets the plain fit."""
    from pneutune.ident import fit_plant_model, held_share

    y, u = _stick_slip(coulomb=62.0)  # the square's 60 kPa +- noise breaks it away now and then: held ~30 %
    auto = fit_plant_model(y, u, rest_mm=1e-9)
    assert auto.sliding and auto.held_share > 0.1 and auto.note == ""
    assert auto.model == fit_sliding_model(y, u, rest_mm=1e-9)[0]
    assert auto.held_share == held_share(y, u, fit_integrating_model(y, u).balance_kpa, 1e-9)
    plain = fit_plant_model(y, u, rest_mm=1e-9, fit="plain")
    assert not plain.sliding and plain.model == fit_integrating_model(y, u) and plain.held_share == auto.held_share
    free_y, free_u = _stick_slip(coulomb=0.0)  # no seal: the load is never held
    free = fit_plant_model(free_y, free_u, rest_mm=1e-9)
    assert not free.sliding and free.held_share < 0.1 and free.model == fit_integrating_model(free_y, free_u)
    assert not fit_plant_model(y, u).sliding  # no sample time, no rest given: no notion of rest, plain


def test_fit_plant_model_falls_back_to_the_plain_fit_and_says_why():
    """A load the seal held nearly throughout: "auto" keeps the plain fit and `note` says why; "sliding" refuses;
    an unknown fit is refused naming the choices."""
    from pneutune.ident import fit_plant_model

    y, u = _stick_slip(coulomb=70.0)  # the square's 60 kPa +- noise barely breaks it away
    out = fit_plant_model(y, u, rest_mm=1e-9)
    assert not out.sliding and "the load was held still in" in out.note and "rows only" in out.note
    with pytest.raises(ValueError, match="rows only"):
        fit_plant_model(y, u, rest_mm=1e-9, fit="sliding")
    with pytest.raises(ValueError, match="choose 'auto', 'plain' or 'sliding'"):
        fit_plant_model(y, u, rest_mm=1e-9, fit="sealed")


def test_the_fit_above_the_stribeck_regime_recovers_what_the_slow_rows_bias():
    """The rows slower than a few Stribeck velocities see a seal force above its Coulomb level, which one Coulomb
    term cannot carry: fitted on every sliding row a1, b2 and the Coulomb term are off; with ``slide_mm`` at 4 vs
    (exp(-16) of the excess left) the model comes back; too few fast rows fall back to the rows at rest_mm."""
    from pneutune.ident import fit_rows

    y, u = _stick_slip(excess=25.0)
    slow = fit_sliding_model(y, u, rest_mm=1e-9)[0]
    fast, _, target = fit_sliding_model(y, u, rest_mm=1e-9, slide_mm=4.0)
    # the slow rows bias the fit as on the commissioned lip seal: a1 more negative, the Coulomb term above Fc
    assert slow.a1 < -0.65 and slow.coulomb_kpa > 25.0
    assert fast.a1 == pytest.approx(-0.6, abs=1e-3) and fast.b2 == pytest.approx(0.05, rel=1e-3)
    assert fast.coulomb_kpa == pytest.approx(20.0, rel=1e-2) and fast.balance_kpa == pytest.approx(145.0, rel=1e-3)
    assert len(target) == int(sliding_rows(y, 4.0).sum()) < int(sliding_rows(y, 1e-9).sum())
    # nothing slides that fast: the rows at rest_mm, as without slide_mm
    assert np.array_equal(fit_rows(y, 1e-9, 1e6), sliding_rows(y, 1e-9))
    assert fit_sliding_model(y, u, rest_mm=1e-9, slide_mm=1e6)[0] == slow
