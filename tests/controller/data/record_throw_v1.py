"""How tests/controller/data/recorded_throw_v1_mode{0,2}.csv and recorded_throw_v1.json were made.

Run once with the controller FMU of commit a406eca (before the variable table, the split of
model.c, the release on the sample grid and the free communication step): one undisturbed
co-simulated throw of the paper scenario per controller mode (2: the proposed controller, 0: the
nominal compensator), then its measured inputs replayed through a fresh FMI 2 instance with every
parameter set explicitly, recording the outputs before the first doStep (row k = -1, the preview)
and after every doStep(t_k, Ts) (row k), plus the calculated parameters (the plan).

The JSON holds, per mode, every parameter's value and type as the FMU read it back after
exitInitializationMode, so a replay does not depend on the start values of a later build.
tests/controller/test_fmu_recorded_throw.py replays the inputs through today's FMU and compares with ==.
Kept to show provenance; rerunning it with a later FMU records that FMU instead.

    python tests/controller/data/record_throw_v1.py
"""
from __future__ import annotations

import json
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent.parent))

INPUTS = ("theta1_m", "theta2_m", "omega1_m", "omega2_m")


def _slave(fmu):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    md = read_model_description(str(fmu))
    unzip = extract(str(fmu), unzipdir=tempfile.mkdtemp(prefix="record_v1_"))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="record")
    slave.instantiate()
    return md, slave, unzip


def _get(slave, v):
    if v.type == "Real":
        return float(slave.getReal([v.valueReference])[0])
    if v.type == "Integer":
        return int(slave.getInteger([v.valueReference])[0])
    return int(bool(slave.getBoolean([v.valueReference])[0]))


def record(mode: int) -> tuple[dict, list[str], np.ndarray]:
    from cosim.fmus import build_fmu
    from cosim.controller_fmu import ControllerFMU
    from cosim.master import run_throw
    from cosim.scenario import load_scenario
    from plant import ArmPlant
    fmu = build_fmu()
    scenario = load_scenario()
    params = scenario.controller_parameters(mode)
    with ControllerFMU(fmu) as ctl:
        result = run_throw(ctl, ArmPlant(scenario.plant), params)
    inputs = np.column_stack([result.column(n) for n in INPUTS])
    md, slave, unzip = _slave(fmu)
    try:
        by_name = {v.name: v for v in md.modelVariables}
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        for name, value in params.items():
            v = by_name[name]
            if v.type == "Real":
                slave.setReal([v.valueReference], [float(value)])
            else:
                slave.setInteger([v.valueReference], [int(value)])
        slave.setReal([by_name[n].valueReference for n in INPUTS], list(inputs[0]))
        slave.exitInitializationMode()
        all_params = {v.name: {"type": v.type, "value": _get(slave, v)}
                      for v in md.modelVariables if v.causality == "parameter"}
        calculated = {v.name: _get(slave, v) for v in md.modelVariables
                      if v.causality == "calculatedParameter"}
        outs = [v for v in md.modelVariables if v.causality == "output"]
        names = ["k", "t", *INPUTS, *[v.name for v in outs]]
        rows = [[-1, 0.0, *inputs[0], *[_get(slave, v) for v in outs]]]
        Ts = all_params["Ts"]["value"]
        for k, u in enumerate(inputs):
            slave.setReal([by_name[n].valueReference for n in INPUTS], list(u))
            slave.doStep(currentCommunicationPoint=k * Ts, communicationStepSize=Ts)
            rows.append([k, k * Ts, *u, *[_get(slave, v) for v in outs]])
        slave.terminate()
    finally:
        slave.freeInstance()
        shutil.rmtree(unzip, ignore_errors=True)
    data = np.array(rows, dtype=float)
    # the replay through a fresh instance equals the co-simulated throw's outputs
    for i, name in enumerate(names[6:], start=6):
        assert np.array_equal(data[1:, i], result.column(name)), name
    meta = {"parameters": all_params, "calculated": calculated, "guid": md.guid,
            "types": {v.name: v.type for v in outs}}
    return meta, names, data


def main() -> None:
    meta = {"about": "see tests/controller/data/record_throw_v1.py", "modes": {}}
    for mode in (2, 0):
        m, names, data = record(mode)
        meta["modes"][str(mode)] = m
        np.savetxt(HERE / f"recorded_throw_v1_mode{mode}.csv", data, delimiter=",",
                   header=",".join(names), comments="", fmt="%.17g")
    (HERE / "recorded_throw_v1.json").write_text(json.dumps(meta, indent=1) + "\n")


if __name__ == "__main__":
    main()
