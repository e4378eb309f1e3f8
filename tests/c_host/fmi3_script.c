/*
 * The scripted native FMI 3.0 co-simulation host: no Python in this process.  It reads the FMI
 * 2.0 host's scripts (script_host.h) and answers each command through FMI 3.0 calls, so that
 * the same scripts drive both builds of an FMU:
 *
 *   inst      fmi3InstantiateCoSimulation (no event mode, early return or intermediate
 *             variables); URI "-" is the path DIR/resources/, others are percent-decoded paths
 *   setup     keeps the start time for fmi3EnterInitializationMode (FMI 3.0 has no
 *             fmi3SetupExperiment): always 0
 *   setb/getb fmi3Boolean (bool) arrays; setr/getr Float64, seti/geti Int32
 *   status    what the last fmi3DoStep answered: terminateSimulation, lastSuccessfulTime
 *   unsupported  fmi3GetFMUState, fmi3EnterEventMode
 *
 * and three commands of its own:
 *
 *   count I VR                   fmi3GetFloat64 and fmi3SetFloat64 with 2 values for 1 reference
 *   me L                         fmi3InstantiateModelExchange
 *   eventmode L                  fmi3InstantiateCoSimulation with eventModeUsed
 */
#include <stdbool.h>

#include "fmi3Functions.h"
#define PLATFORM "x86_64-linux"
#include "script_host.h"

typedef struct { /* one library's FMI 3.0 functions */
    fmi3InstantiateCoSimulationTYPE *instantiate;
    fmi3InstantiateModelExchangeTYPE *instantiate_me;
    fmi3FreeInstanceTYPE *free_instance;
    fmi3EnterInitializationModeTYPE *enter;
    fmi3ExitInitializationModeTYPE *exit_init;
    fmi3TerminateTYPE *terminate;
    fmi3ResetTYPE *reset;
    fmi3DoStepTYPE *do_step;
    fmi3SetFloat64TYPE *set_float64;
    fmi3SetInt32TYPE *set_int32;
    fmi3SetBooleanTYPE *set_boolean;
    fmi3SetStringTYPE *set_string;
    fmi3GetFloat64TYPE *get_float64;
    fmi3GetInt32TYPE *get_int32;
    fmi3GetBooleanTYPE *get_boolean;
    fmi3GetStringTYPE *get_string;
    fmi3SetDebugLoggingTYPE *set_debug_logging;
    fmi3GetFMUStateTYPE *get_fmu_state;
    fmi3EnterEventModeTYPE *enter_event_mode;
} fmi3_library;

static fmi3_library natives[MAX_LIBS];
#define NATIVE ((fmi3_library *)current->native)

/* What the host holds as an fmi2Component: an FMI 3.0 instance and what FMI 2.0 would keep. */
typedef struct wrapper {
    struct wrapper *next;
    fmi3Instance instance;
    char name[256]; /* also the logger's environment, so that LOG lines name the instance */
    double start;
    fmi3Boolean terminated;
    double last;
} wrapper;
static wrapper *wrappers;

static wrapper *wrapper_of(fmi2Component c) {
    wrapper *w = wrappers;
    while (w != NULL && w != c) w = w->next;
    return w;
}

/* The FMI 3.0 instance behind a component; a pointer the host never got is passed on as it is. */
static fmi3Instance unwrap(fmi2Component c) {
    wrapper *w = wrapper_of(c);
    return w != NULL ? w->instance : c;
}

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                   fmi3String message) {
    char text[8192];
    snprintf(text, sizeof text, "%s", message ? message : "(NULL)");
    print_log(env ? (const char *)env : "(NULL)", (int)status, category, text);
}

static fmi2Component a_instantiate(fmi2String name, fmi2Type type, fmi2String token,
                                   fmi2String path, const fmi2CallbackFunctions *functions,
                                   fmi2Boolean visible, fmi2Boolean logging) {
    (void)type, (void)functions;
    wrapper *w = calloc(1, sizeof *w);
    snprintf(w->name, sizeof w->name, "%s", name);
    w->instance = NATIVE->instantiate(name, token, path, visible, logging, fmi3False, fmi3False,
                                      NULL, 0, w->name, logger, NULL);
    if (w->instance == NULL) {
        free(w);
        return NULL;
    }
    w->next = wrappers;
    wrappers = w;
    return w;
}

