"""Fine positioning at rest on a sealed cylinder (issue 22): breakaway pulses learnt on line.

A mode of the self-tuner (`SelfTuningController(fine_positioning=True)`, settings `fine_settings`, a
`FinePositioningConfig` or a dict of its fields): this module holds its settings and its law, `FineLaw`, which the
self-tuner owns and steps; the C core's `pt_fine_step` (embedded/src/pt_fine.c) is the same statement for
statement.  On by default (`fine_positioning=False`: the previous default; `SelfTuningController.paper()`: off).

Why: a lip seal holds the load up to its breakaway force Fs and slides at its Coulomb level Fc < Fs, so a linear
law with integral action can only correct a small error by winding its command up until the seal breaks free,
and the excess Fs - Fc then throws the load about 2 (Fs - Fc) / k past (the stick-slip slip, 1.46 mm on the
nominal lip seal, `pneutune.experiments.stick_slip`).  The steady error is then ~0.4-0.9 mm whatever the gains.
What moves a stuck load by micrometres is a **breakaway pulse**: the command raised for a sample or two and taken
back before the slip builds (`stick_slip.pulse_positioning` reaches 2 um open loop with the floor's table).

The law (per sample; ``y`` the measured position, ``r`` the reference):

1. **track**: the self-tuner's law steps as it would alone.
2. **enter** when the reference has stood still for `rest_samples` samples (its preview too), the load rests
   (peak-to-peak of the last `rest_samples` readings below `rest_ptp_mm`) off target (`band_mm` < averaged error
   < `range_mm`, below `exit_mm`; and, with `range_step` > 0, < `range_step` x the reference's step to its present
   level: a short step is the law's to make, the mode taking only its last part), and the command wound towards
   the target by more than `stuck_du_kpa` over those samples (stuck: a free load would have moved; after
   `stuck_evidence` such entries the seal is known and the winding is not waited for, until free evidence,
   below, disarms that shortcut), and (`wait_target`) the law's own target (the cautious start's slewed
   reference, issue 21) standing at the reference too, unless the stuck gate has told a seal
   (`seal_caution.seal_evidence`): behind a target still slewing the law winds because its target moves, and a
   free load that pauses there is no seal's (the nominal Airpel's first +-5 mm steps: ~1 % of seeds entered so,
   and the first pulse threw the free load ~145 % past; a lip seal stuck behind the slew is entered as before, its
   hand-back ending the caution, `seal_caution`); by default (`wait_target` 2) a seal must be known for any entry,
   the target standing or not: a free load resting off target under a winding command is no seal either (issue
   9's envelope #36 and start_preview's #96: the first pulse threw a heavy Airpel 1.8-5 mm past).  The seal has
   just held the load still against the law's command u, so a pulse lower than d (u - Bp) (d the direction to the
   target, Bp the hold below) will not break
   it free: the direction's height is raised to at least `entry_floor` x that (the envelope's high-friction seals
   need 50-90 kPa, and from `h0_kpa` 25 at +0.5-1 kPa per unmoving pulse their holds ended unmoved).  The law is no
   longer stepped (its estimator and integral frozen: no hunting of the integrator against the seal); the command
   moves, by at most `slew_kpa` per sample, from the law's command held within `entry_jump_kpa` of the one before
   (`_entry_hold`: the seal has held the load against that one; this sample's has not acted yet) to the hold:
   the self-tuner's balance estimate Bp (eq. 12) at the first
   entry, kept (the seal's net force there is ~0, and the heights learnt against it stay valid; the estimate's drift
   would move them); with `hold_start` 1 the balance the bumpless start measured at rest instead (`start`), and
   with 2 (the default) that balance once a gap came before the first entry (the runtime's approach: `gap`).
3. **settle**: at the hold until the load rests again; e = r - the mean of those `rest_samples` readings.  A load
   that does not come to rest within `settle_max_samples` (no seal holds it) goes back to 1; so does a load a
   pulse threw more than `free_pass_mm` past the target and still speeding up away from it (its last two
   readings' step larger than the one before, and than `free_pass_mm`: a seal stops a slip within a sample or
   two, a free load keeps the pulse's momentum) — until a pulse's move has once come to rest under the hold (a
   move remembered, either way): that was a seal, and a later throw is its slip (at 24-30 ms a heavy seal's slip
   sped up over three readings, 0.1-0.26 mm past, and turned the mode off for the run).
4. **done** when |e| <= `band_mm`, or inside issue 22's goal beyond the noise (`_quiet`: |e| + `quiet_sigmas` x
   the 4-reading mean's standard deviation, pooled on line while done, within `quiet_mm` 0.05: its pulses would
   chase the LVDT's noise), or when |e| <= `stop_mm` and the least pulse the law may fire that way is
   expected to move more than 2 |e| (`_stop`: it would land farther off, or not move and chatter): the hold is
   kept (the command does not change: no ringing); drifting beyond 2 `band_mm` from where it was done (|e| + 2
   `band_mm` from the target, or + `drift_sigmas` x the 4-reading mean's pooled noise when more: `_drift_tol`; no
   seal holds it) goes back to 1.
5. **pulse**: else hold + sign(e) h for `pulse_samples` samples (its edges shaped by `ramp_samples` and
   `rise_samples`: `pulse_shape`), then 3.  The move m it made (towards the
   target) is remembered per direction (the last `memory` moves, as (h, ln m, the target r)); a pulse that did not move
   (m < `detect_mm`) raises that direction's next height by x (1 + `grow`) until it has once moved, then by
   `step_kpa` (far off, once it has moved `CLIMB_MOVES` times, by `climb` x the last raise: `_adapt`); until it
   has once moved `first_move_mm`, an unmoving pulse also forgets the moves remembered at its height or lower (the
   seal has no pre-sliding: they were the LVDT's noise), so the search goes on.  Once it has, an unmoving pulse
   with no move remembered that way at this hold level (within `bracket_mm` of the target: a pulse back at the
   level the other holds taught) raises `level_step_kpa` more.  The height of the next pulse aims
   at a move of min(`aim` |e|, `max_move_mm`): ln m fitted as a line of h over the moves remembered (the floor's
   table: ln m rises 0.4-2 per kPa near the threshold), kept within
   `max_down_kpa` below and `max_up_kpa` above the heights seen, and capped by the bracket (`bracket_mm`,
   `_bracket`): when a move fired at this hold's target (within `bracket_mm`) was at least |e| at a height at or
   below that, at the secant between the moves that bracket the aim.  Aiming short (`aim` 0.6) approaches the
   target from one side.  Far off (|e| > `far_wide_mm`, the aim beyond every move of this hold level) the pulse
   stays at its height `far_wide_samples` samples longer (`_far_width`: a short pulse's move saturates with its
   height), its move not remembered.
6. **leave** when the reference (or its preview) moves, or |e| > `exit_mm`: the law steps again, its estimator
   told of the gap (as `mark_gap`: it does not regress across the frozen samples), its memory brought to now
   (histories at rest at y under the hold) so it does not resume from
   the integral it had wound up when it was frozen (that resume threw +-5 mm steps 30-50 % past); at a reference
   move, less `jump_balance` x the hold's offset from the balance in use where it points along the move (the
   seal's to take while it held the load, a net force once the move breaks it free: `_resume`; 0 by default, 1
   from a seal's session, `session_prior_settings`).

**Free evidence** (a seal holds the load still under the hold; a free load drifts under it, or a pulse throws it
on): each hand-back of 3 and 4, and a load `exit_mm` off target with the reference at rest, sets the
`stuck_evidence` count back to 0 (entries wait for the winding again) and counts; after `free_evidence` (1) of
them the mode stays off until `reset`.  On issue 9's envelope this is what keeps heavy air-bearing loads out: they
rest briefly while the law winds at the end of a step, so they do enter once, but without it the shortcut then
held and pulsed them into 0.5-2.4 mm limit cycles (docs/control.md, "Fine positioning at rest").

Nothing here knows the plant: from no knowledge the heights start at `h0_kpa` and are learnt from the moves.
On the nominal air bearing the law rarely takes over: on the squares tested the commands are the self-tuner's
without the mode, bit for bit (tests/control/test_fine_positioning.py), but the load can pause off target with the
command winding.  Before `wait_target` it did so on ~1 % of first +-5 mm steps from no knowledge (seeds 52, 62 of
50-69; 149, 173, 232 of 100-299), behind the cautious start's slewed target, and the mode entered and threw it;
with it, those starts do not enter (tests/control/test_fine_positioning.py,
`test_no_entry_behind_the_cautious_start_s_slewing_target_on_an_air_bearing`).  With `wait_target` 2, the
default, an air bearing gives no seal evidence and the mode never enters: its runs are the mode-off runs, bit for
bit (docs/control.md, "The start on an air bearing").  With `wait_target` 1 a heavy air-bearing load that still
enters at rest is handed back on free evidence and the mode is off from then on.

**The friction observed** (``observe_friction``, off by default; Python only: the C core does not have it):
`FineLaw.observe` fits the seal's Coulomb level on line from the pressures of each reading the loop hands the
self-tuner's `observe`, and feeds it forward through the self-tuner's `friction_comp` (its docstring).

Measured (docs/control.md, "Fine positioning at rest"; nominal lip seal, seeds 0-9:
`python benchmarks/friction_comp.py --nominal --cylinders lip-seal --seeds 0,1,2,3,4,5,6,7,8,9 --fine '{}'`): the
median steady error 0.011-0.031 mm on +-2.5 and +-5 mm squares (without the mode 0.17-0.99 mm; 0.011-0.023 mm
without the quiet test), 0.017-0.068 mm on +-15 mm (0.75-0.88 mm), worst overshoot 0.06-9.95 % and 0.38-1.49 %
(44-89 % and 40-48 %); the +-15 mm holds still
pulse in their last quarters on 8 seeds of 10 (Delta u' RMS above 10 kPa after 20 s: the regulators chatter
there); the sines are unchanged (the reference never stands still).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from pneutune.control import _kernels as K
from pneutune.control import friction_comp as FR
from pneutune.control.pulse_tracking import check_track, log_move_fit, pulse_length, pulse_shape
from pneutune.control.seal_caution import SEAL_EVIDENCE_SAMPLES

TRACK, SETTLE, PULSE, DONE = 0, 1, 2, 3


@dataclass(frozen=True)
class FinePositioningConfig:
    """Settings of the fine positioning mode (module docstring; lengths in mm, commands in kPa of u').

    `check` refuses bad values with a one-line error naming the field (``fine_settings.<field>``)."""

    band_mm: float = 0.03  #: done inside +-band (the issue's steady-error goal is 0.05 mm)
    range_mm: float = 5.0  #: enter only with the averaged error below this (< exit_mm; +-15 mm lands 4.4 mm short)
    exit_mm: float = 6.0  #: leave when the error grows beyond this (a disturbance: the law takes over)
    rest_samples: int = 4  #: samples the reference and the load must stand still; the average's length
    rest_ptp_mm: float = 0.06  #: peak-to-peak of the readings that counts as at rest (6 x the LVDT's 0.01 mm noise)
    detect_mm: float = 0.008  #: a move smaller than this is no move (two averages of 6 noisy readings)
    slew_kpa: float = 6.0  #: the hold's approach to the balance (kPa per sample)
    pulse_samples: int = 2  #: pulse width (samples; 2 gives moves of 3 um-0.4 mm on the nominal lip seal)
    h0_kpa: float = 25.0  #: initial pulse height each way (kPa above/below the balance)
    grow: float = 0.12  #: relative growth per unmoving pulse until the direction has moved once
    step_kpa: float = 0.5  #: growth per unmoving pulse after that
    max_up_kpa: float = 3.0  #: largest rise after a short move (1.0: +-15 mm's far pulses moved too little)
    max_down_kpa: float = 2.0  #: largest cut after a long move
    slope_per_kpa: float = 1.5  #: d ln(move) / d height with one move seen (the floor's table: 0.4-2 per kPa)
    max_kpa: float = 150.0  #: bound on a pulse height
    aim: float = 0.6  #: fraction of the error a pulse aims to move (short of it: the target approached from one side)
    stuck_du_kpa: float = 3.0  #: enter only when the command has wound this far towards the target at rest
    stuck_evidence: int = 2  #: after this many entries on a winding command, enter without waiting for one
    free_evidence: int = 1  #: after this many hand-backs on free evidence (no seal held the load), off for the run
    free_pass_mm: float = 0.1  #: free evidence: a pulse threw the load this far past the target, still moving as fast
    settle_max_samples: int = 20  #: leave when the load has not come to rest under the hold within this
    kick: float = 0.0  #: pre-wind of the law's memory on leaving, x the pulse height (0.6-0.8 measured worse)
    max_move_mm: float = 0.2  #: the largest move a pulse aims at (larger errors: several pulses)
    observe_friction: bool = False  #: the Coulomb feed-forward's level from the measured pressures (see `observe`)
    observe_speed_mm_s: float = 5.0  #: sliding: |y'| above this (mm/s); the samples the Coulomb fit uses
    observe_max_accel_mm_s2: float = 1000.0  #: and |a| below this (mm/s^2): smooth sliding only
    observe_freeze: bool = False  #: the level set once, when the fit is first applied, then kept
    observe_forget: float = 0.999  #: forgetting factor of the Coulomb fit (per sliding sample)
    observe_min_samples: int = 20  #: sliding samples needed each way before the fit is applied
    observe_still_fraction: float = 0.5  #: the fraction unless the reference moved every one of the last samples
    observe_min_kpa: float = 2.0  #: a fitted level below this is left unapplied (kPa)
    observe_fraction: float = 1.0  #: fraction of the fitted Coulomb level fed forward
    far_aim: float = 0.6  #: far from the target, a pulse aims at least this fraction of the error
    memory: int = 6  #: recent moves per direction the height is fitted on
    # slow tracking by pulses (`pneutune.control.pulse_tracking`; Python only); measured on the nominal lip seal
    track_slow: bool = False  #: track a slow reference by a staircase of learnt pulses (off: today's, bit for bit)
    track_speed_mm_s: float = 10.0  #: slow: the reference's fastest speed over the window below this (mm/s)
    track_window: int = 16  #: samples of the reference's history the speed is taken over (plus the preview)
    track_lead_samples: int = 6  #: the pulses aim at the reference this many samples ahead (4: 0.29 mm RMS)
    track_enter_mm: float = 0.1  #: enter only with the error beyond this (an air bearing tracks to ~0.01 mm)
    track_tol_mm: float = 0.1  #: no pulse while the error to the reference ahead is within this
    track_rest_ptp_mm: float = 0.035  #: stuck: 2 readings within this (3 x the LVDT's 0.01 mm + its 4.6 um step)
    track_aim: float = 1.0  #: fraction of the error a pulse aims to move (0.8: 0.24-0.27 mm RMS, seeds 0-4)
    track_max_move_mm: float = 1.5  #: the largest move a pulse aims at (the slow sine asks ~0.9 mm per step)
    track_max_up_kpa: float = 3.0  #: largest rise above the heights seen after a short move (kPa; 1.0: 0.22-0.26 mm)
    track_exit_mm: float = 10.0  #: hand back to the self-tuner when |r - y| exceeds this (a disturbance)
    range_step: float = 0.5  #: enter only below this x the reference's last step too (0: off; a short step's own)
    entry_floor: float = 1.0  #: at entry, the direction's height at least this x the law's wound command (0: off)
    stop_mm: float = 0.08  #: done within this too when the least pulse would overshoot (0: off; `FineLaw._stop`)
    ramp_samples: int = 0  #: ramped pulse edges: this many steps of h/(n+1) up and down (0: square; `FineLaw._shape`)
    far_up_kpa: float = 0.0  #: largest rise for a far pulse (aim beyond the moves seen, |e| > far_up_mm; 0: off)
    far_up_mm: float = 1.0  #: a pulse is far with the error beyond this and its aim beyond every move remembered
    first_move_mm: float = 0.024  #: a direction's search ends at a move this large (0: at any move; `FineLaw._adapt`)
    climb: float = 2.0  #: far off, each further unmoving pulse raises by this x the last raise (1: off; `_adapt`)
    rise_samples: int = 0  #: more steps of the rising edge only, the drop sharp (0: off; opt-in: docs/control.md)
    bracket_mm: float = 1.0  #: cap a height by this hold's moves: those fired within this of the target (0: off)
    far_wide_samples: int = 1  #: a far pulse's extra samples at full height (0: off; `FineLaw._width`)
    far_wide_mm: float = (
        3.0  #: a pulse is far for that with the error beyond this and its aim beyond this level's moves
    )
    jump_balance: float = 0.0  #: at a move, this x the hold's offset from the balance along it dropped (`_resume`)
    quiet_mm: float = 0.05  #: done too when the error is within this beyond the readings' noise (0: off; `_quiet`)
    quiet_sigmas: float = 2.0  #: that noise margin: this x the rest mean's standard deviation, pooled on line
    wait_target: int = 2  #: enter only with a seal known, the stuck gate's evidence (1: or once the law's own target
    #: stands at r, the entry before; 0: off; `step`)
    #: 1: the hold is the balance the bumpless start measured from the chambers at rest (when it did: not vented),
    #: not the estimate at the first entry, which a start's breakaway may have moved (0: the first entry's; 1 cost
    #: the nominal +-15 mm square's steady error; `start`, docs/control.md "The start a rig leaves").  2 (the
    #: default): the start's once the estimator was held before the first entry (an approach's slide, `gap`), else
    #: the first entry's (docs/control.md "A hold right from any start")
    hold_start: int = 2
    entry_jump_kpa: float = 6.0  #: the entry's hold within this of the law's command the sample before (0: off)
    #: done: the drift that hands back at least this x the rest mean's standard deviation beyond where it was done
    #: (the noise pooled as `quiet_sigmas`' is; 0: off, 2 `band_mm` alone; `FineLaw._drift_tol`)
    drift_sigmas: float = 6.0
    #: the extra raise of an unmoving pulse whose direction has moved (`first_move_mm`) but has no move remembered
    #: at this hold level (within `bracket_mm` of the target): a pulse back at the level the other direction's holds
    #: were learnt at (kPa; 0: off, the law before; `FineLaw._adapt`)
    level_step_kpa: float = 1.0

    def check(self) -> None:
        """Refuse a bad setting (ValueError, one line naming ``fine_settings.<field>`` and the value)."""
        for name in FINE_FIELDS + FINE_LATE_FIELDS + FINE_QUIET_FIELDS + FINE_START_FIELDS:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"fine_settings.{name} must be a finite number, got {v!r}")
        for name in FINE_WHOLE:
            v = getattr(self, name)
            if int(v) != v:
                raise ValueError(f"fine_settings.{name} must be a whole number, got {v!r}")
        if self.pulse_samples < 1:
            raise ValueError(f"fine_settings.pulse_samples must be >= 1, got {self.pulse_samples!r}")
        if self.rest_samples < 2:
            raise ValueError(f"fine_settings.rest_samples must be >= 2, got {self.rest_samples!r}")
        if not 1 <= self.memory <= FINE_MAX_MEMORY:
            raise ValueError(f"fine_settings.memory must be 1..{FINE_MAX_MEMORY}, got {self.memory!r}")
        for name in FINE_FIELDS + FINE_LATE_FIELDS + FINE_QUIET_FIELDS + FINE_START_FIELDS:
            if getattr(self, name) > FINE_BOUNDS.get(name, math.inf):
                raise ValueError(f"fine_settings.{name} must be <= {FINE_BOUNDS[name]}, got {getattr(self, name)!r}")
            if getattr(self, name) < 0:
                raise ValueError(f"fine_settings.{name} must be >= 0, got {getattr(self, name)!r}")
        for name in ("detect_mm", "slope_per_kpa", "aim", "max_move_mm"):
            if not getattr(self, name) > 0:
                raise ValueError(f"fine_settings.{name} must be > 0, got {getattr(self, name)!r}")
        if not self.range_mm < self.exit_mm:  # an entry beyond exit_mm hands back at once as free evidence: mode off
            raise ValueError(f"fine_settings.range_mm must be below exit_mm ({self.exit_mm!r}), got {self.range_mm!r}")
        if not 0 < self.observe_forget <= 1:
            raise ValueError(f"fine_settings.observe_forget must be in (0, 1], got {self.observe_forget!r}")
        _check_climb(self.climb)
        check_track(self)  # slow tracking by pulses (pneutune.control.pulse_tracking)

    @classmethod
    def of(cls, settings: Any) -> FinePositioningConfig:
        """A checked config from None (the defaults), a `FinePositioningConfig` or a dict of its fields."""
        if settings is None:
            cfg = cls()
        elif isinstance(settings, cls):
            cfg = settings
        elif isinstance(settings, dict):
            unknown = sorted(set(settings) - {f.name for f in fields(cls)})
            if unknown:
                raise ValueError(f"fine_settings has no field {unknown[0]!r}")
            cfg = cls(**settings)
        else:
            raise ValueError(f"fine_settings must be a FinePositioningConfig or a dict, got {settings!r}")
        cfg.check()
        return cfg


def _check_climb(climb: Any) -> None:
    """`FinePositioningConfig.climb` within [1, `FINE_MAX_CLIMB`] (a number; NaN refused)."""
    if isinstance(climb, bool) or not isinstance(climb, (int, float)) or not 1.0 <= climb <= FINE_MAX_CLIMB:
        raise ValueError(f"fine_settings.climb must be in [1, {FINE_MAX_CLIMB}], got {climb!r}")


#: The numeric settings the C core packs (pt_fine_params, in this order; observe_* are Python only).
FINE_FIELDS = (
    "band_mm",
    "range_mm",
    "exit_mm",
    "rest_samples",
    "rest_ptp_mm",
    "detect_mm",
    "slew_kpa",
    "pulse_samples",
    "h0_kpa",
    "grow",
    "step_kpa",
    "max_up_kpa",
    "max_down_kpa",
    "slope_per_kpa",
    "max_kpa",
    "aim",
    "stuck_du_kpa",
    "stuck_evidence",
    "free_evidence",
    "free_pass_mm",
    "settle_max_samples",
    "kick",
    "max_move_mm",
    "far_aim",
    "memory",
    "range_step",
    "entry_floor",
    "stop_mm",
    "ramp_samples",
)
#: The numeric settings added since, packed at the end of the C settings table in this order (pneutune.embedded.
#: config_fields' last fine rows; pt_fine_params' last members): the far pulses' rise (`FineLaw._height`), the end
#: of a direction's first search and the climbing raise (`FineLaw._adapt`), the ramped rise (`pulse_shape`), the
#: height bracket (`FineLaw._bracket`), the far pulses' width (`FineLaw._width`), the hold's offset dropped at a
#: reference move (`FineLaw._resume`).
FINE_LATE_FIELDS = (
    "far_up_kpa",
    "far_up_mm",
    "first_move_mm",
    "climb",
    "rise_samples",
    "bracket_mm",
    "far_wide_samples",
    "far_wide_mm",
    "jump_balance",
)
#: The settings of the quiet test (`FineLaw._quiet`), packed after the session's start hold (pneutune.embedded.
#: config_fields' rows after it; pt_fine_params' members after it).
FINE_QUIET_FIELDS = ("quiet_mm", "quiet_sigmas")
#: The numeric settings added for issue 21's start acceptance, packed after the quiet test's (config_fields'
#: rows after them; pt_fine_params' members after them): the entry's wait for the law's own target
#: (`FineLaw.step`), the hold from the start (`FineLaw.start`), the entry's hold from a command that has acted
#: (`FineLaw._entry_hold`); the done hold's drift tolerance from the noise (`FineLaw._drift_tol`); then the raise
#: of a pulse back at a level unlearnt that way (`FineLaw._adapt`).
FINE_START_FIELDS = ("wait_target", "hold_start", "entry_jump_kpa", "drift_sigmas", "level_step_kpa")
#: The whole-number settings among them (uint32_t in pt_fine_params).
FINE_WHOLE = (
    "rest_samples",
    "pulse_samples",
    "stuck_evidence",
    "free_evidence",
    "settle_max_samples",
    "memory",
    "ramp_samples",
    "rise_samples",
    "far_wide_samples",
    "wait_target",
    "hold_start",
)
#: The C core's array bounds: moves remembered per direction, samples of the rest window.
FINE_MAX_MEMORY = 8
FINE_MAX_REST = 8
#: Rest windows pooled into the readings' noise before the quiet test applies (`FineLaw._quiet`: 3 x 3 degrees of
#: freedom with the default 4 readings; a variance on 9 degrees of freedom is within a factor of 2 at ~95 %).
QUIET_WINDOWS = 3
#: Moves a direction must have made before its raise climbs (`FineLaw._adapt`; 2 fired on the nominal lip seal).
CLIMB_MOVES = 3
#: a wide far pulse that moves less than this fraction of its aim raises the height as an unmoving one (`_adapt`):
#: the wide moves that broke free went 0.56-1.6 x their aim, the creeping ones 0.02-0.11 x (docs/control.md, "A
#: wide pulse that creeps")
WIDE_CREEP_FRACTION = 0.25
#: The largest `climb` (a raise that grows faster than x4 per pulse skips the breakaway it is looking for).
FINE_MAX_CLIMB = 4.0
#: Upper bounds `FinePositioningConfig.check` holds (the rest window's array; the pulse's length in uint32_t).
FINE_BOUNDS = {
    "rest_samples": FINE_MAX_REST,
    "ramp_samples": 1_000_000,
    "rise_samples": 1_000_000,
    "far_wide_samples": 1_000_000,
    "jump_balance": 1.0,
    "wait_target": 2,
    "hold_start": 2,
}


class FineLaw:
    """The fine positioning law's state and step (module docstring), owned and stepped by the self-tuner.

    `owner`: the `SelfTuningController` whose law tracks; the law calls its ``_law(r, y, ahead)`` (one step of
    the self-tuner's own law), ``_resume(y, hold_kpa, kick_kpa)`` (its law's memory brought to rest at y under
    the hold, the estimator told of the gap) and reads ``estimate`` (its balance).
    """

    def __init__(self, config: FinePositioningConfig) -> None:
        self.config = config
        self.reset()

    def reset(self) -> None:
        """Back to tracking, heights at `h0_kpa`, nothing learnt."""
        n = self.config.rest_samples
        self._ys: deque[float] = deque(maxlen=n)
        self._rs: deque[float] = deque(maxlen=n)
        self._us: deque[float] = deque(maxlen=n)
        self._mode = TRACK
        self._hold = math.nan
        self._bal = math.nan
        self._bal_start = math.nan  # hold_start 2: the balance the start measured, the hold once a gap came first
        self._h = {1: self.config.h0_kpa, -1: self.config.h0_kpa}
        n_obs = self.config.memory
        # (height kPa, ln move mm, the target mm it was fired at) per direction, oldest first
        self._obs: dict[int, deque[tuple[float, float, float]]] = {1: deque(maxlen=n_obs), -1: deque(maxlen=n_obs)}
        self._nomove = {1: False, -1: False}
        self._searched = {1: False, -1: False}  # the direction has once moved >= first_move_mm
        self._raise = {1: 0.0, -1: 0.0}  # the last raise after an unmoving pulse (climb), 0: the last one moved
        self._count = 0
        self._dir = 0
        self._width = self.config.pulse_samples  # samples at full height of the pulse in use (`_far_width`)
        self._e0 = 0.0
        self._y0 = 0.0
        self._r = math.nan
        self._r_at = math.nan  # the reference level that last stood still, and the step to it (NaN: none yet)
        self._span = math.nan
        self._done_tol = 2.0 * self.config.band_mm  # done: the drift from the target that hands back
        self._done_e = 0.0  # done: |e| when it was (mm; `_drift_tol`)
        self._stuck_seen = 0
        self._free_seen = 0
        self._noise_ss = 0.0  # the done windows' summed squared deviations from their means (mm^2; `_quiet`)
        self._noise_n = 0  # and how many windows
        self._obs_y: deque[float] = deque(maxlen=3)
        self._obs_u = math.nan
        self._R = np.zeros((4, 4))
        self._q = np.zeros(4)
        self._n_up = 0
        self._n_dn = 0
        self.coulomb_kpa = math.nan  #: the Coulomb level fitted from the pressures (kPa of u'; NaN: not yet)
        self.pulses = 0  #: pulses applied since reset
        self.brackets = 0  #: pulses whose height the bracket lowered (`bracket_mm`) since reset
        self.wide_pulses = 0  #: far pulses made wider (`far_wide_samples`) since reset
        self.quiet_holds = 0  #: holds done by the quiet test (`quiet_mm`, inside the band it alone allows) since reset
        self.entry_bounds = 0  #: entries whose hold the law's jump would have set beyond `entry_jump_kpa` since reset
        self.level_raises = 0  #: unmoving pulses raised `level_step_kpa` more (a level unlearnt that way) since reset

    @property
    def fine(self) -> bool:
        """True while fine positioning holds the command (the law frozen)."""
        return self._mode != TRACK

    @property
    def free_seen(self) -> int:
        """Hand-backs on free evidence since reset (no seal held the load); at `free_evidence` the mode is off."""
        return self._free_seen

    @property
    def heights_kpa(self) -> tuple[float, float]:
        """The pulse heights learnt (up, down), kPa of u'."""
        return self._h[1], self._h[-1]

    def observe(self, u_held_kpa: float, y: float, ts: float, fr: Any) -> None:
        """One reading for the friction observer (``observe_friction``; Python only): `u_held_kpa` the u' the
        chambers exert (p1 - p2 / 1.1), `y` the position (mm), `ts` the sample time (s), `fr` the owner's friction
        compensation array.  The seal's friction is observable from the pressures: p1 - p2 / 1.1 is the force
        over A1 the chambers exert (kPa of u', eqs. 1-3), and on a sliding load it balances gravity (a constant),
        inertia (x a), viscous friction (x y') and the Coulomb level (x sign y').  A least-squares fit of
        [sign y', y', 1, a] over the sliding samples (|y'| > `observe_speed_mm_s`; y' and a by central differences
        one sample back, the pressures of that sample) gives the Coulomb level without the load's mass; once
        `observe_min_samples` each way have been seen, `observe_fraction` of it becomes the self-tuner's Coulomb
        feed-forward level each way (`friction_comp`, switched on; its direction logic unchanged)."""
        cfg = self.config
        ys = self._obs_y
        ys.append(y)
        u_prev, self._obs_u = self._obs_u, u_held_kpa
        if len(ys) < 3 or not (math.isfinite(u_prev) and all(map(math.isfinite, ys)) and ts > 0):
            return
        v = (ys[2] - ys[0]) / (2.0 * ts)
        if abs(v) < cfg.observe_speed_mm_s:
            return
        a = (ys[2] - 2.0 * ys[1] + ys[0]) / (ts * ts)
        if abs(a) > cfg.observe_max_accel_mm_s2:  # a slip or a jump: its acceleration not resolved by 3 samples
            return
        phi = np.array([1.0 if v > 0 else -1.0, v * 1e-3, 1.0, a * 1e-3])  # mm/s -> m/s: a well-scaled fit
        lam = cfg.observe_forget
        self._R = lam * self._R + np.outer(phi, phi)
        self._q = lam * self._q + phi * u_prev
        if v > 0:
            self._n_up += 1
        else:
            self._n_dn += 1
        if min(self._n_up, self._n_dn) < cfg.observe_min_samples:
            return
        if cfg.observe_freeze and math.isfinite(self.coulomb_kpa):
            return
        try:
            theta = np.linalg.solve(self._R, self._q)
        except np.linalg.LinAlgError:
            return
        c = float(theta[0])
        if not math.isfinite(c):
            return
        self.coulomb_kpa = c
        if c < cfg.observe_min_kpa:  # an air bearing's ~0 (its fit scatters by ~1 kPa): no feed-forward
            return
        rs = list(self._rs)
        tracking = len(rs) == self._rs.maxlen and all(b != a for a, b in zip(rs, rs[1:], strict=False))
        fraction = cfg.observe_fraction if tracking else cfg.observe_still_fraction
        level = min(max(c * fraction, 0.0), float(fr[FR.FR_MAX]))
        fr[FR.FR_ON] = 1.0
        fr[FR.FR_RATE] = 0.0
        fr[FR.FR_CU] = level
        fr[FR.FR_CD] = level

    def start(self, balance_kpa: float) -> None:
        """The bumpless start measured the balance from the chambers at rest (`SelfTuningController.start`): with
        `hold_start`, the hold is `balance_kpa` (kPa of u'), kept.  A load at rest holds its chambers at the
        balance (to within the seal's breakaway); the estimate at the first entry has by then learnt the
        start's first slip, and from an approach (its slide held from the estimator, no sample at rest) that slip
        moved it 11-17 kPa (docs/control.md, "The start a rig leaves")."""
        if self.config.hold_start == 1:
            self._bal = float(balance_kpa)
        elif self.config.hold_start == 2:  # kept for a gap before the first entry (`gap`)
            self._bal_start = float(balance_kpa)

    def gap(self) -> None:
        """A sample without a measurement (the owner's ``mark_gap``): back to tracking.  With `hold_start` 2, a gap
        before the first entry makes the start's balance the hold: the estimator was held (the runtime's approach
        holds it through the slide, the seal's sliding friction no part of the balance), so the start's breakaway
        after it is the estimator's first data, which moved the first entry's estimate 4-18 kPa off the balance
        (35 mm: 161-163 kPa, 50 mm: 131-134 kPa against 145; docs/control.md "A hold right from any start").  From
        a start without one the estimate at the first entry is kept: there the estimator saw the load at rest
        first, and a hold at its estimate is what the +-15 mm holds resume from without an offset."""
        if math.isnan(self._bal) and math.isfinite(self._bal_start):
            self._bal = self._bal_start
        self._leave()

    # --- the law ----------------------------------------------------------------------------------
    def _resume(self, owner: Any, y: float, d: int, move: bool = False) -> None:
        """Before the law steps again: the owner's estimator told of the gap (the frozen samples are no
        regression data) and its law's memory brought to now: at rest at `y` under the hold (so it resumes
        bumplessly from the hold, not from the integral it had wound up when it was frozen), pre-wound towards the
        move `d` (+1 up, -1 down) by `kick` x that direction's pulse height once it has moved.

        At a reference `move` (a jump or a previewed move), `jump_balance` x the hold's offset from the balance in
        use is dropped from that memory where the offset points along the move: the seal took that offset while
        it held the load, and once the move breaks it free the offset is a net force the law's integral would
        carry through the move, on top of its feed-forward for the step (the kept hold is the balance at the first
        entry, 8-9 kPa below a session's later estimate: every -10 mm step of the session path's +-5 mm square
        overshot 7-11 %; docs/control.md, "A reference move from the hold").  An offset against the move is kept
        (dropping it too measured worse: the no-knowledge +-2.5 mm overshoot up to 9 %)."""
        cfg = self.config
        kick = d * cfg.kick * self._h[d] if d != 0 and self._obs[d] else 0.0
        off = self._hold - float(owner.estimate[2])
        if move and d * off > 0:
            kick -= cfg.jump_balance * off
        owner._resume(y, self._hold, kick)

    def _free(self) -> None:
        """Free evidence (the hold did not hold the load): the shortcut disarmed (entries wait for the winding
        again) and counted towards `free_evidence`."""
        self._stuck_seen = 0
        self._free_seen += 1

    def _leave(self) -> None:
        self._mode = TRACK
        self._count = 0
        self._dir = 0  # a pulse cut short by leaving is not measured

    def _at_rest(self) -> bool:
        ys = self._ys
        return len(ys) == ys.maxlen and max(ys) - min(ys) < self.config.rest_ptp_mm

    def _mean_y(self) -> float:
        return sum(self._ys) / len(self._ys)

    def step(self, owner: Any, r: float, y: float, ahead: float) -> float:
        """u' (kPa) for this sample (module docstring's steps); `ahead` the reference previewed (NaN: none)."""
        cfg = self.config
        self._ys.append(y)
        self._rs.append(r)
        still = (
            len(self._rs) == self._rs.maxlen and max(self._rs) == min(self._rs) and (math.isnan(ahead) or ahead == r)
        )
        if still and r != self._r_at:  # a new level stands still: the reference's step to it
            self._span = abs(r - self._r_at)
            self._r_at = r
        if self._mode != TRACK:
            if r != self._r or not (math.isnan(ahead) or ahead == r):
                goal = r if math.isnan(ahead) else ahead
                self._resume(owner, y, 0 if goal == y else (1 if goal > y else -1), move=True)
                self._leave()
            elif abs(r - y) > cfg.exit_mm:  # thrown or drifted far with the reference at rest: no seal holds it
                self._resume(owner, y, 1 if r > y else -1)
                self._leave()
                self._free()
            else:
                u_fine = self._fine(r)
                if not math.isnan(u_fine):
                    return u_fine
                self._resume(owner, y, 0)  # the load does not stay where the hold leaves it: no seal holds it
                self._leave()
                self._free()
        u = float(owner._law(r, y, ahead))
        self._us.append(u)
        e = r - self._mean_y()
        # stuck: at rest off target while the law's command winds towards the target (a seal holds the load; a
        # free load would have moved)
        winding = len(self._us) == self._us.maxlen and math.copysign(1.0, e) * (u - self._us[0]) > cfg.stuck_du_kpa
        sealed = self._stuck_seen >= cfg.stuck_evidence  # the seal has held the load before: no need to wait
        off = self._free_seen >= cfg.free_evidence  # a free load seen often enough: the mode is off for the run
        reach = cfg.range_mm  # a short step is the law's to make: the mode takes only its last part
        if cfg.range_step > 0 and not math.isnan(self._span):
            reach = min(reach, cfg.range_step * self._span)
        # the law's own target (the cautious start's slewed reference) stands at r, or a seal is known: a load at
        # rest behind a target still slewing is no evidence of a seal, the law winds because its target moves
        # (issue 21's start acceptance: the nominal Airpel's free load, entered at 1.24 s, thrown 145 % past)
        # (wait_target 2: only with a seal known, the target standing or not: a free load's rest is no evidence)
        seal_known = owner._hist[K.H_SEAL_RUN] >= SEAL_EVIDENCE_SAMPLES
        standing = cfg.wait_target == 0 or seal_known or (cfg.wait_target == 1 and owner._hist[K.H_TPREV] == r)
        if not off and still and standing and self._at_rest() and cfg.band_mm < abs(e) < reach and (winding or sealed):
            self._stuck_seen += 1 if winding else 0
            self._mode = SETTLE
            self._count = 0
            self._r = r
            u = self._entry_hold(u)
            self._hold = u
            if math.isnan(self._bal):  # the hold: the balance at the first entry, kept (the heights are learnt
                self._bal = float(owner.estimate[2])  # against it; the estimate's drift would move them)
            d = 1 if e > 0 else -1  # the seal held the load still against the law's wound command: a pulse
            floor = cfg.entry_floor * d * (u - self._bal)  # below that will not break it free (entry_floor)
            if floor > self._h[d]:
                self._h[d] = min(floor, cfg.max_kpa)
            self._ys.clear()
        return u

    def _entry_hold(self, u: float) -> float:
        """The command the entry holds first, `u` the law's this sample: within `entry_jump_kpa` of the law's
        command the sample before (0: `u`, the entry before).  The hold slews from there to the balance and the entry
        floor lifts the direction's height to it, both on the premise that the seal has held the load against it;
        this sample's command has not acted yet, so a jump in it is no such evidence (the envelope's lip seals
        #32 and #29 of the squares from the first sample: the cautious start ended with a 4.8-5.0 mm jump of the
        law's target, its response a +91 / -123 kPa step two samples later, the entry on that very sample, and the
        slew from it a 4-sample ~80 kPa pulse that threw the load 18.7-20.5 mm past: docs/control.md, "The entry's hold
        from a command that has acted")."""
        lim = self.config.entry_jump_kpa
        if not (lim > 0 and len(self._us) >= 2):
            return u
        u_prev = self._us[-2]
        held = min(max(u, u_prev - lim), u_prev + lim)
        self.entry_bounds += held != u
        return held

    def _fine(self, r: float) -> float:
        cfg = self.config
        # the hold moves to the balance at the slew
        gap = self._bal - self._hold
        self._hold = self._bal if abs(gap) <= cfg.slew_kpa else self._hold + math.copysign(cfg.slew_kpa, gap)
        if self._mode == PULSE:
            self._count += 1
            f = self._shape(self._count)
            if self._count >= pulse_length(self._width, cfg.ramp_samples, cfg.rise_samples):
                self._mode = SETTLE
                self._count = 0
                self._ys.clear()
            return self._hold + self._dir * self._h[self._dir] * f
        if self._mode == DONE and len(self._ys) == self._ys.maxlen and abs(r - self._mean_y()) > self._drift_tol():
            return math.nan  # drifted off: no seal holds it (an air bearing), the law takes over
        if self._mode == DONE:  # the seal holds the load still: the readings' noise, pooled (`_quiet`)
            self._count += 1
            if self._count % cfg.rest_samples == 0 and len(self._ys) == self._ys.maxlen:
                ym = self._mean_y()  # every rest_samples-th sample: windows apart, none the one that judged done
                for yi in self._ys:
                    self._noise_ss += (yi - ym) * (yi - ym)
                self._noise_n += 1
        if self._mode == SETTLE:
            self._count += 1
            if self._count > cfg.settle_max_samples:
                return math.nan  # never came to rest under the hold: the law takes over
            ys = self._ys
            if (
                self._dir != 0
                and not (self._obs[1] or self._obs[-1])  # a seal has stopped a pulse's slip before: a slip again
                and len(ys) >= 3
                and self._dir * (r - ys[-1]) < -cfg.free_pass_mm
                and self._dir * (ys[-1] - ys[-2]) > self._dir * (ys[-2] - ys[-3]) > cfg.free_pass_mm
            ):
                return math.nan  # the pulse threw the load past the target and it keeps going (a seal stops it)
        if self._mode == SETTLE and self._hold == self._bal and self._at_rest():
            ym = self._mean_y()
            if self._dir != 0:  # the last pulse's move adapts its direction's height
                self._adapt(self._dir, self._dir * (ym - self._y0), abs(self._e0))
                self._dir = 0
            e = r - ym
            quiet = abs(e) > cfg.band_mm and self._quiet(e)
            if abs(e) <= cfg.band_mm or quiet or self._stop(e):
                self._mode = DONE
                self._count = 0
                self.quiet_holds += quiet
                # drifting 2 band_mm from where it was done (|e| + 2 band_mm from the target): no seal holds it.  Not
                # 2 band_mm from the target: at 2-3 x the LVDT's noise a 4-reading mean scatters by ~0.015 mm, so a
                # load done 0.02-0.03 mm off read 0.06 mm off with the seal holding it still (the lip-seal sweep's
                # runs 49, 81, 174: the mode off for the run on that false free evidence)
                self._done_tol = abs(e) + 2.0 * cfg.band_mm
                self._done_e = abs(e)
            else:
                self._dir = 1 if e > 0 else -1
                self._h[self._dir] = self._height(self._dir, abs(e))
                self._width = self._far_width(self._dir, abs(e))
                self.wide_pulses += self._width != cfg.pulse_samples
                self._e0 = e
                self._y0 = ym
                self._mode = PULSE
                self._count = 1
                self.pulses += 1
                f = self._shape(1)
                if pulse_length(self._width, cfg.ramp_samples, cfg.rise_samples) == 1:
                    self._mode = SETTLE
                    self._count = 0
                    self._ys.clear()
                return self._hold + self._dir * self._h[self._dir] * f
        return self._hold

    def _shape(self, i: int) -> float:
        """The fraction of the height at the pulse's `i`-th sample (1 first; `pulse_shape`)."""
        return pulse_shape(i, self._width, self.config.ramp_samples, self.config.rise_samples)

    def _quiet(self, e: float) -> bool:
        """Inside the goal's band beyond the noise (`quiet_mm`, issue 22's ringing): |e| + `quiet_sigmas` x the
        standard deviation of the rest mean within `quiet_mm`, that deviation sigma / sqrt(`rest_samples`), sigma
        the readings' scatter about their means in windows of `rest_samples` readings apart while done
        (`QUIET_WINDOWS` of them at least; the seal holds the load still there, so their scatter is the LVDT's
        noise; not the windows judged at rest, which `rest_ptp_mm` selects for a low scatter: a 0.030 mm noise read
        0.020 mm on them).  Why: a hold 0.03-0.05 mm off is inside issue 22's 0.05 mm goal, and the pulses the law
        fires there (aiming at 0.02-0.03 mm, at the breakaway) mostly do not move or move by the noise (the nominal
        lip seal's +-15 mm holds: 0.031-0.049 mm read, moves of -0.002-0.021 mm), each a ~35 kPa kick to the
        regulators (docs/control.md, "A hold inside the goal's band")."""
        cfg = self.config
        if not (cfg.quiet_mm > 0 and self._noise_n >= QUIET_WINDOWS):
            return False
        return abs(e) + cfg.quiet_sigmas * self._rest_sd() <= cfg.quiet_mm

    def _rest_sd(self) -> float:
        """The rest mean's standard deviation (mm): sigma / sqrt(`rest_samples`), sigma the readings' scatter about
        their means in the done windows pooled so far (`_quiet`; at least one window)."""
        n = self.config.rest_samples
        return math.sqrt(self._noise_ss / (self._noise_n * (n - 1)) / n)

    def _drift_tol(self) -> float:
        """Done: the distance from the target (mm) beyond which the rest mean hands back (no seal holds it): |e|
        when done + the larger of 2 `band_mm` and `drift_sigmas` x the rest mean's standard deviation (pooled as
        `_quiet`'s, once `QUIET_WINDOWS` windows are).  Why: the test compares two rest means, each scattering by
        that deviation, on every sample of every hold, and done is judged on a mean that happened to read inside
        the band: at 2-3 x the LVDT's noise (sigma 0.02-0.03 mm, the mean's 0.010-0.015 mm) 2 `band_mm` (0.06 mm)
        is 3-4 deviations of the difference, crossed by the noise alone within a run (the lip-seal sweep's #81: done
        reading 0.025 mm off, the seal holding the load still 0.066 mm off, a mean read 0.088 mm off 0.77 s later and
        the mode off for the rest of the run; docs/control.md, "A noisy seal's done hold")."""
        cfg = self.config
        if not (cfg.drift_sigmas > 0 and self._noise_n >= QUIET_WINDOWS):
            return self._done_tol
        return max(self._done_tol, self._done_e + cfg.drift_sigmas * self._rest_sd())

    def _stop(self, e: float) -> bool:
        """Stop short of the band (issue 22's +-15 mm holds): |e| within `stop_mm` and the move the fit gives at
        the lowest height the law may fire that way (the least heights seen less `max_down_kpa`) larger than 2 |e|.
        A pulse that moves at all then lands farther off than the load is, and one that does not move is the
        chatter: on the nominal lip seal the pulses near the target stand at the breakaway, where the move rises
        from ~3 um to ~0.2 mm over ~0.75 N (~2.7 kPa) of peak force above Fs (docs/control.md, "Why the pulses
        back do not move, and the stop short of the band")."""
        cfg = self.config
        obs = self._obs[1 if e > 0 else -1]
        if not (abs(e) <= cfg.stop_mm and obs):
            return False
        hs, hm, lm, slope = log_move_fit(obs, cfg.slope_per_kpa)
        return lm + slope * (min(hs) - cfg.max_down_kpa - hm) > math.log(2.0 * abs(e))  # |e| > band_mm >= 0

    def _adapt(self, d: int, move: float, want: float) -> None:
        """The move `move` (mm, >0 towards the target) that the height in use for direction `d` made, aimed at a
        fraction of `want` (mm, the error it was fired at).  An unmoving pulse raises the height: x (1 + `grow`)
        until the direction has moved once, then by `step_kpa`; far off (`want` > 2 `max_move_mm`) and once the
        direction has moved `CLIMB_MOVES` times, by `climb` x the last raise when the last pulse that way did not
        move either (issue 22's lip-seal sweep: seals at 20-30 ms, x1.5-1.9 friction or 10-17 kPa off the kept hold
        need 60-100 kPa, and +1 kPa a pulse left 1-5 mm holds unfinished; the chambers low-pass a 2-sample pulse
        there to ~60 % of its height)."""
        cfg = self.config
        h = self._h[d]
        # a wide far pulse (`_far_width`) that crept less than WIDE_CREEP_FRACTION of its aim did not break the seal
        # free either: its moves are not remembered, so without this the fit's bound held its height for good (fresh
        # seeds' +-15 mm holds crept 0.04-0.13 / 0.26-0.28 mm a pulse at 36.9 / 39.1 kPa, aimed at ~2.4 mm, and ended
        # 4.5 / 3.0 mm short; docs/control.md, "A wide pulse that creeps")
        goal = min(cfg.aim * want, max(cfg.max_move_mm, cfg.far_aim * want))
        crept = self._width != cfg.pulse_samples and move < WIDE_CREEP_FRACTION * goal
        if move < cfg.detect_mm or crept:  # too low to break the seal free: higher next time
            self._nomove[d] = True
            obs = self._obs[d]
            if cfg.first_move_mm > 0 and not self._searched[d] and any(o[0] <= h for o in obs):
                # still searching: the seal has no pre-sliding (it moves at the breakaway or not at all), so a
                # "move" remembered at this height or lower was the LVDT's noise between two averages; forgotten,
                # the search goes on x (1 + grow) (docs/control.md, "The +-15 mm holds that fail")
                kept = [o for o in obs if o[0] > h]
                obs.clear()
                obs.extend(kept)
            if not obs:
                self._h[d] = min(h * (1.0 + cfg.grow), cfg.max_kpa)
                return
            # far from the target (beyond two of the largest moves aimed at) a pulse that breaks free still lands
            # short, so the raise grows x climb per unmoving pulse in a row (a search for the breakaway); near it
            # 1 kPa is the difference between no move and 0.1 mm, so it stays step_kpa.  Only once the direction
            # has moved CLIMB_MOVES times: before, its heights are still being learnt (the nominal lip seal's
            # unmoving streaks all come then), after, a streak means the breakaway rose above what was learnt
            far = want > 2.0 * cfg.max_move_mm and len(obs) >= CLIMB_MOVES
            rise = self._raise[d] * cfg.climb if self._raise[d] > 0.0 and far else cfg.step_kpa
            self._raise[d] = rise
            # a pulse back at a level this direction has not moved at: its heights were learnt at the other level,
            # where the chambers give another force per kPa and the seal another offset, and the pulses back there
            # stood 1.5-3 kPa under the breakaway, +1 kPa a pulse, when the hold ended (level_step_kpa)
            here = any(abs(o[2] - self._r) <= cfg.bracket_mm for o in obs)
            if cfg.level_step_kpa > 0 and self._searched[d] and not here:
                rise += cfg.level_step_kpa
                self.level_raises += 1
            self._h[d] = min(h + rise, cfg.max_kpa)
            return
        self._nomove[d] = False
        self._raise[d] = 0.0
        if move >= cfg.first_move_mm:
            self._searched[d] = True
        if self._width != cfg.pulse_samples:  # a wide far pulse's move: not of the memory's pulses (`_far_width`)
            return
        self._obs[d].append((h, math.log(move), self._r))

    def _height(self, d: int, want: float) -> float:
        """The height for a move of `aim` x `want` (mm) from this direction's recent moves: ln(move) fitted as a
        line of the height (least squares; one point: the default slope), bounded near the heights seen."""
        cfg = self.config
        obs = self._obs[d]
        h_last = self._h[d]
        if not obs:
            return h_last
        hs, hm, lm, slope = log_move_fit(obs, cfg.slope_per_kpa)
        goal = min(cfg.aim * want, max(cfg.max_move_mm, cfg.far_aim * want))
        h = hm + (math.log(goal) - lm) / slope
        # a far pulse (`far_up_kpa`): ln(move) is concave in the height, so the line fitted on nearer moves
        # under-reaches a far aim, and 3 kPa a pulse (+~0.5 mm at the far moves' ~0.17 mm/kPa) left +-15 mm's 4.4 mm
        # landings 0.5-3.8 mm off at the hold's end
        far = cfg.far_up_kpa > 0 and want > cfg.far_up_mm and all(o[1] < math.log(goal) for o in obs)
        h = min(
            max(h, min(hs) - cfg.max_down_kpa),
            max(hs) + (max(cfg.max_up_kpa, cfg.far_up_kpa) if far else cfg.max_up_kpa),
        )
        if cfg.bracket_mm > 0:
            h = self._bracket(d, h, want, goal)
        if self._nomove[d]:  # the last one did not move: at least a step above it
            h = max(h, h_last + cfg.step_kpa)
        return min(max(h, 0.0), cfg.max_kpa)

    def _bracket(self, d: int, h: float, want: float, goal: float) -> float:
        """The height `h` capped by this hold's moves (`bracket_mm`; docs/control.md, "The height bracket"): when a
        move that direction, fired at a target within `bracket_mm` of this one, was at least the error `want` (mm)
        at a height at or below `h`, the fit's pulse would pass the target, so `h` is capped at the secant in
        ln(move) between the lowest such height that moved at least the aim `goal` (mm) and the highest lower one
        that moved less (the lowest such height when none moved less).

        Why: the seal's move is monotone in the pulse's excess force over the breakaway (one curve: docs/control.md,
        "Why the pulses back do not move"), and ln(move) is concave in the height, so a line fitted over the whole
        memory lies below the curve inside its span and a pulse aimed there lands past the target.  Only this hold
        level's moves: the force per kPa and the hold's force offset differ between the levels, and a memory mixing
        them is not monotone (the lip-seal sweep's run 198 cycled 0.5 mm on such a bracket)."""
        here = [(o[0], o[1]) for o in self._obs[d] if abs(o[2] - self._r) <= self.config.bracket_mm]
        lw = math.log(want)
        if not any(hi <= h and li >= lw for hi, li in here):
            return h
        lg = math.log(goal)
        h_hi, l_hi = math.inf, 0.0  # the lowest height that moved at least the aim (the first of equal ones)
        for hi, li in here:
            if li >= lg and hi < h_hi:
                h_hi, l_hi = hi, li
        h_lo, l_lo = -math.inf, 0.0  # the highest lower one that moved less
        for hi, li in here:
            if li < lg and hi < h_hi and hi > h_lo:
                h_lo, l_lo = hi, li
        cap = h_hi if h_lo == -math.inf else h_lo + (lg - l_lo) * (h_hi - h_lo) / (l_hi - l_lo)
        if cap < h:
            self.brackets += 1
        return min(h, cap)

    def _far_width(self, d: int, want: float) -> int:
        """The samples at full height of the next pulse that way for an error `want` (mm): `pulse_samples`, and
        `far_wide_samples` more when `want` > `far_wide_mm` and the aim exceeds every move of this hold level (fired
        within `bracket_mm` of the target; at least one).  Its move is not remembered (the memory and its fit are
        of `pulse_samples` pulses); one that moves less than `WIDE_CREEP_FRACTION` of its aim raises the height as an
        unmoving pulse does (`_adapt`).

        Why: a short pulse's move saturates with its height (the regulators lag the command, so the chamber force is
        above the seal's Coulomb level for about the pulse's length however high it is: the nominal lip seal's
        first ±15 mm holds moved 0.73-0.85 mm per 2-sample pulse at 42.5-43.7 kPa, and six of them did not finish
        a 4.4 mm landing), while a sample more at full height keeps the force above Coulomb longer (2.5 mm at 42.5
        kPa).  Beyond `far_wide_mm` (3) such a move stays short of the target (docs/control.md, "The far pulses'
        width")."""
        cfg = self.config
        if cfg.far_wide_samples == 0 or not want > cfg.far_wide_mm:
            return cfg.pulse_samples
        goal = min(cfg.aim * want, max(cfg.max_move_mm, cfg.far_aim * want))
        here = [o[1] for o in self._obs[d] if abs(o[2] - self._r) <= cfg.bracket_mm]
        if here and all(lm < math.log(goal) for lm in here):
            return cfg.pulse_samples + cfg.far_wide_samples
        return cfg.pulse_samples
