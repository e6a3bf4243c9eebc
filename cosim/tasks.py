"""One throw as a task that any worker can run: a `Series` (n throws of one controller at one
point, estimates carried between them), the `ThrowTask` of its throw i (picklable: the settings,
the carried estimates, a reference to the FMU), the plant of a throw (the scenario's with the
seeded disturbance of that throw), and the row a finished throw leaves (`throw_row`,
`refused_row`). A worker process builds its FMU wrapper and plant once and reuses them.

Throw i of a series depends on throw i - 1 only through what is carried (the estimates and the
learnt landing state, `carried_estimates`), so results do not depend on the number of workers,
their order or the engine (cosim.executor).
"""
from __future__ import annotations

import atexit
import hashlib
import json
import math
import os
import shutil
import signal
import tempfile
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cosim.controller_fmu import CARRIED, ESTIMATES, ControllerFMU, ThrowRefused
from cosim import master
from cosim.scenario import load_scenario
from cosim.trace import ThrowResult


@dataclass(frozen=True)
class Series:
    """`n_throws` throws of one controller at one point, estimates carried between them."""
    point: int
    controller: str
    preset: dict
    seed: int                      # the point's seed: throw i sees the realisation of rng([seed, i])
    n_throws: int
    values: dict = field(default_factory=dict)   # the point's varied keys (dotted) -> value
    record: bool = False           # keep the trace of each throw

    def key(self, throw: int) -> str:
        return f"p{self.point:05d}-{self.controller}-t{throw:04d}"


@dataclass(frozen=True)
class FmuRef:
    """The controller FMU for the workers: a path on this machine, and for remote workers its
    bytes (materialised once per worker process)."""
    path: str
    sha256: str
    data: bytes | None = None

    @classmethod
    def of(cls, path: Path, ship: bool = False) -> "FmuRef":
        raw = Path(path).read_bytes()
        return cls(str(path), hashlib.sha256(raw).hexdigest(), raw if ship else None)


@dataclass(frozen=True)
class ThrowTask:
    settings: dict                 # the point's complete scenario tables
    series: Series
    throw: int                     # 0-based index in the series
    carried: dict                  # what the previous throw passes on: initial estimates and the
                                   # landing state (FMU parameter names, carried_estimates)
    fmu: FmuRef
    t_max: float


@dataclass
class TaskResult:
    key: str
    row: dict
    trace: tuple | None = None     # (columns, units, data) when the series records traces


_WORKER: dict = {"fmus": {}, "plants": {}, "scenarios": {}, "tmp": None}


def _worker_tmp() -> Path:
    if _WORKER["tmp"] is None:
        root = os.environ.get("THROWING_ROBOT_TMP")
        _WORKER["tmp"] = Path(tempfile.mkdtemp(prefix="throw-worker-", dir=root if root and os.path.isdir(root) else None))
        atexit.register(_worker_cleanup)
    return _WORKER["tmp"]


def _worker_cleanup() -> None:
    for ctl in _WORKER["fmus"].values():
        try:
            ctl.close()
        except Exception:  # noqa: BLE001 - best effort at exit
            pass
    _WORKER["fmus"].clear()
    _WORKER["plants"].clear()
    if _WORKER["tmp"] is not None:
        shutil.rmtree(_WORKER["tmp"], ignore_errors=True)
        _WORKER["tmp"] = None


def worker_init() -> None:
    """Process-pool worker start: Ctrl-C goes to the client only (which stops the workers);
    SIGTERM exits cleanly, so the worker's temporary folder is removed."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, lambda *_: (_worker_cleanup(), os._exit(143)))


def _controller(ref: FmuRef) -> ControllerFMU:
    """This worker thread's instance of the FMU (threads of one Dask worker must not share one)."""
    key = (ref.sha256, threading.get_ident())
    ctl = _WORKER["fmus"].get(key)
    if ctl is None:
        path = Path(ref.path)
        if ref.data is not None and not (path.is_file() and _sha(path) == ref.sha256):
            path = _worker_tmp() / f"{ref.sha256[:16]}.fmu"
            path.write_bytes(ref.data)
        ctl = ControllerFMU(path, instance_name="campaign", tmp_dir=_worker_tmp())
        _WORKER["fmus"][key] = ctl
    return ctl


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _scenario(settings: dict):
    key = hashlib.sha256(json.dumps(settings, sort_keys=True, default=str).encode()).hexdigest()
    sc = _WORKER["scenarios"].get(key)
    if sc is None:
        if len(_WORKER["scenarios"]) > 256:
            _WORKER["scenarios"].clear()
        sc = _WORKER["scenarios"][key] = load_scenario(overrides=settings)
    return sc


def plant_config(scenario, seed: int | None, throw: int | None):
    """The plant configuration of one throw: the scenario's with the seeded disturbance of throw
    `throw` of a point with seed `seed` (None: undisturbed). Throw i of every controller at a point
    sees the same realisation, so the comparison between controllers is paired."""
    if throw is None or seed is None:
        return scenario.plant
    rng = np.random.default_rng([seed, throw])
    return scenario.disturbance.sample(rng, throw=throw).apply(scenario.plant)


def make_plant(scenario, seed: int | None, throw: int | None):
    """A new plant for one throw (plant_config)."""
    from plant import ArmPlant
    return ArmPlant(plant_config(scenario, seed, throw))


