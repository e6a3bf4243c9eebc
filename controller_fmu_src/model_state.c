/* The check of an FMU state (fmi*SetFMUstate, fmi*DeSerializeFMUstate) before it is used: every
   field of ModelData consistent with the others and with the parameter ranges; the robust law's
   fields are model_adapt.c's. */
#include "model_state.h"

#include <limits.h>
#include <stdio.h>
#include <string.h>

#include "finite.h"
#include "model.h"
#include "model_adapt.h"
#include "model_check.h"
#include "model_landing.h"
#include "model_observer.h"
#include "libm.h"

#define PROBLEM(...)                            \
    do {                                        \
        snprintf(msg, len, __VA_ARGS__);        \
        return 1;                               \
    } while (0)

static int is_flag(int x) {
    return x == 0 || x == 1;
}

/* Parameters in their ranges (as the setters), inputs finite. */
static int values_problem(const ModelData *d, char *msg, size_t len) {
    char range[120];
    for (unsigned int vr = 1; vr < VR_COUNT; vr++) {
        const VarInfo *v = var_lookup(vr);
        if (!v || (v->causality != CAUS_PARAMETER && v->causality != CAUS_INPUT))
            continue;
        const double value = var_value(d, vr);
        if (num_is_finite(value) && var_in_range(v, value))
            continue;
        var_range_text(v, range, sizeof range);
        PROBLEM("%s %s = %g is not finite or out of range (%s)",
                v->causality == CAUS_PARAMETER ? "parameter" : "input", v->name, value,
                *range ? range : "any finite value");
    }
    return 0;
}

/* Each finite field: 0, or 1 and its name in msg. */
static int finite_problem(const char *name, double value, char *msg, size_t len) {
    if (num_is_finite(value))
        return 0;
    PROBLEM("field %s = %g is not finite", name, value);
}

static int flag_problem(const char *name, int value, int max, char *msg, size_t len) {
    if (value >= 0 && value <= max)
        return 0;
    PROBLEM("field %s = %d is out of [0, %d]", name, value, max);
}

/* Outputs that must always be finite (e, e', tau_f may overflow with absurd inputs). */
static int outputs_problem(const ModelData *d, char *msg, size_t len) {
    static const char *const qd_names[3][2] = {
        { "qd[0]", "qd[1]" }, { "qd_dot[0]", "qd_dot[1]" }, { "qd_ddot[0]", "qd_ddot[1]" }
    };
    char name[40];
    for (int j = 0; j < 2; j++) {
        if (!(fabs(d->ctl.tau[j]) <= d->gains.tau_max[j]))
            PROBLEM("field ctl.tau[%d] = %g is not finite or above tau_max%d", j, d->ctl.tau[j],
                    j + 1);
        const double qd[3] = { d->qd[j], d->qd_dot[j], d->qd_ddot[j] };
        for (int i = 0; i < 3; i++) {
            if (finite_problem(qd_names[i][j], qd[i], msg, len))
                return 1;
        }
        for (int i = 0; i < N_PHI; i++) {
            snprintf(name, sizeof name, "phi[%d][%d] (estimate)", j, i);
            if (finite_problem(name, d->phi[j][i], msg, len))
                return 1;
        }
    }
    for (int j = 0; j < 2; j++) {
        snprintf(name, sizeof name, "q_obs[%d]", j);
        if (finite_problem(name, d->q_obs[j], msg, len))
            return 1;
        snprintf(name, sizeof name, "omega_obs[%d]", j);
        if (finite_problem(name, d->omega_obs[j], msg, len))
            return 1;
    }
    return finite_problem("e_y_pred", d->e_y_pred, msg, len) ||
           finite_problem("t_R", d->t_R, msg, len) ||
           flag_problem("saturated", d->saturated, 1, msg, len) ||
           flag_problem("estimating", d->estimating, 1, msg, len) ||
           flag_problem("stage", d->stage, 4, msg, len) ||
           flag_problem("ctl.saturated", d->ctl.saturated, 3, msg, len) ||
           flag_problem("ctl.nonfinite", d->ctl.nonfinite, 3, msg, len) ||
           flag_problem("ctl.update_rejected", d->ctl.update_rejected, 1, msg, len);
}

