#include "belt_bank.h"

#include <string.h>

#include "finite.h"
#include "libm.h"

static void with_belt(const FlexModel *base, double k, FlexModel *m) {
    *m = *base;
    m->k_belt = k;
}

double bank_candidate(double lo, double hi, int n, int i) {
    return lo * lm_pow(hi / lo, (double)i / (double)(n - 1));
}

static int cache_holds(const BankGainCache *c, const FlexModel *key, double cos_elbow, double Ts,
                       int n_meas, double lo, double hi, int n) {
    return c->valid == 1 && memcmp(&c->model, key, sizeof *key) == 0 && c->cos_elbow == cos_elbow
           && c->Ts == Ts && c->n_meas == n_meas && c->lo == lo && c->hi == hi && c->n == n;
}

/* The candidates' gains with the rigid model of gain_model, from the cache or designed into it. */
static void bank_gains(BankGainCache *c, const FlexModel *gain_model, double cos_elbow, double Ts,
                       int n_meas, double lo, double hi, int n) {
    char why[400];
    FlexModel key;
    memset(&key, 0, sizeof key);   /* padding too: the key is compared as bytes */
    memcpy(key.phi, gain_model->phi, sizeof key.phi);
    key.d_belt = gain_model->d_belt;
    key.J_rotor = gain_model->J_rotor;
    if (cache_holds(c, &key, cos_elbow, Ts, n_meas, lo, hi, n))
        return;
    memset(c, 0, sizeof *c);
    for (int i = 0; i < n; i++) {
        FlexModel m;
        with_belt(gain_model, bank_candidate(lo, hi, n, i), &m);
        c->ok[i] = observer_gain(&m, cos_elbow, Ts, n_meas, &c->gain[i], why, sizeof why)
                   && flex_substeps(&m, Ts) > 0;
    }
    c->model = key;
    c->cos_elbow = cos_elbow;
    c->Ts = Ts;
    c->n_meas = n_meas;
    c->lo = lo;
    c->hi = hi;
    c->n = n;
    c->valid = 1;
}

int bank_start(BeltBank *b, BankGainCache *cache, const FlexModel *gain_model,
               const FlexModel *base, double cos_elbow, double Ts, int n_meas, double lo,
               double hi, int n, const double y[OBS_MAX_MEAS], const double rates[2]) {
    int valid = 0;
    double best = HUGE_VAL;
    memset(b, 0, sizeof *b);
    if (n < 2 || n > BANK_MAX || !(lo > 0.0) || !(hi > lo))
        return 0;
    bank_gains(cache, gain_model, cos_elbow, Ts, n_meas, lo, hi, n);
    b->n = n;
    for (int i = 0; i < n; i++) {
        FlexModel m;
        b->k[i] = bank_candidate(lo, hi, n, i);
        with_belt(base, b->k[i], &m);
        b->ok[i] = cache->ok[i] && flex_substeps(&m, Ts) > 0;
        if (!b->ok[i])
            continue;
        b->gain[i] = cache->gain[i];
        observer_start(&m, n_meas, y, rates, b->x[i]);
        valid++;
        const double dist = fabs(lm_log(b->k[i] / base->k_belt));
        if (dist < best) {
            best = dist;
            b->active = i;
        }
    }
    return valid;
}

int bank_choose(const BeltBank *b) {
    double smallest = HUGE_VAL;
    int is_min[BANK_MAX] = { 0 };
    for (int i = 1; i + 1 < b->n; i++) {
        if (!b->ok[i] || !b->ok[i - 1] || !b->ok[i + 1])
            continue;
        is_min[i] = b->sum[i] <= b->sum[i - 1] && b->sum[i] < b->sum[i + 1];
        if (is_min[i] && b->sum[i] < smallest)
            smallest = b->sum[i];
    }
    for (int i = 1; i + 1 < b->n; i++) {
        if (is_min[i] && b->sum[i] <= BANK_MIN_RATIO * smallest)
            return i;
    }
    return b->active;
}

/* The valid candidate nearest to index i (the lower one on a tie); -1 if none. */
static int nearest_valid(const BeltBank *b, int i) {
    for (int d = 0; d < b->n; d++) {
        if (i - d >= 0 && b->ok[i - d])
            return i - d;
        if (i + d < b->n && b->ok[i + d])
            return i + d;
    }
    return -1;
}

int bank_correct(BeltBank *b, const double y[OBS_MAX_MEAS]) {
    int left = 0;
    for (int i = 0; i < b->n; i++) {
        if (!b->ok[i])
            continue;
        const double nis = observer_correct(&b->gain[i], y, b->x[i]);
        int finite = num_is_finite(nis) && num_is_finite(b->sum[i] + nis);
        for (int j = 0; j < OBS_NX; j++)
            finite &= num_is_finite(b->x[i][j]) != 0;
        if (!finite) {
            b->ok[i] = 0;      /* dropped: its state is not used (nor checked) again */
            continue;
        }
        b->nis[i] = nis;
        if (b->samples >= BANK_SKIP)
            b->sum[i] += nis;
        left++;
    }
    if (left == 0)
        return 0;
    if (b->samples < BANK_MAX_SAMPLES)
        b->samples++;
    if (b->samples >= BANK_SKIP + BANK_WAIT) {
        const int c = bank_choose(b);
        if (c != b->active && b->sum[c] < (1.0 - BANK_HYSTERESIS) * b->sum[b->active])
            b->active = c;
    }
    if (!b->ok[b->active])
        b->active = nearest_valid(b, b->active);
    return 1;
}

int bank_propagate(BeltBank *b, const FlexModel *base, const double tau[2], double dt,
                   FlexTrajectory *traj) {
    double prior[BANK_MAX][OBS_NX];
    memcpy(prior, b->x, sizeof prior);
    for (int i = 0; i < b->n; i++) {
        if (!b->ok[i])
            continue;
        FlexModel m;
        with_belt(base, b->k[i], &m);
        if (!flex_propagate(&m, b->x[i], tau, dt, i == b->active ? traj : NULL))
            b->ok[i] = 0;
    }
    if (b->ok[b->active])
        return 1;
    /* the active candidate's model is not valid with these estimates (its belt mode needs too
       many substeps): the nearest valid one takes over, its sample propagated again for the
       dense output from its prior */
    const int next = nearest_valid(b, b->active);
    if (next < 0)
        return 0;
    FlexModel m;
    with_belt(base, b->k[next], &m);
    b->active = next;
    memcpy(b->x[next], prior[next], sizeof prior[next]);
    if (flex_propagate(&m, b->x[next], tau, dt, traj))
        return 1;
    b->ok[next] = 0;
    return 0;
}
