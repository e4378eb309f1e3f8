/*
 * Native loader for an FMI 3.0 build on Linux (binaries/x86_64-linux/<id>.so), in front of the
 * project's FMI 3.0 runtime (fmi3_runtime.c, <id>.runtime.so), which calls Python and so leaves
 * the Python C API unresolved.  The first call that needs the model finds a Python for the
 * process (the host's own, else the libpython recorded at build time: loader_core.c), checks
 * that it is the version the runtime was compiled for, opens the runtime next to this file and
 * then forwards every fmi3 call to it.  The runtime starts the interpreter itself.
 *
 * The forwarding functions (loader3_forward.h) are generated at build time from the FMI 3.0
 * headers' function types, so that every function the standard names is here with its exact
 * signature (native_loader.fmi3_forwarding).
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdio.h>

#include "fmi3Functions.h"
#include "loader_core.h"

static pthread_once_t load_once = PTHREAD_ONCE_INIT;
static int loaded = 0;
static char runtime_path[4096];

static int resolve(void *handle, void **slot, const char *name) {
    *slot = dlsym(handle, name);
    if (*slot == NULL) loader_fail("%s does not export %s", runtime_path, name);
    return *slot != NULL;
}

static int resolve_all(void *handle); /* generated */

static void load(void) {
    char directory[4096];
    void *handle = NULL;
    loaded = loader_find_python() &&
             (handle = loader_open_runtime(directory, sizeof directory, runtime_path,
                                           sizeof runtime_path)) != NULL &&
             resolve_all(handle);
}

static int ensure_loaded(void) {
    pthread_once(&load_once, load);
    return loaded;
}

/* An instantiation without a runtime: said on stderr and to the host's logger. */
static void load_failed(fmi3String instance_name, fmi3InstanceEnvironment environment,
                        fmi3LogMessageCallback log_message) {
    fprintf(stderr, "%s: %s\n", LOADER_TAG, loader_error);
    if (log_message != NULL) {
        char text[sizeof loader_error + 64];
        snprintf(text, sizeof text, "%s (instance %s): %s", LOADER_TAG,
                 instance_name != NULL ? instance_name : "(NULL)", loader_error);
        log_message(environment, fmi3Error, "logStatusError", text);
    }
}

const char *fmi3GetVersion(void) { return fmi3Version; }

#include "loader3_forward.h"
