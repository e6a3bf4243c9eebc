#include "predictor.h"

#include <math.h>

static void matmul4(const double A[16], const double B[16], double C[16]) {
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 4; j++)
            C[4 * i + j] = A[4 * i] * B[j] + A[4 * i + 1] * B[4 + j] + A[4 * i + 2] * B[8 + j] + A[4 * i + 3] * B[12 + j];
}

/* Scaling and squaring: X = A / 2^s with ||X||_inf <= 1, exp(X) by its Taylor polynomial of
   degree 19 (remainder < 1/20! < 5e-19) evaluated Paterson-Stockmeyer style in X^4 with 7
   products, then squared s times. Few squarings keep the rounding error near 1e-15. */
void expm4(const double A[16], double E[16]) {
    static const double c[20] = { 1.0, 1.0, 1.0 / 2, 1.0 / 6, 1.0 / 24, 1.0 / 120, 1.0 / 720, 1.0 / 5040,
                                  1.0 / 40320, 1.0 / 362880, 1.0 / 3628800, 1.0 / 39916800, 1.0 / 479001600,
                                  1.0 / 6227020800.0, 1.0 / 87178291200.0, 1.0 / 1307674368000.0,
                                  1.0 / 20922789888000.0, 1.0 / 355687428096000.0, 1.0 / 6402373705728000.0,
                                  1.0 / 121645100408832000.0 };
    double norm = 0.0;
    for (int i = 0; i < 4; i++) {
        const double r = fabs(A[4 * i]) + fabs(A[4 * i + 1]) + fabs(A[4 * i + 2]) + fabs(A[4 * i + 3]);
        if (r > norm) norm = r;
    }
    int s = 0;
    double scale = 1.0;
    while (norm * scale > 1.0 && s < 1100) { scale *= 0.5; s++; }
    double X[16], X2[16], X3[16], X4[16], P[16], T[16];
    for (int i = 0; i < 16; i++) X[i] = A[i] * scale;
    matmul4(X, X, X2);
    matmul4(X2, X, X3);
    matmul4(X2, X2, X4);
    /* p = B0 + X4 (B1 + X4 (B2 + X4 (B3 + X4 B4))), B_m = sum_{i<4} c[4m+i] X^i */
    for (int i = 0; i < 16; i++) P[i] = c[16] * ((i % 5 == 0) ? 1.0 : 0.0) + c[17] * X[i] + c[18] * X2[i] + c[19] * X3[i];
    for (int m = 3; m >= 0; m--) {
        matmul4(X4, P, T);
        for (int i = 0; i < 16; i++)
            P[i] = T[i] + c[4 * m] * ((i % 5 == 0) ? 1.0 : 0.0) + c[4 * m + 1] * X[i] + c[4 * m + 2] * X2[i] + c[4 * m + 3] * X3[i];
    }
    for (int k = 0; k < s; k++) {
        matmul4(P, P, T);
        for (int i = 0; i < 16; i++) P[i] = T[i];
    }
    for (int i = 0; i < 16; i++) E[i] = P[i];
}

int target_error(const PredictorInput *in, const double q[2], const double q_dot[2], double *e_y) {
    const double c1 = cos(q[0]), s1 = sin(q[0]), c2 = cos(q[1]), s2 = sin(q[1]);
    const double x = in->l1 * c1 + in->l2 * c2, y = in->l1 * s1 + in->l2 * s2;
    const double xd = -in->l1 * s1 * q_dot[0] - in->l2 * s2 * q_dot[1];
    const double yd = in->l1 * c1 * q_dot[0] + in->l2 * c2 * q_dot[1];
    if (xd == 0.0) return 0;
    const double tf = (in->x_e - x) / xd;
    if (!(tf > 0.0)) return 0;
    const double ey = in->y_e - (y + yd * tf - 0.5 * in->g * tf * tf);
    if (!isfinite(ey)) return 0; /* absurd measurements overflow: no valid candidate rather than a NaN prediction */
    *e_y = ey;
    return 1;
}

