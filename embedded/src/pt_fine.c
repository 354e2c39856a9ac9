/*
 * Fine positioning at rest (issue 22): the self-tuner's mode, statement for statement the Python law
 * pneutune.control.fine_positioning.FineLaw (its module docstring states it; docs/control.md, "Fine positioning
 * at rest"). With the reference at rest and a seal holding the load off target while the law winds, the law is
 * frozen, the command holds the balance and breakaway pulses learnt on line move the load.
 *
 * pt_str_step_preview calls pt_fine_step in one place when p->fine.on; pt_fine_step calls the law
 * (pt_str_law) while tracking. The friction observer (observe_friction) is Python only.
 */
#include "pneutune.h"

#include <math.h>

#ifdef PT_REAL_FLOAT
#define FINE_LOG logf
#define FINE_COPYSIGN copysignf
#define FINE_FABS fabsf
#define FINE_SQRT sqrtf
#else
#define FINE_LOG log
#define FINE_COPYSIGN copysign
#define FINE_FABS fabs
#define FINE_SQRT sqrt
#endif
#define FINE_FINITE(x) (isfinite(x))
#define FINE_WIDE_CREEP_FRACTION PT_R(0.25) /* fine_positioning.WIDE_CREEP_FRACTION: a wide pulse's creep */
#define FINE_CLIMB_MOVES 3u /* fine_positioning.CLIMB_MOVES: moves a direction makes before its raise climbs */
#define FINE_QUIET_WINDOWS 3u /* fine_positioning.QUIET_WINDOWS: rest windows pooled before the quiet test applies */
/* seal_caution.SEAL_EVIDENCE_SAMPLES (pt_str.c's PT_SEAL_EVIDENCE_SAMPLES): the stuck gate's skips that tell a seal */
#define FINE_SEAL_EVIDENCE_SAMPLES 5u

enum { FINE_TRACK = 0, FINE_SETTLE = 1, FINE_PULSE = 2, FINE_DONE = 3 };

/* Python's max(a, b) and min(a, b): the first argument unless the second is larger (smaller). */
static pt_real py_max(pt_real a, pt_real b) { return b > a ? b : a; }
static pt_real py_min(pt_real a, pt_real b) { return b < a ? b : a; }

/* A deque of maxlen cap, oldest first: append, dropping the oldest when full. */
static void fine_push(pt_real *a, uint32_t *n, uint32_t cap, pt_real v)
{
    uint32_t i;
    if (*n < cap) {
        a[(*n)++] = v;
        return;
    }
    for (i = 1u; i < cap; ++i) a[i - 1u] = a[i];
    a[cap - 1u] = v;
}

static pt_real fine_max(const pt_real *a, uint32_t n)
{
    pt_real m = a[0];
    uint32_t i;
    for (i = 1u; i < n; ++i) m = py_max(m, a[i]);
    return m;
}

static pt_real fine_min(const pt_real *a, uint32_t n)
{
    pt_real m = a[0];
    uint32_t i;
    for (i = 1u; i < n; ++i) m = py_min(m, a[i]);
    return m;
}

/* sum(a) / len(a), summed oldest first as Python's sum over the deque */
static pt_real fine_mean(const pt_real *a, uint32_t n)
{
    pt_real sum = PT_R(0.0);
    uint32_t i;
    for (i = 0; i < n; ++i) sum += a[i];
    return sum / (pt_real)n;
}

/* the direction's slot: 0 up (+1), 1 down (-1) */
static uint32_t fine_slot(int d) { return d > 0 ? 0u : 1u; }

