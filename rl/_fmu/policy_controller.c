/*
 * PolicyController: a trial's deterministic PPO policy as an FMI 2.0
 * co-simulation FMU, in C (no Python, no ONNX runtime: libm only).
 *
 * The network is not written here: rl/export_fmu.py generates
 * policy_network.c (included below) from the trial's saved policy: the
 * weights as C arrays (the float32 values, exact in double), the
 * VecNormalize statistics, the activation and the variable table. What it
 * computes (docs/rl.md, "Export"), in double:
 *
 *   x   = clip((obs - mean) / std, -clip_obs, clip_obs)   (where the trial normalized)
 *   x   = (double)(float)x                                 (SB3 feeds the network float32)
 *   h   = act(W_k h + b_k) for each hidden layer, mean = W_out h + b_out
 *   u   = u_max * clip(mean, low, high)                    [V]
 *
 * obs is the env's observation vector (twin.env.observation_layout): each
 * entry is a Real input named after it, except the observed reward weights
 * (alpha, wear_weight), which are tunable parameters holding the weight in
 * [0, 1]; their entry is 2 w - 1 rounded to float32, as the env makes it.
 *
 * Timing: the output u is computed from the inputs at
 * fmi2ExitInitializationMode and at every fmi2DoStep (from the inputs set
 * before that call, the values at its communication point), and held
 * until the next. A discrete controller sampled at each step: a master sets
 * the observation at t, calls fmi2DoStep(t, dt) and applies u over [t, t + dt).
 *
 * Errors (fmi2Error, reported through the logger whatever loggingOn says)
 * leave the instance in the error state, from which only getters, fmi2Reset
 * and fmi2FreeInstance are accepted: a non-finite input at a step, a weight
 * outside [0, 1], calls out of the FMI 2.0 state machine's order.
 */

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define PC_INPUT 0
#define PC_PARAMETER 1
#define PC_OUTPUT 2

#include "policy_network.c"

typedef enum { ST_INSTANTIATED, ST_INIT, ST_STEP, ST_TERMINATED, ST_ERROR } State;

static const char *const STATE_NAME[] = {
    "the instantiated state", "initialization mode", "step mode", "the terminated state", "the error state",
};

static const char *const LOG_CATEGORIES[] = {"logStatusWarning", "logStatusError", "logAll"};
#define PC_N_CATEGORIES (sizeof LOG_CATEGORIES / sizeof LOG_CATEGORIES[0])

typedef struct {
    double v[PC_N_VARS]; /* every variable, indexed by value reference */
    double time;
    State state;
    int logging_on;
    char *name;
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
} Model;

/* -- messages ---------------------------------------------------------------- */

static void vlog(Model *m, fmi2Status status, const char *fmt, va_list ap) {
    char buf[1024];
    const char *category = status == fmi2Warning ? "logStatusWarning" : "logStatusError";
    if (m == NULL || m->logger == NULL) return;
    if (status == fmi2OK && !m->logging_on) return;
    vsnprintf(buf, sizeof buf, fmt, ap);
    m->logger(m->env, m->name, status, category, "%s", buf);
}

static void log_msg(Model *m, fmi2Status status, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vlog(m, status, fmt, ap);
    va_end(ap);
}

static fmi2Status fail(Model *m, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vlog(m, fmi2Error, fmt, ap);
    va_end(ap);
    m->state = ST_ERROR;
    return fmi2Error;
}

static fmi2Status refuse_in_error(Model *m, const char *call) {
    log_msg(m, fmi2Error, "%s: the instance is in the error state (an earlier call failed); "
            "call fmi2Reset or fmi2FreeInstance", call);
    return fmi2Error;
}

/* -- the policy ---------------------------------------------------------------- */

static double clip(double x, double lo, double hi) { return x < lo ? lo : (x > hi ? hi : x); }

