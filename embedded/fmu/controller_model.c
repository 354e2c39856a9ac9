/*
 * controller_model.c -- the pneutune self-tuner (pt_str_*, pneutune.h) as an FMU model: inputs the
 * reference and the measured position (mm) (issue 21: the reference ahead and the chamber pressures
 * too; issue 22: the pressures also feed the friction observer), outputs u' (kPa, balance included, eq. 3), the two
 * regulator voltages (eqs. 1-2, the valve map) and the estimates.
 *
 * A sampled controller on its own grid t_k = start + k sample_time_s (FMI 3: fixedInternalStepSize),
 * whatever the communication step h. At a communication point on the grid the outputs have direct
 * feedthrough: they are the command of sample k for the inputs set there (computed on a copy of the state
 * when an input is set or an output read), and the next doStep commits that sample. A doStep longer than
 * one sample runs the samples of the grid points inside it with the inputs held (h = 3 Ts: three samples);
 * a shorter one (h = Ts/2) commits the sample at its start only when that start is on the grid, and between
 * grid points the outputs hold the last command (inputs set there are used at the next grid point). So
 * h = Ts/2 with the inputs set on the grid gives the samples of h = Ts exactly.
 */
#include <math.h>
#include <string.h>

#include "fmu_model.h"
#include "pneutune.h"
#include "str_configs.h"

typedef struct controller {
    pt_str_params p;
    pt_str s;         /* committed state (after the last doStep) */
    pt_str trial;     /* s advanced by the sample at the current communication point */
    pt_valve_params vm;
    int have_trial;
    int bumpless;        /* issue 21: pt_str_start from the first sample's inputs */
    int preview_samples; /* issue 21: > 0: reference_ahead_mm is the reference that far ahead */
    uint32_t lead_samples; /* issue 22: > 0: reference_lead_mm is the reference that far ahead (slow tracking) */
    pt_real ring[PT_PULSE_MAX_AHEAD]; /* the reference_lead_mm of the last lead_samples - 1 samples committed, oldest
                                         first: the references 1 .. lead_samples - 1 samples ahead of the next one */
    uint32_t n_ring;       /* entries of ring in use */
    pt_real lead_in;       /* the reference_lead_mm the trial sample used */
    double t0;           /* the start time: the grid is t0 + k ts */
    double ts;           /* the sample time (s) */
    uint32_t k;          /* samples committed */
} controller;

/* the time of grid point n; a communication point within 1e-6 Ts of it is on it (masters sum h in floating
   point: after 10^6 samples the sum is off by ~1e-10 Ts) */
static double grid(const controller *m, uint32_t n) { return m->t0 + (double)n * m->ts; }
static int on_grid(const controller *m, double t, uint32_t n) { return fabs(t - grid(m, n)) <= 1e-6 * m->ts; }

size_t model_size(void) { return sizeof(controller); }

static void sample(controller *m, fmu_vars *v)
{
    pt_real u = 0, u1 = 0, u2 = 0, a1 = 0, b2 = 0, bal = 0;
    const pt_real r = v->r[R_REFERENCE_MM];
    /* the reference ahead, or NaN: no preview (the law without it) */
    const pt_real ahead = m->preview_samples > 0 ? v->r[R_REFERENCE_AHEAD_MM] : (pt_real)NAN;
    memcpy(&m->trial, &m->s, sizeof m->s);
    if (m->lead_samples > 0u) { /* issue 22: slow tracking by pulses' preview, once the ring holds it (none before) */
        pt_real pv[PT_PULSE_MAX_AHEAD];
        const uint32_t n = m->n_ring + 1u >= m->lead_samples ? m->lead_samples : 0u;
        uint32_t i;
        m->lead_in = v->r[R_REFERENCE_LEAD_MM];
        for (i = 0; i + 1u < n; ++i) pv[i] = m->ring[i];
        if (n > 0u) pv[n - 1u] = m->lead_in;
        if (pt_str_preview(&m->p, &m->trial, pv, n) != PT_OK) { /* an infinite reference ahead: as a bad input */
            v->r[R_U_PRIME_KPA] = v->r[R_U1_VOLTS] = v->r[R_U2_VOLTS] = NAN;
            m->have_trial = 1;
            return;
        }
    }
    if (m->bumpless && m->s.k == 0u) /* before the first step: start from what the chambers hold */
        (void)pt_str_start(&m->p, &m->trial, v->r[R_POSITION_MM], pt_held_balance_kpa(v->r[R_P1_KPA], v->r[R_P2_KPA]));
    /* issue 22: the reading for the friction observer, before the step (nothing when off) */
    (void)pt_str_observe(&m->p, &m->trial, v->r[R_POSITION_MM], v->r[R_P1_KPA], v->r[R_P2_KPA]);
    if (pt_str_step_preview(&m->p, &m->trial, r, ahead, v->r[R_POSITION_MM], &u) != PT_OK) {
        /* a non-finite input: the controller does not advance, the outputs go NaN */
        memcpy(&m->trial, &m->s, sizeof m->s);
        v->r[R_U_PRIME_KPA] = v->r[R_U1_VOLTS] = v->r[R_U2_VOLTS] = NAN;
        m->have_trial = 1;
        return;
    }
    u = pt_valve_clip(&m->vm, u);
    (void)pt_valve_map(&m->vm, u, &u1, &u2);
    pt_str_estimate(&m->p, &m->trial, &a1, &b2, &bal);
    v->r[R_U_PRIME_KPA] = u;
    v->r[R_U1_VOLTS] = u1;
    v->r[R_U2_VOLTS] = u2;
    v->r[R_A1] = a1;
    v->r[R_B2] = b2;
    v->r[R_BALANCE_KPA] = bal;
    v->i[I_ACCEPTED_DESIGNS] = (int32_t)m->trial.accepted;
    v->i[I_REJECTED_DESIGNS] = (int32_t)m->trial.rejected;
    v->b[B_DESIGN_OK] = m->trial.design_ok != 0;
    m->have_trial = 1;
}

