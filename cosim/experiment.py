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
from cosim.figures import fig9
from cosim.files import write_text
from cosim.presets import PRESETS
from cosim.report import experiment_report
from cosim.store import RunFolder, trace_path, write_parquet
from cosim.tables import SERIES, fig9_key, sorted_rows, summary, table1_csv, table1_markdown
from cosim.tasks import Series
from cosim.trace import ThrowResult, read_trace

OUTPUTS = ("traces", "table1.md", "table1.csv", "summary.json", "fig9.png", "results.parquet", "errors.png",
           "flights.png", "report.html")


def experiment_series(scenario, names=SERIES) -> list[Series]:
    """One series per controller at the single point of the experiment (its seed is the
    experiment's seed, so throw i of every controller sees the same disturbance)."""
    return [Series(point=0, controller=name, preset=dict(PRESETS[name]), seed=scenario.experiment.seed,
                          n_throws=scenario.experiment.n_throws, record=True) for name in names]


@dataclass
class ExperimentResult:
    """What an experiment run left in its folder: the rows of the finished throws (sorted by
    controller and throw), whether the run is complete, and its summary."""
    folder: Path
    rows: list
    complete: bool
    summary: dict

    def series(self, name: str) -> list:
        return [r for r in self.rows if r["controller"] == name]

    def table1_markdown(self) -> str:
        return table1_markdown(self.rows, self.n_throws)

    @property
    def n_throws(self) -> int:
        return self.summary.get("n_throws", 0)


def write_reports(folder: Path, rows, scenario, names=SERIES) -> dict:
    """Table 1 (markdown, CSV), summary.json, results.parquet, Fig. 9 and, last, report.html (with
    errors.png and flights.png; cosim.report) from the rows written so far."""
    folder = Path(folder)
    rows = sorted_rows(rows)
    n = scenario.experiment.n_throws
    write_text(folder / "table1.csv", table1_csv(rows, n))
    write_text(folder / "table1.md", "# Table 1: target error per throw (e = y_e - y_hit)\n\n" + table1_markdown(rows, n))
    summ = summary(rows, scenario.source, n)
    write_text(folder / "summary.json", json.dumps(summ, indent=2) + "\n")
    if rows:
        write_parquet(rows, folder / "results.parquet")
    shown = fig9_key(rows)
    if shown is not None and trace_path(folder, "proposed", shown["throw"]).is_file():
        trace = read_trace(trace_path(folder, "proposed", shown["throw"]))
        params = scenario.controller_parameters(PRESETS["proposed"])
        fig9(trace, shown, params, folder / "fig9.png")
    experiment_report(folder, rows, scenario, names)
    return summ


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
        path = trace_path(out, s.controller, res.row["throw"])
        path.parent.mkdir(exist_ok=True)
        ThrowResult(columns, units, data, math.nan, math.nan, math.nan).write_csv(path)

    folder = RunFolder(out, resume=resume, force=force, outputs=OUTPUTS)
    rows, summ = run_to_folder(folder, scenario.to_toml(), series, lambda point: tables, fmu_path,
                                      report=lambda rows: write_reports(out, rows, scenario, names), what="experiment",
                                      workers=workers, scheduler=scheduler, t_max=scenario.experiment.t_max,
                                      on_result=keep_trace, progress=progress)
    return ExperimentResult(out, sorted_rows(rows), True, summ)
