/*
 * Aero2Pitch: the Quanser Aero 2 pitch axis (yaw locked) as an FMI 2.0
 * co-simulation FMU, written by hand in C.
 *
 * Why hand-written: the project's Modelica model (twin/_fmu/Aero2Pitch.mo) can
 * only be exported where OpenModelica is installed, which the project machines
 * are not. The pythonfmu fallback runs twin/plant.py inside the host
 * interpreter, its step dominated by the pure-Python RK4 (docs/benchmarks.md,
 * "Twin"). This file stands in for the OpenModelica export: a native FMU with
 * no run-time dependency but libm.
 *
 * The physics lives in twin/plant.py. This file mirrors Aero2Plant.step() and
 * outputs() there operation for operation (same expressions, same evaluation
 * order, same RK4 with the same substep rule, Python's min/max semantics), so
 * its results are bit-for-bit those of the Python plant:
 * tests/twin/test_cfmu.py drives both with the same random inputs, parameters
 * and step sizes and asserts exact equality. Change the two together. It must
 * be compiled without -ffast-math and with -ffp-contract=off (a fused
 * multiply-add or a reassociation changes the last bits); sin() is libm's,
 * the very function Python's math.sin calls.
 *
 * The variable table (names, value references, start values, causalities)
 * is not written here: twin/exporters/c.py generates aero2pitch_model.h from
 * FMU_VARIABLES in twin/plant.py, the table the pythonfmu slave registers
 * and the model description is written from.
 *
 * Behaviour (FMI 2.0, section 4.2.4 state machine):
 *  - every fmi2Error is reported through the logger (always, whatever
 *    loggingOn says: the caller needs the reason) and leaves the instance in
 *    the error state, from which only getters, fmi2Reset and fmi2FreeInstance
 *    are accepted;
 *  - parameters are fixed: settable before fmi2ExitInitializationMode only;
 *  - fmi2ExitInitializationMode checks the parameters as Aero2Params and
 *    Aero2Plant do (finite and positive) and refuses others;
 *  - a doStep whose RK4 would evaluate sin() of an infinite pitch fails with
 *    fmi2Error and leaves the state as it was: there Python's math.sin raises
 *    ValueError('math domain error') and the Python plant keeps its state.
 *    Non-finite values the Python plant returns (NaN inputs or start values,
 *    overflow) are returned alike, with one fmi2Warning when the state first
 *    becomes non-finite.
 */

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "aero2pitch_model.h"

/* A step that would need more RK4 substeps than this is refused: the Python
 * plant would loop for hours (or overflow converting to int). */
#define A2_MAX_SUBSTEPS 1e8

typedef enum { ST_INSTANTIATED, ST_INIT, ST_STEP, ST_TERMINATED, ST_ERROR } State;

static const char *const STATE_NAME[] = {
    "the instantiated state", "initialization mode", "step mode", "the terminated state", "the error state",
};

static const char *const LOG_CATEGORIES[] = {"logStatusWarning", "logStatusError", "logAll"};
#define A2_N_CATEGORIES (sizeof LOG_CATEGORIES / sizeof LOG_CATEGORIES[0])

/* The constants of the RK4 right-hand side, hoisted as in Aero2Plant.step(). */
typedef struct {
    double km_r, inv_r, imax, kt_jr, kd_jr, thrust, dp_jp, ksp_jp, u_r, au;
} Rhs;

typedef struct {
    double v[A2_N_VARS]; /* every variable, indexed by value reference */
    double time;
    State state;
    int logging_on;
    int warned_nonfinite;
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
    /* the message goes as an argument: a '%' in it must not be read as a format */
    m->logger(m->env, m->name, status, category, "%s", buf);
}

static void log_msg(Model *m, fmi2Status status, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vlog(m, status, fmt, ap);
    va_end(ap);
}

/* Log an error, enter the error state, return fmi2Error. */
static fmi2Status fail(Model *m, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vlog(m, fmi2Error, fmt, ap);
    va_end(ap);
    m->state = ST_ERROR;
    return fmi2Error;
}

