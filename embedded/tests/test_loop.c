/*
 * test_loop.c -- the closed loop in C (pt_loop.h): its calling contract, a run split in two equal to the run whole
 * (bit for bit, for each controller), the transport delay, and the loop holding the Airpel preset at its reference.
 * Python against C (the loop against pneutune.loop.Runner, bit for bit) is tests/embedded/test_c_loop.py.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "pt_loop.h"

static int failures = 0;
#define CHECK(cond)                                                                                                  \
    do {                                                                                                             \
        if (!(cond)) {                                                                                               \
            ++failures;                                                                                              \
            printf("FAIL %s:%d: %s\n", __FILE__, __LINE__, #cond);                                                   \
        }                                                                                                            \
    } while (0)

enum { N = 400, HALF = 150 };

/* The Airpel preset (pneutune.rig.AIRPEL; docs/rig.md gives the sources). */
static void airpel(pt_rig_config *c)
{
    c->bore_mm = 18.0;
    c->stroke_mm = 38.0;
    c->sample_time_s = 0.0365;
    c->substeps = 73;
    c->mass_kg = 4.5;
    c->piston_mass_kg = 0.1;
    c->supply_kpa = 700.0;
    c->temperature_k = 293.15;
    c->polytropic_n = 1.2;
    c->dead_volume_cap_cm3 = 5.0;
    c->dead_volume_rod_cm3 = 5.0;
    c->regulator_lag_s = 0.02;
    c->sonic_conductance_dm3_s_bar = 0.195;
    c->critical_ratio = 0.528;
    c->opening_band_kpa = 100.0;
    c->stiction = 0;
    c->coulomb_n = 0.02;
    c->breakaway_n = 0.02;
    c->coulomb_n_per_kpa = 0.0;
    c->breakaway_n_per_kpa = 0.0;
    c->stribeck_velocity_mm_s = 5.0;
    c->viscous_n_s_m = 0.3;
    c->smooth_velocity_mm_s = 1.0;
}

static double ref[N], ahead[N], noise[4 * N], trace_whole[N * PT_LOOP_NCOL], trace_a[HALF * PT_LOOP_NCOL],
    trace_b[(N - HALF) * PT_LOOP_NCOL];

/* A setting and a state at rest at mid-stroke (Rig.reset: the balance set-points about Peq). */
static void setup(pt_loop_config *c, pt_loop_state *s, pt_loop_kind kind, pt_str_params *sp, pt_str *st)
{
    pt_rig_config rc;
    double bal = 177.27341689609437, peq = 202.05930413223143; /* AIRPEL.nominal_balance_kpa, ValveMap.for_rig */
    int i;
    memset(c, 0, sizeof *c);
    memset(s, 0, sizeof *s);
    airpel(&rc);
    CHECK(pt_rig_params_init(&c->rig, &rc) == PT_OK);
    c->sample_time_s = rc.sample_time_s;
    c->substeps = rc.substeps;
    c->p_top_kpa = 700.0;
    for (i = 0; i < 3; ++i) CHECK(pt_rig_channel_init(&c->channel[i], i, 16u, 10.0) == PT_OK);
    c->noise_sd[0] = 0.01;
    c->noise_sd[1] = c->noise_sd[2] = 0.1;
    c->noise_sd[3] = 0.4;
    c->mass_kg = rc.mass_kg;
    CHECK(pt_valve_map_init(&c->valve, peq, 1.1, 700.0, NULL) == PT_OK);
    c->kind = kind;
    c->kp = 2.5;
    c->balance_kpa = bal;
    c->u_min_kpa = c->valve.u_min_kpa;
    c->u_max_kpa = c->valve.u_max_kpa;
    /* the paper's fixed design on eqs. (5)-(6) (F, G of PolePlacementController, F monic; no observer) */
    c->pp.n_f = 2;
    c->pp.f[0] = 1.0;
    c->pp.f[1] = 0.95;
    c->pp.n_g = 2;
    c->pp.g[0] = 18.316412859560064;
    c->pp.g[1] = -12.055837563451773;
    c->pp.n_ao = 1;
    c->pp.ao[0] = 1.0;
    c->pp.anti_windup = 1;
    CHECK(pt_rig_reset(&c->rig, &s->twin, 19.0, peq + bal / 2.0, 1.1 * (peq - bal / 2.0)) == PT_OK);
    s->reading[PT_LOOP_R_POSITION] = 19.0;
    s->reading[PT_LOOP_R_P1] = peq + bal / 2.0;
    s->reading[PT_LOOP_R_P2] = 1.1 * (peq - bal / 2.0);
    if (kind == PT_LOOP_STR) {
        pt_str_config cfg;
        CHECK(pt_str_default_config(&cfg, c->valve.u_min_kpa, c->valve.u_max_kpa) == PT_OK);
        CHECK(pt_str_init(sp, st, &cfg) == PT_OK);
        c->preview_samples = 2;
        c->bumpless_start = 1;
        s->str_params = sp;
        s->str = st;
    }
}

