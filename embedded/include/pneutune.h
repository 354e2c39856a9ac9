/*
 * pneutune.h -- C99 core of pneutune: self-tuning control of a pneumatic servo actuator.
 *
 * Richardson, Plummer & Brown, "Self-Tuning Control of a Low-Friction Pneumatic Actuator Under the
 * Influence of Gravity" (IEEE TCST): valve mapping eqs. (1)-(3), plant (7), regressor (13), parameters
 * (14), balance d = -b2 Bp (12), redesign by the Diophantine equation (15) every sample.
 *
 * The Python package pneutune.control is the reference: vectors generated from it are replayed by
 * embedded/tests, and a lockstep test runs both for 1e4 samples (embedded/README.md).
 *
 * Rules of this core (embedded/README.md):
 *  - C99, no dynamic allocation, no globals (only const data), only <math.h>, <string.h>,
 *    <stddef.h>, <stdint.h>; `make -C embedded check` audits the object file for this;
 *  - every struct is owned by the caller; functions take a pointer to it;
 *  - errors are values (pt_status); no function aborts, prints or exits;
 *  - pt_real is double, or float when compiled with -DPT_REAL_FLOAT (both builds are tested). The float
 *    build's functions carry the suffix _f32 in the object file (the macros below rename them), so a
 *    caller compiled for one precision and linked against the other fails to link;
 *  - every function checks its pointers: NULL is PT_ERR_ARG (PT_TRIP_ARG for the supervisor checks,
 *    0 or NaN where a value is returned) and nothing is written. On any error, outputs and state
 *    are untouched.
 *
 * Units in names: _mm millimetres, _kpa kPa gauge, _v volts, _s seconds. Polynomials in z^-1 are
 * arrays in ascending powers (p[0] is the z^0 coefficient); B carries its delay as leading zeros.
 */
#ifndef PNEUTUNE_H
#define PNEUTUNE_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* ---------------------------------------------------------------------------------------------- */
/* Version and precision                                                                          */
/* ---------------------------------------------------------------------------------------------- */

/** The version of this header (semantic versioning; equal to the Python package pneutune's version). */
#define PT_VERSION_MAJOR 0
#define PT_VERSION_MINOR 2
#define PT_VERSION_PATCH 0
/** One number for comparisons: major * 10000 + minor * 100 + patch (0.2.0 -> 200). */
#define PT_VERSION_NUMBER (PT_VERSION_MAJOR * 10000L + PT_VERSION_MINOR * 100L + PT_VERSION_PATCH)

/* The precision guard: in the float build every function of this header is renamed name_f32 (the
   double build keeps the plain names). A caller compiled for one precision and linked against the other
   fails to link ("undefined reference to pt_str_init_f32") instead of passing floats where doubles are
   read; both builds can also be linked into one program. `make -C embedded check` tests both failures. */
#ifdef PT_REAL_FLOAT
#define PT_PRECISION "float"
#define pt_version pt_version_f32
#define pt_status_name pt_status_name_f32
#define pt_regulator_vy1100 pt_regulator_vy1100_f32
#define pt_valve_map_init pt_valve_map_init_f32
#define pt_valve_clip pt_valve_clip_f32
#define pt_valve_map pt_valve_map_f32
#define pt_diophantine_solve pt_diophantine_solve_f32
#define pt_sylvester_conditioning pt_sylvester_conditioning_f32
#define pt_is_schur_stable pt_is_schur_stable_f32
#define pt_rls_default_options pt_rls_default_options_f32
#define pt_rls_init pt_rls_init_f32
#define pt_rls_reset pt_rls_reset_f32
#define pt_rls_update pt_rls_update_f32
#define pt_rls_theta pt_rls_theta_f32
#define pt_rls_covariance pt_rls_covariance_f32
#define pt_rls_read pt_rls_read_f32
#define pt_str_reason_name pt_str_reason_name_f32
#define pt_str_default_config pt_str_default_config_f32
#define pt_str_paper_config pt_str_paper_config_f32
#define pt_str_seal_config pt_str_seal_config_f32
#define pt_poly_pole_pair pt_poly_pole_pair_f32
#define pt_str_init pt_str_init_f32
#define pt_str_reset pt_str_reset_f32
#define pt_str_step pt_str_step_f32
#define pt_str_gap pt_str_gap_f32
#define pt_str_start pt_str_start_f32
#define pt_str_end_approach pt_str_end_approach_f32
#define pt_str_step_preview pt_str_step_preview_f32
#define pt_held_balance_kpa pt_held_balance_kpa_f32
#define pt_str_estimate pt_str_estimate_f32
#define pt_str_rls pt_str_rls_f32
#define pt_str_t_poly pt_str_t_poly_f32
#define pt_friction_reset pt_friction_reset_f32
#define pt_friction_step pt_friction_step_f32
#define pt_fine_default_params pt_fine_default_params_f32
#define pt_fine_check pt_fine_check_f32
#define pt_fine_reset pt_fine_reset_f32
#define pt_fine_gap pt_fine_gap_f32
#define pt_fine_step pt_fine_step_f32
#define pt_str_law pt_str_law_f32
#define pt_str_fill pt_str_fill_f32
#define pt_observer_reset pt_observer_reset_f32
#define pt_observer_observe pt_observer_observe_f32
#define pt_observer_apply pt_observer_apply_f32
#define pt_observer_ready pt_observer_ready_f32
#define pt_str_observe pt_str_observe_f32
#define pt_str_observer_apply pt_str_observer_apply_f32
#define pt_transducer_volts_valid pt_transducer_volts_valid_f32
#define pt_transducer_from_volts pt_transducer_from_volts_f32
#define pt_trip_name pt_trip_name_f32
#define pt_supervisor_config_default pt_supervisor_config_default_f32
#define pt_supervisor_reset pt_supervisor_reset_f32
#define pt_supervisor_io_start pt_supervisor_io_start_f32
#define pt_supervisor_io_ok pt_supervisor_io_ok_f32
#define pt_supervisor_io_failed pt_supervisor_io_failed_f32
#define pt_supervisor_check_measurement pt_supervisor_check_measurement_f32
#define pt_supervisor_check_estimate pt_supervisor_check_estimate_f32
#define pt_pulse_default_params pt_pulse_default_params_f32
#define pt_pulse_check pt_pulse_check_f32
#define pt_pulse_reset pt_pulse_reset_f32
#define pt_pulse_gap pt_pulse_gap_f32
#define pt_pulse_hold pt_pulse_hold_f32
#define pt_pulse_record pt_pulse_record_f32
#define pt_str_preview pt_str_preview_f32
#define pt_str_step_preview_n pt_str_step_preview_n_f32
#else
#define PT_PRECISION "double"
#endif

/** PT_VERSION_NUMBER of the compiled library: compare it with the header's to catch a stale build
    (pt_version_f32 in the float build). */
long pt_version(void);

/* ---------------------------------------------------------------------------------------------- */
/* Scalar type                                                                                    */
/* ---------------------------------------------------------------------------------------------- */

#ifdef PT_REAL_FLOAT
typedef float pt_real;
/** A floating literal of pt_real's type: PT_R(0.5) is 0.5f in the float build (avoids promotion). */
#define PT_R(x) x##f
#else
typedef double pt_real;
#define PT_R(x) x
#endif

/** Status of every fallible call. Zero is success; errors are negative. */
typedef enum pt_status {
    PT_OK = 0,             /**< done */
    PT_ERR_ARG = -1,       /**< a NULL pointer, a size out of range, a non-finite input or a value
                                outside the limits the function states. Outputs are left untouched. */
    PT_ERR_SINGULAR = -2,  /**< Diophantine: A and B share a (near-)common factor; the Sylvester
                                matrix is singular or ill-conditioned. Outputs are left untouched. */
    PT_ERR_DEGREE = -3,    /**< Diophantine: Am has a higher degree than deg A + deg B - 1, or a
                                polynomial exceeds PT_DIO_MAX_DEG; STR: too many poles */
    PT_ERR_DESIGN = -4     /**< STR init: the initial estimates give a design the guards reject */
} pt_status;

/** A short constant English name of a status ("PT_OK", ...), for logs. Never NULL. */
const char *pt_status_name(pt_status s);

/* ---------------------------------------------------------------------------------------------- */
/* Valve mapping, eqs. (1)-(3)                                                                    */
/* ---------------------------------------------------------------------------------------------- */

/** Set-point map of one electro-pneumatic regulator (SMC VY1100, Table I: 1-5 V <-> 0-880 kPa). */
typedef struct pt_regulator {
    pt_real v_min_v;    /**< command at zero set-point (V); VY1100: 1.0 */
    pt_real v_max_v;    /**< command at full set-point (V); VY1100: 5.0 */
    pt_real p_max_kpa;  /**< full-scale set-point (kPa gauge); VY1100: 880.0 */
} pt_regulator;

/** Pass as supply_kpa to pt_valve_map_init when only the regulator span limits the command. */
#define PT_NO_SUPPLY PT_R(0.0)

/**
 * Eqs. (1)-(3): one differential command u' (kPa, balance included) drives two regulators,
 * u1 = Peq + u'/2 (1), u2 = rod_gain * (Peq - u'/2) (2). Mirrors pneutune.control.ValveMap.
 * Filled by pt_valve_map_init; treat as read-only afterwards.
 */
typedef struct pt_valve_params {
    pt_real p_eq_kpa;      /**< equilibrium pressure Peq (kPa gauge), eqs. (1)-(2) */
    pt_real rod_gain;      /**< gain on the rod-side set-point (the paper's 1.1 = A1/A2), dimensionless */
    pt_real p_top_kpa;     /**< highest deliverable set-point (kPa gauge): min(regulator top, supply) */
    pt_real u_min_kpa;     /**< lowest deliverable u' (kPa): u1 reaches 0 or the rod side its top */
    pt_real u_max_kpa;     /**< highest deliverable u' (kPa): the rod side reaches 0 or u1 its top */
    pt_regulator regulator; /**< set-point map of each regulator (both identical, as the paper assumes) */
} pt_valve_params;

/** The SMC VY1100 of Table I: 1-5 V, 0-880 kPa. */
pt_regulator pt_regulator_vy1100(void);

/**
 * Fill *vm. p_eq_kpa and rod_gain must be finite and > 0; supply_kpa finite and > 0, or PT_NO_SUPPLY;
 * regulator NULL means the VY1100 (else v_max_v > v_min_v and p_max_kpa > 0); p_eq_kpa must lie below
 * the top set-point min(p_max_kpa, supply_kpa). PT_ERR_ARG otherwise (*vm untouched).
 */
pt_status pt_valve_map_init(pt_valve_params *vm, pt_real p_eq_kpa, pt_real rod_gain, pt_real supply_kpa,
                            const pt_regulator *regulator);

/** The command actually delivered (kPa): u' clipped to [u_min_kpa, u_max_kpa] (NaN -> u_min_kpa, as Python).
    NaN when vm is NULL. */
pt_real pt_valve_clip(const pt_valve_params *vm, pt_real u_prime_kpa);

