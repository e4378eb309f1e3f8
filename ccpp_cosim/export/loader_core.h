/*
 * What the native loaders of the FMI 2.0 and FMI 3.0 builds share (loader_core.c): finding a
 * Python for the process (the host's own, or the libpython recorded at build time, loaded
 * RTLD_GLOBAL and never unloaded), checking that the project's runtime was compiled for its
 * version, and opening the FMU's runtime library next to the loader.
 */
#ifndef CCPP_LOADER_CORE_H
#define CCPP_LOADER_CORE_H

#include <stddef.h>

/* CCPP_LIBPYTHON, CCPP_LIBPYTHON_SONAME, CCPP_PYTHON, CCPP_REAL_BINARY, CCPP_OWN_RUNTIME,
 * CCPP_PYTHON_VERSION: */
#include "loader_config.h"

#define LOADER_TAG "ccpp-cosim native loader"

extern char loader_error[4096]; /* why loading failed */
extern void *loader_python;     /* handle for the Python C API (RTLD_DEFAULT: the process's own) */

void loader_fail(const char *format, ...) __attribute__((format(printf, 1, 2)));
const char *loader_env_or(const char *name, const char *fallback);
/* A Python in the process, of the version the runtime was built for (own runtime); 0 on failure. */
int loader_find_python(void);
/* dlopen CCPP_REAL_BINARY from the loader's folder (written to `directory`); NULL on failure. */
void *loader_open_runtime(char *directory, size_t size, char *path, size_t path_size);

#endif