static void inputs(void)
{
    uint64_t x = 12345u;
    int k;
    for (k = 0; k < N; ++k) {
        ref[k] = (k * 0.0365 < 2.0) ? 19.0 : 29.0;
        ahead[k] = ((k + 2) * 0.0365 < 2.0) ? 19.0 : 29.0;
    }
    for (k = 0; k < 4 * N; ++k) { /* a fixed sequence of uniform draws mapped to +-1.7 (no need for Gaussians) */
        x = x * 6364136223846793005ull + 1442695040888963407ull;
        noise[k] = ((double)(x >> 11) * 0x1.0p-53 - 0.5) * 3.4;
    }
}

static void test_split_equals_whole(pt_loop_kind kind)
{
    pt_loop_config c;
    pt_loop_state s1, s2;
    pt_str_params sp1, sp2;
    pt_str st1, st2;
    pt_loop_io io;
    size_t done = 99, k, col, bad = 0;
    setup(&c, &s1, kind, &sp1, &st1);
    setup(&c, &s2, kind, &sp2, &st2);
    io.reference_mm = ref;
    io.reference_ahead_mm = ahead;
    io.noise = noise;
    io.approach = NULL; /* no approach */
    io.trace = trace_whole;
    CHECK(pt_loop_run(&c, &s1, &io, N, &done) == PT_OK && done == N);
    io.trace = trace_a;
    CHECK(pt_loop_run(&c, &s2, &io, HALF, &done) == PT_OK && done == HALF);
    io.reference_mm = ref + HALF;
    io.reference_ahead_mm = ahead + HALF;
    io.noise = noise + 4 * HALF;
    io.trace = trace_b;
    c.bumpless_start = 0; /* a second run's start does nothing after the first step anyway */
    CHECK(pt_loop_run(&c, &s2, &io, N - HALF, &done) == PT_OK && done == N - HALF);
    for (col = 1; col < PT_LOOP_NCOL; ++col)
        for (k = 0; k < N; ++k) {
            double w = trace_whole[col * N + k];
            double p = (k < HALF) ? trace_a[col * HALF + k] : trace_b[col * (N - HALF) + (k - HALF)];
            if (!(w == p || (isnan(w) && isnan(p)))) ++bad;
        }
    CHECK(bad == 0);
    CHECK(memcmp(s1.twin.y, s2.twin.y, sizeof s1.twin.y) == 0 && s1.k == s2.k && s1.k == N);
    /* the second half's time starts at 0 again: time since the run's start */
    CHECK(trace_b[PT_LOOP_TIME * (N - HALF)] == 0.0 && trace_whole[PT_LOOP_TIME * N + 1] == 0.0365);
    /* the loop held the load near the reference: within 1 mm over the last second */
    for (k = N - 28; k < N; ++k) CHECK(fabs(trace_whole[PT_LOOP_TRUE_POSITION * N + k] - 29.0) < 1.0);
    if (kind == PT_LOOP_STR) CHECK(isfinite(trace_whole[PT_LOOP_A1 * N + N - 1]));
    else CHECK(isnan(trace_whole[PT_LOOP_A1 * N + N - 1]));
    printf("loop kind %d: %d samples whole = %d + %d, last position %.4f mm\n", (int)kind, N, HALF, N - HALF,
           trace_whole[PT_LOOP_TRUE_POSITION * N + N - 1]);
}

