"""The controller FMU still computes, bit for bit, the throws recorded before its refactoring.

tests/controller/data/recorded_throw_v1_mode{2,0}.csv hold, per sample, the measured inputs a co-simulated
paper throw fed to the FMU and every output read after each doStep (row k = -1: the preview read
after exitInitializationMode); tests/controller/data/recorded_throw_v1.json every parameter value used and
the calculated parameters (see tests/controller/data/record_throw_v1.py). Replaying the inputs through
today's FMU (FMI 2 and FMI 3), with the same parameters and every later feature switched off,
must give the same numbers exactly (==, no tolerance): the refactoring moved code, not arithmetic.
"""
from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

DATA = Path(__file__).resolve().parent / "data"
INPUTS = ("theta1_m", "theta2_m", "omega1_m", "omega2_m")
# parameters added after the recording, at the value that reproduces the recorded behaviour
FEATURES_OFF = {"release_on_grid": 0, "release_subsample": 0, "link_state_source": 0, "adapt_robust": False}


def recording(mode: int) -> tuple[dict, list[str], np.ndarray]:
    meta = json.loads((DATA / "recorded_throw_v1.json").read_text())["modes"][str(mode)]
    path = DATA / f"recorded_throw_v1_mode{mode}.csv"
    names = path.read_text().splitlines()[0].split(",")
    return meta, names, np.loadtxt(path, delimiter=",", skiprows=1)


class Replay:
    """A fresh instance of the FMU (FMI 2 or 3) with typed get/set by name."""

    def __init__(self, fmu_file: Path):
        self.md = read_model_description(str(fmu_file))
        self.v3 = self.md.fmiVersion.startswith("3")
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.dir = extract(str(fmu_file), unzipdir=tempfile.mkdtemp(prefix="replay_v1_"))
        cls = FMU3Slave if self.v3 else FMU2Slave
        self.s = cls(guid=self.md.guid, unzipDirectory=self.dir,
                     modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="replay")
        self.s.instantiate()

    def set(self, name: str, value) -> None:
        v, s = self.vars[name], self.s
        if v.type in ("Real", "Float64"):
            (s.setFloat64 if self.v3 else s.setReal)([v.valueReference], [float(value)])
        elif v.type in ("Integer", "Int32"):
            (s.setInt32 if self.v3 else s.setInteger)([v.valueReference], [int(value)])
        else:
            s.setBoolean([v.valueReference], [bool(value)])

    def get(self, name: str) -> float:
        v, s = self.vars[name], self.s
        if v.type in ("Real", "Float64"):
            return float((s.getFloat64 if self.v3 else s.getReal)([v.valueReference])[0])
        if v.type in ("Integer", "Int32"):
            return float((s.getInt32 if self.v3 else s.getInteger)([v.valueReference])[0])
        return float(bool(s.getBoolean([v.valueReference])[0]))

    def close(self) -> None:
        self.s.terminate()
        self.s.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


def replay(fmu_file: Path, mode: int) -> tuple[dict, np.ndarray, list[str], np.ndarray]:
    meta, names, rec = recording(mode)
    r = Replay(fmu_file)
    try:
        if r.v3:
            r.s.enterInitializationMode(startTime=0.0)
        else:
            r.s.setupExperiment(startTime=0.0)
            r.s.enterInitializationMode()
        for name, p in meta["parameters"].items():
            r.set(name, p["value"])
        for name, value in FEATURES_OFF.items():
            r.set(name, value)
        inputs = rec[1:, 2:6]
        for name, value in zip(INPUTS, inputs[0]):
            r.set(name, value)
        r.s.exitInitializationMode()
        outs = names[6:]
        got = np.empty_like(rec)
        got[:, :6] = rec[:, :6]
        got[0, 6:] = [r.get(n) for n in outs]
        Ts = meta["parameters"]["Ts"]["value"]
        for k, u in enumerate(inputs):
            for name, value in zip(INPUTS, u):
                r.set(name, value)
            r.s.doStep(currentCommunicationPoint=k * Ts, communicationStepSize=Ts)
            got[k + 1, 6:] = [r.get(n) for n in outs]
        calculated = {n: r.get(n) for n in meta["calculated"]}
    finally:
        r.close()
    return calculated, got, names, rec


@pytest.fixture(scope="module", params=[2, 3], ids=["fmi2", "fmi3"])
def fmu_any(request):
    from cosim.fmus import build_fmu
    return build_fmu(fmi_version=request.param)


def test_recordings_cover_a_whole_throw_with_release():
    """The data are what they claim: > 100 samples per mode, the release edge inside, and the
    mode-2 estimates moving (a replay of a throw where nothing happens would prove little)."""
    for mode in (2, 0):
        meta, names, rec = recording(mode)
        assert meta["parameters"]["mode"]["value"] == mode
        assert rec.shape[0] > 100 and rec[0, 0] == -1
        release = rec[:, names.index("release")]
        assert release[0] == 0 and release[-1] == 1 and np.count_nonzero(np.diff(release)) == 1
    _, names, rec = recording(2)
    phi = rec[:, names.index("phi1_M11")]
    assert abs(phi[-1] - phi[0]) > 1e-3 * abs(phi[0])


@pytest.mark.parametrize("mode", [2, 0])
def test_replayed_throw_is_bit_identical_to_the_recording(fmu_any, mode):
    """Every output of every sample (and the preview) equals the recorded value exactly."""
    _, got, names, rec = replay(fmu_any, mode)
    for i, name in enumerate(names[6:], start=6):
        bad = np.flatnonzero(got[:, i] != rec[:, i])
        assert bad.size == 0, (f"{name} differs from the recording at row k = {int(rec[bad[0], 0])}: "
                               f"{got[bad[0], i]!r} != {rec[bad[0], i]!r}")


@pytest.mark.parametrize("mode", [2, 0])
def test_replayed_plan_is_bit_identical_to_the_recording(fmu_any, mode):
    """The calculated parameters (the plan, k_r_plan, tau_plan_max) equal the recorded ones."""
    calculated, _, _, _ = replay(fmu_any, mode)
    meta, _, _ = recording(mode)
    assert calculated == {n: float(v) for n, v in meta["calculated"].items()}