/**
 * Eqs. (1)-(2): the two regulator voltages (V) for u' (kPa), after clipping to the valve span and
 * to each regulator's 1-5 V span. PT_ERR_ARG (outputs untouched) when u' is not finite.
 */
pt_status pt_valve_map(const pt_valve_params *vm, pt_real u_prime_kpa, pt_real *u1_v, pt_real *u2_v);

/* ---------------------------------------------------------------------------------------------- */
/* Diophantine equation (15): F A + G B = Am                                                     */
/* ---------------------------------------------------------------------------------------------- */

#ifndef PT_DIO_MAX_DEG
/** Largest degree of A and of B (delay included) pt_diophantine_solve accepts; override with -D. */
#define PT_DIO_MAX_DEG 8
#endif
/** Largest size of the Sylvester matrix: deg A + deg B. */
#define PT_DIO_MAX_N (2 * PT_DIO_MAX_DEG)
/** Default largest conditioning measure before A and B count as sharing a factor (polynomials.MAX_CONDITION). */
#define PT_DIO_MAX_CONDITION PT_R(1e10)

/**
 * The minimal-degree solution of F A + G B = Am (15) through the Sylvester matrix, mirroring
 * pneutune.control.solve_diophantine: deg F = deg B - 1, deg G = deg A - 1; Am of lower degree than
 * deg A + deg B - 1 is padded with zeros (observer poles at the origin).
 *
 * a[n_a], b[n_b], am[n_am]: coefficient arrays (ascending powers of z^-1), n_x = degree + 1 (the
 * lengths of A and B fix their degrees, as in Python; Am's trailing zeros are dropped, being poles at
 * the origin anyway). f[n_b - 1], g[n_a - 1]: the solution.
 * max_condition: largest accepted conditioning measure kappa (pt_sylvester_conditioning), normally
 * PT_DIO_MAX_CONDITION. cond_out (may be NULL): kappa, written also on PT_ERR_SINGULAR.
 * Returns PT_OK; PT_ERR_ARG (NULL, non-finite, a zero polynomial, a[0] == 0, deg A or deg B < 1,
 * max_condition <= 0); PT_ERR_DEGREE (deg Am > deg A + deg B - 1, or a degree above PT_DIO_MAX_DEG);
 * PT_ERR_SINGULAR (kappa > max_condition: A and B share a near-common factor). f and g are written
 * only on PT_OK. Stack: about (PT_DIO_MAX_N + 3) * PT_DIO_MAX_N pt_reals.
 */
pt_status pt_diophantine_solve(const pt_real *a, size_t n_a, const pt_real *b, size_t n_b,
                               const pt_real *am, size_t n_am, pt_real max_condition, pt_real *f, pt_real *g,
                               pt_real *cond_out);

/** The conditioning measure kappa = ||S~||_1 ||S~^-1||_1 of the Sylvester matrix S~ of A/||A||_1 and
    B/||B||_1 (pneutune.control.polynomials.conditioning); +inf when singular. Same argument rules. */
pt_real pt_sylvester_conditioning(const pt_real *a, size_t n_a, const pt_real *b, size_t n_b);

/** Schur-Cohn-Jury step-down test (pneutune.control.polynomials.is_schur_stable): 1 when every root of
    c[0] z^m + ... + c[m] (m = n - 1) lies strictly inside |z| < radius, else 0 (also for bad input). */
int pt_is_schur_stable(const pt_real *c, size_t n, pt_real radius);

/* ---------------------------------------------------------------------------------------------- */
/* Recursive least squares with safeguards: mirrors pneutune.control.RecursiveLeastSquares        */
/* ---------------------------------------------------------------------------------------------- */

#ifndef PT_RLS_MAX_N
/** Largest number of parameters a pt_rls holds (the STR uses 3); override with -DPT_RLS_MAX_N=... */
#define PT_RLS_MAX_N 4
#endif

/** Pass as max_trace for the default bound trace(P~) <= n (RecursiveLeastSquares(max_trace=None)). */
#define PT_RLS_TRACE_N PT_R(0.0)

/**
 * Options of the RLS safeguards (RecursiveLeastSquares keyword arguments); pt_rls_default_options()
 * gives Python's defaults. The estimator runs in normalised coordinates phi~ = s phi,
 * theta~ = theta / s, P~ = P / (s s^T) with s = sqrt(diag(covariance0)), so P~0 has a unit diagonal
 * and one trace bound fits parameters of any units.
 */
typedef struct pt_rls_options {
    int directional;          /**< 1: directional forgetting (Kulhavy 1987), default; 0: textbook
                                   exponential forgetting P <- (P - K (P phi)^T) / lambda */
    pt_real max_trace;        /**< bound on trace(P~): PT_RLS_TRACE_N (= n, default), a value > 0, or
                                   +inf to disable (dimensionless) */
    pt_real dead_zone;        /**< skip updates whose |prediction error| <= dead_zone (target units);
                                   0 disables (default) */
    const pt_real *lower;     /**< projection bounds on theta (physical units), length n, -inf for a free
                                   parameter; NULL with upper NULL: no projection (default) */
    const pt_real *upper;     /**< upper projection bounds (physical units), length n; +inf: free */
    int reset_on_indefinite;  /**< 1 (default): reset P~ to P~0 when the LDL^T check fails */
    pt_real pd_tol;           /**< an LDL^T pivot <= pd_tol * trace(P~) means not positive definite;
                                   default 1e-13 (dimensionless) */
} pt_rls_options;

/** The RLS's parameters: fixed by pt_rls_init, read-only afterwards. */
typedef struct pt_rls_params {
    uint32_t n;                 /**< number of parameters, 1..PT_RLS_MAX_N */
    pt_real lambda;             /**< forgetting factor, 0 < lambda <= 1 */
    int directional;            /**< 1: directional forgetting; 0: exponential */
    pt_real max_trace;          /**< bound on trace(P~) (+inf: none) */
    pt_real dead_zone;          /**< dead zone on |e| (target units; 0: none) */
    int project;                /**< 1: clip theta~ into [lo, hi] after each update */
    pt_real pd_tol;             /**< relative LDL^T pivot tolerance */
    int reset_on_indefinite;    /**< 1: covariance resetting when positive definiteness is lost */
    pt_real s[PT_RLS_MAX_N];    /**< normalisation sqrt(diag(covariance0)) (units of theta), length n */
    pt_real lo[PT_RLS_MAX_N];   /**< lower bound on theta~ = theta / s (-inf: none), length n */
    pt_real hi[PT_RLS_MAX_N];   /**< upper bound on theta~ (+inf: none), length n */
    pt_real theta0[PT_RLS_MAX_N]; /**< initial theta~ (normalised), length n */
    pt_real p0[PT_RLS_MAX_N][PT_RLS_MAX_N]; /**< initial P~ (normalised, unit diagonal), n x n */
} pt_rls_params;

/** The RLS's state after each update (filterpy style: everything readable). */
typedef struct pt_rls {
    pt_real theta[PT_RLS_MAX_N];  /**< normalised estimate theta~ = theta / s, length n
                                       (physical: pt_rls_theta) */
    pt_real p[PT_RLS_MAX_N][PT_RLS_MAX_N]; /**< normalised covariance P~ = P / (s s^T), n x n, symmetric */
    pt_real gain[PT_RLS_MAX_N];   /**< normalised gain K~ of the last update (theta~ += K~ e); 0 if skipped */
    pt_real error;                /**< a-priori prediction error e of the last update (target units); NaN before */
    pt_real prediction;           /**< phi^T theta before the last update (target units); NaN before */
    uint32_t n_updates;           /**< updates applied since reset */
    uint32_t n_skipped;           /**< updates skipped by the dead zone since reset */
    uint32_t n_resets;            /**< covariance resets (positive definiteness lost) since reset */
    uint32_t n_trace_clamps;      /**< times the trace bound scaled P~ down since reset */
    int updated;                  /**< 1 when the last call changed theta and P (0: skipped) */
} pt_rls;

/** Python's defaults: directional, trace <= n, no dead zone, no projection, resetting on, pd_tol 1e-13. */
pt_rls_options pt_rls_default_options(void);

/**
 * RecursiveLeastSquares(n, forgetting, theta0, covariance0, **options): fill *p and reset *s.
 * theta0: length n (physical units) or NULL for zeros; covariance0: n x n row-major, symmetric positive
 * definite (physical units); opt NULL: defaults. PT_ERR_ARG, with *p and *s untouched, when:
 *  - p, s or covariance0 is NULL, or n is outside 1..PT_RLS_MAX_N;
 *  - forgetting is outside (0, 1];
 *  - covariance0 has a non-finite entry, is asymmetric (|c_ij - c_ji| > 1e-12 |c_ji|) or is not
 *    positive definite (its Cholesky factorisation meets a pivot <= 0);
 *  - theta0 has a non-finite entry;
 *  - opt->max_trace <= 0 (other than PT_RLS_TRACE_N) or NaN; opt->dead_zone or opt->pd_tol < 0 or not
 *    finite; exactly one of opt->lower, opt->upper is NULL;
 *  - a bound is NaN, lower[i] > upper[i], or theta0[i] lies outside [lower[i], upper[i]].
 */
pt_status pt_rls_init(pt_rls_params *p, pt_rls *s, uint32_t n, pt_real forgetting, const pt_real *theta0,
                      const pt_real *covariance0, const pt_rls_options *opt);
/** Back to theta0 and covariance0; counters cleared; error and prediction NaN. PT_ERR_ARG for NULL. */
pt_status pt_rls_reset(const pt_rls_params *p, pt_rls *s);
/**
 * Fold in one observation target = phi^T theta + e (phi: length n, physical units). Writes the a-priori
 * error e to *error_out (may be NULL). PT_ERR_ARG (state untouched) when phi or target is not finite.
 * Algorithm: pneutune.control._kernels.rls_update, step for step (docs/control.md, "RLS update").
 */
pt_status pt_rls_update(const pt_rls_params *p, pt_rls *s, const pt_real *phi, pt_real target, pt_real *error_out);
/** theta in physical units (s * theta~), length n. PT_ERR_ARG for NULL. */
pt_status pt_rls_theta(const pt_rls_params *p, const pt_rls *s, pt_real *theta);
/** Covariance in physical units (s s^T * P~), n x n row-major. PT_ERR_ARG for NULL. */
pt_status pt_rls_covariance(const pt_rls_params *p, const pt_rls *s, pt_real *cov);

/** The estimator's state in physical units, named as RecursiveLeastSquares's attributes (pt_rls_read): what a
    caller reads instead of the normalised fields of pt_rls. */
