/*
 * pt_str.c -- the self-tuning controller: configurations, design, init, reset, start, step
 *   (pneutune/control/controllers.py, _kernels.str_design / str_step).
 *
 * Part of the C99 core of pneutune (include/pneutune.h: the API and the rules; src/pt_internal.h: the
 * helpers the core's files share). Every numerical routine here mirrors one in pneutune.control (the
 * Python reference) operation for operation, so that the double build reproduces it to rounding: the
 * order of additions and the comparisons are copied, not "improved". Comments cite the paper's equations.
 */
#include <string.h>

#include "pneutune.h"
#include "pt_internal.h"

/* Consecutive stuck-gate skips that tell a seal (issue 22; seal_caution.SEAL_EVIDENCE_SAMPLES). */
#define PT_SEAL_EVIDENCE_SAMPLES 5u

/* The cautious start's slew once the stuck gate has skipped an update (issue 21; _kernels.STUCK_SLEW_FACTOR). */
#define PT_STUCK_SLEW_FACTOR PT_R(0.25)
/* A target that passed the slewed reference between two steps met it, if within this many slew steps
   (issue 21; _kernels.CROSSING_REACH). */
#define PT_CROSSING_REACH PT_R(2.0)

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
    pt_fine_default_params(&cfg->fine); /* issue 22: fine positioning's settings, on (the paper's: off) */
    pt_pulse_default_params(&cfg->pulse); /* issue 22: slow tracking by pulses' settings, off */
    cfg->handback_ends_caution = 1;     /* issue 22: seal_caution */
    cfg->cautious_seal_hold = 0;        /* 1: no estimator update while a seal's caution slews (opt-in) */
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
    cfg->jump_spread_samples = 0u; /* issue 22: the spread jumps, off */
    cfg->jump_spread_max_mm = PT_R(12.0);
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
    cfg->friction.lead = PT_R(0.0);
    cfg->friction.track_gain = PT_R(1.0);
    cfg->friction.reversal = PT_R(0.0); /* a sign flip at the reversals */
    /* issue 22: the friction observer (pt_observer.c), off; the prior fraction while tracking, Ts 36.5 ms */
    cfg->observer.on = 0;
    cfg->observer.fraction = PT_R(0.5);
    cfg->observer.ts_s = PT_R(0.0365);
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
    /* issue 22: the Coulomb level observed from the pressures, with OBSERVER_TRACKING's settings: the whole level
       while tracking, one sample of lead, the smooth reversal at 12 mm/s (times Ts, as Python packs it) */
    cfg->observer.on = 1;
    cfg->observer.fraction = PT_R(1.0);
    cfg->friction.lead = PT_R(1.0);
    cfg->friction.track_gain = PT_R(2.0); /* the tracking fraction 1 over the prior fraction 0.5, as Python packs it */
    cfg->friction.reversal = PT_R(12.0) * PT_R(0.0365);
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
    cfg->fine.on = 0; /* issue 22: the paper's algorithm has no fine positioning (PAPER_SETTINGS) */
    return PT_OK;
}

