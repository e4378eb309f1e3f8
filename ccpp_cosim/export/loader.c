/*
 * Native loader for a pythonfmu FMU on Linux.
 *
 * pythonfmu's linux64 binary is not linked to libpython: it only loads in a process that already
 * has Python in it.  This small library takes its place as binaries/linux64/<id>.so.  It exports
 * the FMI 2.0 co-simulation functions; the first call that needs the model
 *   1. finds Python: the process's own (a Python host: fmpy, libcosimpy, ecospy), or else a
 *      libpython from CCPP_COSIM_LIBPYTHON, the path recorded at build time, or the dynamic
 *      linker's search path (by soname), loaded RTLD_GLOBAL and never unloaded;
 *   2. if the interpreter is not running, starts it as the interpreter recorded at build time
 *      (CCPP_COSIM_PYTHON overrides), so that a venv's site-packages are found exactly as the
 *      venv's python finds them; PYTHONHOME / PYTHONPATH, if the user sets them, still apply;
 *   3. loads the FMU's runtime next to this file and forwards every call to it: the project's
 *      own (fmi2_runtime.c, CCPP_OWN_RUNTIME: it starts Python itself, compiled for one Python
 *      version, which is checked here) or pythonfmu's binary, renamed (then this loader starts
 *      the interpreter and works around that binary's reference-count bug).
 *
 * Steps 1 and 3's finding and opening are loader_core.c, shared with the FMI 3.0 loader
 * (loader3.c).  The build writes loader_config.h with the recorded defaults (see
 * native_loader.py).
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <wchar.h>

#include "fmi2Functions.h"
#include "loader_core.h"

static pthread_once_t load_once = PTHREAD_ONCE_INIT;
static int loaded = 0;
#define python loader_python
static char slave_module[256];   /* the module pythonfmu imports, from resources/slavemodule.txt */

static struct {
    fmi2SetDebugLoggingTYPE *SetDebugLogging;
    fmi2InstantiateTYPE *Instantiate;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2TerminateTYPE *Terminate;
    fmi2ResetTYPE *Reset;
    fmi2GetRealTYPE *GetReal;
    fmi2GetIntegerTYPE *GetInteger;
    fmi2GetBooleanTYPE *GetBoolean;
    fmi2GetStringTYPE *GetString;
    fmi2SetRealTYPE *SetReal;
    fmi2SetIntegerTYPE *SetInteger;
    fmi2SetBooleanTYPE *SetBoolean;
    fmi2SetStringTYPE *SetString;
    fmi2GetFMUstateTYPE *GetFMUstate;
    fmi2SetFMUstateTYPE *SetFMUstate;
    fmi2FreeFMUstateTYPE *FreeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *SerializedFMUstateSize;
    fmi2SerializeFMUstateTYPE *SerializeFMUstate;
    fmi2DeSerializeFMUstateTYPE *DeSerializeFMUstate;
    fmi2GetDirectionalDerivativeTYPE *GetDirectionalDerivative;
    fmi2SetRealInputDerivativesTYPE *SetRealInputDerivatives;
    fmi2GetRealOutputDerivativesTYPE *GetRealOutputDerivatives;
    fmi2DoStepTYPE *DoStep;
    fmi2CancelStepTYPE *CancelStep;
    fmi2GetStatusTYPE *GetStatus;
    fmi2GetRealStatusTYPE *GetRealStatus;
    fmi2GetIntegerStatusTYPE *GetIntegerStatus;
    fmi2GetBooleanStatusTYPE *GetBooleanStatus;
    fmi2GetStringStatusTYPE *GetStringStatus;
} real;

static void *main_thread_state = NULL; /* saved when this loader started Python */

/* At exit, finalise the interpreter this loader started, before the libraries' destructors run:
 * left running, a C host that imported scipy and numba in the FMU aborts in _dl_fini ("free():
 * corrupted unsorted chunks" in scipy's libgfortran).  Finalising also flushes Python's stdout. */
