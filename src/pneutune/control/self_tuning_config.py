"""The self-tuning controller's settings: `SelfTuningConfig` (checked, defaults resolved), the paper's settings
(`PAPER_SETTINGS`) and the friction compensation's kernel array (`friction_array`).

The one schema `pneutune.control.self_tuning.SelfTuningController` and its C twin
`pneutune.embedded.CSelfTuningController` are built from (docs/control.md).
"""

from __future__ import annotations

import math
from dataclasses import KW_ONLY, dataclass, field
from typing import Any, cast

import numpy as np
import numpy.typing as npt

from pneutune._typing import FloatArray
from pneutune.control import _kernels as K
from pneutune.control import friction_comp as FR
from pneutune.control.fine_positioning import FinePositioningConfig
from pneutune.control.fixed import PAPER_POLES, _closed_loop, _finite, _limits, _pair
from pneutune.control.friction_observer import MIN_KPA as OBSERVER_MIN_KPA
from pneutune.control.polynomials import MAX_CONDITION
from pneutune.control.rls import (
    _check_dead_zone,
    _check_forgetting,
    _check_max_trace,
    _covariance_matrix,
)


def _read_only(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


#: The paper's piston area A1 (mm^2): bore 18 mm (Table I); converts a friction prior in N to kPa of u'.
PAPER_AREA_MM2 = math.pi * 18.0**2 / 4.0
#: Fraction of a friction prior the compensation applies (issue 22).  The full Coulomb level made the nominal lip
#: seal hunt about its targets (1.1-1.25 mm peak to peak in 4 of 9 square-wave runs: a reversal at rest swings
#: 2 Fc at once, the seal breaks away with the chambers charged and slips past); half of it did not in 9 of 9
#: and kept most of the gain in overshoot (docs/control.md, "Friction").  Under-compensating Coulomb friction is
#: the safe side (Armstrong-Helouvry, Dupont & Canudas de Wit 1994, Sec. 5.2).
FRICTION_PRIOR_FRACTION = 0.5
#: Time constant (s) of the friction levels' on-line adaptation from no knowledge (issue 22; with a prior: none).
FRICTION_TIME_CONSTANT_S = 2.0
#: Largest Coulomb level the friction compensation adapts to, as a fraction of half the command span.
#: The lip-seal envelope's largest (x2 friction at 8 bar, ~21 N on 314 mm^2, ~67 kPa) is within 0.25 x 404.
FRICTION_MAX_FRACTION = 0.25

#: The twin's calibrated sample interval (s, docs/rig.md: b2 = 0.0591 at 36.5 ms); the self-tuner's
#: sample time when none is given.
DEFAULT_SAMPLE_TIME_S = 0.0365
#: The default closed-loop bandwidth wn (rad/s) and damping for the model's own two-sample dead time.
#: Told d more samples of delay, the default is slower and better damped: wn x sqrt(2 / (2 + d)) and
#: damping + 0.3 d.  Chosen over the envelope of plants (docs/control.md, "The default self-tuner").
DEFAULT_BANDWIDTH_RAD_S = 25.0
DEFAULT_DAMPING = 0.9


def _whole(name: str, value: Any, hi: int, allowed: str) -> int:
    """`value` as an int in 0..`hi` (a bool or a float refused); else ValueError "`name` must be `allowed`, got ..."."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 0 <= value <= hi:
        raise ValueError(f"{name} must be {allowed}, got {value!r}")
    return int(value)


def _poles_from_bandwidth(bandwidth_rad_s: float, damping: float, ts: float) -> tuple[complex, ...]:
    """z = exp(s Ts) for the roots s of s^2 + 2 zeta wn s + wn^2 (Åström & Wittenmark, *Computer-Controlled
    Systems*, 3rd ed., Sec. 2.6: pole mapping under zero-order hold)."""
    if damping < 1.0:
        s = complex(-damping * bandwidth_rad_s, bandwidth_rad_s * math.sqrt(1.0 - damping * damping))
        z = complex(np.exp(s * ts))
        return (z, z.conjugate())
    root = math.sqrt(damping * damping - 1.0)
    return (
        complex(math.exp(-bandwidth_rad_s * (damping - root) * ts)),
        complex(math.exp(-bandwidth_rad_s * (damping + root) * ts)),
    )


#: The predictive landing's state-filter and cost settings off: the landing as before them (issue 21; the gains
#: 0.5 were its fixed ``STATE_GAIN``, `pneutune.control.move_landing`).
LANDING_STATE_DEFAULTS: dict[str, float] = {
    "move_landing_position_gain": 0.5,
    "move_landing_velocity_gain": 0.5,
    "move_landing_rest_pressure_gain": 1.0,
    "move_landing_overshoot_weight": 1.0,
}


@dataclass(frozen=True, eq=False)
class SelfTuningConfig:
    """The self-tuning controller's settings, checked, with the values derived from them.

    The one place where the arguments of `SelfTuningController` and of its C twin
    `pneutune.embedded.CSelfTuningController` are validated: the constructor takes their
    arguments (same names, same defaults, meanings as in `SelfTuningController`) and raises
    ValueError naming a bad one.  After construction every field holds the checked value,
    defaults resolved:

    - ``sample_time_s``: float (`DEFAULT_SAMPLE_TIME_S` unless given);
    - ``bandwidth_rad_s``, ``damping``: floats (`DEFAULT_BANDWIDTH_RAD_S` x sqrt(2 / (2 + delay_samples))
      and `DEFAULT_DAMPING` + 0.3 delay_samples unless given);
    - ``poles``, ``observer_poles``: tuples of complex z-plane poles (from the bandwidth, damping
      and observer time constants unless given);
    - ``limits_kpa``, ``a1_bounds``, ``b2_bounds``, ``balance_bounds_kpa``: (lo, hi) floats
      (the balance bounds the command limits unless given);
    - ``b2_0``, ``balance0_kpa``: floats (b2 scaled with Ts^2, balance at mid-span, unless given);
    - ``covariance0``: 3x3 array, checked finite, symmetric (to 1e-12) and positive definite
      (the estimators use 0.5 (P + P^T));
    - ``max_trace``: float (3 unless given); ``robust_band``: (lo, hi) or None;
      ``stuck_speed_mm_s``: float (the kernel's gate is stuck_speed_mm_s x sample_time_s, mm per sample);
    - ``Ac``, ``Ao``, ``Am`` (derived): prod (1 - p z^-1) over ``poles``, over
      ``observer_poles``, and Am = Ac Ao, ascending powers of z^-1.

    Arrays are read-only.  ``dataclasses.replace(config, forgetting=0.99)`` checks again.
    """

    poles: tuple[complex, ...] | None = None
    _: KW_ONLY
    sample_time_s: float | None = None
    bandwidth_rad_s: float | None = None
    damping: float | None = None
    observer_poles: tuple[complex, ...] | None = None
    observer_time_constants_s: tuple[float, ...] = (0.07, 0.22)
    delay_samples: int = 0
    integral: bool = True
    setpoint_filter: bool = True
    robust_band: tuple[float, float] | None = None
    stuck_speed_mm_s: float = 3.0
    limits_kpa: tuple[float, float] | None = None
    a1_0: float = -0.5
    b2_0: float | None = None
    balance0_kpa: float | None = None
    covariance0: np.ndarray | None = None
    forgetting: float = 0.98
    directional: bool = False
    max_trace: float | None = None
    dead_zone_mm: float = 0.0
    a1_bounds: tuple[float, float] = (-0.99, 0.99)
    b2_bounds: tuple[float, float] = (1e-4, 1.0)
    balance_bounds_kpa: tuple[float, float] | None = None
    project: bool = True
    max_condition: float = MAX_CONDITION
    controller_radius: float = 0.99
    nyquist_zero: bool = False
    anti_windup: bool = True
    bumpless_start: bool = True
    cautious_rate_mm_s: float = 10.0
    cautious_travel_mm: float = 5.0
    preview: bool = True
    preview_authority: float = 0.5
    preview_max_accel_mm_s2: float = 3000.0
    friction_compensation: bool | None = None
    friction_coulomb_n: tuple[float, float] | None = None
    friction_area_mm2: float | None = None
    friction_time_constant_s: float | None = None
    friction_band_mm: float = 0.1
    friction_max_kpa: float | None = None
    friction_slew_kpa_s: float = 1000.0
    friction_ramp_kpa_s: float = 0.0
    friction_prior_fraction: float = FRICTION_PRIOR_FRACTION
    fine_positioning: bool = True
    fine_settings: FinePositioningConfig | dict[str, Any] | None = None
    friction_lead_samples: float | None = None
    friction_tracking_fraction: float | None = None
    handback_ends_caution: bool = True
    friction_observer: bool | None = None
    move_hold_accel_mm_s2: float = 0.0
    move_hold_s: float = 0.5
    pneumatic_feedforward: bool = False
    pneumatic_position_gain: float = 0.0
    friction_reversal_speed_mm_s: float | None = None
    move_landing_samples: int = 0
    move_landing_learn_gain: float = 0.0
    start_hold_kpa: float = 0.0
    move_landing_position_gain: float = 0.5
    move_landing_velocity_gain: float = 0.5
    move_landing_rest_pressure_gain: float = 1.0
    move_landing_overshoot_weight: float = 1.0
    jump_spread_samples: int = 0
    jump_spread_max_mm: float = 12.0
    cautious_seal_rate_mm_s: float = 0.0
    cautious_seal_hold: bool = False
    Ac: np.ndarray = field(init=False)
    Ao: np.ndarray = field(init=False)
    Am: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        # the checks in a fixed order (the first bad setting is the one named), each its own method
        limits = _limits(self.limits_kpa)
        ts, gain_scale = self._check_timing()
        nyquist_zero = bool(self.nyquist_zero)
        integral = bool(self.integral)
        delay = self._check_delay()
        bandwidth, damping, poles, observer_poles = self._check_design(ts, delay)
        Ac, Ao, Am = self._check_model_order(poles, observer_poles, nyquist_zero, delay, integral)
        a1_0, b2_0, bal0, (a1_lo, a1_hi), (b2_lo, b2_hi), (b_lo, b_hi), project = self._check_estimates(
            limits, gain_scale
        )
        checked: dict[str, Any] = dict(
            poles=poles,
            sample_time_s=ts,
            bandwidth_rad_s=bandwidth,
            damping=damping,
            observer_poles=observer_poles,
            delay_samples=delay,
            integral=integral,
            setpoint_filter=bool(self.setpoint_filter),
            robust_band=self._check_robust_band(),
            limits_kpa=limits,
            a1_0=a1_0,
            b2_0=b2_0,
            balance0_kpa=bal0,
            a1_bounds=(a1_lo, a1_hi),
            b2_bounds=(b2_lo, b2_hi),
            balance_bounds_kpa=(b_lo, b_hi),
            project=project,
        )
        checked.update(self._check_estimator(gain_scale))
        checked.update(self._check_design_guards())
        checked.update(
            nyquist_zero=nyquist_zero,
            anti_windup=bool(self.anti_windup),
            bumpless_start=bool(self.bumpless_start),
            **self._check_start_and_preview(len(Ao), delay),
        )
        checked.update(self._check_friction(limits))
        if not isinstance(self.fine_positioning, (bool, np.bool_)):
            raise ValueError(f"fine_positioning must be True or False, got {self.fine_positioning!r}")
        checked.update(
            fine_positioning=bool(self.fine_positioning), fine_settings=FinePositioningConfig.of(self.fine_settings)
        )
        if not isinstance(self.handback_ends_caution, (bool, np.bool_)):
            raise ValueError(f"handback_ends_caution must be True or False, got {self.handback_ends_caution!r}")
        checked.update(handback_ends_caution=bool(self.handback_ends_caution))
        if not isinstance(self.cautious_seal_hold, (bool, np.bool_)):
            raise ValueError(f"cautious_seal_hold must be True or False, got {self.cautious_seal_hold!r}")
        checked.update(cautious_seal_hold=bool(self.cautious_seal_hold))
        checked.update(self._check_move_aids())
        hold = _finite("start_hold_kpa", self.start_hold_kpa)
        if hold < 0:
            raise ValueError(f"start_hold_kpa must be >= 0 (kPa; 0: off), got {self.start_hold_kpa!r}")
        checked.update(start_hold_kpa=hold)
        checked.update(Ac=_read_only(Ac), Ao=_read_only(Ao), Am=_read_only(Am))
        for name, value in checked.items():
            object.__setattr__(self, name, value)  # frozen: set once, here

    @staticmethod
    def _check_model_order(
        poles: tuple[complex, ...],
        observer_poles: tuple[complex, ...],
        nyquist_zero: bool,
        delay: int,
        integral: bool,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(Ac, Ao, Am) of the poles, refused when Am has more poles than this model's Diophantine equation places."""
        Ac, Ao, Am = _closed_loop(poles, observer_poles)
        na, nb = K.degrees(nyquist_zero, delay, integral)
        if len(Am) > na + nb:
            raise ValueError(
                f"poles plus observer_poles number {len(Am) - 1}; this model (integral={integral}, "
                f"delay_samples={delay}, nyquist_zero={nyquist_zero}) allows at most {na + nb - 1}"
            )
        return Ac, Ao, Am

    def _check_estimator(self, gain_scale: float) -> dict[str, Any]:
        """The estimator's settings: the stuck gate, forgetting, initial covariance, trace bound, dead zone."""
        stuck_speed = _finite("stuck_speed_mm_s", self.stuck_speed_mm_s)
        if stuck_speed < 0:
            raise ValueError(f"stuck_speed_mm_s must be >= 0 (mm/s), got {self.stuck_speed_mm_s!r}")
        forgetting = _check_forgetting(self.forgetting)
        cov0: npt.ArrayLike
        if self.covariance0 is None:
            s = gain_scale
            cov0 = (0.5**2, (0.05 * s) ** 2, (10.0 * s) ** 2)  # per parameter: y' ~ 0.1 mm vs u' ~ 100 kPa
        else:
            cov0 = self.covariance0
        cov = _covariance_matrix(3, cov0)
        return dict(
            stuck_speed_mm_s=stuck_speed,
            forgetting=forgetting,
            covariance0=_read_only(cov),
            directional=bool(self.directional),
            max_trace=_check_max_trace(3, self.max_trace),
            dead_zone_mm=_check_dead_zone(self.dead_zone_mm),
        )

    def _check_design_guards(self) -> dict[str, Any]:
        """The redesign's guards: the largest conditioning accepted and the radius F's roots must lie within."""
        max_condition = float(self.max_condition)
        if not max_condition > 0:
            raise ValueError(f"max_condition must be > 0, got {self.max_condition!r}")
        radius = _finite("controller_radius", self.controller_radius)
        if not 0 < radius <= 1:
            raise ValueError(f"controller_radius must be in (0, 1], got {self.controller_radius!r}")
        return dict(max_condition=max_condition, controller_radius=radius)

    def _check_start_and_preview(self, n_ao: int, delay: int) -> dict[str, Any]:
        """The cautious start's rate and travel, and the preview's settings (issue 21); `n_ao`: len(Ao)."""
        rate = _finite("cautious_rate_mm_s", self.cautious_rate_mm_s)
        if rate < 0:
            raise ValueError(f"cautious_rate_mm_s must be >= 0 (mm/s; 0 = off), got {self.cautious_rate_mm_s!r}")
        seal_rate = _finite("cautious_seal_rate_mm_s", self.cautious_seal_rate_mm_s)
        if seal_rate < 0:
            raise ValueError(
                f"cautious_seal_rate_mm_s must be >= 0 (mm/s; 0: off), got {self.cautious_seal_rate_mm_s!r}"
            )
        travel = _finite("cautious_travel_mm", self.cautious_travel_mm)
        if travel < 0:
            raise ValueError(f"cautious_travel_mm must be >= 0 (mm), got {self.cautious_travel_mm!r}")
        if self.preview and n_ao + 2 + delay > K.W:
            raise ValueError(
                f"preview with {n_ao - 1} observer poles and delay_samples={delay}: at most {K.W - 3 - delay} "
                "observer poles (the jumps' history is W samples)"
            )
        authority = _finite("preview_authority", self.preview_authority)
        if not 0 <= authority <= 1:
            raise ValueError(f"preview_authority must be in [0, 1] (0 = no limit), got {self.preview_authority!r}")
        amax = _finite("preview_max_accel_mm_s2", self.preview_max_accel_mm_s2)
        if amax < 0:
            raise ValueError(f"preview_max_accel_mm_s2 must be >= 0 (mm/s^2; 0 = no bound), got {amax!r}")
        spread = _whole("jump_spread_samples", self.jump_spread_samples, 2, "0, 1 or 2 (0: off)")
        if self.preview and spread and n_ao + 2 + delay + spread - (spread + 1) // 2 > K.W:
            raise ValueError(
                f"jump_spread_samples={spread} with {n_ao - 1} observer poles: the jumps' history is too short"
            )
        try:
            spread_max = float(self.jump_spread_max_mm)
        except (TypeError, ValueError):
            spread_max = math.nan
        if not spread_max >= 0:
            raise ValueError(f"jump_spread_max_mm must be >= 0 (mm; inf: every size), got {self.jump_spread_max_mm!r}")
        return dict(
            jump_spread_samples=spread,
            jump_spread_max_mm=spread_max,
            cautious_rate_mm_s=rate,
            cautious_seal_rate_mm_s=seal_rate,
            cautious_travel_mm=travel,
            preview=bool(self.preview),
            preview_authority=authority,
            preview_max_accel_mm_s2=amax,
        )

    def _check_friction(self, limits: tuple[float, float]) -> dict[str, Any]:
        """The friction compensation's settings (issue 22, `pneutune.control.friction_comp`), defaults resolved."""
        prior = self.friction_coulomb_n
        coulomb: tuple[float, float] | None = None
        if prior is not None:
            try:
                up, down = (float(v) for v in prior)
            except (TypeError, ValueError):
                raise ValueError(f"friction_coulomb_n must be a pair (up, down) in N, got {prior!r}") from None
            if not (math.isfinite(up) and math.isfinite(down) and up >= 0 and down >= 0):
                raise ValueError(f"friction_coulomb_n must be finite and >= 0 (N), got {prior!r}")
            coulomb = (up, down)
        area_given = self.friction_area_mm2
        area = PAPER_AREA_MM2 if area_given is None else _finite("friction_area_mm2", area_given)
        if not area > 0:
            raise ValueError(f"friction_area_mm2 must be > 0 (mm^2), got {self.friction_area_mm2!r}")
        if self.friction_time_constant_s is None:  # a session's fit is trusted; from no knowledge it is learnt
            tau = 0.0 if coulomb is not None else FRICTION_TIME_CONSTANT_S
        else:
            tau = _finite("friction_time_constant_s", self.friction_time_constant_s)
        if tau < 0:
            raise ValueError(f"friction_time_constant_s must be >= 0 (s; 0 = no adaptation), got {tau!r}")
        band = _finite("friction_band_mm", self.friction_band_mm)
        if band < 0:
            raise ValueError(f"friction_band_mm must be >= 0 (mm), got {band!r}")
        half_span = 0.5 * (limits[1] - limits[0])
        cmax = (
            FRICTION_MAX_FRACTION * half_span
            if self.friction_max_kpa is None
            else _finite("friction_max_kpa", self.friction_max_kpa)
        )
        if cmax < 0:
            raise ValueError(f"friction_max_kpa must be >= 0 (kPa), got {self.friction_max_kpa!r}")
        slew = _finite("friction_slew_kpa_s", self.friction_slew_kpa_s)
        if not slew > 0:
            raise ValueError(f"friction_slew_kpa_s must be > 0 (kPa/s), got {slew!r}")
        ramp = _finite("friction_ramp_kpa_s", self.friction_ramp_kpa_s)
        if ramp < 0:
            raise ValueError(f"friction_ramp_kpa_s must be >= 0 (kPa/s; 0 = none), got {ramp!r}")
        fraction = _finite("friction_prior_fraction", self.friction_prior_fraction)
        if not 0 <= fraction <= 1:
            raise ValueError(f"friction_prior_fraction must be in [0, 1], got {self.friction_prior_fraction!r}")
        observer = self._check_observer()
        return dict(
            # None: on exactly when a prior is given (a session's fit); no prior, no compensation
            friction_compensation=(coulomb is not None)
            if self.friction_compensation is None
            else bool(self.friction_compensation),
            friction_coulomb_n=coulomb,
            friction_area_mm2=area,
            friction_time_constant_s=tau,
            friction_band_mm=band,
            friction_max_kpa=cmax,
            friction_slew_kpa_s=slew,
            friction_ramp_kpa_s=ramp,
            friction_prior_fraction=fraction,
            **self._check_friction_tracking(observer),
            friction_observer=observer,
        )

    def _check_friction_tracking(self, observer: bool) -> dict[str, Any]:
        """The friction compensation's tracking settings (issue 22's sines): the lead, the tracking fraction and
        the smooth reversal's speed; those left None are `OBSERVER_TRACKING`'s with the observer on (the
        default's), else a prior's as before them (no lead, the prior fraction throughout, a sign flip)."""
        given = dict(
            friction_lead_samples=self.friction_lead_samples,
            friction_tracking_fraction=self.friction_tracking_fraction,
            friction_reversal_speed_mm_s=self.friction_reversal_speed_mm_s,
        )
        none = dict(friction_lead_samples=0.0, friction_tracking_fraction=None, friction_reversal_speed_mm_s=0.0)
        for name, value in given.items():
            if value is None:
                given[name] = OBSERVER_TRACKING[name] if observer else none[name]
        lead = _finite("friction_lead_samples", given["friction_lead_samples"])
        if not 0 <= lead <= 4:
            raise ValueError(f"friction_lead_samples must be in [0, 4] (samples), got {self.friction_lead_samples!r}")
        tracking = given["friction_tracking_fraction"]
        if tracking is not None:
            tracking = _finite("friction_tracking_fraction", tracking)
            if not 0 <= tracking <= 1:
                raise ValueError(
                    f"friction_tracking_fraction must be in [0, 1] or None, got {self.friction_tracking_fraction!r}"
                )
        reversal = _finite("friction_reversal_speed_mm_s", given["friction_reversal_speed_mm_s"])
        if reversal < 0:
            raise ValueError(f"friction_reversal_speed_mm_s must be >= 0 (mm/s; 0 = a sign flip), got {reversal!r}")
        return dict(
            friction_lead_samples=lead,
            friction_tracking_fraction=tracking,
            friction_reversal_speed_mm_s=reversal,
        )

    def _check_move_aids(self) -> dict[str, Any]:
        """Issue 21's trapezoid aids (`pneutune.control.move_feedforward`): the estimator's hold through a fast
        previewed move and the feed-forward from the pneumatics, both with the preview only."""
        accel = _finite("move_hold_accel_mm_s2", self.move_hold_accel_mm_s2)
        if accel < 0:
            raise ValueError(f"move_hold_accel_mm_s2 must be >= 0 (mm/s^2; 0 = off), got {accel!r}")
        hold = _finite("move_hold_s", self.move_hold_s)
        if hold < 0:
            raise ValueError(f"move_hold_s must be >= 0 (s), got {hold!r}")
        if not isinstance(self.pneumatic_feedforward, (bool, np.bool_)):
            raise ValueError(f"pneumatic_feedforward must be True or False, got {self.pneumatic_feedforward!r}")
        gain = _finite("pneumatic_position_gain", self.pneumatic_position_gain)
        if not 0 <= gain <= 1:
            raise ValueError(f"pneumatic_position_gain must be in [0, 1], got {gain!r}")
        if self.pneumatic_feedforward and self.delay_samples:
            raise ValueError(
                f"pneumatic_feedforward with delay_samples={self.delay_samples!r}: its chambers' models have no "
                "transport delay (0 only)"
            )
        landing = _whole("move_landing_samples", self.move_landing_samples, 16, "an integer in [0, 16] (0 = off)")
        if landing and not self.pneumatic_feedforward:
            raise ValueError(
                f"move_landing_samples={self.move_landing_samples!r} needs pneumatic_feedforward=True "
                "(the landing's models are its)"
            )
        learn = _finite("move_landing_learn_gain", self.move_landing_learn_gain)
        if not 0 <= learn <= 1:
            raise ValueError(f"move_landing_learn_gain must be in [0, 1], got {learn!r}")
        if learn and not landing:
            raise ValueError(
                f"move_landing_learn_gain={learn!r} needs move_landing_samples > 0 (it corrects the landing)"
            )
        state = self._check_landing_state(bool(landing))
        if (accel > 0 or self.pneumatic_feedforward) and not self.preview:
            raise ValueError("move_hold_accel_mm_s2, pneumatic_feedforward act on the preview: not with preview=False")
        return dict(
            move_hold_accel_mm_s2=accel,
            move_hold_s=hold,
            pneumatic_feedforward=bool(self.pneumatic_feedforward),
            pneumatic_position_gain=gain,
            move_landing_samples=landing,
            move_landing_learn_gain=learn,
            **state,
        )

    def _check_landing_state(self, landing: bool) -> dict[str, float]:
        """The predictive landing's state filter and its landing cost (`pneutune.control.move_landing`): the gains
        in (0, 1], the overshoot's weight >= 1; away from their defaults only with the landing on."""
        out: dict[str, float] = {}
        for name in ("move_landing_position_gain", "move_landing_velocity_gain", "move_landing_rest_pressure_gain"):
            v = _finite(name, getattr(self, name))
            if not 0 < v <= 1:
                raise ValueError(f"{name} must be in (0, 1], got {v!r}")
            out[name] = v
        weight = _finite("move_landing_overshoot_weight", self.move_landing_overshoot_weight)
        if weight < 1:
            raise ValueError(f"move_landing_overshoot_weight must be >= 1 (1: off), got {weight!r}")
        out["move_landing_overshoot_weight"] = weight
        changed = [k for k, d in LANDING_STATE_DEFAULTS.items() if out[k] != d]
        if changed and not landing:
            raise ValueError(f"{changed[0]}={out[changed[0]]!r} needs move_landing_samples > 0 (it sets the landing)")
        return out

    def _check_observer(self) -> bool:
        """``friction_observer``: a bool, and not with fine positioning's own observer (one level, one owner);
        None (the default): on from no knowledge, off with a prior or with fine positioning's observer."""
        fine = self.fine_settings
        fine_obs = (
            fine.get("observe_friction", False) if isinstance(fine, dict) else getattr(fine, "observe_friction", False)
        )
        if self.friction_observer is None:
            return self.friction_coulomb_n is None and not (self.fine_positioning and fine_obs)
        if not isinstance(self.friction_observer, (bool, np.bool_)):
            raise ValueError(f"friction_observer must be True or False, got {self.friction_observer!r}")
        if self.friction_observer and self.fine_positioning and fine_obs:
            raise ValueError("friction_observer and fine_settings.observe_friction are exclusive: choose one")
        if self.friction_observer and self.friction_coulomb_n is not None:
            raise ValueError("friction_observer is for no knowledge: not with friction_coulomb_n (a prior)")
        return bool(self.friction_observer)

    def _check_timing(self) -> tuple[float, float]:
        """The sample time (s) and the scale of b2's prior with it."""
        ts = DEFAULT_SAMPLE_TIME_S if self.sample_time_s is None else _finite("sample_time_s", self.sample_time_s)
        if not ts > 0:
            raise ValueError(f"sample_time_s must be > 0 (s), got {self.sample_time_s!r}")
        # the paper's b2 (eq. 6) grows with Ts^2 (physics notes): priors and their spread follow
        gain_scale = (ts / DEFAULT_SAMPLE_TIME_S) ** 2
        return ts, gain_scale

    def _check_delay(self) -> int:
        """The dead time in whole samples, 0..MAX_DELAY."""
        return _whole("delay_samples", self.delay_samples, K.MAX_DELAY, f"an integer 0..{K.MAX_DELAY}")

    def _check_design(self, ts: float, delay: int) -> tuple[float, float, tuple[complex, ...], tuple[complex, ...]]:
        """Bandwidth, damping, the closed-loop poles and the observer poles (defaults resolved)."""
        if self.bandwidth_rad_s is None:
            bandwidth = DEFAULT_BANDWIDTH_RAD_S * math.sqrt(2.0 / (2.0 + delay))
        else:
            bandwidth = _finite("bandwidth_rad_s", self.bandwidth_rad_s)
        damping = DEFAULT_DAMPING + 0.3 * delay if self.damping is None else _finite("damping", self.damping)
        if self.poles is None:
            wn = bandwidth
            zeta = damping
            if not wn > 0:
                raise ValueError(f"bandwidth_rad_s must be > 0, got {self.bandwidth_rad_s!r}")
            if not zeta > 0:
                raise ValueError(f"damping must be > 0, got {self.damping!r}")
            poles = _poles_from_bandwidth(wn, zeta, ts)
        else:
            poles = tuple(complex(p) for p in self.poles)
        if self.observer_poles is None:
            try:
                taus = tuple(_finite("observer_time_constants_s", t) for t in self.observer_time_constants_s)
            except TypeError:
                raise ValueError(
                    f"observer_time_constants_s must be a sequence of times (s), got {self.observer_time_constants_s!r}"
                ) from None
            if any(t <= 0 for t in taus):
                raise ValueError(f"observer_time_constants_s must be > 0 (s), got {self.observer_time_constants_s!r}")
            observer_poles = tuple(complex(math.exp(-ts / t)) for t in taus)
        else:
            observer_poles = tuple(complex(p) for p in self.observer_poles)
        return bandwidth, damping, poles, observer_poles

    def _check_estimates(
        self, limits: tuple[float, float], gain_scale: float
    ) -> tuple[float, float, float, tuple[float, float], tuple[float, float], tuple[float, float], bool]:
        """The RLS start (a1_0, b2_0, balance0_kpa), the projection bounds and whether they hold the start."""
        a1_0 = _finite("a1_0", self.a1_0)
        b2_0 = 0.03 * gain_scale if self.b2_0 is None else _finite("b2_0", self.b2_0)
        if b2_0 <= 0:
            raise ValueError(f"b2_0 must be > 0 (mm per kPa per sample^2), got {self.b2_0!r}")
        lo_u, hi_u = limits
        bal0 = 0.5 * (lo_u + hi_u) if self.balance0_kpa is None else _finite("balance0_kpa", self.balance0_kpa)
        a1_lo, a1_hi = _pair("a1_bounds", self.a1_bounds)
        b2_lo, b2_hi = _pair("b2_bounds", self.b2_bounds)
        if b2_lo <= 0:
            raise ValueError(f"b2_bounds must be positive (the sign of the gain is known), got {self.b2_bounds!r}")
        bb = self.balance_bounds_kpa
        b_lo, b_hi = limits if bb is None else _pair("balance_bounds_kpa", bb)
        project = bool(self.project)
        if project and not (a1_lo <= a1_0 <= a1_hi and b2_lo <= b2_0 <= b2_hi and b_lo <= bal0 <= b_hi):
            raise ValueError("the initial estimates a1_0, b2_0, balance0_kpa lie outside their bounds")
        return a1_0, b2_0, bal0, (a1_lo, a1_hi), (b2_lo, b2_hi), (b_lo, b_hi), project

    def _check_robust_band(self) -> tuple[float, float] | None:
        """The gain band the design must stay stable over, or None."""
        band = None
        if self.robust_band is not None:
            band = _pair("robust_band", self.robust_band)
            if not (0 < band[0] <= 1.0 <= band[1] and math.isfinite(band[1])):
                raise ValueError(f"robust_band must satisfy 0 < lo <= 1 <= hi < inf, got {self.robust_band!r}")
        return band


def friction_array(cfg: SelfTuningConfig) -> FloatArray:
    """The friction compensation's kernel array (`friction_comp`, settings set, state reset) for a config."""
    fr = np.zeros(FR.N_FR)
    ts = cast(float, cfg.sample_time_s)
    fr[FR.FR_ON] = 1.0 if cfg.friction_compensation else 0.0
    if cfg.friction_coulomb_n is not None:  # N over mm^2 is MPa: x 1000 for kPa of u' (force = A1 u', eqs. 1-3)
        area = cast(float, cfg.friction_area_mm2)
        k = cfg.friction_prior_fraction * 1e3
        fr[FR.FR_C_UP0] = cfg.friction_coulomb_n[0] / area * k
        fr[FR.FR_C_DN0] = cfg.friction_coulomb_n[1] / area * k
    cmax = cast(float, cfg.friction_max_kpa)
    fr[FR.FR_C_UP0] = min(fr[FR.FR_C_UP0], cmax)
    fr[FR.FR_C_DN0] = min(fr[FR.FR_C_DN0], cmax)
    tau = cast(float, cfg.friction_time_constant_s)  # resolved by the config: never None
    fr[FR.FR_RATE] = 0.0 if tau == 0 else min(1.0, ts / tau)
    fr[FR.FR_BAND] = cfg.friction_band_mm
    fr[FR.FR_GATE] = cfg.stuck_speed_mm_s * ts  # mm per sample: the stuck gate's speed
    fr[FR.FR_MAX] = cmax
    fr[FR.FR_SLEW] = cfg.friction_slew_kpa_s * ts
    fr[FR.FR_RAMP] = cfg.friction_ramp_kpa_s * ts
    fr[FR.FR_LEAD] = cfg.friction_lead_samples
    # while tracking, the tracking fraction of the prior instead of the prior fraction (1: no change)
    tracking = cfg.friction_tracking_fraction
    prior = cfg.friction_prior_fraction
    fr[FR.FR_TGAIN] = tracking / prior if tracking is not None and prior > 0 else 1.0
    fr[FR.FR_REVERSAL] = cast(float, cfg.friction_reversal_speed_mm_s) * ts  # mm per sample (resolved: never None)
    FR.friction_reset(fr)
    return fr


#: The tracking settings the default's observed Coulomb level comes with (issue 22; those of its fields left None):
#: the whole level fed forward while the reference tracks, its direction one sample ahead, and the smooth reversal
#: at 12 mm/s (the level x min(|v| / 12 mm/s, 1): no +-C flip at a reversal).  Measured on the nominal lip seal from
#: no knowledge, seeds 0-4 (docs/control.md, "The smooth reversal"): sine 30 mm @ 0.5 Hz max error 4.37-4.56 ->
#: 1.74-1.91 mm, its ringing 1.75-1.80 -> 1.14-1.22 kPa, the slow sine's 0.90-1.06 -> 0.76-0.82 kPa; the squares,
#: the Airpel (its level stays below `friction_observer.MIN_KPA`: nothing applied) and both envelopes unchanged.
OBSERVER_TRACKING: dict[str, float] = dict(
    friction_lead_samples=1.0,
    friction_tracking_fraction=1.0,
    friction_reversal_speed_mm_s=12.0,
)

#: The paper's algorithm as published (Section III-C) with the safeguards of the first release:
#: its poles, no observer, error feedback (no T), no integrator, directional forgetting, b2_0 = 0.03.
PAPER_SETTINGS = dict(
    poles=PAPER_POLES,
    observer_poles=(),
    integral=False,
    setpoint_filter=False,
    directional=True,
    robust_band=None,
    stuck_speed_mm_s=0.0,
    b2_0=0.03,
    bumpless_start=False,
    cautious_rate_mm_s=0.0,
    preview=False,
    fine_positioning=False,
    friction_observer=False,
)

#: A sealed (lip-seal) cylinder's self-tuner (issue 22; `SelfTuningController.for_seal`): the default with fine
#: positioning at rest, slow tracking by pulses (``track_slow``), the Coulomb level observed from the measured
#: pressures (``friction_observer``) fed forward whole while tracking, its direction one sample ahead.  In the C
#: core too: pt_str_seal_config, `CSelfTuningController.for_seal`, the factory's ``self-tuning-seal-c``, the
#: controller FMU's ``seal``.  docs/control.md, "A sealed cylinder's settings", has what it gives and costs (the
#: regulators see breakaway pulses on slow references).
SEAL_SETTINGS = dict(
    fine_positioning=True,
    fine_settings={"track_slow": True},
    friction_observer=True,
    friction_tracking_fraction=1.0,
    friction_lead_samples=1.0,
)


def seal_settings(**kwargs: Any) -> dict[str, Any]:
    """`SEAL_SETTINGS` with `kwargs` over them: what `SelfTuningController.for_seal` and the C core's
    `CSelfTuningController.for_seal` build from (one rule for both).  Given a session's friction prior
    (``friction_coulomb_n``) and no word on the observer, the observer is left out (one level, one source)."""
    settings = {**SEAL_SETTINGS, **kwargs}
    if kwargs.get("friction_coulomb_n") is not None and "friction_observer" not in kwargs:
        settings["friction_observer"] = False
    return settings


#: What a seal's session prior comes with when `run --session` hands it to the default self-tuner (issue 22,
#: `session_prior_settings`): 0.6 of the prior fed forward at the squares' jumps and holds
#: (``friction_prior_fraction``), the whole of it while the reference tracks, its direction one sample ahead
#: (``friction_tracking_fraction``, ``friction_lead_samples``; the C core has both, in lockstep), and no cautious start
#: (``cautious_rate_mm_s`` 0: issue 21's caution is for estimates that have not seen motion, and the session's have:
#: its identification travel; its slewed steps were where the tracking settings fed the whole prior on the squares,
#: and cost the lip-seal envelope 5 -> 13 of 40 spec failures).  Measured on the nominal lip seal from three
#: commissioned sessions, seeds 0-9 each (docs/control.md, "With a session's prior as well"): sine 30 mm @ 0.5 Hz max
#: error 3.09-3.12 -> 1.76-1.88 mm (no knowledge: 4.37-4.56), +-15 mm max steady error 0.49-3.42 -> 0.10-0.37 mm.
SESSION_PRIOR_SETTINGS = dict(
    friction_prior_fraction=0.6,
    friction_tracking_fraction=1.0,
    friction_lead_samples=1.0,
    cautious_rate_mm_s=0.0,
)
#: A session's Coulomb prior below this (kPa of u': N over the piston area x 1000) is no seal: it is handed over
#: without `SESSION_PRIOR_SETTINGS`, as before them.  The friction observer's threshold (`friction_observer.MIN_KPA`,
#: one source): an air bearing's commissioned fit is 0.02-0.05 N (~0.1-0.2 kPa on the Airpel), the lip-seal
#: envelope's Coulomb levels are >= ~10 kPa.  On the nominal Airpel the tracking settings cost its slow sine (RMS
#: 0.0134 -> 0.0148 mm, docs/control.md's tracking table), and feeding nothing did too (0.0098-0.0111 -> 0.0112-0.0122
#: mm, seeds 0-4, from a commissioned session).
MIN_PRIOR_KPA = OBSERVER_MIN_KPA
#: A seal's session's fine positioning settings (`session_prior_settings`): at a reference move the law resumes with
#: the kept hold's offset from the balance along the move dropped (``jump_balance``; issue 22, the session path's
#: +-5 mm overshoot 3.8 / 10.5 / 11.2 -> 1.1 / 0.7 / 1.5 %, seeds 0-2).  Not from no knowledge: there the estimate
#: wanders on a high-friction seal and two of the lip-seal sweep's 200 runs became limit cycles (docs/control.md,
#: "A reference move from the hold").
SESSION_FINE_SETTINGS = {"jump_balance": 1.0}


def session_prior_settings(coulomb_n: tuple[float, float] | None, area_mm2: float) -> dict[str, Any]:
    """The default self-tuner's friction settings from a session's Coulomb prior `coulomb_n` (up, down; N) on a
    piston of `area_mm2` (mm^2): {} when there is none; the prior and the area, and with them
    `SESSION_PRIOR_SETTINGS`, ``start_hold_kpa`` (the larger level, kPa) and ``fine_settings``
    `SESSION_FINE_SETTINGS` when it reaches `MIN_PRIOR_KPA` in either direction (a seal).  ValueError (one line)
    for a non-positive or non-finite area."""
    area = _finite("area_mm2", area_mm2)
    if not area > 0:
        raise ValueError(f"area_mm2 must be > 0 (mm^2), got {area_mm2!r}")
    if coulomb_n is None:
        return {}
    out: dict[str, Any] = dict(friction_coulomb_n=tuple(coulomb_n), friction_area_mm2=area)
    level_kpa = max(coulomb_n) / area * 1e3
    if level_kpa >= MIN_PRIOR_KPA:
        # a seal: its settings, and at the start the session's balance kept where the chambers hold the load within
        # the seal's sliding level of it (`start_hold_kpa`: the seal holds the difference)
        out.update(SESSION_PRIOR_SETTINGS, start_hold_kpa=level_kpa, fine_settings=dict(SESSION_FINE_SETTINGS))
    return out
