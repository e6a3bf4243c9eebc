#!/usr/bin/env python3
"""Long-run benchmark of the adaptive controller on the paper robot: N consecutive proposed throws
(default 1,000) with the estimates and the learnt landing state carried from throw to throw
(cosim.master.carried), the seeded disturbance of the paper experiment (throw i sees the
realisation of rng([seed, i])). Prints, per block of 100 throws, the mean |e|, the share within
5 cm, the mean learnt landing bias and how often the landing fell within 2 e_y_pred_sd of the
prediction, and checks:

- no throw refused (the carried estimates always give a plan the controller accepts);
- every estimate within its bounds in every sample of every throw (the robust law's projection:
  docs/design.md section 7; the bounds from the nominal model by the FMU's own rule);
- the learnt landing bias within +-landing_bias_max after every throw;
- the mean |e| of the last 100 throws no worse than that of the first 100.

    python benchmarks/bench_adaptation.py [--throws 1000] [--seed 1] [--paper-law] [--no-landing]

With --no-landing the FMU runs without landing feedback (landing_feedback = 0), for comparison.

With --paper-law the controller runs the paper's law exactly (adapt_robust = false), to show what
the robust law prevents (on seed 1 that law's throw 222 is refused). Exit status 1 when a check
fails."""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from cosim import master  # noqa: E402
from cosim.controller_fmu import ControllerError, ControllerFMU, ESTIMATES  # noqa: E402

FRICTION = ("D1", "F1", "D2", "F2")
BLOCK = 100


def fmu_start(controller: ControllerFMU, name: str, params: dict) -> float:
    """A parameter's value for this run: given in params, else the FMU's start value."""
    if name in params:
        return float(params[name])
    return float(controller.variables[name].start)


def bounds(nominal: dict, lo_rel: float, hi_rel: float) -> tuple[np.ndarray, np.ndarray]:
    """The FMU's default bounds (docs/design.md section 7) in ESTIMATES order."""
    lo, hi = [], []
    for name in ESTIMATES:
        nom = nominal[f"{name}_0"]
        friction = name.split("_")[1] in FRICTION
        lo.append(0.0 if friction else lo_rel * nom)
        hi.append(hi_rel * nom)
    return np.array(lo), np.array(hi)


def run(n_throws: int, seed: int, paper_law: bool, progress: bool = True, landing: bool = True) -> dict:
    from cosim.fmus import build_fmu
    from cosim.tasks import make_plant
    from cosim.scenario import load_scenario
    scenario = load_scenario(overrides={"experiment": {"seed": seed}})
    base = scenario.controller_parameters({"mode": 2, "adapt_robust": not paper_law,   # phi*_nom included
                                           "landing_feedback": int(landing)})
    nominal = scenario.nominal_estimates()
    params = dict(base)
    errors, refused, outside, lands = [], None, [], []
    t0 = time.perf_counter()
    with ControllerFMU(build_fmu()) as c:
        lo, hi = bounds(nominal, fmu_start(c, "adapt_bound_lo", base), fmu_start(c, "adapt_bound_hi", base))
        margin = fmu_start(c, "adapt_M_margin", base)
        bias_max = fmu_start(c, "landing_bias_max", base)
        for i in range(n_throws):
            try:
                r = master.run_throw(c, make_plant(scenario, seed, i), params, t_max=scenario.experiment.t_max)
            except ControllerError as exc:
                refused = (i + 1, str(exc).splitlines()[-1])
                break
            phi = np.column_stack([r.column(name) for name in ESTIMATES])
            tol = 1e-12 * np.maximum(np.abs(lo), np.abs(hi))
            bad = np.any((phi < lo - tol) | (phi > hi + tol), axis=1)
            m11, m22 = phi[:, 1], phi[:, 6]
            bad |= np.maximum(phi[:, 0] ** 2, phi[:, 5] ** 2) > (1.0 - margin) * m11 * m22 * (1 + 1e-12)
            if bad.any():
                outside.append((i + 1, int(np.argmax(bad))))
            errors.append(r.target_error)
            lands.append((r.landing["landing_bias"], r.landing["e_y_pred_sd"],
                          abs(r.target_error - r.predicted_error) <= 2.0 * r.landing["e_y_pred_sd"]))
            params = dict(base)
            params.update(master.carried(r))
            if progress and (i + 1) % BLOCK == 0:
                print(f"  {i + 1} throws, {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    return {"errors": np.array(errors), "refused": refused, "outside": outside,
            "landing": np.array(lands, dtype=float).reshape(-1, 3), "bias_max": bias_max,
            "final": dict(r.final_estimates) if errors else {}, "seconds": time.perf_counter() - t0}


