#include "model.h"

#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "adapt_setup.h"
#include "instance.h"
#include "observer_setup.h"
#include "plan_check.h"
#include "plan_grid.h"
#include "release.h"
#include "variables.h"

/* One doStep covers at most this many sample periods (those after the throw are fast-forwarded,
   the others are bounded by the plan's 1e7 samples); the FMU's time stays below MAX_SAMPLES. */
#define MAX_STEP_SAMPLES 1e12

void model_set_defaults(ModelData *d) {
    memset(d, 0, sizeof *d);
    var_set_starts(d);
    d->t_release = -1.0;
    d->state = Instantiated;
}

double model_time(const ModelData *d) {
    return d->time;
}

static Status fail(ModelInstance *comp, const char *name, double value, const char *why) {
    instance_log(comp, StatusError, LOG_ERROR, "Parameter %s = %.12g: %s", name, value, why);
    return StatusError;
}

static void predictor_input(const ModelData *d, PredictorInput *pi) {
    pi->l1 = d->l1;
    pi->l2 = d->l2;
    pi->g = d->g;
    pi->x_e = d->x_e;
    pi->y_e = d->y_e;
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
static Status move_to_grid(ModelInstance *comp, PlanInput *in) {
    const ModelData *d = &comp->d;
    char msg[600];
    GridPlan g;
    const GridMode mode = (GridMode)d->release_on_grid;
    const int found = plan_on_grid(in, mode, d->Ts, d->t_r_target, &g, msg, sizeof msg);
    if (found < 0)
        return fail(comp, "x_r", d->x_r, msg);
    if (found == 0) {
        if (d->t_r_target > 0.0)
            return fail(comp, "t_r_target", d->t_r_target, msg);
        return fail(comp, mode == GRID_MOVE_T_C ? "t_c" : "t_t",
                    mode == GRID_MOVE_T_C ? d->t_c : d->t_t, msg);
    }
    instance_log(comp, StatusOK, LOG_EVENTS,
                 "release on the sample grid (release_on_grid = %d): t_t = %.15g s, t_c = %.15g s "
                 "plan the release at sample %ld", d->release_on_grid, g.t_t, g.t_c, g.k);
    in->t_t = g.t_t;
    in->t_c = g.t_c;
    return StatusOK;
}

/* Plan the trajectory (Eq. 15-18) and its release sample. */
static Status plan(ModelInstance *comp) {
    ModelData *d = &comp->d;
    char msg[600];
    PlanInput in;
    model_plan_input(d, &in);
    if (d->release_on_grid != GRID_OFF && move_to_grid(comp, &in) != StatusOK)
        return StatusError;
    d->t_t_plan = in.t_t;
    d->t_c_plan = in.t_c;
    const PlanResult pr = plan_compute(&in, &d->plan, msg, sizeof msg);
    if (pr == PLAN_OUT_OF_REACH || pr == PLAN_SINGULAR)
        return fail(comp, "x_r", d->x_r, msg);
    if (pr != PLAN_OK)
        return fail(comp, "t_t", d->t_t, msg);
    instance_log(comp, StatusOK, LOG_EVENTS, "%s", msg);
    const double kr = floor(d->plan.t_r / d->Ts + 0.5);
    if (kr < 1.0 || kr > 1e9)
        return fail(comp, "Ts", d->Ts,
                    "gives a planned release sample round(t_r / Ts) < 1 or absurdly large");
    d->k_r = (int)kr;
    if (fabs(d->plan.t_r - d->k_r * d->Ts) > 1e-9)
        instance_log(comp, StatusWarning, LOG_WARNING,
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
    d->adapt_skipped = 0;
    d->n = 0;
    d->time = d->startTime;
    d->released = 0;
    d->k_release = -1;
    d->t_release = -1.0;
    d->sat_count = 0;
    d->sat_warned = 0;
    d->window_logged = 0;
    d->predictor_warned = 0;
    d->nonfinite_warned = 0;
    d->e_y_pred = 0.0;
    d->release_delay = 0.0;
    d->t_R = d->startTime + d->k_r * d->Ts;
}

static void observer_measurement(const ModelData *d, double y[OBS_MAX_MEAS]) {
    y[0] = d->q_m[0];
    y[1] = d->q_m[1];
    y[2] = d->theta2_l;
}

/* The link state the predictions use: the observer's, or the motor encoders. */
static void link_state(ModelData *d, const double omega_m[2]) {
    d->q_obs[0] = d->obs_on ? d->obs_x[FX_TH1] : d->q_m[0];
    d->q_obs[1] = d->obs_on ? d->obs_x[FX_TH2] : d->q_m[1];
    d->omega_obs[0] = d->obs_on ? d->obs_x[FX_W1] : omega_m[0];
    d->omega_obs[1] = d->obs_on ? d->obs_x[FX_W2] : omega_m[1];
}

/* Stop the observer for the rest of the throw: the predictions use the motor encoders. */
static void observer_stop(ModelInstance *comp, long long k, const char *why) {
    ModelData *d = &comp->d;
    d->obs_on = 0;
    d->obs_traj.n = 0;
    memset(d->obs_x, 0, sizeof d->obs_x); /* unused from now on; an FMU state stays finite */
    if (d->obs_warned)
        return;
    d->obs_warned = 1;
    instance_log(comp, StatusWarning, LOG_WARNING,
                 "sample %lld: the belt observer stops (%s; M22 estimate %.6g, rotor2_inertia "
                 "%.6g kg m^2): the predictions use the motor encoders from now on", k, why,
                 d->phi[1][1], d->rotor2_inertia);
}

/* belt_identify in modes 1 and 2 (output_delay = 0): the bank of candidate belts, designed with
   the observer's rigid model m, started from y; the observer's state is its active one's. */
static Status bank_init(ModelInstance *comp, const FlexModel *m, const double y[OBS_MAX_MEAS]) {
    ModelData *d = &comp->d;
    char why[300];
    memset(&d->bank, 0, sizeof d->bank);   /* bank_on = 0, belt_identified: observer_init */
    if (!d->belt_identify || d->mode == 0 || d->output_delay != 0)
        return StatusOK;
    const int valid = bank_start(&d->bank, m, observer_cos_elbow(d), d->Ts, d->obs_gain.n_meas,
                                 d->belt_identify_lo,
                                 d->belt_identify_hi, d->belt_identify_points, y, d->omega_m);
    if (valid < 3) {
        snprintf(why, sizeof why, "only %d of the %d candidate belts in [%.6g, %.6g] N m/rad can "
                 "be modelled by the belt observer (at most %d RK4 substeps per sample, a valid "
                 "link inertia); lower belt_identify_hi or set belt_identify = 0", valid,
                 d->belt_identify_points, d->belt_identify_lo, d->belt_identify_hi,
                 FLEX_MAX_SUBSTEPS);
        return fail(comp, "belt_identify_hi", d->belt_identify_hi, why);
    }
    d->bank_on = 1;
    memcpy(d->obs_x, d->bank.x[d->bank.active], sizeof d->obs_x);
    d->belt_identified = d->bank.k[d->bank.active];
    return StatusOK;
}

/* The belt observer's rigid model and gain (observer_setup.c) and its start at the measurement
   of exitInitializationMode. */
static Status observer_init(ModelInstance *comp) {
    ModelData *d = &comp->d;
    char msg[600];
    FlexModel m;
    double y[OBS_MAX_MEAS];
    d->obs_on = 0;
    d->obs_warned = 0;
    d->obs_fallback = 0;
    d->bank_on = 0;
    d->belt_identified = d->belt_stiffness;
    d->obs_nis = 0.0;
    d->obs_innovation = 0.0;
    d->obs_traj.n = 0;
    memset(d->obs_phi, 0, sizeof d->obs_phi);
    if (d->link_state_source == 0)
        return StatusOK;
    if (!observer_design(d, d->obs_phi, &d->obs_gain, &d->obs_fallback, msg, sizeof msg)) {
        instance_log(comp, StatusError, LOG_ERROR, "%s", msg);
        return StatusError;
    }
    if (d->obs_fallback)
        instance_log(comp, StatusWarning, LOG_WARNING,
                     "the belt observer's model is not valid with the estimates this throw starts "
                     "from (M22 estimate %.6g, rotor2_inertia %.6g kg m^2): it uses the nominal "
                     "model for this throw", d->phi_start[1][1], d->rotor2_inertia);
    observer_flex_model(d, (const double(*)[N_PHI])d->obs_phi, &m);
    observer_measurement(d, y);
    observer_start(&m, d->obs_gain.n_meas, y, d->omega_m, d->obs_x);
    d->obs_on = 1;
    return bank_init(comp, &m, y);
}

/* This sample's measurement into the observer; an overflow (absurd measurements) stops it. */
static void observer_update(ModelInstance *comp, long long k) {
    ModelData *d = &comp->d;
    double y[OBS_MAX_MEAS];
    double nis;
    observer_measurement(d, y);
    if (d->bank_on) {
        if (!bank_correct(&d->bank, y)) {
            observer_stop(comp, k, "every candidate of the belt identification overflowed with "
                          "the measurements");
            return;
        }
        memcpy(d->obs_x, d->bank.x[d->bank.active], sizeof d->obs_x);
        d->belt_identified = d->bank.k[d->bank.active];
        nis = d->bank.nis[d->bank.active];
    } else {
        nis = observer_correct(&d->obs_gain, y, d->obs_x);
        for (int i = 0; i < OBS_NX; i++) {
            if (!isfinite(d->obs_x[i]) || !isfinite(nis)) {
                observer_stop(comp, k, "its state overflowed with the measurements");
                return;
            }
        }
    }
    d->obs_nis += OBS_INNOVATION_ALPHA * (nis - d->obs_nis);
    d->obs_innovation = sqrt(d->obs_nis);
}

/* The observer over this sample with the torque just computed: its dense output is the
   predictor's flexible start, its end the next prior. */
static void observer_propagate(ModelInstance *comp, long long k) {
    ModelData *d = &comp->d;
    FlexModel m;
    if (!d->obs_on)
        return;
    observer_propagation_model(d, &m);
    if (d->bank_on) {
        if (bank_propagate(&d->bank, &m, d->ctl.tau, d->Ts, &d->obs_traj)) {
            memcpy(d->obs_x, d->bank.x[d->bank.active], sizeof d->obs_x);
            return;
        }
        observer_stop(comp, k, "the identified belt's model is not valid with the current "
                      "estimates, or its state overflowed");
        return;
    }
    if (!flex_propagate(&m, d->obs_x, d->ctl.tau, d->Ts, &d->obs_traj))
        observer_stop(comp, k, "its model is not valid with the current estimates, or its "
                      "state overflowed");
}

/* output_delay = 1: the gain of the prediction's observer (as the belt observer's, also when
   link_state_source = 0); a model that cannot carry it is refused. */
static Status lookahead_init(ModelInstance *comp) {
    ModelData *d = &comp->d;
    char msg[400];
    char why[480];
    if (d->output_delay == 0)
        return StatusOK;
    const int design = lookahead_design(d, &d->ahead_gain, msg, sizeof msg);
    if (design == 0) {
        snprintf(why, sizeof why, "the prediction of the next sample needs the belt model: %s",
                 msg);
        return fail(comp, "output_delay", 1.0, why);
    }
    if (design < 0)
        return fail(comp, "output_delay", 1.0,
                    "the prediction of the next sample needs more than 32 RK4 substeps per "
                    "sample for this belt mode; lower belt_stiffness or Ts");
    return StatusOK;
}

Status model_exit_initialization(ModelInstance *comp) {
    ModelData *d = &comp->d;
    d->plan_ok = 0;
    if (model_validate(comp) != StatusOK)
        return StatusError;
    if (plan(comp) != StatusOK)
        return StatusError;
    /* the start estimates and what the plan must allow: sample counts before k_r, a bounded
       motion, the torque limits */
    if (adapt_start(comp) != StatusOK)
        return StatusError;
    d->plan_ok = 1;
    start_throw(d);
    if (observer_init(comp) != StatusOK || lookahead_init(comp) != StatusOK) {
        d->plan_ok = 0;
        return StatusError;
    }
    model_sample(comp, 0, 1);
    lookahead_start(&d->ahead, d->ctl.tau);
    return StatusOK;
}

static void do_release(ModelInstance *comp, long long k, double delay, const char *why) {
    ModelData *d = &comp->d;
    d->released = 1;
    d->k_release = k;
    d->t_release = d->startTime + (double)k * d->Ts;
    d->release_delay = delay;
    d->t_R = d->t_release + delay;
    instance_log(comp, StatusOK, LOG_EVENTS,
                 "release at sample %lld + %.6g s (t = %.9g s, planned sample %d), predicted "
                 "target error %.6g m: %s", k, delay, d->t_R, d->k_r, d->e_y_pred, why);
}

static void apply_release(ModelInstance *comp, long long k, const ReleaseDecision *r) {
    ModelData *d = &comp->d;
    if (r->t_R_sample >= 0)
        d->t_R = d->startTime + (double)r->t_R_sample * d->Ts + r->t_R_delay;
    if (r->e_y_valid)
        d->e_y_pred = r->e_y;
    if (r->release != RELEASE_NOT_YET)
        do_release(comp, k, r->delay, release_reason_text(r->release));
}

static int stage_at(const Plan *p, double t) {
    if (t < fmin(p->t_start[0], p->t_start[1]))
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
        control_nominal(&d->gains, d->qd, d->qd_dot, d->qd_ddot, d->q_m, d->omega_m,
                        (const double(*)[N_PHI])d->phi0, &d->ctl);
    } else if (d->adapt_robust) {
        AdaptState scratch = d->adapt_state; /* the preview leaves the filters alone */
        control_adaptive_robust(&d->gains, &d->adapt, preview ? &scratch : &d->adapt_state, d->qd,
                                d->qd_dot, d->qd_ddot, d->q_m, d->omega_m, d->phi, d->estimating,
                                &d->ctl);
    } else {
        control_adaptive(&d->gains, d->qd, d->qd_dot, d->qd_ddot, d->q_m, d->omega_m, d->phi,
                         d->estimating, &d->ctl);
    }
    if (d->ctl.update_rejected || d->ctl.update_skipped)
        d->estimating = 0;
    if (!preview && d->ctl.update_skipped && d->adapt_skipped < INT_MAX)
        d->adapt_skipped++;
    d->saturated = d->ctl.saturated != 0;
}

/* The once-per-throw warnings and the saturation count of sample k. */
static void count_and_warn(ModelInstance *comp, long long k) {
    ModelData *d = &comp->d;
    if ((d->ctl.nonfinite || d->ctl.update_rejected) && !d->nonfinite_warned) {
        d->nonfinite_warned = 1;
        instance_log(comp, StatusWarning, LOG_WARNING,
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
    instance_log(comp, StatusWarning, LOG_WARNING,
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

/* Modes 0/1: the planned instant, with release_subsample t_r itself (the sample floor(t_r / Ts)
   and the rest as the delay; on the grid to 1e-12 s the sample itself), else sample k_r. */
static void planned_instant(const ModelData *d, long *k_rel, double *delay) {
    *k_rel = d->k_r;
    *delay = 0.0;
    if (!d->release_subsample)
        return;
    *k_rel = (long)floor(d->plan.t_r / d->Ts + 1e-9);
    *delay = d->plan.t_r - (double)*k_rel * d->Ts;
    if (!(*delay > 1e-12) || !(*delay < d->Ts))
        *delay = 0.0;
}

/* Mode 2 in the window (k <= k_last: the release comes at the latest there, and no sample
   before the release is fast-forwarded): predict, then decide. */
static void modify_release(ModelInstance *comp, long k) {
    ModelData *d = &comp->d;
    const long k0 = (long)d->k_r - d->n_mod_before;
    const long k_last = (long)d->k_r + d->n_mod_after;
    PredictorInput pi;
    PredictorStart st;
    PredictorResult res;
    if (k < k0)
        return;
    if (!d->window_logged) {
        d->window_logged = 1;
        instance_log(comp, StatusOK, LOG_EVENTS,
                     "release-time modification window: samples %ld .. %ld", k0, k_last);
    }
    predictor_input(d, &pi);
    predictor_start(d, &st);
    predict_release_time(&pi, &d->plan, (const double(*)[N_PHI])d->phi, &st, k, k_last, &res);
    if (!res.ok && !d->predictor_warned) {
        d->predictor_warned = 1;
        instance_log(comp, StatusWarning, LOG_WARNING,
                     "estimated inertia matrix not positive definite at sample %ld: no "
                     "prediction, release at the planned sample", k);
    }
    const ReleaseDecision r = release_decide(k, d->k_r, k_last, &res);
    apply_release(comp, k, &r);
}

/* Modes 0/1: release at the planned instant, predicted from the link state as in mode 2. */
static void planned_release(ModelInstance *comp, long k) {
    ModelData *d = &comp->d;
    PredictorInput pi;
    PredictorStart st;
    long k_rel;
    double delay;
    double e_y = 0.0;
    planned_instant(d, &k_rel, &delay);
    predictor_input(d, &pi);
    predictor_start(d, &st);
    const double(*phi)[N_PHI] = (const double(*)[N_PHI])(d->mode == 0 ? d->phi0 : d->phi);
    const int valid = k >= k_rel && predict_target_error(&pi, &d->plan, phi, &st, k, delay, &e_y);
    const ReleaseDecision r = release_decide_planned(k, k_rel, delay, valid, e_y);
    apply_release(comp, k, &r);
}

/* Before the release the observer takes this sample's measurement first; the control law
   stays on the motor encoders (the paper's). */
void model_sample(ModelInstance *comp, long long k, int preview) {
    ModelData *d = &comp->d;
    if (!preview && d->obs_on && !d->released && d->output_delay == 0)
        observer_update(comp, k);
    control(d, k, preview);
    if (preview) {
        if (!d->released)
            link_state(d, d->omega_m);
        return;
    }
    count_and_warn(comp, k);
    /* the rates the predictor extrapolates from without the observer: measured, low-passed by
       the robust law (release_rate_filter) */
    double omega[2];
    adapt_filter_rates(&d->adapt, &d->adapt_state, d->omega_m, omega);
    if (d->released)
        return;
    link_state(d, omega);
    observer_propagate(comp, k);
    if (d->mode == 2) {
        modify_release(comp, (long)k);
        return;
    }
    planned_release(comp, (long)k);
}

/* output_delay = 1, FMU sample k: the state at t_k+1 predicted from this sample's measurement
   and the torque in flight, then the law of sample k+1 on it (the inputs as set are kept). */
static void lookahead_sample(ModelInstance *comp, long long k) {
    ModelData *d = &comp->d;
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
        instance_log(comp, StatusWarning, LOG_WARNING,
                     "sample %lld: the prediction of the next sample failed (belt model not "
                     "valid with the estimates, or its state overflowed): this sample's law uses "
                     "the measurement", k);
    }
    if (d->obs_on && !d->released)
        memcpy(d->obs_x, d->ahead.pred, sizeof d->obs_x);
    model_sample(comp, k + 1, 0);
    memcpy(d->q_m, q, sizeof q);
    memcpy(d->omega_m, w, sizeof w);
    lookahead_commit(&d->ahead, d->ctl.tau);
}

/* After sample k, is every further sample with the same inputs the same as k? The throw is
   over: released, the estimates frozen for good, the plan in its final hold, and the rates the
   robust law blends (adapt_rate_blend) the same in sample k as in k-1. */
static int steady(const ModelData *d, long long k) {
    if (!d->released)
        return 0;
    if (d->adapt.rate_blend > 0.0 && !d->adapt_state.rates_settled)
        return 0;
    if (d->mode >= 1 && k < (long long)d->k_r - d->n_est_stop)
        return 0;
    return (double)k * d->Ts >= d->plan.t_end;
}

/* The end of a step: the count of sample instants before t_end, and the time to hold. An end
   within the tolerance of an instant counts as reaching it (the time is then that instant). */
static long long samples_before(const ModelData *d, double t_end, double *time) {
    const double m = (t_end - d->startTime) / d->Ts;
    const double r = floor(m + 0.5);
    const double grid = d->startTime + r * d->Ts;
    const double tol = fmin(1e-9 * fmax(1.0, fabs(t_end)), 1e-3 * d->Ts);
    if (fabs(t_end - grid) <= tol) {
        *time = grid;
        return (long long)r;
    }
    *time = t_end;
    return (long long)ceil(m);
}

static Status check_step(ModelInstance *comp, double t, double h, double *m) {
    const ModelData *d = &comp->d;
    const double now = d->time;
    if (!(fabs(t - now) <= 1e-9 * fmax(1.0, fabs(now)))) {
        instance_log(comp, StatusError, LOG_ERROR,
                     "doStep: currentCommunicationPoint = %.17g s is not the FMU's current time "
                     "%.17g s", t, now);
        return StatusError;
    }
    *m = h / d->Ts;
    if (!(h > 0.0) || !(*m <= MAX_STEP_SAMPLES)) {
        instance_log(comp, StatusError, LOG_ERROR,
                     "doStep: communicationStepSize = %.17g s must be > 0 and at most %g samples "
                     "of Ts = %.17g s (one doStep may not cover more); nothing was computed", h,
                     MAX_STEP_SAMPLES, d->Ts);
        return StatusError;
    }
    return StatusOK;
}

Status model_do_step(ModelInstance *comp, double currentCommunicationPoint, double h) {
    ModelData *d = &comp->d;
    double m;
    double time;
    if (check_step(comp, currentCommunicationPoint, h, &m) != StatusOK)
        return StatusError;
    long long n_end = samples_before(d, d->time + h, &time);
    if (n_end > MODEL_MAX_SAMPLES) {
        instance_log(comp, StatusError, LOG_ERROR,
                     "doStep: communicationStepSize = %.17g s would take the FMU past %g samples "
                     "of Ts (the time grid startTime + k Ts would lose its precision); nothing "
                     "was computed", h, (double)MODEL_MAX_SAMPLES);
        return StatusError;
    }
    while (d->n < n_end) {
        if (d->output_delay)
            lookahead_sample(comp, d->n);
        else
            model_sample(comp, d->n, 0);
        d->n++;
        if (d->n < n_end && steady(d, d->n - 1)) {
            const long long rest = n_end - d->n;
            if (d->saturated)
                d->sat_count = (int)fmin((double)INT_MAX, (double)d->sat_count + (double)rest);
            d->n = n_end;
        }
    }
    d->time = time;
    return StatusOK;
}
