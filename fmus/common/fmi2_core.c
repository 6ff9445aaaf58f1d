/*
 * mtaps shared FMI 2.0 Co-Simulation core: state machine, GUID check,
 * get/set with causality/variability/range checks, FMU state save/restore and
 * serialization, logging through the importer's callback. Every fmi2*
 * function of the standard is exported; calls that a Co-Simulation-only FMU
 * does not support return fmi2Error with a log line.
 *
 * No allocation happens outside fmi2Instantiate and the FMU-state functions
 * (both through the importer's allocateMemory), so fmi2DoStep never allocates.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#define CORE_VARIABLE_TABLE
#include "fmi2_core.h"

/* ---- states of the FMI 2.0 Co-Simulation state machine ------------------ */
#define ST_INSTANTIATED 1u
#define ST_INIT 2u
#define ST_STEP 4u
#define ST_TERMINATED 8u
#define ST_ERROR 16u
#define ST_ANY (ST_INSTANTIATED | ST_INIT | ST_STEP | ST_TERMINATED | ST_ERROR)

#define STATE_MAGIC "mtaps-fmu-state-1"

typedef struct {
    char magic[sizeof(STATE_MAGIC)];
    char guid[sizeof(MODEL_GUID)];
    unsigned state;
    ModelValues v;
} SavedState;

void core_log(const ModelInstance *m, fmi2Status status, const char *fmt, ...) {
    char message[512];
    va_list args;
    const char *category;
    if (!m || !m->cb.logger) return;
    if (status == fmi2OK && !m->logging_on) return;
    va_start(args, fmt);
    vsnprintf(message, sizeof message, fmt, args);
    va_end(args);
    category = status == fmi2OK ? "logAll" : (status == fmi2Warning ? "logStatusWarning" : "logStatusError");
    m->cb.logger(m->cb.componentEnvironment, m->instance_name ? m->instance_name : "?", status,
                 category, "%s", message);
}

/* Call-sequence guard: log and refuse a call made in the wrong state. */
static int allowed(ModelInstance *m, unsigned states, const char *function) {
    if (!m) return 0;
    if (m->state & states) return 1;
    core_log(m, fmi2Error, "%s: illegal call in the current state (%u)", function, m->state);
    return 0;
}

static fmi2Status unsupported(fmi2Component c, const char *function) {
    core_log((ModelInstance *)c, fmi2Error, "%s is not supported by %s (Co-Simulation only)",
             function, MODEL_NAME);
    return fmi2Error;
}

static void set_start_values(ModelInstance *m) {
    size_t k;
    for (k = 0; k < N_VARIABLES; ++k) {
        m->v.real[k] = 0.0;
        m->v.integer[k] = 0;
        if (core_variables[k].type == CORE_REAL) {
            m->v.real[k] = core_variables[k].start;
        } else {
            m->v.integer[k] = (fmi2Integer)core_variables[k].start;
        }
    }
    m->v.time = 0.0;
    m->dirty = 1;
}

static void ensure_calculated(ModelInstance *m) {
    if (m->dirty && (m->state & (ST_INIT | ST_STEP))) {
        model_calculate(m);
        m->dirty = 0;
    }
}

