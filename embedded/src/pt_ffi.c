/*
 * pt_ffi.c -- flat entry points for the Python binding (pneutune.embedded) and the benchmark loop.
 *
 * Not part of the firmware core (a project drops in pneutune.h and the core's pt_*.c files only). Everything here
 * takes and returns double and opaque pointers, so the binding (cffi ABI mode) needs no struct
 * layouts and the same binding drives the double and the float build of the core. The caller
 * allocates pt_ffi_sizeof(...) bytes for each object (suitably aligned: Python's ffi.new is).
 */
#define _POSIX_C_SOURCE 199309L /* clock_gettime for pt_bench_str */
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include <time.h>

#include "pneutune.h"

/* Every function here is exported; prototypes keep -Wmissing-prototypes quiet. */
size_t pt_ffi_sizeof(int what);
int pt_ffi_str_init(void *params, void *state, const double *am, unsigned n_am, const double *ao, unsigned n_ao,
                    const double *x, unsigned n_x, const int *flags, unsigned n_flags);
void pt_ffi_str_reset(const void *params, void *state);
void pt_ffi_str_gap(void *state);
int pt_ffi_str_step(const void *params, void *state, double reference_mm, double position_mm, double *u_prime_kpa);
int pt_ffi_str_step_preview(const void *params, void *state, double reference_mm, double reference_ahead_mm,
                            double position_mm, double *u_prime_kpa);
int pt_ffi_str_step_preview_n(const void *params, void *state, double reference_mm, const double *reference_ahead_mm,
                              unsigned n_ahead, double position_mm, double *u_prime_kpa);
int pt_ffi_str_start(const void *params, void *state, double position_mm, double balance_kpa);
int pt_ffi_str_end_approach(const void *params, void *state, double p1_kpa, double p2_kpa, int direction,
                            double friction_kpa);
double pt_ffi_held_balance_kpa(double p1_kpa, double p2_kpa);
int pt_ffi_str_observe(const void *params, void *state, double position_mm, double p1_kpa, double p2_kpa);
int pt_ffi_str_run(const void *params, void *state, const double *reference_mm, const double *position_mm, size_t n,
                   double *u_prime_kpa, double *readout, size_t readout_stride);
void pt_ffi_str_read(const void *params, const void *state, double *out);
void pt_ffi_str_params_read(const void *params, double *out);
double pt_bench_str(const void *params, void *state, const double *reference_mm, const double *position_mm, size_t n,
                    size_t repeats, double *checksum);

/* pt_ffi_sizeof codes (pneutune/embedded/_ffi.py SIZEOF_*) */
enum {
    FFI_REAL = 0, FFI_STR_PARAMS = 1, FFI_STR = 2, FFI_RLS_PARAMS = 3, FFI_RLS = 4, FFI_READOUT = 5, FFI_W = 6,
    FFI_MAX_DELAY = 7, FFI_N_X = 8, FFI_N_FLAGS = 9, FFI_PARAMS_READOUT = 10, FFI_STR_WORK = 11
};

/* pt_ffi_str_init's packing of a SelfTuningConfig: x[] (the real settings) and flags[] (the integer ones), their
   X_ / FL_ enums and the X-macros that unpack them, all generated from the Python table
   (pneutune.embedded.config_fields, embedded/tools/gen_config_fields.py); the lengths are checked, n_x == X_N,
   n_flags == FL_N. */
#include "pt_config_fields.h"

/* Layout of pt_ffi_str_read's output (kept in step with pneutune/embedded/_ffi.py READOUT, checked there). */
enum {
    RO_A1 = 0, RO_B2, RO_BAL, RO_F0, RO_G0 = RO_F0 + PT_W, RO_T0 = RO_G0 + PT_W, RO_KAPPA = RO_T0 + PT_W,
    RO_DESIGN_OK, RO_ACCEPTED, RO_REJECTED, RO_REASON, RO_K, RO_TH0, RO_P00 = RO_TH0 + 3, /* 9 entries of P */
    RO_ERROR = RO_P00 + 9, RO_PRED, RO_GAIN0, RO_NUPD = RO_GAIN0 + 3, RO_NSKIP, RO_NRESET, RO_NCLAMP, RO_V0,
    RO_LAST_REJECT_K, RO_WINDOW, RO_GATED, RO_FR_DIR, RO_FR_CU, RO_FR_CD, RO_FR_COMP, RO_FR_EXTRA,
    RO_FINE_MODE, RO_FINE_PULSES, RO_FINE_H_UP, RO_FINE_H_DN, RO_OBS_COULOMB, RO_PULSE_ACTIVE, RO_PULSE_PULSES,
    RO_PULSE_H_UP, RO_PULSE_H_DN, RO_N
};

