/* Release-time modification (paper Sec. 4, Eq. 19-21; docs/design.md section 4): the prediction of
   the target error as a function of the release instant and the choice of that instant, at
   samples (the paper) or anywhere in the window (sub-sample release). Plain C on plain structs. */
#ifndef THROW_PREDICTOR_H
#define THROW_PREDICTOR_H

#include "control.h"
#include "observer.h"
#include "planner.h"

#define PRED_TAYLOR_TERMS 30   /* most error-dynamics Taylor terms between samples */
#define PRED_TAYLOR_TOL 1e-14  /* bound of the first Taylor term left out, relative */
#define PRED_GRID_STORE 24     /* candidate states kept from the scan; beyond, recomputed */
#define PRED_MAX_ITER 60       /* root finding / minimisation iterations inside one interval */
#define PRED_TIME_TOL 1e-9     /* s, width at which a release instant counts as found */
#define PRED_ERROR_TOL 1e-9    /* m, |e_y| at which a zero crossing counts as found */

typedef struct {
    double l1, l2, g, x_e, y_e;
    double Lambda[2], KD[2];
    double Ts;
    double latency;   /* s: the object leaves this long after the release command (0: the paper) */
    int subsample;    /* 0: release instants at samples only (the paper); 1: any in the window */
    int reference_loop; /* error dynamics: 0 Eq. 20; 1 e'' = -M^-1 KD (e' + Lambda e) */
} PredictorInput;

/* Where a prediction at sample k starts. */
typedef struct {
    double q[2], q_dot[2];       /* link angles and rates at t_k (motor encoders, or observer) */
    const FlexTrajectory *flex;  /* NULL (the paper), or the flexible model's prediction from t_k
                                    over flex->n * flex->h with the torque in flight: the link
                                    state at t_k + u comes from it for u <= that horizon, from
                                    Eq. 20 after it */
} PredictorStart;

typedef struct {
    long best;        /* sample in which the chosen release instant lies (-1: no valid instant) */
    double delay;     /* s, the chosen instant after sample `best`, in [0, Ts) */
    double e_y;       /* its predicted target error (m) */
    double e_y_now;   /* predicted e_y of releasing at sample k, delay 0 (NAN if invalid) */
    int n_valid;      /* sample candidates with t_f > 0 */
    int n_eval;       /* predictions evaluated (scan + search) */
    int ok;           /* 0 if M_hat was not positive definite (no Eq. 20 prediction) */
} PredictorResult;

/* exp(A) of a 4x4 matrix (row major): scaling and squaring, degree-19 Taylor (relative accuracy
   ~1e-15). */
void expm4(const double A[16], double E[16]);

/* Target error of releasing with the hand at joint state (q, q'):
   e_y = y_e - (y + y' t_f - g t_f^2/2), t_f = (x_e - x)/x' (Eq. 21). Returns 0 (and leaves e_y)
   when t_f <= 0, x' = 0 or e_y overflows. */
int target_error(const PredictorInput *in, const double q[2], const double q_dot[2], double *e_y);

/* Error-dynamics matrix A (x = [e1, e2, e1', e2']) with M_hat from phi at the measured q: Eq. 20,
   e'' = -Lambda e' - M_hat^-1 KD (e' + Lambda e), the loop of the paper's law; with
   in->reference_loop e'' = -M_hat^-1 KD (e' + Lambda e), the loop of a model torque on the
   reference (the nominal compensator, the robust law's reference regressor; docs/design.md
   section 6.5). Returns 0 when M_hat is not positive definite. */
int error_dynamics(const PredictorInput *in, const double phi[2][N_PHI], const double q[2],
                   double A[16]);

/* Choose the release instant at sample k among t_k + tau, 0 <= tau <= (k_last - k) Ts:
   with in->subsample = 0 the samples n = k .. k_last (smallest |e_y|, first on ties: the paper);
   with in->subsample = 1 the earliest instant where the predicted e_y crosses zero, else the
   instant of the smallest |e_y| (a bounded search between the samples). The hand state of an
   instant is the one predicted at the instant + latency, when the object leaves. Plan time of
   sample n is n * Ts. An instant inside sample k (res->best == k) is exact to PRED_TIME_TOL; a
   later one is an estimate (the zero of the chord between two samples, or the best sample),
   chosen again at the next samples. */
void predict_release_time(const PredictorInput *in, const Plan *plan, const double phi[2][N_PHI],
                          const PredictorStart *start, long k, long k_last, PredictorResult *res);

/* Predicted target error of the release command at t_k + delay (delay >= 0); 0 if invalid. */
int predict_target_error(const PredictorInput *in, const Plan *plan, const double phi[2][N_PHI],
                         const PredictorStart *start, long k, double delay, double *e_y);

/* The paper's predictor from the measured state: predict_release_time at samples only
   (in->subsample is ignored), with no flexible start. */
void predict_release(const PredictorInput *in, const Plan *plan, const double phi[2][N_PHI],
                     const double q[2], const double q_dot[2], long k, long k_last,
                     PredictorResult *res);

#endif
