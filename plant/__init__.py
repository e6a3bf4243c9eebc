"""The throwing robot's plant in Exudyn: the arm with its belt, friction, encoders and the thrown
object. The stepping interface is documented in plant/README.md (the one place)."""

from .config import PlantConfig, rigid_parameters, rigid_model_torque, belt_mode_hz
from .arm import ArmPlant, PlantState, FlightResult
from .disturbance import Disturbance, DisturbanceRealisation

__all__ = ["PlantConfig", "rigid_parameters", "rigid_model_torque", "belt_mode_hz",
           "ArmPlant", "PlantState", "FlightResult", "Disturbance", "DisturbanceRealisation"]