static void stop_python(void) {
    void (*restore_thread)(void *) = (void (*)(void *))dlsym(python, "PyEval_RestoreThread");
    void (*finalize)(void) = (void (*)(void))dlsym(python, "Py_Finalize");
    if (restore_thread && finalize && main_thread_state) {
        restore_thread(main_thread_state);
        finalize();
    }
}

/* Start the interpreter if nobody has: as the recorded (or overriding) python executable. */
static int start_python(void) {
    int (*is_initialized)(void) = (int (*)(void))dlsym(python, "Py_IsInitialized");
    void (*initialize_ex)(int) = (void (*)(int))dlsym(python, "Py_InitializeEx");
    void *(*save_thread)(void) = (void *(*)(void))dlsym(python, "PyEval_SaveThread");
    if (is_initialized == NULL || initialize_ex == NULL || save_thread == NULL) {
        loader_fail("the loaded libpython lacks Py_IsInitialized/Py_InitializeEx/"
                    "PyEval_SaveThread");
        return 0;
    }
    if (is_initialized()) {
        return 1; /* a host that runs Python itself: leave it alone */
    }
    const char *executable = loader_env_or("CCPP_COSIM_PYTHON", CCPP_PYTHON);
    void (*set_program_name)(const wchar_t *) =
        (void (*)(const wchar_t *))dlsym(python, "Py_SetProgramName");
    wchar_t *(*decode_locale)(const char *, size_t *) =
        (wchar_t * (*)(const char *, size_t *)) dlsym(python, "Py_DecodeLocale");
    if (access(executable, X_OK) != 0) {
        fprintf(stderr, "%s: warning: python executable %s not found; Python will use its "
                "built-in prefix and may miss packages (set CCPP_COSIM_PYTHON)\n",
                LOADER_TAG, executable);
    } else if (set_program_name != NULL && decode_locale != NULL) {
        /* Python derives prefix, venv (pyvenv.cfg) and site-packages from the program name, as
         * when that executable runs.  The string must outlive the interpreter: never freed. */
        wchar_t *name = decode_locale(executable, NULL);
        if (name != NULL) {
            set_program_name(name);
        }
    }
    initialize_ex(0); /* 0: no Python signal handlers in the host */
    main_thread_state = save_thread(); /* release the GIL: pythonfmu takes it per call */
    atexit(stop_python);
    return 1;
}

/* The FMU's resources folder and module name (resources/slavemodule.txt). */
static char resources_dir[4096];

static void read_slave_module(const char *binary_dir) {
    char path[4096];
    snprintf(path, sizeof path, "%s/../../resources", binary_dir);
    if (realpath(path, resources_dir) == NULL) {
        resources_dir[0] = '\0';
        return;
    }
    snprintf(path, sizeof path, "%s/slavemodule.txt", resources_dir);
    FILE *file = fopen(path, "r");
    if (file == NULL) {
        return;
    }
    if (fgets(slave_module, sizeof slave_module, file) == NULL) {
        slave_module[0] = '\0';
    }
    slave_module[strcspn(slave_module, "\r\n")] = '\0';
    fclose(file);
}

/* pythonfmu 0.7.0 releases a borrowed reference to the slave module's globals in every
 * fmi2Instantiate (a Py_DECREF of PyModule_GetDict's result in its class lookup).  A wrapper
 * module that defines no functions of its own loses its globals in the first instantiation,
 * and the next one in the process crashes.  So before each fmi2Instantiate: import the module
 * as pythonfmu will (resources folder first on sys.path) and take the reference it will drop. */
