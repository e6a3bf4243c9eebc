"""The plant as an FMI 2.0 co-simulation FMU (ThrowingArm, pythonfmu): a valid model description,
the same sensors, states and target error as ArmPlant under the same torques, errors as FMI
statuses with the reason in the log."""

import ctypes
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from plant import ArmPlant, PlantConfig, rigid_parameters
from plant.fmu import build_plant_fmu
from plant_helpers import DemoThrow, Reference, demo_torque

SENSORS = ("theta1_m", "theta2_m", "omega1_m", "omega2_m")
STATES = ("theta1", "theta2", "omega1", "omega2", "object_x", "object_y", "object_xdot",
          "object_ydot")
STATUS = {"held": 0, "pending": 1, "hit": 2, "landed": 3, "away": 4, "timeout": 5}

_libc = ctypes.CDLL(None)
_libc.calloc.restype = ctypes.c_void_p
_libc.calloc.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
_libc.free.argtypes = [ctypes.c_void_p]


@pytest.fixture(scope="module")
def plant_fmu(tmp_path_factory):
    return build_plant_fmu(tmp_path_factory.mktemp("fmu") / "ThrowingArm.fmu")


class ArmFMU:
    """ThrowingArm instantiated by fmpy, with its log collected."""

    def __init__(self, path, unzipdir):
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.type = {v.name: v.type for v in self.md.modelVariables}
        self.log = []
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(self._log)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(_libc.calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(_libc.free)
        self._cb = cb
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=unzipdir,
                             modelIdentifier="ThrowingArm", instanceName="arm")
        self.fmu.instantiate(callbacks=cb, loggingOn=True)

    def _log(self, env, name, status, category, message):
        self.log.append((status, message.decode()))

    def set(self, values: dict):
        for k, v in values.items():
            t = self.type[k]
            if t == "Real":
                self.fmu.setReal([self.vr[k]], [float(v)])
            elif t == "Integer":
                self.fmu.setInteger([self.vr[k]], [int(v)])
            else:
                self.fmu.setBoolean([self.vr[k]], [bool(v)])

    def get(self, names):
        out = []
        for k in names:
            t = self.type[k]
            fn = {"Real": self.fmu.getReal, "Integer": self.fmu.getInteger}.get(t, self.fmu.getBoolean)
            out.append(fn([self.vr[k]])[0])
        return out

    def start(self, params: dict):
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.set(params)
        self.fmu.exitInitializationMode()

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


@pytest.fixture(scope="module")
def unzipdir(plant_fmu, tmp_path_factory):
    return extract(str(plant_fmu), unzipdir=str(tmp_path_factory.mktemp("unzipped")))


def test_fmpy_validate_reports_no_problem(plant_fmu):
    assert validate_fmu(str(plant_fmu)) == []
    out = subprocess.run([sys.executable, "-m", "fmpy", "validate", str(plant_fmu)],
                         capture_output=True, text=True)
    assert out.returncode == 0 and "No problems found" in out.stdout


def test_the_variables_match_the_controller_and_the_plant_config(plant_fmu):
    """Outputs named as the controller FMU's inputs (a connection is name to name); every
    PlantConfig field a parameter with its default and, for Reals, a unit; the description
    states the host requirement."""
    import dataclasses
    md = read_model_description(str(plant_fmu))
    v = {x.name: x for x in md.modelVariables}
    for n in SENSORS + STATES + ("target_error", "hit", "flight_status"):
        assert v[n].causality == "output", n
    for n in ("tau1", "tau2", "release", "release_delay"):
        assert v[n].causality == "input", n
    assert v["release"].type == "Boolean" and v["tau1"].unit == "N.m"
    for f in dataclasses.fields(PlantConfig):
        x = v[f.name]
        assert x.causality == "parameter" and x.variability == "fixed"
        start = {"Real": float, "Integer": int, "Boolean": lambda s: s in (True, "true")}[x.type]
        assert start(x.start) == f.default, f.name
        if x.type == "Real" and f.name not in ("drag_coefficient",):
            assert x.unit, f.name
    assert v["belt_stiffness_Nm_per_rad"].unit == "N.m/rad"
    assert float(v["belt_stiffness_Nm_per_rad"].max) == 1e9
    assert "Host requirement" in md.description and "exudyn" in md.description