typedef struct pt_rls_view {
    uint32_t n;                                     /**< number of parameters */
    pt_real theta[PT_RLS_MAX_N];                    /**< theta (pt_rls_theta), length n */
    pt_real covariance[PT_RLS_MAX_N * PT_RLS_MAX_N]; /**< P (pt_rls_covariance), n x n row-major */
    pt_real gain[PT_RLS_MAX_N];                     /**< gain K = s * K~ of the last update, length n */
    pt_real error;                                  /**< a-priori prediction error of the last update; NaN before */
    pt_real prediction;                             /**< phi^T theta before the last update; NaN before */
    uint32_t n_updates, n_skipped, n_resets, n_trace_clamps; /**< pt_rls's counters since reset */
    int updated;                                    /**< 1 when the last call changed theta and P */
} pt_rls_view;

/** The estimator's state (pt_rls_view) of p, s. PT_ERR_ARG for NULL (*out untouched). */
pt_status pt_rls_read(const pt_rls_params *p, const pt_rls *s, pt_rls_view *out);

/* ---------------------------------------------------------------------------------------------- */
/* Self-tuning controller: mirrors pneutune.control.SelfTuningController (Section III-C, Fig. 8)  */
/* ---------------------------------------------------------------------------------------------- */

/** Width of every polynomial and history row of the STR (_kernels.W): the largest Sylvester system is
    n = deg A' + deg B' = 3 + 5 = 8 (integral action, PT_MAX_DELAY samples of extra delay, nyquist_zero). */
#define PT_W 8
/** Largest extra transport delay d (samples) of the model B = b2 z^-(2+d) (_kernels.MAX_DELAY). */
#define PT_MAX_DELAY 2
/** Largest length of Am (degree + 1): the Sylvester size n = deg A' + deg B' <= PT_W. */
#define PT_STR_MAX_AM PT_W
/** Largest length of the observer polynomial Ao (a factor of Am, so at most n_am - 1). */
#define PT_STR_MAX_AO PT_W

/** Why the STR rejected a design (the last one is in pt_str.reason); _kernels.REASON_*. */
typedef enum pt_str_reason {
    PT_STR_OK = 0,          /**< accepted */
    PT_STR_GAIN = 1,        /**< b2 <= 0 or a1, b2 not finite */
    PT_STR_SINGULAR = 2,    /**< zero pivot in the elimination: singular Sylvester matrix */
    PT_STR_CONDITION = 3,   /**< conditioning measure kappa > max_condition */
    PT_STR_UNSTABLE_F = 4,  /**< a root of F' (F without the integrator) on or outside |z| = controller_radius */
    PT_STR_NONFINITE = 5,   /**< F or G not finite */
    PT_STR_FRAGILE = 6      /**< robust band: the closed loop is unstable for b2 x band_lo or b2 x band_hi */
} pt_str_reason;

/** A short constant description of a rejection reason (the Python _kernels.REASONS strings). Never NULL. */
const char *pt_str_reason_name(pt_str_reason r);

/* ---- Friction compensation (issue 22; pneutune.control.friction_comp, statement for statement) --------------
 * A per-direction Coulomb feed-forward added to the self-tuner's command: c = +c_up while the law drives up,
 * -c_down while it drives down (the direction the target moves in; with the target at rest, towards it once the
 * load rests outside a band), moved towards by at most slew per sample; both levels adapt on line from the law's
 * own output while the load moves; optionally (ramp > 0) a breakaway ramp while the load is stuck off target.
 * Opt-in (lead, track_gain): the direction from the moving target's velocity extrapolated by lead samples, and
 * the levels x track_gain while the target has moved PT_FRICTION_TRACKING_SAMPLES samples running; (reversal)
 * while so tracking, the level x min(|previewed velocity| / reversal, 1): through 0 at the previewed reversal.
 * Off (on = 0, pt_str_default_config's value): c = 0 and pt_str_step is the law without it. */

/** The compensation's settings (kPa of u', mm, per sample): SelfTuningConfig's friction_* resolved. */
typedef struct pt_friction_params {
    int on;            /**< 1: compensation on; 0 (default): off */
    pt_real c_up0;     /**< initial Coulomb level driving up (kPa; a prior's N / A1 x 1000, or 0), in [0, c_max] */
    pt_real c_down0;   /**< initial Coulomb level driving down (kPa), in [0, c_max] */
    pt_real rate;      /**< adaptation rate per sample (Ts / tau), [0, 1]; 0: the levels stay */
    pt_real band;      /**< direction latch band on |target - y| (mm), >= 0 */
    pt_real gate;      /**< motion gate (mm per sample), >= 0: adapt only while |y'| exceeds it */
    pt_real c_max;     /**< bound on each level (kPa), >= 0 */
    pt_real slew;      /**< most the compensation changes per sample (kPa), > 0 */
    pt_real ramp;      /**< breakaway ramp (kPa per sample) while stuck off target, >= 0; 0 (default): none */
    pt_real lead;      /**< samples the moving target's velocity is extrapolated by for the direction, [0, 4]; 0 */
    pt_real track_gain; /**< the levels' gain while tracking (PT_FRICTION_TRACKING_SAMPLES moving), >= 0; 1 */
    pt_real reversal;  /**< while tracking, the level x min(|previewed velocity| / reversal, 1) (mm per sample:
                            friction_reversal_speed_mm_s x Ts), >= 0; 0 (default): a sign flip */
} pt_friction_params;

/** Samples the target must have moved in a row for track_gain to apply (friction_comp.TRACKING_SAMPLES). */
#define PT_FRICTION_TRACKING_SAMPLES 4

/** The compensation's state. */
typedef struct pt_friction {
    pt_real direction; /**< latched direction: +1 up, -1 down, 0 none yet */
    pt_real c_up;      /**< Coulomb level driving up in use (kPa) */
    pt_real c_down;    /**< Coulomb level driving down in use (kPa) */
    pt_real comp;      /**< the compensation of the last sample, without the ramp (kPa) */
    pt_real extra;     /**< the breakaway ramp's level (kPa, signed) */
    pt_real target_prev_mm; /**< the target last sample (mm; NaN after reset) */
    pt_real d_prev_mm; /**< the target's change last sample (mm; 0 when it did not move) */
    pt_real moving;    /**< consecutive samples the target has moved */
} pt_friction;

/** The state after construction: no direction, the levels at c_up0 / c_down0. Nothing happens for NULL. */
void pt_friction_reset(const pt_friction_params *p, pt_friction *s);

/** This sample's compensation (kPa) from the law's target and the position (mm), the motion dy_mm = y'(t) and
    the law's output v_kpa (balance and compensation excluded); 0 when off. p and s must not be NULL. */
pt_real pt_friction_step(const pt_friction_params *p, pt_friction *s, pt_real target_mm, pt_real y_mm, pt_real dy_mm,
                         pt_real v_kpa);

/* ---- Fine positioning at rest (issue 22; src/pt_fine.c, pneutune.control.fine_positioning.FineLaw statement
 * for statement) --------------------------------------------------------------------------------------------
 * The self-tuner's mode (on = 1; pt_str_default_config: on, pt_str_paper_config: off): with the reference at rest
 * (its preview too), the load at rest off target and the law's command winding towards it (a seal holds the load),
 * the law is frozen,
 * the command slews to a hold at the balance of the first entry and 2-sample breakaway pulses, their heights
 * learnt on line from each move, bring the load within +-band_mm; the law resumes (its memory at rest under the
 * hold, the estimator told of the gap) when the reference moves. Off: pt_str_step is the law without it. */

#define PT_FINE_MAX_REST 8u    /**< largest rest_samples (the rest window's arrays) */
#define PT_FINE_MAX_MEMORY 8u  /**< largest memory (moves remembered per direction) */

/** The mode's settings: FinePositioningConfig's fields (mm, kPa of u', samples), in pt_ffi.c's X_FINE_* order. */
typedef struct pt_fine_params {
    int on;                      /**< 1 (default): fine positioning on; 0: off (the paper's config) */
    pt_real band_mm;             /**< done inside +-band (0.03) */
    pt_real range_mm;            /**< enter only with the averaged error below this (5; < exit_mm) */
    pt_real exit_mm;             /**< leave when the error grows beyond this (6) */
    uint32_t rest_samples;       /**< samples the reference and the load stand still; 2..PT_FINE_MAX_REST (4) */
    pt_real rest_ptp_mm;         /**< peak-to-peak of the readings at rest (0.06) */
    pt_real detect_mm;           /**< a smaller move is no move, > 0 (0.008) */
    pt_real slew_kpa;            /**< the hold's approach to the balance per sample (6) */
    uint32_t pulse_samples;      /**< pulse width, >= 1 (2) */
    pt_real h0_kpa;              /**< initial pulse height each way (25) */
    pt_real grow;                /**< relative growth per unmoving pulse before the first move (0.12) */
    pt_real step_kpa;            /**< growth per unmoving pulse after it (0.5) */
    pt_real max_up_kpa;          /**< largest rise above the heights seen (3) */
    pt_real max_down_kpa;        /**< largest cut below them (2) */
    pt_real slope_per_kpa;       /**< d ln(move) / d height with one move seen, > 0 (1.5) */
    pt_real max_kpa;             /**< bound on a height (150) */
    pt_real aim;                 /**< fraction of the error a pulse aims to move, > 0 (0.6) */
    pt_real stuck_du_kpa;        /**< enter when the command wound this far towards the target at rest (3) */
    uint32_t stuck_evidence;     /**< after this many such entries, enter without the winding (2) */
    uint32_t free_evidence;      /**< after this many hand-backs on free evidence, off for the run (1) */
    pt_real free_pass_mm;        /**< free: a pulse threw the load this far past the target, speeding up (0.1) */
    uint32_t settle_max_samples; /**< leave when the load has not come to rest under the hold within this (20) */
    pt_real kick;                /**< pre-wind of the law's memory on leaving, x the pulse height (0) */
    pt_real max_move_mm;         /**< the largest move a pulse aims at, > 0 (0.2) */
    pt_real far_aim;             /**< far from the target, aim at least this fraction of the error (0.6) */
    uint32_t memory;             /**< moves remembered per direction, 1..PT_FINE_MAX_MEMORY (6) */
    pt_real range_step;          /**< enter only below this x the reference's last step too (0.5; 0: off) */
    pt_real entry_floor;         /**< at entry, the height at least this x the law's wound command (1; 0: off) */
    pt_real stop_mm;             /**< done within this too when the least pulse would overshoot (0.08; 0: off) */
    uint32_t ramp_samples;       /**< ramped pulse edges: steps of h/(n+1) up and down, <= 1e6 (0: square) */
    pt_real far_up_kpa;          /**< largest rise for a far pulse (aim beyond the moves seen) (0: off; opt-in) */
    pt_real far_up_mm;           /**< a pulse is far with the error beyond this too (1) */
    pt_real first_move_mm;       /**< a direction's search ends at a move this large (0.024; 0: at any move) */
    pt_real climb;               /**< far off, each further unmoving pulse raises x this the last raise, 1..4 (2; 1: off) */
    uint32_t rise_samples;       /**< more steps on the rising edge only, the drop sharp, <= 1e6 (0: off) */
    pt_real bracket_mm;          /**< cap a height by this hold's moves: those fired within this of the target (0: off) */
    uint32_t far_wide_samples;   /**< a far pulse's extra samples at full height, <= 1e6 (1; 0: off) */
    pt_real far_wide_mm;         /**< a pulse is far for that with the error beyond this (3) */
    pt_real jump_balance;        /**< at a reference move, this x the hold's offset from the balance along it
                                      dropped from the law's memory, 0..1 (0: off; a seal's session: 1) */
    pt_real quiet_mm;            /**< done too when |e| + quiet_sigmas x the rest mean's noise is within this
                                      (0.05; 0: off) */
    pt_real quiet_sigmas;        /**< that margin in standard deviations of the rest mean, pooled while done (2) */
    uint32_t wait_target;        /**< 2: enter only with a seal known (the stuck gate's evidence); 1: or once
                                      the law's own target (the cautious start's slewed reference) stands at r,
                                      0..2 (2; 0: off) */
    uint32_t hold_start;         /**< 1: the hold is the balance pt_str_start measured from the chambers at rest
                                      (when not vented), not the estimate at the first entry; 2: that balance once
                                      the estimator was held (pt_str_gap: an approach's slide) before the first
                                      entry, else the first entry's estimate; 0..2 (2; 0: the first entry's) */
    pt_real entry_jump_kpa;      /**< the entry's hold within this of the law's command the sample before (the
                                      last one that acted; 6; 0: off, the law's command of the entry's sample) */
    pt_real drift_sigmas;        /**< done: the drift that hands back at least this x the rest mean's noise
                                      (pooled as quiet_sigmas' is) beyond where it was done (6; 0: off) */
    pt_real level_step_kpa;      /**< the extra raise of an unmoving pulse whose direction has moved first_move_mm
                                      but has no move remembered within bracket_mm of the target (a pulse back at
                                      the other level; 1; 0: off) */
} pt_fine_params;

