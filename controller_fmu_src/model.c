#include "model.h"
#include "variables.h"

#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define PLAN_STAGE_NODES 17  /* torque check points per acceleration/deceleration stage */

const char *const log_category_names[LOG_N_CATEGORIES] = { "logEvents", "logStatusWarning", "logStatusError", "logAll" };

void model_set_defaults(ModelData *d) {
    memset(d, 0, sizeof *d);
    var_set_starts(d);
    d->t_release = -1.0;
    d->state = Instantiated;
}

static void vlog(ModelInstance *comp, Status status, LogCategory category, int force, const char *fmt, va_list args) {
    char msg[1024];
    /* errors are always reported; other categories only when enabled (fmi2SetDebugLogging) or forced */
    if (!comp->logMessage) return;
    if (!force && status < StatusError && !comp->logCategories[category] && !comp->logCategories[LOG_ALL]) return;
    vsnprintf(msg, sizeof msg, fmt, args);
    for (char *p = msg; *p; p++) if (*p == '%') *p = '#'; /* importers may treat the message as a format */
    comp->logMessage(comp->shell, status, log_category_names[category], msg);
}

void model_log(ModelInstance *comp, Status status, LogCategory category, const char *fmt, ...) {
    va_list args;
    va_start(args, fmt);
    vlog(comp, status, category, 0, fmt, args);
    va_end(args);
}

void model_log_returned(ModelInstance *comp, Status status, LogCategory category, const char *fmt, ...) {
    va_list args;
    va_start(args, fmt);
    vlog(comp, status, category, 1, fmt, args);
    va_end(args);
}

double model_time(const ModelData *d) { return d->startTime + (double)d->n * d->Ts; }

/* ---- variable access policy (the accessors are generated into variables.c) ---------------- */
Status var_unknown(ModelInstance *comp, const char *type, unsigned int vr) {
    model_log(comp, StatusError, LOG_ERROR, "Unknown %s value reference %u", type, vr);
    return StatusError;
}

/* "> 0", ">= 0 and <= 2", ... of a variable's range (empty if it has none) */
static void range_text(const VarInfo *v, char *buf, size_t len) {
    char lo[40] = "", hi[40] = "";
    if (v->min_kind != BOUND_NONE)
        snprintf(lo, sizeof lo, "%s %g", v->min_kind == BOUND_EXCLUSIVE ? ">" : ">=", v->min);
    if (v->max_kind != BOUND_NONE)
        snprintf(hi, sizeof hi, "%s %g", v->max_kind == BOUND_EXCLUSIVE ? "<" : "<=", v->max);
    snprintf(buf, len, "%s%s%s%s%s", lo, *lo && *hi ? " and " : "", hi, *v->unit ? " " : "", v->unit);
}

static int in_range(const VarInfo *v, double value) {
    if (v->min_kind == BOUND_INCLUSIVE && !(value >= v->min))
        return 0;
    if (v->min_kind == BOUND_EXCLUSIVE && !(value > v->min))
        return 0;
    if (v->max_kind == BOUND_INCLUSIVE && !(value <= v->max))
        return 0;
    if (v->max_kind == BOUND_EXCLUSIVE && !(value < v->max))
        return 0;
    return 1;
}

Status var_check_set(ModelInstance *comp, unsigned int vr, double value) {
    const VarInfo *v = var_lookup(vr);
    char range[120];
    if (v->causality == CAUS_OUTPUT || v->causality == CAUS_CALCULATED) {
        model_log(comp, StatusError, LOG_ERROR, "Variable %s (value reference %u) is an %s and cannot be set",
                  v->name, vr, v->causality == CAUS_OUTPUT ? "output" : "calculated parameter");
        return StatusError;
    }
    if (v->causality == CAUS_PARAMETER && !(comp->d.state & (Instantiated | InitializationMode))) {
        model_log(comp, StatusError, LOG_ERROR, "Parameter %s is fixed and can only be set before exitInitializationMode", v->name);
        return StatusError;
    }
    if (!isfinite(value)) {
        model_log(comp, StatusError, LOG_ERROR, "Variable %s: %s value refused (must be finite); value not changed",
                  v->name, isnan(value) ? "NaN" : "infinite");
        return StatusError;
    }
    if (!in_range(v, value)) {
        range_text(v, range, sizeof range);
        model_log(comp, StatusError, LOG_ERROR, "Parameter %s = %g is out of range: it must be %s; value not changed", v->name, value, range);
        return StatusError;
    }
    return StatusOK;
}

