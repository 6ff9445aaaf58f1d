/*
 * mtaps model core (see model_core.h): state machine, token check, get/set with
 * causality/variability/range checks, FMU state save/restore and serialization, logging
 * through the layer's sink. Neutral to the FMI version: the layers pass the standard's
 * function names for the log lines and translate types and statuses.
 *
 * No allocation happens outside core_instantiate and the FMU-state functions (both
 * through the instance's allocator), so a step never allocates.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#define CORE_VARIABLE_TABLE
#include "model_core.h"

#define STATE_MAGIC "mtaps-fmu-state-1"

/* The FMU state, and its serialized bytes (layout fixed: the tests patch it by offset). */
typedef struct {
    char magic[sizeof(STATE_MAGIC)];
    char guid[sizeof(MODEL_GUID)];
    unsigned state;
    ModelValues v;
} SavedState;

void core_log(const ModelInstance *m, CoreStatus status, const char *fmt, ...) {
    char message[512];
    va_list args;
    const char *category;
    if (!m || !m->log_sink) return;
    if (status == CORE_OK && !m->logging_on) return;
    va_start(args, fmt);
    vsnprintf(message, sizeof message, fmt, args);
    va_end(args);
    category = status == CORE_OK ? "logAll"
                                 : (status == CORE_WARNING ? "logStatusWarning" : "logStatusError");
    m->log_sink(m, status, category, message);
}

/* Call-sequence guard: log and refuse a call made in the wrong state. */
int core_allowed(ModelInstance *m, unsigned states, const char *function) {
    if (!m) return 0;
    if (m->state & states) return 1;
    core_log(m, CORE_ERROR, "%s: illegal call in the current state (%u)", function, m->state);
    return 0;
}

CoreStatus core_unsupported(ModelInstance *m, const char *function) {
    core_log(m, CORE_ERROR, "%s is not supported by %s (Co-Simulation only)", function,
             MODEL_NAME);
    return CORE_ERROR;
}

static void set_start_values(ModelInstance *m) {
    size_t k;
    for (k = 0; k < N_VARIABLES; ++k) {
        m->v.real[k] = 0.0;
        m->v.integer[k] = 0;
        if (core_variables[k].type == CORE_REAL) {
            m->v.real[k] = core_variables[k].start;
        } else {
            m->v.integer[k] = (int32_t)core_variables[k].start;
        }
    }
    m->v.time = 0.0;
    m->dirty = 1;
#ifdef MODEL_PRIVATE_REALS
    m->private_valid = 0;
#endif
}

/* The outputs, recomputed if stale, in every state after instantiation but Error (whose
 * values are those of the failure). A restored state's outputs are therefore always the
 * model's, never the bytes it came in. */
static void ensure_calculated(ModelInstance *m) {
    if (m->dirty && (m->state & (CORE_ST_INIT | CORE_ST_STEP | CORE_ST_TERMINATED))) {
        model_calculate(m);
        m->dirty = 0;
    }
}

/* ---- logging, creation, destruction ---------------------------------------------------- */

CoreStatus core_set_debug_logging(ModelInstance *m, const char *function, int logging_on,
                                  size_t n_categories, const char *const categories[]) {
    size_t k;
    if (!core_allowed(m, CORE_ST_ANY, function)) return CORE_ERROR;
    for (k = 0; k < n_categories; ++k) {
        const char *cat = categories ? categories[k] : NULL;
        if (!cat || (strcmp(cat, "logAll") && strcmp(cat, "logStatusWarning") &&
                     strcmp(cat, "logStatusError"))) {
            core_log(m, CORE_ERROR, "%s: unknown log category '%s'", function,
                     cat ? cat : "(null)");
            return CORE_ERROR;
        }
    }
    m->logging_on = logging_on;
    return CORE_OK;
}

