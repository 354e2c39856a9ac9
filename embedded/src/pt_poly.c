/*
 * pt_poly.c -- polynomials: LU, the Diophantine equation (15) through the Sylvester matrix, its
 *   conditioning, the Schur stability test (pneutune/control/polynomials.py).
 *
 * Part of the C99 core of pneutune (include/pneutune.h: the API and the rules; src/pt_internal.h: the
 * helpers the core's files share). Every numerical routine here mirrors one in pneutune.control (the
 * Python reference) operation for operation, so that the double build reproduces it to rounding: the
 * order of additions and the comparisons are copied, not "improved". Comments cite the paper's equations.
 */
#include "pneutune.h"
#include "pt_internal.h"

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