/* The value of a parameter as a double, whatever its type. */
static double param_value(ModelInstance *comp, unsigned int vr) {
    double x = 0.0;
    int i = 0;
    if (var_info[vr].type == TYPE_REAL) {
        var_get_real(comp, vr, &x);
        return x;
    }
    if (var_info[vr].type == TYPE_INTEGER)
        var_get_integer(comp, vr, &i);
    else
        var_get_boolean(comp, vr, &i);
    return (double)i;
}

static Status fail(ModelInstance *comp, const char *fmt_name, double value, const char *why) {
    model_log(comp, StatusError, LOG_ERROR, "Parameter %s = %.12g: %s", fmt_name, value, why);
    return StatusError;
}

static void predictor_input(const ModelData *d, PredictorInput *pi) {
    pi->l1 = d->l1; pi->l2 = d->l2; pi->g = d->g; pi->x_e = d->x_e; pi->y_e = d->y_e; pi->Ts = d->Ts;
    pi->latency = d->release_latency;
    for (int j = 0; j < 2; j++) { pi->Lambda[j] = d->gains.Lambda[j]; pi->KD[j] = d->gains.KD[j]; }
}

Status model_exit_initialization(ModelInstance *comp) {
    ModelData *d = &comp->d;
    char msg[600];
    d->plan_ok = 0;

    /* ranges again: parameters may come from a deserialized state */
    for (unsigned int vr = 1; vr < VR_COUNT; vr++) {
        char range[120];
        const VarInfo *v = var_lookup(vr);
        if (!v || v->causality != CAUS_PARAMETER || in_range(v, param_value(comp, vr)))
            continue;
        range_text(v, range, sizeof range);
        snprintf(msg, sizeof msg, "must be %s", range);
        return fail(comp, v->name, param_value(comp, vr), msg);
    }

    const double kappa = penalty_factor(&d->gains);
    if (!(kappa > 0.0 && kappa < 2.0)) {
        snprintf(msg, sizeof msg, "penalty step unstable: (gamma1_M12 lambda_pen1 + gamma2_M12 lambda_pen2)/2 = %.6g must lie in (0, 2) "
                 "(the difference of the two M12 estimates is multiplied by 1 - that each sample)", kappa);
        return fail(comp, "lambda_pen1", d->gains.lambda_pen[0], msg);
    }
    {
        const double m12 = 0.5 * (d->phi0[0][0] + d->phi0[1][0]);
        if (!(d->phi0[0][1] > 0.0)) return fail(comp, "phi1_M11_0", d->phi0[0][1], "must be > 0 (inertia)");
        if (!(d->phi0[1][1] > 0.0)) return fail(comp, "phi2_M22_0", d->phi0[1][1], "must be > 0 (inertia)");
        if (!(d->phi0[0][1] * d->phi0[1][1] > m12 * m12))
            return fail(comp, "phi1_M12_0", d->phi0[0][0], "the initial inertia matrix must be positive definite: M11 M22 > M12^2");
    }

    PlanInput in = { d->l1, d->l2, d->g, d->x_e, d->y_e, d->x_r, d->y_r, d->t_t, d->t_c, d->T_dec, { d->theta0[0], d->theta0[1] } };
    const PlanResult pr = plan_compute(&in, &d->plan, msg, sizeof msg);
    if (pr == PLAN_OUT_OF_REACH || pr == PLAN_SINGULAR) return fail(comp, "x_r", d->x_r, msg);
    if (pr != PLAN_OK) return fail(comp, "t_t", d->t_t, msg);
    model_log(comp, StatusOK, LOG_EVENTS, "%s", msg);

    const double kr = floor(d->plan.t_r / d->Ts + 0.5);
    if (kr < 1.0 || kr > 1e9) return fail(comp, "Ts", d->Ts, "gives a planned release sample round(t_r / Ts) < 1 or absurdly large");
    d->k_r = (int)kr;
    if (fabs(d->plan.t_r - d->k_r * d->Ts) > 1e-9)
        model_log(comp, StatusWarning, LOG_WARNING, "planned release time t_r = %.12g s is not on the sample grid; releasing at sample k_r = %d (t = %.12g s), "
                  "offset %.3g s. Choose t_c so that t_r is a multiple of Ts", d->plan.t_r, d->k_r, d->k_r * d->Ts, d->k_r * d->Ts - d->plan.t_r);
    if (d->n_est_stop > d->k_r) {
        model_log(comp, StatusError, LOG_ERROR, "Parameter n_est_stop = %d: must be <= k_r_plan = %d (estimation stops n_est_stop samples before the planned release)", d->n_est_stop, d->k_r);
        return StatusError;
    }
    if (d->n_mod_before > d->k_r) {
        model_log(comp, StatusError, LOG_ERROR, "Parameter n_mod_before = %d: must be <= k_r_plan = %d (the window cannot start before sample 0)", d->n_mod_before, d->k_r);
        return StatusError;
    }
    if (d->n_est_stop < 0 || d->n_mod_before < 0 || d->n_mod_after < 0) {
        model_log(comp, StatusError, LOG_ERROR, "Parameters n_est_stop, n_mod_before, n_mod_after = %d, %d, %d: must be >= 0", d->n_est_stop, d->n_mod_before, d->n_mod_after);
        return StatusError;
    }

    if (d->plan.t_end / d->Ts > 1e7)
        return fail(comp, d->T_dec > 0.0 ? "T_dec" : "Ts", d->T_dec > 0.0 ? d->T_dec : d->Ts,
                    "the planned motion would last more than 1e7 samples; shorten T_dec or increase Ts");

    /* torque check of the plan with the initial model (Eq. 3): at samples and midpoints, and at
       PLAN_STAGE_NODES points across each joint's own acceleration and deceleration stage, so a
       stage shorter than a sample cannot hide its peak */
    d->tau_plan_max[0] = d->tau_plan_max[1] = 0.0;
    const long n_grid = (long)ceil(d->plan.t_end / (0.5 * d->Ts)) + 1;
    const long n_check = n_grid + 4L * PLAN_STAGE_NODES;
    for (long i = 0; i < n_check; i++) {
        double t;
        if (i < n_grid) {
            t = fmin(0.5 * d->Ts * (double)i, d->plan.t_end);
        } else {
            const long m = i - n_grid, stage = m / PLAN_STAGE_NODES, j = stage % 2;
            const double u = (double)(m % PLAN_STAGE_NODES) / (PLAN_STAGE_NODES - 1);
            t = stage < 2 ? d->plan.t_start[j] + u * d->plan.Ta[j] : d->plan.t_S2 + u * d->plan.Td[j];
        }
        double qd[2], qdd[2], qddd[2], tau[2];
        plan_eval(&d->plan, t, qd, qdd, qddd);
        inverse_dynamics(qd, qdd, qddd, (const double(*)[N_PHI])d->phi0, tau);
        for (int j = 0; j < 2; j++) {
            if (fabs(tau[j]) > d->tau_plan_max[j]) d->tau_plan_max[j] = fabs(tau[j]);
            if (fabs(tau[j]) > d->gains.tau_max[j]) {
                snprintf(msg, sizeof msg, "the planned trajectory needs |tau%d| = %.6g N m at t = %.6g s with the initial estimates (Eq. 3), more than the limit",
                         j + 1, fabs(tau[j]), t);
                return fail(comp, j == 0 ? "tau_max1" : "tau_max2", d->gains.tau_max[j], msg);
            }
        }
    }
    d->plan_ok = 1;

    memcpy(d->phi, d->phi0, sizeof d->phi);
    d->n = 0;
    d->released = 0; d->k_release = -1; d->t_release = -1.0;
    d->sat_count = 0; d->sat_warned = 0; d->window_logged = 0; d->predictor_warned = 0; d->nonfinite_warned = 0;
    d->e_y_pred = 0.0;
    d->t_R = d->startTime + d->k_r * d->Ts;
    model_sample(comp, 0, 1);
    return StatusOK;
}