/** The mode's state (FineLaw's); the rest window's arrays oldest first. */
typedef struct pt_fine {
    pt_real ys[PT_FINE_MAX_REST];  /**< the last readings (mm) */
    pt_real rs[PT_FINE_MAX_REST];  /**< the last references (mm) */
    pt_real us[PT_FINE_MAX_REST];  /**< the law's last commands (kPa) */
    uint32_t n_ys, n_rs, n_us;     /**< entries of each in use */
    int mode;                      /**< 0 track, 1 settle, 2 pulse, 3 done */
    pt_real hold;                  /**< the held command (kPa; NaN before the first entry) */
    pt_real bal;                   /**< the hold's target: the balance at the first entry (kPa; NaN before) */
    pt_real bal_start;             /**< hold_start 2: the balance pt_str_start measured (kPa; NaN: none) */
    pt_real h[2];                  /**< pulse heights up, down (kPa) */
    pt_real obs_h[2][PT_FINE_MAX_MEMORY]; /**< heights of the moves remembered, per direction, oldest first */
    pt_real obs_l[2][PT_FINE_MAX_MEMORY]; /**< ln(move / mm) of those moves */
    uint32_t n_obs[2];             /**< moves remembered per direction */
    int nomove[2];                 /**< 1: the direction's last pulse did not move */
    uint32_t count;                /**< samples in the current settle or pulse */
    int dir;                       /**< direction of the pulse being measured (0: none) */
    pt_real e0, y0;                /**< its error and start position (mm) */
    pt_real r;                     /**< the reference at entry (mm; NaN before) */
    pt_real r_at;                  /**< the reference level that last stood still (mm; NaN before) */
    pt_real span;                  /**< the reference's step to it (mm; NaN before a second level) */
    uint32_t stuck_seen;           /**< entries made on a winding command (0 again on free evidence) */
    uint32_t free_seen;            /**< hand-backs on free evidence (no seal held the load) */
    uint32_t pulses;               /**< pulses applied since reset */
    pt_real done_tol;              /**< done: the drift from the target that hands back (mm; |e| + 2 band_mm,
                                        |e| the error it was done at) */
    int searched[2];               /**< 1: the direction has once moved >= first_move_mm */
    pt_real raise[2];              /**< the last raise after an unmoving pulse, per direction (kPa; 0: it moved) */
    pt_real obs_r[2][PT_FINE_MAX_MEMORY]; /**< the target (mm) each move remembered was fired at (bracket_mm) */
    uint32_t width;                /**< samples at full height of the pulse in use (pulse_samples, + far_wide_samples) */
    pt_real done_e;                /**< |e| when done (mm; the drift tolerance from the noise, drift_sigmas) */
    pt_real noise_ss;              /**< the done windows' summed squared deviations from their means (mm^2; quiet_mm) */
    uint32_t noise_n;              /**< and how many windows */
} pt_fine;

/** FinePositioningConfig's defaults, on (SelfTuningConfig.fine_positioning's default). Nothing happens for NULL. */
void pt_fine_default_params(pt_fine_params *p);
/** PT_ERR_ARG when a setting is outside FinePositioningConfig.check's ranges (or p is NULL); pt_str_init calls it. */
pt_status pt_fine_check(const pt_fine_params *p);
/** Tracking, heights at h0_kpa, nothing learnt. Nothing happens for NULL. */
void pt_fine_reset(const pt_fine_params *p, pt_fine *f);
/** Back to tracking (pt_str_gap calls it: a sample without a measurement). Nothing happens for NULL. */
void pt_fine_gap(pt_fine *f);
struct pt_str_params;
struct pt_str;
/** One sample with fine positioning (pt_str_step_preview calls it when p->fine.on): the law (pt_str_law) while
    tracking, the hold and the pulses while frozen. Arguments and errors as pt_str_step_preview. */
pt_status pt_fine_step(const struct pt_str_params *p, struct pt_str *s, pt_real reference_mm,
                       pt_real reference_ahead_mm, pt_real position_mm, pt_real *u_prime_kpa);
/** The self-tuner's law alone (pt_str_step_preview without fine positioning). */
pt_status pt_str_law(const struct pt_str_params *p, struct pt_str *s, pt_real reference_mm,
                     pt_real reference_ahead_mm, pt_real position_mm, pt_real *u_prime_kpa);
/** The position and reference histories at y (the load at rest there), q = y (_kernels.str_fill). After the
    first step (fine positioning's hand-back) with a seal known (the stuck gate skipped 5 updates in a row), it
    also ends the cautious start (issue 22, pneutune.control.seal_caution; with handback_ends_caution). */
void pt_str_fill(struct pt_str *s, pt_real y);

/* ---- The Coulomb level observed from the pressures (issue 22; src/pt_observer.c,
 * pneutune.control.friction_observer.FrictionObserver statement for statement) -------------------------------
 * Opt-in (observer.on; off in both configs, SelfTuningConfig.friction_observer): each sample, before the step,
 * pt_str_observe takes the reading (position, p1, p2). On a load sliding through both of the last two samples the
 * force the chambers exert, u_held = p1 - p2 / 1.1 (eqs. 1-3 inverted), is fitted by least squares (forgetting
 * PT_OBS_FORGET per sliding sample) on [sign y', y', 1, a]: the first coefficient is the seal's Coulomb level
 * (kPa of u'). Once PT_OBS_MIN_SAMPLES sliding samples each way are in and the level is >= PT_OBS_MIN_KPA, each
 * step (before the law, pt_str_observer_apply) makes it the friction compensation's level each way, not adapted:
 * x fraction while the reference has moved in each of the last PT_FRICTION_TRACKING_SAMPLES samples, x
 * PT_OBS_HOLD_FRACTION otherwise. The compensation then runs with the observer's settings (on once the level is
 * applied, rate 0, track_gain 1: what the Python array holds). */

#define PT_OBS_SPEED_MM_S PT_R(5.0)          /**< sliding: both one-sided speeds above this (mm/s) */
#define PT_OBS_MAX_ACCEL_MM_S2 PT_R(1000.0)  /**< and |a| below this (mm/s^2) */
#define PT_OBS_FORGET PT_R(0.999)            /**< forgetting factor of the fit per sliding sample */
#define PT_OBS_MIN_SAMPLES 5u                /**< sliding samples each way before the level is applied */
#define PT_OBS_MIN_KPA PT_R(3.0)             /**< a fitted level below this is not applied (kPa) */
#define PT_OBS_HOLD_FRACTION PT_R(0.0)       /**< the fraction fed forward while the reference does not track */

/** The observer's settings (SelfTuningConfig's friction_observer resolved). */
typedef struct pt_observer_params {
    int on;           /**< 1: observe and apply; 0 (default): off, pt_str_observe does nothing */
    pt_real fraction; /**< the level's fraction fed forward while the reference tracks (friction_tracking_fraction,
                           else friction_prior_fraction), >= 0 */
    pt_real ts_s;     /**< the sample time (s), > 0: the central differences' step */
} pt_observer_params;

/** The observer's state (FrictionObserver's); the windows oldest first. */
typedef struct pt_observer {
    pt_real ys[3];       /**< the last three readings (mm) */
    uint32_t n_ys;       /**< entries of ys in use */
    pt_real rs[PT_FRICTION_TRACKING_SAMPLES + 1]; /**< the last references (mm) */
    uint32_t n_rs;       /**< entries of rs in use */
    pt_real u_kpa;       /**< the last reading's u_held (kPa; NaN: none, or vented) */
    pt_real rr[4][4];    /**< the fit's information matrix (regressor [sign y', y' m/s, 1, a m/s^2]) */
    pt_real q[4];        /**< the fit's right-hand side */
    uint32_t n_up, n_down; /**< sliding samples seen each way */
    pt_real coulomb_kpa; /**< the fitted Coulomb level (kPa of u'; NaN: not yet) */
    pt_friction_params friction; /**< the compensation's settings as the observer leaves them (on, rate 0,
                                      track_gain 1); pt_str_law runs the compensation with these when on */
} pt_observer;

/** Nothing seen, no level; the compensation's settings from fr with track_gain 1. Nothing happens for NULL. */
void pt_observer_reset(const pt_friction_params *fr, pt_observer *o);
/** One reading: u_held_kpa (pt_held_balance_kpa; NaN when vented), y_mm, the sample time ts_s (s). NULL: nothing. */
void pt_observer_observe(pt_observer *o, pt_real u_held_kpa, pt_real y_mm, pt_real ts_s);
/** 1 once the fitted level is fed forward (enough samples each way, and at least PT_OBS_MIN_KPA). */
int pt_observer_ready(const pt_observer *o);
/** Before a sample's law: the levels of fr (the compensation's state) from the level by whether reference_mm
    tracks, fraction while it does; nothing until ready (unless the compensation is on: levels 0). NULL: nothing. */
void pt_observer_apply(pt_observer *o, pt_real fraction, pt_real reference_mm, pt_friction *fr);
/** The self-tuner's reading for the observer (SelfTuningController.observe): each sample, after pt_str_start and
    before pt_str_step_preview, the measured position and chamber pressures (mm, kPa gauge; NaN allowed: that
    sample is not fitted). Nothing without observer.on. PT_ERR_ARG for NULL p or s. */
