"""The C99 core (embedded/) driven from Python: software-in-the-loop against the twin.

`CSelfTuningController` takes the same constructor arguments as
`pneutune.control.SelfTuningController` (both build one `SelfTuningConfig` from them, so the
arguments and defaults cannot drift apart), has ``CSelfTuningController.paper(...)`` like it, and the
same ``step(reference_mm, position_mm)``, ``mark_gap()``, ``reset()`` and readable state
(``estimate``, ``F``, ``G``, ``T``, ``design_ok``, ``last_rejection``, ``last_rejected_sample``, ...),
so it drops into `pneutune.simulation.run_closed_loop`:

    >>> from pneutune.embedded import CSelfTuningController
    >>> ctrl = CSelfTuningController(limits_kpa=vm.limits_kpa)        # doctest: +SKIP

The shared library is built by ``make -C embedded all``; without it, constructing a controller
raises `LibraryNotBuilt` saying so (importing this module never fails). ``precision="float"``
runs the core built with ``-DPT_REAL_FLOAT``.
"""

from __future__ import annotations

import math
from typing import cast

import numpy as np

from pneutune.control import _kernels as K
from pneutune.control import friction_comp as FR
from pneutune.control.controllers import (
    PAPER_POLES,
    PAPER_SETTINGS,
    Estimate,
    FrictionState,
    SelfTuningConfig,
    friction_array,
)
from pneutune.control.fine_positioning import (
    FINE_FIELDS,
    FINE_LATE_FIELDS,
    FINE_QUIET_FIELDS,
    FINE_START_FIELDS,
    FinePositioningConfig,
)
from pneutune.control.pulse_tracking import TRACK_FIELDS
from pneutune.control.self_tuning_config import LANDING_STATE_DEFAULTS, seal_settings
from pneutune.embedded._ffi import PR, RO, STATUS, STR_FLAGS, STR_X, LibraryNotBuilt, ffi, library_path, load

__all__ = [
    "CSelfTuningController",
    "CRLSView",
    "LibraryNotBuilt",
    "library_path",
    "available",
    "pack_config",
    "CONFIG_TO_C",
]

