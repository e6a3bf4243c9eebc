"""fmi3EnterInitializationMode checks its times: a startTime that is not finite or beyond 1e9 s
(the sample grid startTime + k Ts would lose its precision), and a defined stopTime before
startTime, are refused with fmi3Error and a log message naming the argument; the instance stays
usable (a valid call then succeeds and a throw runs)."""
from __future__ import annotations

import math

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave


@pytest.fixture(scope="module")
def unpacked(tmp_path_factory):
    from cosim.fmus import build_fmu
    path = build_fmu(fmi_version=3)
    md = read_model_description(str(path))
    return md, extract(str(path), unzipdir=str(tmp_path_factory.mktemp("fmu3")))


def _instance(unpacked):
    md, folder = unpacked
    log = []
    s = FMU3Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="times")
    s.instantiate(loggingOn=True, logMessage=lambda env, status, category, message: log.append((status, message.decode())))
    return s, log


@pytest.mark.parametrize("kw, words", [
    (dict(startTime=1e300), ["startTime = 1.0000000000000001e+300", "[-1e9, 1e9]"]),
    (dict(startTime=-2e9), ["startTime = -2000000000", "[-1e9, 1e9]"]),
    (dict(startTime=math.nan), ["startTime = nan", "finite"]),
    (dict(startTime=0.0, stopTime=-1.0), ["stopTime = -1 s", ">= startTime = 0 s"]),
    (dict(startTime=5.0, stopTime=1.0), ["stopTime = 1 s", ">= startTime = 5 s"]),
    (dict(startTime=0.0, stopTime=math.inf), ["stopTime = inf", "finite"]),
])
def test_bad_start_or_stop_time_is_refused_naming_it(unpacked, kw, words):
    s, log = _instance(unpacked)
    try:
        with pytest.raises(FMICallException) as info:
            s.enterInitializationMode(**kw)
        assert info.value.status == 3                      # fmi3Error
        status, text = log[-1]
        assert status == 3 and text.startswith("fmi3EnterInitializationMode:"), log
        for w in words:
            assert w in text, text
        # the instance is still in the instantiated state: a valid call goes through
        s.enterInitializationMode(startTime=0.0, stopTime=2.0)
        s.exitInitializationMode()
        s.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.006)
    finally:
        s.terminate()
        s.freeInstance()


@pytest.mark.parametrize("kw", [dict(startTime=0.0), dict(startTime=1e9, stopTime=1e9), dict(startTime=-3.0, stopTime=2.0)])
def test_valid_times_are_accepted(unpacked, kw):
    s, log = _instance(unpacked)
    try:
        s.enterInitializationMode(**kw)
        assert not [m for st, m in log if st >= 3], log
    finally:
        s.freeInstance()
