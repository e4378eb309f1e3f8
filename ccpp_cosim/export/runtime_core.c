/*
 * The part of the project's FMI runtimes that FMI 2.0 and FMI 3.0 share (see runtime_core.h).
 *
 * Failure rules, the same in both: a Python exception in a call is Error with the exception
 * logged, and the instance is then in the error state (only get, reset and free are legal); an
 * illegal call or argument is Error with a message and changes nothing; a step the slave
 * refuses is Discard.  The slave object lives until free or reset, whatever status was
 * returned, and free accepts NULL and instances it does not know.
 */
#include "runtime_core.h"

#ifndef _GNU_SOURCE
#define _GNU_SOURCE
#endif
#include <dlfcn.h>
#include <limits.h>
#include <math.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

static const char *const STATE_NAMES[] = {"instantiated", "initialization mode",
                                          "stepping", "after a discarded step", "terminated",
                                          "error"};

unsigned rt_state_mask(const int *states) {
    unsigned mask = 0;
    for (; *states >= 0; ++states) mask |= 1u << *states;
    return mask;
}

const unsigned RT_GET_STATES = (1u << RT_INITIALIZATION) | (1u << RT_STEP_COMPLETE) |
                               (1u << RT_STEP_FAILED) | (1u << RT_TERMINATED) |
                               (1u << RT_ERROR_STATE);
const unsigned RT_SET_STATES = (1u << RT_INSTANTIATED) | (1u << RT_INITIALIZATION) |
                               (1u << RT_STEP_COMPLETE);

/* ---- Instances the runtime knows: any other pointer is refused, never dereferenced. ------- */

static pthread_mutex_t live_lock = PTHREAD_MUTEX_INITIALIZER;
static rt_instance *live = NULL;

rt_instance *rt_create(const char *name, int visible, int logging_on, void *environment,
                       void (*logger)(void), rt_sink sink) {
    rt_instance *inst = calloc(1, sizeof *inst);
    if (inst == NULL) return NULL;
    inst->name = strdup(name != NULL ? name : "");
    if (inst->name == NULL) {
        free(inst);
        return NULL;
    }
    inst->environment = environment;
    inst->logger = logger;
    inst->sink = sink;
    inst->logging_on = logging_on;
    memset(inst->categories, 1, sizeof inst->categories);
    inst->visible = visible;
    inst->state = RT_INSTANTIATED;
    return inst;
}

void rt_destroy(rt_instance *inst) {
    free(inst->name);
    free(inst);
}

void rt_add_live(rt_instance *inst) {
    pthread_mutex_lock(&live_lock);
    inst->next_live = live;
    live = inst;
    pthread_mutex_unlock(&live_lock);
}

static int remove_live(rt_instance *inst) {
    int found = 0;
    pthread_mutex_lock(&live_lock);
    for (rt_instance **p = &live; *p != NULL; p = &(*p)->next_live) {
        if (*p == inst) {
            *p = inst->next_live;
            found = 1;
            break;
        }
    }
    pthread_mutex_unlock(&live_lock);
    return found;
}

rt_instance *rt_known(void *c, const char *function) {
    pthread_mutex_lock(&live_lock);
    rt_instance *found = live;
    while (found != NULL && found != (rt_instance *)c) found = found->next_live;
    pthread_mutex_unlock(&live_lock);
    if (found == NULL) {
        fprintf(stderr, "%s: %s called with %s instance %p\n", MODEL_IDENTIFIER, function,
                c == NULL ? "a NULL" : "an unknown or freed", c);
    }
    return found;
}

/* ---- Logging --------------------------------------------------------------------------- */

static const char *status_category(int status) {
    static const char *const names[] = {"logStatusOK", "logStatusWarning", "logStatusDiscard",
                                        "logStatusError", "logStatusFatal", "logStatusPending"};
    return (status >= RT_OK && status <= RT_PENDING) ? names[status] : "logAll";
}

static int category_index(const char *category) {
    for (int i = 0; i < N_CATEGORIES; ++i) {
        if (strcmp(CATEGORIES[i], category) == 0) return i;
    }
    return -1;
}

static int wanted(const rt_instance *inst, int status, const char *category) {
    if (status >= RT_ERROR) return 1; /* errors: always, whatever loggingOn says */
    if (!inst->logging_on) return 0;
    int index = category_index(category);
    int all = category_index("logAll");
    return (index >= 0 && inst->categories[index]) || (all >= 0 && inst->categories[all]);
}

