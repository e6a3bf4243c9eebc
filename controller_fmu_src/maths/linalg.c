#include "linalg.h"


#include "finite.h"
#include "libm.h"

void mat_mul(int n, const double *A, const double *B, double *C) {
    for (int i = 0; i < n; i++) {
        for (int j = 0; j < n; j++) {
            double s = 0.0;
            for (int k = 0; k < n; k++) {
                s += A[i * n + k] * B[k * n + j];
            }
            C[i * n + j] = s;
        }
    }
}

/* The inf-norm of A; NAN when an entry is not finite. */
static double norm_inf(int n, const double *A) {
    double norm = 0.0;
    for (int i = 0; i < n; i++) {
        double r = 0.0;
        for (int j = 0; j < n; j++) {
            if (!num_is_finite(A[i * n + j])) {
                return NAN;
            }
            r += fabs(A[i * n + j]);
        }
        if (r > norm) {
            norm = r;
        }
    }
    return norm;
}

int expm_n(int n, const double *A, double *E) {
    double X[LA_MAX * LA_MAX], P[LA_MAX * LA_MAX], T[LA_MAX * LA_MAX];
    if (n < 1 || n > LA_MAX) {
        return 0;
    }
    const double norm = norm_inf(n, A);
    if (!num_is_finite(norm)) {
        return 0;
    }
    int s = 0;
    double scale = 1.0;
    while (norm * scale > 0.5 && s < 1100) {
        scale *= 0.5;
        s++;
    }
    const int nn = n * n;
    for (int i = 0; i < nn; i++) {
        X[i] = A[i] * scale;
    }
    /* Horner: P = I + X/1 (I + X/2 (I + ... (I + X/18))) */
    for (int i = 0; i < nn; i++) {
        P[i] = (i % (n + 1) == 0) ? 1.0 : 0.0;
    }
    for (int d = 18; d >= 1; d--) {
        mat_mul(n, X, P, T);
        for (int i = 0; i < nn; i++) {
            P[i] = T[i] / d + ((i % (n + 1) == 0) ? 1.0 : 0.0);
        }
    }
    for (int k = 0; k < s; k++) {
        mat_mul(n, P, P, T);
        for (int i = 0; i < nn; i++) {
            P[i] = T[i];
        }
    }
    for (int i = 0; i < nn; i++) {
        E[i] = P[i];
    }
    return 1;
}

int spd_inverse(int n, const double *A, double *Ai) {
    double L[9] = { 0 }, Linv[9] = { 0 };
    if (n < 1 || n > 3) {
        return 0;
    }
    for (int j = 0; j < n; j++) {
        double d = A[j * n + j];
        for (int k = 0; k < j; k++) {
            d -= L[j * 3 + k] * L[j * 3 + k];
        }
        if (!(d > 0.0)) {
            return 0;
        }
        L[j * 3 + j] = lm_sqrt(d);
        for (int i = j + 1; i < n; i++) {
            double v = A[i * n + j];
            for (int k = 0; k < j; k++) {
                v -= L[i * 3 + k] * L[j * 3 + k];
            }
            L[i * 3 + j] = v / L[j * 3 + j];
        }
    }
    for (int j = 0; j < n; j++) { /* Linv: forward substitution on the unit vectors */
        for (int i = j; i < n; i++) {
            double v = (i == j) ? 1.0 : 0.0;
            for (int k = j; k < i; k++) {
                v -= L[i * 3 + k] * Linv[k * 3 + j];
            }
            Linv[i * 3 + j] = v / L[i * 3 + i];
        }
    }
    for (int i = 0; i < n; i++) { /* A^-1 = Linv^T Linv */
        for (int j = 0; j < n; j++) {
            double v = 0.0;
            for (int k = 0; k < n; k++) {
                v += Linv[k * 3 + i] * Linv[k * 3 + j];
            }
            Ai[i * n + j] = v;
        }
    }
    return 1;
}
