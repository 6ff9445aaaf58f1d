/* Crane.fmu's binary: a thin FMI 2.0 layer in front of pythonfmu 0.7.0's export library.
 *
 * Why: pythonfmu's library can only return fmi2OK, fmi2Discard (do_step returned False) or
 * fmi2Fatal (any Python exception, after which it has released the Python instance and a
 * further call or fmi2FreeInstance touches freed objects). It also drops every log message
 * unless the host turned logging on. The Python slave therefore never raises: it logs each
 * failure with status fmi2Error, and this layer turns "an error was logged during the call"
 * into the call's fmi2Error status, forwards warnings and errors to the host's logger even with
 * logging off (ordinary messages only with logging on), passes each message as data, not as a
 * printf format, and never calls the inner library again once it reported fmi2Fatal. Errors the
 * slave logs in the category DEFERRED are shown at once but do not fail the call.
 *
 * The inner library (libpythonfmu-export.so, unchanged) sits next to this one in
 * binaries/<platform>/ and is opened by full path with RTLD_LOCAL.
 *
 * The resource location is decoded here, not by pythonfmu: pythonfmu strips "file://" and
 * turns "%20" into a space, nothing else, so any other escape a host writes (FMPy and
 * libcosim escape '(', '\'', '"', '%' and every non-ASCII byte) names a folder that does not
 * exist, and pythonfmu then calls a NULL class (SIGSEGV in fmi2Instantiate). See
 * resource_folder() below: the location decoded in full (or, for a host that wrote the path
 * unescaped, taken literally), checked, and handed on in a form pythonfmu reads back.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <fcntl.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "fmi2Functions.h"

#define INNER_NAME "libpythonfmu-export.so"
/* The log category of an error the slave reports now but whose fmi2Error status it returns
 * from the first fmi2DoStep: libcosim (0.x, as in libcosimpy 0.0.6) ends the process
 * (std::terminate) on any error status during its initialisation, so for libcosim hosts the
 * slave defers initialisation errors to the first step. */
#define DEFERRED "deferredError"

typedef struct {
    fmi2Component inner;
    fmi2CallbackFunctions host; /* the host's callbacks */
    fmi2CallbackFunctions mine; /* what the inner library gets: our logger */
    fmi2String name;
    int errors;                 /* messages of status >= fmi2Error during the current call */
    int logging_on;
    int dead;                   /* the inner library returned fmi2Fatal: never call it again */
    int resources_fd;           /* the resources folder held open for pythonfmu, or -1 */
} Shim;

#define INNER_FUNCTIONS(X)                                                                    \
    X(Instantiate) X(FreeInstance) X(SetDebugLogging) X(SetupExperiment)                      \
    X(EnterInitializationMode) X(ExitInitializationMode) X(Terminate) X(Reset) X(GetReal)     \
    X(GetInteger) X(GetBoolean) X(GetString) X(SetReal) X(SetInteger) X(SetBoolean)          \
    X(SetString) X(GetFMUstate) X(SetFMUstate) X(FreeFMUstate) X(SerializedFMUstateSize)     \
    X(SerializeFMUstate) X(DeSerializeFMUstate) X(GetDirectionalDerivative)                  \
    X(SetRealInputDerivatives) X(GetRealOutputDerivatives) X(DoStep) X(CancelStep)           \
    X(GetStatus) X(GetRealStatus) X(GetIntegerStatus) X(GetBooleanStatus) X(GetStringStatus)

static struct {
#define FIELD(f) fmi2##f##TYPE *f;
    INNER_FUNCTIONS(FIELD)
#undef FIELD
} inner;

/* Python's GIL-state API, looked up in the process at run time (pythonfmu's library needs
 * the same symbols: a Python host exports them, a native host preloads libpython). pythonfmu
 * wraps every call in PyGILState_Ensure/Release; on a thread without a Python thread state
 * (libcosim's worker threads) that creates and destroys one per call. Each such thread gets
 * one thread state, kept, without the GIL (pin_thread). */
typedef int (*int_fn)(void);
typedef void *(*save_thread_fn)(void);
static int_fn py_is_initialized, py_gil_check, py_gil_ensure;
static save_thread_fn py_save_thread;
static __thread int thread_pinned;