void pt_fine_default_params(pt_fine_params *p)
{
    if (p == NULL) return;
    /* FinePositioningConfig's defaults (pneutune.control.fine_positioning); on as SelfTuningConfig's
       fine_positioning (issue 22: the default since it told seals from free loads; the paper's config: off) */
    p->on = 1;
    p->band_mm = PT_R(0.03);
    p->range_mm = PT_R(5.0);
    p->exit_mm = PT_R(6.0);
    p->rest_samples = 4u;
    p->rest_ptp_mm = PT_R(0.06);
    p->detect_mm = PT_R(0.008);
    p->slew_kpa = PT_R(6.0);
    p->pulse_samples = 2u;
    p->h0_kpa = PT_R(25.0);
    p->grow = PT_R(0.12);
    p->step_kpa = PT_R(0.5);
    p->max_up_kpa = PT_R(3.0);
    p->max_down_kpa = PT_R(2.0);
    p->slope_per_kpa = PT_R(1.5);
    p->max_kpa = PT_R(150.0);
    p->aim = PT_R(0.6);
    p->stuck_du_kpa = PT_R(3.0);
    p->stuck_evidence = 2u;
    p->free_evidence = 1u;
    p->free_pass_mm = PT_R(0.1);
    p->settle_max_samples = 20u;
    p->kick = PT_R(0.0);
    p->max_move_mm = PT_R(0.2);
    p->far_aim = PT_R(0.6);
    p->memory = 6u;
    p->range_step = PT_R(0.5);
    p->entry_floor = PT_R(1.0);
    p->stop_mm = PT_R(0.08);
    p->ramp_samples = 0u;
    p->far_up_kpa = PT_R(0.0);
    p->far_up_mm = PT_R(1.0);
    p->first_move_mm = PT_R(0.024);
    p->climb = PT_R(2.0);
    p->rise_samples = 0u;
    p->bracket_mm = PT_R(1.0);
    p->far_wide_samples = 1u;
    p->far_wide_mm = PT_R(3.0);
    p->jump_balance = PT_R(0.0);
    p->quiet_mm = PT_R(0.05);
    p->quiet_sigmas = PT_R(2.0);
    p->wait_target = 2u; /* issue 21's start acceptance: only with a seal known */
    p->hold_start = 2u;  /* the balance the start measured at rest once a gap (an approach) came first */
    p->entry_jump_kpa = PT_R(6.0); /* the entry's hold from a command that has acted */
    p->drift_sigmas = PT_R(6.0);   /* the done hold's drift tolerance from the noise */
    p->level_step_kpa = PT_R(1.0); /* a pulse back at a level unlearnt that way: the extra raise */
}

pt_status pt_fine_check(const pt_fine_params *p)
{
    pt_real reals[32];
    uint32_t i;
    if (p == NULL) return PT_ERR_ARG;
    reals[0] = p->band_mm;
    reals[1] = p->range_mm;
    reals[2] = p->exit_mm;
    reals[3] = p->rest_ptp_mm;
    reals[4] = p->detect_mm;
    reals[5] = p->slew_kpa;
    reals[6] = p->h0_kpa;
    reals[7] = p->grow;
    reals[8] = p->step_kpa;
    reals[9] = p->max_up_kpa;
    reals[10] = p->max_down_kpa;
    reals[11] = p->slope_per_kpa;
    reals[12] = p->max_kpa;
    reals[13] = p->aim;
    reals[14] = p->stuck_du_kpa;
    reals[15] = p->kick;
    reals[16] = p->max_move_mm;
    reals[17] = p->far_aim;
    reals[18] = p->free_pass_mm;
    reals[19] = p->range_step;
    reals[20] = p->entry_floor;
    reals[21] = p->stop_mm;
    reals[22] = p->far_up_kpa;
    reals[23] = p->far_up_mm;
    reals[24] = p->first_move_mm;
    reals[25] = p->bracket_mm;
    reals[26] = p->far_wide_mm;
    reals[27] = p->quiet_mm;
    reals[28] = p->quiet_sigmas;
    reals[29] = p->entry_jump_kpa;
    reals[30] = p->drift_sigmas;
    reals[31] = p->level_step_kpa;
    for (i = 0; i < 32u; ++i)
        if (!FINE_FINITE(reals[i]) || reals[i] < PT_R(0.0)) return PT_ERR_ARG;
    if (p->pulse_samples < 1u || p->rest_samples < 2u || p->rest_samples > PT_FINE_MAX_REST) return PT_ERR_ARG;
    if (p->memory < 1u || p->memory > PT_FINE_MAX_MEMORY) return PT_ERR_ARG;
    if (p->ramp_samples > 1000000u || p->rise_samples > 1000000u || p->far_wide_samples > 1000000u)
        return PT_ERR_ARG; /* the pulse's length */
    if (!(p->climb >= PT_R(1.0) && p->climb <= PT_R(4.0))) return PT_ERR_ARG; /* FINE_MAX_CLIMB; NaN refused */
    if (!(p->jump_balance >= PT_R(0.0) && p->jump_balance <= PT_R(1.0))) return PT_ERR_ARG; /* NaN refused */
    if (p->wait_target > 2u) return PT_ERR_ARG;
    if (p->hold_start > 2u) return PT_ERR_ARG;
    if (!(p->range_mm < p->exit_mm)) return PT_ERR_ARG; /* an entry beyond exit_mm: handed back at once, mode off */
    if (!(p->detect_mm > PT_R(0.0) && p->slope_per_kpa > PT_R(0.0) && p->aim > PT_R(0.0) &&
          p->max_move_mm > PT_R(0.0)))
        return PT_ERR_ARG;
    return PT_OK;
}

