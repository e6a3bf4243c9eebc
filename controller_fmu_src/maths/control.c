#include "control.h"


#include "finite.h"
#include "libm.h"

double sgn(double x) {
    return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0);
}

void regressors(const double q[2], const double q_dot[2], const double qr_ddot[2],
                double zeta[2][N_PHI]) {
    const double s = lm_sin(q[1] - q[0]);
    const double c = lm_cos(q[1] - q[0]);
    const double rel = q_dot[1] - q_dot[0];
    zeta[0][0] = c * qr_ddot[1] - s * q_dot[1] * q_dot[1];
    zeta[0][1] = qr_ddot[0];
    zeta[0][2] = lm_cos(q[0]);
    zeta[0][3] = q_dot[0];
    zeta[0][4] = sgn(q_dot[0]);
    zeta[1][0] = c * qr_ddot[0] + s * q_dot[0] * q_dot[0];
    zeta[1][1] = qr_ddot[1];
    zeta[1][2] = lm_cos(q[1]);
    zeta[1][3] = rel;
    zeta[1][4] = sgn(rel);
}

static double dot5(const double a[N_PHI], const double b[N_PHI]) {
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] + a[4] * b[4];
}

static void errors(const ControlGains *g, const double qd[2], const double qd_dot[2],
                   const double q[2], const double q_dot[2], ControlOutput *out) {
    for (int j = 0; j < 2; j++) {
        out->e[j] = qd[j] - q[j];
        out->e_dot[j] = qd_dot[j] - q_dot[j];
        out->tau_f[j] = g->KD[j] * (out->e_dot[j] + g->Lambda[j] * out->e[j]);
    }
}

/* Joint j's output: the demand clipped to +-tau_max; a NaN demand gives 0 (never output NaN). */
static void saturate_joint(ControlOutput *out, int j, double m) {
    const double t = out->tau_unsat[j];
    if (num_is_nan(t)) {
        out->tau[j] = 0.0;
        out->saturated |= 1 << j;
        out->nonfinite |= 1 << j;
    } else if (t > m) {
        out->tau[j] = m;
        out->saturated |= 1 << j;
    } else if (t < -m) {
        out->tau[j] = -m;
        out->saturated |= 1 << j;
    } else {
        out->tau[j] = t;
    }
}

static void saturate(const ControlGains *g, ControlOutput *out) {
    out->saturated = 0;
    out->nonfinite = 0;
    for (int j = 0; j < 2; j++)
        saturate_joint(out, j, g->tau_max[j]);
}

/* Eq. 14 from phi(k-1) (the penalty too) into next; 0 if an estimate would not be finite. */
static int paper_step(const ControlGains *g, double zeta[2][N_PHI], const ControlOutput *out,
                      double phi[2][N_PHI], double next[2][N_PHI]) {
    const double diff = phi[0][0] - phi[1][0]; /* from phi(k-1) */
    int finite = 1;
    for (int j = 0; j < 2; j++) {
        for (int i = 0; i < N_PHI; i++)
            next[j][i] = phi[j][i] + 2.0 * g->gamma[j][i] * zeta[j][i] * out->tau_f[j];
    }
    next[0][0] -= g->gamma[0][0] * g->lambda_pen[0] * diff / 2.0;
    next[1][0] += g->gamma[1][0] * g->lambda_pen[1] * diff / 2.0;
    for (int j = 0; j < 2; j++) {
        for (int i = 0; i < N_PHI; i++)
            finite &= num_is_finite(next[j][i]) != 0;
    }
    return finite;
}

