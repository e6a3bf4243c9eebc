#include "predictor.h"

#include <string.h>

#include "finite.h"
#include "libm.h"

static void matmul4(const double A[16], const double B[16], double C[16]) {
    for (int i = 0; i < 4; i++) {
        for (int j = 0; j < 4; j++) {
            C[4 * i + j] = A[4 * i] * B[j] + A[4 * i + 1] * B[4 + j] + A[4 * i + 2] * B[8 + j]
                           + A[4 * i + 3] * B[12 + j];
        }
    }
}

static double identity4(int i) {
    return (i % 5 == 0) ? 1.0 : 0.0;
}

/* Scaling and squaring: X = A / 2^s with ||X||_inf <= 1, exp(X) by its Taylor polynomial of
   degree 19 (remainder < 1/20! < 5e-19) evaluated Paterson-Stockmeyer style in X^4 with 7
   products, then squared s times. Few squarings keep the rounding error near 1e-15. */
void expm4(const double A[16], double E[16]) {
    static const double c[20] = {
        1.0, 1.0, 1.0 / 2, 1.0 / 6, 1.0 / 24, 1.0 / 120, 1.0 / 720, 1.0 / 5040, 1.0 / 40320,
        1.0 / 362880, 1.0 / 3628800, 1.0 / 39916800, 1.0 / 479001600, 1.0 / 6227020800.0,
        1.0 / 87178291200.0, 1.0 / 1307674368000.0, 1.0 / 20922789888000.0,
        1.0 / 355687428096000.0, 1.0 / 6402373705728000.0, 1.0 / 121645100408832000.0
    };
    double norm = 0.0;
    for (int i = 0; i < 4; i++) {
        const double r = fabs(A[4 * i]) + fabs(A[4 * i + 1]) + fabs(A[4 * i + 2])
                         + fabs(A[4 * i + 3]);
        if (r > norm)
            norm = r;
    }
    int s = 0;
    double scale = 1.0;
    while (norm * scale > 1.0 && s < 1100) {
        scale *= 0.5;
        s++;
    }
    double X[16], X2[16], X3[16], X4[16], P[16], T[16];
    for (int i = 0; i < 16; i++)
        X[i] = A[i] * scale;
    matmul4(X, X, X2);
    matmul4(X2, X, X3);
    matmul4(X2, X2, X4);
    /* p = B0 + X4 (B1 + X4 (B2 + X4 (B3 + X4 B4))), B_m = sum_{i<4} c[4m+i] X^i */
    for (int i = 0; i < 16; i++)
        P[i] = c[16] * identity4(i) + c[17] * X[i] + c[18] * X2[i] + c[19] * X3[i];
    for (int m = 3; m >= 0; m--) {
        matmul4(X4, P, T);
        for (int i = 0; i < 16; i++)
            P[i] = T[i] + c[4 * m] * identity4(i) + c[4 * m + 1] * X[i] + c[4 * m + 2] * X2[i]
                   + c[4 * m + 3] * X3[i];
    }
    for (int k = 0; k < s; k++) {
        matmul4(P, P, T);
        for (int i = 0; i < 16; i++)
            P[i] = T[i];
    }
    for (int i = 0; i < 16; i++)
        E[i] = P[i];
}

int target_error(const PredictorInput *in, const double q[2], const double q_dot[2], double *e_y) {
    const double c1 = lm_cos(q[0]);
    const double s1 = lm_sin(q[0]);
    const double c2 = lm_cos(q[1]);
    const double s2 = lm_sin(q[1]);
    const double x = in->l1 * c1 + in->l2 * c2;
    const double y = in->l1 * s1 + in->l2 * s2;
    const double xd = -in->l1 * s1 * q_dot[0] - in->l2 * s2 * q_dot[1];
    const double yd = in->l1 * c1 * q_dot[0] + in->l2 * c2 * q_dot[1];
    if (xd == 0.0)
        return 0;
    const double tf = (in->x_e - x) / xd;
    if (!(tf > 0.0))
        return 0;
    const double ey = in->y_e - (y + yd * tf - 0.5 * in->g * tf * tf);
    if (!num_is_finite(ey))
        return 0; /* absurd measurements overflow: no valid candidate, not a NaN prediction */
    *e_y = ey;
    return 1;
}

