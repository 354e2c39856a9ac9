/*
 * pt_loop.c -- a whole simulated closed-loop run (pt_loop.h): pneutune.loop.Runner on the twin, in C (issue 27).
 *
 * Every expression mirrors the Python it replaces, operation for operation (same order, same comparisons), so
 * that a run here is the Python loop's run bit for bit: Rig.step and Rig._read (pneutune/rig/rig.py),
 * TwinBackend.write (the delay FIFO, pneutune/loop/backend.py), Runner._update and _write
 * (pneutune/loop/runner.py), ProportionalController.step and PolePlacementController.step
 * (pneutune/control/controllers.py), CSelfTuningController.start / observe / preview / step / estimate
 * (pneutune/embedded/__init__.py).
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "pt_loop.h"

/* Python's max(a, b): b only when b > a (a NaN b gives a); min(a, b): b only when b < a. */
static double py_max(double a, double b) { return (b > a) ? b : a; }
static double py_min(double a, double b) { return (b < a) ? b : a; }

/* ProportionalController.step: min(hi, max(lo, kp (r - y) + Bp)). */
static double p_step(const pt_loop_config *c, double r, double y)
{
    return py_min(c->u_max_kpa, py_max(c->u_min_kpa, c->kp * (r - y) + c->balance_kpa));
}

/* PolePlacementController.step: the law with F monic, in its anti-windup form (module docstring). */
static double pp_step(const pt_loop_config *c, pt_loop_pp_state *st, double r, double y)
{
    const pt_loop_pp *pp = &c->pp;
    uint32_t m = ((pp->n_f > pp->n_ao) ? pp->n_f : pp->n_ao) - 1u; /* length of the u_a and v histories */
    uint32_t i;
    double v = 0.0, up;
    /* e_hist.insert(0, r - y); e_hist.pop() */
    for (i = pp->n_g - 1u; i > 0u; --i) st->e[i] = st->e[i - 1u];
    st->e[0] = r - y;
    for (i = 0; i < pp->n_g; ++i) v += pp->g[i] * st->e[i];
    if (pp->anti_windup) { /* Ao v = G e + (Ao - F) u_a */
        for (i = 1; i < m + 1u; ++i) {
            double fi = (i < pp->n_f) ? pp->f[i] : 0.0;
            double ai = (i < pp->n_ao) ? pp->ao[i] : 0.0;
            v += (ai - fi) * st->ua[i - 1u] - ai * st->v[i - 1u];
        }
    } else { /* F v = G e, saturated afterwards */
        for (i = 1; i < pp->n_f; ++i) v -= pp->f[i] * st->v[i - 1u];
    }
    up = py_min(c->u_max_kpa, py_max(c->u_min_kpa, v + c->balance_kpa));
    if (m > 0u) {
        for (i = m - 1u; i > 0u; --i) {
            st->v[i] = st->v[i - 1u];
            st->ua[i] = st->ua[i - 1u];
        }
        st->v[0] = v;
        st->ua[0] = up - c->balance_kpa;
    }
    return up;
}

/* Rig._read: the four channels (noise added before the conditioner), at the state the last step left. */
static void read_sensors(const pt_loop_config *c, const pt_rig_state *tw, const double *noise, double *out)
{
    const double *y = tw->y;
    double pa = PT_RIG_P_ATM_KPA_ABS * 1e3;
    double acc = tw->diag[PT_RIG_D_ACC];
    out[PT_LOOP_R_POSITION] =
        pt_rig_channel_read(&c->channel[0], y[PT_RIG_X] * 1e3 + c->noise_sd[0] * noise[0], &out[PT_LOOP_R_POSITION_V]);
    out[PT_LOOP_R_P1] =
        pt_rig_channel_read(&c->channel[1], (y[PT_RIG_P1] - pa) * 1e-3 + c->noise_sd[1] * noise[1], &out[PT_LOOP_R_P1_V]);
    out[PT_LOOP_R_P2] =
        pt_rig_channel_read(&c->channel[1], (y[PT_RIG_P2] - pa) * 1e-3 + c->noise_sd[2] * noise[2], &out[PT_LOOP_R_P2_V]);
    out[PT_LOOP_R_FORCE] = pt_rig_channel_read(
        &c->channel[2], c->mass_kg * (PT_RIG_GRAVITY + acc) + c->noise_sd[3] * noise[3], &out[PT_LOOP_R_FORCE_V]);
}

