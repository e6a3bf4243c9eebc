"""The controller FMU's C sources and its build (build_fmu.py, variables.py), installed with the
project as package data so that `cosim build` can compile the FMU from any installation."""
