/*
 * A scripted native FMI 2.0 host for robustness tests and the FMI floor benchmark: no Python in
 * this process.  It reads commands from stdin, one per line, and prints one line per call
 * ("<command> -> <status>", values after it) and one per logger message ("LOG <instance>
 * <status> <category> <message>"), flushed, so a crash leaves the record of what ran before it.
 *
 *   lib L DIR ID GUID            load DIR/binaries/linux64/ID.so as library L (0..7); DIR is
 *                                percent-decoded (a space is %20)
 *   inst I L NAME GUID URI LOG   fmi2Instantiate through library L into slot I (0..31); GUID
 *                                "-" is the library's, "null" NULL; URI "-" is
 *                                file://DIR/resources, "null" NULL; LOG 0/1 is loggingOn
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
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"

#define MAX_LIBS 8
#define MAX_INSTANCES 32
#define MAX_ARGS 64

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
} library;

static library libs[MAX_LIBS];
static struct {
    library *lib;
    fmi2Component c;
} instances[MAX_INSTANCES];

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    char text[8192];
    va_list args;
    va_start(args, message);
    vsnprintf(text, sizeof text, message ? message : "(NULL)", args);
    va_end(args);
    for (char *p = text; *p; ++p) {
        if (*p == '\n') *p = ' ';
    }
    printf("LOG %s %d %s %s\n", instance ? instance : "(NULL)", (int)status,
           category ? category : "(NULL)", text);
    fflush(stdout);
}

static fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static void *symbol(void *handle, const char *name) {
    void *address = dlsym(handle, name);
    if (address == NULL) {
        printf("missing %s\n", name);
        fflush(stdout);
        exit(3);
    }
    return address;
}

static void report(const char *what, fmi2Status status) {
    printf("%s -> %d\n", what, (int)status);
    fflush(stdout);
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

static int load(int l, const char *dir, const char *id, const char *guid) {
    library *lib = &libs[l];
    percent_decode(dir, lib->dir, sizeof lib->dir);
    snprintf(lib->id, sizeof lib->id, "%s", id);
    snprintf(lib->guid, sizeof lib->guid, "%s", guid);
    char path[8192];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", lib->dir, id);
    void *handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (handle == NULL) {
        printf("cannot load %s: %s\n", path, dlerror());
        fflush(stdout);
        exit(3);
    }
#define RESOLVE(field, name) *(void **)&lib->field = symbol(handle, name)
    RESOLVE(instantiate, "fmi2Instantiate");
    RESOLVE(free_instance, "fmi2FreeInstance");
    RESOLVE(setup, "fmi2SetupExperiment");
    RESOLVE(enter, "fmi2EnterInitializationMode");
    RESOLVE(exit_init, "fmi2ExitInitializationMode");
    RESOLVE(terminate, "fmi2Terminate");
    RESOLVE(reset, "fmi2Reset");
    RESOLVE(do_step, "fmi2DoStep");
    RESOLVE(set_real, "fmi2SetReal");
    RESOLVE(set_integer, "fmi2SetInteger");
    RESOLVE(set_boolean, "fmi2SetBoolean");
    RESOLVE(set_string, "fmi2SetString");
    RESOLVE(get_real, "fmi2GetReal");
    RESOLVE(get_integer, "fmi2GetInteger");
    RESOLVE(get_boolean, "fmi2GetBoolean");
    RESOLVE(get_string, "fmi2GetString");
    RESOLVE(set_debug_logging, "fmi2SetDebugLogging");
    RESOLVE(get_boolean_status, "fmi2GetBooleanStatus");
    RESOLVE(get_real_status, "fmi2GetRealStatus");
    RESOLVE(get_fmu_state, "fmi2GetFMUstate");
    RESOLVE(cancel_step, "fmi2CancelStep");
#undef RESOLVE
    printf("lib %d -> loaded\n", l);
    fflush(stdout);
    return 1;
}

static fmi2Component instantiate(library *lib, const char *name, const char *guid,
                                 const char *uri, int logging) {
    char resources[8192];
    snprintf(resources, sizeof resources, "file://%s/resources", lib->dir);
    const char *g = strcmp(guid, "-") == 0 ? lib->guid : strcmp(guid, "null") == 0 ? NULL : guid;
    const char *u = strcmp(uri, "-") == 0 ? resources : strcmp(uri, "null") == 0 ? NULL : uri;
    return lib->instantiate(name, fmi2CoSimulation, g, u, &callbacks, fmi2False,
                            logging ? fmi2True : fmi2False);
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

int main(void) {
    char line[16384];
    while (fgets(line, sizeof line, stdin) != NULL) {
        line[strcspn(line, "\r\n")] = '\0';
        char *argv[MAX_ARGS];
        int argc = 0;
        for (char *token = strtok(line, " "); token && argc < MAX_ARGS; token = strtok(NULL, " "))
            argv[argc++] = token;
        if (argc == 0) continue;
        const char *cmd = argv[0];
        if (strcmp(cmd, "case") == 0 && argc >= 2) {
            printf("== %s\n", argv[1]);
            fflush(stdout);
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
            library *lib = &libs[index_of(argv[1], MAX_LIBS)];
            static char never_instantiated[256];
            report("bogus step", lib->do_step(never_instantiated, 0.0, 1e-3, fmi2True));
            lib->free_instance(never_instantiated);
            report("bogus free", fmi2OK);
            continue;
        }
        if (strcmp(cmd, "freenull") == 0 && argc == 2) {
            libs[index_of(argv[1], MAX_LIBS)].free_instance(NULL);
            report("freenull", fmi2OK);
            continue;
        }
        if (strcmp(cmd, "cycles") == 0 && argc == 3) {
            library *lib = &libs[index_of(argv[1], MAX_LIBS)];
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
            library *lib = &libs[index_of(argv[1], MAX_LIBS)];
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
        if (argc < 2) {
            printf("malformed: %s\n", cmd);
            return 2;
        }
        int i = index_of(argv[1], MAX_INSTANCES);
        library *lib = instances[i].lib;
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
