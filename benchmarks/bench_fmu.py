"""Benchmark of the controller FMU (run on purpose: `python benchmarks/bench_fmu.py`; not a test).

Prints
  * the median ns of one control sample in C (model.c without the FMI shell, compiled here with
    the FMU's flags), replaying the measured inputs of a co-simulated throw, for ordinary samples
    and for samples in the release window, with the paper's predictor (expm of the 4x4 error
    dynamics, up to 9 candidates) and with the release between samples, the latency and the belt
    observer (which propagates its flexible-arm model every sample); and the time of
    exitInitializationMode in C (with the observer: its Kalman gain);
  * the same for the FMU's defaults with libm linked (direct calls, our build) and resolved at
    instantiation (function pointers of maths/libm.h: a build from sources/ without libm, as
    fmpy's), runs alternated;
  * the median us of one fmpy cycle setReal(4 inputs) + doStep + getReal(tau1, tau2), through
    FMU2Slave's methods and through its raw ctypes functions (what cosim.master uses);
  * the median ms of exitInitializationMode with release_on_grid = 0, 1, 2 (the search for the
    release on the sample grid), and of one doStep of 1e9 Ts after the throw (fast-forwarded).
Goal: < 2 us per sample in C."""
from __future__ import annotations

import ctypes
import os
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from cosim.controller_fmu import ControllerFMU, INPUTS
from cosim.tasks import make_plant

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests" / "helpers"))

DRIVER = r"""
#define _POSIX_C_SOURCE 200112L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "instance.h"
#include "libm.h"
#include "model.h"

#define MAX_SAMPLES 1000

static double now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec * 1e9 + ts.tv_nsec;
}

static int cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static void measure(ModelData *d, const double in[5]) {
    d->q_m[0] = in[0];
    d->q_m[1] = in[1];
    d->omega_m[0] = in[2];
    d->omega_m[1] = in[3];
    d->theta2_l = in[4];
}

/* argv: reps, t_c, release_subsample, release_latency, link_state_source, belt_identify; stdin: the inputs of
   a co-simulated throw, 5 per line (theta1_m, theta2_m, omega1_m, omega2_m, theta2_l). */
int main(int argc, char **argv) {
    static double in[MAX_SAMPLES][5];
    int n_in = 0;
    while (n_in < MAX_SAMPLES && scanf("%lf %lf %lf %lf %lf", &in[n_in][0], &in[n_in][1],
                                      &in[n_in][2], &in[n_in][3], &in[n_in][4]) == 5)
        n_in++;
    if (argc != 7) { fprintf(stderr, "usage: reps t_c subsample latency source identify < inputs\n"); return 2; }
    const int reps = atoi(argv[1]);
    const char *why = libm_load();     /* as the instantiate functions do (nothing when linked) */
    if (why) { fprintf(stderr, "%s\n", why); return 1; }
    ModelInstance comp;
    memset(&comp, 0, sizeof comp);
    /* twice: a fresh instance (its first throw), then the same instance reset (every later
       throw: what an instance keeps across throws, e.g. the bank's gains, is kept) */
    double t_init = 0.0, t_init_reset = 0.0;
    for (int pass = 0; pass < 2; pass++) {
        model_set_defaults(&comp.d);
        comp.d.t_c = atof(argv[2]);
        comp.d.release_on_grid = 0;
        comp.d.release_subsample = atoi(argv[3]);
        comp.d.release_latency = atof(argv[4]);
        comp.d.link_state_source = atoi(argv[5]);
        comp.d.belt_identify = atoi(argv[6]);
        comp.d.state = InitializationMode;
        measure(&comp.d, in[0]);
        double t0 = now_ns();
        if (model_exit_initialization(&comp.d, &comp.log) != StatusOK) { fprintf(stderr, "init failed\n"); return 1; }
        *(pass ? &t_init_reset : &t_init) = now_ns() - t0;
    }
    const ModelData start = comp.d;
    const long k0 = comp.d.k_r - comp.d.n_mod_before;
    double *ordinary = malloc(sizeof(double) * reps), *window = malloc(sizeof(double) * reps);
    long n_window = 0;
    volatile double sink = 0.0;
    for (int r = 0; r < reps; r++) {
        comp.d = start;
        double t0 = now_ns();
        for (long k = 0; k < k0; k++) {
            measure(&comp.d, in[k]);
            model_sample(&comp.d, &comp.log, k, 0);
        }
        double t1 = now_ns();
        long k = k0;
        for (; !comp.d.released && k < n_in; k++) {
            measure(&comp.d, in[k]);
            model_sample(&comp.d, &comp.log, k, 0);
        }
        double t2 = now_ns();
        n_window = k - k0;
        ordinary[r] = (t1 - t0) / (double)k0;
        window[r] = (t2 - t1) / (double)n_window;
        sink += comp.d.ctl.tau[0];
    }
    qsort(ordinary, reps, sizeof(double), cmp);
    qsort(window, reps, sizeof(double), cmp);
    printf("%.1f %.1f %ld %ld %.1f %d %.1f %g\n", ordinary[reps / 2], window[reps / 2], k0, n_window,
           t_init / 1e3, comp.d.obs_on, t_init_reset / 1e3, (double)sink * 0.0);
    free(ordinary); free(window);
    return 0;
}
"""
# the C driver's configurations: release_subsample, release_latency, link_state_source, belt_identify
CONFIGS = {"the paper's predictor": (0, 0.0, 0, 0), "all three, belt_identify = 0": (1, 0.002, 1, 0),
           "all three, link encoder input": (1, 0.002, 2, 0),
           "all three + belt_identify = 1": (1, 0.002, 1, 1)}


