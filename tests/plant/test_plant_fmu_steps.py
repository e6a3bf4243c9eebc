"""ThrowingArm.fmu's default experiment, any communication step, and its statuses: fmpy's
simulate_fmu runs it with no arguments; a step that is no multiple of the internal step is taken
in a divisor of it (ArmPlant.advance), a multiple bit for bit as before; a refused doStep is a
warning and fmi2Discard, bad parameters an fmi2Error naming parameter, value and range."""
from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest
import fmpy
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

from plant import ArmPlant, PlantConfig, rigid_parameters
from plant.fmu import build_plant_fmu
from plant.fmu_slave import DEFAULT_STEP_S, DEFAULT_STOP_S

_libc = ctypes.CDLL(None)
_libc.calloc.restype = ctypes.c_void_p
_libc.calloc.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
_libc.free.argtypes = [ctypes.c_void_p]

P = rigid_parameters(PlantConfig())
PUSH = (P["Mg1"] + 1.0, P["Mg2"] + 0.3)      # constant torques that move the arm off its rest


@pytest.fixture(scope="module")
def fmu(tmp_path_factory):
    return build_plant_fmu(tmp_path_factory.mktemp("fmu") / "ThrowingArm.fmu")


@pytest.fixture(scope="module")
def unzipdir(fmu, tmp_path_factory):
    return extract(str(fmu), unzipdir=str(tmp_path_factory.mktemp("unzipped")))


class Arm:
    """One fmpy instance with its log (status, category, message)."""

    def __init__(self, fmu, unzipdir, logging_on=True):
        self.md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.log = []
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(
            lambda env, name, status, cat, msg: self.log.append((status, cat.decode(), msg.decode())))
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(_libc.calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(_libc.free)
        self._cb = cb
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=unzipdir,
                             modelIdentifier="ThrowingArm", instanceName="arm")
        self.fmu.instantiate(callbacks=cb, loggingOn=logging_on)

    def start(self, params=None):
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        for k, v in (params or {}).items():
            self.fmu.setReal([self.vr[k]], [float(v)])
        self.fmu.exitInitializationMode()

    def step(self, t, h, tau=PUSH):
        self.fmu.setReal([self.vr["tau1"], self.vr["tau2"]], list(tau))
        self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def get(self, *names):
        return self.fmu.getReal([self.vr[n] for n in names])

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


def test_simulate_fmu_with_no_arguments_runs_the_default_experiment(fmu):
    md = read_model_description(str(fmu))
    ex = md.defaultExperiment
    assert (float(ex.startTime), float(ex.stopTime), float(ex.stepSize)) == \
        (0.0, DEFAULT_STOP_S, DEFAULT_STEP_S) == (0.0, 1.2, 0.006)
    r = fmpy.simulate_fmu(str(fmu))
    assert len(r) == 201 and r["time"][0] == 0.0 and abs(r["time"][-1] - 1.2) < 1e-12
    assert np.allclose(np.diff(r["time"]), 0.006)
    for name in ("theta1", "theta2", "omega1", "omega2", "theta1_m", "object_x", "object_y"):
        assert np.all(np.isfinite(r[name])), name
    # no torque: the arm falls from its horizontal rest under gravity and swings, held
    assert r["theta1"][0] == 0.0 and r["theta1"][-1] < -1.0
    assert np.all(r["flight_status"] == 0) and np.all(np.abs(r["omega1"]) < 20.0)


@pytest.mark.parametrize("h", [0.005, 0.001, 0.00075, 0.0125, 0.0375])
def test_any_step_size_is_taken_within_the_integrators_accuracy(fmu, unzipdir, h):
    """0.15 s in steps of h: the state at 0.15 s is within 1e-5 rad and 2e-4 rad/s of a 0.1 ms
    reference with the same friction band (the 6 ms run's own error is ~1.4e-6 rad and 1e-4
    rad/s: the RK4 error of the 39 Hz belt mode), and equals ArmPlant.advance's bit for bit."""
    n = round(0.15 / h)
    arm = Arm(fmu, unzipdir)
    arm.start()
    plant = ArmPlant()
    for k in range(n):
        arm.step(k * h, h)
        plant.advance(PUSH, h=h)
    got = arm.get("theta1", "theta2", "omega1", "omega2")
    arm.close()
    s = plant.state()
    assert got == [s.theta1, s.theta2, s.omega1, s.omega2]
    band = ArmPlant().numerics.friction_regularisation_rad_per_s
    fine = ArmPlant(PlantConfig(internal_step_s=1e-4, sample_period_s=1e-4,
                                friction_regularisation_rad_per_s=band))
    for _ in range(1500):
        fine.step(PUSH)
    f = fine.state()
    assert abs(plant.t - 0.15) < 1e-12 and abs(f.theta1) > 0.05
    assert max(abs(s.theta1 - f.theta1), abs(s.theta2 - f.theta2)) < 1e-5
    assert max(abs(s.omega1 - f.omega1), abs(s.omega2 - f.omega2)) < 2e-4


