#include "plan_grid.h"

#include <stdio.h>
#include <stdlib.h>

#include "finite.h"
#include "libm.h"

#define N_T_C 800          /* t_c scan: t_t i / N_T_C, i = 1 .. N_T_C - 1 */
#define N_T_T 2400         /* t_t scan: 2 ms steps over [GRID_T_T_MIN, GRID_T_T_MAX] */
#define MAX_BRACKETS 64    /* sign changes refined per sample, nearest first */
#define MAX_HALVINGS 200
#define ROOT_TOL 1e-12     /* |t_r - k Ts| of an accepted root (not a jump between branches) */

typedef struct {
    PlanInput in;
    GridMode mode;
    int n;                         /* scan points */
    double x[N_T_T + 1];           /* the scanned t_c or t_t */
    double t_r[N_T_T + 1];         /* planned t_r there (NAN: no plan), once known */
    unsigned char known[N_T_T + 1];
} Scan;

/* Planned t_r with t_c (mode 1) or t_t (mode 2) set to x; NAN when there is no plan. */
static double t_r_at(const Scan *s, double x) {
    PlanInput in = s->in;
    Plan plan;
    if (s->mode == GRID_MOVE_T_C)
        in.t_c = x;
    else
        in.t_t = x;
    if (plan_compute(&in, &plan, NULL, 0) != PLAN_OK)
        return NAN;
    return plan.t_r;
}

/* t_r at scan point i, planned on first use (the search usually needs few points). */
static double t_r_point(Scan *s, int i) {
    if (!s->known[i]) {
        s->t_r[i] = t_r_at(s, s->x[i]);
        s->known[i] = 1;
    }
    return s->t_r[i];
}

static void scan_points(Scan *s) {
    if (s->mode == GRID_MOVE_T_C) {
        s->n = N_T_C - 1;
        for (int i = 0; i < s->n; i++)
            s->x[i] = (double)(i + 1) * (s->in.t_t / N_T_C);
    } else {
        s->n = N_T_T + 1;
        for (int i = 0; i < s->n; i++)
            s->x[i] = GRID_T_T_MIN + (double)i * ((GRID_T_T_MAX - GRID_T_T_MIN) / N_T_T);
    }
    for (int i = 0; i < s->n; i++)
        s->known[i] = 0;
}

/* Bisection of t_r(x) - target on the sign change [a, b]; 1 if it ends at a root (and not at a
   jump of t_r between two branches of Eq. 18). */
static int bisect(const Scan *s, double a, double b, double fa, double target, double *root) {
    for (int it = 0; it < MAX_HALVINGS && b - a > 1e-15; it++) {
        const double m = a + 0.5 * (b - a);
        const double fm = t_r_at(s, m) - target;
        if (num_is_nan(fm))
            return 0;
        if (fm == 0.0) {
            *root = m;
            return 1;
        }
        if ((fm < 0.0) == (fa < 0.0)) {
            a = m;
            fa = fm;
        } else {
            b = m;
        }
    }
    *root = a + 0.5 * (b - a);
    return fabs(t_r_at(s, *root) - target) < ROOT_TOL;
}

/* 1 (and *root) if [x_i, x_i+1] holds a sign change of t_r - target that refines to a root;
   *tried counts the sign changes refined. */
static int try_bracket(Scan *s, int i, double target, double *root, int *tried) {
    const double f0 = t_r_point(s, i) - target;
    const double f1 = t_r_point(s, i + 1) - target;
    if (num_is_nan(f0) || num_is_nan(f1) || f0 * f1 > 0.0)
        return 0;
    (*tried)++;
    if (f0 == 0.0) {
        *root = s->x[i];
        return 1;
    }
    return bisect(s, s->x[i], s->x[i + 1], f0, target, root);
}

/* The brackets [x_i, x_i+1] in the order of |x_i - x0| (lower i first on ties), nearest first:
   the first that refines to a root wins. */
static int find_root(Scan *s, double target, double x0, double *root) {
    const int last = s->n - 2;     /* brackets i = 0 .. last */
    int right = 0;
    int tried = 0;
    while (right < last && s->x[right] < x0)
        right++;
    int left = right - 1;
    while ((left >= 0 || right <= last) && tried < MAX_BRACKETS) {
        int i;
        const int take_left = right > last ||
                              (left >= 0 && fabs(s->x[left] - x0) <= fabs(s->x[right] - x0));
        if (take_left)
            i = left--;
        else
            i = right++;
        if (try_bracket(s, i, target, root, &tried))
            return 1;
    }
    return 0;
}

