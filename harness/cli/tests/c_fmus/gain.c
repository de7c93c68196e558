/* Gain test FMU: y = k u + c + r t, with direct feedthrough from u to y,
 * no state besides time. Value references (Real): 0 u (input), 1 y (output),
 * 2 k, 3 c, 4 r (tunable parameters). Two coupled in a loop,
 * y1 = k1 y2 + c1 + r1 t, y2 = k2 y1 + c2 + r2 t, form an algebraic loop
 * with the solution y1 = (k1 (c2 + r2 t) + c1 + r1 t) / (1 - k1 k2).
 */
#define GUID "{3c1f5e2a-7b4d-4e8a-9c61-0d2e4f6a8b13}"
#define NR 5
static const char CAUSALITY[NR] = {'i', 'o', 'p', 'p', 'p'};
static const double START[NR] = {0.0, 0.0, 1.0, 0.0, 0.0};
#include "unit.h"

static void unit_init(double *r) { (void)r; }
static void unit_outputs(double *r, double time) { r[1] = r[2] * r[0] + r[3] + r[4] * time; }
static fmi2Status unit_step(Comp *c, double t, double H) {
    c->s.time = t + H;
    return fmi2OK;
}