/* The voltage of observation obs[PC_N_OBS]. */
static double policy_u(const double *obs) {
    double buf_a[PC_MAX_WIDTH], buf_b[PC_MAX_WIDTH];
    double *x = buf_a, *y = buf_b, *t;
    int i, j, k;
    for (i = 0; i < PC_N_OBS; i++)
        /* rounded to float32 like SB3's network input (VecNormalize returns float32) */
        x[i] = (double)(float)(PC_NORMALIZE ? clip((obs[i] - PC_OBS_MEAN[i]) / PC_OBS_STD[i], -PC_CLIP_OBS,
                                                   PC_CLIP_OBS)
                                            : obs[i]);
    for (k = 0; k < PC_N_LAYERS; k++) {
        const int n_in = PC_WIDTH[k], n_out = PC_WIDTH[k + 1];
        const double *w = PC_W[k], *b = PC_B[k];
        for (i = 0; i < n_out; i++) {
            double s = 0.0;
            for (j = 0; j < n_in; j++) s += w[i * n_in + j] * x[j];
            s += b[i];
            y[i] = k < PC_N_LAYERS - 1 ? pc_activation(s) : s;
        }
        t = x, x = y, y = t;
    }
    return PC_U_MAX * clip(x[0], PC_ACTION_LOW, PC_ACTION_HIGH);
}

/* Observation from the variables; returns the index of a non-finite entry, or -1. */
static int observation(const Model *m, double *obs) {
    int i;
    for (i = 0; i < PC_N_OBS; i++) {
        const double v = m->v[PC_OBS_VR[i]];
        obs[i] = PC_CAUSALITY[PC_OBS_VR[i]] == PC_PARAMETER ? (double)(float)(2.0 * v - 1.0) : v;
        if (!isfinite(obs[i])) return i;
    }
    return -1;
}

static fmi2Status update(Model *m, const char *call) {
    double obs[PC_N_OBS];
    const int bad = observation(m, obs);
    if (bad >= 0)
        return fail(m, "%s: '%s' is not finite at t = %.17g", call, PC_NAME[PC_OBS_VR[bad]], m->time);
    m->v[PC_VR_U] = policy_u(obs);
    return fmi2OK;
}

static void to_start_values(Model *m) {
    memcpy(m->v, PC_START, sizeof m->v);
    m->time = 0.0;
    m->state = ST_INSTANTIATED;
}

/* -- FMI 2.0: common functions ------------------------------------------------ */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    Model *m = (Model *)c;
    size_t i, j;
    if (m == NULL) return fmi2Error;
    if (m->state == ST_ERROR) return refuse_in_error(m, "fmi2SetDebugLogging");
    if (nCategories > 0 && categories == NULL) return fail(m, "fmi2SetDebugLogging: categories is NULL");
    for (i = 0; i < nCategories; i++) {
        for (j = 0; j < PC_N_CATEGORIES; j++)
            if (categories[i] != NULL && strcmp(categories[i], LOG_CATEGORIES[j]) == 0) break;
        if (j == PC_N_CATEGORIES)
            return fail(m, "fmi2SetDebugLogging: unknown log category '%s'", categories[i] ? categories[i] : "(null)");
    }
    m->logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Model probe, *m;
    const char *name = instanceName ? instanceName : PC_MODEL_NAME;
    (void)fmuResourceLocation;
    (void)visible;
    memset(&probe, 0, sizeof probe);
    probe.name = (char *)name;
    if (functions != NULL) {
        probe.logger = functions->logger;
        probe.env = functions->componentEnvironment;
    }
    if (fmuType != fmi2CoSimulation) {
        log_msg(&probe, fmi2Error, "fmi2Instantiate: %s is a co-simulation FMU only", PC_MODEL_NAME);
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, PC_GUID) != 0) {
        log_msg(&probe, fmi2Error, "fmi2Instantiate: GUID '%s' does not match this binary's '%s'",
                fmuGUID ? fmuGUID : "(null)", PC_GUID);
        return NULL;
    }
    m = (Model *)calloc(1, sizeof *m);
    if (m != NULL) m->name = (char *)malloc(strlen(name) + 1);
    if (m == NULL || m->name == NULL) {
        log_msg(&probe, fmi2Error, "fmi2Instantiate: out of memory");
        free(m);
        return NULL;
    }
    strcpy(m->name, name);
    m->logger = probe.logger;
    m->env = probe.env;
    m->logging_on = loggingOn ? 1 : 0;
    to_start_values(m);
    return m;
}