/* The instance state is one this FMU enters, and the plan exists exactly after initialisation. */
static int mode_problem(const ModelData *d, char *msg, size_t len) {
    const int before = d->state == Instantiated || d->state == InitializationMode;
    const int after = d->state == StepComplete || d->state == Terminated;
    if (!before && !after)
        PROBLEM("field state = %d is not an instance state of this FMU", (int)d->state);
    if (!is_flag(d->plan_ok) || d->plan_ok != after)
        PROBLEM("field plan_ok = %d contradicts state = %d (a plan exists exactly after "
                "exitInitializationMode)", d->plan_ok, (int)d->state);
    return finite_problem("startTime", d->startTime, msg, len) ||
           finite_problem("time", d->time, msg, len);
}

static int plans_equal(const Plan *a, const Plan *b) {
    int same = a->t_r == b->t_r && a->t_f == b->t_f && a->t_S1 == b->t_S1 && a->t_S2 == b->t_S2;
    same = same && a->t_end == b->t_end && a->n_solutions == b->n_solutions;
    same = same && a->n_real_roots == b->n_real_roots && a->joint == b->joint;
    for (int j = 0; j < 2; j++) {
        same = same && a->theta_r[j] == b->theta_r[j] && a->w[j] == b->w[j];
        same = same && a->t_start[j] == b->t_start[j] && a->Ta[j] == b->Ta[j];
        same = same && a->Td[j] == b->Td[j] && a->theta0[j] == b->theta0[j];
    }
    return same;
}

/* t_t_plan, t_c_plan as release_on_grid allows them, and t_r on the grid where it must be. */
static int grid_problem(const ModelData *d, char *msg, size_t len) {
    const int keeps_t_t = d->release_on_grid != 2;
    const int keeps_t_c = d->release_on_grid != 1;
    if (keeps_t_t && d->t_t_plan != d->t_t)
        PROBLEM("field t_t_plan = %g is not t_t = %g (release_on_grid = %d keeps t_t)",
                d->t_t_plan, d->t_t, d->release_on_grid);
    if (keeps_t_c && d->t_c_plan != d->t_c)
        PROBLEM("field t_c_plan = %g is not t_c = %g (release_on_grid = %d keeps t_c)",
                d->t_c_plan, d->t_c, d->release_on_grid);
    if (!var_in_range(var_lookup(vr_t_t), d->t_t_plan))
        PROBLEM("field t_t_plan = %g is out of the range of t_t", d->t_t_plan);
    if (!var_in_range(var_lookup(vr_t_c), d->t_c_plan) || !(d->t_c_plan < d->t_t_plan))
        PROBLEM("field t_c_plan = %g is out of the range of t_c or not below t_t_plan",
                d->t_c_plan);
    if (d->k_r != (int)lm_floor(d->plan.t_r / d->Ts + 0.5) || d->k_r < 1)
        PROBLEM("field k_r = %d is not round(t_r / Ts) of the plan", d->k_r);
    if (d->release_on_grid != 0 && !(fabs(d->plan.t_r - d->k_r * d->Ts) <= 1e-12))
        PROBLEM("field plan.t_r = %.17g is not on the sample grid (release_on_grid = %d)",
                d->plan.t_r, d->release_on_grid);
    return 0;
}

