/* Trajectory planner (paper Sec. 3, Eq. 15-18; docs/design.md section 2). Plain C on plain
   structs. */
#ifndef THROW_PLANNER_H
#define THROW_PLANNER_H

#include <stddef.h>

typedef struct {
    double l1, l2, g;
    double x_e, y_e;      /* mark */
    double x_r, y_r;      /* release point */
    double t_t, t_c;      /* total time, half release stage */
    double T_dec;         /* 0: mirror */
    double theta0[2];
} PlanInput;

typedef enum {
    PLAN_OK = 0,
    PLAN_OUT_OF_REACH,
    PLAN_SINGULAR,
    PLAN_NO_REAL_SOLUTION,
    PLAN_CONTRADICTS_TIMING,
    PLAN_BAD_INPUT
} PlanResult;

typedef struct {
    double t_r, t_f;              /* release time (from start of the plan), flight time */
    double theta_r[2], w[2];      /* release angles, constant stage speeds */
    double t_S1, t_S2;            /* end of acceleration, end of release stage */
    double t_start[2];            /* start of motion per joint */
    double Ta[2], Td[2];          /* acceleration, deceleration durations */
    double theta0[2];
    double t_end;                 /* end of the last deceleration */
    int n_solutions;              /* valid t_f found */
    int n_real_roots;             /* distinct real roots of both cubics */
    int joint;                    /* 0/1: joint with the larger ratio r_j (starts at t = 0) */
} Plan;

/* Solve Eq. 18 and build the plan. On failure returns the reason and writes a sentence into
   msg. */
PlanResult plan_compute(const PlanInput *in, Plan *plan, char *msg, size_t msg_len);

/* Reference angle, rate, acceleration of both joints at time t (from the start of the plan). */
void plan_eval(const Plan *plan, double t, double qd[2], double qd_dot[2], double qd_ddot[2]);

/* Stage of joint j at time t: 0 rest, 1 acceleration, 2 release (constant speed),
   3 deceleration, 4 hold. */
int plan_stage(const Plan *plan, int j, double t);

/* Inverse kinematics with theta1 >= theta2 (elbow angle theta2 - theta1 = -acos(D)); returns 0
   if out of reach. */
int ik_elbow(double l1, double l2, double x, double y, double theta[2]);

/* Real roots of a3 x^3 + a2 x^2 + a1 x + a0 = 0 (any leading coefficients may vanish), polished
   by Newton. Returns the count (at most 3), roots ascending, merged when closer than 1e-12. */
int cubic_real_roots(double a3, double a2, double a1, double a0, double roots[3]);

#endif
