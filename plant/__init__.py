"""The throwing robot's plant in Exudyn: the arm with its belt, friction, encoders and the thrown
object. The stepping interface is documented in plant/README.md (the one place)."""

from .checks import ConfigError
from .config import PlantConfig, rigid_parameters, rigid_model_torque, belt_mode_hz
from .stepping import Numerics
from .arm import ArmPlant, PlantError, PlantState, FlightResult
from .disturbance import Disturbance, DisturbanceRealisation

__all__ = ["PlantConfig", "ConfigError", "rigid_parameters", "rigid_model_torque", "belt_mode_hz",
           "Numerics", "ArmPlant", "PlantError", "PlantState", "FlightResult", "Disturbance",
           "DisturbanceRealisation"]
