/* The closed-loop SSP (fmus/ThrowingRobot.ssp) run by libcosim's C library (libcosimc, from the
   libcosimpy wheel) in a process without Python: a third-party C host of both FMUs, which steps
   them in its own worker threads. tests/plant/test_plant_fmu_c_host.py runs it.
   The few functions of libcosim's C API it uses are declared here (the wheel has no header).
   Usage: cosim_ssp_host SSP STOP_NS VR_TARGET_ERROR VR_HIT
   stdout: "hit H target_error E" (%.17g); exit code 0, or 1/2/3 with libcosim's error message. */
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct cosim_execution_s cosim_execution;
typedef struct cosim_observer_s cosim_observer;
typedef struct { char name[1024]; int index; } cosim_slave_info;

cosim_execution *cosim_ssp_execution_create(const char *path, bool start_time_defined, int64_t start_time);
int cosim_execution_simulate_until(cosim_execution *ex, int64_t target_time);
int cosim_execution_destroy(cosim_execution *ex);
int cosim_execution_get_num_slaves(cosim_execution *ex);
int cosim_execution_get_slave_infos(cosim_execution *ex, cosim_slave_info *infos, size_t n);
int cosim_execution_add_observer(cosim_execution *ex, cosim_observer *obs);
cosim_observer *cosim_last_value_observer_create(void);
int cosim_observer_slave_get_real(cosim_observer *obs, int slave, const uint32_t vr[], size_t n, double values[]);
int cosim_observer_slave_get_boolean(cosim_observer *obs, int slave, const uint32_t vr[], size_t n, bool values[]);
const char *cosim_last_error_message(void);

int main(int argc, char **argv) {
    if (argc != 5) {
        fprintf(stderr, "usage: cosim_ssp_host SSP STOP_NS VR_TARGET_ERROR VR_HIT\n");
        return 2;
    }
    cosim_execution *ex = cosim_ssp_execution_create(argv[1], false, 0);
    if (!ex) {
        printf("error %s\n", cosim_last_error_message());
        return 1;
    }
    cosim_observer *obs = cosim_last_value_observer_create();
    cosim_execution_add_observer(ex, obs);
    cosim_slave_info infos[8];
    int n = cosim_execution_get_num_slaves(ex), plant = -1;
    if (n < 1 || n > 8 || cosim_execution_get_slave_infos(ex, infos, (size_t)n) < 0) return 3;
    for (int i = 0; i < n; i++)
        if (!strcmp(infos[i].name, "plant")) plant = infos[i].index;
    if (plant < 0) return 3;
    if (cosim_execution_simulate_until(ex, strtoll(argv[2], NULL, 10)) < 0) {
        printf("error %s\n", cosim_last_error_message());
        return 1;
    }
    uint32_t vr_error = (uint32_t)strtoul(argv[3], NULL, 10), vr_hit = (uint32_t)strtoul(argv[4], NULL, 10);
    double error = 0.0;
    bool hit = false;
    if (cosim_observer_slave_get_real(obs, plant, &vr_error, 1, &error) < 0 ||
        cosim_observer_slave_get_boolean(obs, plant, &vr_hit, 1, &hit) < 0) return 3;
    printf("hit %d target_error %.17g\n", (int)hit, error);
    cosim_execution_destroy(ex);
    return 0;
}