void pt_fine_reset(const pt_fine_params *p, pt_fine *f)
{
    uint32_t i;
    if (p == NULL || f == NULL) return;
    f->n_ys = f->n_rs = f->n_us = 0u;
    for (i = 0; i < PT_FINE_MAX_REST; ++i) f->ys[i] = f->rs[i] = f->us[i] = PT_R(0.0);
    f->mode = FINE_TRACK;
    f->hold = (pt_real)NAN;
    f->bal = (pt_real)NAN;
    f->bal_start = (pt_real)NAN;
    for (i = 0; i < 2u; ++i) {
        uint32_t j;
        f->h[i] = p->h0_kpa;
        f->nomove[i] = 0;
        f->searched[i] = 0;
        f->raise[i] = PT_R(0.0);
        f->n_obs[i] = 0u;
        for (j = 0; j < PT_FINE_MAX_MEMORY; ++j) f->obs_h[i][j] = f->obs_l[i][j] = f->obs_r[i][j] = PT_R(0.0);
    }
    f->count = 0u;
    f->dir = 0;
    f->width = p->pulse_samples;
    f->e0 = f->y0 = PT_R(0.0);
    f->r = (pt_real)NAN;
    f->r_at = (pt_real)NAN;
    f->span = (pt_real)NAN;
    f->stuck_seen = 0u;
    f->free_seen = 0u;
    f->pulses = 0u;
    f->done_tol = PT_R(2.0) * p->band_mm;
    f->done_e = PT_R(0.0);
    f->noise_ss = PT_R(0.0);
    f->noise_n = 0u;
}

void pt_fine_gap(pt_fine *f)
{
    /* FineLaw._leave: back to tracking; a pulse cut short is not measured */
    if (f == NULL) return;
    f->mode = FINE_TRACK;
    f->count = 0u;
    f->dir = 0;
}

/* FineLaw._free: free evidence (the hold did not hold the load): the shortcut disarmed, counted. */
static void fine_free(pt_fine *f)
{
    f->stuck_seen = 0u;
    if (f->free_seen < UINT32_MAX) f->free_seen++;
}

static int fine_at_rest(const pt_fine_params *p, const pt_fine *f)
{
    return f->n_ys == p->rest_samples && fine_max(f->ys, f->n_ys) - fine_min(f->ys, f->n_ys) < p->rest_ptp_mm;
}

/* FineLaw._resume / SelfTuningController._resume: the estimator told of the gap; the law's memory at rest at y
   under the hold, pre-wound by kick x the direction's height once it has moved; at a reference move, jump_balance x
   the hold's offset from the balance dropped where it points along the move (the seal's, a net force once free). */
static void fine_resume(const pt_str_params *p, pt_str *s, pt_real y, int d, int move)
{
    pt_fine *f = &s->fine;
    pt_real kick = PT_R(0.0), rest, off;
    uint32_t i;
    if (d != 0 && f->n_obs[fine_slot(d)] > 0u) kick = (pt_real)d * p->fine.kick * f->h[fine_slot(d)];
    off = f->hold - s->balance_kpa;
    if (move && (pt_real)d * off > PT_R(0.0)) kick -= p->fine.jump_balance * off;
    s->window = 0u; /* pt_str_gap's estimator part (the mode leaves below, in the caller) */
    if (!FINE_FINITE(f->hold)) return;
    pt_str_fill(s, y);
    rest = f->hold - s->balance_kpa + kick;
    for (i = 0; i < PT_W; ++i) {
        s->ua_kpa[i] = rest;
        s->v_kpa[i] = rest;
        s->up_kpa[i] = f->hold;
    }
}