void control_adaptive(const ControlGains *g, const double qd[2], const double qd_dot[2],
                      const double qd_ddot[2], const double q[2], const double q_dot[2],
                      double phi[2][N_PHI], int estimate, ControlOutput *out) {
    double qr_ddot[2];
    double zeta[2][N_PHI];
    double next[2][N_PHI];
    errors(g, qd, qd_dot, q, q_dot, out);
    for (int j = 0; j < 2; j++)
        qr_ddot[j] = qd_ddot[j] + g->Lambda[j] * out->e_dot[j];
    regressors(q, q_dot, qr_ddot, zeta);
    out->update_rejected = 0;
    out->update_skipped = 0;
    out->projected = 0;
    if (estimate) {
        if (paper_step(g, zeta, out, phi, next)) {
            for (int j = 0; j < 2; j++) {
                for (int i = 0; i < N_PHI; i++)
                    phi[j][i] = next[j][i];
            }
        } else {
            out->update_rejected = 1; /* absurd (finite) inputs: an overflow must not poison phi */
        }
    }
    for (int j = 0; j < 2; j++)
        out->tau_unsat[j] = dot5(zeta[j], phi[j]) + out->tau_f[j];
    saturate(g, out);
}

/* ---- robust modifications (docs/design.md section 7) ---------------------------------------- */

enum { I_M12 = 0, I_MJJ = 1, I_MG = 2, I_D = 3, I_F = 4 };

void adapt_config_off(AdaptConfig *a) {
    for (int j = 0; j < 2; j++) {
        for (int i = 0; i < N_PHI; i++) {
            a->lo[j][i] = -HUGE_VAL;
            a->hi[j][i] = HUGE_VAL;
            a->phi_nom[j][i] = 0.0;
        }
    }
    a->desired_regressor = 0;
    a->projection = 0;
    a->m_margin = 0.0;
    a->skip_saturated = 0;
    a->nu = 0.0;
    a->dead_zone = 0.0;
    a->s_alpha = 1.0;
    a->leakage = 0.0;
    a->rate_alpha = 1.0;
    a->rate_blend = 0.0;
}

static int same_matrix(const double a[2][N_PHI], const double b[2][N_PHI]) {
    for (int j = 0; j < 2; j++) {
        for (int i = 0; i < N_PHI; i++) {
            if (a[j][i] != b[j][i])
                return 0;
        }
    }
    return 1;
}

int adapt_config_equal(const AdaptConfig *a, const AdaptConfig *b) {
    int same = a->desired_regressor == b->desired_regressor && a->projection == b->projection;
    same = same && a->m_margin == b->m_margin && a->skip_saturated == b->skip_saturated;
    same = same && a->nu == b->nu && a->dead_zone == b->dead_zone && a->s_alpha == b->s_alpha;
    same = same && a->leakage == b->leakage && a->rate_alpha == b->rate_alpha;
    same = same && a->rate_blend == b->rate_blend;
    same = same && same_matrix(a->lo, b->lo) && same_matrix(a->hi, b->hi);
    return same && same_matrix(a->phi_nom, b->phi_nom);
}

void adapt_default_bounds(AdaptConfig *a, const double phi_nom[2][N_PHI], double lo_rel,
                          double hi_rel) {
    for (int j = 0; j < 2; j++) {
        for (int i = 0; i < N_PHI; i++) {
            const int friction = i == I_D || i == I_F;
            a->lo[j][i] = friction ? 0.0 : lo_rel * phi_nom[j][i];
            a->hi[j][i] = hi_rel * phi_nom[j][i];
        }
    }
}

void adapt_resolve_nominal(const double nom_param[2][N_PHI], const double phi0[2][N_PHI],
                           double nom[2][N_PHI]) {
    for (int j = 0; j < 2; j++) {
        for (int i = 0; i < N_PHI; i++) {
            nom[j][i] = nom_param[j][i] != 0.0 ? nom_param[j][i] : phi0[j][i];
        }
    }
}

int adapt_check_nominal(const double nom[2][N_PHI]) {
    for (int j = 0; j < 2; j++) {
        for (int i = 0; i < N_PHI; i++) {
            const int friction = i == I_D || i == I_F;
            const double v = nom[j][i];
            if (!(friction ? v >= 0.0 : v > 0.0))
                return j * N_PHI + i;
        }
    }
    const double m12 = 0.5 * (nom[0][I_M12] + nom[1][I_M12]);
    if (!(nom[0][I_MJJ] * nom[1][I_MJJ] > m12 * m12))
        return 2 * N_PHI;
    return -1;
}