def test_advance_takes_the_largest_divisor_no_longer_than_the_internal_step():
    """advance(h): a multiple of the internal step is step(h); another h is h / ceil(h / h_int)
    steps, bit for bit a plant whose given internal step that is (same band)."""
    cfg = PlantConfig()
    band = ArmPlant(cfg).numerics.friction_regularisation_rad_per_s
    a, b = ArmPlant(cfg), ArmPlant(cfg)
    for _ in range(10):
        a.advance(PUSH, h=0.0024)
        b.step(PUSH, h=0.0024)
    assert a.state() == b.state() and a.t == b.t
    c = ArmPlant(cfg)
    d = ArmPlant(PlantConfig(sample_period_s=0.005, internal_step_s=0.001,
                             friction_regularisation_rad_per_s=band))
    for _ in range(20):
        c.advance(PUSH, h=0.005)       # ceil(0.005 / 0.0012) = 5 steps of 1 ms
        d.step(PUSH)
    assert c.state() == d.state() and c.sensors() == d.sensors()
    for bad in (0.0, -0.006, math.nan, math.inf, 61.0, True, "0.006"):
        with pytest.raises(ValueError, match=r"advance: h = .* is invalid; allowed: \(0, 60\] s"):
            c.advance(PUSH, h=bad)


def test_steps_of_changing_size_keep_time_and_the_release_on_their_grid():
    """6 ms, then 5 ms (a release commanded 4 ms into it with 2.3 ms latency, so the object
    leaves in the next, 7 ms step), then 6 ms again: the release happens at command + latency to
    1e-12 s, the time is the sum of the steps, and the mixed run stays within the integrator's
    accuracy of the same throw at 1 ms steps."""
    cfg = PlantConfig(release_latency_s=0.0023)
    mixed, ref = ArmPlant(cfg), ArmPlant(cfg)
    plan = [(0.006, False, 0.0)] * 20 + [(0.005, True, 0.004), (0.007, False, 0.0)] + \
           [(0.006, False, 0.0)] * 5
    t = 0.0
    for h, release, delay in plan:
        mixed.advance(PUSH, h=h, release=release, release_delay=delay)
        for i in range(round(h / 0.001)):
            ref.advance(PUSH, h=0.001, release=release and i == 4, release_delay=0.0)
        t += h
    assert abs(mixed.t - t) < 1e-12
    r = mixed.flight_result()
    assert r.release_command_time == pytest.approx(20 * 0.006 + 0.004, abs=1e-12)
    assert r.release_time == pytest.approx(20 * 0.006 + 0.004 + 0.0023, abs=1e-12)
    assert ref.flight_result().release_time == pytest.approx(r.release_time, abs=1e-12)
    s, q = mixed.state(), ref.state()
    assert abs(s.object_x - q.object_x) < 1e-5 and abs(s.theta2 - q.theta2) < 1e-5


def test_a_bad_step_is_a_discard_logged_as_a_warning(fmu, unzipdir):
    arm = Arm(fmu, unzipdir)
    arm.start()
    for bad in (0.0, -0.006, 61.0):
        with pytest.raises(FMICallException) as e:
            arm.step(0.0, bad)
        assert e.value.status == 2                          # fmi2Discard
    warnings = [(s, c, m) for s, c, m in arm.log if "advance: h =" in m]
    assert len(warnings) == 3 and all(s == 1 and c == "logStatusWarning" for s, c, _ in warnings)
    assert "ThrowingArm: advance: h = 61.0 s is invalid; allowed: (0, 60] s" in warnings[-1][2]
    assert not [x for x in arm.log if x[0] >= 3]            # nothing logged as an error
    arm.step(0.0, 0.006)                                    # nothing had advanced
    assert arm.get("theta1")[0] != 0.0
    arm.close()


@pytest.mark.parametrize("logging_on", [True, False])
def test_bad_parameters_are_fmi2error_naming_parameter_value_and_range(fmu, unzipdir, logging_on):
    """fmi2Error (not fmi2Fatal) at exitInitializationMode, the message logged as an error also
    with logging off; doStep then is an fmi2Error saying why; fmi2Reset and good parameters
    give a working instance."""
    arm = Arm(fmu, unzipdir, logging_on=logging_on)
    with pytest.raises(FMICallException) as e:
        arm.start({"belt_stiffness_Nm_per_rad": -5.0, "release_latency_s": 2.0})
    assert e.value.status == 3                              # fmi2Error
    (status, category, text), = [x for x in arm.log if "ThrowingArm parameters" in x[2]]
    assert (status, category) == (3, "logStatusError")
    assert "PlantConfig.belt_stiffness_Nm_per_rad = -5.0 is out of range; allowed: [1, 1e+09] " \
           "N m/rad" in text and "PlantConfig.release_latency_s = 2.0" in text
    with pytest.raises(FMICallException) as e:
        arm.step(0.0, 0.006)
    assert e.value.status == 3
    assert "doStep without a plant: exitInitializationMode refused the parameters" in arm.log[-1][2]
    arm.fmu.reset()
    arm.start()
    arm.step(0.0, 0.006)
    assert abs(arm.get("theta1")[0]) < 1e-3
    arm.close()
    if not logging_on:      # the numerics message (status OK) is debug logging: not shown
        assert not [x for x in arm.log if "numerics" in x[2]]
