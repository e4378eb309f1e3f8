/*
 * The project's FMI 2.0 co-simulation runtime for pythonfmu slaves (binaries/linux64/<id>.runtime.so,
 * loaded by loader.c once a libpython is in the process).
 *
 * It owns everything FMI: the state machine (each call legal only in its states), the checks of
 * GUID, value references, causality and variability (tables compiled in from the FMU's model
 * description, runtime_model.h), resource-URI decoding, logging, and the Python interpreter's
 * start (once per process, UTF-8 mode, never finalised).  The Python side is the FMU's own
 * pythonfmu slave object: setup_experiment, enter/exit_initialization_mode, do_step, terminate,
 * get_<type>(vrs) and set_<type>(vrs, values), its log queue; runtime_boot.py (compiled in as
 * text) finds the slave class and imports the FMU's bundled modules apart from the process's.
 * What FMI 2.0 and FMI 3.0 share is runtime_core.c; this file is FMI 2.0's signatures and rules.
 *
 * Failure rules: a Python exception in a call is fmi2Error with the exception logged, and the
 * instance is then in the error state (only get, reset and free are legal); an illegal call or
 * argument is fmi2Error with a message and changes nothing; a step the slave refuses is
 * fmi2Discard.  The slave object lives until fmi2FreeInstance or fmi2Reset, whatever status was
 * returned, and fmi2FreeInstance accepts NULL and instances it does not know.  Error, Fatal and
 * Discard messages always reach the host's logger; the others as loggingOn and the categories say.
 */
#include "runtime_core.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include "fmi2Functions.h"

enum kind { REAL, INTEGER, BOOLEAN, STRING, N_KINDS };
static const char *const KIND_NAMES[] = {"Real", "Integer", "Boolean", "String"};
static const char *const GETTERS[] = {"get_real", "get_integer", "get_boolean", "get_string"};
static const char *const SETTERS[] = {"set_real", "set_integer", "set_boolean", "set_string"};
const rt_version RT_VERSION = {"_ccpp_fmi2_runtime", "pythonfmu.fmi2slave:Fmi2Slave", N_KINDS,
                               KIND_NAMES, GETTERS, SETTERS};

/* Hand one message to the host; '%' doubled, since the logger takes a printf format. */
static void sink(const rt_instance *inst, int status, const char *category, const char *text) {
    size_t n = strlen(text), extra = 0;
    for (size_t i = 0; i < n; ++i) extra += text[i] == '%';
    char small[1024], *format = (n + extra < sizeof small) ? small : malloc(n + extra + 1);
    if (format == NULL) return;
    char *out = format;
    for (size_t i = 0; i < n; ++i) {
        *out++ = text[i];
        if (text[i] == '%') *out++ = '%';
    }
    *out = '\0';
    ((fmi2CallbackLogger)inst->logger)(inst->environment, inst->name, (fmi2Status)status,
                                       category, format);
    if (format != small) free(format);
}

/* ---- Resource URIs (RFC 3986 file URIs, RFC 8089) -------------------------------------- */