void fmi2FreeInstance(fmi2Component c) {
    Model *m = (Model *)c;
    if (m == NULL) return;
    free(m->name);
    free(m);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Model *m = (Model *)c;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (m == NULL) return fmi2Error;
    if (m->state == ST_ERROR) return refuse_in_error(m, "fmi2SetupExperiment");
    if (m->state != ST_INSTANTIATED)
        return fail(m, "fmi2SetupExperiment called in %s", STATE_NAME[m->state]);
    if (!isfinite(startTime)) return fail(m, "fmi2SetupExperiment: startTime must be finite");
    m->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Model *m = (Model *)c;
    if (m == NULL) return fmi2Error;
    if (m->state == ST_ERROR) return refuse_in_error(m, "fmi2EnterInitializationMode");
    if (m->state != ST_INSTANTIATED)
        return fail(m, "fmi2EnterInitializationMode called in %s (call fmi2Reset first)", STATE_NAME[m->state]);
    m->state = ST_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Model *m = (Model *)c;
    if (m == NULL) return fmi2Error;
    if (m->state == ST_ERROR) return refuse_in_error(m, "fmi2ExitInitializationMode");
    if (m->state != ST_INIT)
        return fail(m, "fmi2ExitInitializationMode called in %s", STATE_NAME[m->state]);
    if (update(m, "fmi2ExitInitializationMode") != fmi2OK) return fmi2Error;
    m->state = ST_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    Model *m = (Model *)c;
    if (m == NULL) return fmi2Error;
    if (m->state == ST_ERROR) return refuse_in_error(m, "fmi2Terminate");
    if (m->state == ST_INSTANTIATED) return fail(m, "fmi2Terminate called in %s", STATE_NAME[m->state]);
    m->state = ST_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Model *m = (Model *)c;
    if (m == NULL) return fmi2Error;
    to_start_values(m);
    return fmi2OK;
}

/* -- values ----------------------------------------------------------------- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Model *m = (Model *)c;
    size_t i;
    if (m == NULL) return fmi2Error;
    if (nvr > 0 && (vr == NULL || value == NULL)) return fail(m, "fmi2GetReal: vr or value is NULL");
    for (i = 0; i < nvr; i++)
        if (vr[i] >= PC_N_VARS)
            return fail(m, "fmi2GetReal: no Real variable with value reference %u", (unsigned)vr[i]);
    if (m->state == ST_INIT) {
        /* the initial unknown u, from the values set so far (a non-finite one: NaN, no error yet) */
        double obs[PC_N_OBS];
        m->v[PC_VR_U] = observation(m, obs) < 0 ? policy_u(obs) : NAN;
    }
    for (i = 0; i < nvr; i++) value[i] = m->v[vr[i]];
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Model *m = (Model *)c;
    size_t i;
    if (m == NULL) return fmi2Error;
    if (m->state == ST_ERROR) return refuse_in_error(m, "fmi2SetReal");
    if (nvr > 0 && (vr == NULL || value == NULL)) return fail(m, "fmi2SetReal: vr or value is NULL");
    if (m->state == ST_TERMINATED) return fail(m, "fmi2SetReal called in %s", STATE_NAME[m->state]);
    for (i = 0; i < nvr; i++) { /* check all first: a refused call changes nothing */
        const unsigned r = (unsigned)vr[i];
        if (r >= PC_N_VARS) return fail(m, "fmi2SetReal: no Real variable with value reference %u", r);
        if (PC_CAUSALITY[r] == PC_OUTPUT)
            return fail(m, "fmi2SetReal: '%s' is an output and cannot be set", PC_NAME[r]);
        if (PC_CAUSALITY[r] == PC_PARAMETER && !(value[i] >= 0.0 && value[i] <= 1.0))
            return fail(m, "fmi2SetReal: the weight '%s' must lie in [0, 1], got %.17g", PC_NAME[r], value[i]);
    }
    for (i = 0; i < nvr; i++) m->v[vr[i]] = value[i];
    return fmi2OK;
}

