/*
 * pt_internal.h -- what the files of the C core share and a caller never sees (not installed, not part of the
 * API: include/pneutune.h is the one public header).
 *
 * The core is one file per group (as CMSIS-DSP is): pt_util.c (version, status names), pt_valves.c (valve
 * mapping, eqs. 1-3), pt_poly.c (LU, Diophantine equation 15, conditioning, Schur test), pt_rls.c (the
 * estimator), pt_str.c (the self-tuner), pt_friction.c (seal-friction compensation), pt_supervisor.c (the
 * supervisor's checks). A firmware project compiles them all (embedded/README.md).
 */
#ifndef PT_INTERNAL_H
#define PT_INTERNAL_H

#include <math.h>

#include "pneutune.h"

/* Math of pt_real's width: the float build never promotes to double (-Wdouble-promotion). */
#ifdef PT_REAL_FLOAT
#define PT_FABS fabsf
#define PT_SQRT sqrtf
#define PT_INF HUGE_VALF
#else
#define PT_INF HUGE_VAL
#define PT_FABS fabs
#define PT_SQRT sqrt
#endif

/* isfinite is a C99 <math.h> macro: works for float and double without a libc call. */
#define PT_FINITE(x) (isfinite(x))

/* Python's max(a, b) returns a unless b > a; min(a, b) returns a unless b < a. Copied exactly so
   that NaN handling and ties behave as the reference does. */
static inline pt_real py_max(pt_real a, pt_real b) { return (b > a) ? b : a; }
static inline pt_real py_min(pt_real a, pt_real b) { return (b < a) ? b : a; }

/* 1 when every p[i] is finite (pt_poly.c's argument checks, pt_str_init's Am and Ao). */
static inline int all_finite(const pt_real *p, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i)
        if (!PT_FINITE(p[i])) return 0;
    return 1;
}

/* Shared between the core's files, external but no API; renamed in the float build like the API (the precision
   guard: both builds link into one program). */
#ifdef PT_REAL_FLOAT
#define pt_rls_update_core pt_rls_update_core_f32
#define pt_friction_params_ok pt_friction_params_ok_f32
#endif

/* _kernels.rls_update on finite inputs (the checks are the caller's); returns 1 when applied (pt_rls.c; the
   self-tuner's step calls it with its regressor). */
int pt_rls_update_core(const pt_rls_params *p, pt_rls *s, const pt_real *phi, pt_real y);

/* SelfTuningConfig's checks of the friction settings, as the resolved numbers arrive (pt_friction.c; pt_str_init
   checks its configuration with it). */
int pt_friction_params_ok(const pt_friction_params *f);

#endif /* PT_INTERNAL_H */
