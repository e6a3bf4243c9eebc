#include "observer.h"

#include <stdio.h>
#include <string.h>

#include "finite.h"
#include "linalg.h"
#include "libm.h"

/* Noise model of the observer design (docs/design.md, "Belt-aware prediction"): white torque
   noise on link 1, link 2 and the rotor (N m sqrt(s)), a random walk of the two bias torques
   (N m / sqrt(s)) that stand for the rigid model's error, and the encoder angle noise (rad). */
static const double OBS_TORQUE_SD[3] = { 1.0, 1.0, 0.1 };
static const double OBS_BIAS_SD = 100.0;
static const double OBS_ENCODER_SD = 2e-5;
static const double OBS_RICCATI_TOL = 1e-12;

typedef struct {
    double M11, m12, J2, det;  /* link mass matrix [[M11, m12], [m12, J2]] and its determinant */
} LinkMass;

static int link_mass(const FlexModel *m, double c, LinkMass *lm) {
    lm->M11 = m->phi[0][1];
    lm->m12 = 0.5 * (m->phi[0][0] + m->phi[1][0]) * c;
    lm->J2 = m->phi[1][1] - m->J_rotor;
    lm->det = lm->M11 * lm->J2 - lm->m12 * lm->m12;
    return lm->M11 > 0.0 && lm->J2 > 0.0 && lm->det > 0.0 && m->J_rotor > 0.0 &&
           num_is_finite(lm->det);
}

int flex_derivative(const FlexModel *m, const double x[OBS_NX], const double tau[2],
                    double xdot[FLEX_NX]) {
    const double s = lm_sin(x[FX_TH2] - x[FX_TH1]);
    const double c = lm_cos(x[FX_TH2] - x[FX_TH1]);
    LinkMass lm;
    if (!link_mass(m, c, &lm)) {
        return 0;
    }
    const double M12 = 0.5 * (m->phi[0][0] + m->phi[1][0]);
    const double w1 = x[FX_W1];
    const double w2 = x[FX_W2];
    const double rel = w2 - w1;
    const double belt = m->k_belt * (x[FX_PHI] - x[FX_TH2]) + m->d_belt * (x[FX_WPHI] - w2);
    /* the elbow's friction; its reaction acts on link 1 */
    const double elbow = m->phi[1][3] * rel + m->phi[1][4] * sgn(rel);
    const double g1 = tau[0] + M12 * s * w2 * w2 - m->phi[0][3] * w1 - m->phi[0][4] * sgn(w1)
                      - m->phi[0][2] * lm_cos(x[FX_TH1]) + elbow + x[FX_F1];
    const double g2 = belt - M12 * s * w1 * w1 - elbow - m->phi[1][2] * lm_cos(x[FX_TH2])
                      + x[FX_F2];
    xdot[FX_TH1] = w1;
    xdot[FX_TH2] = w2;
    xdot[FX_PHI] = x[FX_WPHI];
    xdot[FX_W1] = (lm.J2 * g1 - lm.m12 * g2) / lm.det;
    xdot[FX_W2] = (lm.M11 * g2 - lm.m12 * g1) / lm.det;
    xdot[FX_WPHI] = (tau[1] - belt) / m->J_rotor;
    for (int i = 0; i < FLEX_NX; i++) {
        if (!num_is_finite(xdot[i])) {
            return 0;
        }
    }
    return 1;
}

int flex_substeps(const FlexModel *m, double dt) {
    LinkMass lm;
    if (!(dt > 0.0) || !link_mass(m, 1.0, &lm) || !(m->k_belt > 0.0) || !(m->d_belt >= 0.0)) {
        return 0;
    }
    /* the belt mode of the stiffest configuration (|cos| = 1): k (M^-1)_22 + k / J_rotor */
    const double chi = lm.M11 / lm.det + 1.0 / m->J_rotor;
    const double rho = lm_sqrt(m->k_belt * chi) + m->d_belt * chi;
    const double n = lm_ceil(rho * dt / FLEX_STEP_RHO);
    if (!(n <= FLEX_MAX_SUBSTEPS)) {
        return 0;
    }
    return n < 1.0 ? 1 : (int)n;
}

static void axpy(double *y, const double *x, const double *d, double a) {
    for (int i = 0; i < FLEX_NX; i++) {
        y[i] = x[i] + a * d[i];
    }
}