ModelInstance *core_instantiate(const char *api, const char *function, const char *instance_name,
                                const char *token, const char *refusal, CoreAllocate allocate,
                                CoreRelease release, CoreLogSink log_sink,
                                CoreFunction importer_logger, void *importer_env, int logging_on) {
    ModelInstance *m;
    size_t n;
    if (!allocate || !release) return NULL;
    if (!instance_name || !instance_name[0]) instance_name = MODEL_NAME;
    m = (ModelInstance *)allocate(1, sizeof(ModelInstance));
    if (!m) return NULL;
    memset(m, 0, sizeof *m);
    m->api = api;
    m->allocate = allocate;
    m->release = release;
    m->log_sink = log_sink;
    m->importer_logger = importer_logger;
    m->importer_env = importer_env;
    m->logging_on = logging_on;
    n = strlen(instance_name) + 1;
    m->instance_name = (char *)allocate(n, 1);
    if (!m->instance_name) {
        release(m);
        return NULL;
    }
    memcpy(m->instance_name, instance_name, n);
    if (refusal) {
        core_log(m, CORE_ERROR, "%s: %s", function, refusal);
        goto fail;
    }
    if (!token || strcmp(token, MODEL_GUID) != 0) {
        core_log(m, CORE_ERROR, "%s: GUID '%s' does not match %s's GUID '%s'", function,
                 token ? token : "(null)", MODEL_NAME, MODEL_GUID);
        goto fail;
    }
    set_start_values(m);
    m->state = CORE_ST_INSTANTIATED;
    core_log(m, CORE_OK, "%s: %s instantiated", function, MODEL_NAME);
    return m;
fail:
    release(m->instance_name);
    release(m);
    return NULL;
}

void core_free(ModelInstance *m) {
    CoreRelease release;
    if (!m) return;
    release = m->release;
    release(m->instance_name);
    release(m);
}

/* ---- initialization, termination, steps ------------------------------------------------ */

CoreStatus core_setup_experiment(ModelInstance *m, const char *function, double start_time,
                                 int stop_time_defined, double stop_time) {
    if (!core_allowed(m, CORE_ST_INSTANTIATED, function)) return CORE_ERROR;
    if (!isfinite(start_time) || (stop_time_defined && !(stop_time >= start_time))) {
        core_log(m, CORE_ERROR, "%s: invalid start time %g / stop time %g", function, start_time,
                 stop_time);
        return CORE_ERROR;
    }
    m->v.time = start_time;
    m->stop_time = stop_time;
    m->stop_time_defined = stop_time_defined;
    return CORE_OK;
}

CoreStatus core_enter_initialization(ModelInstance *m, const char *function) {
    if (!core_allowed(m, CORE_ST_INSTANTIATED, function)) return CORE_ERROR;
    m->state = CORE_ST_INIT;
    m->dirty = 1;
    return CORE_OK;
}

CoreStatus core_exit_initialization(ModelInstance *m, const char *function) {
    const char *problem;
    if (!core_allowed(m, CORE_ST_INIT, function)) return CORE_ERROR;
    problem = model_check_parameters(m);
    if (problem) {
        core_log(m, CORE_ERROR, "%s: %s", function, problem);
        m->state = CORE_ST_ERROR;
        return CORE_ERROR;
    }
    m->state = CORE_ST_STEP;
    m->dirty = 1;
    ensure_calculated(m);
    return CORE_OK;
}

CoreStatus core_terminate(ModelInstance *m, const char *function) {
    if (!core_allowed(m, CORE_ST_INIT | CORE_ST_STEP, function)) return CORE_ERROR;
    m->state = CORE_ST_TERMINATED;
    return CORE_OK;
}

CoreStatus core_reset(ModelInstance *m, const char *function) {
    if (!core_allowed(m, CORE_ST_ANY, function)) return CORE_ERROR;
    set_start_values(m);
    m->stop_time_defined = 0;
    m->state = CORE_ST_INSTANTIATED;
    return CORE_OK;
}

