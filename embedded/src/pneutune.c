/*
 * pneutune.c -- C99 core of pneutune (see include/pneutune.h for the API and the rules).
 *
 * Every numerical routine here mirrors one in pneutune.control (the Python reference) operation
 * for operation, so that the double build reproduces it to rounding: the order of additions and
 * the comparisons are copied, not "improved". Comments cite the paper's equations.
 */
#include <math.h>
#include <string.h>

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

/* The cautious start's slew once the stuck gate has skipped an update (issue 21; _kernels.STUCK_SLEW_FACTOR). */
#define PT_STUCK_SLEW_FACTOR PT_R(0.25)

/* Python's max(a, b) returns a unless b > a; min(a, b) returns a unless b < a. Copied exactly so
   that NaN handling and ties behave as the reference does. */
static pt_real py_max(pt_real a, pt_real b) { return (b > a) ? b : a; }
static pt_real py_min(pt_real a, pt_real b) { return (b < a) ? b : a; }

long pt_version(void)
{
    return PT_VERSION_NUMBER;
}

const char *pt_status_name(pt_status s)
{
    switch (s) {
    case PT_OK: return "PT_OK";
    case PT_ERR_ARG: return "PT_ERR_ARG";
    case PT_ERR_SINGULAR: return "PT_ERR_SINGULAR";
    case PT_ERR_DEGREE: return "PT_ERR_DEGREE";
    case PT_ERR_DESIGN: return "PT_ERR_DESIGN";
    }
    return "PT_UNKNOWN";
}

/* ============================================================================================== */
/* Valve mapping, eqs. (1)-(3): pneutune/control/valves.py                                        */
/* ============================================================================================== */

pt_regulator pt_regulator_vy1100(void)
{
    /* Table I of the paper / SMC VY1 catalogue: 1-5 V <-> 0-0.88 MPa gauge (devices.VY1100). */
    pt_regulator r;
    r.v_min_v = PT_R(1.0);
    r.v_max_v = PT_R(5.0);
    r.p_max_kpa = PT_R(880.0);
    return r;
}

pt_status pt_valve_map_init(pt_valve_params *vm, pt_real p_eq_kpa, pt_real rod_gain, pt_real supply_kpa,
                            const pt_regulator *regulator)
{
    pt_real top;
    pt_regulator reg;
    if (vm == NULL) return PT_ERR_ARG;
    if (!PT_FINITE(p_eq_kpa) || !(p_eq_kpa > PT_R(0.0))) return PT_ERR_ARG;
    if (!PT_FINITE(rod_gain) || !(rod_gain > PT_R(0.0))) return PT_ERR_ARG;
    /* PT_NO_SUPPLY is 0: any other value must be a finite positive supply pressure. */
    if (!PT_FINITE(supply_kpa) || supply_kpa < PT_R(0.0)) return PT_ERR_ARG;
    reg = (regulator != NULL) ? *regulator : pt_regulator_vy1100();
    if (!(reg.v_max_v > reg.v_min_v) || !(reg.p_max_kpa > PT_R(0.0)) || !PT_FINITE(reg.v_min_v) ||
        !PT_FINITE(reg.v_max_v) || !PT_FINITE(reg.p_max_kpa))
        return PT_ERR_ARG;
    top = reg.p_max_kpa;
    /* ValveMap._p_top: the regulator's top, or the supply when it is lower. */
    if (supply_kpa > PT_R(0.0)) top = py_min(top, supply_kpa);
    if (p_eq_kpa >= top) return PT_ERR_ARG; /* no span left below the top set-point */
    vm->regulator = reg;
    vm->p_eq_kpa = p_eq_kpa;
    vm->rod_gain = rod_gain;
    vm->p_top_kpa = top;
    /* ValveMap.u_prime_min_kpa: u1 = Peq + u'/2 reaches 0, or the rod side rod_gain*(Peq - u'/2) its top. */
    vm->u_min_kpa = py_max(PT_R(-2.0) * p_eq_kpa, PT_R(2.0) * (p_eq_kpa - top / rod_gain));
    /* ValveMap.u_prime_max_kpa: the rod side reaches 0, or u1 reaches its top. */
    vm->u_max_kpa = py_min(PT_R(2.0) * p_eq_kpa, PT_R(2.0) * (top - p_eq_kpa));
    return PT_OK;
}

pt_real pt_valve_clip(const pt_valve_params *vm, pt_real u_prime_kpa)
{
    /* ValveMap.clip: min(u_max, max(u_min, u)). */
    if (vm == NULL) return (pt_real)NAN;
    return py_min(vm->u_max_kpa, py_max(vm->u_min_kpa, u_prime_kpa));
}

/* devices.Regulator.volts: set-point fraction clipped to [0, 1], then onto the 1-5 V span. */
static pt_real regulator_volts(const pt_regulator *r, pt_real setpoint_kpa)
{
    pt_real frac = py_min(PT_R(1.0), py_max(PT_R(0.0), setpoint_kpa / r->p_max_kpa));
    return r->v_min_v + frac * (r->v_max_v - r->v_min_v);
}

pt_status pt_valve_map(const pt_valve_params *vm, pt_real u_prime_kpa, pt_real *u1_v, pt_real *u2_v)
{
    pt_real u, p1, p2;
    if (vm == NULL || u1_v == NULL || u2_v == NULL) return PT_ERR_ARG;
    if (!PT_FINITE(u_prime_kpa)) return PT_ERR_ARG;
    u = pt_valve_clip(vm, u_prime_kpa);
    p1 = vm->p_eq_kpa + u / PT_R(2.0);                  /* eq. (1) */
    p2 = vm->rod_gain * (vm->p_eq_kpa - u / PT_R(2.0)); /* eq. (2), rod gain 1.1 on P2 (Sec. II-A) */
    *u1_v = regulator_volts(&vm->regulator, p1);
    *u2_v = regulator_volts(&vm->regulator, p2);
    return PT_OK;
}

/* ============================================================================================== */
/* Dense linear algebra: LU with partial pivoting (pneutune.control.polynomials via numpy/LAPACK)  */
/* ============================================================================================== */

/*
 * LU factorisation with partial pivoting (Golub & Van Loan, Algorithm 3.4.1; LAPACK dgetf2) of the
 * n x n row-major matrix m, in place; perm[i] is the original row now at row i. The pivot is the
 * first row of largest |entry| in the column, as LAPACK's idamax picks it. Returns 0 when a pivot is
 * exactly zero (numpy raises LinAlgError "Singular matrix" then), 1 otherwise.
 */
static int lu_factor(pt_real *m, size_t n, size_t *perm)
{
    size_t i, j, k;
    for (i = 0; i < n; ++i) perm[i] = i;
    for (k = 0; k < n; ++k) {
        size_t p = k;
        pt_real best = PT_FABS(m[k * n + k]);
        for (i = k + 1; i < n; ++i) {
            pt_real v = PT_FABS(m[i * n + k]);
            if (v > best) {
                best = v;
                p = i;
            }
        }
        if (!(best > PT_R(0.0))) return 0;
        if (p != k) {
            size_t t = perm[k];
            perm[k] = perm[p];
            perm[p] = t;
            for (j = 0; j < n; ++j) {
                pt_real tmp = m[k * n + j];
                m[k * n + j] = m[p * n + j];
                m[p * n + j] = tmp;
            }
        }
        for (i = k + 1; i < n; ++i) {
            pt_real l = m[i * n + k] / m[k * n + k];
            m[i * n + k] = l;
            for (j = k + 1; j < n; ++j) m[i * n + j] -= l * m[k * n + j];
        }
    }
    return 1;
}

/* Solve M x = rhs with the factors of lu_factor (forward then back substitution). */
static void lu_solve(const pt_real *lu, size_t n, const size_t *perm, const pt_real *rhs, pt_real *x)
{
    size_t i, j;
    for (i = 0; i < n; ++i) {
        pt_real s = rhs[perm[i]];
        for (j = 0; j < i; ++j) s -= lu[i * n + j] * x[j];
        x[i] = s;
    }
    for (i = n; i-- > 0;) {
        pt_real s = x[i];
        for (j = i + 1; j < n; ++j) s -= lu[i * n + j] * x[j];
        x[i] = s / lu[i * n + i];
    }
}

/* ============================================================================================== */
/* Diophantine equation (15) through the Sylvester matrix: pneutune/control/polynomials.py         */
/* ============================================================================================== */

/* polynomials.sylvester_matrix, scaled: column j < deg B holds sa*A shifted down by j (multiplying
   f_j); column deg B + j holds sb*B shifted down by j (multiplying g_j). Row i is the z^-i term. */
static void sylvester(pt_real *m, const pt_real *a, size_t n_a, pt_real sa, const pt_real *b, size_t n_b,
                      pt_real sb)
{
    size_t nf = n_b - 1, ng = n_a - 1, n = nf + ng, i, j;
    for (i = 0; i < n * n; ++i) m[i] = PT_R(0.0);
    for (j = 0; j < nf; ++j)
        for (i = 0; i < n_a; ++i) m[(i + j) * n + j] = a[i] * sa;
    for (j = 0; j < ng; ++j)
        for (i = 0; i < n_b; ++i) m[(i + j) * n + nf + j] = b[i] * sb;
}

/* Sum of |p_i|: the 1-norm numpy's np.abs(p).sum() computes (pairwise summation equals the plain
   sum for fewer than 8 terms, which is every polynomial here). */
