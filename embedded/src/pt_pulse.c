/*
 * Slow tracking by pulses (issue 22): part of the self-tuner's fine positioning, statement for statement the Python
 * law pneutune.control.pulse_tracking.PulseTracker (its module docstring states it; docs/control.md, "Tracking the
 * slow sine by pulses"). A slow reference on a sealed cylinder is tracked by a staircase of breakaway pulses learnt
 * on line, the self-tuner's law frozen at a hold at the balance of the first entry.
 *
 * pt_str_step_preview calls pt_pulse_hold first when p->fine.on and p->pulse.on, then fine positioning
 * (pt_fine_step) when the staircase does not hold the command and pt_pulse_record, as SelfTuningController.step
 * does (siblings, not nested: the stack's worst chain stays fine positioning's). The
 * reference ahead reaches it through pt_str_preview (SelfTuningController.preview), kept in the state for one step.
 */
#include "pneutune.h"

#include <math.h>

#ifdef PT_REAL_FLOAT
#define PULSE_LOG logf
#define PULSE_COPYSIGN copysignf
#define PULSE_FABS fabsf
#else
#define PULSE_LOG log
#define PULSE_COPYSIGN copysign
#define PULSE_FABS fabs
#endif

/* Python's max(a, b) and min(a, b): the first argument unless the second is larger (smaller); so a NaN
   compares as Python's does in max() over a list. */
static pt_real py_max(pt_real a, pt_real b) { return b > a ? b : a; }
static pt_real py_min(pt_real a, pt_real b) { return b < a ? b : a; }

/* A deque of maxlen cap, oldest first: append, dropping the oldest when full. */
static void pulse_push(pt_real *a, uint32_t *n, uint32_t cap, pt_real v)
{
    uint32_t i;
    if (*n < cap) {
        a[(*n)++] = v;
        return;
    }
    for (i = 1u; i < cap; ++i) a[i - 1u] = a[i];
    a[cap - 1u] = v;
}

/* the direction's slot: 0 up (+1), 1 down (-1) */
static uint32_t pulse_slot(int d) { return d > 0 ? 0u : 1u; }

void pt_pulse_default_params(pt_pulse_params *p)
{
    if (p == NULL) return;
    /* FinePositioningConfig's track_* defaults (pneutune.control.fine_positioning); off as track_slow's */
    p->on = 0;
    p->speed_mm = PT_R(10.0) * PT_R(0.0365); /* track_speed_mm_s x the default sample time, as Python packs it */
    p->window = 16u;
    p->lead_samples = 6u;
    p->enter_mm = PT_R(0.1);
    p->tol_mm = PT_R(0.1);
    p->rest_ptp_mm = PT_R(0.035);
    p->aim = PT_R(1.0);
    p->max_move_mm = PT_R(1.5);
    p->exit_mm = PT_R(10.0);
    p->max_up_kpa = PT_R(3.0);
}

pt_status pt_pulse_check(const pt_pulse_params *p)
{
    pt_real reals[8];
    uint32_t i;
    if (p == NULL) return PT_ERR_ARG;
    reals[0] = p->speed_mm;
    reals[1] = p->enter_mm;
    reals[2] = p->tol_mm;
    reals[3] = p->rest_ptp_mm;
    reals[4] = p->aim;
    reals[5] = p->max_move_mm;
    reals[6] = p->exit_mm;
    reals[7] = p->max_up_kpa;
    for (i = 0; i < 8u; ++i)
        if (!isfinite(reals[i]) || !(reals[i] > PT_R(0.0))) return PT_ERR_ARG; /* check_track: finite, > 0 */
    if (p->window < 1u || p->window > PT_PULSE_MAX_WINDOW) return PT_ERR_ARG;
    if (p->lead_samples < 1u || p->lead_samples > PT_PULSE_MAX_AHEAD) return PT_ERR_ARG;
    return PT_OK;
}

