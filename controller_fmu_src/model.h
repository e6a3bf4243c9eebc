/* ThrowController, the model: from the parameters to the plan and the start of a throw at
   exitInitializationMode, and one sample of the control law. Independent of FMI: it works on
   its data (ModelData, config.h) and reports through a Logger (logger.h); fmi/instance.c and
   the shells call it. doStep, the samples of a communication step, is model_step.h. */
#ifndef THROW_MODEL_H
#define THROW_MODEL_H

#include "config.h"
#include "logger.h"

/* Start values of the table, run state of a fresh instance. */
void model_set_defaults(ModelData *d);
/* Validate the parameters, plan the trajectory, choose the start estimates, start the observer,
   compute the preview outputs of sample 0. StatusError (logged) leaves no plan. */
Status model_exit_initialization(ModelData *d, Logger *log);
/* One control sample k (plan time k * Ts); preview: no estimate update, no release, no
   counting. */
void model_sample(ModelData *d, Logger *log, long long k, int preview);
/* output_delay = 1, FMU sample k: the state at t_k+1 predicted from this sample's measurement
   and the torque in flight, then the law of sample k+1 on it (the inputs as set are kept). */
void model_sample_ahead(ModelData *d, Logger *log, long long k);
/* The FMU's communication time. */
double model_time(const ModelData *d);

/* The planner's input from the parameters (t_t and t_c as given). */
void model_plan_input(const ModelData *d, PlanInput *in);

/* The samples the release may come at: mode 2 the window k_r - n_mod_before .. k_r +
   n_mod_after; modes 0 and 1 the planned instant, one sample (with release_subsample the sample
   floor(t_r / Ts) and the rest of t_r as the delay, else k_r). */
typedef struct {
    long long first, last;
    double delay;                 /* s after sample `first` (modes 0, 1); 0 in mode 2 */
} ReleaseWindow;
ReleaseWindow model_release_window(const ModelData *d);

#endif
