/* Compensation of a one-sample output delay (docs/design.md section 9): a master that steps all
   FMUs in parallel applies the controller's output of sample k over [t_k+1, t_k+2). The
   controller then computes the law of sample k+1 from the state it predicts for t_k+1: the belt
   observer's estimate, corrected with this sample's encoders, propagated over one sample with
   the torque already in flight (its previous output). Plain C on plain structs. */
#ifndef THROW_LOOKAHEAD_H
#define THROW_LOOKAHEAD_H

#include "observer.h"

typedef struct {
    double x[OBS_NX];       /* observer state; after lookahead_predict the prior of t_k+1 */
    double pred[OBS_NX];    /* the state predicted for t_k+1 (the next sample's prior) */
    double tau_flight[2];   /* N m, the torque the plant applies over [t_k, t_k+1) */
    int started;            /* 0 until a sample has started the observer from its measurement */
    int warned;             /* the once-per-throw warning of a failed prediction was logged */
} Lookahead;

/* A new throw: tau_preview (the outputs before the first doStep) is what a parallel master
   applies over the first sample; the observer starts at the first sample. */
void lookahead_start(Lookahead *s, const double tau_preview[2]);

/* Sample k with the measurement y (theta1_m, phi_m2[, theta2_l]: g->n_meas values) and the
   motor rates: the motor-side state predicted for t_k+1 into q_next, omega_next, and the whole
   state into s->x. Returns 0 when the model cannot propagate (mass matrix not positive
   definite, a non-finite state): q_next, omega_next are then the measurement and the observer
   restarts from the measurement at the next sample. */
int lookahead_predict(const FlexModel *m, const ObserverGain *g, double Ts, Lookahead *s,
                      const double y[OBS_MAX_MEAS], const double omega_m[2], double q_next[2],
                      double omega_next[2]);

/* The output of this sample: the torque the plant applies over the next sample. */
void lookahead_commit(Lookahead *s, const double tau[2]);

#endif
