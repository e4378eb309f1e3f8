/*
 * The scripted native hosts (fmi2_script.c, fmi3_script.c; no Python in their process), for
 * robustness tests and the FMI floor benchmark.  A host reads commands from stdin, one per
 * line, and prints one line per call ("<command> -> <status>", values after it) and one per
 * logger message ("LOG <instance> <status> <category> <message>"), flushed, so a crash leaves
 * the record of what ran before it.  The language is FMI 2.0's; the FMI 3.0 host answers it
 * through FMI 3.0 calls (its file says how):
 *
 *   lib L DIR ID GUID            load DIR/binaries/<platform>/ID.so as library L (0..7); DIR is
 *                                percent-decoded (a space is %20)
 *   inst I L NAME GUID URI LOG   instantiate through library L into slot I (0..31); GUID "-" is
 *                                the library's, "null" NULL; URI "-" is the FMU's resources,
 *                                "null" NULL; LOG 0/1 is loggingOn
 *   free I | setup I T | enter I | exit I | term I | reset I
 *   step I T H                   fmi2DoStep(T, H)
 *   setr I VR V | seti I VR V | setb I VR V | sets I VR TEXT
 *   getr I VR... | geti I VR... | getb I VR... | gets I VR...
 *   logging I ON [CATEGORY...]   fmi2SetDebugLogging
 *   status I                     fmi2GetBooleanStatus(fmi2Terminated), fmi2GetRealStatus
 *   unsupported I                fmi2GetFMUstate, fmi2CancelStep
 *   bogus L                      fmi2DoStep and fmi2FreeInstance on a pointer never instantiated
 *   freenull L                   fmi2FreeInstance(NULL)
 *   cycles L N                   N × (instantiate, setup, enter, exit, step, terminate, free)
 *   bench L N H IN OUT           N × (setReal IN, doStep H, getReal OUT) on a fresh instance:
 *                                prints the mean microseconds per step
 *   case NAME                    prints "== NAME"
 *
 * Values: anything strtod reads ("nan", "inf", "-inf", "1e300").  Exit status 0 at the end of
 * the script, 2 on a malformed line, 3 if a library does not load.
 *
 * The including file defines PLATFORM (binaries/<platform>/) and the functions declared below.
 */
#ifndef SCRIPT_HOST_H
#define SCRIPT_HOST_H

#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"

#define MAX_LIBS 8
#define MAX_INSTANCES 32
#define MAX_ARGS 64

/* "LOG <instance> <status> <category> <message>", the message on one line. */
static void print_log(const char *instance, int status, const char *category, char *text) {
    for (char *p = text; *p; ++p) {
        if (*p == '\n') *p = ' ';
    }
    printf("LOG %s %d %s %s\n", instance ? instance : "(NULL)", status,
           category ? category : "(NULL)", text);
    fflush(stdout);
}

static void report(const char *what, int status) {
    printf("%s -> %d\n", what, status);
    fflush(stdout);
}

static void *symbol(void *handle, const char *name) {
    void *address = dlsym(handle, name);
    if (address == NULL) {
        printf("missing %s\n", name);
        fflush(stdout);
        exit(3);
    }
    return address;
}

static void *open_library(const char *path, int slot) {
    void *handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (handle == NULL) {
        printf("cannot load %s: %s\n", path, dlerror());
        fflush(stdout);
        exit(3);
    }
    printf("lib %d -> loaded\n", slot);
    fflush(stdout);
    return handle;
}

static void percent_decode(const char *in, char *out, size_t size) {
    size_t n = 0;
    for (; *in && n + 1 < size; ++in) {
        unsigned value;
        if (in[0] == '%' && in[1] && in[2] && sscanf(in + 1, "%2x", &value) == 1) {
            out[n++] = (char)value;
            in += 2;
        } else {
            out[n++] = *in;
        }
    }
    out[n] = '\0';
}

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

static int index_of(const char *text, int limit) {
    int value = atoi(text);
    if (value < 0 || value >= limit) {
        printf("bad index %s\n", text);
        fflush(stdout);
        exit(2);
    }
    return value;
}

