"""The throwing robot's plant in Exudyn: the arm with its belt, friction, encoders and the thrown
object. The stepping interface is documented in plant/README.md (the one place).

Exudyn's fast module (no range checks, vector extensions; results differ from the checked module
in the last digits, about 1e-13) is selected for the whole process by the environment variable
PLANT_EXUDYN_FAST=1, read here before exudyn is first imported. EXUDYN_MODULE says which module
was loaded ('exudynCPP' or 'exudynCPPfast')."""

import os as _os
import sys as _sys
import warnings as _warnings


def _select_exudyn_module() -> None:
    want_fast = _os.environ.get("PLANT_EXUDYN_FAST", "").strip().lower() in ("1", "true", "yes")
    if not want_fast:
        return
    if "exudyn" in _sys.modules:
        _warnings.warn("PLANT_EXUDYN_FAST=1 has no effect: exudyn was imported before plant",
                       RuntimeWarning, stacklevel=3)
    elif not hasattr(_sys, "exudynFast"):  # an explicit choice in code wins
        _sys.exudynFast = True


_select_exudyn_module()

import exudyn as _exudyn  # noqa: E402

from .checks import ConfigError  # noqa: E402
from .config import PlantConfig, belt_mode_hz  # noqa: E402
from .rigid import rigid_parameters, rigid_model_torque  # noqa: E402
from .numerics import Numerics  # noqa: E402
from .arm import ArmPlant, PlantError, PlantState, FlightResult  # noqa: E402
from .disturbance import Disturbance, DisturbanceRealisation  # noqa: E402

#: The compiled Exudyn module in use: 'exudynCPP' (checked, the default) or 'exudynCPPfast'.
EXUDYN_MODULE = _exudyn.SystemContainer.__module__.rsplit(".", 1)[-1]

__all__ = ["PlantConfig", "ConfigError", "rigid_parameters", "rigid_model_torque", "belt_mode_hz",
           "Numerics", "ArmPlant", "PlantError", "PlantState", "FlightResult", "Disturbance",
           "DisturbanceRealisation", "EXUDYN_MODULE"]
