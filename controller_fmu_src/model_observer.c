/* The belt observer of a throw (docs/design.md section 6.3): which rigid model it is designed and
   propagated with (observer_model, the nominal fallback), its start at exitInitializationMode
   (with the bank of belt_identify), and each sample its update with the measurement and its
   propagation with the torque; with output_delay = 1 the gain of the lookahead's observer. */
#include "model_observer.h"

#include <stdio.h>
#include <string.h>

#include "control.h"
#include "finite.h"
#include "model_check.h"
#include "libm.h"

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
    return lm_cos(d->plan.theta_r[1] - d->plan.theta_r[0]);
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

void observer_measurement(const ModelData *d, double y[OBS_MAX_MEAS]) {
    y[0] = d->q_m[0];
    y[1] = d->q_m[1];
    y[2] = d->theta2_l;
}

/* Stop the observer for the rest of the throw: the predictions use the motor encoders. */
static void observer_stop(ModelData *d, Logger *log, long long k, const char *why) {
    d->obs_on = 0;
    d->obs_traj.n = 0;
    memset(d->obs_x, 0, sizeof d->obs_x); /* unused from now on; an FMU state stays finite */
    if (d->obs_warned)
        return;
    d->obs_warned = 1;
    model_log(log, StatusWarning, LOG_WARNING,
              "sample %lld: the belt observer stops (%s; M22 estimate %.6g, rotor2_inertia "
              "%.6g kg m^2): the predictions use the motor encoders from now on", k, why,
              d->phi[1][1], d->rotor2_inertia);
}

/* The rigid model the bank's gains are designed with: the observer's model m with the link
   inertias that enter the gain (M11, M12 of both joints, M22) rounded, in log, to the grid of
   steps of BANK_GAIN_STEP about the nominal model phi_nom (the nominal model itself a grid
   point), the other parameters the nominal ones (they do not enter the gain). A pure function of
   m and phi_nom: throws whose estimates stay within a grid cell design the same gains, which the
   instance keeps (bank_cache) instead of designing them again. */
static void bank_gain_model(const FlexModel *m, const double phi_nom[2][N_PHI], FlexModel *g) {
    static const int inertia[4][2] = { { 0, 0 }, { 0, 1 }, { 1, 0 }, { 1, 1 } };
    *g = *m;
    memcpy(g->phi, phi_nom, sizeof g->phi);
    g->k_belt = 0.0;
    for (int i = 0; i < 4; i++) {
        const double x = m->phi[inertia[i][0]][inertia[i][1]];
        const double x0 = phi_nom[inertia[i][0]][inertia[i][1]];
        double q = x;
        if (x > 0.0 && x0 > 0.0) {
            const double step = log1p(BANK_GAIN_STEP);
            q = x0 * lm_exp(step * lm_floor(lm_log(x / x0) / step + 0.5));
        }
        g->phi[inertia[i][0]][inertia[i][1]] = q;
    }
}

/* belt_identify in modes 1 and 2 (output_delay = 0): the bank of candidate belts, its gains
   designed with bank_gain_model (kept across throws), its candidates propagated with the
   observer's rigid model m, started from y; the observer's state is its active one's. With fewer
   than 3 candidates the observer can model the bank is left out for this throw, with a warning
   (the observer keeps belt_stiffness). */
static void bank_init(ModelData *d, Logger *log, const FlexModel *m,
                      const double y[OBS_MAX_MEAS]) {
    double phi_nom[2][N_PHI];
    FlexModel gain_model;
    memset(&d->bank, 0, sizeof d->bank);   /* bank_on = 0, belt_identified: observer_init */
    if (!d->belt_identify || d->mode == 0 || d->output_delay != 0)
        return;
    observer_nominal(d, phi_nom);
    bank_gain_model(m, (const double(*)[N_PHI])phi_nom, &gain_model);
    const int valid = bank_start(&d->bank, &d->bank_cache, &gain_model, m, observer_cos_elbow(d),
                                 d->Ts, d->obs_gain.n_meas, d->belt_identify_lo,
                                 d->belt_identify_hi, d->belt_identify_points, y, d->omega_m);
    if (valid < 3) {
        memset(&d->bank, 0, sizeof d->bank);
        model_log(log, StatusWarning, LOG_WARNING,
                  "belt_identify = 1 is left out for this throw: only %d of the %d candidate "
                  "belts in belt_identify_lo = %.6g to belt_identify_hi = %.6g N m/rad can be "
                  "modelled by the belt observer with this rigid model (at most %d RK4 substeps "
                  "per sample, a valid link inertia); the observer keeps belt_stiffness = %.6g",
                  valid, d->belt_identify_points, d->belt_identify_lo, d->belt_identify_hi,
                  FLEX_MAX_SUBSTEPS, d->belt_stiffness);
        return;
    }
    d->bank_on = 1;
    memcpy(d->obs_x, d->bank.x[d->bank.active], sizeof d->obs_x);
    d->belt_identified = d->bank.k[d->bank.active];
}