static void pin_thread(void)
{
    if (thread_pinned || py_gil_ensure == NULL || !py_is_initialized()) return;
    thread_pinned = 1;
    if (py_gil_check()) return; /* this thread holds the GIL: it has its state */
    py_gil_ensure();            /* this thread's state, for good ... */
    py_save_thread();           /* ... but not the GIL */
}

static int anchor; /* any object of this library: dladdr finds our path from it */
static pthread_once_t load_once = PTHREAD_ONCE_INIT;
static char load_error[1200];

static void load_inner(void)
{
    Dl_info info;
    char path[1024];
    if (!dladdr(&anchor, &info) || info.dli_fname == NULL) {
        strcpy(load_error, "Crane: cannot locate its own binary (dladdr failed)");
        return;
    }
    strncpy(path, info.dli_fname, sizeof path - 1);
    path[sizeof path - 1] = '\0';
    char *slash = strrchr(path, '/');
    size_t dir = slash ? (size_t)(slash - path + 1) : 0;
    if (dir + sizeof INNER_NAME > sizeof path) {
        strcpy(load_error, "Crane: the FMU's binaries path is too long");
        return;
    }
    memcpy(path + dir, INNER_NAME, sizeof INNER_NAME);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        const char *why = dlerror();
        strcpy(load_error, "Crane: cannot load pythonfmu's library (");
        strncat(load_error, why ? why : path, sizeof load_error - strlen(load_error) - 80);
        strcat(load_error, "); a native host must load libpython3 first (LD_PRELOAD)");
        return;
    }
#define LOAD(f)                                                                               \
    *(void **)(&inner.f) = dlsym(lib, "fmi2" #f);                                             \
    if (inner.f == NULL) {                                                                    \
        strcpy(load_error, "Crane: pythonfmu's library lacks fmi2" #f);                      \
        return;                                                                               \
    }
    INNER_FUNCTIONS(LOAD)
#undef LOAD
    *(void **)(&py_is_initialized) = dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    *(void **)(&py_gil_check) = dlsym(RTLD_DEFAULT, "PyGILState_Check");
    *(void **)(&py_gil_ensure) = dlsym(RTLD_DEFAULT, "PyGILState_Ensure");
    *(void **)(&py_save_thread) = dlsym(RTLD_DEFAULT, "PyEval_SaveThread");
    if (!py_is_initialized || !py_gil_check || !py_gil_ensure || !py_save_thread)
        py_gil_ensure = NULL; /* no pinning: pythonfmu still works, slower on new threads */
}

static void shim_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                        fmi2String category, fmi2String message, ...)
{
    Shim *s = (Shim *)env;
    /* An error the slave defers (see DEFERRED) is shown now but fails a later call. */
    int deferred = category != NULL && strcmp(category, DEFERRED) == 0;
    if (status >= fmi2Error && !deferred) s->errors++;
    if (deferred) category = "logStatusError";
    if (s->host.logger != NULL && (status >= fmi2Warning || s->logging_on))
        s->host.logger(s->host.componentEnvironment, name ? name : s->name, status,
                       category ? category : "logAll", "%s", message ? message : "");
}

static void say(Shim *s, fmi2Status status, const char *message)
{
    if (s->host.logger != NULL)
        s->host.logger(s->host.componentEnvironment, s->name, status, "logStatusError", "%s",
                       message);
}

/* ---- the resource location ---------------------------------------------------------- */

/* Longest resources path accepted (Linux's PATH_MAX, the NUL included) */
#define PATH_CAP 4096
/* Longest first line of slavemodule.txt (the entry module's name; ours is 32 characters) */
#define MODULE_CAP 256

