/* 32 controller FMU instances stepped concurrently from pthreads give the same outputs as the same
   32 stepped one at a time (tests/controller/test_robustness_native.py). Each instance has its own parameters
   (KD1, Lambda2 and the initial estimate phi1_M11_0 differ) and its own input sequence, so that
   cross-talk between instances would show. The inputs follow the instance's own reference with a
   lag and a per-instance offset (a plausible closed loop without a plant). Every thread runs a
   whole throw of 150 samples, 20 times over (with fmi2Reset in between), reading all Real outputs
   after every sample. Linked statically with the model sources and fmi2Functions.c.
   Usage: threads_fmi2 [N_THREADS]   prints "identical=1" and exits 0 when all outputs agree bit for bit. */
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "variables.h"

#define N_MAX 64
#define N_SAMPLES 150
#define N_REPEAT 20

static const fmi2ValueReference out_real[] = { vr_tau1, vr_tau2, vr_qd1, vr_qd2, vr_qd1_dot, vr_qd2_dot, vr_qd1_ddot, vr_qd2_ddot,
                                               vr_e1, vr_e2, vr_e1_dot, vr_e2_dot, vr_tau_f1, vr_tau_f2,
                                               vr_phi1_M12, vr_phi1_M11, vr_phi1_Mg1, vr_phi1_D1, vr_phi1_F1,
                                               vr_phi2_M12, vr_phi2_M22, vr_phi2_Mg2, vr_phi2_D2, vr_phi2_F2,
                                               vr_e_y_pred, vr_t_R, vr_t_release };
#define N_REAL (sizeof out_real / sizeof out_real[0])

typedef struct {
    int id, failures;
    double out[N_SAMPLES][N_REAL + 1];
} Job;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category, fmi2String message, ...) {
    (void)name; (void)category; (void)message;
    if (status > fmi2Warning) ((Job *)env)->failures++;
}

static void *run(void *arg) {
    Job *job = (Job *)arg;
    const fmi2CallbackFunctions cb = { logger, calloc, free, NULL, job };
    char name[32];
    snprintf(name, sizeof name, "ctl%d", job->id);
    fmi2Component c = fmi2Instantiate(name, fmi2CoSimulation, INSTANTIATION_TOKEN, NULL, &cb, fmi2False, fmi2False);
    if (!c) { job->failures++; return NULL; }
    const fmi2ValueReference vp[3] = { vr_KD1, vr_Lambda2, vr_phi1_M11_0 };
    const double p[3] = { 1.5 + 0.03 * job->id, 15.0 + 0.2 * job->id, 0.12 + 0.001 * job->id };
    const fmi2ValueReference vin[4] = { vr_theta1_m, vr_theta2_m, vr_omega1_m, vr_omega2_m };
    const fmi2ValueReference vref[4] = { vr_qd1, vr_qd2, vr_qd1_dot, vr_qd2_dot };
    for (int rep = 0; rep < N_REPEAT; rep++) {
        if (rep) job->failures += fmi2Reset(c) != fmi2OK;
        job->failures += fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK;
        job->failures += fmi2EnterInitializationMode(c) != fmi2OK;
        job->failures += fmi2SetReal(c, vp, 3, p) != fmi2OK;
        job->failures += fmi2ExitInitializationMode(c) > fmi2Warning;
        double ref[4] = { 0.0, 0.0, 0.0, 0.0 }, u[4];
        for (int k = 0; k < N_SAMPLES; k++) {
            for (int i = 0; i < 4; i++) u[i] = 0.97 * ref[i] + 1e-3 * (job->id + 1) * (i + 1);
            job->failures += fmi2SetReal(c, vin, 4, u) != fmi2OK;
            job->failures += fmi2DoStep(c, 0.006 * k, 0.006, fmi2True) > fmi2Warning;
            job->failures += fmi2GetReal(c, vref, 4, ref) != fmi2OK;
            double row[N_REAL + 1];
            job->failures += fmi2GetReal(c, out_real, N_REAL, row) != fmi2OK;
            fmi2Boolean rel;
            const fmi2ValueReference vrel = vr_release;
            job->failures += fmi2GetBoolean(c, &vrel, 1, &rel) != fmi2OK;
            row[N_REAL] = rel;
            if (rep == 0) memcpy(job->out[k], row, sizeof row);
            else if (memcmp(job->out[k], row, sizeof row) != 0) job->failures++; /* repeatable within the thread */
        }
    }
    fmi2FreeInstance(c);
    return NULL;
}

int main(int argc, char **argv) {
    const int n = argc > 1 ? atoi(argv[1]) : 32;
    if (n < 1 || n > N_MAX) return 2;
    static Job seq[N_MAX], par[N_MAX];
    pthread_t th[N_MAX];
    for (int i = 0; i < n; i++) { seq[i].id = par[i].id = i; run(&seq[i]); }      /* one at a time */
    for (int i = 0; i < n; i++) if (pthread_create(&th[i], NULL, run, &par[i])) return 3;
    for (int i = 0; i < n; i++) pthread_join(th[i], NULL);
    int identical = 1, failures = 0, distinct = 1;
    for (int i = 0; i < n; i++) {
        failures += seq[i].failures + par[i].failures;
        if (memcmp(seq[i].out, par[i].out, sizeof seq[i].out) != 0) identical = 0;
        if (i && memcmp(seq[i].out, seq[i - 1].out, sizeof seq[i].out) == 0) distinct = 0;
    }
    int released = 0;
    for (int i = 0; i < n; i++) released += seq[i].out[N_SAMPLES - 1][N_REAL] != 0.0;
    printf("threads=%d identical=%d distinct=%d released=%d failures=%d\n", n, identical, distinct, released, failures);
    return identical && distinct && !failures ? 0 : 1;
}
