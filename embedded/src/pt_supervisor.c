/*
 * pt_supervisor.c -- the supervisor's checks (pneutune/runtime/supervisor.py).
 *
 * Part of the C99 core of pneutune (include/pneutune.h: the API and the rules; src/pt_internal.h: the
 * helpers the core's files share). Every numerical routine here mirrors one in pneutune.control (the
 * Python reference) operation for operation, so that the double build reproduces it to rounding: the
 * order of additions and the comparisons are copied, not "improved". Comments cite the paper's equations.
 */
#include <string.h>

#include "pneutune.h"
#include "pt_internal.h"

/* ============================================================================================== */
/* Supervisor checks: pneutune/runtime/supervisor.py                                              */
/* ============================================================================================== */

const char *pt_trip_name(pt_trip t)
{
    switch (t) {
    case PT_TRIP_NONE: return "ok";
    case PT_TRIP_WATCHDOG: return "watchdog";
    case PT_TRIP_SENSOR_NAN: return "sensor-nan";
    case PT_TRIP_SENSOR_RANGE: return "sensor-range";
    case PT_TRIP_SENSOR_STUCK: return "sensor-stuck";
    case PT_TRIP_STROKE: return "stroke";
    case PT_TRIP_PRESSURE: return "pressure";
    case PT_TRIP_SUPPLY: return "supply";
    case PT_TRIP_ESTIMATOR: return "estimator";
    case PT_TRIP_ARG: return "invalid-call";
    }
    return "unknown";
}

int pt_transducer_volts_valid(const pt_transducer *t, pt_real volts)
{
    /* devices.Transducer.volts_valid: finite and inside the span widened by the margin. */
    pt_real lo, hi;
    if (t == NULL) return 0;
    lo = (t->v_hi_v < t->v_lo_v) ? t->v_hi_v : t->v_lo_v;
    hi = (t->v_hi_v < t->v_lo_v) ? t->v_lo_v : t->v_hi_v;
    return PT_FINITE(volts) && lo - t->v_margin_v <= volts && volts <= hi + t->v_margin_v;
}

pt_real pt_transducer_from_volts(const pt_transducer *t, pt_real volts)
{
    /* devices.Transducer.from_volts, same operation order. */
    if (t == NULL) return (pt_real)NAN;
    return t->lo + (volts - t->v_lo_v) * (t->hi - t->lo) / (t->v_hi_v - t->v_lo_v);
}

static pt_transducer transducer(pt_real lo, pt_real hi, pt_real v_lo, pt_real v_hi)
{
    pt_transducer t;
    t.lo = lo;
    t.hi = hi;
    t.v_lo_v = v_lo;
    t.v_hi_v = v_hi;
    t.v_margin_v = PT_R(0.25); /* devices.Transducer.v_margin */
    return t;
}

pt_status pt_supervisor_config_default(pt_supervisor_config *cfg, const pt_valve_params *vm, pt_real stroke_mm)
{
    const pt_real margin_mm = PT_R(1.0); /* SupervisorConfig.stroke_margin_mm */
    if (cfg == NULL || vm == NULL) return PT_ERR_ARG;
    if (!PT_FINITE(stroke_mm) || !(stroke_mm > PT_R(2.0) * margin_mm)) return PT_ERR_ARG;
    memset(cfg, 0, sizeof *cfg);
    /* pneutune.devices: LVDT +-150 mm on +-10 V; pressure 0-600 kPa on 1-5 V (4-20 mA, 250 ohm);
       force +-890 N on +-10 V (Table I). */
    cfg->sensor[PT_CH_POSITION] = transducer(PT_R(-150.0), PT_R(150.0), PT_R(-10.0), PT_R(10.0));
    cfg->sensor[PT_CH_P1] = transducer(PT_R(0.0), PT_R(600.0), PT_R(1.0), PT_R(5.0));
    cfg->sensor[PT_CH_P2] = transducer(PT_R(0.0), PT_R(600.0), PT_R(1.0), PT_R(5.0));
    cfg->sensor[PT_CH_FORCE] = transducer(PT_R(-890.0), PT_R(890.0), PT_R(-10.0), PT_R(10.0));
    /* pneutune.runtime.config.SupervisorConfig defaults. */
    cfg->stroke_min_mm = margin_mm;
    cfg->stroke_max_mm = stroke_mm - margin_mm;
    cfg->p_min_kpa = PT_R(-20.0); /* regulators cannot pull a vacuum */
    cfg->p_max_kpa = PT_R(580.0);
    cfg->supply_check_fraction = PT_R(0.5);
    cfg->p_eq_kpa = vm->p_eq_kpa;
    cfg->rod_gain = vm->rod_gain;
    cfg->stuck_samples = 25u;
    cfg->watchdog_timeout_s = PT_R(0.25);
    cfg->estimator_warmup_samples = 50u;
    cfg->balance_min_kpa = vm->u_min_kpa;
    cfg->balance_max_kpa = vm->u_max_kpa;
    return PT_OK;
}

pt_status pt_supervisor_reset(pt_supervisor *s, pt_real initial_balance_kpa)
{
    if (s == NULL || !PT_FINITE(initial_balance_kpa)) return PT_ERR_ARG;
    memset(s, 0, sizeof *s);
    s->safe_balance_kpa = initial_balance_kpa;
    s->trip = PT_TRIP_NONE;
    s->trip_channel = -1;
    return PT_OK;
}

