"""Campaigns: many throws over plants, disturbances and designs (`cosim campaign`), the points
and settings of a campaign file (cosim.campaign_file) run into a run folder (cosim.store):
results.parquet (one row per throw), summary.csv (per point and controller), campaign.toml (the
complete settings), the maps of a 1- or 2-key grid and report.html. The reports are written from
the folder's rows streamed a chunk of whole points at a time, so a campaign of a million throws
needs no more memory for them than one of a thousand."""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from cosim.campaign_file import CampaignSpec, campaign_series, campaign_toml, point_tables
from cosim.executor import run_to_folder
from cosim.figures import MAX_PLOTTED_THROWS, campaign_maps, preload
from cosim.files import write_text
from cosim.report import MAX_TRACE_LINKS, campaign_report
from cosim.scenario import load_scenario
from cosim.store import RunFolder, campaign_trace_path, read_parquet, rows_table, write_parquet_tables
from cosim.tables import CampaignDigest, summary_csv
from cosim.trace import ThrowResult

OUTPUTS = ("results.parquet", "summary.csv", "figures", "traces", "report.html")


@dataclass
class CampaignResult:
    """What a campaign left in its folder: the number of rows, the summary per point and
    controller, the figures. `rows` reads results.parquet (every row; for campaigns whose rows
    fit in memory)."""
    folder: Path
    spec: CampaignSpec
    n_rows: int
    summary: list
    complete: bool
    figures: list = field(default_factory=list)

    @property
    def rows(self) -> list:
        path = self.folder / "results.parquet"
        return read_parquet(path) if path.is_file() else []


def write_reports(folder: Path, rows, spec: CampaignSpec, point_scenario=None) -> tuple:
    """results.parquet, summary.csv, the maps (figures/) and, last, report.html (cosim.report) from
    the rows written so far: `rows` a RunFolder, whose sorted tables of whole points are streamed
    (one at a time in memory: the Parquet file is written a row group per table, the summary and
    the report's figures gathered as they pass, CampaignDigest), or a list of rows.
    point_scenario(i): the scenario of point i (the geometry of the flight paths drawn from the
    traces). Returns (the digest, the summary, the figures)."""
    folder = Path(folder)
    if isinstance(rows, (list, tuple)):
        order = {c: i for i, c in enumerate(spec.controllers)}
        rows = sorted(rows, key=lambda r: (r["point"], order.get(r["controller"], 99), r["controller"], r["throw"]))
        tables = [rows_table(rows)] if rows else []
    else:
        tables = rows.tables(rank=spec.controllers)
    trace_of = (lambda p, c, t: campaign_trace_path(folder, p, c, t)) if spec.traces else None
    digest = CampaignDigest(spec, keep=MAX_PLOTTED_THROWS, trace_of=trace_of, keep_traces=MAX_TRACE_LINKS)

    def passing():
        for t in tables:
            digest.add(t)
            yield t
    if write_parquet_tables(passing(), folder / "results.parquet") is None:
        (folder / "results.parquet").unlink(missing_ok=True)
    summ = digest.summary()
    write_text(folder / "summary.csv", summary_csv(summ, spec))
    figs = campaign_maps(summ, spec, folder / "figures")
    campaign_report(folder, digest, spec, figs, point_scenario or _point_scenarios(folder, spec))
    return digest, summ, figs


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

    n_rows, (_, summ, figs) = run_to_folder(
        folder, campaign_toml(spec, base), series, lambda point: per_point[point], fmu_path,
        report=lambda f: write_reports(out, f, spec, point_scenario), what="campaign", workers=workers,
        scheduler=scheduler, t_max=base.experiment.t_max, on_result=keep_trace if spec.traces else None,
        progress=progress, on_error="record", prepare=preload)
    return CampaignResult(out, spec, n_rows, summ, True, figs)
