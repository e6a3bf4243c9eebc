#include "observer_setup.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "control.h"

void observer_nominal(const ModelData *d, double phi[2][N_PHI]) {
    adapt_resolve_nominal((const double(*)[N_PHI])d->phi_nom_param,
                          (const double(*)[N_PHI])d->phi0, phi);
}

void observer_flex_model(const ModelData *d, const double phi[2][N_PHI], FlexModel *m) {
    memcpy(m->phi, phi, sizeof m->phi);
    m->k_belt = d->belt_stiffness;
    m->d_belt = d->belt_damping;
    m->J_rotor = d->rotor2_inertia;
}

double observer_cos_elbow(const ModelData *d) {
    return cos(d->plan.theta_r[1] - d->plan.theta_r[0]);
}

int observer_n_meas(const ModelData *d) {
    return d->link_state_source == 2 ? 3 : 2;
}

int lookahead_design(const ModelData *d, ObserverGain *g, char *msg, size_t len) {
    FlexModel m;
    observer_flex_model(d, (const double(*)[N_PHI])d->phi_start, &m);
    if (!observer_gain(&m, observer_cos_elbow(d), d->Ts, observer_n_meas(d), g, msg, len))
        return 0;
    return flex_substeps(&m, d->Ts) > 0 ? 1 : -1;
}

/* Gain of the rigid model phi: 1; 0 when it is not valid (msg names rotor2_inertia); -1 when the
   belt mode needs too many substeps (msg names belt_stiffness). */
static int design_with(const ModelData *d, const double phi[2][N_PHI], ObserverGain *g,
                       char *msg, size_t len) {
    FlexModel m;
    char why[400];
    observer_flex_model(d, phi, &m);
    if (!observer_gain(&m, observer_cos_elbow(d), d->Ts, observer_n_meas(d), g, why, sizeof why)) {
        snprintf(msg, len, "Parameter rotor2_inertia = %.12g: %s", d->rotor2_inertia, why);
        return 0;
    }
    if (flex_substeps(&m, d->Ts) == 0) {
        snprintf(msg, len, "Parameter belt_stiffness = %.12g: the belt observer needs more than "
                 "%d RK4 substeps per sample for this belt mode (link inertia M22 - "
                 "rotor2_inertia = %.6g kg m^2); lower belt_stiffness or Ts, or set "
                 "link_state_source = 0", d->belt_stiffness, FLEX_MAX_SUBSTEPS,
                 phi[1][1] - d->rotor2_inertia);
        return -1;
    }
    return 1;
}

int observer_design(const ModelData *d, double phi[2][N_PHI], ObserverGain *g, int *fallback,
                    char *msg, size_t len) {
    *fallback = 0;
    if (d->observer_model == OBS_MODEL_NOMINAL)
        observer_nominal(d, phi);
    else
        memcpy(phi, d->phi_start, sizeof d->phi_start);
    if (design_with(d, (const double(*)[N_PHI])phi, g, msg, len) == 1)
        return 1;
    if (d->observer_model == OBS_MODEL_NOMINAL)
        return 0;
    /* the start estimates (carried from earlier throws) cannot carry the observer */
    *fallback = 1;
    observer_nominal(d, phi);
    return design_with(d, (const double(*)[N_PHI])phi, g, msg, len) == 1;
}

void observer_propagation_model(const ModelData *d, FlexModel *m) {
    const int current = d->observer_model == OBS_MODEL_CURRENT && !d->obs_fallback;
    observer_flex_model(d, current ? (const double(*)[N_PHI])d->phi
                                   : (const double(*)[N_PHI])d->obs_phi, m);
}
