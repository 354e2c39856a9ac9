/*
 * pt_ffi.c -- flat entry points for the Python binding (pneutune.embedded) and the benchmark loop.
 *
 * Not part of the firmware core (a project drops in pneutune.h and pneutune.c only). Everything here
 * takes and returns double and opaque pointers, so the binding (cffi ABI mode) needs no struct
 * layouts and the same binding drives the double and the float build of the core. The caller
 * allocates pt_ffi_sizeof(...) bytes for each object (suitably aligned: Python's ffi.new is).
 */
#define _POSIX_C_SOURCE 199309L /* clock_gettime for pt_bench_str */
#include <stddef.h>
#include <stdint.h>
#include <time.h>

#include "pneutune.h"

/* Every function here is exported; prototypes keep -Wmissing-prototypes quiet. */
size_t pt_ffi_sizeof(int what);
int pt_ffi_str_init(void *params, void *state, const double *am, unsigned n_am, const double *ao, unsigned n_ao,
                    const double *x, const int *flags);
void pt_ffi_str_reset(const void *params, void *state);
void pt_ffi_str_gap(void *state);
int pt_ffi_str_step(const void *params, void *state, double reference_mm, double position_mm, double *u_prime_kpa);
int pt_ffi_str_run(const void *params, void *state, const double *reference_mm, const double *position_mm, size_t n,
                   double *u_prime_kpa, double *readout, size_t readout_stride);
void pt_ffi_str_read(const void *params, const void *state, double *out);
double pt_bench_str(const void *params, void *state, const double *reference_mm, const double *position_mm, size_t n,
                    size_t repeats, double *checksum);

/* pt_ffi_sizeof codes */
enum { FFI_REAL = 0, FFI_STR_PARAMS = 1, FFI_STR = 2, FFI_RLS_PARAMS = 3, FFI_RLS = 4, FFI_READOUT = 5 };

/* Layout of pt_ffi_str_read's output (kept in step with pneutune/embedded/_ffi.py READOUT). */
enum {
    RO_A1 = 0, RO_B2, RO_BAL, RO_F0, RO_F1, RO_F2, RO_G0, RO_G1, RO_G2, RO_KAPPA, RO_DESIGN_OK, RO_ACCEPTED,
    RO_REJECTED, RO_REASON, RO_K, RO_TH0, RO_TH1, RO_TH2, RO_P00, /* 9 entries of P (physical) */
    RO_ERROR = RO_P00 + 9, RO_PRED, RO_GAIN0, RO_GAIN1, RO_GAIN2, RO_NUPD, RO_NSKIP, RO_NRESET, RO_NCLAMP, RO_V0,
    RO_N
};

size_t pt_ffi_sizeof(int what)
{
    switch (what) {
    case FFI_REAL: return sizeof(pt_real);
    case FFI_STR_PARAMS: return sizeof(pt_str_params);
    case FFI_STR: return sizeof(pt_str);
    case FFI_RLS_PARAMS: return sizeof(pt_rls_params);
    case FFI_RLS: return sizeof(pt_rls);
    case FFI_READOUT: return (size_t)RO_N;
    default: return 0;
    }
}

/*
 * x: the scalar keyword arguments, in this order (pneutune/embedded/_ffi.py STR_SCALARS):
 *   u_min_kpa, u_max_kpa, a1_0, b2_0, balance0_kpa, forgetting, max_trace (0 = n), dead_zone_mm,
 *   a1_lo, a1_hi, b2_lo, b2_hi, balance_lo_kpa, balance_hi_kpa, max_condition, controller_radius,
 *   covariance0 (9 values, row-major)
 * flags: directional, project, nyquist_zero, anti_windup.
 */
int pt_ffi_str_init(void *params, void *state, const double *am, unsigned n_am, const double *ao, unsigned n_ao,
                    const double *x, const int *flags)
{
    pt_str_config c;
    unsigned i, j;
    if (n_am > PT_STR_MAX_AM || n_ao > PT_STR_MAX_AO) return PT_ERR_DEGREE;
    pt_str_default_config(&c, (pt_real)x[0], (pt_real)x[1]);
    for (i = 0; i < n_am; ++i) c.am[i] = (pt_real)am[i];
    c.n_am = n_am;
    for (i = 0; i < n_ao; ++i) c.ao[i] = (pt_real)ao[i];
    c.n_ao = n_ao;
    c.a1_0 = (pt_real)x[2];
    c.b2_0 = (pt_real)x[3];
    c.balance0_kpa = (pt_real)x[4];
    c.forgetting = (pt_real)x[5];
    c.max_trace = (pt_real)x[6];
    c.dead_zone_mm = (pt_real)x[7];
    c.a1_lo = (pt_real)x[8];
    c.a1_hi = (pt_real)x[9];
    c.b2_lo = (pt_real)x[10];
    c.b2_hi = (pt_real)x[11];
    c.balance_lo_kpa = (pt_real)x[12];
    c.balance_hi_kpa = (pt_real)x[13];
    c.max_condition = (pt_real)x[14];
    c.controller_radius = (pt_real)x[15];
    for (i = 0; i < 3u; ++i)
        for (j = 0; j < 3u; ++j) c.covariance0[i][j] = (pt_real)x[16 + 3 * i + j];
    c.directional = flags[0];
    c.project = flags[1];
    c.nyquist_zero = flags[2];
    c.anti_windup = flags[3];
    return (int)pt_str_init((pt_str_params *)params, (pt_str *)state, &c);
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

void pt_ffi_str_read(const void *params, const void *state, double *out)
{
    const pt_str_params *p = (const pt_str_params *)params;
    const pt_str *s = (const pt_str *)state;
    pt_real a1, b2, bal, th[3], cov[9];
    int i;
    pt_str_estimate(p, s, &a1, &b2, &bal);
    pt_rls_theta(&p->rls, &s->rls, th);
    pt_rls_covariance(&p->rls, &s->rls, cov);
    out[RO_A1] = (double)a1;
    out[RO_B2] = (double)b2;
    out[RO_BAL] = (double)bal;
    for (i = 0; i < 3; ++i) {
        out[RO_F0 + i] = (double)s->f[i];
        out[RO_G0 + i] = (double)s->g[i];
        out[RO_TH0 + i] = (double)th[i];
        out[RO_GAIN0 + i] = (double)(p->rls.s[i] * s->rls.gain[i]);
    }
    for (i = 0; i < 9; ++i) out[RO_P00 + i] = (double)cov[i];
    out[RO_KAPPA] = (double)s->kappa;
    out[RO_DESIGN_OK] = (double)s->design_ok;
    out[RO_ACCEPTED] = (double)s->accepted;
    out[RO_REJECTED] = (double)s->rejected;
    out[RO_REASON] = (double)s->reason;
    out[RO_K] = (double)s->k;
    out[RO_ERROR] = (double)s->rls.error;
    out[RO_PRED] = (double)s->rls.prediction;
    out[RO_NUPD] = (double)s->rls.n_updates;
    out[RO_NSKIP] = (double)s->rls.n_skipped;
    out[RO_NRESET] = (double)s->rls.n_resets;
    out[RO_NCLAMP] = (double)s->rls.n_trace_clamps;
    out[RO_V0] = (double)s->v0_kpa;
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
