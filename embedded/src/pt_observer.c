/*
 * pt_observer.c -- the seal's Coulomb level observed from the measured pressures, for the tracking feed-forward
 * (issue 22; pneutune.control.friction_observer.FrictionObserver, statement for statement).
 *
 * Part of the C99 core of pneutune (include/pneutune.h: the API and the rules; src/pt_internal.h: the
 * helpers the core's files share). Every numerical routine here mirrors one in pneutune.control (the
 * Python reference) operation for operation, so that the double build reproduces it to rounding: the
 * order of additions and the comparisons are copied, not "improved". No malloc: the fit is 4 x 4.
 *
 * On a sliding load the force the chambers exert over A1, in kPa of u', u_held = p1 - p2 / 1.1 (eqs. 1-3
 * inverted), balances gravity (a constant), inertia (x a), viscous friction (x y') and the Coulomb level
 * (x sign y'): a least-squares fit of u_held on [sign y', y', 1, a] gives the Coulomb level without the load's mass.
 */
#include "pneutune.h"
#include "pt_internal.h"

#define OBS_N 4u /* the regressor's length */

void pt_observer_reset(const pt_friction_params *fr, pt_observer *o)
{
    uint32_t i, j;
    if (fr == NULL || o == NULL) return;
    o->n_ys = 0u;
    o->n_rs = 0u;
    o->u_kpa = (pt_real)NAN;
    for (i = 0; i < OBS_N; ++i) {
        for (j = 0; j < OBS_N; ++j) o->rr[i][j] = PT_R(0.0);
        o->q[i] = PT_R(0.0);
    }
    o->n_up = o->n_down = 0u;
    o->coulomb_kpa = (pt_real)NAN;
    /* SelfTuningController.reset: the array back to the config's, its tracking gain 1 */
    o->friction = *fr;
    o->friction.track_gain = PT_R(1.0);
}

int pt_observer_ready(const pt_observer *o)
{
    return o != NULL && PT_FINITE(o->coulomb_kpa) && o->coulomb_kpa >= PT_OBS_MIN_KPA;
}

/* deque(maxlen=n).append(v): oldest first, the oldest dropped once full */
static void window_append(pt_real *w, uint32_t *n, uint32_t cap, pt_real v)
{
    uint32_t i;
    if (*n < cap) {
        w[(*n)++] = v;
        return;
    }
    for (i = 1u; i < cap; ++i) w[i - 1u] = w[i];
    w[cap - 1u] = v;
}

/*
 * x = np.linalg.solve(m, b) for the 4 x 4 fit (LAPACK dgesv: LU with partial pivoting, Golub & Van Loan,
 * Algorithm 3.4.1, as pt_poly.c's lu_factor / lu_solve): the pivot is the first row of largest |entry| in the
 * column. Returns 0 when a pivot is exactly zero (numpy raises LinAlgError then), 1 otherwise. m and b are copies.
 */
static int solve4(pt_real m[OBS_N][OBS_N], const pt_real b[OBS_N], pt_real x[OBS_N])
{
    uint32_t perm[OBS_N], i, j, k;
    for (i = 0; i < OBS_N; ++i) perm[i] = i;
    for (k = 0; k < OBS_N; ++k) {
        uint32_t p = k;
        pt_real best = PT_FABS(m[k][k]);
        for (i = k + 1u; i < OBS_N; ++i) {
            pt_real v = PT_FABS(m[i][k]);
            if (v > best) {
                best = v;
                p = i;
            }
        }
        if (!(best > PT_R(0.0))) return 0;
        if (p != k) {
            uint32_t t = perm[k];
            perm[k] = perm[p];
            perm[p] = t;
            for (j = 0; j < OBS_N; ++j) {
                pt_real tmp = m[k][j];
                m[k][j] = m[p][j];
                m[p][j] = tmp;
            }
        }
        for (i = k + 1u; i < OBS_N; ++i) {
            pt_real l = m[i][k] / m[k][k];
            m[i][k] = l;
            for (j = k + 1u; j < OBS_N; ++j) m[i][j] -= l * m[k][j];
        }
    }
    for (i = 0; i < OBS_N; ++i) { /* forward (L unit), then back substitution */
        pt_real s = b[perm[i]];
        for (j = 0; j < i; ++j) s -= m[i][j] * x[j];
        x[i] = s;
    }
    for (i = OBS_N; i-- > 0u;) {
        pt_real s = x[i];
        for (j = i + 1u; j < OBS_N; ++j) s -= m[i][j] * x[j];
        x[i] = s / m[i][i];
    }
    return 1;
}

