/* A small native FMI 2.0 co-simulation FMU for the master's tests.
 *
 * Variables (value references):
 *   Real    0 u           input      signal in
 *   Real    1 y           output     y = gain * u, updated at the end of each step
 *   Real    2 gain        parameter  tunable
 *   Integer 3 count       output     number of steps taken
 *   Boolean 4 positive    output     u > 0 at the last step
 *   String  5 label       parameter  copied, reported in the log at initialisation
 *   Real    6 fail_time   parameter  at the first step starting at or after it, return fail_status
 *   Integer 7 fail_status parameter  2 Discard, 3 Error, 4 Fatal, 5 produce NaN in y
 *   Integer 8 offset      input      added to count on output
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

typedef struct {
    fmi2Real u, y, gain, fail_time;
    fmi2Integer count, fail_status, offset;
    fmi2Boolean positive;
    char label[128];
    const fmi2CallbackFunctions *cb;
    fmi2String name;
} Instance;

#define LOG(inst, status, ...) do { char buf_[256]; snprintf(buf_, sizeof buf_, __VA_ARGS__); \
    (inst)->cb->logger((inst)->cb->componentEnvironment, (inst)->name, status, "log", "%s", buf_); } while (0)

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) { return fmi2OK; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    if (type != fmi2CoSimulation) return NULL;
    Instance *inst = calloc(1, sizeof(Instance));
    inst->cb = cb;
    inst->name = strdup(name);
    inst->gain = 2.0;
    inst->fail_time = 1e300;
    inst->fail_status = 3;
    strcpy(inst->label, "native");
    return inst;
}
void fmi2FreeInstance(fmi2Component c) { free((void *)((Instance *)c)->name); free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real t0, fmi2Boolean stopDef, fmi2Real stop) { return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *inst = c;
    inst->y = inst->gain * inst->u;
    inst->positive = inst->u > 0;
    LOG(inst, fmi2OK, "initialised with label %s", inst->label);
    return fmi2OK;
}
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { return fmi2OK; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Instance *inst = c;
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
            case 0: v[i] = inst->u; break;
            case 1: v[i] = inst->y; break;
            case 2: v[i] = inst->gain; break;
            case 6: v[i] = inst->fail_time; break;
            default: return fmi2Error;
        }
    }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Instance *inst = c;
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
            case 3: v[i] = inst->count + inst->offset; break;
            case 7: v[i] = inst->fail_status; break;
            case 8: v[i] = inst->offset; break;
            default: return fmi2Error;
        }
    }
    return fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    Instance *inst = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 4) return fmi2Error;
        v[i] = inst->positive;
    }
    return fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    Instance *inst = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 5) return fmi2Error;
        v[i] = inst->label;
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Instance *inst = c;
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
            case 0: inst->u = v[i]; break;
            case 2: inst->gain = v[i]; break;
            case 6: inst->fail_time = v[i]; break;
            default: return fmi2Error;
        }
    }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    Instance *inst = c;
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
            case 7: inst->fail_status = v[i]; break;
            case 8: inst->offset = v[i]; break;
            default: return fmi2Error;
        }
    }
    return fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) { return fmi2Error; }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    Instance *inst = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 5) return fmi2Error;
        strncpy(inst->label, v[i], sizeof inst->label - 1);
    }
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Instance *inst = c;
    if (t >= inst->fail_time - 1e-12) {
        if (inst->fail_status == 5) { inst->y = NAN; inst->count++; return fmi2OK; }
        LOG(inst, (fmi2Status)inst->fail_status, "failing on purpose at t = %g", t);
        return (fmi2Status)inst->fail_status;
    }
    inst->y = inst->gain * inst->u;
    inst->positive = inst->u > 0;
    inst->count++;
    return fmi2OK;
}
fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }

/* Not supported: state handling, derivatives, model exchange, status queries. */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) { return fmi2Error; }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { return fmi2Error; }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference a[], size_t na, const fmi2ValueReference b[], size_t nb, const fmi2Real dv[], fmi2Real r[]) { return fmi2Error; }
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], const fmi2Real v[]) { return fmi2Error; }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], fmi2Real v[]) { return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) { return fmi2Error; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) { return fmi2Error; }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) { return fmi2Error; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) { return fmi2Error; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) { return fmi2Error; }
fmi2Status fmi2EnterEventMode(fmi2Component c) { return fmi2Error; }
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *e) { return fmi2Error; }
fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { return fmi2Error; }
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean n, fmi2Boolean *e, fmi2Boolean *t) { return fmi2Error; }
fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t) { return fmi2Error; }
fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t n) { return fmi2Error; }
fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real d[], size_t n) { return fmi2Error; }
fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real e[], size_t n) { return fmi2Error; }
fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t n) { return fmi2Error; }
fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x[], size_t n) { return fmi2Error; }