pt_status pt_str_seal_config(pt_str_config *cfg, pt_real u_min_kpa, pt_real u_max_kpa)
{
    pt_status st = pt_str_default_config(cfg, u_min_kpa, u_max_kpa);
    if (st != PT_OK) return st;
    /* SEAL_SETTINGS over the default (issue 22, self_tuning_config.py): fine positioning (the default's) with slow
       tracking by pulses (fine_settings.track_slow); the observer fed forward whole while tracking, one sample of
       lead (friction_observer, friction_tracking_fraction 1, friction_lead_samples 1: OBSERVER_TRACKING's, set by
       pt_str_default_config already, restated so that the seal's settings are whole here) */
    cfg->fine.on = 1;
    cfg->pulse.on = 1;
    cfg->observer.on = 1;
    cfg->observer.fraction = PT_R(1.0);
    cfg->friction.lead = PT_R(1.0);
    cfg->friction.track_gain = PT_R(2.0); /* the tracking fraction 1 over the prior fraction 0.5, as Python packs it */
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
    /* issue 22: the spread jumps (0..2 more samples, the first (n + 1) / 2 early) within the same history */
    if (cfg->jump_spread_samples > 2u || !(cfg->jump_spread_max_mm >= PT_R(0.0))) return PT_ERR_ARG;
    if (cfg->preview && cfg->jump_spread_samples > 0u &&
        cfg->n_ao + 2u + cfg->delay_samples + cfg->jump_spread_samples - (cfg->jump_spread_samples + 1u) / 2u > PT_W)
        return PT_ERR_ARG;
    if (!pt_friction_params_ok(&cfg->friction)) return PT_ERR_ARG;
    if (cfg->observer.on) { /* issue 22: the observer switches the compensation on (pt_observer.c) */
        pt_friction_params fo = cfg->friction;
        fo.on = 1;
        if (!pt_friction_params_ok(&fo) || !(cfg->observer.fraction >= PT_R(0.0)) ||
            !PT_FINITE(cfg->observer.fraction) || !(cfg->observer.ts_s > PT_R(0.0)) || !PT_FINITE(cfg->observer.ts_s))
            return PT_ERR_ARG;
    }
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
    tp.jump_spread = cfg->jump_spread_samples;
    tp.jump_spread_max = cfg->jump_spread_max_mm;
    tp.preview = cfg->preview ? 1 : 0;
    tp.friction = cfg->friction;
    tp.friction.on = cfg->friction.on ? 1 : 0;
    tp.fine = cfg->fine; /* issue 22: fine positioning (pt_fine.c) */
    tp.fine.on = cfg->fine.on ? 1 : 0;
    tp.handback = cfg->handback_ends_caution ? 1 : 0;
    tp.seal_hold = cfg->cautious_seal_hold ? 1 : 0;
    tp.observer = cfg->observer; /* issue 22: the friction observer (pt_observer.c) */
    tp.observer.on = cfg->observer.on ? 1 : 0;
    if (tp.fine.on && pt_fine_check(&tp.fine) != PT_OK) return PT_ERR_ARG;
    tp.pulse = cfg->pulse; /* issue 22: slow tracking by pulses (pt_pulse.c), a part of fine positioning */
    tp.pulse.on = (cfg->pulse.on && tp.fine.on) ? 1 : 0;
    if (tp.pulse.on && pt_pulse_check(&tp.pulse) != PT_OK) return PT_ERR_ARG;
    if (!PT_FINITE(cfg->start_hold_kpa) || cfg->start_hold_kpa < PT_R(0.0)) return PT_ERR_ARG;
    tp.start_hold_kpa = cfg->start_hold_kpa; /* issue 22: a session's start on a seal */
    if (!PT_FINITE(cfg->cautious_seal_step_mm) || cfg->cautious_seal_step_mm < PT_R(0.0)) return PT_ERR_ARG;
    tp.seal_slew = cfg->cautious_seal_step_mm;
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
    s->seal_run = 0u;
    s->handback = p->handback;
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
    s->q_mm = s->q_prev_mm = s->target_prev_mm = s->travel_mm = s->jump_mm = s->gap_mm = PT_R(0.0);
    s->jump_s_mm = PT_R(0.0);
    for (i = 0; i < PT_W; ++i) s->j_mm[i] = s->js_mm[i] = PT_R(0.0);
    s->cautious = p->slew > PT_R(0.0) ? 1 : 0;
    s->started = 0;
    s->previewed = 0;
    pt_friction_reset(&p->friction, &s->friction);
    pt_fine_reset(&p->fine, &s->fine);
    pt_observer_reset(&p->friction, &s->observer);
    pt_pulse_reset(&p->fine, &s->pulse);
    return PT_OK;
}

