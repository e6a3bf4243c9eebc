"""The paper experiment (Sec. 5) as a campaign of one point: n throws with the nominal compensator
and the planned release time, n with the paper's proposed controller exactly as published, and n
with our proposed controller (the paper's plus the extensions that are on by default), estimates
carried from throw to throw. Writes Table 1, Fig. 9, the traces and the rows of every throw into
a run folder (cosim.runs), throw by throw, so an interrupted experiment loses nothing and resumes.
"""
from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cosim import runner
from cosim.runs import RunFolder, write_text

SERIES = ("nominal", "paper", "proposed")
LABELS = {"nominal": "Nominal", "paper": "Paper's proposed", "proposed": "Proposed (ours)"}
OUTPUTS = ("traces", "table1.md", "table1.csv", "summary.json", "fig9.png", "results.parquet", "errors.png",
           "flights.png", "report.html")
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


def experiment_series(scenario, names=SERIES) -> list[runner.Series]:
    """One series per controller at the single point of the experiment (its seed is the
    experiment's seed, so throw i of every controller sees the same disturbance)."""
    return [runner.Series(point=0, controller=name, preset=dict(runner.PRESETS[name]), seed=scenario.experiment.seed,
                          n_throws=scenario.experiment.n_throws, record=True) for name in names]


def trace_path(folder: Path, controller: str, throw: int) -> Path:
    return Path(folder) / "traces" / f"{controller}_{throw + 1:02d}.csv"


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


# --- reports ---------------------------------------------------------------------------------------
def sorted_rows(rows) -> list:
    order = {name: i for i, name in enumerate(SERIES)}
    return sorted(rows, key=lambda r: (r["point"], order.get(r["controller"], 99), r["controller"], r["throw"]))


def table1_rows(rows, n_throws: int) -> list[dict]:
    """One row per throw number; a throw that was not run (an interrupted experiment) is NaN."""
    by = {(r["controller"], r["throw"]): r for r in rows}
    out = []
    for i in range(n_throws):
        row = {"no": i + 1}
        for name in SERIES:
            r = by.get((name, i))
            row[f"{name}_release_s"] = r["release_s"] if r else math.nan
            row[f"{name}_predicted_m"] = r["predicted_error_m"] if r else math.nan
            row[f"{name}_measured_m"] = r["target_error_m"] if r else math.nan
            row[f"{name}_status"] = r["flight_status"] if r else "not run"
        out.append(row)
    return out


def _fmt(v, digits=3):
    return "miss" if not np.isfinite(v) else f"{v:+.{digits}f}"


def _ms(values) -> str:
    m, s = mean_std(values)
    return "n/a" if not np.isfinite(m) else f"{m:+.3f} ± {s:.3f}"


def table1_markdown(rows, n_throws: int) -> str:
    """Table 1 beside the paper's figures: release time, predicted and measured target error of
    each controller per throw, mean ± sample std, and the paper's row."""
    t = table1_rows(rows, n_throws)
    head = ["No."]
    for name in SERIES:
        head += [f"{LABELS[name]} release (s)"] + ([] if name == "nominal" else [f"{LABELS[name]} predicted (m)"]) \
            + [f"{LABELS[name]} measured (m)"]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def cells(r, name):
        if r[f"{name}_status"] == "refused":
            return ["refused"] * (2 if name == "nominal" else 3)
        if not np.isfinite(r[f"{name}_release_s"]):
            return ["not run"] * (2 if name == "nominal" else 3)
        c = [f"{r[f'{name}_release_s']:.4f}"]
        if name != "nominal":
            c.append(_fmt(r[f"{name}_predicted_m"]))
        return c + [_fmt(r[f"{name}_measured_m"])]

    for r in t:
        out.append("| " + " | ".join([str(r["no"])] + sum((cells(r, n) for n in SERIES), [])) + " |")
    mean = ["mean ± std"]
    for name in SERIES:
        mean.append(f"{mean_std([r[f'{name}_release_s'] for r in t])[0]:.4f}")
        if name != "nominal":
            mean.append(_ms([r[f"{name}_predicted_m"] for r in t]))
        mean.append(_ms([r[f"{name}_measured_m"] for r in t]))
    out.append("| " + " | ".join(mean) + " |")
    p = PAPER_TABLE1
    pm = {k: mean_std(p[k]) for k in ("nominal", "proposed_predicted", "proposed_measured")}
    paper = ["paper", f"{p['nominal_release']:.3f}", f"{pm['nominal'][0]:+.2f} ± {pm['nominal'][1]:.2f}",
             f"{p['proposed_release']:.3f}", f"{pm['proposed_predicted'][0]:+.2f} ± {pm['proposed_predicted'][1]:.2f}",
             f"{pm['proposed_measured'][0]:+.2f} ± {pm['proposed_measured'][1]:.2f}", "", "", ""]
    out.append("| " + " | ".join(paper) + " |")
    return "\n".join(out) + "\n"


