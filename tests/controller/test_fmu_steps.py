"""Any communication step (FMI 2 and FMI 3): the controller samples at its own Ts on the grid
startTime + k Ts whatever the master's step, several samples in a long step (inputs held), none
in a short one, outputs held between samples; a step ending within a small tolerance of a sample
instant reaches it. So the outputs after every step equal those of the 6 ms run at the last
sample instant before the step's end, when the 6 ms run is fed the inputs the FMU held at each
instant. Once the throw is over, a huge step is fast-forwarded exactly (saturated samples
counted), and a step beyond 1e12 samples is refused."""
from __future__ import annotations

import json
import math
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from cosim.fmus import build_fmu

DATA = Path(__file__).resolve().parent / "data"
INPUTS = ("theta1_m", "theta2_m", "omega1_m", "omega2_m")
TS = 0.006


def recorded():
    """Parameters (mode 2) and per-sample inputs of the recorded paper throw."""
    meta = json.loads((DATA / "recorded_throw_v1.json").read_text())["modes"]["2"]
    rec = np.loadtxt(DATA / "recorded_throw_v1_mode2.csv", delimiter=",", skiprows=1)
    params = {n: p["value"] for n, p in meta["parameters"].items()}
    params["release_on_grid"] = 0
    return params, rec[1:, 2:6]


class Fmu:
    """A fresh FMI 2 or FMI 3 instance; all outputs read at once."""

    def __init__(self, version: int, params: dict, u0):
        path = build_fmu(fmi_version=version)
        self.md = read_model_description(str(path))
        self.v3 = version == 3
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.dir = extract(str(path), unzipdir=tempfile.mkdtemp(prefix="steps_"))
        cls = FMU3Slave if self.v3 else FMU2Slave
        self.s = cls(guid=self.md.guid, unzipDirectory=self.dir,
                     modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="steps")
        self.s.instantiate()
        outs = [v for v in self.md.modelVariables if v.causality == "output"]
        self.names = [v.name for v in outs]
        self.by_type = {t: [v.valueReference for v in outs if v.type == t]
                        for t in ("Real", "Float64", "Integer", "Int32", "Boolean")}
        if self.v3:
            self.s.enterInitializationMode(startTime=0.0)
        else:
            self.s.setupExperiment(startTime=0.0)
            self.s.enterInitializationMode()
        for name, value in params.items():
            self.set(name, value)
        self.inputs(u0)
        self.s.exitInitializationMode()
        self.t = 0.0

    def set(self, name, value):
        v = self.vars[name]
        if v.type in ("Real", "Float64"):
            (self.s.setFloat64 if self.v3 else self.s.setReal)([v.valueReference], [float(value)])
        else:
            (self.s.setInt32 if self.v3 else self.s.setInteger)([v.valueReference], [int(value)])

    def inputs(self, u):
        vrs = [self.vars[n].valueReference for n in INPUTS]
        (self.s.setFloat64 if self.v3 else self.s.setReal)(vrs, [float(x) for x in u])

    def step(self, h):
        self.s.doStep(currentCommunicationPoint=self.t, communicationStepSize=h)
        self.t += h

    def outputs(self) -> np.ndarray:
        s = self.s
        real = (s.getFloat64 if self.v3 else s.getReal)(self.by_type["Float64" if self.v3 else "Real"])
        ints = (s.getInt32 if self.v3 else s.getInteger)(self.by_type["Int32" if self.v3 else "Integer"])
        bools = s.getBoolean(self.by_type["Boolean"])
        values = dict(zip(self.by_type["Float64" if self.v3 else "Real"], real))
        values.update(zip(self.by_type["Int32" if self.v3 else "Integer"], ints))
        values.update(zip(self.by_type["Boolean"], bools))
        return np.array([float(values[self.vars[n].valueReference]) for n in self.names])

    def get(self, name):
        v = self.vars[name]
        getter = {"Real": self.s.getReal if not self.v3 else None, "Float64": getattr(self.s, "getFloat64", None),
                  "Integer": getattr(self.s, "getInteger", None), "Int32": getattr(self.s, "getInt32", None),
                  "Boolean": self.s.getBoolean}[v.type]
        return getter([v.valueReference])[0]

    def close(self):
        self.s.terminate()
        self.s.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


def u_at(inputs, t):
    """The measured inputs at any time: the recorded samples, linear in between (so a value set
    between two instants differs from both)."""
    k = np.arange(len(inputs)) * TS
    return np.array([np.interp(t, k, inputs[:, j]) for j in range(4)])


def samples_before(t):
    """Sample instants k Ts before t - 1e-9 s (an end within 1e-9 s of an instant reaches it)."""
    return int(math.ceil((t - 1e-9) / TS))


