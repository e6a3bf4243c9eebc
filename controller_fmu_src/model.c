/* The model: at exitInitializationMode the parameters give the plan (planner, plan_grid), the
   estimates the throw starts from (model_adapt) and the belt observer (model_observer); each
   sample runs the law (control), the observer and the release decision (predictor, release). */
#include "model.h"

#include <limits.h>
#include <string.h>

#include "finite.h"
#include "model_adapt.h"
#include "model_check.h"
#include "model_landing.h"
#include "model_observer.h"
#include "plan_grid.h"
#include "release.h"
#include "variables.h"
#include "libm.h"

void model_set_defaults(ModelData *d) {
    /* the bank's gains are a pure function of what they were designed for (belt_bank.h): an
       instance keeps them across its throws, so a reset does not design them again */
    const BankGainCache cache = d->bank_cache;
    memset(d, 0, sizeof *d);
    d->bank_cache = cache.valid == 1 ? cache : d->bank_cache;
    var_set_starts(d);
    d->t_release = -1.0;
    d->state = Instantiated;
}

double model_time(const ModelData *d) {
    return d->time;
}

static void predictor_input(const ModelData *d, PredictorInput *pi) {
    pi->l1 = d->l1;
    pi->l2 = d->l2;
    pi->g = d->g;
    pi->x_e = d->x_e;
    pi->y_e = d->y_e;
    if (d->landing.feedback)
        pi->y_e += landing_aim(d); /* the predictions are of e_y + b (section 10) */
    pi->Ts = d->Ts;
    pi->latency = d->release_latency;
    pi->subsample = d->release_subsample;
    /* the loop of the law in use: a model torque on the reference, or the paper's law (Eq. 20) */
    pi->reference_loop = d->release_error_dynamics == 1
                         && (d->mode == 0 || d->adapt.desired_regressor);
    for (int j = 0; j < 2; j++) {
        pi->Lambda[j] = d->gains.Lambda[j];
        pi->KD[j] = d->gains.KD[j];
    }
}

void model_plan_input(const ModelData *d, PlanInput *in) {
    in->l1 = d->l1;
    in->l2 = d->l2;
    in->g = d->g;
    in->x_e = d->x_e;
    in->y_e = d->y_e;
    in->x_r = d->x_r;
    in->y_r = d->y_r;
    in->t_t = d->t_t;
    in->t_c = d->t_c;
    in->T_dec = d->T_dec;
    in->theta0[0] = d->theta0[0];
    in->theta0[1] = d->theta0[1];
}

/* With release_on_grid: the t_c or t_t that puts t_r on a sample, into in. */
static Status move_to_grid(const ModelData *d, Logger *log, PlanInput *in) {
    char msg[600];
    GridPlan g;
    const GridMode mode = (GridMode)d->release_on_grid;
    const int found = plan_on_grid(in, mode, d->Ts, d->t_r_target, &g, msg, sizeof msg);
    if (found < 0)
        return param_fail(log, "x_r", d->x_r, msg);
    if (found == 0) {
        if (d->t_r_target > 0.0)
            return param_fail(log, "t_r_target", d->t_r_target, msg);
        return param_fail(log, mode == GRID_MOVE_T_C ? "t_c" : "t_t",
                          mode == GRID_MOVE_T_C ? d->t_c : d->t_t, msg);
    }
    model_log(log, StatusOK, LOG_EVENTS,
              "release on the sample grid (release_on_grid = %d): t_t = %.15g s, t_c = %.15g s "
              "plan the release at sample %ld", d->release_on_grid, g.t_t, g.t_c, g.k);
    in->t_t = g.t_t;
    in->t_c = g.t_c;
    return StatusOK;
}