def table1_csv(rows, n_throws: int) -> str:
    t = table1_rows(rows, n_throws)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(t[0]) if t else ["no"], lineterminator="\n")
    w.writeheader()
    w.writerows(t)
    return buf.getvalue()


def summary(rows, scenario_source: str, n_throws: int) -> dict:
    """Deterministic (a function of the rows only), so an interrupted and resumed run gives the
    same bytes as an uninterrupted one."""
    s = {"settings": "settings.toml", "n_throws": n_throws, "throws": []}
    for r in rows:
        s["throws"].append({k: v for k, v in r.items() if k not in ("point", "seed")})
    for name in SERIES:
        m, sd = mean_std([r["target_error_m"] for r in rows if r["controller"] == name])
        a = [abs(r["target_error_m"]) for r in rows if r["controller"] == name]
        s[f"{name}_mean_m"], s[f"{name}_std_m"] = m, sd
        s[f"{name}_mean_abs_m"] = mean_std(a)[0]
        s[f"{name}_done"] = len(a)
    return s


def fig9_key(rows):
    """The proposed throw that Fig. 9 shows: the first whose release time was modified (as in the
    paper's figure), else the first one."""
    pro = [r for r in rows if r["controller"] == "proposed"]
    for r in pro:
        if abs(r["release_s"] - r["planned_release_s"]) > 1e-9:
            return r
    return pro[0] if pro else None


def write_reports(folder: Path, rows, scenario, names=SERIES) -> dict:
    """Table 1 (markdown, CSV), summary.json, results.parquet, Fig. 9 and, last, report.html (with
    errors.png and flights.png; cosim.report) from the rows written so far."""
    from cosim.results import write_parquet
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
        from cosim.figures import fig9
        from cosim.master import read_trace
        trace = read_trace(trace_path(folder, "proposed", shown["throw"]))
        params = scenario.controller_parameters(runner.PRESETS["proposed"])
        fig9(trace, shown, params, folder / "fig9.png")
    from cosim.report import experiment_report
    experiment_report(folder, rows, scenario, names)
    return summ


def run(scenario, fmu_path: Path, *, out: Path | None = None, resume: bool = False, force: bool = False,
        progress: bool = True, workers: int = 1, scheduler: str | None = None, names=SERIES) -> ExperimentResult:
    """Run (or resume) the experiment into its folder; returns what the folder holds. Interrupted
    (SIGINT/SIGTERM: runner.RunInterrupted) or failed runs leave a valid folder marked
    "interrupted"/"failed" with every finished throw and the reports of those, then re-raise."""
    out = Path(out or scenario.experiment.out)
    series = experiment_series(scenario, names)
    tables = scenario.tables()

    def keep_trace(s, res):
        columns, units, data = res.trace
        from cosim.master import ThrowResult
        path = trace_path(out, s.controller, res.row["throw"])
        path.parent.mkdir(exist_ok=True)
        ThrowResult(columns, units, data, math.nan, math.nan, math.nan).write_csv(path)

    folder = RunFolder(out, resume=resume, force=force, outputs=OUTPUTS)
    rows, summ = runner.run_to_folder(folder, scenario.to_toml(), series, lambda point: tables, fmu_path,
                                      report=lambda rows: write_reports(out, rows, scenario, names), what="experiment",
                                      workers=workers, scheduler=scheduler, t_max=scenario.experiment.t_max,
                                      on_result=keep_trace, progress=progress)
    return ExperimentResult(out, sorted_rows(rows), True, summ)
