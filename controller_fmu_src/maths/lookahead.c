#include "lookahead.h"

#include <math.h>
#include <string.h>

#include "finite.h"

void lookahead_start(Lookahead *s, const double tau_preview[2]) {
    memset(s, 0, sizeof *s);
    s->tau_flight[0] = tau_preview[0];
    s->tau_flight[1] = tau_preview[1];
}

static int finite_state(const double x[OBS_NX]) {
    for (int i = 0; i < OBS_NX; i++) {
        if (!num_is_finite(x[i]))
            return 0;
    }
    return 1;
}

static void fail_to_measurement(Lookahead *s, const double y[OBS_MAX_MEAS],
                                const double omega_m[2], double q_next[2], double omega_next[2]) {
    memset(s->x, 0, sizeof s->x);       /* unused until the restart; an FMU state stays finite */
    memset(s->pred, 0, sizeof s->pred);
    s->started = 0;
    q_next[0] = y[0];
    q_next[1] = y[1];
    omega_next[0] = omega_m[0];
    omega_next[1] = omega_m[1];
}

int lookahead_predict(const FlexModel *m, const ObserverGain *g, double Ts, Lookahead *s,
                      const double y[OBS_MAX_MEAS], const double omega_m[2], double q_next[2],
                      double omega_next[2]) {
    if (s->started)
        observer_correct(g, y, s->x);
    else
        observer_start(m, g->n_meas, y, omega_m, s->x);
    s->started = 1;
    if (!finite_state(s->x) || !flex_propagate(m, s->x, s->tau_flight, Ts, NULL)) {
        fail_to_measurement(s, y, omega_m, q_next, omega_next);
        return 0;
    }
    memcpy(s->pred, s->x, sizeof s->pred);
    q_next[0] = s->pred[FX_TH1];
    q_next[1] = s->pred[FX_PHI];
    omega_next[0] = s->pred[FX_W1];
    omega_next[1] = s->pred[FX_WPHI];
    return 1;
}

void lookahead_commit(Lookahead *s, const double tau[2]) {
    s->tau_flight[0] = tau[0];
    s->tau_flight[1] = tau[1];
}
