/* doStep of the model: the samples of one communication step. */
#ifndef THROW_MODEL_STEP_H
#define THROW_MODEL_STEP_H

#include "config.h"
#include "logger.h"

/* Check the communication point and step size, then perform every sample k with
   startTime + k Ts in [t, t + h) (an end within a small tolerance of a sample instant counts as
   reaching it), the inputs held; once the throw is over the samples are fast-forwarded. */
Status model_do_step(ModelData *d, Logger *log, double currentCommunicationPoint, double h);

#endif
