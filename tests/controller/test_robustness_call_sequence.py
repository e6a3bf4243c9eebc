"""Every illegal call order of the FMI 2.0 co-simulation API, table-driven: for each reachable
state and each API function that the FMI 2.0 standard (section 4.2.4, state machine of a
co-simulation slave) does not allow there, the FMU returns fmi2Error, logs "<function>: Illegal
call sequence", does not crash and stays usable in its state. The functions that are allowed give
no such message. The same for the FMI 3.0 shell (step mode only), with its own table.

States StepFailed / StepCanceled / Error are not reachable in this FMU (doStep never fails in a
way that changes the state, and cancelStep is unsupported), so they are not in the tables.
"""
from __future__ import annotations

import ctypes
from ctypes import byref, c_bool, c_double, c_int, c_size_t, c_uint, c_void_p

import pytest

from cosim.fmus import build_fmu
from cosim.controller_fmu import ControllerFMU

VR = {"tau1": 50, "stage": 77, "release": 52, "theta1_m": 46}

# --- FMI 2 -------------------------------------------------------------------------------------
STATES2 = ("instantiated", "initializationMode", "stepComplete", "terminated")
GET2 = {"initializationMode", "stepComplete", "terminated"}
SET2 = {"instantiated", "initializationMode", "stepComplete"}
ALL2 = set(STATES2)
ALLOWED2 = {
    "fmi2SetDebugLogging": ALL2, "fmi2SetupExperiment": {"instantiated"},
    "fmi2EnterInitializationMode": {"instantiated"}, "fmi2ExitInitializationMode": {"initializationMode"},
    "fmi2Terminate": {"stepComplete"}, "fmi2Reset": ALL2,
    "fmi2GetReal": GET2, "fmi2GetInteger": GET2, "fmi2GetBoolean": GET2, "fmi2GetString": GET2,
    "fmi2SetReal": SET2, "fmi2SetInteger": SET2, "fmi2SetBoolean": SET2, "fmi2SetString": SET2,
    "fmi2GetFMUstate": ALL2, "fmi2SetFMUstate": ALL2, "fmi2FreeFMUstate": ALL2,
    "fmi2SerializedFMUstateSize": ALL2, "fmi2SerializeFMUstate": ALL2, "fmi2DeSerializeFMUstate": ALL2,
    "fmi2GetDirectionalDerivative": GET2, "fmi2SetRealInputDerivatives": SET2,
    "fmi2GetRealOutputDerivatives": {"stepComplete", "terminated"},
    "fmi2DoStep": {"stepComplete"}, "fmi2CancelStep": set(),           # only while a step is pending
    "fmi2GetStatus": {"stepComplete", "terminated"}, "fmi2GetRealStatus": {"stepComplete", "terminated"},
    "fmi2GetIntegerStatus": {"stepComplete", "terminated"}, "fmi2GetBooleanStatus": {"stepComplete", "terminated"},
    "fmi2GetStringStatus": {"stepComplete", "terminated"},
}
# where the FMU is more lenient than the standard for a function that is unsupported anyway (it
# then answers with "not supported" instead of "Illegal call sequence")
LENIENT2 = {("fmi2GetRealOutputDerivatives", "initializationMode"), ("fmi2CancelStep", "stepComplete"),
            ("fmi2GetStatus", "initializationMode"), ("fmi2GetRealStatus", "initializationMode"),
            ("fmi2GetIntegerStatus", "initializationMode"), ("fmi2GetBooleanStatus", "initializationMode"),
            ("fmi2GetStringStatus", "initializationMode")}


def _vr(name):
    return (c_uint * 1)(VR[name])


