/* The release decision at one sample (paper Sec. 4, docs/design.md section 4): a plain function
   of the sample, the planned release sample, the window and the predictor's result. */
#ifndef THROW_RELEASE_H
#define THROW_RELEASE_H

#include "predictor.h"

typedef enum {
    RELEASE_NOT_YET = 0,
    RELEASE_PLANNED,          /* modes 0/1: the planned release sample */
    RELEASE_NO_PREDICTION,    /* mode 2, M_hat not positive definite: the planned sample */
    RELEASE_BEST,             /* mode 2: this sample has the smallest predicted |e_y| */
    RELEASE_WINDOW_END        /* mode 2: last sample of the window */
} ReleaseReason;

typedef struct {
    ReleaseReason release;    /* RELEASE_NOT_YET: keep holding the object */
    long t_R_sample;          /* the chosen candidate sample; -1: keep the current t_R */
    double t_R_delay;         /* s, the chosen instant after sample t_R_sample, in [0, Ts) */
    double delay;             /* s, with a release: the command this long after sample k */
    int e_y_valid;            /* 1: e_y is the new predicted target error */
    double e_y;
} ReleaseDecision;

/* Modes 0/1: release at the planned instant, sample k_rel plus delay; the predicted error is
   that of this instant (e_y_valid, e_y). */
ReleaseDecision release_decide_planned(long k, long k_rel, double delay, int e_y_valid,
                                       double e_y);

/* Mode 2, at sample k of the window (k_r - n_mod_before <= k <= k_last): choose from the
   predictor's result res (predict_release_time over k .. k_last; res->delay is the instant in
   sample res->best). */
ReleaseDecision release_decide(long k, long k_r, long k_last, const PredictorResult *res);

/* The log text of a reason. */
const char *release_reason_text(ReleaseReason reason);

#endif