static void do_release(ModelInstance *comp, long k, const char *why) {
    ModelData *d = &comp->d;
    d->released = 1;
    d->k_release = k;
    d->t_release = d->startTime + (double)k * d->Ts;
    d->t_R = d->t_release;
    model_log(comp, StatusOK, LOG_EVENTS, "release at sample %ld (t = %.6g s, planned sample %d), predicted target error %.6g m: %s",
              k, d->t_release, d->k_r, d->e_y_pred, why);
}

void model_sample(ModelInstance *comp, long k, int preview) {
    ModelData *d = &comp->d;
    const double t = (double)k * d->Ts;
    const Plan *p = &d->plan;
    plan_eval(p, t, d->qd, d->qd_dot, d->qd_ddot);
    if (t < fmin(p->t_start[0], p->t_start[1])) d->stage = 0;
    else if (t < p->t_S1) d->stage = 1;
    else if (t <= p->t_S2) d->stage = 2;
    else if (t < p->t_end) d->stage = 3;
    else d->stage = 4;

    d->estimating = !preview && d->mode >= 1 && k < (long)d->k_r - d->n_est_stop;
    if (d->mode == 0) {
        memcpy(d->phi, d->phi0, sizeof d->phi);
        control_nominal(&d->gains, d->qd, d->qd_dot, d->qd_ddot, d->q_m, d->omega_m, (const double(*)[N_PHI])d->phi0, &d->ctl);
    } else {
        control_adaptive(&d->gains, d->qd, d->qd_dot, d->qd_ddot, d->q_m, d->omega_m, d->phi, d->estimating, &d->ctl);
    }
    if (d->ctl.update_rejected) d->estimating = 0;
    d->saturated = d->ctl.saturated != 0;
    if (preview) return;

    if ((d->ctl.nonfinite || d->ctl.update_rejected) && !d->nonfinite_warned) {
        d->nonfinite_warned = 1;
        model_log(comp, StatusWarning, LOG_WARNING, "sample %ld: the measured inputs (%g, %g, %g, %g) overflow the controller: %s",
                  k, d->q_m[0], d->q_m[1], d->omega_m[0], d->omega_m[1],
                  d->ctl.nonfinite ? "torque demand is NaN, output 0 N m" : "estimate update skipped (estimates kept)");
    }

    if (d->saturated) {
        d->sat_count++;
        if (!d->sat_warned) {
            d->sat_warned = 1;
            model_log(comp, StatusWarning, LOG_WARNING, "torque saturated at sample %ld (t = %.6g s): tau = (%.6g, %.6g) N m requested, limits (%g, %g) N m",
                      k, d->startTime + t, d->ctl.tau_unsat[0], d->ctl.tau_unsat[1], d->gains.tau_max[0], d->gains.tau_max[1]);
        }
    }
    if (d->released) return;

    PredictorInput pi;
    PredictorResult res;
    predictor_input(d, &pi);
    if (d->mode < 2) {
        if (k >= d->k_r) {
            double ey;
            if (target_error(&pi, d->q_m, d->omega_m, &ey)) d->e_y_pred = ey;
            do_release(comp, k, "planned release sample");
        }
        return;
    }
    const long k0 = (long)d->k_r - d->n_mod_before, k_last = (long)d->k_r + d->n_mod_after;
    if (k < k0) return;
    if (!d->window_logged) {
        d->window_logged = 1;
        model_log(comp, StatusOK, LOG_EVENTS, "release-time modification window: samples %ld .. %ld", k0, k_last);
    }
    predict_release(&pi, p, (const double(*)[N_PHI])d->phi, d->q_m, d->omega_m, k, k_last, &res);
    if (!res.ok) {
        if (!d->predictor_warned) {
            d->predictor_warned = 1;
            model_log(comp, StatusWarning, LOG_WARNING, "estimated inertia matrix not positive definite at sample %ld: no prediction, release at the planned sample", k);
        }
        if (!isnan(res.e_y_now)) d->e_y_pred = res.e_y_now;
        if (k >= d->k_r) do_release(comp, k, "planned sample (no prediction)");
        return;
    }
    if (res.best >= 0) {
        d->t_R = d->startTime + (double)res.best * d->Ts;
        d->e_y_pred = res.e_y;
        if (res.best == k) { do_release(comp, k, "smallest predicted |e_y| among the candidates"); return; }
    }
    if (k >= k_last) {
        if (!isnan(res.e_y_now)) d->e_y_pred = res.e_y_now;
        do_release(comp, k, "end of the window");
    }
}

