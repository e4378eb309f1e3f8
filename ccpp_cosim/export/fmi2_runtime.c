/*
 * The project's FMI 2.0 co-simulation runtime for pythonfmu slaves (binaries/linux64/<id>.runtime.so,
 * loaded by loader.c once a libpython is in the process).
 *
 * It owns everything FMI: the state machine (each call legal only in its states), the checks of
 * GUID, value references, causality and variability (tables compiled in from the FMU's model
 * description, runtime_model.h), resource-URI decoding, logging, and the Python interpreter's
 * start (once per process, UTF-8 mode, never finalised).  The Python side is the FMU's own
 * pythonfmu slave object: setup_experiment, enter/exit_initialization_mode, do_step, terminate,
 * get_<type>(vrs) and set_<type>(vrs, values), its log queue; runtime_boot.py (compiled in as
 * text) finds the slave class and imports the FMU's bundled modules apart from the process's.
 *
 * Failure rules: a Python exception in a call is fmi2Error with the exception logged, and the
 * instance is then in the error state (only get, reset and free are legal); an illegal call or
 * argument is fmi2Error with a message and changes nothing; a step the slave refuses is
 * fmi2Discard.  The slave object lives until fmi2FreeInstance or fmi2Reset, whatever status was
 * returned, and fmi2FreeInstance accepts NULL and instances it does not know.  Error, Fatal and
 * Discard messages always reach the host's logger; the others as loggingOn and the categories say.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#ifndef _GNU_SOURCE
#define _GNU_SOURCE
#endif
#include <dlfcn.h>
#include <math.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "fmi2Functions.h"
/* MODEL_GUID, MODEL_IDENTIFIER, RUNTIME_PYTHON, RUNTIME_NAMESPACES, RUNTIME_BOOT, N_VARS,
 * VARS[], N_CATEGORIES, CATEGORIES[]: */
#include "runtime_model.h"

enum state { INSTANTIATED, INITIALIZATION, STEP_COMPLETE, STEP_FAILED, TERMINATED, ERROR };
static const char *const STATE_NAMES[] = {"instantiated", "initialization mode",
                                          "stepping", "after a discarded step", "terminated",
                                          "error"};
enum kind { REAL, INTEGER, BOOLEAN, STRING, N_KINDS };
static const char *const KIND_NAMES[] = {"Real", "Integer", "Boolean", "String"};
static const char *const GETTERS[] = {"get_real", "get_integer", "get_boolean", "get_string"};
static const char *const SETTERS[] = {"set_real", "set_integer", "set_boolean", "set_string"};

#define STATES(...) state_mask((int[]){__VA_ARGS__, -1})
static unsigned state_mask(const int *states) {
    unsigned mask = 0;
    for (; *states >= 0; ++states) mask |= 1u << *states;
    return mask;
}

#define N_CACHED 8 /* value-reference lists kept as Python lists, per kind */

/* A value-reference list the host used, as a Python list, and, when the slave offers it
 * (_ccpp_batch: ModelSlave does), the dict and attribute names that hold those variables, so
 * that get and set are dict reads and writes with no Python call. */
typedef struct {
    size_t n;
    fmi2ValueReference *vrs;
    PyObject *list, *namespace, *names;
} cached_vrs;

typedef struct instance {
    struct instance *next_live;
    char *name;
    fmi2CallbackFunctions callbacks;
    int state;
    int logging_on;
    unsigned char categories[N_CATEGORIES + 1];
    int visible;
    double time;
    PyObject *slave, *queue, *getters[N_KINDS], *setters[N_KINDS], *do_step;
    cached_vrs cache[N_KINDS][N_CACHED];
    unsigned next_slot[N_KINDS];
    PyObject *strings; /* bytes objects behind the last fmi2GetString's pointers */
} instance;

/* ---- Instances the runtime knows: any other pointer is refused, never dereferenced. ------- */

static pthread_mutex_t live_lock = PTHREAD_MUTEX_INITIALIZER;
static instance *live = NULL;

static void add_live(instance *inst) {
    pthread_mutex_lock(&live_lock);
    inst->next_live = live;
    live = inst;
    pthread_mutex_unlock(&live_lock);
}

static int remove_live(instance *inst) {
    int found = 0;
    pthread_mutex_lock(&live_lock);
    for (instance **p = &live; *p != NULL; p = &(*p)->next_live) {
        if (*p == inst) {
            *p = inst->next_live;
            found = 1;
            break;
        }
    }
    pthread_mutex_unlock(&live_lock);
    return found;
}

static instance *known(fmi2Component c, const char *function) {
    pthread_mutex_lock(&live_lock);
    instance *found = live;
    while (found != NULL && found != (instance *)c) found = found->next_live;
    pthread_mutex_unlock(&live_lock);
    if (found == NULL) {
        fprintf(stderr, "%s: %s called with %s instance %p\n", MODEL_IDENTIFIER, function,
                c == NULL ? "a NULL" : "an unknown or freed", c);
    }
    return found;
}

/* ---- Logging --------------------------------------------------------------------------- */

static const char *status_category(fmi2Status status) {
    static const char *const names[] = {"logStatusOK", "logStatusWarning", "logStatusDiscard",
                                        "logStatusError", "logStatusFatal", "logStatusPending"};
    return (status >= 0 && status <= fmi2Pending) ? names[status] : "logAll";
}

static int category_index(const char *category) {
    for (int i = 0; i < N_CATEGORIES; ++i) {
        if (strcmp(CATEGORIES[i], category) == 0) return i;
    }
    return -1;
}

static int wanted(const instance *inst, fmi2Status status, const char *category) {
    if (status >= fmi2Error) return 1; /* errors: always, whatever loggingOn says */
    if (!inst->logging_on) return 0;
    int index = category_index(category);
    int all = category_index("logAll");
    return (index >= 0 && inst->categories[index]) || (all >= 0 && inst->categories[all]);
}