static pt_real abs_sum(const pt_real *p, size_t n)
{
    pt_real s = PT_R(0.0);
    size_t i;
    for (i = 0; i < n; ++i) s += PT_FABS(p[i]);
    return s;
}

/* 1-norm of the n x n matrix m: the largest column sum of |entries|. */
static pt_real norm1(const pt_real *m, size_t n)
{
    pt_real best = PT_R(0.0);
    size_t i, j;
    for (j = 0; j < n; ++j) {
        pt_real s = PT_R(0.0);
        for (i = 0; i < n; ++i) s += PT_FABS(m[i * n + j]);
        if (s > best) best = s;
    }
    return best;
}

/*
 * polynomials.conditioning: kappa = ||S~||_1 ||S~^-1||_1 with S~ the Sylvester matrix of A/||A||_1 and
 * B/||B||_1 (normalised separately, so kappa does not depend on the units of B). ||S~^-1||_1 is formed
 * column by column from S~ x = e_j: exact, not Hager's estimate, so that C and Python agree.
 * Work: m[n*n], x[n], e[n], perm[n].
 */
static pt_real conditioning_work(const pt_real *a, size_t n_a, const pt_real *b, size_t n_b, pt_real *m,
                                 pt_real *x, pt_real *e, size_t *perm)
{
    size_t n = n_a + n_b - 2, i, j;
    pt_real snorm, inorm = PT_R(0.0), k;
    /* numpy divides: A / ||A||_1. Division (not multiplication by the reciprocal) rounds the same. */
    pt_real na = abs_sum(a, n_a), nb = abs_sum(b, n_b);
    for (i = 0; i < n * n; ++i) m[i] = PT_R(0.0);
    for (j = 0; j + 1 < n_b; ++j)
        for (i = 0; i < n_a; ++i) m[(i + j) * n + j] = a[i] / na;
    for (j = 0; j + 1 < n_a; ++j)
        for (i = 0; i < n_b; ++i) m[(i + j) * n + (n_b - 1) + j] = b[i] / nb;
    snorm = norm1(m, n);
    if (!lu_factor(m, n, perm)) return PT_INF;
    for (j = 0; j < n; ++j) {
        pt_real s = PT_R(0.0);
        for (i = 0; i < n; ++i) e[i] = (i == j) ? PT_R(1.0) : PT_R(0.0);
        lu_solve(m, n, perm, e, x);
        for (i = 0; i < n; ++i) s += PT_FABS(x[i]);
        if (s > inorm) inorm = s;
    }
    k = snorm * inorm;
    return PT_FINITE(k) ? k : PT_INF;
}

/* Length after dropping trailing zero coefficients; 0 for the zero polynomial. */
static size_t trimmed(const pt_real *p, size_t n)
{
    while (n > 0 && !(p[n - 1] != PT_R(0.0))) --n;
    return n;
}

static int all_finite(const pt_real *p, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i)
        if (!PT_FINITE(p[i])) return 0;
    return 1;
}

/*
 * Validate A, B, Am as solve_diophantine does, in its order of checks (polynomials.as_poly: the
 * lengths of A and B fix their degrees; Am's trailing zeros are dropped, being poles at the origin
 * anyway). On PT_OK the trimmed length of Am is in *tam.
 */
static pt_status dio_args(const pt_real *a, size_t n_a, const pt_real *b, size_t n_b, const pt_real *am,
                          size_t n_am, size_t *tam)
{
    if (a == NULL || b == NULL || n_a == 0 || n_b == 0) return PT_ERR_ARG;
    if (!all_finite(a, n_a) || !all_finite(b, n_b)) return PT_ERR_ARG;
    if (trimmed(a, n_a) == 0 || trimmed(b, n_b) == 0) return PT_ERR_ARG; /* the zero polynomial */
    if (am != NULL) {
        if (n_am == 0 || !all_finite(am, n_am)) return PT_ERR_ARG;
        *tam = trimmed(am, n_am);
        if (*tam == 0) return PT_ERR_ARG;
    }
    if (!(a[0] != PT_R(0.0))) return PT_ERR_ARG;              /* A[0] must be non-zero */
    if (n_a < 2 || n_b < 2) return PT_ERR_ARG;                /* deg A >= 1, deg B >= 1 */
    if (n_a - 1 > PT_DIO_MAX_DEG || n_b - 1 > PT_DIO_MAX_DEG) return PT_ERR_DEGREE;
    if (am != NULL && *tam > n_a + n_b - 2) return PT_ERR_DEGREE; /* deg Am > deg A + deg B - 1 */
    return PT_OK;
}

/*
 * Solve F A + G B = Am with caller-provided work: m[n*n], x[n], rhs[n], perm[n],
 * n = n_a + n_b - 2. Shared with the STR, whose work arrays are sized for its own orders.
 */
static pt_status dio_solve_work(const pt_real *a, size_t n_a, const pt_real *b, size_t n_b, const pt_real *am,
                                size_t n_am, pt_real max_condition, pt_real *f, pt_real *g, pt_real *cond_out,
                                pt_real *m, pt_real *x, pt_real *rhs, size_t *perm)
{
    size_t nf = n_b - 1, ng = n_a - 1, n = nf + ng, i;
    pt_real kappa = conditioning_work(a, n_a, b, n_b, m, x, rhs, perm);
    if (cond_out != NULL) *cond_out = kappa;
    if (!(kappa <= max_condition)) return PT_ERR_SINGULAR; /* inf and NaN count as singular too */
    /* x = np.linalg.solve(S, rhs) on the unscaled S (LAPACK dgesv: LU with partial pivoting). */
    sylvester(m, a, n_a, PT_R(1.0), b, n_b, PT_R(1.0));
    for (i = 0; i < n; ++i) rhs[i] = (i < n_am) ? am[i] : PT_R(0.0); /* Am padded: observer poles at 0 */
    if (!lu_factor(m, n, perm)) return PT_ERR_SINGULAR;
    lu_solve(m, n, perm, rhs, x);
    for (i = 0; i < nf; ++i) f[i] = x[i];
    for (i = 0; i < ng; ++i) g[i] = x[nf + i];
    return PT_OK;
}

pt_status pt_diophantine_solve(const pt_real *a, size_t n_a, const pt_real *b, size_t n_b,
                               const pt_real *am, size_t n_am, pt_real max_condition, pt_real *f, pt_real *g,
                               pt_real *cond_out)
{
    pt_real m[PT_DIO_MAX_N * PT_DIO_MAX_N], x[PT_DIO_MAX_N], rhs[PT_DIO_MAX_N];
    size_t perm[PT_DIO_MAX_N], tam = 0;
    pt_status st;
    if (am == NULL || f == NULL || g == NULL) return PT_ERR_ARG;
    st = dio_args(a, n_a, b, n_b, am, n_am, &tam);
    if (st != PT_OK) return st;
    if (!(max_condition > PT_R(0.0))) return PT_ERR_ARG;
    return dio_solve_work(a, n_a, b, n_b, am, tam, max_condition, f, g, cond_out, m, x, rhs, perm);
}

pt_real pt_sylvester_conditioning(const pt_real *a, size_t n_a, const pt_real *b, size_t n_b)
{
    pt_real m[PT_DIO_MAX_N * PT_DIO_MAX_N], x[PT_DIO_MAX_N], e[PT_DIO_MAX_N];
    size_t perm[PT_DIO_MAX_N], tam = 0;
    if (dio_args(a, n_a, b, n_b, NULL, 0, &tam) != PT_OK) return PT_INF;
    return conditioning_work(a, n_a, b, n_b, m, x, e, perm);
}

/*
 * polynomials.is_schur_stable: the Schur-Cohn-Jury step-down (reflection-coefficient) recursion.
 * w_i = c_i / c_0 / radius^i; for m down to 1: k = w_m must satisfy |k| < 1, then
 * w_i <- (w_i - k w_{m-i}) / (1 - k^2), i = 1..m-1. No root finding, fixed work.
 */
int pt_is_schur_stable(const pt_real *c, size_t n, pt_real radius)
{
    pt_real w[PT_DIO_MAX_N + 1], t[PT_DIO_MAX_N + 1], rp = PT_R(1.0);
    size_t i, m;
    if (c == NULL || n == 0 || n > PT_DIO_MAX_N + 1 || !(c[0] != PT_R(0.0)) || !all_finite(c, n)) return 0;
    if (!(radius > PT_R(0.0))) return 0;
    for (i = 0; i < n; ++i) {
        /* Python: float(c[i]) / c[0] / radius**i; radius**i by repeated multiplication is exact for
           radius = 1 (the STR's case) and within an ulp otherwise. */
        w[i] = c[i] / c[0] / rp;
        rp *= radius;
    }
    for (m = n - 1; m >= 1; --m) {
        pt_real k = w[m], d;
        if (!(PT_FABS(k) < PT_R(1.0))) return 0;
        d = PT_R(1.0) - k * k;
        for (i = 1; i < m; ++i) t[i] = (w[i] - k * w[m - i]) / d;
        for (i = 1; i < m; ++i) w[i] = t[i];
    }
    return 1;
}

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
static int rls_update_core(const pt_rls_params *p, pt_rls *s, const pt_real *phi, pt_real y)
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
    (void)rls_update_core(p, s, phi, target);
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

