#include "landing.h"


#include "finite.h"
#include "libm.h"

static double clamp(double x, double lo, double hi) {
    return x < lo ? lo : (x > hi ? hi : x);
}

double landing_noise_var(const LandingConfig *c, double scatter) {
    const double s = lm_fmax(c->noise_sd, scatter);
    return s * s;
}

LandingBelief landing_prior(const LandingConfig *c) {
    LandingBelief b;
    b.bias = c->bias_0;
    b.bias_sd = c->bias_sd_0;
    b.scatter = c->scatter_0;
    b.contradicted = c->contradicted_0 != 0;
    b.last_residual = c->last_residual_0;
    b.count = c->count_0;
    return b;
}

/* The scatter after a landing with residual r (not contradicted). */
static double next_scatter(const LandingConfig *c, const LandingBelief *prior, double r) {
    if (prior->count < 1 || prior->contradicted)
        return prior->scatter;
    const double w = c->scatter_weight;
    const double d = r - prior->last_residual;
    const double s2 = (1.0 - w) * prior->scatter * prior->scatter + w * 0.5 * d * d;
    return lm_sqrt(lm_fmin(s2, LANDING_SD_MAX * LANDING_SD_MAX));
}

int landing_update(const LandingConfig *c, const LandingBelief *prior, double z, double p,
                   LandingUpdate *u) {
    const double var_max = LANDING_SD_MAX * LANDING_SD_MAX;
    const double P = prior->bias_sd * prior->bias_sd;
    const double R = landing_noise_var(c, prior->scatter);
    const double r = z - p;
    if (!num_is_finite(z) || !num_is_finite(p) || !num_is_finite(r) || !num_is_finite(r * r))
        return 0;
    const double S = P + R;
    const int contradicted = fabs(r) > c->jump_sigma * lm_sqrt(S);
    LandingUpdate out;
    out.residual = r;
    out.innovation_sd = lm_sqrt(S);
    out.gain = 0.0;
    out.next = *prior;
    out.next.contradicted = contradicted;
    out.next.last_residual = clamp(r, -LANDING_SD_MAX, LANDING_SD_MAX);
    out.next.count = prior->count < LANDING_COUNT_MAX ? prior->count + 1 : LANDING_COUNT_MAX;
    if (!contradicted)
        out.next.scatter = next_scatter(c, prior, r);
    if (c->feedback) {
        const double Pm = contradicted ? lm_fmax(P, r * r) : P;
        /* the first landing (nothing learnt yet) and a change take the larger cap */
        const double cap = (contradicted || prior->count < 1) ? c->jump_gain : c->gain_max;
        const double K = lm_fmin(Pm / (Pm + R), cap);
        double Pp = (1.0 - K) * (1.0 - K) * Pm + K * K * R;
        if (contradicted)
            Pp = lm_fmax(Pp, 0.25 * (K * r) * (K * r));
        Pp = lm_fmin(Pp + c->drift_sd * c->drift_sd, var_max);
        out.gain = K;
        out.next.bias = clamp(prior->bias + K * r, -c->bias_max, c->bias_max);
        out.next.bias_sd = lm_sqrt(Pp);
    }
    *u = out;
    return 1;
}
