/* Dahlquist test FMU, written by hand as "another tool" would export it.
 *
 *   x' = -k x,  x(0) = x0
 *
 * fmi2DoStep integrates with explicit Euler at a fixed internal step: a
 * communication step H is split into n = ceil(H / h_int) equal substeps
 * dt = H / n, each doing x = x * (1 - k dt). So with H a multiple of h_int,
 * after m steps x = x0 (1 - k h_int)^(m n), computed by exactly this
 * recurrence (the tests repeat it in Rust and compare bit for bit; build
 * with -ffp-contract=off).
 *
 * Value references (Real): 0 x (output), 1 k (tunable parameter),
 * 2 x0 (fixed parameter), 3 h_int (fixed parameter).
 * State machine: instantiated -> initialization mode -> step complete ->
 * terminated; a call in the wrong phase is logged and returns fmi2Error.
 * FMU state get/set/serialize is supported (canGetAndSetFMUstate).
 * Variants for the tests of the harness: -DOMIT_DOSTEP leaves fmi2DoStep
 * out (a missing symbol), -DNO_GUID_CHECK accepts any GUID, -DCRASH_ON_STEP
 * dereferences NULL in fmi2DoStep (validate must survive it), -DHANG_ON_STEP
 * loops forever in fmi2DoStep, -DCONSTRUCTOR_MARKER creates the file named by
 * $DAHLQUIST_MARKER when the library is loaded (a constructor: `harness info`
 * must not run it).
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"

#define GUID "{6f3b2a1e-0d4c-4b8e-9a57-2c1d0e9f8a11}"

#ifdef CONSTRUCTOR_MARKER
#include <stdlib.h>
__attribute__((constructor)) static void mark_loaded(void) {
    const char *path = getenv("DAHLQUIST_MARKER");
    if (path) {
        FILE *f = fopen(path, "w");
        if (f) fclose(f);
    }
}
#endif

enum { INSTANTIATED, INIT_MODE, STEP_COMPLETE, TERMINATED };

typedef struct {
    double time, x, k, x0, h_int;
    int phase;
} State;

typedef struct {
    State s;
    char name[128];
    fmi2CallbackFunctions cb;
    int logging;
} Comp;

static void defaults(State *s) {
    s->time = 0.0;
    s->x = 1.0;
    s->k = 1.0;
    s->x0 = 1.0;
    s->h_int = 0.01;
    s->phase = INSTANTIATED;
}

#define LOG(c, status, category, ...) \
    (c)->cb.logger((c)->cb.componentEnvironment, (c)->name, status, category, __VA_ARGS__)

static fmi2Status fail(Comp *c, const char *fn, const char *why) {
    LOG(c, fmi2Error, "logStatusError", "%s: %s", fn, why);
    return fmi2Error;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    (void)n; (void)cats;
    ((Comp *)c)->logging = on;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    (void)resources; (void)visible;
    if (!cb || !cb->logger || !cb->allocateMemory || !cb->freeMemory) return NULL;
    if (!name) name = "?";
    if (type != fmi2CoSimulation) {
        cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError", "fmi2Instantiate: Co-Simulation only");
        return NULL;
    }
#ifndef NO_GUID_CHECK
    if (!guid || strcmp(guid, GUID) != 0) {
        cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
                   "fmi2Instantiate: wrong GUID %s (expected %s)", guid ? guid : "NULL", GUID);
        return NULL;
    }
#endif
    Comp *c = (Comp *)cb->allocateMemory(1, sizeof(Comp));
    if (!c) return NULL;
    defaults(&c->s);
    snprintf(c->name, sizeof c->name, "%s", name);
    c->cb = *cb;
    c->logging = logging;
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
    if (!(c->s.h_int > 0)) return fail(c, "fmi2ExitInitializationMode", "h_int must be > 0");
    c->s.x = c->s.x0;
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
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
        case 0: v[i] = c->s.phase == STEP_COMPLETE || c->s.phase == TERMINATED ? c->s.x : c->s.x0; break;
        case 1: v[i] = c->s.k; break;
        case 2: v[i] = c->s.x0; break;
        case 3: v[i] = c->s.h_int; break;
        default: return fail(c, "fmi2GetReal", "unknown value reference");
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c_, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Comp *c = (Comp *)c_;
    for (size_t i = 0; i < n; i++) {
        int before_init = c->s.phase == INSTANTIATED || c->s.phase == INIT_MODE;
        switch (vr[i]) {
        case 1: c->s.k = v[i]; break;
        case 2: if (!before_init) return fail(c, "fmi2SetReal", "x0 is fixed"); c->s.x0 = v[i]; break;
        case 3: if (!before_init) return fail(c, "fmi2SetReal", "h_int is fixed"); c->s.h_int = v[i]; break;
        case 0: return fail(c, "fmi2SetReal", "x is an output");
        default: return fail(c, "fmi2SetReal", "unknown value reference");
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    (void)vr; (void)v;
    return n == 0 ? fmi2OK : fail((Comp *)c, "fmi2GetInteger", "no Integer variables");
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    (void)vr; (void)v;
    return n == 0 ? fmi2OK : fail((Comp *)c, "fmi2GetBoolean", "no Boolean variables");
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    (void)vr; (void)v;
    return n == 0 ? fmi2OK : fail((Comp *)c, "fmi2GetString", "no String variables");
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    (void)vr; (void)v;
    return n == 0 ? fmi2OK : fail((Comp *)c, "fmi2SetInteger", "no Integer variables");
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    (void)vr; (void)v;
    return n == 0 ? fmi2OK : fail((Comp *)c, "fmi2SetBoolean", "no Boolean variables");
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    (void)vr; (void)v;
    return n == 0 ? fmi2OK : fail((Comp *)c, "fmi2SetString", "no String variables");
}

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
    return fail((Comp *)c, "fmi2SetRealInputDerivatives", "no inputs");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], fmi2Real v[]) {
    (void)vr; (void)n; (void)o; (void)v;
    return fail((Comp *)c, "fmi2GetRealOutputDerivatives", "not provided (maxOutputDerivativeOrder = 0)");
}

#ifndef OMIT_DOSTEP
fmi2Status fmi2DoStep(fmi2Component c_, fmi2Real t, fmi2Real H, fmi2Boolean noSetPrior) {
    Comp *c = (Comp *)c_;
    (void)noSetPrior;
#ifdef CRASH_ON_STEP
    *(volatile int *)0 = 0;
#endif
#ifdef HANG_ON_STEP
    for (volatile int spin = 1; spin;) {
    }
#endif
    if (c->s.phase != STEP_COMPLETE) return fail(c, "fmi2DoStep", "not allowed before fmi2ExitInitializationMode");
    if (fabs(t - c->s.time) > 1e-9 * (1.0 + fabs(t))) {
        LOG(c, fmi2Error, "logStatusError", "fmi2DoStep: currentCommunicationPoint %.17g is not the FMU's time %.17g", t, c->s.time);
        return fmi2Error;
    }
    if (!(H > 0)) return fail(c, "fmi2DoStep", "the step size must be > 0");
#ifdef WARN_ON_STEP
    LOG(c, fmi2Warning, "logStatusWarning", "fmi2DoStep: a warning at t = %g", t);
#endif
    int n = (int)ceil(H / c->s.h_int - 1e-9);
    if (n < 1) n = 1;
    double dt = H / n;
    for (int i = 0; i < n; i++) c->s.x = c->s.x * (1.0 - c->s.k * dt);
    c->s.time = t + H;
    if (c->logging) LOG(c, fmi2OK, "logEvents", "step to t = %g: x = %g", c->s.time, c->s.x);
    return fmi2OK;
}
#endif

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
