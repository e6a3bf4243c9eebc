#include "plan_check.h"
#include "libm.h"


#define PLAN_STAGE_NODES 17 /* torque check points per acceleration/deceleration stage */

/* Time of check point i: the Ts/2 grid first, then the stage nodes. */
static double check_time(const Plan *p, long i, long n_grid, double Ts) {
    if (i < n_grid)
        return lm_fmin(0.5 * Ts * (double)i, p->t_end);
    const long m = i - n_grid;
    const long stage = m / PLAN_STAGE_NODES;
    const long j = stage % 2;
    const double u = (double)(m % PLAN_STAGE_NODES) / (PLAN_STAGE_NODES - 1);
    if (stage < 2)
        return p->t_start[j] + u * p->Ta[j];
    return p->t_S2 + u * p->Td[j];
}

void plan_check_torque(const Plan *plan, const double phi[2][N_PHI], const double limit[2],
                       double Ts, PlanTorque *out) {
    const long n_grid = (long)lm_ceil(plan->t_end / (0.5 * Ts)) + 1;
    const long n_check = n_grid + 4L * PLAN_STAGE_NODES;
    out->tau_max[0] = 0.0;
    out->tau_max[1] = 0.0;
    out->joint = -1;
    for (long i = 0; i < n_check; i++) {
        const double t = check_time(plan, i, n_grid, Ts);
        double qd[2], qdd[2], qddd[2], tau[2];
        plan_eval(plan, t, qd, qdd, qddd);
        inverse_dynamics(qd, qdd, qddd, phi, tau);
        for (int j = 0; j < 2; j++) {
            if (fabs(tau[j]) > out->tau_max[j])
                out->tau_max[j] = fabs(tau[j]);
            if (fabs(tau[j]) > limit[j]) {
                out->joint = j;
                out->tau = fabs(tau[j]);
                out->t = t;
                return;
            }
        }
    }
}