/* Layout of pt_ffi_str_params_read's output: the x and flags packing as the C parameters hold it, then
   Am and Ao (PT_W each) and the lengths of F and G. */
enum { PR_X = 0, PR_FLAGS = X_N, PR_AM = X_N + FL_N, PR_AO = PR_AM + PT_W, PR_N_F = PR_AO + PT_W, PR_N_G, PR_N };

size_t pt_ffi_sizeof(int what)
{
    switch (what) {
    case FFI_REAL: return sizeof(pt_real);
    case FFI_STR_PARAMS: return sizeof(pt_str_params);
    case FFI_STR: return sizeof(pt_str);
    case FFI_RLS_PARAMS: return sizeof(pt_rls_params);
    case FFI_RLS: return sizeof(pt_rls);
    case FFI_READOUT: return (size_t)RO_N;
    case FFI_W: return (size_t)PT_W;
    case FFI_MAX_DELAY: return (size_t)PT_MAX_DELAY;
    case FFI_N_X: return (size_t)X_N;
    case FFI_N_FLAGS: return (size_t)FL_N;
    case FFI_PARAMS_READOUT: return (size_t)PR_N;
    case FFI_STR_WORK: return sizeof(pt_str_work);
    default: return 0;
    }
}

int pt_ffi_str_init(void *params, void *state, const double *am, unsigned n_am, const double *ao, unsigned n_ao,
                    const double *x, unsigned n_x, const int *flags, unsigned n_flags)
{
    pt_str_config c;
    unsigned i;
    if (n_x != (unsigned)X_N || n_flags != (unsigned)FL_N) return PT_ERR_ARG; /* packing out of step */
    if (n_am > PT_STR_MAX_AM || n_ao > PT_STR_MAX_AO) return PT_ERR_DEGREE;
    if (flags[FL_DELAY_SAMPLES] < 0) return PT_ERR_ARG;
    /* issue 22: fine positioning's whole-number settings, before the casts to uint32_t */
    if (!(x[X_FINE_REST_SAMPLES] >= 0.0 && x[X_FINE_REST_SAMPLES] <= 1e6 && x[X_FINE_PULSE_SAMPLES] >= 0.0 &&
          x[X_FINE_PULSE_SAMPLES] <= 1e6 && x[X_FINE_STUCK_EVIDENCE] >= 0.0 && x[X_FINE_STUCK_EVIDENCE] <= 1e6 &&
          x[X_FINE_FREE_EVIDENCE] >= 0.0 && x[X_FINE_FREE_EVIDENCE] <= 1e6 &&
          x[X_FINE_SETTLE_MAX_SAMPLES] >= 0.0 && x[X_FINE_SETTLE_MAX_SAMPLES] <= 1e6 && x[X_FINE_MEMORY] >= 0.0 &&
          x[X_FINE_MEMORY] <= 1e6 && x[X_FINE_RAMP_SAMPLES] >= 0.0 && x[X_FINE_RAMP_SAMPLES] <= 1e6 &&
          x[X_FINE_RISE_SAMPLES] >= 0.0 && x[X_FINE_RISE_SAMPLES] <= 1e6))
        return PT_ERR_ARG;
    /* issue 22: slow tracking by pulses' whole-number settings, before the casts to uint32_t */
    if (!(x[X_FINE_TRACK_WINDOW] >= 0.0 && x[X_FINE_TRACK_WINDOW] <= 1e6 && x[X_FINE_TRACK_LEAD_SAMPLES] >= 0.0 &&
          x[X_FINE_TRACK_LEAD_SAMPLES] <= 1e6))
        return PT_ERR_ARG;
    /* issue 22: the spread jumps' whole number, before the cast to uint32_t */
    if (!(x[X_JUMP_SPREAD_SAMPLES] >= 0.0 && x[X_JUMP_SPREAD_SAMPLES] <= 1e6)) return PT_ERR_ARG;
    /* the start's whole numbers (issue 21's wait_target, hold_start), before the casts to uint32_t */
    if (!(x[X_FINE_WAIT_TARGET] >= 0.0 && x[X_FINE_WAIT_TARGET] <= 1e6 && x[X_FINE_HOLD_START] >= 0.0 &&
          x[X_FINE_HOLD_START] <= 1e6))
        return PT_ERR_ARG;
    /* Every member is set here: Am, Ao, and the table's (tests/embedded checks it covers pt_str_config). */
    memset(&c, 0, sizeof c);
    for (i = 0; i < n_am; ++i) c.am[i] = (pt_real)am[i];
    c.n_am = n_am;
    for (i = 0; i < n_ao; ++i) c.ao[i] = (pt_real)ao[i];
    c.n_ao = n_ao;
#define PT_UNPACK_X(id, member, type, name) c.member = (type)x[X_##id];
#define PT_UNPACK_FLAG(id, member, type, name) c.member = (type)flags[FL_##id];
    PT_CONFIG_X_FIELDS(PT_UNPACK_X)
    PT_CONFIG_FLAG_FIELDS(PT_UNPACK_FLAG)
#undef PT_UNPACK_X
#undef PT_UNPACK_FLAG
    return (int)pt_str_init((pt_str_params *)params, (pt_str *)state, &c);
}

