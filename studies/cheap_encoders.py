#!/usr/bin/env python3
"""The prediction on a cheaper robot's sensing: encoders much coarser and noisier than the paper
robot's ([disturbance] encoder_counts_per_rev, encoder_noise_rad of the disturbed throws; the paper
robot's 2^17 counts and 10 urad), the proposed controller at the FMU's defaults, told nothing of it; with the belt
observer's state estimate (link_state_source = 1, the default: link angles and rates estimated
from the encoder angles) and without it (link_state_source = 0: the encoders' differenced rates,
low-passed by release_rate_filter). Carried series of 10 throws per seed, the experiment's
disturbance; mean |e| over the 10 throws and over throws 6-10.

    python studies/cheap_encoders.py [--seeds 1-3]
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

SENSING = {"2^17 counts, 10 urad (the paper robot)": {},
           "2^12 counts": {"encoder_counts_per_rev": 2 ** 12},
           "2^12 counts + 0.5 mrad noise": {"encoder_counts_per_rev": 2 ** 12, "encoder_noise_rad": 5e-4}}
ESTIMATION = {"observer state (default)": {}, "encoders differenced": {"link_state_source": 0}}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1-3")
    args = ap.parse_args()
    seeds = parse_seeds(args.seeds)
    print(f"proposed controller, 10 carried throws per seed, seeds {args.seeds}: mean |e| 1-10 / 6-10 (mm), refused")
    for sense, plant in SENSING.items():
        for est, params in ESTIMATION.items():
            e, late, refused = [], [], 0
            for seed in seeds:
                rs = api.simulate_throws({"disturbance": plant, "experiment": {"seed": seed}}, "proposed", throws=10,
                                         throw_index=0, parameters=params)
                errs = [abs(r.target_error) for r in rs]
                e += errs
                late += errs[5:]
            print(f"  {sense:38s} {est:26s} {1e3 * np.mean(e):6.1f} / {1e3 * np.mean(late):6.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