/* ---- inquiry, logging ---------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    ModelInstance *m = (ModelInstance *)c;
    size_t k;
    if (!allowed(m, ST_ANY, "fmi2SetDebugLogging")) return fmi2Error;
    for (k = 0; k < nCategories; ++k) {
        const char *cat = categories ? categories[k] : NULL;
        if (!cat || (strcmp(cat, "logAll") && strcmp(cat, "logStatusWarning") &&
                     strcmp(cat, "logStatusError"))) {
            core_log(m, fmi2Error, "fmi2SetDebugLogging: unknown log category '%s'",
                     cat ? cat : "(null)");
            return fmi2Error;
        }
    }
    m->logging_on = loggingOn;
    return fmi2OK;
}

/* ---- creation, destruction ----------------------------------------------- */

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    ModelInstance *m;
    size_t n;
    (void)fmuResourceLocation;
    (void)visible;
    if (!functions || !functions->allocateMemory || !functions->freeMemory) return NULL;
    if (!instanceName || !instanceName[0]) instanceName = MODEL_NAME;
    m = (ModelInstance *)functions->allocateMemory(1, sizeof(ModelInstance));
    if (!m) return NULL;
    memset(m, 0, sizeof *m);
    m->cb = *functions;
    m->logging_on = loggingOn;
    n = strlen(instanceName) + 1;
    m->instance_name = (char *)functions->allocateMemory(n, 1);
    if (!m->instance_name) {
        functions->freeMemory(m);
        return NULL;
    }
    memcpy(m->instance_name, instanceName, n);
    if (fmuType != fmi2CoSimulation) {
        core_log(m, fmi2Error, "fmi2Instantiate: %s supports Co-Simulation only", MODEL_NAME);
        goto fail;
    }
    if (!fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0) {
        core_log(m, fmi2Error, "fmi2Instantiate: GUID '%s' does not match %s's GUID '%s'",
                 fmuGUID ? fmuGUID : "(null)", MODEL_NAME, MODEL_GUID);
        goto fail;
    }
    set_start_values(m);
    m->state = ST_INSTANTIATED;
    core_log(m, fmi2OK, "fmi2Instantiate: %s instantiated", MODEL_NAME);
    return m;
fail:
    functions->freeMemory(m->instance_name);
    functions->freeMemory(m);
    return NULL;
}

void fmi2FreeInstance(fmi2Component c) {
    ModelInstance *m = (ModelInstance *)c;
    fmi2CallbackFreeMemory free_memory;
    if (!m) return;
    free_memory = m->cb.freeMemory;
    free_memory(m->instance_name);
    free_memory(m);
}

/* ---- initialization, termination ---------------------------------------- */

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined,
                               fmi2Real stopTime) {
    ModelInstance *m = (ModelInstance *)c;
    (void)toleranceDefined;
    (void)tolerance;
    if (!allowed(m, ST_INSTANTIATED, "fmi2SetupExperiment")) return fmi2Error;
    if (!isfinite(startTime) || (stopTimeDefined && !(stopTime >= startTime))) {
        core_log(m, fmi2Error, "fmi2SetupExperiment: invalid start time %g / stop time %g",
                 startTime, stopTime);
        return fmi2Error;
    }
    m->v.time = startTime;
    m->stop_time = stopTime;
    m->stop_time_defined = stopTimeDefined;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    ModelInstance *m = (ModelInstance *)c;
    if (!allowed(m, ST_INSTANTIATED, "fmi2EnterInitializationMode")) return fmi2Error;
    m->state = ST_INIT;
    m->dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    ModelInstance *m = (ModelInstance *)c;
    const char *problem;
    if (!allowed(m, ST_INIT, "fmi2ExitInitializationMode")) return fmi2Error;
    problem = model_check_parameters(m);
    if (problem) {
        core_log(m, fmi2Error, "fmi2ExitInitializationMode: %s", problem);
        m->state = ST_ERROR;
        return fmi2Error;
    }
    m->state = ST_STEP;
    m->dirty = 1;
    ensure_calculated(m);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    ModelInstance *m = (ModelInstance *)c;
    if (!allowed(m, ST_INIT | ST_STEP, "fmi2Terminate")) return fmi2Error;
    m->state = ST_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    ModelInstance *m = (ModelInstance *)c;
    if (!allowed(m, ST_ANY, "fmi2Reset")) return fmi2Error;
    set_start_values(m);
    m->stop_time_defined = fmi2False;
    m->state = ST_INSTANTIATED;
    return fmi2OK;
}

/* ---- get / set ----------------------------------------------------------- */

#define GET_STATES (ST_INIT | ST_STEP | ST_TERMINATED | ST_ERROR)
#define SET_STATES (ST_INSTANTIATED | ST_INIT | ST_STEP)

