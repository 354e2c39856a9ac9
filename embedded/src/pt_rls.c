/*
 * pt_rls.c -- the estimator: recursive least squares (pneutune/control/rls.py, _kernels.rls_update).
 *
 * Part of the C99 core of pneutune (include/pneutune.h: the API and the rules; src/pt_internal.h: the
 * helpers the core's files share). Every numerical routine here mirrors one in pneutune.control (the
 * Python reference) operation for operation, so that the double build reproduces it to rounding: the
 * order of additions and the comparisons are copied, not "improved". Comments cite the paper's equations.
 */
#include <string.h>

#include "pneutune.h"
#include "pt_internal.h"

/* ============================================================================================== */
/* Recursive least squares: pneutune/control/rls.py and _kernels.rls_update                       */
/* ============================================================================================== */

pt_rls_options pt_rls_default_options(void)
{
    pt_rls_options o;
    o.directional = 1;
    o.max_trace = PT_RLS_TRACE_N;
    o.dead_zone = PT_R(0.0);
    o.lower = NULL;
    o.upper = NULL;
    o.reset_on_indefinite = 1;
    o.pd_tol = PT_R(1e-13);
    return o;
}

/* Cholesky succeeds (numpy.linalg.cholesky's test of positive definiteness): every pivot > 0. */
static int cholesky_ok(const pt_real *a, size_t n)
{
    pt_real l[PT_RLS_MAX_N][PT_RLS_MAX_N];
    size_t i, j, k;
    for (j = 0; j < n; ++j) {
        pt_real d = a[j * n + j];
        for (k = 0; k < j; ++k) d -= l[j][k] * l[j][k];
        if (!(d > PT_R(0.0))) return 0;
        l[j][j] = PT_SQRT(d);
        for (i = j + 1; i < n; ++i) {
            pt_real acc = a[i * n + j];
            for (k = 0; k < j; ++k) acc -= l[i][k] * l[j][k];
            l[i][j] = acc / l[j][j];
        }
    }
    return 1;
}

pt_status pt_rls_init(pt_rls_params *out, pt_rls *s, uint32_t n, pt_real forgetting, const pt_real *theta0,
                      const pt_real *covariance0, const pt_rls_options *opt)
{
    /* Built in a local and copied out on success: *out and *s are untouched on error. */
    pt_rls_options o = (opt != NULL) ? *opt : pt_rls_default_options();
    pt_real sym[PT_RLS_MAX_N * PT_RLS_MAX_N];
    pt_rls_params tp;
    pt_rls_params *const p = &tp;
    uint32_t i, j;
    if (out == NULL || s == NULL || covariance0 == NULL) return PT_ERR_ARG;
    if (n < 1u || n > (uint32_t)PT_RLS_MAX_N) return PT_ERR_ARG;
    if (!(forgetting > PT_R(0.0) && forgetting <= PT_R(1.0))) return PT_ERR_ARG;
    for (i = 0; i < n * n; ++i)
        if (!PT_FINITE(covariance0[i])) return PT_ERR_ARG;
    /* np.allclose(P0, P0.T, rtol=1e-12, atol=0): |a - b| <= 1e-12 |b|. */
    for (i = 0; i < n; ++i)
        for (j = 0; j < n; ++j)
            if (!(PT_FABS(covariance0[i * n + j] - covariance0[j * n + i]) <=
                  PT_R(1e-12) * PT_FABS(covariance0[j * n + i])))
                return PT_ERR_ARG;
    if (!cholesky_ok(covariance0, n)) return PT_ERR_ARG;
    /* P0 = 0.5 (P0 + P0^T) */
    for (i = 0; i < n; ++i)
        for (j = 0; j < n; ++j) sym[i * n + j] = PT_R(0.5) * (covariance0[i * n + j] + covariance0[j * n + i]);
    memset(p, 0, sizeof *p);
    p->n = n;
    for (i = 0; i < n; ++i) p->s[i] = PT_SQRT(sym[i * n + i]);
    for (i = 0; i < n; ++i) {
        pt_real th = (theta0 != NULL) ? theta0[i] : PT_R(0.0);
        if (!PT_FINITE(th)) return PT_ERR_ARG;
        p->theta0[i] = th / p->s[i];
    }
    if (o.max_trace == PT_RLS_TRACE_N) o.max_trace = (pt_real)n;
    if (!(o.max_trace > PT_R(0.0))) return PT_ERR_ARG; /* also NaN; +inf disables the bound */
    if (!(o.dead_zone >= PT_R(0.0) && PT_FINITE(o.dead_zone))) return PT_ERR_ARG;
    if (!(o.pd_tol >= PT_R(0.0) && PT_FINITE(o.pd_tol))) return PT_ERR_ARG;
    if ((o.lower == NULL) != (o.upper == NULL)) return PT_ERR_ARG;
    p->project = (o.lower != NULL);
    for (i = 0; i < n; ++i) {
        pt_real lo = p->project ? o.lower[i] : -PT_INF, hi = p->project ? o.upper[i] : PT_INF;
        pt_real th = (theta0 != NULL) ? theta0[i] : PT_R(0.0);
        if (isnan(lo) || isnan(hi) || lo > hi) return PT_ERR_ARG; /* NaN bounds, or lower > upper */
        if (th < lo || th > hi) return PT_ERR_ARG;              /* theta0 outside the bounds */
        p->lo[i] = lo / p->s[i];
        p->hi[i] = hi / p->s[i];
    }
    /* M_P0 = P0 / np.outer(s, s): the product s_i s_j first, then the division. */
    for (i = 0; i < n; ++i)
        for (j = 0; j < n; ++j) p->p0[i][j] = sym[i * n + j] / (p->s[i] * p->s[j]);
    p->lambda = forgetting;
    p->directional = o.directional ? 1 : 0;
    p->max_trace = o.max_trace;
    p->dead_zone = o.dead_zone;
    p->pd_tol = o.pd_tol;
    p->reset_on_indefinite = o.reset_on_indefinite ? 1 : 0;
    *out = tp;
    return pt_rls_reset(out, s);
}