pt_status pt_str_observe(const struct pt_str_params *p, struct pt_str *s, pt_real position_mm, pt_real p1_kpa,
                         pt_real p2_kpa);
/** pt_str_step_preview's first act with observer.on: pt_observer_apply on its reference (nothing for arguments
    the step refuses, or NULL). */
void pt_str_observer_apply(const struct pt_str_params *p, struct pt_str *s, pt_real reference_mm,
                           pt_real reference_ahead_mm, pt_real position_mm);
/* ---- Slow tracking by pulses (issue 22; src/pt_pulse.c, pneutune.control.pulse_tracking.PulseTracker statement
 * for statement) ----------------------------------------------------------------------------------------------
 * Part of fine positioning (pt_fine_params.on and pt_pulse_params.on; FinePositioningConfig.track_slow, off by
 * default): a slow reference (its fastest change over the last window samples and the preview below speed_mm per
 * sample) is tracked by a staircase of breakaway pulses learnt on line, the law frozen at a hold at the balance of
 * the first entry; it enters on a load at rest off the reference lead_samples ahead with the law's command winding
 * towards it, and leaves (the law's memory at rest under the hold, the estimator told of the gap) when the
 * reference is no longer slow or |r - y| > exit_mm. It reads the reference ahead: pt_str_preview (or
 * pt_str_step_preview_n) hands it the next samples of the reference before the step, as Python's preview does. */

#define PT_PULSE_MAX_WINDOW 32u /**< largest window (track_window; the reference's history holds window + 1) */
#define PT_PULSE_MAX_AHEAD 16u  /**< largest preview kept (samples of the reference ahead; lead_samples at most) */

/** The tracker's settings: FinePositioningConfig's track_* fields (mm, kPa of u', samples); the rest (rest_samples,
    pulse_samples, memory, h0_kpa, grow, step_kpa, max_down_kpa, slope_per_kpa, max_kpa, detect_mm, slew_kpa,
    stuck_du_kpa) are fine positioning's (pt_fine_params). */
typedef struct pt_pulse_params {
    int on;                 /**< 1: slow tracking by pulses (with fine.on); 0 (default): off */
    pt_real speed_mm;       /**< slow: the fastest |change| per sample below this (mm per sample; Python:
                                 track_speed_mm_s x sample_time_s; 10 mm/s x 36.5 ms) */
    uint32_t window;        /**< samples of the reference's history the speed is taken over, 1..PT_PULSE_MAX_WINDOW
                                 (16) */
    uint32_t lead_samples;  /**< the pulses aim at the reference this many samples ahead, 1..PT_PULSE_MAX_AHEAD (6) */
    pt_real enter_mm;       /**< enter only with the error beyond this (0.1) */
    pt_real tol_mm;         /**< no pulse while the error to the reference ahead is within this (0.1) */
    pt_real rest_ptp_mm;    /**< stuck: the last 2 readings within this (0.035) */
    pt_real aim;            /**< fraction of the error a pulse aims to move (1) */
    pt_real max_move_mm;    /**< the largest move a pulse aims at (1.5) */
    pt_real exit_mm;        /**< hand back when |r - y| exceeds this (10) */
    pt_real max_up_kpa;     /**< largest rise above the heights seen (3) */
} pt_pulse_params;

/** The tracker's state (PulseTracker's); histories oldest first. */
typedef struct pt_pulse {
    pt_real rs[PT_PULSE_MAX_WINDOW + 1u]; /**< the reference's last window + 1 samples (mm) */
    pt_real ys[PT_FINE_MAX_REST];         /**< the last rest_samples readings (mm) */
    pt_real us[PT_FINE_MAX_REST];         /**< the owner's last rest_samples commands (kPa; cleared on leaving) */
    uint32_t n_rs, n_ys, n_us;            /**< entries of each in use */
    pt_real ahead[PT_PULSE_MAX_AHEAD];    /**< the preview of this sample (pt_str_preview), element i i + 1 ahead */
    uint32_t n_ahead;                     /**< its length (0: none; consumed by the step) */
    int active;                           /**< 1 while the staircase holds the command (the law frozen) */
    pt_real bal;                          /**< the hold's target: the balance at the first entry (kPa; NaN before) */
    pt_real hold;                         /**< the held command (kPa; NaN before the first entry) */
    pt_real h[2];                         /**< pulse heights up, down (kPa) */
    pt_real obs_h[2][PT_FINE_MAX_MEMORY]; /**< heights of the moves remembered, per direction, oldest first */
    pt_real obs_l[2][PT_FINE_MAX_MEMORY]; /**< ln(move / mm) of those moves */
    uint32_t n_obs[2];                    /**< moves remembered per direction */
    int nomove[2];                        /**< 1: the direction's last pulse did not move */
    uint32_t since;                       /**< samples since the last pulse began (saturates) */
    int dir;                              /**< the last pulse's direction (0: none to learn from) */
    pt_real y0;                           /**< the position it started from (mm) */
    pt_real target;                       /**< the reference lead_samples ahead, this sample (mm) */
    int slow_now;                         /**< 1: the reference is slow this sample */
    uint32_t pulses;                      /**< pulses applied since reset (saturates) */
} pt_pulse;

/** FinePositioningConfig's track_* defaults at the default sample time 36.5 ms, off. Nothing happens for NULL. */
void pt_pulse_default_params(pt_pulse_params *p);
/** PT_ERR_ARG when a setting is outside pulse_tracking.check_track's ranges (every number finite and > 0, the
    whole numbers within the arrays' bounds) or p is NULL; pt_str_init calls it when on (with fine.on). */
pt_status pt_pulse_check(const pt_pulse_params *p);
/** Not tracking, heights at fine's h0_kpa, nothing learnt, no preview. Nothing happens for a NULL argument. */
void pt_pulse_reset(const pt_fine_params *fine, pt_pulse *t);
/** A sample without a measurement: back to the law (pt_str_gap calls it). Nothing happens for NULL. */
void pt_pulse_gap(pt_pulse *t);
/** PulseTracker.step (pt_str_step_preview calls it first when fine.on and pulse.on): *u_prime_kpa the command
    while the staircase holds it, NaN when not (then fine positioning steps, and pt_pulse_record). The preview is
    the one pt_str_preview left (none: the tracker aims at r), consumed. Arguments and errors as
    pt_str_step_preview (nothing changed on PT_ERR_ARG). */
pt_status pt_pulse_hold(const struct pt_str_params *p, struct pt_str *s, pt_real reference_mm,
                        pt_real reference_ahead_mm, pt_real position_mm, pt_real *u_prime_kpa);
/** PulseTracker.record: the command fine positioning gave this sample (pt_pulse_hold gave NaN). Nothing happens
    for NULL. */
void pt_pulse_record(const struct pt_str_params *p, struct pt_str *s, pt_real u_prime_kpa);
/** The reference of the next n samples (mm; element i is i + 1 samples ahead), before this sample's step
    (SelfTuningController.preview): kept for the slow tracker, which uses the first min(n, its preview) of them
    (its preview: max(2 + delay, lead_samples) with the preview on, else none); the next step consumes it.
    PT_ERR_ARG (nothing kept) for NULL, n > PT_PULSE_MAX_AHEAD or an infinite element. */
pt_status pt_str_preview(const struct pt_str_params *p, struct pt_str *s, const pt_real *reference_ahead_mm,
                         uint32_t n);
/** pt_str_preview then pt_str_step_preview with the law's reference ahead, element 2 + delay - 1 of the preview
    (NaN with the preview off or n = 0): one call per sample with the whole preview. PT_ERR_ARG (nothing changed)
    as both, also for 0 < n < 2 + delay with the preview on. */
pt_status pt_str_step_preview_n(const struct pt_str_params *p, struct pt_str *s, pt_real reference_mm,
                                const pt_real *reference_ahead_mm, uint32_t n, pt_real position_mm,
                                pt_real *u_prime_kpa);

/**
 * SelfTuningController's settings as plain, resolved numbers: what pneutune.control.SelfTuningConfig
 * holds after checking (the Python binding packs it field by field). Start from pt_str_default_config()
 * (SelfTuningController()) or pt_str_paper_config() (SelfTuningController.paper()). Settings Python
 * resolves into numbers (sample_time_s, bandwidth_rad_s, damping, observer_time_constants_s, poles,
 * observer_poles; b2_0 and covariance0 scaled with Ts^2) arrive here as am, ao, b2_0 and covariance0.
 *
 * Model (docs/control.md): A' = (1 - z^-1)(1 + a1 z^-1) [(1 - z^-1) with integral],
 * B' = b2 z^-(2+d) [(1 + z^-1) with nyquist_zero]; the Sylvester size is n = deg A' + deg B'
 * = (2 + integral) + (2 + delay_samples + nyquist_zero), 4..8.
 */