/* Hand one message to the host; '%' doubled, since the logger takes a printf format. */
static void emit(const instance *inst, fmi2Status status, const char *category,
                 const char *text) {
    if (inst->callbacks.logger == NULL || !wanted(inst, status, category)) return;
    size_t n = strlen(text), extra = 0;
    for (size_t i = 0; i < n; ++i) extra += text[i] == '%';
    char small[1024], *format = (n + extra < sizeof small) ? small : malloc(n + extra + 1);
    if (format == NULL) return;
    char *out = format;
    for (size_t i = 0; i < n; ++i) {
        *out++ = text[i];
        if (text[i] == '%') *out++ = '%';
    }
    *out = '\0';
    inst->callbacks.logger(inst->callbacks.componentEnvironment, inst->name, status, category,
                           format);
    if (format != small) free(format);
}

static void logf_(const instance *inst, fmi2Status status, const char *format, ...)
    __attribute__((format(printf, 3, 4)));
static void logf_(const instance *inst, fmi2Status status, const char *format, ...) {
    char text[2048];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    emit(inst, status, status_category(status), text);
}

static fmi2Status illegal(const instance *inst, const char *function) {
    logf_(inst, fmi2Error, "%s is not allowed %s%s", function,
          inst->state == ERROR ? "after an error" : "in state ",
          inst->state == ERROR ? "" : STATE_NAMES[inst->state]);
    return fmi2Error;
}

#define REQUIRE_STATE(inst, function, mask)                                                 \
    do {                                                                                    \
        if (!((mask) & (1u << (inst)->state))) return illegal((inst), (function));          \
    } while (0)

/* ---- Python: started once per process, never finalised ---------------------------------- */

static pthread_mutex_t python_lock = PTHREAD_MUTEX_INITIALIZER;
static PyObject *boot = NULL;         /* runtime_boot's namespace, this FMU's copy */
static PyObject *slave_class = NULL;  /* loaded once per FMU library */
static PyObject *fmu_modules = NULL;  /* the FMU's module namespaces (runtime_boot.FmuModules) */
static char resources_loaded[4096];   /* the folder slave_class came from */

static int start_python(char *error, size_t size) {
    if (Py_IsInitialized()) return 1;
    PyStatus status;
    PyPreConfig preconfig;
    PyPreConfig_InitPythonConfig(&preconfig);
    preconfig.utf8_mode = 1; /* paths and messages as UTF-8 whatever the locale */
    status = Py_PreInitialize(&preconfig);
    if (PyStatus_Exception(status)) goto failed;
    PyConfig config;
    PyConfig_InitPythonConfig(&config);
    config.install_signal_handlers = 0; /* the host's signals stay the host's */
    config.parse_argv = 0;
    const char *executable = getenv("CCPP_COSIM_PYTHON");
    if (executable == NULL || executable[0] == '\0') executable = RUNTIME_PYTHON;
    if (access(executable, X_OK) == 0) {
        /* Python finds its prefix, a venv's pyvenv.cfg and site-packages from the program name,
         * as when that executable runs. */
        status = PyConfig_SetBytesString(&config, &config.program_name, executable);
        if (PyStatus_Exception(status)) {
            PyConfig_Clear(&config);
            goto failed;
        }
    } else {
        fprintf(stderr, "%s: warning: python executable %s not found; Python uses its built-in "
                "prefix and may miss packages (set CCPP_COSIM_PYTHON)\n", MODEL_IDENTIFIER,
                executable);
    }
    status = Py_InitializeFromConfig(&config);
    PyConfig_Clear(&config);
    if (PyStatus_Exception(status)) goto failed;
    PyEval_SaveThread(); /* the GIL is taken per call */
    return 1;
failed:
    snprintf(error, size, "Python could not start: %s%s%s",
             status.func ? status.func : "", status.func ? ": " : "",
             status.err_msg ? status.err_msg : "unknown error");
    return 0;
}

/* The pending Python exception as one line (GIL held); clears it. */
static void exception_text(char *text, size_t size) {
    PyObject *type, *value, *traceback;
    PyErr_Fetch(&type, &value, &traceback);
    PyErr_NormalizeException(&type, &value, &traceback);
    if (value != NULL && traceback != NULL) PyException_SetTraceback(value, traceback);
    PyObject *line = NULL;
    if (boot != NULL && value != NULL) {
        PyObject *function = PyDict_GetItemString(boot, "exception_line");
        if (function != NULL) line = PyObject_CallOneArg(function, value);
    }
    if (line == NULL && value != NULL) {
        PyErr_Clear();
        line = PyObject_Str(value);
    }
    const char *utf8 = line != NULL ? PyUnicode_AsUTF8(line) : NULL;
    snprintf(text, size, "%s", utf8 != NULL ? utf8 : "unknown Python error");
    PyErr_Clear();
    Py_XDECREF(line);
    Py_XDECREF(type);
    Py_XDECREF(value);
    Py_XDECREF(traceback);
}

static int load_boot(char *error, size_t size) {
    if (boot != NULL) return 1;
    PyObject *namespace = PyDict_New();
    if (namespace == NULL) goto failed;
    PyDict_SetItemString(namespace, "__builtins__", PyEval_GetBuiltins());
    PyDict_SetItemString(namespace, "__name__", PyUnicode_FromString("_ccpp_fmi2_runtime"));
    PyObject *code = Py_CompileString(RUNTIME_BOOT, "ccpp_cosim/export/runtime_boot.py",
                                      Py_file_input);
    if (code == NULL) goto failed;
    PyObject *result = PyEval_EvalCode(code, namespace, namespace);
    Py_DECREF(code);
    if (result == NULL) goto failed;
    Py_DECREF(result);
    boot = namespace;
    return 1;
failed:
    exception_text(error, size);
    Py_XDECREF(namespace);
    return 0;
}

