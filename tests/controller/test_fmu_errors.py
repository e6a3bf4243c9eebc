"""Errors a user can act on, and the FMI 2.0 contract of the shell: every bad parameter or input
gives fmi2Error with a log message naming the parameter; call sequence, time grid and step size
are checked; reset, FMU state and serialization restore exactly; instances are independent."""
from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu

from fmu_helpers import HARNESS_DEFAULTS, Controller

ERROR, DISCARD = 3, 2


def exit_init_status(fmu_file, params):
    c = Controller(fmu_file, initialize=False)
    c.slave.setupExperiment(startTime=0.0)
    c.slave.enterInitializationMode()
    c.set({**HARNESS_DEFAULTS, **params})
    status = c.status(c.slave.exitInitializationMode)
    return c, status


# --- setReal / setInteger refuse plainly bad values and keep the old one -----------------------

@pytest.mark.parametrize("name,value", [("Ts", 0.0), ("Ts", -0.006), ("l1", 0.0), ("l2", -0.3), ("t_t", 0.0),
                                        ("t_c", -0.01), ("T_dec", -1.0), ("Lambda1", 0.0), ("Lambda2", -20.0),
                                        ("KD1", 0.0), ("KD2", -1.0), ("gamma1_M11", 0.0), ("gamma2_F2", -1e-3),
                                        ("lambda_pen1", -1.0), ("tau_max1", 0.0), ("tau_max2", -20.0), ("g", -9.81),
                                        # upper bounds of what grows the work: motion, latency
                                        ("T_dec", 60.5), ("t_t", 5.5), ("release_latency", 0.5)])
def test_setreal_refuses_out_of_range_parameter(fmu_file, name, value):
    with Controller(fmu_file, initialize=False) as c:
        before = c.vars[name].start
        assert c.status(c.slave.setReal, [c.vars[name].valueReference], [value]) == ERROR
        msg = c.log_text(ERROR)
        assert name in msg and "range" in msg
        c.slave.setupExperiment(startTime=0.0)
        c.slave.enterInitializationMode()
        assert c.get(name) == float(before)  # unchanged


@pytest.mark.parametrize("name", ["theta1_m", "omega2_m", "x_r", "phi1_M11_0", "KD1"])
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_setreal_refuses_nan_and_inf_naming_the_variable(fmu_file, name, value):
    """Inputs while stepping, parameters in initialization mode: NaN/inf is fmi2Error, the message
    names the variable, the stored value is unchanged."""
    is_parameter = read_model_description(str(fmu_file)).modelVariables
    is_parameter = next(v for v in is_parameter if v.name == name).causality == "parameter"
    with Controller(fmu_file, initialize=not is_parameter) as c:
        if is_parameter:
            c.slave.setupExperiment(startTime=0.0)
            c.slave.enterInitializationMode()
        before = c.get(name)
        assert c.status(c.slave.setReal, [c.vars[name].valueReference], [value]) == ERROR
        assert name in c.log_text(ERROR)
        assert c.get(name) == before


@pytest.mark.parametrize("name,value", [("mode", 3), ("mode", -1), ("n_est_stop", -1), ("n_mod_before", -2),
                                        ("n_mod_after", -1), ("n_mod_before", 501), ("n_mod_after", 2000)])
def test_setinteger_refuses_invalid_mode_and_sample_counts(fmu_file, name, value):
    with Controller(fmu_file, initialize=False) as c:
        assert c.status(c.slave.setInteger, [c.vars[name].valueReference], [value]) == ERROR
        assert name in c.log_text(ERROR)


# --- exitInitializationMode refuses infeasible settings ---------------------------------------