def recorded_inputs(fmu: Path, t_c: float) -> str:
    """The measured inputs of throw 0 of the paper experiment's disturbed plant (encoder counts
    and noise) and the plant's true theta2 as the link encoder, one line per sample: what the C
    driver replays."""
    from cosim import master
    from cosim.scenario import load_scenario
    scenario = load_scenario()
    params = scenario.controller_parameters({"mode": 2, "release_on_grid": 0, "t_c": t_c})
    with ControllerFMU(fmu) as ctl:
        result = master.run_throw(ctl, make_plant(scenario, 1, 0), params)
    rows = zip(*(result.column(n) for n in (*INPUTS, "theta2")))
    return "\n".join(" ".join(repr(float(v)) for v in r) for r in rows) + "\n"


def bench_c(t_c: float, inputs: str, config: tuple, reps: int = 3000, libm_linked: bool = True) -> tuple:
    """libm_linked False: compiled as a build from sources/ without libm is (fmpy's): no
    -DTHROW_LIBM_LINKED, no -lm, the maths through the pointers maths/libm.h resolves."""
    from cosim.fmus import builder
    b = builder()
    with tempfile.TemporaryDirectory() as tmp:
        gen = Path(tmp) / "generated"
        b.generate(gen)
        drv = Path(tmp) / "bench_driver.c"
        drv.write_text(DRIVER)
        exe = Path(tmp) / "bench_driver"
        model_sources = [str(p) for p in b.source_paths(2, gen) if p.name != "fmi2Functions.c"]
        incs = [a for d in b.include_dirs(gen) for a in ("-I", str(d))]
        cc = shlex.split(os.environ.get("CC", "cc"))
        dropped = {"-fvisibility=hidden", "-D_POSIX_C_SOURCE=200112L"}
        if not libm_linked:
            dropped.add("-DTHROW_LIBM_LINKED")
        flags = [f for f in b.CFLAGS if f not in dropped]
        libs = ["-lm"] if libm_linked else []
        subprocess.run(cc + flags + incs + ["-o", str(exe), str(drv), *model_sources, *libs], check=True)
        args = [str(exe), str(reps), repr(t_c), *(repr(v) for v in config)]
        out = subprocess.run(args, input=inputs, capture_output=True, text=True, check=True).stdout.split()
    return float(out[0]), float(out[1]), int(out[2]), int(out[3]), float(out[4]), int(out[5]), float(out[6])


def bench_fmpy(fmu: Path, t_c: float, n_throws: int = 15) -> tuple[float, float]:
    from fmu_helpers import Controller

    with Controller(fmu, {"t_c": t_c}, logging_on=False) as c:
        s = c.slave
        vr_in = [c.vars[n].valueReference for n in ("theta1_m", "theta2_m", "omega1_m", "omega2_m")]
        vr_out = [c.vars[n].valueReference for n in ("tau1", "tau2")]
        Ts = c.Ts
        high, raw = [], []
        ct_in = (ctypes.c_uint * 4)(*vr_in)
        ct_out = (ctypes.c_uint * 2)(*vr_out)
        u = (ctypes.c_double * 4)()
        y = (ctypes.c_double * 2)()
        for throw in range(n_throws):
            for per_call, times in ((False, high), (True, raw)):
                s.reset()
                c.initialize({"t_c": t_c})
                for k in range(200):
                    t0 = time.perf_counter_ns()
                    if per_call:
                        u[:] = (0.001 * k, 0.002 * k, 0.1, 0.2)
                        s.fmi2SetReal(s.component, ct_in, 4, u)
                        s.fmi2DoStep(s.component, k * Ts, Ts, 1)
                        s.fmi2GetReal(s.component, ct_out, 2, y)
                    else:
                        s.setReal(vr_in, [0.001 * k, 0.002 * k, 0.1, 0.2])
                        s.doStep(k * Ts, Ts)
                        s.getReal(vr_out)
                    times.append(time.perf_counter_ns() - t0)
    return statistics.median(high) / 1e3, statistics.median(raw) / 1e3


