/* The checks that refuse a value: the setters' check of one variable (state, finiteness, the
   range of the table), every parameter again at exitInitializationMode with the checks that
   need no plan, and the checks of a plan. */
#include "model_check.h"

#include <math.h>
#include <stdio.h>

#include "finite.h"
#include "model_landing.h"
#include "plan_check.h"

Status var_unknown(Logger *log, const char *type, unsigned int vr) {
    model_log(log, StatusError, LOG_ERROR, "Unknown %s value reference %u", type, vr);
    return StatusError;
}

/* "> 0", ">= 0 and <= 2", "<= 0.05 s", ... : a variable's range as the messages state it */
void var_range_text(const VarInfo *v, char *buf, size_t len) {
    char lo[40] = "";
    char hi[40] = "";
    const char *unit = v->unit;
    if (v->min_kind != BOUND_NONE)
        snprintf(lo, sizeof lo, "%s %g", v->min_kind == BOUND_EXCLUSIVE ? ">" : ">=", v->min);
    if (v->max_kind != BOUND_NONE)
        snprintf(hi, sizeof hi, "%s %g", v->max_kind == BOUND_EXCLUSIVE ? "<" : "<=", v->max);
    snprintf(buf, len, "%s%s%s%s%s", lo, *lo && *hi ? " and " : "", hi, *unit ? " " : "", unit);
}

