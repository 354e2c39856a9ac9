/*
 * fmi3_wrapper.c -- FMI 3.0 co-simulation interface of a pneutune FMU, over the model of fmu_model.h.
 *
 * Built with the Modelica Association's fmi3Functions.h (include/, 2-clause BSD, licence in the header).
 * The same behaviour as fmi2_wrapper.c, on the FMI 3.0 state machine (section 4.2, co-simulation without
 * event mode): a call outside the states the standard allows returns fmi3Error, logs why (category
 * logStatusError) and changes nothing. Getters in Initialization Mode, Step Mode, Terminated and after
 * an error (not in Instantiated); parameters (variability fixed) set in Instantiated and Initialization
 * Mode, inputs also in Step Mode; fmi3DoStep in Step Mode only (fmi3ExitInitializationMode enters it:
 * no event mode, so fmi3EnterStepMode is refused). The InitialUnknowns are computed in Initialization
 * Mode on the first getter. A value refused by a setter (not finite; a parameter outside its declared
 * range) returns fmi3Error and leaves the instance in an error state with the reason; an input outside
 * its declared range discards the step (fmi3Discard, lastSuccessfulTime = the start of the step): the
 * instance stays in Step Mode as before the call, so the input can be corrected and the step repeated.
 * Float64, Int32 and Boolean variables. No event mode, no intermediate
 * update, no FMU state: those functions, and Model Exchange and Scheduled Execution, return fmi3Error
 * (the Instantiate variants NULL).
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

#define FMU_VAR_TABLES
#include "fmu_model.h"

typedef enum { ST_INSTANTIATED, ST_INIT, ST_STEP, ST_TERMINATED, ST_ERROR } phase;
static const char *const PHASE_NAME[] = {"Instantiated", "Initialization Mode", "Step Mode", "Terminated", "error"};
#define M_INST (1u << ST_INSTANTIATED)
#define M_INIT (1u << ST_INIT)
#define M_STEP (1u << ST_STEP)
#define M_TERM (1u << ST_TERMINATED)
#define M_ERR (1u << ST_ERROR)
#define M_ANY (M_INST | M_INIT | M_STEP | M_TERM | M_ERR)
#define M_GET (M_INIT | M_STEP | M_TERM | M_ERR)
#define M_SET (M_INST | M_INIT | M_STEP)

enum { LOG_ERROR = 1, LOG_WARNING = 2, LOG_ALL = 4 };
static const char *const LOG_NAME[] = {"logStatusError", "logStatusWarning", "logAll"};

typedef struct fmu_instance {
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
    phase ph;
    unsigned log_mask;
    int outputs_stale; /* an input changed since the outputs were computed (direct feedthrough) */
    int setup_done;    /* model_setup ran for the current parameters */
    double start_time;
    char why[320];     /* the reason of the last error or discard */
    fmu_vars v;
    void *priv;        /* model_size() bytes, after this struct */
} fmu_instance;

static void logmsg(fmu_instance *in, fmi3Status st, const char *fmt, ...)
{
    char msg[400];
    va_list ap;
    int cat = st >= fmi3Discard ? 0 : (st == fmi3Warning ? 1 : 2);
    if (in == NULL || in->log == NULL) return;
    if (cat == 2 && !(in->log_mask & LOG_ALL)) return;
    if (cat == 1 && !(in->log_mask & LOG_WARNING)) return;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    in->log(in->env, st, LOG_NAME[cat], msg);
}

static fmi3Status refuse(fmu_instance *in, fmi3Status st, int to, const char *fmt, ...)
{
    va_list ap;
    if (in == NULL) return fmi3Error;
    va_start(ap, fmt);
    vsnprintf(in->why, sizeof in->why, fmt, ap);
    va_end(ap);
    logmsg(in, st, "%s", in->why);
    if (to >= 0) in->ph = (phase)to;
    return st;
}

static fmi3Status fail(fmu_instance *in, const char *msg) { return refuse(in, fmi3Error, -1, "%s", msg); }

static int allowed(fmu_instance *in, unsigned mask, const char *fn)
{
    char keep[sizeof in->why];
    if (in == NULL) return 0;
    if (mask & (1u << in->ph)) return 1;
    memcpy(keep, in->why, sizeof keep);
    if (in->ph == ST_ERROR)
        logmsg(in, fmi3Error, "%s: not allowed after an error (%s); call fmi3Reset or fmi3FreeInstance", fn, keep);
    else
        logmsg(in, fmi3Error, "%s: not allowed in %s (FMI 3.0, section 4.2)", fn, PHASE_NAME[in->ph]);
    return 0;
}