/* The plan is the one the parameters give (t_t_plan, t_c_plan), within the limits. */
static int plan_problem(const ModelData *d, char *msg, size_t len) {
    PlanInput in;
    Plan plan;
    double tau[2];
    if (model_params_problem(d, msg, len) || grid_problem(d, msg, len))
        return 1;
    model_plan_input(d, &in);
    in.t_t = d->t_t_plan;
    in.t_c = d->t_c_plan;
    if (plan_compute(&in, &plan, NULL, 0) != PLAN_OK || !plans_equal(&plan, &d->plan))
        PROBLEM("field plan is not the plan of the parameters (t_t_plan = %g, t_c_plan = %g)",
                d->t_t_plan, d->t_c_plan);
    if (model_plan_problem(d, tau, msg, len))
        return 1;
    if (tau[0] != d->tau_plan_max[0] || tau[1] != d->tau_plan_max[1])
        PROBLEM("field tau_plan_max = (%g, %g) is not the plan's (%g, %g)", d->tau_plan_max[0],
                d->tau_plan_max[1], tau[0], tau[1]);
    return 0;
}

/* Sample counter, communication time and the release bookkeeping agree. */
static int time_problem(const ModelData *d, char *msg, size_t len) {
    if (d->n < 0 || d->n > MODEL_MAX_SAMPLES)
        PROBLEM("field n = %lld (samples done) is out of [0, %lld]", d->n, MODEL_MAX_SAMPLES);
    if (d->n == 0 && d->time != d->startTime)
        PROBLEM("field time = %.17g is not startTime = %.17g before the first sample", d->time,
                d->startTime);
    const double last = d->startTime + (double)(d->n - 1) * d->Ts;
    if (d->n > 0 && !(d->time > last && d->time <= d->startTime + (double)d->n * d->Ts))
        PROBLEM("field time = %.17g is not after sample n - 1 = %lld and at most sample n",
                d->time, d->n - 1);
    if (d->sat_count < 0 || (long long)d->sat_count > d->n)
        PROBLEM("field sat_count = %d is out of [0, n = %lld]", d->sat_count, d->n);
    if (flag_problem("sat_warned", d->sat_warned, 1, msg, len) ||
        flag_problem("window_logged", d->window_logged, 1, msg, len) ||
        flag_problem("predictor_warned", d->predictor_warned, 1, msg, len) ||
        flag_problem("nonfinite_warned", d->nonfinite_warned, 1, msg, len))
        return 1;
    if (d->estimating && !(d->mode >= 1 && d->n - 1 < (long long)d->k_r - d->n_est_stop))
        PROBLEM("field estimating = 1 after estimation stopped (sample %lld)", d->n - 1);
    return 0;
}

static int gains_equal(const ObserverGain *a, const ObserverGain *b) {
    int same = a->n_meas == b->n_meas && a->iterations == b->iterations;
    for (int i = 0; i < OBS_NX; i++) {
        for (int j = 0; j < OBS_MAX_MEAS; j++) {
            same = same && a->K[i][j] == b->K[i][j];
        }
    }
    for (int j = 0; j < OBS_MAX_MEAS; j++) {
        same = same && a->innov_sd[j] == b->innov_sd[j];
    }
    return same;
}

/* The bank of belt observers: on exactly when the parameters say, its candidates the grid of
   belt_identify_lo/hi/points, flags 0 or 1, states and sums finite, the active candidate valid
   and the observer's state and belt_identified its own. (The candidates' gains are checked for
   finiteness only: designing them again would cost a millisecond per state.) */
