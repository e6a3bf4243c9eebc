#include "planner.h"
#include "libm.h"

#include <stdio.h>

#define TOL 1e-12

int ik_elbow(double l1, double l2, double x, double y, double theta[2]) {
    const double D = (x * x + y * y - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
    if (!(D >= -1.0 && D <= 1.0))
        return 0;
    const double rel = -lm_acos(D);
    theta[0] = lm_atan2(y, x) - lm_atan2(l2 * lm_sin(rel), l1 + l2 * lm_cos(rel));
    theta[1] = theta[0] + rel;
    return 1;
}

static double poly3(const double a[4], double x) {
    return ((a[3] * x + a[2]) * x + a[1]) * x + a[0];
}

static double polish(const double a[4], double x) {
    for (int it = 0; it < 8; it++) {
        const double f = poly3(a, x);
        const double df = (3.0 * a[3] * x + 2.0 * a[2]) * x + a[1];
        if (df == 0.0)
            break;
        const double dx = f / df;
        x -= dx;
        if (fabs(dx) <= 1e-16 * (1.0 + fabs(x)))
            break;
    }
    return x;
}

/* Roots of a2 x^2 + a1 x + a0 (a2 may vanish relative to scale); returns the count. */
static int low_order_roots(double a2, double a1, double a0, double scale, double r[3]) {
    int n = 0;
    if (fabs(a2) <= 1e-14 * scale) {
        if (a1 == 0.0)
            return 0;
        r[n++] = -a0 / a1;
        return n;
    }
    const double disc = a1 * a1 - 4.0 * a2 * a0;
    if (disc < 0.0)
        return 0;
    /* numerically stable pair */
    const double q = -0.5 * (a1 + (a1 >= 0.0 ? 1.0 : -1.0) * lm_sqrt(disc));
    if (q != 0.0) {
        r[n++] = q / a2;
        r[n++] = a0 / q;
    } else {
        r[n++] = 0.0;
    }
    return n;
}

/* Real roots of the cubic with a3 != 0: closed form on the depressed cubic x = t - b/3. */
static int cubic_closed_form(double a3, double a2, double a1, double a0, double r[3]) {
    int n = 0;
    const double b = a2 / a3, c = a1 / a3, d = a0 / a3;
    const double p = c - b * b / 3.0;
    const double q = 2.0 * b * b * b / 27.0 - b * c / 3.0 + d;
    const double disc = q * q / 4.0 + p * p * p / 27.0;
    if (disc > 0.0) {
        const double sq = lm_sqrt(disc);
        r[n++] = lm_cbrt(-q / 2.0 + sq) + lm_cbrt(-q / 2.0 - sq) - b / 3.0;
    } else if (p == 0.0) {
        r[n++] = -b / 3.0;
    } else {
        const double m = 2.0 * lm_sqrt(-p / 3.0);
        double arg = 3.0 * q / (p * m);
        if (arg > 1.0)
            arg = 1.0;
        if (arg < -1.0)
            arg = -1.0;
        const double th = lm_acos(arg) / 3.0;
        for (int k = 0; k < 3; k++)
            r[n++] = m * lm_cos(th - 2.0943951023931954923 * k) - b / 3.0;
    }
    return n;
}

int cubic_real_roots(double a3, double a2, double a1, double a0, double roots[3]) {
    const double a[4] = { a0, a1, a2, a3 };
    const double scale = lm_fmax(lm_fmax(fabs(a0), fabs(a1)), lm_fmax(fabs(a2), fabs(a3)));
    double r[3];
    int n;
    if (scale == 0.0)
        return 0;
    if (fabs(a3) <= 1e-14 * scale)
        n = low_order_roots(a2, a1, a0, scale, r);
    else
        n = cubic_closed_form(a3, a2, a1, a0, r);
    for (int i = 0; i < n; i++)
        r[i] = polish(a, r[i]);
    /* sort ascending, merge near-duplicates */
    for (int i = 1; i < n; i++) {
        for (int j = i; j > 0 && r[j] < r[j - 1]; j--) {
            const double t = r[j];
            r[j] = r[j - 1];
            r[j - 1] = t;
        }
    }
    int m = 0;
    for (int i = 0; i < n; i++) {
        if (m == 0 || fabs(r[i] - roots[m - 1]) > TOL)
            roots[m++] = r[i];
    }
    return m;
}

static void set_msg(char *msg, size_t len, const char *text) {
    if (msg && len)
        snprintf(msg, len, "%s", text);
}

/* Eq. 18 per joint j: w_j = (c_j + d_j t_f^2) / t_f, dth_j = theta_rj - theta0_j. */
typedef struct {
    double th_r[2];
    double c[2], d[2], dth[2];
} Eq18;

/* Release angles (inverse kinematics) and the coefficients of Eq. 18. */
static PlanResult eq18_setup(const PlanInput *in, Eq18 *e, char *msg, size_t msg_len) {
    char buf[400];
    const double l1 = in->l1, l2 = in->l2;
    const double rho = lm_hypot(in->x_r, in->y_r);
    if (rho > l1 + l2 || rho < fabs(l1 - l2) || !ik_elbow(l1, l2, in->x_r, in->y_r, e->th_r)) {
        snprintf(buf, sizeof buf, "release point (x_r, y_r) = (%g, %g) m is out of reach: "
                 "|p_r| = %g m must lie in [|l1 - l2|, l1 + l2] = [%g, %g] m",
                 in->x_r, in->y_r, rho, fabs(l1 - l2), l1 + l2);
        set_msg(msg, msg_len, buf);
        return PLAN_OUT_OF_REACH;
    }
    const double s1 = lm_sin(e->th_r[0]), c1 = lm_cos(e->th_r[0]);
    const double s2 = lm_sin(e->th_r[1]), c2 = lm_cos(e->th_r[1]);
    const double det = l1 * l2 * lm_sin(e->th_r[1] - e->th_r[0]); /* det J */
    if (fabs(det) < 1e-9 * l1 * l2) {
        snprintf(buf, sizeof buf, "release point (x_r, y_r) = (%g, %g) m is a kinematic "
                 "singularity (arm stretched or folded): the Jacobian is not invertible",
                 in->x_r, in->y_r);
        set_msg(msg, msg_len, buf);
        return PLAN_SINGULAR;
    }
    /* rows of J^-1, J = [[-l1 s1, -l2 s2], [l1 c1, l2 c2]] */
    const double A[2] = { l2 * c2 / det, -l1 * c1 / det };
    const double B[2] = { l2 * s2 / det, -l1 * s1 / det };
    for (int j = 0; j < 2; j++) {
        e->c[j] = A[j] * (in->x_e - in->x_r) + B[j] * (in->y_e - in->y_r);
        e->d[j] = B[j] * in->g / 2.0;
        e->dth[j] = e->th_r[j] - in->theta0[j];
    }
    return PLAN_OK;
}

/* The roots of both cubics judged against the timing (docs/design.md section 2). */
typedef struct {
    double best_tf, best_speed;
    int best_joint, n_valid, n_real, n_eq18;
    double seen[6];
} RootSearch;

/* 1 if a root t_f of cubic j is a valid solution (n_eq18 counts the roots of the max{}
   branch of Eq. 18); *speed = max |w|. */
static int judge_root(const PlanInput *in, const Eq18 *e, int j, double tf, RootSearch *s,
                      double *speed) {
    double w[2], r[2];
    if (!(tf > TOL))
        return 0;
    for (int k = 0; k < 2; k++)
        w[k] = (e->c[k] + e->d[k] * tf * tf) / tf;
    if (w[0] == 0.0 || w[1] == 0.0)
        return 0;
    for (int k = 0; k < 2; k++)
        r[k] = e->dth[k] / w[k];
    const int o = 1 - j;
    if (!(r[j] >= r[o] - TOL))
        return 0;                                 /* j must have the larger ratio */
    s->n_eq18++;                                  /* a root of the max{} branch of Eq. 18 */
    if (!(tf < in->t_t - TOL))
        return 0;
    if (!(r[0] > TOL && r[1] > TOL))
        return 0;                                 /* moving towards the release angle */
    if (!(r[0] - in->t_c > TOL && r[1] - in->t_c > TOL))
        return 0;                                 /* Ta_j > 0 */
    *speed = lm_fmax(fabs(w[0]), fabs(w[1]));
    return 1;
}

static void search_roots(const PlanInput *in, const Eq18 *e, RootSearch *s) {
    const double T = in->t_t + in->t_c;
    s->best_tf = 0.0;
    s->best_speed = INFINITY;
    s->best_joint = 0;
    s->n_valid = 0;
    s->n_real = 0;
    s->n_eq18 = 0;
    for (int j = 0; j < 2; j++) {
        double roots[3];
        const int n = cubic_real_roots(-e->d[j], T * e->d[j], -(e->c[j] + 2.0 * e->dth[j]),
                                       T * e->c[j], roots);
        for (int i = 0; i < n; i++) {
            const double tf = roots[i];
            double speed;
            int dup = 0;
            for (int k = 0; k < s->n_real; k++)
                dup |= fabs(s->seen[k] - tf) <= TOL;
            if (!dup)
                s->seen[s->n_real++] = tf;
            if (!judge_root(in, e, j, tf, s, &speed) || dup)
                continue; /* a duplicate t_f was already judged from the other cubic */
            s->n_valid++;
            if (speed < s->best_speed) {
                s->best_speed = speed;
                s->best_tf = tf;
                s->best_joint = j;
            }
        }
    }
}

static PlanResult no_solution(const PlanInput *in, const RootSearch *s, char *msg, size_t len) {
    char buf[400];
    if (!msg || !len)
        return s->n_eq18 == 0 ? PLAN_NO_REAL_SOLUTION : PLAN_CONTRADICTS_TIMING;
    if (s->n_eq18 == 0) {
        snprintf(buf, sizeof buf, "no real solution t_f > 0 of Eq. 18 (no root of the cubic "
                 "with the joint of the larger ratio) for p_r = (%g, %g) m, p_e = (%g, %g) m, "
                 "t_t = %g s, t_c = %g s", in->x_r, in->y_r, in->x_e, in->y_e, in->t_t, in->t_c);
        set_msg(msg, len, buf);
        return PLAN_NO_REAL_SOLUTION;
    }
    snprintf(buf, sizeof buf, "all %d solutions t_f of Eq. 18 contradict the timing (need 0 < "
             "t_f < t_t, both joints moving towards the release angle, every stage > 0) for "
             "p_r = (%g, %g) m, p_e = (%g, %g) m, t_t = %g s, t_c = %g s",
             s->n_eq18, in->x_r, in->y_r, in->x_e, in->y_e, in->t_t, in->t_c);
    set_msg(msg, len, buf);
    return PLAN_CONTRADICTS_TIMING;
}

/* The stages of both joints from the chosen flight time. */
static void build_plan(const PlanInput *in, const Eq18 *e, double tf, Plan *plan) {
    double r[2];
    for (int k = 0; k < 2; k++) {
        plan->w[k] = (e->c[k] + e->d[k] * tf * tf) / tf;
        r[k] = e->dth[k] / plan->w[k];
        plan->theta_r[k] = e->th_r[k];
        plan->theta0[k] = in->theta0[k];
    }
    const double rmax = lm_fmax(r[0], r[1]);
    plan->t_f = tf;
    plan->t_S1 = 2.0 * (rmax - in->t_c);
    plan->t_r = plan->t_S1 + in->t_c;
    plan->t_S2 = plan->t_r + in->t_c;
    plan->t_end = plan->t_S2;
    for (int k = 0; k < 2; k++) {
        plan->Ta[k] = 2.0 * (r[k] - in->t_c);
        plan->t_start[k] = plan->t_S1 - plan->Ta[k];
        if (plan->t_start[k] < 0.0 && plan->t_start[k] > -1e-12)
            plan->t_start[k] = 0.0;
        plan->Td[k] = in->T_dec > 0.0 ? in->T_dec : plan->Ta[k];
        plan->t_end = lm_fmax(plan->t_end, plan->t_S2 + plan->Td[k]);
    }
}

PlanResult plan_compute(const PlanInput *in, Plan *plan, char *msg, size_t msg_len) {
    char buf[400];
    Eq18 e;
    RootSearch s;
    if (!(in->l1 > 0.0 && in->l2 > 0.0 && in->t_t > 0.0 && in->t_c > 0.0 && in->T_dec >= 0.0)) {
        set_msg(msg, msg_len, "planner needs l1 > 0, l2 > 0, t_t > 0, t_c > 0, T_dec >= 0");
        return PLAN_BAD_INPUT;
    }
    const PlanResult setup = eq18_setup(in, &e, msg, msg_len);
    if (setup != PLAN_OK)
        return setup;
    search_roots(in, &e, &s);
    plan->n_real_roots = s.n_real;
    plan->n_solutions = s.n_valid;
    if (s.n_valid == 0)
        return no_solution(in, &s, msg, msg_len);
    build_plan(in, &e, s.best_tf, plan);
    plan->joint = s.best_joint;
    if (!msg || !msg_len)
        return PLAN_OK; /* no message wanted (a scan of many plans): skip the formatting */
    snprintf(buf, sizeof buf, "planned t_f = %.12g s, t_r = %.12g s (%d valid solution%s of "
             "Eq. 18, chose the smallest max joint speed %.6g rad/s)", s.best_tf, plan->t_r,
             s.n_valid, s.n_valid == 1 ? "" : "s", s.best_speed);
    set_msg(msg, msg_len, buf);
    return PLAN_OK;
}

static void eval_joint(const Plan *p, int j, double t, double *q, double *qd, double *qdd) {
    const double w = p->w[j], Ta = p->Ta[j], Td = p->Td[j];
    const double q_S1 = p->theta0[j] + w * Ta / 2.0;
    const double q_S2 = q_S1 + w * (p->t_S2 - p->t_S1);
    if (t <= p->t_start[j]) {
        *q = p->theta0[j];
        *qd = 0.0;
        *qdd = 0.0;
    } else if (t < p->t_S1) {
        const double tau = t - p->t_start[j], k = 6.0 * w / (Ta * Ta * Ta);
        *qdd = k * tau * (Ta - tau);
        *qd = k * tau * tau * (Ta / 2.0 - tau / 3.0);
        *q = p->theta0[j] + k * tau * tau * tau * (Ta / 6.0 - tau / 12.0);
    } else if (t <= p->t_S2) {
        *qdd = 0.0;
        *qd = w;
        *q = q_S1 + w * (t - p->t_S1);
    } else if (t < p->t_S2 + Td) {
        const double tau = t - p->t_S2, k = 6.0 * w / (Td * Td * Td);
        *qdd = -k * tau * (Td - tau);
        *qd = w - k * tau * tau * (Td / 2.0 - tau / 3.0);
        *q = q_S2 + w * tau - k * tau * tau * tau * (Td / 6.0 - tau / 12.0);
    } else {
        *qdd = 0.0;
        *qd = 0.0;
        *q = q_S2 + w * Td / 2.0;
    }
}

void plan_eval(const Plan *plan, double t, double qd[2], double qd_dot[2], double qd_ddot[2]) {
    for (int j = 0; j < 2; j++)
        eval_joint(plan, j, t, &qd[j], &qd_dot[j], &qd_ddot[j]);
}

int plan_stage(const Plan *p, int j, double t) {
    if (t < p->t_start[j])
        return 0;
    if (t < p->t_S1)
        return 1;
    if (t <= p->t_S2)
        return 2;
    if (t < p->t_S2 + p->Td[j])
        return 3;
    return 4;
}
