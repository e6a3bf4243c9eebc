"""How tests/controller/data/recorded_landing_v0.json and recorded_landing_v0_inputs.csv were made.

Run once with the controller FMU of commit 30e0f87 (the last one before the landing feedback,
built from that commit's controller_fmu_src with its own tools/build_fmu.py): for each preset
(nominal, paper, proposed) a carried series of three co-simulated throws of the paper scenario
with the disturbance of seed 1, estimates carried; the third throw's measured inputs replayed
through a fresh FMI 2 instance with every parameter set explicitly. Recorded: the inputs (the CSV,
one row per doStep), every parameter value as the FMU read it back after exitInitializationMode,
the calculated parameters, the names of the outputs, per sample a few outputs in the clear (tau1,
tau2, release, e_y_pred) and the SHA-256 of all outputs of all samples (the preview after
exitInitializationMode, then after every doStep(t_k, Ts); each value as a little-endian float64,
Integers and Booleans as their value). tests/controller/test_landing_feedback.py replays the
inputs through today's FMU with landing_feedback = 0 and compares the digest: the same bits.

    python tests/controller/data/record_landing_v0.py --fmu PATH/ThrowController.fmu

Kept to show provenance; rerunning it with a later FMU records that FMU instead.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent.parent.parent))

INPUTS = ("theta1_m", "theta2_m", "omega1_m", "omega2_m")
PRESETS = ("nominal", "paper", "proposed")
SEED, THROW = 1, 2                     # the third throw of seed 1, after two carried ones
CLEAR = ("tau1", "tau2", "release", "e_y_pred")


def digest(rows: np.ndarray) -> str:
    """SHA-256 of the outputs, row by row, as little-endian float64."""
    return hashlib.sha256(np.ascontiguousarray(rows, dtype="<f8").tobytes()).hexdigest()


def _slave(fmu):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    md = read_model_description(str(fmu))
    unzip = extract(str(fmu), unzipdir=tempfile.mkdtemp(prefix="record_landing_"))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="record")
    slave.instantiate()
    return md, slave, unzip


def _get(slave, v) -> float:
    if v.type == "Real":
        return float(slave.getReal([v.valueReference])[0])
    if v.type == "Integer":
        return float(slave.getInteger([v.valueReference])[0])
    return float(bool(slave.getBoolean([v.valueReference])[0]))


def _set(slave, v, value) -> None:
    if v.type == "Real":
        slave.setReal([v.valueReference], [float(value)])
    elif v.type == "Integer":
        slave.setInteger([v.valueReference], [int(value)])
    else:
        slave.setBoolean([v.valueReference], [bool(value)])


def record(fmu: Path, preset: str) -> tuple[dict, np.ndarray]:
    from cosim.controller_fmu import ControllerFMU
    from cosim.master import run_throw
    from cosim.presets import PRESETS as P
    from cosim.scenario import load_scenario
    from cosim.tasks import make_plant
    scenario = load_scenario(overrides={"experiment": {"seed": SEED}})
    carried = {}
    with ControllerFMU(fmu) as ctl:
        for i in range(THROW + 1):
            params = scenario.controller_parameters({**P[preset], **carried})
            params = {k: v for k, v in params.items() if k in ctl.variables}   # that FMU's only
            result = run_throw(ctl, make_plant(scenario, SEED, i), params)
            if P[preset].get("mode", 2) != 0:
                carried = {f"{k}_0": v for k, v in result.final_estimates.items()}
    inputs = np.column_stack([result.column(n) for n in INPUTS])
    md, slave, unzip = _slave(fmu)
    try:
        by_name = {v.name: v for v in md.modelVariables}
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        for name, value in params.items():
            _set(slave, by_name[name], value)
        for name, value in zip(INPUTS, inputs[0]):
            _set(slave, by_name[name], value)
        slave.exitInitializationMode()
        parameters = {v.name: {"type": v.type, "value": _get(slave, v)}
                      for v in md.modelVariables if v.causality == "parameter"}
        calculated = {v.name: _get(slave, v) for v in md.modelVariables
                      if v.causality == "calculatedParameter"}
        outs = [v for v in md.modelVariables if v.causality == "output"]
        rows = [[_get(slave, v) for v in outs]]
        Ts = parameters["Ts"]["value"]
        for k, u in enumerate(inputs):
            for name, value in zip(INPUTS, u):
                _set(slave, by_name[name], value)
            slave.doStep(currentCommunicationPoint=k * Ts, communicationStepSize=Ts)
            rows.append([_get(slave, v) for v in outs])
        slave.terminate()
    finally:
        slave.freeInstance()
        shutil.rmtree(unzip, ignore_errors=True)
    data = np.array(rows, dtype=float)
    names = [v.name for v in outs]
    for name in ("tau1", "tau2", "e_y_pred"):  # the replay equals the co-simulated throw
        assert np.array_equal(data[1:, names.index(name)], result.column(name)), name
    meta = {"parameters": parameters, "calculated": calculated, "outputs": names,
            "digest": digest(data), "samples": len(inputs),
            "clear": {n: data[:, names.index(n)].tolist() for n in CLEAR},
            "target_error_m": result.target_error}
    return meta, inputs


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmu", required=True, type=Path, help="the FMI 2 controller FMU to record")
    args = ap.parse_args(argv)
    meta = {"about": "see tests/controller/data/record_landing_v0.py", "seed": SEED, "throw": THROW,
            "presets": {}}
    blocks = []
    for preset in PRESETS:
        m, inputs = record(args.fmu, preset)
        meta["presets"][preset] = m
        blocks.append(np.column_stack([np.full(len(inputs), PRESETS.index(preset)), np.arange(len(inputs)), inputs]))
    np.savetxt(HERE / "recorded_landing_v0_inputs.csv", np.vstack(blocks), delimiter=",",
               header="preset,k," + ",".join(INPUTS), comments="", fmt="%.17g")
    (HERE / "recorded_landing_v0.json").write_text(json.dumps(meta, indent=1) + "\n")


if __name__ == "__main__":
    main()
