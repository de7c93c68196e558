/* The FMI 2.0 Co-Simulation boilerplate of the small Real-only test units
 * (gain, lag, osc, damper), written by hand as "another tool" would export
 * them. A unit defines, before including this file:
 *
 *   GUID                      its GUID string
 *   NR                        number of Real variables (value references 0 .. NR-1)
 *   CAUSALITY[NR]             'i' input, 'o' output, 'p' tunable parameter,
 *                             'f' fixed parameter, 'l' local
 *   START[NR]                 start values
 *   unit_init(r)              states from parameters (initialization mode
 *                             and fmi2ExitInitializationMode)
 *   unit_outputs(r, time)     outputs from states, inputs and time (before
 *                             every fmi2GetReal: direct feedthrough)
 *   unit_step(c, t, H)        integrate over [t, t+H]; returns fmi2OK,
 *                             fmi2Discard (after logging why) or fmi2Error,
 *                             and sets c->s.time to how far it got
 *
 * FMU state get/set/serialize copy the State struct (canGetAndSetFMUstate
 * is declared, or not, in the model description). A call in the wrong
 * phase, or setting an output, is logged and returns fmi2Error.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"

enum { INSTANTIATED, INIT_MODE, STEP_COMPLETE, TERMINATED };

typedef struct {
    double r[NR];
    double time;
    int phase;
} State;

typedef struct {
    State s;
    char name[128];
    fmi2CallbackFunctions cb;
} Comp;

#define LOG(c, status, category, ...) (c)->cb.logger((c)->cb.componentEnvironment, (c)->name, status, category, __VA_ARGS__)

static void unit_init(double *r);
static void unit_outputs(double *r, double time);
static fmi2Status unit_step(Comp *c, double t, double H);

static fmi2Status fail(Comp *c, const char *fn, const char *why) {
    LOG(c, fmi2Error, "logStatusError", "%s: %s", fn, why);
    return fmi2Error;
}

static void defaults(State *s) {
    memcpy(s->r, START, sizeof s->r);
    s->time = 0.0;
    s->phase = INSTANTIATED;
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
    defaults(&c->s);
    snprintf(c->name, sizeof c->name, "%s", name);
    c->cb = *cb;
    return c;
}

void fmi2FreeInstance(fmi2Component c) {
    if (c) ((Comp *)c)->cb.freeMemory(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c_, fmi2Boolean tolDef, fmi2Real tol, fmi2Real start, fmi2Boolean stopDef, fmi2Real stop) {
    Comp *c = (Comp *)c_;
    (void)tolDef; (void)tol; (void)stopDef; (void)stop;
    if (c->s.phase != INSTANTIATED) return fail(c, "fmi2SetupExperiment", "only allowed after fmi2Instantiate");
    c->s.time = start;
    return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c_) {
    Comp *c = (Comp *)c_;
    if (c->s.phase != INSTANTIATED) return fail(c, "fmi2EnterInitializationMode", "not allowed now");
    c->s.phase = INIT_MODE;
    return fmi2OK;
}
fmi2Status fmi2ExitInitializationMode(fmi2Component c_) {
    Comp *c = (Comp *)c_;
    if (c->s.phase != INIT_MODE) return fail(c, "fmi2ExitInitializationMode", "not in initialization mode");
    unit_init(c->s.r);
    c->s.phase = STEP_COMPLETE;
    return fmi2OK;
}
fmi2Status fmi2Terminate(fmi2Component c_) {
    Comp *c = (Comp *)c_;
    if (c->s.phase != STEP_COMPLETE) return fail(c, "fmi2Terminate", "not initialized");
    c->s.phase = TERMINATED;
    return fmi2OK;
}
fmi2Status fmi2Reset(fmi2Component c_) {
    defaults(&((Comp *)c_)->s);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c_, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Comp *c = (Comp *)c_;
    if (c->s.phase == INIT_MODE) unit_init(c->s.r);
    unit_outputs(c->s.r, c->s.time);
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= NR) return fail(c, "fmi2GetReal", "unknown value reference");
        v[i] = c->s.r[vr[i]];
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c_, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Comp *c = (Comp *)c_;
    int before_init = c->s.phase == INSTANTIATED || c->s.phase == INIT_MODE;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= NR) return fail(c, "fmi2SetReal", "unknown value reference");
        char k = CAUSALITY[vr[i]];
        if (k == 'o' || k == 'l') return fail(c, "fmi2SetReal", "an output or local variable cannot be set");
        if (k == 'f' && !before_init) return fail(c, "fmi2SetReal", "a fixed parameter is set only before initialization ends");
        c->s.r[vr[i]] = v[i];
    }
    return fmi2OK;
}

#define NO_TYPE(fn, T, what) \
    fmi2Status fn(fmi2Component c, const fmi2ValueReference vr[], size_t n, T v[]) { \
        (void)vr; (void)v; \
        return n == 0 ? fmi2OK : fail((Comp *)c, #fn, "no " what " variables"); \
    }
NO_TYPE(fmi2GetInteger, fmi2Integer, "Integer")
NO_TYPE(fmi2GetBoolean, fmi2Boolean, "Boolean")
NO_TYPE(fmi2GetString, fmi2String, "String")
NO_TYPE(fmi2SetInteger, const fmi2Integer, "Integer")
NO_TYPE(fmi2SetBoolean, const fmi2Boolean, "Boolean")
NO_TYPE(fmi2SetString, const fmi2String, "String")

fmi2Status fmi2GetFMUstate(fmi2Component c_, fmi2FMUstate *state) {
    Comp *c = (Comp *)c_;
    if (!*state) *state = c->cb.allocateMemory(1, sizeof(State));
    if (!*state) return fail(c, "fmi2GetFMUstate", "out of memory");
    memcpy(*state, &c->s, sizeof(State));
    return fmi2OK;
}
fmi2Status fmi2SetFMUstate(fmi2Component c_, fmi2FMUstate state) {
    Comp *c = (Comp *)c_;
    if (!state) return fail(c, "fmi2SetFMUstate", "state is NULL");
    memcpy(&c->s, state, sizeof(State));
    return fmi2OK;
}
fmi2Status fmi2FreeFMUstate(fmi2Component c_, fmi2FMUstate *state) {
    Comp *c = (Comp *)c_;
    if (state && *state) {
        c->cb.freeMemory(*state);
        *state = NULL;
    }
    return fmi2OK;
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    (void)c; (void)state;
    *size = sizeof(State);
    return fmi2OK;
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    if (size < sizeof(State)) return fail((Comp *)c, "fmi2SerializeFMUstate", "buffer too small");
    memcpy(bytes, state, sizeof(State));
    return fmi2OK;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c_, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    Comp *c = (Comp *)c_;
    if (size != sizeof(State)) return fail(c, "fmi2DeSerializeFMUstate", "wrong size");
    if (!*state) *state = c->cb.allocateMemory(1, sizeof(State));
    if (!*state) return fail(c, "fmi2DeSerializeFMUstate", "out of memory");
    memcpy(*state, bytes, sizeof(State));
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference k[],
                                        size_t nk, const fmi2Real dk[], fmi2Real du[]) {
    (void)u; (void)nu; (void)k; (void)nk; (void)dk; (void)du;
    return fail((Comp *)c, "fmi2GetDirectionalDerivative", "not provided");
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], const fmi2Real v[]) {
    (void)vr; (void)n; (void)o; (void)v;
    return fail((Comp *)c, "fmi2SetRealInputDerivatives", "inputs are held (canInterpolateInputs = false)");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], fmi2Real v[]) {
    (void)vr; (void)n; (void)o; (void)v;
    return fail((Comp *)c, "fmi2GetRealOutputDerivatives", "not provided (maxOutputDerivativeOrder = 0)");
}

fmi2Status fmi2DoStep(fmi2Component c_, fmi2Real t, fmi2Real H, fmi2Boolean noSetPrior) {
    Comp *c = (Comp *)c_;
    (void)noSetPrior;
    if (c->s.phase != STEP_COMPLETE) return fail(c, "fmi2DoStep", "not allowed before fmi2ExitInitializationMode");
    if (fabs(t - c->s.time) > 1e-9 * (1.0 + fabs(t))) {
        LOG(c, fmi2Error, "logStatusError", "fmi2DoStep: currentCommunicationPoint %.17g is not the FMU's time %.17g", t, c->s.time);
        return fmi2Error;
    }
    if (!(H > 0)) return fail(c, "fmi2DoStep", "the step size must be > 0");
    return unit_step(c, t, H);
}

fmi2Status fmi2CancelStep(fmi2Component c) { return fail((Comp *)c, "fmi2CancelStep", "steps are synchronous"); }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) { (void)c; (void)s; (void)v; return fmi2Discard; }
fmi2Status fmi2GetRealStatus(fmi2Component c_, const fmi2StatusKind s, fmi2Real *v) {
    Comp *c = (Comp *)c_;
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *v = c->s.time;
    return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) { (void)c; (void)s; (void)v; return fmi2Discard; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) { (void)c; (void)s; (void)v; return fmi2Discard; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) { (void)c; (void)s; (void)v; return fmi2Discard; }