def bench_init_and_long_step(fmu: Path, reps: int = 7) -> tuple[dict, float]:
    from fmu_helpers import Controller

    init = {}
    with Controller(fmu, {}, logging_on=False) as c:
        for mode in (0, 1, 2):
            times = []
            for _ in range(reps):
                c.slave.reset()
                t0 = time.perf_counter()
                c.initialize({"release_on_grid": mode, "t_r_target": (0.0, 0.306, 0.324)[mode]})
                times.append(time.perf_counter() - t0)
            init[mode] = statistics.median(times) * 1e3
        for _ in range(200):                      # to the end of the throw: samples of Ts
            c.step([0.0, 0.0, 0.0, 0.0])
        times = []
        for _ in range(reps):
            t0 = time.perf_counter()
            c.step([0.0, 0.0, 0.0, 0.0], samples=10**9)
            times.append(time.perf_counter() - t0)
    return init, statistics.median(times) * 1e3


def main() -> int:
    from cosim.fmus import build_fmu
    from fmu_helpers import scenario_on_grid

    fmu = build_fmu()
    t_c = scenario_on_grid(fmu, k=51)
    inputs = recorded_inputs(fmu, t_c)
    print("C, one control sample (model.c, -O2) replaying the inputs of a co-simulated throw,")
    print("median of 5 runs x 3000 throws (ordinary samples: k < k_r - n_mod_before):")
    worst = 0.0
    per_throw_table = {}
    for label, config in CONFIGS.items():
        runs = [bench_c(t_c, inputs, config) for _ in range(5)]
        ordinary = statistics.median(r[0] for r in runs)
        window = statistics.median(r[1] for r in runs)
        init_us = statistics.median(r[4] for r in runs)
        reset_us = statistics.median(r[6] for r in runs)
        per_throw = (ordinary * runs[0][2] + window * runs[0][3]) / 1e3 + reset_us
        per_throw_table[label] = per_throw
        if not config[3]:      # the goal: the observer and the link encoder; the bank is extra
            worst = max(worst, ordinary, window)
        print(f"  {label:32s} ordinary {ordinary:7.1f} ns, release window ({runs[0][3]} samples) "
              f"{window:7.1f} ns, exitInitialization {init_us:7.1f} us (reset instance: {reset_us:7.1f} us), "
              f"a throw (reset instance, samples to the release) {per_throw:7.1f} us"
              f"{'' if runs[0][5] or not config[2] else ' (observer off!)'}")
    print(f"  belt_identify = 1 costs {per_throw_table['all three + belt_identify = 1'] - per_throw_table['all three, belt_identify = 0']:.1f} us "
          "per throw more than belt_identify = 0 (a reset instance)")
    print(f"  goal < 2000 ns per sample (without belt_identify): {'met' if worst < 2000 else 'NOT met'}")
    config = CONFIGS["all three + belt_identify = 1"]   # the FMU's defaults
    print("C, the FMU's defaults, libm linked (ours) vs resolved at instantiation (a build from sources/")
    print("without libm, maths/libm.h), runs alternated, median of 5 runs x 3000 throws:")
    runs = {True: [], False: []}
    for _ in range(5):
        for linked in (True, False):
            runs[linked].append(bench_c(t_c, inputs, config, libm_linked=linked))
    for linked, label in ((True, "linked (direct calls)"), (False, "resolved (function pointers)")):
        print(f"  {label:32s} ordinary {statistics.median(r[0] for r in runs[linked]):7.1f} ns, "
              f"release window {statistics.median(r[1] for r in runs[linked]):7.1f} ns")
    high, raw = bench_fmpy(fmu, t_c)
    print("fmpy, one setReal(4) + doStep + getReal(2) cycle, median over 15 x 200 samples:")
    print(f"  FMU2Slave methods:        {high:8.2f} us")
    print(f"  raw ctypes functions:     {raw:8.2f} us   (as cosim.controller_fmu.ControllerFMU.sample)")
    init, long_step = bench_init_and_long_step(fmu)
    print("fmpy, exitInitializationMode (plan, torque check, preview; median of 7):")
    for mode, label in ((0, "t_t, t_c as given"), (1, "t_c moved onto 51 Ts"), (2, "t_t moved onto 54 Ts")):
        print(f"  release_on_grid = {mode} ({label}): {init[mode]:8.3f} ms")
    print(f"fmpy, one doStep of 1e9 Ts after the throw (fast-forwarded), median of 7: {long_step:8.3f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
