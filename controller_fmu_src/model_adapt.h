/* The robust adaptation's settings and start (docs/design.md section 7): from the parameters to
   an AdaptConfig, the estimates a throw starts from, and the checks of an FMU state. */
#ifndef THROW_MODEL_ADAPT_H
#define THROW_MODEL_ADAPT_H

#include <stddef.h>

#include "config.h"
#include "logger.h"

/* Where the estimates of a throw come from (the calculated parameter init_estimates). */
typedef enum { START_AS_GIVEN = 0, START_PROJECTED = 1, START_NOMINAL = 2 } StartSource;

/* 1 when the robust law is in use: adapt_robust and an adaptive mode (1 or 2). */
int adapt_in_use(const ModelData *d);

/* The robust law's settings from the parameters: all off (adapt_config_off) when it is not in
   use; else the switches, the bounds from the nominal estimates (phi_nom_param, 0 entries from
   phi0) and the filter coefficients at Ts. */
void adapt_setup_config(const ModelData *d, AdaptConfig *a);

/* The estimates the throw starts from, with the plan's torque check (model_plan_problem):
   phi0; with projection, phi0 projected onto the bounds; when the plan needs more than tau_max
   with those and adapt_init_fallback, the nominal estimates. Returns the StartSource, or -1
   with "Parameter name = value: why" in msg when no start passes (the nominal estimates not
   admissible, or the plan above tau_max with every allowed start). d->adapt must be set up. */
int adapt_choose_start(const ModelData *d, double phi[2][N_PHI], double tau_plan_max[2],
                       char *msg, size_t len);

/* exitInitializationMode's part: sets d->adapt, d->phi_start, d->init_estimates and
   d->tau_plan_max, logs one warning for a projected or a nominal start; StatusError (logged)
   when no start passes. */
Status adapt_start(ModelData *d, Logger *log);

/* An FMU state's robust-law fields: the settings and the start are those of the parameters,
   the filters finite, the counters and flags in range, the estimates admissible when projected.
   0 if consistent, else 1 and a sentence naming the field in msg. */
int adapt_state_problem(const ModelData *d, char *msg, size_t len);

#endif