#: How each field of `SelfTuningConfig` reaches the C core (issue 13, one schema): the pt_str_config
#: entries (names of `_ffi.STR_X`, `_ffi.STR_FLAGS`, "am", "ao") its resolved value feeds.  A field
#: Python resolves into numbers names the numbers (e.g. the sample time scales b2_0 and covariance0 and
#: places the poles).  tests/embedded checks this covers every field and every C entry, so adding a
#: setting fails a test until it is packed here, in `pack_config`, in pt_ffi.c and in pt_str_config.
CONFIG_TO_C = {
    "poles": ("am",),
    "sample_time_s": (
        "am",
        "ao",
        "b2_0",
        "cov00",
        "cov11",
        "cov22",
        "stuck_gate_mm",
        "cautious_step_mm",
        "cautious_seal_step_mm",
        "preview_max_accel_mm",
        "friction_rate",
        "friction_gate_mm",
        "friction_slew_kpa",
        "friction_ramp_kpa",
        "observer_sample_time_s",
        "fine_track_speed_mm",
    ),
    "bandwidth_rad_s": ("am",),
    "damping": ("am",),
    "observer_poles": ("am", "ao"),
    "observer_time_constants_s": ("am", "ao"),
    "delay_samples": ("delay_samples",),
    "integral": ("integral",),
    "setpoint_filter": ("setpoint_filter",),
    "robust_band": ("robust_band_lo", "robust_band_hi"),
    "stuck_speed_mm_s": ("stuck_gate_mm", "friction_gate_mm"),
    "limits_kpa": ("u_min_kpa", "u_max_kpa", "friction_max_kpa"),
    "a1_0": ("a1_0",),
    "b2_0": ("b2_0",),
    "balance0_kpa": ("balance0_kpa",),
    "covariance0": tuple(f"cov{i}{j}" for i in range(3) for j in range(3)),
    "forgetting": ("forgetting",),
    "directional": ("directional",),
    "max_trace": ("max_trace",),
    "dead_zone_mm": ("dead_zone_mm",),
    "a1_bounds": ("a1_lo", "a1_hi"),
    "b2_bounds": ("b2_lo", "b2_hi"),
    "balance_bounds_kpa": ("balance_lo_kpa", "balance_hi_kpa"),
    "project": ("project",),
    "max_condition": ("max_condition",),
    "controller_radius": ("controller_radius",),
    "nyquist_zero": ("nyquist_zero",),
    "anti_windup": ("anti_windup",),
    # issue 21: the bumpless start is the binding's `start` calling pt_str_start (no C setting)
    "bumpless_start": (),
    "cautious_rate_mm_s": ("cautious_step_mm",),
    "cautious_travel_mm": ("trust_travel_mm",),
    "cautious_seal_rate_mm_s": ("cautious_seal_step_mm",),  # the caution's rate once a seal is known
    "preview": ("preview",),
    "preview_authority": ("preview_authority",),
    "preview_max_accel_mm_s2": ("preview_max_accel_mm",),
    # issue 22: the friction compensation, resolved by `controllers.friction_array` (kPa and per sample)
    "friction_compensation": ("friction",),
    "friction_coulomb_n": ("friction_c_up0_kpa", "friction_c_down0_kpa", "friction"),
    "friction_area_mm2": ("friction_c_up0_kpa", "friction_c_down0_kpa"),
    "friction_time_constant_s": ("friction_rate",),
    "friction_band_mm": ("friction_band_mm",),
    "friction_max_kpa": ("friction_max_kpa", "friction_c_up0_kpa", "friction_c_down0_kpa"),
    "friction_slew_kpa_s": ("friction_slew_kpa",),
    "friction_ramp_kpa_s": ("friction_ramp_kpa",),
    "friction_prior_fraction": (
        "friction_c_up0_kpa",
        "friction_c_down0_kpa",
        "friction_track_gain",
        "observer_fraction",
    ),
    "friction_lead_samples": ("friction_lead",),
    "friction_tracking_fraction": ("friction_track_gain", "observer_fraction"),
    # issue 22: the Coulomb level observed from the pressures (pt_observer.c), fed by `observe`
    "friction_observer": ("friction_observer",),
    # issue 21: the trapezoid's aids (move_feedforward) are Python only: refused here when on
    "move_hold_accel_mm_s2": (),
    "move_hold_s": (),
    "pneumatic_feedforward": (),
    "pneumatic_position_gain": (),
    "friction_reversal_speed_mm_s": ("friction_reversal_mm",),  # issue 22: the smooth reversal (mm per sample)
    "move_landing_samples": (),  # issue 21: the predictive landing (move_landing) is Python only: refused here
    "move_landing_learn_gain": (),
    "start_hold_kpa": ("start_hold_kpa",),  # issue 22: a session's start on a seal
    "jump_spread_samples": ("jump_spread_samples",),  # issue 22: the law's jumps spread with a seal known
    "jump_spread_max_mm": ("jump_spread_max_mm",),
    "move_landing_position_gain": (),  # issue 21: the landing's state filter and cost, Python only: refused here
    "move_landing_velocity_gain": (),
    "move_landing_rest_pressure_gain": (),
    "move_landing_overshoot_weight": (),
    # issue 22: fine positioning (pt_fine_params); its friction observer (observe_*) is Python only: refused here
    "fine_positioning": ("fine_positioning", "track_slow"),
    # issue 22: fine positioning's settings, and slow tracking by pulses' (track_*: pt_pulse_params; the speed per
    # sample), the switch track_slow with fine_positioning
    "fine_settings": tuple(f"fine_{name}" for name in FINE_FIELDS)
    + ("fine_track_speed_mm",)
    + tuple(f"fine_{name}" for name in TRACK_FIELDS if name != "track_speed_mm_s")
    + tuple(f"fine_{name}" for name in FINE_LATE_FIELDS)
    + tuple(f"fine_{name}" for name in FINE_QUIET_FIELDS)
    + tuple(f"fine_{name}" for name in FINE_START_FIELDS)
    + ("track_slow",),
    "handback_ends_caution": ("handback_ends_caution",),  # issue 22: seal_caution
    "cautious_seal_hold": ("cautious_seal_hold",),  # no estimator update while a seal's caution slews
    "Ac": ("am",),
    "Ao": ("ao",),
    "Am": ("am",),
}


