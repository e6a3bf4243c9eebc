/* Landing feedback and the trust in the prediction (docs/design.md section 10): the release aims
   at the predicted error plus the learnt bias (landing_aim), the landing of a throw updates the
   bias once (landing_observe, the maths is maths/landing.c), and every sample up to the release
   says how far to trust e_y_pred (landing_trust: e_y_pred_sd, trust_flags). */
#ifndef THROW_MODEL_LANDING_H
#define THROW_MODEL_LANDING_H

#include <stddef.h>

#include "config.h"
#include "logger.h"

/* The bits of trust_flags. */
typedef enum {
    TRUST_INNOVATION = 1,         /* the belt observer's innovation above trust_innovation_max */
    TRUST_NOT_SETTLED = 2,        /* the estimates moved more than trust_settle_tol in the throw */
    TRUST_SATURATED = 4,          /* a torque saturated before the release */
    TRUST_LANDING_UNSURE = 8,     /* the bias is known worse than a landing's scatter */
    TRUST_CONTRADICTED = 16,      /* the last landing contradicted its prediction */
    TRUST_OBS_FALLBACK = 32,      /* the observer runs on the nominal model (the fallback) */
    TRUST_NO_PREDICTION = 64,     /* the release had no valid prediction */
    TRUST_COARSE_SENSING = 128    /* the encoders found coarse (rate_estimate = 2, rate_noise) */
} TrustFlag;
#define TRUST_MASK 255
/* e_y_pred_sd never exceeds this (m). */
#define TRUST_SD_MAX 100.0

/* The cross-checks of the landing parameters (|landing_bias_0| <= landing_bias_max): 0, or 1
   and "Parameter name = value: why" in msg. */
int landing_params_problem(const ModelData *d, char *msg, size_t len);

/* exitInitializationMode: the outputs from the carried parameters, nothing learnt yet. */
void landing_start(ModelData *d);

/* The offset of the aim: the predictions of this throw are of e_y + b (the mark moved by b):
   b = landing_bias_0 with landing_feedback, else 0. */
double landing_aim(const ModelData *d);

/* At a release: whether its predicted error was valid (e_y_pred is the released instant's). */
void landing_released(ModelData *d, int prediction_valid);

/* Sample k, first thing: after the release, the first sample whose input hit is true takes
   target_error as this throw's landing (once per throw). */
void landing_observe(ModelData *d, Logger *log, long long k);

/* Every sample up to and including the release: e_y_pred_sd and trust_flags (then frozen; the
   landing sets or clears TRUST_CONTRADICTED). */
void landing_trust(ModelData *d);

/* An FMU state's landing fields: 0 if consistent, else 1 and a sentence in msg. */
int landing_state_problem(const ModelData *d, char *msg, size_t len);

#endif