static int check_vr(ModelInstance *m, fmi2ValueReference vr, CoreType type,
                    const char *function) {
    if (vr >= N_VARIABLES || core_variables[vr].type != type) {
        core_log(m, fmi2Error, "%s: unknown value reference %u", function, (unsigned)vr);
        return 0;
    }
    return 1;
}

/* May variable `vr` be set to `value` now? Logs the reason when it may not. */
static int settable(ModelInstance *m, fmi2ValueReference vr, double value, const char *function) {
    const CoreVariable *var = &core_variables[vr];
    if (var->causality == CORE_OUTPUT || var->causality == CORE_LOCAL ||
        var->variability == CORE_CONSTANT) {
        core_log(m, fmi2Error, "%s: '%s' cannot be set (it is computed by the FMU)", function,
                 var->name);
        return 0;
    }
    if (var->causality == CORE_PARAMETER) {
        if (var->variability == CORE_FIXED && !(m->state & (ST_INSTANTIATED | ST_INIT))) {
            core_log(m, fmi2Error, "%s: fixed parameter '%s' can only be set before initialization ends",
                     function, var->name);
            return 0;
        }
        if ((var->has_min && !(value >= var->min)) || (var->has_max && !(value <= var->max)) ||
            !isfinite(value)) {
            core_log(m, fmi2Error, "%s: parameter '%s' = %g is outside [%g, %g]; value not set",
                     function, var->name, value, var->has_min ? var->min : -INFINITY,
                     var->has_max ? var->max : INFINITY);
            return 0;
        }
    }
    return 1;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    ModelInstance *m = (ModelInstance *)c;
    size_t k;
    if (!allowed(m, GET_STATES, "fmi2GetReal")) return fmi2Error;
    if (nvr > 0 && (!vr || !value)) return fmi2Error;
    for (k = 0; k < nvr; ++k)
        if (!check_vr(m, vr[k], CORE_REAL, "fmi2GetReal")) return fmi2Error;
    ensure_calculated(m);
    for (k = 0; k < nvr; ++k) value[k] = m->v.real[vr[k]];
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    ModelInstance *m = (ModelInstance *)c;
    size_t k;
    if (!allowed(m, GET_STATES, "fmi2GetInteger")) return fmi2Error;
    if (nvr > 0 && (!vr || !value)) return fmi2Error;
    for (k = 0; k < nvr; ++k)
        if (!check_vr(m, vr[k], CORE_INTEGER, "fmi2GetInteger")) return fmi2Error;
    ensure_calculated(m);
    for (k = 0; k < nvr; ++k) value[k] = m->v.integer[vr[k]];
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    ModelInstance *m = (ModelInstance *)c;
    size_t k;
    if (!allowed(m, SET_STATES, "fmi2SetReal")) return fmi2Error;
    if (nvr > 0 && (!vr || !value)) return fmi2Error;
    for (k = 0; k < nvr; ++k) /* all or nothing */
        if (!check_vr(m, vr[k], CORE_REAL, "fmi2SetReal") ||
            !settable(m, vr[k], value[k], "fmi2SetReal"))
            return fmi2Error;
    for (k = 0; k < nvr; ++k) m->v.real[vr[k]] = value[k];
    m->dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    ModelInstance *m = (ModelInstance *)c;
    size_t k;
    if (!allowed(m, SET_STATES, "fmi2SetInteger")) return fmi2Error;
    if (nvr > 0 && (!vr || !value)) return fmi2Error;
    for (k = 0; k < nvr; ++k)
        if (!check_vr(m, vr[k], CORE_INTEGER, "fmi2SetInteger") ||
            !settable(m, vr[k], (double)value[k], "fmi2SetInteger"))
            return fmi2Error;
    for (k = 0; k < nvr; ++k) m->v.integer[vr[k]] = value[k];
    m->dirty = 1;
    return fmi2OK;
}