def steps(pattern: str, t_end: float) -> list[float]:
    if pattern == "irregular":
        rng = np.random.default_rng(3)
        h = list(rng.choice([0.0001, 0.0007, 0.002, 0.003, 0.006, 0.0093, 0.012, 0.019], 400))
    else:
        h = [float(pattern)] * int(round(t_end / float(pattern)) + 1)
    out, t = [], 0.0
    for x in h:
        if t >= t_end:
            break
        out.append(float(x))
        t += x
    return out


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("pattern", ["0.0005", "0.003", "0.012", "irregular"])
def test_outputs_after_any_step_equal_the_6ms_run_at_the_last_sample_instant(version, pattern):
    params, inputs = recorded()
    t_end = (len(inputs) - 2) * TS
    hs = steps(pattern, t_end)
    # the run with the master's steps: inputs set at each step's start
    fmu = Fmu(version, params, inputs[0])
    starts, ends, outs = [], [], []
    try:
        for h in hs:
            starts.append(fmu.t)
            fmu.inputs(u_at(inputs, fmu.t))
            fmu.step(h)
            ends.append(fmu.t)
            outs.append(fmu.outputs())
    finally:
        fmu.close()
    # the input each sample instant saw: the one set at the start of the step containing it
    n = samples_before(ends[-1])
    held = np.empty((n, 4))
    for t0, t1 in zip(starts, ends):
        for k in range(samples_before(t0), samples_before(t1)):
            held[k] = u_at(inputs, t0)
    ref = Fmu(version, params, inputs[0])
    try:
        reference = []
        for k in range(n):
            ref.inputs(held[k])
            ref.step(TS)
            reference.append(ref.outputs())
    finally:
        ref.close()
    for i, t1 in enumerate(ends):
        k = samples_before(t1) - 1
        assert np.array_equal(outs[i], reference[k]), (pattern, i, t1, k)
    # long steps do several samples, short ones none: the count of steps differs from the samples
    assert (len(hs) > n) if pattern in ("0.0005", "0.003") else True
    assert samples_before(ends[-1]) >= 100


@pytest.mark.parametrize("version", [2, 3])
def test_a_step_ending_within_the_tolerance_of_an_instant_reaches_it(version):
    """Twelve steps of 0.5 ms (whose sum is not exactly 6 ms in floating point) end at sample 1's
    instant: the FMU time is exactly Ts and the next step performs sample 1, as 6 ms steps do."""
    params, inputs = recorded()
    a, b = Fmu(version, params, inputs[0]), Fmu(version, params, inputs[0])
    try:
        for _ in range(12):
            a.step(0.0005)
        b.step(TS)
        assert np.array_equal(a.outputs(), b.outputs())
        if version == 3:
            assert a.get("time") == TS
        a.inputs(inputs[1])
        b.inputs(inputs[1])
        a.t = b.t = TS
        a.step(0.0001)
        b.step(TS)
        assert np.array_equal(a.outputs(), b.outputs())
    finally:
        a.close()
        b.close()


@pytest.mark.parametrize("version", [2, 3])
def test_after_the_throw_a_long_step_is_fast_forwarded_exactly(version):
    """Replay the throw to its end (released, estimates frozen, plan in its hold), then with
    measurements far from the reference (torque saturated at every sample): one step of 2000 Ts
    gives the same outputs, sat_count included, as 2000 steps of Ts; a step of 1e10 Ts then
    returns at once (stepping 1e10 samples would take minutes) with sat_count saturated at the
    largest Int32 and the FMU time 1e10 Ts further."""
    params, inputs = recorded()
    far = (2.0, -2.0, 0.0, 0.0)
    a, b = Fmu(version, params, inputs[0]), Fmu(version, params, inputs[0])
    try:
        for fmu in (a, b):
            for u in inputs:
                fmu.inputs(u)
                fmu.step(TS)
            assert fmu.get("stage") == 4 and fmu.get("release") and not fmu.get("estimating")
            fmu.inputs(far)
        a.step(2000 * TS)
        for _ in range(2000):
            b.step(TS)
        assert np.array_equal(a.outputs(), b.outputs())
        assert a.get("saturated") and a.get("sat_count") >= 2000
        t0 = time.perf_counter()
        a.t = b.t
        a.step(1e10 * TS)
        assert time.perf_counter() - t0 < 10.0
        assert a.get("sat_count") == 2**31 - 1
        assert np.array_equal(a.outputs()[[i for i, n in enumerate(a.names) if n != "sat_count"]],
                              b.outputs()[[i for i, n in enumerate(b.names) if n != "sat_count"]])
        if version == 3:
            assert a.get("time") == pytest.approx(b.t + 1e10 * TS, rel=1e-15)
    finally:
        a.close()
        b.close()


@pytest.mark.parametrize("version", [2, 3])
def test_simulate_fmu_with_a_3ms_output_interval_runs_the_default_experiment(version):
    """fmpy's simulate_fmu steps the co-simulation FMU at its output interval: 3 ms and 0.5 ms
    work; the release edge is the sample of 0.324 s (the default plan, the paper's 54 samples) in
    both."""
    for interval in (0.003, 0.0005):
        res = simulate_fmu(str(build_fmu(fmi_version=version)), output_interval=interval,
                           start_values={"mode": 0}, output=["release", "t_release"])
        assert res["time"][-1] == pytest.approx(1.2)
        k = int(np.argmax(res["release"]))
        assert res["t_release"][k] == pytest.approx(0.324, abs=1e-12)
        assert 0.324 < res["time"][k] <= 0.324 + interval + 1e-9


def test_model_descriptions_say_the_controller_samples_at_its_own_ts(fmu_file):
    from fmu_helpers import fmu_xml
    for version in (2, 3):
        root = fmu_xml(build_fmu(fmi_version=version))
        assert root.find("CoSimulation").get("canHandleVariableCommunicationStepSize") == "true"
        assert "startTime + k Ts whatever the communication step" in root.get("description")