int var_in_range(const VarInfo *v, double value) {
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

/* Outputs and calculated parameters are never set; parameters only before exitInitialization. */
static Status check_causality(const ModelData *d, Logger *log, unsigned int vr,
                              const VarInfo *v) {
    if (v->causality == CAUS_OUTPUT || v->causality == CAUS_CALCULATED) {
        model_log(log, StatusError, LOG_ERROR,
                  "Variable %s (value reference %u) is an %s and cannot be set", v->name, vr,
                  v->causality == CAUS_OUTPUT ? "output" : "calculated parameter");
        return StatusError;
    }
    if (v->causality == CAUS_PARAMETER && !(d->state & (Instantiated | InitializationMode))) {
        model_log(log, StatusError, LOG_ERROR,
                  "Parameter %s is fixed and can only be set before exitInitializationMode",
                  v->name);
        return StatusError;
    }
    return StatusOK;
}

Status var_check_set(const ModelData *d, Logger *log, unsigned int vr, double value) {
    const VarInfo *v = var_lookup(vr);
    char range[120];
    if (check_causality(d, log, vr, v) != StatusOK)
        return StatusError;
    if (!num_is_finite(value)) {
        model_log(log, StatusError, LOG_ERROR,
                  "Variable %s: %s value refused (must be finite); value not changed", v->name,
                  num_is_nan(value) ? "NaN" : "infinite");
        return StatusError;
    }
    if (!var_in_range(v, value)) {
        var_range_text(v, range, sizeof range);
        model_log(log, StatusError, LOG_ERROR,
                  "Parameter %s = %g is out of range: it must be %s; value not changed",
                  v->name, value, range);
        return StatusError;
    }
    return StatusOK;
}

double var_value(const ModelData *d, unsigned int vr) {
    double x = 0.0;
    int i = 0;
    if (var_info[vr].type == TYPE_REAL) {
        var_get_real(d, NULL, vr, &x);
        return x;
    }
    if (var_info[vr].type == TYPE_INTEGER)
        var_get_integer(d, NULL, vr, &i);
    else
        var_get_boolean(d, NULL, vr, &i);
    return (double)i;
}

Status param_fail(Logger *log, const char *name, double value, const char *why) {
    model_log(log, StatusError, LOG_ERROR, "Parameter %s = %.12g: %s", name, value, why);
    return StatusError;
}

/* Every parameter in its range again: the values may come from a deserialized state. */
static Status check_ranges(const ModelData *d, Logger *log) {
    char msg[160];
    char range[120];
    for (unsigned int vr = 1; vr < VR_COUNT; vr++) {
        const VarInfo *v = var_lookup(vr);
        if (!v || v->causality != CAUS_PARAMETER)
            continue;
        const double value = var_value(d, vr);
        if (num_is_finite(value) && var_in_range(v, value))
            continue;
        var_range_text(v, range, sizeof range);
        snprintf(msg, sizeof msg, "must be finite and %s", range);
        return param_fail(log, v->name, value, msg);
    }
    return StatusOK;
}

/* "Parameter name = value: why" into msg; returns 1 (a problem). */
static int param_problem(char *msg, size_t len, const char *name, double value, const char *why) {
    snprintf(msg, len, "Parameter %s = %.12g: %s", name, value, why);
    return 1;
}

int model_params_problem(const ModelData *d, char *msg, size_t len) {
    char why[300];
    const double kappa = penalty_factor(&d->gains);
    if (!(kappa > 0.0 && kappa < 2.0)) {
        snprintf(why, sizeof why,
                 "penalty step unstable: (gamma1_M12 lambda_pen1 + gamma2_M12 lambda_pen2)/2 = "
                 "%.6g must lie in (0, 2) (the difference of the two M12 estimates is multiplied "
                 "by 1 - that each sample)", kappa);
        return param_problem(msg, len, "lambda_pen1", d->gains.lambda_pen[0], why);
    }
    const double m12 = 0.5 * (d->phi0[0][0] + d->phi0[1][0]);
    if (!(d->phi0[0][1] > 0.0))
        return param_problem(msg, len, "phi1_M11_0", d->phi0[0][1], "must be > 0 (inertia)");
    if (!(d->phi0[1][1] > 0.0))
        return param_problem(msg, len, "phi2_M22_0", d->phi0[1][1], "must be > 0 (inertia)");
    if (!(d->phi0[0][1] * d->phi0[1][1] > m12 * m12))
        return param_problem(msg, len, "phi1_M12_0", d->phi0[0][0], "the initial inertia matrix "
                             "must be positive definite: M11 M22 > M12^2");
    if (landing_params_problem(d, msg, len))
        return 1;
    if (d->belt_identify && !(d->belt_identify_hi >= 2.0 * d->belt_identify_lo)) {
        snprintf(why, sizeof why, "must be at least twice belt_identify_lo = %.12g (the range "
                 "of the candidate belts)", d->belt_identify_lo);
        return param_problem(msg, len, "belt_identify_hi", d->belt_identify_hi, why);
    }
    return 0;
}

static int before_k_r(const ModelData *d, char *msg, size_t len) {
    const char *fmt = "Parameter %s = %d: must be <= k_r_plan = %d (%s)";
    if (d->n_est_stop > d->k_r) {
        snprintf(msg, len, fmt, "n_est_stop", d->n_est_stop, d->k_r,
                 "estimation stops n_est_stop samples before the planned release");
        return 1;
    }
    if (d->n_mod_before > d->k_r) {
        snprintf(msg, len, fmt, "n_mod_before", d->n_mod_before, d->k_r,
                 "the window cannot start before sample 0");
        return 1;
    }
    return 0;
}

int model_plan_problem(const ModelData *d, double tau_plan_max[2], char *msg, size_t len) {
    char why[300];
    PlanTorque torque;
    if (before_k_r(d, msg, len))
        return 1;
    if (d->plan.t_end / d->Ts > 1e7)
        return param_problem(msg, len, d->T_dec > 0.0 ? "T_dec" : "Ts",
                             d->T_dec > 0.0 ? d->T_dec : d->Ts, "the planned motion would last "
                             "more than 1e7 samples; shorten T_dec or increase Ts");
    plan_check_torque(&d->plan, (const double(*)[N_PHI])d->phi_start, d->gains.tau_max, d->Ts,
                      &torque);
    tau_plan_max[0] = torque.tau_max[0];
    tau_plan_max[1] = torque.tau_max[1];
    if (torque.joint < 0)
        return 0;
    snprintf(why, sizeof why,
             "the planned trajectory needs |tau%d| = %.6g N m at t = %.6g s with the initial "
             "estimates (Eq. 3), more than the limit", torque.joint + 1, torque.tau, torque.t);
    return param_problem(msg, len, torque.joint == 0 ? "tau_max1" : "tau_max2",
                         d->gains.tau_max[torque.joint], why);
}

Status model_validate(const ModelData *d, Logger *log) {
    char msg[600];
    if (check_ranges(d, log) != StatusOK)
        return StatusError;
    if (!model_params_problem(d, msg, sizeof msg))
        return StatusOK;
    model_log(log, StatusError, LOG_ERROR, "%s", msg);
    return StatusError;
}