/* Plan the trajectory (Eq. 15-18) and its release sample. */
static Status plan(ModelData *d, Logger *log) {
    char msg[600];
    PlanInput in;
    model_plan_input(d, &in);
    if (d->release_on_grid != GRID_OFF && move_to_grid(d, log, &in) != StatusOK)
        return StatusError;
    d->t_t_plan = in.t_t;
    d->t_c_plan = in.t_c;
    const PlanResult pr = plan_compute(&in, &d->plan, msg, sizeof msg);
    if (pr == PLAN_OUT_OF_REACH || pr == PLAN_SINGULAR)
        return param_fail(log, "x_r", d->x_r, msg);
    if (pr != PLAN_OK)
        return param_fail(log, "t_t", d->t_t, msg);
    model_log(log, StatusOK, LOG_EVENTS, "%s", msg);
    const double kr = lm_floor(d->plan.t_r / d->Ts + 0.5);
    if (kr < 1.0 || kr > 1e9)
        return param_fail(log, "Ts", d->Ts,
                          "gives a planned release sample round(t_r / Ts) < 1 or absurdly large");
    d->k_r = (int)kr;
    if (fabs(d->plan.t_r - d->k_r * d->Ts) > 1e-9)
        model_log(log, StatusWarning, LOG_WARNING,
                  "planned release time t_r = %.12g s is not on the sample grid; releasing at "
                  "sample k_r = %d (t = %.12g s), offset %.3g s. Set release_on_grid = 1 or 2 "
                  "(or choose t_c) so that t_r is a multiple of Ts", d->plan.t_r, d->k_r,
                  d->k_r * d->Ts, d->k_r * d->Ts - d->plan.t_r);
    return StatusOK;
}

/* The run state of a new throw. */
static void start_throw(ModelData *d) {
    memcpy(d->phi, d->phi_start, sizeof d->phi);
    memset(&d->adapt_state, 0, sizeof d->adapt_state);
    memset(&d->rate_f, 0, sizeof d->rate_f);
    memcpy(d->omega_law, d->omega_m, sizeof d->omega_law);
    memset(d->rate_noise_sum, 0, sizeof d->rate_noise_sum);
    d->rate_noise_n = 0;
    d->rate_noise = 0.0;
    d->coarse_sensing = 0;
    d->coarse_next = d->rate_estimate == 2 && d->coarse_sensing_0;
    d->adapt_skipped = 0;
    d->n = 0;
    d->time = d->startTime;
    d->released = 0;
    d->k_release = -1;
    d->t_release = -1.0;
    d->sat_count = 0;
    d->sat_warned = 0;
    d->window_logged = 0;
    d->release_prev_abs = -1.0;
    d->predictor_warned = 0;
    d->nonfinite_warned = 0;
    d->e_y_pred = 0.0;
    d->release_delay = 0.0;
    d->t_R = d->startTime + d->k_r * d->Ts;
}

/* The link state the predictions use: the observer's, or the motor encoders. */
static void link_state(ModelData *d, const double omega_m[2]) {
    d->q_obs[0] = d->obs_on ? d->obs_x[FX_TH1] : d->q_m[0];
    d->q_obs[1] = d->obs_on ? d->obs_x[FX_TH2] : d->q_m[1];
    d->omega_obs[0] = d->obs_on ? d->obs_x[FX_W1] : omega_m[0];
    d->omega_obs[1] = d->obs_on ? d->obs_x[FX_W2] : omega_m[1];
}

/* From here to the end of the throw: the filter's rates in the law, the motor encoders in the
   predictions (the belt observer, and its bank, stop). */
static void use_coarse_sensing(ModelData *d) {
    d->coarse_sensing = 1;
    d->obs_on = 0;
    d->bank_on = 0;
}

