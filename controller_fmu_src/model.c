#include "model.h"

#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define PLAN_STAGE_NODES 17  /* torque check points per acceleration/deceleration stage */

const char *const log_category_names[LOG_N_CATEGORIES] = { "logEvents", "logStatusWarning", "logStatusError", "logAll" };

static const char *const vr_names[VR_COUNT] = {
    [vr_mode] = "mode",
    [vr_Ts] = "Ts",
    [vr_l1] = "l1",
    [vr_l2] = "l2",
    [vr_g] = "g",
    [vr_x_e] = "x_e",
    [vr_y_e] = "y_e",
    [vr_t_t] = "t_t",
    [vr_t_c] = "t_c",
    [vr_T_dec] = "T_dec",
    [vr_theta1_0] = "theta1_0",
    [vr_theta2_0] = "theta2_0",
    [vr_x_r] = "x_r",
    [vr_y_r] = "y_r",
    [vr_phi1_M12_0] = "phi1_M12_0",
    [vr_phi1_M11_0] = "phi1_M11_0",
    [vr_phi1_Mg1_0] = "phi1_Mg1_0",
    [vr_phi1_D1_0] = "phi1_D1_0",
    [vr_phi1_F1_0] = "phi1_F1_0",
    [vr_phi2_M12_0] = "phi2_M12_0",
    [vr_phi2_M22_0] = "phi2_M22_0",
    [vr_phi2_Mg2_0] = "phi2_Mg2_0",
    [vr_phi2_D2_0] = "phi2_D2_0",
    [vr_phi2_F2_0] = "phi2_F2_0",
    [vr_Lambda1] = "Lambda1",
    [vr_Lambda2] = "Lambda2",
    [vr_KD1] = "KD1",
    [vr_KD2] = "KD2",
    [vr_gamma1_M12] = "gamma1_M12",
    [vr_gamma1_M11] = "gamma1_M11",
    [vr_gamma1_Mg1] = "gamma1_Mg1",
    [vr_gamma1_D1] = "gamma1_D1",
    [vr_gamma1_F1] = "gamma1_F1",
    [vr_gamma2_M12] = "gamma2_M12",
    [vr_gamma2_M22] = "gamma2_M22",
    [vr_gamma2_Mg2] = "gamma2_Mg2",
    [vr_gamma2_D2] = "gamma2_D2",
    [vr_gamma2_F2] = "gamma2_F2",
    [vr_lambda_pen1] = "lambda_pen1",
    [vr_lambda_pen2] = "lambda_pen2",
    [vr_tau_max1] = "tau_max1",
    [vr_tau_max2] = "tau_max2",
    [vr_n_est_stop] = "n_est_stop",
    [vr_n_mod_before] = "n_mod_before",
    [vr_n_mod_after] = "n_mod_after",
    [vr_release_latency] = "release_latency",
    [vr_theta1_m] = "theta1_m",
    [vr_theta2_m] = "theta2_m",
    [vr_omega1_m] = "omega1_m",
    [vr_omega2_m] = "omega2_m",
    [vr_tau1] = "tau1",
    [vr_tau2] = "tau2",
    [vr_release] = "release",
    [vr_qd1] = "qd1",
    [vr_qd2] = "qd2",
    [vr_qd1_dot] = "qd1_dot",
    [vr_qd2_dot] = "qd2_dot",
    [vr_qd1_ddot] = "qd1_ddot",
    [vr_qd2_ddot] = "qd2_ddot",
    [vr_e1] = "e1",
    [vr_e2] = "e2",
    [vr_e1_dot] = "e1_dot",
    [vr_e2_dot] = "e2_dot",
    [vr_tau_f1] = "tau_f1",
    [vr_tau_f2] = "tau_f2",
    [vr_phi1_M12] = "phi1_M12",
    [vr_phi1_M11] = "phi1_M11",
    [vr_phi1_Mg1] = "phi1_Mg1",
    [vr_phi1_D1] = "phi1_D1",
    [vr_phi1_F1] = "phi1_F1",
    [vr_phi2_M12] = "phi2_M12",
    [vr_phi2_M22] = "phi2_M22",
    [vr_phi2_Mg2] = "phi2_Mg2",
    [vr_phi2_D2] = "phi2_D2",
    [vr_phi2_F2] = "phi2_F2",
    [vr_e_y_pred] = "e_y_pred",
    [vr_t_R] = "t_R",
    [vr_stage] = "stage",
    [vr_saturated] = "saturated",
    [vr_sat_count] = "sat_count",
    [vr_estimating] = "estimating",
    [vr_t_release] = "t_release",
    [vr_t_r_plan] = "t_r_plan",
    [vr_t_f_plan] = "t_f_plan",
    [vr_theta1_r] = "theta1_r",
    [vr_theta2_r] = "theta2_r",
    [vr_omega1_r] = "omega1_r",
    [vr_omega2_r] = "omega2_r",
    [vr_t_S1] = "t_S1",
    [vr_t_S2] = "t_S2",
    [vr_t_start1] = "t_start1",
    [vr_t_start2] = "t_start2",
    [vr_k_r_plan] = "k_r_plan",
    [vr_n_solutions] = "n_solutions",
    [vr_tau_plan_max1] = "tau_plan_max1",
    [vr_tau_plan_max2] = "tau_plan_max2",
};