def _plant(config):
    """This worker thread's plant for the throw's kind of Exudyn system (ArmPlant.system_key:
    the internal step, the friction elements, the drag), reconfigured for the throw: built once
    per kind, then reused (a campaign over belts alternates between internal steps)."""
    from plant import ArmPlant
    key = (threading.get_ident(), ArmPlant.system_key(config.validate()))
    p = _WORKER["plants"].get(key)
    if p is None:
        if len(_WORKER["plants"]) >= 64:
            _WORKER["plants"].clear()
        p = _WORKER["plants"][key] = ArmPlant(config)
    else:
        p.configure(config)
    return p


def throw_row(series: Series, throw: int, result: ThrowResult) -> dict:
    """The numbers a campaign keeps of one throw (one Parquet row)."""
    flight = result.flight
    row = {"point": series.point, "controller": series.controller, "throw": throw, "seed": series.seed}
    row.update(series.values)
    row.update({
        "planned_release_s": result.planned_release_time,
        "release_s": result.release_time,
        "release_instant_s": flight.get("release_time") if flight.get("release_time") is not None else math.nan,
        "predicted_error_m": result.predicted_error,
        "target_error_m": result.target_error,
        "flight_status": flight["status"],
        "hit": flight["status"] == "hit",
        "saturated_samples": result.saturated_samples,
    })
    row.update(_landing_columns(result.landing))
    row.update({f"final_{k}": float(v) for k, v in result.final_estimates.items()})
    return row


# the row's columns of the landing outputs (docs/design.md section 10), FMU name -> column
LANDING_COLUMNS = {"e_y_pred_sd": "predicted_sd_m", "trust_flags": "trust_flags",
                   "landing_residual": "landing_residual_m", "landing_updated": "landing_updated",
                   "landing_bias": "landing_bias_m", "landing_bias_sd": "landing_bias_sd_m",
                   "landing_scatter": "landing_scatter_m", "landing_contradicted": "landing_contradicted",
                   "landing_last_residual": "landing_last_residual_m", "landing_count": "landing_count",
                   "coarse_sensing": "coarse_sensing", "rate_noise": "rate_noise_rad_per_s"}
_LANDING_KINDS = {"trust_flags": int, "landing_updated": bool, "landing_contradicted": bool, "landing_count": int,
                  "coarse_sensing": bool}


def _landing_columns(landing: dict) -> dict:
    """The landing columns of a row (NaN / 0 / False for an FMU without landing feedback)."""
    out = {}
    for name, column in LANDING_COLUMNS.items():
        kind = _LANDING_KINDS.get(name, float)
        value = landing.get(name)
        out[column] = kind(value) if value is not None else (math.nan if kind is float else kind())
    return out


def carried_estimates(series: Series, row: dict) -> dict:
    """What the next throw starts from: the final estimates of this throw, for the adaptive
    controllers (nothing for the nominal compensator: its model never changes), and the landing
    state the FMU learnt (each output of CARRIED as the parameter of that name with "_0",
    for every controller; and coarse_sensing_0, the sensing check's finding). A refused throw
    passes on what it was given."""
    out = {}
    if series.preset.get("mode", 2) != 0 and row.get(f"final_{ESTIMATES[0]}") is not None:
        out = {f"{k}_0": row[f"final_{k}"] for k in ESTIMATES}
    for name in CARRIED:
        value = row.get(LANDING_COLUMNS[name])
        if value is not None and not (isinstance(value, float) and math.isnan(value)):
            kind = _LANDING_KINDS.get(name, float)
            out[f"{name}_0"] = kind(value)
    return out


def refused_row(task: ThrowTask, message: str) -> dict:
    """The row of a throw the controller or the plant refused (on_error = "record")."""
    s = task.series
    row = {"point": s.point, "controller": s.controller, "throw": task.throw, "seed": s.seed, **s.values,
           "planned_release_s": math.nan, "release_s": math.nan, "release_instant_s": math.nan,
           "predicted_error_m": math.nan, "target_error_m": math.nan, "flight_status": "refused",
           "hit": False, "saturated_samples": 0}
    row.update(_landing_columns({}))
    row.update({LANDING_COLUMNS[k]: task.carried[f"{k}_0"] for k in CARRIED if f"{k}_0" in task.carried})
    row.update({f"final_{k}": task.carried.get(f"{k}_0") for k in ESTIMATES})
    row["error"] = message
    return row


@dataclass
class TaskError:
    """A throw that failed in a worker: its key and the error (as text, so any error pickles);
    `refused`: the controller refused to start it (a recorded outcome, not a fault)."""
    key: str
    message: str
    refused: bool = False


def run_task_safe(task: ThrowTask):
    """run_task, with an error returned as a TaskError instead of raised."""
    try:
        return run_task(task)
    except ThrowRefused as exc:
        return TaskError(task.series.key(task.throw), str(exc), refused=True)
    except Exception as exc:  # noqa: BLE001 - reported by the client with the throw it belongs to
        return TaskError(task.series.key(task.throw), f"{type(exc).__name__}: {exc}")


def run_task(task: ThrowTask) -> TaskResult:
    """One throw (runs in a worker, or in this process)."""
    scenario = _scenario(task.settings)
    params = scenario.controller_parameters({**task.series.preset, **task.carried})
    plant = _plant(plant_config(scenario, task.series.seed, task.throw))
    result = master.run_throw(_controller(task.fmu), plant, params, t_max=task.t_max, record=task.series.record)
    row = throw_row(task.series, task.throw, result)
    trace = (result.columns, result.units, result.data) if task.series.record else None
    return TaskResult(task.series.key(task.throw), row, trace)
