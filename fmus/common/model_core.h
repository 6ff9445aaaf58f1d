/*
 * mtaps model core, neutral to the FMI version.
 *
 * The core owns everything the FMI 2.0 and FMI 3.0 interfaces share: the variable table,
 * the values, the state machine, get/set with causality/variability/range checks, the
 * parameter and state checks, the calculate/step dispatch to the model, FMU state
 * save/restore/serialization and logging. fmi2_layer.c and fmi3_layer.c are thin: they
 * translate the standard's types and calls into the core_* functions below, and each FMU
 * binary is built from this core, one layer and one model.c.
 *
 * A model adds one model.c implementing the four hooks declared at the end of this file,
 * written against this header only (no FMI type appears in it).
 *
 * Every variable of the model lives in `ModelValues` (indexed by value reference), so
 * saving the FMU state is a plain copy and the model needs no allocation of its own. The
 * variable table comes from `model_vars.h`, which fmus/spec.py generates from the same spec
 * as modelDescription.xml.
 */
#ifndef MTAPS_MODEL_CORE_H
#define MTAPS_MODEL_CORE_H

#include <stddef.h>
#include <stdint.h>

/* The status values of both standards (fmi2Status and fmi3Status agree on 0..4). */
typedef enum {
    CORE_OK = 0,
    CORE_WARNING = 1,
    CORE_DISCARD = 2,
    CORE_ERROR = 3,
    CORE_FATAL = 4
} CoreStatus;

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

/* States of the Co-Simulation state machine (the same in both standards as used here;
 * the values are part of the serialized FMU state). */
#define CORE_ST_INSTANTIATED 1u
#define CORE_ST_INIT 2u
#define CORE_ST_STEP 4u
#define CORE_ST_TERMINATED 8u
#define CORE_ST_ERROR 16u
#define CORE_ST_ANY \
    (CORE_ST_INSTANTIATED | CORE_ST_INIT | CORE_ST_STEP | CORE_ST_TERMINATED | CORE_ST_ERROR)
#define CORE_GET_STATES (CORE_ST_INIT | CORE_ST_STEP | CORE_ST_TERMINATED | CORE_ST_ERROR)
#define CORE_SET_STATES (CORE_ST_INSTANTIATED | CORE_ST_INIT | CORE_ST_STEP)

/* Everything an FMU state captures (Real is double, Integer is a 32-bit int in both). */
typedef struct {
    double real[N_VARIABLES];
    int32_t integer[N_VARIABLES];
    double time;
} ModelValues;

typedef struct ModelInstance ModelInstance;

/* Memory comes from the importer (FMI 2) or the C library (FMI 3); both zero it. */
typedef void *(*CoreAllocate)(size_t n, size_t size);
typedef void (*CoreRelease)(void *p);
/* The layer's sink: hands one formatted log line to the importer's logger. */
typedef void (*CoreLogSink)(const ModelInstance *m, CoreStatus status, const char *category,
                            const char *message);
/* Any function pointer (the importer's logger, cast back by the layer that stored it). */
typedef void (*CoreFunction)(void);

struct ModelInstance {
    char *instance_name;
    const char *api;  /* "fmi2" or "fmi3": the prefix of the function names in log lines */
    CoreAllocate allocate;
    CoreRelease release;
    CoreLogSink log_sink;
    CoreFunction importer_logger;
    void *importer_env;
    int logging_on;
    unsigned state;   /* one of the CORE_ST_* bits */
    int dirty;        /* outputs must be recomputed before they are read */
    double stop_time;
    int stop_time_defined;
    ModelValues v;
#ifdef MODEL_PRIVATE_REALS
    /* The model's own memory for data derived from its fixed parameters (e.g. precomputed
     * coefficients): not part of the FMU state. The core zeroes it at instantiation and sets
     * private_valid = 0 there, on reset and whenever a state is restored; the model
     * recomputes it when private_valid is 0 and sets it to 1. */
    int private_valid;
    double private_real[MODEL_PRIVATE_REALS];
#endif
};

/* Shorthands for model.c: R(VR_x) is the Real variable x, I(VR_n) the Integer n. */
#define R(vr) (m->v.real[(vr)])
#define I(vr) (m->v.integer[(vr)])

