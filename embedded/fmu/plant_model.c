/*
 * plant_model.c -- the pneutune twin (pt_rig.h) as an FMU model: inputs the two regulator voltages,
 * outputs the sensor readings (the DAQ chain of pneutune.rig.Rig: noise, saturation, 16-bit ADC) and the
 * truth. One communication step holds the voltages (zero-order hold) and integrates with the RK4
 * sub-steps of RigParams.substeps per sample_time.
 *
 * Sensor noise: Gaussian draws from splitmix64 + Box-Muller seeded by noise_seed (not numpy's stream:
 * set `noise` false -- as `pneutune simulate --noise off` -- to compare with a Python run bit for bit, or
 * use the Python Rig for its stream).
 *
 * Each refused parameter is named with its value: the single-field ranges are the declared min/max
 * that the wrapper checks at the setter; the checks across fields are here.
 */
#include <stdio.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "fmu_model.h"
#include "pt_rig.h"

typedef struct plant {
    pt_rig_params p;
    pt_rig_state s;
    pt_rig_work w;
    pt_rig_channel ch[3];
    double p_top_kpa;
    uint64_t rng;
    int have_spare;
    double spare;
    double noise_on;  /* 1: the noise parameters' noise, 0: none (parameter noise) */
    char msg[200];    /* a refused parameter, named with its value */
} plant;

size_t model_size(void) { return sizeof(plant); }