CoreStatus core_do_step(ModelInstance *m, const char *function, double t, double h) {
    if (!core_allowed(m, CORE_ST_STEP, function)) return CORE_ERROR;
    if (!(h > 0.0) || !isfinite(t) || !isfinite(h)) {
        core_log(m, CORE_ERROR, "%s: invalid step t = %g, h = %g", function, t, h);
        return CORE_ERROR;
    }
    ensure_calculated(m);
    if (model_step(m, t, h) != 0) {
        core_log(m, CORE_ERROR, "%s: model step failed at t = %g", function, t);
        m->state = CORE_ST_ERROR;
        return CORE_ERROR;
    }
    /* The master's communication point is authoritative: no accumulated time. */
    m->v.time = t + h;
    model_calculate(m);
    m->dirty = 0;
    return CORE_OK;
}

/* ---- get / set ------------------------------------------------------------------------- */

static int check_vr(ModelInstance *m, unsigned int vr, CoreType type, const char *function) {
    if (vr >= N_VARIABLES) {
        core_log(m, CORE_ERROR, "%s: unknown value reference %u", function, (unsigned)vr);
        return 0;
    }
    if (core_variables[vr].type != type) { /* FMI 2.0 addresses a variable by vr and type */
        core_log(m, CORE_ERROR, "%s: value reference %u (%s) is not of type %s", function,
                 (unsigned)vr, core_variables[vr].name, type == CORE_REAL ? "Real" : "Integer");
        return 0;
    }
    return 1;
}

/* May variable `vr` be set to `value` now? Logs the reason when it may not. */
static int settable(ModelInstance *m, unsigned int vr, double value, const char *function) {
    const CoreVariable *var = &core_variables[vr];
    if (var->causality == CORE_OUTPUT || var->causality == CORE_LOCAL ||
        var->variability == CORE_CONSTANT) {
        core_log(m, CORE_ERROR, "%s: '%s' cannot be set (it is computed by the FMU)", function,
                 var->name);
        return 0;
    }
    if (var->causality == CORE_PARAMETER) {
        if (var->variability == CORE_FIXED &&
            !(m->state & (CORE_ST_INSTANTIATED | CORE_ST_INIT))) {
            core_log(m, CORE_ERROR,
                     "%s: fixed parameter '%s' can only be set before initialization ends",
                     function, var->name);
            return 0;
        }
        if ((var->has_min && !(value >= var->min)) || (var->has_max && !(value <= var->max)) ||
            !isfinite(value)) {
            core_log(m, CORE_ERROR, "%s: parameter '%s' = %g is outside [%g, %g]; value not set",
                     function, var->name, value, var->has_min ? var->min : -INFINITY,
                     var->has_max ? var->max : INFINITY);
            return 0;
        }
    }
    return 1;
}

CoreStatus core_get_real(ModelInstance *m, const char *function, const unsigned int vr[],
                         size_t nvr, double value[]) {
    size_t k;
    if (!core_allowed(m, CORE_GET_STATES, function)) return CORE_ERROR;
    if (nvr > 0 && (!vr || !value)) return CORE_ERROR;
    for (k = 0; k < nvr; ++k)
        if (!check_vr(m, vr[k], CORE_REAL, function)) return CORE_ERROR;
    ensure_calculated(m);
    for (k = 0; k < nvr; ++k) value[k] = m->v.real[vr[k]];
    return CORE_OK;
}

CoreStatus core_get_integer(ModelInstance *m, const char *function, const unsigned int vr[],
                            size_t nvr, int32_t value[]) {
    size_t k;
    if (!core_allowed(m, CORE_GET_STATES, function)) return CORE_ERROR;
    if (nvr > 0 && (!vr || !value)) return CORE_ERROR;
    for (k = 0; k < nvr; ++k)
        if (!check_vr(m, vr[k], CORE_INTEGER, function)) return CORE_ERROR;
    ensure_calculated(m);
    for (k = 0; k < nvr; ++k) value[k] = m->v.integer[vr[k]];
    return CORE_OK;
}

