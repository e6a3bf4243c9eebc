#!/usr/bin/env python3
"""The prediction on a cheaper robot's sensing: encoders much coarser and noisier than the paper
robot's ([disturbance] encoder_counts_per_rev, encoder_noise_rad of the disturbed throws; the paper
robot's 2^17 counts and 10 urad), the proposed controller at the FMU's defaults, told nothing of it; with the belt
observer's state estimate (link_state_source = 1, the default: link angles and rates estimated
from the encoder angles) and without it (link_state_source = 0: the encoders' differenced rates,
low-passed by release_rate_filter). Carried series of 10 throws per seed, the experiment's
disturbance; mean |e| over the 10 throws and over throws 6-10.

    python studies/cheap_encoders.py [--seeds 1-3] [--told] [--raw]

--told tells the controller its encoders' angle standard deviation (rate_estimate_angle_sd, the
rate filter of the law: docs/design.md section 6.7); --raw runs the law on the drive's differenced
rates (rate_estimate = 0, as before the filter).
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
           "2^12 counts": {"encoder_counts_per_rev": 2 ** 12, "encoder_noise_rad": 0.0},
           "2^12 counts + 0.5 mrad noise": {"encoder_counts_per_rev": 2 ** 12, "encoder_noise_rad": 5e-4}}
ESTIMATION = {"observer state (default)": {}, "encoders differenced": {"link_state_source": 0}}


def angle_sd(plant: dict) -> float:
    """The standard deviation of an encoder reading: the quantisation's (a count / sqrt(12)) and the
    noise's; what the controller is told with --told (rate_estimate_angle_sd)."""
    return float(np.hypot(2 * np.pi / plant["encoder_counts_per_rev"] / np.sqrt(12), plant["encoder_noise_rad"]))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1-3")
    ap.add_argument("--told", action="store_true", help="tell the controller its encoders' angle standard "
                    "deviation (rate_estimate_angle_sd; default: the FMU's, the paper robot's)")
    ap.add_argument("--raw", action="store_true", help="the law on the drive's differenced rates "
                    "(rate_estimate = 0, as before the rate filter)")
    args = ap.parse_args()
    seeds = parse_seeds(args.seeds)
    print(f"proposed controller, 10 carried throws per seed, seeds {args.seeds}: mean |e| 1-10 / 6-10 (mm), refused")
    for sense, plant in SENSING.items():
        for est, params in ESTIMATION.items():
            e, late, refused = [], [], 0
            for seed in seeds:
                told = {"rate_estimate_angle_sd": angle_sd(plant)} if args.told else {}
                raw = {"rate_estimate": 0} if args.raw else {}
                rs = api.simulate_throws({"disturbance": plant, "experiment": {"seed": seed}}, "proposed", throws=10,
                                         throw_index=0, parameters={**params, **told, **raw})
                errs = [abs(r.target_error) for r in rs]
                e += errs
                late += errs[5:]
            print(f"  {sense:38s} {est:26s} {1e3 * np.mean(e):6.1f} / {1e3 * np.mean(late):6.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
