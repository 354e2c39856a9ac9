/*
 * pt_loop_ffi.c -- the flat entry point of the C closed loop (pt_loop.h) for the Python binding
 * (pneutune.embedded.loop). Doubles, sizes and opaque pointers only, so the binding (cffi ABI mode) needs no
 * struct layout; the self-tuner's parameter and state blocks are CSelfTuningController's own (libpneutune's
 * layout: the same core files compiled with the same flags, checked through pt_ffi_loop_sizeof).
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>

#include "pt_loop.h"

size_t pt_ffi_loop_sizeof(int what);
int pt_ffi_loop_run(const double *rig_packed, size_t n_packed, const double *setting, size_t n_setting,
                    const void *str_params, void *str, double *twin, size_t n_twin, double *pp_state, size_t n_pp,
                    const double *reference_mm, const double *reference_ahead_mm, const double *noise, size_t n,
                    double *trace, size_t *done, const uint8_t *approach);

/* pt_ffi_loop_sizeof codes (pneutune/embedded/loop.py SIZEOF_*) */
enum { LFFI_STR_PARAMS = 0, LFFI_STR = 1, LFFI_NSETTING = 2, LFFI_NTWIN = 3, LFFI_NPP = 4, LFFI_NCOL = 5,
       LFFI_PP_MAX = 6 };

/* The setting vector (pneutune/embedded/loop.py SETTING, same order). */
enum {
    S_TS = 0, S_SUBSTEPS, S_P_TOP, S_ADC_BITS, S_ADC_RANGE, S_NOISE0, S_MASS = S_NOISE0 + 4, S_VALVE_P_EQ,
    S_VALVE_ROD_GAIN, S_VALVE_P_TOP, S_VALVE_U_MIN, S_VALVE_U_MAX, S_REG_V_MIN, S_REG_V_MAX, S_REG_P_MAX, S_DELAY,
    S_KIND, S_PREVIEW, S_BUMPLESS, S_KP, S_BALANCE, S_U_MIN, S_U_MAX, S_N_F, S_N_G, S_N_AO, S_ANTI_WINDUP,
    S_PP_F, S_PP_G = S_PP_F + PT_LOOP_PP_MAX, S_PP_AO = S_PP_G + PT_LOOP_PP_MAX, S_PREVIEW_FULL = S_PP_AO + PT_LOOP_PP_MAX,
    S_APPROACH_UP, S_APPROACH_DOWN, S_N
};
/* The twin's state vector: y[6], mode, diag[3], k, the last reading (8). */
enum { T_Y = 0, T_MODE = PT_RIG_NSTATE, T_DIAG, T_K = T_DIAG + PT_RIG_NDIAG, T_READING, T_N = T_READING + PT_LOOP_NREADING };
/* The pole placement's memory: e, u_a, v (PT_LOOP_PP_MAX each). */
enum { PP_N = 3 * PT_LOOP_PP_MAX };

size_t pt_ffi_loop_sizeof(int what)
{
    switch (what) {
    case LFFI_STR_PARAMS: return sizeof(pt_str_params);
    case LFFI_STR: return sizeof(pt_str);
    case LFFI_NSETTING: return (size_t)S_N;
    case LFFI_NTWIN: return (size_t)T_N;
    case LFFI_NPP: return (size_t)PP_N;
    case LFFI_NCOL: return (size_t)PT_LOOP_NCOL;
    case LFFI_PP_MAX: return (size_t)PT_LOOP_PP_MAX;
    default: return 0;
    }
}

/* A whole number in [lo, hi] held in a double, or -1. */
static long whole(double x, double lo, double hi)
{
    if (!(x >= lo && x <= hi) || x != floor(x)) return -1;
    return (long)x;
}

