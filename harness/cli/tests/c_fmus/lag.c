/* First-order lag test FMU: x' = (u - x) / tau, x(0) = x0, integrated in
 * fmi2DoStep with explicit Euler at a fixed internal step: a communication
 * step H is split into n = ceil(H / h_int) substeps dt = H / n, each doing
 * x = x + dt (u - x) / tau. With u constant and H a multiple of h_int,
 * x_m = u + (x0 - u) (1 - h_int / tau)^m after m substeps.
 *
 * A communication step larger than h_max is refused with fmi2Discard, after
 * integrating as far as h_max (as a solver that gives up would):
 * fmi2LastSuccessfulTime tells how far. The master must restore the state
 * saved before the step and retry with a smaller one. Steps that start
 * before t_strict are taken whatever their size.
 *
 * Value references (Real): 0 u (input), 1 x (output), 2 tau (tunable),
 * 3 x0, 4 h_int, 5 h_max, 6 t_strict (fixed parameters).
 */
#define GUID "{8e2d4a6c-1b3f-4d5e-a7c9-2f4b6d8e0a35}"
#define NR 7
static const char CAUSALITY[NR] = {'i', 'o', 'p', 'f', 'f', 'f', 'f'};
static const double START[NR] = {0.0, 0.0, 1.0, 0.0, 0.01, 1e300, 0.0};
#include "unit.h"

static void unit_init(double *r) { r[1] = r[3]; }
static void unit_outputs(double *r, double time) { (void)r; (void)time; }

static void integrate(State *s, double H) {
    double *r = s->r;
    int n = (int)ceil(H / r[4] - 1e-9);
    if (n < 1) n = 1;
    double dt = H / n;
    for (int i = 0; i < n; i++) r[1] = r[1] + dt * (r[0] - r[1]) / r[2];
}

static fmi2Status unit_step(Comp *c, double t, double H) {
    double h_max = c->s.r[5];
    if (t >= c->s.r[6] - 1e-12 && H > h_max * (1.0 + 1e-12)) {
        integrate(&c->s, h_max);
        c->s.time = t + h_max;
        LOG(c, fmi2Discard, "logStatusDiscard", "fmi2DoStep: a step of %g s is more than h_max = %g s; integrated to t = %g s", H, h_max, c->s.time);
        return fmi2Discard;
    }
    integrate(&c->s, H);
    c->s.time = t + H;
    return fmi2OK;
}