static void reference_for_pythonfmu(void) {
#define PY(ret, name, args) ret(*name) args = (ret(*) args)dlsym(python, #name)
    PY(int, PyGILState_Ensure, (void));
    PY(void, PyGILState_Release, (int));
    PY(void *, PyImport_GetModuleDict, (void));
    PY(void *, PyDict_GetItemString, (void *, const char *));
    PY(void *, PySys_GetObject, (const char *));
    PY(void *, PyUnicode_DecodeFSDefault, (const char *));
    PY(int, PySequence_Contains, (void *, void *));
    PY(int, PyList_Insert, (void *, long, void *));
    PY(void *, PyImport_ImportModule, (const char *));
    PY(void *, PyModule_GetDict, (void *));
    PY(void, PyErr_Print, (void));
    PY(void, Py_IncRef, (void *));
    PY(void, Py_DecRef, (void *));
#undef PY
    if (slave_module[0] == '\0' || !PyGILState_Ensure || !PyGILState_Release ||
        !PyImport_GetModuleDict || !PyDict_GetItemString || !PySys_GetObject ||
        !PyUnicode_DecodeFSDefault || !PySequence_Contains || !PyList_Insert ||
        !PyImport_ImportModule || !PyModule_GetDict || !PyErr_Print || !Py_IncRef ||
        !Py_DecRef) {
        return;
    }
    int gil = PyGILState_Ensure();
    void *module = PyDict_GetItemString(PyImport_GetModuleDict(), slave_module);
    if (module == NULL) {
        void *sys_path = PySys_GetObject("path");
        void *folder = PyUnicode_DecodeFSDefault(resources_dir);
        if (sys_path != NULL && folder != NULL && PySequence_Contains(sys_path, folder) == 0) {
            PyList_Insert(sys_path, 0, folder);
        }
        if (folder != NULL) {
            Py_DecRef(folder);
        }
        void *imported = PyImport_ImportModule(slave_module);
        if (imported == NULL) {
            PyErr_Print(); /* pythonfmu's own import will fail and report it too */
        } else {
            Py_DecRef(imported); /* sys.modules keeps it */
            module = PyDict_GetItemString(PyImport_GetModuleDict(), slave_module);
        }
    }
    if (module != NULL) {
        Py_IncRef(PyModule_GetDict(module));
    }
    PyGILState_Release(gil);
}

static int load_real_binary(void) {
    char path[4096], directory[4096];
    void *handle = loader_open_runtime(directory, sizeof directory, path, sizeof path);
    if (handle == NULL) {
        return 0;
    }
    read_slave_module(directory);
#define RESOLVE(name)                                                                  \
    if ((*(void **)&real.name = dlsym(handle, "fmi2" #name)) == NULL) {                \
        loader_fail("%s does not export fmi2" #name, path);                            \
        return 0;                                                                      \
    }
    RESOLVE(SetDebugLogging) RESOLVE(Instantiate) RESOLVE(FreeInstance)
    RESOLVE(SetupExperiment) RESOLVE(EnterInitializationMode) RESOLVE(ExitInitializationMode)
    RESOLVE(Terminate) RESOLVE(Reset)
    RESOLVE(GetReal) RESOLVE(GetInteger) RESOLVE(GetBoolean) RESOLVE(GetString)
    RESOLVE(SetReal) RESOLVE(SetInteger) RESOLVE(SetBoolean) RESOLVE(SetString)
    RESOLVE(GetFMUstate) RESOLVE(SetFMUstate) RESOLVE(FreeFMUstate)
    RESOLVE(SerializedFMUstateSize) RESOLVE(SerializeFMUstate) RESOLVE(DeSerializeFMUstate)
    RESOLVE(GetDirectionalDerivative) RESOLVE(SetRealInputDerivatives)
    RESOLVE(GetRealOutputDerivatives) RESOLVE(DoStep) RESOLVE(CancelStep)
    RESOLVE(GetStatus) RESOLVE(GetRealStatus) RESOLVE(GetIntegerStatus)
    RESOLVE(GetBooleanStatus) RESOLVE(GetStringStatus)
#undef RESOLVE
    return 1;
}

static void load(void) {
    loaded = loader_find_python() && (CCPP_OWN_RUNTIME || start_python()) && load_real_binary();
}

static int ensure_loaded(void) {
    pthread_once(&load_once, load);
    return loaded;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    if (!ensure_loaded()) {
        fprintf(stderr, "%s: %s\n", LOADER_TAG, loader_error);
        if (functions != NULL && functions->logger != NULL) {
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                              "logStatusError", "%s: %s", LOADER_TAG, loader_error);
        }
        return NULL;
    }
    if (!CCPP_OWN_RUNTIME) {
        reference_for_pythonfmu();
    }
    return real.Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, functions,
                            visible, loggingOn);
}

void fmi2FreeInstance(fmi2Component c) {
    if (c != NULL && ensure_loaded()) {
        real.FreeInstance(c);
    }
}

/* The remaining functions all take an instance and return a status: forward them. */
#define FORWARD(name, params, args)                                                    \
    fmi2Status fmi2##name params { return ensure_loaded() ? real.name args : fmi2Error; }

FORWARD(SetDebugLogging, (fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]),
        (c, on, n, cat))
