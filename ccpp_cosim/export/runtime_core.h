/*
 * What the project's FMI 2.0 and FMI 3.0 runtimes share (runtime_core.c): the instances the
 * runtime knows, logging, the state machine's bookkeeping, the Python interpreter (started once
 * per process, UTF-8 mode, never finalised), the FMU's slave class imported in isolation
 * (runtime_boot.py), value references checked against the model description's tables and
 * values exchanged in batches, stepping.  The FMI-version files (fmi2_runtime.c,
 * fmi3_runtime.c) hold only what their standard's signatures and rules make different.
 *
 * Statuses are ints with the numbers both standards give them (OK 0 … Fatal 4).
 */
#ifndef CCPP_RUNTIME_CORE_H
#define CCPP_RUNTIME_CORE_H

#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <stddef.h>
#include <stdint.h>

/* MODEL_GUID, MODEL_IDENTIFIER, RUNTIME_PYTHON, RUNTIME_NAMESPACES, RUNTIME_BOOT, N_VARS,
 * VARS[], N_CATEGORIES, CATEGORIES[] (generated per FMU by runtime.py): */
#include "runtime_model.h"

enum { RT_OK, RT_WARNING, RT_DISCARD, RT_ERROR, RT_FATAL, RT_PENDING };
enum { RT_INSTANTIATED, RT_INITIALIZATION, RT_STEP_COMPLETE, RT_STEP_FAILED, RT_TERMINATED,
       RT_ERROR_STATE };

#define STATES(...) rt_state_mask((int[]){__VA_ARGS__, -1})
unsigned rt_state_mask(const int *states);
extern const unsigned RT_GET_STATES, RT_SET_STATES;

#define RT_MAX_KINDS 8
#define RT_CACHED 8 /* value-reference lists kept as Python lists, per kind */

/* What one FMI version's runtime tells the core: the slave base class runtime_boot looks for,
 * and per variable kind (VARS[].kind) its name and the slave's get/set method names. */
typedef struct {
    const char *boot_name;  /* __name__ of runtime_boot's namespace */
    const char *slave_base; /* "module:Class" */
    int n_kinds;
    const char *const *kind_names, *const *getters, *const *setters;
} rt_version;
extern const rt_version RT_VERSION; /* defined by the FMI-version file */

typedef struct rt_instance rt_instance;
/* Hands one message to the host's logger, in that standard's way. */
typedef void (*rt_sink)(const rt_instance *inst, int status, const char *category,
                        const char *text);

/* A value-reference list the host used, as a Python list, and, when the slave offers it
 * (_ccpp_batch: the project's slaves do), the dict and attribute names that hold those
 * variables, so that get and set are dict reads and writes with no Python call. */
typedef struct {
    size_t n;
    uint32_t *vrs;
    PyObject *list, *namespace, *names;
} rt_cached_vrs;

struct rt_instance {
    rt_instance *next_live;
    char *name;
    void *environment;     /* the host's, handed back to its logger */
    void (*logger)(void);  /* the host's logger, called through `sink` */
    rt_sink sink;
    int state;
    int logging_on;
    unsigned char categories[N_CATEGORIES + 1];
    int visible;
    double time;
    PyObject *slave, *queue, *getters[RT_MAX_KINDS], *setters[RT_MAX_KINDS], *do_step;
    rt_cached_vrs cache[RT_MAX_KINDS][RT_CACHED];
    unsigned next_slot[RT_MAX_KINDS];
    PyObject *strings; /* bytes objects behind the last get-string call's pointers */
};

/* Instances: made, known (any other pointer is refused, never dereferenced), freed. */
rt_instance *rt_create(const char *name, int visible, int logging_on, void *environment,
                       void (*logger)(void), rt_sink sink);
void rt_destroy(rt_instance *inst);
void rt_add_live(rt_instance *inst);
rt_instance *rt_known(void *c, const char *function);
void rt_free(void *c, const char *function);

/* Logging: Error and Fatal always, the rest as loggingOn and the categories say. */
void rt_emit(const rt_instance *inst, int status, const char *category, const char *text);
void rt_log(const rt_instance *inst, int status, const char *format, ...)
    __attribute__((format(printf, 3, 4)));
