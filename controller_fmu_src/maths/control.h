/* Controller maths (paper Sec. 2, Eq. 3, 5, 10-14; docs/design.md sections 3 and 6). Plain C on
   plain structs. */
#ifndef THROW_CONTROL_H
#define THROW_CONTROL_H

#define N_PHI 5 /* per joint: [M12, Mjj, Mgj, Dj, Fj] */

typedef struct {
    double Lambda[2], KD[2];
    double gamma[2][N_PHI];
    double lambda_pen[2];
    double tau_max[2];
} ControlGains;

typedef struct {
    double e[2], e_dot[2];
    double tau_f[2];
    double tau_unsat[2], tau[2];
    int saturated;         /* bit j: joint j saturated (a NaN demand counts, its output is 0) */
    int nonfinite;         /* bit j: joint j's torque demand was NaN (absurd inputs); output 0 */
    int update_rejected;   /* the update would have made an estimate non-finite: kept phi(k-1) */
    int update_skipped;    /* robust law: the torque saturated, so the update was discarded */
    int projected;         /* robust law: the projection moved at least one estimate */
} ControlOutput;

/* Robust modifications of the adaptive law (docs/design.md section 7). Each has an "off" value
   (adapt_config_off); with all of them off, control_adaptive_robust is control_adaptive. */
typedef struct {
    int desired_regressor;     /* 1: zeta from the reference (qd, qd', qd''), not the measured */
    int projection;            /* 1: every estimate kept in [lo, hi], and M positive definite */
    double lo[2][N_PHI];       /* bounds of the estimates (adapt_default_bounds gives defaults) */
    double hi[2][N_PHI];
    double m_margin;           /* projection keeps phi_j,M12^2 <= (1 - m_margin) M11 M22; [0, 1) */
    int skip_saturated;        /* 1: a sample whose torque saturates keeps phi(k-1) */
    double nu;                 /* normalised step: divided by 1 + nu * 2 zeta_j' Gamma_j zeta_j */
    double dead_zone;          /* rad/s: s_j = e_j' + Lambda_j e_j shrunk by this in the update */
    double s_alpha;            /* low-pass of s in the update: coefficient in (0, 1], 1 = off */
    double leakage;            /* per sample: phi -= leakage (phi - phi_nom); [0, 1) */
    double phi_nom[2][N_PHI];  /* the nominal estimates: target of the leakage */
    double rate_alpha;         /* low-pass of the measured rates for the predictor; 1 = off */
    double rate_blend;         /* feedback rates (1 - b) w_k + b w_k-1; [0, 0.5], 0 = off */
} AdaptConfig;

/* State of the robust law kept from sample to sample (zero at the start of a throw). */
typedef struct {
    double s_f[2];             /* low-passed s for the update (equals s when s_alpha = 1) */
    double omega_f[2];         /* low-passed measured rates for the predictor */
    double omega_prev[2];      /* the rates the law was given in the previous sample */
    int have_prev;             /* 0 before the first sample of the throw */
    int rates_settled;         /* 1: this sample's rates equal the previous ones (so the next
                                  sample with the same rates sees the same blend) */
} AdaptState;

/* The rates estimated from the encoder angles (rate_estimate, docs/design.md section 6.7): per
   joint a steady-state Kalman filter (alpha-beta) on angle and rate, driven by the reference
   acceleration, white acceleration noise about it, the angle measured. */
typedef struct {
    double alpha, beta;        /* the steady-state gains (beta / Ts on the rate) */
} RateFilterGains;

typedef struct {
    double q[2], w[2];         /* the estimated angles and rates */
    double a[2];               /* the reference acceleration of the previous sample */
    int started;               /* 0 before the first sample of the throw */
    int settled;               /* 1: the last step left q and w unchanged */
} RateFilter;

/* The gains for an angle noise angle_sd (rad) and an acceleration noise accel_sd (rad/s^2, held
   over a sample) at the sample time Ts: 0 when they are not positive and finite. */
int rate_filter_gains(double angle_sd, double accel_sd, double Ts, RateFilterGains *g);
/* One sample: the encoder angles y (and, in the first sample, the measured rates w0 to start
   from) in, the estimated rates out. */
void rate_filter_step(const RateFilterGains *g, double Ts, RateFilter *f, const double y[2],
                      const double w0[2], double w_out[2]);

double sgn(double x); /* sgn(0) = 0 */