/* ============================================================================================== */
/* Self-tuning controller: pneutune/control/controllers.py and _kernels.str_design / str_step      */
/* ============================================================================================== */

const char *pt_str_reason_name(pt_str_reason r)
{
    switch (r) {
    case PT_STR_OK: return "ok";
    case PT_STR_GAIN: return "b2 <= 0 or non-finite estimate";
    case PT_STR_SINGULAR: return "singular Sylvester matrix";
    case PT_STR_CONDITION: return "ill-conditioned Sylvester matrix";
    case PT_STR_UNSTABLE_F: return "unstable controller polynomial F";
    case PT_STR_NONFINITE: return "non-finite design";
    case PT_STR_FRAGILE: return "closed loop unstable for b2 within the robust band";
    }
    return "unknown";
}

pt_status pt_poly_pole_pair(pt_real re, pt_real im, pt_real out[3])
{
    /* (1 - p z^-1)(1 - conj(p) z^-1); the real part of p conj(p) as complex multiplication forms it. */
    if (out == NULL) return PT_ERR_ARG;
    out[0] = PT_R(1.0);
    out[1] = -(re + re);
    out[2] = re * re + im * im;
    return PT_OK;
}

/* The settings both configurations share (SelfTuningConfig's defaults at Ts = 36.5 ms). */
static void str_common_config(pt_str_config *cfg, pt_real u_min_kpa, pt_real u_max_kpa)
{
    memset(cfg, 0, sizeof *cfg);
    cfg->u_min_kpa = u_min_kpa;
    cfg->u_max_kpa = u_max_kpa;
    /* a1 = -0.5 and half the paper's b2: the first design is cautious (controllers.py). */
    cfg->a1_0 = PT_R(-0.5);
    cfg->b2_0 = PT_R(0.03);
    cfg->balance0_kpa = PT_R(0.5) * (u_min_kpa + u_max_kpa);
    /* Per-parameter prior variances: y' ~ 0.1 mm per sample, u' ~ 100 kPa; (0.05)^2 as Python rounds it. */
    cfg->covariance0[0][0] = PT_R(0.25);
    cfg->covariance0[1][1] = PT_R(0.0025000000000000005);
    cfg->covariance0[2][2] = PT_R(100.0);
    cfg->forgetting = PT_R(0.98);
    cfg->directional = 0;
    cfg->max_trace = PT_RLS_TRACE_N;
    cfg->dead_zone_mm = PT_R(0.0);
    cfg->a1_lo = PT_R(-0.99);
    cfg->a1_hi = PT_R(0.99);
    cfg->b2_lo = PT_R(1e-4);
    cfg->b2_hi = PT_R(1.0);
    cfg->balance_lo_kpa = u_min_kpa;
    cfg->balance_hi_kpa = u_max_kpa;
    cfg->project = 1;
    cfg->max_condition = PT_DIO_MAX_CONDITION;
    cfg->controller_radius = PT_R(0.99);
    cfg->nyquist_zero = 0;
    cfg->anti_windup = 1;
    cfg->delay_samples = 0u;
    cfg->integral = 1;
    cfg->setpoint_filter = 1;
    cfg->robust_band_lo = PT_R(0.0);
    cfg->robust_band_hi = PT_R(0.0);
    cfg->stuck_gate_mm = PT_R(0.0);
    cfg->cautious_step_mm = PT_R(0.0); /* issue 21: off */
    cfg->trust_travel_mm = PT_R(5.0);
    cfg->preview = 0;
    cfg->preview_authority = PT_R(0.5);
    cfg->preview_max_accel_mm = PT_R(3000.0) * PT_R(0.0365) * PT_R(0.0365); /* 3000 mm/s^2 at Ts = 36.5 ms */
    /* issue 22: the friction compensation, off without a prior (SelfTuningConfig's friction_* at 36.5 ms):
       tau 2 s, band 0.1 mm, levels up to a quarter of half the span, 1000 kPa/s, no breakaway ramp */
    cfg->friction.on = 0;
    cfg->friction.c_up0 = PT_R(0.0);
    cfg->friction.c_down0 = PT_R(0.0);
    cfg->friction.rate = PT_R(0.0365) / PT_R(2.0);
    cfg->friction.band = PT_R(0.1);
    cfg->friction.gate = PT_R(0.0); /* the stuck gate's: off here, 3 mm/s in the default */
    cfg->friction.c_max = PT_R(0.25) * (PT_R(0.5) * (u_max_kpa - u_min_kpa));
    cfg->friction.slew = PT_R(1000.0) * PT_R(0.0365);
    cfg->friction.ramp = PT_R(0.0);
}

pt_status pt_str_default_config(pt_str_config *cfg, pt_real u_min_kpa, pt_real u_max_kpa)
{
    if (cfg == NULL) return PT_ERR_ARG;
    str_common_config(cfg, u_min_kpa, u_max_kpa);
    /* SelfTuningConfig() at Ts = 36.5 ms: Ac from wn = 25 rad/s, zeta = 0.9 (z = exp(s Ts)), Ao from the
       time constants 0.07 s and 0.22 s (z = exp(-Ts / tau)), Am = Ac Ao; the digits Python computes
       (checked against tests/vectors/str_defaults.csv). */
    cfg->am[0] = PT_R(1.0);
    cfg->am[1] = PT_R(-2.2518793381500726);
    cfg->am[2] = PT_R(1.8650151188459068);
    cfg->am[3] = PT_R(-0.6866926394916137);
    cfg->am[4] = PT_R(0.09731154313578262);
    cfg->n_am = 5u;
    cfg->ao[0] = PT_R(1.0);
    cfg->ao[1] = PT_R(-1.4407950811593113);
    cfg->ao[2] = PT_R(0.5029132130999071);
    cfg->n_ao = 3u;
    /* the stuck gate: stuck_speed_mm_s = 3 mm/s times Ts = 36.5 ms, as Python forms it */
    cfg->stuck_gate_mm = PT_R(3.0) * PT_R(0.0365);
    /* issue 21: the cautious start's 10 mm/s times Ts and the preview (call pt_str_step_preview each sample;
       the bumpless start is the pt_str_start call before the first step) */
    cfg->cautious_step_mm = PT_R(10.0) * PT_R(0.0365);
    cfg->preview = 1;
    /* issue 22: the friction compensation's gate is the stuck gate's speed */
    cfg->friction.gate = PT_R(3.0) * PT_R(0.0365);
    return PT_OK;
}

pt_status pt_str_paper_config(pt_str_config *cfg, pt_real u_min_kpa, pt_real u_max_kpa)
{
    if (cfg == NULL) return PT_ERR_ARG;
    str_common_config(cfg, u_min_kpa, u_max_kpa);
    /* The paper's closed-loop poles 0.4 +- 0.1i (Section III-B), no observer poles (PAPER_SETTINGS). */
    (void)pt_poly_pole_pair(PT_R(0.4), PT_R(0.1), cfg->am);
    cfg->n_am = 3u;
    cfg->ao[0] = PT_R(1.0);
    cfg->n_ao = 1u;
    cfg->directional = 1;
    cfg->integral = 0;
    cfg->setpoint_filter = 0;
    cfg->stuck_gate_mm = PT_R(0.0);
    return PT_OK;
}

/*
 * _kernels.schur_stable: Schur-Cohn-Jury step-down, all roots of c0 z^m + c1 z^(m-1) + ... + cm
 * strictly inside |z| < radius. w: work of length >= m + 1. The step-down runs in place on the
 * pairs (i, m - i), both read before either is written, exactly as the reference does.
 */
static int str_schur_stable(const pt_real *c, uint32_t m, pt_real radius, pt_real *w)
{
    pt_real sc = c[0];
    uint32_t i, j, mm;
    for (i = 0; i <= m; ++i) {
        w[i] = c[i] / sc;
        sc *= radius;
    }
    for (mm = m; mm >= 1u; --mm) {
        pt_real k = w[mm], d;
        if (!(PT_FABS(k) < PT_R(1.0))) return 0;
        d = PT_R(1.0) - k * k;
        i = 1u;
        j = mm - 1u;
        while (i < j) {
            pt_real wi = w[i], wj = w[j];
            w[i] = (wi - k * wj) / d;
            w[j] = (wj - k * wi) / d;
            ++i;
            --j;
        }
        if (i == j) w[i] = (w[i] - k * w[i]) / d;
    }
    return 1;
}

/*
 * _kernels.str_design: F' A' + g B' = Am for the estimate (a1, b2), with
 * A' = (1 - z^-1)(1 + a1 z^-1) [(1 - z^-1)], B' = b2 z^-(2+d) [(1 + z^-1)] (eqs. 7, 15); then
 * F = F' [(1 - z^-1)], G = g [(1 + z^-1)] (brackets: integral / nyquist_zero). Writes the candidate into
 * fc[PT_W], gc[PT_W]; returns the reason code, *kappa_out the conditioning measure (inf when not formed).
 *   1. b2 > 0 and a1, b2 finite, else GAIN
 *   2. S~ = Sylvester matrix of A'/||A'||_1 and B'/||B'||_1, n = deg A' + deg B'
 *   3. Gauss-Jordan with partial pivoting on [S~ | Am | I]: zero pivot -> SINGULAR
 *   4. kappa = ||S~||_1 ||S~^-1||_1 > max_condition -> CONDITION
 *   5. F' = x[:nb] / ||A'||_1, g = x[nb:] / ||B'||_1; non-finite -> NONFINITE
 *   6. Schur-Cohn-Jury on F' with the radius -> UNSTABLE_F
 *   7. robust band (if on): Am + (k - 1) B' g Schur stable for k = band_lo, band_hi -> FRAGILE
 *   8. F = F' (1 - z^-1) with integral action, G = g (1 + z^-1) with the Nyquist zero
 */