@pytest.mark.parametrize("params,name,words", [
    ({"x_r": 0.7, "y_r": 0.3}, "x_r", "out of reach"),                        # |p_r| > l1 + l2
    ({"l2": 0.1, "x_r": 0.1, "y_r": 0.05}, "x_r", "out of reach"),            # |p_r| < |l1 - l2|
    ({"x_r": 0.608, "y_r": 0.0}, "x_r", "singular"),                          # stretched arm
    ({"x_r": -0.42, "y_r": -0.42}, "t_t", "no real solution"),                # Fig. 4 light grey
    ({"x_r": 0.3, "y_r": 0.4, "t_c": 0.04}, "t_t", "contradict the timing"),  # Fig. 4 dark grey
    ({"lambda_pen1": 2e4, "lambda_pen2": 2e4}, "lambda_pen1", "unstable"),    # kappa = 2
    ({"tau_max1": 5.0}, "tau_max1", "planned trajectory"),
    ({"tau_max2": 3.0}, "tau_max2", "planned trajectory"),
    ({"n_est_stop": 500}, "n_est_stop", "k_r_plan"),
    ({"n_mod_before": 500}, "n_mod_before", "k_r_plan"),
    ({"phi1_M11_0": 0.01}, "phi1_M12_0", "positive definite"),
    ({"phi2_M22_0": -0.04}, "phi2_M22_0", "> 0"),
    ({"Ts": 0.9}, "Ts", "release sample"),
    ({"Ts": 1e-9}, "Ts", "1e7 samples"),
    ({"Ts": 5e-6, "T_dec": 60.0}, "T_dec", "1e7 samples"),                 # T_dec at its maximum
])
def test_exit_initialization_refuses_infeasible_settings(fmu_file, params, name, words):
    """fmi2Error from exitInitializationMode with a message naming the parameter, its value and why;
    the instance stays in initialization mode, so fixing the value and retrying works."""
    c, status = exit_init_status(fmu_file, params)
    try:
        assert status == ERROR
        msg = c.log_text(ERROR)
        assert name in msg and words in msg, msg
        value = params.get(name, c.vars[name].start)
        assert f"{float(value):g}" in msg or str(value) in msg, msg
        # fix it: back to the defaults, retry
        c.set({n: c.vars[n].start for n in params})
        assert c.status(c.slave.exitInitializationMode) == 0
        assert c.get("k_r_plan") > 0
    finally:
        c.close()


def test_off_grid_release_time_is_logged_with_offset(fmu_file):
    with Controller(fmu_file, {"t_c": 0.05}) as c:
        t_r, k_r = c.get("t_r_plan", "k_r_plan")
        assert k_r == round(t_r / 0.006)
        warn = [m for s, cat, m in c.messages if s == 1 and cat == "logStatusWarning"]
        assert any("not on the sample grid" in m and "offset" in m for m in warn)


# --- call sequence and time grid --------------------------------------------------------------

def test_illegal_call_sequence_is_refused_and_logged(fmu_file):
    with Controller(fmu_file, initialize=False) as c:
        assert c.status(c.slave.doStep, 0.0, 0.006) == ERROR            # before initialization
        assert "Illegal call sequence" in c.log_text(ERROR)
        assert c.status(c.slave.exitInitializationMode) == ERROR        # not in initialization mode
        assert c.status(c.slave.getReal, [c.vars["tau1"].valueReference]) == ERROR  # not yet readable
        c.initialize({})
        n = len(c.messages)
        assert c.status(c.slave.setupExperiment, None, 0.0) == ERROR
        assert c.status(c.slave.enterInitializationMode) == ERROR
        assert all("Illegal call sequence" in m for _, _, m in c.messages[n:])
        # a fixed parameter cannot change after initialization, an output never
        assert c.status(c.slave.setReal, [c.vars["KD1"].valueReference], [3.0]) == ERROR
        assert "KD1" in c.log_text(ERROR) and "fixed" in c.log_text(ERROR)
        assert c.status(c.slave.setReal, [c.vars["tau1"].valueReference], [1.0]) == ERROR
        assert c.status(c.slave.setBoolean, [c.vars["release"].valueReference], [True]) == ERROR
        assert c.status(c.slave.getReal, [9999]) == ERROR
        assert "9999" in c.log_text(ERROR)
        c.slave.terminate()
        assert c.status(c.slave.doStep, c.t, 0.006) == ERROR


@pytest.mark.parametrize("h", [0.0, -0.006, math.nan, math.inf, 0.006 * 1.5e12])
def test_step_size_must_be_positive_and_at_most_1e12_samples(fmu_file, h):
    """Any positive step is accepted (tests/controller/test_fmu_steps.py); zero, negative, NaN, infinite and
    steps of more than 1e12 Ts are refused naming the step size, and nothing moves."""
    with Controller(fmu_file) as c:
        assert c.status(c.slave.doStep, 0.0, h) == ERROR
        assert "communicationStepSize" in c.log_text(ERROR) and "1e+12 samples" in c.log_text(ERROR)
        c.step([0, 0, 0, 0])  # still usable, and time did not move
        assert c.get("qd1") == 0.0 and c.k == 1


def test_communication_point_must_be_the_fmu_time(fmu_file):
    with Controller(fmu_file) as c:
        c.step([0, 0, 0, 0])
        assert c.status(c.slave.doStep, 0.0, 0.006) == ERROR          # repeats t_0
        assert c.status(c.slave.doStep, 0.012, 0.006) == ERROR        # skips t_1
        assert c.status(c.slave.doStep, math.nan, 0.006) == ERROR
        assert c.status(c.slave.doStep, 0.006, math.nan) == ERROR
        assert "current time" in c.log_text(ERROR)
        # rounding of a master's time arithmetic (here 1e-15 s) is within the tolerance
        c.slave.doStep(0.006 + 1e-15, 0.006)
        assert c.get("qd1") == c.get("qd1")