static void test_delay(void)
{
    /* the twin gets the pair computed delay_samples earlier: with d samples of delay the twin's truth of run d
       lags the undelayed run's only through the commands, and the first d samples hold the first pair */
    pt_loop_config c;
    pt_loop_state s;
    pt_loop_io io;
    size_t done;
    double u1_first;
    setup(&c, &s, PT_LOOP_P, NULL, NULL);
    c.delay_samples = 3;
    io.reference_mm = ref;
    io.reference_ahead_mm = NULL;
    io.noise = noise;
    io.approach = NULL; /* no approach */
    io.trace = trace_whole;
    CHECK(pt_loop_run(&c, &s, &io, N, &done) == PT_OK && done == N);
    u1_first = trace_whole[PT_LOOP_U1 * N];
    CHECK(isfinite(u1_first));
    /* delay 0 on the same inputs differs from the fourth sample on (its command reached the twin sooner) */
    {
        pt_loop_state s0;
        setup(&c, &s0, PT_LOOP_P, NULL, NULL);
        c.delay_samples = 0;
        io.trace = trace_a;
        CHECK(pt_loop_run(&c, &s0, &io, HALF, &done) == PT_OK);
        CHECK(trace_a[PT_LOOP_TRUE_POSITION * HALF + 1] == trace_whole[PT_LOOP_TRUE_POSITION * N + 1]);
        CHECK(trace_a[PT_LOOP_TRUE_POSITION * HALF + 60] != trace_whole[PT_LOOP_TRUE_POSITION * N + 60]);
    }
}

/* An approach's flags (io.approach) act as the Runner's approach: a GAP sample is pt_str_gap before that sample, an
   END sample pt_str_end_approach with the mean pressures of the slide's second half; checked against the run split
   at that sample with the call made by hand between the halves (bit for bit); all-zero flags are no approach. */
static void test_approach(void)
{
    enum { SLIDE = 12 };
    static uint8_t flags[HALF];
    pt_loop_config c;
    pt_loop_state s1, s2;
    pt_str_params sp1, sp2;
    pt_str st1, st2;
    pt_loop_io io;
    size_t done, k, col, bad = 0;
    double plain = (double)NAN; /* the balance at sample SLIDE without an approach */
    int step;
    for (step = 0; step < 3; ++step) { /* 0: all-zero flags; 1: a gap at the slide's end; 2: the slide's end */
        memset(flags, 0, sizeof flags);
        for (k = 0; k < SLIDE && step > 0; ++k) flags[k] = PT_LOOP_APPROACH_SLIDE;
        if (step == 1) flags[SLIDE] = PT_LOOP_APPROACH_GAP; /* a gap on its own, after the slide */
        if (step == 2) flags[SLIDE] = PT_LOOP_APPROACH_END_DOWN;
        setup(&c, &s1, PT_LOOP_STR, &sp1, &st1);
        setup(&c, &s2, PT_LOOP_STR, &sp2, &st2);
        c.approach_friction_kpa[0] = 7.0;
        c.approach_friction_kpa[1] = 20.0;
        io.reference_mm = ref;
        io.reference_ahead_mm = ahead;
        io.noise = noise;
        io.approach = flags;
        io.trace = trace_whole;
        CHECK(pt_loop_run(&c, &s1, &io, HALF, &done) == PT_OK && done == HALF);
        io.approach = NULL;
        io.trace = trace_a;
        CHECK(pt_loop_run(&c, &s2, &io, SLIDE, &done) == PT_OK && done == SLIDE);
        if (step == 1) CHECK(pt_str_gap(&st2) == PT_OK);
        if (step == 2) { /* rows SLIDE/2 .. SLIDE-1: the slide's second half, direction -1, the down friction */
            double p1 = 0.0, p2 = 0.0;
            for (k = SLIDE / 2; k < SLIDE; ++k) {
                p1 += trace_a[PT_LOOP_P1 * SLIDE + k];
                p2 += trace_a[PT_LOOP_P2 * SLIDE + k];
            }
            CHECK(pt_str_end_approach(&sp2, &st2, p1 / (SLIDE - SLIDE / 2), p2 / (SLIDE - SLIDE / 2), -1, 20.0) ==
                  PT_OK);
        }
        io.reference_mm = ref + SLIDE;
        io.reference_ahead_mm = ahead + SLIDE;
        io.noise = noise + 4 * SLIDE;
        io.trace = trace_b;
        c.bumpless_start = 0;
        CHECK(pt_loop_run(&c, &s2, &io, HALF - SLIDE, &done) == PT_OK && done == HALF - SLIDE);
        for (col = 1; col < PT_LOOP_NCOL; ++col)
            for (k = 0; k < HALF; ++k) {
                double w = trace_whole[col * HALF + k];
                double p = (k < SLIDE) ? trace_a[col * SLIDE + k] : trace_b[col * (HALF - SLIDE) + (k - SLIDE)];
                if (!(w == p || (isnan(w) && isnan(p)))) ++bad;
            }
        CHECK(bad == 0);
        CHECK(memcmp(s1.twin.y, s2.twin.y, sizeof s1.twin.y) == 0 && s1.str->balance_kpa == s2.str->balance_kpa);
        if (step == 0) plain = trace_whole[PT_LOOP_BALANCE * HALF + SLIDE];
        if (step == 2) CHECK(isfinite(plain) && trace_whole[PT_LOOP_BALANCE * HALF + SLIDE] != plain);
    }
    printf("loop approach: a gap and the slide's end at sample %d as the run split there\n", (int)SLIDE);
}