/* _kernels.str_fill: the histories at y (the load at rest there before the run), q = y. */
void pt_str_fill(pt_str *s, pt_real y)
{
    uint32_t i;
    for (i = 0; i < PT_W; ++i) {
        s->y_mm[i] = y;
        s->r_mm[i] = y;
    }
    s->q_mm = y;
    s->q_prev_mm = y;
    s->target_prev_mm = y;
    for (i = 0; i < PT_W; ++i) s->j_mm[i] = s->js_mm[i] = PT_R(0.0);
    s->jump_mm = PT_R(0.0);
    s->jump_s_mm = PT_R(0.0);
    s->gap_mm = PT_R(0.0); /* the slewed reference starts at y: no side yet */
    /* after the first step this is fine positioning's hand-back: with a seal known it ends the caution
       (issue 22, seal_caution.caution_after_fill) */
    if (s->handback && s->k > 0u && s->seal_run >= PT_SEAL_EVIDENCE_SAMPLES) s->cautious = 0;
}

pt_status pt_str_start(const pt_str_params *p, pt_str *s, pt_real position_mm, pt_real balance_kpa)
{
    if (p == NULL || s == NULL || !PT_FINITE(position_mm)) return PT_ERR_ARG;
    if (s->k != 0u) return PT_OK; /* only before the first step */
    pt_str_fill(s, position_mm);
    s->started = 1;
    if (PT_FINITE(balance_kpa)) {
        const pt_real *sn = p->rls.s;
        pt_real b = balance_kpa, b2;
        /* a seal holds a load anywhere within its breakaway: within start_hold_kpa the commissioned balance
           (SelfTuningController.start) */
        if (p->start_hold_kpa > PT_R(0.0) && PT_FABS(b - p->balance0_kpa) <= p->start_hold_kpa) b = p->balance0_kpa;
        if (p->project_balance) {
            if (b < p->balance_lo_kpa) b = p->balance_lo_kpa;
            if (b > p->balance_hi_kpa) b = p->balance_hi_kpa;
        }
        s->balance_kpa = b;
        /* d = -b2 Bp (eq. 12), as SelfTuningController.start sets it */
        b2 = sn[1] * s->rls.theta[1];
        s->rls.theta[2] = -b2 * s->balance_kpa / sn[2];
        /* fine positioning's hold: the balance measured at rest, kept (FineLaw.start; hold_start) */
        if (p->fine.on && p->fine.hold_start == 1u) s->fine.bal = s->balance_kpa;
        if (p->fine.on && p->fine.hold_start == 2u) s->fine.bal_start = s->balance_kpa; /* for a gap (pt_str_gap) */
    }
    return PT_OK;
}

pt_status pt_str_end_approach(const pt_str_params *p, pt_str *s, pt_real p1_kpa, pt_real p2_kpa, int direction,
                              pt_real friction_kpa)
{
    pt_real held, b;
    const pt_real *sn;
    if (p == NULL || s == NULL) return PT_ERR_ARG;
    held = pt_held_balance_kpa(p1_kpa, p2_kpa);
    if (!(PT_FINITE(held) && PT_FINITE(friction_kpa) && (direction == 1 || direction == -1))) return PT_OK;
    /* SelfTuningController.end_approach: held = Bp + direction x friction at constant speed (eqs. 1-3) */
    b = held - (pt_real)direction * friction_kpa;
    if (p->project_balance) {
        if (b < p->balance_lo_kpa) b = p->balance_lo_kpa;
        if (b > p->balance_hi_kpa) b = p->balance_hi_kpa;
    }
    s->balance_kpa = b;
    /* d = -b2 Bp (eq. 12) in the normalised estimator, as Python forms it: -s1 th1 b / s2 */
    sn = p->rls.s;
    s->rls.theta[2] = -sn[1] * s->rls.theta[1] * b / sn[2];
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
    if (u_prime_kpa != NULL) /* issue 22: the observed Coulomb level applied first (pt_observer.c) */
        pt_str_observer_apply(p, s, reference_mm, reference_ahead_mm, position_mm);
    if (p != NULL && p->fine.on && p->pulse.on) { /* issue 22: slow tracking by pulses first (pt_pulse.c) */
        pt_status st = pt_pulse_hold(p, s, reference_mm, reference_ahead_mm, position_mm, u_prime_kpa);
        if (st != PT_OK || !isnan(*u_prime_kpa)) return st;
        st = pt_fine_step(p, s, reference_mm, reference_ahead_mm, position_mm, u_prime_kpa);
        if (st == PT_OK) pt_pulse_record(p, s, *u_prime_kpa);
        return st;
    }
    if (p != NULL && p->fine.on) /* issue 22: fine positioning wraps the law (pt_fine.c) */
        return pt_fine_step(p, s, reference_mm, reference_ahead_mm, position_mm, u_prime_kpa);
    return pt_str_law(p, s, reference_mm, reference_ahead_mm, position_mm, u_prime_kpa);
}

