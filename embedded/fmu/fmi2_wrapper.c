/*
 * fmi2_wrapper.c -- FMI 2.0 co-simulation interface of a pneutune FMU, over the model of fmu_model.h.
 *
 * Built with the Modelica Association's fmi2Functions.h (include/, 2-clause BSD, licence in the header).
 * One instance = calloc'ed wrapper data + the model's private block; no globals.
 *
 * The state machine of FMI 2.0.4, section 4.2.4 ("state machine of calling sequence from master to
 * slave"), enforced: a call outside the states the table allows returns fmi2Error, logs why
 * (category logStatusError) and changes nothing. Getters in Initialization Mode, Step Complete, Step
 * Failed, Terminated and Error (not in Instantiated); parameters (variability fixed) set in Instantiated
 * and Initialization Mode, inputs also in Step Complete; fmi2DoStep in Step Complete only. The
 * InitialUnknowns (outputs, calculated parameters) are computed in Initialization Mode on the first
 * getter (and again when a parameter changes), so they equal what fmi2ExitInitializationMode gives.
 * A value refused by a setter (not finite; a parameter outside its declared range, named with the value)
 * returns fmi2Error and leaves the instance in the Error state with that reason; an input outside its
 * declared range at fmi2DoStep discards the step (fmi2Discard, Step Failed: getters, fmi2Terminate,
 * fmi2Reset). Co-simulation only: the Model Exchange functions and the FMU-state functions return
 * fmi2Error.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define FMU_VAR_TABLES
#include "fmu_model.h"

typedef enum { ST_INSTANTIATED, ST_INIT, ST_STEP, ST_STEP_FAILED, ST_TERMINATED, ST_ERROR } phase;
static const char *const PHASE_NAME[] = {"Instantiated",  "Initialization Mode", "Step Complete",
                                         "Step Failed",   "Terminated",          "Error"};
#define M_INST (1u << ST_INSTANTIATED)
#define M_INIT (1u << ST_INIT)
#define M_STEP (1u << ST_STEP)
#define M_FAIL (1u << ST_STEP_FAILED)
#define M_TERM (1u << ST_TERMINATED)
#define M_ERR (1u << ST_ERROR)
#define M_ANY (M_INST | M_INIT | M_STEP | M_FAIL | M_TERM | M_ERR)
/* the FMI 2.0.4 table's columns for co-simulation */
#define M_GET (M_INIT | M_STEP | M_FAIL | M_TERM | M_ERR)
#define M_SET (M_INST | M_INIT | M_STEP)
#define M_STATUS (M_STEP | M_FAIL | M_TERM)

/* log categories (modelDescription.xml <LogCategories>) */
enum { LOG_ERROR = 1, LOG_WARNING = 2, LOG_ALL = 4 };
static const char *const LOG_NAME[] = {"logStatusError", "logStatusWarning", "logAll"};

typedef struct instance {
    fmi2CallbackFunctions cb;
    char name[128];
    phase ph;
    unsigned log_mask;  /* categories on (errors are always logged) */
    int outputs_stale;  /* an input changed since the outputs were computed (direct feedthrough) */
    int setup_done;     /* model_setup ran for the current parameters */
    double start_time;
    char why[320];      /* the reason of the last error or discard (kept for the calls after it) */
    fmu_vars v;
    void *priv;         /* model_size() bytes, after this struct */
} instance;

static void logv(instance *in, fmi2Status st, const char *fmt, va_list ap)
{
    char msg[400], esc[800];
    size_t i, j = 0;
    int cat = st >= fmi2Discard ? 0 : (st == fmi2Warning ? 1 : 2);
    if (in == NULL || in->cb.logger == NULL) return;
    if (cat == 2 && !(in->log_mask & LOG_ALL)) return;
    if (cat == 1 && !(in->log_mask & LOG_WARNING)) return;
    vsnprintf(msg, sizeof msg, fmt, ap);
    /* the message itself as the logger's format, '%' doubled: a logger that formats (FMI 2.0.4 section 2.1.5)
       and one that cannot take C varargs (a ctypes callback) both show the text */
    for (i = 0; msg[i] != '\0' && j + 2 < sizeof esc; ++i) {
        if (msg[i] == '%') esc[j++] = '%';
        esc[j++] = msg[i];
    }
    esc[j] = '\0';
    in->cb.logger(in->cb.componentEnvironment, in->name, st, LOG_NAME[cat], esc);
}