static void a_free(fmi2Component c) {
    wrapper *w = wrapper_of(c);
    NATIVE->free_instance(unwrap(c));
    if (w == NULL) return;
    for (wrapper **p = &wrappers; *p != NULL; p = &(*p)->next) {
        if (*p == w) {
            *p = w->next;
            break;
        }
    }
    free(w);
}

static fmi2Status a_setup(fmi2Component c, fmi2Boolean tolerance_defined, fmi2Real tolerance,
                          fmi2Real start, fmi2Boolean stop_defined, fmi2Real stop) {
    (void)tolerance_defined, (void)tolerance, (void)stop_defined, (void)stop;
    wrapper *w = wrapper_of(c);
    if (w != NULL) w->start = start;
    return w != NULL ? fmi2OK : fmi2Error;
}

static fmi2Status a_enter(fmi2Component c) {
    wrapper *w = wrapper_of(c);
    return NATIVE->enter(unwrap(c), fmi3False, 0.0, w != NULL ? w->start : 0.0, fmi3False, 0.0);
}

static fmi2Status a_exit(fmi2Component c) { return NATIVE->exit_init(unwrap(c)); }
static fmi2Status a_terminate(fmi2Component c) { return NATIVE->terminate(unwrap(c)); }
static fmi2Status a_reset(fmi2Component c) { return NATIVE->reset(unwrap(c)); }

static fmi2Status a_do_step(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior) {
    fmi3Boolean event = fmi3False, early = fmi3False, terminated = fmi3False;
    double last = -1.0;
    fmi3Status status = NATIVE->do_step(unwrap(c), t, h, no_prior, &event, &terminated, &early,
                                        &last);
    wrapper *w = wrapper_of(c);
    if (w != NULL) {
        w->terminated = terminated;
        w->last = last;
    }
    return (fmi2Status)status;
}

static fmi2Status a_set_real(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                             const fmi2Real v[]) {
    return NATIVE->set_float64(unwrap(c), vr, n, v, n);
}

static fmi2Status a_set_integer(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                const fmi2Integer v[]) {
    return NATIVE->set_int32(unwrap(c), vr, n, v, n);
}

static fmi2Status a_set_boolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                const fmi2Boolean v[]) {
    fmi3Boolean values[MAX_ARGS];
    for (size_t k = 0; k < n && k < MAX_ARGS; ++k) values[k] = v[k] != fmi2False;
    return NATIVE->set_boolean(unwrap(c), vr, n, values, n);
}

static fmi2Status a_set_string(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                               const fmi2String v[]) {
    return NATIVE->set_string(unwrap(c), vr, n, v, n);
}

static fmi2Status a_get_real(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                             fmi2Real v[]) {
    return NATIVE->get_float64(unwrap(c), vr, n, v, n);
}

static fmi2Status a_get_integer(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                fmi2Integer v[]) {
    return NATIVE->get_int32(unwrap(c), vr, n, v, n);
}

static fmi2Status a_get_boolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                fmi2Boolean v[]) {
    fmi3Boolean values[MAX_ARGS];
    fmi3Status status = NATIVE->get_boolean(unwrap(c), vr, n, values, n);
    for (size_t k = 0; k < n && k < MAX_ARGS; ++k) v[k] = values[k] ? fmi2True : fmi2False;
    return (fmi2Status)status;
}

static fmi2Status a_get_string(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                               fmi2String v[]) {
    return NATIVE->get_string(unwrap(c), vr, n, v, n);
}

static fmi2Status a_set_debug_logging(fmi2Component c, fmi2Boolean on, size_t n,
                                      const fmi2String categories[]) {
    return NATIVE->set_debug_logging(unwrap(c), on != fmi2False, n, categories);
}

static fmi2Status a_terminated(fmi2Component c, const fmi2StatusKind kind, fmi2Boolean *value) {
    (void)kind;
    wrapper *w = wrapper_of(c);
    *value = w != NULL && w->terminated ? fmi2True : fmi2False;
    return w != NULL ? fmi2OK : fmi2Error;
}

static fmi2Status a_last_time(fmi2Component c, const fmi2StatusKind kind, fmi2Real *value) {
    (void)kind;
    wrapper *w = wrapper_of(c);
    *value = w != NULL ? w->last : -1.0;
    return w != NULL ? fmi2OK : fmi2Error;
}

static fmi2Status a_get_state(fmi2Component c, fmi2FMUstate *state) {
    return NATIVE->get_fmu_state(unwrap(c), state);
}