/* The shortest text that reads back as x, like Python's repr() (1e-05, 0.1, 2.0, nan, inf). */
static const char *repr(double x, char *buf, size_t size) {
    int p;
    if (isnan(x)) return "nan";
    if (isinf(x)) return x > 0 ? "inf" : "-inf";
    for (p = 1; p <= 17; p++) {
        snprintf(buf, size, "%.*g", p, x);
        if (strtod(buf, NULL) == x) break;
    }
    if (strpbrk(buf, ".e") == NULL && strlen(buf) + 3 <= size) strcat(buf, ".0");
    return buf;
}

/* A refused call in the error state: say so once more, stay there. */
static fmi2Status refuse_in_error(Model *m, const char *call) {
    log_msg(m, fmi2Error, "%s: the instance is in the error state (an earlier call failed); "
            "call fmi2Reset or fmi2FreeInstance", call);
    return fmi2Error;
}

/* -- the plant: twin/plant.py, line for line --------------------------------- */

/* Python's max(a, b) and min(a, b): the second argument wins only if strictly
 * greater (smaller), so NaN and signed zeros come out as in Python (fmax and
 * fmin differ there). */
static double py_max(double a, double b) { return b > a ? b : a; }
static double py_min(double a, double b) { return b < a ? b : a; }

/* outputs() of twin/plant.py: power [W] and the two armature currents [A]
 * (the energy is integrated in plant_step). */
static void publish_outputs(Model *m, double w0, double w1, double u) {
    const double *v = m->v;
    double i0, i1;
    u = py_min(py_max(u, -v[A2_VR_u_max]), v[A2_VR_u_max]);
    i0 = py_min(py_max((u - v[A2_VR_k_m] * w0) / v[A2_VR_R_m], -v[A2_VR_i_max]), v[A2_VR_i_max]);
    i1 = py_min(py_max((-u - v[A2_VR_k_m] * w1) / v[A2_VR_R_m], -v[A2_VR_i_max]), v[A2_VR_i_max]);
    m->v[A2_VR_power] = fabs(u * i0) + fabs(u * i1);
    m->v[A2_VR_i0] = i0;
    m->v[A2_VR_i1] = i1;
}

/* Aero2Plant.reset(theta0, omega0, u=u): rotors at rest, no energy drawn yet,
 * the outputs for the input's current (start) value. */
static void initial_state(Model *m) {
    m->v[A2_VR_theta] = m->v[A2_VR_theta0];
    m->v[A2_VR_omega] = m->v[A2_VR_omega0];
    m->v[A2_VR_w0] = 0.0;
    m->v[A2_VR_w1] = 0.0;
    m->v[A2_VR_energy] = 0.0;
    publish_outputs(m, 0.0, 0.0, m->v[A2_VR_u]);
}

/* rhs() inside Aero2Plant.step(): the four state derivatives and, in d[4], the
 * electrical power |u| (|i0| + |i1|) integrated into the step's energy.
 * Returns -1 where Python's math.sin raises ValueError (an infinite argument), else 0. */
static int rhs(const Rhs *k, double th, double om, double w0, double w1, double d[5]) {
    double i0, i1;
    if (isinf(th)) return -1;
    i0 = k->u_r - k->km_r * w0;
    i0 = i0 > k->imax ? k->imax : (i0 < -k->imax ? -k->imax : i0);
    i1 = -k->u_r - k->km_r * w1;
    i1 = i1 > k->imax ? k->imax : (i1 < -k->imax ? -k->imax : i1);
    d[0] = om;
    d[1] = k->thrust * (w0 * fabs(w0) - w1 * fabs(w1)) - k->dp_jp * om - k->ksp_jp * sin(th);
    d[2] = k->kt_jr * i0 - k->kd_jr * w0;
    d[3] = k->kt_jr * i1 - k->kd_jr * w1;
    d[4] = k->au * (fabs(i0) + fabs(i1));
    return 0;
}

/* Aero2Plant.step(u, dt) for a checked dt > 0: returns 0, or the 1-based
 * substep where sin() met an infinite pitch (the state is then unchanged). */