void pt_ffi_str_params_read(const void *params, double *out)
{
    /* The settings back from the C parameters (physical units; a1_0, b2_0, the a1/b2 bounds and the
       covariance are held normalised, so they come back to rounding). Bounds read inf when project = 0. */
    const pt_str_params *p = (const pt_str_params *)params;
    const pt_rls_params *r = &p->rls;
    int i, j;
    out[PR_X + X_U_MIN_KPA] = (double)p->u_min_kpa;
    out[PR_X + X_U_MAX_KPA] = (double)p->u_max_kpa;
    out[PR_X + X_A1_0] = (double)(-(r->s[0] * r->theta0[0]));
    out[PR_X + X_B2_0] = (double)(r->s[1] * r->theta0[1]);
    out[PR_X + X_BALANCE0_KPA] = (double)p->balance0_kpa;
    out[PR_X + X_FORGETTING] = (double)r->lambda;
    out[PR_X + X_MAX_TRACE] = (double)r->max_trace;
    out[PR_X + X_DEAD_ZONE_MM] = (double)r->dead_zone;
    out[PR_X + X_A1_LO] = (double)(-(r->hi[0] * r->s[0]));
    out[PR_X + X_A1_HI] = (double)(-(r->lo[0] * r->s[0]));
    out[PR_X + X_B2_LO] = (double)(r->lo[1] * r->s[1]);
    out[PR_X + X_B2_HI] = (double)(r->hi[1] * r->s[1]);
    out[PR_X + X_BALANCE_LO_KPA] = (double)p->balance_lo_kpa;
    out[PR_X + X_BALANCE_HI_KPA] = (double)p->balance_hi_kpa;
    out[PR_X + X_MAX_CONDITION] = (double)p->max_condition;
    out[PR_X + X_CONTROLLER_RADIUS] = (double)p->radius;
    out[PR_X + X_ROBUST_BAND_LO] = (double)p->band_lo;
    out[PR_X + X_ROBUST_BAND_HI] = (double)p->band_hi;
    out[PR_X + X_STUCK_GATE_MM] = (double)p->stuck_gate;
    out[PR_X + X_CAUTIOUS_STEP_MM] = (double)p->slew;
    out[PR_X + X_TRUST_TRAVEL_MM] = (double)p->trust_travel;
    out[PR_X + X_PREVIEW_AUTHORITY] = (double)p->authority;
    out[PR_X + X_PREVIEW_MAX_ACCEL_MM] = (double)p->max_accel;
    for (i = 0; i < 3; ++i)
        for (j = 0; j < 3; ++j) out[PR_X + X_COV00 + 3 * i + j] = (double)(r->p0[i][j] * (r->s[i] * r->s[j]));
    out[PR_FLAGS + FL_DIRECTIONAL] = (double)r->directional;
    out[PR_FLAGS + FL_PROJECT] = (double)r->project;
    out[PR_FLAGS + FL_NYQUIST_ZERO] = (double)p->nyquist_zero;
    out[PR_FLAGS + FL_ANTI_WINDUP] = (double)p->anti_windup;
    out[PR_FLAGS + FL_DELAY_SAMPLES] = (double)p->delay;
    out[PR_FLAGS + FL_INTEGRAL] = (double)p->integral;
    out[PR_FLAGS + FL_SETPOINT_FILTER] = (double)p->setpoint_filter;
    out[PR_FLAGS + FL_PREVIEW] = (double)p->preview;
    out[PR_FLAGS + FL_FRICTION] = (double)p->friction.on;
    out[PR_X + X_FRICTION_C_UP0_KPA] = (double)p->friction.c_up0;
    out[PR_X + X_FRICTION_C_DOWN0_KPA] = (double)p->friction.c_down0;
    out[PR_X + X_FRICTION_RATE] = (double)p->friction.rate;
    out[PR_X + X_FRICTION_BAND_MM] = (double)p->friction.band;
    out[PR_X + X_FRICTION_GATE_MM] = (double)p->friction.gate;
    out[PR_X + X_FRICTION_MAX_KPA] = (double)p->friction.c_max;
    out[PR_X + X_FRICTION_SLEW_KPA] = (double)p->friction.slew;
    out[PR_X + X_FRICTION_RAMP_KPA] = (double)p->friction.ramp;
    out[PR_X + X_FRICTION_LEAD] = (double)p->friction.lead;
    out[PR_X + X_FRICTION_TRACK_GAIN] = (double)p->friction.track_gain;
    out[PR_X + X_FRICTION_REVERSAL_MM] = (double)p->friction.reversal;
    out[PR_FLAGS + FL_FINE_POSITIONING] = (double)p->fine.on;
    out[PR_FLAGS + FL_HANDBACK_ENDS_CAUTION] = (double)p->handback; /* issue 22: seal_caution */
    out[PR_FLAGS + FL_CAUTIOUS_SEAL_HOLD] = (double)p->seal_hold;    /* a seal's caution holds the estimator */
    out[PR_X + X_FINE_BAND_MM] = (double)p->fine.band_mm;
    out[PR_X + X_FINE_RANGE_MM] = (double)p->fine.range_mm;
    out[PR_X + X_FINE_EXIT_MM] = (double)p->fine.exit_mm;
    out[PR_X + X_FINE_REST_SAMPLES] = (double)p->fine.rest_samples;
    out[PR_X + X_FINE_REST_PTP_MM] = (double)p->fine.rest_ptp_mm;
    out[PR_X + X_FINE_DETECT_MM] = (double)p->fine.detect_mm;
    out[PR_X + X_FINE_SLEW_KPA] = (double)p->fine.slew_kpa;
    out[PR_X + X_FINE_PULSE_SAMPLES] = (double)p->fine.pulse_samples;
    out[PR_X + X_FINE_H0_KPA] = (double)p->fine.h0_kpa;
    out[PR_X + X_FINE_GROW] = (double)p->fine.grow;
    out[PR_X + X_FINE_STEP_KPA] = (double)p->fine.step_kpa;
    out[PR_X + X_FINE_MAX_UP_KPA] = (double)p->fine.max_up_kpa;
    out[PR_X + X_FINE_MAX_DOWN_KPA] = (double)p->fine.max_down_kpa;
    out[PR_X + X_FINE_SLOPE_PER_KPA] = (double)p->fine.slope_per_kpa;
    out[PR_X + X_FINE_MAX_KPA] = (double)p->fine.max_kpa;
    out[PR_X + X_FINE_AIM] = (double)p->fine.aim;
    out[PR_X + X_FINE_STUCK_DU_KPA] = (double)p->fine.stuck_du_kpa;
    out[PR_X + X_FINE_STUCK_EVIDENCE] = (double)p->fine.stuck_evidence;
    out[PR_X + X_FINE_FREE_EVIDENCE] = (double)p->fine.free_evidence;
    out[PR_X + X_FINE_FREE_PASS_MM] = (double)p->fine.free_pass_mm;
    out[PR_X + X_FINE_SETTLE_MAX_SAMPLES] = (double)p->fine.settle_max_samples;
    out[PR_X + X_FINE_KICK] = (double)p->fine.kick;
    out[PR_X + X_FINE_MAX_MOVE_MM] = (double)p->fine.max_move_mm;
    out[PR_X + X_FINE_FAR_AIM] = (double)p->fine.far_aim;
    out[PR_X + X_FINE_MEMORY] = (double)p->fine.memory;
    out[PR_X + X_FINE_RANGE_STEP] = (double)p->fine.range_step;
    out[PR_FLAGS + FL_FRICTION_OBSERVER] = (double)p->observer.on; /* issue 22: pt_observer.c */
    out[PR_X + X_OBSERVER_FRACTION] = (double)p->observer.fraction;
    out[PR_X + X_OBSERVER_SAMPLE_TIME_S] = (double)p->observer.ts_s;
    out[PR_FLAGS + FL_TRACK_SLOW] = (double)p->pulse.on; /* issue 22: slow tracking by pulses */
    out[PR_X + X_FINE_TRACK_SPEED_MM] = (double)p->pulse.speed_mm;
    out[PR_X + X_FINE_TRACK_WINDOW] = (double)p->pulse.window;
    out[PR_X + X_FINE_TRACK_LEAD_SAMPLES] = (double)p->pulse.lead_samples;
    out[PR_X + X_FINE_TRACK_ENTER_MM] = (double)p->pulse.enter_mm;
    out[PR_X + X_FINE_TRACK_TOL_MM] = (double)p->pulse.tol_mm;
    out[PR_X + X_FINE_TRACK_REST_PTP_MM] = (double)p->pulse.rest_ptp_mm;
    out[PR_X + X_FINE_TRACK_AIM] = (double)p->pulse.aim;
    out[PR_X + X_FINE_TRACK_MAX_MOVE_MM] = (double)p->pulse.max_move_mm;
    out[PR_X + X_FINE_TRACK_EXIT_MM] = (double)p->pulse.exit_mm;
    out[PR_X + X_FINE_TRACK_MAX_UP_KPA] = (double)p->pulse.max_up_kpa;
    out[PR_X + X_FINE_ENTRY_FLOOR] = (double)p->fine.entry_floor;
    out[PR_X + X_FINE_STOP_MM] = (double)p->fine.stop_mm;
    out[PR_X + X_FINE_RAMP_SAMPLES] = (double)p->fine.ramp_samples;
    out[PR_X + X_FINE_FAR_UP_KPA] = (double)p->fine.far_up_kpa;
    out[PR_X + X_FINE_FAR_UP_MM] = (double)p->fine.far_up_mm;
    out[PR_X + X_FINE_FIRST_MOVE_MM] = (double)p->fine.first_move_mm;
    out[PR_X + X_FINE_CLIMB] = (double)p->fine.climb;
    out[PR_X + X_FINE_RISE_SAMPLES] = (double)p->fine.rise_samples;
    out[PR_X + X_FINE_BRACKET_MM] = (double)p->fine.bracket_mm;
    out[PR_X + X_FINE_FAR_WIDE_SAMPLES] = (double)p->fine.far_wide_samples;
    out[PR_X + X_FINE_FAR_WIDE_MM] = (double)p->fine.far_wide_mm;
    out[PR_X + X_START_HOLD_KPA] = (double)p->start_hold_kpa;
    out[PR_X + X_CAUTIOUS_SEAL_STEP_MM] = (double)p->seal_slew; /* the caution's slew once a seal is known */
    out[PR_X + X_FINE_JUMP_BALANCE] = (double)p->fine.jump_balance;
    out[PR_X + X_FINE_QUIET_MM] = (double)p->fine.quiet_mm;
    out[PR_X + X_FINE_QUIET_SIGMAS] = (double)p->fine.quiet_sigmas;
    out[PR_X + X_FINE_WAIT_TARGET] = (double)p->fine.wait_target; /* issue 21's start acceptance */
    out[PR_X + X_JUMP_SPREAD_SAMPLES] = (double)p->jump_spread; /* issue 22: the law's jumps spread */
    out[PR_X + X_JUMP_SPREAD_MAX_MM] = (double)p->jump_spread_max;
    out[PR_X + X_FINE_HOLD_START] = (double)p->fine.hold_start;
    out[PR_X + X_FINE_ENTRY_JUMP_KPA] = (double)p->fine.entry_jump_kpa; /* the entry's hold from an acted command */
    out[PR_X + X_FINE_DRIFT_SIGMAS] = (double)p->fine.drift_sigmas; /* the done hold's drift from the noise */
    out[PR_X + X_FINE_LEVEL_STEP_KPA] = (double)p->fine.level_step_kpa; /* a pulse back's raise, unlearnt level */
    for (i = 0; i < PT_W; ++i) {
        out[PR_AM + i] = (double)p->am[i];
        out[PR_AO + i] = (double)p->ao[i];
    }
    out[PR_N_F] = (double)p->n_f;
    out[PR_N_G] = (double)p->n_g;
}