/* FineLaw._adapt: the move (mm, > 0 towards the target) that the height in use for direction d made. */
static void fine_adapt(const pt_fine_params *p, pt_fine *f, int d, pt_real move, pt_real want)
{
    const uint32_t k = fine_slot(d);
    const pt_real h = f->h[k];
    /* a wide far pulse that crept less than FINE_WIDE_CREEP_FRACTION of its aim did not break the seal free
       either (FineLaw._adapt) */
    const pt_real goal = py_min(p->aim * want, py_max(p->max_move_mm, p->far_aim * want));
    const int crept = f->width != p->pulse_samples && move < FINE_WIDE_CREEP_FRACTION * goal;
    if (move < p->detect_mm || crept) { /* too low to break the seal free: higher next time */
        if (p->first_move_mm > PT_R(0.0) && !f->searched[k]) {
            /* still searching: a move remembered at this height or lower was the noise (no pre-sliding): forgotten */
            uint32_t i, m = 0u;
            for (i = 0u; i < f->n_obs[k]; ++i) {
                if (f->obs_h[k][i] > h) {
                    f->obs_h[k][m] = f->obs_h[k][i];
                    f->obs_l[k][m] = f->obs_l[k][i];
                    f->obs_r[k][m] = f->obs_r[k][i];
                    ++m;
                }
            }
            f->n_obs[k] = m;
        }
        f->nomove[k] = 1;
        if (f->n_obs[k] == 0u) {
            f->h[k] = py_min(h * (PT_R(1.0) + p->grow), p->max_kpa);
            return;
        }
        /* far off (beyond two of the largest moves aimed at), the direction having moved FINE_CLIMB_MOVES times,
           the raise grows x climb per unmoving pulse in a row (FineLaw._adapt) */
        f->raise[k] = (f->raise[k] > PT_R(0.0) && want > PT_R(2.0) * p->max_move_mm && f->n_obs[k] >= FINE_CLIMB_MOVES)
                          ? f->raise[k] * p->climb
                          : p->step_kpa;
        {
            /* a pulse back at a level this direction has not moved at (no move remembered within bracket_mm of the
               target; FineLaw._adapt): its heights were learnt at the other level, level_step_kpa more a pulse */
            pt_real rise = f->raise[k];
            if (p->level_step_kpa > PT_R(0.0) && f->searched[k]) {
                uint32_t i, here = 0u;
                for (i = 0u; i < f->n_obs[k]; ++i)
                    if (FINE_FABS(f->obs_r[k][i] - f->r) <= p->bracket_mm) here = 1u;
                if (!here) rise += p->level_step_kpa;
            }
            f->h[k] = py_min(h + rise, p->max_kpa);
        }
        return;
    }
    f->nomove[k] = 0;
    if (move >= p->first_move_mm) f->searched[k] = 1;
    f->raise[k] = PT_R(0.0);
    if (f->width != p->pulse_samples) return; /* a wide far pulse's move: not of the memory's pulses */
    if (f->n_obs[k] < p->memory) {
        f->obs_h[k][f->n_obs[k]] = h;
        f->obs_l[k][f->n_obs[k]] = FINE_LOG(move);
        f->obs_r[k][f->n_obs[k]] = f->r; /* the target it was fired at */
        f->n_obs[k]++;
    } else {
        uint32_t j;
        for (j = 1u; j < p->memory; ++j) {
            f->obs_h[k][j - 1u] = f->obs_h[k][j];
            f->obs_l[k][j - 1u] = f->obs_l[k][j];
            f->obs_r[k][j - 1u] = f->obs_r[k][j];
        }
        f->obs_h[k][p->memory - 1u] = h;
        f->obs_l[k][p->memory - 1u] = FINE_LOG(move);
        f->obs_r[k][p->memory - 1u] = f->r;
    }
}

/* pulse_tracking.log_move_fit: ln(move) against the height over n > 0 moves by least squares: their mean height,
   mean ln move and the slope per kPa (slope_per_kpa while the heights barely differ, else within 1/5 .. 2 x it). */
static pt_real fine_fit(const pt_fine_params *p, const pt_real *hs, const pt_real *ls, uint32_t n, pt_real *hm,
                        pt_real *lm)
{
    pt_real sxx = PT_R(0.0), slope = p->slope_per_kpa;
    uint32_t j;
    *hm = fine_mean(hs, n);
    *lm = fine_mean(ls, n);
    for (j = 0; j < n; ++j) sxx += (hs[j] - *hm) * (hs[j] - *hm);
    if (sxx > PT_R(0.05)) {
        pt_real sxy = PT_R(0.0);
        for (j = 0; j < n; ++j) sxy += (hs[j] - *hm) * (ls[j] - *lm);
        slope = sxy / sxx;
        slope = py_min(py_max(slope, p->slope_per_kpa / PT_R(5.0)), PT_R(2.0) * p->slope_per_kpa);
    }
    return slope;
}

/* FineLaw._stop: |e| within stop_mm and the fit's move at the lowest height the law may fire that way (the least
   height seen less max_down_kpa) larger than 2 |e| (|e| > band_mm >= 0 here): a pulse would land farther off, or
   not move and chatter. */
static int fine_stop(const pt_fine_params *p, const pt_fine *f, pt_real e)
{
    const uint32_t k = fine_slot(e > PT_R(0.0) ? 1 : -1), n = f->n_obs[k];
    pt_real hm, lm, slope;
    if (!(FINE_FABS(e) <= p->stop_mm && n > 0u)) return 0;
    slope = fine_fit(p, f->obs_h[k], f->obs_l[k], n, &hm, &lm);
    return lm + slope * (fine_min(f->obs_h[k], n) - p->max_down_kpa - hm) > FINE_LOG(PT_R(2.0) * FINE_FABS(e));
}