int model_setup(void *priv, fmu_vars *v, const char **why)
{
    controller *m = (controller *)priv;
    pt_str_config c;
    pt_status st;
    const int seal = v->b[B_SEAL] && !v->b[B_PAPER]; /* issue 22: SelfTuningController.for_seal() */
    uint32_t lead = (uint32_t)STR_LEAD_SAMPLES_DEFAULT;
    if (pt_valve_map_init(&m->vm, VM_P_EQ_KPA, VM_ROD_GAIN, VM_SUPPLY_KPA, NULL) != PT_OK) {
        *why = "valve map refused";
        return 1;
    }
    if (v->b[B_PAPER]) {
        str_config_paper(&c);
        m->bumpless = STR_BUMPLESS_PAPER;
        m->preview_samples = STR_PREVIEW_SAMPLES_PAPER;
    } else if (seal) {
        str_config_seal(&c);
        m->bumpless = STR_BUMPLESS_SEAL;
        m->preview_samples = STR_PREVIEW_SAMPLES_SEAL;
        lead = (uint32_t)STR_LEAD_SAMPLES_SEAL;
    } else {
        str_config_default(&c);
        m->bumpless = STR_BUMPLESS_DEFAULT;
        m->preview_samples = STR_PREVIEW_SAMPLES_DEFAULT;
    }
    /* issue 22: fine positioning at rest (pt_fine.c), the default's; the paper's algorithm has none */
    c.fine.on = (v->b[B_FINE_POSITIONING] && !v->b[B_PAPER]) ? 1 : 0;
    /* issue 22: the Coulomb level observed from the pressures (pt_observer.c): the exported configuration's (the
       default's from no knowledge; off in one exported with a prior, as Python resolves it), switched off by false */
    c.observer.on = (c.observer.on && v->b[B_FRICTION_OBSERVER]) ? 1 : 0;
    /* issue 22: slow tracking by pulses (pt_pulse.c), a part of fine positioning: the seal's, or track_slow's */
    c.pulse.on = (c.fine.on && (v->b[B_TRACK_SLOW] || seal)) ? 1 : 0;
    st = pt_str_init(&m->p, &m->s, &c);
    if (st != PT_OK) {
        *why = (st == PT_ERR_DESIGN) ? "the initial estimates give a rejected design" : "pt_str_init refused the configuration";
        return 1;
    }
    v->r[R_SAMPLE_TIME_S] = STR_SAMPLE_TIME_S;
    v->r[R_P_EQ_KPA] = m->vm.p_eq_kpa;
    v->r[R_ROD_GAIN] = m->vm.rod_gain;
    v->r[R_U_MIN_KPA] = m->vm.u_min_kpa;
    v->r[R_U_MAX_KPA] = m->vm.u_max_kpa;
    if (!v->b[B_USE_PREVIEW]) m->preview_samples = 0; /* a master without the reference ahead */
    v->i[I_PREVIEW_SAMPLES] = m->preview_samples;
    m->lead_samples = (c.pulse.on && m->preview_samples > 0) ? lead : 0u;
    v->i[I_LEAD_SAMPLES] = (int32_t)m->lead_samples;
    m->n_ring = 0u;
    m->lead_in = (pt_real)NAN;
    m->t0 = v->r[0];
    m->ts = STR_SAMPLE_TIME_S;
    m->k = 0u;
    m->have_trial = 0;
    sample(m, v);
    return 0;
}

/* the inputs changed: on a grid point the command follows them (direct feedthrough); between grid points
   the outputs hold the last sample's command */
void model_outputs(void *priv, fmu_vars *v)
{
    controller *m = (controller *)priv;
    if (on_grid(m, v->r[0], m->k)) sample(m, v);
}

/* commit the sample of the current grid point (computed for the inputs now set, if not yet) */
static void commit(controller *m, fmu_vars *v)
{
    if (!m->have_trial) sample(m, v);
    memcpy(&m->s, &m->trial, sizeof m->s);
    if (m->lead_samples > 1u) { /* issue 22: the reference ahead this sample had joins the ring */
        const uint32_t cap = m->lead_samples - 1u;
        uint32_t i;
        if (m->n_ring < cap) {
            m->ring[m->n_ring++] = m->lead_in;
        } else {
            for (i = 1u; i < cap; ++i) m->ring[i - 1u] = m->ring[i];
            m->ring[cap - 1u] = m->lead_in;
        }
    }
    m->have_trial = 0;
    m->k += 1u;
}

int model_step(void *priv, fmu_vars *v, double h, const char **why)
{
    controller *m = (controller *)priv;
    const double t = v->r[0], end = t + h;
    (void)why;
    if (on_grid(m, t, m->k)) commit(m, v); /* the sample at the start of the step */
    while (grid(m, m->k) < end - 1e-6 * m->ts) { /* the grid points inside a longer step: the inputs held */
        m->have_trial = 0;
        commit(m, v);
    }
    m->have_trial = 0; /* the next sample is computed for the inputs set at its grid point */
    return 0;
}