#: The C core's bounds on slow tracking by pulses (pneutune.h PT_PULSE_MAX_WINDOW, PT_PULSE_MAX_AHEAD): the largest
#: fine_settings.track_window and the longest preview kept (so the largest track_lead_samples).
PULSE_MAX_WINDOW = 32
PULSE_MAX_AHEAD = 16


def pack_config(cfg: SelfTuningConfig) -> dict:
    """The resolved numbers pt_ffi_str_init takes for `cfg`: {"am", "ao", "x", "flags"} (lists, in the
    order of `_ffi.STR_X` / `_ffi.STR_FLAGS`)."""
    band = (0.0, 0.0) if cfg.robust_band is None else cfg.robust_band
    # SelfTuningConfig.__post_init__ resolved every default: numbers, pairs and an array now, never None
    limits, bal_bounds, cov0 = cfg.limits_kpa, cfg.balance_bounds_kpa, cfg.covariance0
    ts, b2_0, bal0, max_trace = cfg.sample_time_s, cfg.b2_0, cfg.balance0_kpa, cfg.max_trace
    assert limits is not None and bal_bounds is not None and cov0 is not None
    assert ts is not None and b2_0 is not None and bal0 is not None and max_trace is not None
    x = {
        "u_min_kpa": limits[0],
        "u_max_kpa": limits[1],
        "a1_0": cfg.a1_0,
        "b2_0": b2_0,
        "balance0_kpa": bal0,
        "forgetting": cfg.forgetting,
        "max_trace": max_trace,
        "dead_zone_mm": cfg.dead_zone_mm,
        "a1_lo": cfg.a1_bounds[0],
        "a1_hi": cfg.a1_bounds[1],
        "b2_lo": cfg.b2_bounds[0],
        "b2_hi": cfg.b2_bounds[1],
        "balance_lo_kpa": bal_bounds[0],
        "balance_hi_kpa": bal_bounds[1],
        "max_condition": cfg.max_condition,
        "controller_radius": cfg.controller_radius,
        "robust_band_lo": band[0],
        "robust_band_hi": band[1],
        "stuck_gate_mm": cfg.stuck_speed_mm_s * ts,  # mm per sample, as SelfTuningController
        "cautious_step_mm": cfg.cautious_rate_mm_s * ts,  # mm per sample, as SelfTuningController
        "trust_travel_mm": cfg.cautious_travel_mm,
        "preview_authority": cfg.preview_authority,
        "preview_max_accel_mm": cfg.preview_max_accel_mm_s2 * ts * ts,  # mm per sample^2, as SelfTuningController
    }
    x.update({f"cov{i}{j}": cov0[i, j] for i in range(3) for j in range(3)})
    fr = friction_array(cfg)  # the numbers the Python kernel runs on: one resolution for both
    x.update(
        {
            "friction_c_up0_kpa": fr[FR.FR_C_UP0],
            "friction_c_down0_kpa": fr[FR.FR_C_DN0],
            "friction_rate": fr[FR.FR_RATE],
            "friction_band_mm": fr[FR.FR_BAND],
            "friction_gate_mm": fr[FR.FR_GATE],
            "friction_max_kpa": fr[FR.FR_MAX],
            "friction_slew_kpa": fr[FR.FR_SLEW],
            "friction_ramp_kpa": fr[FR.FR_RAMP],
            "friction_lead": fr[FR.FR_LEAD],
            "friction_track_gain": fr[FR.FR_TGAIN],
            "friction_reversal_mm": fr[FR.FR_REVERSAL],
        }
    )
    fine = cast(FinePositioningConfig, cfg.fine_settings)  # resolved by the config: never None
    for name, default in LANDING_STATE_DEFAULTS.items():  # first: they come with the landing, refused below
        if getattr(cfg, name) != default:
            raise ValueError(f"{name} is Python only: the C core has no predictive landing")
    if cfg.move_landing_learn_gain:  # first: it comes with the landing and pneumatic_feedforward, refused below
        raise ValueError("move_landing_learn_gain is Python only: the C core has no predictive landing")
    if cfg.move_landing_samples:  # first: it comes with pneumatic_feedforward, which is refused below
        raise ValueError("move_landing_samples is Python only: the C core has no predictive landing")
    if cfg.move_hold_accel_mm_s2 > 0:
        raise ValueError("move_hold_accel_mm_s2 is Python only: the C core has no estimator hold through a move")
    if cfg.pneumatic_feedforward:
        raise ValueError("pneumatic_feedforward is Python only: the C core has no pressure input to its self-tuner")
    for name in ("move_hold_s", "pneumatic_position_gain"):  # issue 21's trapezoid aids' settings: the C core has none
        if getattr(cfg, name) != SelfTuningConfig.__dataclass_fields__[name].default:
            raise ValueError(
                f"{name} is Python only: the C core has no trapezoid aids (pneutune.control.move_feedforward)"
            )
    if cfg.fine_positioning and fine.observe_friction:
        raise ValueError("fine_settings.observe_friction is Python only: the C core has no friction observer")
    x.update({f"fine_{name}": getattr(fine, name) for name in FINE_FIELDS})
    # issue 22: the observer's fraction while tracking, as SelfTuningController resolves it; its sample time
    track = cfg.friction_tracking_fraction
    x["observer_fraction"] = cfg.friction_prior_fraction if track is None else track
    x["observer_sample_time_s"] = ts
    # issue 22: slow tracking by pulses (pt_pulse.c); the C core's arrays bound the window and the lead
    for name, most in (("track_window", PULSE_MAX_WINDOW), ("track_lead_samples", PULSE_MAX_AHEAD)):
        if getattr(fine, name) > most:
            raise ValueError(f"fine_settings.{name} must be <= {most} in the C core, got {getattr(fine, name)!r}")
    x.update({f"fine_{name}": getattr(fine, name) for name in TRACK_FIELDS if name != "track_speed_mm_s"})
    x["fine_track_speed_mm"] = fine.track_speed_mm_s * ts  # mm per sample, as PulseTracker compares it
    x.update({f"fine_{name}": getattr(fine, name) for name in FINE_LATE_FIELDS})  # packed last
    x["start_hold_kpa"] = cfg.start_hold_kpa
    x.update({f"fine_{name}": getattr(fine, name) for name in FINE_QUIET_FIELDS})  # packed after it
    x.update({f"fine_{name}": getattr(fine, name) for name in FINE_START_FIELDS})  # issue 21's start acceptance
    x["jump_spread_samples"] = cfg.jump_spread_samples  # issue 22: the law's jumps spread with a seal known
    x["jump_spread_max_mm"] = cfg.jump_spread_max_mm
    x["cautious_seal_step_mm"] = cfg.cautious_seal_rate_mm_s * ts  # mm per sample, as SelfTuningController
    flags = {
        "directional": cfg.directional,
        "project": cfg.project,
        "nyquist_zero": cfg.nyquist_zero,
        "anti_windup": cfg.anti_windup,
        "delay_samples": cfg.delay_samples,
        "integral": cfg.integral,
        "setpoint_filter": cfg.setpoint_filter,
        "preview": cfg.preview,
        "friction": fr[FR.FR_ON] != 0.0,
        "fine_positioning": cfg.fine_positioning,
        "handback_ends_caution": cfg.handback_ends_caution,
        "friction_observer": cfg.friction_observer,
        "track_slow": cfg.fine_positioning and fine.track_slow,  # a part of fine positioning (as SelfTuningController)
        "cautious_seal_hold": cfg.cautious_seal_hold,
    }
    return {
        "am": [float(v) for v in cfg.Am],
        "ao": [float(v) for v in cfg.Ao],
        "x": [float(x[name]) for name in STR_X],
        "flags": [int(flags[name]) for name in STR_FLAGS],
    }