static PyObject *boot_call(const char *name, PyObject *args) {
    PyObject *function = PyDict_GetItemString(boot, name);
    if (function == NULL) {
        PyErr_Format(PyExc_RuntimeError, "runtime_boot has no %s", name);
        return NULL;
    }
    return PyObject_CallObject(function, args);
}

/* Import the FMU's slave class (once per library; again for a different resources folder). */
static int load_slave_class(const char *resources, char *error, size_t size) {
    if (slave_class != NULL && strcmp(resources_loaded, resources) == 0) return 1;
    PyObject *args = Py_BuildValue("(Ns)", PyUnicode_DecodeUTF8(resources, strlen(resources),
                                                                "surrogateescape"),
                                   RUNTIME_NAMESPACES);
    PyObject *loaded = args != NULL ? boot_call("load", args) : NULL;
    Py_XDECREF(args);
    if (loaded == NULL || !PyTuple_Check(loaded) || PyTuple_GET_SIZE(loaded) != 2) {
        if (loaded == NULL) {
            exception_text(error, size);
        } else {
            snprintf(error, size, "runtime_boot.load returned no (class, modules) pair");
        }
        Py_XDECREF(loaded);
        return 0;
    }
    Py_XDECREF(slave_class);
    Py_XDECREF(fmu_modules);
    slave_class = Py_NewRef(PyTuple_GET_ITEM(loaded, 0));
    fmu_modules = Py_NewRef(PyTuple_GET_ITEM(loaded, 1));
    Py_DECREF(loaded);
    snprintf(resources_loaded, sizeof resources_loaded, "%s", resources);
    return 1;
}

/* Forward the slave's queued log messages to the host (GIL held). */
static void drain_log(instance *inst) {
    if (inst->queue == NULL || PyList_GET_SIZE(inst->queue) == 0) return;
    PyObject *args = Py_BuildValue("(O)", inst->queue);
    PyObject *messages = args != NULL ? boot_call("drain", args) : NULL;
    Py_XDECREF(args);
    if (messages == NULL) {
        PyErr_Clear();
        return;
    }
    for (Py_ssize_t i = 0; i < PyList_GET_SIZE(messages); ++i) {
        int status;
        const char *category, *text;
        if (PyArg_ParseTuple(PyList_GET_ITEM(messages, i), "iss", &status, &category, &text)) {
            if (status < fmi2OK || status > fmi2Pending) status = fmi2Warning;
            emit(inst, (fmi2Status)status, category[0] ? category : status_category(status),
                 text);
        } else {
            PyErr_Clear();
        }
    }
    Py_DECREF(messages);
}

/* After a failed Python call (GIL held): log the exception unless the slave has just logged an
 * error of its own (its message says it better), move to the error state. */
static fmi2Status python_failed(instance *inst, const char *function) {
    char text[2048];
    exception_text(text, sizeof text);
    int slave_logged_error = 0;
    if (inst->queue != NULL) {
        for (Py_ssize_t i = 0; i < PyList_GET_SIZE(inst->queue); ++i) {
            PyObject *status = PyObject_GetAttrString(PyList_GET_ITEM(inst->queue, i), "status");
            long value = status != NULL ? PyLong_AsLong(status) : 0;
            PyErr_Clear();
            Py_XDECREF(status);
            slave_logged_error |= value >= fmi2Error;
        }
    }
    drain_log(inst);
    if (!slave_logged_error) logf_(inst, fmi2Error, "%s failed: %s", function, text);
    inst->state = ERROR;
    return fmi2Error;
}

/* Call slave.<method>(*args) for its effect (GIL held). */
static fmi2Status call_method(instance *inst, const char *function, const char *method,
                              PyObject *args) {
    PyObject *bound = PyObject_GetAttrString(inst->slave, method);
    PyObject *result = bound != NULL ? PyObject_CallObject(bound, args) : NULL;
    Py_XDECREF(bound);
    if (result == NULL) return python_failed(inst, function);
    Py_DECREF(result);
    drain_log(inst);
    return fmi2OK;
}

/* ---- Resource URIs (RFC 3986 file URIs, RFC 8089) -------------------------------------- */