CoreStatus core_set_real(ModelInstance *m, const char *function, const unsigned int vr[],
                         size_t nvr, const double value[]) {
    size_t k;
    if (!core_allowed(m, CORE_SET_STATES, function)) return CORE_ERROR;
    if (nvr > 0 && (!vr || !value)) return CORE_ERROR;
    for (k = 0; k < nvr; ++k) /* all or nothing */
        if (!check_vr(m, vr[k], CORE_REAL, function) || !settable(m, vr[k], value[k], function))
            return CORE_ERROR;
    for (k = 0; k < nvr; ++k) m->v.real[vr[k]] = value[k];
    m->dirty = 1;
    return CORE_OK;
}

CoreStatus core_set_integer(ModelInstance *m, const char *function, const unsigned int vr[],
                            size_t nvr, const int32_t value[]) {
    size_t k;
    if (!core_allowed(m, CORE_SET_STATES, function)) return CORE_ERROR;
    if (nvr > 0 && (!vr || !value)) return CORE_ERROR;
    for (k = 0; k < nvr; ++k)
        if (!check_vr(m, vr[k], CORE_INTEGER, function) ||
            !settable(m, vr[k], (double)value[k], function))
            return CORE_ERROR;
    for (k = 0; k < nvr; ++k) m->v.integer[vr[k]] = value[k];
    m->dirty = 1;
    return CORE_OK;
}

CoreStatus core_no_such_type(ModelInstance *m, const char *function, unsigned states,
                             const unsigned int vr[], size_t nvr) {
    if (!core_allowed(m, states, function)) return CORE_ERROR;
    if (nvr == 0) return CORE_OK;
    core_log(m, CORE_ERROR, "%s: unknown value reference %u", function,
             vr ? (unsigned)vr[0] : 0u);
    return CORE_ERROR;
}

/* ---- FMU state -------------------------------------------------------------------------- */

CoreStatus core_get_state(ModelInstance *m, const char *function, void **state) {
    SavedState *s;
    if (!core_allowed(m, CORE_ST_ANY, function) || !state) return CORE_ERROR;
    s = (SavedState *)*state;
    if (!s) {
        s = (SavedState *)m->allocate(1, sizeof(SavedState));
        if (!s) {
            core_log(m, CORE_ERROR, "%s: out of memory", function);
            return CORE_ERROR;
        }
    }
    ensure_calculated(m);
    memcpy(s->magic, STATE_MAGIC, sizeof(STATE_MAGIC));
    memcpy(s->guid, MODEL_GUID, sizeof(MODEL_GUID));
    s->state = m->state;
    s->v = m->v;
    *state = s;
    return CORE_OK;
}

/* A state written by this model (magic, GUID) in exactly one state of the machine. */
static int valid_saved_state(const SavedState *s) {
    return s && memcmp(s->magic, STATE_MAGIC, sizeof(STATE_MAGIC)) == 0 &&
           memcmp(s->guid, MODEL_GUID, sizeof(MODEL_GUID)) == 0 &&
           (s->state == CORE_ST_INSTANTIATED || s->state == CORE_ST_INIT ||
            s->state == CORE_ST_STEP || s->state == CORE_ST_TERMINATED ||
            s->state == CORE_ST_ERROR);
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
    core_log(m, CORE_ERROR, "%s: state refused, the instance keeps its state: %s", function,
             reason);
}

/* May the saved state `s` (already structurally valid) become m's state? The same rules
 * as the instance's own life: every parameter inside its declared range and finite (as
 * core_set_real/integer demand), no fixed parameter different from the instance's once its
 * initialization has ended (setting refuses that too), every local finite, the time
 * finite, model_check_parameters (as the end of initialization runs it) for a state past
 * initialization, and model_check_state. A state in the Error state is refused: it is an
 * instance that failed, whose outputs the model never recomputes (restored, it would report
 * whatever its bytes hold). All checks run on a candidate copy (`trial`), so
 * the instance is untouched unless every one passes. Returns 1 if it may (logging nothing),
 * else 0 with one log line naming the variable or the model's own reason. */
