/*
 * pt_loop.h -- a whole simulated closed-loop run in C (issue 27): the twin (pt_rig.h), a controller (the C core's
 * self-tuner, proportional control, fixed pole placement), the valve map (eqs. 1-3) and the sensors, for n samples
 * into caller-provided arrays.
 *
 * The reference is pneutune.simulation.run_closed_loop, i.e. pneutune.loop.Runner on a TwinBackend with a FakeClock
 * and no supervisor; this file mirrors what that loop does each sample, in its order:
 *
 *   read (the reading the last step left) -> truth logged -> [first sample: the STR's bumpless start]
 *   -> [STR, an approach: the estimator held, or the balance restarted at the slide's end] -> reference (given,
 *   already evaluated) -> [STR: the reference ahead] -> controller step -> clip to the
 *   valve span -> valve map -> the pair computed delay_samples samples ago (the first pair until then) held for
 *   one sample_time_s -> the reading at its end (noise given).
 *
 * An unsupervised run has no soft limits and no lift-off ramp (Unsupervised: the reference is used as given, the
 * start is never skipped); a NaN command is clipped to the bottom of the span, as ValveMap.clip does.
 *
 * An approach (run_closed_loop's approach_mm_s: the runtime's slide from where the load stands to the run's start,
 * pneutune.loop.Runner's approach) is planned by the caller with the Python loop's own rule
 * (pneutune.loop.approach): the slide is in the reference given, and io->approach flags each sample
 * (PT_LOOP_APPROACH_*). On the self-tuner a GAP sample calls pt_str_gap before its step, and an END sample calls
 * pt_str_end_approach with the mean chamber pressures over the slide's second half, read back from this run's trace
 * (its finite rows, summed in order), the direction and that direction's approach_friction_kpa. P and PP have
 * neither: for them only the reference slides, as in Python.
 *
 * The reference, the reference ahead and the sensor noise are inputs: the caller evaluates the reference (any of
 * pneutune.reference's specs) and draws the noise from the Python twin's own generator, so a run here and a run of
 * the Python loop with the same seed are the same run (tests/embedded/test_c_loop.py holds them bit for bit).
 *
 * Rules as pt_rig.h: C99, no allocation, no globals, no I/O; double only (the twin is a simulation model); every
 * struct owned by the caller; errors are values.
 */
#ifndef PT_LOOP_H
#define PT_LOOP_H

#include <stddef.h>
#include <stdint.h>

#include "pneutune.h"
#include "pt_rig.h"