static int bank_problem(const ModelData *d, char *msg, size_t len) {
    const BeltBank *b = &d->bank;
    const int want = d->belt_identify && d->mode >= 1 && d->output_delay == 0;
    if (flag_problem("bank_on", d->bank_on, 1, msg, len))
        return 1;
    if (d->bank_on && !want)   /* 0 with want: left out for the throw (too few candidates) */
        PROBLEM("field bank_on = %d is not what belt_identify, mode and output_delay say",
                d->bank_on);
    if (!d->bank_on) {
        if (d->belt_identified != d->belt_stiffness)
            PROBLEM("field belt_identified = %g is not belt_stiffness without the bank",
                    d->belt_identified);
        return 0;
    }
    if (b->n != d->belt_identify_points || b->active < 0 || b->active >= b->n || !b->ok[b->active]
        || b->samples < 0 || b->samples > BANK_MAX_SAMPLES)
        PROBLEM("field bank (n = %d, active = %d, samples = %d) is not a bank of "
                "belt_identify_points = %d candidates with a valid active one", b->n, b->active,
                b->samples, d->belt_identify_points);
    for (int i = 0; i < b->n; i++) {
        const double k = bank_candidate(d->belt_identify_lo, d->belt_identify_hi, b->n, i);
        if (b->k[i] != k || flag_problem("bank.ok", b->ok[i], 1, msg, len))
            PROBLEM("field bank.k[%d] = %g or bank.ok[%d] = %d is not the candidate grid", i,
                    b->k[i], i, b->ok[i]);
        if (!b->ok[i])
            continue;
        int finite = num_is_finite(b->sum[i]) && b->sum[i] >= 0.0 && num_is_finite(b->nis[i]);
        for (int j = 0; j < OBS_NX; j++)
            finite &= num_is_finite(b->x[i][j]) != 0;
        for (int j = 0; j < OBS_NX * OBS_MAX_MEAS; j++)
            finite &= num_is_finite(b->gain[i].K[j / OBS_MAX_MEAS][j % OBS_MAX_MEAS]) != 0;
        if (!finite)
            PROBLEM("field bank candidate %d has a state, gain or sum that is not finite", i);
    }
    if (memcmp(d->obs_x, b->x[b->active], sizeof d->obs_x) != 0 ||
        d->belt_identified != b->k[b->active])
        PROBLEM("field obs_x or belt_identified is not the active bank candidate's");
    return 0;
}

/* The bank's gain cache (kept across throws): a flag 0 or 1, a grid the bank can hold, finite
   gains. (Its gains are not designed again: a key it does not match is designed afresh.) */
static int bank_cache_problem(const ModelData *d, char *msg, size_t len) {
    const BankGainCache *c = &d->bank_cache;
    if (flag_problem("bank_cache.valid", c->valid, 1, msg, len))
        return 1;
    if (!c->valid)
        return 0;
    if (c->n < 2 || c->n > BANK_MAX)
        PROBLEM("field bank_cache.n = %d is out of [2, %d]", c->n, BANK_MAX);
    for (int i = 0; i < c->n; i++) {
        int finite = !flag_problem("bank_cache.ok", c->ok[i], 1, msg, len);
        for (int j = 0; j < OBS_NX * OBS_MAX_MEAS; j++)
            finite &= num_is_finite(c->gain[i].K[j / OBS_MAX_MEAS][j % OBS_MAX_MEAS]) != 0;
        if (!finite)
            PROBLEM("field bank_cache candidate %d has a flag or gain that is not valid", i);
    }
    return 0;
}

/* The observer's state, gain and dense output: finite, sized as link_state_source says, its
   rigid model and gain the ones exitInitializationMode designs. */