static void defaults(fmu_instance *in)
{
    int k;
    for (k = 0; k < N_REAL; ++k) in->v.r[k] = REAL_START[k];
    for (k = 0; k < N_INT; ++k) in->v.i[k] = INT_START[k];
    for (k = 0; k < N_BOOL; ++k) in->v.b[k] = BOOL_START[k];
}

static int ensure_setup(fmu_instance *in)
{
    const char *why = "model setup failed";
    if (in->ph != ST_INIT || in->setup_done) return 1;
    in->v.r[0] = in->start_time;
    if (model_setup(in->priv, &in->v, &why) != 0) {
        (void)refuse(in, fmi3Error, ST_ERROR, "initialization: %s", why);
        return 0;
    }
    in->setup_done = 1;
    in->outputs_stale = 0;
    return 1;
}

static void refresh(fmu_instance *in)
{
    if (in->outputs_stale && in->setup_done && (in->ph == ST_STEP || in->ph == ST_INIT)) {
        model_outputs(in->priv, &in->v);
        in->outputs_stale = 0;
    }
}

static int in_range(double x, double lo, double hi, unsigned open)
{
    if ((open & 1u) ? !(x > lo) : !(x >= lo)) return 0;
    if ((open & 2u) ? !(x < hi) : !(x <= hi)) return 0;
    return 1;
}

static fmi3Status out_of_range(fmu_instance *in, const char *fn, const char *name, double x, double lo, double hi,
                               unsigned open)
{
    return refuse(in, fmi3Error, ST_ERROR, "%s: %s = %.15g is outside its range %s%.15g, %.15g%s", fn, name, x,
                  (open & 1u) ? "(" : "[", lo, hi, (open & 2u) ? ")" : "]");
}

static int settable(fmu_instance *in, int caus, const char *fn, const char *name)
{
    if (caus == CAUS_INPUT) return 1;
    if (caus == CAUS_PARAMETER && (in->ph == ST_INSTANTIATED || in->ph == ST_INIT)) return 1;
    (void)refuse(in, fmi3Error, -1, "%s: %s cannot be set %s", fn, name,
                 caus == CAUS_PARAMETER ? "after fmi3ExitInitializationMode (a fixed parameter)"
                                        : "(not an input or a parameter)");
    return 0;
}

static void value_changed(fmu_instance *in, int caus)
{
    if (caus == CAUS_PARAMETER) in->setup_done = 0;
    else if (caus == CAUS_INPUT) in->outputs_stale = HAS_FEEDTHROUGH;
}

static int get_ready(fmu_instance *in, size_t nvr, size_t nValues, const void *vr, const void *values, const char *fn)
{
    if (!allowed(in, M_GET, fn)) return 0;
    if (nValues != nvr || (nvr > 0 && (vr == NULL || values == NULL))) {
        (void)refuse(in, fmi3Error, -1, "%s: bad arguments (nValues %u for %u value references)", fn,
                     (unsigned)nValues, (unsigned)nvr);
        return 0;
    }
    if (!ensure_setup(in)) return 0;
    refresh(in);
    return 1;
}