def available(precision: str = "double") -> bool:
    """True when the shared library for `precision` has been built."""
    try:
        library_path(precision)
    except LibraryNotBuilt:
        return False
    return True


class CRLSView:
    """Read-only view of the C estimator's state, named as `RecursiveLeastSquares`'s attributes."""

    def __init__(self, owner: CSelfTuningController) -> None:
        self._owner = owner

    def _r(self):
        return self._owner._read()

    @property
    def n_params(self) -> int:
        """Number of estimated parameters: 3 ([-a1, b2, d], eq. 14)."""
        return 3

    @property
    def forgetting(self) -> float:
        """Forgetting factor lambda of the estimator."""
        return self._owner.config.forgetting

    @property
    def theta(self) -> np.ndarray:
        """[-a1, b2, d] (eq. 14), physical units."""
        r = self._r()
        return r[RO["theta0"] : RO["theta0"] + 3].copy()

    @property
    def covariance(self) -> np.ndarray:
        """Covariance P of theta (3x3), as `RecursiveLeastSquares.covariance`."""
        r = self._r()
        return r[RO["p00"] : RO["p00"] + 9].reshape(3, 3).copy()

    @property
    def gain(self) -> np.ndarray:
        """Gain vector of the last update."""
        r = self._r()
        return r[RO["gain0"] : RO["gain0"] + 3].copy()

    @property
    def error(self) -> float:
        """Prediction error of the last update (mm per sample)."""
        return float(self._r()[RO["error"]])

    @property
    def prediction(self) -> float:
        """Prediction psi^T theta of the last update (mm per sample)."""
        return float(self._r()[RO["prediction"]])

    @property
    def n_updates(self) -> int:
        """Updates applied so far."""
        return int(self._r()[RO["n_updates"]])

    @property
    def n_skipped(self) -> int:
        """Updates skipped by the dead zone since reset."""
        return int(self._r()[RO["n_skipped"]])

    @property
    def n_resets(self) -> int:
        """Covariance resets after a loss of positive definiteness."""
        return int(self._r()[RO["n_resets"]])

    @property
    def n_trace_clamps(self) -> int:
        """Times the trace bound clamped the covariance."""
        return int(self._r()[RO["n_trace_clamps"]])


