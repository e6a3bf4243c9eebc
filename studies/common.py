"""Shared helpers of the studies (not a test module): run a series of throws with the project's
runner exactly as an experiment does (estimates carried from throw to throw, a refused throw
passing on what it was given), in this process, without a run folder."""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from cosim.fmus import controller_fmu  # noqa: E402
from cosim.scenario import load_scenario  # noqa: E402
from cosim.tasks import (FmuRef, Series, TaskError, ThrowTask, carried_estimates, refused_row,  # noqa: E402
                         run_task_safe)

GAMMA_NAMES = [f"gamma{j}_{p}" for j, ps in ((1, ("M12", "M11", "Mg1", "D1", "F1")),
                                            (2, ("M12", "M22", "Mg2", "D2", "F2"))) for p in ps]
GAMMA_DEFAULT = {n: g for n, g in zip(GAMMA_NAMES, (1e-4, 1e-4, 1e-2, 1e-3, 1e-3) * 2)}


def gammas(scale: float) -> dict:
    """Every gamma* parameter at `scale` times the FMU's default (lambda_pen kept)."""
    return {n: g * scale for n, g in GAMMA_DEFAULT.items()}


def fmu_path() -> Path:
    return controller_fmu()


def scenario_tables(path: str | Path | None = None, overrides: dict | None = None) -> dict:
    """The complete settings tables of a scenario file (None: the paper scenario)."""
    return load_scenario(path, overrides=overrides).tables()


def run_series(tables: dict, preset: dict, seed: int, n_throws: int = 10, *, record: bool = False,
               fmu=None, t_max: float = 2.0, controller: str = "study"):
    """n_throws throws of one controller (preset: FMU parameters on top of the scenario) with the
    disturbance of `seed`; returns (rows, traces). A refused throw gives refused_row.
    Each throw's disturbance is drawn with its index, as in the experiment."""
    ref = FmuRef.of(Path(fmu or fmu_path()))
    series = Series(point=0, controller=controller, preset=dict(preset), seed=seed,
                           n_throws=n_throws, record=record)
    rows, traces, carried = [], [], {}
    for i in range(n_throws):
        task = ThrowTask(tables, series, i, carried, ref, t_max)
        res = run_task_safe(task)
        if isinstance(res, TaskError):
            if not res.refused:
                raise RuntimeError(res.message)
            row = refused_row(task, res.message)
            trace = None
        else:
            row, trace = res.row, res.trace
        rows.append(row)
        traces.append(trace)
        carried = carried_estimates(series, row)
    return rows, traces


def errors(rows) -> np.ndarray:
    return np.array([r["target_error_m"] for r in rows], dtype=float)


def mean_std(v) -> tuple[float, float]:
    v = np.asarray(v, dtype=float)
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return math.nan, math.nan
    return float(v.mean()), float(v.std(ddof=1)) if len(v) > 1 else 0.0