static int set_ready(fmu_instance *in, size_t nvr, size_t nValues, const void *vr, const void *values, const char *fn)
{
    if (!allowed(in, M_SET, fn)) return 0;
    if (nValues != nvr || (nvr > 0 && (vr == NULL || values == NULL))) {
        (void)refuse(in, fmi3Error, -1, "%s: bad arguments (nValues %u for %u value references)", fn,
                     (unsigned)nValues, (unsigned)nvr);
        return 0;
    }
    return 1;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    fmu_instance *in = (fmu_instance *)instance;
    size_t k;
    unsigned mask = 0;
    int j;
    if (!allowed(in, M_ANY, "fmi3SetDebugLogging")) return fmi3Error;
    if (!loggingOn) {
        in->log_mask = 0;
        return fmi3OK;
    }
    if (nCategories == 0) {
        in->log_mask = LOG_ERROR | LOG_WARNING | LOG_ALL;
        return fmi3OK;
    }
    for (k = 0; k < nCategories; ++k) {
        for (j = 0; j < 3; ++j)
            if (categories != NULL && categories[k] != NULL && strcmp(categories[k], LOG_NAME[j]) == 0) break;
        if (j == 3) {
            logmsg(in, fmi3Error, "fmi3SetDebugLogging: unknown log category %s (logStatusError, logStatusWarning, logAll)",
                   categories != NULL && categories[k] != NULL ? categories[k] : "(null)");
            return fmi3Error;
        }
        mask |= 1u << j;
    }
    in->log_mask = mask;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    fmu_instance *in;
    size_t head = (sizeof(fmu_instance) + 15u) & ~(size_t)15u;
    (void)instanceName;
    (void)resourcePath;
    (void)visible;
    (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
    if (instantiationToken == NULL || strcmp(instantiationToken, MODEL_GUID) != 0 || eventModeUsed ||
        nRequiredIntermediateVariables > 0) {
        if (logMessage != NULL)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       eventModeUsed ? "this FMU has no event mode"
                                     : "instantiationToken does not match this binary (re-extract the FMU)");
        return NULL;
    }
    in = (fmu_instance *)calloc(1, head + model_size());
    if (in == NULL) return NULL;
    in->env = instanceEnvironment;
    in->log = logMessage;
    in->log_mask = loggingOn ? (LOG_ERROR | LOG_WARNING | LOG_ALL) : 0u;
    in->priv = (char *)in + head;
    in->ph = ST_INSTANTIATED;
    defaults(in);
    return in;
}

