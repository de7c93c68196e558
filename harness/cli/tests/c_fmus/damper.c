/* Damper test FMU with compliance (a Maxwell element: spring kd in series
 * with damper d), taking the velocity of what it is attached to and giving
 * the force on it: F' = -kd v - (kd / d) F. Input v (flow), output F
 * (effort); F is a state, so no direct feedthrough. The power into the
 * damper is -F v. fmi2DoStep integrates with the implicit midpoint rule at a
 * fixed internal step, with v held; per substep, with Fm = (F0 + F1) / 2,
 * E_in += -dt Fm v and E_dis += dt Fm^2 / d, and then
 * E_st(end) - E_st(start) = E_in - E_dis over the substep, exactly.
 *
 * Value references (Real): 0 v (input), 1 F, 2 E_in (injected),
 * 3 E_st (stored: F^2 / (2 kd)), 4 E_dis (dissipated) (outputs),
 * 5 d, 6 kd (tunable), 7 F0, 8 h_int (fixed parameters).
 */
#define GUID "{9b1d3f5a-7c2e-4b8d-a0f6-3e5c7a9b1d46}"
#define NR 9
static const char CAUSALITY[NR] = {'i', 'o', 'o', 'o', 'o', 'p', 'p', 'f', 'f'};
static const double START[NR] = {0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 100.0, 0.0, 1e-3};
#include "unit.h"

static void unit_init(double *r) {
    r[1] = r[7];
    r[2] = 0.0;
    r[4] = 0.0;
}
static void unit_outputs(double *r, double time) {
    (void)time;
    r[3] = r[1] * r[1] / (2.0 * r[6]);
}
static fmi2Status unit_step(Comp *c, double t, double H) {
    double *r = c->s.r;
    int n = (int)ceil(H / r[8] - 1e-9);
    if (n < 1) n = 1;
    double dt = H / n, d = r[5], kd = r[6], v = r[0];
    double a = dt * kd / (2.0 * d);
    for (int i = 0; i < n; i++) {
        double F0 = r[1];
        double F1 = (F0 * (1.0 - a) - dt * kd * v) / (1.0 + a);
        double Fm = 0.5 * (F0 + F1);
        r[1] = F1;
        r[2] += -dt * Fm * v;
        r[4] += dt * Fm * Fm / d;
    }
    c->s.time = t + H;
    return fmi2OK;
}
