"""Ablation of the release-time prediction (run on purpose, not a test): the proposed controller
(mode 2, estimates carried from throw to throw) over 10 throws of three scenarios, with the
paper's predictor and each extension alone and all together, on the same seeded disturbance
(throw i of every configuration sees the same realisation), with the robust law (the FMU's
default) and with the paper's law beside it. Prints a markdown table.

    python studies/ablation_release.py [--throws 10] [--seeds 1] [--nearest-sample] [--fmu F]

The planned release is the paper scenario's, the paper's 54 samples; --nearest-sample plans it on
the sample nearest the plan instead (51 samples, release_on_grid = 1, t_r_target = 0), where the
paper's law completes its ten throws.

Scenarios: the paper scenario; a soft belt (plant and observer model 150 N m/rad); a slow solenoid
(the plant's latency 4 +- 0.5 ms, release_latency = 4 ms). Configurations: the paper's predictor
(release at samples, no latency, motor encoders); + latency (release_latency = the scenario's mean
latency); + sub-sample (the release instant between samples); + observer (the belt observer's
link state and its flexible prediction of the current sample); all three (the FMU's defaults);
all three with a link-side encoder on link 2 (ideal). Columns per law: mean |e|, the sample
standard deviation of e, and the mean |predicted - measured| over the throws that ran; a throw the
controller refuses (its carried estimates plan above the torque limit) is counted, and the series
goes on from the same estimates, as in the experiment. With several seeds each figure is the mean
over the seeds of the per-seed figure, and the refused throws are summed.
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

from cosim import master  # noqa: E402
from cosim.scenario import load_scenario  # noqa: E402
from cosim.controller_fmu import ControllerFMU, ThrowRefused
from cosim.tasks import make_plant

SCENARIOS = {
    "paper scenario": ({}, 0.002),
    "soft belt (150 N m/rad)": ({"plant": {"belt_stiffness_Nm_per_rad": 150.0},
                                 "controller": {"belt_stiffness": 150.0}}, 0.002),
    "slow solenoid (4 ms)": ({"disturbance": {"latency_mean_s": 0.004}}, 0.004),
}
PAPER = {"release_subsample": 0, "release_latency": 0.0, "link_state_source": 0}
LAWS = {"robust law": {}, "paper's law": {"adapt_robust": False}}


def configurations(latency: float) -> dict:
    return {
        "paper predictor": dict(PAPER),
        "+ latency": {**PAPER, "release_latency": latency},
        "+ sub-sample": {**PAPER, "release_subsample": 1},
        "+ observer": {**PAPER, "link_state_source": 1},
        "all three": {"release_subsample": 1, "release_latency": latency, "link_state_source": 1},
        "all three, link encoder": {"release_subsample": 1, "release_latency": latency, "link_state_source": 2},
    }


def series(ctl: ControllerFMU, scenario, extra: dict, n_throws: int, seed: int) -> np.ndarray:
    """(predicted, measured) target error of n_throws throws, estimates carried over; NaN rows for
    a refused throw (the next throw starts from the same estimates)."""
    params = scenario.controller_parameters({"mode": 2, **extra})
    out = []
    for i in range(n_throws):
        try:
            result = master.run_throw(ctl, make_plant(scenario, seed, i), params, record=False)
        except ThrowRefused:
            out.append((math.nan, math.nan))
            continue
        out.append((result.predicted_error, result.target_error))
        params.update({f"{k}_0": v for k, v in result.final_estimates.items()})
    return np.array(out)


def figures(e: np.ndarray) -> tuple[float, float, float, int, int]:
    """mean |e|, std e, mean |pred - meas| over the throws that reached the plane; refused, missed."""
    pred, meas = e[:, 0], e[:, 1]
    refused = int(np.sum(np.isnan(pred)))
    ok = np.isfinite(meas)
    missed = int(np.sum(~ok)) - refused
    if ok.sum() < 2:
        return math.nan, math.nan, math.nan, refused, missed
    return (float(np.mean(np.abs(meas[ok]))), float(np.std(meas[ok], ddof=1)),
            float(np.mean(np.abs(pred[ok] - meas[ok]))), refused, missed)


def cells(runs: list[np.ndarray]) -> str:
    per_seed = np.array([figures(e) for e in runs])
    mean = np.nanmean(per_seed[:, :3], axis=0) if np.isfinite(per_seed[:, :3]).any() else [math.nan] * 3
    refused, missed = int(per_seed[:, 3].sum()), int(per_seed[:, 4].sum())
    note = ", ".join(s for s in (f"{refused} refused" if refused else "", f"{missed} missed" if missed else "") if s)
    text = " | ".join("-" if not math.isfinite(v) else f"{v:.4f}" for v in mean)
    return f"{text} | {note}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--throws", type=int, default=10)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1], help="seeds of the disturbance (default 1)")
    parser.add_argument("--nearest-sample", action="store_true",
                        help="release on the sample nearest the plan (51 samples) instead of the paper's 54")
    parser.add_argument("--fmu", type=Path, default=None, help="controller FMU (default: built from the sources)")
    args = parser.parse_args(argv)
    if not 2 <= args.throws <= 1000:
        parser.error(f"--throws {args.throws}: allowed 2 .. 1000")
    if args.fmu is None:
        from cosim.fmus import build_fmu
        args.fmu = build_fmu()
    t0 = time.perf_counter()
    head = " | ".join(f"{law}: mean abs(e) (m) | std e (m) | mean abs(pred - meas) (m) | refused" for law in LAWS)
    lines = [f"| scenario / predictor | {head} |", "|---|" + "---|" * (4 * len(LAWS))]
    n = 0
    with ControllerFMU(args.fmu, instance_name="ablation") as ctl:
        for title, (tables, latency) in SCENARIOS.items():
            if args.nearest_sample:
                controller = {**tables.get("controller", {}), "release_on_grid": 1, "t_r_target": 0.0}
                tables = {**tables, "controller": controller}
            scenario = load_scenario(overrides=tables)
            lines.append(f"| **{title}** |" + " |" * (4 * len(LAWS)))
            for name, extra in configurations(latency).items():
                row = []
                for law in LAWS.values():
                    runs = [series(ctl, scenario, {**law, **extra}, args.throws, s) for s in args.seeds]
                    n += sum(len(e) for e in runs)
                    row.append(cells(runs))
                lines.append(f"| {name} | " + " | ".join(row) + " |")
    print("\n".join(lines))
    print(f"\n{n} throws in {time.perf_counter() - t0:.1f} s (seeds {', '.join(map(str, args.seeds))}, "
          f"{args.throws} throws per row and law, release at {51 if args.nearest_sample else 54} samples)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
