/* Mass-spring oscillator test FMU, driven by a force: m v' = F - k x,
 * x' = v. Input F (the force on the mass, effort), outputs x and v (flow);
 * no direct feedthrough. fmi2DoStep integrates with the implicit midpoint
 * rule at a fixed internal step (n = ceil(H / h_int) substeps), which keeps
 * the energy balance exact for this linear system: over a substep,
 * stored(end) - stored(start) = dt F (v0 + v1) / 2, the work the input did,
 * which is added to E_in. So the ledger stored(t) - stored(0) = E_in(t)
 * holds to rounding whatever the master does with F (held over each step).
 *
 * Value references (Real): 0 F (input), 1 x, 2 v, 3 E_in (injected),
 * 4 E_st (stored: m v^2 / 2 + k x^2 / 2) (outputs), 5 m, 6 k (tunable),
 * 7 x0, 8 v0, 9 h_int (fixed parameters).
 */
#define GUID "{5a7c9e1b-3d2f-4a6b-8c0e-1f3a5b7d9c24}"
#define NR 10
static const char CAUSALITY[NR] = {'i', 'o', 'o', 'o', 'o', 'p', 'p', 'f', 'f', 'f'};
static const double START[NR] = {0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1e-3};
#include "unit.h"

static void unit_init(double *r) {
    r[1] = r[7];
    r[2] = r[8];
    r[3] = 0.0;
}
static void unit_outputs(double *r, double time) {
    (void)time;
    r[4] = 0.5 * r[5] * r[2] * r[2] + 0.5 * r[6] * r[1] * r[1];
}
static fmi2Status unit_step(Comp *c, double t, double H) {
    double *r = c->s.r;
    int n = (int)ceil(H / r[9] - 1e-9);
    if (n < 1) n = 1;
    double dt = H / n, m = r[5], k = r[6], F = r[0];
    double beta = k * dt * dt / (4.0 * m);
    for (int i = 0; i < n; i++) {
        double x0 = r[1], v0 = r[2];
        double v1 = (v0 * (1.0 - beta) + dt / m * (F - k * x0)) / (1.0 + beta);
        r[1] = x0 + dt * 0.5 * (v0 + v1);
        r[2] = v1;
        r[3] += dt * F * 0.5 * (v0 + v1);
    }
    c->s.time = t + H;
    return fmi2OK;
}