pt_status pt_str_law(const pt_str_params *p, pt_str *s, pt_real reference_mm, pt_real reference_ahead_mm,
                     pt_real position_mm, pt_real *u_prime_kpa)
{
    const pt_real r = reference_mm, y = position_mm;
    const pt_real *sn, *f, *g, *ao;
    pt_real dy = PT_R(0.0), bal, v, up, fc, phi[3] = {PT_R(0.0), PT_R(0.0), PT_R(0.0)};
    pt_real target, tp0, tgt, q;
    uint32_t i, d;
    int stuck, preview, hold;
    if (p == NULL || s == NULL || u_prime_kpa == NULL) return PT_ERR_ARG;
    if (!PT_FINITE(r) || !PT_FINITE(y) || isinf(reference_ahead_mm)) return PT_ERR_ARG;
    preview = p->preview && !isnan(reference_ahead_mm); /* NaN: no preview this sample */
    sn = p->rls.s;
    d = p->delay;
    /* 0. The first sample fills the position and the reference histories with y: at rest before the
          run, so the first step of the law is the one from y to r (pt_str_start did it already). */
    if (s->k == 0u && !s->started) pt_str_fill(s, y);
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
    /* the consecutive skips, latched once they tell a seal (seal_caution.seal_evidence) */
    if (s->seal_run < PT_SEAL_EVIDENCE_SAMPLES) s->seal_run = stuck ? s->seal_run + 1u : 0u;
    /* A seal known and the caution on: behind its slow slew the seal sticks and slips, and those samples taught
       b2 low (the law's gain high when the caution ends), so the estimator waits for the caution's end
       (_kernels.D_SEAL_HOLD; docs/control.md, "The estimator held while a seal's caution slews"). */
    hold = p->seal_hold && s->cautious && s->seal_run >= PT_SEAL_EVIDENCE_SAMPLES;
    if (stuck) {
        if (s->gated < UINT32_MAX) s->gated++;
    } else if (s->window >= 2u + d && !hold) {
        if (pt_rls_update_core(&p->rls, &s->rls, phi, dy)) {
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
        /* ... until three times the travel: then the full slew, so that it meets the reference given if the
           jump left does not fit the command room (below) */
        pt_real slew = p->slew;
        if (s->gated > 0u && s->travel_mm < PT_R(3.0) * p->trust_travel) {
            /* once a seal is known, seal_slew instead: behind the quarter a seal's first 10 mm took 4 s, sticking
               and slipping, and fine positioning pulsed the rest; at 40 mm/s (opt-in) the law lands it short */
            if (p->seal_slew > PT_R(0.0) && s->seal_run >= PT_SEAL_EVIDENCE_SAMPLES)
                slew = p->seal_slew;
            else
                slew = p->slew * PT_STUCK_SLEW_FACTOR;
        }
        if (target >= tp0)
            tgt = (tp0 + slew < target) ? tp0 + slew : target;
        else
            tgt = (tp0 - slew > target) ? tp0 - slew : target;
        /* a moving target that passed the slewed reference since the last step met it between the samples */
        if (s->gap_mm * (target - tp0) < PT_R(0.0) && PT_FABS(target - tp0) <= PT_CROSSING_REACH * slew)
            tgt = target;
        s->gap_mm = target - tgt;
        s->travel_mm += PT_FABS(tgt - tp0);
        /* it ends once the reference has travelled far enough and met the reference, or three times as far */
        if (s->travel_mm >= p->trust_travel && tgt == target) {
            s->cautious = 0;
        } else if (s->travel_mm >= PT_R(3.0) * p->trust_travel) {
            /* not met: the law takes the gap left as one jump, its first command step the reference
               response's gain times the gap (the +-15 mm lockstep trip, issues 21/22); it ends only once that
               step fits the command room on the other side of the balance (the braking after it asks for as
               much of the opposite sign): until then the full slew goes on, to meet the reference given (a
               plateau, a sine's crossing) if the jump never fits */
            const pt_real kick = (preview || p->setpoint_filter) ? reference_gain(s->g, p->ao) : s->g[0];
            const pt_real du = kick * (target - tgt);
            pt_real brake = du > PT_R(0.0) ? s->balance_kpa - p->u_min_kpa : p->u_max_kpa - s->balance_kpa;
            if (brake < PT_R(0.0)) brake = PT_R(0.0);
            if (!(PT_FABS(du) > brake)) s->cautious = 0;
        }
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
        if (PT_FABS(e) > acc || !s->previewed) { /* the first previewed sample's offset: a jump */
            /* a seal known and the smooth reference standing (a square's step): the response spread (issue 22) */
            if (p->jump_spread > 0u && s->seal_run >= PT_SEAL_EVIDENCE_SAMPLES && s->q_mm == s->q_prev_mm &&
                PT_FABS(e) <= p->jump_spread_max)
                s->jump_s_mm += e;
            else
                s->jump_mm += e;
        }
        q = tgt - s->jump_mm - s->jump_s_mm;
        shift_in(s->j_mm, s->jump_mm);
        shift_in(s->js_mm, s->jump_s_mm);
        s->previewed = 1;
    } else { /* no preview this sample: the law without it, and no jumps pending */
        s->jump_mm = PT_R(0.0);
        s->jump_s_mm = PT_R(0.0);
        shift_in(s->j_mm, PT_R(0.0));
        shift_in(s->js_mm, PT_R(0.0));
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
        if (p->jump_spread > 0u) { /* the spread jumps: the mean of n + 1 samples of J_s, (n + 1) / 2 early */
            const uint32_t n = p->jump_spread, lead = (n + 1u) / 2u;
            const pt_real wj = t0 / (pt_real)(n + 1u);
            uint32_t j;
            for (i = 0; i + h + n < PT_W + lead; ++i) {
                pt_real js = PT_R(0.0);
                for (j = 0; j <= n; ++j) js += s->js_mm[h - lead + i + j];
                v += ao[i] * wj * js;
            }
        }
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
    /* issue 22: 0 when off; with the observer, its settings (pt_observer.c) */
    fc = pt_friction_step(p->observer.on ? &s->observer.friction : &p->friction, &s->friction, tgt, y, dy, v);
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
    /* hold_start 2 (FineLaw.gap): a gap before the first entry (an approach's slide held the estimator) makes the
       start's balance the hold; bal_start is NaN unless hold_start is 2 */
    if (isnan(s->fine.bal) && !isnan(s->fine.bal_start)) s->fine.bal = s->fine.bal_start;
    pt_fine_gap(&s->fine); /* issue 22: fine positioning back to tracking */
    pt_pulse_gap(&s->pulse); /* issue 22: and slow tracking by pulses */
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

pt_status pt_str_rls(const pt_str_params *p, const pt_str *s, pt_rls_view *out)
{
    if (p == NULL || s == NULL) return PT_ERR_ARG;
    return pt_rls_read(&p->rls, &s->rls, out);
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