pt_status pt_rls_reset(const pt_rls_params *p, pt_rls *s)
{
    uint32_t i, j;
    if (p == NULL || s == NULL) return PT_ERR_ARG;
    memset(s, 0, sizeof *s);
    for (i = 0; i < p->n; ++i) {
        s->theta[i] = p->theta0[i];
        for (j = 0; j < p->n; ++j) s->p[i][j] = p->p0[i][j];
    }
    s->error = (pt_real)NAN;
    s->prediction = (pt_real)NAN;
    return PT_OK;
}

/* _kernels._ldl_ok: P~ = L D L^T with every pivot d_j > tol and finite (P~ positive definite). */
static int ldl_ok(const pt_real p[PT_RLS_MAX_N][PT_RLS_MAX_N], uint32_t n, pt_real tol)
{
    pt_real l[PT_RLS_MAX_N][PT_RLS_MAX_N]; /* strictly lower part: L; diagonal: the pivots d */
    uint32_t i, j, k;
    for (j = 0; j < n; ++j) {
        pt_real d = p[j][j];
        for (k = 0; k < j; ++k) d -= l[j][k] * l[j][k] * l[k][k];
        if (!(d > tol) || !PT_FINITE(d)) return 0;
        l[j][j] = d;
        for (i = j + 1; i < n; ++i) {
            pt_real acc = p[i][j];
            for (k = 0; k < j; ++k) acc -= l[i][k] * l[j][k] * l[k][k];
            l[i][j] = acc / d;
        }
    }
    return 1;
}

