/* The robust adaptation of a throw (docs/design.md section 7): its settings from the parameters,
   the estimates the throw starts from (projected, or the nominal fallback) and the check of
   those fields in an FMU state; the law itself is control.c. */
#include "model_adapt.h"

#include <stdio.h>
#include <string.h>

#include "finite.h"
#include "model_check.h"
#include "libm.h"

#define ROTOR_MARGIN 1.05 /* the M22 estimate stays at least this factor above rotor2_inertia */

static const char *const ESTIMATE_NAMES[2][N_PHI] = {
    { "phi1_M12", "phi1_M11", "phi1_Mg1", "phi1_D1", "phi1_F1" },
    { "phi2_M12", "phi2_M22", "phi2_Mg2", "phi2_D2", "phi2_F2" }
};

int adapt_in_use(const ModelData *d) {
    return d->adapt_robust && d->mode >= 1;
}

void adapt_setup_config(const ModelData *d, AdaptConfig *a) {
    double nom[2][N_PHI];
    adapt_config_off(a);
    if (!adapt_in_use(d))
        return;
    adapt_resolve_nominal((const double(*)[N_PHI])d->phi_nom_param,
                          (const double(*)[N_PHI])d->phi0, nom);
    adapt_default_bounds(a, (const double(*)[N_PHI])nom, d->adapt_bound_lo, d->adapt_bound_hi);
    /* M22 contains the inertia of rotor 2: an estimate below it is not physical (and leaves the
       belt observer without a link inertia) */
    a->lo[1][1] = lm_fmin(lm_fmax(a->lo[1][1], ROTOR_MARGIN * d->rotor2_inertia), nom[1][1]);
    memcpy(a->phi_nom, nom, sizeof nom);
    a->desired_regressor = d->adapt_regressor == 1;
    a->projection = d->adapt_projection != 0;
    a->m_margin = d->adapt_M_margin;
    a->skip_saturated = d->adapt_skip_saturated != 0;
    a->nu = d->adapt_nu;
    a->dead_zone = d->adapt_dead_zone;
    a->s_alpha = lowpass_coefficient(d->adapt_s_filter, d->Ts);
    a->leakage = d->adapt_leakage;
    a->rate_alpha = lowpass_coefficient(d->release_rate_filter, d->Ts);
    a->rate_blend = d->adapt_rate_blend;
}

/* The nominal estimates can anchor the bounds: else 1 and the message naming the parameter. */
static int nominal_problem(const ModelData *d, char *msg, size_t len) {
    const int bad = adapt_check_nominal((const double(*)[N_PHI])d->adapt.phi_nom);
    if (bad < 0)
        return 0;
    if (bad == 2 * N_PHI) {
        snprintf(msg, len, "Parameter phi1_M12_nom = %.12g: the nominal inertia matrix must be "
                 "positive definite, M11 M22 > M12^2 (M12 the mean of phi1_M12 and phi2_M12; a "
                 "nominal value of 0 is the initial estimate)", d->adapt.phi_nom[0][0]);
        return 1;
    }
    const int j = bad / N_PHI;
    const int i = bad % N_PHI;
    const int given = d->phi_nom_param[j][i] != 0.0;
    snprintf(msg, len, "Parameter %s_%s = %.12g: a nominal %s must be %s for the robust law's "
             "bounds (adapt_robust; a nominal value of 0 takes the initial estimate)",
             ESTIMATE_NAMES[j][i], given ? "nom" : "0", d->adapt.phi_nom[j][i],
             i >= 3 ? "friction coefficient" : "inertia or gravity term", i >= 3 ? ">= 0" : "> 0");
    return 1;
}

/* model_plan_problem with the estimates phi (a copy of d starting from them). */
static int plan_problem_with(const ModelData *d, double phi[2][N_PHI], double tau_plan_max[2],
                             char *msg, size_t len) {
    ModelData copy = *d;
    memcpy(copy.phi_start, phi, sizeof copy.phi_start);
    return model_plan_problem(&copy, tau_plan_max, msg, len);
}

int adapt_choose_start(const ModelData *d, double phi[2][N_PHI], double tau_plan_max[2],
                       char *msg, size_t len) {
    char first[600];
    int source = START_AS_GIVEN;
    memcpy(phi, d->phi0, sizeof d->phi0);
    if (!adapt_in_use(d))
        return plan_problem_with(d, phi, tau_plan_max, msg, len) ? -1 : START_AS_GIVEN;
    if (nominal_problem(d, msg, len))
        return -1;
    if (d->adapt.projection && adapt_project(&d->adapt, phi))
        source = START_PROJECTED;
    if (!plan_problem_with(d, phi, tau_plan_max, first, sizeof first))
        return source;
    if (!d->adapt_init_fallback) {
        snprintf(msg, len, "%s", first);
        return -1;
    }
    snprintf(msg, len, "%s", first);
    memcpy(phi, d->adapt.phi_nom, sizeof d->adapt.phi_nom);
    if (!plan_problem_with(d, phi, tau_plan_max, first, sizeof first))
        return START_NOMINAL;
    snprintf(msg, len, "%s (also with the nominal estimates, adapt_init_fallback)", first);
    return -1;
}

