/*
 * A minimal native FMI 2.0 co-simulation host: no Python in this process.
 *
 *   fmi2_host <unzipped FMU dir> <modelIdentifier> <guid> <step> <steps> <out vrs> [vr=value ...]
 *
 * <out vrs> is a comma-separated list of Real value references to print; each vr=value sets a
 * Real in initialisation mode.  Prints "t v1 v2 ..." (%.17g) after initialisation and after
 * every step; the communication points are k·step.  Exit status: 0 on success, 2 on bad
 * arguments, 3 if the binary does not load, 4 on an FMI call that does not return fmi2OK.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define MAX_VRS 256

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    va_list args;
    va_start(args, message);
    fprintf(stderr, "[%s %d %s] ", instance ? instance : "?", (int)status,
            category ? category : "");
    vfprintf(stderr, message, args);
    fputc('\n', stderr);
    va_end(args);
}

static void *symbol(void *library, const char *name) {
    void *address = dlsym(library, name);
    if (address == NULL) {
        fprintf(stderr, "fmi2_host: missing %s: %s\n", name, dlerror());
        exit(3);
    }
    return address;
}

static void check(fmi2Status status, const char *call) {
    if (status != fmi2OK) {
        fprintf(stderr, "fmi2_host: %s returned status %d\n", call, (int)status);
        exit(4);
    }
}

int main(int argc, char **argv) {
    if (argc < 7) {
        fprintf(stderr, "usage: %s FMU_DIR MODEL_ID GUID STEP STEPS OUT_VRS [VR=VALUE ...]\n",
                argv[0]);
        return 2;
    }
    const char *fmu_dir = argv[1], *model_id = argv[2], *guid = argv[3];
    const double step = atof(argv[4]);
    const long steps = atol(argv[5]);

    fmi2ValueReference out[MAX_VRS];
    size_t n_out = 0;
    char *list = strdup(argv[6]);
    for (char *item = strtok(list, ","); item != NULL && n_out < MAX_VRS;
         item = strtok(NULL, ",")) {
        out[n_out++] = (fmi2ValueReference)strtoul(item, NULL, 10);
    }
    free(list);

    char binary[4096], resources[4096];
    snprintf(binary, sizeof binary, "%s/binaries/linux64/%s.so", fmu_dir, model_id);
    snprintf(resources, sizeof resources, "file://%s/resources", fmu_dir);
    void *library = dlopen(binary, RTLD_NOW | RTLD_LOCAL);
    if (library == NULL) {
        fprintf(stderr, "fmi2_host: cannot load %s: %s\n", binary, dlerror());
        return 3;
    }
    fmi2InstantiateTYPE *instantiate = symbol(library, "fmi2Instantiate");
    fmi2FreeInstanceTYPE *free_instance = symbol(library, "fmi2FreeInstance");
    fmi2SetupExperimentTYPE *setup = symbol(library, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter = symbol(library, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *exit_init = symbol(library, "fmi2ExitInitializationMode");
    fmi2SetRealTYPE *set_real = symbol(library, "fmi2SetReal");
    fmi2GetRealTYPE *get_real = symbol(library, "fmi2GetReal");
    fmi2DoStepTYPE *do_step = symbol(library, "fmi2DoStep");
    fmi2TerminateTYPE *terminate = symbol(library, "fmi2Terminate");

    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate("host", fmi2CoSimulation, guid, resources, &callbacks,
                                  fmi2False, fmi2False);
    if (c == NULL) {
        fprintf(stderr, "fmi2_host: fmi2Instantiate failed\n");
        return 4;
    }
    check(setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0), "fmi2SetupExperiment");
    check(enter(c), "fmi2EnterInitializationMode");
    for (int i = 7; i < argc; ++i) {
        char *equals = strchr(argv[i], '=');
        if (equals == NULL) {
            fprintf(stderr, "fmi2_host: expected VR=VALUE, got %s\n", argv[i]);
            return 2;
        }
        fmi2ValueReference vr = (fmi2ValueReference)strtoul(argv[i], NULL, 10);
        fmi2Real value = atof(equals + 1);
        check(set_real(c, &vr, 1, &value), "fmi2SetReal");
    }
    check(exit_init(c), "fmi2ExitInitializationMode");

    fmi2Real values[MAX_VRS];
    for (long k = 0; k <= steps; ++k) {
        const double t = k * step;
        if (k > 0) {
            /* communication points k·step, as fmpy's simulate_fmu and libcosim step */
            const double previous = (k - 1) * step;
            check(do_step(c, previous, t - previous, fmi2True), "fmi2DoStep");
        }
        check(get_real(c, out, n_out, values), "fmi2GetReal");
        printf("%.17g", t);
        for (size_t i = 0; i < n_out; ++i) {
            printf(" %.17g", values[i]);
        }
        putchar('\n');
    }
    check(terminate(c), "fmi2Terminate");
    free_instance(c);
    return 0;
}