static void test_contract(void)
{
    pt_loop_config c;
    pt_loop_state s, before;
    pt_loop_io io;
    pt_str_params sp;
    pt_str st;
    size_t done = 7;
    setup(&c, &s, PT_LOOP_STR, &sp, &st);
    io.reference_mm = ref;
    io.reference_ahead_mm = ahead;
    io.noise = noise;
    io.approach = NULL; /* no approach */
    io.trace = trace_a;
    CHECK(pt_loop_run(NULL, &s, &io, 10, &done) == PT_ERR_ARG && done == 0);
    CHECK(pt_loop_run(&c, NULL, &io, 10, &done) == PT_ERR_ARG);
    CHECK(pt_loop_run(&c, &s, NULL, 10, &done) == PT_ERR_ARG);
    CHECK(pt_loop_run(&c, &s, &io, 10, NULL) == PT_OK); /* done may be NULL */
    before = s;
    io.reference_ahead_mm = NULL; /* a preview without the reference ahead */
    CHECK(pt_loop_run(&c, &s, &io, 10, &done) == PT_ERR_ARG && done == 0);
    CHECK(memcmp(&before.twin, &s.twin, sizeof s.twin) == 0 && before.k == s.k);
    io.reference_ahead_mm = ahead;
    s.str = NULL;
    CHECK(pt_loop_run(&c, &s, &io, 10, &done) == PT_ERR_ARG);
    s.str = &st;
    c.sample_time_s = 0.0;
    CHECK(pt_loop_run(&c, &s, &io, 10, &done) == PT_ERR_ARG);
    c.sample_time_s = 0.0365;
    c.kind = PT_LOOP_PP;
    c.pp.n_g = PT_LOOP_PP_MAX + 1;
    CHECK(pt_loop_run(&c, &s, &io, 10, &done) == PT_ERR_ARG);
    c.pp.n_g = 2;
    c.kind = (pt_loop_kind)7;
    CHECK(pt_loop_run(&c, &s, &io, 10, &done) == PT_ERR_ARG);
    /* a NaN reference stops the run at its sample, the rows before it written */
    c.kind = PT_LOOP_P;
    {
        double r[10];
        int k;
        for (k = 0; k < 10; ++k) r[k] = (k == 6) ? (double)NAN : 19.0;
        io.reference_mm = r;
        before = s;
        CHECK(pt_loop_run(&c, &s, &io, 10, &done) == PT_ERR_ARG && done == 6 && s.k == before.k + 6);
    }
    CHECK(pt_loop_run(&c, &s, &io, 0, &done) == PT_OK && done == 0); /* no samples: nothing to do */
}

int main(void)
{
    inputs();
    test_split_equals_whole(PT_LOOP_STR);
    test_split_equals_whole(PT_LOOP_P);
    test_split_equals_whole(PT_LOOP_PP);
    test_delay();
    test_approach();
    test_contract();
    if (failures) {
        printf("%d checks failed\n", failures);
        return 1;
    }
    printf("test_loop: all checks passed\n");
    return 0;
}