static long plant_step(Model *m, double u, double dt, long n) {
    const double *v = m->v;
    double h = dt / (double)n;
    double h2, h6, x0, x1, x2, x3, e = 0.0;
    double a[5], b[5], c[5], d[5];
    Rhs k;
    long s;
    u = py_min(py_max(u, -v[A2_VR_u_max]), v[A2_VR_u_max]);
    k.km_r = v[A2_VR_k_m] / v[A2_VR_R_m];
    k.inv_r = 1.0 / v[A2_VR_R_m];
    k.imax = v[A2_VR_i_max];
    k.kt_jr = v[A2_VR_k_t] / v[A2_VR_J_r];
    k.kd_jr = v[A2_VR_k_d] / v[A2_VR_J_r];
    k.thrust = v[A2_VR_D_t] * v[A2_VR_k_f] / v[A2_VR_J_p];
    k.dp_jp = v[A2_VR_D_p] / v[A2_VR_J_p];
    k.ksp_jp = v[A2_VR_K_sp] / v[A2_VR_J_p];
    k.u_r = u * k.inv_r;
    k.au = fabs(u);
    h2 = 0.5 * h;
    h6 = h / 6.0;
    x0 = v[A2_VR_theta];
    x1 = v[A2_VR_omega];
    x2 = v[A2_VR_w0];
    x3 = v[A2_VR_w1];
    for (s = 0; s < n; s++) {
        if (rhs(&k, x0, x1, x2, x3, a)
            || rhs(&k, x0 + h2 * a[0], x1 + h2 * a[1], x2 + h2 * a[2], x3 + h2 * a[3], b)
            || rhs(&k, x0 + h2 * b[0], x1 + h2 * b[1], x2 + h2 * b[2], x3 + h2 * b[3], c)
            || rhs(&k, x0 + h * c[0], x1 + h * c[1], x2 + h * c[2], x3 + h * c[3], d))
            return s + 1;
        x0 += h6 * (a[0] + 2.0 * (b[0] + c[0]) + d[0]);
        x1 += h6 * (a[1] + 2.0 * (b[1] + c[1]) + d[1]);
        x2 += h6 * (a[2] + 2.0 * (b[2] + c[2]) + d[2]);
        x3 += h6 * (a[3] + 2.0 * (b[3] + c[3]) + d[3]);
        e += h6 * (a[4] + 2.0 * (b[4] + c[4]) + d[4]);
    }
    m->v[A2_VR_theta] = x0;
    m->v[A2_VR_omega] = x1;
    m->v[A2_VR_w0] = x2;
    m->v[A2_VR_w1] = x3;
    m->v[A2_VR_energy] += e;
    publish_outputs(m, x2, x3, u);
    return 0;
}

/* Aero2Params.__post_init__ and Aero2Plant.__init__'s checks, same order, same words. */
static fmi2Status check_parameters(Model *m) {
    char buf[40];
    size_t j;
    for (j = 0; j < A2_N_PHYSICAL; j++) {
        double x = m->v[A2_PHYSICAL[j]];
        if (!isfinite(x) || x <= 0)
            return fail(m, "fmi2ExitInitializationMode: Aero2Params.%s must be a finite positive number, got %s",
                        A2_NAME[A2_PHYSICAL[j]], repr(x, buf, sizeof buf));
    }
    if (!(m->v[A2_VR_inner_step] > 0 && isfinite(m->v[A2_VR_inner_step])))
        return fail(m, "fmi2ExitInitializationMode: inner_step must be a positive number of seconds, got %s",
                    repr(m->v[A2_VR_inner_step], buf, sizeof buf));
    return fmi2OK;
}

