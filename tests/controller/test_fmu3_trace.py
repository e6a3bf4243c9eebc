"""The FMI 3.0 build of the controller gives the same co-simulated throw as the FMI 2.0 build:
same model sources, same arithmetic, so the traces must be bit-identical (not merely close)."""
from __future__ import annotations

import numpy as np
import pytest

from cosim.fmus import build_fmu, fmu_path
from cosim.controller_fmu import ControllerError, ControllerFMU
from cosim.master import run_throw
from cosim.scenario import load_scenario
from plant import ArmPlant


@pytest.fixture(scope="module")
def scenario():
    return load_scenario()


def _throw(version: int, scenario, mode: int):
    with ControllerFMU(build_fmu(fmi_version=version)) as ctl:
        assert ctl.fmi_version == version
        result = run_throw(ctl, ArmPlant(scenario.plant), scenario.controller_parameters(mode))
        return result, ctl.output_names


@pytest.mark.parametrize("mode", [0, 1, 2])
def test_fmi3_trace_is_bit_identical_to_fmi2(scenario, mode):
    """Every column of the trace (inputs, all 32 outputs, plant state) and the outcome agree
    exactly, for the nominal, adaptive and adaptive + release-time-modification controllers."""
    r2, names2 = _throw(2, scenario, mode)
    r3, names3 = _throw(3, scenario, mode)
    assert names2 == names3 and r2.columns == r3.columns and r2.units == r3.units
    assert r2.data.shape == r3.data.shape and r2.data.shape[0] > 100
    assert np.array_equal(r2.data, r3.data, equal_nan=True)
    assert r2.release_time == r3.release_time
    assert r2.predicted_error == r3.predicted_error and r2.target_error == r3.target_error
    assert r2.final_estimates == r3.final_estimates


def test_fmi3_time_variable_follows_the_sample_grid(scenario):
    """FMI 3's independent variable (VR 0) reads startTime + n Ts after n samples."""
    with ControllerFMU(build_fmu(fmi_version=3)) as ctl:
        ctl.start_throw(scenario.controller_parameters(2), (0.0, 0.0, 0.0, 0.0), start_time=1.5)
        for k in range(10):
            ctl.sample(1.5 + k * ctl.Ts, (0.0, 0.0, 0.0, 0.0))
        assert ctl.slave.getFloat64([0])[0] == 1.5 + 10 * 0.006


def test_fmi3_reports_the_same_error_as_fmi2(scenario):
    """A refused parameter raises ControllerError with the FMU's own log line in both versions."""
    texts = []
    for version in (2, 3):
        with ControllerFMU(build_fmu(fmi_version=version)) as ctl:
            with pytest.raises(ControllerError) as err:
                ctl.start_throw({**scenario.controller_parameters(2), "Ts": -0.006}, (0.0, 0.0, 0.0, 0.0))
            texts.append(str(err.value).split("\n", 1)[1])
            assert "Parameter Ts = -0.006 is out of range: it must be > 0" in ctl.messages[-1]
    assert texts[0] == texts[1]


def test_fmu_path_names_both_versions():
    assert fmu_path(2).name == "ThrowController.fmu" and fmu_path(3).name == "ThrowController3.fmu"
    assert fmu_path() == fmu_path(2)
    with pytest.raises(ValueError, match="fmi_version must be 2 or 3"):
        fmu_path(1)