void fmi3FreeInstance(fmi3Instance instance) { free(instance); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    fmu_instance *in = (fmu_instance *)instance;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (!allowed(in, M_INST, "fmi3EnterInitializationMode")) return fmi3Error;
    if (!isfinite(startTime))
        return refuse(in, fmi3Error, -1, "fmi3EnterInitializationMode: startTime = %g is not finite", startTime);
    in->start_time = startTime;
    in->v.r[0] = startTime;
    in->setup_done = 0;
    in->ph = ST_INIT;
    logmsg(in, fmi3OK, "Initialization Mode at t = %g s", startTime);
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    fmu_instance *in = (fmu_instance *)instance;
    if (!allowed(in, M_INIT, "fmi3ExitInitializationMode")) return fmi3Error;
    if (!ensure_setup(in)) return fmi3Error;
    refresh(in);
    in->ph = ST_STEP; /* no event mode: straight into Step Mode */
    logmsg(in, fmi3OK, "Step Mode at t = %g s", in->v.r[0]);
    return fmi3OK;
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    return fail((fmu_instance *)instance, "fmi3EnterStepMode: no event mode (hasEventMode=false): "
                                          "fmi3ExitInitializationMode enters Step Mode");
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    fmu_instance *in = (fmu_instance *)instance;
    if (!allowed(in, M_STEP, "fmi3Terminate")) return fmi3Error;
    in->ph = ST_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    fmu_instance *in = (fmu_instance *)instance;
    if (!allowed(in, M_ANY, "fmi3Reset")) return fmi3Error;
    memset(in->priv, 0, model_size());
    defaults(in);
    in->start_time = 0.0;
    in->outputs_stale = 0;
    in->setup_done = 0;
    in->why[0] = '\0';
    in->ph = ST_INSTANTIATED;
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues)
{
    fmu_instance *in = (fmu_instance *)instance;
    size_t k;
    if (!get_ready(in, nvr, nValues, vr, values, "fmi3GetFloat64")) return fmi3Error;
    for (k = 0; k < nvr; ++k) {
        if (vr[k] >= (fmi3ValueReference)N_REAL)
            return refuse(in, fmi3Error, -1, "fmi3GetFloat64: unknown value reference %u", (unsigned)vr[k]);
        values[k] = in->v.r[vr[k]];
    }
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[],
                        size_t nValues)
{
    fmu_instance *in = (fmu_instance *)instance;
    size_t k;
    if (!get_ready(in, nvr, nValues, vr, values, "fmi3GetInt32")) return fmi3Error;
    for (k = 0; k < nvr; ++k) {
        if (vr[k] < (fmi3ValueReference)VR_INT0 || vr[k] >= (fmi3ValueReference)(VR_INT0 + N_INT))
            return refuse(in, fmi3Error, -1, "fmi3GetInt32: unknown value reference %u", (unsigned)vr[k]);
        values[k] = in->v.i[vr[k] - VR_INT0];
    }
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean values[],
                          size_t nValues)
{
    fmu_instance *in = (fmu_instance *)instance;
    size_t k;
    if (!get_ready(in, nvr, nValues, vr, values, "fmi3GetBoolean")) return fmi3Error;
    for (k = 0; k < nvr; ++k) {
        if (vr[k] < (fmi3ValueReference)VR_BOOL0 || vr[k] >= (fmi3ValueReference)(VR_BOOL0 + N_BOOL))
            return refuse(in, fmi3Error, -1, "fmi3GetBoolean: unknown value reference %u", (unsigned)vr[k]);
        values[k] = in->v.b[vr[k] - VR_BOOL0] ? fmi3True : fmi3False;
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues)
{
    fmu_instance *in = (fmu_instance *)instance;
    size_t k;
    if (!set_ready(in, nvr, nValues, vr, values, "fmi3SetFloat64")) return fmi3Error;
    for (k = 0; k < nvr; ++k) { /* check all first: a refused call changes nothing */
        fmi3ValueReference r = vr[k];
        if (r >= (fmi3ValueReference)N_REAL)
            return refuse(in, fmi3Error, -1, "fmi3SetFloat64: unknown value reference %u", (unsigned)r);
        if (!settable(in, REAL_CAUS[r], "fmi3SetFloat64", REAL_NAME[r])) return fmi3Error;
        if (!isfinite(values[k]))
            return refuse(in, fmi3Error, ST_ERROR, "fmi3SetFloat64: %s = %g is not finite (refused)", REAL_NAME[r],
                          values[k]);
        if (REAL_CAUS[r] == CAUS_PARAMETER && !in_range(values[k], REAL_MIN[r], REAL_MAX[r], REAL_OPEN[r]))
            return out_of_range(in, "fmi3SetFloat64", REAL_NAME[r], values[k], REAL_MIN[r], REAL_MAX[r], REAL_OPEN[r]);
    }
    for (k = 0; k < nvr; ++k) {
        if (in->v.r[vr[k]] != values[k]) value_changed(in, REAL_CAUS[vr[k]]);
        in->v.r[vr[k]] = values[k];
    }
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 values[],
                        size_t nValues)
{
    fmu_instance *in = (fmu_instance *)instance;
    size_t k;
    if (!set_ready(in, nvr, nValues, vr, values, "fmi3SetInt32")) return fmi3Error;
    for (k = 0; k < nvr; ++k) {
        fmi3ValueReference r = vr[k];
        int j;
        if (r < (fmi3ValueReference)VR_INT0 || r >= (fmi3ValueReference)(VR_INT0 + N_INT))
            return refuse(in, fmi3Error, -1, "fmi3SetInt32: unknown value reference %u", (unsigned)r);
        j = (int)(r - VR_INT0);
        if (!settable(in, INT_CAUS[j], "fmi3SetInt32", INT_NAME[j])) return fmi3Error;
        if (INT_CAUS[j] == CAUS_PARAMETER && !in_range((double)values[k], INT_MIN[j], INT_MAX[j], INT_OPEN[j]))
            return out_of_range(in, "fmi3SetInt32", INT_NAME[j], (double)values[k], INT_MIN[j], INT_MAX[j], INT_OPEN[j]);
    }
    for (k = 0; k < nvr; ++k) {
        int j = (int)(vr[k] - VR_INT0);
        if (in->v.i[j] != values[k]) value_changed(in, INT_CAUS[j]);
        in->v.i[j] = values[k];
    }
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Boolean values[], size_t nValues)
{
    fmu_instance *in = (fmu_instance *)instance;
    size_t k;
    if (!set_ready(in, nvr, nValues, vr, values, "fmi3SetBoolean")) return fmi3Error;
    for (k = 0; k < nvr; ++k) {
        fmi3ValueReference r = vr[k];
        if (r < (fmi3ValueReference)VR_BOOL0 || r >= (fmi3ValueReference)(VR_BOOL0 + N_BOOL))
            return refuse(in, fmi3Error, -1, "fmi3SetBoolean: unknown value reference %u", (unsigned)r);
        if (!settable(in, BOOL_CAUS[r - VR_BOOL0], "fmi3SetBoolean", BOOL_NAME[r - VR_BOOL0])) return fmi3Error;
    }
    for (k = 0; k < nvr; ++k) {
        int j = (int)(vr[k] - VR_BOOL0);
        if (in->v.b[j] != (values[k] ? 1 : 0)) value_changed(in, BOOL_CAUS[j]);
        in->v.b[j] = values[k] ? 1 : 0;
    }
    return fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime)
{
    fmu_instance *in = (fmu_instance *)instance;
    const char *why = "step failed";
    int k;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!allowed(in, M_STEP, "fmi3DoStep")) return fmi3Error;
    if (eventHandlingNeeded != NULL) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation != NULL) *terminateSimulation = fmi3False;
    if (earlyReturn != NULL) *earlyReturn = fmi3False;
    if (lastSuccessfulTime != NULL) *lastSuccessfulTime = in->v.r[0];
    if (!(communicationStepSize > 0.0) || !isfinite(communicationStepSize))
        return refuse(in, fmi3Error, -1, "fmi3DoStep: communicationStepSize = %g must be finite and > 0",
                      communicationStepSize);
    if (!(fabs(currentCommunicationPoint - in->v.r[0]) <= 1e-9 * (1.0 + fabs(in->v.r[0]))))
        return refuse(in, fmi3Error, -1, "fmi3DoStep: currentCommunicationPoint = %.17g is not the FMU's time %.17g",
                      currentCommunicationPoint, in->v.r[0]);
    for (k = 1; k < N_REAL; ++k) /* an input outside its declared range: the step is discarded, nothing moves */
        if (REAL_CAUS[k] == CAUS_INPUT && !in_range(in->v.r[k], REAL_MIN[k], REAL_MAX[k], REAL_OPEN[k]))
            /* FMI 3.0 section 2.2.3: Discard leaves the FMU as before the call (Step Mode): the importer may set
               the input inside its range and step again, or terminate */
            return refuse(in, fmi3Discard, -1,
                          "fmi3DoStep at t = %.17g s: input %s = %.15g is outside its range [%.15g, %.15g]: step "
                          "discarded (the state stays at t)",
                          in->v.r[0], REAL_NAME[k], in->v.r[k], REAL_MIN[k], REAL_MAX[k]);
    refresh(in);
    if (model_step(in->priv, &in->v, communicationStepSize, &why) != 0)
        return refuse(in, fmi3Error, ST_ERROR, "fmi3DoStep at t = %.17g s: %s", in->v.r[0], why);
    in->v.r[0] = currentCommunicationPoint + communicationStepSize;
    in->outputs_stale = HAS_FEEDTHROUGH; /* a sampled controller samples again at the new time */
    if (lastSuccessfulTime != NULL) *lastSuccessfulTime = in->v.r[0];
    logmsg(in, fmi3OK, "fmi3DoStep: t = %.17g s", in->v.r[0]);
    return fmi3OK;
}