static pt_str_reason str_design(const pt_str_params *p, pt_real a1, pt_real b2, pt_real *fc, pt_real *gc,
                                pt_real *kappa_out, pt_str_work *wk)
{
    pt_real (*gj)[2 * PT_W + 1] = wk->gj;
    pt_real *ap = wk->ap;
    const int nyq = p->nyquist_zero, integ = p->integral;
    const uint32_t d = p->delay;
    const uint32_t na = integ ? 3u : 2u, nb = 2u + d + (nyq ? 1u : 0u), n = na + nb, w = 2u * n + 1u;
    pt_real sa, sb, bn, norm1v, ninv, kappa;
    uint32_t i, j, k;
    for (i = 0; i < PT_W; ++i) {
        fc[i] = PT_R(0.0);
        gc[i] = PT_R(0.0);
    }
    *kappa_out = PT_INF;
    if (!(b2 > PT_R(0.0)) || !PT_FINITE(a1) || !PT_FINITE(b2)) return PT_STR_GAIN;
    /* A' coefficients (ascending): A = (1 - z^-1)(1 + a1 z^-1) = 1 + (a1 - 1) z^-1 - a1 z^-2 (eq. 7) */
    for (i = 0; i < PT_W; ++i) ap[i] = PT_R(0.0);
    ap[0] = PT_R(1.0);
    ap[1] = a1 - PT_R(1.0);
    ap[2] = -a1;
    if (integ) { /* (1 - z^-1) times the above, in place from the top */
        ap[3] = -ap[2];
        ap[2] = ap[2] - ap[1];
        ap[1] = ap[1] - PT_R(1.0);
    }
    sa = PT_R(0.0);
    for (i = 0; i <= na; ++i) sa += PT_FABS(ap[i]);
    sb = nyq ? PT_R(2.0) * b2 : b2;
    bn = b2 / sb; /* the non-zero coefficients of B' / ||B'||_1 */
    for (i = 0; i < n; ++i)
        for (j = 0; j < w; ++j) gj[i][j] = PT_R(0.0);
    for (j = 0; j < nb; ++j)
        for (i = 0; i <= na; ++i) gj[j + i][j] = ap[i] / sa;
    for (j = 0; j < na; ++j) {
        gj[j + 2u + d][nb + j] = bn;
        if (nyq) gj[j + 3u + d][nb + j] = bn;
    }
    norm1v = PT_R(0.0);
    for (j = 0; j < n; ++j) {
        pt_real cs = PT_R(0.0);
        for (i = 0; i < n; ++i) cs += PT_FABS(gj[i][j]);
        if (cs > norm1v) norm1v = cs;
    }
    for (i = 0; i < n; ++i) {
        gj[i][n] = p->am[i];
        gj[i][n + 1u + i] = PT_R(1.0);
    }
    for (k = 0; k < n; ++k) {
        uint32_t piv_row = k;
        pt_real best = PT_FABS(gj[k][k]), piv;
        for (i = k + 1u; i < n; ++i) {
            pt_real v = PT_FABS(gj[i][k]);
            if (v > best) {
                best = v;
                piv_row = i;
            }
        }
        if (best == PT_R(0.0)) return PT_STR_SINGULAR;
        if (piv_row != k) {
            for (j = 0; j < w; ++j) {
                pt_real t = gj[k][j];
                gj[k][j] = gj[piv_row][j];
                gj[piv_row][j] = t;
            }
        }
        piv = gj[k][k];
        for (j = 0; j < w; ++j) gj[k][j] /= piv;
        for (i = 0; i < n; ++i) {
            if (i != k) {
                pt_real c = gj[i][k];
                if (c != PT_R(0.0))
                    for (j = 0; j < w; ++j) gj[i][j] -= c * gj[k][j];
            }
        }
    }
    ninv = PT_R(0.0);
    for (j = 0; j < n; ++j) {
        pt_real cs = PT_R(0.0);
        for (i = 0; i < n; ++i) cs += PT_FABS(gj[i][n + 1u + j]);
        if (cs > ninv) ninv = cs;
    }
    kappa = norm1v * ninv;
    *kappa_out = kappa;
    if (!(kappa <= p->max_condition)) return PT_STR_CONDITION;
    for (j = 0; j < nb; ++j) fc[j] = gj[j][n] / sa;
    for (j = 0; j < na; ++j) gc[j] = gj[nb + j][n] / sb;
    for (j = 0; j < PT_W; ++j)
        if (!PT_FINITE(fc[j]) || !PT_FINITE(gc[j])) return PT_STR_NONFINITE;
    /* F' is monic here (A'[0] = 1, B'[0] = 0 force f0 = Am[0] = 1); the test divides by it anyway. */
    if (!str_schur_stable(fc, nb - 1u, p->radius, wk->sw)) return PT_STR_UNSTABLE_F;
    if (p->band_lo > PT_R(0.0)) {
        /* B' g (length n): the closed loop with the true b2 = kb x the estimate is Am + (kb - 1) B' g. */
        pt_real *bg = wk->bg, *cl = wk->cl;
        int side;
        for (i = 0; i < PT_W; ++i) bg[i] = PT_R(0.0);
        for (j = 0; j < na; ++j) {
            bg[j + 2u + d] += b2 * gc[j];
            if (nyq) bg[j + 3u + d] += b2 * gc[j];
        }
        for (side = 0; side < 2; ++side) {
            const pt_real kb = (side == 0) ? p->band_lo : p->band_hi;
            for (i = 0; i < n; ++i) cl[i] = p->am[i] + (kb - PT_R(1.0)) * bg[i];
            if (!str_schur_stable(cl, n - 1u, PT_R(1.0), wk->sw)) return PT_STR_FRAGILE;
        }
    }
    if (integ) { /* F = F' (1 - z^-1), from the top */
        fc[nb] = -fc[nb - 1u];
        for (j = nb - 1u; j > 0u; --j) fc[j] = fc[j] - fc[j - 1u];
    }
    if (nyq) { /* G = g (1 + z^-1), from the top */
        gc[na] = gc[na - 1u];
        for (j = na - 1u; j > 0u; --j) gc[j] = gc[j] + gc[j - 1u];
    }
    return PT_STR_OK;
}

/*
 * _kernels._project_balance: keep Bp = -d / b2 within [blo, bhi] (eq. 12); b2 > 0 on entry.
 * A violated bound L is the hyperplane c . theta~ = 0 with c = [0, s1 L, s2]: project P~-weighted
 * onto it (theta~ -= P~ c (c . theta~) / (c . P~ c)), hard-clip theta~0, theta~1 into their box, and
 * if Bp is still outside set d = -b2 L exactly (with the new b2).
 */
static void project_balance(const pt_str_params *p, pt_rls *r, pt_real b2)
{
    const pt_real *sn = p->rls.s;
    pt_real *th = r->theta;
    pt_real bp = -(sn[2] * th[2]) / b2, lim, c1, c2, viol, pc0, pc1, pc2, cpc, b2n;
    uint32_t i;
    if (bp < p->balance_lo_kpa)
        lim = p->balance_lo_kpa;
    else if (bp > p->balance_hi_kpa)
        lim = p->balance_hi_kpa;
    else
        return;
    c1 = sn[1] * lim;
    c2 = sn[2];
    viol = c1 * th[1] + c2 * th[2];
    pc0 = r->p[0][1] * c1 + r->p[0][2] * c2;
    pc1 = r->p[1][1] * c1 + r->p[1][2] * c2;
    pc2 = r->p[2][1] * c1 + r->p[2][2] * c2;
    cpc = c1 * pc1 + c2 * pc2;
    if (cpc > PT_R(0.0)) {
        pt_real f = viol / cpc;
        th[0] -= pc0 * f;
        th[1] -= pc1 * f;
        th[2] -= pc2 * f;
    }
    for (i = 0; i < 2u; ++i) {
        if (th[i] < p->rls.lo[i])
            th[i] = p->rls.lo[i];
        else if (th[i] > p->rls.hi[i])
            th[i] = p->rls.hi[i];
    }
    b2n = sn[1] * th[1];
    bp = -(sn[2] * th[2]) / b2n;
    if (bp < p->balance_lo_kpa)
        th[2] = -b2n * p->balance_lo_kpa / sn[2];
    else if (bp > p->balance_hi_kpa)
        th[2] = -b2n * p->balance_hi_kpa / sn[2];
}

static int finite_pair_ordered(pt_real lo, pt_real hi)
{
    /* SelfTuningConfig's _pair: lo <= hi and neither NaN (infinite bounds are allowed). */
    return !isnan(lo) && !isnan(hi) && lo <= hi;
}

static int friction_params_ok(const pt_friction_params *f);