int pt_ffi_loop_run(const double *rig_packed, size_t n_packed, const double *setting, size_t n_setting,
                    const void *str_params, void *str, double *twin, size_t n_twin, double *pp_state, size_t n_pp,
                    const double *reference_mm, const double *reference_ahead_mm, const double *noise, size_t n,
                    double *trace, size_t *done, const uint8_t *approach)
{
    pt_loop_config c;
    pt_loop_state s;
    pt_loop_io io;
    pt_status st;
    long substeps, bits, delay, kind, preview, nf, ng, nao, mode;
    int i;
    if (done != NULL) *done = 0;
    if (rig_packed == NULL || setting == NULL || twin == NULL || pp_state == NULL) return (int)PT_ERR_ARG;
    if (n_setting != (size_t)S_N || n_twin != (size_t)T_N || n_pp != (size_t)PP_N) return (int)PT_ERR_ARG;
    substeps = whole(setting[S_SUBSTEPS], 1.0, 4294967295.0);
    bits = whole(setting[S_ADC_BITS], 1.0, 32.0);
    delay = whole(setting[S_DELAY], 0.0, 1e9);
    kind = whole(setting[S_KIND], 0.0, 2.0);
    preview = whole(setting[S_PREVIEW], 0.0, 1e9);
    nf = whole(setting[S_N_F], 0.0, (double)PT_LOOP_PP_MAX);
    ng = whole(setting[S_N_G], 0.0, (double)PT_LOOP_PP_MAX);
    nao = whole(setting[S_N_AO], 0.0, (double)PT_LOOP_PP_MAX);
    mode = whole(twin[T_MODE], -1.0, 1.0);
    if (substeps < 0 || bits < 0 || delay < 0 || kind < 0 || preview < 0 || nf < 0 || ng < 0 || nao < 0 || mode < -1)
        return (int)PT_ERR_ARG;
    if (whole(twin[T_K], 0.0, 9007199254740992.0) < 0) return (int)PT_ERR_ARG;
    if (pt_rig_params_from_packed(&c.rig, rig_packed, n_packed) != PT_OK) return (int)PT_ERR_ARG;
    c.sample_time_s = setting[S_TS];
    c.substeps = (uint32_t)substeps;
    c.p_top_kpa = setting[S_P_TOP];
    for (i = 0; i < 3; ++i)
        if (pt_rig_channel_init(&c.channel[i], i, (uint32_t)bits, setting[S_ADC_RANGE]) != PT_OK) return (int)PT_ERR_ARG;
    for (i = 0; i < 4; ++i) c.noise_sd[i] = setting[S_NOISE0 + i];
    c.mass_kg = setting[S_MASS];
    /* the valve map as pneutune.control.ValveMap computed it (its limits taken as they are, not recomputed) */
    c.valve.p_eq_kpa = setting[S_VALVE_P_EQ];
    c.valve.rod_gain = setting[S_VALVE_ROD_GAIN];
    c.valve.p_top_kpa = setting[S_VALVE_P_TOP];
    c.valve.u_min_kpa = setting[S_VALVE_U_MIN];
    c.valve.u_max_kpa = setting[S_VALVE_U_MAX];
    c.valve.regulator.v_min_v = setting[S_REG_V_MIN];
    c.valve.regulator.v_max_v = setting[S_REG_V_MAX];
    c.valve.regulator.p_max_kpa = setting[S_REG_P_MAX];
    if (!(c.valve.regulator.p_max_kpa > 0.0)) return (int)PT_ERR_ARG;
    c.delay_samples = (uint32_t)delay;
    c.kind = (pt_loop_kind)kind;
    c.preview_samples = (uint32_t)preview;
    c.bumpless_start = setting[S_BUMPLESS] != 0.0;
    c.preview_full = setting[S_PREVIEW_FULL] != 0.0; /* issue 22: the whole preview per sample */
    c.approach_friction_kpa[0] = setting[S_APPROACH_UP]; /* an approach's end (io.approach) */
    c.approach_friction_kpa[1] = setting[S_APPROACH_DOWN];
    c.kp = setting[S_KP];
    c.balance_kpa = setting[S_BALANCE];
    c.u_min_kpa = setting[S_U_MIN];
    c.u_max_kpa = setting[S_U_MAX];
    c.pp.n_f = (uint32_t)nf;
    c.pp.n_g = (uint32_t)ng;
    c.pp.n_ao = (uint32_t)nao;
    c.pp.anti_windup = setting[S_ANTI_WINDUP] != 0.0;
    for (i = 0; i < PT_LOOP_PP_MAX; ++i) {
        c.pp.f[i] = setting[S_PP_F + i];
        c.pp.g[i] = setting[S_PP_G + i];
        c.pp.ao[i] = setting[S_PP_AO + i];
    }
    for (i = 0; i < PT_RIG_NSTATE; ++i) s.twin.y[i] = twin[T_Y + i];
    s.twin.mode = (int)mode;
    for (i = 0; i < PT_RIG_NDIAG; ++i) s.twin.diag[i] = twin[T_DIAG + i];
    s.k = (uint64_t)twin[T_K];
    for (i = 0; i < PT_LOOP_NREADING; ++i) s.reading[i] = twin[T_READING + i];
    s.str_params = (const pt_str_params *)str_params;
    s.str = (pt_str *)str;
    for (i = 0; i < PT_LOOP_PP_MAX; ++i) {
        s.pp.e[i] = pp_state[i];
        s.pp.ua[i] = pp_state[PT_LOOP_PP_MAX + i];
        s.pp.v[i] = pp_state[2 * PT_LOOP_PP_MAX + i];
    }
    io.reference_mm = reference_mm;
    io.reference_ahead_mm = reference_ahead_mm;
    io.noise = noise;
    io.trace = trace;
    io.approach = approach;
    st = pt_loop_run(&c, &s, &io, n, done);
    /* the state after the samples done (all of them on PT_OK), for the next run */
    for (i = 0; i < PT_RIG_NSTATE; ++i) twin[T_Y + i] = s.twin.y[i];
    twin[T_MODE] = (double)s.twin.mode;
    for (i = 0; i < PT_RIG_NDIAG; ++i) twin[T_DIAG + i] = s.twin.diag[i];
    twin[T_K] = (double)s.k;
    for (i = 0; i < PT_LOOP_NREADING; ++i) twin[T_READING + i] = s.reading[i];
    for (i = 0; i < PT_LOOP_PP_MAX; ++i) {
        pp_state[i] = s.pp.e[i];
        pp_state[PT_LOOP_PP_MAX + i] = s.pp.ua[i];
        pp_state[2 * PT_LOOP_PP_MAX + i] = s.pp.v[i];
    }
    return (int)st;
}