/* The models have no Boolean or String variables: only empty requests succeed. */
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    (void)vr;
    (void)value;
    if (!allowed((ModelInstance *)c, GET_STATES, "fmi2GetBoolean")) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    core_log((ModelInstance *)c, fmi2Error, "fmi2GetBoolean: unknown value reference %u",
             (unsigned)vr[0]);
    return fmi2Error;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    (void)value;
    if (!allowed((ModelInstance *)c, GET_STATES, "fmi2GetString")) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    core_log((ModelInstance *)c, fmi2Error, "fmi2GetString: unknown value reference %u",
             (unsigned)vr[0]);
    return fmi2Error;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    (void)value;
    if (!allowed((ModelInstance *)c, SET_STATES, "fmi2SetBoolean")) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    core_log((ModelInstance *)c, fmi2Error, "fmi2SetBoolean: unknown value reference %u",
             (unsigned)vr[0]);
    return fmi2Error;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    (void)value;
    if (!allowed((ModelInstance *)c, SET_STATES, "fmi2SetString")) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    core_log((ModelInstance *)c, fmi2Error, "fmi2SetString: unknown value reference %u",
             (unsigned)vr[0]);
    return fmi2Error;
}

/* ---- FMU state ------------------------------------------------------------ */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    ModelInstance *m = (ModelInstance *)c;
    SavedState *s;
    if (!allowed(m, ST_ANY, "fmi2GetFMUstate") || !FMUstate) return fmi2Error;
    s = (SavedState *)*FMUstate;
    if (!s) {
        s = (SavedState *)m->cb.allocateMemory(1, sizeof(SavedState));
        if (!s) {
            core_log(m, fmi2Error, "fmi2GetFMUstate: out of memory");
            return fmi2Error;
        }
    }
    ensure_calculated(m);
    memcpy(s->magic, STATE_MAGIC, sizeof(STATE_MAGIC));
    memcpy(s->guid, MODEL_GUID, sizeof(MODEL_GUID));
    s->state = m->state;
    s->v = m->v;
    *FMUstate = s;
    return fmi2OK;
}

/* A state written by this model (magic, GUID) in exactly one state of the machine. */
static int valid_saved_state(const SavedState *s) {
    return s && memcmp(s->magic, STATE_MAGIC, sizeof(STATE_MAGIC)) == 0 &&
           memcmp(s->guid, MODEL_GUID, sizeof(MODEL_GUID)) == 0 &&
           (s->state == ST_INSTANTIATED || s->state == ST_INIT || s->state == ST_STEP ||
            s->state == ST_TERMINATED || s->state == ST_ERROR);
}