/* The first estimate the projection moved, for the warning. */
static void log_projected(const ModelData *d, Logger *log) {
    int moved = 0;
    int jm = 0;
    int im = 0;
    for (int j = 0; j < 2; j++) {
        for (int i = 0; i < N_PHI; i++) {
            if (d->phi_start[j][i] != d->phi0[j][i] && moved++ == 0) {
                jm = j;
                im = i;
            }
        }
    }
    model_log(log, StatusWarning, LOG_WARNING,
              "the initial estimates are outside the robust law's bounds: %d of them projected "
              "onto the bounds (first: %s_0 = %.6g -> %.6g); the throw starts from those",
              moved, ESTIMATE_NAMES[jm][im], d->phi0[jm][im], d->phi_start[jm][im]);
}

Status adapt_start(ModelData *d, Logger *log) {
    char msg[600];
    adapt_setup_config(d, &d->adapt);
    const int source = adapt_choose_start(d, d->phi_start, d->tau_plan_max, msg, sizeof msg);
    if (source < 0) {
        model_log(log, StatusError, LOG_ERROR, "%s", msg);
        return StatusError;
    }
    d->init_estimates = source;
    if (source == START_PROJECTED)
        log_projected(d, log);
    if (source == START_NOMINAL)
        model_log(log, StatusWarning, LOG_WARNING,
                  "the initial estimates cannot start this throw (%s); it starts from the "
                  "nominal estimates phi*_nom instead (adapt_init_fallback)", msg);
    return StatusOK;
}

static int config_problem(const ModelData *d, char *msg, size_t len) {
    AdaptConfig a;
    double phi[2][N_PHI];
    double tau[2];
    char why[600];
    adapt_setup_config(d, &a);
    if (!adapt_config_equal(&a, &d->adapt)) {
        snprintf(msg, len, "field adapt is not the robust law's settings of the parameters");
        return 1;
    }
    const int source = adapt_choose_start(d, phi, tau, why, sizeof why);
    if (source != d->init_estimates || memcmp(phi, d->phi_start, sizeof phi) != 0) {
        snprintf(msg, len, "field phi_start (init_estimates = %d) is not the start the "
                 "parameters give (%d)", d->init_estimates, source);
        return 1;
    }
    return 0;
}

static int finite_problem(const char *name, double value, char *msg, size_t len) {
    if (num_is_finite(value))
        return 0;
    snprintf(msg, len, "field %s = %g is not finite", name, value);
    return 1;
}

static int run_problem(const ModelData *d, char *msg, size_t len) {
    for (int j = 0; j < 2; j++) {
        if (finite_problem("adapt_state.s_f", d->adapt_state.s_f[j], msg, len) ||
            finite_problem("adapt_state.omega_f", d->adapt_state.omega_f[j], msg, len) ||
            finite_problem("adapt_state.omega_prev", d->adapt_state.omega_prev[j], msg, len))
            return 1;
    }
    if ((d->adapt_state.have_prev != 0 && d->adapt_state.have_prev != 1) ||
        (d->adapt_state.rates_settled != 0 && d->adapt_state.rates_settled != 1)) {
        snprintf(msg, len, "field adapt_state.have_prev = %d or adapt_state.rates_settled = %d is "
                 "not 0 or 1", d->adapt_state.have_prev, d->adapt_state.rates_settled);
        return 1;
    }
    if (d->adapt_skipped < 0 || (long long)d->adapt_skipped > d->n) {
        snprintf(msg, len, "field adapt_skipped = %d is out of [0, n = %lld]", d->adapt_skipped,
                 d->n);
        return 1;
    }
    if ((d->ctl.update_skipped != 0 && d->ctl.update_skipped != 1) ||
        (d->ctl.projected != 0 && d->ctl.projected != 1)) {
        snprintf(msg, len, "field ctl.update_skipped = %d or ctl.projected = %d is not 0 or 1",
                 d->ctl.update_skipped, d->ctl.projected);
        return 1;
    }
    if (d->adapt.projection && !adapt_admissible(&d->adapt, (const double(*)[N_PHI])d->phi)) {
        snprintf(msg, len, "field phi (the estimates) is outside the robust law's bounds");
        return 1;
    }
    return 0;
}

int adapt_state_problem(const ModelData *d, char *msg, size_t len) {
    if (!d->plan_ok)
        return 0; /* set anew at exitInitializationMode */
    return config_problem(d, msg, len) || run_problem(d, msg, len);
}