/* The next script line split at spaces into argv; 0 at the end of the input. */
static int next_line(char *line, size_t size, char *argv[], int *argc) {
    if (fgets(line, (int)size, stdin) == NULL) return 0;
    line[strcspn(line, "\r\n")] = '\0';
    *argc = 0;
    for (char *token = strtok(line, " "); token && *argc < MAX_ARGS; token = strtok(NULL, " "))
        argv[(*argc)++] = token;
    return 1;
}

static void print_case(const char *name) {
    printf("== %s\n", name);
    fflush(stdout);
}

typedef struct {
    char dir[4096], id[256], guid[256];
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2TerminateTYPE *terminate;
    fmi2ResetTYPE *reset;
    fmi2DoStepTYPE *do_step;
    fmi2SetRealTYPE *set_real;
    fmi2SetIntegerTYPE *set_integer;
    fmi2SetBooleanTYPE *set_boolean;
    fmi2SetStringTYPE *set_string;
    fmi2GetRealTYPE *get_real;
    fmi2GetIntegerTYPE *get_integer;
    fmi2GetBooleanTYPE *get_boolean;
    fmi2GetStringTYPE *get_string;
    fmi2SetDebugLoggingTYPE *set_debug_logging;
    fmi2GetBooleanStatusTYPE *get_boolean_status;
    fmi2GetRealStatusTYPE *get_real_status;
    fmi2GetFMUstateTYPE *get_fmu_state;
    fmi2CancelStepTYPE *cancel_step;
    void *native; /* the including host's own per-library data */
} library;

static library libs[MAX_LIBS];
static struct {
    library *lib;
    fmi2Component c;
} instances[MAX_INSTANCES];
static library *current; /* the library of the call being made */

static fmi2CallbackFunctions callbacks;
/* The library's functions from its handle. */
static void resolve_library(library *lib, void *handle);
/* The resource location for an inst's URI argument other than "-" and "null". */
static const char *resource_location(library *lib, const char *arg, char *buffer, size_t size);
/* The location for "-": the FMU's own resources. */
static void own_resources(library *lib, char *buffer, size_t size);
/* Commands of the including host's own; 0 if `cmd` is none of them. */
static int extra_command(const char *cmd, char *argv[], int argc);

static void load(int l, const char *dir, const char *id, const char *guid) {
    library *lib = &libs[l];
    percent_decode(dir, lib->dir, sizeof lib->dir);
    snprintf(lib->id, sizeof lib->id, "%s", id);
    snprintf(lib->guid, sizeof lib->guid, "%s", guid);
    char path[8192];
    snprintf(path, sizeof path, "%s/binaries/" PLATFORM "/%s.so", lib->dir, id);
    resolve_library(lib, open_library(path, l));
}

static fmi2Component instantiate(library *lib, const char *name, const char *guid,
                                 const char *uri, int logging) {
    char resources[8192], buffer[8192];
    own_resources(lib, resources, sizeof resources);
    const char *g = strcmp(guid, "-") == 0 ? lib->guid : strcmp(guid, "null") == 0 ? NULL : guid;
    const char *u = strcmp(uri, "-") == 0 ? resources : strcmp(uri, "null") == 0 ? NULL
                  : resource_location(lib, uri, buffer, sizeof buffer);
    current = lib;
    return lib->instantiate(name, fmi2CoSimulation, g, u, &callbacks, fmi2False,
                            logging ? fmi2True : fmi2False);
}

