/* Torque check of a planned trajectory with the initial model (Eq. 3), beside the planner. */
#ifndef THROW_PLAN_CHECK_H
#define THROW_PLAN_CHECK_H

#include "control.h"
#include "planner.h"

typedef struct {
    double tau_max[2];    /* N m: max |tau_j| along the plan */
    int joint;            /* -1: within the limits; else the first joint above its limit */
    double tau;           /* that joint's |tau| ... */
    double t;             /* ... at this time (s, from the start of the plan) */
} PlanTorque;

/* max |tau_j| of the rigid model phi along the plan, at every sample and midpoint (step Ts / 2)
   up to the end of the deceleration and at PLAN_STAGE_NODES points across each joint's own
   acceleration and deceleration stage, so a stage shorter than a sample cannot hide its peak.
   Stops at the first point above `limit`; out->joint says which joint, if any. */
void plan_check_torque(const Plan *plan, const double phi[2][N_PHI], const double limit[2],
                       double Ts, PlanTorque *out);

#endif