static int settings_ok(const pt_loop_config *c, const pt_loop_state *s, const pt_loop_io *io)
{
    if (!(c->sample_time_s > 0.0) || !isfinite(c->sample_time_s) || c->substeps < 1u) return 0;
    if (io->reference_mm == NULL || io->noise == NULL || io->trace == NULL) return 0;
    switch (c->kind) {
    case PT_LOOP_STR:
        if (s->str_params == NULL || s->str == NULL) return 0;
        if (c->preview_samples > 0u && io->reference_ahead_mm == NULL) return 0;
        if (c->preview_full && c->preview_samples > PT_PULSE_MAX_AHEAD) return 0;
        return 1;
    case PT_LOOP_P: return 1;
    case PT_LOOP_PP:
        return c->pp.n_f >= 1u && c->pp.n_f <= PT_LOOP_PP_MAX && c->pp.n_g >= 1u && c->pp.n_g <= PT_LOOP_PP_MAX &&
               c->pp.n_ao >= 1u && c->pp.n_ao <= PT_LOOP_PP_MAX;
    default: return 0;
    }
}

/* Runner._approach on the self-tuner (pneutune.loop.approach): a GAP sample holds the estimator; an END sample
   restarts the balance from the slide's second half (held_half_mean: the finite rows, summed one by one in order),
   the rows [first, first + count) of this run's trace. */
static void approach_step(const pt_loop_config *c, pt_loop_state *s, const double *tr, size_t n, uint8_t flags,
                          size_t first, size_t count)
{
    size_t j;
    double s1 = 0.0, s2 = 0.0, p1 = (double)NAN, p2 = (double)NAN;
    size_t used = 0;
    int dir;
    if (flags & PT_LOOP_APPROACH_GAP) (void)pt_str_gap(s->str);
    if (!(flags & (PT_LOOP_APPROACH_END_UP | PT_LOOP_APPROACH_END_DOWN))) return;
    for (j = first + count / 2u; j < first + count; ++j) {
        double a = tr[PT_LOOP_P1 * n + j], b = tr[PT_LOOP_P2 * n + j];
        if (isfinite(a) && isfinite(b)) {
            s1 += a;
            s2 += b;
            used += 1u;
        }
    }
    if (used > 0u) {
        p1 = s1 / (double)used;
        p2 = s2 / (double)used;
    }
    dir = (flags & PT_LOOP_APPROACH_END_UP) ? 1 : -1;
    (void)pt_str_end_approach(s->str_params, s->str, p1, p2, dir, c->approach_friction_kpa[dir > 0 ? 0 : 1]);
}