def report(res: dict, n_throws: int, paper_law: bool) -> bool:
    e = res["errors"]
    law = "the paper's law (adapt_robust = false)" if paper_law else "the robust law (defaults)"
    print(f"{len(e)} of {n_throws} proposed throws with {law}, estimates carried, "
          f"{res['seconds']:.0f} s ({1000 * res['seconds'] / max(len(e), 1):.0f} ms per throw)")
    land = res["landing"]
    print("| throws | mean abs e (m) | share within 5 cm | mean landing_bias (m) | mean e_y_pred_sd (m) "
          "| landed within 2 sd |\n|---|---|---|---|---|---|")
    for a in range(0, len(e), BLOCK):
        block = e[a:a + BLOCK]
        ok = block[np.isfinite(block)]
        lb = land[a:a + BLOCK]
        print(f"| {a + 1}-{a + len(block)} | {np.abs(ok).mean():.4f} | {np.mean(np.abs(np.nan_to_num(block, nan=np.inf)) <= 0.05):.2f} "
              f"| {lb[:, 0].mean():+.4f} | {lb[:, 1].mean():.4f} | {lb[:, 2].mean():.2f} |")
    checks = [("no throw refused", res["refused"] is None,
               "" if res["refused"] is None else f"throw {res['refused'][0]}: {res['refused'][1]}"),
              ("every estimate within its bounds in every sample", not res["outside"],
               "" if not res["outside"] else f"{len(res['outside'])} throws, first: throw {res['outside'][0][0]} "
                                             f"sample {res['outside'][0][1]}"),
              ("the landing bias within +-landing_bias_max after every throw",
               bool(np.all(np.abs(land[:, 0]) <= res["bias_max"])),
               f"largest |landing_bias| {np.abs(land[:, 0]).max() if len(land) else 0.0:.4f} m")]
    if len(e) >= 2 * BLOCK:
        first, last = np.nanmean(np.abs(e[:BLOCK])), np.nanmean(np.abs(e[-BLOCK:]))
        checks.append(("mean |e| of the last 100 <= that of the first 100", last <= first,
                       f"{last:.4f} m vs {first:.4f} m"))
    print("final estimates: " + ", ".join(f"{k} {v:.4g}" for k, v in res["final"].items()))
    for name, ok, detail in checks:
        print(f"{'PASS' if ok else 'FAIL'}: {name}" + (f" ({detail})" if detail else ""))
    return all(ok for _, ok, _ in checks)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--throws", type=int, default=1000, help="consecutive proposed throws (default 1000)")
    ap.add_argument("--seed", type=int, default=1, help="seed of the disturbance model (default 1)")
    ap.add_argument("--paper-law", action="store_true", help="run the paper's law (adapt_robust = false)")
    ap.add_argument("--no-landing", action="store_true", help="no landing feedback (landing_feedback = 0)")
    args = ap.parse_args(argv)
    if not 1 <= args.throws <= 100_000:
        ap.error(f"--throws {args.throws}: allowed 1 .. 100000")
    res = run(args.throws, args.seed, args.paper_law, landing=not args.no_landing)
    return 0 if report(res, args.throws, args.paper_law) else 1


if __name__ == "__main__":
    sys.exit(main())