int error_dynamics(const PredictorInput *in, const double phi[2][N_PHI], const double q[2],
                   double A[16]) {
    const double m12 = 0.5 * (phi[0][0] + phi[1][0]) * lm_cos(q[1] - q[0]);
    const double m11 = phi[0][1];
    const double m22 = phi[1][1];
    const double det = m11 * m22 - m12 * m12;
    if (!(m11 > 0.0 && det > 0.0))
        return 0;
    /* Minv KD */
    const double MK[4] = { m22 * in->KD[0] / det, -m12 * in->KD[1] / det,
                           -m12 * in->KD[0] / det, m11 * in->KD[1] / det };
    for (int i = 0; i < 16; i++)
        A[i] = 0.0;
    A[2] = 1.0;
    A[7] = 1.0;
    /* e'' = -Lambda e' - Minv KD (e' + Lambda e); the reference loop without -Lambda e' */
    for (int i = 0; i < 2; i++) {
        for (int j = 0; j < 2; j++) {
            const double own = (i == j && !in->reference_loop) ? in->Lambda[i] : 0.0;
            A[4 * (2 + i) + j] = -MK[2 * i + j] * in->Lambda[j];
            A[4 * (2 + i) + 2 + j] = -MK[2 * i + j] - own;
        }
    }
    return 1;
}

/* ---- the predicted target error as a function of the release instant ---------------------- */

typedef struct {
    long key;                              /* -1: xs at offset 0; m >= 0: candidate m; -2: empty */
    double o;                              /* offset (s into the error dynamics) of the base */
    int n;                                 /* terms kept */
    double w[PRED_TAYLOR_TERMS][4];        /* A^j x_base / j! */
} TaylorBase;

/* e_y(tau) for the release command at t_k + tau: the object leaves at u = latency + tau after t_k.
   The link state at u is the flexible prediction for u <= u0 and the error dynamics (Eq. 20) from
   the error state xs at u0 after that; o = u - u0 is the time into the error dynamics. */
typedef struct {
    const PredictorInput *in;
    const Plan *plan;
    const PredictorStart *st;
    double t_k, u0;
    double A[16], xs[4];
    int ok, taylor;                        /* taylor: terms of the series, 0: exp(A s) */
    double xg[PRED_GRID_STORE][4];         /* error state at the candidate samples (scan) */
    int xg_ok[PRED_GRID_STORE];
    double gg[PRED_GRID_STORE];            /* e_y at the candidate samples (scan) */
    int gg_ok[PRED_GRID_STORE];
    TaylorBase cache[2];
    int next;                              /* cache slot to fill next */
    int n_eval;
} Curve;

static void matvec4(const double M[16], const double x[4], double y[4]) {
    for (int i = 0; i < 4; i++) {
        y[i] = M[4 * i] * x[0] + M[4 * i + 1] * x[1] + M[4 * i + 2] * x[2] + M[4 * i + 3] * x[3];
    }
}

static void expm4_times_matrix(const double A[16], double t, double E[16]) {
    double At[16];
    for (int i = 0; i < 16; i++) {
        At[i] = A[i] * t;
    }
    expm4(At, E);
}

static void expm4_times(const double A[16], double t, const double x[4], double y[4]) {
    double E[16];
    expm4_times_matrix(A, t, E);
    matvec4(E, x, y);
}

static void link_from_flex(const FlexTrajectory *f, double u, double q[2], double q_dot[2]) {
    double s[FLEX_NX];
    flex_trajectory_eval(f, u, s);
    q[0] = s[FX_TH1];
    q[1] = s[FX_TH2];
    q_dot[0] = s[FX_W1];
    q_dot[1] = s[FX_W2];
}