void pt_ffi_str_reset(const void *params, void *state)
{
    pt_str_reset((const pt_str_params *)params, (pt_str *)state);
}

void pt_ffi_str_gap(void *state)
{
    pt_str_gap((pt_str *)state);
}

int pt_ffi_str_step(const void *params, void *state, double reference_mm, double position_mm, double *u_prime_kpa)
{
    pt_real u = 0;
    pt_status st = pt_str_step((const pt_str_params *)params, (pt_str *)state, (pt_real)reference_mm,
                               (pt_real)position_mm, &u);
    if (st == PT_OK) *u_prime_kpa = (double)u;
    return (int)st;
}

int pt_ffi_str_step_preview(const void *params, void *state, double reference_mm, double reference_ahead_mm,
                            double position_mm, double *u_prime_kpa)
{
    pt_real u = 0;
    pt_status st = pt_str_step_preview((const pt_str_params *)params, (pt_str *)state, (pt_real)reference_mm,
                                       (pt_real)reference_ahead_mm, (pt_real)position_mm, &u);
    if (st == PT_OK) *u_prime_kpa = (double)u;
    return (int)st;
}

int pt_ffi_str_step_preview_n(const void *params, void *state, double reference_mm, const double *reference_ahead_mm,
                              unsigned n_ahead, double position_mm, double *u_prime_kpa)
{
    pt_real u = 0, ahead[PT_PULSE_MAX_AHEAD];
    pt_status st;
    unsigned i;
    if (n_ahead > PT_PULSE_MAX_AHEAD || (n_ahead > 0u && reference_ahead_mm == NULL)) return (int)PT_ERR_ARG;
    for (i = 0; i < n_ahead; ++i) ahead[i] = (pt_real)reference_ahead_mm[i];
    st = pt_str_step_preview_n((const pt_str_params *)params, (pt_str *)state, (pt_real)reference_mm, ahead,
                               (uint32_t)n_ahead, (pt_real)position_mm, &u);
    if (st == PT_OK) *u_prime_kpa = (double)u;
    return (int)st;
}

