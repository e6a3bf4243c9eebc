"""Co-simulation master for the throwing robot: steps the controller FMU and the Exudyn plant."""