def _args2(name, ctl):
    """Valid arguments of each function (a call that is allowed must not fail for a bad argument)."""
    st = c_void_p()
    f = ctl.slave._functions
    if name in ("fmi2SetFMUstate", "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate"):
        assert f["fmi2GetFMUstate"](ctl.slave.component, byref(st)) == 0
    size = c_size_t(0)
    if name in ("fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate"):
        assert f["fmi2SerializedFMUstateSize"](ctl.slave.component, st, byref(size)) == 0
    buf = (ctypes.c_char * max(size.value, 1))()
    if name == "fmi2DeSerializeFMUstate":
        assert f["fmi2SerializeFMUstate"](ctl.slave.component, st, buf, size) == 0
    return {
        "fmi2SetDebugLogging": (True, 0, None), "fmi2SetupExperiment": (False, 0.0, 0.0, False, 0.0),
        "fmi2EnterInitializationMode": (), "fmi2ExitInitializationMode": (), "fmi2Terminate": (), "fmi2Reset": (),
        "fmi2GetReal": (_vr("tau1"), 1, (c_double * 1)()), "fmi2GetInteger": (_vr("stage"), 1, (c_int * 1)()),
        "fmi2GetBoolean": (_vr("release"), 1, (c_int * 1)()), "fmi2GetString": (_vr("tau1"), 0, (ctypes.c_char_p * 1)()),
        "fmi2SetReal": (_vr("theta1_m"), 1, (c_double * 1)(0.0)), "fmi2SetInteger": (_vr("stage"), 0, (c_int * 1)()),
        "fmi2SetBoolean": (_vr("release"), 0, (c_int * 1)()), "fmi2SetString": (_vr("tau1"), 0, (ctypes.c_char_p * 1)()),
        "fmi2GetFMUstate": (byref(c_void_p()),), "fmi2SetFMUstate": (st,), "fmi2FreeFMUstate": (byref(c_void_p()),),
        "fmi2SerializedFMUstateSize": (st, byref(c_size_t())), "fmi2SerializeFMUstate": (st, buf, size),
        "fmi2DeSerializeFMUstate": (buf, size, byref(c_void_p())),
        "fmi2GetDirectionalDerivative": (_vr("tau1"), 0, _vr("theta1_m"), 0, (c_double * 1)(), (c_double * 1)()),
        "fmi2SetRealInputDerivatives": (_vr("theta1_m"), 0, (c_int * 1)(1), (c_double * 1)()),
        "fmi2GetRealOutputDerivatives": (_vr("tau1"), 0, (c_int * 1)(1), (c_double * 1)()),
        "fmi2DoStep": (0.0, 0.006, True), "fmi2CancelStep": (),
        "fmi2GetStatus": (0, byref(c_int())), "fmi2GetRealStatus": (0, byref(c_double())),
        "fmi2GetIntegerStatus": (0, byref(c_int())), "fmi2GetBooleanStatus": (0, byref(c_int())),
        "fmi2GetStringStatus": (0, byref(ctypes.c_char_p())),
    }[name]


def _enter2(ctl, state):
    s = ctl.slave
    if state != "instantiated":
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
    if state in ("stepComplete", "terminated"):
        s.exitInitializationMode()
    if state == "terminated":
        s.terminate()


@pytest.fixture(scope="module")
def fmu2():
    return build_fmu(fmi_version=2)


@pytest.fixture(scope="module")
def fmu3():
    return build_fmu(fmi_version=3)


def _still_in_state2(ctl, state):
    """After a refused call the instance is still in `state`: a call allowed there still works."""
    f, c = ctl.slave._functions, ctl.slave.component
    if state == "instantiated":
        assert f["fmi2SetupExperiment"](c, False, 0.0, 0.0, False, 0.0) == 0
    elif state == "initializationMode":
        assert f["fmi2ExitInitializationMode"](c) == 0
    elif state == "stepComplete":
        assert f["fmi2DoStep"](c, 0.0, 0.006, True) == 0
    else:
        assert f["fmi2GetReal"](c, _vr("tau1"), 1, (c_double * 1)()) == 0
        assert f["fmi2DoStep"](c, 0.0, 0.006, True) == 3


def test_fmi2_table_covers_the_whole_cs_api(fmu2):
    with ControllerFMU(fmu2) as ctl:
        exported = {n for n in ctl.slave._functions if n not in ("fmi2GetTypesPlatform", "fmi2GetVersion",
                                                                 "fmi2Instantiate", "fmi2FreeInstance")}
    assert exported == set(ALLOWED2)


