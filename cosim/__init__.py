"""Co-simulation master for the throwing robot: steps the controller FMU and the Exudyn plant.

    import cosim
    result = cosim.simulate_throw()          # one throw of the paper scenario (a ThrowResult)
    exp = cosim.run_experiment()             # the paper experiment into runs/paper/
"""
from cosim.api import run_experiment, simulate_throw

__all__ = ["simulate_throw", "run_experiment"]
