#include "control.h"

#include <math.h>

double sgn(double x) { return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0); }

void regressors(const double q[2], const double q_dot[2], const double qr_ddot[2], double zeta[2][N_PHI]) {
    const double s = sin(q[1] - q[0]), c = cos(q[1] - q[0]);
    const double rel = q_dot[1] - q_dot[0];
    zeta[0][0] = c * qr_ddot[1] - s * q_dot[1] * q_dot[1];
    zeta[0][1] = qr_ddot[0];
    zeta[0][2] = cos(q[0]);
    zeta[0][3] = q_dot[0];
    zeta[0][4] = sgn(q_dot[0]);
    zeta[1][0] = c * qr_ddot[0] + s * q_dot[0] * q_dot[0];
    zeta[1][1] = qr_ddot[1];
    zeta[1][2] = cos(q[1]);
    zeta[1][3] = rel;
    zeta[1][4] = sgn(rel);
}

static double dot5(const double a[N_PHI], const double b[N_PHI]) {
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] + a[4] * b[4];
}

static void errors(const ControlGains *g, const double qd[2], const double qd_dot[2], const double q[2], const double q_dot[2], ControlOutput *out) {
    for (int j = 0; j < 2; j++) {
        out->e[j] = qd[j] - q[j];
        out->e_dot[j] = qd_dot[j] - q_dot[j];
        out->tau_f[j] = g->KD[j] * (out->e_dot[j] + g->Lambda[j] * out->e[j]);
    }
}

static void saturate(const ControlGains *g, ControlOutput *out) {
    out->saturated = 0;
    out->nonfinite = 0;
    for (int j = 0; j < 2; j++) {
        const double t = out->tau_unsat[j], m = g->tau_max[j];
        if (isnan(t)) { out->tau[j] = 0.0; out->saturated |= 1 << j; out->nonfinite |= 1 << j; } /* never output NaN */
        else if (t > m) { out->tau[j] = m; out->saturated |= 1 << j; }
        else if (t < -m) { out->tau[j] = -m; out->saturated |= 1 << j; }
        else out->tau[j] = t;
    }
}

void control_adaptive(const ControlGains *g, const double qd[2], const double qd_dot[2], const double qd_ddot[2],
                      const double q[2], const double q_dot[2], double phi[2][N_PHI], int estimate, ControlOutput *out) {
    double qr_ddot[2], zeta[2][N_PHI];
    errors(g, qd, qd_dot, q, q_dot, out);
    for (int j = 0; j < 2; j++) qr_ddot[j] = qd_ddot[j] + g->Lambda[j] * out->e_dot[j];
    regressors(q, q_dot, qr_ddot, zeta);
    out->update_rejected = 0;
    if (estimate) {
        const double diff = phi[0][0] - phi[1][0]; /* from phi(k-1) */
        double next[2][N_PHI];
        int finite = 1;
        for (int j = 0; j < 2; j++)
            for (int i = 0; i < N_PHI; i++) next[j][i] = phi[j][i] + 2.0 * g->gamma[j][i] * zeta[j][i] * out->tau_f[j];
        next[0][0] -= g->gamma[0][0] * g->lambda_pen[0] * diff / 2.0;
        next[1][0] += g->gamma[1][0] * g->lambda_pen[1] * diff / 2.0;
        for (int j = 0; j < 2; j++)
            for (int i = 0; i < N_PHI; i++) finite &= isfinite(next[j][i]) != 0;
        if (finite) {
            for (int j = 0; j < 2; j++)
                for (int i = 0; i < N_PHI; i++) phi[j][i] = next[j][i];
        } else {
            out->update_rejected = 1; /* absurd (finite) inputs: an overflow must not poison the estimates */
        }
    }
    for (int j = 0; j < 2; j++) out->tau_unsat[j] = dot5(zeta[j], phi[j]) + out->tau_f[j];
    saturate(g, out);
}

void inverse_dynamics(const double q[2], const double q_dot[2], const double q_ddot[2], const double phi[][N_PHI], double tau[2]) {
    double zeta[2][N_PHI];
    regressors(q, q_dot, q_ddot, zeta);
    for (int j = 0; j < 2; j++) tau[j] = dot5(zeta[j], phi[j]);
}

void control_nominal(const ControlGains *g, const double qd[2], const double qd_dot[2], const double qd_ddot[2],
                     const double q[2], const double q_dot[2], const double phi_nom[2][N_PHI], ControlOutput *out) {
    double tau_id[2];
    errors(g, qd, qd_dot, q, q_dot, out);
    inverse_dynamics(qd, qd_dot, qd_ddot, phi_nom, tau_id);
    for (int j = 0; j < 2; j++) out->tau_unsat[j] = tau_id[j] + out->tau_f[j];
    saturate(g, out);
}

double penalty_factor(const ControlGains *g) {
    return (g->gamma[0][0] * g->lambda_pen[0] + g->gamma[1][0] * g->lambda_pen[1]) / 2.0;
}