double lowpass_coefficient(double time_constant, double Ts) {
    return time_constant > 0.0 ? -lm_expm1(-Ts / time_constant) : 1.0;
}

/* Largest |M12| that keeps the estimated inertia matrix positive definite with the margin. */
static double m12_limit(const AdaptConfig *a, double m11, double m22) {
    const double det = m11 * m22;
    return det > 0.0 ? lm_sqrt((1.0 - a->m_margin) * det) : 0.0;
}

int adapt_project(const AdaptConfig *a, double phi[2][N_PHI]) {
    int moved = 0;
    for (int j = 0; j < 2; j++) {
        for (int i = 0; i < N_PHI; i++) {
            const double v = lm_fmin(lm_fmax(phi[j][i], a->lo[j][i]), a->hi[j][i]);
            moved |= v != phi[j][i];
            phi[j][i] = v;
        }
    }
    const double lim = m12_limit(a, phi[0][I_MJJ], phi[1][I_MJJ]);
    for (int j = 0; j < 2; j++) {
        const double v = lm_fmin(lm_fmax(phi[j][I_M12], -lim), lim);
        moved |= v != phi[j][I_M12];
        phi[j][I_M12] = v;
    }
    return moved;
}

int adapt_admissible(const AdaptConfig *a, const double phi[2][N_PHI]) {
    double copy[2][N_PHI];
    for (int j = 0; j < 2; j++) {
        for (int i = 0; i < N_PHI; i++)
            copy[j][i] = phi[j][i];
    }
    return !adapt_project(a, copy);
}

/* Advances the filter of s by one sample (a coefficient of 1 passes the input). */
/* One step of a first-order low-pass (alpha = 1: the input itself). An absurd input whose step
   overflows is not taken: the filter keeps its value, so its state stays finite. */
static double lowpass_step(double y, double x, double alpha) {
    const double next = alpha >= 1.0 ? x : y + alpha * (x - y);
    return num_is_finite(next) ? next : y;
}

static void filter_s(const ControlGains *g, const AdaptConfig *a, AdaptState *st,
                     const ControlOutput *out) {
    for (int j = 0; j < 2; j++) {
        const double s = out->e_dot[j] + g->Lambda[j] * out->e[j];
        st->s_f[j] = lowpass_step(st->s_f[j], s, a->s_alpha);
    }
}

/* Kalata's closed form of the steady-state alpha-beta gains for the tracking index
   L = accel_sd Ts^2 / angle_sd (piecewise-constant white acceleration). */
int rate_filter_gains(double angle_sd, double accel_sd, double Ts, RateFilterGains *g) {
    g->alpha = 0.0;
    g->beta = 0.0;
    if (!(angle_sd > 0.0) || !(accel_sd > 0.0) || !(Ts > 0.0))
        return 0;
    /* in the forms without cancellation: alpha = ((L + 4) r - L^2 - 8 L) / 8, beta = (L^2 + 4 L
       - L r) / 4, r = sqrt(L^2 + 8 L) */
    const double L = accel_sd * Ts * Ts / angle_sd;
    const double r = lm_sqrt(L * L + 8.0 * L);
    const double alpha = 2.0 * (L * L + 8.0 * L) / ((L + 4.0) * r + L * L + 8.0 * L);
    const double beta = 4.0 * L / (L + 4.0 + r);
    if (!num_is_finite(alpha) || !num_is_finite(beta) || !(alpha > 0.0) || !(alpha <= 1.0) ||
        !(beta > 0.0) || !(beta < 2.0))
        return 0;
    g->alpha = alpha;
    g->beta = beta;
    return 1;
}