Status model_exit_initialization(ModelData *d, Logger *log) {
    d->plan_ok = 0;
    if (model_validate(d, log) != StatusOK)
        return StatusError;
    if (plan(d, log) != StatusOK)
        return StatusError;
    if (d->rate_estimate &&
        !rate_filter_gains(d->rate_estimate_angle_sd, d->rate_estimate_accel_sd, d->Ts,
                           &d->rate_gains)) {
        model_log(log, StatusError, LOG_ERROR,
                  "rate_estimate = %d: rate_estimate_angle_sd = %.6g rad and "
                  "rate_estimate_accel_sd = %.6g rad/s^2 at Ts = %.6g s give no stable rate "
                  "filter (tracking index accel_sd Ts^2 / angle_sd must be positive and finite)",
                  d->rate_estimate, d->rate_estimate_angle_sd, d->rate_estimate_accel_sd, d->Ts);
        return StatusError;
    }
    /* the start estimates and what the plan must allow: sample counts before k_r, a bounded
       motion, the torque limits */
    if (adapt_start(d, log) != StatusOK)
        return StatusError;
    d->plan_ok = 1;
    start_throw(d);
    landing_start(d);
    if (observer_init(d, log) != StatusOK || lookahead_init(d, log) != StatusOK) {
        d->plan_ok = 0;
        return StatusError;
    }
    if (d->coarse_next && d->output_delay == 0) { /* an earlier throw found the encoders coarse */
        use_coarse_sensing(d);
        model_log(log, StatusOK, LOG_EVENTS,
                  "coarse_sensing_0: an earlier throw found the encoders coarse; this throw's law "
                  "uses the rate filter's rates and the predictions the motor encoders");
    }
    model_sample(d, log, 0, 1);
    lookahead_start(&d->ahead, d->ctl.tau);
    return StatusOK;
}

static void do_release(ModelData *d, Logger *log, long long k, double delay, const char *why) {
    d->released = 1;
    d->k_release = k;
    d->t_release = d->startTime + (double)k * d->Ts;
    d->release_delay = delay;
    d->t_R = d->t_release + delay;
    model_log(log, StatusOK, LOG_EVENTS,
              "release at sample %lld + %.6g s (t = %.9g s, planned sample %d), predicted "
              "target error %.6g m: %s", k, delay, d->t_R, d->k_r, d->e_y_pred, why);
}

static void apply_release(ModelData *d, Logger *log, long long k, const ReleaseDecision *r) {
    if (r->t_R_sample >= 0)
        d->t_R = d->startTime + (double)r->t_R_sample * d->Ts + r->t_R_delay;
    if (r->e_y_valid)
        d->e_y_pred = r->e_y;
    if (r->release != RELEASE_NOT_YET) {
        landing_released(d, r->e_y_valid);
        do_release(d, log, k, r->delay, release_reason_text(r->release));
    }
}

static int stage_at(const Plan *p, double t) {
    if (t < lm_fmin(p->t_start[0], p->t_start[1]))
        return 0;
    if (t < p->t_S1)
        return 1;
    if (t <= p->t_S2)
        return 2;
    if (t < p->t_end)
        return 3;
    return 4;
}

/* Reference, control law and estimate update of sample k. */
static void control(ModelData *d, long long k, int preview) {
    const double t = (double)k * d->Ts;
    plan_eval(&d->plan, t, d->qd, d->qd_dot, d->qd_ddot);
    d->stage = stage_at(&d->plan, t);
    d->estimating = !preview && d->mode >= 1 && k < (long long)d->k_r - d->n_est_stop;
    if (d->mode == 0) {
        memcpy(d->phi, d->phi0, sizeof d->phi);
        control_nominal(&d->gains, d->qd, d->qd_dot, d->qd_ddot, d->q_m, d->omega_law,
                        (const double(*)[N_PHI])d->phi0, &d->ctl);
    } else if (d->adapt_robust) {
        AdaptState scratch = d->adapt_state; /* the preview leaves the filters alone */
        control_adaptive_robust(&d->gains, &d->adapt, preview ? &scratch : &d->adapt_state, d->qd,
                                d->qd_dot, d->qd_ddot, d->q_m, d->omega_law, d->phi, d->estimating,
                                &d->ctl);
    } else {
        control_adaptive(&d->gains, d->qd, d->qd_dot, d->qd_ddot, d->q_m, d->omega_law, d->phi,
                         d->estimating, &d->ctl);
    }
    if (d->ctl.update_rejected || d->ctl.update_skipped)
        d->estimating = 0;
    if (!preview && d->ctl.update_skipped && d->adapt_skipped < INT_MAX)
        d->adapt_skipped++;
    d->saturated = d->ctl.saturated != 0;
}

