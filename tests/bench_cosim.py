"""Benchmark (run on purpose, not collected by pytest): wall time of one co-simulated throw and its
ratio to the plant alone stepped with a trivial controller (the torques of that throw replayed
from a table, release at the same sample). Prints medians of several runs.

    python tests/bench_cosim.py [--runs 15]
"""
from __future__ import annotations

import argparse
import statistics
import time

from cosim import experiment, master
from cosim.scenario import load_scenario


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=15)
    args = ap.parse_args()
    scenario = load_scenario()
    params = scenario.controller_parameters(2)
    with master.ControllerFMU() as controller:
        plant = experiment.make_plant(scenario, None)
        ref = master.run_throw(controller, plant, params)
        tau = list(zip(ref.column("tau1"), ref.column("tau2")))
        rel = [bool(x) for x in ref.column("release")]
        Ts = controller.Ts

        def plant_alone():
            plant.reset()
            for k in range(len(tau)):
                plant.sensors()
                plant.step(tau[k], rel[k], Ts)
                if plant.flight_result().status not in ("held", "pending"):
                    break

        def cosim(record):
            return lambda: master.run_throw(controller, plant, params, record=record)

        cases = {"plant alone (replayed torques)": plant_alone,
                 "co-simulated throw, no trace": cosim(False),
                 "co-simulated throw, full trace": cosim(True)}
        runs = {name: [] for name in cases}
        for fn in cases.values():
            fn()  # warm-up
        for _ in range(args.runs):  # interleaved, so a slow spell of the machine hits all cases alike
            for name, fn in cases.items():
                t0 = time.perf_counter()
                fn()
                runs[name].append(time.perf_counter() - t0)
        timings = {name: statistics.median(r) for name, r in runs.items()}
    base = timings["plant alone (replayed torques)"]
    print(f"one throw: {len(tau)} samples of {Ts * 1e3:.0f} ms, median of {args.runs} runs")
    for name, t in timings.items():
        print(f"  {name:34s} {t * 1e3:8.2f} ms   ratio to plant alone {t / base:5.2f}")


if __name__ == "__main__":
    main()