void pt_pulse_reset(const pt_fine_params *fine, pt_pulse *t)
{
    uint32_t i, j;
    if (fine == NULL || t == NULL) return;
    t->n_rs = t->n_ys = t->n_us = t->n_ahead = 0u;
    for (i = 0; i < PT_PULSE_MAX_WINDOW + 1u; ++i) t->rs[i] = PT_R(0.0);
    for (i = 0; i < PT_FINE_MAX_REST; ++i) t->ys[i] = t->us[i] = PT_R(0.0);
    for (i = 0; i < PT_PULSE_MAX_AHEAD; ++i) t->ahead[i] = PT_R(0.0);
    t->active = 0;
    t->bal = (pt_real)NAN;
    t->hold = (pt_real)NAN;
    for (i = 0; i < 2u; ++i) {
        t->h[i] = fine->h0_kpa;
        t->nomove[i] = 0;
        t->n_obs[i] = 0u;
        for (j = 0; j < PT_FINE_MAX_MEMORY; ++j) t->obs_h[i][j] = t->obs_l[i][j] = PT_R(0.0);
    }
    t->since = 0u;
    t->dir = 0;
    t->y0 = PT_R(0.0);
    t->target = (pt_real)NAN;
    t->slow_now = 0;
    t->pulses = 0u;
}

void pt_pulse_gap(pt_pulse *t)
{
    /* PulseTracker.gap: back to the owner's law */
    if (t == NULL) return;
    t->active = 0;
    t->dir = 0;
    t->n_us = 0u;
}

pt_status pt_str_preview(const pt_str_params *p, pt_str *s, const pt_real *reference_ahead_mm, uint32_t n)
{
    uint32_t i;
    if (p == NULL || s == NULL || (n > 0u && reference_ahead_mm == NULL) || n > PT_PULSE_MAX_AHEAD) return PT_ERR_ARG;
    for (i = 0; i < n; ++i)
        if (isinf(reference_ahead_mm[i])) return PT_ERR_ARG;
    for (i = 0; i < n; ++i) s->pulse.ahead[i] = reference_ahead_mm[i];
    s->pulse.n_ahead = n;
    return PT_OK;
}

pt_status pt_str_step_preview_n(const pt_str_params *p, pt_str *s, pt_real reference_mm,
                                const pt_real *reference_ahead_mm, uint32_t n, pt_real position_mm,
                                pt_real *u_prime_kpa)
{
    pt_real ra = (pt_real)NAN;
    pt_status st;
    uint32_t law;
    if (p == NULL || s == NULL || u_prime_kpa == NULL) return PT_ERR_ARG;
    if (!isfinite(reference_mm) || !isfinite(position_mm)) return PT_ERR_ARG;
    law = p->preview ? 2u + p->delay : 0u; /* SelfTuningController._law_preview */
    if (law > 0u && n > 0u) {
        if (n < law || reference_ahead_mm == NULL) return PT_ERR_ARG;
        ra = reference_ahead_mm[law - 1u];
    }
    /* every check of the step is made here or by pt_str_preview: nothing is changed on a refusal */
    st = pt_str_preview(p, s, reference_ahead_mm, n);
    if (st != PT_OK) return st;
    st = pt_str_step_preview(p, s, reference_mm, ra, position_mm, u_prime_kpa);
    s->pulse.n_ahead = 0u; /* consumed (the tracker's step consumes it too) */
    return st;
}

/* SelfTuningController._resume(y, hold, 0): the estimator told of the gap, the law's memory at rest at y under the
   hold (u_a = v = hold - Bp, u' = hold). */
static void pulse_resume(pt_str *s, pt_real y, pt_real hold)
{
    pt_real rest;
    uint32_t i;
    s->window = 0u; /* _kernels.str_gap: the estimator's data window restarts */
    if (!isfinite(hold)) return;
    pt_str_fill(s, y);
    rest = hold - s->balance_kpa + PT_R(0.0);
    for (i = 0; i < PT_W; ++i) {
        s->ua_kpa[i] = rest;
        s->v_kpa[i] = rest;
        s->up_kpa[i] = hold;
    }
}

