"""Benchmark (run on purpose, not collected by pytest): wall time of one co-simulated throw and its
ratio to Exudyn's integration alone of the same internal steps in one SolveSteps call, and to the
plant alone stepped with the torques of that throw replayed. Medians of interleaved runs, so a
slow spell of the shared machine hits every case alike.

    python benchmarks/bench_cosim.py [--runs 15]
    PLANT_EXUDYN_FAST=1 python benchmarks/bench_cosim.py     # Exudyn's fast module (no range checks)
"""
from __future__ import annotations

import argparse
import statistics
import time

from cosim import master
from cosim.fmus import controller_fmu
from cosim.scenario import load_scenario
from cosim.controller_fmu import ControllerFMU
from cosim.presets import PRESETS
from cosim.tasks import make_plant


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=15)
    args = ap.parse_args()
    import plant as plant_pkg
    scenario = load_scenario()
    params = scenario.controller_parameters(PRESETS["proposed"])
    with ControllerFMU(controller_fmu()) as controller:
        plant = make_plant(scenario, None, None)
        ref = master.run_throw(controller, plant, params)
        n_steps = plant._n                      # internal steps of the co-simulated throw
        tau = list(zip(ref.column("tau1"), ref.column("tau2")))
        rel = [bool(x) for x in ref.column("release")]
        Ts = controller.Ts

        def integration_alone():
            plant.reset()
            plant._advance(n_steps)

        def plant_alone():
            plant.reset()
            for k in range(len(tau)):
                plant.sensors()
                plant.step(tau[k], rel[k], Ts)
                if plant.flight_result().status not in ("held", "pending"):
                    break

        def cosim(record):
            return lambda: master.run_throw(controller, plant, params, record=record)

        cases = {"Exudyn integration alone (1 SolveSteps)": integration_alone,
                 "plant alone (replayed torques)": plant_alone,
                 "co-simulated throw, no trace": cosim(False),
                 "co-simulated throw, full trace": cosim(True)}
        runs = {name: [] for name in cases}
        for fn in cases.values():
            fn()  # warm-up
        for _ in range(args.runs):
            for name, fn in cases.items():
                t0 = time.perf_counter()
                fn()
                runs[name].append(time.perf_counter() - t0)
        timings = {name: statistics.median(r) for name, r in runs.items()}
    base = timings["Exudyn integration alone (1 SolveSteps)"]
    print(f"one throw: {len(tau)} samples of {Ts * 1e3:.0f} ms, {n_steps} internal steps of "
          f"{plant.numerics.internal_step_s * 1e3:.3g} ms, Exudyn module {plant_pkg.EXUDYN_MODULE}, "
          f"median of {args.runs} runs")
    for name, t in timings.items():
        print(f"  {name:42s} {t * 1e3:8.2f} ms   ratio to integration alone {t / base:5.2f}")


if __name__ == "__main__":
    main()