void rate_filter_step(const RateFilterGains *g, double Ts, RateFilter *f, const double y[2],
                      const double w0[2], double w_out[2]) {
    if (!f->started) {
        for (int j = 0; j < 2; j++) {
            f->q[j] = y[j];
            f->w[j] = num_is_finite(w0[j]) ? w0[j] : 0.0;
            w_out[j] = f->w[j];
        }
        f->started = 1;
        f->settled = 0;
        return;
    }
    int same = 1;
    for (int j = 0; j < 2; j++) {
        const double q = f->q[j] + Ts * f->w[j] + 0.5 * Ts * Ts * f->a[j];
        const double w = f->w[j] + Ts * f->a[j];
        const double nu = y[j] - q;
        double qn = q + g->alpha * nu;
        double wn = w + g->beta / Ts * nu;
        if (!num_is_finite(qn) || !num_is_finite(wn)) { /* absurd angles: start again from them */
            qn = num_is_finite(y[j]) ? y[j] : 0.0;
            wn = 0.0;
        }
        same = same && qn == f->q[j] && wn == f->w[j];
        f->q[j] = qn;
        f->w[j] = wn;
        w_out[j] = wn;
    }
    f->settled = same;
}

void adapt_filter_rates(const AdaptConfig *a, AdaptState *st, const double omega[2],
                        double omega_use[2]) {
    for (int j = 0; j < 2; j++) {
        if (a->rate_alpha >= 1.0) {
            omega_use[j] = omega[j]; /* the measured rates, bit for bit */
            continue;
        }
        st->omega_f[j] = lowpass_step(st->omega_f[j], omega[j], a->rate_alpha);
        omega_use[j] = st->omega_f[j];
    }
}

/* The torque error that drives the update of joint j: tau_f (Eq. 14), or KD_j times the
   low-passed s_j with the dead zone taken off (0 inside, continuous at its edges). */
static double update_signal(const ControlGains *g, const AdaptConfig *a, const AdaptState *st,
                            const ControlOutput *out, int j) {
    if (a->s_alpha >= 1.0 && a->dead_zone <= 0.0)
        return out->tau_f[j];
    const double s = st->s_f[j];
    const double d = a->dead_zone;
    return g->KD[j] * (s - lm_fmin(lm_fmax(s, -d), d));
}

/* The estimates of sample k from phi(k-1): Eq. 14 with dead zone, normalisation and leakage. */
static void robust_step(const ControlGains *g, const AdaptConfig *a, const AdaptState *st,
                        const ControlOutput *out, double zeta[2][N_PHI], double phi[2][N_PHI],
                        double next[2][N_PHI]) {
    const double diff = phi[0][I_M12] - phi[1][I_M12];
    for (int j = 0; j < 2; j++) {
        const double tau_u = update_signal(g, a, st, out, j);
        double gain = 0.0;
        for (int i = 0; i < N_PHI; i++)
            gain += g->gamma[j][i] * zeta[j][i] * zeta[j][i];
        const double norm = 1.0 + a->nu * 2.0 * gain;
        for (int i = 0; i < N_PHI; i++) {
            const double step = 2.0 * g->gamma[j][i] * zeta[j][i] * tau_u / norm;
            next[j][i] = phi[j][i] + step - a->leakage * (phi[j][i] - a->phi_nom[j][i]);
        }
    }
    next[0][I_M12] -= g->gamma[0][I_M12] * g->lambda_pen[0] * diff / 2.0;
    next[1][I_M12] += g->gamma[1][I_M12] * g->lambda_pen[1] * diff / 2.0;
}

static int all_finite(double phi[2][N_PHI]) {
    int finite = 1;
    for (int j = 0; j < 2; j++) {
        for (int i = 0; i < N_PHI; i++)
            finite &= num_is_finite(phi[j][i]) != 0;
    }
    return finite;
}

static void torque(const ControlGains *g, double zeta[2][N_PHI], double phi[2][N_PHI],
                   ControlOutput *out) {
    for (int j = 0; j < 2; j++)
        out->tau_unsat[j] = dot5(zeta[j], phi[j]) + out->tau_f[j];
    saturate(g, out);
}