static int rk4_step(const FlexModel *m, double x[OBS_NX], const double tau[2], double h,
                    const double k1[FLEX_NX]) {
    double k2[FLEX_NX], k3[FLEX_NX], k4[FLEX_NX], y[OBS_NX];
    y[FX_F1] = x[FX_F1];
    y[FX_F2] = x[FX_F2];
    axpy(y, x, k1, 0.5 * h);
    if (!flex_derivative(m, y, tau, k2)) {
        return 0;
    }
    axpy(y, x, k2, 0.5 * h);
    if (!flex_derivative(m, y, tau, k3)) {
        return 0;
    }
    axpy(y, x, k3, h);
    if (!flex_derivative(m, y, tau, k4)) {
        return 0;
    }
    for (int i = 0; i < FLEX_NX; i++) {
        x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    return 1;
}

int flex_propagate(const FlexModel *m, double x[OBS_NX], const double tau[2], double dt,
                   FlexTrajectory *traj) {
    double y[OBS_NX], d[FLEX_NX];
    const int n = flex_substeps(m, dt);
    if (n == 0) {
        return 0;
    }
    const double h = dt / n;
    memcpy(y, x, sizeof y);
    for (int i = 0; i <= n; i++) {
        if (!flex_derivative(m, y, tau, d)) {
            return 0;
        }
        if (traj) {
            memcpy(traj->x[i], y, sizeof traj->x[i]);
            memcpy(traj->xdot[i], d, sizeof traj->xdot[i]);
        }
        if (i < n && !rk4_step(m, y, tau, h, d)) {
            return 0;
        }
    }
    if (traj) {
        traj->n = n;
        traj->h = h;
    }
    memcpy(x, y, sizeof y);
    return 1;
}

void flex_trajectory_eval(const FlexTrajectory *traj, double u, double state[FLEX_NX]) {
    const double h = traj->h;
    double r = (h > 0.0) ? u / h : 0.0;
    if (!(r > 0.0)) {
        r = 0.0;
    }
    if (r > traj->n) {
        r = traj->n;
    }
    int i = (int)lm_floor(r);
    if (i >= traj->n) {
        i = traj->n > 0 ? traj->n - 1 : 0;
    }
    if (traj->n == 0) {
        memcpy(state, traj->x[0], sizeof(double) * FLEX_NX);
        return;
    }
    const double s = r - i;
    const double s2 = s * s;
    const double s3 = s2 * s;
    const double h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
    const double h10 = s3 - 2.0 * s2 + s;
    const double h01 = -2.0 * s3 + 3.0 * s2;
    const double h11 = s3 - s2;
    for (int j = 0; j < FLEX_NX; j++) {
        state[j] = h00 * traj->x[i][j] + h10 * h * traj->xdot[i][j]
                   + h01 * traj->x[i + 1][j] + h11 * h * traj->xdot[i + 1][j];
    }
}

/* Continuous linear model of the observer design: A (OBS_NX^2) and the torque-noise map
   Minv (3 x 3, the inverse of the flexible mass matrix). */
static void linear_model(const FlexModel *m, const LinkMass *lm, double A[OBS_NX * OBS_NX],
                         double Minv[9]) {
    static const double S[3] = { 0.0, 1.0, -1.0 }; /* the belt acts on theta2 - phi_m2 */
    memset(Minv, 0, sizeof(double) * 9);
    Minv[0] = lm->J2 / lm->det;
    Minv[1] = -lm->m12 / lm->det;
    Minv[3] = Minv[1];
    Minv[4] = lm->M11 / lm->det;
    Minv[8] = 1.0 / m->J_rotor;
    memset(A, 0, sizeof(double) * OBS_NX * OBS_NX);
    for (int i = 0; i < 3; i++) {
        A[i * OBS_NX + 3 + i] = 1.0;
        const double ms = Minv[i * 3 + 1] * S[1] + Minv[i * 3 + 2] * S[2]; /* (Minv S)_i */
        for (int j = 0; j < 3; j++) {
            A[(3 + i) * OBS_NX + j] = -m->k_belt * ms * S[j];
            A[(3 + i) * OBS_NX + 3 + j] = -m->d_belt * ms * S[j];
        }
        A[(3 + i) * OBS_NX + FX_F1] = Minv[i * 3 + 0];
        A[(3 + i) * OBS_NX + FX_F2] = Minv[i * 3 + 1];
    }
}

/* Van Loan: Phi = exp(A Ts), Qd = int_0^Ts exp(A s) Qc exp(A s)^T ds, from one 16 x 16
   exponential. */
static int discretise(const double A[OBS_NX * OBS_NX], const double Minv[9], double Ts,
                      double Phi[OBS_NX * OBS_NX], double Qd[OBS_NX * OBS_NX]) {
    enum { N = OBS_NX, N2 = 2 * OBS_NX };
    double Qc[N * N] = { 0 }, V[N2 * N2] = { 0 }, E[N2 * N2];
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            double q = 0.0;
            for (int l = 0; l < 3; l++) {
                q += Minv[i * 3 + l] * OBS_TORQUE_SD[l] * OBS_TORQUE_SD[l] * Minv[j * 3 + l];
            }
            Qc[(3 + i) * N + 3 + j] = q;
        }
    }
    Qc[FX_F1 * N + FX_F1] = OBS_BIAS_SD * OBS_BIAS_SD;
    Qc[FX_F2 * N + FX_F2] = OBS_BIAS_SD * OBS_BIAS_SD;
    for (int i = 0; i < N; i++) {
        for (int j = 0; j < N; j++) {
            V[i * N2 + j] = -A[i * N + j] * Ts;
            V[i * N2 + N + j] = Qc[i * N + j] * Ts;
            V[(N + i) * N2 + N + j] = A[j * N + i] * Ts;
        }
    }
    if (!expm_n(N2, V, E)) {
        return 0;
    }
    for (int i = 0; i < N; i++) {
        for (int j = 0; j < N; j++) {
            Phi[i * N + j] = E[(N + j) * N2 + N + i];
        }
    }
    for (int i = 0; i < N; i++) {
        for (int j = 0; j < N; j++) {
            double q = 0.0;
            for (int l = 0; l < N; l++) {
                q += Phi[i * N + l] * E[l * N2 + N + j];
            }
            Qd[i * N + j] = q;
        }
    }
    return 1;
}