static int run_script(void) {
    char line[16384], *argv[MAX_ARGS];
    int argc;
    while (next_line(line, sizeof line, argv, &argc)) {
        if (argc == 0) continue;
        const char *cmd = argv[0];
        if (strcmp(cmd, "case") == 0 && argc >= 2) {
            print_case(argv[1]);
            continue;
        }
        if (strcmp(cmd, "lib") == 0 && argc == 5) {
            load(index_of(argv[1], MAX_LIBS), argv[2], argv[3], argv[4]);
            continue;
        }
        if (strcmp(cmd, "inst") == 0 && argc == 7) {
            int i = index_of(argv[1], MAX_INSTANCES);
            library *lib = &libs[index_of(argv[2], MAX_LIBS)];
            instances[i].lib = lib;
            instances[i].c = instantiate(lib, argv[3], argv[4], argv[5], atoi(argv[6]));
            printf("inst -> %s\n", instances[i].c != NULL ? "ok" : "NULL");
            fflush(stdout);
            continue;
        }
        if (strcmp(cmd, "bogus") == 0 && argc == 2) {
            library *lib = current = &libs[index_of(argv[1], MAX_LIBS)];
            static char never_instantiated[256];
            report("bogus step", lib->do_step(never_instantiated, 0.0, 1e-3, fmi2True));
            lib->free_instance(never_instantiated);
            report("bogus free", fmi2OK);
            continue;
        }
        if (strcmp(cmd, "freenull") == 0 && argc == 2) {
            (current = &libs[index_of(argv[1], MAX_LIBS)])->free_instance(NULL);
            report("freenull", fmi2OK);
            continue;
        }
        if (strcmp(cmd, "cycles") == 0 && argc == 3) {
            library *lib = current = &libs[index_of(argv[1], MAX_LIBS)];
            long n = atol(argv[2]), done = 0;
            for (long k = 0; k < n; ++k) {
                fmi2Component c = instantiate(lib, "cycle", "-", "-", 0);
                if (c == NULL) break;
                int ok = lib->setup(c, fmi2False, 0, 0, fmi2False, 0) == fmi2OK &&
                         lib->enter(c) == fmi2OK && lib->exit_init(c) == fmi2OK &&
                         lib->do_step(c, 0.0, 1e-3, fmi2True) == fmi2OK &&
                         lib->terminate(c) == fmi2OK;
                lib->free_instance(c);
                done += ok;
            }
            printf("cycles -> %ld of %ld\n", done, n);
            fflush(stdout);
            continue;
        }
        if (strcmp(cmd, "bench") == 0 && argc == 6) {
            library *lib = current = &libs[index_of(argv[1], MAX_LIBS)];
            long n = atol(argv[2]);
            double h = atof(argv[3]), input = 0.0, output = 0.0;
            fmi2ValueReference in = (fmi2ValueReference)atol(argv[4]);
            fmi2ValueReference out = (fmi2ValueReference)atol(argv[5]);
            fmi2Component c = instantiate(lib, "bench", "-", "-", 0);
            if (c == NULL || lib->setup(c, fmi2False, 0, 0, fmi2False, 0) != fmi2OK ||
                lib->enter(c) != fmi2OK || lib->exit_init(c) != fmi2OK) {
                printf("bench -> failed to initialise\n");
                fflush(stdout);
                continue;
            }
            double start = now();
            int failed = 0;
            for (long k = 0; k < n && !failed; ++k) {
                input = (double)(k % 7);
                failed = lib->set_real(c, &in, 1, &input) > fmi2Warning ||
                         lib->do_step(c, k * h, h, fmi2True) > fmi2Warning ||
                         lib->get_real(c, &out, 1, &output) > fmi2Warning;
            }
            double elapsed = now() - start;
            lib->terminate(c);
            lib->free_instance(c);
            printf("bench -> %s %.4f us/step\n", failed ? "failed" : "ok", 1e6 * elapsed / n);
            fflush(stdout);
            continue;
        }
        if (extra_command(cmd, argv, argc)) continue;
        if (argc < 2) {
            printf("malformed: %s\n", cmd);
            return 2;
        }
        int i = index_of(argv[1], MAX_INSTANCES);
        library *lib = current = instances[i].lib;
        fmi2Component c = instances[i].c;
        if (lib == NULL) {
            printf("no instance %d\n", i);
            return 2;
        }
        if (strcmp(cmd, "free") == 0) {
            lib->free_instance(c);
            instances[i].c = NULL;
            report("free", fmi2OK);
        } else if (strcmp(cmd, "setup") == 0 && argc == 3) {
            report("setup", lib->setup(c, fmi2False, 0.0, atof(argv[2]), fmi2False, 0.0));
        } else if (strcmp(cmd, "enter") == 0) {
            report("enter", lib->enter(c));
        } else if (strcmp(cmd, "exit") == 0) {
            report("exit", lib->exit_init(c));
        } else if (strcmp(cmd, "term") == 0) {
            report("term", lib->terminate(c));
        } else if (strcmp(cmd, "reset") == 0) {
            report("reset", lib->reset(c));
        } else if (strcmp(cmd, "step") == 0 && argc == 4) {
            report("step", lib->do_step(c, strtod(argv[2], NULL), strtod(argv[3], NULL),
                                        fmi2True));
        } else if (strcmp(cmd, "setr") == 0 && argc == 4) {
            fmi2ValueReference vr = (fmi2ValueReference)atol(argv[2]);
            fmi2Real v = strtod(argv[3], NULL);
            report("setr", lib->set_real(c, &vr, 1, &v));
        } else if (strcmp(cmd, "seti") == 0 && argc == 4) {
            fmi2ValueReference vr = (fmi2ValueReference)atol(argv[2]);
            fmi2Integer v = (fmi2Integer)atol(argv[3]);
            report("seti", lib->set_integer(c, &vr, 1, &v));
        } else if (strcmp(cmd, "setb") == 0 && argc == 4) {
            fmi2ValueReference vr = (fmi2ValueReference)atol(argv[2]);
            fmi2Boolean v = atoi(argv[3]) ? fmi2True : fmi2False;
            report("setb", lib->set_boolean(c, &vr, 1, &v));
        } else if (strcmp(cmd, "sets") == 0 && argc == 4) {
            fmi2ValueReference vr = (fmi2ValueReference)atol(argv[2]);
            fmi2String v = argv[3];
            report("sets", lib->set_string(c, &vr, 1, &v));
        } else if ((strcmp(cmd, "getr") == 0 || strcmp(cmd, "geti") == 0 ||
                    strcmp(cmd, "getb") == 0 || strcmp(cmd, "gets") == 0) && argc >= 3) {
            fmi2ValueReference vrs[MAX_ARGS];
            size_t n = 0;
            for (int a = 2; a < argc; ++a) vrs[n++] = (fmi2ValueReference)atol(argv[a]);
            fmi2Real reals[MAX_ARGS];
            fmi2Integer ints[MAX_ARGS];
            fmi2Boolean bools[MAX_ARGS];
            fmi2String strings[MAX_ARGS];
            fmi2Status status;
            char kind = cmd[3];
            status = kind == 'r' ? lib->get_real(c, vrs, n, reals)
                   : kind == 'i' ? lib->get_integer(c, vrs, n, ints)
                   : kind == 'b' ? lib->get_boolean(c, vrs, n, bools)
                                 : lib->get_string(c, vrs, n, strings);
            printf("%s -> %d", cmd, (int)status);
            for (size_t k = 0; status <= fmi2Warning && k < n; ++k) {
                if (kind == 'r') printf(" %.17g", reals[k]);
                if (kind == 'i') printf(" %d", ints[k]);
                if (kind == 'b') printf(" %d", bools[k]);
                if (kind == 's') printf(" %s", strings[k] ? strings[k] : "(NULL)");
            }
            putchar('\n');
            fflush(stdout);
        } else if (strcmp(cmd, "logging") == 0 && argc >= 3) {
            report("logging", lib->set_debug_logging(c, atoi(argv[2]) ? fmi2True : fmi2False,
                                                     (size_t)(argc - 3),
                                                     (const fmi2String *)&argv[3]));
        } else if (strcmp(cmd, "status") == 0) {
            fmi2Boolean terminated = fmi2False;
            fmi2Real last = -1.0;
            fmi2Status a = lib->get_boolean_status(c, fmi2Terminated, &terminated);
            fmi2Status b = lib->get_real_status(c, fmi2LastSuccessfulTime, &last);
            printf("status -> %d %d %d %.17g\n", (int)a, (int)terminated, (int)b, last);
            fflush(stdout);
        } else if (strcmp(cmd, "unsupported") == 0) {
            fmi2FMUstate state = NULL;
            report("getstate", lib->get_fmu_state(c, &state));
            report("cancel", lib->cancel_step(c));
        } else {
            printf("malformed: %s\n", cmd);
            return 2;
        }
    }
    return 0;
}

#endif
