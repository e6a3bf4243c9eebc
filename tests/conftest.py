"""Shared fixtures: the controller FMU, built once per test session (cosim.fmus.build_fmu), and
one co-simulated throw of the paper scenario whose controller inputs other tests replay.

The tests live in one folder per room (controller/, plant/, cosim/) plus system/ (packaging,
other tools, the SSP, the two FMUs in a loop); `python -m pytest tests/plant` runs one room. The
helpers several rooms share (tests/helpers/) are put on sys.path here."""
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

HELPERS = Path(__file__).resolve().parent / "helpers"
if str(HELPERS) not in sys.path:
    sys.path.insert(0, str(HELPERS))
# the installed pythonfmu, before any test loads the plant FMU: pythonfmu's wrapper puts the
# FMU's resources first on sys.path, and a later `import pythonfmu` would get the FMU's copy,
# which cannot build FMUs (plant/README.md, "The plant as an FMU")
import pythonfmu.builder  # noqa: F401
import plant  # noqa: F401  (likewise: the project's package, not the FMU's copy)


@pytest.fixture(scope="session")
def fmu_file():
    from cosim.fmus import build_fmu
    return build_fmu()


@dataclass(frozen=True)
class RecordedThrow:
    params: dict            # the controller FMU's parameters (proposed controller, mode 2)
    inputs: np.ndarray      # (samples, 4): theta1_m, theta2_m, omega1_m, omega2_m per sample
    names: list             # the FMU's output names, in ControllerFMU.output_names order
    types: dict             # output name -> model-description type
    outputs: np.ndarray     # (samples, len(names)): the outputs fmpy read after each doStep
    result: object          # the whole cosim.trace.ThrowResult


@pytest.fixture(scope="session")
def recorded_throw(fmu_file):
    """One undisturbed throw of the proposed controller, co-simulated with fmpy and the plant."""
    from cosim.controller_fmu import ControllerFMU, INPUTS
    from cosim.master import run_throw
    from cosim.scenario import load_scenario
    from plant import ArmPlant
    scenario = load_scenario()
    params = scenario.controller_parameters(2)
    with ControllerFMU(fmu_file) as ctl:
        result = run_throw(ctl, ArmPlant(scenario.plant), params)
        names = list(ctl.output_names)
        types = {n: ctl.variables[n].type for n in names}
    a = result.columns.index(names[0])
    inputs = np.column_stack([result.column(n) for n in INPUTS])
    return RecordedThrow(params, inputs, names, types, result.data[:, a:a + len(names)], result)