/* PulseTracker._slow: 1 when slow, from the reference's history and the preview ahead[0..na-1]; *target the
   reference lead_samples ahead (r without a preview). */
static int pulse_slow(const pt_str_params *p, const pt_pulse *t, pt_real r, const pt_real *ahead, uint32_t na,
                      pt_real *target)
{
    const pt_pulse_params *tp = &p->pulse;
    const uint32_t window = tp->window + 1u, rest = p->fine.rest_samples;
    uint32_t i, from, n;
    pt_real hi, lo, fastest = PT_R(0.0), prev;
    int moving, first;
    *target = na > 0u ? ahead[(tp->lead_samples < na ? tp->lead_samples : na) - 1u] : r;
    if (t->n_rs < window) return 0;
    /* recent = rs[-rest_samples:] + ahead */
    from = t->n_rs > rest ? t->n_rs - rest : 0u;
    hi = lo = t->rs[from];
    for (i = from + 1u; i < t->n_rs; ++i) {
        hi = py_max(hi, t->rs[i]);
        lo = py_min(lo, t->rs[i]);
    }
    for (i = 0; i < na; ++i) {
        hi = py_max(hi, ahead[i]);
        lo = py_min(lo, ahead[i]);
    }
    moving = hi != lo;
    /* fastest = max(|b - a|) over seq = rs + ahead, consecutive pairs */
    n = t->n_rs + na;
    prev = t->rs[0];
    first = 1;
    for (i = 1u; i < n; ++i) {
        const pt_real b = i < t->n_rs ? t->rs[i] : ahead[i - t->n_rs];
        const pt_real d = PULSE_FABS(b - prev);
        if (first) {
            fastest = d;
            first = 0;
        } else {
            fastest = py_max(fastest, d);
        }
        prev = b;
    }
    return moving && fastest < tp->speed_mm;
}

/* PulseTracker._adapt: the move (mm, > 0 towards the target) the last pulse of direction d made. */
static void pulse_adapt(const pt_fine_params *fp, pt_pulse *t, int d, pt_real move)
{
    const uint32_t k = pulse_slot(d);
    const pt_real h = t->h[k];
    if (move < fp->detect_mm) { /* did not break free: higher next time */
        t->nomove[k] = 1;
        t->h[k] = py_min(t->n_obs[k] == 0u ? h * (PT_R(1.0) + fp->grow) : h + fp->step_kpa, fp->max_kpa);
        return;
    }
    t->nomove[k] = 0;
    if (t->n_obs[k] < fp->memory) {
        t->obs_h[k][t->n_obs[k]] = h;
        t->obs_l[k][t->n_obs[k]] = PULSE_LOG(move);
        t->n_obs[k]++;
    } else {
        uint32_t j;
        for (j = 1u; j < fp->memory; ++j) {
            t->obs_h[k][j - 1u] = t->obs_h[k][j];
            t->obs_l[k][j - 1u] = t->obs_l[k][j];
        }
        t->obs_h[k][fp->memory - 1u] = h;
        t->obs_l[k][fp->memory - 1u] = PULSE_LOG(move);
    }
}

/* PulseTracker._height: the height for a move of min(aim err, max_move_mm): ln(move) a line of the height over the
   moves remembered (log_move_fit: least squares, the slope slope_per_kpa while the heights barely differ, kept
   within 1/5 .. 2 x it), bounded near the heights seen. */