typedef struct pt_str_config {
    pt_real am[PT_STR_MAX_AM];  /**< Am = Ac Ao (closed-loop poles times observer), ascending powers of
                                     z^-1, am[0] = 1; length n_am (the rest ignored) */
    uint32_t n_am;              /**< length of am: 2..n (n = the Sylvester size above) */
    pt_real ao[PT_STR_MAX_AO];  /**< observer polynomial Ao (monic, a factor of Am), ascending; length n_ao */
    uint32_t n_ao;              /**< length of ao: 1..n_am - 1 */
    pt_real u_min_kpa;          /**< command limit on u' (kPa), bottom; default -404 (Peq 202, 7 bar) */
    pt_real u_max_kpa;          /**< command limit on u' (kPa), top; default +404 */
    pt_real a1_0;               /**< initial a1 (dimensionless); default -0.5 */
    pt_real b2_0;               /**< initial b2 (mm per kPa per sample^2), > 0; default 0.03 at Ts = 36.5 ms */
    pt_real balance0_kpa;       /**< initial balance Bp (kPa); default mid-span of the limits */
    pt_real covariance0[3][3];  /**< initial covariance of theta = [-a1, b2, d] (eq. 14), 3 x 3 SPD;
                                     default diag(0.5^2, 0.05^2, 10^2) at Ts = 36.5 ms */
    pt_real forgetting;         /**< RLS forgetting factor lambda in (0, 1]; default 0.98 */
    int directional;            /**< 1: directional forgetting (paper config); 0: exponential (default) */
    pt_real max_trace;          /**< bound on trace(P~); PT_RLS_TRACE_N (= 3, default) or +inf */
    pt_real dead_zone_mm;       /**< RLS dead zone on |e| (mm per sample); default 0 (off) */
    pt_real a1_lo, a1_hi;       /**< projection bounds on a1; default (-0.99, 0.99) */
    pt_real b2_lo, b2_hi;       /**< projection bounds on b2 (mm/kPa/sample^2), b2_lo > 0; default (1e-4, 1) */
    pt_real balance_lo_kpa;     /**< projection bounds on the balance (kPa); default the command limits */
    pt_real balance_hi_kpa;     /**< (see balance_lo_kpa) */
    int project;                /**< 1 (default): apply the projection */
    pt_real max_condition;      /**< largest accepted conditioning measure; default 1e10 */
    pt_real controller_radius;  /**< every root of F' strictly inside this radius, (0, 1]; default 0.99 */
    int nyquist_zero;           /**< 1: fixed factor (1 + z^-1) in G; default 0 */
    int anti_windup;            /**< 1 (default): anti-windup form Ao v = T r - G y + (Ao - F) u_a */
    uint32_t delay_samples;     /**< extra transport delay d told to the model, 0..PT_MAX_DELAY; default 0 */
    int integral;               /**< 1 (default): fixed factor (1 - z^-1) in F (integral action); paper: 0 */
    int setpoint_filter;        /**< 1 (default): two-degree-of-freedom law with T = Ao G(1) / Ao(1);
                                     0 (paper): error feedback F u = G (r - y) */
    pt_real robust_band_lo;     /**< robust acceptance: the loop must stay stable for b2 x lo and b2 x hi,
                                     0 < lo <= 1 <= hi < inf; lo = hi = 0: off (default) */
    pt_real robust_band_hi;     /**< (see robust_band_lo) */
    pt_real stuck_gate_mm;      /**< stuck gate (mm per sample), >= 0: no RLS update while |y'(t)| and
                                     |y'(t-1)| are both below it and the predicted |y'(t)| is not (the
                                     load held by friction); Python: stuck_speed_mm_s x sample_time_s;
                                     default 3 mm/s x 36.5 ms; paper: 0 (off) */
    pt_real cautious_step_mm;   /**< cautious start (issue 21): the law's reference moves at most this far per
                                     sample (mm; Python: cautious_rate_mm_s x sample_time_s), a quarter of it once
                                     the stuck gate has skipped an update (cautious_seal_step_mm once a seal is
                                     known); >= 0; 0: off (default) */
    pt_real trust_travel_mm;    /**< ... until it has travelled this far (mm) and met the reference (or 3 x as far,
                                     once the jump left fits the braking's command room: the ±15 mm
                                     lockstep trip, issues 21/22); default 5 */
    int preview;                /**< 1: reference preview, T = Am / b2 on the reference 2 + d samples ahead
                                     (pt_str_step_preview); 0 (default): off */
    pt_real preview_authority;  /**< preview: a change of the reference ahead beyond this fraction of b2 x the
                                     command room (mm per sample^2) is a jump, given the robust reference
                                     response instead of the model's inverse; [0, 1] (0: no such bound); default 0.5 */
    pt_real preview_max_accel_mm; /**< ... and beyond this (mm per sample^2, >= 0; 0: no such bound); Python:
                                       preview_max_accel_mm_s2 x sample_time_s^2; default 3000 mm/s^2 at 36.5 ms */
    pt_friction_params friction; /**< issue 22: the friction compensation (pt_friction_params); default off */
    pt_fine_params fine;         /**< issue 22: fine positioning at rest (pt_fine_params); default off */
    int handback_ends_caution;   /**< issue 22: 1: fine positioning's hand-back ends the cautious start once a
                                      seal is known (pneutune.control.seal_caution); default 1 */
    pt_observer_params observer; /**< issue 22: the Coulomb level observed from the pressures (pt_observer.c);
                                      default off */
    pt_pulse_params pulse;       /**< issue 22: slow tracking by pulses (pt_pulse_params, with fine.on); default off */
    pt_real start_hold_kpa;      /**< issue 22: at pt_str_start a balance within this of balance0_kpa keeps
                                      balance0_kpa (a seal holds the difference; kPa, >= 0); default 0: off */
    uint32_t jump_spread_samples; /**< issue 22: preview, a seal known: a jump of at most jump_spread_max_mm from a
                                       standing smooth reference takes its robust response spread over this many
                                       more samples (0..2; _kernels.D_JUMP_SPREAD); default 0: off */
    pt_real jump_spread_max_mm;   /**< ... the largest jump spread (mm, >= 0, inf allowed); default 12 */
    int cautious_seal_hold;        /**< 1: no estimator update while the cautious start goes on once a seal is known
                                        (the seal's stick-slip behind the slow slew taught b2 low; Python:
                                        SelfTuningConfig.cautious_seal_hold); default 0 (opt-in); 0: the updates */
    pt_real cautious_seal_step_mm; /**< the cautious start's slew once a seal is known (the stuck gate's 5 skips in
                                        a row), instead of a quarter of cautious_step_mm (mm per sample, >= 0;
                                        Python: cautious_seal_rate_mm_s x sample_time_s); default 0: off (the
                                        quarter kept; 40 mm/s measured, opt-in) */
} pt_str_config;

/** The STR's parameters: fixed by pt_str_init, read-only afterwards. */
typedef struct pt_str_params {
    pt_rls_params rls;           /**< the estimator's parameters (3 parameters: -a1, b2, d) */
    pt_real am[PT_W];            /**< Am padded with zeros, length PT_W (the design reads the first n) */
    pt_real ao[PT_W];            /**< Ao padded with zeros, length PT_W */
    pt_real f0[PT_W];            /**< the initial design's F (ascending, zero padded), length PT_W */
    pt_real g0[PT_W];            /**< the initial design's G (ascending, zero padded), length PT_W */
    pt_real balance0_kpa;        /**< initial balance (kPa) */
    pt_real u_min_kpa;           /**< command limit, bottom (kPa) */
    pt_real u_max_kpa;           /**< command limit, top (kPa) */
    pt_real balance_lo_kpa;      /**< balance projection bound, bottom (kPa) */
    pt_real balance_hi_kpa;      /**< balance projection bound, top (kPa) */
    pt_real max_condition;       /**< largest accepted conditioning measure kappa */
    pt_real radius;              /**< controller_radius */
    pt_real band_lo;             /**< robust band, bottom factor on b2 (0: the check is off) */
    pt_real band_hi;             /**< robust band, top factor on b2 */
    pt_real stuck_gate;          /**< stuck gate on |y'| (mm per sample; 0: off) */
    uint32_t delay;              /**< extra transport delay d (samples), 0..PT_MAX_DELAY */
    uint32_t n_f;                /**< coefficients of F in use: 2 + d + nyquist_zero + integral */
    uint32_t n_g;                /**< coefficients of G in use: 2 + integral + nyquist_zero */
    int nyquist_zero;            /**< 1: G = (1 + z^-1) g */
    int integral;                /**< 1: F = F' (1 - z^-1) */
    int setpoint_filter;         /**< 1: T = Ao G(1) / Ao(1); 0: T = G (error feedback) */
    int project_balance;         /**< 1: clip the balance estimate into its bounds */
    int anti_windup;             /**< 1: anti-windup form of the law */
    pt_real b2_0;                /**< initial b2 (the preview's b2 of the design in use after reset) */
    pt_real slew;                /**< cautious start: most the law's reference moves per sample (mm; 0: off) */
    pt_real trust_travel;        /**< cautious start ends after this travel (mm) once the reference is met */
    pt_real authority;           /**< preview: jumps beyond this fraction of b2 x the room (0: no such bound) */
    pt_real max_accel;           /**< preview: jumps beyond this acceleration, mm per sample^2 (0: none) */
    int preview;                 /**< 1: T = Am / b2 on the reference ahead */
    pt_friction_params friction; /**< issue 22: the friction compensation's settings */
    pt_fine_params fine;         /**< issue 22: fine positioning's settings */
    int handback;                /**< issue 22: 1: a fill after the first step ends the caution (seal known) */
    pt_observer_params observer; /**< issue 22: the friction observer's settings */
    pt_pulse_params pulse;       /**< issue 22: slow tracking by pulses' settings (on only with fine.on) */
    pt_real start_hold_kpa;      /**< issue 22: pt_str_start keeps balance0_kpa within this (kPa; 0: off) */
    uint32_t jump_spread;        /**< issue 22: the spread jumps' extra samples (0: off) */
    pt_real jump_spread_max;     /**< ... the largest jump spread, mm */
    int seal_hold;               /**< 1: no estimator update while cautious once a seal is known */
    pt_real seal_slew;           /**< cautious start once a seal is known: the slew per sample (mm; 0: a quarter) */
} pt_str_params;

/** Scratch of the redesign (Gauss-Jordan, Schur-Cohn-Jury, robust check): contents are meaningless
    between calls. It lives in pt_str so that pt_str_step needs little stack. */
typedef struct pt_str_work {
    pt_real gj[PT_W][2 * PT_W + 1]; /**< [S~ | Am | I], n x (2n + 1) used, PT_W x (2 PT_W + 1) */
    pt_real ap[PT_W];               /**< A' coefficients, length PT_W */
    pt_real bg[PT_W];               /**< B' g (robust check), length PT_W */
    pt_real cl[PT_W];               /**< closed-loop polynomial tested (robust check), length PT_W */
    pt_real sw[PT_W];               /**< Schur-Cohn-Jury step-down work, length PT_W */
} pt_str_work;

