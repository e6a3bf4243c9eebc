/* Belt identification in the throw (docs/design.md section 6.6): a bank of belt observers, one
   per candidate belt stiffness on a geometric grid, all fed the same encoders and torques; the
   release prediction uses the candidate whose innovations explain the encoders best so far
   (the softest local minimum of their sum, as cosim calibrate-belt chooses). Plain C on plain
   structs. */
#ifndef THROW_BELT_BANK_H
#define THROW_BELT_BANK_H

#include "observer.h"

#define BANK_MAX 32          /* candidates at most (parameter belt_identify_points) */
#define BANK_SKIP 10         /* samples left out of the sums at the start (observer transient) */
#define BANK_WAIT 20         /* summed samples before the first choice (before: the nearest one
                                to belt_stiffness) */
#define BANK_MIN_RATIO 1.25  /* a local minimum counts within this factor of the smallest one */
#define BANK_HYSTERESIS 0.1  /* the choice moves only to a sum this much below the active one's */
#define BANK_GAIN_STEP 0.02 /* the grid of the link inertias the gains are designed at (2 %) */
#define BANK_MAX_SAMPLES 1000000000 /* the count of corrections stops here (it gates the rest) */

typedef struct {
    int n;                          /* candidates (0: no bank) */
    int active;                     /* the candidate the predictions use */
    int samples;                    /* corrections done (the first BANK_SKIP not summed) */
    double k[BANK_MAX];             /* N m/rad, the candidate belts */
    int ok[BANK_MAX];               /* 0: its model cannot be designed or its state overflowed */
    ObserverGain gain[BANK_MAX];
    double x[BANK_MAX][OBS_NX];
    double sum[BANK_MAX];           /* sum of its normalised innovations squared */
    double nis[BANK_MAX];           /* its normalised innovation squared, this sample */
} BeltBank;

/* The candidates' gains of the last bank started, and what they were designed for (a pure
   function of these: a bank started again with the same nominal model, belt damping, rotor,
   elbow angle, Ts, encoders and grid takes them instead of designing 21 gains again). Kept by an
   instance across its throws (model_set_defaults keeps it). */
typedef struct {
    int valid;                      /* 0: nothing designed yet */
    FlexModel model;                /* the rigid model and belt of the design (k_belt 0) */
    double cos_elbow, Ts, lo, hi;
    int n_meas, n;
    int ok[BANK_MAX];               /* 0: the candidate's gain cannot be designed */
    ObserverGain gain[BANK_MAX];
} BankGainCache;

/* Candidate i of n on the geometric grid from lo to hi: lo (hi/lo)^(i/(n-1)). */
double bank_candidate(double lo, double hi, int n, int i);

/* The candidates bank_candidate(lo, hi, n, i), i = 0..n-1, each an observer of the flexible
   model base with that belt, started from the measurement y and rates, its gain designed with
   the rigid model of gain_model (the nominal model: the same in every throw, so the gains come
   from cache when it holds them for the same design, else they are designed and put there); a
   candidate whose gain cannot be designed or whose belt mode needs more than FLEX_MAX_SUBSTEPS
   (with base or gain_model) is left out (ok = 0). The active one is the valid candidate nearest
   base->k_belt (in log). Returns the number of valid ones. */
int bank_start(BeltBank *b, BankGainCache *cache, const FlexModel *gain_model,
               const FlexModel *base, double cos_elbow, double Ts, int n_meas, double lo,
               double hi, int n, const double y[OBS_MAX_MEAS], const double rates[2]);

/* Every valid candidate takes the measurement y; from the BANK_SKIP-th correction on its
   normalised innovation squared is summed, and once BANK_WAIT samples are summed the active
   candidate moves to the one bank_choose names when that one's sum is below (1 - BANK_HYSTERESIS)
   times the active one's (so that near-equal neighbours do not take turns). A candidate whose
   state or innovation overflows drops out. Returns 0 when no candidate is left. */
int bank_correct(BeltBank *b, const double y[OBS_MAX_MEAS]);

/* The softest valid candidate at an interior local minimum of the sums within BANK_MIN_RATIO of
   the smallest such minimum; the current active one when there is none. */
int bank_choose(const BeltBank *b);

/* Every valid candidate over dt with tau held (the rigid model of base, its own belt); the
   active one writes its dense output to traj. A candidate whose model fails (its belt mode
   beyond FLEX_MAX_SUBSTEPS with the current estimates) drops out; when that is the active one,
   the nearest valid candidate takes over (its dense output written). Returns 0 when none can. */
int bank_propagate(BeltBank *b, const FlexModel *base, const double tau[2], double dt,
                   FlexTrajectory *traj);

#endif
