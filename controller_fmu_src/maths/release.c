#include "release.h"

#include <math.h>

#include "finite.h"

static ReleaseDecision hold(void) {
    ReleaseDecision d;
    d.release = RELEASE_NOT_YET;
    d.t_R_sample = -1;
    d.t_R_delay = 0.0;
    d.delay = 0.0;
    d.e_y_valid = 0;
    d.e_y = 0.0;
    return d;
}

ReleaseDecision release_decide_planned(long k, long k_rel, double delay, int e_y_valid,
                                       double e_y) {
    ReleaseDecision d = hold();
    if (k < k_rel)
        return d;
    d.release = RELEASE_PLANNED;
    d.delay = (k == k_rel) ? delay : 0.0;
    d.e_y_valid = e_y_valid;
    d.e_y = e_y;
    return d;
}

/* The predicted error of releasing now, if the predictor had one. */
static void take_now(ReleaseDecision *d, const PredictorResult *res) {
    if (num_is_nan(res->e_y_now))
        return;
    d->e_y_valid = 1;
    d->e_y = res->e_y_now;
}

ReleaseDecision release_decide(long k, long k_r, long k_last, const PredictorResult *res) {
    ReleaseDecision d = hold();
    if (!res->ok) {
        take_now(&d, res);
        if (k >= k_r)
            d.release = RELEASE_NO_PREDICTION;
        return d;
    }
    if (res->best >= 0) {
        d.t_R_sample = res->best;
        d.t_R_delay = res->delay;
        d.e_y_valid = 1;
        d.e_y = res->e_y;
        if (res->best == k) {
            d.release = RELEASE_BEST;
            d.delay = res->delay;
            return d;
        }
    }
    if (k >= k_last) {
        take_now(&d, res);
        d.release = RELEASE_WINDOW_END;
    }
    return d;
}

ReleaseDecision release_decide_forward(long k, long k0, long k_r, long k_last, int valid,
                                       double e_now, double *prev_abs) {
    ReleaseDecision d = hold();
    if (!valid) {
        if (k >= k_r)
            d.release = RELEASE_NO_PREDICTION;
        return d;
    }
    d.t_R_sample = k;
    d.e_y_valid = 1;
    d.e_y = e_now;
    const double a = fabs(e_now);
    if (k >= k_last)
        d.release = RELEASE_WINDOW_END;
    else if (k > k0 && *prev_abs >= 0.0 && a >= *prev_abs)
        d.release = RELEASE_STOPPED_FALLING;
    else
        *prev_abs = a;
    return d;
}

const char *release_reason_text(ReleaseReason reason) {
    switch (reason) {
    case RELEASE_PLANNED:
        return "planned release sample";
    case RELEASE_NO_PREDICTION:
        return "planned sample (no prediction)";
    case RELEASE_BEST:
        return "smallest predicted |e_y| (between samples: its earliest zero)";
    case RELEASE_WINDOW_END:
        return "end of the window";
    case RELEASE_STOPPED_FALLING:
        return "predicted |e_y| of releasing now stopped falling (the paper's forward search)";
    default:
        return "not released";
    }
}