static int hex_value(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* The local path of a file URI (file:/p, file:///p, file://localhost/p) or of a plain absolute
 * path, percent-decoded; 0 with a message on anything else. */
static int uri_to_path(const char *uri, char *path, size_t size, char *error, size_t esize) {
    const char *p = uri;
    if (strncasecmp(p, "file:", 5) == 0) {
        p += 5;
        if (strncmp(p, "//", 2) == 0) {
            p += 2;
            const char *slash = strchr(p, '/');
            size_t host = slash != NULL ? (size_t)(slash - p) : strlen(p);
            if (!(host == 0 || (host == 9 && strncasecmp(p, "localhost", 9) == 0))) {
                snprintf(error, esize, "resource location %s names host '%.*s': only local "
                         "files can be used", uri, (int)host, p);
                return 0;
            }
            p += host;
        }
    }
    if (*p != '/') {
        snprintf(error, esize, "resource location %s is not an absolute file URI", uri);
        return 0;
    }
    size_t n = 0;
    for (; *p != '\0' && *p != '?' && *p != '#'; ++p) {
        char c = *p;
        if (c == '%') {
            int high = hex_value(p[1]), low = high >= 0 ? hex_value(p[2]) : -1;
            if (low < 0) {
                snprintf(error, esize, "resource location %s: bad percent-encoding at '%.3s'",
                         uri, p);
                return 0;
            }
            c = (char)(high * 16 + low);
            p += 2;
            if (c == '\0') {
                snprintf(error, esize, "resource location %s encodes a NUL byte", uri);
                return 0;
            }
        }
        if (n + 1 >= size) {
            snprintf(error, esize, "resource location %s is too long", uri);
            return 0;
        }
        path[n++] = c;
    }
    while (n > 1 && path[n - 1] == '/') --n;
    path[n] = '\0';
    struct stat info;
    if (stat(path, &info) != 0 || !S_ISDIR(info.st_mode)) {
        snprintf(error, esize, "resource folder %s (from %s) does not exist", path, uri);
        return 0;
    }
    return 1;
}

/* resources/ next to this library's binaries/<platform>/ folder (a host that passes no URI). */
static int own_resources(char *path, size_t size) {
    Dl_info self;
    char guess[4096];
    if (dladdr((void *)&own_resources, &self) == 0 || self.dli_fname == NULL) return 0;
    const char *slash = strrchr(self.dli_fname, '/');
    if (slash == NULL) return 0;
    snprintf(guess, sizeof guess, "%.*s/../../resources", (int)(slash - self.dli_fname),
             self.dli_fname);
    char resolved[PATH_MAX];
    if (realpath(guess, resolved) == NULL) return 0;
    snprintf(path, size, "%s", resolved);
    return 1;
}

/* ---- Value references ------------------------------------------------------------------- */

static const var_info *variable(fmi2ValueReference vr) {
    return (vr < N_VARS && VARS[vr].present) ? &VARS[vr] : NULL;
}

/* 1 when every vr is a variable of this kind (settable in this state, for a set); else logs. */
static int check_vrs(instance *inst, const char *function, int kind,
                     const fmi2ValueReference vr[], size_t n, int setting) {
    if (n > 0 && vr == NULL) {
        logf_(inst, fmi2Error, "%s: the value-reference array is NULL", function);
        return 0;
    }
    for (size_t i = 0; i < n; ++i) {
        const var_info *var = variable(vr[i]);
        if (var == NULL || var->kind != kind) {
            if (var == NULL) {
                logf_(inst, fmi2Error, "%s: no variable has value reference %u", function,
                      vr[i]);
            } else {
                logf_(inst, fmi2Error, "%s: %s (value reference %u) is %s, not %s", function,
                      var->name, vr[i], KIND_NAMES[var->kind], KIND_NAMES[kind]);
            }
            return 0;
        }
        if (!setting) continue;
        int stepping = inst->state == STEP_COMPLETE;
        if (stepping ? !var->settable_stepping : !var->settable_initially) {
            logf_(inst, fmi2Error, "%s: %s is %s: it cannot be set%s", function, var->name,
                  var->what, stepping && var->settable_initially ? " after initialisation" : "");
            return 0;
        }
    }
    return 1;
}

/* The slave's own batch access to these variables, if it offers one (GIL held). */
static void find_batch(instance *inst, int kind, cached_vrs *entry) {
    PyObject *batch = PyObject_CallMethod(inst->slave, "_ccpp_batch", "sO", KIND_NAMES[kind],
                                          entry->list);
    if (batch != NULL && batch != Py_None && PyTuple_Check(batch) && PyTuple_GET_SIZE(batch) == 2 &&
        PyDict_Check(PyTuple_GET_ITEM(batch, 0)) && PyTuple_Check(PyTuple_GET_ITEM(batch, 1)) &&
        (size_t)PyTuple_GET_SIZE(PyTuple_GET_ITEM(batch, 1)) == entry->n) {
        entry->namespace = Py_NewRef(PyTuple_GET_ITEM(batch, 0));
        entry->names = Py_NewRef(PyTuple_GET_ITEM(batch, 1));
    }
    Py_XDECREF(batch);
    PyErr_Clear(); /* no batch access: the slave's get/set methods say what is wrong, if anything */
}

static void clear_entry(cached_vrs *entry) {
    Py_CLEAR(entry->list);
    Py_CLEAR(entry->namespace);
    Py_CLEAR(entry->names);
    free(entry->vrs);
    entry->vrs = NULL;
    entry->n = 0;
}

/* The cache entry of these value references (GIL held), made on first use; NULL on no memory. */
static cached_vrs *vr_entry(instance *inst, int kind, const fmi2ValueReference vr[], size_t n) {
    cached_vrs *cache = inst->cache[kind];
    for (int i = 0; i < N_CACHED; ++i) {
        if (cache[i].list != NULL && cache[i].n == n &&
            memcmp(cache[i].vrs, vr, n * sizeof *vr) == 0) {
            return &cache[i];
        }
    }
    PyObject *list = PyList_New((Py_ssize_t)n);
    fmi2ValueReference *copy = malloc(n * sizeof *vr + 1);
    if (list == NULL || copy == NULL) {
        Py_XDECREF(list);
        free(copy);
        return NULL;
    }
    for (size_t i = 0; i < n; ++i) PyList_SET_ITEM(list, i, PyLong_FromUnsignedLong(vr[i]));
    memcpy(copy, vr, n * sizeof *vr);
    cached_vrs *slot = &cache[inst->next_slot[kind]++ % N_CACHED];
    clear_entry(slot);
    slot->n = n;
    slot->vrs = copy;
    slot->list = list;
    find_batch(inst, kind, slot);
    return slot;
}

/* ---- Instances -------------------------------------------------------------------------- */

static void release_slave(instance *inst) { /* GIL held */
    Py_CLEAR(inst->slave);
    Py_CLEAR(inst->queue);
    Py_CLEAR(inst->do_step);
    Py_CLEAR(inst->strings);
    for (int k = 0; k < N_KINDS; ++k) {
        Py_CLEAR(inst->getters[k]);
        Py_CLEAR(inst->setters[k]);
        for (int i = 0; i < N_CACHED; ++i) clear_entry(&inst->cache[k][i]);
    }
}

/* A fresh slave object (GIL held); 0 with the exception logged. */
static int new_slave(instance *inst, const char *function) {
    PyObject *args = Py_BuildValue("(OsNO)", slave_class, inst->name,
                                   PyUnicode_DecodeUTF8(resources_loaded,
                                                        strlen(resources_loaded),
                                                        "surrogateescape"),
                                   inst->visible ? Py_True : Py_False);
    PyObject *slave = args != NULL ? boot_call("new_slave", args) : NULL;
    Py_XDECREF(args);
    if (slave == NULL) {
        python_failed(inst, function);
        return 0;
    }
    inst->slave = slave;
    args = Py_BuildValue("(O)", slave);
    inst->queue = args != NULL ? boot_call("log_queue", args) : NULL;
    Py_XDECREF(args);
    inst->do_step = PyObject_GetAttrString(slave, "do_step");
    for (int k = 0; k < N_KINDS && inst->do_step != NULL; ++k) {
        inst->getters[k] = PyObject_GetAttrString(slave, GETTERS[k]);
        inst->setters[k] = PyObject_GetAttrString(slave, SETTERS[k]);
        if (inst->getters[k] == NULL || inst->setters[k] == NULL) break;
    }
    if (PyErr_Occurred()) {
        python_failed(inst, function);
        return 0;
    }
    drain_log(inst);
    inst->time = 0.0;
    return 1;
}

static void free_instance(instance *inst) {
    free(inst->name);
    free(inst);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    instance *inst = calloc(1, sizeof *inst);
    if (inst == NULL) return NULL;
    inst->name = strdup(instanceName != NULL ? instanceName : "");
    if (functions != NULL) inst->callbacks = *functions;
    inst->logging_on = loggingOn != fmi2False;
    memset(inst->categories, 1, sizeof inst->categories);
    inst->visible = visible != fmi2False;
    inst->state = INSTANTIATED;
    char error[2048] = "", resources[4096];
    if (inst->name == NULL) {
        free_instance(inst);
        return NULL;
    }
    if (instanceName == NULL || instanceName[0] == '\0') {
        logf_(inst, fmi2Error, "fmi2Instantiate: the instance name is empty");
        goto refused;
    }
    if (fmuType != fmi2CoSimulation) {
        logf_(inst, fmi2Error, "fmi2Instantiate: %s is a co-simulation FMU only (fmuType %d)",
              MODEL_IDENTIFIER, (int)fmuType);
        goto refused;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, MODEL_GUID) != 0) {
        logf_(inst, fmi2Error, "fmi2Instantiate: GUID %s is not this FMU's (%s): the "
              "modelDescription.xml and the binary do not belong together",
              fmuGUID != NULL ? fmuGUID : "(NULL)", MODEL_GUID);
        goto refused;
    }
    if (fmuResourceLocation == NULL || fmuResourceLocation[0] == '\0') {
        if (!own_resources(resources, sizeof resources)) {
            logf_(inst, fmi2Error, "fmi2Instantiate: no resource location given and no "
                  "resources folder next to the binary");
            goto refused;
        }
    } else if (!uri_to_path(fmuResourceLocation, resources, sizeof resources, error,
                            sizeof error)) {
        logf_(inst, fmi2Error, "fmi2Instantiate: %s", error);
        goto refused;
    }
    pthread_mutex_lock(&python_lock);
    int ready = start_python(error, sizeof error);
    if (ready) {
        PyGILState_STATE gil = PyGILState_Ensure();
        ready = load_boot(error, sizeof error) && load_slave_class(resources, error,
                                                                   sizeof error);
        if (ready) {
            ready = new_slave(inst, "fmi2Instantiate");
            if (!ready) release_slave(inst);
            error[0] = '\0'; /* new_slave logged it */
        }
        PyGILState_Release(gil);
    }
    pthread_mutex_unlock(&python_lock);
    if (!ready) {
        if (error[0]) logf_(inst, fmi2Error, "fmi2Instantiate: %s", error);
        goto refused;
    }
    inst->state = INSTANTIATED;
    add_live(inst);
    return inst;
refused:
    free_instance(inst);
    return NULL;
}

void fmi2FreeInstance(fmi2Component c) {
    if (c == NULL) return;
    instance *inst = (instance *)c;
    if (!remove_live(inst)) {
        fprintf(stderr, "%s: fmi2FreeInstance of an unknown or already freed instance %p: "
                "ignored\n", MODEL_IDENTIFIER, c);
        return;
    }
    PyGILState_STATE gil = PyGILState_Ensure();
    release_slave(inst);
    PyGILState_Release(gil);
    free_instance(inst);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    instance *inst = known(c, "fmi2SetDebugLogging");
    if (inst == NULL) return fmi2Error;
    if (nCategories == 0) {
        inst->logging_on = loggingOn != fmi2False;
        memset(inst->categories, 1, sizeof inst->categories);
        return fmi2OK;
    }
    if (categories == NULL) {
        logf_(inst, fmi2Error, "fmi2SetDebugLogging: %zu categories but a NULL array",
              nCategories);
        return fmi2Error;
    }
    for (size_t i = 0; i < nCategories; ++i) {
        if (categories[i] == NULL || category_index(categories[i]) < 0) {
            logf_(inst, fmi2Error, "fmi2SetDebugLogging: unknown log category %s",
                  categories[i] != NULL ? categories[i] : "(NULL)");
            return fmi2Error;
        }
    }
    if (!inst->logging_on) memset(inst->categories, 0, sizeof inst->categories);
    for (size_t i = 0; i < nCategories; ++i) {
        inst->categories[category_index(categories[i])] = loggingOn != fmi2False;
    }
    inst->logging_on = 0;
    for (int i = 0; i < N_CATEGORIES; ++i) inst->logging_on |= inst->categories[i];
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    instance *inst = known(c, "fmi2SetupExperiment");
    if (inst == NULL) return fmi2Error;
    REQUIRE_STATE(inst, "fmi2SetupExperiment", STATES(INSTANTIATED));
    if (!isfinite(startTime) || (stopTimeDefined && !(stopTime >= startTime)) ||
        (toleranceDefined && !(tolerance > 0))) {
        logf_(inst, fmi2Error, "fmi2SetupExperiment: invalid start %g, stop %g (%s), "
              "tolerance %g (%s)", startTime, stopTime, stopTimeDefined ? "defined" : "not defined",
              tolerance, toleranceDefined ? "defined" : "not defined");
        return fmi2Error;
    }
    PyGILState_STATE gil = PyGILState_Ensure();
    PyObject *args = Py_BuildValue("(OdNN)", inst->slave, startTime,
                                   stopTimeDefined ? PyFloat_FromDouble(stopTime) : Py_NewRef(Py_None),
                                   toleranceDefined ? PyFloat_FromDouble(tolerance) : Py_NewRef(Py_None));
    PyObject *result = args != NULL ? boot_call("setup_experiment", args) : NULL;
    Py_XDECREF(args);
    fmi2Status status = fmi2OK;
    if (result == NULL) {
        status = python_failed(inst, "fmi2SetupExperiment");
    } else {
        Py_DECREF(result);
        drain_log(inst);
        inst->time = startTime;
    }
    PyGILState_Release(gil);
    return status;
}

static fmi2Status lifecycle(fmi2Component c, const char *function, unsigned allowed,
                            const char *method, int next_state) {
    instance *inst = known(c, function);
    if (inst == NULL) return fmi2Error;
    REQUIRE_STATE(inst, function, allowed);
    PyGILState_STATE gil = PyGILState_Ensure();
    fmi2Status status = call_method(inst, function, method, NULL);
    PyGILState_Release(gil);
    if (status == fmi2OK) inst->state = next_state;
    return status;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    return lifecycle(c, "fmi2EnterInitializationMode", STATES(INSTANTIATED),
                     "enter_initialization_mode", INITIALIZATION);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    return lifecycle(c, "fmi2ExitInitializationMode", STATES(INITIALIZATION),
                     "exit_initialization_mode", STEP_COMPLETE);
}

fmi2Status fmi2Terminate(fmi2Component c) {
    instance *inst = known(c, "fmi2Terminate");
    if (inst == NULL) return fmi2Error;
    if (STATES(INSTANTIATED, INITIALIZATION, ERROR) & (1u << inst->state)) {
        /* FMI 2.0 does not allow it here, but masters clean up with it (libcosim throws from a
         * destructor, and aborts, on anything worse than a warning): do nothing, say so. */
        logf_(inst, fmi2Warning, "fmi2Terminate %s%s: nothing to terminate",
              inst->state == ERROR ? "after an error" : "in state ",
              inst->state == ERROR ? "" : STATE_NAMES[inst->state]);
        return fmi2Warning;
    }
    return lifecycle(c, "fmi2Terminate", STATES(STEP_COMPLETE, STEP_FAILED), "terminate",
                     TERMINATED);
}

fmi2Status fmi2Reset(fmi2Component c) {
    instance *inst = known(c, "fmi2Reset");
    if (inst == NULL) return fmi2Error;
    PyGILState_STATE gil = PyGILState_Ensure();
    release_slave(inst);
    int ok = new_slave(inst, "fmi2Reset");
    PyGILState_Release(gil);
    inst->state = ok ? INSTANTIATED : ERROR;
    return ok ? fmi2OK : fmi2Error;
}

/* ---- Values ----------------------------------------------------------------------------- */

static const unsigned GET_STATES = (1u << INITIALIZATION) | (1u << STEP_COMPLETE) |
                                   (1u << STEP_FAILED) | (1u << TERMINATED) | (1u << ERROR);
static const unsigned SET_STATES = (1u << INSTANTIATED) | (1u << INITIALIZATION) |
                                   (1u << STEP_COMPLETE);

/* slave.get_<kind>(vrs) into `out` through `store` (GIL taken here). */
typedef int (*store_fn)(PyObject *item, void *out, size_t i, instance *inst);

static fmi2Status get_values(fmi2Component c, const char *function, int kind,
                             const fmi2ValueReference vr[], size_t n, void *out,
                             store_fn store) {
    instance *inst = known(c, function);
    if (inst == NULL) return fmi2Error;
    REQUIRE_STATE(inst, function, GET_STATES);
    if (n == 0) return fmi2OK;
    if (out == NULL) {
        logf_(inst, fmi2Error, "%s: the value array is NULL", function);
        return fmi2Error;
    }
    if (!check_vrs(inst, function, kind, vr, n, 0)) return fmi2Error;
    if (inst->slave == NULL) {
        logf_(inst, fmi2Error, "%s: the instance has no model (its reset failed)", function);
        return fmi2Error;
    }
    PyGILState_STATE gil = PyGILState_Ensure();
    fmi2Status status = fmi2OK;
    cached_vrs *entry = vr_entry(inst, kind, vr, n);
    if (entry != NULL && entry->namespace != NULL) { /* the slave's variables, read directly */
        size_t i = 0;
        for (; i < n; ++i) {
            PyObject *item = PyDict_GetItem(entry->namespace, PyTuple_GET_ITEM(entry->names, i));
            if (item == NULL || !store(item, out, i, inst)) break;
        }
        if (i == n) {
            PyGILState_Release(gil);
            return fmi2OK;
        }
        PyErr_Clear(); /* not a plain attribute after all: ask the slave */
    }
    PyObject *vrs = entry != NULL ? entry->list : NULL;
    PyObject *result = vrs != NULL ? PyObject_CallOneArg(inst->getters[kind], vrs) : NULL;
    PyObject *fast = result != NULL ? PySequence_Fast(result, "values") : NULL;
    if (fast == NULL) {
        status = python_failed(inst, function);
    } else if ((size_t)PySequence_Fast_GET_SIZE(fast) != n) {
        logf_(inst, fmi2Error, "%s: the slave returned %zd values for %zu references",
              function, PySequence_Fast_GET_SIZE(fast), n);
        status = fmi2Error;
    } else {
        PyObject **items = PySequence_Fast_ITEMS(fast);
        for (size_t i = 0; i < n && status == fmi2OK; ++i) {
            if (!store(items[i], out, i, inst)) status = python_failed(inst, function);
        }
        if (status == fmi2OK) drain_log(inst);
    }
    Py_XDECREF(fast);
    Py_XDECREF(result);
    PyGILState_Release(gil);
    return status;
}

static int store_real(PyObject *item, void *out, size_t i, instance *inst) {
    (void)inst;
    if (PyFloat_CheckExact(item)) {
        ((fmi2Real *)out)[i] = PyFloat_AS_DOUBLE(item);
        return 1;
    }
    double value = PyFloat_AsDouble(item);
    ((fmi2Real *)out)[i] = value;
    return !(value == -1.0 && PyErr_Occurred());
}

static int store_integer(PyObject *item, void *out, size_t i, instance *inst) {
    (void)inst;
    int overflow = 0;
    long value = PyLong_AsLongAndOverflow(item, &overflow);
    if (overflow || value > INT32_MAX || value < INT32_MIN) {
        if (!PyErr_Occurred()) PyErr_SetString(PyExc_OverflowError, "value out of fmi2Integer range");
        return 0;
    }
    ((fmi2Integer *)out)[i] = (fmi2Integer)value;
    return !(value == -1 && PyErr_Occurred());
}

static int store_boolean(PyObject *item, void *out, size_t i, instance *inst) {
    (void)inst;
    int value = PyObject_IsTrue(item);
    ((fmi2Boolean *)out)[i] = value > 0 ? fmi2True : fmi2False;
    return value >= 0;
}

static int store_string(PyObject *item, void *out, size_t i, instance *inst) {
    PyObject *bytes = PyUnicode_Check(item) ? PyUnicode_AsEncodedString(item, "utf-8",
                                                                        "surrogateescape")
                                            : NULL;
    if (bytes == NULL) {
        if (!PyErr_Occurred()) PyErr_SetString(PyExc_TypeError, "String value is not a str");
        return 0;
    }
    if (PyList_Append(inst->strings, bytes) != 0) {
        Py_DECREF(bytes);
        return 0;
    }
    Py_DECREF(bytes);
    ((fmi2String *)out)[i] = PyBytes_AS_STRING(bytes); /* kept alive by inst->strings */
    return 1;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                       fmi2Real value[]) {
    return get_values(c, "fmi2GetReal", REAL, vr, n, value, store_real);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          fmi2Integer value[]) {
    return get_values(c, "fmi2GetInteger", INTEGER, vr, n, value, store_integer);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          fmi2Boolean value[]) {
    return get_values(c, "fmi2GetBoolean", BOOLEAN, vr, n, value, store_boolean);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         fmi2String value[]) {
    instance *inst = known(c, "fmi2GetString");
    if (inst == NULL) return fmi2Error;
    PyGILState_STATE gil = PyGILState_Ensure();
    Py_XSETREF(inst->strings, PyList_New(0)); /* the previous call's strings go now */
    PyGILState_Release(gil);
    if (inst->strings == NULL) return fmi2Error;
    return get_values(c, "fmi2GetString", STRING, vr, n, value, store_string);
}

/* slave.set_<kind>(vrs, values), the values converted by `item` (GIL taken here). */
typedef PyObject *(*item_fn)(const void *values, size_t i);

static fmi2Status set_values(fmi2Component c, const char *function, int kind,
                             const fmi2ValueReference vr[], size_t n, const void *values,
                             item_fn item) {
    instance *inst = known(c, function);
    if (inst == NULL) return fmi2Error;
    REQUIRE_STATE(inst, function, SET_STATES);
    if (n == 0) return fmi2OK;
    if (values == NULL) {
        logf_(inst, fmi2Error, "%s: the value array is NULL", function);
        return fmi2Error;
    }
    if (!check_vrs(inst, function, kind, vr, n, 1)) return fmi2Error;
    PyGILState_STATE gil = PyGILState_Ensure();
    fmi2Status status = fmi2OK;
    cached_vrs *entry = vr_entry(inst, kind, vr, n);
    if (entry != NULL && entry->namespace != NULL) { /* the slave's variables, written directly */
        for (size_t i = 0; i < n && status == fmi2OK; ++i) {
            PyObject *value = item(values, i);
            if (value == NULL ||
                PyDict_SetItem(entry->namespace, PyTuple_GET_ITEM(entry->names, i), value) != 0) {
                status = python_failed(inst, function);
            }
            Py_XDECREF(value);
        }
        PyGILState_Release(gil);
        return status;
    }
    PyObject *vrs = entry != NULL ? entry->list : NULL;
    PyObject *list = vrs != NULL ? PyList_New((Py_ssize_t)n) : NULL;
    for (size_t i = 0; list != NULL && i < n; ++i) {
        PyObject *value = item(values, i);
        if (value == NULL) {
            Py_CLEAR(list);
            break;
        }
        PyList_SET_ITEM(list, i, value);
    }
    PyObject *result = list != NULL ? PyObject_CallFunctionObjArgs(inst->setters[kind], vrs,
                                                                   list, NULL)
                                    : NULL;
    if (result == NULL) {
        status = python_failed(inst, function);
    } else {
        drain_log(inst);
    }
    Py_XDECREF(result);
    Py_XDECREF(list);
    PyGILState_Release(gil);
    return status;
}

static PyObject *real_item(const void *values, size_t i) {
    return PyFloat_FromDouble(((const fmi2Real *)values)[i]);
}

static PyObject *integer_item(const void *values, size_t i) {
    return PyLong_FromLong(((const fmi2Integer *)values)[i]);
}

static PyObject *boolean_item(const void *values, size_t i) {
    return PyBool_FromLong(((const fmi2Boolean *)values)[i] != fmi2False);
}

static PyObject *string_item(const void *values, size_t i) {
    const char *text = ((const fmi2String *)values)[i];
    if (text == NULL) {
        PyErr_SetString(PyExc_ValueError, "String value is NULL");
        return NULL;
    }
    return PyUnicode_DecodeUTF8(text, (Py_ssize_t)strlen(text), "surrogateescape");
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                       const fmi2Real value[]) {
    return set_values(c, "fmi2SetReal", REAL, vr, n, value, real_item);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Integer value[]) {
    return set_values(c, "fmi2SetInteger", INTEGER, vr, n, value, integer_item);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Boolean value[]) {
    return set_values(c, "fmi2SetBoolean", BOOLEAN, vr, n, value, boolean_item);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         const fmi2String value[]) {
    return set_values(c, "fmi2SetString", STRING, vr, n, value, string_item);
}

/* ---- Stepping --------------------------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    instance *inst = known(c, "fmi2DoStep");
    if (inst == NULL) return fmi2Error;
    REQUIRE_STATE(inst, "fmi2DoStep", STATES(STEP_COMPLETE));
    if (!isfinite(currentCommunicationPoint) || !isfinite(communicationStepSize) ||
        !(communicationStepSize > 0)) {
        logf_(inst, fmi2Error, "fmi2DoStep: communication point %g and step %g: the step must "
              "be positive and both finite", currentCommunicationPoint, communicationStepSize);
        return fmi2Error;
    }
    PyGILState_STATE gil = PyGILState_Ensure();
    PyObject *args[2] = {PyFloat_FromDouble(currentCommunicationPoint),
                         PyFloat_FromDouble(communicationStepSize)};
    PyObject *result = (args[0] != NULL && args[1] != NULL)
                           ? PyObject_Vectorcall(inst->do_step, args, 2, NULL)
                           : NULL;
    Py_XDECREF(args[0]);
    Py_XDECREF(args[1]);
    fmi2Status status;
    if (result == NULL) {
        status = python_failed(inst, "fmi2DoStep");
    } else {
        int done = PyObject_IsTrue(result);
        Py_DECREF(result);
        if (done < 0) {
            status = python_failed(inst, "fmi2DoStep");
        } else {
            drain_log(inst);
            if (done) {
                inst->time = currentCommunicationPoint + communicationStepSize;
                status = fmi2OK;
            } else {
                inst->state = STEP_FAILED;
                status = fmi2Discard;
            }
        }
    }
    PyGILState_Release(gil);
    return status;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    instance *inst = known(c, "fmi2CancelStep");
    if (inst == NULL) return fmi2Error;
    logf_(inst, fmi2Error, "fmi2CancelStep: steps are never asynchronous here (no step to "
          "cancel)");
    return fmi2Error;
}

static fmi2Status no_status(fmi2Component c, const char *function, int kind) {
    instance *inst = known(c, function);
    if (inst == NULL) return fmi2Error;
    REQUIRE_STATE(inst, function, STATES(STEP_COMPLETE, STEP_FAILED));
    logf_(inst, fmi2Discard, "%s: status kind %d is not provided (steps are synchronous)",
          function, kind);
    return fmi2Discard;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)value;
    return no_status(c, "fmi2GetStatus", (int)s);
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    instance *inst = known(c, "fmi2GetRealStatus");
    if (inst == NULL) return fmi2Error;
    if (s != fmi2LastSuccessfulTime || value == NULL) return no_status(c, "fmi2GetRealStatus", (int)s);
    REQUIRE_STATE(inst, "fmi2GetRealStatus", STATES(STEP_COMPLETE, STEP_FAILED));
    *value = inst->time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)value;
    return no_status(c, "fmi2GetIntegerStatus", (int)s);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    instance *inst = known(c, "fmi2GetBooleanStatus");
    if (inst == NULL) return fmi2Error;
    if (s != fmi2Terminated || value == NULL) return no_status(c, "fmi2GetBooleanStatus", (int)s);
    REQUIRE_STATE(inst, "fmi2GetBooleanStatus", STATES(STEP_COMPLETE, STEP_FAILED));
    /* without state rollback a discarded step cannot be retried: the slave asks to end the
     * run (FMI 2.0, 4.2.3; fmpy then returns the results so far). Its logged message says why. */
    *value = inst->state == STEP_FAILED ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)value;
    return no_status(c, "fmi2GetStringStatus", (int)s);
}