/* The failure sentence: which samples were tried and the t_r the feasible plans reach. */
static void no_root(Scan *s, const long k[2], int nk, double Ts, char *msg, size_t len) {
    const char *var = s->mode == GRID_MOVE_T_C ? "t_c" : "t_t";
    double r_lo = INFINITY, r_hi = -INFINITY, x_lo = INFINITY, x_hi = -INFINITY;
    char tried[120];
    for (int i = 0; i < s->n; i++) {
        if (num_is_nan(t_r_point(s, i)))
            continue;
        r_lo = lm_fmin(r_lo, s->t_r[i]);
        r_hi = lm_fmax(r_hi, s->t_r[i]);
        x_lo = lm_fmin(x_lo, s->x[i]);
        x_hi = lm_fmax(x_hi, s->x[i]);
    }
    if (nk > 1)
        snprintf(tried, sizeof tried, "sample %ld (t_r = %.6g s) or %ld (%.6g s)", k[0],
                 (double)k[0] * Ts, k[1], (double)k[1] * Ts);
    else
        snprintf(tried, sizeof tried, "sample %ld (t_r = %.6g s)", k[0], (double)k[0] * Ts);
    if (!(r_lo <= r_hi)) {
        snprintf(msg, len, "no %s in the scanned range gives a feasible plan, so none puts the "
                 "planned release on %s", var, tried);
        return;
    }
    snprintf(msg, len, "no %s puts the planned release on %s: the feasible plans reach t_r in "
             "[%.6g, %.6g] s for %s in [%.6g, %.6g] s", var, tried, r_lo, r_hi, var, x_lo, x_hi);
}

/* The samples to try: round(t_r_target / Ts), or the nearest to the given plan and the next
   one on the other side. Returns their count, 0 if the given plan fails. */
static int targets(const PlanInput *in, double Ts, double t_r_target, long k[2], char *msg,
                   size_t len) {
    Plan plan;
    char why[400];
    if (t_r_target > 0.0) {
        k[0] = (long)lm_floor(t_r_target / Ts + 0.5);
        return 1;
    }
    if (plan_compute(in, &plan, why, sizeof why) != PLAN_OK) {
        snprintf(msg, len, "cannot choose the release sample from the plan with the given t_t "
                 "and t_c (%s); set t_r_target", why);
        return 0;
    }
    const double r = plan.t_r / Ts;
    k[0] = (long)lm_floor(r + 0.5);
    k[1] = r > (double)k[0] ? k[0] + 1 : k[0] - 1;
    return 2;
}

int plan_on_grid(const PlanInput *in, GridMode mode, double Ts, double t_r_target, GridPlan *out,
                 char *msg, size_t msg_len) {
    long k[2];
    double root = 0.0;
    Plan given;
    const PlanResult geometry = plan_compute(in, &given, msg, msg_len);
    if (geometry == PLAN_OUT_OF_REACH || geometry == PLAN_SINGULAR)
        return -1; /* no t_t or t_c can help: the planner's message says why */
    const int nk = targets(in, Ts, t_r_target, k, msg, msg_len);
    if (nk == 0)
        return 0;
    Scan *s = (Scan *)malloc(sizeof *s);
    if (!s) {
        snprintf(msg, msg_len, "out of memory for the scan of the release on the sample grid");
        return 0;
    }
    s->in = *in;
    s->mode = mode;
    scan_points(s);
    const double x0 = mode == GRID_MOVE_T_C ? in->t_c : in->t_t;
    int found = -1;
    for (int j = 0; j < nk && found < 0; j++) {
        if (find_root(s, (double)k[j] * Ts, x0, &root))
            found = j;
    }
    if (found < 0)
        no_root(s, k, nk, Ts, msg, msg_len);
    free(s);
    if (found < 0)
        return 0;
    out->t_t = mode == GRID_MOVE_T_T ? root : in->t_t;
    out->t_c = mode == GRID_MOVE_T_C ? root : in->t_c;
    out->k = k[found];
    return 1;
}