int pt_ffi_str_start(const void *params, void *state, double position_mm, double balance_kpa)
{
    return (int)pt_str_start((const pt_str_params *)params, (pt_str *)state, (pt_real)position_mm,
                             (pt_real)balance_kpa);
}

int pt_ffi_str_end_approach(const void *params, void *state, double p1_kpa, double p2_kpa, int direction,
                            double friction_kpa)
{
    return (int)pt_str_end_approach((const pt_str_params *)params, (pt_str *)state, (pt_real)p1_kpa, (pt_real)p2_kpa,
                                    direction, (pt_real)friction_kpa);
}

double pt_ffi_held_balance_kpa(double p1_kpa, double p2_kpa)
{
    return (double)pt_held_balance_kpa((pt_real)p1_kpa, (pt_real)p2_kpa);
}

int pt_ffi_str_observe(const void *params, void *state, double position_mm, double p1_kpa, double p2_kpa)
{
    return (int)pt_str_observe((const pt_str_params *)params, (pt_str *)state, (pt_real)position_mm, (pt_real)p1_kpa,
                               (pt_real)p2_kpa);
}

void pt_ffi_str_read(const void *params, const void *state, double *out)
{
    const pt_str_params *p = (const pt_str_params *)params;
    const pt_str *s = (const pt_str *)state;
    pt_real a1, b2, bal, t[PT_W];
    pt_rls_view e; /* the estimator through its accessor, not s->rls's normalised fields */
    int i;
    pt_str_estimate(p, s, &a1, &b2, &bal);
    pt_str_rls(p, s, &e);
    pt_str_t_poly(p, s, t);
    out[RO_A1] = (double)a1;
    out[RO_B2] = (double)b2;
    out[RO_BAL] = (double)bal;
    for (i = 0; i < PT_W; ++i) {
        out[RO_F0 + i] = (double)s->f[i];
        out[RO_G0 + i] = (double)s->g[i];
        out[RO_T0 + i] = (double)t[i];
    }
    for (i = 0; i < 3; ++i) {
        out[RO_TH0 + i] = (double)e.theta[i];
        out[RO_GAIN0 + i] = (double)e.gain[i];
    }
    for (i = 0; i < 9; ++i) out[RO_P00 + i] = (double)e.covariance[i];
    out[RO_KAPPA] = (double)s->kappa;
    out[RO_DESIGN_OK] = (double)s->design_ok;
    out[RO_ACCEPTED] = (double)s->accepted;
    out[RO_REJECTED] = (double)s->rejected;
    out[RO_REASON] = (double)s->reason;
    out[RO_K] = (double)s->k;
    out[RO_ERROR] = (double)e.error;
    out[RO_PRED] = (double)e.prediction;
    out[RO_NUPD] = (double)e.n_updates;
    out[RO_NSKIP] = (double)e.n_skipped;
    out[RO_NRESET] = (double)e.n_resets;
    out[RO_NCLAMP] = (double)e.n_trace_clamps;
    out[RO_V0] = (double)s->v0_kpa;
    out[RO_LAST_REJECT_K] = (double)s->last_rejected_k;
    out[RO_WINDOW] = (double)s->window;
    out[RO_GATED] = (double)s->gated;
    out[RO_FR_DIR] = (double)s->friction.direction;
    out[RO_FR_CU] = (double)s->friction.c_up;
    out[RO_FR_CD] = (double)s->friction.c_down;
    out[RO_FR_COMP] = (double)s->friction.comp;
    out[RO_FR_EXTRA] = (double)s->friction.extra;
    out[RO_FINE_MODE] = (double)s->fine.mode;
    out[RO_FINE_PULSES] = (double)s->fine.pulses;
    out[RO_FINE_H_UP] = (double)s->fine.h[0];
    out[RO_FINE_H_DN] = (double)s->fine.h[1];
    out[RO_OBS_COULOMB] = (double)s->observer.coulomb_kpa;
    out[RO_PULSE_ACTIVE] = (double)s->pulse.active; /* issue 22: slow tracking by pulses */
    out[RO_PULSE_PULSES] = (double)s->pulse.pulses;
    out[RO_PULSE_H_UP] = (double)s->pulse.h[0];
    out[RO_PULSE_H_DN] = (double)s->pulse.h[1];
}

