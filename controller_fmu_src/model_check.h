/* The checks that refuse a value, each naming the parameter, its value and the allowed range:
   the setters' check of one variable (var_check_set, var_unknown: declared with the accessors
   in the generated variables.h), the parameters at exitInitializationMode, and a plan. */
#ifndef THROW_MODEL_CHECK_H
#define THROW_MODEL_CHECK_H

#include <stddef.h>

#include "config.h"
#include "logger.h"
#include "variables.h"

/* Logs "Parameter name = value: why" and returns StatusError. */
Status param_fail(Logger *log, const char *name, double value, const char *why);

/* Every parameter in its range (as the setters: the values may come from a deserialized state)
   and the checks that need no plan; logs and returns StatusError naming the parameter, its
   value and the allowed range. */
Status model_validate(const ModelData *d, Logger *log);
/* The checks that need no plan (the penalty step of Eq. 14, the initial inertia matrix, the
   range of the candidate belts): 0, or 1 and "Parameter name = value: why" in msg. */
int model_params_problem(const ModelData *d, char *msg, size_t len);
/* The checks of a plan (sample counts before k_r, at most 1e7 samples of motion, the torque
   limits with the start estimates phi_start): 0 if it passes, else 1 and "Parameter name =
   value: why" in msg; tau_plan_max gets the plan's max |tau_j|. */
int model_plan_problem(const ModelData *d, double tau_plan_max[2], char *msg, size_t len);

/* The value of a variable as a double, whatever its type (vr below VR_COUNT). */
double var_value(const ModelData *d, unsigned int vr);
/* 1 if value is within the variable's range (exclusive bounds as the table says). */
int var_in_range(const VarInfo *v, double value);
/* "> 0", ">= 0 and <= 2", "<= 0.05 s", ...: a variable's range as the messages state it. */
void var_range_text(const VarInfo *v, char *buf, size_t len);

#endif