static fmi2Status a_event_mode(fmi2Component c) { return NATIVE->enter_event_mode(unwrap(c)); }

static fmi2CallbackFunctions callbacks = {NULL, calloc, free, NULL, NULL};

static void resolve_library(library *lib, void *handle) {
    fmi3_library *native = &natives[lib - libs];
#define RESOLVE(field, name) *(void **)&native->field = symbol(handle, name)
    RESOLVE(instantiate, "fmi3InstantiateCoSimulation");
    RESOLVE(instantiate_me, "fmi3InstantiateModelExchange");
    RESOLVE(free_instance, "fmi3FreeInstance");
    RESOLVE(enter, "fmi3EnterInitializationMode");
    RESOLVE(exit_init, "fmi3ExitInitializationMode");
    RESOLVE(terminate, "fmi3Terminate");
    RESOLVE(reset, "fmi3Reset");
    RESOLVE(do_step, "fmi3DoStep");
    RESOLVE(set_float64, "fmi3SetFloat64");
    RESOLVE(set_int32, "fmi3SetInt32");
    RESOLVE(set_boolean, "fmi3SetBoolean");
    RESOLVE(set_string, "fmi3SetString");
    RESOLVE(get_float64, "fmi3GetFloat64");
    RESOLVE(get_int32, "fmi3GetInt32");
    RESOLVE(get_boolean, "fmi3GetBoolean");
    RESOLVE(get_string, "fmi3GetString");
    RESOLVE(set_debug_logging, "fmi3SetDebugLogging");
    RESOLVE(get_fmu_state, "fmi3GetFMUState");
    RESOLVE(enter_event_mode, "fmi3EnterEventMode");
#undef RESOLVE
    lib->native = native;
    lib->instantiate = a_instantiate;
    lib->free_instance = a_free;
    lib->setup = a_setup;
    lib->enter = a_enter;
    lib->exit_init = a_exit;
    lib->terminate = a_terminate;
    lib->reset = a_reset;
    lib->do_step = a_do_step;
    lib->set_real = a_set_real;
    lib->set_integer = a_set_integer;
    lib->set_boolean = a_set_boolean;
    lib->set_string = a_set_string;
    lib->get_real = a_get_real;
    lib->get_integer = a_get_integer;
    lib->get_boolean = a_get_boolean;
    lib->get_string = a_get_string;
    lib->set_debug_logging = a_set_debug_logging;
    lib->get_boolean_status = a_terminated;
    lib->get_real_status = a_last_time;
    lib->get_fmu_state = a_get_state;
    lib->cancel_step = a_event_mode;
}

static void own_resources(library *lib, char *buffer, size_t size) {
    snprintf(buffer, size, "%s/resources/", lib->dir);
}

static const char *resource_location(library *lib, const char *arg, char *buffer, size_t size) {
    (void)lib;
    percent_decode(arg, buffer, size);
    return buffer;
}

static int extra_command(const char *cmd, char *argv[], int argc) {
    if (strcmp(cmd, "count") == 0 && argc == 3) {
        int i = index_of(argv[1], MAX_INSTANCES);
        current = instances[i].lib;
        fmi3ValueReference vr = (fmi3ValueReference)atol(argv[2]);
        fmi3Float64 values[2] = {0.0, 0.0};
        report("count get", NATIVE->get_float64(unwrap(instances[i].c), &vr, 1, values, 2));
        report("count set", NATIVE->set_float64(unwrap(instances[i].c), &vr, 1, values, 2));
        return 1;
    }
    if ((strcmp(cmd, "me") == 0 || strcmp(cmd, "eventmode") == 0) && argc == 2) {
        library *lib = current = &libs[index_of(argv[1], MAX_LIBS)];
        fmi3Instance c = cmd[0] == 'm'
            ? NATIVE->instantiate_me("me", lib->guid, NULL, fmi3False, fmi3True,
                                     (fmi3InstanceEnvironment) "me", logger)
            : NATIVE->instantiate("eventmode", lib->guid, NULL, fmi3False, fmi3True, fmi3True,
                                  fmi3False, NULL, 0, (fmi3InstanceEnvironment) "eventmode",
                                  logger, NULL);
        printf("%s -> %s\n", cmd, c != NULL ? "ok" : "NULL");
        fflush(stdout);
        return 1;
    }
    return 0;
}

int main(void) { return run_script(); }