/* The once-per-throw warnings and the saturation count of sample k. */
static void count_and_warn(ModelData *d, Logger *log, long long k) {
    if ((d->ctl.nonfinite || d->ctl.update_rejected) && !d->nonfinite_warned) {
        d->nonfinite_warned = 1;
        model_log(log, StatusWarning, LOG_WARNING,
                  "sample %lld: the measured inputs (%g, %g, %g, %g) overflow the controller: "
                  "%s",
                  k, d->q_m[0], d->q_m[1], d->omega_m[0], d->omega_m[1],
                  d->ctl.nonfinite ? "torque demand is NaN, output 0 N m"
                                      : "estimate update skipped (estimates kept)");
    }
    if (!d->saturated)
        return;
    if (d->sat_count < INT_MAX)
        d->sat_count++;
    if (d->sat_warned)
        return;
    d->sat_warned = 1;
    model_log(log, StatusWarning, LOG_WARNING,
              "torque saturated at sample %lld (t = %.6g s): tau = (%.6g, %.6g) N m requested, "
              "limits (%g, %g) N m", k, d->startTime + (double)k * d->Ts, d->ctl.tau_unsat[0],
              d->ctl.tau_unsat[1], d->gains.tau_max[0], d->gains.tau_max[1]);
}

static void predictor_start(const ModelData *d, PredictorStart *st) {
    for (int j = 0; j < 2; j++) {
        st->q[j] = d->q_obs[j];
        st->q_dot[j] = d->omega_obs[j];
    }
    st->flex = (d->obs_on && d->obs_traj.n > 0) ? &d->obs_traj : NULL;
}

/* Modes 0/1: the planned instant is t_r itself with release_subsample (on the grid to 1e-12 s
   the sample itself, delay 0), else sample k_r. */
ReleaseWindow model_release_window(const ModelData *d) {
    ReleaseWindow w = { d->k_r, d->k_r, 0.0 };
    if (d->mode == 2) {
        w.first = (long long)d->k_r - d->n_mod_before;
        w.last = (long long)d->k_r + d->n_mod_after;
        return w;
    }
    if (!d->release_subsample)
        return w;
    w.first = (long long)lm_floor(d->plan.t_r / d->Ts + 1e-9);
    w.last = w.first;
    w.delay = d->plan.t_r - (double)w.first * d->Ts;
    if (!(w.delay > 1e-12) || !(w.delay < d->Ts))
        w.delay = 0.0;
    return w;
}

/* Mode 2 in the window (k <= k_last: the release comes at the latest there, and no sample
   before the release is fast-forwarded): predict, then decide. */
