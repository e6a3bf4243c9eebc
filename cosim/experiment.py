"""The paper experiment (Sec. 5) as a campaign of one point: n throws with the nominal compensator
and the planned release time, n with the paper's proposed controller exactly as published, and n
with our proposed controller (the paper's plus the extensions that are on by default), estimates
carried from throw to throw. Writes Table 1, Fig. 9, the traces and the rows of every throw into
a run folder (cosim.store), throw by throw, so an interrupted experiment loses nothing and resumes.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from cosim.executor import run_to_folder
from cosim.figures import fig9, preload
from cosim.files import write_text
from cosim.presets import PRESETS
from cosim.report import experiment_report
from cosim.store import RunFolder, seed_folder, trace_path, write_parquet
from cosim.tables import (SERIES, fig9_key, over_seeds_csv, over_seeds_markdown, per_seed_csv, sorted_rows, summary,
                          table1_csv, table1_markdown)
from cosim.tasks import Series
from cosim.trace import ThrowResult, read_trace

OUTPUTS = ("traces", "table1.md", "table1.csv", "summary.json", "fig9.png", "results.parquet", "errors.png",
           "flights.png", "report.html", "seeds", "seeds.csv", "over_seeds.csv", "over_seeds.md")


def experiment_series(scenario, names=SERIES) -> list[Series]:
    """One series per controller and seed (a point per seed): throw i of every controller of a seed
    sees the same disturbance, and a seed's series are those of a run with that seed alone."""
    return [Series(point=i, controller=name, preset=dict(PRESETS[name]), seed=seed,
                   n_throws=scenario.experiment.n_throws, record=True)
            for i, seed in enumerate(scenario.experiment.seed_list) for name in names]


def trace_of(folder: Path, scenario, controller: str, throw: int, seed: int) -> Path:
    """The trace of a throw: traces/X.csv with one seed, traces/seed_<seed>/X.csv with several."""
    return trace_path(folder, controller, throw, None if len(scenario.experiment.seed_list) == 1 else seed)


@dataclass
class ExperimentResult:
    """What an experiment run left in its folder: the rows of the finished throws (sorted by
    controller and throw), whether the run is complete, and its summary."""
    folder: Path
    rows: list
    complete: bool
    summary: dict

    def series(self, name: str, seed: int | None = None) -> list:
        """The rows of one controller (of one seed, if given)."""
        return [r for r in self.rows if r["controller"] == name and (seed is None or r["seed"] == seed)]

    @property
    def seeds(self) -> list[int]:
        return list(self.summary.get("seeds", []))

    def table1_markdown(self, seed: int | None = None) -> str:
        """Table 1 of a seed (default: the first)."""
        seed = self.seeds[0] if seed is None and self.seeds else seed
        return table1_markdown([r for r in self.rows if seed is None or r["seed"] == seed], self.n_throws)

    def over_seeds_markdown(self) -> str:
        """The table over the seeds (tables.over_seeds_markdown)."""
        return over_seeds_markdown(self.summary)

    @property
    def n_throws(self) -> int:
        return self.summary.get("n_throws", 0)


def write_reports(folder: Path, rows, scenario, names=SERIES) -> dict:
    """Table 1 (markdown, CSV) of the first seed, summary.json, results.parquet, Fig. 9 and, last,
    report.html (with errors.png and flights.png; cosim.report) from the rows written so far; with
    several seeds also each seed's Table 1 in seeds/<seed>/ and the tables over the seeds
    (over_seeds.md, over_seeds.csv, seeds.csv)."""
    folder = Path(folder)
    rows = sorted_rows(rows)
    n = scenario.experiment.n_throws
    seeds = scenario.experiment.seed_list
    first = [r for r in rows if r["seed"] == seeds[0]]
    _write_table1(folder, first, n)
    summ = summary(rows, scenario.source, n, names)
    write_text(folder / "summary.json", json.dumps(summ, indent=2) + "\n")
    if len(seeds) > 1:
        for seed in seeds:
            _write_table1(seed_folder(folder, seed), [r for r in rows if r["seed"] == seed], n)
        write_text(folder / "seeds.csv", per_seed_csv(summ, names))
        write_text(folder / "over_seeds.csv", over_seeds_csv(summ, names))
        write_text(folder / "over_seeds.md", f"# The experiment over seeds {', '.join(map(str, seeds))}\n\n"
                   + over_seeds_markdown(summ, names))
    if rows:
        write_parquet(rows, folder / "results.parquet")
    shown = fig9_key(first)
    if shown is not None and trace_of(folder, scenario, "proposed", shown["throw"], seeds[0]).is_file():
        trace = read_trace(trace_of(folder, scenario, "proposed", shown["throw"], seeds[0]))
        params = scenario.controller_parameters(PRESETS["proposed"])
        fig9(trace, shown, params, folder / "fig9.png")
    experiment_report(folder, rows, scenario, names, summ)
    return summ


def _write_table1(folder: Path, rows, n: int) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    write_text(folder / "table1.csv", table1_csv(rows, n))
    write_text(folder / "table1.md", "# Table 1: target error per throw (e = y_e - y_hit)\n\n" + table1_markdown(rows, n))


def run(scenario, fmu_path: Path, *, out: Path | None = None, resume: bool = False, force: bool = False,
        progress: bool = True, workers: int = 1, scheduler: str | None = None, names=SERIES) -> ExperimentResult:
    """Run (or resume) the experiment into its folder; returns what the folder holds. Interrupted
    (SIGINT/SIGTERM: cosim.executor.RunInterrupted) or failed runs leave a valid folder marked
    "interrupted"/"failed" with every finished throw and the reports of those, then re-raise."""
    out = Path(out or scenario.experiment.out)
    series = experiment_series(scenario, names)
    tables = scenario.tables()

    def keep_trace(s, res):
        columns, units, data = res.trace
        path = trace_of(out, scenario, s.controller, res.row["throw"], s.seed)
        path.parent.mkdir(parents=True, exist_ok=True)
        ThrowResult(columns, units, data, math.nan, math.nan, math.nan).write_csv(path)

    def report(f):
        rows = f.rows(rank=names)
        return rows, write_reports(out, rows, scenario, names)

    folder = RunFolder(out, resume=resume, force=force, outputs=OUTPUTS)
    _, (rows, summ) = run_to_folder(folder, scenario.to_toml(), series, lambda point: tables, fmu_path,
                                    report=report, what="experiment", workers=workers, scheduler=scheduler,
                                    t_max=scenario.experiment.t_max, on_result=keep_trace, progress=progress,
                                    prepare=preload)
    return ExperimentResult(out, sorted_rows(rows), True, summ)