/* FineLaw._rest_sd: the rest mean's standard deviation, the readings' scatter about their means in the done windows
   pooled so far (at least one) over sqrt(rest_samples) */
static pt_real fine_rest_sd(const pt_fine_params *p, const pt_fine *f)
{
    const pt_real n = (pt_real)p->rest_samples;
    return FINE_SQRT(f->noise_ss / ((pt_real)f->noise_n * (n - PT_R(1.0))) / n);
}

/* FineLaw._quiet: inside the goal's band beyond the noise: |e| + quiet_sigmas x the rest mean's standard deviation
   (the readings' scatter pooled over windows of rest_samples readings apart while done, at least FINE_QUIET_WINDOWS
   of them, over sqrt(rest_samples)) within quiet_mm. A hold there is inside issue 22's 0.05 mm goal, and its
   pulses chase the LVDT's noise. */
static int fine_quiet(const pt_fine_params *p, const pt_fine *f, pt_real e)
{
    if (!(p->quiet_mm > PT_R(0.0) && f->noise_n >= FINE_QUIET_WINDOWS)) return 0;
    return FINE_FABS(e) + p->quiet_sigmas * fine_rest_sd(p, f) <= p->quiet_mm;
}

/* FineLaw._drift_tol: done, the distance from the target beyond which the rest mean hands back: |e| when done + the
   larger of 2 band_mm and drift_sigmas x the rest mean's standard deviation (pooled as fine_quiet's, once
   FINE_QUIET_WINDOWS windows are): at 2-3 x the LVDT's noise 2 band_mm alone is crossed by the noise within a run
   (the lip-seal sweep's #81: the mode off for the run on a seal holding the load still) */
static pt_real fine_drift_tol(const pt_fine_params *p, const pt_fine *f)
{
    if (!(p->drift_sigmas > PT_R(0.0) && f->noise_n >= FINE_QUIET_WINDOWS)) return f->done_tol;
    return py_max(f->done_tol, f->done_e + p->drift_sigmas * fine_rest_sd(p, f));
}

/* FineLaw._bracket: h capped by this hold's moves (those of slot k fired at a target within bracket_mm of f->r):
   when one at a height <= h moved at least the error (ln lw), at the secant in ln(move) between the lowest height
   that moved at least the aim (ln lg) and the highest lower one that moved less (the lowest such height when none
   did). The seal's move is monotone in the excess force, and the line over the whole memory lies below the concave
   ln(move) inside its span: its pulse would pass the target. */
static pt_real fine_bracket(const pt_fine_params *p, const pt_fine *f, uint32_t k, pt_real h, pt_real lw, pt_real lg)
{
    const uint32_t n = f->n_obs[k];
    const pt_real *hs = f->obs_h[k], *ls = f->obs_l[k], *rs = f->obs_r[k];
    pt_real h_hi = (pt_real)INFINITY, l_hi = PT_R(0.0), h_lo = -(pt_real)INFINITY, l_lo = PT_R(0.0), cap;
    uint32_t i;
    int passed = 0;
    for (i = 0; i < n; ++i)
        if (FINE_FABS(rs[i] - f->r) <= p->bracket_mm && hs[i] <= h && ls[i] >= lw) passed = 1;
    if (!passed) return h;
    for (i = 0; i < n; ++i) /* the lowest height that moved at least the aim (the first of equal ones) */
        if (FINE_FABS(rs[i] - f->r) <= p->bracket_mm && ls[i] >= lg && hs[i] < h_hi) {
            h_hi = hs[i];
            l_hi = ls[i];
        }
    for (i = 0; i < n; ++i) /* the highest lower one that moved less */
        if (FINE_FABS(rs[i] - f->r) <= p->bracket_mm && ls[i] < lg && hs[i] < h_hi && hs[i] > h_lo) {
            h_lo = hs[i];
            l_lo = ls[i];
        }
    cap = isinf(h_lo) ? h_hi : h_lo + (lg - l_lo) * (h_hi - h_lo) / (l_hi - l_lo);
    return py_min(h, cap);
}

/* FineLaw._height: the height for a move of aim x want (mm): ln(move) fitted as a line of the height over the
   direction's recent moves (one point: the default slope), bounded near the heights seen. */
