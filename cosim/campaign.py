"""Campaigns: many throws over plants, disturbances and designs (`cosim campaign`), the points
and settings of a campaign file (cosim.campaign_file) run into a run folder (cosim.store):
results.parquet (one row per throw), summary.csv (per point and controller), campaign.toml (the
complete settings), the maps of a 1- or 2-key grid and report.html."""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from cosim.campaign_file import CampaignSpec, campaign_series, campaign_toml, point_tables
from cosim.executor import run_to_folder
from cosim.figures import campaign_maps, preload
from cosim.files import write_text
from cosim.report import campaign_report
from cosim.scenario import load_scenario
from cosim.store import RunFolder, campaign_trace_path, write_parquet
from cosim.tables import summarise, summary_csv
from cosim.trace import ThrowResult

OUTPUTS = ("results.parquet", "summary.csv", "figures", "traces", "report.html")


@dataclass
class CampaignResult:
    folder: Path
    spec: CampaignSpec
    rows: list
    summary: list
    complete: bool
    figures: list = field(default_factory=list)


def write_reports(folder: Path, rows, spec: CampaignSpec, point_scenario=None) -> tuple[list, list, list]:
    """results.parquet, summary.csv, the maps (figures/) and, last, report.html (cosim.report) from
    the rows written so far. point_scenario(i): the scenario of point i (the geometry of the flight
    paths drawn from the traces)."""
    order = {c: i for i, c in enumerate(spec.controllers)}
    rows = sorted(rows, key=lambda r: (r["point"], order.get(r["controller"], 99), r["throw"]))
    if rows:
        write_parquet(rows, folder / "results.parquet")
    summ = summarise(rows, spec)
    write_text(folder / "summary.csv", summary_csv(summ, spec))
    figs = campaign_maps(summ, spec, folder / "figures")
    campaign_report(folder, rows, spec, figs, point_scenario or _point_scenarios(folder, spec))
    return rows, summ, figs


def _point_scenarios(folder: Path, spec: CampaignSpec):
    """point -> its scenario, from the folder's campaign.toml (loaded when first asked, kept)."""
    cache = {}

    def of(i: int):
        if i not in cache:
            data = tomllib.loads((Path(folder) / "campaign.toml").read_text())
            data.pop("campaign", None)
            base = load_scenario(overrides=data)
            cache[i] = load_scenario(overrides=point_tables(base.tables(), spec.points[i]))
        return cache[i]
    return of


def run(spec: CampaignSpec, base, per_point: list, fmu_path: Path, out: Path, *, workers: int | None = None,
        scheduler: str | None = None, resume: bool = False, force: bool = False,
        progress: bool = True) -> CampaignResult:
    import os
    out = Path(out)
    workers = workers or os.cpu_count() or 1
    series = campaign_series(spec)
    folder = RunFolder(out, resume=resume, force=force, outputs=OUTPUTS, settings_name="campaign.toml")

    def keep_trace(s, res):
        columns, units, data = res.trace
        path = campaign_trace_path(out, s.point, s.controller, res.row["throw"])
        path.parent.mkdir(exist_ok=True)
        ThrowResult(columns, units, data, math.nan, math.nan, math.nan).write_csv(path)

    scenarios = {}

    def point_scenario(i):
        if i not in scenarios:
            scenarios[i] = load_scenario(overrides=per_point[i])
        return scenarios[i]

    _, (rows, summ, figs) = run_to_folder(
        folder, campaign_toml(spec, base), series, lambda point: per_point[point], fmu_path,
        report=lambda rows: write_reports(out, rows, spec, point_scenario), what="campaign", workers=workers,
        scheduler=scheduler, t_max=base.experiment.t_max, on_result=keep_trace if spec.traces else None,
        progress=progress, on_error="record", prepare=preload)
    return CampaignResult(out, spec, rows, summ, True, figs)
