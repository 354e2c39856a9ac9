/*
 * pt_friction.c -- the seal-friction compensation (issue 22; pneutune.control.friction_comp).
 *
 * Part of the C99 core of pneutune (include/pneutune.h: the API and the rules; src/pt_internal.h: the
 * helpers the core's files share). Every numerical routine here mirrors one in pneutune.control (the
 * Python reference) operation for operation, so that the double build reproduces it to rounding: the
 * order of additions and the comparisons are copied, not "improved". Comments cite the paper's equations.
 */
#include "pneutune.h"
#include "pt_internal.h"

/* SelfTuningConfig's checks of the friction settings, as the resolved numbers arrive here. */
int pt_friction_params_ok(const pt_friction_params *f)
{
    if (!f->on) return 1; /* off: the settings are not used */
    if (!(f->c_max >= PT_R(0.0)) || !PT_FINITE(f->c_max)) return 0;
    if (!(f->c_up0 >= PT_R(0.0) && f->c_up0 <= f->c_max)) return 0;
    if (!(f->c_down0 >= PT_R(0.0) && f->c_down0 <= f->c_max)) return 0;
    if (!(f->rate >= PT_R(0.0) && f->rate <= PT_R(1.0))) return 0;
    if (!(f->band >= PT_R(0.0)) || !PT_FINITE(f->band)) return 0;
    if (!(f->gate >= PT_R(0.0)) || !PT_FINITE(f->gate)) return 0;
    if (!(f->slew > PT_R(0.0)) || !PT_FINITE(f->slew)) return 0;
    if (!(f->ramp >= PT_R(0.0)) || !PT_FINITE(f->ramp)) return 0;
    if (!(f->lead >= PT_R(0.0) && f->lead <= PT_R(4.0))) return 0;
    if (!(f->track_gain >= PT_R(0.0)) || !PT_FINITE(f->track_gain)) return 0;
    if (!(f->reversal >= PT_R(0.0)) || !PT_FINITE(f->reversal)) return 0;
    return 1;
}

void pt_friction_reset(const pt_friction_params *p, pt_friction *s)
{
    if (p == NULL || s == NULL) return;
    s->direction = PT_R(0.0);
    s->c_up = p->c_up0;
    s->c_down = p->c_down0;
    s->comp = PT_R(0.0);
    s->extra = PT_R(0.0);
    s->target_prev_mm = (pt_real)NAN; /* no target yet: the first one is no move */
    s->d_prev_mm = PT_R(0.0);
    s->moving = PT_R(0.0);
}

/* The smooth reversal's weight of the level (reversal > 0, the target moving and about to track:
   PT_FRICTION_TRACKING_SAMPLES running with this sample): min(|v| / v0, 1) of the previewed velocity pred_mm (mm
   per sample), through 0 at the previewed reversal (a sign flip is a 2 Fc step in u' twice a period: its second
   difference is the sines' ringing; Olsson et al. 1998's smooth Coulomb model); else 1. */
static pt_real reversal_weight(const pt_friction_params *p, const pt_friction *s, pt_real pred_mm)
{
    pt_real v0 = p->reversal;
    if (v0 > PT_R(0.0) && s->moving >= (pt_real)PT_FRICTION_TRACKING_SAMPLES - PT_R(1.0) && PT_FABS(pred_mm) < v0)
        return PT_FABS(pred_mm) / v0;
    return PT_R(1.0);
}

pt_real pt_friction_step(const pt_friction_params *p, pt_friction *s, pt_real target_mm, pt_real y_mm, pt_real dy_mm,
                         pt_real v_kpa)
{
    pt_real e_mm, direction, target, c, extra, d_mm, pred, gain, weight;
    int moves;
    /* 1. off: nothing */
    if (!p->on) return PT_R(0.0);
    /* 2. the direction: the target's while it moves; with it at rest, towards it once the load rests outside
          the band (a load still slipping keeps the direction it slips in: no hunting about the target) */
    e_mm = target_mm - y_mm;
    moves = target_mm > s->target_prev_mm || target_mm < s->target_prev_mm;
    weight = PT_R(1.0);
    if (moves) {
        d_mm = target_mm - s->target_prev_mm;
        s->direction = d_mm > PT_R(0.0) ? PT_R(1.0) : PT_R(-1.0);
        pred = d_mm;
        if (p->lead > PT_R(0.0) && s->moving > PT_R(0.0)) {
            /* moving two samples running: the velocity lead samples on (a reversal switches on time) */
            pred = d_mm + p->lead * (d_mm - s->d_prev_mm);
            if (pred > PT_R(0.0))
                s->direction = PT_R(1.0);
            else if (pred < PT_R(0.0))
                s->direction = PT_R(-1.0);
        }
        weight = reversal_weight(p, s, pred);
        s->d_prev_mm = d_mm;
        s->moving += PT_R(1.0);
    } else {
        s->d_prev_mm = PT_R(0.0);
        s->moving = PT_R(0.0);
        if (s->direction == PT_R(0.0) || PT_FABS(dy_mm) < p->gate) {
            if (e_mm > p->band)
                s->direction = PT_R(1.0);
            else if (e_mm < -p->band)
                s->direction = PT_R(-1.0);
        }
    }
    s->target_prev_mm = target_mm;
    direction = s->direction;
    /* 3. adapt the level of the direction moved in from the law's own effort */
    if (direction > PT_R(0.0) && dy_mm > p->gate)
        s->c_up = py_min(py_max(s->c_up + p->rate * v_kpa, PT_R(0.0)), p->c_max);
    else if (direction < PT_R(0.0) && dy_mm < -p->gate)
        s->c_down = py_min(py_max(s->c_down - p->rate * v_kpa, PT_R(0.0)), p->c_max);
    /* 4. towards +c_up, -c_down or 0 (x track_gain and the reversal's weight while tracking), at most slew per
          sample */
    gain = s->moving >= (pt_real)PT_FRICTION_TRACKING_SAMPLES ? p->track_gain : PT_R(1.0);
    target = PT_R(0.0);
    if (direction > PT_R(0.0))
        target = weight * (gain * s->c_up);
    else if (direction < PT_R(0.0))
        target = -(weight * (gain * s->c_down));
    c = s->comp;
    c += py_min(py_max(target - c, -p->slew), p->slew);
    s->comp = c;
    /* 5. breakaway: stuck off target, a ramp towards the target beyond the Coulomb level, dropped once it moves */
    extra = PT_R(0.0);
    if (PT_FABS(dy_mm) < p->gate && PT_FABS(e_mm) > p->band) {
        extra = s->extra + (e_mm > PT_R(0.0) ? p->ramp : -p->ramp);
        extra = py_min(py_max(extra, -p->c_max), p->c_max);
    }
    s->extra = extra;
    return c + extra;
}