static pt_real fine_height(const pt_fine_params *p, const pt_fine *f, int d, pt_real want)
{
    const uint32_t k = fine_slot(d), n = f->n_obs[k];
    const pt_real *hs = f->obs_h[k], *ls = f->obs_l[k];
    const pt_real h_last = f->h[k];
    pt_real hm, lm, slope, h, lgoal, up = p->max_up_kpa;
    uint32_t i;
    int far;
    if (n == 0u) return h_last;
    slope = fine_fit(p, hs, ls, n, &hm, &lm);
    lgoal = FINE_LOG(py_min(p->aim * want, py_max(p->max_move_mm, p->far_aim * want)));
    h = hm + (lgoal - lm) / slope;
    /* a far pulse (far_up_kpa): ln(move) is concave in the height, the line fitted on nearer moves under-reaches */
    far = p->far_up_kpa > PT_R(0.0) && want > p->far_up_mm;
    for (i = 0; i < n && far; ++i)
        if (!(ls[i] < lgoal)) far = 0;
    if (far) up = py_max(p->max_up_kpa, p->far_up_kpa);
    h = py_min(py_max(h, fine_min(hs, n) - p->max_down_kpa), fine_max(hs, n) + up);
    if (p->bracket_mm > PT_R(0.0)) h = fine_bracket(p, f, k, h, FINE_LOG(want), lgoal);
    if (f->nomove[k]) h = py_max(h, h_last + p->step_kpa); /* the last one did not move: a step above it */
    return py_min(py_max(h, PT_R(0.0)), p->max_kpa);
}

/* FineLaw._width: the samples at full height of the pulse for error want (mm) that way: far_wide_samples more when
   want > far_wide_mm and the aim exceeds every move of this hold level (fired within bracket_mm of f->r; at least
   one). A 2-sample pulse's move saturates with its height (the regulators' lag: 0.73-0.85 mm at 42.5-43.7 kPa
   on the nominal lip seal), one sample more at full height keeps the force above Coulomb longer (2.5 mm). */
static uint32_t fine_width(const pt_fine_params *p, const pt_fine *f, int d, pt_real want)
{
    const uint32_t k = fine_slot(d), n = f->n_obs[k];
    pt_real lgoal;
    uint32_t i, here = 0u;
    if (p->far_wide_samples == 0u || !(want > p->far_wide_mm)) return p->pulse_samples;
    lgoal = FINE_LOG(py_min(p->aim * want, py_max(p->max_move_mm, p->far_aim * want)));
    for (i = 0; i < n; ++i) {
        if (!(FINE_FABS(f->obs_r[k][i] - f->r) <= p->bracket_mm)) continue;
        if (!(f->obs_l[k][i] < lgoal)) return p->pulse_samples;
        here++;
    }
    return here > 0u ? p->pulse_samples + p->far_wide_samples : p->pulse_samples;
}

/* FineLaw._shape (pulse_tracking.pulse_shape): the fraction of the height at the pulse's i-th sample (1 first):
   n + rise_samples steps of 1/(n + rise + 1) up (n = ramp_samples), pulse_samples at 1, n steps down (n 0: a sharp
   drop; n and rise 0: the square pulse). A square edge of height h puts h and -h into u's second difference (the
   regulators' ringing); a ramp of n steps h/(n+1) and -h/(n+1), at the same peak force. The move after the
   breakaway is set by how fast the force is taken back: a rise ramp with a sharp drop keeps more of it. */
static pt_real fine_shape(const pt_fine_params *p, uint32_t width, uint32_t i)
{
    const uint32_t n = p->ramp_samples, n_up = p->ramp_samples + p->rise_samples;
    uint32_t k;
    if (i <= n_up) return (pt_real)i / ((pt_real)n_up + PT_R(1.0));
    k = width + 2u * n + p->rise_samples + 1u - i; /* samples from the end, 1 the last */
    if (k <= n) return (pt_real)k / ((pt_real)n + PT_R(1.0));
    return PT_R(1.0);
}

