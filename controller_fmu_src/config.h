/* The model's data (as config.h of the Reference FMUs): ModelData, everything that makes up the
   FMU state, and its limits. Parameters, inputs and outputs are the members that variables.py
   names (its `field` column): a new parameter is a row there and a member here. */
#ifndef THROW_CONFIG_H
#define THROW_CONFIG_H

#include "belt_bank.h"
#include "control.h"
#include "landing.h"
#include "lookahead.h"
#include "observer.h"
#include "planner.h"
#include "predictor.h"
#include "status.h"

/* Plain data, no pointers: copied for get/set/serialize FMU state. */
typedef struct {
    /* parameters */
    int mode, n_est_stop, n_mod_before, n_mod_after;
    double Ts, l1, l2, g, x_e, y_e, t_t, t_c, T_dec, theta0[2], x_r, y_r;
    double release_latency;       /* s, the object leaves this long after the release command */
    int release_subsample;        /* 1: the release command between samples (release_delay) */
    int link_state_source;        /* 0 motor encoders, 1 belt observer, 2 + link encoder */
    int output_delay;             /* samples between an output and its effect: 0 or 1 */
    double belt_stiffness, belt_damping, rotor2_inertia;  /* the observer's belt model */
    int observer_model;           /* ObserverModel: its rigid model (model_observer.h) */
    int release_error_dynamics;   /* 0 Eq. 20; 1 the loop of the law in use (predictor.h) */
    int belt_identify;            /* 1: the bank of belt observers (belt_bank.h) */
    double belt_identify_lo, belt_identify_hi;  /* N m/rad, its candidate range */
    int belt_identify_points;     /* its candidates */
    int release_rule;             /* ReleaseRule: 0 smallest |e_y|, 1 the paper's forward search */
    int release_on_grid;          /* GridMode: 0 as given, 1 move t_c, 2 move t_t */
    double t_r_target;            /* s, release time to land on (0: nearest sample) */
    double phi0[2][N_PHI];
    ControlGains gains;
    /* robust adaptation (docs/design.md section 7); Booleans are 0 or 1 */
    int adapt_robust, adapt_regressor, adapt_projection, adapt_skip_saturated, adapt_init_fallback;
    double adapt_bound_lo, adapt_bound_hi, adapt_M_margin, adapt_nu, adapt_dead_zone;
    double adapt_s_filter, adapt_leakage, release_rate_filter;
    double adapt_rate_blend;      /* weight of omega_k-1 in the robust law's feedback rates */
    int rate_estimate;            /* 1: the law's rates from the encoder angles (rate filter);
                                     2: so once the encoders are found coarse (rate_noise_max) */
    double rate_estimate_angle_sd, rate_estimate_accel_sd;  /* rad, rad/s^2: its noise model */
    double rate_noise_max;        /* rad/s: rate_estimate = 2 switches above this rate_noise */
    int coarse_sensing_0;         /* carried: an earlier throw found the encoders coarse */
    double phi_nom_param[2][N_PHI];   /* 0 entries: the initial estimate phi0 */
    /* inputs: theta1_m, theta2_m, omega1_m, omega2_m */
    double q_m[2], omega_m[2];
    double theta2_l;              /* input: link-side encoder of link 2 (link_state_source 2) */
    /* plan (calculated parameters) */
    Plan plan;
    int plan_ok, k_r;
    double t_t_plan, t_c_plan;    /* the t_t and t_c the plan used */
    double tau_plan_max[2];
    AdaptConfig adapt;            /* the robust law's settings (all off without adapt_robust) */
    double phi_start[2][N_PHI];   /* the estimates the throw starts from (phi0, or see below) */
    int init_estimates;           /* 0 phi0 as given, 1 phi0 projected, 2 the nominal estimates */
    /* run state */
    ModelState state;
    double startTime;
    double time;                  /* communication time: the end of the last doStep */
    long long n;                  /* samples done: the next one is at startTime + n * Ts */
    double phi[2][N_PHI];
    AdaptState adapt_state;       /* the robust law's filters */
    RateFilterGains rate_gains;   /* rate_estimate: the filter's gains (exitInitializationMode) */
    RateFilter rate_f;            /* rate_estimate: the filter's state */
    double omega_law[2];          /* the rates the law uses: omega_m or the filter's */
    double rate_noise_sum[2];     /* sum over the throw's samples of (omega_m - filter rate)^2 */
    int rate_noise_n;             /* samples in it (before the release) */
    double rate_noise;            /* output: rms of omega_m - filter rate, the larger joint */
    int coarse_sensing;           /* 1: rate_estimate = 2 found the encoders coarse this throw */
    int coarse_next;              /* output coarse_sensing: this throw's finding (carry it) */
    int adapt_skipped;            /* samples whose update was discarded (torque saturated) */
    int released, sat_warned, window_logged, predictor_warned, nonfinite_warned;
    long long k_release;
    double t_release, t_R, e_y_pred;
    double release_prev_abs;      /* release_rule 1: the previous sample's |e_y| (-1: none) */
    int sat_count;
    /* landing feedback and trust (model_landing.h, docs/design.md section 10) */
    LandingConfig landing;        /* parameters landing_* */
    double trust_innovation_max, trust_settle_tol;
    double landing_z;             /* input target_error: this throw's measured y_e - y_hit */
    int landing_hit;              /* input hit: target_error is valid */
    LandingBelief landing_next;   /* outputs landing_bias, _sd, _scatter, _contradicted */
    double landing_residual;      /* output: measured minus predicted */
    int landing_updated;          /* output: this throw's landing was taken */
    int landing_pred_valid;       /* the release had a valid prediction */
    double trust_settle;          /* how far the estimates moved in this throw (relative) */
    double e_y_pred_sd;           /* output: how far to trust e_y_pred */
    int trust_flags;              /* output: TrustFlag bits */
    /* outputs of the last sample */
    double qd[2], qd_dot[2], qd_ddot[2];
    ControlOutput ctl;
    int stage, saturated, estimating;
    double release_delay;         /* s after t_release: the release command */
    double q_obs[2], omega_obs[2];  /* the link state the predictions use */
    /* belt observer (link_state_source >= 1): state, gain, this sample's propagation */
    double obs_x[OBS_NX];
    ObserverGain obs_gain;
    FlexTrajectory obs_traj;
    int obs_on, obs_warned;
    /* output_delay = 1: the prediction of the next sample (its own observer, the torque in
       flight); obs_gain is its gain, computed also when link_state_source = 0 */
    Lookahead ahead;
    ObserverGain ahead_gain;
    double obs_phi[2][N_PHI];     /* its rigid model at the start (model_observer.c) */
    int obs_fallback;             /* 1: the start estimates could not carry it: nominal */
    double obs_nis;               /* its normalised innovation squared, low-passed */
    double obs_innovation;        /* output: sqrt(obs_nis), the innovations' rms per design sd */
    BeltBank bank;                /* belt_identify: the candidates; obs_x is its active one's */
    int bank_on;
    double belt_identified;       /* output: the belt of the observer the predictions use */
    BankGainCache bank_cache;     /* the candidates' gains, designed once (kept across resets) */
} ModelData;

/* The FMU's sample counter stays below this (startTime + n Ts keeps its precision). */
#define MODEL_MAX_SAMPLES (1LL << 52)

#endif