static int hex_value(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* The local path of a file URI (file:/p, file:///p, file://localhost/p) or of a plain absolute
 * path, percent-decoded; 0 with a message on anything else. */
static int uri_to_path(const char *uri, char *path, size_t size, char *error, size_t esize) {
    const char *p = uri;
    if (strncasecmp(p, "file:", 5) == 0) {
        p += 5;
        if (strncmp(p, "//", 2) == 0) {
            p += 2;
            const char *slash = strchr(p, '/');
            size_t host = slash != NULL ? (size_t)(slash - p) : strlen(p);
            if (!(host == 0 || (host == 9 && strncasecmp(p, "localhost", 9) == 0))) {
                snprintf(error, esize, "resource location %s names host '%.*s': only local "
                         "files can be used", uri, (int)host, p);
                return 0;
            }
            p += host;
        }
    }
    if (*p != '/') {
        snprintf(error, esize, "resource location %s is not an absolute file URI", uri);
        return 0;
    }
    size_t n = 0;
    for (; *p != '\0' && *p != '?' && *p != '#'; ++p) {
        char c = *p;
        if (c == '%') {
            int high = hex_value(p[1]), low = high >= 0 ? hex_value(p[2]) : -1;
            if (low < 0) {
                snprintf(error, esize, "resource location %s: bad percent-encoding at '%.3s'",
                         uri, p);
                return 0;
            }
            c = (char)(high * 16 + low);
            p += 2;
            if (c == '\0') {
                snprintf(error, esize, "resource location %s encodes a NUL byte", uri);
                return 0;
            }
        }
        if (n + 1 >= size) {
            snprintf(error, esize, "resource location %s is too long", uri);
            return 0;
        }
        path[n++] = c;
    }
    while (n > 1 && path[n - 1] == '/') --n;
    path[n] = '\0';
    if (!rt_is_folder(path)) {
        snprintf(error, esize, "resource folder %s (from %s) does not exist", path, uri);
        return 0;
    }
    return 1;
}

/* ---- Instances -------------------------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    rt_instance *inst = rt_create(instanceName, visible != fmi2False, loggingOn != fmi2False,
                                  functions != NULL ? functions->componentEnvironment : NULL,
                                  functions != NULL ? (void (*)(void))functions->logger : NULL,
                                  sink);
    if (inst == NULL) return NULL;
    char error[2048] = "", resources[4096];
    if (instanceName == NULL || instanceName[0] == '\0') {
        rt_log(inst, fmi2Error, "fmi2Instantiate: the instance name is empty");
        goto refused;
    }
    if (fmuType != fmi2CoSimulation) {
        rt_log(inst, fmi2Error, "fmi2Instantiate: %s is a co-simulation FMU only (fmuType %d)",
               MODEL_IDENTIFIER, (int)fmuType);
        goto refused;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, MODEL_GUID) != 0) {
        rt_log(inst, fmi2Error, "fmi2Instantiate: GUID %s is not this FMU's (%s): the "
               "modelDescription.xml and the binary do not belong together",
               fmuGUID != NULL ? fmuGUID : "(NULL)", MODEL_GUID);
        goto refused;
    }
    if (fmuResourceLocation == NULL || fmuResourceLocation[0] == '\0') {
        if (!rt_own_resources(resources, sizeof resources)) {
            rt_log(inst, fmi2Error, "fmi2Instantiate: no resource location given and no "
                   "resources folder next to the binary");
            goto refused;
        }
    } else if (!uri_to_path(fmuResourceLocation, resources, sizeof resources, error,
                            sizeof error)) {
        rt_log(inst, fmi2Error, "fmi2Instantiate: %s", error);
        goto refused;
    }
    if (!rt_start(inst, resources, "fmi2Instantiate")) goto refused;
    rt_add_live(inst);
    return inst;
refused:
    rt_destroy(inst);
    return NULL;
}

RT_COMMON_FUNCTIONS(fmi2, fmi2Component, fmi2Boolean, fmi2String, fmi2Status)

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    rt_instance *inst = rt_known(c, "fmi2SetupExperiment");
    if (inst == NULL) return fmi2Error;
    RT_REQUIRE_STATE(inst, "fmi2SetupExperiment", STATES(RT_INSTANTIATED));
    return rt_setup(inst, "fmi2SetupExperiment", startTime, stopTimeDefined != fmi2False,
                    stopTime, toleranceDefined != fmi2False, tolerance);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    return rt_lifecycle(c, "fmi2EnterInitializationMode", STATES(RT_INSTANTIATED),
                        "enter_initialization_mode", RT_INITIALIZATION);
}

/* ---- Values ----------------------------------------------------------------------------- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                       fmi2Real value[]) {
    return rt_get(c, "fmi2GetReal", REAL, vr, n, value, rt_store_double);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          fmi2Integer value[]) {
    return rt_get(c, "fmi2GetInteger", INTEGER, vr, n, value, rt_store_int32);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          fmi2Boolean value[]) {
    return rt_get(c, "fmi2GetBoolean", BOOLEAN, vr, n, value, rt_store_int_boolean);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         fmi2String value[]) {
    return rt_get_strings(c, "fmi2GetString", STRING, vr, n, value);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                       const fmi2Real value[]) {
    return rt_set(c, "fmi2SetReal", REAL, vr, n, value, rt_item_double);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Integer value[]) {
    return rt_set(c, "fmi2SetInteger", INTEGER, vr, n, value, rt_item_int32);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Boolean value[]) {
    return rt_set(c, "fmi2SetBoolean", BOOLEAN, vr, n, value, rt_item_int_boolean);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         const fmi2String value[]) {
    return rt_set(c, "fmi2SetString", STRING, vr, n, value, rt_item_string);
}

/* ---- Stepping --------------------------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    return rt_do_step(c, "fmi2DoStep", currentCommunicationPoint, communicationStepSize, NULL,
                      NULL);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    rt_instance *inst = rt_known(c, "fmi2CancelStep");
    if (inst == NULL) return fmi2Error;
    rt_log(inst, fmi2Error, "fmi2CancelStep: steps are never asynchronous here (no step to "
           "cancel)");
    return fmi2Error;
}

static fmi2Status no_status(fmi2Component c, const char *function, int kind) {
    rt_instance *inst = rt_known(c, function);
    if (inst == NULL) return fmi2Error;
    RT_REQUIRE_STATE(inst, function, STATES(RT_STEP_COMPLETE, RT_STEP_FAILED));
    rt_log(inst, fmi2Discard, "%s: status kind %d is not provided (steps are synchronous)",
           function, kind);
    return fmi2Discard;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)value;
    return no_status(c, "fmi2GetStatus", (int)s);
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    rt_instance *inst = rt_known(c, "fmi2GetRealStatus");
    if (inst == NULL) return fmi2Error;
    if (s != fmi2LastSuccessfulTime || value == NULL) {
        return no_status(c, "fmi2GetRealStatus", (int)s);
    }
    RT_REQUIRE_STATE(inst, "fmi2GetRealStatus", STATES(RT_STEP_COMPLETE, RT_STEP_FAILED));
    *value = inst->time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)value;
    return no_status(c, "fmi2GetIntegerStatus", (int)s);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    rt_instance *inst = rt_known(c, "fmi2GetBooleanStatus");
    if (inst == NULL) return fmi2Error;
    if (s != fmi2Terminated || value == NULL) {
        return no_status(c, "fmi2GetBooleanStatus", (int)s);
    }
    RT_REQUIRE_STATE(inst, "fmi2GetBooleanStatus", STATES(RT_STEP_COMPLETE, RT_STEP_FAILED));
    /* without state rollback a discarded step cannot be retried: the slave asks to end the
     * run (FMI 2.0, 4.2.3; fmpy then returns the results so far). Its logged message says why. */
    *value = inst->state == RT_STEP_FAILED ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)value;
    return no_status(c, "fmi2GetStringStatus", (int)s);
}

