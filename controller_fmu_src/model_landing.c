/* Landing feedback and the trust in the prediction (docs/design.md section 10). */
#include "model_landing.h"

#include <stdio.h>

#include "finite.h"
#include "landing.h"
#include "libm.h"

int landing_params_problem(const ModelData *d, char *msg, size_t len) {
    const LandingConfig *c = &d->landing;
    if (!(fabs(c->bias_0) <= c->bias_max)) {
        snprintf(msg, len, "Parameter landing_bias_0 = %.12g: must lie within +-landing_bias_max "
                 "= %.12g m (the bound of the learnt bias)", c->bias_0, c->bias_max);
        return 1;
    }
    return 0;
}

void landing_start(ModelData *d) {
    d->landing_next = landing_prior(&d->landing);
    d->landing_residual = 0.0;
    d->landing_updated = 0;
    d->landing_pred_valid = 0;
    d->trust_settle = 0.0;
    d->e_y_pred_sd = 0.0;
    d->trust_flags = 0;
}

double landing_aim(const ModelData *d) {
    return d->landing.feedback ? d->landing.bias_0 : 0.0;
}

void landing_released(ModelData *d, int prediction_valid) {
    d->landing_pred_valid = prediction_valid != 0;
}

void landing_observe(ModelData *d, Logger *log, long long k) {
    LandingUpdate u;
    if (!d->released || !d->landing_hit || d->landing_updated)
        return;
    const LandingBelief prior = landing_prior(&d->landing);
    d->landing_updated = 1;
    if (!d->landing_pred_valid) {
        model_log(log, StatusWarning, LOG_WARNING,
                  "sample %lld: the landing (target_error = %.6g m) is not learnt from: the "
                  "release had no valid prediction", k, d->landing_z);
        return;
    }
    if (!landing_update(&d->landing, &prior, d->landing_z, d->e_y_pred, &u)) {
        model_log(log, StatusWarning, LOG_WARNING,
                  "sample %lld: the landing (target_error = %.6g m, predicted %.6g m) overflows "
                  "the landing filter: not learnt from", k, d->landing_z, d->e_y_pred);
        return;
    }
    d->landing_next = u.next;
    d->landing_residual = u.residual;
    d->trust_flags = u.next.contradicted ? (d->trust_flags | TRUST_CONTRADICTED)
                                         : (d->trust_flags & ~TRUST_CONTRADICTED);
    model_log(log, StatusOK, LOG_EVENTS,
              "sample %lld: landing target_error = %.6g m, predicted %.6g m, residual %.6g m "
              "(%.3g sd)%s; landing_bias %.6g -> %.6g m (gain %.3g), landing_bias_sd %.6g -> "
              "%.6g m, landing_scatter %.6g m, landing %d", k, d->landing_z, d->e_y_pred,
              u.residual, u.residual / u.innovation_sd,
              u.next.contradicted ? ", contradicts the prediction" : "", prior.bias, u.next.bias,
              u.gain, prior.bias_sd, u.next.bias_sd, u.next.scatter, u.next.count);
}

/* How far the estimates moved in this throw: the largest relative change of one joint's
   estimate vector, |phi_j - phi_start_j| / |phi_start_j|. */
static double settle_measure(const ModelData *d) {
    double worst = 0.0;
    if (d->mode == 0)
        return 0.0;
    for (int j = 0; j < 2; j++) {
        double num = 0.0;
        double den = 0.0;
        for (int i = 0; i < N_PHI; i++) {
            const double dp = d->phi[j][i] - d->phi_start[j][i];
            num += dp * dp;
            den += d->phi_start[j][i] * d->phi_start[j][i];
        }
        if (den > 0.0 && num_is_finite(num))
            worst = lm_fmax(worst, lm_sqrt(num / den));
    }
    return worst;
}

