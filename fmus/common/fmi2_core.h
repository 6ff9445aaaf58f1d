/*
 * mtaps shared FMI 2.0 Co-Simulation core.
 *
 * The core owns everything an FMI importer sees: the state machine, value
 * references, get/set, FMU state save/restore and logging. A model adds one
 * thin model.c implementing the three hooks declared at the end of this file.
 *
 * Every variable of the model lives in `ModelValues` (indexed by value
 * reference), so saving the FMU state is a plain copy and the model needs no
 * allocation of its own. The variable table comes from `model_vars.h`, which
 * fmus/spec.py generates from the same spec as modelDescription.xml.
 */
#ifndef MTAPS_FMI2_CORE_H
#define MTAPS_FMI2_CORE_H

#include <stddef.h>

#include "fmi2Functions.h"

typedef enum { CORE_REAL = 0, CORE_INTEGER = 1 } CoreType;
typedef enum { CORE_PARAMETER = 0, CORE_INPUT = 1, CORE_OUTPUT = 2, CORE_LOCAL = 3 } CoreCausality;
typedef enum {
    CORE_CONSTANT = 0,
    CORE_FIXED = 1,
    CORE_TUNABLE = 2,
    CORE_DISCRETE = 3,
    CORE_CONTINUOUS = 4
} CoreVariability;

typedef struct {
    const char *name;
    CoreType type;
    CoreCausality causality;
    CoreVariability variability;
    double start;
    int has_min;
    double min;
    int has_max;
    double max;
} CoreVariable;

#include "model_vars.h" /* generated: MODEL_GUID, N_VARIABLES, VR_* */

/* Everything that fmi2GetFMUstate captures. */
typedef struct {
    fmi2Real real[N_VARIABLES];
    fmi2Integer integer[N_VARIABLES];
    fmi2Real time;
} ModelValues;

typedef struct ModelInstance {
    char *instance_name;
    fmi2CallbackFunctions cb;
    fmi2Boolean logging_on;
    unsigned state;    /* one of the CORE_STATE_* bits */
    int dirty;         /* outputs must be recomputed before they are read */
    fmi2Real stop_time;
    fmi2Boolean stop_time_defined;
    ModelValues v;
} ModelInstance;

/* Shorthands for model.c: R(VR_x) is the Real variable x, I(VR_n) the Integer n. */
#define R(vr) (m->v.real[(vr)])
#define I(vr) (m->v.integer[(vr)])

/* Log through the importer's callback. Errors and warnings are always passed on;
 * fmi2OK messages only while debug logging is on. */
void core_log(const ModelInstance *m, fmi2Status status, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* ---- hooks implemented by each model.c ---------------------------------- */

/* Called by fmi2ExitInitializationMode: return NULL if the parameters are
 * consistent, otherwise a static message naming the offending parameter. */
const char *model_check_parameters(const ModelInstance *m);

/* Called by fmi2SetFMUstate and fmi2DeSerializeFMUstate on a candidate copy of the
 * instance holding the state to restore (after the core has checked every parameter's
 * range and finiteness, every local's finiteness, and, for a state past initialization,
 * model_check_parameters): return NULL if the model's own state (locals, discrete outputs
 * decided in doStep) is one the model can be in, otherwise a static message naming it. */
const char *model_check_state(const ModelInstance *m);

/* Compute outputs (and locals) from parameters, inputs and m->v.time.
 * Called lazily when outputs are read after a change, and after each step.
 * Must not allocate and must accept any input value, including NaN. */
void model_calculate(ModelInstance *m);

/* Advance internal state from t to t + h (memoryless models do nothing).
 * Return 0 on success, otherwise the step fails with fmi2Error. */
int model_step(ModelInstance *m, double t, double h);

#endif