/* zeta on the reference (qd, qd', qd'') or, as Eq. 11-13, on q, q', qr'' = qd'' + Lambda e'. */
static void robust_regressors(const AdaptConfig *a, const ControlGains *g,
                              const ControlOutput *out, const double qd[2],
                              const double qd_dot[2], const double qd_ddot[2],
                              const double q[2], const double q_dot[2], double zeta[2][N_PHI]) {
    double qr_ddot[2];
    if (a->desired_regressor) {
        regressors(qd, qd_dot, qd_ddot, zeta);
        return;
    }
    for (int j = 0; j < 2; j++)
        qr_ddot[j] = qd_ddot[j] + g->Lambda[j] * out->e_dot[j];
    regressors(q, q_dot, qr_ddot, zeta);
}

/* The rates the robust law uses: (1 - b) q_dot + b q_dot(k-1); q_dot itself, bit for bit, for
   b = 0 and in the first sample of the throw. A blend that is not finite (absurd inputs) falls
   back to q_dot, whose own non-finiteness the law handles. */
static void blend_rates(const AdaptConfig *a, AdaptState *st, const double q_dot[2], double w[2]) {
    int same = st->have_prev;
    for (int j = 0; j < 2; j++) {
        const double b = a->rate_blend;
        const double mixed = (1.0 - b) * q_dot[j] + b * st->omega_prev[j];
        w[j] = (b > 0.0 && st->have_prev && num_is_finite(mixed)) ? mixed : q_dot[j];
        same = same && st->omega_prev[j] == q_dot[j];
        st->omega_prev[j] = num_is_finite(q_dot[j]) ? q_dot[j] : st->omega_prev[j];
    }
    st->have_prev = 1;
    st->rates_settled = same;
}

void control_adaptive_robust(const ControlGains *g, const AdaptConfig *a, AdaptState *st,
                             const double qd[2], const double qd_dot[2], const double qd_ddot[2],
                             const double q[2], const double q_dot[2], double phi[2][N_PHI],
                             int estimate, ControlOutput *out) {
    double zeta[2][N_PHI];
    double next[2][N_PHI];
    double w[2];
    blend_rates(a, st, q_dot, w);
    errors(g, qd, qd_dot, q, w, out);
    filter_s(g, a, st, out);
    robust_regressors(a, g, out, qd, qd_dot, qd_ddot, q, w, zeta);
    out->update_rejected = 0;
    out->update_skipped = 0;
    out->projected = 0;
    if (!estimate) {
        torque(g, zeta, phi, out);
        return;
    }
    robust_step(g, a, st, out, zeta, phi, next);
    if (!num_is_finite(out->tau_f[0]) || !num_is_finite(out->tau_f[1]) || !all_finite(next)) {
        out->update_rejected = 1; /* absurd (finite) inputs: an overflow must not poison phi */
        torque(g, zeta, phi, out);
        return;
    }
    if (a->projection)
        out->projected = adapt_project(a, next);
    torque(g, zeta, next, out);
    if (a->skip_saturated && out->saturated) {
        out->update_skipped = 1;
        out->projected = 0;
        torque(g, zeta, phi, out);
        return;
    }
    for (int j = 0; j < 2; j++) {
        for (int i = 0; i < N_PHI; i++)
            phi[j][i] = next[j][i];
    }
}

void inverse_dynamics(const double q[2], const double q_dot[2], const double q_ddot[2],
                      const double phi[][N_PHI], double tau[2]) {
    double zeta[2][N_PHI];
    regressors(q, q_dot, q_ddot, zeta);
    for (int j = 0; j < 2; j++)
        tau[j] = dot5(zeta[j], phi[j]);
}

void control_nominal(const ControlGains *g, const double qd[2], const double qd_dot[2],
                     const double qd_ddot[2], const double q[2], const double q_dot[2],
                     const double phi_nom[2][N_PHI], ControlOutput *out) {
    double tau_id[2];
    errors(g, qd, qd_dot, q, q_dot, out);
    inverse_dynamics(qd, qd_dot, qd_ddot, phi_nom, tau_id);
    for (int j = 0; j < 2; j++)
        out->tau_unsat[j] = tau_id[j] + out->tau_f[j];
    saturate(g, out);
}

double penalty_factor(const ControlGains *g) {
    return (g->gamma[0][0] * g->lambda_pen[0] + g->gamma[1][0] * g->lambda_pen[1]) / 2.0;
}
