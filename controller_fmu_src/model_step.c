/* doStep of the sampled controller: every sample instant startTime + k Ts in [t, t + h) is one
   sample of the law (model_sample, or model_sample_ahead with output_delay = 1), the inputs
   held; once the throw is over the samples are fast-forwarded. */
#include "model_step.h"

#include <limits.h>

#include "finite.h"
#include "model.h"
#include "libm.h"

/* One doStep covers at most this many sample periods (those after the throw are fast-forwarded,
   the others are bounded by the plan's 1e7 samples); the FMU's time stays below MAX_SAMPLES. */
#define MAX_STEP_SAMPLES 1e12

/* After sample k, is every further sample with the same inputs the same as k? The throw is
   over: released, the estimates frozen for good, the plan in its final hold, and the rates the
   robust law blends (adapt_rate_blend) the same in sample k as in k-1, and the rate filter
   (when the law uses it) at rest. */
static int steady(const ModelData *d, long long k) {
    if (!d->released)
        return 0;
    if (d->adapt.rate_blend > 0.0 && !d->adapt_state.rates_settled)
        return 0;
    if (d->output_delay == 0 && (d->rate_estimate == 1 || d->coarse_sensing) && !d->rate_f.settled)
        return 0;
    if (d->mode >= 1 && k < (long long)d->k_r - d->n_est_stop)
        return 0;
    return (double)k * d->Ts >= d->plan.t_end;
}

/* The end of a step: the count of sample instants before t_end, and the time to hold. An end
   within the tolerance of an instant counts as reaching it (the time is then that instant). */
static long long samples_before(const ModelData *d, double t_end, double *time) {
    const double m = (t_end - d->startTime) / d->Ts;
    const double r = lm_floor(m + 0.5);
    const double grid = d->startTime + r * d->Ts;
    const double tol = lm_fmin(1e-9 * lm_fmax(1.0, fabs(t_end)), 1e-3 * d->Ts);
    if (fabs(t_end - grid) <= tol) {
        *time = grid;
        return (long long)r;
    }
    *time = t_end;
    return (long long)lm_ceil(m);
}

static Status check_step(const ModelData *d, Logger *log, double t, double h, double *m) {
    const double now = d->time;
    if (!num_is_finite(t) || !(fabs(t - now) <= 1e-9 * lm_fmax(1.0, fabs(now)))) {
        model_log(log, StatusError, LOG_ERROR,
                  "doStep: currentCommunicationPoint = %.17g s is not the FMU's current time "
                  "%.17g s", t, now);
        return StatusError;
    }
    *m = h / d->Ts;
    if (!num_is_finite(h) || !(h > 0.0) || !(*m <= MAX_STEP_SAMPLES)) {
        model_log(log, StatusError, LOG_ERROR,
                  "doStep: communicationStepSize = %.17g s must be > 0 and at most %g samples "
                  "of Ts = %.17g s (one doStep may not cover more); nothing was computed", h,
                  MAX_STEP_SAMPLES, d->Ts);
        return StatusError;
    }
    return StatusOK;
}

Status model_do_step(ModelData *d, Logger *log, double currentCommunicationPoint, double h) {
    double m;
    double time;
    if (check_step(d, log, currentCommunicationPoint, h, &m) != StatusOK)
        return StatusError;
    long long n_end = samples_before(d, d->time + h, &time);
    if (n_end > MODEL_MAX_SAMPLES) {
        model_log(log, StatusError, LOG_ERROR,
                  "doStep: communicationStepSize = %.17g s would take the FMU past %g samples "
                  "of Ts (the time grid startTime + k Ts would lose its precision); nothing "
                  "was computed", h, (double)MODEL_MAX_SAMPLES);
        return StatusError;
    }
    while (d->n < n_end) {
        if (d->output_delay)
            model_sample_ahead(d, log, d->n);
        else
            model_sample(d, log, d->n, 0);
        d->n++;
        if (d->n < n_end && steady(d, d->n - 1)) {
            const long long rest = n_end - d->n;
            if (d->saturated)
                d->sat_count = (int)lm_fmin((double)INT_MAX, (double)d->sat_count + (double)rest);
            d->n = n_end;
        }
    }
    d->time = time;
    return StatusOK;
}
