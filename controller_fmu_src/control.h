/* Controller maths (paper Sec. 2, Eq. 3, 5, 10-14; docs/design.md section 3). Plain C on plain structs. */
#ifndef THROW_CONTROL_H
#define THROW_CONTROL_H

#define N_PHI 5 /* per joint: [M12, Mjj, Mgj, Dj, Fj] */

typedef struct {
    double Lambda[2], KD[2];
    double gamma[2][N_PHI];
    double lambda_pen[2];
    double tau_max[2];
} ControlGains;

typedef struct {
    double e[2], e_dot[2];
    double tau_f[2];
    double tau_unsat[2], tau[2];
    int saturated;         /* bit j set: joint j saturated (a NaN demand counts, its output is 0) */
    int nonfinite;         /* bit j set: joint j's torque demand was NaN (absurd inputs); output 0 */
    int update_rejected;   /* the estimate update would have made an estimate non-finite: kept phi(k-1) */
} ControlOutput;

double sgn(double x); /* sgn(0) = 0 */

/* Per-joint regressors zeta_j(q, q', qr'') of Eq. 10 (docs/paper.md section 2). */
void regressors(const double q[2], const double q_dot[2], const double qr_ddot[2], double zeta[2][N_PHI]);

/* One sample of the proposed controller (Eq. 11-14). phi is updated in place when `estimate` is
   nonzero (penalty gradient from the previous estimates), then tau = zeta . phi + tau_f, saturated.
   An update that would make any estimate non-finite is not applied (out->update_rejected). */
void control_adaptive(const ControlGains *gains, const double qd[2], const double qd_dot[2], const double qd_ddot[2],
                      const double q[2], const double q_dot[2], double phi[2][N_PHI], int estimate, ControlOutput *out);

/* Nominal compensator (Eq. 3 + 5): tau = zeta(qd, qd', qd'') . phi_nom + tau_f, saturated. */
void control_nominal(const ControlGains *gains, const double qd[2], const double qd_dot[2], const double qd_ddot[2],
                     const double q[2], const double q_dot[2], const double phi_nom[2][N_PHI], ControlOutput *out);

/* Rigid-model torque Y(q, q', q'') phi (Eq. 2/3), used for the torque check of the plan. */
void inverse_dynamics(const double q[2], const double q_dot[2], const double q_ddot[2], const double phi[][N_PHI], double tau[2]);

/* Penalty stability factor (gamma_11 lambda_1 + gamma_21 lambda_2)/2; the M12 difference is scaled by 1 - it per sample. */
double penalty_factor(const ControlGains *gains);

#endif