void pt_observer_observe(pt_observer *o, pt_real u_held_kpa, pt_real y_mm, pt_real ts_s)
{
    pt_real u_prev, d1, d2, v, a, sgn, phi[OBS_N], m[OBS_N][OBS_N], x[OBS_N];
    uint32_t i, j;
    if (o == NULL) return;
    window_append(o->ys, &o->n_ys, 3u, y_mm);
    u_prev = o->u_kpa;
    o->u_kpa = u_held_kpa;
    if (o->n_ys < 3u || !(PT_FINITE(u_prev) && PT_FINITE(o->ys[0]) && PT_FINITE(o->ys[1]) && PT_FINITE(o->ys[2]) &&
                          ts_s > PT_R(0.0)))
        return;
    d1 = (o->ys[1] - o->ys[0]) / ts_s;
    d2 = (o->ys[2] - o->ys[1]) / ts_s;
    if (py_min(PT_FABS(d1), PT_FABS(d2)) <= PT_OBS_SPEED_MM_S || (d1 > PT_R(0.0)) != (d2 > PT_R(0.0)))
        return; /* at rest, slow, or straddling a stop: not sliding through both samples */
    v = PT_R(0.5) * (d1 + d2);
    a = (d2 - d1) / ts_s;
    if (PT_FABS(a) > PT_OBS_MAX_ACCEL_MM_S2) return;
    sgn = v > PT_R(0.0) ? PT_R(1.0) : PT_R(-1.0);
    phi[0] = sgn;
    phi[1] = v * PT_R(1e-3); /* mm/s -> m/s: a well-scaled fit */
    phi[2] = PT_R(1.0);
    phi[3] = a * PT_R(1e-3);
    for (i = 0; i < OBS_N; ++i) {
        for (j = 0; j < OBS_N; ++j) o->rr[i][j] = PT_OBS_FORGET * o->rr[i][j] + phi[i] * phi[j];
    }
    for (i = 0; i < OBS_N; ++i) o->q[i] = PT_OBS_FORGET * o->q[i] + phi[i] * u_prev;
    if (sgn > PT_R(0.0)) {
        if (o->n_up < UINT32_MAX) o->n_up++;
    } else if (o->n_down < UINT32_MAX) {
        o->n_down++;
    }
    if (o->n_up < PT_OBS_MIN_SAMPLES || o->n_down < PT_OBS_MIN_SAMPLES) return;
    for (i = 0; i < OBS_N; ++i)
        for (j = 0; j < OBS_N; ++j) m[i][j] = o->rr[i][j];
    if (!solve4(m, o->q, x)) return;
    if (PT_FINITE(x[0])) o->coulomb_kpa = x[0];
}

void pt_observer_apply(pt_observer *o, pt_real fraction, pt_real reference_mm, pt_friction *fr)
{
    uint32_t i;
    int tracking;
    pt_real level;
    if (o == NULL || fr == NULL) return;
    window_append(o->rs, &o->n_rs, PT_FRICTION_TRACKING_SAMPLES + 1u, reference_mm);
    if (!pt_observer_ready(o) && !o->friction.on) return;
    tracking = o->n_rs == PT_FRICTION_TRACKING_SAMPLES + 1u;
    for (i = 1u; tracking && i < o->n_rs; ++i)
        if (!(o->rs[i] != o->rs[i - 1u])) tracking = 0;
    level = PT_R(0.0);
    if (pt_observer_ready(o))
        level = py_min((tracking ? fraction : PT_OBS_HOLD_FRACTION) * o->coulomb_kpa, o->friction.c_max);
    o->friction.on = 1;
    o->friction.rate = PT_R(0.0);
    fr->c_up = level;
    fr->c_down = level;
}

pt_status pt_str_observe(const pt_str_params *p, pt_str *s, pt_real position_mm, pt_real p1_kpa, pt_real p2_kpa)
{
    if (p == NULL || s == NULL) return PT_ERR_ARG;
    if (!p->observer.on) return PT_OK;
    pt_observer_observe(&s->observer, pt_held_balance_kpa(p1_kpa, p2_kpa), position_mm, p->observer.ts_s);
    return PT_OK;
}

void pt_str_observer_apply(const pt_str_params *p, pt_str *s, pt_real reference_mm, pt_real reference_ahead_mm,
                           pt_real position_mm)
{
    if (p == NULL || s == NULL || !p->observer.on) return;
    /* SelfTuningController.step refuses these before it applies the level (pt_str_law: PT_ERR_ARG) */
    if (!PT_FINITE(reference_mm) || !PT_FINITE(position_mm) || isinf(reference_ahead_mm)) return;
    pt_observer_apply(&s->observer, p->observer.fraction, reference_mm, &s->friction);
}
