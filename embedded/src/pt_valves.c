/*
 * pt_valves.c -- the valve mapping, eqs. (1)-(3) (pneutune/control/valves.py).
 *
 * Part of the C99 core of pneutune (include/pneutune.h: the API and the rules; src/pt_internal.h: the
 * helpers the core's files share). Every numerical routine here mirrors one in pneutune.control (the
 * Python reference) operation for operation, so that the double build reproduces it to rounding: the
 * order of additions and the comparisons are copied, not "improved". Comments cite the paper's equations.
 */
#include "pneutune.h"
#include "pt_internal.h"

/* ============================================================================================== */
/* Valve mapping, eqs. (1)-(3): pneutune/control/valves.py                                        */
/* ============================================================================================== */

pt_regulator pt_regulator_vy1100(void)
{
    /* Table I of the paper / SMC VY1 catalogue: 1-5 V <-> 0-0.88 MPa gauge (devices.VY1100). */
    pt_regulator r;
    r.v_min_v = PT_R(1.0);
    r.v_max_v = PT_R(5.0);
    r.p_max_kpa = PT_R(880.0);
    return r;
}

pt_status pt_valve_map_init(pt_valve_params *vm, pt_real p_eq_kpa, pt_real rod_gain, pt_real supply_kpa,
                            const pt_regulator *regulator)
{
    pt_real top;
    pt_regulator reg;
    if (vm == NULL) return PT_ERR_ARG;
    if (!PT_FINITE(p_eq_kpa) || !(p_eq_kpa > PT_R(0.0))) return PT_ERR_ARG;
    if (!PT_FINITE(rod_gain) || !(rod_gain > PT_R(0.0))) return PT_ERR_ARG;
    /* PT_NO_SUPPLY is 0: any other value must be a finite positive supply pressure. */
    if (!PT_FINITE(supply_kpa) || supply_kpa < PT_R(0.0)) return PT_ERR_ARG;
    reg = (regulator != NULL) ? *regulator : pt_regulator_vy1100();
    if (!(reg.v_max_v > reg.v_min_v) || !(reg.p_max_kpa > PT_R(0.0)) || !PT_FINITE(reg.v_min_v) ||
        !PT_FINITE(reg.v_max_v) || !PT_FINITE(reg.p_max_kpa))
        return PT_ERR_ARG;
    top = reg.p_max_kpa;
    /* ValveMap._p_top: the regulator's top, or the supply when it is lower. */
    if (supply_kpa > PT_R(0.0)) top = py_min(top, supply_kpa);
    if (p_eq_kpa >= top) return PT_ERR_ARG; /* no span left below the top set-point */
    vm->regulator = reg;
    vm->p_eq_kpa = p_eq_kpa;
    vm->rod_gain = rod_gain;
    vm->p_top_kpa = top;
    /* ValveMap.u_prime_min_kpa: u1 = Peq + u'/2 reaches 0, or the rod side rod_gain*(Peq - u'/2) its top. */
    vm->u_min_kpa = py_max(PT_R(-2.0) * p_eq_kpa, PT_R(2.0) * (p_eq_kpa - top / rod_gain));
    /* ValveMap.u_prime_max_kpa: the rod side reaches 0, or u1 reaches its top. */
    vm->u_max_kpa = py_min(PT_R(2.0) * p_eq_kpa, PT_R(2.0) * (top - p_eq_kpa));
    return PT_OK;
}

pt_real pt_valve_clip(const pt_valve_params *vm, pt_real u_prime_kpa)
{
    /* ValveMap.clip: min(u_max, max(u_min, u)). */
    if (vm == NULL) return (pt_real)NAN;
    return py_min(vm->u_max_kpa, py_max(vm->u_min_kpa, u_prime_kpa));
}

/* devices.Regulator.volts: set-point fraction clipped to [0, 1], then onto the 1-5 V span. */
static pt_real regulator_volts(const pt_regulator *r, pt_real setpoint_kpa)
{
    pt_real frac = py_min(PT_R(1.0), py_max(PT_R(0.0), setpoint_kpa / r->p_max_kpa));
    return r->v_min_v + frac * (r->v_max_v - r->v_min_v);
}

pt_status pt_valve_map(const pt_valve_params *vm, pt_real u_prime_kpa, pt_real *u1_v, pt_real *u2_v)
{
    pt_real u, p1, p2;
    if (vm == NULL || u1_v == NULL || u2_v == NULL) return PT_ERR_ARG;
    if (!PT_FINITE(u_prime_kpa)) return PT_ERR_ARG;
    u = pt_valve_clip(vm, u_prime_kpa);
    p1 = vm->p_eq_kpa + u / PT_R(2.0);                  /* eq. (1) */
    p2 = vm->rod_gain * (vm->p_eq_kpa - u / PT_R(2.0)); /* eq. (2), rod gain 1.1 on P2 (Sec. II-A) */
    *u1_v = regulator_volts(&vm->regulator, p1);
    *u2_v = regulator_volts(&vm->regulator, p2);
    return PT_OK;
}