/* _kernels.rls_update on finite inputs (the checks are the caller's); returns 1 when applied. */
int pt_rls_update_core(const pt_rls_params *p, pt_rls *s, const pt_real *phi, pt_real y)
{
    pt_real ph[PT_RLS_MAX_N], pv[PT_RLS_MAX_N];
    pt_real yhat = PT_R(0.0), e, r, den, tr, lam = p->lambda;
    uint32_t n = p->n, i, j;
    /* 1. phi~ = s * phi; yhat = theta~ . phi~; e = y - yhat */
    for (i = 0; i < n; ++i) {
        ph[i] = p->s[i] * phi[i];
        yhat += s->theta[i] * ph[i];
    }
    e = y - yhat;
    s->error = e;
    s->prediction = yhat;
    /* 2. dead zone: noise alone cannot drift theta */
    if (p->dead_zone > PT_R(0.0) && PT_FABS(e) <= p->dead_zone) {
        for (i = 0; i < n; ++i) s->gain[i] = PT_R(0.0);
        s->n_skipped++;
        s->updated = 0;
        return 0;
    }
    /* 3. v = P~ phi~; r = phi~ . v; K~ = v / (lambda + r); theta~ += K~ e */
    r = PT_R(0.0);
    for (i = 0; i < n; ++i) {
        pt_real acc = PT_R(0.0);
        for (j = 0; j < n; ++j) acc += s->p[i][j] * ph[j];
        pv[i] = acc;
        r += ph[i] * acc;
    }
    den = lam + r;
    for (i = 0; i < n; ++i) {
        s->gain[i] = pv[i] / den;
        s->theta[i] += s->gain[i] * e;
    }
    /* 4. covariance on the upper triangle, then mirrored: P~ stays exactly symmetric */
    if (p->directional) {
        /* Directional forgetting (Kulhavy 1987): forget only along phi~; nothing grows without
           excitation. beta = 1 - (1 - lambda) / r. */
        if (r > PT_R(0.0)) {
            pt_real beta = PT_R(1.0) - (PT_R(1.0) - lam) / r;
            for (i = 0; i < n; ++i)
                for (j = i; j < n; ++j) s->p[i][j] -= beta * s->gain[i] * pv[j];
        }
    } else {
        /* Textbook exponential forgetting (Astrom & Wittenmark, Ch. 2). */
        for (i = 0; i < n; ++i)
            for (j = i; j < n; ++j) s->p[i][j] = (s->p[i][j] - s->gain[i] * pv[j]) / lam;
    }
    for (i = 0; i < n; ++i)
        for (j = i + 1; j < n; ++j) s->p[j][i] = s->p[i][j];
    /* 5. trace bound: scale P~ down when trace(P~) > max_trace */
    tr = PT_R(0.0);
    for (i = 0; i < n; ++i) tr += s->p[i][i];
    if (tr > p->max_trace) {
        pt_real f = p->max_trace / tr;
        for (i = 0; i < n; ++i)
            for (j = 0; j < n; ++j) s->p[i][j] *= f;
        tr = p->max_trace;
        s->n_trace_clamps++;
    }
    /* 6. LDL^T check; covariance resetting when positive definiteness is lost */
    if (p->reset_on_indefinite && !ldl_ok((const pt_real(*)[PT_RLS_MAX_N])s->p, n, p->pd_tol * tr)) {
        for (i = 0; i < n; ++i)
            for (j = 0; j < n; ++j) s->p[i][j] = p->p0[i][j];
        s->n_resets++;
    }
    /* 7. projection into [lo, hi]: P~-weighted onto each violated bound in turn,
          theta~ -= P~[:, i] delta / P~_ii, which moves the correlated parameters with it (the
          least-squares cost rises least; plain clipping corrupted the estimate after the first,
          wild, update, docs/control.md); then a hard clip guarantees the box. */
    if (p->project) {
        for (i = 0; i < n; ++i) {
            pt_real delta = PT_R(0.0);
            if (s->theta[i] < p->lo[i])
                delta = s->theta[i] - p->lo[i];
            else if (s->theta[i] > p->hi[i])
                delta = s->theta[i] - p->hi[i];
            if (delta != PT_R(0.0)) {
                pt_real f = delta / s->p[i][i];
                for (j = 0; j < n; ++j) s->theta[j] -= s->p[j][i] * f;
            }
        }
        for (i = 0; i < n; ++i) {
            if (s->theta[i] < p->lo[i])
                s->theta[i] = p->lo[i];
            else if (s->theta[i] > p->hi[i])
                s->theta[i] = p->hi[i];
        }
    }
    s->n_updates++;
    s->updated = 1;
    return 1;
}

pt_status pt_rls_update(const pt_rls_params *p, pt_rls *s, const pt_real *phi, pt_real target, pt_real *error_out)
{
    uint32_t i;
    if (p == NULL || s == NULL || phi == NULL) return PT_ERR_ARG;
    for (i = 0; i < p->n; ++i)
        if (!PT_FINITE(phi[i])) return PT_ERR_ARG;
    if (!PT_FINITE(target)) return PT_ERR_ARG;
    (void)pt_rls_update_core(p, s, phi, target);
    if (error_out != NULL) *error_out = s->error;
    return PT_OK;
}

pt_status pt_rls_theta(const pt_rls_params *p, const pt_rls *s, pt_real *theta)
{
    uint32_t i;
    if (p == NULL || s == NULL || theta == NULL) return PT_ERR_ARG;
    for (i = 0; i < p->n; ++i) theta[i] = p->s[i] * s->theta[i];
    return PT_OK;
}

pt_status pt_rls_covariance(const pt_rls_params *p, const pt_rls *s, pt_real *cov)
{
    /* RecursiveLeastSquares.covariance: P~ * np.outer(s, s) */
    uint32_t i, j;
    if (p == NULL || s == NULL || cov == NULL) return PT_ERR_ARG;
    for (i = 0; i < p->n; ++i)
        for (j = 0; j < p->n; ++j) cov[i * p->n + j] = s->p[i][j] * (p->s[i] * p->s[j]);
    return PT_OK;
}

pt_status pt_rls_read(const pt_rls_params *p, const pt_rls *s, pt_rls_view *out)
{
    /* RecursiveLeastSquares's attributes: theta, covariance and gain in physical units, the counters as they are */
    pt_rls_view v;
    uint32_t i;
    if (p == NULL || s == NULL || out == NULL) return PT_ERR_ARG;
    memset(&v, 0, sizeof v);
    v.n = p->n;
    (void)pt_rls_theta(p, s, v.theta);
    (void)pt_rls_covariance(p, s, v.covariance);
    for (i = 0; i < p->n; ++i) v.gain[i] = p->s[i] * s->gain[i];
    v.error = s->error;
    v.prediction = s->prediction;
    v.n_updates = s->n_updates;
    v.n_skipped = s->n_skipped;
    v.n_resets = s->n_resets;
    v.n_trace_clamps = s->n_trace_clamps;
    v.updated = s->updated;
    *out = v;
    return PT_OK;
}
