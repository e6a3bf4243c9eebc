#include "release.h"

#include <math.h>

static ReleaseDecision hold(void) {
    ReleaseDecision d;
    d.release = RELEASE_NOT_YET;
    d.t_R_sample = -1;
    d.e_y_valid = 0;
    d.e_y = 0.0;
    return d;
}

ReleaseDecision release_decide_planned(long k, long k_r, int e_y_now_valid, double e_y_now) {
    ReleaseDecision d = hold();
    if (k < k_r)
        return d;
    d.release = RELEASE_PLANNED;
    d.e_y_valid = e_y_now_valid;
    d.e_y = e_y_now;
    return d;
}

/* The predicted error of releasing now, if the predictor had one. */
static void take_now(ReleaseDecision *d, const PredictorResult *res) {
    if (isnan(res->e_y_now))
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
        d.e_y_valid = 1;
        d.e_y = res->e_y;
        if (res->best == k) {
            d.release = RELEASE_BEST;
            return d;
        }
    }
    if (k >= k_last) {
        take_now(&d, res);
        d.release = RELEASE_WINDOW_END;
    }
    return d;
}

const char *release_reason_text(ReleaseReason reason) {
    switch (reason) {
    case RELEASE_PLANNED:
        return "planned release sample";
    case RELEASE_NO_PREDICTION:
        return "planned sample (no prediction)";
    case RELEASE_BEST:
        return "smallest predicted |e_y| among the candidates";
    case RELEASE_WINDOW_END:
        return "end of the window";
    default:
        return "not released";
    }
}
