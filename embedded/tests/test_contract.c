/*
 * test_contract.c -- the C core's calling contract, function by function (pneutune.h): every public
 * function refuses NULL pointers, every error status is reached, and on every error path the outputs
 * and the state are left bit for bit as they were (each is filled with a 0xA5 pattern first and
 * compared with memcmp afterwards). Also the version macros against pt_version().
 *
 * Built like test_pneutune.c, three times by `make -C embedded check`: plain, under ASan+UBSan, and
 * with -DPT_REAL_FLOAT. Exit status 0 only when every check passes.
 */
#include "pneutune.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

static int g_failures = 0;
static int g_checks = 0;

#define EXPECT(cond)                                                                                    \
    do {                                                                                                \
        g_checks++;                                                                                     \
        if (!(cond)) {                                                                                  \
            fprintf(stderr, "  FAIL %s:%d: %s\n", __FILE__, __LINE__, #cond);                           \
            g_failures++;                                                                               \
        }                                                                                               \
    } while (0)

/* Fill an object with a pattern no function writes, and keep a copy to compare with. */
#define POISON(obj, copy)                                                                               \
    do {                                                                                                \
        memset(&(obj), 0xA5, sizeof(obj));                                                              \
        memcpy(&(copy), &(obj), sizeof(obj));                                                           \
    } while (0)
#define SAME(obj, copy) (memcmp(&(obj), &(copy), sizeof(obj)) == 0)

#define NAN_R ((pt_real)NAN)
#define INF_R ((pt_real)INFINITY)

static void test_version(void)
{
    EXPECT(pt_version() == PT_VERSION_NUMBER);
    EXPECT(PT_VERSION_NUMBER == PT_VERSION_MAJOR * 10000L + PT_VERSION_MINOR * 100L + PT_VERSION_PATCH);
    EXPECT(strcmp(PT_PRECISION, sizeof(pt_real) == sizeof(float) ? "float" : "double") == 0);
}

static void test_names(void)
{
    int i;
    const pt_status st[] = {PT_OK, PT_ERR_ARG, PT_ERR_SINGULAR, PT_ERR_DEGREE, PT_ERR_DESIGN};
    for (i = 0; i < 5; ++i) EXPECT(pt_status_name(st[i]) != NULL && strncmp(pt_status_name(st[i]), "PT_", 3) == 0);
    EXPECT(strcmp(pt_status_name((pt_status)7), "PT_UNKNOWN") == 0);
    for (i = 0; i <= (int)PT_TRIP_ARG; ++i) EXPECT(pt_trip_name((pt_trip)i) != NULL);
    EXPECT(strcmp(pt_trip_name(PT_TRIP_ARG), "invalid-call") == 0);
    EXPECT(strcmp(pt_trip_name((pt_trip)42), "unknown") == 0);
    for (i = 0; i <= (int)PT_STR_FRAGILE; ++i) EXPECT(pt_str_reason_name((pt_str_reason)i) != NULL);
    EXPECT(strcmp(pt_str_reason_name((pt_str_reason)42), "unknown") == 0);
}

static void test_valve_map(void)
{
    pt_valve_params vm, before;
    pt_regulator bad;
    pt_real u1, u2, u1b, u2b;
    /* every refused argument: PT_ERR_ARG and *vm untouched */
    struct {
        pt_real peq, gain, supply;
        int reg; /* 0: NULL (VY1100), 1: bad span, 2: p_max 0, 3: NaN */
    } cases[] = {
        {NAN_R, PT_R(1.1), PT_R(700.0), 0}, {PT_R(0.0), PT_R(1.1), PT_R(700.0), 0},
        {PT_R(-5.0), PT_R(1.1), PT_R(700.0), 0}, {INF_R, PT_R(1.1), PT_R(700.0), 0},
        {PT_R(202.0), NAN_R, PT_R(700.0), 0}, {PT_R(202.0), PT_R(0.0), PT_R(700.0), 0},
        {PT_R(202.0), PT_R(1.1), NAN_R, 0}, {PT_R(202.0), PT_R(1.1), PT_R(-1.0), 0},
        {PT_R(202.0), PT_R(1.1), INF_R, 0}, {PT_R(202.0), PT_R(1.1), PT_R(700.0), 1},
        {PT_R(202.0), PT_R(1.1), PT_R(700.0), 2}, {PT_R(202.0), PT_R(1.1), PT_R(700.0), 3},
        {PT_R(700.0), PT_R(1.1), PT_R(700.0), 0}, {PT_R(900.0), PT_R(1.1), PT_NO_SUPPLY, 0},
    };
    size_t i;
    EXPECT(pt_valve_map_init(NULL, PT_R(202.0), PT_R(1.1), PT_R(700.0), NULL) == PT_ERR_ARG);
    for (i = 0; i < sizeof cases / sizeof cases[0]; ++i) {
        bad = pt_regulator_vy1100();
        if (cases[i].reg == 1) bad.v_max_v = bad.v_min_v;
        if (cases[i].reg == 2) bad.p_max_kpa = PT_R(0.0);
        if (cases[i].reg == 3) bad.v_min_v = NAN_R;
        POISON(vm, before);
        EXPECT(pt_valve_map_init(&vm, cases[i].peq, cases[i].gain, cases[i].supply, cases[i].reg ? &bad : NULL) ==
               PT_ERR_ARG);
        EXPECT(SAME(vm, before));
    }
    EXPECT(pt_valve_map_init(&vm, PT_R(202.0), PT_R(1.1), PT_R(700.0), NULL) == PT_OK);
    EXPECT(isnan(pt_valve_clip(NULL, PT_R(0.0))));
    u1 = u2 = PT_R(-7.0);
    u1b = u1;
    u2b = u2;
    EXPECT(pt_valve_map(NULL, PT_R(0.0), &u1, &u2) == PT_ERR_ARG);
    EXPECT(pt_valve_map(&vm, PT_R(0.0), NULL, &u2) == PT_ERR_ARG && u2 == u2b);
    EXPECT(pt_valve_map(&vm, PT_R(0.0), &u1, NULL) == PT_ERR_ARG && u1 == u1b);
    EXPECT(pt_valve_map(&vm, NAN_R, &u1, &u2) == PT_ERR_ARG && u1 == u1b && u2 == u2b);
    EXPECT(pt_valve_map(&vm, INF_R, &u1, &u2) == PT_ERR_ARG && u1 == u1b && u2 == u2b);
    EXPECT(pt_valve_map(&vm, PT_R(0.0), &u1, &u2) == PT_OK);
}

static void test_diophantine(void)
{
    /* A = 1 - 1.5 z^-1 + 0.5 z^-2, B = z^-1 (0.5 + 0.3 z^-1), Am of degree 3 */
    const pt_real a[3] = {PT_R(1.0), PT_R(-1.5), PT_R(0.5)};
    const pt_real b[3] = {PT_R(0.0), PT_R(0.5), PT_R(0.3)};
    const pt_real am[4] = {PT_R(1.0), PT_R(-0.8), PT_R(0.16), PT_R(0.0)};
    const pt_real a0[3] = {PT_R(0.0), PT_R(-1.5), PT_R(0.5)};
    const pt_real anan[3] = {PT_R(1.0), NAN_R, PT_R(0.5)};
    const pt_real zero[3] = {PT_R(0.0), PT_R(0.0), PT_R(0.0)};
    const pt_real am_long[5] = {PT_R(1.0), PT_R(0.1), PT_R(0.1), PT_R(0.1), PT_R(0.1)};
    /* common factor (1 - z^-1): A = (1 - z^-1)(1 - 0.5 z^-1), B = z^-1 (1 - z^-1) */
    const pt_real bc[3] = {PT_R(0.0), PT_R(1.0), PT_R(-1.0)};
    pt_real big[PT_DIO_MAX_DEG + 2];
    pt_real f[4], g[4], fb[4], gb[4], cond, condb;
    size_t i;
    for (i = 0; i < PT_DIO_MAX_DEG + 2; ++i) big[i] = (i == 0) ? PT_R(1.0) : PT_R(0.01);
#define DIO(A, NA, B, NB, AM, NAM, MC, F, G, C) pt_diophantine_solve(A, NA, B, NB, AM, NAM, MC, F, G, C)
#define DIO_UNTOUCHED(call, want)                                                                       \
    do {                                                                                                \
        POISON(f, fb);                                                                                  \
        POISON(g, gb);                                                                                  \
        POISON(cond, condb);                                                                            \
        EXPECT((call) == (want));                                                                       \
        EXPECT(SAME(f, fb) && SAME(g, gb));                                                             \
    } while (0)
    DIO_UNTOUCHED(DIO(NULL, 3, b, 3, am, 4, PT_DIO_MAX_CONDITION, f, g, &cond), PT_ERR_ARG);
    DIO_UNTOUCHED(DIO(a, 3, NULL, 3, am, 4, PT_DIO_MAX_CONDITION, f, g, &cond), PT_ERR_ARG);
    DIO_UNTOUCHED(DIO(a, 3, b, 3, NULL, 4, PT_DIO_MAX_CONDITION, f, g, &cond), PT_ERR_ARG);
    DIO_UNTOUCHED(DIO(a, 3, b, 3, am, 4, PT_DIO_MAX_CONDITION, NULL, g, &cond), PT_ERR_ARG);
    DIO_UNTOUCHED(DIO(a, 3, b, 3, am, 4, PT_DIO_MAX_CONDITION, f, NULL, &cond), PT_ERR_ARG);
    DIO_UNTOUCHED(DIO(a, 0, b, 3, am, 4, PT_DIO_MAX_CONDITION, f, g, &cond), PT_ERR_ARG);
    DIO_UNTOUCHED(DIO(a, 1, b, 3, am, 4, PT_DIO_MAX_CONDITION, f, g, &cond), PT_ERR_ARG);
    DIO_UNTOUCHED(DIO(a0, 3, b, 3, am, 4, PT_DIO_MAX_CONDITION, f, g, &cond), PT_ERR_ARG);
    DIO_UNTOUCHED(DIO(anan, 3, b, 3, am, 4, PT_DIO_MAX_CONDITION, f, g, &cond), PT_ERR_ARG);
    DIO_UNTOUCHED(DIO(a, 3, zero, 3, am, 4, PT_DIO_MAX_CONDITION, f, g, &cond), PT_ERR_ARG);
    DIO_UNTOUCHED(DIO(a, 3, b, 3, am, 4, PT_R(0.0), f, g, &cond), PT_ERR_ARG);
    DIO_UNTOUCHED(DIO(a, 3, b, 3, am, 4, NAN_R, f, g, &cond), PT_ERR_ARG);
    DIO_UNTOUCHED(DIO(a, 3, b, 3, am_long, 5, PT_DIO_MAX_CONDITION, f, g, &cond), PT_ERR_DEGREE);
    DIO_UNTOUCHED(DIO(big, PT_DIO_MAX_DEG + 2, b, 3, am, 4, PT_DIO_MAX_CONDITION, f, g, &cond), PT_ERR_DEGREE);
    DIO_UNTOUCHED(DIO(a, 3, bc, 3, am, 4, PT_DIO_MAX_CONDITION, f, g, &cond), PT_ERR_SINGULAR);
    EXPECT(DIO(a, 3, b, 3, am, 4, PT_DIO_MAX_CONDITION, f, g, NULL) == PT_OK);
    EXPECT(isinf(pt_sylvester_conditioning(NULL, 3, b, 3)) && isinf(pt_sylvester_conditioning(a, 3, NULL, 3)));
    EXPECT(pt_is_schur_stable(NULL, 3, PT_R(1.0)) == 0);
    EXPECT(pt_is_schur_stable(am, 3, NAN_R) == 0);
#undef DIO_UNTOUCHED
#undef DIO
}

static void test_rls(void)
{
    pt_rls_params p, pb;
    pt_rls s, sb;
    pt_rls_options o;
    const pt_real cov[9] = {PT_R(1.0), PT_R(0.0), PT_R(0.0), PT_R(0.0), PT_R(1.0), PT_R(0.0), PT_R(0.0), PT_R(0.0),
                            PT_R(1.0)};
    const pt_real cov_nan[9] = {PT_R(1.0), NAN_R, PT_R(0.0), NAN_R, PT_R(1.0), PT_R(0.0), PT_R(0.0), PT_R(0.0),
                                PT_R(1.0)};
    const pt_real cov_asym[9] = {PT_R(1.0), PT_R(0.1), PT_R(0.0), PT_R(0.0), PT_R(1.0), PT_R(0.0), PT_R(0.0),
                                 PT_R(0.0), PT_R(1.0)};
    const pt_real cov_indef[9] = {PT_R(1.0), PT_R(2.0), PT_R(0.0), PT_R(2.0), PT_R(1.0), PT_R(0.0), PT_R(0.0),
                                  PT_R(0.0), PT_R(1.0)};
    const pt_real th[3] = {PT_R(0.5), PT_R(0.1), PT_R(0.0)};
    const pt_real th_nan[3] = {PT_R(0.5), NAN_R, PT_R(0.0)};
    const pt_real lo[3] = {PT_R(0.0), PT_R(0.0), -INF_R}, hi[3] = {PT_R(1.0), PT_R(1.0), INF_R};
    const pt_real lo_nan[3] = {NAN_R, PT_R(0.0), -INF_R}, hi_rev[3] = {PT_R(1.0), PT_R(-1.0), INF_R};
    const pt_real lo_out[3] = {PT_R(0.6), PT_R(0.0), -INF_R};
    const pt_real phi[3] = {PT_R(1.0), PT_R(2.0), PT_R(1.0)}, phi_nan[3] = {PT_R(1.0), NAN_R, PT_R(1.0)};
    pt_real e, eb, out[9], outb[9];
    int k;
#define RLS_REFUSED(n, lam, theta0, c, opt)                                                             \
    do {                                                                                                \
        POISON(p, pb);                                                                                  \
        POISON(s, sb);                                                                                  \
        EXPECT(pt_rls_init(&p, &s, n, lam, theta0, c, opt) == PT_ERR_ARG);                              \
        EXPECT(SAME(p, pb) && SAME(s, sb));                                                             \
    } while (0)
    POISON(s, sb);
    EXPECT(pt_rls_init(NULL, &s, 3u, PT_R(0.98), th, cov, NULL) == PT_ERR_ARG && SAME(s, sb));
    POISON(p, pb);
    EXPECT(pt_rls_init(&p, NULL, 3u, PT_R(0.98), th, cov, NULL) == PT_ERR_ARG && SAME(p, pb));
    RLS_REFUSED(3u, PT_R(0.98), th, NULL, NULL);
    RLS_REFUSED(0u, PT_R(0.98), th, cov, NULL);
    RLS_REFUSED((uint32_t)PT_RLS_MAX_N + 1u, PT_R(0.98), th, cov, NULL);
    RLS_REFUSED(3u, PT_R(0.0), th, cov, NULL);
    RLS_REFUSED(3u, PT_R(1.01), th, cov, NULL);
    RLS_REFUSED(3u, NAN_R, th, cov, NULL);
    RLS_REFUSED(3u, PT_R(0.98), th, cov_nan, NULL);
    RLS_REFUSED(3u, PT_R(0.98), th, cov_asym, NULL);
    RLS_REFUSED(3u, PT_R(0.98), th, cov_indef, NULL);
    RLS_REFUSED(3u, PT_R(0.98), th_nan, cov, NULL);
    for (k = 0; k < 9; ++k) {
        o = pt_rls_default_options();
        switch (k) {
        case 0: o.max_trace = PT_R(-1.0); break;
        case 1: o.max_trace = NAN_R; break;
        case 2: o.dead_zone = PT_R(-1.0); break;
        case 3: o.dead_zone = INF_R; break;
        case 4: o.pd_tol = NAN_R; break;
        case 5: o.lower = lo; break; /* upper NULL */
        case 6: o.lower = lo_nan; o.upper = hi; break;
        case 7: o.lower = lo; o.upper = hi_rev; break;
        case 8: o.lower = lo_out; o.upper = hi; break; /* theta0[0] = 0.5 below 0.6 */
        }
        RLS_REFUSED(3u, PT_R(0.98), th, cov, &o);
    }
    o = pt_rls_default_options();
    o.lower = lo;
    o.upper = hi;
    EXPECT(pt_rls_init(&p, &s, 3u, PT_R(0.98), th, cov, &o) == PT_OK);
    EXPECT(pt_rls_reset(NULL, &s) == PT_ERR_ARG && pt_rls_reset(&p, NULL) == PT_ERR_ARG);
    /* pt_rls_update: state and *error_out untouched on every refusal */
    e = eb = PT_R(-3.0);
    memcpy(&sb, &s, sizeof s);
    EXPECT(pt_rls_update(NULL, &s, phi, PT_R(1.0), &e) == PT_ERR_ARG);
    EXPECT(pt_rls_update(&p, NULL, phi, PT_R(1.0), &e) == PT_ERR_ARG);
    EXPECT(pt_rls_update(&p, &s, NULL, PT_R(1.0), &e) == PT_ERR_ARG);
    EXPECT(pt_rls_update(&p, &s, phi_nan, PT_R(1.0), &e) == PT_ERR_ARG);
    EXPECT(pt_rls_update(&p, &s, phi, NAN_R, &e) == PT_ERR_ARG);
    EXPECT(pt_rls_update(&p, &s, phi, INF_R, &e) == PT_ERR_ARG);
    EXPECT(SAME(s, sb) && e == eb);
    EXPECT(pt_rls_update(&p, &s, phi, PT_R(1.0), NULL) == PT_OK && !SAME(s, sb));
    POISON(out, outb);
    EXPECT(pt_rls_theta(NULL, &s, out) == PT_ERR_ARG && pt_rls_theta(&p, NULL, out) == PT_ERR_ARG &&
           pt_rls_theta(&p, &s, NULL) == PT_ERR_ARG && SAME(out, outb));
    EXPECT(pt_rls_covariance(NULL, &s, out) == PT_ERR_ARG && pt_rls_covariance(&p, NULL, out) == PT_ERR_ARG &&
           pt_rls_covariance(&p, &s, NULL) == PT_ERR_ARG && SAME(out, outb));
    EXPECT(pt_rls_theta(&p, &s, out) == PT_OK && pt_rls_covariance(&p, &s, out) == PT_OK);
    {
        /* pt_rls_read: the accessor gives what pt_rls_theta and pt_rls_covariance give; *out untouched on NULL */
        pt_rls_view v, vb;
        pt_real th2[PT_RLS_MAX_N], cov2[PT_RLS_MAX_N * PT_RLS_MAX_N];
        size_t i;
        POISON(v, vb);
        EXPECT(pt_rls_read(NULL, &s, &v) == PT_ERR_ARG && pt_rls_read(&p, NULL, &v) == PT_ERR_ARG &&
               pt_rls_read(&p, &s, NULL) == PT_ERR_ARG && SAME(v, vb));
        EXPECT(pt_rls_read(&p, &s, &v) == PT_OK && v.n == 3u && v.n_updates == s.n_updates && v.updated == s.updated);
        EXPECT(pt_rls_theta(&p, &s, th2) == PT_OK && pt_rls_covariance(&p, &s, cov2) == PT_OK);
        for (i = 0; i < 3u; ++i) EXPECT(v.theta[i] == th2[i] && v.gain[i] == p.s[i] * s.gain[i]);
        for (i = 0; i < 9u; ++i) EXPECT(v.covariance[i] == cov2[i]);
    }
#undef RLS_REFUSED
}

/* One refused configuration: the status, and *p, *s untouched. */
static void str_refused(const pt_str_config *c, pt_status want, int line)
{
    pt_str_params p, pb;
    pt_str s, sb;
    pt_status st;
    POISON(p, pb);
    POISON(s, sb);
    st = pt_str_init(&p, &s, c);
    if (st != want || !SAME(p, pb) || !SAME(s, sb)) {
        fprintf(stderr, "  FAIL %s:%d: pt_str_init gave %s (want %s), outputs %s\n", __FILE__, line,
                pt_status_name(st), pt_status_name(want), (SAME(p, pb) && SAME(s, sb)) ? "untouched" : "WRITTEN");
        g_failures++;
    }
    g_checks++;
}
#define STR_REFUSED(c, want) str_refused(&(c), want, __LINE__)

static void test_str(void)
{
    pt_str_config base, c;
    pt_str_params p, pb;
    pt_str s, sb;
    pt_real u, ub, t[PT_W], tb[PT_W], a1, b2, bal, pole[3], poleb[3];
    int k;
    EXPECT(pt_str_default_config(NULL, PT_R(-400.0), PT_R(400.0)) == PT_ERR_ARG);
    EXPECT(pt_str_paper_config(NULL, PT_R(-400.0), PT_R(400.0)) == PT_ERR_ARG);
    EXPECT(pt_str_seal_config(NULL, PT_R(-400.0), PT_R(400.0)) == PT_ERR_ARG); /* issue 22 */
    EXPECT(pt_str_seal_config(&c, PT_R(-404.0), PT_R(404.0)) == PT_OK && c.pulse.on == 1 && c.fine.on == 1);
    EXPECT(pt_str_init(&p, &s, &c) == PT_OK); /* the seal's configuration is accepted as it comes */
    POISON(pole, poleb);
    EXPECT(pt_poly_pole_pair(PT_R(0.4), PT_R(0.1), NULL) == PT_ERR_ARG);
    EXPECT(pt_poly_pole_pair(PT_R(0.4), PT_R(0.1), pole) == PT_OK && pole[0] == PT_R(1.0));
    EXPECT(pt_str_default_config(&base, PT_R(-404.0), PT_R(404.0)) == PT_OK);
    POISON(p, pb);
    POISON(s, sb);
    EXPECT(pt_str_init(NULL, &s, &base) == PT_ERR_ARG && SAME(s, sb));
    EXPECT(pt_str_init(&p, NULL, &base) == PT_ERR_ARG && SAME(p, pb));
    EXPECT(pt_str_init(&p, &s, NULL) == PT_ERR_ARG && SAME(p, pb) && SAME(s, sb));
    /* every PT_ERR_ARG case the header lists, one at a time from the default configuration */
    for (k = 0; k < 49; ++k) {
        c = base;
        switch (k) {
        case 0: c.delay_samples = PT_MAX_DELAY + 1u; break;
        case 1: c.u_min_kpa = NAN_R; break;
        case 2: c.u_max_kpa = INF_R; break;
        case 3: c.u_max_kpa = c.u_min_kpa; break;
        case 4: c.n_am = 1u; break;
        case 5: c.n_ao = 0u; break;
        case 6: c.n_ao = c.n_am; break;
        case 7: c.am[1] = NAN_R; break;
        case 8: c.ao[1] = INF_R; break;
        case 9: c.am[0] = PT_R(2.0); break;
        case 10: c.ao[0] = PT_R(0.5); break;
        case 11: c.a1_0 = NAN_R; break;
        case 12: c.b2_0 = PT_R(0.0); break;
        case 13: c.b2_0 = INF_R; break;
        case 14: c.balance0_kpa = NAN_R; break;
        case 15: c.a1_lo = NAN_R; break;
        case 16: c.b2_lo = PT_R(0.5); c.b2_hi = PT_R(0.1); break;
        case 17: c.balance_lo_kpa = PT_R(10.0); c.balance_hi_kpa = PT_R(-10.0); break;
        case 18: c.b2_lo = PT_R(0.0); break;
        case 19: c.a1_0 = PT_R(0.995); break; /* outside (-0.99, 0.99) with project on */
        case 20: c.balance0_kpa = PT_R(500.0); break;
        case 21: c.max_condition = PT_R(0.0); break;
        case 22: c.max_condition = NAN_R; break;
        case 23: c.controller_radius = PT_R(0.0); break;
        case 24: c.controller_radius = PT_R(1.5); break;
        case 25: c.robust_band_lo = PT_R(1.5); c.robust_band_hi = PT_R(2.0); break;
        case 26: c.robust_band_lo = PT_R(0.5); c.robust_band_hi = INF_R; break;
        case 27: c.robust_band_lo = PT_R(0.5); c.robust_band_hi = PT_R(0.9); break;
        case 28: c.stuck_gate_mm = PT_R(-0.1); break;
        case 29: c.stuck_gate_mm = NAN_R; break;
        case 30: c.forgetting = PT_R(1.5); break;
        case 31: c.covariance0[0][1] = PT_R(5.0); c.covariance0[1][0] = PT_R(5.0); break; /* indefinite */
        case 32: c.max_trace = PT_R(-1.0); break;
        case 33: c.dead_zone_mm = PT_R(-1.0); break;
        case 34: c.cautious_step_mm = PT_R(-0.1); break; /* issue 21 */
        case 35: c.cautious_step_mm = INF_R; break;
        case 36: c.trust_travel_mm = NAN_R; break;
        case 37: c.preview_authority = PT_R(1.5); break;
        case 38: c.preview_authority = NAN_R; break;
        case 39: c.preview_max_accel_mm = PT_R(-1.0); break;
        case 40: c.preview_max_accel_mm = INF_R; break;
        case 41: c.preview = 1; c.delay_samples = 2u; c.n_am = 7u; c.n_ao = 5u; break; /* n_ao + 2 + d > PT_W */
        case 42: c.fine.on = 1; c.fine.range_mm = c.fine.exit_mm; break; /* issue 22: range_mm < exit_mm */
        case 43: c.jump_spread_samples = 3u; break; /* issue 22: the spread jumps, 0..2 */
        case 44: c.jump_spread_max_mm = NAN_R; break;
        case 45: c.jump_spread_max_mm = PT_R(-1.0); break;
        case 46: c.preview = 1; c.delay_samples = 2u; c.n_am = 6u; c.n_ao = 4u; c.jump_spread_samples = 2u; break;
        case 47: c.cautious_seal_step_mm = PT_R(-0.1); break;
        case 48: c.cautious_seal_step_mm = NAN_R; break;
        }
        STR_REFUSED(c, PT_ERR_ARG);
    }
    c = base;
    c.n_am = 6u; /* n = 5 for the default structure */
    c.am[5] = PT_R(0.0);
    STR_REFUSED(c, PT_ERR_DEGREE);
    /* the paper's structure with a1_0 = -0.85: F's root outside 0.99 (README) */
    EXPECT(pt_str_paper_config(&c, PT_R(-404.0), PT_R(404.0)) == PT_OK);
    c.a1_0 = PT_R(-0.85);
    STR_REFUSED(c, PT_ERR_DESIGN);

    EXPECT(pt_str_init(&p, &s, &base) == PT_OK);
    EXPECT(pt_str_reset(NULL, &s) == PT_ERR_ARG && pt_str_reset(&p, NULL) == PT_ERR_ARG);
    EXPECT(pt_str_gap(NULL) == PT_ERR_ARG);
    {   /* issue 22: the end of an approach refuses NULL; a reading without information changes nothing */
        pt_real bal0 = s.balance_kpa;
        sb = s;
        EXPECT(pt_str_end_approach(NULL, &s, PT_R(260.0), PT_R(95.0), 1, PT_R(21.0)) == PT_ERR_ARG && SAME(s, sb));
        EXPECT(pt_str_end_approach(&p, NULL, PT_R(260.0), PT_R(95.0), 1, PT_R(21.0)) == PT_ERR_ARG);
        EXPECT(pt_str_end_approach(&p, &s, PT_R(5.0), PT_R(3.0), 1, PT_R(21.0)) == PT_OK && SAME(s, sb));
        EXPECT(pt_str_end_approach(&p, &s, NAN_R, PT_R(95.0), 1, PT_R(21.0)) == PT_OK && SAME(s, sb));
        EXPECT(pt_str_end_approach(&p, &s, PT_R(260.0), PT_R(95.0), 1, INF_R) == PT_OK && SAME(s, sb));
        EXPECT(pt_str_end_approach(&p, &s, PT_R(260.0), PT_R(95.0), 0, PT_R(21.0)) == PT_OK && SAME(s, sb));
        EXPECT(pt_str_end_approach(&p, &s, PT_R(260.0), PT_R(95.0), -1, PT_R(21.0)) == PT_OK);
        EXPECT(s.balance_kpa != bal0);
        EXPECT(pt_str_reset(&p, &s) == PT_OK);
    }
    {   /* issue 21: the start and the preview refuse what pt_str_step refuses, state untouched */
        pt_real u21 = PT_R(-7.0);
        EXPECT(pt_str_start(NULL, &s, PT_R(19.0), PT_R(177.0)) == PT_ERR_ARG);
        EXPECT(pt_str_start(&p, NULL, PT_R(19.0), PT_R(177.0)) == PT_ERR_ARG);
        EXPECT(pt_str_init(&p, &s, &base) == PT_OK);
        memcpy(&sb, &s, sizeof s);
        EXPECT(pt_str_start(&p, &s, NAN_R, PT_R(177.0)) == PT_ERR_ARG && SAME(s, sb));
        EXPECT(pt_str_step_preview(&p, &s, PT_R(19.0), INF_R, PT_R(19.0), &u21) == PT_ERR_ARG && SAME(s, sb) &&
               u21 == PT_R(-7.0));
        EXPECT(isnan(pt_held_balance_kpa(PT_R(2.0), PT_R(1.0))) && isnan(pt_held_balance_kpa(NAN_R, PT_R(100.0))));
        EXPECT(pt_held_balance_kpa(PT_R(300.0), PT_R(110.0)) == PT_R(300.0) - PT_R(110.0) / PT_R(1.1));
        EXPECT(pt_str_start(&p, &s, PT_R(19.0), NAN_R) == PT_OK && s.balance_kpa == sb.balance_kpa);
        EXPECT(pt_str_step_preview(&p, &s, PT_R(19.0), PT_R(19.0), PT_R(19.0), &u21) == PT_OK);
        memcpy(&sb, &s, sizeof s);
        EXPECT(pt_str_start(&p, &s, PT_R(5.0), PT_R(100.0)) == PT_OK && SAME(s, sb)); /* after the first step */
    }
    {   /* issue 22: the friction observer (pt_observer.c): its input refuses NULL, does nothing when off; with it
           on a refused step leaves the state untouched (the level is applied only to a step that runs); a bad
           setting is refused; on a synthetic sliding load (u_held = c sign v + b v + g + m a exactly) it fits c
           and the step feeds fraction x c forward while the reference tracks */
        pt_str_config oc = base;
        pt_real u22 = PT_R(-7.0), ts = PT_R(0.0365), c_true = PT_R(21.0);
        int j;
        EXPECT(pt_str_observe(NULL, &s, PT_R(19.0), PT_R(300.0), PT_R(110.0)) == PT_ERR_ARG);
        EXPECT(pt_str_observe(&p, NULL, PT_R(19.0), PT_R(300.0), PT_R(110.0)) == PT_ERR_ARG);
        oc.observer.on = 0; /* the default has it on (issue 22): off here */
        EXPECT(pt_str_init(&p, &s, &oc) == PT_OK);
        memcpy(&sb, &s, sizeof s);
        EXPECT(pt_str_observe(&p, &s, PT_R(19.0), PT_R(300.0), PT_R(110.0)) == PT_OK && SAME(s, sb)); /* off */
        oc.observer.on = 1;
        oc.observer.fraction = PT_R(-0.5);
        EXPECT(pt_str_init(&p, &s, &oc) == PT_ERR_ARG);
        oc.observer.fraction = PT_R(0.5);
        oc.observer.ts_s = PT_R(0.0);
        EXPECT(pt_str_init(&p, &s, &oc) == PT_ERR_ARG);
        oc.observer.ts_s = ts;
        EXPECT(pt_str_init(&p, &s, &oc) == PT_OK && isnan(s.observer.coulomb_kpa));
        for (j = 0; j < 4; ++j) EXPECT(pt_str_observe(&p, &s, NAN_R, NAN_R, NAN_R) == PT_OK);
        EXPECT(isnan(s.observer.coulomb_kpa) && s.observer.n_up == 0u && s.observer.n_down == 0u);
        for (j = 1; j < 200; ++j) { /* a 10 mm, 0.5 Hz sine: up to 31 mm/s, 99 mm/s^2 */
            double w = 2.0 * 3.141592653589793 * 0.5, tsd = (double)ts;
            double y0 = 10.0 * sin(w * (j - 1) * tsd), y1 = 10.0 * sin(w * j * tsd), y2 = 10.0 * sin(w * (j + 1) * tsd);
            double d1 = (y1 - y0) / tsd, d2 = (y2 - y1) / tsd, v = 0.5 * (d1 + d2), acc = (d2 - d1) / tsd;
            double uh = (double)c_true * (v > 0.0 ? 1.0 : -1.0) + 40.0 * v * 1e-3 + 5.0 + 60.0 * acc * 1e-3;
            EXPECT(pt_str_observe(&p, &s, (pt_real)y1, (pt_real)(uh + 100.0), PT_R(110.0)) == PT_OK);
        }
        EXPECT(pt_observer_ready(&s.observer) && fabs((double)(s.observer.coulomb_kpa - c_true)) < 0.05);
        memcpy(&sb, &s, sizeof s);
        EXPECT(pt_str_step_preview(&p, &s, NAN_R, PT_R(19.0), PT_R(19.0), &u22) == PT_ERR_ARG && SAME(s, sb));
        EXPECT(pt_str_step_preview(&p, &s, PT_R(19.0), INF_R, PT_R(19.0), &u22) == PT_ERR_ARG && SAME(s, sb));
        EXPECT(pt_str_step_preview(&p, &s, PT_R(19.0), PT_R(19.0), PT_R(19.0), NULL) == PT_ERR_ARG && SAME(s, sb));
        EXPECT(u22 == PT_R(-7.0));
        for (j = 0; j < 6; ++j) /* the reference moves each sample: tracking after 5 */
            EXPECT(pt_str_step_preview(&p, &s, PT_R(19.0) + PT_R(0.1) * (pt_real)j, NAN_R, PT_R(19.0), &u22) == PT_OK);
        EXPECT(s.observer.friction.on == 1 && s.observer.friction.rate == PT_R(0.0) &&
               s.observer.friction.track_gain == PT_R(1.0));
        EXPECT(s.friction.c_up == PT_R(0.5) * s.observer.coulomb_kpa && s.friction.c_down == s.friction.c_up);
        EXPECT(pt_str_step_preview(&p, &s, PT_R(19.0) + PT_R(0.1) * (pt_real)5, NAN_R, PT_R(19.0), &u22) == PT_OK);
        /* the reference at rest again: a hold, HOLD_FRACTION 0 */
        EXPECT(s.friction.c_up == PT_R(0.0));
        EXPECT(pt_str_reset(&p, &s) == PT_OK && isnan(s.observer.coulomb_kpa) && s.observer.friction.on == 0);
        EXPECT(pt_str_init(&p, &s, &base) == PT_OK);
    }
    /* pt_str_step: state and *u_prime_kpa untouched on every refusal */
    EXPECT(pt_str_step(&p, &s, PT_R(10.0), PT_R(9.0), &u) == PT_OK);
    memcpy(&sb, &s, sizeof s);
    u = ub = PT_R(-1234.5);
    EXPECT(pt_str_step(NULL, &s, PT_R(10.0), PT_R(9.0), &u) == PT_ERR_ARG);
    EXPECT(pt_str_step(&p, NULL, PT_R(10.0), PT_R(9.0), &u) == PT_ERR_ARG);
    EXPECT(pt_str_step(&p, &s, PT_R(10.0), PT_R(9.0), NULL) == PT_ERR_ARG);
    EXPECT(pt_str_step(&p, &s, NAN_R, PT_R(9.0), &u) == PT_ERR_ARG);
    EXPECT(pt_str_step(&p, &s, PT_R(10.0), NAN_R, &u) == PT_ERR_ARG);
    EXPECT(pt_str_step(&p, &s, INF_R, PT_R(9.0), &u) == PT_ERR_ARG);
    EXPECT(pt_str_step(&p, &s, PT_R(10.0), -INF_R, &u) == PT_ERR_ARG);
    EXPECT(SAME(s, sb) && u == ub);
    a1 = b2 = bal = PT_R(-9.0);
    EXPECT(pt_str_estimate(NULL, &s, &a1, &b2, &bal) == PT_ERR_ARG);
    EXPECT(pt_str_estimate(&p, NULL, &a1, &b2, &bal) == PT_ERR_ARG);
    EXPECT(a1 == PT_R(-9.0) && b2 == PT_R(-9.0) && bal == PT_R(-9.0));
    EXPECT(pt_str_estimate(&p, &s, NULL, NULL, NULL) == PT_OK);
    EXPECT(pt_str_estimate(&p, &s, &a1, &b2, &bal) == PT_OK && b2 > PT_R(0.0));
    POISON(t, tb);
    EXPECT(pt_str_t_poly(NULL, &s, t) == PT_ERR_ARG && pt_str_t_poly(&p, NULL, t) == PT_ERR_ARG &&
           pt_str_t_poly(&p, &s, NULL) == PT_ERR_ARG && SAME(t, tb));
    EXPECT(pt_str_t_poly(&p, &s, t) == PT_OK);
    {
        /* pt_str_rls: the self-tuner's estimator through the accessor, b2 = theta[1] as pt_str_estimate gives it */
        pt_rls_view v, vb;
        POISON(v, vb);
        EXPECT(pt_str_rls(NULL, &s, &v) == PT_ERR_ARG && pt_str_rls(&p, NULL, &v) == PT_ERR_ARG &&
               pt_str_rls(&p, &s, NULL) == PT_ERR_ARG && SAME(v, vb));
        EXPECT(pt_str_rls(&p, &s, &v) == PT_OK && v.n == 3u && v.theta[1] == b2 && v.theta[0] == -a1);
    }
    EXPECT(pt_str_gap(&s) == PT_OK && s.window == 0u);
    EXPECT(pt_str_reset(&p, &s) == PT_OK && s.k == 0u);
}

static void test_supervisor(void)
{
    pt_valve_params vm;
    pt_supervisor_config cfg, cfgb;
    pt_supervisor s, sb;
    pt_transducer tr;
    const pt_real volts[PT_N_CHANNELS] = {PT_R(0.3), PT_R(2.3), PT_R(2.5), PT_R(0.1)};
    EXPECT(pt_valve_map_init(&vm, PT_R(202.0), PT_R(1.1), PT_R(700.0), NULL) == PT_OK);
    POISON(cfg, cfgb);
    EXPECT(pt_supervisor_config_default(NULL, &vm, PT_R(38.0)) == PT_ERR_ARG);
    EXPECT(pt_supervisor_config_default(&cfg, NULL, PT_R(38.0)) == PT_ERR_ARG && SAME(cfg, cfgb));
    EXPECT(pt_supervisor_config_default(&cfg, &vm, NAN_R) == PT_ERR_ARG && SAME(cfg, cfgb));
    EXPECT(pt_supervisor_config_default(&cfg, &vm, PT_R(2.0)) == PT_ERR_ARG && SAME(cfg, cfgb));
    EXPECT(pt_supervisor_config_default(&cfg, &vm, INF_R) == PT_ERR_ARG && SAME(cfg, cfgb));
    EXPECT(pt_supervisor_config_default(&cfg, &vm, PT_R(38.0)) == PT_OK);
    tr = cfg.sensor[PT_CH_P1];
    EXPECT(pt_transducer_volts_valid(NULL, PT_R(2.0)) == 0 && pt_transducer_volts_valid(&tr, PT_R(2.0)) == 1);
    EXPECT(isnan(pt_transducer_from_volts(NULL, PT_R(2.0))) && pt_transducer_from_volts(&tr, PT_R(1.0)) == PT_R(0.0));

    POISON(s, sb);
    EXPECT(pt_supervisor_reset(NULL, PT_R(177.0)) == PT_ERR_ARG);
    EXPECT(pt_supervisor_reset(&s, NAN_R) == PT_ERR_ARG && SAME(s, sb));
    EXPECT(pt_supervisor_io_start(NULL, PT_R(0.0)) == PT_ERR_ARG);
    EXPECT(pt_supervisor_io_ok(NULL, PT_R(0.0)) == PT_ERR_ARG);
    EXPECT(pt_supervisor_reset(&s, PT_R(177.0)) == PT_OK && s.trip == PT_TRIP_NONE && s.trip_channel == -1);
    memcpy(&sb, &s, sizeof s);
    EXPECT(pt_supervisor_io_start(&s, NAN_R) == PT_ERR_ARG && SAME(s, sb));
    EXPECT(pt_supervisor_io_ok(&s, INF_R) == PT_ERR_ARG && SAME(s, sb));
    /* the checks: PT_TRIP_ARG for any NULL, nothing written, nothing latched */
    EXPECT(pt_supervisor_io_failed(NULL, &s, PT_R(0.1), PT_R(0.1)) == PT_TRIP_ARG);
    EXPECT(pt_supervisor_io_failed(&cfg, NULL, PT_R(0.1), PT_R(0.1)) == PT_TRIP_ARG);
    EXPECT(pt_supervisor_check_measurement(NULL, &s, volts, PT_R(19.0), PT_R(200.0), PT_R(200.0), PT_R(0.1)) ==
           PT_TRIP_ARG);
    EXPECT(pt_supervisor_check_measurement(&cfg, NULL, volts, PT_R(19.0), PT_R(200.0), PT_R(200.0), PT_R(0.1)) ==
           PT_TRIP_ARG);
    EXPECT(pt_supervisor_check_measurement(&cfg, &s, NULL, PT_R(19.0), PT_R(200.0), PT_R(200.0), PT_R(0.1)) ==
           PT_TRIP_ARG);
    EXPECT(pt_supervisor_check_estimate(NULL, &s, PT_R(-0.5), PT_R(0.03), PT_R(177.0), PT_R(0.1)) == PT_TRIP_ARG);
    EXPECT(pt_supervisor_check_estimate(&cfg, NULL, PT_R(-0.5), PT_R(0.03), PT_R(177.0), PT_R(0.1)) == PT_TRIP_ARG);
    EXPECT(SAME(s, sb));
    /* and the healthy paths still run */
    EXPECT(pt_supervisor_io_start(&s, PT_R(0.0)) == PT_OK && pt_supervisor_io_ok(&s, PT_R(0.01)) == PT_OK);
    EXPECT(pt_supervisor_check_measurement(&cfg, &s, volts, PT_R(19.0), PT_R(200.0), PT_R(200.0), PT_R(0.1)) ==
           PT_TRIP_NONE);
    EXPECT(pt_supervisor_check_estimate(&cfg, &s, PT_R(-0.5), PT_R(0.03), PT_R(177.0), PT_R(0.1)) == PT_TRIP_NONE);
    /* a NaN clock counts as silence: the watchdog trips */
    EXPECT(pt_supervisor_io_failed(&cfg, &s, NAN_R, PT_R(0.2)) == PT_TRIP_WATCHDOG);
}

/* issue 22: slow tracking by pulses (pt_pulse.c): its settings' checks, the preview's refusals (the state untouched),
   pt_str_step_preview_n's. */
static void test_pulse(void)
{
    pt_str_config base, c;
    pt_str_params p;
    pt_str s, sb;
    pt_pulse_params q;
    pt_real ahead[PT_PULSE_MAX_AHEAD + 1u], u = PT_R(0.0);
    uint32_t i;
    int k;
    pt_pulse_default_params(NULL); /* nothing happens */
    pt_pulse_reset(NULL, NULL);
    pt_pulse_gap(NULL);
    pt_pulse_default_params(&q);
    EXPECT(q.on == 0 && q.window == 16u && q.lead_samples == 6u && pt_pulse_check(&q) == PT_OK);
    EXPECT(pt_pulse_check(NULL) == PT_ERR_ARG);
    for (k = 0; k < 8; ++k) {
        pt_pulse_default_params(&q);
        switch (k) {
        case 0: q.speed_mm = PT_R(0.0); break;
        case 1: q.enter_mm = NAN_R; break;
        case 2: q.exit_mm = INF_R; break;
        case 3: q.aim = PT_R(-1.0); break;
        case 4: q.window = 0u; break;
        case 5: q.window = PT_PULSE_MAX_WINDOW + 1u; break;
        case 6: q.lead_samples = 0u; break;
        default: q.lead_samples = PT_PULSE_MAX_AHEAD + 1u; break;
        }
        EXPECT(pt_pulse_check(&q) == PT_ERR_ARG);
    }
    EXPECT(pt_str_default_config(&base, PT_R(-404.0), PT_R(404.0)) == PT_OK);
    base.pulse.on = 1;
    c = base;
    c.pulse.window = PT_PULSE_MAX_WINDOW + 1u;
    STR_REFUSED(c, PT_ERR_ARG); /* checked when on (fine positioning on) */
    c.fine.on = 0;
    EXPECT(pt_str_init(&p, &s, &c) == PT_OK && p.pulse.on == 0); /* a part of fine positioning: off without it */
    EXPECT(pt_str_init(&p, &s, &base) == PT_OK && p.pulse.on == 1 && s.pulse.n_ahead == 0u);
    for (i = 0; i < PT_PULSE_MAX_AHEAD + 1u; ++i) ahead[i] = PT_R(1.0);
    memcpy(&sb, &s, sizeof s);
    EXPECT(pt_str_preview(NULL, &s, ahead, 2u) == PT_ERR_ARG && pt_str_preview(&p, NULL, ahead, 2u) == PT_ERR_ARG);
    EXPECT(pt_str_preview(&p, &s, NULL, 2u) == PT_ERR_ARG);
    EXPECT(pt_str_preview(&p, &s, ahead, PT_PULSE_MAX_AHEAD + 1u) == PT_ERR_ARG);
    ahead[3] = INF_R;
    EXPECT(pt_str_preview(&p, &s, ahead, 6u) == PT_ERR_ARG);
    EXPECT(pt_str_step_preview_n(&p, &s, PT_R(1.0), ahead, 6u, PT_R(0.0), &u) == PT_ERR_ARG);
    ahead[3] = PT_R(1.0);
    EXPECT(pt_str_step_preview_n(&p, &s, PT_R(1.0), ahead, 1u, PT_R(0.0), &u) == PT_ERR_ARG); /* < 2 + d */
    EXPECT(pt_str_step_preview_n(&p, &s, NAN_R, ahead, 6u, PT_R(0.0), &u) == PT_ERR_ARG);
    EXPECT(pt_str_step_preview_n(&p, &s, PT_R(1.0), ahead, 6u, INF_R, &u) == PT_ERR_ARG);
    EXPECT(pt_str_step_preview_n(&p, &s, PT_R(1.0), ahead, 6u, PT_R(0.0), NULL) == PT_ERR_ARG);
    EXPECT(pt_str_step_preview(&p, &s, PT_R(1.0), INF_R, PT_R(0.0), &u) == PT_ERR_ARG);
    EXPECT(SAME(s, sb)); /* every refusal above left the state as it was */
    EXPECT(pt_str_preview(&p, &s, ahead, 6u) == PT_OK && s.pulse.n_ahead == 6u);
    EXPECT(pt_str_step_preview_n(&p, &s, PT_R(1.0), ahead, 6u, PT_R(0.0), &u) == PT_OK && isfinite(u));
    EXPECT(s.k == 1u && s.pulse.n_ahead == 0u && s.pulse.n_rs == 1u); /* stepped once, the preview consumed */
    EXPECT(pt_str_gap(&s) == PT_OK && s.pulse.active == 0);
}

int main(void)
{
    printf("contract (%s build, version %d.%d.%d):\n", PT_PRECISION, PT_VERSION_MAJOR, PT_VERSION_MINOR,
           PT_VERSION_PATCH);
    test_version();
    test_names();
    test_valve_map();
    test_diophantine();
    test_rls();
    test_str();
    test_pulse();
    test_supervisor();
    printf("  %d checks, %d failed\n", g_checks, g_failures);
    return g_failures == 0 ? 0 : 1;
}