@pytest.mark.parametrize("state", STATES2)
@pytest.mark.parametrize("name", sorted(ALLOWED2))
def test_fmi2_call_outside_its_states_is_refused_and_logged(fmu2, state, name):
    with ControllerFMU(fmu2) as ctl:
        _enter2(ctl, state)
        f = ctl.slave._functions[name]
        args = _args2(name, ctl)
        n0 = len(ctl.messages)
        status = f(ctl.slave.component, *args)
        log = ctl.messages[n0:]
        illegal = [m for m in log if "Illegal call sequence" in m]
        if state in ALLOWED2[name] or (name, state) in LENIENT2:
            assert not illegal, log
        else:
            assert status == 3, (name, state, status)
            assert illegal and illegal[0].startswith("[Error] logStatusError: " + name), log
            _still_in_state2(ctl, state)


# --- FMI 3 -------------------------------------------------------------------------------------
STATES3 = ("instantiated", "initializationMode", "stepMode", "terminated")
GET3 = {"initializationMode", "stepMode", "terminated"}
SET3 = {"instantiated", "initializationMode", "stepMode"}
ALL3 = set(STATES3)
TYPES3 = ("Float32", "Float64", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64",
          "Boolean", "String", "Binary", "Clock")
ALLOWED3 = {
    "fmi3SetDebugLogging": ALL3, "fmi3EnterInitializationMode": {"instantiated"},
    "fmi3ExitInitializationMode": {"initializationMode"}, "fmi3Terminate": {"stepMode"}, "fmi3Reset": ALL3,
    **{f"fmi3Get{t}": GET3 for t in TYPES3}, **{f"fmi3Set{t}": SET3 for t in TYPES3},
    "fmi3GetFMUState": ALL3, "fmi3SetFMUState": ALL3, "fmi3FreeFMUState": ALL3,
    "fmi3SerializedFMUStateSize": ALL3, "fmi3SerializeFMUState": ALL3, "fmi3DeserializeFMUState": ALL3,
    "fmi3DoStep": {"stepMode"},
    # no event mode, clocks, configuration mode or Model Exchange in this FMU: never allowed
    **{n: set() for n in ("fmi3EnterEventMode", "fmi3EnterStepMode", "fmi3EnterConfigurationMode",
                          "fmi3ExitConfigurationMode", "fmi3EvaluateDiscreteStates", "fmi3UpdateDiscreteStates",
                          "fmi3EnterContinuousTimeMode", "fmi3SetTime", "fmi3GetNumberOfContinuousStates",
                          "fmi3ActivateModelPartition", "fmi3GetIntervalDecimal", "fmi3SetIntervalDecimal",
                          "fmi3GetShiftDecimal", "fmi3SetShiftDecimal")},
}