static void error_to_link(const Curve *c, double u, const double x[4], double q[2],
                          double q_dot[2]) {
    double qd[2], qd_dot[2], qd_ddot[2];
    plan_eval(c->plan, c->t_k + u, qd, qd_dot, qd_ddot);
    for (int j = 0; j < 2; j++) {
        q[j] = qd[j] - x[j];
        q_dot[j] = qd_dot[j] - x[2 + j];
    }
}

/* Terms of a Taylor series of exp(A s) x for 0 <= s <= Ts: the smallest n with z^n / n! below
   PRED_TAYLOR_TOL, z the norm of A balanced for x = [e, e' / sigma] (rad and rad/s differ by a
   rate of order Lambda) times Ts; 0 (use exp(A s)) when z > 2. */
static int taylor_terms(const double A[16], double Ts) {
    double nB = 0.0, nC = 0.0;
    for (int i = 2; i < 4; i++) {
        const double rB = fabs(A[4 * i]) + fabs(A[4 * i + 1]);
        const double rC = fabs(A[4 * i + 2]) + fabs(A[4 * i + 3]);
        nB = rB > nB ? rB : nB;
        nC = rC > nC ? rC : nC;
    }
    const double sigma = nB > 1.0 ? lm_sqrt(nB) : 1.0;
    const double nb = sigma > nB / sigma + nC ? sigma : nB / sigma + nC;
    const double z = nb * Ts;
    if (!(z <= 2.0)) {
        return 0;
    }
    double term = 1.0;
    for (int n = 1; n < PRED_TAYLOR_TERMS; n++) {
        term *= z / n;
        if (term < PRED_TAYLOR_TOL) {
            return n;
        }
    }
    return PRED_TAYLOR_TERMS;
}

/* y = A x for the error dynamics' structure A = [[0, I], [B, C]]. */
static void error_dynamics_times(const double A[16], const double x[4], double y[4]) {
    y[0] = x[2];
    y[1] = x[3];
    y[2] = A[8] * x[0] + A[9] * x[1] + A[10] * x[2] + A[11] * x[3];
    y[3] = A[12] * x[0] + A[13] * x[1] + A[14] * x[2] + A[15] * x[3];
}

static void curve_init(Curve *c, const PredictorInput *in, const Plan *plan,
                       const double phi[2][N_PHI], const PredictorStart *st, long k) {
    double q[2], q_dot[2];
    memset(c, 0, sizeof *c);
    c->in = in;
    c->plan = plan;
    c->st = st;
    c->t_k = (double)k * in->Ts;
    c->u0 = st->flex ? st->flex->n * st->flex->h : 0.0;
    c->cache[0].key = -2;
    c->cache[1].key = -2;
    c->ok = error_dynamics(in, phi, st->q, c->A);
    if (st->flex) {
        link_from_flex(st->flex, c->u0, q, q_dot);
    } else {
        memcpy(q, st->q, sizeof q);
        memcpy(q_dot, st->q_dot, sizeof q_dot);
    }
    double qd[2], qd_dot[2], qd_ddot[2];
    plan_eval(plan, c->t_k + c->u0, qd, qd_dot, qd_ddot);
    for (int j = 0; j < 2; j++) {
        c->xs[j] = qd[j] - q[j];
        c->xs[2 + j] = qd_dot[j] - q_dot[j];
    }
    c->taylor = c->ok ? taylor_terms(c->A, in->Ts) : 0;
}

/* Offset into the error dynamics of candidate sample n (negative: inside the flexible part). */
static double grid_offset(const Curve *c, long n) {
    return c->in->latency + (double)n * c->in->Ts - c->u0;
}

/* The Taylor base for offset o: candidate m with o_m <= o < o_m + Ts (its scanned state), or xs at
   offset 0 when o_m <= 0. */
static int known(const Curve *c, long m) {
    return m >= 0 && m < PRED_GRID_STORE && c->xg_ok[m];
}