static void modify_release(ModelData *d, Logger *log, long k) {
    const ReleaseWindow w = model_release_window(d);
    const long k0 = (long)w.first;
    const long k_last = (long)w.last;
    PredictorInput pi;
    PredictorStart st;
    PredictorResult res;
    if (k < k0)
        return;
    if (!d->window_logged) {
        d->window_logged = 1;
        model_log(log, StatusOK, LOG_EVENTS,
                  "release-time modification window: samples %ld .. %ld", k0, k_last);
    }
    predictor_input(d, &pi);
    predictor_start(d, &st);
    if (d->release_rule == RULE_FORWARD) {
        double e_now = 0.0;
        const int valid = predict_target_error(&pi, &d->plan, (const double(*)[N_PHI])d->phi, &st,
                                               k, 0.0, &e_now);
        const ReleaseDecision r = release_decide_forward(k, k0, d->k_r, k_last, valid, e_now,
                                                         &d->release_prev_abs);
        apply_release(d, log, k, &r);
        return;
    }
    predict_release_time(&pi, &d->plan, (const double(*)[N_PHI])d->phi, &st, k, k_last, &res);
    if (!res.ok && !d->predictor_warned) {
        d->predictor_warned = 1;
        model_log(log, StatusWarning, LOG_WARNING,
                  "estimated inertia matrix not positive definite at sample %ld: no "
                  "prediction, release at the planned sample", k);
    }
    const ReleaseDecision r = release_decide(k, d->k_r, k_last, &res);
    apply_release(d, log, k, &r);
}

/* Modes 0/1: release at the planned instant, predicted from the link state as in mode 2. */
static void planned_release(ModelData *d, Logger *log, long k) {
    PredictorInput pi;
    PredictorStart st;
    const ReleaseWindow w = model_release_window(d);
    const long k_rel = (long)w.first;
    const double delay = w.delay;
    double e_y = 0.0;
    predictor_input(d, &pi);
    predictor_start(d, &st);
    const double(*phi)[N_PHI] = (const double(*)[N_PHI])(d->mode == 0 ? d->phi0 : d->phi);
    const int valid = k >= k_rel && predict_target_error(&pi, &d->plan, phi, &st, k, delay, &e_y);
    const ReleaseDecision r = release_decide_planned(k, k_rel, delay, valid, e_y);
    apply_release(d, log, k, &r);
}

/* The rates the law uses (docs/design.md section 6.7): the measured ones, or (rate_estimate = 1,
   not with output_delay = 1) the rate filter's from the encoder angles, or (rate_estimate = 2,
   the default) the measured ones until the measured rates scatter about the filter's by more
   than rate_noise_max (rms over the throw's samples so far, at least RATE_NOISE_MIN_SAMPLES,
   the smaller of the two joints'): coarse or noisy encoders. From that sample to the end of
   the throw the law uses the filter's rates and the predictions the motor encoders (the belt
   observer, designed for fine encoders, stops), one warning, bit 128 of trust_flags. The
   finding is an output (coarse_sensing, from the throw's samples before the release) that the
   next throw takes as coarse_sensing_0: a throw started coarse runs so from its first sample,
   and a throw whose rates no longer scatter says coarse_sensing = false. The preview leaves
   the filter alone. */
#define RATE_NOISE_MIN_SAMPLES 8

static int rate_filter_used(const ModelData *d) {
    return d->output_delay == 0 && (d->rate_estimate == 1 || d->coarse_sensing);
}

#define RATE_NOISE_CAP 1e6 /* rad/s: a larger difference counts as this (the sums stay finite) */

static void sensing_check(ModelData *d, Logger *log, long long k, const double w[2]) {
    for (int j = 0; j < 2; j++) {
        const double r = d->omega_m[j] - w[j];
        const double m = r < 0.0 ? -r : r;
        const double c = num_is_finite(m) ? lm_fmin(m, RATE_NOISE_CAP) : RATE_NOISE_CAP;
        d->rate_noise_sum[j] += c * c;
    }
    d->rate_noise_n++;
    /* the smaller joint: both motors have encoders of one kind, while a motion the filter does
       not follow (the belt's mode at the elbow's rotor under a shaking law) is at one joint */
    const double least = lm_fmin(d->rate_noise_sum[0], d->rate_noise_sum[1]);
    d->rate_noise = lm_sqrt(least / d->rate_noise_n);
    if (d->rate_noise_n < RATE_NOISE_MIN_SAMPLES)
        return;
    d->coarse_next = d->rate_noise > d->rate_noise_max;
    if (d->coarse_sensing || !d->coarse_next)
        return;
    use_coarse_sensing(d);
    model_log(log, StatusWarning, LOG_WARNING,
              "sample %lld: the measured rates scatter by %.3g rad/s rms about the rate filter's "
              "(rate_noise_max = %.3g rad/s): coarse or noisy encoders; for the rest of the throw "
              "the control law uses the filter's rates and the predictions the motor encoders "
              "(trust_flags bit 128)", k, d->rate_noise, d->rate_noise_max);
}