pt_status pt_str_init(pt_str_params *p, pt_str *s, const pt_str_config *cfg)
{
    /* Built in locals and copied out on success: *p and *s are untouched on error. */
    pt_str_params tp;
    pt_rls rls;
    pt_str_work wk;
    pt_real lo_u, hi_u, theta0[3], lower[3], upper[3], kappa;
    pt_rls_options opt;
    pt_status st;
    uint32_t i, n;
    int band_on;
    if (p == NULL || s == NULL || cfg == NULL) return PT_ERR_ARG;
    if (cfg->delay_samples > (uint32_t)PT_MAX_DELAY) return PT_ERR_ARG;
    /* n = deg A' + deg B' (_kernels.degrees) */
    n = (cfg->integral ? 3u : 2u) + 2u + cfg->delay_samples + (cfg->nyquist_zero ? 1u : 0u);
    lo_u = cfg->u_min_kpa;
    hi_u = cfg->u_max_kpa;
    if (!(PT_FINITE(lo_u) && PT_FINITE(hi_u) && lo_u < hi_u)) return PT_ERR_ARG;
    /* Am = Ac Ao: monic, finite, at least one closed-loop pole, at most n - 1 poles in all. */
    if (cfg->n_am < 2u || cfg->n_ao < 1u || cfg->n_ao >= cfg->n_am) return PT_ERR_ARG;
    if (cfg->n_am > n) return PT_ERR_DEGREE;
    if (!all_finite(cfg->am, cfg->n_am) || !all_finite(cfg->ao, cfg->n_ao)) return PT_ERR_ARG;
    if (cfg->am[0] != PT_R(1.0) || cfg->ao[0] != PT_R(1.0)) return PT_ERR_ARG;
    if (!PT_FINITE(cfg->a1_0) || !PT_FINITE(cfg->b2_0) || !(cfg->b2_0 > PT_R(0.0))) return PT_ERR_ARG;
    if (!PT_FINITE(cfg->balance0_kpa)) return PT_ERR_ARG;
    if (!finite_pair_ordered(cfg->a1_lo, cfg->a1_hi) || !finite_pair_ordered(cfg->b2_lo, cfg->b2_hi) ||
        !finite_pair_ordered(cfg->balance_lo_kpa, cfg->balance_hi_kpa))
        return PT_ERR_ARG;
    if (!(cfg->b2_lo > PT_R(0.0))) return PT_ERR_ARG; /* the sign of the gain is known */
    if (cfg->project &&
        !(cfg->a1_lo <= cfg->a1_0 && cfg->a1_0 <= cfg->a1_hi && cfg->b2_lo <= cfg->b2_0 && cfg->b2_0 <= cfg->b2_hi &&
          cfg->balance_lo_kpa <= cfg->balance0_kpa && cfg->balance0_kpa <= cfg->balance_hi_kpa))
        return PT_ERR_ARG;
    if (!(cfg->max_condition > PT_R(0.0))) return PT_ERR_ARG;
    if (!PT_FINITE(cfg->controller_radius) || !(cfg->controller_radius > PT_R(0.0) && cfg->controller_radius <= PT_R(1.0)))
        return PT_ERR_ARG;
    /* robust band: off (0, 0), or 0 < lo <= 1 <= hi < inf (SelfTuningConfig) */
    band_on = !(cfg->robust_band_lo == PT_R(0.0) && cfg->robust_band_hi == PT_R(0.0));
    if (band_on && !(cfg->robust_band_lo > PT_R(0.0) && cfg->robust_band_lo <= PT_R(1.0) &&
                     PT_R(1.0) <= cfg->robust_band_hi && PT_FINITE(cfg->robust_band_hi)))
        return PT_ERR_ARG;
    if (!PT_FINITE(cfg->stuck_gate_mm) || cfg->stuck_gate_mm < PT_R(0.0)) return PT_ERR_ARG;
    if (!PT_FINITE(cfg->cautious_step_mm) || cfg->cautious_step_mm < PT_R(0.0)) return PT_ERR_ARG;
    if (!PT_FINITE(cfg->trust_travel_mm) || cfg->trust_travel_mm < PT_R(0.0)) return PT_ERR_ARG;
    if (!(cfg->preview_authority >= PT_R(0.0) && cfg->preview_authority <= PT_R(1.0))) return PT_ERR_ARG;
    if (!PT_FINITE(cfg->preview_max_accel_mm) || cfg->preview_max_accel_mm < PT_R(0.0)) return PT_ERR_ARG;
    /* the jumps' history: W samples hold Ao's terms 2 + d samples late */
    if (cfg->preview && cfg->n_ao + 2u + cfg->delay_samples > PT_W) return PT_ERR_ARG;
    if (!friction_params_ok(&cfg->friction)) return PT_ERR_ARG;
    memset(&tp, 0, sizeof tp);
    /* theta0 = [-a1, b2, d] with d = -b2 Bp (eqs. 12, 14) */
    theta0[0] = -cfg->a1_0;
    theta0[1] = cfg->b2_0;
    theta0[2] = -cfg->b2_0 * cfg->balance0_kpa;
    /* bounds ((-a1_hi, b2_lo, -inf), (-a1_lo, b2_hi, inf)) */
    lower[0] = -cfg->a1_hi;
    lower[1] = cfg->b2_lo;
    lower[2] = -PT_INF;
    upper[0] = -cfg->a1_lo;
    upper[1] = cfg->b2_hi;
    upper[2] = PT_INF;
    opt = pt_rls_default_options();
    opt.directional = cfg->directional;
    opt.max_trace = cfg->max_trace;
    opt.dead_zone = cfg->dead_zone_mm;
    opt.lower = cfg->project ? lower : NULL;
    opt.upper = cfg->project ? upper : NULL;
    st = pt_rls_init(&tp.rls, &rls, 3u, cfg->forgetting, theta0, &cfg->covariance0[0][0], &opt);
    if (st != PT_OK) return st;
    for (i = 0; i < cfg->n_am; ++i) tp.am[i] = cfg->am[i];
    for (i = 0; i < cfg->n_ao; ++i) tp.ao[i] = cfg->ao[i];
    tp.balance0_kpa = cfg->balance0_kpa;
    tp.u_min_kpa = lo_u;
    tp.u_max_kpa = hi_u;
    tp.balance_lo_kpa = cfg->balance_lo_kpa;
    tp.balance_hi_kpa = cfg->balance_hi_kpa;
    tp.max_condition = cfg->max_condition;
    tp.radius = cfg->controller_radius;
    tp.band_lo = band_on ? cfg->robust_band_lo : PT_R(0.0);
    tp.band_hi = band_on ? cfg->robust_band_hi : PT_R(0.0);
    tp.stuck_gate = cfg->stuck_gate_mm;
    tp.delay = cfg->delay_samples;
    tp.nyquist_zero = cfg->nyquist_zero ? 1 : 0;
    tp.integral = cfg->integral ? 1 : 0;
    tp.setpoint_filter = cfg->setpoint_filter ? 1 : 0;
    tp.project_balance = cfg->project ? 1 : 0;
    tp.anti_windup = cfg->anti_windup ? 1 : 0;
    tp.b2_0 = cfg->b2_0;
    tp.slew = cfg->cautious_step_mm;
    tp.trust_travel = cfg->trust_travel_mm;
    tp.authority = cfg->preview_authority;
    tp.max_accel = cfg->preview_max_accel_mm;
    tp.preview = cfg->preview ? 1 : 0;
    tp.friction = cfg->friction;
    tp.friction.on = cfg->friction.on ? 1 : 0;
    tp.n_f = 2u + tp.delay + (uint32_t)tp.nyquist_zero + (uint32_t)tp.integral;
    tp.n_g = 2u + (uint32_t)tp.integral + (uint32_t)tp.nyquist_zero;
    if (str_design(&tp, cfg->a1_0, cfg->b2_0, tp.f0, tp.g0, &kappa, &wk) != PT_STR_OK) return PT_ERR_DESIGN;
    *p = tp;
    return pt_str_reset(p, s);
}

pt_status pt_str_reset(const pt_str_params *p, pt_str *s)
{
    uint32_t i;
    if (p == NULL || s == NULL) return PT_ERR_ARG;
    (void)pt_rls_reset(&p->rls, &s->rls);
    s->k = 0u;
    s->window = 0u;
    s->gated = 0u;
    s->dy_prev_mm = PT_R(0.0);
    s->v0_kpa = PT_R(0.0);
    for (i = 0; i < PT_W; ++i) {
        s->f[i] = s->fc[i] = p->f0[i];
        s->g[i] = s->gc[i] = p->g0[i];
        s->y_mm[i] = s->r_mm[i] = PT_R(0.0);
        s->ua_kpa[i] = s->v_kpa[i] = s->up_kpa[i] = PT_R(0.0);
    }
    s->balance_kpa = p->balance0_kpa;
    s->kappa = (pt_real)NAN;
    s->design_ok = 1;
    s->accepted = s->rejected = 0u;
    s->reason = PT_STR_OK;
    s->last_rejected_k = -1;
    s->b2_design = p->b2_0;
    s->q_mm = s->q_prev_mm = s->target_prev_mm = s->travel_mm = s->jump_mm = PT_R(0.0);
    for (i = 0; i < PT_W; ++i) s->j_mm[i] = PT_R(0.0);
    s->cautious = p->slew > PT_R(0.0) ? 1 : 0;
    s->started = 0;
    s->previewed = 0;
    pt_friction_reset(&p->friction, &s->friction);
    return PT_OK;
}

