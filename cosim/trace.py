"""The record of one co-simulated throw: `ThrowResult` (the trace, one row per sample, columns
with units; and the outcome: release time, predicted and measured target error, flight, final
estimates), written and read as fmpy-style CSV with a `.units.json` beside it."""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cosim.files import atomic_write

# plant trace columns: PlantState fields (true state) with their units
PLANT_COLUMNS = (("theta1", "rad"), ("theta2", "rad"), ("rotor2_angle", "rad"), ("omega1", "rad/s"),
                 ("omega2", "rad/s"), ("rotor2_rate", "rad/s"), ("belt_twist", "rad"), ("hand_x", "m"),
                 ("hand_y", "m"), ("hand_xdot", "m/s"), ("hand_ydot", "m/s"), ("object_x", "m"),
                 ("object_y", "m"), ("object_xdot", "m/s"), ("object_ydot", "m/s"), ("released", "1"),
                 ("release_instant", "s"))
# release_instant: PlantState.release_time, the instant the object left the hand; -1 while it is
# held (the convention of the FMU's t_release, so that traces stay free of NaN and compare bitwise)
NOT_RELEASED = -1.0
_STATE_FIELDS = tuple(name for name, _ in PLANT_COLUMNS[:-1])


def _plant_row(state) -> list[float]:
    row = [float(getattr(state, name)) for name in _STATE_FIELDS]
    row.append(NOT_RELEASED if state.release_time is None else float(state.release_time))
    return row


@dataclass
class ThrowResult:
    """What one co-simulated throw gives: the trace (columns with units) and the outcome."""
    columns: list[str]
    units: list[str]
    data: np.ndarray                  # one row per sample
    release_time: float               # s, the release command: the sample of the release edge plus the
                                      # FMU's release_delay (nan if never released)
    predicted_error: float            # m, the controller's predicted target error at release
    target_error: float               # m, measured e = y_e - y_hit (nan if the mark plane was not reached)
    flight: dict = field(default_factory=dict)   # the plant's flight result
    final_estimates: dict = field(default_factory=dict)
    planned_release_time: float = math.nan
    log: list[str] = field(default_factory=list)
    saturated_samples: int = 0        # samples whose torque the controller saturated
    landing: dict = field(default_factory=dict)  # the FMU's landing outputs after it learnt from
                                      # the landing (cosim.controller_fmu.LANDING_OUTPUTS; empty
                                      # for an FMU without landing feedback)

    def column(self, name: str) -> np.ndarray:
        return self.data[:, self.columns.index(name)]

    def write_csv(self, path: str | Path) -> Path:
        """The trace in fmpy's CSV convention (quoted column names, `time` first, one row per
        sample, readable by fmpy.util.read_csv and plottable with fmpy.util.plot_result) and its
        units beside it in `<name>.units.json`. Written atomically (temporary file, rename)."""
        path = Path(path)
        header = ",".join(f'"{c}"' for c in self.columns)
        atomic_write(path, lambda f: np.savetxt(f, self.data, delimiter=",", header=header, comments="", fmt="%.17g"))
        units = json.dumps(dict(zip(self.columns, self.units)), indent=1)
        atomic_write(units_path(path), lambda f: f.write(units.encode()))
        return path


def read_trace(path: str | Path) -> ThrowResult:
    """A trace written by ThrowResult.write_csv (its columns, units and data; the outcome fields
    are NaN: they live in the run's rows)."""
    path = Path(path)
    with open(path) as f:
        columns = [c.strip().strip('"') for c in f.readline().rstrip("\n").split(",")]
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    try:
        units_of = json.loads(units_path(path).read_text())
    except (OSError, ValueError):
        units_of = {}
    return ThrowResult(columns, [units_of.get(c, "") for c in columns], data, math.nan, math.nan, math.nan)


def units_path(trace: Path) -> Path:
    """The units sidecar of a trace CSV."""
    return trace.with_name(trace.stem + ".units.json")
