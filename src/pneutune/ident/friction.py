"""Friction identification from a logged run: Coulomb per direction, breakaway, viscous, Stribeck (issue 22).

The rig measures both chamber pressures and the rod force, so the seal's friction is observed at every
sample from the piston's force balance (docs/rig.md, "Mechanics"; + up, gauge pressures, A2 = A1/1.1):

    M dv/dt = p1 A1 - p2 A2 - M g - Ff                              (Newton, moving mass M = load + piston)
    F_rod   = m_load (g + a)                                       (the force cell carries the load only)
    =>  Ff  = p1 A1 - p2 A2 - F_rod - m_piston (a + g)             with the force channel
        Ff  = p1 A1 - p2 A2 - M (a + g)                            without it

(kPa x mm^2 = 1e-3 N).  Velocity and acceleration come from the logged position by a Savitzky-Golay
differentiator (Savitzky & Golay 1964; `scipy.signal.savgol_filter`, a least-squares polynomial of degree
`SG_POLYORDER` over `window` samples, differentiated at the window's centre): it smooths the LVDT's noise
while keeping the slope of a polynomial of that degree exact.  With the force channel only the piston's
small mass multiplies the estimated acceleration, so the fit barely depends on it; without the channel the
whole moving mass does, and the acceleration's noise enters M times over.

Model (Armstrong-Helouvry, Dupont & Canudas de Wit 1994, the Coulomb + viscous + Stribeck form with a
Gaussian decay, as the twin's lip seal; Olsson et al. 1998, Sec. 2, for the Stribeck curve), for a
sliding sample of velocity v (sign s = sgn v) and chamber pressure sum S = p1 + p2 (kPa gauge):

    Ff = Fc_s + c1 (S - S0) s + s (Fs - Fc) exp(-(v/vs)^2) + sigma v,      Fc_up, Fc_down per direction

The breakaway level Fs is read first, directly: a stuck piston holds at most Fs, so Fs is the top of the
|force| the seal held over the stuck samples (a high quantile, `_onsets`; the slow passes raise the force
to it before each break-free).  With Fs fixed, the law is linear in Fc_up, Fc_down, c1 and sigma for each
Stribeck velocity vs of a log grid (linear least squares), the vs of least residual kept when it beats
Coulomb + viscous by a likelihood ratio of `MIN_LR` (else vs is NaN: the data never slid slowly enough to
show the drop).  c1 (the lip's pressure load) is kept only when the data shows it (`MIN_T_STAT` standard
errors from zero over a pressure spread of at least `MIN_PRESSURE_SPREAD_KPA`).

Only samples clearly sliding enter the fit: |v| above `min_speed_mm_s` with the same sign over the whole
differentiator window (a stick or a reversal inside the window blurs both derivatives).  `excitation_problem`
and `implausible_friction` say in one line why a fit cannot be used, as `implausible_model` does for eq. (11);
this module is neutral (no runtime import) so the commissioner and the experiments share it.

`friction_excitation` is the reference a commissioner would run for it: a slow constant-speed pass each
way where the stroke allows, at several speeds, then the identification travel (the paper's square wave).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt
from scipy.signal import savgol_filter

from pneutune._typing import FloatArray
from pneutune.devices import GRAVITY_M_S2

#: Polynomial degree of the Savitzky-Golay differentiator (2: exact for constant acceleration).
SG_POLYORDER = 2
#: Default differentiator window (samples, odd): 3, i.e. central differences (SG of degree 2 through 3
#: points).  Measured on the excitation runs of tests/ident/test_friction_fit.py: longer windows blur the
#: stick-slip jumps (Coulomb -1.6 to +3.0 % with 3 samples; -1 to -5 % with 5; up to +48 % with 7, on the 1 kg
#: plant at Ts = 50 ms, its viscous coefficient then negative).
SG_WINDOW = 3
#: Fewest sliding samples per direction for a fit (excitation check).
MIN_SAMPLES_PER_DIRECTION = 20
#: Least ratio of the fastest to the slowest sliding speed used (excitation check: Coulomb apart from viscous).
MIN_SPEED_RATIO = 3.0
#: Slowest speed (mm/s) a sample must exceed to count as sliding (the default; raised to 3 x the velocity
#: estimate's noise when that is larger).
MIN_SPEED_MM_S = 1.0
#: Stribeck velocities tried (mm/s): log grid over the range seals show (1-10 mm/s typical, AH 1994) and beyond.
STRIBECK_GRID_MM_S = tuple(float(v) for v in np.geomspace(0.5, 50.0, 41))
#: c1 is kept when it lies this many standard errors from zero.
MIN_T_STAT = 3.0
#: The Stribeck term is kept when it improves the fit by this likelihood ratio, n ln(SSR0 / SSR1) (about
#: p < 0.002 for one extra parameter, chi-squared).
MIN_LR = 10.0
#: ... and c1 only when the sliding samples' pressure sums span at least this much (kPa).
MIN_PRESSURE_SPREAD_KPA = 20.0
#: Quantile of the stuck samples' |held force| read as the breakaway level (`_onsets`).
BREAKAWAY_QUANTILE = 0.99
#: Neighbouring stuck samples averaged before the quantile.
BREAKAWAY_SAMPLES = 3
#: Slack (N) of the plausibility checks on signs, against the force channel's noise.
SIGN_SLACK_N = 0.5


@dataclass(frozen=True)
class FrictionObservation:
    """The per-sample friction the force balance observes (module docstring); one entry per logged sample."""

    velocity_mm_s: FloatArray  #: Savitzky-Golay velocity (mm/s)
    acceleration_m_s2: FloatArray  #: Savitzky-Golay acceleration (m/s^2)
    friction_n: FloatArray  #: observed friction Ff (N, opposing + up motion)
    held_n: FloatArray  #: the same with a = 0 (N): what the seal holds while stuck
    pressure_sum_kpa: FloatArray  #: p1 + p2 (kPa gauge)
    sliding: npt.NDArray[np.int8]  #: +1 / -1: clearly sliding up / down over the whole window; 0 otherwise
    min_speed_mm_s: float  #: the speed threshold used for `sliding` (mm/s)
    window: int  #: the differentiator's window (samples)
    used_force_channel: bool  #: the rod force entered the balance (else the moving mass did)


@dataclass(frozen=True)
class FrictionFit:
    """A fitted friction law (module docstring) with what it was fitted on; forces in N, + opposing up motion."""

    coulomb_up_n: float  #: Coulomb level sliding up, at the reference pressure sum (N)
    coulomb_down_n: float  #: Coulomb level sliding down (magnitude), at the reference pressure sum (N)
    coulomb_n_per_kpa: float  #: rise of the Coulomb level per kPa of p1 + p2 (N/kPa); 0 when the data shows none
    pressure_sum_kpa: float  #: reference pressure sum S0 (kPa gauge): the mean over the sliding samples
    breakaway_n: float  #: static (breakaway) friction (N): `breakaway_held_n`, or the Coulomb level when nothing stuck
    breakaway_held_n: float  #: the top of the force the seal held while stuck (N, module docstring); NaN if never stuck
    viscous_n_s_m: float  #: viscous coefficient sigma (N s/m)
    stribeck_velocity_mm_s: float  #: Stribeck velocity vs (mm/s); NaN when no Stribeck drop is seen
    pressure_dependent: bool  #: c1 was kept (the data shows the lip's pressure load)
    residual_std_n: float  #: standard deviation of the fit's residual (N)
    samples_up: int  #: sliding samples used, moving up
    samples_down: int  #: sliding samples used, moving down
    speed_min_mm_s: float  #: slowest sliding speed used (mm/s)
    speed_max_mm_s: float  #: fastest sliding speed used (mm/s)
    pressure_min_kpa: float  #: smallest p1 + p2 of the sliding samples (kPa)
    pressure_max_kpa: float  #: largest p1 + p2 of the sliding samples (kPa)
    onsets: int  #: break-free events seen (stuck -> sliding)
    stuck_fraction: float  #: fraction of the samples neither clearly sliding nor in a sliding window
    used_force_channel: bool  #: the rod force entered the force balance
    sample_time: float  #: sample interval of the data (s)
    window: int  #: Savitzky-Golay window (samples)
    excitation_problem: str | None  #: why the data cannot identify the law (one line), or None

    @property
    def coulomb_n(self) -> float:
        """Mean Coulomb level of the two directions at S0 (N)."""
        return 0.5 * (self.coulomb_up_n + self.coulomb_down_n)

    def coulomb_at(self, pressure_sum_kpa: float, direction: int = 0) -> float:
        """Coulomb level (N) at p1 + p2 = `pressure_sum_kpa`: up (+1), down (-1) or their mean (0)."""
        level = {1: self.coulomb_up_n, -1: self.coulomb_down_n, 0: self.coulomb_n}[int(np.sign(direction))]
        return level + self.coulomb_n_per_kpa * (pressure_sum_kpa - self.pressure_sum_kpa)

    def friction_at(self, velocity_mm_s: float, pressure_sum_kpa: float | None = None) -> float:
        """The fitted law's sliding friction (N, opposing + up) at a velocity and pressure sum (default S0)."""
        if velocity_mm_s == 0:
            return 0.0
        s = 1 if velocity_mm_s > 0 else -1
        S = self.pressure_sum_kpa if pressure_sum_kpa is None else pressure_sum_kpa
        level = self.coulomb_at(S, s)
        drop = self.breakaway_n - self.coulomb_n
        if math.isfinite(self.stribeck_velocity_mm_s) and drop > 0:
            level += drop * math.exp(-((velocity_mm_s / self.stribeck_velocity_mm_s) ** 2))
        return s * level + self.viscous_n_s_m * velocity_mm_s * 1e-3