static fmi2Status no_variables(Model *m, const char *call, size_t nvr) {
    if (m == NULL) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    return fail(m, "%s: %s has Real variables only", call, PC_MODEL_NAME);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    (void)vr, (void)value;
    return no_variables((Model *)c, "fmi2GetInteger", nvr);
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    (void)vr, (void)value;
    return no_variables((Model *)c, "fmi2GetBoolean", nvr);
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)vr, (void)value;
    return no_variables((Model *)c, "fmi2GetString", nvr);
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    (void)vr, (void)value;
    return no_variables((Model *)c, "fmi2SetInteger", nvr);
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    (void)vr, (void)value;
    return no_variables((Model *)c, "fmi2SetBoolean", nvr);
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)vr, (void)value;
    return no_variables((Model *)c, "fmi2SetString", nvr);
}

/* -- capabilities this FMU does not have ---------------------------------------- */

static fmi2Status unsupported(fmi2Component c, const char *call) {
    Model *m = (Model *)c;
    if (m == NULL) return fmi2Error;
    log_msg(m, fmi2Error, "%s: not supported by %s", call, PC_MODEL_NAME);
    return fmi2Error;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
    (void)s;
    return unsupported(c, "fmi2GetFMUstate");
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
    (void)s;
    return unsupported(c, "fmi2SetFMUstate");
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) {
    (void)s;
    return unsupported(c, "fmi2FreeFMUstate");
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size) {
    (void)s, (void)size;
    return unsupported(c, "fmi2SerializedFMUstateSize");
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte bytes[], size_t size) {
    (void)s, (void)bytes, (void)size;
    return unsupported(c, "fmi2SerializeFMUstate");
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *s) {
    (void)bytes, (void)size, (void)s;
    return unsupported(c, "fmi2DeSerializeFMUstate");
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives");
}
fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep"); }

/* -- stepping ------------------------------------------------------------------ */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Model *m = (Model *)c;
    fmi2Status status;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (m == NULL) return fmi2Error;
    if (m->state == ST_ERROR) return refuse_in_error(m, "fmi2DoStep");
    if (m->state != ST_STEP) return fail(m, "fmi2DoStep called in %s", STATE_NAME[m->state]);
    if (!(communicationStepSize >= 0.0) || !isfinite(currentCommunicationPoint))
        return fail(m, "fmi2DoStep: bad communication point %.17g or step size %.17g", currentCommunicationPoint,
                    communicationStepSize);
    m->time = currentCommunicationPoint;
    status = update(m, "fmi2DoStep");
    if (status != fmi2OK) return status;
    m->time = currentCommunicationPoint + communicationStepSize;
    return fmi2OK;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s, (void)value;
    return unsupported(c, "fmi2GetStatus");
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    Model *m = (Model *)c;
    if (m == NULL || value == NULL) return fmi2Error;
    if (s != fmi2LastSuccessfulTime) return unsupported(c, "fmi2GetRealStatus");
    *value = m->time;
    return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s, (void)value;
    return unsupported(c, "fmi2GetIntegerStatus");
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)s, (void)value;
    return unsupported(c, "fmi2GetBooleanStatus");
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s, (void)value;
    return unsupported(c, "fmi2GetStringStatus");
}
