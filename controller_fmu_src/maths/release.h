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
    RELEASE_WINDOW_END,       /* mode 2: last sample of the window */
    RELEASE_STOPPED_FALLING   /* mode 2, the paper's forward search: |e_y| stopped falling */
} ReleaseReason;

typedef enum {
    RULE_SMALLEST = 0,        /* the smallest predicted |e_y| from now to the window's end */
    RULE_FORWARD = 1          /* the paper's forward search on successive "release now" errors */
} ReleaseRule;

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

/* Mode 2 with the paper's forward search, at sample k of the window k0 <= k <= k_last: the
   predicted error of releasing at sample k now (valid, e_now), compared with the previous sample's
   *prev_abs (-1 at the window's first sample; updated while holding). Releases at the first
   k > k0 with |e_now| >= *prev_abs, at k_last at the latest; without a prediction at the planned
   sample. */
ReleaseDecision release_decide_forward(long k, long k0, long k_r, long k_last, int valid,
                                       double e_now, double *prev_abs);

/* The log text of a reason. */
const char *release_reason_text(ReleaseReason reason);

#endif