static TaylorBase *taylor_base(Curve *c, double o) {
    long m = (long)lm_floor((o - grid_offset(c, 0)) / c->in->Ts);
    if (m > 0 && !known(c, m) && (known(c, m - 1) || !(grid_offset(c, m - 1) > 0.0))) {
        m--; /* a scan computes candidate m from candidate m - 1 */
    }
    long key = (m < 0 || !(grid_offset(c, m) > 0.0)) ? -1 : m;
    if (key >= 0 && !known(c, key) && o <= c->in->Ts) {
        key = -1;
    }
    for (int i = 0; i < 2; i++) {
        if (c->cache[i].key == key) {
            return &c->cache[i];
        }
    }
    TaylorBase *b = &c->cache[c->next];
    c->next ^= 1;
    b->key = key;
    b->o = (key < 0) ? 0.0 : grid_offset(c, key);
    if (key < 0) {
        memcpy(b->w[0], c->xs, sizeof b->w[0]);
    } else if (known(c, key)) {
        memcpy(b->w[0], c->xg[key], sizeof b->w[0]);
    } else {
        expm4_times(c->A, b->o, c->xs, b->w[0]);
    }
    b->n = c->taylor;
    for (int j = 1; j < b->n; j++) {
        const double inv_j = 1.0 / j;
        error_dynamics_times(c->A, b->w[j - 1], b->w[j]);
        for (int i = 0; i < 4; i++) {
            b->w[j][i] *= inv_j;
        }
    }
    return b;
}

/* Error state at offset o >= 0: a Taylor series about the nearest base at most Ts before it
   (to PRED_TAYLOR_TOL, see taylor_terms), else exp(A o) xs. */
static void error_state(Curve *c, double o, double x[4]) {
    if (!c->taylor) {
        expm4_times(c->A, o, c->xs, x);
        return;
    }
    const TaylorBase *b = taylor_base(c, o);
    const double s = o - b->o;
    for (int i = 0; i < 4; i++) {
        double v = b->w[b->n - 1][i];
        for (int j = b->n - 2; j >= 0; j--) {
            v = v * s + b->w[j][i];
        }
        x[i] = v;
    }
}

/* e_y of the release command at t_k + tau. */
static int curve_eval(Curve *c, double tau, double *e_y) {
    double q[2], q_dot[2], x[4];
    const double u = c->in->latency + tau;
    c->n_eval++;
    if (c->st->flex && u <= c->u0) {
        link_from_flex(c->st->flex, u, q, q_dot);
    } else if (!c->st->flex && u == 0.0) { /* the start state itself */
        memcpy(q, c->st->q, sizeof q);
        memcpy(q_dot, c->st->q_dot, sizeof q_dot);
    } else if (c->ok) {
        error_state(c, u - c->u0, x);
        error_to_link(c, u, x, q, q_dot);
    } else {
        return 0;
    }
    return target_error(c->in, q, q_dot, e_y);
}

/* e_y of candidate sample n (tau = n Ts) during a scan n = 0, 1, ...: the error state comes from
   the Taylor base of the previous candidate, which a search in that interval reuses. */
static int scan_candidate(Curve *c, long n, double *e_y) {
    const double o = grid_offset(c, n);
    const double u = c->in->latency + (double)n * c->in->Ts;
    double q[2], q_dot[2];
    if (c->st->flex && u <= c->u0) {
        link_from_flex(c->st->flex, u, q, q_dot);
    } else if (c->ok) {
        double x[4];
        error_state(c, o, x);
        if (n < PRED_GRID_STORE) {
            memcpy(c->xg[n], x, sizeof(double) * 4);
            c->xg_ok[n] = 1;
        }
        error_to_link(c, u, x, q, q_dot);
    } else if (!c->st->flex && u == 0.0) {
        memcpy(q, c->st->q, sizeof q);
        memcpy(q_dot, c->st->q_dot, sizeof q_dot);
    } else {
        return 0;
    }
    c->n_eval++;
    return target_error(c->in, q, q_dot, e_y);
}

