"""One call per job, in the spirit of fmpy's `simulate_fmu`; `import cosim` offers them all:

    import cosim
    throw = cosim.simulate_throw()                        # one throw of the paper scenario
    series = cosim.simulate_throws(throws=10, throw_index=0)   # ten carried throws, learning
    cosim.plot_result(throw)                              # its angles, torques, estimates, flight
    exp = cosim.run_experiment(out="runs/paper")          # the paper experiment (Table 1, Fig. 9)
    camp = cosim.run_campaign("examples/campaign_belt_payload.toml", out="runs/c")
    cal = cosim.calibrate_belt("my_robot.toml")           # the belt stiffness from nominal throws
    design = cosim.plan(x_e=-2.2)                         # the design maps and the release point
    paths = cosim.build()                                 # the FMUs and the SSP into fmus/

`config` is None (the paper scenario), a path to a scenario TOML file, a dict of tables (as in the
file) or a `cosim.scenario.Scenario`. The controller FMU is built on first use (`fmu=` takes
another one).
"""
from __future__ import annotations

from pathlib import Path

from cosim import experiment, master
from cosim.calibrate import calibrate_belt
from cosim.campaign import CampaignResult
from cosim.campaign import run as _run_campaign
from cosim.campaign_file import load_campaign
from cosim.controller_fmu import ControllerFMU, checked_scenario
from cosim.figures import plot_result
from cosim.fmus import FMI_VERSIONS, build_fmu, controller_fmu
from cosim.maps import plan
from cosim.presets import PRESETS
from cosim.scenario import _short, check_controller_table, check_number, raise_if
from cosim.tasks import make_plant
from cosim.trace import ThrowResult

__all__ = ["simulate_throw", "simulate_throws", "run_experiment", "run_campaign", "calibrate_belt", "plan", "build", "plot_result"]


def simulate_throw(config=None, controller: str = "proposed", *, throw_index: int | None = None,
                   fmi_version: int = 2, fmu: str | Path | None = None, parameters: dict | None = None,
                   t_max: float | None = None, record: bool = True) -> ThrowResult:
    """Co-simulate one throw and return its ThrowResult (trace with units, release time, predicted
    and measured target error, the flight, the final estimates).

    controller: a preset name (nominal, adaptive, paper, proposed); parameters: FMU parameters on
    top of it; throw_index: the disturbance realisation of that throw of the experiment (its seed
    from [experiment] seed; None: undisturbed)."""
    if not isinstance(controller, str) or controller not in PRESETS:
        raise ValueError(f"controller = {_short(controller)}; allowed: {', '.join(PRESETS)}")
    if throw_index is not None and (isinstance(throw_index, bool) or not isinstance(throw_index, int)
                                    or not 0 <= throw_index <= 10**6):
        raise ValueError(f"throw_index = {_short(throw_index)} must be an integer in [0, 1000000] or None")
    if parameters is not None and not isinstance(parameters, dict):
        raise ValueError(f"parameters = {_short(parameters)} must be a dict of controller FMU parameters "
                         f"(name -> value) or None, not {type(parameters).__name__}")
    if t_max is not None:
        raise_if([e for e in [check_number("t_max [s]", t_max, *master.T_MAX_RANGE)] if e], "simulate_throw")
    if not isinstance(record, bool):
        raise ValueError(f"record = {_short(record)} must be True or False")
    path = controller_fmu(fmi_version, fmu)
    _check_config(config)
    scenario = checked_scenario(config, path, check=False)
    if parameters:
        from fmpy import read_model_description
        raise_if(check_controller_table(parameters, read_model_description(str(path)), where="parameters"),
                 "simulate_throw")
    params = scenario.controller_parameters({**PRESETS[controller], **(parameters or {})})
    plant = make_plant(scenario, scenario.experiment.seed, throw_index)
    with ControllerFMU(path) as ctl:
        return master.run_throw(ctl, plant, params, t_max=scenario.experiment.t_max if t_max is None else t_max,
                                record=record)


def _check_config(config, what: str = "config") -> None:
    """config is None, a path (str or Path) to a settings file, a dict of tables or a Scenario."""
    from cosim.scenario import Scenario
    if config is None or isinstance(config, (str, Path, Scenario)):
        return
    if isinstance(config, dict):
        bad = [k for k, v in config.items() if not isinstance(k, str) or not isinstance(v, dict)]
        if bad:
            k = bad[0]
            raise ValueError(f"{what}: a dict of settings maps table names to tables (dicts), e.g. "
                             f"{{'plant': {{'object_mass_kg': 0.02}}}}; {_short(k)} -> {_short(config[k])} is not")
        return
    raise ValueError(f"{what} = {_short(config)} must be None (the paper scenario), a path to a settings TOML file, "
                     f"a dict of tables or a cosim.scenario.Scenario, not {type(config).__name__}")


MAX_SERIES = 1000