def _as_array(name: str, values: npt.ArrayLike, n: int | None) -> FloatArray:
    arr = np.asarray(values, dtype=float).ravel()
    if n is not None and arr.size != n:
        raise ValueError(f"{name}: expected {n} samples (as position_mm), got {arr.size}")
    return arr


def _check_positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


def observe_friction(
    position_mm: npt.ArrayLike,
    p1_kpa: npt.ArrayLike,
    p2_kpa: npt.ArrayLike,
    *,
    sample_time: float,
    area_cap_mm2: float,
    area_rod_mm2: float,
    moving_mass_kg: float,
    force_n: npt.ArrayLike | None = None,
    piston_mass_kg: float = 0.0,
    window: int = SG_WINDOW,
    min_speed_mm_s: float = MIN_SPEED_MM_S,
) -> FrictionObservation:
    """The friction observed at every sample by the force balance (module docstring).

    With `force_n` (the rod force channel) the balance uses it and `piston_mass_kg` (what moves below the
    force cell); without it, `moving_mass_kg`.  Non-finite samples are carried as NaN and never slide.
    ValueError (one line) names a bad argument.
    """
    x = _as_array("position_mm", position_mm, None)
    n = x.size
    p1 = _as_array("p1_kpa", p1_kpa, n)
    p2 = _as_array("p2_kpa", p2_kpa, n)
    f_rod = None if force_n is None else _as_array("force_n", force_n, n)
    for name, value in (("sample_time", sample_time), ("area_cap_mm2", area_cap_mm2)):
        _check_positive(name, value)
    _check_positive("area_rod_mm2", area_rod_mm2)
    _check_positive("moving_mass_kg", moving_mass_kg)
    if not (math.isfinite(piston_mass_kg) and piston_mass_kg >= 0):
        raise ValueError(f"piston_mass_kg must be a finite number >= 0, got {piston_mass_kg!r}")
    if isinstance(window, bool) or int(window) != window or window < 3 or window % 2 == 0:
        raise ValueError(f"window must be an odd whole number >= 3 (samples), got {window!r}")
    if not (math.isfinite(min_speed_mm_s) and min_speed_mm_s > 0):
        raise ValueError(f"min_speed_mm_s must be a finite number > 0, got {min_speed_mm_s!r}")
    if n < window:
        raise ValueError(f"position_mm: {n} samples, fewer than the differentiator's window of {window}")
    xf = np.where(np.isfinite(x), x, np.nan)
    good = np.isfinite(xf) & np.isfinite(p1) & np.isfinite(p2)
    if f_rod is not None:
        good &= np.isfinite(f_rod)
    fill = np.interp(np.arange(n), np.flatnonzero(np.isfinite(xf)), xf[np.isfinite(xf)]) if good.any() else xf
    v = savgol_filter(fill, window, SG_POLYORDER, deriv=1, delta=sample_time)
    a = savgol_filter(fill, window, SG_POLYORDER, deriv=2, delta=sample_time) * 1e-3
    pneumatic = (p1 * area_cap_mm2 - p2 * area_rod_mm2) * 1e-3
    if f_rod is not None:
        held = pneumatic - f_rod - piston_mass_kg * GRAVITY_M_S2
        fric = held - piston_mass_kg * a
    else:
        held = pneumatic - moving_mass_kg * GRAVITY_M_S2
        fric = held - moving_mass_kg * a
    # the velocity estimate's noise: the SG derivative of white position noise, measured on the residual of
    # the smoothed position (robust: median absolute deviation)
    smooth = savgol_filter(fill, window, SG_POLYORDER)
    resid = (fill - smooth)[good]
    noise_mm = 1.4826 * float(np.median(np.abs(resid - np.median(resid)))) if resid.size else 0.0
    coeffs = savgol_filter(np.eye(window)[window // 2], window, SG_POLYORDER, deriv=1, delta=sample_time)
    v_noise = noise_mm * float(np.sqrt(np.sum(coeffs**2))) * math.sqrt(window / max(window - SG_POLYORDER - 1, 1))
    vmin = max(min_speed_mm_s, 3.0 * v_noise)
    sign = np.where(v > vmin, 1, np.where(v < -vmin, -1, 0)).astype(np.int8)
    sign[~good] = 0
    h = window // 2
    sliding = np.zeros(n, dtype=np.int8)
    for s in (1, -1):
        run = (sign == s).astype(float)
        whole = np.convolve(run, np.ones(window), mode="same") >= window - 0.5  # the whole window slides one way
        sliding[whole] = s
    sliding[:h] = 0
    sliding[n - h :] = 0
    return FrictionObservation(v, a, fric, held, p1 + p2, sliding, vmin, int(window), f_rod is not None)


def _lstsq(X: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray, float]:
    """(coefficients, their standard errors, residual std) of y ~ X."""
    coef = np.asarray(np.linalg.lstsq(X, y, rcond=None)[0], dtype=float)
    r = y - X @ coef
    dof = max(len(y) - X.shape[1], 1)
    s2 = float(r @ r) / dof
    try:
        cov = s2 * np.linalg.inv(X.T @ X)
        se = np.asarray(np.sqrt(np.maximum(np.diag(cov), 0.0)), dtype=float)
    except np.linalg.LinAlgError:
        se = np.full(X.shape[1], np.inf)
    return coef, se, math.sqrt(s2)


def _design(sgn: FloatArray, v: FloatArray, ds: FloatArray, e: FloatArray | None, pressure: bool) -> FloatArray:
    """Regressors of the sliding law for a given Stribeck decay e = exp(-(v/vs)^2) (None: no Stribeck term):
    the Coulomb levels up and down and c1 weighted by (1 - e), then sigma (v in m/s)."""
    w = np.ones_like(v) if e is None else 1.0 - e
    cols = [(sgn > 0) * w, -1.0 * (sgn < 0) * w]
    if pressure:
        cols.append(sgn * ds * w)
    cols.append(v * 1e-3)
    return np.column_stack(cols).astype(float)


def _fit_law(
    sgn: FloatArray, v: FloatArray, ds: FloatArray, y: FloatArray, breakaway_n: float, pressure: bool
) -> tuple[float, FloatArray, FloatArray, float]:
    """(vs, coefficients, standard errors, residual std) of the sliding law with the breakaway level fixed at
    `breakaway_n`: Ff = s [Fc (1 - e) + Fs e] + sigma v, the Stribeck velocity vs of least residual on the grid
    (NaN, and no Stribeck term, when the likelihood ratio against Coulomb + viscous is below `MIN_LR`)."""
    X0 = _design(sgn, v, ds, None, pressure)
    coef0, se0, rs0 = _lstsq(X0, y)
    best = (math.nan, coef0, se0, rs0)
    if not math.isfinite(breakaway_n):
        return best
    for vs in STRIBECK_GRID_MM_S:
        e = np.exp(-((v / vs) ** 2))
        coef, se, rs = _lstsq(_design(sgn, v, ds, e, pressure), y - sgn * breakaway_n * e)
        if rs < best[3]:
            best = (vs, coef, se, rs)
    if math.isfinite(best[0]) and len(y) * math.log(rs0**2 / best[3] ** 2) < MIN_LR:
        return (math.nan, coef0, se0, rs0)
    return best


def _onsets(obs: FrictionObservation) -> tuple[int, float]:
    """(number of break-free events, the breakaway level read from the stuck samples).

    A stuck piston holds at most its breakaway force, so that level is at least every |force| the seal held;
    the passes raise the force slowly to it before each break-free.  Stuck: at rest (|v| below the sliding
    threshold) with both neighbours at rest too (a reversal passes zero speed within a sample).  The level is
    the `BREAKAWAY_QUANTILE` of |held force| over the stuck samples, averaged over `BREAKAWAY_SAMPLES`
    neighbours first so the force channel's noise does not pick the largest excursion.
    """
    moving = obs.sliding != 0
    starts = np.flatnonzero(moving[1:] & ~moving[:-1]) + 1
    still = np.abs(obs.velocity_mm_s) < obs.min_speed_mm_s
    stuck = still.copy()
    stuck[1:] &= still[:-1]
    stuck[:-1] &= still[1:]
    stuck[[0, -1]] = False
    held = np.abs(obs.held_n)
    k = BREAKAWAY_SAMPLES
    mean = np.convolve(np.where(stuck, held, 0.0), np.ones(k), mode="same") / k
    whole = np.convolve(stuck.astype(float), np.ones(k), mode="same") >= k - 0.5
    sel = mean[whole & np.isfinite(mean)]
    return len(starts), (float(np.quantile(sel, BREAKAWAY_QUANTILE)) if sel.size else math.nan)


def excitation_problem(obs: FrictionObservation) -> str | None:
    """Why these samples cannot identify the friction law (one line), or None: enough samples sliding each way
    (`MIN_SAMPLES_PER_DIRECTION`) and a speed range of at least `MIN_SPEED_RATIO` between the slowest and the
    fastest (else Coulomb and viscous friction are one and the same)."""
    up = int(np.sum(obs.sliding > 0))
    down = int(np.sum(obs.sliding < 0))
    if up < MIN_SAMPLES_PER_DIRECTION or down < MIN_SAMPLES_PER_DIRECTION:
        return (
            f"too little sliding: {up} samples up, {down} down (need {MIN_SAMPLES_PER_DIRECTION} each way, "
            f"|v| > {obs.min_speed_mm_s:.2g} mm/s over the whole differentiator window)"
        )
    speed = np.abs(obs.velocity_mm_s[obs.sliding != 0])
    lo, hi = float(np.min(speed)), float(np.max(speed))
    if hi < MIN_SPEED_RATIO * lo:
        return (
            f"speed range {lo:.3g}-{hi:.3g} mm/s too narrow to separate Coulomb from viscous friction "
            f"(need a ratio of {MIN_SPEED_RATIO:g})"
        )
    return None


def fit_friction(
    position_mm: npt.ArrayLike,
    p1_kpa: npt.ArrayLike,
    p2_kpa: npt.ArrayLike,
    *,
    sample_time: float,
    area_cap_mm2: float,
    area_rod_mm2: float,
    moving_mass_kg: float,
    force_n: npt.ArrayLike | None = None,
    piston_mass_kg: float = 0.0,
    window: int = SG_WINDOW,
    min_speed_mm_s: float = MIN_SPEED_MM_S,
) -> FrictionFit:
    """Fit the friction law (module docstring) to a logged run; arguments as `observe_friction`.

    A fit whose data is too poor still returns, with `excitation_problem` saying why (and NaN where nothing
    could be fitted); `implausible_friction` judges a fit that ran.
    """
    obs = observe_friction(
        position_mm,
        p1_kpa,
        p2_kpa,
        sample_time=sample_time,
        area_cap_mm2=area_cap_mm2,
        area_rod_mm2=area_rod_mm2,
        moving_mass_kg=moving_mass_kg,
        force_n=force_n,
        piston_mass_kg=piston_mass_kg,
        window=window,
        min_speed_mm_s=min_speed_mm_s,
    )
    problem = excitation_problem(obs)
    use = (obs.sliding != 0) & np.isfinite(obs.friction_n)
    sgn = obs.sliding[use].astype(float)
    base = _unfitted(obs, sgn, problem, sample_time, window)
    if problem is not None and (base.samples_up < 2 or base.samples_down < 2):
        return base
    return _fit_sliding(base, sgn, obs.velocity_mm_s[use], obs.friction_n[use], obs.pressure_sum_kpa[use])


def _unfitted(
    obs: FrictionObservation, sgn: FloatArray, problem: str | None, sample_time: float, window: int
) -> FrictionFit:
    """The fit before the law is fitted: what the observation gives (the sliding samples each way, the break-free
    events and the breakaway level read from the stuck samples, the stuck fraction), NaN where the law goes."""
    n_on, held = _onsets(obs)
    stuck = float(np.mean(obs.sliding == 0))
    nan = math.nan
    return FrictionFit(
        coulomb_up_n=nan,
        coulomb_down_n=nan,
        coulomb_n_per_kpa=0.0,
        pressure_sum_kpa=nan,
        breakaway_n=nan,
        breakaway_held_n=held,
        viscous_n_s_m=nan,
        stribeck_velocity_mm_s=nan,
        pressure_dependent=False,
        residual_std_n=nan,
        samples_up=int(np.sum(sgn > 0)),
        samples_down=int(np.sum(sgn < 0)),
        speed_min_mm_s=nan,
        speed_max_mm_s=nan,
        pressure_min_kpa=nan,
        pressure_max_kpa=nan,
        onsets=n_on,
        stuck_fraction=stuck,
        used_force_channel=obs.used_force_channel,
        sample_time=float(sample_time),
        window=int(window),
        excitation_problem=problem,
    )


def _fit_sliding(base: FrictionFit, sgn: FloatArray, v: FloatArray, y: FloatArray, S: FloatArray) -> FrictionFit:
    """`base` with the sliding law fitted (module docstring) to the sliding samples: direction `sgn`, velocity `v`
    (mm/s), observed friction `y` (N), pressure sum `S` (kPa); c1 dropped when the data does not show it."""
    held = base.breakaway_held_n
    S0 = float(np.mean(S))
    ds = S - S0
    pressure = float(np.max(S) - np.min(S)) >= MIN_PRESSURE_SPREAD_KPA
    vs, coef, se, rs = _fit_law(sgn, v, ds, y, held, pressure)
    if pressure and abs(coef[2]) < MIN_T_STAT * se[2]:  # the data does not show the lip's pressure load
        pressure = False
        vs, coef, se, rs = _fit_law(sgn, v, ds, y, held, pressure)
    up, down = float(coef[0]), float(coef[1])
    return replace(
        base,
        coulomb_up_n=up,
        coulomb_down_n=down,
        coulomb_n_per_kpa=float(coef[2]) if pressure else 0.0,
        pressure_sum_kpa=S0,
        breakaway_n=held if math.isfinite(held) else 0.5 * (up + down),
        viscous_n_s_m=float(coef[-1]),
        stribeck_velocity_mm_s=vs,
        pressure_dependent=pressure,
        residual_std_n=rs,
        speed_min_mm_s=float(np.min(np.abs(v))),
        speed_max_mm_s=float(np.max(np.abs(v))),
        pressure_min_kpa=float(np.min(S)),
        pressure_max_kpa=float(np.max(S)),
    )


def implausible_friction(fit: FrictionFit) -> str | None:
    """Why a fitted friction law cannot be this seal (one line), or None.

    The excitation first (`FrictionFit.excitation_problem`); then the signs, with `SIGN_SLACK_N` of slack for
    the force channel's noise (an air bearing fits near zero, either side): each Coulomb level >= 0 (friction
    opposes motion; a clearly negative level means a wrong sign of a channel or a wrong area), breakaway >=
    Coulomb, viscous >= 0 (to its own slack over the fastest speed), a Stribeck velocity inside the grid's
    range (at its edge the drop is not resolved).
    """
    if fit.excitation_problem is not None:
        return fit.excitation_problem
    for name, value in (("coulomb_up_n", fit.coulomb_up_n), ("coulomb_down_n", fit.coulomb_down_n)):
        if not (math.isfinite(value) and value >= -SIGN_SLACK_N):
            return f"{name} = {value:.3g} N: friction must oppose the motion (check the pressure and force channels)"
    if not (math.isfinite(fit.breakaway_n) and fit.breakaway_n >= fit.coulomb_n - SIGN_SLACK_N):
        return f"breakaway_n = {fit.breakaway_n:.3g} N: below the Coulomb level {fit.coulomb_n:.3g} N"
    slack = SIGN_SLACK_N / max(fit.speed_max_mm_s * 1e-3, 1e-6)
    if not (math.isfinite(fit.viscous_n_s_m) and fit.viscous_n_s_m >= -slack):
        return f"viscous_n_s_m = {fit.viscous_n_s_m:.3g} N s/m: friction must grow with speed"
    vs = fit.stribeck_velocity_mm_s
    if math.isfinite(vs) and not (STRIBECK_GRID_MM_S[0] < vs < STRIBECK_GRID_MM_S[-1]):
        return f"stribeck_velocity_mm_s = {vs:.3g} mm/s: at the edge of the fitted range (not resolved)"
    return None


#: Speeds of the slow constant-speed passes (mm/s): around the Stribeck velocities of seals (1-20 mm/s, the
#: envelope of issue 22) and above them, for the viscous slope.
PASS_SPEEDS_MM_S = (5.0, 10.0, 20.0)


@dataclass(frozen=True)
class FrictionExcitation:
    """The reference a commissioner runs to identify friction (absolute mm, a function of time in s).

    From `centre_mm`: a 1 s hold, then per speed of `speeds_mm_s` a constant-speed pass up to
    ``centre + span``, down to ``centre - span`` and back (0.5 s holds at each end: the break-free that
    starts each pass is what `breakaway_held_n` reads), then the identification travel: the paper's square
    wave of +-`square_mm` at `square_hz` for `square_s` (Sec. III-B; the commissioner's travel).  `span_mm`
    is what the stroke allows (`for_stroke`); a span of 0 leaves the passes out.
    """

    centre_mm: float  #: where the excitation starts and is centred (mm)
    span_mm: float  #: half travel of the passes (mm); 0: no passes
    square_mm: float  #: square-wave amplitude (mm)
    speeds_mm_s: tuple[float, ...] = PASS_SPEEDS_MM_S  #: pass speeds (mm/s)
    square_hz: float = 0.25  #: square-wave frequency (Hz), the paper's
    square_s: float = 24.0  #: square-wave duration (s)
    hold_s: float = 0.5  #: hold at each end of a pass (s)

    def __post_init__(self) -> None:
        for name in ("centre_mm", "span_mm", "square_mm", "square_hz", "square_s", "hold_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"FrictionExcitation.{name} must be a finite number >= 0, got {value!r}")
        if not self.square_hz > 0:
            raise ValueError(f"FrictionExcitation.square_hz must be > 0, got {self.square_hz!r}")
        if not all(math.isfinite(v) and v > 0 for v in self.speeds_mm_s):
            raise ValueError(f"FrictionExcitation.speeds_mm_s must be finite numbers > 0, got {self.speeds_mm_s!r}")

    @classmethod
    def for_stroke(
        cls, stroke_mm: float, *, margin_mm: float = 5.0, square_mm: float | None = None, **kwargs: float
    ) -> FrictionExcitation:
        """About mid-stroke, the passes and the square wave kept `margin_mm` off both end stops; the square
        wave +-`square_mm`, by default a quarter of the stroke (the commissioning travel's cap: 20 mm on the
        lip seal, 9.5 mm on the Airpel), reduced to fit."""
        _check_positive("stroke_mm", stroke_mm)
        half = 0.5 * stroke_mm - margin_mm
        if not half > 0:
            raise ValueError(f"stroke_mm = {stroke_mm!r}: no travel left inside margins of {margin_mm!r} mm")
        span = 0.6 * half  # passes well inside the stroke: a stick-slip jump overshoots the reference
        amp = 0.25 * stroke_mm if square_mm is None else square_mm
        return cls(centre_mm=0.5 * stroke_mm, span_mm=span, square_mm=min(amp, half), **kwargs)  # type: ignore[arg-type]

    def p_gain_kpa_mm(self, breakaway_n: float, area_cap_mm2: float, *, floor_kpa_mm: float = 2.5) -> float:
        """The P gain (kPa/mm) that drives this excitation: the paper's 2.5 (`floor_kpa_mm`), raised so the
        square wave's first step (`square_mm` of error, from rest at the centre) applies 1.5 x `breakaway_n`
        (the commissioner's rule for its travel, here on the gain since the stroke caps the amplitude);
        `breakaway_n` is a guess such as the lift-off differential's force."""
        _check_positive("area_cap_mm2", area_cap_mm2)
        if not (math.isfinite(breakaway_n) and breakaway_n >= 0):
            raise ValueError(f"breakaway_n must be a finite number >= 0, got {breakaway_n!r}")
        need = 1.5 * breakaway_n / (self.square_mm * area_cap_mm2 * 1e-3) if self.square_mm > 0 else 0.0
        return max(floor_kpa_mm, need)

    def _segments(self) -> list[tuple[float, float, float]]:
        """(duration s, from mm, to mm) of the hold and the passes."""
        c, s, h = self.centre_mm, self.span_mm, self.hold_s
        segs = [(1.0, c, c)]
        if s > 0:
            for v in self.speeds_mm_s:
                d = s / v
                segs += [(d, c, c + s), (h, c + s, c + s), (2 * d, c + s, c - s), (h, c - s, c - s)]
                segs += [(d, c - s, c), (h, c, c)]
        return segs

    @property
    def passes_s(self) -> float:
        """Time (s) of the hold and the passes, after which the square wave starts."""
        return sum(d for d, _, _ in self._segments())

    @property
    def duration_s(self) -> float:
        """Total duration (s)."""
        return self.passes_s + self.square_s

    def __call__(self, t_s: float) -> float:
        """The reference (mm) at time `t_s` (s); after the end it holds the centre."""
        t = float(t_s)
        for d, a, b in self._segments():
            if t < d:
                return a + (b - a) * (t / d if d > 0 else 1.0)
            t -= d
        if t < self.square_s:
            phase = (t * self.square_hz) % 1.0
            return self.centre_mm + (self.square_mm if phase < 0.5 else -self.square_mm)
        return self.centre_mm