/* Root of e_y in [a, b] (e_y(a) e_y(b) < 0), Illinois variant of regula falsi. */
static double find_root(Curve *c, double a, double fa, double b, double fb, double *f_root) {
    double ga = fa, gb = fb;
    double best = fabs(fa) < fabs(fb) ? a : b;
    double f_best = fabs(fa) < fabs(fb) ? fa : fb;
    int side = 0;
    if (b < a) {
        return find_root(c, b, fb, a, fa, f_root);
    }
    for (int it = 0; it < PRED_MAX_ITER && b - a > PRED_TIME_TOL && fabs(f_best) > PRED_ERROR_TOL;
         it++) {
        double m = (a * gb - b * ga) / (gb - ga);
        if (!(m > a && m < b)) {
            m = 0.5 * (a + b);
        }
        double fm;
        if (!curve_eval(c, m, &fm)) {
            break; /* t_f <= 0 inside the interval: keep the best end */
        }
        if (fabs(fm) < fabs(f_best)) {
            best = m;
            f_best = fm;
        }
        if ((fm > 0.0) == (gb > 0.0)) {
            b = m;
            gb = fm;
            ga = (side == -1) ? 0.5 * ga : ga;
            side = -1;
        } else {
            a = m;
            ga = fm;
            gb = (side == 1) ? 0.5 * gb : gb;
            side = 1;
        }
    }
    *f_root = f_best;
    return best;
}

/* Where the parabola through (x[i], f[i]) comes closest to zero inside [lo, hi]: its root nearest
   x_near if it has one there, else its vertex; 0 if neither lies inside. */
static int parabola_target(const double x[3], const double f[3], double lo, double hi,
                           double x_near, double *t) {
    const double d01 = (f[1] - f[0]) / (x[1] - x[0]);
    const double d12 = (f[2] - f[1]) / (x[2] - x[1]);
    const double a = (d12 - d01) / (x[2] - x[0]);       /* f = a s^2 + b s + f1, s = t - x1 */
    const double b = d01 + a * (x[1] - x[0]);
    const double disc = b * b - 4.0 * a * f[1];
    double s;
    if (a == 0.0) {
        s = (b != 0.0) ? -f[1] / b : NAN;
    } else if (disc >= 0.0) {
        const double r1 = (-b + lm_sqrt(disc)) / (2.0 * a);
        const double r2 = (-b - lm_sqrt(disc)) / (2.0 * a);
        s = fabs(r1 + x[1] - x_near) < fabs(r2 + x[1] - x_near) ? r1 : r2;
    } else {
        s = -b / (2.0 * a);
    }
    *t = x[1] + s;
    return *t >= lo && *t <= hi;
}

/* Smallest |e_y| in [lo, hi] with no zero crossing at the three points given: successive
   parabolic interpolation of e_y (a crossing found on the way is refined by find_root). */
static double find_min(Curve *c, double x[3], double f[3], double lo, double hi, double *f_min) {
    int ib = 0;
    for (int i = 1; i < 3; i++) {
        ib = fabs(f[i]) < fabs(f[ib]) ? i : ib;
    }
    double best = x[ib], f_best = f[ib];
    for (int it = 0; it < PRED_MAX_ITER; it++) {
        double t, ft;
        if (!parabola_target(x, f, lo, hi, best, &t) || fabs(t - best) < PRED_TIME_TOL) {
            break;
        }
        if (!curve_eval(c, t, &ft)) {
            break;
        }
        if ((ft > 0.0) != (f_best > 0.0)) {
            return find_root(c, best, f_best, t, ft, f_min);
        }
        int iw = 0;
        for (int i = 1; i < 3; i++) {
            iw = fabs(f[i]) > fabs(f[iw]) ? i : iw;
        }
        x[iw] = t;
        f[iw] = ft;
        if (fabs(ft) < fabs(f_best)) {
            best = t;
            f_best = ft;
        }
        for (int i = 0; i < 2; i++) { /* keep x sorted for the divided differences */
            for (int j = 0; j < 2 - i; j++) {
                if (x[j] > x[j + 1]) {
                    const double tx = x[j], tf = f[j];
                    x[j] = x[j + 1];
                    f[j] = f[j + 1];
                    x[j + 1] = tx;
                    f[j + 1] = tf;
                }
            }
        }
    }
    *f_min = f_best;
    return best;
}