static int observer_problem(const ModelData *d, char *msg, size_t len) {
    ObserverGain g;
    double phi[2][N_PHI];
    int fallback;
    char why[600];
    const FlexTrajectory *t = &d->obs_traj;
    if (flag_problem("obs_on", d->obs_on, 1, msg, len) ||
        flag_problem("obs_warned", d->obs_warned, 1, msg, len) ||
        flag_problem("obs_fallback", d->obs_fallback, 1, msg, len))
        return 1;
    if (d->link_state_source == 0 && d->obs_on)
        PROBLEM("field obs_on = 1 although link_state_source = 0");
    if (!(num_is_finite(d->obs_nis) && d->obs_nis >= 0.0) ||
        d->obs_innovation != lm_sqrt(d->obs_nis))
        PROBLEM("field obs_nis = %g is not a finite value >= 0 with obs_innovation its root",
                d->obs_nis);
    if (bank_cache_problem(d, msg, len))
        return 1;
    if (d->link_state_source == 0 || !d->obs_on)
        return 0;      /* off, or stopped (then its state is not used again in this throw) */
    const int design_ok = observer_design(d, phi, &g, &fallback, why, sizeof why);
    if (!design_ok || !gains_equal(&g, &d->obs_gain))
        PROBLEM("field obs_gain is not the observer gain of the parameters");
    if (fallback != d->obs_fallback || memcmp(phi, d->obs_phi, sizeof phi) != 0)
        PROBLEM("field obs_phi (obs_fallback = %d) is not the observer's model of the parameters",
                d->obs_fallback);
    for (int i = 0; i < OBS_NX; i++) {
        if (!num_is_finite(d->obs_x[i]))
            PROBLEM("field obs_x[%d] = %g is not finite", i, d->obs_x[i]);
    }
    if (bank_problem(d, msg, len))
        return 1;
    const int covers = t->n == 0 || fabs(t->n * t->h - d->Ts) <= 1e-12;
    if (t->n < 0 || t->n > FLEX_MAX_SUBSTEPS || !covers)
        PROBLEM("field obs_traj (%d substeps of %g s) does not cover one sample", t->n, t->h);
    for (int i = 0; i <= t->n; i++) {
        for (int j = 0; j < FLEX_NX; j++) {
            if (!num_is_finite(t->x[i][j]) || !num_is_finite(t->xdot[i][j]))
                PROBLEM("field obs_traj node %d is not finite", i);
        }
    }
    return 0;
}

static int delay_problem(const ModelData *d, char *msg, size_t len) {
    if (!(d->release_delay >= 0.0 && d->release_delay < d->Ts))
        PROBLEM("field release_delay = %g is out of [0, Ts)", d->release_delay);
    if (d->release_delay != 0.0 && (!d->released || !d->release_subsample))
        PROBLEM("field release_delay = %g is not 0 although released = %d, release_subsample = %d",
                d->release_delay, d->released, d->release_subsample);
    if (d->released && d->t_R != d->t_release + d->release_delay)
        PROBLEM("field t_R = %.17g is not t_release + release_delay = %.17g after the release",
                d->t_R, d->t_release + d->release_delay);
    const double prev = d->release_prev_abs;
    if (!(prev == -1.0 || (prev >= 0.0 && prev < 1e300)))
        PROBLEM("field release_prev_abs = %g is neither -1 (no previous prediction) nor a finite "
                "|e_y| >= 0", prev);
    if (prev != -1.0 && d->release_rule != 1)
        PROBLEM("field release_prev_abs = %g is set although release_rule = %d", prev,
                d->release_rule);
    return 0;
}

/* output_delay = 1: the prediction's flags, finite state and torque in flight, and its gain the
   one exitInitializationMode computes. */
static int lookahead_problem(const ModelData *d, char *msg, size_t len) {
    const Lookahead *a = &d->ahead;
    ObserverGain g;
    char why[400];
    if (flag_problem("ahead.started", a->started, 1, msg, len) ||
        flag_problem("ahead.warned", a->warned, 1, msg, len))
        return 1;
    for (int i = 0; i < OBS_NX; i++) {
        if (!num_is_finite(a->x[i]) || !num_is_finite(a->pred[i]))
            PROBLEM("field ahead.x[%d] = %g or ahead.pred[%d] = %g is not finite", i, a->x[i], i,
                    a->pred[i]);
    }
    for (int j = 0; j < 2; j++) {
        if (!(fabs(a->tau_flight[j]) <= d->gains.tau_max[j]))
            PROBLEM("field ahead.tau_flight[%d] = %g is not within the torque limit %g", j,
                    a->tau_flight[j], d->gains.tau_max[j]);
    }
    if (d->output_delay == 0)
        return 0;
    if (lookahead_design(d, &g, why, sizeof why) != 1 || !gains_equal(&g, &d->ahead_gain))
        PROBLEM("field ahead_gain is not the prediction's observer gain of the parameters");
    return 0;
}

