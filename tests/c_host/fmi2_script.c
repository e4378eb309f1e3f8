/*
 * The scripted native FMI 2.0 host (the script language: script_host.h): no Python in this
 * process.  Resource locations are URIs: "-" is file://DIR/resources, others are passed as
 * they are written.
 */
#include <stdarg.h>

#define PLATFORM "linux64"
#include "script_host.h"

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    char text[8192];
    va_list args;
    va_start(args, message);
    vsnprintf(text, sizeof text, message ? message : "(NULL)", args);
    va_end(args);
    print_log(instance, (int)status, category, text);
}

static fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static void resolve_library(library *lib, void *handle) {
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
}

static void own_resources(library *lib, char *buffer, size_t size) {
    snprintf(buffer, size, "file://%s/resources", lib->dir);
}

static const char *resource_location(library *lib, const char *arg, char *buffer, size_t size) {
    (void)lib, (void)buffer, (void)size;
    return arg;
}

static int extra_command(const char *cmd, char *argv[], int argc) {
    (void)cmd, (void)argv, (void)argc;
    return 0;
}

int main(void) { return run_script(); }
