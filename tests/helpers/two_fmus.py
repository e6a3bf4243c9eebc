"""Test helper: the closed loop of the two FMUs (controller ThrowController, plant ThrowingArm)
stepped by fmpy, in one of the two orders a co-simulation master can use.

- "gauss-seidel": per sample k the controller gets the plant's outputs at t_k, steps, and its
  torque and release of sample k go to the plant, which then steps over [t_k, t_k+1) (our
  master's order, docs/design.md section 1);
- "jacobi": both FMUs step over [t_k, t_k+1) with the values exchanged after the previous step
  (what libcosim, Ecos and fmpy's SSP import do): the controller still sees the sensors at t_k,
  but the plant applies the controller's outputs of sample k-1 (at k = 0 the preview the
  controller computed at exitInitializationMode), one sample late.

The plant's landing outputs (target_error, hit) go to the controller's inputs of the same names
with the sensors, as the SSP connects them (the controller learns from the landing at the step
after the crossing; with stop_at_outcome the loop ends at the crossing, before that step).
Every output of both FMUs is recorded after each step. Both are initialised as the master does:
the plant first, then the controller with the plant's initial sensors as its inputs.
"""
from __future__ import annotations

import math
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

ORDERS = ("gauss-seidel", "jacobi")
SENSORS = ("theta1_m", "theta2_m", "omega1_m", "omega2_m")
LANDING = ("target_error", "hit")     # plant outputs -> controller inputs (landing feedback)
FINAL_FLIGHT = (2, 3, 4, 5)     # plant flight_status: hit, landed, away, timeout


class Fmu:
    """One FMI 2 co-simulation instance in fmpy with typed get/set by name."""

    def __init__(self, path: Path, name: str):
        self.md = read_model_description(str(path))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.dir = extract(str(path), unzipdir=tempfile.mkdtemp(prefix=f"loop-{name}-"))
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=name)
        self.fmu.instantiate(loggingOn=False)
        self.outputs = [v.name for v in self.md.modelVariables if v.causality == "output"]

    def set(self, values: dict) -> None:
        for name, value in values.items():
            v = self.vars[name]
            if v.type == "Real":
                self.fmu.setReal([v.valueReference], [float(value)])
            elif v.type == "Integer":
                self.fmu.setInteger([v.valueReference], [int(value)])
            else:
                self.fmu.setBoolean([v.valueReference], [bool(value)])

    def get(self, names) -> list:
        out = []
        for name in names:
            v = self.vars[name]
            getter = {"Real": self.fmu.getReal, "Integer": self.fmu.getInteger}.get(
                v.type, self.fmu.getBoolean)
            out.append(getter([v.valueReference])[0])
        return out

    def initialise(self, parameters: dict, inputs: dict | None = None) -> None:
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.set(parameters)
        self.set(inputs or {})
        self.fmu.exitInitializationMode()

    def close(self) -> None:
        try:
            self.fmu.terminate()
            self.fmu.freeInstance()
        finally:
            shutil.rmtree(self.dir, ignore_errors=True)


@dataclass
class LoopRun:
    """What a loop gave: every output of each FMU after each step (one row per sample)."""
    order: str
    controller_names: list
    controller: np.ndarray           # (samples, controller outputs)
    inputs: np.ndarray               # (samples, 4): the sensors the controller got at sample k
    plant_names: list
    plant: np.ndarray                # (samples, plant outputs), after the plant's step k
    applied: np.ndarray = field(default=None)  # (samples, len(links)): what the plant applied

    def ctl(self, name: str) -> np.ndarray:
        return self.controller[:, self.controller_names.index(name)]

    def arm(self, name: str) -> np.ndarray:
        return self.plant[:, self.plant_names.index(name)]

    @property
    def hit(self) -> bool:
        return bool(self.arm("hit")[-1])

    @property
    def target_error(self) -> float:
        return float(self.arm("target_error")[-1]) if self.hit else math.nan

    @property
    def saturated_samples(self) -> int:
        return int(self.ctl("sat_count")[-1])


def links(controller: Fmu, plant: Fmu) -> list[str]:
    """The controller outputs that the plant takes as inputs of the same name."""
    return [n for n in controller.outputs
            if n in plant.vars and plant.vars[n].causality == "input"]


def run_loop(controller_fmu: Path, plant_fmu: Path, controller_parameters: dict,
             plant_parameters: dict, order: str = "gauss-seidel", *, Ts: float = 0.006,
             t_max: float = 2.0, stop_at_outcome: bool = True, zero_start: bool = False) -> LoopRun:
    """Step both FMUs at Ts from t = 0 in `order` until the flight has an outcome (if
    stop_at_outcome) or t_max. zero_start (Jacobi): every connection starts at 0 instead of the
    other FMU's initial outputs, as in fmpy's simulate_ssp (the controller's first inputs are
    zero, the plant's first torque 0 N m)."""
    if order not in ORDERS:
        raise ValueError(f"order = {order!r}; allowed: {', '.join(ORDERS)}")
    ctl, arm = Fmu(controller_fmu, "controller"), Fmu(plant_fmu, "plant")
    try:
        arm.initialise(plant_parameters)
        ctl.initialise(controller_parameters,
                       {} if zero_start else dict(zip(SENSORS, arm.get(SENSORS))))
        link = links(ctl, arm)
        held = [0.0] * len(link) if zero_start else ctl.get(link)   # what a Jacobi master passes first
        rows_c, rows_u, rows_p, rows_a = [], [], [], []
        for k in range(int(math.floor(t_max / Ts + 1e-9))):
            t = k * Ts
            y = [0.0] * 4 if zero_start and k == 0 else arm.get(SENSORS)
            ctl.set(dict(zip(SENSORS, y)))
            landing = [n for n in LANDING if n in ctl.vars and ctl.vars[n].causality == "input"]
            ctl.set(dict(zip(landing, arm.get(landing))))
            ctl.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=Ts)
            now = ctl.get(link)
            applied = now if order == "gauss-seidel" else held
            arm.set(dict(zip(link, applied)))
            arm.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=Ts)
            held = now
            rows_u.append(y)
            rows_c.append([float(x) for x in ctl.get(ctl.outputs)])
            rows_p.append([float(x) for x in arm.get(arm.outputs)])
            rows_a.append([float(x) for x in applied])
            if stop_at_outcome and arm.get(["flight_status"])[0] in FINAL_FLIGHT:
                break
        return LoopRun(order, list(ctl.outputs), np.array(rows_c), np.array(rows_u),
                       list(arm.outputs), np.array(rows_p), np.array(rows_a))
    finally:
        ctl.close()
        arm.close()