void rt_emit(const rt_instance *inst, int status, const char *category, const char *text) {
    if (inst->logger == NULL || !wanted(inst, status, category)) return;
    inst->sink(inst, status, category, text);
}

void rt_log(const rt_instance *inst, int status, const char *format, ...) {
    char text[2048];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    rt_emit(inst, status, status_category(status), text);
}

int rt_illegal(const rt_instance *inst, const char *function) {
    rt_log(inst, RT_ERROR, "%s is not allowed %s%s", function,
           inst->state == RT_ERROR_STATE ? "after an error" : "in state ",
           inst->state == RT_ERROR_STATE ? "" : STATE_NAMES[inst->state]);
    return RT_ERROR;
}

int rt_set_debug_logging(void *c, const char *function, int on, size_t n,
                         const char *const categories[]) {
    rt_instance *inst = rt_known(c, function);
    if (inst == NULL) return RT_ERROR;
    if (n == 0) {
        inst->logging_on = on;
        memset(inst->categories, 1, sizeof inst->categories);
        return RT_OK;
    }
    if (categories == NULL) {
        rt_log(inst, RT_ERROR, "%s: %zu categories but a NULL array", function, n);
        return RT_ERROR;
    }
    for (size_t i = 0; i < n; ++i) {
        if (categories[i] == NULL || category_index(categories[i]) < 0) {
            rt_log(inst, RT_ERROR, "%s: unknown log category %s", function,
                   categories[i] != NULL ? categories[i] : "(NULL)");
            return RT_ERROR;
        }
    }
    if (!inst->logging_on) memset(inst->categories, 0, sizeof inst->categories);
    for (size_t i = 0; i < n; ++i) inst->categories[category_index(categories[i])] = on;
    inst->logging_on = 0;
    for (int i = 0; i < N_CATEGORIES; ++i) inst->logging_on |= inst->categories[i];
    return RT_OK;
}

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
    PyDict_SetItemString(namespace, "__name__", PyUnicode_FromString(RT_VERSION.boot_name));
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

static PyObject *utf8_text(const char *text) {
    return PyUnicode_DecodeUTF8(text, (Py_ssize_t)strlen(text), "surrogateescape");
}

/* Import the FMU's slave class (once per library; again for a different resources folder). */
static int load_slave_class(const char *resources, char *error, size_t size) {
    if (slave_class != NULL && strcmp(resources_loaded, resources) == 0) return 1;
    PyObject *args = Py_BuildValue("(Nss)", utf8_text(resources), RUNTIME_NAMESPACES,
                                   RT_VERSION.slave_base);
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
static void drain_log(rt_instance *inst) {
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
            if (status < RT_OK || status > RT_PENDING) status = RT_WARNING;
            rt_emit(inst, status, category[0] ? category : status_category(status), text);
        } else {
            PyErr_Clear();
        }
    }
    Py_DECREF(messages);
}

/* After a failed Python call (GIL held): log the exception unless the slave has just logged an
 * error of its own (its message says it better), move to the error state. */
static int python_failed(rt_instance *inst, const char *function) {
    char text[2048];
    exception_text(text, sizeof text);
    int slave_logged_error = 0;
    if (inst->queue != NULL) {
        for (Py_ssize_t i = 0; i < PyList_GET_SIZE(inst->queue); ++i) {
            PyObject *status = PyObject_GetAttrString(PyList_GET_ITEM(inst->queue, i), "status");
            long value = status != NULL ? PyLong_AsLong(status) : 0;
            PyErr_Clear();
            Py_XDECREF(status);
            slave_logged_error |= value >= RT_ERROR;
        }
    }
    drain_log(inst);
    if (!slave_logged_error) rt_log(inst, RT_ERROR, "%s failed: %s", function, text);
    inst->state = RT_ERROR_STATE;
    return RT_ERROR;
}

/* Call slave.<method>() for its effect (GIL held). */
static int call_method(rt_instance *inst, const char *function, const char *method) {
    PyObject *bound = PyObject_GetAttrString(inst->slave, method);
    PyObject *result = bound != NULL ? PyObject_CallNoArgs(bound) : NULL;
    Py_XDECREF(bound);
    if (result == NULL) return python_failed(inst, function);
    Py_DECREF(result);
    drain_log(inst);
    return RT_OK;
}