/* Log through the importer's callback. Errors and warnings are always passed on;
 * CORE_OK messages only while debug logging is on. */
void core_log(const ModelInstance *m, CoreStatus status, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* ---- the core's interface to the layers ------------------------------------------------
 * `function` is the standard's name of the call being served (for the log lines). */

/* A new instance in the Instantiated state with the start values, or NULL (logged).
 * `refusal`, when not NULL, is logged and the instantiation fails (e.g. an interface type
 * the FMU does not provide). */
ModelInstance *core_instantiate(const char *api, const char *function, const char *instance_name,
                                const char *token, const char *refusal, CoreAllocate allocate,
                                CoreRelease release, CoreLogSink log_sink,
                                CoreFunction importer_logger, void *importer_env, int logging_on);
void core_free(ModelInstance *m);

/* Is the call allowed in the present state? Logs and returns 0 if not. */
int core_allowed(ModelInstance *m, unsigned states, const char *function);
CoreStatus core_unsupported(ModelInstance *m, const char *function);

CoreStatus core_set_debug_logging(ModelInstance *m, const char *function, int logging_on,
                                  size_t n_categories, const char *const categories[]);
CoreStatus core_setup_experiment(ModelInstance *m, const char *function, double start_time,
                                 int stop_time_defined, double stop_time);
CoreStatus core_enter_initialization(ModelInstance *m, const char *function);
CoreStatus core_exit_initialization(ModelInstance *m, const char *function);
CoreStatus core_terminate(ModelInstance *m, const char *function);
CoreStatus core_reset(ModelInstance *m, const char *function);
CoreStatus core_do_step(ModelInstance *m, const char *function, double t, double h);

CoreStatus core_get_real(ModelInstance *m, const char *function, const unsigned int vr[],
                         size_t nvr, double value[]);
CoreStatus core_get_integer(ModelInstance *m, const char *function, const unsigned int vr[],
                            size_t nvr, int32_t value[]);
CoreStatus core_set_real(ModelInstance *m, const char *function, const unsigned int vr[],
                         size_t nvr, const double value[]);
CoreStatus core_set_integer(ModelInstance *m, const char *function, const unsigned int vr[],
                            size_t nvr, const int32_t value[]);
/* Get/set of a type the models have no variable of: only empty requests succeed. */
CoreStatus core_no_such_type(ModelInstance *m, const char *function, unsigned states,
                             const unsigned int vr[], size_t nvr);

CoreStatus core_get_state(ModelInstance *m, const char *function, void **state);
CoreStatus core_set_state(ModelInstance *m, const char *function, const void *state);
CoreStatus core_free_state(ModelInstance *m, const char *function, void **state);
CoreStatus core_serialized_state_size(ModelInstance *m, const char *function, size_t *size);
CoreStatus core_serialize_state(ModelInstance *m, const char *function, const void *state,
                                unsigned char buffer[], size_t size);
CoreStatus core_deserialize_state(ModelInstance *m, const char *function,
                                  const unsigned char buffer[], size_t size, void **state);

/* ---- hooks implemented by each model.c ---------------------------------- */

/* Called when initialization ends: return NULL if the parameters are consistent,
 * otherwise a static message naming the offending parameter. */
const char *model_check_parameters(const ModelInstance *m);

/* Called when an FMU state is restored (set or deserialized) on a candidate copy of the
 * instance holding the state to restore (after the core has checked every parameter's
 * range and finiteness, every local's finiteness, and, for a state past initialization,
 * model_check_parameters; a state claiming the Error state never gets here: the core
 * refuses it): return NULL if the model's own state (locals, discrete outputs decided in
 * doStep) is one the model can be in, otherwise a static message naming it. */
const char *model_check_state(const ModelInstance *m);

/* Compute outputs (and locals) from parameters, inputs and m->v.time.
 * Called lazily when outputs are read after a change, and after each step.
 * Must not allocate and must accept any input value, including NaN. */
void model_calculate(ModelInstance *m);

/* Advance internal state from t to t + h (memoryless models do nothing).
 * Return 0 on success, otherwise the step fails with an error status. */
int model_step(ModelInstance *m, double t, double h);

#endif