def recorded_torques(cfg, delay):
    """The demo throw run on ArmPlant: the torque and release of every sample and, after each
    step, sensors, states and flight outcome."""
    plant = ArmPlant(cfg)
    d = DemoThrow()
    ref, p = Reference(cfg, d), rigid_parameters(cfg)
    Ts = cfg.sample_period_s
    k_r = round(ref.t_r / Ts)
    rows = []
    for k in range(134):
        tau = demo_torque(p, ref, d, k * Ts, plant.sensors())
        plant.step((tau[0], tau[1]), release=k == k_r, release_delay=delay if k == k_r else 0.0)
        s, r = plant.state(), plant.flight_result()
        rows.append(dict(tau=(tau[0], tau[1]), release=k == k_r,
                         delay=delay if k == k_r else 0.0, sensors=plant.sensors(),
                         states=[getattr(s, n) for n in STATES], status=STATUS[r.status],
                         error=r.target_error if r.hit else 0.0))
    return rows


def test_fmu_stepped_by_fmpy_equals_armplant_under_the_same_torques(plant_fmu, unzipdir):
    """A disturbed plant (friction, latency 2.3 ms, 2^17-count encoders with noise) and a release
    0.7 ms after its sample: the FMU stepped by fmpy with the recorded torques gives the same
    sensors, true states, flight status and target error as ArmPlant, to 1e-12 (the same code
    runs in both; measured: identical)."""
    cfg = PlantConfig(shoulder_coulomb_Nm=0.12, elbow_viscous_Nms_per_rad=0.055,
                      release_latency_s=0.0023, encoder_counts_per_rev=2**17,
                      encoder_noise_rad=1e-5, encoder_noise_seed=42)
    rows = recorded_torques(cfg, delay=0.0007)
    assert rows[-1]["status"] == STATUS["hit"]
    arm = ArmFMU(plant_fmu, unzipdir)
    arm.start({"shoulder_coulomb_Nm": 0.12, "elbow_viscous_Nms_per_rad": 0.055,
               "release_latency_s": 0.0023, "encoder_counts_per_rev": 2**17,
               "encoder_noise_rad": 1e-5, "encoder_noise_seed": 42})
    Ts, worst = cfg.sample_period_s, 0.0
    for k, row in enumerate(rows):
        arm.set({"tau1": row["tau"][0], "tau2": row["tau"][1], "release": row["release"],
                 "release_delay": row["delay"]})
        arm.fmu.doStep(currentCommunicationPoint=k * Ts, communicationStepSize=Ts)
        got = arm.get(SENSORS + STATES + ("target_error",))
        want = list(row["sensors"]) + row["states"] + [row["error"]]
        worst = max(worst, float(np.max(np.abs(np.subtract(got, want)))))
        assert arm.get(["flight_status"])[0] == row["status"]
        assert arm.get(["hit"])[0] == (row["status"] == STATUS["hit"])
    arm.close()
    assert worst <= 1e-12
    assert rows[-1]["error"] != 0.0


def test_bad_parameters_give_an_error_status_naming_them(plant_fmu, unzipdir):
    """Every bad parameter is named in one message at exitInitializationMode; pythonfmu's binary
    turns the exception into fmi2Fatal (an error status: the instance cannot be used)."""
    arm = ArmFMU(plant_fmu, unzipdir)
    arm.fmu.setupExperiment(startTime=0.0)
    arm.fmu.enterInitializationMode()
    arm.set({"link1_length_m": -1.0, "belt_stiffness_Nm_per_rad": 1e8, "sample_period_s": 5.0})
    with pytest.raises(FMICallException) as e:
        arm.fmu.exitInitializationMode()
    assert e.value.status >= 3  # fmi2Error or fmi2Fatal
    text = " ".join(m for _, m in arm.log)
    assert "PlantConfig.link1_length_m = -1.0 is out of range; allowed: (0, 10] m" in text
    assert "PlantConfig.sample_period_s = 5.0" in text