static void logmsg(instance *in, fmi2Status st, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    logv(in, st, fmt, ap);
    va_end(ap);
}

/* refuse a call: log the reason, keep it, return st (fmi2Error or fmi2Discard); `to` the new phase or -1 */
static fmi2Status refuse(instance *in, fmi2Status st, int to, const char *fmt, ...)
{
    va_list ap;
    if (in == NULL) return fmi2Error;
    va_start(ap, fmt);
    vsnprintf(in->why, sizeof in->why, fmt, ap);
    va_end(ap);
    logmsg(in, st, "%s", in->why);
    if (to >= 0) in->ph = (phase)to;
    return st;
}

/* the call is allowed in this phase (else it is refused with the reason, the phase unchanged) */
static int allowed(instance *in, unsigned mask, const char *fn)
{
    char keep[sizeof in->why];
    if (in == NULL) return 0;
    if (mask & (1u << in->ph)) return 1;
    memcpy(keep, in->why, sizeof keep);
    if (in->ph == ST_ERROR)
        logmsg(in, fmi2Error, "%s: not allowed in the Error state (since: %s); call fmi2Reset or fmi2FreeInstance", fn,
               keep);
    else if (in->ph == ST_STEP_FAILED)
        logmsg(in, fmi2Error, "%s: not allowed after a discarded step (%s); call fmi2Terminate or fmi2Reset", fn,
               keep);
    else
        logmsg(in, fmi2Error, "%s: not allowed in the %s state (FMI 2.0.4, section 4.2.4)", fn, PHASE_NAME[in->ph]);
    return 0;
}

static void defaults(instance *in)
{
    int k;
    for (k = 0; k < N_REAL; ++k) in->v.r[k] = REAL_START[k];
    for (k = 0; k < N_INT; ++k) in->v.i[k] = INT_START[k];
    for (k = 0; k < N_BOOL; ++k) in->v.b[k] = BOOL_START[k];
}

/* Initialization Mode: run model_setup for the current parameters once (the InitialUnknowns) */
static int ensure_setup(instance *in)
{
    const char *why = "model setup failed";
    if (in->ph != ST_INIT || in->setup_done) return 1;
    in->v.r[0] = in->start_time;
    if (model_setup(in->priv, &in->v, &why) != 0) {
        (void)refuse(in, fmi2Error, ST_ERROR, "initialization: %s", why);
        return 0;
    }
    in->setup_done = 1;
    in->outputs_stale = 0;
    return 1;
}

static void refresh(instance *in)
{
    if (in->outputs_stale && in->setup_done && (in->ph == ST_STEP || in->ph == ST_INIT)) {
        model_outputs(in->priv, &in->v);
        in->outputs_stale = 0;
    }
}

/* a value inside the declared range (open ends refused too) */
static int in_range(double x, double lo, double hi, unsigned open)
{
    if ((open & 1u) ? !(x > lo) : !(x >= lo)) return 0;
    if ((open & 2u) ? !(x < hi) : !(x <= hi)) return 0;
    return 1;
}