static void set_instant(const PredictorInput *in, long k, double tau, double e_y,
                        PredictorResult *res) {
    long nb = (long)lm_floor(tau / in->Ts);
    double d = tau - (double)nb * in->Ts;
    if (d >= in->Ts) {
        nb++;
        d -= in->Ts;
    }
    res->best = k + nb;
    res->delay = d > 0.0 ? d : 0.0;
    res->e_y = e_y;
}

/* e_y of candidate n from the scan (or evaluated again beyond the stored ones). */
static int candidate(Curve *c, long n, double *g) {
    if (n < PRED_GRID_STORE) {
        *g = c->gg[n];
        return c->gg_ok[n];
    }
    return curve_eval(c, (double)n * c->in->Ts, g);
}

/* Sub-sample choice once the scan has stopped: the first zero crossing between candidates
   n_cross - 1 and n_cross if crossed, else the smallest |e_y| around the best candidate i_min.
   Only an instant inside this sample (tau < Ts) is searched to PRED_TIME_TOL: a later one is
   only reported (t_R), as the zero of the chord or the best candidate, and searched when its
   sample comes with a fresher measurement. */
static void choose_continuous(Curve *c, long k, long N, long n_cross, long i_min, double g_min,
                              PredictorResult *res) {
    const double Ts = c->in->Ts;
    double e_y, x[3], f[3];
    if (n_cross > 0) {
        double ga, gb;
        candidate(c, n_cross - 1, &ga);
        candidate(c, n_cross, &gb);
        const double a = (double)(n_cross - 1) * Ts;
        const double b = (double)n_cross * Ts;
        double tau = a + Ts * ga / (ga - gb);
        e_y = 0.0;
        if (ga == 0.0 || gb == 0.0) {
            tau = (ga == 0.0) ? a : b;
        } else if (n_cross == 1) {
            tau = find_root(c, a, ga, b, gb, &e_y);
        }
        set_instant(c->in, k, tau, e_y, res);
        return;
    }
    if (i_min >= 2) {
        set_instant(c->in, k, (double)i_min * Ts, g_min, res);
        return;
    }
    long m = i_min < 1 ? 1 : (i_min > N - 1 ? N - 1 : i_min); /* the middle of three candidates */
    int valid = N >= 2;
    for (int i = 0; i < 3 && valid; i++) {
        x[i] = (double)(m - 1 + i) * Ts;
        valid = candidate(c, m - 1 + i, &f[i]);
    }
    const double lo = (double)(i_min > 0 ? i_min - 1 : 0) * Ts;
    const double hi = (double)(i_min < N ? i_min + 1 : N) * Ts;
    const double tau = valid ? find_min(c, x, f, lo, hi, &e_y) : (double)i_min * Ts;
    if (valid && fabs(e_y) < fabs(g_min)) {
        set_instant(c->in, k, tau, e_y, res);
    } else {
        set_instant(c->in, k, (double)i_min * Ts, g_min, res);
    }
}

/* The paper's candidates at samples from the measured state (Eq. 20 stepped by exp(A Ts), the
   latency by exp(A L)): the arithmetic of the first release of this FMU, kept bit for bit. */