void landing_trust(ModelData *d) {
    const LandingConfig *c = &d->landing;
    const LandingBelief prior = landing_prior(c);
    const double R = landing_noise_var(c, prior.scatter);
    double f = 1.0;
    int flags = 0;
    if (prior.bias_sd * prior.bias_sd > R)
        flags |= TRUST_LANDING_UNSURE;
    if (prior.contradicted)
        flags |= TRUST_CONTRADICTED;
    if (d->link_state_source >= 1) {
        if (d->obs_on && d->obs_innovation > d->trust_innovation_max) {
            flags |= TRUST_INNOVATION;
            f *= d->obs_innovation / d->trust_innovation_max;
        }
        if (d->obs_fallback || !d->obs_on) {
            flags |= TRUST_OBS_FALLBACK;
            f *= 2.0;
        }
    }
    if (d->coarse_sensing)
        flags |= TRUST_COARSE_SENSING;
    d->trust_settle = settle_measure(d);
    if (d->trust_settle > d->trust_settle_tol) {
        flags |= TRUST_NOT_SETTLED;
        f *= d->trust_settle / d->trust_settle_tol;
    }
    if (d->sat_count > 0) {
        flags |= TRUST_SATURATED;
        f *= 2.0;
    }
    double sd = lm_sqrt(prior.bias_sd * prior.bias_sd + R) * lm_fmin(f, TRUST_SD_MAX);
    if (d->released && !d->landing_pred_valid) {
        flags |= TRUST_NO_PREDICTION;
        sd = lm_fmax(2.0 * sd, c->bias_max);
    }
    d->e_y_pred_sd = num_is_finite(sd) ? lm_fmin(sd, TRUST_SD_MAX) : TRUST_SD_MAX;
    d->trust_flags = flags;
}

#define PROBLEM(...)                            \
    do {                                        \
        snprintf(msg, len, __VA_ARGS__);        \
        return 1;                               \
    } while (0)

static int belief_problem(const ModelData *d, const LandingBelief *b, char *msg, size_t len) {
    if (!(fabs(b->bias) <= d->landing.bias_max))
        PROBLEM("field landing_next.bias = %g is beyond landing_bias_max", b->bias);
    if (!(b->bias_sd >= 0.0 && b->bias_sd <= LANDING_SD_MAX))
        PROBLEM("field landing_next.bias_sd = %g is out of [0, %g]", b->bias_sd, LANDING_SD_MAX);
    if (!(b->scatter >= 0.0 && b->scatter <= LANDING_SD_MAX))
        PROBLEM("field landing_next.scatter = %g is out of [0, %g]", b->scatter, LANDING_SD_MAX);
    if (b->contradicted != 0 && b->contradicted != 1)
        PROBLEM("field landing_next.contradicted = %d is not 0 or 1", b->contradicted);
    if (!(fabs(b->last_residual) <= LANDING_SD_MAX))
        PROBLEM("field landing_next.last_residual = %g is out of [-%g, %g]", b->last_residual,
                LANDING_SD_MAX, LANDING_SD_MAX);
    if (b->count < 0 || b->count > LANDING_COUNT_MAX)
        PROBLEM("field landing_next.count = %d is out of [0, %d]", b->count, LANDING_COUNT_MAX);
    return 0;
}

int landing_state_problem(const ModelData *d, char *msg, size_t len) {
    const LandingBelief prior = landing_prior(&d->landing);
    if (landing_params_problem(d, msg, len) || belief_problem(d, &d->landing_next, msg, len))
        return 1;
    if ((d->landing_updated != 0 && d->landing_updated != 1) ||
        (d->landing_pred_valid != 0 && d->landing_pred_valid != 1) ||
        (d->landing_hit != 0 && d->landing_hit != 1))
        PROBLEM("field landing_updated = %d, landing_pred_valid = %d or landing_hit = %d is not "
                "0 or 1", d->landing_updated, d->landing_pred_valid, d->landing_hit);
    if (d->landing_updated && !d->released)
        PROBLEM("field landing_updated = 1 before the release");
    if (!num_is_finite(d->landing_residual) || (!d->landing_updated && d->landing_residual != 0.0))
        PROBLEM("field landing_residual = %g is not finite, or not 0 before the landing",
                d->landing_residual);
    if (!d->landing_updated &&
        (d->landing_next.bias != prior.bias || d->landing_next.bias_sd != prior.bias_sd ||
         d->landing_next.scatter != prior.scatter ||
         d->landing_next.contradicted != prior.contradicted ||
         d->landing_next.last_residual != prior.last_residual ||
         d->landing_next.count != prior.count))
        PROBLEM("field landing_next is not the carried landing_*_0 before the landing");
    if (!(d->e_y_pred_sd >= 0.0 && d->e_y_pred_sd <= TRUST_SD_MAX))
        PROBLEM("field e_y_pred_sd = %g is out of [0, %g]", d->e_y_pred_sd, TRUST_SD_MAX);
    if (d->trust_flags < 0 || d->trust_flags > TRUST_MASK)
        PROBLEM("field trust_flags = %d is out of [0, %d]", d->trust_flags, TRUST_MASK);
    if (!(d->trust_settle >= 0.0 && d->trust_settle < HUGE_VAL))
        PROBLEM("field trust_settle = %g is not a finite value >= 0", d->trust_settle);
    return 0;
}