/* ---- Capabilities the model description does not claim --------------------------------- */

static fmi2Status unsupported(fmi2Component c, const char *function, const char *what) {
    instance *inst = known(c, function);
    if (inst == NULL) return fmi2Error;
    logf_(inst, fmi2Error, "%s: %s is not supported by this FMU (see its modelDescription.xml)",
          function, what);
    return fmi2Error;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
    (void)s;
    return unsupported(c, "fmi2GetFMUstate", "FMU state handling");
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
    (void)s;
    return unsupported(c, "fmi2SetFMUstate", "FMU state handling");
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) {
    (void)s;
    return unsupported(c, "fmi2FreeFMUstate", "FMU state handling");
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size) {
    (void)s;
    (void)size;
    return unsupported(c, "fmi2SerializedFMUstateSize", "FMU state serialisation");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte bytes[],
                                 size_t size) {
    (void)s;
    (void)bytes;
    (void)size;
    return unsupported(c, "fmi2SerializeFMUstate", "FMU state serialisation");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate *s) {
    (void)bytes;
    (void)size;
    (void)s;
    return unsupported(c, "fmi2DeSerializeFMUstate", "FMU state serialisation");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference unknown[],
                                        size_t nUnknown, const fmi2ValueReference known_[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    (void)unknown, (void)nUnknown, (void)known_, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    return unsupported(c, "fmi2GetDirectionalDerivative", "a directional derivative");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t n, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    (void)vr, (void)n, (void)order, (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives", "input interpolation");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t n, const fmi2Integer order[],
                                        fmi2Real value[]) {
    (void)vr, (void)n, (void)order, (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives", "output derivatives");
}