static const int MEAS_INDEX[OBS_MAX_MEAS] = { FX_TH1, FX_PHI, FX_TH2 };

/* One step of the Riccati recursion P <- Phi (P - K H P) Phi^T + Qd; returns 0 if S is singular,
   writes K = P H^T S^-1 and the innovations' standard deviations sqrt(S_aa) (of the P passed
   in). */
static int riccati_step(int nm, const double Phi[OBS_NX * OBS_NX],
                        const double Qd[OBS_NX * OBS_NX], double P[OBS_NX * OBS_NX],
                        double K[OBS_NX][OBS_MAX_MEAS], double sd[OBS_MAX_MEAS]) {
    enum { N = OBS_NX };
    double S[9] = { 0 };
    double Si[9], Pp[N * N], T[N * N];
    const double r = OBS_ENCODER_SD * OBS_ENCODER_SD;
    for (int a = 0; a < nm; a++) {
        for (int b = 0; b < nm; b++) {
            S[a * nm + b] = P[MEAS_INDEX[a] * N + MEAS_INDEX[b]] + (a == b ? r : 0.0);
        }
    }
    if (!spd_inverse(nm, S, Si)) {
        return 0;
    }
    for (int a = 0; a < nm; a++) {
        sd[a] = lm_sqrt(S[a * nm + a]);
    }
    for (int i = 0; i < N; i++) {
        for (int b = 0; b < nm; b++) {
            double v = 0.0;
            for (int a = 0; a < nm; a++) {
                v += P[i * N + MEAS_INDEX[a]] * Si[a * nm + b];
            }
            K[i][b] = v;
        }
    }
    for (int i = 0; i < N; i++) { /* Pp = P - K H P */
        for (int j = 0; j < N; j++) {
            double v = P[i * N + j];
            for (int b = 0; b < nm; b++) {
                v -= K[i][b] * P[MEAS_INDEX[b] * N + j];
            }
            Pp[i * N + j] = v;
        }
    }
    mat_mul(N, Phi, Pp, T);
    for (int i = 0; i < N; i++) { /* P = T Phi^T + Qd, symmetrised */
        for (int j = 0; j <= i; j++) {
            double v = Qd[i * N + j];
            for (int l = 0; l < N; l++) {
                v += T[i * N + l] * Phi[j * N + l];
            }
            P[i * N + j] = v;
            P[j * N + i] = v;
        }
    }
    return 1;
}

