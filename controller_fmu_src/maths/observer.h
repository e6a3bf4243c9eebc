/* Belt observer (docs/design.md, "Belt-aware prediction"): a small flexible-arm model (link 1,
   link 2 and the rotor of motor 2 behind the timing belt), its propagation over a given time with
   a given torque held, and a steady-state Kalman observer that estimates the link state from the
   motor encoders, the torques and the belt model. Plain C on plain structs. */
#ifndef THROW_OBSERVER_H
#define THROW_OBSERVER_H

#include <stddef.h>

#include "control.h"

#define FLEX_NX 6             /* theta1, theta2, phi_m2 (rad), omega1, omega2, omega_m2 (rad/s) */
#define OBS_NX 8              /* FLEX_NX + bias torques on link 1 and link 2 (N m) */
#define OBS_MAX_MEAS 3        /* theta1_m, phi_m2 (motor encoders) [+ theta2_l, link encoder] */
#define FLEX_MAX_SUBSTEPS 32  /* RK4 substeps per propagation; more means the belt is too stiff */
#define FLEX_STEP_RHO 1.0     /* substep h chosen so that the belt mode's |lambda| h <= this */
#define OBS_MAX_ITER 10000    /* Riccati iterations for the steady-state gain */
#define OBS_INNOVATION_ALPHA 0.1 /* low-pass of obs_innovation: about 10 samples */

enum { FX_TH1 = 0, FX_TH2, FX_PHI, FX_W1, FX_W2, FX_WPHI, FX_F1, FX_F2 };

typedef struct {
    double phi[2][N_PHI];     /* rigid-model parameters (Eq. 1 per joint: M12, Mjj, Mgj, Dj, Fj) */
    double k_belt;            /* N m/rad, belt stiffness between phi_m2 and theta2 */
    double d_belt;            /* N m s/rad, belt damping on the twist rate */
    double J_rotor;           /* kg m^2, rotor of motor 2 (a part of phi[1][1] = M22) */
} FlexModel;

/* Dense output of one propagation: the state and its derivative at n + 1 equidistant nodes. */
typedef struct {
    int n;                    /* substeps (0: no trajectory) */
    double h;                 /* s, substep length */
    double x[FLEX_MAX_SUBSTEPS + 1][FLEX_NX];
    double xdot[FLEX_MAX_SUBSTEPS + 1][FLEX_NX];
} FlexTrajectory;

typedef struct {
    int n_meas;               /* 2: motor encoders; 3: plus the link-2 encoder */
    double K[OBS_NX][OBS_MAX_MEAS];
    int iterations;           /* Riccati iterations used */
    double innov_sd[OBS_MAX_MEAS]; /* rad, the design's standard deviation of each innovation */
} ObserverGain;

/* Time derivative of the flexible state x (OBS_NX values; the bias torques are held) with the
   motor torques tau. Returns 0 when the link mass matrix is not positive definite
   (M11 (M22 - J_rotor) <= (M12 cos)^2, e.g. J_rotor >= M22) or the result is not finite. */
int flex_derivative(const FlexModel *m, const double x[OBS_NX], const double tau[2],
                    double xdot[FLEX_NX]);

/* RK4 substeps for a propagation over dt: ceil(rho dt / FLEX_STEP_RHO), rho the belt mode's
   magnitude in the stiffest configuration. 0 when more than FLEX_MAX_SUBSTEPS are needed or the
   model is not valid. */
int flex_substeps(const FlexModel *m, double dt);

/* Propagate x over dt > 0 with tau held (the bias torques held too), in flex_substeps(m, dt) RK4
   steps; writes the dense output to traj when it is not NULL. Returns 0 (x unchanged) when the
   model is not valid or the state does not stay finite. */
int flex_propagate(const FlexModel *m, double x[OBS_NX], const double tau[2], double dt,
                   FlexTrajectory *traj);

/* The state (FLEX_NX values) at time u after the start of traj, by cubic Hermite interpolation
   between the nodes (u clamped to [0, n h]). */
void flex_trajectory_eval(const FlexTrajectory *traj, double u, double state[FLEX_NX]);

/* Steady-state Kalman gain of the belt observer for sample period Ts, with the model linearised
   at the elbow angle whose cosine is cos_elbow (the belt and the mass matrix; gravity, Coriolis
   and friction left to the bias torques). n_meas = 2 or 3. Returns 0 and writes a sentence into
   msg when the model is not valid or the Riccati iteration does not converge. */
int observer_gain(const FlexModel *m, double cos_elbow, double Ts, int n_meas, ObserverGain *g,
                  char *msg, size_t msg_len);

/* Initial state from the first measurement y = (theta1_m, phi_m2[, theta2_l]) and the motor rates,
   the arm at rest with the belt twisted by the static load of link 2 (bias torques 0). */
void observer_start(const FlexModel *m, int n_meas, const double y[OBS_MAX_MEAS],
                    const double rates[2], double x[OBS_NX]);

/* Measurement update of the prior x with the measurement y (n_meas values). Returns the mean of
   the squared innovations, each divided by its design standard deviation (1 on average when the
   model and its noise are right). */
double observer_correct(const ObserverGain *g, const double y[OBS_MAX_MEAS], double x[OBS_NX]);

#endif