/* The belt observer's rigid model and gain (above) and its start at the measurement
   of exitInitializationMode. When the nominal model cannot carry the observer either (a model
   wrong in shape: a belt mode beyond FLEX_MAX_SUBSTEPS, a link inertia not positive) no
   controller is refused for it: the observer is off for this throw, the predictions use the
   motor encoders (trust bit 32), with one warning naming the reason. */
Status observer_init(ModelData *d, Logger *log) {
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
    memset(&d->bank, 0, sizeof d->bank);
    if (d->link_state_source == 0)
        return StatusOK;
    if (d->belt_identify && d->mode >= 1 && d->output_delay != 0)
        model_log(log, StatusWarning, LOG_WARNING,
                  "belt_identify = 1 is not used with output_delay = 1 (the one-sample-ahead "
                  "prediction's observer is designed for belt_stiffness = %.6g N m/rad): set "
                  "belt_identify = 0, or calibrate belt_stiffness (cosim calibrate-belt)",
                  d->belt_stiffness);
    if (!observer_design(d, d->obs_phi, &d->obs_gain, &d->obs_fallback, msg, sizeof msg)) {
        memset(d->obs_phi, 0, sizeof d->obs_phi);
        memset(&d->obs_gain, 0, sizeof d->obs_gain);
        d->obs_fallback = 0;
        d->obs_warned = 1;
        model_log(log, StatusWarning, LOG_WARNING,
                  "the belt observer cannot model this robot with the nominal model (%s): it is "
                  "off for this throw and the predictions use the motor encoders", msg);
        return StatusOK;
    }
    if (d->obs_fallback)
        model_log(log, StatusWarning, LOG_WARNING,
                  "the belt observer's model is not valid with the estimates this throw starts "
                  "from (M22 estimate %.6g, rotor2_inertia %.6g kg m^2): it uses the nominal "
                  "model for this throw", d->phi_start[1][1], d->rotor2_inertia);
    observer_flex_model(d, (const double(*)[N_PHI])d->obs_phi, &m);
    observer_measurement(d, y);
    observer_start(&m, d->obs_gain.n_meas, y, d->omega_m, d->obs_x);
    d->obs_on = 1;
    bank_init(d, log, &m, y);
    return StatusOK;
}

/* This sample's measurement into the observer; an overflow (absurd measurements) stops it. */
void observer_update(ModelData *d, Logger *log, long long k) {
    double y[OBS_MAX_MEAS];
    double nis;
    observer_measurement(d, y);
    if (d->bank_on) {
        if (!bank_correct(&d->bank, y)) {
            observer_stop(d, log, k, "every candidate of the belt identification overflowed with "
                          "the measurements");
            return;
        }
        memcpy(d->obs_x, d->bank.x[d->bank.active], sizeof d->obs_x);
        d->belt_identified = d->bank.k[d->bank.active];
        nis = d->bank.nis[d->bank.active];
    } else {
        nis = observer_correct(&d->obs_gain, y, d->obs_x);
        for (int i = 0; i < OBS_NX; i++) {
            if (!num_is_finite(d->obs_x[i]) || !num_is_finite(nis)) {
                observer_stop(d, log, k, "its state overflowed with the measurements");
                return;
            }
        }
    }
    d->obs_nis += OBS_INNOVATION_ALPHA * (nis - d->obs_nis);
    d->obs_innovation = lm_sqrt(d->obs_nis);
}

/* The observer over this sample with the torque just computed: its dense output is the
   predictor's flexible start, its end the next prior. */
void observer_propagate(ModelData *d, Logger *log, long long k) {
    FlexModel m;
    if (!d->obs_on)
        return;
    observer_propagation_model(d, &m);
    if (d->bank_on) {
        if (bank_propagate(&d->bank, &m, d->ctl.tau, d->Ts, &d->obs_traj)) {
            memcpy(d->obs_x, d->bank.x[d->bank.active], sizeof d->obs_x);
            d->belt_identified = d->bank.k[d->bank.active];
            return;
        }
        observer_stop(d, log, k, "the identified belt's model is not valid with the current "
                      "estimates, or its state overflowed");
        return;
    }
    if (!flex_propagate(&m, d->obs_x, d->ctl.tau, d->Ts, &d->obs_traj))
        observer_stop(d, log, k, "its model is not valid with the current estimates, or its "
                      "state overflowed");
}

/* output_delay = 1: the gain of the prediction's observer (as the belt observer's, also when
   link_state_source = 0); a model that cannot carry it is refused. */
Status lookahead_init(ModelData *d, Logger *log) {
    char msg[400];
    char why[480];
    if (d->output_delay == 0)
        return StatusOK;
    const int design = lookahead_design(d, &d->ahead_gain, msg, sizeof msg);
    if (design == 0) {
        snprintf(why, sizeof why, "the prediction of the next sample needs the belt model: %s",
                 msg);
        return param_fail(log, "output_delay", 1.0, why);
    }
    if (design < 0)
        return param_fail(log, "output_delay", 1.0,
                          "the prediction of the next sample needs more than 32 RK4 substeps per "
                          "sample for this belt mode; lower belt_stiffness or Ts");
    return StatusOK;
}