int rt_set_debug_logging(void *c, const char *function, int on, size_t n,
                         const char *const categories[]);

int rt_illegal(const rt_instance *inst, const char *function);
#define RT_REQUIRE_STATE(inst, function, mask)                                              \
    do {                                                                                    \
        if (!((mask) & (1u << (inst)->state))) return rt_illegal((inst), (function));       \
    } while (0)

/* The slave: started from `resources` (Python and the class on first use), reset, calls. */
int rt_start(rt_instance *inst, const char *resources, const char *function);
int rt_reset(void *c, const char *function);
int rt_setup(rt_instance *inst, const char *function, double start, int stop_defined,
             double stop, int tolerance_defined, double tolerance);
int rt_lifecycle(void *c, const char *function, unsigned allowed, const char *method,
                 int next_state);
int rt_terminate(void *c, const char *function);
/* A step of h from t; *terminate set when the slave asks to end the run, *reached (if not
 * NULL) to the time the instance has reached. */
int rt_do_step(void *c, const char *function, double t, double h, int *terminate,
               double *reached);
int rt_unsupported(void *c, const char *function, const char *what);

/* The functions FMI 2.0 and 3.0 name and declare alike but for the prefix and types. */
#define RT_COMMON_FUNCTIONS(prefix, instance_t, boolean_t, string_t, status_t)                \
    void prefix##FreeInstance(instance_t c) { rt_free(c, #prefix "FreeInstance"); }          \
    status_t prefix##SetDebugLogging(instance_t c, boolean_t on, size_t n,                    \
                                     const string_t categories[]) {                           \
        return rt_set_debug_logging(c, #prefix "SetDebugLogging", on != 0, n, categories);    \
    }                                                                                         \
    status_t prefix##ExitInitializationMode(instance_t c) {                                   \
        return rt_lifecycle(c, #prefix "ExitInitializationMode", STATES(RT_INITIALIZATION),   \
                            "exit_initialization_mode", RT_STEP_COMPLETE);                    \
    }                                                                                         \
    status_t prefix##Terminate(instance_t c) { return rt_terminate(c, #prefix "Terminate"); } \
    status_t prefix##Reset(instance_t c) { return rt_reset(c, #prefix "Reset"); }

/* Resources: the folder next to this library's binaries/<platform>/, a folder that exists. */
int rt_own_resources(char *path, size_t size);
int rt_is_folder(const char *path);

/* Values, in batches: `store` writes item i of a slave's answer into the host's array,
 * `item` makes the Python value of the host's item i. */
typedef int (*rt_store_fn)(PyObject *item, void *out, size_t i, rt_instance *inst);
typedef PyObject *(*rt_item_fn)(const void *values, size_t i);
int rt_get(void *c, const char *function, int kind, const uint32_t vr[], size_t n, void *out,
           rt_store_fn store);
int rt_get_strings(void *c, const char *function, int kind, const uint32_t vr[], size_t n,
                   const char *out[]);
int rt_set(void *c, const char *function, int kind, const uint32_t vr[], size_t n,
           const void *values, rt_item_fn item);

int rt_store_double(PyObject *item, void *out, size_t i, rt_instance *inst);
int rt_store_int32(PyObject *item, void *out, size_t i, rt_instance *inst);
int rt_store_int64(PyObject *item, void *out, size_t i, rt_instance *inst);
int rt_store_uint64(PyObject *item, void *out, size_t i, rt_instance *inst);
int rt_store_int_boolean(PyObject *item, void *out, size_t i, rt_instance *inst);  /* int */
int rt_store_bool(PyObject *item, void *out, size_t i, rt_instance *inst);         /* bool */
PyObject *rt_item_double(const void *values, size_t i);
PyObject *rt_item_int32(const void *values, size_t i);
PyObject *rt_item_int64(const void *values, size_t i);
PyObject *rt_item_uint64(const void *values, size_t i);
PyObject *rt_item_int_boolean(const void *values, size_t i);
PyObject *rt_item_bool(const void *values, size_t i);
PyObject *rt_item_string(const void *values, size_t i);

#endif