/* ---- Capabilities the model description does not claim --------------------------------- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
    (void)s;
    return rt_unsupported(c, "fmi2GetFMUstate", "FMU state handling");
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
    (void)s;
    return rt_unsupported(c, "fmi2SetFMUstate", "FMU state handling");
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) {
    (void)s;
    return rt_unsupported(c, "fmi2FreeFMUstate", "FMU state handling");
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size) {
    (void)s;
    (void)size;
    return rt_unsupported(c, "fmi2SerializedFMUstateSize", "FMU state serialisation");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte bytes[],
                                 size_t size) {
    (void)s;
    (void)bytes;
    (void)size;
    return rt_unsupported(c, "fmi2SerializeFMUstate", "FMU state serialisation");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate *s) {
    (void)bytes;
    (void)size;
    (void)s;
    return rt_unsupported(c, "fmi2DeSerializeFMUstate", "FMU state serialisation");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference unknown[],
                                        size_t nUnknown, const fmi2ValueReference known_[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    (void)unknown, (void)nUnknown, (void)known_, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    return rt_unsupported(c, "fmi2GetDirectionalDerivative", "a directional derivative");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t n, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    (void)vr, (void)n, (void)order, (void)value;
    return rt_unsupported(c, "fmi2SetRealInputDerivatives", "input interpolation");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t n, const fmi2Integer order[],
                                        fmi2Real value[]) {
    (void)vr, (void)n, (void)order, (void)value;
    return rt_unsupported(c, "fmi2GetRealOutputDerivatives", "output derivatives");
}