static int release_problem(const ModelData *d, char *msg, size_t len) {
    const ReleaseWindow w = model_release_window(d);
    const long long k_first = w.first;
    const long long k_last = w.last;
    /* the law of FMU sample n is the one of sample n + output_delay */
    const long long n_law = d->n + d->output_delay;
    if (flag_problem("released", d->released, 1, msg, len) || delay_problem(d, msg, len) ||
        observer_problem(d, msg, len) || lookahead_problem(d, msg, len))
        return 1;
    if (!d->released) {
        if (d->k_release != -1)
            PROBLEM("field k_release = %lld is not -1 although released = 0", d->k_release);
        if (d->t_release != -1.0)
            PROBLEM("field t_release = %g is not -1 although released = 0", d->t_release);
        if (n_law > k_last)
            PROBLEM("field released = 0 after sample %lld, the last the release can come at",
                    k_last);
        return 0;
    }
    if (d->k_release < k_first || d->k_release > k_last || d->k_release >= n_law)
        PROBLEM("field k_release = %lld is not a release sample in [%lld, %lld] before n = %lld",
                d->k_release, k_first, k_last, n_law);
    const double t_release = d->startTime + (double)d->k_release * d->Ts;
    if (d->t_release != t_release)
        PROBLEM("field t_release = %.17g is not the time of sample k_release = %lld",
                d->t_release, d->k_release);
    return 0;
}

/* The rate filter (rate_estimate) and the sensing check: finite, flags 0 or 1, coarse only with
   rate_estimate = 2, the gains the design of rate_estimate_angle_sd and rate_estimate_accel_sd. */
static int rate_filter_problem(const ModelData *d, char *msg, size_t len) {
    for (int j = 0; j < 2; j++) {
        if (finite_problem("rate_f.q", d->rate_f.q[j], msg, len) ||
            finite_problem("rate_f.w", d->rate_f.w[j], msg, len) ||
            finite_problem("rate_f.a", d->rate_f.a[j], msg, len) ||
            finite_problem("omega_law", d->omega_law[j], msg, len) ||
            finite_problem("rate_noise_sum", d->rate_noise_sum[j], msg, len))
            return 1;
    }
    if (finite_problem("rate_noise", d->rate_noise, msg, len) ||
        flag_problem("rate_noise_n", d->rate_noise_n, INT_MAX, msg, len) ||
        flag_problem("coarse_sensing", d->coarse_sensing, 1, msg, len) ||
        flag_problem("coarse_next", d->coarse_next, 1, msg, len) ||
        flag_problem("rate_f.started", d->rate_f.started, 1, msg, len) ||
        flag_problem("rate_f.settled", d->rate_f.settled, 1, msg, len))
        return 1;
    if (d->coarse_sensing && d->rate_estimate != 2)
        PROBLEM("field coarse_sensing = 1 although rate_estimate = %d", d->rate_estimate);
    RateFilterGains g;
    if (d->rate_estimate &&
        (!rate_filter_gains(d->rate_estimate_angle_sd, d->rate_estimate_accel_sd, d->Ts, &g) ||
         g.alpha != d->rate_gains.alpha || g.beta != d->rate_gains.beta))
        PROBLEM("field rate_gains (%g, %g) is not the rate filter's design for "
                "rate_estimate_angle_sd and rate_estimate_accel_sd", d->rate_gains.alpha,
                d->rate_gains.beta);
    return 0;
}

int model_state_problem(const ModelData *d, char *msg, size_t len) {
    if (mode_problem(d, msg, len) || values_problem(d, msg, len) || outputs_problem(d, msg, len))
        return 1;
    if (!d->plan_ok)
        return 0; /* the run state is set anew at exitInitializationMode */
    if (plan_problem(d, msg, len) || time_problem(d, msg, len))
        return 1;
    return release_problem(d, msg, len) || adapt_state_problem(d, msg, len) ||
           rate_filter_problem(d, msg, len) || landing_state_problem(d, msg, len);
}