static void to_start_values(Model *m) {
    memcpy(m->v, A2_START, sizeof m->v);
    m->time = 0.0;
    m->state = ST_INSTANTIATED;
    m->warned_nonfinite = 0;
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
        for (j = 0; j < A2_N_CATEGORIES; j++)
            if (categories[i] != NULL && strcmp(categories[i], LOG_CATEGORIES[j]) == 0) break;
        if (j == A2_N_CATEGORIES)
            return fail(m, "fmi2SetDebugLogging: unknown log category '%s' (known: logStatusWarning, "
                        "logStatusError, logAll)", categories[i] ? categories[i] : "(null)");
    }
    m->logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Model probe, *m;
    const char *name = instanceName ? instanceName : "Aero2Pitch";
    (void)fmuResourceLocation;
    (void)visible;
    memset(&probe, 0, sizeof probe);
    probe.name = (char *)name;
    if (functions != NULL) {
        probe.logger = functions->logger;
        probe.env = functions->componentEnvironment;
    }
    if (fmuType != fmi2CoSimulation) {
        log_msg(&probe, fmi2Error, "fmi2Instantiate: Aero2Pitch is a co-simulation FMU only "
                "(model exchange was requested)");
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, A2_GUID) != 0) {
        log_msg(&probe, fmi2Error, "fmi2Instantiate: GUID '%s' does not match this binary's '%s' "
                "(modelDescription.xml and binary from different builds)", fmuGUID ? fmuGUID : "(null)", A2_GUID);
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
        return fail(m, "fmi2SetupExperiment called in %s (allowed only after fmi2Instantiate or fmi2Reset)",
                    STATE_NAME[m->state]);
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
        return fail(m, "fmi2ExitInitializationMode called in %s (call fmi2EnterInitializationMode first)",
                    STATE_NAME[m->state]);
    if (check_parameters(m) != fmi2OK) return fmi2Error;
    initial_state(m);
    m->state = ST_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    Model *m = (Model *)c;
    if (m == NULL) return fmi2Error;
    if (m->state == ST_ERROR) return refuse_in_error(m, "fmi2Terminate");
    if (m->state == ST_INSTANTIATED)
        return fail(m, "fmi2Terminate called in %s (nothing was initialized)", STATE_NAME[m->state]);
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
        if (vr[i] >= A2_N_VARS)
            return fail(m, "fmi2GetReal: no Real variable with value reference %u (Aero2Pitch has 0 to %u)",
                        (unsigned)vr[i], (unsigned)(A2_N_VARS - 1));
    if (m->state == ST_INIT) initial_state(m); /* the initial unknowns, from the values set so far */
    for (i = 0; i < nvr; i++) value[i] = m->v[vr[i]];
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Model *m = (Model *)c;
    size_t i;
    if (m == NULL) return fmi2Error;
    if (m->state == ST_ERROR) return refuse_in_error(m, "fmi2SetReal");
    if (nvr > 0 && (vr == NULL || value == NULL)) return fail(m, "fmi2SetReal: vr or value is NULL");
    /* check all first: a refused call changes nothing */
    for (i = 0; i < nvr; i++) {
        unsigned r = (unsigned)vr[i];
        if (r >= A2_N_VARS)
            return fail(m, "fmi2SetReal: no Real variable with value reference %u (Aero2Pitch has 0 to %u)",
                        r, (unsigned)(A2_N_VARS - 1));
        if (A2_CAUSALITY[r] == A2_OUTPUT)
            return fail(m, "fmi2SetReal: '%s' (value reference %u) is an output and cannot be set", A2_NAME[r], r);
        if (A2_CAUSALITY[r] == A2_PARAMETER && m->state != ST_INSTANTIATED && m->state != ST_INIT)
            return fail(m, "fmi2SetReal: '%s' (value reference %u) is a fixed parameter and cannot be set in %s; "
                        "set it before fmi2ExitInitializationMode (after fmi2Reset)", A2_NAME[r], r,
                        STATE_NAME[m->state]);
        if (m->state == ST_TERMINATED)
            return fail(m, "fmi2SetReal: '%s' cannot be set in %s (call fmi2Reset first)", A2_NAME[r],
                        STATE_NAME[m->state]);
    }
    for (i = 0; i < nvr; i++) m->v[vr[i]] = value[i];
    return fmi2OK;
}

static fmi2Status no_variables(Model *m, const char *call, const char *type, size_t nvr,
                               const fmi2ValueReference vr[]) {
    if (m == NULL) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    if (m->state == ST_ERROR) return refuse_in_error(m, call);
    return fail(m, "%s: Aero2Pitch has no %s variables (value reference %u)", call, type,
                vr ? (unsigned)vr[0] : 0u);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    (void)value;
    return no_variables((Model *)c, "fmi2GetInteger", "Integer", nvr, vr);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    (void)value;
    return no_variables((Model *)c, "fmi2GetBoolean", "Boolean", nvr, vr);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)value;
    return no_variables((Model *)c, "fmi2GetString", "String", nvr, vr);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    (void)value;
    return no_variables((Model *)c, "fmi2SetInteger", "Integer", nvr, vr);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    (void)value;
    return no_variables((Model *)c, "fmi2SetBoolean", "Boolean", nvr, vr);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)value;
    return no_variables((Model *)c, "fmi2SetString", "String", nvr, vr);
}

