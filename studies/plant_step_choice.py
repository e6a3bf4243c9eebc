"""Study (run on purpose, not a test): could the plant take fewer internal steps? Each of Exudyn's
explicit integrators at steps up to the whole sample, against a fine reference (RK4 at a twelfth
of the plant's step), on the same inputs: the co-simulated throws of the proposed controller (the
paper scenario undisturbed and throws 0-2 of seed 1's disturbance) are recorded once with the
reference plant and their torques and release commands replayed into every candidate, so the
differences are the integration's alone (in the closed loop the controller's discrete decisions,
the release sample and its delay, would move with any difference); the friction band held at the
plant's automatic value. Prints per candidate: the steps per throw, the largest |hit height -
reference| over the throws, the largest |belt twist - reference| over the samples (and its ratio
to the twist's range), and the CPU time of the co-simulated throw against the plant's default
(RK4, 1.2 ms).

    python studies/plant_step_choice.py [--seeds-throws 3] [--runs 5]

The plant's numerics (plant/numerics.py) would refuse most candidates (f_belt h <= 0.05); here
the step is set on a built plant, past those criteria, to measure what they guard against.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import exudyn as exu  # noqa: E402

from cosim import master  # noqa: E402
from cosim.controller_fmu import ControllerFMU  # noqa: E402
from cosim.fmus import controller_fmu  # noqa: E402
from cosim.presets import PRESETS  # noqa: E402
from cosim.scenario import load_scenario  # noqa: E402
from cosim.tasks import plant_config  # noqa: E402
from plant import ArmPlant, PlantError  # noqa: E402

SOLVERS = {"RK44": exu.DynamicSolverType.RK44, "RK33": exu.DynamicSolverType.RK33,
           "RK67": exu.DynamicSolverType.RK67, "DOPRI5": exu.DynamicSolverType.DOPRI5,
           "Midpoint": exu.DynamicSolverType.ExplicitMidpoint}
#: (integrator, internal steps per 6 ms sample)
CANDIDATES = [("RK44", 5), ("RK44", 4), ("RK44", 3), ("RK44", 2), ("RK44", 1),
              ("RK33", 5), ("RK33", 3), ("Midpoint", 10), ("Midpoint", 5),
              ("RK67", 3), ("RK67", 2), ("RK67", 1), ("DOPRI5", 2), ("DOPRI5", 1)]


def plant_with(config, solver: str, per_sample: int) -> ArmPlant:
    """An ArmPlant integrating with `solver` at sample_period_s / per_sample, the friction band of
    the config's own numerics (set on the built plant, past the numerics' criteria)."""
    p = ArmPlant(config)
    h = config.sample_period_s / per_sample
    p._ss.timeIntegration.solverType = SOLVERS[solver]
    p._h_nominal = p._hi = h
    p._max_arm_rate = 0.25 / h
    p.reset()
    return p


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds-throws", type=int, default=3, help="disturbed throws of seed 1 besides the undisturbed one")
    ap.add_argument("--runs", type=int, default=5, help="timing runs (medians)")
    a = ap.parse_args()
    sc = load_scenario()
    params = sc.controller_parameters(PRESETS["proposed"])
    configs = [plant_config(sc, None, None)] + [plant_config(sc, 1, i) for i in range(a.seeds_throws)]
    with ControllerFMU(controller_fmu()) as ctl:
        recorded = []
        for c in configs:
            r = master.run_throw(ctl, plant_with(c, "RK44", 60), params)
            u = list(zip(r.column("tau1").tolist(), r.column("tau2").tolist(),
                         [bool(x) for x in r.column("release")], r.column("release_delay").tolist()))
            recorded.append(u)

        def replay(p, u):
            twist = []

            def on_sample(k):
                twist.append(p.state().belt_twist)
                return u[k]
            p.run_samples(len(u), on_sample, 0.006)
            return p.finish_flight(), twist

        refs = [replay(plant_with(c, "RK44", 60), u) for c, u in zip(configs, recorded)]
        base_time = None
        print(f"reference: RK44 at {1e3 * configs[0].sample_period_s / 60:.3g} ms; {len(configs)} throws "
              f"(undisturbed + seed 1 throws 0-{a.seeds_throws - 1}), the reference's inputs replayed")
        print("| integrator | step (ms) | steps/throw | max abs d(hit) (m) | max abs d(twist) (rad) | "
              "/ twist range | CPU time of the co-simulated throw vs RK4 1.2 ms |")
        print("|---|---|---|---|---|---|---|")
        for solver, per in CANDIDATES:
            d_hit = d_tw = rng = 0.0
            try:
                for c, u, (fr, tw_ref) in zip(configs, recorded, refs):
                    p = plant_with(c, solver, per)
                    f, tw = replay(p, u)
                    if f.status != "hit" or fr.status != "hit":
                        raise PlantError(f"status {f.status}")
                    d_hit = max(d_hit, abs(f.y_hit - fr.y_hit))
                    d_tw = max(d_tw, max(abs(x - y) for x, y in zip(tw, tw_ref)))
                    rng = max(rng, max(tw_ref) - min(tw_ref))
            except PlantError as exc:
                print(f"| {solver} | {6.0 / per:.3g} | - | fails: {str(exc).splitlines()[0][:60]} | | | |")
                continue
            p = plant_with(configs[0], solver, per)
            times = []
            for _ in range(a.runs):
                t0 = time.thread_time()
                master.run_throw(ctl, p, params, record=False)
                times.append(time.thread_time() - t0)
            t = statistics.median(times)
            if base_time is None:
                base_time = t
            print(f"| {solver} | {6.0 / per:.3g} | {per * len(recorded[0])} | {d_hit:.2e} | {d_tw:.2e} | "
                  f"{d_tw / rng:.1e} | {t * 1e3:.2f} ms ({t / base_time:.2f}) |")


if __name__ == "__main__":
    main()
