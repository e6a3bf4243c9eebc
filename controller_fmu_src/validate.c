/* Checks of values: what the generated setters enforce for one variable (state, finiteness,
   range from the table) and the validation of all parameters at exitInitializationMode. */
#include <math.h>
#include <stdio.h>

#include "instance.h"
#include "variables.h"

Status var_unknown(ModelInstance *comp, const char *type, unsigned int vr) {
    instance_log(comp, StatusError, LOG_ERROR, "Unknown %s value reference %u", type, vr);
    return StatusError;
}

/* "> 0", ">= 0 and <= 2", "<= 0.05 s", ... : a variable's range as the messages state it */
static void range_text(const VarInfo *v, char *buf, size_t len) {
    char lo[40] = "";
    char hi[40] = "";
    const char *unit = v->unit;
    if (v->min_kind != BOUND_NONE)
        snprintf(lo, sizeof lo, "%s %g", v->min_kind == BOUND_EXCLUSIVE ? ">" : ">=", v->min);
    if (v->max_kind != BOUND_NONE)
        snprintf(hi, sizeof hi, "%s %g", v->max_kind == BOUND_EXCLUSIVE ? "<" : "<=", v->max);
    snprintf(buf, len, "%s%s%s%s%s", lo, *lo && *hi ? " and " : "", hi, *unit ? " " : "", unit);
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

/* Outputs and calculated parameters are never set; parameters only before exitInitialization. */
static Status check_causality(ModelInstance *comp, unsigned int vr, const VarInfo *v) {
    if (v->causality == CAUS_OUTPUT || v->causality == CAUS_CALCULATED) {
        instance_log(comp, StatusError, LOG_ERROR,
                     "Variable %s (value reference %u) is an %s and cannot be set", v->name, vr,
                     v->causality == CAUS_OUTPUT ? "output" : "calculated parameter");
        return StatusError;
    }
    if (v->causality == CAUS_PARAMETER && !(comp->d.state & (Instantiated | InitializationMode))) {
        instance_log(comp, StatusError, LOG_ERROR,
                     "Parameter %s is fixed and can only be set before exitInitializationMode",
                     v->name);
        return StatusError;
    }
    return StatusOK;
}

Status var_check_set(ModelInstance *comp, unsigned int vr, double value) {
    const VarInfo *v = var_lookup(vr);
    char range[120];
    if (check_causality(comp, vr, v) != StatusOK)
        return StatusError;
    if (!isfinite(value)) {
        instance_log(comp, StatusError, LOG_ERROR,
                     "Variable %s: %s value refused (must be finite); value not changed", v->name,
                     isnan(value) ? "NaN" : "infinite");
        return StatusError;
    }
    if (!in_range(v, value)) {
        range_text(v, range, sizeof range);
        instance_log(comp, StatusError, LOG_ERROR,
                     "Parameter %s = %g is out of range: it must be %s; value not changed",
                     v->name, value, range);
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

static Status fail(ModelInstance *comp, const char *name, double value, const char *why) {
    instance_log(comp, StatusError, LOG_ERROR, "Parameter %s = %.12g: %s", name, value, why);
    return StatusError;
}

/* Every parameter in its range again: the values may come from a deserialized state. */
static Status check_ranges(ModelInstance *comp) {
    char msg[160];
    char range[120];
    for (unsigned int vr = 1; vr < VR_COUNT; vr++) {
        const VarInfo *v = var_lookup(vr);
        if (!v || v->causality != CAUS_PARAMETER)
            continue;
        const double value = param_value(comp, vr);
        if (isfinite(value) && in_range(v, value))
            continue;
        range_text(v, range, sizeof range);
        snprintf(msg, sizeof msg, "must be finite and %s", range);
        return fail(comp, v->name, value, msg);
    }
    return StatusOK;
}

/* The penalty step (Eq. 14) and the initial inertia matrix. */
static Status check_model(ModelInstance *comp) {
    const ModelData *d = &comp->d;
    char msg[400];
    const double kappa = penalty_factor(&d->gains);
    if (!(kappa > 0.0 && kappa < 2.0)) {
        snprintf(msg, sizeof msg,
                 "penalty step unstable: (gamma1_M12 lambda_pen1 + gamma2_M12 lambda_pen2)/2 = "
                 "%.6g must lie in (0, 2) (the difference of the two M12 estimates is multiplied "
                 "by 1 - that each sample)", kappa);
        return fail(comp, "lambda_pen1", d->gains.lambda_pen[0], msg);
    }
    const double m12 = 0.5 * (d->phi0[0][0] + d->phi0[1][0]);
    if (!(d->phi0[0][1] > 0.0))
        return fail(comp, "phi1_M11_0", d->phi0[0][1], "must be > 0 (inertia)");
    if (!(d->phi0[1][1] > 0.0))
        return fail(comp, "phi2_M22_0", d->phi0[1][1], "must be > 0 (inertia)");
    if (!(d->phi0[0][1] * d->phi0[1][1] > m12 * m12))
        return fail(comp, "phi1_M12_0", d->phi0[0][0],
                    "the initial inertia matrix must be positive definite: M11 M22 > M12^2");
    return StatusOK;
}

Status model_validate(ModelInstance *comp) {
    if (check_ranges(comp) != StatusOK)
        return StatusError;
    return check_model(comp);
}
