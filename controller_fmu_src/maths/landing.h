/* Landing feedback (docs/design.md section 10): the bias b of the predicted target error learnt
   from where the throws land, a scalar Kalman filter carried from throw to throw, with a change
   detector, a bounded gain and the scatter of the landings about their predictions. Plain C on
   plain structs. */
#ifndef THROW_LANDING_H
#define THROW_LANDING_H

/* The largest landing uncertainty, scatter or residual the filter carries (m): the parameters'
   range. */
#define LANDING_SD_MAX 1.0
/* The landing count saturates here. */
#define LANDING_COUNT_MAX 1000000000

/* The settings (parameters landing_*). */
typedef struct {
    int feedback;             /* 1: learn b and aim the release at predicted + b = 0 */
    double bias_0;            /* m, b at the start of this throw (carried) */
    double bias_sd_0;         /* m, its standard deviation (carried) */
    double scatter_0;         /* m, the landing scatter learnt so far (carried) */
    int contradicted_0;       /* the last landing contradicted its prediction (carried) */
    double last_residual_0;   /* m, the residual of the last landing learnt from (carried) */
    int count_0;              /* landings learnt from so far (carried) */
    double noise_sd;          /* m, the smallest scatter the filter assumes, > 0 */
    double drift_sd;          /* m per throw, random walk of b */
    double jump_sigma;        /* a residual beyond this many sd is a change (or an outlier) */
    double gain_max;          /* the largest gain K of one landing, (0, 1] */
    double jump_gain;         /* the largest gain K of the first landing and of one that
                                 contradicts its prediction, (0, 1] */
    double bias_max;          /* m, |b| <= bias_max */
    double scatter_weight;    /* weight of one landing in the scatter, (0, 1] */
} LandingConfig;

/* The filter's state between throws (what a master carries: outputs landing_bias, ...). */
typedef struct {
    double bias, bias_sd, scatter;
    int contradicted;
    double last_residual;
    int count;
} LandingBelief;

/* One landing. */
typedef struct {
    LandingBelief next;       /* the belief the next throw starts from */
    double residual;          /* m, z - p */
    double gain;              /* K of the update (0 without feedback) */
    double innovation_sd;     /* m, sqrt(P + R): the sd the residual was judged by */
} LandingUpdate;

/* The measurement variance R the filter uses: max(noise_sd, scatter)^2. */
double landing_noise_var(const LandingConfig *c, double scatter);

/* The belief the throw starts from: the carried parameters as given (also without feedback, so
   that a master carrying them loses nothing when feedback is off for a throw). */
LandingBelief landing_prior(const LandingConfig *c);

/* The update by one landing: measured z (y_e - y_hit) against the throw's prediction p (which
   includes b with feedback). r = z - p, S = P + R (P = bias_sd^2); contradicted when
   |r| > jump_sigma sqrt(S). With feedback: P- = P (contradicted: max(P, r^2)),
   K = min(P- / (P- + R), gain_max) (contradicted or the first landing, count 0: jump_gain),
   b+ = clamp(b + K r, +-bias_max),
   P+ = (1 - K)^2 P- + K^2 R (contradicted: at least (K r / 2)^2, the spread between "a change
   of K r" and "an outlier" taken as equally likely), then P+ + drift_sd^2, at most
   LANDING_SD_MAX^2. The scatter, from successive residuals (insensitive to a bias not yet
   learnt): s^2 <- (1 - w) s^2 + w (r - r_last)^2 / 2 when neither this landing nor the last
   contradicted its prediction and there was a last one. Without feedback b and P stay; the
   residual, the verdict, the scatter and the count are still updated. Returns 0 (and leaves *u)
   when z or p is not finite or the residual overflows. */
int landing_update(const LandingConfig *c, const LandingBelief *prior, double z, double p,
                   LandingUpdate *u);

#endif
