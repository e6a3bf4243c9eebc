"""Ablation of the release-time prediction (run on purpose, not a test): the proposed controller
(mode 2, estimates carried from throw to throw) over 10 throws of three scenarios, with the
paper's predictor and each extension alone and all together, on the same seeded disturbance
(throw i of every configuration sees the same realisation). Prints a markdown table.

    python tests/ablation_release.py [--throws 10] [--seed 1] [--fmu fmus/ThrowController.fmu]

Scenarios: the paper scenario; a soft belt (plant and observer model 150 N m/rad); a slow solenoid
(the plant's latency 4 +- 0.5 ms, release_latency = 4 ms). Configurations: the paper's predictor
(release at samples, no latency, motor encoders); + latency (release_latency = the scenario's mean
latency); + sub-sample (the release instant between samples); + observer (the belt observer's
link state and its flexible prediction of the current sample); all three (the FMU's defaults);
all three with a link-side encoder on link 2 (ideal). Columns: mean |e|, the sample standard
deviation of e, and the mean |predicted - measured| over the throws.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from cosim import master, runner  # noqa: E402
from cosim.scenario import load_scenario  # noqa: E402

SCENARIOS = {
    "paper scenario": ({}, 0.002),
    "soft belt (150 N m/rad)": ({"plant": {"belt_stiffness_Nm_per_rad": 150.0},
                                 "controller": {"belt_stiffness": 150.0}}, 0.002),
    "slow solenoid (4 ms)": ({"disturbance": {"latency_mean_s": 0.004}}, 0.004),
}
PAPER = {"release_subsample": 0, "release_latency": 0.0, "link_state_source": 0}


def configurations(latency: float) -> dict:
    return {
        "paper predictor": dict(PAPER),
        "+ latency": {**PAPER, "release_latency": latency},
        "+ sub-sample": {**PAPER, "release_subsample": 1},
        "+ observer": {**PAPER, "link_state_source": 1},
        "all three": {"release_subsample": 1, "release_latency": latency, "link_state_source": 1},
        "all three, link encoder": {"release_subsample": 1, "release_latency": latency, "link_state_source": 2},
    }


def series(ctl: master.ControllerFMU, scenario, extra: dict, n_throws: int, seed: int) -> np.ndarray:
    """(predicted, measured) target error of n_throws throws, estimates carried over."""
    params = scenario.controller_parameters({"mode": 2, **extra})
    out = []
    for i in range(n_throws):
        result = master.run_throw(ctl, runner.make_plant(scenario, seed, i), params, record=False)
        out.append((result.predicted_error, result.target_error))
        params.update({f"{k}_0": v for k, v in result.final_estimates.items()})
    return np.array(out)


def row(name: str, e: np.ndarray) -> str:
    pred, meas = e[:, 0], e[:, 1]
    ok = np.isfinite(meas)
    if not ok.all():
        return f"| {name} | {int((~ok).sum())} of {len(meas)} missed the plane | | |"
    return (f"| {name} | {np.mean(np.abs(meas)):.4f} | {np.std(meas, ddof=1):.4f} | "
            f"{np.mean(np.abs(pred - meas)):.4f} |")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--throws", type=int, default=10)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--fmu", type=Path, default=None, help="controller FMU (default: built from the sources)")
    args = parser.parse_args(argv)
    if args.fmu is None:
        from cosim.fmu import build_fmu
        args.fmu = build_fmu()
    t0 = time.perf_counter()
    lines = ["| scenario / predictor | mean abs(e) (m) | std e (m) | mean abs(pred - meas) (m) |",
             "|---|---|---|---|"]
    with master.ControllerFMU(args.fmu, instance_name="ablation") as ctl:
        for title, (tables, latency) in SCENARIOS.items():
            scenario = load_scenario(overrides=tables)
            lines.append(f"| **{title}** | | | |")
            for name, extra in configurations(latency).items():
                lines.append(row(name, series(ctl, scenario, extra, args.throws, args.seed)))
    print("\n".join(lines))
    print(f"\n{len(SCENARIOS) * 6 * args.throws} throws in {time.perf_counter() - t0:.1f} s "
          f"(seed {args.seed}, {args.throws} throws per row)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