#ifdef __cplusplus
extern "C" {
#endif

#ifdef PT_REAL_FLOAT
#error "pt_loop.h is double only (the twin is double); build it without -DPT_REAL_FLOAT"
#endif

/** The controllers the loop runs. */
typedef enum pt_loop_kind {
    PT_LOOP_STR = 0, /**< the C core's self-tuner (pt_str_*): pneutune.embedded.CSelfTuningController */
    PT_LOOP_P = 1,   /**< u' = sat(kp (r - y) + Bp): pneutune.control.ProportionalController (Fig. 4) */
    PT_LOOP_PP = 2   /**< fixed pole placement F u = G (r - y): pneutune.control.PolePlacementController (Fig. 6) */
} pt_loop_kind;

/** Longest F, G and Ao of the pole-placement law (coefficients). */
#define PT_LOOP_PP_MAX 16

/** Columns of the trace, in pneutune.simulation.TRACE_COLUMNS' order. */
enum {
    PT_LOOP_TIME = 0,        /**< time_s: s since the run's first sample */
    PT_LOOP_REFERENCE = 1,   /**< reference_mm */
    PT_LOOP_POSITION = 2,    /**< position_mm (measured) */
    PT_LOOP_P1 = 3,          /**< p1_kpa (measured) */
    PT_LOOP_P2 = 4,          /**< p2_kpa (measured) */
    PT_LOOP_FORCE = 5,       /**< force_n (measured) */
    PT_LOOP_U_PRIME = 6,     /**< u_prime_kpa: the command applied (clipped) */
    PT_LOOP_U1 = 7,          /**< u1_volts */
    PT_LOOP_U2 = 8,          /**< u2_volts */
    PT_LOOP_TRUE_POSITION = 9,  /**< true_position_mm at the read */
    PT_LOOP_TRUE_VELOCITY = 10, /**< true_velocity_mm_s */
    PT_LOOP_TRUE_FRICTION = 11, /**< true_friction_n */
    PT_LOOP_A1 = 12,         /**< a1 (STR; NaN otherwise) */
    PT_LOOP_B2 = 13,         /**< b2 (STR; NaN otherwise) */
    PT_LOOP_BALANCE = 14,    /**< balance_kpa (STR; NaN otherwise) */
    PT_LOOP_REJECTED = 15,   /**< rejected_designs (STR, cumulative; NaN otherwise) */
    PT_LOOP_NCOL = 16
};

/** A sensor reading (Measurement's fields but the time): engineering values and the ADC's voltages. */
enum {
    PT_LOOP_R_POSITION = 0, PT_LOOP_R_P1 = 1, PT_LOOP_R_P2 = 2, PT_LOOP_R_FORCE = 3,
    PT_LOOP_R_POSITION_V = 4, PT_LOOP_R_P1_V = 5, PT_LOOP_R_P2_V = 6, PT_LOOP_R_FORCE_V = 7,
    PT_LOOP_NREADING = 8
};

/** An approach's flags, one byte per sample (pt_loop_io.approach; pneutune.loop.approach.ApproachStep). */
enum {
    PT_LOOP_APPROACH_SLIDE = 1,    /**< the sample is on the slide: its reading counts towards the held balance */
    PT_LOOP_APPROACH_GAP = 2,      /**< STR: the estimator held this sample (pt_str_gap before the step) */
    PT_LOOP_APPROACH_END_UP = 4,   /**< STR: the slide (upwards) ends here: pt_str_end_approach, direction +1 */
    PT_LOOP_APPROACH_END_DOWN = 8  /**< STR: the slide (downwards) ends here: pt_str_end_approach, direction -1 */
};

/** Pole placement's law with F monic (PolePlacementController's _f, _g, _ao): fixed for a run. */
typedef struct pt_loop_pp {
    double f[PT_LOOP_PP_MAX];  /**< F / F[0], ascending powers of z^-1; length n_f */
    double g[PT_LOOP_PP_MAX];  /**< G / F[0] (kPa per mm); length n_g */
    double ao[PT_LOOP_PP_MAX]; /**< observer polynomial Ao (monic); length n_ao */
    uint32_t n_f, n_g, n_ao;   /**< 1..PT_LOOP_PP_MAX each */
    int anti_windup;           /**< 1: Ao v = G e + (Ao - F) u_a; 0: F v = G e */
} pt_loop_pp;

/** Pole placement's memory (PolePlacementController._e, _ua, _v), newest first: kept between runs. */
typedef struct pt_loop_pp_state {
    double e[PT_LOOP_PP_MAX];  /**< e(t-1), e(t-2), ... (mm); length n_g (the oldest drops out at the next step) */
    double ua[PT_LOOP_PP_MAX]; /**< u_a(t-1), ...: applied commands without the balance (kPa); length m */
    double v[PT_LOOP_PP_MAX];  /**< v(t-1), ...: law outputs before saturation (kPa); length m */
} pt_loop_pp_state;

/** One run's fixed setting: the twin, its sensors, the valve map, the transport delay and the controller. */
typedef struct pt_loop_config {
    pt_rig_params rig;          /**< the twin's parameters (RigParams.packed()) */
    double sample_time_s;       /**< Ts (s), > 0 */
    uint32_t substeps;          /**< RK4 sub-steps per sample, >= 1 */
    double p_top_kpa;           /**< highest regulator set-point: min(880 kPa, supply) (Rig._p_top_kpa) */
    pt_rig_channel channel[3];  /**< LVDT, pressure (both chambers), force cell (pt_rig_channel_init 0, 1, 2) */
    double noise_sd[4];         /**< sensor noise: position (mm), p1, p2 (kPa), force (N); >= 0 */
    double mass_kg;             /**< the load's mass (kg): the force cell reads mass (g + a) */
    pt_valve_params valve;      /**< eqs. (1)-(3): clip and the two regulator voltages */
    uint32_t delay_samples;     /**< transport delay of the actuation (samples) */
    pt_loop_kind kind;          /**< which controller */
    /* PT_LOOP_STR */
    uint32_t preview_samples;   /**< the self-tuner's preview (0: none; else it reads reference_ahead_mm) */
    int bumpless_start;         /**< 1: pt_str_start with the first reading (SelfTuningConfig.bumpless_start) */
    /* PT_LOOP_P and PT_LOOP_PP */
    double kp;                  /**< P: gain (kPa per mm) */
    double balance_kpa;         /**< P, PP: the balance Bp added (eq. 3) */
    double u_min_kpa, u_max_kpa; /**< P, PP: the controller's own command limits (kPa) */
    pt_loop_pp pp;              /**< PP: the law */
    int preview_full;           /**< STR, issue 22: 1: reference_ahead_mm holds the whole preview, n x
                                     preview_samples (slow tracking by pulses reads it all; pt_str_step_preview_n) */
    double approach_friction_kpa[2]; /**< STR with io->approach: the sliding friction up, down (kPa of u',
                                          magnitudes) pt_str_end_approach is told at an END sample */
} pt_loop_config;

/** What changes during a run and is kept for the next one: the twin, its time, the last reading, the controller. */
typedef struct pt_loop_state {
    pt_rig_state twin;                /**< the twin's state */
    uint64_t k;                       /**< samples since the twin's reset (its time is k Ts) */
    double reading[PT_LOOP_NREADING]; /**< the last reading (from the reset or the last step) */
    const pt_str_params *str_params;  /**< STR: the self-tuner's parameters (pt_str_init) */
    pt_str *str;                      /**< STR: its state */
    pt_loop_pp_state pp;              /**< PP: the law's memory */
    pt_rig_work work;                 /**< RK4 scratch (not state) */
} pt_loop_state;

/** The run's inputs and outputs, every array of length n (noise n x 4, trace n x PT_LOOP_NCOL), caller-owned. */
typedef struct pt_loop_io {
    const double *reference_mm;       /**< r at each sample (mm), as the loop gives it to the controller */
    const double *reference_ahead_mm; /**< STR with preview: the reference preview_samples samples ahead of each
                                           sample (mm); with preview_full, row-major n x preview_samples, row k
                                           the reference 1 .. preview_samples samples ahead of sample k; may be
                                           NULL otherwise */
    const double *noise;              /**< standard normal draws, row-major n x 4 (position, p1, p2, force): row k
                                           makes the reading at the end of sample k */
    double *trace;                    /**< column-major n x PT_LOOP_NCOL: column c at trace + c n */
    const uint8_t *approach;          /**< an approach's PT_LOOP_APPROACH_* flags, one per sample, the slide's
                                           samples within this run; NULL: no approach */
} pt_loop_io;

/**
 * Run n samples from state s. On PT_OK all n rows are written; s holds the state after the last sample. PT_ERR_ARG
 * for a NULL pointer, a bad setting (sample_time_s <= 0, substeps 0, a PP length outside 1..PT_LOOP_PP_MAX, an STR
 * without its pointers, a preview without reference_ahead_mm), before any sample; or, at sample *done, a non-finite
 * reference or position the controller refuses (the rows before it written, s after them). *done (may be NULL):
 * samples completed.
 */
pt_status pt_loop_run(const pt_loop_config *cfg, pt_loop_state *s, const pt_loop_io *io, size_t n, size_t *done);

#ifdef __cplusplus
}
#endif

#endif /* PT_LOOP_H */