/* -- capabilities this FMU does not declare ------------------------------------ */

static fmi2Status unsupported(fmi2Component c, const char *call, const char *capability) {
    Model *m = (Model *)c;
    if (m == NULL) return fmi2Error;
    if (m->state == ST_ERROR) return refuse_in_error(m, call);
    return fail(m, "%s is not supported (modelDescription.xml: %s=\"false\")", call, capability);
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
    (void)s;
    return unsupported(c, "fmi2GetFMUstate", "canGetAndSetFMUstate");
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
    (void)s;
    return unsupported(c, "fmi2SetFMUstate", "canGetAndSetFMUstate");
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) {
    (void)s;
    return unsupported(c, "fmi2FreeFMUstate", "canGetAndSetFMUstate");
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size) {
    (void)s;
    (void)size;
    return unsupported(c, "fmi2SerializedFMUstateSize", "canSerializeFMUstate");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte bytes[], size_t size) {
    (void)s;
    (void)bytes;
    (void)size;
    return unsupported(c, "fmi2SerializeFMUstate", "canSerializeFMUstate");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *s) {
    (void)bytes;
    (void)size;
    (void)s;
    return unsupported(c, "fmi2DeSerializeFMUstate", "canSerializeFMUstate");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    return unsupported(c, "fmi2GetDirectionalDerivative", "providesDirectionalDerivative");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives", "canInterpolateInputs");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder > 0");
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    return unsupported(c, "fmi2CancelStep", "asynchronous doStep (it never returns fmi2Pending)");
}

/* -- co-simulation ------------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentCommunicationPoint) {
    Model *m = (Model *)c;
    char b1[40], b2[40];
    double dt = communicationStepSize, q;
    long n, bad;
    (void)noSetFMUStatePriorToCurrentCommunicationPoint;
    if (m == NULL) return fmi2Error;
    if (m->state == ST_ERROR) return refuse_in_error(m, "fmi2DoStep");
    if (m->state != ST_STEP)
        return fail(m, "fmi2DoStep called in %s (call fmi2ExitInitializationMode first)", STATE_NAME[m->state]);
    if (!(dt > 0) || !isfinite(dt))
        return fail(m, "fmi2DoStep: step size must be positive and finite, got %s (at t = %.9g s)",
                    repr(dt, b1, sizeof b1), currentCommunicationPoint);
    /* n = max(1, math.ceil(dt / self.inner_step - 1e-9)) */
    q = ceil(dt / m->v[A2_VR_inner_step] - 1e-9);
    if (!(q <= A2_MAX_SUBSTEPS))
        return fail(m, "fmi2DoStep: a step of %s s at inner_step = %s s needs %.3g RK4 substeps, more than %.0g; "
                    "raise inner_step or shorten the step", repr(dt, b1, sizeof b1),
                    repr(m->v[A2_VR_inner_step], b2, sizeof b2), q, A2_MAX_SUBSTEPS);
    n = q < 1 ? 1 : (long)q;
    bad = plant_step(m, m->v[A2_VR_u], dt, n);
    if (bad)
        return fail(m, "fmi2DoStep: the state diverged: sin(theta) of an infinite pitch in RK4 substep %ld of %ld "
                    "of the step from t = %.9g s (math domain error, where the Python plant raises ValueError); "
                    "check the parameters", bad, n, m->time);
    m->time += dt;
    if (!m->warned_nonfinite && !(isfinite(m->v[A2_VR_theta]) && isfinite(m->v[A2_VR_omega])
                                  && isfinite(m->v[A2_VR_w0]) && isfinite(m->v[A2_VR_w1]))) {
        m->warned_nonfinite = 1;
        log_msg(m, fmi2Warning, "fmi2DoStep: the state is not finite at t = %.9g s (theta = %s); "
                "check the parameters and the input", m->time, repr(m->v[A2_VR_theta], b2, sizeof b2));
        return fmi2Warning;
    }
    return fmi2OK;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)c;
    (void)s;
    (void)value;
    return fmi2Discard; /* no asynchronous step: no status to report */
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    Model *m = (Model *)c;
    if (m == NULL || value == NULL || s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = m->time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)c;
    (void)s;
    (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)c;
    (void)s;
    (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)c;
    (void)s;
    (void)value;
    return fmi2Discard;
}