static pt_real pulse_height(const pt_str_params *p, const pt_pulse *t, int d, pt_real err)
{
    const pt_fine_params *fp = &p->fine;
    const pt_pulse_params *tp = &p->pulse;
    const uint32_t k = pulse_slot(d), n = t->n_obs[k];
    const pt_real *hs = t->obs_h[k], *ls = t->obs_l[k];
    const pt_real h_last = t->h[k];
    pt_real hm = PT_R(0.0), lm = PT_R(0.0), sxx = PT_R(0.0), slope = fp->slope_per_kpa, h, hmin, hmax;
    uint32_t j;
    if (n == 0u) return h_last;
    for (j = 0; j < n; ++j) hm += hs[j];
    hm = hm / (pt_real)n;
    for (j = 0; j < n; ++j) lm += ls[j];
    lm = lm / (pt_real)n;
    for (j = 0; j < n; ++j) sxx += (hs[j] - hm) * (hs[j] - hm);
    if (sxx > PT_R(0.05)) {
        pt_real sxy = PT_R(0.0);
        for (j = 0; j < n; ++j) sxy += (hs[j] - hm) * (ls[j] - lm);
        slope = sxy / sxx;
        slope = py_min(py_max(slope, fp->slope_per_kpa / PT_R(5.0)), PT_R(2.0) * fp->slope_per_kpa);
    }
    h = hm + (PULSE_LOG(py_min(tp->aim * err, tp->max_move_mm)) - lm) / slope;
    hmin = hmax = hs[0];
    for (j = 1u; j < n; ++j) {
        hmin = py_min(hmin, hs[j]);
        hmax = py_max(hmax, hs[j]);
    }
    h = py_min(py_max(h, hmin - fp->max_down_kpa), hmax + tp->max_up_kpa);
    if (t->nomove[k]) h = py_max(h, h_last + fp->step_kpa);
    return py_min(py_max(h, PT_R(0.0)), fp->max_kpa);
}

/* PulseTracker._shape (FineLaw._shape, fine_shape): the fraction of the height at the pulse's i-th sample, 1
   first: ramp_samples n steps of 1/(n+1) up, pulse_samples at 1, n steps down (n 0: the square pulse). */
static pt_real pulse_shape(const pt_fine_params *fp, uint32_t i)
{
    const uint32_t n = fp->ramp_samples;
    uint32_t k;
    if (i <= n) return (pt_real)i / ((pt_real)n + PT_R(1.0));
    k = fp->pulse_samples + 2u * n + 1u - i; /* samples from the end, 1 the last */
    if (k <= n) return (pt_real)k / ((pt_real)n + PT_R(1.0));
    return PT_R(1.0);
}

/* PulseTracker._pulse: the command while the staircase holds it. */
static pt_real pulse_pulse(const pt_str_params *p, pt_pulse *t, pt_real target)
{
    const pt_fine_params *fp = &p->fine;
    const pt_real gap = t->bal - t->hold;
    pt_real a, b, ym, e;
    int d;
    t->hold = PULSE_FABS(gap) <= fp->slew_kpa ? t->bal : t->hold + PULSE_COPYSIGN(fp->slew_kpa, gap);
    if (t->since < UINT32_MAX) t->since++;
    if (t->since <= fp->pulse_samples + 2u * fp->ramp_samples)
        return t->hold + (pt_real)t->dir * t->h[pulse_slot(t->dir)] * pulse_shape(fp, t->since);
    if (t->hold != t->bal || t->since <= fp->pulse_samples + 2u * fp->ramp_samples + 1u) return t->hold;
    /* the last 2 readings (rest_samples >= 2, and the window is full since the entry) */
    a = t->ys[t->n_ys - 2u];
    b = t->ys[t->n_ys - 1u];
    if (py_max(a, b) - py_min(a, b) >= p->pulse.rest_ptp_mm) return t->hold; /* still sliding */
    ym = PT_R(0.5) * (a + b);
    if (t->dir != 0) {
        pulse_adapt(fp, t, t->dir, (pt_real)t->dir * (ym - t->y0));
        t->dir = 0;
    }
    e = target - ym;
    if (PULSE_FABS(e) <= p->pulse.tol_mm) return t->hold;
    d = e > PT_R(0.0) ? 1 : -1;
    t->h[pulse_slot(d)] = pulse_height(p, t, d, PULSE_FABS(e));
    t->dir = d;
    t->y0 = ym;
    t->since = 1u;
    if (t->pulses < UINT32_MAX) t->pulses++;
    return t->hold + (pt_real)d * t->h[pulse_slot(d)] * pulse_shape(fp, 1u);
}