static void law_rates(ModelData *d, Logger *log, long long k, int preview) {
    if (!d->rate_estimate || d->output_delay != 0) {
        memcpy(d->omega_law, d->omega_m, sizeof d->omega_law);
        return;
    }
    if (preview) {
        if (!d->rate_f.started || !rate_filter_used(d))
            memcpy(d->omega_law, d->omega_m, sizeof d->omega_law);
        return;
    }
    if (!rate_filter_used(d) && d->released) { /* nothing uses the filter any more */
        memcpy(d->omega_law, d->omega_m, sizeof d->omega_law);
        return;
    }
    const int first = !d->rate_f.started;
    double w[2];
    rate_filter_step(&d->rate_gains, d->Ts, &d->rate_f, d->q_m, d->omega_m, w);
    if (d->rate_estimate == 2 && !first && !d->released)
        sensing_check(d, log, k, w);
    memcpy(d->omega_law, rate_filter_used(d) ? w : d->omega_m, sizeof d->omega_law);
}

static void sample_law(ModelData *d, Logger *log, long long k, int preview) {
    if (!preview && d->obs_on && !d->released && d->output_delay == 0)
        observer_update(d, log, k);
    law_rates(d, log, k, preview);
    control(d, k, preview);
    if (preview) {
        if (!d->released)
            link_state(d, d->omega_law);
        return;
    }
    memcpy(d->rate_f.a, d->qd_ddot, sizeof d->rate_f.a);
    count_and_warn(d, log, k);
    /* the rates the predictor extrapolates from without the observer: measured, low-passed by
       the robust law (release_rate_filter) */
    double omega[2];
    adapt_filter_rates(&d->adapt, &d->adapt_state, d->omega_law, omega);
    if (d->released)
        return;
    link_state(d, omega);
    observer_propagate(d, log, k);
    if (d->mode == 2) {
        modify_release(d, log, (long)k);
        return;
    }
    planned_release(d, log, (long)k);
}

/* The landing first (after the release), the law, the trust up to the release. */
void model_sample(ModelData *d, Logger *log, long long k, int preview) {
    const int held = !d->released;
    if (!preview)
        landing_observe(d, log, k);
    sample_law(d, log, k, preview);
    if (held)
        landing_trust(d);
}

void model_sample_ahead(ModelData *d, Logger *log, long long k) {
    double q[2];
    double w[2];
    double y[OBS_MAX_MEAS];
    FlexModel m;
    memcpy(q, d->q_m, sizeof q);
    memcpy(w, d->omega_m, sizeof w);
    observer_measurement(d, y);
    observer_flex_model(d, (const double(*)[N_PHI])d->phi_start, &m);
    if (!lookahead_predict(&m, &d->ahead_gain, d->Ts, &d->ahead, y, w, d->q_m, d->omega_m) &&
        !d->ahead.warned) {
        d->ahead.warned = 1;
        model_log(log, StatusWarning, LOG_WARNING,
                  "sample %lld: the prediction of the next sample failed (belt model not "
                  "valid with the estimates, or its state overflowed): this sample's law uses "
                  "the measurement", k);
    }
    if (d->obs_on && !d->released)
        memcpy(d->obs_x, d->ahead.pred, sizeof d->obs_x);
    model_sample(d, log, k + 1, 0);
    memcpy(d->q_m, q, sizeof q);
    memcpy(d->omega_m, w, sizeof w);
    lookahead_commit(&d->ahead, d->ctl.tau);
}