/* _kernels.str_fill: the histories at y (the load at rest there before the run), q = y. */
static void str_fill(pt_str *s, pt_real y)
{
    uint32_t i;
    for (i = 0; i < PT_W; ++i) {
        s->y_mm[i] = y;
        s->r_mm[i] = y;
    }
    s->q_mm = y;
    s->q_prev_mm = y;
    s->target_prev_mm = y;
    for (i = 0; i < PT_W; ++i) s->j_mm[i] = PT_R(0.0);
    s->jump_mm = PT_R(0.0);
}

pt_status pt_str_start(const pt_str_params *p, pt_str *s, pt_real position_mm, pt_real balance_kpa)
{
    if (p == NULL || s == NULL || !PT_FINITE(position_mm)) return PT_ERR_ARG;
    if (s->k != 0u) return PT_OK; /* only before the first step */
    str_fill(s, position_mm);
    s->started = 1;
    if (PT_FINITE(balance_kpa)) {
        const pt_real *sn = p->rls.s;
        pt_real b = balance_kpa, b2;
        if (p->project_balance) {
            if (b < p->balance_lo_kpa) b = p->balance_lo_kpa;
            if (b > p->balance_hi_kpa) b = p->balance_hi_kpa;
        }
        s->balance_kpa = b;
        /* d = -b2 Bp (eq. 12), as SelfTuningController.start sets it */
        b2 = sn[1] * s->rls.theta[1];
        s->rls.theta[2] = -b2 * s->balance_kpa / sn[2];
    }
    return PT_OK;
}

pt_real pt_held_balance_kpa(pt_real p1_kpa, pt_real p2_kpa)
{
    /* controllers.held_balance_kpa: VENTED_KPA = 10, ROD_GAIN = 1.1 */
    if (!PT_FINITE(p1_kpa) || !PT_FINITE(p2_kpa)) return (pt_real)NAN;
    if ((p1_kpa > p2_kpa ? p1_kpa : p2_kpa) < PT_R(10.0)) return (pt_real)NAN;
    return p1_kpa - p2_kpa / PT_R(1.1);
}

/* _kernels._shift_in: row[PT_W-1..1] = row[PT_W-2..0]; row[0] = value (newest first). */
static void shift_in(pt_real *row, pt_real value)
{
    uint32_t i;
    for (i = PT_W - 1u; i > 0u; --i) row[i] = row[i - 1u];
    row[0] = value;
}

pt_status pt_str_step(const pt_str_params *p, pt_str *s, pt_real reference_mm, pt_real position_mm,
                      pt_real *u_prime_kpa)
{
    return pt_str_step_preview(p, s, reference_mm, (pt_real)NAN, position_mm, u_prime_kpa);
}

/* G(1) / Ao(1): the gain of the robust reference response T = Ao G(1) / Ao(1) (summed in index order, as
   _kernels.reference_gain). */
static pt_real reference_gain(const pt_real *g, const pt_real *ao)
{
    pt_real gsum = PT_R(0.0), aosum = PT_R(0.0);
    uint32_t i;
    for (i = 0; i < PT_W; ++i) {
        gsum += g[i];
        aosum += ao[i];
    }
    return gsum / aosum;
}

pt_status pt_str_step_preview(const pt_str_params *p, pt_str *s, pt_real reference_mm, pt_real reference_ahead_mm,
                              pt_real position_mm, pt_real *u_prime_kpa)
{
    const pt_real r = reference_mm, y = position_mm;
    const pt_real *sn, *f, *g, *ao;
    pt_real dy = PT_R(0.0), bal, v, up, fc, phi[3] = {PT_R(0.0), PT_R(0.0), PT_R(0.0)};
    pt_real target, tp0, tgt, q;
    uint32_t i, d;
    int stuck, preview;
    if (p == NULL || s == NULL || u_prime_kpa == NULL) return PT_ERR_ARG;
    if (!PT_FINITE(r) || !PT_FINITE(y) || isinf(reference_ahead_mm)) return PT_ERR_ARG;
    preview = p->preview && !isnan(reference_ahead_mm); /* NaN: no preview this sample */
    sn = p->rls.s;
    d = p->delay;
    /* 0. The first sample fills the position and the reference histories with y: at rest before the
          run, so the first step of the law is the one from y to r (pt_str_start did it already). */
    if (s->k == 0u && !s->started) str_fill(s, y);
    /* 1. y'(t) = y(t) - y(t-1), eq. (9) */
    if (s->window >= 1u) dy = y - s->y_mm[0];
    if (s->window >= 2u + d) {
        /* 2. RLS on eq. (11): psi = [y'(t-1), u'(t-2-d), 1] (eq. 13), theta = [-a1, b2, d] (eq. 14),
              with the command actually applied (anti-windup of the estimator). */
        phi[0] = s->dy_prev_mm;
        phi[1] = s->up_kpa[1u + d];
        phi[2] = PT_R(1.0);
    }
    /* The stuck gate: the load stood still over both samples of the regression (|y'(t)|, |y'(t-1)| below
       the gate) while the model expected it to move (|predicted y'(t)| >= the gate): seal friction holds it,
       such data fit no linear model, so the estimator skips them. */
    stuck = 0;
    if (p->stuck_gate > PT_R(0.0) && s->window >= 2u + d && PT_FABS(dy) < p->stuck_gate &&
        PT_FABS(s->dy_prev_mm) < p->stuck_gate) {
        pt_real yhat = PT_R(0.0);
        for (i = 0; i < 3u; ++i) yhat += sn[i] * s->rls.theta[i] * phi[i];
        stuck = PT_FABS(yhat) >= p->stuck_gate;
    }
    if (stuck) {
        if (s->gated < UINT32_MAX) s->gated++;
    } else if (s->window >= 2u + d) {
        if (rls_update_core(&p->rls, &s->rls, phi, dy)) {
            pt_real *th = s->rls.theta;
            pt_real b2 = sn[1] * th[1], a1, kappa;
            pt_str_reason code;
            /* Projection of the balance Bp = -d / b2 (eq. 12) into its bounds. */
            if (p->project_balance && b2 > PT_R(0.0)) {
                project_balance(p, &s->rls, b2);
                b2 = sn[1] * th[1];
            }
            a1 = -sn[0] * th[0];
            /* Redesign by eq. (15); the guards keep the last accepted design. */
            code = str_design(p, a1, b2, s->fc, s->gc, &kappa, &s->work);
            s->kappa = kappa;
            if (code == PT_STR_OK) {
                for (i = 0; i < PT_W; ++i) {
                    s->f[i] = s->fc[i];
                    s->g[i] = s->gc[i];
                }
                s->b2_design = b2;
                s->design_ok = 1;
                if (s->accepted < UINT32_MAX) s->accepted++;
            } else {
                s->design_ok = 0;
                if (s->rejected < UINT32_MAX) s->rejected++;
                s->reason = code;
                s->last_rejected_k = (int64_t)s->k;
            }
            /* Bp = -d / b2 (eq. 12) when b2 > 0; otherwise the previous Bp is kept. */
            if (b2 > PT_R(0.0)) s->balance_kpa = -(sn[2] * th[2]) / b2;
        }
    }
    if (s->window >= 1u) s->dy_prev_mm = dy;
    /* 3. The law's reference q (issue 21): the target is the reference ahead with the preview, else r,
          slewed while cautious; with the preview, a change beyond the smooth part's own motion by more
          than the valves give (or the trusted acceleration) is a jump, summed into J, and q = target - J. */
    target = preview ? reference_ahead_mm : r;
    tp0 = s->target_prev_mm;
    if (s->cautious) { /* small moves before large ones */
        /* once the stuck gate has skipped an update (seal friction held the load): a quarter of the slew
           (_kernels.STUCK_SLEW_FACTOR), so the seal breaks away behind a slow reference */
        pt_real slew = s->gated > 0u ? p->slew * PT_STUCK_SLEW_FACTOR : p->slew;
        if (target >= tp0)
            tgt = (tp0 + slew < target) ? tp0 + slew : target;
        else
            tgt = (tp0 - slew > target) ? tp0 - slew : target;
        s->travel_mm += PT_FABS(tgt - tp0);
        /* it ends once the reference has travelled far enough and met the reference, or three times as far */
        if ((s->travel_mm >= p->trust_travel && tgt == target) || s->travel_mm >= PT_R(3.0) * p->trust_travel)
            s->cautious = 0;
    } else {
        tgt = target;
    }
    q = tgt;
    if (preview) {
        pt_real acc = PT_INF, e;
        if (p->authority > PT_R(0.0)) { /* b2 x the command room, mm per sample^2 */
            pt_real up_room = p->u_max_kpa - s->balance_kpa, down_room = s->balance_kpa - p->u_min_kpa;
            pt_real room = up_room < down_room ? up_room : down_room;
            acc = p->authority * s->b2_design * (room > PT_R(0.0) ? room : PT_R(0.0));
        }
        if (p->max_accel > PT_R(0.0) && p->max_accel < acc) acc = p->max_accel;
        e = (tgt - tp0) - (s->q_mm - s->q_prev_mm);
        if (PT_FABS(e) > acc || !s->previewed) s->jump_mm += e; /* the first previewed sample's offset: a jump */
        q = tgt - s->jump_mm;
        shift_in(s->j_mm, s->jump_mm);
        s->previewed = 1;
    } else { /* no preview this sample: the law without it, and no jumps pending */
        s->jump_mm = PT_R(0.0);
        shift_in(s->j_mm, PT_R(0.0));
        s->previewed = 0;
    }
    s->target_prev_mm = tgt;
    s->q_prev_mm = s->q_mm;
    s->q_mm = q;
    /* Shift y, q into their histories. */
    shift_in(s->y_mm, y);
    shift_in(s->r_mm, q);
    bal = s->balance_kpa;
    f = s->f;
    g = s->g;
    ao = p->ao;
    /* 4. The law: T r - G y with T = Ao G(1) / Ao(1) (two degrees of freedom), or G (r - y) (the paper's
          error feedback, Fig. 6); in the anti-windup form Ao v = T r - G y + (Ao - F) u_a (Astrom &
          Wittenmark, Ch. 11); without it, F v = T r - G y. */
    v = PT_R(0.0);
    if (preview) { /* T = Am / b2: y follows q 2 + d samples later, i.e. r now (B has no zeros) */
        const pt_real tb = PT_R(1.0) / s->b2_design;
        const uint32_t h = 2u + d;
        pt_real t0;
        for (i = 0; i < PT_W; ++i) v += p->am[i] * tb * s->r_mm[i] - g[i] * s->y_mm[i];
        /* the jumps take the robust reference response Ao G(1) / Ao(1) at their own time, 2 + d later */
        t0 = reference_gain(g, ao);
        for (i = 0; i + h < PT_W; ++i) v += ao[i] * t0 * s->j_mm[h + i];
    } else if (p->setpoint_filter) {
        const pt_real t0 = reference_gain(g, ao);
        for (i = 0; i < PT_W; ++i) v += ao[i] * t0 * s->r_mm[i] - g[i] * s->y_mm[i];
    } else {
        for (i = 0; i < PT_W; ++i) v += g[i] * (s->r_mm[i] - s->y_mm[i]);
    }
    if (p->anti_windup) {
        for (i = 1u; i < PT_W; ++i) v += (ao[i] - f[i]) * s->ua_kpa[i - 1u] - ao[i] * s->v_kpa[i - 1u];
    } else {
        for (i = 1u; i < PT_W; ++i) v -= f[i] * s->v_kpa[i - 1u];
    }
    /* 5. u' = sat(v + Bp) (eq. 3) to the valves' span; histories hold the applied command. */
    fc = pt_friction_step(&p->friction, &s->friction, tgt, y, dy, v); /* issue 22: 0 when off */
    up = v + bal + fc;
    if (up < p->u_min_kpa)
        up = p->u_min_kpa;
    else if (up > p->u_max_kpa)
        up = p->u_max_kpa;
    s->v0_kpa = v;
    shift_in(s->ua_kpa, up - bal - fc);
    shift_in(s->v_kpa, v);
    shift_in(s->up_kpa, up - fc); /* the regressor's command: what acts against the friction left */
    if (s->k < UINT32_MAX) s->k++;
    if (s->window < UINT32_MAX) s->window++;
    *u_prime_kpa = up;
    return PT_OK;
}