/*
 * n steps on recorded r, y (mm); u_prime_kpa[n] receives each command; readout (may be NULL) receives
 * pt_ffi_str_read after every step, readout_stride doubles apart. Returns the first error status, or 0.
 */
int pt_ffi_str_run(const void *params, void *state, const double *reference_mm, const double *position_mm, size_t n,
                   double *u_prime_kpa, double *readout, size_t readout_stride)
{
    size_t k;
    for (k = 0; k < n; ++k) {
        int st = pt_ffi_str_step(params, state, reference_mm[k], position_mm[k], &u_prime_kpa[k]);
        if (st != 0) return st;
        if (readout != NULL) pt_ffi_str_read(params, state, readout + k * readout_stride);
    }
    return 0;
}

/*
 * The benchmark loop, timed inside C: `repeats` passes over n recorded samples (r, y in mm, converted
 * to pt_real beforehand so the loop times pt_str_step alone), the controller reset before each pass.
 * Returns the mean ns per pt_str_step; *checksum gets the sum of all commands (keeps the work live).
 */
double pt_bench_str(const void *params, void *state, const double *reference_mm, const double *position_mm, size_t n,
                    size_t repeats, double *checksum)
{
    enum { CHUNK = 256 };
    pt_real r[CHUNK], y[CHUNK];
    const pt_str_params *p = (const pt_str_params *)params;
    pt_str *s = (pt_str *)state;
    struct timespec t0, t1;
    double total_ns = 0.0, sum = 0.0;
    size_t rep, k0, k;
    for (rep = 0; rep < repeats; ++rep) {
        pt_str_reset(p, s);
        for (k0 = 0; k0 < n; k0 += CHUNK) {
            size_t m = (n - k0 < CHUNK) ? n - k0 : CHUNK;
            pt_real u = 0;
            for (k = 0; k < m; ++k) {
                r[k] = (pt_real)reference_mm[k0 + k];
                y[k] = (pt_real)position_mm[k0 + k];
            }
            clock_gettime(CLOCK_MONOTONIC, &t0);
            for (k = 0; k < m; ++k) {
                (void)pt_str_step(p, s, r[k], y[k], &u);
                sum += (double)u;
            }
            clock_gettime(CLOCK_MONOTONIC, &t1);
            total_ns += (double)(t1.tv_sec - t0.tv_sec) * 1e9 + (double)(t1.tv_nsec - t0.tv_nsec);
        }
    }
    if (checksum != NULL) *checksum = sum;
    return (n * repeats > 0) ? total_ns / (double)(n * repeats) : 0.0;
}
