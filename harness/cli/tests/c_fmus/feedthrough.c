/* Feedthrough test FMU, written by hand as "another tool" would export it:
 * one input and one output of each type, each output equal to its input
 * (direct feedthrough). Value references, per type: 0 = input, 1 = output.
 * Strings are copied into memory from the master's allocateMemory.
 */
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"

#define GUID "{0b5d7c2e-1f8a-4c3b-8e6d-9a4f2b1c0d77}"

enum { INSTANTIATED, INIT_MODE, STEP_COMPLETE, TERMINATED };

typedef struct {
    double time;
    int phase;
    double real_in;
    int int_in;
    int bool_in;
    char *string_in;
    char name[128];
    fmi2CallbackFunctions cb;
} Comp;

static fmi2Status fail(Comp *c, const char *fn, const char *why, unsigned vr) {
    c->cb.logger(c->cb.componentEnvironment, c->name, fmi2Error, "logStatusError", "%s: %s (vr %u)", fn, why, vr);
    return fmi2Error;
}

static void set_str(Comp *c, const char *s) {
    if (c->string_in) c->cb.freeMemory(c->string_in);
    size_t n = strlen(s ? s : "") + 1;
    c->string_in = (char *)c->cb.allocateMemory(n, 1);
    if (c->string_in) memcpy(c->string_in, s ? s : "", n);
}

static void defaults(Comp *c) {
    c->time = 0;
    c->phase = INSTANTIATED;
    c->real_in = 0;
    c->int_in = 0;
    c->bool_in = fmi2False;
    set_str(c, "");
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) { (void)c; (void)on; (void)n; (void)cats; return fmi2OK; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    (void)resources; (void)visible; (void)logging;
    if (!cb || !cb->logger || !cb->allocateMemory || !cb->freeMemory) return NULL;
    if (!name) name = "?";
    if (type != fmi2CoSimulation || !guid || strcmp(guid, GUID) != 0) {
        cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError", "fmi2Instantiate: wrong fmuType or GUID");
        return NULL;
    }
    Comp *c = (Comp *)cb->allocateMemory(1, sizeof(Comp));
    if (!c) return NULL;
    c->cb = *cb;
    snprintf(c->name, sizeof c->name, "%s", name);
    c->string_in = NULL;
    defaults(c);
    return c;
}

void fmi2FreeInstance(fmi2Component c_) {
    Comp *c = (Comp *)c_;
    if (!c) return;
    if (c->string_in) c->cb.freeMemory(c->string_in);
    c->cb.freeMemory(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c_, fmi2Boolean a, fmi2Real b, fmi2Real start, fmi2Boolean d, fmi2Real e) {
    (void)a; (void)b; (void)d; (void)e;
    ((Comp *)c_)->time = start;
    return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c_) { ((Comp *)c_)->phase = INIT_MODE; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c_) { ((Comp *)c_)->phase = STEP_COMPLETE; return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c_) { ((Comp *)c_)->phase = TERMINATED; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c_) { defaults((Comp *)c_); return fmi2OK; }

fmi2Status fmi2GetReal(fmi2Component c_, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Comp *c = (Comp *)c_;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] > 1) return fail(c, "fmi2GetReal", "unknown value reference", vr[i]);
        v[i] = c->real_in;
    }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c_, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Comp *c = (Comp *)c_;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] > 1) return fail(c, "fmi2GetInteger", "unknown value reference", vr[i]);
        v[i] = c->int_in;
    }
    return fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c_, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    Comp *c = (Comp *)c_;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] > 1) return fail(c, "fmi2GetBoolean", "unknown value reference", vr[i]);
        v[i] = c->bool_in;
    }
    return fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c_, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    Comp *c = (Comp *)c_;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] > 1) return fail(c, "fmi2GetString", "unknown value reference", vr[i]);
        v[i] = c->string_in;
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c_, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Comp *c = (Comp *)c_;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 0) return fail(c, "fmi2SetReal", "only the input can be set", vr[i]);
        c->real_in = v[i];
    }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c_, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    Comp *c = (Comp *)c_;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 0) return fail(c, "fmi2SetInteger", "only the input can be set", vr[i]);
        c->int_in = v[i];
    }
    return fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c_, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    Comp *c = (Comp *)c_;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 0) return fail(c, "fmi2SetBoolean", "only the input can be set", vr[i]);
        c->bool_in = v[i] ? fmi2True : fmi2False;
    }
    return fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c_, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    Comp *c = (Comp *)c_;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 0) return fail(c, "fmi2SetString", "only the input can be set", vr[i]);
        set_str(c, v[i]);
    }
    return fmi2OK;
}

static fmi2Status unsupported(fmi2Component c, const char *fn) { return fail((Comp *)c, fn, "not supported", 0); }
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; return unsupported(c, "fmi2GetFMUstate"); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { (void)s; return unsupported(c, "fmi2SetFMUstate"); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; return unsupported(c, "fmi2FreeFMUstate"); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) { (void)s; (void)n; return unsupported(c, "fmi2SerializedFMUstateSize"); }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { (void)s; (void)b; (void)n; return unsupported(c, "fmi2SerializeFMUstate"); }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) { (void)s; (void)b; (void)n; return unsupported(c, "fmi2DeSerializeFMUstate"); }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference k[],
                                        size_t nk, const fmi2Real dk[], fmi2Real du[]) {
    (void)u; (void)nu; (void)k; (void)nk; (void)dk; (void)du;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], const fmi2Real v[]) {
    (void)vr; (void)n; (void)o; (void)v;
    return unsupported(c, "fmi2SetRealInputDerivatives");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], fmi2Real v[]) {
    (void)vr; (void)n; (void)o; (void)v;
    return unsupported(c, "fmi2GetRealOutputDerivatives");
}

fmi2Status fmi2DoStep(fmi2Component c_, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Comp *c = (Comp *)c_;
    (void)noSetPrior;
    if (c->phase != STEP_COMPLETE) return fail(c, "fmi2DoStep", "not initialized", 0);
    c->time = t + h;
    return fmi2OK;
}
fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep"); }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) { (void)c; (void)s; (void)v; return fmi2Discard; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) { (void)c; (void)s; (void)v; return fmi2Discard; }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) { (void)c; (void)s; (void)v; return fmi2Discard; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) { (void)c; (void)s; (void)v; return fmi2Discard; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) { (void)c; (void)s; (void)v; return fmi2Discard; }