/* Log why `s` may not become m's state: "<function>: state refused (...): <reason>". */
static void refuse(const ModelInstance *m, const char *function, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
static void refuse(const ModelInstance *m, const char *function, const char *fmt, ...) {
    char reason[400];
    va_list args;
    va_start(args, fmt);
    vsnprintf(reason, sizeof reason, fmt, args);
    va_end(args);
    core_log(m, fmi2Error, "%s: state refused, the instance keeps its state: %s", function, reason);
}

/* May the saved state `s` (already structurally valid) become m's state? The same rules
 * as the instance's own life: every parameter inside its declared range and finite (as
 * fmi2SetReal/Integer demand), no fixed parameter different from the instance's once its
 * initialization has ended (fmi2SetReal refuses that too), every local finite, the time
 * finite, model_check_parameters (as fmi2ExitInitializationMode runs it) for a state past
 * initialization, and model_check_state. All checks run on a candidate copy (`trial`), so
 * the instance is untouched unless every one passes. Returns 1 if it may (logging nothing),
 * else 0 with one log line naming the variable or the model's own reason. */
static int restorable(const ModelInstance *m, const SavedState *s, ModelInstance *trial,
                      const char *function) {
    const int initialized = (m->state & (ST_STEP | ST_TERMINATED | ST_ERROR)) != 0;
    const char *problem;
    size_t k;
    if (!isfinite(s->v.time)) {
        refuse(m, function, "time %g is not finite", s->v.time);
        return 0;
    }
    for (k = 0; k < N_VARIABLES; ++k) {
        const CoreVariable *var = &core_variables[k];
        const int real = var->type == CORE_REAL;
        const double value = real ? s->v.real[k] : (double)s->v.integer[k];
        const double now = real ? m->v.real[k] : (double)m->v.integer[k];
        if (var->causality == CORE_PARAMETER) {
            if (!isfinite(value) || (var->has_min && !(value >= var->min)) ||
                (var->has_max && !(value <= var->max))) {
                refuse(m, function, "parameter '%s' = %g is outside [%g, %g]", var->name, value,
                       var->has_min ? var->min : -INFINITY, var->has_max ? var->max : INFINITY);
                return 0;
            }
            if (initialized && var->variability == CORE_FIXED && value != now) {
                refuse(m, function,
                       "fixed parameter '%s' = %g differs from the instance's %g (fixed "
                       "parameters cannot change after initialization)",
                       var->name, value, now);
                return 0;
            }
        } else if (var->causality == CORE_LOCAL && !isfinite(value)) {
            refuse(m, function, "local variable '%s' = %g is not finite", var->name, value);
            return 0;
        }
    }
    *trial = *m;
    trial->v = s->v;
    trial->state = s->state;
    if (s->state & (ST_STEP | ST_TERMINATED)) {
        problem = model_check_parameters(trial);
        if (problem) {
            refuse(m, function, "%s", problem);
            return 0;
        }
    }
    problem = model_check_state(trial);
    if (problem) {
        refuse(m, function, "%s", problem);
        return 0;
    }
    return 1;
}

/* restorable() with its candidate copy allocated through the importer (not on the stack:
 * with the positioner's matrices an instance is tens of kilobytes). */
static int checked_state(ModelInstance *m, const SavedState *s, const char *function) {
    ModelInstance *trial;
    int ok;
    if (!valid_saved_state(s)) {
        core_log(m, fmi2Error, "%s: not a state of %s (magic, GUID or machine state wrong)",
                 function, MODEL_NAME);
        return 0;
    }
    trial = (ModelInstance *)m->cb.allocateMemory(1, sizeof(ModelInstance));
    if (!trial) {
        core_log(m, fmi2Error, "%s: out of memory", function);
        return 0;
    }
    ok = restorable(m, s, trial, function);
    m->cb.freeMemory(trial);
    return ok;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    ModelInstance *m = (ModelInstance *)c;
    const SavedState *s = (const SavedState *)FMUstate;
    if (!allowed(m, ST_ANY, "fmi2SetFMUstate")) return fmi2Error;
    if (!checked_state(m, s, "fmi2SetFMUstate")) return fmi2Error;
    m->v = s->v; /* commit: every check passed */
    m->state = s->state;
    m->dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    ModelInstance *m = (ModelInstance *)c;
    if (!allowed(m, ST_ANY, "fmi2FreeFMUstate") || !FMUstate) return fmi2Error;
    if (*FMUstate) m->cb.freeMemory(*FMUstate);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    (void)FMUstate;
    if (!allowed((ModelInstance *)c, ST_ANY, "fmi2SerializedFMUstateSize") || !size)
        return fmi2Error;
    *size = sizeof(SavedState);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size) {
    ModelInstance *m = (ModelInstance *)c;
    if (!allowed(m, ST_ANY, "fmi2SerializeFMUstate")) return fmi2Error;
    if (!valid_saved_state((const SavedState *)FMUstate) || size < sizeof(SavedState) ||
        !serializedState) {
        core_log(m, fmi2Error, "fmi2SerializeFMUstate: invalid state or buffer too small");
        return fmi2Error;
    }
    memcpy(serializedState, FMUstate, sizeof(SavedState));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    ModelInstance *m = (ModelInstance *)c;
    SavedState tmp;
    if (!allowed(m, ST_ANY, "fmi2DeSerializeFMUstate") || !FMUstate) return fmi2Error;
    if (size != sizeof(SavedState) || !serializedState) {
        core_log(m, fmi2Error, "fmi2DeSerializeFMUstate: %u bytes is not a state of %s",
                 (unsigned)size, MODEL_NAME);
        return fmi2Error;
    }
    memcpy(&tmp, serializedState, sizeof tmp);
    /* the bytes come from outside: the same checks as fmi2SetFMUstate, before anything is
     * allocated or written */
    if (!checked_state(m, &tmp, "fmi2DeSerializeFMUstate")) return fmi2Error;
    if (!*FMUstate) {
        *FMUstate = m->cb.allocateMemory(1, sizeof(SavedState));
        if (!*FMUstate) return fmi2Error;
    }
    memcpy(*FMUstate, &tmp, sizeof tmp);
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown,
        (void)dvUnknown;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}

/* ---- Model Exchange: not provided ---------------------------------------- */

fmi2Status fmi2EnterEventMode(fmi2Component c) { return unsupported(c, "fmi2EnterEventMode"); }

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo) {
    (void)eventInfo;
    return unsupported(c, "fmi2NewDiscreteStates");
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    return unsupported(c, "fmi2EnterContinuousTimeMode");
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode,
                                       fmi2Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint, (void)enterEventMode, (void)terminateSimulation;
    return unsupported(c, "fmi2CompletedIntegratorStep");
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    (void)time;
    return unsupported(c, "fmi2SetTime");
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    (void)x, (void)nx;
    return unsupported(c, "fmi2SetContinuousStates");
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    (void)derivatives, (void)nx;
    return unsupported(c, "fmi2GetDerivatives");
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    (void)eventIndicators, (void)ni;
    return unsupported(c, "fmi2GetEventIndicators");
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    (void)x, (void)nx;
    return unsupported(c, "fmi2GetContinuousStates");
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    (void)x_nominal, (void)nx;
    return unsupported(c, "fmi2GetNominalsOfContinuousStates");
}