pt_status pt_loop_run(const pt_loop_config *cfg, pt_loop_state *s, const pt_loop_io *io, size_t n, size_t *done)
{
    double *tr;
    double ts, t0;
    size_t k, slide_first = 0, slide_n = 0; /* the slide's rows in this run's trace (Runner._slide) */
    if (done != NULL) *done = 0;
    if (cfg == NULL || s == NULL || io == NULL) return PT_ERR_ARG;
    if (!settings_ok(cfg, s, io)) return PT_ERR_ARG;
    tr = io->trace;
    ts = cfg->sample_time_s;
    t0 = (double)s->k * ts; /* the twin's time at the run's start: Rig.time = k Ts */
    for (k = 0; k < n; ++k) {
        const double *rd = s->reading; /* TwinBackend._read: the reading the last step (or the reset) left */
        double r = io->reference_mm[k], y = rd[PT_LOOP_R_POSITION];
        double u = (double)NAN, u1, u2;
        double a1 = (double)NAN, b2 = (double)NAN, bal = (double)NAN, rejected = (double)NAN;
        size_t j;
        /* _TraceRecorder.write: the time and the truth the twin had when it was read */
        tr[PT_LOOP_TIME * n + k] = (double)s->k * ts - t0;
        tr[PT_LOOP_TRUE_POSITION * n + k] = s->twin.y[PT_RIG_X] * 1e3;
        tr[PT_LOOP_TRUE_VELOCITY * n + k] = s->twin.y[PT_RIG_V] * 1e3;
        tr[PT_LOOP_TRUE_FRICTION * n + k] = s->twin.diag[PT_RIG_D_FRIC];
        tr[PT_LOOP_REFERENCE * n + k] = r;
        tr[PT_LOOP_POSITION * n + k] = y;
        tr[PT_LOOP_P1 * n + k] = rd[PT_LOOP_R_P1];
        tr[PT_LOOP_P2 * n + k] = rd[PT_LOOP_R_P2];
        tr[PT_LOOP_FORCE * n + k] = rd[PT_LOOP_R_FORCE];
        /* Runner._update: the controller's step (start once, preview before each step) */
        switch (cfg->kind) {
        case PT_LOOP_STR: {
            double ra = (cfg->preview_samples > 0u && !cfg->preview_full) ? io->reference_ahead_mm[k] : (double)NAN;
            if (k == 0 && cfg->bumpless_start && isfinite(y))
                (void)pt_str_start(s->str_params, s->str, y, pt_held_balance_kpa(rd[PT_LOOP_R_P1], rd[PT_LOOP_R_P2]));
            if (io->approach != NULL) { /* Runner._approach, after the start and before the observer */
                uint8_t fl = io->approach[k];
                if (fl & PT_LOOP_APPROACH_SLIDE) {
                    if (slide_n == 0u) slide_first = k;
                    slide_n += 1u;
                }
                approach_step(cfg, s, tr, n, fl, slide_first, slide_n);
            }
            /* issue 22: the reading for the friction observer (CSelfTuningController.observe; nothing when off) */
            (void)pt_str_observe(s->str_params, s->str, y, rd[PT_LOOP_R_P1], rd[PT_LOOP_R_P2]);
            pt_status st;
            if (cfg->preview_full) /* issue 22: the whole preview (slow tracking by pulses), as Python's preview */
                st = pt_str_step_preview_n(s->str_params, s->str, r, io->reference_ahead_mm + k * cfg->preview_samples,
                                           cfg->preview_samples, y, &u);
            else
                st = pt_str_step_preview(s->str_params, s->str, r, ra, y, &u);
            if (st != PT_OK) {
                if (done != NULL) *done = k;
                return PT_ERR_ARG;
            }
            (void)pt_str_estimate(s->str_params, s->str, &a1, &b2, &bal);
            rejected = (double)s->str->rejected;
            break;
        }
        case PT_LOOP_P:
        case PT_LOOP_PP:
            if (!isfinite(r) || !isfinite(y)) { /* _check_step refuses them */
                if (done != NULL) *done = k;
                return PT_ERR_ARG;
            }
            u = (cfg->kind == PT_LOOP_P) ? p_step(cfg, r, y) : pp_step(cfg, &s->pp, r, y);
            break;
        default: return PT_ERR_ARG;
        }
        u = pt_valve_clip(&cfg->valve, u); /* ValveMap.clip: NaN -> the bottom of the span */
        (void)pt_valve_map(&cfg->valve, u, &u1, &u2);
        tr[PT_LOOP_U_PRIME * n + k] = u;
        tr[PT_LOOP_U1 * n + k] = u1;
        tr[PT_LOOP_U2 * n + k] = u2;
        tr[PT_LOOP_A1 * n + k] = a1;
        tr[PT_LOOP_B2 * n + k] = b2;
        tr[PT_LOOP_BALANCE * n + k] = bal;
        tr[PT_LOOP_REJECTED * n + k] = rejected;
        /* TwinBackend.write: the pair computed delay_samples ago reaches the twin (the first pair until then) */
        j = (k >= cfg->delay_samples) ? k - cfg->delay_samples : 0u;
        u1 = tr[PT_LOOP_U1 * n + j];
        u2 = tr[PT_LOOP_U2 * n + j];
        /* Rig.step: the set-points held for one sample, then the reading at its end */
        if (pt_rig_advance(&cfg->rig, &s->twin, pt_rig_setpoint_pa_abs(u1, cfg->p_top_kpa),
                           pt_rig_setpoint_pa_abs(u2, cfg->p_top_kpa), ts, cfg->substeps, &s->work) != PT_OK) {
            if (done != NULL) *done = k;
            return PT_ERR_ARG;
        }
        s->k += 1u;
        read_sensors(cfg, &s->twin, io->noise + 4u * k, s->reading);
    }
    if (done != NULL) *done = n;
    return PT_OK;
}