/* FineLaw._fine: the command while the law is frozen; NaN: hand back to the law. */
static pt_real fine_hold(const pt_fine_params *p, pt_fine *f, pt_real r)
{
    const pt_real gap = f->bal - f->hold;
    f->hold = FINE_FABS(gap) <= p->slew_kpa ? f->bal : f->hold + FINE_COPYSIGN(p->slew_kpa, gap);
    if (f->mode == FINE_PULSE) {
        pt_real fr;
        f->count++;
        fr = fine_shape(p, f->width, f->count);
        if (f->count >= f->width + 2u * p->ramp_samples + p->rise_samples) {
            f->mode = FINE_SETTLE;
            f->count = 0u;
            f->n_ys = 0u;
        }
        return f->hold + (pt_real)f->dir * f->h[fine_slot(f->dir)] * fr;
    }
    if (f->mode == FINE_DONE && f->n_ys == p->rest_samples &&
        FINE_FABS(r - fine_mean(f->ys, f->n_ys)) > fine_drift_tol(p, f))
        return (pt_real)NAN; /* drifted off: no seal holds it (an air bearing), the law takes over */
    if (f->mode == FINE_DONE) { /* the seal holds the load still: the readings' noise, pooled (quiet_mm) */
        f->count++;
        if (f->count % p->rest_samples == 0u && f->n_ys == p->rest_samples) {
            const pt_real ym = fine_mean(f->ys, f->n_ys); /* windows apart, none the one that judged done */
            uint32_t i;
            for (i = 0; i < f->n_ys; ++i) f->noise_ss += (f->ys[i] - ym) * (f->ys[i] - ym);
            if (f->noise_n < UINT32_MAX) f->noise_n++;
        }
    }
    if (f->mode == FINE_SETTLE) {
        f->count++;
        if (f->count > p->settle_max_samples) return (pt_real)NAN; /* never came to rest under the hold */
        /* the pulse threw the load past the target and it keeps going, faster (a seal stops it); not once a
           pulse's move came to rest under the hold (a seal: a later throw is its slip) */
        if (f->dir != 0 && f->n_obs[0] == 0u && f->n_obs[1] == 0u && f->n_ys >= 3u &&
            (pt_real)f->dir * (r - f->ys[f->n_ys - 1u]) < -p->free_pass_mm &&
            (pt_real)f->dir * (f->ys[f->n_ys - 1u] - f->ys[f->n_ys - 2u]) >
                (pt_real)f->dir * (f->ys[f->n_ys - 2u] - f->ys[f->n_ys - 3u]) &&
            (pt_real)f->dir * (f->ys[f->n_ys - 2u] - f->ys[f->n_ys - 3u]) > p->free_pass_mm)
            return (pt_real)NAN;
    }
    if (f->mode == FINE_SETTLE && f->hold == f->bal && fine_at_rest(p, f)) {
        const pt_real ym = fine_mean(f->ys, f->n_ys);
        pt_real e;
        pt_real fr;
        if (f->dir != 0) { /* the last pulse's move adapts its direction's height */
            fine_adapt(p, f, f->dir, (pt_real)f->dir * (ym - f->y0), FINE_FABS(f->e0));
            f->dir = 0;
        }
        e = r - ym;
        if (FINE_FABS(e) <= p->band_mm || fine_quiet(p, f, e) || fine_stop(p, f, e)) {
            f->mode = FINE_DONE;
            f->count = 0u;
            /* drifting 2 band_mm from the target (from where it stopped, when stopped short): no seal holds it */
            f->done_tol = FINE_FABS(e) + PT_R(2.0) * p->band_mm; /* from where it was done: the 4-reading mean's noise */
            f->done_e = FINE_FABS(e);
        } else {
            f->dir = e > PT_R(0.0) ? 1 : -1;
            f->h[fine_slot(f->dir)] = fine_height(p, f, f->dir, FINE_FABS(e));
            f->width = fine_width(p, f, f->dir, FINE_FABS(e));
            f->e0 = e;
            f->y0 = ym;
            f->mode = FINE_PULSE;
            f->count = 1u;
            if (f->pulses < UINT32_MAX) f->pulses++;
            fr = fine_shape(p, f->width, 1u);
            if (f->width + 2u * p->ramp_samples + p->rise_samples == 1u) {
                f->mode = FINE_SETTLE;
                f->count = 0u;
                f->n_ys = 0u;
            }
            return f->hold + (pt_real)f->dir * f->h[fine_slot(f->dir)] * fr;
        }
    }
    return f->hold;
}

/* FineLaw._entry_hold: the command the entry holds first, u the law's this sample, within entry_jump_kpa of the
   law's command the sample before (the last one the seal has held; this sample's has not acted yet, so a jump in it,
   the cautious start's end, is no evidence the seal holds it: the envelope's #32 and #29 of the squares) */
static pt_real fine_entry_hold(const pt_fine_params *fp, const pt_fine *f, pt_real u)
{
    pt_real u_prev;
    if (!(fp->entry_jump_kpa > PT_R(0.0) && f->n_us >= 2u)) return u;
    u_prev = f->us[f->n_us - 2u];
    return py_min(py_max(u, u_prev - fp->entry_jump_kpa), u_prev + fp->entry_jump_kpa);
}