def test_a_step_of_m_samples_performs_m_samples(fmu_file):
    """doStep(t, 3 Ts) gives the same outputs as three doStep(t, Ts) with the same held inputs."""
    u = [0.01, -0.02, 0.3, 0.4]
    names = ["tau1", "tau2", "qd1", "qd2_dot", "phi1_M11", "phi2_Mg2", "sat_count"]
    with Controller(fmu_file, {"mode": 1}) as a, Controller(fmu_file, {"mode": 1}) as b:
        a.step(u, samples=1)
        b.step(u, samples=1)
        a.step(u, samples=3)
        for _ in range(3):
            b.step(u)
        assert a.get(*names) == b.get(*names)
        assert a.t == b.t


@pytest.mark.parametrize("subsample", [0, 1])
def test_time_is_start_time_plus_n_Ts(fmu_file, subsample):
    """startTime 1.5 s, a plan off the sample grid: the release happens at startTime + k_r Ts, or
    with release_subsample at the planned instant startTime + t_r_plan itself (release_delay
    after the sample before it), and doStep points follow the grid without drift over 400
    samples."""
    with Controller(fmu_file, {"mode": 0, "release_on_grid": 0, "release_subsample": subsample},
                    start_time=1.5) as c:
        k_r, t_r = c.get("k_r_plan"), c.get("t_r_plan")
        assert abs(t_r - k_r * 0.006) > 1e-6
        for k in range(400):
            c.slave.doStep(1.5 + k * 0.006, 0.006)
            c.k += 1
        if subsample:
            assert c.get("t_release") == pytest.approx(1.5 + math.floor(t_r / 0.006) * 0.006, abs=1e-12)
            assert c.get("t_release") + c.get("release_delay") == pytest.approx(1.5 + t_r, abs=1e-12)
        else:
            assert c.get("t_release") == pytest.approx(1.5 + k_r * 0.006, abs=1e-12)
            assert c.get("release_delay") == 0.0


def test_simulate_fmu_runs_the_default_experiment(fmu_file):
    """fmpy's simulate_fmu with the DefaultExperiment (0 .. 1.2 s, 6 ms) steps 200 samples and
    sees the release once."""
    res = simulate_fmu(str(fmu_file), output=["release", "qd1", "stage"], start_values={"mode": 0})
    assert res["time"][-1] == pytest.approx(1.2)
    rel = res["release"].astype(int)
    assert np.count_nonzero(np.diff(rel) == 1) == 1


# --- unsupported functions, logging -------------------------------------------------------------

def test_unsupported_functions_return_error_or_discard_with_a_message(fmu_file):
    with Controller(fmu_file) as c:
        s = c.slave
        vr = c.vars["tau1"].valueReference
        assert c.status(s.getDirectionalDerivative, [vr], [c.vars["theta1_m"].valueReference], [1.0]) == ERROR
        assert c.status(s.setRealInputDerivatives, [c.vars["theta1_m"].valueReference], [1], [0.0]) == ERROR
        assert c.status(s.getRealOutputDerivatives, [vr], [1]) == ERROR
        for f in (s.getStatus, s.getRealStatus, s.getIntegerStatus, s.getBooleanStatus):
            assert c.status(f, 0) == DISCARD
        assert c.status(s.cancelStep) == ERROR
        text = c.log_text(ERROR)
        for name in ("fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives",
                     "fmi2GetRealStatus", "fmi2CancelStep"):
            assert name in text


def test_set_debug_logging_honours_categories(fmu_file):
    """loggingOn=False: no events/warnings (errors are always reported); only logEvents on: the plan
    event is logged but not the off-grid warning."""
    with Controller(fmu_file, {"t_c": 0.05}, logging_on=False) as c:
        assert [m for s, _, m in c.messages if s < ERROR] == []
    with Controller(fmu_file, initialize=False, logging_on=False) as c:
        c.slave.setDebugLogging(True, ["logEvents"])
        c.initialize({"t_c": 0.05})
        cats = {cat for _, cat, _ in c.messages}
        assert cats == {"logEvents"}
        assert c.status(c.slave.setDebugLogging, True, ["noSuchCategory"]) == 0  # a warning, not an error


# --- reset, FMU state, serialization, independence ---------------------------------------------