def simulate_throws(config=None, controller: str = "proposed", *, throws: int = 10,
                    throw_index: int | None = None, fmi_version: int = 2, fmu: str | Path | None = None,
                    parameters: dict | None = None, t_max: float | None = None, record: bool = False,
                    on_throw=None) -> list[ThrowResult]:
    """A carried series of `throws` throws (1 to 1000) of one controller: each starts from what
    the previous one leaves (cosim.master.carried: the final estimates, for the adaptive
    controllers, and the landing state the FMU learnt), as the experiment's throws do. Throw i
    sees the disturbance of throw throw_index + i of the experiment's seed (throw_index None:
    every throw undisturbed). on_throw(i, result) is called after each throw. record: keep the
    trace of every throw (else of the last only)."""
    if controller not in PRESETS:
        raise ValueError(f"controller = {controller!r}; allowed: {', '.join(PRESETS)}")
    if isinstance(throws, bool) or not isinstance(throws, int) or not 1 <= throws <= MAX_SERIES:
        raise ValueError(f"throws = {throws!r} must be an integer in [1, {MAX_SERIES}]")
    if throw_index is not None and (isinstance(throw_index, bool) or not isinstance(throw_index, int)
                                    or not 0 <= throw_index <= 10**6):
        raise ValueError(f"throw_index = {throw_index!r} must be an integer in [0, 1000000] or None")
    path = controller_fmu(fmi_version, fmu)
    scenario = checked_scenario(config, path, check=False)
    preset = {**PRESETS[controller], **(parameters or {})}
    estimates = int(preset.get("mode", 2)) != 0
    results, carried = [], {}
    with ControllerFMU(path) as ctl:
        for i in range(throws):
            params = scenario.controller_parameters({**preset, **carried})
            plant = make_plant(scenario, scenario.experiment.seed, None if throw_index is None else throw_index + i)
            r = master.run_throw(ctl, plant, params, t_max=t_max or scenario.experiment.t_max,
                                 record=record or i == throws - 1)
            results.append(r)
            carried = master.carried(r, estimates=estimates)
            if on_throw is not None:
                on_throw(i, r)
    return results


def run_experiment(config=None, *, out: str | Path | None = None, seed: int | None = None, seeds=None,
                   throws: int | None = None, fmi_version: int = 2, fmu: str | Path | None = None,
                   resume: bool = False, force: bool = False, progress: bool = True, workers: int = 1,
                   scheduler: str | None = None) -> experiment.ExperimentResult:
    """The paper experiment (nominal, the paper's proposed controller and ours, `throws` each) into
    the folder `out` (default: [experiment] out): Table 1, Fig. 9, traces, rows, settings.
    `seeds` (a list, or a text as "1-8" or "1,3,5") runs it once per seed into the same folder,
    each seed's Table 1 and the tables over the seeds beside the first seed's. With
    `resume`, completes an interrupted run in `out` (its settings are read from there when `config`
    is None); `force` starts over in a non-empty folder."""
    path = controller_fmu(fmi_version, fmu)
    _check_config(config)
    if resume and config is None and out is not None and (Path(out) / "settings.toml").is_file():
        config = Path(out) / "settings.toml"
    scenario = checked_scenario(config, path, seed=seed, seeds=seeds, throws=throws, out=out)
    return experiment.run(scenario, path, out=out, resume=resume, force=force, progress=progress,
                          workers=workers, scheduler=scheduler)


def run_campaign(config: str | Path, *, out: str | Path, workers: int | None = None, scheduler: str | None = None,
                 resume: bool = False, force: bool = False, progress: bool = True, fmi_version: int = 2,
                 fmu: str | Path | None = None) -> CampaignResult:
    """A campaign (cosim.campaign_file: a scenario file plus a [campaign] table) into the folder
    `out`: results.parquet, campaign.toml, summary.csv, figures. workers: local processes (default:
    all cores); scheduler: the address of a Dask distributed scheduler instead. Worker processes
    start from a fresh interpreter, so a script that calls this with workers > 1 must do so under
    `if __name__ == "__main__":` (Python's rule for multiprocessing)."""
    path = controller_fmu(fmi_version, fmu)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= 1024):
        raise ValueError(f"workers = {workers!r} must be an integer in [1, 1024]")
    if not isinstance(config, (str, Path)):
        raise ValueError(f"config = {_short(config)} must be the path of a campaign file (str or Path), "
                         f"not {type(config).__name__}")
    if not isinstance(out, (str, Path)):
        raise ValueError(f"out = {_short(out)} must be a folder path (str or Path), not {type(out).__name__}")
    spec, base, per_point = load_campaign(config, path)
    return _run_campaign(spec, base, per_point, path, Path(out), workers=workers, scheduler=scheduler,
                         resume=resume, force=force, progress=progress)


def build(force: bool = False, *, fmi: int | str = "both", cc: str | None = None, verbose: bool = False,
          system: bool = True) -> dict:
    """Build the FMUs (as `cosim build`): the controller FMU for FMI 2.0 and/or 3.0 (fmi = 2, 3 or
    "both"), then, with `system`, the plant FMU and the SSP of the closed loop. Returns name ->
    path; an FMU already up to date is not rebuilt unless `force`."""
    from cosim.ssp import build_plant, build_ssp
    if fmi == "both":
        versions = FMI_VERSIONS
    elif fmi in FMI_VERSIONS or str(fmi) in ("2", "3"):
        versions = (int(fmi),)
    else:
        raise ValueError(f"fmi = {fmi!r}; allowed: 2, 3 or 'both'")
    paths = {f"controller_fmi{v}": build_fmu(force=force, cc=cc, verbose=verbose, fmi_version=v) for v in versions}
    if system:
        paths["plant"] = build_plant(force=force)
        paths["ssp"] = build_ssp(controller_fmu=build_fmu(cc=cc, fmi_version=2), plant_fmu=paths["plant"])
    return paths