static void paper_scan(const PredictorInput *in, const Plan *plan, const double phi[2][N_PHI],
                       const PredictorStart *st, long k, long k_last, PredictorResult *res) {
    double A[16], Phi[16], PhiL[16], x[4], qd[2], qd_dot[2], qd_ddot[2];
    double best_abs = INFINITY;
    res->ok = error_dynamics(in, phi, st->q, A);
    plan_eval(plan, (double)k * in->Ts, qd, qd_dot, qd_ddot);
    for (int j = 0; j < 2; j++) {
        x[j] = qd[j] - st->q[j];
        x[2 + j] = qd_dot[j] - st->q_dot[j];
    }
    const int latent = res->ok && in->latency > 0.0;
    if (latent) {
        expm4_times_matrix(A, in->latency, PhiL);
    }
    if (res->ok) {
        expm4_times_matrix(A, in->Ts, Phi);
    }
    for (long n = k; n <= k_last; n++) {
        double q[2], q_dot[2], e_y;
        if (n > k) {
            if (!res->ok) {
                break;
            }
            double xn[4];
            matvec4(Phi, x, xn);
            memcpy(x, xn, sizeof x);
            plan_eval(plan, (double)n * in->Ts, qd, qd_dot, qd_ddot);
        }
        for (int j = 0; j < 2; j++) {
            q[j] = qd[j] - x[j];
            q_dot[j] = qd_dot[j] - x[2 + j];
        }
        if (latent) { /* the object leaves `latency` after sample n: the state predicted then */
            double xl[4], ql[2], ql_dot[2], ql_ddot[2];
            matvec4(PhiL, x, xl);
            plan_eval(plan, (double)n * in->Ts + in->latency, ql, ql_dot, ql_ddot);
            for (int j = 0; j < 2; j++) {
                q[j] = ql[j] - xl[j];
                q_dot[j] = ql_dot[j] - xl[2 + j];
            }
        }
        res->n_eval++;
        if (!target_error(in, q, q_dot, &e_y)) {
            continue;
        }
        res->n_valid++;
        if (n == k) {
            res->e_y_now = e_y;
        }
        if (fabs(e_y) < best_abs) {
            best_abs = fabs(e_y);
            res->best = n;
            res->e_y = e_y;
        }
    }
}

void predict_release_time(const PredictorInput *in, const Plan *plan, const double phi[2][N_PHI],
                          const PredictorStart *start, long k, long k_last, PredictorResult *res) {
    Curve c;
    double g, g_prev = 0.0, g_min = INFINITY;
    int prev_valid = 0;
    long i_min = -1, n_cross = -1;
    const long N = k_last > k ? k_last - k : 0;
    res->best = -1;
    res->delay = 0.0;
    res->e_y = NAN;
    res->e_y_now = NAN;
    res->n_valid = 0;
    res->n_eval = 0;
    if (!in->subsample && !start->flex) {
        paper_scan(in, plan, phi, start, k, k_last, res);
        return;
    }
    curve_init(&c, in, plan, phi, start, k);
    res->ok = c.ok;
    for (long n = 0; n <= N && n_cross < 0; n++) {
        const int valid = scan_candidate(&c, n, &g);
        if (n < PRED_GRID_STORE) {
            c.gg[n] = g;
            c.gg_ok[n] = valid;
        }
        if (!valid) {
            prev_valid = 0;
            continue;
        }
        res->n_valid++;
        if (n == 0) {
            res->e_y_now = g;
        }
        if (fabs(g) < fabs(g_min)) {
            g_min = g;
            i_min = n;
        }
        if (in->subsample && prev_valid && g_prev * g <= 0.0) {
            n_cross = n;
        }
        g_prev = g;
        prev_valid = 1;
    }
    if (i_min >= 0 && in->subsample) {
        choose_continuous(&c, k, N, n_cross, i_min, g_min, res);
    } else if (i_min >= 0) {
        set_instant(in, k, (double)i_min * in->Ts, g_min, res);
    }
    res->n_eval = c.n_eval;
}

int predict_target_error(const PredictorInput *in, const Plan *plan, const double phi[2][N_PHI],
                         const PredictorStart *start, long k, double delay, double *e_y) {
    Curve c;
    curve_init(&c, in, plan, phi, start, k);
    if (!(delay >= 0.0)) {
        return 0;
    }
    return curve_eval(&c, delay, e_y);
}

void predict_release(const PredictorInput *in, const Plan *plan, const double phi[2][N_PHI],
                     const double q[2], const double q_dot[2], long k, long k_last,
                     PredictorResult *res) {
    PredictorInput paper = *in;
    PredictorStart st;
    paper.subsample = 0;
    st.q[0] = q[0];
    st.q[1] = q[1];
    st.q_dot[0] = q_dot[0];
    st.q_dot[1] = q_dot[1];
    st.flex = NULL;
    predict_release_time(&paper, plan, phi, &st, k, k_last, res);
}