Status model_do_step(ModelInstance *comp, double currentCommunicationPoint, double h) {
    ModelData *d = &comp->d;
    const double now = model_time(d);
    if (!(fabs(currentCommunicationPoint - now) <= 1e-9 * fmax(1.0, fabs(now)))) {
        model_log(comp, StatusError, LOG_ERROR, "doStep: currentCommunicationPoint = %.17g s is not the FMU's current time %.17g s", currentCommunicationPoint, now);
        return StatusError;
    }
    const double m = h / d->Ts;
    const double mr = floor(m + 0.5);
    if (!(h > 0.0) || mr < 1.0 || fabs(m - mr) > 1e-9 * fmax(1.0, m) || mr > 1e9) {
        model_log(comp, StatusError, LOG_ERROR, "doStep: communicationStepSize = %.17g s must be a positive integer multiple of Ts = %.17g s", h, d->Ts);
        return StatusError;
    }
    for (long i = 0; i < (long)mr; i++) {
        model_sample(comp, d->n, 0);
        d->n++;
    }
    return StatusOK;
}

/* ---- FMU state ------------------------------------------------------------------------------ */
typedef struct {
    uint32_t magic, size;
    ModelData d;
} Snapshot;

#define SNAPSHOT_MAGIC 0x54435331u /* "TCS1" */