/* splitmix64 (Steele, Lea & Flood 2014) */
static uint64_t next_u64(uint64_t *s)
{
    uint64_t z = (*s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

/* standard normal by Box-Muller (pairs) */
static double gauss(plant *m)
{
    double u1, u2, r;
    if (m->have_spare) {
        m->have_spare = 0;
        return m->spare;
    }
    do {
        u1 = (double)(next_u64(&m->rng) >> 11) * 0x1.0p-53;
    } while (u1 <= 0.0);
    u2 = (double)(next_u64(&m->rng) >> 11) * 0x1.0p-53;
    r = sqrt(-2.0 * log(u1));
    m->spare = r * sin(6.283185307179586 * u2);
    m->have_spare = 1;
    return r * cos(6.283185307179586 * u2);
}

/* Rig._read: four noisy channels, and the truth */
static void read_outputs(plant *m, fmu_vars *v)
{
    const double *y = m->s.y;
    double pa = PT_RIG_P_ATM_KPA_ABS * 1e3;
    double acc = m->s.diag[PT_RIG_D_ACC];
    double n0 = gauss(m), n1 = gauss(m), n2 = gauss(m), n3 = gauss(m);
    /* noise off: std 0, as Rig with zero noise parameters (0 x a finite draw adds +0: bit for bit) */
    const double sx = m->noise_on * v->r[R_POSITION_NOISE_MM], sp = m->noise_on * v->r[R_PRESSURE_NOISE_KPA];
    const double sf = m->noise_on * v->r[R_FORCE_NOISE_N];
    v->r[R_POSITION_MM] = pt_rig_channel_read(&m->ch[0], y[PT_RIG_X] * 1e3 + sx * n0, NULL);
    v->r[R_P1_KPA] = pt_rig_channel_read(&m->ch[1], (y[PT_RIG_P1] - pa) * 1e-3 + sp * n1, NULL);
    v->r[R_P2_KPA] = pt_rig_channel_read(&m->ch[1], (y[PT_RIG_P2] - pa) * 1e-3 + sp * n2, NULL);
    v->r[R_FORCE_N] = pt_rig_channel_read(&m->ch[2], v->r[R_MASS_KG] * (PT_RIG_GRAVITY + acc) + sf * n3, NULL);
    v->r[R_TRUE_POSITION_MM] = y[PT_RIG_X] * 1e3;
    v->r[R_TRUE_VELOCITY_MM_S] = y[PT_RIG_V] * 1e3;
    v->r[R_TRUE_ACCELERATION_MM_S2] = acc * 1e3;
    v->r[R_TRUE_FRICTION_N] = m->s.diag[PT_RIG_D_FRIC];
    v->r[R_PNEUMATIC_FORCE_N] = m->s.diag[PT_RIG_D_FAPP] + m->p.m * PT_RIG_GRAVITY;
    v->r[R_ROD_FORCE_N] = v->r[R_MASS_KG] * (PT_RIG_GRAVITY + acc);
    v->r[R_TRUE_P1_KPA] = (y[PT_RIG_P1] - pa) * 1e-3;
    v->r[R_TRUE_P2_KPA] = (y[PT_RIG_P2] - pa) * 1e-3;
    v->r[R_P1_PILOT_KPA] = (y[PT_RIG_R1] - pa) * 1e-3;
    v->r[R_P2_PILOT_KPA] = (y[PT_RIG_R2] - pa) * 1e-3;
    v->b[B_HELD] = m->s.mode == 0;
}

int model_setup(void *priv, fmu_vars *v, const char **why)
{
    plant *m = (plant *)priv;
    pt_rig_config c;
    double a1_mm2, bal, peq, sp1, sp2;
    int k;
    c.bore_mm = v->r[R_BORE_MM];
    c.stroke_mm = v->r[R_STROKE_MM];
    c.sample_time_s = v->r[R_SAMPLE_TIME_S];
    c.substeps = v->i[I_SUBSTEPS] >= 1 ? (uint32_t)v->i[I_SUBSTEPS] : 0u;
    c.mass_kg = v->r[R_MASS_KG];
    c.piston_mass_kg = v->r[R_PISTON_MASS_KG];
    c.supply_kpa = v->r[R_SUPPLY_KPA];
    c.temperature_k = v->r[R_TEMPERATURE_K];
    c.polytropic_n = v->r[R_POLYTROPIC_N];
    c.dead_volume_cap_cm3 = v->r[R_DEAD_VOLUME_CAP_CM3];
    c.dead_volume_rod_cm3 = v->r[R_DEAD_VOLUME_ROD_CM3];
    c.regulator_lag_s = v->r[R_REGULATOR_LAG_S];
    c.sonic_conductance_dm3_s_bar = v->r[R_SONIC_CONDUCTANCE_DM3_S_BAR];
    c.critical_ratio = v->r[R_CRITICAL_RATIO];
    c.opening_band_kpa = v->r[R_OPENING_BAND_KPA];
    c.stiction = v->b[B_STICTION];
    c.coulomb_n = v->r[R_COULOMB_N];
    c.breakaway_n = v->r[R_BREAKAWAY_N];
    c.coulomb_n_per_kpa = v->r[R_COULOMB_N_PER_KPA];
    c.breakaway_n_per_kpa = v->r[R_BREAKAWAY_N_PER_KPA];
    c.stribeck_velocity_mm_s = v->r[R_STRIBECK_VELOCITY_MM_S];
    c.viscous_n_s_m = v->r[R_VISCOUS_N_S_M];
    c.smooth_velocity_mm_s = v->r[R_SMOOTH_VELOCITY_MM_S];
    *why = m->msg;
    /* the checks across fields of pt_rig_params_init (the single-field ranges are the declared min/max) */
    if (c.breakaway_n < c.coulomb_n) {
        snprintf(m->msg, sizeof m->msg, "breakaway_n = %.15g must be >= coulomb_n = %.15g", c.breakaway_n, c.coulomb_n);
        return 1;
    }
    if (c.breakaway_n_per_kpa < c.coulomb_n_per_kpa) {
        snprintf(m->msg, sizeof m->msg, "breakaway_n_per_kpa = %.15g must be >= coulomb_n_per_kpa = %.15g",
                 c.breakaway_n_per_kpa, c.coulomb_n_per_kpa);
        return 1;
    }
    if (pt_rig_params_init(&m->p, &c) != PT_OK) {
        snprintf(m->msg, sizeof m->msg, "pt_rig_params_init refused the rig parameters (RigParams would refuse them)");
        return 1;
    }
    for (k = 0; k < 3; ++k)
        if (pt_rig_channel_init(&m->ch[k], k, (uint32_t)v->i[I_ADC_BITS], v->r[R_ADC_RANGE_V]) != PT_OK) {
            snprintf(m->msg, sizeof m->msg, "adc_bits = %d with adc_range_v = %.15g: the ADC channel is refused",
                     (int)v->i[I_ADC_BITS], v->r[R_ADC_RANGE_V]);
            return 1;
        }
    /* Rig.reset: at rest at the initial position, the regulators settled at eqs. (1)-(2) for u' = M g / A1 */
    a1_mm2 = 3.141592653589793 * (c.bore_mm * c.bore_mm) / 4.0;
    bal = (c.mass_kg + c.piston_mass_kg) * PT_RIG_GRAVITY / a1_mm2 * 1e3;
    v->r[R_BALANCE_KPA] = bal;
    m->p_top_kpa = (PT_RIG_REG_P_MAX_KPA < c.supply_kpa) ? PT_RIG_REG_P_MAX_KPA : c.supply_kpa;
    peq = v->r[R_P_EQ_KPA];
    sp1 = peq + bal / 2.0;
    sp2 = PT_RIG_AREA_RATIO * (peq - bal / 2.0);
    if (!(isfinite(sp1) && sp1 >= 0.0 && sp1 <= m->p_top_kpa && isfinite(sp2) && sp2 >= 0.0 && sp2 <= m->p_top_kpa)) {
        snprintf(m->msg, sizeof m->msg,
                 "p_eq_kpa = %.15g puts a balance set-point (%.6g, %.6g kPa) outside 0..%.6g kPa (min(880 kPa, supply))",
                 peq, sp1, sp2, m->p_top_kpa);
        return 1;
    }
    if (pt_rig_reset(&m->p, &m->s, v->r[R_INITIAL_POSITION_MM], sp1, sp2) != PT_OK) {
        snprintf(m->msg, sizeof m->msg, "initial_position_mm = %.15g must lie inside the stroke 0..%.15g mm",
                 v->r[R_INITIAL_POSITION_MM], c.stroke_mm);
        return 1;
    }
    if (v->i[I_NOISE_SEED] < 0) { /* the declared range; here too, as the seed is read as unsigned */
        snprintf(m->msg, sizeof m->msg, "noise_seed = %d must be >= 0", (int)v->i[I_NOISE_SEED]);
        return 1;
    }
    m->noise_on = v->b[B_NOISE] ? 1.0 : 0.0;
    m->rng = (uint64_t)v->i[I_NOISE_SEED];
    m->have_spare = 0;
    read_outputs(m, v);
    return 0;
}

void model_outputs(void *priv, fmu_vars *v)
{
    (void)priv;
    (void)v; /* no direct feedthrough: the readings change only with a step */
}

int model_step(void *priv, fmu_vars *v, double h, const char **why)
{
    plant *m = (plant *)priv;
    double u1 = v->r[R_U1_VOLTS], u2 = v->r[R_U2_VOLTS];
    double ts = v->r[R_SAMPLE_TIME_S], ratio = h / ts, nsub;
    if (!(isfinite(u1) && u1 >= 0.0 && u1 <= 10.0 && isfinite(u2) && u2 >= 0.0 && u2 <= 10.0)) {
        *why = "u1_volts and u2_volts must be finite and within 0-10 V";
        return 1;
    }
    /* sub-steps: substeps per sample_time, exactly substeps when h is the sample time */
    nsub = (fabs(ratio - nearbyint(ratio)) < 1e-9) ? nearbyint(ratio) * (double)v->i[I_SUBSTEPS]
                                                   : ceil(ratio * (double)v->i[I_SUBSTEPS]);
    if (nsub < 1.0) nsub = 1.0;
    if (nsub > 1e7) {
        *why = "communication step too long (more than 1e7 sub-steps)";
        return 1;
    }
    if (pt_rig_advance(&m->p, &m->s, pt_rig_setpoint_pa_abs(u1, m->p_top_kpa), pt_rig_setpoint_pa_abs(u2, m->p_top_kpa),
                       h, (uint32_t)nsub, &m->w) != PT_OK) {
        *why = "pt_rig_advance refused the step";
        return 1;
    }
    read_outputs(m, v);
    return 0;
}