/* Supervisor._trip: the first trip latches; later ones are ignored. */
static pt_trip latch(pt_supervisor *s, pt_trip t, int32_t channel, pt_real value, pt_real time_s)
{
    if (s->trip == PT_TRIP_NONE) {
        s->trip = t;
        s->trip_channel = channel;
        s->trip_value = value;
        s->trip_time_s = time_s;
    }
    return s->trip;
}

pt_status pt_supervisor_io_start(pt_supervisor *s, pt_real now_s)
{
    if (s == NULL || !PT_FINITE(now_s)) return PT_ERR_ARG;
    s->last_good_io_s = now_s;
    s->watchdog_armed = 1u;
    return PT_OK;
}

pt_status pt_supervisor_io_ok(pt_supervisor *s, pt_real now_s)
{
    return pt_supervisor_io_start(s, now_s);
}

pt_trip pt_supervisor_io_failed(const pt_supervisor_config *cfg, pt_supervisor *s, pt_real now_s, pt_real time_s)
{
    pt_real silent;
    if (cfg == NULL || s == NULL) return PT_TRIP_ARG;
    if (s->io_misses < UINT32_MAX) s->io_misses += 1u;
    if (!s->watchdog_armed) {
        s->last_good_io_s = now_s;
        s->watchdog_armed = 1u;
    }
    silent = now_s - s->last_good_io_s;
    if (!(silent < cfg->watchdog_timeout_s)) return latch(s, PT_TRIP_WATCHDOG, -1, silent, time_s);
    return s->trip;
}

pt_trip pt_supervisor_check_measurement(const pt_supervisor_config *cfg, pt_supervisor *s,
                                        const pt_real volts[PT_N_CHANNELS], pt_real position_mm, pt_real p1_kpa,
                                        pt_real p2_kpa, pt_real time_s)
{
    int c;
    if (cfg == NULL || s == NULL || volts == NULL) return PT_TRIP_ARG;
    /* Supervisor.check_measurement returns at the first failing check; so does this. */
    for (c = 0; c < PT_N_CHANNELS; ++c) {
        pt_real v = volts[c];
        uint32_t bit = 1u << c;
        if (!PT_FINITE(v)) return latch(s, PT_TRIP_SENSOR_NAN, c, v, time_s);
        if (!pt_transducer_volts_valid(&cfg->sensor[c], v)) return latch(s, PT_TRIP_SENSOR_RANGE, c, v, time_s);
        /* Bit-identical to the previous reading: a frozen conditioner or ADC. */
        if ((s->have_last & bit) != 0u && s->last_v[c] == v) {
            if (s->same_count[c] < UINT32_MAX) s->same_count[c] += 1u;
        } else {
            s->same_count[c] = 1u;
        }
        s->last_v[c] = v;
        s->have_last |= bit;
        if (s->same_count[c] >= cfg->stuck_samples) return latch(s, PT_TRIP_SENSOR_STUCK, c, v, time_s);
    }
    if (!(cfg->stroke_min_mm <= position_mm && position_mm <= cfg->stroke_max_mm))
        return latch(s, PT_TRIP_STROKE, PT_CH_POSITION, position_mm, time_s);
    if (!(cfg->p_min_kpa <= p1_kpa && p1_kpa <= cfg->p_max_kpa)) return latch(s, PT_TRIP_PRESSURE, PT_CH_P1, p1_kpa, time_s);
    if (!(cfg->p_min_kpa <= p2_kpa && p2_kpa <= cfg->p_max_kpa)) return latch(s, PT_TRIP_PRESSURE, PT_CH_P2, p2_kpa, time_s);
    {
        /* Eqs. (1)-(2) keep the set-points' mean u1/2 + u2/(2 rod_gain) at Peq whatever the command:
           a mean chamber pressure far below Peq means the supply is gone. */
        pt_real p_mean = PT_R(0.5) * (p1_kpa + p2_kpa / cfg->rod_gain);
        pt_real p_floor = cfg->supply_check_fraction * cfg->p_eq_kpa;
        if (p_mean < p_floor) return latch(s, PT_TRIP_SUPPLY, -1, p_mean, time_s);
    }
    return s->trip;
}

pt_trip pt_supervisor_check_estimate(const pt_supervisor_config *cfg, pt_supervisor *s, pt_real a1, pt_real b2,
                                     pt_real balance_kpa, pt_real time_s)
{
    /* Supervisor.check_estimate, same order: b2, then a1, then the balance; written as "not (good)"
       so that NaN fails. */
    if (cfg == NULL || s == NULL) return PT_TRIP_ARG;
    if (!(PT_FINITE(b2) && b2 > PT_R(0.0))) return latch(s, PT_TRIP_ESTIMATOR, -1, b2, time_s);
    if (!(PT_FINITE(a1) && PT_FABS(a1) < PT_R(1.0))) return latch(s, PT_TRIP_ESTIMATOR, -1, a1, time_s);
    if (!(PT_FINITE(balance_kpa) && cfg->balance_min_kpa <= balance_kpa && balance_kpa <= cfg->balance_max_kpa))
        return latch(s, PT_TRIP_ESTIMATOR, -1, balance_kpa, time_s);
    if (s->sane_estimates < UINT32_MAX) s->sane_estimates += 1u;
    if (s->sane_estimates > cfg->estimator_warmup_samples) s->safe_balance_kpa = balance_kpa;
    return s->trip;
}
