"""One call per job, in the spirit of fmpy's `simulate_fmu`:

    import cosim
    result = cosim.simulate_throw()                       # one throw of the paper scenario
    result = cosim.simulate_throw("my.toml", controller="nominal", throw_index=3)
    exp = cosim.run_experiment(out="runs/paper")          # the paper experiment (Table 1, Fig. 9)

`config` is None (the paper scenario), a path to a scenario TOML file, a dict of tables (as in the
file) or a `cosim.scenario.Scenario`. The controller FMU is built on first use (`fmu=` takes
another one).
"""
from __future__ import annotations

from pathlib import Path

from cosim import experiment, master, runner
from cosim.scenario import Scenario, check_with_fmu, load_scenario


def controller_fmu(fmi_version: int = 2, fmu: str | Path | None = None) -> Path:
    """The controller FMU to use: `fmu` if given, else the one built from the sources (built now
    if missing or stale)."""
    if fmu is not None:
        path = Path(fmu)
        if not path.is_file():
            raise FileNotFoundError(f"controller FMU not found: {path} (build it with `cosim build`)")
        return path
    from cosim.fmu import build_fmu
    return build_fmu(fmi_version=fmi_version)


def scenario_of(config, fmu_path: Path, *, seed: int | None = None, throws: int | None = None,
                out: str | Path | None = None, check: bool = True) -> Scenario:
    """The validated scenario of `config`, with the experiment overrides applied; every setting
    the FMU refuses is reported here, before any throw (ValueError / SettingsError)."""
    from fmpy import read_model_description
    experiment_overrides = {k: v for k, v in (("seed", seed), ("n_throws", throws),
                                              ("out", None if out is None else str(out))) if v is not None}
    overrides = {"experiment": experiment_overrides} if experiment_overrides else None
    md = read_model_description(str(fmu_path))
    if isinstance(config, Scenario):
        scenario = load_scenario(overrides=_merge_tables(config.tables(), overrides), model_description=md)
        scenario.source = config.source
    elif isinstance(config, dict):
        scenario = load_scenario(overrides=_merge_tables(config, overrides), model_description=md)
        scenario.source = "settings given as a dict"
    else:
        scenario = load_scenario(config, model_description=md, overrides=overrides)
    if check:
        check_with_fmu(scenario, fmu_path, {name: runner.PRESETS[name] for name in experiment.SERIES})
    return scenario


def _merge_tables(base: dict, extra: dict | None) -> dict:
    out = {k: dict(v) for k, v in base.items()}
    for table, values in (extra or {}).items():
        out.setdefault(table, {}).update(values)
    return out


def simulate_throw(config=None, controller: str = "proposed", *, throw_index: int | None = None,
                   fmi_version: int = 2, fmu: str | Path | None = None, parameters: dict | None = None,
                   t_max: float | None = None, record: bool = True) -> master.ThrowResult:
    """Co-simulate one throw and return its ThrowResult (trace with units, release time, predicted
    and measured target error, the flight, the final estimates).

    controller: a preset name (nominal, adaptive, paper, proposed); parameters: FMU parameters on
    top of it; throw_index: the disturbance realisation of that throw of the experiment (its seed
    from [experiment] seed; None: undisturbed)."""
    if controller not in runner.PRESETS:
        raise ValueError(f"controller = {controller!r}; allowed: {', '.join(runner.PRESETS)}")
    if throw_index is not None and (isinstance(throw_index, bool) or not isinstance(throw_index, int)
                                    or not 0 <= throw_index <= 10**6):
        raise ValueError(f"throw_index = {throw_index!r} must be an integer in [0, 1000000] or None")
    path = controller_fmu(fmi_version, fmu)
    scenario = scenario_of(config, path, check=False)
    params = scenario.controller_parameters({**runner.PRESETS[controller], **(parameters or {})})
    plant = runner.make_plant(scenario, scenario.experiment.seed, throw_index)
    with master.ControllerFMU(path) as ctl:
        return master.run_throw(ctl, plant, params, t_max=t_max or scenario.experiment.t_max, record=record)


def run_experiment(config=None, *, out: str | Path | None = None, seed: int | None = None,
                   throws: int | None = None, fmi_version: int = 2, fmu: str | Path | None = None,
                   resume: bool = False, force: bool = False, progress: bool = True, workers: int = 1,
                   scheduler: str | None = None) -> experiment.ExperimentResult:
    """The paper experiment (nominal, the paper's proposed controller and ours, `throws` each) into
    the folder `out` (default: [experiment] out): Table 1, Fig. 9, traces, rows, settings. With
    `resume`, completes an interrupted run in `out` (its settings are read from there when `config`
    is None); `force` starts over in a non-empty folder."""
    path = controller_fmu(fmi_version, fmu)
    if resume and config is None and out is not None and (Path(out) / "settings.toml").is_file():
        config = Path(out) / "settings.toml"
    scenario = scenario_of(config, path, seed=seed, throws=throws, out=out)
    return experiment.run(scenario, path, out=out, resume=resume, force=force, progress=progress,
                          workers=workers, scheduler=scheduler)


def run_campaign(config: str | Path, *, out: str | Path, workers: int | None = None, scheduler: str | None = None,
                 resume: bool = False, force: bool = False, progress: bool = True, fmi_version: int = 2,
                 fmu: str | Path | None = None):
    """A campaign (cosim.campaign: a scenario file plus a [campaign] table) into the folder `out`:
    results.parquet, campaign.toml, summary.csv, figures. workers: local processes (default: all
    cores); scheduler: the address of a Dask distributed scheduler instead. Worker processes start
    from a fresh interpreter, so a script that calls this with workers > 1 must do so under
    `if __name__ == "__main__":` (Python's rule for multiprocessing)."""
    from cosim import campaign
    path = controller_fmu(fmi_version, fmu)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= 1024):
        raise ValueError(f"workers = {workers!r} must be an integer in [1, 1024]")
    spec, base, per_point = campaign.load_campaign(config, path)
    return campaign.run(spec, base, per_point, path, Path(out), workers=workers, scheduler=scheduler,
                        resume=resume, force=force, progress=progress)