static fmi2Status out_of_range(instance *in, const char *fn, const char *name, double x, double lo, double hi,
                               unsigned open)
{
    return refuse(in, fmi2Error, ST_ERROR, "%s: %s = %.15g is outside its range %s%.15g, %.15g%s", fn, name, x,
                  (open & 1u) ? "(" : "[", lo, hi, (open & 2u) ? ")" : "]");
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    instance *in = (instance *)c;
    size_t k;
    unsigned mask = 0;
    int j;
    if (!allowed(in, M_ANY, "fmi2SetDebugLogging")) return fmi2Error;
    if (!loggingOn) {
        in->log_mask = 0;
        return fmi2OK;
    }
    if (nCategories == 0) {
        in->log_mask = LOG_ERROR | LOG_WARNING | LOG_ALL;
        return fmi2OK;
    }
    for (k = 0; k < nCategories; ++k) {
        for (j = 0; j < 3; ++j)
            if (categories != NULL && categories[k] != NULL && strcmp(categories[k], LOG_NAME[j]) == 0) break;
        if (j == 3) {
            logmsg(in, fmi2Error, "fmi2SetDebugLogging: unknown log category %s (logStatusError, logStatusWarning, logAll)",
                   categories != NULL && categories[k] != NULL ? categories[k] : "(null)");
            return fmi2Error;
        }
        mask |= 1u << j;
    }
    in->log_mask = mask;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    instance *in;
    size_t head = (sizeof(instance) + 15u) & ~(size_t)15u;
    (void)fmuResourceLocation;
    (void)visible;
    if (functions == NULL) return NULL;
    if (fmuType != fmi2CoSimulation || fmuGUID == NULL || strcmp(fmuGUID, MODEL_GUID) != 0) {
        if (functions->logger != NULL)
            functions->logger(functions->componentEnvironment, instanceName ? instanceName : "?", fmi2Error,
                              "logStatusError", fmuType != fmi2CoSimulation
                                  ? "this FMU supports co-simulation only"
                                  : "GUID does not match this binary (re-extract the FMU)");
        return NULL;
    }
    in = (instance *)calloc(1, head + model_size());
    if (in == NULL) return NULL;
    in->cb = *functions;
    strncpy(in->name, instanceName ? instanceName : "", sizeof in->name - 1);
    in->log_mask = loggingOn ? (LOG_ERROR | LOG_WARNING | LOG_ALL) : 0u;
    in->priv = (char *)in + head;
    in->ph = ST_INSTANTIATED;
    defaults(in);
    return in;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    instance *in = (instance *)c;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (!allowed(in, M_INST, "fmi2SetupExperiment")) return fmi2Error;
    if (!isfinite(startTime)) return refuse(in, fmi2Error, -1, "fmi2SetupExperiment: startTime = %g is not finite", startTime);
    in->start_time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    instance *in = (instance *)c;
    if (!allowed(in, M_INST, "fmi2EnterInitializationMode")) return fmi2Error;
    in->ph = ST_INIT;
    in->setup_done = 0;
    in->v.r[0] = in->start_time;
    logmsg(in, fmi2OK, "Initialization Mode at t = %g s", in->start_time);
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    instance *in = (instance *)c;
    if (!allowed(in, M_INIT, "fmi2ExitInitializationMode")) return fmi2Error;
    if (!ensure_setup(in)) return fmi2Error;
    refresh(in);
    in->ph = ST_STEP;
    logmsg(in, fmi2OK, "Step Complete at t = %g s", in->v.r[0]);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    instance *in = (instance *)c;
    if (!allowed(in, M_STEP | M_FAIL, "fmi2Terminate")) return fmi2Error;
    in->ph = ST_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    instance *in = (instance *)c;
    if (!allowed(in, M_ANY, "fmi2Reset")) return fmi2Error;
    memset(in->priv, 0, model_size());
    defaults(in);
    in->start_time = 0.0;
    in->outputs_stale = 0;
    in->setup_done = 0;
    in->why[0] = '\0';
    in->ph = ST_INSTANTIATED;
    return fmi2OK;
}

/* --- values --------------------------------------------------------------------------------- */

/* getters: allowed, and in Initialization Mode the InitialUnknowns computed first */
static int get_ready(instance *in, size_t nvr, const void *vr, const void *value, const char *fn)
{
    if (!allowed(in, M_GET, fn)) return 0;
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        (void)refuse(in, fmi2Error, -1, "%s: NULL array", fn);
        return 0;
    }
    if (!ensure_setup(in)) return 0;
    refresh(in);
    return 1;
}

/* may this variable be set now? (parameters until fmi2ExitInitializationMode, inputs until the end) */
static int settable(instance *in, int caus, const char *fn, const char *name)
{
    if (caus == CAUS_INPUT) return 1;
    if (caus == CAUS_PARAMETER && (in->ph == ST_INSTANTIATED || in->ph == ST_INIT)) return 1;
    (void)refuse(in, fmi2Error, -1, "%s: %s cannot be set %s", fn, name,
                 caus == CAUS_PARAMETER ? "after fmi2ExitInitializationMode (a fixed parameter)"
                                        : "(not an input or a parameter)");
    return 0;
}