static int hex_digit(char c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* The path of a file: URI (RFC 8089: file:///p, file:/p, file://localhost/p), every %XX
 * decoded if `decode` (else taken literally: some hosts write the path unescaped), into
 * out[PATH_CAP]; an absolute path without a scheme is taken as it is (older hosts pass
 * one). NULL on success, else why not. */
static const char *uri_path(const char *uri, int decode, char out[PATH_CAP])
{
    const char *p = uri;
    size_t n = 0;
    if (uri == NULL || uri[0] == '\0') return "no resource location was given";
    if (strncmp(uri, "file:", 5) == 0) {
        p = uri + 5;
        if (p[0] == '/' && p[1] == '/') { /* an authority: empty or localhost */
            p += 2;
            if (strncmp(p, "localhost/", 10) == 0) p += 9;
            else if (p[0] != '/') return "it names another host (only local files can be read)";
        }
        if (p[0] != '/') return "it is not an absolute file: URI";
        for (; *p != '\0'; ++p) {
            char c = *p;
            if (c == '%' && decode) {
                int hi = hex_digit(p[1]), lo = hi < 0 ? -1 : hex_digit(p[2]);
                if (lo < 0) return "it holds a '%' that starts no %XX escape";
                c = (char)(hi * 16 + lo);
                if (c == '\0') return "it holds an escaped NUL (%00)";
                p += 2;
            }
            if (n + 1 >= PATH_CAP) return "its path is longer than 4095 bytes";
            out[n++] = c;
        }
        out[n] = '\0';
        return NULL;
    }
    if (uri[0] != '/') return "it is neither a file: URI nor an absolute path";
    if (strlen(uri) >= PATH_CAP) return "its path is longer than 4095 bytes";
    strcpy(out, uri);
    return NULL;
}

/* Is s valid UTF-8 (what Python's decoder accepts: no overlong forms, no surrogates, at
 * most U+10FFFF)? pythonfmu hands the path to PyUnicode_FromString unchecked. */
static int utf8_valid(const unsigned char *s)
{
    while (*s) {
        unsigned c = *s++, need, cp, min;
        if (c < 0x80) continue;
        if ((c & 0xE0) == 0xC0) { need = 1; cp = c & 0x1F; min = 0x80; }
        else if ((c & 0xF0) == 0xE0) { need = 2; cp = c & 0x0F; min = 0x800; }
        else if ((c & 0xF8) == 0xF0) { need = 3; cp = c & 0x07; min = 0x10000; }
        else return 0;
        for (; need > 0; --need, ++s) {
            if ((*s & 0xC0) != 0x80) return 0;
            cp = (cp << 6) | (*s & 0x3Fu);
        }
        if (cp < min || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) return 0;
    }
    return 1;
}

/* Does the folder open at fd hold this FMU's loader files: slavemodule.txt naming a module
 * whose .py is there? pythonfmu reads both and crashes (a NULL class) if either is missing.
 * NULL if it does, else why not. */
static const char *has_loader(int fd)
{
    char name[MODULE_CAP + 4];
    ssize_t got;
    size_t len = 0;
    struct stat st;
    int file = openat(fd, "slavemodule.txt", O_RDONLY | O_CLOEXEC);
    if (file < 0) return "it has no slavemodule.txt (not the resources folder of this FMU)";
    got = read(file, name, MODULE_CAP);
    close(file);
    if (got <= 0) return "its slavemodule.txt is empty";
    while (len < (size_t)got && name[len] != '\n' && name[len] != '\r') {
        char c = name[len];
        if (!((c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
              c == '_'))
            return "its slavemodule.txt does not name a Python module";
        ++len;
    }
    if (len == 0 || len == MODULE_CAP) return "its slavemodule.txt does not name a Python module";
    memcpy(name + len, ".py", 4);
    if (fstatat(fd, name, &st, 0) != 0 || !S_ISREG(st.st_mode))
        return "the module its slavemodule.txt names is not there";
    return NULL;
}

/* The folder at path, opened, if it holds this FMU's loader files; else -1 and *problem. */
static int open_folder(const char *path, const char **problem)
{
    int dir = open(path, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    *problem = dir < 0 ? "it is not a folder that can be opened" : has_loader(dir);
    if (*problem != NULL && dir >= 0) {
        close(dir);
        dir = -1;
    }
    return dir;
}

/* path for a log line: at most 1024 bytes, control characters as '?' (one line). */
static void printable(const char *path, char out[1028])
{
    size_t n = 0;
    for (; path[n] != '\0' && n < 1024; ++n)
        out[n] = ((unsigned char)path[n] < 0x20 || path[n] == 0x7f) ? '?' : path[n];
    if (path[n] != '\0') {
        memcpy(out + n, "...", 3);
        n += 3;
    }
    out[n] = '\0';
}

/* The resources folder, checked, as a location pythonfmu reads back to exactly that folder:
 * "file://" and the decoded path, or, when pythonfmu would misread the path (it holds "%20",
 * which pythonfmu turns into a space, or bytes that are not UTF-8), file:///proc/self/fd/N
 * of the folder opened here (*fd, kept open until fmi2FreeInstance). Writes the location
 * into out[PATH_CAP + 8] and returns NULL, or returns why not (a message for the host). */
static const char *resource_folder(const char *uri, char *out, int *fd, char *why, size_t cap)
{
    char path[PATH_CAP], literal[PATH_CAP];
    const char *bad_uri = uri_path(uri, 1, path), *bad_folder = NULL, *ignored = NULL;
    int dir = bad_uri != NULL ? -1 : open_folder(path, &bad_folder);
    *fd = -1;
    /* a host that wrote the path unescaped ("file:///tmp/50%", a literal "%20"): the literal
     * path, if that is the folder */
    if (dir < 0 && uri != NULL && strchr(uri, '%') != NULL && uri_path(uri, 0, literal) == NULL) {
        dir = open_folder(literal, &ignored);
        if (dir >= 0) memcpy(path, literal, sizeof path);
    }
    if (dir < 0 && bad_uri != NULL) {
        snprintf(why, cap, "Crane: the resource location is unusable: %s", bad_uri);
        return why;
    }
    if (dir < 0) {
        char shown[1028];
        printable(path, shown);
        snprintf(why, cap, "Crane: the resources folder %s is unusable: %s", shown, bad_folder);
        return why;
    }
    if (strstr(path, "%20") == NULL && utf8_valid((const unsigned char *)path)) {
        close(dir);
        snprintf(out, PATH_CAP + 8, "file://%s", path);
        return NULL;
    }
    snprintf(out, PATH_CAP + 8, "file:///proc/self/fd/%d", dir);
    {
        char probe[64];
        snprintf(probe, sizeof probe, "/proc/self/fd/%d/slavemodule.txt", dir);
        if (access(probe, R_OK) != 0) {
            close(dir);
            snprintf(why, cap,
                     "Crane: the resources folder's path holds \"%%20\" or bytes that are not "
                     "UTF-8, which pythonfmu misreads, and /proc (the way around it) is not "
                     "mounted: unpack the FMU into another folder");
            return why;
        }
    }
    *fd = dir;
    return NULL;
}

/* A call's status: fmi2Error if the slave logged an error during it. */
static fmi2Status settle(Shim *s, fmi2Status status)
{
    if (status == fmi2Fatal) {
        s->dead = 1;
        return fmi2Fatal;
    }
    if (s->errors > 0 && status < fmi2Error) return fmi2Error;
    return status;
}

#define GUARD(c)                                                                              \
    Shim *s = (Shim *)(c);                                                                    \
    if (s == NULL) return fmi2Error;                                                          \
    if (s->dead) {                                                                            \
        say(s, fmi2Fatal, "Crane: the instance failed fatally before; it cannot be used");   \
        return fmi2Fatal;                                                                     \
    }                                                                                         \
    s->errors = 0;                                                                            \
    pin_thread();

FMI2_Export const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

FMI2_Export const char *fmi2GetVersion(void) { return fmi2Version; }

FMI2_Export fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType,
                                          fmi2String fmuGUID, fmi2String fmuResourceLocation,
                                          const fmi2CallbackFunctions *functions,
                                          fmi2Boolean visible, fmi2Boolean loggingOn)
{
    if (functions == NULL) return NULL;
    Shim probe;
    memset(&probe, 0, sizeof probe);
    probe.host = *functions;
    probe.name = instanceName;
    if (fmuType != fmi2CoSimulation) {
        say(&probe, fmi2Error, "Crane: this FMU supports co-simulation only");
        return NULL;
    }
    pthread_once(&load_once, load_inner);
    if (load_error[0] != '\0') {
        say(&probe, fmi2Error, load_error);
        return NULL;
    }
    char location[PATH_CAP + 8], why[1400];
    int fd;
    Shim *s = (Shim *)calloc(1, sizeof *s);
    if (s == NULL) return NULL;
    s->host = *functions;
    s->mine = *functions;
    s->mine.logger = shim_logger;
    s->mine.componentEnvironment = s;
    s->name = instanceName;
    s->logging_on = loggingOn == fmi2True;
    s->resources_fd = -1;
    if (resource_folder(fmuResourceLocation, location, &fd, why, sizeof why) != NULL) {
        say(&probe, fmi2Error, why);
        free(s);
        return NULL;
    }
    s->resources_fd = fd;
    /* The inner library logs only with logging on: it always gets it, we filter. */
    s->inner = inner.Instantiate(instanceName, fmuType, fmuGUID, location, &s->mine, visible,
                                 fmi2True);
    if (s->inner == NULL || s->errors > 0) {
        if (s->inner != NULL) inner.FreeInstance(s->inner);
        if (s->resources_fd >= 0) close(s->resources_fd);
        free(s);
        return NULL;
    }
    return s;
}

FMI2_Export void fmi2FreeInstance(fmi2Component c)
{
    Shim *s = (Shim *)c;
    if (s == NULL) return;
    if (!s->dead) inner.FreeInstance(s->inner); /* after fmi2Fatal pythonfmu double-frees */
    if (s->resources_fd >= 0) close(s->resources_fd);
    free(s);
}

FMI2_Export fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn,
                                           size_t nCategories, const fmi2String categories[])
{
    Shim *s = (Shim *)c;
    (void)nCategories;
    (void)categories;
    if (s == NULL) return fmi2Error;
    s->logging_on = loggingOn == fmi2True;
    return fmi2OK;
}

#define FORWARD(f, params, args)                                                              \
    FMI2_Export fmi2Status fmi2##f params                                                     \
    {                                                                                         \
        GUARD(c)                                                                              \
        return settle(s, inner.f args);                                                       \
    }

FORWARD(SetupExperiment,
        (fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance, fmi2Real startTime,
         fmi2Boolean stopTimeDefined, fmi2Real stopTime),
        (s->inner, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime))
FORWARD(EnterInitializationMode, (fmi2Component c), (s->inner))
FORWARD(ExitInitializationMode, (fmi2Component c), (s->inner))
FORWARD(Terminate, (fmi2Component c), (s->inner))
FORWARD(Reset, (fmi2Component c), (s->inner))
FORWARD(GetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real v[]),
        (s->inner, vr, nvr, v))
FORWARD(GetInteger,
        (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer v[]),
        (s->inner, vr, nvr, v))
FORWARD(GetBoolean,
        (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean v[]),
        (s->inner, vr, nvr, v))
FORWARD(GetString,
        (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String v[]),
        (s->inner, vr, nvr, v))
FORWARD(SetReal,
        (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real v[]),
        (s->inner, vr, nvr, v))
FORWARD(SetInteger,
        (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer v[]),
        (s->inner, vr, nvr, v))
FORWARD(SetBoolean,
        (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean v[]),
        (s->inner, vr, nvr, v))
FORWARD(SetString,
        (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String v[]),
        (s->inner, vr, nvr, v))
FORWARD(GetFMUstate, (fmi2Component c, fmi2FMUstate *state), (s->inner, state))
FORWARD(SetFMUstate, (fmi2Component c, fmi2FMUstate state), (s->inner, state))
FORWARD(FreeFMUstate, (fmi2Component c, fmi2FMUstate *state), (s->inner, state))
FORWARD(SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate state, size_t *size),
        (s->inner, state, size))
