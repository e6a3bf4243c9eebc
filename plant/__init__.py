"""The throwing robot's plant in Exudyn."""