class CSelfTuningController:
    """The C core's self-tuning controller (pt_str_*), with SelfTuningController's interface.

    ``CSelfTuningController(poles, **kwargs)`` builds ``SelfTuningConfig(poles, **kwargs)`` exactly as
    `pneutune.control.SelfTuningController` does (same arguments, same defaults, same checks; held
    as ``config``) and hands its resolved numbers to pt_str_init (`pack_config`); ``precision``
    ("double" or "float") picks the build of the core.
    """

    def __init__(self, poles=None, *, precision: str = "double", **kwargs) -> None:
        cfg = SelfTuningConfig(poles, **kwargs)
        self._lib = lib = load(precision)
        self.precision = precision
        self.config = cfg
        self.limits_kpa = cfg.limits_kpa
        self.nyquist_zero = cfg.nyquist_zero
        self.Ac, self.Ao, self.Am = cfg.Ac, cfg.Ao, cfg.Am
        packed = pack_config(cfg)
        self._x = ffi.new("double[]", packed["x"])
        self._flags = ffi.new("int[]", packed["flags"])
        self._params = ffi.new("char[]", lib.pt_ffi_sizeof(1))
        self._state = ffi.new("char[]", lib.pt_ffi_sizeof(2))
        self._readout = np.zeros(lib.pt_ffi_sizeof(5))
        self._u = ffi.new("double *")
        am = ffi.new("double[]", packed["am"])
        ao = ffi.new("double[]", packed["ao"])
        st = lib.pt_ffi_str_init(
            self._params,
            self._state,
            am,
            len(packed["am"]),
            ao,
            len(packed["ao"]),
            self._x,
            len(STR_X),
            self._flags,
            len(STR_FLAGS),
        )
        if st == -4:
            raise ValueError("the initial estimates give a rejected design (C core: PT_ERR_DESIGN)")
        if st != 0:  # checked in double above; the float build can still refuse values narrowed to float
            raise ValueError(f"the C core rejected the configuration ({STATUS.get(st, st)})")
        pr = self.params_readout()
        self._nf, self._ng = int(pr["n_f"]), int(pr["n_g"])
        #: samples of reference ahead the law uses (`SelfTuningController.preview_samples`; slow tracking by pulses
        #: previews up to its track_lead_samples)
        self.preview_samples = 2 + cfg.delay_samples if cfg.preview else 0
        fine = cast(FinePositioningConfig, cfg.fine_settings)
        self._track = bool(cfg.fine_positioning and fine.track_slow)
        if self._track and cfg.preview:
            self.preview_samples = max(self.preview_samples, int(fine.track_lead_samples))
        self._ahead = math.nan
        self._ahead_all = np.zeros(self.preview_samples)  # the tracker's preview (pt_str_step_preview_n)
        self._n_ahead = 0
        self.rls = CRLSView(self)

    @classmethod
    def paper(cls, poles=PAPER_POLES, **kwargs) -> CSelfTuningController:
        """The paper's self-tuner as published (`SelfTuningController.paper`, `PAPER_SETTINGS`) in the C core;
        keyword arguments (``precision`` too) override."""
        return cls(**{**PAPER_SETTINGS, **kwargs, "poles": poles})

    @classmethod
    def for_seal(cls, **kwargs) -> CSelfTuningController:
        """The sealed cylinder's self-tuner (`SelfTuningController.for_seal`, `SEAL_SETTINGS`: fine positioning,
        slow tracking by pulses, the friction observer; pt_str_seal_config in C) in the C core; keyword arguments
        (``precision`` too) override, a session's prior in place of the observer as in Python."""
        return cls(**seal_settings(**kwargs))

    def params_readout(self) -> dict:
        """The settings as the C parameters hold them (pt_ffi_str_params_read; names `_ffi.PARAMS_READOUT`)."""
        out = np.zeros(len(PR))
        self._lib.pt_ffi_str_params_read(self._params, ffi.from_buffer("double[]", out))
        return {name: float(out[i]) for name, i in PR.items()}

    # --- lifecycle ---------------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to the initial estimates, covariance and design; histories and counters cleared."""
        self._lib.pt_ffi_str_reset(self._params, self._state)
        self._ahead = math.nan
        self._n_ahead = 0

    def mark_gap(self) -> None:
        """A sample passed without a measurement: as `SelfTuningController.mark_gap` (pt_str_gap)."""
        self._lib.pt_ffi_str_gap(self._state)

    def start(self, measurement) -> None:
        """The loop's first measurement, before the first step: as `SelfTuningController.start` (pt_str_start
        with pt_held_balance_kpa), with ``bumpless_start``; else nothing."""
        if not self.config.bumpless_start:
            return
        y = float(getattr(measurement, "position_mm", math.nan))
        if not math.isfinite(y):
            return
        bal = self._lib.pt_ffi_held_balance_kpa(
            float(getattr(measurement, "p1_kpa", math.nan)), float(getattr(measurement, "p2_kpa", math.nan))
        )
        self._lib.pt_ffi_str_start(self._params, self._state, y, bal)

    def end_approach(self, p1_kpa: float, p2_kpa: float, direction: int, friction_kpa: float) -> None:
        """An approach ends (the loop's optional extension, `pneutune.loop.Runner`): as
        `SelfTuningController.end_approach` (pt_str_end_approach): the balance in use restarts at the slide's held
        balance less `direction` (+1 up / -1 down) x `friction_kpa`; vented or non-finite pressures, a non-finite
        friction or a `direction` other than +-1 change nothing."""
        d = int(direction) if direction in (-1, 1) else 0  # 0: nothing changes, as in Python
        self._lib.pt_ffi_str_end_approach(
            self._params, self._state, float(p1_kpa), float(p2_kpa), d, float(friction_kpa)
        )

    def observe(self, measurement) -> None:
        """This sample's reading, before `preview` and `step` (the loop's per-sample extension): with
        ``friction_observer``, the Coulomb level's observer's input, as `SelfTuningController.observe`
        (pt_str_observe: the position and the chamber pressures); else nothing."""
        if not self.config.friction_observer:
            return
        self._lib.pt_ffi_str_observe(
            self._params,
            self._state,
            float(getattr(measurement, "position_mm", math.nan)),
            float(getattr(measurement, "p1_kpa", math.nan)),
            float(getattr(measurement, "p2_kpa", math.nan)),
        )

    def preview(self, reference_ahead_mm) -> None:
        """The reference of the next samples, before this sample's step: as `SelfTuningController.preview`."""
        n = self.preview_samples
        if n:
            law = 2 + self.config.delay_samples  # the law's element (SelfTuningController._law_preview)
            self._ahead = float(reference_ahead_mm[law - 1])
            if self._track:  # slow tracking by pulses: the whole preview
                self._ahead_all[:] = [float(x) for x in reference_ahead_mm[:n]]
                self._n_ahead = n

    def step(self, reference_mm: float, position_mm: float) -> float:
        """u' (kPa) for this sample: estimate, redesign, law, balance (eq. 3), clip (pt_str_step_preview)."""
        r = float(reference_mm)
        y = float(position_mm)
        ra = self._ahead  # NaN: no preview this sample
        if self._track:  # pt_str_step_preview_n: the tracker's preview and the law's element of it
            n = self._n_ahead
            ptr = ffi.from_buffer("double[]", self._ahead_all)
            st = self._lib.pt_ffi_str_step_preview_n(self._params, self._state, r, ptr, n, y, self._u)
            if st != 0 and math.isfinite(r) and math.isfinite(y):
                bad = next((v for v in self._ahead_all[:n] if not math.isfinite(v)), ra)
                raise ValueError(f"the reference previewed must be finite, got {float(bad)!r}")
            if st == 0:  # consumed (a refused step keeps it, as SelfTuningController's)
                self._ahead, self._n_ahead = math.nan, 0
        else:
            self._ahead = math.nan
            st = self._lib.pt_ffi_str_step_preview(self._params, self._state, r, ra, y, self._u)
        if st != 0:
            if not math.isfinite(r):
                raise ValueError(f"reference_mm must be finite, got {reference_mm!r}")
            if not math.isfinite(y):
                raise ValueError(f"position_mm must be finite, got {position_mm!r}")
            raise ValueError(f"the reference previewed must be finite, got {ra!r}")
        return self._u[0]

    def run(self, reference_mm, position_mm, *, readout: bool = False):
        """Step through recorded r, y (mm) in one C call: the commands u' (kPa), and with `readout`
        a (n, len(READOUT)) array of the state after every step (columns: pneutune.embedded._ffi.READOUT)."""
        r = np.ascontiguousarray(reference_mm, dtype=float)
        y = np.ascontiguousarray(position_mm, dtype=float)
        if r.shape != y.shape or r.ndim != 1:
            raise ValueError("reference_mm and position_mm must be 1-D of equal length")
        u = np.empty_like(r)
        width = len(self._readout)
        ro = np.empty((len(r), width)) if readout else None
        st = self._lib.pt_ffi_str_run(
            self._params,
            self._state,
            ffi.from_buffer("double[]", r),
            ffi.from_buffer("double[]", y),
            len(r),
            ffi.from_buffer("double[]", u),
            ffi.from_buffer("double[]", ro) if readout else ffi.NULL,
            width,
        )
        if st != 0:
            raise ValueError("reference_mm and position_mm must be finite")
        return (u, ro) if readout else u

    def bench(self, reference_mm, position_mm, repeats: int = 1) -> float:
        """Mean ns per pt_str_step, timed inside C over `repeats` passes of the recorded r, y (resets first)."""
        r = np.ascontiguousarray(reference_mm, dtype=float)
        y = np.ascontiguousarray(position_mm, dtype=float)
        chk = ffi.new("double *")
        ns = self._lib.pt_bench_str(
            self._params,
            self._state,
            ffi.from_buffer("double[]", r),
            ffi.from_buffer("double[]", y),
            len(r),
            int(repeats),
            chk,
        )
        self.reset()
        return float(ns)

    # --- readable state ------------------------------------------------------------------------------
    def _read(self) -> np.ndarray:
        self._lib.pt_ffi_str_read(self._params, self._state, ffi.from_buffer("double[]", self._readout))
        return self._readout

    @property
    def estimate(self):
        """(a1, b2, balance_kpa): the current plant estimate, eqs. (7), (12); the balance is the one in use."""
        r = self._read()
        return Estimate(float(r[RO["a1"]]), float(r[RO["b2"]]), float(r[RO["balance_kpa"]]))

    @property
    def F(self) -> np.ndarray:
        """F of the design in use (ascending powers of z^-1; the integrator factor included)."""
        r = self._read()
        return r[RO["f0"] : RO["f0"] + self._nf].copy()

    @property
    def G(self) -> np.ndarray:
        """G of the design in use (ascending powers of z^-1; the Nyquist factor included)."""
        r = self._read()
        return r[RO["g0"] : RO["g0"] + self._ng].copy()

    @property
    def T(self) -> np.ndarray:
        """T of the design in use (pt_str_t_poly): Am / b2 with the preview, Ao G(1) / Ao(1) with the setpoint
        filter, else G."""
        r = self._read()
        if self.config.preview:
            n = len(self.Am)
        else:
            n = len(self.Ao) if self.config.setpoint_filter else self._ng
        return r[RO["t0"] : RO["t0"] + n].copy()

    @property
    def design_ok(self) -> bool:
        """True when the last design attempt was accepted (also before the first)."""
        return bool(self._read()[RO["design_ok"]])

    @property
    def rejected_designs(self) -> int:
        """Redesigns refused by the guards (unstable F', ill-conditioned Sylvester matrix, b2 <= 0, robust band)."""
        return int(self._read()[RO["rejected"]])

    @property
    def stuck_skips(self) -> int:
        """Estimator updates skipped by the stuck gate since reset (``stuck_speed_mm_s``)."""
        return int(self._read()[RO["gated"]])

    @property
    def fine_state(self) -> tuple[int, int, float, float]:
        """Fine positioning's (mode, pulses, height up, height down): mode 0 tracking, 1 settling, 2 pulsing,
        3 done; pulses since reset; the learnt heights (kPa of u'), as `FineLaw`'s."""
        r = self._read()
        return (
            int(r[RO["fine_mode"]]),
            int(r[RO["fine_pulses"]]),
            float(r[RO["fine_h_up_kpa"]]),
            float(r[RO["fine_h_down_kpa"]]),
        )

    @property
    def pulse_state(self) -> tuple[bool, int, float, float]:
        """Slow tracking by pulses' (active, pulses, height up, height down): True while the staircase holds the
        command; pulses since reset; the learnt heights (kPa of u'), as `PulseTracker`'s."""
        r = self._read()
        return (
            bool(r[RO["pulse_active"]]),
            int(r[RO["pulse_pulses"]]),
            float(r[RO["pulse_h_up_kpa"]]),
            float(r[RO["pulse_h_down_kpa"]]),
        )

    @property
    def friction(self) -> FrictionState:
        """The friction compensation's levels and output (`SelfTuningController.friction`)."""
        r = self._read()
        return FrictionState(
            float(r[RO["friction_c_up_kpa"]]),
            float(r[RO["friction_c_down_kpa"]]),
            float(r[RO["friction_comp_kpa"]] + r[RO["friction_extra_kpa"]]),
        )

    @property
    def observed_coulomb_kpa(self) -> float:
        """The Coulomb level the friction observer fitted (kPa of u'; ``friction_observer``; NaN: off or not yet),
        as `SelfTuningController`'s ``friction_observer.coulomb_kpa``."""
        return float(self._read()[RO["observer_coulomb_kpa"]])

    @property
    def accepted_designs(self) -> int:
        """Redesigns applied."""
        return int(self._read()[RO["accepted"]])

    @property
    def last_rejection(self) -> str | None:
        """Why the most recent rejected design was rejected (`_kernels.REASONS`), or None if none was."""
        code = int(self._read()[RO["reason"]])
        return None if code == K.REASON_OK else K.REASONS[code]

    @property
    def last_rejected_sample(self) -> int | None:
        """Sample index (since reset) of the most recent rejected design, or None if none was."""
        k = int(self._read()[RO["last_rejected_sample"]])
        return None if k < 0 else k

    @property
    def condition(self) -> float:
        """Conditioning measure of the last design attempt (NaN before the first)."""
        return float(self._read()[RO["kappa"]])

    @property
    def samples(self) -> int:
        """Samples stepped since the last reset."""
        return int(self._read()[RO["samples"]])