FORWARD(SerializeFMUstate, (fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size),
        (s->inner, state, bytes, size))
FORWARD(DeSerializeFMUstate,
        (fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state),
        (s->inner, bytes, size, state))
FORWARD(GetDirectionalDerivative,
        (fmi2Component c, const fmi2ValueReference vUnknown[], size_t nUnknown,
         const fmi2ValueReference vKnown[], size_t nKnown, const fmi2Real dvKnown[],
         fmi2Real dvUnknown[]),
        (s->inner, vUnknown, nUnknown, vKnown, nKnown, dvKnown, dvUnknown))
FORWARD(SetRealInputDerivatives,
        (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer order[],
         const fmi2Real value[]),
        (s->inner, vr, nvr, order, value))
FORWARD(GetRealOutputDerivatives,
        (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer order[],
         fmi2Real value[]),
        (s->inner, vr, nvr, order, value))
FORWARD(DoStep,
        (fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
         fmi2Boolean noSetFMUStatePriorToCurrentPoint),
        (s->inner, currentCommunicationPoint, communicationStepSize,
         noSetFMUStatePriorToCurrentPoint))
FORWARD(CancelStep, (fmi2Component c), (s->inner))
FORWARD(GetStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Status *v), (s->inner, k, v))
FORWARD(GetRealStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Real *v), (s->inner, k, v))
FORWARD(GetIntegerStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Integer *v),
        (s->inner, k, v))
FORWARD(GetBooleanStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v),
        (s->inner, k, v))
FORWARD(GetStringStatus, (fmi2Component c, const fmi2StatusKind k, fmi2String *v),
        (s->inner, k, v))