/* ---- Co-Simulation ---------------------------------------------------------- */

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

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    ModelInstance *m = (ModelInstance *)c;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!allowed(m, ST_STEP, "fmi2DoStep")) return fmi2Error;
    if (!(communicationStepSize > 0.0) || !isfinite(currentCommunicationPoint) ||
        !isfinite(communicationStepSize)) {
        core_log(m, fmi2Error, "fmi2DoStep: invalid step t = %g, h = %g", currentCommunicationPoint,
                 communicationStepSize);
        return fmi2Error;
    }
    ensure_calculated(m);
    if (model_step(m, currentCommunicationPoint, communicationStepSize) != 0) {
        core_log(m, fmi2Error, "fmi2DoStep: model step failed at t = %g", currentCommunicationPoint);
        m->state = ST_ERROR;
        return fmi2Error;
    }
    /* The master's communication point is authoritative: no accumulated time. */
    m->v.time = currentCommunicationPoint + communicationStepSize;
    model_calculate(m);
    m->dirty = 0;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep"); }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s, (void)value;
    return unsupported(c, "fmi2GetStatus");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    ModelInstance *m = (ModelInstance *)c;
    if (!allowed(m, ST_ANY, "fmi2GetRealStatus")) return fmi2Error;
    if (s == fmi2LastSuccessfulTime && value) {
        *value = m->v.time;
        return fmi2OK;
    }
    return unsupported(c, "fmi2GetRealStatus for this status kind");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s, (void)value;
    return unsupported(c, "fmi2GetIntegerStatus");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    ModelInstance *m = (ModelInstance *)c;
    if (!allowed(m, ST_ANY, "fmi2GetBooleanStatus")) return fmi2Error;
    if (s == fmi2Terminated && value) {
        *value = fmi2False; /* the FMU never asks to stop the simulation */
        return fmi2OK;
    }
    return unsupported(c, "fmi2GetBooleanStatus for this status kind");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s, (void)value;
    return unsupported(c, "fmi2GetStringStatus");
}