/* PulseTracker.record: the command u the owner gave this sample; at_rest_mode 1 while fine positioning holds it.
   Enters from the next sample. */
static void pulse_record(const pt_str_params *p, pt_str *s, pt_real u, int at_rest_mode)
{
    const pt_fine_params *fp = &p->fine;
    const pt_pulse_params *tp = &p->pulse;
    pt_pulse *t = &s->pulse;
    const uint32_t n = fp->rest_samples;
    pt_real sum = PT_R(0.0), hi, lo, e;
    uint32_t i;
    int rest, winding;
    pulse_push(t->us, &t->n_us, n, u);
    if (at_rest_mode || !t->slow_now || t->n_ys < n || t->n_us < n) return;
    for (i = 0; i < t->n_ys; ++i) sum += t->ys[i];
    e = t->target - sum / (pt_real)t->n_ys;
    hi = lo = t->ys[0];
    for (i = 1u; i < t->n_ys; ++i) {
        hi = py_max(hi, t->ys[i]);
        lo = py_min(lo, t->ys[i]);
    }
    rest = hi - lo < tp->rest_ptp_mm;
    winding = PULSE_COPYSIGN(PT_R(1.0), e) * (u - t->us[0]) > fp->stuck_du_kpa;
    if (rest && PULSE_FABS(e) > tp->enter_mm && winding) {
        t->active = 1;
        t->hold = u;
        if (isnan(t->bal)) t->bal = s->balance_kpa; /* the hold: the balance at the first entry, kept */
        t->since = fp->pulse_samples + 2u * fp->ramp_samples + 1u; /* stuck now: the first pulse fires at once */
        t->dir = 0;
    }
}

pt_status pt_pulse_hold(const pt_str_params *p, pt_str *s, pt_real reference_mm, pt_real reference_ahead_mm,
                        pt_real position_mm, pt_real *u_prime_kpa)
{
    const pt_real r = reference_mm, y = position_mm;
    pt_pulse *t;
    uint32_t na = 0u, m;
    int slow;
    if (p == NULL || s == NULL || u_prime_kpa == NULL) return PT_ERR_ARG;
    if (!isfinite(r) || !isfinite(y) || isinf(reference_ahead_mm)) return PT_ERR_ARG;
    t = &s->pulse;
    /* SelfTuningController.preview: the tracker's preview, the first preview_samples = max(2 + d, lead) elements
       (with the preview on; none without), consumed by this step */
    m = p->preview ? (2u + p->delay > p->pulse.lead_samples ? 2u + p->delay : p->pulse.lead_samples) : 0u;
    if (m > 0u) na = t->n_ahead < m ? t->n_ahead : m;
    t->n_ahead = 0u; /* its elements stay in t->ahead for this step */
    /* PulseTracker.step */
    pulse_push(t->rs, &t->n_rs, p->pulse.window + 1u, r);
    pulse_push(t->ys, &t->n_ys, p->fine.rest_samples, y);
    slow = pulse_slow(p, t, r, t->ahead, na, &t->target);
    t->slow_now = slow;
    *u_prime_kpa = (pt_real)NAN;
    if (t->active) {
        if (!slow || PULSE_FABS(r - y) > p->pulse.exit_mm) {
            t->active = 0;
            t->dir = 0;
            t->n_us = 0u;
            pulse_resume(s, y, t->hold);
        } else {
            *u_prime_kpa = pulse_pulse(p, t, t->target);
        }
    }
    return PT_OK;
}

void pt_pulse_record(const pt_str_params *p, pt_str *s, pt_real u_prime_kpa)
{
    if (p == NULL || s == NULL) return;
    pulse_record(p, s, u_prime_kpa, s->fine.mode != 0); /* fine_law.fine: fine positioning holds the command */
}