/** The STR's state: estimator, design in use, the law's memory. Histories are newest first. */
typedef struct pt_str {
    pt_rls rls;             /**< the estimator's state; theta = [-a1, b2, d] (eq. 14) normalised */
    pt_real f[PT_W];        /**< F in use, ascending powers of z^-1 (f[0] = 1), length PT_W (n_f used) */
    pt_real g[PT_W];        /**< G in use, ascending (kPa per mm), length PT_W (n_g used) */
    pt_real fc[PT_W];       /**< candidate F of the last design attempt, length PT_W */
    pt_real gc[PT_W];       /**< candidate G of the last design attempt, length PT_W */
    pt_real y_mm[PT_W];     /**< y(t), y(t-1), ... (mm); y_mm[0] is the latest measurement; length PT_W */
    pt_real r_mm[PT_W];     /**< r(t), r(t-1), ... (mm), length PT_W */
    pt_real ua_kpa[PT_W];   /**< u_a(t-1), u_a(t-2), ...: applied commands without balance (kPa), length PT_W */
    pt_real v_kpa[PT_W];    /**< v(t-1), v(t-2), ...: law outputs before saturation (kPa), length PT_W */
    pt_real up_kpa[PT_W];   /**< u'(t-1), u'(t-2), ...: applied commands, balance included (kPa); the
                                 regressor's u'(t-2-d) is up_kpa[1 + d]; length PT_W */
    uint32_t k;             /**< samples since reset (saturates at UINT32_MAX) */
    uint32_t window;        /**< consecutive measured samples since reset or the last pt_str_gap (saturates) */
    uint32_t gated;         /**< estimator updates skipped by the stuck gate since reset (saturates) */
    pt_real dy_prev_mm;     /**< y'(t-1) = y(t-1) - y(t-2) (mm per sample), eq. (9) */
    pt_real v0_kpa;         /**< v(t) of the last step, before balance and clipping (kPa) */
    pt_real balance_kpa;    /**< balance Bp in use (kPa), eq. (12) */
    pt_real kappa;          /**< conditioning measure of the last design attempt; NaN before the first */
    int design_ok;          /**< 1 when the last design attempt was accepted (also before the first) */
    uint32_t accepted;      /**< accepted design attempts since reset */
    uint32_t rejected;      /**< rejected design attempts since reset */
    pt_str_reason reason;   /**< code of the last rejection; PT_STR_OK if none yet */
    int64_t last_rejected_k; /**< k (samples since reset, before that step) of the most recent rejected
                                  design; -1 if none since reset */
    pt_real b2_design;      /**< b2 of the design in use (the preview's T = Am / b2) */
    pt_real q_mm;           /**< the law's reference last sample (slewed; the preview's smooth part), mm */
    pt_real q_prev_mm;      /**< the law's reference two samples ago, mm */
    pt_real target_prev_mm; /**< the target last sample (slewed while cautious), mm */
    pt_real jump_mm;        /**< J: the preview's jumps summed (mm); q = target - J */
    pt_real j_mm[PT_W];     /**< J(t), J(t-1), ... in preview time, length PT_W */
    pt_real jump_s_mm;      /**< issue 22: the spread jumps summed (mm); q = target - J - J_s */
    pt_real js_mm[PT_W];    /**< J_s(t), J_s(t-1), ... in preview time, length PT_W */
    pt_real travel_mm;      /**< distance the law's reference has travelled while cautious, mm */
    pt_real gap_mm;         /**< while cautious: the target minus the slewed reference last step (mm; 0: met;
                                 its sign: the side; a change of side is a meeting, _kernels.H_GAP) */
    int cautious;           /**< 1 while the cautious start's slew limit holds */
    int started;            /**< 1 once pt_str_start took the first measurement */
    int previewed;          /**< 1 when the last step had a reference ahead (the first one's offset is a jump) */
    pt_str_work work;       /**< scratch of the redesign (not state) */
    pt_friction friction;   /**< issue 22: the friction compensation's state */
    pt_fine fine;           /**< issue 22: fine positioning's state */
    uint32_t seal_run;      /**< issue 22: the stuck gate's consecutive skips, latched at 5 (a seal known;
                                 seal_caution.seal_evidence) */
    int handback;           /**< issue 22: pt_str_params.handback, for pt_str_fill (set by the reset) */
    pt_observer observer;   /**< issue 22: the friction observer's state */
    pt_pulse pulse;         /**< issue 22: slow tracking by pulses' state */
} pt_str;

/** SelfTuningController()'s defaults (the robust design of issue 9) at the default sample time 36.5 ms and
    delay_samples = 0 (told of delay, Python also slows and damps the poles: set am from its config),
    with command limits [u_min_kpa, u_max_kpa] (kPa): poles from 25 rad/s and damping 0.9, observer poles
    exp(-Ts/0.07 s), exp(-Ts/0.22 s), integral action, the setpoint filter, exponential forgetting, the
    stuck gate at 3 mm/s.
    The balance's initial value (mid-span) and bounds follow the limits. Other sample times: compute am,
    ao, b2_0 and covariance0 as SelfTuningConfig does (docs/control.md) and set them. */
pt_status pt_str_default_config(pt_str_config *cfg, pt_real u_min_kpa, pt_real u_max_kpa);

/** SelfTuningController.paper()'s settings (PAPER_SETTINGS): the paper's poles 0.4 +- 0.1i, no observer,
    error feedback, no integrator, directional forgetting, no stuck gate, b2_0 = 0.03; the rest as
    pt_str_default_config. Both: PT_ERR_ARG for a NULL cfg (the limits are checked by pt_str_init). */
pt_status pt_str_paper_config(pt_str_config *cfg, pt_real u_min_kpa, pt_real u_max_kpa);

/** SelfTuningController.for_seal()'s settings (SEAL_SETTINGS, issue 22: a sealed, lip-seal cylinder), the
    self-tuning-seal controller: pt_str_default_config with slow tracking by pulses on (pulse.on, a part of fine
    positioning: call pt_str_preview / pt_str_step_preview_n with the whole preview each sample) and the friction
    observer's tracking settings (on, the whole level while tracking, one sample of lead: the default's already).
    Feed pt_str_observe each sample. PT_ERR_ARG for a NULL cfg (the limits are checked by pt_str_init). */
pt_status pt_str_seal_config(pt_str_config *cfg, pt_real u_min_kpa, pt_real u_max_kpa);

/** Closed-loop polynomial of one complex-conjugate pole pair re +- j im: out[3] = 1 - 2 re z^-1 +
    (re^2 + im^2) z^-2 (|pole| must be < 1; not checked here). PT_ERR_ARG for a NULL out. */
pt_status pt_poly_pole_pair(pt_real re, pt_real im, pt_real out[3]);

/**
 * SelfTuningController(**cfg): fill *p and reset *s. *p and *s are written only on PT_OK.
 * PT_ERR_ARG when:
 *  - p, s or cfg is NULL; delay_samples > PT_MAX_DELAY (2);
 *  - u_min_kpa, u_max_kpa not finite or u_min_kpa >= u_max_kpa;
 *  - n_am < 2, n_ao < 1 or n_ao >= n_am; am[0..n_am-1] or ao[0..n_ao-1] not finite; am[0] or ao[0] != 1;
 *  - a1_0, b2_0 or balance0_kpa not finite, or b2_0 <= 0;
 *  - a bound pair (a1_lo, a1_hi), (b2_lo, b2_hi), (balance_lo_kpa, balance_hi_kpa) has a NaN or lo > hi;
 *    b2_lo <= 0; with project = 1, an initial estimate outside its bounds;
 *  - max_condition <= 0 or NaN; controller_radius outside (0, 1];
 *  - the robust band is not off (0, 0) and not 0 < lo <= 1 <= hi < inf;
 *  - stuck_gate_mm, cautious_step_mm, trust_travel_mm, cautious_seal_step_mm or start_hold_kpa < 0 or not
 *    finite;
 *  - preview_authority outside [0, 1] or NaN; preview_max_accel_mm < 0 or not finite; with preview,
 *    n_ao + 2 + delay_samples > PT_W (the jumps' history);
 *  - jump_spread_samples > 2, jump_spread_max_mm < 0 or NaN, or (preview) n_ao + 2 + delay_samples +
 *    jump_spread_samples - (jump_spread_samples + 1) / 2 > PT_W (the spread jumps' history, issue 22);
 *  - with friction.on, a friction setting pt_friction_params_ok refuses (c_up0, c_down0 outside [0, c_max],
 *    rate outside [0, 1], lead outside [0, 4], c_max, band, gate, ramp, track_gain or reversal < 0 or not
 *    finite, slew <= 0 or not finite); with observer.on, the same check of friction as if it were on, or
 *    observer.fraction < 0 or not finite, or observer.ts_s <= 0 or not finite;
 *  - with fine.on, a setting pt_fine_check refuses (FinePositioningConfig.check's ranges); with fine.on and
 *    pulse.on, one pt_pulse_check refuses;
 *  - pt_rls_init refuses forgetting (outside (0, 1]), covariance0 (not finite, asymmetric, not positive
 *    definite), max_trace (<= 0 other than PT_RLS_TRACE_N) or dead_zone_mm (< 0 or not finite).
 * PT_ERR_DEGREE when n_am > n, the Sylvester size (4..8, see pt_str_config); PT_ERR_DESIGN when
 * the initial estimates give a design the guards reject.
 * Stack: a pt_str_params, a pt_rls and a pt_str_work (about 3.2 KB in double, 1.9 KB in float; init only).
 */
pt_status pt_str_init(pt_str_params *p, pt_str *s, const pt_str_config *cfg);
/** Back to the initial estimates, covariance and design; histories and counters cleared. PT_ERR_ARG for NULL. */
pt_status pt_str_reset(const pt_str_params *p, pt_str *s);
/**
 * One sample (docs/control.md, "self-tuning step"; _kernels.str_step): RLS on eq. (11) with
 * regressor [y'(t-1), u'(t-2-d), 1] (13) and the applied command (unless the stuck gate skips it),
 * projection, redesign by eq. (15)
 * behind the guards, the two-degree-of-freedom anti-windup law, u' = sat(v + Bp) (eq. 3).
 * reference_mm, position_mm: this sample's r and y (mm). *u_prime_kpa: the command to apply (kPa,
 * balance included, clipped). PT_ERR_ARG (state and *u_prime_kpa untouched) when r or y is not finite
 * or a pointer is NULL. Call once per sample, at the sample instant, before writing the valves.
 */
pt_status pt_str_step(const pt_str_params *p, pt_str *s, pt_real reference_mm, pt_real position_mm,
                      pt_real *u_prime_kpa);
/** A sample passed without a measurement (an I/O miss): the next 2 + delay_samples pt_str_step calls make
    no estimator update (eq. 11 needs consecutive samples); estimates, design and the law's memory are kept.
    PT_ERR_ARG for NULL. */
pt_status pt_str_gap(pt_str *s);
/**
 * Issue 21: pt_str_step with the reference 2 + delay_samples samples ahead, reference_ahead_mm (used with
 * the preview: T = Am / b2 on its smooth part, its jumps through Ao G(1) / Ao(1)). NaN: none this sample,
 * the law without the preview (what pt_str_step does). PT_ERR_ARG as pt_str_step, also for an infinite
 * reference_ahead_mm.
 */
pt_status pt_str_step_preview(const pt_str_params *p, pt_str *s, pt_real reference_mm, pt_real reference_ahead_mm,
                              pt_real position_mm, pt_real *u_prime_kpa);
/**
 * Issue 21, the bumpless start: before the first step, the histories start at the measured position
 * (at rest there), and a finite balance_kpa (what the chambers hold, pt_held_balance_kpa) becomes the
 * balance in use (clipped to its bounds when projected) and the estimator's d = -b2 Bp. NaN: no pressure
 * information, the initial balance stays. Nothing happens after the first step. PT_ERR_ARG for NULL or a
 * non-finite position_mm.
 */
pt_status pt_str_start(const pt_str_params *p, pt_str *s, pt_real position_mm, pt_real balance_kpa);
/**
 * An approach ends (SelfTuningController.end_approach; the runtime's slide to a run's start with a session, issue
 * 22): the load slid at constant speed, direction +1 up / -1 down, the chambers at p1_kpa, p2_kpa on average over
 * the slide, friction_kpa the seal's sliding friction at that speed (kPa of u', a magnitude). At constant speed the
 * chambers carry the load and the friction (eqs. 1-3): the balance in use becomes pt_held_balance_kpa(p1, p2) -
 * direction x friction_kpa (clipped to its bounds when projected) and the estimator's d = -b2 Bp (eq. 12), as
 * pt_str_start sets them, at any sample. Vented or non-finite pressures, a non-finite friction or a direction
 * other than +-1: nothing changes (PT_OK). PT_ERR_ARG for NULL.
 */
pt_status pt_str_end_approach(const pt_str_params *p, pt_str *s, pt_real p1_kpa, pt_real p2_kpa, int direction,
                              pt_real friction_kpa);
/** The u' (kPa) the chambers hold: p1 - p2 / 1.1 (eqs. 1-3 inverted); NaN when both are below 10 kPa
    (vented: no information) or either is not finite. */