/* a parameter changed in Initialization Mode: the InitialUnknowns are computed again */
static void param_changed(instance *in, int caus)
{
    if (caus == CAUS_PARAMETER) in->setup_done = 0;
    else if (caus == CAUS_INPUT) in->outputs_stale = HAS_FEEDTHROUGH;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    instance *in = (instance *)c;
    size_t k;
    if (!get_ready(in, nvr, vr, value, "fmi2GetReal")) return fmi2Error;
    for (k = 0; k < nvr; ++k) {
        if (vr[k] >= (fmi2ValueReference)N_REAL)
            return refuse(in, fmi2Error, -1, "fmi2GetReal: unknown value reference %u", (unsigned)vr[k]);
        value[k] = in->v.r[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    instance *in = (instance *)c;
    size_t k;
    if (!get_ready(in, nvr, vr, value, "fmi2GetInteger")) return fmi2Error;
    for (k = 0; k < nvr; ++k) {
        if (vr[k] < (fmi2ValueReference)VR_INT0 || vr[k] >= (fmi2ValueReference)(VR_INT0 + N_INT))
            return refuse(in, fmi2Error, -1, "fmi2GetInteger: unknown value reference %u", (unsigned)vr[k]);
        value[k] = in->v.i[vr[k] - VR_INT0];
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    instance *in = (instance *)c;
    size_t k;
    if (!get_ready(in, nvr, vr, value, "fmi2GetBoolean")) return fmi2Error;
    for (k = 0; k < nvr; ++k) {
        if (vr[k] < (fmi2ValueReference)VR_BOOL0 || vr[k] >= (fmi2ValueReference)(VR_BOOL0 + N_BOOL))
            return refuse(in, fmi2Error, -1, "fmi2GetBoolean: unknown value reference %u", (unsigned)vr[k]);
        value[k] = in->v.b[vr[k] - VR_BOOL0] ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    instance *in = (instance *)c;
    (void)vr;
    (void)value;
    if (!allowed(in, M_GET, "fmi2GetString")) return fmi2Error;
    return nvr == 0 ? fmi2OK : refuse(in, fmi2Error, -1, "fmi2GetString: this FMU has no String variables");
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    instance *in = (instance *)c;
    size_t k;
    if (!allowed(in, M_SET, "fmi2SetReal")) return fmi2Error;
    if (nvr > 0 && (vr == NULL || value == NULL)) return refuse(in, fmi2Error, -1, "fmi2SetReal: NULL array");
    for (k = 0; k < nvr; ++k) { /* check all first: a refused call changes nothing */
        fmi2ValueReference r = vr[k];
        if (r >= (fmi2ValueReference)N_REAL)
            return refuse(in, fmi2Error, -1, "fmi2SetReal: unknown value reference %u", (unsigned)r);
        if (!settable(in, REAL_CAUS[r], "fmi2SetReal", REAL_NAME[r])) return fmi2Error;
        if (!isfinite(value[k]))
            return refuse(in, fmi2Error, ST_ERROR, "fmi2SetReal: %s = %g is not finite (refused)", REAL_NAME[r],
                          value[k]);
        if (REAL_CAUS[r] == CAUS_PARAMETER && !in_range(value[k], REAL_MIN[r], REAL_MAX[r], REAL_OPEN[r]))
            return out_of_range(in, "fmi2SetReal", REAL_NAME[r], value[k], REAL_MIN[r], REAL_MAX[r], REAL_OPEN[r]);
    }
    for (k = 0; k < nvr; ++k) {
        if (in->v.r[vr[k]] != value[k]) param_changed(in, REAL_CAUS[vr[k]]);
        in->v.r[vr[k]] = value[k];
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    instance *in = (instance *)c;
    size_t k;
    if (!allowed(in, M_SET, "fmi2SetInteger")) return fmi2Error;
    if (nvr > 0 && (vr == NULL || value == NULL)) return refuse(in, fmi2Error, -1, "fmi2SetInteger: NULL array");
    for (k = 0; k < nvr; ++k) {
        fmi2ValueReference r = vr[k];
        int j;
        if (r < (fmi2ValueReference)VR_INT0 || r >= (fmi2ValueReference)(VR_INT0 + N_INT))
            return refuse(in, fmi2Error, -1, "fmi2SetInteger: unknown value reference %u", (unsigned)r);
        j = (int)(r - VR_INT0);
        if (!settable(in, INT_CAUS[j], "fmi2SetInteger", INT_NAME[j])) return fmi2Error;
        if (INT_CAUS[j] == CAUS_PARAMETER && !in_range((double)value[k], INT_MIN[j], INT_MAX[j], INT_OPEN[j]))
            return out_of_range(in, "fmi2SetInteger", INT_NAME[j], (double)value[k], INT_MIN[j], INT_MAX[j], INT_OPEN[j]);
    }
    for (k = 0; k < nvr; ++k) {
        int j = (int)(vr[k] - VR_INT0);
        if (in->v.i[j] != value[k]) param_changed(in, INT_CAUS[j]);
        in->v.i[j] = value[k];
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    instance *in = (instance *)c;
    size_t k;
    if (!allowed(in, M_SET, "fmi2SetBoolean")) return fmi2Error;
    if (nvr > 0 && (vr == NULL || value == NULL)) return refuse(in, fmi2Error, -1, "fmi2SetBoolean: NULL array");
    for (k = 0; k < nvr; ++k) {
        fmi2ValueReference r = vr[k];
        if (r < (fmi2ValueReference)VR_BOOL0 || r >= (fmi2ValueReference)(VR_BOOL0 + N_BOOL))
            return refuse(in, fmi2Error, -1, "fmi2SetBoolean: unknown value reference %u", (unsigned)r);
        if (!settable(in, BOOL_CAUS[r - VR_BOOL0], "fmi2SetBoolean", BOOL_NAME[r - VR_BOOL0])) return fmi2Error;
    }
    for (k = 0; k < nvr; ++k) {
        int j = (int)(vr[k] - VR_BOOL0);
        if (in->v.b[j] != (value[k] ? 1 : 0)) param_changed(in, BOOL_CAUS[j]);
        in->v.b[j] = value[k] ? 1 : 0;
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    instance *in = (instance *)c;
    (void)vr;
    (void)value;
    if (!allowed(in, M_SET, "fmi2SetString")) return fmi2Error;
    return nvr == 0 ? fmi2OK : refuse(in, fmi2Error, -1, "fmi2SetString: this FMU has no String variables");
}

/* --- co-simulation ---------------------------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    instance *in = (instance *)c;
    const char *why = "step failed";
    int k;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!allowed(in, M_STEP, "fmi2DoStep")) return fmi2Error;
    if (!(communicationStepSize > 0.0) || !isfinite(communicationStepSize))
        return refuse(in, fmi2Error, -1, "fmi2DoStep: communicationStepSize = %g must be finite and > 0",
                      communicationStepSize);
    if (!(fabs(currentCommunicationPoint - in->v.r[0]) <= 1e-9 * (1.0 + fabs(in->v.r[0]))))
        return refuse(in, fmi2Error, -1, "fmi2DoStep: currentCommunicationPoint = %.17g is not the FMU's time %.17g",
                      currentCommunicationPoint, in->v.r[0]);
    for (k = 1; k < N_REAL; ++k) /* an input outside its declared range: the step is discarded, nothing moves */
        if (REAL_CAUS[k] == CAUS_INPUT && !in_range(in->v.r[k], REAL_MIN[k], REAL_MAX[k], REAL_OPEN[k]))
            return refuse(in, fmi2Discard, ST_STEP_FAILED,
                          "fmi2DoStep at t = %.17g s: input %s = %.15g is outside its range [%.15g, %.15g]: step "
                          "discarded (the state stays at t)",
                          in->v.r[0], REAL_NAME[k], in->v.r[k], REAL_MIN[k], REAL_MAX[k]);
    refresh(in);
    if (model_step(in->priv, &in->v, communicationStepSize, &why) != 0)
        return refuse(in, fmi2Error, ST_ERROR, "fmi2DoStep at t = %.17g s: %s", in->v.r[0], why);
    in->v.r[0] = currentCommunicationPoint + communicationStepSize;
    in->outputs_stale = HAS_FEEDTHROUGH; /* a sampled controller samples again at the new time */
    logmsg(in, fmi2OK, "fmi2DoStep: t = %.17g s", in->v.r[0]);
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    return refuse((instance *)c, fmi2Error, -1, "fmi2CancelStep: the steps are synchronous (canRunAsynchronuously=false)");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    instance *in = (instance *)c;
    if (!allowed(in, M_STATUS, "fmi2GetStatus")) return fmi2Error;
    if (value == NULL) return refuse(in, fmi2Error, -1, "fmi2GetStatus: NULL value");
    (void)s; /* fmi2DoStepStatus and fmi2PendingStatus: only for asynchronous steps */
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    instance *in = (instance *)c;
    if (!allowed(in, M_STATUS, "fmi2GetRealStatus")) return fmi2Error;
    if (value == NULL) return refuse(in, fmi2Error, -1, "fmi2GetRealStatus: NULL value");
    if (s == fmi2LastSuccessfulTime) {
        *value = in->v.r[0];
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    instance *in = (instance *)c;
    (void)s;
    (void)value;
    if (!allowed(in, M_STATUS, "fmi2GetIntegerStatus")) return fmi2Error;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    instance *in = (instance *)c;
    if (!allowed(in, M_STATUS, "fmi2GetBooleanStatus")) return fmi2Error;
    if (value == NULL) return refuse(in, fmi2Error, -1, "fmi2GetBooleanStatus: NULL value");
    if (s == fmi2Terminated) { /* after a discarded step the slave cannot go on: it asks to terminate */
        *value = in->ph == ST_STEP_FAILED ? fmi2True : fmi2False;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    instance *in = (instance *)c;
    (void)s;
    (void)value;
    if (!allowed(in, M_STATUS, "fmi2GetStringStatus")) return fmi2Error;
    return fmi2Discard;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return refuse((instance *)c, fmi2Error, -1, "fmi2SetRealInputDerivatives: not supported (canInterpolateInputs=false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return refuse((instance *)c, fmi2Error, -1, "fmi2GetRealOutputDerivatives: not supported (maxOutputDerivativeOrder=0)");
}

/* --- not supported: FMU state, directional derivatives, Model Exchange ----------------------------- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; return refuse((instance *)c, fmi2Error, -1, "%s", "no FMU state"); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { (void)s; return refuse((instance *)c, fmi2Error, -1, "%s", "no FMU state"); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; return refuse((instance *)c, fmi2Error, -1, "%s", "no FMU state"); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n)
{
    (void)s; (void)n;
    return refuse((instance *)c, fmi2Error, -1, "%s", "no FMU state");
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n)
{
    (void)s; (void)b; (void)n;
    return refuse((instance *)c, fmi2Error, -1, "%s", "no FMU state");
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s)
{
    (void)s; (void)b; (void)n;
    return refuse((instance *)c, fmi2Error, -1, "%s", "no FMU state");
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference k[], size_t nk, const fmi2Real dk[], fmi2Real du[])
{
    (void)u; (void)nu; (void)k; (void)nk; (void)dk; (void)du;
    return refuse((instance *)c, fmi2Error, -1, "%s", "no directional derivatives");
}
fmi2Status fmi2EnterEventMode(fmi2Component c) { return refuse((instance *)c, fmi2Error, -1, "%s", "co-simulation only"); }
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *e) { (void)e; return refuse((instance *)c, fmi2Error, -1, "%s", "co-simulation only"); }
fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { return refuse((instance *)c, fmi2Error, -1, "%s", "co-simulation only"); }
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean n, fmi2Boolean *e, fmi2Boolean *t)
{
    (void)n; (void)e; (void)t;
    return refuse((instance *)c, fmi2Error, -1, "%s", "co-simulation only");
}
fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t) { (void)t; return refuse((instance *)c, fmi2Error, -1, "%s", "co-simulation only"); }
fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t n)
{
    (void)x; (void)n;
    return refuse((instance *)c, fmi2Error, -1, "%s", "co-simulation only");
}
fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real d[], size_t n) { (void)d; (void)n; return refuse((instance *)c, fmi2Error, -1, "%s", "co-simulation only"); }
fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real e[], size_t n) { (void)e; (void)n; return refuse((instance *)c, fmi2Error, -1, "%s", "co-simulation only"); }
fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t n) { (void)x; (void)n; return refuse((instance *)c, fmi2Error, -1, "%s", "co-simulation only"); }
fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x[], size_t n)
{
    (void)x; (void)n;
    return refuse((instance *)c, fmi2Error, -1, "%s", "co-simulation only");
}
