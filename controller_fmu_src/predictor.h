/* Release-time modification (paper Sec. 4, Eq. 19-21; docs/design.md section 4). Plain C on plain structs. */
#ifndef THROW_PREDICTOR_H
#define THROW_PREDICTOR_H

#include "control.h"
#include "planner.h"

typedef struct {
    double l1, l2, g, x_e, y_e;
    double Lambda[2], KD[2];
    double Ts;
    double latency;   /* s: the object leaves this long after the release sample; 0 = the paper's predictor */
} PredictorInput;

typedef struct {
    long best;        /* chosen candidate sample (-1: none valid) */
    double e_y;       /* its predicted target error */
    double e_y_now;   /* predicted target error of releasing at the current sample (NAN if invalid) */
    int n_valid;      /* candidates with t_f > 0 */
    int ok;           /* 0 if M_hat was not positive definite (no prediction) */
} PredictorResult;

/* exp(A) of a 4x4 matrix (row major): scaling and squaring, degree-19 Taylor (relative accuracy ~1e-15). */
void expm4(const double A[16], double E[16]);

/* Target error of releasing with the hand at joint state (q, q'): e_y = y_e - (y + y' t_f - g t_f^2/2),
   t_f = (x_e - x)/x' (Eq. 21). Returns 0 (and leaves e_y) when t_f <= 0, x' = 0 or e_y overflows. */
int target_error(const PredictorInput *in, const double q[2], const double q_dot[2], double *e_y);

/* Error-dynamics matrix A (Eq. 20, x = [e1, e2, e1', e2']) with M_hat from phi at the measured q.
   Returns 0 when M_hat is not positive definite. */
int error_dynamics(const PredictorInput *in, const double phi[2][N_PHI], const double q[2], double A[16]);

/* Predict from the measured state at sample k for candidates n = k .. k_last and choose the one with
   the smallest |e_y| (first on ties). Plan time of sample n is n * Ts; the hand state of candidate n is the
   one predicted at n * Ts + latency, when the object actually leaves. */
void predict_release(const PredictorInput *in, const Plan *plan, const double phi[2][N_PHI],
                     const double q[2], const double q_dot[2], long k, long k_last, PredictorResult *res);

#endif