pt_real pt_held_balance_kpa(pt_real p1_kpa, pt_real p2_kpa);
/** The plant estimate (eqs. 7, 12): a1 (dimensionless), b2 (mm/kPa/sample^2), the balance in use (kPa).
    Any output pointer may be NULL; PT_ERR_ARG (nothing written) when p or s is NULL. */
pt_status pt_str_estimate(const pt_str_params *p, const pt_str *s, pt_real *a1, pt_real *b2, pt_real *balance_kpa);
/** The self-tuner's estimator (theta = [-a1, b2, d], eq. 14; P; the last update) as pt_rls_read reads it, for a
    caller that would otherwise reach into s->rls. PT_ERR_ARG (nothing written) for NULL. */
pt_status pt_str_rls(const pt_str_params *p, const pt_str *s, pt_rls_view *out);
/** T of the design in use, t[PT_W] (zero padded): Am / b2 with the preview (it acts on the reference ahead),
    else Ao G(1) / Ao(1) with the setpoint filter, else G.
    PT_ERR_ARG for NULL. */
pt_status pt_str_t_poly(const pt_str_params *p, const pt_str *s, pt_real t[PT_W]);


/* ---------------------------------------------------------------------------------------------- */
/* Supervisor checks: mirrors pneutune.runtime.supervisor.Supervisor (issue 5)                    */
/* ---------------------------------------------------------------------------------------------- */

/** Channels of the rig's analog inputs, in the order the supervisor checks them (SENSOR_ROLES). */
enum pt_channel {
    PT_CH_POSITION = 0, /**< LVDT position */
    PT_CH_P1 = 1,       /**< cap-side chamber pressure */
    PT_CH_P2 = 2,       /**< rod-side chamber pressure */
    PT_CH_FORCE = 3,    /**< load-cell force */
    PT_N_CHANNELS = 4   /**< number of channels */
};

/** A linear transducer with a conditioned voltage output (pneutune.devices.Transducer). */
typedef struct pt_transducer {
    pt_real lo;         /**< engineering value at v_lo_v (mm, kPa or N) */
    pt_real hi;         /**< engineering value at v_hi_v (mm, kPa or N) */
    pt_real v_lo_v;     /**< output voltage at lo (V) */
    pt_real v_hi_v;     /**< output voltage at hi (V) */
    pt_real v_margin_v; /**< tolerated over/under-range (V) before a reading is invalid; devices.py: 0.25 */
} pt_transducer;

/** 1 when volts is finite and inside [min(v_lo, v_hi) - margin, max(v_lo, v_hi) + margin], else 0
    (also for a NULL t). */
int pt_transducer_volts_valid(const pt_transducer *t, pt_real volts);
/** Engineering value (mm, kPa or N) for an output voltage (V); linear, no clipping. NaN for a NULL t. */
pt_real pt_transducer_from_volts(const pt_transducer *t, pt_real volts);

/** Why the supervisor tripped: the Python Trip.check names, in the order the checks run. */
typedef enum pt_trip {
    PT_TRIP_NONE = 0,         /**< healthy */
    PT_TRIP_WATCHDOG = 1,     /**< "watchdog": no valid I/O exchange for watchdog_timeout_s */
    PT_TRIP_SENSOR_NAN = 2,   /**< "sensor-nan": a channel's voltage is NaN or infinite */
    PT_TRIP_SENSOR_RANGE = 3, /**< "sensor-range": a voltage outside its span +- margin (wire break) */
    PT_TRIP_SENSOR_STUCK = 4, /**< "sensor-stuck": a voltage bit-identical for stuck_samples samples */
    PT_TRIP_STROKE = 5,       /**< "stroke": position outside the soft stroke limits */
    PT_TRIP_PRESSURE = 6,     /**< "pressure": p1 or p2 outside [p_min_kpa, p_max_kpa] */
    PT_TRIP_SUPPLY = 7,       /**< "supply": mean chamber pressure (p1 + p2/rod_gain)/2 below
                                   supply_check_fraction x Peq: eqs. (1)-(2) hold that mean at Peq
                                   whatever the command, so the supply is gone */
    PT_TRIP_ESTIMATOR = 8,    /**< "estimator": b2 <= 0, |a1| >= 1 or balance outside the valve span */
    PT_TRIP_ARG = 9           /**< "invalid-call" (C only): a check was called with a NULL pointer. Not
                                   latched (there may be no state to latch into), nothing written;
                                   like every trip, the caller drives the safe state */
} pt_trip;

/** A short constant name of a trip, equal to the Python Trip.check ("sensor-nan", ...); "ok" for none;
    "invalid-call" for PT_TRIP_ARG. Never NULL. */
const char *pt_trip_name(pt_trip t);

/** Supervisor thresholds (pneutune.runtime.config.SupervisorConfig); parameters, constant in a run. */
typedef struct pt_supervisor_config {
    pt_transducer sensor[PT_N_CHANNELS]; /**< scaling and valid span per channel, length PT_N_CHANNELS */
    pt_real stroke_min_mm;    /**< soft stroke limit, bottom (mm): stroke_margin_mm */
    pt_real stroke_max_mm;    /**< soft stroke limit, top (mm): stroke - stroke_margin_mm */
    pt_real p_min_kpa;        /**< lowest valid chamber pressure (kPa gauge); default -20 */
    pt_real p_max_kpa;        /**< highest valid chamber pressure (kPa gauge); default 580 */
    pt_real supply_check_fraction; /**< supply check: trip when (p1 + p2/rod_gain)/2 < this x Peq;
                                        default 0.5 (dimensionless) */
    pt_real p_eq_kpa;         /**< the valve map's Peq (kPa gauge), for the supply check */
    pt_real rod_gain;         /**< the valve map's rod-side gain (dimensionless), for the supply check */
    uint32_t stuck_samples;   /**< identical voltage for this many samples = stuck sensor; default 25 */
    pt_real watchdog_timeout_s; /**< no valid I/O for this long = trip (s); default 0.25 */
    uint32_t estimator_warmup_samples; /**< sane estimates before one becomes the safe balance; default 50 */
    pt_real balance_min_kpa;  /**< lowest sane balance estimate (kPa): the valve span's u_min_kpa */
    pt_real balance_max_kpa;  /**< highest sane balance estimate (kPa): the valve span's u_max_kpa */
} pt_supervisor_config;

/** Supervisor state: stuck detector, watchdog, latched trip, and the balance the safe state holds. */
typedef struct pt_supervisor {
    pt_real last_v[PT_N_CHANNELS];      /**< previous voltage of each channel (V), length PT_N_CHANNELS */
    uint32_t same_count[PT_N_CHANNELS]; /**< samples in a row each channel read exactly last_v (1 = just changed) */
    uint32_t have_last;                 /**< bit c set: last_v[c] holds a reading (none after reset) */
    pt_real last_good_io_s;             /**< clock time of the last valid I/O exchange (s) */
    uint32_t watchdog_armed;            /**< 1 once last_good_io_s holds a time */
    uint32_t io_misses;                 /**< failed exchanges so far */
    uint32_t sane_estimates;            /**< sane estimates seen so far */
    pt_real safe_balance_kpa;           /**< balance (kPa) the safe state holds now: the initial one until
                                             estimator_warmup_samples sane estimates, then the latest sane one */
    pt_trip trip;                       /**< latched first trip (PT_TRIP_NONE while healthy) */
    int32_t trip_channel;               /**< pt_channel of a sensor trip; -1 otherwise */
    pt_real trip_value;                 /**< the offending value: volts, mm, kPa, or the estimate */
    pt_real trip_time_s;                /**< run time of the sample that tripped (s) */
} pt_supervisor;

/**
 * Fill *cfg with pneutune's defaults: the transducers of pneutune.devices (LVDT +-150 mm on +-10 V,
 * pressure 0-600 kPa on 1-5 V, force +-890 N on +-10 V), SupervisorConfig's thresholds, soft stroke
 * limits [1, stroke_mm - 1] mm, and from vm the balance span (u_min_kpa..u_max_kpa), Peq and the rod
 * gain. PT_ERR_ARG (*cfg untouched) if cfg or vm is NULL, or stroke_mm is not finite or <= 2 mm (the two
 * 1 mm margins leave no stroke).
 */
pt_status pt_supervisor_config_default(pt_supervisor_config *cfg, const pt_valve_params *vm, pt_real stroke_mm);
/** Forget everything; the safe state holds initial_balance_kpa (kPa) until an estimate is validated.
    PT_ERR_ARG (nothing written) for a NULL s or a non-finite balance. */
pt_status pt_supervisor_reset(pt_supervisor *s, pt_real initial_balance_kpa);

/** Arm the watchdog: its timeout counts from now_s (clock s). PT_ERR_ARG for a NULL s or a non-finite now_s. */
pt_status pt_supervisor_io_start(pt_supervisor *s, pt_real now_s);
/** A valid exchange at now_s (clock s). PT_ERR_ARG for a NULL s or a non-finite now_s. */
pt_status pt_supervisor_io_ok(pt_supervisor *s, pt_real now_s);
/** A failed exchange at now_s: trips PT_TRIP_WATCHDOG once none succeeded for watchdog_timeout_s.
    Returns the latched trip (PT_TRIP_NONE while healthy); PT_TRIP_ARG (nothing written) when cfg or s
    is NULL. A NaN now_s counts as silence (trips at once). */
pt_trip pt_supervisor_io_failed(const pt_supervisor_config *cfg, pt_supervisor *s, pt_real now_s, pt_real time_s);

/**
 * One sample's measurement checks, in Python's order: per channel (position, p1, p2, force) NaN,
 * range, stuck; then the stroke limits on position_mm; the pressure limits on p1, then p2; then the
 * supply check.
 * volts: raw channel voltages (V), length PT_N_CHANNELS; position_mm, p1_kpa, p2_kpa: the engineering
 * values the backend derived from them (the position carries the rig's zero offset, so it is passed,
 * not recomputed). Returns the latched trip: the first failure latches and later calls return it.
 * PT_TRIP_ARG (nothing written) when cfg, s or volts is NULL.
 */
pt_trip pt_supervisor_check_measurement(const pt_supervisor_config *cfg, pt_supervisor *s,
                                        const pt_real volts[PT_N_CHANNELS], pt_real position_mm, pt_real p1_kpa,
                                        pt_real p2_kpa, pt_real time_s);

/** Estimator sanity: b2 > 0, |a1| < 1, balance inside [balance_min_kpa, balance_max_kpa] (NaN fails).
    A sane estimate after estimator_warmup_samples sane ones becomes s->safe_balance_kpa.
    Returns the latched trip; PT_TRIP_ARG (nothing written) when cfg or s is NULL. */
pt_trip pt_supervisor_check_estimate(const pt_supervisor_config *cfg, pt_supervisor *s, pt_real a1, pt_real b2,
                                     pt_real balance_kpa, pt_real time_s);

#ifdef __cplusplus
}
#endif

#endif /* PNEUTUNE_H */