static const char *vr_name(unsigned int vr) {
    return (vr < VR_COUNT && vr_names[vr]) ? vr_names[vr] : "(unknown)";
}

typedef enum { K_PARAMETER, K_INPUT, K_OUTPUT, K_CALCULATED, K_NONE } Kind;

static Kind vr_kind(unsigned int vr) {
    if ((vr >= vr_mode && vr <= vr_n_mod_after) || vr == vr_release_latency) return K_PARAMETER;
    if (vr >= vr_theta1_m && vr <= vr_omega2_m) return K_INPUT;
    if (vr >= vr_tau1 && vr <= vr_t_release) return K_OUTPUT;
    if (vr >= vr_t_r_plan && vr <= vr_tau_plan_max2) return K_CALCULATED;
    return K_NONE;
}

void model_set_defaults(ModelData *d) {
    static const double phi0[2][N_PHI] = { { 0.0462, 0.1332, 4.47, 0.05, 0.1 }, { 0.0462, 0.0408, 1.49, 0.05, 0.1 } };
    static const double gamma0[N_PHI] = { 1e-4, 1e-4, 1e-2, 1e-3, 1e-3 };
    memset(d, 0, sizeof *d);
    d->mode = 2; d->n_est_stop = 5; d->n_mod_before = 4; d->n_mod_after = 4;
    d->Ts = 0.006; d->l1 = 0.304; d->l2 = 0.304; d->g = 9.81;
    d->x_e = -2.0; d->y_e = 0.5; d->t_t = 0.8; d->t_c = 0.05; d->T_dec = 0.0;
    d->x_r = 0.265; d->y_r = 0.54;
    for (int j = 0; j < 2; j++) {
        for (int i = 0; i < N_PHI; i++) { d->phi0[j][i] = phi0[j][i]; d->gains.gamma[j][i] = gamma0[i]; }
        d->gains.Lambda[j] = 20.0;
        d->gains.lambda_pen[j] = 1e3;
    }
    d->gains.KD[0] = 2.0; d->gains.KD[1] = 1.0;
    d->gains.tau_max[0] = 40.0; d->gains.tau_max[1] = 20.0;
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

static double *real_ptr(ModelData *d, unsigned int vr) {
    if (vr >= vr_phi1_M12_0 && vr <= vr_phi2_F2_0) return &d->phi0[0][0] + (vr - vr_phi1_M12_0);
    if (vr >= vr_gamma1_M12 && vr <= vr_gamma2_F2) return &d->gains.gamma[0][0] + (vr - vr_gamma1_M12);
    if (vr >= vr_phi1_M12 && vr <= vr_phi2_F2) return &d->phi[0][0] + (vr - vr_phi1_M12);
    switch (vr) {
    case vr_Ts: return &d->Ts;
    case vr_l1: return &d->l1;
    case vr_l2: return &d->l2;
    case vr_g: return &d->g;
    case vr_x_e: return &d->x_e;
    case vr_y_e: return &d->y_e;
    case vr_t_t: return &d->t_t;
    case vr_t_c: return &d->t_c;
    case vr_T_dec: return &d->T_dec;
    case vr_release_latency: return &d->release_latency;
    case vr_theta1_0: return &d->theta0[0];
    case vr_theta2_0: return &d->theta0[1];
    case vr_x_r: return &d->x_r;
    case vr_y_r: return &d->y_r;
    case vr_Lambda1: return &d->gains.Lambda[0];
    case vr_Lambda2: return &d->gains.Lambda[1];
    case vr_KD1: return &d->gains.KD[0];
    case vr_KD2: return &d->gains.KD[1];
    case vr_lambda_pen1: return &d->gains.lambda_pen[0];
    case vr_lambda_pen2: return &d->gains.lambda_pen[1];
    case vr_tau_max1: return &d->gains.tau_max[0];
    case vr_tau_max2: return &d->gains.tau_max[1];
    case vr_theta1_m: return &d->q_m[0];
    case vr_theta2_m: return &d->q_m[1];
    case vr_omega1_m: return &d->omega_m[0];
    case vr_omega2_m: return &d->omega_m[1];
    case vr_tau1: return &d->ctl.tau[0];
    case vr_tau2: return &d->ctl.tau[1];
    case vr_qd1: return &d->qd[0];
    case vr_qd2: return &d->qd[1];
    case vr_qd1_dot: return &d->qd_dot[0];
    case vr_qd2_dot: return &d->qd_dot[1];
    case vr_qd1_ddot: return &d->qd_ddot[0];
    case vr_qd2_ddot: return &d->qd_ddot[1];
    case vr_e1: return &d->ctl.e[0];
    case vr_e2: return &d->ctl.e[1];
    case vr_e1_dot: return &d->ctl.e_dot[0];
    case vr_e2_dot: return &d->ctl.e_dot[1];
    case vr_tau_f1: return &d->ctl.tau_f[0];
    case vr_tau_f2: return &d->ctl.tau_f[1];
    case vr_e_y_pred: return &d->e_y_pred;
    case vr_t_R: return &d->t_R;
    case vr_t_release: return &d->t_release;
    case vr_t_r_plan: return &d->plan.t_r;
    case vr_t_f_plan: return &d->plan.t_f;
    case vr_theta1_r: return &d->plan.theta_r[0];
    case vr_theta2_r: return &d->plan.theta_r[1];
    case vr_omega1_r: return &d->plan.w[0];
    case vr_omega2_r: return &d->plan.w[1];
    case vr_t_S1: return &d->plan.t_S1;
    case vr_t_S2: return &d->plan.t_S2;
    case vr_t_start1: return &d->plan.t_start[0];
    case vr_t_start2: return &d->plan.t_start[1];
    case vr_tau_plan_max1: return &d->tau_plan_max[0];
    case vr_tau_plan_max2: return &d->tau_plan_max[1];
    default: return NULL;
    }
}

static int *int_ptr(ModelData *d, unsigned int vr) {
    switch (vr) {
    case vr_mode: return &d->mode;
    case vr_n_est_stop: return &d->n_est_stop;
    case vr_n_mod_before: return &d->n_mod_before;
    case vr_n_mod_after: return &d->n_mod_after;
    case vr_stage: return &d->stage;
    case vr_sat_count: return &d->sat_count;
    case vr_k_r_plan: return &d->k_r;
    case vr_n_solutions: return &d->plan.n_solutions;
    default: return NULL;
    }
}

static int *bool_ptr(ModelData *d, unsigned int vr) {
    switch (vr) {
    case vr_release: return &d->released;
    case vr_saturated: return &d->saturated;
    case vr_estimating: return &d->estimating;
    default: return NULL;
    }
}

static Status bad_vr(ModelInstance *comp, const char *type, unsigned int vr) {
    model_log(comp, StatusError, LOG_ERROR, "Unknown %s value reference %u", type, vr);
    return StatusError;
}

Status model_get_real(ModelInstance *comp, unsigned int vr, double *value) {
    double *p = real_ptr(&comp->d, vr);
    if (!p) return bad_vr(comp, "Real", vr);
    if (vr_kind(vr) == K_CALCULATED && !comp->d.plan_ok) {
        /* not yet planned (or planning failed): report NaN-free zeros rather than stale data */
        *value = 0.0;
        return StatusOK;
    }
    *value = *p;
    return StatusOK;
}

Status model_get_integer(ModelInstance *comp, unsigned int vr, int *value) {
    int *p = int_ptr(&comp->d, vr);
    if (!p) return bad_vr(comp, "Integer", vr);
    *value = (vr_kind(vr) == K_CALCULATED && !comp->d.plan_ok) ? 0 : *p;
    return StatusOK;
}

Status model_get_boolean(ModelInstance *comp, unsigned int vr, int *value) {
    int *p = bool_ptr(&comp->d, vr);
    if (!p) return bad_vr(comp, "Boolean", vr);
    *value = *p;
    return StatusOK;
}

/* Causality/variability check shared by the setters. */
static Status check_settable(ModelInstance *comp, unsigned int vr) {
    const Kind k = vr_kind(vr);
    if (k == K_OUTPUT || k == K_CALCULATED) {
        model_log(comp, StatusError, LOG_ERROR, "Variable %s (value reference %u) is an %s and cannot be set",
                  vr_name(vr), vr, k == K_OUTPUT ? "output" : "calculated parameter");
        return StatusError;
    }
    if (k == K_PARAMETER && !(comp->d.state & (Instantiated | InitializationMode))) {
        model_log(comp, StatusError, LOG_ERROR, "Parameter %s is fixed and can only be set before exitInitializationMode", vr_name(vr));
        return StatusError;
    }
    return StatusOK;
}

static Status out_of_range(ModelInstance *comp, unsigned int vr, double value, const char *range) {
    model_log(comp, StatusError, LOG_ERROR, "Parameter %s = %g is out of range: it must be %s; value not changed", vr_name(vr), value, range);
    return StatusError;
}

Status model_set_real(ModelInstance *comp, unsigned int vr, double value) {
    double *p = real_ptr(&comp->d, vr);
    if (!p || vr_kind(vr) == K_NONE) return bad_vr(comp, "Real", vr);
    if (check_settable(comp, vr) != StatusOK) return StatusError;
    if (!isfinite(value)) {
        model_log(comp, StatusError, LOG_ERROR, "Variable %s: %s value refused (must be finite); value not changed",
                  vr_name(vr), isnan(value) ? "NaN" : "infinite");
        return StatusError;
    }
    switch (vr) {
    case vr_Ts: case vr_l1: case vr_l2: case vr_t_t: case vr_t_c: case vr_Lambda1: case vr_Lambda2:
    case vr_KD1: case vr_KD2: case vr_tau_max1: case vr_tau_max2:
        if (!(value > 0.0)) return out_of_range(comp, vr, value, "> 0");
        break;
    case vr_g: case vr_T_dec: case vr_lambda_pen1: case vr_lambda_pen2: case vr_release_latency:
        if (!(value >= 0.0)) return out_of_range(comp, vr, value, ">= 0");
        break;
    default:
        if (vr >= vr_gamma1_M12 && vr <= vr_gamma2_F2 && !(value > 0.0)) return out_of_range(comp, vr, value, "> 0");
        break;
    }
    *p = value;
    return StatusOK;
}

Status model_set_integer(ModelInstance *comp, unsigned int vr, int value) {
    int *p = int_ptr(&comp->d, vr);
    if (!p) return bad_vr(comp, "Integer", vr);
    if (check_settable(comp, vr) != StatusOK) return StatusError;
    if (vr == vr_mode && (value < 0 || value > 2)) {
        model_log(comp, StatusError, LOG_ERROR, "Parameter mode = %d is invalid: 0 (nominal), 1 (adaptive) or 2 (adaptive + release-time modification); value not changed", value);
        return StatusError;
    }
    if ((vr == vr_n_est_stop || vr == vr_n_mod_before || vr == vr_n_mod_after) && value < 0) {
        model_log(comp, StatusError, LOG_ERROR, "Parameter %s = %d is out of range: it must be >= 0 samples; value not changed", vr_name(vr), value);
        return StatusError;
    }
    *p = value;
    return StatusOK;
}

Status model_set_boolean(ModelInstance *comp, unsigned int vr, int value) {
    (void)value;
    if (!bool_ptr(&comp->d, vr)) return bad_vr(comp, "Boolean", vr);
    return check_settable(comp, vr); /* all Booleans are outputs */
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
    static const unsigned int positive[] = { vr_Ts, vr_l1, vr_l2, vr_t_t, vr_t_c, vr_Lambda1, vr_Lambda2, vr_KD1, vr_KD2, vr_tau_max1, vr_tau_max2 };
    for (size_t i = 0; i < sizeof positive / sizeof positive[0]; i++) {
        const double v = *real_ptr(d, positive[i]);
        if (!(v > 0.0)) return fail(comp, vr_name(positive[i]), v, "must be > 0");
    }
    for (unsigned int vr = vr_gamma1_M12; vr <= vr_gamma2_F2; vr++)
        if (!(*real_ptr(d, vr) > 0.0)) return fail(comp, vr_name(vr), *real_ptr(d, vr), "must be > 0");
    if (d->mode < 0 || d->mode > 2) return fail(comp, "mode", d->mode, "must be 0, 1 or 2");
    if (!(d->release_latency >= 0.0)) return fail(comp, "release_latency", d->release_latency, "must be >= 0");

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

    if (d->n_mod_before + (long)d->n_mod_after > 1000) {
        model_log(comp, StatusError, LOG_ERROR, "Parameters n_mod_before + n_mod_after = %d + %d: the release window must not exceed 1000 samples "
                  "(the predictor scans every candidate at every window sample)", d->n_mod_before, d->n_mod_after);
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