/* Per-joint regressors zeta_j(q, q', qr'') of Eq. 10 (docs/paper.md section 2). */
void regressors(const double q[2], const double q_dot[2], const double qr_ddot[2],
                double zeta[2][N_PHI]);

/* One sample of the proposed controller (Eq. 11-14). phi is updated in place when `estimate` is
   nonzero (penalty gradient from the previous estimates), then tau = zeta . phi + tau_f,
   saturated. An update that would make any estimate non-finite is not applied
   (out->update_rejected). */
void control_adaptive(const ControlGains *gains, const double qd[2], const double qd_dot[2],
                      const double qd_ddot[2], const double q[2], const double q_dot[2],
                      double phi[2][N_PHI], int estimate, ControlOutput *out);

/* All modifications off: the paper's law (Eq. 14), which control_adaptive computes. */
void adapt_config_off(AdaptConfig *a);

/* 1 if a and b are the same settings, field by field (not their padding). */
int adapt_config_equal(const AdaptConfig *a, const AdaptConfig *b);

/* Coefficient of a first-order low-pass of that time constant sampled at Ts: 1 - exp(-Ts / T);
   1 (no filtering) for T = 0. */
double lowpass_coefficient(double time_constant, double Ts);

/* The nominal estimates: each entry of nom_param, or the initial estimate phi0 where it is 0. */
void adapt_resolve_nominal(const double nom_param[2][N_PHI], const double phi0[2][N_PHI],
                           double nom[2][N_PHI]);

/* -1 if nom can anchor the bounds: inertias and gravity terms > 0, friction >= 0, and the inertia
   matrix from it positive definite; else j * N_PHI + i of the first bad entry, or 2 * N_PHI when
   only M11 M22 > M12^2 fails (M12 the mean of the two M12 entries). */
int adapt_check_nominal(const double nom[2][N_PHI]);

/* Default bounds from the nominal estimates: inertias and gravity terms in [lo_rel, hi_rel] times
   their nominal value, friction coefficients in [0, hi_rel] times theirs. */
void adapt_default_bounds(AdaptConfig *a, const double phi_nom[2][N_PHI], double lo_rel,
                          double hi_rel);

/* Moves phi onto the admissible set of a: the box [lo, hi], then each M12 estimate into
   |M12| <= sqrt((1 - m_margin) M11 M22). Returns 1 if any estimate moved. */
int adapt_project(const AdaptConfig *a, double phi[2][N_PHI]);

/* 1 if phi is inside the admissible set (the projection would not move it). */
int adapt_admissible(const AdaptConfig *a, const double phi[2][N_PHI]);

/* One sample of the proposed controller with the robust modifications of a (docs/design.md
   section 3): regressor on the reference or the measurement, a low-passed s with a dead zone as
   the update's error, a normalised step, leakage, projection; the update is discarded when the
   torque saturates (out->update_skipped) or an estimate would become non-finite
   (out->update_rejected). The law sees the rates (1 - b) q_dot + b q_dot(k-1), b =
   a->rate_blend (q_dot itself in the first sample and for b = 0). st carries the filter of s and
   the previous rates from sample to sample. */
void control_adaptive_robust(const ControlGains *gains, const AdaptConfig *a, AdaptState *st,
                             const double qd[2], const double qd_dot[2], const double qd_ddot[2],
                             const double q[2], const double q_dot[2], double phi[2][N_PHI],
                             int estimate, ControlOutput *out);

/* Advances the rate filter of the predictor by one sample and gives the rates it should use:
   the measured ones when a->rate_alpha = 1. */
void adapt_filter_rates(const AdaptConfig *a, AdaptState *st, const double omega[2],
                        double omega_use[2]);

/* Nominal compensator (Eq. 3 + 5): tau = zeta(qd, qd', qd'') . phi_nom + tau_f, saturated. */
void control_nominal(const ControlGains *gains, const double qd[2], const double qd_dot[2],
                     const double qd_ddot[2], const double q[2], const double q_dot[2],
                     const double phi_nom[2][N_PHI], ControlOutput *out);

/* Rigid-model torque Y(q, q', q'') phi (Eq. 2/3), used for the torque check of the plan. */
void inverse_dynamics(const double q[2], const double q_dot[2], const double q_ddot[2],
                      const double phi[][N_PHI], double tau[2]);

/* Penalty stability factor (gamma_11 lambda_1 + gamma_21 lambda_2)/2; the M12 difference is
   scaled by 1 - it per sample. */
double penalty_factor(const ControlGains *gains);

#endif