static double max_abs(const double *v, int n) {
    double m = 0.0;
    for (int i = 0; i < n; i++) {
        if (fabs(v[i]) > m) {
            m = fabs(v[i]);
        }
    }
    return m;
}

int observer_gain(const FlexModel *m, double cos_elbow, double Ts, int n_meas, ObserverGain *g,
                  char *msg, size_t msg_len) {
    enum { N = OBS_NX };
    double A[N * N], Minv[9], Phi[N * N], Qd[N * N], P[N * N], P_old[N * N];
    LinkMass lm;
    memset(g, 0, sizeof *g);
    const int valid = n_meas >= 2 && n_meas <= OBS_MAX_MEAS && Ts > 0.0 && m->k_belt > 0.0
                      && m->d_belt >= 0.0 && link_mass(m, cos_elbow, &lm);
    if (!valid) {
        snprintf(msg, msg_len, "the belt observer's model is not valid: it needs rotor2_inertia = "
                 "%.6g kg m^2 > 0 and below the initial M22 estimate %.6g kg m^2, a positive "
                 "definite link mass matrix and belt_stiffness > 0", m->J_rotor, m->phi[1][1]);
        return 0;
    }
    linear_model(m, &lm, A, Minv);
    if (!discretise(A, Minv, Ts, Phi, Qd)) {
        snprintf(msg, msg_len, "the belt observer's discretisation failed "
                 "(belt_stiffness = %.6g N m/rad)", m->k_belt);
        return 0;
    }
    memcpy(P, Qd, sizeof P);
    for (int it = 1; it <= OBS_MAX_ITER; it++) {
        memcpy(P_old, P, sizeof P);
        if (!riccati_step(n_meas, Phi, Qd, P, g->K, g->innov_sd)) {
            break;
        }
        double diff[N * N];
        for (int i = 0; i < N * N; i++) {
            diff[i] = P[i] - P_old[i];
        }
        if (max_abs(diff, N * N) <= OBS_RICCATI_TOL * max_abs(P, N * N)) {
            g->n_meas = n_meas;
            g->iterations = it;
            return riccati_step(n_meas, Phi, Qd, P, g->K, g->innov_sd);
        }
    }
    snprintf(msg, msg_len, "the belt observer's gain did not converge in %d iterations "
             "(belt_stiffness = %.6g N m/rad, belt_damping = %.6g N m s/rad, "
             "rotor2_inertia = %.6g kg m^2)",
             OBS_MAX_ITER, m->k_belt, m->d_belt, m->J_rotor);
    return 0;
}

void observer_start(const FlexModel *m, int n_meas, const double y[OBS_MAX_MEAS],
                    const double rates[2], double x[OBS_NX]) {
    memset(x, 0, sizeof(double) * OBS_NX);
    x[FX_TH1] = y[0];
    x[FX_PHI] = y[1];
    double th2 = y[1];
    /* k (phi_m2 - theta2) = Mg2 cos(theta2) by fixed-point iteration (contraction Mg2 / k) */
    for (int i = 0; i < 4; i++) {
        th2 = y[1] - m->phi[1][2] * lm_cos(th2) / m->k_belt;
    }
    x[FX_TH2] = (n_meas > 2) ? y[2] : th2;
    x[FX_W1] = rates[0];
    x[FX_W2] = rates[1];
    x[FX_WPHI] = rates[1];
}

double observer_correct(const ObserverGain *g, const double y[OBS_MAX_MEAS], double x[OBS_NX]) {
    double nu[OBS_MAX_MEAS];
    double nis = 0.0;
    for (int a = 0; a < g->n_meas; a++) {
        nu[a] = y[a] - x[MEAS_INDEX[a]];
        const double r = nu[a] / g->innov_sd[a];
        nis += r * r;
    }
    for (int i = 0; i < OBS_NX; i++) {
        for (int a = 0; a < g->n_meas; a++) {
            x[i] += g->K[i][a] * nu[a];
        }
    }
    return nis / g->n_meas;
}
