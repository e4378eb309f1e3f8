/* A native FMI 2.0 co-simulation FMU for the master's edge cases (tests/test_master_edges.py).
 *
 * Each output echoes its input at the end of every step (and at initialisation), so a test can
 * drive an input by a connection or an event and read back exactly what arrived:
 *   Real        w          output  time at the end of the step [rad/s, numerically t]
 *   Real        w_in       input   [rpm]        -> w_echo  output [rpm]
 *   Real        temp       output  20 + t [degC]
 *   Real        temp_in    input   [K]          -> temp_echo output [K]
 *   Real        length_in  input   [m]          (only there to be connected wrongly)
 *   Integer     level_in   input                -> level    output
 *   Boolean     flag_in    input                -> flag     output
 *   Enumeration gear_in    input   Gear 1..3    -> gear     output
 *   String      text_in    input                -> text     output
 *   String      tag        parameter, tunable (logged at initialisation)
 *   Real        limit      parameter, min 0, max 10
 *   Integer     count      output  steps taken
 *   Integer     end_count  parameter: at the step that makes count == end_count (> 0) the FMU
 *               asks to end the run: doStep returns Discard, fmi2Terminated is true and
 *               fmi2LastSuccessfulTime is t + end_fraction * h
 *   Real        end_fraction parameter, 0..1 (default 1: the step was completed)
 *   Integer     warn_from  parameter: once count >= warn_from (> 0), every fmi2GetReal returns
 *               fmi2Warning (values delivered, a warning logged), which lets the run go on
 *
 * The model description in this folder says canHandleVariableCommunicationStepSize="true";
 * the test fixture also packs the same library with "false".
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

enum { W, W_IN, W_ECHO, TEMP, TEMP_IN, TEMP_ECHO, LENGTH_IN, LIMIT, END_FRACTION, N_REAL };
enum { LEVEL_IN = 20, LEVEL, GEAR_IN, GEAR, COUNT, END_COUNT, WARN_FROM };
enum { FLAG_IN = 40, FLAG };
enum { TEXT_IN = 60, TEXT, TAG };

typedef struct {
    fmi2Real r[N_REAL];
    fmi2Integer level_in, level, gear_in, gear, count, end_count, warn_from;
    fmi2Boolean flag_in, flag, terminated;
    fmi2Real last_time;
    char text_in[256], text[256], tag[256];
    const fmi2CallbackFunctions *cb;
    char *name;
} Instance;

static void say(Instance *inst, fmi2Status status, const char *message) {
    if (inst->cb && inst->cb->logger)
        inst->cb->logger(inst->cb->componentEnvironment, inst->name, status, "log", "%s", message);
}

static void echo(Instance *inst, fmi2Real t) {
    inst->r[W] = t;
    inst->r[W_ECHO] = inst->r[W_IN];
    inst->r[TEMP] = 20.0 + t;
    inst->r[TEMP_ECHO] = inst->r[TEMP_IN];
    inst->level = inst->level_in;
    inst->gear = inst->gear_in;
    inst->flag = inst->flag_in;
    strcpy(inst->text, inst->text_in);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) { return fmi2OK; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    if (type != fmi2CoSimulation) return NULL;
    Instance *inst = calloc(1, sizeof(Instance));
    inst->cb = cb;
    inst->name = strdup(name);
    inst->r[TEMP] = 20.0;
    inst->r[TEMP_IN] = 273.15;
    inst->r[LIMIT] = 1.0;
    inst->r[END_FRACTION] = 1.0;
    inst->gear_in = 1;
    strcpy(inst->text_in, "none");
    strcpy(inst->tag, "edges");
    echo(inst, 0.0);
    return inst;
}
void fmi2FreeInstance(fmi2Component c) { free(((Instance *)c)->name); free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real t0, fmi2Boolean stopDef, fmi2Real stop) {
    ((Instance *)c)->last_time = t0;
    return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *inst = c;
    char line[300];
    snprintf(line, sizeof line, "tag %s", inst->tag);
    say(inst, fmi2OK, line);
    echo(inst, inst->last_time);
    return fmi2OK;
}
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { return fmi2OK; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Instance *inst = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_REAL) return fmi2Error;
        v[i] = inst->r[vr[i]];
    }
    if (inst->warn_from > 0 && inst->count >= inst->warn_from) {
        char line[80];
        snprintf(line, sizeof line, "values read at count %d (warn_from)", (int)inst->count);
        say(inst, fmi2Warning, line);
        return fmi2Warning;
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Instance *inst = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_REAL || vr[i] == W || vr[i] == W_ECHO || vr[i] == TEMP || vr[i] == TEMP_ECHO)
            return fmi2Error;
        inst->r[vr[i]] = v[i];
    }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Instance *inst = c;
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
            case LEVEL_IN: v[i] = inst->level_in; break;
            case LEVEL: v[i] = inst->level; break;
            case GEAR_IN: v[i] = inst->gear_in; break;
            case GEAR: v[i] = inst->gear; break;
            case COUNT: v[i] = inst->count; break;
            case END_COUNT: v[i] = inst->end_count; break;
            case WARN_FROM: v[i] = inst->warn_from; break;
            default: return fmi2Error;
        }
    }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    Instance *inst = c;
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
            case LEVEL_IN: inst->level_in = v[i]; break;
            case GEAR_IN:
                if (v[i] < 1 || v[i] > 3) { say(inst, fmi2Error, "gear out of range"); return fmi2Error; }
                inst->gear_in = v[i]; break;
            case END_COUNT: inst->end_count = v[i]; break;
            case WARN_FROM: inst->warn_from = v[i]; break;
            default: return fmi2Error;
        }
    }
    return fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    Instance *inst = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == FLAG_IN) v[i] = inst->flag_in;
        else if (vr[i] == FLAG) v[i] = inst->flag;
        else return fmi2Error;
    }
    return fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    Instance *inst = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != FLAG_IN) return fmi2Error;
        inst->flag_in = v[i] ? fmi2True : fmi2False;
    }
    return fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    Instance *inst = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == TEXT_IN) v[i] = inst->text_in;
        else if (vr[i] == TEXT) v[i] = inst->text;
        else if (vr[i] == TAG) v[i] = inst->tag;
        else return fmi2Error;
    }
    return fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    Instance *inst = c;
    for (size_t i = 0; i < n; i++) {
        char *target = vr[i] == TEXT_IN ? inst->text_in : vr[i] == TAG ? inst->tag : NULL;
        if (target == NULL || v[i] == NULL) return fmi2Error;
        strncpy(target, v[i], 255);
        target[255] = '\0';
    }
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Instance *inst = c;
    if (inst->terminated) return fmi2Error;
    inst->count++;
    if (inst->end_count > 0 && inst->count == inst->end_count) {
        inst->terminated = fmi2True;
        inst->last_time = t + inst->r[END_FRACTION] * h;
        echo(inst, inst->last_time);
        say(inst, fmi2OK, "end_count reached: asking to end the run");
        return fmi2Discard;
    }
    inst->last_time = t + h;
    echo(inst, t + h);
    return fmi2OK;
}
fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) {
    if (k != fmi2Terminated) return fmi2Discard;
    *v = ((Instance *)c)->terminated;
    return fmi2OK;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    if (k != fmi2LastSuccessfulTime) return fmi2Discard;
    *v = ((Instance *)c)->last_time;
    return fmi2OK;
}

/* Not supported: state handling, derivatives, model exchange, the other status queries. */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) { return fmi2Error; }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { return fmi2Error; }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference a[], size_t na, const fmi2ValueReference b[], size_t nb, const fmi2Real dv[], fmi2Real r[]) { return fmi2Error; }
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], const fmi2Real v[]) { return fmi2Error; }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], fmi2Real v[]) { return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) { return fmi2Discard; }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) { return fmi2Discard; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) { return fmi2Discard; }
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