pt_status pt_fine_step(const pt_str_params *p, pt_str *s, pt_real reference_mm, pt_real reference_ahead_mm,
                       pt_real position_mm, pt_real *u_prime_kpa)
{
    const pt_fine_params *fp;
    pt_fine *f;
    const pt_real r = reference_mm, y = position_mm, ahead = reference_ahead_mm;
    pt_real u, e, reach;
    pt_status st;
    int still, standing, winding, sealed, off;
    if (p == NULL || s == NULL || u_prime_kpa == NULL) return PT_ERR_ARG;
    if (!FINE_FINITE(r) || !FINE_FINITE(y) || isinf(ahead)) return PT_ERR_ARG;
    fp = &p->fine;
    f = &s->fine;
    fine_push(f->ys, &f->n_ys, fp->rest_samples, y);
    fine_push(f->rs, &f->n_rs, fp->rest_samples, r);
    still = f->n_rs == fp->rest_samples && fine_max(f->rs, f->n_rs) == fine_min(f->rs, f->n_rs) &&
            (isnan(ahead) || ahead == r);
    if (still && r != f->r_at) { /* a new level stands still: the reference's step to it */
        f->span = FINE_FABS(r - f->r_at);
        f->r_at = r;
    }
    if (f->mode != FINE_TRACK) {
        if (r != f->r || !(isnan(ahead) || ahead == r)) {
            const pt_real goal = isnan(ahead) ? r : ahead;
            fine_resume(p, s, y, goal == y ? 0 : (goal > y ? 1 : -1), 1);
            pt_fine_gap(f);
        } else if (FINE_FABS(r - y) > fp->exit_mm) { /* thrown or drifted far at rest: no seal holds it */
            fine_resume(p, s, y, r > y ? 1 : -1, 0);
            pt_fine_gap(f);
            fine_free(f);
        } else {
            const pt_real u_fine = fine_hold(fp, f, r);
            if (!isnan(u_fine)) {
                *u_prime_kpa = u_fine;
                return PT_OK;
            }
            fine_resume(p, s, y, 0, 0); /* the load does not stay where the hold leaves it: no seal holds it */
            pt_fine_gap(f);
            fine_free(f);
        }
    }
    st = pt_str_law(p, s, r, ahead, y, &u);
    if (st != PT_OK) return st;
    fine_push(f->us, &f->n_us, fp->rest_samples, u);
    e = r - fine_mean(f->ys, f->n_ys);
    /* stuck: at rest off target while the law's command winds towards the target (a free load would move) */
    winding = f->n_us == fp->rest_samples && FINE_COPYSIGN(PT_R(1.0), e) * (u - f->us[0]) > fp->stuck_du_kpa;
    sealed = f->stuck_seen >= fp->stuck_evidence; /* the seal has held the load before: no need to wait */
    off = f->free_seen >= fp->free_evidence;      /* a free load seen often enough: the mode is off for the run */
    reach = fp->range_mm; /* a short step is the law's to make: the mode takes only its last part */
    if (fp->range_step > PT_R(0.0) && !isnan(f->span)) reach = py_min(reach, fp->range_step * f->span);
    /* the law's own target (the cautious start's slewed reference) stands at r, or a seal is known: a load at
       rest behind a target still slewing is no evidence of a seal (issue 21's start acceptance) */
    /* (wait_target 2: only with a seal known, the target standing or not: a free load's rest is no evidence) */
    standing = fp->wait_target == 0u || s->seal_run >= FINE_SEAL_EVIDENCE_SAMPLES ||
               (fp->wait_target == 1u && s->target_prev_mm == r);
    if (!off && still && standing && fine_at_rest(fp, f) && fp->band_mm < FINE_FABS(e) && FINE_FABS(e) < reach &&
        (winding || sealed)) {
        if (winding && f->stuck_seen < UINT32_MAX) f->stuck_seen++;
        f->mode = FINE_SETTLE;
        f->count = 0u;
        f->r = r;
        u = fine_entry_hold(fp, f, u);
        f->hold = u;
        if (isnan(f->bal)) f->bal = s->balance_kpa; /* the balance at the first entry, kept */
        {   /* the seal held the load against the law's wound command: a lower pulse will not break it free */
            const int d = e > PT_R(0.0) ? 1 : -1;
            const pt_real floor_kpa = fp->entry_floor * (pt_real)d * (u - f->bal);
            if (floor_kpa > f->h[fine_slot(d)]) f->h[fine_slot(d)] = py_min(floor_kpa, fp->max_kpa);
        }
        f->n_ys = 0u;
    }
    *u_prime_kpa = u;
    return PT_OK;
}
