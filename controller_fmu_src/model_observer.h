/* The belt observer of a throw (docs/design.md section 6.3): which estimates it is designed and
   propagated with (observer_model), the nominal model as the fallback when the estimates a throw
   starts from cannot carry it, its start, update and propagation; the maths is observer.c and
   belt_bank.c. */
#ifndef THROW_MODEL_OBSERVER_H
#define THROW_MODEL_OBSERVER_H

#include <stddef.h>

#include "config.h"
#include "logger.h"

/* observer_model: the rigid model of the observer. */
typedef enum {
    OBS_MODEL_CURRENT = 0,    /* the current estimates, sample by sample */
    OBS_MODEL_START = 1,      /* the estimates the throw starts from, held over the throw */
    OBS_MODEL_NOMINAL = 2     /* the nominal model phi*_nom (0 entries: phi*_0), held */
} ObserverModel;

/* The nominal model: phi*_nom, each entry 0 taking phi*_0. */
void observer_nominal(const ModelData *d, double phi[2][N_PHI]);

/* The flexible model of the observer with the rigid parameters phi and the belt parameters. */
void observer_flex_model(const ModelData *d, const double phi[2][N_PHI], FlexModel *m);

/* The observer's design for this throw: its rigid model at the start into phi (the start
   estimates for observer_model 0 and 1, the nominal model for 2; the nominal model, with
   *fallback = 1, when the other cannot carry the observer: link inertia M22 - rotor2_inertia
   not positive, the link mass matrix not positive definite, or more than FLEX_MAX_SUBSTEPS RK4
   substeps per sample) and its gain at the planned release configuration. Returns 1; or 0 with
   "Parameter name = value: why" in msg when the nominal model cannot carry it either (the
   belt parameters are wrong). */
int observer_design(const ModelData *d, double phi[2][N_PHI], ObserverGain *g, int *fallback,
                    char *msg, size_t len);

/* Where every observer gain of a throw is designed: cos of the elbow angle at the planned release
   configuration, and the encoders it reads (2, or 3 with link_state_source = 2). */
double observer_cos_elbow(const ModelData *d);
int observer_n_meas(const ModelData *d);

/* output_delay = 1: the gain of the prediction's observer (the estimates the throw starts from,
   belt_stiffness). Returns 1; 0 with msg when the gain cannot be designed; -1 when the belt mode
   needs more than FLEX_MAX_SUBSTEPS substeps per sample. */
int lookahead_design(const ModelData *d, ObserverGain *g, char *msg, size_t len);

/* The flexible model of this sample's propagation: the current estimates with
   observer_model = 0 (and no fallback), else the rigid model the throw started with. */
void observer_propagation_model(const ModelData *d, FlexModel *m);

/* The encoders the observer reads: theta1_m, theta2_m and (link_state_source = 2) theta2_l. */
void observer_measurement(const ModelData *d, double y[OBS_MAX_MEAS]);

/* exitInitializationMode: the observer's rigid model and gain and its start at the measurement
   (with belt_identify the bank of candidate belts); StatusError (logged) when the belt
   parameters cannot carry it. Nothing with link_state_source = 0. */
Status observer_init(ModelData *d, Logger *log);
/* output_delay = 1: the gain of the prediction's observer (also when link_state_source = 0); a
   model that cannot carry it is refused naming output_delay. */
Status lookahead_init(ModelData *d, Logger *log);
/* Sample k, before the law: this sample's measurement into the observer (or the bank); an
   overflow stops the observer for the rest of the throw (one warning). */
void observer_update(ModelData *d, Logger *log, long long k);
/* Sample k, after the law: the observer over the sample with the torque just computed (its
   dense output is the predictor's flexible start, its end the next prior). */
void observer_propagate(ModelData *d, Logger *log, long long k);

#endif
