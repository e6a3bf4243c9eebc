"""The co-simulation master of the throwing robot: steps the controller FMU and the Exudyn plant at
the sample period, runs the paper experiment and campaigns, writes traces, tables and figures.

    import cosim
    throw = cosim.simulate_throw()                 # one throw of the paper scenario (a ThrowResult)
    series = cosim.simulate_throws(throws=10)      # a carried series (estimates, landing learnt)
    cosim.plot_result(throw)                       # a figure of it
    exp = cosim.run_experiment()                   # the paper experiment into runs/paper/
    camp = cosim.run_campaign("C.toml", out="runs/c")
    cal = cosim.calibrate_belt()                   # the belt stiffness from nominal throws
    design = cosim.plan(x_e=-2.2)                  # design maps and release point for a mark
    cosim.build()                                  # the FMUs and the SSP into fmus/

The modules, in layers: each imports only from the layers above it (tests/system/test_import_layers.py
checks it, and that there is no import circle):

    files                 atomic writes
    presets, scenario,    controller presets; the settings (TOML, checks, the paper scenario's
    fmus                  defaults in data/paper.toml); where the FMUs are, built on demand
    exchange              the C function that makes a sample's four FMI calls in one (exchange.c)
    trajectory, maps      the throwing trajectory (Eq. 15-18); the design maps (Figs. 4-7)
    controller_fmu, trace the controller FMU in fmpy (and the FMU's check of the settings); the
                          record of a throw (columns, units, CSV)
    master                one co-simulated throw: the call order of the master (run_throw)
    store, tasks          the run folder (rows, Parquet, lock, status); one throw as a task
    executor              many throws on this process, a process pool or Dask
    campaign_file         the campaign file's points and settings
    tables                Table 1 and the summaries, from rows
    trace_flight          a recorded trace's settings and flight
    figures, report, animate
    experiment, campaign, calibrate
    ssp                   the SSP of the closed loop (controller and plant FMU)
    api, cli              one call per job; the `cosim` command
"""
from cosim.api import (build, calibrate_belt, plan, plot_result, run_campaign, run_experiment, simulate_throw,
                       simulate_throws)

__all__ = ["simulate_throw", "simulate_throws", "run_experiment", "run_campaign", "calibrate_belt", "plan", "build", "plot_result"]

# the layers of the docstring, top (imported by the others) to bottom
LAYERS = (
    ("files",),
    ("presets", "scenario", "fmus"),
    ("exchange",),
    ("trajectory",),
    ("maps",),
    ("controller_fmu", "trace"),
    ("master",),
    ("store", "tasks"),
    ("executor",),
    ("campaign_file",),
    ("tables",),
    ("trace_flight",),
    ("figures",),
    ("report", "animate"),
    ("experiment", "campaign", "calibrate"),
    ("ssp",),
    ("api",),
    ("cli",),
)