/* --- not supported by this co-simulation FMU (written from fmi3FunctionTypes.h) ----------------- */

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn; (void)instanceEnvironment; (void)logMessage; return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate, fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn; (void)instanceEnvironment; (void)logMessage; (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption; return NULL;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
     return fail((fmu_instance *)instance, "fmi3EnterEventMode: not supported by this co-simulation FMU");
}

fmi3Status fmi3GetFloat32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float32 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues; return fail((fmu_instance *)instance, "fmi3GetFloat32: not supported by this co-simulation FMU");
}

fmi3Status fmi3GetInt8(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Int8 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues; return fail((fmu_instance *)instance, "fmi3GetInt8: not supported by this co-simulation FMU");
}

fmi3Status fmi3GetUInt8(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt8 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues; return fail((fmu_instance *)instance, "fmi3GetUInt8: not supported by this co-simulation FMU");
}

fmi3Status fmi3GetInt16(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Int16 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues; return fail((fmu_instance *)instance, "fmi3GetInt16: not supported by this co-simulation FMU");
}

fmi3Status fmi3GetUInt16(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt16 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues; return fail((fmu_instance *)instance, "fmi3GetUInt16: not supported by this co-simulation FMU");
}

fmi3Status fmi3GetUInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt32 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues; return fail((fmu_instance *)instance, "fmi3GetUInt32: not supported by this co-simulation FMU");
}

fmi3Status fmi3GetInt64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Int64 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues; return fail((fmu_instance *)instance, "fmi3GetInt64: not supported by this co-simulation FMU");
}