pt_status pt_str_gap(pt_str *s)
{
    if (s == NULL) return PT_ERR_ARG;
    s->window = 0u; /* _kernels.str_gap: restart the estimator's data window */
    return PT_OK;
}

pt_status pt_str_estimate(const pt_str_params *p, const pt_str *s, pt_real *a1, pt_real *b2, pt_real *balance_kpa)
{
    /* SelfTuningController.estimate: theta = s * theta~; (-theta[0], theta[1], Bp in use). */
    if (p == NULL || s == NULL) return PT_ERR_ARG;
    if (a1 != NULL) *a1 = -(p->rls.s[0] * s->rls.theta[0]);
    if (b2 != NULL) *b2 = p->rls.s[1] * s->rls.theta[1];
    if (balance_kpa != NULL) *balance_kpa = s->balance_kpa;
    return PT_OK;
}

pt_status pt_str_t_poly(const pt_str_params *p, const pt_str *s, pt_real t[PT_W])
{
    /* SelfTuningController.T; t0 summed as pt_str_step sums it, so T r is the law's term exactly. */
    uint32_t i;
    if (p == NULL || s == NULL || t == NULL) return PT_ERR_ARG;
    if (p->preview) { /* T = Am / b2 of the design in use, on the reference ahead */
        const pt_real tb = PT_R(1.0) / s->b2_design;
        for (i = 0; i < PT_W; ++i) t[i] = p->am[i] * tb;
    } else if (p->setpoint_filter) {
        const pt_real t0 = reference_gain(s->g, p->ao);
        for (i = 0; i < PT_W; ++i) t[i] = p->ao[i] * t0;
    } else {
        for (i = 0; i < PT_W; ++i) t[i] = s->g[i];
    }
    return PT_OK;
}

/* ============================================================================================== */
/* Supervisor checks: pneutune/runtime/supervisor.py                                              */
/* ============================================================================================== */

const char *pt_trip_name(pt_trip t)
{
    switch (t) {
    case PT_TRIP_NONE: return "ok";
    case PT_TRIP_WATCHDOG: return "watchdog";
    case PT_TRIP_SENSOR_NAN: return "sensor-nan";
    case PT_TRIP_SENSOR_RANGE: return "sensor-range";
    case PT_TRIP_SENSOR_STUCK: return "sensor-stuck";
    case PT_TRIP_STROKE: return "stroke";
    case PT_TRIP_PRESSURE: return "pressure";
    case PT_TRIP_SUPPLY: return "supply";
    case PT_TRIP_ESTIMATOR: return "estimator";
    case PT_TRIP_ARG: return "invalid-call";
    }
    return "unknown";
}

int pt_transducer_volts_valid(const pt_transducer *t, pt_real volts)
{
    /* devices.Transducer.volts_valid: finite and inside the span widened by the margin. */
    pt_real lo, hi;
    if (t == NULL) return 0;
    lo = (t->v_hi_v < t->v_lo_v) ? t->v_hi_v : t->v_lo_v;
    hi = (t->v_hi_v < t->v_lo_v) ? t->v_lo_v : t->v_hi_v;
    return PT_FINITE(volts) && lo - t->v_margin_v <= volts && volts <= hi + t->v_margin_v;
}

pt_real pt_transducer_from_volts(const pt_transducer *t, pt_real volts)
{
    /* devices.Transducer.from_volts, same operation order. */
    if (t == NULL) return (pt_real)NAN;
    return t->lo + (volts - t->v_lo_v) * (t->hi - t->lo) / (t->v_hi_v - t->v_lo_v);
}

static pt_transducer transducer(pt_real lo, pt_real hi, pt_real v_lo, pt_real v_hi)
{
    pt_transducer t;
    t.lo = lo;
    t.hi = hi;
    t.v_lo_v = v_lo;
    t.v_hi_v = v_hi;
    t.v_margin_v = PT_R(0.25); /* devices.Transducer.v_margin */
    return t;
}

pt_status pt_supervisor_config_default(pt_supervisor_config *cfg, const pt_valve_params *vm, pt_real stroke_mm)
{
    const pt_real margin_mm = PT_R(1.0); /* SupervisorConfig.stroke_margin_mm */
    if (cfg == NULL || vm == NULL) return PT_ERR_ARG;
    if (!PT_FINITE(stroke_mm) || !(stroke_mm > PT_R(2.0) * margin_mm)) return PT_ERR_ARG;
    memset(cfg, 0, sizeof *cfg);
    /* pneutune.devices: LVDT +-150 mm on +-10 V; pressure 0-600 kPa on 1-5 V (4-20 mA, 250 ohm);
       force +-890 N on +-10 V (Table I). */
    cfg->sensor[PT_CH_POSITION] = transducer(PT_R(-150.0), PT_R(150.0), PT_R(-10.0), PT_R(10.0));
    cfg->sensor[PT_CH_P1] = transducer(PT_R(0.0), PT_R(600.0), PT_R(1.0), PT_R(5.0));
    cfg->sensor[PT_CH_P2] = transducer(PT_R(0.0), PT_R(600.0), PT_R(1.0), PT_R(5.0));
    cfg->sensor[PT_CH_FORCE] = transducer(PT_R(-890.0), PT_R(890.0), PT_R(-10.0), PT_R(10.0));
    /* pneutune.runtime.config.SupervisorConfig defaults. */
    cfg->stroke_min_mm = margin_mm;
    cfg->stroke_max_mm = stroke_mm - margin_mm;
    cfg->p_min_kpa = PT_R(-20.0); /* regulators cannot pull a vacuum */
    cfg->p_max_kpa = PT_R(580.0);
    cfg->supply_check_fraction = PT_R(0.5);
    cfg->p_eq_kpa = vm->p_eq_kpa;
    cfg->rod_gain = vm->rod_gain;
    cfg->stuck_samples = 25u;
    cfg->watchdog_timeout_s = PT_R(0.25);
    cfg->estimator_warmup_samples = 50u;
    cfg->balance_min_kpa = vm->u_min_kpa;
    cfg->balance_max_kpa = vm->u_max_kpa;
    return PT_OK;
}

pt_status pt_supervisor_reset(pt_supervisor *s, pt_real initial_balance_kpa)
{
    if (s == NULL || !PT_FINITE(initial_balance_kpa)) return PT_ERR_ARG;
    memset(s, 0, sizeof *s);
    s->safe_balance_kpa = initial_balance_kpa;
    s->trip = PT_TRIP_NONE;
    s->trip_channel = -1;
    return PT_OK;
}

