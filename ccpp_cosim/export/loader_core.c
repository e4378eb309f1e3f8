/*
 * The loaders' shared part (see loader_core.h).
 */
#define _GNU_SOURCE
#include "loader_core.h"

#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

char loader_error[4096];
void *loader_python = NULL;

void loader_fail(const char *format, ...) {
    va_list args;
    va_start(args, format);
    vsnprintf(loader_error, sizeof loader_error, format, args);
    va_end(args);
}

const char *loader_env_or(const char *name, const char *fallback) {
    const char *value = getenv(name);
    return (value != NULL && value[0] != '\0') ? value : fallback;
}

/* The libpython to use: the process's own, or one loaded here.  Sets *handle; 0 on failure.
 * (RTLD_DEFAULT, the handle of the process's own symbols, is a null pointer.) */
static int find_python(void **handle_out) {
    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized") != NULL) {
        *handle_out = RTLD_DEFAULT; /* Python is in the process already: use it, any version */
        return 1;
    }
    const int flags = RTLD_NOW | RTLD_GLOBAL | RTLD_NODELETE;
    const char *override = getenv("CCPP_COSIM_LIBPYTHON");
    if (override != NULL && override[0] != '\0') {
        *handle_out = dlopen(override, flags);
        if (*handle_out == NULL) {
            loader_fail("cannot load CCPP_COSIM_LIBPYTHON=%s: %s", override, dlerror());
        }
        return *handle_out != NULL;
    }
    *handle_out = dlopen(CCPP_LIBPYTHON, flags);
    if (*handle_out != NULL) {
        return 1;
    }
    char first_error[1024];
    snprintf(first_error, sizeof first_error, "%s", dlerror());
    *handle_out = dlopen(CCPP_LIBPYTHON_SONAME, flags);
    if (*handle_out == NULL) {
        loader_fail("no libpython: %s; %s. Install the Python the FMU was built with, or set "
                    "CCPP_COSIM_LIBPYTHON to the path of a %s and CCPP_COSIM_PYTHON to the "
                    "python executable whose packages the FMU should use",
                    first_error, dlerror(), CCPP_LIBPYTHON_SONAME);
    }
    return *handle_out != NULL;
}

/* The own runtime is compiled against one Python version's headers: refuse another. */
static int same_python_version(void) {
    if (!CCPP_OWN_RUNTIME) {
        return 1;
    }
    const char *(*get_version)(void) =
        (const char *(*)(void))dlsym(loader_python, "Py_GetVersion");
    const char *version = get_version != NULL ? get_version() : "unknown";
    size_t n = strlen(CCPP_PYTHON_VERSION);
    if (strncmp(version, CCPP_PYTHON_VERSION, n) == 0 && version[n] == '.') {
        return 1;
    }
    loader_fail("the FMU was built for Python %s, this process runs Python %.20s: rebuild the "
                "FMU with that Python, or run the host without its own Python",
                CCPP_PYTHON_VERSION, version);
    return 0;
}

int loader_find_python(void) { return find_python(&loader_python) && same_python_version(); }

void *loader_open_runtime(char *directory, size_t size, char *path, size_t path_size) {
    Dl_info self;
    if (dladdr((void *)&loader_open_runtime, &self) == 0 || self.dli_fname == NULL) {
        loader_fail("cannot locate the loader's own file");
        return NULL;
    }
    const char *slash = strrchr(self.dli_fname, '/');
    snprintf(directory, size, "%.*s", slash ? (int)(slash - self.dli_fname) : 1,
             slash ? self.dli_fname : ".");
    snprintf(path, path_size, "%s/%s", directory, CCPP_REAL_BINARY);
    void *handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (handle == NULL) loader_fail("cannot load the FMU's runtime %s: %s", path, dlerror());
    return handle;
}