fmi3Status fmi3GetUInt64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt64 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues; return fail((fmu_instance *)instance, "fmi3GetUInt64: not supported by this co-simulation FMU");
}

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3String values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues; return fail((fmu_instance *)instance, "fmi3GetString: not supported by this co-simulation FMU");
}

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)valueSizes; (void)values; (void)nValues; return fail((fmu_instance *)instance, "fmi3GetBinary: not supported by this co-simulation FMU");
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Clock values[])
{
    (void)valueReferences; (void)nValueReferences; (void)values; return fail((fmu_instance *)instance, "fmi3GetClock: not supported by this co-simulation FMU");
}

fmi3Status fmi3SetFloat32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float32 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues; return fail((fmu_instance *)instance, "fmi3SetFloat32: not supported by this co-simulation FMU");
}

fmi3Status fmi3SetInt8(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int8 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues; return fail((fmu_instance *)instance, "fmi3SetInt8: not supported by this co-simulation FMU");
}

fmi3Status fmi3SetUInt8(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt8 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues; return fail((fmu_instance *)instance, "fmi3SetUInt8: not supported by this co-simulation FMU");
}

fmi3Status fmi3SetInt16(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int16 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues; return fail((fmu_instance *)instance, "fmi3SetInt16: not supported by this co-simulation FMU");
}

fmi3Status fmi3SetUInt16(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt16 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues; return fail((fmu_instance *)instance, "fmi3SetUInt16: not supported by this co-simulation FMU");
}

fmi3Status fmi3SetUInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt32 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues; return fail((fmu_instance *)instance, "fmi3SetUInt32: not supported by this co-simulation FMU");
}

fmi3Status fmi3SetInt64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int64 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues; return fail((fmu_instance *)instance, "fmi3SetInt64: not supported by this co-simulation FMU");
}

