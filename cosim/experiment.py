"""One throw and the paper experiment (Sec. 5): 10 throws with the nominal compensator and the
planned release time, then 10 with the proposed controller (adaptation + release-time
modification), estimates carried from throw to throw. Writes traces, Table 1 and Fig. 9."""
from __future__ import annotations

import csv
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cosim import master
from cosim.master import ControllerFMU, ThrowResult
from cosim.scenario import Scenario, check_with_fmu, load_scenario

MODES = {"nominal": 0, "adaptive": 1, "proposed": 2}
# Table 1 of the paper: nominal measured; proposed predicted, measured (m)
PAPER_TABLE1 = {
    "nominal_release": 0.324, "proposed_release": 0.312,
    "nominal": [-0.210, -0.375, -0.185, -0.185, -0.255, -0.335, -0.250, -0.265, -0.373, -0.455],
    "proposed_predicted": [-0.305, -0.108, -0.161, -0.123, -0.295, -0.046, -0.175, -0.206, -0.201, -0.250],
    "proposed_measured": [-0.085, -0.120, -0.085, -0.133, -0.065, -0.165, -0.165, -0.250, -0.150, -0.235],
}


def mean_std(values) -> tuple[float, float]:
    """Mean and sample standard deviation (ddof = 1), ignoring NaN (throws that missed the plane)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return math.nan, math.nan
    return float(v.mean()), float(v.std(ddof=1)) if len(v) > 1 else 0.0


class Progress:
    """A one-line progress bar on stderr (silent when not a terminal unless forced)."""

    def __init__(self, total: int, enabled: bool = True, width: int = 30):
        self.total, self.done, self.width = total, 0, width
        self.enabled = enabled
        self.t0 = time.perf_counter()

    def update(self, label: str):
        self.done += 1
        if not self.enabled:
            return
        filled = int(self.width * self.done / self.total)
        elapsed = time.perf_counter() - self.t0
        sys.stderr.write(f"\r[{'#' * filled}{'.' * (self.width - filled)}] {self.done}/{self.total} "
                         f"{label:<28} {elapsed:6.1f} s")
        if self.done == self.total:
            sys.stderr.write("\n")
        sys.stderr.flush()


def make_plant(scenario: Scenario, throw_index: int | None):
    """The plant for one throw: the scenario's config with the seeded disturbance of throw
    `throw_index` (None: undisturbed). Throw i of every controller sees the same realisation,
    so the comparison between controllers is paired."""
    from plant import ArmPlant
    if throw_index is None:
        return ArmPlant(scenario.plant)
    rng = np.random.default_rng([scenario.experiment.seed, throw_index])
    return ArmPlant(scenario.disturbance.sample(rng).apply(scenario.plant))


@dataclass
class ThrowRecord:
    controller: str
    index: int
    result: ThrowResult
    params: dict = field(default_factory=dict)


class ExperimentInterrupted(RuntimeError):
    """A throw failed; `results` holds the throws completed before it."""

    def __init__(self, message: str, results: dict):
        super().__init__(message)
        self.results = results


def run_series(scenario: Scenario, controller: ControllerFMU, name: str, *, progress: Progress | None = None,
               record: bool = True, into: list | None = None) -> list[ThrowRecord]:
    """`n_throws` throws of one controller; the proposed/adaptive ones carry their estimates over.
    Each finished throw is appended to `into` at once, so a later failure loses nothing before it."""
    mode = MODES[name]
    params = scenario.controller_parameters(mode)
    records = [] if into is None else into
    for i in range(scenario.experiment.n_throws):
        plant = make_plant(scenario, i)
        result = master.run_throw(controller, plant, params, t_max=scenario.experiment.t_max, record=record)
        records.append(ThrowRecord(name, i + 1, result, dict(params)))
        if mode != 0:
            params = dict(params)
            params.update({f"{k}_0": v for k, v in result.final_estimates.items()})
        if progress:
            progress.update(f"{name} throw {i + 1}")
    return records


def paper_experiment(scenario: Scenario | None = None, *, progress: bool = True, record: bool = True,
                     fmi_version: int = 2):
    """The experiment of Sec. 5: returns {"nominal": [...], "proposed": [...]} ThrowRecords.
    fmi_version: run the controller as its FMI 2.0 or its FMI 3.0 FMU (same sources)."""
    from cosim.fmu import build_fmu
    scenario = scenario or load_scenario()
    bar = Progress(2 * scenario.experiment.n_throws, enabled=progress)
    results = {"nominal": [], "proposed": []}
    with ControllerFMU(build_fmu(fmi_version=fmi_version)) as controller:
        for name in results:
            try:
                run_series(scenario, controller, name, progress=bar, record=record, into=results[name])
            except (RuntimeError, ValueError) as exc:
                raise ExperimentInterrupted(f"{name} throw {len(results[name]) + 1} failed: {exc}", results) from exc
    return results


# --- reports -------------------------------------------------------------------------------------
TABLE1_FIELDS = ("no", "nominal_release_s", "nominal_measured_m", "proposed_release_s",
                 "proposed_predicted_m", "proposed_measured_m")


def table1_rows(results) -> list[dict]:
    """One row per throw number; a throw that was not run (an interrupted experiment) is NaN."""
    from itertools import zip_longest
    rows = []
    for i, (nom, pro) in enumerate(zip_longest(results["nominal"], results["proposed"])):
        nan = math.nan
        rows.append({"no": i + 1,
                     "nominal_release_s": nom.result.release_time if nom else nan,
                     "nominal_measured_m": nom.result.target_error if nom else nan,
                     "proposed_release_s": pro.result.release_time if pro else nan,
                     "proposed_predicted_m": pro.result.predicted_error if pro else nan,
                     "proposed_measured_m": pro.result.target_error if pro else nan})
    return rows


def _fmt(v, digits=3):
    return "miss" if not np.isfinite(v) else f"{v:+.{digits}f}"


def table1_markdown(results) -> str:
    rows = table1_rows(results)
    out = ["| No. | Nominal release (s) | Nominal measured (m) | Proposed release (s) | Proposed predicted (m) "
           "| Proposed measured (m) |", "|---|---|---|---|---|---|"]
    for r in rows:
        nom = (f"{r['nominal_release_s']:.3f} | {_fmt(r['nominal_measured_m'])}"
               if np.isfinite(r["nominal_release_s"]) else "not run | not run")
        pro = (f"{r['proposed_release_s']:.3f} | {_fmt(r['proposed_predicted_m'])} | {_fmt(r['proposed_measured_m'])}"
               if np.isfinite(r["proposed_release_s"]) else "not run | not run | not run")
        out.append(f"| {r['no']} | {nom} | {pro} |")

    def ms(key):
        m, s = mean_std([r[key] for r in rows])
        return f"{m:+.3f} ± {s:.3f}"
    out.append(f"| mean ± std | {mean_std([r['nominal_release_s'] for r in rows])[0]:.3f} | {ms('nominal_measured_m')} | "
               f"{mean_std([r['proposed_release_s'] for r in rows])[0]:.3f} | {ms('proposed_predicted_m')} | "
               f"{ms('proposed_measured_m')} |")
    p = PAPER_TABLE1
    pm = {k: mean_std(p[k]) for k in ("nominal", "proposed_predicted", "proposed_measured")}
    out.append(f"| paper | {p['nominal_release']:.3f} | {pm['nominal'][0]:+.2f} ± {pm['nominal'][1]:.2f} | "
               f"{p['proposed_release']:.3f} | {pm['proposed_predicted'][0]:+.2f} ± {pm['proposed_predicted'][1]:.2f} | "
               f"{pm['proposed_measured'][0]:+.2f} ± {pm['proposed_measured'][1]:.2f} |")
    return "\n".join(out) + "\n"


def fig9_throw(results):
    """The proposed throw that Fig. 9 shows: the first whose release time was modified (as in the
    paper's figure), else the first one."""
    pro = [r for r in results.get("proposed", []) if len(r.result.data)]
    for rec in pro:
        if abs(rec.result.release_time - rec.result.planned_release_time) > 1e-9:
            return rec
    return pro[0] if pro else None


def write_reports(results, scenario: Scenario, out: Path) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    (out / "traces").mkdir(exist_ok=True)
    (out / "settings.toml").write_text(scenario.to_toml())
    for series in results.values():
        for rec in series:
            if len(rec.result.data):
                rec.result.write_csv(out / "traces" / f"{rec.controller}_{rec.index:02d}.csv")
    rows = table1_rows(results)
    with open(out / "table1.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=TABLE1_FIELDS)
        w.writeheader()
        w.writerows(rows)
    md = table1_markdown(results)
    (out / "table1.md").write_text("# Table 1: target error per throw (e = y_e - y_hit)\n\n" + md)
    summary = {"settings": scenario.source, "throws": []}
    for series in results.values():
        for rec in series:
            r = rec.result
            summary["throws"].append({"controller": rec.controller, "no": rec.index,
                                      "planned_release_s": r.planned_release_time, "release_s": r.release_time,
                                      "predicted_error_m": r.predicted_error, "target_error_m": r.target_error,
                                      "flight": r.flight, "final_estimates": r.final_estimates,
                                      "t_c_s": rec.params.get("t_c")})
    for key, series in (("nominal", "nominal"), ("proposed", "proposed")):
        m, s = mean_std([rec.result.target_error for rec in results[series]])
        summary[f"{key}_mean_m"], summary[f"{key}_std_m"] = m, s
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    shown = fig9_throw(results)
    if shown is not None:
        from cosim.figures import fig9
        fig9(shown, out / "fig9.png")
    return summary


# --- command line ------------------------------------------------------------------------------
def _common(parser):
    parser.add_argument("--config", metavar="TOML", help="scenario file; keys not given keep the paper defaults")
    parser.add_argument("--seed", type=int, help="seed of the disturbance model (overrides [experiment] seed)")
    parser.add_argument("--out", help="output folder (overrides [experiment] out)")
    parser.add_argument("--fmi", type=int, choices=(2, 3), default=2,
                        help="run the controller FMU for FMI 2.0 (fmus/ThrowController.fmu) or 3.0 (ThrowController3.fmu)")


def _load(args) -> Scenario:
    from fmpy import read_model_description
    from cosim.fmu import build_fmu
    fmu = build_fmu(fmi_version=args.fmi)
    scenario = load_scenario(args.config, model_description=read_model_description(str(fmu)))
    if args.seed is not None:
        scenario.experiment.seed = args.seed
        scenario.experiment.__post_init__()
    if args.out is not None:
        scenario.experiment.out = args.out
    check_with_fmu(scenario, fmu)
    return scenario


def configure_experiment(parser):
    _common(parser)
    parser.add_argument("--throws", type=int, help="throws per controller (default 10, the paper's)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run_experiment(args) -> int:
    scenario = _load(args)
    if args.throws is not None:
        scenario.experiment.n_throws = args.throws
        scenario.experiment.__post_init__()
    t0 = time.perf_counter()
    out = Path(scenario.experiment.out)
    try:
        results = paper_experiment(scenario, progress=not args.no_progress, fmi_version=args.fmi)
    except ExperimentInterrupted as exc:
        done = sum(map(len, exc.results.values()))
        if done:
            write_reports(exc.results, scenario, out)
        raise RuntimeError(f"{exc}\n  the {done} throws done before it are written to {out}/") from None
    write_reports(results, scenario, out)
    print(table1_markdown(results))
    print(f"{2 * scenario.experiment.n_throws} throws in {time.perf_counter() - t0:.1f} s; "
          f"Table 1, Fig. 9, traces and settings in {out}/")
    return 0


def configure_throw(parser):
    _common(parser)
    parser.add_argument("--controller", choices=list(MODES), default="proposed",
                        help="nominal compensator, adaptive only, or proposed (adaptive + release modification)")
    parser.add_argument("--throw-index", type=int, default=None,
                        help="use the disturbance realisation of this throw (default: undisturbed)")
    parser.add_argument("--trace", metavar="CSV", help="trace file (default OUT/throw.csv)")


def run_throw_cli(args) -> int:
    scenario = _load(args)
    params = scenario.controller_parameters(MODES[args.controller])
    from cosim.fmu import build_fmu
    with ControllerFMU(build_fmu(fmi_version=args.fmi)) as controller:
        result = master.run_throw(controller, make_plant(scenario, args.throw_index), params, t_max=scenario.experiment.t_max)
    out = Path(scenario.experiment.out)
    out.mkdir(parents=True, exist_ok=True)
    trace = Path(args.trace) if args.trace else out / "throw.csv"
    result.write_csv(trace)
    f = result.flight
    print(f"controller {args.controller}: planned release {result.planned_release_time:.3f} s, "
          f"actual {result.release_time:.3f} s")
    if np.isfinite(result.target_error):
        print(f"target error e = y_e - y_hit: measured {result.target_error:+.4f} m, "
              f"predicted {result.predicted_error:+.4f} m")
    else:
        print(f"the object did not reach the mark plane: {f}")
    print(f"trace: {trace}")
    return 0


run_throw = run_throw_cli  # `cosim throw`
