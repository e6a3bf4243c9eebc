/* ThrowController model: instance struct, get/set by value reference, initialisation, sampling.
   Independent of the FMI version; fmi2Functions.c (and later fmi3Functions.c) are thin shells over it. */
#ifndef THROW_MODEL_H
#define THROW_MODEL_H

#include <stddef.h>

#include "control.h"
#include "planner.h"
#include "predictor.h"

/* Same numeric values as fmi2Status and fmi3Status. */
typedef enum { StatusOK = 0, StatusWarning = 1, StatusDiscard = 2, StatusError = 3, StatusFatal = 4 } Status;

/* Instance states as bits, so each API function can check an allowed-state mask. */
typedef enum {
    StartAndEnd        = 1 << 0,
    Instantiated       = 1 << 1,
    InitializationMode = 1 << 2,
    StepComplete       = 1 << 3,
    StepFailed         = 1 << 4,
    Terminated         = 1 << 5,
    ErrorState         = 1 << 6
} ModelState;

typedef enum { LOG_EVENTS = 0, LOG_WARNING, LOG_ERROR, LOG_ALL, LOG_N_CATEGORIES } LogCategory;
extern const char *const log_category_names[LOG_N_CATEGORIES];

typedef void (*LogMessageFn)(void *shell, Status status, const char *category, const char *message);

/* Everything that makes up the FMU state: plain data, no pointers, copied for get/set/serialize FMUstate. */
typedef struct {
    /* parameters */
    int mode, n_est_stop, n_mod_before, n_mod_after;
    double Ts, l1, l2, g, x_e, y_e, t_t, t_c, T_dec, theta0[2], x_r, y_r;
    double release_latency;       /* s, the object leaves this long after the release sample (predictor) */
    double phi0[2][N_PHI];
    ControlGains gains;
    /* inputs: theta1_m, theta2_m, omega1_m, omega2_m */
    double q_m[2], omega_m[2];
    /* plan (calculated parameters) */
    Plan plan;
    int plan_ok, k_r;
    double tau_plan_max[2];
    /* run state */
    ModelState state;
    double startTime;
    long n;                       /* samples done; FMU time = startTime + n * Ts */
    double phi[2][N_PHI];
    int released, sat_warned, window_logged, predictor_warned, nonfinite_warned;
    long k_release;
    double t_release, t_R, e_y_pred;
    int sat_count;
    /* outputs of the last sample */
    double qd[2], qd_dot[2], qd_ddot[2];
    ControlOutput ctl;
    int stage, saturated, estimating;
} ModelData;

typedef struct {
    char *instanceName;
    LogMessageFn logMessage;
    void *shell;                  /* the shell's callbacks, passed back to logMessage */
    int logCategories[LOG_N_CATEGORIES];
    ModelData d;
} ModelInstance;

void model_set_defaults(ModelData *d);
void model_log(ModelInstance *comp, Status status, LogCategory category, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;
/* The message of a non-OK status that an API function returns: logged even when its category is off. */
void model_log_returned(ModelInstance *comp, Status status, LogCategory category, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;

/* Validate parameters, plan the trajectory, compute the preview outputs of sample 0. */
Status model_exit_initialization(ModelInstance *comp);
/* Check the communication point and step size, then perform h / Ts samples. */
Status model_do_step(ModelInstance *comp, double currentCommunicationPoint, double h);
/* One control sample k (plan time k * Ts); preview: no estimate update, no release, no counting. */
void model_sample(ModelInstance *comp, long k, int preview);
double model_time(const ModelData *d);


/* FMU state (shared by the FMI 2 and FMI 3 shells): a tagged copy of ModelData; callbacks, names
   and logging flags stay with the instance. `fn` names the calling API function in messages.
   Serialized, a state is the same bytes, so it can be restored in another instance of this build. */
size_t model_state_size(void);
Status model_state_get(ModelInstance *comp, void **state, const char *fn);
Status model_state_set(ModelInstance *comp, const void *state, const char *fn);
void model_state_free(void **state);
Status model_state_serialize(ModelInstance *comp, const void *state, unsigned char *buf, size_t size, const char *fn);
Status model_state_deserialize(ModelInstance *comp, const unsigned char *buf, size_t size, void **state, const char *fn);

#endif
