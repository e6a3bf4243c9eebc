#!/usr/bin/env python3
"""The prediction on a cheaper robot's sensing: encoders much coarser and noisier than the paper
robot's ([disturbance] encoder_counts_per_rev, encoder_noise_rad of the disturbed throws; the paper
robot's 2^17 counts and 10 urad), the proposed controller told nothing of it. Three ways to get
the rates (docs/design.md section 6.7): the FMU's default (rate_estimate = 2: the measured rates
until they scatter about the rate filter's by more than rate_noise_max, then the filter's and the
predictions from the motor encoders, the finding carried to the next throw), the measured rates
throughout (rate_estimate = 0, the paper's), and the filter from the first sample with the
encoders' angle standard deviation told (rate_estimate = 1, link_state_source = 0: what a user
who knows the encoders could set). Carried series of 10 throws per seed, the experiment's
disturbance; mean |e| over the 10 throws and over throws 6-10, and how many throws found the
encoders coarse (trust_flags bit 128).

    python studies/cheap_encoders.py [--seeds 1-4]
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from cosim import api  # noqa: E402
from cosim.scenario import parse_seeds  # noqa: E402

SENSING = {"2^17 counts, 10 urad (the paper robot)": {"encoder_counts_per_rev": 2 ** 17, "encoder_noise_rad": 1e-5},
           "2^14 counts, 10 urad": {"encoder_counts_per_rev": 2 ** 14, "encoder_noise_rad": 1e-5},
           "2^12 counts": {"encoder_counts_per_rev": 2 ** 12, "encoder_noise_rad": 0.0},
           "2^12 counts + 0.5 mrad noise": {"encoder_counts_per_rev": 2 ** 12, "encoder_noise_rad": 5e-4},
           "2^17 counts + 0.5 mrad noise": {"encoder_counts_per_rev": 2 ** 17, "encoder_noise_rad": 5e-4}}
MODES = ("default (rate_estimate = 2)", "measured rates (rate_estimate = 0)", "filter, told (rate_estimate = 1)")
COARSE_BIT = 128


def angle_sd(plant: dict) -> float:
    """The standard deviation of an encoder reading: the quantisation's (a count / sqrt(12)) and the
    noise's; what the controller is told in the third mode (rate_estimate_angle_sd)."""
    return float(np.hypot(2 * np.pi / plant["encoder_counts_per_rev"] / np.sqrt(12), plant["encoder_noise_rad"]))


def mode_parameters(mode: str, plant: dict) -> dict:
    if mode == MODES[0]:
        return {}
    if mode == MODES[1]:
        return {"rate_estimate": 0}
    return {"rate_estimate": 1, "link_state_source": 0, "rate_estimate_angle_sd": angle_sd(plant)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument("--seeds", default="1-4")
    args = ap.parse_args()
    seeds = parse_seeds(args.seeds)
    print(f"proposed controller, 10 carried throws per seed, seeds {args.seeds}: mean |e| 1-10 / 6-10 (mm), "
          "throws found coarse")
    for sense, plant in SENSING.items():
        for mode in MODES:
            e, late, coarse = [], [], 0
            for seed in seeds:
                rs = api.simulate_throws({"disturbance": plant, "experiment": {"seed": seed}}, "proposed", throws=10,
                                         throw_index=0, parameters=mode_parameters(mode, plant))
                errs = [abs(r.target_error) for r in rs]
                e += errs
                late += errs[5:]
                coarse += sum(1 for r in rs if int(r.landing.get("trust_flags", 0)) & COARSE_BIT)
            print(f"  {sense:38s} {mode:36s} {1e3 * np.mean(e):6.1f} / {1e3 * np.mean(late):6.1f}   "
                  f"{coarse}/{len(e)}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