/* Supervisor._trip: the first trip latches; later ones are ignored. */
static pt_trip latch(pt_supervisor *s, pt_trip t, int32_t channel, pt_real value, pt_real time_s)
{
    if (s->trip == PT_TRIP_NONE) {
        s->trip = t;
        s->trip_channel = channel;
        s->trip_value = value;
        s->trip_time_s = time_s;
    }
    return s->trip;
}

pt_status pt_supervisor_io_start(pt_supervisor *s, pt_real now_s)
{
    if (s == NULL || !PT_FINITE(now_s)) return PT_ERR_ARG;
    s->last_good_io_s = now_s;
    s->watchdog_armed = 1u;
    return PT_OK;
}

pt_status pt_supervisor_io_ok(pt_supervisor *s, pt_real now_s)
{
    return pt_supervisor_io_start(s, now_s);
}

pt_trip pt_supervisor_io_failed(const pt_supervisor_config *cfg, pt_supervisor *s, pt_real now_s, pt_real time_s)
{
    pt_real silent;
    if (cfg == NULL || s == NULL) return PT_TRIP_ARG;
    if (s->io_misses < UINT32_MAX) s->io_misses += 1u;
    if (!s->watchdog_armed) {
        s->last_good_io_s = now_s;
        s->watchdog_armed = 1u;
    }
    silent = now_s - s->last_good_io_s;
    if (!(silent < cfg->watchdog_timeout_s)) return latch(s, PT_TRIP_WATCHDOG, -1, silent, time_s);
    return s->trip;
}

pt_trip pt_supervisor_check_measurement(const pt_supervisor_config *cfg, pt_supervisor *s,
                                        const pt_real volts[PT_N_CHANNELS], pt_real position_mm, pt_real p1_kpa,
                                        pt_real p2_kpa, pt_real time_s)
{
    int c;
    if (cfg == NULL || s == NULL || volts == NULL) return PT_TRIP_ARG;
    /* Supervisor.check_measurement returns at the first failing check; so does this. */
    for (c = 0; c < PT_N_CHANNELS; ++c) {
        pt_real v = volts[c];
        uint32_t bit = 1u << c;
        if (!PT_FINITE(v)) return latch(s, PT_TRIP_SENSOR_NAN, c, v, time_s);
        if (!pt_transducer_volts_valid(&cfg->sensor[c], v)) return latch(s, PT_TRIP_SENSOR_RANGE, c, v, time_s);
        /* Bit-identical to the previous reading: a frozen conditioner or ADC. */
        if ((s->have_last & bit) != 0u && s->last_v[c] == v) {
            if (s->same_count[c] < UINT32_MAX) s->same_count[c] += 1u;
        } else {
            s->same_count[c] = 1u;
        }
        s->last_v[c] = v;
        s->have_last |= bit;
        if (s->same_count[c] >= cfg->stuck_samples) return latch(s, PT_TRIP_SENSOR_STUCK, c, v, time_s);
    }
    if (!(cfg->stroke_min_mm <= position_mm && position_mm <= cfg->stroke_max_mm))
        return latch(s, PT_TRIP_STROKE, PT_CH_POSITION, position_mm, time_s);
    if (!(cfg->p_min_kpa <= p1_kpa && p1_kpa <= cfg->p_max_kpa)) return latch(s, PT_TRIP_PRESSURE, PT_CH_P1, p1_kpa, time_s);
    if (!(cfg->p_min_kpa <= p2_kpa && p2_kpa <= cfg->p_max_kpa)) return latch(s, PT_TRIP_PRESSURE, PT_CH_P2, p2_kpa, time_s);
    {
        /* Eqs. (1)-(2) keep the set-points' mean u1/2 + u2/(2 rod_gain) at Peq whatever the command:
           a mean chamber pressure far below Peq means the supply is gone. */
        pt_real p_mean = PT_R(0.5) * (p1_kpa + p2_kpa / cfg->rod_gain);
        pt_real p_floor = cfg->supply_check_fraction * cfg->p_eq_kpa;
        if (p_mean < p_floor) return latch(s, PT_TRIP_SUPPLY, -1, p_mean, time_s);
    }
    return s->trip;
}

pt_trip pt_supervisor_check_estimate(const pt_supervisor_config *cfg, pt_supervisor *s, pt_real a1, pt_real b2,
                                     pt_real balance_kpa, pt_real time_s)
{
    /* Supervisor.check_estimate, same order: b2, then a1, then the balance; written as "not (good)"
       so that NaN fails. */
    if (cfg == NULL || s == NULL) return PT_TRIP_ARG;
    if (!(PT_FINITE(b2) && b2 > PT_R(0.0))) return latch(s, PT_TRIP_ESTIMATOR, -1, b2, time_s);
    if (!(PT_FINITE(a1) && PT_FABS(a1) < PT_R(1.0))) return latch(s, PT_TRIP_ESTIMATOR, -1, a1, time_s);
    if (!(PT_FINITE(balance_kpa) && cfg->balance_min_kpa <= balance_kpa && balance_kpa <= cfg->balance_max_kpa))
        return latch(s, PT_TRIP_ESTIMATOR, -1, balance_kpa, time_s);
    if (s->sane_estimates < UINT32_MAX) s->sane_estimates += 1u;
    if (s->sane_estimates > cfg->estimator_warmup_samples) s->safe_balance_kpa = balance_kpa;
    return s->trip;
}

/* ---- Friction compensation (issue 22): pneutune.control.friction_comp, statement for statement ---------- */

/* SelfTuningConfig's checks of the friction settings, as the resolved numbers arrive here. */
static int friction_params_ok(const pt_friction_params *f)
{
    if (!f->on) return 1; /* off: the settings are not used */
    if (!(f->c_max >= PT_R(0.0)) || !PT_FINITE(f->c_max)) return 0;
    if (!(f->c_up0 >= PT_R(0.0) && f->c_up0 <= f->c_max)) return 0;
    if (!(f->c_down0 >= PT_R(0.0) && f->c_down0 <= f->c_max)) return 0;
    if (!(f->rate >= PT_R(0.0) && f->rate <= PT_R(1.0))) return 0;
    if (!(f->band >= PT_R(0.0)) || !PT_FINITE(f->band)) return 0;
    if (!(f->gate >= PT_R(0.0)) || !PT_FINITE(f->gate)) return 0;
    if (!(f->slew > PT_R(0.0)) || !PT_FINITE(f->slew)) return 0;
    if (!(f->ramp >= PT_R(0.0)) || !PT_FINITE(f->ramp)) return 0;
    return 1;
}

void pt_friction_reset(const pt_friction_params *p, pt_friction *s)
{
    if (p == NULL || s == NULL) return;
    s->direction = PT_R(0.0);
    s->c_up = p->c_up0;
    s->c_down = p->c_down0;
    s->comp = PT_R(0.0);
    s->extra = PT_R(0.0);
    s->target_prev_mm = (pt_real)NAN; /* no target yet: the first one is no move */
}

pt_real pt_friction_step(const pt_friction_params *p, pt_friction *s, pt_real target_mm, pt_real y_mm, pt_real dy_mm,
                         pt_real v_kpa)
{
    pt_real e_mm, direction, target, c, extra;
    /* 1. off: nothing */
    if (!p->on) return PT_R(0.0);
    /* 2. the direction: the target's while it moves; with it at rest, towards it once the load rests outside
          the band (a load still slipping keeps the direction it slips in: no hunting about the target) */
    e_mm = target_mm - y_mm;
    if (target_mm > s->target_prev_mm)
        s->direction = PT_R(1.0);
    else if (target_mm < s->target_prev_mm)
        s->direction = PT_R(-1.0);
    else if (s->direction == PT_R(0.0) || PT_FABS(dy_mm) < p->gate) {
        if (e_mm > p->band)
            s->direction = PT_R(1.0);
        else if (e_mm < -p->band)
            s->direction = PT_R(-1.0);
    }
    s->target_prev_mm = target_mm;
    direction = s->direction;
    /* 3. adapt the level of the direction moved in from the law's own effort */
    if (direction > PT_R(0.0) && dy_mm > p->gate)
        s->c_up = py_min(py_max(s->c_up + p->rate * v_kpa, PT_R(0.0)), p->c_max);
    else if (direction < PT_R(0.0) && dy_mm < -p->gate)
        s->c_down = py_min(py_max(s->c_down - p->rate * v_kpa, PT_R(0.0)), p->c_max);
    /* 4. towards +c_up, -c_down or 0, at most slew per sample */
    target = PT_R(0.0);
    if (direction > PT_R(0.0))
        target = s->c_up;
    else if (direction < PT_R(0.0))
        target = -s->c_down;
    c = s->comp;
    c += py_min(py_max(target - c, -p->slew), p->slew);
    s->comp = c;
    /* 5. breakaway: stuck off target, a ramp towards the target beyond the Coulomb level, dropped once it moves */
    extra = PT_R(0.0);
    if (PT_FABS(dy_mm) < p->gate && PT_FABS(e_mm) > p->band) {
        extra = s->extra + (e_mm > PT_R(0.0) ? p->ramp : -p->ramp);
        extra = py_min(py_max(extra, -p->c_max), p->c_max);
    }
    s->extra = extra;
    return c + extra;
}