FORWARD(SetupExperiment, (fmi2Component c, fmi2Boolean tolerance_defined, fmi2Real tolerance,
                          fmi2Real start, fmi2Boolean stop_defined, fmi2Real stop),
        (c, tolerance_defined, tolerance, start, stop_defined, stop))
FORWARD(EnterInitializationMode, (fmi2Component c), (c))
FORWARD(ExitInitializationMode, (fmi2Component c), (c))
FORWARD(Terminate, (fmi2Component c), (c))
FORWARD(Reset, (fmi2Component c), (c))
FORWARD(GetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]),
        (c, vr, n, v))
FORWARD(GetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]),
        (c, vr, n, v))
FORWARD(GetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]),
        (c, vr, n, v))
FORWARD(GetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]),
        (c, vr, n, v))
FORWARD(SetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]),
        (c, vr, n, v))
FORWARD(SetInteger,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]),
        (c, vr, n, v))
FORWARD(SetBoolean,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]),
        (c, vr, n, v))
FORWARD(SetString,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]),
        (c, vr, n, v))
FORWARD(GetFMUstate, (fmi2Component c, fmi2FMUstate *s), (c, s))
FORWARD(SetFMUstate, (fmi2Component c, fmi2FMUstate s), (c, s))
FORWARD(FreeFMUstate, (fmi2Component c, fmi2FMUstate *s), (c, s))
FORWARD(SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate s, size_t *size), (c, s, size))
FORWARD(SerializeFMUstate, (fmi2Component c, fmi2FMUstate s, fmi2Byte bytes[], size_t size),
        (c, s, bytes, size))
FORWARD(DeSerializeFMUstate,
        (fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *s),
        (c, bytes, size, s))
FORWARD(GetDirectionalDerivative,
        (fmi2Component c, const fmi2ValueReference unknown[], size_t n_unknown,
         const fmi2ValueReference known[], size_t n_known, const fmi2Real dv_known[],
         fmi2Real dv_unknown[]),
        (c, unknown, n_unknown, known, n_known, dv_known, dv_unknown))
FORWARD(SetRealInputDerivatives,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[],
         const fmi2Real v[]),
        (c, vr, n, order, v))
FORWARD(GetRealOutputDerivatives,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[],
         fmi2Real v[]),
        (c, vr, n, order, v))
FORWARD(DoStep, (fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior_state),
        (c, t, h, no_prior_state))
FORWARD(CancelStep, (fmi2Component c), (c))
FORWARD(GetStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Status *v), (c, s, v))
FORWARD(GetRealStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Real *v), (c, s, v))
FORWARD(GetIntegerStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Integer *v), (c, s, v))
FORWARD(GetBooleanStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v), (c, s, v))
FORWARD(GetStringStatus, (fmi2Component c, const fmi2StatusKind s, fmi2String *v), (c, s, v))