/* ---- Resources -------------------------------------------------------------------------- */

int rt_is_folder(const char *path) {
    struct stat info;
    return stat(path, &info) == 0 && S_ISDIR(info.st_mode);
}

int rt_own_resources(char *path, size_t size) {
    Dl_info self;
    char guess[4096];
    if (dladdr((void *)&rt_own_resources, &self) == 0 || self.dli_fname == NULL) return 0;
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

static const var_info *variable(uint32_t vr) {
    return (vr < N_VARS && VARS[vr].present) ? &VARS[vr] : NULL;
}

/* 1 when every vr is a variable of this kind (settable in this state, for a set); else logs. */
static int check_vrs(rt_instance *inst, const char *function, int kind, const uint32_t vr[],
                     size_t n, int setting) {
    if (n > 0 && vr == NULL) {
        rt_log(inst, RT_ERROR, "%s: the value-reference array is NULL", function);
        return 0;
    }
    for (size_t i = 0; i < n; ++i) {
        const var_info *var = variable(vr[i]);
        if (var == NULL || var->kind != kind) {
            if (var == NULL) {
                rt_log(inst, RT_ERROR, "%s: no variable has value reference %u", function,
                       vr[i]);
            } else {
                rt_log(inst, RT_ERROR, "%s: %s (value reference %u) is %s, not %s", function,
                       var->name, vr[i], RT_VERSION.kind_names[var->kind],
                       RT_VERSION.kind_names[kind]);
            }
            return 0;
        }
        if (!setting) continue;
        int stepping = inst->state == RT_STEP_COMPLETE;
        if (stepping ? !var->settable_stepping : !var->settable_initially) {
            rt_log(inst, RT_ERROR, "%s: %s is %s: it cannot be set%s", function, var->name,
                   var->what, stepping && var->settable_initially ? " after initialisation" : "");
            return 0;
        }
    }
    return 1;
}

/* The slave's own batch access to these variables, if it offers one (GIL held). */
static void find_batch(rt_instance *inst, int kind, rt_cached_vrs *entry) {
    PyObject *batch = PyObject_CallMethod(inst->slave, "_ccpp_batch", "sO",
                                          RT_VERSION.kind_names[kind], entry->list);
    if (batch != NULL && batch != Py_None && PyTuple_Check(batch) && PyTuple_GET_SIZE(batch) == 2 &&
        PyDict_Check(PyTuple_GET_ITEM(batch, 0)) && PyTuple_Check(PyTuple_GET_ITEM(batch, 1)) &&
        (size_t)PyTuple_GET_SIZE(PyTuple_GET_ITEM(batch, 1)) == entry->n) {
        entry->namespace = Py_NewRef(PyTuple_GET_ITEM(batch, 0));
        entry->names = Py_NewRef(PyTuple_GET_ITEM(batch, 1));
    }
    Py_XDECREF(batch);
    PyErr_Clear(); /* no batch access: the slave's get/set methods say what is wrong, if anything */
}

static void clear_entry(rt_cached_vrs *entry) {
    Py_CLEAR(entry->list);
    Py_CLEAR(entry->namespace);
    Py_CLEAR(entry->names);
    free(entry->vrs);
    entry->vrs = NULL;
    entry->n = 0;
}

/* The cache entry of these value references (GIL held), made on first use; NULL on no memory. */
static rt_cached_vrs *vr_entry(rt_instance *inst, int kind, const uint32_t vr[], size_t n) {
    rt_cached_vrs *cache = inst->cache[kind];
    for (int i = 0; i < RT_CACHED; ++i) {
        if (cache[i].list != NULL && cache[i].n == n &&
            memcmp(cache[i].vrs, vr, n * sizeof *vr) == 0) {
            return &cache[i];
        }
    }
    PyObject *list = PyList_New((Py_ssize_t)n);
    uint32_t *copy = malloc(n * sizeof *vr + 1);
    if (list == NULL || copy == NULL) {
        Py_XDECREF(list);
        free(copy);
        return NULL;
    }
    for (size_t i = 0; i < n; ++i) PyList_SET_ITEM(list, i, PyLong_FromUnsignedLong(vr[i]));
    memcpy(copy, vr, n * sizeof *vr);
    rt_cached_vrs *slot = &cache[inst->next_slot[kind]++ % RT_CACHED];
    clear_entry(slot);
    slot->n = n;
    slot->vrs = copy;
    slot->list = list;
    find_batch(inst, kind, slot);
    return slot;
}

/* ---- The slave object ------------------------------------------------------------------- */

static void release_slave(rt_instance *inst) { /* GIL held */
    Py_CLEAR(inst->slave);
    Py_CLEAR(inst->queue);
    Py_CLEAR(inst->do_step);
    Py_CLEAR(inst->strings);
    for (int k = 0; k < RT_MAX_KINDS; ++k) {
        Py_CLEAR(inst->getters[k]);
        Py_CLEAR(inst->setters[k]);
        for (int i = 0; i < RT_CACHED; ++i) clear_entry(&inst->cache[k][i]);
    }
}

/* A fresh slave object (GIL held); 0 with the exception logged. */
static int new_slave(rt_instance *inst, const char *function) {
    PyObject *args = Py_BuildValue("(OsNO)", slave_class, inst->name,
                                   utf8_text(resources_loaded),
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
    for (int k = 0; k < RT_VERSION.n_kinds && inst->do_step != NULL; ++k) {
        inst->getters[k] = PyObject_GetAttrString(slave, RT_VERSION.getters[k]);
        inst->setters[k] = PyObject_GetAttrString(slave, RT_VERSION.setters[k]);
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

int rt_start(rt_instance *inst, const char *resources, const char *function) {
    char error[2048] = "";
    pthread_mutex_lock(&python_lock);
    int ready = start_python(error, sizeof error);
    if (ready) {
        PyGILState_STATE gil = PyGILState_Ensure();
        ready = load_boot(error, sizeof error) && load_slave_class(resources, error,
                                                                   sizeof error);
        if (ready) {
            ready = new_slave(inst, function);
            if (!ready) release_slave(inst);
            error[0] = '\0'; /* new_slave logged it */
        }
        PyGILState_Release(gil);
    }
    pthread_mutex_unlock(&python_lock);
    if (!ready && error[0]) rt_log(inst, RT_ERROR, "%s: %s", function, error);
    return ready;
}

void rt_free(void *c, const char *function) {
    if (c == NULL) return;
    rt_instance *inst = (rt_instance *)c;
    if (!remove_live(inst)) {
        fprintf(stderr, "%s: %s of an unknown or already freed instance %p: ignored\n",
                MODEL_IDENTIFIER, function, c);
        return;
    }
    PyGILState_STATE gil = PyGILState_Ensure();
    release_slave(inst);
    PyGILState_Release(gil);
    rt_destroy(inst);
}

int rt_reset(void *c, const char *function) {
    rt_instance *inst = rt_known(c, function);
    if (inst == NULL) return RT_ERROR;
    PyGILState_STATE gil = PyGILState_Ensure();
    release_slave(inst);
    int ok = new_slave(inst, function);
    PyGILState_Release(gil);
    inst->state = ok ? RT_INSTANTIATED : RT_ERROR_STATE;
    return ok ? RT_OK : RT_ERROR;
}

int rt_setup(rt_instance *inst, const char *function, double start, int stop_defined,
             double stop, int tolerance_defined, double tolerance) {
    if (!isfinite(start) || (stop_defined && !(stop >= start)) ||
        (tolerance_defined && !(tolerance > 0))) {
        rt_log(inst, RT_ERROR, "%s: invalid start %g, stop %g (%s), tolerance %g (%s)",
               function, start, stop, stop_defined ? "defined" : "not defined", tolerance,
               tolerance_defined ? "defined" : "not defined");
        return RT_ERROR;
    }
    PyGILState_STATE gil = PyGILState_Ensure();
    PyObject *args = Py_BuildValue("(OdNN)", inst->slave, start,
                                   stop_defined ? PyFloat_FromDouble(stop) : Py_NewRef(Py_None),
                                   tolerance_defined ? PyFloat_FromDouble(tolerance)
                                                     : Py_NewRef(Py_None));
    PyObject *result = args != NULL ? boot_call("setup_experiment", args) : NULL;
    Py_XDECREF(args);
    int status = RT_OK;
    if (result == NULL) {
        status = python_failed(inst, function);
    } else {
        Py_DECREF(result);
        drain_log(inst);
        inst->time = start;
    }
    PyGILState_Release(gil);
    return status;
}

int rt_lifecycle(void *c, const char *function, unsigned allowed, const char *method,
                 int next_state) {
    rt_instance *inst = rt_known(c, function);
    if (inst == NULL) return RT_ERROR;
    RT_REQUIRE_STATE(inst, function, allowed);
    PyGILState_STATE gil = PyGILState_Ensure();
    int status = call_method(inst, function, method);
    PyGILState_Release(gil);
    if (status == RT_OK) inst->state = next_state;
    return status;
}

int rt_terminate(void *c, const char *function) {
    rt_instance *inst = rt_known(c, function);
    if (inst == NULL) return RT_ERROR;
    if (STATES(RT_INSTANTIATED, RT_INITIALIZATION, RT_ERROR_STATE) & (1u << inst->state)) {
        /* The standards do not allow it here, but masters clean up with it (libcosim throws
         * from a destructor, and aborts, on anything worse than a warning): do nothing, say so. */
        rt_log(inst, RT_WARNING, "%s %s%s: nothing to terminate", function,
               inst->state == RT_ERROR_STATE ? "after an error" : "in state ",
               inst->state == RT_ERROR_STATE ? "" : STATE_NAMES[inst->state]);
        return RT_WARNING;
    }
    return rt_lifecycle(c, function, STATES(RT_STEP_COMPLETE, RT_STEP_FAILED), "terminate",
                        RT_TERMINATED);
}

int rt_unsupported(void *c, const char *function, const char *what) {
    rt_instance *inst = rt_known(c, function);
    if (inst == NULL) return RT_ERROR;
    rt_log(inst, RT_ERROR, "%s: %s is not supported by this FMU (see its modelDescription.xml)",
           function, what);
    return RT_ERROR;
}

/* ---- Stepping --------------------------------------------------------------------------- */

/* What do_step answered (GIL held): a truth value (pythonfmu: False is a refused step) or an
 * object with a `status` (pythonfmu3's Fmi3StepResult) and perhaps `terminateSimulation`.
 * -1 with a Python error pending. */
static int step_answer(PyObject *result, int *terminate) {
    if (result == Py_True || result == Py_False) return result == Py_True ? RT_OK : RT_DISCARD;
    if (!PyObject_HasAttrString(result, "status")) {
        int done = PyObject_IsTrue(result);
        return done < 0 ? -1 : done ? RT_OK : RT_DISCARD;
    }
    PyObject *status = PyObject_GetAttrString(result, "status");
    long value = status != NULL ? PyLong_AsLong(status) : -1;
    Py_XDECREF(status);
    if (value == -1 && PyErr_Occurred()) return -1;
    PyObject *ends = PyObject_GetAttrString(result, "terminateSimulation");
    if (ends != NULL) {
        int yes = PyObject_IsTrue(ends);
        Py_DECREF(ends);
        if (yes > 0 && terminate != NULL) *terminate = 1;
    }
    PyErr_Clear();
    return (value < RT_OK || value > RT_FATAL) ? RT_ERROR : (int)value;
}

int rt_do_step(void *c, const char *function, double t, double h, int *terminate,
               double *reached) {
    rt_instance *inst = rt_known(c, function);
    if (inst == NULL) return RT_ERROR;
    RT_REQUIRE_STATE(inst, function, STATES(RT_STEP_COMPLETE));
    if (!isfinite(t) || !isfinite(h) || !(h > 0)) {
        rt_log(inst, RT_ERROR, "%s: communication point %g and step %g: the step must "
               "be positive and both finite", function, t, h);
        return RT_ERROR;
    }
    PyGILState_STATE gil = PyGILState_Ensure();
    PyObject *args[2] = {PyFloat_FromDouble(t), PyFloat_FromDouble(h)};
    PyObject *result = (args[0] != NULL && args[1] != NULL)
                           ? PyObject_Vectorcall(inst->do_step, args, 2, NULL)
                           : NULL;
    Py_XDECREF(args[0]);
    Py_XDECREF(args[1]);
    int status = result != NULL ? step_answer(result, terminate) : -1;
    Py_XDECREF(result);
    if (status < 0) {
        status = python_failed(inst, function);
    } else {
        drain_log(inst);
        if (status <= RT_WARNING) {
            inst->time = t + h;
        } else if (status == RT_DISCARD) {
            inst->state = RT_STEP_FAILED;
        } else {
            if (status == RT_FATAL) status = RT_ERROR; /* the instance stays safe to free */
            rt_log(inst, RT_ERROR, "%s: the model reported an error at t = %g s", function, t);
            inst->state = RT_ERROR_STATE;
        }
    }
    PyGILState_Release(gil);
    if (reached != NULL) *reached = inst->time;
    return status;
}

/* ---- Values ----------------------------------------------------------------------------- */

/* The checks before a get or a set: the instance, its state, the arrays, the value references.
 * NULL when the call ends here, with its status in *status. */
static rt_instance *value_call(void *c, const char *function, int kind, const uint32_t vr[],
                               size_t n, const void *values, int setting, int *status) {
    *status = RT_ERROR;
    rt_instance *inst = rt_known(c, function);
    if (inst == NULL) return NULL;
    if (!((setting ? RT_SET_STATES : RT_GET_STATES) & (1u << inst->state))) {
        rt_illegal(inst, function);
        return NULL;
    }
    if (n == 0) {
        *status = RT_OK;
        return NULL;
    }
    if (values == NULL) {
        rt_log(inst, RT_ERROR, "%s: the value array is NULL", function);
        return NULL;
    }
    return check_vrs(inst, function, kind, vr, n, setting) ? inst : NULL;
}

int rt_get(void *c, const char *function, int kind, const uint32_t vr[], size_t n, void *out,
           rt_store_fn store) {
    int status;
    rt_instance *inst = value_call(c, function, kind, vr, n, out, 0, &status);
    if (inst == NULL) return status;
    if (inst->slave == NULL) {
        rt_log(inst, RT_ERROR, "%s: the instance has no model (its reset failed)", function);
        return RT_ERROR;
    }
    PyGILState_STATE gil = PyGILState_Ensure();
    status = RT_OK;
    rt_cached_vrs *entry = vr_entry(inst, kind, vr, n);
    if (entry != NULL && entry->namespace != NULL) { /* the slave's variables, read directly */
        size_t i = 0;
        for (; i < n; ++i) {
            PyObject *item = PyDict_GetItem(entry->namespace, PyTuple_GET_ITEM(entry->names, i));
            if (item == NULL || !store(item, out, i, inst)) break;
        }
        if (i == n) {
            PyGILState_Release(gil);
            return RT_OK;
        }
        PyErr_Clear(); /* not a plain attribute after all: ask the slave */
    }
    PyObject *vrs = entry != NULL ? entry->list : NULL;
    PyObject *result = vrs != NULL ? PyObject_CallOneArg(inst->getters[kind], vrs) : NULL;
    PyObject *fast = result != NULL ? PySequence_Fast(result, "values") : NULL;
    if (fast == NULL) {
        status = python_failed(inst, function);
    } else if ((size_t)PySequence_Fast_GET_SIZE(fast) != n) {
        rt_log(inst, RT_ERROR, "%s: the slave returned %zd values for %zu references",
               function, PySequence_Fast_GET_SIZE(fast), n);
        status = RT_ERROR;
    } else {
        PyObject **items = PySequence_Fast_ITEMS(fast);
        for (size_t i = 0; i < n && status == RT_OK; ++i) {
            if (!store(items[i], out, i, inst)) status = python_failed(inst, function);
        }
        if (status == RT_OK) drain_log(inst);
    }
    Py_XDECREF(fast);
    Py_XDECREF(result);
    PyGILState_Release(gil);
    return status;
}

int rt_store_double(PyObject *item, void *out, size_t i, rt_instance *inst) {
    (void)inst;
    if (PyFloat_CheckExact(item)) {
        ((double *)out)[i] = PyFloat_AS_DOUBLE(item);
        return 1;
    }
    double value = PyFloat_AsDouble(item);
    ((double *)out)[i] = value;
    return !(value == -1.0 && PyErr_Occurred());
}

int rt_store_int32(PyObject *item, void *out, size_t i, rt_instance *inst) {
    (void)inst;
    int overflow = 0;
    long value = PyLong_AsLongAndOverflow(item, &overflow);
    if (overflow || value > INT32_MAX || value < INT32_MIN) {
        if (!PyErr_Occurred()) PyErr_SetString(PyExc_OverflowError, "value out of Int32 range");
        return 0;
    }
    ((int32_t *)out)[i] = (int32_t)value;
    return !(value == -1 && PyErr_Occurred());
}

int rt_store_int64(PyObject *item, void *out, size_t i, rt_instance *inst) {
    (void)inst;
    long long value = PyLong_AsLongLong(item);
    ((int64_t *)out)[i] = (int64_t)value;
    return !(value == -1 && PyErr_Occurred());
}

int rt_store_uint64(PyObject *item, void *out, size_t i, rt_instance *inst) {
    (void)inst;
    /* pythonfmu3 answers UInt64 with ctypes.c_uint64 objects: their value */
    PyObject *number = PyLong_Check(item) ? Py_NewRef(item)
                                          : PyObject_GetAttrString(item, "value");
    unsigned long long value = number != NULL ? PyLong_AsUnsignedLongLong(number)
                                              : (unsigned long long)-1;
    Py_XDECREF(number);
    ((uint64_t *)out)[i] = (uint64_t)value;
    return !(value == (unsigned long long)-1 && PyErr_Occurred());
}

int rt_store_int_boolean(PyObject *item, void *out, size_t i, rt_instance *inst) {
    (void)inst;
    int value = PyObject_IsTrue(item);
    ((int *)out)[i] = value > 0;
    return value >= 0;
}

int rt_store_bool(PyObject *item, void *out, size_t i, rt_instance *inst) {
    (void)inst;
    int value = PyObject_IsTrue(item);
    ((bool *)out)[i] = value > 0;
    return value >= 0;
}

static int store_string(PyObject *item, void *out, size_t i, rt_instance *inst) {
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
    ((const char **)out)[i] = PyBytes_AS_STRING(bytes); /* kept alive by inst->strings */
    return 1;
}

int rt_get_strings(void *c, const char *function, int kind, const uint32_t vr[], size_t n,
                   const char *out[]) {
    rt_instance *inst = rt_known(c, function);
    if (inst == NULL) return RT_ERROR;
    PyGILState_STATE gil = PyGILState_Ensure();
    Py_XSETREF(inst->strings, PyList_New(0)); /* the previous call's strings go now */
    PyGILState_Release(gil);
    if (inst->strings == NULL) return RT_ERROR;
    return rt_get(c, function, kind, vr, n, out, store_string);
}

int rt_set(void *c, const char *function, int kind, const uint32_t vr[], size_t n,
           const void *values, rt_item_fn item) {
    int status;
    rt_instance *inst = value_call(c, function, kind, vr, n, values, 1, &status);
    if (inst == NULL) return status;
    PyGILState_STATE gil = PyGILState_Ensure();
    status = RT_OK;
    rt_cached_vrs *entry = vr_entry(inst, kind, vr, n);
    if (entry != NULL && entry->namespace != NULL) { /* the slave's variables, written directly */
        for (size_t i = 0; i < n && status == RT_OK; ++i) {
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

PyObject *rt_item_double(const void *values, size_t i) {
    return PyFloat_FromDouble(((const double *)values)[i]);
}

PyObject *rt_item_int32(const void *values, size_t i) {
    return PyLong_FromLong(((const int32_t *)values)[i]);
}

PyObject *rt_item_int64(const void *values, size_t i) {
    return PyLong_FromLongLong(((const int64_t *)values)[i]);
}

PyObject *rt_item_uint64(const void *values, size_t i) {
    return PyLong_FromUnsignedLongLong(((const uint64_t *)values)[i]);
}

PyObject *rt_item_int_boolean(const void *values, size_t i) {
    return PyBool_FromLong(((const int *)values)[i] != 0);
}

PyObject *rt_item_bool(const void *values, size_t i) {
    return PyBool_FromLong(((const bool *)values)[i]);
}

PyObject *rt_item_string(const void *values, size_t i) {
    const char *text = ((const char *const *)values)[i];
    if (text == NULL) {
        PyErr_SetString(PyExc_ValueError, "String value is NULL");
        return NULL;
    }
    return utf8_text(text);
}