static int restorable(const ModelInstance *m, const SavedState *s, ModelInstance *trial,
                      const char *function) {
    const int initialized = (m->state & (CORE_ST_STEP | CORE_ST_TERMINATED | CORE_ST_ERROR)) != 0;
    const char *problem;
    size_t k;
    if (s->state == CORE_ST_ERROR) {
        refuse(m, function,
               "it is the Error state of an instance that failed (%sReset or a new instance "
               "starts again)",
               m->api);
        return 0;
    }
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
    if (s->state & (CORE_ST_STEP | CORE_ST_TERMINATED)) {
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

/* restorable() with its candidate copy allocated (not on the stack: with the positioner's
 * matrices an instance is tens of kilobytes). */
static int checked_state(ModelInstance *m, const SavedState *s, const char *function) {
    ModelInstance *trial;
    int ok;
    if (!valid_saved_state(s)) {
        core_log(m, CORE_ERROR, "%s: not a state of %s (magic, GUID or machine state wrong)",
                 function, MODEL_NAME);
        return 0;
    }
    trial = (ModelInstance *)m->allocate(1, sizeof(ModelInstance));
    if (!trial) {
        core_log(m, CORE_ERROR, "%s: out of memory", function);
        return 0;
    }
    ok = restorable(m, s, trial, function);
    m->release(trial);
    return ok;
}

CoreStatus core_set_state(ModelInstance *m, const char *function, const void *state) {
    const SavedState *s = (const SavedState *)state;
    if (!core_allowed(m, CORE_ST_ANY, function)) return CORE_ERROR;
    if (!checked_state(m, s, function)) return CORE_ERROR;
    m->v = s->v; /* commit: every check passed */
    m->state = s->state;
    m->dirty = 1;
#ifdef MODEL_PRIVATE_REALS
    m->private_valid = 0;
#endif
    return CORE_OK;
}

CoreStatus core_free_state(ModelInstance *m, const char *function, void **state) {
    if (!core_allowed(m, CORE_ST_ANY, function) || !state) return CORE_ERROR;
    if (*state) m->release(*state);
    *state = NULL;
    return CORE_OK;
}

CoreStatus core_serialized_state_size(ModelInstance *m, const char *function, size_t *size) {
    if (!core_allowed(m, CORE_ST_ANY, function) || !size) return CORE_ERROR;
    *size = sizeof(SavedState);
    return CORE_OK;
}

CoreStatus core_serialize_state(ModelInstance *m, const char *function, const void *state,
                                unsigned char buffer[], size_t size) {
    if (!core_allowed(m, CORE_ST_ANY, function)) return CORE_ERROR;
    if (!valid_saved_state((const SavedState *)state) || size < sizeof(SavedState) || !buffer) {
        core_log(m, CORE_ERROR, "%s: invalid state or buffer too small", function);
        return CORE_ERROR;
    }
    memcpy(buffer, state, sizeof(SavedState));
    return CORE_OK;
}

CoreStatus core_deserialize_state(ModelInstance *m, const char *function,
                                  const unsigned char buffer[], size_t size, void **state) {
    SavedState tmp;
    if (!core_allowed(m, CORE_ST_ANY, function) || !state) return CORE_ERROR;
    if (size != sizeof(SavedState) || !buffer) {
        core_log(m, CORE_ERROR, "%s: %u bytes is not a state of %s", function, (unsigned)size,
                 MODEL_NAME);
        return CORE_ERROR;
    }
    memcpy(&tmp, buffer, sizeof tmp);
    /* the bytes come from outside: the same checks as setting a state, before anything is
     * allocated or written */
    if (!checked_state(m, &tmp, function)) return CORE_ERROR;
    if (!*state) {
        *state = m->allocate(1, sizeof(SavedState));
        if (!*state) return CORE_ERROR;
    }
    memcpy(*state, &tmp, sizeof tmp);
    return CORE_OK;
}
