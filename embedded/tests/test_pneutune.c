/*
 * test_pneutune.c -- the C core's tests: replay of the Python reference vectors (tests/vectors/) and
 * properties that need no reference (closed forms, argument checks, no writes on error).
 *
 * Built three times by `make -C embedded check`: plain, under ASan+UBSan, and with -DPT_REAL_FLOAT.
 * Usage: test_pneutune VECTOR_DIR. Exit status 0 only when every check passes.
 */
#include "pneutune.h"
#include "vectors.h"
#include "../src/pt_config_fields.h" /* the packing of pt_str_config: the one table, generated */

#ifdef PT_REAL_FLOAT
/* The tolerance for the float build: 1e-4 relative. */
#define REL_TOL 1e-4
#define BUILD "float"
#define PT_EPS 1.1920929e-07 /* FLT_EPSILON: the ulp of pt_real at 1 */
#else
/* The tolerance for the double build: 1e-9. */
#define REL_TOL 1e-9
#define BUILD "double"
#define PT_EPS 2.220446049250313e-16 /* DBL_EPSILON */
#endif

static int g_failures = 0; /* test code may have globals; the core may not */
static const char *g_dir = "tests/vectors";

#define EXPECT(cond)                                                                                    \
    do {                                                                                                \
        if (!(cond)) {                                                                                  \
            fprintf(stderr, "  FAIL %s:%d: %s\n", __FILE__, __LINE__, #cond);                           \
            g_failures++;                                                                               \
        }                                                                                               \
    } while (0)

static void report(const char *name, const vt_stats *s)
{
    printf("  %-28s %7ld comparisons  max|C-Py| %.3e  max rel %.3e  %s\n", name, s->n, s->max_abs, s->max_rel,
           s->failed ? "FAILED" : "ok");
    if (s->failed) g_failures++;
}

/* In the float build a few vector rows sit within float rounding of a threshold (e.g. lo - 1e-9);
   their verdict legitimately differs from the double reference, so they are skipped there only. */
static int near_threshold(double x, double threshold)
{
#ifdef PT_REAL_FLOAT
    return fabs(x - threshold) <= 1e-6 * (fabs(threshold) > 1.0 ? fabs(threshold) : 1.0);
#else
    (void)x;
    (void)threshold;
    return 0;
#endif
}

/* ---------------------------------------------------------------------------------------------- */

static void test_sizes(void)
{
    printf("sizeof (%s build, pt_real = %u bytes):\n", BUILD, (unsigned)sizeof(pt_real));
    printf("  pt_regulator          %5u\n", (unsigned)sizeof(pt_regulator));
    printf("  pt_valve_params       %5u\n", (unsigned)sizeof(pt_valve_params));
    printf("  pt_transducer         %5u\n", (unsigned)sizeof(pt_transducer));
    printf("  pt_supervisor_config  %5u\n", (unsigned)sizeof(pt_supervisor_config));
    printf("  pt_supervisor         %5u\n", (unsigned)sizeof(pt_supervisor));
    printf("  pt_rls_params         %5u   (PT_RLS_MAX_N = %d)\n", (unsigned)sizeof(pt_rls_params), PT_RLS_MAX_N);
    printf("  pt_rls                %5u\n", (unsigned)sizeof(pt_rls));
    printf("  pt_str_config         %5u\n", (unsigned)sizeof(pt_str_config));
    printf("  pt_str_params         %5u\n", (unsigned)sizeof(pt_str_params));
    printf("  pt_str                %5u   (PT_W = %d; its pt_str_work scratch %u)\n", (unsigned)sizeof(pt_str), PT_W,
           (unsigned)sizeof(pt_str_work));
    /* the parts of pt_str_params / pt_str of issue 22 (embedded/README.md's "of which" rows) */
    printf("  of which pt_fine_params / pt_fine         %5u / %u\n", (unsigned)sizeof(pt_fine_params),
           (unsigned)sizeof(pt_fine));
    printf("  of which pt_observer_params / pt_observer %5u / %u\n", (unsigned)sizeof(pt_observer_params),
           (unsigned)sizeof(pt_observer));
    printf("  of which pt_pulse_params / pt_pulse       %5u / %u\n", (unsigned)sizeof(pt_pulse_params),
           (unsigned)sizeof(pt_pulse));
}

static void test_valve_map(void)
{
    vt_table t;
    vt_stats s = {0, 0, 0, 0};
    long r;
    if (!vt_load(&t, g_dir, "valve_map.csv")) {
        g_failures++;
        return;
    }
    for (r = 0; r < t.nrow; ++r) {
        pt_valve_params vm;
        pt_real v1 = 0, v2 = 0;
        double u = vt_get(&t, r, "u_prime_kpa");
        pt_status st = pt_valve_map_init(&vm, (pt_real)vt_get(&t, r, "p_eq_kpa"), (pt_real)vt_get(&t, r, "rod_gain"),
                                         (pt_real)vt_get(&t, r, "supply_kpa"), NULL);
        EXPECT(st == PT_OK);
        vt_close(&s, REL_TOL, vm.u_min_kpa, vt_get(&t, r, "u_min_kpa"), 1.0, "u_min_kpa", r);
        vt_close(&s, REL_TOL, vm.u_max_kpa, vt_get(&t, r, "u_max_kpa"), 1.0, "u_max_kpa", r);
        /* floor 1 kPa / 1 V: the size of the quantity near which these values pass zero */
        vt_close(&s, REL_TOL, pt_valve_clip(&vm, (pt_real)u), vt_get(&t, r, "u_clip_kpa"), 1.0, "u_clip_kpa", r);
        EXPECT(pt_valve_map(&vm, (pt_real)u, &v1, &v2) == PT_OK);
        vt_close(&s, REL_TOL, v1, vt_get(&t, r, "u1_v"), 1.0, "u1_v", r);
        vt_close(&s, REL_TOL, v2, vt_get(&t, r, "u2_v"), 1.0, "u2_v", r);
    }
    report("valve_map.csv", &s);
    vt_free(&t);

    /* Eqs. (1)-(2) give the asked force independently of Peq: p1 - p2/rod_gain = clip(u'). */
    {
        pt_valve_params vm;
        pt_real v1 = 0, v2 = 0;
        EXPECT(pt_valve_map_init(&vm, PT_R(202.0), PT_R(1.1), PT_R(700.0), NULL) == PT_OK);
        EXPECT(pt_valve_map(&vm, PT_R(100.0), &v1, &v2) == PT_OK);
        EXPECT(fabs(((double)v1 - 1.0) * 220.0 - ((double)v2 - 1.0) * 220.0 / 1.1 - 100.0) < 1e-3);
    }
    /* Bad arguments are values, outputs untouched. */
    {
        pt_valve_params vm;
        pt_real v1 = PT_R(-7.0), v2 = PT_R(-7.0);
        EXPECT(pt_valve_map_init(&vm, PT_R(-1.0), PT_R(1.1), PT_NO_SUPPLY, NULL) == PT_ERR_ARG);
        EXPECT(pt_valve_map_init(&vm, PT_R(900.0), PT_R(1.1), PT_NO_SUPPLY, NULL) == PT_ERR_ARG);
        EXPECT(pt_valve_map_init(&vm, PT_R(202.0), PT_R(0.0), PT_NO_SUPPLY, NULL) == PT_ERR_ARG);
        EXPECT(pt_valve_map_init(&vm, PT_R(202.0), PT_R(1.1), (pt_real)NAN, NULL) == PT_ERR_ARG);
        EXPECT(pt_valve_map_init(&vm, PT_R(202.0), PT_R(1.1), PT_NO_SUPPLY, NULL) == PT_OK);
        EXPECT(pt_valve_map(&vm, (pt_real)NAN, &v1, &v2) == PT_ERR_ARG);
        EXPECT(v1 == PT_R(-7.0) && v2 == PT_R(-7.0));
        EXPECT(pt_valve_map(NULL, PT_R(0.0), &v1, &v2) == PT_ERR_ARG);
    }
}

static void test_transducer(void)
{
    vt_table t;
    vt_stats s = {0, 0, 0, 0};
    pt_supervisor_config cfg;
    pt_valve_params vm;
    long r, mism = 0;
    if (!vt_load(&t, g_dir, "transducer.csv")) {
        g_failures++;
        return;
    }
    EXPECT(pt_valve_map_init(&vm, PT_R(202.0), PT_R(1.1), PT_R(700.0), NULL) == PT_OK);
    EXPECT(pt_supervisor_config_default(&cfg, &vm, PT_R(38.0)) == PT_OK);
    for (r = 0; r < t.nrow; ++r) {
        const pt_transducer *tr = &cfg.sensor[(int)vt_get(&t, r, "channel")];
        double v = vt_get(&t, r, "volts");
        double lo = tr->v_lo_v < tr->v_hi_v ? tr->v_lo_v : tr->v_hi_v;
        double hi = tr->v_lo_v < tr->v_hi_v ? tr->v_hi_v : tr->v_lo_v;
        int valid = pt_transducer_volts_valid(tr, (pt_real)v);
        if (!near_threshold(v, lo - tr->v_margin_v) && !near_threshold(v, hi + tr->v_margin_v) &&
            valid != (int)vt_get(&t, r, "valid")) {
            fprintf(stderr, "  MISMATCH transducer.csv row %ld: valid %d vs Python %d (%.17g V)\n", r, valid,
                    (int)vt_get(&t, r, "valid"), v);
            mism++;
        }
        if (isfinite(v))
            vt_close(&s, REL_TOL, pt_transducer_from_volts(tr, (pt_real)v), vt_get(&t, r, "value"), 1.0, "value", r);
    }
    s.failed += mism;
    report("transducer.csv", &s);
    vt_free(&t);
}

static void sup_config_from_vectors(pt_supervisor_config *cfg, pt_valve_params *vm)
{
    vt_table t;
    if (!vt_load(&t, g_dir, "supervisor_config.csv")) {
        g_failures++;
        return;
    }
    /* The vectors' setting: Peq 202 kPa, 7 bar supply (span +-404 kPa), stroke 38 mm. */
    EXPECT(pt_valve_map_init(vm, (pt_real)vt_get(&t, 0, "p_eq_kpa"), PT_R(1.1), PT_R(700.0), NULL) == PT_OK);
    EXPECT(pt_supervisor_config_default(cfg, vm, (pt_real)vt_get(&t, 0, "stroke_mm")) == PT_OK);
    /* The C defaults must be Python's SupervisorConfig(): a changed Python default fails here. */
    EXPECT(cfg->stroke_min_mm == (pt_real)vt_get(&t, 0, "stroke_min_mm"));
    EXPECT(cfg->stroke_max_mm == (pt_real)vt_get(&t, 0, "stroke_max_mm"));
    EXPECT(cfg->p_min_kpa == (pt_real)vt_get(&t, 0, "p_min_kpa"));
    EXPECT(cfg->p_max_kpa == (pt_real)vt_get(&t, 0, "p_max_kpa"));
    EXPECT(cfg->supply_check_fraction == (pt_real)vt_get(&t, 0, "supply_check_fraction"));
    EXPECT(cfg->stuck_samples == (uint32_t)vt_get(&t, 0, "stuck_samples"));
    EXPECT(cfg->watchdog_timeout_s == (pt_real)vt_get(&t, 0, "watchdog_timeout_s"));
    EXPECT(cfg->estimator_warmup_samples == (uint32_t)vt_get(&t, 0, "estimator_warmup_samples"));
    EXPECT(cfg->rod_gain == (pt_real)vt_get(&t, 0, "rod_gain"));
    EXPECT(cfg->balance_min_kpa == PT_R(-404.0) && cfg->balance_max_kpa == PT_R(404.0));
    vt_free(&t);
}

static void test_supervisor(void)
{
    pt_valve_params vm;
    pt_supervisor_config cfg;
    pt_supervisor sup;
    vt_table t;
    vt_stats s = {0, 0, 0, 0};
    long r, mism = 0;
    double case_prev = -1;
    sup_config_from_vectors(&cfg, &vm);
    if (!vt_load(&t, g_dir, "supervisor.csv")) {
        g_failures++;
        return;
    }
    for (r = 0; r < t.nrow; ++r) {
        double c = vt_get(&t, r, "case"), ts = vt_get(&t, r, "time_s");
        int kind = (int)vt_get(&t, r, "kind");
        pt_trip got = PT_TRIP_NONE;
        if (c != case_prev) {
            pt_supervisor_reset(&sup, PT_R(177.0));
            pt_supervisor_io_start(&sup, PT_R(0.0));
            case_prev = c;
        }
        if (kind == 0) {
            pt_real v[PT_N_CHANNELS];
            v[0] = (pt_real)vt_get(&t, r, "v0");
            v[1] = (pt_real)vt_get(&t, r, "v1");
            v[2] = (pt_real)vt_get(&t, r, "v2");
            v[3] = (pt_real)vt_get(&t, r, "v3");
            got = pt_supervisor_check_measurement(&cfg, &sup, v, (pt_real)vt_get(&t, r, "position_mm"),
                                                  (pt_real)vt_get(&t, r, "p1_kpa"), (pt_real)vt_get(&t, r, "p2_kpa"),
                                                  (pt_real)ts);
        } else if (kind == 1) {
            got = pt_supervisor_check_estimate(&cfg, &sup, (pt_real)vt_get(&t, r, "a1"), (pt_real)vt_get(&t, r, "b2"),
                                               (pt_real)vt_get(&t, r, "balance_kpa"), (pt_real)ts);
        } else if (kind == 2) {
            got = pt_supervisor_io_failed(&cfg, &sup, (pt_real)ts, (pt_real)ts);
        } else {
            pt_supervisor_io_ok(&sup, (pt_real)ts);
            got = sup.trip;
        }
        s.n++;
        if ((int)got != (int)vt_get(&t, r, "trip")) {
            fprintf(stderr, "  MISMATCH supervisor.csv row %ld (case %g): trip %s vs Python code %g\n", r, c,
                    pt_trip_name(got), vt_get(&t, r, "trip"));
            mism++;
        }
        vt_close(&s, REL_TOL, sup.safe_balance_kpa, vt_get(&t, r, "safe_balance_kpa"), 1.0, "safe_balance_kpa", r);
    }
    s.failed += mism;
    report("supervisor.csv", &s);
    vt_free(&t);

    /* Closed forms: the trip latches the first reason; names are Python's Trip.check strings. */
    {
        pt_real v[PT_N_CHANNELS];
        pt_supervisor_reset(&sup, PT_R(177.0));
        v[0] = PT_R(19.0) / PT_R(15.0);
        v[1] = PT_R(3.0);
        v[2] = PT_R(2.0);
        v[3] = PT_R(0.1);
        EXPECT(pt_supervisor_check_measurement(&cfg, &sup, v, PT_R(19.0), PT_R(300.0), PT_R(150.0), PT_R(0.0)) ==
               PT_TRIP_NONE);
        v[3] = (pt_real)NAN;
        EXPECT(pt_supervisor_check_measurement(&cfg, &sup, v, PT_R(19.0), PT_R(300.0), PT_R(150.0), PT_R(0.1)) ==
               PT_TRIP_SENSOR_NAN);
        EXPECT(sup.trip_channel == PT_CH_FORCE);
        v[3] = PT_R(0.1);
        EXPECT(pt_supervisor_check_measurement(&cfg, &sup, v, PT_R(50.0), PT_R(300.0), PT_R(150.0), PT_R(0.2)) ==
               PT_TRIP_SENSOR_NAN); /* latched: the later stroke violation does not replace it */
        EXPECT(strcmp(pt_trip_name(PT_TRIP_SENSOR_STUCK), "sensor-stuck") == 0);
        EXPECT(strcmp(pt_trip_name(PT_TRIP_SUPPLY), "supply") == 0);
        EXPECT(pt_supervisor_config_default(&cfg, NULL, PT_R(38.0)) == PT_ERR_ARG);
        EXPECT(pt_supervisor_config_default(&cfg, &vm, PT_R(2.0)) == PT_ERR_ARG);
    }
}

/* ---------------------------------------------------------------------------------------------- */
/* Diophantine equation (15), conditioning, Schur-Cohn-Jury                                       */
/* ---------------------------------------------------------------------------------------------- */

static void test_diophantine(void)
{
    vt_table t;
    vt_stats s = {0, 0, 0, 0};
    long r, mism = 0, skipped = 0;
    char name[32];
    if (!vt_load(&t, g_dir, "diophantine.csv")) {
        g_failures++;
        return;
    }
    for (r = 0; r < t.nrow; ++r) {
        pt_real a[PT_DIO_MAX_DEG + 1], b[PT_DIO_MAX_DEG + 1], am[PT_DIO_MAX_N], f[PT_DIO_MAX_DEG], g[PT_DIO_MAX_DEG];
        pt_real kappa = PT_R(-1.0);
        size_t na = (size_t)vt_get(&t, r, "n_a"), nb = (size_t)vt_get(&t, r, "n_b"), nam = (size_t)vt_get(&t, r, "n_am");
        int want = (int)vt_get(&t, r, "status"), got;
        double kref = vt_get(&t, r, "kappa"), maxc = vt_get(&t, r, "max_condition");
        size_t i;
        for (i = 0; i < na; ++i) {
            snprintf(name, sizeof name, "a%u", (unsigned)i);
            a[i] = (pt_real)vt_get(&t, r, name);
        }
        for (i = 0; i < nb; ++i) {
            snprintf(name, sizeof name, "b%u", (unsigned)i);
            b[i] = (pt_real)vt_get(&t, r, name);
        }
        for (i = 0; i < nam && i < PT_DIO_MAX_N; ++i) {
            snprintf(name, sizeof name, "am%u", (unsigned)i);
            am[i] = (pt_real)vt_get(&t, r, name);
        }
        got = (int)pt_diophantine_solve(a, na, b, nb, am, nam, (pt_real)maxc, f, g, &kappa);
        /* In float a near-common factor (case 4, 1e-7 apart) is not resolvable: skip its verdict. */
        if (got != want && !(near_threshold(kref, maxc) || (kref > 1e6 && want == -2))) {
            fprintf(stderr, "  MISMATCH diophantine.csv row %ld (case %g): status %d vs Python %d\n", r,
                    vt_get(&t, r, "case"), got, want);
            mism++;
        }
#ifdef PT_REAL_FLOAT
        /* A float solve is accurate to about kappa * 6e-8: F and G are compared to 1e-4 only where
           kappa <= 100; the verdicts are compared everywhere. */
        if (want == 0 && got == 0 && kref > 100.0) {
            skipped++;
            continue;
        }
#endif
        if (want == 0 && got == 0) {
            for (i = 0; i + 1 < nb; ++i) {
                snprintf(name, sizeof name, "f%u", (unsigned)i);
                vt_close(&s, REL_TOL, f[i], vt_get(&t, r, name), 1.0, name, r);
            }
            for (i = 0; i + 1 < na; ++i) {
                snprintf(name, sizeof name, "g%u", (unsigned)i);
                vt_close(&s, REL_TOL, g[i], vt_get(&t, r, name), 1.0, name, r);
            }
        }
        if ((want == 0 || want == -2) && kref < 1e6) vt_close(&s, REL_TOL, kappa, kref, 1.0, "kappa", r);
    }
    s.failed += mism;
    report("diophantine.csv", &s);
    if (skipped) printf("    (float: F, G of %ld cases with kappa > 100 not compared; their verdicts were)\n", skipped);
    vt_free(&t);

    /* The paper's numbers (eqs. 5, 6, poles 0.4 +- 0.1i): F A + G B = Am, computed here in C. */
    {
        const pt_real a[3] = {PT_R(1.0), PT_R(-1.75), PT_R(0.75)}, b[3] = {PT_R(0.0), PT_R(0.0), PT_R(0.0591)};
        pt_real am[3], f[2], g[2], res[4];
        int i, j;
        pt_poly_pole_pair(PT_R(0.4), PT_R(0.1), am);
        EXPECT(pt_diophantine_solve(a, 3, b, 3, am, 3, PT_DIO_MAX_CONDITION, f, g, NULL) == PT_OK);
        for (i = 0; i < 4; ++i) res[i] = PT_R(0.0);
        for (i = 0; i < 2; ++i)
            for (j = 0; j < 3; ++j) res[i + j] += f[i] * a[j] + g[i] * b[j];
        for (i = 0; i < 4; ++i) EXPECT(fabs((double)res[i] - (i < 3 ? (double)am[i] : 0.0)) < (REL_TOL * 100));
        EXPECT(fabs((double)f[1] - 0.95) < 1e-5); /* the controller pole at -0.95 of the notes */
    }
    /* Argument checks: outputs untouched on error. */
    {
        const pt_real a[3] = {PT_R(0.0), PT_R(-1.75), PT_R(0.75)}, b[3] = {PT_R(0.0), PT_R(0.0), PT_R(1.0)};
        const pt_real am[3] = {PT_R(1.0), PT_R(-0.8), PT_R(0.17)};
        pt_real f[2] = {PT_R(7.0), PT_R(7.0)}, g[2] = {PT_R(7.0), PT_R(7.0)};
        EXPECT(pt_diophantine_solve(a, 3, b, 3, am, 3, PT_DIO_MAX_CONDITION, f, g, NULL) == PT_ERR_ARG);
        EXPECT(pt_diophantine_solve(NULL, 3, b, 3, am, 3, PT_DIO_MAX_CONDITION, f, g, NULL) == PT_ERR_ARG);
        EXPECT(pt_diophantine_solve(am, 3, b, 3, am, 3, PT_R(0.0), f, g, NULL) == PT_ERR_ARG);
        EXPECT(f[0] == PT_R(7.0) && g[1] == PT_R(7.0));
    }

    if (!vt_load(&t, g_dir, "conditioning.csv")) {
        g_failures++;
        return;
    }
    {
        vt_stats sc = {0, 0, 0, 0};
        for (r = 0; r < t.nrow; ++r) {
            pt_real a[5], b[5];
            size_t na = (size_t)vt_get(&t, r, "n_a"), nb = (size_t)vt_get(&t, r, "n_b"), i;
            double kref = vt_get(&t, r, "kappa");
            for (i = 0; i < na; ++i) {
                snprintf(name, sizeof name, "a%u", (unsigned)i);
                a[i] = (pt_real)vt_get(&t, r, name);
            }
            for (i = 0; i < nb; ++i) {
                snprintf(name, sizeof name, "b%u", (unsigned)i);
                b[i] = (pt_real)vt_get(&t, r, name);
            }
            /* kappa amplifies rounding by itself: the float build is judged relative to kappa^2 eps. */
#ifdef PT_REAL_FLOAT
            if (kref > 1e3) continue;
#endif
            vt_close(&sc, REL_TOL, pt_sylvester_conditioning(a, na, b, nb), kref, 1.0, "kappa", r);
        }
        report("conditioning.csv", &sc);
        vt_free(&t);
    }
    if (!vt_load(&t, g_dir, "schur.csv")) {
        g_failures++;
        return;
    }
    {
        vt_stats ss = {0, 0, 0, 0};
        for (r = 0; r < t.nrow; ++r) {
            pt_real c[6];
            size_t n = (size_t)vt_get(&t, r, "n"), i;
            int want = (int)vt_get(&t, r, "stable"), got;
            for (i = 0; i < n; ++i) {
                snprintf(name, sizeof name, "c%u", (unsigned)i);
                c[i] = (pt_real)vt_get(&t, r, name);
            }
            got = pt_is_schur_stable(c, n, (pt_real)vt_get(&t, r, "radius"));
            ss.n++;
            if (got != want) {
                fprintf(stderr, "  MISMATCH schur.csv row %ld: %d vs Python %d\n", r, got, want);
                ss.failed++;
            }
        }
        report("schur.csv", &ss);
        vt_free(&t);
    }
}

/* ---------------------------------------------------------------------------------------------- */
/* RLS                                                                                            */
/* ---------------------------------------------------------------------------------------------- */

/* Column scale: the largest |value| of a column over rows [r0, r1), at least tiny. Values that pass
   near zero are judged against 1e-2 of it (float build) so that relative error is not taken of 0. */
static double col_scale(const vt_table *t, int col, long r0, long r1)
{
    double m = 1e-300;
    long r;
    for (r = r0; r < r1; ++r) {
        double v = fabs(vt_at(t, r, col));
        if (isfinite(v) && v > m) m = v;
    }
    return m;
}

#define FLOOR_FRACTION 1e-2

/* The rows of the next case of a step file (one case at a time: memory follows a case, not the file). The
   step files hold the cases in the order of their case file, each case's rows together; 0 (a failure
   counted) when the next group is not case_id's. */
static int next_case(vt_table *t, double case_id)
{
    long n = vt_next_group(t, "case");
    if (n > 0 && vt_get(t, t->row0, "case") == case_id) return 1;
    if (n >= 0)
        fprintf(stderr, "  %s: the rows after row %ld are not case %g's (%s)\n", t->path, t->row0 - 1, case_id,
                n == 0 ? "end of file" : "another case");
    g_failures++;
    return 0;
}

static void rls_compare(vt_stats *s, const vt_table *t, long r, long r0, long r1, const pt_rls_params *p,
                        const pt_rls *st)
{
    char name[32];
    pt_real th[PT_RLS_MAX_N];
    uint32_t i, j;
    pt_rls_theta(p, st, th);
    for (i = 0; i < p->n; ++i) {
        int c;
        snprintf(name, sizeof name, "thn%u", i);
        c = vt_col(t, name);
        vt_close(s, REL_TOL, st->theta[i], vt_at(t, r, c), FLOOR_FRACTION * col_scale(t, c, r0, r1), name, r);
        snprintf(name, sizeof name, "theta%u", i);
        c = vt_col(t, name);
        vt_close(s, REL_TOL, th[i], vt_at(t, r, c), FLOOR_FRACTION * col_scale(t, c, r0, r1), name, r);
        snprintf(name, sizeof name, "gainn%u", i);
        c = vt_col(t, name);
        vt_close(s, REL_TOL, st->gain[i], vt_at(t, r, c), FLOOR_FRACTION * col_scale(t, c, r0, r1), name, r);
        for (j = 0; j < p->n; ++j) {
            snprintf(name, sizeof name, "pn%u%u", i, j);
            c = vt_col(t, name);
            vt_close(s, REL_TOL, st->p[i][j], vt_at(t, r, c), FLOOR_FRACTION * col_scale(t, c, r0, r1), name, r);
        }
    }
    {
        /* e = y - yhat cancels: its rounding error is relative to the prediction it is a difference
           of, so e is judged against the scale of yhat rather than its own. */
        int c = vt_col(t, "error"), cp = vt_col(t, "prediction");
        vt_close(s, REL_TOL, st->error, vt_at(t, r, c), col_scale(t, cp, r0, r1), "error", r);
    }
}

static int rls_counters_match(const vt_table *t, long r, const pt_rls *st)
{
    return st->n_updates == (uint32_t)vt_get(t, r, "n_updates") && st->n_skipped == (uint32_t)vt_get(t, r, "n_skipped") &&
           st->n_resets == (uint32_t)vt_get(t, r, "n_resets") &&
           st->n_trace_clamps == (uint32_t)vt_get(t, r, "n_trace_clamps");
}

static void test_rls(void)
{
    vt_table cases, t;
    vt_stats s = {0, 0, 0, 0};
    long ci, r, r0, mism = 0, flips = 0;
    char name[32];
    if (!vt_load(&cases, g_dir, "rls_cases.csv") || !vt_open(&t, g_dir, "rls_updates.csv")) {
        g_failures++;
        return;
    }
    for (ci = 0; ci < cases.nrow; ++ci) {
        pt_rls_params p;
        pt_rls st;
        pt_rls_options o = pt_rls_default_options();
        pt_real th0[PT_RLS_MAX_N], lo[PT_RLS_MAX_N], hi[PT_RLS_MAX_N], cov[PT_RLS_MAX_N * PT_RLS_MAX_N];
        uint32_t n = (uint32_t)vt_get(&cases, ci, "n"), i, j;
        double case_id = vt_get(&cases, ci, "case");
        long r1;
        for (i = 0; i < n; ++i) {
            snprintf(name, sizeof name, "theta0_%u", i);
            th0[i] = (pt_real)vt_get(&cases, ci, name);
            snprintf(name, sizeof name, "lower%u", i);
            lo[i] = (pt_real)vt_get(&cases, ci, name);
            snprintf(name, sizeof name, "upper%u", i);
            hi[i] = (pt_real)vt_get(&cases, ci, name);
            for (j = 0; j < n; ++j) {
                snprintf(name, sizeof name, "cov%u%u", i, j);
                cov[i * n + j] = (pt_real)vt_get(&cases, ci, name);
            }
        }
        o.directional = (int)vt_get(&cases, ci, "directional");
        o.max_trace = (pt_real)vt_get(&cases, ci, "max_trace");
        o.dead_zone = (pt_real)vt_get(&cases, ci, "dead_zone");
        o.reset_on_indefinite = (int)vt_get(&cases, ci, "reset_on_indefinite");
        o.pd_tol = (pt_real)vt_get(&cases, ci, "pd_tol");
        if (vt_get(&cases, ci, "project") != 0.0) {
            o.lower = lo;
            o.upper = hi;
        }
        EXPECT(pt_rls_init(&p, &st, n, (pt_real)vt_get(&cases, ci, "forgetting"), th0, cov, &o) == PT_OK);
        if (!next_case(&t, case_id)) break;
        r0 = t.row0;
        r1 = t.row0 + t.nrow;
        for (r = r0; r < r1; ++r) {
            pt_real phi[PT_RLS_MAX_N];
#ifdef PT_REAL_FLOAT
            /* Float: each update starts from the reference state before it (the previous row), so the
               comparison measures one update's arithmetic, not the drift of a long float run. */
            if (r > r0) {
                for (i = 0; i < n; ++i) {
                    snprintf(name, sizeof name, "thn%u", i);
                    st.theta[i] = (pt_real)vt_get(&t, r - 1, name);
                    for (j = 0; j < n; ++j) {
                        snprintf(name, sizeof name, "pn%u%u", i, j);
                        st.p[i][j] = (pt_real)vt_get(&t, r - 1, name);
                    }
                }
                st.n_updates = (uint32_t)vt_get(&t, r - 1, "n_updates");
                st.n_skipped = (uint32_t)vt_get(&t, r - 1, "n_skipped");
                st.n_resets = (uint32_t)vt_get(&t, r - 1, "n_resets");
                st.n_trace_clamps = (uint32_t)vt_get(&t, r - 1, "n_trace_clamps");
            }
#endif
            for (i = 0; i < n; ++i) {
                snprintf(name, sizeof name, "phi%u", i);
                phi[i] = (pt_real)vt_get(&t, r, name);
            }
            EXPECT(pt_rls_update(&p, &st, phi, (pt_real)vt_get(&t, r, "target"), NULL) == PT_OK);
            if (!rls_counters_match(&t, r, &st)) {
#ifdef PT_REAL_FLOAT
                /* Case 4 drives P~ to the edge of positive definiteness on purpose (pivots ~1e-16 of the
                   trace); float cannot resolve that edge, so its reset verdict may differ there. */
                if (case_id == 4.0) {
                    flips++;
                    continue;
                }
#endif
                fprintf(stderr, "  MISMATCH rls_updates.csv row %ld (case %g): counters %u %u %u %u\n", r, case_id,
                        st.n_updates, st.n_skipped, st.n_resets, st.n_trace_clamps);
                mism++;
                continue;
            }
#ifdef PT_REAL_FLOAT
            if (case_id == 4.0) continue; /* values at the edge of positive definiteness: verdicts only */
#endif
            rls_compare(&s, &t, r, r0, r1, &p, &st);
        }
    }
    s.failed += mism;
    report("rls_updates.csv", &s);
#ifdef PT_REAL_FLOAT
    printf("    (float: the loss-of-definiteness case 4 is checked by its counters only; %ld verdicts differed)\n",
           flips);
#else
    (void)flips;
#endif
    vt_free(&cases);
    vt_free(&t);

    /* Closed forms and argument checks. */
    {
        pt_rls_params p;
        pt_rls st;
        const pt_real cov_bad[4] = {PT_R(1.0), PT_R(2.0), PT_R(2.0), PT_R(1.0)}; /* indefinite */
        const pt_real cov_asym[4] = {PT_R(1.0), PT_R(0.1), PT_R(0.0), PT_R(1.0)};
        const pt_real cov[4] = {PT_R(4.0), PT_R(0.0), PT_R(0.0), PT_R(1.0)};
        const pt_real phi[2] = {PT_R(1.0), PT_R(2.0)};
        pt_real bad_phi[2] = {PT_R(1.0), (pt_real)NAN}, th[2], e = PT_R(0.0);
        EXPECT(pt_rls_init(&p, &st, 2u, PT_R(0.98), NULL, cov_bad, NULL) == PT_ERR_ARG);
        EXPECT(pt_rls_init(&p, &st, 2u, PT_R(0.98), NULL, cov_asym, NULL) == PT_ERR_ARG);
        EXPECT(pt_rls_init(&p, &st, 2u, PT_R(0.0), NULL, cov, NULL) == PT_ERR_ARG);
        EXPECT(pt_rls_init(&p, &st, 0u, PT_R(0.98), NULL, cov, NULL) == PT_ERR_ARG);
        EXPECT(pt_rls_init(&p, &st, 2u, PT_R(1.0), NULL, cov, NULL) == PT_OK);
        EXPECT(isnan(st.error));
        EXPECT(pt_rls_update(&p, &st, bad_phi, PT_R(1.0), &e) == PT_ERR_ARG && st.n_updates == 0u);
        /* lambda = 1, P0 = diag(4, 1), one update on phi = [1, 2], y = 3: theta = P0 phi y / (1 + phi' P0 phi)
           (the Kalman-gain form of least squares with a prior at 0) = [4, 2] * 3 / 9. */
        EXPECT(pt_rls_update(&p, &st, phi, PT_R(3.0), &e) == PT_OK && e == PT_R(3.0));
        pt_rls_theta(&p, &st, th);
        EXPECT(fabs((double)th[0] - 12.0 / 9.0) < 1e-6 && fabs((double)th[1] - 6.0 / 9.0) < 1e-6);
    }
}

/* ---------------------------------------------------------------------------------------------- */
/* Self-tuning controller                                                                         */
/* ---------------------------------------------------------------------------------------------- */

/* The packing of pt_str_config in the vectors: the one table (pneutune.embedded.config_fields, generated into
   src/pt_config_fields.h): the binding's _ffi.STR_X and STR_FLAGS, their columns and the members they set. */
#define PT_X_COL(id, member, type, name) name,
#define PT_FL_COL(id, member, type, name) name,
static const char *const STR_X_COLS[] = {PT_CONFIG_X_FIELDS(PT_X_COL)};
static const char *const STR_FLAG_COLS[] = {PT_CONFIG_FLAG_FIELDS(PT_FL_COL)};
#undef PT_X_COL
#undef PT_FL_COL
#define N_STR_X ((size_t)X_N)
#define N_STR_FLAGS ((size_t)FL_N)

/* Pointers to the config's fields, in the order of STR_X_COLS / STR_FLAG_COLS; the one unsigned flag
   (delay_samples) is NULL in fl and given as *delay; fine positioning's whole numbers in x (uint32_t, issue 22)
   are NULL in x and read by str_config_counts. */
#define PT_FLAG_PTR_int(m) &(m)
#define PT_FLAG_PTR_uint32_t(m) NULL
#define PT_X_PTR_pt_real(m) &(m)
#define PT_X_PTR_uint32_t(m) NULL
static void str_config_fields(pt_str_config *c, pt_real *x[N_STR_X], int *fl[N_STR_FLAGS], uint32_t **delay)
{
#define PT_X_PTR(id, member, type, name) x[X_##id] = PT_X_PTR_##type(c->member);
#define PT_FL_PTR(id, member, type, name) fl[FL_##id] = PT_FLAG_PTR_##type(c->member);
    PT_CONFIG_X_FIELDS(PT_X_PTR)
    PT_CONFIG_FLAG_FIELDS(PT_FL_PTR)
#undef PT_X_PTR
#undef PT_FL_PTR
    *delay = &c->delay_samples;
}

static void str_config_from_row(pt_str_config *c, const vt_table *t, long r)
{
    char name[32];
    pt_real *x[N_STR_X];
    int *fl[N_STR_FLAGS];
    uint32_t *delay, i, j;
    pt_str_default_config(c, (pt_real)vt_get(t, r, "u_min_kpa"), (pt_real)vt_get(t, r, "u_max_kpa"));
    str_config_fields(c, x, fl, &delay);
    c->n_am = (uint32_t)vt_get(t, r, "n_am");
    c->n_ao = (uint32_t)vt_get(t, r, "n_ao");
    for (i = 0; i < PT_W; ++i) {
        snprintf(name, sizeof name, "am%u", i);
        c->am[i] = (pt_real)vt_get(t, r, name);
        snprintf(name, sizeof name, "ao%u", i);
        c->ao[i] = (pt_real)vt_get(t, r, name);
    }
    for (i = 0; i < N_STR_X; ++i)
        if (x[i] != NULL) *x[i] = (pt_real)vt_get(t, r, STR_X_COLS[i]);
    /* issue 22: fine positioning's counts (uint32_t) */
#define PT_X_COUNT_pt_real(m, col)
#define PT_X_COUNT_uint32_t(m, col) m = (uint32_t)vt_get(t, r, col);
#define PT_X_COUNT(id, member, type, name) PT_X_COUNT_##type(c->member, name)
    PT_CONFIG_X_FIELDS(PT_X_COUNT)
#undef PT_X_COUNT
    for (i = 0; i < N_STR_FLAGS; ++i) {
        if (fl[i] != NULL)
            *fl[i] = (int)vt_get(t, r, STR_FLAG_COLS[i]);
        else
            *delay = (uint32_t)vt_get(t, r, STR_FLAG_COLS[i]);
    }
    for (i = 0; i < 3u; ++i)
        for (j = 0; j < 3u; ++j) {
            snprintf(name, sizeof name, "cov%u%u", i, j);
            c->covariance0[i][j] = (pt_real)vt_get(t, r, name);
        }
}

/* pt_str_default_config / pt_str_paper_config / pt_str_seal_config against SelfTuningConfig() /
   SelfTuningConfig(**PAPER_SETTINGS) / SelfTuningConfig(**SEAL_SETTINGS):
   every packed field, exactly in double (to float rounding in float). */
static void test_str_defaults(void)
{
    vt_table t;
    long r, bad = 0;
    if (!vt_load(&t, g_dir, "str_defaults.csv")) {
        g_failures++;
        return;
    }
    for (r = 0; r < t.nrow; ++r) {
        pt_str_config c, want;
        pt_real *x[N_STR_X], *xw[N_STR_X];
        int *fl[N_STR_FLAGS], *flw[N_STR_FLAGS];
        uint32_t *delay, *delayw;
        size_t i, j;
        int which = (int)vt_get(&t, r, "which");
        pt_real lo = (pt_real)vt_get(&t, r, "u_min_kpa"), hi = (pt_real)vt_get(&t, r, "u_max_kpa");
        if (which == 0)
            pt_str_default_config(&c, lo, hi);
        else if (which == 1)
            pt_str_paper_config(&c, lo, hi);
        else
            pt_str_seal_config(&c, lo, hi); /* issue 22: SelfTuningConfig(**SEAL_SETTINGS) */
        /* max_trace: SelfTuningConfig resolves None to 3, the C default is PT_RLS_TRACE_N (= n = 3) */
        if (c.max_trace == PT_RLS_TRACE_N) c.max_trace = PT_R(3.0);
        str_config_from_row(&want, &t, r);
        str_config_fields(&c, x, fl, &delay);
        str_config_fields(&want, xw, flw, &delayw);
#ifdef PT_REAL_FLOAT
#define SAME(a, b) (fabs((double)(a) - (double)(b)) <= 1.2e-7 * fabs((double)(b)))
#else
#define SAME(a, b) ((a) == (b))
#endif
        for (i = 0; i < N_STR_X; ++i)
            if (x[i] != NULL && !SAME(*x[i], *xw[i])) {
                fprintf(stderr, "  MISMATCH str_defaults.csv row %ld: %s = %.17g, Python %.17g\n", r, STR_X_COLS[i],
                        (double)*x[i], (double)*xw[i]);
                bad++;
            }
        for (i = 0; i < N_STR_FLAGS; ++i)
            if (fl[i] != NULL ? *fl[i] != *flw[i] : *delay != *delayw) {
                fprintf(stderr, "  MISMATCH str_defaults.csv row %ld: %s\n", r, STR_FLAG_COLS[i]);
                bad++;
            }
        /* issue 22: fine positioning's counts, exactly */
#define PT_X_SAME_pt_real(m, col)
#define PT_X_SAME_uint32_t(m, col)                                                                             \
    if (c.m != want.m) {                                                                                        \
        fprintf(stderr, "  MISMATCH str_defaults.csv row %ld: %s = %u, Python %u\n", r, col, (unsigned)c.m,      \
                (unsigned)want.m);                                                                              \
        bad++;                                                                                                  \
    }
#define PT_X_SAME(id, member, type, name) PT_X_SAME_##type(member, name)
        PT_CONFIG_X_FIELDS(PT_X_SAME)
#undef PT_X_SAME
        if (c.n_am != want.n_am || c.n_ao != want.n_ao) bad++;
        for (i = 0; i < PT_W; ++i)
            if ((i < c.n_am && !SAME(c.am[i], want.am[i])) || (i < c.n_ao && !SAME(c.ao[i], want.ao[i]))) {
                fprintf(stderr, "  MISMATCH str_defaults.csv row %ld: am/ao[%u]\n", r, (unsigned)i);
                bad++;
            }
        for (i = 0; i < 3; ++i)
            for (j = 0; j < 3; ++j)
                if (!SAME(c.covariance0[i][j], want.covariance0[i][j])) bad++;
#undef SAME
    }
    printf("  %-28s %7ld configurations %s\n", "str_defaults.csv", t.nrow, bad ? "FAILED" : "ok");
    if (bad) g_failures++;
    vt_free(&t);
}

/* Column names of the history rows (gen_vectors.HH_NAMES) and pointers to pt_str's rows, same order. */
static const char *const HH_COLS[] = {"hy", "hr", "hua", "hv", "hup", "hj"};
#define N_HH 6
static void str_hist_rows(pt_str *s, pt_real *rows[N_HH])
{
    rows[0] = s->y_mm;
    rows[1] = s->r_mm;
    rows[2] = s->ua_kpa;
    rows[3] = s->v_kpa;
    rows[4] = s->up_kpa;
    rows[5] = s->j_mm;
}

#ifdef PT_REAL_FLOAT
/* Load the reference state of row r into *s (float build: one step from the reference's state). */
static void str_inject(pt_str *s, const vt_table *t, long r)
{
    char name[32];
    pt_real *rows[N_HH];
    uint32_t i, j, h;
    str_hist_rows(s, rows);
    for (i = 0; i < 3u; ++i) {
        snprintf(name, sizeof name, "thn%u", i);
        s->rls.theta[i] = (pt_real)vt_get(t, r, name);
        snprintf(name, sizeof name, "gainn%u", i);
        s->rls.gain[i] = (pt_real)vt_get(t, r, name);
        for (j = 0; j < 3u; ++j) {
            snprintf(name, sizeof name, "pn%u%u", i, j);
            s->rls.p[i][j] = (pt_real)vt_get(t, r, name);
        }
    }
    for (i = 0; i < PT_W; ++i) {
        snprintf(name, sizeof name, "f%u", i);
        s->f[i] = (pt_real)vt_get(t, r, name);
        snprintf(name, sizeof name, "g%u", i);
        s->g[i] = (pt_real)vt_get(t, r, name);
        snprintf(name, sizeof name, "fc%u", i);
        s->fc[i] = (pt_real)vt_get(t, r, name);
        snprintf(name, sizeof name, "gc%u", i);
        s->gc[i] = (pt_real)vt_get(t, r, name);
        for (h = 0; h < N_HH; ++h) {
            snprintf(name, sizeof name, "%s%u", HH_COLS[h], i);
            rows[h][i] = (pt_real)vt_get(t, r, name);
        }
    }
    s->rls.n_updates = (uint32_t)vt_get(t, r, "n_updates");
    s->rls.n_skipped = (uint32_t)vt_get(t, r, "n_skipped");
    s->rls.n_resets = (uint32_t)vt_get(t, r, "n_resets");
    s->rls.n_trace_clamps = (uint32_t)vt_get(t, r, "n_trace_clamps");
    s->k = (uint32_t)vt_get(t, r, "k");
    s->window = (uint32_t)vt_get(t, r, "window");
    s->gated = (uint32_t)vt_get(t, r, "gated");
    s->dy_prev_mm = (pt_real)vt_get(t, r, "dy_prev");
    s->v0_kpa = (pt_real)vt_get(t, r, "v0");
    s->b2_design = (pt_real)vt_get(t, r, "b2_design");
    s->q_mm = (pt_real)vt_get(t, r, "q");
    s->q_prev_mm = (pt_real)vt_get(t, r, "q_prev");
    s->target_prev_mm = (pt_real)vt_get(t, r, "target_prev");
    s->travel_mm = (pt_real)vt_get(t, r, "travel");
    s->gap_mm = (pt_real)vt_get(t, r, "slew_gap");
    s->jump_mm = (pt_real)vt_get(t, r, "jump");
    s->previewed = (int)vt_get(t, r, "previewed");
    s->friction.direction = (pt_real)vt_get(t, r, "fr_dir");
    s->friction.c_up = (pt_real)vt_get(t, r, "fr_cu");
    s->friction.c_down = (pt_real)vt_get(t, r, "fr_cd");
    s->friction.comp = (pt_real)vt_get(t, r, "fr_comp");
    s->friction.extra = (pt_real)vt_get(t, r, "fr_extra");
    s->friction.target_prev_mm = (pt_real)vt_get(t, r, "fr_tprev");
    s->cautious = (int)vt_get(t, r, "cautious");
    s->balance_kpa = (pt_real)vt_get(t, r, "balance_kpa");
    s->kappa = (pt_real)vt_get(t, r, "kappa");
    s->design_ok = (int)vt_get(t, r, "design_ok");
    s->accepted = (uint32_t)vt_get(t, r, "accepted");
    s->rejected = (uint32_t)vt_get(t, r, "rejected");
    s->reason = (pt_str_reason)(int)vt_get(t, r, "reason");
    s->last_rejected_k = (int64_t)vt_get(t, r, "last_reject_k");
}
#endif

/*
 * Scales of the sums the STR step forms, for the float build's floors (a cancelling sum is judged against
 * the magnitudes of its terms, as e is against the prediction). From the reference rows: rp is the row
 * whose state the step started from, r the row after it.
 *  - the law: v = sum ao t0 r - G y + (Ao - F) u_a - (Ao - 1) v: sum of |terms| with the design of row r
 *    (the one the law used), its r, y histories and the u_a, v histories before the shift (row r's [1..]);
 *  - the RLS gain K~_i = (P~ phi~)_i / (lambda + phi~' P~ phi~): sum_j |P~_ij phi~_j| / (lambda + r),
 *    with P~ and phi = [y'(t-1), u'(t-2-d), 1] of row rp.
 */
static double str_law_scale(const vt_table *t, long r, const pt_str_params *p)
{
    char name[32];
    double sum = fabs(vt_get(t, r, "balance_kpa")), gsum = 0.0, aosum = 0.0, t0;
    uint32_t i;
    for (i = 0; i < PT_W; ++i) {
        snprintf(name, sizeof name, "g%u", i);
        gsum += vt_get(t, r, name);
        aosum += (double)p->ao[i];
    }
    t0 = gsum / aosum;
    for (i = 0; i < PT_W; ++i) {
        double g, f, hy, hr, hua, hv, ao = (double)p->ao[i];
        snprintf(name, sizeof name, "g%u", i);
        g = vt_get(t, r, name);
        snprintf(name, sizeof name, "f%u", i);
        f = vt_get(t, r, name);
        snprintf(name, sizeof name, "hy%u", i);
        hy = vt_get(t, r, name);
        snprintf(name, sizeof name, "hr%u", i);
        hr = vt_get(t, r, name);
        if (p->preview) {
            snprintf(name, sizeof name, "t%u", i);
            sum += fabs(vt_get(t, r, name) * hr) + fabs(g * hy); /* T = Am / b2 */
        } else {
            sum += (p->setpoint_filter ? fabs(ao * t0 * hr) : fabs(g * hr)) + fabs(g * hy);
        }
        if (i >= 1u) {
            snprintf(name, sizeof name, "hua%u", i);
            hua = vt_get(t, r, name);
            snprintf(name, sizeof name, "hv%u", i);
            hv = vt_get(t, r, name);
            sum += p->anti_windup ? fabs((ao - f) * hua) + fabs(ao * hv) : fabs(f * hv);
        }
    }
    return sum;
}

static double str_gain_scale(const vt_table *t, long rp, const pt_str_params *p, uint32_t i)
{
    char name[32];
    double phi[3], pv = 0.0, quad = 0.0;
    uint32_t a, b;
    snprintf(name, sizeof name, "hup%u", 1u + p->delay);
    phi[0] = (double)p->rls.s[0] * vt_get(t, rp, "dy_prev");
    phi[1] = (double)p->rls.s[1] * vt_get(t, rp, name);
    phi[2] = (double)p->rls.s[2];
    for (a = 0; a < 3u; ++a)
        for (b = 0; b < 3u; ++b) {
            double pab;
            snprintf(name, sizeof name, "pn%u%u", a, b);
            pab = vt_get(t, rp, name);
            quad += phi[a] * pab * phi[b];
            if (a == i) pv += fabs(pab * phi[b]);
        }
    return pv / ((double)p->rls.lambda + fabs(quad));
}

/* Compare the continuous part of the state after row r's step (u only when the row stepped). */
static void str_compare(vt_stats *s, const vt_table *t, long r, long r0, long r1, const pt_str_params *p,
                        pt_str *st, pt_real u)
{
    static const char *const scalars[] = {"u_kpa", "a1", "b2", "balance_kpa", "kappa", "dy_prev", "v0", "error"};
    static const char *const polys[] = {"f", "g", "fc", "gc", "t"};
    pt_real a1, b2, bal, tp[PT_W], *rows[5 + N_HH], *hh[N_HH], val[8];
    char name[32];
    size_t i, j;
    pt_str_estimate(p, st, &a1, &b2, &bal);
    pt_str_t_poly(p, st, tp);
    str_hist_rows(st, hh);
    rows[0] = st->f;
    rows[1] = st->g;
    rows[2] = st->fc;
    rows[3] = st->gc;
    rows[4] = tp;
    for (i = 0; i < N_HH; ++i) rows[5 + i] = hh[i];
    val[0] = u;
    val[1] = a1;
    val[2] = b2;
    val[3] = bal;
    val[4] = st->kappa;
    val[5] = st->dy_prev_mm;
    val[6] = st->v0_kpa;
    val[7] = st->rls.error;
    const double law = str_law_scale(t, r, p);
    double tscale = 0.0, aosum = 0.0;
    for (i = 0; i < PT_W; ++i) {
        snprintf(name, sizeof name, "g%u", (unsigned)i);
        tscale += fabs(vt_get(t, r, name));
        aosum += (double)p->ao[i];
    }
    tscale /= aosum;
    for (i = (vt_get(t, r, "gap") != 0.0) ? 1u : 0u; i < sizeof scalars / sizeof scalars[0]; ++i) {
        int c = vt_col(t, scalars[i]);
        /* e = y' - yhat cancels: judged against the scale of the prediction (see rls_compare); u and v
           against the terms of the law they sum. */
        double floor = (i == 7) ? col_scale(t, vt_col(t, "prediction"), r0, r1)
                                : FLOOR_FRACTION * col_scale(t, c, r0, r1);
        if (i == 0 || i == 6) floor = law > floor ? law : floor;
        /* y' = y(t) - y(t-1) of positions rounded to pt_real: its error is a few ulp of y, not of y' */
        if (i == 5) {
            double yq = 4.0 * (double)PT_EPS * fabs(vt_get(t, r, "y_mm")) / REL_TOL; /* tol = rel x floor */
            floor = yq > floor ? yq : floor;
        }
        vt_close(s, REL_TOL, val[i], vt_at(t, r, c), floor, scalars[i], r);
    }
    for (i = 0; i < 5u + N_HH; ++i)
        for (j = 0; j < PT_W; ++j) {
            int c;
            double floor;
            snprintf(name, sizeof name, "%s%u", i < 5u ? polys[i] : HH_COLS[i - 5u], (unsigned)j);
            c = vt_col(t, name);
            floor = FLOOR_FRACTION * col_scale(t, c, r0, r1);
            /* the newest entries of u_a, v, u' are this step's law output */
            if (i >= 7u && j == 0 && law > floor) floor = law;
            /* T = Ao G(1) / Ao(1): G(1) cancels, so t_j is judged against |Ao_j| sum |G_i| / Ao(1) */
            if (i == 4u && p->setpoint_filter && tscale * fabs((double)p->ao[j]) > floor)
                floor = tscale * fabs((double)p->ao[j]);
            vt_close(s, REL_TOL, rows[i][j], vt_at(t, r, c), floor, name, r);
        }
    {   /* issue 22: the friction compensation's state (levels in kPa, judged against the law's terms) */
        static const char *const fr_cols[] = {"fr_dir", "fr_cu", "fr_cd", "fr_comp", "fr_extra"};
        const pt_real fr_val[] = {st->friction.direction, st->friction.c_up, st->friction.c_down, st->friction.comp,
                                  st->friction.extra};
        for (i = 0; i < sizeof fr_cols / sizeof fr_cols[0]; ++i) {
            int c = vt_col(t, fr_cols[i]);
            double floor = FLOOR_FRACTION * col_scale(t, c, r0, r1);
            if (i > 0 && law > floor) floor = law;
            vt_close(s, REL_TOL, fr_val[i], vt_at(t, r, c), floor, fr_cols[i], r);
        }
    }
    for (i = 0; i < 3u; ++i) {
        int c;
        snprintf(name, sizeof name, "thn%u", (unsigned)i);
        c = vt_col(t, name);
        vt_close(s, REL_TOL, st->rls.theta[i], vt_at(t, r, c), FLOOR_FRACTION * col_scale(t, c, r0, r1), name, r);
        snprintf(name, sizeof name, "gainn%u", (unsigned)i);
        c = vt_col(t, name);
        {
            double floor = FLOOR_FRACTION * col_scale(t, c, r0, r1);
            double gs = (r > r0) ? str_gain_scale(t, r - 1, p, (uint32_t)i) : 0.0;
            vt_close(s, REL_TOL, st->rls.gain[i], vt_at(t, r, c), gs > floor ? gs : floor, name, r);
        }
        for (j = 0; j < 3u; ++j) {
            char dii[8], djj[8];
            double floor, cs;
            snprintf(name, sizeof name, "pn%u%u", (unsigned)i, (unsigned)j);
            snprintf(dii, sizeof dii, "pn%u%u", (unsigned)i, (unsigned)i);
            snprintf(djj, sizeof djj, "pn%u%u", (unsigned)j, (unsigned)j);
            c = vt_col(t, name);
            floor = FLOOR_FRACTION * col_scale(t, c, r0, r1);
            /* An off-diagonal covariance entry is bounded by sqrt(Pii Pjj) (Cauchy-Schwarz) and the update's
               rounding is of that size: an entry far below it (a near-cancellation) is judged against it. */
            cs = sqrt(fabs(vt_get(t, r, dii)) * fabs(vt_get(t, r, djj)));
            if (cs > floor) floor = cs;
            vt_close(s, REL_TOL, st->rls.p[i][j], vt_at(t, r, c), floor, name, r);
        }
    }
}

static int str_discrete_match(const vt_table *t, long r, const pt_str *st)
{
    return st->design_ok == (int)vt_get(t, r, "design_ok") && st->accepted == (uint32_t)vt_get(t, r, "accepted") &&
           st->rejected == (uint32_t)vt_get(t, r, "rejected") && (int)st->reason == (int)vt_get(t, r, "reason") &&
           st->last_rejected_k == (int64_t)vt_get(t, r, "last_reject_k") && st->k == (uint32_t)vt_get(t, r, "k") &&
           st->window == (uint32_t)vt_get(t, r, "window") && st->gated == (uint32_t)vt_get(t, r, "gated") &&
           st->rls.n_updates == (uint32_t)vt_get(t, r, "n_updates") &&
           st->rls.n_skipped == (uint32_t)vt_get(t, r, "n_skipped") &&
           st->rls.n_resets == (uint32_t)vt_get(t, r, "n_resets") &&
           st->rls.n_trace_clamps == (uint32_t)vt_get(t, r, "n_trace_clamps");
}

static void test_str(void)
{
    vt_table cases, t;
    vt_stats s = {0, 0, 0, 0};
    long ci, r, r0, mism = 0, flips = 0, gaps = 0;
    if (!vt_load(&cases, g_dir, "str_cases.csv") || !vt_open(&t, g_dir, "str_steps.csv")) {
        g_failures++;
        return;
    }
    for (ci = 0; ci < cases.nrow; ++ci) {
        pt_str_config cfg;
        pt_str_params p;
        pt_str st;
        double case_id = vt_get(&cases, ci, "case");
        long r1;
        str_config_from_row(&cfg, &cases, ci);
        EXPECT(pt_str_init(&p, &st, &cfg) == PT_OK);
        if (!isnan(vt_get(&cases, ci, "start_y_mm"))) /* issue 21: the bumpless start from the first reading */
            EXPECT(pt_str_start(&p, &st, (pt_real)vt_get(&cases, ci, "start_y_mm"),
                                (pt_real)vt_get(&cases, ci, "start_balance_kpa")) == PT_OK);
        if (!next_case(&t, case_id)) break;
        r0 = t.row0;
        r1 = t.row0 + t.nrow;
        for (r = r0; r < r1; ++r) {
            pt_real u = PT_R(0.0);
#ifdef PT_REAL_FLOAT
            if (r > r0) str_inject(&st, &t, r - 1);
#endif
            if (vt_get(&t, r, "gap") != 0.0) {
                pt_str_gap(&st); /* a sample without a measurement: no step */
                gaps++;
            } else {
                EXPECT(pt_str_step_preview(&p, &st, (pt_real)vt_get(&t, r, "r_mm"), (pt_real)vt_get(&t, r, "ra_mm"),
                                           (pt_real)vt_get(&t, r, "y_mm"), &u) == PT_OK);
            }
            if (!str_discrete_match(&t, r, &st)) {
#ifdef PT_REAL_FLOAT
                /* A design verdict may flip in float only where the reference sits at a guard's threshold
                   (kappa at max_condition, a root of F' at the radius, a robust-band root at |z| = 1). */
                if (vt_get(&t, r, "guard_margin") < 1e-4) {
                    flips++;
                    continue;
                }
#endif
                fprintf(stderr,
                        "  MISMATCH str_steps.csv row %ld (case %g): design_ok %d acc %u rej %u reason %d k %u "
                        "window %u last_rej %ld vs Python %g %g %g %g %g %g %g\n",
                        r, case_id, st.design_ok, st.accepted, st.rejected, (int)st.reason, st.k, st.window,
                        (long)st.last_rejected_k, vt_get(&t, r, "design_ok"), vt_get(&t, r, "accepted"),
                        vt_get(&t, r, "rejected"), vt_get(&t, r, "reason"), vt_get(&t, r, "k"),
                        vt_get(&t, r, "window"), vt_get(&t, r, "last_reject_k"));
                mism++;
                if (mism > 5) break;
                continue;
            }
            str_compare(&s, &t, r, r0, r1, &p, &st, u);
        }
    }
    s.failed += mism;
    report("str_steps.csv", &s);
    printf("    (%ld cases, %ld samples of them gaps (pt_str_gap))\n", cases.nrow, gaps);
    if (flips) printf("    (float: %ld steps at a guard's threshold flipped their verdict)\n", flips);
    vt_free(&cases);
    vt_free(&t);
    test_str_defaults();

    /* Argument checks, untouched outputs on error, and the paper's initial design. */
    {
        pt_str_config cfg;
        pt_str_params p, p_before;
        pt_str st, st_before;
        pt_real u = PT_R(-7.0), a1, b2, bal, tp[PT_W];
        uint32_t i;
        pt_str_paper_config(&cfg, PT_R(-404.0), PT_R(404.0));
        EXPECT(pt_str_init(&p, &st, &cfg) == PT_OK);
        pt_str_estimate(&p, &st, &a1, &b2, &bal);
        EXPECT(a1 == PT_R(-0.5) && b2 == PT_R(0.03) && bal == PT_R(0.0));
        /* f0 = x0 / sa is 1 to rounding (Python: 1.0000000000000002), not exactly 1 */
        EXPECT(fabs((double)st.f[0] - 1.0) < 1e-6 && st.design_ok == 1 && isnan(st.kappa));
        EXPECT(p.n_f == 2u && p.n_g == 2u && st.last_rejected_k == -1);
        pt_str_t_poly(&p, &st, tp); /* error feedback: T = G */
        for (i = 0; i < PT_W; ++i) EXPECT(tp[i] == st.g[i]);
        /* a non-finite input: PT_ERR_ARG, neither the state nor *u_prime_kpa touched */
        EXPECT(pt_str_step(&p, &st, PT_R(10.0), PT_R(0.0), &u) == PT_OK && st.k == 1u);
        memcpy(&st_before, &st, sizeof st);
        u = PT_R(-7.0);
        EXPECT(pt_str_step(&p, &st, (pt_real)NAN, PT_R(0.0), &u) == PT_ERR_ARG && u == PT_R(-7.0));
        EXPECT(pt_str_step(&p, &st, PT_R(0.0), (pt_real)INFINITY, &u) == PT_ERR_ARG && u == PT_R(-7.0));
        EXPECT(memcmp(&st_before, &st, sizeof st) == 0);
        EXPECT(pt_str_step(NULL, &st, PT_R(0.0), PT_R(0.0), &u) == PT_ERR_ARG);
        EXPECT(pt_str_step(&p, &st, PT_R(0.0), PT_R(0.0), NULL) == PT_ERR_ARG);
        pt_str_reset(&p, &st);
        EXPECT(st.k == 0u && st.y_mm[0] == PT_R(0.0) && st.up_kpa[PT_W - 1] == PT_R(0.0));
        /* the first step starts at rest: both histories hold y, so the law sees a step from y to r */
        EXPECT(pt_str_step(&p, &st, PT_R(12.0), PT_R(10.0), &u) == PT_OK && st.r_mm[0] == PT_R(12.0) &&
               st.r_mm[1] == PT_R(10.0) && st.y_mm[PT_W - 1] == PT_R(10.0));

        /* bad configurations: the status, and *p, *s untouched */
        memset(&p, 0xA5, sizeof p);
        memset(&st, 0x5A, sizeof st);
        memcpy(&p_before, &p, sizeof p);
        memcpy(&st_before, &st, sizeof st);
        cfg.b2_0 = PT_R(0.0);
        EXPECT(pt_str_init(&p, &st, &cfg) == PT_ERR_ARG);
        pt_str_paper_config(&cfg, PT_R(-404.0), PT_R(404.0));
        cfg.n_am = 5u; /* more poles than the paper's model (n = 4) allows */
        cfg.am[3] = cfg.am[4] = PT_R(0.0);
        EXPECT(pt_str_init(&p, &st, &cfg) == PT_ERR_DEGREE);
        pt_str_paper_config(&cfg, PT_R(-404.0), PT_R(404.0));
        cfg.a1_0 = PT_R(-0.95); /* F's root at a1 - 0.2 = -1.15: the initial design is rejected */
        EXPECT(pt_str_init(&p, &st, &cfg) == PT_ERR_DESIGN);
        pt_str_paper_config(&cfg, PT_R(404.0), PT_R(-404.0));
        EXPECT(pt_str_init(&p, &st, &cfg) == PT_ERR_ARG);
        pt_str_default_config(&cfg, PT_R(-404.0), PT_R(404.0));
        cfg.delay_samples = (uint32_t)PT_MAX_DELAY + 1u;
        EXPECT(pt_str_init(&p, &st, &cfg) == PT_ERR_ARG);
        pt_str_default_config(&cfg, PT_R(-404.0), PT_R(404.0));
        cfg.robust_band_lo = PT_R(1.2); /* lo must be <= 1 */
        cfg.robust_band_hi = PT_R(2.0);
        EXPECT(pt_str_init(&p, &st, &cfg) == PT_ERR_ARG);
        cfg.robust_band_lo = PT_R(0.3); /* the initial design fails the band (Python: the same ValueError) */
        cfg.robust_band_hi = PT_R(3.0);
        EXPECT(pt_str_init(&p, &st, &cfg) == PT_ERR_DESIGN);
        pt_str_default_config(&cfg, PT_R(-404.0), PT_R(404.0));
        cfg.integral = 0; /* n = 4: the default's four poles are one too many */
        EXPECT(pt_str_init(&p, &st, &cfg) == PT_ERR_DEGREE);
        pt_str_default_config(&cfg, PT_R(-404.0), PT_R(404.0));
        cfg.n_ao = cfg.n_am; /* Ao cannot be all of Am */
        EXPECT(pt_str_init(&p, &st, &cfg) == PT_ERR_ARG);
        EXPECT(pt_str_init(NULL, &st, &cfg) == PT_ERR_ARG);
        EXPECT(memcmp(&p_before, &p, sizeof p) == 0 && memcmp(&st_before, &st, sizeof st) == 0);

        /* the default structure: integral action, setpoint filter, T(1) = G(1), the largest system */
        pt_str_default_config(&cfg, PT_R(-404.0), PT_R(404.0));
        EXPECT(pt_str_init(&p, &st, &cfg) == PT_OK && p.n_f == 3u && p.n_g == 3u);
        EXPECT(fabs((double)(st.f[0] + st.f[1] + st.f[2])) < 1e-5); /* F(1) = 0: the integrator */
        pt_str_t_poly(&p, &st, tp); /* T = Am / b2 with the preview (issue 21): T(1) = Am(1) / b2 = G(1) too */
        {
            double tsum = 0.0, gsum = 0.0;
            for (i = 0; i < PT_W; ++i) {
                tsum += (double)tp[i];
                gsum += (double)st.g[i];
            }
            EXPECT(fabs(tsum - gsum) < 1e-4 * fabs(gsum));
        }
        cfg.delay_samples = (uint32_t)PT_MAX_DELAY;
        cfg.nyquist_zero = 1;
        EXPECT(pt_str_init(&p, &st, &cfg) == PT_OK && p.n_f == 6u && p.n_g == 4u);
        EXPECT(strcmp(pt_str_reason_name(PT_STR_FRAGILE), "closed loop unstable for b2 within the robust band") == 0);
    }
}


int main(int argc, char **argv)
{
    if (argc > 1) g_dir = argv[1];
    printf("pneutune C core tests (%s build, tolerance %.0e relative)\n", BUILD, REL_TOL);
    test_sizes();
    test_valve_map();
    test_transducer();
    test_supervisor();
    test_diophantine();
    test_rls();
    test_str();
    if (g_failures) {
        printf("FAILED: %d check(s)\n", g_failures);
        return 1;
    }
    printf("all checks passed\n");
    return 0;
}