def _args3(name, ctl):
    c, f = ctl.slave.component, ctl.slave._functions
    st = c_void_p()
    size = c_size_t(0)
    if name in ("fmi3SetFMUState", "fmi3SerializedFMUStateSize", "fmi3SerializeFMUState", "fmi3DeserializeFMUState"):
        assert f["fmi3GetFMUState"](c, byref(st)) == 0
        assert f["fmi3SerializedFMUStateSize"](c, st, byref(size)) == 0
    buf = (ctypes.c_uint8 * max(size.value, 1))()
    if name == "fmi3DeserializeFMUState":
        assert f["fmi3SerializeFMUState"](c, st, buf, size) == 0
    if name == "fmi3GetFloat64":
        return _vr("tau1"), 1, (c_double * 1)(), 1
    if name == "fmi3GetInt32":
        return _vr("stage"), 1, (ctypes.c_int32 * 1)(), 1
    if name == "fmi3GetBoolean":
        return _vr("release"), 1, (c_bool * 1)(), 1
    if name == "fmi3SetFloat64":
        return _vr("theta1_m"), 1, (c_double * 1)(0.0), 1
    if name in ("fmi3GetBinary", "fmi3SetBinary"):
        return _vr("tau1"), 0, None, None, 0
    if name in ("fmi3GetClock", "fmi3SetClock"):
        return _vr("tau1"), 0, None
    if name[:7] in ("fmi3Get", "fmi3Set") and name[7:] in TYPES3:
        return _vr("tau1"), 0, None, 0
    b = c_bool()
    return {
        "fmi3SetDebugLogging": (True, 0, None), "fmi3EnterInitializationMode": (False, 0.0, 0.0, False, 0.0),
        "fmi3ExitInitializationMode": (), "fmi3Terminate": (), "fmi3Reset": (),
        "fmi3GetFMUState": (byref(c_void_p()),), "fmi3SetFMUState": (st,), "fmi3FreeFMUState": (byref(c_void_p()),),
        "fmi3SerializedFMUStateSize": (st, byref(c_size_t())), "fmi3SerializeFMUState": (st, buf, size),
        "fmi3DeserializeFMUState": (buf, size, byref(c_void_p())),
        "fmi3DoStep": (0.0, 0.006, True, byref(b), byref(c_bool()), byref(c_bool()), byref(c_double())),
        "fmi3EnterEventMode": (), "fmi3EnterStepMode": (), "fmi3EnterConfigurationMode": (),
        "fmi3ExitConfigurationMode": (), "fmi3EvaluateDiscreteStates": (),
        "fmi3UpdateDiscreteStates": tuple(byref(x) for x in (c_bool(), c_bool(), c_bool(), c_bool(), c_bool(), c_double())),
        "fmi3EnterContinuousTimeMode": (), "fmi3SetTime": (0.0,), "fmi3GetNumberOfContinuousStates": (byref(c_size_t()),),
        "fmi3ActivateModelPartition": (0, 0.0),
        "fmi3GetIntervalDecimal": (_vr("tau1"), 0, (c_double * 1)(), (c_int * 1)()),
        "fmi3SetIntervalDecimal": (_vr("tau1"), 0, (c_double * 1)()),
        "fmi3GetShiftDecimal": (_vr("tau1"), 0, (c_double * 1)()),
        "fmi3SetShiftDecimal": (_vr("tau1"), 0, (c_double * 1)()),
    }[name]


def _enter3(ctl, state):
    s = ctl.slave
    if state != "instantiated":
        s.enterInitializationMode(startTime=0.0)
    if state in ("stepMode", "terminated"):
        s.exitInitializationMode()
    if state == "terminated":
        s.terminate()


def _still_in_state3(ctl, state):
    f, c = ctl.slave._functions, ctl.slave.component
    out = [c_bool(), c_bool(), c_bool(), c_double()]
    step = lambda: f["fmi3DoStep"](c, 0.0, 0.006, True, *[byref(x) for x in out])  # noqa: E731
    if state == "instantiated":
        assert f["fmi3EnterInitializationMode"](c, False, 0.0, 0.0, False, 0.0) == 0
    elif state == "initializationMode":
        assert f["fmi3ExitInitializationMode"](c) == 0
    elif state == "stepMode":
        assert step() == 0 and out[3].value == 0.006
    else:
        assert f["fmi3GetFloat64"](c, _vr("tau1"), 1, (c_double * 1)(), 1) == 0
        assert step() == 3


@pytest.mark.parametrize("state", STATES3)
@pytest.mark.parametrize("name", sorted(ALLOWED3))
def test_fmi3_call_outside_its_states_is_refused_and_logged(fmu3, state, name):
    with ControllerFMU(fmu3) as ctl:
        _enter3(ctl, state)
        args = _args3(name, ctl)
        n0 = len(ctl.messages)
        status = ctl.slave._functions[name](ctl.slave.component, *args)
        log = ctl.messages[n0:]
        illegal = [m for m in log if "Illegal call sequence" in m]
        if state in ALLOWED3[name]:
            assert not illegal and status == 0, (log, status)
        else:
            assert status == 3, (name, state, status)
            assert illegal and illegal[0].startswith("[Error] logStatusError: " + name), log
            _still_in_state3(ctl, state)
