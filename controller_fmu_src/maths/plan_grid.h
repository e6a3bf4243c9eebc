/* The release on the sample grid: the t_c (or t_t) for which the planned release time t_r is a
   whole number of samples (docs/design.md section 2; controller_fmu_src/README.md). */
#ifndef THROW_PLAN_GRID_H
#define THROW_PLAN_GRID_H

#include <stddef.h>

#include "planner.h"

typedef enum { GRID_OFF = 0, GRID_MOVE_T_C = 1, GRID_MOVE_T_T = 2 } GridMode;

/* mode 2 scans t_t over this range (s) */
#define GRID_T_T_MIN 0.2
#define GRID_T_T_MAX 5.0

typedef struct {
    double t_t, t_c;   /* the values to plan with (t_r = k Ts to ~1e-15 s) */
    long k;            /* the sample t_r lands on */
} GridPlan;

/* Move t_c (mode 1, scanning (0, t_t)) or t_t (mode 2, scanning [GRID_T_T_MIN, GRID_T_T_MAX])
   so that t_r = k Ts: for t_r_target > 0, k = round(t_r_target / Ts); for 0, the sample
   nearest the plan with the given t_t, t_c, or the next one on the other side of it if no value
   reaches the nearest. Sign changes of t_r - k Ts among feasible plans of the scan are refined
   by bisection to 1e-15 s (bounded: a fixed scan, at most 200 halvings of at most 64
   brackets per sample); the root nearest the given value wins. Returns 1 if found; 0 when none
   exists, with a sentence in msg (the reachable range of t_r included); -1 when the release
   point itself cannot be planned (out of reach, singular: the planner's sentence in msg). */
int plan_on_grid(const PlanInput *in, GridMode mode, double Ts, double t_r_target, GridPlan *out,
                 char *msg, size_t msg_len);

#endif