int error_dynamics(const PredictorInput *in, const double phi[2][N_PHI], const double q[2], double A[16]) {
    const double m12 = 0.5 * (phi[0][0] + phi[1][0]) * cos(q[1] - q[0]);
    const double m11 = phi[0][1], m22 = phi[1][1];
    const double det = m11 * m22 - m12 * m12;
    if (!(m11 > 0.0 && det > 0.0)) return 0;
    /* Minv KD */
    const double MK[4] = { m22 * in->KD[0] / det, -m12 * in->KD[1] / det, -m12 * in->KD[0] / det, m11 * in->KD[1] / det };
    for (int i = 0; i < 16; i++) A[i] = 0.0;
    A[2] = 1.0; A[7] = 1.0;
    /* e'' = -Lambda e' - Minv KD (e' + Lambda e) */
    for (int i = 0; i < 2; i++)
        for (int j = 0; j < 2; j++) {
            A[4 * (2 + i) + j] = -MK[2 * i + j] * in->Lambda[j];
            A[4 * (2 + i) + 2 + j] = -MK[2 * i + j] - (i == j ? in->Lambda[i] : 0.0);
        }
    return 1;
}

void predict_release(const PredictorInput *in, const Plan *plan, const double phi[2][N_PHI],
                     const double q[2], const double q_dot[2], long k, long k_last, PredictorResult *res) {
    double A[16], Phi[16], PhiL[16], x[4], qd[2], qd_dot[2], qd_ddot[2];
    res->best = -1;
    res->e_y = NAN;
    res->e_y_now = NAN;
    res->n_valid = 0;
    res->ok = error_dynamics(in, phi, q, A);
    plan_eval(plan, k * in->Ts, qd, qd_dot, qd_ddot);
    x[0] = qd[0] - q[0]; x[1] = qd[1] - q[1]; x[2] = qd_dot[0] - q_dot[0]; x[3] = qd_dot[1] - q_dot[1];
    const int latent = res->ok && in->latency > 0.0;
    if (latent) {
        double AL[16];
        for (int i = 0; i < 16; i++) AL[i] = A[i] * in->latency;
        expm4(AL, PhiL);
    }
    if (res->ok) {
        for (int i = 0; i < 16; i++) A[i] *= in->Ts;
        expm4(A, Phi);
    }
    double best_abs = INFINITY;
    for (long n = k; n <= k_last; n++) {
        if (n > k) {
            if (!res->ok) break;
            double xn[4];
            for (int i = 0; i < 4; i++) xn[i] = Phi[4 * i] * x[0] + Phi[4 * i + 1] * x[1] + Phi[4 * i + 2] * x[2] + Phi[4 * i + 3] * x[3];
            for (int i = 0; i < 4; i++) x[i] = xn[i];
            plan_eval(plan, n * in->Ts, qd, qd_dot, qd_ddot);
        }
        double qp[2] = { qd[0] - x[0], qd[1] - x[1] };
        double qp_dot[2] = { qd_dot[0] - x[2], qd_dot[1] - x[3] };
        if (latent) { /* the object leaves `latency` after sample n: the state predicted then */
            double xl[4], ql[2], ql_dot[2], ql_ddot[2];
            for (int i = 0; i < 4; i++) xl[i] = PhiL[4 * i] * x[0] + PhiL[4 * i + 1] * x[1] + PhiL[4 * i + 2] * x[2] + PhiL[4 * i + 3] * x[3];
            plan_eval(plan, n * in->Ts + in->latency, ql, ql_dot, ql_ddot);
            for (int j = 0; j < 2; j++) { qp[j] = ql[j] - xl[j]; qp_dot[j] = ql_dot[j] - xl[2 + j]; }
        }
        double ey;
        if (!target_error(in, qp, qp_dot, &ey)) continue;
        res->n_valid++;
        if (n == k) res->e_y_now = ey;
        if (fabs(ey) < best_abs) { best_abs = fabs(ey); res->best = n; res->e_y = ey; }
    }
}
