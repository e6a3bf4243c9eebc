"""The controller FMU's C sources in their rooms (the model here, maths/, fmi/), its variable table
(variables.py) and its build (tools/build_fmu.py), installed with the project as package data so
that `cosim build` can compile the FMU from any installation."""