static int snapshot_ok(const Snapshot *s) {
    return s && s->magic == SNAPSHOT_MAGIC && s->size == sizeof(ModelData);
}

size_t model_state_size(void) { return sizeof(Snapshot); }

Status model_state_get(ModelInstance *comp, void **state, const char *fn) {
    Snapshot *s = (Snapshot *)*state;
    if (!s) {
        s = (Snapshot *)calloc(1, sizeof *s);
        if (!s) { model_log(comp, StatusError, LOG_ERROR, "%s: out of memory", fn); return StatusError; }
        *state = s;
    }
    s->magic = SNAPSHOT_MAGIC;
    s->size = (uint32_t)sizeof(ModelData);
    s->d = comp->d;
    return StatusOK;
}

Status model_state_set(ModelInstance *comp, const void *state, const char *fn) {
    const Snapshot *s = (const Snapshot *)state;
    if (!snapshot_ok(s)) {
        model_log(comp, StatusError, LOG_ERROR, "%s: not an FMU state of this FMU", fn);
        return StatusError;
    }
    comp->d = s->d;
    return StatusOK;
}

void model_state_free(void **state) {
    if (state) { free(*state); *state = NULL; }
}

Status model_state_serialize(ModelInstance *comp, const void *state, unsigned char *buf, size_t size, const char *fn) {
    const Snapshot *s = (const Snapshot *)state;
    if (!snapshot_ok(s) || !buf || size < sizeof(Snapshot)) {
        model_log(comp, StatusError, LOG_ERROR, "%s: invalid FMU state or buffer smaller than %lu bytes", fn, (unsigned long)sizeof(Snapshot));
        return StatusError;
    }
    memcpy(buf, s, sizeof *s);
    return StatusOK;
}

Status model_state_deserialize(ModelInstance *comp, const unsigned char *buf, size_t size, void **state, const char *fn) {
    Snapshot tmp;
    if (!buf || !state || size != sizeof(Snapshot)) {
        model_log(comp, StatusError, LOG_ERROR, "%s: expected %lu bytes, got %lu", fn, (unsigned long)sizeof(Snapshot), (unsigned long)size);
        return StatusError;
    }
    memcpy(&tmp, buf, sizeof tmp);
    if (!snapshot_ok(&tmp)) {
        model_log(comp, StatusError, LOG_ERROR, "%s: data is not a serialized state of this FMU build", fn);
        return StatusError;
    }
    Snapshot *s = (Snapshot *)*state;
    if (!s) {
        s = (Snapshot *)malloc(sizeof *s);
        if (!s) { model_log(comp, StatusError, LOG_ERROR, "%s: out of memory", fn); return StatusError; }
        *state = s;
    }
    *s = tmp;
    return StatusOK;
}