fmi3Status fmi3SetUInt64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt64 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues; return fail((fmu_instance *)instance, "fmi3SetUInt64: not supported by this co-simulation FMU");
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3String values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues; return fail((fmu_instance *)instance, "fmi3SetString: not supported by this co-simulation FMU");
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)valueSizes; (void)values; (void)nValues; return fail((fmu_instance *)instance, "fmi3SetBinary: not supported by this co-simulation FMU");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Clock values[])
{
    (void)valueReferences; (void)nValueReferences; (void)values; return fail((fmu_instance *)instance, "fmi3SetClock: not supported by this co-simulation FMU");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference, size_t* nDependencies)
{
    (void)valueReference; (void)nDependencies; return fail((fmu_instance *)instance, "fmi3GetNumberOfVariableDependencies: not supported by this co-simulation FMU");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent, size_t elementIndicesOfDependent[], fmi3ValueReference independents[], size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[], size_t nDependencies)
{
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents; (void)dependencyKinds; (void)nDependencies; return fail((fmu_instance *)instance, "fmi3GetVariableDependencies: not supported by this co-simulation FMU");
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState* FMUState)
{
    (void)FMUState; return fail((fmu_instance *)instance, "fmi3GetFMUState: not supported by this co-simulation FMU");
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    (void)FMUState; return fail((fmu_instance *)instance, "fmi3SetFMUState: not supported by this co-simulation FMU");
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState* FMUState)
{
    (void)FMUState; return fail((fmu_instance *)instance, "fmi3FreeFMUState: not supported by this co-simulation FMU");
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t* size)
{
    (void)FMUState; (void)size; return fail((fmu_instance *)instance, "fmi3SerializedFMUStateSize: not supported by this co-simulation FMU");
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size)
{
    (void)FMUState; (void)serializedState; (void)size; return fail((fmu_instance *)instance, "fmi3SerializeFMUState: not supported by this co-simulation FMU");
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size, fmi3FMUState* FMUState)
{
    (void)serializedState; (void)size; (void)FMUState; return fail((fmu_instance *)instance, "fmi3DeserializeFMUState: not supported by this co-simulation FMU");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity; (void)nSensitivity; return fail((fmu_instance *)instance, "fmi3GetDirectionalDerivative: not supported by this co-simulation FMU");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity; (void)nSensitivity; return fail((fmu_instance *)instance, "fmi3GetAdjointDerivative: not supported by this co-simulation FMU");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance)
{
     return fail((fmu_instance *)instance, "fmi3EnterConfigurationMode: not supported by this co-simulation FMU");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance)
{
     return fail((fmu_instance *)instance, "fmi3ExitConfigurationMode: not supported by this co-simulation FMU");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences; (void)nValueReferences; (void)intervals; (void)qualifiers; return fail((fmu_instance *)instance, "fmi3GetIntervalDecimal: not supported by this co-simulation FMU");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions; (void)qualifiers; return fail((fmu_instance *)instance, "fmi3GetIntervalFraction: not supported by this co-simulation FMU");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float64 shifts[])
{
    (void)valueReferences; (void)nValueReferences; (void)shifts; return fail((fmu_instance *)instance, "fmi3GetShiftDecimal: not supported by this co-simulation FMU");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions; return fail((fmu_instance *)instance, "fmi3GetShiftFraction: not supported by this co-simulation FMU");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float64 intervals[])
{
    (void)valueReferences; (void)nValueReferences; (void)intervals; return fail((fmu_instance *)instance, "fmi3SetIntervalDecimal: not supported by this co-simulation FMU");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions; return fail((fmu_instance *)instance, "fmi3SetIntervalFraction: not supported by this co-simulation FMU");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float64 shifts[])
{
    (void)valueReferences; (void)nValueReferences; (void)shifts; return fail((fmu_instance *)instance, "fmi3SetShiftDecimal: not supported by this co-simulation FMU");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions; return fail((fmu_instance *)instance, "fmi3SetShiftFraction: not supported by this co-simulation FMU");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance)
{
     return fail((fmu_instance *)instance, "fmi3EvaluateDiscreteStates: not supported by this co-simulation FMU");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean* discreteStatesNeedUpdate, fmi3Boolean* terminateSimulation, fmi3Boolean* nominalsOfContinuousStatesChanged, fmi3Boolean* valuesOfContinuousStatesChanged, fmi3Boolean* nextEventTimeDefined, fmi3Float64* nextEventTime)
{
    (void)discreteStatesNeedUpdate; (void)terminateSimulation; (void)nominalsOfContinuousStatesChanged; (void)valuesOfContinuousStatesChanged; (void)nextEventTimeDefined; (void)nextEventTime; return fail((fmu_instance *)instance, "fmi3UpdateDiscreteStates: not supported by this co-simulation FMU");
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
     return fail((fmu_instance *)instance, "fmi3EnterContinuousTimeMode: not supported by this co-simulation FMU");
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean* enterEventMode, fmi3Boolean* terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation; return fail((fmu_instance *)instance, "fmi3CompletedIntegratorStep: not supported by this co-simulation FMU");
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    (void)time; return fail((fmu_instance *)instance, "fmi3SetTime: not supported by this co-simulation FMU");
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    (void)continuousStates; (void)nContinuousStates; return fail((fmu_instance *)instance, "fmi3SetContinuousStates: not supported by this co-simulation FMU");
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[], size_t nContinuousStates)
{
    (void)derivatives; (void)nContinuousStates; return fail((fmu_instance *)instance, "fmi3GetContinuousStateDerivatives: not supported by this co-simulation FMU");
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators)
{
    (void)eventIndicators; (void)nEventIndicators; return fail((fmu_instance *)instance, "fmi3GetEventIndicators: not supported by this co-simulation FMU");
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    (void)continuousStates; (void)nContinuousStates; return fail((fmu_instance *)instance, "fmi3GetContinuousStates: not supported by this co-simulation FMU");
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates)
{
    (void)nominals; (void)nContinuousStates; return fail((fmu_instance *)instance, "fmi3GetNominalsOfContinuousStates: not supported by this co-simulation FMU");
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t* nEventIndicators)
{
    (void)nEventIndicators; return fail((fmu_instance *)instance, "fmi3GetNumberOfEventIndicators: not supported by this co-simulation FMU");
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t* nContinuousStates)
{
    (void)nContinuousStates; return fail((fmu_instance *)instance, "fmi3GetNumberOfContinuousStates: not supported by this co-simulation FMU");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)orders; (void)values; (void)nValues; return fail((fmu_instance *)instance, "fmi3GetOutputDerivatives: not supported by this co-simulation FMU");
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference, fmi3Float64 activationTime)
{
    (void)clockReference; (void)activationTime; return fail((fmu_instance *)instance, "fmi3ActivateModelPartition: not supported by this co-simulation FMU");
}