def test_a_step_at_the_wrong_time_is_discarded_with_the_reason_as_a_warning(plant_fmu, unzipdir):
    """doStep from a time that is not the plant's: fmi2Discard, the reason logged as a warning
    (logStatusWarning), nothing advanced. (Any step size is taken: tests/test_plant_fmu_steps.py.)"""
    arm = ArmFMU(plant_fmu, unzipdir)
    arm.start({})
    arm.set({"tau1": 4.5, "tau2": 1.75})
    arm.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.006)
    theta1 = arm.get(["theta1"])[0]
    assert abs(theta1) < 1e-3
    with pytest.raises(FMICallException) as e:  # not at the plant's time
        arm.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.006)
    assert e.value.status == 2  # fmi2Discard
    assert [(s, m) for s, m in arm.log if "the plant is at 0.006" in m] == [
        (1, "ThrowingArm: doStep at t = 0.0 s, but the plant is at 0.006 s; allowed: the end of "
            "the previous step")]
    assert arm.get(["theta1"])[0] == theta1
    arm.fmu.doStep(currentCommunicationPoint=0.006, communicationStepSize=0.006)
    arm.close()


def test_the_fmu_runs_from_its_own_resources_in_a_host_without_the_project(plant_fmu, tmp_path):
    """A Python host outside the project (numpy, exudyn, fmpy importable, the project not: its
    checkout off sys.path, an editable install's finder removed; PYTHONPATH and the working
    directory elsewhere) loads the FMU; plant and pythonfmu come from the FMU's resources. Works
    wherever the checkout and the environment are (no path is filtered by its name)."""
    root = Path(__file__).resolve().parent.parent
    code = f"""
import importlib.util, json, os, sys
root = {str(root)!r}
sys.path = [p for p in sys.path if os.path.realpath(p or '.') != root and '__editable__' not in p]
sys.meta_path = [f for f in sys.meta_path if '__editable__' not in getattr(f, '__module__', '')]
sys.path_hooks = [h for h in sys.path_hooks if '__editable__' not in getattr(h, '__module__', '')]
sys.path_importer_cache.clear()
spec = importlib.util.find_spec('plant')
before = spec.origin if spec else None
from fmpy import simulate_fmu
r = simulate_fmu({str(plant_fmu)!r}, stop_time=0.06, output_interval=0.006, step_size=0.006,
                 output=['theta1', 'flight_status'])
print(json.dumps([before, sys.modules['plant'].__file__, sys.modules['pythonfmu'].__file__,
                  float(r['theta1'][-1])]))
"""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    res = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env,
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-2000:]
    before, plant_file, pfmu_file, theta1 = json.loads(res.stdout.strip().splitlines()[-1])
    assert before is None or not Path(before).resolve().is_relative_to(root / "plant"), before
    assert "resources" in plant_file and "resources" in pfmu_file
    assert np.isfinite(theta1)


def test_build_leaves_only_the_fmu(tmp_path):
    """The build works in a temporary folder beside the target and renames the FMU into place;
    nothing else is left, and a failing build leaves nothing either."""
    out = build_plant_fmu(tmp_path / "a" / "ThrowingArm.fmu")
    assert out.is_file() and sorted(p.name for p in out.parent.iterdir()) == ["ThrowingArm.fmu"]
    with pytest.raises(ValueError, match="must be a path ending in .fmu"):
        build_plant_fmu(tmp_path / "b" / "ThrowingArm.zip")


def test_building_after_running_the_fmu_in_the_same_process_is_refused_with_the_reason(
        plant_fmu, tmp_path):
    """pythonfmu's wrapper puts the FMU's resources first on sys.path, so a host that loads the
    FMU before importing pythonfmu gets the FMU's copy of pythonfmu, which has no wrapper
    binaries; a build then would give an FMU without binaries. It is refused, naming the cause;
    importing pythonfmu.builder first (as tests/conftest.py does) avoids it."""
    code = f"""
import sys
from pathlib import Path
from fmpy import simulate_fmu
from plant.fmu import build_plant_fmu        # the project's plant; pythonfmu not imported yet
simulate_fmu({str(plant_fmu)!r}, stop_time=0.012, step_size=0.006, output_interval=0.006)
try:
    build_plant_fmu(Path({str(tmp_path / 'again.fmu')!r}))
except RuntimeError as exc:
    print(exc)
"""
    root = Path(__file__).resolve().parents[2]
    env = {**os.environ, "PYTHONPATH": str(root)}
    res = subprocess.run([sys.executable, "-c", code], cwd=root, env=env, capture_output=True,
                         text=True)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "has no wrapper binaries: it is the copy from a loaded FMU's resources" in res.stdout
    assert not (tmp_path / "again.fmu").exists()