def test_reset_restores_start_values(fmu_file):
    md = read_model_description(str(fmu_file))
    params = [v for v in md.modelVariables if v.causality in ("parameter", "input")]
    with Controller(fmu_file, {"mode": 1, "KD1": 3.0, "x_r": 0.25, "phi1_M11_0": 0.2, "n_mod_after": 2}) as c:
        for _ in range(60):
            c.step([0.1, 0.1, 1.0, 1.0])
        c.slave.reset()
        c.slave.setupExperiment(startTime=0.0)
        c.slave.enterInitializationMode()
        for v in params:
            val = c.get(v.name)
            start = {"true": 1.0, "false": 0.0}.get(v.start) if v.type == "Boolean" else float(v.start)
            assert float(val) == start, v.name
        c.slave.exitInitializationMode()
        assert c.get("release") is False or c.get("release") == 0
        assert c.get("t_release") == -1.0 and c.get("sat_count") == 0
        assert c.get("phi1_M11") == float(c.vars["phi1_M11_0"].start)


def trace(c, n, u=(0.02, -0.01, 0.5, 0.7)):
    rows = []
    for _ in range(n):
        c.step(list(u))
        rows.append(c.get("tau1", "tau2", "phi1_M11", "phi2_M12", "e_y_pred", "t_R", "release", "sat_count"))
    return rows


def test_get_set_fmu_state_replays_exactly(fmu_file):
    with Controller(fmu_file) as c:
        trace(c, 40)
        k = c.k
        state = c.slave.getFMUstate()
        first = trace(c, 20)
        c.slave.setFMUstate(state)
        c.k = k
        assert trace(c, 20) == first
        c.slave.freeFMUstate(state)


def test_serialized_state_restores_in_another_instance(fmu_file):
    with Controller(fmu_file) as a, Controller(fmu_file) as b:
        trace(a, 45)
        s = a.slave.getFMUstate()
        blob = a.slave.serializeFMUstate(s)
        a.slave.freeFMUstate(s)
        expected = trace(a, 15)
        s2 = b.slave.deSerializeFMUstate(blob)
        b.slave.setFMUstate(s2)
        b.k = 45
        assert trace(b, 15) == expected
        # garbage is refused with a message
        assert b.status(b.slave.deSerializeFMUstate, b"x" * len(blob)) == ERROR
        assert b.status(b.slave.deSerializeFMUstate, blob[:-1]) == ERROR
        assert "DeSerialize" in b.log_text(ERROR)


def test_instances_are_independent(fmu_file):
    """Two instances with different parameters stepped interleaved give the same traces as each
    alone (all state lives in the instance)."""
    with Controller(fmu_file, {"KD1": 3.0}) as a, Controller(fmu_file, {"mode": 0}) as b:
        ra, rb = [], []
        for _ in range(30):
            ra += trace(a, 1)
            rb += trace(b, 1)
    with Controller(fmu_file, {"KD1": 3.0}) as a:
        assert trace(a, 30) == ra
    with Controller(fmu_file, {"mode": 0}) as b:
        assert trace(b, 30) == rb


# --- instantiation and setupExperiment ----------------------------------------------------------

@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("name", ["", " ", " \t\n"])
def test_an_instance_name_of_white_space_only_is_refused_with_a_message(version, name, tmp_path):
    """FMI 2 and 3: the instance name must have a character that is not white space."""
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave
    from cosim.fmus import build_fmu
    fmu = build_fmu(fmi_version=version)
    md = read_model_description(str(fmu))
    d = extract(str(fmu), unzipdir=str(tmp_path / "fmu"))
    messages = []
    args = dict(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier)
    if version == 2:
        from fmpy.fmi2 import (calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, free)
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(lambda env, inst, status, cat, msg: messages.append(msg.decode()))
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        slave = FMU2Slave(instanceName=name, **args)
        with pytest.raises(Exception, match="instantiate"):
            slave.instantiate(callbacks=cb)
    else:
        slave = FMU3Slave(instanceName=name, **args)
        with pytest.raises(Exception, match="instantiate"):
            slave.instantiate(logMessage=lambda env, status, cat, msg: messages.append(msg.decode()))
    assert any("missing instance name" in m and "white space" in m for m in messages), messages
    slave.freeLibrary()


def test_setup_experiment_refuses_a_stop_time_before_the_start_or_not_finite(fmu_file):
    for start, stop in ((0.0, -0.006), (1.0, 0.999), (0.0, math.nan), (0.0, math.inf), (math.nan, 1.0)):
        with Controller(fmu_file, initialize=False) as c:
            assert c.status(c.slave.setupExperiment, None, start, stop) == ERROR, (start, stop)
            log = c.log_text(ERROR)
            assert "fmi2SetupExperiment" in log and ("stopTime" in log or "startTime" in log), log
            assert c.status(c.slave.enterInitializationMode) == 0    # still instantiated, usable
    with Controller(fmu_file, initialize=False) as c:                 # stop = start, or none, is fine
        assert c.status(c.slave.setupExperiment, None, 0.5, 0.5) == 0
